"""binjax.camera against OpenCV, mrcal, synthetic truth and float64 central differences.

Every model gets random realistic intrinsics (fixed seeds; fx, fy in 500-800 px, moderate
distortion, invertible over the field) and the same 10,000 random points in a +-40 deg
frustum, z in 0.3-5 m.
"""

import cv2
import jax
import jax.numpy as jnp
import mrcal
import numpy as np
import pytest
from helpers import (
    ALL_MODELS,
    MRCAL_MODELS,
    OPENCV_MODELS,
    camera_matrix,
    central_diff_jacobian_batched,
    cv2_project,
    points_in_frustum,
    random_intrinsics,
)

from binjax.camera import (
    LENSMODELS,
    CameraModel,
    LensModelError,
    camera_rays,
    check_lensmodel,
    num_intrinsics,
    project,
    unproject,
)
from binjax.errors import BinjaxError, InputError

PX_TOL = 1e-9  # pixels
RAY_TOL = 1e-9  # unit-ray components
NORM_TOL = 1e-9  # normalised image coordinates
JAC_RTOL = 1e-6  # jacfwd vs central differences, relative to each derivative's scale
N_POINTS = 10_000

# The first two points lie on the optical axis (principal point, the fisheye r = 0 branch).
POINTS = np.concatenate(
    [[[0.0, 0.0, 1.0], [0.0, 0.0, 3.5]], points_in_frustum(np.random.default_rng(10), N_POINTS - 2)]
)
RAYS = POINTS / np.linalg.norm(POINTS, axis=-1, keepdims=True)
INTRINSICS = {
    m: random_intrinsics(np.random.default_rng(100 + i), m) for i, m in enumerate(ALL_MODELS)
}

# Compiled once per model (jit == eager and vmap == loop are tested at the end).
_PROJECT = {m: jax.jit(lambda p, i, m=m: project(p, i, lensmodel=m)) for m in ALL_MODELS}
_UNPROJECT = {m: jax.jit(lambda q, i, m=m: unproject(q, i, lensmodel=m)) for m in ALL_MODELS}


def _project(p, model, intrinsics=None):
    i = INTRINSICS[model] if intrinsics is None else intrinsics
    return np.asarray(_PROJECT[model](jnp.asarray(p), jnp.asarray(i)))


def _unproject(q, model):
    v, res = _UNPROJECT[model](jnp.asarray(q), jnp.asarray(INTRINSICS[model]))
    return np.asarray(v), np.asarray(res)


def test_intrinsics_are_realistic():
    for model, i in INTRINSICS.items():
        assert i.shape == (num_intrinsics(model),)
        assert np.all((500 <= i[:2]) & (i[:2] <= 800))
        if model != "pinhole":
            assert 0 < np.abs(i[4:]).max() < 0.2
        q = cv2_project(POINTS, i, model)
        assert np.all(np.isfinite(q))


# ---------------------------------------------------------------------------------------------
# projection


@pytest.mark.parametrize("model", ALL_MODELS)
def test_project_matches_opencv(model):
    """cv2.projectPoints (pinhole: empty distortion) / cv2.fisheye.projectPoints."""
    q = _project(POINTS, model)
    assert q.shape == (N_POINTS, 2) and q.dtype == np.float64
    np.testing.assert_allclose(
        q, cv2_project(POINTS, INTRINSICS[model], model), rtol=0, atol=PX_TOL
    )


def test_pinhole_project_exact():
    fx, fy, cx, cy = INTRINSICS["pinhole"]
    q = _project(POINTS, "pinhole")
    ref = np.stack([fx * POINTS[:, 0] / POINTS[:, 2] + cx, fy * POINTS[:, 1] / POINTS[:, 2] + cy])
    np.testing.assert_allclose(q, ref.T, rtol=0, atol=PX_TOL)


@pytest.mark.parametrize("model", ["pinhole", *MRCAL_MODELS])
def test_project_matches_mrcal(model):
    name = "LENSMODEL_PINHOLE" if model == "pinhole" else MRCAL_MODELS[model]
    ref = mrcal.project(POINTS, name, INTRINSICS[model])
    np.testing.assert_allclose(_project(POINTS, model), ref, rtol=0, atol=PX_TOL)


@pytest.mark.parametrize("model", ALL_MODELS)
def test_project_optical_axis_is_principal_point(model):
    q = _project(POINTS, model)[:2]
    np.testing.assert_allclose(q, np.tile(INTRINSICS[model][2:4], (2, 1)), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# unprojection


@pytest.mark.parametrize("model", ALL_MODELS)
def test_unproject_round_trip(model):
    """unproject(project(p)) is the unit ray of p, with a sub-1e-9 px residual."""
    v, res = _unproject(_project(POINTS, model), model)
    assert v.shape == (N_POINTS, 3) and res.shape == (N_POINTS,)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, rtol=0, atol=1e-14)
    np.testing.assert_allclose(v, RAYS, rtol=0, atol=RAY_TOL)
    assert np.all(res >= 0)
    assert res.max() < PX_TOL


