"""Plane fits of 3-D points (paper 002, step 5): SVD of [x y z 1], centred SVD, RANSAC + IRLS.

Paper 002 fits ``a x + b y + c z + d = 0`` to an object's triangulated points "by SVD" and
takes the object's orientation from the normal. Three fits, each for ONE point set of fixed
shape (N, 3) with per-point weights (0 drops a point), jit / vmap safe, float64:

- ``fit_plane_homogeneous``: the paper's literal fit, the right singular vector of the
  smallest singular value of ``[x y z 1]`` (rows scaled by sqrt(w)). It minimises
  ``sum w (n p + d)^2`` under ``|n|^2 + d^2 = 1``, not under ``|n| = 1``: an algebraic
  fit, not the orthogonal least-squares plane: the two agree on exact data and differ on
  noisy data, more so far from the origin (~0.8 m in the paper). Neither resists outliers.
- ``fit_plane_svd``: the orthogonal least-squares plane, the smallest right singular vector
  of the weighted, centred points (total least squares).
- ``fit_plane_robust``: RANSAC (``n_hypotheses`` triples drawn with ``key``, scored by MSAC,
  the truncated quadratic ``sum w min(r^2, t^2)``), then IRLS with Huber or Tukey weights
  on the centred fit, the scale from the RANSAC inliers' MAD.

Every result (``PlaneFit``) has its normal oriented toward the camera: ``normal @
centroid < 0`` for points in a camera frame (z forward), so ``offset = -normal @ centroid
> 0`` is the camera's distance to the plane. Degenerate input is flagged, never NaN:
``PLANE_FEW`` (fewer than 3 points with weight > 0), ``PLANE_DEGENERATE`` (collinear or
coincident points: the centred scatter's second singular value <= ``DEGENERATE_RTOL`` times
the first), ``PLANE_NONFINITE`` (the result overflowed); the fields stay finite (normal
``(0, 0, -1)`` when nothing better exists). A point or weight that is not finite counts as
weight 0 (dropped, not flagged).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int, PRNGKeyArray

PLANE_OK = 0
PLANE_FEW = 1
PLANE_DEGENERATE = 2
PLANE_NONFINITE = 4

#: second / first singular value of the centred scatter at or below which points are collinear
DEGENERATE_RTOL = 1e-9

_HUBER_C = 1.345  # 95 % efficiency at the Gaussian
_TUKEY_C = 4.685


class PlaneFit(eqx.Module):
    """One fitted plane ``normal @ p + offset = 0`` (points' frame, m), float64.

    Fields:
        normal: (3,) unit normal, oriented toward the frame's origin (the camera):
            ``normal @ centroid < 0`` (unless the plane passes through the origin).
        offset: () d of ``n p + d = 0`` (m); the origin's distance to the plane when oriented.
        centroid: (3,) weighted mean of the points used (m; for ``fit_plane_robust`` with
            the final IRLS weights): the plane passes through it.
        rms_m: () weighted RMS point-to-plane distance of the points used (m).
        n_points: () int32 points used (weight > 0; for ``fit_plane_robust`` the inliers).
        inliers: (N,) bool the points used.
        ok: () bool, ``status == 0``.
        status: () int32 bits ``PLANE_FEW | PLANE_DEGENERATE | PLANE_NONFINITE``.
    """

    normal: Float[Array, " 3"]
    offset: Float[Array, ""]
    centroid: Float[Array, " 3"]
    rms_m: Float[Array, ""]
    n_points: Int[Array, ""]
    inliers: Bool[Array, " N"]
    ok: Bool[Array, ""]
    status: Int[Array, ""]


def _prepare(p, weights):
    p = jnp.asarray(p, dtype=jnp.float64)
    n = p.shape[0]
    w = jnp.ones(n) if weights is None else jnp.asarray(weights, dtype=jnp.float64)
    finite = jnp.all(jnp.isfinite(p), axis=-1) & jnp.isfinite(w)
    w = jnp.where(finite & (w > 0), w, 0.0)
    p = jnp.where(finite[:, None], p, 0.0)
    return p, w


def _centred(p, w):
    """Weighted centroid, and the centred scatter's singular values and right vectors."""
    sw = jnp.sum(w)
    c = jnp.sum(w[:, None] * p, axis=0) / jnp.where(sw > 0, sw, 1.0)
    A = jnp.sqrt(w)[:, None] * (p - c)
    _, s, vt = jnp.linalg.svd(A, full_matrices=False)
    return c, s, vt


def _finish(normal, c, s, p, w, inliers) -> PlaneFit:
    nn = jnp.linalg.norm(normal)
    good = jnp.isfinite(nn) & (nn > 0)
    normal = jnp.where(good, normal / jnp.where(good, nn, 1.0), jnp.array([0.0, 0.0, -1.0]))
    normal = jnp.where(normal @ c > 0, -normal, normal)
    offset = -normal @ c
    r = p @ normal + offset
    sw = jnp.sum(w)
    rms = jnp.sqrt(jnp.sum(w * r * r) / jnp.where(sw > 0, sw, 1.0))
    n_points = jnp.sum(inliers).astype(jnp.int32)
    degenerate = ~(s[1] > DEGENERATE_RTOL * s[0]) | ~good
    status = (
        jnp.where(n_points < 3, PLANE_FEW, 0)
        | jnp.where(degenerate & (n_points >= 3), PLANE_DEGENERATE, 0)
    ).astype(jnp.int32)
    vals = (normal, offset, c, rms)
    fin = jnp.all(jnp.stack([jnp.all(jnp.isfinite(v)) for v in vals]))
    normal, offset, c, rms = (jnp.where(fin, v, jnp.zeros_like(v)) for v in vals)
    normal = jnp.where(fin, normal, jnp.array([0.0, 0.0, -1.0]))
    status = status | jnp.where(fin, 0, PLANE_NONFINITE).astype(jnp.int32)
    return PlaneFit(normal, offset, c, rms, n_points, inliers, status == 0, status)


def fit_plane_svd(
    p: Float[ArrayLike, "N 3"], *, weights: Float[ArrayLike, " N"] | None = None
) -> PlaneFit:
    """Orthogonal least-squares plane: smallest right singular vector of the centred points.

    SYNOPSIS
        fit = fit_plane_svd(p_rect0)                  # fit.normal, fit.offset, fit.rms_m
        fits = jax.vmap(fit_plane_svd)(P)             # (B, N, 3) point sets

    Args:
        p: (N, 3) points (m, any frame; "toward the camera" means toward its origin).
        weights: (N,) >= 0 weights (0 or non-finite: point unused); None: all 1.

    Returns:
        ``PlaneFit`` (float64); ``inliers`` = the points with weight > 0.
    """
    p, w = _prepare(p, weights)
    c, s, vt = _centred(p, w)
    return _finish(vt[2], c, s, p, w, w > 0)


def fit_plane_homogeneous(
    p: Float[ArrayLike, "N 3"], *, weights: Float[ArrayLike, " N"] | None = None
) -> PlaneFit:
    """Paper 002's literal plane fit: SVD of ``[x y z 1]``, smallest right singular vector.

    SYNOPSIS
        fit = fit_plane_homogeneous(p_rect0)

    ``(a, b, c, d)`` is the right singular vector of the smallest singular value of the
    (N, 4) matrix of rows ``sqrt(w_i) [x_i y_i z_i 1]``; the normal is ``(a, b, c)``
    normalised (an algebraic, not orthogonal, fit: see the module docstring). Exact for
    noise-free coplanar points, as the centred fit.

    Args:
        p: (N, 3) points (m).
        weights: (N,) >= 0 weights; None: all 1.

    Returns:
        ``PlaneFit`` (float64); ``centroid``, ``rms_m`` and the degeneracy test as
        ``fit_plane_svd``'s, ``offset`` that of the oriented normal through the centroid.
    """
    p, w = _prepare(p, weights)
    c, s, _ = _centred(p, w)
    A = jnp.sqrt(w)[:, None] * jnp.concatenate([p, jnp.ones((p.shape[0], 1))], axis=1)
    v = jnp.linalg.svd(A, full_matrices=False)[2][3]
    return _finish(v[:3], c, s, p, w, w > 0)


def _irls_weights(u, loss: str):
    a = jnp.abs(u)
    if loss == "huber":
        return jnp.where(a <= 1.0, 1.0, 1.0 / jnp.where(a > 0, a, 1.0))
    return jnp.where(a < 1.0, (1.0 - u * u) ** 2, 0.0)


def fit_plane_robust(
    key: PRNGKeyArray | None,
    p: Float[ArrayLike, "N 3"],
    *,
    weights: Float[ArrayLike, " N"] | None = None,
    draws: Float[ArrayLike, "M 3"] | None = None,
    threshold_m: Float[ArrayLike, ""] = 0.002,
    n_hypotheses: int = 256,
    loss: str = "tukey",
    irls_iterations: int = 10,
    scale_m: Float[ArrayLike, ""] | None = None,
) -> PlaneFit:
    """Robust plane: RANSAC (MSAC) hypotheses from ``key``, then IRLS on the centred fit.

    SYNOPSIS
        fit = fit_plane_robust(jax.random.key(0), p_rect0, threshold_m=0.002)
        fits = jax.vmap(fit_plane_robust)(jax.random.split(key, B), P)

    1. ``n_hypotheses`` (static) triples of points with weight > 0, drawn with ``key`` (or
       chosen by ``draws``: triple j is the points at ``floor(draws[j] * n_valid)`` of the
       valid points in index order, as the runtime's numpy twin chooses them); each
       non-collinear triple's plane is scored by ``sum w min(r^2, threshold_m^2)`` (MSAC).
    2. The best plane's inliers (``|r| < threshold_m``) seed a centred SVD fit.
    3. ``irls_iterations`` (static) reweighted centred fits with Huber (c = 1.345) or Tukey
       (c = 4.685) weights of ``r / s``; ``s = scale_m``, or 1.4826 x the median |r| of
       the RANSAC inliers (at least 1e-9 m).

    Args:
        key: JAX PRNG key (unused, may be None, when ``draws`` is given).
        p: (N, 3) points (m).
        weights: (N,) >= 0 prior weights; None: all 1.
        draws: (M, 3) uniform [0, 1) numbers choosing the M triples instead of ``key``
            (``binjax.vision.plane_draws``); ``n_hypotheses`` is then M.
        threshold_m: inlier distance (m) of RANSAC and of the returned ``inliers``.
        n_hypotheses: RANSAC triples (static).
        loss: ``"tukey"`` (redescending: gross outliers get weight 0) or ``"huber"`` (static).
        irls_iterations: IRLS steps (static).
        scale_m: residual scale (m) of the IRLS weights; None: from the inliers' MAD.

    Returns:
        ``PlaneFit`` (float64); ``inliers`` = points with weight > 0 and
        ``|r| < threshold_m`` for the final plane; ``rms_m`` and ``n_points`` over them.
    """
    if loss not in ("huber", "tukey"):
        raise ValueError(f"loss must be 'huber' or 'tukey', got {loss!r}")
    p, w = _prepare(p, weights)
    valid = w > 0
    # uniform triples among the points with weight > 0 (those first in ``order``)
    order = jnp.argsort(~valid, stable=True)
    if draws is None:
        if key is None:
            raise ValueError("fit_plane_robust needs a key or draws")
        u = jax.random.uniform(key, (int(n_hypotheses), 3))
    else:
        u = jnp.asarray(draws, jnp.float64)
    n_valid = jnp.maximum(jnp.sum(valid), 1)
    idx = order[jnp.minimum((u * n_valid).astype(jnp.int32), n_valid - 1)]
    a, b, c3 = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
    e1, e2 = b - a, c3 - a
    nh = jnp.cross(e1, e2)
    nnh = jnp.linalg.norm(nh, axis=-1)
    scale = jnp.linalg.norm(e1, axis=-1) * jnp.linalg.norm(e2, axis=-1)
    good = nnh > 1e-9 * scale
    nh = nh / jnp.where(good, nnh, 1.0)[:, None]
    r = jnp.abs(nh @ p.T - jnp.sum(a * nh, axis=1)[:, None])  # (H, N) distances
    t2 = threshold_m**2
    cost = jnp.sum(w[None] * jnp.minimum(r * r, t2), axis=1)
    cost = jnp.where(good, cost, jnp.inf)
    h = jnp.argmin(cost)
    inl = valid & (r[h] < threshold_m)
    w_in = jnp.where(inl, w, 0.0)
    c, s, vt = _centred(p, w_in)
    normal = jnp.where(jnp.sum(inl) >= 3, vt[2], nh[h])
    if scale_m is None:
        rr = jnp.abs((p - c) @ normal)
        mad = jnp.nanmedian(jnp.where(inl, rr, jnp.nan))
        sigma = jnp.maximum(1.4826 * jnp.where(jnp.isfinite(mad), mad, threshold_m), 1e-9)
    else:
        sigma = jnp.asarray(scale_m, jnp.float64)
    cl = _HUBER_C if loss == "huber" else _TUKEY_C

    def step(_, state):
        normal, c = state
        u = ((p - c) @ normal) / (cl * sigma)
        wi = w * _irls_weights(u, loss)
        c_new, _, vt_new = _centred(p, wi)
        n_new = vt_new[2]
        n_new = jnp.where(n_new @ normal < 0, -n_new, n_new)
        use = jnp.sum(wi > 0) >= 3
        return jnp.where(use, n_new, normal), jnp.where(use, c_new, c)

    normal, c = lax.fori_loop(0, int(irls_iterations), step, (normal, c))
    rr = jnp.abs((p - c) @ normal)
    inl = valid & (rr < threshold_m)
    w_in = jnp.where(inl, w, 0.0)
    _, s_in, _ = _centred(p, w_in)
    return _finish(normal, c, s_in, p, w_in, inl)
