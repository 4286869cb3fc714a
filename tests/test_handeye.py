"""Hand-eye calibration: OpenCV's closed forms live on ViSP's data, refinement in image space,
synthetic truth recovery (6-DOF arm, SCARA), the ``binjax handeye`` command and its errors."""

import dataclasses
import json
import os
import re
from pathlib import Path

import cv2
import jax
import mrcal
import numpy as np
import pytest
import yaml

from binjax.calib import (
    HANDEYE_CLOSED_FORMS,
    HandeyeOptions,
    calibrate_handeye,
    consensus_pose,
    handeye_closed_forms,
    synthetic_handeye,
)
from binjax.camera import CameraModel
from binjax.cli import main
from binjax.detect import detect_images
from binjax.errors import InputError
from binjax.io import write_cameramodel
from binjax.targets import load_target

VISP = Path(__file__).resolve().parents[1].parent / "shared" / "realdata" / "visp_franka_handeye"
POSE_NOISE = (0.02, 0.2)  # deg, mm: the synthetic encoder noise, and what the solver is told
TOL_DEG, TOL_MM = 0.05, 0.5
NO_LOO = HandeyeOptions(leave_one_out=False)


def _need(path: Path) -> Path:
    if not path.is_dir():
        pytest.skip(f"real data not available: {path} does not exist")
    return path


def _num(p: Path) -> int:
    return int(re.findall(r"\d+", p.stem)[-1])


def _visp_pose(path: Path) -> np.ndarray:
    """ViSP's vpPoseVector YAML, [tx ty tz (m), theta-u (rad)] -> T_base_flange (4x4)."""
    v = np.array(yaml.safe_load(path.read_text())["data"], dtype=np.float64).ravel()
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(v[3:])[0]
    T[:3, 3] = v[:3]
    return T


def _visp_intrinsics(xml: Path) -> np.ndarray:
    """ViSP's franka_camera.xml (perspective model, no distortion) as opencv5 intrinsics."""
    s = xml.read_text()
    px, py, u0, v0 = (
        float(re.search(f"<{k}>([^<]+)</{k}>", s).group(1)) for k in ("px", "py", "u0", "v0")
    )
    return np.array([px, py, u0, v0, 0.0, 0.0, 0.0, 0.0, 0.0])


def _load_set(folder: Path, target: str):
    target = load_target(target)
    images = sorted(folder.glob("franka_image-*.png"), key=_num)
    dets = detect_images(images, target, progress=False)
    assert all(d.ok for d in dets), [d.reason for d in dets]
    q = np.stack([d.q[np.argsort(d.ids)] for d in dets])
    T = np.stack([_visp_pose(folder / f"franka_pose_rPe_{_num(p)}.yaml") for p in images])
    intr = _visp_intrinsics(folder / "franka_camera.xml")
    return dict(
        q=q, seen=np.ones(q.shape[:2]), p=np.asarray(target.points), T=T, intr=intr, images=images
    )


@pytest.fixture(scope="module")
def eih():
    """ViSP's Franka eye-in-hand set: 8 views of a 9x6 chessboard of 23.6 mm."""
    return _load_set(_need(VISP / "eye-in-hand"), "chessboard_9x6_23.6mm")


@pytest.fixture(scope="module")
def eih_result(eih):
    return calibrate_handeye(
        eih["q"], eih["seen"], eih["p"], eih["T"], mode="eye-in-hand", intrinsics=eih["intr"],
        lensmodel="opencv5", imagersize=(640, 480),
    )  # fmt: skip


# ----------------------------------------------------------------------------- OpenCV, live


def _cv_pnp(q, p, K):
    """(n, 4, 4) T_cam_target per view with cv2.solvePnP (its default, iterative)."""
    out = []
    for qv in q:
        _, r, t = cv2.solvePnP(p, qv, K, None)
        out.append(np.r_[np.c_[cv2.Rodrigues(r)[0], t], [[0, 0, 0, 1]]])
    return np.stack(out)


