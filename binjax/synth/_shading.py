"""Procedural textures and the sensor model (float32 image processing unless the caller's
dtype is float64).

Textures are functions of a hit point's coordinates in its object frame (m), so a texture
moves with its box: wood grain (rings about an axis along the box's length), printed text
(paper), corrugation (cardboard), weave (cloth), brushing (metal), two-scale value noise
(``random``: blob texture SIFT finds features in) and plain.
"""

import jax
import jax.numpy as jnp

from ._scene import CARDBOARD, CLOTH, METAL, PAPER, PLAIN, PLASTIC, RANDOM, WOOD


def _hash(ix, iy, seed):
    """Integer hash of lattice cells -> uniform [0, 1) (uint32 arithmetic, wraps)."""
    h = ix.astype(jnp.uint32) * jnp.uint32(0x27D4EB2D)
    h = h ^ (iy.astype(jnp.uint32) * jnp.uint32(0x165667B1))
    h = h ^ seed.astype(jnp.uint32) * jnp.uint32(0x9E3779B9)
    h = h ^ (h >> 15)
    h = h * jnp.uint32(0x2C1B3C6D)
    h = h ^ (h >> 12)
    h = h * jnp.uint32(0x297A2D39)
    h = h ^ (h >> 15)
    return (h >> 8).astype(jnp.float32) * (1.0 / 16777216.0)


def _wave(x):
    """A smooth periodic bump, period 1, in [0, 1] (peak at half-periods): a cheap stand-in
    for ``(1 - cos(2 pi x)) / 2`` (C1, polynomial; XLA's float32 sin/cos cost far more)."""
    f = x - jnp.floor(x)
    g = f * (1.0 - f)
    return 16.0 * g * g


def _value_noise(u, v, cell, seed):
    """Bilinear value noise on a lattice of ``cell`` metres, values in [0, 1)."""
    x, y = u / cell, v / cell
    ix, iy = jnp.floor(x), jnp.floor(y)
    fx, fy = x - ix, y - iy
    fx = fx * fx * (3 - 2 * fx)
    fy = fy * fy * (3 - 2 * fy)
    ix, iy = ix.astype(jnp.int32), iy.astype(jnp.int32)
    a = _hash(ix, iy, seed)
    b = _hash(ix + 1, iy, seed)
    c = _hash(ix, iy + 1, seed)
    d = _hash(ix + 1, iy + 1, seed)
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def texture_factor(code, used, p_obj, face, params, seed):
    """Albedo multiplier of each hit from its texture (float32, shape of ``code``).

    Args:
        code: texture code per pixel (``TEXTURES``), int.
        used: static tuple of codes to evaluate (others give 1).
        p_obj: (x, y, z) tuple of hit coordinates in the object frame (m).
        face: face code per pixel (0..5 = +x, -x, +y, -y, +z, -z).
        params: (4,) tuple of per-pixel texture parameters.
        seed: per-pixel integer seed (the object's slot).
    """
    x, y, z = p_obj
    ax = face // 2
    u = jnp.where(ax == 0, y, x)  # in-face coordinates
    v = jnp.where(ax == 2, y, z)
    s = seed * 8 + face
    out = jnp.ones_like(x)
    for c in used:
        if c == WOOD:
            ry, rz = y - params[0], z + params[1]
            r = jnp.sqrt(ry * ry + rz * rz) + 0.003 * _wave(x * 6.0 + params[2])
            g = 1.0 - _wave(r / (0.0035 * params[3]))
            f = 0.84 + 0.16 * (1.0 - g * g * g) + 0.03 * _wave(r / 0.0007)
        elif c == PAPER:
            row = jnp.floor(y / 0.006)
            fr = y / 0.006 - row
            col = jnp.floor(x / 0.0025)
            ink = (
                (fr > 0.25)
                & (fr < 0.75)
                & (_hash(col, row, s) > 0.35)
                & (_hash(jnp.floor(col / 5), row, s + 1) > 0.2)
                & (ax == 2)
            )
            f = jnp.where(ink, 0.18, 1.0)
        elif c == CARDBOARD:
            f = 0.92 + 0.06 * _wave(u / 0.004) + 0.06 * _value_noise(u, v, 0.002, s)
        elif c == PLASTIC:
            f = 0.95 + 0.1 * _value_noise(u, v, 0.01, s)
        elif c == CLOTH:
            w = 4.0 * (_wave(u / 0.0015) - 0.5) * (_wave(v / 0.0015) - 0.5)
            f = 0.85 + 0.15 * w + 0.1 * _value_noise(u, v, 0.004, s)
        elif c == METAL:
            f = 0.88 + 0.1 * _wave(v / 0.0004 + 0.5 * _wave(u * 5.0))
        elif c == RANDOM:
            n = 0.6 * _value_noise(u, v, 0.004, s) + 0.4 * _value_noise(u, v, 0.0015, s + 3)
            f = jnp.clip(0.25 + 1.3 * n, 0.1, 1.4)
        elif c == PLAIN:
            f = jnp.ones_like(x)
        else:
            raise ValueError(f"unknown texture code {c}")
        out = jnp.where(code == c, f.astype(out.dtype), out)
    return out


