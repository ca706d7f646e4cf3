//! Virtual markers for biomechanics pipelines (`markers.trc`,
//! `markers.c3d`): per frame every joint centre of the final skeleton, named
//! with its H-Anim joint name (the root point as the root joint), and with
//! [`MarkerOptions::sensors`] each sensor's origin as recorded
//! (`SENSOR_origin`), in the input's length units and world axes, at the
//! take's rate (docs/formats.md, "markers.trc and markers.c3d").
//!
//! A joint centre is missing at a frame where every sensor that places it
//! was missing there (the solve filled them from the neighbouring frames):
//! the sensors of its two segments, or of the nearest sensored segments
//! beyond a chain. A sensor's origin is missing where its sample was
//! missing or rejected as an outlier.

use crate::io::c3d::MarkerRecording;
use crate::maths::Vec3;
use crate::solve::Solution;
use crate::subject::Subject;
use crate::take::Units;
use std::sync::Arc;

/// What the marker files need beyond the solution.
#[derive(Clone, Debug, Default)]
pub struct MarkerOptions {
    /// Each sensor's origin as a marker too (`--markers-sensors`).
    pub sensors: bool,
    /// The input's length units: the markers are written in them.
    pub units: Units,
    /// A C3D input's markers, kept in `markers.c3d` before the virtual ones.
    pub input: Option<Arc<MarkerRecording>>,
}

/// The virtual markers of a solved take.
#[derive(Clone, Debug)]
pub struct VirtualMarkers {
    pub labels: Vec<String>,
    /// What each marker is (C3D `POINT:DESCRIPTIONS`).
    pub descriptions: Vec<String>,
    pub units: Units,
    pub rate: f64,
    pub frames: usize,
    /// `frame * markers + marker`, in `units`; NaN when missing.
    pub points: Vec<Vec3>,
}

impl VirtualMarkers {
    pub fn n_markers(&self) -> usize {
        self.labels.len()
    }
}

