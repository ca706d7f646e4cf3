"""The plain numpy way to do the seed's step 1 on a take CSV, timed: read the
file with np.loadtxt, then the normal equations of eqs. (1)-(6) for every joint
of the 17-sensor layout, vectorised with einsum, solved by pinv.

    python benchmarks/numpy_step1.py take.csv

Prints one JSON line: {"frames", "read_s", "step1_s" (quaternions to matrices,
normal equations, solve), "normal_equations_s" (the einsum sums and solves
alone), "total_s", "joints"}.
`bodycal-rs bench` runs it beside its own stages.
"""

import json
import sys
import time

import numpy as np

# (parent sensor, child sensor) of the default template's sensored joints
PAIRS = [
    ("pelvis", "l_thigh"), ("l_thigh", "l_calf"), ("l_calf", "l_foot"),
    ("pelvis", "r_thigh"), ("r_thigh", "r_calf"), ("r_calf", "r_foot"),
    ("chest", "l_clavicle"), ("l_clavicle", "l_upperarm"), ("l_upperarm", "l_forearm"), ("l_forearm", "l_hand"),
    ("chest", "r_clavicle"), ("r_clavicle", "r_upperarm"), ("r_upperarm", "r_forearm"), ("r_forearm", "r_hand"),
]


def quat_to_mat(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def main(path):
    t0 = time.perf_counter()
    labels = np.loadtxt(path, delimiter=",", skiprows=1, usecols=2, dtype=str)
    data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=(0, 3, 4, 5, 6, 7, 8, 9))
    t1 = time.perf_counter()
    sensors = list(dict.fromkeys(labels[:64].tolist()))
    s = len(sensors)
    frames = len(data) // s
    order = np.array([sensors.index(x) for x in labels[:s]])
    data = data.reshape(frames, s, 8)[:, np.argsort(order)]
    p = data[..., 1:4]
    q = data[..., 4:8]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    R = quat_to_mat(q)
    valid = np.isfinite(p).all(-1) & np.isfinite(q).all(-1)
    t_rot = time.perf_counter()
    out = {}
    for a, b in PAIRS:
        i, j = sensors.index(a), sensors.index(b)
        k = valid[:, i] & valid[:, j]
        Ri, Rj, d = R[k, i], R[k, j], p[k, j] - p[k, i]
        n = len(d)
        M = np.einsum("kab,kac->bc", Rj, Ri, optimize=True)
        A = np.block([[n * np.eye(3), -M], [-M.T, n * np.eye(3)]])
        rhs = np.concatenate([-np.einsum("kab,ka->b", Rj, d, optimize=True), np.einsum("kab,ka->b", Ri, d, optimize=True)])
        out[f"{a}-{b}"] = (np.linalg.pinv(A) @ rhs).tolist()
    t2 = time.perf_counter()
    print(json.dumps({"frames": frames, "read_s": t1 - t0, "step1_s": t2 - t1, "normal_equations_s": t2 - t_rot,
                      "total_s": t2 - t0, "joints": len(out)}))


if __name__ == "__main__":
    main(sys.argv[1])
