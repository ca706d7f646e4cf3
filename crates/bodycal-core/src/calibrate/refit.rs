//! The soft-tissue refit of step 1: every sensored joint's vectors refitted
//! at once with the limb sensors' sliding modelled as functions of the
//! proximal (and distal) joint's rotation (eq. 6 with extra columns,
//! [`crate::subject::soft_tissue`]); kept only when no joint's gap opens.

use super::*;

/// What the soft-tissue refit decided.
pub(super) struct Refit {
    /// The models, if any model was kept.
    pub(super) accepted: Option<crate::subject::soft_tissue::SoftTissue>,
    pub(super) warnings: Vec<Warning>,
    /// Rms gap of each sensored joint (eq. 6 residual) with the vectors and
    /// take it leaves: the refit's when accepted, else the plain fit's.
    pub(super) gaps: Vec<f64>,
    /// The take was compensated in place by the accepted models.
    pub(super) compensated: bool,
}

/// A joint whose rms gap after the refit exceeds its plain gap by more than
/// this share (plus [`REFIT_SLACK`]) rejects the models of its two sensors.
pub(super) const REFIT_TOLERANCE: f64 = 0.02;
/// Absolute slack of the acceptance test (m).
pub(super) const REFIT_SLACK: f64 = 1e-4;

/// The soft-tissue refit with its acceptance test: the models must not buy
/// a smaller total gap by opening one joint's gap (on real skin-mounted
/// clusters a model driven by one joint's rotation can soak up another
/// cluster's gap and drag the centres with it). Every joint's rms gap on the
/// compensated take is compared with its plain step-1 gap; the models of both
/// sensors of a joint that got worse are dropped and the rest refitted, until
/// no joint is worse (or no model is left: the plain fit stays). Updates the
/// joint vectors of `joints` when models are kept.
///
/// An owned take is compensated in place for the test (its plain positions
/// kept aside and put back when models are refused), so that it comes back
/// compensated when they are kept; a borrowed one is measured as compensated
/// frame by frame ([`rms_gaps`] with the models: the same values, bit for bit).
pub(super) fn soft_tissue_refit(
    take_cow: &mut std::borrow::Cow<'_, Take>,
    joints: &mut [Option<JointCal>],
    sensor: &[Option<usize>],
    sensored_joints: &[usize],
    pairs: &[Pair],
    spectra: &[(Spectrum, usize)],
    opts: &CalibrateOptions,
) -> Refit {
    let take: &Take = take_cow;
    let stride = ((take.fps / 30.0).round() as usize).max(1);
    let mut warnings = Vec::new();
    let plain_joints = gap_joints(joints, sensor, sensored_joints);
    let plain = rms_gaps(take, None, &plain_joints, None);
    let gap_of = |seg: usize| sensored_joints.iter().position(|&c| c == seg).map(|k| plain[k]);
    let limit = crate::calibrate::soft_tissue::distal_gap_limit(&plain);
    let mut models = crate::calibrate::soft_tissue::models_for(take, joints, sensor, &gap_of, limit, stride);
    let mut plain_positions: Option<Vec<Vec3>> = None;
    let mut rejected: Vec<String> = Vec::new();
    while !models.is_empty() {
        let take: &Take = take_cow;
        let inputs: Vec<crate::calibrate::soft_tissue::JointInput> = sensored_joints
            .iter()
            .zip(pairs)
            .zip(spectra)
            .map(|((&c, &(ps, cs)), (sp, drop))| crate::calibrate::soft_tissue::JointInput {
                joint: joints[c].as_ref().unwrap(),
                parent_sensor: ps,
                child_sensor: cs,
                spectrum: sp,
                undetermined: *drop,
            })
            .collect();
        for m in models.iter_mut() {
            m.b = [Vec3::ZERO; crate::subject::soft_tissue::M];
        }
        let Some((vectors, before, after)) =
            crate::calibrate::soft_tissue::fit(take, &inputs, &mut models, opts.soft_tissue_ridge, stride)
        else {
            warnings.push(Warning::new(
                WarningKind::SoftTissue,
                "soft-tissue refit: the normal equations are singular; kept the plain fit",
            ));
            return Refit { accepted: None, warnings, gaps: plain, compensated: false };
        };
        let st = crate::subject::soft_tissue::SoftTissue {
            sensors: models.clone(),
            rms_gap_before: before,
            rms_gap_after: after,
        };
        let owned = matches!(take_cow, std::borrow::Cow::Owned(_));
        let mut offset_rms = None;
        if owned {
            let t = take_cow.to_mut();
            plain_positions.get_or_insert_with(|| t.positions.clone());
            offset_rms = Some(st.compensate_in_place(t));
        }
        let take: &Take = take_cow;
        let refit_joints: Vec<GapJoint> =
            plain_joints.iter().zip(&vectors).map(|(&(i, k, _, _), &(cp, lc))| (i, k, cp, lc)).collect();
        // an owned take is compensated already
        let gaps = rms_gaps(take, (!owned).then_some(&st), &refit_joints, None);
        let worse: Vec<usize> = (0..sensored_joints.len())
            .filter(|&k| gaps[k] > plain[k] * (1.0 + REFIT_TOLERANCE) + REFIT_SLACK)
            .collect();
        if !worse.is_empty() {
            if let Some(plain) = &plain_positions {
                take_cow.to_mut().positions.copy_from_slice(plain);
            }
        }
        let take: &Take = take_cow;
        if worse.is_empty() {
            if !rejected.is_empty() {
                let w = format!(
                    "soft-tissue refit: no model for {} (it opened the gap of another joint); those sensors are taken as rigid",
                    rejected.join(", ")
                );
                warnings.push(Warning::new(WarningKind::SoftTissue, w).sensor(rejected.join(",")));
            }
            for (&c, (cp, lc)) in sensored_joints.iter().zip(vectors) {
                let j = joints[c].as_mut().unwrap();
                j.in_parent = cp;
                j.in_child = lc;
            }
            let mut st = st;
            // a borrowed take's: from its compensation (calibrate_clean)
            if let Some(rms) = offset_rms {
                st.set_rms(rms);
            }
            return Refit { accepted: Some(st), warnings, gaps, compensated: owned };
        }
        let bad: Vec<usize> = worse.iter().flat_map(|&k| [pairs[k].0, pairs[k].1]).collect();
        let n_before = models.len();
        models.retain(|m| {
            let drop = bad.contains(&m.sensor);
            // (a sensor with a proximal and a distal model named once)
            if drop && !rejected.contains(&take.sensors[m.sensor]) {
                rejected.push(take.sensors[m.sensor].clone());
            }
            !drop
        });
        if models.len() == n_before {
            // the worse joints have no model of their own: the refit of the
            // others moved them; keep the plain fit
            let names: Vec<&str> = worse.iter().map(|&k| joint_name_of(joints, sensored_joints[k])).collect();
            let w = format!(
                "soft-tissue refit: it opened the gap of {} (sensors without a model); all sensors are taken as rigid",
                names.join(", ")
            );
            warnings.push(Warning::new(WarningKind::SoftTissue, w).joint(names.join(",")));
            return Refit { accepted: None, warnings, gaps: plain, compensated: false };
        }
    }
    if !rejected.is_empty() {
        warnings.push(Warning::new(
            WarningKind::SoftTissue,
            "soft-tissue refit: every model opened the gap of another joint; all sensors are taken as rigid",
        ));
    }
    Refit { accepted: None, warnings, gaps: plain, compensated: false }
}

pub(super) fn joint_name_of(joints: &[Option<JointCal>], c: usize) -> &str {
    joints[c].as_ref().map_or("?", |j| j.name.as_str())
}
