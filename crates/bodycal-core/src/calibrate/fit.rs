//! Step 1's fits: the normal equations of every joint between two sensored
//! segments (seed eqs. 1-6, [`super::lstsq`]), the joint kinds (ball, hinge,
//! fixed) from their spectra, the least-gap reweighting of eq. (6), and the
//! rms gap of each joint (the residual of eq. 5).

use super::*;

/// One joint for [`rms_gaps`]: sensors `i` (parent) and `k` (child) and
/// the vectors `in_parent` (in `i`'s frame) and `in_child` (in `k`'s).
pub(super) type GapJoint = (usize, usize, Vec3, Vec3);

/// The sensored joints `cs` for [`rms_gaps`], with their current vectors.
pub(super) fn gap_joints(joints: &[Option<JointCal>], sensor: &[Option<usize>], cs: &[usize]) -> Vec<GapJoint> {
    cs.iter()
        .map(|&c| {
            let j = joints[c].as_ref().expect("a sensored joint");
            (sensor[j.parent].expect("sensored"), sensor[c].expect("sensored"), j.in_parent, j.in_child)
        })
        .collect()
}

/// Frames per block of [`rms_gaps`].
pub(super) const RMS_GAP_BLOCK: usize = 1024;

/// Rms gap (m) of each joint over the frames with both its sensors (seed
/// eq. 5's residual), on the take as `st` would compensate it if given
/// (positions moved frame by frame, without a compensated copy of the take),
/// with `offsets` put back if given (the gaps on the positions as recorded).
///
/// NOTE: the squared gaps of all joints come from one pass over the take's
/// rows in parallel blocks; each joint's sum then runs over its frames in
/// order (the same sums as a loop per joint, without one strided pass over
/// the take per joint).
pub(super) fn rms_gaps(
    take: &Take,
    st: Option<&crate::subject::soft_tissue::SoftTissue>,
    joints: &[GapJoint],
    offsets: Option<&crate::subject::offsets::TakeOffsets>,
) -> Vec<f64> {
    // missing: -1 (a present sample's value is a square, or NaN)
    const MISSING: f64 = -1.0;
    let nj = joints.len().max(1);
    let pos = |f: usize, s: usize| {
        let p = st.map_or_else(|| take.position(f, s), |st| st.compensated_position(take, f, s));
        offsets.map_or(p, |o| p + o.shift(f, s))
    };
    let mut sq = vec![MISSING; take.frames * joints.len()];
    sq.par_chunks_mut(RMS_GAP_BLOCK * nj).enumerate().for_each(|(b, rows)| {
        crate::cancel::check();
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

/// The joints between two sensored segments fitted by eqs. (1)-(6) and
/// classified (ball, hinge, fixed), before any placement rule.
#[derive(Clone)]
pub(super) struct JointFits {
    pub(super) sensor: Vec<Option<usize>>,
    pub(super) warnings: Vec<Warning>,
    pub(super) sensored_joints: Vec<usize>,
    pub(super) pairs: Vec<Pair>,
    pub(super) joints: Vec<Option<JointCal>>,
    /// What each fitted joint's fit showed, by segment.
    pub(super) reports: Vec<Option<JointReport>>,
    pub(super) unresolved_hinges: Vec<(usize, NormalEquations)>,
    pub(super) spectra: Vec<(Spectrum, usize)>,
    pub(super) fixed: Vec<(usize, NormalEquations)>,
    /// The frames the fit used.
    pub(super) sel: FrameSelection,
}

impl JointFits {
    /// The sensor pairs of the fitted joints and the directions each kind
    /// leaves undetermined (as [`Subject::sensor_pairs`]).
    pub(super) fn sensor_pairs(&self) -> (Vec<Pair>, Vec<usize>) {
        let drops = self.spectra.iter().map(|(_, d)| *d).collect();
        (self.pairs.clone(), drops)
    }
}

/// The joints between two sensored segments (child segments, in template
/// order: parents first) and their sensor pairs.
pub(super) fn sensored_pairs(take: &Take, template: &Template) -> (Vec<usize>, Vec<Pair>) {
    let sensor: Vec<Option<usize>> =
        template.segments.iter().map(|s| s.sensor.as_ref().and_then(|l| take.sensor_index(l))).collect();
    let joints: Vec<usize> = (1..template.segments.len())
        .filter(|&c| {
            let p = template.segments[c].parent.expect("non-root");
            sensor[c].is_some() && sensor[p].is_some()
        })
        .collect();
    let pairs =
        joints.iter().map(|&c| (sensor[template.segments[c].parent.unwrap()].unwrap(), sensor[c].unwrap())).collect();
    (joints, pairs)
}

pub(super) fn fit_joints(take: &Take, template: &Template, opts: &CalibrateOptions) -> Result<JointFits> {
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
    let (sensored_joints, pairs) = sensored_pairs(take, template);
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
        let drop = kind.undetermined();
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
            rule_half95: None,
            carried_share: 1.0,
            name: seg.joint.clone(),
            parent: p,
            child: c,
            kind,
            placement: "least squares (eq. 6)".into(),
            rule: Rule::Data,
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
pub(super) fn least_gap_refit(take: &Take, fits: &mut JointFits) {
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

pub(super) struct MotionStats {
    pub(super) rom_rad: f64,
    pub(super) noise_rad: f64,
}

/// Range of motion and white noise of a joint's relative rotation
/// `S_k = R_jᵀ R_i`.
pub(super) fn motion_stats(take: &Take, (i, j): Pair, ne: &NormalEquations) -> MotionStats {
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
pub(super) fn near_duplicate_mask(take: &Take, (i, j): Pair, min: f64) -> Vec<bool> {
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
