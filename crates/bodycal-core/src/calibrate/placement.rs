//! The placement rules of step 1 for what the data leaves open (the
//! module docs of [`super`]): hinge centres on the plane of their
//! neighbours, priors fitted to the subject for fixed joints and chain ends,
//! chain bone lengths, the root of a partial skeleton, and the advice for a
//! joint the take did not exercise.

use super::*;
use crate::maths::geometry::Similarity;
use crate::maths::stats;
use crate::subject::{FIXED_ALONG, FIXED_ANCHORED, FIXED_LINE, MEASURED_LENGTH, TWIST_CHILD};

/// The joints being placed, what step 1 reports of each and which are
/// placed already, by segment.
pub(super) struct Placed<'a> {
    pub(super) joints: &'a mut [Option<JointCal>],
    pub(super) reports: &'a mut [Option<JointReport>],
    pub(super) resolved: &'a mut [bool],
}

/// The reference frame's samples (as step 1 saw them) and the template's
/// priors fitted to the subject there ([`fit_priors`]).
pub(super) struct AtReference {
    sensor: Vec<Option<usize>>,
    samples: Vec<Option<(Vec3, Mat3)>>,
    priors: Similarity,
    frame: usize,
}

impl AtReference {
    pub(super) fn new(take: &Take, sensor: &[Option<usize>], k0: usize, priors: Similarity) -> AtReference {
        let samples = (0..take.n_sensors())
            .map(|i| take.is_valid(k0, i).then(|| (take.position(k0, i), take.rotation(k0, i))))
            .collect();
        AtReference { sensor: sensor.to_vec(), samples, priors, frame: k0 }
    }

    /// The world point `w` in the frame of segment `s`'s sensor at the
    /// reference frame, if that sensor was seen there.
    pub(super) fn local(&self, s: usize, w: Vec3) -> Option<Vec3> {
        let (p, r) = self.samples[self.sensor[s]?]?;
        Some(r.transpose() * (w - p))
    }

    /// A template prior (template coordinates) fitted to the subject, in the
    /// frame of segment `s`'s sensor.
    pub(super) fn prior_in(&self, s: usize, prior: Vec3) -> Option<Vec3> {
        self.local(s, self.priors.apply(prior))
    }
}

/// What [`place_hinges`] leaves: the twist-only hinges that no neighbour
/// places, and the hinges placed by their proximal neighbour alone, in the
/// order they were placed (for [`place_along_bone`]).
pub(super) struct HingesLeft {
    pub(super) twist_only: Vec<(usize, NormalEquations)>,
    pub(super) proximal_only: Vec<usize>,
    /// The hinges the gap test made balls ([`hinge_opens_the_gap`]).
    pub(super) made_balls: Vec<usize>,
}

/// Hinges placed on the plane through their neighbouring joint centres, in
/// as many rounds as place another (a hinge's neighbour may be a hinge);
/// the hinges of `keep_hinges` stay hinges whatever the gap test says
/// ([`implausible_balls`]).
pub(super) fn place_hinges(
    template: &Template,
    joints: &mut [Option<JointCal>],
    resolved: &mut [bool],
    mut unresolved: Vec<(usize, NormalEquations)>,
    keep_hinges: &[usize],
) -> HingesLeft {
    let mut proximal_only = Vec::new();
    let mut made_balls = Vec::new();
    loop {
        let mut progress = false;
        let mut still = Vec::new();
        let mut scale = prior_scale(template, joints, resolved);
        for (c, ne) in unresolved.drain(..) {
            // a round that began without the subject's scale measures it
            // again until there is one: a wrist placed after its elbow in
            // the round had no scale, and its through-joint test fell back
            // to the distance to eq. (6)'s point (137 mm on a 196 mm CMU
            // forearm): an axis 8 deg from the forearm went to the plane
            // rule and then along the bone, at the prior length that the
            // tilted twists then took, 61-96 mm off (the CMU jumps' short
            // hard takes, development part of the accuracy suite, seeds 2,
            // 5 and 7 with other bodies)
            if scale.is_none() {
                scale = prior_scale(template, joints, resolved);
            }
            match place_hinge(template, joints, resolved, c, scale) {
                Some((t, how, rule)) => {
                    let j = joints[c].as_mut().unwrap();
                    resolved[c] = true;
                    progress = true;
                    if !keep_hinges.contains(&c) && hinge_opens_the_gap(j, t, &ne) {
                        made_balls.push(c);
                        continue;
                    }
                    shift_along_axis(j, t, how, rule);
                    if rule == Rule::PlaneProximal {
                        proximal_only.push(c);
                    }
                }
                None => still.push((c, ne)),
            }
        }
        unresolved = still;
        if !progress || unresolved.is_empty() {
            return HingesLeft { twist_only: unresolved, proximal_only, made_balls };
        }
    }
}

/// The hinge rule's gap may exceed the least-squares (eq. 6) gap by this
/// fraction and [`GAP_SLACK_M`]. Chosen on the development part of the
/// accuracy suite: with the soft-tissue refit's 2 % the noisy short takes'
/// elbows and knees, whose least-squares centres along the axis are
/// 7-13 cm off, were made balls; at 25 % only the clean takes change (every
/// one of them for the better: a short take's hip 71.5 mm and the Daz
/// elbows 12-19 mm to 0.0 mm).
pub const GAP_SLACK: f64 = 0.25;
/// See [`GAP_SLACK`] (m): what a noise-free take's rounding alone can open,
/// four times (the factor of the classification's `4 x noise`) the rms gap
/// of a clean fit whose two sensors' positions are rounded to the take
/// file's 1 um (6 decimals of a metre: per axis uniform on +-0.5 um, rms
/// `1/sqrt(12)` um, two sensors and three axes: `sqrt(6/12)` = 0.71 um; the
/// clean CSV takes of the accuracy suite show 0.7-0.8 um). Every noisy take's
/// gap is millimetres, where the fraction decides. It was 0.1 mm, which kept
/// clean takes' elbows and knees hinges whose least-seen direction turned
/// 0.2-1.3 degrees rms, placed by the plane rule 2.4-8.1 mm off where
/// eq. (6) is exact (the Xia et al. style walks, the CMU salsa's knees; the
/// rule's gaps 4-25 um where measured: the salsa knees, a style walk's elbow).
pub const GAP_SLACK_M: f64 = 4.0 * std::f64::consts::FRAC_1_SQRT_2 * 1e-6;

/// The gap test ([`hinge_opens_the_gap`]) trusts the take's centre along
/// the axis only where the rms gap of eq. (6)'s full solution over the
/// least-seen direction's angle (rms, radians) is under this (m): the move
/// along the axis that would double the squared gap, the scale to which the
/// data place the centre there with one effective sample, whatever the
/// noise's correlation. Moving by `t` along the axis adds `t^2 a0^2` to
/// the squared rms gap (`a0` that angle), so the test's 25 % alone fires at
/// `t > 0.75 g / a0`: about one such scale, a weak test where the gap is
/// slow soft tissue and drift. A noise-free take's micrometre gaps give at
/// most 5 um (the development part at seeds 1, 3 and 38, 228 clean
/// firings); every noisy take where the test fired, 13-34 cm: a short
/// style walk's right knee (seed 38, `proximal` and `literature`, realistic
/// and hard) made a ball 98-195 mm off along its axis, which the bone's
/// length cannot show, and the salsa's long hard take at seed 54
/// (`proximal`): a right wrist whose twist axis runs 20 deg from the
/// forearm, made a ball 99.6 mm off by the foot of the perpendicular from
/// the elbow (a forearm of 282 mm, inside [`PLAUSIBLE_BONE_LOG`]), the left
/// wrist then taking that length as the other side's. Between the two
/// scales the choice is free; 1 mm is twice the clean target.
pub const GAP_AXIS_SCALE_M: f64 = 1e-3;

/// Whether moving hinge `j` by `t` along its axis (the plane rule) opens
/// its rms gap beyond the full least-squares solution's (eq. 6 with no
/// direction dropped) by more than [`GAP_SLACK`] and [`GAP_SLACK_M`], on a take
/// that pins the centre along the axis ([`GAP_AXIS_SCALE_M`]): then
/// the take did determine the centre along the axis (the least-seen
/// direction turned less than the hinge threshold but enough for the data
/// to place it, as a clean short take's hip at 1.99 degrees rms, which the
/// rule put 7 cm off), and the joint is made a ball at that solution
/// (returns true, `j` changed). Moving a centre by `t` along a direction
/// `v = [a_c; a_p]` of eq. (5) adds `t^2 v^T Q^T Q v` to the sum of squares
/// (eq. 6's normal matrix); the comparison is on the rms gaps
/// `sqrt(|Q u - d|^2 / n)`.
fn hinge_opens_the_gap(j: &mut JointCal, t: f64, ne: &NormalEquations) -> bool {
    // (a fit has at least 10 frames; without frames there is nothing to test)
    if ne.n < 10.0 {
        return false;
    }
    let (ap, ac) = j.axis.expect("hinge");
    let placed = lstsq::join(j.in_child + ac * t, j.in_parent + ap * t);
    let spectrum = lstsq::Spectrum::of(ne);
    let ball = spectrum.solve(&ne.rhs(), 0);
    let (g_rule, g_ball) = ((ne.residual(&placed) / ne.n).sqrt(), (ne.residual(&ball) / ne.n).sqrt());
    if !(g_ball.is_finite() && g_rule > (1.0 + GAP_SLACK) * g_ball + GAP_SLACK_M) {
        return false;
    }
    // only a take that pins the centre along the axis: its gap over the
    // least-seen angle (the move along the axis that doubles the squared gap)
    // under GAP_AXIS_SCALE_M
    let a0 = spectrum.angles(ne.n)[0];
    if !(g_ball < GAP_AXIS_SCALE_M * a0) {
        return false;
    }
    let (l, c) = lstsq::split(&ball);
    j.in_child = l;
    j.in_parent = c;
    j.kind = JointKind::Ball;
    j.axis = None;
    j.rule = Rule::Data;
    j.placement = format!(
        "least squares (eq. 6): the hinge rule would open the gap from {:.1} to {:.1} mm",
        g_ball * 1e3,
        g_rule * 1e3
    );
    true
}

/// The hinges among `balls` (made balls by the gap test,
/// [`HingesLeft::made_balls`]) whose least-squares centre leaves the bone
/// that ends at it implausible: the length from its parent segment's
/// proximal joint more than [`PLAUSIBLE_BONE_LOG`] from the template's prior
/// length scaled to the subject ([`prior_scale`], once every hinge is
/// placed). Such a centre is no placement by the take but the fit following
/// the soft tissue along a direction it barely saw; the caller places the
/// hinges again with these kept hinges. A hinge whose parent is the root, or
/// whose parent's joint is fixed or unplaced, is not judged.
pub(super) fn implausible_balls(
    t: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    balls: &[usize],
) -> Vec<usize> {
    let Some(scale) = prior_scale(t, joints, resolved) else { return Vec::new() };
    balls
        .iter()
        .copied()
        .filter(|&c| {
            let bone = || -> Option<f64> {
                let p = t.segments[c].parent?;
                t.segments[p].parent?;
                let jp = joints[p].as_ref().filter(|j| resolved[p] && j.kind != JointKind::Fixed)?;
                let prior_len = (t.segments[c].prior? - t.segments[p].prior?).length() * scale;
                let len = lstsq::bone_length(jp.in_child, joints[c].as_ref()?.in_parent);
                Some((len / prior_len).ln().abs())
            };
            bone().is_some_and(|r| !(r <= PLAUSIBLE_BONE_LOG))
        })
        .collect()
}

/// A least-squares centre is a plausible placement of a hinge by the take
/// when the bone it ends is within this much (natural log of the ratio) of
/// its scaled prior length: three of the priors' standard deviations
/// ([`PRIOR_SPREAD`]), +43 % / -30 %.
///
/// NOTE: found on the development part at another seed (`accuracy_suite.py
/// --part dev --seed 3`): the salsa's long take, realistic noise, the
/// contract's model: a right wrist whose least-seen direction turned 0.8 deg
/// rms, which the hinge gap test made a ball (the rule's point opened the
/// gap from 5.1 to 6.5 mm) 113 mm along the axis (a forearm of 293 mm, its
/// prior 197), and the left wrist, placed at the mirror's length, 109 mm.
pub const PLAUSIBLE_BONE_LOG: f64 = 3.0 * PRIOR_SPREAD;

/// A hinge axis within 45 degrees of its bone is a twist rather than a
/// flexion axis when the proximal-neighbour distance `d` from the axis is
/// below this fraction of the prior bone length (`d = L sin(angle)`).
pub const ALONG_BONE_RATIO: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// A hinge that [`ALONG_BONE_RATIO`] calls a twist is one only where its
/// child's sensor's foot on the axis lies more than this share of the way
/// from the foot of the perpendicular from the proximal joint to the point
/// at the prior bone length. The sensor sits on its segment beyond the
/// joint: along a twist axis, which runs along the bone, its foot lies near
/// or beyond that point; a flexion axis runs across the bone, and the
/// sensor's foot lies beside the joint, near the foot of the perpendicular.
/// The distance test alone reads a flexion axis through a bone much shorter
/// than its prior as a twist: the CMU skeletons' forearms are 21-26 %
/// shorter than the H-Anim proportions from their upper arms, which puts a
/// flexion wrist's elbow at 0.70-0.78 of the prior length from its axis,
/// at the test's edge; on the held-out style walks with another body
/// (`accuracy_suite.py --part held-out --seed 102 --proportions 0.05`, a
/// right wrist classed a hinge) it went over, and the wrist went to the
/// point at the prior length, 91 mm off at realistic noise and 118 mm at
/// hard, its sensor's foot 0.14-0.22 of the way (now on the elbow's plane,
/// 4.1 and 14.5 mm). The twists of the development part's CMU 60 salsa
/// hands, axes 19-21 degrees from the forearms, lie 0.94-1.15 of the way
/// (long takes, seeds 1-5; `bodycal-rs eval` with `--repeat 3`).
/// Nothing else changed on the development part (seeds 1-4, and 5-10 with
/// other bodies, `--proportions 0.05`; 2-7 at 0.1).
pub const TWIST_SENSOR_SHARE: f64 = 0.5;

/// Hinges whose axis runs along their parent bone (a pronation/supination
/// twist, as the Daz hands turn) and that only the parent's proximal joint
/// can place. The plane rule assumes the bone perpendicular to the axis: it
/// puts the centre at the foot of the perpendicular from the proximal joint,
/// so the bone comes out `d`, the proximal joint's distance from the axis
/// line, long; for an axis at angle `a` to a bone of length `L` that is
/// `d = L sin a`, far too short when the axis runs along the bone (the Daz
/// forearms came out 6 cm of 18.5). Such a hinge (`d < ALONG_BONE_RATIO L`,
/// `L` the template's prior bone length scaled to the subject by the bones
/// placed without this rule, [`prior_scale`]) is placed at the point of its
/// axis `L` from the proximal joint (`|x0 + t a - e| = L`: `t = t_f +- sqrt(L^2 -
/// d^2)` about the foot `t_f`), the root nearer to the child's sensor (the
/// child side of the joint); where the other side's bone was measured
/// ([`mirror_length`]) `L` is that length instead of the prior's. A hinge
/// placed from a hinge this rule moved is put on the plane through its new
/// position. The prior length is bounded by the two sensors
/// ([`BoundedPrior`], widened by the axis's tilt from the bone) where those
/// bounds leave the prior any mass, else taken as it is. Without priors
/// nothing changes. The twist-only hinges the plane
/// rule skipped (axis through the proximal joint) keep their own rule
/// ([`place_twist_only`]): on the CMU jumps the prior length put their
/// wrists 60-80 mm off against about 20 mm for the point nearest to the
/// hand's sensor (development part of the accuracy suite); that prior
/// bounded by the sensors puts their forearms -2.8 to +6.0 mm off at
/// realistic noise, against +9 to +21 mm ([`BoundedPrior`]).
///
/// Returns the joints placed from the data ([`Measured`]): those `resolved`
/// less the ones this rule placed and the hinges placed through them.
pub(super) fn place_along_bone(
    template: &Template,
    joints: &mut [Option<JointCal>],
    resolved: &[bool],
    left: &HingesLeft,
    given: &Given,
) -> Measured {
    let mut without = resolved.to_vec();
    for &c in &left.proximal_only {
        without[c] = false;
    }
    // the subject's scale from the bones this rule does not place; where
    // there are none (the legs' knees fixed, the upper arms ending at elbows
    // placed through the shoulders alone) from those too: without a scale
    // the Daz wrists of the CMU 60 salsa with its knees held straight, axes
    // 20 degrees from the forearms, stayed on their elbows' planes, 173-175
    // mm off
    let Some(scale) = prior_scale(template, joints, &without).or_else(|| prior_scale(template, joints, resolved))
    else {
        return Measured(resolved.to_vec());
    };
    // which hinges the rule moves, before any moves (so that the other
    // side's measured bones are known whatever the order): a hinge moves
    // when its test says twist, or when its proximal joint moved (the test
    // sees only the axis line, which a move along it leaves)
    let mut moved = vec![false; joints.len()];
    for &c in &left.proximal_only {
        let p = template.segments[c].parent.unwrap();
        if let Some(b) = along_bone(template, joints, resolved, scale, c) {
            moved[c] = moved[p] || b.twist;
        }
    }
    let measured = Measured(resolved.iter().zip(&moved).map(|(&r, &m)| r && !m).collect());
    let mut moved = vec![false; joints.len()];
    for c in left.proximal_only.clone() {
        let p = template.segments[c].parent.unwrap();
        let Some(b) = along_bone(template, joints, resolved, scale, c) else { continue };
        if !b.twist {
            if moved[p] {
                let j = joints[c].as_mut().unwrap();
                let (how, rule) = (j.placement.clone(), j.rule);
                shift_along_axis(j, b.t_f, how, rule);
                moved[c] = true;
            }
            continue;
        }
        let mirror = mirror_length(template, joints, &measured, c).filter(|m| m.length > b.d);
        let j = joints[c].as_mut().unwrap();
        // a length measured on the subject first
        if let Some((t, len)) = given.of(template, c).and_then(|len| Some((point_at_length(j, b.e, len)?, len))) {
            let angle = (b.d / len).asin().to_degrees();
            let how = format!(
                "twist-only hinge (axis {angle:.0} deg from the bone): the point of the axis at {MEASURED_LENGTH} \
                 ({:.0} mm) from {}",
                len * 1e3,
                b.name_p
            );
            shift_along_axis(j, t, how, Rule::TwistMeasured);
            j.rule_half95 = Some(measured_half_along(len, b.d));
            moved[c] = true;
            continue;
        }
        // the prior bounded by the sensors where the other side measured no bone
        if mirror.is_none() {
            if let Some(bp) = bounded_prior(j, &b) {
                let sensors = (sensor_name(template, p), sensor_name(template, c));
                let angle = (b.d / bp.length).asin().to_degrees();
                let how = format!("twist-only hinge (axis {angle:.0} deg from the bone): {}", bp.describe(&b, sensors));
                shift_along_axis(j, bp.t, how, Rule::TwistBounded);
                j.rule_half95 = Some(bp.half);
                moved[c] = true;
                continue;
            }
        }
        let len = mirror.as_ref().map_or(b.len, |m| m.length);
        // (the prior's length is at least 0.75 of the test's, so longer than d)
        let Some(t) = point_at_length(j, b.e, len) else { continue };
        let angle = (b.d / len).asin().to_degrees();
        let (how, rule) = match &mirror {
            Some(m) => (
                format!(
                    "twist-only hinge (axis {angle:.0} deg from the bone): the point of the axis at {} from {}",
                    m.describe(),
                    b.name_p
                ),
                Rule::TwistMirror,
            ),
            None => (
                format!(
                    "twist-only hinge (axis {angle:.0} deg from the bone): the point of the axis at the prior bone \
                     length ({:.0} mm) from {}",
                    len * 1e3,
                    b.name_p
                ),
                Rule::TwistPrior,
            ),
        };
        shift_along_axis(j, t, how, rule);
        moved[c] = true;
    }
    measured
}

