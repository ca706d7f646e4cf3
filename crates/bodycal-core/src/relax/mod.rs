//! Step 2: closing the joint gaps with the seed's spring model (section
//! 3.2, eqs. 8-19).
//!
//! Every segment is a rigid bone with mass `M = l * density` at its centre
//! and a box inertia `d_x, d_y, l` with the bone along local z (eqs. 10-13).
//! Forces act on bone end points:
//! - (a) joint springs `F = -k (v2 - v1)` (eq. 8);
//! - (b) chain tension between the far ends of consecutive unsensored bones,
//!   natural length `L1 + L2` (eq. 9);
//! - (c) twist limits: two points `d_w` off the joint, across the bone, pulled
//!   with `k/2` each towards the leader bone's points (chain bones follow
//!   their neighbours; across a hinge the child follows the parent along the
//!   hinge axis, so the hinge may flex but not twist or bend sideways);
//! - (d) anchors of every sensored end point to its fixed-joint-vector
//!   position.
//!
//! The update is first order (acceleration taken as velocity): eqs. (14)-(19)
//! with quaternion increments, renormalised every step.
//!
//! NOTE: the unsensored chains carry no measurement, so their springs pull
//! only the chain bones, never the sensored bones they hang between (the
//! one-way coupling the seed uses for force (c)); a chain therefore cannot
//! pull measured bones away from their data.

mod lanes;
mod newton;
mod schedule;

use schedule::ChainPass;

use crate::maths::{quat_from_rotvec, Mat3, Pose, Quat, Vec3};
use crate::subject::{JointKind, Subject};
use crate::take::Take;
use rayon::prelude::*;

/// Parameters of the spring model, SI units (see [`RelaxOptions::default`]).
#[derive(Clone, Debug)]
pub struct RelaxOptions {
    /// Joint spring constant `k` (force per metre of gap).
    pub spring: f64,
    /// Anchor constant (force (d)).
    pub anchor: f64,
    /// Chain tension constant (force (b)).
    pub tension: f64,
    /// Twist limit offset `d_w` (m) (force (c)).
    pub twist_offset: f64,
    /// Bone density `m` (mass per metre) of `M = l m`.
    pub density: f64,
    /// Box cross-section `d_x = d_y` (m) of the inertia (eqs. 10-12).
    pub box_size: f64,
    /// Step cap per frame.
    pub steps: usize,
    /// Stop a frame once its end points are estimated within this distance
    /// (m) of the converged state.
    pub tolerance: f64,
    /// Start each frame from the previous frame's correction (3.2.2).
    pub warm_start: bool,
    /// Frames per chunk of the sensored skeleton; each chunk starts cold
    /// from its first frame (the chains run in one pass over all frames).
    pub chunk: usize,
    /// Step `Δt`; `None` = `dt_safety / λ_max` of the linearised update.
    pub dt: Option<f64>,
    pub dt_safety: f64,
    /// How to reach the minimum: the seed's first-order integrator, or
    /// Newton's method on the same forces (the default; same minimum, far
    /// fewer iterations; falls back to the integrator on a frame it cannot
    /// solve).
    pub solver: Solver,
}

crate::choices! {
/// The solver of the relaxation (`--solver`).
#[derive(Default)]
pub enum Solver ("solver") {
    /// Newton's method on the force and torque balance (see `relax/newton.rs`).
    #[default]
    Newton = "newton",
    /// The seed's eqs. (14)-(19), one step at a time.
    Seed = "seed",
}
}

impl RelaxOptions {
    /// Checks every parameter (finite, in a plausible range); an error names
    /// the option. `tolerance` is set in millimetres by the front ends
    /// (`tolerance_mm`) and checked so.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::options::check_range;
        check_range("spring", self.spring, 0.0, true, 1e6, "")?;
        check_range("anchor", self.anchor, 0.0, false, 1e6, "")?;
        check_range("tension", self.tension, 0.0, false, 1e6, "")?;
        check_range("twist_offset", self.twist_offset, 0.0, true, 1.0, " m")?;
        check_range("density", self.density, 0.0, true, 1e6, " per m")?;
        check_range("box_size", self.box_size, 0.0, true, 1.0, " m")?;
        check_range("tolerance_mm", self.tolerance * 1e3, 0.0, false, 1e3, " mm")?;
        check_range("steps", self.steps as f64, 0.0, false, 1e7, "")?;
        check_range("chunk", self.chunk as f64, 1.0, false, 1e9, " frames")?;
        check_range("dt_safety", self.dt_safety, 0.0, true, 2.0, "")?;
        if let Some(dt) = self.dt {
            check_range("dt", dt, 0.0, true, 1e3, "")?;
        }
        Ok(())
    }
}

impl Default for RelaxOptions {
    /// The seed's Table 1 re-expressed in SI units. The paper's numbers fit
    /// centimetres: `k = 2.5`, anchor `0.6`, `d_w = 2 cm`, density `0.08` per
    /// cm. The minimum of the energy depends only on the ratios of the spring
    /// constants and on `d_w`, so the constants are kept (per metre) and
    /// `d_w = 0.02 m`; the density becomes 8 per metre (the same masses);
    /// `Δt` is derived from the stiffness (the paper does not give it).
    fn default() -> Self {
        RelaxOptions {
            spring: 2.5,
            anchor: 0.6,
            tension: 0.25,
            twist_offset: 0.02,
            density: 8.0,
            box_size: 0.1,
            steps: 1000,
            tolerance: 1e-5,
            warm_start: true,
            chunk: 256,
            dt: None,
            dt_safety: 0.9,
            solver: Solver::Newton,
        }
    }
}

#[derive(Clone, Debug)]
struct Bone {
    /// Body frame (bone along +z, origin at the centre) in the segment frame.
    a: Quat,
    /// Centre of mass in the segment frame.
    com: Vec3,
    inv_mass: f64,
    /// Inverse principal moments (body axes).
    inv_inertia: Vec3,
    sensored: bool,
    /// Unit lateral axis in body coordinates (for twist springs).
    lateral: Vec3,
    /// The segment's rest rotation (segment frame -> canonical axes).
    rest: Quat,
}

