"""The whole Hema et al. pipeline in JAX: pair -> topmost blob -> unified image -> features -> z.

``hema_pipeline`` is jit / vmap-able (cv2.Canny runs on the host through ``pure_callback``);
``hema_locate`` is the host-side dict API, the twin of
``binjax.runtime._hema_np.hema_locate_np`` (same config and weights dicts, same numbers).
"""

import dataclasses
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike

from ..base import check_weights_np, normalize_config
from ..errors import InputError
from ..segment import (
    above_mean_mask,
    atot_level,
    check_pair,
    combine_levels,
    largest_blob,
    masked_gaussian,
    otsu_level,
    resize_area,
    to_full_resolution,
    to_gray_levels,
)
from ._features import canny, scale_features, svd_features, target_to_z, unify
from ._mlp import MLPParams, mlp_forward

REASONS = {
    0: None,
    1: "no pixel of the left image is above the threshold",
    2: "no pixel of the right image is above the threshold",
    3: "every pixel of the left image is above the threshold (over-exposed or uniform image)",
    4: "every pixel of the right image is above the threshold (over-exposed or uniform image)",
}


@dataclasses.dataclass(frozen=True)
class HemaConfig:
    """Static (hashable) pipeline settings; build it with ``hema_config`` from the JSON config
    of ``binjax.runtime._hema_np`` (that module's docstring lists the keys)."""

    threshold: str
    combine: str
    resize: tuple[int, int] | None
    gaussian: tuple[int, float, str] | None
    blob_only: bool
    unify: str
    canny: tuple[float, float]
    n_features: int
    drop_below: float
    feature_scale: tuple[tuple[float, ...], tuple[float, ...]] | None
    z_scale: tuple[float, float]
    target_range: float


def hema_config(config: dict | str | None) -> HemaConfig:
    """The JSON pipeline config (dict, preset name ``"cobra"`` / ``"scara"``, or None for the
    defaults) -> the static ``HemaConfig``. The JSON keys, defaults and validation live in one
    place, ``binjax.base.normalize_config``; this is the only mapping to JAX.

    Returns:
        HemaConfig. InputError for unknown keys or bad values.
    """
    c = normalize_config(config)
    g = c["gaussian"]
    fs = c["feature_scale"]
    return HemaConfig(
        threshold=c["threshold"],
        combine=c["combine"],
        resize=None if c["resize"] is None else (c["resize"][0], c["resize"][1]),
        gaussian=None if g is None else (g["ksize"], g["sigma"], g["mask"]),
        blob_only=c["blob_only"],
        unify=c["unify"],
        canny=(c["canny"][0], c["canny"][1]),
        n_features=c["n_features"],
        drop_below=c["drop_below"],
        feature_scale=None if fs is None else (tuple(fs[0]), tuple(fs[1])),
        z_scale=(c["z_scale"][0], c["z_scale"][1]),
        target_range=c["target_range"],
    )


def weights_to_params(weights: dict, *, n_features: int = 10) -> MLPParams:
    """The runtime's weights dict ``{"W1": (H, n + 1), "W2": (1, H + 1)}`` -> MLPParams.

    InputError for wrong shapes or non-finite values."""
    W1, W2 = check_weights_np(weights, n_features)
    return MLPParams(W1=jnp.asarray(W1), W2=jnp.asarray(W2))


def params_to_weights(params: MLPParams) -> dict:
    """MLPParams -> the runtime's weights dict of numpy float64 arrays (``"W1"``, ``"W2"``)."""
    return {"W1": np.asarray(params.W1, np.float64), "W2": np.asarray(params.W2, np.float64)}


class HemaOutput(eqx.Module):
    """``hema_pipeline``'s arrays (batched under vmap).

    Fields:
        found: () bool. reason: () int32 code, 0 ok (``REASONS`` in this module).
        centroid_px: (2,) float64 ``(x, y)`` in full-size left-image pixels (0 when not found).
        z_m: () float64 camera-0 depth (m) from the net (0 when not found).
        blob_area_px: () int32 in processed-image pixels. n_blobs: () int32 (left image).
        angle_rad: () float64 blob major-axis angle. features: (n,) float64 singular values.
        threshold: () float64 gray level T.
        mask_left, mask_right: (h, w) bool, processed-image size (``cfg.resize`` as (w, h),
            else the input's): the largest blob of ``gray > T`` in each processed image, the
            blobs the pipeline chose (all False where that image has none; not gated by
            ``found``; with ``blob_only`` False the unified image uses the whole masks).
        centroid_right_px: (2,) float64 ``(x, y)`` of the right blob's centroid in full-size
            right-image (camera 1) pixels (0 when not found).
    """

    found: Array
    reason: Array
    centroid_px: Array
    z_m: Array
    blob_area_px: Array
    n_blobs: Array
    angle_rad: Array
    features: Array
    threshold: Array
    mask_left: Array
    mask_right: Array
    centroid_right_px: Array