def _cv_closed_forms(A, B):
    """{method: T_flange_cam0} from OpenCV, eye-in-hand, independent of binjax."""
    Ainv = np.linalg.inv(A)
    Hs = {}
    for name in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
        R, t = cv2.calibrateHandEye(
            A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3],
            method=getattr(cv2, f"CALIB_HAND_EYE_{name}"),
        )  # fmt: skip
        Hs[name] = np.r_[np.c_[R, t], [[0, 0, 0, 1]]]
    for name in ("SHAH", "LI"):
        _, _, R, t = cv2.calibrateRobotWorldHandEye(
            list(B[:, :3, :3]), list(B[:, :3, 3:]), list(Ainv[:, :3, :3]), list(Ainv[:, :3, 3:]),
            method=getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{name}"),
        )  # fmt: skip
        Hs[name] = np.linalg.inv(np.r_[np.c_[R, t], [[0, 0, 0, 1]]])  # returned: T_cam_flange
    return Hs


def _cv_chain_sq(A, B, H, q, p, K, fit, predict):
    """Squared errors (px^2) of the views ``predict`` through base -> flange -> camera, with
    the consensus board pose (SVD chordal mean, mean translation) of the views ``fit``."""
    Tbt = A[fit] @ H @ B[fit]
    U, _, Vt = np.linalg.svd(Tbt[:, :3, :3].sum(0))
    G = np.eye(4)
    G[:3, :3] = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    G[:3, 3] = Tbt[:, :3, 3].mean(0)
    sq = []
    for v in predict:
        Tc = np.linalg.inv(H) @ np.linalg.inv(A[v]) @ G
        qq, _ = cv2.projectPoints(p, cv2.Rodrigues(Tc[:3, :3])[0], Tc[:3, 3], K, None)
        sq.append(((qq.reshape(-1, 2) - q[v]) ** 2).sum(-1))
    return np.concatenate(sq)


def _K(intr):
    return np.array([[intr[0], 0, intr[2]], [0, intr[1], intr[3]], [0, 0, 1.0]])


def test_visp_closed_forms_as_opencv_computes_them(eih, eih_result):
    """OpenCV's best closed form re-predicts the corners with about 6.0 px; binjax's seeds
    reproduce each method's chain RMS."""
    A, q, p, K = eih["T"], eih["q"], eih["p"], _K(eih["intr"])
    B = _cv_pnp(q, p, K)
    views = list(range(len(A)))
    rms = {
        name: float(np.sqrt(_cv_chain_sq(A, B, H, q, p, K, views, views).mean()))
        for name, H in _cv_closed_forms(A, B).items()
    }
    best = min(rms, key=rms.get)
    assert best in ("SHAH", "DANIILIDIS") and 5.5 < rms[best] < 6.5, rms
    assert set(eih_result.closed_form) == set(HANDEYE_CLOSED_FORMS)
    for name, r in rms.items():
        assert eih_result.closed_form[name] == pytest.approx(r, abs=0.05), name
    assert eih_result.seed_method == best


@pytest.fixture(scope="module")
def best_closed_form_loo(eih):
    """The best OpenCV closed form's own leave-one-view-out chain RMS on the ViSP set (px)."""
    A, q, p, K = eih["T"], eih["q"], eih["p"], _K(eih["intr"])
    B = _cv_pnp(q, p, K)
    loo = {}
    for v in range(len(A)):
        keep = [u for u in range(len(A)) if u != v]
        for name, H in _cv_closed_forms(A[keep], B[keep]).items():
            loo.setdefault(name, []).append(_cv_chain_sq(A, B, H, q, p, K, keep, [v]))
    return min(float(np.sqrt(np.concatenate(x).mean())) for x in loo.values())


def test_visp_refinement_beats_the_closed_forms(eih_result, best_closed_form_loo):
    rep = eih_result.report()
    best_closed = min(v for v in rep["closed_form"].values() if v is not None)
    assert rep["chain_rms_px"] <= 4.6
    assert rep["chain_rms_px"] < best_closed - 1.0
    # leave-one-view-out against the closed forms' own leave-one-view-out (like with like)
    assert rep["loo_rms_px"] < best_closed_form_loo