#[derive(Clone, Copy, Debug)]
struct JointSpring {
    parent: usize,
    a: Vec3,
    child: usize,
    b: Vec3,
    /// Which sides feel the force.
    on_parent: bool,
    on_child: bool,
}

#[derive(Clone, Copy, Debug)]
struct Anchor {
    bone: usize,
    p: Vec3,
}

#[derive(Clone, Copy, Debug)]
struct Tension {
    b1: usize,
    p1: Vec3,
    b2: usize,
    p2: Vec3,
    rest: f64,
}

#[derive(Clone, Copy, Debug)]
struct Twist {
    follower: usize,
    f_point: Vec3,
    f_axis: Vec3,
    leader: usize,
    l_point: Vec3,
    l_axis: Vec3,
}

/// A set of springs acting on a set of bones, with its own step.
#[derive(Clone, Debug, Default)]
struct Springs {
    joints: Vec<JointSpring>,
    anchors: Vec<Anchor>,
    tensions: Vec<Tension>,
    twists: Vec<Twist>,
    /// The bones this set moves.
    bones: Vec<usize>,
    dt: f64,
}

/// The spring model of a calibrated skeleton.
///
/// NOTE: with the one-way coupling of the chains, the forces on the sensored
/// bones do not depend on the chain bones, so a frame relaxes in two phases
/// that reach the same minimum as relaxing everything at once: the sensored
/// skeleton first, then each chain between its (now converged) ends, each
/// with the stable step of its own stiffness. A final pass closes each chain
/// exactly between its ends (the least-norm bone rotations that close it, or
/// FABRIK where those cannot, with the chain's fixed bone lengths, keeping
/// each bone's twist), so that joining from the root does not carry a
/// chain's residual gap into the bones beyond it.
#[derive(Clone, Debug)]
pub struct Model {
    bones: Vec<Bone>,
    sensored: Springs,
    chain: Springs,
    /// Leaf bones and their End Site (body coordinates).
    ends: Vec<(usize, Vec3)>,
    sensor: Vec<Option<usize>>,
    /// (top, chain bones, bottom, bone length, top joint point, bottom joint point)
    chains: Vec<ChainInfo>,
    pub dt: f64,
    opts: RelaxOptions,
    plans: (newton::Plan, newton::Plan),
}

#[derive(Clone, Debug)]
struct ChainInfo {
    top: usize,
    segs: Vec<usize>,
    bottom: usize,
    length: f64,
    /// Attachment points in the end bones' body coordinates.
    top_point: Vec3,
    bottom_point: Vec3,
    /// Each chain bone's proximal and distal points (body coordinates).
    ends: Vec<(Vec3, Vec3)>,
    /// The bow's shape along the chord ([`Model::place_chain`]): `sin(π m / n)`
    /// at the chain's joints `m = 0..=n`, and its squared steps.
    bow: Vec<f64>,
    bow_steps: Vec<f64>,
}

/// Called with the state after every step of [`Model::run`].
type Observer<'a> = &'a mut dyn FnMut(&[Pose]);

/// Joints of a chain (ends included) whose points are kept on the stack;
/// a longer chain keeps them on the heap, with the same arithmetic.
const BOW_POINTS: usize = 16;

/// `len` points, zero: in `stack` when they fit, else in `heap`.
fn points<'a>(stack: &'a mut [Vec3; BOW_POINTS], heap: &'a mut Vec<Vec3>, len: usize) -> &'a mut [Vec3] {
    if len <= BOW_POINTS {
        &mut stack[..len]
    } else {
        heap.clear();
        heap.resize(len, Vec3::ZERO);
        heap
    }
}

/// The bow's shape for `n` chain bones: `sin(π m / n)` at the joints
/// `m = 0..=n`, and the squared steps between them.
fn bow_shape(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut sins = vec![0.0; n + 1];
    for (m, s) in sins.iter_mut().enumerate() {
        *s = (std::f64::consts::PI * m as f64 / n as f64).sin();
    }
    let mut ds = vec![0.0; n];
    for m in 0..n {
        ds[m] = (sins[m + 1] - sins[m]).powi(2);
    }
    (sins, ds)
}

/// Per-frame outcome of the relaxation.
#[derive(Clone, Debug, Default)]
pub struct FrameStats {
    /// Steps of the sensored skeleton.
    pub steps: u32,
    /// Steps of the chains.
    pub chain_steps: u32,
    pub energy: f64,
}

/// The relaxed skeleton of a whole take.
#[derive(Clone, Debug)]
pub struct Relaxed {
    /// World pose of every segment frame, `frame * segments + segment`.
    pub poses: Vec<Pose>,
    pub stats: Vec<FrameStats>,
    pub segments: usize,
}

impl Relaxed {
    pub fn pose(&self, f: usize, s: usize) -> Pose {
        self.poses[f * self.segments + s]
    }
}

