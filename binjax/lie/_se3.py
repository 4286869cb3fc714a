import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ._so3 import R_from_r, r_from_R, rotate_point_r


def T_from_rt(rt: Float[ArrayLike, " 6"]) -> Float[Array, "4 4"]:
    """Homogeneous 4x4 transform from ``rt`` = (rotation vector rad, translation m)."""
    top = jnp.concatenate([R_from_r(rt[:3]), rt[3:, None]], axis=1)
    bottom = jnp.array([[0.0, 0.0, 0.0, 1.0]], dtype=top.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def rt_from_T(T: Float[ArrayLike, "4 4"] | Float[ArrayLike, "3 4"]) -> Float[Array, " 6"]:
    """``rt`` 6-vector from a homogeneous 4x4 (or 3x4) transform."""
    return jnp.concatenate([r_from_R(T[:3, :3]), T[:3, 3]])


def transform_point_rt(
    rt_a_b: Float[ArrayLike, " 6"], p_b: Float[ArrayLike, " 3"]
) -> Float[Array, " 3"]:
    """``p_a = R_a_b p_b + t_a_b``."""
    return rotate_point_r(rt_a_b[:3], p_b) + rt_a_b[3:]


def compose_rt(
    rt_a_b: Float[ArrayLike, " 6"], rt_b_c: Float[ArrayLike, " 6"]
) -> Float[Array, " 6"]:
    """``rt_a_c`` from ``rt_a_b`` and ``rt_b_c`` (``T_a_c = T_a_b @ T_b_c``)."""
    R = R_from_r(rt_a_b[:3]) @ R_from_r(rt_b_c[:3])
    t = rotate_point_r(rt_a_b[:3], rt_b_c[3:]) + rt_a_b[3:]
    return jnp.concatenate([r_from_R(R), t])


def invert_rt(rt_a_b: Float[ArrayLike, " 6"]) -> Float[Array, " 6"]:
    """``rt_b_a`` from ``rt_a_b``."""
    r = -rt_a_b[:3]
    return jnp.concatenate([r, -rotate_point_r(r, rt_a_b[3:])])


def invert_T(T_a_b: Float[ArrayLike, "4 4"]) -> Float[Array, "4 4"]:
    """``T_b_a`` from a rigid ``T_a_b`` (4, 4): ``[R^T, -R^T t]`` (no general inversion)."""
    R, t = T_a_b[:3, :3], T_a_b[:3, 3]
    top = jnp.concatenate([R.T, (-R.T @ t)[:, None]], axis=1)
    bottom = jnp.array([[0.0, 0.0, 0.0, 1.0]], dtype=top.dtype)
    return jnp.concatenate([top, bottom], axis=0)


def transform_points(
    T_a_b: Float[ArrayLike, "4 4"], p_b: Float[ArrayLike, "*n 3"]
) -> Float[Array | np.ndarray, "*n 3"]:
    """``p_a = R_a_b p_b + t_a_b`` for points of any leading shape (m)."""
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]
