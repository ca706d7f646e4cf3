"""The SteamVR wrist (data/tracker6dof/vr-trackers/, hai-vr/hvr-ik) read and
fitted with plain numpy, independently of bodycal's reader and solver, and
compared with what the package gives.

The file, per its .md: no header, 14 columns: the lower-arm tracker's
position x y z (1-3), the hand controller's (4-6), the tracker's quaternion
x y z w (7-10), the controller's (11-14), relative to a shoulder tracker, in
Unity's left-handed axes. The `vr-trackers` preset scales by 0.65 m per unit
and mirrors z: p' = M p, R' = M R M with M = diag(1, 1, -1).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
CSV = ROOT / "data/tracker6dof/vr-trackers/000_tracker_data_record.csv"
TEMPLATE = ROOT / "data/templates/vr_wrist.toml"
SCALE = 0.65
MIRROR = np.diag([1.0, 1.0, -1.0])


def quat_xyzw_to_matrix(q: np.ndarray) -> np.ndarray:
    """(N, 4) quaternions (x, y, z, w), normalised here, to (N, 3, 3) rotation matrices."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=-1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=-1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=1,
    )


@pytest.fixture(scope="module")
def numpy_take():
    a = np.loadtxt(CSV, delimiter=",")
    assert a.shape == (5364, 14)
    pos = [SCALE * a[:, cols] @ MIRROR for cols in ([0, 1, 2], [3, 4, 5])]
    rot = [MIRROR @ quat_xyzw_to_matrix(a[:, cols]) @ MIRROR for cols in ([6, 7, 8, 9], [10, 11, 12, 13])]
    return np.stack(pos, axis=1), np.stack(rot, axis=1)  # (F, 2, 3), (F, 2, 3, 3): r_forearm, r_hand


@pytest.fixture(scope="module")
def take():
    return bodycal.read_take(CSV, column_map="vr-trackers", template=TEMPLATE)


def eq6(p: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Seed eq. (6) for parent 0 and child 1 by lstsq: d = p_j - p_i = [-R_j, R_i] [l_j; c_i].
    Returns (c_i, l_j, rms gap)."""
    q = np.concatenate([-r[:, 1], r[:, 0]], axis=2).reshape(-1, 6)
    d = (p[:, 1] - p[:, 0]).reshape(-1)
    u, *_ = np.linalg.lstsq(q, d, rcond=None)
    l_j, c_i = u[:3], u[3:]
    gap = p[:, 0] + r[:, 0] @ c_i - p[:, 1] - r[:, 1] @ l_j
    return c_i, l_j, float(np.sqrt(np.mean(np.sum(gap**2, axis=1))))


def test_vr_take_reads_as_numpy_does(take, numpy_take):
    p, r = numpy_take
    assert take.sensors == ["r_forearm", "r_hand"] and take.frames == 5364 and take.fps == 90.0
    np.testing.assert_allclose(take.positions, p, rtol=0, atol=1e-9)
    np.testing.assert_allclose(take.rotations, r, rtol=0, atol=1e-9)


def test_vr_wrist_plain_eq6_matches_numpy(take, numpy_take):
    c_i, l_j, gap = eq6(*numpy_take)
    # bodycal's plain fit of eq. (6) (normal equations, eigen-decomposition)
    ((l_rs, c_rs, _),) = bodycal._core._eq6(take, [(0, 1)])
    np.testing.assert_allclose(c_rs, c_i, rtol=0, atol=1e-6)
    np.testing.assert_allclose(l_rs, l_j, rtol=0, atol=1e-6)
    # the recovered offsets (m) and the rms gap, as docs/recordings.md reports them
    np.testing.assert_allclose(c_i, [0.2220, 0.0222, 0.0013], atol=5e-4)
    np.testing.assert_allclose(l_j, [-0.0702, 0.0450, 0.0170], atol=5e-4)
    assert gap == pytest.approx(0.0189, abs=5e-4)


def test_vr_wrist_bodycal_calibration_is_near_the_plain_fit(take, numpy_take):
    c_i, l_j, gap = eq6(*numpy_take)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        cal = bodycal.calibrate(take, TEMPLATE)
    j = cal.joints["r_wrist"]
    assert (j.parent_segment, j.child_segment, j.kind) == ("r_forearm", "r_hand", "ball")
    # bodycal leaves out the samples its robust refit rejects (30 of 5364): within 2 mm, smaller gap
    assert np.linalg.norm(j.in_parent_sensor - c_i) < 0.002
    assert np.linalg.norm(j.in_child_sensor - l_j) < 0.002
    assert j.rms_gap_ls is not None and j.rms_gap_ls < gap


def test_no_soft_tissue_keeps_every_sensor_rigid():
    """On the three-segment racing arm the soft-tissue refit is accepted by default;
    ``no_soft_tissue=True`` (``--no-soft-tissue``) leaves it out, as the CLI does."""
    c3d = ROOT / "data/c3d/kineticstoolkit/kinematics_racing_full.c3d"
    arm = ROOT / "data/templates/racing_upperarm.toml"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        racing = bodycal.read_take(c3d, template=arm)
        default = bodycal.calibrate(racing, arm)
        rigid = bodycal.calibrate(racing, arm, no_soft_tissue=True)
    assert len(default.to_dict()["model"]["soft_tissue"]["sensors"]) > 0
    assert rigid.to_dict()["model"]["soft_tissue"]["sensors"] == []
    # a given calibration cannot be refitted without soft tissue
    with pytest.raises(bodycal.InvalidInputError, match="no_soft_tissue"):
        bodycal.solve(racing, calibration=default, no_soft_tissue=True)
