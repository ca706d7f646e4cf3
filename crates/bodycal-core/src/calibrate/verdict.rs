//! Whether a calibration can be used: every joint fitted by step 1 graded
//! good, fair or poor from four figures step 1 measured, each against two
//! thresholds (docs/verdict.md says why these numbers):
//!
//! - the rms gap after step 1 (the residual of seed eq. 6 over the frames,
//!   eq. 1's `d_ijk` against `Q_ijk u_ij`): large when a sensor or cluster
//!   is not rigid on its bone, or the joint is not the template's;
//! - the range of motion seen: a joint moved a little has its centre
//!   determined by little;
//! - the least-seen axis: the rms rotation seen along the weakest
//!   eigen-direction of the joint's normal equations (eq. 6's spectrum,
//!   [`crate::calibrate::lstsq::Spectrum`]); past the hinge axis for a hinge;
//! - the bootstrap spread of the centre
//!   ([`crate::calibrate::bootstrap::centre_spread`]): how much the centre
//!   moves when the take's seconds are resampled.
//!
//! Beside the spread, each joint's verdict says what the calibration
//! states (not graded): the stated 95 % radius of its centre and the
//! half-width of the stated 95 % interval of its child segment's bone
//! ([`crate::calibrate::bootstrap::state_intervals`]).
//!
//! With a subject calibrated before (`solve --subject`), the gap is the new
//! take's, and its ratio to the calibration take's gap is a fifth figure (a
//! re-strapped sensor, another person).
//!
//! Which joints count: the joints between two sensored segments. A joint
//! classified fixed (no rotation seen) sits at the template's prior: it is
//! *not determined*, listed with its advice, and does not lower the overall
//! verdict, unless the template says the joint moves (`moves = true` on its
//! child segment): then it is poor. Chain joints (to unsensored segments) are always
//! placed by priors and are not graded. The overall verdict is the worst
//! grade of the graded joints; *not determined* when none is graded.

use crate::subject::report::CalibrationReport;
use crate::subject::{JointCal, JointKind, Subject};

/// Thresholds of the verdict: `(good, poor)` for each figure. A figure is
/// good on the good side of `good`, poor past `poor`, fair between.
/// Measured in docs/verdict.md.
pub mod limits {
    /// Rms gap after step 1 (m): good at most, poor above.
    pub const GAP: (f64, f64) = (0.008, 0.015);
    /// Range of motion seen (degrees): good at least, poor below.
    pub const RANGE_DEG: (f64, f64) = (40.0, 20.0);
    /// The least-seen axis (degrees rms): good at least, poor below.
    pub const LEAST_SEEN_DEG: (f64, f64) = (5.0, 2.5);
    /// Bootstrap spread of the centre (m): good at most, poor above.
    pub const SPREAD: (f64, f64) = (0.003, 0.008);
    /// A take's gap over the calibration take's (`solve --subject`): good at
    /// most, poor above (poor is the misfit warning's ratio,
    /// [`crate::calibrate::apply::MISFIT_RATIO`]).
    pub const GAP_RATIO: (f64, f64) = (1.5, 2.0);
}

/// A grade, best first (`NotDetermined` is outside the order: a joint the
/// data left to a prior).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Grade {
    Good,
    Fair,
    Poor,
    NotDetermined,
}

impl Grade {
    /// The name in calibration.json and Python.
    pub fn name(self) -> &'static str {
        match self {
            Grade::Good => "good",
            Grade::Fair => "fair",
            Grade::Poor => "poor",
            Grade::NotDetermined => "not_determined",
        }
    }
    /// The name in text (the CLI summary, the report).
    pub fn label(self) -> &'static str {
        match self {
            Grade::NotDetermined => "not determined",
            g => g.name(),
        }
    }
}

