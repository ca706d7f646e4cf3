//! `bodycal-rs`: parses flags, runs the core, prints a summary, maps errors
//! to exit codes (0 written, 2 bad input or usage, 3 internal error, 4 written with a
//! poor verdict under `--strict`).

mod affinity;
mod args;
mod bench;
mod demo;
mod landmarks;
mod progress;
mod rehearsal;
mod stream;
mod stream_bench;
mod stream_input;
mod summary;
mod vmc;

use anyhow::anyhow;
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
        Command::Template(a) => template_cmd(a),
        Command::Info(a) => info(a),
        Command::Landmarks(a) => landmarks::run(a),
        Command::Eval(a) => eval(a),
        Command::Stream(a) => stream::run(a).map_err(Failure::from),
        Command::Bench(a) if a.stream => stream_bench::run(a.frames.max(100), a.cpu).map_err(Failure::from),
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
    let n = match n {
        Some(n) => Some(bodycal_core::options::check_threads(n)?),
        None => match std::env::var("RAYON_NUM_THREADS").ok().and_then(|v| v.trim().parse::<usize>().ok()) {
            Some(n) if n > bodycal_core::options::max_threads() => {
                let max = bodycal_core::options::max_threads();
                return Err(anyhow!(
                    "RAYON_NUM_THREADS={n}: expected at most {max} worker threads (4 per core); the results are the same for any count"
                )
                .into());
            }
            _ => None,
        },
    };
    if let Some(n) = n {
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
    let opts = ReadOptions { units: r.units, fps: r.fps, quaternion_order: r.quaternion_order };
    opts.validate()?;
    Ok(opts)
}

/// Reads a take; C3D markers become sensors through `template`'s clusters;
/// and how the recording became a take.
fn read_recording_with(
    path: &std::path::Path,
    read: &args::ReadArgs,
    template: &Template,
) -> Res<(Take, bodycal_core::io::RecordingInfo)> {
    let opts = read_options(read)?;
    Ok(bodycal_core::calibrate::checks::read_checked(path, &opts, template, read.column_map.as_deref())?)
}

/// The frames of `--start`/`--end` of a take (and of a C3D's markers).
fn select_range(
    take: Take,
    markers: Option<bodycal_core::io::c3d::MarkerRecording>,
    range: &bodycal_core::options::FrameRange,
) -> Res<(Take, Option<bodycal_core::io::c3d::MarkerRecording>)> {
    if range.is_all() {
        return Ok((take, markers));
    }
    let (first, end) = range.resolve(take.frames, take.fps, take.start_time, take.first_frame)?;
    let markers = markers.map(|m| m.slice(first, end));
    Ok((take.select(range)?, markers))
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
        offsets: s.offsets,
        bone_lengths: s.bone_lengths.clone(),
        ..Default::default()
    })
}

fn warn_all(take: &Take, quiet: bool) {
    let _ = quiet;
    for w in &take.warnings {
        warn(w);
    }
}

/// The checks before calibrating (docs/formats.md "Checks before solving"):
/// the take's size in its units and the up axis, resolved (`auto`) or
/// checked against the take; prints how the axis was found.
fn check_take(
    take: &Take,
    template: &Template,
    units: bodycal_core::take::Units,
    input: &args::InputArgs,
) -> Res<bodycal_core::calibrate::checks::ResolvedUp> {
    let up = bodycal_core::calibrate::checks::before_calibration(take, template, units, input.up, &input.accept)?;
    if !input.quiet {
        eprintln!("{}", spell(&up.note, Caller::Cli));
    }
    Ok(up)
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
        report: bodycal_core::export::report::ReportOptions { frame: a.report_frame, ..Default::default() },
        extra: a.export.clone(),
        markers: bodycal_core::export::markers::MarkerOptions { sensors: a.markers_sensors, ..Default::default() },
    };
    export.check()?;
    Ok((opts, export))
}

