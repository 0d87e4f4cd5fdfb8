//! Value parsers for the command line's numbers: a count or size that may
//! not be zero, or must stay under a documented cap, is refused by clap with
//! a message naming the flag, instead of being clamped or accepted silently.

use clap::builder::RangedU64ValueParser;

/// Most pixels along a side of a generated image (`--res`, `--sup-res`).
pub const MAX_RES: u64 = 2048;
/// Most input views (or novel or supervision views) per state that
/// `art generate` renders.
pub const MAX_VIEWS: u64 = 64;
/// Most marching-cubes cells along a part box's longest side (`--mesh-res`).
pub const MAX_MESH_RES: u64 = 512;

/// A count that must be at least 1.
pub fn at_least_one<T>() -> RangedU64ValueParser<T>
where
    T: TryFrom<u64> + Clone + Send + Sync + 'static,
    <T as TryFrom<u64>>::Error: std::error::Error + Send + Sync + 'static,
{
    RangedU64ValueParser::new().range(1..)
}

/// A number in `lo..=hi`.
pub fn within<T>(lo: u64, hi: u64) -> RangedU64ValueParser<T>
where
    T: TryFrom<u64> + Clone + Send + Sync + 'static,
    <T as TryFrom<u64>>::Error: std::error::Error + Send + Sync + 'static,
{
    RangedU64ValueParser::new().range(lo..=hi)
}

/// An angle in degrees, in `[0, 45]` (`--axis-snap`: beyond 45° every axis
/// is near a frame axis).
pub fn snap_degrees(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if (0.0..=45.0).contains(&v) => Ok(v),
        Ok(v) => Err(format!("must be in [0, 45] degrees, got {v}")),
        Err(e) => Err(format!("expected a number of degrees: {e}")),
    }
}

/// A half-width of a jitter, in `[0, 0.5]` (`--frame-scale-jitter`).
pub fn half_width(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if (0.0..=0.5).contains(&v) => Ok(v),
        Ok(v) => Err(format!("must be in [0, 0.5], got {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// A finite number above zero (learning rates).
pub fn positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite number above 0, got {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}

/// `--preset`: a model preset (`art_model::ModelConfig::preset`).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preset {
    Tiny,
    Small,
    Paper,
}

impl Preset {
    pub fn name(self) -> &'static str {
        match self {
            Preset::Tiny => "tiny",
            Preset::Small => "small",
            Preset::Paper => "paper",
        }
    }

    pub fn config(self) -> art_model::ModelConfig {
        match self {
            Preset::Tiny => art_model::ModelConfig::tiny(),
            Preset::Small => art_model::ModelConfig::small(),
            Preset::Paper => art_model::ModelConfig::paper(),
        }
    }
}

/// `--stage` of `art train`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Static objects: rendering and box losses.
    Pretrain,
    /// All losses.
    Articulated,
}

impl From<Stage> for art_train::train::Stage {
    fn from(s: Stage) -> Self {
        match s {
            Stage::Pretrain => art_train::train::Stage::Pretrain,
            Stage::Articulated => art_train::train::Stage::Articulated,
        }
    }
}

/// `--device`: where training runs.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Device {
    /// burn's flex CPU backend.
    Cpu,
    /// The GPU, through wgpu (a build with `--features wgpu`).
    Wgpu,
}

impl Device {
    pub fn open(self) -> Result<burn::tensor::Device, art_model::ModelError> {
        art_model::device_by_name(match self {
            Device::Cpu => "cpu",
            Device::Wgpu => "wgpu",
        })
    }
}

/// `--split` of `art generate`.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    Train,
    Val,
    Test,
}

impl From<Split> for art_data::dataset::Split {
    fn from(s: Split) -> Self {
        match s {
            Split::Train => art_data::dataset::Split::Train,
            Split::Val => art_data::dataset::Split::Val,
            Split::Test => art_data::dataset::Split::Test,
        }
    }
}

/// `--looks` of `art generate` ([`art_data::looks`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Looks {
    /// One light, procedural textures, `--background`, the default cameras,
    /// clean images at `--res` (every dataset before looks existed).
    Plain,
    /// Light, materials, background, cameras, input resolution, blur and
    /// noise drawn per sequence (recorded in each sample's `meta.json`).
    Random,
}

impl From<Looks> for art_data::looks::LooksMode {
    fn from(l: Looks) -> Self {
        match l {
            Looks::Plain => art_data::looks::LooksMode::Plain,
            Looks::Random => art_data::looks::LooksMode::Random,
        }
    }
}

/// `--category`: one category, or (for `art generate`) `all` the
/// articulated ones; what [`category_parser`] reads.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Category(Vec<art_data::Category>);

impl Category {
    /// The categories it names.
    pub fn categories(&self) -> Vec<art_data::Category> {
        self.0.clone()
    }
}

/// The parser of `--category`: its values are the generator's own category
/// names ([`art_data::Category::name`]), so a new category needs no change
/// here, and `all`.
pub fn category_parser() -> impl clap::builder::TypedValueParser<Value = Category> {
    use art_data::Category as C;
    use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
    let values = std::iter::once(PossibleValue::new("all").help("Every articulated category"))
        .chain(C::ARTICULATED.iter().map(|c| PossibleValue::new(c.name())))
        .chain(
            [PossibleValue::new(C::Static.name()).help("Objects without joints (pre-training)")],
        );
    PossibleValuesParser::new(values).map(|name: String| {
        if name == "all" {
            Category(C::ARTICULATED.to_vec())
        } else {
            Category(C::from_name(&name).into_iter().collect())
        }
    })
}
