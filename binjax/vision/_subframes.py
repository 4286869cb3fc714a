"""Paper 003, step 1: sub-frames, empty-belt references and occupancy (numpy + OpenCV).

Faibish et al. divide each 640 x 480 frame into sub-frames, store the sub-frames of the empty
scene as references and process only the sub-frames whose difference from the reference shows
an object. binjax's readings:

- Grid: ``grid = (rows, cols)`` equal sub-frames; ``rows`` must divide the image height and
  ``cols`` its width exactly (4 x 4 on 640 x 480 gives 160 x 120 px sub-frames), and every
  sub-frame must be at least ``MIN_SUBFRAME_PX`` pixels on each side.
- Reference: the per-pixel (so per-sub-frame, per-channel) median of a few empty-belt frames,
  rounded to uint8; the median removes sensor noise and anything that crossed the belt in
  fewer than half the frames.
- Difference: ``d = max_c |I_c - R_c|`` (uint8), the largest per-channel change from the
  reference. It does not depend on the object being brighter or darker than the belt.
- Occupancy rule: a sub-frame is occupied when at least ``min_fraction`` of its pixels (and at
  least one) have ``d > diff_threshold``. The default threshold, 24 gray levels, is the
  "object detection threshold" of the paper's Fig. 5 example.

Images are uint8 ``(H, W)`` gray or ``(H, W, 3)`` colour (any channel order; the brightness
rule of ``object_masks`` reads BGR, as ``cv2.imread``), rows down, pixel (0, 0) the centre of
the top-left pixel (``docs/conventions.md``). Everything here runs on the host in numpy /
OpenCV with no Python loop over pixels.
"""

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError

#: smallest accepted sub-frame side (px).
MIN_SUBFRAME_PX = 8
#: the paper's object detection threshold (Fig. 5: 24 gray levels of the difference image).
DETECTION_THRESHOLD = 24.0


@dataclass(frozen=True)
class SubframeGrid:
    """The sub-frames of one image size, in raster order (row by row, left to right).

    Fields:
        image_shape: ``(H, W)`` in pixels.
        grid: ``(rows, cols)``.
        size: ``(h, w)`` of one sub-frame, ``(H // rows, W // cols)`` px.
        slices: ``rows * cols`` pairs ``(row_slice, col_slice)``; sub-frame ``k = r * cols + c``
            is ``image[slices[k]]``.
        boxes: ``(rows * cols, 4)`` int64 ``(x0, y0, x1, y1)``, the pixel columns ``x0 ..
            x1 - 1`` and rows ``y0 .. y1 - 1`` (end exclusive, as slices).
    """

    image_shape: tuple[int, int]
    grid: tuple[int, int]
    size: tuple[int, int]
    slices: tuple[tuple[slice, slice], ...]
    boxes: np.ndarray


def _divisors(n: int) -> str:
    return ", ".join(str(k) for k in range(1, n + 1) if n % k == 0 and n // k >= MIN_SUBFRAME_PX)


def subframe_grid(image_shape: tuple[int, ...], *, grid: tuple[int, int] = (4, 4)) -> SubframeGrid:
    """Split an image of ``image_shape`` into ``grid = (rows, cols)`` equal sub-frames.

    SYNOPSIS
        g = subframe_grid((480, 640), grid=(4, 4)); sub = image[g.slices[5]]  # 120 x 160

    Paper 003, step 1. ``rows`` must divide H and ``cols`` must divide W exactly, each
    sub-frame at least ``MIN_SUBFRAME_PX`` px a side; anything else raises ``InputError``
    naming the grids that fit.

    Args:
        image_shape: ``(H, W)`` or ``(H, W, C)`` (an image's ``.shape``).
        grid: ``(rows, cols)`` positive integers.

    Returns:
        ``SubframeGrid`` (numpy, host side).
    """
    shape = tuple(int(s) for s in image_shape)
    if len(shape) not in (2, 3) or min(shape[:2]) <= 0:
        raise InputError(
            f"image_shape: expected (H, W) or (H, W, C) of a non-empty image, got {shape}"
        )
    h, w = shape[:2]
    try:
        rows, cols = (int(g) for g in grid)
        if (rows, cols) != tuple(grid):
            raise ValueError
    except (TypeError, ValueError):
        raise InputError(
            f"grid: expected (rows, cols) integers, e.g. (4, 4); got {grid!r}"
        ) from None
    if rows < 1 or cols < 1:
        raise InputError(f"grid: rows and cols must be >= 1, got {(rows, cols)}")
    if h % rows or w % cols or h // rows < MIN_SUBFRAME_PX or w // cols < MIN_SUBFRAME_PX:
        raise InputError(
            f"grid {(rows, cols)} does not split a {h} x {w} (H x W) image into equal"
            f" sub-frames of at least {MIN_SUBFRAME_PX} px: rows must divide {h} (one of"
            f" {_divisors(h)}) and cols must divide {w} (one of {_divisors(w)})"
        )
    sh, sw = h // rows, w // cols
    slices, boxes = [], []
    for r in range(rows):
        for c in range(cols):
            slices.append((slice(r * sh, (r + 1) * sh), slice(c * sw, (c + 1) * sw)))
            boxes.append((c * sw, r * sh, (c + 1) * sw, (r + 1) * sh))
    return SubframeGrid((h, w), (rows, cols), (sh, sw), tuple(slices), np.asarray(boxes, np.int64))


def check_image(image, name: str = "image") -> np.ndarray:
    """Raise InputError unless ``image`` is a non-empty uint8 (H, W) or (H, W, 3) array."""
    if not isinstance(image, np.ndarray):
        raise InputError(
            f"{name}: expected a numpy uint8 (H, W) or (H, W, 3) image, got"
            f" {type(image).__name__}; convert with np.asarray(...)"
        )
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3)):
        raise InputError(
            f"{name}: expected (H, W) gray or (H, W, 3) colour, got shape {image.shape}"
        )
    if image.size == 0:
        raise InputError(f"{name}: the image is empty (shape {image.shape})")
    if image.dtype != np.uint8:
        raise InputError(
            f"{name}: expected uint8 levels 0..255, got {image.dtype};"
            " convert with np.clip(x, 0, 255).astype(np.uint8)"
        )
    return image


