"""A pure-JAX ray caster for bins of boxes, through binjax's own camera models.

Every pixel's ray is the camera model's own ``unproject`` of the pixel centre
(``binjax.camera.camera_rays``: distortion included, float64, cached per camera), so a
rendered image and a calibration of it agree. The scene is moved into the camera frame once;
each pixel is then tested against the bin (an analytic open-top box: inner floor and walls,
rim, table) and against every box with the slab method, unrolled over the (few) boxes so that
XLA fuses the whole per-pixel program into one loop. Shadow rays from each hit point to the
light are tested against the boxes and, analytically, the bin walls.

Shading (see ``Light``): ``gain * (albedo * texture * (power * max(n.l, 0) / r^2 * lit *
uneven + ambient) + specular * power / r^2 * max(n.h, 0)^shininess * lit)``, ``r`` the
distance to the point light (m), ``lit`` 0 in shadow. A ring light (``Light.ring_samples > 0``,
paper 002) sums that over its sources, each shadowed on its own, with the diffuser-widened
lobe and the polariser's factor on it (``_lights.ring_shading``); the plastic wrap (texture
``film``) tilts the normal of the specular term only (``film_normal_offset``). Then the sensor
(``Sensor``, ``sensor_image``: the one sensor model of ``binjax.synth``): blur, shot and read
noise, 8-bit rounding.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..camera import CameraModel
from ..camera import camera_rays as _camera_rays
from ..lie import T_from_rt
from ._lights import footprint, ring_shading
from ._scene import (
    FACE_FLOOR,
    FACE_NONE,
    FACE_RIM,
    FACE_TABLE,
    FILM,
    MAGAZINE,
    NEWSPRINT,
    PLAIN,
    PRINT,
    Light,
    Scene,
    check_cameras,
    get_light,
)
from ._shading import Sensor, film_normal_offset, sensor_image, texture_factor


class Frame(NamedTuple):
    """One rendered stereo (or mono) frame with its ground truth.

    Fields:
        images: (cams, H, W) uint8 monochrome or (cams, H, W, 3) uint8 RGB.
        depth: (cams, H, W) z along each camera's optical axis (m), inf where no surface is
            hit; None when rendered with ``depth=False``. float32 (or the render dtype).
        mask: (cams, H, W) int32 instance mask: k + 1 for object slot k, 0 bin / belt / table.
        face: (cams, H, W) int32 face codes (0..5 box faces +x -x +y -y +z -z of the object
            frame, 6 floor, 7..10 walls, 11 rim, 12 table, 13 nothing).
        T_base_cam: (cams, 4, 4) float64 camera poses in the base frame (m).
        T_base_mount: (4, 4) float64 flange pose (eye-in-hand rigs) or identity (fixed rigs).
    """

    images: jax.Array
    depth: jax.Array | None
    mask: jax.Array
    face: jax.Array
    T_base_cam: jax.Array
    T_base_mount: jax.Array


_RAYS: dict = {}


def camera_rays(camera: CameraModel, *, dtype=jnp.float32) -> np.ndarray:
    """The renderer's rays: ``binjax.camera.camera_rays(camera)`` (H, W, 3; pixel ``(x, y)``
    at ``[y, x]``, unit, camera frame) cast to ``dtype``, cached per camera model and dtype
    (numpy array)."""
    dt = np.dtype(dtype)
    k = (camera.lensmodel, np.asarray(camera.intrinsics).tobytes(), camera.imagersize, dt.name)
    if k not in _RAYS:
        _RAYS[k] = np.asarray(_camera_rays(camera), dtype=dt)
    return _RAYS[k]


_RAYS_DEVICE: dict = {}


def _rays_device(camera: CameraModel, dtype) -> jax.Array:
    """``camera_rays`` as a cached device array (no host-to-device copy per render)."""
    dt = np.dtype(dtype)
    k = (camera.lensmodel, np.asarray(camera.intrinsics).tobytes(), camera.imagersize, dt.name)
    if k not in _RAYS_DEVICE:
        _RAYS_DEVICE[k] = jnp.asarray(camera_rays(camera, dtype=dtype))
    return _RAYS_DEVICE[k]


def scale_camera(camera: CameraModel, scale: float) -> CameraModel:
    """The same lens with the image resized by ``scale`` (pixel-centre convention kept):
    ``f' = s f``, ``c' = s (c + 0.5) - 0.5``, size rounded; distortion and pose unchanged."""
    i = np.asarray(camera.intrinsics).copy()
    W, H = camera.imagersize
    W2, H2 = int(round(W * scale)), int(round(H * scale))
    sx, sy = W2 / W, H2 / H
    i[0], i[1] = i[0] * sx, i[1] * sy
    i[2], i[3] = sx * (i[2] + 0.5) - 0.5, sy * (i[3] + 0.5) - 0.5
    return CameraModel(camera.lensmodel, i, (W2, H2), camera.rt_cam_ref)


def scale_rig(rig, scale: float):
    """``rig`` with every camera resized by ``scale`` (see ``scale_camera``); small test images."""
    import dataclasses

    return dataclasses.replace(rig, cameras=tuple(scale_camera(c, scale) for c in rig.cameras))


def _inv_T(T):
    R, t = T[..., :3, :3], T[..., :3, 3]
    Rt = jnp.swapaxes(R, -1, -2)
    out = jnp.zeros_like(T).at[..., :3, :3].set(Rt)
    out = out.at[..., :3, 3].set(-jnp.einsum("...ij,...j->...i", Rt, t))
    return out.at[..., 3, 3].set(1.0)


def camera_poses(rig, T_base_mount) -> jax.Array:
    """(cams, 4, 4) float64 ``T_base_camk = T_base_mount @ T_mount_cam0 @ inv(T_camk_cam0)``."""
    T0 = jnp.asarray(T_base_mount, dtype=jnp.float64) @ jnp.asarray(rig.T_mount_cam0)
    return jnp.stack([T0 @ _inv_T(T_from_rt(c.rt_cam_ref)) for c in rig.cameras])


def view_pose(rig, *, bin=None, height_m: float = 0.45) -> np.ndarray:
    """The mount pose used to look into the bin, (4, 4) float64 (m).

    Eye-in-hand rigs (``rig.mount == "flange"``): ``T_base_flange`` putting camera 0
    ``height_m`` above the bin floor looking straight down (optical axis along -z of the
    bin), image x along the bin's length, the midpoint of cameras 0 and 1 over the bin
    centre. Fixed rigs (``"base"``): the identity (their ``T_mount_cam0`` is ``T_base_cam0``).
    """
    from ._scene import bin_000

    if rig.mount == "base":
        return np.eye(4)
    bin = bin_000() if bin is None else bin
    T_bin = bin.T
    R_bin_cam = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    mid = np.zeros(3)
    if len(rig.cameras) > 1:
        T10 = np.asarray(T_from_rt(rig.cameras[1].rt_cam_ref))
        mid = 0.5 * (-T10[:3, :3].T @ T10[:3, 3])
    p = np.array([0.0, 0.0, height_m]) - R_bin_cam @ np.array([mid[0], mid[1], 0.0])
    T_bin_cam0 = np.eye(4)
    T_bin_cam0[:3, :3], T_bin_cam0[:3, 3] = R_bin_cam, p
    T_base_cam0 = T_bin @ T_bin_cam0
    return T_base_cam0 @ np.linalg.inv(np.asarray(rig.T_mount_cam0))


def _safe(d):
    """``d`` with |d| < tiny replaced by +tiny (so 1 / d and the sign of d agree)."""
    tiny = jnp.asarray(1e-30 if d.dtype == jnp.float64 else 1e-20, d.dtype)
    return jnp.where(jnp.abs(d) < tiny, tiny, d)


def _safe_inv(d):
    return 1.0 / _safe(d)


def _slab(o, d, h):
    """Ray o + t d against the box |x_i| <= h_i: (t_near, t_far, entry axis, d along it)."""
    tmin, tmax = [], []
    for i in range(3):
        inv = _safe_inv(d[i])
        a, b = (-h[i] - o[i]) * inv, (h[i] - o[i]) * inv
        tmin.append(jnp.minimum(a, b))
        tmax.append(jnp.maximum(a, b))
    tn = jnp.maximum(jnp.maximum(tmin[0], tmin[1]), tmin[2])
    tf = jnp.minimum(jnp.minimum(tmax[0], tmax[1]), tmax[2])
    return tn, tf, tmin


def _rotT(R, v):
    """R^T v for a 3x3 R (scalars) and v a tuple of 3 arrays."""
    return tuple(R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2] for i in range(3))


def render_view(
    key,
    scene: Scene,
    light: Light,
    rays_cam,
    T_base_cam,
    *,
    color: bool = False,
    noise: bool = True,
    blur_px: float = 0.0,
    full_well_e: float = 6000.0,
    read_noise_e: float = 8.0,
    dtype=jnp.float32,
) -> dict:
    """Render one camera: the renderer's core (pure, jit / vmap over scenes, keys or poses).

    Args:
        key: PRNG key of the sensor noise (the image is a deterministic function of it).
        scene: one Scene (base frame, m).
        light: one Light (its point light or ring light, bin frame, m; ``light.noise``
            False: no noise).
        rays_cam: (..., 3) unit rays in the camera frame (``binjax.camera.camera_rays``; any
            batch shape, e.g. (H, W) for an image or (N,) for chosen pixels).
        T_base_cam: (4, 4) float64 camera pose in the base frame (m).
        color: RGB (3 channels) instead of monochrome (luminance of the albedo).
        noise: shot and read noise (off, or ``light.noise`` off: the rounded radiance).
        blur_px: Gaussian blur sigma (px) before the noise; needs (H, W) rays (static).
        full_well_e, read_noise_e: sensor electrons at full scale, read noise (e-). The
            sensor is ``Sensor(full_well_e, read_noise_e, blur_sigma_px=blur_px)``.
        dtype: float32 (default, fast) or float64 for the geometry (depth exact to ~1e-12 m).

    Returns:
        dict with ``image`` (..., uint8, [..., 3] if colour), ``depth`` (..., dtype; z along
        the optical axis, m; inf where nothing is hit), ``mask`` (..., int32; k + 1 / 0),
        ``face`` (..., int32 face codes, see ``Frame``), ``radiance`` (..., float, pre-sensor).
    """
    dt = jnp.dtype(dtype)
    n = scene.n_slots
    T_cam_base = _inv_T(jnp.asarray(T_base_cam, jnp.float64))
    T_cam_obj = (T_cam_base @ scene.T_base_obj).astype(dt)
    T_cam_bin = (T_cam_base @ scene.T_base_bin).astype(dt)
    R, t = T_cam_obj[:, :3, :3], T_cam_obj[:, :3, 3]
    o_obj = -jnp.einsum("nji,nj->ni", R, t)  # camera centre in each object frame
    half = (0.5 * scene.size_m).astype(dt)
    rays = jnp.asarray(rays_cam, dt)
    d = (rays[..., 0], rays[..., 1], rays[..., 2])
    inf = jnp.asarray(jnp.inf, dt)

    # --- the bin: inner floor and walls through the opening, else rim or table ---
    Rb, tb = T_cam_bin[:3, :3], T_cam_bin[:3, 3]
    ob = -Rb.T @ tb
    db = tuple(_safe(x) for x in _rotT(Rb, d))
    Lh, Wh, H = (
        (scene.bin_inner_m[0] / 2).astype(dt),
        (scene.bin_inner_m[1] / 2).astype(dt),
        (scene.bin_inner_m[2].astype(dt)),
    )
    wall = scene.bin_wall_m.astype(dt)
    inv_z = _safe_inv(db[2])
    tH = (H - ob[2]) * inv_z
    xH, yH = ob[0] + tH * db[0], ob[1] + tH * db[1]
    cam_inside = (jnp.abs(ob[0]) < Lh) & (jnp.abs(ob[1]) < Wh) & (ob[2] < H) & (ob[2] > 0)
    in_open = ((tH > 0) & (jnp.abs(xH) <= Lh) & (jnp.abs(yH) <= Wh)) | cam_inside
    tx = jnp.where(db[0] > 0, Lh - ob[0], -Lh - ob[0]) * _safe_inv(db[0])
    ty = jnp.where(db[1] > 0, Wh - ob[1], -Wh - ob[1]) * _safe_inv(db[1])
    tz = jnp.where(db[2] > 0, H - ob[2], -ob[2]) * inv_z
    t_int = jnp.minimum(jnp.minimum(tx, ty), tz)
    face_int = jnp.where(
        tz <= jnp.minimum(tx, ty),
        jnp.where(db[2] < 0, FACE_FLOOR, FACE_NONE),
        jnp.where(tx <= ty, jnp.where(db[0] > 0, 7, 8), jnp.where(db[1] > 0, 9, 10)),
    )
    on_rim = (H > 0) & (tH > 0) & (jnp.abs(xH) <= Lh + wall) & (jnp.abs(yH) <= Wh + wall)
    t0 = -ob[2] * inv_z
    t_best = jnp.where(in_open, t_int, jnp.where(on_rim, tH, t0))
    face_best = jnp.where(in_open, face_int, jnp.where(on_rim, FACE_RIM, FACE_TABLE))
    ok = (t_best > 0) & (face_best != FACE_NONE)
    t_best = jnp.where(ok, t_best, inf)
    face_best = jnp.where(ok, face_best, FACE_NONE).astype(jnp.int32)
    id_best = jnp.full(t_best.shape, -1, jnp.int32)

    # bin normals (camera frame) by face code
    nb = [
        jnp.where(
            face_best == FACE_FLOOR,
            Rb[i, 2],
            jnp.where(
                face_best == 7,
                -Rb[i, 0],
                jnp.where(
                    face_best == 8,
                    Rb[i, 0],
                    jnp.where(
                        face_best == 9, -Rb[i, 1], jnp.where(face_best == 10, Rb[i, 1], Rb[i, 2])
                    ),
                ),
            ),
        )
        for i in range(3)
    ]
    zero = jnp.zeros(t_best.shape, dt)

    # --- the boxes (lax.scan: one fused pass over the image per box): nearest entry, its
    # face, normal (camera frame) and the hit point in the box frame ---
    def primary(carry, xs):
        t_best, id_best, face_best = carry
        Rk, ok_, hk, vk, k = xs
        dk = _rotT(Rk, d)
        tn, tf, tmin = _slab(ok_, dk, hk)
        ax0 = (tmin[0] >= tmin[1]) & (tmin[0] >= tmin[2])
        ax1 = ~ax0 & (tmin[1] >= tmin[2])
        dsel = jnp.where(ax0, dk[0], jnp.where(ax1, dk[1], dk[2]))
        face = 2 * jnp.where(ax0, 0, jnp.where(ax1, 1, 2)) + (dsel >= 0)
        hit = (tn <= tf) & (tn > 0) & vk & (tn < t_best)
        return (
            jnp.where(hit, tn, t_best),
            jnp.where(hit, k, id_best),
            jnp.where(hit, face, face_best).astype(jnp.int32),
        ), None

    ks_ = jnp.arange(n, dtype=jnp.int32)
    (t_best, id_best, face_best), _ = jax.lax.scan(
        primary, (t_best, id_best, face_best), (R, o_obj, half, scene.valid, ks_)
    )

    hit_any = jnp.isfinite(t_best)
    t_hit = jnp.where(hit_any, t_best, 0.0)
    P = tuple(t_hit * di for di in d)  # hit points, camera frame
    depth = jnp.where(hit_any, t_best * d[2], inf)
    is_obj = id_best >= 0
    idc = jnp.clip(id_best, 0, n - 1)

    # --- per-object normal, local hit point and attributes: select chains over the few
    # objects (elementwise, fused; XLA:CPU gathers and wide scan carries are slow) ---
    ba = scene.bin_albedo.astype(dt)  # floor, wall, table
    alb_bin = [
        jnp.where(
            face_best == FACE_FLOOR,
            ba[0, c],
            jnp.where(face_best >= FACE_TABLE, ba[2, c], ba[1, c]),
        )
        for c in range(3)
    ]
    attrs = jnp.concatenate(
        [
            scene.albedo,
            scene.texture[:, None].astype(jnp.float64),
            scene.tex_params,
            scene.specular[:, None],
            scene.shininess[:, None],
        ],
        axis=1,
    ).astype(dt)  # (n, 10)
    acc = [*alb_bin, jnp.full(t_best.shape, PLAIN, dt), zero, zero, zero, zero, zero, zero + 20.0]
    one = jnp.ones((), dt)
    e = [
        jnp.where(face_best == 2 * i, one, jnp.where(face_best == 2 * i + 1, -one, 0 * one))
        for i in range(3)
    ]  # the hit face's outward normal in the object frame
    nv, p_obj = list(nb), [zero, zero, zero]
    for k in range(n):
        sel = id_best == k
        Rk, tk = R[k], t[k]
        rel = tuple(P[i] - tk[i] for i in range(3))
        pk = _rotT(Rk, rel)
        for i in range(3):
            nv[i] = jnp.where(sel, Rk[i, 0] * e[0] + Rk[i, 1] * e[1] + Rk[i, 2] * e[2], nv[i])
            p_obj[i] = jnp.where(sel, pk[i], p_obj[i])
        acc = [jnp.where(sel, attrs[k, i], acc[i]) for i in range(10)]
    alb = jnp.stack(acc[:3], axis=-1)
    code = acc[3].astype(jnp.int32)
    prm = acc[4:8]
    ks_obj, shin = acc[8], acc[9]
    used = set(scene.textures_used)
    tex_in, kw = (code, tuple(p_obj), jnp.where(is_obj, face_best, 4), prm, idc), {}
    if used & {PRINT, FILM, NEWSPRINT, MAGAZINE}:  # prints: materialised inputs, small loops
        *tex_in, fp = jax.lax.optimization_barrier((*tex_in, footprint(rays, t_hit, nv, d)))
        kw = {"footprint_m": fp}
    tex = texture_factor(
        tex_in[0], tuple(sorted(used | {PLAIN})), tex_in[1], tex_in[2], tex_in[3], tex_in[4], **kw
    ).astype(dt)
    ns = nv  # the specular normal: the face's, or the wrap's wrinkled one (FILM)
    if FILM in used:
        off = film_normal_offset(*tex_in)
        ns = list(nv)
        for k in range(n):
            sel, Rk = id_best == k, R[k]
            for i in range(3):
                o_i = Rk[i, 0] * off[0] + Rk[i, 1] * off[1] + Rk[i, 2] * off[2]
                ns[i] = jnp.where(sel, ns[i] + o_i.astype(dt), ns[i])
        inv_n = jax.lax.rsqrt(jnp.maximum(ns[0] ** 2 + ns[1] ** 2 + ns[2] ** 2, 1e-20))
        ns = [x * inv_n for x in ns]

    # --- shadows: the light segment against every box and the bin walls ---
    Pb = _rotT(Rb, tuple(P[i] - tb[i] for i in range(3)))

    def lit_from(Lb):
        """(lit, Lc): which hits see the point source at ``Lb`` (bin frame), its camera-frame
        position."""
        Lc = Rb @ Lb + tb
        dL_all = jnp.einsum("nji,nj->ni", R, Lc[None] - t)

        def shadow(lit, xs):
            Rk, tk, hk, vk, k, dL = xs
            o_k = _rotT(Rk, tuple(P[i] - tk[i] for i in range(3)))
            d_k = tuple(dL[i] - o_k[i] for i in range(3))
            tn, tf, _ = _slab(o_k, d_k, hk)
            block = (tn <= tf) & (tf > 1e-5) & (tn < 1.0) & vk & (id_best != k)
            return lit & ~block, None

        lit, _ = jax.lax.scan(
            shadow, jnp.ones(t_best.shape, bool), (R, t, half, scene.valid, ks_, dL_all)
        )
        s = (H - Pb[2]) * _safe_inv(Lb[2] - Pb[2])
        cx, cy = Pb[0] + s * (Lb[0] - Pb[0]), Pb[1] + s * (Lb[1] - Pb[1])
        in_bin = (jnp.abs(Pb[0]) <= Lh + 1e-6) & (jnp.abs(Pb[1]) <= Wh + 1e-6)
        wall_block = (
            (H > 0) & in_bin & (Pb[2] < H - 1e-6) & (Lb[2] > H)
            & ((jnp.abs(cx) > Lh) | (jnp.abs(cy) > Wh))
        )  # fmt: skip
        return lit & ~wall_block & hit_any, Lc

    # --- shading ---
    uneven = jnp.maximum(
        1.0 + (light.gradient[0] * Pb[0] + light.gradient[1] * Pb[1]).astype(dt) / 0.1, 0.0
    )
    ks = ks_obj + jnp.where(is_obj, light.specular.astype(dt), 0.0)
    if light.ring_samples:  # paper 002's ring light with diffuser (and polariser)
        E, lobe = ring_shading(light, lit_from, P, d, nv, ns, uneven, shin, dt)
        spec = ks * lobe * light.polariser.astype(dt)
    else:  # the point light
        lit, Lc = lit_from(light.p_bin.astype(dt))
        lv = tuple(Lc[i] - P[i] for i in range(3))
        r2 = lv[0] ** 2 + lv[1] ** 2 + lv[2] ** 2
        rinv = jax.lax.rsqrt(r2)
        lu = tuple(x * rinv for x in lv)
        ndl = jnp.maximum(nv[0] * lu[0] + nv[1] * lu[1] + nv[2] * lu[2], 0.0)
        direct = jnp.where(lit, light.power.astype(dt) / r2 * uneven, 0.0)
        E = direct * ndl + light.ambient.astype(dt)
        hv = tuple(lu[i] - d[i] for i in range(3))
        hn = jax.lax.rsqrt(jnp.maximum(hv[0] ** 2 + hv[1] ** 2 + hv[2] ** 2, 1e-20))
        ndh = jnp.maximum((ns[0] * hv[0] + ns[1] * hv[1] + ns[2] * hv[2]) * hn, 0.0)
        spec = ks * direct * jnp.where(ndl > 0, ndh**shin, 0.0)
    gain = light.gain.astype(dt)
    if color:
        rad = gain * (alb * (tex * E)[..., None] + spec[..., None])
    else:
        lum = alb @ jnp.array([0.299, 0.587, 0.114], dt)
        rad = gain * (lum * tex * E + spec)
    rad = jnp.where(hit_any if not color else hit_any[..., None], rad, 0.0)
    cam_sensor = Sensor(full_well_e=full_well_e, read_noise_e=read_noise_e, blur_sigma_px=blur_px)
    image = sensor_image(key, rad, cam_sensor, noise=noise and light.noise, full_scale=1.0)
    return dict(
        image=image,
        depth=depth,
        mask=(id_best + 1).astype(jnp.int32),
        face=face_best,
        radiance=rad,
    )


def _render_cams(key, scene, light, rays, T_base_cams, *, color, noise, blur_px, dtype):
    keys = jax.random.split(key, len(rays))
    outs = [
        render_view(
            keys[c],
            scene,
            light,
            rays[c],
            T_base_cams[c],
            color=color,
            noise=noise,
            blur_px=blur_px,
            dtype=dtype,
        )  # fmt: skip
        for c in range(len(rays))
    ]
    return {k: jnp.stack([o[k] for o in outs]) for k in ("image", "depth", "mask", "face")}


_render_cams_jit = jax.jit(_render_cams, static_argnames=("color", "noise", "blur_px", "dtype"))


def _is_tracer(x) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(x))


def render_stereo(
    key,
    scene: Scene,
    rig,
    *,
    T_base_mount=None,
    light="default",
    noise: bool = True,
    depth: bool = True,
    blur_px: float = 0.0,
    color: bool | None = None,
    dtype=jnp.float32,
) -> Frame:
    """Render every camera of ``rig`` looking at ``scene``, with ground truth.

    SYNOPSIS
        rig = binjax.synth.rig("stereo70")
        scene = binjax.synth.random_pile(jax.random.key(0), n_objects=6)
        frame = render_stereo(jax.random.key(1), scene, rig)   # frame.images (2, 480, 640)

    jit-compiled; ``jax.vmap`` over ``key``, ``scene`` (``stack_scenes``) and
    ``T_base_mount`` works (``render_batch`` does it).

    Args:
        key: PRNG key of the sensor noise; same key, same images (bit for bit).
        scene: a Scene (base frame, m).
        rig: a ``Rig`` (``rig("stereo70")`` etc.); its cameras' models, distortion included.
        T_base_mount: (4, 4) the flange pose for eye-in-hand rigs (default ``view_pose``),
            ignored (identity) for fixed rigs.
        light: a preset name (``LIGHT_PRESETS``) or a ``Light``.
        noise: shot and read noise (also off when ``light.noise`` is).
        depth: return depth maps (else ``Frame.depth`` is None).
        blur_px: Gaussian blur sigma (px), 0 = none.
        color: RGB images (default ``rig.color``).
        dtype: float32 (fast) or float64 (geometry to float64 precision).

    Returns:
        Frame. Raises InputError (when the inputs are concrete) if a camera lies inside an
        object or below the bin floor.
    """
    if T_base_mount is None or rig.mount == "base":
        T_base_mount = (
            view_pose(rig)
            if rig.mount == "flange" and T_base_mount is None
            else (np.eye(4) if rig.mount == "base" else T_base_mount)
        )
    T_base_mount = jnp.asarray(T_base_mount, jnp.float64)
    T_base_cams = camera_poses(rig, T_base_mount)
    if not _is_tracer((scene, T_base_cams)):
        check_cameras(scene, T_base_cams)
    rays = tuple(_rays_device(c, dtype) for c in rig.cameras)
    out = _render_cams_jit(
        key,
        scene,
        get_light(light),
        rays,
        T_base_cams,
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


def render_batch(
    key, scenes: Scene, rig, *, T_base_mount=None, light="default", vmap: bool = False, **options
) -> Frame:
    """``render_stereo`` over a batch of scenes (``stack_scenes``), one noise key each.

    One compiled program for the whole batch: ``jax.lax.map`` (scene after scene inside the
    program; the per-pair cost of a single render, with little memory) or, with
    ``vmap=True``, ``jax.vmap`` (all scenes at once; on a CPU this is memory-bound and
    slower per pair, on an accelerator it is the fast path).

    Args:
        key: PRNG key, split into one per scene.
        scenes: a batched Scene (leading axis B).
        rig: as in ``render_stereo``.
        T_base_mount: (4, 4) shared or (B, 4, 4) per scene (default ``view_pose``).
        light: preset name or Light (shared).
        vmap: batch with ``jax.vmap`` instead of ``jax.lax.map``.
        options: ``render_stereo``'s other options (noise, depth, blur_px, color, dtype).

    Returns:
        Frame with a leading batch axis B on every field (same values either way).
    """
    B = scenes.T_base_obj.shape[0]
    keys = jax.random.split(key, B)
    if T_base_mount is None:
        T_base_mount = view_pose(rig)
    T = jnp.broadcast_to(jnp.asarray(T_base_mount, jnp.float64), (B, 4, 4))
    lt = get_light(light)
    for i in range(B):
        check_cameras(jax.tree.map(lambda x, i=i: x[i], scenes), camera_poses(rig, T[i]))

    if vmap:
        fn = lambda k, s, Tm: render_stereo(k, s, rig, T_base_mount=Tm, light=lt, **options)  # noqa: E731
        return jax.vmap(fn)(keys, scenes, T)
    bad = set(options) - {"noise", "depth", "blur_px", "color", "dtype"}
    if bad:
        raise TypeError(f"render_batch got unknown options {sorted(bad)}")
    dtype = options.get("dtype", jnp.float32)
    color = options.get("color")
    T_cams = jax.vmap(lambda Tm: camera_poses(rig, Tm))(T)
    rays = tuple(_rays_device(c, dtype) for c in rig.cameras)
    out = _render_map_jit(
        keys,
        scenes,
        lt,
        rays,
        T_cams,
        color=rig.color if color is None else bool(color),
        noise=bool(options.get("noise", True)),
        blur_px=float(options.get("blur_px", 0.0)),
        dtype=jnp.dtype(dtype),
    )
    return Frame(
        images=out["image"],
        depth=out["depth"] if options.get("depth", True) else None,
        mask=out["mask"],
        face=out["face"],
        T_base_cam=T_cams,
        T_base_mount=T,
    )


def _render_map(keys, scenes, light, rays, T_cams, **static):
    return jax.lax.map(
        lambda a: _render_cams(a[0], a[1], light, rays, a[2], **static), (keys, scenes, T_cams)
    )


_render_map_jit = jax.jit(_render_map, static_argnames=("color", "noise", "blur_px", "dtype"))


def visible_top_face(frame: Frame, scene: Scene, k, *, cam: int = 0) -> jax.Array:
    """Pixels of camera ``cam`` where object ``k``'s top face (``top_face``) is visible,
    (H, W) bool."""
    from ._scene import top_face

    return (frame.mask[cam] == k + 1) & (frame.face[cam] == top_face(scene)[k])
