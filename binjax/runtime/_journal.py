"""The ``--state`` journal: what became of every pick, kept across restarts and crashes.

The journal is append-only, one record a line: ``<length> <crc32, 8 hex digits> <canonical
JSON>\\n``; its first record is a fixed header. A record that commits an offer, a result or an
expiry is ``fsync``-ed before its reply is sent. At start the journal is read up to its last
complete record and a torn tail (a crash mid-write) is cut off before anything is appended.
Plain JSON-lines journals of older binjax versions are still read.
"""

import json
import os
import re
import stat
import zlib
from pathlib import Path

from ..errors import InputError

JOURNAL_EVENTS = ("offer", "result", "expired", "no_pick")
_JOURNAL_HEADER = {"event": "journal", "format": "binjax-journal", "version": 2}
_LEGACY_START = b'{"event": "'  # how every line of a plain JSON-lines journal starts
_MAX_FIRST_LINE = 64 * 1024


def _record(event: dict) -> bytes:
    """One journal line: ``<len> <crc32 hex> <json>\\n`` (len and crc of the JSON bytes)."""
    body = json.dumps(event, separators=(",", ":"), sort_keys=True, allow_nan=False).encode()
    return b"%d %08x %s\n" % (len(body), zlib.crc32(body), body)


_HEADER_LINE = _record(_JOURNAL_HEADER)
_FRAMED = re.compile(rb"(\d{1,9}) ([0-9a-f]{8}) (.*)", re.DOTALL)


def _parse_framed(line: bytes) -> dict | None:
    """The event of a complete framed record (without its newline), or None if damaged."""
    m = _FRAMED.fullmatch(line)
    if m is None or int(m[1]) != len(m[3]) or int(m[2], 16) != zlib.crc32(m[3]):
        return None
    try:
        ev = json.loads(m[3])
    except ValueError:
        return None
    return ev if isinstance(ev, dict) and ev.get("event") in JOURNAL_EVENTS else None


def _parse_legacy(line: bytes) -> dict | None:
    """The event of a plain JSON line of an older journal, or None."""
    try:
        ev = json.loads(line)
    except (ValueError, RecursionError):
        return None
    return ev if isinstance(ev, dict) and ev.get("event") in JOURNAL_EVENTS else None


def _check_event(ev: dict) -> bool:
    """Whether an event carries the fields replay uses (types checked)."""
    if ev["event"] == "offer":
        rec = ev.get("record")
        if not (
            isinstance(ev.get("robot"), str)
            and isinstance(rec, dict)
            and isinstance(rec.get("pick_id"), str)
            and isinstance(rec.get("capture_time"), int | float)
        ):
            return False
    if ev["event"] in ("result", "expired") and not isinstance(ev.get("pick_id"), str):
        return False
    return isinstance(ev.get("frame"), str | int | None)


def _check_path(p: Path) -> None:
    """InputError unless ``p`` can be a journal: its folder exists, it is a writable file."""
    folder = p.parent
    if not folder.is_dir():
        raise InputError(
            f"--state {p}: its folder {folder} does not exist; create it or choose another path"
        )
    if p.exists() or p.is_symlink():
        if p.is_dir():
            raise InputError(f"--state {p} is a folder; pass a file path, e.g. {p / 'journal'}")
        if not p.exists() or not stat.S_ISREG(p.stat().st_mode):
            raise InputError(f"--state {p} is not a regular file; pass a journal file path")
        if not os.access(p, os.R_OK | os.W_OK):
            raise InputError(f"--state {p} is not readable and writable; fix its permissions")
    elif not os.access(folder, os.W_OK | os.X_OK):
        raise InputError(f"--state {p}: cannot create a file in {folder}; choose another folder")


