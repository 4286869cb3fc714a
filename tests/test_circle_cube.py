"""The circle cube (paper 003, Faibish et al.: one view of a 50 cm cube with 45 white circles
calibrates a camera by Tsai's two-step method): detection of its faces in rendered views,
Tsai's method on rendered and exactly projected points, binjax's LM from Tsai's seed against
OpenCV, ``binjax calibrate`` on one view, and bad input."""

import dataclasses

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax import cli
from binjax.calib import calibrate, calibrate_tsai, seed_rig
from binjax.camera import project
from binjax.detect import detect
from binjax.errors import InputError
from binjax.io import read_cameramodel
from binjax.synth._capture import synth_calib_capture
from binjax.synth._rigs import rig
from binjax.targets import CUBE_FACES, load_target

CUBE = "circle_cube_500mm"
N_VIEWS = 3


@pytest.fixture(scope="module")
def capture():
    """Three views of the cube by camera 0 of ``fixed800`` (640 x 480, f = 1100 px, opencv5
    with k1 = -0.08, k2 = 0.02), the cube 2-2.4 m away seen along its diagonal (the whole
    cube in view: ``calibration_trajectory`` keeps its outline inside the image)."""
    r = rig("fixed800")
    one = dataclasses.replace(r, cameras=r.cameras[:1])
    return synth_calib_capture(jax.random.key(1), CUBE, rig=one, n=N_VIEWS)


@pytest.fixture(scope="module")
def detections(capture):
    return [detect(capture.images[v, 0], CUBE, name=f"view{v}") for v in range(N_VIEWS)]


def _check_against_truth(d, q_true, max_px=0.3):
    """Every found circle within max_px of its id's true projection, and nearest to it."""
    err = np.linalg.norm(d.q - q_true[d.ids], axis=1)
    assert err.max() < max_px, err.max()
    nearest = np.argmin(np.linalg.norm(d.q[:, None] - q_true[None], axis=-1), axis=1)
    np.testing.assert_array_equal(nearest, d.ids)
    return err


def test_detection_finds_every_face_within_a_fraction_of_a_pixel(capture, detections):
    """All 45 circles (three faces) in every view, ids right, each within 0.3 px of the true
    projection of its point (measured: max 0.038 px, RMS 0.012 px; the centres are corrected
    for the perspective bias of ellipse centroids: the centroids alone are off by up to
    0.12 px, RMS 0.074 px)."""
    errs = []
    for v, d in enumerate(detections):
        assert d.ok, d.reason
        assert d.attempt == "blobs+lattice faces -z -x -y"
        assert d.imagersize == (640, 480) and len(d) == 45
        np.testing.assert_array_equal(d.ids, np.arange(45))
        errs.append(_check_against_truth(d, capture.q[v, 0]))
    errs = np.concatenate(errs)
    assert np.sqrt(np.mean(errs**2)) < 0.05


def _face_polygon(cam, T_cam_target, t, face):
    o, u, v = (np.asarray(a, dtype=np.float64) for a in CUBE_FACES[face])
    L = t.size_m
    X = np.array([o * L, o * L + L * u, o * L + L * (u + v), o * L + L * v])
    p = X @ T_cam_target[:3, :3].T + T_cam_target[:3, 3]
    return np.asarray(project(jnp.asarray(p), cam.intrinsics, lensmodel=cam.lensmodel))


def test_partial_views_keep_two_faces_and_refuse_one(capture):
    """A face painted black: the other two faces' 30 circles, ids right, the missing face
    named in ``attempt``. Two faces painted black: not ok, the reason says one face cannot
    be identified. A blank image: no face."""
    t = load_target(CUBE)
    cam = capture.rig.cameras[0]
    img, T = capture.images[0, 0], capture.trajectory.T_cam0_target[0]
    black = int(np.percentile(img, 3))

    def hide(faces):
        out = img.copy()
        for f in faces:
            poly = np.round(_face_polygon(cam, T, t, f)).astype(np.int32)
            cv2.fillConvexPoly(out, poly, black)
        return out

    for missing in ("-z", "-x", "-y"):
        d = detect(hide([missing]), t)
        assert d.ok, d.reason
        assert len(d) == 30 and d.attempt.endswith(f"({missing} not found)")
        k = t.faces.index(missing)
        assert not np.isin(d.ids, np.arange(15 * k, 15 * k + 15)).any()
        _check_against_truth(d, capture.q[0, 0])
    d = detect(hide(["-x", "-y"]), t, name="one-face.png")
    assert not d.ok and len(d) == 0 and d.name == "one-face.png"
    assert d.reason.startswith("only one face of circle_cube_500mm found")
    assert "which face" in d.reason and "two or three faces" in d.reason
    d = detect(np.full((240, 320), 200, dtype=np.uint8), t)
    assert not d.ok and d.reason.startswith("no face of circle_cube_500mm found")


def test_tsai_recovers_f_from_each_rendered_view(capture, detections):
    """Tsai from one detected view: f within 1 % of the truth (measured: <= 0.021 % with the
    full optimisation, <= 0.09 % with the paper's two steps alone); the pose within 0.1 deg
    and 1 % of the distance."""
    t = load_target(CUBE)
    truth = np.asarray(capture.rig.cameras[0].intrinsics)
    for v, d in enumerate(detections):
        T = capture.trajectory.T_cam0_target[v]
        for refine in (True, False):
            cam, rt = calibrate_tsai(d.q, t.points[d.ids], d.imagersize, refine=refine)
            f = np.asarray(cam.intrinsics[:2])
            assert np.all(np.abs(f / truth[:2] - 1) < 0.01), (v, refine, f)
            assert cam.lensmodel == "opencv5" and cam.imagersize == (640, 480)
            dR = cv2.Rodrigues(cv2.Rodrigues(rt[:3])[0] @ T[:3, :3].T)[0]
            assert np.degrees(np.linalg.norm(dR)) < 0.1
            assert np.linalg.norm(rt[3:] - T[:3, 3]) < 0.01 * np.linalg.norm(T[:3, 3])