/// The sensors (subject order) that place the proximal joint of segment
/// `s`: the nearest sensored segment at or above its parent, and the nearest
/// sensored segments at or below `s` (through unsensored chain segments);
/// for the root, its own sensor or else those below it.
pub fn placing_sensors(cal: &Subject, s: usize) -> Vec<usize> {
    let t = &cal.template;
    let mut out = Vec::new();
    if let Some(mut p) = t.segments[s].parent {
        loop {
            if let Some(i) = cal.segments[p].sensor {
                out.push(i);
                break;
            }
            match t.segments[p].parent {
                Some(q) => p = q,
                None => break,
            }
        }
    }
    let mut stack = vec![s];
    while let Some(x) = stack.pop() {
        match cal.segments[x].sensor {
            Some(i) => out.push(i),
            None => stack.extend(t.segments[x].children.iter().copied()),
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// Labels that are not already taken by `taken` (a C3D input's markers):
/// a clashing label gets `_bodycal` appended.
fn unique(label: String, taken: &[String]) -> String {
    if taken.contains(&label) {
        format!("{label}_bodycal")
    } else {
        label
    }
}

/// The virtual markers' labels: each segment's joint (in template order),
/// then with [`MarkerOptions::sensors`] each sensor's `SENSOR_origin` (in
/// the subject's sensor order).
pub fn marker_labels(cal: &Subject, opts: &MarkerOptions) -> Vec<String> {
    let taken: &[String] = opts.input.as_ref().map_or(&[], |r| &r.labels);
    let mut labels: Vec<String> = cal.template.segments.iter().map(|s| unique(s.joint.clone(), taken)).collect();
    if opts.sensors {
        labels.extend(cal.sensors().iter().map(|name| unique(format!("{name}_origin"), taken)));
    }
    labels
}

/// The virtual markers of `sol` with `opts`.
pub fn virtual_markers(sol: &Solution, opts: &MarkerOptions) -> VirtualMarkers {
    let cal = &sol.subject;
    let t = &cal.template;
    let take = &sol.prepared;
    let ns = cal.segments.len();
    let n_sensors = take.n_sensors();
    let frames = sol.frames;
    // the samples the solve filled (missing, or outliers), frame * sensors + sensor
    let mut filled = vec![false; frames * n_sensors];
    for &(f, i) in &sol.report.filled {
        filled[f * n_sensors + i] = true;
    }
    let labels = marker_labels(cal, opts);
    let mut descriptions = Vec::new();
    for (s, seg) in t.segments.iter().enumerate() {
        descriptions.push(match (&cal.joints[s], seg.parent) {
            (Some(j), Some(p)) => format!(
                "bodycal joint centre {} ({} joint of {} and {})",
                seg.joint,
                j.kind.name(),
                t.segments[p].name,
                seg.name
            ),
            _ => format!("bodycal root point {} of {}", seg.joint, seg.name),
        });
    }
    let placing: Vec<Vec<usize>> = (0..ns).map(|s| placing_sensors(cal, s)).collect();
    let sensors: Vec<(usize, &str)> =
        if opts.sensors { cal.sensors().into_iter().enumerate().collect() } else { Vec::new() };
    for &(_, name) in &sensors {
        descriptions.push(format!("bodycal sensor origin {name}, as recorded"));
    }
    let k = 1.0 / opts.units.scale();
    let width = labels.len();
    let mut points = Vec::with_capacity(frames * width);
    for f in 0..frames {
        let row = &filled[f * n_sensors..(f + 1) * n_sensors];
        for (s, p) in sol.joint_positions(f).into_iter().enumerate() {
            let seen = placing[s].iter().any(|&i| !row[i]);
            points.push(if seen { p * k } else { Vec3::NAN });
        }
        for &(i, _) in &sensors {
            points.push(if row[i] { Vec3::NAN } else { recorded_position(sol, f, i) * k });
        }
    }
    VirtualMarkers { labels, descriptions, units: opts.units, rate: sol.fps, frames, points }
}

/// Sensor `i`'s position at frame `f` as recorded: the prepared take's,
/// with the soft-tissue compensation taken back (it moved the sensor by
/// `R_s D_s`, [`crate::subject::soft_tissue`], where the sensor across its
/// proximal joint was present too) and the calibration take's slow offset
/// put back ([`crate::calibrate::offsets`]). Only for samples the solve did
/// not fill.
fn recorded_position(sol: &Solution, f: usize, i: usize) -> Vec3 {
    let take = &sol.prepared;
    let n = take.n_sensors();
    let (pos, rot) = (&take.positions[f * n..(f + 1) * n], &take.quats[f * n..(f + 1) * n]);
    let was_present = |k: usize| sol.report.filled.binary_search(&(f, k)).is_err();
    let mut p = pos[i];
    for m in sol.subject.soft_tissue.sensors.iter().filter(|m| m.sensor == i) {
        if !was_present(m.across) {
            continue;
        }
        if let Some(d) = m.offset_in(pos, rot) {
            p -= crate::maths::Mat3::from_quat(rot[i]) * d;
        }
    }
    match &sol.calibration.offsets {
        Some(o) => p + o.shift(f, i),
        None => p,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::analysis::simulate::{self, NoiseLevel, SimulateOptions};
    use crate::solve::{self, NoProgress, SolveOptions};
    use crate::subject::template::Template;
    use crate::take::Take;

    /// A short simulated take with a gap in the left forearm's and the left
    /// hand's sensors (frames 100-119) and the whole of frame 200 missing.
    pub(crate) fn solved_with_gaps(frames: usize) -> (Take, Solution) {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/cmu");
        let motion = simulate::read_motions(&[dir.join("131_01.bvh")]).unwrap();
        let opts = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
        let (take, _) = simulate::simulate(&motion, &opts).unwrap();
        let mut take = take.slice(0, frames);
        let n = take.n_sensors();
        let gap: Vec<usize> =
            ["l_forearm", "l_hand"].iter().map(|s| take.sensors.iter().position(|x| x == s).unwrap()).collect();
        for f in 100..120 {
            for &i in &gap {
                take.positions[f * n + i] = Vec3::NAN;
            }
        }
        for i in 0..n {
            take.positions[200 * n + i] = Vec3::NAN;
        }
        take.mark_missing();
        let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
        (take, sol)
    }

    #[test]
    fn joint_centres_and_sensor_origins_with_their_gaps() {
        let (take, sol) = solved_with_gaps(300);
        let opts = MarkerOptions { sensors: true, units: Units::Mm, input: None };
        let vm = virtual_markers(&sol, &opts);
        let ns = sol.segments();
        let n = vm.n_markers();
        assert_eq!(n, ns + take.n_sensors());
        assert_eq!(vm.labels[0], "HumanoidRoot");
        assert_eq!(vm.labels[ns], format!("{}_origin", sol.subject.sensors()[0]));
        let t = &sol.subject.template;
        let col = |name: &str| vm.labels.iter().position(|l| l == name).unwrap();
        // joint centres in mm where seen
        let f = 50;
        for (s, p) in sol.joint_positions(f).iter().enumerate() {
            assert!((vm.points[f * n + s] - *p * 1000.0).length() < 1e-9);
        }
        // the wrist is placed by the forearm and hand sensors only: missing in
        // their gap; the elbow (upper arm still seen) is not; frame 200: all
        for f in [100, 119] {
            assert!(vm.points[f * n + col("l_wrist")].is_nan());
            assert!(vm.points[f * n + col("l_elbow")].is_finite());
            assert!(vm.points[f * n + col("l_hand_origin")].is_nan());
        }
        assert!(vm.points[120 * n + col("l_wrist")].is_finite());
        assert!((0..n).all(|k| vm.points[200 * n + k].is_nan()));
        // a chain joint (vl1) is placed through the chain by the pelvis and chest sensors
        let vl1 = t.joint_index("vl1").unwrap();
        let mut placing: Vec<&str> =
            placing_sensors(&sol.subject, vl1).iter().map(|&i| sol.subject.sensors()[i]).collect();
        placing.sort_unstable();
        assert_eq!(placing, ["chest", "pelvis"]);
        // sensor origins as recorded (soft-tissue compensation taken back)
        let binding = crate::subject::bind::Binding::for_template(t, &take).unwrap();
        let bound = binding.apply(take.clone());
        let mut checked = 0;
        for f in (0..sol.frames).step_by(7) {
            for (i, name) in sol.subject.sensors().iter().enumerate() {
                let v = vm.points[f * n + col(&format!("{name}_origin"))];
                if v.is_finite() {
                    assert!((v - bound.position(f, i) * 1000.0).length() < 1e-6, "{name} at {f}");
                    checked += 1;
                } else {
                    let outlier = sol.outliers.contains(&(f, i));
                    assert!(!bound.is_valid(f, i) || outlier, "{name} at {f}");
                }
            }
        }
        assert!(checked > 500);
        assert!(!sol.subject.soft_tissue.sensors.is_empty(), "the check must cover the compensation");
    }
}
