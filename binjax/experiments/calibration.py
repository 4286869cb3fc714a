"""Stereo calibration: truth recovery on a synthetic rig, and a real set beside OpenCV.

Default (no data files): a known 640x480 stereo rig (``binjax.calib.DEFAULT_RIG``) sees a
9x6 chessboard in ``n_views`` random poses with Gaussian pixel noise; binjax and
``cv2.stereoCalibrate`` calibrate the same corners, and ``trials`` Monte-Carlo repeats
check that binjax's reported sigmas describe its actual error. With ``data`` set, the same
comparison runs on real images (the OpenCV stereo sample layout: ``left*.jpg``,
``right*.jpg``).
"""

import dataclasses
import functools
import re
from pathlib import Path

import cv2
import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from tqdm import tqdm

from ..calib import (
    Calibration,
    RigParams,
    calibrate,
    chessboard_points,
    seed_rig,
    synthetic_capture,
)
from ..camera import mrcal_lensmodel, project, unproject
from ..errors import InputError
from ._report import ExperimentResult, metric, table_md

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
    outlier_sigma: float = 5.0
    uncertainty_grid: tuple[int, int] = (48, 36)


QUICK = Config(n_views=12, trials=5, uncertainty_grid=(16, 12))


def opencv_stereo(q: np.ndarray, seen: np.ndarray, p_target, imagersize, lensmodel: str) -> dict:
    """OpenCV's pipeline on the same corners: calibrateCamera per camera, then stereoCalibrate.

    Only views where both cameras saw every point are used (OpenCV needs full pairs).
    Returns its RMS (OpenCV convention), K, D per camera and T (m).
    """
    full = np.flatnonzero(seen.all(axis=(0, 2)))
    obj = [np.asarray(p_target, np.float32)] * len(full)
    img = [[q[k, v].astype(np.float32) for v in full] for k in range(2)]
    if lensmodel not in _CV_FLAGS:
        raise InputError(f"the OpenCV comparison covers {', '.join(_CV_FLAGS)}; got {lensmodel!r}")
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


def _board_grid(p_target) -> tuple[int, int, float]:
    """(H, W, spacing) of a planar grid target laid out as mrcal's calibration object.

    mrcal's board point (i, j) of an (H, W) grid sits at ``(j * spacing, i * spacing, 0)``
    in the board frame; binjax's chessboard points are stored row-major in that same order.
    """
    p = np.asarray(p_target, dtype=np.float64)
    W = int(np.sum(np.abs(p[:, 1] - p[0, 1]) < 1e-9))
    H = len(p) // max(W, 1)
    spacing = float(p[1, 0] - p[0, 0]) if W > 1 else 0.0
    i, j = np.divmod(np.arange(H * W), W)
    grid = np.stack([j * spacing, i * spacing, np.zeros(H * W)], axis=-1)
    if H * W != len(p) or spacing <= 0 or not np.allclose(p, grid, atol=1e-9):
        raise InputError(
            "mrcal's board observations need a regular planar grid target (a chessboard),"
            " points row-major with (i, j) at (j * spacing, i * spacing, 0)"
        )
    return H, W, spacing


