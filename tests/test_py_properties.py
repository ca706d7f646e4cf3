"""Property tests (hypothesis): random rigid chains with known joints are
recovered; array inputs of any layout and real dtype give the same result;
shape, dtype, NaN and fps faults raise the documented errors.

The examples are drawn from a fixed seed (the same ones every run, so a
failure in CI is the failure on any machine); `HYPOTHESIS_PROFILE=explore`
draws new ones each run."""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import bodycal

settings.register_profile("fixed", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))

TWO = bodycal.Template.from_toml(
    """
name = "two"
root_joint = "root"

[[segment]]
name = "a"
sensor = "a"
rest = "+y"

[[segment]]
name = "b"
sensor = "b"
parent = "a"
joint = "j"
rest = "+y"
"""
)

FPS = 100.0


def smooth_rotations(rng: np.random.Generator, frames: int, amplitude: float) -> np.ndarray:
    """(frames, 3, 3) rotations along a smooth random path (Rodrigues of sinusoidal rotation vectors)."""
    t = np.arange(frames)[:, None] / FPS
    v = amplitude * np.sin(rng.uniform(2.0, 6.0, 3) * t + rng.uniform(0, 2 * np.pi, 3)) + rng.normal(size=3)
    return rodrigues(v)


def rodrigues(v: np.ndarray) -> np.ndarray:
    th = np.linalg.norm(v, axis=-1)[..., None, None]
    k = v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-300)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def chain(seed: int, frames: int, hinge_axis: np.ndarray | None = None):
    """A rigid 2-segment chain: sensor a on the parent, b on the child, the joint at
    c (in a's frame) = l (in b's frame). Returns positions, rotations, c, l, joint centres."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=3)
    c *= rng.uniform(0.1, 0.5) / np.linalg.norm(c)
    l = rng.normal(size=3)
    l *= rng.uniform(0.1, 0.5) / np.linalg.norm(l)
    Ra = smooth_rotations(rng, frames, 1.0)
    if hinge_axis is None:
        Rrel = smooth_rotations(rng, frames, 0.8)
    else:
        t = np.arange(frames) / FPS
        angle = 0.9 * np.sin(rng.uniform(1.0, 3.0) * t) + 0.5
        Rrel = rodrigues(angle[:, None] * hinge_axis)
    Rb = Ra @ Rrel
    t = np.arange(frames)[:, None] / FPS
    pa = np.hstack([np.sin(t), 1.0 + 0.1 * np.cos(2 * t), 0.3 * t])
    centre = pa + np.einsum("fij,j->fi", Ra, c)
    pb = centre - np.einsum("fij,j->fi", Rb, l)
    return np.stack([pa, pb], 1), np.stack([Ra, Rb], 1), c, l, centre


def make(*args, **kw) -> bodycal.Take:
    """A Take, without the warning that a 2-sensor rig spans less than a body."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "arrays: the sensors span", bodycal.BodycalWarning)
        return bodycal.Take(*args, **kw)


def quiet_calibrate(take, template=TWO, **kw):
    # a random rig's two sensors may sit closer than any body (c and l nearly
    # opposite): its size is right, so the units check is told so
    kw.setdefault("accept", ["units"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return bodycal.calibrate(take, template, **kw)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), frames=st.integers(300, 800))
def test_random_ball_joints_are_recovered(seed, frames):
    pos, rot, c, l, centre = chain(seed, frames)
    take = make(pos, rot, sensors=["a", "b"], fps=FPS)
    cal = quiet_calibrate(take)
    j = cal.joints["j"]
    assert j.kind == "ball"
    np.testing.assert_allclose(j.in_parent_sensor, c, atol=1e-6)
    np.testing.assert_allclose(j.in_child_sensor, l, atol=1e-6)
    assert j.rms_gap_ls < 1e-9
    np.testing.assert_allclose(cal.fixed_joint_positions(take)[:, 1], centre, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), axis=st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda a: np.linalg.norm(a) > 0.3))
def test_random_hinges_are_recovered_across_their_axis(seed, axis):
    a_child = np.array(axis) / np.linalg.norm(axis)
    pos, rot, c, l, _ = chain(seed, 600, hinge_axis=a_child)
    cal = quiet_calibrate(make(pos, rot, sensors=["a", "b"], fps=FPS))
    j = cal.joints["j"]
    assert j.kind == "hinge"
    assert abs(abs(j.axis_in_child_sensor @ a_child) - 1) < 1e-6
    # the centre is determined up to a shift along the axis (seed eq. 6 is rank 5)
    shift_p = (j.in_parent_sensor - c) @ j.axis
    shift_c = (j.in_child_sensor - l) @ j.axis_in_child_sensor
    np.testing.assert_allclose(j.in_parent_sensor - c, shift_p * j.axis, atol=1e-6)
    np.testing.assert_allclose(j.in_child_sensor - l, shift_c * j.axis_in_child_sensor, atol=1e-6)
    assert abs(shift_p - shift_c) < 1e-6


