"""binjax.depth: the MLP against a hand-written numpy version of the papers' equations; the
unified image, edges and singular values against OpenCV / numpy; the pipeline's bad inputs."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from test_segment import drawn_scene

from binjax import depth as D
from binjax.errors import InputError
from binjax.runtime._hema_np import hema_locate_np


def depth_data(seed: int, n: int = 43):
    """Synthetic features -> depth: 10 "singular values" that shrink and change shape with
    depth z in [0.3, 0.5] m (an object's image scales as 1 / z), scaled to the bipolar range."""
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.3, 0.5, n)
    a, b = rng.uniform(0.5, 3.0, 10), rng.uniform(-2.0, 2.0, 10)
    x = a / z[:, None] + b * z[:, None] ** 2
    xs = np.asarray(D.scale_features(x, D.fit_feature_scale(x)))
    return xs, np.asarray(D.z_to_target(z, z_scale=(0.3, 0.5)))[:, None], z


# ------------------------------------------------------------------ numpy reference (eqs. 5, 6)
def f_np(v):
    return 2.0 / (1.0 + np.exp(-v)) - 1.0


def eq5_np(W):
    """Eq. 5: w_ij(new) = w_ij(old) / sqrt(sum_i w_ij^2), i over the n input units."""
    out = W.copy()
    for j in range(W.shape[0]):
        out[j, :-1] = W[j, :-1] / np.sqrt(np.sum(W[j, :-1] ** 2))
    return out


def epoch_np(W1, W2, V1, V2, x, t, lr=0.1, mu=0.3):
    """One batch epoch, per pattern, Fausett's back-propagation with momentum."""
    G1, G2 = np.zeros_like(W1), np.zeros_like(W2)
    sse = 0.0
    for p in range(x.shape[0]):
        xin = np.append(x[p], 1.0)
        z = f_np(W1 @ xin)
        zin = np.append(z, 1.0)
        y = f_np(W2 @ zin)
        sse += np.sum((t[p] - y) ** 2)  # eq. 6
        dk = (t[p] - y) * 0.5 * (1 + y) * (1 - y)
        dj = (W2[:, :-1].T @ dk) * 0.5 * (1 + z) * (1 - z)
        G2 += np.outer(dk, zin)
        G1 += np.outer(dj, xin)
    V1, V2 = lr * G1 + mu * V1, lr * G2 + mu * V2
    return W1 + V1, W2 + V2, V1, V2, sse


