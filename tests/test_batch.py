"""`bodycal batch`: an archive of simulated takes of three subjects (different
bone lengths) with a corrupted take and a missing file. Every good take gives
the bytes of `bodycal-rs calibrate` + `bodycal-rs solve --subject` run alone;
the bad ones are rows with their errors; Dask and the in-process path give the
same results; --resume after a killed run finishes the rest and redoes nothing
that was complete."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import distributed
import pyarrow.parquet as pq
import pytest

import bodycal
import bodycal.batch

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))
ENTRY = Path(sys.executable).with_name("bodycal")
CLIPS = [ROOT / f"data/cmu/131_0{i}.bvh" for i in (1, 2, 3)]
# three people: metres per BVH unit, so every bone differs
SCALES = {"anna": 0.050, "ben": 0.056444, "cleo": 0.063}
FRAMES = 240


def cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([BIN, *map(str, args)], check=True, capture_output=True, text=True)


def sim(scale: float, seed: int) -> bodycal.Take:
    """One person: the three clips as one take (one sensor mounting), to be cut into takes."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        take, _ = bodycal.simulate(CLIPS, seed=seed, bvh_scale=scale)
    return take


def write_manifest(path: Path, rows: list[dict[str, str]]) -> Path:
    cols = ["path", "subject", "role", "take", "frames"]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({c: r.get(c, "") for c in cols})
    return path


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """The takes, the manifest (good rows first), and what the CLI writes for each good take alone."""
    d = tmp_path_factory.mktemp("archive")
    rows: list[dict[str, str]] = []
    for k, (subject, scale) in enumerate(SCALES.items()):
        person = sim(scale, 10 + k)
        person.slice(0, FRAMES).write(d / f"{subject}_rom.csv")
        rows.append({"path": f"{subject}_rom.csv", "subject": subject, "role": "rom", "take": "rom"})
        # a walk of each later clip (131_01 has 994 frames, 131_02 1247)
        for i, start in enumerate((1100, 2400), start=1):
            person.slice(start, start + FRAMES).write(d / f"{subject}_walk{i}.csv")
            rows.append({"path": f"{subject}_walk{i}.csv", "subject": subject, "role": "take"})
        if subject == "ben":
            # a frame range: frames 40:200 of a longer take
            person.slice(1500, 1500 + FRAMES + 60).write(d / "ben_long.csv")
            rows.append({"path": "ben_long.csv", "subject": "ben", "role": "take", "take": "part", "frames": "40:200"})
    good = list(rows)
    # a corrupted take: a number garbled in the middle of a good file
    lines = (d / "anna_walk1.csv").read_text().splitlines(keepends=True)
    mid = len(lines) // 2
    lines[mid] = lines[mid].replace(",", ",x", 1)
    (d / "anna_broken.csv").write_text("".join(lines))
    rows.append({"path": "anna_broken.csv", "subject": "anna", "role": "take", "take": "broken"})
    rows.append({"path": "cleo_lost.csv", "subject": "cleo", "role": "take", "take": "lost"})
    manifest = write_manifest(d / "manifest.csv", rows)
    good_manifest = write_manifest(d / "good.csv", good)
    # the CLI, one take at a time
    ref = d / "cli"
    for subject in SCALES:
        cli("calibrate", d / f"{subject}_rom.csv", "--out", ref / subject / "rom" / "subject.json", "--quiet")
    for r in good:
        if r["role"] == "take" and "frames" not in r:
            cli("solve", d / r["path"], "--subject", ref / r["subject"] / "rom" / "subject.json",
                "--out", ref / r["subject"] / Path(r["path"]).stem, "--quiet")
    # the frame range as the Python API does it alone: the frames sliced from
    # the take as read (its frame rate from the whole take's time column)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        part = bodycal.read_take(d / "ben_long.csv").slice(40, 200)
        motion = bodycal.solve(part, subject=ref / "ben" / "rom" / "subject.json")
    motion.write_outputs(ref / "ben" / "part")
    return {"dir": d, "manifest": manifest, "good": good_manifest, "ref": ref, "bad_line": mid + 1}


