"""The Hema pipeline's JSON config (papers 000 / 001): schema, defaults, presets, checks.

numpy only: the runtime (``binjax.runtime``) and the JAX library (``binjax.depth``) both
validate with these functions.

Config keys (plain JSON types; ``normalize_config`` fills defaults and rejects unknown keys):

- ``threshold``: ``"atot"`` (the papers) or ``"otsu"`` (their comparison).
- ``combine``: ``"min"`` (paper 000) or ``"max"`` (paper 001) of the two images' levels.
- ``resize``: ``[width, height]`` of the processed image (``[128, 96]``; an integer divisor of
  the input size) or ``null`` (no resize).
- ``interpolation``: ``"area"`` only: ``cv2.INTER_AREA`` = plain block means, rounded to uint8.
- ``gaussian``: ``{"ksize": 5, "sigma": 1.0, "mask": "all" | "above_mean"}`` or ``null``:
  paper 001's masked regional filter (Gaussian where the mask is 1, original elsewhere), in
  float64, ``BORDER_REFLECT_101``, then rounded half-to-even to uint8 gray levels. ``mask``:
  every pixel, or the pixels brighter than the image's mean (the objects).
- ``blob_only``: ``true``: unify only the largest blob of each image; ``false``: the whole
  binarised masks.
- ``unify``: ``"union"``: the binary union of the two masks, as 0 / 255; ``"sum"``: the
  saturating sum (``cv2.add`` / MATLAB ``imadd``) of the two masked gray images.
- ``canny``: ``[low, high]`` hysteresis thresholds of ``cv2.Canny`` (aperture 3, L1 norm).
- ``n_features``: number of singular values kept (10), largest first, zero-padded.
- ``drop_below``: singular values below this are set to 0 (001: 1.0; 000 drops only values
  "close to zero": 1e-6). The edge image is 0 / 1 (MATLAB's logical ``edge``).
- ``feature_scale``: ``[[min_1..min_n], [max_1..max_n]]`` mapping each feature linearly onto
  [-1, 1] (the bipolar sigmoid's range; a feature with max == min maps to 0), or ``null``.
- ``z_scale``: ``[z_min_m, z_max_m]``: the net's output ``y`` in
  ``[-target_range, target_range]`` maps linearly onto this depth range (m).
- ``target_range``: 0.8: depths are trained as bipolar targets in [-0.8, 0.8], away from the
  sigmoid's asymptotes.

Weights: ``{"W1": (H, n_features + 1), "W2": (1, H + 1)}`` float arrays; the last column of
each multiplies the bias input 1.0. Both layers use the bipolar sigmoid
``f(x) = 2 / (1 + exp(-x)) - 1``.
"""

import copy
import math

import numpy as np

from ..errors import InputError

LEVELS = 256

DEFAULT_CONFIG: dict = {
    "threshold": "atot",
    "combine": "max",
    "resize": [128, 96],
    "interpolation": "area",
    "gaussian": {"ksize": 5, "sigma": 1.0, "mask": "all"},
    "blob_only": True,
    "unify": "union",
    "canny": [100, 200],
    "n_features": 10,
    "drop_below": 1.0,
    "feature_scale": None,
    "z_scale": [0.3, 0.5],
    "target_range": 0.8,
}

PRESETS: dict[str, dict] = {
    # paper 000 (Cobra 600): T = min, singular values "close to zero" dropped
    "cobra": {"combine": "min", "drop_below": 1e-6},
    # paper 001 (SCARA): T = max, masked Gaussian, singular values below 1 dropped
    "scara": {"combine": "max", "drop_below": 1.0},
}


def _fail(key, value, what):
    raise InputError(f"config[{key!r}] = {value!r}: expected {what}")


