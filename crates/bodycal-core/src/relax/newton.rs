//! A second-order solver of the same spring model: Newton's method on the
//! balance of forces and torques of every bone (the fixed point of the
//! seed's update, eqs. 14-19), exploiting the tree.
//!
//! The seed's integrator moves each bone along the force and torque acting
//! on it until they vanish; its fixed point is where every bone's generalised
//! force `g_b = (Σ F, Σ r × F)` is zero. Newton linearises `g` in small
//! corrections `δ_b = (δt_b, δθ_b)` of every bone (`δv = δt + δθ × a` for a
//! point at arm `a`) and solves `K δ = -g`. Springs only join bones that are
//! neighbours in the skeleton, so `K` is block-tridiagonal along the tree and
//! is solved exactly by eliminating the leaves towards the root (no fill-in),
//! one 6x6 block per bone. The twist limits (c) act on the follower only, so
//! `K` is not symmetric: the blocks are solved with LU. A tiny damping keeps
//! directions with no stiffness at all (a limb bone's twist about its own
//! axis, which nothing but its sensor holds) where they are, as the seed's
//! integrator does.

use super::{Model, Springs};
use crate::maths::{quat_from_rotvec, Mat3, Pose, Vec3};
#[cfg(test)]
use nalgebra::{Matrix6, Vector6};

/// The elimination order of a spring set: bones in post-order (children
/// before parents) with their parent in the spring graph.
#[derive(Clone, Debug, Default)]
pub(super) struct Plan {
    /// (bone, parent bone or None), children before parents.
    pub order: Vec<(usize, Option<usize>)>,
    /// False when the springs do not form a forest over the set's bones.
    pub is_tree: bool,
    /// Per bone: whether it is an unknown of the set.
    pub in_set: Vec<bool>,
    /// Per bone: the rotation its springs cannot hold, when every point a
    /// spring pulls lies on one line (a limb bone's twist about its axis):
    /// that line's direction in body coordinates.
    pub twist_axis: Vec<Option<Vec3>>,
}

impl Plan {
    pub fn new(set: &Springs, n_bones: usize) -> Plan {
        let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_bones];
        let mut edge = |a: usize, b: usize| {
            if a != b && !adj[a].contains(&b) {
                adj[a].push(b);
                adj[b].push(a);
            }
        };
        for j in &set.joints {
            edge(j.parent, j.child);
        }
        for t in &set.tensions {
            edge(t.b1, t.b2);
        }
        for t in &set.twists {
            edge(t.follower, t.leader);
        }
        // only bones of the set are unknowns; edges to other bones are data
        let in_set: Vec<bool> = (0..n_bones).map(|b| set.bones.contains(&b)).collect();
        let mut seen = vec![false; n_bones];
        let mut order = Vec::new();
        let mut is_tree = true;
        for &root in &set.bones {
            if seen[root] {
                continue;
            }
            // iterative DFS, recording post-order
            let mut stack = vec![(root, None::<usize>, false)];
            seen[root] = true;
            while let Some((b, p, done)) = stack.pop() {
                if done {
                    order.push((b, p));
                    continue;
                }
                stack.push((b, p, true));
                for &c in &adj[b] {
                    if !in_set[c] || Some(c) == p {
                        continue;
                    }
                    if seen[c] {
                        is_tree = false;
                        continue;
                    }
                    seen[c] = true;
                    stack.push((c, Some(b), false));
                }
            }
        }
        let mut points: Vec<Vec<Vec3>> = vec![Vec::new(); n_bones];
        for j in &set.joints {
            if j.on_parent {
                points[j.parent].push(j.a);
            }
            if j.on_child {
                points[j.child].push(j.b);
            }
        }
        for a in &set.anchors {
            points[a.bone].push(a.p);
        }
        for t in &set.tensions {
            points[t.b1].push(t.p1);
            points[t.b2].push(t.p2);
        }
        for t in &set.twists {
            points[t.follower].push(t.f_point + t.f_axis);
            points[t.follower].push(t.f_point - t.f_axis);
        }
        let twist_axis = points.iter().map(|p| line_of(p)).collect();
        Plan { order, is_tree, in_set, twist_axis }
    }
}

/// The direction of the line through all of `points`, if they span one
/// (at least two distinct points, all within 1e-9 of its length of it).
fn line_of(points: &[Vec3]) -> Option<Vec3> {
    let p0 = *points.first()?;
    let far =
        points.iter().copied().max_by(|a, b| (*a - p0).length_squared().total_cmp(&(*b - p0).length_squared()))?;
    let d = far - p0;
    let len = d.length();
    if len < 1e-9 {
        return None;
    }
    let u = d / len;
    points.iter().all(|p| (*p - p0).cross(u).length() < 1e-9 * len.max(1.0)).then_some(u)
}

/// Weight of the geometric stiffness (an arm turning under a standing
/// force). NOTE: 0 makes this Gauss-Newton: the full Newton matrix is
/// indefinite away from the minimum (it diverged on real frames), while
/// Gauss-Newton converges in about three iterations on the sensored skeleton
/// and has the same fixed point (`δ = 0` exactly where every force balances).
const GEOMETRIC: f64 = 0.0;

/// Levenberg-Marquardt damping of [`Model::newton`]: the first, the largest
/// before the iteration gives up, and the largest at which a step still
/// measures the distance to the minimum (a step damped more is shorter).
const LM_START: f64 = 1e-3;
const LM_MAX: f64 = 1e4;
const LM_CONVERGED: f64 = 1e-2;

/// `u vᵀ`.
fn outer(u: Vec3, v: Vec3) -> Mat3 {
    Mat3::from_cols(u * v.x, u * v.y, u * v.z)
}

