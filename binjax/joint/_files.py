"""The joint fit's inputs from files: a robot capture, bench views, bin poses, touch-offs.

Formats (``docs/joint.md``):
    captures DIR: ``NNNN-left.png``, ``NNNN-right.png``, ``NNNN-flange.txt`` per view (the
        target seen by both cameras at robot pose ``T_base_flange``, matrix4x4, m), as
        ``binjax synth calib`` writes them;
    bench DIR (optional): ``NNNN-left.png``, ``NNNN-right.png``: the same target off the
        robot (a SCARA cannot tilt it: these views fix the focal lengths);
    bins DIR (eye-in-hand): ``NNNN-flange.txt``: the flange pose of bin image NNNN;
    touch-off CSV: ``bin,x_base_m,y_base_m,z_base_m,u_cam0,v_cam0,u_cam1,v_cam1``, one row
        per touched point: the bin image number, the point the robot measured (base frame,
        m) and where it lies in each camera's image of that bin (px, (0, 0) the centre of the
        top-left pixel; empty or ``nan`` where not located). ``#`` lines are comments.
"""

import csv
import glob
import math
from pathlib import Path

import numpy as np

from ..calib import detect_views, pair_images_poses
from ..errors import InputError
from ..io import read_robot_poses
from ._fit import JointData

#: the touch-off CSV's columns, in order
TOUCH_COLUMNS = ("bin", "x_base_m", "y_base_m", "z_base_m", "u_cam0", "v_cam0", "u_cam1", "v_cam1")


def read_stereo_views(
    target, patterns: list[str], poses: str, *, pose_format: str, progress: bool = True
) -> tuple:
    """Detect ``target`` in every camera's images and pair the views with robot poses.

    Args:
        target: a ``binjax.targets.Target``; patterns: one glob per camera (views pair by
            what the wildcards matched, ``binjax.calib.detect_views``); poses: a glob of pose
            files (or one file), ``pose_format`` one of ``binjax.io.POSE_FORMATS``; a view
            pairs with the pose whose file carries camera 0's image number
            (``binjax.calib.pair_images_poses``).

    Returns:
        (q (n_cams, n, n_points, 2), seen (n_cams, n, n_points), imagersizes, view names
        (camera 0's files), T_base_flange (n, 4, 4), failed_images), views in number order.
    """
    q, seen, sizes, names, failed = detect_views(target, patterns, progress=progress)
    files = sorted(Path(p) for p in glob.glob(poses))
    if not files:
        raise InputError(f"no pose files match {poses!r}; check the path and the quoting")
    numbers, T = read_robot_poses(files if len(files) > 1 else files[0], fmt=pose_format)
    paired, T, _ = pair_images_poses([Path(n) for n in names], numbers, T)
    idx = [names.index(p.name) for p in paired]
    return q[:, idx], seen[:, idx], sizes, [names[i] for i in idx], T, failed


def _bin_poses(d: Path, numbers: list[int]) -> np.ndarray:
    """(len(numbers), 4, 4) ``T_base_flange`` from ``d/NNNN-flange.txt``, in that order."""
    files = sorted(d.glob("*-flange.txt"))
    if not files:
        raise InputError(f"--bins {d} has no NNNN-flange.txt robot poses (matrix4x4, m)")
    nums, T = read_robot_poses(files, fmt="matrix4x4")
    by = dict(zip(nums, T, strict=True))
    missing = [n for n in numbers if n not in by]
    if missing:
        raise InputError(
            f"--bins {d}: no robot pose for bin(s) {missing}: give {missing[0]:04d}-flange.txt"
        )
    return np.stack([by[n] for n in numbers])


