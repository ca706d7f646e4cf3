//! Criterion benches of the seed's session size (24 707 frames, 17
//! sensors): step 1's normal equations, the relaxation, reading the take CSV
//! and writing the BVH. `cargo bench -p bodycal-core`; `bodycal-rs bench`
//! prints the whole pipeline in one table beside numpy.

use bodycal_core::analysis::simulate::{read_motions, simulate, NoiseLevel, SimulateOptions};
use bodycal_core::calibrate::calibrate;
use bodycal_core::calibrate::lstsq::{self, FrameSelection, Spectrum};
use bodycal_core::io::bvh::BvhMotion;
use bodycal_core::io::ReadOptions;
use bodycal_core::relax::{Model, RelaxOptions, Solver};
use bodycal_core::solve as pipeline;
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use std::path::PathBuf;

const FRAMES: usize = 24_707;

fn take() -> Take {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/cmu");
    let clip = read_motions(&["131_01", "131_02", "131_03"].map(|c| dir.join(format!("{c}.bvh")))).unwrap();
    let n = FRAMES.div_ceil(clip.frames);
    let motion = BvhMotion::concat(vec![clip; n]).unwrap();
    let (take, _) =
        simulate(&motion, &SimulateOptions { noise: NoiseLevel::Realistic, seed: 1, ..Default::default() }).unwrap();
    take.slice(0, FRAMES)
}

fn benches(c: &mut Criterion) {
    let take = take();
    let template = Template::default_template();
    let cal = calibrate(&take, &template, &Default::default()).unwrap();
    let (pairs, _) = cal.subject.sensor_pairs();

    let mut g = c.benchmark_group("step1");
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.sample_size(30);
    g.bench_function("normal_equations_eqs_1_6_all_joints", |b| {
        b.iter(|| {
            let ne = lstsq::accumulate(&take, &pairs, &FrameSelection::default());
            ne.iter().map(|e| Spectrum::of(e).solve(&e.rhs(), 0)[0]).sum::<f64>()
        })
    });
    g.sample_size(10);
    g.bench_function("calibrate_complete", |b| b.iter(|| calibrate(&take, &template, &Default::default()).unwrap()));
    g.finish();

    let prepared = pipeline::fill::fill_missing(&cal.prepare(&take).unwrap(), &cal.subject).0;
    let mut g = c.benchmark_group("relaxation");
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.sample_size(10);
    let newton = Model::new(&cal.subject, &RelaxOptions::default());
    g.bench_function("gauss_newton_warm_all_frames", |b| b.iter(|| newton.relax_take(&prepared, &|_| {})));
    let short = prepared.slice(0, 500);
    g.throughput(Throughput::Elements(500));
    let seed = Model::new(&cal.subject, &RelaxOptions { solver: Solver::Seed, ..Default::default() });
    g.bench_function("seed_integrator_warm_500_frames", |b| b.iter(|| seed.relax_take(&short, &|_| {})));
    g.finish();

    let dir = std::env::temp_dir().join(format!("bodycal-criterion-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("take.csv");
    bodycal_core::io::csv::write_csv(&take, &csv).unwrap();
    let bytes = std::fs::read(&csv).unwrap();
    let mut g = c.benchmark_group("io");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    g.sample_size(10);
    g.bench_function("read_take_csv", |b| {
        b.iter(|| bodycal_core::io::csv::parse_csv(&bytes, "take.csv", &ReadOptions::default()).unwrap())
    });
    let sol = pipeline::solve(&take, &template, &Default::default(), &pipeline::NoProgress).unwrap();
    g.throughput(Throughput::Elements(FRAMES as u64));
    g.bench_function("render_bvh", |b| {
        b.iter(|| bodycal_core::export::bvh::render(&sol.subject, &sol.joined, sol.fps, Default::default()).len())
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group!(core, benches);
criterion_main!(core);
