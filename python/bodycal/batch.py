"""Archives: every take of a manifest calibrated and solved, subject by subject.

A manifest (CSV or TOML, ``docs/formats.md`` "Batch manifest") lists takes,
each with its subject and role: ``rom`` for the one range-of-motion take a
subject is calibrated from, ``take`` for every other take, solved with that
subject. :func:`run` (and ``bodycal batch MANIFEST --out DIR``) calibrates
every subject on its ROM take, then solves every take of that subject with
the subject file, exactly as ``bodycal-rs calibrate`` and ``bodycal-rs solve
--subject`` do one at a time (the same bytes)::

    DIR/SUBJECT/ROMTAKE/subject.json       the subject file
    DIR/SUBJECT/TAKE/motion.bvh ...        the usual outputs of a solve
    DIR/results.parquet, DIR/results.csv   one row per take (docs/formats.md)

The work runs in this process, one take after another, each on all cores
(the default), or on Dask (``dask.distributed``): a LocalCluster on
loopback with one single-threaded worker per core, or an existing cluster
(``scheduler="tcp://HOST:PORT"``). A take of a subject starts as soon as that
subject is calibrated. bodycal's work runs with the GIL released, so a
worker stays responsive while it solves.

Nothing is lost: a take that fails (a bad or missing file, a solver error, a
worker that died) is a row with its error and every other take goes on.
Each take's outputs are written into a temporary directory beside its final
one, with a completion marker (``complete.json``: every file's size and
SHA-256, and what the take was made from) written last, then renamed into
place; ``resume=True`` skips a take whose marker checks out against the
files and the manifest and redoes every other.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import math
import os
import re
import shutil
import sys
import time
import tomllib
import uuid
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TextIO

from bodycal import _core
from bodycal._errors import BodycalError, BodycalWarning, InvalidInputError

__all__ = ["run", "read_manifest", "Entry", "ManifestError", "MissingExtraError", "main", "RESULT_COLUMNS"]

EXTRA = "pip install 'bodycal[batch]'"
MARKER = "complete.json"
MARKER_FORMAT = "bodycal-batch-complete/1"
ROLES = ("rom", "take")
UNITS = ("m", "cm", "mm", "in")
UPS = ("+x", "-x", "+y", "-y", "+z", "-z", "x", "y", "z")
MANIFEST_COLUMNS = (
    "path", "subject", "role", "take", "template", "bone_lengths", "column_map", "units", "up", "fps", "frames",
)
# the fixed columns of results.csv / results.parquet, then per-take columns
# (end_error_mm_LEAF, gap_rms_mm_JOINT, bone_m_SEGMENT) in manifest order
RESULT_COLUMNS = (
    "subject",
    "take",
    "role",
    "path",
    "status",
    "error",
    "frames",
    "duration_s",
    "fps",
    "warnings",
    "end_error_mm",
    "wall_s",
    "resumed",
    "out",
)
_INT_COLUMNS = {"frames", "warnings"}
_STR_COLUMNS = {"subject", "take", "role", "path", "status", "error", "out"}
_BOOL_COLUMNS = {"resumed"}
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class ManifestError(InvalidInputError):
    """A manifest that cannot be run; the message names ``file:line`` (CSV) or ``file: take N`` (TOML)."""


class MissingExtraError(ImportError):
    """Dask or pyarrow is not installed: ``pip install 'bodycal[batch]'``."""


@dataclass(frozen=True)
class Entry:
    """One take of a manifest (paths resolved against the manifest's folder)."""

    subject: str
    take: str
    role: str
    path: str
    where: str
    given_path: str
    template: str | None = None
    #: ``rom`` rows: bone lengths measured on the subject, (segment, metres)
    #: in the manifest's order (``bodycal-rs calibrate --bone-lengths``)
    bone_lengths: tuple[tuple[str, float], ...] | None = None
    column_map: str | None = None
    units: str = "m"
    up: str = "+y"
    fps: float | None = None
    frames: tuple[int, int | None] | None = None


# ---------------------------------------------------------------- manifest


def _frames(value: Any, where: str) -> tuple[int, int | None] | None:
    if value is None or value == "":
        return None
    if isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) for v in value):
        start, stop = int(value[0]), int(value[1])
    else:
        m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d*)\s*", str(value))
        if not m:
            raise ManifestError(f"{where}: frames: expected START:STOP (e.g. 0:3000, or 100: to the end), got {value!r}")
        start, stop_or_none = int(m.group(1)), (int(m.group(2)) if m.group(2) else None)
        if stop_or_none is None:
            return (start, None)
        stop = stop_or_none
    if start < 0 or stop <= start:
        raise ManifestError(f"{where}: frames: {value!r} is an empty range (START must be below STOP)")
    return (start, stop)


