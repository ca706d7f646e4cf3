//! C3D marker recordings (the C3D format of c3d.org: "The C3D File Format User Guide").
//!
//! A C3D file is a sequence of 512-byte blocks: the header (block 1), the
//! parameter section (groups and parameters, from the block the header's
//! first byte names) and the data section (from the header's word 9): per
//! frame every 3-D point as four words `x, y, z, residual/camera` followed by
//! the analog samples of that frame. Words are 16-bit integers when
//! `POINT:SCALE` is positive (coordinates times `|POINT:SCALE|`) and 32-bit
//! floats when it is negative (coordinates as stored). The byte order is the
//! processor type (byte 4 of the parameter section): 84 Intel (little endian,
//! IEEE floats), 85 DEC (little-endian integers, VAX F-floats), 86 MIPS (big
//! endian, IEEE floats).
//!
//! What bodycal reads, and the rules it follows:
//! - labels: `POINT:LABELS`, continued by `LABELS2`, `LABELS3`, ... past 255
//!   points; an unnamed point is called `point<N>` (1-based) with a warning;
//! - units: `POINT:UNITS` (`mm`, `cm`, `m`, `in`); an explicit, different
//!   `--units` is an error (the default `m` never conflicts);
//! - frame count: `POINT:FRAMES` (a float in files with more than 65 535
//!   frames, else a 16-bit integer read as unsigned), or the header's first
//!   and last frame; when that 16-bit count is saturated (65 535),
//!   `TRIAL:ACTUAL_START_FIELD`/`ACTUAL_END_FIELD` (two 16-bit words each, low
//!   word first) or `POINT:LONG_FRAMES` give the count;
//! - missing samples: a negative residual word, all three coordinates exactly
//!   zero, or a non-finite coordinate: NaN position and residual -1;
//! - label prefixes (`ArmL:Marker1`, Vicon's `Subject:LASI`) are kept unless
//!   [`Prefix::Strip`] is asked for; the axes are the file's own (Motive
//!   exports are Y-up: say so with `--up`).
//!
//! Any byte input gives a value or an error naming the file, never a panic:
//! every read is bounds-checked and the data section's size is checked
//! against the file before anything is allocated for it.

use crate::error::{Error, Result, Warning, WarningKind};
use crate::io::ReadOptions;
use crate::maths::Vec3;
use crate::take::Units;
use std::collections::HashMap;
use std::path::Path;

/// Marker trajectories of a C3D file, in metres.
#[derive(Clone, Debug)]
pub struct MarkerRecording {
    /// Point labels, in the file's order.
    pub labels: Vec<String>,
    /// `POINT:DESCRIPTIONS` (continued by `DESCRIPTIONS2`, ...), one per
    /// label; empty where the file has none.
    pub descriptions: Vec<String>,
    /// Frames per second (`POINT:RATE`).
    pub rate: f64,
    pub frames: usize,
    /// Metres per file unit (`POINT:UNITS`).
    pub units_scale_to_m: f64,
    /// `|POINT:SCALE|`: the file units of one step of the residual byte (and
    /// of an integer coordinate).
    pub point_scale: f64,
    /// `frame * markers + marker`, metres; NaN when missing.
    pub points: Vec<Vec3>,
    /// Residuals in metres, same indexing; -1 when missing.
    pub residuals: Vec<f32>,
    /// The file's first frame number (header word 4, 1-based by convention).
    pub first_frame: usize,
    /// The file name, for messages.
    pub origin: String,
    pub warnings: Vec<crate::error::Warning>,
}

