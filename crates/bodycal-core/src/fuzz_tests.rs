//! A seeded mutation fuzzer over every reader: take CSV, take NPZ, C3D, BVH,
//! template TOML, column map with its tracker CSV, subject JSON and a user's
//! glTF character. Each case mutates a real file (bit flips, bytes swapped
//! for ones that parsers care about, numbers that are not numbers, spans
//! deleted, repeated or cut off) and reads it; the reader must return a
//! take or an error naming the file, never panic.
//!
//! `cargo test` runs `BODYCAL_FUZZ_CASES` cases per reader (default 150, a
//! few seconds); a longer run:
//!
//!     BODYCAL_FUZZ_CASES=20000 BODYCAL_FUZZ_SEED=7 cargo test --release -p bodycal-core --lib fuzz -- --nocapture

use crate::analysis::simulate::{simulate, SimulateOptions};
use crate::io::bvh::BvhMotion;
use crate::maths::rng::Rng;
use crate::subject::template::Template;
use crate::ReadOptions;
use std::path::{Path, PathBuf};

const TOKENS: &[&[u8]] = &[
    b"nan",
    b"NaN",
    b"inf",
    b"-inf",
    b"1e308",
    b"-1e308",
    b"1e-320",
    b"0",
    b"-0",
    b"99999999999999999999",
    b"\n",
    b"\r\n",
    b",",
    b",,,",
    b"\"",
    b"=",
    b"[",
    b"]",
    b"{",
    b"}",
    b"#",
    b"\0",
    b" ",
    b"-",
    b".",
    b"e",
];

const BYTES: &[u8] = b"0123456789,.-+eE\n\r \t\"=[]{}#\0\xff\x7f";

fn cases() -> usize {
    std::env::var("BODYCAL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(150)
}

fn seed() -> u64 {
    std::env::var("BODYCAL_FUZZ_SEED").ok().and_then(|v| v.parse().ok()).unwrap_or(1)
}

fn below(rng: &mut Rng, n: usize) -> usize {
    (rng.next_u64() % n.max(1) as u64) as usize
}

/// One to four mutations of `seed`.
fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + below(rng, 4) {
        let n = b.len();
        if n == 0 {
            b.extend_from_slice(TOKENS[below(rng, TOKENS.len())]);
            continue;
        }
        let at = below(rng, n);
        match below(rng, 7) {
            0 => b[at] ^= 1 << below(rng, 8),
            1 => b[at] = BYTES[below(rng, BYTES.len())],
            2 => {
                let t = TOKENS[below(rng, TOKENS.len())];
                let end = (at + 1 + below(rng, 8)).min(n);
                b.splice(at..end, t.iter().copied());
            }
            3 => {
                let end = (at + 1 + below(rng, 64)).min(n);
                b.drain(at..end);
            }
            4 => {
                let end = (at + 1 + below(rng, 256)).min(n);
                let span = b[at..end].to_vec();
                b.splice(at..at, span);
            }
            5 => b.truncate(at),
            _ => {
                // a number made huge or not a number
                let t: &[u8] = [&b"1e999"[..], b"-nan", b"12345678901234567890e300"][below(rng, 3)];
                b.splice(at..at, t.iter().copied());
            }
        }
    }
    b
}

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(rel)
}

/// Runs `cases()` mutations of `seed` through `read` (`Ok` or an error whose
/// message names `origin`); returns the cases read without an error. Every
/// panic fails the test with the seed and case that give it.
fn fuzz(name: &str, seed_bytes: &[u8], origin: &str, read: impl Fn(&[u8]) -> crate::Result<()>) -> usize {
    let mut rng = Rng::new(seed() ^ name.bytes().fold(0u64, |h, c| h.wrapping_mul(31).wrapping_add(c as u64)));
    assert!(read(seed_bytes).is_ok(), "{name}: the unmutated seed must read");
    let mut accepted = 0;
    let mut panics = Vec::new();
    let n = cases();
    for case in 0..n {
        let bytes = mutate(&mut rng, seed_bytes);
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&bytes))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(e)) => {
                let msg = e.to_string();
                assert!(msg.contains(origin), "{name} case {case}: the error does not name {origin}: {msg}");
            }
            Err(_) => panics.push(case),
        }
    }
    assert!(panics.is_empty(), "{name}: cases {panics:?} of seed {} panicked", seed());
    eprintln!("fuzz {name}: {n} cases, {accepted} read, {} refused, 0 panics", n - accepted);
    accepted
}