def normalize_config(config: dict | str | None) -> dict:
    """Fill defaults into a pipeline config and validate it (the JSON keys of this module).

    Args:
        config: a dict of overrides, a preset name (``"cobra"`` = 000, ``"scara"`` = 001), a
            dict with ``"preset"`` plus overrides, or None (defaults).

    Returns:
        A new dict with every key of ``DEFAULT_CONFIG`` (plain JSON types).
    """
    if config is None:
        config = {}
    if isinstance(config, str):
        config = {"preset": config}
    if not isinstance(config, dict):
        raise InputError(f"config must be a dict or a preset name, got {type(config).__name__}")
    config = dict(config)
    out = copy.deepcopy(DEFAULT_CONFIG)
    preset = config.pop("preset", None)
    if preset is not None:
        if preset not in PRESETS:
            _fail("preset", preset, f"one of {sorted(PRESETS)}")
        out.update(copy.deepcopy(PRESETS[preset]))
    unknown = set(config) - set(DEFAULT_CONFIG)
    if unknown:
        raise InputError(f"unknown config keys {sorted(unknown)}; known: {sorted(DEFAULT_CONFIG)}")
    out.update(copy.deepcopy(config))
    if out["threshold"] not in ("atot", "otsu"):
        _fail("threshold", out["threshold"], "'atot' or 'otsu'")
    if out["combine"] not in ("min", "max"):
        _fail("combine", out["combine"], "'min' (paper 000) or 'max' (paper 001)")
    if out["resize"] is not None:
        r = out["resize"]
        if len(r) != 2 or any(int(v) != v or v <= 0 for v in r):
            _fail("resize", r, "[width, height] positive integers, or null")
        out["resize"] = [int(r[0]), int(r[1])]
    if out["interpolation"] != "area":
        _fail("interpolation", out["interpolation"], "'area' (cv2.INTER_AREA block means)")
    g = out["gaussian"]
    if g is not None:
        g = {"ksize": 5, "sigma": 1.0, "mask": "all", **g}
        if set(g) != {"ksize", "sigma", "mask"}:
            _fail("gaussian", g, "{'ksize', 'sigma', 'mask'} or null")
        if int(g["ksize"]) != g["ksize"] or g["ksize"] < 1 or g["ksize"] % 2 == 0:
            _fail("gaussian", g, "an odd positive ksize")
        if not float(g["sigma"]) > 0:
            _fail("gaussian", g, "sigma > 0 (px)")
        if g["mask"] not in ("all", "above_mean"):
            _fail("gaussian", g, "mask 'all' or 'above_mean'")
        out["gaussian"] = {"ksize": int(g["ksize"]), "sigma": float(g["sigma"]), "mask": g["mask"]}
    if out["unify"] not in ("union", "sum"):
        _fail("unify", out["unify"], "'union' or 'sum'")
    out["blob_only"] = bool(out["blob_only"])
    c = out["canny"]
    if len(c) != 2 or not 0 <= c[0] <= c[1]:
        _fail("canny", c, "[low, high] with 0 <= low <= high")
    out["canny"] = [float(c[0]), float(c[1])]
    if int(out["n_features"]) != out["n_features"] or out["n_features"] < 1:
        _fail("n_features", out["n_features"], "a positive integer")
    out["n_features"] = int(out["n_features"])
    out["drop_below"] = float(out["drop_below"])
    n = out["n_features"]
    if out["feature_scale"] is not None:
        fs = np.asarray(out["feature_scale"], dtype=np.float64)
        if fs.shape != (2, n) or not np.all(np.isfinite(fs)) or np.any(fs[1] < fs[0]):
            _fail("feature_scale", out["feature_scale"], f"[[min] * {n}, [max] * {n}], max >= min")
        out["feature_scale"] = fs.tolist()
    z = out["z_scale"]
    if len(z) != 2 or not (math.isfinite(z[0]) and math.isfinite(z[1])) or not z[1] > z[0]:
        _fail("z_scale", z, "[z_min_m, z_max_m] with z_max > z_min")
    out["z_scale"] = [float(z[0]), float(z[1])]
    if not 0 < float(out["target_range"]) <= 1:
        _fail("target_range", out["target_range"], "a number in (0, 1]")
    out["target_range"] = float(out["target_range"])
    return out


def check_weights_np(weights: dict, n_features: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate the MLP weights dict; returns (W1 (H, n + 1), W2 (1, H + 1)) float64."""
    if not isinstance(weights, dict) or "W1" not in weights or "W2" not in weights:
        raise InputError("weights must be a dict with 'W1' (H, n_features + 1) and 'W2' (1, H + 1)")
    W1 = np.asarray(weights["W1"], dtype=np.float64)
    W2 = np.asarray(weights["W2"], dtype=np.float64)
    if W1.ndim != 2 or W1.shape[1] != n_features + 1:
        raise InputError(f"weights['W1'] must be (H, {n_features + 1}), got {W1.shape}")
    if W2.shape != (1, W1.shape[0] + 1):
        raise InputError(f"weights['W2'] must be (1, {W1.shape[0] + 1}), got {W2.shape}")
    if not (np.all(np.isfinite(W1)) and np.all(np.isfinite(W2))):
        raise InputError("the MLP weights contain NaN or inf; retrain the network")
    return W1, W2
