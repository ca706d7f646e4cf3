"""Reprs and Jupyter HTML of Take, Motion and Calibration (called by
``__repr__`` and ``_repr_html_`` of the native classes).

The joint table has the columns joint, kind, rms gap and ROM; a per-joint
verdict column comes from the object's ``verdict`` (docs/verdict.md).
"""

from __future__ import annotations

import html
import math
from typing import Any

import numpy as np


def _mm(x: float | None) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x * 1e3:.1f}"


def _deg(x: float | None) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x:.0f}"


def _fps(fps: float) -> str:
    return f"{fps:g}"


def _span(frames: int, fps: float, time: np.ndarray) -> str:
    if frames == 0 or not fps > 0:
        return f"{frames} frames"
    duration = frames / fps
    return (f"{frames} frames at {_fps(fps)} fps, {duration:.2f} s "
            f"(time {time[0]:.3f} to {time[-1]:.3f} s)")


def _names(names: list[str], most: int = 8) -> str:
    if len(names) <= most:
        return ", ".join(names)
    head = ", ".join(names[: most - 2])
    return f"{head}, ..., {', '.join(names[-2:])}"


def _lines(kind: str, rows: list[tuple[str, str]]) -> str:
    width = max(len(k) for k, _ in rows)
    return "\n".join([f"<bodycal.{kind}>"] + [f"{k.ljust(width)}  {v}" for k, v in rows])


def _html_head(kind: str, rows: list[tuple[str, str]]) -> str:
    cells = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th>"
                    f"<td style='text-align:left'>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<div><strong>bodycal.{kind}</strong><table>{cells}</table>"


# ------------------------------------------------------------------ Take
def _take_rows(take: Any) -> list[tuple[str, str]]:
    return [
        ("frames", _span(take.frames, take.fps, take.time)),
        ("sensors", f"{len(take.sensors)}: {_names(take.sensors)}"),
        ("missing", f"{take.missing_fraction * 100:.2f} % of samples"),
        ("origin", take.origin),
    ]


def take_repr(take: Any) -> str:
    return _lines("Take", _take_rows(take))


def take_html(take: Any) -> str:
    return _html_head("Take", _take_rows(take)) + "</div>"


# ------------------------------------------------------------------ joints
def _grade(name: str) -> str:
    return name.replace("_", " ")


def _verdicts(obj: Any) -> dict[str, str] | None:
    """The verdict column of the joint table: joint name -> its grade
    (docs/verdict.md), or None for no column."""
    v = getattr(obj, "verdict", None)
    if not v:
        return None
    return {name: _grade(j.get("grade", "")) for name, j in v.get("joints", {}).items()}


def _overall(obj: Any) -> list[tuple[str, str]]:
    """The verdict row: the overall grade (docs/verdict.md)."""
    v = getattr(obj, "verdict", None)
    if not v or "overall" not in v:
        return []
    return [("verdict", _grade(str(v["overall"])))]


def _worst(gaps: dict[str, float | None]) -> str:
    known = {k: v for k, v in gaps.items() if v is not None and math.isfinite(v)}
    if not known:
        return "no fitted joints"
    mean = sum(known.values()) / len(known)
    name = max(known, key=lambda k: known[k])
    return f"mean {_mm(mean)} mm over {len(known)} joints, largest {name} {_mm(known[name])} mm"


def _kinds(cal: Any) -> str:
    counts: dict[str, int] = {}
    for j in cal.joints.values():
        counts[j.kind] = counts.get(j.kind, 0) + 1
    return ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table class='bodycal-joints'><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _joint_rows(cal: Any, gap: dict[str, float | None], gap_title: str,
                verdicts: dict[str, str] | None) -> tuple[list[str], list[list[str]]]:
    header = ["joint", "kind", gap_title, "ROM (deg)"]
    if verdicts is not None:
        header.append("verdict")
    rows = []
    for name, j in cal.joints.items():
        row = [name, j.kind, _mm(gap.get(name)), _deg(j.rom_deg)]
        if verdicts is not None:
            row.append(verdicts.get(name, ""))
        rows.append(row)
    return header, rows


# ------------------------------------------------------------------ Calibration
def _calibration_rows(cal: Any) -> list[tuple[str, str]]:
    gaps = {n: j.rms_gap_ls for n, j in cal.joints.items()}
    t = cal.template
    return [
        ("template", f"{t.name}: {len(cal.joints)} joints, {len(t.sensors)} sensors"),
        ("take", f"{cal.frames} frames at {_fps(cal.fps)} fps"
                 + (f", {cal.frames / cal.fps:.2f} s" if cal.fps > 0 else "")
                 + f"; rest pose from frame {cal.reference_frame}"),
        ("joints", _kinds(cal)),
        ("rms gap", "step 1: " + _worst(gaps)),
        ("size", f"{cal.prior_scale:.3f} x the template's priors"),
        ("warnings", str(len(cal.warnings))),
    ] + _overall(cal)


def calibration_repr(cal: Any) -> str:
    return _lines("Calibration", _calibration_rows(cal))


def calibration_html(cal: Any) -> str:
    gaps = {n: j.rms_gap_ls for n, j in cal.joints.items()}
    header, rows = _joint_rows(cal, gaps, "rms gap (mm)", _verdicts(cal))
    return _html_head("Calibration", _calibration_rows(cal)) + _table(header, rows) + "</div>"


# ------------------------------------------------------------------ Motion
def _motion_gaps(motion: Any) -> dict[str, float | None]:
    return dict(zip(motion.joint_names, motion.rms_gaps))


def _motion_rows(motion: Any) -> list[tuple[str, str]]:
    ends = motion.end_errors.get("relaxed_and_joined", {}).get("mean")
    steps = motion.steps
    rows = [
        ("frames", _span(motion.frames, motion.fps, motion.time)),
        ("joints", f"{len(motion.joint_names)} ({motion.calibration.template.name})"),
        ("rms gap", "relaxed: " + _worst(_motion_gaps(motion))),
    ]
    if ends is not None:
        rows.append(("end error", f"relaxed and joined: mean {_mm(ends)} mm"))
    if len(steps):
        rows.append(("steps", f"mean {float(np.mean(steps)):.1f} per frame, max {int(np.max(steps))}"))
    return rows + _overall(motion)


def motion_repr(motion: Any) -> str:
    return _lines("Motion", _motion_rows(motion))


def motion_html(motion: Any) -> str:
    header, rows = _joint_rows(motion.calibration, _motion_gaps(motion), "rms gap relaxed (mm)",
                               _verdicts(motion))
    return _html_head("Motion", _motion_rows(motion)) + _table(header, rows) + "</div>"
