"""Accuracy baselines: bodycal against published functional joint-centre methods
on the same simulated takes (a benchmark, not a test).

    /tmp/bvenv/bin/python benchmarks/baselines.py --bodycal target/release/bodycal-rs

(from the repository root; any Python with numpy, plus biobuddy for its SCoRE/SARA:
`python -m venv /tmp/bvenv && /tmp/bvenv/bin/pip install biobuddy matplotlib`; biobuddy
0.3.2 imports matplotlib without declaring it).

Per noise level (default realistic and hard) the script
1. simulates a 2.8-minute take: `bodycal-rs simulate` of the bundled CMU 131 walks
   (131_01, 02, 03) repeated --repeat (6) times, --seed 1, as NPZ plus truth.json;
2. runs `bodycal-rs solve TAKE --out DIR --quiet` and reads DIR/calibration.json;
3. fits, for each of the 12 scored limb joints (hips, knees, ankles, shoulders, elbows,
   wrists; the sternoclavicular joints are fixed in these motions, ROM < 5 deg, and are
   not scored), between the parent and the child sensor:
   - plain eq. (6) of the seed: Q = [-R_j, R_i] stacked over the frames where both
     sensors are present, d = p_j - p_i, u = pinv(Q) d = [l_j; c_i];
   - SCoRE (Ehrig et al. 2006) by biobuddy's `Score.perform_algorithm`;
   - SARA (Ehrig et al. 2007) by biobuddy's `Sara.perform_algorithm`, hinges only.
   biobuddy's algorithms take segment poses (RotoTransMatrixTimeSeries, 4x4 per frame),
   not markers: its marker layer (`JointCenterTool`, `Score.rt_from_trial`) only turns
   marker clusters into those poses by a per-frame SLSQP fit. A 6-DOF sensor gives the
   pose directly, so the sensor poses are passed straight in and no virtual markers are
   synthesised. Both of its algorithms drop frames whose residual exceeds mean + 1 sd
   and refit once (`recursive_outlier_removal=True`, its default).
   Without biobuddy the same two algorithms run from numpy (`--numpy-baselines` forces
   this), and the table's header says so. The numpy SCoRE gives biobuddy's numbers to
   0.1 mm; the SARAs differ by up to ~2 mm because biobuddy 0.3.2's outlier pass maps the
   axis direction as a point (homogeneous 1, so the translation is added) before taking
   its angle, while the numpy one compares the two directions;
4. runs `bodycal-rs eval --noise LEVELS --repeat N --seed S` once, which simulates the
   same takes (the same clips, repeat and seed give the same samples) and prints per joint
   the seed's step 1, bodycal's step 1 and the final BVH's error; those two bodycal
   columns are taken from it. `eval` scores its step 1 on the take as bodycal's later
   steps see it (outlier samples dropped, its soft-tissue model removed), so the last
   column scores calibration.json's c_i, l_j here on the raw take, by the baselines' rule.
   The plain eq. (6) column is checked against `eval`'s own seed step 1 column.

Score (docs/formats.md "Simulation"): per joint, the median over frames of the 3-D distance
between the estimate and the true centre; then median and max over the scored joints
(bodycal's median: the element of rank round((n - 1) / 2), no interpolation).
A per-frame estimate of the fits above is the midpoint of p_i + R_i c_i and
p_j + R_j l_j over every frame where both sensors are present (glitched samples of the
`hard` take included: these baselines have no outlier handling of their own beyond
biobuddy's refit). For hinges (knees, elbows) the axis table gives the median over
frames of the distance of the true centre, expressed in the parent sensor's frame, from
the axis line: SARA's (point c_i, direction from the null space of Q) and bodycal's
(calibration.json `in_parent_sensor`, `axis`, both in the parent sensor's frame).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CLIPS = [f"data/cmu/131_0{k}.bvh" for k in (1, 2, 3)]
# joint: (parent sensor, child sensor), the default 17-sensor tree (docs/formats.md)
JOINTS = {}
for s in "lr":
    JOINTS |= {f"{s}_hip": ("pelvis", f"{s}_thigh"), f"{s}_knee": (f"{s}_thigh", f"{s}_calf"),
               f"{s}_ankle": (f"{s}_calf", f"{s}_foot")}
for s in "lr":
    JOINTS |= {f"{s}_shoulder": (f"{s}_clavicle", f"{s}_upperarm"),
               f"{s}_elbow": (f"{s}_upperarm", f"{s}_forearm"), f"{s}_wrist": (f"{s}_forearm", f"{s}_hand")}
HINGES = [j for j in JOINTS if j.endswith(("knee", "elbow"))]


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) scalar-first unit quaternions -> (..., 3, 3) rotations (local -> world)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def run(cmd: list[str]) -> tuple[float, str]:
    t0 = time.perf_counter()
    out = subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True).stdout
    return time.perf_counter() - t0, out


# ---- the fits: each returns (l_j in the child sensor, c_i in the parent sensor[, axis in parent])
def fit_plain(Pi, Ri, Pj, Rj):
    """Seed eq. (6): R_i c_i - R_j l_j = p_j - p_i, least squares by the pseudo-inverse."""
    Q = np.concatenate([-Rj, Ri], axis=2).reshape(-1, 6)
    u = np.linalg.pinv(Q) @ (Pj - Pi).reshape(-1)
    return u[:3], u[3:]


def rt_series(R, P):
    from biobuddy.utils.linear_algebra import RotoTransMatrixTimeSeries
    return RotoTransMatrixTimeSeries.from_rotation_matrix_and_translation(
        np.moveaxis(R, 0, -1).copy(), np.moveaxis(P, 0, -1).copy())


def fit_score_bb(Pi, Ri, Pj, Rj):
    from biobuddy.model_modifiers.joint_center_tool import Score
    _, c_par, c_chi, _, _ = Score.perform_algorithm(rt_series(Ri, Pi), rt_series(Rj, Pj),
                                                    recursive_outlier_removal=True)
    return c_chi[:3], c_par[:3]


def fit_sara_bb(Pi, Ri, Pj, Rj):
    from biobuddy.model_modifiers.joint_center_tool import Sara
    out = Sara.perform_algorithm(rt_series(Ri, Pi), rt_series(Rj, Pj), None, recursive_outlier_removal=True)
    _, a_par, _, _, c_par, c_chi, _, _ = out
    return c_chi[:3], c_par[:3], a_par[:3] / np.linalg.norm(a_par[:3])


def _svd_fit(Pi, Ri, Pj, Rj, keep):
    """Ehrig's stacked system [R_j, -R_i] [l; c] = p_i - p_j by SVD on the frames `keep`."""
    A = np.concatenate([Rj[keep], -Ri[keep]], axis=2).reshape(-1, 6)
    U, S, Vt = np.linalg.svd(A, full_matrices=False)
    x = Vt.T @ ((U.T @ (Pi[keep] - Pj[keep]).reshape(-1)) / S)
    return x[:3], x[3:], Vt[-1]


