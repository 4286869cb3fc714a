"""Supersampled stereo renders: s x s rays per pixel, averaged before the sensor.

Anti-aliases what the analytic filters of the prints do not reach: object edges, the wrap's
wrinkled glints, shadow edges. The sub-pixel rays are those of ``scale_camera(camera, s)``
(its pixel (s i + (s - 1) / 2) is pixel i's centre, so an s x s block averages exactly over
pixel i), the same lens and distortion. Frames and units as ``render_stereo``.
"""

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ._render import (
    Frame,
    _is_tracer,
    _rays_device,
    camera_poses,
    render_view,
    scale_camera,
    view_pose,
)
from ._scene import check_cameras, get_light
from ._shading import Sensor, sensor_image


def _render_ss(key, scene, light, rays, T_base_cams, *, s, color, noise, blur_px, dtype):
    keys = jax.random.split(key, len(rays))
    out = {"image": [], "depth": [], "mask": [], "face": []}
    sensor = Sensor(blur_sigma_px=blur_px)
    for c in range(len(rays)):
        o = render_view(keys[c], scene, light, rays[c], T_base_cams[c], color=color,
                        noise=False, dtype=dtype)  # fmt: skip
        rad = o["radiance"]
        Hs, Ws = rad.shape[:2]
        rad = rad.reshape(Hs // s, s, Ws // s, s, *rad.shape[2:]).mean(axis=(1, 3))
        out["image"].append(
            sensor_image(keys[c], rad, sensor, noise=noise and light.noise, full_scale=1.0)
        )
        for k in ("depth", "mask", "face"):  # the centre sub-pixel: the pixel centre's ray
            out[k].append(o[k][s // 2 :: s, s // 2 :: s])
    return {k: jnp.stack(v) for k, v in out.items()}


_render_ss_jit = jax.jit(_render_ss, static_argnames=("s", "color", "noise", "blur_px", "dtype"))


def render_supersampled(
    key,
    scene,
    rig,
    *,
    supersample: int = 3,
    T_base_mount=None,
    light="ring",
    noise: bool = True,
    depth: bool = True,
    blur_px: float = 0.0,
    color: bool | None = None,
    dtype=jnp.float32,
) -> Frame:
    """``render_stereo`` with ``supersample`` x ``supersample`` rays per pixel (anti-aliased).

    The radiance of the s x s sub-pixel rays is averaged, then the sensor of
    ``render_stereo`` applies (``Sensor()``: shot + read noise, ``blur_px``, 8-bit). Depth,
    mask and face are the centre sub-pixel's: the pixel centre's ray, as ``render_stereo``'s.
    ``supersample=1`` renders what ``render_stereo`` does (noise drawn the same way).

    Args:
        key: PRNG key of the sensor noise; same key, same images.
        scene: a Scene (base frame, m).
        rig: a ``Rig`` (``rig("dualarm")`` etc.).
        supersample: odd integer >= 1, sub-pixel rays per pixel side (static).
        T_base_mount: (4, 4) flange pose for eye-in-hand rigs (default ``view_pose``).
        light: a preset name (default ``"ring"``, 002's ring light) or a ``Light``.
        noise, depth, blur_px, color, dtype: as ``render_stereo``.

    Returns:
        Frame: images (cams, H, W) uint8 (or (cams, H, W, 3)), depth (cams, H, W) m, mask,
        face (int32), camera and mount poses (float64). Raises InputError for an even or
        non-positive ``supersample`` or a camera inside an object / below the floor.
    """
    s = supersample
    if isinstance(s, bool) or not isinstance(s, int | np.integer) or s < 1 or s % 2 == 0:
        raise InputError(f"supersample must be an odd integer >= 1; got {supersample!r}")
    if rig.mount == "base":
        T_base_mount = np.eye(4)
    elif T_base_mount is None:
        T_base_mount = view_pose(rig)
    T_base_mount = jnp.asarray(T_base_mount, jnp.float64)
    T_base_cams = camera_poses(rig, T_base_mount)
    if not _is_tracer((scene, T_base_cams)):
        check_cameras(scene, T_base_cams)
    rays = tuple(_rays_device(scale_camera(c, s), dtype) for c in rig.cameras)
    out = _render_ss_jit(
        key,
        scene,
        get_light(light),
        rays,
        T_base_cams,
        s=int(s),
        color=rig.color if color is None else bool(color),
        noise=bool(noise),
        blur_px=float(blur_px),
        dtype=jnp.dtype(dtype),
    )
    return Frame(
        images=out["image"],
        depth=out["depth"] if depth else None,
        mask=out["mask"],
        face=out["face"],
        T_base_cam=T_base_cams,
        T_base_mount=T_base_mount,
    )
