"""Stereo calibration: truth recovery on a synthetic rig, and a real set beside OpenCV.

Default (no data files): a known 640x480 stereo rig (``binjax.calib.DEFAULT_RIG``) sees a
9x6 chessboard in ``n_views`` random poses with Gaussian pixel noise; binjax and
``cv2.stereoCalibrate`` calibrate the same corners, and ``trials`` Monte-Carlo repeats
check that binjax's reported sigmas describe its actual error. With ``data`` set, the same
comparison runs on real images (the OpenCV stereo sample layout: ``left*.jpg``,
``right*.jpg``).
"""

import dataclasses
from pathlib import Path

import cv2
import jax
import matplotlib
import numpy as np
from tqdm import tqdm

from ..calib import DEFAULT_RIG, Calibration, calibrate, chessboard_points, synthetic_capture
from ._report import ExperimentResult, table_md

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NAME = "calibration"
_CV_FLAGS = {"opencv4": cv2.CALIB_FIX_K3, "opencv5": 0, "opencv8": cv2.CALIB_RATIONAL_MODEL}


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings. ``data``: a folder of real stereo pairs (``left*.jpg`` / ``right*.jpg``)."""

    n_views: int = 20
    noise_px: float = 0.3
    trials: int = 50
    lensmodel: str = "opencv5"
    data: Path | None = None
    target: str = "chessboard_9x6_25mm"
    left: str = "left*.jpg"
    right: str = "right*.jpg"


QUICK = Config(n_views=12, trials=5)


def opencv_stereo(q: np.ndarray, seen: np.ndarray, p_target, imagersize, lensmodel: str) -> dict:
    """OpenCV's pipeline on the same corners: calibrateCamera per camera, then stereoCalibrate.

    Only views where both cameras saw every point are used (OpenCV needs full pairs).
    Returns its RMS (OpenCV convention), K, D per camera and T (m).
    """
    full = np.flatnonzero(seen.all(axis=(0, 2)))
    obj = [np.asarray(p_target, np.float32)] * len(full)
    img = [[q[k, v].astype(np.float32) for v in full] for k in range(2)]
    flags = _CV_FLAGS[lensmodel]
    mono = [cv2.calibrateCamera(obj, img[k], imagersize, None, None, flags=flags) for k in range(2)]
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    rms, K0, D0, K1, D1, R, T, *_ = cv2.stereoCalibrate(
        obj,
        img[0],
        img[1],
        mono[0][1],
        mono[0][2],
        mono[1][1],
        mono[1][2],
        imagersize,
        flags=flags,
        criteria=crit,
    )
    return {
        "rms_px": float(rms),
        "K": [K0, K1],
        "D": [D0.ravel(), D1.ravel()],
        "R": R,
        "T": T.ravel(),
    }


def _intrinsics_of(cv: dict, k: int, n: int) -> np.ndarray:
    K = cv["K"][k]
    return np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], cv["D"][k][: n - 4]]


def residual_figure(cal: Calibration):
    """Residual scatter per camera and residual vectors across the image."""
    n = len(cal.cameras)
    fig, axes = plt.subplots(2, n, figsize=(5 * n, 8), squeeze=False)
    for k in range(n):
        used = cal.weight[k] > 0
        e = cal.errors[k][used]
        axes[0, k].scatter(e[:, 0], e[:, 1], s=3, alpha=0.5)
        axes[0, k].set_aspect("equal")
        axes[0, k].set_title(f"camera {k} residuals (px), RMS {cal.rms_px(k):.3f}")
        pred = (cal.q[k] + cal.errors[k])[used]
        axes[1, k].quiver(
            pred[:, 0],
            pred[:, 1],
            e[:, 0],
            -e[:, 1],
            angles="xy",
            scale=0.05,
            scale_units="xy",
            width=0.002,
        )
        w, h = cal.cameras[k].imagersize
        axes[1, k].set_xlim(0, w)
        axes[1, k].set_ylim(h, 0)
        axes[1, k].set_title(f"camera {k} residual vectors (x20)")
    fig.tight_layout()
    return fig


def per_view_figure(cal: Calibration):
    """Per-view RMS bars, one colour per camera."""
    views = cal.per_view()
    fig, ax = plt.subplots(figsize=(max(6, 0.4 * len(views)), 3.5))
    x = np.arange(len(views))
    width = 0.8 / len(cal.cameras)
    for k in range(len(cal.cameras)):
        vals = [v["rms_px_per_camera"][k] or 0.0 for v in views]
        ax.bar(x + k * width, vals, width, label=f"camera {k}")
    ax.set_xticks(x + 0.4 - width / 2, [v["name"] for v in views], rotation=70, fontsize=7)
    ax.set_ylabel("RMS (px, OpenCV convention)")
    ax.legend()
    fig.tight_layout()
    return fig


def compare_rows(cal: Calibration, cv: dict, truth: np.ndarray | None = None) -> list[dict]:
    """binjax vs OpenCV (vs truth) for each camera's fx fy cx cy and the baseline."""
    sig = cal.intrinsics_sigma()
    rows = []
    names = ["fx", "fy", "cx", "cy"]
    for k in range(len(cal.cameras)):
        ours = np.asarray(cal.cameras[k].intrinsics)
        theirs = _intrinsics_of(cv, k, len(ours))
        for i, nm in enumerate(names):
            row = {
                "parameter": f"cam{k} {nm}",
                "binjax": float(ours[i]),
                "sigma": float(sig[k, i]),
                "opencv": float(theirs[i]),
            }
            if truth is not None:
                row["truth"] = float(truth[k, i])
            rows.append(row)
    row = {
        "parameter": "baseline mm",
        "binjax": 1000 * cal.report()["baseline_m"],
        "sigma": float("nan"),
        "opencv": 1000 * float(np.linalg.norm(cv["T"])),
    }
    if truth is not None:
        row["truth"] = 1000 * float(np.linalg.norm(DEFAULT_RIG.rt_cam_cam0[0, 3:]))
    rows.append(row)
    return rows


