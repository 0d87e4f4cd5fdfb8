//! The weights `art` ships, carried inside the binary: the bundled model
//! (`weights/tiny`: model and decoder with their configs) and the LPIPS
//! network. On first use they are written to a folder under the system's
//! temporary directory (named by their configs' checksums and checked byte
//! for byte on every use, rewritten when damaged) and loaded from there like
//! any weights folder, so that `--weights`, the checksums and every other
//! check stay as they are, and a binary copied anywhere works without the
//! checkout.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

const MODEL: &[u8] = include_bytes!("../../../weights/tiny/model.safetensors");
const MODEL_JSON: &[u8] = include_bytes!("../../../weights/tiny/model.json");
const DECODER: &[u8] = include_bytes!("../../../weights/tiny/decoder.safetensors");
const DECODER_JSON: &[u8] = include_bytes!("../../../weights/tiny/decoder.json");
const LPIPS: &[u8] = include_bytes!("../../../crates/art-lpips/weights/lpips_alex.safetensors");

/// The bundled weights folder (model.safetensors, model.json,
/// decoder.safetensors, decoder.json), written out if needed.
pub fn weights_dir() -> Result<PathBuf> {
    let dir = folder()?.join("tiny");
    for (name, bytes) in [
        ("model.safetensors", MODEL),
        ("model.json", MODEL_JSON),
        ("decoder.safetensors", DECODER),
        ("decoder.json", DECODER_JSON),
    ] {
        ensure(&dir.join(name), bytes)?;
    }
    Ok(dir)
}

/// Makes the bundled LPIPS weights the process's default
/// (`art_lpips::Lpips::load_default`), written out if needed.
pub fn install_lpips() -> Result<()> {
    let path = folder()?.join("lpips_alex.safetensors");
    ensure(&path, LPIPS)?;
    art_lpips::Lpips::set_default_weights_path(path);
    Ok(())
}

/// `TMP/art-bundled-KEY`, KEY a hash of the configs (which hold the weights'
/// SHA-256) and of the LPIPS file's size.
fn folder() -> Result<PathBuf> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325; // FNV-1a
    let size = (LPIPS.len() as u64).to_le_bytes();
    for b in MODEL_JSON.iter().chain(DECODER_JSON).chain(&size) {
        h = (h ^ *b as u64).wrapping_mul(0x0100_0000_01b3);
    }
    let dir = std::env::temp_dir().join(format!("art-bundled-{h:016x}"));
    std::fs::create_dir_all(dir.join("tiny")).with_context(|| {
        format!("{}: cannot make the folder for the bundled weights", dir.display())
    })?;
    Ok(dir)
}

/// `path` holds exactly `bytes` afterwards (written atomically when it did not).
fn ensure(path: &Path, bytes: &[u8]) -> Result<()> {
    let same = std::fs::metadata(path).is_ok_and(|m| m.len() == bytes.len() as u64)
        && std::fs::read(path).is_ok_and(|b| b == bytes);
    if !same {
        art_core::atomic::write_file(path, bytes)
            .with_context(|| "writing out the weights the binary carries")?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damaged_copy_is_written_again() {
        let dir = weights_dir().expect("bundled weights");
        let model = dir.join("decoder.json");
        std::fs::write(&model, b"{}").expect("damage");
        let again = weights_dir().expect("bundled weights");
        assert_eq!(again, dir);
        assert_eq!(std::fs::read(&model).expect("read"), DECODER_JSON);
    }
}
