//! Wide-CSV tracker exports (one row per frame, columns per sensor) read
//! through a column map, so Polhemus/Ascension logs, OptiTrack Motive rigid
//! bodies and SteamVR/Unity logs load without conversion scripts.
//!
//! A column map is TOML (`column_maps/*.toml` are the built-in presets):
//! ```toml
//! header = true           # the first line (after `skip`) names the columns (default true)
//! skip = 0                # lines before the header / the data (Motive's metadata)
//! delimiter = ","         # one character, "tab" or "whitespace" (default ",")
//! time = "Time"           # time column; or `rate = 120.0` (Hz) when there is none
//! time_units = "s"        # s | ms | us (default s)
//! units = "mm"            # position units (m | cm | mm | in), or `scale = 0.6` (metres per unit)
//! handedness = "right"    # "left": the file's axes are left-handed (Unity)
//! mirror = "z"            # the axis mirrored to make a left-handed file right-handed (default z)
//!
//! [[sensor]]
//! label = "r_hand"
//! position = ["X", "Y", "Z"]          # column names (header) or numbers (1-based, like awk)
//! quaternion = [7, 8, 9, 10]           # with quaternion_order = "wxyz" or "xyzw"
//! quaternion_order = "xyzw"
//! # or euler = ["Az", "El", "Roll"], euler_order = "ZYX", angles = "deg" | "rad":
//! #   R = R_Z(Az) R_Y(El) R_X(Roll), the axes in matrix-product (intrinsic) order
//! rotation = "sensor_to_world"         # or "world_to_sensor": the file stores the inverse
//! ```
//! An empty field or `nan` makes that sensor's sample missing.
//!
//! Left-handed files (Unity: x right, y up, z forward) become right-handed by
//! mirroring one axis, `M = diag(1, 1, -1)` for `mirror = "z"`: positions
//! `p' = M p`, rotations `R' = M R M` (the sensor's own z is mirrored too, so
//! `R'` is again a proper rotation; for a quaternion `(w, x, y, z)` this is
//! `(w, -x, -y, z)`). Units are metres after reading; an explicit `--units`
//! that disagrees with the map's `units`/`scale` is an error.

use crate::error::{did_you_mean, Error, Result};
use crate::io::ReadOptions;
use crate::maths::{Mat3, Quat, Vec3};
use crate::take::{Take, Units, QUAT_NORM_RANGE};
use serde::Deserialize;
use std::path::Path;

/// Built-in column maps, by name (`--column-map NAME`).
pub const PRESETS: &[(&str, &str)] = &[("vr-trackers", include_str!("../../column_maps/vr-trackers.toml"))];

#[derive(Clone, Debug)]
pub enum Column {
    /// 1-based column number.
    Number(i64),
    Name(String),
}

