"""The soft-segment experiment: the gradient against finite differences, the hardened rule at
the paper's values against the paper's rule, and the QUICK run's claims and report. Its
differentiable pieces are binjax.segment's (``gaussian_blur`` with a JAX sigma,
``gaussian_taps``, ``soft_atot_level_windowed``), tested in tests/test_segment.py."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax.experiments import soft_segment as ss
from binjax.segment import atot_threshold, binarise, gaussian_blur, to_gray_levels


def _toy_pair(h: int = 24, w: int = 32):
    """A (2, h, w) uint8 pair: a bright block on a darker, shaded floor (the right image's
    block shifted 3 px), noise; its (2, h, w) bool truth."""
    rng = np.random.default_rng(7)
    yy, xx = np.mgrid[0:h, 0:w]
    imgs, truth = [], []
    for shift in (0, -3):
        top = (abs(xx - w // 2 - shift) <= 6) & (abs(yy - h // 2) <= 4)
        low = (abs(xx - 6 - shift) <= 4) & (abs(yy - 5) <= 3)
        img = 30 + 0.8 * xx + 60 * low + 140 * top + rng.normal(0, 4, (h, w))
        imgs.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
        truth.append(top)
    return np.stack(imgs), np.stack(truth)


def test_gradient_matches_finite_differences():
    pair, truth = _toy_pair()
    cfg = ss.Config(check_size=(32, 24))
    for params, tau in (((0.8, 15.0, 0.85), 1.0),):  # a generic point, a sharp-ish tau
        g = ss.gradient_check(cfg, pair, truth, params=params, tau=tau)
        assert np.linalg.norm(g["grad"]) > 1e-4  # a real slope, not a flat spot
        assert g["rel_error"] <= 1e-6, g
        big = np.abs(g["grad"]) > 1e-3 * np.linalg.norm(g["grad"])
        assert np.all(np.asarray(g["component_rel_error"])[big] <= 1e-6), g


def test_theta_round_trip():
    th = ss.theta_from_params(0.6, 40.0, 0.8, 61.0)
    a, b, s = (float(v) for v in ss.params_from_theta(th, 61.0))
    assert math.isclose(a, 0.6) and math.isclose(b, 40.0) and math.isclose(s, 0.8)


def test_paper_values_reproduce_the_paper_rule():
    """The hardened rule at (a, b, sigma) = (1, 0, 1) against binjax.segment's own hard path
    (gaussian_blur, to_gray_levels, atot_threshold, binarise) and against the experiment's
    paper masks (binjax.depth.preprocess on the full image): the same masks, the same IoU."""
    cfg = ss.QUICK
    data = ss.render_bins(jax.random.key(3), cfg, 2, progress=False)
    for i in range(2):
        small, truth = data["small"][i], data["truth"][i]
        proc = [to_gray_levels(gaussian_blur(small[c], ksize=5, sigma=1.0)) for c in (0, 1)]
        T = atot_threshold(proc[0], proc[1], combine="min")
        ref = np.stack([np.asarray(binarise(p, T)) for p in proc])
        one = (jnp.float64(1.0), jnp.float64(0.0), jnp.float64(1.0))
        mk, pr, T2 = ss.hard_pair(one, jnp.asarray(small), combine="min", ksize=5)
        assert float(T2) == float(T) == float(data["t_atot"][i])
        np.testing.assert_array_equal(np.asarray(pr), np.stack([np.asarray(p) for p in proc]))
        np.testing.assert_array_equal(np.asarray(mk), ref)
        np.testing.assert_array_equal(ref, data["paper"][i] > data["t_atot"][i])
        assert ss.iou(np.asarray(mk), truth).tolist() == ss.iou(ref, truth).tolist()
        assert 0 < ss.iou(ref, truth).mean() < 1  # a real, imperfect segmentation


@pytest.fixture(scope="module")
def quick():
    return ss.run(ss.QUICK, key=jax.random.key(0), progress=False)


@pytest.mark.slow
def test_quick_claims_hold(quick):
    hold = quick.results["claims"]["hold"]
    assert set(hold) == set(ss.CLAIMS)
    assert all(hold.values()), {k: v for k, v in hold.items() if not v}


@pytest.mark.slow
def test_quick_metrics_and_report_consistent(quick):
    r, m = quick.results, quick.metrics
    test = r["test"]
    n = ss.QUICK.n_test
    for k in ss.METHODS:
        per = np.asarray(test["per_bin"][k])
        assert per.shape == (n,) and np.all((0 <= per) & (per <= 1))
        assert math.isclose(m[f"heldout_iou_{k}"]["value"], per.mean(), rel_tol=1e-12)
        s = test["summary"][k]
        assert s["lo"] <= s["mean"] <= s["hi"] and s["n"] == n
    d = np.asarray(test["per_bin"]["tuned"]) - np.asarray(test["per_bin"]["paper"])
    assert math.isclose(m["heldout_iou_tuned_minus_paper"]["value"], d.mean(), abs_tol=1e-12)
    assert test["wins"] == int(np.sum(d > 0)) and test["losses"] == int(np.sum(d < 0))
    at = test["at_paper_values"]
    assert at["iou_at_paper_values"] == at["iou_paper"]
    a, b, sigma = r["fit"]["tuned"]
    assert (m["tuned_a"]["value"], m["tuned_b"]["value"], m["tuned_sigma_px"]["value"]) == (
        a,
        b,
        sigma,
    )
    assert sigma > 0 and len(r["fit"]["loss_curve"]) == ss.QUICK.steps
    assert m["gradient_rel_error"]["value"] <= ss.GRAD_RTOL
    md = quick.markdown
    for k in ss.METHODS:
        assert f"{test['summary'][k]['mean']:.3f}" in md
    assert "NOT MET" not in md and md.count(": holds") == len(ss.CLAIMS)
    assert set(quick.figures) == {"iou_loss"}
    json.dumps(quick.summary())  # JSON-ready