fn small_take() -> crate::Take {
    let motion = BvhMotion::read(&data("cmu/131_01.bvh")).unwrap();
    let (take, _) = simulate(&motion, &SimulateOptions { seed: 3, ..Default::default() }).unwrap();
    take.slice(0, 40)
}

/// Writes `bytes` under `name` in a fresh folder and reads it with `read`.
fn through_file(dir: &Path, name: &str, bytes: &[u8], read: impl Fn(&Path) -> crate::Result<()>) -> crate::Result<()> {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    read(&path)
}

#[test]
fn fuzz_take_csv_and_npz() {
    let dir = tempfile::tempdir().unwrap();
    let take = small_take();
    for ext in ["csv", "npz"] {
        let seed_path = dir.path().join(format!("seed.{ext}"));
        crate::io::write_take(&take, &seed_path).unwrap();
        let seed_bytes = std::fs::read(&seed_path).unwrap();
        let name = format!("case.{ext}");
        fuzz(&format!("take {ext}"), &seed_bytes, &name, |b| {
            through_file(dir.path(), &name, b, |p| crate::io::read_take(p, &ReadOptions::default()).map(|_| ()))
        });
    }
}

/// The entries (name, npy bytes) of an NPZ.
fn npz_entries(path: &Path) -> Vec<(String, Vec<u8>)> {
    use std::io::Read;
    let mut zip = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..zip.len())
        .map(|i| {
            let mut e = zip.by_index(i).unwrap();
            let mut bytes = Vec::new();
            e.read_to_end(&mut bytes).unwrap();
            (e.name().to_string(), bytes)
        })
        .collect()
}

/// An NPZ of `entries` (stored, with correct checksums).
fn npz_of(entries: &[(String, Vec<u8>)]) -> Vec<u8> {
    use std::io::Write;
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), opts).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

/// The npy arrays inside an NPZ mutated, in a well-formed zip: what a
/// corrupted zip's checksums would refuse first reaches the npy reader.
#[test]
fn fuzz_npy_entries() {
    let dir = tempfile::tempdir().unwrap();
    let seed_path = dir.path().join("seed.npz");
    crate::io::write_take(&small_take(), &seed_path).unwrap();
    let entries = npz_entries(&seed_path);
    let mut rng = Rng::new(seed() ^ 0x006e_7079);
    let mut refused = 0;
    let n = cases();
    for case in 0..n {
        let mut e = entries.clone();
        let k = below(&mut rng, e.len());
        // the header and the first values are where a reader decides
        let head = e[k].1.len().min(400);
        let mutated = mutate(&mut rng, &e[k].1[..head]);
        e[k].1.splice(..head, mutated);
        let path = dir.path().join("case.npz");
        std::fs::write(&path, npz_of(&e)).unwrap();
        let read = std::panic::catch_unwind(|| crate::io::read_take(&path, &ReadOptions::default()));
        match read {
            Ok(Ok(_)) => {}
            Ok(Err(err)) => {
                refused += 1;
                assert!(err.to_string().contains("case.npz"), "case {case}: {err}");
            }
            Err(_) => panic!("npy entry {} case {case} of seed {} panicked", e[k].0, seed()),
        }
    }
    eprintln!("fuzz npy entries: {n} cases, {} read, {refused} refused, 0 panics", n - refused);
}