def _scan(p: Path) -> tuple[list[dict], int, bool]:
    """Read a journal without changing it.

    Returns:
        (events, good_end, has_header): the events of every complete record in order (the
        header left out), the byte offset after the last of them (what is kept; a torn tail
        after it is cut off by the caller), and whether the kept part starts with the header
        (False: a new, empty file, or a plain JSON-lines journal of an older binjax).
    Raises:
        InputError: not a binjax journal, or damaged before its end (not a torn tail).
    """
    _check_path(p)
    if not p.exists():
        return [], 0, False
    try:
        with open(p, "rb") as f:
            head = f.read(_MAX_FIRST_LINE)
            nl = head.find(b"\n")
            first = head if nl < 0 else head[:nl]
            if nl < 0:  # no complete first line: empty, or torn while writing the header
                whole = len(head) < _MAX_FIRST_LINE
                if whole and (_HEADER_LINE.startswith(head) or head.startswith(_LEGACY_START)):
                    return [], 0, False
                legacy = None
            elif first + b"\n" == _HEADER_LINE:
                legacy = False
            elif _parse_legacy(first) is not None or first.startswith(_LEGACY_START):
                legacy = True  # a plain JSON-lines journal of an older binjax
            else:
                legacy = None
            if legacy is None:
                raise InputError(
                    f"--state {p} is not a binjax journal (its first line is not a journal"
                    " record); pass a new file name or the journal binjax serve wrote"
                )
            data = head + f.read()
    except OSError as err:
        raise InputError(
            f"--state {p}: cannot read it ({err.strerror}); fix its permissions"
        ) from err
    events, pos = [], 0 if legacy else len(_HEADER_LINE)
    while True:
        nl = data.find(b"\n", pos)
        if nl < 0:
            break
        line = data[pos:nl]
        ev = None
        if line[:1].isdigit():
            ev = _parse_framed(line)
        elif legacy and line.startswith(b"{"):
            ev = _parse_legacy(line)
            if ev is None:  # an old binjax appended a record onto a torn line: recover it
                i = line.rfind(_LEGACY_START)
                ev = _parse_legacy(line[i:]) if i > 0 else None
                if ev is None:
                    pos = nl + 1
                    continue  # as older binjax did: a torn line inside a plain journal
        if ev is None:
            break
        if not _check_event(ev):
            raise InputError(
                f"--state {p}: the record at byte {pos} lacks the fields binjax writes; the"
                " file is not a binjax journal: move it aside"
            )
        events.append(ev)
        pos = nl + 1
    if pos < len(data):  # damaged from here: fine if nothing valid follows (a torn tail)
        for line in data[pos:].split(b"\n")[1:-1]:
            if _parse_framed(line) is not None or (legacy and _parse_legacy(line) is not None):
                raise InputError(
                    f"--state {p} is damaged at byte {pos} with intact records after it (not"
                    " a crash's torn tail); restore it from a backup or move it aside"
                )
    return events, pos, not legacy


class JournalError(Exception):
    """Writing the journal failed (disk full, I/O error): the event was not committed."""


class Journal:
    """The ``--state`` journal, open for appending (module docstring: the format).

    Opening reads every complete record into ``events`` (the header left out), cuts a torn
    tail off and, for a new or empty file, writes the header (``fsync``-ed, with the folder).

    Args:
        path: the journal file (created if missing; its folder must exist).
    Raises:
        InputError: ``path`` cannot be a journal (see ``check``).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.events, good_end, has_header = _scan(self.path)
        new = not self.path.exists()
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        except OSError as err:
            raise InputError(f"--state {self.path}: cannot open it ({err.strerror})") from err
        self.fd, self.size = fd, good_end
        try:
            if os.fstat(fd).st_size > good_end:  # a torn tail (a crash mid-write): cut it off
                os.ftruncate(fd, good_end)
            if good_end == 0 and not has_header:  # new or empty: the header first
                self._write_all(_HEADER_LINE)
            os.fsync(fd)
            if new:  # the file's name must survive a power cut too
                dfd = os.open(self.path.parent, os.O_RDONLY)
                try:
                    os.fsync(dfd)
                finally:
                    os.close(dfd)
        except OSError as err:
            self.close()
            raise InputError(f"--state {self.path}: cannot write it ({err.strerror})") from err

    @staticmethod
    def check(path) -> None:
        """Refuse (InputError, one line) a path that cannot be a journal; changes nothing.

        The folder must exist; the path, if it exists, must be a regular file that can be read
        and written, whose first line is a record binjax wrote, damaged (if at all) only in
        its last, torn record.
        """
        _scan(Path(path))

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self.fd, view) :]
        self.size += len(data)

    def append(self, event: dict, *, commit: bool = True) -> None:
        """Append one event, written through to the OS (a crash of this process keeps it);
        ``commit``: also ``fsync`` it, so a power cut keeps it too.

        Raises:
            JournalError: the write failed (or the journal is closed); the file is cut back
                to its last complete record.
        """
        if self.fd is None:
            raise JournalError(f"{self.path}: the journal was closed")
        size = self.size
        try:
            self._write_all(_record(event))
            if commit:
                os.fsync(self.fd)
        except OSError as err:
            self.size = size
            try:  # never leave half a record for the next one to be appended to
                os.ftruncate(self.fd, size)
            except OSError:
                pass
            raise JournalError(f"{self.path}: {err.strerror or err}") from err

    def close(self) -> None:
        """Close the file (appending afterwards raises JournalError)."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None