impl<'de> Deserialize<'de> for Column {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Column, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Column;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a column: its number (1 for the first) or its header name")
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> std::result::Result<Column, E> {
                Ok(Column::Number(n))
            }
            fn visit_u64<E: serde::de::Error>(self, n: u64) -> std::result::Result<Column, E> {
                i64::try_from(n).map(Column::Number).map_err(|_| E::custom(format!("column {n} does not exist")))
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> std::result::Result<Column, E> {
                Ok(Column::Name(s.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorColumns {
    pub label: String,
    pub position: [Column; 3],
    pub quaternion: Option<[Column; 4]>,
    pub quaternion_order: Option<String>,
    pub euler: Option<[Column; 3]>,
    pub euler_order: Option<String>,
    pub angles: Option<String>,
    pub rotation: Option<String>,
}

/// A column map (module doc).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnMap {
    pub name: Option<String>,
    #[serde(default = "yes")]
    pub header: bool,
    #[serde(default)]
    pub skip: usize,
    pub delimiter: Option<String>,
    pub time: Option<Column>,
    pub time_units: Option<String>,
    pub rate: Option<f64>,
    pub units: Option<String>,
    pub scale: Option<f64>,
    pub handedness: Option<String>,
    pub mirror: Option<String>,
    /// Whether the device's positions may drift slowly (a magnetic
    /// tracker's field; default true); `false` for an optical one, whose
    /// take step 1 fits no slow offsets to (`--offsets auto`).
    #[serde(default = "yes")]
    pub drift: bool,
    pub sensor: Vec<SensorColumns>,
    /// Where the map came from, for messages.
    #[serde(skip)]
    pub origin: String,
}

fn yes() -> bool {
    true
}

impl ColumnMap {
    pub fn from_toml_str(text: &str, origin: &str) -> Result<ColumnMap> {
        let mut map: ColumnMap = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| format!(":{}", text[..s.start.min(text.len())].matches('\n').count() + 1));
            Error::take(format!("{origin}{}", line.unwrap_or_default()), e.message().to_string())
        })?;
        map.origin = origin.to_string();
        if let Some(r) = map.rate {
            let (lo, hi) = crate::take::FPS_RANGE;
            if !(r.is_finite() && (lo..=hi).contains(&r)) {
                let r = crate::options::number(r);
                return Err(Error::take(origin, format!("rate {r}: expected {lo} to {hi} frames per second")));
            }
        }
        if let Some(sc) = map.scale {
            if !(sc.is_finite() && sc > 0.0 && sc <= 1e3) {
                let sc = crate::options::number(sc);
                return Err(Error::take(
                    origin,
                    format!("scale {sc}: expected a positive number of metres per unit, at most 1000"),
                ));
            }
        }
        if map.sensor.is_empty() {
            return Err(Error::take(origin, "the column map has no [[sensor]]"));
        }
        Ok(map)
    }

    /// A map file, or a preset name when no such file exists.
    pub fn resolve(arg: &Path) -> Result<ColumnMap> {
        if arg.is_file() {
            let text = std::fs::read_to_string(arg).map_err(|e| Error::io(arg, e))?;
            return ColumnMap::from_toml_str(&text, &arg.display().to_string());
        }
        let name = arg.to_string_lossy();
        match PRESETS.iter().find(|(n, _)| *n == name) {
            Some((n, text)) => ColumnMap::from_toml_str(text, &format!("preset {n}")),
            None => {
                let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
                Err(Error::take(
                    name.to_string(),
                    format!("no such column map file, and not a preset (presets: {})", names.join(", ")),
                ))
            }
        }
    }
}

pub fn read_tracker(path: &Path, map: &ColumnMap, opts: &ReadOptions) -> Result<Take> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let origin = path.display().to_string();
    let text = String::from_utf8(bytes).map_err(|_| Error::take(&origin, "not UTF-8 text"))?;
    parse_tracker(&text, &origin, map, opts)
}

enum Rot {
    Quat { cols: [usize; 4], xyzw: bool },
    Euler { cols: [usize; 3], axes: [Vec3; 3], to_rad: f64 },
}

struct Plan {
    label: String,
    pos: [usize; 3],
    rot: Rot,
    inverse: bool,
}