@pytest.mark.parametrize("model", ALL_MODELS)
def test_unproject_principal_point_is_optical_axis(model):
    q = np.tile(INTRINSICS[model][2:4], (N_POINTS, 1))  # same shape: reuses the compilation
    v, res = _unproject(q, model)
    np.testing.assert_allclose(v, np.tile([0.0, 0.0, 1.0], (N_POINTS, 1)), rtol=0, atol=1e-15)
    assert res.max() < 1e-12


@pytest.mark.parametrize("model", ALL_MODELS)
def test_unproject_matches_opencv_undistort(model):
    """cv2.undistortPoints (cv2.fisheye.undistortPoints), iterated to convergence, on
    OpenCV's own projections; compared in normalised coordinates (x/z, y/z)."""
    i = INTRINSICS[model]
    q = cv2_project(POINTS, i, model)
    K, d = camera_matrix(i), i[4:]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    if model == "fisheye":
        ref = cv2.fisheye.undistortPoints(q[:, None], K, d, criteria=criteria)[:, 0]
    else:
        ref = cv2.undistortPoints(q[:, None], K, d, criteria=criteria)[:, 0]
    v, _ = _unproject(q, model)
    np.testing.assert_allclose(v[:, :2] / v[:, 2:], ref, rtol=0, atol=NORM_TOL)


@pytest.mark.parametrize("model", MRCAL_MODELS)
def test_unproject_matches_mrcal(model):
    """mrcal.unproject (its own solver converges to ~1e-11)."""
    q = cv2_project(POINTS, INTRINSICS[model], model)
    ref = mrcal.unproject(q, MRCAL_MODELS[model], INTRINSICS[model], normalize=True)
    np.testing.assert_allclose(_unproject(q, model)[0], ref, rtol=0, atol=RAY_TOL)


# ---------------------------------------------------------------------------------------------
# Jacobians: jax.jacfwd vs float64 central differences


JAC_POINTS = np.concatenate([[[1e-3, -2e-3, 0.5]], POINTS[:31]])  # incl. the optical axis


def _assert_jacobian_close(J, fd):
    """Relative tolerance on each derivative's scale (max |entry| per input coordinate)."""
    assert np.all(np.isfinite(J))
    scale = np.abs(fd).max(axis=tuple(range(fd.ndim - 1)), keepdims=True)
    err = np.abs(J - fd) / (np.abs(fd) + scale)
    assert err.max() <= JAC_RTOL, f"max relative error {err.max():.3g} at {np.argmax(err)}"


@pytest.mark.parametrize("model", ALL_MODELS)
def test_project_jacobian_wrt_points(model):
    i = jnp.asarray(INTRINSICS[model])
    J = jax.jit(jax.vmap(jax.jacfwd(lambda p: project(p, i, lensmodel=model))))(JAC_POINTS)
    J = np.asarray(J)  # (N, 2, 3)
    assert J.shape == (len(JAC_POINTS), 2, 3)
    # every point moves at once along one coordinate: a batched central difference per axis
    h = 1e-6
    fd = np.empty_like(J)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd[:, :, k] = (_project(JAC_POINTS + e, model) - _project(JAC_POINTS - e, model)) / (2 * h)
    _assert_jacobian_close(J, fd)


@pytest.mark.parametrize("model", ALL_MODELS)
def test_project_jacobian_wrt_intrinsics(model):
    i = INTRINSICS[model]
    J = np.asarray(jax.jit(jax.jacfwd(_PROJECT[model], argnums=1))(JAC_POINTS, jnp.asarray(i)))
    assert J.shape == (len(JAC_POINTS), 2, len(i))
    many = jax.jit(jax.vmap(_PROJECT[model], in_axes=(None, 0)))
    h = np.where(np.arange(len(i)) < 4, 1e-6 * np.abs(i), 1e-6)  # f, c in px: relative step
    fd = central_diff_jacobian_batched(
        lambda batch: np.asarray(many(jnp.asarray(JAC_POINTS), jnp.asarray(batch))), i, h
    )
    _assert_jacobian_close(J, fd)
    # synthetic truth for the pinhole block: dq/dc = I, dq_x/dfy = dq_y/dfx = 0
    np.testing.assert_allclose(J[:, :, 2:4], np.broadcast_to(np.eye(2), J[:, :, 2:4].shape))
    np.testing.assert_array_equal(J[:, 0, 1], 0.0)
    np.testing.assert_array_equal(J[:, 1, 0], 0.0)


