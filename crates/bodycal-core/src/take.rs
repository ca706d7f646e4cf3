//! Takes: per-frame 6-DOF sensor poses (docs/formats.md "Take, CSV" / "Take, NPZ").
//!
//! In memory a take is two flat arrays indexed `frame * sensors + sensor`:
//! positions in metres and unit quaternions, whose rotation matrices
//! (`x_world = p + R x_local`, [`Take::rotation`]) the method works with; a
//! quaternion is 32 bytes where its matrix would be 72 (a long take's
//! samples are most of its memory). A missing sample is NaN in every
//! component.

use crate::error::{Error, Result};
use crate::maths::{Mat3, Quat, Vec3};
use rayon::prelude::*;

crate::choices! {
/// Length units of an input file (`--units`).
#[derive(Default)]
pub enum Units ("units") {
    #[default]
    M = "m",
    Cm = "cm",
    Mm = "mm",
    In = "in",
}
}

impl Units {
    /// Metres per unit.
    pub fn scale(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Cm => 0.01,
            Units::Mm => 0.001,
            Units::In => 0.0254,
        }
    }
    pub fn name(self) -> &'static str {
        crate::options::Choice::name(self)
    }
    /// Units as files label them (`m`, `metres`, `mm`, `inches`, ...).
    pub fn parse_label(s: &str) -> Option<Units> {
        match s.trim().to_ascii_lowercase().as_str() {
            "m" | "metre" | "meter" | "metres" | "meters" => Some(Units::M),
            "cm" => Some(Units::Cm),
            "mm" => Some(Units::Mm),
            "in" | "inch" | "inches" => Some(Units::In),
            _ => None,
        }
    }
}

/// A take in memory.
#[derive(Clone, Debug)]
pub struct Take {
    /// Sensor labels, in the order of the arrays' sensor axis.
    pub sensors: Vec<String>,
    /// Frames per second.
    pub fps: f64,
    /// Number of frames.
    pub frames: usize,
    /// Positions in metres, `frame * sensors + sensor`; NaN when missing.
    pub positions: Vec<Vec3>,
    /// Rotations (sensor-local to world) as unit quaternions, same
    /// indexing; NaN when missing. The rotation matrix of sample `i` is
    /// `Mat3::from_quat(quats[i])` ([`Take::rotation_at`]), exactly
    /// orthonormal.
    pub quats: Vec<Quat>,
    /// Non-fatal findings while reading (e.g. quaternions far from unit norm).
    pub warnings: Vec<crate::error::Warning>,
    /// Where the take came from (file name), for messages.
    pub origin: String,
    /// Time of the file's first frame (s): the file's time column where it
    /// has one (a take CSV, a tracker CSV), else 0.
    pub start_time: f64,
    /// The file's frame that is frame 0 here (a slice's start); frame `f`
    /// is at `start_time + (first_frame + f) / fps` ([`Take::time`]).
    pub first_frame: usize,
    /// Whether the positions come from a system that does not drift:
    /// optical ones (a C3D's marker clusters, [`crate::io::cluster`]; a
    /// tracker CSV whose column map says `drift = false`; an NPZ whose
    /// `drift_free` member is true, [`crate::io::npz`]; a take CSV whose
    /// `drift_free` column is, [`crate::io::csv`]). Step 1's
    /// `--offsets auto` then fits no slow offsets.
    pub drift_free: bool,
}

/// The farthest a position may lie from the origin (m): anything farther is
/// a unit mistake or garbage (1e308), refused rather than solved.
pub const MAX_POSITION_M: f64 = 1e5;

/// The frame rates a take may have (Hz), as `--fps` allows.
pub const FPS_RANGE: (f64, f64) = (1e-2, 1e5);

