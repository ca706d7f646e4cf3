//! The HTML report (`DIR/report.html`): how good the fit is and where it is
//! weak, self-contained (inline SVG, no network).

use crate::error::Result;
use crate::pipeline::Solution;
use std::path::Path;

#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Frame of the Fig. 5 panels; `None` = the frame with the largest gaps.
    pub frame: Option<usize>,
    /// No report.
    pub skip: bool,
}

/// Writes the report; `Ok(false)` when skipped.
pub fn write(_sol: &Solution, opts: &ReportOptions, _path: &Path) -> Result<bool> {
    if opts.skip {
        return Ok(false);
    }
    // NOTE: not written yet (issue: the report).
    Ok(false)
}