@pytest.fixture(scope="module")
def in_process(archive, tmp_path_factory):
    """The whole manifest through the installed `bodycal batch` command, in this process's way (no Dask)."""
    out = tmp_path_factory.mktemp("batch")
    p = subprocess.run([str(ENTRY), "batch", str(archive["manifest"]), "--out", str(out)],
                       capture_output=True, text=True)
    return {"out": out, "proc": p}


def read_results(out: Path) -> list[dict[str, str]]:
    with open(out / "results.csv", newline="") as f:
        return list(csv.DictReader(f))


def same_outputs(a: Path, b: Path) -> None:
    names = sorted(p.name for p in a.iterdir() if p.name != "complete.json")
    assert names == sorted(p.name for p in b.iterdir() if p.name != "complete.json"), (a, b)
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), a / n


def test_every_good_take_gives_the_cli_bytes_and_the_bad_ones_are_rows(archive, in_process):
    p, out = in_process["proc"], in_process["out"]
    assert p.returncode == 1, p.stderr  # some takes failed
    assert "2 failed" in p.stderr
    rows = {(r["subject"], r["take"]): r for r in read_results(out)}
    assert len(rows) == 12
    broken, lost = rows[("anna", "broken")], rows[("cleo", "lost")]
    assert broken["status"] == "failed" and "InvalidTakeError" in broken["error"]
    assert f"anna_broken.csv:{archive['bad_line']}" in broken["error"]
    assert lost["status"] == "failed" and "MissingFileError" in lost["error"] and "cleo_lost.csv" in lost["error"]
    assert not (out / "anna" / "broken").exists() and not (out / "cleo" / "lost").exists()
    ref = archive["ref"]
    good = [k for k, r in rows.items() if r["status"] == "ok"]
    assert len(good) == 10
    for subject, take in good:
        same_outputs(out / subject / take, ref / subject / take)
    # one row per take with its figures
    for (subject, take), r in rows.items():
        if r["status"] != "ok":
            continue
        assert r["error"] == "" and int(r["frames"]) == (160 if take == "part" else 240)
        assert float(r["duration_s"]) == pytest.approx(int(r["frames"]) / 120, rel=1e-3)
        if r["role"] == "take":
            assert 0 < float(r["gap_rms_mm_l_knee"]) < 50 and 0 < float(r["end_error_mm"]) < 100
            assert 0 <= float(r["end_error_mm_l_hand"]) < 100
            figures = json.loads((out / subject / take / "calibration.json").read_text())
            assert float(r["gap_rms_mm_r_elbow"]) == figures["joints"]["r_elbow"]["rms_gap_relaxed"] * 1e3
            assert float(r["end_error_mm"]) == figures["end_errors"]["relaxed_and_joined"]["mean"] * 1e3
    # three subjects, three sizes: every take carries its subject's bones
    thigh = {s: float(rows[(s, "rom")]["bone_m_l_thigh"]) for s in SCALES}
    assert thigh["anna"] < thigh["ben"] < thigh["cleo"]
    assert thigh["cleo"] / thigh["anna"] == pytest.approx(SCALES["cleo"] / SCALES["anna"], rel=0.05)
    for (subject, _), r in rows.items():
        if r["status"] == "ok":
            assert float(r["bone_m_l_thigh"]) == thigh[subject]
    # the parquet holds the same rows, typed
    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [(r["subject"], r["take"]) for r in table] == list(rows)
    for t, c in zip(table, rows.values()):
        assert t["status"] == c["status"] and t["frames"] == (int(c["frames"]) if c["frames"] else None)
        assert t["bone_m_l_thigh"] == (float(c["bone_m_l_thigh"]) if c["bone_m_l_thigh"] else None)


