"""Ctrl-C in Python: a long call raises KeyboardInterrupt within a second of
SIGINT, leaves no partial outputs, and the interpreter goes on working."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).parents[1]

# The child builds a long take (the simulated clip repeated), says when it
# starts the call named on its command line, and reports how the call ended.
CHILD = r"""
import json, sys, time, warnings
from pathlib import Path
import numpy as np
import bodycal

warnings.simplefilter("ignore", bodycal.BodycalWarning)
call, out = sys.argv[1], Path(sys.argv[2])
take, _ = bodycal.simulate(sys.argv[3], noise="realistic", seed=4)
reps = 150
big = bodycal.Take(np.tile(take.positions, (reps, 1, 1)), quaternions=np.tile(take.quaternions, (reps, 1, 1)),
                   sensors=take.sensors, fps=take.fps)
small = take.slice(0, 300)
motion = bodycal.solve(big, threads=1) if call == "write" else None
print(json.dumps({"ready": big.frames}), flush=True)
t0 = time.monotonic()
try:
    if call == "solve":
        bodycal.solve(big, threads=1)
    elif call == "calibrate":
        bodycal.calibrate(big, threads=1)
    else:
        for _ in range(50):
            motion.write_outputs(out)
    result = "finished"
except KeyboardInterrupt:
    result = "interrupted"
t1 = time.monotonic()
# the interpreter and the module still work
after = bodycal.solve(small, threads=1).frames
print(json.dumps({"result": result, "at": t1, "took": t1 - t0, "after": after}), flush=True)
"""


def interrupt(call: str, out: Path, delay: float = 0.4) -> dict:
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, call, str(out), str(ROOT / "data/cmu/131_01.bvh")],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        ready = json.loads(proc.stdout.readline())
        assert ready["ready"] > 100_000
        time.sleep(delay)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        outcome = json.loads(proc.stdout.readline())
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()
    outcome["latency"] = outcome["at"] - sent
    return outcome


def test_ctrl_c_interrupts_a_long_solve_within_a_second(tmp_path):
    r = interrupt("solve", tmp_path / "out")
    assert r["result"] == "interrupted", r
    assert r["latency"] < 1.0, r
    assert r["after"] == 300


def test_ctrl_c_interrupts_a_long_calibration_within_a_second(tmp_path):
    r = interrupt("calibrate", tmp_path / "out", delay=0.2)
    assert r["result"] == "interrupted", r
    assert r["latency"] < 1.0, r
    assert r["after"] == 300


def test_ctrl_c_while_writing_outputs_leaves_no_partial_file(tmp_path):
    out = tmp_path / "out"
    r = interrupt("write", out, delay=0.3)
    assert r["result"] == "interrupted", r
    assert r["latency"] < 1.0, r
    # every file in the folder is complete: no temporary names left behind, and
    # the BVH (the biggest file) has every frame of the take
    names = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert all(not n.startswith(".") or n == ".bodycal-run" for n in names), names
    bvh = out / "motion.bvh"
    if bvh.exists():
        text = bvh.read_text()
        frames = int(text.split("Frames:")[1].split()[0])
        motion_lines = text.split("Frame Time:")[1].strip().splitlines()[1:]
        assert len(motion_lines) == frames