impl MarkerRecording {
    pub fn n_markers(&self) -> usize {
        self.labels.len()
    }
    #[inline]
    pub fn point(&self, frame: usize, marker: usize) -> Vec3 {
        self.points[frame * self.labels.len() + marker]
    }
    /// The file's length units (`POINT:UNITS`), when they are one of
    /// [`Units`] (else metres).
    pub fn units(&self) -> Units {
        [Units::Mm, Units::Cm, Units::M, Units::In]
            .into_iter()
            .find(|u| (u.scale() - self.units_scale_to_m).abs() <= 1e-12 * u.scale())
            .unwrap_or(Units::M)
    }
    /// Frames `start..stop` (clamped to the recording).
    pub fn slice(&self, start: usize, stop: usize) -> MarkerRecording {
        let stop = stop.min(self.frames);
        let start = start.min(stop);
        let n = self.n_markers();
        MarkerRecording {
            labels: self.labels.clone(),
            descriptions: self.descriptions.clone(),
            rate: self.rate,
            frames: stop - start,
            units_scale_to_m: self.units_scale_to_m,
            point_scale: self.point_scale,
            points: self.points[start * n..stop * n].to_vec(),
            residuals: self.residuals[start * n..stop * n].to_vec(),
            first_frame: self.first_frame + start,
            origin: self.origin.clone(),
            warnings: self.warnings.clone(),
        }
    }
    /// Where marker `m` is missing: (missing frames, gaps = runs of missing
    /// frames, the longest gap in frames).
    pub fn gaps(&self, m: usize) -> MarkerGaps {
        let mut g = MarkerGaps::default();
        let mut run = 0;
        for f in 0..self.frames {
            if self.point(f, m).is_nan() {
                g.missing += 1;
                if run == 0 {
                    g.gaps += 1;
                }
                run += 1;
                g.longest = g.longest.max(run);
            } else {
                run = 0;
            }
        }
        g
    }
    /// The index of a marker: its exact label, else the one label whose part
    /// after the last `:` is `name` (so `LASI` finds `Subject:LASI`).
    pub fn marker_index(&self, name: &str) -> Option<usize> {
        if let Some(i) = self.labels.iter().position(|l| l == name) {
            return Some(i);
        }
        let mut hits = self.labels.iter().enumerate().filter(|(_, l)| strip_prefix(l) == name);
        match (hits.next(), hits.next()) {
            (Some((i, _)), None) => Some(i),
            _ => None,
        }
    }
}

/// Where one marker is missing ([`MarkerRecording::gaps`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MarkerGaps {
    /// Frames where the marker is missing.
    pub missing: usize,
    /// Runs of consecutive missing frames.
    pub gaps: usize,
    /// The longest run, in frames.
    pub longest: usize,
}

/// What to do with `Prefix:` in point labels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Prefix {
    /// Labels as stored (`ArmL:Marker1`).
    #[default]
    Keep,
    /// Everything up to the last `:` removed; labels that become equal are an error.
    Strip,
}

#[derive(Clone, Debug, Default)]
pub struct C3dOptions {
    /// The user's `--units` ([`Units::M`] is the default and never conflicts).
    pub units: Units,
    /// Frame rate overriding `POINT:RATE`.
    pub fps: Option<f64>,
    pub prefix: Prefix,
}

impl From<&ReadOptions> for C3dOptions {
    fn from(o: &ReadOptions) -> Self {
        C3dOptions { units: o.units, fps: o.fps, prefix: Prefix::Keep }
    }
}

fn strip_prefix(label: &str) -> &str {
    label.rsplit(':').next().unwrap_or(label)
}

pub fn read_c3d(path: &Path, opts: &C3dOptions) -> Result<MarkerRecording> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_c3d(&bytes, &path.display().to_string(), opts)
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Proc {
    Intel,
    Dec,
    Mips,
}

struct Bytes<'a> {
    b: &'a [u8],
    proc: Proc,
}

impl Bytes<'_> {
    fn get<const N: usize>(&self, at: usize) -> Option<[u8; N]> {
        self.b.get(at..at.checked_add(N)?)?.try_into().ok()
    }
    fn u16(&self, at: usize) -> Option<u16> {
        let w = self.get::<2>(at)?;
        Some(if self.proc == Proc::Mips { u16::from_be_bytes(w) } else { u16::from_le_bytes(w) })
    }
    fn i16(&self, at: usize) -> Option<i16> {
        self.u16(at).map(|v| v as i16)
    }
    fn f32(&self, at: usize) -> Option<f64> {
        let w = self.get::<4>(at)?;
        Some(match self.proc {
            Proc::Intel => f32::from_le_bytes(w) as f64,
            Proc::Mips => f32::from_be_bytes(w) as f64,
            Proc::Dec => vax_f(w),
        })
    }
}

