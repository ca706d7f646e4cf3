//! The subject's calibration: step 1 for every joint (seed eqs. 1-7, via
//! [`crate::calibrate::lstsq`]), the joint kinds, the rules that place what the data
//! leaves open, bone lengths, chain lengths and the rest pose of the BVH.
//!
//! Rules (documented in the README, "How undetermined joints are placed"):
//! - **ball**: the full least-squares solution of eq. (6);
//! - **hinge** (one direction undetermined, the hinge axis): the centre is
//!   where the axis crosses the plane perpendicular to it through the
//!   neighbouring joint centres (the parent's proximal joint and the child's
//!   distal joint; their mean axial position when both exist). A twist-only
//!   hinge (axis along the parent bone through its proximal joint) uses the
//!   child's distal joint, or failing that the point of the axis nearest to
//!   the child's sensor;
//! - **fixed** (no relative rotation seen): the template's prior centre,
//!   fitted to the subject at the reference frame; the child-side vector is
//!   then the least-squares fit given the parent-side one;
//! - **chain ends** (joints to unsensored chains): the prior centre, fitted
//!   the same way; each chain's bones are equal and together as long as the
//!   longest distance between its two ends seen in the take, so the chain
//!   can close in every frame.

pub(crate) mod apply;
pub mod checks;
pub mod lstsq;
pub mod propose;
pub mod robust;
pub(crate) mod soft_tissue;
pub mod topology;

use crate::error::{Error, Result, Warning, WarningKind};
use crate::maths::geometry::{kabsch, polar, Similarity};
use crate::maths::stats::quantile;
use crate::maths::{quat_from_mat, rotvec, swing, Mat3, Quat, Vec3};
use crate::subject::bind::Binding;
use crate::subject::report::{CalibrationReport, FitStats, JointReport};
use crate::subject::template::Template;
use crate::subject::{JointCal, JointKind, SegmentCal, Subject};
use crate::take::Take;
use lstsq::{FrameSelection, NormalEquations, Pair, Spectrum};
use rayon::prelude::*;

/// Options of step 1.
#[derive(Clone, Debug)]
pub struct CalibrateOptions {
    /// Use every `stride`-th frame (seed 3.1: neighbouring frames are nearly
    /// identical). 1 = all frames (default).
    pub stride: usize,
    /// Skip frames whose relative rotation at a joint moved less than this
    /// (degrees) since the last frame used for that joint. 0 = off (default).
    pub min_rotation_deg: f64,
    /// Reference frame of the rest pose; `None` = automatic (the frame
    /// closest to the rest T-pose).
    pub tpose_frame: Option<usize>,
    /// The input's up axis (unit).
    pub up: Vec3,
    /// Floor of the angle (degrees, rms) below which a direction counts as
    /// not rotated: a joint with three such directions is fixed.
    pub fixed_floor_deg: f64,
    /// Floor (degrees, rms) for the hinge axis direction.
    pub hinge_floor_deg: f64,
    /// Noise multiple of the thresholds: a direction is undetermined when
    /// its angle is below `max(floor, noise_factor * noise)`, with `noise`
    /// the white rotation noise measured on the take.
    pub noise_factor: f64,
    /// A joint is a hinge when its smallest angle is at most this fraction
    /// of the next one (strong anisotropy), whatever the noise.
    pub hinge_ratio: f64,
    /// Refit step 1 with a soft-tissue model of every limb sensor (see
    /// [`crate::calibrate::soft_tissue`]); off gives the seed's plain fit of eq. (6).
    pub soft_tissue: bool,
    /// Ridge of the soft-tissue offsets (relative to the frame count).
    pub soft_tissue_ridge: f64,
    /// Find glitch samples by reweighted least squares and ignore them.
    pub robust: bool,
    /// Classify joints as ball/hinge/fixed and place what the data leaves
    /// open by the rules; off = the seed's plain pseudo-inverse of eq. (6)
    /// for every joint.
    pub classify: bool,
    /// Tukey constant of the reweighting (robust per-axis scales of the gap).
    pub robust_c: f64,
    /// What eq. (6) minimises over the frames: the gaps' squares (the seed)
    /// or their lengths (default; for a calibration that keeps no
    /// soft-tissue model, see [`JointFit::Lengths`]).
    pub joint_fit: JointFit,
}

crate::choices! {
/// The criterion of the joint fit (step 1, `--joint-fit`).
#[derive(Default)]
pub enum JointFit ("joint_fit") {
    /// The sum of the gap lengths, by iteratively reweighted least squares
    /// on eq. (6) ([`lstsq::accumulate_least_gap`]). Skin-mounted sensors
    /// slide most in the extreme postures, and squares let those frames
    /// pull the centre towards them; lengths weigh every frame's gap
    /// linearly. Kept soft-tissue models explain the sliding themselves, and
    /// their refit is least squares: with models kept this is the same as
    /// [`JointFit::Squares`].
    #[default]
    Lengths = "lengths",
    /// The seed's eq. (6): the sum of the squared gap lengths.
    Squares = "squares",
}
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        CalibrateOptions {
            stride: 1,
            min_rotation_deg: 0.0,
            tpose_frame: None,
            up: Vec3::Y,
            fixed_floor_deg: 1.5,
            hinge_floor_deg: 2.0,
            noise_factor: 4.0,
            hinge_ratio: 0.12,
            soft_tissue: true,
            soft_tissue_ridge: 1e-5,
            robust: true,
            classify: true,
            robust_c: 6.0,
            joint_fit: JointFit::Lengths,
        }
    }
}

impl CalibrateOptions {
    /// Checks every parameter (finite, in a plausible range); an error names
    /// the option.
    pub fn validate(&self) -> Result<()> {
        use crate::options::check_range;
        check_range("stride", self.stride as f64, 1.0, false, 1e9, " frames")?;
        check_range("min_rotation", self.min_rotation_deg, 0.0, false, 180.0, " degrees")?;
        check_range("fixed_floor", self.fixed_floor_deg, 0.0, false, 90.0, " degrees")?;
        check_range("hinge_floor", self.hinge_floor_deg, 0.0, false, 90.0, " degrees")?;
        check_range("noise_factor", self.noise_factor, 0.0, false, 1e3, "")?;
        check_range("hinge_ratio", self.hinge_ratio, 0.0, false, 1.0, "")?;
        check_range("soft_tissue_ridge", self.soft_tissue_ridge, 0.0, false, 1e6, "")?;
        check_range("robust_c", self.robust_c, 0.0, true, 1e3, "")?;
        if !(self.up.is_finite() && (self.up.length() - 1.0).abs() < 1e-9) {
            return Err(Error::option("up", format!("{:?} is not a unit axis", self.up)));
        }
        Ok(())
    }
}

