"""The ring light with diffuser of paper 002, and each pixel's footprint on the surface.

Used by ``render_view`` (``_render.py``) when ``Light.ring_samples > 0`` and for the
box-filtered prints (``print``, ``film``). Camera frame (x right, y down, z forward), metres;
float32 unless the renderer's dtype is float64.
"""

import jax
import jax.numpy as jnp
import numpy as np


def footprint(rays, t_hit, n, d):
    """Width (m) of each pixel's footprint on the surface it hits: ``t * pitch / |n . d|``.

    Args:
        rays: (H, W, 3) unit rays of the image (camera frame); other shapes (chosen pixels)
            have no neighbours and give 0 (point samples).
        t_hit: (H, W) distance along the ray to the hit (m; 0 where nothing is hit).
        n: (nx, ny, nz) tuple of (H, W) unit surface normals (camera frame).
        d: (dx, dy, dz) tuple of (H, W) ray components.

    Returns:
        (H, W) footprint width (m), dtype of ``t_hit``: the geometric mean of the angular
        pitch to the next pixel along x and y (rad) times the distance, over the cosine of
        the incidence (at least 0.25, so grazing faces blur at most 4 times).
    """
    if rays.ndim != 3 or min(rays.shape[:2]) < 2:
        return jnp.zeros_like(t_hit)
    gx = jnp.linalg.norm(rays[:, 1:] - rays[:, :-1], axis=-1)
    gy = jnp.linalg.norm(rays[1:] - rays[:-1], axis=-1)
    gx = jnp.concatenate([gx, gx[:, -1:]], axis=1)
    gy = jnp.concatenate([gy, gy[-1:]], axis=0)
    cos = jnp.abs(n[0] * d[0] + n[1] * d[1] + n[2] * d[2])
    return (t_hit * jnp.sqrt(gx * gy) / jnp.maximum(cos, 0.25)).astype(t_hit.dtype)


def ring_points(light) -> jax.Array:
    """The ring light's point sources, (ring_samples, 3) in the bin frame (m; dtype of
    ``light.p_bin``): evenly on the horizontal circle of ``ring_radius_m`` about ``p_bin``,
    the first at +x. Traceable (``light`` may be a jit argument)."""
    a = 2.0 * np.pi * np.arange(light.ring_samples) / light.ring_samples
    ring = light.ring_radius_m * np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    return light.p_bin[None] + jnp.asarray(ring, light.p_bin.dtype)


def ring_shading(light, lit_from, P, d, n, n_spec, uneven, shininess, dt):
    """Irradiance and specular lobe of a ring light with diffuser (``Light.ring_samples > 0``).

    Each of the ``ring_samples`` sources carries ``power / ring_samples``, is shadowed on its
    own (``lit_from``: soft shadows) and lights the hit as the point light does
    (``power / r^2 max(n.l, 0)``); its diffuser widens the Blinn-Phong lobe: exponent
    ``s' = 1 / (1 / s + diffuser_rad^2 / 4)``, scaled by ``s' / s`` (see ``Light``).

    Args:
        light: the Light (``p_bin`` the ring's centre in the bin frame, m).
        lit_from: ``Lb (3,) bin frame -> (lit (H, W) bool, Lc (3,) camera frame)``.
        P: (x, y, z) tuple of hit points (camera frame, m); d: the unit rays.
        n: the face normals (diffuse); n_spec: the specular normals (the wrap's, or n).
        uneven: (H, W) the light's gradient factor; shininess: (H, W) Blinn-Phong exponent.
        dt: the render dtype.

    Returns:
        (E, lobe): (H, W) irradiance (ambient included) and ``sum direct (n.h)^s'`` scaled
        (multiply by the specular reflectance and ``light.polariser``).
    """
    pts = ring_points(light).astype(dt)
    w = light.power.astype(dt) / light.ring_samples
    s = jnp.maximum(shininess, 1e-3)
    s_eff = 1.0 / (1.0 / s + light.diffuser_rad**2 / 4.0)

    def one(acc, Lb):
        E, S = acc
        lit, Lc = lit_from(Lb)
        lv = tuple(Lc[i] - P[i] for i in range(3))
        r2 = lv[0] ** 2 + lv[1] ** 2 + lv[2] ** 2
        rinv = jax.lax.rsqrt(r2)
        lu = tuple(x * rinv for x in lv)
        ndl = jnp.maximum(n[0] * lu[0] + n[1] * lu[1] + n[2] * lu[2], 0.0)
        direct = jnp.where(lit, w / r2 * uneven, 0.0)
        hv = tuple(lu[i] - d[i] for i in range(3))
        hn = jax.lax.rsqrt(jnp.maximum(hv[0] ** 2 + hv[1] ** 2 + hv[2] ** 2, 1e-20))
        ndh = jnp.maximum((n_spec[0] * hv[0] + n_spec[1] * hv[1] + n_spec[2] * hv[2]) * hn, 0.0)
        return (E + direct * ndl, S + direct * jnp.where(ndl > 0, ndh**s_eff, 0.0)), None

    zero = jnp.zeros(P[0].shape, dt)
    (E, S), _ = jax.lax.scan(one, (zero, zero), pts)
    return E + light.ambient.astype(dt), S * (s_eff / s)