impl Model {
    pub fn new(cal: &Subject, opts: &RelaxOptions) -> Model {
        let t = &cal.template;
        let mut bones = Vec::with_capacity(cal.segments.len());
        for (s, seg) in cal.segments.iter().enumerate() {
            let is_chain = t.segments[s].chain.is_some();
            let end = seg.primary_end().unwrap_or(seg.proximal + seg.rest.conjugate() * t.segments[s].rest * 0.1);
            let axis = (end - seg.proximal).try_normalize().unwrap_or(Vec3::Z);
            let len = (end - seg.proximal).length().max(0.02);
            // lateral: the rest frame's x axis, in segment coordinates, made
            // perpendicular to the bone
            let lat = seg.rest.conjugate() * Vec3::X;
            let lat = (lat - axis * lat.dot(axis)).try_normalize().unwrap_or_else(|| axis.any_orthonormal_vector());
            let y = axis.cross(lat);
            let a = Quat::from_mat3(&crate::maths::Mat3::from_cols(lat, y, axis)).normalize();
            let com = (seg.proximal + end) * 0.5;
            // NOTE: a branching segment (pelvis, chest) is boxed around all
            // its joints, not only its primary axis, so its mass and inertia
            // stay in proportion to the lever arms of its springs.
            let reach = seg
                .distal
                .iter()
                .map(|d| d.1)
                .chain([seg.proximal, end])
                .map(|x| 2.0 * (x - com).length())
                .fold(0.0, f64::max);
            let len = len.max(reach);
            let m = len * opts.density;
            let d = opts.box_size;
            // eqs. (10)-(13)
            let inertia =
                Vec3::new(m / 12.0 * (d * d + len * len), m / 12.0 * (d * d + len * len), m / 12.0 * (2.0 * d * d));
            bones.push(Bone {
                a,
                com,
                inv_mass: 1.0 / m,
                inv_inertia: inertia.recip(),
                sensored: seg.sensor.is_some() && !is_chain,
                lateral: Vec3::X,
                rest: seg.rest,
            });
        }
        let body = |s: usize, x: Vec3| bones[s].a.conjugate() * (x - bones[s].com);
        let mut sensored = Springs::default();
        let mut chain = Springs::default();
        for j in cal.joint_list() {
            let (p, c) = (j.parent, j.child);
            let (ps, cs) = (bones[p].sensored, bones[c].sensored);
            let set = if ps && cs { &mut sensored } else { &mut chain };
            set.joints.push(JointSpring {
                parent: p,
                a: body(p, j.in_parent),
                child: c,
                b: body(c, j.in_child),
                // a chain bone always feels the spring, a sensored bone only
                // when the other side is sensored too
                on_parent: !ps || cs,
                on_child: !cs || ps,
            });
            if !ps || !cs {
                // chain bones follow the twist of their neighbours
                let lat = |s: usize| bones[s].lateral;
                if !cs {
                    set.twists.push(Twist {
                        follower: c,
                        f_point: body(c, j.in_child),
                        f_axis: lat(c),
                        leader: p,
                        l_point: body(p, j.in_parent),
                        l_axis: lat(p),
                    });
                }
                if !ps {
                    set.twists.push(Twist {
                        follower: p,
                        f_point: body(p, j.in_parent),
                        f_axis: lat(p),
                        leader: c,
                        l_point: body(c, j.in_child),
                        l_axis: lat(c),
                    });
                }
            } else if j.kind == JointKind::Hinge {
                let (ap, ac) = j.axis.expect("hinge axis");
                set.twists.push(Twist {
                    follower: c,
                    f_point: body(c, j.in_child),
                    f_axis: bones[c].a.conjugate() * ac,
                    leader: p,
                    l_point: body(p, j.in_parent),
                    l_axis: bones[p].a.conjugate() * ap,
                });
            }
        }
        for (s, seg) in cal.segments.iter().enumerate() {
            if !bones[s].sensored {
                continue;
            }
            if cal.joints[s].is_some() {
                sensored.anchors.push(Anchor { bone: s, p: body(s, seg.proximal) });
            }
            for &(_, x) in &seg.distal {
                sensored.anchors.push(Anchor { bone: s, p: body(s, x) });
            }
            if let Some(e) = seg.end {
                sensored.anchors.push(Anchor { bone: s, p: body(s, e) });
            }
        }
        let mut chains = Vec::new();
        for (ci, ch) in t.chains.iter().enumerate() {
            let l = cal.chain_bone_lengths[ci];
            for w in ch.segments.windows(2) {
                chain.tensions.push(Tension {
                    b1: w[0],
                    p1: body(w[0], Vec3::ZERO),
                    b2: w[1],
                    p2: body(w[1], Vec3::Z * l),
                    rest: 2.0 * l,
                });
            }
            let first = cal.joints[ch.segments[0]].as_ref().expect("chain joint");
            let last = cal.joints[ch.bottom].as_ref().expect("chain joint");
            let (bow, bow_steps) = bow_shape(ch.segments.len());
            chains.push(ChainInfo {
                top: ch.top,
                segs: ch.segments.clone(),
                bottom: ch.bottom,
                length: l,
                top_point: body(ch.top, first.in_parent),
                bottom_point: body(ch.bottom, last.in_child),
                ends: ch.segments.iter().map(|&s| (body(s, Vec3::ZERO), body(s, Vec3::Z * l))).collect(),
                bow,
                bow_steps,
            });
        }
        sensored.bones = (0..bones.len()).filter(|&b| bones[b].sensored).collect();
        chain.bones = (0..bones.len()).filter(|&b| !bones[b].sensored).collect();
        let ends = (0..cal.segments.len()).filter_map(|s| cal.segments[s].end.map(|e| (s, body(s, e)))).collect();
        let sensor = cal.segments.iter().map(|s| s.sensor).collect();
        let plans = (newton::Plan::new(&sensored, bones.len()), newton::Plan::new(&chain, bones.len()));
        let mut model = Model { bones, sensored, chain, ends, sensor, chains, dt: 0.0, opts: opts.clone(), plans };
        let ls = model.lambda_max(&model.sensored);
        let lc = model.lambda_max(&model.chain);
        model.sensored.dt = opts.dt.unwrap_or(opts.dt_safety / ls);
        model.chain.dt = opts.dt.unwrap_or(opts.dt_safety / lc);
        model.dt = model.sensored.dt;
        model
    }

