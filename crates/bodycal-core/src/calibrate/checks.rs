//! Mistakes that give wrong numbers, caught before anything is solved
//! (docs/formats.md, "Checks before solving"). Each is an error whose
//! message says the finding, the fix and the option that overrides it:
//! - quaternion order: rotations read scalar first that fit the joints far
//!   better read scalar last ([`check_quaternion_order`]; overridden by an
//!   explicit `⟨quaternion_order⟩`);
//! - units: a body that spans less than 0.5 m or more than 3 m in the given
//!   units ([`check_units`]; `⟨accept⟩ units`);
//! - up axis: `⟨up⟩ auto` (the default) finds the axis along which the upper
//!   sensors (head, chest) sit above the lower ones (feet, pelvis) in most
//!   frames (+y when the take has none of them); an explicit axis the take disagrees with is refused
//!   ([`resolve_up`]; `⟨accept⟩ up`).

use crate::calibrate::lstsq::{self, FrameSelection};
use crate::calibrate::topology;
use crate::error::{Error, Result};
use crate::maths::{Mat3, Quat, Vec3};
use crate::options::{Accept, Choice, QuaternionOrder, Up};
use crate::subject::template::Template;
use crate::take::{Take, Units};

/// Frames sampled (evenly) by the quaternion-order check.
const ORDER_FRAMES: usize = 400;
/// The other order fits "far better" when its score is below this fraction
/// of the score as read... (a two-sensor arm misread scores 0.52 of its
/// own order's score, the bundled recordings in their own order 0.08-0.15 the other's)
const ORDER_RATIO: f64 = 0.6;
/// ... and at least this much lower (m).
const ORDER_MARGIN: f64 = 0.005;

/// How well a take's rotations fit joints, as read and in the other order.
#[derive(Clone, Copy, Debug)]
pub struct OrderFinding {
    /// Median over sensors of the rms joint gap (m) to the sensor's best
    /// partner (seed eq. 6 fitted for every pair), quaternions as read.
    pub as_read: f64,
    /// The same with every quaternion's components read in the other order.
    pub other: f64,
    /// Frames sampled.
    pub frames: usize,
}

impl OrderFinding {
    /// True when the other order fits far better.
    pub fn other_is_far_better(&self) -> bool {
        self.other < ORDER_RATIO * self.as_read && self.as_read - self.other > ORDER_MARGIN
    }
}

/// The rotation whose quaternion is `R`'s read in the other order: the
/// components `(a, b, c, d)` read as `(w, x, y, z)` are taken for
/// `(x, y, z, w)`, the scalar-last quaternion `(d, a, b, c)`.
fn other_order(r: &Mat3) -> Mat3 {
    let q = crate::maths::quat_from_mat(r);
    Mat3::from_quat(Quat::from_xyzw(q.w, q.x, q.y, q.z).normalize())
}

/// Median over sensors of the best pair's rms gap (m); `None` with fewer
/// than two sensors that have a fitted partner.
fn order_score(take: &Take) -> Option<f64> {
    let s = take.n_sensors();
    let pairs: Vec<(usize, usize)> = (0..s).flat_map(|a| (a + 1..s).map(move |b| (a, b))).collect();
    let normal = lstsq::accumulate(take, &pairs, &FrameSelection { stride: 1, ..Default::default() });
    let mut best = vec![f64::INFINITY; s];
    for (&(a, b), ne) in pairs.iter().zip(&normal) {
        let fit = topology::fit_pair(a, b, ne);
        // a joint is within a body's reach of both sensors
        if fit.rms_gap.is_finite() && fit.lengths < 2.0 {
            best[a] = best[a].min(fit.rms_gap);
            best[b] = best[b].min(fit.rms_gap);
        }
    }
    let mut v: Vec<f64> = best.into_iter().filter(|g| g.is_finite()).collect();
    (v.len() >= 2).then(|| crate::maths::stats::quantile(&mut v, 0.5))
}

