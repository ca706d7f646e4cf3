//! Command-line flags (docs/formats.md "CLI"): one name everywhere, the Python
//! API takes the same names as keyword arguments.

use bodycal_core::analysis::simulate::{NoiseLevel, NoiseTerm, SoftTissueModel};
use bodycal_core::calibrate::{CalibrateOptions, JointFit, Offsets};
use bodycal_core::export::bvh::BvhUnits;
use bodycal_core::options::{Accept, Character, FrameBound, FrameRange, QuaternionOrder, TemplateSource, Up};
use bodycal_core::relax::{RelaxOptions, Solver};
use bodycal_core::take::Units;
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

pub const EXIT_CODES: &str = "Exit codes: 0 outputs written (warnings included), 2 bad input or usage, 3 internal error, 4 outputs written but the verdict is poor (solve/calibrate --strict).\nDiagnostics and progress go to stderr.";

#[derive(Parser, Debug)]
#[command(
    name = "bodycal-rs",
    version,
    about = "Automatic body calibration for motion capture: sensor poses in, bone lengths, joint angles (BVH) out.",
    after_help = EXIT_CODES
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// All steps on a take: step 1 (joint vectors), relaxation, joining; writes DIR/motion.bvh, calibration.json, character.glb and report.html.
    #[command(after_help = EXIT_CODES)]
    Solve(SolveArgs),
    /// Step 1 only: the subject's calibration (joint vectors, bone lengths) as JSON.
    #[command(after_help = EXIT_CODES)]
    Calibrate(CalibrateArgs),
    /// A take with known truth: the 17 default sensors strapped onto real BVH motion(s).
    #[command(after_help = EXIT_CODES)]
    Simulate(SimulateArgs),
    /// Prints the default skeleton template (TOML) to edit and pass with --template; with --auto TAKE, the template inferred from a take.
    #[command(after_help = EXIT_CODES)]
    Template(TemplateArgs),
    /// Summarises a take: frames, rate, duration, sensors, missing samples, suspicious units, glitches, steps and cuts; or says whether an output directory holds a complete set.
    #[command(after_help = EXIT_CODES)]
    Info(InfoArgs),
    /// Speed benchmark: the seed's session size (24 707 frames) timed stage by stage beside a plain numpy step 1; prints one table.
    #[command(after_help = EXIT_CODES)]
    Bench(BenchArgs),
    /// Accuracy benchmark: simulates takes from BVH motions at each noise level, solves them and prints per-joint errors (mm) against the truth.
    #[command(after_help = EXIT_CODES)]
    Eval(EvalArgs),
    /// Live: a calibrated subject solved frame by frame as the sensor poses arrive (take CSV rows on stdin, or VMC over UDP), to BVH motion lines or JSON on stdout and/or VMC bones over UDP.
    #[command(after_help = EXIT_CODES)]
    Stream(crate::stream::StreamArgs),
    /// Functional joint centres against anatomical landmarks of a C3D recording: distances, axis offsets, bootstrap intervals; prints markdown tables.
    #[command(after_help = EXIT_CODES)]
    Landmarks(LandmarksArgs),
}