fn skew(a: Vec3) -> Mat3 {
    Mat3::from_cols(Vec3::new(0.0, a.z, -a.y), Vec3::new(-a.z, 0.0, a.x), Vec3::new(a.y, -a.x, 0.0))
}

/// A 6x6 block of `K`: rows (force, torque), columns (δt, δθ), as four 3x3
/// blocks (glam keeps them in registers; no generic 6x6 code in the loop).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Block {
    ft: Mat3,
    fr: Mat3,
    nt: Mat3,
    nr: Mat3,
}

/// A 6-vector (force, torque) or (δt, δθ).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub(super) struct V6 {
    a: Vec3,
    b: Vec3,
}

impl Block {
    const ZERO: Block = Block { ft: Mat3::ZERO, fr: Mat3::ZERO, nt: Mat3::ZERO, nr: Mat3::ZERO };

    fn mul(&self, o: &Block) -> Block {
        Block {
            ft: self.ft * o.ft + self.fr * o.nt,
            fr: self.ft * o.fr + self.fr * o.nr,
            nt: self.nt * o.ft + self.nr * o.nt,
            nr: self.nt * o.fr + self.nr * o.nr,
        }
    }

    fn apply(&self, v: &V6) -> V6 {
        V6 { a: self.ft * v.a + self.fr * v.b, b: self.nt * v.a + self.nr * v.b }
    }

    fn sub_assign(&mut self, o: &Block) {
        self.ft -= o.ft;
        self.fr -= o.fr;
        self.nt -= o.nt;
        self.nr -= o.nr;
    }

    fn add_assign(&mut self, o: &Block) {
        self.ft += o.ft;
        self.fr += o.fr;
        self.nt += o.nt;
        self.nr += o.nr;
    }

    /// The inverse by the Schur complement of the translation block (which
    /// every bone's springs make definite), `None` if singular.
    fn inverse(&self) -> Option<Block> {
        let ai = self.ft.inverse();
        let s = self.nr - self.nt * ai * self.fr;
        let si = s.inverse();
        if !(ai.is_finite() && si.is_finite()) {
            return None;
        }
        let aib = ai * self.fr;
        let cai = self.nt * ai;
        Some(Block { ft: ai + aib * si * cai, fr: -(aib * si), nt: -(si * cai), nr: si })
    }

    #[cfg(test)]
    fn to_na(self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        for (r, c, b) in [(0, 0, self.ft), (0, 3, self.fr), (3, 0, self.nt), (3, 3, self.nr)] {
            for col in 0..3 {
                for row in 0..3 {
                    m[(r + row, c + col)] = b.col(col)[row];
                }
            }
        }
        m
    }
}

impl V6 {
    fn sub(&self, o: &V6) -> V6 {
        V6 { a: self.a - o.a, b: self.b - o.b }
    }
    fn add(&self, o: &V6) -> V6 {
        V6 { a: self.a + o.a, b: self.b + o.b }
    }
    fn norm_squared(&self) -> f64 {
        self.a.length_squared() + self.b.length_squared()
    }
}

/// Per-thread work arrays of the Newton solver.
#[derive(Clone)]
pub struct NewtonScratch {
    g: Vec<V6>,
    diag: Vec<Block>,
    /// K_{b, parent(b)} and K_{parent(b), b}
    up: Vec<Block>,
    down: Vec<Block>,
    /// The isotropic springs' parts of `diag`, `up` and `down`, summed as
    /// moments and expanded into the blocks once per assembly.
    iso_diag: Vec<IsoSelf>,
    iso_up: Vec<IsoPair>,
    iso_down: Vec<IsoPair>,
    slot_parent: Vec<Option<usize>>,
    delta: Vec<V6>,
    geometric: f64,
    /// The factorisation: each bone's inverted Schur block, and the
    /// eliminated right-hand side.
    dinv: Vec<Block>,
    h: Vec<V6>,
    /// The state of the smallest residual force reached (every accepted
    /// step's start), and that residual `Σ |g_b|²`.
    backup: Vec<Pose>,
    backup_merit: f64,
    /// Each bone's rotation where `K` was last factorised.
    factored_r: Vec<crate::maths::Quat>,
}

impl NewtonScratch {
    pub fn new(n: usize) -> Self {
        NewtonScratch {
            g: vec![V6::default(); n],
            diag: vec![Block::ZERO; n],
            up: vec![Block::ZERO; n],
            down: vec![Block::ZERO; n],
            iso_diag: vec![IsoSelf::ZERO; n],
            iso_up: vec![IsoPair::ZERO; n],
            iso_down: vec![IsoPair::ZERO; n],
            slot_parent: vec![None; n],
            delta: vec![V6::default(); n],
            geometric: GEOMETRIC,
            dinv: vec![Block::ZERO; n],
            h: vec![V6::default(); n],
            backup: vec![Pose::IDENTITY; n],
            backup_merit: f64::INFINITY,
            factored_r: vec![crate::maths::Quat::IDENTITY; n],
        }
    }

    /// The residual `Σ |g_b|²` of the state with the smallest residual force
    /// that the last [`Model::newton`] reached, and that state's poses of
    /// `bones` into `state`.
    pub(super) fn best(&self, bones: &[usize], state: &mut [Pose]) -> f64 {
        for &b in bones {
            state[b] = self.backup[b];
        }
        self.backup_merit
    }

    /// The force `f` at arm `a` on bone `j`, and its torque.
    #[inline]
    fn add_force(&mut self, j: usize, a: Vec3, f: Vec3) {
        self.g[j].a += f;
        self.g[j].b += a.cross(f);
    }