/// What a grade was measured on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Criterion {
    /// Rms gap after step 1 (m).
    Gap,
    /// This take's gap over the calibration take's.
    GapRatio,
    /// Range of motion seen (degrees).
    Range,
    /// Least-seen axis (degrees rms).
    LeastSeen,
    /// Bootstrap spread of the centre (m).
    Spread,
    /// No rotation seen: the joint is fixed at a prior (degrees of range).
    NoRotation,
}

impl Criterion {
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Gap => "gap",
            Criterion::GapRatio => "gap_ratio",
            Criterion::Range => "range_of_motion",
            Criterion::LeastSeen => "least_seen_axis",
            Criterion::Spread => "centre_spread",
            Criterion::NoRotation => "no_rotation",
        }
    }
    /// The unit of the value in calibration.json.
    pub fn unit(self) -> &'static str {
        match self {
            Criterion::Gap | Criterion::Spread => "m",
            Criterion::GapRatio => "",
            Criterion::Range | Criterion::LeastSeen | Criterion::NoRotation => "deg",
        }
    }
    /// Larger values are better (a range), or smaller ones (a gap).
    fn higher_is_better(self) -> bool {
        matches!(self, Criterion::Range | Criterion::LeastSeen | Criterion::NoRotation)
    }
}

/// One figure of a joint against its thresholds.
#[derive(Clone, Debug, PartialEq)]
pub struct Reason {
    pub criterion: Criterion,
    pub grade: Grade,
    /// The figure, in [`Criterion::unit`].
    pub value: f64,
    /// The good side of this, good; past `poor`, poor (same unit).
    pub good: f64,
    pub poor: f64,
    /// The figure said in words, with its thresholds.
    pub text: String,
}

impl Reason {
    fn new(criterion: Criterion, value: f64, (good, poor): (f64, f64), subject: bool) -> Reason {
        let grade = if criterion.higher_is_better() {
            if value >= good {
                Grade::Good
            } else if value >= poor {
                Grade::Fair
            } else {
                Grade::Poor
            }
        } else if value <= good {
            Grade::Good
        } else if value <= poor {
            Grade::Fair
        } else {
            Grade::Poor
        };
        let whose = if subject { " (the subject's calibration take)" } else { "" };
        let (v, g, p, unit) = match criterion.unit() {
            "m" => (value * 1e3, good * 1e3, poor * 1e3, " mm"),
            "deg" => (value, good, poor, " deg"),
            _ => (value, good, poor, ""),
        };
        let what = match criterion {
            Criterion::Gap => "rms gap after step 1",
            Criterion::GapRatio => "this take's gap over the calibration take's (that taken as at least 5 mm)",
            Criterion::Range => "range of motion",
            Criterion::LeastSeen => "least-seen axis (rms)",
            Criterion::Spread => "bootstrap spread of the centre",
            Criterion::NoRotation => "no rotation seen: range",
        };
        // (a ratio with two decimals, lengths and angles with one)
        let d = if unit.is_empty() { 2 } else { 1 };
        let rule = if criterion.higher_is_better() {
            format!("good from {g:.d$}{unit}, poor below {p:.d$}{unit}")
        } else {
            format!("good up to {g:.d$}{unit}, poor above {p:.d$}{unit}")
        };
        let text = format!("{what} {v:.d$}{unit}{whose}: {} ({rule})", grade.label());
        Reason { criterion, grade, value, good, poor, text }
    }

    /// How far past its good threshold the figure is (1 at the threshold,
    /// larger worse): orders joints of the same grade.
    pub fn severity(&self) -> f64 {
        let s = if self.criterion.higher_is_better() {
            self.good / self.value.max(1e-12)
        } else {
            self.value / self.good.max(1e-12)
        };
        if s.is_nan() {
            // a figure not measured sits at its threshold
            1.0
        } else if s.is_finite() {
            s
        } else {
            f64::MAX
        }
    }
}

