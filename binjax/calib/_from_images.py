"""Calibration from image files: pair views across cameras, detect, calibrate, write OUTDIR."""

import glob
import re
from pathlib import Path

import numpy as np

from ..detect import Detection, detect_images
from ..errors import InputError
from ..targets import Target
from ._calibrate import Calibration, calibrate, min_views


def _wildcard_regex(pattern: str) -> re.Pattern:
    """A regex whose groups capture what each wildcard of a glob pattern matched."""
    out = []
    for ch in pattern:
        out.append({"*": "(.*)", "?": "(.)"}.get(ch, re.escape(ch)))
    return re.compile("".join(out) + r"\Z")


def pair_views(patterns: list[str]) -> tuple[list[str], list[list[Path]], list[dict]]:
    """Views that every camera has, paired by the part of the name the wildcards matched.

    As ``mrcal-calibrate-cameras`` does: ``left*.jpg`` and ``right*.jpg`` pair ``left03.jpg``
    with ``right03.jpg``. Images present for only some cameras are reported, not used.

    Returns:
        (view_keys, paths per camera per view, failed_images entries).
    """
    per_camera = []
    for pattern in patterns:
        files = sorted(glob.glob(pattern))
        if not files:
            raise InputError(f"no images match {pattern!r}; check the path and the quoting")
        rx = _wildcard_regex(pattern)
        keyed = {}
        for f in files:
            m = rx.match(f)
            keyed["/".join(m.groups()) if m else f] = Path(f)
        per_camera.append(keyed)
    common = sorted(set.intersection(*(set(k) for k in per_camera)))
    if not common:
        raise InputError(
            "the camera image sets do not pair: no wildcard match is shared by every"
            f" --images pattern ({', '.join(repr(p) for p in patterns)}); name each view's"
            " images alike, e.g. left03.jpg / right03.jpg"
        )
    failed = [
        {"name": str(path), "camera": k, "reason": "no image of the same view in every camera"}
        for k, keyed in enumerate(per_camera)
        for key, path in keyed.items()
        if key not in common
    ]
    return common, [[keyed[key] for key in common] for keyed in per_camera], failed


def observations_from_detections(
    detections: list[list[Detection]], target: Target
) -> tuple[np.ndarray, np.ndarray]:
    """(q, seen) arrays, (n_cams, n_views, n_points, 2) and (n_cams, n_views, n_points)."""
    n_cams, n_views, n_points = len(detections), len(detections[0]), len(target.points)
    q = np.zeros((n_cams, n_views, n_points, 2))
    seen = np.zeros((n_cams, n_views, n_points))
    for k, per_view in enumerate(detections):
        for v, d in enumerate(per_view):
            if d.ok:
                q[k, v, d.ids] = d.q
                seen[k, v, d.ids] = 1.0
    return q, seen


def detect_views(
    target: Target, patterns: list[str], *, progress: bool = True
) -> tuple[np.ndarray, np.ndarray, list[tuple[int, int]], list[str], list[dict]]:
    """Pair views across cameras and detect ``target`` in every image.

    Returns:
        (q, seen, imagersizes, view_names, failed_images): arrays as ``calibrate`` takes
        them; failed entries have ``name``, ``camera`` and ``reason``.
    """
    keys, paths, failed = pair_views(patterns)
    detections = [detect_images(p, target, progress=progress) for p in paths]
    imagersizes = []
    for k, per_view in enumerate(detections):
        for path, d in zip(paths[k], per_view, strict=True):
            if not d.ok:
                failed.append({"name": str(path), "camera": k, "reason": d.reason})
        sizes = {d.imagersize for d in per_view if d.imagersize != (0, 0)}
        if not sizes:
            raise InputError(f"none of camera {k}'s images could be read ({patterns[k]!r})")
        if len(sizes) > 1:
            raise InputError(
                f"camera {k}'s images differ in size: {sorted(sizes)}; one camera, one size"
            )
        imagersizes.append(sizes.pop())
    q, seen = observations_from_detections(detections, target)
    return q, seen, imagersizes, [paths[0][v].name for v in range(len(keys))], failed


def calibrate_images(
    target: Target,
    patterns: list[str],
    *,
    lensmodel: str,
    progress: bool = True,
    outlier_sigma: float = 5.0,
) -> tuple[Calibration, list[dict]]:
    """Detect ``target`` in every camera's images (``detect_views``) and calibrate the rig.

    Args:
        target: the calibration target.
        patterns: one glob pattern per camera; views pair by what the wildcards matched.
        lensmodel: the lens model of every camera.

    Returns:
        (calibration, failed_images).
    """
    q, seen, imagersizes, names, failed = detect_views(target, patterns, progress=progress)
    usable = int(((seen.sum(axis=2) > 0).any(axis=0)).sum())
    need = min_views(target.points)  # 3-D targets (circle_cube): one view per camera suffices
    if usable < need:
        reasons = "; ".join(f"{f['name']}: {f['reason']}" for f in failed[:6])
        what = "planar target" if need > 1 else "3-D target"
        raise InputError(
            f"only {usable} usable views (need at least {need} for a {what}); {reasons}"
        )
    cal = calibrate(
        q,
        seen,
        target.points,
        lensmodel=lensmodel,
        imagersizes=imagersizes,
        view_names=names,
        outlier_sigma=outlier_sigma,
    )
    return cal, failed
