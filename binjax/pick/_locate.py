"""The stereo top-face locator (paper 002's method, binjax's picker in every world).

One rectified pair in, one checked pick pose out:

1. candidates: near-rectangular regions of the left image (``find_candidates``); when no
   gray level gives one, the height layers of a dense disparity map
   (``find_candidates_depth``, binjax's fallback);
2. masked SIFT inside them, matched to the right image along rectified rows
   (``binjax.stereo.match_sift``: one-to-one, ratio test, scale rule, sub-pixel disparity);
3. Eq. 1 triangulation of every match in the left rectified frame
   (``binjax.stereo.triangulate_rectified``);
4. per candidate with at least ``min_points`` matches, a robust plane (RANSAC + IRLS,
   ``binjax.stereo.fit_plane_robust``), the four corner rays meeting it
   (``face_from_corners``): pick point, axes, side lengths, normal;
5. eq. 2-3's cost over the usable faces (``select_pick``): the face to pick.

Frames: pixels are rectified pixels (pixel-centre convention); points are first in the
left rectified camera's frame, then in the base frame through
``T_base_rect0 = T_base_cam0 @ [R_rect0_cam0^T, 0]``. Units m, float64.
"""

import dataclasses
from typing import NamedTuple

import cv2
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..base import invert_T
from ..errors import InputError
from ..stereo import (
    RectifiedPair,
    fit_plane_robust,
    match_sgbm,
    match_sift,
    triangulate_rectified,
)
from ._candidates import Candidate, CandidateOptions, find_candidates, find_candidates_depth
from ._cost import select_pick
from ._face import Face, face_from_corners


@dataclasses.dataclass(frozen=True, kw_only=True)
class LocateOptions:
    """Settings of ``locate_top_face`` (immutable; defaults for 640 x 480 bin images).

    Fields:
        candidates: ``CandidateOptions`` of the rectangle search (left image).
        max_per_region: SIFT keypoints kept per candidate region (paper 002: about 100).
        ratio: Lowe's ratio of the matching.
        scale_rule: ``"layer"`` or ``"octave"``, the two readings of 002's "less than a
            single step" (``binjax.stereo.match_sift``).
        band_px: epipolar band of the rectified rows (px).
        min_points: matches a face needs before its plane is fitted (>= 3).
        plane_threshold_m: RANSAC inlier distance (m).
        weights: eq. 2's ``(delta, rho, lambda)`` for distance, orientation and scale
            (``binjax.pick.fit_cost_weights`` fits them; the default favours the nearest
            face, i.e. the topmost under a camera looking down).
        distance: ``"camera"`` or ``"height"`` (``cost_terms``).
        seed: RANSAC's PRNG seed (the locator is deterministic per seed).
        method: ``"sift"`` (002's sparse masked SIFT) or ``"sgbm"`` (dense
            ``cv2.StereoSGBM`` inside the candidates: for faces with little texture).
        depth_range_m: ``(near, far)`` depths searched by ``"sgbm"`` (m, camera 0), mapped to
            disparities ``f b / z``.
        max_points: at most this many dense matches per face enter the plane fit (evenly
            subsampled; ``"sgbm"`` only).
        depth_fallback: when no gray level gives a candidate, look for them in the height
            layers of a dense SGBM disparity map over ``depth_range_m``
            (``find_candidates_depth``; binjax's fallback, not paper 002's step 1), then go
            on with ``method``'s matches inside them.
        layer_m: the height step between those layers (m; about half an object's height).
    """

    candidates: CandidateOptions = dataclasses.field(default_factory=CandidateOptions)
    max_per_region: int = 100
    ratio: float = 0.8
    scale_rule: str = "layer"
    band_px: float = 1.0
    min_points: int = 6
    plane_threshold_m: float = 0.002
    weights: tuple[float, float, float] = (0.6, 0.2, 0.2)
    distance: str = "camera"
    seed: int = 0
    method: str = "sift"
    depth_range_m: tuple[float, float] = (0.25, 1.5)
    max_points: int = 512
    depth_fallback: bool = True
    layer_m: float = 0.012


class TopFace(NamedTuple):
    """What ``locate_top_face`` found (numpy, host side).

    Fields:
        found: bool; False with ``reason`` when no face could be located.
        reason: None, or ``"no_candidate"`` / ``"no_texture"`` (no face had ``min_points``
            matches) / ``"no_plane"`` (no usable plane or face).
        T_base_tool: (4, 4) float64 pick pose (m, base frame), tool z into the face; None
            when not found.
        p_base: (3,) float64 pick point (m, base frame) or None.
        normal_base: (3,) float64 unit face normal toward the camera, or None.
        index: int, the chosen candidate (-1 none).
        candidates: list of ``Candidate`` (left rectified image).
        n_matches: (n,) int per candidate.
        plane_rms_m: (n,) float64 per candidate (NaN where no plane was fitted).
        faces: the ``Face`` of every candidate (batched; ``ok`` False where unusable) or None.
        costs: (n,) float64 eq. 2 costs (inf where unusable).
        points_rect0: (N, 3) float64 all triangulated matches (left rectified frame, m).
        match_region: (N,) int candidate index of each match (-1 outside all).
    """

    found: bool
    reason: str | None
    T_base_tool: np.ndarray | None
    p_base: np.ndarray | None
    normal_base: np.ndarray | None
    index: int
    candidates: list
    n_matches: np.ndarray
    plane_rms_m: np.ndarray
    faces: Face | None
    costs: np.ndarray
    points_rect0: np.ndarray
    match_region: np.ndarray


