"""Where the server's picks come from: stereo pairs appearing in a directory."""

import time
from pathlib import Path

import cv2

from ..errors import InputError


def read_gray(path: str | Path):
    """A uint8 (H, W) gray image from a PNG (or any cv2-readable file); InputError if not."""
    return read_image(path)


def read_image(path: str | Path, *, colour: bool = False):
    """A uint8 image from a PNG (or any cv2-readable file): (H, W) gray, or (H, W, 3) BGR
    with ``colour``; InputError if it cannot be read."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"cannot read the image {path}")
    return img


class DirectorySource:
    """Each new ``NAME-left.png`` / ``NAME-right.png`` pair in a directory, once, in name order.

    Images are read gray, or BGR colour where the bundle's pipeline takes colour
    (``Picker.colour``). A pair with several picks (the ``sorting`` kind) serves them one per
    request, in the pipeline's order, before the next pair is read.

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
        self.queue: list[dict] = []  # the last pair's picks not yet served

    def skip(self, frames) -> None:
        """Never serve these frame names (already handled before a restart)."""
        self.seen |= set(frames)

    def next_pick(self) -> dict | None:
        """The next pick record (see ``PickService``), or None when none is ready: the
        queued picks of the last pair first (a pipeline that picks several objects of one
        pair, ``Picker.pick_all``), then the next pair's."""
        if self.queue:
            return self.queue.pop(0)
        for left in sorted(self.dir.glob("*-left.png")):
            frame = left.name[: -len("-left.png")]
            right = left.with_name(f"{frame}-right.png")
            if frame in self.seen or not right.exists():
                continue
            try:
                t = time.time() if self.replay else left.stat().st_mtime
                colour = getattr(self.picker, "colour", False)
                images = read_image(left, colour=colour), read_image(right, colour=colour)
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
                if hasattr(self.picker, "pick_all"):
                    recs = self.picker.pick_all(*images, capture_time=t)
                else:  # a picker with pick() alone (one pick a pair)
                    recs = [self.picker.pick(*images, capture_time=t)]
            except InputError as err:  # decoded, but unusable (size, type): no retry
                return {"ok": False, "reason": f"bad_image: {err}", "frame": frame}
            for rec in recs:
                rec["frame"] = frame
            self.queue.extend(recs[1:])
            return recs[0]
        return None


# -- the --state journal -----------------------------------------------------------------
