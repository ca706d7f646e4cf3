//! Reading any recording into a [`Take`]: one [`Reader`] per input format
//! in one registry ([`readers`]), and the only dispatcher
//! ([`read_recording`]) that the CLI, Python and the tests call: bodycal's
//! own takes (`.csv`, `.npz`), C3D marker recordings (`.c3d`: the
//! template's marker clusters become sensors, [`crate::io::cluster`]) and
//! wide tracker exports through a column map ([`crate::io::tracker`]: a TOML
//! file or a preset name such as `vr-trackers`). A new input format is one
//! file here implementing [`Reader`], one line in [`readers`], and its
//! section in docs/formats.md.

pub mod arrays;
pub mod bvh;
pub mod c3d;
pub mod c3d_write;
pub mod cluster;
pub mod csv;
pub mod fs;
pub mod npz;
pub mod tracker;

use crate::error::{Error, Result};
use crate::io::c3d::MarkerRecording;
use crate::io::cluster::ClusterFit;
use crate::subject::template::Template;
use crate::take::{Take, Units};
use std::path::Path;

/// How to read a take file.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Units of the file's positions (default metres).
    pub units: Units,
    /// Frame rate overriding the one in (or derived from) the file.
    pub fps: Option<f64>,
    /// The order of a take's quaternion components; `None`: scalar first,
    /// refused when the other order fits far better
    /// ([`crate::calibrate::checks::check_quaternion_order`]).
    pub quaternion_order: Option<crate::options::QuaternionOrder>,
}

impl ReadOptions {
    /// Checks `fps` (a plausible rate: 0.01 Hz to 100 kHz).
    pub fn validate(&self) -> Result<()> {
        match self.fps {
            Some(f) => crate::options::check_range("fps", f, 1e-2, false, 1e5, " frames per second"),
            None => Ok(()),
        }
    }
}

/// What a recording was read from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// bodycal's long CSV or NPZ take.
    Take,
    /// C3D markers, fitted as clusters.
    C3d,
    /// A wide tracker CSV read through a column map.
    Tracker,
}

/// How a recording became a take.
#[derive(Clone, Debug)]
pub struct RecordingInfo {
    pub format: Format,
    /// The length units of the file's positions (the take itself is in
    /// metres): what the virtual marker files are written in.
    pub units: Units,
    /// C3D: every marker as read (metres), including the anatomical
    /// landmarks that belong to no cluster.
    pub markers: Option<MarkerRecording>,
    /// C3D: one fit per cluster segment (reference shape, per-frame rms residuals).
    pub clusters: Vec<ClusterFit>,
    /// Tracker CSV: where the column map came from (file name or `preset NAME`).
    pub column_map: Option<String>,
    /// The rotations were read from scalar-first quaternions whose order the
    /// file does not state (a CSV or NPZ take): the front ends check it
    /// ([`crate::calibrate::checks::read_checked`]).
    pub quaternions: bool,
}

/// What a reader is given besides the file.
pub struct Request<'a> {
    pub opts: &'a ReadOptions,
    /// The skeleton whose marker clusters turn a C3D's markers into sensors.
    pub template: &'a Template,
    /// A column map (TOML file, or a preset name) of a wide tracker CSV.
    pub column_map: Option<&'a Path>,
}

/// One input format.
pub trait Reader: Sync {
    /// The format's name, for messages.
    fn name(&self) -> &'static str;
    /// The file extensions it reads (lower case, no dot), for messages.
    fn extensions(&self) -> &'static [&'static str];
    /// True when this reader reads a file with (lower-case) extension `ext`
    /// for `request`.
    fn claims(&self, ext: &str, request: &Request) -> bool;
    fn read(&self, path: &Path, request: &Request) -> Result<(Take, RecordingInfo)>;
    /// Writes a take in this format, if the format is one bodycal writes.
    fn write(&self, _take: &Take, _path: &Path) -> Option<Result<()>> {
        None
    }
}

/// Every input format, in the order they are asked to claim a file (a
/// column map makes any file a tracker export).
pub fn readers() -> &'static [&'static dyn Reader] {
    &[&tracker::TrackerCsv, &c3d::C3d, &csv::TakeCsv, &npz::TakeNpz]
}

fn extension(path: &Path) -> String {
    path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default()
}

/// Reads `path` as a take with the reader that claims it ([`readers`]).
pub fn read_recording(
    path: &Path,
    opts: &ReadOptions,
    template: &Template,
    column_map: Option<&Path>,
) -> Result<(Take, RecordingInfo)> {
    let request = Request { opts, template, column_map };
    let ext = extension(path);
    match readers().iter().find(|r| r.claims(&ext, &request)) {
        Some(r) => r.read(path, &request),
        None => {
            let known: Vec<String> = readers().iter().flat_map(|r| r.extensions()).map(|e| format!(".{e}")).collect();
            Err(Error::take(
                path.display().to_string(),
                format!(
                    "unknown take format (expected {}, or a tracker CSV with {})",
                    known.join(", "),
                    crate::error::option("column_map")
                ),
            ))
        }
    }
}

/// Reads a take file (`.csv`, `.npz`, ...; a C3D through the default
/// template's clusters), as [`read_recording`] without a template or column map.
pub fn read_take(path: &Path, opts: &ReadOptions) -> Result<Take> {
    Ok(read_recording(path, opts, &Template::default_template(), None)?.0)
}

/// Writes a take in the format its extension names (`.csv`, `.npz`).
pub fn write_take(take: &Take, path: &Path) -> Result<()> {
    let ext = extension(path);
    let none = Request { opts: &ReadOptions::default(), template: &Template::default_template(), column_map: None };
    for r in readers().iter().filter(|r| r.claims(&ext, &none)) {
        if let Some(done) = r.write(take, path) {
            return done;
        }
    }
    Err(Error::InvalidInput(format!(
        "{}: expected a .csv or .npz file name (the extension names the format)",
        path.display()
    )))
}

impl RecordingInfo {
    /// What a plain take file adds: only the units of its positions.
    pub fn plain(format: Format, units: Units) -> RecordingInfo {
        RecordingInfo { format, units, markers: None, clusters: Vec::new(), column_map: None, quaternions: false }
    }
}
