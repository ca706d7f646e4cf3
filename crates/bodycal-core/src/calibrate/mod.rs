//! The subject's calibration: step 1 for every joint (seed eqs. 1-7, via
//! [`crate::calibrate::lstsq`]), the joint kinds, the rules that place what the data
//! leaves open, bone lengths, chain lengths and the rest pose of the BVH.
//!
//! Rules (docs/method.md, "How undetermined joints are placed"):
//! - **ball**: the full least-squares solution of eq. (6);
//! - **hinge** (one direction undetermined, the hinge axis): the centre is
//!   where the axis crosses the plane perpendicular to it through the
//!   neighbouring joint centres (the parent's proximal joint and the child's
//!   distal joint; their mean axial position when both exist). A twist-only
//!   hinge (axis along the parent bone through its proximal joint) uses the
//!   child's distal joint, or failing that the prior bone length bounded by
//!   where the two sensors sit along the axis (from a proximal joint placed
//!   from the data), or the point of the axis nearest to the child's sensor;
//! - **fixed** (no relative rotation seen): the template's prior centre,
//!   fitted to the subject at the reference frame; the child-side vector is
//!   then the least-squares fit given the parent-side one;
//! - **chain ends** (joints to unsensored chains): the prior centre, fitted
//!   the same way; each chain's bones are equal and together as long as the
//!   longest distance between its two ends seen in the take, so the chain
//!   can close in every frame.

//!
//! Files: `fit` (the joints' fits and kinds), `placement` (the rules above),
//! `refit` (the soft-tissue refit), `offsets` (the sensors' slow offsets
//! taken out before the fits), `rest` (reference frame, heading, rest
//! pose), `robust` (outliers), `lstsq` (eqs. 1-7), `soft_tissue` (the
//! models), `topology` (`--template auto`), `apply` (a subject on a take),
//! `checks` (mistakes refused before solving: quaternion order, units, up
//! axis), `propose` (a template proposed from a C3D's markers).

pub(crate) mod apply;
pub mod bootstrap;
pub mod checks;
mod fit;
pub mod lstsq;
pub mod offsets;
mod placement;
pub mod propose;
mod refit;
mod rest;
pub mod robust;
pub(crate) mod soft_tissue;
pub mod topology;
pub mod verdict;

use fit::{fit_joints, gap_joints, least_gap_refit, rms_gaps, GapJoint, JointFits};
use placement::*;
pub use placement::{MEASURED_AGREEMENT, MEASURED_HALF95, PRIOR_SPREAD};
use refit::soft_tissue_refit;
use rest::*;

use crate::error::{Error, Result, Warning, WarningKind};
use crate::maths::geometry::{kabsch, polar};
use crate::maths::stats::quantile;
use crate::maths::{quat_from_mat, rotvec, swing, Mat3, Quat, Vec3};
use crate::subject::bind::Binding;
use crate::subject::report::{CalibrationReport, FitStats, JointReport};
use crate::subject::template::Template;
use crate::subject::{JointCal, JointKind, Rule, SegmentCal, Subject};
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
    /// Whether the sensors' slow relative offsets are fitted and taken out
    /// before the fits ([`offsets`], `--offsets`).
    pub offsets: Offsets,
    /// Bone lengths measured on the subject (m), by segment name (its bone,
    /// from its proximal joint to its primary distal joint: `l_forearm` for
    /// elbow to wrist), for the bones a take cannot measure: where the take
    /// leaves the distal joint open along the bone (a hand that only
    /// twists, as when it holds a prop, or a wrist held still) it goes at
    /// this length from the proximal joint, before the other side's bone
    /// and the prior, its interval [`MEASURED_HALF95`]; a bone the take
    /// measures keeps the take's length, and a warning names a measurement
    /// more than [`MEASURED_AGREEMENT`] from it; a bone with a joint placed
    /// otherwise (a knee held bent, at its prior) keeps that placement, with
    /// a warning (`--bone-lengths`).
    pub bone_lengths: Vec<(String, f64)>,
}

crate::choices! {
/// Whether step 1 fits the sensors' slow offsets (`--offsets`).
#[derive(Default)]
pub enum Offsets ("offsets") {
    /// On, unless the take's positions come from an optical system (a
    /// C3D's marker clusters, a column map with `drift = false`, an NPZ or
    /// a take CSV marked `drift_free`), which does
    /// not drift: their slow residual is the skin's, which the soft-tissue
    /// models own ([`Take::drift_free`]).
    #[default]
    Auto = "auto",
    /// Always: the positions may drift (a magnetic tracker's field).
    On = "on",
    /// Never: the positions as recorded (the seed's).
    Off = "off",
}
}

