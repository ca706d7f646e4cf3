//! Functional joint centres checked against anatomical landmarks.
//!
//! A marker recording may carry anatomical landmarks beside the clusters:
//! palpated skin markers (a lateral epicondyle) or points reconstructed
//! relative to a cluster from a probing trial (kineticstoolkit's
//! `MedialEpicondyleR`, `RadialStyloidR`, ...; [`probe_tips`] reproduces
//! them). The anatomical centre of a joint is the midpoint of two landmarks
//! (ISB: the epicondyles for the elbow, the styloids for the wrist), or one
//! landmark alone; the functional centre of a calibration is the midpoint of
//! its two sides' predictions `p + R c` (parent) and `p + R l` (child), on
//! the take as the calibration sees it ([`crate::calibrate::Calibration::prepare`]: outliers
//! removed, soft-tissue offsets compensated). Per frame:
//! - the 3-D distance between the two centres, and its components along the
//!   landmark line (towards landmark `a`), along the segment ("distal": from
//!   the parent's proximal joint towards the anatomical centre, made
//!   perpendicular to the landmark line) and along the third direction
//!   (`a` × distal; for a right arm with `a` the lateral landmark: anterior);
//! - the functional axis: a hinge's axis, otherwise the least-determined
//!   direction of eq. (6) (on real elbows and wrists within about 1° of the
//!   dominant axis of the relative rotation: the flexion axis); the distance
//!   of the anatomical centre from that line through the functional centre,
//!   the offset of the functional centre along it (positive towards landmark
//!   `a`), and the angle between the axis and the landmark line;
//! - the gap between the two sides' predictions.
//!
//! Medians over the frames, with 95 % confidence intervals from a block
//! bootstrap over frames (blocks of one second, [`crate::maths::rng::Rng`] with
//! fixed seeds, so the intervals are reproducible): each replicate draws
//! whole blocks with replacement, **recalibrates** on them with the same
//! options and takes the medians over the drawn frames, so the intervals
//! include the uncertainty of the fit, not only the frame-to-frame scatter.
//! The landmarks' scatter in the segment frames (how far a landmark moves
//! relative to a cluster over the take) shows skin and cluster motion; a
//! point reconstructed relative to a cluster does not move in that
//! cluster's frame at all.

use crate::calibrate::lstsq::{self, FrameSelection, Spectrum};
use crate::calibrate::{calibrate, CalibrateOptions, JointFit};
use crate::error::{Error, Result};
use crate::io::c3d::MarkerRecording;
use crate::maths::geometry::kabsch;
use crate::maths::stats::quantile;
use crate::maths::{Mat3, Vec3};
use crate::subject::template::Template;
use crate::subject::{JointKind, Subject};
use crate::take::Take;
use rayon::prelude::*;

/// A joint and the landmark markers of its anatomical centre: the midpoint
/// of `a` and `b`, or the single landmark `a` (`b` = `None`; then the
/// distance from the functional axis is the telling number).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LandmarkPair {
    pub joint: String,
    pub a: String,
    pub b: Option<String>,
}

/// Marker names for a message: all of them, comma-separated (at most 80,
/// then how many more).
fn list_names(labels: &[String]) -> String {
    const MAX: usize = 80;
    let shown: Vec<&str> = labels.iter().take(MAX).map(String::as_str).collect();
    match labels.len() {
        0 => "none".into(),
        n if n > MAX => format!("{}, and {} more", shown.join(", "), n - MAX),
        _ => shown.join(", "),
    }
}

impl LandmarkPair {
    /// Parses `JOINT=A,B` (e.g. `r_elbow=LateralEpicondyleR,MedialEpicondyleR`) or `JOINT=A`.
    pub fn parse(s: &str) -> std::result::Result<LandmarkPair, String> {
        let bad = || {
            format!(
                "{s:?}: expected JOINT=MARKER_A,MARKER_B or JOINT=MARKER \
                 (e.g. r_elbow=LateralEpicondyleR,MedialEpicondyleR)"
            )
        };
        let (joint, markers) = s.split_once('=').ok_or_else(bad)?;
        let (a, b) = match markers.split_once(',') {
            Some((a, b)) => (a.trim(), Some(b.trim())),
            None => (markers.trim(), None),
        };
        let joint = joint.trim();
        if joint.is_empty() || a.is_empty() || b.is_some_and(|b| b.is_empty() || b.contains(',') || b == a) {
            return Err(bad());
        }
        Ok(LandmarkPair { joint: joint.into(), a: a.into(), b: b.map(String::from) })
    }

    /// `A+B`, or `A`.
    pub fn label(&self) -> String {
        match &self.b {
            Some(b) => format!("{}+{b}", self.a),
            None => self.a.clone(),
        }
    }
}

/// A calibration to check: a label for the tables and its options.
#[derive(Clone, Debug)]
pub struct Fit {
    pub label: String,
    pub options: CalibrateOptions,
}