def check_same(image: np.ndarray, reference: np.ndarray) -> None:
    """Raise InputError unless ``image`` and ``reference`` are images of one shape."""
    check_image(image)
    check_image(reference, "reference")
    if image.shape != reference.shape:
        raise InputError(
            f"image {image.shape} and reference {reference.shape} differ in shape: build the"
            " reference with reference_frames() from empty-belt frames of the same camera,"
            " size and colour format as the images"
        )


def reference_frames(empty_images) -> np.ndarray:
    """The empty-belt reference: the per-pixel, per-channel median of empty frames.

    SYNOPSIS
        ref = reference_frames([empty0, empty1, empty2])   # (480, 640, 3) uint8

    Paper 003, step 1 (the stored reference sub-frames; sub-frame k of the reference is
    ``ref[subframe_grid(ref.shape).slices[k]]``). The median is rounded half up to uint8;
    with one frame the reference is that frame.

    Args:
        empty_images: a sequence of N >= 1 uint8 images of one shape, (H, W) or (H, W, 3),
            or one (N, H, W[, 3]) uint8 array (a single (H, W) or (H, W, 3) array is one
            frame).

    Returns:
        (H, W[, 3]) uint8, the shape of one frame.
    """
    if isinstance(empty_images, np.ndarray) and (
        empty_images.ndim == 2 or (empty_images.ndim == 3 and empty_images.shape[2] == 3)
    ):
        empty_images = [empty_images]  # one (H, W) or (H, W, 3) frame, not a stack
    frames = list(empty_images)
    if not frames:
        raise InputError("empty_images: pass at least one frame of the empty belt")
    for k, f in enumerate(frames):
        check_image(f, f"empty_images[{k}]")
        if f.shape != frames[0].shape:
            raise InputError(
                f"empty_images[{k}] has shape {f.shape}, empty_images[0] {frames[0].shape}:"
                " the reference frames must all come from one camera at one size"
            )
    if len(frames) == 1:
        return frames[0].copy()
    med = np.median(np.stack(frames), axis=0)
    return np.floor(med + 0.5).astype(np.uint8)


def difference_image(image: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The colour difference ``d = max_c |I_c - R_c|`` of an image from its reference.

    Paper 003, step 1 (the difference image). Polarity-free: a dark object on a light belt
    gives as large a ``d`` as a light one on a dark belt.

    Args:
        image, reference: uint8 images of one shape, (H, W) or (H, W, 3).

    Returns:
        (H, W) uint8 gray levels.
    """
    check_same(image, reference)
    d = cv2.absdiff(image, reference)
    if d.ndim == 3 and d.shape[2] == 1:
        return d[:, :, 0]
    if d.ndim == 3:
        c0, c1, c2 = cv2.split(d)  # cv2.max of the planes: ~30x numpy's max(axis=2)
        return cv2.max(cv2.max(c0, c1), c2)
    return d


def _occupied(d: np.ndarray, g: SubframeGrid, diff_threshold: float, min_fraction: float):
    rows, cols = g.grid
    sh, sw = g.size
    changed = (d > diff_threshold).view(np.uint8).reshape(rows, sh, cols, sw)
    counts = changed.sum(axis=(1, 3), dtype=np.int64)
    need = max(1, int(np.ceil(min_fraction * sh * sw)))
    return counts >= need


def _check_occupancy_options(diff_threshold, min_fraction) -> None:
    if not 0.0 <= float(diff_threshold) < 255.0:
        raise InputError(
            f"diff_threshold must be a gray level in [0, 255), got {diff_threshold};"
            f" the paper's detection threshold is {DETECTION_THRESHOLD:g}"
        )
    if not 0.0 <= float(min_fraction) <= 1.0:
        raise InputError(f"min_fraction must be in [0, 1], got {min_fraction}; e.g. 0.005")


def occupied_subframes(
    image: np.ndarray,
    reference: np.ndarray,
    *,
    grid: tuple[int, int] = (4, 4),
    diff_threshold: float = DETECTION_THRESHOLD,
    min_fraction: float = 0.005,
) -> np.ndarray:
    """Which sub-frames hold an object (paper 003, step 1: only those are processed).

    Rule: sub-frame ``(r, c)`` is occupied when at least ``max(1, ceil(min_fraction h w))``
    of its ``h w`` pixels have ``difference_image(image, reference) > diff_threshold``, i.e.
    differ from the empty-belt reference by more than ``diff_threshold`` gray levels in at
    least one channel. The default 0.5 % is 96 px of a 160 x 120 sub-frame: isolated noise
    pixels do not occupy a sub-frame, a few-pixel corner of an object does not either.

    Args:
        image: (H, W) or (H, W, 3) uint8 frame.
        reference: the same shape, from ``reference_frames``.
        grid: ``(rows, cols)``, as ``subframe_grid``.
        diff_threshold: gray levels (the paper's object detection threshold, 24).
        min_fraction: in [0, 1].

    Returns:
        (rows, cols) bool numpy array.
    """
    check_same(image, reference)
    g = subframe_grid(image.shape, grid=grid)
    _check_occupancy_options(diff_threshold, min_fraction)
    return _occupied(difference_image(image, reference), g, diff_threshold, min_fraction)
