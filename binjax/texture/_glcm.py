"""Gray-level co-occurrence matrices and their texture features (paper 003, Table 1).

The counting follows ``skimage.feature.graycomatrix`` (0.26) step for step: for distance
``d`` and angle ``a`` the offset is ``dr = round(sin(a) d)`` rows and ``dc = round(cos(a) d)``
columns, ``round`` being C's ``(int)(x + 0.5)`` for ``x > 0`` and ``(int)(x - 0.5)`` otherwise
(half away from zero, after float64 rounding of ``x +- 0.5``); every pair ``(r, c) ->
(r + dr, c + dc)`` with both pixels inside the image adds 1 to ``P[image[r, c],
image[r + dr, c + dc]]``. Rows grow downwards, so ``a = pi/2`` pairs a pixel with the one
*below* it (skimage's docstring says "above"; its code, and this one, take the row below).
"""

import functools
import math
from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Real

from ..errors import InputError

_STD_EPS = 1e-15  # skimage's graycoprops: a std below this makes the correlation 1


def _round_half_away(x: float) -> int:
    # Cython's ``round`` of skimage._shared.interpolation: (Py_ssize_t)(x +- 0.5).
    return int(x + 0.5) if x > 0.0 else int(x - 0.5)


def glcm_offsets(
    *, distances: Sequence[int | float] | ArrayLike, angles: Sequence[int | float] | ArrayLike
) -> tuple[tuple[tuple[int, int], ...], ...]:
    """The integer pixel offsets ``(dr, dc)`` that :func:`glcm` uses, as skimage rounds them.

    Args:
        distances: (nd,) pixel distances (any real numbers, as skimage).
        angles: (na,) angles in radians; 0 = the pixel to the right, pi/2 = the pixel below
            (rows grow downwards), pi/4 = down-right, 3 pi/4 = down-left.

    Returns:
        ``offsets[d][a] = (dr, dc)``: ``dr = round(sin(a) d)``, ``dc = round(cos(a) d)`` with
        skimage's half-away-from-zero rounding; pairs are ``(r, c) -> (r + dr, c + dc)``.
    """
    ds, angs = _check_offsets(distances, angles)
    return tuple(
        tuple((_round_half_away(math.sin(a) * d), _round_half_away(math.cos(a) * d)) for a in angs)
        for d in ds
    )


def _check_offsets(distances, angles) -> tuple[tuple[float, ...], tuple[float, ...]]:
    out = []
    for name, v in (("distances", distances), ("angles", angles)):
        if isinstance(v, jax.core.Tracer):
            raise InputError(
                f"{name} must be concrete numbers (they fix the offsets and the output shape);"
                " pass them as a Python list / numpy array, not a traced JAX value"
            )
        arr = np.asarray(v, dtype=np.float64)
        if arr.ndim != 1 or arr.size == 0:
            raise InputError(
                f"{name}: expected a non-empty 1-D list of numbers, got shape {arr.shape};"
                f" e.g. {name}=[1]" + (" or [0, np.pi / 2]" if name == "angles" else "")
            )
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name}: every value must be finite, got {arr.tolist()}")
        out.append(tuple(float(x) for x in arr))
    return out[0], out[1]


def _check_glcm_input(image, levels, mask):
    if isinstance(levels, bool) or not isinstance(levels, int | np.integer) or levels < 1:
        raise InputError(f"levels must be a positive int (e.g. 256 for uint8), got {levels!r}")
    levels = int(levels)
    if not isinstance(image, jax.Array | np.ndarray):
        image = np.asarray(image)
    shape, dtype = tuple(image.shape), np.dtype(image.dtype)
    if len(shape) != 2:
        raise InputError(
            f"image: expected one (H, W) gray image, got shape {shape}; batch with jax.vmap"
        )
    if shape[0] == 0 or shape[1] == 0:
        raise InputError(f"image is empty (shape {shape}); pass a real image")
    if dtype == np.bool_ or not np.issubdtype(dtype, np.integer):
        raise InputError(
            f"image: expected integer gray levels in [0, levels), got dtype {dtype};"
            " quantise first, e.g. np.clip(np.floor(x * levels), 0, levels - 1).astype(np.int32)"
            " for x in [0, 1], or img.astype(np.uint8) for a 0..255 image"
        )
    if not isinstance(image, jax.core.Tracer) and image.size:
        lo, hi = int(np.min(image)), int(np.max(image))
        if lo < 0 or hi >= levels:
            raise InputError(
                f"image: gray values must lie in [0, levels) = [0, {levels}), got min {lo},"
                f" max {hi}; pass levels={hi + 1} or requantise the image into [0, levels)"
            )
    if mask is not None:
        if not isinstance(mask, jax.Array | np.ndarray):
            mask = np.asarray(mask)
        if tuple(mask.shape) != shape:
            raise InputError(
                f"mask has shape {tuple(mask.shape)} but the image has shape {shape};"
                " pass a bool mask of the image's size (one per image when vmapping)"
            )
        if np.dtype(mask.dtype) != np.bool_:
            raise InputError(
                f"mask: expected a bool array, got dtype {np.dtype(mask.dtype)};"
                " pass e.g. mask != 0"
            )
    return image, levels, mask


