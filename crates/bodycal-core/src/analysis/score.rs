//! Scoring against a simulated take's truth (docs/formats.md "Simulation"):
//! per joint, the median over frames of the 3-D distance between the
//! estimate and the true centre; then the median and maximum over the 14
//! joints from `l_hip` to `r_wrist`. Joints whose range of motion in the take
//! is under 5° are undetermined and not scored.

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
        let rom = report.joint(s).fit.as_ref().map_or(0.0, |f| f.rom_deg);
        let mut errs: Vec<f64> = (0..frames.min(truth.frames))
            .filter_map(|f| Some((estimate(f, s)? - truth.centre(f, ti)).length()))
            .collect();
        joints.push(JointScore {
            name: name.to_string(),
            median: quantile(&mut errs, 0.5),
            p95: quantile(&mut errs, 0.95),
            rom_deg: rom,
            scored: rom >= MIN_ROM_DEG,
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
        let (i, k) = (cal.segments[j.parent].sensor?, cal.segments[s].sensor?);
        if !(take.is_valid(f, i) && take.is_valid(f, k)) {
            return None;
        }
        let a = take.position(f, i) + take.rotation(f, i) * j.in_parent;
        let b = take.position(f, k) + take.rotation(f, k) * j.in_child;
        Some((a + b) * 0.5)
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
