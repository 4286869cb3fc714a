"""The robot link under crashes and hostile clients, black-box (the socket, ``binjax.cli.main``).

Crash-safe ``--state`` journal (torn tails repaired, start-up checks, random-truncation and
SIGKILL crash injection), authentication first (auth timeout, HELLO only, reserved slots,
failed-token limit, ``--token-file`` / ``$BINJAX_TOKEN``), strict JSON limits, CLI values out
of range, half-written images retried.
"""

import json
import random
import re
import socket
import subprocess
import sys
import threading
import time

import cv2
import numpy as np
import pytest

from binjax.cli import main
from binjax.errors import InputError
from binjax.runtime import DirectorySource, PickServer, PickService

HELLO = {"v": 1, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec"}


class FakeSource:
    """Frames "0000".. each with one pick at a fixed pose; ``skip`` drops handled frames."""

    def __init__(self, n):
        self.queue = [f"{i:04d}" for i in range(n)]
        self.T = np.diag([1.0, -1.0, -1.0, 1.0])
        self.T[:3, 3] = [0.4, 0.0, 0.05]
        self.lock = threading.Lock()

    def skip(self, frames):
        self.queue = [f for f in self.queue if f not in frames]

    def next_pick(self):
        with self.lock:
            if not self.queue:
                return None
            f = self.queue.pop(0)
            return {"ok": True, "T_base_tool": self.T, "frame": f, "capture_time": time.time()}


def _server(source=None, *, journal=None, **kw):
    svc = PickService(source or FakeSource(20), max_age_s=60.0, journal=journal)
    return PickServer(svc, port=0, **kw).start()


class Client:
    def __init__(self, addr, timeout=5.0):
        self.s = socket.create_connection(addr, timeout=timeout)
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

    def closed(self) -> bool:
        try:
            return self.f.readline() == b""
        except OSError:
            return True

    def close(self):
        self.f.close()
        self.s.close()


# -- a blob_stereo bundle and drawn bins, shared by the CLI tests -------------------------
@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    from binjax.export import write_bundle
    from binjax.export._demo import blank_golden, demo_setup, demo_truth_objects, draw_pair

    tmp = tmp_path_factory.mktemp("hostile")
    setup = demo_setup()
    write_bundle(
        tmp / "bundle",
        cameras=setup["cameras"],
        mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "blob_stereo", "config": {}},
        safety=setup["safety"],
        golden=blank_golden(setup["cameras"][0]),
    )
    rng = np.random.default_rng(5)
    lo, hi = np.asarray(setup["safety"]["box_min_m"]), np.asarray(setup["safety"]["box_max_m"])
    dirs = {}
    for name, n in (("bins", 40), ("few", 2)):
        d = tmp / name
        d.mkdir()
        frames = []
        for i in range(n):
            p = rng.uniform(lo + [0.03, 0.03, 0.02], hi - [0.03, 0.03, 0.08])
            L, R = draw_pair(setup, p)
            cv2.imwrite(str(d / f"{i:04d}-left.png"), L)
            cv2.imwrite(str(d / f"{i:04d}-right.png"), R)
            frames.append({"name": f"{i:04d}", "objects": demo_truth_objects(p)})
        (d / "truth.json").write_text(json.dumps({"frames": frames}))
        dirs[name] = d
    return {"bundle": tmp / "bundle", **dirs}


def _cli(argv, capsys, monkeypatch):
    """``binjax ARGV`` in this process: (exit status, stderr, servers it started)."""
    started = []
    monkeypatch.setattr(PickServer, "serve_forever", lambda self: started.append(self))
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    err = capsys.readouterr().err
    return rc, err, started


def _one_line(err: str) -> bool:
    return len(err.strip().splitlines()) == 1 and "Traceback" not in err


