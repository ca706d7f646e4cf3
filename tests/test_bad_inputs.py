"""Bad inputs and what each gets, on the command line and in Python: every
case runs here, and the table it makes must equal docs/bad-inputs.md
(regenerate it with BODYCAL_WRITE_TABLE=1 after a deliberate change).

A bad input is refused with exit code 2 (a Python exception of the
documented class) and a message naming the file and line or key; never a
panic (exit 3), never a hang, never an output file. The inputs that used to
fail and are now solved (a long chain, float16 arrays) are solved with
finite numbers."""

from __future__ import annotations

import json
import os
import re
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
CLIP = ROOT / "data/cmu/131_01.bvh"
TABLE = ROOT / "docs/bad-inputs.md"
FRAMES = 300


def run(*args, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([BIN, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The files of every case, in one directory (the cases name them relatively)."""
    d = tmp_path_factory.mktemp("bad")
    full = d / "full.csv"
    r = run("simulate", CLIP, "--out", full, "--truth", d / "truth.json", "--seed", "3", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    lines = full.read_text().splitlines()
    sensors = []
    for line in lines[1:]:
        s = line.split(",")[2]
        if s in sensors:
            break
        sensors.append(s)
    n = len(sensors)
    small = lines[: 1 + FRAMES * n]
    (d / "take.csv").write_text("\n".join(small) + "\n")
    rows = [line.split(",") for line in small[1:]]
    pos = np.array([[float(x) for x in r[3:6]] for r in rows]).reshape(FRAMES, n, 3)
    quat = np.array([[float(x) for x in r[6:10]] for r in rows]).reshape(FRAMES, n, 4)
    np.save(d / "positions.npy", pos)
    np.save(d / "quaternions.npy", quat)
    (d / "sensors.json").write_text(json.dumps(sensors))
    bad = pos.copy()
    bad[5, 3, 1] = np.inf
    np.savez(d / "inf.npz", positions=bad, quaternions=quat, sensors=np.array(sensors), fps=np.float64(120.0))
    np.savez(d / "f16.npz", positions=pos.astype(np.float16), quaternions=quat.astype(np.float16),
             sensors=np.array(sensors), fps=np.float64(120.0))
    hand = [",".join(r[:3] + ["1e308"] * 3 + r[6:]) if r[2] == "l_hand" else ",".join(r) for r in rows]
    (d / "far.csv").write_text("\n".join([small[0], *hand]) + "\n")

    default = run("template", cwd=d).stdout
    (d / "default.toml").write_text(default)

    def prior(value: str) -> str:
        i = default.index('joint = "l_knee"')
        j = default.index("prior =", i)
        k = default.index("\n", j)
        return default[:j] + f"prior = [{value}, 0.4867, 0.0308]" + default[k:]

    (d / "prior-inf.toml").write_text(prior("inf"))
    (d / "prior-huge.toml").write_text(prior("1e300"))
    (d / "prior-nan.toml").write_text(prior("nan"))
    a = default.index('[[segment]]\nname = "l5"')
    b = default.index('[[segment]]\nname = "chest"')
    spine = "".join(
        f'[[segment]]\nname = "v{k}"\nparent = "{"pelvis" if k == 0 else f"v{k - 1}"}"\njoint = "jv{k}"\n'
        f'rest = "+y"\nprior = [0.0028, {1.0568 + 0.4383 * k / 20:.4f}, -0.0776]\n\n'
        for k in range(20)
    )
    (d / "spine20.toml").write_text(default[:a] + spine + default[b:].replace('parent = "t10"', 'parent = "v19"', 1))
    segs = ['[[segment]]\nname = "s0"\nsensor = "s0"\n']
    segs += [f'[[segment]]\nname = "s{k}"\nsensor = "s{k}"\nparent = "s{k - 1}"\njoint = "j{k}"\n'
             for k in range(1, 100_000)]
    (d / "huge.toml").write_text("\n".join(segs))
    (d / "deep.toml").write_text("name = " + "[" * 100_000 + "]" * 100_000 + "\n")
    deep = ["HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xposition Yposition Zposition\n"]
    deep += [f"JOINT j{k}\n{{\nOFFSET 0 1 0\n" for k in range(100_000)]
    deep.append("}\n" * 100_001 + "MOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0\n")
    (d / "deep.bvh").write_text("".join(deep))
    (d / "map.toml").write_text('rate = 120.0\n[[sensor]]\nlabel = "pelvis"\nposition = [1.5, 2, 3]\n'
                                'quaternion = [4, 5, 6, 7]\n')

    r = run("calibrate", "take.csv", "--out", "subject.json", "--quiet", cwd=d)
    assert r.returncode == 0, r.stderr
    subject = json.loads((d / "subject.json").read_text())

    def variant(name: str, change) -> None:
        s = json.loads(json.dumps(subject))
        change(s["model"])
        (d / name).write_text(json.dumps(s))

    lengths = subject["model"]["chain_bone_lengths"]
    variant("chain-zero.json", lambda m: m.update(chain_bone_lengths=[0.0, lengths[1]]))
    variant("chain-huge.json", lambda m: m.update(chain_bone_lengths=[1e308, lengths[1]]))
    variant("chain-negative.json", lambda m: m.update(chain_bone_lengths=[-0.1, lengths[1]]))
    variant("chain-short.json", lambda m: m.update(chain_bone_lengths=[lengths[0]]))
    variant("in-parent.json", lambda m: m["joints"][3].update(in_parent=[1e300, 0, 0]))
    variant("proximal.json", lambda m: m["segments"][2].update(proximal=[1e308, 0, 0]))
    (d / "a-file").write_text("")
    lines = (d / "take.csv").read_text().splitlines()
    lines[40] = ",".join(lines[40].split(",")[:3] + ["inf"] + lines[40].split(",")[4:])
    (d / "inf.csv").write_text("\n".join(lines) + "\n")
    return d


def take_of(d: Path) -> bodycal.Take:
    return bodycal.read_take(d / "take.csv")


def arrays(d: Path, dtype=np.float64, inf=False):
    pos = np.load(d / "positions.npy")
    if inf:
        pos = pos.copy()
        pos[5, 3, 1] = np.inf
    return dict(positions=pos.astype(dtype), quaternions=np.load(d / "quaternions.npy").astype(dtype),
                sensors=json.loads((d / "sensors.json").read_text()), fps=120.0)


def solve(take, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return bodycal.solve(take, **kw)


# (kind, input, CLI arguments or None, Python call or None)
CASES = [
    (1, "template prior `inf`", ["solve", "take.csv", "--template", "prior-inf.toml"],
     lambda d: bodycal.Template.from_toml(d / "prior-inf.toml")),
    (1, "template prior `1e300`", ["solve", "take.csv", "--template", "prior-huge.toml"],
     lambda d: bodycal.Template.from_toml(d / "prior-huge.toml")),
    (1, "template prior `nan`", ["solve", "take.csv", "--template", "prior-nan.toml"],
     lambda d: bodycal.Template.from_toml(d / "prior-nan.toml")),
    (1, "subject: `chain_bone_lengths` 0", ["solve", "take.csv", "--subject", "chain-zero.json"],
     lambda d: solve(take_of(d), subject=d / "chain-zero.json")),
    (1, "subject: `chain_bone_lengths` 1e308", ["solve", "take.csv", "--subject", "chain-huge.json"],
     lambda d: solve(take_of(d), subject=d / "chain-huge.json")),
    (1, "subject: `chain_bone_lengths` negative", ["solve", "take.csv", "--subject", "chain-negative.json"],
     lambda d: solve(take_of(d), subject=d / "chain-negative.json")),
    (1, "subject: `in_parent` 1e300", ["solve", "take.csv", "--subject", "in-parent.json"],
     lambda d: solve(take_of(d), subject=d / "in-parent.json")),
    (1, "subject: `proximal` 1e308", ["solve", "take.csv", "--subject", "proximal.json"],
     lambda d: solve(take_of(d), subject=d / "proximal.json")),
    (1, "`--fps 1e-300`", ["solve", "take.csv", "--fps", "1e-300"],
     lambda d: bodycal.read_take(d / "take.csv", fps=1e-300)),
    (1, "`--fps 1e300`", ["solve", "take.csv", "--fps", "1e300"],
     lambda d: bodycal.read_take(d / "take.csv", fps=1e300)),
    (1, "array take at 1e300 frames per second", None,
     lambda d: bodycal.Take(**{**arrays(d), "fps": 1e300})),
    (2, "template: an unsensored chain of 20 segments", ["solve", "take.csv", "--template", "spine20.toml"],
     lambda d: solve(take_of(d), template=d / "spine20.toml")),
    (2, "subject: `chain_bone_lengths` shorter than its chains", ["solve", "take.csv", "--subject", "chain-short.json"],
     lambda d: solve(take_of(d), subject=d / "chain-short.json")),
    (3, "`--threads 10000`", ["solve", "take.csv", "--threads", "10000"],
     lambda d: solve(take_of(d), threads=10000)),
    (5, "`--out` an existing file", ["solve", "take.csv", "--out", "a-file"],
     lambda d: solve(take_of(d)).write_outputs(d / "a-file")),
    (5, "`--out` below a file", ["solve", "take.csv", "--out", "a-file/out"],
     lambda d: solve(take_of(d)).write_outputs(d / "a-file/out")),
    (8, "`inf` in a CSV take", ["solve", "inf.csv"], lambda d: bodycal.read_take(d / "inf.csv")),
    (8, "`inf` in an NPZ take", ["solve", "inf.npz"], lambda d: bodycal.read_take(d / "inf.npz")),
    (8, "`inf` in `bodycal.Take` arrays", None, lambda d: bodycal.Take(**arrays(d, inf=True))),
    (8, "float16 NPZ take", ["solve", "f16.npz"], lambda d: solve(bodycal.read_take(d / "f16.npz"))),
    (8, "float16 `bodycal.Take` arrays", None, lambda d: solve(bodycal.Take(**arrays(d, np.float16)))),
    (8, "float128 `bodycal.Take` arrays", None,
     lambda d: bodycal.Take(**arrays(d, np.longdouble)) if np.dtype(np.longdouble).itemsize > 8
     else pytest.skip("no extended precision here")),
    (8, "BVH with 100 000 nested joints", ["simulate", "deep.bvh", "--out", "sim.csv", "--truth", "sim.json"],
     lambda d: bodycal.simulate(d / "deep.bvh")),
    (8, "template with 100 000 segments", ["solve", "take.csv", "--template", "huge.toml"],
     lambda d: bodycal.Template.from_toml(d / "huge.toml")),
    (8, "template nested 100 000 deep", ["solve", "take.csv", "--template", "deep.toml"],
     lambda d: bodycal.Template.from_toml(d / "deep.toml")),
    (8, "column map: column `1.5`", ["solve", "take.csv", "--column-map", "map.toml"],
     lambda d: bodycal.read_take(d / "take.csv", column_map=d / "map.toml")),
    (8, "a sensor at 1e308 m in every frame", ["solve", "far.csv"], lambda d: bodycal.read_take(d / "far.csv")),
]


def normalise(text: str, d: Path) -> str:
    text = text.replace(str(d) + "/", "").replace(str(d), ".")
    text = re.sub(r"at most \d+ \(4 per core of this machine's \d+\)", "at most 4 per core (N)", text)
    return text.strip().replace("|", "\\|")


def cli_outcome(args, d: Path) -> str:
    out = [] if "--out" in args or args[0] != "solve" else ["--out", "out"]
    if args[0] == "solve" and "--out" not in args:
        (d / "out").exists() and subprocess.run(["rm", "-rf", str(d / "out")])
    r = run(*args, *out, "--quiet", cwd=d)
    assert r.returncode in (0, 2), f"{args}: exit {r.returncode}: {r.stderr}"
    assert "panicked" not in r.stderr and "internal error" not in r.stderr, r.stderr
    errors = [line for line in r.stderr.splitlines() if "error:" in line]
    if r.returncode == 0:
        if args[0] == "solve":
            bvh = (d / "out/motion.bvh").read_text()
            assert "NaN" not in bvh and "inf" not in bvh
        return "exit 0: solved"
    assert len(errors) == 1, r.stderr  # said once
    if args[0] == "solve" and "--out" not in args:
        assert not (d / "out/motion.bvh").exists(), "no output for a refused input"
    return "exit 2: " + normalise(errors[0].split("error: ", 1)[1], d)


def py_outcome(call, d: Path) -> str:
    try:
        result = call(d)
    except bodycal.BodycalError as e:
        assert not isinstance(e, bodycal.InternalError), e
        return f"`{type(e).__name__}`: {normalise(str(e), d)}"
    if isinstance(result, bodycal.Motion):
        assert np.isfinite(result.joint_positions).all()
        return "solved"
    return "accepted"


def table(inputs: Path) -> str:
    kinds = {1: "numbers", 2: "capacity", 3: "threads", 5: "output", 8: "rules"}
    rows = ["| kind | input | `bodycal-rs` | Python |", "|---|---|---|---|"]
    for finding, what, args, call in CASES:
        cli = cli_outcome(args, inputs) if args else "—"
        py = py_outcome(call, inputs) if call else "—"
        rows.append(f"| {kinds[finding]} | {what} | {cli} | {py} |")
    head = TABLE.read_text().split("<!-- table -->")[0] if TABLE.exists() else "# Bad inputs\n\n"
    return head + "<!-- table -->\n" + "\n".join(rows) + "\n"


def test_every_bad_input_gets_what_the_table_says(inputs):
    text = table(inputs)
    if os.environ.get("BODYCAL_WRITE_TABLE"):
        TABLE.write_text(text)
    assert TABLE.read_text() == text, "docs/bad-inputs.md differs from what the cases get (BODYCAL_WRITE_TABLE=1)"
