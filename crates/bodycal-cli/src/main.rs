//! `bodycal-rs`: parses flags, runs the core, prints a summary, maps errors
//! to exit codes (0 written, 2 bad input or usage, 3 internal error).

mod args;
mod bench;
mod demo;
mod landmarks;
mod progress;
mod stream;
mod stream_bench;
mod stream_input;
mod summary;
mod vmc;

use anyhow::{anyhow, Context};
use args::{Cli, Command};
use bodycal_core::analysis::simulate::{self, NoiseLevel, SimulateOptions};
use bodycal_core::calibrate::CalibrateOptions;
use bodycal_core::export::bvh::BvhUnits;
use bodycal_core::export::ExportOptions;
use bodycal_core::io::{read_take, ReadOptions};
use bodycal_core::maths::Vec3;
use bodycal_core::relax::RelaxOptions;
use bodycal_core::solve::{self, Progress, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::take::{Take, Units};
use bodycal_core::Error;
use clap::Parser;
use std::process::ExitCode;
use std::time::Instant;

/// An error with its exit code.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        let code = if e.is_input_error() { 2 } else { 3 };
        Failure { code, error: e.into() }
    }
}

impl From<anyhow::Error> for Failure {
    fn from(error: anyhow::Error) -> Self {
        // anyhow errors raised here are about the user's input or flags
        let code = match error.downcast_ref::<Error>() {
            Some(e) if !e.is_input_error() => 3,
            _ => 2,
        };
        Failure { code, error }
    }
}

type Res<T> = std::result::Result<T, Failure>;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // a panic is a bug: report it as an internal error (exit 3), never a crash
    std::panic::set_hook(Box::new(|info| {
        eprintln!("bodycal-rs: internal error: {info}");
    }));
    match std::panic::catch_unwind(|| run(cli)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(f)) => {
            eprintln!("bodycal-rs: error: {:#}", f.error);
            ExitCode::from(f.code)
        }
        Err(_) => ExitCode::from(3),
    }
}

fn run(cli: Cli) -> Res<()> {
    match cli.command {
        Command::Solve(a) => solve(a),
        Command::Calibrate(a) => calibrate(a),
        Command::Simulate(a) => simulate_cmd(a),
        Command::Template(a) => match &a.auto {
            None => {
                print!("{}", bodycal_core::subject::template::DEFAULT_TOML);
                Ok(())
            }
            Some(path) => {
                let take = read_take(path, &ReadOptions { units: units(a.units), fps: None })?;
                let (_, text) = bodycal_core::calibrate::topology::auto_template(&take, parse_up(&a.up)?)?;
                print!("{text}");
                Ok(())
            }
        },
        Command::Info(a) => info(a),
        Command::Landmarks(a) => landmarks::run(a),
        Command::Eval(a) => eval(a),
        Command::Stream(a) => stream::run(a).map_err(Failure::from),
        Command::Bench(a) if a.stream => stream_bench::run(a.frames.max(100)).map_err(Failure::from),
        Command::Bench(a) => {
            // a fresh directory is removed afterwards; one the user named is kept
            let fresh = a.dir.is_none();
            let dir = a
                .dir
                .clone()
                .unwrap_or_else(|| std::env::temp_dir().join(format!("bodycal-bench-{}", std::process::id())));
            let python = a.python.clone().or_else(|| {
                let venv = std::path::PathBuf::from(".venv/bin/python");
                Some(if venv.exists() { venv } else { "python3".into() })
            });
            let result = bench::run(&bench::Bench {
                frames: a.frames.max(100),
                dir: dir.clone(),
                python,
                sample: a.sample.max(1),
                repeats: a.repeats,
            });
            if fresh {
                let _ = std::fs::remove_dir_all(&dir);
            }
            result.map_err(Failure::from)
        }
    }
}

fn units(u: args::UnitsArg) -> Units {
    match u {
        args::UnitsArg::M => Units::M,
        args::UnitsArg::Cm => Units::Cm,
        args::UnitsArg::Mm => Units::Mm,
        args::UnitsArg::In => Units::In,
    }
}

fn parse_up(s: &str) -> anyhow::Result<Vec3> {
    bodycal_core::subject::template::parse_axis(s)
        .ok_or_else(|| anyhow!("--up {:?}: expected one of +x -x +y -y +z -z", s.trim()))
}

