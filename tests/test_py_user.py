"""The Python API as numpy/scipy/pandas/xarray/Jupyter users meet it: time
axes, take[a:b], start=/end=, DataFrames and Datasets, scipy rotations on the
output arrays, load_subject, reprs and HTML tables, progress=."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import bodycal

ROOT = Path(__file__).parents[1]
CLIP = ROOT / "data/cmu/131_01.bvh"


def quiet(f, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        return f(*a, **kw)


@pytest.fixture(scope="module")
def take():
    t, _ = bodycal.simulate(CLIP, noise="realistic", seed=4)
    return t.slice(0, 600)


@pytest.fixture(scope="module")
def take_csv(take, tmp_path_factory):
    # a CSV take whose time column starts at 10 s
    path = tmp_path_factory.mktemp("csv") / "take.csv"
    take.write(path)
    lines = path.read_text().splitlines()
    head, rows = lines[0], lines[1:]
    cols = head.split(",")
    it = cols.index("time")
    shifted = []
    for r in rows:
        f = r.split(",")
        f[it] = repr(float(f[it]) + 10.0)
        shifted.append(",".join(f))
    path.write_text("\n".join([head, *shifted]) + "\n")
    return path


@pytest.fixture(scope="module")
def motion(take):
    return quiet(bodycal.solve, take)


def nan_equal(a, b):
    return np.array_equal(a, b, equal_nan=True)


# -- time ---------------------------------------------------------------------------

def test_time_is_seconds_from_the_time_column(take, take_csv, motion):
    assert take.time.dtype == np.float64 and take.time.shape == (take.frames,)
    assert np.allclose(take.time, np.arange(take.frames) / take.fps)
    read = quiet(bodycal.read_take, take_csv)
    assert read.time[0] == pytest.approx(10.0)
    assert np.allclose(np.diff(read.time), 1 / read.fps)
    assert np.array_equal(motion.time, take.time)
    solved = quiet(bodycal.solve, read[100:300])
    assert np.allclose(solved.time, read.time[100:300])


# -- take[a:b] ------------------------------------------------------------------------

def test_slicing_keeps_sensors_rate_and_time(take):
    part = take[100:250]
    assert part.frames == 150 and part.sensors == take.sensors and part.fps == take.fps
    assert nan_equal(part.positions, take.positions[100:250])
    assert nan_equal(part.quaternions, take.quaternions[100:250])
    assert np.array_equal(part.time, take.time[100:250])
    # negative numbers count from the end, open ends as for a list
    assert nan_equal(take[-50:].positions, take.positions[-50:])
    assert take[:-100].frames == take.frames - 100
    assert take[-10:-5].time[0] == take.time[-10]
    # a slice of a slice keeps the time offset
    assert np.array_equal(take[100:300][50:60].time, take.time[150:160])
    assert take[:].frames == take.frames


def test_slicing_refuses_steps_single_frames_and_empty_ranges(take):
    with pytest.raises(ValueError, match="step"):
        take[::2]
    with pytest.raises(TypeError, match=r"take\[i:i\+1\]"):
        take[5]
    with pytest.raises(bodycal.InvalidTakeError, match="holds no frame"):
        take[300:200]
    with pytest.raises(bodycal.InvalidTakeError, match="holds no frame"):
        take[take.frames:]


# -- start= / end= -------------------------------------------------------------------

def test_start_end_solve_the_slice(take, tmp_path):
    a = quiet(bodycal.solve, take, start=100, end=400)
    b = quiet(bodycal.solve, take[100:400])
    a.write_outputs(tmp_path / "a")
    b.write_outputs(tmp_path / "b")
    for name in ("motion.bvh", "calibration.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert np.array_equal(a.time, take.time[100:400])
    # seconds (float or "2.5s"): the first frame at or after that time
    s = take.fps
    c = quiet(bodycal.calibrate, take, start=100 / s, end=f"{400 / s}s")
    d = quiet(bodycal.calibrate, take[100:400])
    assert c.to_dict() == d.to_dict()
    assert c.frames == 300


@pytest.mark.parametrize("kw, name", [
    ({"start": 10_000}, "start="), ({"end": 10_000}, "end="), ({"start": 300, "end": 200}, "start="),
    ({"start": -1}, "start="), ({"end": 0}, "end="), ({"start": "x"}, "start="), ({"start": True}, "start="),
    ({"start": -0.5}, "start="),
])
def test_bad_ranges_name_the_keyword(take, kw, name):
    with pytest.raises(bodycal.InvalidInputError, match=name):
        quiet(bodycal.solve, take, **kw)
    with pytest.raises(bodycal.InvalidInputError, match=name):
        quiet(bodycal.calibrate, take, **kw)


# -- DataFrames and Datasets ---------------------------------------------------------

def test_long_dataframe(motion):
    pd = pytest.importorskip("pandas")
    df = motion.to_dataframe()
    f, j = motion.frames, len(motion.joint_names)
    assert list(df.columns) == ["frame", "time", "joint", "x", "y", "z", "qw", "qx", "qy", "qz", "gap"]
    assert len(df) == f * j
    assert isinstance(df["joint"].dtype, pd.CategoricalDtype)
    assert list(df["joint"].cat.categories) == motion.joint_names
    knee = df[df["joint"] == "l_knee"]
    k = motion.joint_names.index("l_knee")
    assert np.array_equal(knee[["x", "y", "z"]].to_numpy(), motion.joint_positions[:, k])
    assert np.array_equal(knee[["qw", "qx", "qy", "qz"]].to_numpy(), motion.local_rotations[:, k])
    assert np.array_equal(knee["gap"].to_numpy(), motion.gaps[:, k])
    assert np.array_equal(knee["time"].to_numpy(), motion.time)
    # the root's position is the root translation
    root = df[df["joint"] == motion.joint_names[0]]
    assert np.array_equal(root[["x", "y", "z"]].to_numpy(), motion.root_translation)


def test_wide_dataframe(motion):
    pytest.importorskip("pandas")
    df = motion.to_dataframe(layout="wide")
    assert df.shape == (motion.frames, 8 * len(motion.joint_names))
    assert df.index.name == "time" and np.array_equal(df.index.to_numpy(), motion.time)
    assert list(df.columns.names) == ["joint", "field"]
    k = motion.joint_names.index("r_elbow")
    assert np.array_equal(df["r_elbow"][["x", "y", "z"]].to_numpy(), motion.joint_positions[:, k])
    assert np.array_equal(df.xs("qw", axis=1, level="field").to_numpy(), motion.local_rotations[..., 0])
    with pytest.raises(ValueError, match="layout"):
        motion.to_dataframe(layout="tall")


def test_xarray(motion):
    pytest.importorskip("xarray")
    ds = motion.to_xarray()
    jp = ds["joint_positions"]
    assert jp.dims == ("time", "joint", "axis")
    assert list(ds["joint"].values) == motion.joint_names and list(ds["axis"].values) == ["x", "y", "z"]
    assert np.array_equal(ds["time"].values, motion.time)
    assert float(jp.sel(joint="l_knee", axis="y")[3]) == motion.joint_positions[3, motion.joint_names.index("l_knee"), 1]
    assert ds["local_rotations"].dims == ("time", "joint", "component")
    assert ds.attrs["fps"] == motion.fps


def test_missing_pandas_or_xarray_says_what_to_install(motion, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ImportError, match="pip install pandas"):
        motion.to_dataframe()
    with pytest.raises(ImportError, match="pip install xarray"):
        motion.to_xarray()


# -- scipy on the output arrays -------------------------------------------------------

def test_scipy_rotations_read_the_output_arrays(motion):
    from scipy.spatial.transform import Rotation

    lr = motion.local_rotations
    assert lr.flags.writeable and motion.joint_positions.flags.writeable  # copies, as scipy wants them
    r = Rotation.from_quat(lr[..., [1, 2, 3, 0]])
    assert r.as_quat().shape == lr.shape
    # back to (w, x, y, z): the same rotations (up to the sign of q)
    back = r.as_quat()[..., [3, 0, 1, 2]]
    assert np.allclose(np.abs(np.sum(back * lr, axis=-1)), 1.0)
    # apply() on the output arrays: a rotation keeps lengths
    root = Rotation.from_quat(lr[:, 0][:, [1, 2, 3, 0]])
    v = motion.joint_positions[0]
    moved = root[0].apply(motion.joint_positions[0])
    assert moved.shape == v.shape
    assert np.allclose(np.linalg.norm(moved, axis=1), np.linalg.norm(v, axis=1))
    # scipy's scalar-first reading gives the same rotations
    assert np.allclose(Rotation.from_quat(lr, scalar_first=True).as_matrix(), r.as_matrix())


# -- load_subject -------------------------------------------------------------------

def test_load_subject_is_the_calibration(take, motion, tmp_path):
    path = tmp_path / "subject.json"
    motion.calibration.to_json(path)
    subject = bodycal.load_subject(path)
    assert isinstance(subject, bodycal.Calibration)
    assert subject.joint_names == motion.calibration.joint_names
    assert subject.bone_lengths == motion.calibration.bone_lengths
    a = quiet(bodycal.solve, take[100:300], calibration=subject)
    b = quiet(bodycal.solve, take[100:300], subject=path)
    a.write_outputs(tmp_path / "a")
    b.write_outputs(tmp_path / "b")
    assert (tmp_path / "a/motion.bvh").read_bytes() == (tmp_path / "b/motion.bvh").read_bytes()
    live = bodycal.Session(subject, sensors=take.sensors, fps=take.fps)
    pose = live.push(take.positions[0], take.quaternions[0])
    assert pose.joint_positions.shape == (len(subject.joint_names), 3)
    with pytest.raises(FileNotFoundError):
        bodycal.load_subject(tmp_path / "nothing.json")
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(bodycal.BodycalError, match="bad.json"):
        bodycal.load_subject(tmp_path / "bad.json")


# -- reprs ---------------------------------------------------------------------------

def test_reprs_show_frames_rate_duration_and_figures(take, motion):
    r = repr(take)
    assert "600 frames at 120 fps, 5.00 s" in r, r
    assert "17: pelvis" in r and "missing" in r
    m = repr(motion)
    assert "600 frames at 120 fps" in m and "rms gap" in m and "mm" in m and "steps" in m, m
    c = repr(motion.calibration)
    assert "rms gap" in c and "joints" in c and "600 frames" in c, c
    assert "ball" in c
    # the verdict, overall in the repr and per joint in the HTML table
    overall = motion.calibration.verdict["overall"].replace("_", " ")
    assert any(l.startswith("verdict ") and l.split(None, 1)[1] == overall for l in c.splitlines()), c
    assert any(l.startswith("verdict ") for l in m.splitlines()), m


def test_html_tables_list_every_joint(motion):
    for obj in (motion, motion.calibration):
        h = obj._repr_html_()
        assert "<table class='bodycal-joints'>" in h
        for head in ("joint", "kind", "rms gap", "ROM (deg)", "verdict"):
            assert head in h
        for name in motion.calibration.joints:
            assert f"<td>{name}</td>" in h
        grades = {j["grade"].replace("_", " ") for j in obj.verdict["joints"].values()}
        assert any(f"<td>{g}</td>" in h for g in grades), h



def test_take_html(take):
    h = take._repr_html_()
    assert "<table>" in h and "600 frames at 120 fps" in h and "pelvis" in h


# -- progress= ------------------------------------------------------------------------

def test_progress_reports_every_stage_from_begin_to_end(take, tmp_path):
    calls = []
    m = quiet(bodycal.solve, take, progress=lambda d, t, s: calls.append((d, t, s)), threads=2)
    stages = list(dict.fromkeys(s for _, _, s in calls))
    assert stages == ["step 1: joint vectors", "steps 2-3: relaxation and joining"]
    for s in stages:
        mine = [(d, t) for d, t, x in calls if x == s]
        assert mine[0] == (0, take.frames) and mine[-1] == (take.frames, take.frames), mine
        done = [d for d, _ in mine]
        assert done == sorted(done)
    # the same bytes without progress and with another thread count
    m.write_outputs(tmp_path / "p")
    quiet(bodycal.solve, take, threads=1).write_outputs(tmp_path / "n")
    for name in ("motion.bvh", "calibration.json"):
        assert (tmp_path / "p" / name).read_bytes() == (tmp_path / "n" / name).read_bytes()
    calls.clear()
    quiet(bodycal.calibrate, take, progress=lambda *a: calls.append(a))
    assert calls[0] == (0, take.frames, "step 1: joint vectors") and calls[-1][0] == take.frames


def test_progress_true_draws_tqdm_and_says_when_tqdm_is_missing(take, capsys, monkeypatch):
    pytest.importorskip("tqdm")
    quiet(bodycal.calibrate, take, progress=True)
    assert "step 1: joint vectors" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "tqdm", None)
    with pytest.raises(ImportError, match="pip install tqdm"):
        quiet(bodycal.calibrate, take, progress=True)
    quiet(bodycal.calibrate, take[:200], progress=False)


def test_a_failing_progress_callback_stops_the_call(take):
    class Stop(Exception):
        pass

    def stop(done, total, stage):
        raise Stop(stage)

    with pytest.raises(Stop):
        quiet(bodycal.solve, take, progress=stop)
    with pytest.raises(TypeError, match="callable"):
        quiet(bodycal.solve, take, progress="yes")


def test_pose_arrays_are_the_poses_own_and_scipy_takes_them(take, motion):
    from scipy.spatial.transform import Rotation

    live = bodycal.Session(motion.calibration, sensors=take.sensors, fps=take.fps)
    pose = live.push(take.positions[0], take.quaternions[0])
    r = Rotation.from_quat(pose.local_rotations, scalar_first=True)
    assert r.apply(pose.joint_positions).shape == pose.joint_positions.shape
