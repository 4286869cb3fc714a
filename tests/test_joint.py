"""The joint fit: its objective's gradient through the whole chain against float64 finite
differences, the pick point's Jacobian likewise, bad input refused before any work, and the
quick comparison's claims (sequential vs joint on synthetic truth)."""

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.experiments import joint as joint_experiment
from binjax.joint import (  # _fit, _model: the objective's internals, for the gradient checks
    _fit,
    _model,
    check_data,
    fit_joint,
    synthetic_joint,
)

LENS = "opencv5"


def _problem(robot, mode, **kw):
    """A small draw and its problem data linearised at the truth."""
    data, truth, picks = synthetic_joint(jax.random.key(3), robot=robot, mode=mode, n_views=4,
                                         n_bins=2, n_touch=3, n_picks=2, **kw)  # fmt: skip
    rt_bench = None
    if data.bench_q is not None:  # bench poses near their truth: any value is a valid point
        rt_bench = np.tile([0.1, -0.1, 0.2, 0.0, 0.0, 0.5], (data.bench_q.shape[1], 1))
    d = _fit.problem_data(
        data, intrinsics=truth.intrinsics, rt_cam_cam0=truth.rt_cam_cam0,
        H=truth.T_hand_eye, G=truth.T_anchor_target, rt_bench=rt_bench,
    )  # fmt: skip
    return data, truth, picks, _fit._jax(d)


@pytest.mark.parametrize("robot,mode,n_bench", [("arm", "eye-in-hand", 0),
                                                ("scara", "eye-to-hand", 2)])  # fmt: skip
def test_objective_gradient_matches_finite_differences(robot, mode, n_bench):
    """d residuals / d y (every block: cameras, extrinsics, hand-eye, anchor, robot poses,
    touch-offs, bench poses) vs central differences in float64, and the cost's gradient
    (``jax.grad``) vs J^T r of those differences."""
    _, _, _, d = _problem(robot, mode, n_bench=n_bench)
    n = _model.n_params(d)
    y = 1e-3 * jax.random.normal(jax.random.key(1), (n,))
    J = np.asarray(_model.jacobian_jit(y, d, mode=mode, lensmodel=LENS))
    r = np.asarray(_model.residuals_jit(y, d, mode=mode, lensmodel=LENS))
    g = np.asarray(_model.grad_jit(y, d, mode=mode, lensmodel=LENS))
    lay = _model.layout(d)
    idx = sorted({sl.start for sl in lay.values() if sl.stop > sl.start}
                 | {sl.stop - 1 for sl in lay.values() if sl.stop > sl.start})  # fmt: skip
    assert len(idx) >= 12
    J_fd = np.zeros((r.size, len(idx)))
    for c, i in enumerate(idx):
        e = jnp.zeros(n).at[i].set(1e-6)
        J_fd[:, c] = (np.asarray(_model.residuals_jit(y + e, d, mode=mode, lensmodel=LENS))
                      - np.asarray(_model.residuals_jit(y - e, d, mode=mode, lensmodel=LENS))
                      ) / 2e-6  # fmt: skip
        scale = max(1.0, np.abs(J_fd[:, c]).max())
        np.testing.assert_allclose(J[:, i], J_fd[:, c], atol=1e-5 * scale, err_msg=str(i))
    np.testing.assert_allclose(g[idx], J_fd.T @ r, rtol=1e-5, atol=1e-5 * np.abs(g).max())