/// A VAX F-float (DEC): the two 16-bit halves swapped against IEEE order,
/// exponent bias 128 with the hidden bit after the point, so the value is
/// the reinterpreted IEEE single divided by 4. Written out to also cover the
/// exponents IEEE reserves for infinity/NaN (valid numbers on a VAX).
fn vax_f(b: [u8; 4]) -> f64 {
    let bits = u32::from_le_bytes([b[2], b[3], b[0], b[1]]);
    let exp = ((bits >> 23) & 0xff) as i32;
    if exp == 0 {
        // zero (sign 0) or the VAX "reserved operand" (sign 1)
        return if bits >> 31 == 0 { 0.0 } else { f64::NAN };
    }
    let mant = 1.0 + (bits & 0x7f_ffff) as f64 / (1u32 << 23) as f64;
    let sign = if bits >> 31 == 0 { 1.0 } else { -1.0 };
    sign * mant * 2f64.powi(exp - 129)
}

/// One parameter: group and name upper-cased, element size as stored
/// (-1 char, 1 byte, 2 int16, 4 float), dimensions and raw data.
struct Param<'a> {
    kind: i8,
    dims: Vec<usize>,
    data: &'a [u8],
}

impl Param<'_> {
    fn numbers(&self, r: &Bytes) -> Vec<f64> {
        let rd = Bytes { b: self.data, proc: r.proc };
        match self.kind {
            1 => self.data.iter().map(|&v| v as f64).collect(),
            2 => (0..self.data.len() / 2).filter_map(|i| rd.i16(2 * i)).map(|v| v as f64).collect(),
            4 => (0..self.data.len() / 4).filter_map(|i| rd.f32(4 * i)).collect(),
            _ => Vec::new(),
        }
    }
    /// 16-bit integers read as unsigned (counts that may pass 32 767).
    fn words(&self, r: &Bytes) -> Vec<u16> {
        let rd = Bytes { b: self.data, proc: r.proc };
        if self.kind != 2 {
            return Vec::new();
        }
        (0..self.data.len() / 2).filter_map(|i| rd.u16(2 * i)).collect()
    }
    fn strings(&self) -> Vec<String> {
        if self.kind != -1 {
            return Vec::new();
        }
        let len = self.dims.first().copied().unwrap_or(1).max(1);
        self.data
            .chunks(len)
            .map(|c| String::from_utf8_lossy(c).trim_matches(|ch: char| ch == '\0' || ch.is_whitespace()).to_string())
            .collect()
    }
}

type Params<'a> = HashMap<(String, String), Param<'a>>;

fn parse_params<'a>(r: &Bytes<'a>, start: usize, origin: &str) -> Result<Params<'a>> {
    let nblocks = r.b.get(start + 2).copied().unwrap_or(0) as usize;
    let end = start + nblocks.max(1) * 512;
    if end > r.b.len() {
        return Err(Error::take(
            origin,
            format!("truncated: the parameter section needs {} bytes, the file has {}", end, r.b.len()),
        ));
    }
    let sect = &r.b[..end];
    let mut groups: HashMap<u8, String> = HashMap::new();
    let mut raw: Vec<(u8, String, Param<'a>)> = Vec::new();
    let mut pos = start + 4;
    while pos + 2 <= end {
        let nlen = (sect[pos] as i8).unsigned_abs() as usize;
        let id = sect[pos + 1] as i8;
        if nlen == 0 || id == 0 {
            break;
        }
        let Some(name) = sect.get(pos + 2..pos + 2 + nlen) else { break };
        let name = String::from_utf8_lossy(name).trim().to_ascii_uppercase();
        let off_at = pos + 2 + nlen;
        // NOTE: read as unsigned: backward offsets are meaningless and a long
        // item may need more than 32 767 bytes.
        let Some(next) = r.u16(off_at).filter(|_| off_at + 2 <= end) else { break };
        let body = off_at + 2;
        if id < 0 {
            groups.insert(id.unsigned_abs(), name);
        } else if let Some(p) = parse_param_body(sect, body) {
            raw.push((id as u8, name, p));
        }
        if next == 0 {
            break;
        }
        pos = off_at + next as usize;
    }
    let mut out = Params::new();
    for (gid, name, p) in raw {
        if let Some(g) = groups.get(&gid) {
            out.entry((g.clone(), name)).or_insert(p);
        }
    }
    Ok(out)
}

