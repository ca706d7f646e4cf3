//! The long-form take CSV (docs/formats.md): one row per sensor sample,
//! `frame,time,sensor,x,y,z,qw,qx,qy,qz`, rows grouped by frame.

use crate::error::{Error, Result};
use crate::io::fs::write_atomic;
use crate::io::ReadOptions;
use crate::maths::Vec3;
use crate::take::{mat_to_wxyz, Take};
use rayon::prelude::*;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

const COLUMNS: [&str; 10] = ["frame", "time", "sensor", "x", "y", "z", "qw", "qx", "qy", "qz"];

/// Reads a take CSV. Structural faults are errors naming `file:line`;
/// a quaternion far from unit norm is a missing sample and a warning.
pub fn read_csv(path: &Path, opts: &ReadOptions) -> Result<Take> {
    let origin = path.display().to_string();
    // the file's bytes are freed before the rotations are made (a large
    // take's peak memory: its text, or its samples, not both)
    let parsed = {
        let bytes = crate::io::fs::read_file(path).map_err(|e| Error::io(path, e))?;
        parse_rows(&bytes, &origin, opts, CHUNK_BYTES)?
    };
    parsed.into_take(&origin, opts)
}

/// Parses take CSV text; `origin` names the file in messages.
pub fn parse_csv(bytes: &[u8], origin: &str, opts: &ReadOptions) -> Result<Take> {
    parse_csv_chunked(bytes, origin, opts, CHUNK_BYTES)
}

/// [`parse_csv`] with rows parsed in chunks of about `chunk_bytes`.
fn parse_csv_chunked(bytes: &[u8], origin: &str, opts: &ReadOptions, chunk_bytes: usize) -> Result<Take> {
    parse_rows(bytes, origin, opts, chunk_bytes)?.into_take(origin, opts)
}

/// The samples of a take CSV as read: positions in metres, quaternions as
/// written.
struct Parsed {
    sensors: Vec<String>,
    fps: f64,
    positions: Vec<Vec3>,
    quats: Vec<[f64; 4]>,
    /// The first frame's time in the time column.
    start_time: Option<f64>,
    /// The `drift_free` column's value (false without the column).
    drift_free: bool,
}

impl Parsed {
    fn into_take(self, origin: &str, opts: &ReadOptions) -> Result<Take> {
        let mut take = from_quaternions_in_order(self.sensors, self.fps, self.positions, self.quats, origin, opts)?;
        if let Some(t) = self.start_time {
            take.start_time = t;
        }
        take.drift_free = self.drift_free;
        Ok(take)
    }
}