/// Sets the worker pool: `--threads N`, else RAYON_NUM_THREADS, else all cores.
fn set_threads(n: Option<usize>) -> Res<()> {
    if let Some(n) = n {
        if n == 0 {
            return Err(anyhow!("--threads must be at least 1").into());
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| Failure { code: 3, error: anyhow!("cannot start {n} threads: {e}") })?;
    }
    Ok(())
}

fn is_auto(path: &Option<std::path::PathBuf>) -> bool {
    path.as_ref().is_some_and(|p| p.as_os_str() == "auto")
}

fn load_template(path: &Option<std::path::PathBuf>) -> Res<Template> {
    Ok(match path {
        _ if is_auto(path) => Template::default_template(),
        Some(p) => Template::from_file(p)?,
        None => Template::default_template(),
    })
}

/// The reader's options from the flags, `--fps` checked.
fn read_options(r: &args::ReadArgs) -> Res<ReadOptions> {
    if let Some(fps) = r.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(anyhow!("--fps {fps}: expected a positive number").into());
        }
    }
    Ok(ReadOptions { units: units(r.units), fps: r.fps })
}

fn read_input(path: &std::path::Path, input: &args::InputArgs) -> Res<Take> {
    read_with(path, &input.read, &load_template(&input.template)?)
}

/// Reads a take; C3D markers become sensors through `template`'s clusters.
fn read_with(path: &std::path::Path, read: &args::ReadArgs, template: &Template) -> Res<Take> {
    let opts = read_options(read)?;
    Ok(bodycal_core::io::read_recording(path, &opts, template, read.column_map.as_deref())?.0)
}

/// With `--subject`, a `--template` is refused unless it is the subject's
/// own (the subject file carries its template).
fn check_subject_template(own: &Template, given: &Option<std::path::PathBuf>) -> Res<()> {
    let Some(path) = given else { return Ok(()) };
    let same = !is_auto(given) && Template::from_file(path)?.same_skeleton(own);
    if same {
        return Ok(());
    }
    Err(anyhow!(
        "--template {} with --subject: the subject file carries its own template ({}); leave --template out",
        path.display(),
        own.name
    )
    .into())
}

fn calibrate_options(input: &args::InputArgs, s: &args::Step1Args) -> Res<CalibrateOptions> {
    Ok(CalibrateOptions {
        stride: s.stride.max(1),
        min_rotation_deg: s.min_rotation,
        tpose_frame: s.tpose_frame,
        up: parse_up(&input.up)?,
        soft_tissue: !s.no_soft_tissue,
        joint_fit: s.joint_fit.into(),
        ..Default::default()
    })
}

fn warn_all(take: &Take, quiet: bool) {
    let _ = quiet;
    for w in &take.warnings {
        eprintln!("bodycal-rs: warning: {w}");
    }
    if let Some(w) = take.suspicious_units() {
        eprintln!("bodycal-rs: warning: {w}");
    }
}

