//! Core errors and Rust panics as Python exceptions (an exhaustive `match`,
//! as polars does). The classes live in Python (`bodycal/_errors.py`) so that
//! each can subclass both `BodycalError` and the natural builtin
//! (`ValueError`, `OSError`, `FileNotFoundError`, `RuntimeError`).

use bodycal_core::error::{spell, Caller};
use bodycal_core::Error;
use pyo3::prelude::*;
use std::ffi::CString;

pyo3::import_exception!(bodycal._errors, InvalidInputError);
pyo3::import_exception!(bodycal._errors, InvalidTakeError);
pyo3::import_exception!(bodycal._errors, TemplateError);
pyo3::import_exception!(bodycal._errors, InvalidBvhError);
pyo3::import_exception!(bodycal._errors, BodycalIOError);
pyo3::import_exception!(bodycal._errors, MissingFileError);
pyo3::import_exception!(bodycal._errors, InternalError);
pyo3::import_exception!(bodycal._errors, NotConvergedWarning);

/// `(errno, strerror, filename)` of an I/O error, the arguments `OSError`
/// takes to fill its attributes; `None` without an OS error code.
fn os_args(path: &std::path::Path, e: &std::io::Error) -> Option<(i32, String, String)> {
    let code = e.raw_os_error()?;
    let text = e.to_string();
    let strerror = text.strip_suffix(&format!(" (os error {code})")).unwrap_or(&text).to_string();
    Some((code, strerror, path.display().to_string()))
}

/// The Python exception of a core error.
pub fn to_py(e: Error) -> PyErr {
    let message = e.message_for(Caller::Python);
    match &e {
        Error::NotFound { path, source } => match os_args(path, source) {
            Some(args) => MissingFileError::new_err(args),
            None => MissingFileError::new_err(message),
        },
        Error::Io { path, source } => match os_args(path, source) {
            Some(args) => BodycalIOError::new_err(args),
            None => BodycalIOError::new_err(message),
        },
        Error::InvalidTake { .. } => InvalidTakeError::new_err(message),
        Error::Template { .. } => TemplateError::new_err(message),
        Error::Bvh { .. } => InvalidBvhError::new_err(message),
        Error::InvalidInput(_) | Error::Option { .. } => InvalidInputError::new_err(message),
        Error::Internal(_) => InternalError::new_err(message),
    }
}

/// A Rust panic as `bodycal.InternalError` (never pyo3's `PanicException`,
/// a `BaseException` that `except Exception` would not catch).
pub fn panic_to_py(payload: Box<dyn std::any::Any + Send>) -> PyErr {
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    InternalError::new_err(format!("internal error (a bug in bodycal, please report it): {what}"))
}

/// An error about an argument (an option out of range, a bad name).
pub fn invalid(message: impl Into<String>) -> PyErr {
    InvalidInputError::new_err(message.into())
}

/// An error about take arrays (shape, dtype, labels).
pub fn invalid_take(message: impl Into<String>) -> PyErr {
    InvalidTakeError::new_err(message.into())
}

fn warn_as<T: pyo3::PyTypeInfo>(py: Python<'_>, message: &str) -> PyResult<()> {
    let text = CString::new(spell(message, Caller::Python).replace('\0', " ")).expect("no NUL left");
    PyErr::warn(py, py.get_type::<T>().as_any(), &text, 1)
}

/// The core's warning as its `bodycal.BodycalWarning` subclass (with
/// `kind`, `joint`, `sensor`), attributed to the caller's line (an error
/// when warnings are turned into errors).
pub fn warn(py: Python<'_>, w: &bodycal_core::error::Warning) -> PyResult<()> {
    use bodycal_core::options::Choice;
    let make = py.import("bodycal._errors")?.getattr("_warning")?;
    let message = spell(&w.message, Caller::Python);
    let instance = make.call1((w.kind.name(), message, w.joint.as_deref(), w.sensor.as_deref()))?;
    py.import("warnings")?.call_method1("warn", (instance,))?;
    Ok(())
}

/// `warnings.warn(message, bodycal.NotConvergedWarning)`.
pub fn warn_not_converged(py: Python<'_>, message: &str) -> PyResult<()> {
    warn_as::<NotConvergedWarning>(py, message)
}
