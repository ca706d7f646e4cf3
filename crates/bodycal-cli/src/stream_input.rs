//! The sources of `bodycal-rs stream`: take CSV rows on stdin, or VMC
//! bundles over UDP, each read on its own thread into frames of samples in
//! the subject's sensor order.

use crate::vmc;
use bodycal_core::maths::Vec3;
use std::collections::HashMap;
use std::io::BufRead;
use std::net::{IpAddr, SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A frame received: the subject's sensors' samples (NaN = absent).
pub struct InFrame {
    pub time: Option<f64>,
    pub positions: Vec<Vec3>,
    pub quats: Vec<[f64; 4]>,
    pub received: Instant,
}

/// What a source tells the stream.
pub enum Event {
    Frame(InFrame),
    /// A packet or row that could not be read (with a message for the first).
    Malformed(String),
    /// A frame older than one already taken.
    Late,
    /// A packet from a sender not allowed.
    Refused(SocketAddr),
    /// A label or serial the subject does not know (sent once per name).
    Unknown(String),
    /// The source ended (end of input), or failed.
    End(Option<String>),
}

/// Labels of the subject's sensors, and the serial -> label map of VMC.
#[derive(Clone)]
pub struct Labels {
    pub index: HashMap<String, usize>,
    pub serials: HashMap<String, String>,
}

impl Labels {
    fn n(&self) -> usize {
        self.index.len()
    }
}

fn empty(n: usize) -> (Vec<Vec3>, Vec<[f64; 4]>) {
    (vec![Vec3::NAN; n], vec![[f64::NAN; 4]; n])
}

/// Reads the take CSV on stdin (`frame,time,sensor,x,y,z,qw,qx,qy,qz`, any
/// column order, metres): a frame is complete when the next frame number
/// starts, or at the end of input.
pub fn stdin(labels: Labels, stop: Arc<AtomicBool>, tx: Sender<Event>) {
    std::thread::spawn(move || {
        let stdin = std::io::stdin();
        let mut lines = stdin.lock().lines().take_while(|_| !stop.load(Ordering::Relaxed));
        let end = read_csv_stream(&mut lines, &labels, &tx).err();
        let _ = tx.send(Event::End(end));
    });
}

const COLUMNS: [&str; 10] = ["frame", "time", "sensor", "x", "y", "z", "qw", "qx", "qy", "qz"];

fn read_csv_stream(
    lines: &mut dyn Iterator<Item = std::io::Result<String>>,
    labels: &Labels,
    tx: &Sender<Event>,
) -> Result<(), String> {
    let header = match lines.next() {
        None => return Ok(()),
        Some(h) => h.map_err(|e| format!("stdin: {e}"))?,
    };
    let names: Vec<String> = header
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(|s| s.trim().trim_matches('"').to_ascii_lowercase())
        .collect();
    let mut col = [0usize; 10];
    for (c, want) in COLUMNS.iter().enumerate() {
        col[c] = names
            .iter()
            .position(|n| n == want)
            .ok_or_else(|| format!("stdin:1: the header lacks the column {want:?} (expected {})", COLUMNS.join(",")))?;
    }
    let n = labels.n();
    let (mut pos, mut quats) = empty(n);
    let (mut current, mut last_done): (Option<i64>, Option<i64>) = (None, None);
    let mut time = None;
    let mut unknown = std::collections::HashSet::new();
    let mut late = false;
    let flush = |pos: &mut Vec<Vec3>, quats: &mut Vec<[f64; 4]>, time: Option<f64>| {
        let (p, q) = (std::mem::replace(pos, vec![Vec3::NAN; n]), std::mem::replace(quats, vec![[f64::NAN; 4]; n]));
        tx.send(Event::Frame(InFrame { time, positions: p, quats: q, received: Instant::now() })).is_ok()
    };
    for (k, line) in lines.enumerate() {
        let line = line.map_err(|e| format!("stdin: {e}"))?;
        let line_no = k + 2;
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |c: usize| -> Option<f64> {
            let s = f.get(col[c])?;
            if s.is_empty() || s.eq_ignore_ascii_case("nan") {
                Some(f64::NAN)
            } else {
                s.parse().ok()
            }
        };
        let frame: Option<i64> = f.get(col[0]).and_then(|s| s.parse().ok());
        let values: Option<Vec<f64>> = [1, 3, 4, 5, 6, 7, 8, 9].iter().map(|&c| num(c)).collect();
        let (Some(frame), Some(v), Some(label), true) = (frame, values, f.get(col[2]), f.len() == names.len()) else {
            let _ = tx.send(Event::Malformed(format!("stdin:{line_no}: not a row of the take CSV: {line:?}")));
            continue;
        };
        if current != Some(frame) {
            // the frame before is complete
            if current.is_some() && !late && !flush(&mut pos, &mut quats, time) {
                return Ok(());
            }
            if current.is_some() && !late {
                last_done = current;
            }
            current = Some(frame);
            late = last_done.is_some_and(|d| frame <= d);
            if late {
                let _ = tx.send(Event::Late);
            }
            time = None;
        }
        if late {
            continue;
        }
        time = Some(v[0]).filter(|t| t.is_finite()).or(time);
        match labels.index.get(*label) {
            Some(&i) => {
                pos[i] = Vec3::new(v[1], v[2], v[3]);
                quats[i] = [v[4], v[5], v[6], v[7]];
            }
            None => {
                if unknown.insert(label.to_string()) {
                    let _ = tx.send(Event::Unknown(label.to_string()));
                }
            }
        }
    }
    if current.is_some() && !late {
        flush(&mut pos, &mut quats, time);
    }
    Ok(())
}

/// Who may send: the addresses given (an IP, or IP:port), else any
/// loopback address.
#[derive(Clone)]
pub struct Allow(pub Vec<String>);

impl Allow {
    fn admits(&self, from: &SocketAddr) -> bool {
        if self.0.is_empty() {
            return from.ip().is_loopback();
        }
        self.0.iter().any(|a| match a.parse::<SocketAddr>() {
            Ok(s) => s == *from,
            Err(_) => a.parse::<IpAddr>().is_ok_and(|ip| ip == from.ip()),
        })
    }
}

/// Receives VMC bundles: a bundle is a frame, late bundles (an earlier time
/// tag, or `/VMC/Ext/T`, than one taken) are dropped. Polled by the stream
/// itself (no thread: a frame's way from the socket to its pose wakes no
/// other thread).
pub struct Vmc {
    socket: UdpSocket,
    labels: Labels,
    allow: Allow,
    buf: Vec<u8>,
    unknown: std::collections::HashSet<String>,
    last_tag: Option<u64>,
    last_t: Option<f64>,
    /// Events of the last packet still to hand out (unknown serials, then its frame).
    queue: std::collections::VecDeque<Event>,
    /// The socket is in non-blocking mode (always on Linux, where [`Vmc::wait`]
    /// waits; else with `--busy-poll`).
    nonblocking: bool,
}

impl Vmc {
    pub fn new(socket: UdpSocket, labels: Labels, allow: Allow) -> Vmc {
        // (the mode is switched once: no system call per frame)
        let nonblocking = cfg!(target_os = "linux") && socket.set_nonblocking(true).is_ok();
        Vmc {
            socket,
            labels,
            allow,
            buf: vec![0u8; 65536],
            unknown: Default::default(),
            last_tag: None,
            last_t: None,
            queue: Default::default(),
            nonblocking,
        }
    }

    /// Waits until a packet can be read or `timeout` has passed: on Linux
    /// with `ppoll`, whose timeout is kept to the microsecond (the socket's
    /// read timeout is rounded up to the kernel's tick, up to 4 ms late, so
    /// a rehearsal planned 0.3 ms before a frame would come after it).
    fn wait(&mut self, timeout: Duration) {
        #[cfg(target_os = "linux")]
        if self.nonblocking {
            use std::os::fd::AsRawFd;
            let mut fd = libc::pollfd { fd: self.socket.as_raw_fd(), events: libc::POLLIN, revents: 0 };
            let ts = libc::timespec {
                tv_sec: timeout.as_secs().min(1 << 30) as libc::time_t,
                tv_nsec: timeout.subsec_nanos() as libc::c_long,
            };
            // SAFETY: one valid pollfd, a valid timespec, no signal mask;
            // the result is only a hint (the read after it does not block)
            unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
            return;
        }
        if self.nonblocking && self.socket.set_nonblocking(false).is_ok() {
            self.nonblocking = false;
        }
        let _ = self.socket.set_read_timeout(Some(timeout.max(Duration::from_micros(1))));
    }

    /// The next event, waiting at most `timeout` for a packet: blocked in
    /// the system, or with `busy` polling the socket without sleeping.
    pub fn next(&mut self, timeout: Duration, busy: bool) -> Option<Event> {
        if let Some(e) = self.queue.pop_front() {
            return Some(e);
        }
        let polled = if busy {
            if !self.nonblocking && self.socket.set_nonblocking(true).is_ok() {
                self.nonblocking = true;
            }
            let end = Instant::now() + timeout;
            loop {
                match self.socket.recv_from(&mut self.buf) {
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock && Instant::now() < end => {
                        std::hint::spin_loop()
                    }
                    r => break r,
                }
            }
        } else {
            self.wait(timeout);
            self.socket.recv_from(&mut self.buf)
        };
        let (len, from) = match polled {
            Ok(r) => r,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                ) =>
            {
                return None
            }
            Err(e) => return Some(Event::End(Some(format!("receiving: {e}")))),
        };
        let received = Instant::now();
        if !self.allow.admits(&from) {
            return Some(Event::Refused(from));
        }
        let frame = match vmc::decode(&self.buf[..len]) {
            vmc::Decoded::Frame(f) => f,
            vmc::Decoded::Malformed => {
                return Some(Event::Malformed(format!("{from}: a packet of {len} bytes is no OSC bundle")))
            }
            vmc::Decoded::Unbundled => {
                return Some(Event::Malformed(format!("{from}: a tracker message outside a bundle")))
            }
        };
        if frame.samples.is_empty() {
            return None;
        }
        let late = match (frame.timetag, self.last_tag, frame.time, self.last_t) {
            (Some(t), Some(l), _, _) => t <= l,
            (None, _, Some(t), Some(l)) => t <= l,
            _ => false,
        };
        if late {
            return Some(Event::Late);
        }
        self.last_tag = frame.timetag.or(self.last_tag);
        self.last_t = frame.time.or(self.last_t);
        let (mut positions, mut quats) = empty(self.labels.n());
        for s in frame.samples {
            let label = self.labels.serials.get(&s.serial).unwrap_or(&s.serial);
            match self.labels.index.get(label) {
                Some(&i) => {
                    positions[i] = s.position;
                    quats[i] = s.wxyz;
                }
                None => {
                    if self.unknown.insert(s.serial.clone()) {
                        self.queue.push_back(Event::Unknown(s.serial.clone()));
                    }
                }
            }
        }
        self.queue.push_back(Event::Frame(InFrame { time: frame.time, positions, quats, received }));
        self.queue.pop_front()
    }
}

/// Where a stream's events come from.
pub enum Source {
    /// A reading thread's channel (stdin).
    Channel(Receiver<Event>),
    Vmc(Box<Vmc>),
}

impl Source {
    /// The next event, waiting at most `timeout` (`busy`: polling without
    /// sleeping).
    pub fn next(&mut self, timeout: Duration, busy: bool) -> Option<Event> {
        match self {
            Source::Channel(rx) if busy => {
                let end = Instant::now() + timeout;
                loop {
                    match rx.try_recv() {
                        Ok(e) => return Some(e),
                        Err(std::sync::mpsc::TryRecvError::Disconnected) => return Some(Event::End(None)),
                        Err(std::sync::mpsc::TryRecvError::Empty) if Instant::now() < end => std::hint::spin_loop(),
                        Err(std::sync::mpsc::TryRecvError::Empty) => return None,
                    }
                }
            }
            Source::Channel(rx) => match rx.recv_timeout(timeout) {
                Ok(e) => Some(e),
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => None,
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Some(Event::End(None)),
            },
            Source::Vmc(v) => v.next(timeout, busy),
        }
    }
}