    /// The block `∂g_j/∂δ_i` of a spring between bones `j` and `i`, into the
    /// slot of the tree edge between them (none if they are not neighbours
    /// in the elimination tree).
    #[inline]
    fn add_coupling(&mut self, j: usize, i: usize, blk: &Block) {
        if self.slot_parent[j] == Some(i) {
            self.up[j].add_assign(blk);
        } else if self.slot_parent[i] == Some(j) {
            self.down[i].add_assign(blk);
        }
    }

    /// [`NewtonScratch::add_coupling`] of an isotropic spring `k` between
    /// arm `aj` of bone `j` and arm `ai` of bone `i`, as moments.
    #[inline]
    fn add_iso_coupling(&mut self, j: usize, i: usize, k: f64, aj: Vec3, ai: Vec3) {
        let slot = if self.slot_parent[j] == Some(i) {
            &mut self.iso_up[j]
        } else if self.slot_parent[i] == Some(j) {
            &mut self.iso_down[i]
        } else {
            return;
        };
        let kai = ai * k;
        slot.k += k;
        slot.kai += kai;
        slot.kaj += aj * k;
        slot.kai_aj += outer(kai, aj);
        slot.kdot += kai.dot(aj);
    }
}

/// The moments of the isotropic springs `k` at arms `a` of one bone: `Σ k`,
/// `Σ k a` and `Σ k a aᵀ`. Its block of `K` is, summed over the springs,
/// `[-k I, k [a]×; -k [a]×, k [a]×[a]×]` with `[a]×[a]× = a aᵀ - |a|² I`.
#[derive(Clone, Copy, Debug)]
struct IsoSelf {
    k: f64,
    ka: Vec3,
    kaa: Mat3,
}

impl IsoSelf {
    // (not `Default`: glam's default matrix is the identity)
    const ZERO: IsoSelf = IsoSelf { k: 0.0, ka: Vec3::ZERO, kaa: Mat3::ZERO };

    fn block(&self) -> Block {
        let tr = self.kaa.x_axis.x + self.kaa.y_axis.y + self.kaa.z_axis.z;
        let ska = skew(self.ka);
        Block {
            ft: Mat3::from_diagonal(Vec3::splat(-self.k)),
            fr: ska,
            nt: -ska,
            nr: self.kaa - Mat3::from_diagonal(Vec3::splat(tr)),
        }
    }
}

/// The moments of the isotropic springs `k` between arms `aj` (the bone
/// the force acts on) and `ai` (the other bone): `Σ k`, `Σ k ai`, `Σ k aj`,
/// `Σ k ai ajᵀ` and `Σ k ai·aj`. Its coupling block is, summed over the
/// springs, `[k I, -k [ai]×; k [aj]×, -k [aj]×[ai]×]` with
/// `[aj]×[ai]× = ai ajᵀ - (aj·ai) I`.
#[derive(Clone, Copy, Debug)]
struct IsoPair {
    k: f64,
    kai: Vec3,
    kaj: Vec3,
    kai_aj: Mat3,
    kdot: f64,
}

impl IsoPair {
    const ZERO: IsoPair = IsoPair { k: 0.0, kai: Vec3::ZERO, kaj: Vec3::ZERO, kai_aj: Mat3::ZERO, kdot: 0.0 };

    fn block(&self) -> Block {
        Block {
            ft: Mat3::from_diagonal(Vec3::splat(self.k)),
            fr: -skew(self.kai),
            nt: skew(self.kaj),
            nr: Mat3::from_diagonal(Vec3::splat(self.kdot)) - self.kai_aj,
        }
    }
}

/// The stiffness of a spring: `k I` (joints, anchors, twist limits) or a
/// full 3x3 matrix (the chains' tension).
#[derive(Clone, Copy)]
enum Stiffness {
    Iso(f64),
    Mat(Mat3),
}