def _bone_lengths(value: Any, where: str) -> tuple[tuple[str, float], ...] | None:
    """A ``bone_lengths`` cell: ``SEGMENT=METRES,...`` as ``--bone-lengths``
    takes it (a CSV cell quoted, as ``"l_forearm=0.252,r_forearm=0.25"``), or in
    TOML also a table ``{l_forearm = 0.252}``. Whether a segment exists, and
    its bone runs between two joints, is the calibration's to say: its error
    names the option, as ``bodycal-rs calibrate``'s does."""
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    if isinstance(value, dict):
        pairs = list(value.items())
    elif isinstance(value, str):
        pairs = []
        for item in value.split(","):
            name, eq, metres = item.partition("=")
            if not eq or not name.strip():
                raise ManifestError(
                    f"{where}: bone_lengths: expected SEGMENT=METRES,... (e.g. l_forearm=0.252,r_forearm=0.25), got {item.strip()!r}"
                )
            pairs.append((name.strip(), metres.strip()))
    else:
        raise ManifestError(f"{where}: bone_lengths: expected SEGMENT=METRES,... or a table, got {value!r}")
    out: list[tuple[str, float]] = []
    for name, metres in pairs:
        try:
            length = float(metres) if not isinstance(metres, bool) else math.nan
        except (TypeError, ValueError):
            length = math.nan
        if not (math.isfinite(length) and 0.01 <= length <= 3.0):
            raise ManifestError(f"{where}: bone_lengths: {name}: {metres!r} is not a bone length in metres (0.01 to 3)")
        if any(n == name for n, _ in out):
            raise ManifestError(f"{where}: bone_lengths: {name} is given twice")
        out.append((str(name), length))
    return tuple(out)


def _entry(fields: dict[str, Any], where: str, base: Path) -> Entry:
    unknown = sorted(set(fields) - set(MANIFEST_COLUMNS))
    if unknown:
        raise ManifestError(f"{where}: unknown column {unknown[0]!r}; the columns are {', '.join(MANIFEST_COLUMNS)}")

    def text(name: str) -> str | None:
        v = fields.get(name)
        if v is None:
            return None
        if not isinstance(v, str | int | float):
            raise ManifestError(f"{where}: {name}: expected a string, got {v!r}")
        s = str(v).strip()
        return s or None

    for name in ("path", "subject", "role"):
        if text(name) is None:
            raise ManifestError(f"{where}: {name} is empty (every take needs path, subject and role)")
    path, subject, role = text("path"), text("subject"), text("role")
    assert path is not None and subject is not None and role is not None
    if role not in ROLES:
        raise ManifestError(f"{where}: role must be rom (the calibration take) or take, got {role!r}")
    take = text("take") or Path(path).stem
    for what, name in (("subject", subject), ("take", take)):
        if not _NAME.match(name) or name in ("results.csv", "results.parquet"):
            raise ManifestError(
                f"{where}: {what} {name!r} cannot name a folder: use letters, digits, '.', '_' and '-', starting with a letter or digit"
            )
    units = text("units") or "m"
    if units not in UNITS:
        raise ManifestError(f"{where}: units must be one of {', '.join(UNITS)}, got {units!r}")
    up = text("up") or "+y"
    if up not in UPS:
        raise ManifestError(f"{where}: up must be one of {', '.join(UPS)}, got {up!r}")
    fps_text = text("fps")
    fps = None
    if fps_text is not None:
        try:
            fps = float(fps_text)
        except ValueError:
            fps = math.nan
        if not (fps > 0 and math.isfinite(fps)):
            raise ManifestError(f"{where}: fps must be a positive number, got {fps_text!r}")
    template = text("template")
    if template is not None and role == "take":
        raise ManifestError(
            f"{where}: template on a take row: the subject carries its template (its rom row's); leave it empty"
        )
    if template == "auto":
        raise ManifestError(f"{where}: template auto is not supported in a batch: give the template file")
    bone_lengths = _bone_lengths(fields.get("bone_lengths"), where)
    if bone_lengths is not None and role == "take":
        raise ManifestError(
            f"{where}: bone_lengths on a take row: the subject's bones are measured once (its rom row's); leave it empty"
        )

    def resolve(p: str | None, *, preset: bool = False) -> str | None:
        if p is None:
            return None
        q = Path(p).expanduser()
        if not q.is_absolute():
            q = base / q
        # a column map may be a preset's name (vr-trackers), not a file
        if preset and not q.exists() and "/" not in p and "." not in p:
            return p
        return str(q)

    resolved = resolve(path)
    assert resolved is not None
    return Entry(
        subject=subject,
        take=take,
        role=role,
        path=resolved,
        where=where,
        given_path=path,
        template=resolve(template),
        bone_lengths=bone_lengths,
        column_map=resolve(text("column_map"), preset=True),
        units=units,
        up=up,
        fps=fps,
        frames=_frames(fields.get("frames"), where),
    )