/// A calibration: the subject, and what step 1 found on its take.
#[derive(Clone, Debug)]
pub struct Calibration {
    pub subject: Subject,
    pub report: CalibrationReport,
}

impl Calibration {
    /// The calibration take as step 2 sees it: bound to the subject's
    /// sensors, the outliers step 1 found marked missing and the soft
    /// tissue compensated ([`calibrate_owned`] returns it so, without a
    /// copy).
    pub fn prepare(&self, take: &Take) -> Result<Take> {
        let binding = Binding::for_template(&self.subject.template, take)?;
        let mut out = binding.apply(take.clone());
        robust::mark_missing(&mut out, &self.report.outliers);
        self.subject.soft_tissue.compensate_in_place(&mut out);
        Ok(out)
    }

    /// The joint called `name` and what step 1 found about it.
    pub fn joint(&self, name: &str) -> Option<(&JointCal, &JointReport)> {
        let j = self.subject.joint(name)?;
        Some((j, self.report.joint(j.child)))
    }

    fn with_warning_first(mut self, w: Option<Warning>) -> Calibration {
        if let Some(w) = w {
            self.report.warnings.insert(0, w);
        }
        self
    }
}

/// One joint for [`rms_gaps`]: sensors `i` (parent) and `k` (child) and
/// the vectors `in_parent` (in `i`'s frame) and `in_child` (in `k`'s).
type GapJoint = (usize, usize, Vec3, Vec3);

/// The sensored joints `cs` for [`rms_gaps`], with their current vectors.
fn gap_joints(joints: &[Option<JointCal>], sensor: &[Option<usize>], cs: &[usize]) -> Vec<GapJoint> {
    cs.iter()
        .map(|&c| {
            let j = joints[c].as_ref().expect("a sensored joint");
            (sensor[j.parent].expect("sensored"), sensor[c].expect("sensored"), j.in_parent, j.in_child)
        })
        .collect()
}

/// Frames per block of [`rms_gaps`].
const RMS_GAP_BLOCK: usize = 1024;

/// Rms gap (m) of each joint over the frames with both its sensors (seed
/// eq. 5's residual), on the take as `st` would compensate it if given
/// (positions moved frame by frame, without a compensated copy of the take).
///
/// NOTE: the squared gaps of all joints come from one pass over the take's
/// rows in parallel blocks; each joint's sum then runs over its frames in
/// order (the same sums as a loop per joint, without one strided pass over
/// the take per joint).
fn rms_gaps(take: &Take, st: Option<&crate::subject::soft_tissue::SoftTissue>, joints: &[GapJoint]) -> Vec<f64> {
    // missing: -1 (a present sample's value is a square, or NaN)
    const MISSING: f64 = -1.0;
    let nj = joints.len().max(1);
    let pos = |f: usize, s: usize| st.map_or_else(|| take.position(f, s), |st| st.compensated_position(take, f, s));
    let mut sq = vec![MISSING; take.frames * joints.len()];
    sq.par_chunks_mut(RMS_GAP_BLOCK * nj).enumerate().for_each(|(b, rows)| {
        for (r, row) in rows.chunks_mut(nj).enumerate() {
            let f = b * RMS_GAP_BLOCK + r;
            for (v, &(i, k, in_parent, in_child)) in row.iter_mut().zip(joints) {
                if take.is_valid(f, i) && take.is_valid(f, k) {
                    let a = pos(f, i) + take.rotation(f, i) * in_parent;
                    let b = pos(f, k) + take.rotation(f, k) * in_child;
                    *v = (a - b).length_squared();
                }
            }
        }
    });
    (0..joints.len())
        .into_par_iter()
        .map(|q| {
            let (mut sum, mut n) = (0.0, 0usize);
            for f in 0..take.frames {
                let v = sq[f * nj + q];
                if v != MISSING {
                    sum += v;
                    n += 1;
                }
            }
            (sum / n.max(1) as f64).sqrt()
        })
        .collect()
}

/// What the soft-tissue refit decided.
struct Refit {
    /// The models, if any model was kept.
    accepted: Option<crate::subject::soft_tissue::SoftTissue>,
    warnings: Vec<Warning>,
    /// Rms gap of each sensored joint (eq. 6 residual) with the vectors and
    /// take it leaves: the refit's when accepted, else the plain fit's.
    gaps: Vec<f64>,
    /// The take was compensated in place by the accepted models.
    compensated: bool,
}

/// A joint whose rms gap after the refit exceeds its plain gap by more than
/// this share (plus [`REFIT_SLACK`]) rejects the models of its two sensors.
const REFIT_TOLERANCE: f64 = 0.02;
/// Absolute slack of the acceptance test (m).
const REFIT_SLACK: f64 = 1e-4;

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
fn soft_tissue_refit(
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
    let plain = rms_gaps(take, None, &plain_joints);
    let mut models = crate::calibrate::soft_tissue::models_for(take, joints, sensor, stride);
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
        let gaps = rms_gaps(take, (!owned).then_some(&st), &refit_joints);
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
            if drop {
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

fn joint_name_of(joints: &[Option<JointCal>], c: usize) -> &str {
    joints[c].as_ref().map_or("?", |j| j.name.as_str())
}

/// Step 1 and everything it needs: the subject's calibration from a take.
pub fn calibrate(take: &Take, template: &Template, opts: &CalibrateOptions) -> Result<Calibration> {
    Ok(calibrate_cow(std::borrow::Cow::Borrowed(take), template, opts)?.0)
}

/// [`calibrate`] taking the take; also returns it prepared for step 2 as
/// step 2 needs it: bound to the template's sensors, outliers marked
/// missing, soft tissue compensated (no copy of the take is made for
/// these).
pub fn calibrate_owned(take: Take, template: &Template, opts: &CalibrateOptions) -> Result<(Calibration, Take)> {
    let (cal, prepared) = calibrate_cow(std::borrow::Cow::Owned(take), template, opts)?;
    Ok((cal, prepared.into_owned()))
}

fn calibrate_cow<'a>(
    take: std::borrow::Cow<'a, Take>,
    template: &Template,
    opts: &CalibrateOptions,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    opts.validate()?;
    let binding = Binding::for_template(template, &take)?;
    let bound_warning = binding.warning(&take);
    let take = match take {
        std::borrow::Cow::Borrowed(t) if binding.is_identity(t.n_sensors()) => std::borrow::Cow::Borrowed(t),
        t => std::borrow::Cow::Owned(binding.apply(t.into_owned())),
    };
    let (cal, take) = calibrate_bound(take, template, opts)?;
    Ok((cal.with_warning_first(bound_warning), take))
}

/// [`calibrate_cow`] on a take bound to the template's sensors.
fn calibrate_bound<'a>(
    take: std::borrow::Cow<'a, Take>,
    template: &Template,
    opts: &CalibrateOptions,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    if !opts.robust {
        return calibrate_clean(take, template, opts, Vec::new(), None);
    }
    // outliers: a first plain fit gives the joint kinds, IRLS the weights
    let first = fit_joints(&take, template, opts)?;
    let (pairs, drops) = first.sensor_pairs();
    let ropts = robust::RobustOptions { c: opts.robust_c, ..Default::default() };
    let rw = robust::reweight(&take, &pairs, &drops, &ropts);
    let outliers = robust::outliers(&take, &pairs, &rw.weights, &robust::RobustOptions::default());
    if outliers.is_empty() {
        // nothing to take out: the take is the one the first fit saw
        return calibrate_clean(take, template, opts, outliers, Some(first));
    }
    let mut cleaned = take.into_owned();
    robust::mark_missing(&mut cleaned, &outliers);
    calibrate_clean(std::borrow::Cow::Owned(cleaned), template, opts, outliers, None)
}