def preprocess(img: Array, *, cfg: HemaConfig) -> Array:
    """Resize (INTER_AREA block means) then the masked Gaussian, rounded to uint8 levels.

    Args:
        img: (H, W) uint8. cfg: HemaConfig.

    Returns:
        (h, w) uint8 processed image. jit / vmap.
    """
    out = img if cfg.resize is None else resize_area(img, size=cfg.resize)
    if cfg.gaussian is not None:
        ksize, sigma, mask_kind = cfg.gaussian
        mask = jnp.ones(out.shape, bool) if mask_kind == "all" else above_mean_mask(out)
        out = to_gray_levels(masked_gaussian(out, mask, ksize=ksize, sigma=sigma))
    return out


def _level(img, cfg):
    return atot_level(img) if cfg.threshold == "atot" else otsu_level(img)


@functools.partial(jax.jit, static_argnames="cfg")
def _pipeline(left, right, params, cfg):
    pl, pr = preprocess(left, cfg=cfg), preprocess(right, cfg=cfg)
    T = combine_levels(_level(pl, cfg), _level(pr, cfg), combine=cfg.combine)
    ml, mr = pl > T, pr > T
    bl, br = largest_blob(ml), largest_blob(mr)
    ul, ur = (bl.mask, br.mask) if cfg.blob_only else (ml, mr)
    u = unify(ul, ur, pl, pr, mode=cfg.unify)
    edges = canny(u, low=cfg.canny[0], high=cfg.canny[1])
    feats = svd_features(edges, n_features=cfg.n_features, drop_below=cfg.drop_below)
    xs = feats if cfg.feature_scale is None else scale_features(feats, jnp.array(cfg.feature_scale))
    y = mlp_forward(params, xs)[0]
    z = target_to_z(y, z_scale=cfg.z_scale, target_range=cfg.target_range)
    codes = jnp.array([~bl.found, ~br.found, jnp.all(ml), jnp.all(mr)])
    reason = jnp.where(jnp.any(codes), jnp.argmax(codes) + 1, 0).astype(jnp.int32)
    found = reason == 0
    h, w = left.shape
    small = (w, h) if cfg.resize is None else cfg.resize
    c = to_full_resolution(bl.centroid, small_size=small, full_size=(w, h))
    cr = to_full_resolution(br.centroid, small_size=small, full_size=(w, h))
    return HemaOutput(
        found=found,
        reason=reason,
        centroid_px=jnp.where(found, c, 0.0),
        z_m=jnp.where(found, z, 0.0),
        blob_area_px=bl.area,
        n_blobs=bl.n_blobs,
        angle_rad=bl.angle,
        features=jnp.where(found, feats, 0.0),
        threshold=T,
        mask_left=bl.mask,
        mask_right=br.mask,
        centroid_right_px=jnp.where(found, cr, 0.0),
    )


def hema_pipeline(
    left: ArrayLike, right: ArrayLike, params: MLPParams, *, cfg: HemaConfig
) -> HemaOutput:
    """Topmost object of a stereo pair: threshold, blob, unified-image features, MLP depth.

    Steps (papers 000 / 001): ``preprocess`` both images; ATOT (or Otsu) threshold of the
    pair, min / max combined; ``gray > T``; the largest blob of each image (left = reference:
    centroid, area, count, axis; both blobs' masks and the right blob's centroid are returned
    too); ``unify`` the pair; ``canny``; ``svd_features``; scale; ``mlp_forward``; back to
    metres.

    Args:
        left, right: (H, W) uint8 images of one size (cameras 0 and 1).
        params: MLPParams (``weights_to_params`` for the runtime's dict).
        cfg: HemaConfig (static; ``hema_config``).

    Returns:
        HemaOutput (no NaN; ``found`` False with a reason code when no object). jit (cfg
        static) / vmap over stacked pairs and weights.
    """
    check_pair(left, right)
    if params.W1.shape[-1] != cfg.n_features + 1:
        raise InputError(f"W1 must have {cfg.n_features + 1} columns, got {params.W1.shape}")
    return _pipeline(jnp.asarray(left), jnp.asarray(right), params, cfg)


def hema_locate(left: np.ndarray, right: np.ndarray, *, config: dict, weights: dict) -> dict:
    """The JAX twin of ``binjax.runtime._hema_np.hema_locate_np``: same arguments, same dict.

    Args:
        left, right: (H, W) uint8 gray images (camera 0 = left is the reference).
        config: JSON pipeline config (see ``binjax.runtime._hema_np``).
        weights: ``{"W1": (H, n + 1), "W2": (1, H + 1)}``.

    Returns:
        {"found", "reason", "centroid_px" [x, y] full-size left pixels or None, "z_m" (m)
        or None, "blob_area_px", "n_blobs", "angle_rad", "features", "threshold"}; never NaN.
    """
    cfg = hema_config(config)
    check_pair(left, right)
    params = weights_to_params(weights, n_features=cfg.n_features)
    o = jax.device_get(hema_pipeline(left, right, params, cfg=cfg))
    T = float(o.threshold)
    found = bool(o.found)
    reason = REASONS[int(o.reason)]
    return {
        "found": found,
        "reason": None if reason is None else f"{reason} T = {T:.3f}",
        "centroid_px": [float(v) for v in o.centroid_px] if found else None,
        "z_m": float(o.z_m) if found else None,
        "blob_area_px": int(o.blob_area_px),
        "n_blobs": int(o.n_blobs),
        "angle_rad": float(o.angle_rad),
        "features": [float(v) for v in o.features],
        "threshold": T,
    }
