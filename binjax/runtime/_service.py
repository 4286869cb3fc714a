"""The robot link's pick bookkeeping: which picks were offered, re-offered, acknowledged or
expired, shared by every connection of a ``PickServer`` and optionally journalled."""

import math
import secrets
import threading
import time
from pathlib import Path

import numpy as np

from ._journal import Journal

#: optional record fields a pick carries when its pipeline gives them (several objects of a
#: pair, the gripper's cells, a belt)
OPTIONAL_PICK_FIELDS = ("object", "pose_time", "valid_until", "belt_velocity_m_s", "cells", "label")


class PickService:
    """Hands out picks from a source and remembers which were acknowledged.

    Args:
        source: an object with ``next_pick() -> dict | None``: None when no new image is
            ready; else a record with ``ok``, ``reason``, ``T_base_tool`` ((4, 4), m),
            ``capture_time`` (s, epoch), ``objects_remaining``, ``frame`` (a name). With a
            ``skip(frames)`` method it is told the frames handled before a restart.
        max_age_s: a pick whose image is older than this when it would be sent is not sent.
        journal: optional path of the journal (``_journal.Journal``): offers, results and
            refusals are appended (offers and results ``fsync``-ed before they are answered)
            and replayed on start, so a restarted server re-offers unacknowledged picks and
            skips frames already handled. InputError if the file is not a journal.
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
        self._journal = Journal(self.journal) if self.journal else None
        for e in self._journal.events if self._journal else ():
            self._replay(e)
        if hasattr(source, "skip"):
            source.skip(self.frames_done)

    def _replay(self, e: dict) -> None:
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

    @staticmethod
    def check_journal(path) -> None:
        """Refuse (InputError, one line) a ``journal`` path that cannot be one, changing
        nothing (``_journal.Journal.check``: folder, regular writable file, binjax records)."""
        Journal.check(path)

    def close(self) -> None:
        """Close the journal file (a closed service must not be used again)."""
        if self._journal is not None:
            self._journal.close()

    def _write(self, event: str, robot: str, frame, *, commit: bool = True, **fields) -> None:
        """Journal one event; ``commit`` (offers, results, expiries): ``fsync`` it too.

        Raises:
            JournalError: the write failed; nothing was committed.
        """
        e = {"event": event, "frame": frame, "robot": robot, **fields}
        if self._journal is not None:
            self._journal.append(e, commit=commit)
        self.log.append(e)

    def request(self, robot: str) -> dict:
        """The next pick for ``robot`` (its unacknowledged pick again if it has one).

        Returns:
            dict: ``{"type": "PICK", "record": ..., "reoffered": bool, "age_s": float}`` or
            ``{"type": "NO_PICK", "reason": str, "frame": str | None}``.
        Raises:
            JournalError: the journal could not be written (nothing was offered).
        """
        with self.lock:
            now = time.time()
            rec = self.outstanding.get(robot)
            if rec is not None:
                age = now - rec["capture_time"]
                left = rec.get("valid_until") is not None and now > rec["valid_until"]
                if age <= self.max_age_s and not left:
                    return {"type": "PICK", "record": rec, "reoffered": True, "age_s": age}
                self._write("expired", robot, rec.get("frame"), pick_id=rec["pick_id"])
                del self.outstanding[robot]
                self.results[rec["pick_id"]] = "expired"
                why = (
                    f"left_envelope: pick {rec['pick_id']} expired unacknowledged (the belt"
                    f" carried it out of the envelope {now - rec['valid_until']:.3f} s ago)"
                    if left
                    else f"stale_image: pick {rec['pick_id']} expired unacknowledged"
                    f" (age {age:.3f} s > {self.max_age_s:g} s)"
                )
                return {"type": "NO_PICK", "frame": rec.get("frame"), "reason": why}
            rec = self.source.next_pick()
            if rec is None:
                return {"type": "NO_PICK", "reason": "waiting_for_images", "frame": None}
            frame = rec.get("frame")
            now = time.time()
            age = now - float(rec.get("capture_time", now))
            obj = {"object": rec["object"]} if rec.get("object") is not None else {}
            if not rec.get("ok"):
                self._write("no_pick", robot, frame, reason=rec.get("reason"), commit=False)
                return {"type": "NO_PICK", "reason": rec.get("reason"), "frame": frame, **obj}
            if not age <= self.max_age_s:
                reason = f"stale_image: age {age:.3f} s > max_age_s {self.max_age_s:g} s"
                self._write("no_pick", robot, frame, reason=reason, commit=False)
                return {"type": "NO_PICK", "reason": reason, "frame": frame, **obj}
            if rec.get("valid_until") is not None and now > rec["valid_until"]:
                reason = "left_envelope: the belt carried the object out of the envelope"
                self._write("no_pick", robot, frame, reason=reason, commit=False)
                return {"type": "NO_PICK", "reason": reason, "frame": frame, **obj}
            self.count += 1
            pick_id = f"{self.prefix}-{self.count:06d}"
            T = np.asarray(rec["T_base_tool"], dtype=np.float64)
            rec = {
                "pick_id": pick_id,
                "frame": frame,
                "T_base_tool": T.tolist(),
                "capture_time": float(rec["capture_time"]),
                "objects_remaining": int(rec.get("objects_remaining") or 0),
                **{k: rec[k] for k in OPTIONAL_PICK_FIELDS if rec.get(k) is not None},
            }
            self._write("offer", robot, frame, pick_id=pick_id, record=rec)
            self.outstanding[robot] = rec
            return {"type": "PICK", "record": rec, "reoffered": False, "age_s": age}

    def result(self, robot: str, pick_id: str, outcome: str) -> str | None:
        """Acknowledge a pick; returns None, ``"duplicate"`` or an error code.

        Raises:
            JournalError: the journal could not be written (the pick stays open).
        """
        with self.lock:
            if pick_id in self.results:
                return "duplicate"
            rec = self.outstanding.get(robot)
            if rec is None or rec["pick_id"] != pick_id:
                return "unknown_pick"
            self._write("result", robot, rec.get("frame"), pick_id=pick_id, outcome=outcome)
            del self.outstanding[robot]
            self.results[pick_id] = outcome
            return None
