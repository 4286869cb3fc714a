import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ..base import check_lensmodel, num_intrinsics


class CameraModel(eqx.Module):
    """One calibrated camera: lens model, intrinsics, image size and its pose in a reference frame.

    Fields:
        lensmodel: binjax lens-model name (static), e.g. ``"opencv5"``.
        intrinsics: ``[fx, fy, cx, cy, *distortion]``, float64, length ``num_intrinsics``.
        imagersize: ``(width, height)`` in pixels (static).
        rt_cam_ref: ``rt`` (rad, m) mapping reference-frame points into this camera,
            ``p_cam = R p_ref + t`` (mrcal's ``rt_cam_ref``). For a rig, the reference is
            camera 0, so camera 0 has zeros and camera 1 holds ``rt_cam1_cam0``.
    """

    lensmodel: str = eqx.field(static=True)
    intrinsics: Float[Array, " n"]
    imagersize: tuple[int, int] = eqx.field(static=True)
    rt_cam_ref: Float[Array, " 6"]

    def __init__(self, lensmodel, intrinsics, imagersize, rt_cam_ref=None):
        self.lensmodel = check_lensmodel(lensmodel)
        intrinsics = jnp.asarray(intrinsics, dtype=jnp.float64)
        if intrinsics.shape != (num_intrinsics(lensmodel),):
            raise ValueError(
                f"{lensmodel} takes {num_intrinsics(lensmodel)} intrinsics"
                f" [fx, fy, cx, cy, *distortion]; got shape {intrinsics.shape}"
            )
        self.intrinsics = intrinsics
        self.imagersize = (int(imagersize[0]), int(imagersize[1]))
        self.rt_cam_ref = (
            jnp.zeros(6) if rt_cam_ref is None else jnp.asarray(rt_cam_ref, dtype=jnp.float64)
        )

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix (numpy float64)."""
        fx, fy, cx, cy = np.asarray(self.intrinsics[:4])
        return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])

    @property
    def distortion(self) -> np.ndarray:
        """Distortion coefficients in OpenCV's order (numpy float64)."""
        return np.asarray(self.intrinsics[4:])
