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


def test_the_rigid_reference_is_averaged_over_the_models_per_set_length_and_noise():
    rows = []
    for model, (final, ref) in zip(suite.MODELS, [(3.0, 2.0), (5.0, 2.4), (4.0, 2.2), (4.0, 2.2)]):
        for noise, k in [("realistic", 1.0), ("hard", 2.0)]:
            line = run_json(1.0, median=final * k)
            line["rigid_median_mm"] = ref * k
            rows.append({"set": "walks", "split": "dev", "frames": 300, "model": model, "noise": noise,
                         "s": suite.summarise(line)})
    table = suite.rigid(rows, [("walks", "dev")])
    assert table[2] == "| walks | dev | 300 | 4.0 / 2.2 | 8.0 / 4.4 |"
    # an eval line without the reference (an older binary) gives no number, not a wrong one
    assert "nan" in suite.rigid([dict(r, s=suite.summarise(run_json(1.0))) for r in rows], [("walks", "dev")])[2]


def test_the_what_if_places_one_kind_of_joint_at_its_rigid_reference():
    # the worst joint (12 mm) placed by the plane rule, the forearm's length from a prior
    line = run_json(4.5, "prior", worst=12.0, median=2.0)
    for j in line["joints"]:
        j["rigid_mm"] = 1.5
        j["placement"] = "least squares (eq. 6)"
    line["joints"][0]["placement"] = "hinge: axis meets the plane through l_hip and l_ankle"
    assert not suite.meets("realistic", suite.summarise(line))
    by_rule = suite.what_if(line, "rule")
    assert suite.meets("realistic", suite.summarise(by_rule))
    assert by_rule["joints"][0]["median_mm"] == 1.5 and by_rule["bone_errors_mm"]["l_forearm"] == 0.0
    # the data's joints at their reference leave the rule's joint and the prior's bone
    by_data = suite.what_if(line, "data")
    assert not suite.meets("realistic", suite.summarise(by_data))
    assert by_data["joints"][0]["median_mm"] == 12.0 and by_data["bone_errors_mm"]["l_forearm"] == 4.5
    # the median over the joints is taken again: eleven at 1.5, one at 12
    assert by_data["median_mm"] == 1.5
    assert suite.what_if(line, "both")["joints"][0]["median_mm"] == 1.5
    # the line itself is left as it was
    assert line["joints"][0]["median_mm"] == 12.0 and line["median_mm"] == 2.0


def test_a_short_take_is_within_its_radius_only_when_every_scored_joint_is():
    line = run_json(1.0)
    for j in line["joints"]:
        j["spread"] = {"radius95_mm": 10.0}
    assert suite.within_radius(suite.summarise(line))
    # one joint beyond its radius
    line["joints"][3]["median_mm"] = 10.5
    assert not suite.within_radius(suite.summarise(line))
    # one scored joint that states no radius
    line["joints"][3]["median_mm"] = 2.0
    del line["joints"][5]["spread"]
    assert not suite.within_radius(suite.summarise(line))
    # an unscored joint beyond its radius does not count
    line["joints"][5]["spread"] = {"radius95_mm": 10.0}
    line["joints"][7].update(scored=False, median_mm=50.0)
    assert suite.within_radius(suite.summarise(line))


def test_models_other_than_the_suites_are_run_by_name_and_never_written(tmp_path):
    """`--models` takes the suite's models and `wobble`, refuses others, and `--write` only the
    suite's own four (its tables are those the settings were chosen on)."""
    import subprocess
    import sys

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, str(ROOT / "benchmarks" / "accuracy_suite.py"), *args,
                               "--bodycal", str(tmp_path / "absent")], capture_output=True, text=True)

    bad = run("--models", "proximal,jelly")
    assert bad.returncode != 0 and "--models: jelly: the models are proximal, distal, both, literature, wobble" in bad.stderr
    written = run("--models", "proximal,wobble", "--write", str(tmp_path / "a.md"))
    assert written.returncode != 0 and "the default --models" in written.stderr
    # a known model passes the checks (and stops at the missing binary)
    ok = run("--models", "wobble", "--part", "dev")
    assert ok.returncode != 0 and "absent: not found" in ok.stderr
