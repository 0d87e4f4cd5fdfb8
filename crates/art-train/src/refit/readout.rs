//! What the refit trains ([`Reader`]: the head, and the readout block where
//! there is one) and how the head's inputs are formed: the cached tokens
//! themselves, or with the readout those tokens updated by one more
//! cross-attention over each state's image tokens of their object, on keys
//! and values computed once ([`KeysValues`]).

use super::cache::{Contexts, TokenRows};
use crate::error::TrainError;
use art_core::formats::capture::Capture;
use art_model::heads::ArticulationHead;
use art_model::model::state_token_groups;
use art_model::transformer::Block;
use art_model::ModelConfig;
use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use std::path::{Path, PathBuf};

/// The readout's keys and values of every context. Its key/value norm and
/// projections are not trained (they keep the values they start from, the
/// network's last block's, which the trained query and output projections
/// adapt to), so each context is projected once rather than at every step
/// (on the bundled run an epoch takes ≈ 11 s this way; with the projections
/// trained, the first epoch had not ended after 5 minutes).
pub(super) struct KeysValues {
    keys: Contexts,
    values: Contexts,
}

impl KeysValues {
    pub(super) fn new(block: &Block, contexts: &Contexts, device: &Device) -> Self {
        let count = contexts.data.len() / (contexts.n * contexts.dim).max(1);
        let empty = || Contexts { n: contexts.n, dim: contexts.dim, data: vec![] };
        let (mut keys, mut values) = (empty(), empty());
        for ids in (0..count).collect::<Vec<_>>().chunks(64) {
            let (k, v) = block.project_context(contexts.gather(ids, device));
            keys.data.extend(k.into_data().iter::<f32>());
            values.data.extend(v.into_data().iter::<f32>());
        }
        KeysValues { keys, values }
    }
}

/// What the refit trains: the head, and the readout block where there is one.
#[derive(Module, Debug)]
pub(super) struct Reader {
    pub(super) head: ArticulationHead,
    pub(super) readout: Option<Block>,
}

/// The readout with its cached keys and values, and the image tokens each
/// of its inputs attends to: one group per state (indices into every
/// context, which all have the same views in the same order).
pub(super) struct Readout<'a> {
    pub(super) block: &'a Block,
    pub(super) kv: &'a KeysValues,
    pub(super) groups: &'a [Vec<i64>],
}

/// The head's inputs for rows `idx` of `rows`: the cached tokens
/// themselves, or with the readout the tokens updated from their objects'
/// image tokens (one input per state group). The rows of one object
/// query one context together, padded to the largest count of rows per
/// object in `idx` (a query row attends to the image tokens only, so the
/// padding changes nothing and is dropped after).
pub(super) fn head_inputs(
    readout: Option<&Readout>,
    rows: &TokenRows,
    idx: &[usize],
    device: &Device,
) -> Vec<Tensor<2>> {
    let TokenRows { dim, tokens, context } = rows;
    let dim = *dim;
    let Some(Readout { block, kv, groups }) = readout else {
        return vec![gather_rows(tokens, dim, idx, device)];
    };
    let mut objects: Vec<usize> = vec![];
    let mut counts: Vec<usize> = vec![];
    let mut slot_of: Vec<(usize, usize)> = Vec::with_capacity(idx.len());
    let mut group = std::collections::HashMap::new();
    for &i in idx {
        let g = *group.entry(context[i]).or_insert_with(|| {
            objects.push(context[i]);
            counts.push(0);
            objects.len() - 1
        });
        slot_of.push((g, counts[g]));
        counts[g] += 1;
    }
    let width = counts.iter().copied().max().unwrap_or(1);
    let mut queries = vec![0f32; objects.len() * width * dim];
    for (&i, &(g, k)) in idx.iter().zip(&slot_of) {
        queries[(g * width + k) * dim..][..dim].copy_from_slice(&tokens[i * dim..(i + 1) * dim]);
    }
    let queries =
        Tensor::<3>::from_data(TensorData::new(queries, [objects.len(), width, dim]), device);
    let (keys, values) = (kv.keys.gather(&objects, device), kv.values.gather(&objects, device));
    let flat: Vec<i64> = slot_of.iter().map(|&(g, k)| (g * width + k) as i64).collect();
    let rows_of = Tensor::<1, Int>::from_data(TensorData::new(flat, [idx.len()]), device);
    let attend = |keys: Tensor<3>, values: Tensor<3>| {
        let out = block.attend_projected(queries.clone(), keys, values);
        out.reshape([objects.len() * width, dim]).select(0, rows_of.clone())
    };
    groups
        .iter()
        .map(|g| {
            if g.is_empty() {
                // No views of this state: its input is the token itself (as
                // in `ArtModel::read_out`).
                return gather_rows(tokens, dim, idx, device);
            }
            let ids = Tensor::<1, Int>::from_data(TensorData::new(g.clone(), [g.len()]), device);
            attend(keys.clone().select(1, ids.clone()), values.clone().select(1, ids))
        })
        .collect()
}

/// Rows `idx` of a row-major `[n, dim]` token buffer as a `[idx.len(), dim]` tensor.
fn gather_rows(tokens: &[f32], dim: usize, idx: &[usize], device: &Device) -> Tensor<2> {
    let flat: Vec<f32> =
        idx.iter().flat_map(|&i| tokens[i * dim..(i + 1) * dim].iter().copied()).collect();
    Tensor::<2>::from_data(TensorData::new(flat, [idx.len(), dim]), device)
}

/// The image-token indices of each state (`Readout::PerState`), the same
/// for every cached context: the readout's cache keeps one block of image
/// tokens per network run, in the order of the sample's views, so every
/// sample must show the same states in the same view order (as `art
/// generate` writes them); a sample that does not is named in the error.
pub(super) fn state_groups(
    dirs: &[PathBuf],
    cfg: &ModelConfig,
) -> Result<Vec<Vec<i64>>, TrainError> {
    let mut layout: Option<(Vec<usize>, &Path)> = None;
    for dir in dirs {
        let cap = Capture::read(dir)?;
        let states: Vec<usize> = cap.frames.iter().map(|f| f.state).collect();
        match &layout {
            None => layout = Some((states, dir)),
            Some((first, first_dir)) if *first != states => {
                return Err(TrainError::Invalid(format!(
                    "refit --per-state: {} has views of states {states:?}, {} of {first:?}; \
                     every sample needs the same states in the same view order",
                    dir.join("transforms.json").display(),
                    first_dir.join("transforms.json").display(),
                )))
            }
            Some(_) => {}
        }
    }
    Ok(state_token_groups(&layout.map(|l| l.0).unwrap_or_default(), cfg))
}
