"""Pre-processing of papers 000 / 001: resize (640 x 480 -> 128 x 96), the Gaussian blur and the
masked Gaussian.

The Gaussian's taps come two ways: ``gaussian_kernel`` (numpy, a Python sigma, OpenCV's
``getGaussianKernel``) and ``gaussian_taps`` (the same formula in jnp, sigma a JAX value:
jit / grad in sigma). ``gaussian_blur`` takes either sigma: a Python number gives OpenCV's
blur with ``gaussian_kernel``'s taps, a JAX array (traced or not) ``gaussian_taps``' (equal
to about 1e-16), so a blur's width can be fitted by gradient.
"""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Real, UInt8

from ..errors import InputError


def _factors(shape, size) -> tuple[int, int]:
    h, w = int(shape[0]), int(shape[1])
    out_w, out_h = int(size[0]), int(size[1])
    if out_w <= 0 or out_h <= 0 or w % out_w or h % out_h:
        raise InputError(
            f"resize_area: the image ({w} x {h}) must be an integer multiple of the output size"
            f" ({out_w} x {out_h}), e.g. 640 x 480 -> 128 x 96; crop or pad the image first"
        )
    return h // out_h, w // out_w


def resize_area(
    img: ArrayLike, *, size: tuple[int, int] = (128, 96)
) -> Array | np.ndarray:  # numpy in, numpy out
    """Integer-factor decimation by block means, as ``cv2.resize(img, size, interpolation=
    cv2.INTER_AREA)`` (an exact 5x decimation is a plain 5 x 5 block mean).

    Pixel (u, v) of the output covers input pixels ``[f u, f u + f) x [f v, f v + f)``; in
    the pixel-centre convention its centre is input pixel ``((u + 0.5) f - 0.5, ...)``.

    Args:
        img: (H, W) uint8 or float image; H and W integer multiples of the output size.
        size: output ``(width, height)`` (OpenCV's order), default the papers' 128 x 96.

    Returns:
        (height, width): for uint8 input the uint8 means rounded as OpenCV rounds them
        (nearest, ties to even; ties half up for a 2 x 2 block, OpenCV's fast path; odd
        block areas such as the papers' 5 x 5 have no ties), else float64 means.
        jit / vmap.
    """
    if getattr(img, "ndim", 0) != 2:
        raise InputError(f"resize_area: expected one (H, W) image, got shape {img.shape}")
    fy, fx = _factors(img.shape, size)
    out_w, out_h = int(size[0]), int(size[1])
    if np.dtype(img.dtype) == np.uint8:
        block = img.astype(jnp.int32).reshape(out_h, fy, out_w, fx).sum(axis=(1, 3))
        area = fy * fx
        if (fy, fx) == (2, 2):  # OpenCV's 2 x 2 fast path rounds half up: (sum + 2) >> 2
            return ((block + 2) // 4).astype(jnp.uint8)
        # otherwise saturate_cast(sum * (1 / area)): nearest, ties to even (cvRound)
        q, r = block // area, block % area
        up = (2 * r > area) | ((2 * r == area) & (q % 2 == 1))
        return (q + up.astype(q.dtype)).astype(jnp.uint8)
    block = img.astype(jnp.float64).reshape(out_h, fy, out_w, fx).sum(axis=(1, 3))
    return block * (1.0 / (fy * fx))


def gaussian_kernel(ksize: int, sigma: float) -> np.ndarray:
    """1-D Gaussian taps as ``cv2.getGaussianKernel(ksize, sigma, cv2.CV_64F)`` (sigma > 0).

    Returns:
        (ksize,) float64 numpy array summing to 1.
    """
    if ksize < 1 or ksize % 2 == 0 or not sigma > 0:
        raise InputError(
            f"Gaussian filter: ksize must be odd and positive and sigma > 0 px,"
            f" got ksize={ksize}, sigma={sigma}"
        )
    x = np.arange(ksize, dtype=np.float64) - (ksize - 1) * 0.5
    taps = np.exp((-0.5 / (sigma * sigma)) * x * x)
    return taps * (1.0 / taps.sum())


def gaussian_taps(sigma: Float[ArrayLike, ""], *, ksize: int = 5) -> Float[Array, " ksize"]:
    """1-D Gaussian taps whose weights depend on a JAX ``sigma``: ``gaussian_kernel``'s
    formula (``exp(-x^2 / (2 sigma^2))`` at ``x = -(ksize - 1) / 2 .. (ksize - 1) / 2`` px,
    normalised to sum 1) in jnp, so ``sigma`` may be traced.

    Args:
        sigma: () standard deviation (px), > 0 (not checked when traced). Python numbers are
            accepted (and checked); ``gaussian_kernel`` is OpenCV's taps for those.
        ksize: odd kernel size (px), static.

    Returns:
        (ksize,) float64 summing to 1 (equal to ``gaussian_kernel(ksize, sigma)`` to about
        1e-16). jit / vmap / grad in sigma.
    """
    if ksize < 1 or ksize % 2 == 0:
        raise InputError(f"Gaussian filter: ksize must be odd and positive, got ksize={ksize}")
    if isinstance(sigma, int | float) and not sigma > 0:
        raise InputError(f"Gaussian filter: sigma must be > 0 px, got sigma={sigma}")
    x = jnp.arange(ksize, dtype=jnp.float64) - (ksize - 1) * 0.5
    taps = jnp.exp((-0.5 / (sigma * sigma)) * x * x)
    return taps * (1.0 / jnp.sum(taps))


_BORDERS = {"reflect101": "reflect", "replicate": "edge"}  # OpenCV's name -> jnp.pad's


def gaussian_blur(
    img: Real[ArrayLike, "H W *C"],
    *,
    ksize: int = 5,
    sigma: float | Float[ArrayLike, ""] = 1.0,
    border: str = "reflect101",
    dtype=jnp.float64,
) -> Float[Array, "H W *C"]:
    """Separable Gaussian blur, as ``cv2.GaussianBlur(img.astype(np.float64), (ksize, ksize),
    sigma)`` (rows filtered, then columns): binjax's one plain Gaussian blur (the synthetic
    sensor blurs with it too, the soft-segment experiment fits its sigma by gradient).

    Args:
        img: (H, W) or (H, W, C) image, any real dtype (each channel blurred on its own);
            H, W >= ksize // 2 + 1 for ``reflect101``.
        ksize: odd kernel size (px), static; the support stays ``ksize`` for any sigma.
        sigma: standard deviation (px), > 0. A Python (or NumPy) number: the taps are
            ``gaussian_kernel(ksize, sigma)``, OpenCV's. A () JAX array, traced or not (e.g.
            a parameter under ``jax.grad``): the taps are ``gaussian_taps(sigma,
            ksize=ksize)`` (the same formula in jnp; equal to about 1e-16), and the blur is
            differentiable in sigma.
        border: ``"reflect101"`` (OpenCV's default ``BORDER_REFLECT_101``) or
            ``"replicate"`` (``BORDER_REPLICATE``: the edge pixels repeated).
        dtype: the dtype computed in and returned: float64 (default) or float32.

    Returns:
        (H, W[, C]) in ``dtype``. jit / vmap; grad in the pixels, and in sigma where sigma
        is a JAX array.
    """
    if border not in _BORDERS:
        raise InputError(
            f"Gaussian filter: border must be one of {sorted(_BORDERS)}, got {border!r}"
        )
    if isinstance(sigma, jax.Array):  # a JAX value, tracers included: gaussian_taps
        taps = gaussian_taps(sigma, ksize=ksize).astype(dtype)
    else:
        taps = jnp.asarray(gaussian_kernel(ksize, sigma), dtype)
    r = ksize // 2
    h, w = img.shape[:2]
    if border == "reflect101" and (r >= h or r >= w):
        raise InputError(f"Gaussian filter: image {w} x {h} is smaller than the kernel {ksize}")
    x = img.astype(dtype)
    pad = jnp.pad(x, ((r, r), (r, r)) + ((0, 0),) * (x.ndim - 2), mode=_BORDERS[border])

    def plane(a):  # (H + 2r, W + 2r) -> (H, W): rows, then columns
        rows = jax.vmap(lambda row: jnp.convolve(row, taps, mode="valid"))(a)
        return jax.vmap(lambda col: jnp.convolve(col, taps, mode="valid"), in_axes=1, out_axes=1)(
            rows
        )

    if x.ndim == 2:
        return plane(pad)
    flat = pad.reshape(*pad.shape[:2], -1)
    out = jax.vmap(plane, in_axes=2, out_axes=2)(flat)
    return out.reshape(h, w, *x.shape[2:])


def masked_gaussian(
    img: ArrayLike, mask: Bool[ArrayLike, "H W"], *, ksize: int = 5, sigma: float = 1.0
) -> Float[Array, "H W"]:
    """Paper 001's masked regional filter: the Gaussian-filtered value where ``mask`` is 1 and
    the original value elsewhere (MATLAB ``roifilt2``; here ``cv2.GaussianBlur`` + ``np.where``).

    Args:
        img: (H, W) image (uint8 or float).
        mask: (H, W) bool, same size as the image.
        ksize, sigma: Gaussian kernel size (odd, px) and standard deviation (px).

    Returns:
        (H, W) float64. jit / vmap.
    """
    if tuple(mask.shape) != tuple(img.shape):
        raise InputError(
            f"masked_gaussian: the mask {tuple(mask.shape)} must be the image's size"
            f" {tuple(img.shape)}"
        )
    return jnp.where(mask, gaussian_blur(img, ksize=ksize, sigma=sigma), img.astype(jnp.float64))


def above_mean_mask(img: UInt8[ArrayLike, "H W"]) -> Bool[Array, "H W"]:
    """Mask of the pixels brighter than the image mean (the objects against a darker bin).

    Compared in integers (``g * H * W > sum``), so it is exact and matches numpy.

    Args:
        img: (H, W) uint8.

    Returns:
        (H, W) bool. jit / vmap.
    """
    n = img.shape[0] * img.shape[1]
    total = jnp.sum(img.astype(jnp.int64))
    return img.astype(jnp.int64) * n > total


def to_gray_levels(img: Float[ArrayLike, "H W"]) -> UInt8[Array, "H W"]:
    """Round a float image to uint8 gray levels (half to even, as ``np.rint``), clipped to 0..255.

    Returns:
        (H, W) uint8. jit / vmap.
    """
    return jnp.clip(jnp.round(img), 0, 255).astype(jnp.uint8)
