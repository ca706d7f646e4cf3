#!/usr/bin/env python3
"""How far step 1 tilts the hinge axes, and towards what.

    python3 benchmarks/hinge_axes.py [--sets cmu131-walks,cmu01-jumps] [--part dev|held-out|all]
                                     [--length long|short] [--seed N] [--without TERMS]
                                     [--bvh-root DIR]

The plane rule places a knee or an elbow along its axis by projecting its neighbouring joints on
that axis (docs/method.md), so an axis tilted by `e` towards a bone of length `L` moves the
centre by about `L e`. This script simulates each motion set of the accuracy suite
(benchmarks/accuracy_suite.py) clean and noisy at the same seed (the same sensor mountings),
calibrates both with the Python module and prints, per hinge that both calibrations call a
hinge, the angle between the noisy take's axis and the clean take's (in the parent sensor's
frame), and the parts of that tilt towards the child's bone and towards the parent's bone (in
their own sensors' frames: the components of the axis along the bone directions the clean
calibration gives; degrees, signed). On the CMU skeletons, whose knees and elbows are exact
hinges, the clean take's axis is the true one; on the others a hinge that the clean take places
by eq. (6) as a ball has no axis there and is left out.

Needs the Python module (`pip install .`); `--without soft-tissue` shows what the soft tissue's
twist about the bones adds.
"""
import argparse
import math
import os
import re
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import accuracy_suite as S  # noqa: E402

HINGES = {"l_knee": "l_ankle", "r_knee": "r_ankle", "l_elbow": "l_wrist", "r_elbow": "r_wrist"}
PROXIMAL = {"l_knee": "l_hip", "r_knee": "r_hip", "l_elbow": "l_shoulder", "r_elbow": "r_shoulder"}


def along(axis, bone):
    """The signed angle (degrees) of `axis` towards the unit direction `bone`."""
    return math.degrees(math.asin(max(-1.0, min(1.0, float(np.dot(axis, bone))))))


def weights(placement):
    """The plane rule's weights of the proximal and the distal neighbour's plane in a placement
    string: `(weighted a : b)` where it states them, else one plane's or the two planes' mean."""
    m = re.search(r"weighted ([0-9.]+) : ([0-9.]+)", placement)
    if m:
        return float(m.group(1)), float(m.group(2))
    m = re.search(r"plane through (\S+)( and (\S+))?", placement)
    if not m:
        return None
    return (0.5, 0.5) if m.group(2) else ((1.0, 0.0) if m.group(1) in PROXIMAL.values() else (0.0, 1.0))


def tilts(clean, noisy, name):
    """(total, towards the child's bone, towards the parent's bone) in degrees and the plane
    rule's shift along the axis that the two tilts give (mm, None for another placement), or
    None."""
    jc, jn = clean.joints[name], noisy.joints[name]
    if jc.axis is None or jn.axis is None:
        return None
    child = clean.joints[HINGES[name]].in_parent_sensor - jc.in_child_sensor
    parent = clean.joints[PROXIMAL[name]].in_child_sensor - jc.in_parent_sensor
    (lc, lp) = (np.linalg.norm(child), np.linalg.norm(parent))
    child, parent = child / lc, parent / lp
    total = math.degrees(math.acos(min(1.0, abs(float(np.dot(jn.axis, jc.axis))))))
    # the noisy axis with the clean one's sign
    ap = jn.axis * np.sign(np.dot(jn.axis, jc.axis))
    ac = jn.axis_in_child_sensor * np.sign(np.dot(jn.axis_in_child_sensor, jc.axis_in_child_sensor))
    to_child = along(ac, child) - along(jc.axis_in_child_sensor, child)
    to_parent = along(ap, parent) - along(jc.axis, parent)
    # each plane's foot on the tilted axis moves by its lever times the tilt towards it
    w = weights(jn.placement)
    shift = None if w is None else 1e3 * (w[0] * lp * math.sin(math.radians(to_parent))
                                          + w[1] * lc * math.sin(math.radians(to_child)))
    return total, to_child, to_parent, shift


def constant_error(motion, truth, name):
    """The final BVH's median error of joint `name` and the norm of its median error vector (the
    part that stays the same over the take), mm."""
    e = motion.joint_positions[:, motion.joint_names.index(name)] - truth.centres[:, truth.joints.index(name)]
    e = e[np.isfinite(e).all(axis=1)] * 1e3
    return float(np.median(np.linalg.norm(e, axis=1))), float(np.linalg.norm(np.median(e, axis=0)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default="")
    ap.add_argument("--part", default="dev", choices=["dev", "held-out", "all"])
    ap.add_argument("--length", default="long", choices=["long", "short"])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--without", default="")
    ap.add_argument("--bvh-root", default=os.path.join(os.path.dirname(S.REPO), "shared", "data", "bvh"))
    a = ap.parse_args()
    import bodycal

    warnings.simplefilter("ignore")
    wanted = [s for s in a.sets.split(",") if s]
    without = [t for t in a.without.split(",") if t] or None
    print("set           model       noise      hinge      tilt to child to parent (deg)  rule shift"
          "  final median  constant (mm)")
    for name, part, clips, scale, _ in S.SETS:
        if (wanted and name not in wanted) or (not wanted and a.part != "all" and part != a.part):
            continue
        paths = [S.resolve(c, a.bvh_root) for c in clips]
        total = sum(S.bvh_frames(p) for p in paths)
        repeat = max(1, math.ceil(S.LONG / total)) if a.length == "long" else 1
        for model in S.MODELS:
            cals, runs = {}, {}
            for noise in ("clean", "realistic", "hard"):
                take, truth = bodycal.simulate(paths * repeat, noise=noise, seed=a.seed, bvh_scale=scale,
                                               soft_tissue_model=model, without=without if noise != "clean" else None)
                if a.length == "short":
                    take = take.slice(0, S.SHORT)
                cals[noise] = bodycal.calibrate(take)
                if noise != "clean":
                    runs[noise] = (bodycal.solve(take, calibration=cals[noise]), truth)
            for noise in ("realistic", "hard"):
                for h in HINGES:
                    t = tilts(cals["clean"], cals[noise], h)
                    if t is None:
                        continue
                    med, const = constant_error(*runs[noise], h)
                    shift = "-" if t[3] is None else f"{t[3]:+.1f}"
                    print(f"{name:13s} {model:11s} {noise:10s} {h:8s} {t[0]:6.1f} {t[1]:+8.1f} {t[2]:+9.1f}"
                          f"  {shift:>16s}  {med:12.1f}  {const:8.1f}")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
