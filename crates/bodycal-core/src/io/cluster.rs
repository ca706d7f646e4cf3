//! Marker clusters to 6-DOF sensor poses.
//!
//! A template segment with `markers = [...]` (>= 3, not collinear) is a
//! cluster: a rigid plate or a group of skin markers on one segment. Per
//! cluster:
//! 1. *Reference shape*: the mean shape over the frames where every marker
//!    is visible (generalised Procrustes without scaling): each frame's
//!    centred cluster is Kabsch-aligned to the current mean, the aligned
//!    shapes are averaged and re-centred; [`ClusterOptions::iterations`]
//!    rounds (3) starting from the first full frame.
//! 2. *Sensor frame* (what the cluster's "sensor" is): origin at the
//!    reference shape's centroid; z = the normal of the markers' best-fit
//!    plane, signed like `(m2 − m1) × (m3 − m1)` of the template's first three
//!    markers; x = from the centroid towards the first marker, in that
//!    plane; y = z × x. The frame depends only on the shape and the
//!    template's marker order, so two takes of the same cluster give the
//!    same sensor frame (what `--subject` needs).
//! 3. *Pose per frame*: the least-squares rigid fit (Kabsch with the
//!    reflection guard) of the visible reference markers onto the measured
//!    ones, `x_world = p + R x_sensor`, and its rms residual. Fewer than 3
//!    visible markers (or a visible subset within 2 mm of a line) is a
//!    missing sample. A fit whose rms exceeds [`ClusterOptions::max_rms`]
//!    is refitted without its worst marker when 4 or more are visible, and
//!    is missing if that does not bring it under the limit (counted in the
//!    take's warnings).

use crate::error::{did_you_mean, Error, Result};
use crate::io::c3d::MarkerRecording;
use crate::maths::geometry::kabsch;
use crate::maths::{Mat3, Vec3};
use crate::subject::template::Template;
use crate::take::Take;
use rayon::prelude::*;

/// A visible subset closer than this (rms, metres) to a line gives no rotation about it.
pub const MIN_SPREAD: f64 = 0.002;

#[derive(Clone, Debug)]
pub struct ClusterOptions {
    /// Largest rms fit residual (metres) of an accepted pose.
    pub max_rms: f64,
    /// Rounds of the reference-shape alignment.
    pub iterations: usize,
}

impl Default for ClusterOptions {
    fn default() -> Self {
        ClusterOptions { max_rms: 0.01, iterations: 3 }
    }
}

/// One cluster's fit.
#[derive(Clone, Debug)]
pub struct ClusterFit {
    pub segment: String,
    /// The sensor label of the take (the segment's `sensor`, default its name).
    pub sensor: String,
    pub markers: Vec<String>,
    /// The reference shape in the sensor frame (metres), in `markers` order.
    pub reference: Vec<Vec3>,
    /// Frames where every marker was visible (the reference shape's frames).
    pub full_frames: usize,
    /// Per frame rms fit residual (metres); NaN when the pose is missing.
    pub residuals: Vec<f64>,
    /// Frames with fewer than 3 usable markers.
    pub too_few: usize,
    /// Frames refused for a residual above `max_rms`.
    pub rejected: usize,
    /// Frames fitted without one marker (residual above `max_rms` with it).
    pub dropped_marker: usize,
}

impl ClusterFit {
    /// Rms over the fitted frames of the per-frame residuals (metres).
    pub fn rms(&self) -> f64 {
        let v: Vec<f64> = self.residuals.iter().copied().filter(|r| r.is_finite()).collect();
        (v.iter().map(|r| r * r).sum::<f64>() / v.len().max(1) as f64).sqrt()
    }
}

/// The take made from the clusters, one sensor per cluster segment.
#[derive(Clone, Debug)]
pub struct ClusterTake {
    pub take: Take,
    pub fits: Vec<ClusterFit>,
}

/// A marker recording read through a template without marker clusters (the
/// default template's sensors are 6-DOF sensors): what to do instead.
fn no_clusters(rec: &MarkerRecording, template: &Template) -> Error {
    Error::take(
        &rec.origin,
        format!(
            "{} markers, and {} names no marker clusters: a C3D's markers become sensors through a template whose segments list them (`markers = [...]`); pass ⟨template⟩ FILE, propose one with `bodycal-rs template --from {o}` (Python: bodycal.propose_template), list the markers with `bodycal-rs info {o}` (bodycal.read_markers)",
            rec.n_markers(),
            template.describe(),
            o = rec.origin
        ),
    )
}