def _pad(n: int) -> int:
    """Points are padded to a few sizes (weight 0) so the plane fit compiles once per size."""
    size = 32
    while size < n:
        size *= 2
    return size


@jax.jit
def _triangulate(q_left, q_right, f, baseline, c_left, c_right):
    one = lambda a, b: triangulate_rectified(a, b, f, baseline, c_left, c_right)  # noqa: E731
    return jax.vmap(one)(q_left, q_right)


_fit = jax.jit(fit_plane_robust, static_argnames=("n_hypotheses", "loss", "irls_iterations"))
_faces = jax.jit(jax.vmap(face_from_corners, in_axes=(0, 0, None, None)))


def rect0_to_base(rectified: RectifiedPair, T_base_cam0) -> np.ndarray:
    """``T_base_rect0`` (4, 4) float64: the left rectified camera's frame -> base (m)."""
    T = np.asarray(T_base_cam0, np.float64)
    if T.shape != (4, 4):
        raise InputError(f"T_base_cam0 must be a 4x4 transform, got shape {T.shape}")
    T_rect0_cam0 = np.eye(4)
    T_rect0_cam0[:3, :3] = np.asarray(rectified.R_rect0_cam0)
    return T @ invert_T(T_rect0_cam0)


def _depth_candidates(left, right, fb: float, opt: LocateOptions) -> list[Candidate]:
    """``find_candidates_depth`` on the dense SGBM disparities of the pair, kept where the
    left image is on the objects' side of Otsu's level (``candidates.polarity``: the bin,
    its rim and the table drop out, so the top layer is the objects')."""
    _, obj = cv2.threshold(left, 0, 1, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    obj = obj.astype(bool) if opt.candidates.polarity == "bright" else ~obj.astype(bool)
    m = _match(left, right, obj, fb, dataclasses.replace(opt, method="sgbm"))
    if len(m.disparity) == 0:
        return []
    disp = np.full(left.shape, np.nan)
    ij = np.rint(m.q_left).astype(int)
    disp[ij[:, 1], ij[:, 0]] = m.disparity
    d_top = float(np.percentile(m.disparity, 99.5))
    layer_px = d_top * d_top * opt.layer_m / fb  # the height step at the top's distance
    return find_candidates_depth(disp, layer_px=layer_px, options=opt.candidates)


def _match(left, right, mask, fb: float, opt: LocateOptions):
    if opt.method == "sift":
        return match_sift(
            left,
            right,
            mask_left=mask,
            max_per_region=opt.max_per_region,
            ratio=opt.ratio,
            scale_rule=opt.scale_rule,
            band_px=opt.band_px,
        )
    if opt.method != "sgbm":
        raise InputError(f"method must be 'sift' or 'sgbm', got {opt.method!r}")
    near, far = opt.depth_range_m
    if not 0 < near < far:
        raise InputError(f"depth_range_m must be (near, far) with 0 < near < far, got {near, far}")
    lo = int(np.floor(fb / far))
    num = int(np.ceil(fb / near)) - lo + 1
    return match_sgbm(left, right, mask=mask, min_disparity=lo, num_disparities=num)


def _subsample(idx: np.ndarray, n: int) -> np.ndarray:
    return idx if len(idx) <= n else idx[np.linspace(0, len(idx) - 1, n).astype(int)]


def _none(reason, cands, n_matches, rms, pts, region) -> TopFace:
    n = len(cands)
    return TopFace(False, reason, None, None, None, -1, cands, n_matches, rms, None,
                   np.full(n, np.inf), pts, region)  # fmt: skip


def locate_top_face(
    left_rect: np.ndarray,
    right_rect: np.ndarray,
    rectified: RectifiedPair,
    T_base_cam0: np.ndarray,
    *,
    options: LocateOptions | None = None,
) -> TopFace:
    """Locate the face to pick in one rectified stereo pair (module docstring's steps).

    SYNOPSIS
        pair = binjax.stereo.rectify(cam0, cam1)
        top = locate_top_face(left_rect, right_rect, pair, T_base_cam0)
        if top.found: send(top.T_base_tool)    # after the workspace check

    Args:
        left_rect, right_rect: (H, W) uint8 gray rectified images (``cv2.remap`` with
            ``binjax.stereo.rectification_maps``), same size.
        rectified: the pair's ``RectifiedPair`` (horizontal rigs).
        T_base_cam0: (4, 4) original camera 0 -> base (m) at capture.
        options: ``LocateOptions``.

    Returns:
        ``TopFace``; ``found`` False with a reason (never NaN) when nothing can be picked.
    """
    opt = LocateOptions() if options is None else options
    left = np.asarray(left_rect)
    right = np.asarray(right_rect)
    if left.ndim != 2 or left.dtype != np.uint8 or left.shape != right.shape:
        raise InputError(
            f"locate_top_face: expected two uint8 (H, W) gray images of one size, got"
            f" {left.dtype} {left.shape} and {right.dtype} {right.shape}"
        )
    if bool(rectified.vertical):
        raise InputError("locate_top_face takes a horizontal rig (rectified rows); got vertical")
    if opt.min_points < 3:
        raise InputError(f"min_points must be >= 3 (a plane needs 3 points), got {opt.min_points}")
    T_base_rect0 = rect0_to_base(rectified, T_base_cam0)

    P0, P1 = np.asarray(rectified.P0), np.asarray(rectified.P1)
    f, b = P0[0, 0], abs(float(rectified.baseline_m))
    cands: list[Candidate] = find_candidates(left, options=opt.candidates)
    if not cands and opt.depth_fallback:
        cands = _depth_candidates(left, right, f * b, opt)
    n = len(cands)
    empty = np.zeros((0, 3)), np.zeros(0, int)
    if n == 0:
        return _none("no_candidate", cands, np.zeros(0, int), np.zeros(0), *empty)
    labels = np.zeros(left.shape, np.int32)
    for k in range(n - 1, -1, -1):  # largest first: smaller ones on top where they overlap
        labels[cands[k].mask] = k + 1
    m = _match(left, right, labels > 0, f * b, opt)
    if len(m.disparity) == 0:
        return _none("no_texture", cands, np.zeros(n, int), np.full(n, np.nan), *empty)
    tri = _triangulate(jnp.asarray(m.q_left), jnp.asarray(m.q_right), f, b,
                       jnp.asarray(P0[:2, 2]), jnp.asarray(P1[:2, 2]))  # fmt: skip
    pts = np.asarray(tri.p_rect0)
    ok_pts = np.asarray(tri.ok)
    ij = np.clip(np.rint(m.q_left).astype(int), 0, [left.shape[1] - 1, left.shape[0] - 1])
    region = labels[ij[:, 1], ij[:, 0]] - 1
    region = np.where(ok_pts, region, -1)

    n_matches = np.array([(region == k).sum() for k in range(n)])
    rms = np.full(n, np.nan)
    planes = np.zeros((n, 4))
    planes[:, 2], planes[:, 3] = 1.0, -1.0  # placeholders; not ok below
    usable = np.zeros(n, bool)
    key = jax.random.key(opt.seed)
    for k in np.flatnonzero(n_matches >= opt.min_points):
        p = pts[_subsample(np.flatnonzero(region == k), opt.max_points)]
        size = _pad(len(p))
        w = np.r_[np.ones(len(p)), np.zeros(size - len(p))]
        p = np.r_[p, np.repeat(p[:1], size - len(p), axis=0)]
        fit = _fit(jax.random.fold_in(key, int(k)), jnp.asarray(p), weights=jnp.asarray(w),
                   threshold_m=opt.plane_threshold_m)  # fmt: skip
        if bool(fit.ok):
            planes[k] = np.r_[np.asarray(fit.normal), float(fit.offset)]
            rms[k] = float(fit.rms_m)
            usable[k] = True
    if not usable.any():
        return _none("no_texture" if n_matches.max() < opt.min_points else "no_plane", cands,
                     n_matches, rms, pts, region)  # fmt: skip
    # candidates padded to a few counts (unusable extras) so the face program compiles once
    n_pad = max(8, 1 << (n - 1).bit_length())
    corners = np.zeros((n_pad, 4, 2))
    corners[:n] = np.stack([c.corners_px for c in cands])
    corners[n:] = corners[0]
    planes_pad = np.vstack([planes, np.repeat(planes[:1], n_pad - n, axis=0)])
    usable_pad = np.r_[usable, np.zeros(n_pad - n, bool)]
    faces = _faces(jnp.asarray(corners), jnp.asarray(planes_pad), rectified.camera0,
                   jnp.asarray(T_base_rect0))  # fmt: skip
    faces = jax.tree_util.tree_map(lambda a: a[:n], faces)
    faces = eqx.tree_at(
        lambda fc: fc.ok, faces, jnp.asarray(faces.ok) & jnp.asarray(usable_pad[:n])
    )
    choice = select_pick(faces, jnp.asarray(opt.weights), distance=opt.distance)
    idx = int(choice.index)
    costs = np.asarray(choice.costs)
    if idx < 0:
        return _none("no_plane", cands, n_matches, rms, pts, region)
    return TopFace(
        found=True,
        reason=None,
        T_base_tool=np.asarray(faces.T_base_pick[idx]),
        p_base=np.asarray(faces.p_base[idx]),
        normal_base=np.asarray(faces.normal_base[idx]),
        index=idx,
        candidates=cands,
        n_matches=n_matches,
        plane_rms_m=rms,
        faces=faces,
        costs=costs,
        points_rect0=pts,
        match_region=region,
    )