#[derive(Args, Debug)]
pub struct LandmarksArgs {
    /// The C3D recording: the template's marker clusters and the landmark markers.
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// Skeleton template (TOML) whose marker clusters are the sensors.
    #[arg(long, value_name = "FILE")]
    pub template: PathBuf,
    /// A joint and its anatomical centre: the midpoint of two landmark markers (JOINT=A,B) or one marker (JOINT=A); repeatable.
    #[arg(long = "joint", value_name = "JOINT=A[,B]", required = true)]
    pub joints: Vec<String>,
    #[command(flatten)]
    pub read: ReadArgs,
    /// Which axis of the input points up: `auto` finds the axis along which the head and chest sensors sit above the feet and pelvis sensors in most frames (+y when the take does not tell); an explicit axis the take disagrees with is refused (see --accept).
    #[arg(long, value_enum, default_value_t = Up::default(), allow_hyphen_values = true)]
    pub up: Up,
    /// Checks before calibrating to override, comma-separated: `units` (a body spanning less than 0.5 m or more than 3 m), `up` (an explicit --up the take disagrees with).
    #[arg(long, value_name = "CHECK,...", value_enum, value_delimiter = ',')]
    pub accept: Vec<Accept>,
    /// Another trial with the same marker clusters (a static, probing or reconstructed trial) to take the landmarks from that FILE lacks: each as the point fixed in the cluster where it moves least there (at most 2 mm rms).
    #[arg(long, value_name = "C3D")]
    pub landmarks_from: Option<PathBuf>,
    /// Block-bootstrap replicates (one-second blocks, each recalibrated); 0 = no intervals.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub replicates: usize,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Frames of the simulated take.
    #[arg(long, value_name = "N", default_value_t = 24707)]
    pub frames: usize,
    /// Working directory for the take and the outputs, kept afterwards (default: a fresh directory under the system's temporary directory, removed at the end).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Python with numpy for the numpy step 1 beside bodycal's (default: ./.venv/bin/python if present, else python3).
    #[arg(long, value_name = "PYTHON")]
    pub python: Option<PathBuf>,
    /// Frames sampled for comparing the seed's settings with the converged minimum.
    #[arg(long, value_name = "N", default_value_t = 100)]
    pub sample: usize,
    /// Repeats of each timing (the best is reported).
    #[arg(long, value_name = "N", default_value_t = 3)]
    pub repeats: usize,
    /// The live session instead: per-frame latency fed at 120 Hz and as fast as possible on one core, and the UDP round trip of `stream` on loopback.
    #[arg(long)]
    pub stream: bool,
    /// With --stream: pin the live session's thread (and the stream child's) to CPU N (`stream --cpu`); default: not pinned.
    #[arg(long, value_name = "N", requires = "stream")]
    pub cpu: Option<usize>,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// BVH motion(s) of one skeleton (concatenated into one take); default: the bundled CMU 131 walks.
    #[arg(value_name = "BVH")]
    pub bvh: Vec<PathBuf>,
    /// Noise levels to run.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = [NoiseLevel::Clean, NoiseLevel::Realistic, NoiseLevel::Hard])]
    pub noise: Vec<NoiseLevel>,
    /// Random seed of the simulation.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Repeat the clips N times (new noise each time) to make a longer take.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub repeat: usize,
    /// Keep only the first N frames of the (repeated) clips: a short take; 0 = all.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub frames: usize,
    /// Print one JSON object per noise level instead of the tables (for scripts such as benchmarks/accuracy_suite.py).
    #[arg(long)]
    pub json: bool,
    /// Metres per BVH unit (CMU: 0.056444).
    #[arg(long, value_name = "M", default_value_t = 0.056444)]
    pub bvh_scale: f64,
    /// Amplitude (degrees) of a sternoclavicular motion added to the clavicles (slow elevation and protraction), so that clavicle lengths can be observed; 0 keeps the motion as recorded (CMU's clavicles never move).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub shrug: f64,
    /// Another body on the same motion: each bone pair's length scaled by exp(SD z), each side by 20 % of that spread more (z standard normal, drawn from --seed); 0 keeps the skeleton as recorded (docs/formats.md "Simulation": bodies).
    #[arg(long, value_name = "SD", default_value_t = 0.0)]
    pub proportions: f64,
    /// Noise terms to leave out of the level's model (white, drift, soft-tissue, missing, glitches; comma-separated): the same take without them, every other draw the same (docs/formats.md "Simulation"), to see what a term costs.
    #[arg(long, value_enum, value_name = "TERM", value_delimiter = ',')]
    pub without: Vec<NoiseTerm>,
    /// How the soft-tissue artefact follows the motion: `proximal` (the data contract's), `distal`, `both` (both neighbouring joints, nonlinear), `literature` (both joints, amplitudes per segment, the thigh's largest) or `wobble` (the contract's and a wobbling mass that rings after the segment accelerates); docs/formats.md "Simulation".
    #[arg(long, value_enum, default_value_t = SoftTissueModel::default())]
    pub soft_tissue_model: SoftTissueModel,
    /// Relaxation step cap per frame.
    #[arg(long, value_name = "N", default_value_t = RelaxOptions::default().steps)]
    pub steps: usize,
    /// Relaxation tolerance (mm).
    #[arg(long, value_name = "MM", default_value_t = RelaxOptions::default().tolerance * 1e3, alias = "tolerance")]
    pub tolerance_mm: f64,
    /// What bodycal's step 1 minimises (the seed's plain fit beside it always uses squares).
    #[arg(long, value_enum, default_value_t = JointFit::default())]
    pub joint_fit: JointFit,
    /// Bones measured on the subject, by segment (comma-separated, e.g. `l_forearm,r_forearm`): step 1 is given each one's true length plus a normal error of --measured-sd (as `solve --bone-lengths` would be with a tape's measurement), to see what measuring the bones a take cannot measure buys.
    #[arg(long, value_name = "SEGMENT,...", value_delimiter = ',')]
    pub measured_bones: Vec<String>,
    /// The measurement error of --measured-bones (mm, standard deviation; drawn from --seed).
    #[arg(long, value_name = "MM", default_value_t = 5.0)]
    pub measured_sd: f64,
    /// Worker threads.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Args, Debug, Clone)]
pub struct InputArgs {
    /// Skeleton template (TOML), or `auto` to infer the tree from the take; default: the built-in 17-sensor layout (see `bodycal-rs template`).
    #[arg(long, value_name = "FILE|auto")]
    pub template: Option<TemplateSource>,
    #[command(flatten)]
    pub read: ReadArgs,
    #[command(flatten)]
    pub range: RangeArgs,
    /// Which axis of the input points up (the BVH keeps the input axes): `auto` finds the axis along which the head and chest sensors sit above the feet and pelvis sensors in most frames, printed and kept in calibration.json's `up` (+y when the take does not tell); an explicit axis the take disagrees with is refused (see --accept).
    #[arg(long, value_enum, default_value_t = Up::default(), allow_hyphen_values = true)]
    pub up: Up,
    /// Checks before calibrating to override, comma-separated: `units` (a body spanning less than 0.5 m or more than 3 m in the given --units), `up` (an explicit --up the take disagrees with).
    #[arg(long, value_name = "CHECK,...", value_enum, value_delimiter = ',')]
    pub accept: Vec<Accept>,
    /// Worker threads (default: all cores; RAYON_NUM_THREADS is respected when this flag is absent).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress and no summary on stderr (errors and warnings still print).
    #[arg(long)]
    pub quiet: bool,
    /// Progress display on stderr: bars (only on a terminal), one JSON object per line, or none.
    #[arg(long, value_enum, default_value_t = ProgressArg::Bar)]
    pub progress: ProgressArg,
}

#[derive(Args, Debug, Clone)]
pub struct Step1Args {
    /// Step 1 uses every N-th frame (neighbouring frames are nearly identical); 1 = all frames.
    #[arg(long, value_name = "N", default_value_t = CalibrateOptions::default().stride)]
    pub stride: usize,
    /// Step 1 skips frames whose relative rotation at a joint moved less than DEG degrees since the last frame used; 0 = off.
    #[arg(long, value_name = "DEG", default_value_t = CalibrateOptions::default().min_rotation_deg)]
    pub min_rotation: f64,
    /// Frame whose pose defines the rest T-pose's segment frames (default: the frame closest to a T-pose).
    #[arg(long, value_name = "N")]
    pub tpose_frame: Option<usize>,
    /// Step 1 takes every sensor as rigid on its bone: no soft-tissue refit (the refit is kept only when it closes the gaps without opening another joint's; with a leaf joint that cannot tell the two apart, e.g. a three-segment arm, this is the safer choice).
    #[arg(long)]
    pub no_soft_tissue: bool,
    /// What step 1's joint fit minimises over the frames: the joint gaps' lengths (robust to sensors sliding on the skin in extreme postures; used when no soft-tissue model is kept, since kept models are refitted by least squares), or their squares throughout (the seed's eq. (6)).
    #[arg(long, value_enum, default_value_t = JointFit::default())]
    pub joint_fit: JointFit,
    /// Whether step 1 first fits each joint a slow offset of its sensors (a tracker's drift, smooth over 2 s) and takes it out of the positions: `auto` does so unless the take is optical (a C3D's marker clusters, a column map with `drift = false`, an NPZ or a take CSV marked `drift_free`: optical positions do not drift), `on` always, `off` never (the positions as recorded); docs/method.md "The sensors' drift, in step 1".
    #[arg(long, value_enum, default_value_t = Offsets::default())]
    pub offsets: Offsets,
    /// Bone lengths measured on the subject, SEGMENT=METRES (comma-separated or repeated; e.g. `l_forearm=0.252`: the bone from the segment's proximal joint to its distal joint, elbow to wrist), for bones the take cannot measure: a hand that only twists (holding a prop) or is held still has its wrist put at this length from the elbow instead of the prior's, and a hip, a shoulder or a sternoclavicular joint held still goes at it from the knee, the elbow or the shoulder; a bone the take measures keeps the take's length (a warning names a measurement over 20 mm from it), and one with a joint placed otherwise (a knee held bent, at its prior) keeps that placement (a warning says so); docs/method.md "How undetermined joints are placed".
    #[arg(long, value_name = "SEGMENT=METRES,...", value_delimiter = ',', value_parser = parse_bone_length)]
    pub bone_lengths: Vec<(String, f64)>,
}

/// `SEGMENT=METRES` of `--bone-lengths`.
fn parse_bone_length(s: &str) -> Result<(String, f64), String> {
    let (name, len) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected SEGMENT=METRES (l_forearm=0.25)"))?;
    let len: f64 = len.trim().parse().map_err(|_| format!("{s:?}: {len:?} is not a length in metres"))?;
    Ok((name.trim().to_string(), len))
}

#[derive(Args, Debug)]
pub struct SolveArgs {
    /// The take: bodycal CSV or NPZ, a C3D marker recording (with --template naming its clusters), a tracker CSV (with --column-map); docs/formats.md. Omit with --demo.
    #[arg(value_name = "TAKE", required_unless_present = "demo")]
    pub take: Option<PathBuf>,
    /// Simulate a take from the bundled CMU motions (131_01-03, realistic noise, seed 1) and solve it; also writes DIR/take.csv and DIR/truth.json.
    #[arg(long, conflicts_with = "take")]
    pub demo: bool,
    /// Output directory (created if needed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// A subject calibrated before (`bodycal-rs calibrate`, or a solve's calibration.json): skip step 1 and reuse its bones and sensor offsets.
    #[arg(long, value_name = "FILE", conflicts_with = "demo")]
    pub subject: Option<PathBuf>,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub step1: Step1Args,
    /// Relaxation step cap per frame.
    #[arg(long, value_name = "N", default_value_t = RelaxOptions::default().steps)]
    pub steps: usize,
    /// Relaxation stops once a frame's end points are estimated within MM millimetres of the minimum.
    #[arg(long, value_name = "MM", default_value_t = RelaxOptions::default().tolerance * 1e3, alias = "tolerance")]
    pub tolerance_mm: f64,
    /// Start every frame from its fixed-joint-vector pose instead of the previous frame's correction.
    #[arg(long)]
    pub cold_start: bool,
    /// Relaxation solver: `newton` (Gauss-Newton on the same forces, a few iterations per frame) or `seed` (the paper's first-order integrator, eqs. 14-19); both reach the same minimum.
    #[arg(long, value_enum, default_value_t = Solver::default())]
    pub solver: Solver,
    /// Joint spring constant k (seed Table 1: 2.5).
    #[arg(long, value_name = "K", default_value_t = RelaxOptions::default().spring)]
    pub spring: f64,
    /// Anchor spring constant (seed Table 1: 0.6).
    #[arg(long, value_name = "K", default_value_t = RelaxOptions::default().anchor)]
    pub anchor: f64,
    /// Units of the BVH's lengths (MotionBuilder reads BVH as centimetres).
    #[arg(long, value_enum, default_value_t = BvhUnits::default())]
    pub bvh_units: BvhUnits,
    /// The character of DIR/character.glb: `default` (a segmented body sized from the bones), `none`, or a glTF humanoid (PATH.glb) to size and animate.
    #[arg(long, value_name = "default|none|PATH.glb", default_value_t = Character::default())]
    pub character: Character,
    /// Bone-name map (TOML: `glTF node name = "H-Anim segment"`) for a character whose bones the built-in table does not know.
    #[arg(long, value_name = "FILE")]
    pub map: Option<PathBuf>,
    /// Frame of the report's skeleton panels (default: the frame with the largest gaps).
    #[arg(long, value_name = "N")]
    pub report_frame: Option<usize>,
    /// More output formats beside the default ones, comma-separated: `positions-csv` (DIR/positions.csv, every joint centre per frame), `trc` and `c3d` (DIR/markers.trc, DIR/markers.c3d: the joint centres as virtual markers), `osim` (DIR/model.osim and DIR/motion.mot: an OpenSim model and its motion), `usd` (DIR/character.usda: the character as UsdSkel).
    #[arg(long, value_name = "FORMAT,...", value_delimiter = ',', value_parser = export_format)]
    pub export: Vec<String>,
    /// The virtual marker files (`--export trc,c3d`) also carry each sensor's origin as a marker (SENSOR_origin).
    #[arg(long)]
    pub markers_sensors: bool,
    /// Exit with code 4 when the calibration's verdict is poor (docs/verdict.md); every output is still written.
    #[arg(long)]
    pub strict: bool,
}

/// A name of an optional export format (the core's registry).
fn export_format(s: &str) -> Result<String, String> {
    let names = bodycal_core::export::optional_names();
    if names.contains(&s) {
        Ok(s.to_string())
    } else {
        Err(format!("expected one of {}", names.join(", ")))
    }
}

#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The take: bodycal CSV or NPZ, a C3D marker recording (with --template naming its clusters), a tracker CSV (with --column-map).
    #[arg(value_name = "TAKE")]
    pub take: PathBuf,
    /// Output file (JSON).
    #[arg(long, value_name = "SUBJECT.json")]
    pub out: PathBuf,
    #[command(flatten)]
    pub input: InputArgs,
    #[command(flatten)]
    pub step1: Step1Args,
    /// Exit with code 4 when the calibration's verdict is poor (docs/verdict.md); every output is still written.
    #[arg(long)]
    pub strict: bool,
}

