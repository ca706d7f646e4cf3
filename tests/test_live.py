"""Live: `bodycal.Session` and `bodycal-rs stream` (path from $BODYCAL_RS)
against the whole-take solve of the same subject; a real VMC client and
server (python-osc) on loopback; Ctrl-C during a recorded stream."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from pythonosc import osc_bundle_builder, osc_message_builder
from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import ThreadingOSCUDPServer

import bodycal

ROOT = Path(__file__).parents[1]
BIN = os.environ.get("BODYCAL_RS", str(ROOT / "target/release/bodycal-rs"))

# Unity humanoid bone -> H-Anim segment (docs/formats.md "Live: VMC")
BONES = {
    "Hips": "pelvis", "Spine": "l5", "Chest": "l1", "UpperChest": "chest", "Neck": "c7", "Head": "skull",
    "LeftShoulder": "l_clavicle", "LeftUpperArm": "l_upperarm", "LeftLowerArm": "l_forearm", "LeftHand": "l_hand",
    "RightShoulder": "r_clavicle", "RightUpperArm": "r_upperarm", "RightLowerArm": "r_forearm",
    "RightHand": "r_hand", "LeftUpperLeg": "l_thigh", "LeftLowerLeg": "l_calf", "LeftFoot": "l_foot",
    "RightUpperLeg": "r_thigh", "RightLowerLeg": "r_calf", "RightFoot": "r_foot",
}


def cli(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([BIN, *map(str, args)], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A subject calibrated on one clip, another clip of the same mounting,
    and the whole-take solve of that clip with the subject."""
    d = tmp_path_factory.mktemp("live")
    for clip, name in [("131_01", "rom"), ("131_02", "take")]:
        cli("simulate", ROOT / f"data/cmu/{clip}.bvh", "--out", d / f"{name}.csv", "--truth", d / f"{name}.json",
            "--seed", "7", "--quiet")
    cli("calibrate", d / "rom.csv", "--out", d / "subject.json", "--quiet")
    cli("solve", d / "take.csv", "--subject", d / "subject.json", "--out", d / "out", "--quiet")
    take = bodycal.read_take(d / "take.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        motion = bodycal.solve(take, subject=d / "subject.json")
    return d, take, motion


def motion_lines(path: Path) -> list[str]:
    lines = path.read_text().splitlines()
    return lines[lines.index("MOTION") + 3:]


def qmul(a, b):
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def qconj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def angle_deg(a, b):
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(a * b, axis=-1)), 0.0, 1.0)))


def test_session_gives_the_take_solve(live):
    d, take, motion = live
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        session = bodycal.Session(d / "subject.json", sensors=take.sensors, fps=take.fps)
    assert session.joint_names == motion.joint_names
    first = session.push(take.positions[0], take.quaternions[0])
    rest = session.push_many(take.positions[1:], take.quaternions[1:])
    poses = [first, *rest]
    assert session.frames == take.frames and all(p.solved and not p.filled for p in poses)
    pos = np.stack([p.joint_positions for p in poses])
    rot = np.stack([p.local_rotations for p in poses])
    # (the take's quaternions come from its rotation matrices, not the file's
    # digits: the rotations pushed differ from the take's in the last bits)
    np.testing.assert_allclose(pos, motion.joint_positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rot, motion.local_rotations, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.stack([p.root_translation for p in poses]), motion.root_translation, atol=1e-9)
    assert [p.time for p in poses[:3]] == [0.0, 1 / take.fps, 2 / take.fps]


def test_rehearsals_between_pushes_change_no_pose(live):
    d, take, motion = live
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        session = bodycal.Session(d / "subject.json", sensors=take.sensors, fps=take.fps)
    session.rehearse()  # nothing pushed yet: nothing to rehearse
    poses = []
    for f in range(take.frames):
        poses.append(session.push(take.positions[f], take.quaternions[f]))
        session.rehearse()
    assert session.frames == take.frames
    np.testing.assert_allclose(np.stack([p.joint_positions for p in poses]), motion.joint_positions, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.stack([p.local_rotations for p in poses]), motion.local_rotations, rtol=0, atol=1e-9)