fn parse_param_body(sect: &[u8], body: usize) -> Option<Param<'_>> {
    let kind = *sect.get(body)? as i8;
    let ndims = *sect.get(body + 1)? as usize;
    let dims: Vec<usize> = sect.get(body + 2..body + 2 + ndims)?.iter().map(|&d| d as usize).collect();
    let elem = kind.unsigned_abs() as usize;
    if !matches!(kind, -1 | 1 | 2 | 4) || ndims > 7 {
        return None;
    }
    let n = dims.iter().try_fold(elem, |acc, &d| acc.checked_mul(d))?;
    let at = body + 2 + ndims;
    Some(Param { kind, dims, data: sect.get(at..at.checked_add(n)?)? })
}

/// Parses C3D bytes; `origin` names the file in messages.
pub fn parse_c3d(bytes: &[u8], origin: &str, opts: &C3dOptions) -> Result<MarkerRecording> {
    let err = |m: String| Error::take(origin, m);
    if bytes.len() < 512 {
        return Err(err(format!("truncated: the header needs 512 bytes, the file has {}", bytes.len())));
    }
    if bytes[1] != 0x50 {
        return Err(err(format!("not a C3D file (byte 2 is 0x{:02x}, a C3D file has 0x50)", bytes[1])));
    }
    let pstart = (bytes[0].max(1) as usize - 1) * 512;
    let proc = match bytes.get(pstart + 3) {
        None => {
            return Err(err(format!(
                "truncated: the parameter section starts at byte {pstart}, the file has {}",
                bytes.len()
            )))
        }
        Some(84) => Proc::Intel,
        Some(85) => Proc::Dec,
        Some(86) => Proc::Mips,
        Some(p) => return Err(err(format!("unknown processor type {p} (84 Intel, 85 DEC, 86 MIPS)"))),
    };
    let r = Bytes { b: bytes, proc };
    let hw = |word: usize| r.u16(2 * (word - 1)).unwrap_or(0);
    let params = parse_params(&r, pstart, origin)?;
    let param = |g: &str, n: &str| params.get(&(g.to_string(), n.to_string()));
    let number = |g: &str, n: &str| param(g, n).and_then(|p| p.numbers(&r).first().copied());
    let mut warnings = Vec::new();

    let n_points = hw(2) as usize;
    if let Some(used) = param("POINT", "USED").and_then(|p| p.words(&r).first().copied()) {
        if used as usize != n_points {
            warnings.push(reading(format!(
                "{origin}: POINT:USED is {used} but the header stores {n_points} points per frame; the header is used"
            )));
        }
    }
    if n_points == 0 {
        return Err(err("the file holds no 3-D points (header word 2 is 0)".into()));
    }
    let scale = number("POINT", "SCALE").unwrap_or_else(|| r.f32(12).unwrap_or(0.0));
    if !(scale.is_finite() && scale != 0.0) {
        return Err(err(format!("POINT:SCALE is {scale}: expected a non-zero number")));
    }
    let float = scale < 0.0;
    let rate = opts.fps.unwrap_or_else(|| number("POINT", "RATE").unwrap_or_else(|| r.f32(20).unwrap_or(0.0)));
    if !(rate.is_finite() && rate > 0.0) {
        return Err(err(format!("the frame rate (POINT:RATE) is {rate}: expected a positive number (or give ⟨fps⟩)")));
    }
    let units_scale_to_m =
        resolve_units(param("POINT", "UNITS").map(|p| p.strings()), opts.units, origin, &mut warnings)?;
    let labels = read_labels(&params, n_points, origin, opts.prefix, &mut warnings)?;
    let descriptions = read_continued(&params, "DESCRIPTIONS", n_points);

    // frame count
    let (first, last) = (hw(4) as usize, hw(5) as usize);
    let header_n = (last >= first).then(|| last - first + 1);
    let frames_param = param("POINT", "FRAMES").and_then(|p| match p.kind {
        4 => p.numbers(&r).first().copied().filter(|v| v.is_finite() && *v >= 0.0 && *v < 1e12).map(|v| v as usize),
        _ => p.words(&r).first().map(|&w| w as usize),
    });
    let field = |n: &str| {
        let w = param("TRIAL", n)?.words(&r);
        (w.len() == 2).then(|| w[0] as usize + ((w[1] as usize) << 16))
    };
    let trial_n = match (field("ACTUAL_START_FIELD"), field("ACTUAL_END_FIELD")) {
        (Some(s), Some(e)) if e >= s => Some(e - s + 1),
        _ => None,
    };
    let long_n = param("POINT", "LONG_FRAMES").and_then(|p| match p.kind {
        4 => p.numbers(&r).first().copied().filter(|v| v.is_finite() && *v >= 0.0 && *v < 1e12).map(|v| v as usize),
        _ => {
            let w = p.words(&r);
            w.first().map(|&lo| lo as usize + ((w.get(1).copied().unwrap_or(0) as usize) << 16))
        }
    });
    let mut frames = frames_param.or(header_n).ok_or_else(|| {
        err(format!(
            "no frame count: POINT:FRAMES is absent and the header's last frame {last} is before its first {first}"
        ))
    })?;
    if let (Some(h), Some(p)) = (header_n, frames_param) {
        if h != p && h < 65535 && p < 65535 {
            warnings.push(reading(format!(
                "{origin}: POINT:FRAMES is {p} but the header spans {h} frames; POINT:FRAMES is used"
            )));
        }
    }
    // NOTE: the 32-bit fields are only trusted when the 16-bit count is
    // saturated: a cropped file may keep the trial's original fields.
    let float_frames = param("POINT", "FRAMES").is_some_and(|p| p.kind == 4);
    if !float_frames && frames >= 65535 {
        for n in [trial_n, long_n].into_iter().flatten() {
            frames = frames.max(n);
        }
    }
    if frames == 0 {
        return Err(err("the file holds no frames".into()));
    }

    // data section
    let analog_words = hw(3) as usize;
    let word = if float { 4 } else { 2 };
    let frame_bytes = (4 * n_points + analog_words) * word;
    let dstart_block = match hw(9) {
        0 => number("POINT", "DATA_START").unwrap_or(0.0).max(0.0) as usize,
        b => b as usize,
    };
    if dstart_block < 2 {
        return Err(err(format!("the data section starts at block {dstart_block} (the header is block 1)")));
    }
    let dstart = (dstart_block - 1) * 512;
    let needed = (frames as u128) * (frame_bytes as u128);
    let have = bytes.len().saturating_sub(dstart);
    if needed > have as u128 {
        return Err(err(format!(
            "truncated: the data section needs {needed} bytes, the file has {have} ({frames} frames of {frame_bytes} bytes from byte {dstart})"
        )));
    }
    let abs_scale = scale.abs();
    let coord = if float { 1.0 } else { abs_scale };
    let m = n_points;
    let mut points = Vec::with_capacity(frames * m);
    let mut residuals = Vec::with_capacity(frames * m);
    for f in 0..frames {
        let base = dstart + f * frame_bytes;
        for p in 0..m {
            let at = base + p * 4 * word;
            let rd = |k: usize| -> f64 {
                let o = at + k * word;
                if float {
                    r.f32(o).unwrap_or(f64::NAN)
                } else {
                    r.i16(o).map(|v| v as f64).unwrap_or(f64::NAN)
                }
            };
            let (x, y, z, w) = (rd(0), rd(1), rd(2), rd(3));
            // residual word: a float holding the integer (camera mask << 8 | residual)
            let w = if w.is_finite() { w.round().clamp(-32768.0, 32767.0) as i32 } else { -1 };
            // inf is no missing marker (that is a negative residual): an error, as in every input
            if w >= 0 && [x, y, z].iter().any(|c| c.is_infinite()) {
                let label = labels.get(p).map_or("?", String::as_str);
                return Err(err(format!(
                    "frame {f}, marker {label}: an infinite coordinate (a missing marker has a negative residual)"
                )));
            }
            let present =
                w >= 0 && x.is_finite() && y.is_finite() && z.is_finite() && !(x == 0.0 && y == 0.0 && z == 0.0);
            if present {
                points.push(Vec3::new(x, y, z) * (coord * units_scale_to_m));
                residuals.push(((w & 0xff) as f64 * abs_scale * units_scale_to_m) as f32);
            } else {
                points.push(Vec3::NAN);
                residuals.push(-1.0);
            }
        }
    }
    Ok(MarkerRecording {
        labels,
        descriptions,
        rate,
        frames,
        units_scale_to_m,
        point_scale: abs_scale,
        points,
        residuals,
        first_frame: first,
        origin: origin.to_string(),
        warnings,
    })
}

