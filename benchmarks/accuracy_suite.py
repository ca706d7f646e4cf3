#!/usr/bin/env python3
"""The accuracy suite: `bodycal-rs eval` over motion sets x lengths x soft-tissue models x noise.

    python3 benchmarks/accuracy_suite.py [--part dev|held-out|all] [--bvh-root DIR] [--bodycal BIN]
                                         [--models proximal,...,wobble] [--write docs/accuracy.md]

Motion sets (a fixed list below, each in the development or the held-out part): the CMU 131
walks bundled in data/cmu, and from DIR (default: ../shared/data/bvh beside the repository,
the third-party clips not copied into it) the CMU 01 forward jumps, the Xia et al. style
walks (dev-styles), the CMU salsa clips in the Daz/Poser naming (dev-salsa, metres) and the
delfem2 CMU walk of another subject. Each set is run short (its first 300 frames, 2.5 s) and
long (its clips repeated with new noise to at least 12 000 frames, 100 s), under the four
soft-tissue models (proximal, distal, both, literature) at the three noise levels (clean,
realistic, hard), seed 1 (`--seed N` runs another). Per combination: the final BVH's median
joint error (median over the scored limb joints of each joint's median over frames), its worst
joint, and the worst bone length error among the bones whose two joints are scored; per part,
the combinations that meet every target and those that miss only on a bone whose length the
take does not measure.

Per part and noise level, the coverage of the bone lengths' 95 % intervals of `eval --json`:
how often the true length lies in the block bootstrap's interval (`lo_mm`..`hi_mm`) and in the
interval that adds the soft-tissue bias (`lo95_mm`..`hi95_mm`), over the bones the bootstrap
measures (a take under four seconds in eight shorter blocks, widened); how often a scored joint's median error lies within
its stated 95 % radius (`spread.radius95_mm`), with the median radius and error; and the joints
`eval` reports undetermined (not scored).

`--part dev` runs and prints the development part alone: settings are chosen on it, and the
held-out part is run once they are fixed (`--write` needs `--part all`, the default).

Prints the markdown tables; with --write FILE replaces the part of FILE between the lines
`<!-- suite:begin -->` and `<!-- suite:end -->` with them (the command and the date above).
--json FILE keeps every run's raw `eval --json` lines; --misses also prints (not into FILE) every
scored joint whose error lies outside its stated radius, with the radius's terms.
"""

import argparse
import copy
import datetime
import json
import math
import os
import statistics
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = ["proximal", "distal", "both", "literature"]
NOISE = ["clean", "realistic", "hard"]
SHORT = 300
LONG = 12000

# (name, split, [clips], metres per BVH unit, what); "repo:" paths are in this repository,
# the others under --bvh-root. The held-out part is for judging settings once they are fixed.
SETS = [
    ("cmu131-walks", "dev", ["repo:data/cmu/131_01.bvh", "repo:data/cmu/131_02.bvh", "repo:data/cmu/131_03.bvh"],
     0.056444, "CMU 131 walks and a hop (CMU 131 naming)"),
    ("cmu01-jumps", "dev", ["cmu/01_01.bvh"], 0.056444, "CMU 01 forward jumps (CMU naming)"),
    ("styles-a", "dev", ["dev-styles/angry_13_000.bvh", "dev-styles/depressed_13_000.bvh",
                         "dev-styles/neutral_01_000.bvh", "dev-styles/sexy_01_000.bvh"],
     0.056444, "Xia et al. angry, depressed, neutral, sexy walks"),
    ("salsa-60", "dev", ["dev-salsa/60_10_scaled.bvh"], 1.0, "CMU 60 salsa (Daz naming, metres)"),
    ("delfem2-walk", "held-out", ["cmu/delfem2_walk.bvh"], 0.056444, "CMU walk, another subject"),
    ("styles-b", "held-out", ["dev-styles/neutral_16_000.bvh", "dev-styles/old_13_000.bvh",
                              "dev-styles/strutting_01_000.bvh"],
     0.056444, "Xia et al. neutral, old, strutting walks"),
    ("salsa-61", "held-out", ["dev-salsa/61_10_scaled.bvh"], 1.0, "CMU 61 salsa, the partner (Daz naming)"),
]

# targets of the final BVH (median, worst joint, worst bone; mm) per noise level
TARGETS = {"clean": (0.5, None, None), "realistic": (3.5, 9.0, 3.0), "hard": (6.0, 14.0, None)}
BONE_JOINTS = {"thigh": ("hip", "knee"), "calf": ("knee", "ankle"), "clavicle": ("sternoclavicular", "shoulder"),
               "upperarm": ("shoulder", "elbow"), "forearm": ("elbow", "wrist")}