# ---------------------------------------------------------------------------------------------
# jit / vmap


@pytest.mark.parametrize("model", ALL_MODELS)
def test_jit_and_vmap_match_eager(model):
    i = jnp.asarray(INTRINSICS[model])
    p = jnp.asarray(POINTS[:6])
    q = jnp.asarray(_project(POINTS[:6], model))

    def proj(x):
        return project(x, i, lensmodel=model)

    def unproj(x):
        return unproject(x, i, lensmodel=model)

    # project: python loop of eager single-point calls is the reference
    loop_q = np.stack([np.asarray(proj(x)) for x in p])
    assert loop_q.shape == (6, 2)
    tol = {"rtol": 1e-13, "atol": 1e-12}
    np.testing.assert_allclose(np.asarray(jax.jit(proj)(p[0])), loop_q[0], **tol)
    np.testing.assert_allclose(np.asarray(jax.vmap(proj)(p)), loop_q, **tol)
    np.testing.assert_allclose(np.asarray(jax.jit(jax.vmap(proj))(p)), loop_q, **tol)
    np.testing.assert_allclose(np.asarray(proj(p)), loop_q, **tol)  # batched input

    # unproject: one eager call vs jit; vmap vs a python loop (of jitted single-pixel calls:
    # eager unproject re-traces its scan on every call, which is slow)
    unproj_jit = jax.jit(unproj)
    eager_v, eager_r = (np.asarray(a) for a in unproj(q[0]))
    v0, r0 = (np.asarray(a) for a in unproj_jit(q[0]))
    assert eager_v.shape == (3,) and eager_r.shape == ()
    np.testing.assert_allclose(v0, eager_v, rtol=0, atol=1e-14)
    np.testing.assert_allclose(r0, eager_r, rtol=0, atol=1e-12)
    loop = [unproj_jit(x) for x in q]
    loop_v, loop_r = (np.stack([np.asarray(e[k]) for e in loop]) for k in (0, 1))
    for f in (jax.jit(jax.vmap(unproj)), unproj_jit):  # vmapped, and batched input
        v, r = f(q)
        np.testing.assert_allclose(np.asarray(v), loop_v, rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.asarray(r), loop_r, rtol=0, atol=1e-12)


def test_vmap_over_intrinsics():
    model = "opencv8"
    rng = np.random.default_rng(20)
    many = np.stack([random_intrinsics(rng, model) for _ in range(4)])
    p = POINTS[:50]
    got = np.asarray(jax.vmap(lambda i: project(jnp.asarray(p), i, lensmodel=model))(many))
    for g, i in zip(got, many, strict=True):
        np.testing.assert_allclose(g, cv2_project(p, i, model), rtol=0, atol=PX_TOL)


# ---------------------------------------------------------------------------------------------
# CameraModel and lens-model errors


@pytest.mark.parametrize("model", ALL_MODELS)
def test_camera_model_accepts_right_length(model):
    i = INTRINSICS[model]
    cam = CameraModel(model, i, (1280, 960))
    assert cam.lensmodel == model
    assert cam.imagersize == (1280, 960)
    assert cam.intrinsics.dtype == jnp.float64
    np.testing.assert_array_equal(np.asarray(cam.intrinsics), i)
    np.testing.assert_array_equal(cam.K, camera_matrix(i))
    np.testing.assert_array_equal(cam.distortion, i[4:])
    np.testing.assert_array_equal(np.asarray(cam.rt_cam_ref), np.zeros(6))


@pytest.mark.parametrize("model", ALL_MODELS)
def test_camera_model_rejects_wrong_intrinsics_length(model):
    n = num_intrinsics(model)
    for bad in (np.ones(n - 1), np.ones(n + 1), np.ones((1, n)), np.ones(0)):
        with pytest.raises(ValueError, match=rf"{model} takes {n} intrinsics"):
            CameraModel(model, bad, (640, 480))


UNKNOWN = ["opencv6", "OPENCV5", "LENSMODEL_OPENCV5", "", "kannala_brandt"]


@pytest.mark.parametrize("name", UNKNOWN)
def test_unknown_lensmodel_raises_with_choices(name):
    calls = [
        lambda: check_lensmodel(name),
        lambda: num_intrinsics(name),
        lambda: project(jnp.ones(3), jnp.ones(9), lensmodel=name),
        lambda: unproject(jnp.ones(2), jnp.ones(9), lensmodel=name),
        lambda: CameraModel(name, np.ones(9), (640, 480)),
    ]
    for call in calls:
        with pytest.raises(LensModelError) as info:
            call()
        message = str(info.value)
        assert repr(name) in message
        for choice in LENSMODELS:
            assert choice in message
    assert issubclass(LensModelError, BinjaxError)


