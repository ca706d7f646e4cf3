"""bodycal's step 1 against an independent plain-numpy implementation of the
seed's eqs. (1)-(7), on a clean simulated take.

For the joint between the parent-side sensor i and the child-side sensor j,
every frame k gives three equations (eqs. 1-5)

    d_k = p_jk - p_ik = Q_k u,   Q_k = [-R_jk  R_ik],   u = [l_j; c_i]

(the joint seen from both sensors is the same point: p_i + R_i c_i =
p_j + R_j l_j), and eq. (6) is their least-squares solution. Eq. (7): the
bone length of a segment is the distance between its two joint vectors in its
own sensor frame, |c - l|.

Where the data determines a joint fully (ball joints) the vectors must agree
to 1e-9 m. A hinge leaves one direction of u undetermined (its axis), a fixed
joint three: those are compared on their determined part, the projection of
u onto the right singular vectors of Q with non-zero singular values.

`lstsq_plain` builds Q and d and calls np.linalg.lstsq (readable);
`lstsq_normal` sums the normal equations with einsum (fast, used by
benchmarks/python_vs_cli.py). Both are checked here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import bodycal

DATA = Path(__file__).parents[1] / "data" / "cmu"
CLIPS = [DATA / f"131_0{k}.bvh" for k in (1, 2, 3)]


def lstsq_plain(take: bodycal.Take, parent_sensor: str, child_sensor: str):
    """Seed eqs. (1)-(6) for one joint: (l_j, c_i, singular values of Q, right singular vectors)."""
    i = take.sensors.index(parent_sensor)
    j = take.sensors.index(child_sensor)
    P, R = take.positions, take.rotations
    both = take.valid[:, i] & take.valid[:, j]
    Q_rows, d_rows = [], []
    for k in np.flatnonzero(both):
        Q_rows.append(np.hstack([-R[k, j], R[k, i]]))  # eq. (5): 3 x 6
        d_rows.append(P[k, j] - P[k, i])  # eq. (1)
    Q = np.vstack(Q_rows)  # 3n x 6
    d = np.concatenate(d_rows)  # 3n
    u, *_ = np.linalg.lstsq(Q, d, rcond=None)  # eq. (6)
    _, s, vt = np.linalg.svd(Q, full_matrices=False)
    return u[:3], u[3:], s[::-1], vt[::-1]  # ascending, like bodycal


def lstsq_normal(P: np.ndarray, R: np.ndarray, valid: np.ndarray, i: int, j: int):
    """Eq. (6) through its normal equations QᵀQ u = Qᵀd, summed with einsum.

    QᵀQ = [[n I, -M], [-Mᵀ, n I]] with M = Σ R_jᵀ R_i; Qᵀd = [-Σ R_jᵀ d; Σ R_iᵀ d].
    Returns (l_j, c_i, eigenvalues of QᵀQ ascending, eigenvectors as rows).
    """
    both = valid[:, i] & valid[:, j]
    Ri, Rj = R[both, i], R[both, j]
    d = P[both, j] - P[both, i]
    n = len(d)
    M = np.einsum("kab,kac->bc", Rj, Ri)
    b = np.concatenate([-np.einsum("kab,ka->b", Rj, d), np.einsum("kab,ka->b", Ri, d)])
    A = np.block([[n * np.eye(3), -M], [-M.T, n * np.eye(3)]])
    w, v = np.linalg.eigh(A)
    u = np.linalg.pinv(A, hermitian=True) @ b
    return u[:3], u[3:], w, v.T


def sensored_joints(cal: bodycal.Calibration):
    """(joint, parent sensor, child sensor) of the joints between two sensored segments."""
    sensors = dict(zip(cal.template.segments, [None] * len(cal.template.segments)))
    tmpl = cal.template
    # the template names each sensor after its segment
    for s in tmpl.sensors:
        sensors[s] = s
    for name, j in cal.joints.items():
        if j.singular_values is not None:
            yield name, j, sensors[j.parent_segment], sensors[j.child_segment]


@pytest.fixture(scope="module")
def clean():
    take, truth = bodycal.simulate(CLIPS, noise="clean", seed=3)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        cal = bodycal.calibrate(take)
    return take, truth, cal


DROP = {"ball": 0, "hinge": 1, "fixed": 3}


def test_joint_vectors_match_plain_numpy_eqs_1_to_6(clean):
    take, _, cal = clean
    kinds = set()
    for name, joint, ps, cs in sensored_joints(cal):
        l_ref, c_ref, s_ref, vt = lstsq_plain(take, ps, cs)
        u_pkg = np.concatenate([joint.in_child_sensor, joint.in_parent_sensor])
        u_ref = np.concatenate([l_ref, c_ref])
        drop = DROP[joint.kind]
        kinds.add(joint.kind)
        # the singular values of Q (eq. 6) are the same: bodycal gets them as
        # square roots of the eigenvalues of QᵀQ, which agree to 1e-9 of the
        # largest (so a zero singular value may read as ~1e-5)
        np.testing.assert_allclose(joint.singular_values**2, s_ref**2, rtol=0, atol=1e-9 * s_ref[-1] ** 2, err_msg=name)
        # the part of u the data determines is the same to 1e-9 m
        determined = vt[drop:]
        diff = determined @ (u_pkg - u_ref)
        assert np.max(np.abs(diff)) < 1e-9, (name, joint.kind, diff)
        if drop == 0:
            assert np.max(np.abs(u_pkg - u_ref)) < 1e-9, name
    assert {"ball", "hinge", "fixed"} <= kinds  # the CMU 131 walks have all three


def test_hinge_axes_are_the_null_direction_of_q(clean):
    take, _, cal = clean
    for name, joint, ps, cs in sensored_joints(cal):
        if joint.kind != "hinge":
            continue
        *_, vt = lstsq_plain(take, ps, cs)
        null = vt[0]  # [axis in child; axis in parent] / sqrt(2)
        a_child, a_parent = null[:3], null[3:]
        assert abs(abs(a_parent @ joint.axis) - np.linalg.norm(a_parent)) < 1e-6, name
        assert abs(abs(a_child @ joint.axis_in_child_sensor) - np.linalg.norm(a_child)) < 1e-6, name


def test_normal_equation_version_agrees_with_lstsq(clean):
    take, _, cal = clean
    P, R, valid = take.positions, take.rotations, take.valid
    for name, joint, ps, cs in sensored_joints(cal):
        if joint.kind != "ball":
            continue
        l1, c1, _, _ = lstsq_plain(take, ps, cs)
        l2, c2, w, _ = lstsq_normal(P, R, valid, take.sensors.index(ps), take.sensors.index(cs))
        np.testing.assert_allclose(np.sqrt(np.maximum(w, 0)), joint.singular_values, rtol=1e-6, atol=1e-6)
        assert np.max(np.abs(np.concatenate([l1 - l2, c1 - c2]))) < 1e-9, name


def test_bone_lengths_are_eq_7(clean):
    _, truth, cal = clean
    joints = {j.child_segment: j for j in cal.joints.values()}
    # a segment between two fitted joints: |c - l| in its own sensor frame
    for seg, child in [("l_thigh", "l_calf"), ("r_upperarm", "r_forearm"), ("l_forearm", "l_hand")]:
        proximal = joints[seg].in_child_sensor
        distal = joints[child].in_parent_sensor
        assert abs(cal.bone_lengths[seg] - np.linalg.norm(distal - proximal)) < 1e-12
        if seg in truth.bone_lengths:
            assert abs(cal.bone_lengths[seg] - truth.bone_lengths[seg]) < 2e-3, seg