/// Poses of every cluster segment of `template` from the marker recording.
pub fn clusters_to_take(rec: &MarkerRecording, template: &Template, opts: &ClusterOptions) -> Result<ClusterTake> {
    let mut fits = Vec::new();
    let mut poses: Vec<Vec<(Vec3, Mat3)>> = Vec::new();
    if template.segments.iter().all(|s| s.markers.is_none()) {
        return Err(no_clusters(rec, template));
    }
    for seg in &template.segments {
        let (Some(sensor), markers) = (&seg.sensor, &seg.markers) else {
            continue;
        };
        let Some(markers) = markers else {
            return Err(Error::take(
                &rec.origin,
                format!(
                    "segment {:?} of {} has a sensor but no `markers`: a marker recording gives poses only to marker clusters",
                    seg.name, template.describe()
                ),
            ));
        };
        let idx = markers
            .iter()
            .map(|m| {
                rec.marker_index(m).ok_or_else(|| {
                    let hint = did_you_mean(m, rec.labels.iter().map(String::as_str))
                        .map(|c| format!("; did you mean {c:?}?"))
                        .unwrap_or_default();
                    Error::take(
                        &rec.origin,
                        format!(
                            "marker {m:?} of segment {:?} ({}) is not in the file{hint}",
                            seg.name,
                            template.describe()
                        ),
                    )
                })
            })
            .collect::<Result<Vec<usize>>>()?;
        let (fit, p) = fit_cluster(rec, &idx, opts).map_err(|m| {
            Error::take(&rec.origin, format!("cluster of segment {:?} ({}): {m}", seg.name, markers.join(", ")))
        })?;
        fits.push(ClusterFit { segment: seg.name.clone(), sensor: sensor.clone(), markers: markers.clone(), ..fit });
        poses.push(p);
    }
    if fits.is_empty() {
        return Err(no_clusters(rec, template));
    }
    let s = fits.len();
    let mut positions = vec![Vec3::NAN; rec.frames * s];
    let mut rotations = vec![Mat3::NAN; rec.frames * s];
    for (k, p) in poses.iter().enumerate() {
        for (f, (t, r)) in p.iter().enumerate() {
            positions[f * s + k] = *t;
            rotations[f * s + k] = *r;
        }
    }
    let sensors = fits.iter().map(|f| f.sensor.clone()).collect();
    let mut take = Take::new(sensors, rec.rate, positions, rotations, &rec.origin)?;
    take.drift_free = true;
    take.warnings.extend(rec.warnings.iter().cloned());
    for f in &fits {
        if f.too_few + f.rejected + f.dropped_marker > 0 {
            let w = format!(
                "{}: cluster {}: {} frame(s) with fewer than 3 usable markers, {} refused (rms above {:.0} mm), {} fitted without one marker",
                rec.origin,
                f.segment,
                f.too_few,
                f.rejected,
                opts.max_rms * 1000.0,
                f.dropped_marker
            );
            take.warnings
                .push(crate::error::Warning::new(crate::error::WarningKind::Reading, w).sensor(f.sensor.clone()));
        }
    }
    Ok(ClusterTake { take, fits })
}