def read_manifest(path: str | os.PathLike[str]) -> list[Entry]:
    """The takes of a manifest (``.csv`` or ``.toml``), checked.

    Raises
    ------
    bodycal.batch.ManifestError
        A manifest that cannot be run: a missing column, an unknown role,
        option or value, a subject without exactly one ``rom`` take, two
        takes of a subject with the same name; the message names the file
        and line (CSV) or entry (TOML).
    bodycal.MissingFileError
        The manifest itself does not exist.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        from bodycal._errors import MissingFileError

        raise MissingFileError(f"{p}: manifest not found") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ManifestError(f"{p}: not UTF-8 text ({exc})") from None
    base = p.resolve().parent
    entries: list[Entry] = []
    if p.suffix.lower() == ".toml":
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ManifestError(f"{p}: {exc}") from None
        extra = sorted(set(doc) - {"take"})
        if extra:
            raise ManifestError(f"{p}: unknown table {extra[0]!r}: a TOML manifest is a list of [[take]] tables")
        rows = doc.get("take", [])
        if not isinstance(rows, list):
            raise ManifestError(f"{p}: take must be an array of tables ([[take]])")
        for i, fields in enumerate(rows, start=1):
            entries.append(_entry(fields, f"{p}: take {i}", base))
    elif p.suffix.lower() == ".csv":
        lines = [ln for ln in io.StringIO(text, newline="")]
        # comment lines (#) and blank lines are skipped; line numbers stay the file's
        numbered = [(i, ln) for i, ln in enumerate(lines, start=1) if ln.strip() and not ln.lstrip().startswith("#")]
        if not numbered:
            raise ManifestError(f"{p}: empty manifest (expected a header: path,subject,role,...)")
        header_line, header = numbered[0]
        names = [h.strip() for h in next(csv.reader([header]))]
        for need in ("path", "subject", "role"):
            if need not in names:
                raise ManifestError(f"{p}:{header_line}: the header lacks the column {need!r} (path,subject,role are required)")
        for name in names:
            if name not in MANIFEST_COLUMNS:
                raise ManifestError(f"{p}:{header_line}: unknown column {name!r}; the columns are {', '.join(MANIFEST_COLUMNS)}")
        if len(set(names)) != len(names):
            raise ManifestError(f"{p}:{header_line}: a column is named twice")
        for line_no, line in numbered[1:]:
            cells = next(csv.reader([line]))
            if len(cells) > len(names):
                raise ManifestError(f"{p}:{line_no}: {len(cells)} cells for {len(names)} columns")
            fields = dict(zip(names, cells))
            entries.append(_entry(fields, f"{p}:{line_no}", base))
    else:
        raise ManifestError(f"{p}: a manifest is a .csv or .toml file")
    if not entries:
        raise ManifestError(f"{p}: the manifest lists no take")
    roms: dict[str, Entry] = {}
    seen: dict[tuple[str, str], Entry] = {}
    for e in entries:
        key = (e.subject, e.take)
        if key in seen:
            raise ManifestError(
                f"{e.where}: subject {e.subject!r} has two takes named {e.take!r} (the other at {seen[key].where}); name them in the take column"
            )
        seen[key] = e
        if e.role == "rom":
            if e.subject in roms:
                raise ManifestError(
                    f"{e.where}: subject {e.subject!r} has a second rom take (the first at {roms[e.subject].where}); a subject is calibrated from one"
                )
            roms[e.subject] = e
    for e in entries:
        if e.subject not in roms:
            raise ManifestError(f"{e.where}: subject {e.subject!r} has no rom take to calibrate from")
    return entries


# ---------------------------------------------------------------- one take


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_id(path: str | None) -> dict[str, Any] | None:
    if path is None:
        return None
    try:
        st = os.stat(path)
    except OSError:
        return None
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def _fingerprint(job: dict[str, Any], subject_sha256: str | None) -> dict[str, Any]:
    """What a take's outputs are made from: its manifest entry, its files, bodycal's version, its subject."""
    e = job["entry"]
    return {
        "bodycal": _core.__version__,
        # (bone_lengths only where given: the markers written before the
        # column stay valid)
        "entry": {k: e[k] for k in ("role", "path", "template", "column_map", "units", "up", "fps", "frames")}
        | ({"bone_lengths": e["bone_lengths"]} if e["bone_lengths"] else {}),
        "input": _file_id(e["path"]),
        "template": _file_id(e["template"]),
        "column_map": _file_id(e["column_map"]),
        "subject_sha256": subject_sha256,
    }


def _json_clean(v: Any) -> Any:
    """JSON-able copy (tuples as lists) for comparing fingerprints with what a marker holds."""
    return json.loads(json.dumps(v))


def _verified(final: Path, fingerprint: dict[str, Any], run: str | None = None) -> dict[str, Any] | None:
    """The marker of a complete take, or None: the marker must parse, match
    ``fingerprint`` (and ``run``, when given) and list exactly the files
    there, each with its size and SHA-256."""
    try:
        marker = json.loads((final / MARKER).read_text("utf-8"))
        if marker.get("format") != MARKER_FORMAT or marker.get("fingerprint") != _json_clean(fingerprint):
            return None
        if run is not None and marker.get("run") != run:
            return None
        files = marker["files"]
        present = sorted(p.name for p in final.iterdir() if p.name != MARKER)
        if present != sorted(files):
            return None
        for name, meta in files.items():
            f = final / name
            if f.stat().st_size != meta["size"] or _sha256(f) != meta["sha256"]:
                return None
        if not isinstance(marker.get("row"), dict):
            return None
        return dict(marker)
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


def _reuse(job: dict[str, Any], final: Path, fingerprint: dict[str, Any]) -> tuple[dict[str, Any] | None, bool]:
    """The marker of a take already complete, and whether an earlier run made
    it: with ``resume``, any run's; without, only this run's (a task that Dask
    ran again after a worker died leaves the outputs it finished as they are)."""
    marker = _verified(final, fingerprint, None if job["resume"] else job["run"])
    if marker is None:
        return None, False
    return marker, marker.get("run") != job["run"]


def _commit(final: Path, write: Callable[[Path], None], marker: dict[str, Any], t0: float) -> dict[str, Any]:
    """Writes a take's outputs into a temporary folder beside ``final``, the
    marker last, then renames it into place (an older ``final`` is moved aside
    and removed after). The row's ``wall_s`` is the time since ``t0`` once the
    files are written. Returns the marker."""
    parent = final.parent
    parent.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex[:12]
    tmp = parent / f".{final.name}.tmp-{tag}"
    tmp.mkdir()
    try:
        write(tmp)
        marker["files"] = {
            p.name: {"size": p.stat().st_size, "sha256": _sha256(p)} for p in sorted(tmp.iterdir()) if p.is_file()
        }
        marker["row"]["wall_s"] = time.perf_counter() - t0
        # (no fsync: the rename is what makes a killed run safe; a power cut is not covered)
        (tmp / MARKER).write_bytes(json.dumps(marker, indent=1, sort_keys=True).encode())
        old = None
        if final.exists():
            old = parent / f".{final.name}.old-{tag}"
            final.rename(old)
        tmp.rename(final)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return marker


def _discard(final: Path) -> None:
    """A take that failed leaves no outputs of an earlier run that would look like this run's."""
    if final.exists():
        shutil.rmtree(final, ignore_errors=True)


