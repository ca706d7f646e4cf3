"""Archive batch benchmark: a plain Python loop over bodycal.solve, the default
(in-process) `bodycal batch`, and a LocalCluster of 1 and 2 workers, on one
manifest of simulated takes (default: 40 takes of 4 subjects, about 10 000
frames each; docs/benchmarks.md "Archive batch").

    python benchmarks/batch.py [--dir DIR] [--subjects 4] [--takes 10] [--frames 10029]

Takes are NPZ files simulated from the bundled CMU 131 walks (each subject
with its own bone scale and sensor mounting), kept in DIR between runs.
The loop and the in-process batch run --repeats times each, alternating
(medians in the table, every run's time beside it). Prints a markdown table:
wall time, takes per minute, the batch's overhead over the loop, and the
workers' scaling.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

import bodycal
import bodycal.batch

ROOT = Path(__file__).parents[1]
CLIPS = [ROOT / f"data/cmu/131_0{i}.bvh" for i in (1, 2, 3)]  # 3343 frames together
SCALES = [0.050, 0.054, 0.0585, 0.063]


def make_takes(d: Path, subjects: int, takes: int, frames: int) -> Path:
    manifest = d / f"manifest-{subjects}x{takes}x{frames}.csv"
    if manifest.exists():
        return manifest
    lines = ["path,subject,role,take"]
    repeats = -(-takes * frames // 3343)
    for k in range(subjects):
        subject = f"s{k + 1}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", bodycal.BodycalWarning)
            person, _ = bodycal.simulate(CLIPS * repeats, seed=100 + k, bvh_scale=SCALES[k % len(SCALES)])
        for i in range(takes):
            name = "rom" if i == 0 else f"take{i:02d}"
            path = d / f"{subject}_{name}.npz"
            person.slice(i * frames, (i + 1) * frames).write(path)
            lines.append(f"{path.name},{subject},{'rom' if i == 0 else 'take'},{name}")
        del person
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


def plain_loop(manifest: Path, out: Path) -> float:
    """What one would write by hand: calibrate, write the subject, solve and write each take."""
    entries = bodycal.batch.read_manifest(manifest)
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        for rom in (e for e in entries if e.role == "rom"):
            (out / rom.subject / rom.take).mkdir(parents=True)
            subject = out / rom.subject / rom.take / "subject.json"
            bodycal.calibrate(bodycal.read_take(rom.path)).to_json(subject)
            for e in entries:
                if e.subject == rom.subject and e.role == "take":
                    motion = bodycal.solve(bodycal.read_take(e.path), subject=subject)
                    motion.write_outputs(out / e.subject / e.take)
    return time.perf_counter() - t0


WORK: dict[str, float] = {}


def timed_batch(manifest: Path, out: Path, name: str, **kw) -> float:
    t0 = time.perf_counter()
    rows = bodycal.batch.run(manifest, out, **kw)
    dt = time.perf_counter() - t0
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        sys.exit(f"benchmark: {len(bad)} takes failed: {bad[0]['error']}")
    WORK[name] = sum(r["wall_s"] for r in rows)  # the takes' own time in their workers
    return dt


def cpu_seconds() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def cluster_start(workers: int) -> float:
    """Starting and stopping a LocalCluster as bodycal.batch does, with nothing to run."""
    import logging

    import distributed

    t0 = time.perf_counter()
    with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as c:
        with distributed.Client(c):
            pass
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", type=Path, help="takes are kept here (default: a folder under the temporary directory)")
    ap.add_argument("--subjects", type=int, default=4)
    ap.add_argument("--takes", type=int, default=10, help="takes per subject, the rom take included")
    ap.add_argument("--frames", type=int, default=10029, help="frames per take")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the loop and of the batch, alternating (medians reported)")
    ap.add_argument("--skip-cluster", action="store_true", help="only the loop and the in-process batch")
    a = ap.parse_args()
    d = a.dir or Path(tempfile.gettempdir()) / "bodycal-batch-bench"
    d.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    manifest = make_takes(d, a.subjects, a.takes, a.frames)
    print(f"takes ready in {time.perf_counter() - t0:.1f} s: {manifest}", file=sys.stderr)
    n = a.subjects * a.takes
    load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    runs: list[tuple[str, float]] = []

    def fresh(name: str) -> Path:
        out = d / f"out-{name}"
        shutil.rmtree(out, ignore_errors=True)
        return out

    # the loop and the batch alternate (the one that starts alternates too):
    # on a machine busy with other work, neighbouring runs see the same load
    loops: list[float] = []
    batches: list[float] = []
    cpu: dict[str, list[float]] = {"loop": [], "batch": []}
    for i in range(a.repeats):
        order = ("loop", "batch") if i % 2 == 0 else ("batch", "loop")
        for what in order:
            c0 = cpu_seconds()
            if what == "loop":
                loops.append(plain_loop(manifest, fresh("loop")))
            else:
                batches.append(timed_batch(manifest, fresh("batch"), "batch"))
            cpu[what].append(cpu_seconds() - c0)
            print(f"{what} {(loops if what == 'loop' else batches)[-1]:.1f} s", file=sys.stderr)
    runs.append(("plain loop over bodycal.solve (in-process, all cores per take)", statistics.median(loops)))
    runs.append(("bodycal batch (default: in-process, all cores per take)", statistics.median(batches)))
    if not a.skip_cluster:
        for w in (1, 2):
            runs.append((f"bodycal batch --workers {w} (LocalCluster, its start included)",
                         timed_batch(manifest, fresh(f"w{w}"), f"w{w}", workers=w)))
            print(f"workers {w} {runs[-1][1]:.1f} s", file=sys.stderr)
        start = {w: cluster_start(w) for w in (1, 2)}
    loop = runs[0][1]
    print(f"{n} takes of {a.subjects} subjects, {a.frames} frames each; {os.cpu_count()} cores; load average "
          f"(1, 5, 15 min) before: {load0}, after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}\n")
    print(f"loop {', '.join(f'{t:.1f}' for t in loops)} s; batch {', '.join(f'{t:.1f}' for t in batches)} s "
          f"(alternating); batch / loop of each pair: {', '.join(f'{b / l:.3f}' for l, b in zip(loops, batches))}; "
          f"best against best: {min(batches) / min(loops):.3f}; CPU time (user + system, this process) loop "
          f"{', '.join(f'{t:.1f}' for t in cpu['loop'])} s, batch {', '.join(f'{t:.1f}' for t in cpu['batch'])} s, "
          f"median batch / loop {statistics.median(cpu['batch']) / statistics.median(cpu['loop']):.3f}\n")
    print("| run | wall time | takes/min | vs the loop |")
    print("|---|---|---|---|")
    for name, t in runs:
        print(f"| {name} | {t:.1f} s | {60 * n / t:.1f} | {100 * (t / loop - 1):+.1f} % |")
    if not a.skip_cluster:
        t1, t2 = runs[2][1], runs[3][1]
        w1 = WORK["w1"]
        print(f"\nLocalCluster start and stop alone: {start[1]:.1f} s (1 worker), {start[2]:.1f} s (2 workers). "
              f"The takes' own time summed over the workers: {w1:.1f} s with 1 worker, {WORK['w2']:.1f} s with 2 "
              f"({WORK['batch']:.1f} s in-process on all cores, the last batch run).")
        print(f"workers 1 -> 2: {t1 / t2:.2f}x faster (efficiency {100 * t1 / (2 * t2):.0f} %). "
              f"On N free cores T(N) ~ start + W/N with W = {w1:.0f} s, the takes' time on 1 thread each: "
              + ", ".join(f"N={k}: {start[min(k, 2)] + w1 / k:.0f} s" for k in (1, 2, 4, 8, 16)))


if __name__ == "__main__":
    main()
