"""character.usda in Blender: Blender's USD importer (Blender 5.0 as the
`bpy` module from PyPI: Debian's Blender is built without USD) makes an
armature of the skeleton's joints, and at a few frames its pose bones'
heads are the BVH's forward kinematics to 0.1 mm (Blender is Z-up: a point
(x, y, z) of the Y-up stage is (x, -z, y) there).

Blender runs in its own Python (`$BODYCAL_BPY_PYTHON`, set up by
scripts/test: bpy pins its own numpy); without it the test is skipped,
except under CI=true, where it fails."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipelines import ROOT, UP_TO_Y, Bvh, solve_demo_clip

BPY = os.environ.get("BODYCAL_BPY_PYTHON", str(ROOT / ".venv-bpy/bin/python"))
FRAMES = [0, 1, 250, 777]
Y_UP_TO_BLENDER = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


@pytest.fixture(scope="module")
def blender():
    if not Path(BPY).exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"no Blender Python at {BPY} (scripts/test installs bpy into .venv-bpy)")
        pytest.skip(f"no Blender Python at {BPY}")
    return BPY


@pytest.mark.parametrize("up", ["+y", "+z"])
def test_blender_imports_the_usd_skeleton_and_motion(blender, up, tmp_path):
    out = solve_demo_clip(tmp_path, up)
    bvh = Bvh.read(out / "motion.bvh")
    run = subprocess.run([blender, str(ROOT / "tests/blender_usd_check.py"), str(out / "character.usda"),
                          *map(str, FRAMES)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    line = next(l for l in run.stdout.splitlines() if l.startswith("BLENDER-JSON "))
    got = json.loads(line[len("BLENDER-JSON "):])
    ends = [bvh.names[j] + "_end" for j in bvh.ends]
    assert sorted(got["bones"]) == sorted(bvh.names + ends)
    assert got["frame_range"] == [0, len(bvh.root_pos) - 1]
    assert got["meshes"] == ["centre", "left", "right"]
    m = Y_UP_TO_BLENDER @ UP_TO_Y[up]
    worst = 0.0
    for f in FRAMES:
        heads = got["heads"][str(f)]
        _, p, _ = bvh.fk(f)
        for j, name in enumerate(bvh.names):
            worst = max(worst, np.linalg.norm(np.array(heads[name]) - m @ p[j]))
    print(f"Blender {got['version']} ({up} up): pose bone heads vs the BVH: largest difference {worst * 1e3:.5f} mm")
    assert worst < 1e-4
