"""character.glb in a real loader: three.js's GLTFLoader (Debian's
libjs-three, r111) under node loads the file, finds the SkinnedMesh and its
bones, an AnimationMixer is stepped to a few times, and the bones' world
positions must match the BVH's joint centres (read by bvhio) and a numpy
forward kinematics of the file's own animation, to 0.1 mm.
Under CI=true a missing node or three.js is a failure, not a skip."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import bvhio
import numpy as np
import pygltflib
import pytest

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
THREE = Path(os.environ.get("THREE_JS_DIR", "/usr/share/javascript/three"))
SCRIPT = ROOT / "tests/js/check_gltf.js"
MM = 1e-3
FRAMES = [0, 1, 250, 1234, 2500]


def node_exe():
    exe = shutil.which("node") or shutil.which("nodejs")
    missing = [what for what, ok in [("node", exe), ("libjs-three", (THREE / "build/three.js").exists()),
                                     ("GLTFLoader.js", (THREE / "examples/js/loaders/GLTFLoader.js").exists())]
               if not ok]
    if missing:
        msg = f"{', '.join(missing)} not installed (Debian packages nodejs, libjs-three)"
        if os.environ.get("CI") == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return exe


def three_js(glb, times):
    r = subprocess.run([node_exe(), str(SCRIPT), str(glb), *[repr(float(t)) for t in times]],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo_threejs")
    subprocess.run([BIN, "solve", "--demo", "--quiet", "--out", str(out)], check=True)
    return out


def glb_forward_kinematics(path, frames):
    """World positions of every node at keyframes `frames`, from the file's
    rest transforms and animation (a numpy reading of the same file)."""
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()

    def read(i):
        a = g.accessors[i]
        v = g.bufferViews[a.bufferView]
        n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[a.type]
        return np.frombuffer(blob, np.float32, a.count * n, (v.byteOffset or 0) + (a.byteOffset or 0)).reshape(a.count, n)

    anim = g.animations[0]
    tr, rot = {}, {}
    for ch in anim.channels:
        out = read(anim.samplers[ch.sampler].output).astype(float)
        (tr if ch.target.path == "translation" else rot)[ch.target.node] = out
    parent = {c: i for i, n in enumerate(g.nodes) for c in (n.children or [])}

    def qmat(q):
        x, y, z, w = q
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

    result = []
    for f in frames:
        world = {}

        def w(i):
            if i not in world:
                n = g.nodes[i]
                t = tr[i][f] if i in tr else np.array(n.translation or [0, 0, 0], float)
                r = qmat(rot[i][f] if i in rot else (n.rotation or [0, 0, 0, 1]))
                pp, pr = w(parent[i]) if i in parent else (np.zeros(3), np.eye(3))
                world[i] = (pp + pr @ t, pr @ r)
            return world[i]

        result.append({g.nodes[i].name: w(i)[0] for i in range(len(g.nodes))})
    return result


def test_three_js_bones_match_the_bvh_joint_centres(demo):
    cal = json.loads((demo / "calibration.json").read_text())
    fps = cal["fps"]
    frames = [f for f in FRAMES if f < cal["frames"]] + [cal["frames"] - 1]
    d = three_js(demo / "character.glb", [f / fps for f in frames])
    assert d["revision"] == "111"
    assert d["skinned_meshes"] >= 1 and d["vertices"] > 0
    assert d["bones"][0] == "HumanoidRoot" and d["joints"] == len(d["bones"])
    assert len(d["animations"]) == 1 and d["animations"][0]["tracks"] == len(cal["segments"]) + 1
    assert abs(d["animations"][0]["duration"] - (cal["frames"] - 1) / fps) < 1e-3
    # bvhio's forward kinematics of motion.bvh
    root = bvhio.readAsHierarchy(str(demo / "motion.bvh"))
    worst_bvh = 0.0
    for k, f in enumerate(frames):
        root.loadPose(f)
        for joint, _, _ in root.layout():
            if joint.Name not in d["positions"]:
                continue
            p = np.array(joint.PositionWorld.to_list() if hasattr(joint.PositionWorld, "to_list")
                         else list(joint.PositionWorld))
            worst_bvh = max(worst_bvh, np.linalg.norm(np.array(d["positions"][joint.Name][k]) - p))
    # the file's own animation, by numpy
    fk = glb_forward_kinematics(demo / "character.glb", frames)
    worst_fk = max(np.linalg.norm(np.array(d["positions"][name][k]) - fk[k][name])
                   for k in range(len(frames)) for name in d["bones"])
    print(f"three.js vs BVH {worst_bvh / MM:.5f} mm, three.js vs numpy FK {worst_fk / MM:.5f} mm")
    assert worst_bvh <= 0.1 * MM, f"three.js vs BVH: {worst_bvh / MM:.4f} mm"
    assert worst_fk <= 0.01 * MM, f"three.js vs numpy FK of the file: {worst_fk / MM:.4f} mm"


def test_three_js_interpolates_between_keyframes(demo):
    cal = json.loads((demo / "calibration.json").read_text())
    fps = cal["fps"]
    d = three_js(demo / "character.glb", [100.5 / fps])
    fk = glb_forward_kinematics(demo / "character.glb", [100, 101])
    for name in ["HumanoidRoot", "l_ankle", "r_wrist"]:
        mid = (fk[0][name] + fk[1][name]) / 2
        # LINEAR: translation lerp, rotations slerp; between two close keyframes the
        # joint lies within 1 mm of the midpoint of its neighbours
        assert np.linalg.norm(np.array(d["positions"][name][0]) - mid) < 1e-3


@pytest.mark.parametrize("asset", ["RobotExpressive.glb", "CesiumMan.glb", "RiggedFigure.glb"])
def test_users_characters_load_in_three_js(asset, tmp_path):
    subprocess.run([BIN, "solve", "--demo", "--quiet", "--character", str(ROOT / "data/gltf" / asset),
                    "--out", str(tmp_path)], check=True)
    d = three_js(tmp_path / "character.glb", [0.0, 5.0])
    assert d["skinned_meshes"] >= 1 and d["vertices"] > 100
    assert "l_wrist" in d["bones"] and "skullbase" in d["bones"]
    head = np.array(d["positions"]["skullbase"][0])
    ankle = np.array(d["positions"]["l_ankle"][0])
    assert head[1] - ankle[1] > 1.0, "standing, Y-up"