# == 1. crash-safe journal ================================================================
def test_torn_result_record_is_cut_off_not_merged_with_the_next(tmp_path):
    """A crash while the RESULT of pick A is written: after two restarts A is done, once."""
    journal = tmp_path / "state"
    s = _server(journal=journal)
    c = Client(s.address)
    c.ask({**HELLO, "seq": 1})
    a = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    c.ask({"v": 1, "seq": 3, "type": "RESULT", "pick_id": a["pick_id"], "outcome": "picked"})
    c.close()
    s.stop()
    data = journal.read_bytes()
    last = data.rindex(b"\n", 0, len(data) - 1)  # the RESULT record is the last line
    journal.write_bytes(data[: last + 12])  # ... torn: the robot never got RESULT_OK
    s = _server(journal=journal)  # restart 1: A is open again; the robot acknowledges it
    c = Client(s.address)
    assert c.ask({**HELLO, "seq": 1})["outstanding_pick_id"] == a["pick_id"]
    again = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
    assert again["pick_id"] == a["pick_id"] and again["reoffered"]
    ok = c.ask({"v": 1, "seq": 3, "type": "RESULT", "pick_id": a["pick_id"], "outcome": "picked"})
    assert ok["type"] == "RESULT_OK" and not ok["duplicate"]
    c.close()
    s.stop()
    s = _server(journal=journal)  # restart 2: A stays acknowledged, never offered again
    try:
        c = Client(s.address)
        assert c.ask({**HELLO, "seq": 1})["outstanding_pick_id"] is None
        nxt = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
        assert nxt["frame"] != a["frame"] and not nxt["reoffered"]
        dup = c.ask(
            {"v": 1, "seq": 3, "type": "RESULT", "pick_id": a["pick_id"], "outcome": "picked"}
        )
        assert dup["duplicate"] is True
        c.close()
    finally:
        s.stop()
    assert s.errors == []


def test_old_plain_json_lines_journal_is_still_read(tmp_path):
    """A journal of an older binjax (JSON lines, one torn line merged with the next) replays."""
    T = np.diag([1.0, -1.0, -1.0, 1.0]).tolist()

    def offer(i):
        rec = {"pick_id": f"old-{i}", "frame": f"{i:04d}", "T_base_tool": T,
               "capture_time": time.time(), "objects_remaining": 0}  # fmt: skip
        return {"event": "offer", "pick_id": f"old-{i}", "frame": f"{i:04d}", "robot": "r",
                "record": rec}  # fmt: skip

    def result(i):
        return {"event": "result", "pick_id": f"old-{i}", "frame": f"{i:04d}", "robot": "r",
                "outcome": "picked"}  # fmt: skip

    lines = [json.dumps(offer(0)), json.dumps(result(0)), json.dumps(offer(1)),
             json.dumps(result(1))[:30] + json.dumps(offer(2))]  # fmt: skip
    journal = tmp_path / "old.jsonl"
    journal.write_text("\n".join(lines) + "\n")
    s = _server(journal=journal)
    try:
        c = Client(s.address)
        assert c.ask({**HELLO, "seq": 1})["outstanding_pick_id"] == "old-2"
        assert c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})["pick_id"] == "old-2"
        c.close()
    finally:
        s.stop()


def test_state_path_checks_refuse_with_one_line(tmp_path, drawn, capsys, monkeypatch):
    """--state: a missing folder, a folder, a non-journal, a device: status 2, one line."""
    not_journal = tmp_path / "notes.txt"
    not_journal.write_text("shopping list\nmilk\n")
    png = tmp_path / "a.png"
    cv2.imwrite(str(png), np.zeros((4, 4), np.uint8))
    base = ["serve", "--bundle", str(drawn["bundle"]), "--port", "0", "--images", str(drawn["few"])]
    for state, words in [
        (tmp_path / "no" / "such" / "journal", str(tmp_path / "no" / "such")),
        (tmp_path, "folder"),
        (not_journal, "not a binjax journal"),
        (png, "not a binjax journal"),
        ("/dev/null", "regular file"),
    ]:
        rc, err, started = _cli([*base, "--state", str(state)], capsys, monkeypatch)
        assert rc == 2 and _one_line(err) and words in err and "--state" in err, (state, err)
        assert started == []
    assert not_journal.read_text() == "shopping list\nmilk\n"  # refused, never touched
    with pytest.raises(InputError, match="not a binjax journal"):
        PickService(FakeSource(1), journal=not_journal)