/// The rows of take CSV text, checked, parsed in chunks of about `chunk_bytes`.
fn parse_rows(bytes: &[u8], origin: &str, opts: &ReadOptions, chunk_bytes: usize) -> Result<Parsed> {
    let at = |line: usize, msg: String| Error::take(format!("{origin}:{line}"), msg);
    let mut lines = LineIter { bytes, pos: 0, line: 0 };
    let header = lines.next().ok_or_else(|| Error::take(origin, "the file is empty"))?;
    if header.len() > MAX_LINE {
        return Err(at(
            1,
            format!("the header line is {} bytes long (at most {MAX_LINE}): not a take CSV", header.len()),
        ));
    }
    let header = std::str::from_utf8(header).map_err(|_| at(1, "the header is not UTF-8 text".into()))?;
    let names: Vec<String> = header
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    let mut col = [usize::MAX; 10];
    for (c, want) in COLUMNS.iter().enumerate() {
        col[c] = names
            .iter()
            .position(|n| n == want)
            .ok_or_else(|| at(1, format!("the header lacks the column {want:?} (expected {})", COLUMNS.join(","))))?;
    }
    let ncols = names.len();
    let scale = opts.units.scale();
    // the optional column that marks a take of a system that does not drift
    let drift_col = names.iter().position(|n| n == DRIFT_FREE);
    let layout = Layout { col, drift: drift_col, ncols };
    let mut drift_free: Option<bool> = None;

    let mut sensors: Vec<String> = Vec::new();
    let mut sensor_of: HashMap<Vec<u8>, usize> = HashMap::new();
    let mut positions: Vec<Vec3> = Vec::new();
    let mut quats: Vec<[f64; 4]> = Vec::new();
    let mut first_frame: Option<i64> = None;
    let mut frame_no: i64 = -1;
    let mut frame_start_line = 0usize;
    let mut frame_rows = 0usize;
    let mut seen: Vec<bool> = Vec::new();
    let mut t_first = f64::NAN;
    let mut t_last = f64::NAN;
    let mut frames = 0usize;

    // Closes the frame that started at `frame_start_line`.
    let close_frame = |frames: usize,
                       frame_rows: usize,
                       seen: &[bool],
                       sensors: &[String],
                       line: usize|
     -> Result<()> {
        if frames > 1 && frame_rows != sensors.len() {
            let missing: Vec<&str> = sensors.iter().zip(seen).filter(|(_, s)| !**s).map(|(l, _)| l.as_str()).collect();
            return Err(at(
                line,
                format!(
                    "frame lists {} of {} sensors; missing: {} (every frame must list every sensor; leave fields empty for a missing sample)",
                    frame_rows,
                    sensors.len(),
                    missing.join(", ")
                ),
            ));
        }
        Ok(())
    };

    // the rows after the header: split and their numbers parsed in parallel
    // over chunks that end at line ends (fixed by the bytes, not by the
    // thread count), then checked in file order
    let body_start = lines.pos.min(bytes.len());
    let chunks = chunk_bounds(bytes, body_start, chunk_bytes.max(1));
    let mut line_base = lines.line;
    let scan = |batch: &[(usize, usize)], into: &mut [Chunk]| {
        batch.par_iter().zip(into.par_iter_mut()).for_each(|(&(start, end), chunk)| {
            crate::cancel::check();
            scan_chunk(bytes, start, end, &layout, chunk)
        })
    };
    // checks one batch's rows in file order and stores them
    let mut merge = |scanned: &[Chunk]| -> Result<()> {
        for chunk in scanned {
            for row in &chunk.rows {
                let line = line_base + row.line as usize;
                let raw = &bytes[row.start..row.end];
                // the fields again, only to quote them in an error
                let field = |c: usize| -> String {
                    let f = raw.split(|&b| b == b',').nth(col[c]).unwrap_or(b"");
                    String::from_utf8_lossy(f).into_owned()
                };
                if row.end - row.start > MAX_LINE {
                    return Err(at(
                        line,
                        format!("the line is {} bytes long (at most {MAX_LINE})", row.end - row.start),
                    ));
                }
                if row.ncols != ncols {
                    return Err(at(line, format!("{} columns, expected {}", row.ncols, ncols)));
                }
                let f = row.frame.ok_or_else(|| at(line, format!("frame number {:?} is not an integer", field(0))))?;
                if f != frame_no {
                    if frames > 0 && f < frame_no {
                        return Err(at(
                            line,
                            format!(
                                "frame {f} after frame {frame_no}: rows must be grouped by frame in increasing order"
                            ),
                        ));
                    }
                    if frames > 0 && f != frame_no + 1 {
                        return Err(at(line, format!("frame {f} follows frame {frame_no}: frame numbers must be consecutive (mark missing samples with empty fields)")));
                    }
                    if frames > 0 {
                        close_frame(frames, frame_rows, &seen, &sensors, frame_start_line)?;
                    }
                    if frames == 1 {
                        seen.resize(sensors.len(), false);
                        // room for every frame, from the first frame's share of
                        // the bytes (generous: pages never written cost nothing;
                        // refused, the arrays grow as they fill)
                        let per_frame = (row.start - body_start).max(1);
                        let estimate = (bytes.len() - body_start) / per_frame + 2;
                        let room = estimate.saturating_mul(5) / 4 * sensors.len();
                        let _ = positions.try_reserve(room);
                        let _ = quats.try_reserve(room);
                    }
                    first_frame.get_or_insert(f);
                    frame_no = f;
                    frames += 1;
                    frame_rows = 0;
                    frame_start_line = line;
                    seen.iter_mut().for_each(|s| *s = false);
                    if frames > 1 {
                        positions.resize(frames * sensors.len(), Vec3::NAN);
                        quats.resize(frames * sensors.len(), [f64::NAN; 4]);
                    }
                }
                let label = &bytes[row.label.0..row.label.1];
                if label.is_empty() {
                    return Err(at(line, "empty sensor label".into()));
                }
                // the usual order: the sensors in the first frame's order
                let expected = sensors.get(frame_rows).filter(|n| n.as_bytes() == label).map(|_| frame_rows);
                let s = match expected.or_else(|| sensor_of.get(label).copied()) {
                    Some(s) => s,
                    None => {
                        let name = String::from_utf8(label.to_vec())
                            .map_err(|_| at(line, "sensor label is not UTF-8".into()))?;
                        if frames > 1 {
                            return Err(at(line, format!("sensor {name:?} does not appear in the first frame (every frame must list the same sensors)")));
                        }
                        if name.chars().any(char::is_whitespace) {
                            return Err(at(line, format!("sensor label {name:?} contains a space")));
                        }
                        sensors.push(name);
                        sensor_of.insert(label.to_vec(), sensors.len() - 1);
                        positions.push(Vec3::NAN);
                        quats.push([f64::NAN; 4]);
                        sensors.len() - 1
                    }
                };
                if frames > 1 {
                    if seen[s] {
                        return Err(at(line, format!("sensor {:?} appears twice in frame {f}", sensors[s])));
                    }
                    seen[s] = true;
                } else if frame_rows != s {
                    return Err(at(line, format!("sensor {:?} appears twice in frame {f}", sensors[s])));
                }
                frame_rows += 1;
                if row.bad != 0 {
                    let k = row.bad.trailing_zeros() as usize;
                    let (c, what) = NUMERIC[k];
                    return Err(at(line, format!("{what} value {:?} is not a number", field(c))));
                }
                if drift_col.is_some() {
                    let f = &bytes[row.drift.0..row.drift.1];
                    let v = flag(f).ok_or_else(|| {
                        at(
                            line,
                            format!(
                                "{DRIFT_FREE} {:?}: expected true or false (or 1 or 0)",
                                String::from_utf8_lossy(trim(f))
                            ),
                        )
                    })?;
                    match drift_free {
                        None => drift_free = Some(v),
                        Some(first) if first != v => {
                            return Err(at(
                                line,
                                format!(
                                "{DRIFT_FREE} is {v} here but {first} on the first row: one value for the whole take"
                            ),
                            ))
                        }
                        Some(_) => {}
                    }
                }
                let [t, x, y, z, qw, qx, qy, qz] = row.nums;
                if !t.is_nan() {
                    if t_first.is_nan() {
                        t_first = t;
                    }
                    t_last = t;
                }
                let i = (frames - 1) * sensors.len() + s;
                positions[i] = Vec3::new(x, y, z) * scale;
                quats[i] = [qw, qx, qy, qz];
            }
            line_base += chunk.lines;
        }
        Ok(())
    };
    // two sets of row buffers, reused from batch to batch (fresh ones would
    // be new memory, page-faulted in, for every batch): one batch is checked
    // while the next is parsed
    let batches: Vec<&[(usize, usize)]> = chunks.chunks(BATCH_CHUNKS).collect();
    let buffers = |n: usize| -> Vec<Chunk> { (0..n).map(|_| Chunk::default()).collect() };
    let mut cur = buffers(batches.first().map_or(0, |b| b.len()));
    let mut next = buffers(batches.get(1).map_or(0, |b| b.len()));
    if let Some(first) = batches.first() {
        scan(first, &mut cur);
    }
    for (k, batch) in batches.iter().enumerate() {
        let (merged, ()) = rayon::join(
            || merge(&cur[..batch.len()]),
            || {
                if let Some(after) = batches.get(k + 1) {
                    scan(after, &mut next[..after.len()]);
                }
            },
        );
        merged?;
        std::mem::swap(&mut cur, &mut next);
    }
    if frames == 0 {
        return Err(Error::take(origin, "the take has no data rows"));
    }
    if frames > 1 {
        close_frame(frames, frame_rows, &seen, &sensors, frame_start_line)?;
    }
    let fps = match opts.fps {
        Some(fps) => fps,
        None => {
            let span = t_last - t_first;
            if frames < 2 || !(span > 0.0) {
                return Err(Error::take(origin, "cannot derive the frame rate from the time column; give ⟨fps⟩"));
            }
            (frames - 1) as f64 / span
        }
    };
    // the first frame's time from the time column (0 when it has none)
    let start_time = if t_first.is_finite() { Some(t_first) } else { None };
    Ok(Parsed { sensors, fps, positions, quats, start_time, drift_free: drift_free.unwrap_or(false) })
}

