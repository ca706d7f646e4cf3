//! `DIR/model.osim` and `DIR/motion.mot` (`--export osim`): the calibrated
//! skeleton as an OpenSim model and the take as its coordinates per frame,
//! so that OpenSim plays the take on the model (docs/formats.md,
//! "model.osim and motion.mot").
//!
//! - **Bodies**: one per template segment (its name), the body frame the
//!   BVH's joint frame: origin at the segment's proximal joint (the root
//!   point for the root), axes those of the rest T-pose (+x the subject's
//!   left, +y up, +z forward). OpenSim is Y-up and in metres: with another
//!   `--up` the world is turned by the rotation `U` of the glTF character
//!   ([`crate::export::character::up_rotation`]).
//! - **Joints** (named as the BVH's), located at the calibrated joint
//!   centres of the rest skeleton (the BVH's OFFSETs): a `FreeJoint` at the
//!   root, a `BallJoint` for a ball joint, a `PinJoint` about the detected
//!   hinge axis for a hinge, a `WeldJoint` for a fixed joint, welded at the
//!   take's mean relative rotation.
//! - **Coordinates**: `JOINT_rx, _ry, _rz` (body-fixed X-Y-Z angles of the
//!   joint's rotation, OpenSim's sequence for balls and the free joint's
//!   rotation), `JOINT_tx, _ty, _tz` (the root's position in ground) and
//!   `JOINT_angle` (a pin's angle about its axis), continuous over frames.
//!   A pin follows its child bone: the angle that brings the bone's far end
//!   (the next joint) closest to where the take has it; the rest of a
//!   hinge's rotation, and a fixed joint's movement about its mean, are not
//!   in the model, and the bodies past them are turned back to the take's
//!   orientations by their own joints.
//! - **Markers**: one per virtual marker of `markers.trc` (same names), fixed
//!   in its body, so that OpenSim's Scale and IK tools read the TRC against
//!   the model directly.

mod model;

use crate::error::Result;
use crate::export::bvh::{global_rotations, near_of};
use crate::export::character::{up_rotation, RestSkeleton};
use crate::export::{Context, ExportOptions, Exporter};
use crate::maths::{Mat3, Quat, Vec3};
use crate::solve::Solution;
use crate::subject::JointKind;
use std::path::Path;

pub struct Osim;

impl Exporter for Osim {
    fn name(&self) -> &'static str {
        "osim"
    }
    fn description(&self) -> &'static str {
        "model.osim and motion.mot: the calibrated skeleton as an OpenSim model and its coordinates per frame"
    }
    fn default_on(&self) -> bool {
        false
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["model.osim", "motion.mot"]
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        write(ctx.sol, ctx.options, &dir.join("model.osim"), &dir.join("motion.mot"))
    }
}

/// Writes the model and its motion, each atomically.
pub fn write(sol: &Solution, opts: &ExportOptions, model_path: &Path, motion_path: &Path) -> Result<()> {
    let joints = model_joints(sol);
    let motion = coordinates(sol, &joints, up_rotation(opts.character.up));
    let xml = model::render(sol, &joints, &motion, &opts.markers);
    crate::io::fs::write_atomic(model_path, xml.as_bytes())?;
    crate::io::fs::write_atomic_with(motion_path, |w| write_mot(&motion, w))
}

/// How a segment hangs from its parent in the model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Kind {
    Free,
    Ball,
    /// The joint frame in the parent body (and the child body at rest): its
    /// Z axis is the hinge axis.
    Pin(Quat),
    /// The child's fixed rotation relative to its parent body.
    Weld(Quat),
}

/// One joint of the model: the segment it moves, its kind and coordinates.
#[derive(Clone, Debug)]
pub struct ModelJoint {
    pub segment: usize,
    pub kind: Kind,
    pub coordinates: Vec<String>,
}