/// bodycal's calibration with `base`, the same without the soft-tissue
/// refit, and the seed's plain fit of eq. (6) (`base` with classification,
/// outlier rejection and soft tissue off).
pub fn standard_fits(base: &CalibrateOptions) -> Vec<Fit> {
    vec![
        Fit { label: "bodycal".into(), options: base.clone() },
        Fit {
            label: "bodycal, no soft tissue".into(),
            options: CalibrateOptions { soft_tissue: false, ..base.clone() },
        },
        Fit {
            label: "plain eq. (6)".into(),
            options: CalibrateOptions {
                classify: false,
                robust: false,
                offsets: crate::calibrate::Offsets::Off,
                soft_tissue: false,
                joint_fit: JointFit::Squares,
                ..base.clone()
            },
        },
    ]
}

#[derive(Clone, Debug)]
pub struct CheckOptions {
    /// Bootstrap replicates (0 = no intervals).
    pub replicates: usize,
    /// Seed of the bootstrap's random source.
    pub seed: u64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions { replicates: 200, seed: 0x1A4D }
    }
}

/// A median over frames and its bootstrap 95 % interval (NaN without replicates).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    pub median: f64,
    pub lo: f64,
    pub hi: f64,
}

impl Interval {
    pub fn contains_median(&self) -> bool {
        self.lo <= self.median && self.median <= self.hi
    }
}

/// Where the functional axis of a check comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AxisSource {
    /// The calibration's hinge axis.
    Hinge,
    /// The least-determined direction of eq. (6) (the joint is not a hinge).
    LeastDetermined,
}

/// One joint of one calibration against its landmarks. Lengths in metres.
#[derive(Clone, Debug)]
pub struct JointCheck {
    pub fit: String,
    pub joint: String,
    pub landmarks: LandmarkPair,
    pub kind: JointKind,
    /// Frames with both sensors and the landmarks.
    pub frames: usize,
    /// 3-D distance between the functional and the anatomical centre.
    pub distance: Interval,
    /// Distance of the anatomical centre from the functional axis line.
    pub from_axis: Interval,
    /// Offset of the functional centre along the axis (positive towards landmark `a`).
    pub along_axis: Interval,
    pub axis_source: AxisSource,
    /// Angle between the functional axis and the landmark line `b -> a`
    /// (degrees, 0..90; NaN for a single landmark).
    pub axis_angle_deg: Interval,
    /// Functional minus anatomical centre along (the landmark line towards
    /// `a`, or for a single landmark the axis oriented towards it; distal;
    /// the first × distal).
    pub components: [Interval; 3],
    /// Rms distance between the parent-side and child-side predictions.
    pub rms_gap: f64,
    /// The calibration's joint vectors (parent / child sensor frame).
    pub in_parent: Vec3,
    pub in_child: Vec3,
    /// The functional axis in the parent sensor frame (unit).
    pub axis: Vec3,
}

/// How much a landmark (or the midpoint of a pair) moves in a segment's sensor frame.
#[derive(Clone, Debug)]
pub struct Spread {
    pub landmark: String,
    pub segment: String,
    /// Frames where both are present.
    pub frames: usize,
    /// Rms distance from its mean position in the segment frame (m).
    pub rms: f64,
    /// 95th percentile of that distance (m).
    pub p95: f64,
}

#[derive(Clone, Debug)]
pub struct LandmarkReport {
    pub origin: String,
    /// Per fit, per joint (fit-major).
    pub checks: Vec<JointCheck>,
    /// Per joint: its landmarks and their midpoint in the parent and child segment frames.
    pub spreads: Vec<Spread>,
    pub replicates: usize,
    /// Replicates whose recalibration failed (left out of the intervals).
    pub failed_replicates: usize,
    /// Frames per bootstrap block.
    pub block: usize,
}

impl LandmarkReport {
    /// The check of `joint` by the fit labelled `fit`.
    pub fn get(&self, fit: &str, joint: &str) -> Option<&JointCheck> {
        self.checks.iter().find(|c| c.fit == fit && c.joint == joint)
    }
}

/// Per-frame values of one joint.
#[derive(Clone, Copy, Debug)]
struct FrameValues {
    distance: f64,
    from_axis: f64,
    along_axis: f64,
    angle_deg: f64,
    comp: [f64; 3],
    gap2: f64,
}

/// What a joint check needs of the template and the markers, resolved once.
struct Resolved {
    pair: LandmarkPair,
    /// Segment index of the joint's child (the joint is `cal.joints[child]`).
    child: usize,
    parent: usize,
    marker_a: usize,
    marker_b: Option<usize>,
}

impl Resolved {
    fn at(&self, m: &MarkerView, k: usize) -> (Vec3, Option<Vec3>) {
        (m.point(k, self.marker_a), self.marker_b.map(|b| m.point(k, b)))
    }
}

