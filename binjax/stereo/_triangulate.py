"""Two-view triangulation (midpoint, linear DLT) and rectified-pair depth (paper 002, Eq. 1).

Every function takes one item (one pixel pair, one rig) and is jit / vmap safe: batch over
points or over whole problems with ``jax.vmap``. Frames, pixels and units follow
``docs/conventions.md``; everything is float64.

Degenerate-case rule (shared, bit for bit, by ``binjax.runtime.triangulate_midpoint``):
    A result carries ``status``, an int32 of bit flags, and ``ok = status == 0``:

    - ``STATUS_PARALLEL`` (1): the two observation rays are within ``min_angle_rad`` of
      parallel (or anti-parallel): ``sin(angle) < sin(min_angle_rad)``. For the rectified
      form: the effective disparity ``|d_eff| <= min_disparity_px``.
    - ``STATUS_BEHIND`` (2): the point is not in front of both cameras: its z is <= 0 in the
      camera-0 or the camera-1 frame (binjax's lens models only see z > 0), or an observation
      ray itself has z <= 0. Rectified form: ``d_eff < -min_disparity_px``.
    - ``STATUS_NONFINITE`` (4): a non-finite input (NaN pixel, pose) made the point
      non-finite.

    A flagged result is still finite, never NaN: for parallel rays the midpoint is computed
    with ``sin(angle)^2`` clamped to ``sin(min_angle_rad)^2`` (a far, bounded point; exactly
    parallel rays give the middle of the baseline), DLT returns that same midpoint, the
    rectified form uses ``d_eff`` clamped to ``min_disparity_px``; a point behind a camera
    is returned where the algebra puts it (negative z); non-finite numbers become 0. Check
    ``ok`` before using ``p``.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..camera import CameraModel, unproject
from ..lie import R_from_r, compose_rt, invert_rt

STATUS_OK = 0
STATUS_PARALLEL = 1
STATUS_BEHIND = 2
STATUS_NONFINITE = 4

#: default parallel-ray threshold (rad); 1e-5 rad is 0.01 px of disparity at f = 1000 px.
MIN_ANGLE_RAD = 1e-5
#: default smallest accepted rectified disparity (px).
MIN_DISPARITY_PX = 1e-9


class Triangulation(eqx.Module):
    """One triangulated point and how much to trust it (see the module docstring's rule).

    Fields:
        p_cam0: (3,) float64 point in camera 0's frame (m); finite even when ``ok`` is False.
        ok: () bool, ``status == 0``.
        status: () int32 bit flags ``STATUS_PARALLEL | STATUS_BEHIND | STATUS_NONFINITE``.
        gap_m: () float64 closest distance between the two observation rays (m), whatever
            the method; 0 for rays that intersect.
        angle_rad: () float64 angle between the two rays, in [0, pi].
    """

    p_cam0: Float[Array, " 3"]
    ok: Bool[Array, ""]
    status: Int[Array, ""]
    gap_m: Float[Array, ""]
    angle_rad: Float[Array, ""]


class RectifiedTriangulation(eqx.Module):
    """One point triangulated from a rectified pair (``triangulate_rectified``).

    Fields:
        p_rect0: (3,) float64 point in the left rectified camera's frame (m).
        ok: () bool, ``status == 0``.
        status: () int32 bit flags (``STATUS_PARALLEL``: ``|d_eff| <= min_disparity_px``;
            ``STATUS_BEHIND``: ``d_eff < -min_disparity_px``; ``STATUS_NONFINITE``).
        disparity_px: () float64 effective disparity
            ``d_eff = (x_l - c_left_x) - (x_r - c_right_x)`` (px).
        gap_m: () float64 vertical separation of the two rays at the point's depth (m),
            ``b |(y_l - c_left_y) - (y_r - c_right_y)| / d_eff``: 0 for a perfect row match.
    """

    p_rect0: Float[Array, " 3"]
    ok: Bool[Array, ""]
    status: Int[Array, ""]
    disparity_px: Float[Array, ""]
    gap_m: Float[Array, ""]


def _pose(camera0: CameraModel, camera1: CameraModel, rt_cam1_cam0) -> Float[Array, " 6"]:
    if rt_cam1_cam0 is not None:
        return jnp.asarray(rt_cam1_cam0, dtype=jnp.float64)
    return compose_rt(camera1.rt_cam_ref, invert_rt(camera0.rt_cam_ref))


def _finish(p, status, gap, angle, R10, t10, v0, v1c) -> Triangulation:
    z1 = (R10 @ p + t10)[2]
    behind = (p[2] <= 0) | (z1 <= 0) | (v0[2] <= 0) | (v1c[2] <= 0)
    status = status | jnp.where(behind, STATUS_BEHIND, 0)
    finite = jnp.all(jnp.isfinite(p)) & jnp.isfinite(gap) & jnp.isfinite(angle)
    status = status | jnp.where(finite, 0, STATUS_NONFINITE)
    p = jnp.where(finite, p, 0.0)
    gap = jnp.where(finite, gap, 0.0)
    angle = jnp.where(finite, angle, 0.0)
    status = status.astype(jnp.int32)
    return Triangulation(p, status == 0, status, gap, angle)


def _midpoint(v0, v1c, rt_cam1_cam0, min_angle_rad):
    """Midpoint geometry shared by both methods; returns (p, parallel, gap, angle, R10, t10)."""
    R10, t10 = R_from_r(rt_cam1_cam0[:3]), rt_cam1_cam0[3:]
    c1 = -R10.T @ t10  # camera-1 centre in camera 0
    u0 = v0 / jnp.linalg.norm(v0)
    u1 = R10.T @ v1c
    u1 = u1 / jnp.linalg.norm(u1)
    n = jnp.cross(u0, u1)
    nn = n @ n
    angle = jnp.arctan2(jnp.sqrt(nn), u0 @ u1)
    floor = jnp.sin(min_angle_rad) ** 2
    parallel = nn < floor
    nn_safe = jnp.maximum(nn, floor)
    # closest points s u0 and c1 + t u1 (cross-product form: no 1 - cos^2 cancellation)
    s = jnp.cross(c1, u1) @ n / nn_safe
    t = jnp.cross(c1, u0) @ n / nn_safe
    a, b = s * u0, c1 + t * u1
    gap_lines = jnp.abs(c1 @ n) / jnp.sqrt(jnp.where(parallel, 1.0, nn))
    gap_parallel = jnp.linalg.norm(c1 - (c1 @ u0) * u0)
    gap = jnp.where(parallel, gap_parallel, gap_lines)
    return 0.5 * (a + b), parallel, gap, angle, R10, t10


def midpoint_from_rays(
    v0_cam0: Float[ArrayLike, " 3"],
    v1_cam1: Float[ArrayLike, " 3"],
    rt_cam1_cam0: Float[ArrayLike, " 6"],
    *,
    min_angle_rad: float = MIN_ANGLE_RAD,
) -> Triangulation:
    """Midpoint of the shortest segment between two observation rays.

    SYNOPSIS
        r = midpoint_from_rays(v0_cam0, v1_cam1, rt_cam1_cam0); p = r.p_cam0  # check r.ok

    Args:
        v0_cam0: (3,) ray direction in camera 0's frame (any length, z > 0 in front).
        v1_cam1: (3,) ray direction in camera 1's frame.
        rt_cam1_cam0: (6,) ``rt`` (rad, m) mapping camera-0 points into camera 1.
        min_angle_rad: rays closer to parallel than this are flagged ``STATUS_PARALLEL``.

    Returns:
        ``Triangulation`` (float64; degenerate cases flagged as in the module docstring).
    """
    v0 = jnp.asarray(v0_cam0, dtype=jnp.float64)
    v1c = jnp.asarray(v1_cam1, dtype=jnp.float64)
    rt = jnp.asarray(rt_cam1_cam0, dtype=jnp.float64)
    p, parallel, gap, angle, R10, t10 = _midpoint(v0, v1c, rt, min_angle_rad)
    status = jnp.where(parallel, STATUS_PARALLEL, 0)
    return _finish(p, status, gap, angle, R10, t10, v0, v1c)


def dlt_from_rays(
    v0_cam0: Float[ArrayLike, " 3"],
    v1_cam1: Float[ArrayLike, " 3"],
    rt_cam1_cam0: Float[ArrayLike, " 6"],
    *,
    min_angle_rad: float = MIN_ANGLE_RAD,
) -> Triangulation:
    """Linear (DLT) triangulation of two rays: the equations of ``cv2.triangulatePoints``.

    With normalised coordinates ``(x, y) = (v_x / v_z, v_y / v_z)`` and ``P0 = [I | 0]``,
    ``P1 = [R_cam1_cam0 | t_cam1_cam0]``, the 4x4 system has rows ``x P[2] - P[0]`` and
    ``y P[2] - P[1]`` per camera (unweighted, as OpenCV builds it); the point is the right
    singular vector of the smallest singular value, dehomogenised. It minimises an algebraic,
    not a geometric, error (Hartley & Zisserman, Multiple View Geometry, 12.2).

    Args:
        v0_cam0, v1_cam1, rt_cam1_cam0, min_angle_rad: as in ``midpoint_from_rays``.

    Returns:
        ``Triangulation``; for parallel rays (flagged) ``p_cam0`` is the clamped midpoint.
    """
    v0 = jnp.asarray(v0_cam0, dtype=jnp.float64)
    v1c = jnp.asarray(v1_cam1, dtype=jnp.float64)
    rt = jnp.asarray(rt_cam1_cam0, dtype=jnp.float64)
    p_mid, parallel, gap, angle, R10, t10 = _midpoint(v0, v1c, rt, min_angle_rad)

    def rows(v, P):
        vz = jnp.where(jnp.abs(v[2]) > 1e-300, v[2], 1e-300)
        x, y = v[0] / vz, v[1] / vz
        return jnp.stack([x * P[2] - P[0], y * P[2] - P[1]])

    P0 = jnp.eye(3, 4)
    P1 = jnp.concatenate([R10, t10[:, None]], axis=1)
    A = jnp.concatenate([rows(v0, P0), rows(v1c, P1)])
    X = jnp.linalg.svd(A)[2][-1]
    w = jnp.where(jnp.abs(X[3]) > 1e-300, X[3], 1e-300)
    p = jnp.where(parallel, p_mid, X[:3] / w)
    status = jnp.where(parallel, STATUS_PARALLEL, 0)
    return _finish(p, status, gap, angle, R10, t10, v0, v1c)


def _rays(camera0, camera1, q0, q1, iterations):
    v0, _ = unproject(
        jnp.asarray(q0, dtype=jnp.float64),
        camera0.intrinsics,
        lensmodel=camera0.lensmodel,
        iterations=iterations,
    )
    v1, _ = unproject(
        jnp.asarray(q1, dtype=jnp.float64),
        camera1.intrinsics,
        lensmodel=camera1.lensmodel,
        iterations=iterations,
    )
    return v0, v1


def triangulate_midpoint(
    camera0: CameraModel,
    camera1: CameraModel,
    q0: Float[ArrayLike, " 2"],
    q1: Float[ArrayLike, " 2"],
    *,
    rt_cam1_cam0: Float[ArrayLike, " 6"] | None = None,
    min_angle_rad: float = MIN_ANGLE_RAD,
    iterations: int = 20,
) -> Triangulation:
    """Triangulate one pixel pair by the midpoint of the two observation rays.

    SYNOPSIS
        r = triangulate_midpoint(cam0, cam1, q0, q1)     # r.p_cam0 (m), r.ok
        rs = jax.vmap(lambda a, b: triangulate_midpoint(cam0, cam1, a, b))(Q0, Q1)

    Args:
        camera0, camera1: ``binjax.camera.CameraModel`` (any lens model; distortion is
            inverted by ``binjax.camera.unproject``).
        q0, q1: (2,) pixels in camera 0 / camera 1 (px, pixel-centre convention).
        rt_cam1_cam0: (6,) ``rt`` (rad, m) mapping camera-0 points into camera 1. Default:
            from the models, ``compose_rt(camera1.rt_cam_ref, invert_rt(camera0.rt_cam_ref))``
            (a rig stores ``rt_cam1_cam0`` in camera 1 and zeros in camera 0).
        min_angle_rad: parallel-ray threshold (see the module docstring).
        iterations: ``unproject``'s Gauss-Newton iterations.

    Returns:
        ``Triangulation`` with ``p_cam0`` in camera 0's frame (m, float64), ``ok``,
        ``status``, ``gap_m`` and ``angle_rad``.
    """
    v0, v1 = _rays(camera0, camera1, q0, q1, iterations)
    rt = _pose(camera0, camera1, rt_cam1_cam0)
    return midpoint_from_rays(v0, v1, rt, min_angle_rad=min_angle_rad)


def triangulate_dlt(
    camera0: CameraModel,
    camera1: CameraModel,
    q0: Float[ArrayLike, " 2"],
    q1: Float[ArrayLike, " 2"],
    *,
    rt_cam1_cam0: Float[ArrayLike, " 6"] | None = None,
    min_angle_rad: float = MIN_ANGLE_RAD,
    iterations: int = 20,
) -> Triangulation:
    """Triangulate one pixel pair with the linear (DLT) method of ``cv2.triangulatePoints``.

    The pixels are undistorted to normalised coordinates with ``binjax.camera.unproject``,
    then solved as ``dlt_from_rays``: the same result as ``cv2.triangulatePoints`` with
    ``P0 = [I | 0]``, ``P1 = [R | t]`` on ``cv2.undistortPoints`` output.

    Args:
        camera0, camera1, q0, q1, rt_cam1_cam0, min_angle_rad, iterations: as in
            ``triangulate_midpoint``.

    Returns:
        ``Triangulation`` (``p_cam0`` in camera 0's frame, m, float64).
    """
    v0, v1 = _rays(camera0, camera1, q0, q1, iterations)
    rt = _pose(camera0, camera1, rt_cam1_cam0)
    return dlt_from_rays(v0, v1, rt, min_angle_rad=min_angle_rad)


def depth_from_disparity(
    d: Float[ArrayLike, "*batch"],
    f: Float[ArrayLike, ""],
    baseline: Float[ArrayLike, ""],
    *,
    doffs_px: float = 0.0,
) -> Float[Array, "*batch"]:
    """Depth of a rectified pair, ``z = f b / (d + doffs)``, elementwise (any shape).

    Args:
        d: disparity ``x_left - x_right`` (px), any shape.
        f: rectified focal length (px).
        baseline: distance between the rectified camera centres (m).
        doffs_px: ``c_right_x - c_left_x`` (px, Middlebury's ``doffs``); 0 when both
            rectified cameras share a principal point (OpenCV's ``CALIB_ZERO_DISPARITY``).

    Returns:
        z (m, along the rectified optical axis), float64, shape of ``d``. Where
        ``d + doffs <= 0`` (no valid depth) z is 0, never inf or NaN.
    """
    de = jnp.asarray(d, dtype=jnp.float64) + doffs_px
    valid = de > 0
    return jnp.where(valid, f * baseline / jnp.where(valid, de, 1.0), 0.0)


def disparity_from_depth(
    z: Float[ArrayLike, "*batch"],
    f: Float[ArrayLike, ""],
    baseline: Float[ArrayLike, ""],
    *,
    doffs_px: float = 0.0,
) -> Float[Array, "*batch"]:
    """Disparity of a rectified pair, ``d = f b / z - doffs``, elementwise; inverse of the above.

    Args:
        z: depth (m) along the rectified optical axis, any shape.
        f, baseline, doffs_px: as in ``depth_from_disparity``.

    Returns:
        d (px), float64, shape of ``z``; 0 where ``z <= 0`` (no valid disparity).
    """
    z = jnp.asarray(z, dtype=jnp.float64)
    valid = z > 0
    return jnp.where(valid, f * baseline / jnp.where(valid, z, 1.0) - doffs_px, 0.0)


def triangulate_rectified(
    q_left: Float[ArrayLike, " 2"],
    q_right: Float[ArrayLike, " 2"],
    f: Float[ArrayLike, ""],
    baseline: Float[ArrayLike, ""],
    c_left: Float[ArrayLike, " 2"],
    c_right: Float[ArrayLike, " 2"],
    *,
    min_disparity_px: float = MIN_DISPARITY_PX,
) -> RectifiedTriangulation:
    """Triangulate one pixel pair of a rectified pinhole pair (paper 002, Eq. 1).

    With ``d_eff = (x_l - c_left_x) - (x_r - c_right_x)`` (``= x_l - x_r`` when the two
    principal points coincide) and ``y_m`` the mean of the two rows' offsets from their
    principal points:

        z = f b / d_eff,  x = b (x_l - c_left_x) / d_eff,  y = b y_m / d_eff

    in the LEFT rectified frame. Eq. 1 written with the right pixel,
    ``x_s = b (x_r - c_x) / d``, is the same point in the RIGHT rectified frame:
    ``x_s = x - b`` (same y, z when the rows match).

    Args:
        q_left, q_right: (2,) rectified pixels (px); camera 1 sits at ``+baseline`` along the
            rectified x axis, so valid pairs have ``d_eff > 0``.
        f: rectified focal length (px, fx = fy).
        baseline: (m), > 0.
        c_left, c_right: (2,) principal points of the two rectified cameras (px).
        min_disparity_px: ``|d_eff|`` at or below this is flagged ``STATUS_PARALLEL``.

    Returns:
        ``RectifiedTriangulation``: ``p_rect0`` (m, float64, left rectified frame) and the
        flags of the module docstring's rule (``d_eff <= 0`` is never ``ok``).
    """
    ql = jnp.asarray(q_left, dtype=jnp.float64)
    qr = jnp.asarray(q_right, dtype=jnp.float64)
    cl = jnp.asarray(c_left, dtype=jnp.float64)
    cr = jnp.asarray(c_right, dtype=jnp.float64)
    ul, ur = ql - cl, qr - cr
    d = ul[0] - ur[0]
    parallel = jnp.abs(d) <= min_disparity_px
    behind = d < -min_disparity_px
    d_safe = jnp.where(parallel, min_disparity_px, d)
    ym = 0.5 * (ul[1] + ur[1])
    p = baseline * jnp.stack([ul[0], ym, f]) / d_safe
    gap = jnp.abs(baseline * (ul[1] - ur[1]) / d_safe)
    status = jnp.where(parallel, STATUS_PARALLEL, 0) | jnp.where(behind, STATUS_BEHIND, 0)
    finite = jnp.all(jnp.isfinite(p)) & jnp.isfinite(gap)
    status = (status | jnp.where(finite, 0, STATUS_NONFINITE)).astype(jnp.int32)
    p = jnp.where(finite, p, 0.0)
    gap = jnp.where(finite, gap, 0.0)
    d = jnp.where(jnp.isfinite(d), d, 0.0)
    return RectifiedTriangulation(p, status == 0, status, d, gap)
