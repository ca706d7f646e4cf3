"""markers.c3d and markers.trc of a C3D trial (ezc3d from PyPI, and
OpenSim's TRC reader): the trial's own markers come through unchanged
(labels, values, gaps, residuals), the functional joint centres follow as
virtual markers with their descriptions, at the trial's rate, first frame
and units; the joint centres are the BVH's forward kinematics; a missing
virtual marker is the format's own missing value."""

from __future__ import annotations

import json

import ezc3d
import numpy as np
import opensim as osim
import pytest

from pipelines import ROOT, Bvh, cli

TRIAL = ROOT / "data/c3d/kineticstoolkit/kinematics_basket_sprint_1300_900.c3d"
TEMPLATE = ROOT / "data/templates/basket_arm.toml"


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("c3d") / "out"
    cli("solve", TRIAL, "--template", TEMPLATE, "--out", out, "--export", "c3d,trc", "--markers-sensors", "--quiet")
    return out, ezc3d.c3d(str(TRIAL)), ezc3d.c3d(str(out / "markers.c3d")), Bvh.read(out / "motion.bvh")


def test_the_trials_markers_are_kept(solved):
    _, src, dst, _ = solved
    labels = src["parameters"]["POINT"]["LABELS"]["value"]
    n = len(labels)
    assert dst["parameters"]["POINT"]["LABELS"]["value"][:n] == labels
    # (a trial without descriptions gets empty ones)
    given = src["parameters"]["POINT"]["DESCRIPTIONS"]["value"]
    assert dst["parameters"]["POINT"]["DESCRIPTIONS"]["value"][:n] == given + [""] * (n - len(given))
    for key in ("first_frame", "last_frame", "frame_rate"):
        assert dst["header"]["points"][key] == src["header"]["points"][key], key
    assert dst["parameters"]["POINT"]["UNITS"]["value"] == src["parameters"]["POINT"]["UNITS"]["value"]
    a, b = src["data"]["points"][:3], dst["data"]["points"][:3, :n]
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.array_equal(a[~np.isnan(a)], b[~np.isnan(b)])
    ra, rb = src["data"]["meta_points"]["residuals"], dst["data"]["meta_points"]["residuals"][:, :n]
    seen = ~np.isnan(a[0])
    assert np.array_equal(ra[:, seen], rb[:, seen])
    assert (rb[:, ~seen] < 0).all()


def test_virtual_markers_are_the_joint_centres(solved):
    out, src, dst, bvh = solved
    n = len(src["parameters"]["POINT"]["LABELS"]["value"])
    labels = dst["parameters"]["POINT"]["LABELS"]["value"][n:]
    assert labels == bvh.names + ["l_upperarm_origin", "l_forearm_origin"]
    desc = dst["parameters"]["POINT"]["DESCRIPTIONS"]["value"][n:]
    kind = json.loads((out / "calibration.json").read_text())["joints"]["l_elbow"]["kind"]
    assert desc[1] == f"bodycal joint centre l_elbow ({kind} joint of l_upperarm and l_forearm)"
    assert desc[0].startswith("bodycal root point") and desc[-1].startswith("bodycal sensor origin")
    pts = dst["data"]["points"][:3, n:]
    trc = osim.TimeSeriesTableVec3(str(out / "markers.trc"))
    assert list(trc.getColumnLabels()) == labels
    assert trc.getTableMetaDataAsString("Units") == "m"
    frames = pts.shape[2]
    worst = 0.0
    missing = 0
    for f in range(0, frames, 7):
        _, p, _ = bvh.fk(f)
        row = trc.getRowAtIndex(f)
        for j in range(len(bvh.names)):
            c3d_p, trc_p = pts[:, j, f], np.array([row[j][i] for i in range(3)])
            if np.isnan(c3d_p).any():
                # the format's own missing values in both files
                assert np.isnan(trc_p).all()
                missing += 1
                continue
            worst = max(worst, np.abs(c3d_p - p[j]).max(), np.abs(trc_p - p[j]).max())
    print(f"markers.c3d / markers.trc vs the BVH: largest difference {worst * 1e3:.4f} mm, {missing} missing samples")
    assert worst < 1e-5
    assert missing > 0