def mrcal_stereo(q, seen, p_target, imagersize, lensmodel: str, seed_params) -> dict:
    """mrcal's own optimizer (``mrcal.optimize``) on the same corners: the same objective.

    Every camera's intrinsics (``LENSMODEL_OPENCV5`` for ``opencv5``, ...), the camera
    poses ``rt_cam_ref = rt_camk_cam0`` (camera 0 is mrcal's reference) and the board poses
    ``rt_ref_frame = rt_cam0_target`` are optimised from ``seed_params`` (a RigParams, e.g.
    ``seed_rig(...)`` or ``Calibration.params``, with one pose per view of ``q``). Outlier
    rejection and mrcal's regularisation are off and the board is flat
    (no ``calobject_warp``), so mrcal minimises exactly binjax's sum of squared pixel
    residuals; points not seen carry weight -1 (mrcal: ignore).

    Args:
        q: (n_cams, n_views, n_points, 2) pixels; seen: (n_cams, n_views, n_points) 0/1.
        p_target: (n_points, 3) a chessboard's points (row-major regular grid, m).
        imagersize: (width, height), one for all cameras, or one per camera.
        lensmodel: binjax's name (``opencv4/5/8/12``, ``pinhole``).
        seed_params: the starting point (not modified).

    Returns:
        dict with ``rms_px`` (OpenCV convention, sqrt(mean over points of dx^2 + dy^2),
        recomputed with ``mrcal.project`` at mrcal's optimum), ``rms_px_mrcal`` (mrcal's
        own ``rms_reproj_error__pixels``: RMS per coordinate, = ``rms_px / sqrt(2)``),
        ``intrinsics`` (n_cams, n), ``K``, ``D`` per camera, ``rt_cam_cam0``,
        ``rt_cam0_target``, ``T`` (camera 1's translation, m) and ``baseline_m``.
    """
    import mrcal

    q = np.asarray(q, dtype=np.float64)
    seen = np.asarray(seen, dtype=np.float64)
    n_cams, n_views, n_points = seen.shape
    H, W, spacing = _board_grid(p_target)
    sizes = np.asarray(imagersize, dtype=np.int32)
    sizes = np.broadcast_to(sizes, (n_cams, 2)) if sizes.ndim == 1 else sizes
    intrinsics = np.array(seed_params.intrinsics, dtype=np.float64)  # copies: mrcal writes
    rt_cam_ref = np.array(seed_params.rt_cam_cam0, dtype=np.float64).reshape(-1, 6)
    rt_ref_frame = np.array(seed_params.rt_cam0_target, dtype=np.float64)
    if rt_ref_frame.shape[0] != n_views or intrinsics.shape[0] != n_cams:
        raise InputError(
            f"seed_params has {intrinsics.shape[0]} cameras and {rt_ref_frame.shape[0]}"
            f" views; q has {n_cams} and {n_views} (pass Calibration.q / .seen with"
            " Calibration.params, whose unusable views were dropped)"
        )
    obs, idx = [], []
    for v in range(n_views):  # mrcal wants the observations sorted by frame
        for k in range(n_cams):
            if seen[k, v].sum() == 0:
                continue
            w = np.where(seen[k, v] > 0, 1.0, -1.0)
            obs.append(np.concatenate([q[k, v], w[:, None]], axis=1).reshape(H, W, 3))
            idx.append((v, k, k - 1))  # icam_extrinsics -1: camera 0, the reference
    observations = np.ascontiguousarray(obs, dtype=np.float64)
    indices = np.asarray(idx, dtype=np.int32)
    stats = mrcal.optimize(
        intrinsics=intrinsics,
        rt_cam_ref=rt_cam_ref,  # extrinsics_rt_fromref: rt_camk_cam0
        rt_ref_frame=rt_ref_frame,  # frames_rt_toref: rt_cam0_target
        observations_board=observations,
        indices_frame_camintrinsics_camextrinsics=indices,
        lensmodel=mrcal_lensmodel(lensmodel),
        imagersizes=np.ascontiguousarray(sizes),
        calibration_object_spacing=spacing,
        do_optimize_intrinsics_core=True,
        do_optimize_intrinsics_distortions=True,
        do_optimize_extrinsics=True,
        do_optimize_frames=True,
        do_optimize_calobject_warp=False,
        do_apply_outlier_rejection=False,
        do_apply_regularization=False,
        verbose=False,
    )
    board = np.asarray(p_target, dtype=np.float64)
    sq, count = 0.0, 0
    for o, (v, k, e) in zip(observations, indices, strict=True):
        rt = rt_ref_frame[v] if e < 0 else mrcal.compose_rt(rt_cam_ref[e], rt_ref_frame[v])
        pred = mrcal.project(
            mrcal.transform_point_rt(rt, board), mrcal_lensmodel(lensmodel), intrinsics[k]
        )
        use = o.reshape(-1, 3)[:, 2] > 0
        sq += float(np.sum((pred - o.reshape(-1, 3)[:, :2])[use] ** 2))
        count += int(use.sum())
    T = rt_cam_ref[0, 3:] if n_cams > 1 else np.zeros(3)
    return {
        "rms_px": float(np.sqrt(sq / max(count, 1))),
        "rms_px_mrcal": float(stats["rms_reproj_error__pixels"]),
        "rms_convention": "rms_px: OpenCV, sqrt(mean dx^2+dy^2); rms_px_mrcal: per coordinate",
        "intrinsics": intrinsics,
        "K": [
            np.array([[f[0], 0.0, f[2]], [0.0, f[1], f[3]], [0.0, 0.0, 1.0]]) for f in intrinsics
        ],
        "D": [f[4:] for f in intrinsics],
        "rt_cam_cam0": rt_cam_ref,
        "rt_cam0_target": rt_ref_frame,
        "T": T,
        "baseline_m": float(np.linalg.norm(T)),
        "n_outliers": int(stats["Noutliers_board"]),
    }