@pytest.mark.xfail(
    strict=True,
    reason="claim: loo_rms_px < the best closed form's in-sample chain RMS; measured"
    " 7.13 px vs 5.79 px: 12 parameters from 8 views whose residuals are per-view offsets"
    " (robot pose error of a few mm), so every held-out view costs ~1.6x its in-sample RMS",
)
def test_visp_loo_below_the_best_closed_form_chain_rms(eih_result):
    best_closed = min(v for v in eih_result.closed_form.values() if v is not None)
    assert eih_result.loo_rms_px() < best_closed


def test_visp_report(eih_result):
    rep = json.loads(json.dumps(eih_result.report()))  # JSON-ready
    for key in ("T_flange_cam0", "T_base_target", "chain_rms_px", "loo_rms_px", "per_view",
                "seed_method", "closed_form", "unobservable", "sigma"):  # fmt: skip
        assert key in rep, key
    assert "T_flange_cam" not in rep and eih_result.names == ("T_flange_cam0", "T_base_target")
    assert np.array(rep["T_flange_cam0"]).shape == (4, 4)
    assert rep["unobservable"] == [] and rep["mode"] == "eye-in-hand"
    assert len(rep["per_view"]) == 8 and all(v["loo_rms_px"] > 0 for v in rep["per_view"])
    s = rep["sigma"]["T_flange_cam0"]
    assert 0 < max(s["rotation_deg"]) < 1 and 0 < max(s["translation_mm"]) < 5
    # the camera model holds the camera's pose in the flange frame: rt_cam_flange
    T_cam_flange = np.linalg.inv(np.array(rep["T_flange_cam0"]))
    rt = np.asarray(eih_result.camera.rt_cam_ref)
    np.testing.assert_allclose(cv2.Rodrigues(rt[:3])[0], T_cam_flange[:3, :3], atol=1e-12)
    np.testing.assert_allclose(rt[3:], T_cam_flange[:3, 3], atol=1e-12)


def test_visp_free_intrinsics_with_their_own_prior(eih, best_closed_form_loo):
    """Intrinsics from the same images, refined with their calibration covariance as prior,
    jointly with the hand-eye and the target pose: chain RMS no worse than the fixed
    intrinsics' (4.55 px), and its leave-one-view-out (each held-out view's intrinsics, hand-eye
    and target pose refitted without it) below the best closed form's own (7.68 px)."""
    from binjax.calib import calibrate

    cal = calibrate(
        eih["q"][None], eih["seen"][None], eih["p"], lensmodel="opencv5", imagersizes=[(640, 480)]
    )
    intr, cov = np.asarray(cal.cameras[0].intrinsics), cal.covariance[:9, :9]
    kw = dict(
        mode="eye-in-hand",
        intrinsics=intr,
        lensmodel="opencv5",
        imagersize=(640, 480),
        options=NO_LOO,
    )
    fixed = calibrate_handeye(eih["q"], eih["seen"], eih["p"], eih["T"], **kw)
    free = calibrate_handeye(
        eih["q"], eih["seen"], eih["p"], eih["T"], intrinsics_covariance=cov,
        **{**kw, "options": HandeyeOptions()},
    )  # fmt: skip
    assert free.chain_rms_px() <= fixed.chain_rms_px() + 1e-9
    assert free.chain_rms_px() <= 4.55
    assert free.loo_rms_px() < best_closed_form_loo
    prior_sigma = np.sqrt(np.diag(cov))
    moved = (np.asarray(free.camera.intrinsics) - intr) / prior_sigma
    assert 0 < np.abs(moved).max() < 3
    post = np.array(free.sigma()["intrinsics"])
    assert np.all(post <= prior_sigma * (1 + 1e-6)) and post[0] > 0
    assert free.covariance.shape == (21, 21) and fixed.covariance.shape == (12, 12)


# ----------------------------------------------------------------------------- synthetic