/// Hinges placed on the plane through their child's distal joint alone
/// (`Rule::PlaneDistal`) whose axis runs along their child's bone: the
/// mirror of [`place_along_bone`]'s test, the distal joint `D`'s distance
/// `d` from the axis line below [`ALONG_BONE_RATIO`] of the child's prior
/// bone length `L` (scaled by the subject's median `scale`). The plane rule
/// puts such a centre at the foot of the perpendicular from `D`, a bone `d`
/// long: in the first second of the CMU 131 walk (120 frames) the left upper
/// arm turned about an axis 27 degrees from its bone, and the plane rule
/// put the shoulder 196-205 mm off with an upper arm of 112 mm (realistic
/// noise, seeds 1-3; its stated radius 94-106 mm). It goes to the point of
/// the axis at `L` from `D` on the side of the child's sensor (which sits
/// between the joint and `D`), stating the prior's spread along the axis,
/// `1.96 PRIOR_SPREAD L^2 / s` with `s = sqrt(L^2 - d^2)` (as a tilted twist
/// axis's, `bootstrap::rule_spread`). Rule `twist_child`. Returns whether a
/// centre moved.
pub(super) fn place_along_child_bone(
    template: &Template,
    joints: &mut [Option<JointCal>],
    resolved: &[bool],
    scale: f64,
) -> bool {
    let t = template;
    let mut moved = false;
    for c in 0..joints.len() {
        let Some(j) = joints[c].as_ref().filter(|j| j.kind == JointKind::Hinge && j.rule == Rule::PlaneDistal) else {
            continue;
        };
        let Some(d) = t.primary_child(c) else { continue };
        let Some(jd) = joints[d].as_ref().filter(|_| resolved[d]) else { continue };
        let (Some(prior_c), Some(prior_d)) = (t.segments[c].prior, t.segments[d].prior) else { continue };
        let len = (prior_d - prior_c).length() * scale;
        let (_, ac) = j.axis.expect("hinge");
        // the distal joint's foot on the axis line and its distance from it
        // (child frame)
        let t_f = ac.dot(jd.in_parent - j.in_child);
        let dist = (jd.in_parent - j.in_child - ac * t_f).length();
        if !(dist < ALONG_BONE_RATIO * len) {
            continue;
        }
        let s = (len * len - dist * dist).sqrt();
        // the child's sensor along the axis from the foot
        let sensor = child_sensor_on_axis(j) - t_f;
        let side = if sensor < 0.0 { -1.0 } else { 1.0 };
        let angle = (dist / len).asin().to_degrees();
        let how = format!(
            "{TWIST_CHILD} (axis {angle:.0} deg from it): the point of the axis at the prior bone length ({:.0} mm) \
             from {}",
            len * 1e3,
            jd.name
        );
        let half = Z95 * PRIOR_SPREAD * len * len / s.max(1e-9);
        let j = joints[c].as_mut().unwrap();
        shift_along_axis(j, t_f + side * s, how, Rule::TwistChild);
        j.rule_half95 = Some(half);
        j.carried_share = 0.0;
        moved = true;
    }
    moved
}

/// The sensor label of segment `s` (empty without a sensor).
fn sensor_name(t: &Template, s: usize) -> String {
    t.segments[s].sensor.clone().unwrap_or_default()
}

/// Spread of a limb bone's length about the template's prior scaled to the
/// subject (relative, 1 standard deviation): the rms of `ln(L / (s L_p))`
/// over the thighs, calves, upper arms and forearms (both sides) of the
/// three skeletons of the development part of the accuracy suite (CMU
/// 131, CMU 01, whose skeleton the style walks share, and the Daz CMU 60
/// salsa), `L_p` the default template's prior length and `s` the median of
/// the skeleton's thigh, calf and upper-arm ratios (as [`prior_scale`]
/// measures the subject): 0.123, the forearms the largest (0.24: the CMU
/// forearms are 23-26 % shorter than the H-Anim proportions say; the Daz
/// one 6 %), the other bones 0.05-0.06.
pub const PRIOR_SPREAD: f64 = 0.12;

/// How a placement string states the 95 % half-width of its rule's error
/// along the hinge axis (for the reader; [`JointCal::rule_half95`] keeps it
/// for the intervals).
const STATED: &str = "95 % within";
/// How a placement string names the bounds of [`BoundedPrior`].
const BOUNDED: &str = "bounded along the axis by the";

/// The centre of a twist-only hinge through its proximal joint (the axis
/// along the parent bone, [`place_twist_only`]) from the prior bone length
/// and the two sensors. The prior length `L` (the template's, scaled to
/// the subject as [`along_bone`] scales it) puts the centre at the axial
/// distance `s_P = sqrt(L^2 - d^2)` beyond the foot of the perpendicular
/// from the proximal joint (`d` its distance from the axis, small here),
/// with the prior's spread [`PRIOR_SPREAD`] `L`: `sigma = PRIOR_SPREAD L^2
/// / s_P` along the axis (`ds = L / s dL`). The take adds where the two
/// sensors sit: a sensor sits on its segment, so along the bone's axis the
/// parent's sensor lies before the joint and the child's beyond it. Their
/// feet on the axis (the points nearest to them: in each sensor's frame
/// the sensor is the origin) bound `s` to `[max(0, s_parent), s_child]` (a
/// bound that contradicts the other or lies behind the proximal joint is
/// dropped), and the centre goes to the mean of the prior truncated to
/// those bounds (the estimate of least expected squared error given the
/// prior and the bounds), the truncated distribution's 95 % half-width its
/// stated error (`analysis::bootstrap::rule_spread`). Where the prior length
/// overshoots the child's sensor (the CMU 01 forearms are 21-26 % shorter
/// than the H-Anim proportions from their upper arms, and end 10-18 mm
/// before their hand sensors' feet) the centre lands before the child's sensor by
/// about `sigma^2 / (s_P - s_child)`, between the prior length and the
/// sensor's foot; where the bounds are far from the prior it is the prior
/// length. The bone runs at `asin(d / L)` to the axis (the Daz hands' twist
/// 19 degrees from the forearm, [`place_along_bone`]): a sensor `r` off the
/// axis, beyond its joint along its segment, has its foot up to `r d / L`
/// before the joint where its offset from the bone points back along the
/// axis, so each bound is moved out by its sensor's `r d / L` and holds
/// whatever the offset's direction. Without that the tilted Daz twists'
/// hand sensors cut their forearms 3-12 mm short (development part of the
/// accuracy suite, CMU 60 salsa, long takes, seed 1), no better than the
/// prior length's 6-16 mm too long; with it they are -1 to +4 mm (left
/// wrists 2.5-4.1 mm off at realistic noise against 8.3-10.0 by the prior
/// length), and the long realistic salsa wrists 2.6-8.5 mm off on average
/// at each of seeds 1-5 against 10.7-11.9. The axes along the bone lose
/// little: the CMU jumps' wrists 0.3-1.3 mm further off on average. The
/// bound takes the child's segment to continue the bone: on the held-out
/// part with another body (seed 102, `--proportions 0.05`) the Daz hand
/// sensors' widened feet lay before the wrists of forearms longer than the
/// prior, -6 to -11 -> -14 to -18 mm.
struct BoundedPrior {
    /// The axial parameter of the centre (as [`point_at_length`]'s).
    t: f64,
    /// The bone length it gives (m, eq. 7: `sqrt(d^2 + s^2)`).
    length: f64,
    /// The prior bone length (m) and the 95 % half-width along the axis.
    prior: f64,
    half: f64,
    /// The bounds from the parent's and the child's sensors, where they
    /// hold (axial distances from the foot, m).
    lo: Option<f64>,
    hi: Option<f64>,
}

impl BoundedPrior {
    /// What the placement string says of it (the half-width also goes into
    /// [`JointCal::rule_half95`]).
    fn describe(&self, b: &AlongBone, (parent, child): (String, String)) -> String {
        let bound = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.0}", x * 1e3));
        format!(
            "the prior bone length ({:.0} mm) {BOUNDED} {parent} and {child} sensors ({} to {} mm): \
             the point of the axis at {:.0} mm from {} ({STATED} {:.1} mm)",
            self.prior * 1e3,
            bound(self.lo),
            bound(self.hi),
            self.length * 1e3,
            b.name_p,
            self.half * 1e3
        )
    }
}

/// [`BoundedPrior`] of hinge `j` from [`along_bone`]'s view of it; `None`
/// when the axis passes farther than the prior length from the proximal
/// joint or the prior says nothing within the bounds.
fn bounded_prior(j: &JointCal, b: &AlongBone) -> Option<BoundedPrior> {
    let (axis_p, axis_c) = j.axis?;
    if !(b.len > b.d) {
        return None;
    }
    let s_prior = (b.len * b.len - b.d * b.d).sqrt();
    // the child's side of the foot: the root nearer to the child's sensor
    let near_child = |t: f64| (j.in_child + axis_c * t).length();
    let u = if near_child(b.t_f + s_prior) <= near_child(b.t_f - s_prior) { 1.0 } else { -1.0 };
    // the sensors' feet on the axis (each sensor the origin of its frame),
    // as distances from the foot towards the child's side
    // (eq. 7's bone direction is the axis tilted by `asin(d / L)`: a
    // sensor `r` off the axis, beyond or before the joint along the bone,
    // has its foot on the axis up to `r sin(tilt)` on the other side)
    let sin_tilt = (b.d / b.len).min(1.0);
    let (t_child, t_parent) = (child_sensor_on_axis(j), -axis_p.dot(j.in_parent));
    let r_child = (j.in_child + axis_c * t_child).length();
    let r_parent = (j.in_parent + axis_p * t_parent).length();
    let s_child = u * (t_child - b.t_f) + r_child * sin_tilt;
    let s_parent = u * (t_parent - b.t_f) - r_parent * sin_tilt;
    let hi = (s_child > 0.0).then_some(s_child);
    let lo = (s_parent > 0.0 && hi.is_none_or(|h| s_parent < h)).then_some(s_parent);
    let sigma = PRIOR_SPREAD * b.len * b.len / s_prior;
    let (s, half) = stats::truncated_normal(s_prior, sigma, lo.unwrap_or(0.0), hi.unwrap_or(f64::INFINITY))?;
    Some(BoundedPrior { t: b.t_f + u * s, length: (b.d * b.d + s * s).sqrt(), prior: b.len, half, lo, hi })
}

/// What [`place_along_bone`] sees of one hinge placed by its proximal
/// neighbour alone.
struct AlongBone {
    /// The proximal joint in the parent's frame, and its name.
    e: Vec3,
    name_p: String,
    /// The prior bone length scaled to the subject (m).
    len: f64,
    /// The foot of the perpendicular from `e` on the axis line (axial
    /// parameter) and the distance `d` from it.
    t_f: f64,
    d: f64,
    /// `d < ALONG_BONE_RATIO L`: the axis runs along the bone.
    twist: bool,
}

/// [`place_along_bone`]'s test of hinge `c` (`scale` the subject's median
/// scale); `None` without priors or a resolved proximal joint.
fn along_bone(
    template: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    scale: f64,
    c: usize,
) -> Option<AlongBone> {
    let p = template.segments[c].parent.unwrap();
    let jp = joints[p].as_ref().filter(|_| resolved[p] && template.segments[p].parent.is_some())?;
    let e = jp.in_child;
    let (len, prior_len) = limb_prior_length(template, joints, resolved, scale, c)?;
    let j = joints[c].as_ref().unwrap();
    // foot of the perpendicular from the proximal joint on the axis line
    let (t_f, d) = foot_on_axis(j, e);
    // a twist's child sensor lies along the axis beyond the joint, a
    // flexion hinge's beside it ([`TWIST_SENSOR_SHARE`])
    let twist = d < ALONG_BONE_RATIO * prior_len * scale
        && point_at_length(j, e, len)
            .is_none_or(|t_len| (child_sensor_on_axis(j) - t_f) / (t_len - t_f) > TWIST_SENSOR_SHARE);
    Some(AlongBone { e, name_p: jp.name.clone(), len, t_f, d, twist })
}

/// The prior length of the bone that ends at joint `c` scaled to the
/// subject, and the template's own (m): by the scale of the limb itself
/// where its proximal bone is measured (the upper arm for a wrist:
/// proportions along a limb vary less between people than between limbs)
/// and agrees with the median scale `scale` within 25 %, else by `scale`;
/// `None` without priors or a resolved proximal joint.
fn limb_prior_length(
    template: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    scale: f64,
    c: usize,
) -> Option<(f64, f64)> {
    let p = template.segments[c].parent?;
    let (prior_c, prior_p) = (template.segments[c].prior?, template.segments[p].prior?);
    let jp = joints[p].as_ref().filter(|_| resolved[p] && template.segments[p].parent.is_some())?;
    let local = template.segments[p].parent.and_then(|pp| {
        let jpp = joints[pp].as_ref().filter(|j| resolved[pp] && j.kind != JointKind::Fixed)?;
        let prior_pp = template.segments[pp].prior?;
        let prior_len = (prior_p - prior_pp).length();
        (jp.kind != JointKind::Fixed && prior_len > 0.05)
            .then(|| lstsq::bone_length(jpp.in_child, jp.in_parent) / prior_len)
    });
    // the test with the robust (median) scale: a limb scale far from it
    // (a clavicle, whose prior is far from the CMU skeletons') would make
    // a flexion hinge look like a twist (the held-out style walks'
    // elbows: 36-41 cm off); the length from the limb's scale only where
    // it agrees with the median within 25 %
    let prior_len = (prior_c - prior_p).length();
    let local = local.filter(|l| (l / scale - 1.0).abs() <= 0.25);
    Some((prior_len * local.unwrap_or(scale), prior_len))
}

/// The axial parameter of hinge `j`'s point at distance `len` from `e`
/// (parent frame), `|x0 + t a - e| = len`: of the two roots `t_f +- sqrt(len^2
/// - d^2)` about the foot `t_f` of the perpendicular from `e`, the one nearer
/// to the child's sensor (the child side of the joint); `None` when the axis
/// passes farther than `len` from `e`.
fn point_at_length(j: &JointCal, e: Vec3, len: f64) -> Option<f64> {
    let (_, axis_c) = j.axis.expect("hinge");
    let (t_f, d) = foot_on_axis(j, e);
    if !(len > d) {
        return None;
    }
    let h = (len * len - d * d).sqrt();
    let near_child = |t: f64| (j.in_child + axis_c * t).length();
    Some(if near_child(t_f + h) <= near_child(t_f - h) { t_f + h } else { t_f - h })
}

/// The joints placed from the data, by segment: the least-squares centres
/// (eq. 6) and the hinges the plane rule placed through such centres;
/// not the joints placed by a prior or by the other side's bone.
pub(super) struct Measured(pub(super) Vec<bool>);

/// The bone lengths measured on the subject (`CalibrateOptions::bone_lengths`),
/// per segment (m): the segment's bone, from its proximal joint to its
/// primary distal joint. They place that distal joint where the take
/// leaves it open along the bone (a twist-only hinge), before the other
/// side's bone and the prior; a bone the take measures keeps the take's
/// length. A fixed joint at a limb's end goes at it on the line to its
/// child's sensor ([`on_the_line`]) or along its grandparent's bone
/// ([`extended_limb`]); one at a limb's near end at it from its child's
/// distal joint ([`anchored_below`]); another fixed joint (a knee held
/// bent) keeps the template's prior.
#[derive(Default)]
pub(super) struct Given(pub(super) Vec<Option<f64>>);

impl Given {
    /// The measured length of the bone that ends at joint `c` (the bone of
    /// `c`'s parent segment, when `c` is its primary child).
    pub(super) fn of(&self, t: &Template, c: usize) -> Option<f64> {
        let p = t.segments[c].parent?;
        (t.primary_child(p) == Some(c)).then(|| self.0.get(p).copied().flatten()).flatten()
    }
}

/// The 95 % half-width (m) of a bone length measured on the subject: a
/// tape's distance between bony landmarks stands for the distance between
/// the joint centres to about a centimetre (functional and palpated centres
/// agree to 1-2 cm: docs/recordings.md), which is what a stated interval of
/// a measured bone says.
pub const MEASURED_HALF95: f64 = 0.01;

/// A measured length that differs from the take's own (eq. 7, a bone both
/// of whose joints the take placed) by more than this (m) is named in a
/// warning; the take's length is kept.
pub const MEASURED_AGREEMENT: f64 = 0.02;

/// [`MEASURED_HALF95`] along a hinge axis whose point at `len` from the
/// proximal joint lies `d` from the axis line: `len / s` times it (`s` the
/// axial distance, as the prior's spread; at most twice).
fn measured_half_along(len: f64, d: f64) -> f64 {
    let s = (len * len - d * d).max(0.0).sqrt();
    MEASURED_HALF95 * (len / s.max(1e-9)).min(2.0)
}

/// The axial parameter (as [`shift_along_axis`] takes it) of the foot of
/// hinge `j`'s child's sensor, the origin of the child's frame, on its axis.
fn child_sensor_on_axis(j: &JointCal) -> f64 {
    let (_, axis_c) = j.axis.expect("hinge");
    -axis_c.dot(j.in_child)
}

/// The foot of the perpendicular from point `e` (parent frame) on hinge
/// `j`'s axis line: its axial parameter (as [`shift_along_axis`] takes it)
/// and `e`'s distance from the line.
fn foot_on_axis(j: &JointCal, e: Vec3) -> (f64, f64) {
    let (axis_p, _) = j.axis.expect("hinge");
    let t_f = axis_p.dot(e - j.in_parent);
    (t_f, (j.in_parent + axis_p * t_f - e).length())
}

/// The segment on the other side of the body from segment `s`: its name
/// with the `l_` and `r_` prefixes swapped, its parent the other side's
/// parent (or the same parent, for a segment off the midline).
pub(super) fn mirror(t: &Template, s: usize) -> Option<usize> {
    let swap = |n: &str| match n.split_at_checked(2) {
        Some(("l_", rest)) => Some(format!("r_{rest}")),
        Some(("r_", rest)) => Some(format!("l_{rest}")),
        _ => None,
    };
    let m = t.segment_index(&swap(&t.segments[s].name)?)?;
    let (p, pm) = (t.segments[s].parent?, t.segments[m].parent?);
    let parent_mirrors = pm == p || swap(&t.segments[p].name).is_some_and(|n| t.segment_index(&n) == Some(pm));
    parent_mirrors.then_some(m)
}

/// Above this relative difference between the two sides' proximal bones
/// (the upper arms for a forearm) the other side's bone is not used for
/// this one: the two limbs do not look alike.
pub const MIRROR_PROXIMAL_LIMIT: f64 = 0.1;

/// How a placement string names a length from [`mirror_length`].
const MIRRORED: &str = "the other side's bone length";

/// A bone length taken from the other side of the body.
pub(super) struct MirrorLength {
    /// The length given to this side's bone (m).
    pub(super) length: f64,
    /// The other side's bone and its measured length (m).
    bone: String,
    measured: f64,
    /// The ratio of this side's proximal bone to the other side's, and
    /// this side's proximal bone.
    ratio: Option<(f64, String)>,
}

impl MirrorLength {
    /// What the placement string says of it.
    pub(super) fn describe(&self) -> String {
        let base = format!("{MIRRORED} ({} measured {:.0} mm", self.bone, self.measured * 1e3);
        match &self.ratio {
            Some((r, own)) => {
                format!("{base}, x {r:.3} the ratio of {own} to its mirror: {:.0} mm)", self.length * 1e3)
            }
            None => format!("{base})"),
        }
    }
}

