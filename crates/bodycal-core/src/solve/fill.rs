//! Missing samples filled from the neighbouring frames, so that every frame
//! of the take can be relaxed and joined (beyond the seed, which assumes
//! complete data).

use crate::maths::Pose;
use crate::subject::Subject;
use crate::take::Take;
use rayon::prelude::*;

/// Fills missing samples of the template's sensors from the neighbouring
/// frames: the sensor's pose relative to the nearest sensor of the skeleton
/// that is present at that frame (nearest along the tree; chains are
/// crossed) is interpolated between the nearest frames where both are
/// present (position linearly, rotation spherically) and carried by that
/// sensor's pose; with no such neighbour the world pose is interpolated.
/// The ends of the take hold the nearest valid sample.
pub fn fill_missing(take: &Take, cal: &Subject) -> (Take, Vec<(usize, usize)>) {
    let mut out = take.clone();
    let filled = fill_missing_in_place(&mut out, cal);
    (out, filled)
}

/// [`fill_missing`] in place: every fill is computed from the samples as
/// they were before any fill, then written.
pub fn fill_missing_in_place(take: &mut Take, cal: &Subject) -> Vec<(usize, usize)> {
    let fills = fills(take, cal);
    let mut filled = Vec::with_capacity(fills.len());
    for (f, i, world) in fills {
        let idx = take.idx(f, i);
        take.positions[idx] = world.t;
        take.quats[idx] = world.r;
        filled.push((f, i));
    }
    filled.sort_unstable();
    filled
}

fn fills(take: &Take, cal: &Subject) -> Vec<(usize, usize, Pose)> {
    let t = &cal.template;
    let ns = cal.segments.len();
    let pose = |f: usize, i: usize| Pose::new(crate::maths::quat_from_mat(&take.rotation(f, i)), take.position(f, i));
    let missing = take.missing_per_sensor();
    // each segment's fills, the segments in parallel, in segment order
    let of_segment = |s: usize| -> Vec<(usize, usize, Pose)> {
        let mut out = Vec::new();
        let Some(i) = cal.segments[s].sensor else { return out };
        if missing[i] == 0 {
            return out;
        }
        // the other sensors, nearest first along the tree
        let mut order = Vec::new();
        let mut seen = vec![false; ns];
        let mut queue = std::collections::VecDeque::from([s]);
        seen[s] = true;
        while let Some(x) = queue.pop_front() {
            if x != s {
                if let Some(k) = cal.segments[x].sensor {
                    order.push(k);
                }
            }
            let seg = &t.segments[x];
            for y in seg.parent.into_iter().chain(seg.children.iter().copied()) {
                if !seen[y] {
                    seen[y] = true;
                    queue.push_back(y);
                }
            }
        }
        for f in 0..take.frames {
            if take.is_valid(f, i) {
                continue;
            }
            let reference = order.iter().copied().find(|&k| take.is_valid(f, k));
            let both = |g: usize| take.is_valid(g, i) && reference.is_none_or(|k| take.is_valid(g, k));
            let a = (0..f).rev().find(|&g| both(g));
            let b = (f + 1..take.frames).find(|&g| both(g));
            let rel = |g: usize| match reference {
                Some(k) => pose(g, k).inverse().mul(&pose(g, i)),
                None => pose(g, i),
            };
            let r = match (a, b) {
                (Some(a), Some(b)) => {
                    let (ra, rb) = (rel(a), rel(b));
                    let w = (f - a) as f64 / (b - a) as f64;
                    Pose::new(ra.r.slerp(rb.r, w).normalize(), ra.t.lerp(rb.t, w))
                }
                (Some(a), None) => rel(a),
                (None, Some(b)) => rel(b),
                (None, None) => continue,
            };
            let world = match reference {
                Some(k) => pose(f, k).mul(&r),
                None => r,
            };
            out.push((f, i, world));
        }
        out
    };
    (0..ns).into_par_iter().map(of_segment).collect::<Vec<_>>().concat()
}