/// Parses tracker text; `origin` names the file in messages.
pub fn parse_tracker(text: &str, origin: &str, map: &ColumnMap, opts: &ReadOptions) -> Result<Take> {
    let m_err = |msg: String| Error::take(&map.origin, msg);
    let delim = match map.delimiter.as_deref() {
        None => Some(','),
        Some("tab") | Some("\t") => Some('\t'),
        Some("whitespace") => None,
        Some(d) if d.chars().count() == 1 => d.chars().next(),
        Some(d) => return Err(m_err(format!("delimiter {d:?}: expected one character, \"tab\" or \"whitespace\""))),
    };
    let split = |line: &str| -> Vec<String> {
        let clean = |f: &str| f.trim().trim_matches('"').trim().to_string();
        match delim {
            Some(c) => line.split(c).map(clean).collect(),
            None => line.split_whitespace().map(clean).collect(),
        }
    };
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim_end_matches('\r'))).skip(map.skip);
    let header: Option<(usize, Vec<String>)> = if map.header {
        let (n, l) = lines.next().ok_or_else(|| Error::take(origin, "the file has no header line"))?;
        Some((n, split(l)))
    } else {
        None
    };
    let resolve = |c: &Column, what: &str| -> Result<usize> {
        match c {
            Column::Number(n) if *n >= 1 => Ok(*n as usize - 1),
            Column::Number(n) => Err(m_err(format!("column {n} ({what}): columns are numbered from 1"))),
            Column::Name(name) => {
                let Some((line, h)) = &header else {
                    return Err(m_err(format!("column {name:?} ({what}) is a name but the map says header = false")));
                };
                let hits: Vec<usize> = h.iter().enumerate().filter(|(_, x)| *x == name).map(|(i, _)| i).collect();
                match hits.as_slice() {
                    [i] => Ok(*i),
                    [] => {
                        let hint = h
                            .iter()
                            .find(|x| x.eq_ignore_ascii_case(name))
                            .map(String::as_str)
                            .or_else(|| did_you_mean(name, h.iter().map(String::as_str)))
                            .map(|c| format!("; did you mean {c:?}?"))
                            .unwrap_or_default();
                        Err(m_err(format!("column {name:?} ({what}) is not in the header of {origin}:{line}{hint}")))
                    }
                    many => Err(m_err(format!(
                        "column {name:?} ({what}) appears {} times in the header of {origin}:{line} (columns {}): use its number",
                        many.len(),
                        many.iter().map(|i| (i + 1).to_string()).collect::<Vec<_>>().join(", ")
                    ))),
                }
            }
        }
    };
    // the plan: every column resolved before reading a line
    let mut plans = Vec::new();
    let mut names: Vec<String> = Vec::new(); // component name per column index, for messages
    let mut name_col = |i: usize, what: String| {
        if names.len() <= i {
            names.resize(i + 1, String::new());
        }
        names[i] = what;
    };
    for s in &map.sensor {
        let l = &s.label;
        let mut pos = [0; 3];
        for (k, c) in s.position.iter().enumerate() {
            let what = format!("{} of {l}", ["x", "y", "z"][k]);
            pos[k] = resolve(c, &what)?;
            name_col(pos[k], what);
        }
        let rot = match (&s.quaternion, &s.euler) {
            (Some(q), None) => {
                let xyzw = match s.quaternion_order.as_deref() {
                    Some("wxyz") => false,
                    Some("xyzw") => true,
                    o => {
                        return Err(m_err(format!("sensor {l}: quaternion_order {o:?}: expected \"wxyz\" or \"xyzw\"")))
                    }
                };
                let comp = if xyzw { ["qx", "qy", "qz", "qw"] } else { ["qw", "qx", "qy", "qz"] };
                let mut cols = [0; 4];
                for k in 0..4 {
                    let what = format!("{} of {l}", comp[k]);
                    cols[k] = resolve(&q[k], &what)?;
                    name_col(cols[k], what);
                }
                Rot::Quat { cols, xyzw }
            }
            (None, Some(e)) => {
                let order = s.euler_order.as_deref().unwrap_or_default().to_ascii_lowercase();
                let axes: Vec<Vec3> = order.chars().filter_map(axis).collect();
                if axes.len() != 3 || order.len() != 3 || axes[0] == axes[1] || axes[1] == axes[2] {
                    return Err(m_err(format!(
                        "sensor {l}: euler_order {:?}: expected three of x, y, z, no axis twice in a row (e.g. \"ZYX\")",
                        s.euler_order
                    )));
                }
                let to_rad = match s.angles.as_deref() {
                    Some("deg") => std::f64::consts::PI / 180.0,
                    Some("rad") => 1.0,
                    a => return Err(m_err(format!("sensor {l}: angles {a:?}: expected \"deg\" or \"rad\""))),
                };
                let mut cols = [0; 3];
                for k in 0..3 {
                    let what = format!("r{} of {l}", order.as_bytes()[k] as char);
                    cols[k] = resolve(&e[k], &what)?;
                    name_col(cols[k], what);
                }
                Rot::Euler { cols, axes: [axes[0], axes[1], axes[2]], to_rad }
            }
            _ => return Err(m_err(format!("sensor {l}: give either `quaternion` or `euler` columns"))),
        };
        let inverse = match s.rotation.as_deref() {
            None | Some("sensor_to_world") => false,
            Some("world_to_sensor") => true,
            Some(r) => {
                return Err(m_err(format!("sensor {l}: rotation {r:?}: \"sensor_to_world\" or \"world_to_sensor\"")))
            }
        };
        plans.push(Plan { label: l.clone(), pos, rot, inverse });
    }
    let time_col = match &map.time {
        Some(c) => {
            let i = resolve(c, "time")?;
            name_col(i, "time".into());
            Some(i)
        }
        None => None,
    };
    let time_scale = match map.time_units.as_deref() {
        None | Some("s") => 1.0,
        Some("ms") => 1e-3,
        Some("us") => 1e-6,
        Some(u) => return Err(m_err(format!("time_units {u:?}: expected s, ms or us"))),
    };
    let scale = length_scale(map, opts.units)?;
    let mirror = match (map.handedness.as_deref(), map.mirror.as_deref()) {
        (None | Some("right"), None) => None,
        (Some("left"), m) => Some(match m.unwrap_or("z") {
            "x" => Vec3::X,
            "y" => Vec3::Y,
            "z" => Vec3::Z,
            o => return Err(m_err(format!("mirror {o:?}: expected x, y or z"))),
        }),
        (Some("right") | None, Some(_)) => {
            return Err(m_err("`mirror` is only used with handedness = \"left\"".into()))
        }
        (Some(h), _) => return Err(m_err(format!("handedness {h:?}: expected \"right\" or \"left\""))),
    };
    let mm = mirror.map(|a| Mat3::from_diagonal(Vec3::ONE - 2.0 * a));

    // the data
    let s = plans.len();
    let mut positions = Vec::new();
    let mut rotations = Vec::new();
    let mut times = Vec::new();
    let (mut bad_norm, mut first_bad) = (0usize, None);
    for (n, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields = split(line);
        let get = |i: usize| -> Result<f64> {
            let f = fields.get(i).ok_or_else(|| {
                Error::take(
                    format!("{origin}:{n}"),
                    format!("column {} ({}) is missing: the line has {} fields", i + 1, names[i], fields.len()),
                )
            })?;
            if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                return Ok(f64::NAN);
            }
            f.parse::<f64>().map_err(|_| {
                Error::take(format!("{origin}:{n}"), format!("column {} ({}): {f:?} is not a number", i + 1, names[i]))
            })
        };
        if let Some(t) = time_col {
            times.push(get(t)? * time_scale);
        }
        for p in &plans {
            let pos = Vec3::new(get(p.pos[0])?, get(p.pos[1])?, get(p.pos[2])?) * scale;
            let mut r = match &p.rot {
                Rot::Quat { cols, xyzw } => {
                    let v = [get(cols[0])?, get(cols[1])?, get(cols[2])?, get(cols[3])?];
                    let (w, x, y, z) = if *xyzw { (v[3], v[0], v[1], v[2]) } else { (v[0], v[1], v[2], v[3]) };
                    let norm = (w * w + x * x + y * y + z * z).sqrt();
                    if norm.is_nan() {
                        Mat3::NAN
                    } else if !(QUAT_NORM_RANGE.0..=QUAT_NORM_RANGE.1).contains(&norm) {
                        bad_norm += 1;
                        first_bad.get_or_insert(n);
                        Mat3::NAN
                    } else {
                        Mat3::from_quat(Quat::from_xyzw(x / norm, y / norm, z / norm, w / norm))
                    }
                }
                Rot::Euler { cols, axes, to_rad } => {
                    let mut r = Mat3::IDENTITY;
                    for k in 0..3 {
                        r *= Mat3::from_axis_angle(axes[k], get(cols[k])? * to_rad);
                    }
                    r
                }
            };
            if p.inverse {
                r = r.transpose();
            }
            let (pos, r) = match mm {
                Some(m) => (m * pos, m * r * m),
                None => (pos, r),
            };
            positions.push(pos);
            rotations.push(r);
        }
    }
    let frames = positions.len() / s.max(1);
    if frames == 0 {
        return Err(Error::take(origin, "the file has no data lines"));
    }
    let fps = match (opts.fps, time_col, map.rate) {
        (Some(f), _, _) => f,
        (None, Some(_), _) => {
            let (t0, t1) = (times[0], times[frames - 1]);
            if frames < 2 || t1.partial_cmp(&t0) != Some(std::cmp::Ordering::Greater) {
                return Err(Error::take(origin, "cannot derive the frame rate from the time column; give ⟨fps⟩"));
            }
            (frames - 1) as f64 / (t1 - t0)
        }
        (None, None, Some(r)) => r,
        (None, None, None) => {
            return Err(m_err(format!(
                "no time column and no rate for {origin}: add `rate = ...` (Hz) to the column map or give ⟨fps⟩"
            )))
        }
    };
    let labels = plans.iter().map(|p| p.label.clone()).collect();
    let mut take = Take::new(labels, fps, positions, rotations, origin)?;
    take.drift_free = !map.drift;
    if let Some(&t0) = times.first().filter(|t| t.is_finite()) {
        take.start_time = t0;
    }
    take.mark_missing();
    if let Some(l) = first_bad {
        take.warnings.push(crate::error::Warning::new(
            crate::error::WarningKind::Reading,
            format!(
            "{origin}: {bad_norm} sample(s) with a quaternion norm outside {}..{} treated as missing (first: line {l})",
            QUAT_NORM_RANGE.0, QUAT_NORM_RANGE.1
        ),
        ));
    }
    Ok(take)
}