def _size(path) -> int:
    return path.stat().st_size if path.exists() else 0


# == 2. crash injection ===================================================================
def test_crash_injection_random_truncation_100_runs(tmp_path):
    """100 runs of a service over 6 frames whose process dies at random byte offsets of its
    journal (restart = a new PickService on the same file): no pick id is acknowledged twice,
    no acknowledged frame is offered again, nothing acknowledged is lost."""
    rng = random.Random(20240611)
    n_frames, n_cuts = 6, 0
    for run in range(100):
        path = tmp_path / f"run{run}.journal"
        acked: dict[str, str] = {}  # frame -> pick id, as the robot saw RESULT_OK
        for _life in range(300):
            if len(acked) == n_frames:
                break
            svc = PickService(FakeSource(n_frames), journal=path)
            start = _size(path)
            marks, mine = [], set()
            for _ in range(rng.randint(1, 5)):
                r = svc.request("arm")
                if r["type"] != "PICK":
                    break
                rec = r["record"]
                assert rec["frame"] not in acked and rec["frame"] not in mine, (run, rec)
                if rng.random() < 0.25:
                    continue  # the robot drops it unacknowledged: offered again next time
                assert svc.result("arm", rec["pick_id"], "picked") is None
                assert rec["pick_id"] not in acked.values()
                mine.add(rec["frame"])
                marks.append((_size(path), rec["frame"], rec["pick_id"]))
            svc.close()
            size = _size(path)
            cut = rng.randint(start, size) if rng.random() < 0.85 else size
            n_cuts += cut < size
            if path.exists():  # the crash: what was not yet written is gone
                with open(path, "r+b") as f:
                    f.truncate(cut)
            for end, frame, pick_id in marks:
                if end <= cut:  # written (fsync-ed) before its RESULT_OK went out
                    acked[frame] = pick_id
        assert len(acked) == n_frames, run
        svc = PickService(FakeSource(n_frames), journal=path)  # nothing acknowledged lost
        assert all(svc.results.get(p) == "picked" for p in acked.values())
        assert svc.request("arm")["type"] == "NO_PICK" and svc.outstanding == {}
        svc.close()
    assert n_cuts > 300


def _serve_proc(drawn, journal):
    cmd = [sys.executable, "-m", "binjax.cli", "serve", "--bundle", str(drawn["bundle"]),
           "--port", "0", "--images", str(drawn["bins"]), "--replay", "--max-age", "inf",
           "--state", str(journal)]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    for _ in range(20):
        line = proc.stderr.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        if m:
            return proc, (m[1], int(m[2]))
        assert line, "binjax serve exited before listening"
    raise AssertionError("binjax serve did not say where it listens")


