"""Hema et al.'s pipeline (papers 000 / 001) in numpy + OpenCV only, for the runtime (no JAX).

The twin of ``binjax.segment`` + ``binjax.depth``: the same numbers within float rounding
(tests/test_hema_np.py). The JSON pipeline config is defined and validated in
``binjax.base`` (``normalize_config``), which ``binjax.depth`` uses too.

Config keys and weights: see ``binjax.base`` (``normalize_config``, ``check_weights_np``).
"""

import math

import cv2
import numpy as np

from ..base import check_weights_np, normalize_config
from ..errors import InputError
from ..vision import atot_level_np, otsu_level_np

_ISOTROPIC = 1e-9  # a blob whose second moments differ by less than this has no axis


def check_pair_np(left, right) -> None:
    """Raise InputError unless left / right are non-empty uint8 (H, W) images of one size."""
    for name, img in (("left", left), ("right", right)):
        if not isinstance(img, np.ndarray) or img.ndim != 2:
            raise InputError(f"{name}: expected a uint8 (H, W) numpy array")
        if img.size == 0:
            raise InputError(f"{name}: the image is empty; pass a real image")
        if img.dtype != np.uint8:
            raise InputError(f"{name}: expected uint8 gray levels, got {img.dtype}")
    if left.shape != right.shape:
        raise InputError(
            f"left and right images differ in size: {left.shape} vs {right.shape};"
            " the stereo pair must come from cameras of the same size"
        )


# ---------------------------------------------------------------- segmentation
def threshold_np(left: np.ndarray, right: np.ndarray, *, method: str, combine: str) -> float:
    """The pair's threshold: ATOT or Otsu level of each image, min or max of the two."""
    f = atot_level_np if method == "atot" else otsu_level_np
    a, b = f(left), f(right)
    return min(a, b) if combine == "min" else max(a, b)


def resize_np(img: np.ndarray, size) -> np.ndarray:
    """``cv2.resize(img, size, interpolation=cv2.INTER_AREA)``, integer factors only."""
    h, w = img.shape
    if w % size[0] or h % size[1]:
        raise InputError(
            f"resize: the image ({w} x {h}) must be an integer multiple of {size[0]} x {size[1]}"
        )
    return cv2.resize(img, (int(size[0]), int(size[1])), interpolation=cv2.INTER_AREA)


def masked_gaussian_np(img: np.ndarray, mask: np.ndarray, *, ksize: int, sigma: float):
    """float64 ``np.where(mask, cv2.GaussianBlur(img, (k, k), sigma), img)``, reflect-101."""
    x = img.astype(np.float64)
    g = cv2.GaussianBlur(x, (ksize, ksize), sigma, borderType=cv2.BORDER_REFLECT_101)
    return np.where(mask, g, x)


def preprocess_np(img: np.ndarray, config: dict) -> np.ndarray:
    """Resize then (optionally) the masked Gaussian, rounded back to uint8 gray levels."""
    out = img if config["resize"] is None else resize_np(img, config["resize"])
    g = config["gaussian"]
    if g is not None:
        if g["mask"] == "all":
            mask = np.ones(out.shape, bool)
        else:
            mask = out.astype(np.int64) * out.size > int(out.astype(np.int64).sum())
        f = masked_gaussian_np(out, mask, ksize=g["ksize"], sigma=g["sigma"])
        out = np.clip(np.rint(f), 0, 255).astype(np.uint8)
    return out


def largest_blob_np(mask: np.ndarray) -> dict:
    """Largest 8-connected component (labels of ``CCL_WU``, raster order; ties: lowest label).

    Returns:
        {"found", "n_blobs", "area", "centroid" [x, y] or None, "angle" rad, "mask"}.
    """
    n, labels, stats, cents = cv2.connectedComponentsWithStatsWithAlgorithm(
        mask.astype(np.uint8), 8, cv2.CV_32S, cv2.CCL_WU
    )
    if n <= 1:
        return {
            "found": False,
            "n_blobs": 0,
            "area": 0,
            "centroid": None,
            "angle": 0.0,
            "mask": np.zeros(mask.shape, bool),
        }
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    sel = labels == k
    m = cv2.moments(sel.astype(np.uint8), binaryImage=True)
    mu20, mu02, mu11 = m["mu20"], m["mu02"], m["mu11"]
    iso = math.hypot(mu20 - mu02, 2 * mu11) <= _ISOTROPIC * (mu20 + mu02)
    angle = 0.0 if iso else 0.5 * math.atan2(2 * mu11, mu20 - mu02)
    return {
        "found": True,
        "n_blobs": n - 1,
        "area": int(stats[k, cv2.CC_STAT_AREA]),
        "centroid": [float(cents[k, 0]), float(cents[k, 1])],
        "angle": float(angle),
        "mask": sel,
    }


# ---------------------------------------------------------------- features and the net
def unify_np(mask_l, mask_r, gray_l, gray_r, *, mode: str) -> np.ndarray:
    """Unified stereo image: union of the masks (0 / 255) or saturating sum of masked grays."""
    if mode == "union":
        return ((mask_l | mask_r) * 255).astype(np.uint8)
    a = np.where(mask_l, gray_l, 0).astype(np.uint8)
    b = np.where(mask_r, gray_r, 0).astype(np.uint8)
    return cv2.add(a, b)


