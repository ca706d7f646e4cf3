//! Missing samples filled frame by frame: the one-sided form of the take's
//! fill ([`crate::solve::fill`]). A missing sensor keeps its last pose
//! relative to the nearest sensor of the skeleton present now (nearest along
//! the tree, chains crossed), from the last frame the sensor was present,
//! carried by that neighbour's pose now; the take's fill interpolates that
//! relative pose towards the next frame where both are present, which a live
//! session has not seen yet.
//!
//! NOTE: where that neighbour was itself missing at the sensor's last frame,
//! the next nearest present at both frames carries it (the take's fill goes
//! further back for the same neighbour); with none, the sensor's last world
//! pose is held. A sensor never seen takes its pose in the subject's rest
//! T-pose relative to that neighbour.

use crate::maths::{quat_from_mat, Mat3, Pose, Quat, Vec3};
use crate::subject::Subject;

const MISSING: Pose = Pose { r: crate::maths::Quat::NAN, t: Vec3::NAN };

fn is_present(p: &Pose) -> bool {
    !p.t.x.is_nan()
}

/// What a session remembers to fill missing samples.
#[derive(Clone, Debug)]
pub struct Hold {
    n: usize,
    /// Per sensor, the other sensors nearest first along the tree.
    order: Vec<Vec<usize>>,
    /// Per sensor, the frame's present poses at the last frame it was
    /// present (`n * n`, [`MISSING`] where absent); `seen` once it was.
    last: Vec<Pose>,
    seen: Vec<bool>,
    /// Each sensor's pose in the rest T-pose.
    rest: Vec<Pose>,
    /// This frame's present poses.
    now: Vec<Pose>,
}

impl Hold {
    pub fn new(subject: &Subject) -> Hold {
        let n = subject.sensors().len();
        let t = &subject.template;
        let ns = subject.segments.len();
        let mut order = vec![Vec::new(); n];
        for s in 0..ns {
            let Some(i) = subject.segments[s].sensor else { continue };
            // breadth first from the sensor's segment, as the take's fill orders them
            let mut seen = vec![false; ns];
            let mut queue = std::collections::VecDeque::from([s]);
            seen[s] = true;
            while let Some(x) = queue.pop_front() {
                if let Some(k) = subject.segments[x].sensor.filter(|_| x != s) {
                    order[i].push(k);
                }
                let seg = &t.segments[x];
                for y in seg.parent.into_iter().chain(seg.children.iter().copied()) {
                    if !seen[y] {
                        seen[y] = true;
                        queue.push_back(y);
                    }
                }
            }
        }
        // the rest T-pose: every segment in its rest rotation, joined from the root
        let posed: Vec<Pose> = subject.segments.iter().map(|s| Pose::new(s.rest, Vec3::ZERO)).collect();
        let mut joined = vec![Pose::IDENTITY; ns];
        crate::solve::join::join(subject, &posed, &mut joined);
        let mut rest = vec![Pose::IDENTITY; n];
        for (s, seg) in subject.segments.iter().enumerate() {
            if let Some(i) = seg.sensor {
                rest[i] = joined[s];
            }
        }
        Hold { n, order, last: vec![MISSING; n * n], seen: vec![false; n], rest, now: vec![MISSING; n] }
    }

    /// Fills the missing samples of one frame in place (subject order, NaN =
    /// missing) and lists them in `filled`; a sensor that cannot be filled
    /// (nothing present now, never seen) stays missing and is not listed.
    pub fn fill(&mut self, pos: &mut [Vec3], quats: &mut [Quat], filled: &mut Vec<usize>) {
        let n = self.n;
        filled.clear();
        for i in 0..n {
            let present = !pos[i].x.is_nan() && !quats[i].x.is_nan();
            // the pose of the sample's rotation matrix, as a take's fill reads it
            self.now[i] = if present { Pose::new(quat_from_mat(&Mat3::from_quat(quats[i])), pos[i]) } else { MISSING };
        }
        for i in 0..n {
            if is_present(&self.now[i]) {
                continue;
            }
            let then = &self.last[i * n..(i + 1) * n];
            let now = &self.now;
            let world = if self.seen[i] {
                match self.order[i].iter().find(|&&k| is_present(&now[k]) && is_present(&then[k])) {
                    Some(&k) => now[k].mul(&then[k].inverse().mul(&then[i])),
                    None => then[i],
                }
            } else {
                match self.order[i].iter().find(|&&k| is_present(&now[k])) {
                    Some(&k) => now[k].mul(&self.rest[k].inverse().mul(&self.rest[i])),
                    None => continue,
                }
            };
            pos[i] = world.t;
            quats[i] = world.r;
            filled.push(i);
        }
        for i in 0..n {
            if is_present(&self.now[i]) {
                self.last[i * n..(i + 1) * n].copy_from_slice(&self.now);
                self.seen[i] = true;
            }
        }
    }
}