def test_stdin_stream_gives_the_batch_bvh_and_the_session_numbers(live, tmp_path):
    d, take, motion = live
    csv = (d / "take.csv").read_bytes()
    run = subprocess.run([BIN, "stream", "--subject", d / "subject.json", "--bvh-header", tmp_path / "h.bvh"],
                         input=csv, capture_output=True, check=True)
    assert run.stdout.decode().splitlines() == motion_lines(d / "out/motion.bvh")
    head = (tmp_path / "h.bvh").read_text()
    assert head.startswith("HIERARCHY") and "Frames: 0" in head
    jsonl = subprocess.run([BIN, "stream", "--subject", d / "subject.json", "--format", "jsonl", "--quiet"],
                           input=csv, capture_output=True, check=True).stdout.decode().splitlines()
    poses = [json.loads(line) for line in jsonl]
    assert len(poses) == take.frames and poses[0]["joints"] == motion.joint_names
    # the same numbers as Python's, to the last bit (JSON keeps a float exactly)
    np.testing.assert_array_equal(np.array([p["local_rotations"] for p in poses]), motion.local_rotations)
    np.testing.assert_array_equal(np.array([p["joint_positions"] for p in poses]), motion.joint_positions)


def test_a_stream_pinned_to_a_cpu_or_polling_writes_the_same_lines_and_another_cpu_is_refused(live, tmp_path):
    d, take, motion = live
    csv = (d / "take.csv").read_bytes()
    cpu = max(os.sched_getaffinity(0))
    for extra in [["--cpu", str(cpu)], ["--busy-poll"], ["--busy-poll", "--cpu", str(cpu)], ["--no-rehearse"]]:
        run = subprocess.run([BIN, "stream", "--subject", d / "subject.json", *extra, "--quiet"],
                             input=csv, capture_output=True, check=True)
        assert run.stdout.decode().splitlines() == motion_lines(d / "out/motion.bvh"), extra
    # a CPU the process may not use: refused before anything is written
    bad = cpu + 1000
    run = subprocess.run([BIN, "stream", "--subject", d / "subject.json", "--cpu", str(bad), "--bvh-header",
                          tmp_path / "h.bvh"], input=csv, capture_output=True)
    assert run.returncode == 2 and run.stdout == b""
    assert f"--cpu {bad}: not a CPU this process may use" in run.stderr.decode()
    assert not (tmp_path / "h.bvh").exists()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_bound(port: int, proc: subprocess.Popen, timeout: float = 20.0) -> None:
    """Until `proc` has bound the UDP port (our own bind then fails)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.02)
    raise AssertionError("bodycal-rs stream did not bind its port")


def tracker_bundle(take, f: int, serials: bool = False) -> bytes:
    """Frame f as a VMC sender sends it: /VMC/Ext/Tra/Pos per sensor in
    Unity's axes (z mirrored), and /VMC/Ext/T; `serials`: named LHR-0000..."""
    b = osc_bundle_builder.OscBundleBuilder(osc_bundle_builder.IMMEDIATELY)
    for i, label in enumerate(take.sensors):
        (x, y, z), (w, qx, qy, qz) = take.positions[f, i], take.quaternions[f, i]
        m = osc_message_builder.OscMessageBuilder(address="/VMC/Ext/Tra/Pos")
        m.add_arg(f"LHR-{i:04X}" if serials else label)
        for v in (x, y, -z, -qx, -qy, qz, w):
            m.add_arg(float(v), "f")
        b.add_content(m.build())
    if serials:
        # a controller the subject has no sensor for
        m = osc_message_builder.OscMessageBuilder(address="/VMC/Ext/Con/Pos")
        m.add_arg("LHR-FFFF")
        for v in (0.1, 1.0, 0.2, 0.0, 0.0, 0.0, 1.0):
            m.add_arg(v, "f")
        b.add_content(m.build())
    t = osc_message_builder.OscMessageBuilder(address="/VMC/Ext/T")
    t.add_arg(float(f / take.fps), "f")
    b.add_content(t.build())
    return b.build().dgram


