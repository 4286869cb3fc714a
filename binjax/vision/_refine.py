"""Sub-pixel disparity of matches in numpy: the twin of ``binjax.stereo.refine_disparity``.

The same computation, step for step, vectorised over matches instead of vmapped (the
algorithm is in ``binjax.stereo.refine_disparity``'s docstring): a zero-mean NCC of a
(2h+1)^2 patch along the rectified row, a parabola through pass 1's whole-pixel peak, then
parabolas over halving steps on Catmull-Rom interpolated blocks. The runtime (no JAX) uses
it; ``tests/test_stereo_match.py`` holds it to the JAX function within 1e-9 px.
"""

from typing import NamedTuple

import numpy as np

REFINE_OK = 0  # ``SubpixelDisparity.status`` bits
REFINE_EDGE = 1  # correlation peak at the edge of the search window
REFINE_OUTSIDE = 2  # patch or search strip not inside both images
REFINE_FLAT = 4  # zero-variance patch or a non-concave peak: no sub-pixel estimate

#: a patch whose intensity std is below this (image units) is flat
FLAT_STD = 1e-3


class SubpixelDisparity(NamedTuple):
    """The sub-pixel refinement of matches: one match (JAX ``refine_disparity``) or a leading
    N axis on every field (``refine_disparities`` / ``refine_disparities_np``, numpy).

    Fields:
        q_left: (2,) float64 the integer left pixel the patch is centred on (px).
        disparity: () float64 refined ``x_left - x_right`` (px) at ``q_left``; the input
            disparity when ``ok`` is False (finite, never NaN).
        score: () float64 the last pass's largest NCC, in [-1, 1] (0 when flagged).
        ok: () bool, ``status == 0``.
        status: () int32 bits ``REFINE_EDGE | REFINE_OUTSIDE | REFINE_FLAT``.
    """

    q_left: np.ndarray
    disparity: np.ndarray
    score: np.ndarray
    ok: np.ndarray
    status: np.ndarray


def _ncc(a, aa, blocks):
    # a (N, k, k) zero-mean patches, aa (N,), blocks (N, M, k, k) -> (N, M)
    b = blocks - blocks.mean(axis=(2, 3), keepdims=True)
    bb = (b * b).sum(axis=(2, 3))
    ncc = (a[:, None] * b).sum(axis=(2, 3)) / np.sqrt(np.maximum(aa[:, None] * bb, 1e-300))
    return np.where(bb > FLAT_STD**2 * a[0].size, ncc, -1.0)


def _catmull_rom(t):
    return (
        (-(t**3) + 2 * t**2 - t) / 2,
        (3 * t**3 - 5 * t**2 + 2) / 2,
        (-3 * t**3 + 4 * t**2 + t) / 2,
        (t**3 - t**2) / 2,
    )


def _blocks(strip, x_first, k):
    # (N, M, k, k) blocks of the (N, k, n) strips starting at fractional columns x_first (N, M)
    i0 = np.floor(x_first).astype(np.int64)
    w = _catmull_rom((x_first - i0)[..., None, None])
    n_, _, n = strip.shape
    cols = i0[..., None] + np.arange(k)  # (N, M, k)
    rows = np.arange(k)[None, None, :, None]
    out = 0
    for j, wj in enumerate(w):
        c = np.clip(cols + j - 1, 0, n - 1)[:, :, None, :]  # (N, M, 1, k)
        out = out + wj * strip[np.arange(n_)[:, None, None, None], rows, c]
    return out


def _parabola(cm, c0, cp):
    den = cm - 2.0 * c0 + cp
    concave = den < 0
    return np.where(concave, 0.5 * (cm - cp) / np.where(concave, den, -1.0), 0.0), concave


def _window(img, top, left, h, w):
    # (N, h, w) windows at (top, left), placed as lax.dynamic_slice places them: a negative
    # start counts from the end, then the start is clamped so the window fits (only windows
    # of matches flagged REFINE_OUTSIDE are moved)
    H, W = img.shape
    top, left = np.where(top < 0, top + H, top), np.where(left < 0, left + W, left)
    t = np.clip(top, 0, H - h)[:, None, None] + np.arange(h)[None, :, None]
    s = np.clip(left, 0, W - w)[:, None, None] + np.arange(w)[None, None, :]
    return img[t, s]