/// The length of the bone that ends at joint `c` (the bone of `c`'s parent
/// segment, from its proximal joint: the forearm for a wrist) taken from
/// the other side of the body, when the take leaves it open here (a wrist
/// that only twists, or did not move) and measured it there: the mirror
/// bone's two joints placed from the data (`measured`), its length by
/// eq. (7) from their vectors of eq. (6), and this side's proximal joint
/// (the elbow) placed from the data as well. Bodies are left-right
/// symmetric to a few millimetres, far closer than a prior's proportions
/// fit a given subject (they put the CMU jumps' wrists 60-80 mm off) or the
/// point of a twist axis nearest to the sensor. Where both sides' proximal
/// bones (the upper arms for a forearm) are measured, the length is scaled
/// by their ratio, which carries a limb longer on one side (the CMU 131
/// subject's right arm 5 % longer in both bones), and the other side is
/// not used when they differ by more than [`MIRROR_PROXIMAL_LIMIT`].
pub(super) fn mirror_length(
    t: &Template,
    joints: &[Option<JointCal>],
    measured: &Measured,
    c: usize,
) -> Option<MirrorLength> {
    let data = |s: usize| joints[s].as_ref().filter(|j| measured.0[s] && j.kind != JointKind::Fixed);
    let bone = |proximal: &JointCal, distal: &JointCal| lstsq::bone_length(proximal.in_child, distal.in_parent);
    let p = t.segments[c].parent?;
    // the length is measured from this side's proximal joint, which must
    // be placed from the data too: from a joint the take left open the
    // length means little (the right knee of the hard short takes of the
    // jumps, a twist-only hinge placed nearest to its sensor, put the ankle
    // 115 mm off with the left calf's length; development part of the
    // accuracy suite)
    t.segments[p].parent?;
    data(p)?;
    // the other side's parent: its mirror, or itself on the midline (the
    // chest for a sternoclavicular joint)
    let cm = mirror(t, c)?;
    let pm = t.segments[cm].parent.filter(|&pm| pm == p || mirror(t, p) == Some(pm))?;
    let measured_len = bone(data(pm)?, data(cm)?);
    // the proximal bones: this side's `pp` (between its proximal joint and
    // `p`) and the other side's
    let ratio = t.segments[p].parent.and_then(|pp| {
        t.segments[pp].parent?;
        let ppm = t.segments[pm].parent.filter(|&ppm| ppm == pp || mirror(t, pp) == Some(ppm))?;
        let (own, other) = (bone(data(pp)?, data(p)?), bone(data(ppm)?, data(pm)?));
        (own > 0.0 && other > 0.0).then(|| (own / other, t.segments[pp].name.clone()))
    });
    if ratio.as_ref().is_some_and(|(r, _)| (r - 1.0).abs() > MIRROR_PROXIMAL_LIMIT) {
        return None;
    }
    let length = measured_len * ratio.as_ref().map_or(1.0, |(r, _)| *r);
    (length > 0.0).then(|| MirrorLength { length, bone: t.segments[pm].name.clone(), measured: measured_len, ratio })
}

/// Twist-only hinges without a distal neighbour: where the other side's
/// bone was measured ([`mirror_length`]), the point of the axis at that
/// length from the parent's proximal joint, on the child's side; else,
/// from a proximal joint placed from the data, the prior bone length
/// bounded by the two sensors ([`BoundedPrior`]); else the point of the
/// axis nearest to the child's sensor. Returns the joints of that last
/// placement that are among the template's `prior_fit` joints (a hip whose
/// knee is a hinge no neighbour places either): [`place_by_prior`] moves
/// them once the priors are fitted to the subject.
pub(super) fn place_twist_only(
    template: &Template,
    joints: &mut [Option<JointCal>],
    resolved: &mut [bool],
    twist_only: Vec<(usize, NormalEquations)>,
    measured: &Measured,
    given: &Given,
) -> Vec<usize> {
    let scale = prior_scale(template, joints, &measured.0);
    let mut by_prior = Vec::new();
    for (c, _) in twist_only {
        let p = template.segments[c].parent.unwrap();
        // (`mirror_length` checks that the proximal joint was placed from the data)
        let from_mirror = joints[p].as_ref().and_then(|jp| {
            let m = mirror_length(template, joints, measured, c)?;
            let t = point_at_length(joints[c].as_ref().unwrap(), jp.in_child, m.length)?;
            let how = format!("twist-only hinge: the point of the axis at {} from {}", m.describe(), jp.name);
            Some((t, how, None, Rule::TwistMirror))
        });
        // the prior length bounded by the sensors, from a proximal joint
        // placed from the data (`along_bone` asks it of `measured`)
        let from_prior = || {
            let b = along_bone(template, joints, &measured.0, scale?, c)?;
            let bp = bounded_prior(joints[c].as_ref().unwrap(), &b)?;
            let sensors = (sensor_name(template, p), sensor_name(template, c));
            Some((bp.t, format!("twist-only hinge: {}", bp.describe(&b, sensors)), Some(bp.half), Rule::TwistBounded))
        };
        // a length measured on the subject, from a placed proximal joint
        let from_given = joints[p].as_ref().and_then(|jp| {
            let len = given.of(template, c)?;
            let j = joints[c].as_ref().unwrap();
            let t = point_at_length(j, jp.in_child, len)?;
            let how = format!(
                "twist-only hinge: the point of the axis at {MEASURED_LENGTH} ({:.0} mm) from {}",
                len * 1e3,
                jp.name
            );
            Some((t, how, Some(measured_half_along(len, foot_on_axis(j, jp.in_child).1)), Rule::TwistMeasured))
        });
        let from_rule = from_given.or(from_mirror).or_else(from_prior);
        let j = joints[c].as_mut().unwrap();
        let (t, how, half, rule) = from_rule.unwrap_or_else(|| {
            let (_, axis_c) = j.axis.unwrap();
            // the child's sensor is the origin of its frame: l + t h closest to 0
            let child = template.segments[c].sensor.clone().unwrap_or_default();
            let how = format!("twist-only hinge: the point of the axis nearest to the {child} sensor");
            (-axis_c.dot(j.in_child), how, None, Rule::TwistSensor)
        });
        if rule == Rule::TwistSensor && template.segments[c].prior.is_some() && template.prior_fit.contains(&j.name) {
            by_prior.push(c);
        }
        shift_along_axis(j, t, how, rule);
        j.rule_half95 = half;
        resolved[c] = true;
    }
    by_prior
}

/// The hinges of `by_prior` ([`place_twist_only`]: `prior_fit` joints that
/// no neighbouring centre places) moved to the point of their axis nearest
/// to their prior fitted to the subject at the reference frame (`at`, fitted
/// without them). The sensor's foot they had is the skin's side of the
/// segment, which for a hip is the thigh's outside: on the development part
/// of the accuracy suite (the CMU jumps' short hard takes, seeds 1 and
/// 11-22) the 48 hips so placed were 10.8-110 mm off, 50.0 on average; 21.5 by the
/// prior (at most 53). The rule states its
/// half-width ([`JointCal::rule_half95`]): the prior's spread of
/// proportions ([`PRIOR_SPREAD`]) over the distance of the prior from the
/// centroid of the joints the fit was made on (scaled to the subject), at
/// 95 %: a similarity fitted on a few points errs in proportion to the
/// distance from them.
pub(super) fn place_by_prior(
    template: &Template,
    joints: &mut [Option<JointCal>],
    resolved: &[bool],
    by_prior: &[usize],
    at: &AtReference,
) {
    // the template coordinates of the joints the fit was made on
    let sources: Vec<Vec3> = template
        .prior_fit
        .iter()
        .filter_map(|name| template.joint_index(name))
        .filter(|&s| resolved[s] && !by_prior.contains(&s) && joints[s].is_some())
        .filter_map(|s| template.segments[s].prior)
        .collect();
    let centroid = if sources.is_empty() {
        template.root_prior.unwrap_or(Vec3::ZERO)
    } else {
        sources.iter().copied().sum::<Vec3>() / sources.len() as f64
    };
    for &c in by_prior {
        let Some(prior) = template.segments[c].prior else { continue };
        let Some(in_child) = at.prior_in(c, prior) else { continue };
        let j = joints[c].as_mut().expect("placed by the sensor");
        let (_, axis_c) = j.axis.expect("hinge");
        let t = axis_c.dot(in_child - j.in_child);
        let how = format!(
            "hinge: the point of the axis nearest to the prior (the template fitted to the subject on {})",
            if sources.is_empty() { "the root sensor".to_string() } else { format!("{} joints", sources.len()) }
        );
        shift_along_axis(j, t, how, Rule::HingePrior);
        j.rule_half95 = Some(Z95 * PRIOR_SPREAD * at.priors.s * (prior - centroid).length());
    }
}

/// The two-sided 95 % point of a normal distribution.
const Z95: f64 = 1.96;

/// The twist-only hinges placed at a measured bone length ([`Given`]) put
/// again at that length from their proximal joint as the soft-tissue refit
/// and the plane rule left it (the elbow moves along its own axis: about 2
/// mm on the CMU 131 walk with wrists that only twist). The last move: the
/// bone is the measurement. A fixed joint at a measured length
/// ([`on_the_line`]) goes to that length along its line's direction from
/// where its proximal joint is now, its child-side vector the
/// least-squares fit (eq. 6) given it (`fixed` their equations). Returns
/// whether a centre moved.
pub(super) fn replace_measured(
    template: &Template,
    joints: &mut [Option<JointCal>],
    given: &Given,
    fixed: &[(usize, NormalEquations)],
) -> bool {
    let mut moved = false;
    for c in 0..joints.len() {
        let Some(j) = joints[c].as_ref().filter(|j| j.rule.is_measured()) else { continue };
        let fixed_ne = fixed.iter().find(|(f, _)| *f == c).map(|(_, ne)| ne);
        // a fixed joint placed from its child's distal joint
        if let Some(ne) = fixed_ne.filter(|_| j.kind == JointKind::Fixed) {
            if let Some(x) = anchored_again(template, joints, c, ne, given) {
                if x != j.in_parent {
                    let j = joints[c].as_mut().unwrap();
                    j.in_parent = x;
                    j.in_child = (ne.m * x + ne.b_child) / ne.n;
                    moved = true;
                }
                continue;
            }
        }
        let (Some(len), Some(jp)) = (given.of(template, c), joints[j.parent].as_ref()) else { continue };
        if j.kind == JointKind::Fixed {
            let Some(ne) = fixed_ne else { continue };
            let e = jp.in_child;
            let Some(u) = (j.in_parent - e).try_normalize() else { continue };
            let x = e + u * len;
            if x != j.in_parent && ne.n > 0.0 {
                let j = joints[c].as_mut().unwrap();
                j.in_parent = x;
                j.in_child = (ne.m * x + ne.b_child) / ne.n;
                moved = true;
            }
            continue;
        }
        let Some(t) = point_at_length(j, jp.in_child, len) else { continue };
        if t != 0.0 {
            let j = joints[c].as_mut().unwrap();
            let (how, rule) = (j.placement.clone(), j.rule);
            shift_along_axis(j, t, how, rule);
            moved = true;
        }
    }
    moved
}

/// The plane-rule hinges whose neighbours are ball joints put again on the
/// planes through those neighbours as they are now (after the soft-tissue
/// refit moved their centres in the directions the data determine). A
/// hinge with a hinge for a neighbour, or that another hinge's plane went
/// through, keeps its place: each would move along its axis with the
/// other's (a short noisy take's hips classed hinges and placed through
/// its knees, on the development part of the accuracy suite: knees 9 -> 26
/// mm with the knee put again alone, hips 46 -> 75 mm with both in turn).
/// Returns whether a centre moved.
pub(super) fn replace_on_planes(template: &Template, joints: &mut [Option<JointCal>]) -> bool {
    let mut moved = false;
    let ball = |j: &JointCal| j.kind == JointKind::Ball;
    // whether the plane rule of the joint of segment `x` went through the
    // joint of segment `c` (its parent's proximal joint, or its distal one)
    let through = |joints: &[Option<JointCal>], x: usize, c: usize| {
        joints[x].as_ref().and_then(|jx| jx.rule.planes()).is_some_and(|(by_p, by_d)| {
            (by_p && joints[x].as_ref().is_some_and(|jx| jx.parent == c))
                || (by_d && template.primary_child(x) == Some(c))
        })
    };
    for c in 0..joints.len() {
        let Some(j) = joints[c].as_ref() else { continue };
        let Some((by_p, by_d)) = j.rule.planes() else { continue };
        if j.kind != JointKind::Hinge || j.rule_half95.is_some() {
            continue;
        }
        let child = template.primary_child(c);
        if through(joints, j.parent, c) || child.is_some_and(|d| through(joints, d, c)) {
            continue;
        }
        let (axis_p, axis_c) = j.axis.expect("hinge");
        let prox = joints[j.parent].as_ref().filter(|_| by_p);
        let dist = template.primary_child(c).and_then(|d| joints[d].as_ref()).filter(|_| by_d);
        if prox.is_some_and(|n| !ball(n)) || dist.is_some_and(|n| !ball(n)) {
            continue;
        }
        let ts: Vec<f64> = prox
            .map(|jp| axis_p.dot(jp.in_child - j.in_parent))
            .into_iter()
            .chain(dist.map(|jd| axis_c.dot(jd.in_parent - j.in_child)))
            .collect();
        if ts.is_empty() {
            continue;
        }
        let t = ts.iter().sum::<f64>() / ts.len() as f64;
        let j = joints[c].as_mut().unwrap();
        let (how, rule) = (j.placement.clone(), j.rule);
        shift_along_axis(j, t, how, rule);
        moved |= t != 0.0;
    }
    moved
}

/// Hinges the plane rule placed through their proximal neighbour alone
/// whose distal joint a twist rule placed since ([`place_along_bone`],
/// [`place_twist_only`]): moved to the precision-weighted mean of the two
/// planes. `equations`: the hinges' normal equations of eq. (6);
/// `second`: frames in a second (the noise's correlation, as the block
/// bootstrap's blocks); `seconds`: the take's duration (the distal centre's
/// bias is its stated radius's, [`crate::calibrate::bootstrap::centre_gap_factor`]
/// times its gap: on the development part's long takes at seeds 1-6 the
/// salsa's elbows 1.0 mm nearer than with a short take's multiple of 3 on
/// every take, the CMU jumps' 0.07 mm; 3 more of the 576 combinations met
/// their targets, none fewer). Returns whether a centre moved.
pub(super) fn place_through_twist_children(
    template: &Template,
    joints: &mut [Option<JointCal>],
    proximal_only: &[usize],
    equations: &[(usize, NormalEquations)],
    second: f64,
    seconds: f64,
) -> bool {
    let mut moved = false;
    let ne_of = |c: usize| equations.iter().find(|e| e.0 == c).map(|e| e.1);
    let tilt = crate::calibrate::bootstrap::HINGE_TILT_SPREAD;
    for &c in proximal_only {
        let Some(d) = template.primary_child(c) else { continue };
        let p = template.segments[c].parent.unwrap();
        let (Some(jd), Some(jp), Some(j)) = (joints[d].as_ref(), joints[p].as_ref(), joints[c].as_ref()) else {
            continue;
        };
        if !(jd.kind == JointKind::Hinge && jd.rule.is_twist() && j.kind == JointKind::Hinge) {
            continue;
        }
        let (Some(ne_c), Some(ne_d)) = (ne_of(c), ne_of(d)) else { continue };
        let ((axis_p, axis_c), wrist) = (j.axis.expect("hinge"), jd.in_parent);
        // the planes' levers: the neighbours' distances from the axis
        let off = |v: Vec3, a: Vec3| (v - a * v.dot(a)).length();
        let (l_p, l_d) = (off(jp.in_child - j.in_parent, axis_p), off(wrist - j.in_child, axis_c));
        let sp = lstsq::Spectrum::of(&ne_c);
        let ang = sp.angles(ne_c.n);
        let tan_d = if ang[1] > 0.0 { (ang[0] / ang[1]).min(1.0) } else { 1.0 };
        // the distal joint's centre along this axis: eq. (6)'s noise in the
        // directions its own fit determined
        let sd = lstsq::Spectrum::of(&ne_d);
        let u_d = lstsq::join(jd.in_child, jd.in_parent);
        let residual = ne_d.residual(&u_d);
        let s2 = second * residual / (3.0 * ne_d.n.max(1.0));
        let w = lstsq::join(Vec3::ZERO, axis_c);
        let var_centre: f64 =
            (1..6).map(|k| sd.eigenvectors[k].dot(&w).powi(2) / sd.eigenvalues[k].max(1e-300)).sum::<f64>() * s2;
        let var_p = (l_p * tan_d).powi(2) + (tilt * l_p).powi(2);
        // and the soft tissue's shift of it, which shows in its gap
        // (the stated radius's bias at 95 %, `centre_gap_factor` x gap)
        let gap_d = (residual / ne_d.n.max(1.0)).sqrt();
        let least_seen = sd.angles(ne_d.n)[jd.kind.undetermined().min(5)];
        let bias = crate::calibrate::bootstrap::centre_gap_factor(least_seen, seconds) / 1.96 * gap_d;
        // and where its own rule put it along its twist axis, as far as
        // that axis runs along this one (nearly across it for a twist along
        // the forearm: nothing; `bootstrap::twist_rule_half`)
        let twist_d = jd.axis.map_or(0.0, |(ad, _)| ad.dot(axis_c).abs())
            * crate::calibrate::bootstrap::twist_rule_half(jd, Some(j), 0.0)
            / 1.96;
        let var_d = (l_d * tan_d).powi(2) + (tilt * l_d).powi(2) + var_centre + bias * bias + twist_d * twist_d;
        if !(var_p.is_finite() && var_d.is_finite() && var_p + var_d > 0.0) {
            continue;
        }
        // the proximal plane's parameter is 0: the centre is on it
        let t = axis_c.dot(wrist - j.in_child) * var_p / (var_p + var_d);
        let half = Z95 * (var_p * var_d / (var_p + var_d)).sqrt();
        let how = format!(
            "{} and {} (weighted {:.2} : {:.2})",
            j.placement,
            jd.name,
            var_d / (var_p + var_d),
            var_p / (var_p + var_d)
        );
        let j = joints[c].as_mut().unwrap();
        shift_along_axis(j, t, how, Rule::PlaneBoth);
        j.rule_half95 = Some(half);
        // (the half-width holds the wrist's own rule term)
        j.carried_share = 0.0;
        moved = true;
    }
    moved
}

/// A least-seen direction that turned only by the rotation noise shows an
/// rms angle (eq. 6's `a_0`) about this many times the relative rotation's
/// white noise per axis (`FitStats::noise_deg`): 1.9-2.0 at three of the
/// CMU 131 walks' four hinges, which are exact hinges in the BVH (realistic
/// and hard noise), 3.1 at the fourth. [`weigh_with_the_take`] counts the
/// part of `a_0^2` above `(ratio x noise)^2` as motion.
pub const NOISE_ANGLE_RATIO: f64 = 2.0;

/// The soft tissue's share of the take's own centre along a hinge axis: a
/// standard deviation of this fraction of `g / a_0` (the joint's rms gap
/// over the least-seen direction's rms angle, the move along the axis that
/// doubles the squared gap), added to the noise's. Soft tissue that follows
/// the joint's angles moves the least-squares centre along the direction the
/// take barely turned about, and no resampling shows it. Chosen on the
/// development part of the accuracy suite (seed 1; 0, 0.05, 0.1, 0.2
/// tried: 0.1 gave the long takes' lowest medians and worst joints).
pub const AXIS_SOFT_TISSUE: f64 = 0.1;