/// Refuses what no reader may turn into a sample: an infinite number (NaN
/// marks a missing sample; `inf` is an error in every input) and a
/// position farther than [`MAX_POSITION_M`] from the origin. `bad_rotation`
/// tells whether sample `i`'s rotation holds an infinite number. The error
/// names the first such frame and sensor.
pub(crate) fn check_samples(
    sensors: &[String],
    positions: &[Vec3],
    bad_rotation: impl Fn(usize) -> bool + Sync,
    origin: &str,
) -> Result<()> {
    let s = sensors.len().max(1);
    let infinite = |p: &Vec3| p.to_array().iter().any(|x| x.is_infinite());
    let bad_position = |p: &Vec3| infinite(p) || p.abs().max_element() > MAX_POSITION_M;
    let first = (0..positions.len()).into_par_iter().find_first(|&i| bad_position(&positions[i]) || bad_rotation(i));
    let Some(i) = first else { return Ok(()) };
    let (f, label) = (i / s, sensors.get(i % s).map_or("?", String::as_str));
    let p = positions[i];
    let what = if infinite(&p) || bad_rotation(i) {
        let which = if infinite(&p) { "position" } else { "rotation" };
        format!("its {which} holds an infinite number: write NaN (or leave the sample out) for a missing sample")
    } else {
        format!(
            "its position [{}, {}, {}] lies more than {} km from the origin: not a plausible position (are the units right?)",
            crate::options::number(p.x),
            crate::options::number(p.y),
            crate::options::number(p.z),
            MAX_POSITION_M / 1e3
        )
    };
    Err(Error::take(origin, format!("frame {f}, sensor {label}: {what}")))
}

/// Quaternion norms outside this range mark a sample as missing (docs/formats.md).
pub const QUAT_NORM_RANGE: (f64, f64) = (0.9, 1.1);

impl Take {
    /// A take from arrays; checks sizes and labels and makes every rotation
    /// exactly orthonormal (via its quaternion). Readers must refuse or mark
    /// missing matrices that are not rotations before calling this.
    pub fn new(
        sensors: Vec<String>,
        fps: f64,
        positions: Vec<Vec3>,
        rotations: Vec<Mat3>,
        origin: &str,
    ) -> Result<Take> {
        let frames = Take::check_parts(&sensors, fps, positions.len(), rotations.len(), origin)?;
        check_samples(&sensors, &positions, |i| rotations[i].to_cols_array().iter().any(|x| x.is_infinite()), origin)?;
        // Rotations are kept exactly orthonormal (step 1 relies on RᵀR = I):
        // the matrix of each one's quaternion.
        let quats = rotations.into_par_iter().map(|r| orthonormal_quat(&r)).collect();
        Ok(Take::of_samples(sensors, fps, frames, positions, quats, origin))
    }

    /// A take of checked samples: no warnings, time from 0 at frame 0.
    fn of_samples(
        sensors: Vec<String>,
        fps: f64,
        frames: usize,
        positions: Vec<Vec3>,
        quats: Vec<Quat>,
        origin: &str,
    ) -> Take {
        Take {
            sensors,
            fps,
            frames,
            positions,
            quats,
            warnings: Vec::new(),
            origin: origin.to_string(),
            start_time: 0.0,
            first_frame: 0,
            drift_free: false,
        }
    }

    /// A take of other samples (`frames` frames of `sensors`) with this
    /// take's rate, origin and time axis, and no warnings.
    pub(crate) fn with_samples(
        &self,
        sensors: Vec<String>,
        frames: usize,
        positions: Vec<Vec3>,
        quats: Vec<Quat>,
    ) -> Take {
        Take {
            sensors,
            fps: self.fps,
            frames,
            positions,
            quats,
            warnings: Vec::new(),
            origin: self.origin.clone(),
            start_time: self.start_time,
            first_frame: self.first_frame,
            drift_free: self.drift_free,
        }
    }

    /// The checks of [`Take::new`] on the parts; the number of frames.
    fn check_parts(
        sensors: &[String],
        fps: f64,
        n_positions: usize,
        n_rotations: usize,
        origin: &str,
    ) -> Result<usize> {
        let s = sensors.len();
        if s == 0 {
            return Err(Error::take(origin, "the take has no sensors"));
        }
        if n_positions % s != 0 || n_positions != n_rotations {
            return Err(Error::take(
                origin,
                format!(
                    "positions ({n_positions}) and rotations ({n_rotations}) do not hold the same whole number of frames of {s} sensors"
                ),
            ));
        }
        if !(fps.is_finite() && fps >= FPS_RANGE.0 && fps <= FPS_RANGE.1) {
            return Err(Error::take(
                origin,
                format!(
                    "frame rate {} Hz: expected {} to {} frames per second (give the rate with {})",
                    crate::options::number(fps),
                    FPS_RANGE.0,
                    FPS_RANGE.1,
                    crate::error::option("fps")
                ),
            ));
        }
        let mut seen = std::collections::HashSet::new();
        for l in sensors {
            if l.is_empty() || l.contains(',') || l.chars().any(char::is_whitespace) {
                return Err(Error::take(origin, format!("sensor label {l:?} is empty or contains a comma or space")));
            }
            if !seen.insert(l.as_str()) {
                return Err(Error::take(origin, format!("sensor label {l:?} appears twice")));
            }
        }
        let frames = n_positions / s;
        if frames == 0 {
            return Err(Error::take(origin, "the take has no frames"));
        }
        Ok(frames)
    }

