//! The BVH writer (docs/formats.md "Outputs of solve").
//!
//! Rest pose: a T-pose built from the calibrated bones (up +Y, facing +Z,
//! arms along ±X in the default template), each segment's rest rotation from
//! [`crate::calibrate::SegmentCal::rest`]. Every joint's rotation is the
//! change from that rest pose, relative to its parent, written as
//! `Zrotation Xrotation Yrotation` (local = Rz · Rx · Ry, degrees), unwrapped
//! so that angles are continuous from frame to frame. The root carries
//! `Xposition Yposition Zposition` in world axes and a zero OFFSET, so
//! forward kinematics of the file gives the joint centres in the input's
//! world frame.

use crate::error::Result;
use crate::maths::{Mat3, Pose, Quat, Vec3};
use crate::subject::Subject;
use std::fmt::Write as _;
use std::path::Path;

crate::choices! {
/// The BVH's length unit (`--bvh-units`; MotionBuilder reads BVH as cm).
#[derive(Default)]
pub enum BvhUnits ("bvh_units") {
    #[default]
    Metres = "m",
    Centimetres = "cm",
}
}

impl BvhUnits {
    pub fn scale(self) -> f64 {
        match self {
            BvhUnits::Metres => 1.0,
            BvhUnits::Centimetres => 100.0,
        }
    }
}

/// Segments in depth-first order (the order of the BVH hierarchy and of
/// the motion channels).
pub fn dfs_order(cal: &Subject) -> Vec<usize> {
    let mut out = Vec::new();
    let mut stack = vec![0usize];
    while let Some(s) = stack.pop() {
        out.push(s);
        for &c in cal.template.segments[s].children.iter().rev() {
            stack.push(c);
        }
    }
    out
}

/// Rest-pose OFFSET of each segment's proximal joint from its parent's
/// (metres); zero for the root.
pub fn rest_offsets(cal: &Subject) -> Vec<Vec3> {
    (0..cal.segments.len())
        .map(|s| match &cal.joints[s] {
            None => Vec3::ZERO,
            Some(j) => {
                let p = &cal.segments[j.parent];
                p.rest * (j.in_parent - p.proximal)
            }
        })
        .collect()
}

/// Rest-pose End Site offsets of the leaves.
pub fn end_offsets(cal: &Subject) -> Vec<Option<Vec3>> {
    cal.segments.iter().map(|s| s.end.map(|e| s.rest * (e - s.proximal))).collect()
}

/// BVH joint rotations (world, rest -> current) of one joined frame.
pub fn global_rotations(cal: &Subject, joined: &[Pose]) -> Vec<Quat> {
    joined.iter().zip(&cal.segments).map(|(p, s)| (p.r * s.rest.conjugate()).normalize()).collect()
}

/// ZXY Euler angles (radians) of a rotation: `R = Rz(z) Rx(x) Ry(y)`.
pub fn euler_zxy(q: Quat) -> [f64; 3] {
    let m = Mat3::from_quat(q);
    // row r, column c = m.col(c)[r]
    let r21 = m.y_axis.z;
    let x = r21.clamp(-1.0, 1.0).asin();
    let (r20, r22) = (m.x_axis.z, m.z_axis.z);
    let (r01, r11) = (m.y_axis.x, m.y_axis.y);
    let y = (-r20).atan2(r22);
    let z = (-r01).atan2(r11);
    [z, x, y]
}

/// `Rz(z) Rx(x) Ry(y)`.
pub fn from_euler_zxy([z, x, y]: [f64; 3]) -> Quat {
    Quat::from_rotation_z(z) * Quat::from_rotation_x(x) * Quat::from_rotation_y(y)
}

/// The ZXY angles of `q` closest to `prev` (continuity across frames):
/// both equivalent triples `(z, x, y)` and `(z+π, π-x, y+π)`, each unwrapped
/// by whole turns towards `prev`.
pub fn euler_zxy_near(q: Quat, prev: Option<[f64; 3]>) -> [f64; 3] {
    near_of(euler_zxy(q), prev)
}

