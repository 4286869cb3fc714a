"""Pixels to base-frame points and pick poses, in JAX (one item; batch with ``jax.vmap``)."""

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ..camera import CameraModel, unproject
from ..errors import InputError


def _check_T(T, name: str):
    T = jnp.asarray(T, jnp.float64)
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a 4x4 transform, got shape {T.shape}")
    return T


def point_from_pixel_depth(
    q_px: Float[ArrayLike, "*b 2"],
    z_m: Float[ArrayLike, "*b"],
    camera: CameraModel,
    T_base_cam: Float[ArrayLike, "..."],  # (4, 4); another shape raises InputError
) -> Float[Array, "*b 3"]:
    """The base-frame point seen at pixel ``q_px`` at depth ``z_m``.

    The pixel is unprojected through the calibrated camera (``binjax.camera.unproject``,
    distortion inverted), scaled to depth ``z_m`` along the camera's optical axis
    (``p_cam = v * z / v_z``), then mapped by the rig / hand-eye transform:
    ``p_base = R_base_cam p_cam + t_base_cam``.

    Args:
        q_px: (..., 2) pixel ``(x, y)`` in the camera's full-size image, pixel-centre
            convention (``docs/conventions.md``).
        z_m: (...) depth in metres along the camera's z axis.
        camera: the camera that took the image (its own frame; ``rt_cam_ref`` is not used).
        T_base_cam: (4, 4) transform mapping that camera's frame into the base frame
            (eye-in-hand: ``T_base_flange @ T_flange_cam0``; eye-to-hand: ``T_base_cam0``).

    Returns:
        (..., 3) float64 ``p_base`` in metres. jit / vmap (over q and z).
    """
    T = _check_T(T_base_cam, "T_base_cam")
    v, _ = unproject(jnp.asarray(q_px, jnp.float64), camera.intrinsics, lensmodel=camera.lensmodel)
    p_cam = v * (jnp.asarray(z_m, jnp.float64) / v[..., 2])[..., None]
    return p_cam @ T[:3, :3].T + T[:3, 3]


def point_from_pixel_plane(
    q_px: Float[ArrayLike, " 2"],
    plane_cam: Float[ArrayLike, " 4"],
    camera: CameraModel,
    T_base_cam: Float[ArrayLike, "..."],  # (4, 4); another shape raises InputError
) -> tuple[Float[Array, " 3"], Bool[Array, ""]]:
    """The base-frame point where pixel ``q_px``'s ray meets a plane given in the camera frame.

    Args:
        q_px: (2,) pixel, pixel-centre convention.
        plane_cam: (4,) ``(n, d)`` with ``n . p + d = 0`` for points ``p`` of the plane,
            camera frame (m); ``n`` need not be unit.
        camera: the camera of the pixel.
        T_base_cam: (4, 4) camera -> base.

    Returns:
        ``(p_base, ok)``: (3,) float64 point (m, base frame) and a bool, False when the ray is
        parallel to the plane (within 1e-12) or meets it behind the camera; ``p_base`` is then
        the ray point at unit depth, finite (never a silent NaN).
    """
    T = _check_T(T_base_cam, "T_base_cam")
    plane = jnp.asarray(plane_cam, jnp.float64)
    v, _ = unproject(jnp.asarray(q_px, jnp.float64), camera.intrinsics, lensmodel=camera.lensmodel)
    den = plane[:3] @ v
    safe = jnp.abs(den) > 1e-12
    s = jnp.where(safe, -plane[3] / jnp.where(safe, den, 1.0), 1.0 / v[2])
    ok = safe & (s > 0)
    p_cam = v * jnp.where(ok, s, 1.0 / v[2])
    return p_cam @ T[:3, :3].T + T[:3, 3], ok


def pick_pose(
    p_base: Float[ArrayLike, " 3"],
    yaw_rad: Float[ArrayLike, ""],
    *,
    normal_base: Float[ArrayLike, " 3"] | None = None,
) -> Float[Array, "4 4"]:
    """The pick pose ``T_base_tool`` (4, 4): tool z against the surface normal, x at ``yaw``.

    The same rule as ``binjax.base.tool_pose`` (its numpy twin, used by the runtime): tool z
    is ``-normal`` (default normal base +z: the tool points straight down), tool x is the
    base direction ``(cos yaw, sin yaw, 0)`` projected onto the surface plane (base y at
    ``yaw`` where that direction lies along the normal), y = z x x. Origin ``p_base`` (m).
    jit / vmap / grad.
    """
    n = jnp.array([0.0, 0.0, 1.0]) if normal_base is None else jnp.asarray(normal_base, jnp.float64)
    z = -n / jnp.linalg.norm(n)
    c, s = jnp.cos(yaw_rad), jnp.sin(yaw_rad)
    x1 = jnp.stack([c, s, jnp.zeros_like(c)])
    x2 = jnp.stack([-s, c, jnp.zeros_like(c)])
    x1 = x1 - (x1 @ z) * z
    x2 = x2 - (x2 @ z) * z
    x = jnp.where(jnp.linalg.norm(x1) < 1e-9, x2, x1)
    x = x / jnp.linalg.norm(x)
    R = jnp.stack([x, jnp.cross(z, x), z], axis=1)
    top = jnp.concatenate([R, jnp.asarray(p_base, jnp.float64)[:, None]], axis=1)
    return jnp.concatenate([top, jnp.array([[0.0, 0.0, 0.0, 1.0]])], axis=0)
