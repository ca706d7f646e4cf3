"""The public face of `import bodycal`: names and docstrings, the exception
tree, warnings, panics at the boundary, threads and the GIL, output arrays."""

from __future__ import annotations

import inspect
import json
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
CLIPS = [ROOT / f"data/cmu/131_0{k}.bvh" for k in (1, 2, 3)]


@pytest.fixture(scope="module")
def simulated():
    return bodycal.simulate(CLIPS[0], noise="realistic", seed=4)


@pytest.fixture(scope="module")
def motion(simulated):
    take, _ = simulated
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return bodycal.solve(take.slice(0, 500))


def quiet(f, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return f(*a, **kw)


# -- names and docs ---------------------------------------------------------------

def test_all_names_resolve_and_the_native_module_is_private():
    for name in bodycal.__all__:
        assert hasattr(bodycal, name), name
    assert bodycal.Take.__module__ == "bodycal"
    assert "_core" not in bodycal.__all__
    assert (Path(bodycal.__file__).parent / "py.typed").exists()
    assert (Path(bodycal.__file__).parent / "_core.pyi").exists()


ARRAY_DOCS = {
    bodycal.Take: ["(frames, sensors, 3)", "(frames, sensors, 3, 3)", "(frames, sensors, 4)", "(w, x, y, z)"],
    bodycal.Motion: ["(frames, J, 3)", "(frames, J, 4)", "(w, x, y, z)", "(frames, 3)", "(frames, J)", "(frames,)"],
    bodycal.Calibration: ["Attributes"],
    bodycal.Joint: ["shape (3,)", "shape (6,)"],
    bodycal.Truth: ["(frames, Jt, 3)"],
    bodycal.read_take: ["(frames, sensors, 3)", "(w, x, y, z)", "Raises"],
    bodycal.solve: ["(frames, J, 3)", "(frames, J, 4)", "(w, x, y, z)", "Parameters", "Returns", "Raises"],
    bodycal.calibrate: ["Parameters", "Returns", "Raises"],
    bodycal.simulate: ["(frames, 17, 3)", "Parameters", "Returns"],
}


@pytest.mark.parametrize("name", [n for n in bodycal.__all__ if n != "__version__"])
def test_every_public_name_has_a_numpy_style_docstring(name):
    obj = getattr(bodycal, name)
    doc = inspect.getdoc(obj)
    assert doc and len(doc) > 40, name
    for needle in ARRAY_DOCS.get(obj, []):
        assert needle in doc, (name, needle)


def test_method_docstrings():
    for cls in (bodycal.Take, bodycal.Template, bodycal.Calibration, bodycal.Motion, bodycal.Truth):
        for name, member in inspect.getmembers(cls):
            if not name.startswith("_") and callable(member):
                assert inspect.getdoc(member), f"{cls.__name__}.{name}"
    assert "(frames, joints, 3)" in bodycal.Calibration.fixed_joint_positions.__doc__


# -- the exception tree -----------------------------------------------------------

def test_exception_tree():
    E = bodycal
    for cls, bases in [
        (E.InvalidInputError, (E.BodycalError, ValueError)),
        (E.InvalidTakeError, (E.InvalidInputError, ValueError)),
        (E.TemplateError, (E.InvalidInputError,)),
        (E.InvalidBvhError, (E.InvalidInputError,)),
        (E.BodycalIOError, (E.BodycalError, OSError)),
        (E.MissingFileError, (E.BodycalIOError, FileNotFoundError)),
        (E.InternalError, (E.BodycalError, RuntimeError)),
        (E.NotConvergedWarning, (E.BodycalWarning, UserWarning)),
    ]:
        for b in bases:
            assert issubclass(cls, b), (cls, b)
    assert issubclass(E.BodycalError, Exception) and not issubclass(E.BodycalWarning, E.BodycalError)


def test_missing_files_are_file_not_found_errors(tmp_path):
    missing = tmp_path / "nope.csv"
    with pytest.raises(FileNotFoundError) as e:
        bodycal.read_take(missing)
    assert isinstance(e.value, bodycal.BodycalError)
    assert e.value.errno == 2 and e.value.filename == str(missing)
    with pytest.raises(FileNotFoundError):
        bodycal.Template.from_toml(tmp_path / "nope.toml")
    with pytest.raises(FileNotFoundError):
        bodycal.simulate([CLIPS[0], tmp_path / "nope.bvh"])
    with pytest.raises(FileNotFoundError):
        bodycal.calibrate(bodycal.simulate(CLIPS[0])[0], tmp_path / "nope.toml")
    with pytest.raises(FileNotFoundError):
        bodycal.solve(bodycal.simulate(CLIPS[0])[0], character=str(tmp_path / "nope.glb"))


def test_io_errors_are_os_errors(motion, tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(bodycal.BodycalIOError) as e:
        motion.write_outputs(tmp_path / "file")  # a file where a directory should be
    assert isinstance(e.value, OSError)


def test_bad_inputs_raise_the_documented_errors(tmp_path, simulated):
    take, _ = simulated
    bad = tmp_path / "bad.csv"
    bad.write_text("frame,time,sensor,x,y,z,qw,qx,qy,qz\n0,0,pelvis,1,2\n")
    with pytest.raises(bodycal.InvalidTakeError, match=r"bad\.csv:2"):
        bodycal.read_take(bad)
    (tmp_path / "take.txt").write_text("")
    with pytest.raises(bodycal.InvalidTakeError, match="unknown take format"):
        bodycal.read_take(tmp_path / "take.txt")
    with pytest.raises(bodycal.TemplateError, match=r"<string>:\d+"):
        bodycal.Template.from_toml("name = 'x'\n[[segment]]\nname = 'a'\nsensor = 'a'\nrest = 'sideways'\n")
    garbage = tmp_path / "g.bvh"
    garbage.write_text("HIERARCHY\nROOT x\n{\n")
    with pytest.raises(bodycal.InvalidBvhError):
        bodycal.simulate(garbage)
    with pytest.raises(bodycal.InvalidInputError, match="template"):
        bodycal.calibrate(take, 42)


@pytest.mark.parametrize(
    "options,match",
    [
        ({"steps": -1}, "^steps=: -1"),
        ({"spring": 0.0}, "^spring=: 0"),
        ({"tolerance_mm": float("nan")}, "^tolerance_mm=: NaN"),
        ({"up": "sideways"}, "^up=: \"sideways\": expected one of"),
        ({"bvh_units": "mm"}, "^bvh_units=: \"mm\": expected one of m, cm"),
        ({"threads": 0}, "^threads=: 0"),
        ({"stride": 0}, "^stride=: 0"),
        ({"min_rotation": -1.0}, "^min_rotation=: -1"),
        ({"tpose_frame": 10**9}, "^tpose_frame=: 1000000000 is outside the take"),
        ({"report_frame": -1}, "^report_frame=: -1"),
        ({"solver": "euler"}, "^solver=: \"euler\": expected one of newton, seed"),
    ],
)
def test_bad_options_are_invalid_input(simulated, options, match):
    take, _ = simulated
    with pytest.raises(bodycal.InvalidInputError, match=match):
        quiet(bodycal.solve, take.slice(0, 50), **options)


def test_reading_options(simulated, tmp_path):
    take, _ = simulated
    take.write(tmp_path / "t.csv")
    with pytest.raises(bodycal.InvalidInputError, match="units"):
        bodycal.read_take(tmp_path / "t.csv", units="furlong")
    with pytest.raises(bodycal.InvalidInputError, match="fps"):
        bodycal.read_take(tmp_path / "t.csv", fps=-2.0)
    assert bodycal.read_take(tmp_path / "t.csv", fps=50.0).fps == 50.0
    # a body 1 mm across: read as asked, refused before calibrating
    mm = bodycal.read_take(tmp_path / "t.csv", units="mm")
    with pytest.raises(bodycal.InvalidInputError, match=r"\(units= m\); if this size is right, pass accept= units"):
        bodycal.calibrate(mm)


def test_a_panic_becomes_an_internal_error():
    with pytest.raises(bodycal.InternalError, match="a bug in bodycal.*boom") as e:
        bodycal._core._panic("boom")
    assert isinstance(e.value, Exception)  # not pyo3's PanicException (a BaseException)
    # the module keeps working afterwards
    assert bodycal.default_template().name == "seed-17"


# -- warnings ---------------------------------------------------------------------

def test_not_converged_is_warned_once_with_the_count(simulated):
    take, _ = simulated
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # the seed's integrator needs hundreds of steps; Gauss-Newton would converge
        m = bodycal.solve(take.slice(0, 100), steps=3, solver="seed")
    nc = [w for w in caught if issubclass(w.category, bodycal.NotConvergedWarning)]
    assert len(nc) == 1
    n = int((m.steps == 3).sum())
    assert n > 0 and str(nc[0].message).startswith(f"{n} of 100 frames reached the step cap (steps=3)")
    assert nc[0].filename == __file__  # attributed to the caller's line


def test_calibration_warnings_are_bodycal_warnings(simulated):
    take, _ = simulated
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cal = bodycal.calibrate(take)
    issued = [str(w.message) for w in caught if issubclass(w.category, bodycal.BodycalWarning)]
    # each of the calibration's warnings, once: the unmoved clavicles, the bent neck chain
    assert issued == cal.warnings
    assert any("sternoclavicular" in w and "prior" in w for w in issued)
    assert any(w.startswith("chain c7..c4 (vc7 to skullbase)") for w in issued)
    with warnings.catch_warnings():
        warnings.simplefilter("error", bodycal.BodycalWarning)
        with pytest.raises(bodycal.BodycalWarning):
            bodycal.calibrate(take)


# -- outputs ----------------------------------------------------------------------

def test_motion_arrays(motion):
    F, J = motion.frames, len(motion.joint_names)
    assert motion.joint_names[0] == "HumanoidRoot" and len(motion) == F == 500
    for name, shape, dtype in [
        ("joint_positions", (F, J, 3), np.float64),
        ("local_rotations", (F, J, 4), np.float64),
        ("root_translation", (F, 3), np.float64),
        ("gaps", (F, J), np.float64),
        ("steps", (F,), np.int64),
        ("chain_steps", (F,), np.int64),
    ]:
        a = getattr(motion, name)
        assert a.shape == shape and a.dtype == dtype, name
        # a new writable copy on every access: changing it changes nothing of the motion
        b = getattr(motion, name)
        assert a.flags.writeable and b is not a and np.array_equal(a, b), name
        a[0] = 0
        assert np.array_equal(getattr(motion, name), b), name
    np.testing.assert_allclose(np.linalg.norm(motion.local_rotations, axis=-1), 1, atol=1e-12)
    assert np.all(motion.gaps[:, 0] == 0) and np.all(motion.gaps >= 0)
    d = motion.to_dict()
    assert d["format"] == "bodycal-calibration/1" and d["frames"] == F
    # per-frame gaps: their rms is calibration.json's rms_gap_relaxed
    rms = np.sqrt(np.mean(motion.gaps**2, axis=0))
    for j, name in enumerate(motion.joint_names[1:], start=1):
        assert abs(rms[j] - d["joints"][name]["rms_gap_relaxed"]) < 1e-9, name
    ends = motion.end_errors
    assert set(ends) == {"joined_without_relaxation", "relaxed_and_joined"}
    assert ends == d["end_errors"]
    assert ends["relaxed_and_joined"]["mean"] < ends["joined_without_relaxation"]["mean"]


def test_calibration_objects(motion, simulated, tmp_path):
    take, truth = simulated
    cal = motion.calibration
    assert cal.joint_names == motion.joint_names and cal.segment_names[0] == "pelvis"
    assert list(cal.joints) == motion.joint_names[1:]
    knee = cal.joints["l_knee"]
    assert knee.kind == "hinge" and knee.axis.shape == (3,) and knee.singular_values.shape == (6,)
    assert abs(np.linalg.norm(knee.axis) - 1) < 1e-12 and knee.parent_segment == "l_thigh"
    assert cal.joints["vl1"].singular_values is None and cal.joints["vl1"].kind == "ball"
    # the rule that placed each centre (calibration.json's `rule`)
    assert knee.rule == "plane_both" and cal.joints["vl1"].rule == "chain"
    assert cal.joints["l_hip"].rule == "data" and cal.joints["l_sternoclavicular"].rule == "fixed_anchored"
    for seg, length in truth.bone_lengths.items():
        if "clavicle" not in seg:  # a fixed joint, placed by the prior
            assert abs(cal.bone_lengths[seg] - length) < 0.02, seg
    fixed = cal.fixed_joint_positions(take)
    assert fixed.shape == (take.frames, len(cal.joint_names), 3)
    j = cal.joint_names.index
    assert np.isnan(fixed[:, j("vl1")]).all() and np.isfinite(fixed[:, j("l_hip")]).all()
    assert np.median(np.linalg.norm(fixed[:500, j("l_knee")] - motion.joint_positions[:, j("l_knee")], axis=-1)) < 0.02
    cal.to_json(tmp_path / "subject.json")
    assert json.loads((tmp_path / "subject.json").read_text()) == cal.to_dict()
    assert "relaxation" not in cal.to_dict()


def test_truth(simulated, tmp_path):
    take, truth = simulated
    assert truth.centres.shape == (take.frames, len(truth.joints), 3) and truth.joints[0] == "HumanoidRoot"
    assert truth.noise == "realistic" and truth.seed == 4 and truth.frames == take.frames
    truth.to_json(tmp_path / "truth.json")
    d = json.loads((tmp_path / "truth.json").read_text())
    assert d == truth.to_dict()
    np.testing.assert_allclose(np.array(d["centres"]), truth.centres)


def test_take_round_trips_through_files(simulated, tmp_path):
    take, _ = simulated
    for ext in ("csv", "npz"):
        take.write(tmp_path / f"t.{ext}")
        back = bodycal.read_take(tmp_path / f"t.{ext}")
        assert back.sensors == take.sensors and back.frames == take.frames
        np.testing.assert_allclose(back.positions, take.positions, atol=1e-6)
        np.testing.assert_allclose(back.quaternions, take.quaternions, atol=1e-6)
    p = take.positions
    p[:] = 0
    assert p.flags.writeable and not np.array_equal(take.positions, p, equal_nan=True)


def test_templates(tmp_path):
    t = bodycal.default_template()
    assert t.sensors[0] == "pelvis" and len(t.sensors) == 17 and t.chains == [["l5", "l1", "t10"], ["c7", "c4"]]
    assert t.parents["l_calf"] == "l_thigh" and t.parents["pelvis"] is None
    (tmp_path / "t.toml").write_text(t.to_toml())
    for source in (tmp_path / "t.toml", str(tmp_path / "t.toml"), t.to_toml()):
        u = bodycal.Template.from_toml(source)
        assert u.segments == t.segments and u.joint_names == t.joint_names


# -- threads and the GIL ----------------------------------------------------------

def test_results_do_not_depend_on_the_thread_count(simulated):
    take, _ = simulated
    part = take.slice(0, 600)
    one = quiet(bodycal.solve, part, threads=1)
    two = quiet(bodycal.solve, part, threads=2)
    assert np.array_equal(one.joint_positions, two.joint_positions)
    assert np.array_equal(one.local_rotations, two.local_rotations)
    assert one.to_dict() == two.to_dict()


def test_the_gil_is_released_while_solving(simulated):
    take, _ = simulated
    done = threading.Event()
    ticks = []

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    t0 = time.perf_counter()
    # the seed's integrator: slow enough to watch the other thread run
    quiet(bodycal.solve, take, threads=1, solver="seed")
    t1 = time.perf_counter()
    done.set()
    counter.join()
    during = [t for t in ticks if t0 < t < t1]
    assert t1 - t0 > 0.2
    # the counting thread ran all through the solve (ticks every ~1 ms, not just before and after)
    assert len(during) > 0.3 * (t1 - t0) / 0.001 * 0.1
    gaps = np.diff([t0, *during, t1])
    assert gaps.max() < 0.5 * (t1 - t0)


def test_reusing_a_calibration_matches_sensor_columns_by_label(simulated):
    take, _ = simulated
    part = take.slice(0, 300)
    cal = quiet(bodycal.calibrate, take)
    order = np.arange(len(part.sensors))[::-1]
    shuffled = bodycal.Take(part.positions[:, order], part.rotations[:, order],
                            sensors=[part.sensors[i] for i in order], fps=part.fps)
    a = quiet(bodycal.solve, part, calibration=cal)
    b = quiet(bodycal.solve, shuffled, calibration=cal)
    np.testing.assert_allclose(a.joint_positions, b.joint_positions, atol=1e-12)
    # the subject's own template is accepted, another one refused (as the CLI)
    same = quiet(bodycal.solve, part, bodycal.default_template(), calibration=cal)
    np.testing.assert_array_equal(same.joint_positions, a.joint_positions)
    other = bodycal.default_template().to_toml().replace('name = "seed-17"', 'name = "another"')
    with pytest.raises(bodycal.InvalidInputError, match="carries its own template"):
        bodycal.solve(part, other, calibration=cal)
    with pytest.raises(bodycal.InvalidInputError, match="not both"):
        bodycal.solve(part, calibration=cal, subject="subject.json")
    with pytest.raises(bodycal.InvalidInputError, match="step-1 options"):
        bodycal.solve(part, calibration=cal, stride=2)


def test_simulated_shrug_moves_the_clavicles_and_is_recorded():
    still, _ = bodycal.simulate(CLIPS[0], noise="clean", seed=2)
    moving, truth = bodycal.simulate(CLIPS[0], noise="clean", seed=2, shrug=15.0)
    assert truth.to_dict()["shrug_deg"] == 15.0
    i = still.sensors.index("l_clavicle")
    # the clavicle sensors move relative to the chest only with the shrug
    c = still.sensors.index("chest")

    def spread(take):
        rel = np.einsum("fji,fj->fi", take.rotations[:, c], take.positions[:, i] - take.positions[:, c])
        return float(np.linalg.norm(rel - rel.mean(axis=0), axis=1).max())

    assert spread(still) < 1e-6 < 0.01 < spread(moving)
    with pytest.raises(bodycal.InvalidInputError, match="shrug must be"):
        bodycal.simulate(CLIPS[0], shrug=90.0)


def test_another_body_scales_the_bones_and_is_recorded():
    recorded, t0 = bodycal.simulate(CLIPS[0], noise="clean", seed=2)
    other, t1 = bodycal.simulate(CLIPS[0], noise="clean", seed=2, proportions=0.05)
    factors = t1.to_dict()["proportions"]["factors"]
    assert "proportions" not in t0.to_dict()
    lengths0, lengths1 = t0.to_dict()["bone_lengths"], t1.to_dict()["bone_lengths"]
    for bone, length in lengths1.items():
        assert length == pytest.approx(lengths0[bone] * factors[bone], abs=1e-6)
    assert max(abs(f - 1.0) for f in factors.values()) > 0.01
    # the same motion: the sensors turn alike, their positions differ
    np.testing.assert_allclose(other.rotations, recorded.rotations, atol=1e-6)
    assert np.abs(other.positions - recorded.positions).max() > 0.005
    with pytest.raises(bodycal.InvalidInputError, match="proportions.*at most 0.2"):
        bodycal.simulate(CLIPS[0], proportions=-0.1)


def test_noise_terms_left_out_change_that_term_alone():
    full, t_full = bodycal.simulate(CLIPS[0], noise="realistic", seed=3)
    none, t_none = bodycal.simulate(CLIPS[0], noise="realistic", seed=3, without=["white", "drift", "soft-tissue"])
    clean, _ = bodycal.simulate(CLIPS[0], noise="clean", seed=3)
    # the realistic level without its three terms is the clean take, bit for bit
    np.testing.assert_array_equal(none.positions, clean.positions)
    np.testing.assert_array_equal(none.rotations, clean.rotations)
    # the drift moves positions only: the rotations are the full take's
    nodrift, t_nd = bodycal.simulate(CLIPS[0], noise="realistic", seed=3, without="drift")
    np.testing.assert_array_equal(nodrift.rotations, full.rotations)
    assert 0.5e-3 < np.abs(nodrift.positions - full.positions).mean() < 10e-3
    assert t_nd.to_dict()["without"] == ["drift"] and "without" not in t_full.to_dict()
    assert t_none.to_dict()["parameters"]["soft_tissue_mm"] == 0.0
    with pytest.raises(bodycal.InvalidInputError, match="soft-tissue"):
        bodycal.simulate(CLIPS[0], without=["jitter"])
    with pytest.raises(bodycal.InvalidInputError, match="without"):
        bodycal.simulate(CLIPS[0], without=3)


def test_warnings_carry_their_kind_and_joint(simulated):
    """Each finding is a BodycalWarning subclass with kind/joint/sensor, so it can be filtered."""
    take, _ = simulated
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bodycal.calibrate(take)
    found = [w.message for w in caught if isinstance(w.message, bodycal.BodycalWarning)]
    unexercised = [w for w in found if isinstance(w, bodycal.UnexercisedJointWarning)]
    assert {w.joint for w in unexercised} == {"l_sternoclavicular", "r_sternoclavicular"}, found
    assert all(w.kind == "unexercised_joint" and w.sensor is None for w in unexercised)
    assert any(isinstance(w, bodycal.BentChainWarning) and w.joint == "vc7" for w in found), found
    # one kind silenced, the others still raised
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.simplefilter("ignore", bodycal.UnexercisedJointWarning)
        bodycal.calibrate(take)
    kinds = {w.message.kind for w in caught if isinstance(w.message, bodycal.BodycalWarning)}
    assert "unexercised_joint" not in kinds and "bent_chain" in kinds, kinds


def test_simulated_soft_tissue_model_is_chosen_and_recorded():
    """soft_tissue_model= is the CLI's --soft-tissue-model: another artefact on the same
    mounting and motion, and the truth names the model."""
    base, truth0 = bodycal.simulate(CLIPS[0], noise="realistic", seed=3)
    other, truth = bodycal.simulate(CLIPS[0], noise="realistic", seed=3, soft_tissue_model="literature")
    assert "soft_tissue_model" not in truth0.to_dict()
    assert truth.to_dict()["soft_tissue_model"] == "literature"
    # the same mounting and noise, another soft-tissue artefact
    assert base.positions.shape == other.positions.shape
    assert not np.allclose(base.positions, other.positions)
    np.testing.assert_array_equal(truth0.centres, truth.centres)
    with pytest.raises(bodycal.InvalidInputError, match="soft_tissue_model"):
        bodycal.simulate(CLIPS[0], soft_tissue_model="sideways")


def test_slow_offsets_are_a_step1_option(simulated):
    """``offsets`` (``--offsets``): fitted by default on a simulated take (it drifts), said in
    the calibration's dict; ``"off"`` leaves the positions as recorded; a bad value and a given
    calibration are refused as the CLI refuses them."""
    take, _ = simulated
    on = quiet(bodycal.calibrate, take)
    off = quiet(bodycal.calibrate, take, offsets="off")
    rms = on.to_dict()["offsets"]["rms"]
    assert len(rms) == 17 and max(rms.values()) > 2e-4 and max(rms.values()) < 0.02
    assert "offsets" not in off.to_dict()
    knee_on, knee_off = on.joints["l_knee"].in_parent_sensor, off.joints["l_knee"].in_parent_sensor
    assert 1e-5 < np.linalg.norm(knee_on - knee_off) < 0.01
    with pytest.raises(bodycal.InvalidInputError, match="auto, on, off"):
        bodycal.calibrate(take, offsets="sometimes")
    with pytest.raises(bodycal.InvalidInputError, match="step-1 options"):
        bodycal.solve(take, calibration=on, offsets="on")


def test_an_npz_marked_drift_free_gets_no_slow_offsets(simulated, tmp_path):
    """An NPZ written by numpy with ``drift_free=True`` (an optical recording) is calibrated
    without slow offsets under ``offsets="auto"``, as a C3D's clusters are; ``"on"`` still fits
    them; a flag that is not a boolean or 0/1 is refused naming the member."""
    take, _ = simulated
    take = take.slice(0, 1200)
    arrays = dict(positions=take.positions, quaternions=take.quaternions,
                  sensors=np.array(take.sensors, dtype=str), fps=take.fps)
    marked, plain, bad = tmp_path / "optical.npz", tmp_path / "tracker.npz", tmp_path / "bad.npz"
    np.savez(marked, drift_free=True, **arrays)
    np.savez(plain, **arrays)
    np.savez(bad, drift_free=2, **arrays)
    assert "offsets" not in quiet(bodycal.calibrate, bodycal.read_take(marked)).to_dict()
    assert "offsets" in quiet(bodycal.calibrate, bodycal.read_take(plain)).to_dict()
    assert "offsets" in quiet(bodycal.calibrate, bodycal.read_take(marked), offsets="on").to_dict()
    with pytest.raises(bodycal.InvalidTakeError, match="drift_free: expected true or false"):
        bodycal.read_take(bad)


def test_a_take_made_from_optical_arrays_is_marked_drift_free(simulated, tmp_path):
    """``Take(..., drift_free=True)``: no slow offsets under ``offsets="auto"``; the mark is kept by
    a slice and by ``Take.write`` to NPZ, and is false by default and for a simulated take."""
    take, _ = simulated
    take = take.slice(0, 1200)
    assert take.drift_free is False
    optical = bodycal.Take(take.positions, quaternions=take.quaternions, sensors=take.sensors,
                           fps=take.fps, drift_free=True)
    assert optical.drift_free and optical[100:].drift_free
    assert "offsets" not in quiet(bodycal.calibrate, optical).to_dict()
    plain = bodycal.Take(take.positions, quaternions=take.quaternions, sensors=take.sensors, fps=take.fps)
    assert not plain.drift_free and "offsets" in quiet(bodycal.calibrate, plain).to_dict()
    path = tmp_path / "optical.npz"
    optical.write(path)
    assert bodycal.read_take(path).drift_free
    assert bool(np.load(path)["drift_free"]) is True
    # and to a take CSV, as a last column that pandas reads like any other
    path = tmp_path / "optical.csv"
    optical.write(path)
    assert bodycal.read_take(path).drift_free
    frame = pd.read_csv(path)
    assert list(frame.columns)[-1] == "drift_free" and frame["drift_free"].all()
    plain.write(tmp_path / "plain.csv")
    assert not bodycal.read_take(tmp_path / "plain.csv").drift_free
    assert "drift_free" not in pd.read_csv(tmp_path / "plain.csv").columns


def test_measured_bone_lengths_place_a_wrist_that_only_twists():
    # the CMU 01 jump: its hands only twist, so the take cannot measure the forearms
    take, truth = bodycal.simulate(ROOT / "data/cmu/01_01_first300.bvh", noise="realistic", seed=1)
    true = truth.to_dict()["bone_lengths"]
    plain = quiet(bodycal.calibrate, take)
    assert plain.length_from["l_forearm"] == "prior"
    given = {"l_forearm": true["l_forearm"], "r_forearm": true["r_forearm"]}
    with pytest.warns(bodycal.BodycalWarning, match="l_forearm length measured on the subject"):
        cal = bodycal.calibrate(take, bone_lengths=given)
    for bone, length in given.items():
        assert cal.length_from[bone] == "measured"
        assert cal.bone_lengths[bone] == pytest.approx(length, abs=1e-9)
        lo, hi = cal.length_interval95[bone]
        assert lo == pytest.approx(length - 0.01) and hi == pytest.approx(length + 0.01)
    assert cal.joints["l_wrist"].rule == "twist_measured"
    # solve takes it as calibrate does, and not beside a given calibration
    motion = quiet(bodycal.solve, take, bone_lengths=given)
    assert motion.calibration.bone_lengths["l_forearm"] == pytest.approx(given["l_forearm"], abs=1e-9)
    with pytest.raises(bodycal.InvalidInputError, match="step-1 options"):
        bodycal.solve(take, calibration=cal, bone_lengths=given)
    with pytest.raises(bodycal.InvalidInputError, match=r"bone_lengths=.*no segment \"l_forarm\""):
        bodycal.calibrate(take, bone_lengths={"l_forarm": 0.2})
    with pytest.raises(bodycal.InvalidInputError, match="not a bone length"):
        bodycal.calibrate(take, bone_lengths={"l_forearm": 0.0})
