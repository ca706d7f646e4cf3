"""Shared by the pipeline-format tests (TRC, C3D, OpenSim, USD, Blender): a
solved take with every optional format, and an independent numpy forward
kinematics of the BVH it wrote (checked against bvhio)."""

from __future__ import annotations

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
CLIP = ROOT / "data/cmu/131_01.bvh"
C3D = ROOT / "data/c3d/kineticstoolkit/kinematics_racing_full.c3d"
RACING = ROOT / "data/templates/racing_arm.toml"
FORMATS = "trc,c3d,osim,usd"


def cli(*args) -> subprocess.CompletedProcess:
    return subprocess.run([BIN, *map(str, args)], check=True, capture_output=True, text=True)


def turn_take_to_z_up(src: Path, dst: Path) -> None:
    """A take.csv turned by +90 degrees about X: its +y (up) becomes +z."""
    lines = src.read_text().splitlines()
    out = [lines[0]]
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    for line in lines[1:]:
        f = line.split(",")
        if f[3] == "":
            out.append(line)
            continue
        x, y, z = map(float, f[3:6])
        w, qx, qy, qz = map(float, f[6:10])
        # (c, s, 0, 0) * (w, qx, qy, qz)
        q = (c * w - s * qx, c * qx + s * w, c * qy - s * qz, c * qz + s * qy)
        f[3:10] = [f"{v:.9f}" for v in (x, -z, y, *q)]
        out.append(",".join(f))
    dst.write_text("\n".join(out) + "\n")


def solve_demo_clip(tmp: Path, up: str = "+y") -> Path:
    """131_01 simulated (seed 3), solved with every optional format and the
    sensors' origins as markers; with up="+z" the take is turned Z-up first."""
    cli("simulate", CLIP, "--out", tmp / "take.csv", "--truth", tmp / "truth.json", "--seed", "3", "--quiet")
    take = tmp / "take.csv"
    if up == "+z":
        turn_take_to_z_up(take, tmp / "take_z.csv")
        take = tmp / "take_z.csv"
    out = tmp / "out"
    cli("solve", take, "--out", out, "--up", up, "--export", FORMATS, "--markers-sensors", "--quiet")
    return out


# the rotation taking the input's up axis to +Y (bodycal's `up_rotation`)
UP_TO_Y = {"+y": np.eye(3), "+z": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])}


def rot(axis: str, deg: np.ndarray) -> np.ndarray:
    """Rotation matrices about one axis, (n, 3, 3)."""
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros(a.shape + (3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    m[..., k, k] = 1
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = -s
    m[..., j, i] = s
    return m


@dataclass
class Bvh:
    names: list
    parents: list
    offsets: np.ndarray  # (joints, 3)
    ends: dict  # joint index -> End Site offset
    root_pos: np.ndarray  # (frames, 3)
    local: np.ndarray  # (frames, joints, 3, 3)
    fps: float

    @staticmethod
    def read(path: Path) -> "Bvh":
        tokens = path.read_text().split()
        names, parents, offsets, ends, order = [], [], [], {}, []
        stack, i, last = [], 1, None  # after HIERARCHY
        while tokens[i] != "MOTION":
            t = tokens[i]
            if t in ("ROOT", "JOINT"):
                names.append(tokens[i + 1])
                parents.append(stack[-1] if stack else None)
                last = len(names) - 1
                i += 2
            elif t == "End":
                ends[stack[-1]] = np.array([float(v) for v in tokens[i + 4:i + 7]])
                i += 8
            elif t == "{":
                stack.append(last)
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                offsets.append([float(v) for v in tokens[i + 1:i + 4]])
                i += 4
            elif t == "CHANNELS":
                n = int(tokens[i + 1])
                order.append(tokens[i + 2:i + 2 + n])
                i += 2 + n
            else:
                raise ValueError(t)
        frames = int(tokens[i + 2])
        fps = 1.0 / float(tokens[i + 5])
        data = np.array(tokens[i + 6:], dtype=float).reshape(frames, -1)
        nj = len(names)
        local = np.zeros((frames, nj, 3, 3))
        col = 0
        root_pos = data[:, 0:3]
        for j, ch in enumerate(order):
            if len(ch) == 6:
                col += 3
                ch = ch[3:]
            m = np.broadcast_to(np.eye(3), (frames, 3, 3))
            for k, c in enumerate(ch):
                m = m @ rot(c[0], data[:, col + k])
            local[:, j] = m
            col += 3
        return Bvh(names, parents, np.array(offsets), ends, root_pos, local, fps)

    def fk(self, f: int, local: np.ndarray | None = None):
        """World rotation and position of every joint at frame `f`, and of
        every End Site (joint index -> position)."""
        local = self.local[f] if local is None else local
        g = np.zeros((len(self.names), 3, 3))
        p = np.zeros((len(self.names), 3))
        for j, par in enumerate(self.parents):
            if par is None:
                g[j], p[j] = local[j], self.root_pos[f]
            else:
                g[j] = g[par] @ local[j]
                p[j] = p[par] + g[par] @ self.offsets[j]
        ends = {j: p[j] + g[j] @ e for j, e in self.ends.items()}
        return g, p, ends