def _base_row(e: dict[str, Any]) -> dict[str, Any]:
    return {
        "subject": e["subject"],
        "take": e["take"],
        "role": e["role"],
        "path": e["given_path"],
        "status": "failed",
        "error": None,
        "frames": None,
        "duration_s": None,
        "fps": None,
        "warnings": None,
        "end_error_mm": None,
        "wall_s": None,
        "resumed": False,
        "out": f"{e['subject']}/{e['take']}",
    }


def _error_text(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def _read(e: dict[str, Any]) -> _core.Take:
    take = _core.read_take(
        e["path"], units=e["units"], fps=e["fps"], template=e["template"], column_map=e["column_map"]
    )
    if e["frames"] is not None:
        start, stop = e["frames"]
        if start >= take.frames or (stop is not None and stop > take.frames):
            raise InvalidInputError(
                f"{e['where']}: frames {start}:{'' if stop is None else stop} is outside the take ({take.frames} frames)"
            )
        take = take.slice(start, stop)
    return take


def _set_threads(job: dict[str, Any]) -> None:
    # reading and writing use bodycal's global pool: on a Dask worker, the
    # task's threads unless the worker's environment says otherwise (never
    # in the caller's own process)
    if job["on_dask"] and job["threads"] is not None:
        os.environ.setdefault("RAYON_NUM_THREADS", str(job["threads"]))


def _bodycal_warnings(caught: Iterable[warnings.WarningMessage]) -> int:
    return sum(1 for w in caught if issubclass(w.category, BodycalWarning))


def _calibrate_task(job: dict[str, Any]) -> dict[str, Any]:
    """Calibrates a subject on its rom take; returns its result row and its subject file."""
    t0 = time.perf_counter()
    _set_threads(job)
    e = job["entry"]
    final = Path(job["out"]) / e["subject"] / e["take"]
    fingerprint = _fingerprint(job, None)
    row = _base_row(e)
    marker, earlier = _reuse(job, final, fingerprint)
    if marker is not None:
        return {"row": dict(marker["row"], resumed=earlier), "subject": marker["subject"]}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            take = _read(e)
            measured = dict(e["bone_lengths"]) if e["bone_lengths"] else None
            cal = _core.calibrate(take, e["template"], up=e["up"], threads=job["threads"], bone_lengths=measured)
        bones = {k: float(v) for k, v in cal.bone_lengths.items()}
        row.update(
            status="ok",
            frames=take.frames,
            fps=float(take.fps),
            duration_s=take.frames / take.fps,
            warnings=_bodycal_warnings(caught),
        )
        row.update({f"bone_m_{k}": v for k, v in bones.items()})
        subject = {"file": str(final / "subject.json"), "sha256": None, "bones": bones, "error": None}

        def write(d: Path) -> None:
            cal.to_json(d / "subject.json")
            # the takes' fingerprints name the subject file by its hash
            subject["sha256"] = _sha256(d / "subject.json")

        _commit(final, write, {"format": MARKER_FORMAT, "run": job["run"], "fingerprint": fingerprint, "row": row, "subject": subject}, t0)
        return {"row": row, "subject": subject}
    except Exception as exc:  # noqa: BLE001 - every failure is a row
        _discard(final)
        row["error"] = _error_text(exc)
        row["wall_s"] = time.perf_counter() - t0
        return {"row": row, "subject": {"file": None, "sha256": None, "bones": {}, "error": row["error"]}}


def _solve_task(job: dict[str, Any], calibrated: dict[str, Any]) -> dict[str, Any]:
    """Solves one take with its subject's file; returns its result row."""
    t0 = time.perf_counter()
    _set_threads(job)
    e = job["entry"]
    final = Path(job["out"]) / e["subject"] / e["take"]
    subject = calibrated["subject"]
    row = _base_row(e)
    if subject["error"] is not None:
        _discard(final)
        row["error"] = f"subject {e['subject']} was not calibrated: {subject['error']}"
        row["wall_s"] = time.perf_counter() - t0
        return {"row": row}
    sha = subject["sha256"] or _sha256(Path(subject["file"]))
    fingerprint = _fingerprint(job, sha)
    marker, earlier = _reuse(job, final, fingerprint)
    if marker is not None:
        return {"row": dict(marker["row"], resumed=earlier)}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            take = _read(e)
            motion = _core.solve(take, subject=subject["file"], up=e["up"], threads=job["threads"])
        row.update(
            status="ok",
            frames=motion.frames,
            fps=float(motion.fps),
            duration_s=motion.frames / motion.fps,
            warnings=_bodycal_warnings(caught),
        )
        # the figures of calibration.json (the same numbers as its file)
        figures = motion.to_dict()
        ends = figures["end_errors"].get("relaxed_and_joined", {})
        row["end_error_mm"] = float(ends["mean"]) * 1e3 if "mean" in ends else None
        for leaf, v in ends.items():
            if isinstance(v, dict) and "mean" in v:
                row[f"end_error_mm_{leaf}"] = float(v["mean"]) * 1e3
        for name in motion.joint_names[1:]:  # the root has no gap
            g = figures["joints"].get(name, {}).get("rms_gap_relaxed")
            row[f"gap_rms_mm_{name}"] = float(g) * 1e3 if g is not None else None
        row.update({f"bone_m_{k}": float(v) for k, v in subject["bones"].items()})

        def write(d: Path) -> None:
            motion.write_outputs(d)

        _commit(final, write, {"format": MARKER_FORMAT, "run": job["run"], "fingerprint": fingerprint, "row": row}, t0)
        return {"row": row}
    except Exception as exc:  # noqa: BLE001 - every failure is a row
        _discard(final)
        row["error"] = _error_text(exc)
        row["wall_s"] = time.perf_counter() - t0
        return {"row": row}


# ---------------------------------------------------------------- progress


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


#: The stage a callable ``progress=`` of :func:`run` is told.
PROGRESS_STAGE = "batch: takes"


class _Progress:
    """Takes done / failed / left with an ETA on one terminal line."""

    def __init__(self, total: int, stream: TextIO | None,
                 callback: Callable[[int, int, str], object] | None = None):
        self.total, self.done, self.failed, self.resumed = total, 0, 0, 0
        self.stream = stream
        # progress(done, total, stage) of a callable progress=: the takes finished
        self.callback = callback
        if callback is not None:
            callback(0, total, PROGRESS_STAGE)
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.draw(force=True)

    def add(self, row: dict[str, Any]) -> None:
        if row["status"] == "ok":
            self.done += 1
        else:
            self.failed += 1
        if row["resumed"]:
            self.resumed += 1
        if self.callback is not None:
            self.callback(self.done + self.failed, self.total, PROGRESS_STAGE)
        self.draw(force=self.done + self.failed == self.total)

    def draw(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.2:
            return
        self.last = now
        finished = self.done + self.failed
        left = self.total - finished
        worked = finished - self.resumed
        elapsed = now - self.t0
        eta = _clock(elapsed / worked * left) if worked and left else ("0m00s" if not left else "--")
        width = 24
        filled = int(width * finished / self.total) if self.total else width
        bar = "#" * filled + "." * (width - filled)
        self.stream.write(
            f"\rbatch [{bar}] {finished}/{self.total}: {self.done} done, {self.failed} failed, {left} left, ETA {eta} "
        )
        self.stream.flush()

    def note(self, text: str, stream: TextIO | None) -> None:
        """A line of its own above the bar (the Dask dashboard's address)."""
        if stream is None:
            return
        if self.stream is stream:
            stream.write("\r\033[K")
        stream.write(text + "\n")
        stream.flush()
        self.draw(force=True)

    def close(self) -> None:
        if self.stream is not None:
            self.stream.write("\n")
            self.stream.flush()


# ---------------------------------------------------------------- results


def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    cols = list(RESULT_COLUMNS)
    extra: dict[str, list[str]] = {"end_error_mm_": [], "gap_rms_mm_": [], "bone_m_": []}
    for r in rows:
        for k in r:
            if k in RESULT_COLUMNS:
                continue
            for prefix, names in extra.items():
                if k.startswith(prefix) and k not in names:
                    names.append(k)
    for names in extra.values():
        cols.extend(names)
    return cols


def _csv_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{uuid.uuid4().hex[:12]}")
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _write_results(out: Path, rows: Sequence[dict[str, Any]], pa: Any, pq: Any) -> None:
    cols = _columns(rows)
    buf = io.StringIO(newline="")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_csv_cell(r.get(c)) for c in cols])
    _write_atomic(out / "results.csv", buf.getvalue().encode())

    def kind(c: str) -> Any:
        if c in _STR_COLUMNS:
            return pa.string()
        if c in _INT_COLUMNS:
            return pa.int64()
        if c in _BOOL_COLUMNS:
            return pa.bool_()
        return pa.float64()

    schema = pa.schema([(c, kind(c)) for c in cols])
    table = pa.table({c: [r.get(c) for r in rows] for c in cols}, schema=schema)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    _write_atomic(out / "results.parquet", sink.getvalue().to_pybytes())


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa  # type: ignore[import-untyped,unused-ignore]
        import pyarrow.parquet as pq  # type: ignore[import-untyped,unused-ignore]
    except ImportError as e:
        raise MissingExtraError(f"results.parquet needs pyarrow, which is not installed: {EXTRA} ({e})") from None
    return pa, pq


