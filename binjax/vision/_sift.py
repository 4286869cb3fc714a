"""Sparse (masked SIFT) and dense (SGBM) matching of a rectified pair (paper 002), host side.

Paper 002 (dual-arm bin picking) finds SIFT keypoints only inside each candidate object's
mask ("fewer than ~100 per region"), keeps one-to-one left-right matches whose scales differ
by "less than a single step", and triangulates them with Eq. 1 (``triangulate_rectified``).
OpenCV does SIFT and SGBM; numpy the rules; no JAX here (``binjax.stereo`` adds it).

``match_sift``, step by step (``StereoMatches.counts`` says how many each step rejected):

1. ``sift_keypoints`` on each image: ONE ``cv2.SIFT_create().detectAndCompute`` call on the
   full image with the mask (the descriptors depend on the first octave, the doubled full
   image: crops would change them), then at most ``max_per_region`` keypoints per
   8-connected region of the mask, the strongest by ``response``. SIFT runs with
   ``enable_precise_upscale=True``, so positions are in the pixel-centre convention of
   ``docs/conventions.md`` (OpenCV's default upscaling puts them 0.25 px right and below:
   measured +0.24 px on synthetic blobs).
2. Candidates: a right keypoint may match a left one only inside the epipolar band
   ``|y_l - y_r| <= band_px`` (rectified rows), with disparity ``d = x_l - x_r`` in
   ``(min_disparity, max_disparity]`` and scales allowed by ``scale_rule``. With
   ``search="global"`` (default) they filter the nearest-neighbour matches afterwards;
   with ``search="band"`` they choose the candidates before the descriptor search
   (guided matching: more matches, but the ratio test sees fewer rivals, so more wrong
   ones: 88.2 % vs 94.9 % within 1 px on Middlebury's Motorcycle).
3. Lowe's ratio test (nearest / second-nearest descriptor distance < ``ratio``; a lone
   candidate passes) and one-to-one: the right keypoint's nearest left keypoint must be
   the same (cross-check).
4. Sub-pixel disparity (``refiner``: ``refine_disparities_np`` here, the JAX
   ``binjax.stereo.refine_disparities`` from ``binjax.stereo.match_sift``): normalised
   cross-correlation of a (2h+1)^2 patch along the row (the right row shifted by the
   pair's residual vertical disparity), parabola through the peak, then parabolas over
   halving steps on interpolated blocks; a failed refinement (peak at the window edge,
   patch outside the image, flat patch) rejects the match (``reject_unrefined``).
5. Duplicates (SIFT gives one keypoint per dominant orientation, several at one place):
   one match per left pixel, the smallest descriptor distance.

OpenCV packs a keypoint's pyramid position into ``KeyPoint.octave``:
``octave + (layer << 8) + (round((xi + 0.5) * 255) << 16)``. The low byte is the octave as
a SIGNED int8 (-1 is the doubled first octave), bits 8-15 the DoG layer (1 ..
``nOctaveLayers``), bits 16-23 the sub-layer offset ``xi`` in [-0.5, 0.5] from the
quadratic fit. ``unpack_octave`` decodes it; the absolute scale index is
``octave * nOctaveLayers + layer + xi`` (layers; one octave is ``nOctaveLayers``).
"""

from collections.abc import Callable
from typing import NamedTuple

import cv2
import numpy as np

from ..errors import InputError
from ._refine import SubpixelDisparity, refine_disparities_np

SCALE_RULES = ("layer", "scale", "octave", "none")