/// The markers at a list of frames (all frames, or a bootstrap replicate's).
struct MarkerView<'a> {
    rec: &'a MarkerRecording,
    frames: &'a [usize],
}

impl MarkerView<'_> {
    fn point(&self, k: usize, m: usize) -> Vec3 {
        self.rec.point(self.frames[k], m)
    }
}

/// One trial of a recording as `read_recording` gives it: the take, every
/// marker, and the cluster fits.
#[derive(Clone, Copy)]
pub struct Trial<'a> {
    pub take: &'a Take,
    pub markers: &'a MarkerRecording,
    pub clusters: &'a [crate::io::cluster::ClusterFit],
}

/// A landmark carried over from another trial ([`carry_landmarks`]).
#[derive(Clone, Debug)]
pub struct Carried {
    pub landmark: String,
    /// The segment whose cluster carries it.
    pub segment: String,
    /// Its rms scatter (m) in that cluster's frame over the source trial.
    pub scatter: f64,
    /// Frames of the source trial it is averaged over.
    pub frames: usize,
    /// Rms difference (m) of the cluster's reference shape between the two trials.
    pub shape_difference: f64,
}

/// A landmark moving more than this (rms, m) in its best cluster's frame is
/// not a point of that cluster and is not carried over.
pub const MAX_CARRY_SCATTER: f64 = 2e-3;
/// A cluster whose reference shape differs by more than this (rms, m)
/// between the trials is not the same cluster (markers moved or renamed).
pub const MAX_SHAPE_DIFFERENCE: f64 = 1e-3;

/// The landmarks of `pairs` that `target.markers` lacks, taken from `source`
/// (another trial with the same marker clusters, e.g. a static or probing
/// trial, or a trial whose landmarks were reconstructed): each is the point
/// fixed in the cluster frame where it moves least in the source (its mean
/// there; at most [`MAX_CARRY_SCATTER`] rms), placed in every frame of the
/// target from that cluster's pose (missing where the cluster is). The
/// cluster frames of the two trials agree because a cluster's frame comes
/// from its reference shape alone (`cluster.rs`); the shapes are checked
/// ([`MAX_SHAPE_DIFFERENCE`]). The carried points are appended to `markers`
/// (a copy of the target's), which `check` then reads like any landmark.
pub fn carry_landmarks(
    target: Trial<'_>,
    source: Trial<'_>,
    template: &Template,
    pairs: &[LandmarkPair],
) -> Result<(MarkerRecording, Vec<Carried>)> {
    let mut wanted: Vec<&str> = Vec::new();
    for p in pairs {
        for l in std::iter::once(p.a.as_str()).chain(p.b.as_deref()) {
            if target.markers.marker_index(l).is_none() && !wanted.contains(&l) {
                wanted.push(l);
            }
        }
    }
    let mut carried = Vec::new();
    let mut tracks: Vec<Vec<Vec3>> = Vec::new();
    for l in wanted {
        let m = source.markers.marker_index(l).ok_or_else(|| {
            Error::take(
                &source.markers.origin,
                format!(
                    "landmark {l:?} is in neither {} nor this file; this file's markers: {}",
                    target.markers.origin,
                    list_names(&source.markers.labels)
                ),
            )
        })?;
        // the cluster in whose frame the landmark moves least over the source
        let mut best: Option<(f64, usize, Vec3, usize)> = None;
        for (s, seg) in template.segments.iter().enumerate() {
            let Some(label) = seg.sensor.as_deref() else { continue };
            let (Some(is), Some(_)) = (source.take.sensor_index(label), target.take.sensor_index(label)) else {
                continue;
            };
            let locals: Vec<Vec3> = (0..source.take.frames.min(source.markers.frames))
                .filter(|&f| source.take.is_valid(f, is))
                .map(|f| {
                    source.take.rotation(f, is).transpose() * (source.markers.point(f, m) - source.take.position(f, is))
                })
                .filter(|p| p.is_finite())
                .collect();
            if locals.len() < 3 {
                continue;
            }
            let mean = locals.iter().copied().sum::<Vec3>() / locals.len() as f64;
            let rms = (locals.iter().map(|p| (*p - mean).length_squared()).sum::<f64>() / locals.len() as f64).sqrt();
            if best.as_ref().is_none_or(|b| rms < b.0) {
                best = Some((rms, s, mean, locals.len()));
            }
        }
        let Some((scatter, s, local, frames)) = best else {
            return Err(Error::take(
                &source.markers.origin,
                format!("landmark {l:?}: no cluster of the template is seen with it in both trials"),
            ));
        };
        let seg = &template.segments[s];
        if scatter > MAX_CARRY_SCATTER {
            return Err(Error::take(
                &source.markers.origin,
                format!(
                    "landmark {l:?} moves {:.1} mm rms even in the frame of {} (its closest cluster): only a point fixed to one cluster (a probed or reconstructed landmark) can be carried to another trial",
                    scatter * 1e3,
                    seg.name
                ),
            ));
        }
        let shape = |t: &Trial<'_>| t.clusters.iter().find(|c| c.segment == seg.name).map(|c| c.reference.clone());
        let shape_difference = match (shape(&source), shape(&target)) {
            (Some(a), Some(b)) if a.len() == b.len() => {
                (a.iter().zip(&b).map(|(x, y)| (*x - *y).length_squared()).sum::<f64>() / a.len() as f64).sqrt()
            }
            _ => f64::NAN,
        };
        if !(shape_difference <= MAX_SHAPE_DIFFERENCE) {
            return Err(Error::take(
                &target.markers.origin,
                format!(
                    "landmark {l:?}: the cluster of {} does not have the same shape as in {} (rms difference {:.1} mm): not the same cluster, so its points cannot be carried over",
                    seg.name,
                    source.markers.origin,
                    shape_difference * 1e3
                ),
            ));
        }
        let it = target.take.sensor_index(seg.sensor.as_deref().unwrap()).unwrap();
        tracks.push(
            (0..target.markers.frames)
                .map(|f| {
                    if f < target.take.frames && target.take.is_valid(f, it) {
                        target.take.position(f, it) + target.take.rotation(f, it) * local
                    } else {
                        Vec3::NAN
                    }
                })
                .collect(),
        );
        carried.push(Carried { landmark: l.to_string(), segment: seg.name.clone(), scatter, frames, shape_difference });
    }
    let rec = target.markers;
    let n = rec.n_markers();
    let mut out = rec.clone();
    if !carried.is_empty() {
        out.points = Vec::with_capacity(rec.frames * (n + carried.len()));
        out.residuals = Vec::with_capacity(rec.frames * (n + carried.len()));
        for f in 0..rec.frames {
            out.points.extend_from_slice(&rec.points[f * n..(f + 1) * n]);
            out.residuals.extend_from_slice(&rec.residuals[f * n..(f + 1) * n]);
            for t in &tracks {
                out.points.push(t[f]);
                out.residuals.push(if t[f].is_finite() { 0.0 } else { -1.0 });
            }
        }
        out.labels.extend(carried.iter().map(|c| c.landmark.clone()));
    }
    Ok((out, carried))
}

