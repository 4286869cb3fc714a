"""A detected rectangle's face in 3-D: corner rays meeting the fitted plane (paper 002, sec. 3).

Paper 002 back-projects the four corners of the detected rectangle as rays, meets them with
the plane ``a x + b y + c z + d = 0`` fitted to the region's stereo points (by SVD), takes
the mean of the four crossings as the pick point, the plane's normal as the picking
orientation, and the x-, y-, z-axes "of the coordinate system at a corner point" as the
object's orientation. ``face_from_corners`` does exactly that for one candidate (JAX, float64,
jit / vmap over candidates); degenerate input comes back as ``ok = False`` with finite values.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ..camera import CameraModel
from ..errors import InputError
from ._point import pick_pose, point_from_pixel_plane

_TINY = 1e-12


class Face(eqx.Module):
    """One candidate's top face in 3-D (``face_from_corners``). Shapes for one candidate;
    ``jax.vmap`` adds a leading candidate axis to every field. float64, metres.

    Fields:
        corners_cam: (4, 3) the corner rays' crossings with the plane, camera frame, in the
            order of the corner pixels given.
        corners_base: (4, 3) the same points in the base frame.
        p_cam: (3,) the pick point (mean of the four crossings), camera frame.
        p_base: (3,) the pick point, base frame.
        normal_base: (3,) unit face normal, base frame, pointing from the face towards the
            camera (the outward normal of the face the camera sees).
        sides_m: (2,) the face's side lengths ``(long, short)``: each the mean of two
            opposite edges of the 3-D quadrilateral.
        T_base_corner: (4, 4) the face frame at corner 0: x along the longer edge leaving
            corner 0 (towards corner 1 or corner 3), z = ``-normal_base`` (into the face),
            y = z x x.
        T_base_pick: (4, 4) the pick pose (``pick_pose``): the same axes at ``p_base``.
        ok: () bool; False when an input is not finite, the plane has no normal or passes
            through the camera centre, a corner ray is parallel to the plane or meets it
            behind the camera, or the quadrilateral has a zero-length side. The other fields
            are then finite but meaningless.
    """

    corners_cam: Float[Array, "4 3"]
    corners_base: Float[Array, "4 3"]
    p_cam: Float[Array, " 3"]
    p_base: Float[Array, " 3"]
    normal_base: Float[Array, " 3"]
    sides_m: Float[Array, " 2"]
    T_base_corner: Float[Array, "4 4"]
    T_base_pick: Float[Array, "4 4"]
    ok: Bool[Array, ""]


def _finite(x) -> Bool[Array, ""]:
    return jnp.all(jnp.isfinite(x))


def face_from_corners(
    # shapes (4, 2), (4,), (4, 4): checked here, another shape raises InputError
    corners_px: Float[ArrayLike, "..."],
    plane_cam: Float[ArrayLike, "..."],
    camera: CameraModel,
    T_base_cam: Float[ArrayLike, "..."],
) -> Face:
    """The 3-D face of one rectangle: corner rays meet the plane; pick point, axes, sides.

    SYNOPSIS
        face = face_from_corners(cand.corners_px, plane_cam, camera, T_base_cam0)
        faces = jax.vmap(face_from_corners, in_axes=(0, 0, None, None))(corners, planes, ...)

    Each corner pixel is unprojected through the calibrated camera and its ray met with the
    plane (``point_from_pixel_plane``); the pick point is the mean of the four crossings
    (paper 002, sec. 3). The face frame sits at corner 0: z against the plane normal (the
    normal oriented towards the camera), x along the longer of the two edges leaving corner
    0, exactly in the face plane; ``T_base_pick`` is ``pick_pose(p_base, yaw, normal_base)``
    with the yaw whose projection onto the face is that edge, so it equals the numpy twin
    ``binjax.base.tool_pose`` (for a face within 1e-9 of vertical, x is ``pick_pose``'s
    projection of the edge's horizontal direction instead).

    Args:
        corners_px: (4, 2) the rectangle's corner pixels in cyclic order (as
            ``find_candidates`` gives them), pixel-centre convention (``docs/conventions.md``).
        plane_cam: (4,) ``(n, d)``, ``n . p + d = 0`` for points ``p`` of the face, camera
            frame (m); ``n`` need not be unit, either sign.
        camera: the camera of the pixels (its own frame; ``rt_cam_ref`` is not used).
        T_base_cam: (4, 4) that camera's frame -> base (``T_base_cam0``, or
            ``T_base_flange @ T_flange_cam0`` eye-in-hand).

    Returns:
        ``Face`` (float64, m; see its fields), ``ok`` False with finite values on degenerate
        or non-finite input. jit / vmap. Raises InputError only on wrong shapes.
    """
    q = jnp.asarray(corners_px, jnp.float64)
    plane = jnp.asarray(plane_cam, jnp.float64)
    T = jnp.asarray(T_base_cam, jnp.float64)
    if q.shape != (4, 2):
        raise InputError(f"corners_px must be (4, 2) pixels, got shape {q.shape}")
    if plane.shape != (4,):
        raise InputError(f"plane_cam must be (4,) (n, d), got shape {plane.shape}")
    if T.shape != (4, 4):
        raise InputError(f"T_base_cam must be a 4x4 transform, got shape {T.shape}")

    # non-finite or degenerate inputs are swapped for harmless ones (ok is False then)
    intr = camera.intrinsics
    fin_cam = _finite(intr)
    c = jnp.where(fin_cam, intr[2:4], 0.0)
    unit_square = jnp.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
    fin_q = _finite(q)
    q = jnp.where(fin_q, q, c + unit_square)
    n_norm = jnp.linalg.norm(jnp.where(_finite(plane), plane[:3], 0.0))
    d_over_n = jnp.where(_finite(plane), plane[3], 0.0) / jnp.where(n_norm > _TINY, n_norm, 1.0)
    fin_plane = _finite(plane) & (n_norm > _TINY) & (jnp.abs(d_over_n) > _TINY)
    plane = jnp.where(fin_plane, plane, jnp.array([0.0, 0.0, 1.0, -1.0]))
    fin_T = _finite(T)
    T = jnp.where(fin_T, T, jnp.eye(4))
    safe_intr = jnp.where(fin_cam, intr, jnp.ones_like(intr).at[2:4].set(0.0).at[4:].set(0.0))
    cam = eqx.tree_at(lambda m: m.intrinsics, camera, safe_intr)

    meet = jax.vmap(point_from_pixel_plane, in_axes=(0, None, None, None))
    corners_cam, rays_ok = meet(q, plane, cam, jnp.eye(4))  # camera frame
    rays_ok = jnp.all(rays_ok)
    R, t = T[:3, :3], T[:3, 3]
    corners_base = corners_cam @ R.T + t

    # the normal towards the camera: the camera centre (origin) has n . 0 + d = d
    n_cam = plane[:3] / jnp.linalg.norm(plane[:3])
    n_cam = jnp.where(plane[3] >= 0.0, n_cam, -n_cam)
    n_base = R @ n_cam

    edges = jnp.roll(corners_base, -1, axis=0) - corners_base  # e_i = c_{i+1} - c_i
    lengths = jnp.linalg.norm(edges, axis=1)
    a = 0.5 * (lengths[0] + lengths[2])  # edges 0-1 and 2-3
    b = 0.5 * (lengths[1] + lengths[3])  # edges 1-2 and 3-0
    sides = jnp.stack([jnp.maximum(a, b), jnp.minimum(a, b)])
    e = jnp.where(a >= b, edges[0], -edges[3])  # from corner 0 along its longer edge
    z = -n_base
    e = e - (e @ z) * z
    # the horizontal direction whose projection onto the face is e (tool_pose's yaw rule)
    vertical = jnp.abs(z[2]) < 1e-9
    h = e - jnp.where(vertical, 0.0, e[2] / jnp.where(vertical, 1.0, z[2])) * z
    yaw = jnp.arctan2(h[1], h[0])

    p_base = jnp.mean(corners_base, axis=0)
    T_pick = pick_pose(p_base, yaw, normal_base=n_base)
    T_corner = T_pick.at[:3, 3].set(corners_base[0])

    ok = fin_cam & fin_q & fin_plane & fin_T & rays_ok
    ok = ok & (jnp.min(lengths) > _TINY) & _finite(T_pick)
    return Face(
        corners_cam=corners_cam,
        corners_base=corners_base,
        p_cam=jnp.mean(corners_cam, axis=0),
        p_base=p_base,
        normal_base=n_base,
        sides_m=sides,
        T_base_corner=T_corner,
        T_base_pick=T_pick,
        ok=ok,
    )