/// The grade of one joint.
#[derive(Clone, Debug, PartialEq)]
pub struct JointVerdict {
    /// The joint's name and its child segment.
    pub joint: String,
    pub segment: usize,
    /// The worst grade of its reasons.
    pub grade: Grade,
    /// Every figure measured, in the order of [`Criterion`].
    pub reasons: Vec<Reason>,
    /// One line on what to do, for a joint not graded good.
    pub advice: Option<String>,
    /// The stated 95 % radius of the centre (m), not graded.
    pub centre_radius95: Option<f64>,
    /// The half-width of the stated 95 % interval of the bone of the
    /// joint's child segment (m), not graded.
    pub length_half95: Option<f64>,
}

impl JointVerdict {
    /// The worst reason (the one the advice is about).
    pub fn worst(&self) -> Option<&Reason> {
        self.reasons.iter().max_by(|a, b| rank(a.grade).cmp(&rank(b.grade)).then(a.severity().total_cmp(&b.severity())))
    }
    /// Orders joints: worse grade first, then further past its thresholds.
    fn badness(&self) -> (u8, f64) {
        (rank(self.grade), self.worst().map_or(0.0, Reason::severity))
    }
}

/// `Good < Fair < Poor`; not determined between good and fair (it is worth
/// listing before good joints, but it does not fail the calibration).
fn rank(g: Grade) -> u8 {
    match g {
        Grade::Good => 0,
        Grade::NotDetermined => 1,
        Grade::Fair => 2,
        Grade::Poor => 3,
    }
}

/// The verdict of a calibration (or of a take solved with a subject).
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// The worst grade of the graded joints (not determined ones excluded);
    /// `NotDetermined` when no joint is graded.
    pub overall: Grade,
    /// The joints between two sensored segments, in template order.
    pub joints: Vec<JointVerdict>,
    /// True when the gaps are a new take's with a subject's joint vectors
    /// (`solve --subject`); the other figures are then the subject's.
    pub with_subject: bool,
}

impl Verdict {
    /// The `n` worst joints not graded good, worst first.
    pub fn worst(&self, n: usize) -> Vec<&JointVerdict> {
        let mut v: Vec<&JointVerdict> = self.joints.iter().filter(|j| j.grade != Grade::Good).collect();
        v.sort_by(|a, b| {
            let (ra, sa) = a.badness();
            let (rb, sb) = b.badness();
            rb.cmp(&ra).then(sb.total_cmp(&sa))
        });
        v.truncate(n);
        v
    }
    /// The verdict of a joint by name.
    pub fn joint(&self, name: &str) -> Option<&JointVerdict> {
        self.joints.iter().find(|j| j.joint == name)
    }
    /// Joints graded so.
    pub fn count(&self, g: Grade) -> usize {
        self.joints.iter().filter(|j| j.grade == g).count()
    }
}

/// The verdict of `subject`, calibrated with `report`. `take_gaps` (by
/// segment): a new take's rms gaps with the subject's joint vectors
/// (`solve --subject`); `None` grades the calibration take's own gaps.
pub fn judge(subject: &Subject, report: &CalibrationReport, take_gaps: Option<&[Option<f64>]>) -> Verdict {
    let joints = subject.fitted_joints().map(|j| judge_joint(subject, report, j, take_gaps)).collect::<Vec<_>>();
    let overall =
        joints.iter().map(|j| j.grade).filter(|&g| g != Grade::NotDetermined).max().unwrap_or(Grade::NotDetermined);
    Verdict { overall, joints, with_subject: take_gaps.is_some() }
}

