"""Per-pixel observation rays of a camera model (the ray grid every binjax renderer casts)."""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..errors import InputError
from ._model import CameraModel
from ._project import unproject

_unproject = jax.jit(unproject, static_argnames=("lensmodel", "iterations"))


def camera_rays(
    camera: CameraModel,
    *,
    supersample: object = 1,  # an int >= 1; anything else raises InputError (checked below)
) -> Float[Array, "Hs Ws 3"]:
    """Unit observation rays of a camera's pixels (``s x s`` per pixel), in the camera frame.

    SYNOPSIS
        v = camera_rays(cam)                 # (H, W, 3): v[y, x] is pixel (x, y)'s ray
        v = camera_rays(cam, supersample=4)  # (4 H, 4 W, 3): 16 sub-pixel rays per pixel

    Pixel-centre convention (``docs/conventions.md``): ray ``[i, j]`` passes through the
    pixel position ``q = ((j + 0.5) / s - 0.5, (i + 0.5) / s - 0.5)`` (px), so pixel
    ``(x, y)`` owns rays ``[s y : s y + s, s x : s x + s]`` at offsets ``(k + 0.5) / s - 0.5``
    px about its centre (a box filter over the pixel when averaged); with ``s = 1`` ray
    ``[y, x]`` is that of pixel ``(x, y)``'s centre. Distortion is included: the rays are
    ``binjax.camera.unproject``'s.

    Args:
        camera: the camera (lens model, intrinsics, ``imagersize`` (W, H)); its pose
            (``rt_cam_ref``) is not used.
        supersample: ``s``, sub-pixel rays per pixel side (integer >= 1).

    Returns:
        (H s, W s, 3) float64 unit directions in the camera frame (x right, y down, z
        forward; unitless). ``s = 1``: ``unproject`` of every pixel centre, exact. ``s > 1``:
        ``unproject`` of the (H + 1, W + 1) pixel-corner lattice, then x/z, y/z (fisheye: the
        directions) interpolated bilinearly inside each pixel; the lens map is smooth, so the
        rays reproject to their sub-pixel positions within 3e-3 px even for strong
        distortion (``tests/test_camera.py``). Not jit-compiled (host-side, per camera).

    Raises:
        InputError: ``supersample`` not an integer >= 1.
    """
    if not isinstance(supersample, int) or isinstance(supersample, bool) or supersample < 1:
        raise InputError(f"supersample must be an integer >= 1, got {supersample!r}")
    W, H = camera.imagersize
    intr, lm = camera.intrinsics, camera.lensmodel
    s = supersample
    if s == 1:
        q = np.stack(np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float)), -1)
        v, _ = _unproject(jnp.asarray(q), intr, lensmodel=lm)
        return v
    ys, xs = np.arange(H + 1) - 0.5, np.arange(W + 1) - 0.5
    gy, gx = np.meshgrid(ys, xs, indexing="ij")
    # intrinsics folded into the program as constants (not traced as for s = 1): XLA rounds
    # the two programs differently in the last bit, and each keeps the images of the
    # renderer that uses it byte for byte (bins: s = 1; calibration targets: s > 1)
    v, _ = jax.jit(lambda q: unproject(q, intr, lensmodel=lm))(jnp.stack([gx, gy], -1))
    f = (np.arange(s) + 0.5) / s  # sub-pixel offsets from the pixel's top-left corner
    fx = jnp.asarray(f)[None, None, None, :, None]  # (1, 1, 1, s, 1): along x
    fy = jnp.asarray(f)[None, :, None, None, None]  # (1, s, 1, 1, 1): along y
    # corner values of each pixel, (H, 1, W, 1, c): broadcast to (H, s, W, s, c)
    m = v if lm == "fisheye" else v[..., :2] / v[..., 2:3]  # beyond 90 deg x/z is unusable
    m00, m01 = m[:-1, None, :-1, None], m[:-1, None, 1:, None]
    m10, m11 = m[1:, None, :-1, None], m[1:, None, 1:, None]
    d = (m00 * (1 - fx) + m01 * fx) * (1 - fy) + (m10 * (1 - fx) + m11 * fx) * fy
    if lm != "fisheye":
        d = jnp.concatenate([d, jnp.ones_like(d[..., :1])], axis=-1)
    d = d / jnp.linalg.norm(d, axis=-1, keepdims=True)
    return d.reshape(H * s, W * s, 3)
