//! Triangle meshes of the character (seed section 4): the pieces, their
//! bounding spheres, and the procedural shapes of the default character.
//!
//! Everything here is `f64` in metres (or the source file's units before
//! the size correction); the glTF writer rounds to `f32` at the end.

use crate::maths::Vec3;

/// Surface colour of a piece (glTF metallic-roughness, no textures).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    pub base_color: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    pub double_sided: bool,
}

impl Material {
    pub fn plain(name: &str, rgb: [f32; 3]) -> Material {
        Material {
            name: name.into(),
            base_color: [rgb[0], rgb[1], rgb[2], 1.0],
            metallic: 0.0,
            roughness: 0.7,
            double_sided: false,
        }
    }
}

/// Up to four `(segment, weight)` pairs of a vertex, largest weight first;
/// unused slots have weight 0. The weights sum to 1.
pub type Influence = [(usize, f64); 4];

/// The influence of a vertex bound rigidly to one segment.
pub fn rigid(segment: usize) -> Influence {
    [(segment, 1.0), (segment, 0.0), (segment, 0.0), (segment, 0.0)]
}

/// Sums the weights per segment, keeps the four largest (ties: lower
/// segment first) and normalises them to sum 1. `None` when every weight is
/// zero (or not finite).
pub fn influence(pairs: &[(usize, f64)]) -> Option<Influence> {
    let mut acc: Vec<(usize, f64)> = Vec::with_capacity(pairs.len());
    for &(s, w) in pairs {
        if !(w.is_finite() && w > 0.0) {
            continue;
        }
        match acc.iter_mut().find(|(t, _)| *t == s) {
            Some(e) => e.1 += w,
            None => acc.push((s, w)),
        }
    }
    acc.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    acc.truncate(4);
    let sum: f64 = acc.iter().map(|e| e.1).sum();
    if !(sum > 0.0) {
        return None;
    }
    let first = acc[0].0;
    let mut out = [(first, 0.0); 4];
    for (k, &(s, w)) in acc.iter().enumerate() {
        out[k] = (s, w / sum);
    }
    Some(out)
}

/// One glTF primitive of the character: triangles with normals, every vertex
/// bound to the skeleton's segments.
#[derive(Clone, Debug)]
pub struct Part {
    pub name: String,
    /// Index into the character's materials.
    pub material: usize,
    pub positions: Vec<Vec3>,
    /// Unit normals, one per vertex.
    pub normals: Vec<Vec3>,
    pub influences: Vec<Influence>,
    /// Triangle list, counter-clockwise seen from outside.
    pub indices: Vec<u32>,
}

impl Part {
    /// Appends a shape bound rigidly to `segment`.
    pub fn push_shape(&mut self, shape: &Shape, segment: usize) {
        let base = self.positions.len() as u32;
        self.positions.extend_from_slice(&shape.positions);
        self.normals.extend_from_slice(&shape.normals);
        self.influences.extend(std::iter::repeat_n(rigid(segment), shape.positions.len()));
        self.indices.extend(shape.indices.iter().map(|i| i + base));
    }
}

/// A sphere `|x - centre| <= radius`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub centre: Vec3,
    pub radius: f64,
}

impl Sphere {
    pub fn diameter(&self) -> f64 {
        2.0 * self.radius
    }
    fn contains(&self, p: Vec3) -> bool {
        if self.radius < 0.0 {
            return false;
        }
        let d2 = (p - self.centre).length_squared();
        d2 <= self.radius * self.radius * (1.0 + 1e-10) + 1e-24
    }
}