class BoneServer:
    """A python-osc server collecting the bone bundles: each frame's bones
    complete at its /VMC/Ext/T."""

    def __init__(self):
        self.frames: list[dict[str, tuple[float, ...]]] = []
        self.other: set[str] = set()
        self._bones: dict[str, tuple[float, ...]] = {}
        self.lock = threading.Condition()
        disp = Dispatcher()
        disp.map("/VMC/Ext/Bone/Pos", self._bone)
        disp.map("/VMC/Ext/T", self._time)
        disp.set_default_handler(lambda addr, *a: self.other.add(addr))
        self.server = ThreadingOSCUDPServer(("127.0.0.1", 0), disp)
        self.port = self.server.server_address[1]
        threading.Thread(target=self.server.serve_forever, daemon=True).start()

    def _bone(self, _addr, name, *values):
        self._bones[name] = values

    def _time(self, _addr, t):
        with self.lock:
            self.frames.append(dict(self._bones, T=(t,)))
            self._bones = {}
            self.lock.notify_all()

    def wait(self, n: int, timeout: float = 5.0) -> None:
        with self.lock:
            assert self.lock.wait_for(lambda: len(self.frames) >= n, timeout), f"{len(self.frames)} of {n} frames"

    def close(self):
        self.server.shutdown()
        self.server.server_close()


def expected_bone_rotations(motion, calibration) -> dict[str, np.ndarray]:
    """Per VMC bone, (F, 4): its BVH rotation relative to the nearest bone
    above it, composed from the batch's local rotations."""
    names = calibration.segment_names
    parents = calibration.template.parents
    local = motion.local_rotations
    glob = {}
    for j, seg in enumerate(names):
        p = parents[seg]
        glob[seg] = local[:, j] if p is None else qmul(glob[p], local[:, j])
    driven = set(BONES.values())
    out = {}
    for bone, seg in BONES.items():
        p = parents[seg]
        while p is not None and p not in driven:
            p = parents[p]
        out[bone] = glob[seg] if p is None else qmul(qconj(glob[p]), glob[seg])
    return out


def from_unity(bone: str, xyzw) -> np.ndarray:
    """A received bone rotation back in the BVH's axes (docs/formats.md)."""
    x, y, z, w = xyzw
    if bone == "Hips":
        # M_z G M_x = R_y(180) M_x G M_x
        q = qmul(np.array([0.0, 0.0, -1.0, 0.0]), np.array([w, x, y, z]))
        return q * np.array([1.0, 1.0, -1.0, -1.0])
    return np.array([w, x, -y, -z])


@pytest.mark.parametrize("wait", [[], ["--busy-poll"], ["--paced"], ["--paced", "--no-rehearse"]],
                         ids=["sleeping", "busy-poll", "paced", "paced-no-rehearse"])
