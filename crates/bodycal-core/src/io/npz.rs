//! Takes as NumPy `.npz` archives (docs/formats.md "Take, NPZ").
//!
//! An archive holds `positions (F,S,3)`, either `rotations (F,S,3,3)`
//! (row-major, sensor-local to world) or `quaternions (F,S,4)` (scalar first,
//! `w, x, y, z`), `sensors (S,)` as a fixed-width unicode array, a scalar `fps`
//! and optionally a `units` string and a `drift_free` flag (a boolean or
//! 0/1: the positions of a system that does not drift). A missing sample is
//! NaN.
//!
//! The `.npy` members are parsed by hand because ndarray-npy cannot read
//! numpy's fixed-width unicode (`<U`) arrays. Object (pickled) arrays are
//! refused. Every slice of the input is bounds-checked: no byte sequence
//! makes the reader panic.

use crate::error::{Error, Result};
use crate::io::ReadOptions;
use crate::maths::{Mat3, Vec3};
use crate::take::{mat_to_wxyz, Take, Units};
use std::io::{Read, Seek, Write};
use std::path::Path;

/// Reads a take from a `.npz` archive (docs/formats.md "Take, NPZ").
///
/// Positions are scaled to metres by the file's `units` (or `opts.units` when
/// the file has none; both given and different is an error); `opts.fps`
/// overrides the file's `fps`.
pub fn read_npz(path: &Path, opts: &ReadOptions) -> Result<Take> {
    read_npz_with_units(path, opts).map(|(t, _)| t)
}

/// [`read_npz`] and the units the file's positions were in.
pub fn read_npz_with_units(path: &Path, opts: &ReadOptions) -> Result<(Take, Units)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    read_archive(std::io::BufReader::new(file), &path.display().to_string(), opts)
}

fn read_archive<R: Read + Seek>(reader: R, origin: &str, opts: &ReadOptions) -> Result<(Take, Units)> {
    let bad = |m: String| Error::take(origin, m);
    let mut zip = zip::ZipArchive::new(reader).map_err(|e| bad(format!("not a zip archive ({e})")))?;
    let held = zip.file_names().map(str::to_string).collect::<Vec<_>>().join(", ");
    let missing = |name: &str| bad(format!("missing array {name:?} (the archive holds: {held})"));
    let mut load = |name: &str| -> Result<Option<Array>> {
        let entry = format!("{name}.npy");
        let bytes = match zip.by_name(&entry) {
            Ok(mut f) => read_entry(&mut f).map_err(|e| bad(format!("cannot read {entry}: {e}")))?,
            Err(zip::result::ZipError::FileNotFound) => return Ok(None),
            Err(e) => return Err(bad(format!("cannot read {entry}: {e}"))),
        };
        parse_npy(&entry, &bytes).map(Some).map_err(bad)
    };

    let positions = load("positions")?.ok_or_else(|| missing("positions"))?;
    let pshape = positions.shape.clone();
    let (frames, n_sensors) = match pshape[..] {
        [f, s, 3] => (f, s),
        _ => return Err(bad(format!("positions: expected shape (frames, sensors, 3), got {}", shape_str(&pshape)))),
    };
    let positions = positions.nums("positions").map_err(bad)?;
    let rotations = load("rotations")?;
    let quaternions = load("quaternions")?;
    let sensors = load("sensors")?.ok_or_else(|| missing("sensors"))?;
    if sensors.shape.len() != 1 {
        return Err(bad(format!("sensors: expected shape (sensors,), got {}", shape_str(&sensors.shape))));
    }
    let sensors = sensors.strs("sensors").map_err(bad)?;
    if sensors.len() != n_sensors {
        return Err(bad(format!("sensors has {} labels but positions has {n_sensors} sensors", sensors.len())));
    }
    let file_fps = match load("fps")? {
        Some(a) => Some(a.scalar_num("fps").map_err(bad)?),
        None => None,
    };
    let fps = opts.fps.or(file_fps).ok_or_else(|| missing("fps"))?;
    let units = match load("units")? {
        None => opts.units,
        Some(a) => {
            let text = a.scalar_str("units").map_err(bad)?;
            let u = Units::parse_label(&text)
                .ok_or_else(|| bad(format!("units: unknown units {text:?} (expected m, cm, mm or in)")))?;
            if opts.units != Units::M && opts.units != u {
                return Err(bad(format!("units conflict: file says {}, ⟨units⟩ says {}", u.name(), opts.units.name())));
            }
            u
        }
    };
    // an optical recording's mark (written for a C3D's marker clusters, a
    // column map's `drift = false`): step 1's `--offsets auto` fits none
    let drift_free = match load("drift_free")? {
        None => false,
        Some(a) => a.scalar_flag("drift_free").map_err(bad)?,
    };
    let scale = units.scale();
    let positions: Vec<Vec3> = positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2]) * scale).collect();

    let want = |a: &Array, name: &str, tail: &[usize]| -> Result<()> {
        if a.shape.len() == 2 + tail.len() && a.shape[..2] == [frames, n_sensors] && a.shape[2..] == *tail {
            return Ok(());
        }
        let t: Vec<String> = tail.iter().map(|d| d.to_string()).collect();
        Err(bad(format!(
            "{name}: expected shape ({frames}, {n_sensors}, {}) to match positions, got {}",
            t.join(", "),
            shape_str(&a.shape)
        )))
    };
    let read = match (rotations, quaternions) {
        (Some(_), Some(_)) => Err(bad("both rotations and quaternions given (keep one)".into())),
        (None, None) => Err(bad(format!("missing array \"rotations\" or \"quaternions\" (the archive holds: {held})"))),
        (None, Some(q)) => {
            want(&q, "quaternions", &[4])?;
            let q = q.nums("quaternions").map_err(bad)?;
            let q: Vec<[f64; 4]> = q.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
            crate::io::csv::from_quaternions_in_order(sensors, fps, positions, q, origin, opts).map(|t| (t, units))
        }
        (Some(r), None) => {
            want(&r, "rotations", &[3, 3])?;
            let r = r.nums("rotations").map_err(bad)?;
            // row-major R[i][j] read as columns gives Rᵀ
            let mats: Vec<Mat3> = r.chunks_exact(9).map(|c| Mat3::from_cols_slice(c).transpose()).collect();
            Ok((crate::io::arrays::take_from_rotations(sensors, fps, positions, mats, origin)?, units))
        }
    };
    read.map(|(mut take, units)| {
        take.drift_free = drift_free;
        (take, units)
    })
}

