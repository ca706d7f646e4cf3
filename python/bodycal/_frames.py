"""Motion as a pandas DataFrame or an xarray Dataset (``Motion.to_dataframe``,
``Motion.to_xarray``); pandas and xarray are imported only here, when
asked for."""

from __future__ import annotations

from typing import Any

import numpy as np

FIELDS = ("x", "y", "z", "qw", "qx", "qy", "qz", "gap")


def _need(module: str, what: str) -> Any:
    try:
        return __import__(module)
    except ImportError as e:
        raise ImportError(f"{what} needs {module}, which is not installed: pip install {module}") from e


def _fields(motion: Any) -> np.ndarray:
    """(F, J, 8): x, y, z, qw, qx, qy, qz, gap."""
    return np.concatenate(
        [motion.joint_positions, motion.local_rotations, motion.gaps[..., None]], axis=-1)


def motion_dataframe(motion: Any, layout: str = "long") -> Any:
    if layout not in ("long", "wide"):
        raise ValueError(f"layout={layout!r}: expected 'long' or 'wide'")
    pd = _need("pandas", "Motion.to_dataframe")
    data = _fields(motion)
    frames, joints = data.shape[0], data.shape[1]
    names = list(motion.joint_names)
    time = np.asarray(motion.time)
    if layout == "long":
        out = {
            "frame": np.repeat(np.arange(frames, dtype=np.int64), joints),
            "time": np.repeat(time, joints),
            "joint": pd.Categorical.from_codes(np.tile(np.arange(joints), frames), categories=names),
        }
        flat = data.reshape(frames * joints, len(FIELDS))
        for k, f in enumerate(FIELDS):
            out[f] = flat[:, k].copy()
        return pd.DataFrame(out)
    columns = pd.MultiIndex.from_product([names, FIELDS], names=["joint", "field"])
    return pd.DataFrame(data.reshape(frames, joints * len(FIELDS)).copy(), columns=columns,
                        index=pd.Index(time, name="time"))


def motion_xarray(motion: Any) -> Any:
    xr = _need("xarray", "Motion.to_xarray")
    names = list(motion.joint_names)
    coords = {
        "time": ("time", np.asarray(motion.time).copy(), {"units": "s"}),
        "frame": ("time", np.arange(motion.frames, dtype=np.int64)),
        "joint": names,
        "axis": ["x", "y", "z"],
        "component": ["w", "x", "y", "z"],
    }
    return xr.Dataset(
        {
            "joint_positions": (("time", "joint", "axis"), np.array(motion.joint_positions), {"units": "m"}),
            "local_rotations": (("time", "joint", "component"), np.array(motion.local_rotations),
                                {"description": "BVH local rotation, unit quaternion (w, x, y, z)"}),
            "root_translation": (("time", "axis"), np.array(motion.root_translation), {"units": "m"}),
            "gaps": (("time", "joint"), np.array(motion.gaps), {"units": "m"}),
        },
        coords=coords,
        attrs={"fps": motion.fps, "units": "m"},
    )
