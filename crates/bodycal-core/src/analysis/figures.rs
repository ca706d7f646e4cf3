//! The figures of the report, computed from a solution before the report
//! is drawn: the seed's Fig. 5 at one frame (the skeleton at each stage),
//! and its Fig. 3 (end errors against the relaxation step, cold and warm
//! start). The bone lengths' spread and stated intervals are the
//! calibration report's ([`crate::calibrate::bootstrap::state_intervals`]).

use crate::maths::Pose;
use crate::relax::Model;
use crate::solve::{join, Solution};
use crate::take::Take;

/// Frames sampled for the Fig. 3 curves.
pub const TRACE_FRAMES: usize = 12;

/// The five states of the seed's Fig. 5 at one frame, as segment-frame world
/// poses: (b) bones at the fixed-joint-vector positions, (c) (b) joined from
/// the root, (d) relaxed, (e) relaxed and joined; (a) the sensors are the
/// prepared take's samples at that frame.
pub struct Stages {
    pub fixed: Vec<Pose>,
    pub fixed_joined: Vec<Pose>,
    pub relaxed: Vec<Pose>,
    pub joined: Vec<Pose>,
}

/// Fig. 3: the sum of the End Sites' distances to their sensors (m) after
/// joining, before the first relaxation step and after each, per sampled
/// frame.
pub struct Traces {
    pub frames: Vec<usize>,
    pub cold: Vec<Vec<f64>>,
    pub warm: Vec<Vec<f64>>,
}

/// Everything the report draws beyond the solution itself.
pub struct ReportFigures {
    /// The frame of the Fig. 5 panels.
    pub frame: usize,
    pub stages: Stages,
    pub traces: Traces,
}

/// The report's figures; `frame` chooses the Fig. 5 frame (default: the
/// frame with the largest gaps after step 1).
pub fn report_figures(sol: &Solution, frame: Option<usize>) -> ReportFigures {
    let frame = panel_frame(sol, frame);
    let model = Model::new(&sol.subject, &sol.options.relax);
    let n = sol.frames;
    let traced: Vec<usize> =
        (0..TRACE_FRAMES).map(|k| 1 + (k * n.saturating_sub(2)) / TRACE_FRAMES.max(1)).filter(|&f| f < n).collect();
    // the frames the figures relax again, as the relaxation saw them (the
    // drift taken out; one pass of the filter): row 0 the panels' frame, then
    // each traced frame after the one before it (a warm start's), frame
    // `traced[k]` at row `2 k + 2`
    let rows: Vec<usize> = std::iter::once(frame).chain(traced.iter().flat_map(|&f| [f - 1, f])).collect();
    let seen = crate::solve::drift::frames_as_relaxed(
        &sol.subject,
        &sol.prepared,
        &sol.report.filled,
        &rows,
        sol.calibration.fps,
    );
    let (stages, traces) = (stages(sol, &model, &seen, frame), traces(sol, &model, &seen, traced));
    ReportFigures { frame, stages, traces }
}

/// The frame of the Fig. 5 panels: `frame` if inside the take, else the
/// frame with the largest gaps after step 1.
pub fn panel_frame(sol: &Solution, frame: Option<usize>) -> usize {
    match frame {
        Some(f) if f < sol.frames => f,
        _ => sol.report.frame_gap_fixed.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).map_or(0, |(f, _)| f),
    }
}

/// Fig. 5's stages at `frame`, which is row 0 of `seen`.
fn stages(sol: &Solution, model: &Model, seen: &Take, frame: usize) -> Stages {
    let cal = &sol.subject;
    let ns = cal.segments.len();
    let mut body = vec![Pose::IDENTITY; ns];
    model.fixed_state(seen, 0, &mut body);
    let mut fixed = vec![Pose::IDENTITY; ns];
    model.segment_poses(&body, &mut fixed);
    let mut fixed_joined = vec![Pose::IDENTITY; ns];
    join::join(cal, &fixed, &mut fixed_joined);
    // the relaxed state is not kept for every frame: relax this one again
    // (from its fixed-joint-vector pose: the same minimum within the tolerance)
    let mut state = body.clone();
    model.relax_frame(&body, &mut state, &mut model.scratch());
    let mut relaxed = vec![Pose::IDENTITY; ns];
    model.segment_poses(&state, &mut relaxed);
    Stages { fixed, fixed_joined, relaxed, joined: sol.joined_frame(frame).to_vec() }
}

/// Fig. 3's traces at `frames`, frame `frames[k]` row `2 k + 2` of `take`
/// (after the frame before it).
fn traces(sol: &Solution, model: &Model, take: &Take, frames: Vec<usize>) -> Traces {
    use rayon::prelude::*;
    let cal = &sol.subject;
    let run = |warm: bool| -> Vec<Vec<f64>> {
        (0..frames.len())
            .into_par_iter()
            .map(|k| {
                let f = 2 * k + 2;
                crate::cancel::check();
                let mut joined = Vec::new();
                let mut end_error = |seg: &[Pose]| -> f64 {
                    joined.resize(seg.len(), Pose::IDENTITY);
                    join::join(cal, seg, &mut joined);
                    join::end_sites(cal, &joined)
                        .into_iter()
                        .filter_map(|(s, p)| cal.segments[s].sensor.map(|i| (p - take.position(f, i)).length()))
                        .sum()
                };
                model.trace(take, f, warm, &mut end_error)
            })
            .collect()
    };
    let (cold, warm) = (run(false), run(true));
    Traces { frames, cold, warm }
}