/// The triple equivalent to `a` ([`euler_zxy`], or any other sequence of
/// three distinct axes) closest to `prev`.
pub(crate) fn near_of(a: [f64; 3], prev: Option<[f64; 3]>) -> [f64; 3] {
    let Some(p) = prev else { return a };
    let pi = std::f64::consts::PI;
    // the usual case: every angle within 0.5 rad of the previous frame's.
    // Then `a` unwraps to itself (up to the sign of a zero, kept as the
    // general path gives it) and the other triple, π away in its first
    // angle, is farther (squared distance over 6.9 against under 0.75).
    if (0..3).all(|i| (a[i] - p[i]).abs() < 0.5) {
        return a.map_with(&p, |x, px| x - (2.0 * pi) * 0.0f64.copysign((x - px) / (2.0 * pi)));
    }
    let b = [a[0] + pi, pi - a[1], a[2] + pi];
    let unwrap = |v: [f64; 3]| v.map_with(&p, |x, px| x - (2.0 * pi) * round_near_zero((x - px) / (2.0 * pi)));
    let (ua, ub) = (unwrap(a), unwrap(b));
    let dist = |v: &[f64; 3]| (0..3).map(|i| (v[i] - p[i]).powi(2)).sum::<f64>();
    if dist(&ub) < dist(&ua) {
        ub
    } else {
        ua
    }
}

/// `d.round()`, without the library call for `|d| < 0.5` (the usual case
/// of an angle next to the previous frame's): the same value, sign of zero
/// included.
#[inline]
fn round_near_zero(d: f64) -> f64 {
    if d.abs() < 0.5 {
        0.0f64.copysign(d)
    } else {
        d.round()
    }
}

trait MapWith {
    fn map_with(self, o: &[f64; 3], f: impl Fn(f64, f64) -> f64) -> [f64; 3];
}
impl MapWith for [f64; 3] {
    fn map_with(self, o: &[f64; 3], f: impl Fn(f64, f64) -> f64) -> [f64; 3] {
        [f(self[0], o[0]), f(self[1], o[1]), f(self[2], o[2])]
    }
}

/// Renders the BVH text of a joined motion (`joined[frame * segments + s]`).
pub fn render(cal: &Subject, joined: &[Pose], fps: f64, units: BvhUnits) -> String {
    let mut out = Vec::new();
    stream(cal, joined, fps, units, &mut out).expect("writing to memory");
    String::from_utf8(out).expect("ASCII")
}