/// The plane-rule hinges (the rule's point `t = 0` on the axis) moved
/// towards the take's own centre along the axis, by precision: eq. (6)'s
/// sum of squares along the axis direction `w = [a_c; a_p]` alone, the rest
/// of the joint's vectors kept, is least at `t_d = w^T (Q^T d - Q^T Q u) /
/// w^T Q^T Q w` (eq. 5's `Q`, the robust fit's weights) with variance
/// `s^2 / w^T Q^T Q w` (`s^2` the gap's variance per axis times the frames
/// in a second, the noise's correlation, as the block bootstrap's blocks)
/// and [`AXIS_SOFT_TISSUE`]'s bias; both divided by the least-seen
/// direction's share of motion `1 - (NOISE_ANGLE_RATIO noise / a_0)^2`
/// (none: the hinge keeps the rule's point). The rule's variance is its
/// stated term's ([`crate::calibrate::bootstrap::rule_spread`]'s plane
/// term, or the half-width a weighted placement states); the hinge goes to
/// `t = k t_d`, `k = var_rule / (var_rule + var_data)`, and states the
/// combination's half-width (`JointCal::rule_half95`), keeping `1 - k` of
/// the share of its hinge neighbours' terms it carried
/// (`JointCal::carried_share`). On the development
/// part of the accuracy suite at seed 1 (`--json`, the placements' `K`):
/// the style walks' knees 0.01-0.11 of the way on the long takes, the
/// salsa's elbows 0.03-0.26 long and 0.12-0.48 short (their two planes
/// state a wide half-width on a short take), the CMU 131 walks' exact
/// hinges 0.00-0.02. Returns whether a centre moved.
pub(super) fn weigh_with_the_take(
    template: &Template,
    joints: &mut [Option<JointCal>],
    reports: &[Option<JointReport>],
    equations: &[(usize, NormalEquations)],
    second: f64,
) -> bool {
    let mut moved = false;
    for &(c, ne) in equations {
        let Some(j) = joints[c].as_ref() else { continue };
        if j.kind != JointKind::Hinge || j.rule.planes().is_none() || ne.n < 10.0 {
            continue;
        }
        let Some(fit) = reports[c].as_ref().and_then(|r| r.fit.as_ref()) else { continue };
        let (ap, ac) = j.axis.expect("hinge");
        let (u, w) = (lstsq::join(j.in_child, j.in_parent), lstsq::join(ac, ap));
        let a = ne.matrix();
        let waw = (w.transpose() * a * w)[0];
        if !(waw > 0.0) {
            continue;
        }
        let t_data = (w.dot(&ne.rhs()) - (w.transpose() * a * u)[0]) / waw;
        let residual = ne.residual(&(u + w * t_data));
        let s2 = second * residual / (3.0 * ne.n);
        // the least-seen direction's rms angle (|w|^2 = 2) and its share of motion
        let a0 = (waw / ne.n).sqrt();
        let motion = 1.0 - (NOISE_ANGLE_RATIO * fit.noise_deg.to_radians() / a0).powi(2);
        if !(motion > 0.0) {
            continue;
        }
        let gap = (residual / ne.n).sqrt();
        let var_data = (s2 / waw + (AXIS_SOFT_TISSUE * gap / a0).powi(2)) / motion;
        let var_rule = match j.rule_half95 {
            Some(h) => (h / Z95).powi(2),
            None => {
                let prox = joints[j.parent].as_ref().map(|jp| (jp.in_child - j.in_parent).length());
                let dist = template
                    .primary_child(c)
                    .and_then(|d| joints[d].as_ref())
                    .map(|jd| (jd.in_parent - j.in_child).length());
                let tilt = crate::calibrate::bootstrap::axis_tilt(fit);
                (crate::calibrate::bootstrap::plane_rule_spread(j.rule, prox, dist, tilt) / Z95).powi(2)
            }
        };
        if !(var_data.is_finite() && var_rule.is_finite() && var_data + var_rule > 0.0) {
            continue;
        }
        let k = var_rule / (var_rule + var_data);
        let how = format!("{}, moved {:.2} of the way to the take's own centre along the axis", j.placement, k);
        let rule = j.rule;
        let j = joints[c].as_mut().unwrap();
        shift_along_axis(j, k * t_data, how, rule);
        j.rule_half95 = Some(Z95 * (var_rule * var_data / (var_rule + var_data)).sqrt());
        // the rule's point carried its plane neighbours' errors; `1 - k` of
        // them is left in the centre (their terms are the bootstrap's,
        // `rule_spread`)
        j.carried_share *= 1.0 - k;
        moved = true;
    }
    moved
}

/// Below this cosine between the template's rest directions of a fixed
/// joint's two bones the child's bone does not continue its parent's (a
/// foot on its calf), and [`on_the_line`] does not apply.
const LINE_COS: f64 = 0.9;

/// Where [`on_the_line`] puts a fixed joint.
struct OnTheLine {
    /// The centre in the parent's frame.
    x: Vec3,
    /// The placement's words and rule, and the half-width (m) along the line
    /// that the prior bounded by the sensors states.
    how: String,
    rule: Rule,
    half: Option<f64>,
}

/// A fixed joint at the end of a limb (a wrist held still: no rotation of
/// the hand relative to the forearm seen), whose child segment is a leaf
/// continuing its parent's bone in the template's rest pose (a hand, not a
/// foot): the parent's bone runs from its proximal joint `e` (the elbow,
/// placed from the data) towards the child's sensor, which sits on the
/// child beyond the joint. In the parent's frame that sensor is the fixed
/// point `q = Σ R_pᵀ (x_c - x_p) / n` (eq. 1's difference, the parent rows
/// of eq. 6's `Qᵀd` over its weight: `b_parent / n`). The centre goes on the
/// line from `e` to `q` at the bone length measured on the subject, else at
/// the other side's ([`mirror_length`]), else at the prior length (scaled to
/// the subject as [`along_bone`] scales it, [`limb_prior_length`]) bounded
/// by the two sensors as [`BoundedPrior`] bounds a twist-only hinge: the
/// parent's sensor's foot on the line before the joint, the child's sensor
/// (`|q - e|`) beyond it; eq. (7)'s length is the distance along the line.
/// The template's prior centre fitted to the whole body at the reference
/// frame puts a hand where the template's T-pose has it: on the CMU 131
/// walk with both wrists held still the wrists were 136 and 765 mm off
/// (`tests/pipeline.rs`). The line is off by the child's sensor's distance
/// from the bone's line over its distance from `e`, which no take of a
/// joint that never turns can measure: the joint states no radius.
#[allow(clippy::too_many_arguments)]
fn on_the_line(
    template: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    measured: &Measured,
    given: &Given,
    scale: f64,
    c: usize,
    ne: &NormalEquations,
) -> Option<OnTheLine> {
    let t = template;
    let p = t.segments[c].parent?;
    if t.primary_child(p) != Some(c) || t.segments[c].rest.dot(t.segments[p].rest) < LINE_COS {
        return None;
    }
    let jp =
        joints[p].as_ref().filter(|j| resolved[p] && j.kind != JointKind::Fixed && t.segments[p].parent.is_some())?;
    if !(ne.n > 0.0) {
        return None;
    }
    if !t.is_leaf(c) {
        return between_neighbours(t, joints, resolved, scale, c, ne);
    }
    let (e, q) = (jp.in_child, ne.b_parent / ne.n);
    let reach = (q - e).length();
    let u = (q - e).try_normalize()?;
    let line = format!("{FIXED_LINE} {} to the {} sensor", jp.name, t.segments[c].name);
    if let Some(known) = at_known_length(t, joints, measured, given, c, (e, u), &format!("fixed: {line}")) {
        return Some(known);
    }
    let (len, _) = limb_prior_length(t, joints, resolved, scale, c)?;
    // the sensors' feet on the line, as distances from `e`: the parent's
    // (its origin) before the joint, the child's (`q`) beyond it
    let s_parent = -u.dot(e);
    let hi = (reach > 0.0).then_some(reach);
    let lo = (s_parent > 0.0 && s_parent < reach).then_some(s_parent);
    let (s, half) = stats::truncated_normal(len, PRIOR_SPREAD * len, lo.unwrap_or(0.0), hi.unwrap_or(f64::INFINITY))?;
    let bound = |x: Option<f64>| x.map_or("-".to_string(), |x| format!("{:.0}", x * 1e3));
    let how = format!(
        "fixed: {line}, at the prior bone length ({:.0} mm) bounded by where the {} and {} sensors sit along it ({} \
         to {} mm): {:.0} mm ({STATED} {:.1} mm along the line)",
        len * 1e3,
        t.segments[p].name,
        t.segments[c].name,
        bound(lo),
        bound(hi),
        s * 1e3,
        half * 1e3
    );
    Some(OnTheLine { x: e + u * s, how, rule: Rule::FixedLine, half: Some(half) })
}

/// A fixed joint at a limb's end at a known length from `e` in the unit
/// direction `u` (parent frame): the bone that ends at it measured on the
/// subject (`fixed_measured`), else the other side's ([`mirror_length`],
/// `fixed_mirror`); `how` the placement's words before the length. `None`
/// where neither is known.
fn at_known_length(
    t: &Template,
    joints: &[Option<JointCal>],
    measured: &Measured,
    given: &Given,
    c: usize,
    (e, u): (Vec3, Vec3),
    how: &str,
) -> Option<OnTheLine> {
    if let Some(len) = given.of(t, c) {
        let how = format!("{how}, at {MEASURED_LENGTH} ({:.0} mm)", len * 1e3);
        return Some(OnTheLine { x: e + u * len, how, rule: Rule::FixedMeasured, half: None });
    }
    let m = mirror_length(t, joints, measured, c)?;
    let how = format!("{how}, at {}", m.describe());
    Some(OnTheLine { x: e + u * m.length, how, rule: Rule::FixedMirror, half: None })
}

/// A point `x` of a fixed joint's child frame in its parent's frame: the
/// child's sensor `b_parent / n` (eq. 1's difference) plus `x` through the
/// constant relative rotation `Mᵀ / n`.
fn child_point_in_parent(ne: &NormalEquations, x: Vec3) -> Vec3 {
    ne.b_parent / ne.n + ne.m.transpose() * x / ne.n
}

/// A limb whose two sensors both sit closer than this (m) to the line
/// between its end joints is straight for [`between_neighbours`]: a sensor
/// is strapped 2-6 cm off its bone (the simulation's 3-6 cm), and a bent
/// limb's sensors sit off that line by their bone's bend besides (a knee
/// bent 90 degrees: about 14 cm at the middle of the thigh).
const STRAIGHT_OFFSET: f64 = 0.08;

/// A fixed joint in the middle of a straight limb (a knee held straight
/// while the ankle moves; [`on_the_line`]'s conditions, its child not a
/// leaf) whose child's distal joint `D` the data placed: in the parent's
/// frame `D` is the fixed point `b_parent / n + (Mᵀ / n) D_c` (eq. 1's
/// difference and the relative rotation, `D_c` its vector in the child's
/// frame), and the joint goes on the segment from the proximal joint `E`
/// to `D` in the proportion of the two prior bone lengths (scaled as
/// [`limb_prior_length`] scales them). The limb is straight when both its
/// sensors sit within [`STRAIGHT_OFFSET`] of the line `E D`; a bent one
/// (its sensors off that line by the bend) keeps the template's prior,
/// which does not depend on the joint's angle: at the prior lengths, 12 %
/// off a subject's, the circle of the two spheres put the bent elbows of the
/// CMU 131 walk 93-106 mm off (a local build, not kept), the prior 25-35 mm. Rule `fixed_between`; no
/// radius, as every fixed joint.
fn between_neighbours(
    t: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    scale: f64,
    c: usize,
    ne: &NormalEquations,
) -> Option<OnTheLine> {
    let p = t.segments[c].parent?;
    let d = t.primary_child(c)?;
    let jd = joints[d].as_ref().filter(|j| resolved[d] && j.kind != JointKind::Fixed)?;
    let jp = joints[p].as_ref()?;
    let (len_p, prior_p) = limb_prior_length(t, joints, resolved, scale, c)?;
    let prior_c = (t.segments[d].prior? - t.segments[c].prior?).length();
    let len_c = prior_c * len_p / prior_p.max(1e-9);
    let e = jp.in_child;
    let x_d = child_point_in_parent(ne, jd.in_parent);
    let reach = (x_d - e).length();
    let u = (x_d - e).try_normalize()?;
    // the sensors (the parent's the origin of its frame, the child's
    // `b_parent / n`) off the line `E D`: by their mountings on a straight
    // limb, towards the bend on a bent one
    let off = |x: Vec3| (x - e) - u * (x - e).dot(u);
    let (off_p, off_c) = (off(Vec3::ZERO), off(ne.b_parent / ne.n));
    if off_p.length().max(off_c.length()) >= STRAIGHT_OFFSET {
        return None;
    }
    // the bones in their priors' proportion (the priors' own lengths are
    // 12 % off a subject's, more than a straight limb's shortfall)
    let k = e + u * (reach * len_p / (len_p + len_c));
    let how = format!(
        "fixed: between {} and {} on a straight limb (its two sensors within {:.0} mm of the line), in the \
         proportion of the prior bone lengths ({:.0} and {:.0} mm): {:.0} and {:.0} mm",
        jp.name,
        jd.name,
        STRAIGHT_OFFSET * 1e3,
        len_p * 1e3,
        len_c * 1e3,
        (k - e).length() * 1e3,
        (x_d - k).length() * 1e3
    );
    Some(OnTheLine { x: k, how, rule: Rule::FixedBetween, half: None })
}

/// Of a hinge's frames ordered by its angle, the share at each end left out
/// of [`extended_limb`]'s ends (the noise's extremes).
const EXTREME_SHARE: f64 = 0.005;

/// A fixed joint at the far end of a limb that is straight at rest (an
/// ankle held still, its calf continuing the thigh in the template) whose
/// parent's proximal joint `E` is a hinge placed from the data (the knee)
/// and whose grandparent's proximal joint `G` is placed too (the hip). The
/// template's prior centre fitted to the whole body at the reference frame
/// assumes the calf is where the T-pose has it there, and a walk's knee is
/// bent at most frames: on the CMU 131 walk with the ankles held still the
/// ankles were 293-297 mm off. Here the limb is taken straight at the
/// take's most extended frame: the hinge's angle about its axis is measured
/// in every frame from the thigh's direction `G E` carried into the calf's
/// frame by the relative rotation (eq. 1's `R_pᵀ R_g`), the two ends of its
/// range are taken ([`EXTREME_SHARE`] of the frames left out at each), and
/// of the two the end at which the child's sensor (eq. 6's `b_parent / n`
/// in the calf's frame) lies farther from `G` is the extension. The centre
/// goes from `E` along the thigh's direction at that frame, at the bone
/// length measured on the subject, else the other side's
/// ([`mirror_length`]), else the prior's ([`limb_prior_length`]). It is off
/// by the limb's bend at its most extended frame (a knee in gait: a few
/// degrees); no radius, as every fixed joint. Rule `fixed_extended`.
#[allow(clippy::too_many_arguments)]
fn extended_limb(
    t: &Template,
    take: &Take,
    sensor: &[Option<usize>],
    joints: &[Option<JointCal>],
    resolved: &[bool],
    measured: &Measured,
    given: &Given,
    scale: f64,
    c: usize,
    ne: &NormalEquations,
) -> Option<OnTheLine> {
    let p = t.segments[c].parent?;
    let g = t.segments[p].parent?;
    if t.primary_child(p) != Some(c) || t.primary_child(g) != Some(p) {
        return None;
    }
    if t.segments[p].rest.dot(t.segments[g].rest) < LINE_COS || !(ne.n > 0.0) {
        return None;
    }
    let ok = |s: usize| joints[s].as_ref().filter(|j| resolved[s] && j.kind != JointKind::Fixed);
    let (je, jg) = (ok(p)?, ok(g)?);
    t.segments[g].parent?;
    let (_, axis) = je.axis.filter(|_| je.kind == JointKind::Hinge)?;
    let (sg, sp) = (sensor[g]?, sensor[p]?);
    // the thigh's direction in its own frame, and the child's sensor in the
    // calf's frame
    let u_g = (je.in_parent - jg.in_child).try_normalize()?;
    let q = ne.b_parent / ne.n;
    let frames: Vec<usize> = (0..take.frames).filter(|&k| take.is_valid(k, sg) && take.is_valid(k, sp)).collect();
    let dirs: Vec<Vec3> =
        frames.iter().map(|&k| take.rotation(k, sp).transpose() * (take.rotation(k, sg) * u_g)).collect();
    // the angle about the hinge's axis (calf frame) from the directions'
    // mean projected on the plane across it
    let flat = |d: Vec3| d - axis * d.dot(axis);
    let w0 = flat(dirs.iter().copied().sum::<Vec3>()).try_normalize()?;
    let w1 = axis.cross(w0);
    let mut order: Vec<(f64, usize)> =
        dirs.iter().enumerate().map(|(i, &d)| (flat(d).dot(w1).atan2(flat(d).dot(w0)), i)).collect();
    if order.len() < 2 {
        return None;
    }
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let cut = ((order.len() as f64 * EXTREME_SHARE) as usize).min(order.len() - 1);
    let ends = [order[cut], order[order.len() - 1 - cut]];
    // the child's sensor from `G` at each end (thigh frame): farther with
    // the limb extended
    let reach = |i: usize| {
        let k = frames[i];
        let rel = take.rotation(k, sg).transpose() * take.rotation(k, sp);
        (je.in_parent + rel * (q - je.in_child) - jg.in_child).length()
    };
    let i = if reach(ends[0].1) >= reach(ends[1].1) { ends[0].1 } else { ends[1].1 };
    let (d, e) = (dirs[i], je.in_child);
    let how_base = format!(
        "{FIXED_ALONG} {}'s bone from {} as it was at {}'s most extended frame (frame {} of a {:.0}-degree range)",
        t.segments[g].name,
        je.name,
        je.name,
        frames[i],
        (ends[1].0 - ends[0].0).to_degrees()
    );
    if let Some(known) = at_known_length(t, joints, measured, given, c, (e, d), &how_base) {
        return Some(known);
    }
    let (len, _) = limb_prior_length(t, joints, resolved, scale, c)?;
    let how = format!("{how_base}, at the prior bone length ({:.0} mm)", len * 1e3);
    Some(OnTheLine { x: e + d * len, how, rule: Rule::FixedExtended, half: None })
}

/// Whether segment `s` is rigid with the trunk: the root or a segment at
/// the bottom of an unsensored chain (the pelvis, the chest), or joined to
/// one through fixed joints alone (a clavicle whose sternoclavicular joint
/// did not move). The template's prior fitted to the whole body at the
/// reference frame (the frame nearest the T-pose, the trunk upright) holds
/// in such a segment's frame whatever the limbs did there.
fn rigid_with_trunk(t: &Template, joints: &[Option<JointCal>], mut s: usize) -> bool {
    loop {
        let Some(p) = t.segments[s].parent else { return true };
        if t.segments[p].chain.is_some() {
            return true;
        }
        if !joints[s].as_ref().is_some_and(|j| j.kind == JointKind::Fixed) {
            return false;
        }
        s = p;
    }
}

/// A fixed joint at the near end of a limb (a hip held still while the knee
/// moves, as in a seated knee extension; a shoulder held still in an elbow
/// curl, its clavicle still too) whose parent is rigid with the trunk
/// ([`rigid_with_trunk`]) and whose child's distal joint `D` (the knee) the
/// data placed: the template's prior centre `X` fitted to the subject
/// (`x_prior`, parent frame) is right in the parent's frame whatever the
/// pose, but the fit's translation comes from the trunk and its scale from
/// the median bone, so the centre is off by the trunk's proportions, along
/// the limb (on the CMU 131 walk with the hips held still: 57 and 64 mm off,
/// the thighs 55 and 41 mm short). It goes from `D` in the prior's
/// direction at the prior bone length, scaled by the limb's next bone where
/// that agrees with the median scale `scale` within 25 % (as
/// [`limb_prior_length`]). `D` is carried into the parent's frame through
/// the constant relative rotation (eq. 1's difference, as in
/// [`between_neighbours`]). Rule `fixed_anchored`; no radius.
#[allow(clippy::too_many_arguments)]
fn anchored_below(
    t: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    given: &Given,
    scale: f64,
    c: usize,
    ne: &NormalEquations,
    x_prior: Vec3,
) -> Option<OnTheLine> {
    let p = t.segments[c].parent?;
    let d = t.primary_child(c)?;
    if !rigid_with_trunk(t, joints, p) || !(ne.n > 0.0) {
        return None;
    }
    let jd = joints[d].as_ref().filter(|j| resolved[d] && j.kind != JointKind::Fixed)?;
    let (prior_c, prior_d) = (t.segments[c].prior?, t.segments[d].prior?);
    let prior_len = (prior_d - prior_c).length();
    // the next bone's scale (the calf's for a thigh)
    let next = t.primary_child(d).and_then(|dd| {
        let jdd = joints[dd].as_ref().filter(|j| resolved[dd] && j.kind != JointKind::Fixed)?;
        let next_prior = (t.segments[dd].prior? - prior_d).length();
        (next_prior > 0.05).then(|| lstsq::bone_length(jd.in_child, jdd.in_parent) / next_prior)
    });
    let limb = next.filter(|l| (l / scale - 1.0).abs() <= 0.25).unwrap_or(scale);
    let x_d = child_point_in_parent(ne, jd.in_parent);
    let u = (x_prior - x_d).try_normalize()?;
    let (len, at, rule) = match given.of(t, d) {
        Some(len) => (len, format!("{MEASURED_LENGTH} ({:.0} mm", len * 1e3), Rule::FixedMeasured),
        None => {
            (prior_len * limb, format!("the prior bone length ({:.0} mm", prior_len * limb * 1e3), Rule::FixedAnchored)
        }
    };
    let how = format!(
        "{FIXED_ANCHORED} {} in the direction of the prior centre fitted to the subject, at {at}; the prior centre \
         was {:.0} mm from it)",
        jd.name,
        (x_prior - x_d).length() * 1e3
    );
    Some(OnTheLine { x: x_d + u * len, how, rule, half: None })
}