def comparison_table(
    cal: Calibration, cv: dict, mr: dict, truth: RigParams | None = None
) -> list[dict]:
    """Rows binjax vs ``cv2.stereoCalibrate`` vs ``mrcal.optimize`` (vs the truth if known).

    RMS in px (OpenCV convention: sqrt(mean over points of dx^2 + dy^2); each over the
    points it used: binjax's excludes its outliers, OpenCV's covers full-pair views only),
    fx fy cx cy per camera (px, with binjax's 1-sigma) and the baseline in mm.
    """
    sig = cal.intrinsics_sigma()
    nan = float("nan")
    rows = [
        {
            "parameter": "RMS px (OpenCV convention)",
            "binjax": cal.rms_px(),
            "binjax sigma": nan,
            "cv2.stereoCalibrate": float(cv["rms_px"]),
            "mrcal": float(mr["rms_px"]),
        }
    ]
    for k in range(len(cal.cameras)):
        ours = np.asarray(cal.cameras[k].intrinsics)
        theirs = _intrinsics_of(cv, k, len(ours))
        for i, nm in enumerate(["fx", "fy", "cx", "cy"]):
            rows.append(
                {
                    "parameter": f"cam{k} {nm}",
                    "binjax": float(ours[i]),
                    "binjax sigma": float(sig[k, i]),
                    "cv2.stereoCalibrate": float(theirs[i]),
                    "mrcal": float(mr["intrinsics"][k][i]),
                }
            )
            if truth is not None:
                rows[-1]["truth"] = float(truth.intrinsics[k, i])
    rows.append(
        {
            "parameter": "baseline mm",
            "binjax": 1000 * cal.report()["baseline_m"],
            "binjax sigma": nan,
            "cv2.stereoCalibrate": 1000 * float(np.linalg.norm(cv["T"])),
            "mrcal": 1000 * mr["baseline_m"],
        }
    )
    if truth is not None:
        rows[0]["truth"] = nan
        rows[-1]["truth"] = 1000 * float(np.linalg.norm(truth.rt_cam_cam0[0, 3:]))
    return rows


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


