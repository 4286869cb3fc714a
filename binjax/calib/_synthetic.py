import functools

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ..lie import rotate_point_r
from ._problem import RigParams, predict_view

# A 640x480 stereo pair 80 mm apart with moderate barrel distortion (opencv5).
DEFAULT_RIG = RigParams(
    intrinsics=jnp.array(
        [
            [600.0, 601.0, 322.0, 241.0, -0.25, 0.10, 1e-3, -5e-4, -0.02],
            [605.0, 604.0, 318.0, 238.0, -0.24, 0.09, -5e-4, 8e-4, -0.01],
        ]
    ),
    rt_cam_cam0=jnp.array([[0.01, -0.02, 0.005, -0.08, 0.001, 0.0005]]),
    rt_cam0_target=jnp.zeros((0, 6)),
)


def chessboard_points(
    *, cols: int = 9, rows: int = 6, spacing_m: float = 0.025
) -> Float[Array, "n 3"]:
    """Inner-corner grid in OpenCV's order: point i*cols + j at (j*s, i*s, 0), metres."""
    j, i = jnp.meshgrid(jnp.arange(cols), jnp.arange(rows))
    return jnp.stack([j.ravel() * spacing_m, i.ravel() * spacing_m, jnp.zeros(cols * rows)], -1)


@functools.partial(jax.jit, static_argnames=("n_views", "distance_m", "tilt_rad", "lensmodel"))
def synthetic_capture(
    key: PRNGKeyArray,
    *,
    rig: RigParams = DEFAULT_RIG,
    p_target: Float[ArrayLike, "n 3"] | None = None,
    n_views: int = 20,
    noise_px: Float[ArrayLike, ""] = 0.3,  # traced: a scalar Array inside jit
    distance_m: tuple[float, float] = (0.45, 0.8),
    tilt_rad: float = 0.5,
    lensmodel: str = "opencv5",
) -> tuple[RigParams, Float[Array, "cams views n 2"], Float[Array, "cams views n 2"]]:
    """Noisy observations of a planar target by a known rig, for truth-recovery tests.

    Target poses: centred ahead of camera 0 at a uniform distance in ``distance_m``, offset
    laterally by up to 20 % of the distance, rotated by up to ``tilt_rad`` about x and y and
    any amount about z. Noise: i.i.d. Gaussian, ``noise_px`` per coordinate.

    Returns:
        (truth, q_true, q_noisy): the rig with its ``rt_cam0_target`` filled in, and the
        exact and noisy pixels, (n_cams, n_views, n_points, 2). Pure JAX; vmap over keys.
    """
    p_target = chessboard_points() if p_target is None else p_target
    k_d, k_xy, k_tilt, k_yaw, k_noise = jax.random.split(key, 5)
    z = jax.random.uniform(k_d, (n_views,), minval=distance_m[0], maxval=distance_m[1])
    xy = jax.random.uniform(k_xy, (n_views, 2), minval=-0.2, maxval=0.2) * z[:, None]
    tilt = jax.random.uniform(k_tilt, (n_views, 2), minval=-tilt_rad, maxval=tilt_rad)
    yaw = jax.random.uniform(k_yaw, (n_views, 1), minval=-jnp.pi, maxval=jnp.pi)
    r = jnp.concatenate([tilt, yaw], axis=1)
    centre = jnp.mean(p_target, axis=0)
    # place the target's centre at (xy, z): t = p_centre_cam - R @ centre
    t = jnp.concatenate([xy, z[:, None]], axis=1) - jax.vmap(rotate_point_r, (0, None))(r, centre)
    truth = RigParams(rig.intrinsics, rig.rt_cam_cam0, jnp.concatenate([r, t], axis=1))
    q_true = jax.vmap(
        lambda pose: predict_view(
            truth.intrinsics, truth.rt_cam_cam0, pose, p_target, lensmodel=lensmodel
        ),
        out_axes=1,
    )(truth.rt_cam0_target)
    q_noisy = q_true + noise_px * jax.random.normal(k_noise, q_true.shape)
    return truth, q_true, q_noisy