/// Fits the joints of every sensor pair on up to 400 evenly spaced frames
/// with the rotations as read and in the other quaternion order; `None`
/// when the take has too few sensors or frames to tell.
pub fn quaternion_order_finding(take: &Take) -> Option<OrderFinding> {
    let n = take.frames.min(ORDER_FRAMES);
    if take.n_sensors() < 2 || n < 20 {
        return None;
    }
    let s = take.n_sensors();
    let rows: Vec<usize> = (0..n).map(|k| k * take.frames / n).collect();
    let mut positions = Vec::with_capacity(n * s);
    let mut quats = Vec::with_capacity(n * s);
    for &f in &rows {
        for i in 0..s {
            positions.push(take.position(f, i));
            quats.push(take.quats[take.idx(f, i)]);
        }
    }
    let sample = take.with_samples(take.sensors.clone(), n, positions, quats);
    let as_read = order_score(&sample)?;
    let other_rot = sample
        .quats
        .iter()
        .map(|q| if q.is_nan() { *q } else { crate::take::orthonormal_quat(&other_order(&Mat3::from_quat(*q))) })
        .collect();
    let other = order_score(&Take { quats: other_rot, ..sample })?;
    Some(OrderFinding { as_read, other, frames: n })
}

/// Refuses a take read from scalar-first quaternions whose rotations fit the
/// joints far better in the other order, unless the order was given.
pub fn check_quaternion_order(take: &Take, given: Option<QuaternionOrder>) -> Result<()> {
    if given.is_some() {
        return Ok(());
    }
    let Some(f) = quaternion_order_finding(take) else { return Ok(()) };
    if !f.other_is_far_better() {
        return Ok(());
    }
    Err(Error::take(
        take.origin.clone(),
        format!(
            "the quaternions look scalar-last (x, y, z, w), as scipy's Rotation.as_quat() writes them: read as (w, x, y, z) the sensors' joints fit with a median rms gap of {:.1} mm, read as (x, y, z, w) with {:.1} mm ({} frames sampled); pass ⟨quaternion_order⟩ xyzw to read them scalar last, or ⟨quaternion_order⟩ wxyz if they really are scalar first",
            f.as_read * 1e3,
            f.other * 1e3,
            f.frames
        ),
    ))
}

/// [`crate::io::read_recording`], then the quaternion order of a take read
/// from quaternions whose order the file does not state
/// ([`check_quaternion_order`]).
pub fn read_checked(
    path: &std::path::Path,
    opts: &crate::io::ReadOptions,
    template: &Template,
    column_map: Option<&std::path::Path>,
) -> Result<(Take, crate::io::RecordingInfo)> {
    let (take, info) = crate::io::read_recording(path, opts, template, column_map)?;
    if info.quaternions {
        check_quaternion_order(&take, opts.quaternion_order)?;
    }
    Ok((take, info))
}

/// The body's size: the median over up to 200 evenly spaced frames of the
/// largest distance between two present sensors (m); `None` when no frame
/// has two sensors.
pub fn body_span(take: &Take) -> Option<f64> {
    let step = (take.frames / 200).max(1);
    let mut spreads = Vec::new();
    for f in (0..take.frames).step_by(step) {
        let pts: Vec<Vec3> =
            (0..take.n_sensors()).filter(|&s| take.is_valid(f, s)).map(|s| take.position(f, s)).collect();
        if pts.len() < 2 {
            continue;
        }
        let mut m: f64 = 0.0;
        for (k, a) in pts.iter().enumerate() {
            for b in &pts[k + 1..] {
                m = m.max((*a - *b).length());
            }
        }
        spreads.push(m);
    }
    (!spreads.is_empty()).then(|| crate::maths::stats::quantile(&mut spreads, 0.5))
}

/// The H-Anim height (m, +y up) of the joint at the top of each sensor's
/// segment: the segment's `prior` (the root's `root_prior`), from `template`
/// or, for a label of the default layout, from the default template.
fn prior_points(labels: &[String], template: &Template) -> Vec<Option<Vec3>> {
    let default = Template::default_template();
    let point = |t: &Template, label: &str| -> Option<Vec3> {
        let seg = t.segments.iter().find(|g| g.sensor.as_deref() == Some(label))?;
        if seg.parent.is_none() {
            t.root_prior
        } else {
            seg.prior
        }
    };
    labels.iter().map(|l| point(template, l).or_else(|| point(&default, l))).collect()
}

/// The largest distance between the priors of `points`.
fn prior_span(points: &[Option<Vec3>]) -> Option<f64> {
    let p: Vec<Vec3> = points.iter().flatten().copied().collect();
    let mut m: Option<f64> = None;
    for (k, a) in p.iter().enumerate() {
        for b in &p[k + 1..] {
            m = Some(m.unwrap_or(0.0).max((*a - *b).length()));
        }
    }
    m
}

/// A whole body spans at least this (m) in most frames...
pub const MIN_BODY_SPAN: f64 = 0.5;
/// ... and at most this.
pub const MAX_BODY_SPAN: f64 = 3.0;

