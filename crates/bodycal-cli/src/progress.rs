//! Progress on stderr: indicatif bars on a terminal, or one JSON object per
//! line (`--progress json`) for GUIs and pipelines.

use bodycal_core::solve::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::{IsTerminal, Write};
use std::sync::Mutex;

pub struct Reporter {
    kind: Kind,
    /// (stage, seconds) of every finished stage, for the timing summary.
    times: Mutex<Vec<(String, f64)>>,
    current: Mutex<Option<(String, std::time::Instant)>>,
}

enum Kind {
    None,
    Bar(Mutex<Option<ProgressBar>>),
    Json(JsonState),
}

/// One lock over the whole state: the count, the decision to print and the
/// printing happen together, so lines from parallel workers come out in
/// increasing order.
pub struct JsonState {
    inner: Mutex<JsonInner>,
}

struct JsonInner {
    stage: String,
    total: u64,
    done: u64,
    last_pct: u64,
}

impl Reporter {
    pub fn new(kind: crate::args::ProgressArg, quiet: bool) -> Reporter {
        use crate::args::ProgressArg;
        let kind = match kind {
            _ if quiet => Kind::None,
            ProgressArg::None => Kind::None,
            ProgressArg::Json => Kind::Json(JsonState {
                inner: Mutex::new(JsonInner { stage: String::new(), total: 0, done: 0, last_pct: u64::MAX }),
            }),
            ProgressArg::Bar if std::io::stderr().is_terminal() => Kind::Bar(Mutex::new(None)),
            ProgressArg::Bar => Kind::None,
        };
        Reporter { kind, times: Mutex::new(Vec::new()), current: Mutex::new(None) }
    }

    /// Seconds spent in each finished stage.
    pub fn times(&self) -> Vec<(String, f64)> {
        self.times.lock().expect("progress lock").clone()
    }
}

fn json_line(stage: &str, done: u64, total: u64, finished: bool) {
    let line = serde_json::json!({"stage": stage, "done": done, "total": total, "finished": finished});
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{line}");
}

impl Progress for Reporter {
    fn begin(&self, stage: &str, total: u64) {
        *self.current.lock().expect("progress lock") = Some((stage.to_string(), std::time::Instant::now()));
        match &self.kind {
            Kind::None => {}
            Kind::Bar(b) => {
                let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
                bar.set_style(
                    ProgressStyle::with_template("{msg:24} {bar:36} {pos}/{len} frames  {per_sec}  ETA {eta}")
                        .expect("valid template"),
                );
                bar.set_message(stage.to_string());
                *b.lock().expect("progress lock") = Some(bar);
            }
            Kind::Json(s) => {
                let mut st = s.inner.lock().expect("progress lock");
                *st = JsonInner { stage: stage.to_string(), total, done: 0, last_pct: u64::MAX };
                json_line(stage, 0, total, false);
            }
        }
    }
    fn advance(&self, n: u64) {
        match &self.kind {
            Kind::None => {}
            Kind::Bar(b) => {
                if let Some(bar) = b.lock().expect("progress lock").as_ref() {
                    bar.inc(n);
                }
            }
            Kind::Json(s) => {
                let mut st = s.inner.lock().expect("progress lock");
                st.done += n;
                let total = st.total.max(1);
                // one line per whole 5 % (and the end)
                let pct = st.done * 20 / total;
                if st.last_pct != pct && st.done < total {
                    st.last_pct = pct;
                    json_line(&st.stage, st.done, total, false);
                }
            }
        }
    }
    fn end(&self) {
        if let Some((stage, t0)) = self.current.lock().expect("progress lock").take() {
            self.times.lock().expect("progress lock").push((stage, t0.elapsed().as_secs_f64()));
        }
        match &self.kind {
            Kind::None => {}
            Kind::Bar(b) => {
                if let Some(bar) = b.lock().expect("progress lock").take() {
                    bar.finish_and_clear();
                }
            }
            Kind::Json(s) => {
                let st = s.inner.lock().expect("progress lock");
                json_line(&st.stage, st.done.min(st.total), st.total, true);
            }
        }
    }
}