def projection_uncertainty(
    cal: Calibration, k: int = 0, *, nx: int = 32, ny: int = 24, range_m: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """1-sigma projection uncertainty (px) of camera ``k`` on an (ny, nx) grid of pixels.

    Each grid pixel is unprojected to a ray and the point at ``range_m`` on it is held fixed
    in camera k's frame; ``J = d project / d intrinsics`` (``jax.jacfwd``) carries the
    intrinsics block of ``cal.covariance`` to the pixel: ``S = J C J^T`` (2x2), and
    ``sigma = sqrt(largest eigenvalue of S)``, the standard deviation in the worst image
    direction (as mrcal's uncertainty maps). Only the intrinsics' uncertainty enters (a
    point fixed in the camera frame does not depend on the extrinsics), so with these lens
    models the map is the same at any range. Pixels where the model does not round-trip
    (``unproject`` residual > 0.01 px) are NaN.

    Returns:
        (u, v, sigma): pixel x (nx,), pixel y (ny,), sigma (ny, nx) px.
    """
    cam = cal.cameras[k]
    n = cam.intrinsics.shape[0]
    C = jnp.asarray(cal.covariance[k * n : (k + 1) * n, k * n : (k + 1) * n])
    w, h = cam.imagersize
    u, v = np.linspace(0.0, w - 1.0, nx), np.linspace(0.0, h - 1.0, ny)
    grid = jnp.asarray(np.stack(np.meshgrid(u, v), axis=-1).reshape(-1, 2))
    var, residual = _projection_variance(grid, cam.intrinsics, C, range_m, cal.lensmodel)
    sigma = np.sqrt(np.clip(np.asarray(var), 0.0, None))
    sigma = np.where(np.asarray(residual) < 0.01, sigma, np.nan)
    return u, v, sigma.reshape(ny, nx)


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _projection_variance(grid, intrinsics, C, range_m, lensmodel):
    """Largest eigenvalue of ``J C J^T`` at each pixel of ``grid``, and unproject's residual."""
    rays, residual = unproject(grid, intrinsics, lensmodel=lensmodel)

    def q_of(intr, p):
        return project(p, intr, lensmodel=lensmodel)

    J = jax.vmap(jax.jacfwd(q_of), in_axes=(None, 0))(intrinsics, range_m * rays)
    S = J @ C @ jnp.swapaxes(J, -1, -2)
    return jnp.linalg.eigvalsh(S)[:, -1], residual


def uncertainty_figure(cal: Calibration, k: int = 0, *, nx: int = 32, ny: int = 24):
    """Heat map of camera ``k``'s projection uncertainty over an (ny, nx) grid of pixels.

    See ``projection_uncertainty`` for what is mapped (1 sigma, worst direction, px).
    """
    u, v, sigma = projection_uncertainty(cal, k, nx=nx, ny=ny)
    fig, ax = plt.subplots(figsize=(7, 5))
    lo, hi = np.nanmin(sigma), np.nanmax(sigma)
    levels = np.geomspace(lo, max(hi, 1.001 * lo), 21)  # log steps: the corners grow fast
    norm = matplotlib.colors.LogNorm(levels[0], levels[-1])
    im = ax.contourf(u, v, sigma, levels=levels, norm=norm, cmap="viridis")
    lines = ax.contour(u, v, sigma, levels=levels[::4], colors="w", linewidths=0.5)
    ax.clabel(lines, fmt="%.2f", fontsize=7)
    used = cal.weight[k] > 0
    ax.scatter(cal.q[k][used][:, 0], cal.q[k][used][:, 1], s=2, c="r", label="corners used")
    w, h = cal.cameras[k].imagersize
    ax.set_xlim(0, w - 1)
    ax.set_ylim(h - 1, 0)
    ax.set_aspect("equal")
    ax.legend(loc="lower right", fontsize=7)
    bar = fig.colorbar(im, ax=ax, label="px (1 sigma, worst direction)", ticks=levels[::4])
    bar.ax.set_yticklabels([f"{t:.2f}" for t in levels[::4]])
    bar.ax.minorticks_off()
    ax.set_title(f"camera {k}: projection uncertainty (intrinsics), point at 1 m", fontsize=10)
    fig.tight_layout()
    return fig


def _board_points_cam0(cal: Calibration) -> np.ndarray:
    """(n_views, n_points, 3) every view's target points in camera-0 coordinates (m)."""
    from ..lie import transform_point_rt

    f = jax.vmap(jax.vmap(transform_point_rt, in_axes=(None, 0)), in_axes=(0, None))
    return np.asarray(f(jnp.asarray(cal.params.rt_cam0_target), jnp.asarray(cal.p_target)))


def log_board_poses_rerun(cal: Calibration, path) -> Path:
    """Write a rerun ``.rrd`` file: the cameras (Pinhole + Transform3D) and every board pose.

    Everything is in camera-0 coordinates (x right, y down, z forward: ``RDF``); camera k
    sits at ``T_cam0_camk = T_camk_cam0^-1``; each view's corners are ``Points3D`` under
    ``world/boards/<view>``. A private ``rr.RecordingStream`` is used (no global recording).
    Open with ``rerun <path>``.
    """
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("binjax", make_default=False, make_thread_default=False)
    rec.save(path)
    rec.log("world", rr.ViewCoordinates.RDF, static=True)
    for k, cam in enumerate(cal.cameras):
        T = np.linalg.inv(cal.T_cam_cam0(k))
        rec.log(
            f"world/cam{k}",
            rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
            rr.Pinhole(
                image_from_camera=cam.K,
                resolution=list(cam.imagersize),
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.05,
            ),
            static=True,
        )
    boards = _board_points_cam0(cal)
    cmap = plt.get_cmap("turbo")
    for v, name in enumerate(cal.view_names):
        colour = (np.array(cmap(v / max(len(boards) - 1, 1))[:3]) * 255).astype(np.uint8)
        rec.log(
            f"world/boards/{re.sub(r'[^A-Za-z0-9_-]', '_', name)}",
            rr.Points3D(boards[v], radii=0.002, colors=colour),
            static=True,
        )
    rec.flush()
    rec.disconnect()
    return path


def board_poses_figure(cal: Calibration):
    """Matplotlib 3-D view of the board poses and camera centres (camera-0 frame)."""
    boards = _board_points_cam0(cal)
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap("turbo")
    for v, name in enumerate(cal.view_names):
        b = boards[v]
        ax.scatter(b[:, 0], b[:, 2], -b[:, 1], s=2, color=cmap(v / max(len(boards) - 1, 1)))
        ax.text(*b[0, [0, 2]], -b[0, 1], name, fontsize=6)
    for k in range(len(cal.cameras)):
        c = np.linalg.inv(cal.T_cam_cam0(k))[:3, 3]
        ax.scatter([c[0]], [c[2]], [-c[1]], marker="^", s=60, color="k")
        ax.text(c[0], c[2], -c[1], f"cam{k}", fontsize=8)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m, forward)")
    ax.set_zlabel("-y (m, up)")
    ax.set_title("board poses in camera-0 coordinates")
    fig.tight_layout()
    return fig