/// What [`check_file`] found.
pub struct FileCheck {
    pub report: LandmarkReport,
    /// Landmarks taken from the other trial.
    pub carried: Vec<Carried>,
    /// The recording's reading warnings (clusters with too few markers, ...).
    pub warnings: Vec<crate::error::Warning>,
}

/// The check of `bodycal-rs landmarks` and `bodycal.landmarks`: reads the
/// recording at `path` through the template's clusters, takes the landmarks
/// it lacks from `landmarks_from` ([`carry_landmarks`]), and runs [`check`]
/// with the [`standard_fits`] of `base`.
#[allow(clippy::too_many_arguments)]
pub fn check_file(
    path: &std::path::Path,
    landmarks_from: Option<&std::path::Path>,
    read: &crate::io::ReadOptions,
    column_map: Option<&std::path::Path>,
    template: &Template,
    pairs: &[LandmarkPair],
    base: &CalibrateOptions,
    opts: &CheckOptions,
) -> Result<FileCheck> {
    let (take, rec) = crate::io::read_recording(path, read, template, column_map)?;
    let no_markers = |p: &std::path::Path| {
        Error::InvalidInput(format!(
            "{}: no marker positions, so no landmarks: `landmarks` needs a C3D recording with the landmark markers",
            p.display()
        ))
    };
    let mut markers = rec.markers.clone().ok_or_else(|| no_markers(path))?;
    let mut carried = Vec::new();
    if let Some(other) = landmarks_from {
        let (otake, orec) = crate::io::read_recording(other, read, template, None)?;
        let omarkers = orec.markers.as_ref().ok_or_else(|| no_markers(other))?;
        let target = Trial { take: &take, markers: &markers, clusters: &rec.clusters };
        let source = Trial { take: &otake, markers: omarkers, clusters: &orec.clusters };
        (markers, carried) = carry_landmarks(target, source, template, pairs)?;
    }
    let report = check(&take, template, &markers, pairs, &standard_fits(base), opts)?;
    Ok(FileCheck { report, carried, warnings: take.warnings })
}

