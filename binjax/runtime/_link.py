"""The robot link: a TCP server speaking newline-delimited JSON (``docs/protocol.md``).

The robot is the client. Each connection gets its own thread; pick bookkeeping lives in a
``PickService`` (``_service``) shared by all connections (and optionally journalled to a
crash-safe file, ``_journal.Journal``), so a dropped connection or a server restart loses
no pick: a pick not acknowledged by ``RESULT`` is offered again to the same robot name.
"""

import collections
import contextlib
import hmac
import json
import math
import re
import socket
import threading
import time

import numpy as np

from ..errors import InputError
from ._journal import JournalError
from ._poses import POSE_FORMATS, legacy_line, pose_to_wire
from ._service import OPTIONAL_PICK_FIELDS, PickService

PROTOCOL_VERSION = 1
MAX_LINE = 64 * 1024
MAX_NUMBER_CHARS = 30  # longest number literal accepted on the wire
MAX_DEPTH = 32  # deepest nesting of arrays / objects accepted on the wire
REQUEST_TYPES = ("HELLO", "PICK_REQUEST", "RESULT", "PING")
OUTCOMES = ("picked", "missed", "dropped")
_LOOPBACK = ("127.0.0.1", "localhost", "::1")


class _Closed(Exception):
    pass


_CLOSE_MESSAGES = {
    "line_too_long": f"a line over {MAX_LINE} bytes; closing",
    "read_timeout": "a line was not finished in time; closing",
    "idle_timeout": "no message in time (send PING); closing",
    "auth_timeout": "no HELLO with the right token in time; closing",
    "busy": "too many connections awaiting HELLO (this one waited longest); closing",
}


class _Conn:
    """One client connection: line reading with timeouts and the 64 KiB limit.

    ``state`` is ``"pending"`` (awaiting a HELLO with the token), ``"authed"`` or ``"gone"``
    (counted off); changed only under the server's ``clients_lock``.
    """

    def __init__(self, sock: socket.socket, server: "PickServer", peer: str):
        self.sock = sock
        self.srv = server
        self.peer = peer
        self.buf = bytearray()
        self.robot = self.pose_format = None
        self.seq_cache: collections.OrderedDict = collections.OrderedDict()
        self.t_open = time.monotonic()
        self.t_chunk = self.t_open  # when the last chunk arrived
        self.t_partial = None  # when the first byte of the unfinished line in buf arrived
        self.state = "authed" if server.token is None else "pending"
        self.evicted = self.close_after = False
        sock.settimeout(0.2)

    def send(self, data: bytes) -> None:
        self.sock.settimeout(self.srv.line_timeout_s)
        try:
            self.sock.sendall(data)
        finally:
            self.sock.settimeout(0.2)

    def read_line(self) -> bytes:
        t_idle = time.monotonic()
        while True:
            i = self.buf.find(b"\n")
            if i >= 0:
                if i > MAX_LINE:
                    raise _Closed("line_too_long")
                line = bytes(self.buf[:i])
                del self.buf[: i + 1]
                # the rest (if any) started in the last chunk: its line timeout runs from then
                self.t_partial = self.t_chunk if self.buf else None
                return line.rstrip(b"\r")
            if len(self.buf) > MAX_LINE:
                raise _Closed("line_too_long")
            if self.srv.stopping.is_set():
                raise _Closed(None)
            if self.evicted:
                raise _Closed("busy")
            now = time.monotonic()
            if self.t_partial is not None and now - self.t_partial > self.srv.line_timeout_s:
                raise _Closed("read_timeout")
            if now - t_idle > self.srv.idle_timeout_s:
                raise _Closed("idle_timeout")
            if self.state == "pending" and now - self.t_open > self.srv.auth_timeout_s:
                raise _Closed("auth_timeout")
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError as err:
                raise _Closed(None) from err
            if not chunk:
                raise _Closed("busy" if self.evicted else None)
            self.t_chunk = time.monotonic()
            if not self.buf:
                self.t_partial = self.t_chunk
            self.buf += chunk


def _error(seq, code: str, message: str) -> dict:
    return {"v": PROTOCOL_VERSION, "seq": seq, "type": "ERROR", "code": code, "message": message}


class _BadJson(ValueError):
    pass


def _short(parse):
    """A ``parse_int`` / ``parse_float`` hook refusing long literals and infinite values."""

    def hook(text: str):
        x = parse(text) if len(text) <= MAX_NUMBER_CHARS else math.nan
        if not math.isfinite(x):
            raise _BadJson(f"a number of more than {MAX_NUMBER_CHARS} characters or infinite")
        return x

    return hook


