"""Connected components, the topmost object's blob, its centroid and axis; pixels to base frame."""

import equinox as eqx
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..errors import InputError

_ISOTROPIC = 1e-9  # relative (mu20 - mu02, 2 mu11) size below which the axis is undefined

_SWEEPS = 8  # min-propagation sweeps per pointer jump (fewest loop steps on 128 x 96 masks)


def _root_labels(mask):
    # every foreground pixel -> the flat index of its component's first pixel (raster
    # order), background -> H * W; and the mask of those first pixels
    if getattr(mask, "ndim", 0) != 2:
        raise InputError(f"connected_components: expected an (H, W) mask, got {mask.shape}")
    h, w = mask.shape
    n_pix = h * w
    big = jnp.int32(n_pix)
    idx = jnp.arange(n_pix, dtype=jnp.int32).reshape(h, w)
    fg = mask.astype(bool)
    lab0 = jnp.where(fg, idx, big)

    def sweep(lab):
        for _ in range(_SWEEPS):  # 3 x 3 minimum as two separable 3-minima, foreground only
            p = jnp.pad(lab, 1, constant_values=n_pix)
            r = jnp.minimum(jnp.minimum(p[:, :-2], p[:, 1:-1]), p[:, 2:])
            lab = jnp.where(fg, jnp.minimum(jnp.minimum(r[:-2], r[1:-1]), r[2:]), big)
        # pointer jumping: a label is the index of a pixel of the same component
        flat = jnp.concatenate([lab.reshape(-1), jnp.array([n_pix], jnp.int32)])
        return flat[flat][:n_pix].reshape(h, w)

    def body(state):
        lab, _ = state
        new = sweep(lab)
        return new, jnp.any(new != lab)

    lab, _ = lax.while_loop(lambda s: s[1], body, (lab0, jnp.array(True)))
    return lab, fg & (lab == idx)


def connected_components(mask: Bool[ArrayLike, "H W"]) -> tuple[Int[Array, "H W"], Int[Array, ""]]:
    """8-connected components of a binary mask: the partition of ``cv2.connectedComponents``.

    Min-label propagation over the 3 x 3 neighbourhood (8 sweeps, then one pointer jump,
    per step of one ``lax.while_loop``) until nothing changes; components are then numbered
    1, 2, ... in the raster order of their first pixel, background 0: the labels of OpenCV's
    ``CCL_WU`` / ``CCL_SAUF`` algorithms (OpenCV's default block-based algorithm gives the
    same partition, numbered in another order).

    Args:
        mask: (H, W) bool.

    Returns:
        (labels, n): (H, W) int32 labels, and the number of components () int32. jit / vmap.
    """
    lab, roots = _root_labels(mask)
    h, w = mask.shape
    fg = mask.astype(bool)
    roots = roots.reshape(-1)
    rank = jnp.cumsum(roots.astype(jnp.int32))
    rank = jnp.concatenate([rank, jnp.zeros(1, jnp.int32)])
    labels = jnp.where(fg, rank[lab.reshape(-1)].reshape(h, w), 0)
    return labels.astype(jnp.int32), jnp.sum(roots).astype(jnp.int32)


class Blob(eqx.Module):
    """The largest 8-connected blob of a mask (the papers' single surviving region).

    Fields (all arrays; batched under vmap):
        found: () bool, False when the mask is empty.
        n_blobs: () int32, number of components (more than 1 means several survived).
        label: () int32, OpenCV-style label of the chosen blob (0 when not found).
        area: () int32, its area in pixels.
        centroid: (2,) float64 ``(x, y)`` pixel-centre convention, in the mask's pixels;
            ``(0, 0)`` (never NaN) when not found.
        angle: () float64 rad, major-axis angle from +x towards +y (image axes, y down),
            in (-pi/2, pi/2]; 0 when not found or when the blob is isotropic.
        mask: (H, W) bool, the chosen blob.
    """

    found: Array
    n_blobs: Array
    label: Array
    area: Array
    centroid: Array
    angle: Array
    mask: Array


def largest_blob(mask: Bool[ArrayLike, "H W"]) -> Blob:
    """Largest 8-connected component of a mask: area, centroid, major-axis angle.

    Ties in area go to the lowest label (first in raster order), as ``np.argmax`` over the
    areas of ``cv2.connectedComponentsWithStatsWithAlgorithm(..., cv2.CCL_WU)``. The angle is
    ``0.5 atan2(2 mu11, mu20 - mu02)`` from the blob's central moments (``cv2.moments``).

    Args:
        mask: (H, W) bool.

    Returns:
        Blob. jit / vmap.
    """
    lab, roots = _root_labels(mask)
    h, w = mask.shape
    n_pix = h * w
    flat = lab.reshape(-1)
    roots = roots.reshape(-1)
    n = jnp.sum(roots).astype(jnp.int32)
    area = jnp.zeros(n_pix + 1, jnp.int32).at[flat].add(1)[:n_pix]
    root = jnp.argmax(area).astype(jnp.int32)  # first maximum: lowest raster-order label
    found = n > 0
    below = jnp.arange(n_pix, dtype=jnp.int32) <= root
    best = jnp.where(found, jnp.sum(roots & below, dtype=jnp.int32), 0)
    sel = (lab == root) & found
    a = jnp.sum(sel).astype(jnp.int32)
    ys, xs = jnp.mgrid[0:h, 0:w]
    xs = xs.astype(jnp.float64)
    ys = ys.astype(jnp.float64)
    wsel = sel.astype(jnp.float64)
    safe = jnp.maximum(a, 1).astype(jnp.float64)
    m10 = jnp.sum(wsel * xs)
    m01 = jnp.sum(wsel * ys)
    cx = m10 / safe
    cy = m01 / safe
    mu20 = jnp.sum(wsel * xs * xs) - cx * m10
    mu02 = jnp.sum(wsel * ys * ys) - cy * m01
    mu11 = jnp.sum(wsel * xs * ys) - cx * m01
    iso = jnp.hypot(mu20 - mu02, 2 * mu11) <= _ISOTROPIC * (mu20 + mu02)
    angle = jnp.where(iso | ~found, 0.0, 0.5 * jnp.arctan2(2 * mu11, mu20 - mu02))
    centroid = jnp.where(found, jnp.stack([cx, cy]), 0.0)
    return Blob(
        found=found, n_blobs=n, label=best, area=a, centroid=centroid, angle=angle, mask=sel
    )


def to_full_resolution(
    q_small: Float[ArrayLike, "*b 2"], *, small_size: tuple[int, int], full_size: tuple[int, int]
) -> Float[Array, "*b 2"]:
    """Pixel in a resized image to the full image's pixel, pixel-centre convention.

    ``x_full = (x_small + 0.5) * W_full / W_small - 0.5`` (and likewise y): with 5x
    decimation, small pixel 0 is full pixel 2, the centre of the block 0..4.

    Args:
        q_small: (..., 2) pixels ``(x, y)`` in the small image.
        small_size, full_size: ``(width, height)`` of the two images.

    Returns:
        (..., 2) float64 pixels in the full image.
    """
    s = jnp.array([full_size[0] / small_size[0], full_size[1] / small_size[1]], dtype=jnp.float64)
    return (jnp.asarray(q_small, jnp.float64) + 0.5) * s - 0.5
