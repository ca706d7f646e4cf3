//! `progress=` of the long calls: the core's stages ([`Progress`]) counted
//! by the workers, reported to a Python callable `progress(done, total,
//! stage)` by the calling thread ([`crate::run_watched`]).
//!
//! The workers only add to counters under a lock (once per chunk of frames,
//! a few milliseconds of work): nothing they compute depends on it, so the
//! outputs are bitwise the same with and without a callback, for any number
//! of threads. The callback sees every stage begin (`done == 0`) and end
//! (`done == total`), in order, and counts in between as often as the
//! calling thread looks (every 20 ms).

use bodycal_core::solve::Progress;
use pyo3::prelude::*;
use std::sync::Mutex;

/// A stage as the workers left it.
#[derive(Clone, Debug)]
struct Stage {
    name: String,
    total: u64,
    done: u64,
}

/// The stages of one call, filled by the workers.
#[derive(Default)]
pub struct Watch {
    stages: Mutex<Vec<Stage>>,
}

impl Progress for Watch {
    fn begin(&self, stage: &str, total: u64) {
        let mut s = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        s.push(Stage { name: stage.to_string(), total, done: 0 });
    }
    fn advance(&self, n: u64) {
        let mut s = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(last) = s.last_mut() {
            last.done = (last.done + n).min(last.total);
        }
    }
    fn end(&self) {
        let mut s = self.stages.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(last) = s.last_mut() {
            last.done = last.total;
        }
    }
}

/// What the callback has been told: the stage it is at and its count.
#[derive(Default)]
pub struct Reported {
    /// (index of the stage, done) of the last call; `None` before the first.
    last: Option<(usize, u64)>,
}

impl Reported {
    /// Tells the callback what happened since its last call: the ends of the
    /// stages finished since, the beginning of each new stage, the current
    /// count. `last`: the work is over (every stage is finished).
    pub fn report(&mut self, cb: &Bound<'_, PyAny>, watch: &Watch, last: bool) -> PyResult<()> {
        let stages: Vec<Stage> = watch.stages.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let n = stages.len();
        let call = |s: &Stage, done: u64| cb.call1((done, s.total, s.name.as_str())).map(|_| ());
        // the stage told last and its count (`None`: nothing told yet)
        let (mut at, mut told) = match self.last {
            Some((i, d)) => (i, Some(d)),
            None => (0, None),
        };
        while at < n {
            let s = &stages[at];
            let finished = at + 1 < n || last;
            let now = if finished { s.total } else { s.done };
            if told.is_none() {
                call(s, 0)?;
            }
            // (after the beginning, the stage's count is 0 as told)
            if told.unwrap_or(0) != now {
                call(s, now)?;
            }
            self.last = Some((at, now));
            if !finished {
                break;
            }
            at += 1;
            told = None;
        }
        Ok(())
    }
}

/// `progress=`: `None` or `False` (none), `True` (a tqdm bar,
/// `bodycal._progress.tqdm_progress`), or a callable.
pub fn resolve<'py>(py: Python<'py>, progress: Option<&Bound<'py, PyAny>>) -> PyResult<Option<Bound<'py, PyAny>>> {
    let Some(p) = progress.filter(|p| !p.is_none()) else { return Ok(None) };
    if let Ok(b) = p.cast::<pyo3::types::PyBool>() {
        return if b.is_true() {
            Ok(Some(py.import("bodycal._progress")?.call_method0("tqdm_progress")?))
        } else {
            Ok(None)
        };
    }
    if !p.is_callable() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "progress: expected True (a tqdm bar), False, None or a callable progress(done, total, stage), got {}",
            p.get_type().name()?
        )));
    }
    Ok(Some(p.clone()))
}