def _errors(res, cap):
    """Rotation error vector (rad, about the child axes) and translation error (m) of H."""
    H, Ht = res.T_hand_eye, np.asarray(cap.T_hand_eye)
    dR = Ht[:3, :3].T @ H[:3, :3]
    return np.r_[cv2.Rodrigues(dR)[0].ravel(), H[:3, 3] - Ht[:3, 3]]


def _solve_synthetic(cap, mode, *, pose_sigma=None, **data):
    """Without leave-one-out; ``data``: target_height_m, touch_off."""
    return calibrate_handeye(
        np.asarray(cap.q), np.asarray(cap.seen), np.asarray(cap.p_target),
        np.asarray(cap.T_base_flange), mode=mode, intrinsics=np.asarray(cap.intrinsics),
        lensmodel="opencv5", imagersize=(640, 480),
        options=dataclasses.replace(NO_LOO, pose_sigma=pose_sigma), **data,
    )  # fmt: skip


@pytest.mark.parametrize("mode", ["eye-in-hand", "eye-to-hand"])
def test_closed_forms_exact_without_noise(mode):
    """Every closed form returns the true H from exact poses (OpenCV's argument conventions)."""
    cap = synthetic_handeye(
        jax.random.key(3), mode=mode, n_views=12, noise_px=0.0, pose_noise_deg=0.0,
        pose_noise_mm=0.0,
    )  # fmt: skip
    # exact target poses in the camera from the truth
    H, G, A = (np.asarray(x) for x in (cap.T_hand_eye, cap.T_anchor_target, cap.T_base_flange))
    M = np.linalg.inv(A) if mode == "eye-in-hand" else A
    B = np.linalg.inv(H)[None] @ M @ G[None]
    for name, Hc in handeye_closed_forms(A, B, mode=mode).items():
        np.testing.assert_allclose(Hc, H, atol=1e-6, err_msg=name)
    np.testing.assert_allclose(consensus_pose(np.linalg.inv(M) @ H @ B), G, atol=1e-9)


@pytest.mark.parametrize("mode", ["eye-in-hand", "eye-to-hand"])
def test_synthetic_arm_one_capture(mode):
    cap = synthetic_handeye(jax.random.key(7), mode=mode, n_views=64)
    res = _solve_synthetic(cap, mode, pose_sigma=POSE_NOISE)
    e = _errors(res, cap)
    assert np.degrees(np.linalg.norm(e[:3])) < TOL_DEG and 1e3 * np.linalg.norm(e[3:]) < TOL_MM
    assert res.unobservable == [] and res.converged


@pytest.mark.slow
def test_synthetic_arm_truth_recovery_50_trials():
    """0.3 px, 0.02 deg / 0.2 mm pose noise, 64 views: every trial within 0.05 deg and 0.5 mm;
    the reported sigma within a factor 1.5 of the spread (std of z-scores per component)."""
    errs, z = [], []
    for k in range(50):
        cap = synthetic_handeye(jax.random.key(1000 + k), mode="eye-in-hand", n_views=64)
        res = _solve_synthetic(cap, "eye-in-hand", pose_sigma=POSE_NOISE)
        e = _errors(res, cap)
        errs.append((np.degrees(np.linalg.norm(e[:3])), 1e3 * np.linalg.norm(e[3:])))
        z.append(e / np.sqrt(np.diag(res.covariance)[:6]))
    errs, z = np.array(errs), np.array(z)
    assert errs[:, 0].max() < TOL_DEG, errs[:, 0].max()
    assert errs[:, 1].max() < TOL_MM, errs[:, 1].max()
    spread = z.std(axis=0)
    assert np.all((spread > 1 / 1.5) & (spread < 1.5)), spread