    /// A bound on the largest eigenvalue of the linearised update (per unit
    /// `Δt`) of a spring set: twice the diagonal stiffness over mass or
    /// inertia of the stiffest bone and axis (Gershgorin).
    fn lambda_max(&self, set: &Springs) -> f64 {
        let o = &self.opts;
        let n = self.bones.len();
        let mut trans = vec![0.0; n];
        let mut rot = vec![Vec3::ZERO; n];
        let mut add = |b: usize, p: Vec3, k: f64| {
            trans[b] += k;
            // stiffness about body axis e: k |p x e|^2
            rot[b] += Vec3::new(p.y * p.y + p.z * p.z, p.x * p.x + p.z * p.z, p.x * p.x + p.y * p.y) * k;
        };
        for j in &set.joints {
            if j.on_parent {
                add(j.parent, j.a, o.spring);
            }
            if j.on_child {
                add(j.child, j.b, o.spring);
            }
        }
        for a in &set.anchors {
            add(a.bone, a.p, o.anchor);
        }
        for t in &set.tensions {
            add(t.b1, t.p1, o.tension);
            add(t.b2, t.p2, o.tension);
        }
        for t in &set.twists {
            for s in [-1.0, 1.0] {
                add(t.follower, t.f_point + t.f_axis * s * o.twist_offset, 0.5 * o.spring);
            }
        }
        let mut l: f64 = 1e-9;
        for &b in &set.bones {
            let bone = &self.bones[b];
            l = l.max(2.0 * trans[b] * bone.inv_mass);
            let r = rot[b] * bone.inv_inertia;
            l = l.max(2.0 * r.max_element());
        }
        l
    }

    pub fn bone_count(&self) -> usize {
        self.bones.len()
    }

    /// The stable steps of the sensored skeleton and of the chains.
    pub fn steps_dt(&self) -> (f64, f64) {
        (self.sensored.dt, self.chain.dt)
    }

    /// The fixed-joint-vector pose (body frames) of the sensored bones at
    /// frame `f` (the anchors' targets and the cold start), and the chains
    /// placed between their ends.
    pub fn fixed_state(&self, take: &Take, f: usize, state: &mut [Pose]) {
        self.sensored_state(take, f, state);
        for ch in &self.chains {
            self.place_chain(ch, state);
        }
    }

    /// The fixed-joint-vector pose of the sensored bones only (chain bones
    /// untouched: a warm start carries them over).
    fn sensored_state(&self, take: &Take, f: usize, state: &mut [Pose]) {
        for (b, s) in state.iter_mut().enumerate().take(self.bones.len()) {
            if let Some(p) = self.sensored_pose(take, f, b) {
                *s = p;
            }
        }
    }

    /// [`Model::sensored_state`] of one bone (`None` for a chain bone).
    #[inline]
    fn sensored_pose(&self, take: &Take, f: usize, b: usize) -> Option<Pose> {
        let bone = &self.bones[b];
        let i = self.sensor[b].filter(|_| bone.sensored)?;
        let r = crate::maths::quat_from_mat(&take.rotation(f, i));
        let p = take.position(f, i);
        Some(Pose::new((r * bone.a).normalize(), p + r * bone.com))
    }

    /// Places a chain's bones between its ends: orientation interpolated
    /// between the ends' rest frames, joints on a bow of the chain's length.
    fn place_chain(&self, ch: &ChainInfo, state: &mut [Pose]) {
        let a = state[ch.top].apply(ch.top_point);
        let b = state[ch.bottom].apply(ch.bottom_point);
        // rest -> world rotations of the ends
        let g = |s: usize| state[s].r * self.bones[s].a.conjugate() * self.bones[s].rest.conjugate();
        let (g_top, g_bot) = (g(ch.top), g(ch.bottom));
        let n = ch.segs.len();
        let chord = b - a;
        let c = chord.length();
        let dir = chord.try_normalize().unwrap_or(g_top * Vec3::Y);
        // bow backwards (against the chest's forward lean relative to the pelvis)
        let tilt = g_bot * Vec3::Y - g_top * Vec3::Y;
        let mut w = -(tilt + g_top * Vec3::Z * 1e-3);
        w = (w - dir * w.dot(dir)).try_normalize().unwrap_or_else(|| dir.any_orthonormal_vector());
        let sins = &ch.bow;
        let point = |m: usize, h: f64| a + chord * (m as f64 / n as f64) + w * (h * sins[m]);
        let total = ch.length * n as f64;
        let mut h = 0.0;
        if c < total {
            // the bow's height: w is across the chord, so the bow's length is
            // L(h) = Σ_m sqrt((c/n)² + h² (s_m+1 - s_m)²), convex and rising
            // in h. Newton from h = total (above the root: L(total) >= 2 total
            // for n >= 2) descends monotonically onto it.
            h = bow_height(&ch.bow_steps[..n], (c / n as f64).powi(2), total);
        }
        let (mut stack, mut heap) = ([Vec3::ZERO; BOW_POINTS], Vec::new());
        let p = points(&mut stack, &mut heap, n + 1);
        for (m, q) in p.iter_mut().enumerate() {
            *q = point(m, h);
        }
        for (m, &s) in ch.segs.iter().enumerate() {
            let frac = (m as f64 + 0.5) / n as f64;
            let gm = g_top.slerp(g_bot, frac);
            let d = (p[m + 1] - p[m]).try_normalize().unwrap_or(dir);
            let rest_dir = gm * self_rest_dir(&self.bones[s]);
            let seg_rot = crate::maths::swing(rest_dir, d) * gm * self.bones[s].rest;
            let body_rot = (seg_rot * self.bones[s].a).normalize();
            state[s] = Pose::new(body_rot, p[m] + seg_rot * self.bones[s].com);
        }
    }

    /// Relaxes one frame in place from `state`; `fixed` holds the anchors'
    /// targets (fixed-joint-vector poses).
    pub fn relax_frame(&self, fixed: &[Pose], state: &mut [Pose], scratch: &mut Scratch) -> FrameStats {
        let stats = self.relax_open(fixed, state, scratch);
        self.close_chains(state);
        stats
    }

    /// Relaxes one frame without the final closure of the chains (the state
    /// the next frame warm-starts from).
    fn relax_open(&self, fixed: &[Pose], state: &mut [Pose], scratch: &mut Scratch) -> FrameStats {
        let steps = self.solve_set(&self.sensored, &self.plans.0, fixed, state, scratch);
        let chain_steps = self.solve_set(&self.chain, &self.plans.1, fixed, state, scratch);
        FrameStats { steps, chain_steps, energy: self.energy(fixed, state) }
    }