def _distributed() -> Any:
    try:
        import distributed
    except ImportError as e:
        raise MissingExtraError(f"running on Dask needs dask.distributed, which is not installed: {EXTRA} ({e})") from None
    return distributed


def _cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


def _clean_leftovers(out: Path, entries: Sequence[Entry]) -> None:
    """Removes the temporary folders of an interrupted run (never a take's final folder)."""
    for subject in {e.subject for e in entries}:
        d = out / subject
        if not d.is_dir():
            continue
        for p in d.iterdir():
            if p.name.startswith(".") and re.search(r"\.(tmp|old)-[0-9a-f]{12}$", p.name) and p.is_dir():
                shutil.rmtree(p, ignore_errors=True)


# ---------------------------------------------------------------- run


def run(
    manifest: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    resume: bool = False,
    dask: bool = False,
    workers: int | None = None,
    scheduler: Any = None,
    threads: int | None = None,
    progress: bool | TextIO | Callable[[int, int, str], object] = False,
) -> list[dict[str, Any]]:
    """Calibrates every subject of ``manifest`` and solves its takes into ``out``.

    Parameters
    ----------
    manifest : str or os.PathLike
        The manifest (``.csv`` or ``.toml``, docs/formats.md "Batch manifest").
    out : str or os.PathLike
        Output folder: ``out/SUBJECT/TAKE/`` per take, ``out/results.parquet``
        and ``out/results.csv``.
    resume : bool, default False
        Skip the takes whose outputs are complete (their ``complete.json``
        checked against the files and the manifest); redo the others.
    dask : bool, default False
        Run on Dask: a LocalCluster on loopback (127.0.0.1) with ``workers``
        single-threaded worker processes, unless ``scheduler`` is given.
    workers : int, optional
        Workers of the LocalCluster (default: as many as cores); a number
        above 0 implies ``dask=True``, 0 means in this process.
    scheduler : str or distributed.Client, optional
        An existing cluster: its scheduler's address (``tcp://HOST:PORT``)
        or a connected Client. Implies ``dask=True``. Its workers must see
        the manifest's files and ``out`` at the same paths.
    threads : int, optional
        bodycal's threads per take: default all cores in this process, 1 on
        Dask (one task per core).
    progress : bool or file or callable, default False
        A progress line (takes done, failed, left, ETA) on stderr (True) or
        on the given stream; the Dask dashboard's address is printed there too.
        A callable is called ``progress(done, total, "batch: takes")`` with the
        takes finished (done or failed) of all, from this thread: first with
        ``done == 0``, then after each take (as ``bodycal.solve``'s
        ``progress=``).

    Returns
    -------
    list of dict
        The rows of ``results.csv``, in manifest order.

    Raises
    ------
    bodycal.batch.ManifestError
        A manifest that cannot be run (nothing is run).
    bodycal.batch.MissingExtraError
        pyarrow (always) or dask.distributed (on Dask) is missing.
    """
    entries = read_manifest(manifest)
    pa, pq = _pyarrow()
    if workers is not None and workers < 0:
        raise InvalidInputError(f"workers must be 0 (in this process) or more, got {workers}")
    if threads is not None and threads < 1:
        raise InvalidInputError(f"threads must be at least 1, got {threads}")
    use_dask = dask or scheduler is not None or (workers is not None and workers > 0)
    if use_dask and workers == 0:
        raise InvalidInputError("workers=0 runs in this process: leave dask and scheduler out, or give workers above 0")
    if scheduler is not None and workers is not None:
        raise InvalidInputError("workers starts a LocalCluster: not with scheduler (an existing cluster)")
    distributed = _distributed() if use_dask else None
    out_dir = Path(out).resolve()
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    _clean_leftovers(out_dir, entries)
    stream: TextIO | None
    callback: Callable[[int, int, str], object] | None = None
    if progress is True:
        stream = sys.stderr
    elif progress is False or progress is None:
        stream = None
    elif callable(progress) and not hasattr(progress, "write"):
        stream, callback = None, progress
    else:
        stream = progress
    bar_stream = stream if stream is not None and (stream is not sys.stderr or sys.stderr.isatty()) else None

    def job(e: Entry) -> dict[str, Any]:
        d = asdict(e)
        if e.role == "take":
            # a take is read with its subject's template (a C3D's clusters)
            d["template"] = roms[e.subject].template
        return {
            "entry": d,
            "out": str(out_dir),
            "resume": resume,
            "run": run_id,
            "on_dask": use_dask,
            "threads": threads if threads is not None else (1 if use_dask else None),
        }

    roms = {e.subject: e for e in entries if e.role == "rom"}
    run_id = uuid.uuid4().hex[:12]
    results: dict[tuple[str, str], dict[str, Any]] = {}
    bar = _Progress(len(entries), bar_stream, callback)
    try:
        if distributed is None:
            for subject, rom in roms.items():
                calibrated = _calibrate_task(job(rom))
                results[(subject, rom.take)] = calibrated["row"]
                bar.add(calibrated["row"])
                for e in entries:
                    if e.subject == subject and e.role == "take":
                        row = _solve_task(job(e), calibrated)["row"]
                        results[(subject, e.take)] = row
                        bar.add(row)
        else:
            _run_dask(distributed, entries, roms, job, results, bar, workers, scheduler, stream)
    except InvalidInputError:
        # nothing ran (a cluster that cannot be reached): no folder left behind
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()
        raise
    finally:
        bar.close()
    # a worker that died leaves its temporary folder
    _clean_leftovers(out_dir, entries)
    rows = [results[(e.subject, e.take)] for e in entries]
    _write_results(out_dir, rows, pa, pq)
    return rows


