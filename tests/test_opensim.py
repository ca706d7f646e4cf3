"""markers.trc, model.osim and motion.mot in OpenSim (the `opensim` package
from PyPI, 4.6): the TRC read back by OpenSim's own reader gives the joint
centres of the BVH to 0.01 mm; the model loads and initialises; with the
coordinates of motion.mot at a few frames, its body origins (the joint
centres) are the BVH's forward kinematics under the model's joints to 0.1 mm:
exact through ball and free joints, a pin's child bone turned about the
hinge axis as near as it comes to the take's, a fixed joint at its mean."""

from __future__ import annotations

import json

import numpy as np
import opensim as osim
import pytest

from pipelines import UP_TO_Y, Bvh, solve_demo_clip

FRAMES = [0, 1, 250, 777]


@pytest.fixture(scope="module", params=["+y", "+z"])
def solved(request, tmp_path_factory):
    out = solve_demo_clip(tmp_path_factory.mktemp("osim"), request.param)
    return request.param, out, Bvh.read(out / "motion.bvh"), json.loads((out / "calibration.json").read_text())


def quat_matrix(w, x, y, z):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle(axis, a):
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def model_kinematics(bvh: Bvh, cal: dict, f: int):
    """The BVH's joint centres at frame `f` under the model's joints, from
    the BVH and calibration.json alone: a hinge's child keeps only the turn
    about the hinge axis that brings its bone's end nearest the take's; a
    fixed joint holds its mean rotation (the nearest rotation to the mean
    matrix); every other body has the take's world orientation."""
    g_raw, _, _ = bvh.fk(f)
    local = bvh.local[f].copy()
    g = np.zeros_like(g_raw)
    for j, name in enumerate(bvh.names):
        par = bvh.parents[j]
        if par is None:
            g[j] = g_raw[j]
            continue
        jc = cal["joints"][name]
        target = g[par].T @ g_raw[j]
        if jc["kind"] == "hinge":
            r_parent = quat_matrix(*cal["segments"][jc["parent_segment"]]["rest_rotation_wxyz"])
            h = r_parent @ np.array(jc["axis"])
            h /= np.linalg.norm(h)
            kids = [k for k, p in enumerate(bvh.parents) if p == j]
            b = bvh.offsets[kids[0]] if kids else bvh.ends[j]
            proj = lambda v: v - h * (h @ v)
            u, v = proj(b), proj(target @ b)
            angle = np.arctan2(h @ np.cross(u, v), u @ v)
            local[j] = axis_angle(h, angle)
        elif jc["kind"] == "fixed":
            m = bvh.local[:, j].sum(axis=0)
            uu, _, vt = np.linalg.svd(m)
            local[j] = uu @ vt
        else:
            local[j] = target
        g[j] = g[par] @ local[j]
    return bvh.fk(f, local)[1]


def test_trc_read_by_opensim_gives_the_joint_centres(solved):
    up, out, bvh, cal = solved
    table = osim.TimeSeriesTableVec3(str(out / "markers.trc"))
    labels = list(table.getColumnLabels())
    assert labels[: len(bvh.names)] == bvh.names
    assert labels[len(bvh.names):] == [f"{s}_origin" for s, v in cal["segments"].items() if v["sensor"]]
    assert table.getNumRows() == cal["frames"]
    assert table.getTableMetaDataAsString("Units") == "m"
    assert float(table.getTableMetaDataAsString("DataRate")) == pytest.approx(cal["fps"], rel=1e-9)
    times = np.array(table.getIndependentColumn())
    assert times[FRAMES[-1]] == pytest.approx(FRAMES[-1] / cal["fps"], abs=1e-6)
    worst = 0.0
    for f in FRAMES:
        _, p, _ = bvh.fk(f)
        row = table.getRowAtIndex(f)
        got = np.array([[row[k][i] for i in range(3)] for k in range(len(bvh.names))])
        worst = max(worst, np.abs(got - p).max())
    print(f"TRC ({up} up) vs BVH: largest difference {worst * 1e3:.5f} mm")
    assert worst < 1e-5


def test_osim_plays_the_motion(solved):
    up, out, bvh, cal = solved
    model = osim.Model(str(out / "model.osim"))
    state = model.initSystem()
    coords = model.getCoordinateSet()
    mot = osim.TimeSeriesTable(str(out / "motion.mot"))
    names = list(mot.getColumnLabels())
    assert names == [coords.get(i).getName() for i in range(coords.getSize())]
    assert mot.getNumRows() == cal["frames"]
    assert mot.getTableMetaDataAsString("inDegrees") == "yes"
    bodies = {bvh_name: cal["joints"][bvh_name]["child_segment"] if bvh_name in cal["joints"] else None
              for bvh_name in bvh.names}
    root_segment = next(s for s, v in cal["segments"].items() if v["parent"] is None)
    u = UP_TO_Y[up]
    worst_model = worst_take = 0.0
    for f in FRAMES:
        row = mot.getRowAtIndex(f)
        for k, n in enumerate(names):
            c = coords.get(n)
            v = row[k]
            c.setValue(state, np.radians(v) if c.getMotionType() == 1 else v, False)
        model.realizePosition(state)
        want = model_kinematics(bvh, cal, f) @ u.T
        _, raw, _ = bvh.fk(f)
        raw = raw @ u.T
        for j, name in enumerate(bvh.names):
            body = model.getBodySet().get(bodies[name] or root_segment)
            p = body.getPositionInGround(state)
            got = np.array([p.get(0), p.get(1), p.get(2)])
            worst_model = max(worst_model, np.linalg.norm(got - want[j]))
            worst_take = max(worst_take, np.linalg.norm(got - raw[j]))
    print(f"OpenSim ({up} up): body origins vs the BVH under the model's joints {worst_model * 1e3:.5f} mm, "
          f"vs the BVH itself {worst_take * 1e3:.3f} mm")
    assert worst_model < 1e-4
    # the joints the model drops (a hinge's off-axis turn, a fixed joint's
    # wobble) move the hands, feet and shoulders by millimetres, not more
    assert worst_take < 0.03


def test_model_joints_follow_the_calibration(solved):
    _, out, bvh, cal = solved
    model = osim.Model(str(out / "model.osim"))
    model.initSystem()
    joints = model.getJointSet()
    kinds = {"ball": "BallJoint", "hinge": "PinJoint", "fixed": "WeldJoint"}
    for name in bvh.names:
        j = joints.get(name)
        want = kinds[cal["joints"][name]["kind"]] if name in cal["joints"] else "FreeJoint"
        assert j.getConcreteClassName() == want, name
    assert model.getMarkerSet().getSize() == len(bvh.names) + sum(1 for v in cal["segments"].values() if v["sensor"])
