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

    Args:
        picker: a Picker (its ``pick`` runs on each pair).
        images_dir: the directory the camera (or ``binjax synth bin``) writes into.
        replay: take the capture time as the moment a pair is read (recorded images);
            otherwise the left file's modification time.
    """

    def __init__(self, picker, images_dir, *, replay: bool = False):
        self.picker = picker
        self.dir = Path(images_dir)
        if not self.dir.is_dir():
            raise InputError(f"--images {self.dir} is not a directory")
        self.replay = replay
        self.seen: set[str] = set()

    def skip(self, frames) -> None:
        """Never serve these frame names (already handled before a restart)."""
        self.seen |= set(frames)

    def next_pick(self) -> dict | None:
        """The next pair's pick record (see ``PickService``), or None when none is new."""
        for left in sorted(self.dir.glob("*-left.png")):
            frame = left.name[: -len("-left.png")]
            right = left.with_name(f"{frame}-right.png")
            if frame in self.seen or not right.exists():
                continue
            self.seen.add(frame)
            t = time.time() if self.replay else left.stat().st_mtime
            try:
                rec = self.picker.pick(read_gray(left), read_gray(right), capture_time=t)
            except InputError as err:
                return {"ok": False, "reason": f"bad_image: {err}", "frame": frame}
            rec["frame"] = frame
            return rec
        return None
