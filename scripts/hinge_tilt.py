#!/usr/bin/env python3
"""The tilt of each hinge-like joint's axis from the normal of its bones, on clean simulated
takes of the accuracy suite's motions (bootstrap::SINGLE_PLANE_TILT_SPREAD): per lever (a hip's
knee; a knee's hip and ankle; an elbow's shoulder and wrist), |a . b| / |b| with `a` the joint's
dominant rotation axis and `b` the true neighbouring centre from the joint, in the sensor frame
the plane rule uses. Prints each clip's values and the development part's rms per skeleton
(joints whose second axis turned under 6 degrees rms), and for the knees and elbows the
two-plane rule's error on those takes, rms in mm and over its lever, with the two feet
weighted equally (the plane rule), by the inverse lever and by its inverse square (tried:
docs/accuracy.md, "Other bodies").

    python3 scripts/hinge_tilt.py        (after cargo build --release; needs numpy)
"""
import json, os, subprocess, sys, tempfile
import numpy as np
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "benchmarks"))
import accuracy_suite as S
BIN = os.environ.get("BODYCAL_RS", os.path.join(S.REPO, "target", "release", "bodycal-rs"))
ROOT = os.path.join(S.REPO, "..", "shared", "data", "bvh")
TMP = tempfile.mkdtemp()
def qmat(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([np.stack([1-2*(y*y+z*z), 2*(x*y-w*z), 2*(x*z+w*y)], -1),
                     np.stack([2*(x*y+w*z), 1-2*(x*x+z*z), 2*(y*z-w*x)], -1),
                     np.stack([2*(x*z-w*y), 2*(y*z+w*x), 1-2*(x*x+y*y)], -1)], -2)
def rotvec(R):
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1, 1); a = np.arccos(c)
    v = np.stack([R[..., 2, 1]-R[..., 1, 2], R[..., 0, 2]-R[..., 2, 0], R[..., 1, 0]-R[..., 0, 1]], -1)
    s = np.sin(a); f = np.where(s > 1e-9, a / (2*s), 0.5)
    return v * f[..., None]
JOINTS = {  # joint: (parent sensor, child sensor, proximal joint, distal joint)
 "l_hip": ("pelvis", "l_thigh", None, "l_knee"), "r_hip": ("pelvis", "r_thigh", None, "r_knee"),
 "l_knee": ("l_thigh", "l_calf", "l_hip", "l_ankle"), "r_knee": ("r_thigh", "r_calf", "r_hip", "r_ankle"),
 "l_elbow": ("l_upperarm", "l_forearm", "l_shoulder", "l_wrist"), "r_elbow": ("r_upperarm", "r_forearm", "r_shoulder", "r_wrist"),
}
ALL = {}
TWO = {}  # (skeleton, weighting exponent): [(two-plane error m, anatomy lever m)]
for name, split, clips, scale, what in S.SETS:
    if split != "dev":  # the held-out part's skeletons stay unseen
        continue
    for clip in clips:
        path = S.resolve(clip, ROOT)
        subprocess.run([BIN, "simulate", path, "--noise", "clean", "--bvh-scale", str(scale), "--out", os.path.join(TMP, "t.npz"),
                        "--truth", os.path.join(TMP, "t.json"), "--quiet"], check=True)
        z = np.load(os.path.join(TMP, "t.npz")); t = json.load(open(os.path.join(TMP, "t.json")))
        lab = list(z["sensors"]); P = z["positions"]; R = qmat(z["quaternions"])
        C = np.array(t["centres"]); jn = t["joints"]
        out = []
        for j, (ps, cs, prox, dist) in JOINTS.items():
            if j not in jn: continue
            i, k = lab.index(ps), lab.index(cs)
            Q = np.einsum("fji,fjk->fik", R[:, i], R[:, k])          # child in parent frame
            # mean by polar of sum
            U, _, Vt = np.linalg.svd(Q.sum(0)); M = U @ Vt
            dC = np.einsum("ji,fjk->fik", M, Q)                        # M^T Q: child frame deltas
            dP = np.einsum("fij,kj->fik", Q, M)                        # Q M^T: parent frame deltas
            def axis(d):
                v = rotvec(d); w, e = np.linalg.eigh(v.T @ v); return e[:, -1], np.sqrt(w[-1] / len(v)), np.sqrt(max(w[1],0) / len(v))
            ac, amp, amp2 = axis(dC); ap, _, _ = axis(dP)
            cj = C[:, jn.index(j)]
            res = []
            if prox and dist and np.degrees(amp2) < 6:
                # signed feet of both neighbours on the axis (the parent's axis the child's carried
                # by the mean rotation), and the two-plane rule's error for each weighting
                bp = np.einsum("fji,fj->fi", R[:, i], C[:, jn.index(prox)] - cj).mean(0)
                bd = np.einsum("fji,fj->fi", R[:, k], C[:, jn.index(dist)] - cj).mean(0)
                a_p = M @ ac
                sp, sd = a_p @ bp, ac @ bd
                lp, ld = np.linalg.norm(bp - a_p * sp), np.linalg.norm(bd - ac * sd)
                for e in (0, 1, 2):
                    wp, wd = lp ** -e, ld ** -e
                    err = (wp * sp + wd * sd) / (wp + wd)
                    lever = np.sqrt(wp * wp * lp * lp + wd * wd * ld * ld) / (wp + wd)
                    TWO.setdefault((name, e), []).append((err, lever))
            if dist:
                cd = C[:, jn.index(dist)]
                b = np.einsum("fji,fj->fi", R[:, k], cd - cj).mean(0)  # distal joint in child frame
                res.append(abs(ac @ b) / np.linalg.norm(b))
            if prox:
                cp = C[:, jn.index(prox)]
                b = np.einsum("fji,fj->fi", R[:, i], cp - cj).mean(0)
                res.append(abs(ap @ b) / np.linalg.norm(b))
            out.append(f"{j} " + "/".join(f"{x:.3f}" for x in res) + f" (rms {np.degrees(amp):.0f}/{np.degrees(amp2):.0f} deg)")
            if np.degrees(amp2) < 6: ALL.setdefault(name, []).extend(res)
        print(f"{name:13s} {split:8s} {clip.split('/')[-1]:22s} " + "  ".join(out))
per = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in ALL.items()}
print("per skeleton rms (levers):", {k: (round(v, 3), len(ALL[k])) for k, v in per.items()})
print("rms over skeletons:", round(float(np.sqrt(np.mean(np.square(list(per.values()))))), 3),
      "over levers:", round(float(np.sqrt(np.mean(np.square(sum(ALL.values(), []))))), 3))
for e in (0, 1, 2):
    rows = {k[0]: v for k, v in TWO.items() if k[1] == e}
    mm = {k: round(1e3 * float(np.sqrt(np.mean([x * x for x, _ in v]))), 1) for k, v in rows.items()}
    rel = {k: float(np.sqrt(np.mean([(x / l) ** 2 for x, l in v]))) for k, v in rows.items()}
    print(f"two planes weighted by lever^-{e}: rms error mm {mm}; over the lever {({k: round(v, 3) for k, v in rel.items()})},",
          "rms over skeletons", round(float(np.sqrt(np.mean(np.square(list(rel.values()))))), 3))
