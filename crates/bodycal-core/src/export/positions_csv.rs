//! `DIR/positions.csv` (`--export positions-csv`): the final skeleton's joint
//! centres per frame as one long table, `frame,time,joint,x,y,z` (metres, the
//! input's world axes; the joints of the BVH with H-Anim names, the root
//! point as `HumanoidRoot`), for spreadsheets and dataframes
//! (docs/formats.md, "positions.csv").

use crate::error::Result;
use crate::export::{arrays, Context, ExportOptions, Exporter};
use std::path::Path;

pub struct PositionsCsv;

impl Exporter for PositionsCsv {
    fn name(&self) -> &'static str {
        "positions-csv"
    }
    fn description(&self) -> &'static str {
        "positions.csv: every joint centre per frame (frame,time,joint,x,y,z, metres)"
    }
    fn default_on(&self) -> bool {
        false
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["positions.csv"]
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        let sol = ctx.sol;
        let names = arrays::joint_names(&sol.subject);
        crate::io::fs::write_atomic_with(&dir.join("positions.csv"), |w| {
            writeln!(w, "frame,time,joint,x,y,z")?;
            for f in 0..sol.frames {
                let time = f as f64 / sol.fps;
                for (name, p) in names.iter().zip(sol.joint_positions(f)) {
                    writeln!(w, "{f},{time:.6},{name},{:.6},{:.6},{:.6}", p.x, p.y, p.z)?;
                }
            }
            Ok(())
        })
    }
}