/// Checks every joint of `pairs` for every calibration of `fits` against
/// the landmarks of `markers` (the recording `take` was made from: same frames).
pub fn check(
    take: &Take,
    template: &Template,
    markers: &MarkerRecording,
    pairs: &[LandmarkPair],
    fits: &[Fit],
    opts: &CheckOptions,
) -> Result<LandmarkReport> {
    if markers.frames != take.frames {
        return Err(Error::InvalidInput(format!(
            "{}: the markers have {} frames, the take {}",
            markers.origin, markers.frames, take.frames
        )));
    }
    let resolved = pairs.iter().map(|p| resolve(template, markers, take, p)).collect::<Result<Vec<_>>>()?;
    let all: Vec<usize> = (0..take.frames).collect();
    let block = (take.fps.round() as usize).max(1);
    let n_blocks = take.frames.div_ceil(block);
    let draws: Vec<Vec<usize>> = (0..opts.replicates)
        .map(|r| {
            let mut rng = crate::maths::rng::Rng::new(opts.seed.wrapping_add(r as u64));
            let mut frames = Vec::with_capacity(take.frames);
            for _ in 0..n_blocks {
                let b = (rng.uniform() * n_blocks as f64) as usize % n_blocks;
                frames.extend(b * block..((b + 1) * block).min(take.frames));
            }
            frames
        })
        .collect();
    let mut checks = Vec::new();
    let mut failed = 0usize;
    for fit in fits {
        let cal = calibrate(take, template, &fit.options)?;
        let prepared = cal.prepare(take)?;
        let view = MarkerView { rec: markers, frames: &all };
        let full: Vec<(Vec<FrameValues>, AxisSource, Vec3)> =
            resolved.iter().map(|r| frame_values(&cal.subject, &prepared, &view, r)).collect::<Result<_>>()?;
        // replicates: recalibrate on the drawn frames, medians over them
        let reps: Vec<Option<Vec<[f64; 8]>>> = draws
            .par_iter()
            .map(|frames| {
                let t = resample(take, frames).ok()?;
                let c = calibrate(&t, template, &fit.options).ok()?;
                let p = c.prepare(&t).ok()?;
                let m = MarkerView { rec: markers, frames };
                resolved
                    .iter()
                    .map(|r| frame_values(&c.subject, &p, &m, r).ok().map(|(v, _, _)| medians(&v)))
                    .collect::<Option<Vec<_>>>()
            })
            .collect();
        failed += reps.iter().filter(|r| r.is_none()).count();
        let reps: Vec<&Vec<[f64; 8]>> = reps.iter().flatten().collect();
        for (k, (r, (values, source, axis))) in resolved.iter().zip(full).enumerate() {
            let j = cal.subject.joints[r.child].as_ref().expect("resolved joints exist");
            let med = medians(&values);
            let interval = |q: usize| {
                let mut v: Vec<f64> = reps.iter().map(|x| x[k][q]).filter(|x| x.is_finite()).collect();
                if v.is_empty() {
                    return Interval { median: med[q], lo: f64::NAN, hi: f64::NAN };
                }
                Interval { median: med[q], lo: quantile(&mut v, 0.025), hi: quantile(&mut v, 0.975) }
            };
            checks.push(JointCheck {
                fit: fit.label.clone(),
                joint: r.pair.joint.clone(),
                landmarks: r.pair.clone(),
                kind: j.kind,
                frames: values.len(),
                distance: interval(0),
                from_axis: interval(1),
                along_axis: interval(2),
                axis_source: source,
                axis_angle_deg: interval(3),
                components: [interval(4), interval(5), interval(6)],
                rms_gap: med[7],
                in_parent: j.in_parent,
                in_child: j.in_child,
                axis,
            });
        }
    }
    let mut spreads = Vec::new();
    let view = MarkerView { rec: markers, frames: &all };
    for r in &resolved {
        for seg in [r.parent, r.child] {
            let s = template.segments[seg].sensor.as_deref().and_then(|l| take.sensor_index(l)).expect("resolved");
            let mut items = vec![(r.pair.a.clone(), 0)];
            if let Some(b) = &r.pair.b {
                items.push((b.clone(), 1));
                items.push((format!("midpoint {}", r.pair.label()), 2));
            }
            for (name, pick) in items {
                let local: Vec<Vec3> = (0..take.frames)
                    .filter(|&f| take.is_valid(f, s))
                    .filter_map(|f| {
                        let x = match (pick, r.at(&view, f)) {
                            (1, (_, Some(pb))) => pb,
                            (2, (pa, Some(pb))) => (pa + pb) * 0.5,
                            (_, (pa, _)) => pa,
                        };
                        x.is_finite().then(|| take.rotation(f, s).transpose() * (x - take.position(f, s)))
                    })
                    .collect();
                spreads.push(spread(name, template.segments[seg].name.clone(), &local));
            }
        }
    }
    Ok(LandmarkReport {
        origin: markers.origin.clone(),
        checks,
        spreads,
        replicates: opts.replicates,
        failed_replicates: failed,
        block,
    })
}

fn spread(landmark: String, segment: String, local: &[Vec3]) -> Spread {
    if local.is_empty() {
        return Spread { landmark, segment, frames: 0, rms: f64::NAN, p95: f64::NAN };
    }
    let mean = local.iter().copied().sum::<Vec3>() / local.len() as f64;
    let mut d: Vec<f64> = local.iter().map(|x| (*x - mean).length()).collect();
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
    Spread { landmark, segment, frames: local.len(), rms, p95: quantile(&mut d, 0.95) }
}

