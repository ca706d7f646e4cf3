"""The verdict in Python (docs/verdict.md): Calibration.verdict and
Motion.verdict, the same object as calibration.json's `verdict`."""

import json
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
CLIPS = [ROOT / f"data/cmu/131_0{i}.bvh" for i in (1, 2, 3)]


@pytest.fixture(scope="module")
def take():
    return bodycal.simulate(CLIPS, noise="realistic", seed=1)[0]


def test_a_good_take_is_good_in_python(take, tmp_path):
    cal = bodycal.calibrate(take)
    v = cal.verdict
    assert v["overall"] == "good"
    assert v["joints"]["l_knee"]["grade"] == "good"
    assert v["joints"]["l_sternoclavicular"]["grade"] == "not_determined"
    reasons = {r["criterion"]: r for r in v["joints"]["l_knee"]["reasons"]}
    assert set(reasons) == {"gap", "range_of_motion", "least_seen_axis", "centre_spread"}
    assert reasons["gap"]["value"] == pytest.approx(cal.joints["l_knee"].rms_gap_ls)
    assert reasons["centre_spread"]["value"] == pytest.approx(cal.joints["l_knee"].centre_spread)
    # the subject file carries the same object
    cal.to_json(tmp_path / "s.json")
    assert json.loads((tmp_path / "s.json").read_text())["verdict"] == v
    motion = bodycal.solve(take, calibration=cal)
    assert motion.verdict["with_subject"] is True
    assert motion.verdict["overall"] == "good"


def test_a_loose_sensor_is_poor_in_python(take):
    # the r_forearm sensor slides 3 cm along its own x axis
    s = take.sensors.index("r_forearm")
    pos, rot = take.positions.copy(), take.rotations.copy()
    t = np.arange(take.frames) / take.fps
    pos[:, s] += rot[:, s, :, 0] * (0.03 * np.sin(2 * np.pi * 0.4 * t))[:, None]
    loose = bodycal.Take(pos, rot, sensors=take.sensors, fps=take.fps)
    with pytest.warns(bodycal.BodycalWarning):
        motion = bodycal.solve(loose)
    v = motion.verdict
    assert v["overall"] == "poor"
    assert v["worst"][0] in ("r_elbow", "r_wrist")
    worst = v["joints"][v["worst"][0]]
    assert worst["grade"] == "poor" and "rigid" in worst["advice"]
    assert motion.calibration.verdict["overall"] == "poor"