/// [`Take::from_quaternions`] of components in `opts.quaternion_order`
/// (scalar first when not given; the front ends check that order with
/// `calibrate::checks::check_quaternion_order`).
pub fn from_quaternions_in_order(
    sensors: Vec<String>,
    fps: f64,
    positions: Vec<Vec3>,
    mut quats: Vec<[f64; 4]>,
    origin: &str,
    opts: &ReadOptions,
) -> Result<Take> {
    if let Some(order) = opts.quaternion_order {
        quats.iter_mut().for_each(|q| *q = order.to_wxyz(*q));
    }
    Take::from_quaternions(sensors, fps, positions, &quats, origin)
}

/// Writes a take as CSV (metres, quaternions `w,x,y,z`), atomically; a take
/// of a system that does not drift ([`Take::drift_free`]) gets a last
/// column `drift_free`, `true` on every row, so that it reads back as one.
pub fn write_csv(take: &Take, path: &Path) -> Result<()> {
    let mut out = Vec::with_capacity(take.frames * take.n_sensors() * 96 + 64);
    let end = if take.drift_free { ",true" } else { "" };
    writeln!(out, "{}{}", COLUMNS.join(","), if take.drift_free { ",drift_free" } else { "" }).expect("write to Vec");
    for f in 0..take.frames {
        let t = f as f64 / take.fps;
        for (s, label) in take.sensors.iter().enumerate() {
            if take.is_valid(f, s) {
                let p = take.position(f, s);
                let q = mat_to_wxyz(&take.rotation(f, s));
                writeln!(
                    out,
                    "{f},{t:.6},{label},{:.6},{:.6},{:.6},{:.7},{:.7},{:.7},{:.7}{end}",
                    p.x, p.y, p.z, q[0], q[1], q[2], q[3]
                )
                .expect("write to Vec");
            } else {
                writeln!(out, "{f},{t:.6},{label},,,,,,,{end}").expect("write to Vec");
            }
        }
    }
    write_atomic(path, &out)
}

/// The optional column of [`write_csv`] and the reader.
const DRIFT_FREE: &str = "drift_free";

/// A `drift_free` field: `true` / `false` (any case) or `1` / `0`.
fn flag(field: &[u8]) -> Option<bool> {
    match unquoted(field).to_ascii_lowercase().as_slice() {
        b"true" | b"1" => Some(true),
        b"false" | b"0" => Some(false),
        _ => None,
    }
}

/// Bytes per chunk of rows parsed in parallel, and chunks per batch (the
/// parsed rows of one batch are held at a time).
const CHUNK_BYTES: usize = 1 << 20;
const BATCH_CHUNKS: usize = 8;

/// The numeric columns after the label, in `Row::nums` order: (index into
/// `COLUMNS`, name in messages).
const NUMERIC: [(usize, &str); 8] =
    [(1, "time"), (3, "x"), (4, "y"), (5, "z"), (6, "qw"), (7, "qx"), (8, "qy"), (9, "qz")];

/// The longest line a take CSV may have (bytes): a row of 17 sensors' worth
/// of fields is under 200; a longer line is refused before it is split.
const MAX_LINE: usize = 64 * 1024;

/// One non-blank row, split and parsed; checked later, in file order.
struct Row {
    /// Line within its chunk (1-based).
    line: u32,
    ncols: usize,
    frame: Option<i64>,
    /// The label's byte range (trimmed, quotes removed).
    label: (usize, usize),
    /// The `drift_free` field's byte range, as written (empty without the
    /// column).
    drift: (usize, usize),
    /// time, x, y, z, qw, qx, qy, qz (NaN: empty or `nan`).
    nums: [f64; 8],
    /// Bit k set: `nums[k]` did not parse.
    bad: u8,
    /// The row's byte range (without the line end).
    start: usize,
    end: usize,
}

impl Row {
    /// A row of `ncols` fields at `start` of `len` bytes, nothing parsed yet.
    fn new(line: u32, ncols: usize, start: usize, len: usize) -> Row {
        Row {
            line,
            ncols,
            frame: None,
            label: (0, 0),
            drift: (0, 0),
            nums: [f64::NAN; 8],
            bad: 0,
            start,
            end: start + len,
        }
    }
}

#[derive(Default)]
struct Chunk {
    rows: Vec<Row>,
    /// Lines in the chunk, blank ones included.
    lines: usize,
}