fn resolve(template: &Template, markers: &MarkerRecording, take: &Take, p: &LandmarkPair) -> Result<Resolved> {
    let joints: Vec<&str> = template.segments.iter().filter(|s| s.parent.is_some()).map(|s| s.joint.as_str()).collect();
    let found = template.joint_index(&p.joint).and_then(|c| Some((c, template.segments[c].parent?)));
    let (child, parent) = found.ok_or_else(|| {
        Error::InvalidInput(format!(
            "joint {:?} is not a joint between two segments of {} (its joints: {})",
            p.joint,
            template.describe(),
            joints.join(", ")
        ))
    })?;
    for s in [parent, child] {
        let seg = &template.segments[s];
        if seg.sensor.as_deref().and_then(|l| take.sensor_index(l)).is_none() {
            return Err(Error::InvalidInput(format!(
                "joint {}: segment {:?} has no sensor in the take, so the joint has no functional centre",
                p.joint, seg.name
            )));
        }
    }
    let marker = |m: &str| {
        markers.marker_index(m).ok_or_else(|| {
            let hint = crate::error::did_you_mean(m, markers.labels.iter().map(String::as_str))
                .map(|c| format!("; did you mean {c:?}?"))
                .unwrap_or_default();
            Error::take(
                &markers.origin,
                format!(
                    "landmark {m:?} of joint {} is not in the file{hint}; its markers: {}",
                    p.joint,
                    list_names(&markers.labels)
                ),
            )
        })
    };
    let marker_b = p.b.as_deref().map(marker).transpose()?;
    Ok(Resolved { pair: p.clone(), child, parent, marker_a: marker(&p.a)?, marker_b })
}

/// Per-frame values of joint `r` for calibration `cal` on `take` (prepared;
/// its frame `k` is the markers' frame `m.frames[k]`), the axis source and
/// the axis (parent frame).
fn frame_values(
    cal: &Subject,
    take: &Take,
    m: &MarkerView,
    r: &Resolved,
) -> Result<(Vec<FrameValues>, AxisSource, Vec3)> {
    let j = cal.joints[r.child]
        .as_ref()
        .ok_or_else(|| Error::Internal(format!("joint {} has no calibration", r.pair.joint)))?;
    let (ps, cs) = match (cal.segments[r.parent].sensor, cal.segments[r.child].sensor) {
        (Some(a), Some(b)) => (a, b),
        _ => return Err(Error::InvalidInput(format!("joint {} is not between two sensors", r.pair.joint))),
    };
    let (axis, source) = match j.axis {
        Some((a, _)) => (a, AxisSource::Hinge),
        None => {
            let ne = lstsq::accumulate(take, &[(ps, cs)], &FrameSelection::default())[0];
            let (_, a) = lstsq::split(&Spectrum::of(&ne).eigenvectors[0]);
            (a.normalize_or_zero(), AxisSource::LeastDetermined)
        }
    };
    // the parent's proximal joint (parent frame), else the parent sensor's origin
    let proximal = cal.joints[r.parent].as_ref().map_or(Vec3::ZERO, |pj| pj.in_child);
    let mut out = Vec::new();
    for k in 0..take.frames {
        if !(take.is_valid(k, ps) && take.is_valid(k, cs)) {
            continue;
        }
        let (pa, pb) = r.at(m, k);
        if !(pa.is_finite() && pb.is_none_or(|p| p.is_finite())) {
            continue;
        }
        let (rp, tp) = (take.rotation(k, ps), take.position(k, ps));
        let xp = tp + rp * j.in_parent;
        let xc = take.position(k, cs) + take.rotation(k, cs) * j.in_child;
        out.push(values(xp, xc, pa, pb, rp * axis, tp + rp * proximal));
    }
    Ok((out, source, axis))
}

/// The values of one frame from the two sides' predictions `xp`, `xc`, the
/// landmarks `pa`, `pb` (or the single landmark `pa`), the axis direction
/// `w` and the proximal joint `prox` (world).
fn values(xp: Vec3, xc: Vec3, pa: Vec3, pb: Option<Vec3>, w: Vec3, prox: Vec3) -> FrameValues {
    let fc = (xp + xc) * 0.5;
    let anat = pb.map_or(pa, |pb| (pa + pb) * 0.5);
    let v = fc - anat;
    // the landmark line towards `a`; for a single landmark the axis, towards it
    let e1 = match pb {
        Some(pb) => (pa - pb).normalize_or_zero(),
        None if w.dot(pa - fc) < 0.0 => -w,
        None => w,
    };
    let e2 = anat - prox;
    let e2 = (e2 - e1 * e1.dot(e2)).normalize_or_zero();
    let e3 = e1.cross(e2);
    let w = if w.dot(e1) < 0.0 { -w } else { w };
    let along = v.dot(w);
    FrameValues {
        distance: v.length(),
        from_axis: (v - w * along).length(),
        along_axis: along,
        angle_deg: if pb.is_some() { w.dot(e1).clamp(-1.0, 1.0).acos().to_degrees() } else { f64::NAN },
        comp: [v.dot(e1), v.dot(e2), v.dot(e3)],
        gap2: (xp - xc).length_squared(),
    }
}

