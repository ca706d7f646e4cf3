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
use bodycal_core::analysis::simulate::{self, SimulateOptions};
use bodycal_core::calibrate::CalibrateOptions;
use bodycal_core::error::{spell, Caller};
use bodycal_core::export::ExportOptions;
use bodycal_core::io::ReadOptions;
use bodycal_core::maths::Vec3;
use bodycal_core::options::TemplateSource;
use bodycal_core::relax::RelaxOptions;
use bodycal_core::solve::{self, Progress, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;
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

impl Failure {
    /// The message, options spelled as flags; a core error is said once
    /// (its source is part of its own message).
    fn message(&self) -> String {
        match self.error.downcast_ref::<Error>() {
            Some(e) if self.error.chain().count() <= 2 => e.message_for(Caller::Cli),
            _ => spell(&format!("{:#}", self.error), Caller::Cli),
        }
    }
}

/// A warning on stderr, options spelled as flags.
pub fn warn(w: &bodycal_core::error::Warning) {
    eprintln!("bodycal-rs: warning: {}", spell(&w.message, Caller::Cli));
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
            eprintln!("bodycal-rs: error: {}", f.message());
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
                // any recording a solve reads (a C3D's markers through the default template's clusters)
                let opts = ReadOptions { units: a.units, fps: None };
                let take = bodycal_core::io::read_recording(path, &opts, &Template::default_template(), None)?.0;
                let (_, text) = bodycal_core::calibrate::topology::auto_template(&take, a.up.vector())?;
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

fn is_auto(t: &Option<TemplateSource>) -> bool {
    matches!(t, Some(TemplateSource::Auto))
}

/// The template of `--template` (the default one for `auto`, whose tree
/// is inferred from the take once it is read).
fn load_template(t: &Option<TemplateSource>) -> Res<Template> {
    Ok(match t {
        Some(TemplateSource::File(p)) => Template::from_file(p)?,
        _ => Template::default_template(),
    })
}

/// The reader's options from the flags, `--fps` checked.
fn read_options(r: &args::ReadArgs) -> Res<ReadOptions> {
    let opts = ReadOptions { units: r.units, fps: r.fps };
    opts.validate()?;
    Ok(opts)
}

fn read_input(path: &std::path::Path, input: &args::InputArgs) -> Res<Take> {
    read_with(path, &input.read, &load_template(&input.template)?)
}

/// Reads a take; C3D markers become sensors through `template`'s clusters.
fn read_with(path: &std::path::Path, read: &args::ReadArgs, template: &Template) -> Res<Take> {
    Ok(read_recording_with(path, read, template)?.0)
}

/// [`read_with`] and how the recording became a take.
fn read_recording_with(
    path: &std::path::Path,
    read: &args::ReadArgs,
    template: &Template,
) -> Res<(Take, bodycal_core::io::RecordingInfo)> {
    let opts = read_options(read)?;
    Ok(bodycal_core::io::read_recording(path, &opts, template, read.column_map.as_deref())?)
}

/// With `--subject`, a `--template` is refused unless it is the subject's
/// own (the subject file carries its template).
fn check_subject_template(own: &Template, given: &Option<TemplateSource>) -> Res<()> {
    let same = match given {
        None | Some(TemplateSource::Default) => own.same_skeleton(&Template::default_template()),
        Some(TemplateSource::Auto) => false,
        Some(TemplateSource::File(path)) => Template::from_file(path)?.same_skeleton(own),
    };
    if given.is_none() || same {
        return Ok(());
    }
    Err(anyhow!(
        "--template {} with --subject: the subject file carries its own template ({}); leave --template out",
        given.as_ref().map(ToString::to_string).unwrap_or_default(),
        own.name
    )
    .into())
}

fn calibrate_options(input: &args::InputArgs, s: &args::Step1Args) -> Res<CalibrateOptions> {
    Ok(CalibrateOptions {
        stride: s.stride,
        min_rotation_deg: s.min_rotation,
        tpose_frame: s.tpose_frame,
        up: input.up.vector(),
        soft_tissue: !s.no_soft_tissue,
        joint_fit: s.joint_fit,
        ..Default::default()
    })
}

fn warn_all(take: &Take, quiet: bool) {
    let _ = quiet;
    for w in &take.warnings {
        warn(w);
    }
    if let Some(w) = take.suspicious_units() {
        warn(&w);
    }
}

/// The core's options from `solve`'s flags, checked by the core.
fn solve_options(a: &args::SolveArgs) -> Res<(SolveOptions, ExportOptions)> {
    let opts = SolveOptions {
        calibrate: calibrate_options(&a.input, &a.step1)?,
        relax: RelaxOptions {
            steps: a.steps,
            tolerance: a.tolerance_mm * 1e-3,
            warm_start: !a.cold_start,
            spring: a.spring,
            anchor: a.anchor,
            solver: a.solver,
            ..Default::default()
        },
    };
    opts.calibrate.validate()?;
    opts.relax.validate()?;
    let export = ExportOptions {
        bvh_units: a.bvh_units,
        character: bodycal_core::export::character::CharacterOptions {
            character: a.character.clone(),
            map: a.map.clone(),
            up: a.input.up.vector(),
        },
        report: bodycal_core::export::report::ReportOptions { frame: a.report_frame },
        extra: a.export.clone(),
        markers: bodycal_core::export::markers::MarkerOptions { sensors: a.markers_sensors, ..Default::default() },
    };
    export.check()?;
    Ok((opts, export))
}

fn solve(a: args::SolveArgs) -> Res<()> {
    set_threads(a.input.threads)?;
    let t0 = Instant::now();
    let reporter = progress::Reporter::new(a.input.progress, a.input.quiet);
    let template = load_template(&a.input.template)?;
    let (mut opts, mut export) = solve_options(&a)?;
    let (s, d) = (&opts.calibrate, CalibrateOptions::default());
    if a.subject.is_some()
        && (s.stride != d.stride
            || s.min_rotation_deg != d.min_rotation_deg
            || s.tpose_frame.is_some()
            || s.soft_tissue != d.soft_tissue
            || s.joint_fit != d.joint_fit)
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
        let (take, info) = read_recording_with(path, &a.input.read, &template)?;
        // the virtual marker files keep the input's units (and a C3D's markers)
        export.markers.units = info.units;
        export.markers.input = info.markers.map(std::sync::Arc::new);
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
        warn(w);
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
        bodycal_core::calibrate::topology::auto_template(&take, a.input.up.vector())?.0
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
        warn(w);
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
        noise: a.noise,
        seed: a.seed,
        bvh_scale: a.bvh_scale,
        shrug_deg: a.shrug,
        soft_tissue_model: a.soft_tissue_model,
    };
    let (take, truth) = simulate::simulate(&motion, &opts)?;
    let (naming, _) = simulate::detect_naming(&motion)?;
    bodycal_core::io::write_take(&take, &a.out)?;
    truth.write(&a.truth)?;
    if !a.quiet {
        eprintln!(
            "simulated {} frames at {:.1} fps from a {naming} skeleton, {} sensors, noise {} (seed {}, soft tissue {}): {} missing samples, {} glitches",
            take.frames,
            take.fps,
            take.n_sensors(),
            opts.noise.name(),
            opts.seed,
            opts.soft_tissue_model.name(),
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
    let mut motion = bodycal_core::io::bvh::BvhMotion::concat(vec![motion; a.repeat.max(1)])?;
    if a.frames > 0 && a.frames < motion.frames {
        motion.frames = a.frames;
        motion.data.truncate(a.frames * motion.channel_count);
    }
    if !(a.bvh_scale > 0.0 && a.bvh_scale.is_finite()) {
        return Err(anyhow!("--bvh-scale must be positive").into());
    }
    let template = Template::default_template();
    for &noise in &a.noise {
        let (take, truth) = simulate::simulate(
            &motion,
            &SimulateOptions {
                noise,
                seed: a.seed,
                bvh_scale: a.bvh_scale,
                shrug_deg: a.shrug,
                parameters: None,
                soft_tissue_model: a.soft_tissue_model,
            },
        )?;
        let opts = SolveOptions {
            relax: RelaxOptions { steps: a.steps, tolerance: a.tolerance_mm * 1e-3, ..Default::default() },
            calibrate: bodycal_core::calibrate::CalibrateOptions { joint_fit: a.joint_fit, ..Default::default() },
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
        if a.json {
            summary::print_eval_json(noise.name(), &take, &sol, &truth, dt);
        } else {
            summary::print_eval(noise.name(), &take, &plain, &sol, &truth, dt)?;
        }
    }
    Ok(())
}

fn info(a: args::InfoArgs) -> Res<()> {
    let template = match &a.template {
        Some(p) => Template::from_file(p)?,
        None => Template::default_template(),
    };
    let opts = read_options(&a.read)?;
    let (take, rec) = bodycal_core::io::read_recording(&a.take, &opts, &template, a.read.column_map.as_deref())?;
    summary::print_info(&take);
    summary::print_recording(&rec);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flags' defaults are the core's: a solve with no option flags runs
    /// with the core's default options.
    #[test]
    fn flags_default_to_the_cores_options() {
        let cli = Cli::parse_from(["bodycal-rs", "solve", "take.csv", "--out", "out"]);
        let Command::Solve(a) = cli.command else { panic!("a solve") };
        let (opts, export) = solve_options(&a).unwrap_or_else(|e| panic!("{}", e.message()));
        let core = SolveOptions::default();
        assert_eq!(format!("{:?}", opts.calibrate), format!("{:?}", core.calibrate));
        assert_eq!(format!("{:?}", opts.relax), format!("{:?}", core.relax));
        assert_eq!(format!("{export:?}"), format!("{:?}", ExportOptions::default()));
        let cli = Cli::parse_from(["bodycal-rs", "calibrate", "take.csv", "--out", "s.json"]);
        let Command::Calibrate(a) = cli.command else { panic!("a calibrate") };
        let opts = calibrate_options(&a.input, &a.step1).unwrap_or_else(|e| panic!("{}", e.message()));
        assert_eq!(format!("{opts:?}"), format!("{:?}", CalibrateOptions::default()));
    }
}