/// The reference shape and per-frame poses of the markers `idx`; errors are
/// plain messages (the caller names the cluster).
pub fn fit_cluster(
    rec: &MarkerRecording,
    idx: &[usize],
    opts: &ClusterOptions,
) -> std::result::Result<(ClusterFit, Vec<(Vec3, Mat3)>), String> {
    let k = idx.len();
    if k < 3 {
        return Err(format!("{k} markers: a cluster needs at least 3"));
    }
    let obs = |f: usize| -> Vec<Vec3> { idx.iter().map(|&m| rec.point(f, m)).collect() };
    let full: Vec<usize> = (0..rec.frames).filter(|&f| obs(f).iter().all(|p| p.is_finite())).collect();
    if full.is_empty() {
        return Err(format!("no frame shows all {k} markers, so there is no reference shape"));
    }
    let centred = |v: Vec<Vec3>| -> Vec<Vec3> {
        let c = v.iter().copied().sum::<Vec3>() / v.len() as f64;
        v.into_iter().map(|p| p - c).collect()
    };
    // 1. reference shape (sequential sums: bitwise independent of threads)
    let mut mean = centred(obs(full[0]));
    let mut used = full.clone();
    for round in 0..opts.iterations.max(1) {
        let mut acc = vec![Vec3::ZERO; k];
        for &f in &used {
            let x = centred(obs(f));
            let r = kabsch(&x, &mean);
            for (a, p) in acc.iter_mut().zip(&x) {
                *a += r * *p;
            }
        }
        mean = centred(acc.into_iter().map(|a| a / used.len() as f64).collect());
        if round + 1 < opts.iterations {
            // NOTE: frames with a swapped or jumping marker would bend the
            // mean: later rounds keep the frames within max(4 x median rms,
            // 0.5 mm) and max_rms of the current mean.
            let rms: Vec<f64> = full
                .iter()
                .map(|&f| {
                    let x = centred(obs(f));
                    let r = kabsch(&x, &mean);
                    (x.iter().zip(&mean).map(|(p, m)| (r * *p - *m).length_squared()).sum::<f64>() / k as f64).sqrt()
                })
                .collect();
            let mut sorted = rms.clone();
            let med = crate::maths::stats::quantile(&mut sorted, 0.5);
            let limit = (4.0 * med).max(0.0005).min(opts.max_rms);
            used = full.iter().zip(&rms).filter(|(_, r)| **r <= limit).map(|(f, _)| *f).collect();
            if used.is_empty() {
                used = full.clone();
            }
        }
    }
    if line_spread(&mean) < MIN_SPREAD {
        return Err(format!(
            "the markers lie within {:.1} mm (rms) of a line: the rotation about it is undetermined",
            line_spread(&mean) * 1000.0
        ));
    }
    // 2. sensor frame
    let basis = sensor_axes(&mean);
    let reference: Vec<Vec3> = mean.iter().map(|p| basis.transpose() * *p).collect();
    // 3. poses
    // (pose, outcome): 0 too few markers, 1 fitted, 2 fitted without one marker, 3 refused
    let per_frame: Vec<(Option<RigidFit>, u8)> = (0..rec.frames)
        .into_par_iter()
        .map(|f| {
            let o = obs(f);
            let vis: Vec<usize> = (0..k).filter(|&i| o[i].is_finite()).collect();
            let Some(first) = rigid_fit(&reference, &o, &vis) else {
                return (None, 0);
            };
            if first.2 <= opts.max_rms {
                return (Some(first), 1);
            }
            if vis.len() >= 4 {
                let best = (0..vis.len())
                    .filter_map(|d| {
                        let sub: Vec<usize> =
                            vis.iter().enumerate().filter(|(j, _)| *j != d).map(|(_, &i)| i).collect();
                        rigid_fit(&reference, &o, &sub)
                    })
                    .min_by(|a, b| a.2.total_cmp(&b.2));
                if let Some(b) = best.filter(|b| b.2 <= opts.max_rms) {
                    return (Some(b), 2);
                }
            }
            (None, 3)
        })
        .collect();
    let count = |c: u8| per_frame.iter().filter(|(_, x)| *x == c).count();
    let fit = ClusterFit {
        segment: String::new(),
        sensor: String::new(),
        markers: Vec::new(),
        reference,
        full_frames: full.len(),
        residuals: per_frame.iter().map(|(p, _)| p.map_or(f64::NAN, |p| p.2)).collect(),
        too_few: count(0),
        rejected: count(3),
        dropped_marker: count(2),
    };
    let poses = per_frame.iter().map(|(p, _)| p.map_or((Vec3::NAN, Mat3::NAN), |p| (p.0, p.1))).collect();
    Ok((fit, poses))
}

/// A rigid fit: sensor origin in the world, rotation, rms residual (m).
type RigidFit = (Vec3, Mat3, f64);

/// Rigid fit of `reference[vis]` onto `obs[vis]`.
fn rigid_fit(reference: &[Vec3], obs: &[Vec3], vis: &[usize]) -> Option<RigidFit> {
    if vis.len() < 3 {
        return None;
    }
    let a: Vec<Vec3> = vis.iter().map(|&i| reference[i]).collect();
    let b: Vec<Vec3> = vis.iter().map(|&i| obs[i]).collect();
    if line_spread(&a) < MIN_SPREAD {
        return None;
    }
    let n = a.len() as f64;
    let r = kabsch(&a, &b);
    let t = b.iter().copied().sum::<Vec3>() / n - r * (a.iter().copied().sum::<Vec3>() / n);
    let ss: f64 = a.iter().zip(&b).map(|(x, y)| (t + r * *x - *y).length_squared()).sum();
    Some((t, r, (ss / n).sqrt()))
}

/// Rms distance of points from their best-fit line.
fn line_spread(p: &[Vec3]) -> f64 {
    let (_, eig) = scatter(p);
    ((eig[1] + eig[2]).max(0.0) / p.len() as f64).sqrt()
}