def fit_score_np(Pi, Ri, Pj, Rj):
    """SCoRE (Ehrig 2006) as biobuddy does it: SVD solve, drop residual > mean + sd, refit."""
    keep = np.ones(len(Pi), bool)
    l, c, _ = _svd_fit(Pi, Ri, Pj, Rj, keep)
    r = np.linalg.norm(Pi + Ri @ c - Pj - Rj @ l, axis=1)
    l, c, _ = _svd_fit(Pi, Ri, Pj, Rj, r < r.mean() + r.std())
    return l, c


def fit_sara_np(Pi, Ri, Pj, Rj):
    """SARA (Ehrig 2007): the axis is the null-space direction of the same system; frames
    whose axis seen from the two segments disagrees by more than mean + sd are dropped."""
    keep = np.ones(len(Pi), bool)
    l, c, v = _svd_fit(Pi, Ri, Pj, Rj, keep)
    ai, aj = Ri @ (v[3:] / np.linalg.norm(v[3:])), Rj @ (v[:3] / np.linalg.norm(v[:3]))
    r = np.arccos(np.clip(np.abs(np.sum(ai * aj, axis=1)), -1, 1))
    l, c, v = _svd_fit(Pi, Ri, Pj, Rj, r < r.mean() + r.std())
    return l, c, v[3:] / np.linalg.norm(v[3:])


