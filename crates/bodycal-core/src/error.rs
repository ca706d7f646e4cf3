//! The one error type of the core, and the warnings. Every input error
//! names its place (`file:line: message`, with the file and the line as
//! fields); front ends map the kinds to exit codes (CLI) or exception
//! classes (Python).
//!
//! Messages name options in a neutral form, `⟨tpose_frame⟩` (see
//! [`option`]); [`spell`] writes them the way the caller spells them:
//! `--tpose-frame` on the command line, `tpose_frame=` in Python.

use std::path::{Path, PathBuf};

/// What kind of failure an [`Error`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// A file or array whose content cannot be used.
    Input,
    /// An option or a combination of options that cannot be used.
    Usage,
    /// The file system: a file that cannot be read or written.
    Io,
    /// A bug: something the code believed impossible.
    Internal,
}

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
    /// A take (or recording) that cannot be used; `file` is its file name
    /// (or an array's name for in-memory takes), `line` the line where that
    /// applies.
    #[error("{}: {message}", place(file, *line))]
    InvalidTake { file: String, line: Option<usize>, message: String },
    /// A skeleton template that cannot be used.
    #[error("{}: {message}", place(file, *line))]
    Template { file: String, line: Option<usize>, message: String },
    /// A BVH motion that cannot be read (simulation input).
    #[error("{}: {message}", place(file, *line))]
    Bvh { file: String, line: Option<usize>, message: String },
    /// A subject or calibration file, or a combination of inputs, that does
    /// not fit.
    #[error("{0}")]
    InvalidInput(String),
    /// An option out of its range or with an unknown value; `name` is the
    /// option's neutral name (`tpose_frame`).
    #[error("{}: {message}", option(name))]
    Option { name: String, message: String },
    /// A bug: something the code believed impossible.
    #[error("internal error: {0}")]
    Internal(String),
}

pub type Result<T> = std::result::Result<T, Error>;

fn place(file: &str, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{file}:{l}"),
        None => file.to_string(),
    }
}

/// `file:line` (or `file`) split into its parts: a trailing `:N` is the line.
fn split_place(place: String) -> (String, Option<usize>) {
    if let Some((file, line)) = place.rsplit_once(':') {
        if !file.is_empty() && !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit()) {
            if let Ok(l) = line.parse() {
                return (file.to_string(), Some(l));
            }
        }
    }
    (place, None)
}

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Error {
        if source.kind() == std::io::ErrorKind::NotFound {
            Error::NotFound { path: path.to_path_buf(), source }
        } else {
            Error::Io { path: path.to_path_buf(), source }
        }
    }
    /// A take error at `place` (`file:line` or `file`).
    pub fn take(place: impl Into<String>, message: impl Into<String>) -> Error {
        let (file, line) = split_place(place.into());
        Error::InvalidTake { file, line, message: message.into() }
    }
    /// A template error at `place` (`file:line` or `file`).
    pub fn template(place: impl Into<String>, message: impl Into<String>) -> Error {
        let (file, line) = split_place(place.into());
        Error::Template { file, line, message: message.into() }
    }
    /// A BVH error at `place` (`file:line` or `file`).
    pub fn bvh(place: impl Into<String>, message: impl Into<String>) -> Error {
        let (file, line) = split_place(place.into());
        Error::Bvh { file, line, message: message.into() }
    }
    /// An option out of range: `name` is the neutral name (`min_rotation`).
    pub fn option(name: impl Into<String>, message: impl Into<String>) -> Error {
        Error::Option { name: name.into(), message: message.into() }
    }

    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::NotFound { .. } | Error::Io { .. } => ErrorKind::Io,
            Error::InvalidTake { .. } | Error::Template { .. } | Error::Bvh { .. } | Error::InvalidInput(_) => {
                ErrorKind::Input
            }
            Error::Option { .. } => ErrorKind::Usage,
            Error::Internal(_) => ErrorKind::Internal,
        }
    }

    /// The file the error is about, if any.
    pub fn file(&self) -> Option<String> {
        match self {
            Error::NotFound { path, .. } | Error::Io { path, .. } => Some(path.display().to_string()),
            Error::InvalidTake { file, .. } | Error::Template { file, .. } | Error::Bvh { file, .. } => {
                Some(file.clone())
            }
            _ => None,
        }
    }

    /// The line of [`Error::file`] the error is about, if known.
    pub fn line(&self) -> Option<usize> {
        match self {
            Error::InvalidTake { line, .. } | Error::Template { line, .. } | Error::Bvh { line, .. } => *line,
            _ => None,
        }
    }

    /// True for errors caused by the user's input, options or files (exit
    /// code 2), false for internal errors (exit code 3).
    pub fn is_input_error(&self) -> bool {
        self.kind() != ErrorKind::Internal
    }

    /// The message with its options spelled for `caller` ([`spell`]).
    pub fn message_for(&self, caller: Caller) -> String {
        spell(&self.to_string(), caller)
    }
}