#[test]
fn fuzz_c3d() {
    let bytes = std::fs::read(data("c3d/kineticstoolkit/kinematics_racing_probing_acromion_R.c3d")).unwrap();
    let opts = crate::io::c3d::C3dOptions::from(&ReadOptions::default());
    fuzz("c3d", &bytes, "probe.c3d", |b| crate::io::c3d::parse_c3d(b, "probe.c3d", &opts).map(|_| ()));
}

#[test]
fn fuzz_bvh() {
    let text = std::fs::read_to_string(data("cmu/131_01.bvh")).unwrap();
    // the hierarchy and 60 frames
    let cut =
        text.match_indices('\n').nth(text.lines().position(|l| l.starts_with("Frame Time")).unwrap() + 60).unwrap().0;
    let seed = text[..cut].replace(
        &format!("Frames: {}", text.split("Frames:").nth(1).unwrap().split_whitespace().next().unwrap()),
        "Frames: 60",
    );
    fuzz("bvh", seed.as_bytes(), "clip.bvh", |b| {
        let text = String::from_utf8_lossy(b);
        BvhMotion::parse(&text, "clip.bvh").map(|_| ())
    });
}

#[test]
fn fuzz_templates_and_column_maps() {
    let arm = std::fs::read(data("templates/racing_arm.toml")).unwrap();
    for (name, seed) in
        [("default template", crate::subject::template::DEFAULT_TOML.as_bytes()), ("arm template", &arm[..])]
    {
        fuzz(name, seed, "t.toml", |b| Template::from_toml_str(&String::from_utf8_lossy(b), "t.toml").map(|_| ()));
    }
    let (_, preset) = crate::io::tracker::PRESETS[0];
    let map = crate::io::tracker::ColumnMap::from_toml_str(preset, "preset").unwrap();
    fuzz("column map", preset.as_bytes(), "map.toml", |b| {
        crate::io::tracker::ColumnMap::from_toml_str(&String::from_utf8_lossy(b), "map.toml").map(|_| ())
    });
    let log = std::fs::read_to_string(data("tracker6dof/vr-trackers/000_tracker_data_record.csv")).unwrap();
    let head: String = log.lines().take(80).map(|l| format!("{l}\n")).collect();
    fuzz("tracker csv", head.as_bytes(), "log.csv", |b| {
        let opts = ReadOptions::default();
        crate::io::tracker::parse_tracker(&String::from_utf8_lossy(b), "log.csv", &map, &opts).map(|_| ())
    });
}

#[test]
fn fuzz_subject_json() {
    let take = small_take();
    let cal = crate::calibrate(&take, &Template::default_template(), &Default::default()).unwrap();
    let seed = serde_json::to_string_pretty(&crate::export::calibration_json::subject_json(&cal)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let solved = std::sync::atomic::AtomicUsize::new(0);
    fuzz("subject json", seed.as_bytes(), "s.json", |b| {
        through_file(dir.path(), "s.json", b, |p| {
            let (subject, report) = crate::subject::file::read(p)?;
            // a subject the reader takes solves to files, or is refused as
            // bad input: never numbers that are not numbers (an internal
            // error of the last check before writing)
            let opts = crate::SolveOptions::default();
            let sol = match crate::solve_with_subject(&take, subject, report, &opts, &crate::solve::NoProgress) {
                Ok(sol) => sol,
                Err(e) => {
                    assert!(e.kind() != crate::ErrorKind::Internal, "a subject the reader took: {e}");
                    return Ok(());
                }
            };
            let written = crate::write_outputs(&sol, &crate::ExportOptions::default(), out.path());
            if let Err(e) = &written {
                assert!(e.kind() != crate::ErrorKind::Internal, "a subject the reader took: {e}");
            }
            solved.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        })
    });
    eprintln!("fuzz subject json: {} accepted subjects solved", solved.into_inner());
}

#[test]
fn fuzz_user_character() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(data("gltf/RiggedFigure.glb")).unwrap();
    let t = Template::default_template();
    fuzz("character glb", &bytes, "user.glb", |b| {
        through_file(dir.path(), "user.glb", b, |p| crate::export::character::rig_map::load(p, None, &t).map(|_| ()))
    });
}
