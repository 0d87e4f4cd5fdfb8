//! The one error type of the core library. Every variant names the file it
//! concerns, and [`Error::Field`] also names the field (a JSON path such as
//! `frames[3].transform_matrix`), so a user can find what to fix.

use std::path::{Path, PathBuf};

/// Result alias of the core library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong while reading, checking or writing files.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A JSON file is not valid JSON or does not have the expected shape.
    #[error("{path}: invalid JSON: {source}")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    /// An image could not be decoded or encoded.
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// A field holds a value that is not allowed.
    #[error("{path}: field `{field}`: {message}")]
    Field { path: PathBuf, field: String, message: String },
    /// A URDF file could not be parsed.
    #[error("{path}: invalid URDF: {message}")]
    Urdf { path: PathBuf, message: String },
    /// An OBJ file could not be parsed.
    #[error("{path}: invalid OBJ: {message}")]
    Obj { path: PathBuf, message: String },
    /// A dataset folder holds no sample folders.
    #[error("{path}: no dataset samples (folders with transforms.json and gt/parts.json)")]
    NoSamples { path: PathBuf },
    /// An object is inconsistent (checked before anything is written).
    #[error("invalid object: {0}")]
    Invalid(String),
}

impl Error {
    /// An I/O error on `path`.
    pub fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io { path: path.as_ref().to_path_buf(), source }
    }

    /// A bad value in `field` of `path`.
    pub fn field(
        path: impl AsRef<Path>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Error::Field {
            path: path.as_ref().to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Reads a whole file, naming it in the error.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| Error::io(path, e))
}

/// Parses JSON from a file, naming it in the error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let bytes = read_file(path)?;
    serde_json::from_slice(&bytes)
        .map_err(|source| Error::Json { path: path.to_path_buf(), source })
}
