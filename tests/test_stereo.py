"""binjax.stereo: triangulation and rectification against synthetic truth, OpenCV and mrcal.

Every test has an independent reference: points projected with ``binjax.camera.project``
from known 3-D points drawn with fixed keys, ``cv2.triangulatePoints`` / ``cv2.stereoRectify``
/ ``cv2.undistortPoints`` / ``cv2.initUndistortRectifyMap``, ``mrcal.triangulate_geometric``
/ ``mrcal.rectified_system`` / ``mrcal.stereo_range``, and the runtime's numpy twin.
"""

import inspect

import cv2
import jax
import jax.numpy as jnp
import mrcal
import numpy as np
import pytest

from binjax.camera import CameraModel, project
from binjax.lie import transform_point_rt
from binjax.runtime import triangulate_midpoint as triangulate_midpoint_np
from binjax.runtime._camera_np import CameraNP
from binjax.stereo import (
    MIN_ANGLE_RAD,
    STATUS_BEHIND,
    STATUS_NONFINITE,
    STATUS_PARALLEL,
    depth_from_disparity,
    disparity_from_depth,
    dlt_from_rays,
    midpoint_from_rays,
    rectification_maps,
    rectify,
    rectify_points,
    triangulate_dlt,
    triangulate_midpoint,
    triangulate_rectified,
    unrectify_points,
)

RT10_H = np.array([0.01, -0.03, 0.02, -0.07, 0.002, 0.003])  # camera 1 about 70 mm right
RT10_V = np.array([0.02, 0.01, -0.01, 0.003, -0.08, 0.002])  # camera 1 about 80 mm below
TIGHT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)


def _rig(lensmodel="opencv5", rt10=RT10_H):
    if lensmodel == "fisheye":
        d0, d1 = [0.02, -0.01, 0.003, -0.001], [0.015, -0.008, 0.002, 0.0]
    else:
        d0 = [-0.2, 0.05, 0.001, -0.0005, 0.01]
        d1 = [-0.18, 0.04, -0.001, 0.0007, 0.0]
    c0 = CameraModel(lensmodel, [600, 605, 320, 241, *d0], (640, 480))
    c1 = CameraModel(lensmodel, [610, 612, 318, 238, *d1], (640, 480), rt10)
    return c0, c1


def _points(key, n=200):
    """Points in camera 0 (m) seen by both cameras: z in [0.4, 1.2], |x/z| < 0.35, |y/z| < 0.25."""
    k1, k2 = jax.random.split(key)
    z = jax.random.uniform(k1, (n,), minval=0.4, maxval=1.2)
    uv = jax.random.uniform(k2, (n, 2), minval=-1.0, maxval=1.0) * jnp.array([0.35, 0.25])
    return jnp.concatenate([uv * z[:, None], z[:, None]], axis=1)


def _observe(c0, c1, p_ref):
    """Pixels of reference-frame points (camera 0's frame for a rig) in both cameras."""
    qs = []
    for c in (c0, c1):
        p_cam = jax.vmap(lambda p, c=c: transform_point_rt(c.rt_cam_ref, p))(p_ref)
        qs.append(project(p_cam, c.intrinsics, lensmodel=c.lensmodel))
    return tuple(qs)


def _batch(fn, c0, c1, q0, q1):
    return jax.vmap(lambda a, b: fn(c0, c1, a, b))(q0, q1)


def _np_camera(cam) -> CameraNP:
    return CameraNP(
        cam.lensmodel,
        np.asarray(cam.intrinsics, float),
        tuple(cam.imagersize),
        np.asarray(cam.rt_cam_ref, float),
    )


# ---------------------------------------------------------------- triangulation: truth


@pytest.mark.parametrize("lensmodel", ["opencv5", "fisheye"])
@pytest.mark.parametrize("fn", [triangulate_midpoint, triangulate_dlt])
def test_triangulation_recovers_synthetic_points(lensmodel, fn):
    """Noise-free pixels of known points (key 0) triangulate back to < 1e-9 m, all ``ok``."""
    c0, c1 = _rig(lensmodel)
    p = _points(jax.random.PRNGKey(0))
    q0, q1 = _observe(c0, c1, p)
    r = _batch(fn, c0, c1, q0, q1)
    assert bool(jnp.all(r.ok)), np.asarray(r.status)
    assert float(jnp.max(jnp.abs(r.p_cam0 - p))) < 1e-9
    assert float(jnp.max(r.gap_m)) < 1e-9
    assert r.p_cam0.dtype == jnp.float64


