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

from typing import NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..base import invert_T
from ..errors import InputError
from ..stereo import RectifiedPair, fit_plane_robust, refine_disparities, triangulate_rectified
from ..vision import (
    LocateOptions,
    candidates_and_matches,
    check_locate_input,
    match_regions,
    plane_input,
)
from ._cost import select_pick
from ._face import Face, face_from_corners


class TopFace(NamedTuple):
    """What ``locate_top_face`` found (numpy, host side).

    Fields:
        found: bool; False with ``reason`` when no face could be located.
        reason: None, or ``"no_candidate"`` / ``"no_texture"`` (no face had ``min_points``
            matches) / ``"no_plane"`` (no usable plane or face, or none as wide as
            ``LocateOptions.min_face_m``).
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
    left, right = check_locate_input(left_rect, right_rect, opt)
    if bool(rectified.vertical):
        raise InputError("locate_top_face takes a horizontal rig (rectified rows); got vertical")
    T_base_rect0 = rect0_to_base(rectified, T_base_cam0)

    P0, P1 = np.asarray(rectified.P0), np.asarray(rectified.P1)
    f, b = P0[0, 0], abs(float(rectified.baseline_m))
    cands, labels, m = candidates_and_matches(left, right, f * b, opt, refiner=refine_disparities)
    n = len(cands)
    empty = np.zeros((0, 3)), np.zeros(0, int)
    if n == 0:
        return _none("no_candidate", cands, np.zeros(0, int), np.zeros(0), *empty)
    if len(m.disparity) == 0:
        return _none("no_texture", cands, np.zeros(n, int), np.full(n, np.nan), *empty)
    tri = _triangulate(jnp.asarray(m.q_left), jnp.asarray(m.q_right), f, b,
                       jnp.asarray(P0[:2, 2]), jnp.asarray(P1[:2, 2]))  # fmt: skip
    pts = np.asarray(tri.p_rect0)
    region = match_regions(labels, m.q_left, np.asarray(tri.ok))

    n_matches = np.array([(region == k).sum() for k in range(n)])
    rms = np.full(n, np.nan)
    planes = np.zeros((n, 4))
    planes[:, 2], planes[:, 3] = 1.0, -1.0  # placeholders; not ok below
    usable = np.zeros(n, bool)
    for k in np.flatnonzero(n_matches >= opt.min_points):
        p, w, draws = plane_input(pts, region, int(k), opt)
        fit = _fit(None, jnp.asarray(p), weights=jnp.asarray(w), draws=jnp.asarray(draws),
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
    wide = jnp.asarray(faces.sides_m)[:, 1] >= opt.min_face_m  # the cup fits on it
    faces = eqx.tree_at(
        lambda fc: fc.ok, faces, jnp.asarray(faces.ok) & jnp.asarray(usable_pad[:n]) & wide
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
