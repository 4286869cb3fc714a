"""binjax.texture against scikit-image (graycomatrix, graycoprops, measure.perimeter) and
plain-numpy loop transcriptions of paper 003's Table 1 and of the masked co-occurrence count."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from skimage.feature import graycomatrix, graycoprops
from skimage.measure import perimeter, regionprops

from binjax import texture as T
from binjax.errors import InputError

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

ANGLES = [0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi, 5 * np.pi / 4, np.pi / 6]
DISTANCES = [1, 2, 3, 5]
SHARED = ("contrast", "dissimilarity", "homogeneity", "ASM", "energy", "correlation")
SHARED += ("entropy", "mean", "variance", "std")


def rendered_like(h: int = 48, w: int = 64, *, seed: int = 3) -> np.ndarray:
    """A printed sheet under uneven light: a smooth gradient, dark text-like stripes, noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    img = 90.0 + 80.0 * xx / w + 30.0 * np.sin(yy / h * np.pi)
    stripes = (np.sin(2 * np.pi * (xx + 0.4 * yy) / 7.0) > 0.6) & (yy % 12 < 8)
    img = np.where(stripes, img - 70.0, img) + rng.normal(0.0, 3.0, (h, w))
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def masked_counts_loop(img, mask, offsets, levels):
    """The masked count written out: every pair (r, c) -> (r + dr, c + dc) inside the image
    with both pixels in the mask adds 1 at [img[r, c], img[r + dr, c + dc]]."""
    h, w = img.shape
    P = np.zeros((levels, levels, len(offsets)), dtype=np.float64)
    for k, (dr, dc) in enumerate(offsets):
        for r in range(h):
            for c in range(w):
                rr, cc = r + dr, c + dc
                if 0 <= rr < h and 0 <= cc < w and mask[r, c] and mask[rr, cc]:
                    P[img[r, c], img[rr, cc], k] += 1
    return P


def table1_loops(P, *, k=2.0, l=1.0, cluster_k=2):
    """Paper 003, Table 1, written out over i, j (mu and sigma^2 of the rows, natural log)."""
    p = P / P.sum()
    n = p.shape[0]
    out = dict.fromkeys(("energy", "entropy", "contrast", "idm", "corr", "homog", "cluster"), 0.0)
    mu = sum(i * p[i, j] for i in range(n) for j in range(n))
    var = sum((i - mu) ** 2 * p[i, j] for i in range(n) for j in range(n))
    for i in range(n):
        for j in range(n):
            pij = p[i, j]
            out["energy"] += pij**2
            if pij > 0:
                out["entropy"] -= pij * np.log(pij)
            out["contrast"] += abs(i - j) ** k * pij**l
            if i != j:
                out["idm"] += pij**l / abs(i - j) ** k
            out["corr"] += (i - mu) * (j - mu) * pij / var
            out["homog"] += pij / (1 + abs(i - j))
            out["cluster"] += (i + j - 2 * mu) ** cluster_k * pij
    return out