def test_lensmodels_registry():
    assert set(LENSMODELS) == set(ALL_MODELS)
    assert set(OPENCV_MODELS) < set(LENSMODELS)
    for model in ALL_MODELS:
        assert check_lensmodel(model) == model


# ---------------------------------------------------------------------------------------------
# per-pixel rays


def _small_camera(model: str) -> CameraModel:
    """The model's test intrinsics on a 160 x 120 image (the same field of view and lens)."""
    i = np.array(INTRINSICS[model], dtype=np.float64)
    i[:2] /= 8
    i[2:4] = (i[2:4] + 0.5) / 8 - 0.5
    return CameraModel(model, i, (160, 120))


@pytest.mark.parametrize("model", ALL_MODELS)
def test_camera_rays_are_the_unprojected_pixel_centres(model):
    """supersample 1: (H, W, 3) float64 unit rays, v[y, x] = unproject((x, y)) exactly."""
    cam = _small_camera(model)
    v = np.asarray(camera_rays(cam))
    assert v.shape == (120, 160, 3) and v.dtype == np.float64
    ys, xs = np.mgrid[0:120, 0:160]
    q = np.stack([xs, ys], -1).astype(np.float64)
    ref, _ = unproject(jnp.asarray(q), cam.intrinsics, lensmodel=model)
    np.testing.assert_allclose(v, np.asarray(ref), rtol=0, atol=RAY_TOL)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, rtol=0, atol=1e-12)
    back = np.asarray(project(jnp.asarray(v), cam.intrinsics, lensmodel=model))
    assert np.abs(back - q).max() < PX_TOL


@pytest.mark.parametrize("model", ALL_MODELS)
def test_camera_rays_supersampled_reproject_to_their_sub_pixel_positions(model):
    """supersample s: (H s, W s, 3); ray [i, j] through ((j + 0.5) / s - 0.5, (i + 0.5) / s -
    0.5) px (interpolated inside each pixel: to 3e-3 px on these 80 px focal lengths, 40 deg
    half fields), so each pixel's s x s rays are centred on the pixel centre."""
    cam = _small_camera(model)
    s = 3
    v = np.asarray(camera_rays(cam, supersample=s))
    assert v.shape == (360, 480, 3) and v.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 1.0, rtol=0, atol=1e-12)
    i, j = np.mgrid[0:360, 0:480]
    want = np.stack([(j + 0.5) / s - 0.5, (i + 0.5) / s - 0.5], -1)
    q = np.asarray(project(jnp.asarray(v), cam.intrinsics, lensmodel=model))
    assert np.abs(q - want).max() < 3e-3
    centres = q.reshape(120, s, 160, s, 2).mean(axis=(1, 3))
    ys, xs = np.mgrid[0:120, 0:160]
    assert np.abs(centres - np.stack([xs, ys], -1)).max() < 3e-3


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "4"])
def test_camera_rays_rejects_a_bad_supersample(bad):
    with pytest.raises(InputError, match="supersample"):
        camera_rays(_small_camera("pinhole"), supersample=bad)


def test_ray_centroid_matches_opencv_undistortion():
    """``ray_centroid`` equals OpenCV's route: ``cv2.undistortPoints`` of every pixel, the
    mean of the normalised points, ``cv2.projectPoints`` back (opencv5, strong k1)."""
    import cv2

    from binjax.camera import ray_centroid

    K = np.array([[520.0, 0, 321.0], [0, 521.0, 239.0], [0, 0, 1]])
    dist = np.array([-0.25, 0.08, 4e-4, -3e-4, 0.01])
    rng = np.random.default_rng(0)
    q = rng.uniform([380, 300], [560, 440], (500, 2))
    w = rng.uniform(0.2, 1.0, 500)
    intr = jnp.asarray([520.0, 521.0, 321.0, 239.0, *dist])
    got = np.asarray(ray_centroid(jnp.asarray(q), jnp.asarray(w), intr, lensmodel="opencv5"))
    und = cv2.undistortPoints(q[:, None], K, dist, criteria=(3, 100, 1e-14))[:, 0]
    m = (w[:, None] * und).sum(0) / w.sum()
    ref, _ = cv2.projectPoints(np.array([[m[0], m[1], 1.0]]), np.zeros(3), np.zeros(3), K, dist)
    np.testing.assert_allclose(got, ref[0, 0], atol=1e-6)
    assert np.linalg.norm(got - (w[:, None] * q).sum(0) / w.sum()) > 0.5  # not the pixel mean