@pytest.mark.parametrize("mode", ["eye-in-hand", "eye-to-hand"])
def test_scara_degenerate_direction_is_reported(mode):
    cap = synthetic_handeye(jax.random.key(11), mode=mode, robot="scara", n_views=64)
    nH, nG = (
        ("T_flange_cam0", "T_base_target")
        if mode == "eye-in-hand"
        else ("T_base_cam0", "T_flange_target")
    )
    with pytest.raises(InputError) as err:
        _solve_synthetic(cap, mode)
    msg = str(err.value)
    assert f"translation z of {nH}" in msg and f"translation z of {nG}" in msg
    assert "--target-height" in msg and "--touch-off" in msg
    # one sentence for a user: no Python keyword arguments, no "leaves ... trades ... unobservable"
    assert "target_height_m" not in msg and "=:" not in msg and "unobservable" not in msg


def test_scara_recovered_with_a_known_target_height():
    cap = synthetic_handeye(jax.random.key(11), robot="scara", n_views=64)
    G = np.asarray(cap.T_anchor_target)
    sigma = ((0.0, 0.0, POSE_NOISE[0]), POSE_NOISE[1])  # a SCARA's poses err about z only
    res = _solve_synthetic(cap, "eye-in-hand", target_height_m=float(G[2, 3]), pose_sigma=sigma)
    [u] = res.unobservable
    assert u["description"] in (
        "translation z of T_flange_cam0 trades with translation z of T_base_target",
        "translation z of T_base_target trades with translation z of T_flange_cam0",
    )
    assert u["resolved_by"] == ["target_height_m"] and u["relative_singular_value"] < 1e-10
    e = _errors(res, cap)
    assert np.degrees(np.linalg.norm(e[:3])) < TOL_DEG and 1e3 * np.linalg.norm(e[3:]) < TOL_MM
    # a touch-off point (a board corner's base-frame position) resolves it as well
    p = np.asarray(cap.p_target)[10]
    res2 = _solve_synthetic(
        cap, "eye-in-hand", touch_off=(p, G[:3, :3] @ p + G[:3, 3]), pose_sigma=sigma
    )
    e2 = _errors(res2, cap)
    assert np.degrees(np.linalg.norm(e2[:3])) < TOL_DEG and 1e3 * np.linalg.norm(e2[3:]) < TOL_MM


@pytest.mark.slow
def test_scara_truth_recovery_10_trials():
    sigma = ((0.0, 0.0, POSE_NOISE[0]), POSE_NOISE[1])
    for k in range(10):
        cap = synthetic_handeye(jax.random.key(2000 + k), robot="scara", n_views=64)
        h = float(cap.T_anchor_target[2, 3])
        e = _errors(_solve_synthetic(cap, "eye-in-hand", target_height_m=h, pose_sigma=sigma), cap)
        assert np.degrees(np.linalg.norm(e[:3])) < TOL_DEG and 1e3 * np.linalg.norm(e[3:]) < TOL_MM


def test_api_rejects_too_few_views_and_mm_poses(eih):
    kw = dict(
        mode="eye-in-hand", intrinsics=eih["intr"], lensmodel="opencv5", imagersize=(640, 480)
    )
    with pytest.raises(InputError, match="at least 3"):
        calibrate_handeye(eih["q"][:2], eih["seen"][:2], eih["p"], eih["T"][:2], **kw)
    T_mm = eih["T"].copy()
    T_mm[:, :3, 3] *= 1000
    with pytest.raises(InputError, match="millimetres"):
        calibrate_handeye(eih["q"], eih["seen"], eih["p"], T_mm, **kw)