fn solve(a: args::SolveArgs) -> Res<()> {
    set_threads(a.input.threads)?;
    let t0 = Instant::now();
    let reporter = progress::Reporter::new(a.input.progress, a.input.quiet);
    let template = load_template(&a.input.template)?;
    let mut opts = SolveOptions {
        calibrate: calibrate_options(&a.input, &a.step1)?,
        relax: RelaxOptions {
            steps: a.steps,
            tolerance: a.tolerance * 1e-3,
            warm_start: !a.cold_start,
            spring: a.spring,
            anchor: a.anchor,
            solver: match a.solver {
                args::SolverArg::Newton => bodycal_core::relax::Solver::Newton,
                args::SolverArg::Seed => bodycal_core::relax::Solver::Seed,
            },
            ..Default::default()
        },
    };
    let mut export = ExportOptions {
        bvh_units: match a.bvh_units {
            args::BvhUnitsArg::M => BvhUnits::Metres,
            args::BvhUnitsArg::Cm => BvhUnits::Centimetres,
        },
        character: bodycal_core::export::character::CharacterOptions {
            character: match a.character.as_str() {
                "default" => bodycal_core::export::character::Character::Default,
                "none" => bodycal_core::export::character::Character::None,
                path => bodycal_core::export::character::Character::File(path.into()),
            },
            map: a.map.clone(),
            up: parse_up(&a.input.up)?,
        },
        report: bodycal_core::export::report::ReportOptions { frame: a.report_frame },
        extra: a.export.clone(),
    };
    export.check()?;
    if !(opts.relax.tolerance >= 0.0) || !(a.spring > 0.0) || !(a.anchor >= 0.0) {
        return Err(anyhow!("--tolerance, --spring and --anchor must be positive numbers").into());
    }
    let s = &a.step1;
    if a.subject.is_some()
        && (s.stride != 1
            || s.min_rotation != 0.0
            || s.tpose_frame.is_some()
            || s.no_soft_tissue
            || s.joint_fit != args::JointFitArg::Lengths)
    {
        return Err(anyhow!(
            "--stride, --min-rotation, --tpose-frame, --no-soft-tissue and --joint-fit are step-1 options: they cannot change the calibration of --subject"
        )
        .into());
    }
    // a subject carries its template: the take is read with it (a C3D's
    // marker clusters), and another --template is a mistake
    let subject = a.subject.as_deref().map(bodycal_core::subject::file::read).transpose()?;
    let template = match &subject {
        Some((s, _)) => {
            check_subject_template(&s.template, &a.input.template)?;
            s.template.clone()
        }
        None => template,
    };
    let (take, truth) = if a.demo {
        let (take, truth) = demo::take()?;
        (take, Some(truth))
    } else {
        let path = a.take.as_ref().expect("clap requires TAKE without --demo");
        reporter.begin("reading", 1);
        let take = read_with(path, &a.input.read, &template)?;
        reporter.advance(1);
        reporter.end();
        (take, None)
    };
    warn_all(&take, a.input.quiet);
    if a.demo {
        opts.calibrate.up = Vec3::Y;
        export.character.up = Vec3::Y;
    }
    // a bad character or bone map is an input error before anything is solved or written
    bodycal_core::export::character::check(&export.character, &template)?;
    let t_read = t0.elapsed();
    let mut auto_text = None;
    let template = if is_auto(&a.input.template) && subject.is_none() {
        let (t, text) = bodycal_core::calibrate::topology::auto_template(&take, opts.calibrate.up)?;
        auto_text = Some(text);
        t
    } else {
        template
    };
    // the take moves into the solution (prepared in place, no copy); the
    // demo keeps its simulated take to write it next to the outputs
    let frames = take.frames;
    let demo_take = truth.as_ref().map(|_| take.clone());
    let sol = match subject {
        Some((subject, report)) => solve::solve_with_subject_owned(take, subject, report, &opts, &reporter)?,
        None => solve::solve_owned(take, &template, &opts, &reporter)?,
    };
    let t_solve = t0.elapsed();
    reporter.begin("writing", 1);
    let mut written = bodycal_core::export::write_outputs(&sol, &export, &a.out)?;
    if let Some(text) = &auto_text {
        let p = a.out.join("template.toml");
        bodycal_core::io::fs::write_atomic(&p, text.as_bytes())?;
        written.push(p);
    }
    if let (Some(truth), Some(take)) = (&truth, &demo_take) {
        bodycal_core::io::csv::write_csv(take, &a.out.join("take.csv"))?;
        truth.write(&a.out.join("truth.json"))?;
    }
    reporter.advance(1);
    reporter.end();
    for w in &sol.warnings {
        eprintln!("bodycal-rs: warning: {w}");
    }
    if !a.input.quiet {
        summary::print_solve(&sol, truth.as_ref());
        for p in &written {
            eprintln!("wrote {}", p.display());
        }
        let stages: Vec<String> = reporter.times().iter().map(|(s, t)| format!("{s} {t:.2} s")).collect();
        eprintln!(
            "time: read {:.2} s, solve {:.2} s, write {:.2} s ({} frames, {} threads); {}",
            t_read.as_secs_f64(),
            (t_solve - t_read).as_secs_f64(),
            (t0.elapsed() - t_solve).as_secs_f64(),
            frames,
            rayon::current_num_threads(),
            stages.join(", ")
        );
        if let Some(mb) = peak_memory_mb() {
            eprintln!("peak memory: {mb:.0} MB");
        }
    }
    Ok(())
}

/// This process's peak resident memory (VmHWM of /proc/self/status: the
/// memory since the program started, not inherited from a parent), in MB.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.trim_start_matches("VmHWM:").trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb / 1024.0)
}

