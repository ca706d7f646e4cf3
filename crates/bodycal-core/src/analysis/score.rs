//! Scoring against a simulated take's truth (docs/formats.md "Simulation"):
//! per joint, the median over frames of the 3-D distance between the
//! estimate and the true centre; then the median and maximum over the 14
//! joints from `l_hip` to `r_wrist`. Joints whose range of motion in the take
//! is under 5°, or whose centre the take does not determine ([`undetermined`]),
//! are not scored.

use crate::analysis::simulate::Truth;
use crate::maths::stats::quantile;
use crate::maths::Vec3;
use crate::solve::Solution;
use crate::subject::report::CalibrationReport;
use crate::subject::Subject;
use crate::take::Take;

/// The scored joints (docs/formats.md).
pub const SCORED: [&str; 14] = [
    "l_hip",
    "l_knee",
    "l_ankle",
    "r_hip",
    "r_knee",
    "r_ankle",
    "l_sternoclavicular",
    "l_shoulder",
    "l_elbow",
    "l_wrist",
    "r_sternoclavicular",
    "r_shoulder",
    "r_elbow",
    "r_wrist",
];

/// Minimum range of motion (degrees) for a joint to be scored.
pub const MIN_ROM_DEG: f64 = 5.0;

#[derive(Clone, Debug)]
pub struct JointScore {
    pub name: String,
    /// Median error over frames (m).
    pub median: f64,
    /// 95th percentile over frames (m).
    pub p95: f64,
    pub rom_deg: f64,
    pub scored: bool,
    /// Why the take does not determine the joint's centre, if it does not
    /// ([`undetermined`]); such a joint is not scored.
    pub undetermined: Option<String>,
}

#[derive(Clone, Debug)]
pub struct Score {
    pub joints: Vec<JointScore>,
}

impl Score {
    fn scored(&self) -> Vec<f64> {
        self.joints.iter().filter(|j| j.scored).map(|j| j.median).collect()
    }
    /// Median over the scored joints (m).
    pub fn median(&self) -> f64 {
        let mut v = self.scored();
        quantile(&mut v, 0.5)
    }
    /// Maximum over the scored joints (m).
    pub fn max(&self) -> f64 {
        self.scored().into_iter().fold(0.0, f64::max)
    }
    pub fn joint(&self, name: &str) -> Option<&JointScore> {
        self.joints.iter().find(|j| j.name == name)
    }
}

/// Why a take does not determine a joint's centre, from what step 1 saw of
/// the joint (the same for every method fitted to the take): `None` when it
/// does.
/// - No rotation above the noise: the three least-seen directions of eq. (6)
///   turned less than `max(1.5°, 4 × noise)` rms (the fixed-joint test of
///   step 1, docs/method.md): the centre is wherever a prior puts it. The
///   range of motion alone is no test: noise and soft tissue give a joint
///   that never moves a range above 5° (the CMU clavicles at hard noise).
///
/// A fixed angle bound on the second least-seen direction (5° rms) was
/// tried and left out: on clean takes it dropped wrists placed to 0.2 mm
/// and on noisy short takes it named none (development part of the
/// accuracy suite); what a short take leaves uncertain is stated by the
/// bootstrap's radius instead.
pub fn undetermined(fit: &crate::subject::report::FitStats) -> Option<String> {
    let noise_thr = (4.0 * fit.noise_deg).max(1.5);
    if fit.angles_deg[2] < noise_thr {
        return Some(format!(
            "no rotation above the noise ({:.1} deg rms about the third least-seen axis, threshold {noise_thr:.1})",
            fit.angles_deg[2]
        ));
    }
    None
}

fn score_with(
    cal: &Subject,
    report: &CalibrationReport,
    truth: &Truth,
    frames: usize,
    estimate: impl Fn(usize, usize) -> Option<Vec3>,
) -> Score {
    let mut joints = Vec::new();
    for name in SCORED {
        let (Some(s), Some(ti)) = (cal.template.joint_index(name), truth.joint_index(name)) else { continue };
        let fit = report.joint(s).fit.as_ref();
        let rom = fit.map_or(0.0, |f| f.rom_deg);
        let why = fit.and_then(undetermined);
        let mut errs: Vec<f64> = (0..frames.min(truth.frames))
            .filter_map(|f| Some((estimate(f, s)? - truth.centre(f, ti)).length()))
            .collect();
        joints.push(JointScore {
            name: name.to_string(),
            median: quantile(&mut errs, 0.5),
            p95: quantile(&mut errs, 0.95),
            rom_deg: rom,
            scored: rom >= MIN_ROM_DEG && why.is_none(),
            undetermined: why,
        });
    }
    Score { joints }
}

/// Scores the final (relaxed and joined) joint centres, i.e. the BVH's.
pub fn score_solution(sol: &Solution, truth: &Truth) -> Score {
    let cal = &sol.subject;
    let ns = cal.segments.len();
    score_with(cal, &sol.calibration, truth, sol.frames, |f, s| {
        let p = &sol.joined[f * ns..(f + 1) * ns];
        Some(p[s].apply(cal.segments[s].proximal))
    })
}

