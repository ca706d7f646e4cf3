"""benchmarks/hinge_axes.py: the plane rule's weights read from a placement, and the tilt of a
hinge axis against the clean take's on the bundled CMU 131 walk (its knees and elbows are exact
hinges in the BVH, so the clean take's axes are the true ones)."""

from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
spec = importlib.util.spec_from_file_location("hinge_axes", ROOT / "benchmarks" / "hinge_axes.py")
axes = importlib.util.module_from_spec(spec)
spec.loader.exec_module(axes)

WALK = ROOT / "data" / "cmu" / "131_01.bvh"


@pytest.mark.parametrize(
    ("placement", "weights"),
    [
        ("hinge: axis meets the plane through l_hip and l_ankle", (0.5, 0.5)),
        ("hinge: axis meets the plane through l_shoulder and l_wrist (weighted 0.80 : 0.20)", (0.8, 0.2)),
        ("hinge: axis meets the plane through l_shoulder", (1.0, 0.0)),
        ("hinge: axis meets the plane through r_wrist", (0.0, 1.0)),
        ("least squares (eq. 6)", None),
    ],
)
def test_the_planes_weights_come_from_the_placement(placement, weights):
    assert axes.weights(placement) == weights


def test_the_tilt_towards_a_bone_is_signed():
    assert axes.along(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])) == pytest.approx(0.0)
    assert axes.along(np.array([np.sin(0.1), 0.0, np.cos(0.1)]), np.array([1.0, 0.0, 0.0])) == pytest.approx(
        np.degrees(0.1)
    )
    assert axes.along(np.array([-np.sin(0.1), 0.0, np.cos(0.1)]), np.array([1.0, 0.0, 0.0])) < 0.0


def calibration(**kwargs):
    take, _ = bodycal.simulate(WALK, seed=1, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bodycal.calibrate(take)


def test_the_soft_tissue_tilts_the_axes_and_nothing_else_does():
    clean = calibration(noise="clean")
    with_tissue = calibration(noise="hard")
    without = calibration(noise="hard", without=["soft-tissue"])
    for hinge in axes.HINGES:
        tilted = axes.tilts(clean, with_tissue, hinge)
        kept = axes.tilts(clean, without, hinge)
        assert tilted is not None and kept is not None, hinge
        # the white noise and the drift leave the axis where it was; the soft tissue's twist
        # about the bones turns it by degrees
        assert kept[0] < 0.5, (hinge, kept)
        assert tilted[0] > 2.0, (hinge, tilted)
        # the parts towards the bones are parts of the whole tilt
        assert abs(tilted[1]) <= tilted[0] + 1e-9 and abs(tilted[2]) <= tilted[0] + 1e-9
        # and the plane rule's shift is what the levers make of them
        assert tilted[3] is not None and abs(tilted[3]) < 1e3 * 0.5 * np.radians(tilted[0]), (hinge, tilted)