fn calibrate(a: args::CalibrateArgs) -> Res<()> {
    set_threads(a.input.threads)?;
    let take = read_input(&a.take, &a.input)?;
    warn_all(&take, a.input.quiet);
    let template = if is_auto(&a.input.template) {
        bodycal_core::calibrate::topology::auto_template(&take, parse_up(&a.input.up)?)?.0
    } else {
        load_template(&a.input.template)?
    };
    let cal = bodycal_core::calibrate::calibrate(&take, &template, &calibrate_options(&a.input, &a.step1)?)?;
    let text = serde_json::to_string_pretty(&bodycal_core::export::calibration_json::subject_json(&cal))
        .context("serialising the subject")?;
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    bodycal_core::io::fs::write_atomic(&a.out, text.as_bytes())?;
    for w in &cal.report.warnings {
        eprintln!("bodycal-rs: warning: {w}");
    }
    if !a.input.quiet {
        summary::print_calibration(&cal);
        eprintln!("wrote {}", a.out.display());
    }
    Ok(())
}

fn simulate_cmd(a: args::SimulateArgs) -> Res<()> {
    let motion = simulate::read_motions(&a.bvh)?;
    if !(a.bvh_scale > 0.0) {
        return Err(anyhow!("--bvh-scale must be positive").into());
    }
    let opts = SimulateOptions {
        parameters: None,
        noise: match a.noise {
            args::NoiseArg::Clean => NoiseLevel::Clean,
            args::NoiseArg::Realistic => NoiseLevel::Realistic,
            args::NoiseArg::Hard => NoiseLevel::Hard,
        },
        seed: a.seed,
        bvh_scale: a.bvh_scale,
        shrug_deg: a.shrug,
    };
    let (take, truth) = simulate::simulate(&motion, &opts)?;
    let ext = a.out.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "csv" => bodycal_core::io::csv::write_csv(&take, &a.out)?,
        "npz" => bodycal_core::io::npz::write_npz(&take, &a.out)?,
        _ => return Err(anyhow!("--out {}: expected a .csv or .npz file name", a.out.display()).into()),
    }
    truth.write(&a.truth)?;
    if !a.quiet {
        eprintln!(
            "simulated {} frames at {:.1} fps, {} sensors, noise {} (seed {}): {} missing samples, {} glitches",
            take.frames,
            take.fps,
            take.n_sensors(),
            opts.noise.name(),
            opts.seed,
            truth.missing_samples,
            truth.glitches.len()
        );
        eprintln!("wrote {} and {}", a.out.display(), a.truth.display());
    }
    Ok(())
}

fn eval(a: args::EvalArgs) -> Res<()> {
    set_threads(a.threads)?;
    let motion = if a.bvh.is_empty() { demo::motion()? } else { simulate::read_motions(&a.bvh)? };
    let motion = bodycal_core::io::bvh::BvhMotion::concat(vec![motion; a.repeat.max(1)])?;
    let template = Template::default_template();
    for level in &a.noise {
        let noise = match level {
            args::NoiseArg::Clean => NoiseLevel::Clean,
            args::NoiseArg::Realistic => NoiseLevel::Realistic,
            args::NoiseArg::Hard => NoiseLevel::Hard,
        };
        let (take, truth) = simulate::simulate(
            &motion,
            &SimulateOptions { noise, seed: a.seed, bvh_scale: a.bvh_scale, shrug_deg: a.shrug, parameters: None },
        )?;
        let opts = SolveOptions {
            relax: RelaxOptions { steps: a.steps, tolerance: a.tolerance * 1e-3, ..Default::default() },
            calibrate: bodycal_core::calibrate::CalibrateOptions {
                joint_fit: a.joint_fit.into(),
                ..Default::default()
            },
        };
        let t0 = Instant::now();
        let sol = solve::solve(&take, &template, &opts, &solve::NoProgress)?;
        let dt = t0.elapsed().as_secs_f64();
        // the seed's plain step 1: pseudo-inverse of eq. (6), nothing else
        let plain = bodycal_core::calibrate::CalibrateOptions {
            classify: false,
            robust: false,
            soft_tissue: false,
            joint_fit: bodycal_core::calibrate::JointFit::Squares,
            ..Default::default()
        };
        let plain = bodycal_core::calibrate::calibrate(&take, &template, &plain)?;
        summary::print_eval(noise.name(), &take, &plain, &sol, &truth, dt)?;
    }
    Ok(())
}

fn info(a: args::InfoArgs) -> Res<()> {
    let template = load_template(&a.template)?;
    let opts = read_options(&a.read)?;
    let (take, rec) = bodycal_core::io::read_recording(&a.take, &opts, &template, a.read.column_map.as_deref())?;
    summary::print_info(&take);
    summary::print_recording(&rec);
    Ok(())
}
