"""Step 1's joint fit on the racing elbow (kineticstoolkit's wheelchair-racing
trial, data/c3d/kineticstoolkit/): bodycal's default least-gap fit
(``joint_fit="lengths"``, the sum of the gap lengths) and the seed's squares
(eq. 6) against plain numpy implementations of the same criteria."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
C3D = ROOT / "data/c3d/kineticstoolkit/kinematics_racing_full.c3d"
ARM = ROOT / "data/templates/racing_arm.toml"


@pytest.fixture(scope="module")
def elbow():
    """The upper-arm and forearm cluster poses where both are seen: (p_i, R_i, p_j, R_j) and the take."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        take = bodycal.read_take(C3D, template=ARM)
    i, j = take.sensors.index("r_upperarm"), take.sensors.index("r_forearm")
    ok = take.valid[:, i] & take.valid[:, j]
    p, r = take.positions[ok], take.rotations[ok]
    return (p[:, i], r[:, i], p[:, j], r[:, j]), take


def gaps(data, c, l):
    pi, ri, pj, rj = data
    return np.linalg.norm(pi + ri @ c - pj - rj @ l, axis=1)


def numpy_fit(data, lengths: bool):
    """min over (c, l) of the sum of the gaps' squares (lstsq) or lengths (reweighted lstsq, weights 1 / gap)."""
    pi, ri, pj, rj = data
    a = np.concatenate([ri, -rj], axis=2)  # unknowns [c_i; l_j]
    b = pj - pi
    w = np.ones(len(b))
    for _ in range(300 if lengths else 1):
        sw = np.sqrt(w)
        x = np.linalg.lstsq((a * sw[:, None, None]).reshape(-1, 6), (b * sw[:, None]).reshape(-1), rcond=None)[0]
        w = 1.0 / np.maximum(np.linalg.norm(a @ x - b, axis=1), 1e-4)
    return x[:3], x[3:]


def calibrate(take, joint_fit):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        cal = bodycal.calibrate(take, ARM, no_soft_tissue=True, joint_fit=joint_fit)
    e = cal.joints["r_elbow"]
    assert e.kind == "ball"
    return e.in_parent_sensor, e.in_child_sensor


def test_least_gap_fit_matches_numpy(elbow):
    data, take = elbow
    c, l = calibrate(take, "lengths")
    nc, nl = numpy_fit(data, lengths=True)
    # converged to 0.01 mm per step in bodycal; numpy runs 300 steps
    assert np.linalg.norm(c - nc) < 5e-5 and np.linalg.norm(l - nl) < 5e-5, (c - nc, l - nl)


def test_squares_fit_is_the_seeds_eq6(elbow):
    data, take = elbow
    c, l = calibrate(take, "squares")
    nc, nl = numpy_fit(data, lengths=False)
    assert np.linalg.norm(c - nc) < 1e-8 and np.linalg.norm(l - nl) < 1e-8


def test_each_fit_is_best_in_its_own_criterion(elbow):
    data, take = elbow
    g_len, g_sq = gaps(data, *calibrate(take, "lengths")), gaps(data, *calibrate(take, "squares"))
    assert g_len.sum() < g_sq.sum()
    assert np.sqrt(np.mean(g_sq**2)) < np.sqrt(np.mean(g_len**2))
    # and they differ by more than the convergence tolerance: the elbow moves
    c_len, _ = calibrate(take, "lengths")
    c_sq, _ = calibrate(take, "squares")
    assert np.linalg.norm(c_len - c_sq) > 1e-3


def test_an_unknown_joint_fit_is_a_clear_error(elbow):
    _, take = elbow
    with pytest.raises(bodycal.InvalidInputError, match="joint_fit"):
        bodycal.calibrate(take, ARM, joint_fit="median")