impl Model {
    /// Adds a spring of stiffness `s` pulling the point `vj` (arm `aj`) of
    /// bone `j` towards `vi` (arm `ai`) of bone `i` (`None` = a fixed
    /// target), with the force `f` it exerts on `j` now; with `jac` also its
    /// blocks of `K`. An isotropic spring adds only its moments
    /// ([`IsoSelf`], [`IsoPair`]; expanded into the blocks once per
    /// assembly), instead of 3x3 products.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn add_pull(
        &self,
        ns: &mut NewtonScratch,
        jac: bool,
        j: usize,
        aj: Vec3,
        i: Option<(usize, Vec3)>,
        s: Stiffness,
        f: Vec3,
        in_set: &[bool],
    ) {
        if !in_set[j] {
            return;
        }
        ns.add_force(j, aj, f);
        if !jac {
            return;
        }
        match s {
            Stiffness::Iso(k) => {
                let d = &mut ns.iso_diag[j];
                let ka = aj * k;
                d.k += k;
                d.ka += ka;
                d.kaa += outer(ka, aj);
            }
            Stiffness::Mat(s) => {
                let d = &mut ns.diag[j];
                let saj = skew(aj);
                let ss = s * saj;
                d.ft -= s;
                d.fr += ss;
                d.nt -= saj * s;
                d.nr += saj * ss;
            }
        }
        if ns.geometric != 0.0 {
            ns.diag[j].nr += skew(f) * skew(aj) * ns.geometric;
        }
        let Some((i, ai)) = i else { return };
        if !in_set[i] {
            return;
        }
        match s {
            Stiffness::Iso(k) => ns.add_iso_coupling(j, i, k, aj, ai),
            Stiffness::Mat(s) => {
                let (saj, sai) = (skew(aj), skew(ai));
                let blk = Block { ft: s, fr: -(s * sai), nt: saj * s, nr: -(saj * s * sai) };
                ns.add_coupling(j, i, &blk);
            }
        }
    }

    /// Forces (and with `jac` the Jacobian `K = ∂g/∂δ`) of a spring set at
    /// `state`.
    fn assemble(
        &self,
        set: &Springs,
        fixed: &[Pose],
        state: &[Pose],
        ns: &mut NewtonScratch,
        in_set: &[bool],
        jac: bool,
    ) {
        let o = &self.opts;
        // each bone's rotation as a matrix once (its arms are turned by it
        // several times)
        for &b in &set.bones {
            ns.g[b] = V6::default();
            if jac {
                ns.diag[b] = Block::ZERO;
                ns.up[b] = Block::ZERO;
                ns.down[b] = Block::ZERO;
                ns.iso_diag[b] = IsoSelf::ZERO;
                ns.iso_up[b] = IsoPair::ZERO;
                ns.iso_down[b] = IsoPair::ZERO;
            }
        }
        let k = Stiffness::Iso(o.spring);
        for j in &set.joints {
            let (ap, ac) = (state[j.parent].r * j.a, state[j.child].r * j.b);
            let (vp, vc) = (state[j.parent].t + ap, state[j.child].t + ac);
            if j.on_child {
                self.add_pull(ns, jac, j.child, ac, Some((j.parent, ap)), k, (vp - vc) * o.spring, in_set);
            }
            if j.on_parent {
                self.add_pull(ns, jac, j.parent, ap, Some((j.child, ac)), k, (vc - vp) * o.spring, in_set);
            }
        }
        let ka = Stiffness::Iso(o.anchor);
        for a in &set.anchors {
            let arm = state[a.bone].r * a.p;
            let v = state[a.bone].t + arm;
            self.add_pull(ns, jac, a.bone, arm, None, ka, (fixed[a.bone].apply(a.p) - v) * o.anchor, in_set);
        }
        for t in &set.tensions {
            let (a1, a2) = (state[t.b1].r * t.p1, state[t.b2].r * t.p2);
            let d = (state[t.b2].t + a2) - (state[t.b1].t + a1);
            let len = d.length();
            if len < 1e-12 {
                continue;
            }
            let u = d / len;
            let uu = Mat3::from_cols(u * u.x, u * u.y, u * u.z);
            // ∂F/∂d of F = -k (|d| - L) d/|d|: the stretch along d, the
            // rotation of d across it
            let s = (uu + (Mat3::IDENTITY - uu) * (1.0 - t.rest / len)) * o.tension;
            let f2 = u * (-o.tension * (len - t.rest));
            self.add_pull(ns, jac, t.b2, a2, Some((t.b1, a1)), Stiffness::Mat(s), f2, in_set);
            self.add_pull(ns, jac, t.b1, a1, Some((t.b2, a2)), Stiffness::Mat(s), -f2, in_set);
        }
        let kt = Stiffness::Iso(0.5 * o.spring);
        for t in &set.twists {
            let (fp, lp) = (&state[t.follower], &state[t.leader]);
            for sgn in [-1.0, 1.0] {
                let af = fp.r * (t.f_point + t.f_axis * (sgn * o.twist_offset));
                let al = lp.r * (t.l_point + t.l_axis * (sgn * o.twist_offset));
                let f = ((lp.t + al) - (fp.t + af)) * (0.5 * o.spring);
                self.add_pull(ns, jac, t.follower, af, Some((t.leader, al)), kt, f, in_set);
            }
        }
        if jac {
            for &b in &set.bones {
                ns.diag[b].add_assign(&ns.iso_diag[b].block());
                ns.up[b].add_assign(&ns.iso_up[b].block());
                ns.down[b].add_assign(&ns.iso_down[b].block());
            }
        }
    }

    /// Factorises `K` along the tree: `D_b = K_bb - Σ K_bc D_c⁻¹ K_cb`, each
    /// `D_b` inverted (with a tiny damping for directions of no stiffness).
    fn factor(&self, plan: &Plan, ns: &mut NewtonScratch, lm: f64) -> Option<()> {
        for &(b, p) in &plan.order {
            let mut db = ns.diag[b];
            let d = [db.ft.x_axis.x, db.ft.y_axis.y, db.ft.z_axis.z, db.nr.x_axis.x, db.nr.y_axis.y, db.nr.z_axis.z];
            let scale = d.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
            let damp = Mat3::from_diagonal(Vec3::splat(1e-9 * scale));
            db.ft -= damp;
            db.nr -= damp;
            if lm > 0.0 {
                // Levenberg-Marquardt: each diagonal entry damped by its own size
                db.ft -= Mat3::from_diagonal(Vec3::new(d[0].abs(), d[1].abs(), d[2].abs()) * lm);
                db.nr -= Mat3::from_diagonal(Vec3::new(d[3].abs(), d[4].abs(), d[5].abs()) * lm);
            }
            let inv = db.inverse()?;
            ns.dinv[b] = inv;
            if let Some(p) = p {
                // K_pb = down[b] (force on p from b), K_bp = up[b]
                let x = inv.mul(&ns.up[b]);
                let upd = ns.down[b].mul(&x);
                ns.diag[p].sub_assign(&upd);
            }
        }
        Some(())
    }

    /// Solves `K δ = -g` with the factorisation (the right-hand side is
    /// eliminated leaves first, then back-substituted from the roots).
    fn solve_factored(&self, plan: &Plan, ns: &mut NewtonScratch) {
        for &(b, _) in &plan.order {
            ns.h[b] = ns.g[b];
        }
        for &(b, p) in &plan.order {
            if let Some(p) = p {
                let y = ns.dinv[b].apply(&ns.h[b]);
                let dy = ns.down[b].apply(&y);
                ns.h[p] = ns.h[p].sub(&dy);
            }
        }
        for &(b, p) in plan.order.iter().rev() {
            let rhs = match p {
                Some(p) => ns.h[b].add(&ns.up[b].apply(&ns.delta[p])),
                None => ns.h[b],
            };
            let d = ns.dinv[b].apply(&rhs);
            ns.delta[b] = V6 { a: -d.a, b: -d.b };
        }
    }

    /// Newton iterations on one spring set until the largest move of a spring
    /// point is below the tolerance. Returns the iterations, or `None` when
    /// the iteration failed to converge (the caller falls back).
    ///
    /// NOTE: the factorisation of an iteration is reused while the moves
    /// shrink fast (the chord method: forces only, no new Jacobian); on the
    /// sensored skeleton the second step is always one: from a warm start
    /// the first step leaves moves of about 4e-5 m (2.5e-4 m at most on the
    /// bench take), which a chord step takes and checks. A step that makes
    /// the forces worse is taken back; on the chains the next one is damped
    /// (Levenberg-Marquardt: `K` less `λ` times its own diagonal, `λ` ten
    /// times larger after each such step and ten times smaller after each
    /// good one), on the sensored skeleton it is halved.
    ///
    /// NOTE: halving the chains' steps failed on 42 of their relaxations on
    /// the bench take, and 12 of those frames then ran the seed's
    /// integrator to its 1000-step cap without converging; damped, 4 frames
    /// go to the integrator. A step is measured for convergence only when
    /// barely damped ([`LM_CONVERGED`]). Damping the sensored skeleton's
    /// steps too sent one frame of the `hard` eval take to the integrator
    /// (734 steps), where halving converges in 29 iterations.
    ///
    /// NOTE: carrying the factorisation of the chains over from the frame
    /// before (a chord step first) costs 10 % fewer instructions on the
    /// bench take but lands on another point of the same energy: the
    /// chains' bending is nearly free there, and their BVH angles moved in a
    /// quarter of the frames, by up to 120 degrees. Not done.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn newton(
        &self,
        set: &Springs,
        plan: &Plan,
        fixed: &[Pose],
        state: &mut [Pose],
        ns: &mut NewtonScratch,
        points: &[Vec<Vec3>],
        geometric: f64,
    ) -> Option<u32> {
        ns.geometric = geometric;
        // (no best state yet: a call that returns before its first step
        // leaves none for the caller)
        ns.backup_merit = f64::INFINITY;
        if set.bones.is_empty() {
            return Some(0);
        }
        if !plan.is_tree {
            return None;
        }
        let in_set = &plan.in_set;
        for &(b, p) in &plan.order {
            ns.slot_parent[b] = p;
        }
        let tol = self.opts.tolerance;
        let mut prev_move = f64::INFINITY;
        let mut merit_prev = f64::INFINITY;
        let mut fresh = false;
        let mut rho = 1.0f64;
        // the chains' steps are damped after a bad one (Levenberg-Marquardt,
        // relative to each diagonal entry of K), the sensored skeleton's
        // halved (see the NOTE above)
        let damped = !set.tensions.is_empty();
        let mut lm = 0.0f64;
        let mut alpha = 1.0f64;
        for it in 1..=60u32 {
            // a new Jacobian on the first iteration and whenever the last
            // step did not shrink the moves well
            let jac = it == 1 || rho > 0.25 || lm > 0.0 || alpha < 1.0;
            self.assemble(set, fixed, state, ns, in_set, jac);
            let merit: f64 = set.bones.iter().map(|&b| ns.g[b].norm_squared()).sum();
            if merit > merit_prev {
                for &b in &set.bones {
                    state[b] = ns.backup[b];
                }
                if damped {
                    lm = if lm == 0.0 { LM_START } else { lm * 10.0 };
                    if lm > LM_MAX {
                        return None;
                    }
                } else {
                    alpha *= 0.5;
                    if alpha < 1.0 / 64.0 {
                        return None;
                    }
                }
                self.assemble(set, fixed, state, ns, in_set, true);
                fresh = false;
            } else {
                merit_prev = merit;
                ns.backup_merit = merit;
                for &b in &set.bones {
                    ns.backup[b] = state[b];
                }
                alpha = (alpha * 2.0).min(1.0);
                if lm > 0.0 {
                    lm = if lm <= 1e-6 { 0.0 } else { lm * 0.1 };
                }
            }
            if jac || !fresh {
                self.factor(plan, ns, lm)?;
                fresh = true;
                for &b in &set.bones {
                    ns.factored_r[b] = state[b].r;
                }
            } else {
                // a chord step (the factorisation of an earlier state): the
                // torque about a bone's free twist axis as it was then would
                // meet no stiffness but the damping's and turn the bone by
                // far; the bone has turned since, so the torque about that
                // old axis is not zero. It is no force of the springs (they
                // pull on the axis): left out.
                for &b in &set.bones {
                    if let Some(axis) = plan.twist_axis[b] {
                        let u = ns.factored_r[b] * axis;
                        let t = ns.g[b].b;
                        ns.g[b].b = t - u * t.dot(u);
                    }
                }
            }
            self.solve_factored(plan, ns);
            let mut max_move: f64 = 0.0;
            for &b in &set.bones {
                let (dt, dth) = (ns.delta[b].a * alpha, ns.delta[b].b * alpha);
                if !(dt.is_finite() && dth.is_finite()) {
                    return None;
                }
                let rot = quat_from_rotvec(dth);
                let pose = &mut state[b];
                for p in &points[b] {
                    let arm = pose.r * *p;
                    max_move = max_move.max((dt + rot * arm - arm).length());
                }
                pose.t += dt;
                pose.r = (rot * pose.r).normalize();
            }
            // converged when the move is below the tolerance, or when the
            // remaining motion estimated from the contraction ratio ρ
            // (move ρ / (1 - ρ)) is
            // on the sensored skeleton the second step is a chord step (ρ = 0
            // after the first); a chain's standing tension turns its bones
            // too far for one
            rho = match (prev_move.is_finite(), set.tensions.is_empty()) {
                (true, _) => max_move / prev_move,
                (false, true) => 0.0,
                (false, false) => 1.0,
            };
            // (a step damped by more than LM_CONVERGED is no measure of the
            // distance to the minimum)
            if lm <= LM_CONVERGED
                && (max_move < tol || (prev_move.is_finite() && rho < 0.5 && max_move * rho / (1.0 - rho) < tol))
            {
                return Some(it);
            }
            prev_move = max_move;
        }
        None
    }
}

