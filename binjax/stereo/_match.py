"""Sub-pixel disparity in JAX, and paper 002's masked SIFT matching that uses it.

``binjax.vision`` holds the host side of the matching (OpenCV's SIFT and SGBM, the matching
rules, numpy in and out, no JAX) and ``refine_disparities_np``, the numpy twin of the
refinement; here are the refinement itself in JAX (``refine_disparity``: one match, jit / vmap
/ grad; ``refine_disparities``: a jitted vmap over chunks) and ``match_sift``, the vision
matcher with this refinement.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import ArrayLike, Float, Real

from ..vision import (
    FLAT_STD,
    REFINE_EDGE,
    REFINE_FLAT,
    REFINE_OUTSIDE,
    StereoMatches,
    SubpixelDisparity,
)
from ..vision import match_sift as _match_sift_host


def _ncc(a, aa, blocks):
    # zero-mean NCC of the zero-mean patch ``a`` (sum of squares ``aa``) with (M, k, k) blocks
    b = blocks - jnp.mean(blocks, axis=(1, 2), keepdims=True)
    bb = jnp.sum(b * b, axis=(1, 2))
    ncc = jnp.sum(a[None] * b, axis=(1, 2)) / jnp.sqrt(jnp.maximum(aa * bb, 1e-300))
    return jnp.where(bb > FLAT_STD**2 * a.size, ncc, -1.0)


def _catmull_rom(t):
    # Catmull-Rom (Keys a = -0.5) weights of the taps at floor - 1 .. floor + 2, fraction t
    return (
        (-(t**3) + 2 * t**2 - t) / 2,
        (3 * t**3 - 5 * t**2 + 2) / 2,
        (-3 * t**3 + 4 * t**2 + t) / 2,
        (t**3 - t**2) / 2,
    )


def _blocks(strip, x_first, k):
    # (M, k, k) blocks of the (k, n) strip starting at fractional columns x_first (M,)
    i0 = jnp.floor(x_first).astype(jnp.int32)
    w = _catmull_rom((x_first - i0)[:, None, None])
    cols = i0[:, None] + jnp.arange(k)[None, :]
    n = strip.shape[1]
    return sum(
        wj * jnp.moveaxis(strip[:, jnp.clip(cols + j - 1, 0, n - 1)], 1, 0)
        for j, wj in enumerate(w)
    )


def _parabola(cm, c0, cp):
    den = cm - 2.0 * c0 + cp
    concave = den < 0
    return jnp.where(concave, 0.5 * (cm - cp) / jnp.where(concave, den, -1.0), 0.0), concave


def refine_disparity(
    left: Real[ArrayLike, "H W"],
    right: Real[ArrayLike, "H W"],
    q_left: Float[ArrayLike, " 2"],
    q_right: Float[ArrayLike, " 2"],
    *,
    half_patch: int = 3,
    radius: int = 2,
    passes: int = 4,
) -> SubpixelDisparity:
    """Sub-pixel disparity of one match of a rectified pair: 1-D NCC along the row + parabola.

    SYNOPSIS
        r = refine_disparity(L, R, q_left, q_right)               # one match
        rs = jax.jit(jax.vmap(refine_disparity, (None, None, 0, 0)))(L, R, QL, QR)

    The left patch is the (2h+1) x (2h+1) block centred on the pixel ``(x, y)`` nearest
    ``q_left``. The right blocks are centred on row ``y + dy``, ``dy = q_right_y - q_left_y``
    (the residual vertical disparity of an imperfect rectification: 0.2-0.3 px on
    Middlebury 2014; Catmull-Rom interpolated across rows), and slide along that row only.
    Pass 1 correlates (zero-mean NCC) at whole-pixel shifts ``s = -radius .. radius`` around
    ``x - round(d0)``, ``d0 = q_left_x - q_right_x``, and fits a parabola through the peak
    and its two neighbours. That 3-point parabola misplaces the peak of a windowed
    correlation by a few hundredths of a pixel (the curve is neither a parabola nor
    symmetric), so passes 2 .. ``passes`` sample the NCC at the estimate and +-step (step
    1/2, 1/4, ...; Catmull-Rom interpolated along the row) and move to that parabola's
    vertex, clamped to +-step: near its optimum the curve is locally quadratic.

    Args:
        left, right: (H, W) rectified images (any real dtype; computed in float64).
        q_left: (2,) left pixel (px, pixel-centre convention); rounded to the nearest pixel.
        q_right: (2,) right pixel guess (px): its x gives the integer-accurate disparity,
            its y the right row offset ``dy`` (use ``q_left_y`` for a perfect rectification).
        half_patch: h (static); the patch is (2h+1)^2 px.
        radius: pass 1's search half-width (px, static).
        passes: number of passes (static, >= 1).

    Returns:
        ``SubpixelDisparity`` (float64); the match is ``q_left`` <-> ``(x - d, y + dy)``.
        Flagged, never NaN: ``REFINE_EDGE`` when pass 1's peak is at ``+-radius``,
        ``REFINE_OUTSIDE`` when a patch or strip leaves its image, ``REFINE_FLAT`` for a
        flat patch (intensity std < 1e-3) or a non-concave pass-1 peak.
    """
    h, r, k = int(half_patch), int(radius), 2 * int(half_patch) + 1
    L, R = jnp.asarray(left), jnp.asarray(right)
    H, W = L.shape
    ql = jnp.asarray(q_left, jnp.float64)
    qr = jnp.asarray(q_right, jnp.float64)
    x0, y0 = jnp.rint(ql).astype(jnp.int32)
    d0 = ql[0] - qr[0]
    dy = jnp.where(jnp.isfinite(qr[1] - ql[1]), qr[1] - ql[1], 0.0)
    patch = lax.dynamic_slice(L, (y0 - h, x0 - h), (k, k)).astype(jnp.float64)
    a = patch - jnp.mean(patch)
    aa = jnp.sum(a * a)
    inside_l = (x0 - h >= 0) & (x0 + h <= W - 1) & (y0 - h >= 0) & (y0 + h <= H - 1)

    # one right strip for every pass: rows y0 + dy - h .. (interpolated), columns
    # xc - h - r - 3 .. xc + h + r + 3 (pass 1 uses whole columns 3 .. ; later passes stay
    # within +-(r + 0.5) px of xc, their taps within the strip)
    xc = x0 - jnp.rint(jnp.where(jnp.isfinite(d0), d0, 0.0)).astype(jnp.int32)
    lo = xc - h - r - 3
    n_cols = k + 2 * r + 6
    yf = jnp.floor(dy).astype(jnp.int32)
    top = y0 + yf - h - 1
    rows = lax.dynamic_slice(R, (top, lo), (k + 3, n_cols)).astype(jnp.float64)
    wy = _catmull_rom(dy - yf)
    strip = sum(wj * rows[j : j + k] for j, wj in enumerate(wy))  # (k, n_cols)
    inside_r = (lo >= 0) & (lo + n_cols - 1 <= W - 1) & (top >= 0) & (top + k + 2 <= H - 1)

    # pass 1: whole-pixel shifts s = -r .. r, block s starts at strip column 3 + (s + r)
    cols = 3 + jnp.arange(k)[None, :] + jnp.arange(2 * r + 1)[:, None]  # (2r+1, k)
    ncc = _ncc(a, aa, jnp.moveaxis(strip[:, cols], 1, 0))
    i = jnp.argmax(ncc)
    edge = (i == 0) | (i == 2 * r)
    im, ip = jnp.clip(i - 1, 0, 2 * r), jnp.clip(i + 1, 0, 2 * r)
    delta, concave = _parabola(ncc[im], ncc[i], ncc[ip])
    # u: the block centre's strip column (x_right = lo + u)
    u = (3 + h + i).astype(jnp.float64) + jnp.where(edge, 0.0, jnp.clip(delta, -0.5, 0.5))
    status = (
        jnp.where(inside_l & inside_r, 0, REFINE_OUTSIDE)
        | jnp.where(aa > FLAT_STD**2 * k * k, 0, REFINE_FLAT)
        | jnp.where(edge, REFINE_EDGE, 0)
        | jnp.where(concave | edge, 0, REFINE_FLAT)
    )
    score = ncc[i]
    steps = jnp.array([-1.0, 0.0, 1.0])
    for p in range(1, max(int(passes), 1)):
        step = 0.5**p
        c = _ncc(a, aa, _blocks(strip, u + step * steps - h, k))
        dv, cc = _parabola(c[0], c[1], c[2])
        u = u + step * jnp.where(cc, jnp.clip(dv, -1.0, 1.0), jnp.where(c[2] > c[0], 1.0, -1.0))
        score = jnp.max(c)
    status = status.astype(jnp.int32)
    ok = status == 0
    d = jnp.where(ok, (x0 - lo).astype(jnp.float64) - u, d0)
    d = jnp.where(jnp.isfinite(d), d, 0.0)
    q = jnp.stack([x0, y0]).astype(jnp.float64)
    return SubpixelDisparity(q, d, jnp.where(ok, score, 0.0), ok, status)


_CHUNK = 256


@functools.lru_cache(maxsize=16)
def _refine_batch(half_patch: int, radius: int, passes: int):
    fn = functools.partial(refine_disparity, half_patch=half_patch, radius=radius, passes=passes)
    return jax.jit(jax.vmap(fn, in_axes=(None, None, 0, 0)))


def refine_disparities(
    left: np.ndarray,
    right: np.ndarray,
    q_left: np.ndarray,
    q_right: np.ndarray,
    *,
    half_patch: int = 3,
    radius: int = 2,
    passes: int = 4,
) -> SubpixelDisparity:
    """``refine_disparity`` over N matches: a jitted vmap over fixed chunks of 256 matches.

    One compilation per image shape and options, whatever N (the last chunk is padded).

    Args:
        left, right: (H, W) rectified images (uint8 or float; sent as float32).
        q_left, q_right: (N, 2) left pixels and right guesses (px).
        half_patch, radius, passes: as ``refine_disparity``.

    Returns:
        ``SubpixelDisparity`` of numpy arrays with a leading N axis.
    """
    ql = np.asarray(q_left, dtype=np.float64).reshape(-1, 2)
    qr = np.asarray(q_right, dtype=np.float64).reshape(-1, 2)
    n, c = len(ql), _CHUNK
    m = c * max(1, -(-n // c))
    pl, pr = np.zeros((m, 2)), np.zeros((m, 2))
    pl[:n], pr[:n] = ql, qr
    fn = _refine_batch(int(half_patch), int(radius), int(passes))
    L, R = jnp.asarray(left, jnp.float32), jnp.asarray(right, jnp.float32)
    parts = [fn(L, R, pl[i : i + c], pr[i : i + c]) for i in range(0, m, c)]
    return SubpixelDisparity(*(np.concatenate(x)[:n] for x in zip(*parts, strict=True)))


def match_sift(left, right, **options) -> StereoMatches:
    """``binjax.vision.match_sift`` (paper 002's masked SIFT matching; its docstring has the
    steps and every option) with the sub-pixel step in JAX, ``refine_disparities``.

    SYNOPSIS
        m = match_sift(left_rect, right_rect, mask_left=mask)
        m.q_left, m.q_right, m.disparity, m.counts

    Args:
        left, right: (H, W) uint8 gray or BGR rectified images of the same size.
        **options: ``binjax.vision.match_sift``'s keywords (``refiner`` defaults to
            ``refine_disparities`` here).

    Returns:
        ``StereoMatches`` (numpy; float64 pixels in the rectified images).
    """
    options.setdefault("refiner", refine_disparities)
    return _match_sift_host(left, right, **options)
