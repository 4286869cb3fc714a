"""The robot link: a TCP server speaking newline-delimited JSON (``docs/protocol.md``).

The robot is the client. Each connection gets its own thread; pick bookkeeping lives in a
``PickService`` shared by all connections (and optionally journalled to a file), so a dropped
connection or a server restart loses no pick: a pick not acknowledged by ``RESULT`` is offered
again to the same robot name.
"""

import collections
import hmac
import json
import math
import secrets
import socket
import threading
import time
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._poses import POSE_FORMATS, legacy_line, pose_to_wire

PROTOCOL_VERSION = 1
MAX_LINE = 64 * 1024
REQUEST_TYPES = ("HELLO", "PICK_REQUEST", "RESULT", "PING")
OUTCOMES = ("picked", "missed", "dropped")
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


class PickService:
    """Hands out picks from a source and remembers which were acknowledged.

    Args:
        source: an object with ``next_pick() -> dict | None``: None when no new image is
            ready; else a record with ``ok``, ``reason``, ``T_base_tool`` ((4, 4), m),
            ``capture_time`` (s, epoch), ``objects_remaining``, ``frame`` (a name).
        max_age_s: a pick whose image is older than this when it would be sent is not sent.
        journal: optional path of a JSON-lines file; offers and results are appended and
            replayed on start, so a restarted server re-offers unacknowledged picks and
            skips frames already handled.
    """

    def __init__(self, source, *, max_age_s: float = math.inf, journal=None):
        self.source = source
        self.max_age_s = float(max_age_s)
        self.lock = threading.Lock()
        self.outstanding: dict[str, dict] = {}
        self.results: dict[str, str] = {}
        self.frames_done: set[str] = set()
        self.log: list[dict] = []
        self.prefix = secrets.token_hex(3)
        self.count = 0
        self.journal = Path(journal) if journal else None
        if self.journal and self.journal.exists():
            self._replay()
        if hasattr(source, "skip"):
            source.skip(self.frames_done)

    def _replay(self) -> None:
        for line in self.journal.read_text().splitlines():
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue  # a torn last line from a crash
            if e.get("frame") is not None:
                self.frames_done.add(e["frame"])
            if e["event"] == "offer":
                self.outstanding[e["robot"]] = e["record"]
                self.count += 1
            elif e["event"] in ("result", "expired"):
                self.results[e["pick_id"]] = e.get("outcome", "expired")
                for r, rec in list(self.outstanding.items()):
                    if rec["pick_id"] == e["pick_id"]:
                        del self.outstanding[r]

    def _write(self, event: dict) -> None:
        self.log.append(event)
        if self.journal:
            with self.journal.open("a") as f:
                f.write(json.dumps(event) + "\n")
                f.flush()

    def request(self, robot: str) -> dict:
        """The next pick for ``robot`` (its unacknowledged pick again if it has one).

        Returns:
            dict: ``{"type": "PICK", "record": ..., "reoffered": bool, "age_s": float}`` or
            ``{"type": "NO_PICK", "reason": str, "frame": str | None}``.
        """
        with self.lock:
            now = time.time()
            rec = self.outstanding.get(robot)
            if rec is not None:
                age = now - rec["capture_time"]
                if age <= self.max_age_s:
                    return {"type": "PICK", "record": rec, "reoffered": True, "age_s": age}
                del self.outstanding[robot]
                self.results[rec["pick_id"]] = "expired"
                self._write(
                    {
                        "event": "expired",
                        "pick_id": rec["pick_id"],
                        "frame": rec.get("frame"),
                        "robot": robot,
                    }
                )
                return {
                    "type": "NO_PICK",
                    "frame": rec.get("frame"),
                    "reason": f"stale_image: pick {rec['pick_id']} expired unacknowledged"
                    f" (age {age:.3f} s > {self.max_age_s:g} s)",
                }
            rec = self.source.next_pick()
            if rec is None:
                return {"type": "NO_PICK", "reason": "waiting_for_images", "frame": None}
            frame = rec.get("frame")
            now = time.time()
            age = now - float(rec.get("capture_time", now))
            if not rec.get("ok"):
                self._write(
                    {
                        "event": "no_pick",
                        "frame": frame,
                        "robot": robot,
                        "reason": rec.get("reason"),
                    }
                )
                return {"type": "NO_PICK", "reason": rec.get("reason"), "frame": frame}
            if not age <= self.max_age_s:
                reason = f"stale_image: age {age:.3f} s > max_age_s {self.max_age_s:g} s"
                self._write({"event": "no_pick", "frame": frame, "robot": robot, "reason": reason})
                return {"type": "NO_PICK", "reason": reason, "frame": frame}
            self.count += 1
            pick_id = f"{self.prefix}-{self.count:06d}"
            T = np.asarray(rec["T_base_tool"], dtype=np.float64)
            rec = {
                "pick_id": pick_id,
                "frame": frame,
                "T_base_tool": T.tolist(),
                "capture_time": float(rec["capture_time"]),
                "objects_remaining": int(rec.get("objects_remaining") or 0),
            }
            self.outstanding[robot] = rec
            self._write(
                {
                    "event": "offer",
                    "pick_id": pick_id,
                    "frame": frame,
                    "robot": robot,
                    "record": rec,
                }
            )
            return {"type": "PICK", "record": rec, "reoffered": False, "age_s": age}

    def result(self, robot: str, pick_id: str, outcome: str) -> str | None:
        """Acknowledge a pick; returns None, ``"duplicate"`` or an error code."""
        with self.lock:
            if pick_id in self.results:
                return "duplicate"
            rec = self.outstanding.get(robot)
            if rec is None or rec["pick_id"] != pick_id:
                return "unknown_pick"
            del self.outstanding[robot]
            self.results[pick_id] = outcome
            self._write(
                {
                    "event": "result",
                    "pick_id": pick_id,
                    "frame": rec.get("frame"),
                    "robot": robot,
                    "outcome": outcome,
                }
            )
            return None