/// The joints between two sensored segments fitted by eqs. (1)-(6) and
/// classified (ball, hinge, fixed), before any placement rule.
#[derive(Clone)]
struct JointFits {
    sensor: Vec<Option<usize>>,
    warnings: Vec<Warning>,
    sensored_joints: Vec<usize>,
    pairs: Vec<Pair>,
    joints: Vec<Option<JointCal>>,
    /// What each fitted joint's fit showed, by segment.
    reports: Vec<Option<JointReport>>,
    unresolved_hinges: Vec<(usize, NormalEquations)>,
    spectra: Vec<(Spectrum, usize)>,
    fixed: Vec<(usize, NormalEquations)>,
    /// The frames the fit used.
    sel: FrameSelection,
}

impl JointFits {
    /// The sensor pairs of the fitted joints and the directions each kind
    /// leaves undetermined (as [`Subject::sensor_pairs`]).
    fn sensor_pairs(&self) -> (Vec<Pair>, Vec<usize>) {
        let drops = self.spectra.iter().map(|(_, d)| *d).collect();
        (self.pairs.clone(), drops)
    }
}

fn fit_joints(take: &Take, template: &Template, opts: &CalibrateOptions) -> Result<JointFits> {
    let ns = template.segments.len();
    let sensor: Vec<Option<usize>> =
        template.segments.iter().map(|s| s.sensor.as_ref().and_then(|l| take.sensor_index(l))).collect();
    let mut warnings = Vec::new();
    let missing = take.missing_per_sensor();
    for (s, seg) in template.segments.iter().enumerate() {
        if let Some(i) = sensor[s] {
            let share = missing[i] as f64 / take.frames as f64;
            if share > 0.5 {
                let label = seg.sensor.as_deref().unwrap_or("");
                let w = format!(
                    "sensor {label} is missing in {:.0} % of the frames: its segment is filled from neighbouring frames there and its joints rest on the remaining {} frames",
                    share * 100.0,
                    take.frames - missing[i]
                );
                warnings.push(Warning::new(WarningKind::MissingData, w).sensor(label));
            }
        }
    }

    // -- joints between two sensored segments: eqs. (1)-(6)
    let sensored_joints: Vec<usize> = (1..ns)
        .filter(|&c| {
            let p = template.segments[c].parent.expect("non-root");
            sensor[c].is_some() && sensor[p].is_some()
        })
        .collect();
    let pairs: Vec<Pair> = sensored_joints
        .iter()
        .map(|&c| (sensor[template.segments[c].parent.unwrap()].unwrap(), sensor[c].unwrap()))
        .collect();
    let masks = (opts.min_rotation_deg > 0.0).then(|| {
        pairs.par_iter().map(|&pair| near_duplicate_mask(take, pair, opts.min_rotation_deg.to_radians())).collect()
    });
    let sel = FrameSelection { stride: opts.stride, masks, weights: None };
    let normal = lstsq::accumulate(take, &pairs, &sel);
    let motion: Vec<MotionStats> = pairs.par_iter().zip(&normal).map(|(&p, ne)| motion_stats(take, p, ne)).collect();

    let mut joints: Vec<Option<JointCal>> = vec![None; ns];
    let mut reports: Vec<Option<JointReport>> = vec![None; ns];
    let mut unresolved_hinges = Vec::new();
    let mut spectra: Vec<(Spectrum, usize)> = Vec::with_capacity(sensored_joints.len());
    let mut fixed = Vec::new();
    for (k, &c) in sensored_joints.iter().enumerate() {
        let ne = &normal[k];
        let seg = &template.segments[c];
        let p = seg.parent.unwrap();
        if ne.n < 10.0 {
            return Err(Error::take(
                take.origin.clone(),
                format!(
                    "joint {}: sensors {} and {} are both present in only {} frames; at least 10 are needed",
                    seg.joint,
                    template.segments[p].sensor.as_deref().unwrap_or("?"),
                    seg.sensor.as_deref().unwrap_or("?"),
                    ne.n
                ),
            ));
        }
        let sp = Spectrum::of(ne);
        let ang = sp.angles(ne.n);
        let ms = &motion[k];
        let noise = ms.noise_rad;
        let fixed_thr = opts.fixed_floor_deg.to_radians().max(opts.noise_factor * noise);
        let hinge_thr = opts.hinge_floor_deg.to_radians().max(opts.noise_factor * noise);
        let kind = if !opts.classify {
            JointKind::Ball
        } else if ang[2] < fixed_thr {
            JointKind::Fixed
        } else if (ang[0] < hinge_thr && ang[0] < 0.35 * ang[1]) || ang[0] < opts.hinge_ratio * ang[1] {
            JointKind::Hinge
        } else {
            JointKind::Ball
        };
        let threshold = match kind {
            JointKind::Fixed => fixed_thr,
            _ => hinge_thr,
        };
        let drop = match kind {
            JointKind::Ball => 0,
            JointKind::Hinge => 1,
            JointKind::Fixed => 3,
        };
        let u = sp.solve(&ne.rhs(), drop);
        spectra.push((sp.clone(), drop));
        let (l_child, c_parent) = lstsq::split(&u);
        let axis = (kind == JointKind::Hinge).then(|| {
            let v = sp.eigenvectors[0];
            let (a, b) = lstsq::split(&v);
            (b.normalize(), a.normalize())
        });
        let fit = FitStats {
            frames_used: ne.n as usize,
            singular_values: sp.singular_values(),
            angles_deg: ang.map(f64::to_degrees),
            rom_deg: ms.rom_rad.to_degrees(),
            noise_deg: noise.to_degrees(),
            threshold_deg: threshold.to_degrees(),
        };
        joints[c] = Some(JointCal {
            name: seg.joint.clone(),
            parent: p,
            child: c,
            kind,
            placement: "least squares (eq. 6)".into(),
            in_parent: c_parent,
            in_child: l_child,
            axis,
        });
        reports[c] = Some(JointReport { fit: Some(fit), ..Default::default() });
        match kind {
            JointKind::Hinge => unresolved_hinges.push((c, *ne)),
            JointKind::Fixed => fixed.push((c, *ne)),
            JointKind::Ball => {}
        }
    }
    Ok(JointFits { sensor, warnings, sensored_joints, pairs, joints, reports, unresolved_hinges, spectra, fixed, sel })
}

