//! `bodycal-rs landmarks`: functional joint centres against the anatomical
//! landmarks of a C3D recording (`bodycal_core::landmarks`), as markdown.

use crate::{args, parse_up, read_options, set_threads, Res};
use anyhow::anyhow;
use bodycal_core::calibration::CalibrateOptions;
use bodycal_core::landmarks::{carry_landmarks, check, standard_fits, CheckOptions, LandmarkPair, Trial};
use bodycal_core::template::Template;

pub fn run(a: args::LandmarksArgs) -> Res<()> {
    set_threads(a.threads)?;
    let pairs = a
        .joints
        .iter()
        .map(|j| LandmarkPair::parse(j).map_err(|e| anyhow!("--joint {e}")))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let template = Template::from_file(&a.template)?;
    let opts = read_options(&a.read)?;
    let (take, rec) = bodycal_core::recording::read_recording(&a.file, &opts, &template, a.read.column_map.as_deref())?;
    let no_markers = |p: &std::path::Path| {
        anyhow!(
            "{}: no marker positions, so no landmarks: `landmarks` needs a C3D recording with the landmark markers",
            p.display()
        )
    };
    let mut markers = rec.markers.clone().ok_or_else(|| no_markers(&a.file))?;
    for w in &take.warnings {
        eprintln!("bodycal-rs: warning: {w}");
    }
    let mut carried = Vec::new();
    if let Some(other) = &a.landmarks_from {
        let (otake, orec) = bodycal_core::recording::read_recording(other, &opts, &template, None)?;
        let omarkers = orec.markers.as_ref().ok_or_else(|| no_markers(other))?;
        let target = Trial { take: &take, markers: &markers, clusters: &rec.clusters };
        let source = Trial { take: &otake, markers: omarkers, clusters: &orec.clusters };
        (markers, carried) = carry_landmarks(target, source, &template, &pairs)?;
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
