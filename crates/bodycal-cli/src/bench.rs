//! `bodycal-rs bench`: the seed's session size (24 707 frames, 17 sensors)
//! timed stage by stage, beside a plain numpy step 1, in one table.

use crate::demo;
use anyhow::Context;
use bodycal_core::analysis::simulate::{simulate, NoiseLevel, SimulateOptions, CMU_UNIT};
use bodycal_core::calibrate::calibrate;
use bodycal_core::calibrate::lstsq::{self, FrameSelection, Spectrum};
use bodycal_core::io::bvh::BvhMotion;
use bodycal_core::io::{read_take, ReadOptions};
use bodycal_core::maths::Pose;
use bodycal_core::relax::{Model, RelaxOptions, Solver};
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

pub struct Bench {
    pub frames: usize,
    pub dir: PathBuf,
    pub python: Option<PathBuf>,
    pub sample: usize,
    pub repeats: usize,
}

fn best<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..n.max(1) {
        let t0 = Instant::now();
        let r = f();
        best = best.min(t0.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("ran at least once"))
}

/// [`best`] of `f` on one thread and on `n`, the runs alternating (so that
/// a drift of the machine's speed during the bench hits both alike).
fn best_1_n<T: Send>(repeats: usize, n: usize, f: impl Fn() -> T + Sync) -> ((f64, T), (f64, T)) {
    let (one, many) = (pool(1), pool(n));
    let (mut b1, mut bn) = ((f64::INFINITY, None), (f64::INFINITY, None));
    for _ in 0..repeats.max(1) {
        for (p, b) in [(&one, &mut b1), (&many, &mut bn)] {
            let (t, r) = p.install(|| best(1, &f));
            if t < b.0 {
                *b = (t, Some(r));
            }
        }
    }
    let out = |(t, r): (f64, Option<T>)| (t, r.expect("ran at least once"));
    (out(b1), out(bn))
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new().num_threads(n).build().expect("thread pool")
}

/// The take: the bundled CMU clips repeated, new noise each time, sliced.
pub(crate) fn take(frames: usize) -> anyhow::Result<Take> {
    let clip = demo::motion()?;
    let n = frames.div_ceil(clip.frames).max(1);
    let motion = BvhMotion::concat(vec![clip; n])?;
    let (take, _) = simulate(
        &motion,
        &SimulateOptions { noise: NoiseLevel::Realistic, seed: 1, bvh_scale: CMU_UNIT, ..Default::default() },
    )?;
    Ok(take.slice(0, frames))
}

/// Step 1 of the seed alone: normal equations of eq. (6) for every sensored
/// joint and their eigen-solutions.
fn plain_step1(take: &Take, pairs: &[(usize, usize)]) -> usize {
    let ne = lstsq::accumulate(take, pairs, &FrameSelection::default());
    ne.iter().map(|e| Spectrum::of(e).solve(&e.rhs(), 0)).filter(|u| u[0].is_finite()).count()
}

/// Runs `bodycal-rs solve` to its end: (wall seconds, peak resident memory
/// in MB as the solve reports it from /proc/self/status; NaN where it does
/// not). `getrusage`/`wait4` would count the memory of this process too: a
/// spawned child shares it until `exec`.
fn run_measured(cmd: &mut Command) -> anyhow::Result<(f64, f64)> {
    let t0 = Instant::now();
    let out = cmd.stderr(std::process::Stdio::piped()).output().context("running bodycal-rs solve")?;
    let secs = t0.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&out.stderr);
    anyhow::ensure!(out.status.success(), "bodycal-rs solve failed: {err}");
    let mb = err
        .lines()
        .find_map(|l| l.strip_prefix("peak memory: "))
        .and_then(|v| v.trim_end_matches(" MB").parse().ok())
        .unwrap_or(f64::NAN);
    Ok((secs, mb))
}

fn push(rows: &mut Vec<(String, String, String)>, a: &str, t: String, r: String) {
    rows.push((a.to_string(), t, r));
}

