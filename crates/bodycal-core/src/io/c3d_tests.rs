//! Unit tests of the C3D reader on files written here byte by byte (all three
//! processor types, integer and float storage, long files, many labels), and
//! a fuzz-ish test: truncations and byte flips must give errors, not panics.

use super::*;

#[derive(Clone, Copy)]
pub(super) struct Spec {
    proc: Proc,
    float: bool,
    scale: f64,
}

fn u16b(p: Proc, v: u16) -> [u8; 2] {
    if p == Proc::Mips {
        v.to_be_bytes()
    } else {
        v.to_le_bytes()
    }
}

fn f32b(p: Proc, v: f64) -> [u8; 4] {
    match p {
        Proc::Intel => (v as f32).to_le_bytes(),
        Proc::Mips => (v as f32).to_be_bytes(),
        Proc::Dec => {
            let l = ((v * 4.0) as f32).to_le_bytes();
            [l[2], l[3], l[0], l[1]]
        }
    }
}

pub(super) enum Val {
    Chars(usize, Vec<String>),
    Int(Vec<i16>),
    Float(Vec<f64>),
}

/// A C3D file: `points[frame][marker]` (None = invalid, residual word -1).
pub(super) fn build(
    s: Spec,
    labels: &[String],
    points: &[Vec<Option<[f64; 3]>>],
    extra: &[(&str, &str, Val)],
) -> Vec<u8> {
    build_with(s, labels, points, extra, None)
}

fn build_with(
    s: Spec,
    labels: &[String],
    points: &[Vec<Option<[f64; 3]>>],
    extra: &[(&str, &str, Val)],
    header_last: Option<u16>,
) -> Vec<u8> {
    let p = s.proc;
    let frames = points.len();
    let n = labels.len();
    // parameters
    let mut items: Vec<Vec<u8>> = Vec::new();
    let groups = ["POINT", "TRIAL"];
    for (gi, g) in groups.iter().enumerate() {
        let mut it = vec![g.len() as u8, (-(gi as i8 + 1)) as u8];
        it.extend(g.as_bytes());
        it.extend([0, 0, 0]); // offset placeholder, description length
        items.push(it);
    }
    let mut param = |g: &str, name: &str, v: &Val| {
        let gid = groups.iter().position(|x| *x == g).unwrap() as u8 + 1;
        let mut it = vec![name.len() as u8, gid];
        it.extend(name.as_bytes());
        it.extend([0, 0]);
        match v {
            Val::Chars(len, strs) => {
                it.push(0xff);
                if strs.len() == 1 {
                    it.extend([1, *len as u8]);
                } else {
                    it.extend([2, *len as u8, strs.len() as u8]);
                }
                for st in strs {
                    let mut b = st.as_bytes().to_vec();
                    b.resize(*len, b' ');
                    it.extend(b);
                }
            }
            Val::Int(xs) => {
                it.extend([2, 1, xs.len() as u8]);
                for x in xs {
                    it.extend(u16b(p, *x as u16));
                }
            }
            Val::Float(xs) => {
                it.extend([4, 1, xs.len() as u8]);
                for x in xs {
                    it.extend(f32b(p, *x));
                }
            }
        }
        it.push(0);
        items.push(it);
    };
    param("POINT", "USED", &Val::Int(vec![n as i16]));
    param("POINT", "SCALE", &Val::Float(vec![s.scale]));
    param("POINT", "RATE", &Val::Float(vec![100.0]));
    for (k, chunk) in labels.chunks(255).enumerate() {
        let name = if k == 0 { "LABELS".to_string() } else { format!("LABELS{}", k + 1) };
        param("POINT", &name, &Val::Chars(20, chunk.to_vec()));
    }
    for (g, name, v) in extra {
        param(g, name, v);
    }
    let mut sect = vec![
        1,
        0x50,
        0,
        83 + match p {
            Proc::Intel => 1,
            Proc::Dec => 2,
            Proc::Mips => 3,
        },
    ];
    let last = items.len() - 1;
    for (i, mut it) in items.into_iter().enumerate() {
        let nlen = it[0] as usize;
        let next = if i == last { 0 } else { (it.len() - 2 - nlen) as u16 };
        it[2 + nlen..4 + nlen].copy_from_slice(&u16b(p, next));
        sect.extend(it);
    }
    let pblocks = sect.len().div_ceil(512);
    sect[2] = pblocks as u8;
    sect.resize(pblocks * 512, 0);
    // header
    let mut h = vec![0u8; 512];
    h[0] = 2;
    h[1] = 0x50;
    let put = |h: &mut Vec<u8>, word: usize, b: &[u8]| h[2 * (word - 1)..2 * (word - 1) + b.len()].copy_from_slice(b);
    put(&mut h, 2, &u16b(p, n as u16));
    put(&mut h, 4, &u16b(p, 1));
    put(&mut h, 5, &u16b(p, header_last.unwrap_or(frames as u16)));
    put(&mut h, 7, &f32b(p, s.scale));
    put(&mut h, 9, &u16b(p, 2 + pblocks as u16));
    put(&mut h, 11, &f32b(p, 100.0));
    let mut out = h;
    out.extend(sect);
    for fr in points {
        for pt in fr {
            let (xyz, w) = match pt {
                Some(v) => (*v, 0x0302_i32), // cameras 3, residual 2
                None => ([0.0; 3], -1),
            };
            if s.float {
                for c in xyz {
                    out.extend(f32b(p, c));
                }
                out.extend(f32b(p, w as f64));
            } else {
                for c in xyz {
                    out.extend(u16b(p, (c / s.scale).round() as i16 as u16));
                }
                out.extend(u16b(p, w as i16 as u16));
            }
        }
    }
    out
}

