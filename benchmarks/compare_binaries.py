#!/usr/bin/env python3
"""Two bodycal-rs binaries side by side on one take.

    python3 benchmarks/compare_binaries.py OLD NEW TAKE [--repeats N] [-- SOLVE FLAGS...]

Runs `solve TAKE --out DIR` with OLD and NEW alternately (OLD, NEW, OLD, NEW, ...) so that
both see the same machine load, and prints each one's best and median wall time, NEW's ratio
to OLD, and whether their output files are byte-identical.
"""

import argparse
import filecmp
import os
import statistics
import subprocess
import sys
import tempfile
import time


def run(binary, take, out, extra):
    t0 = time.perf_counter()
    subprocess.run([binary, "solve", take, "--out", out, *extra], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old")
    p.add_argument("new")
    p.add_argument("take")
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args(argv)
    times = {"old": [], "new": []}
    with tempfile.TemporaryDirectory() as tmp:
        outs = {k: os.path.join(tmp, k) for k in times}
        for _ in range(a.repeats):
            for k, b in (("old", a.old), ("new", a.new)):
                times[k].append(run(b, a.take, outs[k], extra))
        names = sorted(set(os.listdir(outs["old"])) | set(os.listdir(outs["new"])))
        same = {n: os.path.exists(os.path.join(outs["old"], n)) and os.path.exists(os.path.join(outs["new"], n))
                and filecmp.cmp(os.path.join(outs["old"], n), os.path.join(outs["new"], n), shallow=False)
                for n in names}
    print(f"solve {a.take} {' '.join(extra)}  ({a.repeats} runs each, alternating)")
    print("| binary | best | median |")
    print("|---|---|---|")
    for k in ("old", "new"):
        print(f"| {k} | {min(times[k]):.3f} s | {statistics.median(times[k]):.3f} s |")
    print(f"new/old: best {min(times['new']) / min(times['old']):.3f}, "
          f"median {statistics.median(times['new']) / statistics.median(times['old']):.3f}")
    for n, s in same.items():
        print(f"  {n}: {'identical' if s else 'DIFFERENT'}")


if __name__ == "__main__":
    main()
