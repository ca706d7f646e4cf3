//! `simulate` (takes with known truth) and `Truth`.

use crate::arrays::{self, cached, Cached};

use crate::errors::invalid;
use crate::options;
use crate::take::PyTake;
use bodycal_core::analysis::simulate::{self as sim, SimulateOptions, Truth};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The truth of a simulated take (docs/formats.md "Simulation").
///
/// Attributes
/// ----------
/// joints : list of str
///     Names of the true joints, ``Jt`` of them (H-Anim names of the
///     default template, ``"HumanoidRoot"`` first).
/// centres : numpy.ndarray, shape (frames, Jt, 3)
///     True joint centres per frame (m); a new writable copy on every access.
/// bone_lengths : dict of str to float
///     True bone lengths (m) by segment.
/// noise : {"clean", "realistic", "hard"}
/// seed : int
/// fps : float
/// frames : int
/// motions : list of str
///     The BVH clips the take was made from.
/// missing_samples : int
/// glitches : list of tuple of (int, str)
///     Samples replaced by a glitch: (frame, sensor).
#[pyclass(frozen, module = "bodycal", name = "Truth")]
pub struct PyTruth {
    inner: Truth,
    centres: Cached,
}

#[pymethods]
impl PyTruth {
    #[getter]
    fn joints(&self) -> Vec<String> {
        self.inner.joints.clone()
    }
    #[getter]
    fn centres<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.centres, || {
            let data = crate::run_quick(py, || Ok(t.centres.iter().flatten().flatten().copied().collect()))?;
            arrays::output(py, &[t.centres.len(), t.joints.len(), 3], data)
        })
    }
    #[getter]
    fn bone_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in &self.inner.bone_lengths {
            d.set_item(k, v)?;
        }
        Ok(d)
    }
    #[getter]
    fn noise(&self) -> &'static str {
        self.inner.noise.name()
    }
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.fps
    }
    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames
    }
    #[getter]
    fn motions(&self) -> Vec<String> {
        self.inner.motions.clone()
    }
    #[getter]
    fn missing_samples(&self) -> usize {
        self.inner.missing_samples
    }
    #[getter]
    fn glitches(&self) -> Vec<(usize, String)> {
        self.inner.glitches.clone()
    }

    /// Writes the truth file (the same JSON as ``bodycal-rs simulate
    /// --truth``), atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    fn to_json(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let t = &self.inner;
        crate::run(py, None, || t.write(&path))
    }

    /// The truth file's content as a dict (mounting of every sensor, noise
    /// parameters, centres as nested lists, ...).
    ///
    /// Returns
    /// -------
    /// dict
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.inner).map_err(|e| crate::errors::InternalError::new_err(e.to_string()))?;
        arrays::json_to_py(py, &v)
    }

    fn __repr__(&self) -> String {
        format!(
            "Truth(frames={}, joints={}, noise={:?}, seed={})",
            self.inner.frames,
            self.inner.joints.len(),
            self.inner.noise.name(),
            self.inner.seed
        )
    }
}

/// `without=`: `None`, one term's name or a sequence of names.
fn noise_terms(without: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<sim::NoiseTerm>> {
    let Some(w) = without.filter(|w| !w.is_none()) else { return Ok(Vec::new()) };
    let names: Vec<String> = match w.extract::<String>() {
        Ok(one) => vec![one],
        Err(_) => w.extract().map_err(|_| invalid("without: expected a noise term's name or a sequence of names"))?,
    };
    names.iter().map(|t| options::choice(t)).collect()
}

/// A take with known truth: the 17 default sensors strapped onto real BVH
/// motion (``bodycal-rs simulate``), with the mounting and noise model of
/// the data contract.
///
/// Parameters
/// ----------
/// bvh_paths : str or os.PathLike, or a sequence of them
///     BVH motion(s) of one skeleton (a naming of docs/formats.md
///     "Simulation": CMU, Daz, 3ds Max Biped, Mixamo, Bandai); several clips are
///     concatenated into one take (a clip may repeat).
/// noise : {"clean", "realistic", "hard"}, default "realistic"
///     ``--noise``: the noise level.
/// seed : int, default 1
///     ``--seed``: the same seed gives the same take on every version.
/// bvh_scale : float, default 0.056444
///     ``--bvh-scale``: metres per BVH unit (CMU).
/// shrug : float, default 0.0
///     ``--shrug``: amplitude (degrees, 0-45) of a sternoclavicular motion
///     added to the clavicles so that their lengths can be observed.
/// soft_tissue_model : {"proximal", "distal", "both", "literature", "wobble"}, default "proximal"
///     ``--soft-tissue-model``: how the soft-tissue artefact follows the
///     motion (``proximal``: the data contract's).
/// proportions : float, default 0.0
///     ``--proportions``: another body on the same motion, each bone
///     pair's length scaled by ``exp(proportions * z)`` (``z`` standard
///     normal, drawn from ``seed``); 0 keeps the recorded skeleton.
/// without : str or sequence of str, optional
///     ``--without``: noise terms left out of the level's model
///     (``"white"``, ``"drift"``, ``"soft-tissue"``, ``"missing"``,
///     ``"glitches"``); every other draw is the full take's, so the take
///     differs from it by those terms alone.
///
/// Returns
/// -------
/// (Take, Truth)
///     The take (positions ``(frames, 17, 3)`` in metres, rotations
///     ``(frames, 17, 3, 3)``) and its truth (centres ``(frames, Jt, 3)``).
///
/// Raises
/// ------
/// FileNotFoundError
///     (as :class:`bodycal.MissingFileError`) when a BVH file does not exist.
/// bodycal.InvalidBvhError
///     When a BVH cannot be read or has an unknown skeleton.
#[pyfunction]
#[pyo3(signature = (bvh_paths, noise="realistic", seed=1, bvh_scale=0.056444, shrug=0.0, soft_tissue_model="proximal", proportions=0.0, without=None))]
pub fn simulate(
    py: Python<'_>,
    bvh_paths: &Bound<'_, PyAny>,
    noise: &str,
    seed: u64,
    bvh_scale: f64,
    shrug: f64,
    soft_tissue_model: &str,
    proportions: f64,
    without: Option<&Bound<'_, PyAny>>,
) -> PyResult<(PyTake, PyTruth)> {
    let paths: Vec<PathBuf> = match bvh_paths.extract::<PathBuf>() {
        Ok(p) => vec![p],
        Err(_) => bvh_paths
            .extract::<Vec<PathBuf>>()
            .map_err(|_| invalid("bvh_paths: expected a path or a sequence of paths"))?,
    };
    if paths.is_empty() {
        return Err(invalid("bvh_paths: no BVH file given"));
    }
    if !(bvh_scale > 0.0 && bvh_scale.is_finite()) {
        return Err(invalid(format!("bvh_scale must be a positive number, got {bvh_scale}")));
    }
    if !(0.0..=45.0).contains(&shrug) {
        return Err(invalid(format!("shrug must be between 0 and 45 degrees, got {shrug}")));
    }
    let opts = SimulateOptions {
        noise: options::choice(noise)?,
        seed,
        bvh_scale,
        shrug_deg: shrug,
        soft_tissue_model: options::choice(soft_tissue_model)?,
        proportions_sd: proportions,
        without: noise_terms(without)?,
        ..Default::default()
    };
    let (take, truth) = crate::run(py, None, || {
        let motion = sim::read_motions(&paths)?;
        sim::simulate(&motion, &opts)
    })?;
    Ok((PyTake::wrap(take), PyTruth { inner: truth, centres: Cached::new() }))
}