@pytest.mark.slow
def test_sigkill_serve_mid_run_loses_and_repeats_nothing(tmp_path, drawn):
    """A real ``binjax serve --state`` SIGKILL-ed 3 times while a robot picks 40 frames. The
    robot resends a RESULT whose reply it never got (as a robot should); every acknowledgement
    must then be fresh once and ``duplicate`` after, never a second fresh one."""
    rng = random.Random(7)
    journal = tmp_path / "state"
    acked: dict[str, str] = {}  # frame -> pick id, fresh RESULT_OK seen by the robot
    refused: set[str] = set()
    unanswered = None  # (frame, pick id) of a RESULT sent when the server died
    kills = 0

    def ack(c, seq, frame, pick_id):
        nonlocal unanswered
        unanswered = (frame, pick_id)
        a = c.ask({"v": 1, "seq": seq, "type": "RESULT", "pick_id": pick_id, "outcome": "picked"})
        assert a["type"] == "RESULT_OK", a
        if not a["duplicate"]:
            assert pick_id not in acked.values() and frame not in acked, (frame, pick_id)
        acked[frame] = pick_id
        unanswered = None

    for life in range(4):
        proc, addr = _serve_proc(drawn, journal)
        timer = None
        if life < 3:
            timer = threading.Timer(rng.uniform(0.05, 0.25), proc.kill)
            timer.start()
        try:
            c = Client(addr)
            c.ask({**HELLO, "seq": 1, "robot": "arm"})
            seq = 2
            if unanswered is not None:
                ack(c, seq, *unanswered)
                seq += 1
            while True:
                r = c.ask({"v": 1, "seq": seq, "type": "PICK_REQUEST"})
                seq += 1
                if r["type"] == "NO_PICK":
                    if r["frame"] is None:
                        break
                    assert r["frame"] not in refused and r["frame"] not in acked
                    refused.add(r["frame"])
                    continue
                assert r["type"] == "PICK" and r["frame"] not in acked, r
                ack(c, seq, r["frame"], r["pick_id"])
                seq += 1
                time.sleep(0.01)
            c.close()
        except (OSError, ConnectionError, json.JSONDecodeError):
            pass  # killed mid-run
        finally:
            if timer is not None:
                timer.join()
                kills += proc.wait(10) == -9
            else:
                proc.kill()
                proc.wait(10)
            proc.stderr.close()
    assert kills == 3 and unanswered is None
    svc = PickService(FakeSource(0), journal=journal)  # every acknowledgement kept
    assert all(svc.results.get(p) == "picked" for p in acked.values())
    server_refused = svc.frames_done - set(acked)
    assert refused <= server_refused and svc.outstanding == {}
    assert set(acked) | server_refused == {f"{i:04d}" for i in range(40)}  # nothing lost
    assert len(acked) >= 30
    svc.close()


# == 3. authentication first ==============================================================
def test_a_token_server_closes_connections_without_hello_in_time():
    s = _server(token="s3cret", auth_timeout_s=0.6)
    try:
        t0 = time.monotonic()
        silent = Client(s.address)
        assert silent.recv()["code"] == "auth_timeout"
        assert silent.closed() and 0.5 < time.monotonic() - t0 < 2.5
        pinger = Client(s.address)  # only HELLO before auth: PING is refused ...
        for i in range(3):
            r = pinger.ask({"v": 1, "seq": i, "type": "PING"})
            assert r["type"] == "ERROR" and r["code"] == "hello_required"
            time.sleep(0.1)
        assert pinger.recv()["code"] == "auth_timeout"  # ... and keeps no connection open
        robot = Client(s.address)
        assert robot.ask({**HELLO, "seq": 1, "token": "s3cret"})["type"] == "HELLO_OK"
        time.sleep(0.8)  # authenticated: the auth timeout no longer applies
        assert robot.ask({"v": 1, "seq": 2, "type": "PING"})["type"] == "PONG"
        robot.close()
    finally:
        s.stop()
    assert s.errors == []
    s = _server()  # no token: PING works before HELLO as before
    try:
        assert Client(s.address).ask({"v": 1, "seq": 1, "type": "PING"})["type"] == "PONG"
    finally:
        s.stop()


def test_64_unauthenticated_pingers_never_keep_the_robot_at_busy():
    s = _server(token="s3cret")
    flood = []
    try:
        for i in range(64):
            c = Client(s.address, timeout=0.5)
            c.send({"v": 1, "seq": i, "type": "PING"})
            flood.append(c)
        robot = Client(s.address)
        assert robot.ask({**HELLO, "seq": 1, "token": "s3cret"})["type"] == "HELLO_OK"
        assert robot.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})["type"] == "PICK"
        codes = []
        for c in flood:
            try:
                codes.append([json.loads(x)["code"] for x in iter(c.f.readline, b"")])
            except OSError:
                codes.append(["open"])
        assert sum("busy" in x for x in codes) >= 60  # at most 4 slots for the unknown
        robot.close()
    finally:
        for c in flood:
            c.close()
        s.stop()
    assert s.errors == []


