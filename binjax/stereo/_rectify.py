"""Rectification of a calibrated stereo pair, OpenCV's ``stereoRectify`` convention, in JAX.

The rotations are Bouguet's, as ``cv2.stereoRectify`` computes them: each camera is turned
by half of the relative rotation, then both by the smallest rotation that takes the
baseline onto the rectified x axis (y for a vertical rig). The rectified cameras are pinhole
with ``fx = fy`` = the mean of the two cameras' fy (fx for a vertical rig) and principal
points chosen, as OpenCV does, so that the centre of the four undistorted and rotated image
corners lands in the image centre; with ``zero_disparity`` (OpenCV's default
``CALIB_ZERO_DISPARITY``) both share one principal point. This is OpenCV's default
``alpha = -1`` (no extra scaling) and ``newImageSize = imageSize``.

mrcal's ``rectified_system`` chooses the same x axis (the baseline) but a different rotation
about it (its z is the mean optical axis orthogonalised against the baseline), so rows of the
two rectifications differ by one constant rotation of the epipolar planes; ranges and
epipolar-plane membership agree.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from ..camera import CameraModel, project, unproject
from ..lie import R_from_r, compose_rt, r_from_R
from ._triangulate import _pose


class RectifiedPair(eqx.Module):
    """A rectified stereo pair; field names use binjax's camera indices 0 / 1.

    Fields:
        R_rect0_cam0: (3, 3) rotation from camera 0 to rectified camera 0 (OpenCV's R1).
        R_rect1_cam1: (3, 3) rotation from camera 1 to rectified camera 1 (OpenCV's R2).
            Both rectified frames have the same orientation.
        P0: (3, 4) projection matrix of rectified camera 0 (OpenCV's P1), px.
        P1: (3, 4) of rectified camera 1 (OpenCV's P2); ``P1[0, 3] = -f * baseline_m``
            (``P1[1, 3]`` for a vertical rig).
        Q: (4, 4) disparity-to-depth matrix as OpenCV's (``cv2.reprojectImageTo3D``).
        baseline_m: () signed position (m) of rectified camera 1's centre along the rectified
            x axis (y if vertical) of rectified camera 0: > 0 for the usual rig with camera 1
            on the right (below), where ``d = x_0 - x_1 > 0``.
        vertical: () bool, True when the baseline is mostly along camera y (rows are then
            epipolar columns, as in OpenCV).
        camera0, camera1: the rectified cameras as ``CameraModel("pinhole", [f, f, cx, cy],
            imagersize, rt_cam_ref)``; ``rt_cam_ref`` maps the original models' reference
            frame into each rectified camera, so ``binjax.camera`` / ``binjax.stereo``
            functions apply to rectified pixels directly.
    """

    R_rect0_cam0: Float[Array, "3 3"]
    R_rect1_cam1: Float[Array, "3 3"]
    P0: Float[Array, "3 4"]
    P1: Float[Array, "3 4"]
    Q: Float[Array, "4 4"]
    baseline_m: Float[Array, ""]
    vertical: Bool[Array, ""]
    camera0: CameraModel
    camera1: CameraModel


def rectify(
    camera0: CameraModel,
    camera1: CameraModel,
    *,
    rt_cam1_cam0: Float[ArrayLike, " 6"] | None = None,
    zero_disparity: bool = True,
    iterations: int = 20,
) -> RectifiedPair:
    """Rectify a calibrated pair as ``cv2.stereoRectify`` does (alpha = -1, same image size).

    SYNOPSIS
        rect = rectify(cam0, cam1)                       # rt_cam1_cam0 from the models
        maps = rectification_maps(cam0, cam1, rect)      # for cv2.remap
        qr0 = rectify_points(q0, cam0, rect, index=0)
        f, c0, c1 = rect.camera0.intrinsics[0], rect.camera0.intrinsics[2:4], ...

    Args:
        camera0, camera1: the calibrated cameras (any binjax lens model; OpenCV's own
            function takes only the OpenCV family). The rectified image size is
            ``camera0.imagersize`` (OpenCV takes one ``imageSize`` for both).
        rt_cam1_cam0: (6,) ``rt`` (rad, m) mapping camera-0 points into camera 1 (OpenCV's
            stereo ``R, T``). Default: from the models' ``rt_cam_ref``.
        zero_disparity: both rectified cameras share one principal point (OpenCV's
            ``CALIB_ZERO_DISPARITY``, its default); otherwise only the rows (columns for a
            vertical rig) are shared and ``doffs`` is non-zero.
        iterations: ``unproject``'s iterations for the image corners.

    Returns:
        ``RectifiedPair`` (float64). Precondition: a non-zero baseline.
    """
    rt = _pose(camera0, camera1, rt_cam1_cam0)
    R = R_from_r(rt[:3])
    T = rt[3:]
    r_r = R_from_r(-0.5 * r_from_R(R))
    t = r_r @ T
    vertical = ~(jnp.abs(t[0]) > jnp.abs(t[1]))
    c = jnp.where(vertical, t[1], t[0])
    sgn = jnp.where(c > 0, 1.0, -1.0)
    zero = jnp.zeros_like(sgn)
    uu = jnp.where(vertical, jnp.stack([zero, sgn, zero]), jnp.stack([sgn, zero, zero]))
    ww = jnp.cross(t, uu)
    nw = jnp.linalg.norm(ww)
    ang = jnp.arccos(jnp.clip(jnp.abs(c) / jnp.linalg.norm(t), 0.0, 1.0))
    ww = jnp.where(nw > 0, ww * ang / jnp.where(nw > 0, nw, 1.0), 0.0)
    wR = R_from_r(ww)
    R1 = wR @ r_r.T
    R2 = wR @ r_r
    t_rect = R2 @ T
    t_idx = jnp.where(vertical, t_rect[1], t_rect[0])

    def focal(cam):
        return jnp.where(vertical, cam.intrinsics[0], cam.intrinsics[1])

    fc = 0.5 * (focal(camera0) + focal(camera1))
    W, H = camera0.imagersize
    corners = jnp.array([[0.0, 0.0], [W - 1.0, 0.0], [0.0, H - 1.0], [W - 1.0, H - 1.0]])
    centre = jnp.array([(W - 1.0) / 2, (H - 1.0) / 2])

    def principal(cam, Rk):
        v, _ = unproject(corners, cam.intrinsics, lensmodel=cam.lensmodel, iterations=iterations)
        vr = v @ Rk.T
        return centre - jnp.mean(fc * vr[:, :2] / vr[:, 2:], axis=0)

    cc0, cc1 = principal(camera0, R1), principal(camera1, R2)
    avg = 0.5 * (cc0 + cc1)
    if zero_disparity:
        cc0 = cc1 = avg
    else:
        cc0 = jnp.where(vertical, jnp.stack([avg[0], cc0[1]]), jnp.stack([cc0[0], avg[1]]))
        cc1 = jnp.where(vertical, jnp.stack([avg[0], cc1[1]]), jnp.stack([cc1[0], avg[1]]))

    def pmat(cc, tx):
        K = jnp.array([[fc, 0.0, cc[0]], [0.0, fc, cc[1]], [0.0, 0.0, 1.0]])
        return jnp.concatenate([K, tx[:, None]], axis=1)

    z3 = jnp.zeros(3)
    P0 = pmat(cc0, z3)
    col = jnp.where(vertical, jnp.array([0.0, 1.0, 0.0]), jnp.array([1.0, 0.0, 0.0]))
    P1 = pmat(cc1, col * t_idx * fc)
    dc = jnp.where(vertical, cc0[1] - cc1[1], cc0[0] - cc1[0])
    Q = jnp.array(
        [
            [1.0, 0.0, 0.0, -cc0[0]],
            [0.0, 1.0, 0.0, -cc0[1]],
            [0.0, 0.0, 0.0, fc],
            [0.0, 0.0, -1.0 / t_idx, dc / t_idx],
        ]
    )
    rt_rect0_ref = compose_rt(jnp.concatenate([r_from_R(R1), z3]), camera0.rt_cam_ref)
    rt_cam1_ref = compose_rt(rt, camera0.rt_cam_ref)
    rt_rect1_ref = compose_rt(jnp.concatenate([r_from_R(R2), z3]), rt_cam1_ref)
    size = (W, H)
    rect0 = CameraModel("pinhole", jnp.stack([fc, fc, cc0[0], cc0[1]]), size, rt_rect0_ref)
    rect1 = CameraModel("pinhole", jnp.stack([fc, fc, cc1[0], cc1[1]]), size, rt_rect1_ref)
    return RectifiedPair(R1, R2, P0, P1, Q, -t_idx, vertical, rect0, rect1)


def _pick(rectified: RectifiedPair, index: int):
    if index == 0:
        return rectified.R_rect0_cam0, rectified.camera0
    if index == 1:
        return rectified.R_rect1_cam1, rectified.camera1
    raise ValueError(f"index must be 0 or 1 (the camera of the pair), got {index!r}")


def rectify_points(
    q: Float[ArrayLike, "*batch 2"],
    camera: CameraModel,
    rectified: RectifiedPair,
    *,
    index: int,
    iterations: int = 20,
) -> Float[Array, "*batch 2"]:
    """Original pixels of camera ``index`` to pixels of its rectified image.

    The same map as ``cv2.undistortPoints(q, K, D, R=R_k, P=P_k)``: unproject (distortion
    inverted), rotate into the rectified frame, project with the rectified pinhole camera.

    Args:
        q: pixels of the original image (px), shape (..., 2).
        camera: the original camera ``index`` (as given to ``rectify``).
        rectified: ``rectify``'s result.
        index: 0 or 1 (static).
        iterations: ``unproject``'s iterations.

    Returns:
        rectified pixels (px, float64), shape (..., 2).
    """
    Rk, rect = _pick(rectified, index)
    v, _ = unproject(
        jnp.asarray(q, dtype=jnp.float64),
        camera.intrinsics,
        lensmodel=camera.lensmodel,
        iterations=iterations,
    )
    return project(v @ Rk.T, rect.intrinsics, lensmodel="pinhole")


def unrectify_points(
    q_rect: Float[ArrayLike, "*batch 2"],
    camera: CameraModel,
    rectified: RectifiedPair,
    *,
    index: int,
) -> Float[Array, "*batch 2"]:
    """Rectified pixels of camera ``index`` back to its original (distorted) image pixels.

    Args:
        q_rect: rectified pixels (px), shape (..., 2).
        camera, rectified, index: as in ``rectify_points``.

    Returns:
        original pixels (px, float64), shape (..., 2); the inverse of ``rectify_points``.
    """
    Rk, rect = _pick(rectified, index)
    v, _ = unproject(jnp.asarray(q_rect, dtype=jnp.float64), rect.intrinsics, lensmodel="pinhole")
    return project(v @ Rk, camera.intrinsics, lensmodel=camera.lensmodel)


def rectification_maps(
    camera0: CameraModel, camera1: CameraModel, rectified: RectifiedPair
) -> tuple[tuple[Float[Array, "H W"], Float[Array, "H W"]], ...]:
    """``cv2.remap`` maps of both cameras, as ``cv2.initUndistortRectifyMap(..., CV_32FC1)``.

    SYNOPSIS
        (m0x, m0y), (m1x, m1y) = rectification_maps(cam0, cam1, rect)
        left_rect = cv2.remap(left, np.asarray(m0x), np.asarray(m0y), cv2.INTER_LINEAR)

    Args:
        camera0, camera1: the original cameras.
        rectified: ``rectify``'s result.

    Returns:
        ``((map0_x, map0_y), (map1_x, map1_y))``: float32 arrays of shape (H, W) of the
        rectified image, holding the original image's pixel (px) sampled at each rectified
        pixel (pixel-centre convention, as ``cv2.remap`` reads them).
    """
    W, H = rectified.camera0.imagersize
    xs, ys = jnp.meshgrid(jnp.arange(W, dtype=jnp.float64), jnp.arange(H, dtype=jnp.float64))
    grid = jnp.stack([xs, ys], axis=-1)
    out = []
    for k, cam in enumerate((camera0, camera1)):
        q = unrectify_points(grid, cam, rectified, index=k).astype(jnp.float32)
        out.append((q[..., 0], q[..., 1]))
    return tuple(out)