def test_init_follows_eq5():
    p = D.init_mlp(jax.random.key(0), n_hidden=18)
    W1, W2 = np.asarray(p.W1), np.asarray(p.W2)
    assert W1.shape == (18, 11) and W2.shape == (1, 19)
    np.testing.assert_allclose(np.sum(W1[:, :-1] ** 2, 1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(np.sum(W2[:, :-1] ** 2, 1), 1.0, rtol=1e-14)
    np.testing.assert_allclose(eq5_np(W1), W1, rtol=1e-14)  # idempotent on normalised rows
    # the bias weights keep the uniform [-0.5, 0.5] draw: mean 0, variance 1/12 (as rates)
    bias = np.concatenate(
        [np.asarray(D.init_mlp(jax.random.key(k), n_hidden=50).W1[:, -1]) for k in range(40)]
    )
    assert np.abs(bias).max() <= 0.5
    assert abs(bias.mean()) < 4 * np.sqrt(1 / 12 / bias.size)
    assert abs(bias.var() - 1 / 12) < 0.01
    raw = np.random.default_rng(0).uniform(-0.5, 0.5, (5, 11))
    np.testing.assert_allclose(np.asarray(D.normalize_incoming(jnp.asarray(raw))), eq5_np(raw))


def test_first_forward_and_update_equal_numpy():
    x, t, _ = depth_data(0)
    p = D.init_mlp(jax.random.key(3), n_hidden=5)
    W1, W2 = np.asarray(p.W1), np.asarray(p.W2)
    y_np = np.array([f_np(W2 @ np.append(f_np(W1 @ np.append(xp, 1.0)), 1.0)) for xp in x])
    np.testing.assert_allclose(np.asarray(D.mlp_forward(p, x)), y_np, rtol=1e-13)
    np.testing.assert_allclose(float(D.sse(p, x, t)), np.sum((t - y_np) ** 2), rtol=1e-13)
    zero = D.MLPParams(W1=jnp.zeros_like(p.W1), W2=jnp.zeros_like(p.W2))
    q, v, e = D.backprop_step(p, zero, x, t)
    V1, V2 = np.zeros_like(W1), np.zeros_like(W2)
    A1, A2, V1, V2, e_np = epoch_np(W1, W2, V1, V2, x, t)
    np.testing.assert_allclose(float(e), e_np, rtol=1e-13)
    np.testing.assert_allclose(np.asarray(q.W1), A1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.asarray(q.W2), A2, rtol=1e-12, atol=1e-15)
    # second epoch: the momentum term
    q2, _, _ = D.backprop_step(q, v, x, t)
    B1, B2, _, _, _ = epoch_np(A1, A2, V1, V2, x, t)
    np.testing.assert_allclose(np.asarray(q2.W1), B1, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(np.asarray(q2.W2), B2, rtol=1e-12, atol=1e-15)


def test_training_history_equals_numpy_loop_and_reaches_tolerance():
    x, t, z = depth_data(1)
    p = D.init_mlp(jax.random.key(4), n_hidden=5)
    r = D.train_backprop(p, x, t, tolerance=0.01, max_epochs=20000)
    assert bool(r.converged) and 0 < int(r.epochs) < 20000
    hist = np.asarray(r.sse_history)
    n = int(r.epochs)
    assert hist[n] <= 0.01 < hist[n - 1] and np.all(np.isnan(hist[n + 1 :]))
    np.testing.assert_allclose(float(D.sse(r.params, x, t)), hist[n], rtol=1e-12)
    # the first 60 epochs of the same algorithm written as a plain numpy loop
    W1, W2 = np.asarray(p.W1), np.asarray(p.W2)
    V1, V2 = np.zeros_like(W1), np.zeros_like(W2)
    for e in range(60):
        W1, W2, V1, V2, err = epoch_np(W1, W2, V1, V2, x, t)
        np.testing.assert_allclose(hist[e], err, rtol=1e-10)
    # depth error on the training set after reaching SSE <= 0.01 (targets span 1.6)
    zhat = np.asarray(D.target_to_z(D.mlp_forward(r.params, x)[:, 0], z_scale=(0.3, 0.5)))
    # dz = dt / 0.8 * (0.5 - 0.3) / 2 = 0.125 dt, so RMS dz <= 0.125 sqrt(0.01 / 43) m
    assert np.sqrt(np.mean((zhat - z) ** 2)) <= 0.125 * np.sqrt(0.01 / 43) * (1 + 1e-9)


def test_not_reaching_tolerance_is_reported():
    x, t, _ = depth_data(2)
    p = D.init_mlp(jax.random.key(5))
    r = D.train_backprop(p, x, t, tolerance=1e-9, max_epochs=50)
    assert not bool(r.converged) and int(r.epochs) == 50
    assert np.all(np.isfinite(np.asarray(r.sse_history))) and float(r.sse) > 1e-9
    with pytest.raises(InputError, match="inputs"):
        D.train_backprop(p, x[:, :9], t)


def test_lm_variant_reaches_lower_error():
    x, t, _ = depth_data(1)
    p = D.init_mlp(jax.random.key(4), n_hidden=5)
    lm = D.train_lm(p, x, t, tolerance=0.0005)
    bp = D.train_backprop(p, x, t, tolerance=0.0005, max_epochs=2000)
    assert bool(lm.converged) and float(lm.sse) <= 0.0005
    assert float(lm.sse) < float(bp.sse)
    np.testing.assert_allclose(float(D.sse(lm.params, x, t)), float(lm.sse), rtol=1e-12)
    n, hist = int(lm.epochs), np.asarray(lm.sse_history)
    assert 0 < n < 500 and hist[n] == float(lm.sse) and hist[n - 1] > 0.0005
    assert np.all(np.isnan(hist[n + 1 :]))


def test_training_vmaps_over_initial_weights():
    x, t, _ = depth_data(3)
    keys = jax.random.split(jax.random.key(6), 3)
    ps = jax.vmap(lambda k: D.init_mlp(k))(keys)
    rs = jax.vmap(lambda p: D.train_backprop(p, x, t, tolerance=0.05, max_epochs=3000))(ps)
    for i in range(3):
        one = D.train_backprop(D.init_mlp(keys[i]), x, t, tolerance=0.05, max_epochs=3000)
        # batched and single runs agree to rounding; lr 0.1 on a batch *sum* over 43 samples
        # sits near the edge of stability, so rounding differences grow after a few hundred
        # epochs: compare the first 300 epochs and the outcome
        assert bool(rs.converged[i]) and bool(one.converged)
        np.testing.assert_allclose(
            np.asarray(rs.sse_history[i][:300]), np.asarray(one.sse_history[:300]), rtol=1e-10
        )


# ------------------------------------------------------------------ features
def _segmented_pair():
    L = cv2.resize(drawn_scene(1), (128, 96), interpolation=cv2.INTER_AREA)
    R = cv2.resize(drawn_scene(1, shift=-12), (128, 96), interpolation=cv2.INTER_AREA)
    return L, R, L > 150, R > 150


def test_unify_canny_svd_equal_opencv_numpy():
    L, R, ml, mr = _segmented_pair()
    u = np.asarray(D.unify(ml, mr, L, R, mode="union"))
    np.testing.assert_array_equal(u, cv2.bitwise_or(ml.astype(np.uint8), mr.astype(np.uint8)) * 255)
    s = np.asarray(D.unify(ml, mr, L, R, mode="sum"))
    ref = cv2.add(np.where(ml, L, 0).astype(np.uint8), np.where(mr, R, 0).astype(np.uint8))
    np.testing.assert_array_equal(s, ref)
    for img in (u, s):
        e = np.asarray(jax.jit(D.canny)(img))
        np.testing.assert_array_equal(e, cv2.Canny(img, 100, 200) / 255.0)
        sv = np.linalg.svd(e, compute_uv=False)
        for drop in (1.0, 1e-6):
            got = np.asarray(D.svd_features(jnp.asarray(e), n_features=10, drop_below=drop))
            np.testing.assert_allclose(
                got, np.where(sv[:10] >= drop, sv[:10], 0.0), rtol=1e-10, atol=1e-12
            )
    both = np.asarray(jax.vmap(D.canny)(jnp.stack([u, s])))
    np.testing.assert_array_equal(both[1], cv2.Canny(s, 100, 200) / 255.0)
    few = np.asarray(D.svd_features(jnp.ones((3, 5)), n_features=10, drop_below=0.0))
    np.testing.assert_allclose(few, np.r_[np.sqrt(15.0), np.zeros(9)], atol=1e-12)


def test_soft_edges_limit_and_gradient():
    L, _, _, _ = _segmented_pair()
    x = L.astype(np.float64)
    gx = cv2.Sobel(x, cv2.CV_64F, 1, 0, ksize=3)
    gy = cv2.Sobel(x, cv2.CV_64F, 0, 1, ksize=3)
    gx_j, gy_j = D.sobel(x)
    np.testing.assert_allclose(np.asarray(gx_j), gx, atol=1e-9)
    np.testing.assert_allclose(np.asarray(gy_j), gy, atol=1e-9)
    hard = (np.abs(gx) + np.abs(gy)) > 200.0
    soft = np.asarray(D.soft_edges(x, threshold=200.0, temperature=1e-3))
    assert np.mean((soft > 0.5) == hard) > 0.999
    f = lambda im: jnp.sum(D.svd_features(D.soft_edges(im, temperature=20.0), drop_below=0.0))  # noqa: E731
    g = np.asarray(jax.grad(f)(jnp.asarray(x)))
    assert np.all(np.isfinite(g))
    rng = np.random.default_rng(0)
    for i in rng.choice(np.flatnonzero(np.abs(g) > 1e-6), 4, replace=False):
        e = np.zeros_like(x)
        e.flat[i] = 1e-3
        fd = (float(f(x + e)) - float(f(x - e))) / 2e-3
        np.testing.assert_allclose(g.flat[i], fd, rtol=1e-4, atol=1e-8)


# ------------------------------------------------------------------ the pipeline
def _weights(h=5):
    return D.params_to_weights(D.init_mlp(jax.random.key(7), n_hidden=h))


def test_pipeline_bad_input_and_not_found():
    w = _weights()
    L = drawn_scene(1)
    with pytest.raises(InputError, match="differ in size"):
        D.hema_locate(L, L[:, :-5], config={}, weights=w)
    with pytest.raises(InputError, match="unknown config"):
        D.hema_locate(L, L, config={"tresh": 1}, weights=w)
    with pytest.raises(InputError, match="NaN"):
        D.hema_locate(L, L, config={}, weights={"W1": w["W1"] * np.nan, "W2": w["W2"]})
    with pytest.raises(InputError, match="W1"):
        D.hema_locate(L, L, config={}, weights={"W1": w["W1"][:, :5], "W2": w["W2"]})
    with pytest.raises(InputError, match="empty"):
        D.hema_locate(np.zeros((0, 0), np.uint8), np.zeros((0, 0), np.uint8), config={}, weights=w)
    black = np.zeros((480, 640), np.uint8)
    sat = np.full((480, 640), 255, np.uint8)
    for a, b, why in [
        (black, black, "no pixel of the left"),
        (sat, sat, "every pixel"),
        (L, black, "no pixel of the right"),
    ]:
        for out in (
            D.hema_locate(a, b, config={}, weights=w),
            hema_locate_np(a, b, config={}, weights=w),
        ):
            assert out["found"] is False and why in out["reason"]
            assert out["centroid_px"] is None and out["z_m"] is None
            assert all(np.isfinite(out["features"])) and np.isfinite(out["angle_rad"])


def simple_scene(*, shift: int = 0, seed: int = 0):
    """640 x 480: dark bin (40), a dull block (100) and a larger bright block (200) at
    x 200..359, y 150..249 (shifted by ``shift`` px in x), aligned with the 5 x 5 decimation."""
    rng = np.random.default_rng(seed)
    img = np.full((480, 640), 40.0)
    img[330:420, 420:560] = 100.0
    img[150:250, 200 + shift : 360 + shift] = 200.0
    return np.clip(np.rint(img + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)


def test_pipeline_vmap_equals_loop_and_finds_the_block():
    cfg = D.hema_config({"threshold": "otsu", "gaussian": None})
    p = D.weights_to_params(_weights())
    Ls = np.stack([simple_scene(seed=s) for s in (1, 2)])
    Rs = np.stack([simple_scene(shift=-10, seed=s + 5) for s in (1, 2)])
    batched = jax.vmap(lambda a, b: D.hema_pipeline(a, b, p, cfg=cfg))(Ls, Rs)
    for k in range(2):
        one = D.hema_pipeline(Ls[k], Rs[k], p, cfg=cfg)
        assert bool(batched.found[k]) and bool(one.found)
        np.testing.assert_allclose(
            np.asarray(batched.features[k]), np.asarray(one.features), rtol=1e-12, atol=1e-12
        )
        np.testing.assert_allclose(float(batched.z_m[k]), float(one.z_m), rtol=1e-12)
        # drawn ground truth: the bright block's centre in full-size pixels
        np.testing.assert_allclose(np.asarray(one.centroid_px), [279.5, 199.5], atol=0.05)
        assert abs(float(one.angle_rad)) < 1e-6 and int(one.blob_area_px) == 32 * 20
        # the chosen blobs (processed-image size) and the right blob's centroid
        assert one.mask_left.shape == one.mask_right.shape == (96, 128)
        assert one.mask_left.dtype == one.mask_right.dtype == bool
        assert int(one.mask_left.sum()) == int(one.blob_area_px)
        assert int(one.mask_right.sum()) == 32 * 20
        np.testing.assert_array_equal(np.asarray(batched.mask_right[k]), one.mask_right)
        np.testing.assert_allclose(np.asarray(one.centroid_right_px), [269.5, 199.5], atol=0.05)


def _union_features(offset_px: int) -> np.ndarray:
    """SVD features of the papers' union edge image: a 16 x 12 px block at 128 x 96 (a
    60 x 40 mm block about 0.4 m away) in the left image and the same block ``offset_px``
    to the left in the right image."""
    from binjax.depth import canny, svd_features, unify

    ml = np.zeros((96, 128), bool)
    mr = np.zeros((96, 128), bool)
    ml[40:52, 60:76] = True
    mr[40:52, 60 - offset_px : 76 - offset_px] = True
    gray = np.zeros((96, 128), np.uint8)
    e = canny(unify(jnp.asarray(ml), jnp.asarray(mr), gray, gray, mode="union"))
    return np.asarray(svd_features(e, n_features=10, drop_below=1.0))


def test_svd_features_cannot_see_disparity_once_the_copies_part():
    """Past overlap the union of the two copies is two disjoint translates of one edge
    image, whose singular values are sqrt(2) times one copy's whatever the offset: the net
    can then learn z only from the blob's apparent size (stated in the Hema reports)."""
    from binjax.depth import canny, svd_features

    f22, f26 = _union_features(22), _union_features(26)
    np.testing.assert_allclose(f22, f26, rtol=0, atol=1e-9)
    one = np.zeros((96, 128), np.uint8)
    one[40:52, 60:76] = 255
    s1 = np.asarray(svd_features(canny(jnp.asarray(one)), n_features=10, drop_below=0.0))
    keep = np.sqrt(2.0) * s1 >= 1.0  # drop_below 1 applies to the pair's values
    np.testing.assert_allclose(f22[keep], np.sqrt(2.0) * s1[keep], rtol=1e-9)
    # while the copies overlap, the offset does change the features
    assert np.max(np.abs(_union_features(4) - _union_features(8))) > 0.5
