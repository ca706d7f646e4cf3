//! Reading any recording into a [`Take`]: bodycal's own takes (`.csv`,
//! `.npz`, [`crate::io::read_take`]), C3D marker recordings (`.c3d`: the
//! template's marker clusters become sensors, [`crate::io::cluster`]) and wide
//! tracker exports through a column map ([`crate::io::tracker`]: a TOML file or a
//! preset name such as `vr-trackers`).

pub mod bvh;
pub mod c3d;
pub mod c3d_write;
pub mod cluster;
pub mod csv;
pub mod fs;
pub mod npz;
pub mod tracker;

use crate::error::{Error, Result};
use crate::io::c3d::{read_c3d, C3dOptions, MarkerRecording};
use crate::io::cluster::{clusters_to_take, ClusterFit, ClusterOptions};
use crate::io::tracker::{read_tracker, ColumnMap};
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
}

/// Reads a take, choosing the format by extension (`.csv`, `.npz`).
pub fn read_take(path: &Path, opts: &ReadOptions) -> Result<Take> {
    read_take_with_units(path, opts).map(|(t, _)| t)
}

/// [`read_take`] and the units of the file's positions (an NPZ's own
/// `units`, else `opts.units`).
fn read_take_with_units(path: &Path, opts: &ReadOptions) -> Result<(Take, Units)> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    match ext.as_str() {
        "csv" => crate::io::csv::read_csv(path, opts).map(|t| (t, opts.units)),
        "npz" => crate::io::npz::read_npz_with_units(path, opts),
        _ => Err(Error::take(path.display().to_string(), "unknown take format (expected a .csv or .npz file)")),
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
}

/// Reads `path` as a take: `.c3d` through the template's marker clusters,
/// any file with `column_map` (a TOML file, or a preset name when no such
/// file exists) as a wide tracker CSV, anything else by
/// [`crate::io::read_take`].
pub fn read_recording(
    path: &Path,
    opts: &ReadOptions,
    template: &Template,
    column_map: Option<&Path>,
) -> Result<(Take, RecordingInfo)> {
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let info =
        |format| RecordingInfo { format, units: opts.units, markers: None, clusters: Vec::new(), column_map: None };
    if ext == "c3d" {
        if let Some(m) = column_map {
            return Err(Error::take(
                path.display().to_string(),
                format!("--column-map {} is for tracker CSV exports; a C3D file takes its sensors from the template's marker clusters", m.display()),
            ));
        }
        let rec = read_c3d(path, &C3dOptions::from(opts))?;
        let ct = clusters_to_take(&rec, template, &ClusterOptions::default())?;
        let units = rec.units();
        return Ok((ct.take, RecordingInfo { units, markers: Some(rec), clusters: ct.fits, ..info(Format::C3d) }));
    }
    if let Some(m) = column_map {
        let map = ColumnMap::resolve(m)?;
        let take = read_tracker(path, &map, opts)?;
        let units = crate::io::tracker::positions_units(&map, opts.units);
        return Ok((take, RecordingInfo { units, column_map: Some(map.origin.clone()), ..info(Format::Tracker) }));
    }
    match read_take_with_units(path, opts) {
        Ok((t, units)) => Ok((t, RecordingInfo { units, ..info(Format::Take) })),
        Err(Error::InvalidTake { place, message }) if ext == "csv" && !looks_like_a_take(path) => {
            Err(Error::InvalidTake {
                place,
                message: format!(
                    "{message} (not a bodycal take: a wide tracker export needs --column-map FILE or a preset: {})",
                    crate::io::tracker::PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                ),
            })
        }
        Err(e) => Err(e),
    }
}

/// True when the first line is bodycal's take header.
fn looks_like_a_take(path: &Path) -> bool {
    use std::io::{BufRead, Read};
    let Ok(f) = std::fs::File::open(path) else { return true };
    let mut line = String::new();
    let _ = std::io::BufReader::new(f.take(4096)).read_line(&mut line);
    line.trim_start_matches('\u{feff}').replace(' ', "").starts_with("frame,time,sensor")
}