impl Offsets {
    /// Whether the offsets are fitted on `take`.
    pub fn on(self, take: &Take) -> bool {
        match self {
            Offsets::Auto => !take.drift_free,
            Offsets::On => true,
            Offsets::Off => false,
        }
    }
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
            offsets: Offsets::Auto,
            bone_lengths: Vec::new(),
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
        for (k, (name, len)) in self.bone_lengths.iter().enumerate() {
            if !(len.is_finite() && (0.01..=3.0).contains(len)) {
                return Err(Error::option(
                    "bone_lengths",
                    format!("{name}: {len} m is not a bone length (0.01 to 3 m)"),
                ));
            }
            if self.bone_lengths[..k].iter().any(|(n, _)| n == name) {
                return Err(Error::option("bone_lengths", format!("{name} is given twice")));
            }
        }
        Ok(())
    }

    /// [`CalibrateOptions::bone_lengths`] by segment of `template`; an error
    /// names a segment the template lacks, or one whose bone does not end
    /// at a joint (the root's, a leaf's).
    fn given_lengths(&self, template: &Template) -> Result<Given> {
        let mut given = vec![None; template.segments.len()];
        for (name, len) in &self.bone_lengths {
            let names = template.segments.iter().map(|s| s.name.as_str());
            let Some(s) = template.segment_index(name) else {
                let hint =
                    crate::error::did_you_mean(name, names).map_or(String::new(), |m| format!(" (did you mean {m}?)"));
                return Err(Error::option("bone_lengths", format!("the template has no segment {name:?}{hint}")));
            };
            if template.segments[s].parent.is_none() || template.primary_child(s).is_none() {
                return Err(Error::option(
                    "bone_lengths",
                    format!("{name}: its bone does not run between two joints (the root's, or a leaf's to its end)"),
                ));
            }
            given[s] = Some(*len);
        }
        Ok(Given(given))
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
    /// sensors, the outliers step 1 found marked missing, its slow offsets
    /// taken out ([`offsets`]; an error on another take) and the soft
    /// tissue compensated ([`calibrate_owned`] returns it so, without a
    /// copy).
    pub fn prepare(&self, take: &Take) -> Result<Take> {
        let binding = Binding::for_template(&self.subject.template, take)?;
        let mut out = binding.apply(take.clone());
        robust::mark_missing(&mut out, &self.report.outliers);
        if let Some(o) = &self.report.offsets {
            o.take_out(&mut out)?;
        }
        self.subject.soft_tissue.compensate_in_place(&mut out);
        Ok(out)
    }

    /// The joint called `name` and what step 1 found about it.
    pub fn joint(&self, name: &str) -> Option<(&JointCal, &JointReport)> {
        let j = self.subject.joint(name)?;
        Some((j, self.report.joint(j.child)))
    }

    /// Whether the calibration can be used: every fitted joint graded
    /// ([`verdict::judge`] on the calibration take's own figures).
    pub fn verdict(&self) -> verdict::Verdict {
        verdict::judge(&self.subject, &self.report, None)
    }

    fn with_warning_first(mut self, w: Option<Warning>) -> Calibration {
        if let Some(w) = w {
            self.report.warnings.insert(0, w);
        }
        self
    }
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
    let (mut cal, take) = calibrate_bound(take, template, opts)?;
    // the block bootstrap, once per calibration, on the take as step 2 sees
    // it: the verdict's centre spread, the stated 95 % radius of every
    // fitted joint's centre and interval of every bone's length
    bootstrap::state_intervals(&cal.subject, &mut cal.report, &take);
    Ok((cal.with_warning_first(bound_warning), take))
}

/// [`calibrate_cow`] on a take bound to the template's sensors.
fn calibrate_bound<'a>(
    take: std::borrow::Cow<'a, Take>,
    template: &Template,
    opts: &CalibrateOptions,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    let with_offsets = opts.offsets.on(&take);
    if !opts.robust {
        if !with_offsets {
            return calibrate_clean(take, template, opts, Vec::new(), None);
        }
        let pairs = fit::sensored_pairs(&take, template).1;
        return calibrate_without_offsets(take.into_owned(), &pairs, template, opts, Vec::new());
    }
    // outliers: a first plain fit gives the joint kinds, IRLS the weights
    let first = fit_joints(&take, template, opts)?;
    let (pairs, drops) = first.sensor_pairs();
    let ropts = robust::RobustOptions { c: opts.robust_c, ..Default::default() };
    let rw = robust::reweight(&take, &pairs, &drops, &ropts);
    let outliers = robust::outliers(&take, &pairs, &rw.weights, &robust::RobustOptions::default());
    // the weights (one a joint and frame) are not needed again
    drop(rw);
    if outliers.is_empty() && !with_offsets {
        // nothing to take out: the take is the one the first fit saw
        return calibrate_clean(take, template, opts, outliers, Some(first));
    }
    drop(first);
    let mut cleaned = take.into_owned();
    robust::mark_missing(&mut cleaned, &outliers);
    if with_offsets {
        return calibrate_without_offsets(cleaned, &pairs, template, opts, outliers);
    }
    calibrate_clean(std::borrow::Cow::Owned(cleaned), template, opts, outliers, None)
}