    /// One spring set by the chosen solver (Newton falls back to the seed's
    /// integrator from where it started if it fails).
    fn solve_set(
        &self,
        set: &Springs,
        plan: &newton::Plan,
        fixed: &[Pose],
        state: &mut [Pose],
        scratch: &mut Scratch,
    ) -> u32 {
        if self.opts.solver == Solver::Newton {
            // NOTE: the chains carry a standing tension, so their arms' turning
            // under it (the geometric stiffness) matters; at full weight the
            // Newton matrix turns indefinite on bent chains, at half weight it
            // converges in about three iterations. The sensored skeleton has
            // no such tension: plain Gauss-Newton. On failure: Gauss-Newton
            // from where this frame started, then the seed's integrator from
            // the state of the smallest residual force either reached.
            //
            // NOTE: where Newton fails, it fails near a balance it cannot
            // close (a step that would shrink the residual further turns the
            // chain by far). On the bench take's 4 such frames (of the chains)
            // the integrator from the frame's start ran to its 1000-step cap
            // and left a residual Σ|g|² 20-570 times larger than Newton's
            // best; from Newton's best it stops after 2 steps.
            let geometric = if set.tensions.is_empty() { 0.0 } else { 0.5 };
            for &b in &set.bones {
                scratch.start[b] = state[b];
            }
            let mut best_merit = f64::INFINITY;
            for g in [geometric, 0.0] {
                if let Some(n) = self.newton(set, plan, fixed, state, &mut scratch.newton, &scratch.points, g) {
                    return n;
                }
                let merit = scratch.newton.best(&set.bones, &mut scratch.best);
                if merit < best_merit {
                    best_merit = merit;
                    for &b in &set.bones {
                        scratch.best_kept[b] = scratch.best[b];
                    }
                }
                for &b in &set.bones {
                    state[b] = scratch.start[b];
                }
                if g == 0.0 {
                    break;
                }
            }
            if best_merit.is_finite() {
                for &b in &set.bones {
                    state[b] = scratch.best_kept[b];
                }
            }
        }
        self.run(set, fixed, state, scratch, None)
    }

    /// The seed's Fig. 3 for one frame: `measure` (the sum of the End Sites'
    /// distances to their sensors after joining, for the report) of the
    /// segment poses, chains closed, before the first step and after every
    /// step of the relaxation, from a cold start (the fixed-joint-vector pose)
    /// or a warm start (the previous frame relaxed, its correction carried
    /// over). `take` is the prepared take; `f >= 1` for a warm start.
    pub fn trace(&self, take: &Take, f: usize, warm: bool, measure: &mut dyn FnMut(&[Pose]) -> f64) -> Vec<f64> {
        let nb = self.bones.len();
        let mut scratch = self.scratch();
        let mut fixed = vec![Pose::IDENTITY; nb];
        self.fixed_state(take, f, &mut fixed);
        let mut state = fixed.clone();
        if warm && f > 0 {
            let mut prev = vec![Pose::IDENTITY; nb];
            self.fixed_state(take, f - 1, &mut prev);
            let mut s = prev.clone();
            self.relax_frame(&prev, &mut s, &mut scratch);
            state.copy_from_slice(&s);
            self.warm_start(&prev, &fixed, &mut state);
        }
        let mut out = Vec::new();
        let mut seg = vec![Pose::IDENTITY; nb];
        let mut probe = state.clone();
        let mut observe = |st: &[Pose], out: &mut Vec<f64>| {
            probe.copy_from_slice(st);
            for ch in &self.chains {
                self.place_chain(ch, &mut probe);
            }
            self.close_chains(&mut probe);
            self.segment_poses(&probe, &mut seg);
            out.push(measure(&seg));
        };
        observe(&state, &mut out);
        self.run(&self.sensored, &fixed, &mut state, &mut scratch, Some(&mut |st: &[Pose]| observe(st, &mut out)));
        out
    }

    /// First-order integration (eqs. 14-19) of one spring set until the
    /// tolerance or the step cap.
    fn run(
        &self,
        set: &Springs,
        fixed: &[Pose],
        state: &mut [Pose],
        scratch: &mut Scratch,
        mut observe: Option<Observer>,
    ) -> u32 {
        let o = &self.opts;
        let dt = set.dt;
        let mut prev_step = f64::INFINITY;
        let mut steps = 0u32;
        if set.bones.is_empty() {
            return 0;
        }
        for _ in 0..o.steps {
            self.forces(set, fixed, state, scratch);
            let mut max_move: f64 = 0.0;
            for &b in &set.bones {
                let bone = &self.bones[b];
                let (f, n) = (scratch.force[b], scratch.torque[b]);
                let pose = &mut state[b];
                // eq. (14), first order: the force is taken as velocity
                let dx = f * (bone.inv_mass * dt);
                // eqs. (15)-(16): ω = I⁻¹ N in body axes
                let nb = pose.r.conjugate() * n;
                let w = pose.r * (nb * bone.inv_inertia);
                // eqs. (17)-(19): rotate by the increment ω Δt
                let dtheta = w * dt;
                pose.t += dx;
                let rot = quat_from_rotvec(dtheta);
                // how far the bone's spring points moved in this step
                for p in &scratch.points[b] {
                    let arm = pose.r * *p;
                    max_move = max_move.max((dx + rot * arm - arm).length());
                }
                pose.r = (rot * pose.r).normalize();
            }
            steps += 1;
            if let Some(obs) = observe.as_deref_mut() {
                obs(state);
            }
            // stop when the estimated distance to the minimum is below the
            // tolerance: for a linearly converging iteration with ratio ρ the
            // remaining motion is step ρ / (1 - ρ)
            if prev_step.is_finite() {
                let rho = (max_move / prev_step).min(0.999);
                if max_move * rho / (1.0 - rho) < o.tolerance || max_move < o.tolerance * 1e-3 {
                    break;
                }
            }
            prev_step = max_move;
        }
        steps
    }

