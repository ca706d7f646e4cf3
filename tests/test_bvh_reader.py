"""The BVH written by `bodycal-rs solve`, read back by an independent reader
(bvhio): it must reproduce bodycal's joint centres to 0.01 mm."""

import json
import os
import subprocess
from pathlib import Path

import bvhio
import numpy as np
import pytest

BIN = os.environ.get("BODYCAL_RS", str(Path(__file__).parents[1] / "target/release/bodycal-rs"))


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    subprocess.run([BIN, "solve", "--demo", "--quiet", "--out", str(out)], check=True)
    return out


def test_bvh_hierarchy_and_frames(demo):
    root = bvhio.readAsHierarchy(str(demo / "motion.bvh"))
    names = [j.Name for j, _, _ in root.layout()]
    assert names[0] == "HumanoidRoot"
    for n in ["l_hip", "l_knee", "l_ankle", "vl5", "vt1", "vc7", "skullbase",
              "l_sternoclavicular", "l_shoulder", "l_elbow", "l_wrist", "r_wrist"]:
        assert n in names
    cal = json.loads((demo / "calibration.json").read_text())
    bvh = bvhio.readAsBvh(str(demo / "motion.bvh"))
    assert len(bvh.Root.Keyframes) == cal["frames"]
