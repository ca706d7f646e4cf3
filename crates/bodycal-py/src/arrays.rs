//! numpy in and out. Inputs of any layout (non-contiguous, reversed,
//! Fortran order) and of any real dtype are copied once, in logical (C)
//! order, into owned `f64` data; outputs are new, writable float64 arrays
//! owned by Python (a cached output is kept read-only by its object, and
//! every access hands out a writable copy of it: [`cached`]).
//!
//! Accepted dtypes, as in an NPZ take: float64 and float32 are read
//! directly; float16 and the integer dtypes (int32, uint16, ...) go through
//! `astype(float64)` first. Extended precision (float128), booleans,
//! complex numbers, strings and objects are refused with `InvalidTakeError`.

use crate::errors::invalid_take;
use bodycal_core::maths::{Mat3, Quat, Vec3};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::prelude::*;
use numpy::{PyArrayDescr, PyArrayDyn, PyUntypedArray};
use pyo3::prelude::*;

/// A shape as Python prints a tuple: `(10, 4)`, `(3,)`, `()`.
pub fn shape_str(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => format!("({})", shape.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", ")),
    }
}

/// An input array, copied into C order.
pub struct Array {
    pub shape: Vec<usize>,
    pub data: Vec<f64>,
}

fn copy<T: numpy::Element + Copy + Into<f64>>(a: &Bound<'_, PyArrayDyn<T>>) -> Array {
    let ro = a.readonly();
    let view = ro.as_array();
    let shape = view.shape().to_vec();
    let data = match view.as_slice() {
        Some(s) => s.iter().map(|&x| x.into()).collect(),
        None => view.iter().map(|&x| x.into()).collect(),
    };
    Array { shape, data }
}

/// Reads `obj` (a numpy array or anything `numpy.asarray` takes) as float64.
pub fn read(py: Python<'_>, name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Array> {
    let arr = if obj.is_instance_of::<PyUntypedArray>() {
        obj.clone()
    } else {
        py.import("numpy")?
            .call_method1("asarray", (obj,))
            .map_err(|e| invalid_take(format!("{name}: cannot be read as an array ({e})")))?
    };
    let untyped = arr.cast::<PyUntypedArray>().map_err(|e| invalid_take(format!("{name}: {e}")))?;
    let dtype: Bound<'_, PyArrayDescr> = untyped.dtype();
    if !matches!(dtype.kind(), b'f' | b'i' | b'u') {
        return Err(invalid_take(format!(
            "{name}: dtype {} is not a real number type (expected float64; float32 and integer arrays are converted)",
            dtype.str()?
        )));
    }
    if dtype.kind() == b'f' && dtype.itemsize() > 8 {
        return Err(invalid_take(format!(
            "{name}: dtype {} is not supported (expected float64, float32, float16 or an integer type, as in an NPZ take)",
            dtype.str()?
        )));
    }
    if let Ok(a) = arr.cast::<PyArrayDyn<f64>>() {
        return Ok(copy(a));
    }
    if let Ok(a) = arr.cast::<PyArrayDyn<f32>>() {
        return Ok(copy(a));
    }
    let converted = arr.call_method1("astype", ("float64",))?;
    let a = converted.cast::<PyArrayDyn<f64>>().map_err(|e| invalid_take(format!("{name}: {e}")))?;
    Ok(copy(a))
}

/// Checks `shape` against `expected` (`None` entries are free), naming the
/// axes as `names`: "positions: expected (frames, sensors, 3), got (10, 4)",
/// with the sizes spelled out when all are known ("rotations: expected
/// (frames, sensors, 3, 3) = (10, 4, 3, 3), got (10, 4, 3)").
pub fn expect_shape(name: &str, shape: &[usize], names: &[&str], expected: &[Option<usize>]) -> PyResult<()> {
    let ok = shape.len() == expected.len() && shape.iter().zip(expected).all(|(s, e)| e.is_none_or(|e| e == *s));
    if ok {
        return Ok(());
    }
    let pattern = format!("({})", names.join(", "));
    let resolved = if expected.iter().all(Option::is_some) {
        let dims: Vec<usize> = expected.iter().map(|e| e.unwrap()).collect();
        format!("{pattern} = {}", shape_str(&dims))
    } else {
        pattern
    };
    Err(invalid_take(format!("{name}: expected {resolved}, got {}", shape_str(shape))))
}

/// A new (writable) float64 array of `shape` from C-ordered `data`.
pub fn output<'py>(py: Python<'py>, shape: &[usize], data: Vec<f64>) -> PyResult<Bound<'py, PyAny>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| crate::errors::InternalError::new_err(format!("array shape: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// Marks an array read-only (the cached array an object keeps).
pub fn readonly(arr: &Bound<'_, PyAny>) -> PyResult<()> {
    let kwargs = pyo3::types::PyDict::new(arr.py());
    kwargs.set_item("write", false)?;
    arr.call_method("setflags", (), Some(&kwargs))?;
    Ok(())
}

pub fn vec3s(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

pub fn quats_wxyz(v: &[Quat]) -> Vec<f64> {
    v.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect()
}

/// Row-major `R[i][j]` of each matrix.
pub fn mats_row_major(v: &[Mat3]) -> Vec<f64> {
    v.iter().flat_map(|m| m.transpose().to_cols_array()).collect()
}

/// A small new (writable) 1-d array.
pub fn small<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyAny> {
    numpy::PyArray1::from_slice(py, v).into_any()
}

/// A JSON value as Python objects (through the `json` module, so that the
/// types are exactly those of `json.load`).
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v).map_err(|e| crate::errors::InternalError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A cache of an output array: built from the core's data on first access
/// and kept read-only.
pub type Cached = pyo3::sync::PyOnceLock<Py<PyAny>>;

/// The array of `cell` (built on first access) as a new writable copy: what a
/// caller changes in it changes nothing of the object, and numpy, scipy
/// (whose `Rotation.apply` refuses read-only arrays) and pandas take it as
/// any array (one `memcpy` of the array per access).
pub fn cached<'py>(
    py: Python<'py>,
    cell: &Cached,
    build: impl FnOnce() -> PyResult<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let kept = cell.get_or_try_init(py, || {
        let a = build()?;
        readonly(&a)?;
        Ok::<_, PyErr>(a.unbind())
    })?;
    kept.bind(py).call_method0("copy")
}