class _Closed(Exception):
    pass


class _Conn:
    """One client connection: line reading with timeouts and the 64 KiB limit."""

    def __init__(self, sock: socket.socket, server: "PickServer"):
        self.sock = sock
        self.srv = server
        self.buf = bytearray()
        self.robot = None
        self.pose_format = None
        self.seq_cache: collections.OrderedDict = collections.OrderedDict()
        sock.settimeout(0.2)

    def send(self, data: bytes) -> None:
        self.sock.settimeout(self.srv.line_timeout_s)
        try:
            self.sock.sendall(data)
        finally:
            self.sock.settimeout(0.2)

    def read_line(self) -> bytes:
        t_idle = time.monotonic()
        t_line = None
        while True:
            i = self.buf.find(b"\n")
            if i >= 0:
                if i > MAX_LINE:
                    raise _Closed("line_too_long")
                line = bytes(self.buf[:i])
                del self.buf[: i + 1]
                return line.rstrip(b"\r")
            if len(self.buf) > MAX_LINE:
                raise _Closed("line_too_long")
            if self.srv.stopping.is_set():
                raise _Closed(None)
            now = time.monotonic()
            if t_line is not None and now - t_line > self.srv.line_timeout_s:
                raise _Closed("read_timeout")
            if now - t_idle > self.srv.idle_timeout_s:
                raise _Closed("idle_timeout")
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as err:
                raise _Closed(None) from err
            if not chunk:
                raise _Closed(None)
            if not self.buf and t_line is None:
                t_line = time.monotonic()
            self.buf += chunk


def _error(seq, code: str, message: str) -> dict:
    return {"v": PROTOCOL_VERSION, "seq": seq, "type": "ERROR", "code": code, "message": message}