@pytest.mark.parametrize("robot,mode", [("arm", "eye-in-hand"), ("scara", "eye-to-hand")])
def test_pick_point_jacobian_matches_finite_differences(robot, mode):
    """The pick point (camera -> triangulation -> hand-eye -> base frame) and its Jacobians
    in the parameters and the pixels vs central differences; at the truth with exact pixels
    (and exact robot poses) the point is the true one."""
    _, _, picks, d = _problem(robot, mode, n_bench=0, pose_noise_deg=0.0, pose_noise_mm=0.0)
    u0, u1, b = jnp.asarray(picks.u0_true[0]), jnp.asarray(picks.u1_true[0]), int(picks.bin[0])
    n = _model.n_params(d)
    y = jnp.zeros(n)
    p, Jy, Ju = _model.pick_jacobians(y, d, u0, u1, b, mode=mode, lensmodel=LENS)
    np.testing.assert_allclose(np.asarray(p), picks.p_base[0], atol=1e-9)

    pick = jax.jit(lambda y, u: _model.pick_point(y, d, u[:2], u[2:], b, mode=mode, lensmodel=LENS))

    def f(y, u):
        return np.asarray(pick(y, u))

    u = jnp.concatenate([u0, u1])
    for i in range(0, n, max(1, n // 15)):
        e = jnp.zeros(n).at[i].set(1e-6)
        fd = (f(y + e, u) - f(y - e, u)) / 2e-6
        np.testing.assert_allclose(np.asarray(Jy)[:, i], fd, atol=1e-6)
    for i in range(4):
        e = jnp.zeros(4).at[i].set(1e-4)
        fd = (f(y, u + e) - f(y, u - e)) / 2e-4
        np.testing.assert_allclose(np.asarray(Ju)[:, i], fd, atol=1e-8)


def test_bad_input_is_refused_with_the_fix():
    data, _, _ = synthetic_joint(jax.random.key(0), n_views=4, n_touch=3, n_picks=1)
    tq = np.concatenate([data.touch_q, data.touch_q[:1]])
    ts = np.concatenate([data.touch_seen, data.touch_seen[:1]])
    cases = {
        "different rigs": dataclasses.replace(data, touch_q=tq, touch_seen=ts),
        "millimetres": dataclasses.replace(data, touch_base=1e3 * data.touch_base),
        "outside camera 0": dataclasses.replace(data, touch_q=data.touch_q * 3.0),
        "flange pose": dataclasses.replace(data, T_base_flange_bin=None),
    }
    for want, bad in cases.items():
        with pytest.raises(InputError, match=want):
            check_data(bad, "eye-in-hand")
    with pytest.raises(InputError, match="mode"):
        check_data(data, "eye-on-hand")


@pytest.mark.slow
@pytest.mark.xdist_group("joint")
def test_joint_quick_makes_its_claims(reproduce_quick):
    """``binjax reproduce joint --quick`` (key 0): every claim holds on the quick config and
    the report states each one; the metrics the results promise are there."""
    out = reproduce_quick("joint")
    body = json.loads((out / "results.json").read_text())
    report = (out / "report.md").read_text()
    hold, text = body["claims"]["hold"], body["claims"]["text"]
    assert set(hold) == set(joint_experiment.CLAIMS)
    assert all(hold.values()), {k: text[k] for k, v in hold.items() if not v}
    for t in text.values():
        assert t in report
    for m in ("handeye_translation_error_mm", "pick_error_mm", "pick_success_rate"):
        for method in ("sequential", "joint"):
            assert f"{m}_{method}" in body["metrics"]
    assert body["metrics"]["sigma_ratio_joint"]["value"] > 0
    curve = body["touch_curve"]
    assert curve[0]["touch_offs"] == 0 and "touch-offs instead" in curve[0]["refused"]
    assert (out / "figures" / "joint-joint.png").stat().st_size > 0


@pytest.fixture(scope="module")
def arm_fit():
    """A small eye-in-hand draw (key 5) and its joint fit."""
    clean, truth, picks = synthetic_joint(jax.random.key(5), n_views=6, n_touch=4, n_picks=3)
    return clean, truth, picks, fit_joint(clean, mode="eye-in-hand", lensmodel=LENS)


def test_outliers_are_dropped_and_the_fit_is_the_clean_one(arm_fit):
    """3 % of camera 1's target points moved by 15 px: the rule drops exactly those, and the
    hand-eye lands within one reported sigma of the fit to the clean data; without the rule
    it is several sigmas off (so the test can fail)."""
    clean, _, _, ref = arm_fit
    rng = np.random.default_rng(0)
    q, seen = clean.q.copy(), clean.seen
    idx = np.flatnonzero(seen[1].ravel() > 0)
    bad = rng.choice(idx, size=int(0.03 * idx.size), replace=False)
    flat = q[1].reshape(-1, 2)
    flat[bad] += 15.0 * np.stack([np.cos(bad), np.sin(bad)], axis=1)
    q[1] = flat.reshape(q[1].shape)
    dirty = dataclasses.replace(clean, q=q)
    fit = fit_joint(dirty, mode="eye-in-hand", lensmodel=LENS, seed=ref)
    raw = fit_joint(dirty, mode="eye-in-hand", lensmodel=LENS, seed=ref, outlier_sigma=np.inf)
    assert fit.n_outliers == bad.size and raw.n_outliers == 0
    sig_t = np.sqrt(np.diag(ref.covariance))[slice(*ref.layout["hand_eye"])][3:]
    d_fit = np.abs(fit.T_hand_eye[:3, 3] - ref.T_hand_eye[:3, 3]) / sig_t
    d_raw = np.abs(raw.T_hand_eye[:3, 3] - ref.T_hand_eye[:3, 3]) / sig_t
    assert d_fit.max() < 1.0, d_fit
    assert d_raw.max() > 3.0, d_raw


def test_the_sigma_map_is_the_pick_covariance_at_its_nodes(arm_fit):
    """RigChain.project and RigChain.pick invert each other (a node's pixels triangulate back
    to the node, 1e-9 m), the projection of the true points lies within 1 px of their exact
    pixels, the map's covariance at a node is pick's at that node's pixels, and the runtime's
    interpolation returns it there (and stays between its neighbours off the nodes)."""
    from binjax.runtime._uncertainty import pick_covariance

    _, _, picks, fit = arm_fit
    b = int(picks.bin[0])
    u = fit.project(picks.p_base[picks.bin == b], b)
    np.testing.assert_allclose(u[0], picks.u0_true[picks.bin == b], atol=1.0)
    np.testing.assert_allclose(u[1], picks.u1_true[picks.bin == b], atol=1.0)
    p = picks.p_base[0]
    lo, hi = p - [0.02, 0.03, 0.01], p + [0.02, 0.03, 0.01]
    m = fit.sigma_map(lo, hi, shape=(3, 4, 2), bin=b)
    assert m["cov"].shape == (3, 4, 2, 3, 3)
    for idx in [(0, 0, 0), (1, 2, 1), (2, 3, 0)]:
        shape = (3, 4, 2)
        X = np.array([np.linspace(lo[a], hi[a], shape[a])[idx[a]] for a in range(3)])
        uk = fit.project(X[None], b)
        pt, C = fit.pick(uk[0, 0], uk[1, 0], b)
        np.testing.assert_allclose(pt, X, atol=1e-9)
        np.testing.assert_allclose(m["cov"][idx], C, rtol=1e-9, atol=1e-16)
        np.testing.assert_allclose(pick_covariance(m, X), C, rtol=1e-9, atol=1e-16)
    mid = pick_covariance(m, 0.5 * (lo + hi))
    s = np.sqrt(np.linalg.eigvalsh(m["cov"].reshape(-1, 3, 3))[:, -1])
    assert s.min() - 1e-12 <= np.sqrt(np.linalg.eigvalsh(mid)[-1]) <= s.max() + 1e-12
    with pytest.raises(InputError, match="max > min"):
        fit.sigma_map(hi, lo)