/// `[start, end)` ranges from `from` to the end, each about `size` bytes and
/// ending just after a line end.
fn chunk_bounds(bytes: &[u8], from: usize, size: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = from;
    while start < bytes.len() {
        let probe = (start + size).min(bytes.len());
        let end = match memchr::memchr(b'\n', &bytes[probe..]) {
            Some(k) => probe + k + 1,
            None => bytes.len(),
        };
        out.push((start, end));
        start = end;
    }
    out
}

/// The columns a row is read by: the ten of [`COLUMNS`] (their indices in
/// the file), the optional `drift_free` column's, and how many there are.
struct Layout {
    col: [usize; 10],
    drift: Option<usize>,
    ncols: usize,
}

/// Splits and parses the rows of `bytes[start..end]` into `out` (its
/// buffer reused).
fn scan_chunk(bytes: &[u8], start: usize, end: usize, layout: &Layout, out: &mut Chunk) {
    let ncols = layout.ncols;
    let rows = &mut out.rows;
    rows.clear();
    rows.reserve((end - start) / 80 + 1);
    let mut lines = LineIter { bytes: &bytes[..end], pos: start, line: 0 };
    let mut fields: Vec<&[u8]> = Vec::with_capacity(ncols);
    let roles = roles(layout);
    loop {
        let row_start = lines.pos;
        let Some(raw) = lines.next() else { break };
        // blank: only whitespace (a row starts with its frame number)
        if raw.first().is_none_or(|b| b.is_ascii_whitespace()) && raw.iter().all(|b| b.is_ascii_whitespace()) {
            continue;
        }
        if let Some(row) = scan_row_fast(raw, &roles, row_start, lines.line as u32) {
            rows.push(row);
            continue;
        }
        let row = scan_row_general(raw, &mut fields, layout, row_start, lines.line as u32);
        rows.push(row);
    }
    out.lines = lines.line;
}

/// A row split at its commas and each field parsed the general way
/// (`fields` is a reused buffer).
fn scan_row_general<'a>(
    raw: &'a [u8],
    fields: &mut Vec<&'a [u8]>,
    layout: &Layout,
    row_start: usize,
    line: u32,
) -> Row {
    let (col, ncols) = (&layout.col, layout.ncols);
    fields.clear();
    let mut from = 0;
    let mut commas = memchr::memchr_iter(b',', raw);
    for comma in commas.by_ref() {
        fields.push(&raw[from..comma]);
        from = comma + 1;
        if fields.len() == ncols {
            // one field too many already: the rest only counted (a hostile
            // row of commas costs no memory)
            break;
        }
    }
    let extra = commas.count();
    fields.push(&raw[from..]);
    let mut row = Row::new(line, fields.len() + extra, row_start, raw.len());
    if fields.len() == ncols {
        row.frame = parse_int(fields[col[0]]);
        row.label = label_range(raw, fields[col[2]], row_start);
        if let Some(d) = layout.drift {
            row.drift = field_range(raw, fields[d], row_start);
        }
        for (k, &(c, _)) in NUMERIC.iter().enumerate() {
            match parse_float(fields[col[c]]) {
                Some(v) => row.nums[k] = v,
                None => row.bad |= 1 << k,
            }
        }
    }
    row
}

/// The byte range in the file of a label field of `raw` (the row, starting
/// at `row_start`): trimmed, and without the quotes around it.
fn label_range(raw: &[u8], field: &[u8], row_start: usize) -> (usize, usize) {
    field_range(raw, unquoted(field), row_start)
}

/// The byte range in the file of `field`, a slice of `raw` (the row,
/// starting at `row_start`).
fn field_range(raw: &[u8], field: &[u8], row_start: usize) -> (usize, usize) {
    let offset = row_start + (field.as_ptr() as usize - raw.as_ptr() as usize);
    (offset, offset + field.len())
}

/// The digits `0-9` at `raw[i..]` as an integer, and the position after
/// them (wrapping: the caller refuses a run too long for its type).
#[inline]
fn leading_digits(raw: &[u8], mut i: usize) -> (u64, usize) {
    let mut n: u64 = 0;
    while let Some(&d @ b'0'..=b'9') = raw.get(i) {
        n = n.wrapping_mul(10).wrapping_add(u64::from(d - b'0'));
        i += 1;
    }
    (n, i)
}

/// What a column holds, for [`scan_row_fast`].
#[derive(Clone, Copy, PartialEq)]
enum Role {
    Frame,
    Label,
    /// The `drift_free` column.
    Drift,
    /// Index into `Row::nums`.
    Number(usize),
    Other,
}

fn roles(layout: &Layout) -> Vec<Role> {
    let col = &layout.col;
    (0..layout.ncols)
        .map(|c| {
            if c == col[0] {
                Role::Frame
            } else if c == col[2] {
                Role::Label
            } else if layout.drift == Some(c) {
                Role::Drift
            } else if let Some(k) = NUMERIC.iter().position(|&(n, _)| col[n] == c) {
                Role::Number(k)
            } else {
                Role::Other
            }
        })
        .collect()
}

/// The row parsed in one pass over its bytes, when it is of the plain form
/// every writer of takes uses: `ncols` fields, the frame plain digits, every
/// number plain `[-]digits[.digits]` (at most 7 digits before the point and 8
/// after) or empty, no spaces around them. `None` otherwise: the caller
/// splits the row and parses its fields the general way, which gives the
/// same values for such a row (the fast path only saves the search for the
/// commas and the fields' trimming).
fn scan_row_fast(raw: &[u8], roles: &[Role], row_start: usize, line: u32) -> Option<Row> {
    let mut row = Row::new(line, roles.len(), row_start, raw.len());
    let mut i = 0;
    for (c, &role) in roles.iter().enumerate() {
        if c > 0 {
            // the comma that ends the field before
            if raw.get(i) != Some(&b',') {
                return None;
            }
            i += 1;
        }
        match role {
            Role::Number(k) => {
                let (v, next) = plain_decimal(raw, i)?;
                row.nums[k] = v;
                i = next;
            }
            Role::Frame => {
                let (n, end) = leading_digits(raw, i);
                if end == i || end - i > 18 {
                    return None;
                }
                row.frame = Some(n as i64);
                i = end;
            }
            Role::Label | Role::Drift | Role::Other => {
                let s = i;
                i += memchr::memchr(b',', &raw[i..]).unwrap_or(raw.len() - i);
                match role {
                    Role::Label => row.label = label_range(raw, &raw[s..i], row_start),
                    Role::Drift => row.drift = field_range(raw, &raw[s..i], row_start),
                    _ => {}
                }
            }
        }
    }
    (i == raw.len()).then_some(row)
}

