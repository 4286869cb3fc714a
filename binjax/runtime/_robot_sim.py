"""A simulated robot (the link's client) that checks each pick against a scene's ground truth.

Success rule (Hema et al.'s pick runs, ``judge_pick``, the one implementation the experiments
use too): the 18 mm suction cup's footprint, dropped vertically, lands on one object's top
face everywhere, and the pick point's height is within 2 mm of that face.

Ground truth is read from ``truth.json`` of ``binjax synth bin``: per frame a list of objects
with ``T_base_obj`` (4x4, m; the box's centre) and ``size_m`` (3 side lengths along its axes).
The frame list is ``truth["frames"]``; a frame's name is its ``name`` or ``"%04d" % index``.

On a belt (``belt_velocity_m_s``, the belt's true velocity in the base frame) the objects
move: an object is at ``T_base_obj`` at the frame's capture time (the PICK's
``capture_time``) and ``v (t - capture_time)`` further on at time t. The robot tracks the
belt as a conveyor-tracking controller does: it reaches the pick ``reach_s`` after the PICK
arrives, at the PICK's pose moved by its ``belt_velocity`` from its ``pose_time``, and does
not go when that is after the PICK's ``valid_until`` (the object has left the envelope;
reported ``missed``, outcome ``too_late``). A truth object's optional ``paper`` flag counts
the line's purity.
"""

import json
import random
import socket
import time
from pathlib import Path

from ..base import check_pick
from ..errors import InputError
from ._poses import pose_from_wire


def load_truth(bin_dir) -> dict[str, list[dict]]:
    """Frame name -> objects, from ``truth.json`` in ``bin_dir`` (see the module docstring)."""
    p = Path(bin_dir) / "truth.json"
    if not p.is_file():
        raise InputError(f"--bin-from {bin_dir} has no truth.json (write it with binjax synth)")
    truth = json.loads(p.read_text())
    frames = truth.get("frames")
    if not isinstance(frames, list):
        raise InputError(f"{p}: expected a 'frames' list")
    out = {}
    for i, f in enumerate(frames):
        name = f.get("name", f"{f.get('index', i):04d}")
        objs = f.get("objects")
        if not isinstance(objs, list):
            raise InputError(f"{p}: frame {name} lacks an 'objects' list")
        out[str(name)] = objs
    return out