fn axis(c: char) -> Option<Vec3> {
    match c.to_ascii_lowercase() {
        'x' => Some(Vec3::X),
        'y' => Some(Vec3::Y),
        'z' => Some(Vec3::Z),
        _ => None,
    }
}

/// The units of a tracker export's positions: the map's `units`, its
/// `scale` when that is one of [`Units`] (metres for any other scale, the
/// positions being read into metres), else the user's `--units`.
pub fn positions_units(map: &ColumnMap, user: Units) -> Units {
    match (map.units.as_deref().and_then(Units::parse_label), map.scale) {
        (Some(u), _) => u,
        (None, Some(s)) => [Units::Mm, Units::Cm, Units::M, Units::In]
            .into_iter()
            .find(|u| (u.scale() - s).abs() <= 1e-12 * s)
            .unwrap_or(Units::M),
        (None, None) => user,
    }
}

/// Metres per file unit from the map's `units`/`scale` and the user's `--units`.
fn length_scale(map: &ColumnMap, user: Units) -> Result<f64> {
    let declared = match (&map.units, map.scale) {
        (Some(_), Some(_)) => return Err(Error::take(&map.origin, "give `units` or `scale`, not both")),
        (Some(u), None) => {
            let units = Units::parse_label(u)
                .ok_or_else(|| Error::take(&map.origin, format!("units {u:?}: expected m, cm, mm or in")))?;
            Some((units.scale(), format!("units = {:?}", units.name())))
        }
        (None, Some(s)) if s.is_finite() && s > 0.0 => Some((s, format!("scale = {s} m per unit"))),
        (None, Some(s)) => return Err(Error::take(&map.origin, format!("scale {s}: expected a positive number"))),
        (None, None) => None,
    };
    match declared {
        Some((s, what)) if user != Units::M && (s - user.scale()).abs() > 1e-12 * s => {
            Err(Error::take(&map.origin, format!("⟨units⟩ {} disagrees with the column map's {what}", user.name())))
        }
        Some((s, _)) => Ok(s),
        None => Ok(user.scale()),
    }
}

/// Wide tracker exports read through a column map (docs/formats.md,
/// "Tracker CSV and column maps"): any file given with a column map.
pub struct TrackerCsv;

impl crate::io::Reader for TrackerCsv {
    fn name(&self) -> &'static str {
        "tracker CSV"
    }
    fn extensions(&self) -> &'static [&'static str] {
        &[]
    }
    fn claims(&self, ext: &str, request: &crate::io::Request) -> bool {
        request.column_map.is_some() && ext != "c3d"
    }
    fn read(&self, path: &Path, request: &crate::io::Request) -> Result<(Take, crate::io::RecordingInfo)> {
        let m = request.column_map.expect("claimed with a column map");
        let map = ColumnMap::resolve(m)?;
        let take = read_tracker(path, &map, request.opts)?;
        let info = crate::io::RecordingInfo {
            column_map: Some(map.origin.clone()),
            ..crate::io::RecordingInfo::plain(crate::io::Format::Tracker, positions_units(&map, request.opts.units))
        };
        Ok((take, info))
    }
}

#[cfg(test)]
#[path = "tracker_tests.rs"]
mod tests;