#[derive(Args, Debug)]
pub struct SimulateArgs {
    /// BVH motion(s) of one skeleton (a naming of docs/formats.md "Simulation": CMU, Daz, 3ds Max Biped, Mixamo, Bandai); several clips are concatenated into one take.
    #[arg(value_name = "BVH", required = true)]
    pub bvh: Vec<PathBuf>,
    /// Output take (.csv or .npz).
    #[arg(long, value_name = "TAKE")]
    pub out: PathBuf,
    /// Output truth (JSON): parameters, mounting, true joint centres per frame, bone lengths.
    #[arg(long, value_name = "TRUTH.json")]
    pub truth: PathBuf,
    /// Noise level (docs/formats.md "Simulation").
    #[arg(long, value_enum, default_value_t = NoiseLevel::Realistic)]
    pub noise: NoiseLevel,
    /// Random seed (the same seed gives the same take).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Metres per BVH unit (CMU: 0.056444).
    #[arg(long, value_name = "M", default_value_t = 0.056444)]
    pub bvh_scale: f64,
    /// Amplitude (degrees) of a sternoclavicular motion added to the clavicles (slow elevation and protraction), so that clavicle lengths can be observed; 0 keeps the motion as recorded (CMU's clavicles never move).
    #[arg(long, value_name = "DEG", default_value_t = 0.0)]
    pub shrug: f64,
    /// Another body on the same motion: each bone pair's length scaled by exp(SD z), each side by 20 % of that spread more (z standard normal, drawn from --seed); 0 keeps the skeleton as recorded (docs/formats.md "Simulation": bodies).
    #[arg(long, value_name = "SD", default_value_t = 0.0)]
    pub proportions: f64,
    /// Noise terms to leave out of the level's model (white, drift, soft-tissue, missing, glitches; comma-separated): the same take without them, every other draw the same (docs/formats.md "Simulation"), to see what a term costs.
    #[arg(long, value_enum, value_name = "TERM", value_delimiter = ',')]
    pub without: Vec<NoiseTerm>,
    /// How the soft-tissue artefact follows the motion: `proximal` (the data contract's), `distal`, `both` (both neighbouring joints, nonlinear), `literature` (both joints, amplitudes per segment, the thigh's largest) or `wobble` (the contract's and a wobbling mass that rings after the segment accelerates); docs/formats.md "Simulation".
    #[arg(long, value_enum, default_value_t = SoftTissueModel::default())]
    pub soft_tissue_model: SoftTissueModel,
    /// No summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct TemplateArgs {
    /// Infer the tree from this take instead (bodycal CSV or NPZ, a tracker CSV with --column-map; pairwise fits, minimum spanning tree).
    #[arg(long, value_name = "TAKE", conflicts_with = "from")]
    pub auto: Option<PathBuf>,
    /// Propose a template for this C3D marker recording: its markers grouped into rigid clusters (label prefixes, distances that vary less than 6 mm), the clusters joined into a tree by the automatic topology; an editable TOML whose comments say what was guessed.
    #[arg(long, value_name = "REC.c3d")]
    pub from: Option<PathBuf>,
    #[command(flatten)]
    pub read: ReadArgs,
    /// Which axis of the input points up (for the rest directions): `auto` as in `solve` (+y when the recording does not tell).
    #[arg(long, value_enum, default_value_t = Up::default(), allow_hyphen_values = true)]
    pub up: Up,
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// The take or recording: bodycal CSV or NPZ; C3D (its markers: labels, rate, units, frames, gaps per marker; with --template, also its clusters as sensors); a tracker CSV with --column-map. Or an output directory of `solve` (is its set of files complete?).
    #[arg(value_name = "TAKE|DIR")]
    pub take: PathBuf,
    /// Skeleton template (TOML) whose clusters turn a C3D's markers into sensors (without it a C3D's markers are listed).
    #[arg(long, value_name = "FILE")]
    pub template: Option<PathBuf>,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// How a take or recording is read (solve, calibrate, info, landmarks).
#[derive(Args, Debug, Clone)]
pub struct ReadArgs {
    /// Units of the take's positions (a C3D file's POINT:UNITS wins; a conflicting value is an error).
    #[arg(long, value_enum, default_value_t = Units::default())]
    pub units: Units,
    /// Frame rate in frames per second, overriding the one derived from the take's time column or the C3D's POINT:RATE.
    #[arg(long, value_name = "FPS")]
    pub fps: Option<f64>,
    /// Column map (TOML) of a wide tracker CSV, or a preset name (`vr-trackers`); C3D files need none.
    #[arg(long, value_name = "FILE|PRESET")]
    pub column_map: Option<PathBuf>,
    /// Order of the quaternion components of a CSV or NPZ take: `wxyz` (scalar first, the format's) or `xyzw` (scalar last: scipy's Rotation.as_quat(), Unity, ROS). Not given: scalar first, and a take whose rotations fit the joints far better scalar last is refused.
    #[arg(long, value_enum, value_name = "ORDER")]
    pub quaternion_order: Option<QuaternionOrder>,
}

#[derive(ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressArg {
    Bar,
    Json,
    None,
}