def test_five_wrong_tokens_lock_the_peer_out_for_the_window():
    s = _server(token="s3cret", bad_token_window_s=1.0)
    try:
        c = Client(s.address)
        for i in range(4):
            assert c.ask({**HELLO, "seq": i, "token": f"guess{i}"})["code"] == "bad_token"
        r = c.ask({**HELLO, "seq": 9, "token": "guess9"})
        assert r["code"] == "too_many_attempts" and c.closed()
        d = Client(s.address)  # the right token, too, while the peer is locked out
        d.send({**HELLO, "seq": 1, "token": "s3cret"})
        assert d.recv()["code"] == "too_many_attempts" and d.closed()
        time.sleep(1.1)
        e = Client(s.address)
        assert e.ask({**HELLO, "seq": 1, "token": "s3cret"})["type"] == "HELLO_OK"
        e.close()
    finally:
        s.stop()
    assert s.errors == []


def test_token_file_and_environment_variable(tmp_path, drawn, capsys, monkeypatch):
    tok = tmp_path / "token"
    tok.write_text("from-a-file\n")
    base = ["serve", "--bundle", str(drawn["bundle"]), "--port", "0", "--images", str(drawn["few"]),
            "--replay"]  # fmt: skip
    monkeypatch.delenv("BINJAX_TOKEN", raising=False)
    for extra, env, secret in [(["--token-file", str(tok)], None, "from-a-file"),
                               ([], "from-the-env", "from-the-env")]:  # fmt: skip
        if env:
            monkeypatch.setenv("BINJAX_TOKEN", env)
        rc, err, started = _cli([*base, *extra], capsys, monkeypatch)
        assert rc == 0 and len(started) == 1, err
        srv = started[0]
        try:
            c = Client(srv.address)
            assert c.ask({**HELLO, "seq": 1})["code"] == "bad_token"
            assert c.ask({**HELLO, "seq": 2, "token": secret})["type"] == "HELLO_OK"
            c.close()
            host, port = srv.address
            sim = ["robot-sim", "--connect", f"{host}:{port}", "--bin-from", str(drawn["few"]),
                   "--idle", "0.3"]  # fmt: skip
            rc = main([*sim, *extra]) if env is None else main(sim)  # the same secret
            assert rc == 0, capsys.readouterr()
            capsys.readouterr()
            wrong = tmp_path / "wrong"
            wrong.write_text("nope")
            rc, err, _ = _cli([*sim, "--token-file", str(wrong)], capsys, monkeypatch)
            assert rc == 2 and _one_line(err) and "bad_token" in err
        finally:
            srv.stop()
            srv.service.close()
    for bad in (
        ["--token-file", str(tmp_path / "missing")],
        ["--token", "x", "--token-file", str(tok)],
    ):
        rc, err, started = _cli([*base, *bad], capsys, monkeypatch)
        assert rc == 2 and _one_line(err) and started == [], err


