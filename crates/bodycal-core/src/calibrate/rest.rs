//! The rest pose of step 1: segment geometry from the placed joints, the
//! heading frame, the reference frame closest to the T-pose, and each
//! segment's rest rotation and bone length (eq. 7).

use super::*;

/// Segment geometry from the joints placed so far.
pub(super) fn build_segments(t: &Template, sensor: &[Option<usize>], joints: &[Option<JointCal>]) -> Vec<SegmentCal> {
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
pub(super) fn joint_world(take: &Take, sensor: &[Option<usize>], j: &JointCal, f: usize) -> Option<Vec3> {
    let i = sensor[j.parent]?;
    take.is_valid(f, i).then(|| take.position(f, i) + take.rotation(f, i) * j.in_parent)
}

/// The heading frame at `f`: columns (left, up, forward) in world axes.
pub(super) fn heading_at(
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
pub(super) fn choose_reference_frame(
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

/// Rest rotations (segment frame -> canonical T-pose axes) of every segment
/// and the bone lengths.
#[allow(clippy::too_many_arguments)]
pub(super) fn compute_rest(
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
