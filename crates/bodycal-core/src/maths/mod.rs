//! Scalar and vector types of the whole crate, and every glam <-> nalgebra
//! conversion.
//!
//! NOTE: glam (`DVec3`, `DQuat`, `DMat3`) carries the hot loops: its small,
//! fixed-size `f64` types are plain `Copy` structs with inlined arithmetic and
//! no generic dispatch, which is what the per-step relaxation needs.
//! nalgebra carries the dense linear algebra that glam lacks (the 6x6 SVD of
//! seed eq. (6), symmetric eigen-decompositions); it only ever sees data
//! through the conversions below.

pub(crate) mod geometry;
pub mod rng;
pub mod stats;

pub use glam::{DMat3 as Mat3, DQuat as Quat, DVec3 as Vec3};

/// A rigid transform `x_world = t + r * x_local`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub r: Quat,
    pub t: Vec3,
}

impl Pose {
    pub const IDENTITY: Pose = Pose { r: Quat::IDENTITY, t: Vec3::ZERO };
    pub fn new(r: Quat, t: Vec3) -> Self {
        Pose { r, t }
    }
    #[inline]
    pub fn apply(&self, x: Vec3) -> Vec3 {
        self.t + self.r * x
    }
    #[inline]
    pub fn inverse(&self) -> Pose {
        let ri = self.r.conjugate();
        Pose { r: ri, t: -(ri * self.t) }
    }
    #[inline]
    pub fn mul(&self, o: &Pose) -> Pose {
        Pose { r: self.r * o.r, t: self.t + self.r * o.t }
    }
}

pub fn to_na3(m: &Mat3) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::from_column_slice(&m.to_cols_array())
}

pub fn from_na3(m: &nalgebra::Matrix3<f64>) -> Mat3 {
    Mat3::from_cols_slice(m.as_slice())
}

pub fn na_vec3(v: Vec3) -> nalgebra::Vector3<f64> {
    nalgebra::Vector3::new(v.x, v.y, v.z)
}

pub fn from_na_vec3(v: &nalgebra::Vector3<f64>) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

/// Quaternion from a rotation matrix that may carry rounding noise; the
/// result is normalised and has `w >= 0`.
pub fn quat_from_mat(m: &Mat3) -> Quat {
    let q = Quat::from_mat3(m).normalize();
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// The rotation vector (axis * angle, radians) of a unit quaternion, angle in
/// `[0, pi]`.
pub fn rotvec(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = Vec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

/// The unit quaternion of a rotation vector (seed eqs. (17)-(18)).
#[inline]
pub fn quat_from_rotvec(v: Vec3) -> Quat {
    let theta = v.length();
    if theta < 1e-12 {
        // second-order accurate for tiny steps, then renormalised
        return Quat::from_xyzw(0.5 * v.x, 0.5 * v.y, 0.5 * v.z, 1.0).normalize();
    }
    let u = v / theta;
    let (s, c) = (0.5 * theta).sin_cos();
    Quat::from_xyzw(u.x * s, u.y * s, u.z * s, c)
}

/// The smallest rotation taking unit vector `a` onto unit vector `b`.
pub fn swing(a: Vec3, b: Vec3) -> Quat {
    Quat::from_rotation_arc(a.normalize(), b.normalize())
}

/// Any unit vector perpendicular to `v`.
pub fn any_perpendicular(v: Vec3) -> Vec3 {
    v.any_orthonormal_vector()
}

/// Rotation angle (radians, `[0, pi]`) of a unit quaternion.
pub fn angle(q: Quat) -> f64 {
    2.0 * q.w.abs().min(1.0).acos()
}

/// A rotation matrix whose columns are `x, y, z` after Gram-Schmidt with `y`
/// kept exactly (then `z = x × y` and `x = y × z`).
pub fn frame_from_y_x(y: Vec3, x_hint: Vec3) -> Mat3 {
    let y = y.normalize();
    let mut x = x_hint - y * x_hint.dot(y);
    if x.length_squared() < 1e-20 {
        x = any_perpendicular(y);
    }
    let x = x.normalize();
    let z = x.cross(y);
    Mat3::from_cols(x, y, z)
}

/// Rounds to `digits` decimals for stable, readable JSON (1e-9 m = 1 nm).
pub fn round(x: f64, digits: i32) -> f64 {
    if !x.is_finite() {
        return x;
    }
    let s = 10f64.powi(digits);
    (x * s).round() / s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotvec_round_trip() {
        for v in [Vec3::new(0.3, -0.2, 0.9), Vec3::new(1e-9, 0.0, 0.0), Vec3::new(0.0, 3.0, 0.0)] {
            let q = quat_from_rotvec(v);
            assert!((rotvec(q) - v).length() < 1e-9, "{v:?}");
        }
    }

    #[test]
    fn nalgebra_round_trip_keeps_columns() {
        let m = Mat3::from_quat(quat_from_rotvec(Vec3::new(0.1, 0.2, 0.3)));
        let n = to_na3(&m);
        assert_eq!(n[(0, 1)], m.y_axis.x);
        assert_eq!(from_na3(&n), m);
    }

    #[test]
    fn pose_inverse() {
        let p = Pose::new(quat_from_rotvec(Vec3::new(0.4, 0.1, -0.3)), Vec3::new(1.0, 2.0, 3.0));
        let x = Vec3::new(0.3, -0.7, 0.2);
        assert!((p.inverse().apply(p.apply(x)) - x).length() < 1e-12);
    }
}
