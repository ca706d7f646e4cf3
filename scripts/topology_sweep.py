#!/usr/bin/env python3
"""Sweep of the automatic topology over simulated takes with a shrug.

For each amplitude x noise x seed, simulates the CMU 131 walks with
`bodycal-rs simulate --shrug A`, infers the tree with `bodycal-rs template
--auto` under the default labels and under neutral labels (s01..s17, assigned
in a fixed shuffled order), and compares its undirected edges with the
default template's sensored tree. Prints one table row per case.

    scripts/topology_sweep.py [--bin target/release/bodycal-rs] [--amps 0,1,2] ...
"""

import argparse
import os
import random
import subprocess
import sys
import tomllib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def true_edges(binary):
    t = tomllib.loads(subprocess.run([binary, "template"], check=True, capture_output=True, text=True).stdout)
    segs = {s["name"]: s for s in t["segment"]}

    def sensored_parent(name):
        p = segs[name].get("parent")
        while p is not None and "sensor" not in segs[p]:
            p = segs[p].get("parent")
        return p

    edges = set()
    for s in t["segment"]:
        if "sensor" in s and s.get("parent"):
            edges.add(frozenset((segs[sensored_parent(s["name"])]["sensor"], s["sensor"])))
    return edges


def inferred_edges(binary, take, rename_back):
    out = subprocess.run([binary, "template", "--auto", take], capture_output=True, text=True)
    if out.returncode != 0:
        return None, out.stderr.strip()
    t = tomllib.loads(out.stdout)
    edges = set()
    root = None
    for s in t["segment"]:
        if s.get("parent"):
            edges.add(frozenset((rename_back[s["parent"]], rename_back[s["sensor"]])))
        else:
            root = rename_back[s["sensor"]]
    return edges, root


def short(e):
    a, b = sorted(e)
    return f"{a}-{b}"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=os.path.join(ROOT, "target/release/bodycal-rs"))
    ap.add_argument("--amps", default="0,1,2,3,5,8,15")
    ap.add_argument("--noises", default="clean,realistic,hard")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--bvh", nargs="+", default=[os.path.join(ROOT, "data/cmu", f"131_0{i}.bvh") for i in (1, 2, 3)])
    ap.add_argument("--tmp", default="/tmp/topo-sweep")
    args = ap.parse_args()
    os.makedirs(args.tmp, exist_ok=True)
    truth = true_edges(args.bin)
    print("| shrug | noise | seed | labels | root | result |")
    print("|---|---|---|---|---|---|")
    for amp in args.amps.split(","):
        for noise in args.noises.split(","):
            for seed in args.seeds.split(","):
                take = os.path.join(args.tmp, f"a{amp}_{noise}_{seed}.csv")
                subprocess.run(
                    [args.bin, "simulate", *args.bvh, "--out", take, "--truth", take + ".json", "--noise", noise,
                     "--seed", seed, "--shrug", amp, "--quiet"],
                    check=True,
                )
                with open(take) as f:
                    lines = f.read().splitlines()
                labels = []
                for line in lines[1:]:
                    lab = line.split(",")[2]
                    if lab not in labels:
                        labels.append(lab)
                perm = list(range(len(labels)))
                random.Random(int(seed)).shuffle(perm)
                neutral = {lab: f"s{perm[i] + 1:02d}" for i, lab in enumerate(labels)}
                renamed = take.replace(".csv", "_neutral.csv")
                with open(renamed, "w") as f:
                    f.write(lines[0] + "\n")
                    for line in lines[1:]:
                        c = line.split(",")
                        c[2] = neutral[c[2]]
                        f.write(",".join(c) + "\n")
                for kind, path, back in (
                    ("default", take, {lab: lab for lab in labels}),
                    ("neutral", renamed, {v: k for k, v in neutral.items()}),
                ):
                    edges, root = inferred_edges(args.bin, path, back)
                    if edges is None:
                        res = "error: " + root
                        root = "-"
                    elif edges == truth:
                        res = "correct"
                    else:
                        wrong = sorted(short(e) for e in edges - truth)
                        missing = sorted(short(e) for e in truth - edges)
                        res = "wrong: " + ", ".join(wrong) + " (true: " + ", ".join(missing) + ")"
                    print(f"| {amp} | {noise} | {seed} | {kind} | {root} | {res} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
