//! Rotations and rigid fits: the polar factor, Kabsch, similarity transforms.

use crate::maths::{Mat3, Vec3};

/// The rotation nearest to `m` (orthogonal polar factor, det +1).
pub fn polar(m: &Mat3) -> Mat3 {
    let svd = crate::maths::to_na3(m).svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut r = u * vt;
    if r.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        r = u2 * vt;
    }
    crate::maths::from_na3(&r)
}

/// A similarity transform `x -> s R x + t`.
#[derive(Clone, Copy, Debug)]
pub struct Similarity {
    pub s: f64,
    pub r: Mat3,
    pub t: Vec3,
}

impl Similarity {
    pub fn apply(&self, x: Vec3) -> Vec3 {
        self.t + self.r * x * self.s
    }
}

/// The rotation `R` minimising `Σ |R (a - ā) - (b - b̄)|²` (Kabsch, with
/// the reflection guard).
pub fn kabsch(a: &[Vec3], b: &[Vec3]) -> Mat3 {
    let n = a.len() as f64;
    let ca = a.iter().copied().sum::<Vec3>() / n;
    let cb = b.iter().copied().sum::<Vec3>() / n;
    let mut h = Mat3::ZERO;
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (*x - ca, *y - cb);
        // h += y xᵀ
        h += Mat3::from_cols(y * x.x, y * x.y, y * x.z);
    }
    polar(&h)
}