def test_a_vmc_client_drives_the_stream_and_a_vmc_server_gets_the_bones(live, wait):
    d, take, motion = live
    # paced: frames 5 ms apart, so that the stream rehearses before each
    # (frames back to back are not rehearsed for)
    pace = 0.005 if "--paced" in wait else 0.0
    wait = [w for w in wait if w != "--paced"]
    server = BoneServer()
    port = free_port()
    # the trackers' serials are not the labels: the mapping file says which is which
    (d / "serials.toml").write_text("[serials]\n" + "".join(f'"LHR-{i:04X}" = "{s}"\n' for i, s in enumerate(take.sensors)))
    proc = subprocess.Popen(
        [BIN, "stream", "--subject", d / "subject.json", "--from", f"vmc://127.0.0.1:{port}",
         "--to", f"vmc://127.0.0.1:{server.port}", "--serials", d / "serials.toml", *wait],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_bound(port, proc)
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        good = tracker_bundle(take, 0, serials=True)
        junk = [b"garbage", good[: len(good) // 2], b"#bundle\x00" + b"\x00" * 3,
                osc_message_builder.OscMessageBuilder(address="/VMC/Ext/Tra/Pos").build().dgram]
        start = time.monotonic()
        for f in range(take.frames):
            while time.monotonic() < start + f * pace:
                time.sleep(0.0005)
            client.sendto(tracker_bundle(take, f, serials=True), ("127.0.0.1", port))
            server.wait(f + 1)
            if f % 100 == 50:
                # malformed and truncated packets between frames: counted, ignored;
                # a frame that comes late: dropped
                for j in junk:
                    client.sendto(j, ("127.0.0.1", port))
                client.sendto(tracker_bundle(take, f - 10, serials=True), ("127.0.0.1", port))
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        server.close()
    assert proc.returncode == 0, err
    assert len(server.frames) == take.frames
    assert {"/VMC/Ext/Root/Pos", "/VMC/Ext/OK"} <= server.other
    assert f"{4 * len(range(50, take.frames, 100))} malformed" in err, err
    assert err.count('"LHR-FFFF"') == 1, err
    assert f"{len(range(50, take.frames, 100))} late" in err, err
    # the last health line counts the rehearsals: about one a paced frame
    rehearsed = [int(n) for n in re.findall(r"(\d+) rehearsals", err)]
    if "--no-rehearse" in wait:
        assert not rehearsed, err
    else:
        assert rehearsed and rehearsed[-1] <= take.frames, err
        if pace:
            assert rehearsed[-1] >= take.frames // 2, err
    expected = expected_bone_rotations(motion, motion.calibration)
    worst = {}
    for bone in BONES:
        got = np.array([from_unity(bone, fr[bone][3:7]) for fr in server.frames])
        got /= np.linalg.norm(got, axis=1, keepdims=True)
        worst[bone] = angle_deg(got, expected[bone]).max()
    assert max(worst.values()) <= 0.05, worst
    print(f"VMC bones against the take's solve, {len(server.frames)} frames: at most {max(worst.values()):.5f} degrees")
    # the Hips carry the root point, z mirrored
    hips = np.array([fr["Hips"][:3] for fr in server.frames])
    np.testing.assert_allclose(hips * [1, 1, -1], motion.root_translation, atol=1e-5)


def test_ctrl_c_during_a_recorded_stream_leaves_a_complete_take_and_bvh(live, tmp_path):
    d, take, _ = live
    port = free_port()
    rec = tmp_path / "rec"
    proc = subprocess.Popen(
        [BIN, "stream", "--subject", d / "subject.json", "--from", f"vmc://127.0.0.1:{port}", "--to", "stdout",
         "--record", rec], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    n = 300
    try:
        wait_bound(port, proc)
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for f in range(n):
            client.sendto(tracker_bundle(take, f), ("127.0.0.1", port))
            time.sleep(0.002)
        time.sleep(0.5)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert len(out.splitlines()) == n, err
    recorded = bodycal.read_take(rec / "take.csv")
    assert recorded.frames == n and sorted(recorded.sensors) == sorted(take.sensors)
    # in the take's axes again (VMC's floats: within a micrometre)
    cols = [take.sensors.index(s) for s in recorded.sensors]
    np.testing.assert_allclose(recorded.positions, take.positions[:n, cols], atol=1e-6)
    # the take's solve of what was received is what was streamed, line for line
    assert motion_lines(rec / "motion.bvh") == out.splitlines() == motion_lines(rec / "live.bvh")
    assert (rec / "calibration.json").exists() and (rec / "report.html").exists()


def test_a_stream_calibrates_on_its_first_seconds_then_solves(live, tmp_path):
    d, _, _ = live
    rom_take = bodycal.read_take(d / "rom.csv")
    rows = (d / "rom.csv").read_text().splitlines()[1:]
    times = sorted({float(r.split(",")[1]) for r in rows})
    n = next(k for k, t in enumerate(times) if t - times[0] >= 5.0) + 1
    run = subprocess.run([BIN, "stream", "--calibrate", "5", "--calibrate-out", tmp_path / "subject.json",
                          "--fps", repr(rom_take.fps), "--record", tmp_path / "rec"],
                         input=(d / "rom.csv").read_bytes(), capture_output=True, check=True)
    err = run.stderr.decode()
    assert f"calibrated on {n} frames" in err, err
    assert len(run.stdout.decode().splitlines()) == rom_take.frames - n
    # the subject written is the calibration of those frames
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        cal = bodycal.calibrate(rom_take.slice(0, n))
        session = bodycal.Session(tmp_path / "subject.json", sensors=cal.template.sensors)
    assert json.loads((tmp_path / "subject.json").read_text()) == cal.to_dict()
    assert session.frames == 0
    assert bodycal.read_take(tmp_path / "rec/take.csv").frames == rom_take.frames


def test_only_allowed_senders_are_taken(live):
    d, take, _ = live
    port = free_port()
    proc = subprocess.Popen(
        [BIN, "stream", "--subject", d / "subject.json", "--from", f"vmc://127.0.0.1:{port}", "--allow", "127.0.0.2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_bound(port, proc)
        client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for f in range(5):
            client.sendto(tracker_bundle(take, f), ("127.0.0.1", port))
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0 and out == "", err
    assert "0 frames in" in err and "5 refused" in err, err