/// The spans a take of `template`'s sensors may have (m): 0.5-3 m for a
/// whole body; a partial skeleton's lower bound is 0.5 m times its share of
/// the default skeleton's size (both from the templates' priors); without
/// priors, 0.1 m.
pub fn span_bounds(take: &Take, template: &Template) -> (f64, f64) {
    let whole = Template::default_template();
    let labels: Vec<String> = whole.sensors().iter().map(|s| s.to_string()).collect();
    let full = prior_span(&prior_points(&labels, &whole)).unwrap_or(1.0);
    let low = match prior_span(&prior_points(&take.sensors, template)) {
        Some(s) if s > 0.0 => MIN_BODY_SPAN * (s / full).min(1.0),
        _ => 0.1,
    };
    (low, MAX_BODY_SPAN)
}

/// What is wrong with the take's size in the units it was read in, if
/// anything: the message of [`check_units`] without its override.
pub fn units_finding(take: &Take, template: &Template, units: Units) -> Option<String> {
    let span = body_span(take)?;
    let (low, high) = span_bounds(take, template);
    if (low..=high).contains(&span) {
        return None;
    }
    // the number as written in the file, and the units that make it a body
    let written = span / units.scale();
    let fits: Vec<String> = [Units::M, Units::Cm, Units::Mm, Units::In]
        .into_iter()
        .filter(|u| *u != units && (low..=high).contains(&(written * u.scale())))
        .map(|u| format!("{} (⟨units⟩ {})", unit_words(u), u.name()))
        .collect();
    let guess = if fits.is_empty() {
        "check ⟨units⟩".to_string()
    } else {
        format!("the file may be in {}", fits.join(" or "))
    };
    let partial =
        if low < MIN_BODY_SPAN { format!(" (this template's sensors: {low:.2}-{high} m)") } else { String::new() };
    let shown = if span < 0.1 { format!("{:.1} mm", span * 1e3) } else { format!("{span:.2} m") };
    Some(format!(
        "{}: read in {}, the sensors span {shown} (median over frames of the largest distance between two sensors): a body spans {MIN_BODY_SPAN}-{MAX_BODY_SPAN} m{partial}; {guess}",
        take.origin,
        unit_words(units),
    ))
}

fn unit_words(u: Units) -> &'static str {
    match u {
        Units::M => "metres",
        Units::Cm => "centimetres",
        Units::Mm => "millimetres",
        Units::In => "inches",
    }
}

/// Refuses a take whose size is not a body's in its units, unless `accept`
/// holds [`Accept::Units`].
pub fn check_units(take: &Take, template: &Template, units: Units, accept: &[Accept]) -> Result<()> {
    match units_finding(take, template, units) {
        Some(m) if !accept.contains(&Accept::Units) => {
            Err(Error::InvalidInput(format!("{m}; if this size is right, pass ⟨accept⟩ units")))
        }
        _ => Ok(()),
    }
}

/// Words of segment names and sensor labels that place a sensor on the head
/// or chest (upper) or on a foot or the pelvis (lower).
const UPPER_WORDS: [&str; 6] = ["skull", "head", "chest", "thorax", "sternum", "torso"];
const LOWER_WORDS: [&str; 5] = ["foot", "feet", "toe", "pelvis", "sacrum"];
/// The share of frames in which one axis must win for `auto` to decide.
const UP_SHARE: f64 = 0.6;
/// Frames sampled (evenly) by the up check.
const UP_FRAMES: usize = 1000;

/// Which axis the take says is up.
#[derive(Clone, Debug)]
pub struct UpFinding {
    /// The axis, when it wins in at least 60 % of the usable frames.
    pub axis: Option<Up>,
    /// The winning axis (decided or not) and its share of the usable frames.
    pub best: Option<(Up, f64)>,
    /// Frames with an upper and a lower sensor present.
    pub frames: usize,
    /// Upper and lower sensors compared.
    pub upper: Vec<String>,
    pub lower: Vec<String>,
}

