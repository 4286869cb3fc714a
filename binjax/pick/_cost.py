"""Pick ranking of paper 002 (eq. 2-3) and the fit of its weights.

Paper 002 ranks the candidates of one image by the cost (eq. 2)

    p(w_i) = D_n * delta + O_n * rho + S_n * lambda,        w_N = argmin_i p(w_i)  (eq. 3)

with ``D_n`` the normalised distance from the camera ("good objects for picking may be
considered to be at higher positions"), ``O_n`` the normalised orientation, ``S_n`` the
normalised scale factor (the paper also compares "scale, orientation and aspect ratio"), and
``(delta, rho, lambda)`` weight factors "determined through a large number of experiments".
The paper gives no normalisation; binjax's (``cost_terms``), each term in [0, 1], 0 best:

- ``D_n``: min-max over the usable candidates of one image of their distance
  (``distance="camera"``: ``|p_cam|``, m; ``"height"``: ``-(p_base . up)``, so the highest
  face is 0 and the lowest 1). All at one distance (or a single candidate): 0.
- ``O_n``: fixed scale: ``tilt / max_tilt_rad`` clipped to [0, 1], ``tilt`` the angle
  between the face normal and ``up`` (base +z by default); ``max_tilt_rad`` pi / 2.
- ``S_n``: fixed scale: ``(|ln(long / L)| + |ln(short / S)|) / (2 ln 2)`` clipped to [0, 1],
  ``(L, S)`` the expected side lengths (``expected_sides_m``) or, when not given, the
  median sides of the image's usable candidates: scale and aspect ratio together, a face
  twice or half the reference on both sides scores 1 (a partly covered box looks smaller).

The weights are put on the simplex (``delta + rho + lambda = 1``, each >= 0), so a cost is in
[0, 1]. Unusable candidates (``Face.ok`` False) get the cost ``+inf`` and are never picked.

``fit_cost_weights`` replaces the paper's "large number of experiments" by a deterministic
search over the simplex for the weights that maximise a black-box success function (e.g.
``pick_success_fn``: the fraction of training bins whose selected candidate is picked in
simulation).
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int, Real

from ..errors import InputError
from ._face import Face

COST_TERMS = ("distance", "orientation", "scale")

#: ``(delta, rho, lambda)``: (3,), checked by ``_check_weights`` (InputError on another shape)
_Weights = Real[ArrayLike, "..."] | Sequence[float]
#: expected ``(long, short)`` face sides (m)
_Sides = Float[ArrayLike, " 2"] | tuple[float, float]


class PickChoice(eqx.Module):
    """``select_pick``'s result for the n candidates of one image.

    Fields:
        index: () int32, the chosen candidate (eq. 3), -1 when none is usable.
        costs: (n,) float64 eq. 2 costs in [0, 1]; ``+inf`` for unusable candidates.
        terms: (n, 3) float64 ``(D_n, O_n, S_n)`` in [0, 1] (1 for unusable candidates).
    """

    index: Int[Array, ""]
    costs: Float[Array, " n"]
    terms: Float[Array, "n 3"]


@dataclass(frozen=True)
class WeightFit:
    """``fit_cost_weights``' result.

    Fields:
        weights: (3,) float64 ``(delta, rho, lambda)`` on the simplex.
        success: float, the success function's value there.
        evaluations: int, calls of the success function (distinct weights).
    """

    weights: np.ndarray
    success: float
    evaluations: int


def _check_weights(weights) -> Float[Array, " 3"]:
    if isinstance(weights, jax.core.Tracer):
        w = jnp.asarray(weights, jnp.float64)
        return w / jnp.sum(w)
    w = np.asarray(weights, np.float64)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise InputError(
            f"weights must be 3 finite non-negative (delta, rho, lambda) with a positive sum,"
            f" got {w.tolist() if w.size < 10 else w.shape}"
        )
    return jnp.asarray(w / w.sum())


def cost_terms(
    faces: Face,
    *,
    distance: str = "camera",
    up_base: Float[ArrayLike, " 3"] | None = None,
    max_tilt_rad: float = math.pi / 2,
    expected_sides_m: _Sides | None = None,
) -> Float[Array, "n 3"]:
    """The normalised terms ``(D_n, O_n, S_n)`` of eq. 2 for the candidates of one image.

    Normalisations as in the module docstring: ``D_n`` min-max over the usable candidates,
    ``O_n`` and ``S_n`` by fixed scales; each in [0, 1], lower is better.

    Args:
        faces: a ``Face`` batched over n candidates (``jax.vmap(face_from_corners)``).
        distance: ``"camera"`` (``|p_cam|``) or ``"height"`` (along ``up_base``).
        up_base: (3,) the "up" direction, base frame (default base +z); need not be unit.
        max_tilt_rad: the tilt that scores 1 (rad, > 0).
        expected_sides_m: (2,) expected ``(long, short)`` face sides (m); default the
            median of the usable candidates' sides.

    Returns:
        (n, 3) float64; rows of unusable candidates (``faces.ok`` False) are 1. jit (n static).
    """
    if distance not in ("camera", "height"):
        raise InputError(f"distance must be 'camera' or 'height', got {distance!r}")
    if not max_tilt_rad > 0:
        raise InputError(f"max_tilt_rad must be > 0, got {max_tilt_rad}")
    ok = jnp.asarray(faces.ok, bool)
    if ok.ndim != 1:
        raise InputError(
            f"faces must be batched over candidates (ok of shape (n,)), got {ok.shape}"
        )
    if ok.shape[0] == 0:
        return jnp.zeros((0, 3))
    up = jnp.array([0.0, 0.0, 1.0]) if up_base is None else jnp.asarray(up_base, jnp.float64)
    up = up / jnp.linalg.norm(up)

    if distance == "camera":
        dist = jnp.linalg.norm(faces.p_cam, axis=-1)
    else:
        dist = -(faces.p_base @ up)
    lo = jnp.min(jnp.where(ok, dist, jnp.inf))
    hi = jnp.max(jnp.where(ok, dist, -jnp.inf))
    span = hi - lo
    wide = jnp.isfinite(span) & (span > 1e-12)
    D = jnp.where(wide, (dist - jnp.where(wide, lo, 0.0)) / jnp.where(wide, span, 1.0), 0.0)

    tilt = jnp.arccos(jnp.clip(faces.normal_base @ up, -1.0, 1.0))
    O = jnp.clip(tilt / max_tilt_rad, 0.0, 1.0)

    sides = jnp.maximum(faces.sides_m, 1e-12)
    if expected_sides_m is None:
        ref = jnp.nanmedian(jnp.where(ok[:, None], sides, jnp.nan), axis=0)
    else:
        ref = jnp.asarray(expected_sides_m, jnp.float64).reshape(2)
    ref = jnp.where(jnp.isfinite(ref) & (ref > 1e-12), ref, 1.0)
    S = jnp.clip(jnp.sum(jnp.abs(jnp.log(sides / ref)), axis=-1) / (2 * math.log(2.0)), 0.0, 1.0)

    terms = jnp.stack([D, O, S], axis=-1)
    return jnp.where(ok[:, None] & jnp.isfinite(terms), terms, 1.0)


def pick_costs(
    terms: Float[ArrayLike, "n 3"], weights: _Weights, ok: Bool[ArrayLike, " n"]
) -> Float[Array, " n"]:
    """Eq. 2: ``p = D_n delta + O_n rho + S_n lambda`` per candidate, ``+inf`` where not ok.

    Args:
        terms: (n, 3) ``(D_n, O_n, S_n)`` (``cost_terms``).
        weights: (3,) ``(delta, rho, lambda)``, non-negative, normalised to sum 1 here
            (InputError otherwise when concrete).
        ok: (n,) bool, usable candidates.

    Returns:
        (n,) float64 costs in [0, 1], ``+inf`` for unusable candidates. jit / vmap.
    """
    w = _check_weights(weights)
    c = jnp.asarray(terms, jnp.float64) @ w
    return jnp.where(jnp.asarray(ok, bool), c, jnp.inf)


def select_pick(
    faces: Face,
    weights: _Weights,
    *,
    distance: str = "camera",
    up_base: Float[ArrayLike, " 3"] | None = None,
    max_tilt_rad: float = math.pi / 2,
    expected_sides_m: _Sides | None = None,
) -> PickChoice:
    """The candidate to pick (eq. 3): the lowest eq. 2 cost among the usable candidates.

    SYNOPSIS
        faces = jax.vmap(face_from_corners, in_axes=(0, 0, None, None))(corners, planes,
                                                                       cam0, T_base_cam0)
        choice = select_pick(faces, (0.6, 0.2, 0.2))
        T_base_tool = faces.T_base_pick[choice.index]   # when choice.index >= 0

    Args:
        faces: a ``Face`` batched over the n candidates of one image.
        weights: (3,) ``(delta, rho, lambda)`` (normalised to sum 1).
        distance, up_base, max_tilt_rad, expected_sides_m: as ``cost_terms``.

    Returns:
        ``PickChoice`` (index -1 when no candidate is usable or n = 0; ties: the lowest
        index). jit (n static).
    """
    terms = cost_terms(
        faces,
        distance=distance,
        up_base=up_base,
        max_tilt_rad=max_tilt_rad,
        expected_sides_m=expected_sides_m,
    )
    ok = jnp.asarray(faces.ok, bool)
    costs = pick_costs(terms, weights, ok)
    if ok.shape[0] == 0:
        return PickChoice(index=jnp.asarray(-1, jnp.int32), costs=costs, terms=terms)
    index = jnp.where(jnp.any(ok), jnp.argmin(costs).astype(jnp.int32), jnp.int32(-1))
    return PickChoice(index=index, costs=costs, terms=terms)


def pick_success_fn(
    terms_per_bin: Sequence[np.ndarray],
    picked_per_bin: Sequence[np.ndarray],
    *,
    ok_per_bin: Sequence[np.ndarray] | None = None,
) -> Callable[[np.ndarray], float]:
    """A success function for ``fit_cost_weights`` from simulated picks of training bins.

    For each bin b the candidates' terms ``terms_per_bin[b]`` ((n_b, 3), ``cost_terms``)
    and whether picking candidate i succeeds (``picked_per_bin[b][i]``, e.g. ``judge_suction``
    or ``judge_pick`` on the simulated scene's truth) are computed once; the returned
    function maps weights (3,) to the fraction of bins whose eq. 3 choice succeeds (a bin
    with no usable candidate counts as a failure; ties pick the lowest index). numpy.

    Args:
        terms_per_bin: per bin, (n_b, 3) float terms in [0, 1].
        picked_per_bin: per bin, (n_b,) bool pick outcomes.
        ok_per_bin: per bin, (n_b,) bool usable candidates (default all).

    Returns:
        ``success(weights) -> float`` in [0, 1].
    """
    if len(terms_per_bin) != len(picked_per_bin) or len(terms_per_bin) == 0:
        raise InputError(
            f"need one terms and one picked array per training bin (at least one bin), got"
            f" {len(terms_per_bin)} and {len(picked_per_bin)}"
        )
    oks = [None] * len(terms_per_bin) if ok_per_bin is None else list(ok_per_bin)
    bins = []
    for b, (t, p, o) in enumerate(zip(terms_per_bin, picked_per_bin, oks, strict=True)):
        t = np.asarray(t, np.float64).reshape(-1, 3)
        p = np.asarray(p, bool).reshape(-1)
        o = np.ones(len(p), bool) if o is None else np.asarray(o, bool).reshape(-1)
        if not (len(t) == len(p) == len(o)) or not np.all(np.isfinite(t)):
            raise InputError(f"bin {b}: terms, picked and ok must be finite, of one length n_b")
        bins.append((t, p, o))

    def success(weights: np.ndarray) -> float:
        w = np.asarray(_check_weights(weights))
        hits = 0
        for t, p, o in bins:
            if o.any():
                c = np.where(o, t @ w, np.inf)
                hits += bool(p[int(np.argmin(c))])
        return hits / len(bins)

    return success


def _simplex_grid(m: int) -> list[np.ndarray]:
    return [
        np.array([i, j, m - i - j], np.float64) / m for i in range(m + 1) for j in range(m + 1 - i)
    ]


def fit_cost_weights(
    success_fn: Callable[[np.ndarray], float],
    *,
    grid_step: float = 0.1,
    min_step: float = 1e-3,
    max_evals: int = 400,
) -> WeightFit:
    """The eq. 2 weights ``(delta, rho, lambda)`` maximising a black-box success function.

    SYNOPSIS
        fit = fit_cost_weights(pick_success_fn(terms_per_bin, picked_per_bin))
        fit.weights, fit.success

    Deterministic two-stage search on the simplex ``delta + rho + lambda = 1``, each >= 0:

    1. Coarse grid: every ``(i, j, m - i - j) / m`` with ``m = 1 / grid_step`` (66 points
       for 0.1), in lexicographic order; the first maximum wins.
    2. Local refinement (compass / pattern search on the simplex): from the best point with
       step ``h = grid_step / 2``, try the six moves ``w + s (e_a - e_b)`` (a != b, in the
       fixed order (0,1), (0,2), (1,0), (1,2), (2,0), (2,1); ``s = min(h, w_b)``, so the
       point stays on the simplex); move to the best of them when it improves the success by
       more than 1e-12, else halve ``h``; stop when ``h < min_step`` or after ``max_evals``
       distinct evaluations. Values are cached, so no weight is evaluated twice.

    A piecewise-constant success (a fraction of bins) is handled: the grid finds the best
    plateau to ``grid_step``, the refinement only moves on strict improvement.

    Args:
        success_fn: maps (3,) float64 weights on the simplex to a finite float (higher is
            better), e.g. the simulated pick success rate over training bins.
        grid_step: the coarse grid's spacing (1 / grid_step an integer >= 1).
        min_step: the refinement's final step.
        max_evals: the most success-function calls in all.

    Returns:
        ``WeightFit`` (weights (3,) float64 summing to 1, success, evaluations).

    Raises:
        InputError: bad options, or a success value that is not a finite number.
    """
    m = round(1.0 / grid_step) if grid_step > 0 else 0
    bad_grid = m < 1 or abs(m * grid_step - 1.0) > 1e-9
    if bad_grid or not (0 < min_step <= grid_step) or max_evals < 1:
        raise InputError(
            f"need 1 / grid_step an integer >= 1, 0 < min_step <= grid_step and max_evals >= 1,"
            f" got grid_step={grid_step}, min_step={min_step}, max_evals={max_evals}"
        )
    cache: dict[tuple, float] = {}

    def f(w: np.ndarray) -> float | None:
        key = tuple(np.round(w, 12))
        if key not in cache:
            if len(cache) >= max_evals:
                return None
            v = success_fn(np.asarray(w, np.float64).copy())
            try:
                v = float(v)
            except (TypeError, ValueError):
                v = math.nan
            if not math.isfinite(v):
                raise InputError(
                    f"success_fn returned {v!r} at weights {w.tolist()}; need a finite float"
                )
            cache[key] = v
        return cache[key]

    best_w, best = None, -math.inf
    for w in _simplex_grid(m):
        v = f(w)
        if v is None:
            break
        if v > best:
            best_w, best = w, v
    moves = [(a, b) for a in range(3) for b in range(3) if a != b]
    h = 0.5 * grid_step
    while h >= min_step and len(cache) < max_evals:
        cand_w, cand = None, best
        for a, b in moves:
            s = min(h, best_w[b])
            if s <= 0.0:
                continue
            w = best_w.copy()
            w[a] += s
            w[b] -= s
            w = np.clip(w, 0.0, 1.0)
            w /= w.sum()
            v = f(w)
            if v is None:
                break
            if v > cand + 1e-12:
                cand_w, cand = w, v
        if cand_w is None:
            h *= 0.5
        else:
            best_w, best = cand_w, cand
    return WeightFit(weights=best_w, success=best, evaluations=len(cache))