/// The model's joints in the BVH's depth-first order (parents first).
pub fn model_joints(sol: &Solution) -> Vec<ModelJoint> {
    let cal = &sol.subject;
    let t = &cal.template;
    crate::export::bvh::dfs_order(cal)
        .into_iter()
        .map(|s| {
            let name = &t.segments[s].joint;
            let kind = match &cal.joints[s] {
                None => Kind::Free,
                Some(j) => match (j.kind, j.axis) {
                    (JointKind::Hinge, Some((ap, _))) => {
                        // the axis in the parent's body frame (its rest axes)
                        let h = (cal.segments[j.parent].rest * ap).normalize();
                        Kind::Pin(crate::maths::swing(Vec3::Z, h))
                    }
                    (JointKind::Fixed, _) => Kind::Weld(mean_local_rotation(sol, s)),
                    _ => Kind::Ball,
                },
            };
            let c = |suffix: &str| format!("{name}_{suffix}");
            let coordinates = match kind {
                Kind::Free => ["rx", "ry", "rz", "tx", "ty", "tz"].map(c).to_vec(),
                Kind::Ball => ["rx", "ry", "rz"].map(c).to_vec(),
                Kind::Pin(_) => vec![c("angle")],
                Kind::Weld(_) => vec![],
            };
            ModelJoint { segment: s, kind, coordinates }
        })
        .collect()
}

/// The mean over the take of segment `s`'s BVH rotation relative to its
/// parent: the sign-aligned quaternions summed and normalised.
fn mean_local_rotation(sol: &Solution, s: usize) -> Quat {
    let cal = &sol.subject;
    let p = cal.template.segments[s].parent.expect("a joint has a parent");
    let mut sum = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
    let mut first: Option<Quat> = None;
    for f in 0..sol.frames {
        let fr = sol.joined_frame(f);
        let (gp, gs) = (fr[p].r * cal.segments[p].rest.conjugate(), fr[s].r * cal.segments[s].rest.conjugate());
        let q = (gp.conjugate() * gs).normalize();
        let q = if first.get_or_insert(q).dot(q) < 0.0 { -q } else { q };
        sum += q;
    }
    if sum.length() > 0.0 {
        sum.normalize()
    } else {
        Quat::IDENTITY
    }
}

/// Body-fixed X-Y-Z angles (radians) of a rotation: `R = Rx(a) Ry(b) Rz(c)`,
/// OpenSim's sequence for frame orientations, balls and the free joint.
pub fn euler_xyz(q: Quat) -> [f64; 3] {
    let m = Mat3::from_quat(q);
    // R[row][col] = m.col(col)[row]
    let b = m.z_axis.x.clamp(-1.0, 1.0).asin();
    let a = (-m.z_axis.y).atan2(m.z_axis.z);
    let c = (-m.y_axis.x).atan2(m.x_axis.x);
    [a, b, c]
}

pub fn from_euler_xyz([a, b, c]: [f64; 3]) -> Quat {
    Quat::from_rotation_x(a) * Quat::from_rotation_y(b) * Quat::from_rotation_z(c)
}

/// The coordinates of every frame.
pub struct Motion {
    /// Coordinate names in model order.
    pub names: Vec<String>,
    /// True for a translation (metres), false for an angle (radians).
    pub translational: Vec<bool>,
    pub fps: f64,
    /// `frame * names + coordinate`.
    pub values: Vec<f64>,
}

impl Motion {
    pub fn frames(&self) -> usize {
        self.values.len() / self.names.len().max(1)
    }
    /// Smallest and largest value of coordinate `k` over the take.
    pub fn range(&self, k: usize) -> (f64, f64) {
        let n = self.names.len();
        self.values
            .iter()
            .skip(k)
            .step_by(n)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)))
    }
}

/// The pin angle that brings the child's bone `b` (its body frame) closest
/// to where the relative rotation `l` takes it: the angle about `Z` of the
/// pin frame `q` between the bone's projections at rest and in the take; the
/// twist about the axis when the bone lies along it.
fn pin_angle(q: Quat, l: Quat, b: Option<Vec3>) -> f64 {
    let lp = q.conjugate() * l * q;
    if let Some(b) = b.map(|b| q.conjugate() * b) {
        let moved = lp * b;
        let (u, v) = (Vec3::new(b.x, b.y, 0.0), Vec3::new(moved.x, moved.y, 0.0));
        if u.length() > 1e-9 && v.length() > 1e-9 {
            return u.cross(v).z.atan2(u.dot(v));
        }
    }
    2.0 * lp.z.atan2(lp.w)
}