def test_explicit_pose_equals_pose_from_models():
    """``rt_cam1_cam0=`` overrides the models; a non-zero camera-0 pose composes correctly."""
    c0, c1 = _rig()
    p = _points(jax.random.PRNGKey(1), 20)
    q0, q1 = _observe(c0, c1, p)
    bare1 = CameraModel(c1.lensmodel, c1.intrinsics, c1.imagersize)
    r = jax.vmap(lambda a, b: triangulate_midpoint(c0, bare1, a, b, rt_cam1_cam0=RT10_H))(q0, q1)
    assert float(jnp.max(jnp.abs(r.p_cam0 - p))) < 1e-9
    # both cameras expressed in another reference frame: same rig, same points
    rt_cam0_ref = jnp.array([0.3, -0.2, 0.1, 0.5, -0.1, 2.0])
    from binjax.lie import compose_rt

    m0 = CameraModel(c0.lensmodel, c0.intrinsics, c0.imagersize, rt_cam0_ref)
    m1 = CameraModel(c1.lensmodel, c1.intrinsics, c1.imagersize, compose_rt(RT10_H, rt_cam0_ref))
    r2 = _batch(triangulate_dlt, m0, m1, q0, q1)
    assert float(jnp.max(jnp.abs(r2.p_cam0 - p))) < 1e-9


# ---------------------------------------------------------------- triangulation: OpenCV, mrcal


def _noisy(c0, c1, key, sigma=0.3):
    p = _points(key, 200)
    q0, q1 = _observe(c0, c1, p)
    k0, k1 = jax.random.split(jax.random.PRNGKey(7))
    return (
        p,
        q0 + sigma * jax.random.normal(k0, q0.shape),
        q1 + sigma * jax.random.normal(k1, q1.shape),
    )


def test_dlt_matches_cv2_triangulatePoints():
    """Noisy pixels (0.3 px): ``triangulate_dlt`` equals ``cv2.triangulatePoints`` with
    P0 = [I|0], P1 = [R|t] on ``cv2.undistortPoints`` (converged) normalised points."""
    c0, c1 = _rig()
    _, q0, q1 = _noisy(c0, c1, jax.random.PRNGKey(2))
    x0 = cv2.undistortPoints(np.asarray(q0)[:, None], c0.K, c0.distortion, None, None, None, TIGHT)
    x1 = cv2.undistortPoints(np.asarray(q1)[:, None], c1.K, c1.distortion, None, None, None, TIGHT)
    R = cv2.Rodrigues(RT10_H[:3])[0]
    P0 = np.eye(3, 4)
    P1 = np.column_stack([R, RT10_H[3:]])
    X = cv2.triangulatePoints(P0, P1, x0.reshape(-1, 2).T, x1.reshape(-1, 2).T)
    want = (X[:3] / X[3]).T
    got = np.asarray(_batch(triangulate_dlt, c0, c1, q0, q1).p_cam0)
    err = np.max(np.abs(got - want))
    assert err < 1e-9, err


def test_midpoint_matches_mrcal_triangulate_geometric():
    """Noisy pixels: ``triangulate_midpoint`` equals mrcal's "Mid" method on mrcal's rays."""
    c0, c1 = _rig()
    _, q0, q1 = _noisy(c0, c1, jax.random.PRNGKey(3))
    m = [
        mrcal.cameramodel(
            intrinsics=("LENSMODEL_OPENCV5", np.asarray(c.intrinsics)),
            imagersize=c.imagersize,
            rt_cam_ref=np.asarray(c.rt_cam_ref),
        )
        for c in (c0, c1)
    ]
    v0 = mrcal.unproject(np.asarray(q0), *m[0].intrinsics())
    v1 = mrcal.unproject(np.asarray(q1), *m[1].intrinsics())
    Rt01 = mrcal.compose_Rt(m[0].Rt_cam_ref(), m[1].Rt_ref_cam())
    want = mrcal.triangulate_geometric(v0, v1, Rt01=Rt01, v_are_local=True)
    got = _batch(triangulate_midpoint, c0, c1, q0, q1)
    assert bool(jnp.all(got.ok))
    err = np.max(np.abs(np.asarray(got.p_cam0) - want))
    assert err < 1e-9, err
    # the same rays through midpoint_from_rays
    r = jax.vmap(lambda a, b: midpoint_from_rays(a, b, jnp.asarray(RT10_H)))(v0, v1)
    assert np.max(np.abs(np.asarray(r.p_cam0) - want)) < 1e-12