/// Medians of (distance, from axis, along axis, angle, 3 components), and the rms gap.
fn medians(v: &[FrameValues]) -> [f64; 8] {
    let med = |f: &dyn Fn(&FrameValues) -> f64| {
        let mut x: Vec<f64> = v.iter().map(f).filter(|x| !x.is_nan()).collect();
        if x.is_empty() {
            f64::NAN
        } else {
            quantile(&mut x, 0.5)
        }
    };
    [
        med(&|x| x.distance),
        med(&|x| x.from_axis),
        med(&|x| x.along_axis),
        med(&|x| x.angle_deg),
        med(&|x| x.comp[0]),
        med(&|x| x.comp[1]),
        med(&|x| x.comp[2]),
        (v.iter().map(|x| x.gap2).sum::<f64>() / v.len().max(1) as f64).sqrt(),
    ]
}

/// The take at the listed frames (a bootstrap replicate).
fn resample(take: &Take, frames: &[usize]) -> Result<Take> {
    let s = take.n_sensors();
    let mut positions = Vec::with_capacity(frames.len() * s);
    let mut rotations: Vec<Mat3> = Vec::with_capacity(frames.len() * s);
    for &f in frames {
        positions.extend_from_slice(&take.positions[f * s..(f + 1) * s]);
        rotations.extend((f * s..(f + 1) * s).map(|i| take.rotation_at(i)));
    }
    let mut out = Take::new(take.sensors.clone(), take.fps, positions, rotations, &take.origin)?;
    out.drift_free = take.drift_free;
    Ok(out)
}

/// The tip of a digitising probe per frame (world, metres; NaN where fewer
/// than 3 of its markers are seen): the least-squares rigid fit of the
/// probe's marker coordinates `local` (in the probe's frame, whose origin is
/// the tip) onto the markers `labels`, and the fit's rms residual.
pub fn probe_tips(rec: &MarkerRecording, labels: &[&str], local: &[Vec3]) -> Result<Vec<(Vec3, f64)>> {
    if labels.len() != local.len() || labels.len() < 3 {
        return Err(Error::InvalidInput(format!(
            "a probe needs at least 3 markers with one local position each (got {} labels, {} positions)",
            labels.len(),
            local.len()
        )));
    }
    let idx = labels
        .iter()
        .map(|l| {
            rec.marker_index(l)
                .ok_or_else(|| Error::take(&rec.origin, format!("probe marker {l:?} is not in the file")))
        })
        .collect::<Result<Vec<usize>>>()?;
    Ok((0..rec.frames)
        .map(|f| {
            let (a, b): (Vec<Vec3>, Vec<Vec3>) = idx
                .iter()
                .zip(local)
                .filter_map(|(&m, &x)| {
                    let p = rec.point(f, m);
                    p.is_finite().then_some((x, p))
                })
                .unzip();
            if a.len() < 3 {
                return (Vec3::NAN, f64::NAN);
            }
            let r = kabsch(&a, &b);
            let n = a.len() as f64;
            let (ca, cb) = (a.iter().copied().sum::<Vec3>() / n, b.iter().copied().sum::<Vec3>() / n);
            let rms =
                (a.iter().zip(&b).map(|(x, y)| (r * (*x - ca) - (*y - cb)).length_squared()).sum::<f64>() / n).sqrt();
            (cb - r * ca, rms)
        })
        .collect())
}