def read_touch_offs(path: str | Path) -> dict:
    """Read a touch-off CSV (module docstring).

    Returns:
        dict: ``bin`` (n,) int bin image numbers, ``X`` (n, 3) base frame (m), ``u`` (2, n, 2)
        pixels per camera and ``seen`` (2, n) (1 where given).

    Raises:
        InputError: a missing file, a header other than ``TOUCH_COLUMNS``, a bad number
            (named with its line), or no rows.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--touch {path}: no such file (a touch-off CSV, docs/joint.md)")
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    rows = list(csv.reader(lines))
    if not rows or tuple(c.strip() for c in rows[0]) != TOUCH_COLUMNS:
        raise InputError(f"--touch {path}: the first line must be {','.join(TOUCH_COLUMNS)}")
    b, X, u = [], [], []
    for n, row in enumerate(rows[1:], start=2):
        if len(row) != len(TOUCH_COLUMNS):
            raise InputError(f"{path}:{n}: {len(row)} fields; expected {len(TOUCH_COLUMNS)}")
        try:
            b.append(int(row[0]))
            v = [float(c) if c.strip() else math.nan for c in row[1:]]
        except ValueError:
            raise InputError(f"{path}:{n}: not a number in {row}") from None
        if not all(math.isfinite(c) for c in v[:3]):
            raise InputError(f"{path}:{n}: the touched point needs x, y and z (m, base frame)")
        X.append(v[:3])
        u.append([v[3:5], v[5:7]])
    if not X:
        raise InputError(f"--touch {path} holds no touch-offs")
    u = np.asarray(u, np.float64).transpose(1, 0, 2)  # (2, n, 2)
    seen = np.isfinite(u).all(axis=-1).astype(np.float64)
    return {"bin": np.asarray(b), "X": np.asarray(X, np.float64),
            "u": np.where(np.isfinite(u), u, 0.0), "seen": seen}  # fmt: skip


def read_joint_inputs(
    target,
    captures: str | Path,
    touch: str | Path,
    *,
    mode: str,
    bins: str | Path | None = None,
    bench: str | Path | None = None,
    sigma_px: float = 0.3,
    touch_sigma_px: float = 0.2,
    touch_sigma_m: float | tuple = 2e-4,
    pose_sigma: tuple | None = None,
    progress: bool = True,
) -> tuple[JointData, dict]:
    """Detect ``target`` in the capture (and bench) pairs and read the poses and touch-offs.

    Args:
        target: a ``binjax.targets.Target``.
        captures, touch, bins, bench: the folders and file of the module docstring.
        mode: ``"eye-in-hand"`` (the bins' flange poses are then required) or
            ``"eye-to-hand"``.
        sigma_px, touch_sigma_px, touch_sigma_m, pose_sigma: as ``JointData``.

    Returns:
        (data, info): ``info`` has ``views`` / ``bench_views`` (the names used),
        ``failed_images`` (name, camera, reason) and ``bins`` (the bin numbers, in index
        order).

    Raises:
        InputError: missing folders or files, unpaired views, poses missing for a view or a
            bin, a bad touch-off file; nothing is fitted then.
    """
    captures = Path(captures)
    if not captures.is_dir():
        raise InputError(f"--captures {captures} is not a directory")
    q, seen, sizes, names, T, failed = read_stereo_views(
        target, [str(captures / "*-left.png"), str(captures / "*-right.png")],
        str(captures / "*-flange.txt"), pose_format="matrix4x4", progress=progress,
    )  # fmt: skip
    bq = bs = None
    bench_names = []
    if bench is not None:
        bench = Path(bench)
        if not bench.is_dir():
            raise InputError(f"--bench {bench} is not a directory")
        bq, bs, bsizes, bench_names, bfailed = detect_views(
            target, [str(bench / "*-left.png"), str(bench / "*-right.png")], progress=progress
        )
        failed += bfailed
        if list(bsizes) != list(sizes):
            raise InputError(
                f"the bench images are {bsizes}, the captures {sizes}: the same rig must take both"
            )
    t = read_touch_offs(touch)
    numbers = sorted(set(t["bin"].tolist()))
    T_bin = None
    if mode == "eye-in-hand":
        if bins is None:
            raise InputError(
                "eye-in-hand: the bin images were taken at robot poses: give --bins DIR with"
                " NNNN-flange.txt for every bin number in the touch-off file"
            )
        T_bin = _bin_poses(Path(bins), numbers)
    index = {n: i for i, n in enumerate(numbers)}
    data = JointData(
        q=q, seen=seen, p_target=np.asarray(target.points, np.float64), T_base_flange=T,
        imagersizes=tuple(tuple(s) for s in sizes), touch_base=t["X"], touch_q=t["u"],
        touch_seen=t["seen"], touch_bin=np.array([index[b] for b in t["bin"]], np.int32),
        T_base_flange_bin=T_bin, bench_q=bq, bench_seen=bs, sigma_px=sigma_px,
        touch_sigma_px=touch_sigma_px, touch_sigma_m=touch_sigma_m, pose_sigma=pose_sigma,
    )  # fmt: skip
    info = {"views": names, "bench_views": bench_names, "failed_images": failed,
            "bins": numbers}  # fmt: skip
    return data, info
