"""benchmarks/seed_scan.py's counting of one `eval --json` line and its seed ranges (the pure
functions; running the scan itself is a benchmark, docs/accuracy.md)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
spec = importlib.util.spec_from_file_location("seed_scan", ROOT / "benchmarks" / "seed_scan.py")
scan = importlib.util.module_from_spec(spec)
spec.loader.exec_module(scan)


def line():
    joints = [
        {"name": "l_hip", "scored": True, "median_mm": 3.0, "spread": {"radius95_mm": 10.0}},
        {"name": "l_knee", "scored": True, "median_mm": 12.0, "spread": {"radius95_mm": 8.0}},
        # no stated radius, and not scored: counted in neither
        {"name": "l_ankle", "scored": True, "median_mm": 30.0, "spread": None},
        {"name": "l_sternoclavicular", "scored": False, "median_mm": 50.0, "spread": {"radius95_mm": 1.0}},
    ]
    bones = {
        "l_thigh": {"from": "data", "lo95_mm": 400.0, "hi95_mm": 410.0, "true_mm": 405.0},
        "l_calf": {"from": "data", "lo95_mm": 380.0, "hi95_mm": 390.0, "true_mm": 391.0},
        # a length from a prior is not among the bones the data measure
        "l_forearm": {"from": "prior", "lo95_mm": 0.0, "hi95_mm": 1.0, "true_mm": 250.0},
    }
    return {"noise": "realistic", "joints": joints, "bone_spreads": bones}


def test_one_line_is_counted():
    t = scan.empty()
    beyond, worst = scan.count(t, line())
    assert (t["joints"], t["within"], t["bones"], t["in"]) == (2, 1, 2, 1)
    # the worst scored joint, radius or not
    assert t["worst"] == [30.0] and worst["name"] == "l_ankle"
    assert [(round(b[0], 3), b[3]["name"]) for b in beyond] == [(1.5, "l_knee")]
    scan.count(t, line())
    assert (t["joints"], t["within"], t["bones"], t["in"], len(t["worst"])) == (4, 2, 4, 2, 2)


def test_seed_ranges():
    assert scan.seeds("7") == [7]
    assert scan.seeds("2-5") == [2, 3, 4, 5]
    for bad in ["5-3", "-1"]:
        with pytest.raises((argparse.ArgumentTypeError, ValueError)):
            scan.seeds(bad)


def test_take_lengths():
    # the suite's short and long takes, or N frames with the clips repeated as often as needed
    assert scan.take_length("short", None, 3343) == (scan.S.SHORT, 1)
    assert scan.take_length("long", None, 3343) == (0, 4)
    assert scan.take_length("1200 frames", 1200, 3343) == (1200, 1)
    assert scan.take_length("1200 frames", 1200, 500) == (1200, 3)
    assert scan.take_length("3343 frames", 3343, 3343) == (3343, 1)
