"""Smooth (differentiable) histogram thresholds that tend to ATOT / Otsu as temperature -> 0.

For joint fitting (e.g. the threshold and the MLP together): every function here is smooth in
the pixel values and in its inputs for a temperature > 0; at temperature -> 0 each converges
to its exact counterpart in ``_threshold`` (tests/test_segment.py checks the limit as a rate).
``soft_atot_level_windowed`` is ``soft_atot_level`` evaluated on a window of levels about each
pixel (equal to rounding, far fewer terms: for fitting loops). Float64 throughout.
"""

import math

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Real

from ..errors import InputError
from ._threshold import LEVELS, combine_levels


def _check_temperature(temperature) -> None:
    if isinstance(temperature, int | float) and not temperature > 0:
        raise InputError(f"temperature must be > 0 (gray levels), got {temperature}")


def soft_histogram(
    img: Real[ArrayLike, "H W"], *, temperature: float = 0.05
) -> Float[Array, " 256"]:
    """Soft counts of the 256 gray levels: each pixel x adds
    ``sigmoid((x - g + 1/2) / tau) - sigmoid((x - g - 1/2) / tau)`` to level g.

    As tau -> 0 this is the indicator of ``round(x) == g``, so for integer images the soft
    counts converge to ``histogram`` (exponentially: the error is about ``exp(-1 / (2 tau))``
    per pixel).

    Args:
        img: (H, W) gray values (float, 0..255 scale; uint8 is converted).
        temperature: tau in gray levels, > 0.

    Returns:
        (256,) float64 soft counts. jit / vmap / grad.
    """
    _check_temperature(temperature)
    x = jnp.asarray(img, jnp.float64).reshape(-1, 1)
    g = jnp.arange(LEVELS, dtype=jnp.float64)
    w = jax.nn.sigmoid((x - g + 0.5) / temperature) - jax.nn.sigmoid((x - g - 0.5) / temperature)
    return jnp.sum(w, axis=0)


def _soft_log_count(c, temperature):
    # log(max(c, 1)) smoothed: 0 at c = 0 (ATOT's "counts != 0" rule) and ln(c) for c >= 1 in
    # the limit; log(1 + tau * softplus((c - 1) / tau)).
    return jnp.log1p(temperature * jax.nn.softplus((c - 1.0) / temperature))


def soft_atot_level(img: Real[ArrayLike, "H W"], *, temperature: float = 0.05) -> Float[Array, ""]:
    """Smooth ATOT level: ``(1/256) sum_g g * log(1 + tau softplus((c_g - 1) / tau))`` with
    soft counts ``c_g`` (``soft_histogram``).

    Tends to ``atot_level`` as tau -> 0; the error is linear in tau (about
    ``0.69 tau sum_{g: c_g = 1} g / 256``) once the counts have converged.

    Args:
        img: (H, W) gray values (0..255 scale).
        temperature: tau, > 0.

    Returns:
        () float64 gray level. jit / vmap / grad.
    """
    c = soft_histogram(img, temperature=temperature)
    g = jnp.arange(LEVELS, dtype=jnp.float64)
    return jnp.sum(g * _soft_log_count(c, temperature)) / LEVELS


def _window(temperature: float) -> int:
    # levels beyond +-K of round(x) get less than sigmoid(-K / tau) <= exp(-36) of a pixel
    return max(1, math.ceil(36.0 * float(temperature)))


def soft_atot_level_windowed(
    img: Real[ArrayLike, "H W"], *, temperature: float = 0.05
) -> Float[Array, ""]:
    """``soft_atot_level`` with each pixel's soft count spread only over the ``2 K + 1``
    levels within ``K = max(1, ceil(36 tau))`` of its rounded value: the levels dropped get
    less than ``sigmoid(-K / tau) <= exp(-36)`` of a count each, so this is the same function
    (value and gradient) to float64 rounding, with ``256 / (2 K + 1)`` times fewer terms
    (O(H W K), not O(H W 256): 51x at tau 0.05, the default).

    Args:
        img: (H, W) gray values (float, 0..255 scale; uint8 is converted).
        temperature: tau in gray levels, > 0; a Python number (static: it sets K). Below
            about 3.5 the window is narrower than the 256 levels.

    Returns:
        () float64 gray level. jit / vmap / grad in the pixels (the window's position,
        ``round(x)``, carries no gradient; the weights do).
    """
    _check_temperature(temperature)
    tau = float(temperature)
    k = _window(tau)
    x = jnp.asarray(img, jnp.float64).reshape(-1, 1)
    g = jnp.round(jax.lax.stop_gradient(x)) + jnp.arange(-k, k + 1, dtype=jnp.float64)
    w = jax.nn.sigmoid((x - g + 0.5) / tau) - jax.nn.sigmoid((x - g - 0.5) / tau)
    idx = g.astype(jnp.int32)
    idx = jnp.where((idx >= 0) & (idx < LEVELS), idx, LEVELS)  # off the scale: dropped
    c = jnp.zeros(LEVELS + 1, jnp.float64).at[idx.reshape(-1)].add(w.reshape(-1))[:LEVELS]
    levels = jnp.arange(LEVELS, dtype=jnp.float64)
    return jnp.sum(levels * _soft_log_count(c, tau)) / LEVELS


