"""Procedural textures and the sensor model (``Sensor``, ``sensor_image``: the one sensor of
every synthetic image; float32 image processing unless the caller's dtype is float64).

Textures are functions of a hit point's coordinates in its object frame (m), so a texture
moves with its box: wood grain (rings about an axis along the box's length), printed text
(paper), corrugation (cardboard), weave (cloth), brushing (metal), two-scale value noise
(``random``: blob texture SIFT finds features in) and plain.

Paper 002's objects: ``print`` (a charging cradle's printed top: logo, a
brand word, text lines, a matrix code) and ``film`` (a travel adapter's printed label under a
plastic wrap whose wrinkles perturb the specular normal, ``film_normal_offset``). Their print
is box-filtered over each pixel's footprint on the surface (``footprint_m``), so it does not
alias and both cameras of a pair see the same print. Paper 003's recycling grades, filtered
the same way: ``newsprint`` (dense text in 33 mm columns, a halftone photo) and ``magazine``
(a strong-contrast halftone photo, bold text lines), on the +z face.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ..segment import gaussian_blur
from ._scene import (
    CARDBOARD,
    CLOTH,
    FILM,
    MAGAZINE,
    METAL,
    NEWSPRINT,
    PAPER,
    PLAIN,
    PLASTIC,
    PRINT,
    RANDOM,
    WOOD,
)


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


# ------------------------------------------------------------------ 002's prints
# A print is a table of shapes (rounded rectangles: discs, rings, bars, outlines) and a table
# of ink grids (text in a 3 x 5 cell pixel font, data-matrix codes, bar codes), both
# box-filtered over the pixel's footprint w (m) in closed form: a straight edge under a box
# of width w covers clip(0.5 - sdf / w, 0, 1); a grid of cells (w <= cell) covers the
# overlap-weighted sum of the 2 x 2 cells the box touches, and wider footprints blend towards
# the grid's mean ink. Each table is a ``lax.scan`` over its rows (one small loop body to
# compile), the ink the maximum over the rows. Shape rows: cx, cy, half x, half y (m), angle
# (rad), corner radius, stroke (m; 0 = filled). Grid rows: see CRADLE_GRIDS.
_BIG = 1 << 20  # a glyph pitch that makes the whole grid one glyph (codes, bar codes)


def _shape(cx, cy, hx=0.0, hy=0.0, *, angle=0.0, radius=0.0, stroke=0.0):
    return (cx, cy, hx, hy, angle, radius, stroke)


def _text(seed, x0, y0, cell, cols, rows):
    """Grid row of ``cols`` x ``rows`` characters, 3 x 5 cells each at a 4 x 7 pitch."""
    return (seed, x0, y0, cell, 4 * cols - 1, 7 * rows - 2, 4, 7, 3, 5, 0.45, 0.5, 0.0,
            0.15, 0.0, 0.27)  # fmt: skip


def _code(seed, x0, y0, cell, n):
    """Grid row of an n x n data-matrix code, its left column and bottom row solid."""
    return (seed, x0, y0, cell, n, n, _BIG, _BIG, n, n, 0.5, 1.0, 1.0, 0.0, 0.0, 0.6)


def _bars(seed, x0, y0, cell, n, rows):
    """Grid row of a bar code: n bars of one cell, ``rows`` cells tall."""
    return (seed, x0, y0, cell, n, rows, _BIG, _BIG, n, rows, 0.5, 0.0, 0.0, 0.0, 1.0, 0.5)


# grid rows: seed, x0, y0, cell (m), cells along x, y, glyph pitch x, y, glyph size x, y
# (cells), ink density, stem probability (left column), base row (0 / 1), space probability,
# bars (1: a cell's ink depends on its column only), mean ink
CRADLE_SHAPES = np.array([
    _shape(0.0, 0.0, 0.032, 0.022, stroke=0.0007),  # outline
    _shape(-0.021, -0.004, radius=0.0070, stroke=0.0016),  # logo: ring, bolt, dot
    _shape(-0.021, -0.004, 0.0006, 0.0045, angle=0.5),
    _shape(-0.0175, -0.0085, radius=0.0013),
    _shape(-0.027, 0.015, radius=0.0014),  # icons: disc, ring, diamond
    _shape(-0.021, 0.015, radius=0.0012, stroke=0.0006),
    _shape(-0.015, 0.015, 0.0012, 0.0012, angle=0.785),
])  # fmt: skip
CRADLE_GRIDS = np.array([
    _text(1, -0.010, -0.018, 0.0011, 6, 1),  # brand word
    _text(2, -0.010, -0.009, 0.0006, 11, 3),  # text
    _text(3, 0.019, -0.006, 0.0006, 5, 3),
    _text(4, -0.010, 0.0065, 0.0004, 18, 2),  # fine print
    _code(5, 0.019, -0.018, 0.0009, 8),
    _bars(6, -0.010, 0.014, 0.0005, 56, 10),
])  # fmt: skip
ADAPTER_SHAPES = np.array([
    _shape(0.0, 0.0, 0.0195, 0.0170, stroke=0.0005),  # outline
    _shape(0.010, -0.0115, radius=0.0045, stroke=0.0012),  # logo ring and dot
    _shape(0.010, -0.0115, radius=0.0015),
    _shape(0.0145, 0.010, 0.0022, 0.0022, stroke=0.0005),  # double-insulation mark
    _shape(0.0145, 0.010, 0.0011, 0.0011, stroke=0.0005),
])  # fmt: skip
ADAPTER_GRIDS = np.array([
    _text(9, -0.016, -0.015, 0.0009, 4, 1),  # brand word
    _text(10, -0.016, -0.007, 0.0005, 16, 4),  # ratings
    _text(11, -0.016, 0.008, 0.00035, 14, 2),  # fine print
    _code(12, 0.006, 0.0075, 0.0008, 6),
])  # fmt: skip


def _cover(sdf, w):
    """Ink fraction of a shape with signed distance ``sdf`` (m) under a box of width ``w``."""
    return jnp.clip(0.5 - sdf / jnp.maximum(w, 1e-7), 0.0, 1.0)


def _shapes_ink(x, y, w, table):
    """(...,) the largest ink of the shapes of ``table`` (S, 7) at (x, y), box-filtered (a
    ``lax.scan`` over the rows: one small loop body to compile)."""

    def one(ink, row):
        cx, cy, hx, hy, ang, rad, st = (row[i] for i in range(7))
        c, s = jnp.cos(ang), jnp.sin(ang)
        px, py = x - cx, y - cy
        px, py = c * px + s * py, -s * px + c * py
        qx, qy = jnp.abs(px) - hx, jnp.abs(py) - hy
        sdf = jnp.sqrt(jnp.maximum(qx, 0.0) ** 2 + jnp.maximum(qy, 0.0) ** 2)
        sdf = sdf + jnp.minimum(jnp.maximum(qx, qy), 0.0) - rad
        sdf = jnp.where(st > 0, jnp.abs(sdf) - 0.5 * st, sdf)
        return jnp.maximum(ink, _cover(sdf, w)), None

    ink, _ = jax.lax.scan(one, jnp.zeros_like(x), jnp.asarray(table, x.dtype))
    return ink


def _grids_ink(x, y, w, design, table):
    """(...,) the largest ink of the grids of ``table`` (G, 16) at (x, y), box-filtered (a
    ``lax.scan`` over the rows)."""
    d16 = design.astype(jnp.int32) * 16

    def one(ink, row):
        f = [row[i].astype(x.dtype) for i in range(16)]
        k = [row[i].astype(jnp.int32) for i in range(16)]
        seed = d16 + k[0]
        x0, y0, cell = f[1], f[2], f[3]
        nx, ny, pitch_x, pitch_y, gw, gh = k[4:10]
        density, stem, base, space, bars, mean = f[10:16]
        X, Y, W = (x - x0) / cell, (y - y0) / cell, w / cell
        Wc = jnp.clip(W, 1e-4, 1.0)
        ax, ay = jnp.floor(X + 0.5 * Wc), jnp.floor(Y + 0.5 * Wc)
        wx = jnp.clip((X + 0.5 * Wc - ax) / Wc, 0.0, 1.0)
        wy = jnp.clip((Y + 0.5 * Wc - ay) / Wc, 0.0, 1.0)
        ix, iy = ax.astype(jnp.int32), ay.astype(jnp.int32)

        def occ(i, j):
            inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            i, j = jnp.maximum(i, 0), jnp.maximum(j, 0)  # (no negative division)
            ci, li, cj, lj = i // pitch_x, i % pitch_x, j // pitch_y, j % pitch_y
            letter = _hash(ci, cj, seed + 101) >= space
            bit = _hash(i, jnp.where(bars > 0, 0, j), seed) < density
            solid = ((li == 0) & (_hash(ci, cj, seed + 7) < stem)) | ((lj == gh - 1) & (base > 0))
            inside = inside & (li < gw) & (lj < gh)
            return (inside & letter & (bit | solid)).astype(x.dtype)

        c = (1 - wx) * (1 - wy) * occ(ix - 1, iy - 1) + wx * (1 - wy) * occ(ix, iy - 1)
        c = c + (1 - wx) * wy * occ(ix - 1, iy) + wx * wy * occ(ix, iy)
        hx, hy = 0.5 * nx.astype(x.dtype) * cell, 0.5 * ny.astype(x.dtype) * cell
        qx, qy = jnp.abs(x - x0 - hx) - hx, jnp.abs(y - y0 - hy) - hy
        region = _cover(jnp.maximum(qx, qy), w)  # the grid's rectangle (its mean ink)
        c = c + (mean * region - c) * jnp.clip(1.0 - 1.0 / jnp.maximum(W, 1e-4), 0.0, 1.0)
        return jnp.maximum(ink, c), None

    ink, _ = jax.lax.scan(one, jnp.zeros_like(x), jnp.asarray(table, jnp.float64))
    return ink


def cradle_print(x, y, w, design):
    """The charging cradle's printed top (70 x 50 mm, the object's +z face): albedo factor.

    An outline, a logo (ring, bolt, dot), a brand word, text lines, fine print, a data-matrix
    code, a bar code and three icons (``CRADLE_SHAPES``, ``CRADLE_GRIDS``), black ink
    (factor 0.08) on white (1.0), box-filtered over the footprint. Every cradle of a design
    (``params[0]``) carries the same print.

    Args:
        x, y: (...,) hit coordinates on the top face, object frame (m, origin at the centre).
        w: (...,) footprint width (m; 0 = point samples).
        design: (...,) float design number (``tex_params[..., 0]``).

    Returns:
        (...,) albedo factor in [0.08, 1], dtype of ``x``.
    """
    ink = jnp.maximum(_shapes_ink(x, y, w, CRADLE_SHAPES),
                      _grids_ink(x, y, w, design, CRADLE_GRIDS))  # fmt: skip
    return (1.0 - 0.92 * ink).astype(x.dtype)


def adapter_label(x, y, w, design):
    """The travel adapter's printed label (its 45 x 40 mm +z face) seen through the wrap.

    An outline, a brand word, a logo ring, rating text, fine print, a data-matrix code and a
    double-insulation mark (``ADAPTER_SHAPES``, ``ADAPTER_GRIDS``), dark ink on a white body,
    behind a slightly hazy film (factor ``0.03 + 0.95 label``).

    Args:
        x, y: (...,) hit coordinates on the top face, object frame (m, origin at the centre).
        w: (...,) footprint width (m; 0 = point samples).
        design: (...,) float design number (``tex_params[..., 0]``).

    Returns:
        (...,) albedo factor in [0.1, 0.98], dtype of ``x``.
    """
    ink = jnp.maximum(_shapes_ink(x, y, w, ADAPTER_SHAPES),
                      _grids_ink(x, y, w, design, ADAPTER_GRIDS))  # fmt: skip
    return (0.03 + 0.95 * (1.0 - 0.92 * ink)).astype(x.dtype)


# ------------------------------------------------------------------ 003's paper grades
# Newsprint and magazine pages are built from periodic bands (text lines, column gutters, the
# halftone screen's square dots: products of 1-D bands, box-filtered exactly over the
# footprint w while resolved, w <= period / 2, then fading into their mean by w = period),
# random cells (letters, word spaces, stroke bits: the 2 or 3 cells the box touches, their
# random detail fading as 1 / (cells under the box) into the mean) and value noise (its finer
# octaves fading as 1 / (1 + (w / cell)^2)). Every filter keeps the local mean ink, so a
# coarse camera sees the page's grey average instead of moire.
NEWS_COLUMN_M = 0.1 / 3  # column pitch: 3 columns per 100 mm
NEWS_GUTTER_M = 0.005  # white gutter between columns
NEWS_CELL_M = 0.00036  # stroke cell: glyphs 3 x 5 cells (1.08 x 1.8 mm) at 4 x 10 cells
NEWS_SCREEN_M = 0.001  # halftone screen period (45 degrees)
MAGAZINE_SCREEN_M = 0.0005  # halftone screen period (15 +- 11 degrees per object)
MAGAZINE_CELL_M = 0.0007  # bold text: glyphs 2.1 x 3.5 mm at 2.8 mm, lines every 5.6 mm


def _seg(x, w, a, b):
    """Fraction of the box [x - w/2, x + w/2] inside [a, b] (a point sample at w = 0; no
    cancellation: the two half-widths are clipped separately)."""
    wc = jnp.maximum(w, 1e-9)
    c = jnp.minimum(0.5, (b - x) / wc) + jnp.minimum(0.5, (x - a) / wc)
    return jnp.clip(c, 0.0, jnp.clip((b - a) / wc, 0.0, 1.0))


def _band(x, w, period, lo, hi):
    """Fraction of the box [x - w/2, x + w/2] covered by the periodic band [lo, hi) (mod
    ``period``, 0 <= lo <= hi <= period): the exact box filter (the three nearest bands) while
    the band is resolved (``w <= period / 2``: two pixels a period), fading into the mean
    ``(hi - lo) / period`` by ``w = period`` (finer bands would alias into moire)."""
    duty = (hi - lo) / period
    k = jnp.floor(x / period)
    t = x - k * period  # in [0, period): small numbers, no float32 cancellation
    box = sum(_seg(t, w, j * period + lo, j * period + hi) for j in (-1, 0, 1))
    return duty + (box - duty) * jnp.clip(2.0 - 2.0 * w / period, 0.0, 1.0)


def _fade(w, cell):
    """Weight of random detail of scale ``cell`` under a footprint ``w``."""
    r = w / cell
    return 1.0 / (1.0 + r * r)


def _text_ink(x, y, w, cell, seed, *, pitch, glyph, density, space):
    """Box-filtered ink of an endless page of text: lines every ``pitch[1]`` cells whose
    glyphs (``glyph`` cells, one every ``pitch[0]`` cells; a space with probability ``space``)
    are random stroke bits of ``density``. Mean ink ``density (1 - space) (glyph / pitch)``
    (both axes multiplied)."""
    px, py = pitch[0] * cell, pitch[1] * cell
    gx, gy = glyph[0] * cell, glyph[1] * cell
    line = _band(y, w, py, 0.0, gy)
    j = jnp.floor(y / py).astype(jnp.int32)  # the line under the footprint's centre
    kf = jnp.floor(x / px)
    t, k = x - kf * px, kf.astype(jnp.int32)
    wc = jnp.minimum(w, px)
    chars = sum(
        (_hash(k + d, j, seed) >= space).astype(x.dtype) * _seg(t, wc, d * px, d * px + gx)
        for d in (-1, 0, 1)
    )  # the letters and spaces the box touches
    mean = (1.0 - space) * _band(x, w, px, 0.0, gx)
    chars = chars + (mean - chars) * jnp.clip(1.0 - px / jnp.maximum(w, 1e-9), 0.0, 1.0)
    ix, iy = jnp.floor(x / cell).astype(jnp.int32), jnp.floor(y / cell).astype(jnp.int32)
    bit = (_hash(ix, iy, seed + 1) < density).astype(x.dtype)
    strokes = density + (bit - density) * jnp.minimum(1.0, cell / jnp.maximum(w, 1e-9))
    return line * chars * strokes


def _screen(x, y, w, tone, period, angle):
    """Box-filtered ink of a halftone screen: square dots of area ``tone`` (0..1) of the cell,
    one per ``period`` on a lattice turned by ``angle`` (rad; the footprint is taken as a box
    in the lattice's frame). Mean ink ``tone``."""
    c, s = jnp.cos(angle), jnp.sin(angle)
    a, b = c * x + s * y, c * y - s * x
    side = period * jnp.sqrt(jnp.clip(tone, 0.0, 1.0))
    lo = 0.5 * (period - side)
    return _band(a, w, period, lo, lo + side) * _band(b, w, period, lo, lo + side)


def _layout_seed(params, seed):
    """An int32 hash seed per object from its slot and its first two texture parameters."""
    q0 = jnp.floor((params[0] + 1.0) * 4096.0).astype(jnp.int32)
    q1 = jnp.floor((params[1] + 1.0) * 4096.0).astype(jnp.int32)
    return seed.astype(jnp.int32) * 977 + q0 * 131 + q1 * 7


def newsprint(x, y, w, params, seed):
    """A newspaper page (the sheet's +z face; the grey paper is the object's albedo).

    Dense text in columns ``NEWS_COLUMN_M`` = 33.3 mm apart (3 per 100 mm) with 5 mm white
    gutters, shifted by ``params[1]`` (+- half a column); lines every 3.6 mm of glyphs 1.8 mm
    tall and 1.08 mm wide at a 1.44 mm pitch, 18 % word spaces, stroke bits (0.36 mm) of
    density 0.55: mean ink 0.17 in a column. Where ``params[2] > -0.4`` (70 % of uniform
    draws) a halftone photo replaces the text of the column under the sheet's centre (two
    columns where ``params[3] > 0.3``), 30-60 mm tall (``params[0]``), centred at y =
    ``20 mm params[3]``: a 45-degree screen of 1 mm period whose square dots cover the tone of
    a two-octave value-noise image (12 and 4 mm cells, tones 0.04-0.92). A faint fibre mottle
    (0.8 and 5 mm value noise, +-4 % and +-3 %) everywhere. Ink factor 0.15 (dark grey).

    Args:
        x, y: (...,) hit coordinates on the top face, object frame (m, origin at the centre).
        w: (...,) footprint width (m; 0 = point samples).
        params: (4,) tuple of (...,) texture parameters in [-1, 1] (the layout).
        seed: (...,) integer seed (the object's slot).

    Returns:
        (...,) albedo factor in about [0.14, 1.07], dtype of ``x``.
    """
    lay = _layout_seed(params, seed)
    pc, gut = NEWS_COLUMN_M, NEWS_GUTTER_M
    x_off = 0.5 * pc * params[1]
    col = _band(x - x_off, w, pc, 0.0, pc - gut)
    text = col * _text_ink(x, y, w, NEWS_CELL_M, lay, pitch=(4, 10), glyph=(3, 5),
                           density=0.55, space=0.18)  # fmt: skip
    x0 = x_off + jnp.floor(-x_off / pc) * pc  # the column under the sheet's centre
    x1 = x0 + pc - gut + jnp.where(params[3] > 0.3, pc, 0.0)
    hy, yc = 0.5 * (0.045 + 0.015 * params[0]), 0.02 * params[3]
    has = (params[2] > -0.4).astype(x.dtype)
    region = has * _seg(x, w, x0, x1) * _seg(y, w, yc - hy, yc + hy)
    n = 0.6 * _value_noise(x, y, 0.012, lay + 3)
    n = n + 0.4 * (0.5 + (_value_noise(x, y, 0.004, lay + 4) - 0.5) * _fade(w, 0.004))
    tone = jnp.clip(0.45 + 1.6 * (n - 0.5), 0.04, 0.92)
    photo = _screen(x, y, w, tone, NEWS_SCREEN_M, 0.25 * math.pi)
    ink = text + (photo - text) * region
    mottle = 1.0 + 0.08 * (_value_noise(x, y, 0.0008, lay + 5) - 0.5) * _fade(w, 0.0008)
    mottle = mottle + 0.06 * (_value_noise(x, y, 0.005, lay + 6) - 0.5)
    return ((1.0 - 0.85 * ink) * mottle).astype(x.dtype)


def magazine(x, y, w, params, seed):
    """A magazine page (the sheet's +z face; its gloss is the object's specular parameters).

    A strong-contrast photo over the whole page: three octaves of value noise (28, 14 and
    7 mm cells) stretched 2.4 times about mid-grey (tones 0.02-0.98), screened at
    ``MAGAZINE_SCREEN_M`` = 0.5 mm with square dots at 15 +- 11 degrees (``params[1]``). A
    white box of 3-5 bold text lines (``params[3]``) 45-85 mm wide (``params[0]``) near the
    sheet's centre (``params[2]``, ``params[3]``): glyphs 2.1 x 3.5 mm at 2.8 mm, lines every
    5.6 mm, stroke bits (0.7 mm) of density 0.7, 15 % spaces. Ink factor 0.08.

    Args and returns as :func:`newsprint` (factor in [0.08, 1]).
    """
    lay = _layout_seed(params, seed)
    n = 0.5 * _value_noise(x, y, 0.028, lay + 7) + 0.3 * _value_noise(x, y, 0.014, lay + 8)
    n = n + 0.2 * (0.5 + (_value_noise(x, y, 0.007, lay + 9) - 0.5) * _fade(w, 0.007))
    tone = jnp.clip(0.5 + 2.4 * (n - 0.5), 0.02, 0.98)
    photo = _screen(x, y, w, tone, MAGAZINE_SCREEN_M, 0.26 + 0.19 * params[1])
    cell = MAGAZINE_CELL_M
    n_lines = 3.0 + jnp.floor(1.499 * (params[3] + 1.0))
    bx0 = -0.045 + 0.02 * params[2]
    bx1 = bx0 + 0.065 + 0.02 * params[0]
    by0 = -0.035 + 0.01 * params[3]
    by1 = by0 + n_lines * 8 * cell
    m = 0.002  # the white box's margin
    box = _seg(x, w, bx0 - m, bx1 + m) * _seg(y, w, by0 - m, by1)
    text = _text_ink(x - bx0, y - by0, w, cell, lay + 10, pitch=(4, 8), glyph=(3, 5),
                     density=0.7, space=0.15)  # fmt: skip
    text = text * _seg(x, w, bx0, bx1) * _seg(y, w, by0, by1)
    ink = photo * (1.0 - box) + text
    return (1.0 - 0.92 * ink).astype(x.dtype)


def texture_factor(code, used, p_obj, face, params, seed, *, footprint_m=None):
    """Albedo multiplier of each hit from its texture (float32, shape of ``code``).

    Args:
        code: texture code per pixel (``TEXTURES``), int.
        used: static tuple of codes to evaluate (others give 1).
        p_obj: (x, y, z) tuple of hit coordinates in the object frame (m).
        face: face code per pixel (0..5 = +x, -x, +y, -y, +z, -z).
        params: (4,) tuple of per-pixel texture parameters.
        seed: per-pixel integer seed (the object's slot).
        footprint_m: per-pixel width (m) of the pixel's footprint on the surface, the box
            filter of ``print``, ``film``, ``newsprint`` and ``magazine`` (None: point
            samples); other textures ignore it.
    """
    x, y, z = p_obj
    ax = face // 2
    u = jnp.where(ax == 0, y, x)  # in-face coordinates
    v = jnp.where(ax == 2, y, z)
    s = seed * 8 + face
    fp = jnp.zeros_like(x) if footprint_m is None else footprint_m.astype(x.dtype)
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
        elif c in (PRINT, FILM):
            w = fp
            top = face == 4  # the print is on the object's +z face
            fn = cradle_print if c == PRINT else adapter_label
            f = jnp.where(top, fn(x, y, w, params[0]), 1.0)
        elif c in (NEWSPRINT, MAGAZINE):
            # materialised inputs: XLA then compiles the page once, not fused into every
            # producer of x, y (seconds of compile time in the renderer otherwise)
            xb, yb, wb, pb, sb = jax.lax.optimization_barrier((x, y, fp, tuple(params), seed))
            fn = newsprint if c == NEWSPRINT else magazine
            f = jnp.where(face == 4, fn(xb, yb, wb, pb, sb), 1.0)  # ink on +z only
        else:
            raise ValueError(f"unknown texture code {c}")
        out = jnp.where(code == c, f.astype(out.dtype), out)
    return out


def film_normal_offset(code, p_obj, face, params, seed):
    """The plastic wrap's wrinkles: an offset to add to each hit's unit face normal, in the
    object frame (the specular normal is ``normalise(n + offset)``; the diffuse body keeps n).

    The wrap's height above the face is two octaves of value noise stretched 3 : 1 along a
    per-object direction ``params[3]`` (rad) and shifted by ``params[1:3]`` (m): wrinkles
    about 9 x 3 mm and 4 x 1.5 mm, slopes of about 0.1 rad rms; the offset is minus the
    height's gradient along the face's two in-face axes. Zero where ``code != FILM``.

    Args:
        code: (...,) texture codes; p_obj: (x, y, z) hit in the object frame (m);
        face: (...,) face codes 0..5; params: (4,) tuple of per-pixel texture parameters;
        seed: (...,) per-pixel integer seed (the object's slot).

    Returns:
        (dx, dy, dz) tuple of (...,) offsets (unitless slopes), dtype of ``p_obj``.
    """
    x, y, z = p_obj
    ax = face // 2
    u = jnp.where(ax == 0, y, x)
    v = jnp.where(ax == 2, y, z)
    th = params[3]
    c, s_ = jnp.cos(th), jnp.sin(th)
    a0 = c * (u + params[1]) + s_ * (v + params[2])
    b0 = -s_ * (u + params[1]) + c * (v + params[2])
    gu, gv = jnp.zeros_like(x), jnp.zeros_like(x)
    for amp, L1, L2, k in ((2.4e-4, 0.009, 0.003, 11), (0.8e-4, 0.004, 0.0015, 17)):
        na, nb = _value_noise_grad(a0 / L1, b0 / L2, seed * 8 + k)
        ga, gb = amp * na / L1, amp * nb / L2  # d height / d(a, b) (m / m)
        gu = gu + c * ga - s_ * gb
        gv = gv + s_ * ga + c * gb
    on = code == FILM
    gu, gv = jnp.where(on, -gu, 0.0), jnp.where(on, -gv, 0.0)
    # in-face axes: u is object x (y on the x faces), v is object z (y on the z faces)
    dx = jnp.where(ax == 0, 0.0, gu)
    dy = jnp.where(ax == 0, gu, jnp.where(ax == 2, gv, 0.0))
    dz = jnp.where(ax == 2, 0.0, gv)
    return dx.astype(x.dtype), dy.astype(x.dtype), dz.astype(x.dtype)


def _value_noise_grad(X, Y, seed):
    """The gradient (d/dX, d/dY) of unit-lattice value noise (smoothstep-interpolated)."""
    ix, iy = jnp.floor(X), jnp.floor(Y)
    fx, fy = X - ix, Y - iy
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    dsx, dsy = 6 * fx * (1 - fx), 6 * fy * (1 - fy)
    ix, iy = ix.astype(jnp.int32), iy.astype(jnp.int32)
    a = _hash(ix, iy, seed).astype(X.dtype)
    b = _hash(ix + 1, iy, seed).astype(X.dtype)
    c = _hash(ix, iy + 1, seed).astype(X.dtype)
    d = _hash(ix + 1, iy + 1, seed).astype(X.dtype)
    gx = ((b - a) * (1 - sy) + (d - c) * sy) * dsx
    gy = ((c - a) * (1 - sx) + (d - b) * sx) * dsy
    return gx, gy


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
    "cradle_print",
    "adapter_label",
    "newsprint",
    "magazine",
    "film_normal_offset",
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
    "PRINT",
    "FILM",
    "NEWSPRINT",
    "MAGAZINE",
]