/// Where [`anchored_below`] put fixed joint `c` at the measured length
/// `len` again, from its child's distal joint as that is now (after the
/// soft-tissue refit), in the same direction; `None` if `c` was not placed
/// so.
fn anchored_again(
    t: &Template,
    joints: &[Option<JointCal>],
    c: usize,
    ne: &NormalEquations,
    given: &Given,
) -> Option<Vec3> {
    let j = joints[c].as_ref().filter(|j| j.placement.starts_with(FIXED_ANCHORED))?;
    let d = t.primary_child(c)?;
    let (len, jd) = (given.of(t, d)?, joints[d].as_ref()?);
    (ne.n > 0.0).then_some(())?;
    let x_d = child_point_in_parent(ne, jd.in_parent);
    Some(x_d + (j.in_parent - x_d).try_normalize()? * len)
}

/// Fixed joints (no relative rotation seen). At a limb's end, on the line
/// from the parent's proximal joint to the child's sensor ([`on_the_line`]),
/// between its neighbours in a straight limb ([`between_neighbours`]), or
/// along the grandparent's bone at the take's most extended frame
/// ([`extended_limb`]); at a limb's near end whose parent is rigid with the
/// trunk, from the child's distal joint in the prior's direction
/// ([`anchored_below`]); elsewhere (a knee held bent) the template's prior
/// centre fitted to the subject at the reference frame gives the
/// parent-side vector, moved to the other side's bone length where that
/// was measured. The child-side one is the least-squares fit (eq. 6) given
/// it.
#[allow(clippy::too_many_arguments)]
pub(super) fn place_fixed(
    template: &Template,
    (take, sensor): (&Take, &[Option<usize>]),
    joints: &mut [Option<JointCal>],
    resolved: &mut [bool],
    fixed: Vec<(usize, NormalEquations)>,
    at_k0: &AtReference,
    measured: &Measured,
    given: &Given,
    scale: f64,
    warnings: &mut Vec<Warning>,
) {
    for (c, ne) in fixed {
        let name = template.segments[c].joint.clone();
        let p = template.segments[c].parent.unwrap();
        let line = on_the_line(template, joints, resolved, measured, given, scale, c, &ne)
            .or_else(|| extended_limb(template, take, sensor, joints, resolved, measured, given, scale, c, &ne));
        let (c_parent, how, rule, half) = if let Some(l) = line {
            (l.x, l.how, l.rule, l.half)
        } else {
            let Some(prior) = template.segments[c].prior else {
                let w = format!("{name}: fixed joint without a prior; left at the least-squares minimum-norm point");
                warnings.push(Warning::new(WarningKind::Placement, w).joint(&name));
                continue;
            };
            let Some(c_parent) = at_k0.prior_in(p, prior) else {
                let w =
                    format!("{name}: the reference frame lacks a sensor; fixed joint left at the minimum-norm point");
                warnings.push(Warning::new(WarningKind::Placement, w).joint(&name));
                continue;
            };
            if let Some(a) = anchored_below(template, joints, resolved, given, scale, c, &ne, c_parent) {
                (a.x, a.how, a.rule, a.half)
            } else {
                // where the other side's bone was measured: the prior centre's
                // direction from the parent's proximal joint, at that length
                let from_mirror = joints[p].as_ref().and_then(|jp| {
                    let m = mirror_length(template, joints, measured, c)?;
                    let dir = (c_parent - jp.in_child).try_normalize()?;
                    Some((jp.in_child + dir * m.length, format!("{} from {}", m.describe(), jp.name)))
                });
                match from_mirror {
                    Some((x, how)) => (
                        x,
                        format!("fixed: prior centre fitted to the subject, moved to {how}"),
                        Rule::FixedMirror,
                        None,
                    ),
                    None => (c_parent, "fixed: prior centre fitted to the subject".to_string(), Rule::FixedPrior, None),
                }
            }
        };
        let l_child = (ne.m * c_parent + ne.b_child) / ne.n;
        let j = joints[c].as_mut().unwrap();
        j.in_parent = c_parent;
        j.in_child = l_child;
        j.placement = how;
        j.rule = rule;
        j.rule_half95 = half;
        resolved[c] = true;
    }
}

/// The unsensored chains: their end joints at the priors fitted to the
/// subject, their bones equal and together as long as the longest distance
/// between the ends seen in the take (so the chain closes in every frame);
/// returns each chain's bone length.
pub(super) fn place_chains(
    take: &Take,
    template: &Template,
    sensor: &[Option<usize>],
    placed: &mut Placed<'_>,
    at_k0: &AtReference,
    warnings: &mut Vec<Warning>,
) -> Result<Vec<f64>> {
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
        let (Some(a), Some(b)) = (at_k0.prior_in(ch.top, pa), at_k0.prior_in(ch.bottom, pb)) else {
            let k0 = at_k0.frame;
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
            placed.joints[s] = Some(JointCal {
                rule_half95: None,
                carried_share: 1.0,
                name: template.segments[s].joint.clone(),
                parent,
                child: s,
                kind: JointKind::Ball,
                placement: if k == 0 || s == ch.bottom {
                    "chain end: prior centre fitted to the subject".into()
                } else {
                    "chain: equal bones".into()
                },
                rule: Rule::Chain,
                in_parent,
                in_child,
                axis: None,
            });
            placed.reports[s] = Some(JointReport::default());
            placed.resolved[s] = true;
            parent = s;
        }
    }
    Ok(chain_bone_lengths)
}