impl Model {
    /// The residual `Σ |g_b|²` of a spring set's forces and torques at
    /// `state` (what [`Model::newton`] drives down).
    #[cfg(test)]
    pub(super) fn residual(&self, set: &Springs, plan: &Plan, fixed: &[Pose], state: &[Pose]) -> f64 {
        let mut ns = NewtonScratch::new(self.bones.len());
        for &(b, p) in &plan.order {
            ns.slot_parent[b] = p;
        }
        self.assemble(set, fixed, state, &mut ns, &plan.in_set, false);
        set.bones.iter().map(|&b| ns.g[b].norm_squared()).sum()
    }
}

impl Model {
    /// Largest relative difference between the full Newton matrix `K` and a
    /// finite-difference Jacobian of the sensored set's forces at `state`.
    #[cfg(test)]
    pub(super) fn jacobian_error(&self, fixed: &[Pose], state: &[Pose]) -> f64 {
        let set = &self.sensored;
        let n = self.bones.len();
        let mut in_set = vec![false; n];
        for &b in &set.bones {
            in_set[b] = true;
        }
        let mut ns = NewtonScratch::new(n);
        ns.geometric = 1.0;
        for &(b, p) in &self.plans.0.order {
            ns.slot_parent[b] = p;
        }
        self.assemble(set, fixed, state, &mut ns, &in_set, true);
        let g0 = ns.g.clone();
        let h = 1e-7;
        let mut worst: f64 = 0.0;
        for &b in &set.bones {
            for k in 0..6 {
                let mut st = state.to_vec();
                let mut dv = Vector6::zeros();
                dv[k] = h;
                st[b].t += Vec3::new(dv[0], dv[1], dv[2]);
                st[b].r = (quat_from_rotvec(Vec3::new(dv[3], dv[4], dv[5])) * st[b].r).normalize();
                let mut ns2 = NewtonScratch::new(n);
                ns2.slot_parent = ns.slot_parent.clone();
                self.assemble(set, fixed, &st, &mut ns2, &in_set, true);
                for &c in &set.bones {
                    let dg = ns2.g[c].sub(&g0[c]);
                    let fd = Vector6::new(dg.a.x, dg.a.y, dg.a.z, dg.b.x, dg.b.y, dg.b.z) / h;
                    let an: Vector6<f64> = if c == b {
                        ns.diag[b].to_na().column(k).into()
                    } else if ns.slot_parent[c] == Some(b) {
                        ns.up[c].to_na().column(k).into()
                    } else if ns.slot_parent[b] == Some(c) {
                        ns.down[b].to_na().column(k).into()
                    } else {
                        Vector6::zeros()
                    };
                    let scale = fd.norm().max(an.norm()).max(1e-6);
                    worst = worst.max((fd - an).norm() / scale);
                }
            }
        }
        worst
    }
}