def test_options_defaults_immutable_and_checked(eih):
    """HandeyeOptions carries the tuning knobs with their documented defaults; frozen;
    a bad value is refused by calibrate_handeye with one clear error."""
    o = HandeyeOptions()
    assert dataclasses.asdict(o) == {
        "measurement_sigma_m": 1e-4,
        "pose_sigma": None,
        "loss": "huber",
        "loss_scale_px": None,
        "outlier_sigma": 5.0,
        "max_rounds": 5,
        "leave_one_out": True,
        "rank_rtol": 1e-6,
        "max_steps": 200,
    }
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.loss = "cauchy"
    with pytest.raises(TypeError):
        HandeyeOptions(1e-4)  # keywords only
    assert dataclasses.replace(o, loss="cauchy").loss == "cauchy" and o.loss == "huber"
    kw = dict(
        mode="eye-in-hand", intrinsics=eih["intr"], lensmodel="opencv5", imagersize=(640, 480)
    )
    with pytest.raises(InputError, match="loss 'l1'"):
        calibrate_handeye(
            eih["q"], eih["seen"], eih["p"], eih["T"], options=HandeyeOptions(loss="l1"), **kw
        )
    opts = HandeyeOptions(pose_sigma=(-1.0, 0.2))  # checked where it is used
    with pytest.raises(InputError, match="pose_sigma must be non-negative"):
        calibrate_handeye(eih["q"], eih["seen"], eih["p"], eih["T"], options=opts, **kw)


@pytest.mark.parametrize("key", ["T_flange_cam0", "T_flange_cam", "T_base_cam0", "T_base_cam"])
def test_export_reads_handeye_reports_new_and_old_keys(tmp_path, key):
    """binjax export reads report.json's T_flange_cam0 / T_base_cam0, and the T_flange_cam /
    T_base_cam of reports written before the rename."""
    from binjax.export import export_from_run
    from binjax.export._demo import demo_setup
    from binjax.runtime import read_bundle

    setup = demo_setup()
    cal, he = tmp_path / "cal", tmp_path / "he"
    cal.mkdir()
    he.mkdir()
    for k, cam in enumerate(setup["cameras"]):
        write_cameramodel(cal / f"camera-{k}.cameramodel", cam)
    mount = "flange" if key.startswith("T_flange") else "base"
    T = setup[f"T_{mount}_cam0"]
    mode = "eye-in-hand" if mount == "flange" else "eye-to-hand"
    (he / "report.json").write_text(json.dumps({"mode": mode, key: T.tolist()}))
    overrides = {
        "pipeline": {"kind": "blob_stereo", "config": {}},
        "safety": setup["safety"],
        "transforms": {"T_base_flange": setup["T_base_flange"].tolist()},
    }
    blank = np.zeros((480, 640), np.uint8)  # the self-test pair: it must give no pick
    b = read_bundle(export_from_run([cal, he], tmp_path / "b", overrides=overrides,
                                    golden_pair=(blank, blank)))  # fmt: skip
    assert b.manifest["mount"] == mount
    np.testing.assert_allclose(b.transforms[f"T_{mount}_cam0"], T, atol=1e-12)


# ----------------------------------------------------------------------------- CLI


def _run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def _handeye_args(
    images, poses, out, *, fmt="visp", mode="eye-in-hand", target="chessboard_9x6_23.6mm", extra=()
):
    return ["handeye", "--target", target, "--images", str(images), "--poses", str(poses),
            "--pose-format", fmt, "--mode", mode, "--out", str(out), *extra]  # fmt: skip


@pytest.fixture(scope="module")
def visp_cameramodel(tmp_path_factory):
    folder = _need(VISP / "eye-in-hand")
    path = tmp_path_factory.mktemp("cam") / "visp.cameramodel"
    write_cameramodel(
        path, CameraModel("opencv5", _visp_intrinsics(folder / "franka_camera.xml"), (640, 480))
    )
    return path


def test_cli_eye_in_hand_calibrates_the_camera_first(eih, tmp_path, capsys):
    d = VISP / "eye-in-hand"
    out = tmp_path / "out"
    rc, text, err = _run(
        _handeye_args(d / "franka_image-*.png", d / "franka_pose_rPe_*.yaml", out), capsys
    )
    assert rc == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["intrinsics_source"]["calibrated_from_the_same_images"]
    assert rep["chain_rms_px"] <= 4.6 < min(v for v in rep["closed_form"].values() if v)
    assert [p["image"] for p in rep["pairs"]] == [f"franka_image-{i}.png" for i in range(1, 9)]
    m = mrcal.cameramodel(str(out / "camera-0.cameramodel"))
    T_cam_flange = np.linalg.inv(np.array(rep["T_flange_cam0"]))
    np.testing.assert_allclose(m.extrinsics_Rt_fromref()[:3], T_cam_flange[:3, :3], atol=1e-9)
    np.testing.assert_allclose(m.extrinsics_Rt_fromref()[3], T_cam_flange[:3, 3], atol=1e-9)
    assert "chain RMS" in text


