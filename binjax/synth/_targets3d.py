"""Calibration targets rendered through binjax's camera models (ray casting, pure JAX).

Every camera pixel is split into ``s x s`` sub-pixel rays (``pixel_rays``:
``binjax.camera.camera_rays``, distortion included). A view casts them onto the target's
surface patches (one plane for a flat target, three faces for the circle cube), maps each hit
to the printed page and samples the page's albedo bilinearly from a fine, area-anti-aliased
raster of the page (``binjax.targets.render_image``). The pixel value is the mean over its
sub-pixel rays, i.e. a box filter over the pixel: a symmetric filter, so edges and corners
are not shifted.
``shade`` turns albedo into an 8-bit image: the ``Light``'s even illumination with its
gradient, then the ``Sensor`` (``sensor_image``: blur, black level, shot + read noise,
quantisation). Frames and units: ``docs/conventions.md``.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, PRNGKeyArray, UInt8

from .. import _jax  # noqa: F401
from ..camera import CameraModel, camera_rays
from ..errors import InputError
from ..targets import CUBE_FACES, Target, load_target, render_image
from ._scene import Light
from ._shading import TARGET_SENSOR, Sensor, sensor_image

# Printed albedo of black ink and white paper, and of whatever lies behind the target.
BLACK_ALBEDO = 0.05
WHITE_ALBEDO = 0.90
BACKGROUND_ALBEDO = 0.30


class TargetSurface(eqx.Module):
    """A target's printed surface: plane patches in the target frame and the page's albedo.

    Fields (metres, target frame; float32 unless said):
        texture: (h, w) albedo of the printed page(s), 0..1; texel ``(i, j)`` is centred on
            page position ``((j + 0.5) texel_m, (i + 0.5) texel_m)``.
        texel_m: the texture's texel size (m, static).
        origin: (P, 3) each patch's corner; u, v: (P, 3) unit axes along the patch;
            normal: (P, 3) ``u x v``, pointing into the target (a visible patch faces away
            from the camera along it); extent: (P, 2) patch size along u and v (m);
            page_origin: (P, 2) page position (m) of each patch's corner.
        background: albedo of rays that miss every patch (static).
    """

    texture: Float[Array, "h w"]
    texel_m: float = eqx.field(static=True)
    origin: Float[Array, "P 3"]
    u: Float[Array, "P 3"]
    v: Float[Array, "P 3"]
    normal: Float[Array, "P 3"]
    extent: Float[Array, "P 2"]
    page_origin: Float[Array, "P 2"]
    background: float = eqx.field(static=True)


def _page_margin(t: Target) -> float:
    # A white quiet zone one square (or 1 cm) wide, as a printed board would have.
    if t.kind == "circle_cube":
        return 0.01
    return max(0.01, t.spacing_m)


def target_surface(target: Target | str, *, texel_m: float | None = None) -> TargetSurface:
    """The renderable surface of a calibration target (any ``binjax.targets.KINDS``).

    Args:
        target: a ``Target`` or a name / path for ``load_target``.
        texel_m: texture resolution (m); default ``spacing_m / 100`` clipped to 0.1-1 mm,
            several texels per camera pixel at calibration distances.

    Returns:
        A ``TargetSurface``: flat kinds are one patch in the plane z = 0 covering the page
        (pattern plus a white margin of one square / spacing, at least 1 cm); circle_cube is
        one black ``size_m`` square per face in ``faces`` (``CUBE_FACES`` layout), each with
        its white circles. Albedo: black 0.05, white 0.90, background 0.30.
    """
    t = load_target(target)
    if texel_m is None:
        texel_m = float(np.clip(t.spacing_m / 100, 1e-4, 1e-3))
    if not isinstance(texel_m, int | float) or not texel_m > 0:
        raise InputError(f"texel_m must be a positive number of metres, got {texel_m!r}")
    margin = _page_margin(t)
    img, q = render_image(t, dpi=0.0254 / texel_m, margin_m=margin)
    page_xy = (q + 0.5) * texel_m  # page metres of each object point
    tex = BLACK_ALBEDO + (WHITE_ALBEDO - BLACK_ALBEDO) * img.astype(np.float32) / 255.0
    h, w = img.shape
    if t.planar:
        off = page_xy[0] - t.points[0, :2]
        origins = np.array([[-off[0], -off[1], 0.0]])
        us, vs = np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]])
        extents = np.array([[w * texel_m, h * texel_m]])
        page0 = np.zeros((1, 2))
    else:
        L = t.size_m
        a0, b0 = t.face_offset_m()
        per_face = t.cols * t.rows
        origins, us, vs, page0 = [], [], [], []
        for k, face in enumerate(t.faces):
            o, u, v = (np.asarray(a, dtype=np.float64) for a in CUBE_FACES[face])
            origins.append(o * L)
            us.append(u)
            vs.append(v)
            page0.append(page_xy[k * per_face] - (a0, b0))
        origins, us, vs, page0 = map(np.array, (origins, us, vs, page0))
        extents = np.full((len(t.faces), 2), L)
    f32 = jnp.float32
    return TargetSurface(
        texture=jnp.asarray(tex, dtype=f32),
        texel_m=float(texel_m),
        origin=jnp.asarray(origins, dtype=f32),
        u=jnp.asarray(us, dtype=f32),
        v=jnp.asarray(vs, dtype=f32),
        normal=jnp.asarray(np.cross(us, vs), dtype=f32),
        extent=jnp.asarray(extents, dtype=f32),
        page_origin=jnp.asarray(page0, dtype=f32),
        background=BACKGROUND_ALBEDO,
    )


def outline_points(target: Target | str) -> np.ndarray:
    """(M, 3) float64 points (target frame, m) that a good view keeps inside the image.

    Flat kinds: the four corners of the printed pattern (chessboard: the outer squares'
    corners; circles: the circles' bounding box; charuco / apriltag: the board / tag edge).
    circle_cube: the seven corners of the cube a camera in its ``(-, -, -)`` octant sees.
    """
    t = load_target(target)
    if not t.planar:
        L = t.size_m
        c = [(x, y, z) for x in (0, L) for y in (0, L) for z in (0, L) if (x, y, z) != (L, L, L)]
        return np.array(c, dtype=np.float64)
    p = t.points[:, :2]
    lo, hi = p.min(axis=0), p.max(axis=0)
    if t.kind == "chessboard":
        lo, hi = lo - t.spacing_m, hi + t.spacing_m
    elif t.kind == "charuco":
        lo, hi = np.zeros(2), np.array([t.cols, t.rows]) * t.spacing_m
    elif t.kind == "apriltag":
        pass
    else:
        r = t.diameter_m / 2
        lo, hi = lo - r, hi + r
    return np.array([[lo[0], lo[1], 0], [hi[0], lo[1], 0], [hi[0], hi[1], 0], [lo[0], hi[1], 0]])


def pixel_rays(camera: CameraModel, *, supersample: int = 4) -> Float[Array, "H W S 3"]:
    """``binjax.camera.camera_rays(camera, supersample=s)`` grouped per pixel, float32.

    Args:
        camera: the camera (its pose is not used); supersample: ``s`` rays per pixel side.

    Returns:
        (H, W, s*s, 3) float32 unit directions (camera frame): pixel ``(x, y)``'s rays at
        ``[y, x]``, its ``s x s`` sub-pixel offsets ``(k + 0.5) / s - 0.5`` px row-major
        (y, then x). Raises InputError if ``supersample`` is not an integer >= 1.
    """
    W, H = camera.imagersize
    s = supersample
    v = camera_rays(camera, supersample=s)
    if s == 1:
        return v.astype(jnp.float32)[:, :, None, :]
    v = v.reshape(H, s, W, s, 3).astype(jnp.float32)
    return v.transpose(0, 2, 1, 3, 4).reshape(H, W, s * s, 3)


def _bilinear(tex: Float[Array, "h w"], x: Float[Array, "..."], y: Float[Array, "..."]):
    """Bilinear sample at texel coordinates (texel-centre convention), clamped at the edge."""
    h, w = tex.shape
    x0f, y0f = jnp.floor(x), jnp.floor(y)
    fx, fy = x - x0f, y - y0f
    x0 = jnp.clip(x0f.astype(jnp.int32), 0, w - 1)
    y0 = jnp.clip(y0f.astype(jnp.int32), 0, h - 1)
    x1, y1 = jnp.clip(x0 + 1, 0, w - 1), jnp.clip(y0 + 1, 0, h - 1)
    top = tex[y0, x0] * (1 - fx) + tex[y0, x1] * fx
    bot = tex[y1, x0] * (1 - fx) + tex[y1, x1] * fx
    return top * (1 - fy) + bot * fy


@jax.jit
def render_albedo(
    surface: TargetSurface, rays: Float[Array, "H W S 3"], T_cam_target: Float[Array, "4 4"]
) -> Float[Array, "H W"]:
    """The albedo each camera pixel sees of the target at pose ``T_cam_target`` (no light).

    Args:
        surface: ``target_surface(target)``.
        rays: ``pixel_rays(camera)`` (H, W, S, 3), camera frame.
        T_cam_target: (4, 4) maps target-frame points into this camera (m).

    Returns:
        (H, W) float32 mean albedo over each pixel's sub-pixel rays; rays that miss the
        target (or meet a patch from behind) see ``surface.background``. Jit-compiled;
        ``jax.vmap`` over ``T_cam_target`` renders several views at once (memory grows with
        H * W * S per view).
    """
    T = jnp.asarray(T_cam_target, dtype=jnp.float64)
    R = T[:3, :3]
    o = (-R.T @ T[:3, 3]).astype(jnp.float32)  # camera centre in the target frame
    Rt = R.T.astype(jnp.float32)
    d = rays @ Rt.T  # (H, W, S, 3) target-frame directions

    def patch(origin, u, v, n, ext, page0):
        den = d @ n
        s = jnp.dot(origin - o, n) / jnp.where(den > 1e-9, den, 1.0)
        x = o + s[..., None] * d - origin
        a, b = x @ u, x @ v
        ok = (den > 1e-9) & (s > 0) & (a >= 0) & (a <= ext[0]) & (b >= 0) & (b <= ext[1])
        val = _bilinear(
            surface.texture,
            (page0[0] + a) / surface.texel_m - 0.5,
            (page0[1] + b) / surface.texel_m - 0.5,
        )
        return jnp.where(ok, s, jnp.inf), val

    s_all, v_all = jax.vmap(patch)(
        surface.origin, surface.u, surface.v, surface.normal, surface.extent, surface.page_origin
    )
    nearest = jnp.argmin(s_all, axis=0)
    val = jnp.take_along_axis(v_all, nearest[None], axis=0)[0]
    hit = jnp.isfinite(jnp.min(s_all, axis=0))
    val = jnp.where(hit, val, jnp.float32(surface.background))
    return jnp.mean(val, axis=-1)


DEFAULT_LIGHT = Light()


def shade(
    key: PRNGKeyArray,
    albedo: Float[Array, "H W"],
    *,
    light: Light = DEFAULT_LIGHT,
    sensor: Sensor = TARGET_SENSOR,
) -> UInt8[Array, "H W"]:
    """Light an albedo image (``render_albedo``) and take it through the sensor.

    Args:
        key: PRNG key of the noise (the same key gives the same image).
        albedo: (H, W) 0..1.
        light: the ``Light``: its calibration-target fields (``flat_level_dn``,
            ``flat_gradient``, ``flat_gradient_angle_rad``), ``gain`` and ``noise``.
        sensor: the ``Sensor`` (default ``TARGET_SENSOR``).

    Returns:
        (H, W) uint8 image ``sensor_image(level (1 + g r) albedo)`` in DN, ``level =
        flat_level_dn * gain``: ``round(clip(dark + blur(...) + noise, 0, 255))`` with shot
        noise ``N(0, signal / e_per_dn)`` and read noise ``N(0, read_noise_dn^2)`` (DN).
    """
    H, W = albedo.shape
    y, x = jnp.meshgrid(jnp.arange(H), jnp.arange(W), indexing="ij")
    c, s = math.cos(light.flat_gradient_angle_rad), math.sin(light.flat_gradient_angle_rad)
    r = ((x - (W - 1) / 2) * c + (y - (H - 1) / 2) * s) / (W / 2)
    # r is weakly typed: the light is computed in albedo's dtype (float32), then the gain
    img = light.flat_level_dn * (1 + light.flat_gradient * r) * albedo * light.gain
    img = img.astype(jnp.float32)
    return sensor_image(key, img, sensor, noise=light.noise, full_scale=255.0)


def render_target_view(
    key: PRNGKeyArray,
    surface: TargetSurface,
    rays: Float[Array, "H W S 3"],
    T_cam_target: Float[Array, "4 4"],
    *,
    light: Light = DEFAULT_LIGHT,
    sensor: Sensor = TARGET_SENSOR,
) -> UInt8[Array, "H W"]:
    """One 8-bit image of the target: ``shade(key, render_albedo(surface, rays, T), ...)``.

    Args:
        key: PRNG key of the sensor noise; surface: ``target_surface``; rays:
            ``pixel_rays(camera)`` (H, W, S, 3); T_cam_target: (4, 4) (m); light: ``Light``;
            sensor: ``Sensor``.

    Returns:
        (H, W) uint8 image (pixel-centre convention).
    """
    albedo = render_albedo(surface, rays, T_cam_target)
    return shade(key, albedo, light=light, sensor=sensor)