# -- layouts and dtypes ----------------------------------------------------------

@pytest.fixture(scope="module")
def arrays():
    pos, rot, *_ = chain(11, 400)
    return pos, rot


def vectors(take):
    j = quiet_calibrate(take).joints["j"]
    return np.concatenate([j.in_parent_sensor, j.in_child_sensor])


@pytest.mark.parametrize("layout", ["fortran", "strided", "reversed", "list"])
def test_any_memory_layout_gives_the_same_result(arrays, layout):
    pos, rot = arrays
    ref = make(pos, rot, sensors=["a", "b"], fps=FPS)
    if layout == "fortran":
        p, r = np.asfortranarray(pos), np.asfortranarray(rot)
    elif layout == "strided":
        big_p = np.zeros((pos.shape[0], 4, 3))
        big_p[:, ::2] = pos
        big_r = np.zeros((rot.shape[0], 4, 3, 3))
        big_r[:, ::2] = rot
        p, r = big_p[:, ::2], big_r[:, ::2]
        assert not p.flags.c_contiguous
    elif layout == "reversed":
        # a view with negative strides holding the same values
        p = np.ascontiguousarray(pos[::-1])[::-1]
        r = np.ascontiguousarray(rot[::-1])[::-1]
        assert p.strides[0] < 0
    else:
        p, r = pos.tolist(), rot.tolist()
    take = make(p, r, sensors=["a", "b"], fps=FPS)
    assert np.array_equal(take.positions, ref.positions)
    assert np.array_equal(take.rotations, ref.rotations)
    assert np.array_equal(vectors(take), vectors(ref))


def test_float32_is_converted_exactly(arrays):
    pos, rot = arrays
    p32, r32 = pos.astype(np.float32), rot.astype(np.float32)
    a = make(p32, r32, sensors=["a", "b"], fps=FPS)
    b = make(p32.astype(np.float64), r32.astype(np.float64), sensors=["a", "b"], fps=FPS)
    assert a.positions.dtype == np.float64
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(vectors(a), vectors(b))
    # and within float32 precision of the float64 take
    assert np.max(np.abs(vectors(a) - vectors(make(pos, rot, sensors=["a", "b"], fps=FPS)))) < 1e-5


def test_integer_and_big_endian_arrays_are_accepted(arrays):
    pos, rot = arrays
    mm = np.round(pos * 1000).astype(np.int32)
    take = make(mm, rot.astype(">f8"), sensors=["a", "b"], fps=FPS, units="mm")
    np.testing.assert_allclose(take.positions, mm / 1000.0)
    np.testing.assert_array_equal(take.rotations, make(pos, rot, sensors=["a", "b"], fps=FPS).rotations)


def test_quaternions_and_matrices_give_the_same_take(arrays):
    pos, rot = arrays
    a = make(pos, rot, sensors=["a", "b"], fps=FPS)
    b = make(pos, quaternions=a.quaternions, sensors=["a", "b"], fps=FPS)
    np.testing.assert_allclose(b.rotations, a.rotations, atol=1e-14)
    assert np.all(a.quaternions[..., 0] >= 0)


# -- faults raise the documented errors -----------------------------------------

SHAPE = re.compile(r"^positions: expected \(frames, sensors, 3\), got \(.*\)$")


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shape=st.lists(st.integers(1, 5), min_size=0, max_size=4).filter(lambda s: len(s) != 3 or s[2] != 3))
def test_wrong_position_shapes_name_the_expected_shape(shape):
    with pytest.raises(bodycal.InvalidTakeError) as e:
        bodycal.Take(np.zeros(shape), quaternions=np.zeros((1, 1, 4)), sensors=["a"], fps=FPS)
    assert SHAPE.match(str(e.value)), str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, bodycal.BodycalError)


def test_the_shape_message_of_the_issue():
    with pytest.raises(bodycal.InvalidTakeError, match=re.escape("positions: expected (frames, sensors, 3), got (10, 4)")):
        bodycal.Take(np.zeros((10, 4)), np.zeros((10, 4, 3, 3)), sensors=list("abcd"), fps=FPS)


