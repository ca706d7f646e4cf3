//! `bodycal-rs stream`: a calibrated subject solved live, frame by frame
//! (`bodycal_core::live::Session`), from take CSV rows on stdin or VMC
//! bundles over UDP, to BVH motion lines or JSON lines on stdout and/or
//! VMC bone bundles over UDP (docs/formats.md "Live").

use crate::stream_input::{self, Allow, Event, InFrame, Labels, Source};
use crate::vmc;
use anyhow::{anyhow, bail, Context};
use bodycal_core::export::bvh::{BvhUnits, MotionLines};
use bodycal_core::live::{Pose, Session, SessionOptions};
use bodycal_core::subject::report::CalibrationReport;
use bodycal_core::subject::Subject;
use clap::{Args, ValueEnum};
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct StreamArgs {
    /// The subject (`bodycal-rs calibrate`, or a solve's calibration.json).
    #[arg(long, value_name = "FILE", required_unless_present = "calibrate")]
    pub subject: Option<PathBuf>,
    /// No subject yet: the first SECONDS of the stream are the range-of-motion take; the subject is calibrated when they end (written to --calibrate-out), and every later frame solved.
    #[arg(long, value_name = "SECONDS", conflicts_with = "subject", requires = "calibrate_out")]
    pub calibrate: Option<f64>,
    /// Where --calibrate writes the subject (JSON).
    #[arg(long, value_name = "SUBJECT.json")]
    pub calibrate_out: Option<PathBuf>,
    /// The skeleton template of --calibrate (TOML); default: the built-in 17-sensor layout.
    #[arg(long, value_name = "FILE", requires = "calibrate")]
    pub template: Option<PathBuf>,
    /// Where the sensor poses come from: `stdin` (take CSV rows, docs/formats.md) or `vmc://HOST:PORT` (VMC over UDP, bound to that address).
    #[arg(long, value_name = "stdin|vmc://HOST:PORT", default_value = "stdin")]
    pub from: String,
    /// Where the poses go, repeatable: `stdout` (see --format) and/or `vmc://HOST:PORT` (VMC bone bundles over UDP).
    #[arg(long, value_name = "stdout|vmc://HOST:PORT", default_values_t = ["stdout".to_string()])]
    pub to: Vec<String>,
    /// Format on stdout: BVH motion lines (the header with --bvh-header), or one JSON pose per line.
    #[arg(long, value_enum, default_value_t = StreamFormat::Bvh)]
    pub format: StreamFormat,
    /// Writes the BVH header (hierarchy and MOTION section, `Frames: 0`) to FILE at the start.
    #[arg(long, value_name = "FILE")]
    pub bvh_header: Option<PathBuf>,
    /// Units of the BVH's lengths.
    #[arg(long, value_enum, default_value_t = BvhUnits::default())]
    pub bvh_units: BvhUnits,
    /// VMC serial -> sensor label (TOML, a `[serials]` table); a serial not in it is taken as the label itself.
    #[arg(long, value_name = "FILE")]
    pub serials: Option<PathBuf>,
    /// A sender whose packets are taken (IP or IP:PORT), repeatable; default: any on loopback.
    #[arg(long, value_name = "ADDR")]
    pub allow: Vec<String>,
    /// Writes everything received to DIR/take.csv, the streamed poses to DIR/live.bvh and, at the end, the take's solve with the subject (motion.bvh, calibration.json, character.glb, report.html).
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Frame rate of the input in frames per second (the time of a frame that comes without one, the BVH's Frame Time).
    #[arg(long, value_name = "FPS", default_value_t = 120.0)]
    pub fps: f64,
    /// Seconds without a frame before the status line says the sender paused.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.5)]
    pub pause: f64,
    /// Relaxation step cap per frame: a frame that reaches it is flagged, and its state there written.
    #[arg(long, value_name = "N", default_value_t = 1000)]
    pub steps: usize,
    /// Pins the thread that solves the frames to CPU N (e.g. one kept free of other work): it then wakes for each frame on the core whose caches hold the solver.
    #[arg(long, value_name = "N")]
    pub cpu: Option<usize>,
    /// Waits for each frame by polling the input without sleeping: the solving thread keeps its core busy (all of it) and awake, so a frame does not wait for a sleeping core to wake and refill its caches (use with --cpu on a core kept for it).
    #[arg(long)]
    pub busy_poll: bool,
    /// Does not rehearse. By default, when frames come 2 ms or more apart, the last frame's solve is run again on a copy of the session's state 0.3 ms before the next frame is due (the poses unchanged), so that the frame finds the solver in the processor's caches even when other work ran on its core in between.
    #[arg(long)]
    pub no_rehearse: bool,
    /// No health lines on stderr (warnings still print).
    #[arg(long)]
    pub quiet: bool,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum StreamFormat {
    Bvh,
    Jsonl,
}

/// A `vmc://HOST:PORT` address.
fn vmc_addr(s: &str) -> Option<anyhow::Result<SocketAddr>> {
    let rest = s.strip_prefix("vmc://")?;
    Some(rest.parse().map_err(|_| anyhow!("{s}: expected vmc://IP:PORT (e.g. vmc://127.0.0.1:39540)")))
}

/// The `[serials]` table of a mapping file.
fn read_serials(path: &Path) -> anyhow::Result<std::collections::HashMap<String, String>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let doc: toml::Table = text.parse().map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let table = doc
        .get("serials")
        .and_then(|t| t.as_table())
        .ok_or_else(|| anyhow!("{}: expected a [serials] table (serial = \"sensor label\")", path.display()))?;
    table
        .iter()
        .map(|(k, v)| match v.as_str() {
            Some(l) => Ok((k.clone(), l.to_string())),
            None => bail!("{}: serials.{k:?}: expected a sensor label (a string)", path.display()),
        })
        .collect()
}

/// Counters of the health line.
#[derive(Default)]
struct Health {
    frames_in: u64,
    frames_out: u64,
    malformed: u64,
    late: u64,
    refused: u64,
    filled: u64,
    rejected: u64,
    not_converged: u64,
    /// Rehearsals run (None with `--no-rehearse`).
    rehearsed: Option<u64>,
    /// Sample-in to pose-out (µs) of the frames since the last line, and of all.
    recent: Vec<f64>,
    all: Vec<f64>,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut v = v.to_vec();
    if v.is_empty() {
        return f64::NAN;
    }
    bodycal_core::maths::stats::quantile(&mut v, q)
}

impl Health {
    fn line(&mut self) -> String {
        let s = format!(
            "stream: {} frames in, {} out, latency p50 {:.0} us p99 {:.0} us, dropped {} packets ({} malformed, {} late, {} refused), {} samples filled ({} rejected), {} frames at the step cap",
            self.frames_in,
            self.frames_out,
            quantile(&self.recent, 0.5),
            quantile(&self.recent, 0.99),
            self.malformed + self.late + self.refused,
            self.malformed,
            self.late,
            self.refused,
            self.filled,
            self.rejected,
            self.not_converged
        );
        self.recent.clear();
        match self.rehearsed {
            Some(n) => format!("{s}, {n} rehearsals"),
            None => s,
        }
    }
}

/// The outputs of one stream.
struct Outputs {
    stdout: Option<StdoutWriter>,
    format: StreamFormat,
    vmc: Vec<(UdpSocket, SocketAddr)>,
    labels: Vec<String>,
    line: Vec<u8>,
    record: Option<Record>,
}

/// The subject's session and what its poses are written with.
struct Solver {
    subject: Subject,
    report: CalibrationReport,
    session: Session,
    lines: MotionLines,
    rig: vmc::Rig,
    names: Vec<String>,
}

impl Solver {
    fn new(
        subject: Subject,
        report: CalibrationReport,
        fps: f64,
        units: BvhUnits,
        steps: usize,
    ) -> anyhow::Result<Solver> {
        let labels = subject.sensors();
        let mut opts = SessionOptions::default();
        opts.relax.steps = steps.max(1);
        let session = Session::new(subject.clone(), &report, &labels, fps, &opts)?;
        Ok(Solver {
            lines: MotionLines::new(&subject, units),
            rig: vmc::Rig::new(&subject),
            names: bodycal_core::export::arrays::joint_names(&subject),
            session,
            report,
            subject,
        })
    }
}

/// `--calibrate`: the frames of the range-of-motion take so far.
struct Calibrating {
    seconds: f64,
    out: PathBuf,
    template: bodycal_core::subject::template::Template,
    positions: Vec<bodycal_core::maths::Vec3>,
    quats: Vec<[f64; 4]>,
    first: Option<f64>,
}

impl Calibrating {
    /// Adds a frame; the subject once the take's seconds are over.
    fn frame(&mut self, f: &InFrame, time: f64, fps: f64) -> anyhow::Result<Option<(Subject, CalibrationReport)>> {
        self.positions.extend_from_slice(&f.positions);
        self.quats.extend_from_slice(&f.quats);
        let first = *self.first.get_or_insert(time);
        if time - first < self.seconds {
            return Ok(None);
        }
        let t0 = Instant::now();
        let labels = self.template.sensors().iter().map(|s| s.to_string()).collect();
        let take = bodycal_core::take::Take::from_quaternions(
            labels,
            fps,
            std::mem::take(&mut self.positions),
            &std::mem::take(&mut self.quats),
            "the stream's range-of-motion take",
        )?;
        let cal = bodycal_core::calibrate::calibrate(&take, &self.template, &Default::default())?;
        let text = bodycal_core::export::calibration_json::subject_text(&cal)?;
        bodycal_core::io::fs::write_atomic(&self.out, text.as_bytes())?;
        for w in &cal.report.warnings {
            eprintln!("bodycal-rs: warning: {w}");
        }
        eprintln!(
            "stream: calibrated on {} frames ({:.1} s) in {:.2} s: wrote {}; solving from the next frame",
            take.frames,
            time - first,
            t0.elapsed().as_secs_f64(),
            self.out.display()
        );
        Ok(Some((cal.subject, cal.report)))
    }
}

/// `--record`: the received take, and the streamed motion lines.
struct Record {
    dir: PathBuf,
    csv: std::io::BufWriter<std::fs::File>,
    frames: usize,
    bvh: Vec<u8>,
}

impl Record {
    fn new(dir: &Path) -> anyhow::Result<Record> {
        std::fs::create_dir_all(dir).with_context(|| format!("{}", dir.display()))?;
        let path = dir.join("take.csv.partial");
        let file = std::fs::File::create(&path).with_context(|| format!("{}", path.display()))?;
        let mut csv = std::io::BufWriter::new(file);
        writeln!(csv, "frame,time,sensor,x,y,z,qw,qx,qy,qz")?;
        Ok(Record { dir: dir.to_path_buf(), csv, frames: 0, bvh: Vec::new() })
    }

    /// The frame as received, every subject sensor (empty fields: missing);
    /// numbers in their shortest exact form, so the take reads back as sent.
    fn frame(&mut self, f: &InFrame, time: f64, labels: &[String]) -> std::io::Result<()> {
        let k = self.frames;
        for (i, l) in labels.iter().enumerate() {
            let (p, q) = (f.positions[i], f.quats[i]);
            if p.is_finite() && q.iter().all(|c| c.is_finite()) {
                writeln!(self.csv, "{k},{time},{l},{},{},{},{},{},{},{}", p.x, p.y, p.z, q[0], q[1], q[2], q[3])?;
            } else {
                writeln!(self.csv, "{k},{time},{l},,,,,,,")?;
            }
        }
        self.frames += 1;
        Ok(())
    }
}

impl Outputs {
    fn pose(&mut self, pose: &Pose, lines: &mut MotionLines, rig: &vmc::Rig, names: &[String]) -> anyhow::Result<()> {
        if !pose.solved {
            return Ok(());
        }
        self.line.clear();
        lines.line(&pose.segments, &mut self.line);
        if let Some(r) = &mut self.record {
            r.bvh.extend_from_slice(&self.line);
        }
        if let Some(out) = &self.stdout {
            match self.format {
                StreamFormat::Bvh => out.send(self.line.clone())?,
                StreamFormat::Jsonl => {
                    let v3 = |v: &bodycal_core::maths::Vec3| [v.x, v.y, v.z];
                    let labels = |s: &[usize]| s.iter().map(|&i| self.labels[i].clone()).collect::<Vec<_>>();
                    let j = serde_json::json!({
                        "frame": pose.frame,
                        "time": pose.time,
                        "root_translation": v3(&pose.root_translation),
                        "joints": names,
                        "joint_positions": pose.joint_positions.iter().map(v3).collect::<Vec<_>>(),
                        "local_rotations": pose.local_rotations.iter().map(|q| [q.w, q.x, q.y, q.z]).collect::<Vec<_>>(),
                        "gaps": pose.gaps,
                        "steps": pose.steps,
                        "chain_steps": pose.chain_steps,
                        "filled": labels(&pose.filled),
                        "rejected": labels(&pose.rejected),
                        "not_converged": pose.not_converged,
                    });
                    let mut bytes = serde_json::to_vec(&j)?;
                    bytes.push(b'\n');
                    out.send(bytes)?;
                }
            }
        }
        if !self.vmc.is_empty() {
            let bytes = rig.bundle(&pose.segments, pose.time);
            for (sock, to) in &self.vmc {
                // a receiver that is not (yet) listening is no reason to stop
                let _ = sock.send_to(&bytes, to);
            }
        }
        Ok(())
    }
}

/// stdout, written by a thread of its own: a reader that is slow, or
/// pauses, never holds up the stream (whose sockets would overflow).
struct StdoutWriter {
    tx: std::sync::mpsc::Sender<Vec<u8>>,
    thread: std::thread::JoinHandle<std::io::Result<()>>,
}

impl StdoutWriter {
    fn new() -> StdoutWriter {
        let (tx, rx) = std::sync::mpsc::channel::<Vec<u8>>();
        let thread = std::thread::spawn(move || {
            let mut out = std::io::BufWriter::new(std::io::stdout().lock());
            while let Ok(b) = rx.recv() {
                out.write_all(&b)?;
                // flushed whenever it has caught up: a line as soon as it is solved
                while let Ok(b) = rx.try_recv() {
                    out.write_all(&b)?;
                }
                out.flush()?;
            }
            out.flush()
        });
        StdoutWriter { tx, thread }
    }

    fn send(&self, bytes: Vec<u8>) -> anyhow::Result<()> {
        self.tx.send(bytes).map_err(|_| anyhow!("stdout was closed"))
    }

    fn finish(self) -> anyhow::Result<()> {
        drop(self.tx);
        match self.thread.join() {
            Ok(r) => r.context("writing stdout"),
            Err(_) => bail!("the stdout writer failed"),
        }
    }
}

pub fn run(a: StreamArgs) -> anyhow::Result<()> {
    if let Err(e) = bodycal_core::options::check_range("fps", a.fps, 1e-2, false, 1e5, " frames per second") {
        bail!("{}", e.message_for(bodycal_core::error::Caller::Cli));
    }
    let cpu = a.cpu.map(|c| crate::affinity::check(c, "--cpu")).transpose()?;
    let units = a.bvh_units;
    // a subject now, or the template of the calibration to come
    let (mut solver, mut calibrating) = match (&a.subject, a.calibrate) {
        (Some(path), _) => {
            let (subject, report) = bodycal_core::subject::file::read(path)?;
            (Some(Solver::new(subject, report, a.fps, units, a.steps)?), None)
        }
        (None, Some(seconds)) => {
            if !(seconds.is_finite() && seconds > 0.0) {
                bail!("--calibrate {seconds}: expected a positive number of seconds");
            }
            let template = match &a.template {
                Some(p) => bodycal_core::subject::template::Template::from_file(p)?,
                None => bodycal_core::subject::template::Template::default_template(),
            };
            let out = a.calibrate_out.clone().expect("clap requires --calibrate-out");
            (None, Some(Calibrating { seconds, out, template, positions: Vec::new(), quats: Vec::new(), first: None }))
        }
        (None, None) => bail!("--subject or --calibrate is needed"),
    };
    let labels: Vec<String> = match (&solver, &calibrating) {
        (Some(s), _) => s.subject.sensors().iter().map(|l| l.to_string()).collect(),
        (None, Some(c)) => c.template.sensors().iter().map(|l| l.to_string()).collect(),
        (None, None) => unreachable!("a subject or a calibration"),
    };
    let serials = a.serials.as_deref().map(read_serials).transpose()?.unwrap_or_default();
    let index = labels.iter().enumerate().map(|(i, l)| (l.clone(), i)).collect();
    let input_labels = Labels { index, serials };
    // outputs first: a bad address is an error before anything is received
    let mut to_stdout = false;
    let mut vmc_out = Vec::new();
    for t in &a.to {
        if t == "stdout" {
            to_stdout = true;
        } else if let Some(addr) = vmc_addr(t) {
            let addr = addr?;
            let local: SocketAddr = if addr.ip().is_loopback() { "127.0.0.1:0" } else { "0.0.0.0:0" }.parse()?;
            let sock = UdpSocket::bind(local).with_context(|| format!("--to {t}: binding a sending socket"))?;
            vmc_out.push((sock, addr));
        } else {
            bail!("--to {t}: expected stdout or vmc://IP:PORT");
        }
    }
    if let (Some(h), Some(s)) = (&a.bvh_header, &solver) {
        bodycal_core::io::fs::write_atomic(h, MotionLines::header(&s.subject, 0, a.fps, units).as_bytes())?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::SeqCst)).context("installing the Ctrl-C handler")?;
    }
    let mut source = if a.from == "stdin" {
        let (tx, rx) = std::sync::mpsc::channel();
        stream_input::stdin(input_labels, stop.clone(), tx);
        Source::Channel(rx)
    } else if let Some(addr) = vmc_addr(&a.from) {
        let addr = addr?;
        let socket = UdpSocket::bind(addr).with_context(|| format!("--from {}: binding", a.from))?;
        if !addr.ip().is_loopback() && a.allow.is_empty() {
            eprintln!("bodycal-rs: warning: --from {}: no --allow: only loopback senders are taken", a.from);
        }
        Source::Vmc(Box::new(stream_input::Vmc::new(socket, input_labels, Allow(a.allow.clone()))))
    } else {
        bail!("--from {}: expected stdin or vmc://IP:PORT", a.from);
    };
    let record = a.record.as_deref().map(Record::new).transpose()?;
    let mut out = Outputs {
        stdout: to_stdout.then(StdoutWriter::new),
        format: a.format,
        vmc: vmc_out,
        labels: labels.clone(),
        line: Vec::new(),
        record,
    };
    if let Some(cpu) = cpu {
        // this thread only: the input, record and calibration threads were
        // started before it and keep every CPU
        rayon::join(|| (), || ());
        crate::affinity::pin(cpu, "--cpu")?;
    }
    let mut health = Health { rehearsed: (!a.no_rehearse).then_some(0), ..Default::default() };
    let (mut last_line, mut last_frame) = (Instant::now(), None::<Instant>);
    let mut paused = false;
    let mut failure = None;
    let mut rehearsal = crate::rehearsal::Rehearsal::default();
    loop {
        // after Ctrl-C, what was received before it is still solved and
        // written (a packet still in the socket is not received)
        let stopping = stop.load(Ordering::SeqCst);
        let wait = match rehearsal.due() {
            _ if stopping => Duration::ZERO,
            Some(t) => t.saturating_duration_since(Instant::now()).min(Duration::from_millis(50)),
            None => Duration::from_millis(50),
        };
        let event = source.next(wait, a.busy_poll);
        if stopping && event.is_none() {
            break;
        }
        match event {
            None => {}
            Some(Event::Frame(f)) => {
                health.frames_in += 1;
                if paused && !a.quiet {
                    let gap = last_frame.map_or(0.0, |t| t.elapsed().as_secs_f64());
                    eprintln!("stream: frames again after {gap:.1} s");
                }
                paused = false;
                last_frame = Some(Instant::now());
                let time = f.time.unwrap_or((health.frames_in - 1) as f64 / a.fps);
                if let Some(r) = &mut out.record {
                    r.frame(&f, time, &labels)?;
                }
                if let Some(c) = &mut calibrating {
                    if let Some((subject, report)) = c.frame(&f, time, a.fps)? {
                        if let Some(h) = &a.bvh_header {
                            let text = MotionLines::header(&subject, 0, a.fps, units);
                            bodycal_core::io::fs::write_atomic(h, text.as_bytes())?;
                        }
                        solver = Some(Solver::new(subject, report, a.fps, units, a.steps)?);
                        calibrating = None;
                    }
                } else if let Some(Solver { session, lines, rig, names, .. }) = &mut solver {
                    let pose = session.push_quaternions(&f.positions, &f.quats, Some(time))?;
                    health.filled += pose.filled.len() as u64;
                    health.rejected += pose.rejected.len() as u64;
                    health.not_converged += u64::from(pose.not_converged);
                    out.pose(pose, lines, rig, names)?;
                    if pose.solved {
                        health.frames_out += 1;
                    }
                }
                let us = f.received.elapsed().as_secs_f64() * 1e6;
                health.recent.push(us);
                health.all.push(us);
                if !a.no_rehearse {
                    rehearsal.frame(f.received);
                }
            }
            Some(Event::Malformed(m)) => {
                if health.malformed == 0 {
                    eprintln!("bodycal-rs: warning: {m} (ignored; such packets are counted)");
                }
                health.malformed += 1;
            }
            Some(Event::Late) => health.late += 1,
            Some(Event::Refused(from)) => {
                if health.refused == 0 {
                    eprintln!("bodycal-rs: warning: packets from {from} refused (not --allow'ed)");
                }
                health.refused += 1;
            }
            Some(Event::Unknown(l)) => {
                eprintln!("bodycal-rs: warning: sensor {l:?} is not in the subject's template: ignored")
            }
            Some(Event::End(e)) => {
                failure = e;
                break;
            }
        }
        if rehearsal.take_due(Instant::now()) {
            if let Some(s) = &mut solver {
                s.session.rehearse();
                health.rehearsed = health.rehearsed.map(|n| n + 1);
            }
        }
        if let Some(t) = last_frame {
            if !paused && t.elapsed().as_secs_f64() > a.pause {
                paused = true;
                if !a.quiet {
                    eprintln!("stream: no frame for {:.1} s: the sender paused; holding the last pose", a.pause);
                }
            }
        }
        if last_line.elapsed() >= Duration::from_secs(1) {
            last_line = Instant::now();
            if !a.quiet {
                eprintln!("{}", health.line());
            }
        }
    }
    if let Some(o) = out.stdout.take() {
        o.finish()?;
    }
    if !a.quiet {
        let all = std::mem::take(&mut health.all);
        eprintln!("{}", health.line());
        eprintln!(
            "stream: ended after {} frames; latency p50 {:.0} us, p99 {:.0} us, max {:.0} us",
            health.frames_in,
            quantile(&all, 0.5),
            quantile(&all, 0.99),
            all.iter().copied().fold(0.0, f64::max)
        );
    }
    if let Some(r) = out.record.take() {
        let subject = solver.as_ref().map(|s| (&s.subject, &s.report));
        finish_record(r, subject, a.fps, units, a.quiet)?;
    }
    match failure {
        Some(e) => Err(anyhow!(e)),
        None => Ok(()),
    }
}

