"""character.glb checked with pygltflib + numpy for the rules that glTF
loaders do not police: the GLB container and 4-byte alignment, accessor
bounds and POSITION min/max, JOINTS_0 within the skin's joints, weights
summing to 1, one MAT4 inverse bind matrix per joint (inverting the rest
pose), strictly increasing animation times with min/max, unit quaternions,
the skinned mesh node at the scene root. For the default character and for
two users' characters (rigid RobotExpressive, skinned CesiumMan)."""

import json
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
CHARACTERS = {
    "default": "default",
    "robot": str(ROOT / "data/gltf/RobotExpressive.glb"),
    "cesium": str(ROOT / "data/gltf/CesiumMan.glb"),
}
COMPONENT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


@pytest.fixture(scope="module", params=sorted(CHARACTERS))
def solved(request, tmp_path_factory):
    out = tmp_path_factory.mktemp(f"gltf_{request.param}")
    subprocess.run([BIN, "solve", "--demo", "--quiet", "--character", CHARACTERS[request.param],
                    "--out", str(out)], check=True)
    return out


def load(path):
    g = pygltflib.GLTF2().load(str(path))
    return g, g.binary_blob()


def read(g, blob, index):
    """An accessor's data as an (count, width) numpy array."""
    a = g.accessors[index]
    v = g.bufferViews[a.bufferView]
    dt = np.dtype(COMPONENT[a.componentType])
    n = WIDTH[a.type]
    offset = (v.byteOffset or 0) + (a.byteOffset or 0)
    stride = v.byteStride or n * dt.itemsize
    assert stride == n * dt.itemsize, "bodycal writes tightly packed views"
    assert (a.byteOffset or 0) + a.count * stride <= v.byteLength, f"accessor {index} overruns its view"
    return np.frombuffer(blob, dtype=dt, count=a.count * n, offset=offset).reshape(a.count, n)


def quat_matrix(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def local_matrix(node):
    if node.matrix:
        return np.array(node.matrix, dtype=float).reshape(4, 4).T
    m = np.eye(4)
    m[:3, :3] = quat_matrix(node.rotation or [0, 0, 0, 1]) @ np.diag(node.scale or [1, 1, 1])
    m[:3, 3] = node.translation or [0, 0, 0]
    return m


def rest_world(g):
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}
    world = {}

    def w(i):
        if i not in world:
            world[i] = (w(parent[i]) if i in parent else np.eye(4)) @ local_matrix(g.nodes[i])
        return world[i]

    return [w(i) for i in range(len(g.nodes))], parent


def test_glb_container_and_alignment(solved):
    data = (solved / "character.glb").read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert magic == b"glTF" and version == 2 and length == len(data)
    jlen, jtype = struct.unpack_from("<I4s", data, 12)
    assert jtype == b"JSON" and jlen % 4 == 0
    doc = json.loads(data[20:20 + jlen].decode("utf-8"))  # padding is spaces: still valid JSON
    blen, btype = struct.unpack_from("<I4s", data, 20 + jlen)
    assert btype == b"BIN\x00" and blen % 4 == 0 and 28 + jlen + blen == len(data)
    assert doc["asset"]["version"] == "2.0"
    assert doc["buffers"] == [{"byteLength": blen}]
    for v in doc["bufferViews"]:
        assert v.get("byteOffset", 0) % 4 == 0, v
        assert v.get("byteOffset", 0) + v["byteLength"] <= blen
    for a in doc["accessors"]:
        v = doc["bufferViews"][a["bufferView"]]
        size = np.dtype(COMPONENT[a["componentType"]]).itemsize
        assert (v.get("byteOffset", 0) + a.get("byteOffset", 0)) % max(size, 4) == 0
    assert "images" not in doc and "textures" not in doc