class PickServer:
    """The vision side of the robot link (TCP; the robot connects).

    SYNOPSIS
        srv = PickServer(PickService(source), port=0).start()
        host, port = srv.address
        ...; srv.stop()

    Args:
        service: the PickService handing out picks.
        host: interface to bind (default 127.0.0.1). Any other requires ``token``.
        port: TCP port (0 picks a free one).
        token: shared secret a ``HELLO`` must carry (compared in constant time).
        idle_timeout_s: a connection silent this long is closed (the robot PINGs).
        line_timeout_s: a started line must be complete within this (slow-loris guard);
            also the send timeout.
        max_clients: connections beyond this get an ERROR and are closed.
    """

    def __init__(
        self,
        service: PickService,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        token: str | None = None,
        idle_timeout_s: float = 30.0,
        line_timeout_s: float = 5.0,
        max_clients: int = 64,
    ):
        if host not in _LOOPBACK and not token:
            raise InputError(
                f"binding {host} (not loopback) needs a shared token: pass --token (the robot"
                " sends it in HELLO)"
            )
        self.service = service
        self.host, self.port = host, port
        self.token = token
        self.idle_timeout_s, self.line_timeout_s = idle_timeout_s, line_timeout_s
        self.max_clients = max_clients
        self.stopping = threading.Event()
        self.clients = 0
        self.clients_lock = threading.Lock()
        self.sock = None
        self.thread = None
        self.errors: list[str] = []

    @property
    def address(self) -> tuple[str, int]:
        """(host, port) actually bound."""
        return self.sock.getsockname()[:2]

    def start(self) -> "PickServer":
        """Bind, listen and serve in a background thread; returns self."""
        fam = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        s = socket.socket(fam, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((self.host, self.port))
        except OSError as err:
            s.close()
            raise InputError(f"cannot listen on {self.host}:{self.port}: {err}") from err
        s.listen(128)
        s.settimeout(0.2)
        self.sock = s
        self.thread = threading.Thread(target=self._accept_loop, daemon=True)
        self.thread.start()
        return self

    def stop(self) -> None:
        """Stop accepting, close every connection (their threads end within ~0.2 s)."""
        self.stopping.set()
        if self.thread:
            self.thread.join(timeout=2)
        if self.sock:
            self.sock.close()

    def serve_forever(self) -> None:
        """Block until KeyboardInterrupt, then stop."""
        try:
            while self.thread.is_alive():
                self.thread.join(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            self.stop()

    def _accept_loop(self) -> None:
        while not self.stopping.is_set():
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            with self.clients_lock:
                full = self.clients >= self.max_clients
                if not full:
                    self.clients += 1
            if full:
                try:
                    conn.sendall(_line(_error(None, "busy", "too many clients; retry later")))
                finally:
                    conn.close()
                continue
            threading.Thread(target=self._client, args=(conn,), daemon=True).start()

    def _client(self, sock: socket.socket) -> None:
        c = _Conn(sock, self)
        try:
            mode = None
            while True:
                try:
                    line = c.read_line()
                except _Closed as why:
                    code = why.args[0]
                    if code and mode != "legacy":
                        msg = {
                            "line_too_long": f"a line over {MAX_LINE} bytes; closing",
                            "read_timeout": "a line was not finished in time; closing",
                            "idle_timeout": "no message in time (send PING); closing",
                        }[code]
                        try:
                            c.send(_line(_error(None, code, msg)))
                        except OSError:
                            pass
                    elif code:
                        try:
                            c.send(f"ERR {code.upper()}\r\n".encode())
                        except OSError:
                            pass
                    return
                if mode is None:
                    mode = "json" if line.lstrip().startswith(b"{") else "legacy"
                if mode == "json":
                    c.send(_line(self._handle_json(c, line)))
                else:
                    reply = self._handle_legacy(c, line)
                    c.send(reply.encode() + b"\r\n")
                    if reply == "ERR AUTH":
                        return
        except OSError:
            pass  # the client went away mid-reply: its connection ends, nothing else
        except Exception as err:  # noqa: BLE001 - one client never takes the server down
            self.errors.append(f"{type(err).__name__}: {err}")
        finally:
            try:
                sock.close()
            finally:
                with self.clients_lock:
                    self.clients -= 1

    def _handle_json(self, c: _Conn, line: bytes) -> dict:
        try:
            msg = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            return _error(None, "bad_json", f"not a JSON line ({err})")
        if not isinstance(msg, dict):
            return _error(None, "bad_message", "a message must be a JSON object")
        seq = msg.get("seq")
        if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
            return _error(None, "bad_seq", f"'seq' must be an integer >= 0, got {seq!r:.40}")
        if msg.get("v") != PROTOCOL_VERSION:
            return _error(
                seq,
                "bad_version",
                f"protocol version {msg.get('v')!r:.20} not spoken; use v {PROTOCOL_VERSION}",
            )
        typ = msg.get("type")
        if typ not in REQUEST_TYPES:
            return _error(
                seq,
                "unknown_type",
                f"unknown type {typ!r:.40}; requests: {', '.join(REQUEST_TYPES)}",
            )
        if seq in c.seq_cache:
            old_type, reply = c.seq_cache[seq]
            if old_type == typ:
                return reply
            return _error(seq, "seq_reused", f"seq {seq} was already used for a {old_type}")
        reply = self._dispatch(c, seq, typ, msg)
        c.seq_cache[seq] = (typ, reply)
        while len(c.seq_cache) > 1024:
            c.seq_cache.popitem(last=False)
        return reply

    def _dispatch(self, c: _Conn, seq: int, typ: str, msg: dict) -> dict:
        head = {"v": PROTOCOL_VERSION, "seq": seq}
        if typ == "PING":
            return {**head, "type": "PONG", "time": time.time()}
        if typ == "HELLO":
            robot, fmt = msg.get("robot"), msg.get("pose_format")
            if self.token is not None:
                tok = msg.get("token")
                if not isinstance(tok, str) or not hmac.compare_digest(
                    tok.encode(), self.token.encode()
                ):
                    return _error(seq, "bad_token", "HELLO lacks the right 'token'")
            if not isinstance(robot, str) or not robot or len(robot) > 128:
                return _error(seq, "bad_field", "HELLO needs 'robot': a name (1-128 chars)")
            if fmt not in POSE_FORMATS:
                return _error(
                    seq,
                    "bad_pose_format",
                    f"'pose_format' {fmt!r:.40} unknown; use one of {', '.join(POSE_FORMATS)}",
                )
            c.robot, c.pose_format = robot, fmt
            out = self.service.outstanding.get(robot)
            return {
                **head,
                "type": "HELLO_OK",
                "server": "binjax",
                "pose_format": fmt,
                "heartbeat_s": self.idle_timeout_s / 3,
                "outstanding_pick_id": out["pick_id"] if out else None,
            }
        if c.robot is None:
            return _error(seq, "hello_required", f"send HELLO before {typ}")
        if typ == "PICK_REQUEST":
            r = self.service.request(c.robot)
            if r["type"] == "NO_PICK":
                return {**head, "type": "NO_PICK", "reason": r["reason"], "frame": r["frame"]}
            rec = r["record"]
            return {
                **head,
                "type": "PICK",
                "pick_id": rec["pick_id"],
                "pose": pose_to_wire(np.asarray(rec["T_base_tool"]), c.pose_format),
                "pose_format": c.pose_format,
                "capture_time": rec["capture_time"],
                "age_s": r["age_s"],
                "objects_remaining": rec["objects_remaining"],
                "frame": rec["frame"],
                "reoffered": r["reoffered"],
            }
        # RESULT
        pick_id, outcome = msg.get("pick_id"), msg.get("outcome")
        if not isinstance(pick_id, str) or outcome not in OUTCOMES:
            return _error(
                seq, "bad_field", f"RESULT needs 'pick_id' (string) and 'outcome' in {OUTCOMES}"
            )
        why = self.service.result(c.robot, pick_id, outcome)
        if why == "unknown_pick":
            return _error(seq, "unknown_pick", f"{pick_id!r:.40} is not this robot's open pick")
        return {**head, "type": "RESULT_OK", "pick_id": pick_id, "duplicate": why is not None}

    def _handle_legacy(self, c: _Conn, line: bytes) -> str:
        if self.token is not None:
            return "ERR AUTH"
        cmd = line.decode("ascii", errors="replace").strip().upper()
        robot = "legacy"
        if cmd == "PICK":
            r = self.service.request(robot)
            if r["type"] == "NO_PICK":
                return "ERR NO_PICK"
            return legacy_line(np.asarray(r["record"]["T_base_tool"]))
        if cmd == "PING":
            return "OK"
        if cmd == "OK" or cmd.startswith("ERR"):
            rec = self.service.outstanding.get(robot)
            if rec is None:
                return "ERR NO_OPEN_PICK"
            self.service.result(robot, rec["pick_id"], "picked" if cmd == "OK" else "missed")
            return "OK"
        return "ERR BAD_REQUEST"


def _line(msg: dict) -> bytes:
    return (json.dumps(msg, separators=(",", ":")) + "\n").encode()