#[cfg(test)]
pub(super) mod tests {
    use crate::analysis::simulate::{read_motions, simulate, NoiseLevel, SimulateOptions};
    use crate::calibrate::calibrate;
    use crate::maths::{quat_from_rotvec, Pose, Vec3};
    use crate::relax::{Model, RelaxOptions, Solver};

    pub(in crate::relax) fn model() -> (crate::take::Take, crate::subject::Subject) {
        let bvh = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/cmu/131_02.bvh");
        let motion = read_motions(&[bvh]).unwrap();
        let (take, _) =
            simulate(&motion, &SimulateOptions { noise: NoiseLevel::Realistic, seed: 3, ..Default::default() })
                .unwrap();
        let cal =
            calibrate(&take, &crate::subject::template::Template::default_template(), &Default::default()).unwrap();
        (cal.prepare(&take).unwrap(), cal.subject)
    }

    #[test]
    fn a_free_twist_axis_is_found_only_where_every_spring_point_is_on_one_line() {
        let z = Vec3::new(0.0, 0.0, 1.0);
        let on_axis = [z * -0.2, z * 0.1, z * 0.25];
        assert_eq!(super::line_of(&on_axis), Some(z));
        let off = [z * -0.2, z * 0.1, Vec3::new(0.01, 0.0, 0.25)];
        assert_eq!(super::line_of(&off), None);
        assert_eq!(super::line_of(&[z * 0.1]), None);
        assert_eq!(super::line_of(&[]), None);
        // the default skeleton's limb bones have one, the pelvis does not
        let (_, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let seg = |name: &str| cal.template.segments.iter().position(|s| s.joint == name).unwrap();
        let axes = &m.plans.0.twist_axis;
        assert!(axes[seg("l_hip")].is_some(), "thigh");
        assert!(axes[seg("HumanoidRoot")].is_none(), "pelvis");
    }

    #[test]
    fn closed_chains_meet_their_ends_with_their_bone_lengths() {
        let (take, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        assert!(!m.chains.is_empty());
        let mut scratch = m.scratch();
        for f in [10, 400, 900] {
            let mut fixed = vec![Pose::IDENTITY; m.bone_count()];
            m.fixed_state(&take, f, &mut fixed);
            let mut relaxed = fixed.clone();
            m.relax_frame(&fixed.clone(), &mut relaxed, &mut scratch);
            // closed after the relaxation (relax_frame), from the bow between
            // the ends (fixed_state) and warm
            let mut warm = relaxed.clone();
            m.relax_frame(&fixed, &mut warm, &mut scratch);
            for (what, st) in [("cold", &relaxed), ("warm", &warm)] {
                for ch in &m.chains {
                    let a = st[ch.top].apply(ch.top_point);
                    let b = st[ch.bottom].apply(ch.bottom_point);
                    let mut prev = a;
                    for (k, &s) in ch.segs.iter().enumerate() {
                        let (p, q) = (st[s].apply(ch.ends[k].0), st[s].apply(ch.ends[k].1));
                        assert!(
                            (p - prev).length() < 1e-7,
                            "{what} frame {f}: joint {k} off by {:e}",
                            (p - prev).length()
                        );
                        assert!(((q - p).length() - ch.length).abs() < 1e-9);
                        prev = q;
                    }
                    assert!((prev - b).length() < 1e-7, "{what} frame {f}: end off by {:e}", (prev - b).length());
                }
            }
        }
    }

    #[test]
    fn the_newton_matrix_is_the_jacobian_of_the_forces() {
        let (take, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let mut fixed = vec![Pose::IDENTITY; m.bone_count()];
        m.fixed_state(&take, 300, &mut fixed);
        let mut state = fixed.clone();
        for p in state.iter_mut() {
            p.t += Vec3::new(0.003, -0.002, 0.001);
            p.r = (quat_from_rotvec(Vec3::new(0.02, 0.01, -0.03)) * p.r).normalize();
        }
        let e = m.jacobian_error(&fixed, &state);
        assert!(e < 1e-5, "relative error {e:.3e}");
    }

    /// The default Gauss-Newton model, and the seed's integrator run to
    /// convergence (the reference minimum).
    fn newton_and_converged_seed(cal: &crate::subject::Subject) -> (Model, Model) {
        let newton = Model::new(cal, &RelaxOptions::default());
        let seed = Model::new(
            cal,
            &RelaxOptions { solver: Solver::Seed, steps: 20000, tolerance: 1e-9, ..Default::default() },
        );
        (newton, seed)
    }

    #[test]
    fn newton_reaches_the_integrators_fixed_point() {
        let (take, cal) = model();
        let (newton, seed) = newton_and_converged_seed(&cal);
        for f in [10, 400, 900] {
            let mut fixed = vec![Pose::IDENTITY; newton.bone_count()];
            newton.fixed_state(&take, f, &mut fixed);
            let (mut a, mut b) = (fixed.clone(), fixed.clone());
            let sa = newton.relax_frame(&fixed, &mut a, &mut newton.scratch());
            let sb = seed.relax_frame(&fixed, &mut b, &mut seed.scratch());
            assert!(sa.steps <= 6, "Newton took {} iterations", sa.steps);
            assert!(sb.steps > 100);
            assert!((sa.energy - sb.energy).abs() <= 0.01 * sb.energy, "{} vs {}", sa.energy, sb.energy);
            for s in 0..newton.bone_count() {
                if cal.template.segments[s].sensor.is_some() {
                    assert!((a[s].t - b[s].t).length() < 1e-5, "frame {f} bone {s}");
                }
            }
        }
    }

    /// Four frames' fixed poses, each with `tries` starts: the frame relaxed,
    /// then every chain bone turned by 30-60 degrees about a random axis.
    fn badly_started_chains(m: &Model, take: &crate::take::Take, tries: usize) -> Vec<(Vec<Pose>, Vec<Vec<Pose>>)> {
        let mut rng = crate::maths::rng::Rng::new(5);
        let mut out = Vec::new();
        for f in [30, 300, 700, 1100] {
            let mut fixed = vec![Pose::IDENTITY; m.bone_count()];
            m.fixed_state(take, f, &mut fixed);
            let mut relaxed = fixed.clone();
            m.relax_frame(&fixed, &mut relaxed, &mut m.scratch());
            let starts = (0..tries)
                .map(|_| {
                    let mut state = relaxed.clone();
                    for ch in &m.chains {
                        for &b in &ch.segs {
                            let axis =
                                Vec3::new(rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5).normalize();
                            let angle = (30.0 + 30.0 * rng.uniform()).to_radians();
                            state[b].r = (quat_from_rotvec(axis * angle) * state[b].r).normalize();
                        }
                    }
                    state
                })
                .collect();
            out.push((fixed, starts));
        }
        out
    }

    /// Chains started far from their minimum (every chain bone turned by
    /// 30-60 degrees): Newton with its damping brings 16 of these 24 to rest
    /// by itself (a second run from there does not move them); halving the
    /// step, the earlier rule, 12. The rest go to the seed's integrator.
    #[test]
    fn damped_newton_brings_badly_started_chains_to_rest() {
        let (take, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let mut converged = 0;
        let mut tries = 0;
        for (fixed, starts) in badly_started_chains(&m, &take, 6) {
            for mut state in starts {
                let mut scratch = m.scratch();
                tries += 1;
                if let Some(n) =
                    m.newton(&m.chain, &m.plans.1, &fixed, &mut state, &mut scratch.newton, &scratch.points, 0.5)
                {
                    assert!(n <= 60);
                    // at rest: a further Newton run from there moves nothing
                    let mut again = state.clone();
                    let n2 =
                        m.newton(&m.chain, &m.plans.1, &fixed, &mut again, &mut scratch.newton, &scratch.points, 0.5);
                    let still = m
                        .chains
                        .iter()
                        .flat_map(|ch| ch.segs.iter())
                        .all(|&b| (again[b].t - state[b].t).length() < 1e-4);
                    if n2.is_some_and(|n| n <= 2) && still {
                        converged += 1;
                    }
                }
            }
        }
        assert!(converged >= 15, "{converged} of {tries} badly started chains came to rest");
    }

    /// Where Newton cannot bring a chain to rest, the seed's integrator
    /// takes over from the state of the smallest residual force Newton
    /// reached. Of the 7 such chains here, 5 then stop within a few steps
    /// at a residual 100-10 000 times smaller than the integrator leaves from
    /// where the frame started (which runs to its 1000-step cap); the other
    /// 2 run to the cap either way.
    #[test]
    fn a_failed_newton_hands_its_best_state_to_the_integrator() {
        let (take, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let (mut failed, mut settled) = (0, 0);
        for (fixed, starts) in badly_started_chains(&m, &take, 10) {
            for start in starts {
                let mut scratch = m.scratch();
                let fails = [0.5, 0.0].iter().all(|&g| {
                    let mut s = start.clone();
                    m.newton(&m.chain, &m.plans.1, &fixed, &mut s, &mut scratch.newton, &scratch.points, g).is_none()
                });
                if !fails {
                    continue;
                }
                failed += 1;
                let mut now = start.clone();
                let steps_now = m.solve_set(&m.chain, &m.plans.1, &fixed, &mut now, &mut scratch);
                let mut before = start.clone();
                let steps_before = m.run(&m.chain, &fixed, &mut before, &mut scratch, None);
                let (r_now, r_before) =
                    (m.residual(&m.chain, &m.plans.1, &fixed, &now), m.residual(&m.chain, &m.plans.1, &fixed, &before));
                assert!(steps_now <= steps_before, "{steps_now} steps against {steps_before}");
                settled += usize::from(steps_now <= 10 && r_now * 100.0 < r_before);
            }
        }
        assert!(failed >= 4, "only {failed} chains where Newton fails");
        assert!(2 * settled >= failed, "{settled} of {failed} settled");
    }

    /// A call that returns before its first step leaves no best state (the
    /// one of an earlier call, another frame's, must not be handed on).
    #[test]
    fn a_newton_call_without_a_step_leaves_no_best_state() {
        let (take, cal) = model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let mut fixed = vec![Pose::IDENTITY; m.bone_count()];
        m.fixed_state(&take, 100, &mut fixed);
        let mut scratch = m.scratch();
        let mut state = fixed.clone();
        m.newton(&m.chain, &m.plans.1, &fixed, &mut state, &mut scratch.newton, &scratch.points, 0.5);
        let mut best = state.clone();
        assert!(scratch.newton.best(&m.chain.bones, &mut best).is_finite());
        let mut not_a_tree = m.plans.1.clone();
        not_a_tree.is_tree = false;
        let r = m.newton(&m.chain, &not_a_tree, &fixed, &mut state, &mut scratch.newton, &scratch.points, 0.5);
        assert!(r.is_none());
        assert_eq!(scratch.newton.best(&m.chain.bones, &mut best), f64::INFINITY);
    }

    /// Warm-started frames, where the second Newton step is a chord step:
    /// they reach the integrator's minimum from the same start, and a limb
    /// bone's free twist about its own axis stays where it started (its
    /// springs cannot hold it; the chord step must not turn it).
    #[test]
    fn warm_newton_frames_reach_the_minimum_and_keep_free_twists() {
        let (take, cal) = model();
        let (newton, seed) = newton_and_converged_seed(&cal);
        let n = newton.bone_count();
        let (mut fixed, mut prev_fixed) = (vec![Pose::IDENTITY; n], vec![Pose::IDENTITY; n]);
        newton.fixed_state(&take, 400, &mut prev_fixed);
        let mut state = prev_fixed.clone();
        newton.relax_frame(&prev_fixed.clone(), &mut state, &mut newton.scratch());
        let (mut moved, mut twist, mut free) = (0.0f64, 0.0f64, 0);
        for f in 401..=430 {
            newton.fixed_state(&take, f, &mut fixed);
            newton.warm_start(&prev_fixed, &fixed, &mut state);
            let start = state.clone();
            let mut b = state.clone();
            let st = newton.relax_frame(&fixed, &mut state, &mut newton.scratch());
            assert!(st.steps <= 3, "frame {f}: {} steps", st.steps);
            seed.relax_frame(&fixed, &mut b, &mut seed.scratch());
            for s in 0..n {
                if !newton.bones[s].sensored {
                    continue;
                }
                moved = moved.max((state[s].t - b[s].t).length());
                if let Some(axis) = newton.plans.0.twist_axis[s] {
                    let q = state[s].r * start[s].r.conjugate();
                    let u = state[s].r * axis;
                    let angle = 2.0 * q.xyz().dot(u).atan2(q.w.abs());
                    twist = twist.max(angle.abs().to_degrees());
                    free += 1;
                }
            }
            prev_fixed.copy_from_slice(&fixed);
        }
        assert!(free > 0);
        // the stop test bounds the last move (below the 1e-5 m tolerance),
        // not the distance left: with the contraction ratio under 0.5 of a
        // converging step that distance is at most the last move again
        assert!(moved < 2.0 * RelaxOptions::default().tolerance, "centres {moved:.2e} m from the integrator's");
        assert!(twist < 1e-3, "a free twist turned by {twist:.2e} deg");
    }
}
