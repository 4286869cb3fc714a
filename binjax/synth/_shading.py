"""Procedural textures and the sensor model (``Sensor``, ``sensor_image``: the one sensor of
every synthetic image; float32 image processing unless the caller's dtype is float64).

Textures are functions of a hit point's coordinates in its object frame (m), so a texture
moves with its box: wood grain (rings about an axis along the box's length), printed text
(paper), corrugation (cardboard), weave (cloth), brushing (metal), two-scale value noise
(``random``: blob texture SIFT finds features in) and plain.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp

from ..errors import InputError
from ..segment import gaussian_blur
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


def _approx_normal(key, shape, dtype):
    """Standard normal draws, approximated by the sum of the four bytes of one random 32-bit
    word (Irwin-Hall of 4, mean 0, variance 1; tails cut at +-3.5 sigma): a quarter of the
    cost of ``jax.random.normal`` (no erfinv) and plenty for sensor noise."""
    b = jax.random.bits(key, shape, jnp.uint32)
    m = jnp.uint32(0xFF)
    s = (b & m) + ((b >> 8) & m) + ((b >> 16) & m) + (b >> 24)
    return (s.astype(dtype) - 510.0) * (1.0 / 147.8).__float__()


SAMPLERS = ("irwin_hall", "normal")


@dataclasses.dataclass(frozen=True)
class Sensor:
    """The 8-bit camera sensor of every synthetic image (``sensor_image`` applies it).

    Fields:
        full_well_e: electrons at full scale (255 DN); shot noise is Poisson in electrons.
        read_noise_e: read noise, electrons (1 sigma).
        dark_dn: black level added to every pixel before the noise (DN).
        blur_sigma_px: Gaussian blur (px, 0 = none) before the noise (optics and pixel
            crosstalk), ``binjax.segment.gaussian_blur`` with replicated edges and
            ``ksize = 2 max(1, ceil(3 sigma)) + 1``.
        sampler: how the noise is drawn: ``"irwin_hall"`` (one fast approximate normal of the
            summed shot + read variance, in electrons: the bin renderer's) or ``"normal"``
            (``jax.random.normal``, shot and read noise drawn apart, in DN: the target
            captures'). The same model; each keeps its renderer's images byte for byte.

    The defaults are the bin cameras' (``render_view``); ``TARGET_SENSOR`` is the
    calibration captures' (20 e-/DN, 1 DN read noise, 4 DN black level, 0.6 px blur).
    """

    full_well_e: float = 6000.0
    read_noise_e: float = 8.0
    dark_dn: float = 0.0
    blur_sigma_px: float = 0.0
    sampler: str = "irwin_hall"

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise InputError(f"unknown sensor sampler {self.sampler!r}; choose one of {SAMPLERS}")

    @property
    def e_per_dn(self) -> float:
        """Electrons per DN (``full_well_e / 255``): shot-noise variance ``signal / e_per_dn``
        (DN^2)."""
        return self.full_well_e / 255.0

    @property
    def read_noise_dn(self) -> float:
        """Read noise in DN (1 sigma)."""
        return self.read_noise_e / self.e_per_dn


TARGET_SENSOR = Sensor(
    full_well_e=5100.0, read_noise_e=20.0, dark_dn=4.0, blur_sigma_px=0.6, sampler="normal"
)


def sensor_image(key, signal, sensor: Sensor = Sensor(), *, noise=True, full_scale=1.0):
    """Signal -> 8-bit pixels through ``sensor``: blur, black level, shot + read noise, rounding.

    The one sensor model of ``binjax.synth``: ``DN = round(clip(blur(signal) 255 / full_scale +
    dark_dn + n, 0, 255))`` with ``n ~ N(0, DN / e_per_dn + read_noise_dn^2)`` (shot noise
    drawn as a Gaussian of the Poisson variance). float32 unless ``signal`` is float64.

    Args:
        key: PRNG key (used only with ``noise``); the same key gives the same image.
        signal: (H, W) or (H, W, 3) float; ``full_scale`` is the signal of 255 DN.
        sensor: the ``Sensor``.
        noise: add shot and read noise (off: the image is only rounded).
        full_scale: 1.0 for radiance (the bin renderer), 255.0 for DN (target captures).
            Static, like ``sensor.blur_sigma_px`` and ``sensor.sampler``.

    Returns:
        (H, W[, 3]) uint8.
    """
    v = signal
    if sensor.blur_sigma_px > 0:
        r = max(1, math.ceil(3 * sensor.blur_sigma_px))
        v = gaussian_blur(v, ksize=2 * r + 1, sigma=sensor.blur_sigma_px, border="replicate",
                          dtype=v.dtype)  # fmt: skip
    if sensor.dark_dn:
        v = v + sensor.dark_dn * (full_scale / 255.0)
    if noise:
        e_per_unit = sensor.full_well_e / full_scale  # electrons per unit of signal
        if sensor.sampler == "irwin_hall":
            e = jnp.maximum(v, 0.0) * e_per_unit
            sd = jnp.sqrt(e + sensor.read_noise_e**2)
            e = e + sd * _approx_normal(key, v.shape, v.dtype)
            v = e / e_per_unit
        else:
            k1, k2 = jax.random.split(key)
            shot = jnp.sqrt(jnp.maximum(v, 0) / e_per_unit)
            v = v + shot * jax.random.normal(k1, v.shape, v.dtype)
            v = v + (sensor.read_noise_e / e_per_unit) * jax.random.normal(k2, v.shape, v.dtype)
    scale = 255.0 / full_scale
    if scale != 1.0:
        v = v * scale
    return jnp.clip(jnp.round(v), 0, 255).astype(jnp.uint8)


__all__ = [
    "texture_factor",
    "Sensor",
    "TARGET_SENSOR",
    "sensor_image",
    "WOOD",
    "PAPER",
    "CARDBOARD",
    "PLASTIC",
    "CLOTH",
    "METAL",
    "RANDOM",
    "PLAIN",
]
