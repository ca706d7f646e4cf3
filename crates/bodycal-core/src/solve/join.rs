//! Joining (seed 3.2.4): bones are joined by translation down the hierarchy
//! from the root, so every joint closes and the motion is fully described by
//! the root position and the bones' rotations.

use crate::maths::{Pose, Vec3};
use crate::subject::Subject;

/// Joins one frame: `poses` are segment-frame world poses (relaxed or
/// fixed-joint-vector); every non-root segment is translated so that its
/// proximal joint meets its parent's end of that joint. Rotations are kept.
pub fn join(cal: &Subject, poses: &[Pose], out: &mut [Pose]) {
    out[0] = poses[0];
    for s in 1..cal.segments.len() {
        let j = cal.joints[s].as_ref().expect("every non-root segment has a joint");
        let at = out[j.parent].apply(j.in_parent);
        let r = poses[s].r;
        out[s] = Pose::new(r, at - r * cal.segments[s].proximal);
    }
}

/// World position of every segment's proximal joint (the root point for the
/// root) in a joined frame.
pub fn joint_positions(cal: &Subject, joined: &[Pose], out: &mut Vec<Vec3>) {
    out.clear();
    out.extend(cal.segments.iter().zip(joined).map(|(s, p)| p.apply(s.proximal)));
}

/// World position of each leaf's End Site, `(segment, position)`.
pub fn end_sites(cal: &Subject, joined: &[Pose]) -> Vec<(usize, Vec3)> {
    cal.segments.iter().enumerate().filter_map(|(s, seg)| seg.end.map(|e| (s, joined[s].apply(e)))).collect()
}