def median(v) -> float:
    """bodycal's median (score.rs, calibration::quantile): the element of rank
    round((n - 1) / 2), the upper middle one for an even count, no interpolation."""
    v = np.sort(np.asarray(v, float))
    return float(v[int(np.floor((len(v) - 1) * 0.5 + 0.5))])


def joint_error(Pi, Ri, Pj, Rj, l, c, truth):
    """Median over frames (mm) of |midpoint of the two sensors' estimates - true centre|."""
    est = 0.5 * (Pi + Ri @ c + Pj + Rj @ l)
    return 1e3 * median(np.linalg.norm(est - truth, axis=1))


def axis_distance(Pi, Ri, c, a, truth):
    """Median over frames (mm) of the true centre's distance from the line c + t a (parent frame)."""
    x = np.einsum("fba,fb->fa", Ri, truth - Pi) - c
    return 1e3 * median(np.linalg.norm(x - np.outer(x @ a, a), axis=1))


ROW = re.compile(r"\| (\w+) \| \w+ \| [\d.]+ \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|")


def parse_eval(text: str) -> dict[str, dict[str, tuple[float, float, float]]]:
    """`bodycal-rs eval` markdown -> {level: {joint: (seed step 1, bodycal step 1, final BVH) mm}}."""
    out, level = {}, None
    for line in text.splitlines():
        if m := re.match(r"## noise: (\w+)", line):
            level = out.setdefault(m.group(1), {})
        elif level is not None and (m := ROW.match(line)):
            level[m.group(1)] = tuple(float(v) for v in m.groups()[1:])
    return out


def fmt(v: float) -> str:
    return f"{v:.1f}"