    fn forces(&self, set: &Springs, fixed: &[Pose], state: &[Pose], s: &mut Scratch) {
        let o = &self.opts;
        for &b in &set.bones {
            s.force[b] = Vec3::ZERO;
            s.torque[b] = Vec3::ZERO;
        }
        let apply = |s: &mut Scratch, b: usize, at: Vec3, f: Vec3| {
            s.force[b] += f;
            s.torque[b] += (at - state[b].t).cross(f);
        };
        // (a) joint springs, eq. (8)
        for j in &set.joints {
            let v1 = state[j.parent].apply(j.a);
            let v2 = state[j.child].apply(j.b);
            let f = (v2 - v1) * o.spring;
            if j.on_parent {
                apply(s, j.parent, v1, f);
            }
            if j.on_child {
                apply(s, j.child, v2, -f);
            }
        }
        // (d) anchors to the fixed-joint-vector positions
        for a in &set.anchors {
            let v = state[a.bone].apply(a.p);
            let target = fixed[a.bone].apply(a.p);
            apply(s, a.bone, v, (target - v) * o.anchor);
        }
        // (b) chain tension, eq. (9)
        for t in &set.tensions {
            let v1 = state[t.b1].apply(t.p1);
            let v2 = state[t.b2].apply(t.p2);
            let d = v2 - v1;
            let len = d.length();
            if len > 1e-12 {
                let f = d * (-o.tension * (len - t.rest) / len);
                apply(s, t.b2, v2, f);
                apply(s, t.b1, v1, -f);
            }
        }
        // (c) twist limits: the follower's two points towards the leader's
        for t in &set.twists {
            let (fp, lp) = (&state[t.follower], &state[t.leader]);
            let fo = fp.apply(t.f_point);
            let lo = lp.apply(t.l_point);
            let fa = fp.r * t.f_axis * o.twist_offset;
            let la = lp.r * t.l_axis * o.twist_offset;
            for sgn in [-1.0, 1.0] {
                let pf = fo + fa * sgn;
                let pl = lo + la * sgn;
                apply(s, t.follower, pf, (pl - pf) * (0.5 * o.spring));
            }
        }
    }

    fn set_energy(&self, set: &Springs, fixed: &[Pose], state: &[Pose]) -> f64 {
        let o = &self.opts;
        let mut e = 0.0;
        for j in &set.joints {
            e += 0.5 * o.spring * (state[j.child].apply(j.b) - state[j.parent].apply(j.a)).length_squared();
        }
        for a in &set.anchors {
            e += 0.5 * o.anchor * (state[a.bone].apply(a.p) - fixed[a.bone].apply(a.p)).length_squared();
        }
        for t in &set.tensions {
            let d = (state[t.b2].apply(t.p2) - state[t.b1].apply(t.p1)).length() - t.rest;
            e += 0.5 * o.tension * d * d;
        }
        for t in &set.twists {
            let (fp, lp) = (&state[t.follower], &state[t.leader]);
            let (fo, lo) = (fp.apply(t.f_point), lp.apply(t.l_point));
            let (fa, la) = (fp.r * t.f_axis * o.twist_offset, lp.r * t.l_axis * o.twist_offset);
            for sgn in [-1.0, 1.0] {
                e += 0.25 * o.spring * ((lo + la * sgn) - (fo + fa * sgn)).length_squared();
            }
        }
        e
    }

    /// The spring energy of the sensored skeleton (the chains carry no
    /// measurement and are excluded).
    pub fn energy(&self, fixed: &[Pose], state: &[Pose]) -> f64 {
        self.set_energy(&self.sensored, fixed, state)
    }

    /// Closes every chain exactly between its ends with fixed bone lengths:
    /// by the least-norm rotations of its bones ([`close_by_rotations`], a few
    /// Gauss-Newton steps), else by FABRIK (a straight or overstretched
    /// chain); each bone turns by the smallest rotation onto its new axis.
    fn close_chains(&self, state: &mut [Pose]) {
        for ch in &self.chains {
            let n = ch.segs.len();
            let a = state[ch.top].apply(ch.top_point);
            let b = state[ch.bottom].apply(ch.bottom_point);
            let (mut stack, mut heap) = ([Vec3::ZERO; BOW_POINTS], Vec::new());
            let p = points(&mut stack, &mut heap, n + 1);
            for (m, &s) in ch.segs.iter().enumerate() {
                p[m] = state[s].apply(ch.ends[m].0);
            }
            p[n] = state[ch.segs[n - 1]].apply(ch.ends[n - 1].1);
            let l = ch.length;
            if close_by_rotations(&mut p[..=n], a, b, l) {
                self.set_chain_bones(ch, &p[..=n], state);
                continue;
            }
            // FABRIK; a closed chain ends within 0.1 µm of its bottom
            for _ in 0..200 {
                p[n] = b;
                for m in (0..n).rev() {
                    p[m] = p[m + 1] + (p[m] - p[m + 1]).try_normalize().unwrap_or(Vec3::Y) * l;
                }
                p[0] = a;
                for m in 1..=n {
                    p[m] = p[m - 1] + (p[m] - p[m - 1]).try_normalize().unwrap_or(Vec3::Y) * l;
                }
                if (p[n] - b).length() < 1e-7 {
                    break;
                }
            }
            self.set_chain_bones(ch, &p[..=n], state);
        }
    }

    /// Puts a chain's bones onto the joint points `p`: each bone turns by the
    /// smallest rotation onto its new axis.
    fn set_chain_bones(&self, ch: &ChainInfo, p: &[Vec3], state: &mut [Pose]) {
        for (m, &s) in ch.segs.iter().enumerate() {
            let (q0, q1) = ch.ends[m];
            let cur = state[s].r * (q1 - q0);
            let new = p[m + 1] - p[m];
            let r = (crate::maths::swing(cur, new) * state[s].r).normalize();
            state[s] = Pose::new(r, p[m] - r * q0);
        }
    }

    /// Converts body poses to segment-frame world poses.
    pub fn segment_poses(&self, state: &[Pose], out: &mut [Pose]) {
        for (b, bone) in self.bones.iter().enumerate() {
            let r = (state[b].r * bone.a.conjugate()).normalize();
            out[b] = Pose::new(r, state[b].t - r * bone.com);
        }
    }

