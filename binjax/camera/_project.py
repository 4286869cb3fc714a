import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..base import NUM_DISTORTION, check_lensmodel


def _safe_inv(z: Float[ArrayLike, "..."]) -> Float[Array, "..."]:
    # OpenCV: z == 0 -> 1/z taken as 1
    return 1.0 / jnp.where(z == 0, 1.0, z)


def _tilt_matrix(tau_x: Float[ArrayLike, ""], tau_y: Float[ArrayLike, ""]) -> Float[Array, "3 3"]:
    """OpenCV's tilted-sensor projection matrix (``computeTiltProjectionMatrix``)."""
    cx, sx, cy, sy = jnp.cos(tau_x), jnp.sin(tau_x), jnp.cos(tau_y), jnp.sin(tau_y)
    one, zero = jnp.ones_like(cx), jnp.zeros_like(cx)
    rot_x = jnp.array([[one, zero, zero], [zero, cx, sx], [zero, -sx, cx]])
    rot_y = jnp.array([[cy, zero, -sy], [zero, one, zero], [sy, zero, cy]])
    rxy = rot_y @ rot_x
    proj_z = jnp.array(
        [[rxy[2, 2], zero, -rxy[0, 2]], [zero, rxy[2, 2], -rxy[1, 2]], [zero, zero, one]]
    )
    return proj_z @ rxy


def _pad14(d: Float[ArrayLike, " n"]) -> Float[Array, " 14"]:
    return jnp.concatenate([d, jnp.zeros(14 - d.shape[0], dtype=d.dtype)])


def _distort_opencv(
    xy: Float[ArrayLike, "... 2"], d: Float[ArrayLike, " n"]
) -> Float[Array, "... 2"]:
    """Normalised undistorted (x, y) -> distorted, OpenCV's rational + thin-prism terms.

    The tilt (coefficients 13, 14) is not applied here; see ``_apply_tilt``.
    """
    k = _pad14(d)
    x, y = xy[..., 0], xy[..., 1]
    r2 = x * x + y * y
    r4 = r2 * r2
    r6 = r4 * r2
    radial = (1 + k[0] * r2 + k[1] * r4 + k[4] * r6) / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6)
    xd = x * radial + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x) + k[8] * r2 + k[9] * r4
    yd = y * radial + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y + k[10] * r2 + k[11] * r4
    return jnp.stack([xd, yd], axis=-1)


def _apply_tilt(xy: Float[ArrayLike, "... 2"], d: Float[ArrayLike, " 14"], inverse: bool):
    M = _tilt_matrix(d[12], d[13])
    if inverse:
        M = jnp.linalg.inv(M)
    h = jnp.concatenate([xy, jnp.ones_like(xy[..., :1])], axis=-1) @ M.T
    return h[..., :2] * _safe_inv(h[..., 2])[..., None]


def _fisheye_theta_d(
    theta: Float[ArrayLike, "..."], k: Float[ArrayLike, " 4"]
) -> Float[Array, "..."]:
    t2 = theta * theta
    return theta * (1 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3]))))