/// Writes the BVH text into `w`: the angles of each joint in frame order
/// (continuity runs along the frames) with the joints in parallel, then the
/// motion lines formatted in parallel over fixed blocks of frames, a group of
/// blocks at a time (bounded memory).
pub fn stream(
    cal: &Subject,
    joined: &[Pose],
    fps: f64,
    units: BvhUnits,
    w: &mut dyn std::io::Write,
) -> std::io::Result<()> {
    use rayon::prelude::*;
    let ns = cal.segments.len();
    let frames = joined.len() / ns;
    let order = dfs_order(cal);
    let offsets = rest_offsets(cal);
    let ends = end_offsets(cal);
    let k = units.scale();
    let mut head = String::with_capacity(8192);
    head.push_str("HIERARCHY\n");
    write_joint(cal, 0, 0, &offsets, &ends, k, &mut head);
    let _ = write!(head, "MOTION\nFrames: {frames}\nFrame Time: {:.9}\n", 1.0 / fps);
    w.write_all(head.as_bytes())?;
    let rest: Vec<Quat> = cal.segments.iter().map(|s| s.rest.conjugate()).collect();
    let g = |f: usize, s: usize| (joined[f * ns + s].r * rest[s]).normalize();
    // angles as f32 bits would lose the 6 decimals: kept as f64, 24 B a
    // joint-frame, for one group of blocks at a time (bounded memory).
    // NOTE: per group two passes: the trigonometry frame by frame in parallel
    // blocks (each frame's poses are one contiguous row), then the continuity
    // of each joint along the frames ([`euler_zxy_near`] of the same triples),
    // which carries the group's last row into the next group.
    let nj = order.len();
    const BLOCK: usize = 512;
    const GROUP: usize = 16;
    let n_blocks = frames.div_ceil(BLOCK);
    let mut angles = vec![[0.0f64; 3]; (GROUP * BLOCK).min(frames) * nj];
    let mut prev_row: Option<Vec<[f64; 3]>> = None;
    for group in (0..n_blocks).step_by(GROUP) {
        let f0 = group * BLOCK;
        let f1 = ((group + GROUP) * BLOCK).min(frames);
        let rows_of_group = &mut angles[..(f1 - f0) * nj];
        rows_of_group.par_chunks_mut(BLOCK * nj.max(1)).enumerate().for_each(|(b, rows)| {
            crate::cancel::check();
            // each segment's global rotation once a frame (a parent's serves all its children)
            let mut gs = vec![Quat::IDENTITY; ns];
            for (k, row) in rows.chunks_mut(nj.max(1)).enumerate() {
                let f = f0 + b * BLOCK + k;
                for (s, q) in gs.iter_mut().enumerate() {
                    *q = g(f, s);
                }
                for (e, &s) in row.iter_mut().zip(&order) {
                    let local = match cal.template.segments[s].parent {
                        None => gs[s],
                        Some(p) => gs[p].conjugate() * gs[s],
                    };
                    *e = euler_zxy(local.normalize());
                }
            }
        });
        // continuity in place, frame after frame (rows in memory order: a
        // joint-by-joint pass would stride through the whole array per joint)
        if let Some(prev) = &prev_row {
            for (e, p) in rows_of_group[..nj].iter_mut().zip(prev) {
                *e = near_of(*e, Some(*p));
            }
        }
        for f in 1..f1 - f0 {
            let (done, rest) = rows_of_group.split_at_mut(f * nj);
            let prev = &done[(f - 1) * nj..];
            for (e, p) in rest[..nj].iter_mut().zip(prev) {
                *e = near_of(*e, Some(*p));
            }
        }
        prev_row = Some(rows_of_group[(f1 - f0 - 1) * nj..].to_vec());
        let angles = &*rows_of_group;
        let blocks: Vec<Vec<u8>> = (group..(group + GROUP).min(n_blocks))
            .into_par_iter()
            .map(|b| {
                let mut out = Vec::with_capacity(BLOCK * (order.len() * 3 + 3) * 12);
                for f in b * BLOCK..((b + 1) * BLOCK).min(frames) {
                    let root = joined[f * ns].apply(cal.segments[0].proximal) * k;
                    push_fixed6(&mut out, root.x);
                    for v in [root.y, root.z] {
                        out.push(b' ');
                        push_fixed6(&mut out, v);
                    }
                    let r = f - f0;
                    for a in &angles[r * nj..(r + 1) * nj] {
                        for &v in a {
                            out.push(b' ');
                            push_fixed6(&mut out, v.to_degrees());
                        }
                    }
                    out.push(b'\n');
                }
                out
            })
            .collect();
        for b in blocks {
            w.write_all(&b)?;
        }
    }
    Ok(())
}