/// The axis along which the head and chest sensors sit above the feet and
/// pelvis sensors in most frames: per frame the sum of the unit vectors from
/// each lower sensor to each upper one votes for its dominant signed axis.
/// A sensor is upper or lower by the words of its segment's name or its
/// label (`skull`, `chest`, `l_foot`, `pelvis`, ...).
pub fn detect_up(take: &Take, template: &Template) -> UpFinding {
    let words = |i: usize| -> String {
        let label = &take.sensors[i];
        let seg = template.segments.iter().find(|g| g.sensor.as_deref() == Some(label.as_str()));
        format!("{} {}", label, seg.map_or("", |g| g.name.as_str())).to_ascii_lowercase()
    };
    let is = |i: usize, list: &[&str]| list.iter().any(|w| words(i).contains(w));
    let s = take.n_sensors();
    let upper_i: Vec<usize> = (0..s).filter(|&i| is(i, &UPPER_WORDS)).collect();
    let lower_i: Vec<usize> = (0..s).filter(|&i| !is(i, &UPPER_WORDS) && is(i, &LOWER_WORDS)).collect();
    let pairs: Vec<(usize, usize)> = upper_i.iter().flat_map(|&a| lower_i.iter().map(move |&b| (a, b))).collect();
    let upper: Vec<String> = upper_i.iter().map(|&i| take.sensors[i].clone()).collect();
    let lower: Vec<String> = lower_i.iter().map(|&i| take.sensors[i].clone()).collect();
    let mut votes = [0usize; 6];
    let mut used = 0;
    let n = take.frames.min(UP_FRAMES);
    for k in 0..n {
        let f = k * take.frames / n.max(1);
        let mut v = Vec3::ZERO;
        for &(a, b) in &pairs {
            if take.is_valid(f, a) && take.is_valid(f, b) {
                let d = take.position(f, a) - take.position(f, b);
                if d.length() > 0.0 {
                    v += d.normalize();
                }
            }
        }
        if v.length() == 0.0 || !v.is_finite() {
            continue;
        }
        used += 1;
        let k = (0..6).max_by(|&i, &j| Up::AXES[i].vector().dot(v).total_cmp(&Up::AXES[j].vector().dot(v)));
        votes[k.expect("six axes")] += 1;
    }
    let best = (0..6).max_by_key(|&i| (votes[i], std::cmp::Reverse(i))).filter(|_| used > 0);
    let best = best.map(|i| (Up::AXES[i], votes[i] as f64 / used as f64));
    let axis = best.filter(|&(_, share)| used >= 10.min(take.frames) && share >= UP_SHARE).map(|(a, _)| a);
    UpFinding { axis, best, frames: used, upper, lower }
}

/// The up axis resolved, and how it was found (one line for the summary).
#[derive(Clone, Debug)]
pub struct ResolvedUp {
    pub up: Up,
    /// Found from the take (`auto`), rather than given.
    pub auto: bool,
    pub note: String,
}

impl ResolvedUp {
    pub fn vector(&self) -> Vec3 {
        self.up.vector()
    }
}

fn list(v: &[String]) -> String {
    if v.len() <= 3 {
        v.join(", ")
    } else {
        format!("{}, ...", v[..3].join(", "))
    }
}

/// `⟨up⟩` resolved: `auto` is [`detect_up`]'s axis (+y when the take does
/// not tell); an explicit axis is refused when the take decides on another,
/// unless `accept` holds [`Accept::Up`].
pub fn resolve_up(take: &Take, template: &Template, requested: Up, accept: &[Accept]) -> Result<ResolvedUp> {
    let found = detect_up(take, template);
    let evidence = |axis: Up, share: f64| {
        format!(
            "the head and chest sensors ({}) sit above the feet and pelvis sensors ({}) along {axis} in {:.0} % of {} frames",
            list(&found.upper),
            list(&found.lower),
            share * 100.0,
            found.frames
        )
    };
    match (requested, found.axis) {
        (Up::Auto, Some(axis)) => {
            let share = found.best.map_or(0.0, |b| b.1);
            Ok(ResolvedUp { up: axis, auto: true, note: format!("up {axis} (auto: {})", evidence(axis, share)) })
        }
        (Up::Auto, None) => {
            let why = match found.best {
                _ if found.upper.is_empty() || found.lower.is_empty() => {
                    "the template names no head or chest sensor, or no foot or pelvis sensor, to compare".to_string()
                }
                Some((axis, share)) => format!(
                    "no axis wins in {:.0} % of frames; the best, {axis}, in {:.0} % of {}",
                    UP_SHARE * 100.0,
                    share * 100.0,
                    found.frames
                ),
                None => "no frame has an upper and a lower sensor".to_string(),
            };
            Ok(ResolvedUp {
                up: Up::PosY,
                auto: true,
                note: format!("up +y (auto could not tell: {why}; pass ⟨up⟩ to say)"),
            })
        }
        (given, Some(axis)) if axis != given && !accept.contains(&Accept::Up) => {
            let share = found.best.map_or(0.0, |b| b.1);
            Err(Error::InvalidInput(format!(
                "{}: ⟨up⟩ {given} disagrees with the take: {}; leave ⟨up⟩ out (auto) or pass ⟨up⟩ {axis}; to keep {given}, pass ⟨accept⟩ up",
                take.origin,
                evidence(axis, share)
            )))
        }
        (given, _) => Ok(ResolvedUp { up: given, auto: false, note: format!("up {given} (given)") }),
    }
}