fn judge_joint(
    subject: &Subject,
    report: &CalibrationReport,
    j: &JointCal,
    take_gaps: Option<&[Option<f64>]>,
) -> JointVerdict {
    let r = report.joint(j.child);
    let with_subject = take_gaps.is_some();
    let mut reasons = Vec::new();
    let calibration_gap = r.rms_gap_ls;
    let gap = match take_gaps {
        Some(g) => g.get(j.child).copied().flatten(),
        None => calibration_gap,
    };
    if j.kind == JointKind::Fixed {
        // not determined; poor when the template says the joint moves
        let moves = subject.template.segments[j.child].moves;
        let grade = if moves { Grade::Poor } else { Grade::NotDetermined };
        let range = r.fit.as_ref().map_or(0.0, |f| f.rom_deg);
        let mut reason = Reason::new(Criterion::NoRotation, range, limits::RANGE_DEG, with_subject);
        reason.grade = grade;
        reason.text = format!(
            "no rotation seen (range {range:.1} deg{}): the centre sits at the template's prior; {}",
            if with_subject { ", the subject's calibration take" } else { "" },
            if moves { "poor: the template says this joint moves (moves = true)" } else { "not determined" }
        );
        let (p, c) = (&subject.template.segments[j.parent].name, &subject.template.segments[j.child].name);
        let advice = if moves {
            format!("move {c} relative to {p} in the calibration take: {} was not exercised", j.name)
        } else {
            format!("if {} moves, move {c} relative to {p} in the calibration take", j.name)
        };
        return JointVerdict {
            joint: j.name.clone(),
            segment: j.child,
            grade,
            reasons: vec![reason],
            advice: Some(advice),
            centre_radius95: r.centre_radius95,
            length_half95: length_half95(report, j.child),
        };
    }
    if let Some(g) = gap {
        reasons.push(Reason::new(Criterion::Gap, g, limits::GAP, false));
    }
    if let (true, Some(g), Some(c)) = (with_subject, gap, calibration_gap) {
        // a calibration gap of almost nothing (a clean simulation) is not a
        // scale to measure a take by: the misfit test's floor
        let ratio = g / c.max(crate::calibrate::apply::MISFIT_FLOOR);
        reasons.push(Reason::new(Criterion::GapRatio, ratio, limits::GAP_RATIO, false));
    }
    if let Some(f) = &r.fit {
        reasons.push(Reason::new(Criterion::Range, f.rom_deg, limits::RANGE_DEG, with_subject));
        // past the hinge axis (undetermined by design) for a hinge
        let k = j.kind.undetermined().min(5);
        reasons.push(Reason::new(Criterion::LeastSeen, f.angles_deg[k], limits::LEAST_SEEN_DEG, with_subject));
    }
    if let Some(s) = r.centre_spread {
        reasons.push(Reason::new(Criterion::Spread, s, limits::SPREAD, with_subject));
    } else if r.fit.is_some() && too_short(report) {
        // a take under four one-second blocks has no bootstrap: what is not
        // measured is not good
        let blocks = report.frames as f64 / report.fps.round().max(1.0);
        reasons.push(Reason {
            criterion: Criterion::Spread,
            grade: Grade::Fair,
            value: f64::NAN,
            good: limits::SPREAD.0,
            poor: limits::SPREAD.1,
            text: format!(
                "bootstrap spread of the centre not measured: the take{} is {blocks:.1} s long, under the bootstrap's 4 one-second blocks: fair",
                if with_subject { " (the subject's calibration take)" } else { "" }
            ),
        });
    }
    // what the calibration states, said beside the spread it judges
    let (radius, half) = (r.centre_radius95, length_half95(report, j.child));
    if let Some(spread) = reasons.iter_mut().find(|x| x.criterion == Criterion::Spread) {
        spread.text.push_str(&stated_text(subject, j, radius, half));
    }
    let grade = reasons.iter().map(|r| r.grade).max().unwrap_or(Grade::NotDetermined);
    let mut v = JointVerdict {
        joint: j.name.clone(),
        segment: j.child,
        grade,
        reasons,
        advice: None,
        centre_radius95: radius,
        length_half95: half,
    };
    if grade != Grade::Good {
        v.advice = v.worst().map(|w| advice(subject, j, w.criterion));
    }
    v
}

