#!/usr/bin/env python3
"""Time and peak memory of `bodycal-rs solve` on long takes.

    python3 benchmarks/large_takes.py [--bodycal target/release/bodycal-rs]
        [--frames 100000,300000,1000000] [--dir DIR] [--threads N]

The demo take (`bodycal-rs solve --demo`: 3 343 frames of the bundled CMU walks, 17 sensors,
realistic noise) is repeated, frames renumbered and times rewritten at its rate, into a take
CSV of each length; each is solved into a fresh directory (every default output: BVH,
calibration, glTF character, report). Prints one Markdown table: frames, CSV size, wall time,
the solve's own stage times, peak resident memory (VmHWM, as the solve reports it) and its
ratio to the CSV's size. The takes are kept in DIR (default: a temporary directory, removed).
"""

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time


def repeat_take(src, dst, frames):
    """Writes `frames` frames of the take CSV `src` (repeated) to `dst`."""
    with open(src) as f:
        header = f.readline()
        rows = [line.split(",", 2) for line in f]
    n_src = int(rows[-1][0]) + 1
    per_frame = len(rows) // n_src
    t_last = float(rows[-1][1])
    fps = (n_src - 1) / t_last
    rest = [r[2] for r in rows]
    with open(dst, "w") as out:
        out.write(header)
        for f in range(frames):
            k = (f % n_src) * per_frame
            prefix = f"{f},{f / fps:.6f},"
            out.writelines(prefix + rest[k + s] for s in range(per_frame))


def solve(bodycal, take, out, threads):
    cmd = [bodycal, "solve", take, "--out", out]
    if threads:
        cmd += ["--threads", str(threads)]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        sys.exit(f"bodycal-rs solve {take} failed:\n{p.stderr}")
    peak = re.search(r"^peak memory: ([0-9.]+) MB", p.stderr, re.M)
    stages = re.search(r"^time: read ([0-9.]+) s, solve ([0-9.]+) s, write ([0-9.]+) s", p.stderr, re.M)
    return wall, float(peak.group(1)) if peak else float("nan"), stages.groups() if stages else ("?",) * 3


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bodycal", default="target/release/bodycal-rs")
    ap.add_argument("--frames", default="100000,300000,1000000")
    ap.add_argument("--dir")
    ap.add_argument("--threads", type=int)
    a = ap.parse_args()
    work = a.dir or tempfile.mkdtemp(prefix="bodycal-large-")
    os.makedirs(work, exist_ok=True)
    try:
        demo = os.path.join(work, "demo")
        subprocess.run([a.bodycal, "solve", "--demo", "--out", demo, "--quiet"], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        print("| frames | CSV | wall | read / solve / write | peak memory | peak / CSV | per frame |")
        print("|---|---|---|---|---|---|---|")
        for frames in (int(x) for x in a.frames.split(",")):
            take = os.path.join(work, f"take_{frames}.csv")
            if not os.path.exists(take):
                repeat_take(os.path.join(demo, "take.csv"), take, frames)
            out = os.path.join(work, f"out_{frames}")
            shutil.rmtree(out, ignore_errors=True)
            wall, peak_mib, (r, s, w) = solve(a.bodycal, take, out, a.threads)
            csv_mb = os.path.getsize(take) / 1e6
            peak_mb = peak_mib * 1024 * 1024 / 1e6
            print(f"| {frames:,} | {csv_mb:,.0f} MB | {wall:.1f} s | {r} / {s} / {w} s | "
                  f"{peak_mb:,.0f} MB | {peak_mb / csv_mb:.2f}x | {wall / frames * 1e6:.1f} us |".replace(",", " "))
            sys.stdout.flush()
            shutil.rmtree(out, ignore_errors=True)
    finally:
        if not a.dir:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
