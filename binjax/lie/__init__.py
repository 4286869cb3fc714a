"""SO(3) / SE(3) on rotation vectors and ``rt`` 6-vectors (rotation vector rad, translation m).

Conventions (see ``docs/conventions.md``): ``rt_a_b`` maps coordinates in frame b to frame a,
``p_a = R_a_b @ p_b + t_a_b``; ``compose_rt(rt_a_b, rt_b_c) == rt_a_c``. 4x4 helpers
(``invert_T``, ``transform_points``, ``T_from_rt`` / ``rt_from_T``) work on homogeneous
matrices; numpy twins for host code and the runtime are in ``binjax.base``. Every function takes
one item (batch with ``jax.vmap``), is jit / vmap / grad safe and has finite gradients at zero
rotation.
"""

from .. import _jax  # noqa: F401
from ._se3 import T_from_rt as T_from_rt
from ._se3 import compose_rt as compose_rt
from ._se3 import invert_rt as invert_rt
from ._se3 import invert_T as invert_T
from ._se3 import rt_from_T as rt_from_T
from ._se3 import transform_point_rt as transform_point_rt
from ._se3 import transform_points as transform_points
from ._so3 import R_from_r as R_from_r
from ._so3 import r_from_R as r_from_R
from ._so3 import rotate_point_r as rotate_point_r

__all__ = [
    "R_from_r",
    "r_from_R",
    "rotate_point_r",
    "T_from_rt",
    "rt_from_T",
    "compose_rt",
    "invert_rt",
    "invert_T",
    "transform_point_rt",
    "transform_points",
]