    /// The state of a frame-by-frame relaxation ([`Model::relax_next`]).
    pub fn live(&self) -> Live {
        let nb = self.bones.len().max(1);
        let p = || vec![Pose::IDENTITY; nb];
        Live {
            scratch: self.scratch(),
            fixed: p(),
            prev_fixed: p(),
            state: p(),
            chains: ChainPass::new(self),
            started: false,
            frames: 0,
        }
    }

    /// Relaxes frame `f` of `take` as the frame after those given before to
    /// `live`, into `row` (body poses, the chains open, as
    /// [`Model::relax_all`] leaves them): the arithmetic of
    /// [`Model::relax_all`], its chunks counted from the first frame given
    /// (the sensored skeleton cold at each chunk's first frame, warm from
    /// the frame before otherwise; the chains warm throughout). A cold start
    /// reads the frame itself only, so nothing is read from later frames.
    ///
    /// NOTE: the chunks' cold starts are kept live so that a session gives
    /// the take's numbers. Warm at every frame instead (`chunk` as large as
    /// the session), the sensored skeleton differs from the take's by up to
    /// 0.2 degrees (tests/live.rs: 0.196 degrees, 0.0045 mm over 1 247
    /// frames) in the hands' and feet's roll about the line through their
    /// two anchors (wrist or ankle, and End Site): no spring acts along it,
    /// so that roll is where the frame's start left it (the sensor's at a
    /// cold start, the frame before's correction at a warm one).
    pub fn relax_next(&self, live: &mut Live, take: &Take, f: usize, row: &mut [Pose]) -> FrameStats {
        self.sensored_state(take, f, &mut live.fixed);
        let cold = live.frames % self.chunk_frames() == 0;
        live.frames += 1;
        if !live.started || cold || !self.opts.warm_start {
            live.state.copy_from_slice(&live.fixed);
        } else {
            self.warm_start_sensored(&live.prev_fixed, &live.fixed, &mut live.state);
        }
        let steps = self.solve_set(&self.sensored, &self.plans.0, &live.fixed, &mut live.state, &mut live.scratch);
        let mut st = [FrameStats { steps, chain_steps: 0, energy: self.energy(&live.fixed, &live.state) }];
        row.copy_from_slice(&live.state);
        std::mem::swap(&mut live.fixed, &mut live.prev_fixed);
        live.started = true;
        live.chains.run(self, take, f, row, &mut st, &|_| {});
        let [st] = st;
        st
    }

    /// The step cap of a frame ([`RelaxOptions::steps`]): a frame whose
    /// steps reach it stopped before the tolerance.
    pub fn step_cap(&self) -> u32 {
        self.opts.steps.min(u32::MAX as usize) as u32
    }

    /// Warm start (3.2.2): each bone takes the previous frame's converged
    /// correction relative to its sensor (chain bones: relative to the
    /// chain's top segment) applied to this frame's fixed pose.
    pub fn warm_start(&self, prev_fixed: &[Pose], fixed: &[Pose], state: &mut [Pose]) {
        self.warm_start_sensored(prev_fixed, fixed, state);
        self.warm_start_chains(prev_fixed, fixed, state);
    }

    /// [`Model::warm_start`] of the sensored bones.
    fn warm_start_sensored(&self, prev_fixed: &[Pose], fixed: &[Pose], state: &mut [Pose]) {
        for (b, bone) in self.bones.iter().enumerate() {
            if bone.sensored {
                let corr = prev_fixed[b].inverse().mul(&state[b]);
                state[b] = fixed[b].mul(&corr);
            }
        }
    }

    /// [`Model::warm_start`] of the chains' bones.
    fn warm_start_chains(&self, prev_fixed: &[Pose], fixed: &[Pose], state: &mut [Pose]) {
        for ch in &self.chains {
            for &s in &ch.segs {
                let corr = prev_fixed[ch.top].inverse().mul(&state[s]);
                state[s] = fixed[ch.top].mul(&corr);
            }
        }
    }

    pub fn scratch(&self) -> Scratch {
        let n = self.bones.len();
        let mut points: Vec<Vec<Vec3>> = vec![Vec::new(); n];
        let mut add = |b: usize, p: Vec3| {
            if !points[b].iter().any(|q| (*q - p).length() < 1e-9) {
                points[b].push(p);
            }
        };
        for set in [&self.sensored, &self.chain] {
            for j in &set.joints {
                add(j.parent, j.a);
                add(j.child, j.b);
            }
            for a in &set.anchors {
                add(a.bone, a.p);
            }
        }
        Scratch {
            force: vec![Vec3::ZERO; n],
            torque: vec![Vec3::ZERO; n],
            points,
            newton: newton::NewtonScratch::new(n),
            start: vec![Pose::IDENTITY; n],
            best: vec![Pose::IDENTITY; n],
            best_kept: vec![Pose::IDENTITY; n],
        }
    }

    /// End Sites (leaf bones), in body coordinates.
    pub fn ends(&self) -> &[(usize, Vec3)] {
        &self.ends
    }
}

/// The height `h` of a bow of length `total`, `L(h) = Σ_m sqrt(step2 + h² ds_m)`
/// (`ds_m` the squared steps of its profile): Newton from `h = total`, above
/// the root when `Σ sqrt(ds_m) >= 1`; `L` is convex and rising, so the
/// iterates descend monotonically onto it.
fn bow_height(ds: &[f64], step2: f64, total: f64) -> f64 {
    let mut h = total;
    for _ in 0..60 {
        let (mut l, mut dl) = (0.0, 0.0);
        for &d in ds {
            let r = (step2 + h * h * d).sqrt();
            l += r;
            if r > 0.0 {
                dl += h * d / r;
            }
        }
        if dl <= 0.0 {
            break;
        }
        let next = (h - (l - total) / dl).max(0.0);
        let done = (h - next).abs() < 1e-12 * total;
        h = next;
        if done {
            break;
        }
    }
    h
}