fn solve(a: args::SolveArgs) -> Res<()> {
    // an unusable --out is said before any work
    bodycal_core::export::set::check_dir(&a.out)?;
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
            || s.joint_fit != d.joint_fit
            || s.offsets != d.offsets
            || !s.bone_lengths.is_empty())
    {
        return Err(anyhow!(
            "--stride, --min-rotation, --tpose-frame, --no-soft-tissue, --joint-fit, --offsets and --bone-lengths are step-1 options: they cannot change the calibration of --subject"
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
        if !a.input.range.range().is_all() {
            return Err(anyhow!("--start and --end select frames of a take; --demo solves the whole simulated take (write it with --demo, then solve DIR/take.csv with --start/--end)").into());
        }
        let (take, truth) = demo::take()?;
        (take, Some(truth))
    } else {
        let path = a.take.as_ref().expect("clap requires TAKE without --demo");
        reporter.begin("reading", 1);
        let (take, info) = read_recording_with(path, &a.input.read, &template)?;
        let (take, markers) = select_range(take, info.markers, &a.input.range.range())?;
        // the virtual marker files keep the input's units (and a C3D's markers)
        export.markers.units = info.units;
        export.markers.input = markers.map(std::sync::Arc::new);
        reporter.advance(1);
        reporter.end();
        (take, None)
    };
    warn_all(&take, a.input.quiet);
    // the checks before solving: units, and the up axis (`auto`, or a
    // subject's own axis); a subject's template names the sensors
    let check_template = if is_auto(&a.input.template) { Template::default_template() } else { template.clone() };
    let units = if a.demo { bodycal_core::take::Units::M } else { export.markers.units };
    let up = match &subject {
        Some((s, _)) if a.input.up == bodycal_core::options::Up::Auto => {
            bodycal_core::calibrate::checks::check_units(&take, &check_template, units, &a.input.accept)?;
            s.up
        }
        _ => check_take(&take, &check_template, units, &a.input)?.vector(),
    };
    opts.calibrate.up = up;
    export.character.up = up;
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
    // the demo knows its truth: the report shows each joint's error against it
    if let Some(t) = &truth {
        let s = bodycal_core::analysis::score::score_solution(&sol, t);
        export.report.truth_errors = s.joints.iter().filter(|j| j.scored).map(|j| (j.name.clone(), j.median)).collect();
    }
    reporter.begin("writing", 1);
    // every file of the run goes into DIR as one set
    export.check()?;
    let set = bodycal_core::export::set::OutputSet::begin(&a.out)?;
    set.write(|stage| {
        bodycal_core::export::write_files(&sol, &export, stage)?;
        if let Some(text) = &auto_text {
            bodycal_core::io::fs::write_atomic(&stage.join("template.toml"), text.as_bytes())?;
        }
        if let (Some(truth), Some(take)) = (&truth, &demo_take) {
            bodycal_core::io::csv::write_csv(take, &stage.join("take.csv"))?;
            truth.write(&stage.join("truth.json"))?;
        }
        Ok(())
    })?;
    let written = set.commit()?;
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
            "time: read {:.2} s, solve {:.2} s, write {:.2} s ({} frames, {}); {}",
            t_read.as_secs_f64(),
            (t_solve - t_read).as_secs_f64(),
            (t0.elapsed() - t_solve).as_secs_f64(),
            frames,
            plural(rayon::current_num_threads(), "thread"),
            stages.join(", ")
        );
        if let Some(mb) = peak_memory_mb() {
            eprintln!("peak memory: {mb:.0} MB");
        }
    }
    strict_verdict(a.strict, &sol.verdict)
}