def unpack_octave(packed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Decode OpenCV's packed ``KeyPoint.octave`` (see the module docstring).

    Args:
        packed: OpenCV's ``kp.octave`` values, int, any shape.

    Returns:
        ``(octave, layer, xi)``: int32 signed octave (``packed & 255`` read as int8; -1 is
        the doubled image), int32 DoG layer ``(packed >> 8) & 255``, float64 sub-layer offset
        ``((packed >> 16) & 255) / 255 - 0.5``; numpy arrays of ``packed``'s shape.
    """
    p = np.asarray(packed, dtype=np.int64)
    octave = (p & 255).astype(np.uint8).view(np.int8).astype(np.int32)
    layer = ((p >> 8) & 255).astype(np.int32)
    xi = ((p >> 16) & 255) / 255.0 - 0.5
    return octave, layer, xi


class Keypoints(NamedTuple):
    """SIFT keypoints of one image (numpy arrays, N keypoints).

    Fields:
        q: (N, 2) float64 pixels (x, y), pixel-centre convention.
        size: (N,) float64 OpenCV's ``kp.size``: diameter of the meaningful neighbourhood (px).
        angle: (N,) float64 orientation (deg, OpenCV's).
        response: (N,) float64 DoG contrast (the strength used to rank).
        octave: (N,) int32 signed octave (-1: the doubled first octave).
        layer: (N,) int32 DoG layer in the octave (1 .. n_octave_layers).
        layer_index: (N,) int32 absolute DoG layer ``octave * n_octave_layers + layer``.
        scale_index: (N,) float64 ``layer_index + xi`` (layers, continuous).
        region: (N,) int32 label of the mask region holding the keypoint (1, 2, ...; 0 when
            there is no mask).
        descriptors: (N, 128) float32 SIFT descriptors.
    """

    q: np.ndarray
    size: np.ndarray
    angle: np.ndarray
    response: np.ndarray
    octave: np.ndarray
    layer: np.ndarray
    layer_index: np.ndarray
    scale_index: np.ndarray
    region: np.ndarray
    descriptors: np.ndarray


def _gray(image, what: str) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        a = cv2.cvtColor(a, cv2.COLOR_BGR2GRAY if a.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    if a.ndim != 2 or a.size == 0:
        raise InputError(f"{what}: expected an (H, W) or (H, W, 3) image, got {a.shape}")
    if a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
    return a


def _mask_labels(mask, shape, what: str) -> tuple[np.ndarray | None, np.ndarray | None]:
    if mask is None:
        return None, None
    m = np.asarray(mask)
    if m.ndim == 3:
        m = m[..., 0]
    if m.shape != shape:
        raise InputError(f"{what}: mask shape {m.shape} differs from the image's {shape}")
    m8 = (m > 0).astype(np.uint8) * 255
    _, labels = cv2.connectedComponents(m8, connectivity=8)
    return m8, labels.astype(np.int32)


def _sift(n_octave_layers: int, contrast_threshold: float, edge_threshold: float, sigma: float):
    args = (0, n_octave_layers, contrast_threshold, edge_threshold, sigma)
    try:
        return cv2.SIFT_create(*args, enable_precise_upscale=True), 0.0
    except TypeError:  # OpenCV < 4.8: default upscaling, positions 0.25 px right and below
        return cv2.SIFT_create(*args), 0.25


def sift_keypoints(
    image: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    max_per_region: int | None = 100,
    n_octave_layers: int = 3,
    contrast_threshold: float = 0.04,
    edge_threshold: float = 10.0,
    sigma: float = 1.6,
) -> Keypoints:
    """SIFT keypoints and descriptors inside a mask, at most ``max_per_region`` per region.

    SYNOPSIS
        kp = sift_keypoints(left_rect, mask=mask)       # kp.q (N, 2) px, kp.descriptors

    One ``detectAndCompute`` call on the whole image, then the ``max_per_region`` strongest
    (``response``) keypoints of each 8-connected region of ``mask`` (paper 002: fewer than
    ~100 per candidate object). An image without a mask has no regions, no cap.

    Args:
        image: (H, W) uint8 gray or (H, W, 3) BGR image.
        mask: (H, W) mask, non-zero where keypoints may lie; None: the whole image.
        max_per_region: cap per region; None: no cap.
        n_octave_layers, contrast_threshold, edge_threshold, sigma: ``cv2.SIFT_create``'s.

    Returns:
        ``Keypoints`` (numpy), pixels in the pixel-centre convention.
    """
    gray = _gray(image, "sift_keypoints")
    m8, labels = _mask_labels(mask, gray.shape, "sift_keypoints")
    sift, offset = _sift(n_octave_layers, contrast_threshold, edge_threshold, sigma)
    kps, desc = sift.detectAndCompute(gray, m8)
    n = len(kps)
    q = np.array([k.pt for k in kps], dtype=np.float64).reshape(n, 2) - offset
    packed = np.array([k.octave for k in kps], dtype=np.int64)
    octave, layer, xi = unpack_octave(packed)
    response = np.array([k.response for k in kps], dtype=np.float64)
    region = np.zeros(n, dtype=np.int32)
    if labels is not None:
        ix = np.clip(np.rint(q).astype(int), 0, np.array(gray.shape[::-1]) - 1)
        region = labels[ix[:, 1], ix[:, 0]]
    keep = np.arange(n)
    if labels is not None and max_per_region is not None:
        order = np.lexsort((-response, region))  # by region, strongest first
        rank = np.arange(n) - np.searchsorted(region[order], region[order])  # within region
        keep = np.sort(order[rank < max_per_region])
    desc = np.zeros((0, 128), np.float32) if desc is None else desc.astype(np.float32)
    return Keypoints(
        q=q[keep],
        size=np.array([k.size for k in kps], dtype=np.float64).reshape(n)[keep],
        angle=np.array([k.angle for k in kps], dtype=np.float64).reshape(n)[keep],
        response=response[keep],
        octave=octave[keep],
        layer=layer[keep],
        layer_index=(octave * n_octave_layers + layer)[keep],
        scale_index=(octave * n_octave_layers + layer + xi)[keep],
        region=region[keep].astype(np.int32),
        descriptors=desc[keep],
    )


class StereoMatches(NamedTuple):
    """Matches of a rectified pair (numpy arrays, N matches), from ``match_sift``/``match_sgbm``.

    Fields:
        q_left, q_right: (N, 2) float64 rectified pixels (px, pixel-centre convention);
            ``q_right = q_left + (-disparity, row_offset)``.
        disparity: (N,) float64 ``x_left - x_right`` (px, no ``doffs`` added).
        size_left, size_right: (N,) float64 keypoint diameters (px; 0 for dense).
        octave_left, octave_right, layer_left, layer_right: (N,) int32 (see
            ``unpack_octave``; 0 for dense, where layer 0 means no keypoint).
        row_offset: (N,) float64 ``y_right - y_left`` (px): the one the refinement used, the
            keypoints' own for unrefined matches, 0 for dense.
        distance: (N,) float32 descriptor distance (0 for dense).
        score: (N,) float64 NCC of the sub-pixel refinement (0 when not refined / dense).
        refined: (N,) bool, the sub-pixel refinement succeeded.
        region: (N,) int32 left mask region (0 without a mask).
        counts: dict ``name -> int``: keypoints found and how many each step rejected
            (module docstring), and ``matches``, the final N.
    """

    q_left: np.ndarray
    q_right: np.ndarray
    disparity: np.ndarray
    size_left: np.ndarray
    size_right: np.ndarray
    octave_left: np.ndarray
    octave_right: np.ndarray
    layer_left: np.ndarray
    layer_right: np.ndarray
    row_offset: np.ndarray
    distance: np.ndarray
    score: np.ndarray
    refined: np.ndarray
    region: np.ndarray
    counts: dict


def _distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # (Nl, Nr) float32 Euclidean descriptor distances (float32 is ample: SIFT entries <= 255)
    a32, b32 = a.astype(np.float32), b.astype(np.float32)
    d2 = a32 @ b32.T
    d2 *= -2.0
    d2 += (a32 * a32).sum(1)[:, None]
    d2 += (b32 * b32).sum(1)[None, :]
    np.maximum(d2, 0.0, out=d2)
    return np.sqrt(d2, out=d2)


def _rules(kl: Keypoints, kr: Keypoints, il, ir, limits):
    """The band / disparity / scale rules of pairs ``(il, ir)`` (index arrays, broadcast)."""
    band_px, min_disparity, max_disparity, rule = limits
    band = np.abs(kl.q[il, 1] - kr.q[ir, 1]) <= band_px
    d = kl.q[il, 0] - kr.q[ir, 0]
    disp = d > min_disparity
    if max_disparity is not None:
        disp &= d <= max_disparity
    if rule == "layer":
        scale = np.abs(kl.layer_index[il] - kr.layer_index[ir]) < 1
    elif rule == "scale":
        scale = np.abs(kl.scale_index[il] - kr.scale_index[ir]) < 1.0
    elif rule == "octave":
        scale = kl.octave[il] == kr.octave[ir]
    else:
        scale = np.ones(np.broadcast_shapes(np.shape(il), np.shape(ir)), bool)
    return band, disp, scale


def _nearest(D: np.ndarray, ratio: float):
    # nearest right keypoint of each left one, its distance, the ratio test, the cross-check
    n_l, n_r = D.shape
    if n_r == 0 or n_l == 0:
        z = np.zeros(n_l, bool)
        return np.zeros(n_l, int), np.full(n_l, np.inf, np.float32), z, z
    best = np.argmin(D, axis=1)
    rows = np.arange(n_l)
    d1 = D[rows, best]
    saved = D[rows, best].copy()
    D[rows, best] = np.inf  # second nearest: the minimum without the nearest
    d2 = D.min(axis=1)
    D[rows, best] = saved
    ratio_ok = d1 < ratio * d2
    cross_ok = np.argmin(D, axis=0)[best] == rows
    return best, d1, ratio_ok & np.isfinite(d1), cross_ok & np.isfinite(d1)


def match_sift(
    left: np.ndarray,
    right: np.ndarray,
    *,
    mask_left: np.ndarray | None = None,
    mask_right: np.ndarray | None = None,
    max_per_region: int | None = 100,
    ratio: float = 0.8,
    scale_rule: str = "layer",
    band_px: float = 1.0,
    min_disparity: float = 0.0,
    max_disparity: float | None = None,
    search: str = "global",
    refine: bool = True,
    half_patch: int = 3,
    radius: int = 2,
    passes: int = 4,
    row_offset: str | float = "median",
    reject_unrefined: bool = True,
    refiner: Callable[..., SubpixelDisparity] = refine_disparities_np,
) -> StereoMatches:
    """Paper 002's masked SIFT stereo matching of a rectified pair (module docstring's steps).

    SYNOPSIS
        m = match_sift(left_rect, right_rect, mask_left=mask)
        m.q_left, m.q_right, m.disparity, m.counts
        z = depth_from_disparity(m.disparity, f, baseline_m, doffs_px=doffs)

    Args:
        left, right: (H, W) uint8 gray or BGR rectified images of the same size.
        mask_left, mask_right: (H, W) masks of candidate regions (non-zero inside); None:
            the whole image, uncapped.
        max_per_region: keypoints kept per mask region (strongest first); None: no cap.
        ratio: Lowe's ratio (nearest / second-nearest distance must be below it).
        scale_rule: "less than a single step" of scale between the two keypoints:
            ``"layer"``: ``|layer_index_l - layer_index_r| < 1`` on the absolute DoG layer
            ``octave * nOctaveLayers + layer`` (integers: the same layer); ``"scale"``: the
            same on the continuous ``layer_index + xi``; ``"octave"``: the same octave;
            ``"none"``: no scale rule. On Middlebury "layer" keeps 82-91 % of the
            "none" matches, the more accurate ones (97.5 / 94.9 / 94.4 % within 1 px).
        band_px: epipolar band, ``|y_l - y_r| <= band_px`` (px).
        min_disparity, max_disparity: accepted ``d = x_l - x_r`` in ``(min, max]`` (px);
            ``max_disparity`` None: no upper bound.
        search: ``"band"`` (rules pick the candidates before the descriptor search) or
            ``"global"`` (nearest neighbour over all keypoints, rules filter afterwards).
        refine: run ``refiner`` (NCC, parabola) on the matches.
        half_patch, radius, passes: its patch half-size, search radius (px) and passes.
        row_offset: the right row offset ``dy = y_right - y_left`` the refinement samples:
            ``"median"`` (default): the median over the matches of the keypoints'
            ``y_r - y_l`` (one residual vertical disparity for the pair: a 0.27 px offset
            on Middlebury's Adirondack biases a row-only NCC by ~0.03 px); ``"keypoint"``:
            each match's own keypoint rows; a number (px): that offset (0: trust the
            rectification).
        reject_unrefined: drop matches whose refinement failed (else keep the keypoints'
            disparity with ``refined`` False); ``counts["refine"]`` also counts refined
            disparities that fell to ``min_disparity`` or below.
        refiner: the batched refinement ``refiner(left, right, q_left, q_right, *,
            half_patch, radius, passes) -> SubpixelDisparity``: ``refine_disparities_np``
            (numpy, default here) or ``binjax.stereo.refine_disparities`` (JAX, the default
            of ``binjax.stereo.match_sift``); the two agree within 1e-9 px.

    Returns:
        ``StereoMatches`` (numpy; float64 pixels in the rectified images).

    Raises:
        InputError: images of different sizes, unknown ``scale_rule`` / ``search``.
    """
    gl, gr = _gray(left, "match_sift left"), _gray(right, "match_sift right")
    if gl.shape != gr.shape:
        raise InputError(f"match_sift: left image {gl.shape} and right {gr.shape} differ in size")
    if scale_rule not in SCALE_RULES:
        raise InputError(f"match_sift: scale_rule must be one of {SCALE_RULES}, got {scale_rule!r}")
    if search not in ("band", "global"):
        raise InputError(f"match_sift: search must be 'band' or 'global', got {search!r}")
    if isinstance(row_offset, str) and row_offset not in ("median", "keypoint"):
        raise InputError(f"match_sift: row_offset {row_offset!r}: 'median', 'keypoint' or px")
    kl = sift_keypoints(gl, mask=mask_left, max_per_region=max_per_region)
    kr = sift_keypoints(gr, mask=mask_right, max_per_region=max_per_region)
    counts = {"keypoints_left": len(kl.q), "keypoints_right": len(kr.q)}
    n_l = len(kl.q)
    D = _distances(kl.descriptors, kr.descriptors)
    alive = np.ones(n_l, bool)
    names = ("band", "disparity", "scale")
    limits = (band_px, min_disparity, max_disparity, scale_rule)
    if search == "band":
        rules = _rules(kl, kr, np.arange(n_l)[:, None], np.arange(len(kr.q))[None, :], limits)
        allowed = np.ones(D.shape, bool)
        for name, rule in zip(names, rules, strict=True):
            allowed &= rule  # left keypoints this rule leaves without a candidate:
            has = allowed.any(axis=1) if allowed.shape[1] else np.zeros(n_l, bool)
            counts[name] = int((alive & ~has).sum())
            alive &= has
        D[~allowed] = np.inf
    best, dist, ratio_ok, cross_ok = _nearest(D, ratio)
    for name, ok in (("ratio", ratio_ok), ("cross_check", cross_ok)):
        counts[name] = int((alive & ~ok).sum())
        alive &= ok
    if search == "global":
        rules = _rules(kl, kr, np.arange(n_l), best, limits)
        for name, ok in zip(names, rules, strict=True):
            counts[name] = int((alive & ~ok).sum())
            alive &= ok
    il = np.flatnonzero(alive)
    ir = best[il]
    q_left = kl.q[il]
    d = kl.q[il, 0] - kr.q[ir, 0]
    dy_kp = kr.q[ir, 1] - kl.q[il, 1]
    if row_offset == "keypoint":
        dy = dy_kp
    else:
        dy_all = np.median(dy_kp) if len(il) else 0.0
        dy = np.full(len(il), dy_all if row_offset == "median" else float(row_offset))
    refined = np.zeros(len(il), bool)
    score = np.zeros(len(il))
    if refine and len(il):
        q_guess = np.stack([kr.q[ir, 0], q_left[:, 1] + dy], axis=-1)
        res = refiner(gl, gr, q_left, q_guess, half_patch=half_patch, radius=radius, passes=passes)
        refined = res.ok
        score = res.score
        q_left = np.where(refined[:, None], res.q_left, q_left)
        d = np.where(refined, res.disparity, d)
    dy = np.where(refined, dy, dy_kp)
    keep = refined if (refine and reject_unrefined) else np.ones(len(il), bool)
    keep &= d > min_disparity  # the refined disparity keeps the disparity rule
    counts["refine"] = int((~keep).sum())
    # one match per left pixel (SIFT's orientation duplicates): smallest descriptor distance
    idx = np.flatnonzero(keep)
    order = idx[np.argsort(dist[il][idx], kind="stable")]
    _, first = np.unique(np.round(q_left[order], 3).reshape(-1, 2), axis=0, return_index=True)
    chosen = np.sort(order[first])
    counts["duplicate"] = int(len(idx) - len(chosen))
    il, ir, q_left, d, dy = il[chosen], ir[chosen], q_left[chosen], d[chosen], dy[chosen]
    counts["matches"] = len(il)
    q_right = np.stack([q_left[:, 0] - d, q_left[:, 1] + dy], axis=-1).reshape(-1, 2)
    kp = (kl.size[il], kr.size[ir], kl.octave[il], kr.octave[ir], kl.layer[il], kr.layer[ir])
    rest = (dy, dist[il].astype(np.float32), score[chosen], refined[chosen], kl.region[il])
    return StereoMatches(q_left.reshape(-1, 2), q_right, d, *kp, *rest, counts)


def match_sgbm(
    left: np.ndarray,
    right: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    min_disparity: int = 0,
    num_disparities: int = 64,
    block_size: int = 5,
    uniqueness_ratio: int = 10,
    speckle_window: int = 100,
    speckle_range: int = 2,
    disp12_max_diff: int = 1,
) -> StereoMatches:
    """Dense disparities of a rectified pair by ``cv2.StereoSGBM``, at the mask's pixels.

    SYNOPSIS
        m = match_sgbm(left_rect, right_rect, mask=mask, num_disparities=96)

    SGBM runs on the whole pair (its path aggregation needs the context); the result keeps
    the pixels inside ``mask`` whose disparity is valid (OpenCV's fixed-point value / 16;
    invalid pixels are below ``min_disparity``). Penalties ``P1 = 8 c s^2``,
    ``P2 = 32 c s^2`` (c channels, s ``block_size``) as OpenCV's sample; mode ``SGBM_3WAY``.

    Args:
        left, right: (H, W) uint8 gray or (H, W, 3) BGR rectified images, same size.
        mask: (H, W) non-zero where disparities are wanted; None: everywhere.
        min_disparity, num_disparities: searched ``d`` in
            ``[min_disparity, min_disparity + num_disparities)`` (px); ``num_disparities`` is
            rounded up to a multiple of 16.
        block_size: odd matching block side (px).
        uniqueness_ratio, speckle_window, speckle_range, disp12_max_diff: OpenCV's.

    Returns:
        ``StereoMatches`` (float64 pixels in the pixel-centre convention, disparity at 1/16 px);
        keypoint fields are zeros; ``counts``: ``mask_pixels``, ``invalid``, ``matches``.

    Raises:
        InputError: images of different sizes or a mask of another size.
    """
    a, b = np.asarray(left), np.asarray(right)
    if a.shape != b.shape or a.ndim not in (2, 3):
        raise InputError(f"match_sgbm: left image {a.shape} and right {b.shape} differ in size")
    if a.dtype != np.uint8:
        a = np.clip(a, 0, 255).astype(np.uint8)
        b = np.clip(b, 0, 255).astype(np.uint8)
    m8, labels = _mask_labels(mask, a.shape[:2], "match_sgbm")
    c = 1 if a.ndim == 2 else a.shape[2]
    nd = int(16 * np.ceil(max(int(num_disparities), 16) / 16))
    sgbm = cv2.StereoSGBM_create(
        minDisparity=int(min_disparity),
        numDisparities=nd,
        blockSize=int(block_size),
        P1=8 * c * block_size**2,
        P2=32 * c * block_size**2,
        disp12MaxDiff=int(disp12_max_diff),
        uniquenessRatio=int(uniqueness_ratio),
        speckleWindowSize=int(speckle_window),
        speckleRange=int(speckle_range),
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    disp = sgbm.compute(a, b).astype(np.float64) / 16.0
    inside = np.ones(disp.shape, bool) if m8 is None else m8 > 0
    ys, xs = np.nonzero(inside & (disp >= min_disparity))
    d = disp[ys, xs]
    n = len(d)
    q_left = np.stack([xs, ys], axis=-1).astype(np.float64).reshape(n, 2)
    q_right = np.stack([xs - d, ys], axis=-1).reshape(n, 2)
    counts = {"mask_pixels": int(inside.sum()), "invalid": int(inside.sum() - n), "matches": n}
    zf, zi = np.zeros(n), np.zeros(n, np.int32)
    region = zi if labels is None else labels[ys, xs]
    keypoint_fields = (zf, zf, zi, zi, zi, zi, zf, zf.astype(np.float32), zf, zi > 0)
    return StereoMatches(q_left, q_right, d, *keypoint_fields, region, counts)
