# Hand-written stub of the native module bodycal._core (crates/bodycal-py),
# checked against the compiled module by `python -m mypy.stubtest bodycal._core`.
# Array shapes: F frames, S sensors, J joints (one per template segment, the
# root first), Jt true joints; quaternions are (w, x, y, z).

import builtins
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

_Path = str | os.PathLike[str]
_Units = Literal["m", "cm", "mm", "in"]
_Up = Literal["auto", "+x", "-x", "+y", "-y", "+z", "-z"]
_Accept = Literal["units", "up"]
_QuatOrder = Literal["wxyz", "xyzw"]
_BvhUnits = Literal["m", "cm"]
_Noise = Literal["clean", "realistic", "hard"]
_SoftTissueModel = Literal["proximal", "distal", "both", "literature", "wobble"]
_NoiseTerm = Literal["white", "drift", "soft-tissue", "missing", "glitches"]
_F64 = NDArray[np.float64]
_Bound = int | float | str
_Progress = bool | Callable[[int, int, str], object] | None

__all__ = [
    "__version__",
    "Take",
    "Template",
    "Calibration",
    "Joint",
    "Motion",
    "Truth",
    "Session",
    "Pose",
    "read_take",
    "read_markers",
    "propose_template",
    "default_template",
    "calibrate",
    "load_subject",
    "solve",
    "simulate",
    "landmarks",
    "_panic",
    "_eq6",
]

__version__: str

@final
class Take:
    def __new__(
        cls,
        positions: ArrayLike,
        rotations: ArrayLike | None = None,
        quaternions: ArrayLike | None = None,
        *,
        sensors: Sequence[str],
        fps: float,
        units: _Units = "m",
        quaternion_order: _QuatOrder | None = None,
        drift_free: bool = False,
    ) -> Take: ...
    @property
    def positions(self) -> _F64:
        """(F, S, 3) sensor positions (m), NaN where missing."""
    @property
    def rotations(self) -> _F64:
        """(F, S, 3, 3) rotation matrices, sensor-local to world, NaN where missing."""
    @property
    def quaternions(self) -> _F64:
        """(F, S, 4) rotations as (w, x, y, z) with w >= 0, NaN where missing."""
    @property
    def valid(self) -> NDArray[np.bool_]:
        """(F, S) True where the sample is present."""
    @property
    def time(self) -> _F64:
        """(F,) time of each frame (s): the file's first time, then 1 / fps per frame."""
    @property
    def sensors(self) -> list[str]: ...
    @property
    def fps(self) -> float: ...
    @property
    def drift_free(self) -> bool:
        """Whether the positions come from a system that does not drift (optical)."""
    @property
    def frames(self) -> int: ...
    @property
    def origin(self) -> str: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def missing_fraction(self) -> float: ...
    def slice(self, start: int, stop: int | None = None) -> Take:
        """Frames start <= frame < stop as a new take."""
    def write(self, path: _Path) -> None:
        """Writes a .csv or .npz take (metres), atomically."""
    def __len__(self) -> int: ...
    def __getitem__(self, index: builtins.slice, /) -> Take:
        """take[a:b]: frames a <= frame < b (negative from the end; step 1 only)."""
    def _repr_html_(self) -> str: ...

@final
class Template:
    @staticmethod
    def from_toml(source: _Path) -> Template:
        """A template from a TOML file or TOML text (a str with a newline)."""
    def to_toml(self) -> str: ...
    @property
    def name(self) -> str: ...
    @property
    def origin(self) -> str: ...
    @property
    def segments(self) -> list[str]: ...
    @property
    def sensors(self) -> list[str]: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def parents(self) -> dict[str, str | None]: ...
    @property
    def chains(self) -> list[list[str]]: ...

@final
class Joint:
    @property
    def name(self) -> str: ...
    @property
    def parent_segment(self) -> str: ...
    @property
    def child_segment(self) -> str: ...
    @property
    def kind(self) -> Literal["ball", "hinge", "fixed"]: ...
    @property
    def placement(self) -> str: ...
    @property
    def rule(
        self,
    ) -> Literal[
        "data",
        "plane_proximal",
        "plane_distal",
        "plane_both",
        "twist_mirror",
        "twist_measured",
        "twist_prior",
        "twist_bounded",
        "twist_sensor",
        "twist_child",
        "hinge_prior",
        "fixed_prior",
        "fixed_mirror",
        "fixed_line",
        "fixed_measured",
        "fixed_between",
        "fixed_extended",
        "fixed_anchored",
        "chain",
    ]:
        """The rule that placed the centre (``rule`` of calibration.json); ``placement`` says it in words."""
    @property
    def in_parent_sensor(self) -> _F64:
        """(3,) the joint in the parent sensor's frame (m), the seed's c_i."""
    @property
    def in_child_sensor(self) -> _F64:
        """(3,) the joint in the child sensor's frame (m), the seed's l_j."""
    @property
    def axis(self) -> _F64 | None:
        """(3,) unit hinge axis in the parent frame; hinges only."""
    @property
    def axis_in_child_sensor(self) -> _F64 | None: ...
    @property
    def singular_values(self) -> _F64 | None:
        """(6,) singular values of Q (seed eq. 6), ascending."""
    @property
    def angles_deg(self) -> _F64 | None:
        """(6,) rms rotation seen by each eigen-direction (degrees)."""
    @property
    def rom_deg(self) -> float | None: ...
    @property
    def noise_deg(self) -> float | None: ...
    @property
    def threshold_deg(self) -> float | None: ...
    @property
    def frames_used(self) -> int | None: ...
    @property
    def rms_gap_ls(self) -> float | None: ...
    @property
    def centre_spread(self) -> float | None: ...
    @property
    def centre_radius95(self) -> float | None:
        """The stated 95 % radius of the centre (m): bootstrap, gap bias and placement rule in quadrature."""

