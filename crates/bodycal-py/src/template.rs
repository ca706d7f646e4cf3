//! `Template`: the skeleton template (which sensor sits on which segment).

use crate::errors::to_py;
use bodycal_core::subject::template::{Template, DEFAULT_TOML};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;

/// A skeleton template: segments, the sensor on each, the hierarchy, H-Anim
/// joint names, unsensored chains and the priors for undetermined joints.
///
/// Made by :func:`bodycal.default_template` (the seed's 17-sensor layout) or
/// :meth:`Template.from_toml`; immutable.
///
/// Attributes
/// ----------
/// name : str
///     The template's name (``"seed-17"`` for the default).
/// origin : str
///     Where it came from (a file name, ``"default template"``, ``"<string>"``).
/// segments : list of str
///     Segment names in template order (parents before children; the first
///     is the root).
/// sensors : list of str
///     Sensor labels in segment order (unsensored chain segments omitted).
/// joint_names : list of str
///     Each segment's joint to its parent, in segment order (the root joint
///     ``"HumanoidRoot"`` first): the joint axis ``J`` of
///     :attr:`Motion.joint_positions`.
/// parents : dict of str to str or None
///     Parent segment of each segment (``None`` for the root).
/// chains : list of list of str
///     The unsensored chains (segments from the parent side).
#[pyclass(frozen, module = "bodycal", name = "Template")]
pub struct PyTemplate {
    pub inner: Template,
    text: Option<String>,
}

/// The template behind a `template=` argument: a `Template`, a path (str or
/// `os.PathLike`) or TOML text (a str with a newline); `None` = the default.
pub fn resolve(arg: Option<&Bound<'_, PyAny>>) -> PyResult<Template> {
    match arg {
        None => Ok(Template::default_template()),
        Some(obj) if obj.is_none() => Ok(Template::default_template()),
        Some(obj) => {
            if let Ok(t) = obj.cast::<PyTemplate>() {
                return Ok(t.get().inner.clone());
            }
            Ok(load(obj)?.0)
        }
    }
}

fn load(source: &Bound<'_, PyAny>) -> PyResult<(Template, Option<String>)> {
    if let Ok(s) = source.cast::<PyString>() {
        let text = s.to_str()?;
        if text.contains('\n') {
            let t = Template::from_toml_str(text, "<string>").map_err(to_py)?;
            return Ok((t, Some(text.to_string())));
        }
    }
    let path: PathBuf = source.extract().map_err(|_| {
        crate::errors::invalid(format!(
            "template: expected a Template, a path or TOML text, got {}",
            source.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    let text = std::fs::read_to_string(&path).map_err(|e| to_py(bodycal_core::Error::io(&path, e)))?;
    let t = Template::from_toml_str(&text, &path.display().to_string()).map_err(to_py)?;
    Ok((t, Some(text)))
}

impl PyTemplate {
    pub fn new(inner: Template) -> Self {
        PyTemplate { inner, text: None }
    }

    /// A template with the text it was made from.
    pub fn with_text(inner: Template, text: String) -> Self {
        PyTemplate { inner, text: Some(text) }
    }
}

#[pymethods]
impl PyTemplate {
    /// Parses a template from a TOML file or TOML text.
    ///
    /// Parameters
    /// ----------
    /// source : str or os.PathLike
    ///     A path to a ``.toml`` file, or the TOML text itself (a str that
    ///     contains a newline). ``bodycal-rs template`` prints the default
    ///     template to start from.
    ///
    /// Returns
    /// -------
    /// Template
    ///
    /// Raises
    /// ------
    /// FileNotFoundError
    ///     (as :class:`bodycal.MissingFileError`) when the file does not exist.
    /// bodycal.TemplateError
    ///     When the template is invalid; the message names ``file:line``.
    #[staticmethod]
    fn from_toml(source: &Bound<'_, PyAny>) -> PyResult<PyTemplate> {
        let (inner, text) = load(source)?;
        Ok(PyTemplate { inner, text })
    }

    /// The TOML text the template was read from (the shipped file, with its
    /// comments, for the default template).
    ///
    /// Returns
    /// -------
    /// str
    fn to_toml(&self) -> String {
        match &self.text {
            Some(t) => t.clone(),
            None => DEFAULT_TOML.to_string(),
        }
    }

    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    #[getter]
    fn origin(&self) -> String {
        self.inner.origin.clone()
    }

    #[getter]
    fn segments(&self) -> Vec<String> {
        self.inner.segments.iter().map(|s| s.name.clone()).collect()
    }

    #[getter]
    fn sensors(&self) -> Vec<String> {
        self.inner.sensors().into_iter().map(str::to_string).collect()
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner.segments.iter().map(|s| s.joint.clone()).collect()
    }

    #[getter]
    fn parents<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let t = &self.inner;
        let d = PyDict::new(py);
        for s in &t.segments {
            d.set_item(&s.name, s.parent.map(|p| t.segments[p].name.clone()))?;
        }
        Ok(d)
    }

    #[getter]
    fn chains(&self) -> Vec<Vec<String>> {
        let t = &self.inner;
        t.chains.iter().map(|c| c.segments.iter().map(|&s| t.segments[s].name.clone()).collect()).collect()
    }

    fn __repr__(&self) -> String {
        format!(
            "Template(name={:?}, segments={}, sensors={})",
            self.inner.name,
            self.inner.segments.len(),
            self.inner.sensors().len()
        )
    }
}

/// The built-in template: the seed's 17 magnetic sensors (docs/formats.md), with
/// H-Anim 1.1 joint names and the spine (``l5, l1, t10``) and neck
/// (``c7, c4``) as unsensored chains.
///
/// Returns
/// -------
/// Template
#[pyfunction]
pub fn default_template() -> PyTemplate {
    PyTemplate::new(Template::default_template())
}