def _run_dask(
    distributed: Any,
    entries: Sequence[Entry],
    roms: dict[str, Entry],
    job: Callable[[Entry], dict[str, Any]],
    results: dict[tuple[str, str], dict[str, Any]],
    bar: _Progress,
    workers: int | None,
    scheduler: Any,
    stream: TextIO | None,
) -> None:
    cluster = None
    own_client = True
    if scheduler is None:
        import logging

        n = workers or _cores()
        cluster = distributed.LocalCluster(
            n_workers=n,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:8787",
            silence_logs=logging.ERROR,
            # reading and writing use bodycal's global pool: one thread per worker
            env={"RAYON_NUM_THREADS": "1"},
        )
        client = distributed.Client(cluster)
    elif isinstance(scheduler, distributed.Client):
        client, own_client = scheduler, False
    else:
        try:
            client = distributed.Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InvalidInputError(f"scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        services = client.scheduler_info().get("services", {})
        if "dashboard" in services:
            import importlib.util

            note = f"Dask dashboard: {client.dashboard_link}"
            if importlib.util.find_spec("bokeh") is None:  # the dashboard's pages need it
                note += f" (its pages need bokeh: {EXTRA})"
        else:
            note = f"Dask scheduler: {client.scheduler.address} (no dashboard)"
        bar.note(note, stream)
        run_id = uuid.uuid4().hex[:8]
        cal_failed: dict[str, bool] = {}
        owner: dict[str, Entry] = {}
        calibrations: dict[str, Any] = {}
        for subject, rom in roms.items():
            f = client.submit(_calibrate_task, job(rom), key=f"bodycal-calibrate-{subject}-{run_id}", priority=10, pure=False)
            calibrations[subject] = f
            owner[f.key] = rom
        futures = list(calibrations.values())
        for e in entries:
            if e.role == "take":
                f = client.submit(
                    _solve_task, job(e), calibrations[e.subject], key=f"bodycal-solve-{e.subject}-{e.take}-{run_id}", pure=False
                )
                owner[f.key] = e
                futures.append(f)
        for f in distributed.as_completed(futures):
            e = owner[f.key]
            try:
                row = f.result()["row"]
            except Exception as exc:  # noqa: BLE001 - a lost worker or task is a row
                row = _base_row(asdict(e))
                if e.role == "take" and (cal_failed.get(e.subject) or calibrations[e.subject].status == "error"):
                    row["error"] = f"subject {e.subject} was not calibrated: {_error_text(exc)}"
                else:
                    row["error"] = _error_text(exc)
                # the task did not report: whatever its folder holds is not this run's
                _discard(Path(job(e)["out"]) / e.subject / e.take)
            if e.role == "rom":
                cal_failed[e.subject] = f.status == "error"
            # released once reported: Dask keeps a calibration for the takes
            # still waiting for it, and runs nothing again for a result it lost
            f.release()
            results[(e.subject, e.take)] = row
            bar.add(row)
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------- command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("manifest", metavar="MANIFEST", help="the takes: a .csv or .toml manifest (docs/formats.md)")
    p.add_argument("--out", metavar="DIR", required=True, help="output folder: DIR/SUBJECT/TAKE/, DIR/results.parquet, DIR/results.csv")
    p.add_argument("--resume", action="store_true", help="skip the takes whose outputs are complete (checked), redo the others")
    p.add_argument(
        "--dask",
        action="store_true",
        help="run on Dask: a LocalCluster on loopback, one single-threaded worker per core (--workers N for another count)",
    )
    p.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="workers of the LocalCluster (implies --dask); 0 = in this process, the default",
    )
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on an existing Dask cluster (implies --dask)")
    p.add_argument(
        "--threads",
        metavar="N",
        type=int,
        help="bodycal's threads per take (default: all cores in this process, 1 on Dask)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress and no summary on stderr")


