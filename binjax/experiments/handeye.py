"""Hand-eye calibration: ViSP's Franka sets beside OpenCV's closed forms, and truth recovery.

Real data (when ``data`` is a folder with ViSP's ``eye-in-hand/`` and ``eye-to-hand/``
sets, as ``../shared/realdata/visp_franka_handeye``; the default when it exists):
  - eye-in-hand, 9x6 chessboard of 23.6 mm: the camera calibrated from the same 8 images
    (as ``binjax handeye`` does without ``--intrinsics``), then every OpenCV closed form
    and binjax's image-space refinement, each scored by its chain RMS (every corner
    re-predicted through base -> flange -> camera with one board pose) and leave-one-out.
  - eye-to-hand, AprilTag 36h11 id 10 of 48 mm, with ViSP's intrinsics (4 points per view
    are too few to calibrate the camera from the same images).
Synthetic (always): a 6-DOF arm with known truth (``binjax.calib.synthetic_handeye``),
``trials`` captures at ``noise_px`` pixel and ``pose_noise_deg`` / ``pose_noise_mm`` robot
noise: the worst hand-eye error and whether the reported sigmas describe the spread; and a
SCARA, whose degenerate direction is reported and resolved by a known target height.
"""

import dataclasses
from pathlib import Path

import cv2
import jax
import matplotlib
import numpy as np
from tqdm import tqdm

from ..calib import (
    HandeyeOptions,
    HandEyeResult,
    calibrate_handeye,
    handeye_images,
    synthetic_handeye,
)
from ..errors import InputError
from ..targets import load_target
from ._report import ExperimentResult, metric, table_md

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NAME = "handeye"
_VISP = Path(__file__).resolve().parents[2].parent / "shared" / "realdata" / "visp_franka_handeye"
# The claims on the ViSP eye-in-hand set and the synthetic arm.
CLAIM_CHAIN_RMS_PX = 4.6
CLAIM_TOL_DEG, CLAIM_TOL_MM, CLAIM_SIGMA_FACTOR = 0.05, 0.5, 1.5
# the synthetic fits skip leave-one-out (50 trials); pose_sigma is set per case
SYNTHETIC_OPTIONS = HandeyeOptions(leave_one_out=False)


def _default_data() -> Path | None:
    return _VISP if _VISP.is_dir() else None


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings. ``data``: ViSP's folder (``eye-in-hand/``, ``eye-to-hand/``) or None."""

    data: Path | None = dataclasses.field(default_factory=_default_data)
    trials: int = 50
    n_views: int = 64
    noise_px: float = 0.3
    pose_noise_deg: float = 0.02
    pose_noise_mm: float = 0.2


QUICK = Config(trials=3, n_views=24)


def _visp_set(folder: Path, target: str, *, intrinsics: Path | None, mode: str):
    if not folder.is_dir():
        raise InputError(f"{folder} does not exist: the ViSP set has eye-in-hand/ and eye-to-hand/")
    return handeye_images(
        load_target(target),
        str(folder / "franka_image-*.png"),
        str(folder / "franka_pose_rPe_*.yaml"),
        pose_format="visp",
        mode=mode,
        intrinsics=None if intrinsics is None else str(intrinsics),
        progress=False,
    )


def real_sets(data: Path) -> dict[str, HandEyeResult]:
    """The ViSP eye-in-hand (camera calibrated from its own images) and eye-to-hand sets."""
    eih, _ = _visp_set(
        data / "eye-in-hand", "chessboard_9x6_23.6mm", intrinsics=None, mode="eye-in-hand"
    )
    eth, _ = _visp_set(
        data / "eye-to-hand",
        "apriltag_36h11_id10_48mm",
        intrinsics=data / "eye-to-hand" / "franka_camera.xml",
        mode="eye-to-hand",
    )
    return {"eye-in-hand": eih, "eye-to-hand": eth}