/// Appends `x` with six decimals (rounded to the nearest 1e-6, halves away
/// from zero; `-0` is written `0.000000`).
///
/// NOTE: the digits go two at a time from a table into a 32-byte buffer
/// (right to left from the number's end, known from its integer part's
/// digits), which is appended whole and cut to the number's length: a copy
/// of the number's own length would be a call to `memcpy` per number. The
/// rounding is `f64::round`'s, by the truncating conversion and the exact
/// remainder (`round` itself is a library call on x86-64).
#[inline]
pub fn push_fixed6(out: &mut Vec<u8>, x: f64) {
    let y = x * 1e6;
    // |y| < 2^52: `y - t` is exact, so this is `y.round()`
    if !(y.abs() < 4.0e15) {
        push_fixed6_general(out, x);
        return;
    }
    let t = y as i64;
    let r = y - t as f64;
    let v = if r >= 0.5 {
        t + 1
    } else if r <= -0.5 {
        t - 1
    } else {
        t
    };
    let u = v.unsigned_abs();
    let int = u / 1_000_000;
    let digits = match int {
        0..=9 => 1,
        10..=99 => 2,
        100..=999 => 3,
        _ => int.ilog10() as usize + 1,
    };
    let neg = usize::from(v < 0);
    let len = neg + digits + 7;
    let mut b = [b'-'; 32];
    let pair = |b: &mut [u8; 32], at: usize, n: u64| {
        let d = n as usize * 2;
        b[at..at + 2].copy_from_slice(&DIGIT_PAIRS[d..d + 2]);
    };
    let mut frac = u % 1_000_000;
    for k in 0..3 {
        pair(&mut b, len - 2 - 2 * k, frac % 100);
        frac /= 100;
    }
    b[neg + digits] = b'.';
    let (mut n, mut end) = (int, neg + digits);
    while n >= 10 {
        pair(&mut b, end - 2, n % 100);
        n /= 100;
        end -= 2;
    }
    if end > neg {
        b[end - 1] = b'0' + n as u8;
    }
    let start = out.len();
    out.extend_from_slice(&b);
    out.truncate(start + len);
}

/// "00" to "99".
const DIGIT_PAIRS: &[u8; 200] = b"0001020304050607080910111213141516171819\
2021222324252627282930313233343536373839\
4041424344454647484950515253545556575859\
6061626364656667686970717273747576777879\
8081828384858687888990919293949596979899";

/// [`push_fixed6`] of a number too large for its integer path (or not
/// finite).
#[cold]
fn push_fixed6_general(out: &mut Vec<u8>, x: f64) {
    let s = format!("{x:.6}");
    out.extend_from_slice(if s == "-0.000000" { "0.000000" } else { &s }.as_bytes());
}

/// The motion lines of a BVH one frame at a time, as [`stream`] writes
/// them for a whole motion (the same angles, continuity and digits): for a
/// live session's frames.
pub struct MotionLines {
    order: Vec<usize>,
    parents: Vec<Option<usize>>,
    rest: Vec<Quat>,
    root_point: Vec3,
    k: f64,
    global: Vec<Quat>,
    prev: Option<Vec<[f64; 3]>>,
}

impl MotionLines {
    pub fn new(cal: &Subject, units: BvhUnits) -> MotionLines {
        MotionLines {
            order: dfs_order(cal),
            parents: cal.template.segments.iter().map(|s| s.parent).collect(),
            rest: cal.segments.iter().map(|s| s.rest.conjugate()).collect(),
            root_point: cal.segments[0].proximal,
            k: units.scale(),
            global: vec![Quat::IDENTITY; cal.segments.len()],
            prev: None,
        }
    }

    /// The header: the hierarchy and a `MOTION` section of `frames` frames.
    pub fn header(cal: &Subject, frames: usize, fps: f64, units: BvhUnits) -> String {
        let text = render(cal, &[], fps, units);
        text.replacen("Frames: 0\n", &format!("Frames: {frames}\n"), 1)
    }

    /// Appends the motion line of one joined frame (segment poses) to `out`.
    pub fn line(&mut self, joined: &[Pose], out: &mut Vec<u8>) {
        for ((g, p), r) in self.global.iter_mut().zip(joined).zip(&self.rest) {
            *g = (p.r * *r).normalize();
        }
        let root = joined[0].apply(self.root_point) * self.k;
        push_fixed6(out, root.x);
        for v in [root.y, root.z] {
            out.push(b' ');
            push_fixed6(out, v);
        }
        let prev = self.prev.get_or_insert_with(Vec::new);
        let first = prev.is_empty();
        prev.resize(self.order.len(), [0.0; 3]);
        for (e, &s) in prev.iter_mut().zip(&self.order) {
            let local = match self.parents[s] {
                None => self.global[s],
                Some(p) => self.global[p].conjugate() * self.global[s],
            };
            let a = euler_zxy(local.normalize());
            *e = if first { a } else { near_of(a, Some(*e)) };
            for &v in e.iter() {
                out.push(b' ');
                push_fixed6(out, v.to_degrees());
            }
        }
        out.push(b'\n');
    }
}

