"""bodycal: automatic body calibration for motion capture, on numpy arrays.

From the sensor poses of a take (one 6-DOF sensor per body segment) bodycal
finds the bone lengths, where each sensor sits relative to its joints, and
per-frame joint angles of a skeleton with fixed bone lengths (Kondoh, Saito
and Nakajima, *A Study of Body Calibration for Motion Capture System*).

>>> import bodycal
>>> take = bodycal.read_take("take.csv")                  # or bodycal.Take(positions, rotations, ...)
>>> motion = bodycal.solve(take)                          # steps 1-3
>>> motion.joint_positions.shape                          # (frames, joints, 3), metres
>>> motion.write_outputs("out")                           # motion.bvh, calibration.json
>>> motion.to_dataframe()                                 # pandas: frame, time, joint, x, y, z, qw..qz, gap
>>> subject = bodycal.load_subject("out/calibration.json")
>>> bodycal.solve(take[1200:], calibration=subject, progress=True)   # frames 1200.., a tqdm bar
>>> live = bodycal.Session(motion.calibration, sensors=take.sensors)
>>> pose = live.push(positions, quaternions)              # one frame as it arrives
>>> rows = bodycal.batch.run("manifest.csv", "out")       # an archive: every subject, every take

Conventions (the data contract, ``docs/formats.md``): arrays are float64,
positions ``(frames, sensors, 3)`` in metres, rotations
``(frames, sensors, 3, 3)`` mapping sensor-local vectors to world,
quaternions ``(frames, sensors, 4)`` scalar first ``(w, x, y, z)``; NaN
marks a missing sample. Keyword options have the CLI's flag names and
defaults (``--min-rotation`` is ``min_rotation=``). The work runs in Rust
with the GIL released.
"""

from __future__ import annotations

from bodycal._core import (
    Calibration,
    Joint,
    Motion,
    Pose,
    Session,
    Take,
    Template,
    Truth,
    __version__,
    calibrate,
    default_template,
    landmarks,
    load_subject,
    propose_template,
    read_markers,
    read_take,
    simulate,
    solve,
)
from bodycal._errors import (
    BodycalError,
    BodycalIOError,
    BentChainWarning,
    BodycalWarning,
    IgnoredSensorWarning,
    InternalError,
    InvalidBvhError,
    InvalidInputError,
    InvalidTakeError,
    MissingFileError,
    MisfitWarning,
    MissingDataWarning,
    NotConvergedWarning,
    PlacementWarning,
    ReadingWarning,
    SoftTissueWarning,
    TemplateError,
    UnexercisedJointWarning,
    UnitsWarning,
)
from bodycal import batch  # noqa: E402 - after _core: bodycal.batch.run, the archive batch

__all__ = [
    # data
    "Take",
    "Template",
    "Calibration",
    "Joint",
    "Motion",
    "Truth",
    "Session",
    "Pose",
    # functions
    "read_take",
    "read_markers",
    "propose_template",
    "default_template",
    "calibrate",
    "load_subject",
    "solve",
    "simulate",
    "landmarks",
    "batch",
    # errors and warnings
    "BodycalError",
    "InvalidInputError",
    "InvalidTakeError",
    "TemplateError",
    "InvalidBvhError",
    "BodycalIOError",
    "MissingFileError",
    "InternalError",
    "BodycalWarning",
    "ReadingWarning",
    "UnitsWarning",
    "MissingDataWarning",
    "IgnoredSensorWarning",
    "UnexercisedJointWarning",
    "BentChainWarning",
    "SoftTissueWarning",
    "PlacementWarning",
    "MisfitWarning",
    "NotConvergedWarning",
    "__version__",
]