/// The least-gap fit of every sensored joint ([`JointFit::Lengths`],
/// [`lstsq::least_gap`]) from eq. (6)'s solution. Each joint keeps its kind
/// and its undetermined directions; hinge axes and fixed joints' sums come
/// from the final weighted equations.
fn least_gap_refit(take: &Take, fits: &mut JointFits) {
    if fits.pairs.is_empty() {
        return;
    }
    let start: Vec<(Vec3, Vec3)> = fits
        .sensored_joints
        .iter()
        .map(|&c| {
            let j = fits.joints[c].as_ref().unwrap();
            (j.in_child, j.in_parent)
        })
        .collect();
    let drops: Vec<usize> = fits.spectra.iter().map(|(_, d)| *d).collect();
    let fit = lstsq::least_gap(take, &fits.pairs, &fits.sel, &drops, start);
    for (k, (&c, sp)) in fits.sensored_joints.iter().zip(fit.spectra).enumerate() {
        let (l, cp) = fit.solutions[k];
        let j = fits.joints[c].as_mut().unwrap();
        j.in_parent = cp;
        j.in_child = l;
        j.placement = "least gap lengths (eq. 6 reweighted)".into();
        if j.axis.is_some() {
            let (a, b) = lstsq::split(&sp.eigenvectors[0]);
            j.axis = Some((b.normalize(), a.normalize()));
        }
        for (h, ne) in fits.unresolved_hinges.iter_mut().chain(fits.fixed.iter_mut()) {
            if *h == c {
                *ne = fit.normal[k];
            }
        }
        fits.spectra[k].0 = sp;
    }
}

/// Step 1 on a take whose outliers are already marked missing (`fits`: its
/// joints' fits if already made); also returns
/// the take with its soft tissue compensated when a refit was kept (in place
/// when the take is owned, a copy when borrowed).
fn calibrate_clean<'a>(
    take: std::borrow::Cow<'a, Take>,
    template: &Template,
    opts: &CalibrateOptions,
    outliers: Vec<(usize, usize)>,
    fits: Option<JointFits>,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    let fits = match fits {
        Some(f) => f,
        None => fit_joints(&take, template, opts)?,
    };
    if !(opts.joint_fit == JointFit::Lengths && opts.soft_tissue) {
        return calibrate_fitted(take, template, opts, outliers, fits);
    }
    // Soft-tissue models, when kept, explain the sliding of their sensors:
    // the refit's least squares (eq. 6 with the models' columns) give every
    // joint's vectors. So the refit is tried on the squares fit, and only a
    // rigid calibration (no model kept) is fitted by the gap lengths.
    let squares = CalibrateOptions { joint_fit: JointFit::Squares, ..opts.clone() };
    let (cal, take) = calibrate_fitted(take, template, &squares, outliers.clone(), fits.clone())?;
    if !cal.subject.soft_tissue.sensors.is_empty() {
        return Ok((cal, take));
    }
    // why no model was kept (the last warnings of a calibration)
    let refused: Vec<Warning> = cal.report.warnings.into_iter().filter(|w| w.kind == WarningKind::SoftTissue).collect();
    let rigid = CalibrateOptions { soft_tissue: false, ..opts.clone() };
    let (mut cal, take) = calibrate_fitted(take, template, &rigid, outliers, fits)?;
    cal.report.warnings.extend(refused);
    Ok((cal, take))
}