/// Scores step 1 alone: the midpoint of the two sensors' estimates of each
/// joint (the fixed-joint-vector positions), on a take bound to the subject
/// (e.g. [`crate::calibrate::Calibration::prepare`]).
pub fn score_step1(cal: &Subject, report: &CalibrationReport, take: &Take, truth: &Truth) -> Score {
    score_with(cal, report, truth, take.frames, |f, s| {
        let j = cal.joints[s].as_ref()?;
        midpoint(take, f, (cal.segments[j.parent].sensor?, j.in_parent), (cal.segments[s].sensor?, j.in_child))
    })
}

/// The midpoint at frame `f` of two sensors' estimates of a joint, each a
/// sensor and its vector to the joint; `None` where either was not seen.
fn midpoint(take: &Take, f: usize, (i, a): (usize, Vec3), (k, b): (usize, Vec3)) -> Option<Vec3> {
    if !(take.is_valid(f, i) && take.is_valid(f, k)) {
        return None;
    }
    let a = take.position(f, i) + take.rotation(f, i) * a;
    let b = take.position(f, k) + take.rotation(f, k) * b;
    Some((a + b) * 0.5)
}

/// A reference for step 1, not a method: what the best rigid sensor-to-joint
/// vectors give, fitted to the truth. For each joint, each of its two
/// sensors' vector is the per-component median over the frames of the true
/// centre in that sensor's frame (robust to the glitches), and the joint is
/// scored as [`score_step1`] scores the calibration: the midpoint of the
/// two sensors' estimates. Constant vectors cannot follow the soft tissue
/// and the drift, so this is about what they leave on the take: a
/// calibration well below it follows the artefact (the soft-tissue refit
/// models part of it), one well above it has more to gain from its vectors
/// than from the artefact. Same frames and scoring rule as the others.
pub fn score_rigid(cal: &Subject, report: &CalibrationReport, take: &Take, truth: &Truth) -> Score {
    let frames = take.frames.min(truth.frames);
    // the median over frames of the true centre `ti` in sensor `i`'s frame
    let vector = |i: usize, ti: usize| -> Option<Vec3> {
        let local: Vec<Vec3> = (0..frames)
            .filter(|&f| take.is_valid(f, i))
            .map(|f| take.rotation(f, i).transpose() * (truth.centre(f, ti) - take.position(f, i)))
            .collect();
        if local.is_empty() {
            return None;
        }
        let c = |k: usize| {
            let mut v: Vec<f64> = local.iter().map(|x| x[k]).collect();
            quantile(&mut v, 0.5)
        };
        Some(Vec3::new(c(0), c(1), c(2)))
    };
    let mut vectors = vec![None; cal.segments.len()];
    for name in SCORED {
        let (Some(s), Some(ti)) = (cal.template.joint_index(name), truth.joint_index(name)) else { continue };
        let Some(j) = cal.joints[s].as_ref() else { continue };
        let (Some(i), Some(k)) = (cal.segments[j.parent].sensor, cal.segments[s].sensor) else { continue };
        if let (Some(a), Some(b)) = (vector(i, ti), vector(k, ti)) {
            vectors[s] = Some((i, k, a, b));
        }
    }
    score_with(cal, report, truth, frames, |f, s| {
        let (i, k, a, b) = vectors[s]?;
        midpoint(take, f, (i, a), (k, b))
    })
}

/// Bone length errors (m) of the calibrated segments against the truth.
pub fn bone_length_errors(cal: &Subject, truth: &Truth) -> Vec<(String, f64, f64)> {
    truth
        .bone_lengths
        .iter()
        .filter_map(|(name, &len)| {
            let s = cal.template.segment_index(name)?;
            Some((name.clone(), cal.segments[s].length, cal.segments[s].length - len))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::subject::report::FitStats;

    fn fit(angles: [f64; 6], noise: f64) -> FitStats {
        FitStats {
            frames_used: 1000,
            singular_values: [0.0; 6],
            angles_deg: angles,
            rom_deg: 8.0,
            noise_deg: noise,
            threshold_deg: 2.0,
        }
    }

    #[test]
    fn a_joint_moved_by_noise_alone_is_undetermined() {
        // the CMU clavicles at hard noise: 0.9 deg rms in every direction, noise 0.65 deg
        let why = undetermined(&fit([0.9, 0.9, 0.9, 1.1, 1.1, 1.2], 0.65)).expect("undetermined");
        assert!(why.contains("above the noise"), "{why}");
        // a hinge: one direction unseen, the others turned well
        assert!(undetermined(&fit([0.2, 20.0, 25.0, 60.0, 60.0, 70.0], 0.65)).is_none());
        // the same rotation on a clean take determines the centre
        assert!(undetermined(&fit([1.6, 1.7, 1.8, 1.9, 2.0, 2.1], 0.0)).is_none());
    }
}