def canny_np(img: np.ndarray, low: float, high: float) -> np.ndarray:
    """``cv2.Canny(img, low, high)`` (aperture 3, L1 gradient) as a 0 / 1 float64 image."""
    return (cv2.Canny(img, low, high) > 0).astype(np.float64)


def svd_features_np(edges: np.ndarray, *, n_features: int, drop_below: float) -> np.ndarray:
    """The ``n_features`` largest singular values of the edge image, zero-padded; values
    below ``drop_below`` set to 0."""
    s = np.linalg.svd(edges, compute_uv=False)
    out = np.zeros(n_features)
    k = min(n_features, s.size)
    out[:k] = s[:k]
    return np.where(out >= drop_below, out, 0.0)


def scale_features_np(x: np.ndarray, feature_scale) -> np.ndarray:
    """Map features onto [-1, 1] with ``[[min], [max]]`` (identity for None)."""
    if feature_scale is None:
        return np.asarray(x, np.float64)
    lo, hi = (np.asarray(v, np.float64) for v in feature_scale)
    span = hi - lo
    return np.where(span > 0, 2.0 * (x - lo) / np.where(span > 0, span, 1.0) - 1.0, 0.0)


def bipolar_sigmoid_np(x):
    """``2 / (1 + exp(-x)) - 1`` (= tanh(x / 2))."""
    return 2.0 / (1.0 + np.exp(-x)) - 1.0


def mlp_forward_np(weights: dict, x: np.ndarray) -> np.ndarray:
    """The 10-H-1 net: ``y = f(W2 [f(W1 [x, 1]), 1])``; x (..., n) -> y (..., 1)."""
    W1 = np.asarray(weights["W1"], np.float64)
    W2 = np.asarray(weights["W2"], np.float64)
    x = np.asarray(x, np.float64)
    ones = np.ones(x.shape[:-1] + (1,))
    h = bipolar_sigmoid_np(np.concatenate([x, ones], -1) @ W1.T)
    return bipolar_sigmoid_np(np.concatenate([h, ones], -1) @ W2.T)


def z_from_output_np(y, z_scale, target_range: float):
    """Net output in [-r, r] -> depth (m) on ``[z_min, z_max]``."""
    z0, z1 = z_scale
    return z0 + (np.asarray(y) / target_range + 1.0) * 0.5 * (z1 - z0)


def hema_locate_np(left: np.ndarray, right: np.ndarray, *, config: dict, weights: dict) -> dict:
    """Locate the topmost object in a stereo pair: centroid (left image), depth, axis angle.

    Args:
        left, right: (H, W) uint8 gray images (camera 0 = left is the reference).
        config: pipeline settings (module docstring; normalised by ``normalize_config``).
        weights: ``{"W1": (H, n + 1), "W2": (1, H + 1)}``.

    Returns:
        {"found", "reason", "centroid_px" [x, y] full-size left pixels, "z_m" camera-0 depth
        (m), "blob_area_px" (processed image pixels), "n_blobs", "angle_rad", "features",
        "threshold"}. When not found, centroid_px and z_m are None and reason says why;
        never NaN. InputError for unusable images, config or weights.
    """
    cfg = normalize_config(config)
    check_pair_np(left, right)
    check_weights_np(weights, cfg["n_features"])
    pl, pr = preprocess_np(left, cfg), preprocess_np(right, cfg)
    T = threshold_np(pl, pr, method=cfg["threshold"], combine=cfg["combine"])
    ml, mr = pl > T, pr > T
    bl, br = largest_blob_np(ml), largest_blob_np(mr)
    out = {
        "found": False,
        "reason": None,
        "centroid_px": None,
        "z_m": None,
        "blob_area_px": bl["area"],
        "n_blobs": bl["n_blobs"],
        "angle_rad": bl["angle"],
        "features": [0.0] * cfg["n_features"],
        "threshold": float(T),
    }
    for bad, why in (
        (not bl["found"], "no pixel of the left image is above the threshold"),
        (not br["found"], "no pixel of the right image is above the threshold"),
        (ml.all(), "every pixel of the left image is above the threshold"),
        (mr.all(), "every pixel of the right image is above the threshold"),
    ):
        if bad:
            if "every" in why:
                why += " (over-exposed or uniform image)"
            out["reason"] = f"{why} T = {T:.3f}"
            return out
    ul, ur = (bl["mask"], br["mask"]) if cfg["blob_only"] else (ml, mr)
    u = unify_np(ul, ur, pl, pr, mode=cfg["unify"])
    edges = canny_np(u, *cfg["canny"])
    feats = svd_features_np(edges, n_features=cfg["n_features"], drop_below=cfg["drop_below"])
    y = mlp_forward_np(weights, scale_features_np(feats, cfg["feature_scale"]))[0]
    z = float(z_from_output_np(y, cfg["z_scale"], cfg["target_range"]))
    h, w = left.shape
    sw, sh = (w, h) if cfg["resize"] is None else cfg["resize"]
    cx, cy = bl["centroid"]
    out.update(
        found=True,
        centroid_px=[(cx + 0.5) * w / sw - 0.5, (cy + 0.5) * h / sh - 0.5],
        z_m=z,
        features=[float(v) for v in feats],
    )
    return out
