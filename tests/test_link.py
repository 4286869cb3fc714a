"""The robot link on loopback: the minimal exchange, faults, concurrency, restarts, the sim."""

import json
import socket
import threading
import time

import cv2
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.runtime import (
    DirectorySource,
    Picker,
    PickServer,
    PickService,
    RobotSim,
    check_pick,
    pose_from_wire,
    read_bundle,
)


class FakeSource:
    """Frames "0000".. each with one pick at a known pose (the ground truth of the test)."""

    def __init__(self, n, *, age_s=0.0, bad=()):
        self.poses = {}
        self.queue = []
        for i in range(n):
            T = np.eye(4)
            T[:3, :3] = np.diag([1.0, -1.0, -1.0])
            T[:3, 3] = [0.4 + 0.001 * i, -0.01 * (i % 7), 0.05]
            f = f"{i:04d}"
            self.poses[f] = T
            rec = {
                "ok": f not in bad,
                "reason": None if f not in bad else "not_found: test",
                "T_base_tool": T,
                "frame": f,
                "objects_remaining": n - i - 1,
            }
            self.queue.append(rec)
        self.age_s = age_s
        self.lock = threading.Lock()

    def skip(self, frames):
        self.queue = [r for r in self.queue if r["frame"] not in frames]

    def next_pick(self):
        with self.lock:
            if not self.queue:
                return None
            r = self.queue.pop(0)
            return {**r, "capture_time": time.time() - self.age_s}  # as if just captured


def _server(source=None, **kw):
    svc = PickService(
        source or FakeSource(50),
        max_age_s=kw.pop("max_age_s", 5.0),
        journal=kw.pop("journal", None),
    )
    return PickServer(svc, port=kw.pop("port", 0), **kw).start()


class Client:
    def __init__(self, addr):
        self.s = socket.create_connection(addr, timeout=5)
        self.f = self.s.makefile("rb")

    def send(self, obj):
        data = obj if isinstance(obj, bytes) else (json.dumps(obj) + "\n").encode()
        self.s.sendall(data)

    def recv(self):
        line = self.f.readline()
        if not line:
            raise ConnectionError("closed")
        return json.loads(line)

    def ask(self, obj):
        self.send(obj)
        return self.recv()

    def close(self):
        self.f.close()
        self.s.close()


@pytest.fixture
def srv():
    s = _server()
    yield s
    s.stop()
    assert s.errors == []


def test_minimal_exchange(srv):
    c = Client(srv.address)
    r = c.ask({"v": 1, "seq": 1, "type": "HELLO", "robot": "sim", "pose_format": "mm_zyz_deg"})
    assert r["v"] == 1 and r["seq"] == 1 and r["type"] == "HELLO_OK"
    r = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    assert r["v"] == 1 and r["seq"] == 2 and r["type"] == "PICK"
    for k in ("pick_id", "pose", "pose_format", "capture_time", "age_s", "objects_remaining"):
        assert k in r
    want = srv.service.source.poses[r["frame"]]
    np.testing.assert_allclose(pose_from_wire(r["pose"], r["pose_format"]), want, atol=1e-12)
    assert 0 <= r["age_s"] < 5 and r["objects_remaining"] == 49
    a = c.ask({"v": 1, "seq": 3, "type": "RESULT", "pick_id": r["pick_id"], "outcome": "picked"})
    assert a["type"] == "RESULT_OK" and a["seq"] == 3
    assert c.ask({"v": 1, "seq": 4, "type": "PING"})["type"] == "PONG"
    c.close()