def comparison_rows(results: dict[str, HandEyeResult]) -> list[dict]:
    """One row per set: every closed form's chain RMS, binjax's chain and leave-one-out RMS."""
    rows = []
    for name, res in results.items():
        scored = {k: v for k, v in res.closed_form.items() if v is not None}
        best = min(scored, key=scored.get)
        row = {"set": name, "views": len(res.view_names)}
        row |= {k: round(v, 3) if v is not None else "failed" for k, v in res.closed_form.items()}
        row |= {
            "best closed form": f"{best} {scored[best]:.3f}",
            "binjax chain": round(res.chain_rms_px(), 3),
            "binjax LOO": round(res.loo_rms_px(), 3),
        }
        rows.append(row)
    return rows


def per_view_figure(results: dict[str, HandEyeResult]):
    """Per-view chain RMS and leave-one-out RMS, with the best closed form's overall RMS."""
    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 3.6), squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items(), strict=True):
        pv = res.per_view()
        x = np.arange(len(pv))
        ax.bar(x - 0.2, [v["rms_px"] for v in pv], 0.4, label="binjax chain")
        ax.bar(x + 0.2, [v["loo_rms_px"] for v in pv], 0.4, label="binjax leave-one-out")
        best = min(v for v in res.closed_form.values() if v is not None)
        ax.axhline(best, color="k", ls="--", lw=1, label=f"best closed form ({best:.2f} px)")
        ax.set_xticks(x, [str(i + 1) for i in x])
        ax.set(xlabel="view", ylabel="RMS (px, OpenCV convention)", title=name)
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def residual_figure(results: dict[str, HandEyeResult]):
    """Chain residual vectors (x10) at each observed point, coloured by view."""
    fig, axes = plt.subplots(1, len(results), figsize=(5.5 * len(results), 4.0), squeeze=False)
    for ax, (name, res) in zip(axes[0], results.items(), strict=True):
        cam = res.camera
        for v in range(res.errors.shape[0]):
            w = res.weight[v] > 0
            q = res.q[v][w]
            e = res.errors[v][w]
            ax.quiver(q[:, 0], q[:, 1], 10 * e[:, 0], 10 * e[:, 1], angles="xy",
                      scale_units="xy", scale=1, width=0.003, color=f"C{v % 10}")  # fmt: skip
        ax.set(xlim=(0, cam.imagersize[0]), ylim=(cam.imagersize[1], 0), aspect="equal")
        ax.set_title(f"{name}: chain residuals x10")
    fig.tight_layout()
    return fig


def synthetic_trials(key, cfg: Config, *, progress: bool = True) -> dict:
    """Truth recovery on a 6-DOF arm (eye-in-hand), ``cfg.trials`` independent captures."""
    pose_sigma = (cfg.pose_noise_deg, cfg.pose_noise_mm)
    errs, z = [], []
    keys = jax.random.split(key, cfg.trials)
    for k in tqdm(keys, desc="hand-eye trials", disable=not progress):
        cap = synthetic_handeye(
            k, mode="eye-in-hand", n_views=cfg.n_views, noise_px=cfg.noise_px,
            pose_noise_deg=cfg.pose_noise_deg, pose_noise_mm=cfg.pose_noise_mm,
        )  # fmt: skip
        res = _solve(cap, "eye-in-hand", pose_sigma=pose_sigma)
        e = hand_eye_error(res.T_hand_eye, np.asarray(cap.T_hand_eye))
        errs.append((np.degrees(np.linalg.norm(e[:3])), 1e3 * np.linalg.norm(e[3:])))
        z.append(e / np.sqrt(np.diag(res.covariance)[:6]))
    errs, z = np.array(errs), np.array(z)
    spread = z.std(axis=0) if len(z) > 1 else np.ones(6)
    return {
        "trials": cfg.trials,
        "rotation_error_deg_max": float(errs[:, 0].max()),
        "translation_error_mm_max": float(errs[:, 1].max()),
        "zscore_std_min": float(spread.min()),
        "zscore_std_max": float(spread.max()),
        "claims_hold": bool(
            errs[:, 0].max() < CLAIM_TOL_DEG
            and errs[:, 1].max() < CLAIM_TOL_MM
            and (len(z) < 10 or np.all((spread > 1 / CLAIM_SIGMA_FACTOR) & (spread < 1.5)))
        ),
    }


