"""Where the server's picks come from: stereo pairs appearing in a directory."""

import time
from pathlib import Path

import cv2

from ..errors import InputError


def read_gray(path: str | Path):
    """A uint8 (H, W) gray image from a PNG (or any cv2-readable file); InputError if not."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"cannot read the image {path}")
    return img


class DirectorySource:
    """Each new ``NAME-left.png`` / ``NAME-right.png`` pair in a directory, once, in name order.

    A pair whose file does not decode yet (the camera may still be writing it) is tried again
    on the next polls, pairs after it served meanwhile, until it decodes or ``retry_s`` has
    passed since its first failure; then it is reported once as ``bad_image``.

    Args:
        picker: a Picker (its ``pick`` runs on each pair).
        images_dir: the directory the camera (or ``binjax synth bin``) writes into.
        replay: take the capture time as the moment a pair is read (recorded images);
            otherwise the left file's modification time.
        retry_s: how long an undecodable pair is retried before it is reported (s).
    """

    def __init__(self, picker, images_dir, *, replay: bool = False, retry_s: float = 2.0):
        self.picker = picker
        self.dir = Path(images_dir)
        if not self.dir.is_dir():
            raise InputError(f"--images {self.dir} is not a directory")
        self.replay = replay
        self.retry_s = float(retry_s)
        self.seen: set[str] = set()
        self.failing: dict[str, float] = {}  # frame -> time.monotonic() of its first failure

    def skip(self, frames) -> None:
        """Never serve these frame names (already handled before a restart)."""
        self.seen |= set(frames)

    def next_pick(self) -> dict | None:
        """The next pair's pick record (see ``PickService``), or None when none is ready."""
        for left in sorted(self.dir.glob("*-left.png")):
            frame = left.name[: -len("-left.png")]
            right = left.with_name(f"{frame}-right.png")
            if frame in self.seen or not right.exists():
                continue
            try:
                t = time.time() if self.replay else left.stat().st_mtime
                images = read_gray(left), read_gray(right)
            except (InputError, OSError) as err:
                now = time.monotonic()
                t0 = self.failing.setdefault(frame, now)
                if now - t0 < self.retry_s:
                    continue  # perhaps still being written: try again on the next poll
                self.seen.add(frame)
                del self.failing[frame]
                return {"ok": False, "reason": f"bad_image: {err}", "frame": frame}
            self.seen.add(frame)
            self.failing.pop(frame, None)
            try:
                rec = self.picker.pick(*images, capture_time=t)
            except InputError as err:  # decoded, but unusable (size, type): no retry
                return {"ok": False, "reason": f"bad_image: {err}", "frame": frame}
            rec["frame"] = frame
            return rec
        return None


# -- the --state journal -----------------------------------------------------------------
