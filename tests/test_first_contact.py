"""A user's first minutes in Python: a C3D opens without a template
(`read_markers`, `propose_template`), and the mistakes that give wrong numbers
(quaternion order, units, up axis) raise before solving, each with its fix and
the keyword that overrides it (docs/formats.md, "Checks before solving")."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).resolve().parents[1]
C3D = ROOT / "data/c3d/kineticstoolkit"


@pytest.fixture(scope="module")
def simulated():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        take, _ = bodycal.simulate([ROOT / "data/cmu/131_01.bvh"], noise="realistic", seed=2)
    return take


def quiet(f, *a, **k):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return f(*a, **k)


def test_read_markers_lists_a_c3d_without_a_template():
    m = bodycal.read_markers(C3D / "walk_3.c3d")
    assert (len(m["labels"]), m["frames"], m["rate"], m["units"]) == (96, 3, 100.0, "mm")
    assert m["positions"].shape == (3, 96, 3)
    m = bodycal.read_markers(C3D / "kinematics_racing_propulsion_300.c3d")
    seen = np.isfinite(m["positions"]).all(axis=2)
    for i, label in enumerate(m["labels"]):
        g = m["gaps"][label]
        runs = int(np.sum(~seen[:, i] & np.concatenate([[True], seen[:-1, i]])))
        assert (g["missing"], g["gaps"]) == (int(np.sum(~seen[:, i])), runs), label
    assert sum(g["gaps"] > 0 for g in m["gaps"].values()) > 5


def test_read_take_of_a_c3d_without_a_template_says_what_to_do():
    with pytest.raises(bodycal.InvalidTakeError) as e:
        bodycal.read_take(C3D / "walk_3.c3d")
    msg = str(e.value)
    assert "96 markers" in msg and "template= FILE" in msg
    assert "bodycal.propose_template" in msg and "bodycal.read_markers" in msg
    assert "template default template" not in msg


def test_propose_template_finds_the_documented_clusters(tmp_path):
    t = bodycal.propose_template(C3D / "kinematics_racing_propulsion_300.c3d")
    assert sorted(t.segments) == ["ArmL", "ArmR", "ForearmL", "ForearmR", "GloveL", "GloveR", "Head",
                                  "ScapulaL", "ScapulaR"]
    parents = t.parents
    assert [parents[s] for s in ["ArmR", "ForearmR", "GloveR"]] == ["ScapulaR", "ArmR", "ForearmR"]
    assert "Markers in no cluster" in t.to_toml()
    t = bodycal.propose_template(C3D / "kinematics_basket_sprint_1400_400.c3d")
    assert t.segments == ["ArmL", "ForearmL"] and t.parents["ForearmL"] == "ArmL"
    # the proposal reads the recording as the documented template does
    take = quiet(bodycal.read_take, C3D / "kinematics_basket_sprint_1400_400.c3d", template=t)
    doc = quiet(bodycal.read_take, C3D / "kinematics_basket_sprint_1400_400.c3d",
                template=ROOT / "data/templates/basket_arm.toml")
    np.testing.assert_array_equal(take.positions, doc.positions)


def test_scalar_last_quaternions_are_refused(simulated):
    from scipy.spatial.transform import Rotation

    take = simulated
    valid = take.valid
    # what a scipy user hands over: Rotation.as_quat() is (x, y, z, w)
    q = np.full(take.rotations.shape[:2] + (4,), np.nan)
    q[valid] = Rotation.from_matrix(take.rotations[valid]).as_quat()
    with pytest.raises(bodycal.InvalidTakeError) as e:
        bodycal.Take(take.positions, quaternions=q, sensors=take.sensors, fps=take.fps)
    msg = str(e.value)
    assert "look scalar-last (x, y, z, w)" in msg
    assert "quaternion_order= xyzw" in msg and "quaternion_order= wxyz" in msg
    said = bodycal.Take(take.positions, quaternions=q, sensors=take.sensors, fps=take.fps, quaternion_order="xyzw")
    assert np.abs(said.rotations[valid] - take.rotations[valid]).max() < 1e-12
    kept = bodycal.Take(take.positions, quaternions=q, sensors=take.sensors, fps=take.fps, quaternion_order="wxyz")
    assert kept.frames == take.frames
    with pytest.raises(bodycal.InvalidInputError, match="quaternion_order=: \"zyxw\""):
        bodycal.Take(take.positions, quaternions=q, sensors=take.sensors, fps=take.fps, quaternion_order="zyxw")


def test_read_take_quaternion_order(simulated, tmp_path):
    take = simulated
    take.write(tmp_path / "t.csv")
    lines = (tmp_path / "t.csv").read_text().splitlines()
    rows = [lines[0]]
    for line in lines[1:]:
        c = line.split(",")
        c[6:10] = c[7:10] + c[6:7]
        rows.append(",".join(c))
    (tmp_path / "xyzw.csv").write_text("\n".join(rows) + "\n")
    with pytest.raises(bodycal.InvalidTakeError, match="quaternion_order= xyzw"):
        bodycal.read_take(tmp_path / "xyzw.csv")
    a = quiet(bodycal.read_take, tmp_path / "xyzw.csv", quaternion_order="xyzw")
    b = quiet(bodycal.read_take, tmp_path / "t.csv")
    np.testing.assert_array_equal(a.rotations, b.rotations)


def test_a_body_of_the_wrong_size_is_refused(simulated):
    take = simulated
    mm = bodycal.Take(take.positions, take.rotations, sensors=take.sensors, fps=take.fps, units="mm")
    with pytest.raises(bodycal.InvalidInputError) as e:
        quiet(bodycal.solve, mm)
    msg = str(e.value)
    assert "read in millimetres, the sensors span 1." in msg and "a body spans 0.5-3 m" in msg
    assert "(units= m)" in msg and "accept= units" in msg
    with pytest.raises(bodycal.InvalidInputError, match="accept= units"):
        quiet(bodycal.calibrate, mm)
    # accepted: the size check is skipped (whatever step 1 then makes of a 1 mm body)
    try:
        quiet(bodycal.calibrate, mm, accept=["units"])
    except bodycal.BodycalError as err:
        assert "accept= units" not in str(err)
    with pytest.raises(bodycal.InvalidInputError, match="accept=: \"size\""):
        quiet(bodycal.calibrate, take, accept=["size"])


def z_up(take):
    """The take turned so that +y becomes +z: (x, y, z) -> (x, -z, y)."""
    r = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    return bodycal.Take(take.positions @ r.T, r @ take.rotations, sensors=take.sensors, fps=take.fps)


def test_the_up_axis_is_found_and_a_wrong_one_refused(simulated):
    take = simulated
    assert np.array_equal(quiet(bodycal.calibrate, take).up, [0, 1, 0])
    z = z_up(take)
    assert np.array_equal(quiet(bodycal.calibrate, z).up, [0, 0, 1])
    with pytest.raises(bodycal.InvalidInputError) as e:
        quiet(bodycal.solve, z, up="+y")
    msg = str(e.value)
    assert "up= +y disagrees with the take" in msg and "along +z in" in msg
    assert "pass up= +z" in msg and "accept= up" in msg
    assert np.array_equal(quiet(bodycal.calibrate, z, up="+y", accept=["up"]).up, [0, 1, 0])
    # auto and the explicit axis it finds give the same solve
    a = quiet(bodycal.solve, take.slice(0, 300))
    b = quiet(bodycal.solve, take.slice(0, 300), up="+y")
    np.testing.assert_array_equal(a.joint_positions, b.joint_positions)
