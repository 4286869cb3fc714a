"""Calibration: real images against OpenCV, truth recovery, the solver against optimistix."""

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from binjax.calib import (
    DEFAULT_RIG,
    FreeMask,
    Observations,
    calibrate,
    chessboard_points,
    detect_views,
    reprojection_errors,
    seed_rig,
    solve,
    synthetic_capture,
)
from binjax.errors import InputError
from binjax.experiments.calibration import opencv_stereo
from binjax.targets import load_target

P = np.asarray(chessboard_points())
SIZES = [(640, 480), (640, 480)]


def _inside(q_true):
    q = np.asarray(q_true)
    return ((q[..., 0] > 0) & (q[..., 0] < 639) & (q[..., 1] > 0) & (q[..., 1] < 479)).astype(float)


def _shared(params):
    return np.r_[np.asarray(params.intrinsics).ravel(), np.asarray(params.rt_cam_cam0).ravel()]


@pytest.fixture(scope="module")
def real_corners():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    d = root / "opencv_stereo_chessboard"
    if not d.is_dir():
        pytest.skip(f"real data not available: {d} does not exist")
    target = load_target("chessboard_9x6_25mm")
    q, seen, sizes, names, failed = detect_views(
        target, [str(d / "left*.jpg"), str(d / "right*.jpg")], progress=False
    )
    return q, seen, sizes, names, target


def test_real_stereo_matches_opencv(real_corners):
    """Same corners, same objective: RMS <= OpenCV's + 0.5 %, baseline within 0.5 mm, and
    OpenCV's intrinsics within 3 sigma of binjax's (binjax's own covariance)."""
    q, seen, sizes, names, target = real_corners
    assert seen.all(), "every pair of the OpenCV sample set has a full board"
    cv = opencv_stereo(q, seen, target.points, sizes[0], "opencv5")
    cal = calibrate(
        q, seen, target.points, lensmodel="opencv5", imagersizes=sizes, outlier_sigma=np.inf
    )
    assert cal.n_outliers == 0
    assert cal.rms_px() <= cv["rms_px"] * 1.005
    baseline = np.linalg.norm(cal.T_cam_cam0(1)[:3, 3])
    assert abs(baseline - np.linalg.norm(cv["T"])) < 0.5e-3
    sig = cal.intrinsics_sigma()
    for k in range(2):
        ours = np.asarray(cal.cameras[k].intrinsics)
        K, D = cv["K"][k], cv["D"][k]
        theirs = np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], D[:5]]
        np.testing.assert_array_less(np.abs(ours - theirs), 3 * sig[k])


def test_real_stereo_outlier_rule_keeps_geometry(real_corners):
    """With the default rule a few points go; the baseline stays within 0.5 mm of OpenCV's."""
    q, seen, sizes, _, target = real_corners
    cv = opencv_stereo(q, seen, target.points, sizes[0], "opencv5")
    cal = calibrate(q, seen, target.points, lensmodel="opencv5", imagersizes=sizes)
    assert 0 < cal.n_outliers < 0.05 * seen.sum()
    assert cal.rms_px() < cv["rms_px"]
    baseline = np.linalg.norm(cal.T_cam_cam0(1)[:3, 3])
    assert abs(baseline - np.linalg.norm(cv["T"])) < 0.5e-3


def _synthetic(seed, n_views=10, noise=0.3):
    # one shape for most tests, so the jitted solver compiles once per session
    truth, q_true, q = synthetic_capture(jax.random.key(seed), n_views=n_views, noise_px=noise)
    return truth, np.array(q), _inside(q_true)