/// [`calibrate_clean`] from the joints' fits, with `opts.joint_fit` and
/// `opts.soft_tissue` as they are.
fn calibrate_fitted<'a>(
    mut take: std::borrow::Cow<'a, Take>,
    template: &Template,
    opts: &CalibrateOptions,
    outliers: Vec<(usize, usize)>,
    mut fits: JointFits,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    let ns = template.segments.len();
    if opts.joint_fit == JointFit::Lengths {
        least_gap_refit(&take, &mut fits);
    }
    let JointFits {
        sensor,
        mut warnings,
        sensored_joints,
        pairs,
        mut joints,
        mut reports,
        mut unresolved_hinges,
        spectra,
        fixed,
        ..
    } = fits;
    let mut resolved: Vec<bool> =
        (0..ns).map(|c| joints[c].as_ref().is_some_and(|j| j.kind == JointKind::Ball)).collect();

    // -- hinges: the plane through the neighbouring joint centres
    let mut twist_only = Vec::new();
    loop {
        let mut progress = false;
        let mut still = Vec::new();
        for (c, ne) in unresolved_hinges.drain(..) {
            match place_hinge(template, &joints, &resolved, c, false) {
                Some((t, how)) => {
                    shift_along_axis(joints[c].as_mut().unwrap(), t, how);
                    resolved[c] = true;
                    progress = true;
                }
                None => still.push((c, ne)),
            }
        }
        unresolved_hinges = still;
        if !progress || unresolved_hinges.is_empty() {
            break;
        }
    }
    twist_only.append(&mut unresolved_hinges);

    // -- scale of the subject relative to the priors: median over fitted bones
    let prior_scale = prior_scale(template, &joints, &resolved).unwrap_or(1.0);
    // twist-only hinges without a distal neighbour: the point of the axis
    // nearest to the child's sensor
    for (c, _) in twist_only {
        let j = joints[c].as_mut().unwrap();
        let (_, axis_c) = j.axis.unwrap();
        // the child's sensor is the origin of its frame: l + t h closest to 0
        let t = -axis_c.dot(j.in_child);
        let child = template.segments[c].sensor.clone().unwrap_or_default();
        shift_along_axis(j, t, format!("twist-only hinge: the point of the axis nearest to the {child} sensor"));
        resolved[c] = true;
    }

    // -- reference frame and heading
    let mut segs = build_segments(template, &sensor, &joints);
    let reference_frame = match opts.tpose_frame {
        Some(f) if f < take.frames => f,
        Some(f) => return Err(Error::option("tpose_frame", format!("{f} is outside the take (0..{})", take.frames))),
        None => choose_reference_frame(&take, template, &segs, &joints, &resolved, opts.up),
    };
    let k0 = reference_frame;
    let heading = heading_at(&take, template, &sensor, &joints, k0, opts.up);

    // -- priors fitted to the subject at the reference frame
    let prior_map = fit_priors(&take, template, &sensor, &joints, &resolved, k0, heading, prior_scale);
    // the reference frame's samples as step 1 saw them (before any
    // soft-tissue compensation of the take below)
    let at_k0: Vec<Option<(Vec3, Mat3)>> = (0..take.n_sensors())
        .map(|i| take.is_valid(k0, i).then(|| (take.position(k0, i), take.rotation(k0, i))))
        .collect();
    let local_at = |s: usize, w: Vec3| -> Option<Vec3> {
        let (p, r) = at_k0[sensor[s]?]?;
        Some(r.transpose() * (w - p))
    };
    for (c, ne) in fixed {
        let name = template.segments[c].joint.clone();
        let p = template.segments[c].parent.unwrap();
        let Some(prior) = template.segments[c].prior else {
            let w = format!("{name}: fixed joint without a prior; left at the least-squares minimum-norm point");
            warnings.push(Warning::new(WarningKind::Placement, w).joint(&name));
            continue;
        };
        let Some(c_parent) = local_at(p, prior_map.apply(prior)) else {
            let w = format!("{name}: the reference frame lacks a sensor; fixed joint left at the minimum-norm point");
            warnings.push(Warning::new(WarningKind::Placement, w).joint(&name));
            continue;
        };
        let l_child = (ne.m * c_parent + ne.b_child) / ne.n;
        let j = joints[c].as_mut().unwrap();
        j.in_parent = c_parent;
        j.in_child = l_child;
        j.placement = "fixed: prior centre fitted to the subject".into();
        resolved[c] = true;
    }

    // -- guidance where the take did not exercise a joint enough
    for (j, r) in joints.iter().zip(reports.iter_mut()) {
        if let (Some(j), Some(r)) = (j, r) {
            r.advice = advice(template, j, r);
            if let Some(a) = &r.advice {
                warnings.push(Warning::new(WarningKind::UnexercisedJoint, a.clone()).joint(&j.name));
            }
        }
    }

    // -- soft-tissue refit of the joint vectors of sensored joints
    let mut soft_tissue = crate::subject::soft_tissue::SoftTissue::default();
    let mut refit_gaps = None;
    if opts.soft_tissue && !sensored_joints.is_empty() {
        let refit = soft_tissue_refit(&mut take, &mut joints, &sensor, &sensored_joints, &pairs, &spectra, opts);
        warnings.extend(refit.warnings);
        refit_gaps = Some(refit.gaps);
        if let Some(mut st) = refit.accepted {
            if !refit.compensated {
                let rms = st.compensate_in_place(take.to_mut());
                st.set_rms(rms);
            }
            soft_tissue = st;
        }
    }
    let prepared = take;
    let take: &Take = &prepared;

    // -- chain ends and chain lengths
    let mut chain_bone_lengths = Vec::new();
    for ch in &template.chains {
        let first = ch.segments[0];
        let last = *ch.segments.last().unwrap();
        let n = ch.segments.len();
        let (Some(pa), Some(pb)) = (template.segments[first].prior, template.segments[ch.bottom].prior) else {
            return Err(Error::template(
                template.origin.clone(),
                format!(
                    "the chain {}..{} needs priors for {} and {}",
                    template.segments[first].name,
                    template.segments[last].name,
                    template.segments[first].joint,
                    template.segments[ch.bottom].joint
                ),
            ));
        };
        let a = local_at(ch.top, prior_map.apply(pa));
        let b = local_at(ch.bottom, prior_map.apply(pb));
        let (Some(a), Some(b)) = (a, b) else {
            return Err(Error::take(take.origin.clone(), format!("the reference frame {k0} lacks a chain-end sensor")));
        };
        let (it, ib) = (sensor[ch.top].unwrap(), sensor[ch.bottom].unwrap());
        let mut chords: Vec<f64> = (0..take.frames)
            .filter(|&f| take.is_valid(f, it) && take.is_valid(f, ib))
            .map(|f| {
                let wa = take.position(f, it) + take.rotation(f, it) * a;
                let wb = take.position(f, ib) + take.rotation(f, ib) * b;
                (wb - wa).length()
            })
            .collect();
        let longest = chords.iter().fold(0.0f64, |m, &c| m.max(c));
        let bone = (longest / n as f64).max(1e-3);
        chain_bone_lengths.push(bone);
        if let Some(w) = chain_fold_warning(template, ch, &mut chords, longest) {
            warnings.push(Warning::new(WarningKind::BentChain, w).joint(&template.segments[first].joint));
        }
        // joints along the chain: in chain-bone frames the proximal joint is
        // the origin and the distal one at +z * bone
        let mut parent = ch.top;
        for (k, &s) in ch.segments.iter().chain(std::iter::once(&ch.bottom)).enumerate() {
            let in_parent = if k == 0 { a } else { Vec3::Z * bone };
            let in_child = if s == ch.bottom { b } else { Vec3::ZERO };
            joints[s] = Some(JointCal {
                name: template.segments[s].joint.clone(),
                parent,
                child: s,
                kind: JointKind::Ball,
                placement: if k == 0 || s == ch.bottom {
                    "chain end: prior centre fitted to the subject".into()
                } else {
                    "chain: equal bones".into()
                },
                in_parent,
                in_child,
                axis: None,
            });
            reports[s] = Some(JointReport::default());
            resolved[s] = true;
            parent = s;
        }
    }

    // -- segments, lengths, rest pose
    segs = build_segments(template, &sensor, &joints);
    // a root with fewer than two fitted child joints (a partial skeleton: the
    // scapula above the shoulder, the upper arm of an arm rig) would sit on
    // its only child joint, a bone of length 0. Its proximal joint goes to the
    // template's root prior: fitted to the subject like a fixed joint's centre
    // when the priors are anchored on three or more fitted joints (rotation
    // by Kabsch); otherwise on the line from the child joint through the root
    // sensor (a sensor sits on its bone, between its joints), at the priors'
    // distance scaled to the subject. That line is only as good as the
    // sensor's place: on the racing arm the cluster sits 24 degrees off the
    // humerus, so the shoulder lands 13 cm from the functional one, with the
    // bone length within 2 cm (docs/recordings.md).
    let fitted_children = fitted_root_children(template, &joints);
    if let (&[c], Some(root_prior)) = (fitted_children.as_slice(), template.root_prior) {
        let anchors = template
            .prior_fit
            .iter()
            .filter_map(|n| template.joint_index(n))
            .filter(|&s| resolved[s] && joints[s].is_some() && template.segments[s].prior.is_some())
            .count();
        let x_c = joints[c].as_ref().map(|j| j.in_parent).unwrap_or(Vec3::ZERO);
        let placed = if anchors >= 3 {
            local_at(0, prior_map.apply(root_prior))
        } else {
            let v = -x_c;
            let towards_sensor = v.try_normalize().filter(|_| v.length() > 0.01);
            template.segments[c]
                .prior
                .zip(towards_sensor)
                .map(|(prior_c, d)| x_c + d * (root_prior - prior_c).length() * prior_scale)
        };
        if let Some(p) = placed {
            segs[0].proximal = p;
            // bone length, eq. (7)
            segs[0].length = segs[0].primary_end().map_or(0.0, |e| lstsq::bone_length(p, e));
        }
    }
    compute_rest(take, template, &sensor, &joints, &mut segs, k0, heading, &chain_bone_lengths);

    // -- rms gaps after step 1
    // (the refit measured them already: same vectors, same take)
    let gaps: Vec<f64> =
        refit_gaps.unwrap_or_else(|| rms_gaps(take, None, &gap_joints(&joints, &sensor, &sensored_joints)));
    for (&c, g) in sensored_joints.iter().zip(gaps) {
        reports[c].as_mut().unwrap().rms_gap_ls = Some(g);
    }

    let cal = Calibration {
        subject: Subject {
            template: template.clone(),
            segments: segs,
            joints,
            chain_bone_lengths,
            prior_scale,
            up: opts.up,
            soft_tissue,
        },
        report: CalibrationReport {
            frames: take.frames,
            fps: take.fps,
            reference_frame,
            joints: reports,
            outliers,
            warnings,
        },
    };
    Ok((cal, prepared))
}

