//! Writing C3D files (the format [`crate::io::c3d`] reads): Intel byte
//! order, floating-point 3-D points, no analog channels.
//!
//! Written by hand: the one Rust C3D writer on crates.io (`c3dio` 0.8)
//! writes a missing point's residual as `255` in float files (so readers
//! take it as present) and flags every integer point with a zero residual as
//! missing.
//!
//! Layout: the header (block 1), the parameter section (from block 2:
//! groups POINT, ANALOG, TRIAL, MANUFACTURER) and the data section (from
//! the block `POINT:DATA_START` names): per frame and point `x, y, z` and a
//! fourth word holding `camera mask << 8 | residual / |POINT:SCALE|`, all
//! 32-bit floats. A missing point is `0, 0, 0` with a fourth word of `-1`,
//! the format's own "invalid" mark.

use crate::maths::Vec3;
use crate::take::Units;
use std::io::Write;

/// The 3-D points of a C3D file to write.
pub struct C3dPoints<'a> {
    pub labels: &'a [String],
    /// `POINT:DESCRIPTIONS`, one per label.
    pub descriptions: &'a [String],
    /// `POINT:UNITS` of the coordinates and residuals.
    pub units: Units,
    /// Frames per second (`POINT:RATE`).
    pub rate: f64,
    /// The first frame's number (header word 4; 1 by convention).
    pub first_frame: usize,
    /// `frame * points + point`, in `units`; NaN = missing.
    pub points: &'a [Vec3],
    /// Residuals in `units`, same indexing; negative or NaN = missing.
    pub residuals: &'a [f32],
    /// `|POINT:SCALE|`: one step of the residual byte, in `units`.
    pub scale: f64,
}

const BLOCK: usize = 512;
/// At most this many strings per `LABELS`/`DESCRIPTIONS` parameter (its
/// count is one byte); more go on in `LABELS2`, `LABELS3`, ...
const PER_PARAM: usize = 255;

