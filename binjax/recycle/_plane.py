"""binjax's better position for paper 003's flat objects, and the pairing of an object's two
blobs (numpy + OpenCV on the host, ``binjax.camera`` for the lens).

- ``pinhole_pixels``: distorted pixels -> the pinhole image of the same rays (the pixels
  ``centroid_stereo``'s pinhole P expects).
- ``fundamental_matrix`` / ``pair_objects``: the left / right blobs of one object, by the
  epipolar line (the paper's "without matching" locates from centroids; with several objects
  in a frame the blobs still have to be paired).
- ``plane_centroid_stereo``: the top face's centroid on the horizontal plane where both
  cameras' outlines agree: exact under perspective and distortion for a flat face, where an
  image centroid is biased (a toed-in camera moves it by a fraction of a pixel; at a 130 px
  disparity that is several mm of height).
- ``yaw_on_plane``: an image direction (``hough_orientation``) as a yaw on that plane.

Cameras are ``binjax.camera.CameraModel`` whose ``rt_cam_ref`` maps the reference (robot base)
frame into the camera; the plane is ``z = Z`` of that frame (z up). Metres, radians, pixels
with (0, 0) the centre of the top-left pixel.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ..base import T_from_rt, invert_T
from ..camera import CameraModel, unproject
from ..vision import (
    fundamental_from_projections,
    outline_px,
    pair_by_epipolar,
    plane_centroid_from_rays,
)
from ._position import projection_matrix


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _normalised_jit(q, intrinsics, *, lensmodel):
    v, _ = unproject(q, intrinsics, lensmodel=lensmodel)
    return v / v[..., 2:3]


def _normalised(cam: CameraModel, q) -> np.ndarray:
    """(n, 3) rays ``(x / z, y / z, 1)`` of (n, 2) distorted pixels, camera frame (rows
    padded to a power of 2 >= 8 for the unprojection, so similar counts share a program)."""
    q = np.asarray(q, np.float64).reshape(-1, 2)
    n = max(8, 1 << int(np.ceil(np.log2(max(len(q), 1)))))
    pad = np.zeros((n, 2))
    pad[: len(q)] = q
    m = _normalised_jit(jnp.asarray(pad), cam.intrinsics, lensmodel=cam.lensmodel)
    return np.asarray(m)[: len(q)]


def pinhole_pixels(cam: CameraModel, q) -> np.ndarray:
    """Distorted pixels -> the pinhole image of the same rays.

    Args:
        cam: the camera (its lens model and intrinsics). q: (..., 2) px, float64.

    Returns:
        (..., 2) float64 px: ``K (x / z, y / z)`` of each pixel's undistorted ray.
    """
    q = np.asarray(q, np.float64)
    m = _normalised(cam, q)
    K = np.asarray(cam.intrinsics, np.float64)
    return np.stack([K[0] * m[:, 0] + K[2], K[1] * m[:, 1] + K[3]], -1).reshape(q.shape)


def _pose(cam: CameraModel):
    """(camera centre (3,), R_ref_cam (3, 3)) in the reference frame."""
    T = invert_T(T_from_rt(cam.rt_cam_ref))
    return T[:3, 3], T[:3, :3]


def fundamental_matrix(cams) -> np.ndarray:
    """F of two pinhole cameras (``rt_cam_ref`` in one frame): ``x_r^T F x_l = 0``."""
    return fundamental_from_projections(*(np.asarray(projection_matrix(c)) for c in cams))


def pair_objects(om_l, om_r, cams, F) -> list[tuple[int, int]]:
    """Pair the objects of the left and right images (``ObjectMasks`` of ``object_masks``).

    Args:
        om_l, om_r: the two images' ObjectMasks. cams: (left, right) CameraModel.
        F: (3, 3) ``fundamental_matrix(cams)``.

    Returns:
        list of (left label, right label), labels from 1 (``ObjectMasks.labels``): each left
        blob takes the nearest unused right blob within 15 px of its epipolar line (pinhole
        centroids) whose area is within a factor of 2; a left blob without one is left out.
    """

    cl = pinhole_pixels(cams[0], np.asarray(om_l.centroids)) if om_l.n else np.zeros((0, 2))
    cr = pinhole_pixels(cams[1], np.asarray(om_r.centroids)) if om_r.n else np.zeros((0, 2))
    return pair_by_epipolar(cl, cr, om_l.areas, om_r.areas, F)


def plane_centroid_stereo(cams, masks, *, offsets=((0, 0), (0, 0))) -> np.ndarray:
    """binjax's position of a flat object's top face: the height Z (base frame) at which both
    cameras' outlines, back-projected onto the horizontal plane z = Z, enclose regions with
    the same centroid (``binjax.vision.plane_centroid_from_rays``: Z in closed form).

    Each outline pixel's ray (distortion inverted by ``unproject``) meets the plane; the cut
    outline's area centroid is the top face's whatever the camera's tilt and distortion (an
    image centroid is biased by perspective: 0.3-0.6 px in the toed-in camera, 3-10 mm in Z
    at this rig's 130 px disparity). The faces are assumed horizontal (flat on a level belt).

    Args:
        cams: (left, right) CameraModel, ``rt_cam_ref`` in the base frame.
        masks: (left, right) bool masks of the object, whole images or crops.
        offsets: (x, y) px of each mask's (0, 0) in its image (a crop's corner).

    Returns:
        (3,) float64 base-frame point (m): the mean of the two plane centroids at Z; NaN
        where the two outlines have no parallax along the baseline (no height follows).
    """
    rays = []
    for cam, m, o in zip(cams, masks, offsets, strict=True):
        C, R = _pose(cam)
        rays.append((C, _normalised(cam, outline_px(m, offset=o)) @ R.T))
    return plane_centroid_from_rays(rays)


def yaw_on_plane(cam: CameraModel, c_px, theta, z_base) -> float:
    """An image direction as a yaw on the horizontal plane.

    Args:
        cam: the camera. c_px: (2,) the (distorted) pixel the line passes through.
        theta: the line's direction in the image (rad, from image x toward image y, as
            ``hough_orientation``). z_base: the plane's height (m, reference frame).

    Returns:
        the line's yaw on the plane z = ``z_base`` (rad, atan2 of its reference-frame y and
        x components; a line's yaw is defined modulo pi).
    """
    d = np.array([np.cos(theta), np.sin(theta)])
    C, R = _pose(cam)
    rays = _normalised(cam, np.stack([c_px - 10.0 * d, c_px + 10.0 * d])) @ R.T
    p = C + ((z_base - C[2]) / rays[:, 2])[:, None] * rays
    return float(np.arctan2(*(p[1] - p[0])[[1, 0]]))