fn write_joint(
    cal: &Subject,
    s: usize,
    depth: usize,
    offsets: &[Vec3],
    ends: &[Option<Vec3>],
    k: f64,
    out: &mut String,
) {
    let ind = "\t".repeat(depth);
    let seg = &cal.template.segments[s];
    let o = offsets[s] * k;
    if seg.parent.is_none() {
        let _ = writeln!(out, "ROOT {}\n{{", seg.joint);
        let _ = writeln!(out, "\tOFFSET 0.000000 0.000000 0.000000");
        let _ = writeln!(out, "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation");
    } else {
        let _ = writeln!(out, "{ind}JOINT {}\n{ind}{{", seg.joint);
        let _ = writeln!(out, "{ind}\tOFFSET {:.6} {:.6} {:.6}", o.x, o.y, o.z);
        let _ = writeln!(out, "{ind}\tCHANNELS 3 Zrotation Xrotation Yrotation");
    }
    for &c in &seg.children {
        write_joint(cal, c, depth + 1, offsets, ends, k, out);
    }
    if let Some(e) = ends[s] {
        let e = e * k;
        let _ =
            writeln!(out, "{ind}\tEnd Site\n{ind}\t{{\n{ind}\t\tOFFSET {:.6} {:.6} {:.6}\n{ind}\t}}", e.x, e.y, e.z);
    }
    let _ = writeln!(out, "{ind}}}");
}

/// Writes `motion.bvh` atomically, streaming.
pub fn write(cal: &Subject, joined: &[Pose], fps: f64, units: BvhUnits, path: &Path) -> Result<()> {
    crate::io::fs::write_atomic_with(path, |w| stream(cal, joined, fps, units, w))
}

/// `DIR/motion.bvh`.
pub struct Bvh;