def refine_disparities_np(
    left: np.ndarray,
    right: np.ndarray,
    q_left: np.ndarray,
    q_right: np.ndarray,
    *,
    half_patch: int = 3,
    radius: int = 2,
    passes: int = 4,
) -> SubpixelDisparity:
    """Sub-pixel disparities of N matches of a rectified pair (numpy, no JAX).

    SYNOPSIS
        r = refine_disparities_np(L, R, q_left, q_guess)   # r.disparity (N,), r.ok (N,)

    Args:
        left, right: (H, W) rectified images (any real dtype; rounded to float32 as
            ``binjax.stereo.refine_disparities`` sends them, then computed in float64).
        q_left: (N, 2) left pixels (px, pixel-centre convention); rounded to the nearest pixel.
        q_right: (N, 2) right guesses (px): x gives the integer-accurate disparity, y the
            right row offset.
        half_patch, radius, passes: as ``binjax.stereo.refine_disparity``.

    Returns:
        ``SubpixelDisparity`` of numpy arrays with a leading N axis (flagged, never NaN).
    """
    h, r, k = int(half_patch), int(radius), 2 * int(half_patch) + 1
    # float32 first, as the JAX batch sends the images (exact for uint8 gray levels)
    L = np.asarray(left, np.float32).astype(np.float64)
    R = np.asarray(right, np.float32).astype(np.float64)
    H, W = L.shape
    ql = np.asarray(q_left, np.float64).reshape(-1, 2)
    qr = np.asarray(q_right, np.float64).reshape(-1, 2)
    n = len(ql)
    if n == 0:
        z = np.zeros(0)
        return SubpixelDisparity(np.zeros((0, 2)), z, z, z > 0, z.astype(np.int32))
    x0, y0 = np.rint(ql[:, 0]).astype(np.int64), np.rint(ql[:, 1]).astype(np.int64)
    d0 = ql[:, 0] - qr[:, 0]
    dy = qr[:, 1] - ql[:, 1]
    dy = np.where(np.isfinite(dy), dy, 0.0)
    patch = _window(L, y0 - h, x0 - h, k, k)
    a = patch - patch.mean(axis=(1, 2), keepdims=True)
    aa = (a * a).sum(axis=(1, 2))
    inside_l = (x0 - h >= 0) & (x0 + h <= W - 1) & (y0 - h >= 0) & (y0 + h <= H - 1)

    xc = x0 - np.rint(np.where(np.isfinite(d0), d0, 0.0)).astype(np.int64)
    lo = xc - h - r - 3
    n_cols = k + 2 * r + 6
    yf = np.floor(dy).astype(np.int64)
    top = y0 + yf - h - 1
    rows = _window(R, top, lo, k + 3, n_cols)
    wy = _catmull_rom((dy - yf)[:, None, None])
    strip = 0
    for j, wj in enumerate(wy):
        strip = strip + wj * rows[:, j : j + k]
    inside_r = (lo >= 0) & (lo + n_cols - 1 <= W - 1) & (top >= 0) & (top + k + 2 <= H - 1)

    cols = 3 + np.arange(k)[None, :] + np.arange(2 * r + 1)[:, None]  # (2r+1, k)
    blocks = np.moveaxis(strip[:, :, cols], 2, 1)  # (N, 2r+1, k, k)
    ncc = _ncc(a, aa, blocks)
    i = np.argmax(ncc, axis=1)
    edge = (i == 0) | (i == 2 * r)
    im, ip = np.clip(i - 1, 0, 2 * r), np.clip(i + 1, 0, 2 * r)
    at = np.arange(n)
    delta, concave = _parabola(ncc[at, im], ncc[at, i], ncc[at, ip])
    u = (3 + h + i).astype(np.float64) + np.where(edge, 0.0, np.clip(delta, -0.5, 0.5))
    status = (
        np.where(inside_l & inside_r, 0, REFINE_OUTSIDE)
        | np.where(aa > FLAT_STD**2 * k * k, 0, REFINE_FLAT)
        | np.where(edge, REFINE_EDGE, 0)
        | np.where(concave | edge, 0, REFINE_FLAT)
    ).astype(np.int32)
    score = ncc[at, i]
    steps = np.array([-1.0, 0.0, 1.0])
    for p in range(1, max(int(passes), 1)):
        step = 0.5**p
        c = _ncc(a, aa, _blocks(strip, u[:, None] + step * steps - h, k))
        dv, cc = _parabola(c[:, 0], c[:, 1], c[:, 2])
        side = np.where(c[:, 2] > c[:, 0], 1.0, -1.0)
        u = u + step * np.where(cc, np.clip(dv, -1.0, 1.0), side)
        score = c.max(axis=1)
    ok = status == 0
    d = np.where(ok, (x0 - lo).astype(np.float64) - u, d0)
    d = np.where(np.isfinite(d), d, 0.0)
    q = np.stack([x0, y0], axis=-1).astype(np.float64)
    return SubpixelDisparity(q, d, np.where(ok, score, 0.0), ok, status)