def test_solver_reaches_the_optimum_optimistix_finds():
    """The structured LM and optimistix's dense LM minimise the same cost to the same point."""
    truth, q, seen = _synthetic(1)
    seed = jax.tree.map(jnp.asarray, seed_rig(q, seen, P, SIZES, lensmodel="opencv5"))
    obs = Observations(jnp.asarray(q), jnp.asarray(seen), jnp.asarray(P))
    ours, info = jax.jit(solve, static_argnames="lensmodel")(seed, obs, lensmodel="opencv5")
    assert bool(info.converged)

    def fn(params, _):
        return reprojection_errors(params, obs, lensmodel="opencv5")

    sol = optx.least_squares(
        fn, optx.LevenbergMarquardt(rtol=1e-12, atol=1e-12), seed, max_steps=500
    )
    cost_ref = 0.5 * float(jnp.sum(fn(sol.value, None) ** 2))
    assert float(info.cost) <= cost_ref * (1 + 1e-9)
    np.testing.assert_allclose(_shared(ours), _shared(sol.value), rtol=1e-6, atol=1e-9)


def test_solve_jit_equals_eager_and_vmap_equals_loop():
    problems = [_synthetic(s) for s in (2, 3)]
    seeds, obss = [], []
    for _, q, seen in problems:
        seeds.append(jax.tree.map(jnp.asarray, seed_rig(q, seen, P, SIZES, lensmodel="opencv5")))
        obss.append(Observations(jnp.asarray(q), jnp.asarray(seen), jnp.asarray(P)))
    jitted = jax.jit(solve, static_argnames="lensmodel")
    loop = [jitted(s, o, lensmodel="opencv5")[0] for s, o in zip(seeds, obss, strict=True)]
    eager = solve(seeds[0], obss[0], lensmodel="opencv5")[0]
    np.testing.assert_allclose(_shared(eager), _shared(loop[0]), rtol=1e-9)
    stack = lambda xs: jax.tree.map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    batched = jax.jit(jax.vmap(lambda s, o: solve(s, o, lensmodel="opencv5")[0]))(
        stack(seeds), stack(obss)
    )
    for i in range(2):
        np.testing.assert_allclose(
            _shared(jax.tree.map(lambda x, i=i: x[i], batched)), _shared(loop[i]), rtol=1e-9
        )


def test_fixed_parameters_stay_fixed():
    truth, q, seen = _synthetic(4)
    seed = seed_rig(q, seen, P, SIZES, lensmodel="opencv5")
    seed = type(seed)(
        np.stack([seed.intrinsics[0], np.asarray(truth.intrinsics[1])]),
        seed.rt_cam_cam0,
        seed.rt_cam0_target,
    )
    free = FreeMask(
        jnp.array([np.ones(9), np.zeros(9)]), jnp.ones((1, 6)), jnp.ones(seed.rt_cam0_target.shape)
    )
    cal = calibrate(q, seen, P, lensmodel="opencv5", imagersizes=SIZES, seed=seed, fixed=free)
    np.testing.assert_array_equal(np.asarray(cal.params.intrinsics[1]), truth.intrinsics[1])
    assert np.all(cal.intrinsics_sigma()[1] == 0)
    assert np.all(cal.intrinsics_sigma()[0] > 0)


def test_gross_outliers_are_found_and_counted():
    truth, q, seen = _synthetic(5)
    rng = np.random.default_rng(5)
    idx = np.argwhere(seen > 0)[rng.choice(int(seen.sum()), 15, replace=False)]
    for c, v, p in idx:
        q[c, v, p] += rng.choice([-1, 1], 2) * rng.uniform(5, 20, 2)
    cal = calibrate(q, seen, P, lensmodel="opencv5", imagersizes=SIZES)
    dropped = np.argwhere((cal.seen > 0) & (cal.weight == 0))
    assert {tuple(x) for x in dropped} == {tuple(x) for x in idx}
    assert cal.report()["outliers"]["count"] == 15
    err = _shared(cal.params) - _shared(truth)
    assert np.all(np.abs(err) < 4 * np.sqrt(np.diag(cal.covariance)))


@pytest.mark.slow
def test_monte_carlo_truth_recovery():
    """Known rig, 20 views, 0.3 px noise, 50 trials (the report's own run, same key): every
    shared parameter within 3 sigma of the truth in >= 95 % of trials, and std of
    (estimate - truth) / sigma within 1/1.5 .. 1.5."""
    from binjax.experiments import calibration as experiment

    _, k_mc = jax.random.split(jax.random.key(0))  # as experiment.run(key=jax.random.key(0))
    mc = experiment.monte_carlo(k_mc, experiment.Config())
    assert mc["trials"] == 50 and mc["n_parameters"] == 24
    assert mc["fraction_within_3_sigma_min"] >= 0.95
    assert 1 / 1.5 < mc["std_z_min"] and mc["std_z_max"] < 1.5
    assert mc["claims_hold"]