def test_tsai_on_exactly_projected_points():
    """45 cube points projected by a known camera (pinhole + k1 = -0.1, principal point at the
    image centre as Tsai assumes, f = 500 px, the cube filling the 640 x 480 image at 0.8 m),
    0.05 px noise (seed 0): f within 0.2 %, R within 0.05 deg (measured over 40 seeds: f RMS
    0.04 %, R <= 0.015 deg)."""
    t = load_target(CUBE)
    rng = np.random.default_rng(0)
    K = np.array([500.0, 501.5, 319.5, 239.5, -0.1, 0.0, 0.0, 0.0, 0.0])
    z = np.ones(3) / np.sqrt(3)
    x = np.array([1.0, -1.0, 0.0]) / np.sqrt(2)
    R = cv2.Rodrigues(np.array([0.05, -0.08, 0.1]))[0] @ np.stack([x, np.cross(z, x), z])
    tvec = np.array([0.0, 0.0, 0.8]) - R @ np.full(3, 0.25)
    q = np.asarray(project(jnp.asarray(t.points @ R.T + tvec), jnp.asarray(K), lensmodel="opencv5"))
    assert (q > 10).all() and (q < [630, 470]).all()
    q = q + rng.normal(0.0, 0.05, q.shape)
    cam, rt = calibrate_tsai(q, t.points, (640, 480))
    f = np.asarray(cam.intrinsics[:2])
    assert np.all(np.abs(f / K[:2] - 1) < 0.002), f
    dR = cv2.Rodrigues(cv2.Rodrigues(rt[:3])[0] @ R.T)[0]
    assert np.degrees(np.linalg.norm(dR)) < 0.05
    np.testing.assert_allclose(np.asarray(cam.intrinsics[2:4]), K[2:4])
    assert abs(float(cam.intrinsics[4]) - K[4]) < 0.01


def test_tsai_refuses_a_planar_target_and_bad_input():
    chess = load_target("chessboard_9x6_25mm")
    q = np.random.default_rng(0).uniform(0, 600, (len(chess.points), 2))
    with pytest.raises(InputError, match="needs a 3-D target"):
        calibrate_tsai(q, chess.points, (640, 480))
    cube = load_target(CUBE)
    with pytest.raises(InputError, match="at least 7 points"):
        calibrate_tsai(q[:5], cube.points[:5], (640, 480))


def _observations(detections, n_points=45):
    q = np.zeros((1, len(detections), n_points, 2))
    seen = np.zeros((1, len(detections), n_points))
    for v, d in enumerate(detections):
        q[0, v, d.ids] = d.q
        seen[0, v, d.ids] = 1.0
    return q, seen


def test_lm_from_the_tsai_seed_is_honest_and_matches_opencv(capture, detections):
    """binjax's LM over the three views from Tsai's seed (``seed_rig`` dispatches on the
    non-coplanar points): every intrinsic within 3 of its own sigma of the truth (measured:
    |z| <= 2.5, fx 1100.54 +- 0.24 px), and its RMS no worse than cv2.calibrateCamera's
    (CALIB_USE_INTRINSIC_GUESS from the same seed, the same points) + 0.5 % (measured: both
    0.01033 px, equal to 1e-6 px)."""
    t = load_target(CUBE)
    q, seen = _observations(detections)
    cal = calibrate(q, seen, t.points, lensmodel="opencv5", imagersizes=[(640, 480)])
    truth = np.asarray(capture.rig.cameras[0].intrinsics)
    z = (np.asarray(cal.cameras[0].intrinsics) - truth) / cal.intrinsics_sigma()[0]
    assert np.all(np.abs(z) <= 3), z.round(2)
    assert cal.n_outliers == 0 and cal.info.converged

    seed = np.asarray(seed_rig(q, seen, t.points, [(640, 480)], lensmodel="opencv5").intrinsics[0])
    K0 = np.array([[seed[0], 0, seed[2]], [0, seed[1], seed[3]], [0, 0, 1.0]])
    obj = [t.points[d.ids].astype(np.float32) for d in detections]
    img = [d.q.astype(np.float32) for d in detections]
    rms_cv, *_ = cv2.calibrateCamera(obj, img, (640, 480), K0, seed[4:].copy(),
                                     flags=cv2.CALIB_USE_INTRINSIC_GUESS)  # fmt: skip
    assert cal.rms_px() <= rms_cv * 1.005, (cal.rms_px(), rms_cv)


def test_cli_calibrates_from_one_view_of_the_cube(tmp_path, capture, detections):
    """``binjax calibrate --target circle_cube_500mm`` on ONE image (the paper's setting: a
    3-D target needs one view per camera): rc 0, a camera model with f within 1 %."""
    images = tmp_path / "img"
    images.mkdir()
    cv2.imwrite(str(images / "000-left.png"), capture.images[0, 0])
    out = tmp_path / "cal"
    argv = ["calibrate", "--target", CUBE, "--images", f"{images}/*-left.png", "--out", str(out)]
    assert cli.main(argv) == 0
    cam = read_cameramodel(out / "camera-0.cameramodel")
    f = np.asarray(cam.intrinsics[:2])
    assert np.all(np.abs(f / np.asarray(capture.rig.cameras[0].intrinsics[:2]) - 1) < 0.01)
    assert (out / "report.json").exists()
