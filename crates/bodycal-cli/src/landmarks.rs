//! `bodycal-rs landmarks`: functional joint centres against the anatomical
//! landmarks of a C3D recording (`bodycal_core::analysis::landmarks`), as markdown.

use crate::{args, read_options, set_threads, Res};
use anyhow::anyhow;
use bodycal_core::analysis::landmarks::{check_file, CheckOptions, FileCheck, LandmarkPair};
use bodycal_core::calibrate::CalibrateOptions;
use bodycal_core::subject::template::Template;

pub fn run(a: args::LandmarksArgs) -> Res<()> {
    set_threads(a.threads)?;
    let pairs = a
        .joints
        .iter()
        .map(|j| LandmarkPair::parse(j).map_err(|e| anyhow!("--joint {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let template = Template::from_file(&a.template)?;
    let opts = read_options(&a.read)?;
    // the checks before calibrating: the recording's size and its up axis
    let (take, info) = bodycal_core::io::read_recording(&a.file, &opts, &template, a.read.column_map.as_deref())?;
    let up = bodycal_core::calibrate::checks::before_calibration(&take, &template, info.units, a.up, &a.accept)?;
    eprintln!("{}", bodycal_core::error::spell(&up.note, bodycal_core::error::Caller::Cli));
    let base = CalibrateOptions { up: up.vector(), ..Default::default() };
    let FileCheck { report, carried, warnings } = check_file(
        &a.file,
        a.landmarks_from.as_deref(),
        &opts,
        a.read.column_map.as_deref(),
        &template,
        &pairs,
        &base,
        &CheckOptions { replicates: a.replicates, ..Default::default() },
    )?;
    for w in &warnings {
        crate::warn(w);
    }
    print!("{}", report.markdown());
    if let Some(other) = &a.landmarks_from {
        println!(
            "\nLandmarks carried over from {} (points fixed in one cluster there; none = all in the file).\n",
            other.display()
        );
        println!("| landmark | cluster | frames there | scatter there (mm) | cluster shape difference (mm) |");
        println!("|---|---|---|---|---|");
        for c in &carried {
            println!(
                "| {} | {} | {} | {:.2} | {:.2} |",
                c.landmark,
                c.segment,
                c.frames,
                c.scatter * 1e3,
                c.shape_difference * 1e3
            );
        }
    }
    Ok(())
}