def _shared_vector(params) -> np.ndarray:
    return np.r_[np.asarray(params.intrinsics).ravel(), np.asarray(params.rt_cam_cam0).ravel()]


def monte_carlo(key, cfg: Config) -> dict:
    """Repeat the synthetic calibration ``cfg.trials`` times; z = (estimate - truth) / sigma.

    The claims, per shared parameter (every intrinsic and the camera-1 pose): within 3
    reported sigmas of the truth in >= 95 % of trials, and std(z) within 1/1.5 .. 1.5 (the
    reported sigma matches the actual spread within a factor 1.5).
    """
    p_target = np.asarray(chessboard_points())
    z = []
    for trial_key in tqdm(jax.random.split(key, cfg.trials), desc="monte carlo", unit="trial"):
        truth, q_true, q = synthetic_capture(trial_key, n_views=cfg.n_views, noise_px=cfg.noise_px)
        seen = _inside(np.asarray(q_true))
        cal = calibrate(
            np.asarray(q), seen, p_target, lensmodel=cfg.lensmodel, imagersizes=[(640, 480)] * 2
        )
        e = _shared_vector(cal.params) - _shared_vector(truth)
        z.append(e / np.sqrt(np.diag(cal.covariance)))
    z = np.array(z)
    within = np.mean(np.abs(z) < 3, axis=0)
    spread = z.std(axis=0)
    return {
        "trials": cfg.trials,
        "n_parameters": z.shape[1],
        "fraction_within_3_sigma": within.tolist(),
        "fraction_within_3_sigma_min": float(within.min()),
        "std_z": spread.tolist(),
        "std_z_min": float(spread.min()),
        "std_z_max": float(spread.max()),
        "claims_hold": bool(within.min() >= 0.95 and np.all((spread > 1 / 1.5) & (spread < 1.5))),
    }


def _inside(q_true: np.ndarray, size=(640, 480)) -> np.ndarray:
    return (
        (q_true[..., 0] > 0)
        & (q_true[..., 0] < size[0] - 1)
        & (q_true[..., 1] > 0)
        & (q_true[..., 1] < size[1] - 1)
    ).astype(float)