/// Who reads a message: options are spelled its way.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Caller {
    /// `tpose_frame`
    Rust,
    /// `--tpose-frame`
    Cli,
    /// `tpose_frame=`
    Python,
}

const OPEN: char = '⟨';
const CLOSE: char = '⟩';

/// An option named in a message, neutrally: `⟨name⟩` (`name` in snake
/// case), spelled for the reader by [`spell`].
pub fn option(name: &str) -> String {
    format!("{OPEN}{name}{CLOSE}")
}

/// `text` with every [`option`] spelled for `caller`.
pub fn spell(text: &str, caller: Caller) -> String {
    let mut out = String::with_capacity(text.len() + 8);
    let mut rest = text;
    while let Some(a) = rest.find(OPEN) {
        let Some(b) = rest[a..].find(CLOSE).map(|b| a + b) else { break };
        out.push_str(&rest[..a]);
        let name = &rest[a + OPEN.len_utf8()..b];
        match caller {
            Caller::Rust => out.push_str(name),
            Caller::Cli => {
                out.push_str("--");
                out.push_str(&name.replace('_', "-"));
            }
            Caller::Python => {
                out.push_str(name);
                out.push('=');
            }
        }
        rest = &rest[b + CLOSE.len_utf8()..];
    }
    out.push_str(rest);
    out
}

crate::choices! {
/// What a [`Warning`] is about, so that front ends can filter warnings.
pub enum WarningKind ("warning_kind") {
    /// A reading finding: samples or markers treated as missing, a file's
    /// labels or units.
    Reading = "reading",
    /// Positions that do not look like the declared units (a body's size is
    /// refused before calibrating instead: [`crate::calibrate::checks`]).
    Units = "units",
    /// A sensor missing in much of the take.
    MissingData = "missing_data",
    /// Sensors of the take that the subject does not know (ignored).
    IgnoredSensor = "ignored_sensor",
    /// A joint the take did not exercise enough (placed by a rule).
    UnexercisedJoint = "unexercised_joint",
    /// An unsensored chain bent in most frames.
    BentChain = "bent_chain",
    /// The soft-tissue refit was refused for some or all sensors.
    SoftTissue = "soft_tissue",
    /// A joint placed without the data it needs.
    Placement = "placement",
    /// A take that does not fit the subject it is solved with.
    Misfit = "misfit",
}
}

/// A non-fatal finding: its kind, the joint or sensor it concerns, and the
/// message (options named neutrally, see [`spell`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Warning {
    pub kind: WarningKind,
    pub joint: Option<String>,
    pub sensor: Option<String>,
    pub message: String,
}

impl Warning {
    pub fn new(kind: WarningKind, message: impl Into<String>) -> Warning {
        Warning { kind, joint: None, sensor: None, message: message.into() }
    }
    /// The warning about joint `name`.
    #[must_use]
    pub fn joint(mut self, name: impl Into<String>) -> Warning {
        self.joint = Some(name.into());
        self
    }
    /// The warning about sensor `label`.
    #[must_use]
    pub fn sensor(mut self, label: impl Into<String>) -> Warning {
        self.sensor = Some(label.into());
        self
    }
}

impl std::fmt::Display for Warning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn places_keep_the_file_and_the_line_apart() {
        let e = Error::take("take.csv:12", "bad");
        assert_eq!(
            (e.file().as_deref(), e.line(), e.to_string().as_str()),
            (Some("take.csv"), Some(12), "take.csv:12: bad")
        );
        let e = Error::template("C:\\data\\t.toml", "bad");
        assert_eq!((e.file().as_deref(), e.line()), (Some("C:\\data\\t.toml"), None));
        assert_eq!(Error::take("arrays", "x").to_string(), "arrays: x");
        assert_eq!(Error::option("stride", "x").kind(), ErrorKind::Usage);
    }

    #[test]
    fn options_are_spelled_for_their_reader() {
        let text = format!("{} 5000 is outside the take; see {}", option("tpose_frame"), option("units"));
        assert_eq!(spell(&text, Caller::Cli), "--tpose-frame 5000 is outside the take; see --units");
        assert_eq!(spell(&text, Caller::Python), "tpose_frame= 5000 is outside the take; see units=");
        assert_eq!(spell(&text, Caller::Rust), "tpose_frame 5000 is outside the take; see units");
        assert_eq!(spell("no options ⟨ here", Caller::Cli), "no options ⟨ here");
    }
}