/// Below this ratio of its ends' median distance to its length a chain is
/// reported as folded ([`chain_fold_warning`]).
pub const CHAIN_FOLD_RATIO: f64 = 0.9;

/// The warning for a chain whose ends come much closer than its length in
/// most frames. Its bones are sized to reach its ends' longest distance
/// (so that it closes in every frame). Its end joints sit at the template's
/// priors; placed away from where the body turns, their distance varies as
/// the body moves, and then the chain is bent in most frames and its BVH
/// angles carry the bend. `chords` are the ends' distances over the frames
/// (reordered here).
fn chain_fold_warning(
    template: &Template,
    ch: &crate::subject::template::Chain,
    chords: &mut [f64],
    longest: f64,
) -> Option<String> {
    if chords.is_empty() || longest <= 0.0 {
        return None;
    }
    let shortest = chords.iter().fold(f64::INFINITY, |m, &c| m.min(c));
    let median = quantile(chords, 0.5);
    let ratio = median / longest;
    (ratio < CHAIN_FOLD_RATIO).then(|| {
        let seg = |s: usize| &template.segments[s];
        let (first, last) = (ch.segments[0], *ch.segments.last().expect("a chain has segments"));
        format!(
            "chain {}..{} ({} to {}): its end joints, placed by the template's priors, are {:.3}-{:.3} m apart over the take (median {:.3} m); its bones are sized to reach the longest, so in the median frame its ends are {:.0} % of its length apart and it is bent (its joint angles in the BVH carry the bend); if this part of the body stays straight, move the priors of {} and {} (bodycal-rs template) to where it turns, or give a segment of the chain a sensor",
            seg(first).name,
            seg(last).name,
            seg(first).joint,
            seg(ch.bottom).joint,
            shortest,
            longest,
            median,
            ratio * 100.0,
            seg(first).joint,
            seg(ch.bottom).joint,
        )
    })
}

/// Below this rms angle (degrees) a ball joint's least-seen direction is
/// worth more motion.
pub const WEAK_DIRECTION_DEG: f64 = 5.0;

/// The advice for a joint the take did not exercise enough, if any.
fn advice(t: &Template, j: &JointCal, r: &JointReport) -> Option<String> {
    let fit = r.fit.as_ref()?;
    let (p, c) = (&t.segments[j.parent].name, &t.segments[j.child].name);
    match j.kind {
        JointKind::Fixed => Some(format!(
            "{}: no rotation of {c} relative to {p} seen (range {:.1} deg): the centre was placed by the template's prior; \
             if this joint moves, move {c} relative to {p} in the range-of-motion take",
            j.name, fit.rom_deg
        )),
        JointKind::Hinge if j.placement.starts_with("twist-only") => Some(format!(
            "{}: {c} only twisted about the {p} axis: the centre along that axis was placed nearest to the {c} sensor; \
             flex and bend {c} to determine it",
            j.name
        )),
        JointKind::Ball if fit.angles_deg[0] < WEAK_DIRECTION_DEG => Some(format!(
            "{}: little rotation of {c} about one axis seen ({:.1} deg rms): the centre is less certain along it; \
             move {c} through a wider range (circles) in the range-of-motion take",
            j.name, fit.angles_deg[0]
        )),
        _ => None,
    }
}

struct MotionStats {
    rom_rad: f64,
    noise_rad: f64,
}

/// Range of motion and white noise of a joint's relative rotation
/// `S_k = R_jᵀ R_i`.
fn motion_stats(take: &Take, (i, j): Pair, ne: &NormalEquations) -> MotionStats {
    // mean rotation: the orthogonal polar factor of M = Σ S_k
    let mean = polar(&ne.m);
    let mean_q = quat_from_mat(&mean).conjugate();
    // NOTE: triples of consecutive frames every `step` frames (about 30 a
    // second): the range and the white noise are statistics of the take, and
    // neighbouring triples repeat each other
    let step = ((take.fps / 30.0).round() as usize).max(3);
    let rel = |f: usize| quat_from_mat(&(take.rotation(f, j).transpose() * take.rotation(f, i)));
    let valid = |f: usize| take.is_valid(f, i) && take.is_valid(f, j);
    let mut angles = Vec::with_capacity(take.frames / step + 1);
    let mut second = Vec::with_capacity(3 * (take.frames / step + 1));
    for f in (0..take.frames).step_by(step) {
        if !valid(f) {
            continue;
        }
        let s0 = rel(f);
        angles.push(rotvec(mean_q * s0).length());
        if f + 2 < take.frames && valid(f + 1) && valid(f + 2) {
            let (s1, s2) = (rel(f + 1), rel(f + 2));
            let d = rotvec(s1.conjugate() * s2) - rotvec(s0.conjugate() * s1);
            second.extend([d.x.abs(), d.y.abs(), d.z.abs()]);
        }
    }
    let rom = 2.0 * quantile(&mut angles, 0.99);
    // white noise per axis: second differences have variance 6 σ²;
    // median |x| = 0.6745 σ for a normal variable
    let noise = if second.len() > 10 { quantile(&mut second, 0.5) / 0.6745 / 6f64.sqrt() } else { 0.0 };
    MotionStats { rom_rad: rom, noise_rad: noise }
}