/// `--strict`: exit 4 when the verdict is poor (the outputs are written).
fn strict_verdict(strict: bool, v: &bodycal_core::calibrate::verdict::Verdict) -> Res<()> {
    use bodycal_core::calibrate::verdict::Grade;
    if strict && v.overall == Grade::Poor {
        let poor: Vec<&str> = v.joints.iter().filter(|j| j.grade == Grade::Poor).map(|j| j.joint.as_str()).collect();
        return Err(Failure {
            code: 4,
            error: anyhow!(
                "the calibration's verdict is poor (--strict): {} (the outputs were written; docs/verdict.md)",
                poor.join(", ")
            ),
        });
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

/// `N thing` or `N things`.
fn plural(n: usize, thing: &str) -> String {
    if n == 1 {
        format!("1 {thing}")
    } else {
        format!("{n} {thing}s")
    }
}

fn calibrate(a: args::CalibrateArgs) -> Res<()> {
    bodycal_core::export::set::check_file(&a.out)?;
    set_threads(a.input.threads)?;
    let mut opts = calibrate_options(&a.input, &a.step1)?;
    let template = load_template(&a.input.template)?;
    let (take, info) = read_recording_with(&a.take, &a.input.read, &template)?;
    let (take, _) = select_range(take, None, &a.input.range.range())?;
    warn_all(&take, a.input.quiet);
    opts.up = check_take(&take, &template, info.units, &a.input)?.vector();
    let template = if is_auto(&a.input.template) {
        bodycal_core::calibrate::topology::auto_template(&take, opts.up)?.0
    } else {
        template
    };
    let cal = bodycal_core::calibrate::calibrate(&take, &template, &opts)?;
    let text = bodycal_core::export::calibration_json::subject_text(&cal)?;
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
    strict_verdict(a.strict, &cal.verdict())
}

fn simulate_cmd(a: args::SimulateArgs) -> Res<()> {
    bodycal_core::export::set::check_file(&a.out)?;
    bodycal_core::export::set::check_file(&a.truth)?;
    let motion = simulate::read_motions(&a.bvh)?;
    let opts = SimulateOptions {
        parameters: None,
        noise: a.noise,
        seed: a.seed,
        bvh_scale: a.bvh_scale,
        shrug_deg: a.shrug,
        soft_tissue_model: a.soft_tissue_model,
        proportions_sd: a.proportions,
        without: a.without.clone(),
    };
    let (take, truth) = simulate::simulate(&motion, &opts)?;
    let (naming, _, spelled) = simulate::detect_naming_spelled(&motion)?;
    let naming = match spelled {
        Some(how) => format!("{naming} skeleton (its joint names {how})"),
        None => format!("{naming} skeleton"),
    };
    bodycal_core::io::write_take(&take, &a.out)?;
    truth.write(&a.truth)?;
    if !a.quiet {
        eprintln!(
            "simulated {} frames at {:.1} fps from a {naming}, {} sensors, noise {} (seed {}, soft tissue {}): {} missing samples, {} glitches",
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
                proportions_sd: a.proportions,
                without: a.without.clone(),
            },
        )?;
        // the measured bones: the truth's lengths with a tape's error, from a
        // stream of the seed's own
        let mut tape = bodycal_core::maths::rng::Rng::new(a.seed ^ 0x7A9E_B0E5);
        let bone_lengths = a
            .measured_bones
            .iter()
            .map(|b| {
                let len = truth.bone_lengths.get(b).ok_or_else(|| {
                    anyhow!("--measured-bones: the truth has no bone {b:?} (a segment of the default template)")
                })?;
                Ok((b.clone(), len + tape.normal() * a.measured_sd * 1e-3))
            })
            .collect::<Res<Vec<(String, f64)>>>()?;
        let opts = SolveOptions {
            relax: RelaxOptions { steps: a.steps, tolerance: a.tolerance_mm * 1e-3, ..Default::default() },
            calibrate: bodycal_core::calibrate::CalibrateOptions {
                joint_fit: a.joint_fit,
                bone_lengths,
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
            offsets: bodycal_core::calibrate::Offsets::Off,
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
    if a.take.is_dir() {
        return info_dir(&a.take);
    }
    let opts = read_options(&a.read)?;
    // a C3D without a template: its markers, as they are
    if a.template.is_none() && is_c3d(&a.take) && a.read.column_map.is_none() {
        let rec = bodycal_core::io::c3d::read_c3d(&a.take, &bodycal_core::io::c3d::C3dOptions::from(&opts))?;
        summary::print_markers(&rec);
        return Ok(());
    }
    let template = match &a.template {
        Some(p) => Template::from_file(p)?,
        None => Template::default_template(),
    };
    let (take, rec) =
        bodycal_core::calibrate::checks::read_checked(&a.take, &opts, &template, a.read.column_map.as_deref())?;
    summary::print_info(&take, &template, rec.units);
    summary::print_recording(&rec);
    Ok(())
}

/// `info DIR`: the output set's status, and what to do when it is not whole.
fn info_dir(dir: &std::path::Path) -> Res<()> {
    use bodycal_core::export::set::{status, SetStatus};
    let (st, litter) = status(dir)?;
    let d = dir.display();
    match st {
        SetStatus::Complete { files } => {
            println!("{d}: a complete set of {} files", files.len());
            for (name, size) in files {
                println!("  {name} ({size} bytes)");
            }
        }
        SetStatus::Interrupted { running: true } => {
            println!("{d}: a run is moving its files in right now; ask again when it has ended");
        }
        SetStatus::Interrupted { running: false } => println!(
            "{d}: interrupted: a run ended while moving its files in, so the directory mixes two runs; \
             the next solve into {d} completes the move (its files were all written) and then writes its own"
        ),
        SetStatus::Changed { differences } => {
            println!("{d}: not the set a run wrote: the files were changed afterwards ({})", differences.join("; "));
        }
        SetStatus::NoSet => println!(
            "{d}: no output set (no {} marker): not written by bodycal-rs solve",
            bodycal_core::export::set::MARKER
        ),
    }
    if !litter.is_empty() {
        println!("leftovers of runs that died (removed by the next solve into {d}): {}", litter.join(", "));
    }
    Ok(())
}

fn is_c3d(path: &std::path::Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("c3d"))
}

/// `bodycal-rs template`: the default template, one inferred from a take
/// (`--auto`) or one proposed for a marker recording (`--from`).
fn template_cmd(a: args::TemplateArgs) -> Res<()> {
    use bodycal_core::options::Up;
    let opts = read_options(&a.read)?;
    if let Some(path) = &a.from {
        if !is_c3d(path) {
            return Err(anyhow!(
                "{}: --from reads a C3D marker recording (.c3d); for a take of 6-DOF sensors use --auto",
                path.display()
            )
            .into());
        }
        let rec = bodycal_core::io::c3d::read_c3d(path, &bodycal_core::io::c3d::C3dOptions::from(&opts))?;
        let (up, note) = match a.up {
            Up::Auto => (Vec3::Y, "up +y (the default: a marker recording does not say; pass --up)".to_string()),
            given => (given.vector(), format!("up {given} (given)")),
        };
        let p = bodycal_core::calibrate::propose::propose(&rec, up, &note)?;
        print!("{}", p.text);
        let names: Vec<String> = p.clusters.iter().map(|c| format!("{} ({})", c.name, c.markers.len())).collect();
        eprintln!("{} clusters: {}", p.clusters.len(), names.join(", "));
        eprintln!("in the tree: {}", p.joined.join(", "));
        if !p.unjoined.is_empty() {
            let u: Vec<&str> = p.unjoined.iter().map(|(n, _)| n.as_str()).collect();
            eprintln!("not joined (commented out): {}", u.join(", "));
        }
        return Ok(());
    }
    let Some(path) = &a.auto else {
        print!("{}", bodycal_core::subject::template::DEFAULT_TOML);
        return Ok(());
    };
    // any take a solve reads through the default layout's labels
    let (take, info) = bodycal_core::calibrate::checks::read_checked(
        path,
        &opts,
        &Template::default_template(),
        a.read.column_map.as_deref(),
    )?;
    let default = Template::default_template();
    bodycal_core::calibrate::checks::check_units(&take, &default, info.units, &[])?;
    let up = bodycal_core::calibrate::checks::resolve_up(&take, &default, a.up, &[])?;
    eprintln!("{}", spell(&up.note, Caller::Cli));
    let (_, text) = bodycal_core::calibrate::topology::auto_template(&take, up.vector())?;
    print!("{text}");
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