/// The coordinates of the take (world turned by `u` to Y-up), each
/// continuous over the frames.
pub fn coordinates(sol: &Solution, joints: &[ModelJoint], u: Quat) -> Motion {
    let cal = &sol.subject;
    let t = &cal.template;
    let ns = cal.segments.len();
    let rest = RestSkeleton::new(cal);
    let bone: Vec<Option<Vec3>> = (0..ns).map(|s| rest.bone_end[s].map(|e| e - rest.joints[s])).collect();
    let names: Vec<String> = joints.iter().flat_map(|j| j.coordinates.iter().cloned()).collect();
    let translational = joints
        .iter()
        .flat_map(|j| j.coordinates.iter().map(|c| c.ends_with("_tx") || c.ends_with("_ty") || c.ends_with("_tz")))
        .collect();
    let nc = names.len();
    let mut values = Vec::with_capacity(sol.frames * nc);
    let mut prev: Vec<Option<[f64; 3]>> = vec![None; ns];
    let mut prev_pin: Vec<f64> = vec![0.0; ns];
    let mut go = vec![Quat::IDENTITY; ns];
    for f in 0..sol.frames {
        let fr = sol.joined_frame(f);
        let g: Vec<Quat> = global_rotations(cal, fr).into_iter().map(|q| (u * q).normalize()).collect();
        for j in joints {
            let s = j.segment;
            let parent = t.segments[s].parent.map(|p| go[p]).unwrap_or(Quat::IDENTITY);
            let l = (parent.conjugate() * g[s]).normalize();
            match j.kind {
                Kind::Free | Kind::Ball => {
                    let e = near_of(euler_xyz(l), prev[s]);
                    prev[s] = Some(e);
                    values.extend_from_slice(&e);
                    if j.kind == Kind::Free {
                        let p = u * fr[s].apply(cal.segments[s].proximal);
                        values.extend_from_slice(&[p.x, p.y, p.z]);
                    }
                    go[s] = g[s];
                }
                Kind::Pin(q) => {
                    let a = pin_angle(q, l, bone[s]);
                    // continuous: the whole turn nearest the previous frame's
                    let tau = std::f64::consts::TAU;
                    let a = if f == 0 { a } else { a - tau * ((a - prev_pin[s]) / tau).round() };
                    prev_pin[s] = a;
                    values.push(a);
                    go[s] = (parent * q * Quat::from_rotation_z(a) * q.conjugate()).normalize();
                }
                Kind::Weld(w) => go[s] = (parent * w).normalize(),
            }
        }
    }
    Motion { names, translational, fps: sol.fps, values }
}

/// OpenSim's storage format: a header ending in `endheader`, then `time`
/// and the coordinates, tab-separated; angles in degrees (`inDegrees=yes`).
fn write_mot(m: &Motion, w: &mut dyn std::io::Write) -> std::io::Result<()> {
    use crate::export::bvh::push_fixed6;
    let n = m.names.len();
    let frames = m.frames();
    write!(w, "motion\nversion=1\nnRows={frames}\nnColumns={}\ninDegrees=yes\nendheader\ntime", n + 1)?;
    for c in &m.names {
        write!(w, "\t{c}")?;
    }
    writeln!(w)?;
    let mut line = Vec::with_capacity(16 * (n + 1));
    for f in 0..frames {
        line.clear();
        push_fixed6(&mut line, f as f64 / m.fps);
        for (k, &v) in m.values[f * n..(f + 1) * n].iter().enumerate() {
            line.push(b'\t');
            push_fixed6(&mut line, if m.translational[k] { v } else { v.to_degrees() });
        }
        line.push(b'\n');
        w.write_all(&line)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