# == 4. strict JSON limits ================================================================
def test_json_limits_get_an_error_reply_and_the_connection_lives():
    s = _server(token="s3cret")
    try:
        c = Client(s.address)
        big = "1" * 5000
        for line, code in [
            ('{"v": 1, "seq": ' + big + ', "type": "PING"}', "bad_json"),
            ('{"v": ' + big + ', "seq": 1, "type": "PING"}', "bad_json"),
            ('{"v": 1, "seq": 1.' + big + ', "type": "PING"}', "bad_json"),
            ('{"v": 1, "seq": 1, "type": "PING", "x": 1e999}', "bad_json"),
            ('{"v": 1, "seq": 1, "type": "PING", "x": NaN}', "bad_json"),
            ('{"v": 1, "seq": 1, "type": "PING", "x": ' + "[" * 40 + "]" * 40 + "}", "bad_json"),
            (
                '{"v": 1, "seq": 1, "type": "PING", "x": ' + "[" * 9000 + "]" * 9000 + "}",
                "bad_json",
            ),
            (
                '{"v": 1, "seq": 1, "type": "HELLO", "robot": "\\ud800", "pose_format": "m_rotvec",'
                ' "token": "s3cret"}',
                "bad_json",
            ),  # fmt: skip
            (
                '{"v": 1, "seq": 1, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec",'
                ' "token": "\\udfff"}',
                "bad_json",
            ),  # fmt: skip
            ('{"v": 1, "seq": 1, "seq": 2, "type": "PING"}', "bad_json"),
            ('{"v": true, "seq": 1, "type": "HELLO"}', "bad_version"),
            ('{"v": 1.0, "seq": 1, "type": "HELLO"}', "bad_version"),
        ]:
            r = c.ask(line.encode() + b"\n")
            assert r["type"] == "ERROR" and r["code"] == code, (line[:60], r)
            assert len(r["message"]) < 200
        nested = '{"v": 1, "seq": 2, "type": "HELLO", "robot": "r", "pose_format": "m_rotvec",'
        ok = c.ask((nested + ' "token": "s3cret", "x": ' + "[" * 30 + "]" * 30 + "}\n").encode())
        assert ok["type"] == "HELLO_OK"  # within the limits: served, on the same connection
        emoji = c.ask({"v": 1, "seq": 3, "type": "HELLO", "robot": "\U0001f916",
                       "pose_format": "m_rotvec", "token": "s3cret"})  # fmt: skip
        assert emoji["type"] == "HELLO_OK"  # a surrogate *pair* is valid unicode
        assert c.ask({"v": 1, "seq": 4, "type": "PING"})["type"] == "PONG"
        c.close()
    finally:
        s.stop()
    assert s.errors == []


def test_a_blank_first_line_does_not_decide_the_mode():
    s = _server()
    try:
        c = Client(s.address)
        c.send(b"\r\n  \n")
        assert c.ask({"v": 1, "seq": 1, "type": "PING"})["type"] == "PONG"
        c.close()
        legacy = Client(s.address)  # legacy text mode still works after blank lines
        legacy.send(b"\r\nPING\r\n")
        assert legacy.f.readline() == b"OK\r\n"
        legacy.close()
    finally:
        s.stop()


def test_a_partial_line_behind_a_full_one_gets_the_line_timeout():
    s = _server(line_timeout_s=0.5, idle_timeout_s=20.0)
    try:
        c = Client(s.address)
        t0 = time.monotonic()
        c.send(b'{"v": 1, "seq": 1, "type": "PING"}\n{"v": 1,')  # one packet
        assert c.recv()["type"] == "PONG"
        assert c.recv()["code"] == "read_timeout"
        assert time.monotonic() - t0 < 2.0 and c.closed()
    finally:
        s.stop()


# == 5. CLI values out of range ===========================================================
@pytest.mark.parametrize(
    "extra, words",
    [
        (["--port", "70000"], "--port"),
        (["--port", "-1"], "--port"),
        (["--port", "http"], "--port"),
        (["--port", "0", "--max-age", "abc"], "--max-age"),
        (["--port", "0", "--max-age", "nan"], "--max-age"),
        (["--port", "0", "--max-age", "-1"], "--max-age"),
        (["--port", "0", "--idle-timeout", "0"], "--idle-timeout"),
        (["--port", "0", "--auth-timeout", "inf"], "--auth-timeout"),
        (["--port", "0", "--token", ""], "--token"),
    ],
)
def test_serve_refuses_bad_values_in_one_line(extra, words, drawn, capsys, monkeypatch):
    argv = ["serve", "--bundle", str(drawn["bundle"]), "--images", str(drawn["few"]), *extra]
    rc, err, started = _cli(argv, capsys, monkeypatch)
    for srv in started:
        srv.stop()
    assert rc == 2 and _one_line(err) and words in err and started == [], err


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--connect", "127.0.0.1:70000"], "--connect"),
        (["--connect", "127.0.0.1:1", "--every", "0"], "--every"),
        (["--connect", "127.0.0.1:1", "--n", "-3"], "--n"),
        (["--connect", "127.0.0.1:1", "--idle", "x"], "--idle"),
    ],
)
def test_robot_sim_refuses_bad_values_in_one_line(extra, words, drawn, capsys, monkeypatch):
    rc, err, _ = _cli(["robot-sim", "--bin-from", str(drawn["few"]), *extra], capsys, monkeypatch)
    assert rc == 2 and _one_line(err) and words in err, err


