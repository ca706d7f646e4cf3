//! `DIR/markers.c3d` (`--export c3d`): the virtual markers
//! ([`crate::export::markers`]) as a C3D file ([`crate::io::c3d_write`]),
//! after the input's own markers when the input was a C3D recording (the
//! functional joint centres appended to the trial), with a
//! `POINT:DESCRIPTIONS` entry saying what each virtual marker is
//! (docs/formats.md, "markers.trc and markers.c3d").

use crate::error::{Error, Result};
use crate::export::markers::virtual_markers;
use crate::export::{Context, ExportOptions, Exporter};
use crate::io::c3d_write::{check, stream, C3dPoints};
use crate::maths::Vec3;
use std::path::Path;

pub struct C3d;

impl Exporter for C3d {
    fn name(&self) -> &'static str {
        "c3d"
    }
    fn description(&self) -> &'static str {
        "markers.c3d: the joint centres as virtual markers, after a C3D input's own markers"
    }
    fn default_on(&self) -> bool {
        false
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["markers.c3d"]
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        write(ctx.sol, ctx.options, &dir.join("markers.c3d"))
    }
}

/// Writes the virtual markers of `sol` (after a C3D input's markers) as a
/// C3D file at `path`, atomically.
pub fn write(sol: &crate::solve::Solution, options: &ExportOptions, path: &Path) -> Result<()> {
    let opts = &options.markers;
    let vm = virtual_markers(sol, opts);
    let k = 1.0 / opts.units.scale();
    let (mut labels, mut descriptions, mut points, mut residuals) = (vec![], vec![], vec![], vec![]);
    let (mut first_frame, mut scale) = (1, 0.01);
    let input = opts.input.as_deref();
    if let Some(rec) = input {
        if rec.frames != vm.frames {
            return Err(Error::Internal(format!(
                "{}: {} frames, the solved take {}",
                rec.origin, rec.frames, vm.frames
            )));
        }
        labels.extend(rec.labels.iter().cloned());
        descriptions.extend(rec.descriptions.iter().cloned());
        first_frame = rec.first_frame.max(1);
        // the residual's step in the output units
        scale = rec.point_scale * rec.units_scale_to_m / opts.units.scale();
    }
    labels.extend(vm.labels.iter().cloned());
    descriptions.extend(vm.descriptions.iter().cloned());
    let (ni, nv) = (input.map_or(0, |r| r.n_markers()), vm.n_markers());
    for f in 0..vm.frames {
        if let Some(rec) = input {
            points.extend(rec.points[f * ni..(f + 1) * ni].iter().map(|p| *p * k));
            residuals.extend(rec.residuals[f * ni..(f + 1) * ni].iter().map(|r| (*r as f64 * k) as f32));
        }
        points.extend_from_slice(&vm.points[f * nv..(f + 1) * nv]);
        // NOTE: a residual of 0 marks a point computed, not measured
        residuals.extend(vm.points[f * nv..(f + 1) * nv].iter().map(|p: &Vec3| if p.is_finite() { 0.0 } else { -1.0 }));
    }
    let c = C3dPoints {
        labels: &labels,
        descriptions: &descriptions,
        units: opts.units,
        rate: vm.rate,
        first_frame,
        points: &points,
        residuals: &residuals,
        scale,
    };
    check(&c).map_err(|m| Error::InvalidInput(format!("{}: {m}", path.display())))?;
    crate::io::fs::write_atomic_with(path, |w| stream(&c, w))
}