def gaussian_blur(img, sigma_px: float):
    """Separable Gaussian blur of (H, W[, C]) with edge replication (sigma static, px)."""
    r = max(1, int(round(3 * sigma_px)))
    x = jnp.arange(-r, r + 1, dtype=img.dtype)
    w = jnp.exp(-0.5 * (x / sigma_px) ** 2)
    w = w / w.sum()

    def conv1(a, axis):
        pad = [(0, 0)] * a.ndim
        pad[axis] = (r, r)
        a = jnp.pad(a, pad, mode="edge")
        n = a.shape[axis] - 2 * r
        acc = 0.0
        for i in range(2 * r + 1):
            acc = acc + w[i] * jax.lax.slice_in_dim(a, i, i + n, axis=axis)
        return acc

    return conv1(conv1(img, 0), 1)


def _approx_normal(key, shape, dtype):
    """Standard normal draws, approximated by the sum of the four bytes of one random 32-bit
    word (Irwin-Hall of 4, mean 0, variance 1; tails cut at +-3.5 sigma): a quarter of the
    cost of ``jax.random.normal`` (no erfinv) and plenty for sensor noise."""
    b = jax.random.bits(key, shape, jnp.uint32)
    m = jnp.uint32(0xFF)
    s = (b & m) + ((b >> 8) & m) + ((b >> 16) & m) + (b >> 24)
    return (s.astype(dtype) - 510.0) * (1.0 / 147.8).__float__()


def sensor(key, radiance, *, noise=True, full_well_e=6000.0, read_noise_e=8.0, blur_px=0.0):
    """Radiance (1.0 = full scale) -> 8-bit pixels: optional blur, shot + read noise, clip.

    Shot noise is Poisson in electrons, drawn as a Gaussian of variance ``e`` (plus the read
    noise variance); the values are then rounded to 0..255 (uint8).

    Args:
        key: PRNG key (used only when ``noise``).
        radiance: (H, W) or (H, W, 3) float.
        noise: add shot and read noise.
        full_well_e: electrons at full scale.
        read_noise_e: read noise (electrons, 1 sigma).
        blur_px: Gaussian blur sigma (px), 0 = none (static).
    """
    v = radiance
    if blur_px > 0:
        v = gaussian_blur(v, blur_px)
    if noise:
        e = jnp.maximum(v, 0.0) * full_well_e
        sd = jnp.sqrt(e + read_noise_e**2)
        e = e + sd * _approx_normal(key, v.shape, v.dtype)
        v = e / full_well_e
    return jnp.clip(jnp.round(v * 255.0), 0, 255).astype(jnp.uint8)


__all__ = [
    "texture_factor",
    "sensor",
    "gaussian_blur",
    "WOOD",
    "PAPER",
    "CARDBOARD",
    "PLASTIC",
    "CLOTH",
    "METAL",
    "RANDOM",
    "PLAIN",
]