/// Eigenvectors (columns, descending eigenvalues) of the scatter matrix about the centroid.
fn scatter(p: &[Vec3]) -> (nalgebra::Matrix3<f64>, [f64; 3]) {
    let c = p.iter().copied().sum::<Vec3>() / p.len() as f64;
    let mut s = nalgebra::Matrix3::<f64>::zeros();
    for q in p {
        let d = crate::maths::na_vec3(*q - c);
        s += d * d.transpose();
    }
    let e = s.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| e.eigenvalues[j].total_cmp(&e.eigenvalues[i]));
    let vecs = nalgebra::Matrix3::from_columns(&order.map(|i| e.eigenvectors.column(i).into_owned()));
    (vecs, order.map(|i| e.eigenvalues[i]))
}

/// The sensor axes (columns x, y, z) of a centred reference shape (module doc, step 2).
fn sensor_axes(m: &[Vec3]) -> Mat3 {
    let (vecs, _) = scatter(m);
    let mut z = crate::maths::from_na_vec3(&vecs.column(2).into_owned());
    let orient = (m[1] - m[0]).cross(m[2] - m[0]);
    let orient = if orient.length() > 1e-9 {
        orient
    } else {
        // first three collinear: the first triple that is not
        (3..m.len()).map(|j| (m[1] - m[0]).cross(m[j] - m[0])).find(|v| v.length() > 1e-9).unwrap_or(z)
    };
    if z.dot(orient) < 0.0 {
        z = -z;
    }
    let x = m
        .iter()
        .map(|p| *p - z * p.dot(z))
        .find(|p| p.length() > 1e-6)
        .unwrap_or_else(|| z.any_orthonormal_vector())
        .normalize();
    Mat3::from_cols(x, z.cross(x), z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::quat_from_rotvec;

    fn rec(points: Vec<Vec3>, n: usize) -> MarkerRecording {
        let frames = points.len() / n;
        MarkerRecording {
            labels: (0..n).map(|i| format!("M{i}")).collect(),
            descriptions: vec![String::new(); n],
            rate: 100.0,
            frames,
            units_scale_to_m: 1.0,
            point_scale: 0.001,
            residuals: vec![0.0; points.len()],
            points,
            first_frame: 1,
            origin: "t.c3d".into(),
            warnings: Vec::new(),
        }
    }

    #[test]
    fn recovers_rigid_motion_and_an_intrinsic_frame() {
        let shape = [
            Vec3::new(0.05, 0.0, 0.0),
            Vec3::new(-0.02, 0.04, 0.0),
            Vec3::new(-0.03, -0.03, 0.01),
            Vec3::new(0.0, 0.0, 0.03),
        ];
        let mut pts = Vec::new();
        let mut truth = Vec::new();
        for f in 0..50 {
            let r = Mat3::from_quat(quat_from_rotvec(Vec3::new(0.03 * f as f64, -0.5, 0.02 * f as f64)));
            let t = Vec3::new(1.0, 0.01 * f as f64, 0.5);
            truth.push((r, t));
            pts.extend(shape.iter().map(|s| t + r * *s));
        }
        pts[7 * 4 + 1] = Vec3::NAN; // one marker hidden: 3 left
        pts[9 * 4 + 2] += Vec3::new(0.05, 0.0, 0.0); // a jump: fitted without it
        let rec = rec(pts, 4);
        let (fit, poses) = fit_cluster(&rec, &[0, 1, 2, 3], &ClusterOptions::default()).unwrap();
        assert_eq!((fit.full_frames, fit.too_few, fit.dropped_marker, fit.rejected), (49, 0, 1, 0));
        // the sensor frame is fixed to the shape: the same relative rotation in every frame
        let c = shape.iter().copied().sum::<Vec3>() / 4.0;
        let rel0 = truth[0].0.transpose() * poses[0].1;
        for (f, (t, r)) in poses.iter().enumerate() {
            assert!(fit.residuals[f] < 1e-9, "frame {f}: {}", fit.residuals[f]);
            assert!((*t - (truth[f].1 + truth[f].0 * c)).length() < 1e-9);
            assert!((truth[f].0.transpose() * *r - rel0).abs_diff_eq(Mat3::ZERO, 1e-9));
        }
        // x points at the first marker, z follows (m2 − m1) × (m3 − m1)
        assert!(fit.reference[0].y.abs() < 1e-12 && fit.reference[0].x > 0.0);
        let n = (fit.reference[1] - fit.reference[0]).cross(fit.reference[2] - fit.reference[0]);
        assert!(n.z > 0.0);
    }

    #[test]
    fn collinear_markers_are_refused() {
        let pts: Vec<Vec3> = (0..3).map(|i| Vec3::new(0.02 * i as f64, 0.0, 0.0)).collect();
        let e = fit_cluster(&rec(pts, 3), &[0, 1, 2], &ClusterOptions::default()).unwrap_err();
        assert!(e.contains("line"), "{e}");
    }
}