/// The half-width of bone `s`'s stated 95 % interval (m).
fn length_half95(report: &CalibrationReport, s: usize) -> Option<f64> {
    report.bone(s).and_then(|b| b.interval95).map(|(lo, hi)| 0.5 * (hi - lo))
}

/// `"; stated 95 %: centre within R mm, l_thigh length ± H mm"` (what is
/// stated of it), or nothing.
fn stated_text(subject: &Subject, j: &JointCal, radius: Option<f64>, half: Option<f64>) -> String {
    let mut parts = Vec::new();
    if let Some(r) = radius {
        parts.push(format!("centre within {:.1} mm", r * 1e3));
    }
    if let Some(h) = half {
        parts.push(format!("{} length ± {:.1} mm", subject.template.segments[j.child].name, h * 1e3));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!("; stated 95 %: {}", parts.join(", "))
    }
}

/// The calibration take is shorter than the bootstrap's four one-second
/// blocks ([`crate::calibrate::bootstrap::replicates`]).
fn too_short(report: &CalibrationReport) -> bool {
    let block = (report.fps.round() as usize).max(1);
    report.frames.div_ceil(block) < 4
}

/// One line on what to do about a joint's worst figure.
fn advice(subject: &Subject, j: &JointCal, c: Criterion) -> String {
    let t = &subject.template;
    let (p, ch) = (&t.segments[j.parent].name, &t.segments[j.child].name);
    let (ps, cs) = (
        t.segments[j.parent].sensor.as_deref().unwrap_or(p.as_str()),
        t.segments[j.child].sensor.as_deref().unwrap_or(ch.as_str()),
    );
    let hinge = j.kind == JointKind::Hinge;
    match c {
        Criterion::Gap => format!(
            "check that the sensors (or marker clusters) {ps} and {cs} are rigid and tight on their segments, and that {} joins {p} and {ch}",
            j.name
        ),
        Criterion::GapRatio => format!(
            "this take does not fit the subject at {}: were {ps} or {cs} re-strapped? calibrate again on this take",
            j.name
        ),
        Criterion::Range if hinge => format!("move {} through more flexion ({ch} relative to {p})", j.name),
        Criterion::Range => format!("move {ch} relative to {p} through a wider range (flexion, abduction, circles)"),
        Criterion::LeastSeen if hinge => {
            format!("flex and extend {} further: the centre is weakly seen across the hinge axis", j.name)
        }
        Criterion::LeastSeen => {
            format!("rotate {ch} about every axis at {} (circles, twists): one axis was hardly moved", j.name)
        }
        Criterion::Spread => format!(
            "record a longer (at least 10 s) or more varied take of {}: its centre moves when the take's seconds are resampled",
            j.name
        ),
        Criterion::NoRotation => format!("if {} moves, move {ch} relative to {p} in the calibration take", j.name),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reason_grades_against_both_thresholds_in_its_direction() {
        let r = |c, v, l| Reason::new(c, v, l, false).grade;
        assert_eq!(r(Criterion::Gap, 0.004, limits::GAP), Grade::Good);
        assert_eq!(r(Criterion::Gap, 0.010, limits::GAP), Grade::Fair);
        assert_eq!(r(Criterion::Gap, 0.020, limits::GAP), Grade::Poor);
        assert_eq!(r(Criterion::Range, 90.0, limits::RANGE_DEG), Grade::Good);
        assert_eq!(r(Criterion::Range, 30.0, limits::RANGE_DEG), Grade::Fair);
        assert_eq!(r(Criterion::Range, 5.0, limits::RANGE_DEG), Grade::Poor);
        let x = Reason::new(Criterion::Spread, 0.012, limits::SPREAD, true);
        assert!(x.text.contains("12.0 mm") && x.text.contains("subject"), "{}", x.text);
        assert!(x.severity() > 3.9 && x.severity() < 4.1);
    }
}
