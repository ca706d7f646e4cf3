//! The one error type of the core. Every input error names its place
//! (`file:line: message`); front ends map the variants to exit codes
//! (CLI) or exception classes (Python).

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file that does not exist or cannot be opened.
    #[error("{}: {source}", path.display())]
    NotFound {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// Any other I/O failure (reading or writing).
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A take (or recording) that cannot be used; `place` is `file:line` or
    /// `file` (or an array name for in-memory takes).
    #[error("{place}: {message}")]
    InvalidTake { place: String, message: String },
    /// A skeleton template that cannot be used.
    #[error("{place}: {message}")]
    Template { place: String, message: String },
    /// A BVH motion that cannot be read (simulation input).
    #[error("{place}: {message}")]
    Bvh { place: String, message: String },
    /// A subject/calibration file or option that does not fit.
    #[error("{0}")]
    InvalidInput(String),
    /// A bug: something the code believed impossible.
    #[error("internal error: {0}")]
    Internal(String),
}

pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Error {
        if source.kind() == std::io::ErrorKind::NotFound {
            Error::NotFound { path: path.to_path_buf(), source }
        } else {
            Error::Io { path: path.to_path_buf(), source }
        }
    }
    pub fn take(place: impl Into<String>, message: impl Into<String>) -> Error {
        Error::InvalidTake { place: place.into(), message: message.into() }
    }
    pub fn template(place: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Template { place: place.into(), message: message.into() }
    }
    /// True for errors caused by the user's input (exit code 2), false for
    /// internal errors (exit code 3).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, Error::Internal(_) | Error::Io { .. })
    }
}

/// "did you mean" suggestion among `candidates` (Levenshtein distance <= 3).
pub fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::levenshtein(word, c), c))
        .filter(|(d, _)| *d <= 3)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}