class RobotSim:
    """A robot client on the link: requests picks, checks them, reports RESULTs.

    Args:
        host, port: the vision server.
        truth: frame name -> objects (``load_truth``); picks of unknown frames count as missed.
        robot: the name sent in HELLO.
        pose_format: one of ``POSE_FORMATS``.
        token: sent in HELLO when given.
        misbehave: subset of ``{"slow", "disconnect", "garbage", "duplicate_seq",
            "drop_before_result", "oversized"}``, each injected every ``every``-th request.
        every: period of the misbehaviours.
        timeout_s: read timeout of each reply.
        reconnect_s: keep trying to reconnect this long (server restarts).
        seed: for the misbehaviour bytes.
        belt_velocity_m_s: (3,) the belt's true velocity (m/s, base frame); None: no belt.
        reach_s: on a belt, the time from a PICK's arrival to the cup touching (s).
    """

    def __init__(
        self,
        host: str,
        port: int,
        *,
        truth: dict,
        robot: str = "sim",
        pose_format: str = "mm_zyz_deg",
        token: str | None = None,
        misbehave=(),
        every: int = 3,
        timeout_s: float = 10.0,
        reconnect_s: float = 20.0,
        seed: int = 0,
        belt_velocity_m_s=None,
        reach_s: float = 0.0,
    ):
        self.addr = (host, port)
        self.truth = truth
        self.robot, self.pose_format, self.token = robot, pose_format, token
        self.misbehave = set(misbehave)
        self.every = every
        self.timeout_s, self.reconnect_s = timeout_s, reconnect_s
        self.rng = random.Random(seed)
        self.sock = None
        self.buf = b""
        self.seq = 0
        self.log: list[dict] = []
        self.anomalies: list[str] = []
        self.belt = None if belt_velocity_m_s is None else [float(v) for v in belt_velocity_m_s]
        self.reach_s = float(reach_s)

    # -- transport -------------------------------------------------------------------------
    def connect(self) -> None:
        """(Re)connect and say HELLO, retrying for ``reconnect_s``."""
        t0 = time.monotonic()
        while True:
            try:
                self.close()
                self.sock = socket.create_connection(self.addr, timeout=self.timeout_s)
                self.buf = b""
                hello = {"robot": self.robot, "pose_format": self.pose_format}
                if self.token:
                    hello["token"] = self.token
                r = self.request("HELLO", **hello)
                if r.get("type") != "HELLO_OK":
                    raise InputError(f"HELLO refused: {r}")
                return
            except OSError:
                if time.monotonic() - t0 > self.reconnect_s:
                    raise
                time.sleep(0.1)

    def close(self) -> None:
        """Close the connection (if any)."""
        if self.sock is not None:
            try:
                self.sock.close()
            finally:
                self.sock = None

    def send_raw(self, data: bytes, *, slow: bool = False) -> None:
        """Send bytes as they are (``slow``: a byte at a time)."""
        if slow:
            for i in range(0, len(data), 4):
                self.sock.sendall(data[i : i + 4])
                time.sleep(0.002)
        else:
            self.sock.sendall(data)

    def read_reply(self) -> dict:
        """One JSON reply line (raises ConnectionError on EOF, TimeoutError on timeout)."""
        while b"\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise ConnectionError("the server closed the connection")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return json.loads(line)

    def request(self, typ: str, *, seq: int | None = None, slow: bool = False, **fields) -> dict:
        """Send one request and return its reply (its ``seq`` checked)."""
        if seq is None:
            self.seq += 1
            seq = self.seq
        msg = {"v": 1, "seq": seq, "type": typ, **fields}
        self.send_raw((json.dumps(msg) + "\n").encode(), slow=slow)
        if slow:
            time.sleep(0.05)
        r = self.read_reply()
        if r.get("seq") != seq:
            self.anomalies.append(f"reply seq {r.get('seq')} to request seq {seq}")
        return r

    # -- the run ---------------------------------------------------------------------------
    def _misbehave(self, n: int) -> None:
        kinds = sorted(self.misbehave)
        if not kinds or n % self.every:
            return
        kind = kinds[(n // self.every) % len(kinds)]
        if kind == "garbage":
            junk = bytes(self.rng.randrange(256) for _ in range(40)).replace(b"\n", b"?")
            self.send_raw(b"{" + junk + b"\n")
            r = self.read_reply()
            if r.get("type") != "ERROR":
                self.anomalies.append(f"garbage got {r.get('type')}")
        elif kind == "disconnect":
            msg = json.dumps({"v": 1, "seq": self.seq + 1, "type": "PICK_REQUEST"}).encode()
            self.send_raw(msg[: len(msg) // 2])
            self.connect()
        elif kind == "oversized":
            try:
                self.send_raw(b"{" + b"x" * (70 * 1024) + b"\n")
                r = self.read_reply()
                if r.get("code") != "line_too_long":
                    self.anomalies.append(f"oversized line got {r}")
            except OSError:
                pass
            self.connect()

    def step(self, n: int) -> dict:
        """One pick cycle: request, check, report; returns the log entry."""
        self._misbehave(n)
        slow = "slow" in self.misbehave and n % self.every == 0
        r = self.request("PICK_REQUEST", slow=slow)
        if "duplicate_seq" in self.misbehave and n % self.every == 0:
            again = self.request("PICK_REQUEST", seq=r["seq"])
            if again != r:
                self.anomalies.append(f"repeated seq {r['seq']} got a different reply")
        if r.get("type") == "NO_PICK":
            return {"type": "NO_PICK", "frame": r.get("frame"), "reason": r.get("reason"),
                    "pick_object": r.get("object")}  # fmt: skip
        if r.get("type") != "PICK":
            self.anomalies.append(f"PICK_REQUEST got {r}")
            return {"type": r.get("type"), "frame": None}
        if "drop_before_result" in self.misbehave and n % self.every == 0:
            self.connect()  # the pick must come again (same pick_id)
            r2 = self.request("PICK_REQUEST")
            if r2.get("pick_id") != r["pick_id"]:
                self.anomalies.append(f"pick {r['pick_id']} not re-offered: got {r2}")
            r = r2 if r2.get("type") == "PICK" else r
        T = pose_from_wire(r["pose"], r["pose_format"])
        frame = r.get("frame")
        objects = self.truth.get(str(frame))
        late, track = False, {}
        if self.belt is not None and objects is not None:
            T, objects, late, t_touch = self._on_belt(r, T, objects)
            track = {"t_touch": t_touch, "pose_time": r.get("pose_time"),
                     "capture_time": r["capture_time"]}  # fmt: skip
        if late:
            ok, detail = False, {"object": None, "z_err_m": None, "outcome": "too_late"}
        else:
            ok, detail = check_pick(objects, T) if objects is not None else (False, {})
        if objects is not None and detail.get("object") is not None:
            hit = next((o for k, o in enumerate(objects) if o.get("id", k) == detail["object"]))
            if "paper" in hit:
                detail["paper"] = bool(hit["paper"])
        outcome = "picked" if ok else "missed"
        ack = self.request("RESULT", pick_id=r["pick_id"], outcome=outcome)
        if ack.get("type") != "RESULT_OK":
            self.anomalies.append(f"RESULT got {ack}")
        return {
            "type": "PICK",
            "frame": frame,
            "pick_object": r.get("object"),
            "pick_id": r["pick_id"],
            "outcome": outcome,
            "pose": r["pose"],
            **track,
            **detail,
        }

    def _on_belt(self, r: dict, T, objects):
        """The tracked pose and the moved objects when the cup touches; late: not gone."""
        scale = 1e-3 if r["pose_format"].startswith("mm") else 1.0
        t_touch = time.time() + self.reach_s
        late = r.get("valid_until") is not None and t_touch > r["valid_until"]
        v_est = [scale * v for v in r.get("belt_velocity") or (0.0, 0.0, 0.0)]
        dt = t_touch - float(r.get("pose_time", r["capture_time"]))
        T = T.copy()
        T[:3, 3] += [v * dt for v in v_est]
        dt_obj = t_touch - float(r["capture_time"])
        moved = []
        for o in objects:
            Tb = [list(row) for row in o["T_base_obj"]]
            for i in range(3):
                Tb[i][3] += self.belt[i] * dt_obj
            moved.append({**o, "T_base_obj": Tb})
        return T, moved, late, t_touch

    def run(self, *, max_picks: int | None = None, idle_s: float = 2.0) -> dict:
        """Pick until every truth frame is handled, ``max_picks``, or ``idle_s`` of NO_PICK.

        Returns:
            dict: ``picks`` (log entries), ``n_picked``, ``n_missed``, ``no_picks``,
            ``success_rate`` (picked / picks), ``anomalies`` (protocol violations seen),
            ``duplicates`` (pick ids, or frames / (frame, object) pairs, served twice),
            ``purity`` (paper among the picked objects whose truth has a ``paper`` flag;
            None without any).
        """
        self.connect()
        handled: set[str] = set()
        picks, no_picks = [], []
        idle_since = None
        n = 0
        while True:
            n += 1
            try:
                e = self.step(n)
            except (OSError, ConnectionError, json.JSONDecodeError):
                self.connect()
                continue
            if e["type"] == "PICK":
                picks.append(e)
                idle_since = None
            elif e["type"] == "NO_PICK" and e.get("frame") is not None:
                no_picks.append(e)
                idle_since = None
            else:
                idle_since = idle_since or time.monotonic()
                if time.monotonic() - idle_since > idle_s:
                    break
                time.sleep(0.02)
            if e.get("frame") is not None:
                handled.add(str(e["frame"]))
            if self.truth and set(self.truth) <= handled and e.get("frame") is None:
                break  # every frame handled and nothing queued
            if max_picks is not None and len(picks) >= max_picks:
                break
            try:
                if n % 10 == 0:
                    r = self.request("PING")
                    if r.get("type") != "PONG":
                        self.anomalies.append(f"PING got {r}")
            except (OSError, ConnectionError):
                self.connect()
        self.close()
        ids = [p["pick_id"] for p in picks]
        served = [_served(p) for p in picks] + [_served(p) for p in no_picks]
        dup = sorted(
            {i for i in ids if ids.count(i) > 1} | {f for f in served if served.count(f) > 1}
        )
        n_ok = sum(p["outcome"] == "picked" for p in picks)
        paper = [p["paper"] for p in picks if p["outcome"] == "picked" and "paper" in p]
        return {
            "picks": picks,
            "no_picks": no_picks,
            "n_picked": n_ok,
            "n_missed": len(picks) - n_ok,
            "success_rate": n_ok / len(picks) if picks else None,
            "anomalies": self.anomalies,
            "duplicates": dup,
            "purity": sum(paper) / len(paper) if paper else None,
        }


def _served(e: dict) -> str:
    """What one PICK / NO_PICK served: its frame, or frame/object for a multi-pick frame."""
    k = e.get("pick_object")
    return f"{e['frame']}" if k is None else f"{e['frame']}/{k}"
