"""Paper 003's reproduction (``binjax reproduce faibish``): the sorting world's objects and
probe against their stated physics, the feature vector against the library's full-image
functions, the paper window, and the quick run's claims, report and metrics."""

import jax
import numpy as np
import pytest

from binjax.classify import msr_filter
from binjax.errors import InputError
from binjax.experiments import faibish as F
from binjax.synth import (
    PAPER_LABELS,
    PROBE_PAD_SPACING_M,
    SORT_CLASSES,
    SORT_MATERIALS,
    pads_on_object,
    probe_reads,
    sort_frames,
    sort_objects,
)
from binjax.texture import FEATURE_NAMES, glcm, glcm_features, object_features, shape_features

pytestmark = pytest.mark.xdist_group("faibish")


def test_objects_are_deterministic_and_cover_every_class():
    a = sort_objects(jax.random.key(3), 400)
    b = sort_objects(jax.random.key(3), 400)
    np.testing.assert_array_equal(a.size_m, b.size_m)
    np.testing.assert_array_equal(a.material, b.material)
    counts = np.bincount(a.label, minlength=len(SORT_CLASSES))
    assert np.all(counts > 50), counts  # uniform over 5 classes: 80 expected each
    np.testing.assert_array_equal(a.paper, np.isin(a.label, PAPER_LABELS))
    piles = a.sheets > 0
    for m in ("office", "newsprint", "magazine"):
        sel = (a.material == m) & piles
        t = SORT_MATERIALS[m].thickness_m
        np.testing.assert_allclose(a.size_m[sel, 2], a.sheets[sel] * t)
    assert np.all(np.isnan(a.speed_m_s[a.material == "cloth"]))
    assert np.all(a.size_m[:, 0] >= a.size_m[:, 1])
    with pytest.raises(InputError, match="n must be"):
        sort_objects(jax.random.key(0), 0)
    with pytest.raises(InputError, match="unknown classes"):
        sort_objects(jax.random.key(0), 3, classes=[7])


def test_frames_hold_every_object_once_without_overlap():
    objs = sort_objects(jax.random.key(1), 23)
    frames = sort_frames(jax.random.key(2), objs, per_frame=4)
    idx = np.concatenate([f.index for f in frames])
    np.testing.assert_array_equal(np.sort(idx), np.arange(23))
    for f in frames:
        assert f.scene.n_slots == 4 and len(f.index) <= 4
        c = f.T_belt_obj[:, :2, 3]
        r = 0.5 * np.hypot(objs.size_m[f.index, 0], objs.size_m[f.index, 1])
        for i in range(len(c)):
            for j in range(i):
                assert np.linalg.norm(c[i] - c[j]) >= r[i] + r[j] + 0.015 - 1e-12
    assert len({f.scene.textures_used for f in frames}) == 1  # one compiled render


def test_probe_physics_and_the_papers_69_ns():
    """A 0.10 mm sheet at 1450 m/s reads 69 ns (the paper's example); without outliers the
    reads scatter by the read noise; a pad off the object or cloth reads nothing."""
    x = probe_reads(jax.random.key(0), 1.0e-4, 1450.0, n=2000, outlier_p=0.0)
    assert abs(np.mean(x) - 68.97) < 0.1 and abs(np.std(x) - 1.0) < 0.05
    assert np.all(np.isnan(probe_reads(jax.random.key(0), 1e-4, 1450.0, on_object=False)))
    assert np.all(np.isnan(probe_reads(jax.random.key(0), 2e-3, np.nan)))
    y = probe_reads(jax.random.key(1), 1.0e-4, 1450.0, n=4000, outlier_p=0.15,
                    outlier_ns=(50.0, 200.0))  # fmt: skip
    frac = np.mean(np.abs(y - 68.97) > 10)
    assert 0.12 < frac < 0.18, frac
    # the MSR filter on one outlier-laden window: within 2 ns where the mean is not
    w = np.full(10, 69.0) + np.random.default_rng(0).normal(0, 1.0, 10)
    w[[3, 7]] += [150.0, -60.0]
    assert abs(float(msr_filter(w).estimate) - 69.0) < 2.0
    assert abs(np.mean(w) - 69.0) > 8.0


