"""binjax.segment against plain-numpy transcriptions of the papers and OpenCV on the same input."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax import segment as S
from binjax.errors import InputError


def drawn_scene(seed: int, *, h: int = 480, w: int = 640, shift: int = 0, noise: float = 2.0):
    """A dark bin (40) with five dull blocks (100) and a brighter topmost block (200)."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w), 40.0)
    for _ in range(5):
        x, y = int(rng.integers(w // 16, w - w // 3)), int(rng.integers(h // 12, h - h // 3))
        dx, dy = int(rng.integers(w // 8, w // 4)), int(rng.integers(h // 10, h // 5))
        cv2.rectangle(img, (x, y), (x + dx, y + dy), 100.0, -1)
    x, y = int(rng.integers(w // 4, w // 2)), int(rng.integers(h // 5, h // 2))
    cv2.rectangle(img, (x + shift, y), (x + shift + w // 4, y + h // 5), 200.0, -1)
    img += rng.normal(0.0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def atot_numpy(img: np.ndarray) -> float:
    """The papers' steps 1-3 written out: counts(i), i = 1..256, of gray value i - 1;
    t(i) = log(counts(i)) * (i - 1) where counts(i) != 0; tm = sum / 256."""
    counts = np.array([(img == i - 1).sum() for i in range(1, 257)], dtype=np.float64)
    logs = np.log(np.where(counts != 0, counts, 1.0))
    tm = 0.0
    for i in range(1, 257):
        if counts[i - 1] != 0:
            tm += logs[i - 1] * (i - 1)
    return tm / 256


def varied_images(n: int, rng, shape=(48, 64)) -> np.ndarray:
    """Random uint8 images with varied histograms: uniform, narrow ranges, bimodal mixtures,
    two-level images."""
    out = np.empty((n,) + shape, np.uint8)
    for k in range(n):
        kind = k % 4
        if kind == 0:
            x = rng.integers(0, 256, shape)
        elif kind == 1:
            lo = int(rng.integers(0, 250))
            x = rng.integers(lo, min(256, lo + int(rng.integers(2, 40))), shape)
        elif kind == 2:
            m1, m2 = rng.uniform(0, 255, 2)
            s1, s2 = rng.uniform(1, 40, 2)
            sel = rng.random(shape) < rng.uniform(0.05, 0.95)
            x = np.where(sel, rng.normal(m1, s1, shape), rng.normal(m2, s2, shape))
        else:
            a, b = rng.integers(0, 256, 2)
            x = np.where(rng.random(shape) < rng.uniform(0.1, 0.9), a, b)
        out[k] = np.clip(np.rint(x), 0, 255).astype(np.uint8)
    return out


# ------------------------------------------------------------------ ATOT
def test_atot_equals_numpy_transcription_bit_for_bit():
    rng = np.random.default_rng(0)
    imgs = [rng.integers(0, 256, s, dtype=np.uint8) for s in [(96, 128), (37, 51), (1, 1)]]
    imgs += list(varied_images(8, rng))
    imgs += [drawn_scene(3), cv2.resize(drawn_scene(4), (128, 96), interpolation=cv2.INTER_AREA)]
    for img in imgs:
        assert float(S.atot_level(img)) == atot_numpy(img)
    f = jax.jit(S.atot_threshold, static_argnames="combine")
    other = rng.integers(100, 140, (96, 128), dtype=np.uint8)
    for a, b in [(imgs[0], other), (imgs[-2], drawn_scene(5))]:
        ta, tb = atot_numpy(a), atot_numpy(b)
        assert float(f(a, b)) == min(ta, tb)
        assert float(f(a, b, combine="max")) == max(ta, tb)
    # vmap over a stack == one by one
    stack = varied_images(6, rng)
    got = np.asarray(jax.vmap(S.atot_level)(stack))
    assert all(got[k] == atot_numpy(stack[k]) for k in range(6))


def test_atot_bad_input():
    a = np.zeros((96, 128), np.uint8)
    with pytest.raises(InputError, match="differ in size"):
        S.atot_threshold(a, np.zeros((96, 127), np.uint8))
    with pytest.raises(InputError, match="uint8"):
        S.atot_threshold(a.astype(np.float32), a.astype(np.float32))
    with pytest.raises(InputError, match="empty"):
        S.atot_level(np.zeros((0, 5), np.uint8))
    with pytest.raises(InputError, match="combine"):
        S.atot_threshold(a, a, combine="mean")
    # black image: no object pixel; saturated (uniform) image: every pixel is "object"
    # (hema_locate reports both as not found); finite thresholds, no NaN
    T = float(S.atot_threshold(a, a))
    assert T == 0.0 and not (a > T).any()
    sat = np.full((96, 128), 255, np.uint8)
    T = float(S.atot_threshold(sat, sat))
    assert T == np.log(96 * 128) * 255 / 256 and (sat > T).all()


# ------------------------------------------------------------------ Otsu
def test_otsu_equals_opencv_on_1000_images():
    rng = np.random.default_rng(1)
    imgs = varied_images(1000, rng)
    got = np.asarray(jax.jit(jax.vmap(S.otsu_level))(imgs))
    ref = np.array([cv2.threshold(i, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0] for i in imgs])
    assert (got == ref).mean() == 1.0, np.flatnonzero(got != ref)
    pair = float(S.otsu_threshold(imgs[0], imgs[2], combine="max"))
    assert pair == max(ref[0], ref[2])


# ------------------------------------------------------------------ filters
def test_resize_area_equals_opencv():
    rng = np.random.default_rng(2)
    for img in [rng.integers(0, 256, (480, 640), dtype=np.uint8), drawn_scene(6)]:
        ref = cv2.resize(img, (128, 96), interpolation=cv2.INTER_AREA)
        np.testing.assert_array_equal(np.asarray(jax.jit(S.resize_area)(img)), ref)
    x = rng.uniform(0, 255, (96, 120))
    ref = cv2.resize(x, (40, 32), interpolation=cv2.INTER_AREA)
    # OpenCV accumulates float input with a float32 scale: equal to float rounding
    np.testing.assert_allclose(np.asarray(S.resize_area(x, size=(40, 32))), ref, rtol=1e-7)
    with pytest.raises(InputError, match="integer multiple"):
        S.resize_area(np.zeros((480, 640), np.uint8), size=(100, 96))


@pytest.mark.parametrize("fy, fx", [(2, 2), (1, 2), (2, 1), (4, 4), (3, 2), (2, 4), (5, 5)])
def test_resize_area_rounds_ties_as_opencv(fy, fx):
    """Even block areas have exact half-way means: OpenCV rounds them to even, except its
    2 x 2 fast path, which rounds half up; binjax must give the same bytes."""
    img = np.random.default_rng(fy * 10 + fx).integers(0, 256, (48 * fy, 64 * fx), dtype=np.uint8)
    ref = cv2.resize(img, (64, 48), interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(np.asarray(S.resize_area(img, size=(64, 48))), ref)


@pytest.mark.parametrize("ksize, sigma", [(5, 1.0), (7, 2.3), (3, 0.6)])
def test_masked_gaussian_equals_opencv(ksize, sigma):
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (96, 128), dtype=np.uint8)
    mask = rng.random((96, 128)) < 0.5
    np.testing.assert_allclose(
        S.gaussian_kernel(ksize, sigma),
        cv2.getGaussianKernel(ksize, sigma, cv2.CV_64F)[:, 0],
        rtol=1e-14,
    )
    blur = cv2.GaussianBlur(img.astype(np.float64), (ksize, ksize), sigma)
    ref = np.where(mask, blur, img.astype(np.float64))
    got = np.asarray(
        jax.jit(S.masked_gaussian, static_argnames=("ksize", "sigma"))(
            img, mask, ksize=ksize, sigma=sigma
        )
    )
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(got[~mask], img[~mask])
    with pytest.raises(InputError, match="mask"):
        S.masked_gaussian(img, mask[:, :-1])


def _blurred_scene(seed: int = 5) -> np.ndarray:
    """A (48, 64) uint8 drawn scene (noise 4): many gray levels, a few singletons."""
    return cv2.resize(drawn_scene(seed, noise=4.0), (64, 48), interpolation=cv2.INTER_AREA)


def test_gaussian_blur_with_a_jax_sigma_is_gaussian_blur():
    """A JAX sigma (concrete or traced) takes gaussian_taps: the Python-sigma blur (OpenCV's
    taps) to 1e-12, OpenCV's blur too, and a gradient in sigma equal to finite differences."""
    img = _blurred_scene()
    f = jax.jit(lambda im, s: S.gaussian_blur(im, ksize=5, sigma=s))
    for sigma in (0.6, 1.0, 1.7):
        np.testing.assert_allclose(
            np.asarray(S.gaussian_taps(jnp.float64(sigma), ksize=5)),
            S.gaussian_kernel(5, sigma),
            rtol=1e-15,
        )
        ref = np.asarray(S.gaussian_blur(img, ksize=5, sigma=sigma))
        cv = cv2.GaussianBlur(img.astype(np.float64), (5, 5), sigma)
        for got in (S.gaussian_blur(img, ksize=5, sigma=jnp.float64(sigma)), f(img, sigma)):
            np.testing.assert_allclose(np.asarray(got), ref, rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.asarray(got), cv, rtol=0, atol=1e-10)
    # channels and float32 take the same path
    rgb = np.stack([img, img[::-1], 255 - img], axis=-1)
    got = S.gaussian_blur(rgb, ksize=5, sigma=jnp.float32(1.3), dtype=jnp.float32)
    assert got.dtype == jnp.float32 and got.shape == rgb.shape
    np.testing.assert_allclose(
        np.asarray(got), np.asarray(S.gaussian_blur(rgb, ksize=5, sigma=1.3)), atol=1e-3
    )
    # differentiable in sigma
    w = np.random.default_rng(6).normal(size=img.shape)

    def loss(s):
        return jnp.sum(w * S.gaussian_blur(img, ksize=5, sigma=s))

    s0, h = 1.3, 1e-5
    g = float(jax.grad(loss)(jnp.float64(s0)))
    fd = (float(loss(jnp.float64(s0 + h))) - float(loss(jnp.float64(s0 - h)))) / (2 * h)
    assert abs(g - fd) <= 1e-6 * abs(fd), (g, fd)
    with pytest.raises(InputError, match="ksize"):
        S.gaussian_taps(1.0, ksize=4)
    with pytest.raises(InputError, match="sigma"):
        S.gaussian_taps(0.0)


def test_above_mean_mask_and_gray_levels():
    rng = np.random.default_rng(4)
    img = rng.integers(0, 256, (31, 47), dtype=np.uint8)
    np.testing.assert_array_equal(np.asarray(S.above_mean_mask(img)), img > img.mean())
    x = rng.uniform(-20, 280, (31, 47))
    np.testing.assert_array_equal(np.asarray(S.to_gray_levels(x)), np.clip(np.rint(x), 0, 255))


# ------------------------------------------------------------------ components and blobs
def _same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    pairs = set(zip(a.ravel().tolist(), b.ravel().tolist(), strict=True))
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


@pytest.mark.parametrize("density", [0.05, 0.3, 0.55, 0.8])
def test_connected_components_equal_opencv(density):
    rng = np.random.default_rng(int(density * 100))
    mask = rng.random((96, 128)) < density
    labels, n = jax.jit(S.connected_components)(mask)
    labels = np.asarray(labels)
    n_cv, lab_cv, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    assert int(n) == n_cv - 1
    assert _same_partition(labels, lab_cv)
    _, lab_wu = cv2.connectedComponentsWithAlgorithm(
        mask.astype(np.uint8), 8, cv2.CV_32S, cv2.CCL_WU
    )
    np.testing.assert_array_equal(labels, lab_wu)
    blob = S.largest_blob(mask)
    assert int(blob.area) == stats[1:, cv2.CC_STAT_AREA].max()
    k = lab_cv[np.asarray(blob.mask)][0]  # the same blob in OpenCV's numbering
    assert np.array_equal(np.asarray(blob.mask), lab_cv == k)
    np.testing.assert_allclose(np.asarray(blob.centroid), cents[k], rtol=1e-13)
    assert int(blob.n_blobs) == n_cv - 1


def test_largest_blob_on_drawn_scene_and_angle():
    img = np.full((96, 128), 30, np.uint8)
    cv2.rectangle(img, (5, 5), (30, 20), 200, -1)
    box = cv2.boxPoints(((70.0, 50.0), (60.0, 20.0), 30.0)).astype(np.int32)
    cv2.fillPoly(img, [box], 220)
    mask = img > 100
    b = jax.jit(S.largest_blob)(mask)
    n_cv, lab, stats, cents = cv2.connectedComponentsWithStats(mask.astype(np.uint8), 8)
    k = 1 + np.argmax(stats[1:, cv2.CC_STAT_AREA])
    assert bool(b.found) and int(b.n_blobs) == 2 and int(b.area) == stats[k, cv2.CC_STAT_AREA]
    np.testing.assert_allclose(np.asarray(b.centroid), cents[k], rtol=1e-13)
    m = cv2.moments((lab == k).astype(np.uint8), binaryImage=True)
    ref = 0.5 * np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"])
    np.testing.assert_allclose(float(b.angle), ref, atol=1e-12)
    assert abs(np.degrees(float(b.angle)) - 30.0) < 1.5  # ground truth of the drawn box
    empty = S.largest_blob(np.zeros((8, 9), bool))
    assert not bool(empty.found) and int(empty.n_blobs) == 0
    assert np.all(np.isfinite(np.asarray(empty.centroid))) and float(empty.angle) == 0.0


def test_full_resolution_centroid():
    # a block aligned with the 5 x 5 decimation: its full-size centroid (OpenCV) is the
    # small-image centroid mapped by to_full_resolution
    full = np.zeros((480, 640), np.uint8)
    full[100:150, 205:290] = 255
    small = cv2.resize(full, (128, 96), interpolation=cv2.INTER_AREA)
    b = S.largest_blob(small > 127)
    q = S.to_full_resolution(b.centroid, small_size=(128, 96), full_size=(640, 480))
    _, _, _, cents = cv2.connectedComponentsWithStats((full > 127).astype(np.uint8), 8)
    np.testing.assert_allclose(np.asarray(q), cents[1], atol=1e-12)


# ------------------------------------------------------------------ smooth thresholds
def _slope(taus, errs):
    return np.polyfit(np.log(taus), np.log(errs), 1)[0]


def test_soft_atot_tends_to_atot():
    rng = np.random.default_rng(9)
    # images with singleton levels (counts == 1): the smoothed log(max(c, 1)) converges
    # linearly in tau there; the soft counts themselves converge exponentially
    singles = [
        rng.integers(0, 256, (24, 32), dtype=np.uint8),
        cv2.resize(drawn_scene(1), (64, 48), interpolation=cv2.INTER_AREA),
    ]
    taus = np.array([0.05, 0.025, 0.0125, 0.00625])
    for img in singles:
        assert (np.bincount(img.ravel(), minlength=256) == 1).any()
        exact = atot_numpy(img)
        x = img.astype(np.float64)
        errs = np.array([abs(float(S.soft_atot_level(x, temperature=t)) - exact) for t in taus])
        assert errs[-1] < 0.1, errs
        assert 0.85 < _slope(taus, errs) < 1.15, errs  # first-order convergence in tau
    # no singleton levels: exponential convergence
    img = rng.integers(120, 130, (48, 64), dtype=np.uint8)
    assert (np.bincount(img.ravel(), minlength=256) != 1).all()
    err = abs(float(S.soft_atot_level(img.astype(np.float64), temperature=0.02)) - atot_numpy(img))
    assert err < 1e-9
    c = np.asarray(S.soft_histogram(img.astype(np.float64), temperature=0.02))
    np.testing.assert_allclose(c, np.bincount(img.ravel(), minlength=256), atol=1e-6)


def test_soft_otsu_tends_to_otsu():
    rng = np.random.default_rng(10)
    imgs = varied_images(120, rng, shape=(24, 32))
    ref = np.array([cv2.threshold(i, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0] for i in imgs])
    x = imgs.astype(np.float64)
    rates = []
    for tau in (1e-2, 1e-4, 1e-6):
        f = jax.jit(jax.vmap(lambda im, t=tau: S.soft_otsu_level(im, temperature=t)))
        got = np.asarray(f(x))
        rates.append(np.mean(np.abs(got - ref) < 0.5))
    assert rates[2] >= 0.97 and rates[2] >= rates[1] >= rates[0], rates


def test_soft_binarise_limit():
    rng = np.random.default_rng(11)
    x = rng.integers(0, 256, (48, 64)).astype(np.float64)
    T = 127.3
    for tau, rate in ((5.0, 0.9), (0.01, 1.0)):
        agree = np.mean((np.asarray(S.soft_binarise(x, T, temperature=tau)) > 0.5) == (x > T))
        err = np.abs(np.asarray(S.soft_binarise(x, T, temperature=tau)) - (x > T)).max()
        assert agree >= rate
    assert err < 1e-10


def _fd_check(f, x, idx, h=1e-3):
    g = np.asarray(jax.grad(f)(jnp.asarray(x)))
    for i in idx:
        e = np.zeros_like(x)
        e.flat[i] = h
        fd = (float(f(x + e)) - float(f(x - e))) / (2 * h)
        np.testing.assert_allclose(g.flat[i], fd, rtol=1e-5, atol=1e-9)
    assert np.all(np.isfinite(g))


def test_soft_threshold_gradients_match_finite_differences():
    rng = np.random.default_rng(12)
    img = cv2.resize(drawn_scene(2), (32, 24), interpolation=cv2.INTER_AREA).astype(np.float64)
    img = img + rng.uniform(-0.3, 0.3, img.shape)
    idx = rng.choice(img.size, 6, replace=False)
    _fd_check(lambda x: S.soft_atot_level(x, temperature=0.5), img, idx)
    _fd_check(lambda x: S.soft_otsu_level(x, temperature=0.5), img, idx)
    _fd_check(lambda x: jnp.sum(S.soft_binarise(x, 90.0, temperature=5.0) ** 2), img, idx)


def test_windowed_soft_atot_is_soft_atot():
    """soft_atot_level_windowed equals soft_atot_level to rounding (value, and gradient in the
    pixels and through a JAX-sigma blur), at binjax's default tau and away from it."""
    img = _blurred_scene()
    x = S.gaussian_blur(img, ksize=5, sigma=jnp.float64(1.3))
    for tau in (0.05, 0.3, 1.0):
        ours = S.soft_atot_level_windowed(x, temperature=tau)
        ref = S.soft_atot_level(x, temperature=tau)
        assert abs(float(ours) - float(ref)) <= 1e-11 * abs(float(ref)), (tau, ours, ref)
        gx1 = jax.grad(lambda im, t=tau: S.soft_atot_level_windowed(im, temperature=t))(x)
        gx2 = jax.grad(lambda im, t=tau: S.soft_atot_level(im, temperature=t))(x)
        np.testing.assert_allclose(np.asarray(gx1), np.asarray(gx2), rtol=1e-9, atol=1e-15)

        def through_blur(level, t=tau):
            return jax.grad(lambda s: level(S.gaussian_blur(img, ksize=5, sigma=s), temperature=t))(
                jnp.float64(1.3)
            )

        a, b = (
            float(through_blur(S.soft_atot_level_windowed)),
            float(through_blur(S.soft_atot_level)),
        )
        assert abs(a - b) <= 1e-9 * max(abs(b), 1e-12), (tau, a, b)
    # uint8 input, off-scale windows near 0 and 255, jit
    edge = np.array([[0, 1, 254, 255], [0, 128, 255, 3]], np.uint8)
    got = jax.jit(S.soft_atot_level_windowed)(edge)
    assert abs(float(got) - float(S.soft_atot_level(edge))) <= 1e-11 * abs(float(got))
    with pytest.raises(InputError, match="temperature"):
        S.soft_atot_level_windowed(x, temperature=0.0)