def soft_atot_threshold(
    left: Real[ArrayLike, "H W"],
    right: Real[ArrayLike, "H W"],
    *,
    temperature: float = 0.05,
    combine: str = "min",
) -> Float[Array, ""]:
    """Smooth ATOT threshold of a pair: min (000) or max (001) of the two ``soft_atot_level``.

    Returns:
        () float64. jit / vmap / grad (the min/max has a one-sided gradient at ties).
    """
    if tuple(left.shape) != tuple(right.shape):
        raise InputError(f"left {left.shape} and right {right.shape} differ in size")
    a = soft_atot_level(left, temperature=temperature)
    b = soft_atot_level(right, temperature=temperature)
    return combine_levels(a, b, combine=combine)


def soft_otsu_level(img: Real[ArrayLike, "H W"], *, temperature: float = 1e-3) -> Float[Array, ""]:
    """Smooth Otsu level: soft-argmax over g of the between-class variance of the soft histogram.

    ``sigma_b(g) = (mu_T w(g) - mu(g))^2 / (w(g) (1 - w(g)))`` with ``w(g)`` the soft fraction
    of pixels ``<= g`` (0 where ``w`` is within FLT_EPSILON of 0 or 1, as OpenCV skips those
    levels); the level is ``sum_g g softmax(sigma_b / (tau max sigma_b) + log(c_g / (c_g + tau)))``
    (the occupancy term restricts the soft-argmax to used levels: ``sigma_b`` is flat across
    the empty levels after a used one, where OpenCV takes the first). Tends to Otsu's
    level (``otsu_level``) as tau -> 0 where the maximum is unique; tau scales both the
    histogram's bins (gray levels) and the softmax (relative variance).

    Args:
        img: (H, W) gray values (0..255 scale).
        temperature: tau, > 0.

    Returns:
        () float64 gray level. jit / vmap / grad.
    """
    c = soft_histogram(img, temperature=temperature)
    g = jnp.arange(LEVELS, dtype=jnp.float64)
    p = c / jnp.sum(c)
    w = jnp.cumsum(p)
    mu = jnp.cumsum(g * p)
    mu_t = mu[-1]
    eps = float(jnp.finfo(jnp.float32).eps)
    ok = (w > eps) & (w < 1.0 - eps)
    den = jnp.where(ok, w * (1.0 - w), 1.0)
    sigma_b = jnp.where(ok, (mu_t * w - mu) ** 2 / den, 0.0)
    scale = jnp.maximum(jnp.max(sigma_b), 1e-300)
    # soft occupancy c / (c + tau) -> 1 on used levels, 0 on empty ones: sigma_b is flat
    # across the empty levels after a used one, and OpenCV takes the first (used) level
    occupancy = jnp.log(c + 1e-300) - jnp.log(c + temperature)
    weights = jax.nn.softmax(sigma_b / (temperature * scale) + occupancy)
    return jnp.sum(weights * g)


def soft_binarise(
    img: Real[ArrayLike, "H W"], threshold: Float[ArrayLike, ""], *, temperature: float = 0.5
) -> Float[Array, "H W"]:
    """Sigmoid threshold ``sigmoid((img - T) / tau)``: tends to ``img > T`` as tau -> 0
    (0.5 exactly at ``img == T``).

    Args:
        img: (H, W) gray values.
        threshold: () gray level T.
        temperature: tau in gray levels, > 0.

    Returns:
        (H, W) float64 in (0, 1). jit / vmap / grad.
    """
    _check_temperature(temperature)
    return jax.nn.sigmoid((jnp.asarray(img, jnp.float64) - threshold) / temperature)