@settings(max_examples=120, deadline=None)
@given(frames=st.integers(1, 6), sensors=st.integers(1, 4), tail=st.lists(st.integers(1, 5), min_size=0, max_size=3))
def test_wrong_rotation_shapes_are_refused(frames, sensors, tail):
    shape = (frames, sensors, *tail)
    if tuple(tail) == (3, 3):
        return
    with pytest.raises(bodycal.InvalidTakeError, match=r"^rotations: expected \(frames, sensors, 3, 3\) = "):
        bodycal.Take(np.zeros((frames, sensors, 3)), np.zeros(shape), sensors=[f"s{i}" for i in range(sensors)], fps=FPS)


@pytest.mark.parametrize("dtype", [bool, complex, object, "U3"])
def test_non_real_dtypes_are_refused(dtype):
    with pytest.raises(bodycal.InvalidTakeError, match="positions: dtype"):
        bodycal.Take(np.zeros((2, 1, 3), dtype=dtype), quaternions=np.ones((2, 1, 4)), sensors=["a"], fps=FPS)


@pytest.mark.parametrize("fps", [float("nan"), float("inf"), -1.0, 0.0])
def test_non_finite_or_non_positive_fps_is_refused(arrays, fps):
    pos, rot = arrays
    with pytest.raises(bodycal.InvalidTakeError, match="fps"):
        bodycal.Take(pos, rot, sensors=["a", "b"], fps=fps)


@pytest.mark.parametrize("labels", [["a"], ["a", "b", "c"], ["a", "a"], ["a", ""], "ab"])
def test_labels_must_match_the_sensors(arrays, labels):
    pos, rot = arrays
    with pytest.raises(bodycal.InvalidTakeError, match="sensor"):
        bodycal.Take(pos, rot, sensors=labels, fps=FPS)


def test_rotations_and_quaternions_are_exclusive(arrays):
    pos, rot = arrays
    with pytest.raises(bodycal.InvalidTakeError, match="not both"):
        bodycal.Take(pos, rot, np.ones(pos.shape[:2] + (4,)), sensors=["a", "b"], fps=FPS)
    with pytest.raises(bodycal.InvalidTakeError, match="give rotations"):
        bodycal.Take(pos, sensors=["a", "b"], fps=FPS)


def test_nan_marks_a_whole_sample_missing(arrays):
    pos, rot = arrays
    pos = pos.copy()
    pos[5, 1, 2] = np.nan
    rot = rot.copy()
    rot[7, 0, 1, 1] = np.nan
    take = make(pos, rot, sensors=["a", "b"], fps=FPS)
    assert not take.valid[5, 1] and not take.valid[7, 0] and take.valid.sum() == take.valid.size - 2
    assert np.isnan(take.positions[7, 0]).all() and np.isnan(take.quaternions[5, 1]).all()
    assert quiet_calibrate(take).joints["j"].frames_used == take.frames - 2


def test_a_sensor_missing_in_every_frame_is_an_invalid_take(arrays):
    pos, rot = arrays
    pos = pos.copy()
    pos[:, 1] = np.nan
    take = make(pos, rot, sensors=["a", "b"], fps=FPS)
    with pytest.raises(bodycal.InvalidTakeError, match='sensor "b" is missing in every frame'):
        bodycal.calibrate(take, TWO)


def test_a_take_without_the_templates_sensors_is_an_invalid_take(arrays):
    pos, rot = arrays
    take = make(pos, rot, sensors=["a", "c"], fps=FPS)
    with pytest.raises(bodycal.InvalidTakeError, match='unknown sensor label "c"'):
        bodycal.calibrate(take, TWO)
    only_a = make(pos[:, :1], rot[:, :1], sensors=["a"], fps=FPS)
    with pytest.raises(bodycal.InvalidTakeError, match='sensor "b" of the template .* is not in the take'):
        bodycal.calibrate(only_a, TWO)


def test_bad_quaternions_and_matrices_become_missing_with_a_warning(arrays):
    pos, rot = arrays
    q = make(pos, rot, sensors=["a", "b"], fps=FPS).quaternions.copy()
    q[3, 0] *= 2.0
    with pytest.warns(bodycal.BodycalWarning, match="quaternion norm"):
        take = bodycal.Take(pos, quaternions=q, sensors=["a", "b"], fps=FPS)
    assert not take.valid[3, 0]
    r = rot.copy()
    r[4, 1] *= -1.0
    with pytest.warns(bodycal.BodycalWarning, match="far from orthonormal"):
        take = bodycal.Take(pos, r, sensors=["a", "b"], fps=FPS)
    assert not take.valid[4, 1]
