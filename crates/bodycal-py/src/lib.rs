//! `bodycal._core`: the native module of the `bodycal` Python package.
//!
//! A thin layer over `bodycal-core`, one file per core concept: arguments
//! become owned Rust values first ([`arrays`]), the work runs with the GIL
//! released and inside a rayon pool of the requested size ([`run`]), core
//! errors and Rust panics become the Python exception tree of
//! `bodycal._errors` ([`errors`]), and results come back as new numpy arrays.
//! The public face (names, `__all__`, the exception tree) is the Python
//! package `python/bodycal`; the stub `_core.pyi` mirrors this module.

mod arrays;
mod calibration;
mod errors;
mod landmarks;
mod live;
mod motion;
mod options;
mod progress;
mod simulate;
mod take;
mod template;

use pyo3::prelude::*;

/// Runs `work` with the GIL released (other Python threads go on), inside a
/// rayon pool of `threads` workers (`None`: as many as the global pool, all
/// cores or `RAYON_NUM_THREADS`). A core error or a Rust panic comes back as
/// the matching Python exception; a panic never crosses into Python.
///
/// The calling thread waits for the work in slices of [`SIGNAL_POLL`],
/// taking the GIL between them to run Python's signal handlers
/// (`check_signals`): Ctrl-C raises `KeyboardInterrupt` there, the call's
/// [`bodycal_core::cancel::Token`] is set, the core unwinds at its next
/// chunk of work (a few milliseconds) and whatever it made is dropped; the
/// exception the handler raised is the call's outcome.
pub(crate) fn run<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    work: impl FnOnce() -> bodycal_core::Result<T> + Send,
) -> PyResult<T> {
    run_watched(py, threads, None, |_| work())
}

/// [`run`] with a progress callback (`progress=`, [`progress::resolve`]):
/// `work` reports its stages to a [`progress::Watch`], and the calling
/// thread, between its looks at the signals, calls `callback(done, total,
/// stage)` with the GIL held (never from a worker). The callback only reads
/// counts: the work and its results are the same with and without it. An
/// exception raised by the callback stops the work as Ctrl-C does and is the
/// call's outcome.
pub(crate) fn run_watched<T: Send>(
    py: Python<'_>,
    threads: Option<usize>,
    callback: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&dyn bodycal_core::solve::Progress) -> bodycal_core::Result<T> + Send,
) -> PyResult<T> {
    use std::sync::atomic::{AtomicBool, Ordering};
    let watch = progress::Watch::default();
    let mut reported = progress::Reported::default();
    let token: bodycal_core::cancel::Token = std::sync::Arc::new(AtomicBool::new(false));
    let n = threads.unwrap_or_else(rayon::current_num_threads);
    // set by the worker when the work is over, waited for by the caller
    let done = (std::sync::Mutex::new(false), std::sync::Condvar::new());
    let mut interrupt: Option<PyErr> = None;
    let outcome = std::thread::scope(|scope| {
        let worker_token = token.clone();
        let done = &done;
        let watch = &watch;
        let worker = scope.spawn(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                bodycal_core::cancel::set_for_thread(Some(worker_token.clone()));
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .start_handler(move |_| bodycal_core::cancel::set_for_thread(Some(worker_token.clone())))
                    .build();
                match pool {
                    Ok(pool) => pool.install(|| work(watch)),
                    Err(e) => Err(bodycal_core::Error::Internal(format!("cannot start {n} threads: {e}"))),
                }
            }));
            *done.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            done.1.notify_all();
            outcome
        });
        loop {
            let finished = py.detach(|| {
                let over = done.0.lock().unwrap_or_else(|e| e.into_inner());
                let (over, _) =
                    done.1.wait_timeout_while(over, SIGNAL_POLL, |over| !*over).unwrap_or_else(|e| e.into_inner());
                *over
            });
            if finished {
                break;
            }
            if interrupt.is_none() {
                let looked = py.check_signals().and_then(|()| match callback {
                    Some(cb) => reported.report(cb, watch, false),
                    None => Ok(()),
                });
                if let Err(e) = looked {
                    interrupt = Some(e);
                    token.store(true, Ordering::Relaxed);
                }
            }
        }
        worker.join().unwrap_or_else(Err)
    });
    // the stages the work finished, up to their ends
    if let (None, Ok(Ok(_)), Some(cb)) = (&interrupt, &outcome, callback) {
        reported.report(cb, &watch, true)?;
    }
    if let Some(e) = interrupt {
        return Err(e);
    }
    match outcome {
        Ok(result) => result.map_err(errors::to_py),
        Err(payload) => Err(errors::panic_to_py(payload)),
    }
}

/// How long the calling thread of [`run`] waits between looks at Python's
/// signals.
const SIGNAL_POLL: std::time::Duration = std::time::Duration::from_millis(20);

/// [`run`] for short calls (one live frame, an output array's conversion):
/// the GIL released, panics caught, on the global pool, no signal watch and
/// no pool of their own.
pub(crate) fn run_quick<T: Send>(py: Python<'_>, work: impl FnOnce() -> bodycal_core::Result<T> + Send) -> PyResult<T> {
    match py.detach(|| std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))) {
        Ok(result) => result.map_err(errors::to_py),
        Err(payload) => Err(errors::panic_to_py(payload)),
    }
}

/// A text of `bodycal._display` about `obj` (reprs and the HTML tables of
/// Jupyter are written in Python, where they are easy to read and change).
pub(crate) fn display<T>(obj: &Bound<'_, T>, what: &str) -> PyResult<String> {
    obj.py().import("bodycal._display")?.call_method1(what, (obj.as_any(),))?.extract()
}

/// A panic on purpose, to test that panics become `bodycal.InternalError`
/// (private: not part of the API).
#[pyfunction]
fn _panic(py: Python<'_>, message: &str) -> PyResult<()> {
    let message = message.to_string();
    run(py, Some(2), move || -> bodycal_core::Result<()> {
        use rayon::prelude::*;
        // on a worker thread of the pool, as a real bug in the core would be
        (0..4).into_par_iter().for_each(|i| {
            if i == 3 {
                panic!("{message}");
            }
        });
        Ok(())
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<take::PyTake>()?;
    m.add_class::<template::PyTemplate>()?;
    m.add_class::<calibration::PyCalibration>()?;
    m.add_class::<calibration::PyJoint>()?;
    m.add_class::<motion::PyMotion>()?;
    m.add_class::<simulate::PyTruth>()?;
    m.add_class::<live::PySession>()?;
    m.add_class::<live::PyPose>()?;
    m.add_function(wrap_pyfunction!(take::read_take, m)?)?;
    m.add_function(wrap_pyfunction!(take::read_markers, m)?)?;
    m.add_function(wrap_pyfunction!(take::propose_template, m)?)?;
    m.add_function(wrap_pyfunction!(template::default_template, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::load_subject, m)?)?;
    m.add_function(wrap_pyfunction!(motion::solve, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(landmarks::landmarks, m)?)?;
    m.add_function(wrap_pyfunction!(_panic, m)?)?;
    m.add_function(wrap_pyfunction!(calibration::_eq6, m)?)?;
    Ok(())
}
