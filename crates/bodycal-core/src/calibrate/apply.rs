//! A subject calibrated before, applied to a new take of the same person:
//! the take's outliers found with the subject's joint vectors (the same
//! rule as step 1's, [`robust::outliers`]), and whether the take fits the
//! subject at all (re-strapped sensors, another person).

use crate::calibrate::robust::{self, RobustOptions};
use crate::error::{Warning, WarningKind};
use crate::subject::report::CalibrationReport;
use crate::subject::Subject;
use crate::take::Take;

/// What a bound take showed against a subject.
#[derive(Clone, Debug)]
pub struct TakeFit {
    /// Samples `(frame, subject sensor)` rejected by the subject's joints.
    pub outliers: Vec<(usize, usize)>,
    pub warnings: Vec<Warning>,
}

/// A take's gap at a subject's joints is suspicious above this multiple of
/// the calibration take's rms gap (or of [`MISFIT_FLOOR`], if larger).
pub const MISFIT_RATIO: f64 = 2.0;
/// Floor of the calibration take's gap in the misfit test (m).
pub const MISFIT_FLOOR: f64 = 0.005;

/// The outliers and gaps of `take` (bound to `subject`) with the subject's
/// joint vectors; `tukey_c` is step 1's reweighting constant
/// ([`crate::calibrate::CalibrateOptions::robust_c`]).
pub fn fit_take(subject: &Subject, calibration: &CalibrationReport, take: &Take, tukey_c: f64) -> TakeFit {
    let (pairs, _) = subject.sensor_pairs();
    let compensated = subject.soft_tissue.compensate(take);
    let fitted: Vec<_> = subject.fitted_joints().collect();
    let gaps: Vec<Vec<f64>> = fitted
        .iter()
        .zip(&pairs)
        .map(|(j, &(i, k))| {
            (0..take.frames)
                .map(|f| {
                    if compensated.is_valid(f, i) && compensated.is_valid(f, k) {
                        let a = compensated.position(f, i) + compensated.rotation(f, i) * j.in_parent;
                        let b = compensated.position(f, k) + compensated.rotation(f, k) * j.in_child;
                        (a - b).length()
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect();
    let ropts = RobustOptions { c: tukey_c, ..Default::default() };
    let weights: Vec<Vec<f64>> = gaps.iter().map(|g| robust::tukey(g, &ropts)).collect();
    let outliers = robust::outliers(take, &pairs, &weights, &RobustOptions::default());
    let mut warnings = Vec::new();
    for (j, g) in fitted.iter().zip(&gaps) {
        let mut v: Vec<f64> = g.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            continue;
        }
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let med = crate::maths::stats::quantile(&mut v, 0.5);
        let before = calibration.joint(j.child).rms_gap_ls.unwrap_or(0.0);
        if med > MISFIT_RATIO * before.max(MISFIT_FLOOR) {
            let w = format!(
                "{}: the take does not fit the subject: median gap {:.1} mm (rms {:.1} mm) against {:.1} mm rms in the calibration take; were the sensors re-strapped, or is this another person?",
                j.name,
                med * 1e3,
                rms * 1e3,
                before * 1e3
            );
            warnings.push(Warning::new(WarningKind::Misfit, w).joint(&j.name));
        }
    }
    TakeFit { outliers, warnings }
}

/// The rms gap (m) of every fitted joint of `subject` over a take prepared
/// for it (bound, outliers marked missing, soft tissue compensated), by
/// segment: seed eq. (1)'s `d_ijk` against the subject's joint vectors,
/// over the frames with both sensors (the same measure as the calibration
/// take's `rms_gap_ls`).
pub fn take_gaps(subject: &Subject, prepared: &Take) -> Vec<Option<f64>> {
    take_gaps_with(subject, prepared, None)
}

/// [`take_gaps`] with `offsets` put back into the positions (the gaps on the
/// positions as recorded, of a take step 1 took them out of).
pub(crate) fn take_gaps_with(
    subject: &Subject,
    prepared: &Take,
    offsets: Option<&crate::subject::offsets::TakeOffsets>,
) -> Vec<Option<f64>> {
    let fitted: Vec<_> = subject.fitted_joints().collect();
    let joints: Vec<super::fit::GapJoint> = fitted
        .iter()
        .map(|j| {
            let (i, k) = subject.joint_sensors(j).expect("a fitted joint joins two sensors");
            (i, k, j.in_parent, j.in_child)
        })
        .collect();
    let mut out = vec![None; subject.segments.len()];
    for (j, g) in fitted.iter().zip(super::fit::rms_gaps(prepared, None, &joints, offsets)) {
        out[j.child] = Some(g);
    }
    out
}
