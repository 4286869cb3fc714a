"""Paper 003's data fusion (vision hypothesis + ultrasonic delay -> paper / non-paper /
reject) and the vacuum gripper's cell choice.

Fusion (the "validation / rejection of the initial hypothesis"), per object:

1. An unusable object (label ``UNKNOWN``, behaviour ``NO_ACTION``, or a label outside
   ``known_labels`` when given) is ``REJECT``: an unknown object is never called paper.
2. The ultrasonic reading says "paper" when the filtered delay (``msr_filter``) is finite and
   inside the paper window ``[lo, hi]`` ns, "non-paper" when finite and outside, nothing when
   NaN (not measured, or every sample rejected).
3. An uncertain object (behaviour ``ALPHA``) is decided by the ultrasonic reading; without
   one it is ``REJECT``.
4. A confident object (``BETA`` / ``GAMMA``) keeps its vision hypothesis (paper iff its label
   is in ``paper_labels``) unless an ultrasonic reading contradicts it: then ``REJECT``.

The paper window: the paper reports one reading, 69 ns "in the range of paper objects", not
the range. ``delay_window_ns`` derives a window from a thickness range and a through-thickness
speed of sound, ``t = thickness / speed``; the default ``PAPER_DELAY_WINDOW_NS`` assumes a
sheet 0.08-0.12 mm thick and 1400-1800 m/s, i.e. about 44-86 ns (69 ns inside). Calibrate it
on known objects (the paper's "ultrasonic threshold" is such a tuned parameter).

Gripper cells: "four independent vacuum cells each containing a group of three suction
cups ... Depending on the estimated size of the object the ADEPT computer may decide to grip
it using four, two or one cell." Assumed geometry: a 2 x 2 layout in the gripper frame, x along
the object's long side (the gripper is turned to the object's Hough orientation), each cell an
``a x b`` mm rectangle holding its 3 cups, cell 0 at ``(-a/2, -b/2)``, 1 at ``(+a/2, -b/2)``, 2 at
``(-a/2, +b/2)``, 3 at ``(+a/2, +b/2)``. A cell may be switched on only if the object covers it
whole (an uncovered cup leaks): length L >= 2a and width W >= 2b -> all four; L >= 2a, W >= b
-> cells 0 + 1; W >= 2b, L >= a -> cells 0 + 2; L >= a, W >= b -> cell 0; smaller -> none
(too small to grip). The gripper centre is offset so the active cells sit centred on the
object.
"""

from collections.abc import Sequence

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..errors import InputError
from ._common import UNKNOWN
from ._decide import ALPHA, NO_ACTION

NON_PAPER = 0
"""Fusion outcome: not paper."""
PAPER = 1
"""Fusion outcome: paper."""
REJECT = 2
"""Fusion outcome: the hypothesis is rejected or cannot be validated (never paper)."""
CELL_MM = (60.0, 60.0)
"""Assumed size (mm) of one vacuum cell's cup group, along and across the object's long side."""


def delay_window_ns(
    thickness_mm: tuple[float, float], speed_m_per_s: tuple[float, float]
) -> tuple[float, float]:
    """Ultrasonic delay range (ns) of an object: ``thickness / speed`` over both ranges.

    Args:
        thickness_mm: (min, max) object thickness (mm), > 0.
        speed_m_per_s: (min, max) through-thickness speed of sound (m/s), > 0.

    Returns:
        (lo, hi) ns: ``thickness_min / speed_max``, ``thickness_max / speed_min``.
    """
    (t0, t1), (v0, v1) = thickness_mm, speed_m_per_s
    if not (0 < t0 <= t1 and 0 < v0 <= v1):
        raise InputError(
            "delay_window_ns: thickness_mm and speed_m_per_s must be (min, max) with "
            f"0 < min <= max, got {thickness_mm}, {speed_m_per_s}"
        )
    return (t0 * 1e6 / v1, t1 * 1e6 / v0)


PAPER_DELAY_WINDOW_NS = delay_window_ns((0.08, 0.12), (1400.0, 1800.0))
"""Default paper window (ns), about (44.4, 85.7): a 0.08-0.12 mm sheet at 1400-1800 m/s."""