impl LandmarkReport {
    /// The report as markdown tables (millimetres, degrees).
    pub fn markdown(&self) -> String {
        let mm = |i: &Interval| fmt_interval(i, 1000.0);
        let mut s = String::new();
        let ci = if self.replicates > 0 {
            format!(
                "median over frames [95 % block-bootstrap interval: {} replicates of {}-frame blocks, each recalibrated{}]",
                self.replicates,
                self.block,
                if self.failed_replicates > 0 { format!("; {} failed", self.failed_replicates) } else { String::new() }
            )
        } else {
            "median over frames".into()
        };
        s += &format!("Functional vs anatomical joint centres, {}: {ci}; mm and degrees.\n\n", self.origin);
        s += "| joint | anatomical centre | fit | kind | frames | distance | from axis | along axis \
              | axis vs landmark line (deg) | rms gap |\n";
        s += "|---|---|---|---|---|---|---|---|---|---|\n";
        for c in &self.checks {
            let star = match c.axis_source {
                AxisSource::Hinge => "",
                AxisSource::LeastDetermined => "*",
            };
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {}{star} | {}{star} | {}{star} | {:.1} |\n",
                c.joint,
                c.landmarks.label(),
                c.fit,
                c.kind.name(),
                c.frames,
                mm(&c.distance),
                mm(&c.from_axis),
                mm(&c.along_axis),
                fmt_interval(&c.axis_angle_deg, 1.0),
                c.rms_gap * 1000.0
            );
        }
        if self.checks.iter().any(|c| c.axis_source == AxisSource::LeastDetermined) {
            s += "\n\\* not a hinge: the axis is the least-determined direction of eq. (6).\n";
        }
        s += "\nFunctional minus anatomical centre (mm): along the landmark line, towards the first landmark \
              (one landmark: along the axis, towards it); distal (from the parent's proximal joint, perpendicular \
              to that line); and the first direction x distal.\n\n";
        s += "| joint | fit | towards first landmark | distal | third |\n|---|---|---|---|---|\n";
        for c in &self.checks {
            s += &format!(
                "| {} | {} | {} | {} | {} |\n",
                c.joint,
                c.fit,
                mm(&c.components[0]),
                mm(&c.components[1]),
                mm(&c.components[2])
            );
        }
        s += "\nLandmark scatter in the segment frames (skin and cluster motion; 0 = reconstructed from that \
              cluster).\n\n";
        s += "| landmark | segment | frames | rms (mm) | 95th percentile (mm) |\n|---|---|---|---|---|\n";
        for p in &self.spreads {
            s += &format!(
                "| {} | {} | {} | {:.1} | {:.1} |\n",
                p.landmark,
                p.segment,
                p.frames,
                p.rms * 1000.0,
                p.p95 * 1000.0
            );
        }
        s
    }
}

fn fmt_interval(i: &Interval, scale: f64) -> String {
    if !i.median.is_finite() {
        "–".into()
    } else if i.lo.is_finite() && i.hi.is_finite() {
        format!("{:.1} [{:.1}, {:.1}]", i.median * scale, i.lo * scale, i.hi * scale)
    } else {
        format!("{:.1}", i.median * scale)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_joint_specs() {
        let p = LandmarkPair::parse("r_elbow=LateralEpicondyleR, MedialEpicondyleR").unwrap();
        assert_eq!((p.joint.as_str(), p.a.as_str()), ("r_elbow", "LateralEpicondyleR"));
        assert_eq!(p.b.as_deref(), Some("MedialEpicondyleR"));
        let p = LandmarkPair::parse("l_elbow=BodyL:LateralEpicondyleL").unwrap();
        assert_eq!((p.a.as_str(), p.b.as_deref()), ("BodyL:LateralEpicondyleL", None));
        assert_eq!(p.label(), "BodyL:LateralEpicondyleL");
        for bad in ["r_elbow", "r_elbow=", "=A,B", "j=A,A", "j=A,B,C", "j=A,"] {
            assert!(LandmarkPair::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn frame_values_decompose_the_offset() {
        // landmarks along x at +-0.03 around the origin; proximal joint above
        // (+y); functional centre at (0.01, -0.02, 0.005), axis along x
        let (pa, pb) = (Vec3::new(0.03, 0.0, 0.0), Vec3::new(-0.03, 0.0, 0.0));
        let fc = Vec3::new(0.01, -0.02, 0.005);
        let prox = Vec3::new(0.0, 0.3, 0.0);
        let v = values(fc, fc, pa, Some(pb), -Vec3::X, prox);
        assert!((v.distance - fc.length()).abs() < 1e-12);
        assert!((v.along_axis - 0.01).abs() < 1e-12, "axis oriented towards landmark a");
        assert!((v.from_axis - 0.02f64.hypot(0.005)).abs() < 1e-12);
        assert!(v.angle_deg.abs() < 1e-6);
        // distal = -y, third = x × -y = -z
        assert!((v.comp[0] - 0.01).abs() < 1e-12 && (v.comp[1] - 0.02).abs() < 1e-12);
        assert!((v.comp[2] + 0.005).abs() < 1e-12 && v.gap2 == 0.0);
        // the two sides' midpoint, and the gap between them
        let v2 = values(fc + Vec3::X * 0.004, fc - Vec3::X * 0.004, pa, Some(pb), Vec3::X, prox);
        assert!((v2.distance - v.distance).abs() < 1e-12 && (v2.gap2.sqrt() - 0.008).abs() < 1e-12);
        // a single landmark at a: the axis is oriented towards it, the centre lies 0.02 short of it
        let v = values(fc, fc, pa, None, -Vec3::X, prox);
        assert!((v.along_axis + 0.02).abs() < 1e-12 && v.angle_deg.is_nan());
        assert!((v.comp[0] + 0.02).abs() < 1e-12 && (v.comp[1] - 0.02).abs() < 1e-12);
    }
}
