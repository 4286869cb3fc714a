"""binjax.runtime._hema_np (numpy + OpenCV only) against the JAX pipeline, function by function
and end to end, on random and drawn images; and that importing it does not import jax."""

import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest
from test_depth import simple_scene
from test_segment import drawn_scene, varied_images

from binjax import depth as D
from binjax import segment as S
from binjax.errors import InputError
from binjax.runtime import _hema_np as H

REPO = Path(__file__).resolve().parents[1]
RTOL = 1e-6


def test_import_does_not_import_jax():
    code = (
        "import sys; import binjax.runtime._hema_np as h; "
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxlib', 'equinox',"
        " 'optimistix')); print(bad); assert not bad, bad"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_building_blocks_match_jax():
    rng = np.random.default_rng(0)
    imgs = list(varied_images(8, rng, shape=(96, 128)))
    imgs += [H.resize_np(drawn_scene(s), (128, 96)) for s in (1, 2)]
    for img in imgs:
        assert H.atot_level_np(img) == float(S.atot_level(img))  # bit for bit
        assert H.otsu_level_np(img) == float(S.otsu_level(img))
        mask = img > img.mean()
        np.testing.assert_allclose(
            H.masked_gaussian_np(img, mask, ksize=5, sigma=1.0),
            np.asarray(S.masked_gaussian(img, mask, ksize=5, sigma=1.0)),
            rtol=1e-12,
            atol=1e-12,
        )
        a, b = H.largest_blob_np(mask), S.largest_blob(mask)
        assert a["found"] == bool(b.found) and a["n_blobs"] == int(b.n_blobs)
        assert a["area"] == int(b.area)
        np.testing.assert_allclose(a["centroid"], np.asarray(b.centroid), rtol=1e-12)
        np.testing.assert_allclose(a["angle"], float(b.angle), atol=1e-9)
        np.testing.assert_array_equal(a["mask"], np.asarray(b.mask))
    full = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    np.testing.assert_array_equal(H.resize_np(full, (128, 96)), np.asarray(S.resize_area(full)))
    ml, mr = imgs[-2] > 120, imgs[-1] > 120
    for mode in ("union", "sum"):
        u = H.unify_np(ml, mr, imgs[-2], imgs[-1], mode=mode)
        np.testing.assert_array_equal(u, np.asarray(D.unify(ml, mr, imgs[-2], imgs[-1], mode=mode)))
        e = H.canny_np(u, 100, 200)
        np.testing.assert_array_equal(e, np.asarray(D.canny(u, low=100, high=200)))
        np.testing.assert_allclose(
            H.svd_features_np(e, n_features=10, drop_below=1.0),
            np.asarray(D.svd_features(e, n_features=10, drop_below=1.0)),
            rtol=1e-10,
            atol=1e-12,
        )
    p = D.init_mlp(jax.random.key(0), n_hidden=18)
    x = rng.uniform(-1, 1, (7, 10))
    np.testing.assert_allclose(
        H.mlp_forward_np(D.params_to_weights(p), x), np.asarray(D.mlp_forward(p, x)), rtol=1e-13
    )


CONFIGS = [
    "cobra",
    "scara",
    {"threshold": "otsu"},
    {
        "unify": "sum",
        "blob_only": False,
        "gaussian": {"ksize": 3, "sigma": 0.8, "mask": "above_mean"},
    },
    {"resize": None, "gaussian": None, "threshold": "otsu", "combine": "min"},
]


def _compare(a: dict, b: dict):
    assert a["found"] == b["found"] and a["reason"] == b["reason"]
    assert a["n_blobs"] == b["n_blobs"] and a["blob_area_px"] == b["blob_area_px"]
    np.testing.assert_allclose(a["threshold"], b["threshold"], rtol=RTOL)
    np.testing.assert_allclose(a["angle_rad"], b["angle_rad"], rtol=RTOL, atol=1e-9)
    np.testing.assert_allclose(a["features"], b["features"], rtol=RTOL, atol=1e-9)
    if a["found"]:
        np.testing.assert_allclose(a["centroid_px"], b["centroid_px"], rtol=RTOL)
        np.testing.assert_allclose(a["z_m"], b["z_m"], rtol=RTOL)
    else:
        assert a["centroid_px"] is b["centroid_px"] is None and a["z_m"] is b["z_m"] is None


@pytest.mark.parametrize("config", CONFIGS, ids=["cobra", "scara", "otsu", "sum", "full"])
def test_hema_locate_parity(config):
    rng = np.random.default_rng(1)
    p = D.init_mlp(jax.random.key(2), n_hidden=5)
    cfg = H.normalize_config(config)
    fs = [[0.0] * 10, list(np.linspace(5, 30, 10))]
    cfg["feature_scale"] = fs
    w = D.params_to_weights(p)
    pairs = [
        (drawn_scene(1), drawn_scene(1, shift=-12)),
        (simple_scene(), simple_scene(shift=-8)),
        tuple(rng.integers(0, 256, (2, 480, 640), dtype=np.uint8)),
    ]
    found = []
    for left, right in pairs:
        a = H.hema_locate_np(left, right, config=cfg, weights=w)
        b = D.hema_locate(left, right, config=cfg, weights=w)
        _compare(a, b)
        found.append(a["found"])
    assert found[0]  # the cluttered drawn scene is found with every config


def test_config_validation():
    assert H.normalize_config("cobra")["combine"] == "min"
    assert H.normalize_config({"preset": "scara", "unify": "sum"})["unify"] == "sum"
    bad = [
        {"threshold": "mean"},
        {"combine": "avg"},
        {"resize": [100]},
        {"gaussian": {"ksize": 4}},
        {"canny": [200, 100]},
        {"z_scale": [0.5, 0.3]},
        {"feature_scale": [[0] * 9, [1] * 9]},
        {"nope": 1},
        "bogus",
    ]
    for c in bad:
        with pytest.raises(InputError):
            H.normalize_config(c)
    with pytest.raises(InputError, match="differ in size"):
        H.hema_locate_np(
            np.zeros((4, 5), np.uint8), np.zeros((5, 4), np.uint8), config={}, weights={}
        )