fn labels(n: usize) -> Vec<String> {
    (0..n).map(|i| format!("M{}", i + 1)).collect()
}

fn mm_units() -> Vec<(&'static str, &'static str, Val)> {
    vec![("POINT", "UNITS", Val::Chars(2, vec!["mm".into()]))]
}

fn sample_points() -> Vec<Vec<Option<[f64; 3]>>> {
    vec![
        vec![Some([100.0, -200.0, 300.0]), None, Some([1.5, 2.5, -3.5])],
        vec![Some([110.0, -190.0, 310.0]), Some([0.0, 0.0, 0.0]), Some([-7.0, 8.0, 9.0])],
    ]
}

#[test]
fn vax_f_known_values() {
    // VAX F-floats: 1.0 is 0x4080 0x0000, -2.5 is 0xC120 0x0000 (words, little endian)
    assert_eq!(vax_f([0x80, 0x40, 0, 0]), 1.0);
    assert_eq!(vax_f([0x20, 0xc1, 0, 0]), -2.5);
    assert_eq!(vax_f([0, 0, 0, 0]), 0.0);
    // exponent 255 is a valid VAX number (1.7e38), not an IEEE infinity
    assert!(vax_f([0xff, 0x7f, 0xff, 0xff]).is_finite());
}

#[test]
fn every_processor_and_storage_reads_the_same() {
    for proc in [Proc::Intel, Proc::Dec, Proc::Mips] {
        for (float, scale) in [(true, -0.1), (false, 0.5)] {
            let b = build(Spec { proc, float, scale }, &labels(3), &sample_points(), &mm_units());
            let r = parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap();
            let what = format!("{proc:?} float={float}");
            assert_eq!(r.labels, ["M1", "M2", "M3"], "{what}");
            assert_eq!((r.frames, r.rate, r.units_scale_to_m), (2, 100.0, 0.001), "{what}");
            assert!((r.point(0, 0) - Vec3::new(0.1, -0.2, 0.3)).length() < 1e-6, "{what} {:?}", r.point(0, 0));
            assert!((r.point(1, 2) - Vec3::new(-0.007, 0.008, 0.009)).length() < 1e-6, "{what}");
            // residual -1 and all-zero coordinates are missing
            assert!(r.point(0, 1).is_nan() && r.point(1, 1).is_nan(), "{what}");
            assert_eq!(r.residuals[1], -1.0);
            // residual byte 2 times |POINT:SCALE|, in metres
            assert!((r.residuals[0] as f64 - 2.0 * scale.abs() * 0.001).abs() < 1e-9, "{what}");
        }
    }
}

#[test]
fn more_than_255_labels_continue_in_labels2() {
    let n = 300;
    let pts = vec![(0..n).map(|i| Some([i as f64 + 1.0, 0.0, 0.0])).collect::<Vec<_>>()];
    let b = build(Spec { proc: Proc::Intel, float: true, scale: -1.0 }, &labels(n), &pts, &mm_units());
    let r = parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap();
    assert_eq!(r.labels.len(), 300);
    assert_eq!(r.labels[254], "M255");
    assert_eq!(r.labels[299], "M300");
    assert!((r.point(0, 299).x - 0.3).abs() < 1e-9);
}