def _no_constant(text: str):
    raise _BadJson(f"{text} is not JSON")


def _unique_keys(pairs: list) -> dict:
    d = dict(pairs)
    if len(d) != len(pairs):
        raise _BadJson("a key appears twice in one object")
    return d


_DECODER = json.JSONDecoder(
    parse_int=_short(int),
    parse_float=_short(float),
    parse_constant=_no_constant,
    object_pairs_hook=_unique_keys,
)
_JSON_TOKEN = re.compile(rb'"(?:[^"\\]|\\.)*"|[\[\]{}]')
_DEPTH_STEP = {b"[": 1, b"{": 1, b"]": -1, b"}": -1}


def _too_deep(line: bytes) -> bool:
    depth = 0  # strings are skipped whole: brackets inside them do not count
    for m in _JSON_TOKEN.finditer(line):
        depth += _DEPTH_STEP.get(m[0], 0)
        if depth > MAX_DEPTH:
            return True
    return False


def _strict_json(line: bytes):
    """Parse one wire line under the protocol's limits.

    Raises:
        _BadJson: not UTF-8, not JSON, a number over ``MAX_NUMBER_CHARS`` characters (or
            NaN / Infinity), nesting deeper than ``MAX_DEPTH``, a repeated key, a lone
            surrogate (an escape like ``\\ud800`` not in a pair) in a string.
    """
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as err:
        raise _BadJson(f"not a JSON line ({err})") from None
    if line.count(b"[") + line.count(b"{") > MAX_DEPTH and _too_deep(line):
        raise _BadJson(f"nesting deeper than {MAX_DEPTH} levels")
    try:
        msg = _DECODER.decode(text)
    except _BadJson:
        raise
    except (ValueError, RecursionError) as err:
        raise _BadJson(f"not a JSON line ({err})") from None
    if "\\u" in text:  # an escape may decode to a lone surrogate: not encodable as UTF-8
        try:
            json.dumps(msg, ensure_ascii=False).encode("utf-8")
        except UnicodeEncodeError:
            raise _BadJson("a string holds invalid unicode (a lone surrogate)") from None
    return msg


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
        token: shared secret a ``HELLO`` must carry (compared in constant time). With a token
            a connection must send such a HELLO first (nothing else is answered but an
            ERROR) and within ``auth_timeout_s``.
        idle_timeout_s: a connection silent this long is closed (the robot PINGs).
        line_timeout_s: a started line must be complete within this (slow-loris guard);
            also the send timeout.
        max_clients: authenticated connections beyond this get an ERROR and are closed.
        auth_timeout_s: with a token, a connection without a good HELLO this long after it
            opened is closed (s).
        max_pending: with a token, at most this many connections awaiting HELLO; one more
            closes the one that waited longest (so a flood of idle connections never keeps
            the robot out).
        max_bad_tokens: a peer address (IP) that sent this many wrong tokens within
            ``bad_token_window_s`` (s) gets ``too_many_attempts`` and is closed, on every
            connection, until the window has passed.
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
        auth_timeout_s: float = 5.0,
        max_pending: int = 4,
        max_bad_tokens: int = 5,
        bad_token_window_s: float = 60.0,
    ):
        if host not in _LOOPBACK and not token:
            raise InputError(
                f"binding {host} (not loopback) needs a shared token: pass --token-file (the"
                " robot sends it in HELLO)"
            )
        if token is not None and not token:
            raise InputError("the shared token is empty; pass a non-empty secret")
        self.service = service
        self.host, self.port = host, port
        self.token = token
        self.idle_timeout_s, self.line_timeout_s = idle_timeout_s, line_timeout_s
        self.max_clients = max_clients
        self.auth_timeout_s = auth_timeout_s
        self.max_pending = max(1, int(max_pending))
        self.max_bad_tokens, self.bad_token_window_s = max_bad_tokens, bad_token_window_s
        self.stopping = threading.Event()
        self.clients = 0  # authenticated connections
        self.pending: collections.OrderedDict[int, _Conn] = collections.OrderedDict()
        self.clients_lock = threading.Lock()
        self.bad_tokens: dict[str, collections.deque] = {}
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
        except (OSError, OverflowError) as err:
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

    # -- failed tokens per peer ------------------------------------------------------------
    def _bad_token_count(self, peer: str, now: float, *, add: bool = False) -> int:
        """Wrong tokens from ``peer`` within the window (after adding one if ``add``)."""
        with self.clients_lock:
            q = self.bad_tokens.get(peer)
            if q is None:
                if not add:
                    return 0
                if len(self.bad_tokens) >= 4096:  # bounded: forget the oldest peer
                    del self.bad_tokens[next(iter(self.bad_tokens))]
                q = self.bad_tokens[peer] = collections.deque()
            while q and q[0] < now - self.bad_token_window_s:
                q.popleft()
            if add:
                q.append(now)
            elif not q:
                del self.bad_tokens[peer]
            return len(q)

    def _refuse(self, conn: socket.socket, code: str, message: str) -> None:
        with contextlib.suppress(OSError):
            conn.settimeout(self.line_timeout_s)
            conn.sendall(_line(_error(None, code, message)))
        conn.close()

    def _accept_loop(self) -> None:
        while not self.stopping.is_set():
            try:
                conn, addr = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            peer = str(addr[0])
            now = time.monotonic()
            if self.token and self._bad_token_count(peer, now) >= self.max_bad_tokens:
                self._refuse(conn, "too_many_attempts", "too many wrong tokens; retry later")
                continue
            c = _Conn(conn, self, peer)
            victim = None
            with self.clients_lock:
                if c.state == "authed":
                    full = self.clients >= self.max_clients
                    if not full:
                        self.clients += 1
                else:
                    full = False
                    if len(self.pending) >= self.max_pending:
                        _, victim = self.pending.popitem(last=False)
                        victim.state, victim.evicted = "gone", True
                    self.pending[id(c)] = c
            if full:
                self._refuse(conn, "busy", "too many clients; retry later")
                continue
            if victim is not None:  # wake the victim's thread: it sends ERROR busy and closes
                with contextlib.suppress(OSError):
                    victim.sock.shutdown(socket.SHUT_RD)
            threading.Thread(target=self._client, args=(c,), daemon=True).start()

    def _authenticate(self, c: _Conn) -> str | None:
        """Count a pending connection as authenticated; None, or the reason it cannot be."""
        with self.clients_lock:
            if c.state == "authed":
                return None
            if c.state != "pending" or self.clients >= self.max_clients:
                return "busy"
            self.pending.pop(id(c), None)
            c.state = "authed"
            self.clients += 1
            return None

    def _release(self, c: _Conn) -> None:
        with self.clients_lock:
            if c.state == "authed":
                self.clients -= 1
            elif c.state == "pending":
                self.pending.pop(id(c), None)
            c.state = "gone"

    def _client(self, c: _Conn) -> None:
        try:
            mode = None
            while True:
                try:
                    line = c.read_line()
                except _Closed as why:
                    code = why.args[0]
                    if code:  # say why, then close
                        err = _line(_error(None, code, _CLOSE_MESSAGES[code]))
                        with contextlib.suppress(OSError):
                            c.send(f"ERR {code.upper()}\r\n".encode() if mode == "legacy" else err)
                    return
                if mode is None:
                    if not line.strip():
                        continue  # blank lines before the first message decide nothing
                    mode = "json" if line.lstrip().startswith(b"{") else "legacy"
                if mode == "json":
                    c.send(_line(self._handle_json(c, line)))
                    if c.close_after:
                        return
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
                c.sock.close()
            finally:
                self._release(c)

    def _handle_json(self, c: _Conn, line: bytes) -> dict:
        try:
            msg = _strict_json(line)
        except _BadJson as err:
            return _error(None, "bad_json", str(err))
        if not isinstance(msg, dict):
            return _error(None, "bad_message", "a message must be a JSON object")
        seq = msg.get("seq")
        if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
            return _error(None, "bad_seq", f"'seq' must be an integer >= 0, got {seq!r:.40}")
        v = msg.get("v")
        if type(v) is not int or v != PROTOCOL_VERSION:  # true and 1.0 are not 1
            why = f"protocol version {v!r:.20} not spoken; use v {PROTOCOL_VERSION} (an integer)"
            return _error(seq, "bad_version", why)
        typ = msg.get("type")
        if typ not in REQUEST_TYPES:
            why = f"unknown type {typ!r:.40}; requests: {', '.join(REQUEST_TYPES)}"
            return _error(seq, "unknown_type", why)
        if c.state != "authed" and typ != "HELLO":
            return _error(seq, "hello_required", f"send HELLO with the token before {typ}")
        if seq in c.seq_cache:
            old_type, reply = c.seq_cache[seq]
            if old_type == typ:
                return reply
            return _error(seq, "seq_reused", f"seq {seq} was already used for a {old_type}")
        reply = self._dispatch(c, seq, typ, msg)
        if reply.get("code") in ("journal_failed", "too_many_attempts", "busy"):
            return reply  # not cached: a retry with the same seq is tried again
        c.seq_cache[seq] = (typ, reply)
        while len(c.seq_cache) > 1024:
            c.seq_cache.popitem(last=False)
        return reply

    def _hello(self, c: _Conn, seq: int, msg: dict) -> dict:
        head = {"v": PROTOCOL_VERSION, "seq": seq}
        robot, fmt = msg.get("robot"), msg.get("pose_format")
        if self.token is not None:
            now, tok = time.monotonic(), msg.get("token")
            locked = self._bad_token_count(c.peer, now) >= self.max_bad_tokens
            if not locked and not (
                isinstance(tok, str) and hmac.compare_digest(tok.encode(), self.token.encode())
            ):
                if self._bad_token_count(c.peer, now, add=True) < self.max_bad_tokens:
                    return _error(seq, "bad_token", "HELLO lacks the right 'token'")
                locked = True
            if locked:  # this address is locked out for the window: close
                c.close_after = True
                return _error(seq, "too_many_attempts", "too many wrong tokens; retry later")
        if not isinstance(robot, str) or not robot or len(robot) > 128:
            return _error(seq, "bad_field", "HELLO needs 'robot': a name (1-128 chars)")
        if fmt not in POSE_FORMATS:
            return _error(
                seq,
                "bad_pose_format",
                f"'pose_format' {fmt!r:.40} unknown; use one of {', '.join(POSE_FORMATS)}",
            )
        if self._authenticate(c) is not None:
            c.close_after = True
            return _error(seq, "busy", "too many clients; retry later")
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

    def _dispatch(self, c: _Conn, seq: int, typ: str, msg: dict) -> dict:
        head = {"v": PROTOCOL_VERSION, "seq": seq}
        if typ == "PING":
            return {**head, "type": "PONG", "time": time.time()}
        if typ == "HELLO":
            return self._hello(c, seq, msg)
        if c.robot is None:
            return _error(seq, "hello_required", f"send HELLO before {typ}")
        if typ == "PICK_REQUEST":
            try:
                r = self.service.request(c.robot)
            except JournalError as err:
                return _journal_error(seq, err)
            if r["type"] == "NO_PICK":
                extra = {"object": r["object"]} if r.get("object") is not None else {}
                return {**head, "type": "NO_PICK", "reason": r["reason"], "frame": r["frame"],
                        **extra}  # fmt: skip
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
                **_optional_fields(rec, c.pose_format),
            }
        # RESULT
        pick_id, outcome = msg.get("pick_id"), msg.get("outcome")
        if not isinstance(pick_id, str) or outcome not in OUTCOMES:
            return _error(
                seq, "bad_field", f"RESULT needs 'pick_id' (string) and 'outcome' in {OUTCOMES}"
            )
        try:
            why = self.service.result(c.robot, pick_id, outcome)
        except JournalError as err:
            return _journal_error(seq, err)
        if why == "unknown_pick":
            return _error(seq, "unknown_pick", f"{pick_id!r:.40} is not this robot's open pick")
        return {**head, "type": "RESULT_OK", "pick_id": pick_id, "duplicate": why is not None}

    def _handle_legacy(self, c: _Conn, line: bytes) -> str:
        if self.token is not None:
            return "ERR AUTH"
        cmd = line.decode("ascii", errors="replace").strip().upper()
        robot = "legacy"
        try:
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
                outcome = "picked" if cmd == "OK" else "missed"
                self.service.result(robot, rec["pick_id"], outcome)
                return "OK"
        except JournalError:
            return "ERR JOURNAL"
        return "ERR BAD_REQUEST"


def _optional_fields(rec: dict, pose_format: str) -> dict:
    """The optional PICK fields (``docs/protocol.md``): the belt velocity in the pose
    format's length unit per second, the rest as recorded."""
    out = {k: rec[k] for k in OPTIONAL_PICK_FIELDS if k in rec and k != "belt_velocity_m_s"}
    if "belt_velocity_m_s" in rec:
        scale = 1000.0 if pose_format.startswith("mm") else 1.0
        out["belt_velocity"] = [scale * float(v) for v in rec["belt_velocity_m_s"]]
    return out


def _journal_error(seq, err: JournalError) -> dict:
    return _error(seq, "journal_failed", f"cannot write the journal ({err}); retry later")


def _line(msg: dict) -> bytes:
    return (json.dumps(msg, separators=(",", ":")) + "\n").encode()
