//! Data loading off the training thread: which samples a step uses is a
//! pure function of (seed, step), so a loader thread can read and decode
//! the next step's samples (PNG decoding, mask crop, resize) while the
//! current step runs. Samples stay cached in memory up to a budget in bytes.

use crate::data::{load_sample, TrainSample};
use art_core::Error;
use art_model::ModelConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::thread::JoinHandle;

/// The dataset indices step `step` trains on: `batch` draws from a ChaCha8
/// stream keyed by the run's seed and the step, independent of every other
/// random draw (so the loader can compute them ahead, and a resumed run
/// draws the same ones).
pub fn picks_for_step(seed: u64, step: usize, batch: usize, dataset_len: usize) -> Vec<usize> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(step as u64);
    (0..batch).map(|_| rng.random_range(0..dataset_len.max(1))).collect()
}

type Reply = (usize, Result<Vec<Arc<TrainSample>>, Error>);

/// A background thread that loads the samples of the step after the one
/// being trained.
#[derive(Debug)]
pub struct Prefetcher {
    requests: Option<Sender<(usize, Vec<usize>)>>,
    replies: Receiver<Reply>,
    /// The step whose samples were requested and not yet received.
    pending: Option<usize>,
    worker: Option<JoinHandle<()>>,
}

impl Prefetcher {
    /// Starts the loader over `samples`; decoded samples are kept in memory
    /// while their images ([`TrainSample::image_bytes`]) total at most
    /// `cache_bytes` (later ones are read again each time); with their
    /// per-part depth maps if `part_depths` ([`load_sample`]).
    pub fn new(
        samples: Vec<PathBuf>,
        model: ModelConfig,
        part_depths: bool,
        cache_bytes: usize,
    ) -> Self {
        let (req_tx, req_rx) = channel::<(usize, Vec<usize>)>();
        let (rep_tx, rep_rx) = channel::<Reply>();
        let worker = std::thread::Builder::new()
            .name("art-train-loader".into())
            .spawn(move || {
                let mut cache: HashMap<usize, Arc<TrainSample>> = HashMap::new();
                let mut cached_bytes = 0usize;
                for (step, picks) in req_rx {
                    let loaded: Result<Vec<_>, Error> = picks
                        .iter()
                        .map(|&i| {
                            if let Some(s) = cache.get(&i) {
                                return Ok(s.clone());
                            }
                            let s = Arc::new(load_sample(&samples[i], &model, part_depths)?);
                            let bytes = s.image_bytes();
                            if cached_bytes + bytes <= cache_bytes {
                                cached_bytes += bytes;
                                cache.insert(i, s.clone());
                            }
                            Ok(s)
                        })
                        .collect();
                    if rep_tx.send((step, loaded)).is_err() {
                        break;
                    }
                }
            })
            .ok();
        Prefetcher { requests: Some(req_tx), replies: rep_rx, pending: None, worker }
    }

    /// The samples of `step` (waiting for them if the loader is still
    /// reading), then asks the loader for `next`'s in the background.
    pub fn fetch(
        &mut self,
        step: usize,
        picks: &[usize],
        next: Option<(usize, Vec<usize>)>,
    ) -> Result<Vec<Arc<TrainSample>>, Error> {
        if self.pending != Some(step) {
            // Not prefetched (first step, or after a resume): ask now. A
            // stale reply for another step is drained below.
            self.send(step, picks.to_vec())?;
        }
        let samples = loop {
            let (got, result) = self.replies.recv().map_err(|_| loader_gone())?;
            if got == step {
                break result?;
            }
        };
        self.pending = None;
        if let Some((s, p)) = next {
            self.send(s, p)?;
            self.pending = Some(s);
        }
        Ok(samples)
    }

    fn send(&self, step: usize, picks: Vec<usize>) -> Result<(), Error> {
        self.requests
            .as_ref()
            .ok_or_else(loader_gone)?
            .send((step, picks))
            .map_err(|_| loader_gone())
    }
}

fn loader_gone() -> Error {
    Error::Invalid("the training data loader thread stopped".into())
}

impl Drop for Prefetcher {
    fn drop(&mut self) {
        self.requests = None; // closes the channel, so the worker's loop ends
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_depend_only_on_seed_and_step() {
        let a = picks_for_step(3, 10, 4, 100);
        assert_eq!(a, picks_for_step(3, 10, 4, 100));
        assert_ne!(a, picks_for_step(3, 11, 4, 100));
        assert_ne!(a, picks_for_step(4, 10, 4, 100));
        assert!(a.iter().all(|&i| i < 100));
    }
}
