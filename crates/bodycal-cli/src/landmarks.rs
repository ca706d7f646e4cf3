//! `bodycal-rs landmarks`: functional joint centres against the anatomical
//! landmarks of a C3D recording (`bodycal_core::landmarks`), as markdown.

use crate::{args, parse_up, set_threads, units, Res};
use anyhow::anyhow;
use bodycal_core::calibration::CalibrateOptions;
use bodycal_core::landmarks::{check, standard_fits, CheckOptions, LandmarkPair};
use bodycal_core::take::ReadOptions;
use bodycal_core::template::Template;

pub fn run(a: args::LandmarksArgs) -> Res<()> {
    set_threads(a.threads)?;
    if let Some(fps) = a.fps {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(anyhow!("--fps {fps}: expected a positive number").into());
        }
    }
    let pairs = a
        .joints
        .iter()
        .map(|j| LandmarkPair::parse(j).map_err(|e| anyhow!("--joint {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let template = Template::from_file(&a.template)?;
    let opts = ReadOptions { units: units(a.units), fps: a.fps };
    let (take, rec) = bodycal_core::recording::read_recording(&a.file, &opts, &template, a.column_map.as_deref())?;
    let markers = rec.markers.ok_or_else(|| {
        anyhow!(
            "{}: no marker positions, so no landmarks: `landmarks` needs a C3D recording with the landmark markers",
            a.file.display()
        )
    })?;
    for w in &take.warnings {
        eprintln!("bodycal-rs: warning: {w}");
    }
    let base = CalibrateOptions { up: parse_up(&a.up)?, ..Default::default() };
    let report = check(
        &take,
        &template,
        &markers,
        &pairs,
        &standard_fits(&base),
        &CheckOptions { replicates: a.replicates, ..Default::default() },
    )?;
    print!("{}", report.markdown());
    Ok(())
}