def test_cli_eye_to_hand_apriltag(tmp_path, capsys, visp_cameramodel):
    d = _need(VISP / "eye-to-hand")
    try:
        load_target("apriltag_36h11_id10_48mm")
    except Exception as e:  # noqa: BLE001
        pytest.skip(f"the apriltag target is not available yet: {e}")
    out = tmp_path / "out"
    args = _handeye_args(
        d / "franka_image-*.png", d / "franka_pose_rPe_*.yaml", out, mode="eye-to-hand",
        target="apriltag_36h11_id10_48mm", extra=("--intrinsics", str(visp_cameramodel)),
    )  # fmt: skip
    rc, _, err = _run(args, capsys)
    assert rc == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert "T_base_cam0" in rep and "T_flange_target" in rep and rep["n_views_used"] == 8
    assert rep["chain_rms_px"] < min(v for v in rep["closed_form"].values() if v)


def _links(src: Path, dest: Path, pattern: str, keep=None):
    dest.mkdir(parents=True, exist_ok=True)
    for f in sorted(src.glob(pattern), key=_num):
        if keep is None or _num(f) in keep:
            os.symlink(f, dest / f.name)


def _matrix_poses(dest: Path, T: np.ndarray, images: list[Path]):
    dest.mkdir(parents=True, exist_ok=True)
    for Ti, img in zip(T, images, strict=True):
        (dest / f"pose_{_num(img)}.txt").write_text(
            "\n".join(" ".join(f"{x:.12g}" for x in row) for row in Ti) + "\n"
        )


def _bad_case(case, eih, tmp_path):
    d = VISP / "eye-in-hand"
    imgs, poses = tmp_path / "img", tmp_path / "pose"
    extra = ()
    fmt = "visp"
    if case == "count":
        _links(d, imgs, "franka_image-*.png")
        _links(d, poses, "franka_pose_rPe_*.yaml", keep=set(range(1, 8)))
        expect = "do not match"
    elif case == "few":
        _links(d, imgs, "franka_image-*.png", keep={1, 2})
        _links(d, poses, "franka_pose_rPe_*.yaml", keep={1, 2})
        expect = "at least 3"
    else:
        _links(d, imgs, "franka_image-*.png")
        T = eih["T"].copy()
        fmt = "matrix4x4"
        if case == "rotation":
            T[3, :3, :3] *= 1.05
            expect = "not a rotation"
        elif case == "mm":
            T[:, :3, 3] *= 1000.0
            expect = "millimetres"
        else:  # scara: every pose rotated about the base z axis only
            for i, Ti in enumerate(T):
                a = 0.4 * i - 1.2
                Ti[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.0, a]))[0] @ np.diag([1.0, -1.0, -1.0])
            expect = "--target-height"
        _matrix_poses(poses, T, eih["images"])
    pattern = "pose_*.txt" if fmt == "matrix4x4" else "franka_pose_rPe_*.yaml"
    return imgs / "franka_image-*.png", poses / pattern, fmt, extra, expect


@pytest.mark.parametrize("case", ["count", "rotation", "mm", "scara", "few"])
def test_cli_bad_input_one_clear_error_and_nothing_written(
    case, eih, tmp_path, capsys, visp_cameramodel
):
    images, poses, fmt, extra, expect = _bad_case(case, eih, tmp_path)
    out = tmp_path / "out"
    args = _handeye_args(
        images, poses, out, fmt=fmt, extra=("--intrinsics", str(visp_cameramodel), *extra)
    )
    rc, _, err = _run(args, capsys)
    assert rc == 2
    lines = [line for line in err.splitlines() if line.startswith("binjax: error:")]
    assert len(lines) == 1 and expect in lines[0], err
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")]