def test_mesh_attributes(solved):
    g, blob = load(solved / "character.glb")
    assert len(g.skins) == 1
    joints = len(g.skins[0].joints)
    mesh_nodes = [i for i, n in enumerate(g.nodes) if n.mesh is not None]
    assert len(mesh_nodes) == 1
    node = mesh_nodes[0]
    assert node in g.scenes[g.scene].nodes, "the skinned mesh node sits at the scene root"
    assert g.nodes[node].skin == 0
    assert not any(node in (n.children or []) for n in g.nodes)
    for prim in g.meshes[g.nodes[node].mesh].primitives:
        assert prim.mode in (None, 4)
        att = prim.attributes
        pa = g.accessors[att.POSITION]
        pos = read(g, blob, att.POSITION)
        assert pa.min is not None and pa.max is not None
        np.testing.assert_array_equal(np.array(pa.min, np.float32), pos.min(axis=0))
        np.testing.assert_array_equal(np.array(pa.max, np.float32), pos.max(axis=0))
        nrm = read(g, blob, att.NORMAL).astype(float)
        assert np.abs(np.linalg.norm(nrm, axis=1) - 1).max() < 1e-5
        j = read(g, blob, att.JOINTS_0)
        w = read(g, blob, att.WEIGHTS_0).astype(np.float64)
        assert g.accessors[att.JOINTS_0].componentType in (5121, 5123)
        assert g.accessors[att.WEIGHTS_0].componentType == 5126
        assert j.max() < joints, "JOINTS_0 within the skin's joint count"
        assert (w >= 0).all()
        assert np.abs(w.sum(axis=1) - 1).max() < 2e-7 * 4, "weights sum to 1"
        idx = read(g, blob, prim.indices).ravel()
        assert len(idx) % 3 == 0 and idx.max() < len(pos)


def test_skin_inverse_bind_matrices(solved):
    g, blob = load(solved / "character.glb")
    skin = g.skins[0]
    a = g.accessors[skin.inverseBindMatrices]
    assert a.type == "MAT4" and a.componentType == 5126 and a.count == len(skin.joints)
    ibm = read(g, blob, skin.inverseBindMatrices).astype(float).reshape(-1, 4, 4).transpose(0, 2, 1)
    world, parent = rest_world(g)
    for k, j in enumerate(skin.joints):
        np.testing.assert_allclose(world[j] @ ibm[k], np.eye(4), atol=1e-5)
    assert skin.skeleton == skin.joints[0] and skin.skeleton not in parent
    names = [g.nodes[j].name for j in skin.joints]
    assert names[0] == "HumanoidRoot" and "l_hip" in names and "r_wrist_end" in names


def test_animation_rules(solved):
    g, blob = load(solved / "character.glb")
    cal = json.loads((solved / "calibration.json").read_text())
    assert len(g.animations) == 1
    anim = g.animations[0]
    targets = set()
    for ch in anim.channels:
        key = (ch.target.node, ch.target.path)
        assert key not in targets
        targets.add(key)
        s = anim.samplers[ch.sampler]
        assert s.interpolation in (None, "LINEAR")
        ia = g.accessors[s.input]
        t = read(g, blob, s.input).ravel()
        assert ia.type == "SCALAR" and ia.componentType == 5126
        assert len(t) == cal["frames"]
        assert (np.diff(t) > 0).all(), "times strictly increasing"
        assert ia.min == [float(t[0])] and ia.max == [float(t[-1])]
        np.testing.assert_allclose(t, np.arange(len(t)) / cal["fps"], atol=2e-5)
        out = read(g, blob, s.output).astype(np.float64)
        assert len(out) == len(t)
        if ch.target.path == "rotation":
            assert out.shape[1] == 4
            assert np.abs(np.linalg.norm(out, axis=1) - 1).max() < 1e-6, "unit quaternions"
            assert (np.sum(out[1:] * out[:-1], axis=1) > 0).all(), "quaternion signs continuous"
        else:
            assert ch.target.path == "translation" and out.shape[1] == 3
    root = g.skins[0].joints[0]
    assert (root, "translation") in targets
    rotated = {n for n, p in targets if p == "rotation"}
    assert len(rotated) == len(cal["segments"])


def test_rest_pose_is_y_up_t_pose(solved):
    g, _ = load(solved / "character.glb")
    world, _ = rest_world(g)
    pos = {n.name: world[i][:3, 3] for i, n in enumerate(g.nodes)}
    assert pos["skullbase"][1] > pos["vt1"][1] > pos["HumanoidRoot"][1] > pos["l_knee"][1] > pos["l_ankle"][1]
    assert pos["l_wrist"][0] > pos["l_elbow"][0] > pos["l_shoulder"][0] > 0 > pos["r_shoulder"][0]
    assert abs(pos["l_wrist"][1] - pos["l_shoulder"][1]) < 0.05, "arms level"


def test_ratios_in_calibration_json(solved):
    """Tolerant of a calibration.json without the character section (the lead adds it)."""
    cal = json.loads((solved / "calibration.json").read_text())
    ch = cal.get("character")
    if ch is None:
        pytest.skip("calibration.json has no character section yet")
    assert len(ch["size_ratios"]) == 8
    for limb in ch["size_ratios"].values():
        assert abs(limb["sphere_diameter_fitted"] / limb["bone_length"] - 1) <= 0.01
        assert limb["ratio"] > 0 and limb["sphere_diameter_written"] > 0
