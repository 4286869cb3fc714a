"""The calibration experiment's comparisons and figures: binjax vs mrcal's own optimizer on the
OpenCV stereo set, the projection-uncertainty map, the rerun recording and ``run(QUICK)``.

mrcal and binjax minimise the same objective here (mrcal: outlier rejection and
regularisation off; binjax: ``outlier_sigma=inf``), so their optima must agree.
"""

from pathlib import Path

import jax
import matplotlib.figure
import numpy as np
import pytest

from binjax.calib import calibrate, chessboard_points, seed_rig, synthetic_capture
from binjax.experiments import calibration as exp

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
STEREO = REALDATA / "opencv_stereo_chessboard"


@pytest.fixture(scope="module")
def real_cal():
    """binjax's calibration of the OpenCV stereo set (no outlier rejection), and its inputs."""
    if not STEREO.is_dir():
        pytest.skip(f"real data not available: {STEREO} does not exist")
    from binjax.calib import detect_views
    from binjax.targets import load_target

    target = load_target("chessboard_9x6_25mm")
    patterns = [str(STEREO / "left*.jpg"), str(STEREO / "right*.jpg")]
    q, seen, sizes, names, _ = detect_views(target, patterns, progress=False)
    cal = calibrate(
        q,
        seen,
        target.points,
        lensmodel="opencv5",
        imagersizes=sizes,
        view_names=names,
        outlier_sigma=float("inf"),
    )
    return cal, sizes


@pytest.fixture(scope="module")
def real_mrcal(real_cal):
    cal, sizes = real_cal
    # mrcal starts from binjax's OpenCV seed, not from binjax's optimum
    seed = seed_rig(cal.q, cal.seen, cal.p_target, sizes, lensmodel="opencv5")
    return exp.mrcal_stereo(cal.q, cal.seen, cal.p_target, sizes[0], "opencv5", seed)


def test_mrcal_agrees_with_binjax_on_real_set(real_cal, real_mrcal):
    cal, _ = real_cal
    mr = real_mrcal
    assert cal.n_outliers == 0 and mr["n_outliers"] == 0
    # mrcal's own figure is per coordinate: sqrt(2) times smaller than OpenCV's convention
    assert mr["rms_px"] == pytest.approx(np.sqrt(2) * mr["rms_px_mrcal"], rel=1e-6)
    assert cal.rms_px() == pytest.approx(mr["rms_px"], rel=5e-3)
    baseline = cal.report()["baseline_m"]
    assert abs(baseline - mr["baseline_m"]) < 0.5e-3
    # the OpenCV-sample reference figures: RMS 0.445 px, baseline 83.45 mm
    assert 0.40 < mr["rms_px"] < 0.50 and abs(mr["baseline_m"] - 0.08345) < 1e-3
    for k in range(2):
        np.testing.assert_allclose(
            mr["intrinsics"][k][:4], np.asarray(cal.cameras[k].intrinsics[:4]), atol=0.1
        )


def test_comparison_table_rows(real_cal, real_mrcal):
    cal, sizes = real_cal
    cv = exp.opencv_stereo(cal.q, cal.seen, cal.p_target, sizes[0], "opencv5")
    rows = exp.comparison_table(cal, cv, real_mrcal)
    assert [r["parameter"] for r in rows][0].startswith("RMS px")
    assert [r["parameter"] for r in rows][-1] == "baseline mm"
    assert len(rows) == 1 + 4 * 2 + 1
    for r in rows:
        assert {"binjax", "cv2.stereoCalibrate", "mrcal"} <= set(r)
    rms = rows[0]
    assert rms["cv2.stereoCalibrate"] == pytest.approx(rms["mrcal"], rel=5e-3)
    assert rows[-1]["binjax"] == pytest.approx(rows[-1]["mrcal"], abs=0.5)


def test_uncertainty_map_finite_and_positive(real_cal):
    cal, _ = real_cal
    for k in range(2):
        u, v, sigma = exp.projection_uncertainty(cal, k, nx=16, ny=12)
        assert sigma.shape == (12, 16) and u.shape == (16,) and v.shape == (12,)
        assert np.all(np.isfinite(sigma)) and np.all(sigma > 0)
        # grows from the middle of the image towards its corners, which no view covered
        assert sigma[0, 0] > sigma[6, 8] and sigma[-1, -1] > sigma[6, 8]
    fig = exp.uncertainty_figure(cal, 0, nx=16, ny=12)
    assert isinstance(fig, matplotlib.figure.Figure)


def test_uncertainty_at_principal_point_is_the_centre_block(real_cal):
    # at q = (cx, cy) the ray is the optical axis: dq/d(cx, cy) = I and every other
    # intrinsic has zero derivative, so S is exactly the (cx, cy) block of the covariance
    cal, _ = real_cal
    n = cal.params.intrinsics.shape[1]
    for k in range(2):
        intr = np.asarray(cal.cameras[k].intrinsics)
        C = cal.covariance[k * n : (k + 1) * n, k * n : (k + 1) * n]
        var, _ = exp._projection_variance(intr[None, 2:4], intr, C, 1.0, "opencv5")
        assert float(var[0]) == pytest.approx(np.linalg.eigvalsh(C[2:4, 2:4])[-1], rel=1e-6)


def test_rerun_recording_written(real_cal, tmp_path):
    cal, _ = real_cal
    path = exp.log_board_poses_rerun(cal, tmp_path / "sub" / "poses.rrd")
    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:3] == b"RRF"  # rerun's file magic


def test_mrcal_synthetic_with_partial_views():
    # points outside the image are not seen: mrcal gets them as weight -1
    truth, q_true, q = synthetic_capture(jax.random.key(3), n_views=12, noise_px=0.3)
    q, q_true = np.asarray(q), np.asarray(q_true)
    seen = exp._inside(q_true)
    sizes = [(640, 480)] * 2
    p = np.asarray(chessboard_points())
    cal = calibrate(q, seen, p, lensmodel="opencv5", imagersizes=sizes, outlier_sigma=np.inf)
    seed = seed_rig(cal.q, cal.seen, p, sizes, lensmodel="opencv5")
    mr = exp.mrcal_stereo(cal.q, cal.seen, p, sizes[0], "opencv5", seed)
    assert cal.rms_px() == pytest.approx(mr["rms_px"], rel=5e-3)
    assert abs(cal.report()["baseline_m"] - mr["baseline_m"]) < 0.5e-3
    with pytest.raises(Exception, match="views"):
        exp.mrcal_stereo(cal.q[:, :5], cal.seen[:, :5], p, sizes[0], "opencv5", seed)


def test_run_quick_returns_figures_and_rms():
    res = exp.run(exp.QUICK, key=jax.random.key(0))
    assert res.figures and all(
        isinstance(f, matplotlib.figure.Figure) for f in res.figures.values()
    )
    assert "RMS" in res.markdown
    assert f"{res.results['binjax']['rms_px']:.4f}" in res.markdown