#[test]
fn more_than_65535_frames() {
    let frames = 70_000;
    let pts: Vec<_> = (0..frames).map(|f| vec![Some([(f % 1000) as f64 + 1.0, 2.0, 3.0])]).collect();
    let s = Spec { proc: Proc::Intel, float: false, scale: 1.0 };
    // POINT:FRAMES as a float; the 16-bit header saturates
    let mut extra = mm_units();
    extra.push(("POINT", "FRAMES", Val::Float(vec![frames as f64])));
    let b = build_with(s, &labels(1), &pts, &extra, Some(65535));
    let r = parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap();
    assert_eq!(r.frames, frames);
    assert!((r.point(69_999, 0).x - 1.0).abs() < 1e-12); // 69 999 % 1000 + 1 = 1000 mm
                                                         // TRIAL:ACTUAL_START_FIELD / ACTUAL_END_FIELD (low word, high word)
    let mut extra = mm_units();
    extra.push(("POINT", "FRAMES", Val::Int(vec![-1]))); // 65535 as unsigned
    extra.push(("TRIAL", "ACTUAL_START_FIELD", Val::Int(vec![1, 0])));
    extra.push(("TRIAL", "ACTUAL_END_FIELD", Val::Int(vec![(frames - 65536) as i16, 1])));
    let b = build_with(s, &labels(1), &pts, &extra, Some(65535));
    assert_eq!(parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap().frames, frames);
    // a cropped file keeps its trial's fields: below 65 535 they are not used
    let mut extra = mm_units();
    extra.push(("POINT", "FRAMES", Val::Int(vec![2])));
    extra.push(("TRIAL", "ACTUAL_START_FIELD", Val::Int(vec![1, 0])));
    extra.push(("TRIAL", "ACTUAL_END_FIELD", Val::Int(vec![500, 0])));
    let b = build(s, &labels(3), &sample_points(), &extra);
    assert_eq!(parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap().frames, 2);
}

#[test]
fn units_conflict_names_both() {
    let b = build(Spec { proc: Proc::Intel, float: true, scale: -1.0 }, &labels(3), &sample_points(), &mm_units());
    let opts = C3dOptions { units: Units::Cm, ..Default::default() };
    let e = parse_c3d(&b, "t.c3d", &opts).unwrap_err().to_string();
    assert_eq!(e, "t.c3d: ⟨units⟩ cm disagrees with the file's POINT:UNITS \"mm\"");
    let opts = C3dOptions { units: Units::Mm, ..Default::default() };
    assert!(parse_c3d(&b, "t.c3d", &opts).is_ok());
}

#[test]
fn prefixes_kept_or_stripped() {
    let l: Vec<String> = ["ArmL:Marker1", "ArmL:Marker2", "ForearmL:Marker1"].map(String::from).to_vec();
    let b = build(Spec { proc: Proc::Intel, float: true, scale: -1.0 }, &l, &sample_points(), &mm_units());
    let r = parse_c3d(&b, "t.c3d", &C3dOptions::default()).unwrap();
    assert_eq!(r.labels[0], "ArmL:Marker1");
    assert_eq!(r.marker_index("Marker2"), Some(1)); // unique after the prefix
    assert_eq!(r.marker_index("Marker1"), None); // ambiguous
    let opts = C3dOptions { prefix: Prefix::Strip, ..Default::default() };
    let e = parse_c3d(&b, "t.c3d", &opts).unwrap_err().to_string();
    assert!(e.contains("points 1 and 3 are both \"Marker1\""), "{e}");
}

/// `inf` in a marker said to be present is an error naming frame and
/// marker, as `inf` is in every input (a missing marker has residual -1).
#[test]
fn an_infinite_coordinate_is_an_error() {
    let mut points = sample_points();
    points[1][2] = Some([f64::INFINITY, 8.0, 9.0]);
    let b = build(Spec { proc: Proc::Intel, float: true, scale: -1.0 }, &labels(3), &points, &mm_units());
    let e = parse_c3d(&b, "take.c3d", &C3dOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("take.c3d: frame 1, marker M3: an infinite coordinate"), "{e}");
}

#[test]
fn truncated_data_is_an_error_with_sizes() {
    let b = build(Spec { proc: Proc::Intel, float: true, scale: -1.0 }, &labels(3), &sample_points(), &mm_units());
    let e = parse_c3d(&b[..b.len() - 10], "take.c3d", &C3dOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("take.c3d: truncated: the data section needs 96 bytes, the file has 86"), "{e}");
    let e = parse_c3d(&b[..100], "take.c3d", &C3dOptions::default()).unwrap_err().to_string();
    assert_eq!(e, "take.c3d: truncated: the header needs 512 bytes, the file has 100");
}

#[test]
fn no_panic_on_truncations_and_byte_flips() {
    for s in [Spec { proc: Proc::Intel, float: true, scale: -1.0 }, Spec { proc: Proc::Dec, float: false, scale: 0.1 }]
    {
        let b = build(s, &labels(3), &sample_points(), &mm_units());
        for n in 0..b.len() {
            let _ = parse_c3d(&b[..n], "t.c3d", &C3dOptions::default());
        }
        // xorshift; flips concentrated on the header and parameters
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..20_000 {
            let mut c = b.clone();
            for _ in 0..1 + next() % 6 {
                let i = (next() as usize) % c.len();
                c[i] ^= 1 << (next() % 8);
                if next() % 4 == 0 {
                    c[i] = next() as u8;
                }
            }
            let _ = parse_c3d(&c, "t.c3d", &C3dOptions::default());
        }
    }
}
