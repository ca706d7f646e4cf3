//! One solved frame of a live session: what a front end draws, sends or
//! writes, in the arrays' conventions ([`crate::export::arrays`]): one
//! "joint" per template segment (its proximal joint; the root point for the
//! root), in template order.

use crate::maths::{Pose as Rigid, Quat, Vec3};
use crate::subject::Subject;

/// A frame solved by a [`crate::live::Session`].
#[derive(Clone, Debug)]
pub struct Pose {
    /// The frame's number in the session (0 for the first pushed).
    pub frame: usize,
    /// The time given with the frame, else `frame / fps`.
    pub time: f64,
    /// False when the frame could not be solved (no sensor present and none
    /// seen before): every array is NaN.
    pub solved: bool,
    /// World joint centres of the joined skeleton (m).
    pub joint_positions: Vec<Vec3>,
    /// BVH local rotations (rest -> current, relative to the parent joint;
    /// world for the root), the sign of each joint's quaternion continuous
    /// from the frame before.
    pub local_rotations: Vec<Quat>,
    /// The root point (m): the BVH's position channels.
    pub root_translation: Vec3,
    /// Gap (m) at every joint of the relaxed bones before the joining (0 for
    /// the root).
    pub gaps: Vec<f64>,
    /// Relaxation steps of the sensored skeleton and of the chains.
    pub steps: u32,
    pub chain_steps: u32,
    /// Subject sensors (indices into [`Subject::sensors`]) filled: missing
    /// in the frame, or rejected.
    pub filled: Vec<usize>,
    /// Subject sensors whose sample was rejected as a glitch.
    pub rejected: Vec<usize>,
    /// The relaxation reached its step cap: this is its state there.
    pub not_converged: bool,
    /// Joined segment poses (segment frames, world).
    pub segments: Vec<Rigid>,
}

impl Pose {
    pub(crate) fn new(ns: usize) -> Pose {
        Pose {
            frame: 0,
            time: 0.0,
            solved: false,
            joint_positions: vec![Vec3::NAN; ns],
            local_rotations: vec![Quat::NAN; ns],
            root_translation: Vec3::NAN,
            gaps: vec![f64::NAN; ns],
            steps: 0,
            chain_steps: 0,
            filled: Vec::new(),
            rejected: Vec::new(),
            not_converged: false,
            segments: vec![Rigid::IDENTITY; ns],
        }
    }

    /// Marks the frame unsolved (every array NaN).
    pub(crate) fn clear(&mut self) {
        self.solved = false;
        self.joint_positions.fill(Vec3::NAN);
        self.local_rotations.fill(Quat::NAN);
        self.root_translation = Vec3::NAN;
        self.gaps.fill(f64::NAN);
        self.steps = 0;
        self.chain_steps = 0;
        self.not_converged = false;
    }

    /// The arrays of a joined frame (`self.segments`): joint centres and the
    /// BVH's local rotations, `rest⁻¹`-relative as
    /// `crate::export::bvh::global_rotations` defines them, each sign
    /// closest to `prev` (the frame before's, `w >= 0` at the first).
    pub(crate) fn derive(&mut self, subject: &Subject, prev: Option<&[Quat]>, global: &mut [Quat]) {
        for (((o, s), p), g) in
            self.joint_positions.iter_mut().zip(&subject.segments).zip(&self.segments).zip(global.iter_mut())
        {
            *o = p.apply(s.proximal);
            *g = (p.r * s.rest.conjugate()).normalize();
        }
        self.root_translation = self.joint_positions[0];
        for (s, o) in self.local_rotations.iter_mut().enumerate() {
            let q = match subject.template.segments[s].parent {
                None => global[s],
                Some(p) => global[p].conjugate() * global[s],
            };
            let q = q.normalize();
            let flip = match prev {
                Some(prev) if prev[s].is_finite() => prev[s].dot(q) < 0.0,
                _ => q.w < 0.0,
            };
            *o = if flip { -q } else { q };
        }
    }
}