fn resolve_units(file: Option<Vec<String>>, user: Units, origin: &str, warnings: &mut Vec<Warning>) -> Result<f64> {
    let text = file.and_then(|v| v.into_iter().next()).unwrap_or_default();
    let parsed = match text.to_ascii_lowercase().as_str() {
        "millimetres" | "millimeters" => Some(Units::Mm),
        "centimetres" | "centimeters" => Some(Units::Cm),
        t => Units::parse_label(t),
    };
    match parsed {
        Some(u) if user != Units::M && user != u => {
            Err(Error::take(origin, format!("⟨units⟩ {} disagrees with the file's POINT:UNITS {text:?}", user.name())))
        }
        Some(u) => Ok(u.scale()),
        None if text.is_empty() => {
            warnings.push(reading(format!("{origin}: no POINT:UNITS; read as {} (⟨units⟩)", user.name())));
            Ok(user.scale())
        }
        None if user != Units::M => {
            warnings.push(reading(format!(
                "{origin}: POINT:UNITS {text:?} is not a known unit; read as {} (⟨units⟩)",
                user.name()
            )));
            Ok(user.scale())
        }
        None => Err(Error::take(origin, format!("POINT:UNITS {text:?} is not mm, cm, m or in: give ⟨units⟩"))),
    }
}

