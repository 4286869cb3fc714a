"""Paper 003, step 3: stereo without matching (JAX, float64).

Faibish et al. avoid matching the two images of an object: "the centroid of the object in each
image is used ... the four degrees of information obtained from the two cameras is used to
calculate the world coordinates (X, Y, Z) via pseudo-inverse least squares solution".

With a 3x4 projection matrix ``P`` (``q ~ P [p; 1]``, rows ``P_0, P_1, P_2``) a pixel
``(x, y)`` gives two equations linear in the point ``p = (X, Y, Z)``:

    (x P_2[:3] - P_0[:3]) . p = P_0[3] - x P_2[3]
    (y P_2[:3] - P_1[:3]) . p = P_1[3] - y P_2[3]

Two cameras give the 4 x 3 system ``A p = b``; ``centroid_stereo`` returns ``pinv(A) b``, the
least-squares point. Unlike the homogeneous DLT (``binjax.stereo.triangulate_dlt``) it fixes
the point's fourth coordinate to 1 before solving; on exact data both give the point.

The centroid of an object's image is not exactly the image of its 3-D centroid (perspective
moves it by a fraction of a pixel for a flat sheet seen off-axis); it is the paper's
approximation. Pixels are pinhole pixels: undistort a centroid first (``binjax.camera``) when
the lens has distortion. Pixel (0, 0) is the centre of the top-left pixel; points in metres.
"""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ..camera import CameraModel
from ..errors import InputError
from ..lie import R_from_r, invert_rt, transform_point_rt
from ..stereo import triangulate_dlt, triangulate_midpoint

METHODS = ("midpoint", "dlt")


def projection_matrix(camera: CameraModel) -> Float[Array, "3 4"]:
    """``P_cam_ref = K [R_cam_ref | t_cam_ref]`` of a camera: reference-frame points to pixels.

    Args:
        camera: ``binjax.camera.CameraModel``; its ``rt_cam_ref`` maps the reference frame
            (world / robot base for the paper's fixed cameras) into the camera. Distortion
            is ignored (P is the pinhole part).

    Returns:
        (3, 4) float64; ``q ~ P [p_ref; 1]`` (px). jit / vmap.
    """
    fx, fy, cx, cy = (camera.intrinsics[i] for i in range(4))
    zero, one = jnp.zeros_like(fx), jnp.ones_like(fx)
    K = jnp.stack(
        [jnp.stack([fx, zero, cx]), jnp.stack([zero, fy, cy]), jnp.stack([zero, zero, one])]
    )
    R = R_from_r(camera.rt_cam_ref[:3])
    return K @ jnp.concatenate([R, camera.rt_cam_ref[3:, None]], axis=1)


def _rows(P, c):
    A = jnp.stack([c[0] * P[2, :3] - P[0, :3], c[1] * P[2, :3] - P[1, :3]])
    b = jnp.stack([P[0, 3] - c[0] * P[2, 3], P[1, 3] - c[1] * P[2, 3]])
    return A, b


def centroid_stereo(
    P_left: Float[ArrayLike, "3 4"],
    P_right: Float[ArrayLike, "3 4"],
    c_left: Float[ArrayLike, " 2"],
    c_right: Float[ArrayLike, " 2"],
) -> Float[Array, " 3"]:
    """(X, Y, Z) of an object from its two image centroids, by pseudo-inverse least squares.

    SYNOPSIS
        p_base = centroid_stereo(P0, P1, obj0.centroids[0], obj1.centroids[0])
        p = jax.vmap(centroid_stereo, in_axes=(None, None, 0, 0))(P0, P1, C0, C1)  # (n, 3)

    Paper 003, step 3: the four equations of the module docstring, ``p = pinv(A) b``.

    Args:
        P_left, P_right: (3, 4) projection matrices mapping reference-frame points to the
            left / right camera's pixels (``projection_matrix``), any scale.
        c_left, c_right: (2,) the object's centroid ``(x, y)`` in each image (px).

    Returns:
        (3,) float64 point in the reference frame of the P's (m, if the P's are in metres).
        jit / vmap.
    """
    PL = jnp.asarray(P_left, dtype=jnp.float64)
    PR = jnp.asarray(P_right, dtype=jnp.float64)
    AL, bL = _rows(PL, jnp.asarray(c_left, dtype=jnp.float64))
    AR, bR = _rows(PR, jnp.asarray(c_right, dtype=jnp.float64))
    A = jnp.concatenate([AL, AR])
    b = jnp.concatenate([bL, bR])
    return jnp.linalg.pinv(A) @ b


def triangulate_centroids(
    camera_left: CameraModel,
    camera_right: CameraModel,
    c_left: Float[ArrayLike, " 2"],
    c_right: Float[ArrayLike, " 2"],
    *,
    method: str = "midpoint",
) -> tuple[Float[Array, " 3"], Bool[Array, ""]]:
    """The same point through ``binjax.stereo``'s ray triangulation (the comparison path).

    Both cameras' ``rt_cam_ref`` map one reference frame into them; the rays of ``c_left``
    / ``c_right`` (distortion inverted by ``binjax.camera.unproject``) are triangulated by
    ``binjax.stereo.triangulate_midpoint`` or ``triangulate_dlt`` in the left camera's frame
    and mapped back: ``p_ref = T_ref_left p_left``.

    Args:
        camera_left, camera_right: ``binjax.camera.CameraModel``.
        c_left, c_right: (2,) pixels (px).
        method: ``"midpoint"`` or ``"dlt"`` (static).

    Returns:
        ``(p_ref, ok)``: (3,) float64 point in the reference frame (m) and () bool
        (``binjax.stereo``'s ``ok``: rays not parallel, point in front of both). jit / vmap.
    """
    if method not in METHODS:
        raise InputError(f"method must be one of {METHODS}, got {method!r}")
    fn = triangulate_midpoint if method == "midpoint" else triangulate_dlt
    r = fn(camera_left, camera_right, c_left, c_right)
    return transform_point_rt(invert_rt(camera_left.rt_cam_ref), r.p_cam0), r.ok