/// Frames where the relative rotation moved at least `min` (radians) since
/// the last frame kept.
fn near_duplicate_mask(take: &Take, (i, j): Pair, min: f64) -> Vec<bool> {
    let mut mask = vec![false; take.frames];
    let mut last: Option<Quat> = None;
    for (f, m) in mask.iter_mut().enumerate() {
        if !(take.is_valid(f, i) && take.is_valid(f, j)) {
            continue;
        }
        let s = quat_from_mat(&(take.rotation(f, j).transpose() * take.rotation(f, i)));
        if last.is_none_or(|l| rotvec(l.conjugate() * s).length() >= min) {
            *m = true;
            last = Some(s);
        }
    }
    mask
}

/// The axial parameter `t` (shift along the hinge axis) that puts the centre
/// on the plane through the neighbouring joint centres; `None` while no
/// neighbour is resolved.
fn place_hinge(
    t: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    c: usize,
    allow_parent_on_axis: bool,
) -> Option<(f64, String)> {
    let j = joints[c].as_ref()?;
    let (axis_p, axis_c) = j.axis?;
    let p = j.parent;
    let mut ts = Vec::new();
    let mut names = Vec::new();
    // parent's proximal joint, in the parent's frame
    if let Some(jp) = joints[p].as_ref().filter(|_| resolved[p] && t.segments[p].parent.is_some()) {
        let rel = jp.in_child - j.in_parent;
        let dist_to_axis = (rel - axis_p * rel.dot(axis_p)).length();
        // twist-only: the axis runs along the parent bone through its joint
        if allow_parent_on_axis || dist_to_axis > 0.25 * rel.length() {
            ts.push(axis_p.dot(rel));
            names.push(jp.name.clone());
        }
    }
    // child's primary distal joint, in the child's frame
    if let Some(d) = t.primary_child(c) {
        if let Some(jd) = joints[d].as_ref().filter(|_| resolved[d]) {
            ts.push(axis_c.dot(jd.in_parent - j.in_child));
            names.push(jd.name.clone());
        }
    }
    if ts.is_empty() {
        return None;
    }
    let tm = ts.iter().sum::<f64>() / ts.len() as f64;
    Some((tm, format!("hinge: axis meets the plane through {}", names.join(" and "))))
}

fn shift_along_axis(j: &mut JointCal, t: f64, how: String) {
    let (ap, ac) = j.axis.expect("hinge");
    j.in_parent += ap * t;
    j.in_child += ac * t;
    j.placement = how;
}

/// Median ratio of fitted bone lengths to the template's prior lengths.
fn prior_scale(t: &Template, joints: &[Option<JointCal>], resolved: &[bool]) -> Option<f64> {
    let mut ratios = Vec::new();
    for (s, seg) in t.segments.iter().enumerate() {
        let Some(jp) = joints[s].as_ref().filter(|_| resolved[s]) else {
            continue;
        };
        let Some(prior_p) = seg.prior else { continue };
        for &c in &seg.children {
            let (Some(jc), Some(prior_c)) = (joints[c].as_ref().filter(|_| resolved[c]), t.segments[c].prior) else {
                continue;
            };
            if jp.kind == JointKind::Fixed || jc.kind == JointKind::Fixed {
                continue;
            }
            let prior_len = (prior_c - prior_p).length();
            if prior_len > 0.05 {
                ratios.push(lstsq::bone_length(jp.in_child, jc.in_parent) / prior_len);
            }
        }
    }
    (!ratios.is_empty()).then(|| quantile(&mut ratios, 0.5))
}

/// The root's child joints that step 1 fitted from data (not chains, not
/// fixed): the hips in the default template.
fn fitted_root_children(t: &Template, joints: &[Option<JointCal>]) -> Vec<usize> {
    t.segments[0]
        .children
        .iter()
        .copied()
        .filter(|&c| t.segments[c].chain.is_none())
        .filter(|&c| t.segments[c].sensor.is_some() && t.segments[0].sensor.is_some())
        .filter(|&c| joints[c].as_ref().is_some_and(|j| j.kind != JointKind::Fixed))
        .collect()
}

/// Segment geometry from the joints placed so far.
fn build_segments(t: &Template, sensor: &[Option<usize>], joints: &[Option<JointCal>]) -> Vec<SegmentCal> {
    let mut segs: Vec<SegmentCal> = t
        .segments
        .iter()
        .enumerate()
        .map(|(s, seg)| {
            let distal: Vec<(usize, Vec3)> =
                seg.children.iter().filter_map(|&c| joints[c].as_ref().map(|j| (c, j.in_parent))).collect();
            let proximal = match &joints[s] {
                Some(j) => j.in_child,
                None => Vec3::ZERO,
            };
            SegmentCal {
                name: seg.name.clone(),
                sensor: sensor[s],
                proximal,
                distal,
                end: t.is_leaf(s).then_some(Vec3::ZERO),
                primary: t.primary_child(s),
                length: 0.0,
                rest: Quat::IDENTITY,
            }
        })
        .collect();
    // the root point: the mean of the root's fitted child joints (the hip
    // centres in the default template), else its sensor
    let fitted: Vec<Vec3> =
        fitted_root_children(t, joints).into_iter().filter_map(|c| joints[c].as_ref().map(|j| j.in_parent)).collect();
    if !fitted.is_empty() {
        segs[0].proximal = fitted.iter().copied().sum::<Vec3>() / fitted.len() as f64;
    }
    for s in segs.iter_mut() {
        s.length = s.primary_end().map_or(0.0, |e| lstsq::bone_length(s.proximal, e));
    }
    segs
}

/// World position of a joint at frame `f` from its parent side.
fn joint_world(take: &Take, sensor: &[Option<usize>], j: &JointCal, f: usize) -> Option<Vec3> {
    let i = sensor[j.parent]?;
    take.is_valid(f, i).then(|| take.position(f, i) + take.rotation(f, i) * j.in_parent)
}

/// The heading frame at `f`: columns (left, up, forward) in world axes.
fn heading_at(
    take: &Take,
    t: &Template,
    sensor: &[Option<usize>],
    joints: &[Option<JointCal>],
    f: usize,
    up: Vec3,
) -> Mat3 {
    let lateral = t
        .heading
        .as_ref()
        .and_then(|(r, l)| {
            let jr = joints[t.joint_index(r)?].as_ref()?;
            let jl = joints[t.joint_index(l)?].as_ref()?;
            Some(joint_world(take, sensor, jl, f)? - joint_world(take, sensor, jr, f)?)
        })
        .or_else(|| {
            // no heading joints: the root sensor's x axis
            let i = sensor[0]?;
            take.is_valid(f, i).then(|| take.rotation(f, i).x_axis)
        })
        .unwrap_or(Vec3::X);
    crate::maths::frame_from_y_x(up, lateral)
}

