"""A BVH written from Python, read back by an independent reader (bvhio):
its forward kinematics reproduces `Motion.joint_positions` to 0.01 mm and its
local joint rotations are `Motion.local_rotations` (w, x, y, z)."""

from __future__ import annotations

import warnings
from pathlib import Path

import bvhio
import numpy as np
import pytest

import bodycal

CLIP = Path(__file__).parents[1] / "data/cmu/131_02.bvh"
FRAMES = [0, 1, 57, 300, 599]


@pytest.fixture(scope="module")
def motion():
    take, _ = bodycal.simulate(CLIP, noise="realistic", seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return bodycal.solve(take.slice(0, 600))


def world_positions(path: Path, frame: int) -> dict:
    """Joint name -> world position at `frame`, by bvhio's forward kinematics."""
    root = bvhio.readAsHierarchy(str(path))
    root.loadPose(frame, recursive=True)
    return {j.Name: np.array([j.PositionWorld.x, j.PositionWorld.y, j.PositionWorld.z]) for j, _, _ in root.layout()}


def channel_rotations(path: Path, frame: int) -> dict:
    """Joint name -> the rotation of its channels at `frame` (w, x, y, z), as bvhio parses them."""
    bvh = bvhio.readAsBvh(str(path))
    out = {}
    for j, _, _ in bvh.Root.layout():
        q = j.Keyframes[frame].Rotation
        out[j.Name] = np.array([q.w, q.x, q.y, q.z]) / np.sqrt(q.w**2 + q.x**2 + q.y**2 + q.z**2)
    return out


@pytest.mark.parametrize("units,scale", [("m", 1.0), ("cm", 100.0)])
def test_bvh_forward_kinematics_gives_the_joint_positions(motion, tmp_path, units, scale):
    path = tmp_path / "motion.bvh"
    motion.write_bvh(path, bvh_units=units)
    jp = motion.joint_positions
    for f in FRAMES:
        pos, rot = world_positions(path, f), channel_rotations(path, f)
        assert set(pos) == set(motion.joint_names) == set(rot)
        for j, name in enumerate(motion.joint_names):
            err = np.linalg.norm(pos[name] / scale - jp[f, j])
            assert err < 1e-5, (f, name, err)  # 0.01 mm
            q = motion.local_rotations[f, j]
            assert abs(np.dot(q, rot[name])) > 1 - 1e-9, (f, name)  # the same rotation (q ~ -q)
    np.testing.assert_allclose(motion.root_translation, jp[:, 0], atol=0)


def test_local_rotations_are_continuous_and_bones_keep_their_lengths(motion):
    names = motion.joint_names
    tmpl = motion.calibration.template
    parent = {names[tmpl.segments.index(s)]: p and names[tmpl.segments.index(p)] for s, p in tmpl.parents.items()}
    q = motion.local_rotations
    # q and -q are the same rotation: the sign follows the previous frame
    assert np.all(np.einsum("fjk,fjk->fj", q[1:], q[:-1]) >= 0) and np.all(q[0, :, 0] >= 0)
    P = motion.joint_positions
    for j, n in enumerate(names):
        if parent[n]:
            bone = np.linalg.norm(P[:, j] - P[:, names.index(parent[n])], axis=-1)
            assert np.ptp(bone) < 1e-9, n  # fixed bone lengths in every frame
