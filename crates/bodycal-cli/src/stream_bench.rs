//! `bodycal-rs bench --stream`: the live session on the bench take (24 707
//! frames, 17 sensors, realistic noise): per-frame latency of the solve
//! (sample in, pose out) fed at 120 Hz and as fast as possible on one core,
//! and the UDP round trip of `bodycal-rs stream` on loopback (a tracker
//! bundle sent, its bone bundle received).

use crate::vmc;
use anyhow::{bail, Context};
use bodycal_core::calibrate::{calibrate, CalibrateOptions, Calibration};
use bodycal_core::live::{Session, SessionOptions};
use bodycal_core::maths::quat_from_mat;
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};
use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// How a bench feeds the session: paced at a rate or as fast as possible,
/// the thread sleeping until each frame is due or (`busy`) polling the
/// clock as `stream --busy-poll` polls its input, and rehearsing before
/// each frame as `stream` does (see [`crate::rehearsal`]).
#[derive(Clone, Copy)]
struct Feed {
    rate: Option<f64>,
    busy: bool,
    rehearse: bool,
}

/// Waits until `t`: sleeping, or polling the clock.
fn wait_until(t: Instant, busy: bool) {
    if busy {
        while Instant::now() < t {
            std::hint::spin_loop();
        }
    } else if let Some(wait) = t.checked_duration_since(Instant::now()) {
        std::thread::sleep(wait);
    }
}

/// Per-frame times (µs) of the session's pushes, and whether the frame
/// reached the step cap; the seconds of the whole feed.
fn feed(cal: &Calibration, take: &Take, how: Feed) -> anyhow::Result<(Vec<(f64, bool)>, f64)> {
    let labels: Vec<&str> = take.sensors.iter().map(String::as_str).collect();
    let mut s = Session::new(cal.subject.clone(), &cal.report, &labels, take.fps, &SessionOptions::default())?;
    let n = take.n_sensors();
    let mut out = Vec::with_capacity(take.frames);
    let mut rehearsal = crate::rehearsal::Rehearsal::default();
    let start = Instant::now();
    for f in 0..take.frames {
        if let Some(r) = how.rate {
            let due = start + Duration::from_secs_f64(f as f64 / r);
            if let Some(t) = rehearsal.due().filter(|t| *t < due) {
                wait_until(t, how.busy);
                rehearsal.take_due(t);
                s.rehearse();
            }
            wait_until(due, how.busy);
        }
        let t0 = Instant::now();
        let pose = s.push_take_quats(&take.positions[f * n..(f + 1) * n], &take.quats[f * n..(f + 1) * n], None)?;
        std::hint::black_box(pose.root_translation);
        out.push((t0.elapsed().as_secs_f64() * 1e6, pose.not_converged));
        if how.rehearse {
            rehearsal.frame(t0);
        }
    }
    Ok((out, start.elapsed().as_secs_f64()))
}

fn stats(v: &[f64]) -> (f64, f64, f64) {
    let mut w = v.to_vec();
    let p50 = bodycal_core::maths::stats::quantile(&mut w, 0.5);
    let p99 = bodycal_core::maths::stats::quantile(&mut w, 0.99);
    (p50, p99, v.iter().copied().fold(0.0, f64::max))
}

/// A frame of the take as a VMC sender sends it: one `/VMC/Ext/Tra/Pos`
/// per sensor (Unity axes) and `/VMC/Ext/T`.
pub(crate) fn tracker_bundle(take: &Take, f: usize, time: f64) -> Vec<u8> {
    let mut content = Vec::new();
    for (i, label) in take.sensors.iter().enumerate() {
        if !take.is_valid(f, i) {
            continue;
        }
        let p = vmc::world_to_unity(take.position(f, i));
        let q = vmc::world_rotation_to_unity(quat_from_mat(&take.rotation(f, i)));
        let mut args = vec![OscType::String(label.clone())];
        args.extend([p.x, p.y, p.z, q.x, q.y, q.z, q.w].map(|x| OscType::Float(x as f32)));
        content.push(OscPacket::Message(OscMessage { addr: "/VMC/Ext/Tra/Pos".into(), args }));
    }
    content.push(OscPacket::Message(OscMessage { addr: "/VMC/Ext/T".into(), args: vec![OscType::Float(time as f32)] }));
    let b = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
    rosc::encoder::encode(&b).expect("a bundle of messages encodes")
}