@pytest.mark.parametrize(
    "shape, levels, dtype",
    [((17, 23), 8, np.uint8), ((32, 40), 16, np.int32), ((40, 50), 256, np.uint16)],
)
def test_glcm_and_features_match_skimage(shape, levels, dtype):
    img = np.random.default_rng(levels).integers(0, levels, shape).astype(dtype)
    for symmetric in (False, True):
        for normed in (False, True):
            opts = dict(symmetric=symmetric, normed=normed)
            ref = graycomatrix(img, DISTANCES, ANGLES, levels=levels, **opts)
            got = T.glcm(img, distances=DISTANCES, angles=ANGLES, levels=levels, **opts)
            assert got.dtype == jnp.float64
            assert got.shape == (levels, levels, len(DISTANCES), len(ANGLES))
            np.testing.assert_array_equal(np.asarray(got), ref)
    feats = T.glcm_features(got)  # the last one: symmetric, normed
    raw = T.glcm_features(T.glcm(img, distances=DISTANCES, angles=ANGLES, levels=levels))
    ref_raw = graycomatrix(img, DISTANCES, ANGLES, levels=levels)
    for name in SHARED:
        np.testing.assert_allclose(
            getattr(feats, name), graycoprops(ref, name), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(
            getattr(raw, name), graycoprops(ref_raw, name), rtol=1e-12, atol=1e-12
        )


@pytest.mark.parametrize("levels", [256, 16])
def test_rendered_like_image_matches_skimage(levels):
    img = rendered_like() // (256 // levels)
    angles = [0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4]
    ref = graycomatrix(img, [1, 2, 4], angles, levels=levels, symmetric=True, normed=True)
    got = T.glcm(
        img, distances=[1, 2, 4], angles=angles, levels=levels, symmetric=True, normed=True
    )
    np.testing.assert_array_equal(np.asarray(got), ref)
    feats = T.glcm_features(got)
    for name in SHARED:
        np.testing.assert_allclose(
            getattr(feats, name), graycoprops(ref, name), rtol=1e-12, atol=1e-12
        )
    # symmetric P: the paper's one-mean correlation is skimage's; defaults give its contrast
    np.testing.assert_allclose(feats.paper_correlation, feats.correlation, atol=1e-12)
    np.testing.assert_allclose(feats.paper_contrast, feats.contrast, rtol=1e-14)
    np.testing.assert_array_equal(feats.uniformity, feats.ASM)


def test_offsets_are_skimage_rounding():
    offsets = T.glcm_offsets(distances=[1, 2], angles=[0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4])
    # rows down, columns right; 2 sin(pi/4) = 1.41 rounds to 1
    assert offsets == (
        ((0, 1), (1, 1), (1, 0), (1, -1)),
        ((0, 2), (1, 1), (2, 0), (1, -1)),
    )
    assert T.glcm_offsets(distances=[1, 3], angles=[np.pi / 6]) == (((1, 1),), ((1, 3),))


def test_mask_matches_loop():
    rng = np.random.default_rng(7)
    img = rng.integers(0, 5, (9, 11)).astype(np.uint8)
    yy, xx = np.mgrid[0:9, 0:11]
    mask = ((yy - 4) ** 2 + (xx - 5) ** 2 <= 14) | (rng.random((9, 11)) < 0.2)
    angles = [0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4]
    offsets = [(0, 1), (1, 1), (1, 0), (1, -1), (0, 2), (1, 1), (2, 0), (1, -1)]
    ref = masked_counts_loop(img, mask, offsets, 5).reshape(5, 5, 2, 4)
    got = T.glcm(img, distances=[1, 2], angles=angles, levels=5, mask=mask)
    np.testing.assert_array_equal(np.asarray(got), ref)
    got_sym = T.glcm(img, distances=[1, 2], angles=angles, levels=5, mask=mask, symmetric=True)
    np.testing.assert_array_equal(np.asarray(got_sym), ref + ref.transpose(1, 0, 2, 3))
    full = T.glcm(img, distances=[1, 2], angles=angles, levels=5, mask=np.ones_like(mask))
    np.testing.assert_array_equal(np.asarray(full), graycomatrix(img, [1, 2], angles, levels=5))
    empty = T.glcm(
        img, distances=[1], angles=[0.0], levels=5, mask=np.zeros_like(mask), normed=True
    )
    assert float(jnp.sum(empty)) == 0.0


@pytest.mark.parametrize("symmetric", [False, True])
def test_paper_features_match_table1_loops(symmetric):
    img = rendered_like(24, 32, seed=11) // 32
    P = np.asarray(T.glcm(img, distances=[1], angles=[np.pi / 4], levels=8, symmetric=symmetric))
    P = P[:, :, 0, 0]
    for opts in ({}, {"k": 1.0, "l": 2.0, "cluster_k": 3}):
        ref = table1_loops(P, **opts)
        kw = {}
        if opts:
            kw = dict(contrast_k=1.0, contrast_l=2.0, idm_k=1.0, idm_l=2.0, cluster_k=3)
        f = T.glcm_features(P, **kw)
        got = {
            "energy": f.uniformity,
            "entropy": f.entropy,
            "contrast": f.paper_contrast,
            "idm": f.inverse_difference_moment,
            "corr": f.paper_correlation,
            "homog": f.paper_homogeneity,
            "cluster": f.cluster_tendency,
        }
        for name, value in ref.items():
            assert got[name].shape == ()
            np.testing.assert_allclose(float(got[name]), value, rtol=1e-12, atol=1e-14)


def test_zero_variance_correlation_is_one_as_skimage():
    img = np.full((6, 7), 3, np.uint8)
    P = graycomatrix(img, [1], [0.0, np.pi / 2], levels=4)
    f = T.glcm_features(P)
    np.testing.assert_array_equal(np.asarray(f.correlation), graycoprops(P, "correlation"))
    np.testing.assert_array_equal(np.asarray(f.paper_correlation), np.ones((1, 2)))
    assert np.all(np.isfinite(np.asarray(f.entropy)))


def test_features_are_differentiable():
    P = np.asarray(T.glcm(rendered_like(16, 16) // 64, distances=[1], angles=[0.0], levels=4))
    P = jnp.asarray(P[:, :, 0, 0])  # has zero entries

    def score(P):
        f = T.glcm_features(P)
        return f.entropy + f.contrast + f.paper_correlation + f.inverse_difference_moment

    grad = jax.grad(score)(P)
    assert bool(jnp.all(jnp.isfinite(grad)))


def test_vmap_equals_loop_and_jit_equals_eager():
    rng = np.random.default_rng(5)
    imgs = rng.integers(0, 16, (3, 20, 24)).astype(np.uint8)
    masks = rng.random((3, 20, 24)) < 0.7
    fn = functools.partial(
        T.glcm, distances=[1, 3], angles=[0.0, np.pi / 2, 3 * np.pi / 4], levels=16, normed=True
    )
    batched = jax.vmap(lambda im, m: fn(im, mask=m))(jnp.asarray(imgs), jnp.asarray(masks))
    jitted = jax.jit(lambda im, m: fn(im, mask=m))
    for b in range(3):
        eager = fn(imgs[b], mask=masks[b])
        np.testing.assert_array_equal(np.asarray(batched[b]), np.asarray(eager))
        np.testing.assert_array_equal(np.asarray(jitted(imgs[b], masks[b])), np.asarray(eager))
    feats_b = jax.vmap(T.glcm_features)(batched)
    feats_j = jax.jit(T.glcm_features)(batched[1])
    eager_f = T.glcm_features(batched[1])
    for name in T.PAPER_FEATURES + T.SKIMAGE_FEATURES:
        np.testing.assert_allclose(getattr(feats_b, name)[1], getattr(eager_f, name), rtol=1e-14)
        np.testing.assert_allclose(getattr(feats_j, name), getattr(eager_f, name), rtol=1e-14)
    shapes = jax.vmap(T.shape_features)(jnp.asarray(masks))
    for b in range(3):
        one = T.shape_features(masks[b])
        np.testing.assert_allclose(float(shapes.perimeter[b]), float(one.perimeter), rtol=1e-14)
        assert float(shapes.area[b]) == float(one.area)


def _disc(r: float, h: int = 80, w: int = 90) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return (yy - 40.3) ** 2 + (xx - 44.6) ** 2 <= r * r


@pytest.mark.parametrize(
    "name, mask",
    [
        ("disc", _disc(25.0)),
        ("small disc", _disc(4.5)),
        ("rectangle", np.pad(np.ones((20, 31), bool), ((3, 7), (0, 5)))),
        ("thin rectangle", np.pad(np.ones((2, 60), bool), 4)),
        ("two blobs", _disc(6.0) | np.roll(_disc(9.0), 30, axis=1)),
    ],
)
def test_shape_features_match_skimage(name, mask):
    f = T.shape_features(mask)
    ref_p = perimeter(mask, neighborhood=4)
    np.testing.assert_allclose(float(f.perimeter), ref_p, rtol=1e-13)
    assert float(f.area) == mask.sum()
    if name != "two blobs":
        (region,) = regionprops(mask.astype(np.uint8))
        np.testing.assert_allclose(float(f.perimeter), region.perimeter, rtol=1e-13)
        assert float(f.area) == region.area
    np.testing.assert_allclose(float(f.circularity), 4 * np.pi * mask.sum() / ref_p**2, rtol=1e-12)
    np.testing.assert_allclose(float(f.area_perimeter), mask.sum() / ref_p, rtol=1e-12)


def test_circularity_disc_near_one_thin_rectangle_far_below():
    assert 0.85 < float(T.shape_features(_disc(25.0)).circularity) < 1.05
    assert float(T.shape_features(np.pad(np.ones((2, 60), bool), 4)).circularity) < 0.2
    empty = T.shape_features(np.zeros((5, 5), bool))
    assert float(empty.area) == 0.0 and float(empty.circularity) == 0.0


def test_bad_input_raises():
    img = np.random.default_rng(0).integers(0, 8, (10, 12)).astype(np.uint8)
    opts = dict(distances=[1], angles=[0.0], levels=8)
    with pytest.raises(InputError, match="integer gray levels"):
        T.glcm(img.astype(np.float64), **opts)
    with pytest.raises(InputError, match="integer gray levels"):
        T.glcm(img > 3, **opts)
    with pytest.raises(InputError, match=r"pass levels=10"):
        T.glcm(np.where(img == 0, 9, img), **opts)
    with pytest.raises(InputError, match=r"min -1"):
        T.glcm(img.astype(np.int32) - 1, **opts)
    with pytest.raises(InputError, match="mask has shape"):
        T.glcm(img, mask=np.ones((10, 11), bool), **opts)
    with pytest.raises(InputError, match="bool"):
        T.glcm(img, mask=np.ones((10, 12), np.uint8), **opts)
    with pytest.raises(InputError, match=r"\(H, W\)"):
        T.glcm(img[None], **opts)
    with pytest.raises(InputError, match="non-empty"):
        T.glcm(img, distances=[], angles=[0.0], levels=8)
    with pytest.raises(InputError, match="levels"):
        T.glcm(img, distances=[1], angles=[0.0], levels=0)
    P = np.ones((4, 4))
    with pytest.raises(InputError, match="contrast_l"):
        T.glcm_features(P, contrast_l=-1.0)
    with pytest.raises(InputError, match="idm_l"):
        T.glcm_features(P, idm_l=0.0)
    with pytest.raises(InputError, match="bool"):
        T.shape_features(np.ones((5, 5), np.uint8))