def scara_case(key, cfg: Config) -> dict:
    """A SCARA capture: the reported degenerate direction, and the fit with a known height."""
    cap = synthetic_handeye(key, robot="scara", n_views=cfg.n_views, noise_px=cfg.noise_px)
    try:
        _solve(cap, "eye-in-hand")
        refused = None
    except InputError as err:
        refused = str(err).splitlines()[0]
    height = float(cap.T_anchor_target[2, 3])
    sigma = ((0.0, 0.0, cfg.pose_noise_deg), cfg.pose_noise_mm)
    res = _solve(cap, "eye-in-hand", target_height_m=height, pose_sigma=sigma)
    e = hand_eye_error(res.T_hand_eye, np.asarray(cap.T_hand_eye))
    return {
        "without_height": refused,
        "unobservable": [u["description"] for u in res.unobservable],
        "rotation_error_deg": float(np.degrees(np.linalg.norm(e[:3]))),
        "translation_error_mm": float(1e3 * np.linalg.norm(e[3:])),
    }


def _solve(cap, mode, *, pose_sigma=None, target_height_m=None) -> HandEyeResult:
    return calibrate_handeye(
        np.asarray(cap.q), np.asarray(cap.seen), np.asarray(cap.p_target),
        np.asarray(cap.T_base_flange), mode=mode, intrinsics=np.asarray(cap.intrinsics),
        lensmodel="opencv5", imagersize=(640, 480), target_height_m=target_height_m,
        options=dataclasses.replace(SYNTHETIC_OPTIONS, pose_sigma=pose_sigma),
    )  # fmt: skip


def hand_eye_error(T: np.ndarray, T_true: np.ndarray) -> np.ndarray:
    """(6,) error of a hand-eye estimate: rotation vector of ``R_true^T R`` (rad, child axes)
    and translation difference (m, parent axes)."""
    dR = T_true[:3, :3].T @ T[:3, :3]
    return np.r_[cv2.Rodrigues(dR)[0].ravel(), T[:3, 3] - T_true[:3, 3]]