/// The smallest sphere enclosing `points` (Welzl's algorithm, move-to-front
/// variant, exact up to rounding). The points are visited in a fixed
/// pseudo-random order, so the result does not depend on the thread count
/// or on anything but the points.
pub fn bounding_sphere(points: &[Vec3]) -> Sphere {
    if points.is_empty() {
        return Sphere { centre: Vec3::ZERO, radius: 0.0 };
    }
    let mut pts = points.to_vec();
    // deterministic shuffle (Fisher-Yates with a fixed LCG): avoids the
    // quadratic worst case on ordered mesh vertices
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    for i in (1..pts.len()).rev() {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let j = ((state >> 33) % (i as u64 + 1)) as usize;
        pts.swap(i, j);
    }
    let n = pts.len();
    let mut support = Vec::with_capacity(4);
    mtf(&mut pts, n, &mut support)
}

fn mtf(pts: &mut Vec<Vec3>, n: usize, support: &mut Vec<Vec3>) -> Sphere {
    let mut s = sphere_through(support);
    if support.len() == 4 {
        return s;
    }
    let mut i = 0;
    while i < n {
        if !s.contains(pts[i]) {
            support.push(pts[i]);
            s = mtf(pts, i, support);
            support.pop();
            let p = pts.remove(i);
            pts.insert(0, p);
        }
        i += 1;
    }
    s
}

/// The smallest sphere with all of `support` (0-4 points) on its boundary.
fn sphere_through(support: &[Vec3]) -> Sphere {
    match support.len() {
        0 => Sphere { centre: Vec3::ZERO, radius: -1.0 },
        1 => Sphere { centre: support[0], radius: 0.0 },
        2 => diametral(support[0], support[1]),
        3 => circumcircle(support[0], support[1], support[2]),
        _ => circumsphere(support[0], support[1], support[2], support[3]),
    }
}

fn diametral(a: Vec3, b: Vec3) -> Sphere {
    Sphere { centre: (a + b) * 0.5, radius: (b - a).length() * 0.5 }
}

fn circumcircle(a: Vec3, b: Vec3, c: Vec3) -> Sphere {
    let (u, v) = (b - a, c - a);
    let w = u.cross(v);
    let w2 = w.length_squared();
    let scale = u.length_squared().max(v.length_squared());
    if w2 <= 1e-18 * scale * scale {
        // collinear: the two points farthest apart
        let cands = [diametral(a, b), diametral(a, c), diametral(b, c)];
        return cands.into_iter().max_by(|x, y| x.radius.total_cmp(&y.radius)).expect("three candidates");
    }
    let off = (v * u.length_squared() - u * v.length_squared()).cross(w) / (2.0 * w2);
    Sphere { centre: a + off, radius: off.length() }
}