impl crate::export::Exporter for Bvh {
    fn name(&self) -> &'static str {
        "bvh"
    }
    fn description(&self) -> &'static str {
        "motion.bvh: the calibrated skeleton in a T-pose and its joint angles per frame"
    }
    fn default_on(&self) -> bool {
        true
    }
    fn files(&self, _: &crate::export::ExportOptions) -> Vec<&'static str> {
        vec!["motion.bvh"]
    }
    fn write(&self, ctx: &crate::export::Context, dir: &Path) -> Result<()> {
        let sol = ctx.sol;
        write(&sol.subject, &sol.joined, sol.fps, ctx.options.bvh_units, &dir.join("motion.bvh"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::quat_from_rotvec;

    /// The near path of `near_of` gives what the general one gives.
    #[test]
    fn euler_continuity_near_path_is_the_general_path() {
        let general = |a: [f64; 3], p: [f64; 3]| {
            let pi = std::f64::consts::PI;
            let b = [a[0] + pi, pi - a[1], a[2] + pi];
            let unwrap = |v: [f64; 3]| v.map_with(&p, |x, px| x - (2.0 * pi) * ((x - px) / (2.0 * pi)).round());
            let (ua, ub) = (unwrap(a), unwrap(b));
            let dist = |v: &[f64; 3]| (0..3).map(|i| (v[i] - p[i]).powi(2)).sum::<f64>();
            if dist(&ub) < dist(&ua) {
                ub
            } else {
                ua
            }
        };
        let mut rng = crate::maths::rng::Rng::new(11);
        for k in 0..200_000 {
            let p = [rng.range(-20.0, 20.0), rng.range(-1.6, 1.6), rng.range(-20.0, 20.0)];
            let spread = [0.01, 0.4, 0.6, 3.0, 7.0][k % 5];
            let mut a = [0.0; 3];
            for i in 0..3 {
                a[i] = p[i] + rng.range(-spread, spread);
            }
            if k % 7 == 0 {
                a[k % 3] = if k % 2 == 0 { 0.0 } else { -0.0 };
            }
            let (got, want) = (near_of(a, Some(p)), general(a, p));
            assert!(
                got.iter().zip(&want).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{a:?} after {p:?}: {got:?} vs {want:?}"
            );
        }
    }

    #[test]
    fn rounding_near_zero_is_the_standard_rounding() {
        let mut xs = vec![0.0, -0.0, 0.49999999999999994, -0.49999999999999994, 0.5, -0.5, 1.5, -2.5, 1e300, f64::NAN];
        xs.extend((0..2001).map(|k| (k as f64 - 1000.0) * 0.00137));
        for x in xs {
            assert_eq!(round_near_zero(x).to_bits(), x.round().to_bits(), "{x}");
        }
    }

    #[test]
    fn fixed_formatting_matches_six_decimals() {
        for x in [0.0, 1.5, -2.25, 123.4567891, -0.0000004, 1e-7, 179.9999996, -89.1234565, 1234567.0] {
            let mut v = Vec::new();
            push_fixed6(&mut v, x);
            let s = String::from_utf8(v).unwrap();
            let want = format!("{x:.6}");
            let want = if want == "-0.000000" { "0.000000".to_string() } else { want };
            assert_eq!(s.parse::<f64>().unwrap(), want.parse::<f64>().unwrap(), "{x}: {s} vs {want}");
            assert_eq!(s.len(), want.len(), "{x}: {s} vs {want}");
        }
    }

    /// Six decimals by `f64::round` and `format!` of the parts: the plain
    /// way [`push_fixed6`] must agree with.
    fn fixed6_plain(x: f64) -> String {
        let v = (x * 1e6).round();
        if !v.is_finite() || v.abs() >= 4.0e15 {
            let s = format!("{x:.6}");
            return if s == "-0.000000" { "0.000000".into() } else { s };
        }
        let v = v as i64;
        let u = v.unsigned_abs();
        format!("{}{}.{:06}", if v < 0 { "-" } else { "" }, u / 1_000_000, u % 1_000_000)
    }

    #[test]
    fn fixed_formatting_is_the_plain_rounding_for_every_magnitude() {
        let mut rng = crate::maths::rng::Rng::new(7);
        let mut xs =
            vec![0.5e-6, -0.5e-6, 1.5e-6, 2.5e-6, 0.4999999e-6, 9.9999995, 99.9999995, 999.9999995, -999.9999995];
        xs.extend([1e9, -1e9, 3.9e9, 4.1e9, 1e12, 1e300, -1e300, f64::INFINITY, f64::NAN, -0.0, 0.0]);
        for _ in 0..200_000 {
            // magnitudes from 1e-8 to 1e10, both signs; half of them on a
            // grid of 1e-7 (ties of the rounding among them)
            let m = 10f64.powf(rng.uniform() * 18.0 - 8.0);
            let x = if rng.uniform() < 0.5 { m } else { -m };
            xs.push(if rng.uniform() < 0.5 { (x * 1e7).round() / 1e7 } else { x });
        }
        for x in xs {
            let mut v = Vec::new();
            push_fixed6(&mut v, x);
            assert_eq!(String::from_utf8(v).unwrap(), fixed6_plain(x), "{x:e}");
        }
    }

    #[test]
    fn zxy_round_trip_and_continuity() {
        for v in [Vec3::new(0.3, -0.2, 1.1), Vec3::new(-2.5, 0.4, 0.1), Vec3::new(0.0, 1.5, 0.0)] {
            let q = quat_from_rotvec(v);
            let e = euler_zxy(q);
            assert!(from_euler_zxy(e).dot(q).abs() > 1.0 - 1e-12, "{v:?}");
        }
        // crossing ±180° about z stays continuous
        let mut prev = None;
        let mut last = 0.0;
        for k in 0..200 {
            let z = 3.0 + k as f64 * 0.01;
            let e = euler_zxy_near(Quat::from_rotation_z(z), prev);
            if prev.is_some() {
                assert!((e[0] - last).abs() < 0.02, "jump at {k}: {} -> {}", last, e[0]);
            }
            last = e[0];
            prev = Some(e);
        }
        assert!((last - 4.99).abs() < 1e-9);
    }
}