def test_repeated_seq_gets_the_same_reply_never_a_second_pick(srv):
    c = Client(srv.address)
    c.ask({"v": 1, "seq": 1, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec"})
    r1 = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    r2 = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    assert r1 == r2
    assert len(srv.service.log) == 1  # one offer only
    e = c.ask({"v": 1, "seq": 2, "type": "PING"})
    assert e["type"] == "ERROR" and e["code"] == "seq_reused"
    c.close()


BAD = [
    (b"{not json\n", None, "bad_json"),
    (b"[1, 2]\n", None, "bad_message"),
    (b'{"v": 1, "type": "PING"}\n', None, "bad_seq"),
    (b'{"v": 2, "seq": 5, "type": "PING"}\n', 5, "bad_version"),
    (b'{"v": 1, "seq": 6, "type": "DANCE"}\n', 6, "unknown_type"),
    (b'{"v": 1, "seq": 7, "type": "PICK_REQUEST"}\n', 7, "hello_required"),
    (
        b'{"v": 1, "seq": 8, "type": "HELLO", "robot": "x", "pose_format": "euler"}\n',
        8,
        "bad_pose_format",
    ),
    (b'{"v": 1, "seq": 9, "type": "HELLO", "pose_format": "m_rotvec"}\n', 9, "bad_field"),
    (b"\xff\xfe{\n", None, "bad_json"),
]


def test_malformed_requests_get_errors_and_the_connection_lives(srv):
    c = Client(srv.address)
    for line, seq, code in BAD:
        r = c.ask(line)
        assert r["type"] == "ERROR" and r["code"] == code and r["seq"] == seq, (line, r)
        assert r["v"] == 1 and r["message"]
    r = c.ask({"v": 1, "seq": 100, "type": "HELLO", "robot": "x", "pose_format": "m_quat_xyzw"})
    assert r["type"] == "HELLO_OK"
    r = c.ask({"v": 1, "seq": 101, "type": "RESULT", "pick_id": "nope", "outcome": "picked"})
    assert r["code"] == "unknown_pick"
    c.close()


def test_oversized_line_closes_only_that_connection(srv):
    c = Client(srv.address)
    c.send(b"{" + b"x" * (65 * 1024))
    r = c.recv()
    assert r["code"] == "line_too_long"
    with pytest.raises(ConnectionError):
        c.recv()
    d = Client(srv.address)
    assert d.ask({"v": 1, "seq": 1, "type": "PING"})["type"] == "PONG"
    d.close()


def test_timeouts_slow_and_stalled_clients():
    s = _server(line_timeout_s=0.5, idle_timeout_s=1.0)
    try:
        slow = Client(s.address)  # slow but within the line timeout: served
        for ch in json.dumps({"v": 1, "seq": 1, "type": "PING"}).encode() + b"\n":
            slow.s.sendall(bytes([ch]))
            time.sleep(0.005)
        assert slow.recv()["type"] == "PONG"
        stalled = Client(s.address)  # half a line, then nothing: closed with read_timeout
        stalled.send(b'{"v": 1, "seq"')
        assert stalled.recv()["code"] == "read_timeout"
        idle = Client(s.address)
        assert idle.recv()["code"] == "idle_timeout"  # after ~1 s without a message
        with pytest.raises(ConnectionError):
            idle.recv()
    finally:
        s.stop()


def test_unacknowledged_pick_is_offered_again_after_a_drop(srv):
    hello = {"v": 1, "seq": 1, "type": "HELLO", "robot": "arm", "pose_format": "mm_quat_wxyz"}
    c = Client(srv.address)
    c.ask(hello)
    p = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    c.close()  # dropped before RESULT
    c = Client(srv.address)
    h = c.ask(hello)
    assert h["outstanding_pick_id"] == p["pick_id"]
    again = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    assert again["pick_id"] == p["pick_id"] and again["reoffered"] and again["pose"] == p["pose"]
    c.ask({"v": 1, "seq": 3, "type": "RESULT", "pick_id": p["pick_id"], "outcome": "missed"})
    nxt = c.ask({"v": 1, "seq": 4, "type": "PICK_REQUEST"})
    assert nxt["pick_id"] != p["pick_id"] and nxt["frame"] != p["frame"]
    c.close()


def test_stale_and_failed_picks_are_never_sent():
    s = _server(FakeSource(3, age_s=1e9, bad=("0001",)), max_age_s=1.0)
    try:
        c = Client(s.address)
        c.ask({"v": 1, "seq": 1, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec"})
        rs = [c.ask({"v": 1, "seq": 2 + i, "type": "PICK_REQUEST"}) for i in range(4)]
        assert [r["type"] for r in rs] == ["NO_PICK"] * 4
        assert rs[0]["reason"].startswith("stale_image")
        assert rs[1]["reason"].startswith("not_found")
        assert rs[3]["reason"] == "waiting_for_images"
        c.close()
    finally:
        s.stop()


def test_token_required_off_loopback_and_checked():
    with pytest.raises(InputError, match="token"):
        PickServer(PickService(FakeSource(1)), host="0.0.0.0", port=0)
    s = _server(token="s3cret")
    try:
        c = Client(s.address)
        base = {"v": 1, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec"}
        assert c.ask({**base, "seq": 1, "token": "guess"})["code"] == "bad_token"
        assert c.ask({**base, "seq": 2})["code"] == "bad_token"
        assert c.ask({"v": 1, "seq": 3, "type": "PICK_REQUEST"})["code"] == "hello_required"
        assert c.ask({**base, "seq": 4, "token": "s3cret"})["type"] == "HELLO_OK"
        c.close()
        legacy = Client(s.address)
        legacy.send(b"PICK\r\n")
        assert legacy.f.readline() == b"ERR AUTH\r\n"
        legacy.close()
    finally:
        s.stop()


def test_legacy_text_mode(srv):
    c = Client(srv.address)
    c.send(b"PICK\r\n")
    line = c.f.readline()
    assert line.endswith(b"\r\n")
    vals = [float(v) for v in line.decode().strip().split(",")]
    T = pose_from_wire(vals, "mm_zyz_deg")
    np.testing.assert_allclose(T, srv.service.source.poses["0000"], atol=1e-6)
    c.send(b"PICK\r\n")  # not acknowledged yet: the same pick again
    assert c.f.readline() == line
    c.send(b"OK\r\n")
    assert c.f.readline() == b"OK\r\n"
    c.send(b"PING\r\n")
    assert c.f.readline() == b"OK\r\n"
    c.send(b"HELLO WORLD\r\n")
    assert c.f.readline() == b"ERR BAD_REQUEST\r\n"
    c.close()


def test_twenty_concurrent_clients_some_sending_garbage():
    n_frames = 200
    s = _server(FakeSource(n_frames))
    got: dict[str, list] = {}
    failures = []

    def good(i):
        try:
            c = Client(s.address)
            c.ask({"v": 1, "seq": 1, "type": "HELLO", "robot": f"g{i}", "pose_format": "m_rotvec"})
            mine = []
            for k in range(8):
                r = c.ask({"v": 1, "seq": 10 + 2 * k, "type": "PICK_REQUEST"})
                if r["seq"] != 10 + 2 * k or r["type"] != "PICK":
                    failures.append(r)
                    continue
                want = s.service.source.poses[r["frame"]]
                if not np.allclose(pose_from_wire(r["pose"], "m_rotvec"), want, atol=1e-12):
                    failures.append(("pose", r))
                mine.append(r["pick_id"])
                a = c.ask(
                    {
                        "v": 1,
                        "seq": 11 + 2 * k,
                        "type": "RESULT",
                        "pick_id": r["pick_id"],
                        "outcome": "picked",
                    }
                )
                if a["type"] != "RESULT_OK":
                    failures.append(a)
            got[f"g{i}"] = mine
            c.close()
        except Exception as err:  # noqa: BLE001
            failures.append(repr(err))

    def bad(i):
        rng = np.random.default_rng(i)
        for _ in range(5):
            try:
                c = Client(s.address)
                junk = rng.integers(0, 256, 200, dtype=np.uint8).tobytes()
                c.send(junk.replace(b"\n", b"") + b"\n")
                c.send(b"{" + b"y" * (70 * 1024) + b"\n")
                c.close()
            except OSError:
                pass

    threads = [threading.Thread(target=good if i % 4 else bad, args=(i,)) for i in range(20)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    s.stop()
    assert failures == [] and s.errors == []
    ids = [p for v in got.values() for p in v]
    assert len(got) == 15 and len(ids) == 15 * 8 and len(set(ids)) == len(ids)


def _drawn_bins(tmp_path, n):
    from binjax.export import write_bundle
    from binjax.export._demo import blank_golden, demo_setup, demo_truth_objects, draw_pair

    setup = demo_setup()
    write_bundle(
        tmp_path / "bundle",
        cameras=setup["cameras"],
        mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "blob_stereo", "config": {}},
        safety=setup["safety"],
        golden=blank_golden(setup["cameras"][0]),
    )
    d = tmp_path / "bins"
    d.mkdir()
    rng = np.random.default_rng(3)
    lo, hi = np.asarray(setup["safety"]["box_min_m"]), np.asarray(setup["safety"]["box_max_m"])
    frames = []
    for i in range(n):
        p = rng.uniform(lo + [0.03, 0.03, 0.02], hi - [0.03, 0.03, 0.08])
        if i == n - 1:
            p = hi + [0.0, 0.0, 0.05]  # out of reach: must come back as NO_PICK
            p[:2] = (lo[:2] + hi[:2]) / 2
        L, R = draw_pair(setup, p)
        cv2.imwrite(str(d / f"{i:04d}-left.png"), L)
        cv2.imwrite(str(d / f"{i:04d}-right.png"), R)
        frames.append({"name": f"{i:04d}", "objects": demo_truth_objects(p)})
    (d / "truth.json").write_text(json.dumps({"frames": frames}))
    return tmp_path / "bundle", d, frames


@pytest.mark.slow
def test_robot_sim_with_every_misbehaviour_and_a_server_restart(tmp_path):
    from binjax.runtime import load_truth

    bundle, bins, frames = _drawn_bins(tmp_path, 12)
    journal = tmp_path / "journal.jsonl"
    picker = Picker(read_bundle(bundle))

    def start(port=0):
        svc = PickService(DirectorySource(picker, bins, replay=True), max_age_s=60, journal=journal)
        return PickServer(svc, port=port, line_timeout_s=2.0).start()

    s = start()
    port = s.address[1]
    truth = load_truth(bins)
    sim = RobotSim(
        "127.0.0.1",
        port,
        truth=truth,
        every=2,
        reconnect_s=10,
        misbehave=(
            "slow",
            "disconnect",
            "garbage",
            "duplicate_seq",
            "drop_before_result",
            "oversized",
        ),
    )
    first = sim.run(max_picks=5)
    sim.connect()
    open_pick = sim.request("PICK_REQUEST")
    assert open_pick["type"] == "PICK"
    s.stop()  # the server goes away with a pick not yet acknowledged ...
    s = start(port)  # ... and comes back on the same port with its journal
    try:
        rest = sim.run(idle_s=1.0)
    finally:
        s.stop()
    assert rest["picks"][0]["pick_id"] == open_pick["pick_id"]  # offered again, not lost
    picks = first["picks"] + rest["picks"]
    assert first["anomalies"] == [] and rest["anomalies"] == []
    served = [p["frame"] for p in picks] + [
        p["frame"] for p in first["no_picks"] + rest["no_picks"]
    ]
    assert sorted(served) == [f["name"] for f in frames]  # every frame once: no loss, no dup
    assert len({p["pick_id"] for p in picks}) == len(picks)
    assert [p["frame"] for p in first["no_picks"] + rest["no_picks"]] == ["0011"]
    # the sim's verdicts equal the success rule applied here to the runtime's own picks
    for p in picks:
        ok, _ = check_pick(truth[p["frame"]], pose_from_wire(p["pose"], "mm_zyz_deg"))
        assert ok == (p["outcome"] == "picked")
    assert sum(p["outcome"] == "picked" for p in picks) == 11
    assert s.errors == []


def test_success_rule():
    T_obj = np.eye(4)
    T_obj[:3, 3] = [0.4, 0.0, 0.02]
    objects = [{"id": 7, "T_base_obj": T_obj, "size_m": [0.05, 0.03, 0.04]}]  # top face z 0.04
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    for xy, z, want in [
        ((0.4, 0.0), 0.04, True),
        ((0.4, 0.0), 0.0415, True),
        ((0.4, 0.0), 0.0425, False),
        ((0.4, 0.0059), 0.04, True),
        ((0.4, 0.0061), 0.04, False),
        ((0.4155, 0.0), 0.04, True),
        ((0.4165, 0.0), 0.04, False),
        ((0.5, 0.0), 0.04, False),
    ]:
        T[:3, 3] = [*xy, z]
        ok, d = check_pick(objects, T)
        assert ok == want, (xy, z, d)


def test_cli_serve_and_robot_sim(tmp_path, capsys):
    import re
    import subprocess
    import sys

    from binjax.cli import main as _main

    bundle, bins, frames = _drawn_bins(tmp_path, 4)
    cmd = [
        sys.executable,
        "-m",
        "binjax.cli",
        "serve",
        "--bundle",
        str(bundle),
        "--port",
        "0",
        "--images",
        str(bins),
        "--replay",
    ]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stderr.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, line
        rc = _main(
            [
                "robot-sim",
                "--connect",
                f"{m[1]}:{m[2]}",
                "--bin-from",
                str(bins),
                "--misbehave",
                "garbage",
                "--misbehave",
                "duplicate_seq",
                "--idle",
                "1",
            ]
        )
        out = json.loads(capsys.readouterr().out)
        assert rc == 0, out
        assert out["n_picks"] == 3 and out["n_no_picks"] == 1 and out["n_picked"] == 3
        assert out["duplicates"] == [] and out["anomalies"] == []
    finally:
        proc.terminate()
        proc.wait(10)
    rc = _main(
        [
            "serve",
            "--bundle",
            str(bundle),
            "--port",
            "0",
            "--images",
            str(bins),
            "--host",
            "0.0.0.0",
        ]
    )
    assert rc == 2 and "token" in capsys.readouterr().err