/// [`calibrate_clean`] on `take` with its slow offsets at the joints
/// `pairs` taken out ([`offsets`]); the report keeps them.
fn calibrate_without_offsets<'a>(
    mut take: Take,
    pairs: &[Pair],
    template: &Template,
    opts: &CalibrateOptions,
    outliers: Vec<(usize, usize)>,
) -> Result<(Calibration, std::borrow::Cow<'a, Take>)> {
    let found = offsets::estimate(&take, pairs);
    if let Some(o) = &found {
        o.take_out(&mut take)?;
    }
    let (mut cal, take) = calibrate_clean(std::borrow::Cow::Owned(take), template, opts, outliers, None)?;
    if let Some(o) = &found {
        // the gaps after step 1 as reported (the verdict, the stated radii,
        // `solve --subject` on this take): on the positions as recorded,
        // the offsets put back
        let gaps = apply::take_gaps_with(&cal.subject, &take, Some(o));
        for (r, g) in cal.report.joints.iter_mut().zip(gaps) {
            if let (Some(r), Some(g)) = (r.as_mut(), g) {
                r.rms_gap_ls = Some(g);
            }
        }
    }
    cal.report.offsets = found;
    Ok((cal, take))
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
/// `opts.soft_tissue` as they are: the placement rules, the soft-tissue
/// refit, the plane rule again on the refitted centres, the chains and the
/// rest pose, in that order.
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
        unresolved_hinges,
        spectra,
        fixed,
        ..
    } = fits;
    let mut resolved: Vec<bool> =
        (0..ns).map(|c| joints[c].as_ref().is_some_and(|j| j.kind == JointKind::Ball)).collect();

    // -- hinges: the plane through the neighbouring joint centres
    let hinge_equations = unresolved_hinges.clone();
    let (joints_before, resolved_before) = (joints.clone(), resolved.clone());
    let mut keep: Vec<usize> = Vec::new();
    // the gap test's balls judged by the skeleton's scale once every hinge
    // is placed; an implausible one keeps its rule (the rounds again, until
    // no new one: at most once per hinge)
    let left = loop {
        let left = place_hinges(template, &mut joints, &mut resolved, unresolved_hinges.clone(), &keep);
        let more = placement::implausible_balls(template, &joints, &resolved, &left.made_balls);
        if more.is_empty() {
            break left;
        }
        keep.extend(more);
        (joints, resolved) = (joints_before.clone(), resolved_before.clone());
    };
    // -- hinges whose axis runs along the bone: the other side's bone, else
    // the prior bone length; what is placed from the data is kept for the
    // rules below
    let given = opts.given_lengths(template)?;
    let measured = place_along_bone(template, &mut joints, &resolved, &left, &given);
    // -- scale of the subject relative to the priors: median over fitted
    // bones; the hinges whose axis runs along their child's bone at the prior
    // length, and the scale again without the lengths they had
    let mut prior_scale = prior_scale(template, &joints, &resolved).unwrap_or(1.0);
    if placement::place_along_child_bone(template, &mut joints, &resolved, prior_scale) {
        prior_scale = placement::prior_scale(template, &joints, &resolved).unwrap_or(1.0);
    }
    let by_prior = place_twist_only(template, &mut joints, &mut resolved, left.twist_only, &measured, &given);

    // -- reference frame and heading
    let segs = build_segments(template, &sensor, &joints);
    let reference_frame = match opts.tpose_frame {
        Some(f) if f < take.frames => f,
        Some(f) => return Err(Error::option("tpose_frame", format!("{f} is outside the take (0..{})", take.frames))),
        None => choose_reference_frame(&take, template, &segs, &joints, &resolved, opts.up),
    };
    let k0 = reference_frame;
    let heading = heading_at(&take, template, &sensor, &joints, k0, opts.up);

    // -- priors fitted to the subject at the reference frame, taken at the
    // reference frame's samples as step 1 saw them (before any soft-tissue
    // compensation of the take below)
    // (the hinges to be placed by the priors are not among the joints they
    // are fitted on)
    for &c in &by_prior {
        resolved[c] = false;
    }
    let prior_map = fit_priors(&take, template, &sensor, &joints, &resolved, k0, heading, prior_scale);
    let at_k0 = AtReference::new(&take, &sensor, k0, prior_map);
    for &c in &by_prior {
        resolved[c] = true;
    }
    placement::place_by_prior(template, &mut joints, &resolved, &by_prior, &at_k0);
    let fixed_equations = fixed.clone();
    place_fixed(
        template,
        (&take, &sensor),
        &mut joints,
        &mut resolved,
        fixed,
        &at_k0,
        &measured,
        &given,
        prior_scale,
        &mut warnings,
    );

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
    // -- the plane-rule hinges on the planes through their neighbours as the
    // refit left them; then a hinge placed through its proximal neighbour
    // alone whose distal joint only twists takes the twist's plane too (the
    // soft tissue's shift of the twist's line taken out by the refit); a
    // moved centre has its gap measured again below
    let replaced = replace_on_planes(template, &mut joints);
    let twisted = place_through_twist_children(
        template,
        &mut joints,
        &left.proximal_only,
        &hinge_equations,
        take.fps,
        take.frames as f64 / take.fps,
    );
    // -- and towards the take's own centre along their axes, where the take
    // turned them about their other axes
    let weighed = placement::weigh_with_the_take(template, &mut joints, &reports, &hinge_equations, take.fps);
    // -- and the hinges at a measured bone length at it again from where
    // their proximal joints are now
    let remeasured = placement::replace_measured(template, &mut joints, &given, &fixed_equations);
    if replaced || twisted || weighed || remeasured {
        refit_gaps = None;
    }
    let prepared = take;
    let take: &Take = &prepared;

    // -- chain ends and chain lengths
    let mut placed = Placed { joints: &mut joints, reports: &mut reports, resolved: &mut resolved };
    let chain_bone_lengths = place_chains(take, template, &sensor, &mut placed, &at_k0, &mut warnings)?;

    // -- segments, lengths, rest pose
    let mut segs = build_segments(template, &sensor, &joints);
    place_partial_root(template, &joints, &resolved, &mut segs, &at_k0, prior_scale);
    // -- a measured bone that the take measured too: the take's length kept
    // (a joint the take places: eq. 6 or the plane rule through such centres);
    // one placed otherwise (a fixed joint's prior) is named: the measurement
    // places only a twist-only hinge or a fixed joint at either end of a limb
    for (s, len) in given.0.iter().enumerate().filter_map(|(s, l)| Some((s, (*l)?))) {
        let d = template.primary_child(s).expect("checked");
        let Some(jd) = joints[d].as_ref().filter(|j| !j.rule.is_measured()) else { continue };
        // a fixed proximal joint placed from the distal one at it
        if joints[s].as_ref().is_some_and(JointCal::measured_from_distal) {
            continue;
        }
        let name = &template.segments[s].name;
        let by_take = |j: &JointCal| j.rule == Rule::Data || j.rule.planes().is_some();
        let other = [joints[s].as_ref(), Some(jd)].into_iter().flatten().find(|j| !by_take(j));
        let w = if let Some(j) = other {
            format!(
                "{name}: the measured {:.0} mm is not used: {} was placed by the rule {} (a measured length places a \
                 twist-only hinge or a fixed joint at either end of a limb only)",
                len * 1e3,
                j.name,
                j.rule
            )
        } else if (segs[s].length - len).abs() > MEASURED_AGREEMENT {
            format!(
                "{name}: measured {:.0} mm, the take gives {:.0} mm (both joints placed by it): the take's length is kept",
                len * 1e3,
                segs[s].length * 1e3
            )
        } else {
            continue;
        };
        warnings.push(Warning::new(WarningKind::Placement, w).joint(&jd.name));
    }
    compute_rest(take, template, &sensor, &joints, &mut segs, k0, heading, &chain_bone_lengths);

    // -- rms gaps after step 1
    // (the refit measured them already, unless a centre moved since: same
    // vectors, same take)
    let gaps: Vec<f64> =
        refit_gaps.unwrap_or_else(|| rms_gaps(take, None, &gap_joints(&joints, &sensor, &sensored_joints), None));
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
            bones: Vec::new(),
            outliers,
            warnings,
            offsets: None,
        },
    };
    Ok((cal, prepared))
}