/// The frame closest to the rest pose: the smallest sum of squared angles
/// between fitted bones and their rest directions in the heading frame.
fn choose_reference_frame(
    take: &Take,
    t: &Template,
    segs: &[SegmentCal],
    joints: &[Option<JointCal>],
    resolved: &[bool],
    up: Vec3,
) -> usize {
    let sensor: Vec<Option<usize>> = segs.iter().map(|s| s.sensor).collect();
    let bones: Vec<(usize, Vec3, Vec3)> = (0..segs.len())
        .filter(|&s| !t.is_leaf(s) && s != 0 && resolved[s] && sensor[s].is_some())
        .filter_map(|s| {
            let c = segs[s].primary?;
            resolved[c].then_some(())?;
            let a = (segs[s].primary_end()? - segs[s].proximal).try_normalize()?;
            Some((s, a, t.segments[s].rest))
        })
        .collect();
    let cost: Vec<f64> = (0..take.frames)
        .into_par_iter()
        .map(|f| {
            if (0..take.n_sensors()).any(|i| !take.is_valid(f, i)) {
                return f64::INFINITY;
            }
            let h = heading_at(take, t, &sensor, joints, f, up);
            bones
                .iter()
                .map(|&(s, a, rest)| {
                    let d = take.rotation(f, sensor[s].unwrap()) * a;
                    let e = h * rest;
                    d.dot(e).clamp(-1.0, 1.0).acos().powi(2)
                })
                .sum()
        })
        .collect();
    cost.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(f, _)| f)
}

/// The template's priors fitted to the subject at the reference frame:
/// rotation and translation by least squares on the `prior_fit` joints
/// (Kabsch), scale from the fitted bone lengths; with fewer than three
/// such joints the heading frame gives the rotation.
#[allow(clippy::too_many_arguments)]
fn fit_priors(
    take: &Take,
    t: &Template,
    sensor: &[Option<usize>],
    joints: &[Option<JointCal>],
    resolved: &[bool],
    k0: usize,
    heading: Mat3,
    scale: f64,
) -> Similarity {
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for name in &t.prior_fit {
        let Some(s) = t.joint_index(name) else {
            continue;
        };
        let (Some(j), Some(prior)) = (joints[s].as_ref().filter(|_| resolved[s]), t.segments[s].prior) else {
            continue;
        };
        if let Some(w) = joint_world(take, sensor, j, k0) {
            src.push(prior * scale);
            dst.push(w);
        }
    }
    let r = if src.len() >= 3 { kabsch(&src, &dst) } else { heading };
    let t_mean = if src.is_empty() {
        let root = sensor[0].map(|i| take.position(k0, i)).unwrap_or(Vec3::ZERO);
        root - r * t.root_prior.unwrap_or(Vec3::ZERO) * scale
    } else {
        let n = src.len() as f64;
        dst.iter().copied().sum::<Vec3>() / n - r * (src.iter().copied().sum::<Vec3>() / n)
    };
    Similarity { s: scale, r, t: t_mean }
}

/// Rest rotations (segment frame -> canonical T-pose axes) of every segment
/// and the bone lengths.
#[allow(clippy::too_many_arguments)]
fn compute_rest(
    take: &Take,
    t: &Template,
    sensor: &[Option<usize>],
    joints: &[Option<JointCal>],
    segs: &mut [SegmentCal],
    k0: usize,
    heading: Mat3,
    chain_bone: &[f64],
) {
    let h_inv = Quat::from_mat3(&heading).conjugate();
    let world_rot = |s: usize| -> Option<Quat> {
        let i = sensor[s]?;
        take.is_valid(k0, i).then(|| quat_from_mat(&take.rotation(k0, i)))
    };
    // hinge targets shared by both sides of a hinge: canonical axis index
    let mut hinge_target: Vec<Option<Vec3>> = vec![None; segs.len()];
    for s in 0..segs.len() {
        let seg_t = &t.segments[s];
        if let Some(ci) = seg_t.chain {
            // chain bones: local +z is the bone; rest = swing(+z -> rest dir)
            let _ = ci;
            segs[s].rest = swing(Vec3::Z, seg_t.rest);
            segs[s].length = chain_bone[seg_t.chain.unwrap()];
            continue;
        }
        let Some(w) = world_rot(s) else {
            segs[s].rest = h_inv;
            continue;
        };
        if t.is_leaf(s) {
            // hands, feet, head keep their reference-frame angle to the parent
            // (to the nearest sensored ancestor when the parent is a chain bone:
            // the head to the chest)
            let mut p = seg_t.parent.unwrap_or(0);
            while world_rot(p).is_none() && t.segments[p].parent.is_some() {
                p = t.segments[p].parent.unwrap_or(0);
            }
            let wp = world_rot(p).unwrap_or(w);
            let rp = segs[p].rest;
            segs[s].rest = rp * wp.conjugate() * w;
            continue;
        }
        let axis = segs[s].primary_end().and_then(|e| (e - segs[s].proximal).try_normalize());
        let mut rest = match axis {
            Some(a) => {
                let d = w * a;
                let e = Quat::from_mat3(&heading) * seg_t.rest;
                h_inv * swing(d, e) * w
            }
            None => h_inv * w,
        };
        // hinge axes land exactly on a canonical axis perpendicular to the bone
        let hinge = [joints[s].as_ref().map(|j| (j, false))]
            .into_iter()
            .chain(seg_t.children.iter().map(|&c| joints[c].as_ref().map(|j| (j, true))))
            .flatten()
            .find(|(j, _)| {
                j.kind == JointKind::Hinge
                    && j.axis.is_some_and(|(ap, ac)| {
                        let h = if j.parent == s { ap } else { ac };
                        axis.is_none_or(|a| h.dot(a).abs() < 0.9)
                    })
            });
        if let Some((j, _)) = hinge {
            let (ap, ac) = j.axis.unwrap();
            let h_local = if j.parent == s { ap } else { ac };
            let h_rest = rest * h_local;
            let r = seg_t.rest;
            let target = hinge_target[j.child].unwrap_or_else(|| {
                let mut best = Vec3::X;
                let mut best_dot = -1.0;
                for c in [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z] {
                    if c.dot(r).abs() < 0.5 && c.dot(h_rest) > best_dot {
                        best_dot = c.dot(h_rest);
                        best = c;
                    }
                }
                best
            });
            hinge_target[j.child] = Some(target);
            // twist about the rest direction taking h_rest's perpendicular part to target
            let hp = (h_rest - r * h_rest.dot(r)).try_normalize();
            if let Some(hp) = hp {
                let ang = r.dot(hp.cross(target)).atan2(hp.dot(target));
                rest = Quat::from_axis_angle(r, ang) * rest;
            }
        }
        segs[s].rest = rest.normalize();
    }
}