/// Round trips (µs) through a `bodycal-rs stream` child: frames `0..n`,
/// each sent after the reply to the one before and not before its time at
/// `rate` (None: at once); lost replies counted.
fn round_trips(
    take: &Take,
    subject: &std::path::Path,
    n: usize,
    rate: Option<f64>,
    cpu: Option<usize>,
    busy: bool,
    rehearse: bool,
) -> anyhow::Result<(Vec<f64>, usize)> {
    let rx = UdpSocket::bind("127.0.0.1:0")?;
    let tx = UdpSocket::bind("127.0.0.1:0")?;
    let port_in = {
        let probe = UdpSocket::bind("127.0.0.1:0")?;
        probe.local_addr()?.port()
    };
    let exe = std::env::current_exe().context("the bodycal-rs executable")?;
    let mut child = std::process::Command::new(exe)
        .args(["stream", "--quiet", "--subject"])
        .arg(subject)
        .args(["--from", &format!("vmc://127.0.0.1:{port_in}"), "--to", &format!("vmc://{}", rx.local_addr()?)])
        .args(cpu.iter().flat_map(|c| ["--cpu".to_string(), c.to_string()]))
        .args(busy.then_some("--busy-poll"))
        .args((!rehearse).then_some("--no-rehearse"))
        .stdout(std::process::Stdio::null())
        .spawn()
        .context("starting bodycal-rs stream")?;
    let target = format!("127.0.0.1:{port_in}");
    let mut buf = vec![0u8; 65536];
    // until the child listens: frame 0 at ever later times before the take's
    rx.set_read_timeout(Some(Duration::from_millis(100)))?;
    let mut ready = false;
    for k in 0..100 {
        tx.send_to(&tracker_bundle(take, 0, -100.0 + k as f64 * 0.01), &target)?;
        if rx.recv(&mut buf).is_ok() {
            ready = true;
            break;
        }
    }
    if !ready {
        let _ = child.kill();
        bail!("bodycal-rs stream did not answer on loopback");
    }
    // drain the warm-up replies
    rx.set_read_timeout(Some(Duration::from_millis(20)))?;
    while rx.recv(&mut buf).is_ok() {}
    rx.set_read_timeout(Some(Duration::from_millis(200)))?;
    let (mut rtt, mut lost) = (Vec::with_capacity(n), 0);
    let start = Instant::now();
    for f in 0..n.min(take.frames) {
        if let Some(r) = rate {
            let due = start + Duration::from_secs_f64(f as f64 / r);
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        let bytes = tracker_bundle(take, f, f as f64 / take.fps);
        let t0 = Instant::now();
        tx.send_to(&bytes, &target)?;
        match rx.recv(&mut buf) {
            Ok(_) => rtt.push(t0.elapsed().as_secs_f64() * 1e6),
            Err(_) => lost += 1,
        }
    }
    let _ = child.kill();
    let _ = child.wait();
    Ok((rtt, lost))
}

/// `cpu`: the CPU the session's thread (and the stream child's) is pinned
/// to (`stream --cpu`); none: where the scheduler puts them.
pub fn run(frames: usize, cpu: Option<usize>) -> anyhow::Result<()> {
    let cpu = cpu.map(|c| crate::affinity::check(c, "--cpu")).transpose()?;
    let take = crate::bench::take(frames)?;
    eprintln!("bench --stream: {} frames, {} sensors at {} fps", take.frames, take.n_sensors(), take.fps);
    let cal = calibrate(&take, &Template::default_template(), &CalibrateOptions::default())?;
    let dir = std::env::temp_dir().join(format!("bodycal-bench-stream-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let subject = dir.join("subject.json");
    let text = serde_json::to_string_pretty(&bodycal_core::export::calibration_json::subject_json(&cal))?;
    bodycal_core::io::fs::write_atomic(&subject, text.as_bytes())?;
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let result = (|| -> anyhow::Result<()> {
        if let Some(id) = cpu {
            one.install(|| crate::affinity::pin(id, "--cpu"))?;
        }
        let paced = |busy, rehearse| Feed { rate: Some(120.0), busy, rehearse };
        let (fast, secs) = one.install(|| feed(&cal, &take, Feed { rate: None, busy: false, rehearse: false }))?;
        eprintln!("  as fast as possible: {secs:.2} s");
        let mut at120 = Vec::new();
        for (busy, rehearse) in [(false, false), (false, true), (true, false), (true, true)] {
            let (v, _) = one.install(|| feed(&cal, &take, paced(busy, rehearse)))?;
            eprintln!("  fed at 120 Hz, {}: done", if busy { "polling" } else { "sleeping" });
            at120.push(v);
        }
        let n_rt = 2400.min(take.frames);
        let child_cpu = cpu.map(|c| c.id);
        let mut rt = Vec::new();
        for (busy, rehearse) in [(false, true), (false, false), (true, true)] {
            rt.push(round_trips(&take, &subject, n_rt, Some(120.0), child_cpu, busy, rehearse)?);
        }
        let (rtfast, lostfast) = round_trips(&take, &subject, take.frames, None, child_cpu, false, true)?;
        let pinned = cpu.map_or("not pinned".to_string(), |c| format!("pinned to CPU {}", c.id));
        println!("| live session ({} frames, 1 core, {pinned}) | p50 | p99 | max | frames/s |", take.frames);
        println!("|---|---|---|---|---|");
        let row = |name: &str, v: &[f64], fps: String| {
            let (a, b, c) = stats(v);
            println!("| {name} | {a:.1} us | {b:.1} us | {c:.0} us | {fps} |");
        };
        let times =
            |v: &[(f64, bool)], capped: bool| v.iter().filter(|x| !capped || !x.1).map(|x| x.0).collect::<Vec<_>>();
        row("solve, as fast as possible", &times(&fast, false), format!("{:.0}", take.frames as f64 / secs));
        for (v, name) in at120.iter().zip([
            "sleeping between frames, `--no-rehearse`",
            "sleeping between frames, rehearsing (the default)",
            "polling between frames, `--busy-poll --no-rehearse`",
            "polling between frames, rehearsing (`--busy-poll`)",
        ]) {
            row(&format!("solve, fed at 120 Hz, {name}"), &times(v, false), "120".into());
        }
        for ((v, lost), name) in rt.iter().zip(["rehearsing (the default)", "`--no-rehearse`", "`--busy-poll`"]) {
            row(&format!("UDP round trip at 120 Hz, {name} ({n_rt} frames, {lost} lost)"), v, "120".into());
        }
        let total: f64 = rtfast.iter().sum::<f64>() / 1e6;
        row(
            &format!("UDP round trip back to back ({} frames, {lostfast} lost)", take.frames),
            &rtfast,
            format!("{:.0}", rtfast.len() as f64 / total.max(1e-9)),
        );
        let capped: Vec<f64> = fast.iter().filter(|x| x.1).map(|x| x.0).collect();
        let (_, _, others) = stats(&times(&fast, true));
        println!(
            "\n{} frame(s) reach the step cap (as fast as possible: {}); the slowest other frame {others:.0} us",
            capped.len(),
            capped.iter().map(|t| format!("{t:.0} us")).collect::<Vec<_>>().join(", ")
        );
        Ok(())
    })();
    let _ = std::fs::remove_dir_all(&dir);
    result
}