    /// A take from positions and unit quaternions `(w, x, y, z)`. Samples
    /// whose quaternion norm lies outside [`QUAT_NORM_RANGE`] become missing
    /// and are counted in a warning.
    pub fn from_quaternions(
        sensors: Vec<String>,
        fps: f64,
        positions: Vec<Vec3>,
        quats_wxyz: &[[f64; 4]],
        origin: &str,
    ) -> Result<Take> {
        let mut positions = positions;
        let frames = Take::check_parts(&sensors, fps, positions.len(), quats_wxyz.len(), origin)?;
        check_samples(&sensors, &positions, |i| quats_wxyz[i].iter().any(|c| c.is_infinite()), origin)?;
        // one pass: the matrix, made orthonormal as `Take::new` makes it, and
        // the sample marked missing as `mark_missing` marks it
        let (quats, bad_norm): (Vec<Quat>, Vec<bool>) =
            positions.par_iter_mut().zip(quats_wxyz.par_iter()).map(|(p, q)| sample_quat_from_wxyz(p, q)).unzip();
        let bad = bad_norm.iter().filter(|&&b| b).count();
        let first_bad = bad_norm.iter().position(|&b| b);
        let s = sensors.len().max(1);
        let mut take = Take::of_samples(sensors, fps, frames, positions, quats, origin);
        if let Some(i) = first_bad {
            let w = format!(
                "{origin}: {bad} sample(s) with a quaternion norm outside {}..{} treated as missing (first: frame {}, sensor {})",
                QUAT_NORM_RANGE.0,
                QUAT_NORM_RANGE.1,
                i / s,
                take.sensors[i % s]
            );
            take.warnings.push(crate::error::Warning::new(crate::error::WarningKind::Reading, w));
        }
        Ok(take)
    }

    #[inline]
    pub fn n_sensors(&self) -> usize {
        self.sensors.len()
    }
    #[inline]
    pub fn idx(&self, frame: usize, sensor: usize) -> usize {
        frame * self.sensors.len() + sensor
    }
    #[inline]
    pub fn position(&self, frame: usize, sensor: usize) -> Vec3 {
        self.positions[self.idx(frame, sensor)]
    }
    #[inline]
    pub fn rotation(&self, frame: usize, sensor: usize) -> Mat3 {
        self.rotation_at(self.idx(frame, sensor))
    }
    /// The rotation matrix of sample `i` (`frame * sensors + sensor`).
    #[inline]
    pub fn rotation_at(&self, i: usize) -> Mat3 {
        Mat3::from_quat(self.quats[i])
    }
    /// Every sample's rotation matrix, in sample order.
    pub fn rotation_matrices(&self) -> Vec<Mat3> {
        self.quats.par_iter().map(|&q| Mat3::from_quat(q)).collect()
    }
    /// True when the sample is present (no NaN).
    #[inline]
    pub fn is_valid(&self, frame: usize, sensor: usize) -> bool {
        let i = self.idx(frame, sensor);
        !self.positions[i].x.is_nan() && !self.quats[i].x.is_nan()
    }
    pub fn sensor_index(&self, label: &str) -> Option<usize> {
        self.sensors.iter().position(|s| s == label)
    }
    /// Duration in seconds from the first to the last frame.
    pub fn duration(&self) -> f64 {
        (self.frames.saturating_sub(1)) as f64 / self.fps
    }

    /// Makes a sample missing in every component if any component is NaN
    /// (docs/formats.md: "A missing sample is NaN in every component").
    pub fn mark_missing(&mut self) {
        for i in 0..self.positions.len() {
            let p = self.positions[i];
            let r = self.quats[i];
            if !p.is_finite() || !r.is_finite() {
                self.positions[i] = Vec3::NAN;
                self.quats[i] = Quat::NAN;
            }
        }
    }