def log_chain_rerun(results: dict[str, HandEyeResult], path) -> Path:
    """A rerun recording of each set's chain: base, flange poses, camera frusta, target points."""
    import rerun as rr

    rec = rr.RecordingStream("binjax-handeye", make_default=False, make_thread_default=False)
    for name, res in results.items():
        root = f"{name}/base"
        rec.log(root, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        H, G = res.T_hand_eye, res.T_anchor_target
        cam = res.camera
        for v, T_bf in enumerate(res.T_base_flange):
            T_bc = T_bf @ H if res.mode == "eye-in-hand" else H
            T_bt = G if res.mode == "eye-in-hand" else T_bf @ G
            rec.log(f"{root}/flange/{v}", rr.Transform3D(translation=T_bf[:3, 3],
                    mat3x3=T_bf[:3, :3]), rr.TransformAxes3D(0.05))  # fmt: skip
            cpath = f"{root}/camera" if res.mode == "eye-to-hand" else f"{root}/camera/{v}"
            if res.mode == "eye-in-hand" or v == 0:
                rec.log(cpath, rr.Transform3D(translation=T_bc[:3, 3], mat3x3=T_bc[:3, :3]))
                rec.log(f"{cpath}/image", rr.Pinhole(image_from_camera=cam.K,
                        resolution=list(cam.imagersize), image_plane_distance=0.05,
                        camera_xyz=rr.ViewCoordinates.RDF))  # fmt: skip
            p = res.p_target @ T_bt[:3, :3].T + T_bt[:3, 3]
            tpath = f"{root}/target" if res.mode == "eye-in-hand" else f"{root}/target/{v}"
            if res.mode == "eye-to-hand" or v == 0:
                rec.log(tpath, rr.Points3D(p, radii=0.003, colors=[230, 120, 20]))
    path = Path(path)
    rec.save(str(path))
    return path


def run(cfg: Config, *, key) -> ExperimentResult:
    """Run the hand-eye experiment (module docstring) with PRNG ``key``.

    Returns markdown (the closed forms vs refinement table on the ViSP sets, the synthetic
    truth-recovery claims), figures (per-view RMS and chain residuals), JSON-ready results
    and a rerun recording of the chains (``files["chain.rrd"]``).
    """
    k_arm, k_scara = jax.random.split(key)
    results: dict = {"config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()}}
    md = ["## hand-eye\n"]
    figures, files = {}, {}
    if cfg.data is not None:
        real = real_sets(Path(cfg.data))
        rows = comparison_rows(real)
        eih = real["eye-in-hand"]
        best = min(v for v in eih.closed_form.values() if v is not None)
        results["real"] = {name: res.report() for name, res in real.items()}
        results["claims"] = {
            "chain_rms_px_below_4.6": eih.chain_rms_px() <= CLAIM_CHAIN_RMS_PX,
            "loo_below_best_closed_form": eih.loo_rms_px() < best,
        }
        md.append(
            f"ViSP Franka sets (`{cfg.data}`): chain RMS in px, OpenCV convention (every target"
            " point re-predicted through base -> flange -> camera with one target pose; the"
            " closed forms with the consensus target pose). Eye-in-hand: the camera is"
            " calibrated from the same 8 images first; eye-to-hand: ViSP's intrinsics.\n"
        )
        md.append(table_md(rows) + "\n")
        md.append(
            f"Claims (eye-in-hand): binjax chain RMS {eih.chain_rms_px():.3f} px <= "
            f"{CLAIM_CHAIN_RMS_PX} px: {results['claims']['chain_rms_px_below_4.6']};"
            f" leave-one-out {eih.loo_rms_px():.3f} px below the best closed form's chain RMS"
            f" {best:.3f} px: {results['claims']['loo_below_best_closed_form']}.\n"
        )
        figures = {"per_view": per_view_figure(real), "residuals": residual_figure(real)}
        files = {"chain.rrd": lambda path: log_chain_rerun(real, path)}
    else:
        md.append("No ViSP data folder (`data`): the real-data comparison is skipped.\n")
    syn = synthetic_trials(k_arm, cfg)
    scara = scara_case(k_scara, cfg)
    results["synthetic_arm"], results["scara"] = syn, scara
    md.append(
        f"Synthetic 6-DOF arm, {syn['trials']} captures of {cfg.n_views} views, {cfg.noise_px} px"
        f" and {cfg.pose_noise_deg} deg / {cfg.pose_noise_mm} mm robot noise: worst hand-eye"
        f" error {syn['rotation_error_deg_max']:.4f} deg, {syn['translation_error_mm_max']:.3f}"
        f" mm (claim < {CLAIM_TOL_DEG} deg, < {CLAIM_TOL_MM} mm); std of (error / reported"
        f" sigma) {syn['zscore_std_min']:.2f} .. {syn['zscore_std_max']:.2f} (claim within"
        f" 1/{CLAIM_SIGMA_FACTOR} .. {CLAIM_SIGMA_FACTOR}); claims hold: {syn['claims_hold']}.\n"
    )
    md.append(
        f'SCARA: without an extra measurement binjax refuses: "{scara["without_height"]}";'
        f" with the known target height the unobservable direction"
        f" ({'; '.join(scara['unobservable'])}) is resolved and the error is"
        f" {scara['rotation_error_deg']:.4f} deg, {scara['translation_error_mm']:.3f} mm.\n"
    )
    metrics = {
        "synthetic_rotation_error_deg_max": metric(syn["rotation_error_deg_max"], "deg"),
        "synthetic_translation_error_mm_max": metric(syn["translation_error_mm_max"], "mm"),
        "scara_translation_error_mm": metric(scara["translation_error_mm"], "mm"),
    }
    if cfg.data is not None:
        unit = "px (OpenCV convention)"
        for name, res in real.items():
            tag = name.replace("-", "_")
            best = min(v for v in res.closed_form.values() if v is not None)
            metrics[f"{tag}_chain_rms_px"] = metric(res.chain_rms_px(), unit)
            metrics[f"{tag}_loo_rms_px"] = metric(res.loo_rms_px(), unit)
            metrics[f"{tag}_best_closed_form_rms_px"] = metric(best, unit)
    return ExperimentResult(
        name=NAME, markdown="\n".join(md), figures=figures, results=results, files=files,
        metrics=metrics,
    )  # fmt: skip
