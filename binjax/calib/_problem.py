import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..camera import project
from ..lie import transform_point_rt


class RigParams(eqx.Module):
    """Every free quantity of an N-camera calibration: one pytree, one LM solve.

    Fields:
        intrinsics: (n_cams, n_intrinsics) ``[fx, fy, cx, cy, *distortion]`` per camera.
        rt_cam_cam0: (n_cams - 1, 6) ``rt_camk_cam0`` for k = 1..n_cams-1 (rad, m): maps
            camera-0 coordinates into camera k. Camera 0 is the rig's reference frame.
        rt_cam0_target: (n_views, 6) the target's pose in camera 0 for each view (rad, m).
    """

    # numpy from seed_rig, jax arrays from the solver
    intrinsics: Float[ArrayLike, "cams n"]
    rt_cam_cam0: Float[ArrayLike, "cams_minus_1 6"]
    rt_cam0_target: Float[ArrayLike, "views 6"]


class Observations(eqx.Module):
    """Target features seen by every camera in every view, padded to fixed shapes.

    Fields:
        q: (n_cams, n_views, n_points, 2) observed pixels (pixel-centre convention).
        weight: (n_cams, n_views, n_points) 1 where the point was seen and is used, 0 where
            it was not detected or was rejected as an outlier.
        p_target: (n_points, 3) the target's points in its own frame (m).
    """

    q: Float[Array, "cams views points 2"]
    weight: Float[Array, "cams views points"]
    p_target: Float[Array, "points 3"]


def rt_cam_cam0_all(rt_cam_cam0: Float[ArrayLike, "k 6"]) -> Float[Array, "cams 6"]:
    """Prepend camera 0's identity pose to ``rt_camk_cam0``."""
    return jnp.concatenate([jnp.zeros((1, 6), rt_cam_cam0.dtype), rt_cam_cam0], axis=0)


def predict_view(
    intrinsics: Float[ArrayLike, "cams n"],
    rt_cam_cam0: Float[ArrayLike, "k 6"],
    rt_cam0_target: Float[ArrayLike, " 6"],
    p_target: Float[ArrayLike, "points 3"],
    *,
    lensmodel: str,
) -> Float[Array, "cams points 2"]:
    """Predicted pixels of every target point in every camera for one view."""

    p_cam0 = jax.vmap(transform_point_rt, in_axes=(None, 0))(rt_cam0_target, p_target)

    def one_camera(intr, rt_cam_cam0_k):
        # two rigid transforms, not compose_rt: no rotation-matrix -> vector round trip
        p_cam = jax.vmap(transform_point_rt, in_axes=(None, 0))(rt_cam_cam0_k, p_cam0)
        return project(p_cam, intr, lensmodel=lensmodel)

    return jax.vmap(one_camera)(intrinsics, rt_cam_cam0_all(rt_cam_cam0))


def reprojection_errors(
    params: RigParams, obs: Observations, *, lensmodel: str
) -> Float[Array, "cams views points 2"]:
    """Predicted minus observed pixels, zero where ``obs.weight`` is 0."""
    predict = functools.partial(predict_view, lensmodel=lensmodel)
    pred = jax.vmap(predict, in_axes=(None, None, 0, None), out_axes=1)(
        params.intrinsics, params.rt_cam_cam0, params.rt_cam0_target, obs.p_target
    )
    return (pred - obs.q) * obs.weight[..., None]