/// A plain decimal `[-]digits[.digits]` (1 to 7 digits before the point, at
/// most 8 after) at `raw[i..]`, followed by a comma or the row's end, and
/// the position after it; an empty field is NaN. `None` for anything else.
///
/// The value is `m / 10^8` with `m` the digits as an integer scaled to 8
/// decimals: `m < 2^53` and `10^8` are exact, so the quotient is the
/// correctly rounded value of the decimal, bit for bit what
/// [`parse_decimal_exact`] (`m / 10^k` with `k` decimals) and `str::parse`
/// give.
#[inline]
fn plain_decimal(raw: &[u8], mut i: usize) -> Option<(f64, usize)> {
    match raw.get(i) {
        None | Some(b',') => return Some((f64::NAN, i)),
        _ => {}
    }
    let neg = raw[i] == b'-';
    i += usize::from(neg);
    let (mut m, end) = leading_digits(raw, i);
    if end == i || end - i > 7 {
        return None;
    }
    i = end;
    let mut k = 0;
    if raw.get(i) == Some(&b'.') {
        i += 1;
        while let Some(&d @ b'0'..=b'9') = raw.get(i) {
            if k == 8 {
                return None;
            }
            m = m * 10 + u64::from(d - b'0');
            i += 1;
            k += 1;
        }
    }
    if !matches!(raw.get(i), None | Some(b',')) {
        return None;
    }
    let v = (m * POW10_U64[8 - k]) as f64 / 1e8;
    Some((if neg { -v } else { v }, i))
}

const POW10_U64: [u64; 9] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000, 10_000_000, 100_000_000];

struct LineIter<'a> {
    bytes: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Iterator for LineIter<'a> {
    type Item = &'a [u8];
    fn next(&mut self) -> Option<&'a [u8]> {
        if self.pos >= self.bytes.len() {
            return None;
        }
        let rest = &self.bytes[self.pos..];
        let end = memchr::memchr(b'\n', rest).unwrap_or(rest.len());
        self.pos += end + 1;
        self.line += 1;
        let mut l = &rest[..end];
        if l.last() == Some(&b'\r') {
            l = &l[..l.len() - 1];
        }
        Some(l)
    }
}

/// A field trimmed, and without the double quotes around it.
fn unquoted(field: &[u8]) -> &[u8] {
    let f = trim(field);
    if f.len() >= 2 && f[0] == b'"' && f[f.len() - 1] == b'"' {
        &f[1..f.len() - 1]
    } else {
        f
    }
}

fn trim(b: &[u8]) -> &[u8] {
    let s = b.iter().position(|c| !c.is_ascii_whitespace()).unwrap_or(b.len());
    let e = b.iter().rposition(|c| !c.is_ascii_whitespace()).map_or(s, |e| e + 1);
    &b[s..e]
}

fn parse_int(b: &[u8]) -> Option<i64> {
    let b = trim(b);
    // plain digits (every frame number of a take): no UTF-8 check, no sign
    if !b.is_empty() && b.len() <= 18 && b.iter().all(u8::is_ascii_digit) {
        return Some(b.iter().fold(0i64, |n, &d| n * 10 + i64::from(d - b'0')));
    }
    std::str::from_utf8(b).ok()?.parse().ok()
}

/// Powers of ten that are exact in f64.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20,
    1e21, 1e22,
];

/// A plain decimal `[+-]digits[.digits]` whose digits make an integer below
/// 2^53 with at most 22 of them after the point: that integer and the power
/// of ten are exact in f64, and their quotient is correctly rounded, so the
/// value is bit for bit the one `str::parse` gives. `None` for anything else
/// (exponents, long mantissas, `nan`, stray characters): the caller parses
/// it the general way.
fn parse_decimal_exact(b: &[u8]) -> Option<f64> {
    let (neg, digits) = match b.first()? {
        b'-' => (true, &b[1..]),
        b'+' => (false, &b[1..]),
        _ => (false, b),
    };
    let mut m: u64 = 0;
    let mut n_digits = 0usize;
    let mut frac: Option<usize> = None;
    for (k, &c) in digits.iter().enumerate() {
        match c {
            b'0'..=b'9' => {
                n_digits += 1;
                if n_digits > 19 {
                    return None;
                }
                m = m * 10 + u64::from(c - b'0');
            }
            b'.' if frac.is_none() => frac = Some(k),
            _ => return None,
        }
    }
    let k = frac.map_or(0, |at| digits.len() - at - 1);
    if n_digits == 0 || m >= 1 << 53 || k >= POW10.len() {
        return None;
    }
    let v = m as f64 / POW10[k];
    Some(if neg { -v } else { v })
}

/// A number, or NaN for an empty field or `nan` (any case).
fn parse_float(b: &[u8]) -> Option<f64> {
    let b = trim(b);
    if b.is_empty() {
        return Some(f64::NAN);
    }
    if let Some(v) = parse_decimal_exact(b) {
        return Some(v);
    }
    let s = std::str::from_utf8(b).ok()?;
    if s.eq_ignore_ascii_case("nan") {
        return Some(f64::NAN);
    }
    let v: f64 = s.parse().ok()?;
    v.is_finite().then_some(v)
}

