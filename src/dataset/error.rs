//! The dataset's typed errors; each names the file, folder, field or source
//! image it is about.
use std::path::PathBuf;

use super::config::DatasetConfigError;
use super::source::SourceError;

#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    #[error(transparent)]
    Config(#[from] DatasetConfigError),
    #[error("dataset {path} already exists; pass overwrite to replace it")]
    AlreadyExists { path: PathBuf },
    #[error("dataset path {path} has no folder name, or an extra file's path is not a plain relative path")]
    BadPath { path: PathBuf },
    #[error("no source images were given")]
    NoSources,
    #[error("source image {index}: {error}")]
    Source { index: usize, error: SourceError },
    #[error(transparent)]
    Write(#[from] crate::util::WriteError),
    #[error("cannot {action} {path}: {error}")]
    Io { action: &'static str, path: PathBuf, error: std::io::Error },
    #[error("cannot write image {path}: {error}")]
    Image { path: PathBuf, error: image::ImageError },
    #[error("cannot serialise {what}: {message}")]
    Serialize { what: &'static str, message: String },
}

impl DatasetError {
    /// An I/O error with what was being done and to which path.
    pub fn io(action: &'static str, path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> DatasetError {
        let path = path.into();
        move |error| DatasetError::Io { action, path, error }
    }
}