@final
class Calibration:
    @property
    def template(self) -> Template: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def segment_names(self) -> list[str]: ...
    @property
    def joints(self) -> dict[str, Joint]: ...
    @property
    def bone_lengths(self) -> dict[str, float]: ...
    @property
    def length_interval95(self) -> dict[str, tuple[float, float] | None]:
        """Per segment the stated 95 % interval (lo, hi) of its bone length (m), or None."""
    @property
    def length_from(self) -> dict[str, Literal["data", "rule", "prior", "measured", "end_site", "root"] | None]:
        """Per segment where its length came from (docs/formats.md), None for a bone of length 0."""
    @property
    def chain_bone_lengths(self) -> list[float]: ...
    @property
    def reference_frame(self) -> int: ...
    @property
    def prior_scale(self) -> float: ...
    @property
    def up(self) -> _F64: ...
    @property
    def frames(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def verdict(self) -> dict[str, Any]:
        """Whether the calibration can be used: ``"overall"`` and per joint ``"grade"``, ``"reasons"``, ``"advice"``."""
    def fixed_joint_positions(self, take: Take, *, threads: int | None = None) -> _F64:
        """(F, J, 3) joint centres from the fixed joint vectors of step 1 (m), NaN in the chains."""
    def to_json(self, path: _Path) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...
    def _repr_html_(self) -> str: ...

@final
class Motion:
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def frames(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def calibration(self) -> Calibration: ...
    @property
    def time(self) -> _F64:
        """(F,) time of each frame (s), the take's."""
    @property
    def rms_gaps(self) -> list[float | None]:
        """(J,) rms relaxed gap per joint over frames (m), None for the root."""
    def to_dataframe(self, layout: Literal["long", "wide"] = "long") -> Any:
        """pandas.DataFrame: long (frame, time, joint, x, y, z, qw, qx, qy, qz, gap) or wide."""
    def to_xarray(self) -> Any:
        """xarray.Dataset with dims time, joint, axis, component."""
    def _repr_html_(self) -> str: ...
    @property
    def joint_positions(self) -> _F64:
        """(F, J, 3) world joint centres of the joined skeleton (m)."""
    @property
    def local_rotations(self) -> _F64:
        """(F, J, 4) BVH local rotations as (w, x, y, z), signs continuous over frames."""
    @property
    def root_translation(self) -> _F64:
        """(F, 3) the root point (m), the BVH's position channels."""
    @property
    def gaps(self) -> _F64:
        """(F, J) relaxed gap per joint (m), 0 for the root."""
    @property
    def steps(self) -> NDArray[np.int64]:
        """(F,) relaxation steps of the sensored skeleton."""
    @property
    def chain_steps(self) -> NDArray[np.int64]:
        """(F,) relaxation steps of the unsensored chains."""
    @property
    def verdict(self) -> dict[str, Any]:
        """The verdict for this take (its own gaps with ``calibration=``)."""
    @property
    def end_errors(self) -> dict[str, Any]: ...
    def write_bvh(self, path: _Path, bvh_units: _BvhUnits | None = None) -> None: ...
    def write_trc(self, path: _Path) -> None: ...
    def write_c3d(self, path: _Path) -> None: ...
    def write_osim(self, path: _Path, motion: _Path | None = None) -> None: ...
    def write_usd(self, path: _Path) -> None: ...
    def write_outputs(self, dir: _Path) -> list[str]: ...
    def to_json(self, path: _Path) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...
    def __len__(self) -> int: ...

@final
class Truth:
    @property
    def joints(self) -> list[str]: ...
    @property
    def centres(self) -> _F64:
        """(F, Jt, 3) true joint centres (m)."""
    @property
    def bone_lengths(self) -> dict[str, float]: ...
    @property
    def noise(self) -> _Noise: ...
    @property
    def seed(self) -> int: ...
    @property
    def fps(self) -> float: ...
    @property
    def frames(self) -> int: ...
    @property
    def motions(self) -> list[str]: ...
    @property
    def missing_samples(self) -> int: ...
    @property
    def glitches(self) -> list[tuple[int, str]]: ...
    def to_json(self, path: _Path) -> None: ...
    def to_dict(self) -> dict[str, Any]: ...

@final
class Pose:
    @property
    def frame(self) -> int: ...
    @property
    def time(self) -> float: ...
    @property
    def solved(self) -> bool: ...
    @property
    def joint_positions(self) -> _F64:
        """(J, 3) world joint centres (m)."""
    @property
    def local_rotations(self) -> _F64:
        """(J, 4) BVH local rotations (w, x, y, z), signs continuous from the frame before."""
    @property
    def root_translation(self) -> _F64:
        """(3,) the root point (m)."""
    @property
    def gaps(self) -> _F64:
        """(J,) relaxed gap per joint (m), 0 for the root."""
    @property
    def steps(self) -> int: ...
    @property
    def chain_steps(self) -> int: ...
    @property
    def filled(self) -> list[str]: ...
    @property
    def rejected(self) -> list[str]: ...
    @property
    def not_converged(self) -> bool: ...

@final
class Session:
    def __new__(cls, subject: Calibration | _Path, sensors: Sequence[str], fps: float = 120.0) -> Session: ...
    def push(self, positions: ArrayLike, quaternions: ArrayLike, time: float | None = None) -> Pose:
        """Solves the next frame: (S, 3) positions (m) and (S, 4) quaternions (w, x, y, z), NaN = missing."""
    def push_many(
        self, positions: ArrayLike, quaternions: ArrayLike, times: ArrayLike | None = None
    ) -> list[Pose]:
        """push() of every frame of (F, S, 3) positions and (F, S, 4) quaternions, in order."""
    def rehearse(self) -> None:
        """Solves the last frame again on a copy of the state (nothing changes): call it just before the next frame is due."""
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def sensors(self) -> list[str]: ...
    @property
    def frames(self) -> int: ...

def read_take(
    path: _Path,
    units: _Units = "m",
    fps: float | None = None,
    template: Template | _Path | None = None,
    column_map: _Path | None = None,
    quaternion_order: _QuatOrder | None = None,
) -> Take: ...
def read_markers(path: _Path, units: _Units = "m", fps: float | None = None) -> dict[str, Any]: ...
def propose_template(path: _Path, up: _Up = "auto", units: _Units = "m", fps: float | None = None) -> Template: ...
def default_template() -> Template: ...
def calibrate(
    take: Take,
    template: Template | _Path | None = None,
    *,
    up: _Up = "auto",
    accept: Sequence[_Accept] | None = None,
    threads: int | None = None,
    stride: int = 1,
    min_rotation: float = 0.0,
    tpose_frame: int | None = None,
    no_soft_tissue: bool = False,
    joint_fit: Literal["lengths", "squares"] = "lengths",
    offsets: Literal["auto", "on", "off"] = "auto",
    bone_lengths: Mapping[str, float] | None = None,
    start: _Bound | None = None,
    end: _Bound | None = None,
    progress: _Progress = None,
) -> Calibration: ...
def load_subject(path: _Path) -> Calibration: ...
def solve(
    take: Take,
    template: Template | _Path | None = None,
    calibration: Calibration | None = None,
    *,
    subject: _Path | None = None,
    up: _Up = "auto",
    accept: Sequence[_Accept] | None = None,
    threads: int | None = None,
    stride: int = 1,
    min_rotation: float = 0.0,
    tpose_frame: int | None = None,
    no_soft_tissue: bool = False,
    joint_fit: Literal["lengths", "squares"] = "lengths",
    offsets: Literal["auto", "on", "off"] = "auto",
    bone_lengths: Mapping[str, float] | None = None,
    steps: int = 1000,
    tolerance_mm: float = 0.01,
    cold_start: bool = False,
    solver: Literal["newton", "seed"] = "newton",
    spring: float = 2.5,
    anchor: float = 0.6,
    bvh_units: _BvhUnits = "m",
    character: str = "default",
    map: _Path | None = None,
    report_frame: int | None = None,
    export: Sequence[str] | None = None,
    markers_sensors: bool = False,
    start: _Bound | None = None,
    end: _Bound | None = None,
    progress: _Progress = None,
) -> Motion: ...
def simulate(
    bvh_paths: _Path | Sequence[_Path],
    noise: _Noise = "realistic",
    seed: int = 1,
    bvh_scale: float = 0.056444,
    shrug: float = 0.0,
    soft_tissue_model: _SoftTissueModel = "proximal",
    proportions: float = 0.0,
    without: _NoiseTerm | Sequence[_NoiseTerm] | None = None,
) -> tuple[Take, Truth]: ...
def landmarks(
    path: _Path,
    template: Template | _Path,
    joints: Sequence[str] | Mapping[str, str | Sequence[str]],
    *,
    landmarks_from: _Path | None = None,
    units: _Units = "m",
    up: _Up = "auto",
    accept: Sequence[_Accept] | None = None,
    fps: float | None = None,
    replicates: int = 200,
    threads: int | None = None,
) -> dict[str, Any]: ...
def _panic(message: str) -> None: ...
def _eq6(
    take: Take, pairs: Sequence[tuple[int, int]], *, threads: int | None = None
) -> list[tuple[_F64, _F64, _F64]]: ...