/// Writes a take as `.npz` (positions in metres, scalar-first quaternions with
/// `w >= 0`, NaN for missing samples), atomically: to a temporary file in the
/// same directory, then renamed over `path`.
pub fn write_npz(take: &Take, path: &Path) -> Result<()> {
    let (f, s) = (take.frames, take.n_sensors());
    if take.positions.len() != f * s || take.quats.len() != f * s {
        return Err(Error::Internal(format!("{}: take arrays do not hold {f} frames of {s} sensors", take.origin)));
    }
    let (mut pos, mut quat) = (Vec::with_capacity(f * s * 24), Vec::with_capacity(f * s * 32));
    for (p, r) in take.positions.iter().zip(take.quats.iter().map(|&q| crate::maths::Mat3::from_quat(q))) {
        let valid = p.is_finite() && r.is_finite();
        let p = if valid { p.to_array() } else { [f64::NAN; 3] };
        let q = if valid { mat_to_wxyz(&r) } else { [f64::NAN; 4] };
        p.iter().for_each(|x| pos.extend_from_slice(&x.to_le_bytes()));
        q.iter().for_each(|x| quat.extend_from_slice(&x.to_le_bytes()));
    }
    let width = take.sensors.iter().map(|l| l.chars().count()).max().unwrap_or(0).max(1);
    let mut labels = Vec::with_capacity(s * width * 4);
    for l in &take.sensors {
        let codes = l.chars().map(u32::from).chain(std::iter::repeat(0)).take(width);
        codes.for_each(|u| labels.extend_from_slice(&u.to_le_bytes()));
    }
    let mut entries = vec![
        ("positions", encode_npy("<f8", &[f, s, 3], &pos)),
        ("quaternions", encode_npy("<f8", &[f, s, 4], &quat)),
        ("sensors", encode_npy(&format!("<U{width}"), &[s], &labels)),
        ("fps", encode_npy("<f8", &[], &take.fps.to_le_bytes())),
        ("units", encode_npy("<U1", &[], &u32::from('m').to_le_bytes())),
    ];
    if take.drift_free {
        entries.push(("drift_free", encode_npy("|b1", &[], &[1u8])));
    }
    let name = path.file_name().map_or("take.npz".into(), |n| n.to_string_lossy().into_owned());
    static COUNTER: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let tmp = path.with_file_name(format!(".{name}.{}-{n}.tmp", std::process::id()));
    let result = (|| -> std::io::Result<()> {
        let file = write_archive(std::fs::File::create(&tmp)?, &entries)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::io(path, e)
    })
}

/// Writes `name.npy` entries (deflated, like `np.savez_compressed`).
fn write_archive<W: Write + Seek>(w: W, entries: &[(&str, Vec<u8>)]) -> zip::result::ZipResult<W> {
    let mut zip = zip::ZipWriter::new(w);
    for (name, bytes) in entries {
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .large_file(bytes.len() as u64 >= u32::MAX as u64);
        zip.start_file(format!("{name}.npy"), opts)?;
        zip.write_all(bytes)?;
    }
    zip.finish()
}

/// A `.npy` file: C-order data (little endian) behind a version 1.0 header
/// padded to a multiple of 64 bytes (2.0 if the header outgrows a u16).
fn encode_npy(descr: &str, shape: &[usize], data: &[u8]) -> Vec<u8> {
    let dict = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}", shape_str(shape));
    let (major, prefix) = if dict.len() + 80 < u16::MAX as usize { (1u8, 10) } else { (2, 12) };
    let hlen = (prefix + dict.len() + 1).div_ceil(64) * 64 - prefix;
    let mut out = b"\x93NUMPY".to_vec();
    out.extend_from_slice(&[major, 0]);
    match major {
        1 => out.extend_from_slice(&(hlen as u16).to_le_bytes()),
        _ => out.extend_from_slice(&(hlen as u32).to_le_bytes()),
    }
    out.extend_from_slice(format!("{dict:<w$}\n", w = hlen - 1).as_bytes());
    out.extend_from_slice(data);
    out
}

