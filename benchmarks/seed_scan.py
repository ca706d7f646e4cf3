#!/usr/bin/env python3
"""The accuracy suite over many seeds: gross errors and the stated intervals' coverage.

    python3 benchmarks/seed_scan.py --seeds 2-39 [--length short|long|both | --frames N]
                                    [--part dev|held-out|all] [--sets cmu131-walks,styles-a]
                                    [--bodycal BIN] [--bvh-root DIR]

Runs `bodycal-rs eval --json` on the suite's motion sets (benchmarks/accuracy_suite.py, the
development part by default) for every seed of the range, soft-tissue model and noise level, and
prints per length and noise (realistic, hard): the scored joints within their stated 95 % radius,
the bones whose length the data measure within their stated interval, and the mean of the
combinations' worst joint; then the combinations with the largest worst joint and the joints
farthest beyond their radius (error over radius). Seed 1 is the seed of docs/accuracy.md's
tables; other seeds give other sensor mountings, noise and soft-tissue directions on the same
motions, where rare failures show. `--frames N` runs takes of another length instead: each set's
first N frames, its clips repeated as often as that needs (`--frames 1200`: 10 s; `--sets
cmu131-walks --frames 3343`: the bundled walks once, 28 s).
"""
import argparse
import math
import os
import sys
from concurrent.futures import ThreadPoolExecutor

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import accuracy_suite as S  # noqa: E402


def seeds(text):
    a, _, b = text.partition("-")
    lo, hi = int(a), int(b or a)
    if lo < 0 or hi < lo:
        raise argparse.ArgumentTypeError(f"{text}: a seed or a range A-B with A <= B")
    return list(range(lo, hi + 1))


def count(t, r):
    """Adds one `eval --json` line `r` to the tally `t` of its length and noise: the scored joints
    with a stated radius and those within it, the bones whose length the data measure and those
    within their stated interval, and the worst joint. Returns the scored joints beyond their
    radius, as (error / radius, error, radius, joint), and the worst scored joint (or None)."""
    scored = [j for j in r["joints"] if j["scored"]]
    beyond = []
    for j in scored:
        radius = (j.get("spread") or {}).get("radius95_mm")
        if radius is None:
            continue
        t["joints"] += 1
        t["within"] += j["median_mm"] <= radius
        if j["median_mm"] > radius:
            beyond.append((j["median_mm"] / radius, j["median_mm"], radius, j))
    for b in r.get("bone_spreads", {}).values():
        if b.get("from", "data") == "data":
            t["bones"] += 1
            t["in"] += b["lo95_mm"] <= b["true_mm"] <= b["hi95_mm"]
    worst = max(scored, key=lambda j: j["median_mm"]) if scored else None
    if worst is not None:
        t["worst"].append(worst["median_mm"])
    return beyond, worst


def take_length(length, frames, total):
    """(frames, repeat) of `eval` for a set of `total` frames: the suite's short or long take, or
    the first `frames` frames with the clips repeated as often as that needs."""
    if frames is not None:
        return frames, max(1, math.ceil(frames / total))
    return (S.SHORT, 1) if length == "short" else (0, max(1, math.ceil(S.LONG / total)))


