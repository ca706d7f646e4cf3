//! `DIR/markers.trc` (`--export trc`): the virtual markers
//! ([`crate::export::markers`]) as a TRC file, the marker format of OpenSim's
//! Scale and Inverse Kinematics tools (docs/formats.md, "markers.trc and
//! markers.c3d"): tab-separated, `Frame#` and `Time` then `X Y Z` per
//! marker, 6 decimals; a missing marker is three empty fields. Every data
//! row ends with a tab: OpenSim's reader drops a row's last field when it is
//! empty, and the trailing tab keeps a missing last marker's three fields.

use crate::error::Result;
use crate::export::bvh::push_fixed6;
use crate::export::markers::{virtual_markers, VirtualMarkers};
use crate::export::{Context, ExportOptions, Exporter};
use std::io::Write;
use std::path::Path;

pub struct Trc;

impl Exporter for Trc {
    fn name(&self) -> &'static str {
        "trc"
    }
    fn description(&self) -> &'static str {
        "markers.trc: every joint centre per frame as virtual markers (OpenSim's TRC, the input's units and axes)"
    }
    fn default_on(&self) -> bool {
        false
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["markers.trc"]
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        write(ctx.sol, ctx.options, &dir.join("markers.trc"))
    }
}

/// Writes the virtual markers of `sol` as a TRC file at `path`, atomically.
pub fn write(sol: &crate::solve::Solution, opts: &ExportOptions, path: &Path) -> Result<()> {
    let vm = virtual_markers(sol, &opts.markers);
    let first = opts.markers.input.as_ref().map_or(1, |r| r.first_frame.max(1));
    crate::io::fs::write_atomic_with(path, |w| stream(&vm, first, w))
}

/// Writes the TRC text of `vm`, frames numbered from `first_frame`.
pub fn stream(vm: &VirtualMarkers, first_frame: usize, w: &mut dyn Write) -> std::io::Result<()> {
    let n = vm.n_markers();
    let mut head = String::new();
    let rate = vm.rate;
    head.push_str("PathFileType\t4\t(X/Y/Z)\tmarkers.trc\n");
    head.push_str(
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n",
    );
    head.push_str(&format!(
        "{rate}\t{rate}\t{}\t{n}\t{}\t{rate}\t{first_frame}\t{}\n",
        vm.frames,
        vm.units.name(),
        vm.frames
    ));
    head.push_str("Frame#\tTime");
    for l in &vm.labels {
        head.push_str(&format!("\t{l}\t\t"));
    }
    head.push_str("\n\t");
    for k in 1..=n {
        head.push_str(&format!("\tX{k}\tY{k}\tZ{k}"));
    }
    head.push_str("\n\n");
    w.write_all(head.as_bytes())?;
    let mut line = Vec::with_capacity(n * 36 + 32);
    for f in 0..vm.frames {
        line.clear();
        write!(line, "{}\t", first_frame + f)?;
        push_fixed6(&mut line, f as f64 / rate);
        for p in &vm.points[f * n..(f + 1) * n] {
            for v in [p.x, p.y, p.z] {
                line.push(b'\t');
                if v.is_finite() {
                    push_fixed6(&mut line, v);
                }
            }
        }
        line.extend_from_slice(b"\t\n");
        w.write_all(&line)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::Vec3;
    use crate::take::Units;

    #[test]
    fn header_columns_and_missing_values() {
        let vm = VirtualMarkers {
            labels: vec!["HumanoidRoot".into(), "l_hip".into()],
            descriptions: vec![String::new(); 2],
            units: Units::Mm,
            rate: 120.0,
            frames: 2,
            points: vec![Vec3::new(1.0, 2.0, 3.0), Vec3::new(4.0, 5.0, 6.5), Vec3::NAN, Vec3::new(-1.0, 0.0, 1.0)],
        };
        let mut out = Vec::new();
        stream(&vm, 1, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "PathFileType\t4\t(X/Y/Z)\tmarkers.trc");
        assert_eq!(lines[2], "120\t120\t2\t2\tmm\t120\t1\t2");
        assert_eq!(lines[3], "Frame#\tTime\tHumanoidRoot\t\t\tl_hip\t\t");
        assert_eq!(lines[4], "\t\tX1\tY1\tZ1\tX2\tY2\tZ2");
        assert_eq!(lines[5], "");
        assert_eq!(lines[6], "1\t0.000000\t1.000000\t2.000000\t3.000000\t4.000000\t5.000000\t6.500000\t");
        // a missing marker: three empty fields, the row keeps its columns
        assert_eq!(lines[7], "2\t0.008333\t\t\t\t-1.000000\t0.000000\t1.000000\t");
        assert!(lines.iter().skip(6).all(|l| l.split('\t').count() == 2 + 3 * 2 + 1));
    }
}