/// The root of a partial skeleton. A root with fewer than two fitted child
/// joints (the scapula above the shoulder, the upper arm of an arm rig)
/// would sit on its only child joint, a bone of length 0. Its proximal joint
/// goes to the template's root prior: fitted to the subject like a fixed
/// joint's centre when the priors are anchored on three or more fitted
/// joints (rotation by Kabsch); otherwise on the line from the child joint
/// through the root sensor (a sensor sits on its bone, between its joints),
/// at the priors' distance scaled to the subject. That line is only as good
/// as the sensor's place: on the racing arm the cluster sits 24 degrees off
/// the humerus, so the shoulder lands 13 cm from the functional one, with
/// the bone length within 2 cm (docs/recordings.md).
pub(super) fn place_partial_root(
    template: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    segs: &mut [SegmentCal],
    at_k0: &AtReference,
    prior_scale: f64,
) {
    let fitted_children = fitted_root_children(template, joints);
    let (&[c], Some(root_prior)) = (fitted_children.as_slice(), template.root_prior) else { return };
    let anchors = template
        .prior_fit
        .iter()
        .filter_map(|n| template.joint_index(n))
        .filter(|&s| resolved[s] && joints[s].is_some() && template.segments[s].prior.is_some())
        .count();
    let x_c = joints[c].as_ref().map(|j| j.in_parent).unwrap_or(Vec3::ZERO);
    let placed = if anchors >= 3 {
        at_k0.prior_in(0, root_prior)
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
pub(super) fn chain_fold_warning(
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
pub(super) fn advice(t: &Template, j: &JointCal, r: &JointReport) -> Option<String> {
    let fit = r.fit.as_ref()?;
    let (p, c) = (&t.segments[j.parent].name, &t.segments[j.child].name);
    // a centre placed by the other side's bone ([`mirror_length`]), in the
    // placement's words
    let mirrored = matches!(j.rule, Rule::TwistMirror | Rule::FixedMirror)
        .then(|| j.placement.find(MIRRORED).map_or("the other side's bone length", |i| &j.placement[i..]));
    match j.kind {
        JointKind::Fixed => {
            // where it went: on the line to the child's sensor, or the prior
            let line = j.placement.find(FIXED_LINE).map(|i| &j.placement[i..]);
            let line = line.map(|l| l.split(", at ").next().unwrap_or(l));
            let how = match (j.rule, line) {
                (Rule::FixedMeasured, Some(l)) => format!("{l}, at the {p} length measured on the subject"),
                (Rule::FixedLine, Some(l)) => format!(
                    "{l}, at the prior {p} length scaled to the subject, bounded by where the two sensors sit along it"
                ),
                (Rule::FixedMirror, Some(l)) => format!("{l}, at {}", mirrored.unwrap_or_default()),
                (Rule::FixedBetween | Rule::FixedExtended | Rule::FixedAnchored, _) => {
                    j.placement.trim_start_matches("fixed: ").to_string()
                }
                // along the thigh at the knee's most extended frame, or from
                // the child's distal joint, at a measured or mirrored length
                (Rule::FixedMeasured | Rule::FixedMirror, None)
                    if j.placement.starts_with(FIXED_ALONG) || j.placement.starts_with(FIXED_ANCHORED) =>
                {
                    j.placement.trim_start_matches("fixed: ").to_string()
                }
                _ => format!("by the template's prior{}", mirrored.map_or(String::new(), |m| format!(", at {m}"))),
            };
            Some(format!(
                "{}: no rotation of {c} relative to {p} seen (range {:.1} deg): the centre was placed {how}; if this \
                 joint moves, move {c} relative to {p} in the range-of-motion take",
                j.name, fit.rom_deg
            ))
        }
        JointKind::Hinge if j.rule == Rule::TwistMeasured => Some(format!(
            "{}: {c} only turned about an axis along the {p} bone: the centre along that axis was placed at the {p} \
             length measured on the subject; flex and bend {c} to determine it from the take",
            j.name
        )),
        JointKind::Hinge if j.rule == Rule::TwistMirror => Some(format!(
            "{}: {c} only turned about an axis along the {p} bone: the centre along that axis was placed at {}; flex and \
             bend {c} to determine it",
            j.name,
            mirrored.unwrap()
        )),
        JointKind::Hinge if matches!(j.rule, Rule::TwistPrior | Rule::TwistBounded) => Some(format!(
            "{}: {c} only turned about an axis along the {p} bone: the centre along that axis was placed at the prior \
             {p} length scaled to the subject{}; flex and bend {c} to determine it",
            j.name,
            if j.rule == Rule::TwistBounded { ", bounded by where the two sensors sit along the axis" } else { "" }
        )),
        JointKind::Hinge if j.rule == Rule::TwistSensor => Some(format!(
            "{}: {c} only twisted about the {p} axis: the centre along that axis was placed nearest to the {c} sensor; \
             flex and bend {c} to determine it",
            j.name
        )),
        JointKind::Hinge if j.rule == Rule::TwistChild => Some(format!(
            "{}: {c} turned relative to {p} about one axis only, along its own bone: the centre along that axis was \
             placed at the prior {c} length from {c}'s distal joint; swing {c} about its other axes (circles) in the \
             range-of-motion take to determine it",
            j.name
        )),
        JointKind::Hinge if j.rule == Rule::HingePrior => Some(format!(
            "{}: {c} turned about one axis only and no neighbouring centre was placed to put it along that axis: the \
             centre along it was placed at the template's prior fitted to the subject; move {c} about its other axes \
             (circles) in the range-of-motion take to determine it",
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

/// The axial parameter `t` (shift along the hinge axis) that puts the centre
/// on the plane through the neighbouring joint centres; `None` while no
/// neighbour is resolved. The parent's proximal joint is not a neighbour
/// when the axis passes it closer than [`THROUGH_JOINT_RATIO`] of the
/// bone's length (a twist-only hinge, [`place_twist_only`]): the bone's
/// prior length scaled by `scale` (the subject's, [`prior_scale`]), else the
/// distance to the point of the axis eq. (6) left the centre at.
pub(super) fn place_hinge(
    t: &Template,
    joints: &[Option<JointCal>],
    resolved: &[bool],
    c: usize,
    scale: Option<f64>,
) -> Option<(f64, String, Rule)> {
    let j = joints[c].as_ref()?;
    let (axis_p, axis_c) = j.axis?;
    let p = j.parent;
    let mut ts = Vec::new();
    let mut names = Vec::new();
    // parent's proximal joint, in the parent's frame
    if let Some(jp) = joints[p].as_ref().filter(|_| resolved[p] && t.segments[p].parent.is_some()) {
        let rel = jp.in_child - j.in_parent;
        let dist_to_axis = (rel - axis_p * rel.dot(axis_p)).length();
        // twist-only: the axis runs along the parent bone through its joint.
        // The bone is measured by its prior where there is one (as
        // `along_bone` measures it): the distance to eq. (6)'s point depends
        // on where along the axis that point fell (the minimum norm between
        // the two sensors, short of the joint), which turns one axis's angle
        // into another. No take of the accuracy suite changed (development
        // part, seeds 1-5, and the held-out part at seed 1, where the delfem2
        // walk's left wrist at hard noise, an axis fitted 13 deg off a CMU
        // forearm, stays a flexion hinge by either measure)
        let prior = || Some((t.segments[c].prior? - t.segments[p].prior?).length() * scale?);
        let bone = prior().filter(|l| *l > 0.0).unwrap_or(rel.length());
        if dist_to_axis > THROUGH_JOINT_RATIO * bone {
            ts.push(axis_p.dot(rel));
            names.push(jp.name.clone());
        }
    }
    // child's primary distal joint, in the child's frame
    let mut distal = false;
    if let Some(d) = t.primary_child(c) {
        if let Some(jd) = joints[d].as_ref().filter(|_| resolved[d]) {
            ts.push(axis_c.dot(jd.in_parent - j.in_child));
            names.push(jd.name.clone());
            distal = true;
        }
    }
    if ts.is_empty() {
        return None;
    }
    let tm = ts.iter().sum::<f64>() / ts.len() as f64;
    let rule = match (ts.len(), distal) {
        (2, _) => Rule::PlaneBoth,
        (_, true) => Rule::PlaneDistal,
        _ => Rule::PlaneProximal,
    };
    Some((tm, format!("hinge: axis meets the plane through {}", names.join(" and ")), rule))
}

/// A hinge axis passes through its parent's proximal joint when it passes
/// it closer than this fraction of the bone's length (14.5 degrees from the
/// bone; [`place_hinge`]).
pub const THROUGH_JOINT_RATIO: f64 = 0.25;

pub(super) fn shift_along_axis(j: &mut JointCal, t: f64, how: String, rule: Rule) {
    let (ap, ac) = j.axis.expect("hinge");
    j.in_parent += ap * t;
    j.in_child += ac * t;
    j.placement = how;
    j.rule = rule;
}

/// Median ratio of fitted bone lengths to the template's prior lengths.
pub(super) fn prior_scale(t: &Template, joints: &[Option<JointCal>], resolved: &[bool]) -> Option<f64> {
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
pub(super) fn fitted_root_children(t: &Template, joints: &[Option<JointCal>]) -> Vec<usize> {
    t.segments[0]
        .children
        .iter()
        .copied()
        .filter(|&c| t.segments[c].chain.is_none())
        .filter(|&c| t.segments[c].sensor.is_some() && t.segments[0].sensor.is_some())
        .filter(|&c| joints[c].as_ref().is_some_and(|j| j.kind != JointKind::Fixed))
        .collect()
}

/// The template's priors fitted to the subject at the reference frame:
/// rotation and translation by least squares on the `prior_fit` joints
/// (Kabsch), scale from the fitted bone lengths; with fewer than three
/// such joints the heading frame gives the rotation.
#[allow(clippy::too_many_arguments)]
pub(super) fn fit_priors(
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

#[cfg(test)]
mod tests {
    use super::*;

    /// No frames: the placement by geometry alone (no gap test).
    fn ne() -> NormalEquations {
        NormalEquations::ZERO
    }

    fn joint(t: &Template, c: usize, in_parent: Vec3, in_child: Vec3, axis: Option<(Vec3, Vec3)>) -> JointCal {
        JointCal {
            rule_half95: None,
            carried_share: 1.0,
            name: t.segments[c].joint.clone(),
            parent: t.segments[c].parent.unwrap(),
            child: c,
            kind: if axis.is_some() { JointKind::Hinge } else { JointKind::Ball },
            placement: String::new(),
            rule: Rule::Data,
            in_parent,
            in_child,
            axis,
        }
    }

    /// The left leg of the default template: a ball hip, hinge knee and
    /// ankle, each hinge free to slide along its axis.
    fn leg() -> (Template, [usize; 3], Vec<Option<JointCal>>, Vec<bool>) {
        let t = Template::default_template();
        let [hip, knee, ankle] = ["l_hip", "l_knee", "l_ankle"].map(|n| t.joint_index(n).unwrap());
        let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
        // the hip's child-side vector: the hip in the thigh's frame
        joints[hip] = Some(joint(&t, hip, Vec3::new(0.1, -0.05, 0.0), Vec3::new(0.03, 0.2, 0.01), None));
        let x = (Vec3::X, Vec3::new(0.0, 0.6, 0.8));
        joints[knee] = Some(joint(&t, knee, Vec3::new(0.2, -0.2, 0.0), Vec3::new(-0.1, 0.2, 0.05), Some(x)));
        joints[ankle] = Some(joint(&t, ankle, Vec3::new(0.05, -0.2, 0.0), Vec3::new(0.1, 0.05, 0.0), Some(x)));
        let mut resolved = vec![false; t.segments.len()];
        resolved[hip] = true;
        (t, [hip, knee, ankle], joints, resolved)
    }

    #[test]
    fn plane_hinges_are_put_again_midway_between_their_neighbours_planes() {
        let (t, [hip, knee, ankle], mut joints, _) = leg();
        let planes = |joints: &[Option<JointCal>]| {
            let (k, h, a) =
                (joints[knee].as_ref().unwrap(), joints[hip].as_ref().unwrap(), joints[ankle].as_ref().unwrap());
            let (ap, ac) = k.axis.unwrap();
            (ap.dot(h.in_child - k.in_parent), ac.dot(a.in_parent - k.in_child))
        };
        // with a hinge for a neighbour (the leg's ankle) the knee keeps its place
        joints[knee].as_mut().unwrap().rule = Rule::PlaneBoth;
        let kept = joints[knee].as_ref().unwrap().in_child;
        assert!(!replace_on_planes(&t, &mut joints));
        assert_eq!(joints[knee].as_ref().unwrap().in_child, kept);
        // a ball ankle: the knee goes midway between the hip's and the ankle's planes
        let a = joints[ankle].as_mut().unwrap();
        (a.kind, a.axis) = (JointKind::Ball, None);
        let before = planes(&joints);
        assert!((before.0 + before.1).abs() > 1e-3);
        let ankle_before = joints[ankle].as_ref().unwrap().in_child;
        assert!(replace_on_planes(&t, &mut joints));
        let (tp, td) = planes(&joints);
        assert!((tp + td).abs() < 1e-12, "{tp} {td}");
        assert!(((tp - td) - (before.0 - before.1)).abs() < 1e-12);
        // the ankle is not moved; a placement that states its own half-width (the
        // weighted planes) is not put back on the mean
        assert_eq!(joints[ankle].as_ref().unwrap().in_child, ankle_before);
        // once there, it stays (to rounding)
        let placed = joints[knee].as_ref().unwrap().in_child;
        replace_on_planes(&t, &mut joints);
        assert!((joints[knee].as_ref().unwrap().in_child - placed).length() < 1e-12);
        let (t2, [_, knee2, ankle2], mut joints2, _) = leg();
        let a = joints2[ankle2].as_mut().unwrap();
        (a.kind, a.axis) = (JointKind::Ball, None);
        let k = joints2[knee2].as_mut().unwrap();
        (k.rule, k.rule_half95) = (Rule::PlaneBoth, Some(0.01));
        let kept = k.in_child;
        assert!(!replace_on_planes(&t2, &mut joints2));
        assert_eq!(joints2[knee2].as_ref().unwrap().in_child, kept);
        // a hip made a hinge and placed through the knee's plane: the knee keeps its place
        let (t3, [hip3, knee3, ankle3], mut joints3, _) = leg();
        let a = joints3[ankle3].as_mut().unwrap();
        (a.kind, a.axis) = (JointKind::Ball, None);
        joints3[knee3].as_mut().unwrap().rule = Rule::PlaneDistal;
        let h = joints3[hip3].as_mut().unwrap();
        (h.kind, h.axis, h.rule) = (JointKind::Hinge, Some((Vec3::X, Vec3::X)), Rule::PlaneDistal);
        let kept = joints3[knee3].as_ref().unwrap().in_child;
        assert!(!replace_on_planes(&t3, &mut joints3));
        assert_eq!(joints3[knee3].as_ref().unwrap().in_child, kept);
        // the same knee with a ball hip is put on the ankle's plane
        let h = joints3[hip3].as_mut().unwrap();
        (h.kind, h.axis, h.rule) = (JointKind::Ball, None, Rule::Data);
        assert!(replace_on_planes(&t3, &mut joints3));
        assert_ne!(joints3[knee3].as_ref().unwrap().in_child, kept);
    }

    #[test]
    fn a_hinge_placed_from_a_hinge_is_placed_in_a_later_round() {
        let (t, [hip, knee, ankle], mut joints, mut resolved) = leg();
        // the ankle first: in the first round its neighbour, the knee, is not placed yet
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(ankle, ne()), (knee, ne())], &[]);
        assert!(left.twist_only.is_empty());
        assert!(resolved[knee] && resolved[ankle]);
        let (h, k, a) =
            (joints[hip].as_ref().unwrap(), joints[knee].as_ref().unwrap(), joints[ankle].as_ref().unwrap());
        // each hinge centre is on the plane through its neighbour, along its axis (parent frame)
        let (knee_axis, _) = k.axis.unwrap();
        assert!(knee_axis.dot(h.in_child - k.in_parent).abs() < 1e-12);
        let (ankle_axis, _) = a.axis.unwrap();
        assert!(ankle_axis.dot(k.in_child - a.in_parent).abs() < 1e-12);
        assert!(k.placement.contains("l_hip") && a.placement.contains("l_knee"), "{} / {}", k.placement, a.placement);
    }

    /// A hinge that the gap test would make a ball stays a hinge, on its
    /// rule's plane, when it is among the kept hinges.
    #[test]
    fn a_kept_hinge_stays_on_its_rules_plane() {
        let t = Template::default_template();
        let [hip, knee, ankle] = ["l_hip", "l_knee", "l_ankle"].map(|n| t.joint_index(n).unwrap());
        let (c, l) = (Vec3::new(0.0, -0.4, 0.02), Vec3::new(0.01, 0.2, 0.0));
        for (keep, kind) in [(vec![], JointKind::Ball), (vec![knee], JointKind::Hinge)] {
            let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
            // the hip and the ankle 7 cm along the knee's axis from the knee's
            // true centre (thigh and calf frames): the plane rule moves it there
            joints[hip] = Some(joint(&t, hip, Vec3::ZERO, c + Vec3::Z * 0.07, None));
            joints[knee] = Some(joint(&t, knee, c, l, Some((Vec3::Z, Vec3::Z))));
            joints[ankle] = Some(joint(&t, ankle, l + Vec3::Z * 0.07, Vec3::ZERO, None));
            let mut resolved = vec![false; t.segments.len()];
            (resolved[hip], resolved[ankle]) = (true, true);
            let left = place_hinges(&t, &mut joints, &mut resolved, vec![(knee, joint_frames(c, l, 2.0))], &keep);
            let k = joints[knee].as_ref().unwrap();
            assert_eq!(k.kind, kind, "kept {keep:?}: {}", k.placement);
            assert_eq!(left.made_balls, if keep.is_empty() { vec![knee] } else { vec![] });
            let want = if keep.is_empty() { c } else { c + Vec3::Z * 0.07 };
            assert!((k.in_parent - want).length() < 1e-6, "kept {keep:?}: {:?}", k.in_parent);
        }
    }

    /// A noisy take's gap test does not make a hinge a ball, however far the
    /// rule's point opens the gap, when the take does not pin the centre
    /// along the axis: the gap over the least-seen angle is centimetres.
    #[test]
    fn the_gap_test_needs_a_take_that_pins_the_centre_along_the_axis() {
        let t = Template::default_template();
        let knee = t.joint_index("l_knee").unwrap();
        let (c, l) = (Vec3::new(0.0, -0.4, 0.02), Vec3::new(0.01, 0.2, 0.0));
        for (jitter, ball) in [(0.003, false), (0.0, true)] {
            // a knee turning about z with 2 deg about another axis, its sensor's
            // positions off by up to `jitter`; the rule's point 15 cm along the axis
            let ne = turning(c, l, Vec3::Z, 2.0, jitter);
            let mut j = joint(&t, knee, c, l, Some((Vec3::Z, Vec3::Z)));
            let sp = lstsq::Spectrum::of(&ne);
            let full = sp.solve(&ne.rhs(), 0);
            let rule = lstsq::join(l + Vec3::Z * 0.15, c + Vec3::Z * 0.15);
            let (g_ball, g_rule) = ((ne.residual(&full) / ne.n).sqrt(), (ne.residual(&rule) / ne.n).sqrt());
            // the 25 % alone would fire either way
            assert!(g_rule > (1.0 + GAP_SLACK) * g_ball + GAP_SLACK_M, "{g_rule} vs {g_ball}");
            let scale = g_ball / sp.angles(ne.n)[0];
            assert_eq!(scale < GAP_AXIS_SCALE_M, ball, "jitter {jitter}: {:.3} mm", scale * 1e3);
            assert_eq!(hinge_opens_the_gap(&mut j, 0.15, &ne), ball, "jitter {jitter}");
            assert_eq!(j.kind, if ball { JointKind::Ball } else { JointKind::Hinge });
        }
    }

    #[test]
    fn a_hinge_with_no_placed_neighbour_is_left_for_the_twist_rule() {
        let (t, [hip, knee, _], mut joints, mut resolved) = leg();
        resolved[hip] = false;
        let before = joints[knee].clone().unwrap();
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(knee, ne())], &[]).twist_only;
        assert_eq!(left.iter().map(|(c, _)| *c).collect::<Vec<_>>(), vec![knee]);
        assert!(!resolved[knee]);
        assert_eq!(joints[knee].as_ref().unwrap().in_parent, before.in_parent);
        // the twist rule: the point of the axis nearest to the child's sensor
        let measured = Measured(resolved.clone());
        place_twist_only(&t, &mut joints, &mut resolved, left, &measured, &Given::default());
        let k = joints[knee].as_ref().unwrap();
        let (ap, ac) = k.axis.unwrap();
        assert!(ac.dot(k.in_child).abs() < 1e-12);
        // both sides moved by the same distance along their axis
        let shift = ac.dot(k.in_child - before.in_child);
        assert!((ap.dot(k.in_parent - before.in_parent) - shift).abs() < 1e-12);
        assert!(resolved[knee] && k.placement.starts_with("twist-only hinge"));
    }

    #[test]
    fn a_hip_that_no_neighbour_places_goes_to_its_fitted_prior() {
        let (t, [hip, knee, _], mut joints, mut resolved) = leg();
        // a hinge hip over a hinge knee: neither has a placed neighbour
        resolved[hip] = false;
        let h = joints[hip].as_mut().unwrap();
        (h.kind, h.axis) = (JointKind::Hinge, Some((Vec3::X, Vec3::new(0.0, 0.6, 0.8))));
        // the shoulders, placed from the data, are what the priors are fitted on
        let shoulders = ["l_shoulder", "r_shoulder"].map(|n| t.joint_index(n).unwrap());
        for s in shoulders {
            joints[s] = Some(joint(&t, s, Vec3::new(0.0, 0.1, 0.0), Vec3::new(0.0, 0.2, 0.0), None));
            resolved[s] = true;
        }
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(hip, ne()), (knee, ne())], &[]);
        assert_eq!(left.twist_only.len(), 2);
        let measured = Measured(resolved.clone());
        // the hip is a `prior_fit` joint, the knee is not: the knee keeps its sensor's foot
        let by_prior = place_twist_only(&t, &mut joints, &mut resolved, left.twist_only, &measured, &Given::default());
        assert_eq!(by_prior, vec![hip]);
        assert_eq!(joints[knee].as_ref().unwrap().rule, Rule::TwistSensor);
        let before = joints[hip].clone().unwrap();
        // every sensor at (1, 2, 3), unrotated; the priors scaled by 0.9 and moved
        let labels: Vec<String> = t.sensors().into_iter().map(String::from).collect();
        let n = labels.len();
        let take = Take::new(labels, 60.0, vec![Vec3::new(1.0, 2.0, 3.0); n], vec![Mat3::IDENTITY; n], "mem").unwrap();
        let sensor: Vec<Option<usize>> =
            t.segments.iter().map(|s| s.sensor.as_ref().and_then(|l| take.sensor_index(l))).collect();
        let priors = Similarity { s: 0.9, r: Mat3::IDENTITY, t: Vec3::new(0.5, 1.0, 2.0) };
        let at = AtReference::new(&take, &sensor, 0, priors);
        place_by_prior(&t, &mut joints, &resolved, &by_prior, &at);
        let j = joints[hip].as_ref().unwrap();
        let (ap, ac) = j.axis.unwrap();
        // on its axis, at the foot of the prior (in the thigh's sensor frame)
        let prior = at.prior_in(hip, t.segments[hip].prior.unwrap()).unwrap();
        assert!(ac.dot(j.in_child - prior).abs() < 1e-12);
        assert!((j.in_child - before.in_child).cross(ac).length() < 1e-12);
        let shift = ac.dot(j.in_child - before.in_child);
        assert!(shift.abs() > 1e-3 && (ap.dot(j.in_parent - before.in_parent) - shift).abs() < 1e-12);
        assert_eq!(j.rule, Rule::HingePrior);
        // its half-width: the prior's spread over the distance from the shoulders' centroid
        let centroid = shoulders.map(|s| t.segments[s].prior.unwrap()).iter().copied().sum::<Vec3>() / 2.0;
        let d = 0.9 * (t.segments[hip].prior.unwrap() - centroid).length();
        assert!((j.rule_half95.unwrap() - Z95 * PRIOR_SPREAD * d).abs() < 1e-12);
        assert!(j.placement.contains("on 2 joints"), "{}", j.placement);
        assert!(
            advice(&t, j, &twist_report()).is_some_and(|a| a.contains("the template's prior fitted to the subject"))
        );
    }

    /// The left arm of the default template: ball shoulder and elbow, and a
    /// wrist that only turns about an axis `angle_deg` from the forearm (the
    /// Daz hands: 20 degrees), through the true centre; the subject is 0.8
    /// times the template's priors. Returns the true wrist in the forearm's
    /// and the hand's frames.
    fn arm(angle_deg: f64) -> (Template, usize, Vec<Option<JointCal>>, Vec<bool>, Vec3, Vec3) {
        arm_scaled(angle_deg, 1.0)
    }

    /// [`arm`] with the upper arm `upper_scale` times its proportion, and
    /// a left leg of ball joints at 0.8 priors (the median scale).
    fn arm_scaled(angle_deg: f64, upper_scale: f64) -> (Template, usize, Vec<Option<JointCal>>, Vec<bool>, Vec3, Vec3) {
        let t = Template::default_template();
        let [sh, el, wr] = ["l_shoulder", "l_elbow", "l_wrist"].map(|n| t.joint_index(n).unwrap());
        let prior = |s: usize| t.segments[s].prior.unwrap();
        let (upper, fore) =
            ((prior(el) - prior(sh)).length() * 0.8 * upper_scale, (prior(wr) - prior(el)).length() * 0.8);
        let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
        let mut resolved = vec![false; t.segments.len()];
        if upper_scale != 1.0 {
            let [hip, knee, ankle] = ["l_hip", "l_knee", "l_ankle"].map(|n| t.joint_index(n).unwrap());
            let (thigh, calf) =
                ((prior(knee) - prior(hip)).length() * 0.8, (prior(ankle) - prior(knee)).length() * 0.8);
            joints[hip] = Some(joint(&t, hip, Vec3::new(0.1, 0.0, 0.0), Vec3::ZERO, None));
            joints[knee] = Some(joint(&t, knee, Vec3::new(0.0, -thigh, 0.0), Vec3::ZERO, None));
            joints[ankle] = Some(joint(&t, ankle, Vec3::new(0.0, -calf, 0.0), Vec3::ZERO, None));
            for j in [hip, knee, ankle] {
                resolved[j] = true;
            }
        }
        joints[sh] = Some(joint(&t, sh, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.05, 0.02), None));
        let elbow_in_fore = Vec3::new(0.01, 0.1, 0.0);
        let elbow_in_upper = Vec3::new(0.0, 0.05 - upper, 0.02);
        joints[el] = Some(joint(&t, el, elbow_in_upper, elbow_in_fore, None));
        let a = angle_deg.to_radians();
        let axis_p = Vec3::new(a.sin(), -a.cos(), 0.0);
        let wrist = elbow_in_fore + Vec3::new(0.0, -fore, 0.0);
        // in the hand's frame the axis is z, the sensor 6 cm beyond the wrist
        let axis_c = Vec3::Z;
        let wrist_c = Vec3::new(0.02, 0.01, -0.06);
        // the least-squares point: anywhere on the axis line
        let s = 0.07;
        joints[wr] = Some(joint(&t, wr, wrist + axis_p * s, wrist_c + axis_c * s, Some((axis_p, axis_c))));
        resolved[sh] = true;
        resolved[el] = true;
        (t, wr, joints, resolved, wrist, wrist_c)
    }

    /// A shoulder that the plane rule placed through the elbow alone, its
    /// axis `angle_deg` from the upper arm (child frame: the sensor at the
    /// origin between the shoulder, above, and the elbow, below): the plane
    /// rule's point, the elbow's foot on the axis.
    fn shoulder_through_the_elbow(angle_deg: f64) -> (Template, usize, Vec<Option<JointCal>>, Vec3, f64) {
        let t = Template::default_template();
        let [sh, el] = ["l_shoulder", "l_elbow"].map(|n| t.joint_index(n).unwrap());
        let len = (t.segments[el].prior.unwrap() - t.segments[sh].prior.unwrap()).length();
        let (top, elbow) = (Vec3::new(0.0, 0.12, 0.03), Vec3::new(0.0, 0.12 - len, 0.03));
        let a = angle_deg.to_radians();
        let axis = Vec3::new(a.sin(), -a.cos(), 0.0);
        let foot = top + axis * axis.dot(elbow - top);
        let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
        let mut j = joint(&t, sh, foot, foot, Some((axis, axis)));
        j.rule = Rule::PlaneDistal;
        joints[sh] = Some(j);
        joints[el] = Some(joint(&t, el, elbow, Vec3::new(0.0, 0.1, 0.0), None));
        (t, sh, joints, elbow, len)
    }

    #[test]
    fn a_hinge_turning_along_its_child_bone_goes_at_the_prior_length_from_the_distal_joint() {
        for angle in [0.0, 27.0, 40.0] {
            let (t, sh, mut joints, elbow, len) = shoulder_through_the_elbow(angle);
            let resolved = vec![true; t.segments.len()];
            let foot = joints[sh].as_ref().unwrap().in_child;
            assert!(place_along_child_bone(&t, &mut joints, &resolved, 1.0), "{angle}");
            let j = joints[sh].as_ref().unwrap();
            assert_eq!(j.rule, Rule::TwistChild);
            assert_eq!(Rule::of_placement(&j.placement, "l_sternoclavicular"), Rule::TwistChild, "{}", j.placement);
            // at the prior length from the elbow, on the sensor's side of
            // the elbow's foot (above it, where the shoulder is)
            assert!(((j.in_child - elbow).length() - len).abs() < 1e-12, "{angle}");
            let (_, axis) = j.axis.unwrap();
            assert!((j.in_child - foot).dot(axis) * (Vec3::ZERO - foot).dot(axis) > 0.0, "{angle}");
            assert!(j.in_child.y > 0.0, "{angle}: {:?}", j.in_child);
            // the prior's spread along the axis: 1.96 x 0.12 L^2 / s
            let d = (elbow - foot).length();
            let s = (len * len - d * d).sqrt();
            assert!((j.rule_half95.unwrap() - Z95 * PRIOR_SPREAD * len * len / s).abs() < 1e-12);
        }
        // a flexion axis across the bone keeps the plane rule's point
        let (t, sh, mut joints, _, _) = shoulder_through_the_elbow(80.0);
        let before = joints[sh].clone();
        assert!(!place_along_child_bone(&t, &mut joints, &vec![true; t.segments.len()], 1.0));
        assert_eq!(joints[sh].as_ref().unwrap().in_child, before.unwrap().in_child);
    }

    #[test]
    fn a_hinge_turning_along_its_bone_is_placed_at_the_prior_bone_length() {
        let (t, wr, mut joints, mut resolved, wrist, wrist_c) = arm(20.0);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        assert_eq!(left.proximal_only, vec![wr]);
        // the plane rule alone: the forearm as long as the elbow's distance from the axis
        let plane = joints[wr].as_ref().unwrap().in_parent;
        assert!((plane - wrist).length() > 0.15, "{plane:?}");
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        // the subject's forearm is 0.8 priors, as its upper arm: the true centre,
        // but for the hand sensor's bound 2.4 sigma beyond it (0.5 mm)
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        assert!((w.in_parent - wrist).length() < 1e-3, "{:?} vs {wrist:?}", w.in_parent);
        assert!((w.in_child - wrist_c).length() < 1e-3, "{:?} vs {wrist_c:?}", w.in_child);
        assert!(w.placement.contains("prior bone length") && w.placement.contains("l_elbow"), "{}", w.placement);
        assert!(w.placement.starts_with("twist-only hinge (axis 20 deg from the bone): "), "{}", w.placement);
        assert_eq!(Rule::of_placement(&w.placement, "l_elbow"), Rule::TwistBounded);
        let r = twist_report();
        assert!(advice(&t, w, &r).is_some_and(|a| a.contains("along the l_forearm bone")));
    }

    #[test]
    fn a_tilted_twists_sensor_bounds_allow_for_the_tilt() {
        // `arm` at 20 degrees, its hand sensor 30 mm off the axis with its
        // foot 5 mm before the wrist (its offset from the bone turned back
        // along the axis): that bound moves out by 30 mm x sin(20 deg)
        let (t, wr, mut joints, mut resolved, wrist, _) = arm(20.0);
        let el = t.joint_index("l_elbow").unwrap();
        let j = joints[wr].as_mut().unwrap();
        let (axis_p, axis_c) = j.axis.unwrap();
        let s = 0.07;
        (j.in_parent, j.in_child) = (wrist + axis_p * s, Vec3::new(0.03, 0.0, 0.005) + axis_c * s);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        // axial distances from the elbow's foot on the axis, towards the hand
        let elbow = joints[el].as_ref().unwrap().in_child;
        let foot = wrist + axis_p * axis_p.dot(elbow - wrist);
        let (d, s_wrist) = ((foot - elbow).length(), axis_p.dot(wrist - foot));
        let len = (t.segments[wr].prior.unwrap() - t.segments[el].prior.unwrap()).length() * 0.8;
        assert!((d / len - 20f64.to_radians().sin()).abs() < 1e-9);
        let hi = s_wrist - 0.005 + 0.03 * d / len;
        // the forearm's sensor, the origin of its frame
        let s_fore = axis_p.dot(-foot);
        let lo = s_fore - (-foot - axis_p * s_fore).length() * d / len;
        let s_prior = (len * len - d * d).sqrt();
        let sigma = PRIOR_SPREAD * len * len / s_prior;
        let (mean, half) = stats::truncated_normal(s_prior, sigma, lo, hi).unwrap();
        assert!((axis_p.dot(w.in_parent - foot) - mean).abs() < 1e-9, "{}", w.placement);
        assert!((w.rule_half95.unwrap() - half).abs() < 1e-12);
        assert!(w.placement.contains(&format!("({:.0} to {:.0} mm)", lo * 1e3, hi * 1e3)), "{}", w.placement);
        // the bound at the sensor's foot itself would cut the forearm over
        // 24 mm short; allowing for the tilt, under 20 mm (the prior is the
        // truth here)
        let (cut, _) = stats::truncated_normal(s_prior, sigma, lo, s_wrist - 0.005).unwrap();
        assert!(
            s_wrist - cut > 0.024 && s_wrist - mean < 0.02,
            "{} / {} mm",
            (s_wrist - cut) * 1e3,
            (s_wrist - mean) * 1e3
        );
        assert!(s_wrist - mean < half);
    }

    #[test]
    fn an_axis_near_the_bone_is_a_twist_wherever_eq6_left_the_point_on_it() {
        // eq. (6)'s point on the axis line `s` (m) from the true wrist towards
        // the hand (+) or the elbow (-): the axis's distance from the elbow
        // is measured against the bone's prior length, not against that point
        for (angle, twist) in [(12.0, true), (20.0, false)] {
            for s in [-0.1, 0.0, 0.07] {
                let (t, wr, mut joints, mut resolved, wrist, wrist_c) = arm(angle);
                let j = joints[wr].as_mut().unwrap();
                let (axis_p, axis_c) = j.axis.unwrap();
                (j.in_parent, j.in_child) = (wrist + axis_p * s, wrist_c + axis_c * s);
                let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
                let case = format!("{angle} deg, point {s:+} m");
                if twist {
                    assert_eq!(left.twist_only.iter().map(|(c, _)| *c).collect::<Vec<_>>(), vec![wr], "{case}");
                } else {
                    assert_eq!(left.proximal_only, vec![wr], "{case}");
                }
            }
        }
        // the point 10 cm short of the wrist sees the 12-degree axis 22 degrees
        // off: the distance to it alone would have made the wrist a flexion hinge
        let (t, wr, joints, _, wrist, _) = arm(12.0);
        let el = t.joint_index("l_elbow").unwrap();
        let (axis_p, _) = joints[wr].as_ref().unwrap().axis.unwrap();
        let rel = joints[el].as_ref().unwrap().in_child - (wrist - axis_p * 0.1);
        let d = (rel - axis_p * rel.dot(axis_p)).length();
        assert!(d > THROUGH_JOINT_RATIO * rel.length());
    }

    #[test]
    fn a_hinge_placed_after_its_neighbour_in_a_round_sees_the_subjects_scale() {
        // `arm` at 12 degrees with eq. (6)'s point 10 cm short of the wrist
        // (seen from the elbow 22 degrees off the axis), and the elbow a hinge
        // across the upper arm that the same round places through the
        // shoulder: no bone is placed when the round begins, the upper arm
        // is when the wrist's turn comes, and by its scale the wrist's axis
        // passes through the elbow (a twist-only hinge)
        let (t, wr, mut joints, mut resolved, wrist, wrist_c) = arm(12.0);
        let el = t.joint_index("l_elbow").unwrap();
        let j = joints[wr].as_mut().unwrap();
        let (axis_p, axis_c) = j.axis.unwrap();
        (j.in_parent, j.in_child) = (wrist - axis_p * 0.1, wrist_c - axis_c * 0.1);
        let e = joints[el].as_mut().unwrap();
        let (elbow_p, elbow_c) = (e.in_parent, e.in_child);
        e.kind = JointKind::Hinge;
        e.axis = Some((Vec3::X, Vec3::Z));
        (e.in_parent, e.in_child) = (elbow_p + Vec3::X * 0.04, elbow_c + Vec3::Z * 0.04);
        resolved[el] = false;
        assert!(prior_scale(&t, &joints, &resolved).is_none());
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(el, ne()), (wr, ne())], &[]);
        let e = joints[el].as_ref().unwrap();
        assert_eq!(e.rule, Rule::PlaneProximal, "{}", e.placement);
        assert!((e.in_parent - elbow_p).length() < 1e-12);
        assert_eq!(left.twist_only.iter().map(|(c, _)| *c).collect::<Vec<_>>(), vec![wr]);
        assert_eq!(left.proximal_only, vec![el]);
    }

    #[test]
    fn a_flexion_axis_through_a_short_bone_is_no_twist_where_the_sensor_sits_beside_it() {
        // the left wrist of `arm`, its axis across the forearm (x) and the
        // forearm 0.6 of the subject's prior: the elbow 0.6 L from the axis,
        // under ALONG_BONE_RATIO
        let (t, wr, joints0, resolved0, _, _) = arm(90.0);
        let el = t.joint_index("l_elbow").unwrap();
        let elbow = joints0[el].as_ref().unwrap().in_child;
        let prior = (t.segments[wr].prior.unwrap() - t.segments[el].prior.unwrap()).length() * 0.8;
        let wrist = elbow + Vec3::new(0.0, -0.6 * prior, 0.0);
        // in the hand's frame the axis is z; `beside`: the sensor 5 cm from
        // the wrist across the axis, its foot at the wrist; else along the
        // axis at `along` of the way to the point at the prior length
        let place = |along: Option<f64>| {
            let (mut joints, mut resolved) = (joints0.clone(), resolved0.clone());
            let axial = (prior * prior - (0.6 * prior) * (0.6 * prior)).sqrt();
            let sensor_t = along.map_or(0.0, |a| a * axial);
            let wrist_c = Vec3::new(0.0, -0.05, -sensor_t);
            let s = 0.03;
            joints[wr] = Some(joint(&t, wr, wrist + Vec3::X * s, wrist_c + Vec3::Z * s, Some((Vec3::X, Vec3::Z))));
            let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
            assert_eq!(left.proximal_only, vec![wr]);
            let b = along_bone(&t, &joints, &resolved, 0.8, wr).unwrap();
            assert!((b.d / prior - 0.6).abs() < 1e-9 && b.d < ALONG_BONE_RATIO * prior, "{}", b.d / prior);
            place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
            (joints[wr].clone().unwrap(), b.twist)
        };
        // beside the joint: a flexion hinge, on the elbow's plane (the true wrist)
        let (w, twist) = place(None);
        assert!(!twist);
        assert_eq!(w.rule, Rule::PlaneProximal, "{}", w.placement);
        assert!((w.in_parent - wrist).length() < 1e-9, "{:?} vs {wrist:?}", w.in_parent);
        // 0.4 of the way: still beside it
        assert!(!place(Some(0.4)).1);
        // 0.8 of the way along the axis: a twist, at the prior length from the
        // elbow bounded by the hand sensor (which lies before that point)
        let (w, twist) = place(Some(0.8));
        assert!(twist);
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        let len = (w.in_parent - elbow).length();
        assert!(len < prior - 0.01 && len > 0.6 * prior, "{len} vs {prior}: {}", w.placement);
    }

    /// The step-1 report of a joint that turned about one axis only (a
    /// twist: its least-seen direction 0 degrees, the others 30 and 90).
    fn twist_report() -> JointReport {
        let fit = FitStats {
            frames_used: 100,
            singular_values: [0.0; 6],
            angles_deg: [0.0, 30.0, 30.0, 90.0, 90.0, 90.0],
            rom_deg: 90.0,
            noise_deg: 0.01,
            threshold_deg: 2.0,
        };
        JointReport { fit: Some(fit), ..Default::default() }
    }

    /// [`arm`] with a right arm placed from the data: its shoulder and
    /// elbow as the left's (the upper arms alike), its forearm `extra` longer
    /// than the left's and its wrist a ball. Returns the right forearm's length.
    fn with_right_arm(t: &Template, joints: &mut [Option<JointCal>], resolved: &mut [bool], extra: f64) -> f64 {
        let [sh, el, wr] = ["l_shoulder", "l_elbow", "l_wrist"].map(|n| t.joint_index(n).unwrap());
        let [rsh, rel, rwr] = ["r_shoulder", "r_elbow", "r_wrist"].map(|n| t.joint_index(n).unwrap());
        let prior = |s: usize| t.segments[s].prior.unwrap();
        let fore = (prior(wr) - prior(el)).length() * 0.8 + extra;
        for (l, r) in [(sh, rsh), (el, rel)] {
            let j = joints[l].clone().unwrap();
            joints[r] = Some(joint(t, r, j.in_parent, j.in_child, None));
        }
        let elbow = joints[rel].as_ref().unwrap().in_child;
        joints[rwr] = Some(joint(t, rwr, elbow + Vec3::new(0.0, -fore, 0.0), Vec3::new(0.01, 0.02, -0.05), None));
        for s in [rsh, rel, rwr] {
            resolved[s] = true;
        }
        fore
    }

    #[test]
    fn the_other_side_is_the_mirrored_segment_under_the_mirrored_parent() {
        let t = Template::default_template();
        let seg = |n: &str| t.segment_index(n).unwrap();
        assert_eq!(mirror(&t, seg("l_hand")), Some(seg("r_hand")));
        assert_eq!(mirror(&t, seg("r_calf")), Some(seg("l_calf")));
        // off the midline under the same parent
        assert_eq!(mirror(&t, seg("l_clavicle")), Some(seg("r_clavicle")));
        assert_eq!(mirror(&t, seg("chest")), None);
    }

    #[test]
    fn a_twist_hinge_takes_the_bone_the_other_side_measured() {
        let (t, wr, mut joints, mut resolved, _, _) = arm(20.0);
        let el = t.joint_index("l_elbow").unwrap();
        let rwr = t.joint_index("r_wrist").unwrap();
        let fore = with_right_arm(&t, &mut joints, &mut resolved, 0.03);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        let measured = place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        // the right forearm's length (the upper arms alike: a ratio of 1), on the axis
        let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
        assert!((len - fore).abs() < 1e-9, "{len} vs {fore}");
        assert!(w.placement.contains("r_forearm measured") && w.placement.contains("x 1.000"), "{}", w.placement);
        assert!(!measured.0[wr] && measured.0[rwr] && measured.0[el]);
        let r = twist_report();
        assert!(advice(&t, w, &r).is_some_and(|a| a.contains("the other side's bone length (r_forearm")));

        // the right wrist placed by a rule (not from the data): the prior's length stands
        let (t, wr, mut joints, mut resolved, wrist, _) = arm(20.0);
        with_right_arm(&t, &mut joints, &mut resolved, 0.03);
        resolved[rwr] = false;
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        assert!((w.in_parent - wrist).length() < 1e-3, "{}", w.placement);
    }

    /// [`arm`] with the axis along the forearm through the elbow (a pure
    /// twist, which the plane rule skips) and a forearm `fore_ratio` times
    /// the prior's (scaled by the upper arm), its hand sensor `beyond` (m)
    /// past the wrist along the axis. Returns the forearm's length, the
    /// true wrist in the forearm's frame and the prior's length.
    fn twisting_arm(
        fore_ratio: f64,
        beyond: f64,
    ) -> (Template, usize, Vec<Option<JointCal>>, Vec<bool>, f64, Vec3, f64) {
        let (t, wr, mut joints, resolved, _, _) = arm(0.0);
        let el = t.joint_index("l_elbow").unwrap();
        let prior = |s: usize| t.segments[s].prior.unwrap();
        let prior_len = (prior(wr) - prior(el)).length() * 0.8;
        let fore = prior_len * fore_ratio;
        let elbow = joints[el].as_ref().unwrap().in_child;
        let (axis_p, axis_c) = (Vec3::new(0.0, -1.0, 0.0), Vec3::Z);
        let wrist = elbow + axis_p * fore;
        // the hand sensor 3 cm off the axis, `beyond` past the wrist along it
        let wrist_c = Vec3::new(0.03, 0.0, -beyond);
        // the least-squares point: anywhere on the axis line
        let s = 0.07;
        joints[wr] = Some(joint(&t, wr, wrist + axis_p * s, wrist_c + axis_c * s, Some((axis_p, axis_c))));
        (t, wr, joints, resolved, fore, wrist, prior_len)
    }

    /// [`Given`] with `segment`'s bone `len` long.
    fn given(t: &Template, segment: &str, len: f64) -> Given {
        let mut g = vec![None; t.segments.len()];
        g[t.segment_index(segment).unwrap()] = Some(len);
        Given(g)
    }

    #[test]
    fn a_measured_bone_length_places_a_twist_only_hinge_before_the_other_rules() {
        // through the elbow (else the prior bounded by the sensors, 0.79 of it
        // here) and 20 degrees from the bone (else the prior length)
        let (t, wr, mut joints, mut resolved, fore, wrist, _) = twisting_arm(0.79, 0.015);
        let el = t.joint_index("l_elbow").unwrap();
        let g = given(&t, "l_forearm", fore);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        let measured = place_along_bone(&t, &mut joints, &resolved, &left, &g);
        place_twist_only(&t, &mut joints, &mut resolved, left.twist_only, &measured, &g);
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistMeasured, "{}", w.placement);
        assert!((w.in_parent - wrist).length() < 1e-9, "{:?} vs {wrist:?}", w.in_parent);
        let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
        assert!((len - fore).abs() < 1e-9);
        // an axis through the elbow: the measurement's half-width along it
        assert!((w.rule_half95.unwrap() - MEASURED_HALF95).abs() < 1e-12);
        assert!(
            w.placement.contains(&format!("{MEASURED_LENGTH} ({:.0} mm) from l_elbow", fore * 1e3)),
            "{}",
            w.placement
        );
        assert_eq!(Rule::of_placement(&w.placement, "l_elbow"), Rule::TwistMeasured);
        assert!(advice(&t, w, &twist_report()).is_some_and(|a| a.contains("measured on the subject")));

        let (t, wr, mut joints, mut resolved, wrist, _) = arm(20.0);
        let el = t.joint_index("l_elbow").unwrap();
        let fore = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, wrist);
        // 5 % longer than the truth (the prior's proportion is the truth here)
        let g = given(&t, "l_forearm", 1.05 * fore);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        place_along_bone(&t, &mut joints, &resolved, &left, &g);
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistMeasured, "{}", w.placement);
        let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
        assert!((len - 1.05 * fore).abs() < 1e-9, "{len} vs {}", 1.05 * fore);
        // 20 degrees from the bone: the half-width along the axis is 1 / cos 20 of the length's
        let h = w.rule_half95.unwrap() / MEASURED_HALF95;
        assert!(h > 1.0 && h < 1.1, "{h}");
        // a measurement of another bone changes nothing
        let (t, wr, mut joints, mut resolved, wrist, _) = arm(20.0);
        let g = given(&t, "l_upperarm", 0.3);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        place_along_bone(&t, &mut joints, &resolved, &left, &g);
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistBounded);
        assert!((w.in_parent - wrist).length() < 1e-3);
    }

    #[test]
    fn a_twist_through_the_elbow_takes_the_prior_length_bounded_by_the_sensors() {
        // a forearm 21 % shorter than the prior says, its hand sensor 15 mm past the wrist
        // (the CMU 01 forearms): the prior length would be 45 mm long, the point nearest
        // to the hand's sensor 15 mm
        let (t, wr, mut joints, mut resolved, fore, wrist, prior_len) = twisting_arm(0.79, 0.015);
        let el = t.joint_index("l_elbow").unwrap();
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        assert_eq!(left.twist_only.len(), 1);
        let measured = place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        place_twist_only(&t, &mut joints, &mut resolved, left.twist_only, &measured, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert!(w.placement.starts_with("twist-only hinge: the prior bone length") && w.placement.contains(BOUNDED));
        let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
        // the prior truncated to the sensors' feet on the axis, the forearm sensor's
        // 100 mm from the elbow (4.5 sigma below the prior) and the hand sensor's: the
        // mean mu + sigma (phi(a) - phi(b)) / (Phi(b) - Phi(a)), a and b the bounds in sigmas
        let (mu, sigma) = (prior_len, PRIOR_SPREAD * prior_len);
        let (a, b) = ((0.1 - mu) / sigma, (fore + 0.015 - mu) / sigma);
        let phi = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let cdf = |x: f64| 0.5 * stats::erfc(-x / std::f64::consts::SQRT_2);
        let expected = mu + sigma * (phi(a) - phi(b)) / (cdf(b) - cdf(a));
        assert!((len - expected).abs() < 1e-6, "{len} vs {expected}");
        // between the truth and the sensor's foot, within a third of the foot's error
        let err = len - fore;
        assert!(err.abs() < 0.015 / 3.0, "{:+.1} mm ({})", err * 1e3, w.placement);
        assert!((w.in_parent - wrist).length() < 0.005, "{:?} vs {wrist:?}", w.in_parent);
        // the stated half-width holds the error, and is under the untruncated prior's
        let half = w.rule_half95.expect("a stated half-width");
        assert!(w.placement.contains(&format!("{STATED} {:.1} mm", half * 1e3)), "{}", w.placement);
        assert!(err.abs() < half && half < 1.96 * sigma, "{half} ({})", w.placement);
        let r = twist_report();
        assert!(advice(&t, w, &r).is_some_and(|a| a.contains("bounded by where the two sensors sit")));

        // the prior right and the hand sensor far past the wrist: the prior length
        let (t, wr, mut joints, mut resolved, fore, _, _) = twisting_arm(1.0, 0.08);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        let measured = place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        place_twist_only(&t, &mut joints, &mut resolved, left.twist_only, &measured, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
        assert!((len - fore).abs() < 5e-4, "{:+.2} mm ({})", (len - fore) * 1e3, w.placement);
    }

    #[test]
    fn a_twist_through_the_proximal_joint_takes_the_other_sides_bone_from_a_measured_joint() {
        for elbow_measured in [true, false] {
            // the axis along the forearm through the elbow: the plane rule skips it
            let (t, wr, mut joints, mut resolved, _, _) = arm(0.0);
            let el = t.joint_index("l_elbow").unwrap();
            let fore = with_right_arm(&t, &mut joints, &mut resolved, 0.03);
            let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
            assert_eq!(left.twist_only.len(), 1);
            let mut measured = place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
            measured.0[el] = elbow_measured;
            place_twist_only(&t, &mut joints, &mut resolved, left.twist_only, &measured, &Given::default());
            let w = joints[wr].as_ref().unwrap();
            if elbow_measured {
                let len = lstsq::bone_length(joints[el].as_ref().unwrap().in_child, w.in_parent);
                assert!((len - fore).abs() < 1e-9, "{len} vs {fore}");
                assert!(w.placement.starts_with("twist-only hinge: the point of the axis at the other side's"));
            } else {
                // the elbow placed by a rule: the length would mean little
                assert!(w.placement.ends_with("nearest to the l_hand sensor"), "{}", w.placement);
            }
        }
    }

    #[test]
    fn the_other_side_is_not_used_when_the_proximal_bones_differ() {
        let (t, wr, mut joints, mut resolved, wrist, _) = arm(20.0);
        with_right_arm(&t, &mut joints, &mut resolved, 0.03);
        // the right upper arm 15 % longer than the left
        let rel = t.joint_index("r_elbow").unwrap();
        let rsh = joints[t.joint_index("r_shoulder").unwrap()].as_ref().unwrap().in_child;
        let j = joints[rel].as_mut().unwrap();
        j.in_parent = rsh + (j.in_parent - rsh) * (1.0 + MIRROR_PROXIMAL_LIMIT + 0.05);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        assert!((w.in_parent - wrist).length() < 1e-3, "{}", w.placement);
    }

    /// A limb whose proximal bone is far from its prior proportion (a
    /// clavicle's scale for an elbow) must not make a flexion hinge look
    /// like a twist: the test uses the median scale of the subject.
    #[test]
    fn a_flexion_hinge_keeps_the_plane_rule_when_the_limb_scale_is_off() {
        // the wrist's axis 60 deg from the forearm: d = 0.87 L, a flexion hinge for the
        // median scale (0.8), a twist for the upper arm's (2.5 x 0.8)
        let (t, wr, mut joints, mut resolved, _, _) = arm_scaled(60.0, 2.5);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        let before = joints[wr].clone().unwrap();
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert_eq!((w.in_parent, w.in_child), (before.in_parent, before.in_child), "{}", w.placement);
    }

    #[test]
    fn a_flexion_hinge_keeps_the_plane_rule() {
        let (t, wr, mut joints, mut resolved, _, _) = arm(90.0);
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(wr, ne())], &[]);
        let before = joints[wr].clone().unwrap();
        place_along_bone(&t, &mut joints, &resolved, &left, &Given::default());
        let w = joints[wr].as_ref().unwrap();
        assert_eq!((w.in_parent, w.in_child), (before.in_parent, before.in_child));
        assert!(w.placement.starts_with("hinge: axis meets the plane through l_elbow"), "{}", w.placement);
    }

    /// Clean frames of a joint at `c` (parent frame) / `l` (child frame): the child turns
    /// 40 degrees about z and `wobble_deg` about x.
    fn joint_frames(c: Vec3, l: Vec3, wobble_deg: f64) -> NormalEquations {
        let mut ne = NormalEquations::ZERO;
        for k in 0..400 {
            let a = k as f64 * 0.05;
            let r = Mat3::from_rotation_z(40f64.to_radians() * a.sin())
                * Mat3::from_rotation_x(wobble_deg.to_radians() * (2.7 * a).cos());
            // parent sensor at the origin, unrotated; the child sensor where its `l` meets `c`
            ne.add(1.0, &Mat3::IDENTITY, Vec3::ZERO, &r, c - r * l);
        }
        ne
    }

    type Equations = Vec<(usize, NormalEquations)>;

    /// Eq. (6)'s sums of a joint at `c` (parent sensor frame, the sensor at
    /// the origin, unrotated) and `l` (child sensor frame) turning about
    /// `axis` by +-50 degrees with a `wobble_deg` about another axis; the
    /// child sensor's positions off by up to `jitter` (m) per axis.
    fn turning(c: Vec3, l: Vec3, axis: Vec3, wobble_deg: f64, jitter: f64) -> NormalEquations {
        let mut ne = NormalEquations::ZERO;
        let other = axis.any_orthonormal_vector();
        for k in 0..600 {
            let a = k as f64 * 0.05;
            let r = Mat3::from_axis_angle(axis, 50f64.to_radians() * a.sin())
                * Mat3::from_axis_angle(other, wobble_deg.to_radians() * (2.7 * a).cos());
            let e = Vec3::new((1.3 * a).sin(), (2.1 * a).cos(), (3.7 * a).sin()) * jitter;
            ne.add(1.0, &Mat3::IDENTITY, Vec3::ZERO, &r, c - r * l + e);
        }
        ne
    }

    /// A left arm: the shoulder 0.3 m from an elbow hinge (axis z in both
    /// frames) that the plane rule put on the shoulder's plane (z = 0), and
    /// a wrist `fore` down the forearm and `dz` along the elbow's axis, a
    /// twist-only hinge (axis along the forearm) with its sensor's
    /// positions off by up to `jitter`.
    fn arm_with_twisting_wrist(
        fore: f64,
        dz: f64,
        jitter: f64,
    ) -> (Template, [usize; 2], Vec<Option<JointCal>>, Equations) {
        let t = Template::default_template();
        let [sh, el, wr] = ["l_shoulder", "l_elbow", "l_wrist"].map(|n| t.joint_index(n).unwrap());
        let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
        joints[sh] = Some(joint(&t, sh, Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, 0.3, 0.0), None));
        let mut elbow = joint(&t, el, Vec3::ZERO, Vec3::ZERO, Some((Vec3::Z, Vec3::Z)));
        elbow.placement = "hinge: axis meets the plane through l_shoulder".into();
        elbow.rule = Rule::PlaneProximal;
        joints[el] = Some(elbow);
        let (wrist, wrist_c) = (Vec3::new(0.0, -fore, dz), Vec3::new(0.03, 0.05, 0.0));
        let mut w = joint(&t, wr, wrist, wrist_c, Some((Vec3::NEG_Y, Vec3::NEG_Y)));
        w.placement = "twist-only hinge: the prior bone length bounded along the axis".into();
        w.rule = Rule::TwistBounded;
        joints[wr] = Some(w);
        let equations = vec![
            (el, turning(Vec3::ZERO, Vec3::ZERO, Vec3::Z, 1.0, 0.0)),
            (wr, turning(wrist, wrist_c, Vec3::NEG_Y, 1.0, jitter)),
        ];
        (t, [el, wr], joints, equations)
    }

    #[test]
    fn a_hinge_whose_distal_joint_only_twists_takes_the_mean_of_the_two_planes() {
        // levers of 0.3 m either side, a clean take: the planes weigh the same
        let (t, [el, wr], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.0);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        let j = joints[el].as_ref().unwrap();
        assert!((j.in_child.z - 0.006).abs() < 1e-6 && (j.in_parent.z - 0.006).abs() < 1e-6, "{:?}", j.in_child);
        assert!(
            j.placement.starts_with("hinge: axis meets the plane through l_shoulder and l_wrist"),
            "{}",
            j.placement
        );
        // two planes that tilt independently: 1/sqrt(2) of one plane's anatomy term, and the
        // fitted axis's tilt (a 1-degree wobble over 50-degree turns), less than one plane's
        let one = 1.96 * crate::calibrate::bootstrap::HINGE_TILT_SPREAD * 0.3;
        let half = j.rule_half95.unwrap();
        assert!(half > one / 2f64.sqrt() && half < one, "{half} vs {one}");
        // the wrist is where it was
        assert_eq!(joints[wr].as_ref().unwrap().in_parent, Vec3::new(0.0, -0.3, 0.012));
    }

    #[test]
    fn a_distal_joint_the_take_places_loosely_weighs_less() {
        let (t, [el, _], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.004);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        let z = joints[el].as_ref().unwrap().in_child.z;
        assert!(z > 0.0 && z < 0.005, "{z}");
        // a long take states less of the wrist's gap as its bias (a sensor's offset over the
        // take averages): its plane weighs more
        let (t, [el, _], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.004);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 100.0);
        let z_long = joints[el].as_ref().unwrap().in_child.z;
        assert!(z_long > z && z_long < 0.006, "{z_long} vs {z}");
        // a shorter forearm: its plane tilts less, and weighs more
        let (t, [el, _], mut joints, eqs) = arm_with_twisting_wrist(0.15, 0.012, 0.0);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        let z = joints[el].as_ref().unwrap().in_child.z;
        assert!(z > 0.0075 && z < 0.012, "{z}");
    }

    #[test]
    fn a_twist_axis_that_runs_along_the_hinge_axis_carries_its_rule() {
        // the wrist's twist axis 45 deg between the forearm and the elbow's axis, its rule
        // 5 cm either way along it: its plane tells little of the elbow along the elbow's axis
        let (t, [el, wr], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.0);
        let w = joints[wr].as_mut().unwrap();
        let tilted = Vec3::new(0.0, -1.0, 1.0).normalize();
        w.axis = Some((tilted, tilted));
        w.rule_half95 = Some(0.05);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        let z = joints[el].as_ref().unwrap().in_child.z;
        assert!(z > 0.0 && z < 0.003, "{z}");
        // the same rule along the forearm, across the elbow's axis: the mean of the planes
        let (t, [el, wr], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.0);
        joints[wr].as_mut().unwrap().rule_half95 = Some(0.05);
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        assert!((joints[el].as_ref().unwrap().in_child.z - 0.006).abs() < 1e-6);
    }

    /// A left knee, axis z in both frames, that the plane rule put at `t = 0`
    /// with a stated half-width of 2 cm, the truth 2 cm along the axis; the
    /// take turns it `wobble_deg` about another axis, with a white rotation
    /// noise of 0.5 degrees per axis.
    fn weighed_knee(wobble_deg: f64, jitter: f64) -> (Option<JointCal>, bool) {
        let t = Template::default_template();
        let knee = t.joint_index("l_knee").unwrap();
        let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
        let (c, l) = (Vec3::new(0.0, -0.4, 0.02), Vec3::new(0.03, 0.05, 0.02));
        let mut k = joint(&t, knee, c - Vec3::Z * 0.02, l - Vec3::Z * 0.02, Some((Vec3::Z, Vec3::Z)));
        (k.rule, k.rule_half95, k.placement) = (Rule::PlaneBoth, Some(0.02), "hinge: planes".into());
        joints[knee] = Some(k);
        let mut reports: Vec<Option<JointReport>> = vec![None; t.segments.len()];
        reports[knee] = Some(JointReport {
            fit: Some(FitStats {
                frames_used: 600,
                singular_values: [0.0; 6],
                angles_deg: [wobble_deg, 50.0, 50.0, 50.0, 50.0, 50.0],
                rom_deg: 100.0,
                noise_deg: 0.5,
                threshold_deg: 1.0,
            }),
            ..Default::default()
        });
        let eqs = vec![(knee, turning(c, l, Vec3::Z, wobble_deg, jitter))];
        let moved = weigh_with_the_take(&t, &mut joints, &reports, &eqs, 120.0);
        (joints[knee].take(), moved)
    }

    #[test]
    fn a_hinge_the_take_turned_about_its_other_axes_moves_towards_the_takes_centre() {
        // a 4-degree wobble, well above the noise: part of the way to the truth (z = 0.02),
        // with a smaller stated half-width than the rule's
        let (k, moved) = weighed_knee(4.0, 0.002);
        let k = k.unwrap();
        assert!(moved);
        assert!(k.in_parent.z > 0.002 && k.in_parent.z < 0.02, "{:?}", k.in_parent);
        assert!((k.in_parent.z - k.in_child.z).abs() < 1e-12);
        assert!(k.rule_half95.unwrap() < 0.02, "{:?}", k.rule_half95);
        assert!(k.placement.contains("of the way to the take's own centre"), "{}", k.placement);
        assert_eq!(k.rule, Rule::PlaneBoth);
        // the centre moved k of the way (the placement says k to 2 decimals): 1 - k of its
        // neighbours' errors is left
        let moved_by: f64 =
            k.placement.split("moved ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
        assert!(moved_by > 0.1 && moved_by < 0.9, "{}", k.placement);
        assert!((k.carried_share - (1.0 - moved_by)).abs() <= 0.005, "{} vs {moved_by}", k.carried_share);
        // noisier positions: the take weighs less
        let (noisy, _) = weighed_knee(4.0, 0.008);
        let noisy = noisy.unwrap();
        assert!(noisy.in_parent.z > 0.0 && noisy.in_parent.z < k.in_parent.z, "{:?}", noisy.in_parent);
        assert!(noisy.rule_half95.unwrap() > k.rule_half95.unwrap());
    }

    #[test]
    fn a_hinge_turned_only_by_the_noise_keeps_the_rules_point() {
        // a 0.5-degree wobble (rms 0.35 degrees) under 0.5 degrees of noise per axis
        let (k, moved) = weighed_knee(0.5, 0.002);
        let k = k.unwrap();
        assert!(!moved);
        assert_eq!(k.in_parent, Vec3::new(0.0, -0.4, 0.0));
        assert_eq!(k.rule_half95, Some(0.02));
        assert_eq!(k.carried_share, 1.0);
        assert_eq!(k.placement, "hinge: planes");
    }

    #[test]
    fn a_hinge_whose_distal_joint_is_placed_from_the_data_keeps_its_plane() {
        let (t, [el, wr], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.0);
        let w = joints[wr].as_mut().unwrap();
        (w.placement, w.rule) = ("least squares (eq. 6)".into(), Rule::Data);
        let before = joints[el].clone();
        place_through_twist_children(&t, &mut joints, &[el], &eqs, 120.0, 2.5);
        assert_eq!(joints[el].as_ref().unwrap().in_child, before.as_ref().unwrap().in_child);
        assert_eq!(joints[el].as_ref().unwrap().rule_half95, None);
        // nor is a hinge moved that is not in the list placed by its proximal neighbour alone
        let (t, [el, _], mut joints, eqs) = arm_with_twisting_wrist(0.3, 0.012, 0.0);
        place_through_twist_children(&t, &mut joints, &[], &eqs, 120.0, 2.5);
        assert_eq!(joints[el].as_ref().unwrap().in_child, Vec3::ZERO);
    }

    /// A limb bone the gap test's least-squares centre makes more than three
    /// prior spreads longer or shorter than the skeleton's scale says is
    /// named; a plausible one, or a hinge whose parent is the root, is not.
    #[test]
    fn a_ball_that_makes_its_bone_implausible_is_named() {
        let t = Template::default_template();
        let idx = |n: &str| t.joint_index(n).unwrap();
        let prior = |a: &str, b: &str| (t.segments[idx(a)].prior.unwrap() - t.segments[idx(b)].prior.unwrap()).length();
        // a skeleton at 0.9 of the priors: the thigh, calf and upper arm
        let scale = 0.9;
        let chain = [("l_hip", "l_knee"), ("l_knee", "l_ankle"), ("l_shoulder", "l_elbow"), ("l_elbow", "l_wrist")];
        let build = |forearm_ratio: f64| {
            let mut joints: Vec<Option<JointCal>> = vec![None; t.segments.len()];
            for n in ["l_hip", "l_knee", "l_ankle", "l_shoulder", "l_elbow", "l_wrist"] {
                joints[idx(n)] = Some(joint(&t, idx(n), Vec3::ZERO, Vec3::ZERO, None));
            }
            for (a, b) in chain {
                let r = if b == "l_wrist" { forearm_ratio } else { scale };
                joints[idx(b)].as_mut().unwrap().in_parent = Vec3::new(0.0, -prior(a, b) * r, 0.0);
            }
            joints
        };
        let resolved = vec![true; t.segments.len()];
        let wr = idx("l_wrist");
        for (ratio, named) in [(0.9 * 1.6, true), (0.9 * 0.6, true), (0.9 * 1.3, false), (0.9 * 0.8, false)] {
            let joints = build(ratio);
            let got = implausible_balls(&t, &joints, &resolved, &[wr]);
            assert_eq!(got == vec![wr], named, "forearm at {ratio:.2} of its prior: {got:?}");
        }
        // the hip's bone starts at the root: not judged
        let mut joints = build(0.9);
        joints[idx("l_hip")].as_mut().unwrap().in_parent = Vec3::new(5.0, 0.0, 0.0);
        assert!(implausible_balls(&t, &joints, &resolved, &[idx("l_hip")]).is_empty());
        // an unplaced parent joint: not judged
        let mut unplaced = resolved.clone();
        unplaced[idx("l_elbow")] = false;
        assert!(implausible_balls(&t, &build(0.9 * 1.6), &unplaced, &[wr]).is_empty());
    }

    #[test]
    fn a_hinge_whose_axis_the_data_place_is_made_a_ball() {
        let t = Template::default_template();
        let knee = t.joint_index("l_knee").unwrap();
        let (c, l) = (Vec3::new(0.0, -0.4, 0.02), Vec3::new(0.01, 0.2, 0.0));
        for (wobble, opens) in [(2.0, true), (0.0, false)] {
            let ne = joint_frames(c, l, wobble);
            // the rule's point: 7 cm along the axis (z in both frames) from the true centre
            let mut j = joint(&t, knee, c + Vec3::Z * 0.07, l + Vec3::Z * 0.07, Some((Vec3::Z, Vec3::Z)));
            assert_eq!(hinge_opens_the_gap(&mut j, 0.0, &ne), opens, "wobble {wobble}");
            if opens {
                // the least-squares solution: the true centre, a ball
                assert!((j.in_parent - c).length() < 1e-6 && (j.in_child - l).length() < 1e-6, "{j:?}");
                assert!(j.kind == JointKind::Ball && j.axis.is_none() && j.placement.contains("open the gap"));
            } else {
                assert_eq!(j.kind, JointKind::Hinge);
            }
        }
    }

    #[test]
    fn a_clean_take_that_turned_the_axis_a_little_places_the_centre_by_eq_6() {
        let t = Template::default_template();
        let elbow = t.joint_index("l_elbow").unwrap();
        let (c, l) = (Vec3::new(0.0, -0.28, 0.02), Vec3::new(0.01, 0.15, 0.0));
        // the child sensor's position rounded to a take file's 1 um
        let frames = |wobble_deg: f64| {
            let mut ne = NormalEquations::ZERO;
            for k in 0..400 {
                let a = k as f64 * 0.05;
                let r = Mat3::from_rotation_z(40f64.to_radians() * a.sin())
                    * Mat3::from_rotation_x(wobble_deg.to_radians() * (2.7 * a).cos());
                let p = (c - r * l).to_array().map(|x| (x * 1e6).round() * 1e-6);
                ne.add(1.0, &Mat3::IDENTITY, Vec3::ZERO, &r, Vec3::from(p));
            }
            ne
        };
        // a wobble of 0.7 degrees (0.5 rms): the plane rule's point 6 mm along
        // the axis opens the gap to about 25 um, which the data do not explain
        let ne = frames(0.7);
        let mut j = joint(&t, elbow, c + Vec3::Z * 0.006, l + Vec3::Z * 0.006, Some((Vec3::Z, Vec3::Z)));
        assert!(hinge_opens_the_gap(&mut j, 0.0, &ne), "{}", j.placement);
        assert!((j.in_parent - c).length() < 1e-5 && j.kind == JointKind::Ball, "{j:?}");
        // the rule's point at the true centre: only the rounding, still a hinge
        let mut j = joint(&t, elbow, c, l, Some((Vec3::Z, Vec3::Z)));
        assert!(!hinge_opens_the_gap(&mut j, 0.0, &ne), "{}", j.placement);
        // no wobble: the axis is not seen, a hinge wherever the rule puts it
        let mut j = joint(&t, elbow, c + Vec3::Z * 0.006, l + Vec3::Z * 0.006, Some((Vec3::Z, Vec3::Z)));
        assert!(!hinge_opens_the_gap(&mut j, 0.0, &frames(0.0)), "{}", j.placement);
    }

    #[test]
    fn the_hinge_rounds_keep_a_hinge_the_take_placed_where_the_take_put_it() {
        let (t, [hip, knee, _], mut joints, mut resolved) = leg();
        let (c, l) = (Vec3::new(0.0, -0.4, 0.02), Vec3::new(0.01, 0.2, 0.0));
        // the hip 5 cm off the knee's plane along the axis: the plane rule would move the knee
        joints[hip].as_mut().unwrap().in_child = c + Vec3::new(0.0, 0.4, 0.05);
        joints[knee] = Some(joint(&t, knee, c + Vec3::Z * 0.07, l + Vec3::Z * 0.07, Some((Vec3::Z, Vec3::Z))));
        let left = place_hinges(&t, &mut joints, &mut resolved, vec![(knee, joint_frames(c, l, 2.0))], &[]);
        assert!(left.twist_only.is_empty() && left.proximal_only.is_empty() && resolved[knee]);
        let k = joints[knee].as_ref().unwrap();
        assert_eq!(k.kind, JointKind::Ball, "{}", k.placement);
        assert!((k.in_parent - c).length() < 1e-6, "{:?}", k.in_parent);
    }

    #[test]
    fn a_chain_is_reported_bent_only_when_its_ends_stay_closer_than_its_length() {
        let t = Template::default_template();
        let ch = &t.chains[0];
        let mut straight: Vec<f64> = (0..100).map(|f| 0.50 - 0.0004 * f as f64).collect();
        assert!(chain_fold_warning(&t, ch, &mut straight, 0.50).is_none());
        let mut bent: Vec<f64> = (0..100).map(|f| if f < 10 { 0.50 } else { 0.40 }).collect();
        let w = chain_fold_warning(&t, ch, &mut bent, 0.50).expect("a bent chain");
        assert!(w.contains("80 %"), "{w}");
        assert!(chain_fold_warning(&t, ch, &mut [], 0.5).is_none());
    }

    #[test]
    fn the_reference_samples_give_points_in_a_sensors_frame() {
        let t = Template::default_template();
        let labels: Vec<String> = t.sensors().into_iter().map(String::from).collect();
        let n = labels.len();
        let r = Mat3::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let positions = vec![Vec3::new(1.0, 2.0, 3.0); n];
        let take = Take::new(labels, 60.0, positions, vec![r; n], "mem").unwrap();
        let sensor: Vec<Option<usize>> =
            t.segments.iter().map(|s| s.sensor.as_ref().and_then(|l| take.sensor_index(l))).collect();
        let priors = Similarity { s: 2.0, r: Mat3::IDENTITY, t: Vec3::new(0.0, 0.0, 1.0) };
        let at = AtReference::new(&take, &sensor, 0, priors);
        // world (1, 3, 3) is one unit along world y from the sensor: its local x
        let p = at.local(0, Vec3::new(1.0, 3.0, 3.0)).unwrap();
        assert!((p - Vec3::X).length() < 1e-12, "{p:?}");
        // a prior is scaled and moved before: 2 * (0.5, 0.5, 1) + (0, 0, 1) = (1, 1, 3)
        let q = at.prior_in(0, Vec3::new(0.5, 0.5, 1.0)).unwrap();
        assert!((q - Vec3::new(-1.0, 0.0, 0.0)).length() < 1e-12, "{q:?}");
    }
}