# ---------------------------------------------------------------- jit, vmap


def test_jit_equals_eager():
    c0, c1 = _rig()
    p = _points(jax.random.PRNGKey(4), 3)
    q0, q1 = _observe(c0, c1, p)
    for fn in (triangulate_midpoint, triangulate_dlt):
        eager = fn(c0, c1, q0[0], q1[0])
        jitted = jax.jit(fn)(c0, c1, q0[0], q1[0])
        for a, b in zip(jax.tree.leaves(eager), jax.tree.leaves(jitted), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-15)
    args = (q0[0], q0[0] - jnp.array([40.0, 0.0]), 600.0, 0.07, q0[1], q0[1])
    eager = triangulate_rectified(*args)
    jitted = jax.jit(triangulate_rectified)(*args)
    for a, b in zip(jax.tree.leaves(eager), jax.tree.leaves(jitted), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13)
    d = jnp.array([-1.0, 0.0, 3.0, 40.0])
    np.testing.assert_allclose(
        jax.jit(depth_from_disparity)(d, 600.0, 0.07), depth_from_disparity(d, 600.0, 0.07)
    )
    re, rj = rectify(c0, c1), jax.jit(lambda a, b: rectify(a, b))(c0, c1)
    for a, b in zip(jax.tree.leaves(re), jax.tree.leaves(rj), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    qe = rectify_points(q0, c0, re, index=0)
    qj = jax.jit(lambda q: rectify_points(q, c0, re, index=0))(q0)
    np.testing.assert_allclose(qe, qj, rtol=1e-13)


def test_vmap_equals_python_loop_over_points_and_problems():
    c0, c1 = _rig()
    p = _points(jax.random.PRNGKey(5), 6)
    q0, q1 = _observe(c0, c1, p)
    for fn in (triangulate_midpoint, triangulate_dlt):
        batched = _batch(fn, c0, c1, q0, q1)
        for i in range(q0.shape[0]):
            one = fn(c0, c1, q0[i], q1[i])
            for a, b in zip(jax.tree.leaves(batched), jax.tree.leaves(one), strict=True):
                np.testing.assert_allclose(np.asarray(a)[i], np.asarray(b), rtol=1e-13, atol=1e-15)
    # vmap over whole problems: three rigs of the same shapes, one pixel pair each
    rigs = []
    for k, s in enumerate((1.0, 1.1, 0.9)):
        rt = RT10_H * np.array([1, s, 1, s, 1, 1])
        a, b = _rig(rt10=rt)
        a = CameraModel(a.lensmodel, a.intrinsics * (1 + 0.01 * k), a.imagersize)
        rigs.append((a, b))
    stack = lambda *xs: jnp.stack(xs)  # noqa: E731
    C0 = jax.tree.map(stack, *[r[0] for r in rigs])
    C1 = jax.tree.map(stack, *[r[1] for r in rigs])
    obs = [_observe(a, b, p[:1]) for a, b in rigs]
    Q0 = jnp.stack([o[0][0] for o in obs])
    Q1 = jnp.stack([o[1][0] for o in obs])
    for fn in (triangulate_midpoint, triangulate_dlt):
        batched = jax.vmap(fn)(C0, C1, Q0, Q1)
        for k, (a, b) in enumerate(rigs):
            one = fn(a, b, Q0[k], Q1[k])
            np.testing.assert_allclose(batched.p_cam0[k], one.p_cam0, rtol=1e-13)
            np.testing.assert_allclose(batched.p_cam0[k], p[0], atol=1e-9)
    # rectified triangulation over points
    ql = jnp.stack([q0[:, 0], q0[:, 1]], axis=1)
    qr = ql - jnp.array([30.0, 0.0])
    batched = jax.vmap(
        lambda a, b: triangulate_rectified(
            a, b, 600.0, 0.07, c0.intrinsics[2:4], c0.intrinsics[2:4]
        )
    )(ql, qr)
    for i in range(ql.shape[0]):
        one = triangulate_rectified(
            ql[i], qr[i], 600.0, 0.07, c0.intrinsics[2:4], c0.intrinsics[2:4]
        )
        np.testing.assert_allclose(batched.p_rect0[i], one.p_rect0, rtol=1e-13)


# ---------------------------------------------------------------- degenerate cases


def _degenerate_pairs(c0, c1):
    """(name, q0, q1, expected status): parallel (point 14 km away: angle 0.5 min_angle),
    exactly parallel (same direction), behind (diverging rays), NaN pixel."""
    R10 = cv2.Rodrigues(RT10_H[:3])[0]
    d = np.array([0.1, -0.05, 1.0])
    far = d / np.linalg.norm(d) * (0.07 / (0.5 * MIN_ANGLE_RAD))
    q0_far, q1_far = _observe(c0, c1, jnp.asarray(far)[None])
    q0_inf = project(jnp.asarray(d), c0.intrinsics, lensmodel=c0.lensmodel)
    q1_inf = project(jnp.asarray(R10 @ d), c1.intrinsics, lensmodel=c1.lensmodel)
    q0_n, q1_n = _observe(c0, c1, jnp.array([[0.05, 0.02, 0.8]]))
    return [
        ("near-parallel", q0_far[0], q1_far[0], STATUS_PARALLEL),
        ("parallel", q0_inf, q1_inf, None),  # PARALLEL, maybe with BEHIND (p ~ c1 / 2)
        ("behind", q0_n[0], q1_n[0] + jnp.array([80.0, 0.0]), STATUS_BEHIND),
        ("nan", q0_n[0].at[0].set(jnp.nan), q1_n[0], STATUS_NONFINITE),
    ]


@pytest.mark.parametrize("fn", [triangulate_midpoint, triangulate_dlt])
def test_degenerate_cases_are_flagged_never_nan(fn):
    c0, c1 = _rig()
    for name, q0, q1, want in _degenerate_pairs(c0, c1):
        r = fn(c0, c1, q0, q1)
        status = int(r.status)
        assert not bool(r.ok), name
        assert bool(jnp.all(jnp.isfinite(r.p_cam0))), name
        assert np.isfinite(float(r.gap_m)) and np.isfinite(float(r.angle_rad)), name
        if want is None:
            assert status & STATUS_PARALLEL, (name, status)
        else:
            assert status == want, (name, status)
        if name == "behind":
            assert (
                float(r.p_cam0[2]) < 0 or float(transform_point_rt(c1.rt_cam_ref, r.p_cam0)[2]) < 0
            )
        if name == "nan":
            assert float(jnp.max(jnp.abs(r.p_cam0))) == 0.0
    # rays straight from the definitions, identity rotation
    rt = jnp.array([0.0, 0.0, 0.0, -0.1, 0.0, 0.0])
    v = jnp.array([0.1, 0.0, 1.0])
    for f in (midpoint_from_rays, dlt_from_rays):
        r = f(v, v, rt)
        assert int(r.status) & STATUS_PARALLEL and bool(jnp.all(jnp.isfinite(r.p_cam0)))
        r = f(jnp.array([0.0, 0.0, 1.0]), jnp.array([0.0, 0.0, -1.0]), rt)  # ray 1 backwards
        assert int(r.status) & STATUS_BEHIND and bool(jnp.all(jnp.isfinite(r.p_cam0)))


def test_rectified_degenerate_disparities_are_flagged():
    c = jnp.array([320.0, 240.0])
    ql = jnp.array([350.0, 250.0])
    zero = triangulate_rectified(ql, ql, 600.0, 0.07, c, c)
    assert int(zero.status) == STATUS_PARALLEL and not bool(zero.ok)
    neg = triangulate_rectified(ql, ql + jnp.array([5.0, 0.0]), 600.0, 0.07, c, c)
    assert int(neg.status) == STATUS_BEHIND and float(neg.p_rect0[2]) < 0
    nan = triangulate_rectified(ql.at[1].set(jnp.nan), ql, 600.0, 0.07, c, c)
    assert int(nan.status) & STATUS_NONFINITE and float(jnp.max(jnp.abs(nan.p_rect0))) == 0.0
    for r in (zero, neg, nan):
        assert bool(jnp.all(jnp.isfinite(r.p_rect0)))
    z = depth_from_disparity(jnp.array([-2.0, 0.0, 6.0]), 600.0, 0.07)
    np.testing.assert_allclose(np.asarray(z), [0.0, 0.0, 7.0], rtol=1e-15)
    d = disparity_from_depth(jnp.array([-1.0, 0.0, 7.0]), 600.0, 0.07)
    np.testing.assert_allclose(np.asarray(d), [0.0, 0.0, 6.0], rtol=1e-15)


# ---------------------------------------------------------------- rectified Eq. 1


@pytest.mark.parametrize("zero_disparity", [True, False])
def test_rectified_eq1_recovers_points(zero_disparity):
    """Known points projected into the rectified cameras triangulate back (< 1e-9 m) by Eq. 1,
    and ``depth_from_disparity`` with Middlebury's ``doffs`` gives their z."""
    c0, c1 = _rig()
    rect = rectify(c0, c1, zero_disparity=zero_disparity)
    p_cam0 = _points(jax.random.PRNGKey(6), 100)
    p_rect0 = p_cam0 @ rect.R_rect0_cam0.T
    ql, qr = _observe(rect.camera0, rect.camera1, p_cam0)
    f, b = rect.camera0.intrinsics[0], rect.baseline_m
    cl, cr = rect.camera0.intrinsics[2:4], rect.camera1.intrinsics[2:4]
    assert float(jnp.max(jnp.abs(ql[:, 1] - qr[:, 1]))) < 1e-9  # rows match
    r = jax.vmap(lambda a, c: triangulate_rectified(a, c, f, b, cl, cr))(ql, qr)
    assert bool(jnp.all(r.ok))
    assert float(jnp.max(jnp.abs(r.p_rect0 - p_rect0))) < 1e-9
    # Eq. 1 literally, with the right pixel: the point in the right rectified frame
    d = ql[:, 0] - qr[:, 0] - (cl[0] - cr[0])
    eq1 = jnp.stack([b * (qr[:, 0] - cr[0]) / d, b * (qr[:, 1] - cr[1]) / d, f * b / d], axis=1)
    np.testing.assert_allclose(eq1, p_rect0 - jnp.array([b, 0.0, 0.0]), atol=1e-9)
    doffs = float(cr[0] - cl[0])
    assert (doffs == 0.0) == zero_disparity
    z = depth_from_disparity(ql[:, 0] - qr[:, 0], f, b, doffs_px=doffs)
    np.testing.assert_allclose(z, p_rect0[:, 2], rtol=1e-12)
    back = disparity_from_depth(z, f, b, doffs_px=doffs)
    np.testing.assert_allclose(back, ql[:, 0] - qr[:, 0], rtol=1e-10)


# ---------------------------------------------------------------- rectification: OpenCV


@pytest.mark.parametrize("rt10", [RT10_H, RT10_V], ids=["horizontal", "vertical"])
@pytest.mark.parametrize("zero_disparity", [True, False])
def test_rectify_matches_cv2_stereoRectify(rt10, zero_disparity):
    """R1, R2 equal ``cv2.stereoRectify``'s to 1e-12, f and P2's translation exactly; the
    principal points to 1e-3 px: OpenCV undistorts the four image corners with its default
    fixed 5 iterations (float32), which converged iterations on the same corners reproduce
    to 1e-6 px. Same image size, alpha = -1 (OpenCV's defaults)."""
    c0, c1 = _rig(rt10=rt10)
    rect = rectify(c0, c1, zero_disparity=zero_disparity)
    R = cv2.Rodrigues(rt10[:3])[0]
    flags = cv2.CALIB_ZERO_DISPARITY if zero_disparity else 0
    R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
        c0.K,
        c0.distortion,
        c1.K,
        c1.distortion,
        (640, 480),
        R,
        rt10[3:].reshape(3, 1),
        flags=flags,
    )
    assert np.max(np.abs(np.asarray(rect.R_rect0_cam0) - R1)) < 1e-12
    assert np.max(np.abs(np.asarray(rect.R_rect1_cam1) - R2)) < 1e-12
    P0m, P1m = np.asarray(rect.P0), np.asarray(rect.P1)
    np.testing.assert_allclose(P0m[:, [0, 1, 3]], P1[:, [0, 1, 3]], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(P1m[:, [0, 1, 3]], P2[:, [0, 1, 3]], rtol=1e-13, atol=1e-13)
    assert np.max(np.abs(P0m[:2, 2] - P1[:2, 2])) < 1e-3
    assert np.max(np.abs(P1m[:2, 2] - P2[:2, 2])) < 1e-3
    Qm = np.asarray(rect.Q)
    np.testing.assert_allclose(Qm[:3], Q[:3], atol=1e-3)
    np.testing.assert_allclose(Qm[3, :3], Q[3, :3], rtol=1e-12)
    # Q[3, 3] = (c0 - c1) / t: the principal points' 1e-3 px, over the baseline
    assert abs(Qm[3, 3] - Q[3, 3]) < 2e-3 / float(rect.baseline_m)
    assert bool(rect.vertical) == (rt10 is RT10_V)
    assert abs(float(rect.baseline_m) - np.linalg.norm(rt10[3:])) < 1e-12
    # OpenCV's own recipe with converged undistortion gives our principal points
    f = P0m[0, 0]
    corners = np.array([[0, 0], [639, 0], [0, 479], [639, 479]], np.float64)[:, None]
    cc = []
    for cam, Rk in ((c0, R1), (c1, R2)):
        x = cv2.undistortPoints(corners, cam.K, cam.distortion, None, None, None, TIGHT)
        X = cv2.convertPointsToHomogeneous(x).reshape(-1, 3)
        q = cv2.projectPoints(X, Rk, np.zeros(3), np.diag([f, f, 1.0]), None)[0].reshape(-1, 2)
        cc.append(np.array([319.5, 239.5]) - q.mean(0))
    axis = 0 if rect.vertical else 1
    if zero_disparity:
        cc = [0.5 * (cc[0] + cc[1])] * 2
    else:
        m = 0.5 * (cc[0][axis] + cc[1][axis])
        cc[0][axis] = cc[1][axis] = m
    assert np.max(np.abs(P0m[:2, 2] - cc[0])) < 1e-6
    assert np.max(np.abs(P1m[:2, 2] - cc[1])) < 1e-6


def test_rectified_pixels_and_maps_match_opencv():
    """``rectify_points`` equals ``cv2.undistortPoints(q, K, D, R, P)`` (converged) with our
    R/P to 1e-9 px and with OpenCV's R/P to 1e-3 px (its principal points, see above);
    ``rectification_maps`` equals ``cv2.initUndistortRectifyMap(..., CV_32FC1)`` exactly with
    our R/P; ``unrectify_points`` inverts ``rectify_points``; rectified rows of corresponding
    points agree."""
    c0, c1 = _rig()
    rect = rectify(c0, c1)
    R = cv2.Rodrigues(RT10_H[:3])[0]
    R1, R2, P1, P2, _, _, _ = cv2.stereoRectify(
        c0.K, c0.distortion, c1.K, c1.distortion, (640, 480), R, RT10_H[3:].reshape(3, 1)
    )
    q = jax.random.uniform(jax.random.PRNGKey(8), (300, 2)) * jnp.array([639.0, 479.0])
    maps = rectification_maps(c0, c1, rect)
    worst = {}
    for k, (cam, Ro, Po) in enumerate(((c0, R1, P1), (c1, R2, P2))):
        Rk = np.asarray((rect.R_rect0_cam0, rect.R_rect1_cam1)[k])
        Pk = np.asarray((rect.P0, rect.P1)[k])
        got = np.asarray(rectify_points(q, cam, rect, index=k))
        qn = np.asarray(q)[:, None]
        ours = cv2.undistortPoints(qn, cam.K, cam.distortion, None, Rk, Pk, TIGHT).reshape(-1, 2)
        theirs = cv2.undistortPoints(qn, cam.K, cam.distortion, None, Ro, Po, TIGHT).reshape(-1, 2)
        worst[f"pts{k}"] = (np.max(np.abs(got - ours)), np.max(np.abs(got - theirs)))
        assert worst[f"pts{k}"][0] < 1e-9 and worst[f"pts{k}"][1] < 1e-3, worst
        back = np.asarray(unrectify_points(jnp.asarray(got), cam, rect, index=k))
        assert np.max(np.abs(back - np.asarray(q))) < 1e-9
        mx, my = cv2.initUndistortRectifyMap(
            cam.K, cam.distortion, Rk, Pk, (640, 480), cv2.CV_32FC1
        )
        np.testing.assert_array_equal(np.asarray(maps[k][0]), mx)
        np.testing.assert_array_equal(np.asarray(maps[k][1]), my)
        mx, my = cv2.initUndistortRectifyMap(
            cam.K, cam.distortion, Ro, Po, (640, 480), cv2.CV_32FC1
        )
        assert np.max(np.abs(np.asarray(maps[k][0]) - mx)) < 1e-3
        assert np.max(np.abs(np.asarray(maps[k][1]) - my)) < 1e-3
    p = _points(jax.random.PRNGKey(9), 100)
    q0, q1 = _observe(c0, c1, p)
    r0 = rectify_points(q0, c0, rect, index=0)
    r1 = rectify_points(q1, c1, rect, index=1)
    assert float(jnp.max(jnp.abs(r0[:, 1] - r1[:, 1]))) < 1e-9
    assert bool(jnp.all(r0[:, 0] > r1[:, 0]))  # d = x_0 - x_1 > 0, camera 1 on the right


# ---------------------------------------------------------------- rectification: mrcal


def test_rectify_mrcal_invariants():
    """``mrcal.rectified_system(..., LENSMODEL_PINHOLE)`` picks the same rectified x axis (the
    baseline) but its own rotation about it, so its rows are not ours. Invariant, and tested:
    the baseline and the x axis (1e-12); row equality of corresponding points in each system
    (1e-9 px ours, 1e-7 px mrcal's, whose unproject stops near 1e-9 px); the epipolar-plane
    angle ``atan((y - c_y) / f_y)`` of every point differs between the two by ONE constant
    (spread < 1e-9 rad); and the range from disparity,
    ``mrcal.stereo_range`` on mrcal's rectified pixels vs ``|triangulate_rectified(...)|`` on
    ours (relative 1e-8), ours also against the truth (1e-9 m)."""
    c0, c1 = _rig()
    rect = rectify(c0, c1)
    models = [
        mrcal.cameramodel(
            intrinsics=("LENSMODEL_OPENCV5", np.asarray(c.intrinsics)),
            imagersize=c.imagersize,
            rt_cam_ref=np.asarray(c.rt_cam_ref),
        )
        for c in (c0, c1)
    ]
    mr, meta = mrcal.rectified_system(
        models,
        az_fov_deg=60.0,
        el_fov_deg=45.0,
        rectification_model="LENSMODEL_PINHOLE",
        return_metadata=True,
    )
    Rm = [mrcal.compose_Rt(mr[k].Rt_cam_ref(), models[k].Rt_ref_cam())[:3] for k in (0, 1)]
    assert abs(meta["baseline"] - float(rect.baseline_m)) < 1e-12
    assert np.max(np.abs(Rm[0][0] - np.asarray(rect.R_rect0_cam0)[0])) < 1e-12
    p = _points(jax.random.PRNGKey(10), 200)
    q0, q1 = _observe(c0, c1, p)
    # mrcal's rectified pixels from the original ones, through mrcal only
    qm = [
        mrcal.project(
            mrcal.rotate_point_R(Rm[k], mrcal.unproject(np.asarray(q), *models[k].intrinsics())),
            *mr[k].intrinsics(),
        )
        for k, q in enumerate((q0, q1))
    ]
    qb = [rectify_points(q0, c0, rect, index=0), rectify_points(q1, c1, rect, index=1)]
    qb = [np.asarray(x) for x in qb]
    rows_m = np.max(np.abs(qm[0][:, 1] - qm[1][:, 1]))
    rows_b = np.max(np.abs(qb[0][:, 1] - qb[1][:, 1]))
    print(f"rows: mrcal {rows_m:.2e} px, binjax {rows_b:.2e} px")
    assert rows_m < 1e-7 and rows_b < 1e-9  # mrcal.unproject converges to ~1e-9 px
    fxm, fym, cxm, cym = mr[0].intrinsics()[1]
    f, cx, cy = (float(x) for x in np.asarray(rect.camera0.intrinsics)[[0, 2, 3]])
    el_m = np.arctan((qm[0][:, 1] - cym) / fym)
    el_b = np.arctan((qb[0][:, 1] - cy) / f)
    spread = np.ptp(el_b - el_m)
    print(f"epipolar-plane angle offset {np.mean(el_b - el_m):.3e} rad, spread {spread:.2e}")
    assert spread < 1e-9, spread
    range_m = mrcal.stereo_range(qm[0][:, 0] - qm[1][:, 0], mr, qrect0=qm[0])
    cl, cr = rect.camera0.intrinsics[2:4], rect.camera1.intrinsics[2:4]
    r = jax.vmap(lambda a, b: triangulate_rectified(a, b, f, rect.baseline_m, cl, cr))(
        jnp.asarray(qb[0]), jnp.asarray(qb[1])
    )
    range_b = np.linalg.norm(np.asarray(r.p_rect0), axis=1)
    truth = np.linalg.norm(np.asarray(p), axis=1)
    assert np.max(np.abs(range_b - truth)) < 1e-9
    rel = np.max(np.abs(range_m - range_b) / range_b)
    print(f"range: binjax vs truth {np.max(np.abs(range_b - truth)):.2e} m, mrcal rel {rel:.2e}")
    assert rel < 1e-8, rel


# ---------------------------------------------------------------- runtime twin


def test_runtime_numpy_twin_follows_the_same_rule():
    """``binjax.runtime.triangulate_midpoint`` (numpy + OpenCV rays) equals the JAX midpoint
    on noisy pixels (1e-9 m) and returns the same status on every degenerate case."""
    from binjax.runtime import _pipelines

    assert inspect.signature(triangulate_midpoint_np).parameters["min_angle_rad"].default == (
        MIN_ANGLE_RAD
    )
    assert (_pipelines.STATUS_PARALLEL, _pipelines.STATUS_BEHIND, _pipelines.STATUS_NONFINITE) == (
        STATUS_PARALLEL,
        STATUS_BEHIND,
        STATUS_NONFINITE,
    )
    c0, c1 = _rig()
    n0, n1 = _np_camera(c0), _np_camera(c1)
    _, q0, q1 = _noisy(c0, c1, jax.random.PRNGKey(11))
    want = _batch(triangulate_midpoint, c0, c1, q0, q1)
    worst = 0.0
    for i in range(0, q0.shape[0], 4):
        got = triangulate_midpoint_np(n0, n1, np.asarray(q0[i]), np.asarray(q1[i]))
        assert got.ok and got.status == int(want.status[i]) == 0
        worst = max(worst, float(np.max(np.abs(got.p_cam0 - np.asarray(want.p_cam0[i])))))
        assert abs(got.gap_m - float(want.gap_m[i])) < 1e-9
    assert worst < 1e-9, worst
    for name, a, b, _ in _degenerate_pairs(c0, c1):
        got = triangulate_midpoint_np(n0, n1, np.asarray(a), np.asarray(b))
        ref = triangulate_midpoint(c0, c1, a, b)
        assert got.status == int(ref.status) and not got.ok, name
        assert np.all(np.isfinite(got.p_cam0)), name
        if name in ("behind", "near-parallel"):
            np.testing.assert_allclose(got.p_cam0, np.asarray(ref.p_cam0), rtol=1e-5)
