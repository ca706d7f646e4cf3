"""The verdict in Python (docs/verdict.md): Calibration.verdict and
Motion.verdict, the same object as calibration.json's `verdict`."""

import json
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
CLIPS = [ROOT / f"data/cmu/131_0{i}.bvh" for i in (1, 2, 3)]


# the simulated take warns of its unexercised clavicles and the neck chain: expected here
pytestmark = pytest.mark.filterwarnings("ignore::bodycal.BodycalWarning")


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


def test_the_stated_intervals_in_python_are_the_json_s(take, tmp_path):
    """Joint.centre_radius95 and Calibration.length_interval95 / length_from are the subject
    file's numbers (its model section at full precision, the top level to 9 decimals), and a
    subject loaded from the file gives them back; the verdict says them beside the spread."""
    cal = bodycal.calibrate(take)
    d = cal.to_dict()
    model_joints = {j["name"]: j for j in d["model"]["joints"]}
    model_segments = {s["name"]: s for s in d["model"]["segments"]}
    radii = 0
    for name, j in cal.joints.items():
        assert j.centre_radius95 == model_joints[name]["centre_radius95"]
        if j.centre_radius95 is None:
            assert d["joints"][name]["centre_radius95"] is None
            # a fixed joint sits at the template's prior: no stated radius
            assert j.kind == "fixed" or name not in d["verdict"]["joints"], name
            continue
        radii += 1
        assert j.centre_radius95 == pytest.approx(d["joints"][name]["centre_radius95"], abs=1e-9)
        assert j.centre_radius95 > 0
        # every fitted joint is in the verdict, with its radius
        assert d["verdict"]["joints"][name]["centre_radius95"] == pytest.approx(j.centre_radius95, abs=1e-9)
    assert radii >= 12  # the 12 limb joints; the clavicles here are fixed
    intervals, froms = cal.length_interval95, cal.length_from
    assert set(intervals) == set(cal.segment_names) == set(froms)
    for name, iv in intervals.items():
        assert froms[name] == model_segments[name]["length_from"] == d["segments"][name]["length_from"]
        if iv is None:
            assert model_segments[name]["length_interval95"] is None
            continue
        lo, hi = iv
        assert isinstance(iv, tuple) and lo <= cal.bone_lengths[name] <= hi
        assert [lo, hi] == model_segments[name]["length_interval95"]
        assert [lo, hi] == pytest.approx(d["segments"][name]["length_interval95"], abs=1e-9)
    assert froms["l_thigh"] == "data" and intervals["l_thigh"] is not None
    assert froms["l_clavicle"] == "prior" and froms["l_hand"] == "end_site" and intervals["l_hand"] is None
    text = next(r["text"] for r in cal.verdict["joints"]["l_knee"]["reasons"] if r["criterion"] == "centre_spread")
    assert f"centre within {cal.joints['l_knee'].centre_radius95 * 1e3:.1f} mm" in text
    # the subject file gives them back, bit for bit
    cal.to_json(tmp_path / "s.json")
    back = bodycal.load_subject(tmp_path / "s.json")
    assert {n: j.centre_radius95 for n, j in back.joints.items()} == {n: j.centre_radius95 for n, j in cal.joints.items()}
    assert back.length_interval95 == intervals and back.length_from == froms


def test_an_old_subject_file_has_no_stated_intervals_in_python(take, tmp_path):
    d = bodycal.calibrate(take).to_dict()
    for j in d["model"]["joints"]:
        del j["centre_radius95"]
    for s in d["model"]["segments"]:
        del s["length_interval95"], s["length_from"]
    (tmp_path / "old.json").write_text(json.dumps(d))
    old = bodycal.load_subject(tmp_path / "old.json")
    assert all(j.centre_radius95 is None for j in old.joints.values())
    assert all(v is None for v in old.length_interval95.values())
    assert all(v is None for v in old.length_from.values())
    assert old.joints["l_knee"].centre_spread is not None
