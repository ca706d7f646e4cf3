"""Python and the CLI (`bodycal-rs`, path from $BODYCAL_RS) give the same
numbers, byte for byte, on the same take and options; the Python keyword
options are the CLI's flags one to one (same names, same defaults)."""

from __future__ import annotations

import inspect
import os
import re
import subprocess
import warnings
from pathlib import Path

import pytest

import bodycal

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
CLIP = ROOT / "data/cmu/131_01.bvh"


def cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([BIN, *map(str, args)], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def take_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    cli("simulate", CLIP, "--out", d / "take.csv", "--truth", d / "truth.json", "--seed", "7", "--quiet")
    return d / "take.csv"


def py_solve(take_csv: Path, out: Path, **options) -> bodycal.Motion:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        motion = bodycal.solve(bodycal.read_take(take_csv), **options)
    motion.write_outputs(out)
    return motion


def same_files(a: Path, b: Path, names=("calibration.json", "motion.bvh")):
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n


def test_solve_gives_the_cli_bytes(take_csv, tmp_path):
    cli("solve", take_csv, "--out", tmp_path / "cli", "--quiet")
    py_solve(take_csv, tmp_path / "py")
    same_files(tmp_path / "cli", tmp_path / "py")


def test_solve_options_reach_the_core_as_the_flags_do(take_csv, tmp_path):
    flags = ["--steps", "40", "--tolerance-mm", "0.05", "--spring", "3.0", "--anchor", "0.5", "--cold-start",
             "--stride", "2", "--min-rotation", "0.5", "--tpose-frame", "10", "--bvh-units", "cm", "--threads", "1"]
    cli("solve", take_csv, "--out", tmp_path / "cli", "--quiet", *flags)
    options = dict(steps=40, tolerance_mm=0.05, spring=3.0, anchor=0.5, cold_start=True, stride=2,
                   min_rotation=0.5, tpose_frame=10, bvh_units="cm", threads=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.NotConvergedWarning)
        py_solve(take_csv, tmp_path / "py", **options)
    same_files(tmp_path / "cli", tmp_path / "py")


def test_start_and_end_give_the_cli_bytes(take_csv, tmp_path):
    cli("solve", take_csv, "--out", tmp_path / "cli", "--start", "1.5s", "--end", "400", "--quiet")
    py_solve(take_csv, tmp_path / "py", start=1.5, end=400)
    same_files(tmp_path / "cli", tmp_path / "py")
    cli("calibrate", take_csv, "--out", tmp_path / "cli.json", "--start", "20", "--end", "2.5s", "--quiet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        bodycal.calibrate(bodycal.read_take(take_csv), start="20", end="2.5s").to_json(tmp_path / "py.json")
    assert (tmp_path / "cli.json").read_bytes() == (tmp_path / "py.json").read_bytes()


def test_calibrate_gives_the_cli_subject_file(take_csv, tmp_path):
    cli("calibrate", take_csv, "--out", tmp_path / "cli.json", "--quiet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        bodycal.calibrate(bodycal.read_take(take_csv)).to_json(tmp_path / "py.json")
    assert (tmp_path / "cli.json").read_bytes() == (tmp_path / "py.json").read_bytes()


def test_simulate_gives_the_cli_take_and_truth(tmp_path):
    cli("simulate", CLIP, "--out", tmp_path / "cli.csv", "--truth", tmp_path / "cli.json", "--noise", "hard",
        "--seed", "5", "--quiet")
    take, truth = bodycal.simulate(CLIP, noise="hard", seed=5)
    take.write(tmp_path / "py.csv")
    truth.to_json(tmp_path / "py.json")
    assert (tmp_path / "cli.csv").read_bytes() == (tmp_path / "py.csv").read_bytes()
    assert (tmp_path / "cli.json").read_bytes() == (tmp_path / "py.json").read_bytes()


def test_a_reused_subject_gives_the_cli_bytes(take_csv, tmp_path):
    """calibrate + solve --subject (CLI) = calibrate + solve(calibration=) = solve(subject=)."""
    cli("calibrate", take_csv, "--out", tmp_path / "subject.json", "--quiet")
    cli("solve", take_csv, "--subject", tmp_path / "subject.json", "--out", tmp_path / "cli", "--quiet")
    take = bodycal.read_take(take_csv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        bodycal.solve(take, calibration=bodycal.calibrate(take)).write_outputs(tmp_path / "py1")
        bodycal.solve(take, subject=tmp_path / "subject.json").write_outputs(tmp_path / "py2")
    same_files(tmp_path / "cli", tmp_path / "py1")
    same_files(tmp_path / "cli", tmp_path / "py2")


# -- the options are the flags --------------------------------------------------

def help_defaults(command: str) -> dict[str, str | None]:
    """Flag name -> its `[default: X]` in `bodycal-rs COMMAND --help` (None without one)."""
    text = cli(command, "--help").stdout
    blocks: dict[str, str] = {}
    current = None
    for line in text.splitlines():
        m = re.match(r"^\s+(?:-\w, )?--([a-z-]+)", line)
        if m:
            current = m.group(1)
            blocks[current] = line
        elif current and line.startswith(" " * 10):
            blocks[current] += " " + line.strip()
        else:
            current = None
    blocks.pop("help", None)
    out = {}
    for flag, block in blocks.items():
        m = re.search(r"\[default: ([^\]]+)\]", block)
        out[flag] = m.group(1) if m else None
    return out


# Flags whose keyword has the same name and other values: --progress bar|json|none
# draws on stderr; progress= is a callable (or True: a tqdm bar), default None.
OTHER_VALUES = {"progress"}

# CLI flags that are not keyword options of the same function, and where they went.
ELSEWHERE = {
    "solve": {"demo": "bodycal.simulate", "out": "Motion.write_outputs", "units": "read_take", "fps": "read_take",
              "column-map": "read_take", "quaternion-order": "read_take",
              "quiet": "warnings filters", "strict": "Motion.verdict (exit 4: CLI only)"},
    "calibrate": {"out": "Calibration.to_json", "units": "read_take", "fps": "read_take", "column-map": "read_take",
                  "quaternion-order": "read_take", "quiet": "warnings filters",
                  "strict": "Calibration.verdict (exit 4: CLI only)"},
    "simulate": {"out": "Take.write", "truth": "Truth.to_json", "quiet": "not offered"},
}


def same_default(cli_default: str | None, py_default) -> bool:
    if cli_default is None:
        return py_default in (None, False)
    if isinstance(py_default, bool):
        return cli_default == str(py_default).lower()
    if isinstance(py_default, (int, float)):
        return float(cli_default) == float(py_default)
    return cli_default == py_default


@pytest.mark.parametrize("command", ["solve", "calibrate", "simulate"])
def test_keyword_options_mirror_the_flags(command):
    func = {"solve": bodycal.solve, "calibrate": bodycal.calibrate, "simulate": bodycal.simulate}[command]
    params = inspect.signature(func).parameters
    flags = help_defaults(command)
    for flag, default in flags.items():
        name = flag.replace("-", "_")
        if flag in ELSEWHERE[command]:
            assert name not in params
            continue
        assert name in params, f"--{flag} has no keyword {name}= in bodycal.{command}"
        if flag in OTHER_VALUES:
            assert params[name].default is None, flag
            continue
        assert same_default(default, params[name].default), (flag, default, params[name].default)
    # and the other way round: every option is a flag
    positional = {"solve": {"take", "calibration"}, "calibrate": {"take"}, "simulate": {"bvh_paths"}}[command]
    for name in params:
        assert name in positional or name.replace("_", "-") in flags, name
    # reading options live on read_take, with the same defaults
    if command != "simulate":
        read = inspect.signature(bodycal.read_take).parameters
        assert same_default(flags["units"], read["units"].default) and read["fps"].default is None
        assert flags["quaternion-order"] is None and read["quaternion_order"].default is None
        assert inspect.signature(bodycal.Take).parameters["quaternion_order"].default is None