/// The `n` strings of `POINT:NAME`, continued by `NAME2`, `NAME3`, ...
/// (255 at most per parameter); empty strings where the file has fewer.
fn read_continued(params: &Params, base: &str, n: usize) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for k in 1.. {
        let name = if k == 1 { base.to_string() } else { format!("{base}{k}") };
        match params.get(&("POINT".to_string(), name)) {
            Some(p) => out.extend(p.strings()),
            None => break,
        }
        if out.len() >= n {
            break;
        }
    }
    out.truncate(n);
    out.resize(n, String::new());
    out
}

fn read_labels(
    params: &Params,
    n: usize,
    origin: &str,
    prefix: Prefix,
    warnings: &mut Vec<Warning>,
) -> Result<Vec<String>> {
    let mut labels = read_continued(params, "LABELS", n);
    let mut unnamed = 0;
    for (i, l) in labels.iter_mut().enumerate() {
        if l.is_empty() {
            *l = format!("point{}", i + 1);
            unnamed += 1;
        } else if prefix == Prefix::Strip {
            *l = strip_prefix(l).to_string();
        }
    }
    if unnamed > 0 {
        warnings.push(reading(format!("{origin}: {unnamed} point(s) without a label in POINT:LABELS, named point<N>")));
    }
    if prefix == Prefix::Strip {
        let mut seen: HashMap<&str, usize> = HashMap::new();
        for (i, l) in labels.iter().enumerate() {
            if let Some(j) = seen.insert(l.as_str(), i) {
                return Err(Error::take(
                    origin,
                    format!("points {} and {} are both {l:?} once their prefixes are stripped", j + 1, i + 1),
                ));
            }
        }
    }
    Ok(labels)
}

#[cfg(test)]
#[path = "c3d_tests.rs"]
mod tests;

/// A reading finding of the file.
fn reading(message: String) -> Warning {
    Warning::new(WarningKind::Reading, message)
}

/// C3D marker recordings: the template's marker clusters become sensors
/// ([`crate::io::cluster`]; docs/formats.md, "C3D").
pub struct C3d;

impl crate::io::Reader for C3d {
    fn name(&self) -> &'static str {
        "C3D"
    }
    fn extensions(&self) -> &'static [&'static str] {
        &["c3d"]
    }
    fn claims(&self, ext: &str, _: &crate::io::Request) -> bool {
        ext == "c3d"
    }
    fn read(&self, path: &Path, request: &crate::io::Request) -> Result<(crate::take::Take, crate::io::RecordingInfo)> {
        use crate::io::cluster::{clusters_to_take, ClusterOptions};
        if let Some(m) = request.column_map {
            return Err(Error::take(
                path.display().to_string(),
                format!("⟨column_map⟩ {} is for tracker CSV exports; a C3D file takes its sensors from the template's marker clusters", m.display()),
            ));
        }
        let rec = read_c3d(path, &C3dOptions::from(request.opts))?;
        let ct = clusters_to_take(&rec, request.template, &ClusterOptions::default())?;
        let units = rec.units();
        let info = crate::io::RecordingInfo {
            markers: Some(rec),
            clusters: ct.fits,
            ..crate::io::RecordingInfo::plain(crate::io::Format::C3d, units)
        };
        Ok((ct.take, info))
    }
}