def test_exit_codes_all_good_and_bad_manifests(archive, tmp_path):
    d = archive["dir"]
    one = tmp_path / "one.toml"  # the TOML form, paths relative to the manifest
    os.symlink(d, tmp_path / "takes")
    one.write_text('[[take]]\npath = "takes/anna_rom.csv"\nsubject = "anna"\nrole = "rom"\n\n'
                   '[[take]]\npath = "takes/anna_walk1.csv"\nsubject = "anna"\nrole = "take"\n')
    p = subprocess.run([str(ENTRY), "batch", str(one), "--out", str(tmp_path / "o"), "--quiet"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    same_outputs(tmp_path / "o" / "anna" / "anna_walk1", archive["ref"] / "anna" / "anna_walk1")
    bad = tmp_path / "bad.csv"
    bad.write_text("path,subject,role\nx.csv,anna,rom\ny.csv,anna,calibration\n")
    p = subprocess.run([str(ENTRY), "batch", str(bad), "--out", str(tmp_path / "b")], capture_output=True, text=True)
    assert p.returncode == 2 and f"{bad}:3: role must be rom" in p.stderr, p.stderr
    assert not (tmp_path / "b").exists()  # nothing run
    # the optional extra missing: a clear error naming it, nothing run
    for module, flags in (("pyarrow", []), ("distributed", ["--dask"])):
        code = (f"import sys; sys.modules[{module!r}] = None; from bodycal.batch import main; "
                f"sys.exit(main(['batch', {str(one)!r}, '--out', {str(tmp_path / 'x')!r}, *{flags!r}]))")
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert p.returncode == 2 and "pip install 'bodycal[batch]'" in p.stderr and module in p.stderr, p.stderr
        assert not (tmp_path / "x").exists()
    norom = tmp_path / "norom.toml"
    norom.write_text('[[take]]\npath = "x.csv"\nsubject = "ben"\nrole = "take"\n')
    with pytest.raises(bodycal.batch.ManifestError, match="take 1: subject 'ben' has no rom take"):
        bodycal.batch.run(norom, tmp_path / "c")


def test_dask_local_cluster_gives_the_in_process_results(archive, in_process, tmp_path):
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        rows = bodycal.batch.run(archive["manifest"], tmp_path, scheduler=cluster.scheduler_address)
    ref_rows = read_results(in_process["out"])
    dask_rows = read_results(tmp_path)
    assert len(rows) == len(dask_rows) == 12
    assert list(dask_rows[0]) == list(ref_rows[0])
    for a, b in zip(dask_rows, ref_rows):
        a.pop("wall_s"), b.pop("wall_s")
        assert a == b
    for r in dask_rows:
        if r["status"] == "ok":
            same_outputs(tmp_path / r["out"], in_process["out"] / r["out"])
            assert (tmp_path / r["out"] / "complete.json").read_bytes() != b""


def test_resume_after_a_killed_run_redoes_only_what_was_not_complete(archive, tmp_path):
    out = tmp_path / "out"
    cmd = [str(ENTRY), "batch", str(archive["good"]), "--out", str(out), "--threads", "1", "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    total = 10
    t0 = time.monotonic()
    while time.monotonic() - t0 < 60:
        done = list(out.glob("*/*/complete.json"))
        if len(done) >= 4 or proc.poll() is not None:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(out.glob("*/*/complete.json"))
    assert 4 <= len(done) < total, "the run was not killed half way"
    before = {m.parent: {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in m.parent.iterdir()} for m in done}
    # one complete take spoiled after the kill: its marker no longer checks out, so it is redone
    spoiled = done[-1].parent
    victim = next(p for p in spoiled.iterdir() if p.name != "complete.json")
    with open(victim, "ab") as f:
        f.write(b"\n")
    p = subprocess.run([*cmd, "--resume"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    rows = read_results(out)
    assert len(rows) == total and all(r["status"] == "ok" for r in rows)
    for r in rows:
        d = out / r["out"]
        kept = d in before and d != spoiled
        assert r["resumed"] == ("true" if kept else "false"), r["out"]
        if kept:  # not rewritten: the same files, the same inodes
            assert {q.name: (q.stat().st_ino, q.stat().st_mtime_ns) for q in d.iterdir()} == before[d]
        ref = archive["ref"] / r["out"]
        if r["role"] == "rom":
            assert (d / "subject.json").read_bytes() == (ref / "subject.json").read_bytes()
        else:
            same_outputs(d, ref)
    assert not [q for q in out.glob("*/.*") if q.is_dir()]  # no temporary folder left


@pytest.mark.parametrize("body, message", [
    ("path,subject,role\na.csv,s,rom\nb.csv,s,rom\n", ":3: subject 's' has a second rom take (the first at"),
    ("path,subject,role\na.csv,s,rom\na.csv,s,take\n", ":3: subject 's' has two takes named 'a'"),
    ("path,subject,role,colour\na.csv,s,rom,red\n", ":1: unknown column 'colour'"),
    ("path,subject\na.csv,s\n", ":1: the header lacks the column 'role'"),
    ("path,subject,role,frames\na.csv,s,rom,\n# a comment\n\nb.csv,s,take,300:100\n", ":5: frames: '300:100' is an empty range"),
    ("path,subject,role,frames\na.csv,s,rom,1-2\n", ":2: frames: expected START:STOP"),
    ("path,subject,role,template\na.csv,s,rom,t.toml\nb.csv,s,take,t.toml\n", ":3: template on a take row"),
    ("path,subject,role\na.csv,../s,rom\n", ":2: subject '../s' cannot name a folder"),
    ("path,subject,role,units\na.csv,s,rom,feet\n", ":2: units must be one of m, cm, mm, in"),
    ("path,subject,role,fps\na.csv,s,rom,-5\n", ":2: fps must be a positive number"),
    ("path,subject,role\n,s,rom\n", ":2: path is empty"),
    ('path,subject,role,bone_lengths\na.csv,s,rom,"l_forearm 0.25"\n', ":2: bone_lengths: expected SEGMENT=METRES"),
    ("path,subject,role,bone_lengths\na.csv,s,rom,l_forearm=25\n", ":2: bone_lengths: l_forearm: '25' is not a bone length"),
    ('path,subject,role,bone_lengths\na.csv,s,rom,"l_forearm=0.25,l_forearm=0.26"\n', ":2: bone_lengths: l_forearm is given twice"),
    ("path,subject,role,bone_lengths\na.csv,s,rom,\nb.csv,s,take,l_forearm=0.25\n", ":3: bone_lengths on a take row"),
])
def test_bad_manifests_are_refused_naming_the_line(tmp_path, body, message):
    m = tmp_path / "m.csv"
    m.write_text(body)
    with pytest.raises(bodycal.batch.ManifestError) as e:
        bodycal.batch.read_manifest(m)
    assert str(e.value).startswith(str(m)) and message in str(e.value), str(e.value)


def test_manifest_options_and_paths(tmp_path):
    (tmp_path / "sub").mkdir()
    m = tmp_path / "sub" / "m.toml"
    m.write_text('[[take]]\npath = "rom.c3d"\nsubject = "s"\nrole = "rom"\ntemplate = "arm.toml"\nup = "+z"\n'
                 'units = "mm"\n\n[[take]]\npath = "/data/t.csv"\nsubject = "s"\nrole = "take"\n'
                 'column_map = "vr-trackers"\nfps = 90\nframes = [10, 20]\ntake = "first"\n')
    rom, take = bodycal.batch.read_manifest(m)
    assert (rom.path, rom.template, rom.up, rom.units, rom.take) == (
        str(tmp_path / "sub/rom.c3d"), str(tmp_path / "sub/arm.toml"), "+z", "mm", "rom")
    assert (take.path, take.column_map, take.fps, take.frames, take.take) == (
        "/data/t.csv", "vr-trackers", 90.0, (10, 20), "first")


def test_an_unreachable_scheduler_is_refused_leaving_no_folder(archive, tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "never"
    with pytest.raises(bodycal.InvalidInputError, match=f"scheduler tcp://127.0.0.1:{port}: cannot connect"):
        bodycal.batch.run(archive["manifest"], out, scheduler=f"tcp://127.0.0.1:{port}")
    assert not out.exists()


def test_a_callable_progress_counts_the_finished_takes(archive, tmp_path):
    calls: list[tuple[int, int, str]] = []
    rows = bodycal.batch.run(archive["good"], tmp_path, threads=1, progress=lambda *a: calls.append(a))
    n = len(rows)
    assert n == len(bodycal.batch.read_manifest(archive["good"])) and all(r["status"] == "ok" for r in rows)
    assert calls == [(k, n, "batch: takes") for k in range(n + 1)]


def still_wrists_bvh(path: Path) -> Path:
    """The CMU 131_01 walk with both wrists held still (their channels zero): no take measures the forearms."""
    lines = (ROOT / "data/cmu/131_01.bvh").read_text().split("\n")
    index, channels, joint = 0, {}, None
    for ln in lines:
        s = ln.strip()
        if s.startswith(("ROOT", "JOINT")):
            joint = s.split()[1]
        if s.startswith("CHANNELS"):
            channels[joint] = (index, int(s.split()[1]))
            index += channels[joint][1]
        if s == "MOTION":
            break
    start = lines.index("MOTION") + 3
    for i in range(start, len(lines)):
        v = lines[i].split()
        if not v:
            continue
        for j in ("LeftWrist", "RightWrist"):
            a, n = channels[j]
            v[a:a + n] = ["0"] * n
        lines[i] = " ".join(v)
    path.write_text("\n".join(lines))
    return path


def test_measured_bone_lengths_on_a_rom_row_calibrate_as_the_cli_does(tmp_path):
    """A rom row's bone_lengths: the subject is `bodycal-rs calibrate --bone-lengths`'s, byte for
    byte; its wrists held still go to the measured forearm; a changed measurement redoes the rom
    take and its takes on --resume; a segment the template lacks is a failed row naming the option."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        take, truth = bodycal.simulate(still_wrists_bvh(tmp_path / "still.bvh"), seed=4)
    take.slice(0, 500).write(tmp_path / "rom.csv")
    take.slice(500, 800).write(tmp_path / "walk.csv")
    forearm = truth.bone_lengths["l_forearm"] + 0.010
    measured = f"l_forearm={forearm:.6f}"

    def manifest(cell: str) -> Path:
        m = tmp_path / "m.csv"
        m.write_text(f'path,subject,role,bone_lengths\nrom.csv,s,rom,"{cell}"\nwalk.csv,s,take,\n')
        return m

    out = tmp_path / "out"
    rows = bodycal.batch.run(manifest(measured), out, threads=1)
    assert [r["status"] for r in rows] == ["ok", "ok"], rows
    cli("calibrate", tmp_path / "rom.csv", "--bone-lengths", measured, "--out", tmp_path / "cli.json", "--quiet")
    assert (out / "s/rom/subject.json").read_bytes() == (tmp_path / "cli.json").read_bytes()
    assert abs(rows[0]["bone_m_l_forearm"] - round(forearm, 6)) < 0.5e-3, rows[0]
    cal = bodycal.load_subject(out / "s/rom/subject.json")
    assert cal.joints["l_wrist"].rule == "fixed_measured"
    # without the measurement: the prior on the line to the hand's sensor, another length
    plain = bodycal.batch.run(manifest(""), tmp_path / "plain", threads=1)
    assert abs(plain[0]["bone_m_l_forearm"] - rows[0]["bone_m_l_forearm"]) > 5e-3, (plain[0], rows[0])
    # the same manifest resumes everything; another measurement redoes both takes
    again = bodycal.batch.run(manifest(measured), out, threads=1, resume=True)
    assert [r["resumed"] for r in again] == [True, True]
    other = bodycal.batch.run(manifest(f"l_forearm={forearm + 0.01:.6f}"), out, threads=1, resume=True)
    assert [r["resumed"] for r in other] == [False, False]
    assert other[0]["bone_m_l_forearm"] - rows[0]["bone_m_l_forearm"] > 9e-3
    # a segment the template lacks: the rom row fails with the calibration's words, its take too
    bad = bodycal.batch.run(manifest("l_forarm=0.25"), tmp_path / "bad", threads=1)
    assert [r["status"] for r in bad] == ["failed", "failed"]
    assert "bone_lengths" in bad[0]["error"] and "did you mean l_forearm" in bad[0]["error"], bad[0]["error"]
    assert "subject s was not calibrated" in bad[1]["error"], bad[1]["error"]


def test_bone_lengths_in_a_toml_manifest_as_a_table_or_the_flag_s_text(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('[[take]]\npath = "a.csv"\nsubject = "s"\nrole = "rom"\nbone_lengths = {l_forearm = 0.25, r_forearm = 0.26}\n'
                 '[[take]]\npath = "b.csv"\nsubject = "t"\nrole = "rom"\nbone_lengths = "r_calf=0.4"\n')
    a, b = bodycal.batch.read_manifest(m)
    assert a.bone_lengths == (("l_forearm", 0.25), ("r_forearm", 0.26)) and b.bone_lengths == (("r_calf", 0.4),)
