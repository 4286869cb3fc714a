"""One table of binjax's public numeric functions, each run four ways (dm_pix's pattern):
eagerly against an independent reference (OpenCV, numpy / scipy, or synthetic truth), under
``jax.jit`` against eager, and under ``jax.vmap`` against a Python loop over the same items.

An entry is ``Case(name, fn, make, reference, tol)``: ``make(rng)`` draws one item's
arguments (the arrays ``fn`` maps over), ``fn(*args)`` is the function with its options
bound, ``reference(*args)`` is what it must equal. Heavier solvers (``binjax.calib.solve``,
training) keep their own jit / vmap tests next to their references.
"""

import dataclasses
from collections.abc import Callable

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from binjax import base, depth, lie, pick, segment, stereo
from binjax.camera import CameraModel, project, unproject
from binjax.runtime import CameraNP
from binjax.runtime import triangulate_midpoint as triangulate_midpoint_np

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

K = np.array([[800.0, 0.0, 321.0], [0.0, 805.0, 239.0], [0.0, 0.0, 1.0]])
DIST = np.array([-0.2, 0.05, 1e-3, -5e-4, 0.01])
INTR = np.r_[800.0, 805.0, 321.0, 239.0, DIST]
RT10 = np.array([0.01, -0.03, 0.02, -0.07, 0.002, 0.001])  # rt_cam1_cam0: a 70 mm baseline
CAM0 = CameraModel("opencv5", INTR, (640, 480))
CAM1 = CameraModel("opencv5", INTR * [1.01, 1.01, 1, 1, 1, 1, 1, 1, 1], (640, 480), RT10)


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    fn: Callable
    make: Callable
    reference: Callable
    tol: float = 1e-9
    jit_tol: float = 1e-12


def _gray(rng, h=48, w=64):
    img = rng.integers(20, 90, (h, w))
    y0, x0 = rng.integers(5, 20, 2)
    img[y0 : y0 + 15, x0 : x0 + 25] = rng.integers(150, 230)
    return (img.astype(np.uint8),)


def _point(rng):
    return np.r_[rng.uniform(-0.15, 0.15, 2), rng.uniform(0.35, 0.7)]


def _two_pixels(rng):
    p = _point(rng)
    q0 = cv2.projectPoints(p[None], np.zeros(3), np.zeros(3), K, DIST)[0][0, 0]
    K1 = K * [[1.01, 1, 1], [1, 1.01, 1], [1, 1, 1]]
    q1 = cv2.projectPoints(p[None], RT10[:3], RT10[3:], K1, DIST)[0][0, 0]
    return q0, q1, p


def _opencv_unproject(q):
    x = cv2.undistortPoints(
        np.asarray(q, np.float64).reshape(1, 1, 2),
        K,
        DIST,
        criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15),
    )
    v = np.r_[x.ravel(), 1.0]  # fmt: skip
    return v / np.linalg.norm(v)