def fuse(
    label: Int[ArrayLike, "*N"],
    behaviour: Int[ArrayLike, "*N"],
    delay_ns: Float[ArrayLike, "*N"],
    *,
    paper_labels: Int[ArrayLike, " P"] | Sequence[int],
    delay_window: tuple[float, float] = PAPER_DELAY_WINDOW_NS,
    known_labels: Int[ArrayLike, " K"] | Sequence[int] | None = None,
) -> Int[Array, "*N"]:
    """Fuse the vision hypothesis and the ultrasonic delay into PAPER / NON_PAPER / REJECT.

    SYNOPSIS
        dec = decide(lda, X)
        out = fuse(dec.label, dec.behaviour, delays, paper_labels=jnp.array([0, 1]))

    Args:
        label: (N,) int predicted labels (``Decision.label``; ``UNKNOWN`` = -1).
        behaviour: (N,) int behaviours (``Decision.behaviour``).
        delay_ns: (N,) float64 filtered ultrasonic delays (ns, ``MSRResult.estimate``); NaN
            where not measured.
        paper_labels: (P,) int labels of the paper classes (grades).
        delay_window: (lo, hi) ns, the paper range (``delay_window_ns``).
        known_labels: (K,) int trained labels (``model.classes``); a label outside is rejected.

    Returns:
        (N,) int ``NON_PAPER`` (0) / ``PAPER`` (1) / ``REJECT`` (2); rule: module docstring.
        jit / vmap.
    """
    label = jnp.asarray(label)
    behaviour = jnp.asarray(behaviour)
    delay = jnp.asarray(delay_ns, jnp.float64)
    if not (label.shape == behaviour.shape == delay.shape):
        raise InputError(
            f"fuse: label, behaviour and delay_ns must have one shape, got {label.shape}, "
            f"{behaviour.shape}, {delay.shape}"
        )
    paper = jnp.asarray(paper_labels).reshape(-1)
    known = None if known_labels is None else jnp.asarray(known_labels).reshape(-1)
    lo, hi = delay_window
    return _fuse(label, behaviour, delay, paper, known, lo, hi)


@jax.jit
def _fuse(label, behaviour, delay, paper, known, lo, hi):
    vision_paper = jnp.any(label[..., None] == paper, axis=-1)
    unusable = (label == UNKNOWN) | (behaviour == NO_ACTION)
    if known is not None:
        unusable = unusable | ~jnp.any(label[..., None] == known, axis=-1)
    measured = jnp.isfinite(delay)
    us_paper = measured & (delay >= lo) & (delay <= hi)
    by_us = jnp.where(measured, jnp.where(us_paper, PAPER, NON_PAPER), REJECT)
    by_vision = jnp.where(vision_paper, PAPER, NON_PAPER)
    confident = jnp.where(measured & (us_paper != vision_paper), REJECT, by_vision)
    out = jnp.where(behaviour == ALPHA, by_us, confident)
    return jnp.where(unusable, REJECT, out).astype(jnp.int32)


class GripCells(eqx.Module):
    """Which vacuum cells to switch on for one object (batch dims in front under vmap).

    Fields:
        on: (4,) bool, cells 0..3 (layout: module docstring).
        n_cells: () int, 4, 2, 1 or 0 (0: too small to grip).
        offset_mm: (2,) float64, the gripper centre in the object's frame (mm; x along the
            object's long side, origin at its centre), so the active cells are centred on it.
    """

    on: Bool[Array, "*B 4"]
    n_cells: Int[Array, "*B"]
    offset_mm: Float[Array, "*B 2"]


def choose_cells(
    footprint_mm: Float[ArrayLike, " 2"], *, cell_mm: tuple[float, float] = CELL_MM
) -> GripCells:
    """The vacuum cells to switch on for an object's footprint (rule: module docstring).

    Args:
        footprint_mm: (2,) the object's side lengths (mm), in either order (its bounding
            rectangle along its own axes, from the vision module's size and orientation).
        cell_mm: (a, b) one cell's cup-group size (mm) along and across the long side.

    Returns:
        GripCells. A non-finite footprint gets no cells. jit / vmap.
    """
    f = jnp.asarray(footprint_mm, jnp.float64)
    if f.shape != (2,):
        raise InputError(f"choose_cells: footprint_mm must be (2,) mm, got shape {f.shape}")
    if all(isinstance(v, int | float) for v in cell_mm) and not min(cell_mm) > 0:
        raise InputError(f"choose_cells: cell_mm must be two sizes > 0 (mm), got {cell_mm}")
    return _choose_cells(f, cell_mm[0], cell_mm[1])


@jax.jit
def _choose_cells(f, a, b):
    L, W = jnp.max(f), jnp.min(f)
    ok = jnp.all(jnp.isfinite(f))
    four = ok & (L >= 2 * a) & (W >= 2 * b)
    row = ok & ~four & (L >= 2 * a) & (W >= b)
    col = ok & ~four & ~row & (W >= 2 * b) & (L >= a)
    one = ok & ~four & ~row & ~col & (L >= a) & (W >= b)
    on = jnp.stack(
        [four | row | col | one, four | row, four | col, four],
    )
    n_cells = jnp.sum(on).astype(jnp.int32)
    offset = jnp.where(
        four | ~ok,
        jnp.zeros(2),
        jnp.where(
            row,
            jnp.array([0.0, b / 2]),
            jnp.where(col, jnp.array([a / 2, 0.0]), jnp.array([a / 2, b / 2])),
        ),
    )
    offset = jnp.where(n_cells == 0, 0.0, offset)
    return GripCells(on=on, n_cells=n_cells, offset_mm=offset)