/// Closes the recorded take, writes the streamed motion and solves the take
/// with the subject into the directory.
fn finish_record(
    mut r: Record,
    subject: Option<(&Subject, &CalibrationReport)>,
    fps: f64,
    units: BvhUnits,
    quiet: bool,
) -> anyhow::Result<()> {
    r.csv.flush()?;
    drop(r.csv);
    // the recorded take, the streamed motion and the solve's outputs go
    // into the directory as one set
    let set = bodycal_core::export::set::OutputSet::begin(&r.dir)?;
    let staged_take = set.path().join("take.csv");
    let take_path = r.dir.join("take.csv");
    std::fs::rename(r.dir.join("take.csv.partial"), &staged_take)
        .with_context(|| format!("{}", take_path.display()))?;
    let Some((subject, report)) = subject else {
        set.commit()?;
        if !quiet {
            eprintln!("wrote {} ({} frames; the calibration did not end)", take_path.display(), r.frames);
        }
        return Ok(());
    };
    let mut bvh = MotionLines::header(subject, r.frames, fps, units).into_bytes();
    bvh.extend_from_slice(&r.bvh);
    set.write(|stage| bodycal_core::io::fs::write_atomic(&stage.join("live.bvh"), &bvh))?;
    if r.frames > 0 {
        let opts =
            bodycal_core::io::ReadOptions { units: bodycal_core::take::Units::M, fps: Some(fps), ..Default::default() };
        let take = bodycal_core::io::csv::read_csv(&staged_take, &opts)?;
        let sol = bodycal_core::solve::solve_with_subject_owned(
            take,
            subject.clone(),
            report.clone(),
            &bodycal_core::solve::SolveOptions::default(),
            &bodycal_core::solve::NoProgress,
        )?;
        let mut export = bodycal_core::export::ExportOptions { bvh_units: units, ..Default::default() };
        export.character.up = subject.up;
        set.write(|stage| bodycal_core::export::write_files(&sol, &export, stage))?;
    }
    let written = set.commit()?;
    if !quiet {
        eprintln!("wrote {} ({} frames) and {}", take_path.display(), r.frames, r.dir.join("live.bvh").display());
        for p in written.iter().filter(|p| !p.ends_with("take.csv") && !p.ends_with("live.bvh")) {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}