/// The frames to work on (solve, calibrate): the core's
/// [`FrameRange`], spelled `--start`/`--end`.
#[derive(Args, Debug, Clone, Default)]
pub struct RangeArgs {
    /// First frame to use: a frame number (0 is the first), or a time in seconds with an `s` (`2.5s`, on the take's time axis: its time column, else frame / fps); the frames of --tpose-frame and --report-frame count from it. A range outside the take, empty or reversed is an error.
    #[arg(long, value_name = "FRAME|SECONDSs", value_parser = start_bound, allow_hyphen_values = true)]
    pub start: Option<FrameBound>,
    /// End of the frames to use, exclusive (the frame itself is not used): a frame number, or seconds with an `s` (`--end 10s`); default: the end of the take.
    #[arg(long, value_name = "FRAME|SECONDSs", value_parser = end_bound, allow_hyphen_values = true)]
    pub end: Option<FrameBound>,
}

impl RangeArgs {
    pub fn range(&self) -> FrameRange {
        FrameRange { start: self.start, end: self.end }
    }
}

fn bound(name: &str, s: &str) -> Result<FrameBound, String> {
    use bodycal_core::error::{spell, Caller};
    FrameBound::parse_for(name, s).map_err(|e| spell(&e.to_string(), Caller::Cli))
}

fn start_bound(s: &str) -> Result<FrameBound, String> {
    bound("start", s)
}

fn end_bound(s: &str) -> Result<FrameBound, String> {
    bound("end", s)
}