# == 6. half-written images ===============================================================
class _Picker:
    def __init__(self):
        self.seen = []

    def pick(self, left, right, *, capture_time):
        self.seen.append(left.shape)
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        return {"ok": True, "reason": None, "T_base_tool": T, "capture_time": capture_time,
                "objects_remaining": 0}  # fmt: skip


def _png(img) -> bytes:
    return cv2.imencode(".png", img)[1].tobytes()


def test_a_half_written_image_is_retried_and_served_once_complete(tmp_path):
    img = (np.random.default_rng(0).random((48, 64)) * 255).astype(np.uint8)
    (tmp_path / "0000-right.png").write_bytes(_png(img))
    (tmp_path / "0000-left.png").write_bytes(_png(img)[:300])  # the camera is still writing
    picker = _Picker()
    s = _server(DirectorySource(picker, tmp_path, replay=True))
    try:
        c = Client(s.address)
        c.ask({**HELLO, "seq": 1})
        r = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})
        assert r["type"] == "NO_PICK" and r["reason"] == "waiting_for_images", r
        (tmp_path / "0000-left.png").write_bytes(_png(img))  # ... done
        r = c.ask({"v": 1, "seq": 3, "type": "PICK_REQUEST"})
        assert r["type"] == "PICK" and r["frame"] == "0000", r
        c.ask({"v": 1, "seq": 4, "type": "RESULT", "pick_id": r["pick_id"], "outcome": "picked"})
        r = c.ask({"v": 1, "seq": 5, "type": "PICK_REQUEST"})
        assert r["type"] == "NO_PICK" and r["frame"] is None
        assert picker.seen == [(48, 64)]
        c.close()
    finally:
        s.stop()


def test_an_image_that_never_decodes_is_reported_once_after_the_retry_time(tmp_path):
    img = (np.random.default_rng(1).random((48, 64)) * 255).astype(np.uint8)
    (tmp_path / "0000-left.png").write_bytes(_png(img)[:300])
    (tmp_path / "0000-right.png").write_bytes(_png(img))
    (tmp_path / "0001-left.png").write_bytes(_png(img))
    (tmp_path / "0001-right.png").write_bytes(_png(img))
    s = _server(DirectorySource(_Picker(), tmp_path, replay=True, retry_s=0.3))
    try:
        c = Client(s.address)
        c.ask({**HELLO, "seq": 1})
        r = c.ask({"v": 1, "seq": 2, "type": "PICK_REQUEST"})  # 0000 waits, 0001 goes first
        assert r["type"] == "PICK" and r["frame"] == "0001"
        c.ask({"v": 1, "seq": 3, "type": "RESULT", "pick_id": r["pick_id"], "outcome": "picked"})
        assert c.ask({"v": 1, "seq": 4, "type": "PICK_REQUEST"})["frame"] is None
        time.sleep(0.4)
        r = c.ask({"v": 1, "seq": 5, "type": "PICK_REQUEST"})
        assert r["type"] == "NO_PICK" and r["frame"] == "0000" and "bad_image" in r["reason"]
        r = c.ask({"v": 1, "seq": 6, "type": "PICK_REQUEST"})
        assert r["type"] == "NO_PICK" and r["frame"] is None  # reported once only
        c.close()
    finally:
        s.stop()