def run_args(a: argparse.Namespace) -> int:
    rows = run(
        a.manifest,
        a.out,
        resume=a.resume,
        dask=a.dask,
        workers=a.workers,
        scheduler=a.scheduler,
        threads=a.threads,
        progress=not a.quiet,
    )
    failed = [r for r in rows if r["status"] != "ok"]
    if not a.quiet:
        resumed = sum(1 for r in rows if r["resumed"])
        for r in failed:
            print(f"bodycal: failed: {r['subject']}/{r['take']}: {r['error']}", file=sys.stderr)
        print(
            f"{len(rows)} takes: {len(rows) - len(failed)} ok ({resumed} complete before), {len(failed)} failed; "
            f"results in {Path(a.out) / 'results.csv'} and results.parquet",
            file=sys.stderr,
        )
    return 1 if failed else 0


def main(argv: Sequence[str] | None = None) -> int:
    """``bodycal batch MANIFEST --out DIR``: exit 0 all takes written, 1 some
    failed (rows with their errors), 2 a bad manifest or usage, 3 an internal error."""
    parser = argparse.ArgumentParser(
        prog="bodycal",
        description="bodycal's Python command line (the single-take commands are bodycal-rs's).",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser(
        "batch",
        help="calibrate every subject of a manifest on its rom take and solve its other takes",
        description="For every subject of MANIFEST: calibrate on its rom take, then solve each of its takes with "
        "the subject file. Exit codes: 0 every take written, 1 some takes failed (rows with their errors in "
        "results.csv), 2 a bad manifest or usage, 3 an internal error.",
    )
    add_arguments(b)
    a = parser.parse_args(argv)
    try:
        return run_args(a)
    except (InvalidInputError, MissingExtraError, FileNotFoundError) as e:
        print(f"bodycal: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("bodycal: interrupted (bodycal batch --resume goes on)", file=sys.stderr)
        return 130
    except (BodycalError, OSError) as e:
        print(f"bodycal: error: {e}", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