def _shared_vector(params) -> np.ndarray:
    return np.r_[np.asarray(params.intrinsics).ravel(), np.asarray(params.rt_cam_cam0).ravel()]


def monte_carlo(key, cfg: Config) -> dict:
    """Repeat the synthetic calibration; z-scores of every shared parameter against truth."""
    p_target = np.asarray(chessboard_points())
    z, err, sig = [], [], []
    for trial_key in tqdm(jax.random.split(key, cfg.trials), desc="monte carlo", unit="trial"):
        truth, q_true, q = synthetic_capture(trial_key, n_views=cfg.n_views, noise_px=cfg.noise_px)
        seen = _inside(np.asarray(q_true))
        cal = calibrate(
            np.asarray(q), seen, p_target, lensmodel=cfg.lensmodel, imagersizes=[(640, 480)] * 2
        )
        e = _shared_vector(cal.params) - _shared_vector(truth)
        s = np.sqrt(np.diag(cal.covariance))
        z.append(e / s)
        err.append(e)
        sig.append(s)
    z, err, sig = np.array(z), np.array(err), np.array(sig)
    ratio = err.std(axis=0) / sig.mean(axis=0)
    return {
        "trials": cfg.trials,
        "fraction_all_within_3_sigma": float(np.mean(np.all(np.abs(z) < 3, axis=1))),
        "fraction_each_within_3_sigma": np.mean(np.abs(z) < 3, axis=0).tolist(),
        "empirical_over_reported_sigma": ratio.tolist(),
        "ratio_min": float(ratio.min()),
        "ratio_max": float(ratio.max()),
    }


def _inside(q_true: np.ndarray, size=(640, 480)) -> np.ndarray:
    return (
        (q_true[..., 0] > 0)
        & (q_true[..., 0] < size[0] - 1)
        & (q_true[..., 1] > 0)
        & (q_true[..., 1] < size[1] - 1)
    ).astype(float)


def run(cfg: Config = Config(), *, key=None) -> ExperimentResult:
    """Run the calibration experiment; see the module docstring."""
    key = jax.random.key(0) if key is None else key
    k_one, k_mc = jax.random.split(key)
    p_target = np.asarray(chessboard_points())
    results: dict = {"config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()}}
    md = ["## calibration\n"]
    figures = {}
    if cfg.data is None:
        truth, q_true, q = synthetic_capture(k_one, n_views=cfg.n_views, noise_px=cfg.noise_px)
        q, seen = np.asarray(q), _inside(np.asarray(q_true))
        imagersizes = [(640, 480)] * 2
        names = [f"view{v:02d}" for v in range(cfg.n_views)]
        truth_intr = np.asarray(truth.intrinsics)
        md.append(
            f"Synthetic rig (known truth): {cfg.n_views} views of a 9x6 chessboard, Gaussian"
            f" noise {cfg.noise_px} px per coordinate, model {cfg.lensmodel}.\n"
        )
    else:
        from ..calib._from_images import detect_views
        from ..targets import load_target

        target = load_target(cfg.target)
        patterns = [str(Path(cfg.data) / cfg.left), str(Path(cfg.data) / cfg.right)]
        q, seen, imagersizes, names, failed = detect_views(target, patterns)
        p_target, truth_intr = target.points, None
        results["failed_images"] = failed
        md.append(f"Real images from `{cfg.data}` ({cfg.target}), model {cfg.lensmodel}.\n")
    cal = calibrate(
        q, seen, p_target, lensmodel=cfg.lensmodel, imagersizes=imagersizes, view_names=names
    )
    cv = opencv_stereo(q, seen, p_target, imagersizes[0], cfg.lensmodel)
    rows = compare_rows(cal, cv, truth_intr)
    results["binjax"] = cal.report()
    results["opencv"] = {"rms_px": cv["rms_px"], "baseline_m": float(np.linalg.norm(cv["T"]))}
    results["rms_ratio_binjax_over_opencv"] = cal.rms_px() / cv["rms_px"]
    md.append(
        f"RMS (OpenCV convention): binjax {cal.rms_px():.4f} px, cv2.stereoCalibrate"
        f" {cv['rms_px']:.4f} px (ratio {cal.rms_px() / cv['rms_px']:.5f});"
        f" outliers dropped {cal.n_outliers}.\n"
    )
    md.append(table_md(rows) + "\n")
    if cfg.data is None and cfg.trials > 0:
        mc = monte_carlo(k_mc, cfg)
        results["monte_carlo"] = mc
        md.append(
            f"Monte Carlo, {mc['trials']} trials: all {len(mc['empirical_over_reported_sigma'])}"
            f" shared parameters within 3 sigma of the truth in"
            f" {100 * mc['fraction_all_within_3_sigma']:.0f} % of trials (claim: >= 95 %);"
            f" empirical spread / reported sigma between {mc['ratio_min']:.2f} and"
            f" {mc['ratio_max']:.2f} (claim: within 1/1.5 .. 1.5).\n"
        )
    figures["residuals"] = residual_figure(cal)
    figures["per_view"] = per_view_figure(cal)
    return ExperimentResult(name=NAME, markdown="\n".join(md), figures=figures, results=results)
