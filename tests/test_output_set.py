"""The outputs of a run replace the previous ones as a set (docs/formats.md,
"The output set"): a solve killed at any moment leaves the directory with
one complete set (its `.bodycal-run` marker matches the files, byte for byte
those of an uninterrupted run) or, in the one crash window, a pending move
that `info DIR` reports and the next run completes; after the next run no
litter is left. Python's `Motion.write_outputs` goes the same way."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import time
import warnings
from pathlib import Path

import pytest

import bodycal

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
CLIP = ROOT / "data/cmu/131_01.bvh"
KILLS = int(os.environ.get("BODYCAL_KILLS", "40"))
# the sets the runs alternate between: a file of one that the other lacks
# must be removed by the move
VARIANTS = [[], ["--character", "none", "--export", "positions-csv"]]


def cli(*args, check=True) -> subprocess.CompletedProcess[str]:
    return subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, check=check, timeout=120)


@pytest.fixture(scope="module")
def take(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("take")
    cli("simulate", CLIP, "--out", d / "full.csv", "--truth", d / "truth.json", "--seed", "5", "--quiet")
    lines = (d / "full.csv").read_text().splitlines()
    (d / "take.csv").write_text("\n".join(lines[: 1 + 17 * 400]) + "\n")
    return d / "take.csv"


def marker(d: Path) -> dict[str, int]:
    lines = (d / ".bodycal-run").read_text().splitlines()
    assert lines[0] == "bodycal-run/1"
    return {name: int(size) for name, size in (line.rsplit(" ", 1) for line in lines[1:])}


def litter(d: Path) -> list[str]:
    return sorted(n for n in os.listdir(d) if n.startswith(".bodycal-staging") or n.endswith(".part")
                  or n == ".bodycal-run.pending")


def set_files(d: Path) -> set[str]:
    return {n for n in os.listdir(d) if not n.startswith(".")}


def test_a_killed_solve_leaves_one_complete_set(take, tmp_path):
    # the sets an uninterrupted run writes, for comparison byte for byte
    refs = []
    for k, extra in enumerate(VARIANTS):
        ref = tmp_path / f"ref{k}"
        t0 = time.monotonic()
        cli("solve", take, "--out", ref, "--quiet", *extra)
        refs.append((ref, marker(ref), time.monotonic() - t0))
        assert set(marker(ref)) == set_files(ref)
    assert set(refs[0][1]) != set(refs[1][1])
    duration = max(r[2] for r in refs)
    out = tmp_path / "out"
    cli("solve", take, "--out", out, "--quiet")
    rng = random.Random(11)
    windows = complete = 0
    for i in range(KILLS):
        extra = VARIANTS[i % 2]
        p = subprocess.Popen([BIN, "solve", str(take), "--out", str(out), "--quiet", *extra],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        # most kills land in the writing at the end of the run
        time.sleep(duration * (rng.uniform(0.6, 1.05) if rng.random() < 0.8 else rng.uniform(0.0, 0.6)))
        p.send_signal(signal.SIGKILL)
        p.wait()
        info = cli("info", out).stdout
        if (out / ".bodycal-run.pending").exists():
            windows += 1
            assert "interrupted" in info and "the next solve" in info, info
            continue
        files = marker(out)
        ref = next(r for r in refs if set(r[1]) == set(files))
        assert files == ref[1]
        assert set_files(out) == set(files), "files of two sets"
        for name in files:
            assert (out / name).read_bytes() == (ref[0] / name).read_bytes(), name
        assert "a complete set" in info, info
        complete += 1
    print(f"{KILLS} kills: {complete} left a complete set, {windows} the pending move of the crash window")
    # the next run completes any move and clears what the killed runs left
    cli("solve", take, "--out", out, "--quiet")
    assert litter(out) == []
    assert marker(out) == refs[0][1] and set_files(out) == set(refs[0][1])
    assert "a complete set" in cli("info", out).stdout


def test_the_crash_window_is_recovered_by_the_next_run(take, tmp_path):
    """A run killed between its pending marker and its final marker (made
    here by hand: a dead run's staging directory, half moved in)."""
    out = tmp_path / "out"
    cli("solve", take, "--out", out, "--quiet", "--character", "none")
    ref = tmp_path / "ref"
    cli("solve", take, "--out", ref, "--quiet")
    dead = 999_999_999
    stage = out / f".bodycal-staging.{dead}.0"
    stage.mkdir()
    files = marker(ref)
    for name in files:
        (stage / name).write_bytes((ref / name).read_bytes())
    (stage / ".bodycal-run").write_text((ref / ".bodycal-run").read_text())
    (out / ".bodycal-run.pending").write_text(stage.name + "\n")
    (out / ".bodycal-run").unlink()
    os.replace(stage / "motion.bvh", out / "motion.bvh")  # moved before the crash
    (out / f".report.html.{dead}.4.part").write_text("half")
    info = cli("info", out).stdout
    assert "interrupted" in info and "leftovers" in info, info
    cli("solve", take, "--out", out, "--quiet")
    assert litter(out) == [] and marker(out) == files and set_files(out) == set(files)


def test_out_is_checked_before_any_work(take, tmp_path):
    (tmp_path / "f").write_text("")
    for bad in (tmp_path / "f", tmp_path / "f/sub"):
        r = cli("solve", take, "--out", bad, "--quiet", check=False)
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("error:") == 1 and str(bad) in r.stderr, r.stderr
        assert "cannot write the outputs here" in r.stderr


def test_python_writes_the_same_set(take, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        t = bodycal.read_take(take)
        full = bodycal.solve(t)
        bare = bodycal.solve(t, character="none")
    out = tmp_path / "py"
    written = full.write_outputs(out)
    assert "character.glb" in {Path(p).name for p in written}
    (out / "notes.txt").write_text("mine")
    (out / ".motion.bvh.999999999.1.part").write_text("a dead run's")
    cli("solve", take, "--out", tmp_path / "cli", "--quiet", "--character", "none")
    written = bare.write_outputs(out)
    assert not (out / "character.glb").exists(), "the earlier run's character is not of this set"
    assert (out / "notes.txt").read_text() == "mine"
    assert litter(out) == []
    assert marker(out) == marker(tmp_path / "cli")
    assert sorted(Path(p).name for p in written) == sorted(marker(out))
    with pytest.raises(bodycal.BodycalIOError, match="cannot write the outputs here"):
        bare.write_outputs(out / "notes.txt")