def _pair_counts(img, valid, dr: int, dc: int, levels: int):
    # (levels, levels) float64 counts of the pairs (r, c) -> (r + dr, c + dc).
    h, w = img.shape
    r0, r1 = max(0, -dr), min(h, h - dr)
    c0, c1 = max(0, -dc), min(w, w - dc)
    if r1 <= r0 or c1 <= c0:  # static: the offset leaves the image, no pair at all
        return jnp.zeros((levels, levels), jnp.float64)
    i = img[r0:r1, c0:c1]
    j = img[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    ok = valid[r0:r1, c0:c1] & valid[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
    flat = (i * levels + j).reshape(-1)
    flat = jnp.where(ok.reshape(-1), flat, 0)
    weights = ok.reshape(-1).astype(jnp.float64)
    counts = jnp.zeros(levels * levels, jnp.float64).at[flat].add(weights)
    return counts.reshape(levels, levels)


@functools.partial(jax.jit, static_argnames=("offsets", "levels", "symmetric", "normed"))
def _glcm(image, mask, *, offsets, levels, symmetric, normed):
    img = image.astype(jnp.int64)
    inside = (img >= 0) & (img < levels)  # skimage's loop skips values outside [0, levels)
    valid = inside if mask is None else inside & mask
    per_d = []
    for row in offsets:
        per_d.append(jnp.stack([_pair_counts(img, valid, dr, dc, levels) for dr, dc in row], -1))
    P = jnp.stack(per_d, -2)  # (L, L, nd, na)
    if symmetric:
        P = P + jnp.transpose(P, (1, 0, 2, 3))
    if normed:
        sums = jnp.sum(P, axis=(0, 1), keepdims=True)
        P = P / jnp.where(sums == 0, 1.0, sums)
    return P


def glcm(
    image: ArrayLike,  # (H, W) integer gray levels in [0, levels); checked, InputError
    *,
    distances: Sequence[int | float] | ArrayLike,
    angles: Sequence[int | float] | ArrayLike,
    levels: int,
    symmetric: bool = False,
    normed: bool = False,
    mask: ArrayLike | None = None,  # (H, W) bool; checked, InputError
) -> Float[Array, "levels levels nd na"]:
    """Gray-level co-occurrence matrix, as ``skimage.feature.graycomatrix``.

    ``P[i, j, d, a]`` = number of pixel pairs ``(r, c) -> (r + dr, c + dc)``, both inside
    the image (and, with ``mask``, both inside the mask), with ``image[r, c] = i`` and
    ``image[r + dr, c + dc] = j``; ``(dr, dc)`` from :func:`glcm_offsets` (``dr =
    round(sin(a) d)`` rows down, ``dc = round(cos(a) d)`` columns right, skimage's rounding).
    Paper 003 (Faibish et al.) computes its Table 1 texture features from this matrix.

    Args:
        image: (H, W) integer array (any integer dtype, not bool) of gray levels in
            ``[0, levels)``. Checked on the host when concrete; under ``jit`` / ``vmap``
            values outside ``[0, levels)`` are skipped, as skimage's loop skips them.
        distances: (nd,) pixel distances; static (a Python list / numpy array).
        angles: (na,) angles in radians; static. 0 = right, pi/4 = down-right, pi/2 = down,
            3 pi/4 = down-left.
        levels: number of gray levels L (static).
        symmetric: add the transpose (``P + P^T``: each pair counted both ways).
        normed: divide each ``P[:, :, d, a]`` by its sum (a sum of 0 is left at 0).
        mask: optional (H, W) bool; a pair counts only if *both* its pixels are True.

    Returns:
        (L, L, nd, na) float64: integer counts (exact), or frequencies summing to 1 per
        ``(d, a)`` when ``normed``. Equal to skimage's (uint32 / float64) output.

    ``jit``: close over the options, e.g. ``jax.jit(lambda im: glcm(im, distances=[1],
    angles=[0.0], levels=8))``; ``vmap`` over a batch of images (and masks) of one shape.
    """
    ds, angs = _check_offsets(distances, angles)
    image, levels, mask = _check_glcm_input(image, levels, mask)
    offsets = glcm_offsets(distances=ds, angles=angs)
    return _glcm(
        jnp.asarray(image),
        None if mask is None else jnp.asarray(mask),
        offsets=offsets,
        levels=levels,
        symmetric=bool(symmetric),
        normed=bool(normed),
    )


class GLCMFeatures(eqx.Module):
    """Texture features of one normalised co-occurrence matrix ``p`` (or a stack of them).

    Every field has the shape of ``P.shape[2:]``: () for an (L, L) matrix, (nd, na) for
    :func:`glcm`'s output. ``i, j`` run over the gray levels ``0..L-1``; ``mu = sum i p``,
    ``sigma^2 = sum (i - mu)^2 p`` (row marginal), ``log`` natural.

    Paper 003, Table 1 (Faibish et al.; exponents ``k``, ``l`` are :func:`glcm_features`
    options):
        uniformity: ``sum p^2`` ("uniformity of energy"; equals ``ASM``).
        entropy: ``-sum p log p`` (0 log 0 = 0; also skimage's ``entropy``).
        paper_contrast: ``sum |i - j|^k p^l`` (equals ``contrast`` at k = 2, l = 1).
        inverse_difference_moment: ``sum_{i != j} p^l / |i - j|^k``.
        paper_correlation: ``sum (i - mu)(j - mu) p / sigma^2``: one mean and variance
            (rows), where skimage uses both marginals; equal to ``correlation`` when ``p``
            is symmetric. 1 where ``sigma < 1e-15`` (skimage's rule).
        paper_homogeneity: ``sum p / (1 + |i - j|)`` (skimage's ``homogeneity`` divides by
            ``1 + (i - j)^2`` instead).
        cluster_tendency: ``sum (i + j - 2 mu)^k p``.

    skimage's ``graycoprops`` (0.26), same names and formulas:
        contrast ``sum (i - j)^2 p``; dissimilarity ``sum |i - j| p``; homogeneity
        ``sum p / (1 + (i - j)^2)``; ASM ``sum p^2``; energy ``sqrt(ASM)``; correlation
        ``sum (i - mu_i)(j - mu_j) p / (sigma_i sigma_j)`` (1 where either sigma < 1e-15);
        entropy; mean ``mu_i``; variance ``sigma_i^2``; std ``sigma_i``.
    """

    uniformity: Array
    entropy: Array
    paper_contrast: Array
    inverse_difference_moment: Array
    paper_correlation: Array
    paper_homogeneity: Array
    cluster_tendency: Array
    contrast: Array
    dissimilarity: Array
    homogeneity: Array
    ASM: Array
    energy: Array
    correlation: Array
    mean: Array
    variance: Array
    std: Array


PAPER_FEATURES = (
    "uniformity",
    "entropy",
    "paper_contrast",
    "inverse_difference_moment",
    "paper_correlation",
    "paper_homogeneity",
    "cluster_tendency",
)
SKIMAGE_FEATURES = (
    "contrast",
    "dissimilarity",
    "homogeneity",
    "ASM",
    "energy",
    "correlation",
    "entropy",
    "mean",
    "variance",
    "std",
)


def _check_exponent(
    name: str, v, *, integer: bool = False, positive: bool = False, nonneg: bool = False
) -> None:
    if isinstance(v, jax.core.Tracer | jax.Array):
        raise InputError(f"{name} must be a concrete Python number (it is static), got {v!r}")
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise InputError(f"{name} must be a number, got {v!r}")
    bad = (positive and not float(v) > 0) or (nonneg and not float(v) >= 0)
    if not math.isfinite(float(v)) or bad:
        kind = " > 0" if positive else " >= 0" if nonneg else ""
        raise InputError(f"{name} must be a finite number{kind}, got {v!r}")
    if integer and float(v) != int(v):
        raise InputError(
            f"{name} must be an integer (a power of the signed i + j - 2 mu), got {v!r}"
        )


def glcm_features(
    P: Real[ArrayLike, "L L *rest"],
    *,
    contrast_k: float | int = 2.0,
    contrast_l: float | int = 1.0,
    idm_k: float | int = 2.0,
    idm_l: float | int = 1.0,
    cluster_k: int = 2,
) -> GLCMFeatures:
    """Paper 003's seven texture features (its Table 1) and skimage's ``graycoprops`` set.

    ``P`` is first normalised over its first two axes (``p = P / sum P``; a sum of 0 is left
    at 0), as ``graycoprops`` does, so raw counts and :func:`glcm` ``normed=True`` output give
    the same features. See :class:`GLCMFeatures` for every formula and how the paper's
    ``paper_*`` ones differ from skimage's of the same root name.

    The paper states no exponents: the defaults are the usual ones of the textbook form it
    copies (Sonka et al., kappa = 2, lambda = 1): ``paper_contrast`` ``k = 2, l = 1`` (then
    equal to skimage's ``contrast``), ``inverse_difference_moment`` ``k = 2, l = 1``,
    ``cluster_tendency`` ``k = 2``.

    Args:
        P: (L, L) or (L, L, ...) co-occurrence matrix (counts or frequencies, any real
            dtype), e.g. :func:`glcm`'s (L, L, nd, na).
        contrast_k, contrast_l: ``paper_contrast = sum |i - j|^k p^l`` (``k >= 0``,
            ``l > 0``).
        idm_k, idm_l: ``inverse_difference_moment = sum_{i != j} p^l / |i - j|^k``
            (``l > 0``).
        cluster_k: integer ``k`` of ``cluster_tendency = sum (i + j - 2 mu)^k p``.
        The exponents are static: concrete Python numbers (one compile per set).

    Returns:
        :class:`GLCMFeatures`, every field float64 of shape ``P.shape[2:]`` (dimensionless;
        ``mean`` in gray levels, ``variance`` in levels^2). jit / vmap / grad in ``P``.
    """
    if not isinstance(P, jax.core.Tracer):
        shape = tuple(np.shape(P))
        if len(shape) < 2 or shape[0] != shape[1] or shape[0] == 0:
            raise InputError(
                f"P: expected a square (L, L) or (L, L, nd, na) matrix, got shape {shape}"
            )
    _check_exponent("contrast_k", contrast_k, nonneg=True)
    _check_exponent("idm_k", idm_k)
    _check_exponent("contrast_l", contrast_l, positive=True)
    _check_exponent("idm_l", idm_l, positive=True)
    _check_exponent("cluster_k", cluster_k, integer=True)
    return _features(
        jnp.asarray(P).astype(jnp.float64),
        contrast_k=float(contrast_k),
        contrast_l=float(contrast_l),
        idm_k=float(idm_k),
        idm_l=float(idm_l),
        cluster_k=int(cluster_k),
    )


@functools.partial(
    jax.jit, static_argnames=("contrast_k", "contrast_l", "idm_k", "idm_l", "cluster_k")
)
def _features(P, *, contrast_k, contrast_l, idm_k, idm_l, cluster_k) -> GLCMFeatures:
    L = P.shape[0]
    extra = (1,) * (P.ndim - 2)
    sums = jnp.sum(P, axis=(0, 1), keepdims=True)
    p = P / jnp.where(sums == 0, 1.0, sums)
    levels = np.arange(L, dtype=np.float64)
    I = jnp.asarray(levels.reshape((L, 1) + extra))  # noqa: E741
    J = jnp.asarray(levels.reshape((1, L) + extra))
    absdiff = np.abs(levels[:, None] - levels[None, :]).reshape((L, L) + extra)
    off_diag = absdiff > 0

    def total(x):
        return jnp.sum(x, axis=(0, 1))

    asm = total(p**2)
    positive = p > 0
    entropy = -total(jnp.where(positive, p * jnp.log(jnp.where(positive, p, 1.0)), 0.0))

    mu_i = total(I * p)
    mu_j = total(J * p)
    di = I - mu_i
    dj = J - mu_j
    var_i = total(p * di**2)
    var_j = total(p * dj**2)
    std_i = jnp.sqrt(var_i)
    std_j = jnp.sqrt(var_j)
    cov = total(p * di * dj)
    flat = (std_i < _STD_EPS) | (std_j < _STD_EPS)
    correlation = jnp.where(flat, 1.0, cov / jnp.where(flat, 1.0, std_i * std_j))

    paper_cov = total(p * di * (J - mu_i))
    paper_flat = std_i < _STD_EPS
    paper_correlation = jnp.where(paper_flat, 1.0, paper_cov / jnp.where(paper_flat, 1.0, var_i))

    absdiff_j = jnp.asarray(absdiff)
    with np.errstate(divide="ignore"):
        idm_weight = jnp.asarray(np.where(off_diag, np.abs(absdiff) ** -idm_k, 0.0))

    return GLCMFeatures(
        uniformity=asm,
        entropy=entropy,
        paper_contrast=total(jnp.asarray(absdiff**contrast_k) * _power(p, contrast_l)),
        inverse_difference_moment=total(idm_weight * _power(p, idm_l)),
        paper_correlation=paper_correlation,
        paper_homogeneity=total(p / (1.0 + absdiff_j)),
        cluster_tendency=total((I + J - 2.0 * mu_i) ** cluster_k * p),
        contrast=total(p * jnp.asarray(absdiff**2)),
        dissimilarity=total(p * absdiff_j),
        homogeneity=total(p * jnp.asarray(1.0 / (1.0 + absdiff**2))),
        ASM=asm,
        energy=jnp.sqrt(asm),
        correlation=correlation,
        mean=mu_i,
        variance=var_i,
        std=std_i,
    )


def _power(p, l: float):
    # p ** l (l > 0, so 0 ** l = 0); l = 1 keeps p itself (exact, smooth).
    if l == 1.0:
        return p
    return jnp.where(p > 0, jnp.where(p > 0, p, 1.0) ** l, 0.0)