/// bodycal's long CSV take (docs/formats.md, "Take, CSV").
pub struct TakeCsv;

impl crate::io::Reader for TakeCsv {
    fn name(&self) -> &'static str {
        "take CSV"
    }
    fn extensions(&self) -> &'static [&'static str] {
        &["csv"]
    }
    fn claims(&self, ext: &str, request: &crate::io::Request) -> bool {
        ext == "csv" && request.column_map.is_none()
    }
    fn read(&self, path: &Path, request: &crate::io::Request) -> Result<(Take, crate::io::RecordingInfo)> {
        match read_csv(path, request.opts) {
            Ok(t) => Ok((
                t,
                crate::io::RecordingInfo {
                    quaternions: true,
                    ..crate::io::RecordingInfo::plain(crate::io::Format::Take, request.opts.units)
                },
            )),
            Err(Error::InvalidTake { file, line, message }) if !looks_like_a_take(path) => Err(Error::InvalidTake {
                file,
                line,
                message: format!(
                    "{message} (not a bodycal take: a wide tracker export needs {} FILE or a preset: {})",
                    crate::error::option("column_map"),
                    crate::io::tracker::PRESETS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                ),
            }),
            Err(e) => Err(e),
        }
    }
    fn write(&self, take: &Take, path: &Path) -> Option<Result<()>> {
        Some(write_csv(take, path))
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

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "frame,time,sensor,x,y,z,qw,qx,qy,qz\n";

    fn parse(text: &str) -> Result<Take> {
        parse_csv(text.as_bytes(), "take.csv", &ReadOptions::default())
    }

    fn two_frames() -> String {
        format!("{HEAD}0,0.0,a,1,2,3,1,0,0,0\n0,0.0,b,4,5,6,0,1,0,0\n1,0.5,b,7,8,9,1,0,0,0\n1,0.5,a,,,,,,,\n")
    }

    #[test]
    fn reads_rows_any_sensor_order_and_missing_fields() {
        let t = parse(&two_frames()).unwrap();
        assert_eq!(t.sensors, ["a", "b"]);
        assert_eq!(t.frames, 2);
        assert_eq!(t.fps, 2.0);
        assert_eq!(t.position(1, 1), Vec3::new(7.0, 8.0, 9.0));
        assert!(!t.is_valid(1, 0));
        assert!(t.is_valid(0, 1));
        // qx = 1: 180 degrees about x
        assert!((t.rotation(0, 1).y_axis.y + 1.0).abs() < 1e-12);
    }

    #[test]
    fn units_scale_positions() {
        let opts = ReadOptions { units: crate::take::Units::Mm, fps: Some(100.0), ..Default::default() };
        let t = parse_csv(two_frames().as_bytes(), "take.csv", &opts).unwrap();
        assert!((t.position(0, 0).z - 0.003).abs() < 1e-15);
        assert_eq!(t.fps, 100.0);
    }

    fn err(text: &str) -> String {
        parse(text).unwrap_err().to_string()
    }

    #[test]
    fn malformed_number_names_the_line() {
        let e = err(&format!("{HEAD}0,0.0,a,1,2,3,1,0,0,0\n0,0.0,b,4,x5,6,1,0,0,0\n"));
        assert!(e.starts_with("take.csv:3:"), "{e}");
        assert!(e.contains("\"x5\""), "{e}");
    }

    #[test]
    fn long_lines_are_refused_before_they_are_split() {
        // a header of commas with no line end
        let e = err(&",".repeat(200_000));
        assert!(e.starts_with("take.csv:1: the header line is 200000 bytes long (at most 65536)"), "{e}");
        let e = err(&format!("{HEAD}0,0.0,a,1,2,3,1,0,0,0\n1,0.5,a{}\n", ",0".repeat(40_000)));
        assert!(e.starts_with("take.csv:3: the line is 80007 bytes long (at most 65536)"), "{e}");
        // a row of too many fields, short enough: its count said in full
        let e = err(&format!("{HEAD}0,0.0,a,1,2,3,1,0,0,0{}\n", ",".repeat(25)));
        assert!(e.starts_with("take.csv:2: 35 columns, expected 10"), "{e}");
    }

    #[test]
    fn wrong_column_count() {
        let e = err(&format!("{HEAD}0,0.0,a,1,2,3,1,0,0\n"));
        assert!(e.starts_with("take.csv:2: 9 columns, expected 10"), "{e}");
    }

    #[test]
    fn frames_out_of_order() {
        let e = err(&format!("{HEAD}0,0,a,1,2,3,1,0,0,0\n1,0.1,a,1,2,3,1,0,0,0\n0,0.2,a,1,2,3,1,0,0,0\n"));
        assert!(e.starts_with("take.csv:4: frame 0 after frame 1"), "{e}");
    }

    #[test]
    fn sensor_missing_from_a_frame() {
        let e = err(&format!(
            "{HEAD}0,0,a,1,2,3,1,0,0,0\n0,0,b,1,2,3,1,0,0,0\n1,0.1,a,1,2,3,1,0,0,0\n2,0.2,a,1,2,3,1,0,0,0\n2,0.2,b,1,2,3,1,0,0,0\n"
        ));
        assert!(e.starts_with("take.csv:4: frame lists 1 of 2 sensors; missing: b"), "{e}");
    }

    #[test]
    fn duplicate_and_new_sensor() {
        let e = err(&format!("{HEAD}0,0,a,1,2,3,1,0,0,0\n0,0,a,1,2,3,1,0,0,0\n"));
        assert!(e.contains("appears twice"), "{e}");
        let e = err(&format!("{HEAD}0,0,a,1,2,3,1,0,0,0\n1,0.1,a,1,2,3,1,0,0,0\n1,0.1,c,1,2,3,1,0,0,0\n"));
        assert!(e.starts_with("take.csv:4: sensor \"c\" does not appear in the first frame"), "{e}");
    }

    #[test]
    fn bad_header() {
        let e = err("frame,time,label,x,y,z,qw,qx,qy,qz\n");
        assert!(e.starts_with("take.csv:1: the header lacks the column \"sensor\""), "{e}");
    }

    #[test]
    fn far_from_unit_quaternion_is_missing_with_warning() {
        let t = parse(&format!("{HEAD}0,0,a,1,2,3,0.3,0,0,0\n1,0.1,a,1,2,3,1,0,0,0\n")).unwrap();
        assert!(!t.is_valid(0, 0));
        assert!(t.is_valid(1, 0));
        assert_eq!(t.warnings.len(), 1);
        assert!(t.warnings[0].message.contains("frame 0, sensor a"), "{}", t.warnings[0]);
    }

    /// Chunks of any size (here down to one row each) give the same take and
    /// the same errors at the same lines as one chunk.
    #[test]
    fn chunked_parsing_is_the_same_at_every_chunk_size() {
        let opts = ReadOptions::default();
        let mut good = String::from(HEAD);
        for f in 0..40 {
            let t = format!("{:.2}", f as f64 / 100.0);
            good += &format!("{f},{t},a,{f},2,3,1,0,0,0\r\n\n{f},{t},b,4,5,{f},0,1,0,0\n");
        }
        let whole = parse_csv_chunked(good.as_bytes(), "t.csv", &opts, 1 << 30).unwrap();
        for size in [1, 7, 64, 300] {
            let t = parse_csv_chunked(good.as_bytes(), "t.csv", &opts, size).unwrap();
            assert_eq!((t.frames, &t.sensors, t.fps), (whole.frames, &whole.sensors, whole.fps));
            assert!(t.positions.iter().zip(&whole.positions).all(|(a, b)| a == b));
            assert!(t.quats.iter().zip(&whole.quats).all(|(a, b)| a == b));
        }
        let bad = [
            good.replace("17,0.17,b,4,5,17", "17,0.17,b,4,x5,17"),
            good.replace("23,0.23,a,23,2,3,1,0,0,0", "23,0.23,a,23,2,3,1,0,0"),
            good.replace("31,0.31,b", "30,0.31,b"),
            good.replace("35,0.35,b,4,5,35,0,1,0,0\n", ""),
        ];
        for text in &bad {
            assert_ne!(text, &good);
            let want = parse_csv_chunked(text.as_bytes(), "t.csv", &opts, 1 << 30).unwrap_err().to_string();
            assert!(want.starts_with("t.csv:"), "{want}");
            for size in [1, 7, 64, 300] {
                let got = parse_csv_chunked(text.as_bytes(), "t.csv", &opts, size).unwrap_err().to_string();
                assert_eq!(got, want);
            }
        }
        // the line numbers count the blank lines: frame 17's second row is line 2 + 17 * 3 + 2
        let e = parse_csv_chunked(bad[0].as_bytes(), "t.csv", &opts, 7).unwrap_err().to_string();
        assert!(e.starts_with(&format!("t.csv:{}:", 2 + 17 * 3 + 2)), "{e}");
    }

    /// The exact decimal path gives what `str::parse` gives, bit for bit, and
    /// leaves everything else to it.
    #[test]
    fn plain_rows_parse_in_one_pass_as_the_general_path_parses_them() {
        let mut rng = crate::maths::rng::Rng::new(11);
        // the standard column order, a shuffled one with an extra column, and
        // that one with the extra column the drift_free flag
        let layouts = [
            Layout { col: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9], drift: None, ncols: 10 },
            Layout { col: [3, 0, 10, 9, 8, 7, 6, 5, 4, 2], drift: None, ncols: 11 },
            Layout { col: [3, 0, 10, 9, 8, 7, 6, 5, 4, 2], drift: Some(1), ncols: 11 },
        ];
        let mut fast = 0usize;
        let mut total = 0usize;
        for layout in &layouts {
            let (col, ncols) = (&layout.col, layout.ncols);
            let roles = roles(layout);
            for i in 0..50_000 {
                let mut fields: Vec<String> = vec![String::new(); ncols];
                for (c, f) in fields.iter_mut().enumerate() {
                    let x = (rng.uniform() - 0.5) * 10f64.powi((i % 9) as i32 - 3);
                    *f = match (i + c) % 6 {
                        0 => format!("{x:.6}"),
                        1 => format!("{x:.7}"),
                        2 => format!("{x:.8}"),
                        3 => format!("{x:.1}"),
                        4 => format!("{:.0}", x * 1e4),
                        _ => String::new(),
                    };
                }
                fields[col[0]] = format!("{}", i / 17);
                fields[col[2]] = ["pelvis", "\"l_hand\"", " chest ", "", "a\"b"][i % 5].to_string();
                if let Some(d) = layout.drift {
                    fields[d] = ["true", "\"false\"", " 1", "", "TRUE"][i % 5].to_string();
                }
                // now and then a field the fast path leaves to the general one
                if i % 11 == 0 {
                    let c = col[1 + i % 9];
                    let x = rng.uniform() - 0.5;
                    let odd = [
                        " 1.5",
                        "+2",
                        ".25",
                        "1e-3",
                        "nan",
                        "-",
                        "12345678.5",
                        "1234567890123456789012345",
                        "1.2.3",
                        &format!("{x:.9}"),
                        &format!("{x}"),
                    ];
                    fields[c] = odd[i % odd.len()].to_string();
                }
                let text = fields.join(",");
                let raw = text.as_bytes();
                let g = scan_row_general(raw, &mut Vec::new(), layout, 0, 1);
                let want = (g.frame, g.ncols, g.nums.map(f64::to_bits), g.bad, g.label, g.drift);
                if let Some(d) = layout.drift {
                    assert_eq!(&raw[g.drift.0..g.drift.1], fields[d].as_bytes(), "{text}");
                }
                total += 1;
                if let Some(row) = scan_row_fast(raw, &roles, 0, 1) {
                    fast += 1;
                    let got = (row.frame, row.ncols, row.nums.map(f64::to_bits), row.bad, row.label, row.drift);
                    assert_eq!(got, want, "{text}");
                }
            }
        }
        assert!(fast > total / 2, "the fast path took {fast} of {total} rows");
        // rows that must take the general path
        let roles = roles(&Layout { col: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9], drift: None, ncols: 10 });
        for text in [
            "1,0.5,a,1,2,3,1,0,0",
            "1,0.5,a,1,2,3,1,0,0,0,9",
            "1 ,0.5,a,1,2,3,1,0,0,0",
            "x,0.5,a,1,2,3,1,0,0,0",
            "1,0.5,a,1,2,3,1,0,0,0 ",
            "12345678901234567890123,0.5,a,1,2,3,1,0,0,0",
            "1,0.5,a,1,2,123456789012345678901234,1,0,0,0",
        ] {
            assert!(scan_row_fast(text.as_bytes(), &roles, 0, 1).is_none(), "{text}");
        }
    }

    #[test]
    fn exact_decimals_parse_as_the_standard_parser() {
        let mut rng = crate::maths::rng::Rng::new(7);
        let std_parse = |s: &str| -> Option<f64> { s.parse::<f64>().ok().filter(|v| v.is_finite()) };
        let mut fast = 0usize;
        for i in 0..200_000 {
            let x = (rng.uniform() - 0.5) * 10f64.powi(i % 13 - 4);
            let text = match i % 5 {
                0 => format!("{x:.6}"),
                1 => format!("{x:.7}"),
                2 => format!("{x}"),
                3 => format!("{x:.15}"),
                _ => format!("{x:.1}"),
            };
            let want = std_parse(&text).expect("a number");
            let got = parse_float(text.as_bytes()).expect("a number");
            assert_eq!(got.to_bits(), want.to_bits(), "{text}");
            fast += usize::from(parse_decimal_exact(text.as_bytes()).is_some());
        }
        assert!(fast > 150_000, "the exact path took only {fast} of 200000");
        for text in [
            "0",
            "-0",
            "-0.000000",
            "+1.5",
            "1.",
            ".5",
            "007.250",
            "9007199254740991",
            "9007199254740992",
            "12345678901234567890",
            "0.1234567890123456789012",
            "1e3",
            "-2.5E-3",
            "1.2.3",
            "-",
            "+",
            ".",
            "",
            "1-2",
            "nan",
            "inf",
            "0x10",
            "1,5",
            "- 1",
        ] {
            let want = std_parse(text.trim());
            let got = if text.is_empty() { None } else { parse_float(text.as_bytes()).filter(|v| !v.is_nan()) };
            assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits), "{text:?}");
        }
        assert_eq!(parse_int(b" 42 "), Some(42));
        assert_eq!(parse_int(b"-3"), Some(-3));
        assert_eq!(parse_int(b"4.0"), None);
        assert_eq!(parse_int(b"123456789012345678901"), None);
    }

    #[test]
    fn round_trip_through_writer() {
        let t = parse(&two_frames()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        write_csv(&t, &p).unwrap();
        let u = read_csv(&p, &ReadOptions::default()).unwrap();
        assert_eq!(u.sensors, t.sensors);
        assert_eq!(u.frames, 2);
        assert!((u.fps - 2.0).abs() < 1e-9);
        assert_eq!(u.position(0, 1), t.position(0, 1));
        assert!(!u.is_valid(1, 0));
        // a take without the mark is written as before: the ten columns alone
        assert!(!u.drift_free);
        assert!(std::fs::read_to_string(&p).unwrap().starts_with(HEAD));
    }

    #[test]
    fn a_drift_free_take_keeps_its_mark_through_the_writer() {
        let mut t = parse(&two_frames()).unwrap();
        t.drift_free = true;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.csv");
        write_csv(&t, &p).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(text.starts_with("frame,time,sensor,x,y,z,qw,qx,qy,qz,drift_free\n"), "{text}");
        // the missing sample's row too
        assert!(text.contains("1,0.500000,a,,,,,,,,true\n"), "{text}");
        let u = read_csv(&p, &ReadOptions::default()).unwrap();
        assert!(u.drift_free);
        assert_eq!(u.position(1, 1), t.position(1, 1));
        assert!(!u.is_valid(1, 0));
    }

    #[test]
    fn the_drift_free_column_is_one_flag_for_the_whole_take() {
        let head = "frame,time,sensor,x,y,z,qw,qx,qy,qz,Drift_Free\n";
        let rows = |a: &str, b: &str| format!("{head}0,0.0,a,1,2,3,1,0,0,0,{a}\n1,0.5,a,1,2,3,1,0,0,0,{b}\n");
        for (a, b, want) in [("TRUE", "1", true), ("0", "false", false), ("\"true\"", " true ", true)] {
            assert_eq!(parse(&rows(a, b)).unwrap().drift_free, want, "{a} {b}");
        }
        assert_eq!(
            err(&rows("true", "false")),
            "take.csv:3: drift_free is false here but true on the first row: one value for the whole take"
        );
        assert_eq!(err(&rows("yes", "yes")), "take.csv:2: drift_free \"yes\": expected true or false (or 1 or 0)");
        assert_eq!(err(&rows("", "")), "take.csv:2: drift_free \"\": expected true or false (or 1 or 0)");
    }
}
