"""Python `bodycal.solve` against the CLI `bodycal-rs solve` on the same take,
and a numpy step 1 (seed eqs. 1-6 by einsum normal equations) beside
`bodycal.calibrate`.

    python benchmarks/python_vs_cli.py [--frames 24707] [--repeats 3] [--bin PATH]

The take: the bundled CMU 131 walks (131_01+02+03, 3343 frames) repeated and
simulated with realistic noise (seed 1), sliced to --frames, written as CSV.
Both sides do the same work: read the CSV, solve (steps 1-3), write
motion.bvh and calibration.json (checked byte-identical). Wall clock, best of
--repeats; the CLI's time includes its process start.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

import bodycal

ROOT = Path(__file__).resolve().parents[1]
CLIPS = [ROOT / f"data/cmu/131_0{k}.bvh" for k in (1, 2, 3)]


def step1_numpy(P: np.ndarray, R: np.ndarray, valid: np.ndarray, pairs: list[tuple[int, int]]):
    """Seed eq. (6) for every (parent sensor, child sensor) pair through its
    normal equations QᵀQ u = Qᵀd, summed with einsum and solved by pinv."""
    out = []
    for i, j in pairs:
        both = valid[:, i] & valid[:, j]
        Ri, Rj = R[both, i], R[both, j]
        d = P[both, j] - P[both, i]  # eq. (1)
        n = len(d)
        M = np.einsum("kab,kac->bc", Rj, Ri, optimize=True)
        b = np.concatenate([-np.einsum("kab,ka->b", Rj, d, optimize=True), np.einsum("kab,ka->b", Ri, d, optimize=True)])
        A = np.block([[n * np.eye(3), -M], [-M.T, n * np.eye(3)]])
        u = np.linalg.pinv(A, hermitian=True) @ b
        out.append((u[:3], u[3:], np.sqrt(np.maximum(np.linalg.eigvalsh(A), 0))))
    return out


def best(f, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = f()
        times.append(time.perf_counter() - t0)
    return min(times), result


def cpu_seconds() -> float:
    """CPU time (user + system) of this process and its finished children."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def timed(f) -> tuple[float, float]:
    """(wall, cpu) seconds of one call."""
    c0, t0 = cpu_seconds(), time.perf_counter()
    f()
    return time.perf_counter() - t0, cpu_seconds() - c0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=24707)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--bin", default=os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs")))
    a = ap.parse_args()
    warnings.simplefilter("ignore", bodycal.BodycalWarning)

    reps = -(-a.frames // 3343)
    take, _ = bodycal.simulate(CLIPS * reps, noise="realistic", seed=1)
    take = take.slice(0, a.frames)
    tmp = Path(tempfile.mkdtemp(prefix="bodycal-bench-"))
    csv = tmp / "take.csv"
    take.write(csv)
    print(f"take: {take.frames} frames x {len(take.sensors)} sensors at {take.fps:.1f} fps ({csv})")
    print(f"threads: {os.cpu_count()} cores; CLI {a.bin}")

    def cli():
        subprocess.run([a.bin, "solve", str(csv), "--out", str(tmp / "cli"), "--quiet"], check=True)

    def py():
        m = bodycal.solve(bodycal.read_take(csv))
        m.write_outputs(tmp / "py")
        return m

    # interleaved, so that a slow phase of the machine hits both sides alike;
    # CPU time as well as wall clock, since other work on the machine slows
    # the wall clock of either side at random
    runs_cli, runs_py = [], []
    for _ in range(a.repeats):
        runs_cli.append(timed(cli))
        runs_py.append(timed(py))
    t_cli, c_cli = min(r[0] for r in runs_cli), min(r[1] for r in runs_cli)
    t_py, c_py = min(r[0] for r in runs_py), min(r[1] for r in runs_py)
    for name in ("calibration.json", "motion.bvh"):
        same = (tmp / "cli" / name).read_bytes() == (tmp / "py" / name).read_bytes()
        print(f"{name}: {'identical' if same else 'DIFFERENT'}")
    # the CLI's own split (read, solve, write) from its summary line
    r = subprocess.run([a.bin, "solve", str(csv), "--out", str(tmp / "cli2"), "--progress", "none"],
                       check=True, capture_output=True, text=True)
    split = re.search(r"time: read ([\d.]+) s, solve ([\d.]+) s, write ([\d.]+) s", r.stderr)
    read = bodycal.read_take(csv)  # the CSV's rounded numbers, as the CLI sees them
    t_solve_py, _ = best(lambda: bodycal.solve(read), a.repeats)

    print(f"\nsolve, read CSV + steps 1-3 + write outputs (best of {a.repeats}):")
    print("                            wall clock    CPU time")
    print(f"  CLI  bodycal-rs solve     {t_cli:8.3f} s  {c_cli:8.3f} s")
    print(f"  Python bodycal.solve      {t_py:8.3f} s  {c_py:8.3f} s")
    print(f"  Python vs CLI             {100 * (t_py / t_cli - 1):+7.1f} %   {100 * (c_py / c_cli - 1):+7.1f} %")
    print("  all runs (wall, cpu):", "CLI", [f"{w:.2f}/{c:.2f}" for w, c in runs_cli],
          "Python", [f"{w:.2f}/{c:.2f}" for w, c in runs_py])
    if split:
        print(f"  steps 1-3 alone: CLI {float(split.group(2)):.3f} s (its summary), Python {t_solve_py:.3f} s")

    cal = bodycal.calibrate(take)
    d = cal.to_dict()
    sensor = {seg: v["sensor"] for seg, v in d["segments"].items()}
    fitted = [j for j in cal.joints.values() if j.singular_values is not None]
    pairs = [(take.sensors.index(sensor[j.parent_segment]), take.sensors.index(sensor[j.child_segment])) for j in fitted]
    P, R, valid = take.positions, take.rotations, take.valid
    t_np, ref = best(lambda: step1_numpy(P, R, valid, pairs), a.repeats)
    t_eq6, rs = best(lambda: bodycal._core._eq6(take, pairs), a.repeats)
    t_rs, _ = best(lambda: bodycal.calibrate(take), a.repeats)
    worst_sv = max(np.max(np.abs(s1 - s2)) / s1[-1] for (_, _, s1), (_, _, s2) in zip(ref, rs))
    worst_u = max(np.max(np.abs(np.concatenate([l1 - l2, c1 - c2]))) for (l1, c1, _), (l2, c2, _) in zip(ref, rs))
    print(f"\nstep 1 ({len(pairs)} sensored joints, {take.frames} frames, best of {a.repeats}):")
    print(f"  numpy, einsum normal equations of eq. (6)        {t_np:8.3f} s")
    print(f"  Rust, the same sums and solve (_core._eq6)       {t_eq6:8.3f} s   numpy / Rust = {t_np / t_eq6:.1f}")
    print(f"  bodycal.calibrate, all of step 1                 {t_rs:8.3f} s   (kinds, placement rules, robust and")
    print("      soft-tissue refits, reference frame, rest pose)")
    print(f"  agreement: joint vectors {worst_u:.1e} m, singular values {worst_sv:.1e} of the largest")
    return 0


if __name__ == "__main__":
    sys.exit(main())
