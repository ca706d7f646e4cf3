"""The README's cheap figures stay true: the accuracy table (`bodycal-rs eval --repeat 6`) and
the real arm's landmark distances (`bodycal-rs landmarks`) are re-run and compared with the
figures written in README.md, each within its rounding (one decimal: 0.05 mm)."""

import os
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
ROUNDING = 0.05 + 1e-9


def bodycal_rs():
    exe = os.environ.get("BODYCAL_RS", str(ROOT / "target" / "release" / "bodycal-rs"))
    if not Path(exe).exists():
        pytest.fail(f"no bodycal-rs at {exe}: build it (cargo build --release -p bodycal-cli) or set BODYCAL_RS")
    return exe


def run(*args):
    p = subprocess.run([bodycal_rs(), *args], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p.stdout


def pair(cell):
    """'2.3 / 5.8' -> (2.3, 5.8)."""
    a, b = (float(x) for x in cell.split("/"))
    return a, b


def close(doc, now, what):
    assert abs(doc - now) <= ROUNDING, f"README says {doc} for {what}; the command gives {now}"


def test_readme_accuracy_table_is_what_eval_prints():
    # the README's rows: | noise | plain eq. (6) | SCoRE | bodycal step 1 | final BVH |
    rows = {}
    for line in README.splitlines():
        m = re.match(r"\| (clean|realistic|hard) \| ([\d.]+ / [\d.]+) \| [^|]+ \| ([\d.]+ / [\d.]+) \| ([\d.]+ / [\d.]+) \|$", line)
        if m:
            rows[m.group(1)] = (pair(m.group(2)), pair(m.group(3)), pair(m.group(4)))
    assert set(rows) == {"clean", "realistic", "hard"}, "the README's accuracy table was not found"
    assert "bodycal-rs eval --repeat 6" in README
    out = run("eval", "--repeat", "6")
    # each level: '## noise: LEVEL (...)' then its table, ending in the median / max row
    levels = re.findall(r"^## noise: (\w+) .*?^\| \*\*median / max\*\* \| \| \| ([^|]+) \| ([^|]+) \| ([^|]+) \|$",
                        out, re.S | re.M)
    assert [l[0] for l in levels] == ["clean", "realistic", "hard"], out[:2000]
    for level, plain, step1, final in levels:
        for name, doc, now in zip(("plain eq. (6)", "step 1", "final BVH"), rows[level],
                                  (pair(plain), pair(step1), pair(final))):
            close(doc[0], now[0], f"{level} {name} median")
            close(doc[1], now[1], f"{level} {name} max")


def test_readme_landmark_distances_are_what_landmarks_prints():
    m = re.search(r"right elbow is ([\d.]+) mm \[([\d.]+), ([\d.]+)\] from the epicondyle midpoint and the\s+"
                  r"wrist ([\d.]+) mm \[([\d.]+), ([\d.]+)\] from the styloid midpoint \(the seed's plain fit: "
                  r"([\d.]+) and ([\d.]+) mm\)", README)
    assert m, "the README's landmark sentence was not found"
    doc = [float(x) for x in m.groups()]
    out = run("landmarks", "data/c3d/kineticstoolkit/kinematics_racing_full.c3d",
              "--template", "data/templates/racing_arm.toml",
              "--joint", "r_elbow=LateralEpicondyleR,MedialEpicondyleR",
              "--joint", "r_wrist=RadialStyloidR,UlnarStyloidR")

    def distance(joint, fit):
        row = re.search(rf"^\| {joint} \| [^|]+ \| {re.escape(fit)} \| \w+ \| \d+ \| ([\d.]+) \[([\d.]+), ([\d.]+)\] \|",
                        out, re.M)
        assert row, f"no {joint} / {fit} row in:\n{out[:1500]}"
        return [float(x) for x in row.groups()]

    now = distance("r_elbow", "bodycal") + distance("r_wrist", "bodycal")
    now += [distance("r_elbow", "plain eq. (6)")[0], distance("r_wrist", "plain eq. (6)")[0]]
    names = ["elbow", "elbow lo", "elbow hi", "wrist", "wrist lo", "wrist hi", "plain elbow", "plain wrist"]
    for name, d, n in zip(names, doc, now):
        close(d, n, name)