    /// Number of missing samples per sensor.
    pub fn missing_per_sensor(&self) -> Vec<usize> {
        let ns = self.n_sensors();
        // counts over blocks of frames in parallel, summed (integers: the
        // same for any split)
        (0..self.frames)
            .into_par_iter()
            .with_min_len(1024)
            .fold(
                || vec![0; ns],
                |mut out, f| {
                    for (s, o) in out.iter_mut().enumerate() {
                        if !self.is_valid(f, s) {
                            *o += 1;
                        }
                    }
                    out
                },
            )
            .reduce(
                || vec![0; ns],
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            )
    }

    /// The frames `[start, end)` as a new take.
    pub fn slice(&self, start: usize, end: usize) -> Take {
        let s = self.n_sensors();
        let end = end.min(self.frames);
        let start = start.min(end);
        let positions = self.positions[start * s..end * s].to_vec();
        let quats = self.quats[start * s..end * s].to_vec();
        let mut t = self.with_samples(self.sensors.clone(), end - start, positions, quats);
        t.first_frame += start;
        t
    }

    /// The time of frame `f` (s): `start_time + (first_frame + f) / fps`.
    pub fn time(&self, f: usize) -> f64 {
        self.start_time + (self.first_frame + f) as f64 / self.fps
    }

    /// The frames of `range` ([`crate::options::FrameRange`]) as a new take
    /// (the take itself when the range is the whole take); a range outside
    /// the take, empty or reversed is an error naming the option.
    pub fn select(self, range: &crate::options::FrameRange) -> Result<Take> {
        if range.is_all() {
            return Ok(self);
        }
        let (a, b) = range.resolve(self.frames, self.fps, self.start_time, self.first_frame)?;
        let mut t = self.slice(a, b);
        t.warnings = self.warnings;
        Ok(t)
    }

    /// Where sensor `s` first appears: the CSV line of its first row, else the origin.
    pub(crate) fn first_place_of_sensor(&self, s: usize) -> String {
        // CSV: header is line 1, frame 0 rows start at line 2.
        if self.origin.ends_with(".csv") {
            format!("{}:{}", self.origin, 2 + s)
        } else {
            self.origin.clone()
        }
    }
}

/// One sample from a position and a quaternion `(w, x, y, z)`, as
/// [`Take::from_quaternions`] makes it: the rotation matrix (NaN, and the
/// position made NaN, when the sample is missing), and whether the
/// quaternion's norm was outside [`QUAT_NORM_RANGE`].
pub fn sample_from_wxyz(p: &mut Vec3, q: &[f64; 4]) -> (Mat3, bool) {
    let (q, bad) = sample_quat_from_wxyz(p, q);
    (Mat3::from_quat(q), bad)
}

/// [`sample_from_wxyz`] with the rotation as a take holds it: the quaternion
/// whose matrix is the sample's rotation (NaN when missing).
pub fn sample_quat_from_wxyz(p: &mut Vec3, q: &[f64; 4]) -> (Quat, bool) {
    let (r, bad) = match quat_to_mat(q) {
        QuatSample::Valid(m) => (orthonormal_quat(&m), false),
        QuatSample::Missing => (Quat::NAN, false),
        QuatSample::BadNorm => (Quat::NAN, true),
    };
    if !p.is_finite() || !r.is_finite() {
        *p = Vec3::NAN;
        return (Quat::NAN, bad);
    }
    (r, bad)
}

enum QuatSample {
    Valid(Mat3),
    Missing,
    BadNorm,
}

fn quat_to_mat(q: &[f64; 4]) -> QuatSample {
    if q.iter().any(|c| c.is_nan()) {
        return QuatSample::Missing;
    }
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !(QUAT_NORM_RANGE.0..=QUAT_NORM_RANGE.1).contains(&n) {
        return QuatSample::BadNorm;
    }
    let quat = Quat::from_xyzw(q[1] / n, q[2] / n, q[3] / n, q[0] / n);
    QuatSample::Valid(Mat3::from_quat(quat))
}

/// The quaternion whose matrix is `r` made exactly orthonormal (NaN stays
/// NaN): `Mat3::from_quat` of it is the take's rotation.
pub fn orthonormal_quat(r: &Mat3) -> Quat {
    if r.is_nan() {
        Quat::NAN
    } else {
        crate::maths::quat_from_mat(r)
    }
}

/// The quaternion `(w, x, y, z)` of a rotation matrix, `w >= 0`.
pub fn mat_to_wxyz(m: &Mat3) -> [f64; 4] {
    let q = crate::maths::quat_from_mat(m);
    [q.w, q.x, q.y, q.z]
}