/// Why a recording cannot be written as C3D.
pub fn check(c: &C3dPoints) -> std::result::Result<(), String> {
    let n = c.labels.len();
    if n == 0 || n > 65535 {
        return Err(format!("a C3D file holds 1 to 65535 points, not {n}"));
    }
    if c.descriptions.len() != n || c.points.len() % n != 0 || c.residuals.len() != c.points.len() {
        return Err("labels, descriptions, points and residuals do not match".into());
    }
    if let Some(l) = c.labels.iter().find(|l| l.is_empty() || l.len() > 255) {
        return Err(format!("C3D point label {l:?}: expected 1 to 255 bytes"));
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !positive(c.rate) || !positive(c.scale) || c.first_frame == 0 {
        return Err("rate, scale and first frame must be positive".into());
    }
    Ok(())
}

/// Writes the file into `w`: header and parameters, then the frames in
/// blocks. Call [`check`] first (this panics on what it refuses).
pub fn stream(c: &C3dPoints, w: &mut dyn Write) -> std::io::Result<()> {
    let n = c.labels.len();
    let frames = c.points.len() / n;
    let mut params = parameters(c, frames, 0);
    // the data start depends on the parameters' size, which holds it: the
    // second pass writes the same number of bytes
    let blocks = params.len().div_ceil(BLOCK);
    params = parameters(c, frames, 2 + blocks);
    params.resize(blocks * BLOCK, 0);
    params[2] = blocks as u8;
    w.write_all(&header(c, frames, 2 + blocks))?;
    w.write_all(&params)?;
    let mut buf = Vec::with_capacity(1024 * n * 16);
    let mut written = 0usize;
    for f in 0..frames {
        for k in 0..n {
            let i = f * n + k;
            let (p, r) = (c.points[i], c.residuals[i]);
            let present = p.is_finite() && r.is_finite() && r >= 0.0;
            let (xyz, word) = if present {
                let byte = (r as f64 / c.scale).round().clamp(0.0, 255.0);
                ([p.x as f32, p.y as f32, p.z as f32], byte as f32)
            } else {
                ([0.0; 3], -1.0)
            };
            for v in [xyz[0], xyz[1], xyz[2], word] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        if buf.len() >= 1 << 20 {
            w.write_all(&buf)?;
            written += buf.len();
            buf.clear();
        }
    }
    written += buf.len();
    buf.resize(buf.len() + (BLOCK - written % BLOCK) % BLOCK, 0);
    w.write_all(&buf)
}

/// The header (block 1).
fn header(c: &C3dPoints, frames: usize, data_start: usize) -> Vec<u8> {
    let mut h = vec![0u8; BLOCK];
    let mut word = |k: usize, v: u16| h[2 * (k - 1)..2 * k].copy_from_slice(&v.to_le_bytes());
    word(2, c.labels.len() as u16);
    word(3, 0); // analog measurements per frame
    word(4, c.first_frame.min(65535) as u16);
    word(5, (c.first_frame + frames - 1).min(65535) as u16);
    word(6, 10); // largest gap interpolated by the capture software
    word(9, data_start.min(65535) as u16);
    word(10, 0); // analog samples per frame
    h[0] = 2; // the parameter section's first block
    h[1] = 0x50;
    h[12..16].copy_from_slice(&(-(c.scale as f32)).to_le_bytes());
    h[20..24].copy_from_slice(&(c.rate as f32).to_le_bytes());
    h
}

/// Groups and parameters, in the order they are written.
struct Section {
    out: Vec<u8>,
    /// Where the last record's "next" offset lies (set to 0 at the end).
    last_next: Option<usize>,
}

impl Section {
    fn record(&mut self, id: i8, name: &str, body: &[u8]) {
        let at = self.out.len();
        self.out.push(name.len() as u8);
        self.out.push(id as u8);
        self.out.extend_from_slice(name.as_bytes());
        let next = (2 + body.len()) as u16;
        self.last_next = Some(self.out.len());
        self.out.extend_from_slice(&next.to_le_bytes());
        self.out.extend_from_slice(body);
        debug_assert_eq!(self.out.len() - at, 2 + name.len() + 2 + body.len());
    }
    fn group(&mut self, id: u8, name: &str, desc: &str) {
        let mut body = vec![desc.len() as u8];
        body.extend_from_slice(desc.as_bytes());
        self.record(-(id as i8), name, &body);
    }
    fn param(&mut self, group: u8, name: &str, kind: i8, dims: &[usize], data: &[u8], desc: &str) {
        let mut body = vec![kind as u8, dims.len() as u8];
        body.extend(dims.iter().map(|&d| d as u8));
        body.extend_from_slice(data);
        body.push(desc.len() as u8);
        body.extend_from_slice(desc.as_bytes());
        self.record(group as i8, name, &body);
    }
    fn int(&mut self, group: u8, name: &str, values: &[i16], desc: &str) {
        let data: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let dims: &[usize] = if values.len() == 1 { &[] } else { &[values.len()] };
        self.param(group, name, 2, dims, &data, desc);
    }
    fn float(&mut self, group: u8, name: &str, v: f32, desc: &str) {
        self.param(group, name, 4, &[], &v.to_le_bytes(), desc);
    }
    fn text(&mut self, group: u8, name: &str, s: &str, desc: &str) {
        self.param(group, name, -1, &[s.len()], s.as_bytes(), desc);
    }
    /// An array of strings, padded with spaces to the longest.
    fn texts(&mut self, group: u8, name: &str, items: &[String], desc: &str) {
        let len = items.iter().map(|s| s.len()).max().unwrap_or(0).max(1);
        let mut data = Vec::with_capacity(len * items.len());
        for s in items {
            data.extend_from_slice(s.as_bytes());
            data.resize(data.len() + len - s.len(), b' ');
        }
        self.param(group, name, -1, &[len, items.len()], &data, desc);
    }
}

/// A description cut to the 255 bytes a C3D string dimension can hold (at a
/// character boundary).
fn fit255(s: &str) -> String {
    let mut end = s.len().min(255);
    while !s.is_char_boundary(end) {
        end -= 1;
    }
    s[..end].to_string()
}

fn parameters(c: &C3dPoints, frames: usize, data_start: usize) -> Vec<u8> {
    let n = c.labels.len();
    let mut s = Section { out: vec![0x01, 0x50, 0, 84], last_next: None };
    s.group(1, "POINT", "3-D point parameters");
    s.int(1, "USED", &[n as u16 as i16], "number of points");
    // NOTE: a 16-bit count up to 32767; a float beyond (as large files do)
    if frames <= 32767 {
        s.int(1, "FRAMES", &[frames as i16], "number of frames");
    } else {
        s.float(1, "FRAMES", frames as f32, "number of frames");
    }
    s.int(1, "DATA_START", &[data_start.min(32767) as i16], "first block of the data section");
    s.float(1, "SCALE", -(c.scale as f32), "negative: floating-point data; residual step");
    s.float(1, "RATE", c.rate as f32, "frames per second");
    s.text(1, "UNITS", c.units.name(), "length units");
    let descriptions: Vec<String> = c.descriptions.iter().map(|d| fit255(d)).collect();
    for (k, chunk) in c.labels.chunks(PER_PARAM).enumerate() {
        let name = if k == 0 { "LABELS".to_string() } else { format!("LABELS{}", k + 1) };
        s.texts(1, &name, chunk, "point labels");
    }
    for (k, chunk) in descriptions.chunks(PER_PARAM).enumerate() {
        let name = if k == 0 { "DESCRIPTIONS".to_string() } else { format!("DESCRIPTIONS{}", k + 1) };
        s.texts(1, &name, chunk, "point descriptions");
    }
    s.group(2, "ANALOG", "analog data parameters");
    s.int(2, "USED", &[0], "number of analog channels");
    s.float(2, "RATE", c.rate as f32, "analog samples per second");
    s.group(3, "TRIAL", "trial parameters");
    let field = |v: usize| [(v & 0xffff) as u16 as i16, ((v >> 16) & 0xffff) as u16 as i16];
    s.int(3, "ACTUAL_START_FIELD", &field(c.first_frame), "first frame (low word, high word)");
    s.int(3, "ACTUAL_END_FIELD", &field(c.first_frame + frames - 1), "last frame (low word, high word)");
    s.group(4, "MANUFACTURER", "the software that wrote the file");
    s.text(4, "COMPANY", "bodycal", "");
    s.text(4, "SOFTWARE", "bodycal", "");
    s.text(4, "VERSION_LABEL", env!("CARGO_PKG_VERSION"), "");
    if let Some(at) = s.last_next {
        s.out[at..at + 2].copy_from_slice(&0u16.to_le_bytes());
    }
    s.out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::c3d::{parse_c3d, C3dOptions};

    fn labels(n: usize) -> Vec<String> {
        (0..n).map(|i| format!("m{i}")).collect()
    }

    fn write(c: &C3dPoints) -> Vec<u8> {
        check(c).unwrap();
        let mut out = Vec::new();
        stream(c, &mut out).unwrap();
        out
    }

    #[test]
    fn reads_back_with_missing_points_and_long_label_lists() {
        // 300 points: LABELS and LABELS2; frame 1 of point 7 missing
        let n = 300;
        let frames = 4;
        let labels = labels(n);
        let descriptions: Vec<String> = (0..n).map(|i| format!("point number {i}")).collect();
        let points: Vec<Vec3> = (0..frames * n)
            .map(|i| if i == n + 7 { Vec3::NAN } else { Vec3::new(i as f64, -0.5 * i as f64, 1000.25) })
            .collect();
        let residuals = vec![0.3f32; points.len()];
        let c = C3dPoints {
            labels: &labels,
            descriptions: &descriptions,
            units: Units::Mm,
            rate: 150.0,
            first_frame: 11,
            points: &points,
            residuals: &residuals,
            scale: 0.1,
        };
        let bytes = write(&c);
        assert_eq!(bytes.len() % 512, 0);
        let rec = parse_c3d(&bytes, "t.c3d", &C3dOptions::default()).unwrap();
        assert!(rec.warnings.is_empty(), "{:?}", rec.warnings);
        assert_eq!((rec.labels.clone(), rec.descriptions.clone()), (labels, descriptions));
        assert_eq!((rec.frames, rec.rate, rec.first_frame, rec.units()), (frames, 150.0, 11, Units::Mm));
        assert!((rec.point_scale - 0.1).abs() < 1e-7);
        for (i, (p, q)) in points.iter().zip(&rec.points).enumerate() {
            if i == n + 7 {
                assert!(q.is_nan() && rec.residuals[i] == -1.0);
            } else {
                assert!((*p * 0.001 - *q).length() < 1e-9, "{i}: {p} {q}");
                assert!((rec.residuals[i] - 0.0003).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn many_frames_use_a_float_count() {
        let labels = labels(1);
        let d = vec![String::new()];
        let points: Vec<Vec3> = (0..70_000).map(|i| Vec3::splat(i as f64 + 1.0)).collect();
        let residuals = vec![0.0f32; points.len()];
        let c = C3dPoints {
            labels: &labels,
            descriptions: &d,
            units: Units::M,
            rate: 1000.0,
            first_frame: 1,
            points: &points,
            residuals: &residuals,
            scale: 0.001,
        };
        let rec = parse_c3d(&write(&c), "t.c3d", &C3dOptions::default()).unwrap();
        assert_eq!(rec.frames, 70_000);
        assert_eq!(rec.point(69_999, 0), Vec3::splat(70_000.0));
    }

    #[test]
    fn refuses_what_it_cannot_write() {
        let labels = vec![String::new()];
        let d = vec![String::new()];
        let c = C3dPoints {
            labels: &labels,
            descriptions: &d,
            units: Units::M,
            rate: 100.0,
            first_frame: 1,
            points: &[Vec3::ZERO],
            residuals: &[0.0],
            scale: 1.0,
        };
        assert!(check(&c).unwrap_err().contains("label"));
    }
}