/// Best times over runs of `benchmarks/numpy_step1.py` (seconds): its own
/// stage timings, and the wall time of the whole python process.
struct NumpyRuns {
    runs: usize,
    step1: f64,
    normal: f64,
    total: f64,
    process: f64,
}

impl Default for NumpyRuns {
    fn default() -> Self {
        NumpyRuns { runs: 0, step1: f64::INFINITY, normal: f64::INFINITY, total: f64::INFINITY, process: f64::INFINITY }
    }
}

impl NumpyRuns {
    /// One run; a run that fails (no numpy) is left out.
    fn run(&mut self, python: &Path, csv: &Path) {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benchmarks/numpy_step1.py");
        let t0 = Instant::now();
        let Ok(out) = Command::new(python).arg(&script).arg(csv).output() else { return };
        let wall = t0.elapsed().as_secs_f64();
        let Some(v) =
            out.status.success().then(|| serde_json::from_slice::<serde_json::Value>(&out.stdout).ok()).flatten()
        else {
            return;
        };
        let get = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
        self.runs += 1;
        self.step1 = self.step1.min(get("step1_s"));
        self.normal = self.normal.min(get("normal_equations_s"));
        self.total = self.total.min(get("total_s"));
        self.process = self.process.min(wall);
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}

pub fn run(b: &Bench) -> anyhow::Result<()> {
    std::fs::create_dir_all(&b.dir).with_context(|| format!("creating {}", b.dir.display()))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    println!("# bodycal bench: {} frames, 17 sensors (CMU 131 walks, realistic noise, seed 1)\n", b.frames);
    println!("machine: {}, {cores} cores\n", cpu_model());
    let take = take(b.frames)?;
    let csv = b.dir.join("take.csv");
    bodycal_core::io::csv::write_csv(&take, &csv)?;
    let mb = std::fs::metadata(&csv)?.len() as f64 / 1e6;
    // a sample: its position and its rotation's quaternion
    let sample = std::mem::size_of::<bodycal_core::maths::Vec3>() + std::mem::size_of::<bodycal_core::maths::Quat>();
    let in_memory_mb = (take.frames * take.n_sensors() * sample) as f64 / 1e6;
    let template = Template::default_template();
    let mut rows: Vec<(String, String, String)> = Vec::new();

    // reading
    let (t_read, read) = best(b.repeats, || read_take(&csv, &ReadOptions::default()));
    let read = read?;
    push(
        &mut rows,
        &format!("read the CSV ({mb:.1} MB)"),
        format!("{:.3} s", t_read),
        format!("{:.0} MB/s", mb / t_read),
    );

    // step 1 of the seed, 1 and 2 threads
    let calibration = calibrate(&read, &template, &Default::default())?;
    let cal = &calibration.subject;
    let (pairs, _) = cal.sensor_pairs();
    let ((t1_1, _), (t1_n, _)) = best_1_n(b.repeats * 3, cores, || plain_step1(&read, &pairs));
    push(
        &mut rows,
        &format!("step 1 of the seed: eqs. (1)-(6), {} joints", pairs.len()),
        format!("{:.1} ms ({cores} threads)", t1_n * 1e3),
        format!("{:.1} ms on 1 thread", t1_1 * 1e3),
    );
    // numpy beside it: run at the end, alternating with the end-to-end runs
    let numpy_rows_at = rows.len();
    let (t_cal, _) = pool(cores).install(|| best(b.repeats, || calibrate(&read, &template, &Default::default())));
    push(
        &mut rows,
        "bodycal's step 1 (robust fit, soft tissue, placement, rest pose)",
        format!("{:.3} s", t_cal),
        String::new(),
    );

    // relaxation over the whole take: Newton, 1 and n threads
    let prepared = solve::fill::fill_missing(&calibration.prepare(&read)?, cal).0;
    let model = Model::new(cal, &RelaxOptions::default());
    let ((tr_1, _), (tr_n, relaxed)) = best_1_n(b.repeats, cores, || model.relax_take(&prepared, &|_| {}));
    let fps = |t: f64| format!("{:.0} frames/s", b.frames as f64 / t);
    push(&mut rows, "relaxation, Gauss-Newton, warm start (1 thread)", format!("{:.3} s", tr_1), fps(tr_1));
    push(
        &mut rows,
        &format!("relaxation, Gauss-Newton, warm start ({cores} threads)"),
        format!("{:.3} s", tr_n),
        fps(tr_n),
    );
    push(
        &mut rows,
        "  speed-up of step 1 + relaxation, 2 threads vs 1",
        format!("{:.2}x", (t1_1 + tr_1) / (t1_n + tr_n)),
        String::new(),
    );
    // linear in the frames: a tenth of the take
    let tenth = prepared.slice(0, b.frames / 10);
    let (tr_10, _) = pool(cores).install(|| best(b.repeats, || model.relax_take(&tenth, &|_| {})));
    let (t1_10, _) = pool(cores).install(|| best(b.repeats * 3, || plain_step1(&read.slice(0, b.frames / 10), &pairs)));
    push(
        &mut rows,
        "  10x the frames costs (step 1 + relaxation)",
        format!("{:.1}x the time", (t1_n + tr_n) / (t1_10 + tr_10)),
        String::new(),
    );

    // the seed's settings on a sample of frames, against the converged minimum
    let ns = cal.segments.len();
    let sample: Vec<usize> = (0..b.sample).map(|k| 1 + k * (b.frames - 2) / b.sample.max(1)).collect();
    let reference =
        Model::new(cal, &RelaxOptions { solver: Solver::Seed, steps: 20_000, tolerance: 1e-10, ..Default::default() });
    let seed =
        Model::new(cal, &RelaxOptions { solver: Solver::Seed, steps: 1000, tolerance: 0.0, ..Default::default() });
    let seed_warm = Model::new(cal, &RelaxOptions { solver: Solver::Seed, ..Default::default() });
    let relax_one = |m: &Model, f: usize, warm: bool| -> (Vec<Pose>, f64, f64) {
        let mut sc = m.scratch();
        let mut fixed = vec![Pose::IDENTITY; ns];
        m.fixed_state(&prepared, f, &mut fixed);
        let mut state = fixed.clone();
        if warm {
            let mut prev = vec![Pose::IDENTITY; ns];
            m.fixed_state(&prepared, f - 1, &mut prev);
            let mut s = prev.clone();
            reference.relax_frame(&prev, &mut s, &mut sc);
            m.warm_start(&prev, &fixed, &mut s);
            state = s;
        }
        let t0 = Instant::now();
        let st = m.relax_frame(&fixed, &mut state, &mut sc);
        (state, st.energy, t0.elapsed().as_secs_f64())
    };
    let sensored: Vec<usize> = (0..ns).filter(|&s| cal.segments[s].sensor.is_some() && !cal.is_chain(s)).collect();
    let compare = |name: &str, m: &Model, warm: bool| -> (String, String, String) {
        let (mut de, mut dx, mut t, mut e_sum, mut g_sum) = (0.0f64, 0.0f64, 0.0, 0.0, 0.0);
        for &f in &sample {
            let (r, er, _) = relax_one(&reference, f, false);
            let (s, es, ts) = relax_one(m, f, warm);
            de = de.max((es - er).abs() / er.max(1e-300));
            for &b in &sensored {
                dx = dx.max((r[b].t - s[b].t).length());
            }
            t += ts;
            e_sum += es;
            let mut seg = vec![Pose::IDENTITY; ns];
            m.segment_poses(&s, &mut seg);
            g_sum += cal
                .fitted_joints()
                .map(|j| {
                    (seg[j.parent].apply(j.in_parent) - seg[j.child].apply(cal.segments[j.child].proximal)).length()
                })
                .sum::<f64>()
                / 14.0;
        }
        let n = sample.len() as f64;
        (
            name.to_string(),
            format!("{:.0} frames/s", n / t),
            format!(
                "energy {:.4e} (max {:.2} % off), mean gap {:.3} mm, bones within {:.4} mm",
                e_sum / n,
                de * 100.0,
                g_sum / n * 1e3,
                dx * 1e3
            ),
        )
    };
    let mut seed_rows = vec![
        compare("the seed's setting: 1000 steps, cold start", &seed, false),
        compare("the seed's integrator, warm start (3.2.2), stops at the tolerance", &seed_warm, true),
        compare("Gauss-Newton, warm start", &model, true),
    ];
    let _ = &relaxed;

    // writing the outputs
    let opts = SolveOptions::default();
    let sol = pool(cores).install(|| solve::solve(&read, &template, &opts, &NoProgress))?;
    let out = b.dir.join("out");
    let export = bodycal_core::export::ExportOptions::default();
    let (t_write, written) = best(b.repeats, || bodycal_core::export::write_outputs(&sol, &export, &out));
    let sizes: Vec<String> = written?
        .iter()
        .map(|p| {
            format!(
                "{} {:.1} MB",
                p.file_name().unwrap_or_default().to_string_lossy(),
                std::fs::metadata(p).map_or(0.0, |m| m.len() as f64 / 1e6)
            )
        })
        .collect();
    push(
        &mut rows,
        "write BVH, calibration.json, character.glb, report.html",
        format!("{:.3} s", t_write),
        sizes.join(", "),
    );

    // end to end, as a user runs it, side by side with the numpy script:
    // each repeat runs one then the other; the best of each is reported
    let exe = std::env::current_exe()?;
    let (mut t_e2e, mut rss) = (f64::INFINITY, 0.0f64);
    let mut numpy = NumpyRuns::default();
    for _ in 0..b.repeats.max(1) {
        if let Some(py) = &b.python {
            numpy.run(py, &csv);
        }
        // progress off, the summary on: it carries the peak memory
        let (t, m) = run_measured(
            Command::new(&exe).arg("solve").arg(&csv).arg("--out").arg(b.dir.join("e2e")).args(["--progress", "none"]),
        )?;
        t_e2e = t_e2e.min(t);
        rss = rss.max(m);
    }
    let mut numpy_rows = Vec::new();
    if numpy.runs > 0 {
        numpy_rows.push((
            "numpy step 1 (einsum normal equations, pinv)".to_string(),
            format!("{:.1} ms", numpy.step1 * 1e3),
            format!("{:.0}x bodycal's", numpy.step1 / t1_n),
        ));
        numpy_rows.push((
            "  of which the einsum sums and solves".to_string(),
            format!("{:.1} ms", numpy.normal * 1e3),
            format!("{:.0}x bodycal's", numpy.normal / t1_n),
        ));
        numpy_rows.push((
            "numpy: np.loadtxt of the CSV + step 1".to_string(),
            format!("{:.2} s in the script", numpy.total),
            format!("{:.2} s as a process (python start and numpy import included)", numpy.process),
        ));
    } else {
        numpy_rows.push(("numpy step 1".to_string(), "not run (no python3 with numpy)".to_string(), String::new()));
    }
    let versus = if numpy.runs > 0 {
        format!(
            "; {:.2}x the numpy script's process time, {:.2}x its in-script time",
            t_e2e / numpy.process,
            t_e2e / numpy.total
        )
    } else {
        String::new()
    };
    push(
        &mut rows,
        "end to end: bodycal-rs solve take.csv --out DIR",
        format!("{:.2} s", t_e2e),
        format!(
            "peak memory {rss:.0} MB = {:.1}x the take in memory ({in_memory_mb:.0} MB){versus}",
            rss / in_memory_mb
        ),
    );
    for (k, r) in numpy_rows.into_iter().enumerate() {
        rows.insert(numpy_rows_at + k, r);
    }

    println!("| stage | time | rate / comparison |\n|---|---|---|");
    for (a, t, r) in &rows {
        println!("| {a} | {t} | {r} |");
    }
    println!("\n## the relaxation on {} frames spread over the take, against the converged minimum\n", sample.len());
    println!("| setting | speed | result |\n|---|---|---|");
    for (a, t, r) in seed_rows.drain(..) {
        println!("| {a} | {t} | {r} |");
    }
    println!("\n(reference: the seed's integrator run to convergence, 20 000 steps, tolerance 1e-10 m)");
    Ok(())
}
