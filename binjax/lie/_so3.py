import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

_SMALL = 1e-4  # below this angle (rad) the Taylor branches are exact to float64


def _skew(v: Float[ArrayLike, " 3"]) -> Float[Array, "3 3"]:
    z = jnp.zeros_like(v[0])
    return jnp.stack(
        [
            jnp.stack([z, -v[2], v[1]]),
            jnp.stack([v[2], z, -v[0]]),
            jnp.stack([-v[1], v[0], z]),
        ]
    )


def _sinc_terms(theta2: Float[ArrayLike, ""]) -> tuple[Float[Array, ""], Float[Array, ""]]:
    """(sin t / t, (1 - cos t) / t^2) for t^2 = theta2, finite with finite gradients at 0."""
    small = theta2 < _SMALL**2
    safe2 = jnp.where(small, 1.0, theta2)
    theta = jnp.sqrt(safe2)
    a = jnp.where(small, 1.0 - theta2 / 6.0 + theta2**2 / 120.0, jnp.sin(theta) / theta)
    b = jnp.where(small, 0.5 - theta2 / 24.0 + theta2**2 / 720.0, (1.0 - jnp.cos(theta)) / safe2)
    return a, b


def R_from_r(r: Float[ArrayLike, " 3"]) -> Float[Array, "3 3"]:
    """Rotation matrix from a rotation vector (axis * angle, rad); Rodrigues' formula.

    Same as ``cv2.Rodrigues(r)[0]`` and ``mrcal.R_from_r``. float64 under binjax.
    """
    a, b = _sinc_terms(r @ r)
    K = _skew(r)
    return jnp.eye(3, dtype=r.dtype) + a * K + b * (K @ K)


def rotate_point_r(r: Float[ArrayLike, " 3"], p: Float[ArrayLike, " 3"]) -> Float[Array, " 3"]:
    """``R_from_r(r) @ p`` without forming the matrix."""
    a, b = _sinc_terms(r @ r)
    rxp = jnp.cross(r, p)
    return p + a * rxp + b * jnp.cross(r, rxp)


def r_from_R(R: Float[ArrayLike, "3 3"]) -> Float[Array, " 3"]:
    """Rotation vector (rad, angle in [0, pi]) from a rotation matrix; inverse of ``R_from_r``.

    Three branches chosen with ``jnp.where``: a Taylor series near zero angle (finite
    gradients at the identity), ``atan2`` in general, and the symmetric part of R near pi,
    where the antisymmetric part vanishes.
    """
    s = 0.5 * jnp.stack([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])  # sin t * n
    c = 0.5 * (jnp.trace(R) - 1.0)  # cos t
    x2 = s @ s
    small = (x2 < _SMALL**2) & (c > 0)
    near_pi = c < -0.99
    safe_x2 = jnp.where(small | near_pi, 1.0, x2)  # sqrt(0) at exactly pi: NaN gradients
    x = jnp.sqrt(safe_x2)
    theta = jnp.arctan2(x, c)
    # theta / sin(theta); with sin(theta) = x, asin(x)/x = 1 + x^2/6 + 3 x^4/40 near 0.
    f = jnp.where(small, 1.0 + x2 / 6.0 + 3.0 * x2**2 / 40.0, theta / x)
    r_general = f * s

    # Near pi: n n^T = (R - c I) / (1 - c); take the best-conditioned column, sign from s.
    B = (0.5 * (R + R.T) - c * jnp.eye(3, dtype=R.dtype)) / jnp.where(near_pi, 1.0 - c, 1.0)
    k = jnp.argmax(jnp.diagonal(B))
    col = B[:, k]
    n = col / jnp.sqrt(jnp.maximum(jnp.where(near_pi, col[k], 1.0), 1e-300))
    n = jnp.where(n @ s < 0, -n, n)
    theta_pi = jnp.arctan2(jnp.where(near_pi, n @ s, 0.0), c)  # n @ s = sin t >= 0, no sqrt
    r_pi = theta_pi * n
    return jnp.where(near_pi, r_pi, r_general)
