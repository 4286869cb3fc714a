"""Shared helpers of the benchmark scripts: real corners, OpenCV reference, timing, tables."""

import statistics
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
REALDATA = REPO.parent / "shared" / "realdata" / "opencv_stereo_chessboard"
TARGET = "chessboard_9x6_25mm"
LENSMODEL = "opencv5"  # OpenCV's default 5-coefficient model: k1 k2 p1 p2 k3


def real_corners():
    """Detect the chessboard once in the 13 OpenCV stereo pairs.

    Returns:
        (q, seen, p_target, imagersizes): (2, 13, 54, 2), (2, 13, 54), (54, 3), [(w, h)] * 2.
    """
    from binjax.calib import detect_views
    from binjax.targets import load_target

    if not REALDATA.is_dir():
        raise SystemExit(f"real data not found: {REALDATA}")
    target = load_target(TARGET)
    patterns = [str(REALDATA / "left*.jpg"), str(REALDATA / "right*.jpg")]
    q, seen, sizes, _, failed = detect_views(target, patterns, progress=False)
    if failed:
        raise SystemExit(f"detection failed on some images: {failed}")
    return q, seen, np.asarray(target.points, dtype=np.float64), [tuple(s) for s in sizes]


def opencv_stereo(q, weight, p_target, imagersizes, times: dict | None = None):
    """OpenCV's own pipeline on the same corners: calibrateCamera per camera, then
    stereoCalibrate with flags=0 (intrinsics refined jointly), default criteria.

    Only points seen in both cameras of a view are used (stereoCalibrate takes one object
    point list per view). ``times`` (optional) collects the two stages' seconds.

    Returns:
        (rms_stereo, K0, D0, K1, D1, R, T, rms_cam0, rms_cam1); rms in OpenCV's convention,
        sqrt(mean over observations of dx^2 + dy^2).
    """
    both = (weight[0] > 0) & (weight[1] > 0)
    obj, img0, img1 = [], [], []
    for v in range(both.shape[0]):
        m = both[v]
        obj.append(p_target[m].astype(np.float32)[:, None])
        img0.append(q[0, v][m].astype(np.float32)[:, None])
        img1.append(q[1, v][m].astype(np.float32)[:, None])
    t0 = time.perf_counter()
    r0, K0, D0, _, _ = cv2.calibrateCamera(obj, img0, tuple(imagersizes[0]), None, None)
    r1, K1, D1, _, _ = cv2.calibrateCamera(obj, img1, tuple(imagersizes[1]), None, None)
    t1 = time.perf_counter()
    rms, K0, D0, K1, D1, R, T, _, _ = cv2.stereoCalibrate(
        obj, img0, img1, K0, D0, K1, D1, tuple(imagersizes[0]), flags=0
    )
    if times is not None:
        times.setdefault("calibrateCamera", []).append(t1 - t0)
        times.setdefault("stereoCalibrate", []).append(time.perf_counter() - t1)
    return rms, K0, D0, K1, D1, R, T, r0, r1


def rms_opencv(errors, weight) -> float:
    """sqrt(mean over used observations of dx^2 + dy^2), px (OpenCV's convention)."""
    errors, weight = np.asarray(errors), np.asarray(weight)
    return float(np.sqrt(((errors**2).sum(-1) * weight).sum() / weight.sum()))


def interleaved(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """Time each function ``repeats`` times, round-robin so load spikes hit all of them."""
    out = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            out[name].append(time.perf_counter() - t0)
    return out


def stats(ts: list[float]) -> tuple[float, float]:
    """(min, median) of a list of timings."""
    return min(ts), statistics.median(ts)


def table(rows: list[tuple], header: tuple) -> str:
    """A plain fixed-width text table."""
    cells = [tuple(str(c) for c in header)] + [tuple(str(c) for c in r) for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def ms(t: float) -> str:
    return f"{1e3 * t:.1f} ms"