def project(
    p_cam: Float[ArrayLike, "*batch 3"], intrinsics: Float[ArrayLike, " n"], *, lensmodel: str
) -> Float[Array, "*batch 2"]:
    """Project camera-frame points to pixels.

    SYNOPSIS
        q = project(p_cam, jnp.array([fx, fy, cx, cy, k1, k2, p1, p2, k3]), lensmodel="opencv5")

    Args:
        p_cam: points in the camera frame (m; x right, y down, z forward), shape (..., 3).
        intrinsics: ``[fx, fy, cx, cy, *distortion]`` (px and unitless), length
            ``num_intrinsics(lensmodel)``.
        lensmodel: ``pinhole``, ``opencv4/5/8/12/14`` (same formulas as ``cv2.projectPoints``
            and mrcal's ``LENSMODEL_OPENCV*``) or ``fisheye`` (``cv2.fisheye.projectPoints``).

    Returns:
        q: pixels, shape (..., 2); (0, 0) is the centre of the top-left pixel. Same dtype
        as the inputs (float64 under binjax). Points with z == 0 follow OpenCV (1/z = 1).
    """
    check_lensmodel(lensmodel)
    f, c, d = intrinsics[:2], intrinsics[2:4], intrinsics[4:]
    if lensmodel == "fisheye":
        xy = p_cam[..., :2] * _safe_inv(p_cam[..., 2])[..., None]
        r2 = jnp.sum(xy * xy, axis=-1)
        tiny = r2 < 1e-16  # r < 1e-8, as in OpenCV
        r = jnp.sqrt(jnp.where(tiny, 1.0, r2))
        scale = jnp.where(tiny, 1.0, _fisheye_theta_d(jnp.arctan(r), d) / r)
        return f * (xy * scale[..., None]) + c
    xy = p_cam[..., :2] * _safe_inv(p_cam[..., 2])[..., None]
    if NUM_DISTORTION[lensmodel] > 0:
        xy = _distort_opencv(xy, d)
    if lensmodel == "opencv14":
        xy = _apply_tilt(xy, d, inverse=False)
    return f * xy + c


def unproject(
    q: Float[ArrayLike, "*batch 2"],
    intrinsics: Float[ArrayLike, " n"],
    *,
    lensmodel: str,
    iterations: int = 20,
) -> tuple[Float[Array, "*batch 3"], Float[Array, "*batch"]]:
    """Pixels to unit-length observation rays in the camera frame, and the round-trip residual.

    The distortion is inverted with a fixed number of Gauss-Newton iterations (no Python
    branch on values, so it jits and vmaps), started at the distorted point; 20 converge to
    float64 precision over the field of view where the model is monotonic.

    Args:
        q: pixels, shape (..., 2), pixel-centre convention.
        intrinsics: as in ``project``.
        lensmodel: as in ``project``.
        iterations: Gauss-Newton (OpenCV family) / Newton (fisheye) iterations.

    Returns:
        (v_cam, residual_px): unit rays, shape (..., 3), and ``|project(v_cam) - q|`` in px,
        shape (...); a large residual marks a pixel outside the model's valid field of view.
    """
    check_lensmodel(lensmodel)
    f, c, d = intrinsics[:2], intrinsics[2:4], intrinsics[4:]
    xd = (q - c) / f
    if lensmodel == "fisheye":
        theta_d = jnp.sqrt(jnp.sum(xd * xd, axis=-1))
        theta = theta_d
        for _ in range(iterations):
            t2 = theta * theta
            deriv = 1 + t2 * (3 * d[0] + t2 * (5 * d[1] + t2 * (7 * d[2] + t2 * 9 * d[3])))
            theta = theta - (_fisheye_theta_d(theta, d) - theta_d) / deriv
        tiny = theta_d < 1e-12
        safe_td = jnp.where(tiny, 1.0, theta_d)
        sin_over = jnp.where(tiny, 1.0, jnp.sin(theta) / safe_td)
        v = jnp.concatenate([xd * sin_over[..., None], jnp.cos(theta)[..., None]], axis=-1)
    else:
        if lensmodel == "opencv14":
            xd = _apply_tilt(xd, d, inverse=True)
        if NUM_DISTORTION[lensmodel] > 0:
            flat = xd.reshape(-1, 2)
            jac = jax.vmap(jax.jacfwd(lambda p: _distort_opencv(p, d)))

            def step(x, _):
                J = jac(x)
                e = _distort_opencv(x, d) - flat
                return x - jnp.linalg.solve(J, e[..., None])[..., 0], None

            x, _ = jax.lax.scan(step, flat, None, length=iterations)
            xd = x.reshape(xd.shape)
        v = jnp.concatenate([xd, jnp.ones_like(xd[..., :1])], axis=-1)
    v = v / jnp.linalg.norm(v, axis=-1, keepdims=True)
    residual = jnp.linalg.norm(project(v, intrinsics, lensmodel=lensmodel) - q, axis=-1)
    return v, residual
