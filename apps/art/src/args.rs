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

/// A finite number above zero (learning rates).
pub fn positive(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(v) => Err(format!("must be a finite number above 0, got {v}")),
        Err(e) => Err(format!("not a number: {e}")),
    }
}