/// The checks of a take before it is calibrated: its size in `units`, then
/// the up axis; the resolved axis.
pub fn before_calibration(
    take: &Take,
    template: &Template,
    units: Units,
    up: Up,
    accept: &[Accept],
) -> Result<ResolvedUp> {
    check_units(take, template, units, accept)?;
    resolve_up(take, template, up, accept)
}

/// `⟨accept⟩`'s values from their spellings.
pub fn parse_accept<S: AsRef<str>>(names: &[S]) -> Result<Vec<Accept>> {
    names.iter().map(|n| Accept::parse(n.as_ref())).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::{read_recording, ReadOptions};
    use std::path::PathBuf;

    fn data(rel: &str) -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(rel)
    }

    fn read(file: &str, template: &str, column_map: Option<&str>) -> (Take, Template) {
        let t = Template::from_file(&data(template)).unwrap();
        let map = column_map.map(PathBuf::from);
        let (take, _) = read_recording(&data(file), &ReadOptions::default(), &t, map.as_deref()).unwrap();
        (take, t)
    }

    /// The real recordings' rotations (marker clusters, SteamVR trackers read
    /// in their own order by the column map) are not taken for the other order.
    #[test]
    fn real_takes_keep_their_quaternion_order() {
        for (file, template, map) in [
            ("c3d/kineticstoolkit/kinematics_racing_full.c3d", "templates/racing_arm.toml", None),
            ("c3d/kineticstoolkit/kinematics_basket_sprint_1300_900.c3d", "templates/basket_arm.toml", None),
            ("tracker6dof/vr-trackers/000_tracker_data_record.csv", "templates/vr_wrist.toml", Some("vr-trackers")),
        ] {
            let (take, _) = read(file, template, map);
            let f = quaternion_order_finding(&take).expect("a finding");
            assert!(!f.other_is_far_better(), "{file}: {f:?}");
            assert!(f.as_read < f.other, "{file}: {f:?}");
            // the same take with its quaternions read in the other order is refused
            // what reading the take's quaternions written scalar last as
            // scalar first gives: (x, y, z, w) taken for (w, x, y, z)
            let misread = |r: &Mat3| {
                let q = crate::maths::quat_from_mat(r);
                Mat3::from_quat(Quat::from_xyzw(q.y, q.z, q.w, q.x))
            };
            let other = Take {
                quats: take
                    .quats
                    .iter()
                    .map(
                        |q| if q.is_nan() { *q } else { crate::take::orthonormal_quat(&misread(&Mat3::from_quat(*q))) },
                    )
                    .collect(),
                ..take.clone()
            };
            let e = check_quaternion_order(&other, None).unwrap_err().to_string();
            assert!(e.contains("look scalar-last"), "{file}: {e}");
            assert!(check_quaternion_order(&other, Some(QuaternionOrder::Wxyz)).is_ok());
        }
    }

    /// A partial skeleton's size bound scales with its template; the bundled
    /// arm recordings pass, and the same arm read as millimetres does not.
    #[test]
    fn units_bounds_follow_the_template() {
        let (take, t) =
            read("c3d/kineticstoolkit/kinematics_basket_sprint_1300_900.c3d", "templates/basket_arm.toml", None);
        let (low, high) = span_bounds(&take, &t);
        assert!(low < 0.15 && high == MAX_BODY_SPAN, "{low} {high}");
        assert!(units_finding(&take, &t, Units::M).is_none());
        let small = Take { positions: take.positions.iter().map(|p| *p * 1e-3).collect(), ..take.clone() };
        let m = units_finding(&small, &t, Units::Mm).expect("too small");
        assert!(m.contains("the file may be in metres (⟨units⟩ m)"), "{m}");
        assert!(check_units(&small, &t, Units::Mm, &[Accept::Units]).is_ok());
        let default = Template::default_template();
        let whole = Take { sensors: default.sensors().iter().map(|s| s.to_string()).collect(), ..Take::clone(&take) };
        assert!((span_bounds(&whole, &default).0 - MIN_BODY_SPAN).abs() < 1e-12);
    }
}