def _otsu_cv(img):
    t, _ = cv2.threshold(np.asarray(img, np.uint8), 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return t


def _midpoint_ref(q0, q1, p):
    return p  # synthetic truth: exact pixels of a known point


def _atot_ref(img):
    c = np.bincount(np.asarray(img).ravel(), minlength=256).astype(np.float64)
    return np.sum(np.log(np.where(c > 0, c, 1.0)) * np.arange(256)) / 256.0


def _blob_mask(rng):
    m = np.zeros((40, 50), bool)
    y, x = rng.integers(2, 15, 2)
    m[y : y + 12, x : x + 20] = True
    m[rng.integers(30, 38), rng.integers(5, 45)] = True  # a one-pixel second component
    return (m,)


def _blob_ref(m):
    _, _, stats, cents = cv2.connectedComponentsWithStats(np.asarray(m, np.uint8), 8)
    return cents[1 + np.argmax(stats[1:, cv2.CC_STAT_AREA])]


CASES = [
    Case("lie.R_from_r", lie.R_from_r, lambda r: (r.normal(size=3),),
         lambda v: cv2.Rodrigues(np.asarray(v))[0]),
    Case("lie.T_from_rt", lie.T_from_rt, lambda r: (r.normal(size=6),),
         lambda rt: base.T_from_Rt(Rotation.from_rotvec(rt[:3]).as_matrix(), rt[3:])),
    Case("lie.invert_T", lie.invert_T, lambda r: (base.T_from_rt(r.normal(size=6)),),
         np.linalg.inv),
    Case("lie.transform_points", lie.transform_points,
         lambda r: (base.T_from_rt(r.normal(size=6)), r.normal(size=(5, 3))),
         lambda T, p: (np.c_[p, np.ones(len(p))] @ T.T)[:, :3]),
    Case("camera.project", lambda p: project(p, INTR, lensmodel="opencv5"),
         lambda r: (_point(r),),
         lambda p: cv2.projectPoints(p[None], np.zeros(3), np.zeros(3), K, DIST)[0][0, 0]),
    Case("camera.unproject", lambda q: unproject(q, INTR, lensmodel="opencv5")[0],
         lambda r: (r.uniform([40, 30], [600, 450]),), _opencv_unproject, tol=1e-8),
    Case("segment.atot_level", segment.atot_level, _gray, _atot_ref, tol=1e-12),
    Case("segment.largest_blob", lambda m: segment.largest_blob(m).centroid, _blob_mask,
         _blob_ref, tol=1e-12),
    Case("segment.otsu_level", segment.otsu_level, _gray, _otsu_cv, tol=0),
    Case("segment.resize_area", lambda im: segment.resize_area(im, size=(16, 12)), _gray,
         lambda im: cv2.resize(np.asarray(im, np.uint8), (16, 12), interpolation=cv2.INTER_AREA),
         tol=0),
    Case("segment.gaussian_blur", lambda im: segment.gaussian_blur(im, ksize=5, sigma=1.0),
         lambda r: (r.uniform(0, 255, (24, 32)),),
         lambda im: cv2.GaussianBlur(np.asarray(im), (5, 5), 1.0,
                                     borderType=cv2.BORDER_REFLECT_101), tol=1e-9),
    Case("segment.histogram", segment.histogram, _gray,
         lambda im: np.bincount(np.asarray(im).ravel(), minlength=256), tol=0),
    Case("depth.svd_features",
         lambda e: depth.svd_features(e, n_features=10, drop_below=1e-6),
         lambda r: ((r.uniform(size=(24, 32)) > 0.8).astype(np.float64),),
         lambda e: np.linalg.svd(e, compute_uv=False)[:10], tol=1e-9),
    Case("stereo.triangulate_midpoint",
         lambda q0, q1, p: stereo.triangulate_midpoint(CAM0, CAM1, q0, q1).p_cam0,
         _two_pixels, _midpoint_ref, tol=1e-8),
    Case("stereo.triangulate_dlt",
         lambda q0, q1, p: stereo.triangulate_dlt(CAM0, CAM1, q0, q1).p_cam0,
         _two_pixels, _midpoint_ref, tol=1e-8),
    Case("pick.point_from_pixel_depth",
         lambda q, z, T: pick.point_from_pixel_depth(q, z, CAM0, T),
         lambda r: (*_two_pixels(r)[0:1], _point(r)[2], base.T_from_rt(r.normal(size=6))),
         lambda q, z, T: base.transform_points(T, _opencv_unproject(q) * z
                                               / _opencv_unproject(q)[2]), tol=1e-8),
    Case("pick.pick_pose", lambda p, yaw: pick.pick_pose(p, yaw),
         lambda r: (r.normal(size=3), r.uniform(-np.pi, np.pi)),
         lambda p, yaw: base.T_from_Rt(
             Rotation.from_euler("z", yaw).as_matrix() @ np.diag([1.0, -1.0, -1.0]), p)),
]  # fmt: skip


def _items(case, n=3, seed=0):
    rng = np.random.default_rng(seed)
    return [tuple(np.asarray(a) for a in case.make(rng)) for _ in range(n)]


def _close(got, want, tol, what):
    got, want = np.asarray(got, np.float64), np.asarray(want, np.float64)
    assert got.shape == want.shape, f"{what}: shape {got.shape} vs {want.shape}"
    np.testing.assert_allclose(got, want, rtol=0, atol=tol * max(1.0, np.abs(want).max()),
                               err_msg=what)  # fmt: skip


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_eager_matches_reference(case):
    for args in _items(case):
        _close(case.fn(*[jnp.asarray(a) for a in args]), case.reference(*args), case.tol, "ref")


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_jit_matches_eager(case):
    f = jax.jit(case.fn)
    for args in _items(case, n=2):
        a = [jnp.asarray(x) for x in args]
        _close(f(*a), case.fn(*a), case.jit_tol, "jit")


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_vmap_matches_loop(case):
    items = _items(case, n=3, seed=1)
    stacked = [jnp.asarray(np.stack(col)) for col in zip(*items, strict=True)]
    batched = jax.vmap(case.fn)(*stacked)
    loop = np.stack([np.asarray(case.fn(*[jnp.asarray(a) for a in args])) for args in items])
    _close(batched, loop, case.jit_tol, "vmap")


def test_runtime_twins_match_the_jax_functions():
    """The runtime's numpy triangulation and pick pose follow the JAX ones."""
    rng = np.random.default_rng(3)
    for _ in range(3):
        q0, q1, _ = _two_pixels(rng)
        jx = stereo.triangulate_midpoint(CAM0, CAM1, jnp.asarray(q0), jnp.asarray(q1))
        np_res = triangulate_midpoint_np(_camera_np(CAM0), _camera_np(CAM1), q0, q1)
        _close(np_res.p_cam0, jx.p_cam0, 1e-9, "runtime midpoint")
        assert bool(np_res.ok) == bool(jx.ok)
        p, yaw = rng.normal(size=3), float(rng.uniform(-3, 3))
        _close(base.tool_pose(p, yaw), pick.pick_pose(p, yaw), 1e-12, "tool pose")


def _camera_np(cam):
    intr, rt = np.asarray(cam.intrinsics), np.asarray(cam.rt_cam_ref)
    return CameraNP(cam.lensmodel, intr, tuple(cam.imagersize), rt)