def run(cfg: Config, *, key) -> ExperimentResult:
    """Run the calibration experiment (see the module docstring) with PRNG ``key``.

    Returns markdown (the comparison table binjax / cv2.stereoCalibrate / mrcal, and the
    Monte-Carlo claims on the synthetic rig), figures (residuals per view and across the
    image, projection uncertainty maps, board poses in 3-D), results (JSON-ready) and a
    rerun recording of the board poses (``files["board_poses.rrd"]``).
    """
    k_one, k_mc = jax.random.split(key)
    p_target = np.asarray(chessboard_points())
    results: dict = {"config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()}}
    md = ["## calibration\n"]
    truth = None
    if cfg.data is None:
        truth, q_true, q = synthetic_capture(k_one, n_views=cfg.n_views, noise_px=cfg.noise_px)
        q, seen = np.asarray(q), _inside(np.asarray(q_true))
        imagersizes = [(640, 480)] * 2
        names = [f"view{v:02d}" for v in range(cfg.n_views)]
        md.append(
            f"Synthetic rig (known truth): {cfg.n_views} views of a 9x6 chessboard, Gaussian"
            f" noise {cfg.noise_px} px per coordinate, model {cfg.lensmodel}.\n"
        )
    else:
        from ..calib import detect_views
        from ..targets import load_target

        target = load_target(cfg.target)
        patterns = [str(Path(cfg.data) / cfg.left), str(Path(cfg.data) / cfg.right)]
        q, seen, imagersizes, names, failed = detect_views(target, patterns)
        p_target = target.points
        results["failed_images"] = failed
        md.append(
            f"Real images from the data folder `{Path(cfg.data).name}/` ({cfg.target}),"
            f" model {cfg.lensmodel}.\n"
        )
    cal = calibrate(
        q,
        seen,
        p_target,
        lensmodel=cfg.lensmodel,
        imagersizes=imagersizes,
        view_names=names,
        outlier_sigma=cfg.outlier_sigma,
    )
    # the references minimise the same objective on the same corners, without outlier rules
    cv = opencv_stereo(q, seen, p_target, imagersizes[0], cfg.lensmodel)
    seed = seed_rig(q, seen, p_target, imagersizes, lensmodel=cfg.lensmodel)
    mr = mrcal_stereo(q, seen, p_target, imagersizes[0], cfg.lensmodel, seed)
    results["binjax"] = cal.report()
    results["opencv"] = {"rms_px": cv["rms_px"], "baseline_m": float(np.linalg.norm(cv["T"]))}
    results["mrcal"] = {"rms_px": mr["rms_px"], "baseline_m": mr["baseline_m"]}
    md.append(
        f"RMS (OpenCV convention): binjax {cal.rms_px():.4f} px over the"
        f" {int(cal.weight.sum())} points it kept ({cal.n_outliers} outliers dropped by"
        f" {cfg.outlier_sigma:g} sigma), cv2.stereoCalibrate {cv['rms_px']:.4f} px and"
        f" mrcal {mr['rms_px']:.4f} px over all {int(seen.sum())}.\n"
    )
    md.append(table_md(comparison_table(cal, cv, mr, truth)) + "\n")
    if cfg.data is None and cfg.trials > 0:
        mc = monte_carlo(k_mc, cfg)
        results["monte_carlo"] = mc
        md.append(
            f"Monte Carlo, {mc['trials']} trials, {mc['n_parameters']} shared parameters:"
            f" each within 3 reported sigmas of the truth in at least"
            f" {100 * mc['fraction_within_3_sigma_min']:.0f} % of trials (claim: >= 95 %);"
            f" std of (estimate - truth) / sigma between {mc['std_z_min']:.2f} and"
            f" {mc['std_z_max']:.2f} (claim: within 1/1.5 .. 1.5);"
            f" claims hold: {mc['claims_hold']}.\n"
        )
    nx, ny = cfg.uncertainty_grid
    figures = {"per_view": per_view_figure(cal), "residuals": residual_figure(cal)}
    for k in range(len(cal.cameras)):
        figures[f"uncertainty_cam{k}"] = uncertainty_figure(cal, k, nx=nx, ny=ny)
    figures["board_poses"] = board_poses_figure(cal)
    files = {"board_poses.rrd": lambda path: log_board_poses_rerun(cal, path)}
    metrics = {
        "rms_px": metric(cal.rms_px(), "px (OpenCV convention)"),
        "opencv_rms_px": metric(cv["rms_px"], "px (OpenCV convention)"),
        "mrcal_rms_px": metric(mr["rms_px"], "px (OpenCV convention)"),
        "n_outliers": metric(cal.n_outliers, "points"),
    }
    if "baseline_m" in results["binjax"]:
        metrics["baseline_mm"] = metric(1e3 * results["binjax"]["baseline_m"], "mm")
    if "monte_carlo" in results:
        mc = results["monte_carlo"]
        metrics["mc_fraction_within_3_sigma_min"] = metric(mc["fraction_within_3_sigma_min"], "1")
    return ExperimentResult(
        name=NAME, markdown="\n".join(md), figures=figures, results=results, files=files,
        metrics=metrics,
    )  # fmt: skip