/// Closes a chain of joint points `p` (bones of length `l`) between `a` and
/// `b` by the smallest rotations of its bones: the chain is moved onto `a`,
/// then Gauss-Newton on its end point, each step the least-norm set of bone
/// rotations `ω_m = d_m × λ` with `Σ (|d_m|² I - d_m d_mᵀ) λ = b - p_n` (the
/// end moves by `Σ ω_m × d_m`). Returns false, leaving `p` as it was, where
/// that system is near singular (a straight chain) or does not close within
/// 0.1 µm in a few steps.
fn close_by_rotations(p: &mut [Vec3], a: Vec3, b: Vec3, l: f64) -> bool {
    let n = p.len() - 1;
    if n == 0 {
        return false;
    }
    let (mut stack, mut heap) = ([Vec3::ZERO; BOW_POINTS], Vec::new());
    let d = points(&mut stack, &mut heap, n + 1);
    for m in 0..n {
        match (p[m + 1] - p[m]).try_normalize() {
            Some(u) => d[m] = u * l,
            None => return false,
        }
    }
    let end = |d: &[Vec3]| a + d[..n].iter().copied().sum::<Vec3>();
    for _ in 0..8 {
        let gap = b - end(d);
        if gap.length() < 1e-7 {
            p[0] = a;
            for m in 0..n {
                p[m + 1] = p[m] + d[m];
            }
            return true;
        }
        let mut jj = Mat3::ZERO;
        for dm in &d[..n] {
            jj += Mat3::from_diagonal(Vec3::splat(dm.length_squared()))
                - Mat3::from_cols(*dm * dm.x, *dm * dm.y, *dm * dm.z);
        }
        // near singular: the chain is (nearly) straight
        if jj.determinant().abs() < 1e-4 * (n as f64 * l * l).powi(3) {
            return false;
        }
        let lambda = jj.inverse() * gap;
        for dm in d[..n].iter_mut() {
            let w = dm.cross(lambda);
            // a large turn is no small correction: leave it to FABRIK
            if w.length() > 0.2 {
                return false;
            }
            *dm = (quat_from_rotvec(w) * *dm).normalize() * l;
        }
    }
    false
}

fn self_rest_dir(b: &Bone) -> Vec3 {
    // the bone's rest direction: body z mapped through the rest rotation
    b.rest * (b.a * Vec3::Z)
}

/// A frame-by-frame relaxation ([`Model::live`]): the frame before's
/// fixed and relaxed states of the sensored skeleton, and the chains' pass.
#[derive(Clone)]
pub struct Live {
    scratch: Scratch,
    fixed: Vec<Pose>,
    prev_fixed: Vec<Pose>,
    state: Vec<Pose>,
    chains: ChainPass,
    started: bool,
    /// Frames relaxed so far (the chunks count from the first).
    frames: usize,
}

/// Per-thread work arrays of the relaxation (allocated once per chunk).
#[derive(Clone)]
pub struct Scratch {
    force: Vec<Vec3>,
    torque: Vec<Vec3>,
    /// Each bone's spring points (body coordinates), to measure a step.
    points: Vec<Vec<Vec3>>,
    newton: newton::NewtonScratch,
    /// A frame's starting state, for a solver's fallback.
    start: Vec<Pose>,
    /// A failed Newton's best state, and the best of its attempts.
    best: Vec<Pose>,
    best_kept: Vec<Pose>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bent chain of `n` bones of length `l` from the origin, and its end.
    fn bent_chain(n: usize, l: f64) -> Vec<Vec3> {
        let mut p = vec![Vec3::ZERO];
        for m in 0..n {
            let t = 0.4 * m as f64 - 0.3;
            p.push(p[m] + Vec3::new(t.sin(), 0.2 * t, t.cos()).normalize() * l);
        }
        p
    }

    #[test]
    fn the_bow_has_the_chains_length() {
        for n in [2usize, 3, 5] {
            let ds = &bow_shape(n).1[..n];
            for (c, total) in [(0.29, 0.3), (0.2, 0.3), (0.01, 0.3)] {
                let step2 = (c / n as f64).powi(2);
                let h = bow_height(ds, step2, total);
                let len: f64 = ds.iter().map(|d| (step2 + h * h * d).sqrt()).sum();
                assert!((len - total).abs() < 1e-10, "n {n} chord {c}: length {len}");
            }
        }
    }

    #[test]
    fn close_by_rotations_closes_a_bent_chain_keeping_its_lengths() {
        let (n, l) = (3, 0.12);
        let p0 = bent_chain(n, l);
        // both ends moved by a few millimetres, as after a relaxation
        let a = p0[0] + Vec3::new(0.002, -0.001, 0.001);
        let b = p0[n] + Vec3::new(-0.003, 0.004, 0.002);
        let mut p = p0.clone();
        assert!(close_by_rotations(&mut p, a, b, l));
        assert!((p[0] - a).length() < 1e-12);
        assert!((p[n] - b).length() < 1e-7, "end off by {}", (p[n] - b).length());
        for m in 0..n {
            assert!(((p[m + 1] - p[m]).length() - l).abs() < 1e-12);
            // a small correction: no bone turns far
            let turn = (p[m + 1] - p[m]).angle_between(p0[m + 1] - p0[m]);
            assert!(turn < 0.1, "bone {m} turned {turn} rad");
        }
    }

    #[test]
    fn close_by_rotations_leaves_a_straight_or_unreachable_chain() {
        let (n, l) = (3, 0.1);
        let p0: Vec<Vec3> = (0..=n).map(|m| Vec3::Z * (m as f64 * l)).collect();
        let mut p = p0.clone();
        assert!(!close_by_rotations(&mut p, Vec3::ZERO, Vec3::new(0.001, 0.0, 0.3), l));
        assert_eq!(p, p0);
        // an end farther than the chain reaches
        let mut q = bent_chain(n, l);
        let q0 = q.clone();
        assert!(!close_by_rotations(&mut q, Vec3::ZERO, Vec3::Z * 0.5, l));
        assert_eq!(q, q0);
    }
}