def bvh_frames(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.strip().startswith("Frames:"):
                return int(line.split(":")[1])
    raise SystemExit(f"{path}: no Frames: line")


def resolve(clip, root):
    path = os.path.join(REPO, clip[5:]) if clip.startswith("repo:") else os.path.join(root, clip)
    if not os.path.exists(path):
        raise SystemExit(f"{path}: not found (give the folder of the third-party BVH clips with --bvh-root)")
    return path


def run(binary, paths, scale, model, frames, repeat, seed=1, proportions=0.0, without=""):
    cmd = [binary, "eval", *paths, "--json", "--bvh-scale", str(scale), "--soft-tissue-model", model,
           "--noise", ",".join(NOISE), "--repeat", str(repeat), "--frames", str(frames), "--seed", str(seed)]
    if proportions:
        cmd += ["--proportions", str(proportions)]
    if without:
        cmd += ["--without", without]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return [json.loads(line) for line in out.splitlines() if line.startswith("{")]


def summarise(r):
    scored = {j["name"]: j for j in r["joints"] if j["scored"]}
    worst = max(scored.values(), key=lambda j: j["median_mm"])
    bones = {}
    for name, err in r["bone_errors_mm"].items():
        side, kind = name.split("_", 1)
        a, b = BONE_JOINTS[kind]
        if f"{side}_{a}" in scored and f"{side}_{b}" in scored:
            bones[name] = err
    wb = max(bones, key=lambda n: abs(bones[n])) if bones else None
    # the scored bones whose length the take does not measure (a joint placed
    # along its axis by a rule or a prior), and whether the truth is in their
    # stated interval
    spreads = r.get("bone_spreads", {})
    unmeasured = {n: spreads[n]["lo95_mm"] <= spreads[n]["true_mm"] <= spreads[n]["hi95_mm"]
                  for n in bones if n in spreads and spreads[n].get("from", "data") != "data"}
    cover = []
    for name, b in r.get("bone_spreads", {}).items():
        t = b["true_mm"]
        cover.append((name, b["lo_mm"] <= t <= b["hi_mm"], b["lo95_mm"] <= t <= b["hi95_mm"],
                      b.get("from_prior", False)))
    within = [(j["name"], j["median_mm"] <= j["spread"]["radius95_mm"], j["spread"]["radius95_mm"], j["median_mm"])
              for j in scored.values() if j.get("spread") and "radius95_mm" in j["spread"]]
    return {"median": r["median_mm"], "rigid": r.get("rigid_median_mm", math.nan),
            "worst_joint": worst["name"], "worst_mm": worst["median_mm"],
            "within": within, "no_region": sum(1 for j in scored.values() if not j.get("spread")),
            "worst_bone": wb, "bone_mm": bones.get(wb, math.nan), "bones": bones, "unmeasured": unmeasured,
            "joints": {n: j["median_mm"] for n, j in scored.items()}, "unscored": sorted(
                j["name"] for j in r["joints"] if not j["scored"]),
            "undetermined": sorted(j["name"] for j in r["joints"] if j.get("undetermined")
                                   and j["rom_deg"] >= 5.0),
            "cover": cover}


def meets(noise, s):
    m, w, b = TARGETS[noise]
    ok = s["median"] <= m
    ok &= w is None or s["worst_mm"] <= w
    ok &= b is None or abs(s["bone_mm"]) <= b
    return ok


def within_radius(s):
    """Whether every scored joint of a combination lies within its stated 95 % radius (the targets'
    rule for short takes: no joint worse than its stated interval); a scored joint that states no
    radius counts against it."""
    return s["no_region"] == 0 and all(ok for _, ok, *_ in s["within"])


# the placements of the joints eq. (6) placed (the others: a rule or a prior along a direction
# the take leaves open)
PLACED_BY_DATA = ("least squares", "least gap")


def what_if(r, placed):
    """The `eval --json` line `r` with its scored joints placed `placed` (`"rule"`: by a rule or a
    prior; `"data"`: by eq. 6; `"both"`) at their rigid reference (`rigid_mm`: the best constant
    vectors, fitted to the truth) and the bones they end exact: what the targets would say if those
    joints were placed as well as constant vectors can be. The median over the scored joints is
    taken again."""
    q = copy.deepcopy(r)
    for j in q["joints"]:
        # the typed rule of `eval --json`; the placement's words in older lines
        rule = (j["rule"] != "data") if j.get("rule") else not (j.get("placement") or "").startswith(PLACED_BY_DATA)
        if j["scored"] and j.get("rigid_mm") is not None and placed in ("both", "rule" if rule else "data"):
            j["median_mm"] = j["rigid_mm"]
    scored = [j["median_mm"] for j in q["joints"] if j["scored"]]
    if scored:
        q["median_mm"] = round(statistics.median(scored), 1)
    spreads = q.get("bone_spreads", {})
    for name in q["bone_errors_mm"]:
        from_data = spreads.get(name, {}).get("from", "data") == "data"
        if placed == "both" or placed == ("data" if from_data else "rule"):
            q["bone_errors_mm"][name] = 0.0
    return q


def misses_only_unmeasured(noise, s):
    """Whether a combination that misses its targets meets them once the bones whose length the
    take does not measure are left out of the bone target: `None` if not, else whether each such
    bone past the target lies within its stated 95 % interval."""
    m, w, b = TARGETS[noise]
    if meets(noise, s) or b is None or s["median"] > m or (w is not None and s["worst_mm"] > w):
        return None
    over = [n for n, e in s["bones"].items() if abs(e) > b]
    if not over or any(n not in s["unmeasured"] for n in over):
        return None
    return all(s["unmeasured"][n] for n in over)


def tables(rows, split):
    out = [f"| set | frames | soft tissue | noise | median mm | worst joint mm | worst bone mm | targets |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["split"] != split:
            continue
        s = r["s"]
        bone = f"{s['worst_bone']} {s['bone_mm']:+.1f}" if s["worst_bone"] else "-"
        out.append(f"| {r['set']} | {r['frames']} | {r['model']} | {r['noise']} | {s['median']:.1f} | "
                   f"{s['worst_joint']} {s['worst_mm']:.1f} | {bone} | {'met' if meets(r['noise'], s) else '**missed**'} |")
    return out


def median(v):
    v = sorted(v)
    return v[len(v) // 2] if len(v) % 2 else 0.5 * (v[len(v) // 2 - 1] + v[len(v) // 2])


def weakest(rows, split, noise):
    """Per joint and bone: the median and the largest of its errors over the combinations."""
    joints, bones, worst = {}, {}, {}
    for r in rows:
        if r["split"] != split or r["noise"] != noise:
            continue
        for n, v in r["s"]["joints"].items():
            joints.setdefault(n, []).append(v)
        for n, v in r["s"]["bones"].items():
            bones.setdefault(n, []).append(abs(v))
        worst[r["s"]["worst_joint"]] = worst.get(r["s"]["worst_joint"], 0) + 1

    out = ["| joint | median mm | largest mm | worst joint in |", "|---|---|---|---|"]
    for n in sorted(joints, key=lambda n: -median(joints[n])):
        out.append(f"| {n} | {median(joints[n]):.1f} | {max(joints[n]):.1f} | {worst.get(n, 0)} of "
                   f"{sum(worst.values())} |")
    out += ["", "| bone | median abs error mm | largest mm |", "|---|---|---|"]
    for n in sorted(bones, key=lambda n: -median(bones[n])):
        out.append(f"| {n} | {median(bones[n]):.1f} | {max(bones[n]):.1f} |")
    return out


def rigid(rows, sets):
    """Per set and length: the final BVH's median against the rigid reference's (the best constant
    sensor-to-joint vectors fitted to the truth), each the mean over the soft-tissue models."""
    out = ["| set | part | frames | realistic: final / rigid mm | hard: final / rigid mm |", "|---|---|---|---|---|"]
    for name, split, *_ in sets:
        for frames in sorted({r["frames"] for r in rows if r["set"] == name}):
            cells = []
            for noise in ["realistic", "hard"]:
                ss = [r["s"] for r in rows if r["set"] == name and r["frames"] == frames and r["noise"] == noise]
                final, ref = sum(x["median"] for x in ss) / len(ss), sum(x["rigid"] for x in ss) / len(ss)
                cells.append(f"{final:.1f} / {ref:.1f}")
            out.append(f"| {name} | {split} | {frames} | " + " | ".join(cells) + " |")
    return out


def coverage(rows, parts):
    """Per part, length and noise level: bones in their bootstrap interval and in the widened one."""
    out = ["| part | frames | noise | bones | in bootstrap interval | in interval with bias | bones placed by a "
           "prior: in interval with bias |", "|---|---|---|---|---|---|---|"]
    for split in parts:
        for short in [True, False]:
            for noise in ["realistic", "hard"]:
                every = [x for r in rows if r["split"] == split and r["noise"] == noise
                         and (r["frames"] <= SHORT) == short for x in r["s"]["cover"]]
                c = [x for x in every if not x[3]]
                p = [x for x in every if x[3]]
                if not c:
                    continue
                raw, wide, pw = sum(x[1] for x in c), sum(x[2] for x in c), sum(x[2] for x in p)
                out.append(f"| {split} | {'short' if short else 'long'} | {noise} | {len(c)} | "
                           f"{raw} ({100 * raw / len(c):.0f} %) | {wide} ({100 * wide / len(c):.0f} %) | "
                           f"{pw} of {len(p)} |")
    return out


def regions(rows, parts):
    """Per part and noise level: scored joints whose median error is inside the stated 95 % radius,
    with the median radius and the median error beside it (a radius made wide enough to hold every
    error shows there)."""
    out = ["| part | frames | noise | scored joints with a region | error within the stated radius | "
           "median radius mm | median error mm |", "|---|---|---|---|---|---|---|"]
    for split in parts:
        for short in [True, False]:
            for noise in ["realistic", "hard"]:
                part = [r for r in rows if r["split"] == split and r["noise"] == noise
                        and (r["frames"] <= SHORT) == short]
                w = [x for r in part for x in r["s"]["within"]]
                if not w:
                    continue
                k = sum(x[1] for x in w)
                out.append(f"| {split} | {'short' if short else 'long'} | {noise} | {len(w)} | "
                           f"{k} ({100 * k / len(w):.0f} %) | {median([x[2] for x in w]):.1f} | "
                           f"{median([x[3] for x in w]):.1f} |")
    return out


def misses(raw):
    """The scored joints whose median error lies outside the stated radius, with the radius's terms
    (realistic and hard noise, as the coverage table)."""
    out = ["| set | frames | soft tissue | noise | joint | error mm | radius mm | r95 mm | understated | gap mm | "
           "rule mm | kind | placement |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in raw:
        if r["noise"] == "clean":
            continue
        for j in r["joints"]:
            s = j.get("spread")
            if j["scored"] and s and j["median_mm"] > s["radius95_mm"]:
                out.append(f"| {r['set']} | {r['frames']} | {r['soft_tissue_model']} | {r['noise']} | {j['name']} | "
                           f"{j['median_mm']:.1f} | {s['radius95_mm']:.1f} | {s['r95_mm']:.1f} | "
                           f"{s.get('understated', 1.0):.2f} | {j['gap_mm']:.2f} | {s.get('rule_mm', 0.0):.1f} | "
                           f"{j.get('kind')} | {j.get('placement')} |")
    return "\n".join(out) + "\n"


def undetermined(rows, parts):
    """The joints eval reports undetermined although they moved 5 degrees or more, per part and length."""
    out = ["| part | frames | noise | combinations | undetermined joints (count over the combinations) |",
           "|---|---|---|---|---|"]
    for split in parts:
        for short in [True, False]:
            for noise in NOISE:
                part = [r for r in rows if r["split"] == split and r["noise"] == noise
                        and (r["frames"] <= SHORT) == short]
                if not part:
                    continue
                count = {}
                for r in part:
                    for n in r["s"]["undetermined"]:
                        count[n] = count.get(n, 0) + 1
                names = ", ".join(f"{n} {k}" for n, k in sorted(count.items())) or "none"
                out.append(f"| {split} | {'short' if short else 'long'} | {noise} | {len(part)} | {names} |")
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bvh-root", default=os.path.join(os.path.dirname(REPO), "shared", "data", "bvh"),
                   help="folder of the third-party BVH clips (default: ../shared/data/bvh beside the repository)")
    p.add_argument("--bodycal", default=os.path.join(REPO, "target", "release", "bodycal-rs"))
    p.add_argument("--write", metavar="FILE", help="replace the suite's part of FILE (docs/accuracy.md)")
    p.add_argument("--json", metavar="FILE", help="keep the raw eval --json lines")
    p.add_argument("--misses", action="store_true",
                   help="also print the scored joints whose median error is outside the stated radius, with its terms")
    p.add_argument("--part", choices=["dev", "held-out", "all"], default="all",
                   help="run only the development (dev) or held-out part (default: all)")
    p.add_argument("--seed", type=int, default=1,
                   help="the simulation's seed (default 1, the seed of docs/accuracy.md): other seeds give "
                        "other mountings, noise and soft-tissue directions on the same motions")
    p.add_argument("--proportions", type=float, default=0.0, metavar="SD",
                   help="other bodies on the same motions (eval --proportions: each bone pair's length scaled "
                        "by exp(SD z), drawn from the seed); default 0, the skeletons as recorded")
    p.add_argument("--without", default="", metavar="TERMS",
                   help="noise terms left out of every take (eval --without: white, drift, soft-tissue, missing, "
                        "glitches; comma-separated), to see what a term costs; default none")
    p.add_argument("--models", default=",".join(MODELS), metavar="MODELS",
                   help="the soft-tissue models to run (comma-separated; default " + ",".join(MODELS) + "): "
                        "wobble, a wobbling mass no joint angle drives, is not among the suite's, on which the "
                        "settings were chosen, and shows how bodycal does on a skin model it was not chosen on")
    a = p.parse_args()
    models = [m for m in a.models.split(",") if m]
    unknown = [m for m in models if m not in MODELS + ["wobble"]]
    if unknown or not models:
        raise SystemExit(f"--models: {','.join(unknown) or 'none'}: the models are {', '.join(MODELS + ['wobble'])}")
    if a.write and (a.part != "all" or a.seed != 1 or a.proportions or a.without or models != MODELS):
        raise SystemExit("--write needs the whole suite at seed 1 on the recorded skeletons with the whole noise "
                         "model (--part all, the default seed, no --proportions, no --without, the default --models)")
    parts = ["dev", "held-out"] if a.part == "all" else [a.part]
    sets = [x for x in SETS if x[1] in parts]
    if not os.path.exists(a.bodycal):
        raise SystemExit(f"{a.bodycal}: not found (cargo build --release -p bodycal-cli, or --bodycal BIN)")
    t0 = time.perf_counter()
    rows, raw = [], []
    for name, split, clips, scale, _ in sets:
        paths = [resolve(c, a.bvh_root) for c in clips]
        total = sum(bvh_frames(q) for q in paths)
        for length, frames, repeat in [("short", SHORT, 1), ("long", 0, max(1, math.ceil(LONG / total)))]:
            for model in models:
                for r in run(a.bodycal, paths, scale, model, frames, repeat, a.seed, a.proportions, a.without):
                    raw.append({"set": name, "length": length, **r})
                    rows.append({"set": name, "split": split, "frames": r["frames"], "model": model,
                                 "noise": r["noise"], "s": summarise(r)})
                print(f"{name} {length} {model}: done ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    minutes = (time.perf_counter() - t0) / 60
    # the cores the run was allowed (taskset), of the machine's
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    cmd = "python3 benchmarks/accuracy_suite.py --write docs/accuracy.md"
    lines = [f"Produced by `{cmd}` on {date} (`--bvh-root` defaulting to `../shared/data/bvh`; "
             f"{len(rows)} combinations in {minutes:.1f} min on {cores} of this machine's {os.cpu_count()} shared cores).",
             "",
             "| set | part | clips | scale m/unit |", "|---|---|---|---|"]
    for name, split, clips, scale, what in sets:
        lines.append(f"| {name} | {split} | {what}: {', '.join(os.path.basename(c) for c in clips)} | {scale} |")
    for noise in ["realistic", "hard"]:
        lines += ["", f"#### Overview, {noise} noise: median / worst joint (mm) per set, length and model", "",
                  "| set | part | frames | " + " | ".join(models) + " |", "|---|---|---|" + "---|" * len(models)]
        for name, split, *_ in sets:
            for frames in sorted({r["frames"] for r in rows if r["set"] == name}):
                cells = []
                for model in models:
                    s = next(r["s"] for r in rows if r["set"] == name and r["frames"] == frames
                             and r["model"] == model and r["noise"] == noise)
                    cells.append(f"{s['median']:.1f} / {s['worst_mm']:.1f}")
                lines.append(f"| {name} | {split} | {frames} | " + " | ".join(cells) + " |")
    lines += ["", "#### The rigid reference: what constant vectors fitted to the truth leave (mm, mean over the "
              "soft-tissue models of the median over the scored joints)", ""] + rigid(rows, sets)
    for split, title in [("dev", "Development part"), ("held-out", "Held-out part")]:
        if split in parts:
            lines += ["", f"#### {title}", ""] + tables(rows, split)
    lines += ["", "#### Bone-length intervals: coverage of the true length", ""] + coverage(rows, parts)
    lines += ["", "#### Joint centres: the final BVH's median error against the stated 95 % radius", ""]
    lines += regions(rows, parts)
    lines += ["", "#### Joints undetermined by the take (moved 5 degrees or more, not scored)", ""]
    lines += undetermined(rows, parts)
    for split in parts:
        lines += ["", f"#### Worst combinations: {split} part (by worst joint)", "",
                  "| set | frames | soft tissue | noise | median mm | worst joint mm | worst bone mm |",
                  "|---|---|---|---|---|---|---|"]
        for noise in ["realistic", "hard"]:
            part = [r for r in rows if r["split"] == split and r["noise"] == noise]
            for r in sorted(part, key=lambda r: -r["s"]["worst_mm"])[:5]:
                s = r["s"]
                bone = f"{s['worst_bone']} {s['bone_mm']:+.1f}" if s["worst_bone"] else "-"
                lines.append(f"| {r['set']} | {r['frames']} | {r['model']} | {noise} | {s['median']:.1f} | "
                             f"{s['worst_joint']} {s['worst_mm']:.1f} | {bone} |")
    for split in parts:
        for noise in ["realistic", "hard"]:
            lines += ["", f"#### Weakest joints and bones: {split} part, {noise} noise", ""]
            lines += weakest(rows, split, noise)
    for split in parts:
        part = [r for r in rows if r["split"] == split]
        met = sum(meets(r["noise"], r["s"]) for r in part)
        only = [misses_only_unmeasured(r["noise"], r["s"]) for r in part]
        only = [x for x in only if x is not None]
        lines += ["", f"Targets met in {met} of {len(part)} combinations of the {split} part; "
                      f"{len(only)} more miss only on a bone whose length the take does not measure (a joint "
                      f"placed along its axis by a rule or a prior), in {sum(only)} of them with the truth in "
                      f"that bone's stated 95 % interval."]
        short = [r for r in part if r["frames"] <= SHORT]
        long_ = [r for r in part if r["frames"] > SHORT]
        lines += ["", f"By length, {split} part: long takes meet the targets in "
                      f"{sum(meets(r['noise'], r['s']) for r in long_)} of {len(long_)} combinations; short "
                      f"takes have every scored joint within its stated 95 % radius in "
                      f"{sum(within_radius(r['s']) for r in short)} of {len(short)} (and meet the long takes' "
                      f"targets in {sum(meets(r['noise'], r['s']) for r in short)})."]
    text = "\n".join(lines) + "\n"
    print(text)
    # the mean over the combinations of the median over the scored joints, per part, length and noise
    for split in parts:
        for length in ("short", "long"):
            cells = []
            for noise in ("realistic", "hard"):
                part = [r for r in rows if r["split"] == split and r["noise"] == noise
                        and (r["frames"] <= SHORT) == (length == "short")]
                if part:
                    mean = sum(r["s"]["median"] for r in part) / len(part)
                    cells.append(f"{noise} {mean:.2f} mm ({sum(meets(noise, r['s']) for r in part)} of {len(part)} met)")
            print(f"Mean median, {split} part, {length} takes: " + ", ".join(cells)
                  + (f" (without {a.without})" if a.without else ""))
    # where the misses come from (printed, not written: a reading of the run)
    for split in parts:
        lines_raw = [x for x in raw if any(x["set"] == n and sp == split for n, sp, *_ in sets)]
        counts = {placed: sum(meets(x["noise"], summarise(what_if(x, placed))) for x in lines_raw)
                  for placed in ("rule", "data", "both")}
        print(f"What the misses of the {split} part come from: with the joints a rule or a prior placed at "
              f"their rigid reference (and the bones they end exact) targets would be met in {counts['rule']} "
              f"of {len(lines_raw)}; with the joints eq. (6) placed so, in {counts['data']}; with both, in "
              f"{counts['both']}.")
    if a.misses:
        print(misses(raw))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(raw, f)
    if a.write:
        with open(a.write) as f:
            doc = f.read()
        b, e = "<!-- suite:begin -->\n", "<!-- suite:end -->"
        if b not in doc or e not in doc:
            raise SystemExit(f"{a.write}: no {b.strip()} ... {e} lines to replace")
        head, rest = doc.split(b, 1)
        tail = rest.split(e, 1)[1]
        with open(a.write, "w") as f:
            f.write(head + b + text + e + tail)


if __name__ == "__main__":
    main()