def empty():
    return {"joints": 0, "within": 0, "bones": 0, "in": 0, "worst": []}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seeds, required=True, help="a seed or a range, e.g. 2-39")
    p.add_argument("--length", choices=["short", "long", "both"], default="both")
    p.add_argument("--frames", type=int, help="takes of the set's first N frames instead of --length's")
    p.add_argument("--part", choices=["dev", "held-out", "all"], default="dev")
    p.add_argument("--sets", help="comma-separated set names (default: every set of the part)")
    p.add_argument("--bodycal", default=os.path.join(S.REPO, "target", "release", "bodycal-rs"))
    p.add_argument("--bvh-root", default=os.path.join(os.path.dirname(S.REPO), "shared", "data", "bvh"))
    p.add_argument("--top", type=int, default=10, help="how many combinations and joints to list")
    p.add_argument("--proportions", type=float, default=0.0, metavar="SD",
                   help="another body per seed (eval --proportions SD); default 0, the skeletons as recorded")
    p.add_argument("--without", default="", metavar="TERMS",
                   help="noise terms left out (eval --without, comma-separated); default none")
    a = p.parse_args()
    if not os.path.exists(a.bodycal):
        raise SystemExit(f"{a.bodycal}: not found (cargo build --release -p bodycal-cli, or --bodycal BIN)")
    parts = ["dev", "held-out"] if a.part == "all" else [a.part]
    wanted = set(a.sets.split(",")) if a.sets else None
    sets = [x for x in S.SETS if x[1] in parts and (wanted is None or x[0] in wanted)]
    if wanted is not None and len(sets) != len(wanted):
        known = ", ".join(x[0] for x in S.SETS if x[1] in parts)
        raise SystemExit(f"--sets: unknown set(s) of the part (known: {known})")
    if a.frames is not None and a.frames < 10:
        raise SystemExit("--frames: at least 10")
    lengths = ["short", "long"] if a.length == "both" else [a.length]
    if a.frames is not None:
        lengths = [f"{a.frames} frames"]
    jobs = []
    for name, _, clips, scale, _ in sets:
        paths = [S.resolve(c, a.bvh_root) for c in clips]
        total = sum(S.bvh_frames(q) for q in paths)
        for length in lengths:
            frames, repeat = take_length(length, a.frames, total)
            for seed in a.seeds:
                for model in S.MODELS:
                    jobs.append((name, length, seed, model, paths, scale, frames, repeat))

    def one(job):
        name, length, seed, model, paths, scale, frames, repeat = job
        return job, S.run(a.bodycal, paths, scale, model, frames, repeat, seed, a.proportions, a.without)

    tally, worst, beyond = {}, [], []
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for (name, length, seed, model, *_), results in pool.map(one, jobs):
            for r in results:
                if r["noise"] == "clean":
                    continue
                t = tally.setdefault((length, r["noise"]), empty())
                over, w = count(t, r)
                for ratio, err, radius, j in over:
                    beyond.append((ratio, err, radius, name, length, r["noise"], model, seed, j["name"],
                                   j.get("placement") or ""))
                if w is not None:
                    worst.append((w["median_mm"], name, length, r["noise"], model, seed, w["name"],
                                  (w.get("spread") or {}).get("radius95_mm"), w.get("placement") or ""))
    bodies = f"; bodies varied by --proportions {a.proportions}" if a.proportions else ""
    bodies += f"; without {a.without}" if a.without else ""
    print(f"{len(jobs)} eval runs: sets {', '.join(x[0] for x in sets)}; seeds {a.seeds[0]}-{a.seeds[-1]}{bodies}; "
          f"{a.bodycal}\n")
    print("| frames | noise | joints within their radius | bones (from the data) within their interval | "
          "mean worst joint mm |\n|---|---|---|---|---|")
    for (length, noise), t in sorted(tally.items()):
        pct = lambda k, n: f"{k} of {n} ({100 * k / n:.1f} %)" if n else "-"
        print(f"| {length} | {noise} | {pct(t['within'], t['joints'])} | {pct(t['in'], t['bones'])} | "
              f"{sum(t['worst']) / len(t['worst']):.1f} |")
    print(f"\nThe {a.top} largest worst joints (mm; radius mm):")
    for w in sorted(worst, reverse=True)[:a.top]:
        radius = "-" if w[7] is None else f"{w[7]:.1f}"
        print(f"  {w[0]:6.1f} ({radius})  {w[1]} {w[2]} {w[3]} {w[4]} seed {w[5]}: {w[6]}, {w[8][:90]}")
    print(f"\nThe {a.top} joints farthest beyond their radius (error / radius; of {len(beyond)} beyond):")
    for b in sorted(beyond, reverse=True)[:a.top]:
        print(f"  {b[0]:.2f} ({b[1]:.1f} / {b[2]:.1f} mm)  {b[3]} {b[4]} {b[5]} {b[6]} seed {b[7]}: {b[8]}, "
              f"{b[9][:80]}")


if __name__ == "__main__":
    main()