fn circumsphere(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> Sphere {
    let (u, v, w) = (b - a, c - a, d - a);
    let det = u.dot(v.cross(w));
    let scale = u.length().max(v.length()).max(w.length());
    if det.abs() <= 1e-12 * scale * scale * scale {
        // coplanar: the circle of the largest triangle, grown if needed
        let tris = [(a, b, c), (a, b, d), (a, c, d), (b, c, d)];
        let area = |t: &(Vec3, Vec3, Vec3)| (t.1 - t.0).cross(t.2 - t.0).length_squared();
        let t = tris.iter().max_by(|x, y| area(x).total_cmp(&area(y))).expect("four triangles");
        let mut s = circumcircle(t.0, t.1, t.2);
        for p in [a, b, c, d] {
            s.radius = s.radius.max((p - s.centre).length());
        }
        return s;
    }
    // x . u = |u|^2/2 etc. (centre relative to a)
    let (uu, vv, ww) = (u.length_squared(), v.length_squared(), w.length_squared());
    let off = (v.cross(w) * uu + w.cross(u) * vv + u.cross(v) * ww) / (2.0 * det);
    Sphere { centre: a + off, radius: off.length() }
}

/// Vertices, normals and triangles of a primitive shape.
#[derive(Clone, Debug, Default)]
pub struct Shape {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub indices: Vec<u32>,
}

/// Vertices around each ring of the procedural shapes.
const AROUND: usize = 16;
/// Rings of each rounded end.
const CAP_RINGS: usize = 4;

/// A rounded elliptic cylinder from tip `a` to tip `b` (its extreme points
/// along the axis are exactly `a` and `b`): cross-section semi-axes `rx`
/// (along `side`, made perpendicular to the axis) and `rz`, ends rounded by
/// half-ellipsoids of depth `cap` along the axis.
///
/// With a circular section (`rx = rz = r`), `cap = r / 2` and `r <= |b - a| / 4`
/// its smallest enclosing sphere is the one with diameter `|b - a|` (the tips
/// are its farthest points), so a limb built this way has size ratio 1.
pub fn rounded_cylinder(a: Vec3, b: Vec3, side: Vec3, rx: f64, rz: f64, cap: f64) -> Shape {
    let axis = b - a;
    let len = axis.length();
    let ez = axis / len;
    let mut ex = side - ez * side.dot(ez);
    if ex.length_squared() < 1e-12 {
        ex = ez.any_orthonormal_vector();
    }
    let ex = ex.normalize();
    let ey = ez.cross(ex);
    let cap = cap.min(len * 0.5);
    // profile: (distance along the axis, radial factor, axial normal term)
    let mut profile: Vec<(f64, f64, f64)> = Vec::new();
    for k in 1..=CAP_RINGS {
        let phi = k as f64 / CAP_RINGS as f64 * std::f64::consts::FRAC_PI_2;
        let z = cap * (1.0 - phi.cos());
        profile.push((z, phi.sin(), -(cap - z) / (cap * cap)));
    }
    for k in (1..=CAP_RINGS).rev() {
        let phi = k as f64 / CAP_RINGS as f64 * std::f64::consts::FRAC_PI_2;
        let z = cap * (1.0 - phi.cos());
        profile.push((len - z, phi.sin(), (cap - z) / (cap * cap)));
    }
    let mut s = Shape::default();
    s.positions.push(a);
    s.normals.push(-ez);
    for &(z, f, nz) in &profile {
        for j in 0..AROUND {
            let th = j as f64 / AROUND as f64 * std::f64::consts::TAU;
            let (sn, cs) = th.sin_cos();
            let (x, y) = (f * rx * cs, f * rz * sn);
            s.positions.push(a + ez * z + ex * x + ey * y);
            let n = ex * (x / (rx * rx)) + ey * (y / (rz * rz)) + ez * nz;
            s.normals.push(n.normalize());
        }
    }
    s.positions.push(b);
    s.normals.push(ez);
    tube_indices(&mut s.indices, profile.len());
    s
}

/// An ellipsoid with semi-axes `r` along `axes` (orthonormal, right-handed).
pub fn ellipsoid(centre: Vec3, axes: [Vec3; 3], r: [f64; 3]) -> Shape {
    let rings = 2 * CAP_RINGS + 1;
    let mut s = Shape::default();
    s.positions.push(centre - axes[2] * r[2]);
    s.normals.push(-axes[2]);
    for k in 1..=rings {
        let phi = k as f64 / (rings + 1) as f64 * std::f64::consts::PI;
        let (f, zc) = (phi.sin(), -phi.cos());
        for j in 0..AROUND {
            let th = j as f64 / AROUND as f64 * std::f64::consts::TAU;
            let (sn, cs) = th.sin_cos();
            let (x, y, z) = (f * cs, f * sn, zc);
            s.positions.push(centre + axes[0] * (x * r[0]) + axes[1] * (y * r[1]) + axes[2] * (z * r[2]));
            let n = axes[0] * (x / r[0]) + axes[1] * (y / r[1]) + axes[2] * (z / r[2]);
            s.normals.push(n.normalize());
        }
    }
    s.positions.push(centre + axes[2] * r[2]);
    s.normals.push(axes[2]);
    tube_indices(&mut s.indices, rings);
    s
}

/// Triangles of a closed tube: vertex 0 the first pole, `rings` rings of
/// [`AROUND`] vertices, then the second pole. Counter-clockwise from outside
/// for rings running along +z with the ring angle turning from +x to +y.
fn tube_indices(ix: &mut Vec<u32>, rings: usize) {
    let n = AROUND as u32;
    let ring = |k: usize, j: u32| 1 + k as u32 * n + (j % n);
    let last = 1 + rings as u32 * n;
    for j in 0..n {
        ix.extend_from_slice(&[0, ring(0, j + 1), ring(0, j)]);
    }
    for k in 0..rings - 1 {
        for j in 0..n {
            let (a, b, c, d) = (ring(k, j), ring(k, j + 1), ring(k + 1, j), ring(k + 1, j + 1));
            ix.extend_from_slice(&[a, b, d, a, d, c]);
        }
    }
    for j in 0..n {
        ix.extend_from_slice(&[last, ring(rings - 1, j), ring(rings - 1, j + 1)]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn brute_force(p: &[Vec3]) -> f64 {
        // the smallest sphere is determined by 2, 3 or 4 of the points
        let n = p.len();
        let mut best = f64::INFINITY;
        let mut consider = |s: Sphere| {
            if s.radius >= 0.0 && p.iter().all(|&q| (q - s.centre).length() <= s.radius * (1.0 + 1e-9) + 1e-12) {
                best = best.min(s.radius);
            }
        };
        for i in 0..n {
            for j in i + 1..n {
                consider(diametral(p[i], p[j]));
                for k in j + 1..n {
                    consider(circumcircle(p[i], p[j], p[k]));
                    for l in k + 1..n {
                        consider(circumsphere(p[i], p[j], p[k], p[l]));
                    }
                }
            }
        }
        best
    }

    #[test]
    fn welzl_matches_brute_force() {
        let mut state: u64 = 7;
        let mut rnd = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for trial in 0..40 {
            let n = 3 + trial % 10;
            let pts: Vec<Vec3> = (0..n).map(|_| Vec3::new(rnd(), rnd() * 0.5, rnd() * 2.0)).collect();
            let s = bounding_sphere(&pts);
            assert!(pts.iter().all(|&q| (q - s.centre).length() <= s.radius * (1.0 + 1e-9)), "trial {trial}");
            let b = brute_force(&pts);
            assert!((s.radius - b).abs() <= 1e-9 * b.max(1.0), "trial {trial}: {} vs {b}", s.radius);
        }
    }

    #[test]
    fn capsule_sphere_spans_tip_to_tip_and_faces_outwards() {
        let (a, b) = (Vec3::new(0.1, 0.9, 0.0), Vec3::new(0.12, 0.45, 0.03));
        let len = (b - a).length();
        let r = 0.16 * len;
        let s = rounded_cylinder(a, b, Vec3::X, r, r, 0.5 * r);
        let sph = bounding_sphere(&s.positions);
        assert!((sph.diameter() - len).abs() < 1e-9 * len, "{} vs {len}", sph.diameter());
        assert!((sph.centre - (a + b) * 0.5).length() < 1e-9);
        for shape in [s, ellipsoid(Vec3::new(0.0, 1.0, 0.0), [Vec3::X, Vec3::Y, Vec3::Z], [0.1, 0.2, 0.05])] {
            let c = shape.positions.iter().copied().sum::<Vec3>() / shape.positions.len() as f64;
            for t in shape.indices.chunks(3) {
                let [p, q, w] = [0, 1, 2].map(|k| shape.positions[t[k] as usize]);
                let n = (q - p).cross(w - p);
                assert!(n.dot((p + q + w) / 3.0 - c) > 0.0, "inward triangle");
            }
            for n in &shape.normals {
                assert!((n.length() - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn influences_are_summed_and_normalised() {
        let i = influence(&[(3, 0.2), (1, 0.1), (3, 0.3), (2, 0.0)]).unwrap();
        assert_eq!(i[0].0, 3);
        assert!((i[0].1 - 0.5 / 0.6).abs() < 1e-12 && (i[1].1 - 0.1 / 0.6).abs() < 1e-12);
        assert_eq!(i[2].1, 0.0);
        assert!(influence(&[(0, 0.0)]).is_none());
    }
}
