//! Two frames of the sensored skeleton relaxed side by side, one in each lane
//! of a pair of `f64` (SSE2 on every x86-64), by the same Gauss-Newton
//! iterations as [`Model::newton`] (relax/newton.rs).
//!
//! Every lane does exactly the scalar code's operations in the scalar code's
//! order (glam's formulas written out, no fused multiply-add), so a lane's
//! result is the scalar result bit for bit. Only the common course of a
//! warm-started frame runs here: a Gauss-Newton step, then a chord step
//! with the same factorisation, converged. A lane that leaves it (a step
//! that raises the forces, a singular block, no convergence after the chord
//! step) is solved again from its start by the scalar solver.

use super::{Model, Springs};
use crate::maths::{quat_from_rotvec, Pose, Quat, Vec3};
use std::ops::{Add, Mul, Neg, Sub};

/// Two `f64`, one per lane.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(16))]
pub(super) struct F2([f64; 2]);

impl F2 {
    #[inline(always)]
    fn splat(x: f64) -> F2 {
        F2([x, x])
    }
    #[inline(always)]
    fn new(a: f64, b: f64) -> F2 {
        F2([a, b])
    }
    #[inline(always)]
    fn sqrt(self) -> F2 {
        F2([self.0[0].sqrt(), self.0[1].sqrt()])
    }
    #[inline(always)]
    fn recip(self) -> F2 {
        F2([1.0 / self.0[0], 1.0 / self.0[1]])
    }
    #[inline(always)]
    fn is_finite(self) -> [bool; 2] {
        [self.0[0].is_finite(), self.0[1].is_finite()]
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for F2 {
            type Output = F2;
            #[inline(always)]
            fn $f(self, o: F2) -> F2 {
                F2([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
            }
        }
    };
}
binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);

impl Neg for F2 {
    type Output = F2;
    #[inline(always)]
    fn neg(self) -> F2 {
        F2([-self.0[0], -self.0[1]])
    }
}

/// A `Vec3` per lane.
#[derive(Clone, Copy, Debug, Default)]
struct V3 {
    x: F2,
    y: F2,
    z: F2,
}

impl V3 {
    const ZERO: V3 = V3 { x: F2([0.0; 2]), y: F2([0.0; 2]), z: F2([0.0; 2]) };
    #[inline(always)]
    fn splat(v: Vec3) -> V3 {
        V3 { x: F2::splat(v.x), y: F2::splat(v.y), z: F2::splat(v.z) }
    }
    #[inline(always)]
    fn pack(a: Vec3, b: Vec3) -> V3 {
        V3 { x: F2::new(a.x, b.x), y: F2::new(a.y, b.y), z: F2::new(a.z, b.z) }
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> Vec3 {
        Vec3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }
    #[inline(always)]
    fn add(self, o: V3) -> V3 {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
    #[inline(always)]
    fn sub(self, o: V3) -> V3 {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
    #[inline(always)]
    fn scale(self, s: F2) -> V3 {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
    #[inline(always)]
    fn neg(self) -> V3 {
        V3 { x: -self.x, y: -self.y, z: -self.z }
    }
    /// glam's `dot`: `(x x') + (y y') + (z z')`.
    #[inline(always)]
    fn dot(self, o: V3) -> F2 {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    /// glam's `cross`.
    #[inline(always)]
    fn cross(self, o: V3) -> V3 {
        V3 { x: self.y * o.z - o.y * self.z, y: self.z * o.x - o.z * self.x, z: self.x * o.y - o.x * self.y }
    }
    #[inline(always)]
    fn length(self) -> F2 {
        self.dot(self).sqrt()
    }
    #[inline(always)]
    fn is_finite(self) -> [bool; 2] {
        let (x, y, z) = (self.x.is_finite(), self.y.is_finite(), self.z.is_finite());
        [x[0] && y[0] && z[0], x[1] && y[1] && z[1]]
    }
}

/// A unit quaternion per lane.
#[derive(Clone, Copy, Debug)]
struct Q {
    x: F2,
    y: F2,
    z: F2,
    w: F2,
}

impl Q {
    #[inline(always)]
    fn pack(a: Quat, b: Quat) -> Q {
        Q { x: F2::new(a.x, b.x), y: F2::new(a.y, b.y), z: F2::new(a.z, b.z), w: F2::new(a.w, b.w) }
    }
    #[inline(always)]
    fn lane(&self, l: usize) -> Quat {
        Quat::from_xyzw(self.x.0[l], self.y.0[l], self.z.0[l], self.w.0[l])
    }
    /// glam's `mul_vec3`.
    #[inline(always)]
    fn rotate(self, v: V3) -> V3 {
        let w = self.w;
        let b = V3 { x: self.x, y: self.y, z: self.z };
        let b2 = b.dot(b);
        v.scale(w * w - b2).add(b.scale(v.dot(b) * F2::splat(2.0))).add(b.cross(v).scale(w * F2::splat(2.0)))
    }
    /// glam's `mul_quat`.
    #[inline(always)]
    fn mul(self, o: Q) -> Q {
        let (x0, y0, z0, w0) = (self.x, self.y, self.z, self.w);
        let (x1, y1, z1, w1) = (o.x, o.y, o.z, o.w);
        Q {
            x: w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1,
            y: w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1,
            z: w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1,
            w: w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1,
        }
    }
    /// glam's `normalize`: times the reciprocal of the length.
    #[inline(always)]
    fn normalize(self) -> Q {
        let d = self.x * self.x + self.y * self.y + self.z * self.z + self.w * self.w;
        let r = d.sqrt().recip();
        Q { x: self.x * r, y: self.y * r, z: self.z * r, w: self.w * r }
    }
}

/// A 3x3 matrix per lane (columns, as glam).
#[derive(Clone, Copy, Debug)]
struct M3 {
    x: V3,
    y: V3,
    z: V3,
}

impl M3 {
    const ZERO: M3 = M3 { x: V3::ZERO, y: V3::ZERO, z: V3::ZERO };
    #[inline(always)]
    fn diagonal(d: V3) -> M3 {
        let z = F2::splat(0.0);
        M3 { x: V3 { x: d.x, y: z, z }, y: V3 { x: z, y: d.y, z }, z: V3 { x: z, y: z, z: d.z } }
    }
    /// glam's `mul_vec3`: `x v.x`, plus `y v.y`, plus `z v.z`.
    #[inline(always)]
    fn apply(&self, v: V3) -> V3 {
        self.x.scale(v.x).add(self.y.scale(v.y)).add(self.z.scale(v.z))
    }
    #[inline(always)]
    fn mul(&self, o: &M3) -> M3 {
        M3 { x: self.apply(o.x), y: self.apply(o.y), z: self.apply(o.z) }
    }
    #[inline(always)]
    fn add(&self, o: &M3) -> M3 {
        M3 { x: self.x.add(o.x), y: self.y.add(o.y), z: self.z.add(o.z) }
    }
    #[inline(always)]
    fn sub(&self, o: &M3) -> M3 {
        M3 { x: self.x.sub(o.x), y: self.y.sub(o.y), z: self.z.sub(o.z) }
    }
    #[inline(always)]
    fn neg(&self) -> M3 {
        M3 { x: self.x.neg(), y: self.y.neg(), z: self.z.neg() }
    }
    #[inline(always)]
    fn transpose(&self) -> M3 {
        M3 {
            x: V3 { x: self.x.x, y: self.y.x, z: self.z.x },
            y: V3 { x: self.x.y, y: self.y.y, z: self.z.y },
            z: V3 { x: self.x.z, y: self.y.z, z: self.z.z },
        }
    }
    /// glam's `inverse`: cofactors by cross products over the determinant.
    #[inline(always)]
    fn inverse(&self) -> M3 {
        let t0 = self.y.cross(self.z);
        let t1 = self.z.cross(self.x);
        let t2 = self.x.cross(self.y);
        let det = self.z.dot(t2);
        let inv = det.recip();
        M3 { x: t0.scale(inv), y: t1.scale(inv), z: t2.scale(inv) }.transpose()
    }
    #[inline(always)]
    fn is_finite(&self) -> [bool; 2] {
        let (a, b, c) = (self.x.is_finite(), self.y.is_finite(), self.z.is_finite());
        [a[0] && b[0] && c[0], a[1] && b[1] && c[1]]
    }
}

/// `u vᵀ` (as `newton::outer`).
#[inline(always)]
fn outer(u: V3, v: V3) -> M3 {
    M3 { x: u.scale(v.x), y: u.scale(v.y), z: u.scale(v.z) }
}

/// `[a]×` (as `newton::skew`).
#[inline(always)]
fn skew(a: V3) -> M3 {
    let z = F2::splat(0.0);
    M3 { x: V3 { x: z, y: a.z, z: -a.y }, y: V3 { x: -a.z, y: z, z: a.x }, z: V3 { x: a.y, y: -a.x, z } }
}

/// A 6x6 block per lane (as `newton::Block`).
#[derive(Clone, Copy, Debug)]
struct Block {
    ft: M3,
    fr: M3,
    nt: M3,
    nr: M3,
}

impl Block {
    const ZERO: Block = Block { ft: M3::ZERO, fr: M3::ZERO, nt: M3::ZERO, nr: M3::ZERO };
    #[inline(always)]
    fn mul(&self, o: &Block) -> Block {
        Block {
            ft: self.ft.mul(&o.ft).add(&self.fr.mul(&o.nt)),
            fr: self.ft.mul(&o.fr).add(&self.fr.mul(&o.nr)),
            nt: self.nt.mul(&o.ft).add(&self.nr.mul(&o.nt)),
            nr: self.nt.mul(&o.fr).add(&self.nr.mul(&o.nr)),
        }
    }
    #[inline(always)]
    fn apply(&self, v: &V6) -> V6 {
        V6 { a: self.ft.apply(v.a).add(self.fr.apply(v.b)), b: self.nt.apply(v.a).add(self.nr.apply(v.b)) }
    }
    #[inline(always)]
    fn add_assign(&mut self, o: &Block) {
        self.ft = self.ft.add(&o.ft);
        self.fr = self.fr.add(&o.fr);
        self.nt = self.nt.add(&o.nt);
        self.nr = self.nr.add(&o.nr);
    }
    #[inline(always)]
    fn sub_assign(&mut self, o: &Block) {
        self.ft = self.ft.sub(&o.ft);
        self.fr = self.fr.sub(&o.fr);
        self.nt = self.nt.sub(&o.nt);
        self.nr = self.nr.sub(&o.nr);
    }
    /// As `newton::Block::inverse`; per lane whether it is finite.
    #[inline(always)]
    fn inverse(&self) -> (Block, [bool; 2]) {
        let ai = self.ft.inverse();
        let s = self.nr.sub(&self.nt.mul(&ai).mul(&self.fr));
        let si = s.inverse();
        let (fa, fs) = (ai.is_finite(), si.is_finite());
        let aib = ai.mul(&self.fr);
        let cai = self.nt.mul(&ai);
        let inv = Block { ft: ai.add(&aib.mul(&si).mul(&cai)), fr: aib.mul(&si).neg(), nt: si.mul(&cai).neg(), nr: si };
        (inv, [fa[0] && fs[0], fa[1] && fs[1]])
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct V6 {
    a: V3,
    b: V3,
}

impl V6 {
    #[inline(always)]
    fn norm_squared(&self) -> F2 {
        self.a.dot(self.a) + self.b.dot(self.b)
    }
}

/// `newton::IsoSelf` per lane.
#[derive(Clone, Copy)]
struct IsoSelf {
    k: F2,
    ka: V3,
    kaa: M3,
}

impl IsoSelf {
    const ZERO: IsoSelf = IsoSelf { k: F2([0.0; 2]), ka: V3::ZERO, kaa: M3::ZERO };
    #[inline(always)]
    fn block(&self) -> Block {
        let tr = self.kaa.x.x + self.kaa.y.y + self.kaa.z.z;
        let ska = skew(self.ka);
        let mk = -self.k;
        Block {
            ft: M3::diagonal(V3 { x: mk, y: mk, z: mk }),
            fr: ska,
            nt: ska.neg(),
            nr: self.kaa.sub(&M3::diagonal(V3 { x: tr, y: tr, z: tr })),
        }
    }
}

/// `newton::IsoPair` per lane.
#[derive(Clone, Copy)]
struct IsoPair {
    k: F2,
    kai: V3,
    kaj: V3,
    kai_aj: M3,
    kdot: F2,
}

impl IsoPair {
    const ZERO: IsoPair =
        IsoPair { k: F2([0.0; 2]), kai: V3::ZERO, kaj: V3::ZERO, kai_aj: M3::ZERO, kdot: F2([0.0; 2]) };
    #[inline(always)]
    fn block(&self) -> Block {
        let k = self.k;
        let d = self.kdot;
        Block {
            ft: M3::diagonal(V3 { x: k, y: k, z: k }),
            fr: skew(self.kai).neg(),
            nt: skew(self.kaj),
            nr: M3::diagonal(V3 { x: d, y: d, z: d }).sub(&self.kai_aj),
        }
    }
}

/// A bone's pose per lane.
#[derive(Clone, Copy, Debug)]
struct LPose {
    r: Q,
    t: V3,
}

/// Per-pair work arrays of [`Model::newton_pair`].
pub(super) struct LaneScratch {
    st: Vec<LPose>,
    fixed: Vec<LPose>,
    g: Vec<V6>,
    diag: Vec<Block>,
    up: Vec<Block>,
    down: Vec<Block>,
    iso_diag: Vec<IsoSelf>,
    iso_up: Vec<IsoPair>,
    iso_down: Vec<IsoPair>,
    slot_parent: Vec<Option<usize>>,
    dinv: Vec<Block>,
    h: Vec<V6>,
    delta: Vec<V6>,
    factored_r: Vec<Q>,
}

impl LaneScratch {
    pub fn new(m: &Model) -> LaneScratch {
        let n = m.bones.len();
        let p0 = LPose { r: Q::pack(Quat::IDENTITY, Quat::IDENTITY), t: V3::ZERO };
        let mut slot_parent = vec![None; n];
        for &(b, p) in &m.plans.0.order {
            slot_parent[b] = p;
        }
        LaneScratch {
            st: vec![p0; n],
            fixed: vec![p0; n],
            g: vec![V6::default(); n],
            diag: vec![Block::ZERO; n],
            up: vec![Block::ZERO; n],
            down: vec![Block::ZERO; n],
            iso_diag: vec![IsoSelf::ZERO; n],
            iso_up: vec![IsoPair::ZERO; n],
            iso_down: vec![IsoPair::ZERO; n],
            slot_parent,
            dinv: vec![Block::ZERO; n],
            h: vec![V6::default(); n],
            delta: vec![V6::default(); n],
            factored_r: vec![p0.r; n],
        }
    }
}

impl Model {
    /// Whether [`Model::newton_pair`] applies: Newton's method on a tree
    /// of isotropic springs (no chain tension in the sensored set).
    pub(super) fn lanes_apply(&self) -> bool {
        let set = &self.sensored;
        self.opts.solver == super::Solver::Newton
            && set.tensions.is_empty()
            && !set.bones.is_empty()
            && self.plans.0.is_tree
    }

    /// The sensored skeleton's Newton iterations on two frames at once
    /// (`states[l]`, anchors' targets `fixed[l]`), each lane as
    /// [`Model::newton`] would do them. Per lane: the iterations when it
    /// converged on the common course (a Gauss-Newton step, then a chord
    /// step), else `None`, its state then undefined (the caller solves it
    /// again from its start).
    pub(super) fn newton_pair(
        &self,
        fixed: [&[Pose]; 2],
        states: [&mut [Pose]; 2],
        ls: &mut LaneScratch,
        points: &[Vec<Vec3>],
    ) -> [Option<u32>; 2] {
        let set = &self.sensored;
        let plan = &self.plans.0;
        let tol = self.opts.tolerance;
        let [sa, sb] = states;
        for &b in &set.bones {
            ls.st[b] = LPose { r: Q::pack(sa[b].r, sb[b].r), t: V3::pack(sa[b].t, sb[b].t) };
            ls.fixed[b] = LPose { r: Q::pack(fixed[0][b].r, fixed[1][b].r), t: V3::pack(fixed[0][b].t, fixed[1][b].t) };
        }
        let mut ok = [true; 2];
        let mut done: [Option<u32>; 2] = [None; 2];
        // iteration 1: the Jacobian, its factorisation, a full step
        self.lanes_assemble(set, &plan.in_set, ls, true);
        let merit1 = merit(set, ls);
        let fin = self.lanes_factor(plan, ls);
        for (o, f) in ok.iter_mut().zip(fin) {
            *o &= f;
        }
        for &b in &set.bones {
            ls.factored_r[b] = ls.st[b].r;
        }
        lanes_solve(plan, ls);
        let move1 = lanes_update(set, ls, points, &mut ok);
        for l in 0..2 {
            if ok[l] && move1.0[l] < tol {
                done[l] = Some(1);
                write_lane(set, ls, l, if l == 0 { &mut *sa } else { &mut *sb });
            }
        }
        if done.iter().zip(ok).all(|(d, o)| d.is_some() || !o) {
            return done;
        }
        // iteration 2: forces only, a chord step with the same factorisation
        self.lanes_assemble(set, &plan.in_set, ls, false);
        let merit2 = merit(set, ls);
        // (a rise of the forces: the scalar solver halves the step)
        for ((o, m2), m1) in ok.iter_mut().zip(merit2.0).zip(merit1.0) {
            *o &= m2 <= m1;
        }
        for &b in &set.bones {
            if let Some(axis) = plan.twist_axis[b] {
                let u = ls.factored_r[b].rotate(V3::splat(axis));
                let t = ls.g[b].b;
                ls.g[b].b = t.sub(u.scale(t.dot(u)));
            }
        }
        lanes_solve(plan, ls);
        let move2 = lanes_update(set, ls, points, &mut ok);
        for l in 0..2 {
            if done[l].is_some() || !ok[l] {
                continue;
            }
            let (m1, m2) = (move1.0[l], move2.0[l]);
            let rho = m2 / m1;
            if m2 < tol || (m1.is_finite() && rho < 0.5 && m2 * rho / (1.0 - rho) < tol) {
                done[l] = Some(2);
                write_lane(set, ls, l, if l == 0 { &mut *sa } else { &mut *sb });
            }
        }
        done
    }

    /// As `Model::assemble` (relax/newton.rs) for isotropic springs.
    fn lanes_assemble(&self, set: &Springs, in_set: &[bool], ls: &mut LaneScratch, jac: bool) {
        let o = &self.opts;
        for &b in &set.bones {
            ls.g[b] = V6::default();
            if jac {
                ls.diag[b] = Block::ZERO;
                ls.up[b] = Block::ZERO;
                ls.down[b] = Block::ZERO;
                ls.iso_diag[b] = IsoSelf::ZERO;
                ls.iso_up[b] = IsoPair::ZERO;
                ls.iso_down[b] = IsoPair::ZERO;
            }
        }
        let k = F2::splat(o.spring);
        for j in &set.joints {
            let (pp, pc) = (ls.st[j.parent], ls.st[j.child]);
            let (ap, ac) = (pp.r.rotate(V3::splat(j.a)), pc.r.rotate(V3::splat(j.b)));
            let (vp, vc) = (pp.t.add(ap), pc.t.add(ac));
            if j.on_child {
                pull(ls, jac, in_set, j.child, ac, Some((j.parent, ap)), k, vp.sub(vc).scale(k));
            }
            if j.on_parent {
                pull(ls, jac, in_set, j.parent, ap, Some((j.child, ac)), k, vc.sub(vp).scale(k));
            }
        }
        let ka = F2::splat(o.anchor);
        for a in &set.anchors {
            let p = ls.st[a.bone];
            let ap = V3::splat(a.p);
            let arm = p.r.rotate(ap);
            let v = p.t.add(arm);
            let fx = ls.fixed[a.bone];
            let target = fx.t.add(fx.r.rotate(ap));
            pull(ls, jac, in_set, a.bone, arm, None, ka, target.sub(v).scale(ka));
        }
        let kt = F2::splat(0.5 * o.spring);
        for t in &set.twists {
            let (fp, lp) = (ls.st[t.follower], ls.st[t.leader]);
            for sgn in [-1.0, 1.0] {
                let s = sgn * o.twist_offset;
                let af = fp.r.rotate(V3::splat(t.f_point + t.f_axis * s));
                let al = lp.r.rotate(V3::splat(t.l_point + t.l_axis * s));
                let f = lp.t.add(al).sub(fp.t.add(af)).scale(kt);
                pull(ls, jac, in_set, t.follower, af, Some((t.leader, al)), kt, f);
            }
        }
        if jac {
            for &b in &set.bones {
                let (d, u, w) = (ls.iso_diag[b].block(), ls.iso_up[b].block(), ls.iso_down[b].block());
                ls.diag[b].add_assign(&d);
                ls.up[b].add_assign(&u);
                ls.down[b].add_assign(&w);
            }
        }
    }

    /// As `Model::factor` (no Levenberg-Marquardt damping); per lane whether
    /// every block was invertible.
    fn lanes_factor(&self, plan: &super::newton::Plan, ls: &mut LaneScratch) -> [bool; 2] {
        let mut ok = [true; 2];
        for &(b, p) in &plan.order {
            let mut db = ls.diag[b];
            let mut scale = [0.0f64; 2];
            for (l, s) in scale.iter_mut().enumerate() {
                let d =
                    [db.ft.x.x.0[l], db.ft.y.y.0[l], db.ft.z.z.0[l], db.nr.x.x.0[l], db.nr.y.y.0[l], db.nr.z.z.0[l]];
                *s = d.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
            }
            let e = F2::new(1e-9 * scale[0], 1e-9 * scale[1]);
            let damp = M3::diagonal(V3 { x: e, y: e, z: e });
            db.ft = db.ft.sub(&damp);
            db.nr = db.nr.sub(&damp);
            let (inv, fin) = db.inverse();
            ok[0] &= fin[0];
            ok[1] &= fin[1];
            ls.dinv[b] = inv;
            if let Some(p) = p {
                let x = inv.mul(&ls.up[b]);
                let upd = ls.down[b].mul(&x);
                ls.diag[p].sub_assign(&upd);
            }
        }
        ok
    }
}

/// As `Model::add_pull` for an isotropic spring `k`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn pull(ls: &mut LaneScratch, jac: bool, in_set: &[bool], j: usize, aj: V3, i: Option<(usize, V3)>, k: F2, f: V3) {
    if !in_set[j] {
        return;
    }
    ls.g[j].a = ls.g[j].a.add(f);
    ls.g[j].b = ls.g[j].b.add(aj.cross(f));
    if !jac {
        return;
    }
    let d = &mut ls.iso_diag[j];
    let ka = aj.scale(k);
    d.k = d.k + k;
    d.ka = d.ka.add(ka);
    d.kaa = d.kaa.add(&outer(ka, aj));
    let Some((i, ai)) = i else { return };
    if !in_set[i] {
        return;
    }
    let slot = if ls.slot_parent[j] == Some(i) {
        &mut ls.iso_up[j]
    } else if ls.slot_parent[i] == Some(j) {
        &mut ls.iso_down[i]
    } else {
        return;
    };
    let kai = ai.scale(k);
    slot.k = slot.k + k;
    slot.kai = slot.kai.add(kai);
    slot.kaj = slot.kaj.add(aj.scale(k));
    slot.kai_aj = slot.kai_aj.add(&outer(kai, aj));
    slot.kdot = slot.kdot + kai.dot(aj);
}

/// `Σ |g_b|²` over the set's bones, in their order (as the scalar sum).
fn merit(set: &Springs, ls: &LaneScratch) -> F2 {
    let mut m = F2::splat(-0.0);
    for &b in &set.bones {
        m = m + ls.g[b].norm_squared();
    }
    m
}

/// As `Model::solve_factored`.
fn lanes_solve(plan: &super::newton::Plan, ls: &mut LaneScratch) {
    for &(b, _) in &plan.order {
        ls.h[b] = ls.g[b];
    }
    for &(b, p) in &plan.order {
        if let Some(p) = p {
            let y = ls.dinv[b].apply(&ls.h[b]);
            let dy = ls.down[b].apply(&y);
            ls.h[p] = V6 { a: ls.h[p].a.sub(dy.a), b: ls.h[p].b.sub(dy.b) };
        }
    }
    for &(b, p) in plan.order.iter().rev() {
        let rhs = match p {
            Some(p) => {
                let u = ls.up[b].apply(&ls.delta[p]);
                V6 { a: ls.h[b].a.add(u.a), b: ls.h[b].b.add(u.b) }
            }
            None => ls.h[b],
        };
        let d = ls.dinv[b].apply(&rhs);
        ls.delta[b] = V6 { a: d.a.neg(), b: d.b.neg() };
    }
}

/// Applies the step `delta` to every bone (the rotation vector's quaternion
/// per lane by the scalar function) and returns per lane the largest move
/// of a spring point; a lane with a step that is not finite is marked in
/// `ok`.
fn lanes_update(set: &Springs, ls: &mut LaneScratch, points: &[Vec<Vec3>], ok: &mut [bool; 2]) -> F2 {
    let mut max_move = [0.0f64; 2];
    for &b in &set.bones {
        let (dt, dth) = (ls.delta[b].a, ls.delta[b].b);
        let (ft, fr) = (dt.is_finite(), dth.is_finite());
        for l in 0..2 {
            ok[l] &= ft[l] && fr[l];
        }
        let rq = |l: usize| if ok[l] { quat_from_rotvec(dth.lane(l)) } else { Quat::IDENTITY };
        let rot = Q::pack(rq(0), rq(1));
        let pose = &mut ls.st[b];
        for p in &points[b] {
            let arm = pose.r.rotate(V3::splat(*p));
            let mv = dt.add(rot.rotate(arm)).sub(arm).length();
            for (m, v) in max_move.iter_mut().zip(mv.0) {
                *m = m.max(v);
            }
        }
        pose.t = pose.t.add(dt);
        pose.r = rot.mul(pose.r).normalize();
    }
    F2(max_move)
}

/// Lane `l` of the set's bones into `state`.
fn write_lane(set: &Springs, ls: &LaneScratch, l: usize, state: &mut [Pose]) {
    for &b in &set.bones {
        state[b] = Pose::new(ls.st[b].r.lane(l), ls.st[b].t.lane(l));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::relax::{FrameStats, RelaxOptions};

    fn bits(p: &Pose) -> [u64; 7] {
        let (r, t) = (p.r, p.t);
        [r.x, r.y, r.z, r.w, t.x, t.y, t.z].map(f64::to_bits)
    }

    /// Each lane of a pair gives the scalar solver's iterations and poses
    /// bit for bit; a frame started far off (more iterations) is handed
    /// back.
    #[test]
    fn each_lane_is_the_scalar_solver_bit_for_bit() {
        let (take, cal) = crate::relax::newton::tests::model();
        let m = Model::new(&cal, &RelaxOptions::default());
        assert!(m.lanes_apply());
        let nb = m.bone_count();
        let mut scratch = m.scratch();
        let mut ls = LaneScratch::new(&m);
        // a frame's fixed poses and start: warm from the frame before, or cold
        let start = |f: usize, warm: bool, scratch: &mut crate::relax::Scratch| {
            let mut fixed = vec![Pose::IDENTITY; nb];
            m.sensored_state(&take, f, &mut fixed);
            let mut state = fixed.clone();
            if warm {
                let mut prev = vec![Pose::IDENTITY; nb];
                m.sensored_state(&take, f - 1, &mut prev);
                let mut s = prev.clone();
                m.solve_set(&m.sensored, &m.plans.0, &prev, &mut s, scratch);
                state.copy_from_slice(&s);
                m.warm_start_sensored(&prev, &fixed, &mut state);
            }
            (fixed, state)
        };
        let (mut same, mut handed_back) = (0, 0);
        for (k, (fa, fb)) in
            [(40, 900), (41, 901), (300, 1200), (555, 77), (1000, 1001), (10, 11)].into_iter().enumerate()
        {
            // lane b of the last two pairs cold, lane b of the very last
            // turned far off
            let (xa, mut sa) = start(fa, true, &mut scratch);
            let (xb, mut sb) = start(fb, k < 4, &mut scratch);
            if k == 5 {
                for (i, s) in sb.iter_mut().enumerate() {
                    let axis = Vec3::new(1.0, i as f64 * 0.37, -0.5).normalize();
                    s.r = (quat_from_rotvec(axis * 0.6) * s.r).normalize();
                }
            }
            let (mut ra, mut rb) = (sa.clone(), sb.clone());
            let got = m.newton_pair([&xa, &xb], [&mut sa, &mut sb], &mut ls, &scratch.points);
            for (g, (x, (s, r))) in got.into_iter().zip([(&xa, (&sa, &mut ra)), (&xb, (&sb, &mut rb))]) {
                let n = m.solve_set(&m.sensored, &m.plans.0, x, r, &mut scratch);
                match g {
                    Some(g) => {
                        assert_eq!(g, n);
                        for &b in &m.sensored.bones {
                            assert_eq!(bits(&s[b]), bits(&r[b]), "bone {b}");
                        }
                        same += 1;
                    }
                    None => {
                        assert!(n > 2, "a frame the scalar solver took in {n} iterations was handed back");
                        handed_back += 1;
                    }
                }
            }
        }
        assert!(same >= 9, "{same} lanes matched");
        assert!(handed_back >= 1, "no cold frame was handed back");
    }

    /// Two chunks relaxed side by side give the rows, steps and energies of
    /// each chunk relaxed alone, bit for bit, also when one is shorter.
    #[test]
    fn chunks_side_by_side_are_the_chunks_alone() {
        let (take, cal) = crate::relax::newton::tests::model();
        let m = Model::new(&cal, &RelaxOptions::default());
        let nb = m.bone_count();
        let (la, lb) = (90, 70);
        let (s0, s1) = (200, 700);
        let mut pair = (vec![Pose::IDENTITY; la * nb], vec![Pose::IDENTITY; lb * nb]);
        let mut pair_st = (vec![FrameStats::default(); la], vec![FrameStats::default(); lb]);
        m.relax_sensored_chunks(&take, (s0, &mut pair.0, &mut pair_st.0), Some((s1, &mut pair.1, &mut pair_st.1)));
        let mut alone = (vec![Pose::IDENTITY; la * nb], vec![Pose::IDENTITY; lb * nb]);
        let mut alone_st = (vec![FrameStats::default(); la], vec![FrameStats::default(); lb]);
        m.relax_sensored_chunks(&take, (s0, &mut alone.0, &mut alone_st.0), None);
        m.relax_sensored_chunks(&take, (s1, &mut alone.1, &mut alone_st.1), None);
        for (p, a) in pair.0.iter().chain(&pair.1).zip(alone.0.iter().chain(&alone.1)) {
            assert_eq!(bits(p), bits(a));
        }
        for (p, a) in pair_st.0.iter().chain(&pair_st.1).zip(alone_st.0.iter().chain(&alone_st.1)) {
            assert_eq!((p.steps, p.energy.to_bits()), (a.steps, a.energy.to_bits()));
        }
    }
}
