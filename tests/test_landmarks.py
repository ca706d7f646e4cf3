"""bodycal.landmarks: the anatomical check of docs/recordings.md from Python, on
kineticstoolkit's wheelchair-racing trials (data/c3d/kineticstoolkit/)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
DATA = ROOT / "data/c3d/kineticstoolkit"
ARM = ROOT / "data/templates/racing_arm.toml"
JOINTS = ["r_elbow=LateralEpicondyleR,MedialEpicondyleR", "r_wrist=RadialStyloidR,UlnarStyloidR"]


def run(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return bodycal.landmarks(path, ARM, JOINTS, **kw)


def get(report, fit, joint):
    (c,) = [c for c in report["checks"] if c["fit"] == fit and c["joint"] == joint]
    return c


def test_racing_full_trial_beats_the_plain_fit():
    r = run(DATA / "kinematics_racing_full.c3d", replicates=0)
    assert {c["fit"] for c in r["checks"]} == {"bodycal", "bodycal, no soft tissue", "plain eq. (6)"}
    for joint, (ours, plain) in {"r_elbow": (0.0117, 0.0129), "r_wrist": (0.0214, 0.0230)}.items():
        b, p = get(r, "bodycal", joint)["distance"], get(r, "plain eq. (6)", joint)["distance"]
        assert abs(b["median"] - ours) < 0.0003 and abs(p["median"] - plain) < 0.0003, (joint, b, p)
        assert math.isnan(b["lo"]) and math.isnan(b["hi"])  # no replicates, no interval
    elbow = get(r, "bodycal", "r_elbow")
    assert elbow["landmarks"] == ("LateralEpicondyleR", "MedialEpicondyleR")
    assert elbow["kind"] == "ball" and elbow["axis_source"] == "least-determined" and elbow["frames"] == 700
    assert elbow["in_parent_sensor"].shape == (3,) and abs(np.linalg.norm(elbow["axis"]) - 1) < 1e-12
    # the same joint vectors as bodycal.calibrate with its defaults
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        take = bodycal.read_take(DATA / "kinematics_racing_full.c3d", template=ARM)
        cal = bodycal.calibrate(take, ARM)
    np.testing.assert_array_equal(elbow["in_parent_sensor"], cal.joints["r_elbow"].in_parent_sensor)
    np.testing.assert_array_equal(elbow["in_child_sensor"], cal.joints["r_elbow"].in_child_sensor)
    spread = {(s["landmark"], s["segment"]): s["rms"] for s in r["spreads"]}
    assert spread[("MedialEpicondyleR", "r_upperarm")] < 5e-5
    assert 0.008 < spread[("LateralEpicondyleR", "r_upperarm")] < 0.016
    assert "| r_elbow | LateralEpicondyleR+MedialEpicondyleR | bodycal | ball | 700 | 11.7 |" in r["markdown"]
    assert r["carried"] == [] and r["replicates"] == 0


def test_intervals_and_landmarks_from_another_trial():
    prop = DATA / "kinematics_racing_propulsion_300.c3d"
    with pytest.raises(bodycal.InvalidInputError, match="MedialEpicondyleR"):
        run(prop, replicates=0)
    r = run(prop, replicates=8, landmarks_from=DATA / "kinematics_racing_full.c3d")
    assert [(c["landmark"], c["segment"]) for c in r["carried"]] == [
        ("MedialEpicondyleR", "r_upperarm"),
        ("RadialStyloidR", "r_forearm"),
        ("UlnarStyloidR", "r_forearm"),
    ]
    assert all(c["scatter"] < 5e-5 and c["shape_difference"] < 1e-4 for c in r["carried"])
    for joint in ("r_elbow", "r_wrist"):
        b, p = get(r, "bodycal", joint)["distance"], get(r, "plain eq. (6)", joint)["distance"]
        assert b["lo"] <= b["median"] <= b["hi"] and b["median"] < p["median"] - 0.0008, (joint, b, p)
    assert r["replicates"] == 8 and r["failed_replicates"] == 0


def test_bad_joint_specs_are_clear_errors():
    full = DATA / "kinematics_racing_full.c3d"
    with pytest.raises(bodycal.InvalidInputError, match="JOINT=MARKER_A,MARKER_B"):
        bodycal.landmarks(full, ARM, ["r_elbow"])
    with pytest.raises(bodycal.InvalidInputError, match="r_knee"):
        bodycal.landmarks(full, ARM, ["r_knee=LateralEpicondyleR"], replicates=0)
    with pytest.raises(bodycal.InvalidInputError, match="at least one"):
        bodycal.landmarks(full, ARM, [])
    with pytest.raises(bodycal.InvalidInputError, match="replicates"):
        bodycal.landmarks(full, ARM, JOINTS, replicates=-1)


def test_reading_warnings_are_issued_as_bodycal_warnings():
    # the racing trial's scapula and hand clusters lack markers in some
    # frames: the same warnings as bodycal.read_take issues (and the CLI prints)
    path = DATA / "kinematics_racing_full.c3d"
    with warnings.catch_warnings(record=True) as got:
        warnings.simplefilter("always")
        bodycal.landmarks(path, ARM, JOINTS[:1], replicates=0)
    with warnings.catch_warnings(record=True) as read:
        warnings.simplefilter("always")
        bodycal.read_take(path, template=ARM)
    messages = [str(w.message) for w in got if issubclass(w.category, bodycal.BodycalWarning)]
    expected = [str(w.message) for w in read if issubclass(w.category, bodycal.BodycalWarning)]
    assert any("cluster r_scapula: 293 frame(s) with fewer than 3 usable markers" in m for m in messages), messages
    assert any("cluster r_hand: 11 frame(s)" in m for m in messages), messages
    assert [m for m in expected if "cluster" in m] == [m for m in messages if "cluster" in m]


def test_joints_as_a_dict_and_unknown_landmarks_list_the_files_markers():
    full = DATA / "kinematics_racing_full.c3d"
    listed = run(full, replicates=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        given = bodycal.landmarks(full, ARM, {"r_elbow": ("LateralEpicondyleR", "MedialEpicondyleR"),
                                              "r_wrist": "RadialStyloidR,UlnarStyloidR"}, replicates=0)
        single = bodycal.landmarks(full, ARM, {"r_elbow": ["LateralEpicondyleR"]}, replicates=0)
    assert given["markdown"] == listed["markdown"]
    assert get(single, "bodycal", "r_elbow")["landmarks"] == ("LateralEpicondyleR", None)
    with pytest.raises(bodycal.InvalidInputError, match="its markers: .*MedialEpicondyleR"):
        bodycal.landmarks(full, ARM, {"r_elbow": ("LateralEpicondyleR", "Medial")}, replicates=0)
    with pytest.raises(bodycal.InvalidInputError, match="r_elbow"):
        bodycal.landmarks(full, ARM, {"r_elbow": 3}, replicates=0)