/// A shape as Python prints a tuple: `()`, `(3,)`, `(2, 4)`.
fn shape_str(shape: &[usize]) -> String {
    match shape {
        [d] => format!("({d},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// One parsed `.npy` array, its elements in C order.
#[derive(Debug)]
struct Array {
    descr: String,
    shape: Vec<usize>,
    data: Data,
}

#[derive(Debug, PartialEq)]
enum Data {
    /// Floats and integers, as f64.
    Num(Vec<f64>),
    /// `U` or `S` strings, trailing NULs stripped.
    Str(Vec<String>),
    /// Booleans (`|b1`): read only where a member is a flag.
    Bool(Vec<bool>),
}

impl Array {
    fn nums(self, name: &str) -> std::result::Result<Vec<f64>, String> {
        match self.data {
            Data::Num(v) => Ok(v),
            Data::Str(_) | Data::Bool(_) => Err(format!("{name}: expected a numeric array, got dtype {}", self.descr)),
        }
    }
    fn strs(self, name: &str) -> std::result::Result<Vec<String>, String> {
        match self.data {
            Data::Str(v) => Ok(v),
            Data::Num(_) | Data::Bool(_) => {
                Err(format!("{name}: expected a unicode string array, got dtype {}", self.descr))
            }
        }
    }
    fn scalar_num(self, name: &str) -> std::result::Result<f64, String> {
        let shape = shape_str(&self.shape);
        match self.nums(name)?[..] {
            [x] => Ok(x),
            _ => Err(format!("{name}: expected a scalar, got shape {shape}")),
        }
    }
    /// A scalar flag: a boolean, or a number 0 or 1.
    fn scalar_flag(self, name: &str) -> std::result::Result<bool, String> {
        let shape = shape_str(&self.shape);
        match (&self.data, self.shape.iter().product::<usize>()) {
            (Data::Bool(v), 1) => Ok(v[0]),
            (Data::Bool(_), _) => Err(format!("{name}: expected a scalar, got shape {shape}")),
            _ => {
                let x = self.scalar_num(name)?;
                if x == 0.0 || x == 1.0 {
                    Ok(x == 1.0)
                } else {
                    Err(format!("{name}: expected true or false (or 0 or 1), got {x}"))
                }
            }
        }
    }
    fn scalar_str(self, name: &str) -> std::result::Result<String, String> {
        let shape = shape_str(&self.shape);
        match &mut self.strs(name)?[..] {
            [x] => Ok(std::mem::take(x)),
            _ => Err(format!("{name}: expected a single string, got shape {shape}")),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Float,
    Int,
    UInt,
    Bool,
    Unicode,
    Bytes,
}

/// Element type of a `descr` like `<f8`, `>U6` or `|S4`: kind, bytes per element, big endian.
fn parse_descr(descr: &str) -> std::result::Result<(Kind, usize, bool), String> {
    let (order, rest) = match descr.chars().next() {
        Some(c @ ('<' | '>' | '|' | '=')) => (c, &descr[1..]),
        _ => ('=', descr),
    };
    let big = order == '>' || (order == '=' && cfg!(target_endian = "big"));
    if rest.starts_with('O') {
        return Err("object arrays are refused (pickled data); save sensors as a fixed-width unicode \
                    array, e.g. np.array(labels, dtype=str)"
            .into());
    }
    let n: Option<usize> = rest.get(1..).and_then(|n| n.parse().ok());
    match (rest.chars().next(), n) {
        (Some('f'), Some(n @ (2 | 4 | 8))) => Ok((Kind::Float, n, big)),
        (Some('i'), Some(n @ (1 | 2 | 4 | 8))) => Ok((Kind::Int, n, big)),
        (Some('u'), Some(n @ (1 | 2 | 4 | 8))) => Ok((Kind::UInt, n, big)),
        (Some('b'), Some(1)) => Ok((Kind::Bool, 1, big)),
        (Some('U'), Some(n @ 1..)) => n.checked_mul(4).map(|b| (Kind::Unicode, b, big)).ok_or("dtype too wide".into()),
        (Some('S'), Some(n @ 1..)) => Ok((Kind::Bytes, n, big)),
        _ => Err(format!("unsupported dtype {descr:?} (expected <f8, <f4, <f2, an integer or <U strings)")),
    }
}

/// An IEEE 754 half-precision number (numpy's float16), exactly.
fn half(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = i32::from((h >> 10) & 0x1f);
    let frac = f64::from(h & 0x3ff);
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

/// The largest `.npy` header read (bytes; numpy writes under 200).
const MAX_NPY_HEADER: usize = 1 << 20;

/// An entry's bytes, inflated as they are read: the `.npy` header first,
/// then at most the data its shape and dtype declare and one byte more (so
/// [`parse_npy`] refuses an entry longer than declared without the rest
/// ever being inflated). Memory is bounded by the declared size, not by
/// what a compressed entry would inflate to.
fn read_entry(f: &mut impl Read) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    f.by_ref().take(12).read_to_end(&mut bytes)?;
    let hlen = match bytes.get(6) {
        Some(1) if bytes.len() >= 10 => u16::from_le_bytes([bytes[8], bytes[9]]) as usize + 10,
        Some(2 | 3) if bytes.len() >= 12 => {
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize + 12
        }
        // not a .npy prefix: what was read is enough for parse_npy to say so
        _ => return Ok(bytes),
    };
    if hlen > MAX_NPY_HEADER {
        return Err(std::io::Error::other(format!("its .npy header declares {hlen} bytes (at most {MAX_NPY_HEADER})")));
    }
    let have = bytes.len() as u64;
    f.by_ref().take((hlen as u64).saturating_sub(have)).read_to_end(&mut bytes)?;
    let Some(nbytes) = declared_bytes(&bytes) else { return Ok(bytes) };
    let rest = (hlen as u64 + nbytes as u64).saturating_sub(bytes.len() as u64) + 1;
    bytes.reserve(rest.min(1 << 26) as usize);
    f.take(rest).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// The data bytes a `.npy` header (`b`: the file up to the header's end)
/// declares, if the header parses.
fn declared_bytes(b: &[u8]) -> Option<usize> {
    let start = if b.get(6) == Some(&1) { 10 } else { 12 };
    let text: String = b.get(start..)?.iter().map(|&c| c as char).collect();
    let (descr, _, shape) = parse_header(&text).ok()?;
    let (_, size, _) = parse_descr(&descr).ok()?;
    shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d))?.checked_mul(size)
}

/// Parses a whole `.npy` file; messages name `entry` (e.g. `positions.npy`).
fn parse_npy(entry: &str, b: &[u8]) -> std::result::Result<Array, String> {
    let truncated = || format!("truncated {entry}");
    if b.get(..6).ok_or_else(truncated)? != b"\x93NUMPY" {
        return Err(format!("{entry} is not a .npy array (bad magic)"));
    }
    let (hlen, start) = match b.get(6).ok_or_else(truncated)? {
        1 => (b.get(8..10).map(|l| u16::from_le_bytes([l[0], l[1]]) as usize), 10),
        2 | 3 => (b.get(8..12).map(|l| u32::from_le_bytes([l[0], l[1], l[2], l[3]]) as usize), 12),
        v => return Err(format!("{entry}: unsupported .npy format version {v}")),
    };
    let end = hlen.ok_or_else(truncated)?.checked_add(start).ok_or_else(truncated)?;
    let header = b.get(start..end).ok_or_else(truncated)?;
    let body = b.get(end..).ok_or_else(truncated)?;
    let text = match b.get(6) {
        Some(3) => String::from_utf8(header.to_vec()).map_err(|_| format!("{entry}: header is not UTF-8"))?,
        _ => header.iter().map(|&c| c as char).collect(), // latin-1
    };
    let (descr, fortran, shape) = parse_header(&text).map_err(|e| format!("{entry}: {e}"))?;
    let (kind, size, big) = parse_descr(&descr).map_err(|e| format!("{entry}: {e}"))?;
    let count = shape.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
    let nbytes = count.and_then(|c| c.checked_mul(size)).ok_or_else(|| format!("{entry}: shape too large"))?;
    if body.len() < nbytes {
        return Err(format!("truncated {entry} (data needs {nbytes} bytes, has {})", body.len()));
    }
    if body.len() > nbytes {
        return Err(format!(
            "{entry}: longer than the {nbytes} bytes of data its shape {} declares",
            shape_str(&shape)
        ));
    }
    let items = body.chunks_exact(size);
    let mut data = match kind {
        Kind::Float if size == 2 => Data::Num(items.map(|c| half(u16::from_le_bytes(word(c, big)))).collect()),
        Kind::Float if size == 4 => Data::Num(items.map(|c| f32::from_le_bytes(word(c, big)) as f64).collect()),
        Kind::Float => Data::Num(items.map(|c| f64::from_le_bytes(word(c, big))).collect()),
        Kind::Int | Kind::UInt => Data::Num(items.map(|c| int(c, big, kind == Kind::Int)).collect()),
        Kind::Bool => Data::Bool(items.map(|c| c[0] != 0).collect()),
        Kind::Unicode => Data::Str(
            items
                .map(|c| c.chunks_exact(4).map(|u| char::from_u32(u32::from_le_bytes(word(u, big)))).collect())
                .map(|s: Option<String>| s.map(|s| s.trim_end_matches('\0').to_string()))
                .collect::<Option<_>>()
                .ok_or_else(|| format!("{entry}: invalid unicode code point"))?,
        ),
        Kind::Bytes => Data::Str(
            items
                .map(|c| String::from_utf8(c.to_vec()).map(|s| s.trim_end_matches('\0').to_string()).ok())
                .collect::<Option<_>>()
                .ok_or_else(|| format!("{entry}: byte strings are not UTF-8"))?,
        ),
    };
    if fortran && shape.len() > 1 {
        let bug = || format!("{entry}: internal error reordering a Fortran-order array");
        data = match data {
            Data::Num(v) => Data::Num(fortran_to_c(&v, &shape).ok_or_else(bug)?),
            Data::Str(v) => Data::Str(fortran_to_c(&v, &shape).ok_or_else(bug)?),
            Data::Bool(v) => Data::Bool(fortran_to_c(&v, &shape).ok_or_else(bug)?),
        };
    }
    Ok(Array { descr, shape, data })
}

/// The first `N` bytes of `c` in little-endian order.
fn word<const N: usize>(c: &[u8], big: bool) -> [u8; N] {
    let mut a = [0u8; N];
    a.iter_mut().zip(c).for_each(|(d, s)| *d = *s);
    if big {
        a.reverse();
    }
    a
}

/// A 1- to 8-byte integer as f64.
fn int(c: &[u8], big: bool, signed: bool) -> f64 {
    let fold = |v: u64, b: &u8| (v << 8) | u64::from(*b);
    let v = if big { c.iter().fold(0, fold) } else { c.iter().rev().fold(0, fold) };
    let shift = 64 - 8 * c.len().clamp(1, 8) as u32;
    if signed {
        (((v << shift) as i64) >> shift) as f64
    } else {
        v as f64
    }
}

/// Column-major elements reordered to row-major (C) order.
fn fortran_to_c<T: Clone>(v: &[T], shape: &[usize]) -> Option<Vec<T>> {
    let mut strides = Vec::with_capacity(shape.len());
    shape.iter().fold(1usize, |s, &d| {
        strides.push(s);
        s.saturating_mul(d)
    });
    let mut idx = vec![0usize; shape.len()];
    let mut out = Vec::with_capacity(v.len());
    for _ in 0..v.len() {
        let off: usize = idx.iter().zip(&strides).map(|(i, s)| i * s).sum();
        out.push(v.get(off)?.clone());
        for (i, &d) in idx.iter_mut().zip(shape).rev() {
            *i += 1;
            if *i < d {
                break;
            }
            *i = 0;
        }
    }
    Some(out)
}

/// The Python literals a `.npy` header uses.
#[derive(Debug)]
enum Lit {
    Str(String),
    Bool(bool),
    Int(usize),
    None,
    Seq(Vec<Lit>),
    Dict(Vec<(Lit, Lit)>),
}

/// Reads the header dict: `descr`, `fortran_order`, `shape`.
fn parse_header(text: &str) -> std::result::Result<(String, bool, Vec<usize>), String> {
    let mut p = Lexer { c: text.chars().collect(), i: 0, depth: 0 };
    let Lit::Dict(pairs) = p.value()? else {
        return Err("header is not a dict".into());
    };
    p.ws();
    if p.i < p.c.len() {
        return Err("unexpected text after the header dict".into());
    }
    let get = |key: &str| {
        let hit = pairs.iter().find(|(k, _)| matches!(k, Lit::Str(s) if s == key));
        hit.map(|(_, v)| v).ok_or(format!("header lacks {key:?}"))
    };
    let descr = match get("descr")? {
        Lit::Str(s) => s.clone(),
        Lit::Seq(_) => return Err("structured dtypes are not supported".into()),
        _ => return Err("header 'descr' is not a string".into()),
    };
    let Lit::Bool(fortran) = get("fortran_order")? else {
        return Err("header 'fortran_order' is not True/False".into());
    };
    let Lit::Seq(dims) = get("shape")? else {
        return Err("header 'shape' is not a tuple".into());
    };
    let shape = dims.iter().map(|d| match d {
        Lit::Int(n) => Ok(*n),
        _ => Err("header 'shape' holds a non-integer".to_string()),
    });
    Ok((descr, *fortran, shape.collect::<std::result::Result<_, _>>()?))
}

struct Lexer {
    c: Vec<char>,
    i: usize,
    depth: usize,
}

impl Lexer {
    fn peek(&self) -> Option<char> {
        self.c.get(self.i).copied()
    }
    fn ws(&mut self) {
        while self.peek().is_some_and(char::is_whitespace) {
            self.i += 1;
        }
    }
    fn eat(&mut self, ch: char) -> bool {
        self.ws();
        let hit = self.peek() == Some(ch);
        self.i += usize::from(hit);
        hit
    }
    fn value(&mut self) -> std::result::Result<Lit, String> {
        self.ws();
        match self.peek() {
            Some(q @ ('\'' | '"')) => {
                self.i += 1;
                let mut s = String::new();
                loop {
                    match self.peek() {
                        None => return Err("unterminated string in the header".into()),
                        Some(c) if c == q => break,
                        Some('\\') => self.i += 1, // keep the escaped character literally
                        Some(_) => {}
                    }
                    s.extend(self.peek());
                    self.i += 1;
                }
                self.i += 1;
                Ok(Lit::Str(s))
            }
            Some(open @ ('(' | '[' | '{')) => {
                self.i += 1;
                self.depth += 1;
                if self.depth > 8 {
                    return Err("header nests too deeply".into());
                }
                let close = match open {
                    '(' => ')',
                    '[' => ']',
                    _ => '}',
                };
                let (mut items, mut pairs) = (Vec::new(), Vec::new());
                while !self.eat(close) {
                    let v = self.value()?;
                    if open == '{' {
                        if !self.eat(':') {
                            return Err("expected ':' in the header dict".into());
                        }
                        pairs.push((v, self.value()?));
                    } else {
                        items.push(v);
                    }
                    if !self.eat(',') && self.peek() != Some(close) {
                        return Err(format!("expected ',' or '{close}' in the header"));
                    }
                }
                self.depth -= 1;
                Ok(if open == '{' { Lit::Dict(pairs) } else { Lit::Seq(items) })
            }
            Some(c) if c.is_ascii_digit() => {
                let mut n = 0usize;
                while let Some(d) = self.peek().and_then(|c| c.to_digit(10)) {
                    n = n.checked_mul(10).and_then(|n| n.checked_add(d as usize)).ok_or("header number too large")?;
                    self.i += 1;
                }
                self.i += usize::from(self.peek() == Some('L')); // Python 2 long
                Ok(Lit::Int(n))
            }
            Some(c) if c.is_alphabetic() => {
                let start = self.i;
                while self.peek().is_some_and(char::is_alphanumeric) {
                    self.i += 1;
                }
                match self.c.get(start..self.i).map(|w| w.iter().collect::<String>()).as_deref() {
                    Some("True") => Ok(Lit::Bool(true)),
                    Some("False") => Ok(Lit::Bool(false)),
                    Some("None") => Ok(Lit::None),
                    w => Err(format!("unexpected {:?} in the header", w.unwrap_or(""))),
                }
            }
            Some(c) => Err(format!("unexpected {c:?} in the header")),
            None => Err("header ends early".into()),
        }
    }
}

/// bodycal's NPZ take (docs/formats.md, "Take, NPZ").
pub struct TakeNpz;

impl crate::io::Reader for TakeNpz {
    fn name(&self) -> &'static str {
        "take NPZ"
    }
    fn extensions(&self) -> &'static [&'static str] {
        &["npz"]
    }
    fn claims(&self, ext: &str, request: &crate::io::Request) -> bool {
        ext == "npz" && request.column_map.is_none()
    }
    fn read(&self, path: &Path, request: &crate::io::Request) -> Result<(Take, crate::io::RecordingInfo)> {
        let (take, units) = read_npz_with_units(path, request.opts)?;
        // read from quaternions (not matrices): their order is checked
        let quaternions = std::fs::File::open(path)
            .ok()
            .and_then(|f| zip::ZipArchive::new(std::io::BufReader::new(f)).ok())
            .is_some_and(|z| z.file_names().any(|n| n == "quaternions.npy"));
        Ok((
            take,
            crate::io::RecordingInfo { quaternions, ..crate::io::RecordingInfo::plain(crate::io::Format::Take, units) },
        ))
    }
    fn write(&self, take: &Take, path: &Path) -> Option<Result<()>> {
        Some(write_npz(take, path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_precision_is_read_exactly() {
        for (bits, v) in
            [(0x3c00u16, 1.0), (0xc000, -2.0), (0x0001, 2f64.powi(-24)), (0x7bff, 65504.0), (0x3555, 0.333_251_953_125)]
        {
            assert_eq!(half(bits), v, "{bits:#x}");
        }
        assert!(half(0x7c00).is_infinite() && half(0x7e00).is_nan());
    }
    use crate::maths::Quat;
    use std::io::Cursor;

    fn f8(shape: &[usize], v: &[f64]) -> Vec<u8> {
        encode_npy("<f8", shape, &v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<_>>())
    }
    fn labels(l: &[&str]) -> Vec<u8> {
        let w = l.iter().map(|s| s.chars().count()).max().unwrap_or(1);
        let codes = l.iter().flat_map(|s| s.chars().map(u32::from).chain(std::iter::repeat(0)).take(w));
        encode_npy(&format!("<U{w}"), &[l.len()], &codes.flat_map(u32::to_le_bytes).collect::<Vec<_>>())
    }
    /// A `.npy` with a hand-written header (padding not needed by the reader).
    fn raw(major: u8, header: &str, data: &[u8]) -> Vec<u8> {
        let mut b = b"\x93NUMPY".to_vec();
        b.extend_from_slice(&[major, 0]);
        match major {
            1 => b.extend_from_slice(&(header.len() as u16).to_le_bytes()),
            _ => b.extend_from_slice(&(header.len() as u32).to_le_bytes()),
        }
        b.extend_from_slice(header.as_bytes());
        b.extend_from_slice(data);
        b
    }
    fn zip_of(entries: &[(&str, Vec<u8>)]) -> Vec<u8> {
        write_archive(Cursor::new(Vec::new()), entries).unwrap().into_inner()
    }
    fn read(bytes: Vec<u8>, opts: &ReadOptions) -> Result<Take> {
        read_archive(Cursor::new(bytes), "take.npz", opts).map(|(t, _)| t)
    }
    fn err(bytes: Vec<u8>, opts: &ReadOptions) -> String {
        read(bytes, opts).unwrap_err().to_string()
    }
    /// One frame, two sensors, identity quaternions; `extra` replaces or adds arrays.
    fn basic(extra: Vec<(&'static str, Vec<u8>)>) -> Vec<u8> {
        let mut e = vec![
            ("positions", f8(&[1, 2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0])),
            ("quaternions", f8(&[1, 2, 4], &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
            ("sensors", labels(&["pelvis", "chest"])),
            ("fps", f8(&[], &[100.0])),
        ];
        for (name, bytes) in extra {
            e.retain(|(n, _)| *n != name);
            if !bytes.is_empty() {
                e.push((name, bytes));
            }
        }
        zip_of(&e)
    }

    #[test]
    fn an_entry_longer_than_declared_is_refused_without_inflating_it() {
        // 64 MB of zeros after one frame's positions: a 64 kB archive
        let mut long = f8(&[1, 2, 3], &[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        long.resize(long.len() + (64 << 20), 0);
        let bytes = basic(vec![("positions", long)]);
        assert!(bytes.len() < 1 << 20, "{}", bytes.len());
        let e = err(bytes, &ReadOptions::default());
        assert!(e.contains("positions.npy: longer than the 48 bytes of data its shape (1, 2, 3) declares"), "{e}");
        // the entry read stops one byte after the declared data
        let entry = zip_of(&[("positions", {
            let mut b = f8(&[1, 2, 3], &[0.0; 6]);
            b.resize(b.len() + (1 << 20), 7);
            b
        })]);
        let mut zip = zip::ZipArchive::new(Cursor::new(entry)).unwrap();
        let mut f = zip.by_name("positions.npy").unwrap();
        let read = read_entry(&mut f).unwrap();
        assert_eq!(read.len(), f8(&[1, 2, 3], &[0.0; 6]).len() + 1);
        // a header that claims a megabyte and more
        let mut huge = b"\x93NUMPY\x02\x00".to_vec();
        huge.extend_from_slice(&(2u32 << 20).to_le_bytes());
        let e = err(basic(vec![("positions", huge)]), &ReadOptions::default());
        assert!(e.contains("header declares"), "{e}");
    }

    #[test]
    fn round_trip() {
        let rots: Vec<Mat3> =
            (0..6).map(|i| Mat3::from_quat(Quat::from_euler(glam::EulerRot::XYZ, 0.3 * i as f64, -0.7, 2.9))).collect();
        let pos: Vec<Vec3> = (0..6).map(|i| Vec3::new(0.1 * i as f64, -1.0 / 3.0, 1e-300)).collect();
        let mut take = Take::new(vec!["a".into(), "b".into()], 120.0, pos, rots, "mem").unwrap();
        take.quats[3] = Quat::NAN; // frame 1, sensor b
        take.mark_missing();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.npz");
        write_npz(&take, &path).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1, "temporary file left behind");
        let back = read_npz(&path, &ReadOptions::default()).unwrap();
        assert_eq!((back.sensors.clone(), back.fps, back.frames), (take.sensors.clone(), 120.0, 3));
        assert!(back.warnings.is_empty());
        for i in 0..6 {
            if i == 3 {
                assert!(back.positions[i].is_nan() && back.quats[i].is_nan());
                continue;
            }
            assert_eq!(back.positions[i].to_array().map(f64::to_bits), take.positions[i].to_array().map(f64::to_bits));
            assert!(back.rotation_at(i).abs_diff_eq(take.rotation_at(i), 1e-12), "sample {i}");
        }
        // a take of a system that does not drift keeps the mark; others have no member
        assert!(!back.drift_free);
        take.drift_free = true;
        write_npz(&take, &path).unwrap();
        assert!(read_npz(&path, &ReadOptions::default()).unwrap().drift_free);
    }

    #[test]
    fn dtypes_and_headers() {
        let be: Vec<u8> = [1.5f64, -2.25].iter().flat_map(|x| x.to_be_bytes()).collect();
        let a =
            parse_npy("x.npy", &raw(1, "{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }\n", &be)).unwrap();
        assert_eq!(a.data, Data::Num(vec![1.5, -2.25]));
        let f4 = raw(1, "{'descr':'<f4','fortran_order':False,'shape':()}", &0.1f32.to_le_bytes());
        assert_eq!(parse_npy("x.npy", &f4).unwrap().data, Data::Num(vec![0.1f32 as f64]));
        let f4be = raw(1, "{'descr':'>f4','fortran_order':False,'shape':()}", &(-3.5f32).to_be_bytes());
        assert_eq!(parse_npy("x.npy", &f4be).unwrap().data, Data::Num(vec![-3.5]));
        let v2 = raw(
            2,
            " { \"shape\" : ( 1 , 2 , ) ,'fortran_order':False, 'descr' : '<i4' , }  \n",
            &[0xff, 0xff, 0xff, 0xff, 7, 0, 0, 0],
        );
        let a = parse_npy("x.npy", &v2).unwrap();
        assert_eq!((a.shape.clone(), a.data), (vec![1, 2], Data::Num(vec![-1.0, 7.0])));
        let col_major: Vec<u8> = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0].iter().flat_map(|x| x.to_le_bytes()).collect();
        let fo = raw(3, "{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3)}", &col_major);
        assert_eq!(parse_npy("x.npy", &fo).unwrap().data, Data::Num(vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        let ube: Vec<u8> = "ab\0c\0\0".chars().flat_map(|c| u32::from(c).to_be_bytes()).collect();
        let u = raw(1, "{'descr': '>U3', 'fortran_order': False, 'shape': (2,)}", &ube);
        assert_eq!(parse_npy("x.npy", &u).unwrap().data, Data::Str(vec!["ab".into(), "c".into()]));
        let s = raw(1, "{'descr': '|S4', 'fortran_order': False, 'shape': (2,)}", b"hip\0knee");
        assert_eq!(parse_npy("x.npy", &s).unwrap().data, Data::Str(vec!["hip".into(), "knee".into()]));
        let npy = labels(&["pelvis", "chest"]);
        assert_eq!((npy.len() - 2 * 6 * 4) % 64, 0, "header padded to a multiple of 64 bytes");
    }

    #[test]
    fn refusals_name_file_and_array() {
        let opts = ReadOptions::default();
        let obj = raw(1, "{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", &[0x80, 0x02]);
        let e = err(basic(vec![("sensors", obj)]), &opts);
        assert!(e.starts_with("take.npz: sensors.npy: object arrays are refused"), "{e}");
        let e = err(basic(vec![("positions", f8(&[10, 4], &[0.0; 40]))]), &opts);
        assert_eq!(e, "take.npz: positions: expected shape (frames, sensors, 3), got (10, 4)");
        let e = err(basic(vec![("sensors", vec![])]), &opts);
        assert!(e.starts_with("take.npz: missing array \"sensors\""), "{e}");
        let e = err(basic(vec![("sensors", labels(&["pelvis"]))]), &opts);
        assert_eq!(e, "take.npz: sensors has 1 labels but positions has 2 sensors");
        let e = err(basic(vec![("rotations", f8(&[1, 2, 3, 3], &[0.0; 18]))]), &opts);
        assert!(e.contains("both rotations and quaternions"), "{e}");
        let e = err(basic(vec![("quaternions", f8(&[1, 3, 4], &[0.0; 12]))]), &opts);
        assert!(e.contains("quaternions: expected shape (1, 2, 4)"), "{e}");
        let mut short = f8(&[1, 2, 3], &[0.0; 6]);
        short.truncate(short.len() - 5);
        let e = err(basic(vec![("positions", short)]), &opts);
        assert!(e.starts_with("take.npz: truncated positions.npy"), "{e}");
        assert!(err(b"PK\x03\x04 not really".to_vec(), &opts).starts_with("take.npz: not a zip archive"));
        let e = err(basic(vec![("fps", labels(&["fast"]))]), &opts);
        assert!(e.contains("fps: expected a numeric array, got dtype <U4"), "{e}");
        let e = err(
            basic(vec![(
                "positions",
                raw(1, "{'descr': [('x', '<f8')], 'fortran_order': False, 'shape': (1,)}", &[0; 8]),
            )]),
            &opts,
        );
        assert!(e.contains("structured dtypes"), "{e}");
    }

    #[test]
    fn units_fps_and_integers() {
        let cm = encode_npy("<U2", &[], &"cm".chars().flat_map(|c| u32::from(c).to_le_bytes()).collect::<Vec<_>>());
        let mm = ReadOptions { units: Units::Mm, fps: None, ..Default::default() };
        let e = err(basic(vec![("units", cm.clone())]), &mm);
        assert_eq!(e, "take.npz: units conflict: file says cm, ⟨units⟩ says mm");
        let t = read(basic(vec![("units", cm.clone())]), &ReadOptions::default()).unwrap();
        assert_eq!(t.position(0, 1), Vec3::new(0.03, 0.04, 0.05));
        let t =
            read(basic(vec![("units", cm)]), &ReadOptions { units: Units::Cm, fps: Some(50.0), ..Default::default() })
                .unwrap();
        assert_eq!((t.fps, t.position(0, 0)), (50.0, Vec3::new(0.0, 0.01, 0.02)));
        let t = read(basic(vec![]), &mm).unwrap();
        assert_eq!(t.position(0, 0).y, 0.001);
        let i8 = encode_npy("<i8", &[1], &240i64.to_le_bytes());
        assert_eq!(read(basic(vec![("fps", i8)]), &ReadOptions::default()).unwrap().fps, 240.0);
        let e = err(basic(vec![("fps", vec![])]), &ReadOptions::default());
        assert!(e.starts_with("take.npz: missing array \"fps\""), "{e}");
        assert_eq!(read(basic(vec![("fps", vec![])]), &ReadOptions { fps: Some(60.0), ..mm }).unwrap().fps, 60.0);
    }

    #[test]
    fn drift_free_is_a_flag() {
        let flag =
            |descr: &str, shape: &[usize], data: &[u8]| basic(vec![("drift_free", encode_npy(descr, shape, data))]);
        let ok = |b: Vec<u8>| read(b, &ReadOptions::default()).unwrap().drift_free;
        assert!(!ok(basic(vec![])));
        assert!(ok(flag("|b1", &[], &[1])) && !ok(flag("|b1", &[], &[0])));
        assert!(ok(flag("<i8", &[], &1i64.to_le_bytes())) && !ok(flag("<f8", &[], &0f64.to_le_bytes())));
        let e = err(flag("<f8", &[], &2f64.to_le_bytes()), &ReadOptions::default());
        assert_eq!(e, "take.npz: drift_free: expected true or false (or 0 or 1), got 2");
        let e = err(flag("|b1", &[2], &[1, 0]), &ReadOptions::default());
        assert_eq!(e, "take.npz: drift_free: expected a scalar, got shape (2,)");
        // booleans stay refused where numbers are meant
        let e = err(basic(vec![("fps", encode_npy("|b1", &[], &[1]))]), &ReadOptions::default());
        assert!(e.contains("fps: expected a numeric array, got dtype |b1"), "{e}");
    }

    #[test]
    fn bad_samples_become_missing_with_a_warning() {
        let q = f8(&[1, 2, 4], &[0.5, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let t = read(basic(vec![("quaternions", q)]), &ReadOptions::default()).unwrap();
        assert!(!t.is_valid(0, 0) && t.position(0, 0).is_nan() && t.is_valid(0, 1));
        assert!(t.warnings.len() == 1 && t.warnings[0].message.contains("sensor pelvis"), "{:?}", t.warnings);
        // rotations: sensor 0 is a reflection, sensor 1 a rotation of 90° about z (rows).
        let r = [-1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let bytes = basic(vec![("quaternions", vec![]), ("rotations", f8(&[1, 2, 3, 3], &r))]);
        let t = read(bytes, &ReadOptions::default()).unwrap();
        assert!(!t.is_valid(0, 0) && t.warnings.len() == 1 && t.warnings[0].message.contains("orthonormal"));
        assert!((t.rotation(0, 1) * Vec3::X - Vec3::Y).length() < 1e-15, "row-major R maps x to y");
    }

    #[test]
    fn no_panic_on_damaged_input() {
        let good = basic(vec![]);
        let npy = f8(&[1, 2, 3], &[0.0; 6]);
        for n in 0..npy.len() {
            let _ = parse_npy("x.npy", &npy[..n]);
            let mut flipped = npy.clone();
            flipped[n] ^= 0xa5;
            let _ = parse_npy("x.npy", &flipped);
        }
        for n in (0..good.len()).step_by(7) {
            let _ = read(good[..n].to_vec(), &ReadOptions::default());
        }
        for h in [
            "{",
            "{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999,)}",
            &"(".repeat(5000),
            "{'a': 'b\\",
        ] {
            assert!(parse_npy("x.npy", &raw(1, h, &[])).is_err());
        }
    }

    /// Written by numpy 2.x with `np.savez_compressed` (zip64, deflated):
    /// ```python
    /// s = 0.5 ** 0.5; nan = float("nan")
    /// positions = np.array([[[10., 100., 90.], [10., 120., 95.]], [[11., 100., 90.], [nan, nan, nan]]])
    /// quaternions = np.array([[[1., 0, 0, 0], [s, 0, 0, s]], [[s, s, 0, 0], [nan, nan, nan, nan]]])
    /// np.savez_compressed("fixture.npz", positions=positions, quaternions=quaternions,
    ///                     sensors=np.array(["pelvis", "chest"]), fps=120.0, units="cm")
    /// ```
    const NUMPY_NPZ: &str = "\
    504b03042d0000000800000021000c997c78ffffffffffffffff0d001400706f736974696f6e732e6e707901001000e00000\
    000000000063000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e9366a1aea3a09e965f54529498179f\
    5f94920a12774bcc294e058a17672416a402f91a463a0a4064aca9a350ab401ee06200031507081d09a11bc21c50c5e320f4\
    8170285f0d87fa1ff5e83400504b03042d00000008000000210030ffe78cffffffffffffffff0f0014007175617465726e69\
    6f6e732e6e707901001000000100000000000063000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e93\
    66a1aea3a09e965f54529498179f5f94920a12774bcc294e058a17672416a402f91a463a0a4064a2a9a350ab401ee0620083\
    0ff60c38c059ebfab4790b9e61c8c3c4d169eca6fca8c7450300504b03042d0000000800000021000a153e6fffffffffffff\
    ffff0b00140073656e736f72732e6e707901001000b0000000000000005f000000000000009bec17ea1b10c9c850c650ad9e\
    925a9c5ca46ea5a06e136aa6aea3a09e965f54529498179f5f94920a12774bcc294e058a17672416a402f91a463a9a3a0ab5\
    0a1400ae020606865420ce01e23220ce04e262204e06e20ca81c885fc2000100504b03042d000000080000002100eb016ed3\
    ffffffffffffffff070014006670732e6e707901001000880000000000000047000000000000009bec17ea1b10c9c850c650\
    ad9e925a9c5ca46ea5a06e9366a1aea3a09e965f54529498179f5f94920a12774bcc294e058a17672416a402f91a9a3a0ab5\
    0a14012e063088730000504b03042d000000080000002100a62436dcffffffffffffffff09001400756e6974732e6e707901\
    001000880000000000000049000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e136aa4aea3a09e965f\
    54529498179f5f94920a12774bcc294e058a17672416a402f91a9a3a0ab50a1401ae640606865c200600504b01022d032d00\
    00000800000021000c997c7863000000e00000000d0000000000000000000000800100000000706f736974696f6e732e6e70\
    79504b01022d032d00000008000000210030ffe78c63000000000100000f00000000000000000000008001a2000000717561\
    7465726e696f6e732e6e7079504b01022d032d0000000800000021000a153e6f5f000000b00000000b000000000000000000\
    000080014601000073656e736f72732e6e7079504b01022d032d000000080000002100eb016ed34700000088000000070000\
    0000000000000000008001e20100006670732e6e7079504b01022d032d000000080000002100a62436dc4900000088000000\
    090000000000000000000000800162020000756e6974732e6e7079504b050600000000050005001d010000e60200000000\
    ";

    #[test]
    fn reads_numpy_output() {
        let hex = NUMPY_NPZ.as_bytes();
        let bytes: Vec<u8> =
            hex.chunks(2).map(|c| u8::from_str_radix(std::str::from_utf8(c).unwrap(), 16).unwrap()).collect();
        let t = read(bytes, &ReadOptions::default()).unwrap();
        assert_eq!((t.sensors.clone(), t.fps, t.frames), (vec!["pelvis".to_string(), "chest".into()], 120.0, 2));
        assert_eq!(t.position(0, 1), Vec3::new(10.0, 120.0, 95.0) * 0.01);
        assert!(t.rotation(0, 0).abs_diff_eq(Mat3::IDENTITY, 1e-15));
        assert!((t.rotation(0, 1) * Vec3::X - Vec3::Y).length() < 1e-15, "w first: 90° about z");
        assert!((t.rotation(1, 0) * Vec3::Y - Vec3::Z).length() < 1e-15, "90° about x");
        assert!(!t.is_valid(1, 1) && t.is_valid(1, 0) && t.warnings.is_empty());
    }
}