def test_too_few_views_is_a_clear_error():
    truth, q, seen = _synthetic(6, n_views=2)
    with pytest.raises(InputError, match="usable views"):
        calibrate(q, seen, P, lensmodel="opencv5", imagersizes=SIZES)


@pytest.mark.parametrize("lensmodel", ["pinhole", "opencv4", "opencv8"])
def test_other_models_recover_a_noise_free_rig(lensmodel):
    """Noise-free data generated with each model is fitted to ~0 residual."""
    n = {"pinhole": 4, "opencv4": 8, "opencv8": 12}[lensmodel]
    intr = np.zeros((2, n))
    base = np.asarray(DEFAULT_RIG.intrinsics)
    intr[:, : min(n, 9)] = base[:, : min(n, 9)]
    rig = type(DEFAULT_RIG)(jnp.asarray(intr), DEFAULT_RIG.rt_cam_cam0, DEFAULT_RIG.rt_cam0_target)
    truth, q_true, _ = synthetic_capture(
        jax.random.key(7), rig=rig, n_views=10, noise_px=0.0, lensmodel=lensmodel
    )
    seen = _inside(q_true)
    cal = calibrate(
        np.asarray(q_true), seen, P, lensmodel=lensmodel, imagersizes=SIZES, outlier_sigma=np.inf
    )
    assert cal.rms_px() < 1e-6
    np.testing.assert_allclose(np.asarray(cal.params.intrinsics[:, :4]), intr[:, :4], rtol=1e-6)


def test_opencv_reference_is_independent():
    """Guard: the OpenCV helper used as the reference really calls cv2 (not binjax)."""
    truth, q, seen = _synthetic(8)
    full = np.ones_like(seen)
    q_true = np.asarray(synthetic_capture(jax.random.key(8), n_views=10, noise_px=0.0)[1])
    cv = opencv_stereo(q_true, full, P, (640, 480), "opencv5")
    assert cv["rms_px"] < 1e-3
    assert isinstance(cv["K"][0], np.ndarray) and cv2.__version__


@pytest.mark.parametrize("n_cams", [1, 3])
def test_mono_and_three_camera_rigs(n_cams):
    """N-camera calibration: 1 and 3 cameras recover a noise-free rig exactly."""
    base = np.asarray(DEFAULT_RIG.intrinsics)
    intr = np.stack([base[k % 2] + [k, -k, 2 * k, k, 0, 0, 0, 0, 0] for k in range(n_cams)])
    poses = np.array([[0.01, -0.02, 0.005, -0.08 * k, 0.001, 0.0005] for k in range(1, n_cams)])
    rig = type(DEFAULT_RIG)(
        jnp.asarray(intr), jnp.asarray(poses.reshape(-1, 6)), DEFAULT_RIG.rt_cam0_target
    )
    truth, q_true, _ = synthetic_capture(jax.random.key(9), rig=rig, n_views=10, noise_px=0.0)
    seen = _inside(q_true)
    cal = calibrate(
        np.asarray(q_true), seen, P, lensmodel="opencv5", imagersizes=[(640, 480)] * n_cams
    )
    assert cal.rms_px() < 1e-6
    np.testing.assert_allclose(_shared(cal.params), _shared(truth), rtol=1e-6, atol=1e-8)
    rep = cal.report()
    assert ("baseline_m" in rep) == (n_cams >= 2)


def test_reported_weights_are_those_of_the_last_fit():
    """With one outlier round the fit uses every detected point, and so does the report."""
    truth, q, seen = _synthetic(5)
    q[0, 0, 0] += 30.0
    cal = calibrate(q, seen, P, lensmodel="opencv5", imagersizes=SIZES, max_outlier_rounds=1)
    np.testing.assert_array_equal(cal.weight, cal.seen)
    assert cal.n_outliers == 0