def summary(col: list[float]) -> str:
    return f"**{fmt(median(col))} / {fmt(max(col))}**"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bodycal", default="target/release/bodycal-rs", help="the bodycal-rs binary")
    ap.add_argument("--noise", default="realistic,hard", help="comma-separated noise levels")
    ap.add_argument("--repeat", type=int, default=6, help="repeat the three clips N times")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--work", type=Path, help="keep takes and solutions here (default: a temp dir)")
    ap.add_argument("--numpy-baselines", action="store_true", help="numpy SCoRE/SARA even if biobuddy is there")
    a = ap.parse_args()
    exe = str(Path(a.bodycal).resolve())
    levels = a.noise.split(",")

    fit_score, fit_sara, impl = fit_score_np, fit_sara_np, "numpy"
    if not a.numpy_baselines:
        try:
            from importlib.metadata import version

            import biobuddy  # noqa: F401
            fit_score, fit_sara, impl = fit_score_bb, fit_sara_bb, f"biobuddy {version('biobuddy')}"
        except ImportError as e:
            print(f"biobuddy unavailable ({e}); SCoRE and SARA from numpy", file=sys.stderr)

    tmp = None if a.work else tempfile.TemporaryDirectory(prefix="bodycal-baselines-")
    work = a.work or Path(tmp.name)
    work.mkdir(parents=True, exist_ok=True)
    t_eval, eval_text = run([exe, "eval", "--noise", ",".join(levels), "--repeat", str(a.repeat),
                             "--seed", str(a.seed)])
    ev = parse_eval(eval_text)

    print(f"# Baselines: {a.repeat}x CMU 131_01-03, seed {a.seed}; errors in mm (median over frames)\n")
    for level in levels:
        take, truth_p, sol = work / f"{level}.npz", work / f"{level}.truth.json", work / f"{level}.solve"
        t_sim, _ = run([exe, "simulate", *CLIPS * a.repeat, "--out", str(take), "--truth", str(truth_p),
                        "--noise", level, "--seed", str(a.seed), "--quiet"])
        t_solve, _ = run([exe, "solve", str(take), "--out", str(sol), "--quiet"])
        cal = json.loads((sol / "calibration.json").read_text())["joints"]
        z = np.load(take)
        labels = [str(s) for s in z["sensors"]]
        P, R = z["positions"], quat_to_matrix(z["quaternions"])
        valid = np.isfinite(P).all(-1) & np.isfinite(z["quaternions"]).all(-1)
        truth = json.loads(truth_p.read_text())
        C = np.asarray(truth["centres"], dtype=float)
        tj = truth["joints"]

        rows, cols, axes, seed_diff = [], [[] for _ in range(5)], [], 0.0
        times = {"plain": 0.0, "score": 0.0, "sara": 0.0}
        for name, (pi, pj) in JOINTS.items():
            i, j = labels.index(pi), labels.index(pj)
            both = valid[:, i] & valid[:, j]
            args = (P[both, i], R[both, i], P[both, j], R[both, j])
            true = C[both, tj.index(name)]
            t0 = time.perf_counter()
            u_plain = fit_plain(*args)
            t1 = time.perf_counter()
            u_score = fit_score(*args)
            times["plain"] += t1 - t0
            times["score"] += time.perf_counter() - t1
            e_plain, e_score = joint_error(*args, *u_plain, true), joint_error(*args, *u_score, true)
            u_raw = np.asarray(cal[name]["in_child_sensor"]), np.asarray(cal[name]["in_parent_sensor"])
            e_raw = joint_error(*args, *u_raw, true)
            seed_diff = max(seed_diff, abs(round(e_plain, 1) - ev[level][name][0]))
            _, s1, fin = ev[level][name]
            for col, v in zip(cols, (e_plain, e_score, s1, fin, e_raw)):
                col.append(v)
            rows.append("| " + " | ".join([name] + [fmt(v) for v in (e_plain, e_score, s1, fin, e_raw)]) + " |")
            if name in HINGES:
                t0 = time.perf_counter()
                _, c, ax = fit_sara(*args)
                times["sara"] += time.perf_counter() - t0
                j_cal = cal[name]
                b_ax = np.asarray(j_cal["axis"] or [np.nan] * 3, float)
                d_b = axis_distance(args[0], args[1], np.asarray(j_cal["in_parent_sensor"]), b_ax, true)
                d_s = axis_distance(args[0], args[1], c, ax, true)
                axes.append(f"| {name} | {j_cal['kind']} | {fmt(d_s)} | {fmt(d_b)} |")

        print(f"## noise: {level} ({len(P)} frames, {len(P) / float(z['fps']) / 60:.1f} min)\n")
        print(f"| joint | plain eq.(6) | SCoRE ({impl}) | bodycal step 1 | bodycal final BVH "
              "| bodycal step 1 on the raw take |")
        print("|---|---|---|---|---|---|")
        print("\n".join(rows))
        print(f"| **median / max** | {' | '.join(summary(c) for c in cols)} |\n")
        print(f"check: plain eq.(6) here vs `eval`'s seed step 1 column: max |difference| {seed_diff:.1f} mm\n")
        print(f"| hinge | bodycal kind | true centre to SARA axis ({impl}) | true centre to bodycal axis |")
        print("|---|---|---|---|")
        print("\n".join(axes) + "\n")
        print(f"wall time: simulate {t_sim:.1f} s; plain eq.(6) {times['plain']:.2f} s (12 joints); "
              f"SCoRE {times['score']:.2f} s (12 joints); SARA {times['sara']:.2f} s (4 hinges); "
              f"bodycal solve (CLI, all steps, files written) {t_solve:.1f} s\n")
    solved = re.finditer(r"## noise: (\w+).*solved in ([\d.]+) s", eval_text)
    print(f"wall time: bodycal-rs eval ({', '.join(levels)}: simulate + solve + plain step 1 + scoring) "
          f"{t_eval:.1f} s; its own solve timings: " + "; ".join(f"{m[1]} {m[2]} s" for m in solved))
    if tmp:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