def test_pads_on_object():
    size = np.array([0.10, 0.06, 0.001])
    assert pads_on_object([0.0, 0.0], 0.0, size)
    # along the long side the pads reach +-20 mm + the pad radius: 50 - 26 = 24 mm of slack
    assert pads_on_object([0.023, 0.0], 0.0, size)
    assert not pads_on_object([0.025, 0.0], 0.0, size)
    # turned 90 deg the pads lie across the 60 mm side: 30 - 26 = 4 mm of slack
    assert pads_on_object([0.0, 0.003], np.pi / 2, size)
    assert not pads_on_object([0.0, 0.005], np.pi / 2, size)
    small = np.array([PROBE_PAD_SPACING_M, 0.02, 0.001])
    assert not pads_on_object([0.0, 0.0], 0.0, small)


def test_object_features_equal_the_full_image_functions():
    """The crop, padding and quantisation of ``object_features`` change nothing: its 11
    values equal ``shape_features`` and ``glcm_features`` (both tested against scikit-image)
    on the whole image with the object's mask."""
    rng = np.random.default_rng(4)
    gray = rng.integers(0, 256, (120, 160)).astype(np.uint8)
    yy, xx = np.mgrid[0:120, 0:160]
    mask = ((xx - 70) / 40.0) ** 2 + ((yy - 60) / 25.0) ** 2 <= 1.0
    got = np.asarray(object_features(gray, mask, levels=16))
    s = shape_features(mask)
    P = glcm(gray.astype(np.int32) * 16 // 256, distances=(1,), angles=F_ANGLES, levels=16,
             symmetric=True, normed=True, mask=mask)  # fmt: skip
    f = glcm_features(P)
    want = [float(getattr(s, k)) for k in FEATURE_NAMES[:4]]
    want += [float(np.mean(getattr(f, k))) for k in FEATURE_NAMES[4:]]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError, match="mask is empty"):
        object_features(gray, np.zeros_like(mask))
    with pytest.raises(InputError, match="uint8"):
        object_features(gray.astype(np.float32), mask)


F_ANGLES = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)


def test_delay_window_holds_paper_and_no_nonpaper():
    d = np.array([10.0, 20.0, 70.0, 80.0, 90.0, 150.0, 400.0, 500.0, np.nan])
    p = np.array([False, False, True, True, True, False, True, True, True])
    lo, hi = F.fit_delay_window(d, p)
    assert (lo, hi) == (45.0, 120.0)
    with pytest.raises(InputError, match="no paper object"):
        F.fit_delay_window(d, np.zeros_like(p))


@pytest.fixture(scope="module")
def quick(faibish_quick):
    return faibish_quick


def test_quick_claims_hold(quick):
    """Every claim the quick run makes holds; the full-config ones are reported, not claimed."""
    hold = quick.results["claims"]["hold"]
    assert {k for k, v in hold.items() if v is None} == {"fisher_rates", "fused"}
    assert all(v for v in hold.values() if v is not None), hold


def test_quick_metrics_and_report_consistent(quick):
    m = quick.metrics
    for k in ("paper_missed_rate", "nonpaper_as_paper_rate", "paper_correct_rate_fused",
              "position_error_mm_median", "orientation_error_deg_median", "subframe_time_ms",
              "subframe_time_ms_runtime", "purity", "picks_per_minute"):  # fmt: skip
        assert k in m and m[k]["value"] is not None and np.isfinite(m[k]["value"]), k
    r = quick.results
    assert m["paper_missed_rate"]["value"] == r["classifiers"]["fisher"]["paper_missed_rate"]
    assert m["paper_missed_rate"]["paper"] == 0.08
    assert m["nonpaper_as_paper_rate"]["paper"] == 0.02
    assert r["found"]["test"] >= 0.9 * F.QUICK.n_test
    assert r["line"]["unknown_picked"] == 0
    md = quick.markdown
    assert "paper 003 (Fisher)" in md and "ZenRobotics" in md and "80 ms" in md
    assert f"{100 * r['fusion']['paper_correct_rate_fused']:.1f} %" in md
    assert "classes_positions" in quick.figures
    rt = r["timing"]["runtime"]
    assert rt["frames"] >= 1 and m["subframe_time_ms_runtime"]["value"] == rt["subframe_time_ms"]
    assert f"{rt['subframe_time_ms']:.2f} ms per occupied sub-frame" in md
    assert {"export.json", "weights.npz", "frames", "golden-locate.json"} <= set(quick.run_files)


def test_bad_config_is_refused():
    with pytest.raises(InputError, match="n_learn"):
        F.run(F.Config(n_learn=3), key=jax.random.key(0), progress=False)
    with pytest.raises(InputError, match="n_cube_views"):
        F.check_config(F.Config(n_cube_views=2))
