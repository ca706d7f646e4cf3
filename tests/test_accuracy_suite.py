"""benchmarks/accuracy_suite.py's scoring of one combination against the issue's targets (the
pure functions; running the suite itself is a benchmark, docs/accuracy.md)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).parents[1]
spec = importlib.util.spec_from_file_location("accuracy_suite", ROOT / "benchmarks" / "accuracy_suite.py")
suite = importlib.util.module_from_spec(spec)
spec.loader.exec_module(suite)


def run_json(forearm_err, forearm_from="data", in_interval=True, worst=5.0, median=2.0):
    """An `eval --json` line: 12 scored limb joints, the left forearm off by `forearm_err` mm."""
    names = [f"{s}_{j}" for s in "lr" for j in ("hip", "knee", "ankle", "shoulder", "elbow", "wrist")]
    joints = [{"name": n, "scored": True, "median_mm": median, "rom_deg": 90.0} for n in names]
    joints[0]["median_mm"] = worst
    bones = {f"{s}_{b}": 0.5 for s in "lr" for b in ("thigh", "calf", "upperarm", "forearm")}
    bones["l_forearm"] = forearm_err
    true = 250.0
    lo, hi = (true - 10, true + 10) if in_interval else (true + 1, true + 20)
    spreads = {"l_forearm": {"true_mm": true, "lo_mm": lo, "hi_mm": hi, "lo95_mm": lo, "hi95_mm": hi,
                             "from": forearm_from, "from_prior": forearm_from != "data"}}
    return {"median_mm": median, "joints": joints, "bone_errors_mm": bones, "bone_spreads": spreads}


def test_a_bone_off_by_more_than_3_mm_misses_the_realistic_targets():
    assert suite.meets("realistic", suite.summarise(run_json(2.9)))
    assert not suite.meets("realistic", suite.summarise(run_json(-3.1)))
    # hard noise has no bone target
    assert suite.meets("hard", suite.summarise(run_json(-3.1)))


def test_a_miss_only_on_an_unmeasured_bone_is_told_apart():
    # the bone's length from a prior, the truth in its interval: a miss on that bone alone
    s = suite.summarise(run_json(4.5, "prior", True))
    assert not suite.meets("realistic", s)
    assert suite.misses_only_unmeasured("realistic", s) is True
    # the same outside its interval
    assert suite.misses_only_unmeasured("realistic", suite.summarise(run_json(4.5, "rule", False))) is False
    # a measured bone, or a miss on a joint as well: not such a miss
    assert suite.misses_only_unmeasured("realistic", suite.summarise(run_json(4.5, "data"))) is None
    assert suite.misses_only_unmeasured("realistic", suite.summarise(run_json(4.5, "prior", worst=9.5))) is None
    assert suite.misses_only_unmeasured("realistic", suite.summarise(run_json(4.5, "prior", median=3.6))) is None
    # a combination that meets every target is not counted
    assert suite.misses_only_unmeasured("realistic", suite.summarise(run_json(1.0, "prior"))) is None
