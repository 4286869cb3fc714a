"""Paper 003 (Faibish et al., "Eye-hand system for automated paper recycling"), reproduced on
binjax's rendered conveyor: the circle-cube calibration, sub-frames, the centroid stereo,
shape + texture features, four classifiers and a non-linear one, the cost that sends an
uncertain object to the ultrasonic probe, the fusion, and the sorting line's rate and purity.

World (``binjax.synth``): ``rig("faibish")`` (two fixed colour cameras, 640 x 480, 4.8 mm
lenses on an assumed 10 um pitch, 1.10 m over the belt, 300 mm apart), light ``conveyor``
(one high, even light; the paper's "two uniform lights"), ``sort_objects`` / ``sort_frames``
(classes A office paper incl. piles of 1-50 sheets and books, B newsprint, C magazine,
D cardboard, E non-paper: film, metal, cloth, wood; ``per_frame`` objects a frame), rendered
``supersample`` x ``supersample`` rays a pixel so print averages instead of aliasing. The
empty belt's reference is the median of ``n_reference`` empty frames.

Pipeline (the paper's steps, ``binjax.recycle`` / ``binjax.texture`` / ``binjax.classify``):
1. ``object_masks`` of each image against its reference (4 x 4 sub-frames; occupied ones
   only; components merged across sub-frame bounds; Otsu with the colour rule for dark
   objects).
2. Left / right objects paired by the calibrated epipolar geometry (the paper: "without
   matching" of features; the blobs still have to be paired when a frame holds several: the
   right blob nearest the left centroid's epipolar line, areas within a factor 2).
3. Position: ``centroid_stereo`` of the two centroids. Paper row: centroids of the distorted
   pixels with the pinhole P (the paper's model is a pinhole). binjax row: ``ray_centroid``
   (the mean of the undistorted rays) mapped to the pinhole image.
4. Orientation: ``hough_orientation`` of the left mask; the image direction taken to the belt
   plane through the calibrated camera (yaw in the base frame, modulo 180 deg; objects whose
   sides differ by < 15 % are not scored: their long side is not defined).
5. Features: ``binjax.texture.object_features`` of the left image's gray (mean of RGB): 4
   shape + 7 Table 1 texture features (16 gray levels). Standardised by the learning set's
   mean and std for the distance-based classifiers (nearest neighbour, condensed NN,
   perceptron, MLP); LDA is scale-free.
6. Classifiers fitted on the learning set (``n_learn`` objects, the paper's 50), scored on
   ``n_test`` held-out objects (other keys): 5-class accuracy, "paper missed" (a paper grade
   A-D called E) and "non-paper as paper" (E called A-D), as the paper counts them.
7. Decision: ``decide`` (Fisher distances ratio, threshold 1.2): an uncertain object goes
   to the probe (``probe_reads``: 10 reads at 2 Hz at the estimated pick point; both pads
   must be on the object), filtered by ``msr_filter``; ``fuse`` with the paper window fitted
   on the learning set's probe readings (the widest window holding no learning-set
   non-paper reading, around the paper readings: the paper's "ultrasonic threshold" is a
   tuned parameter). Fused: PAPER / NON_PAPER / REJECT per object.
8. The line: the arm picks every object fused PAPER (``choose_cells`` on the estimated
   footprint: an object too small for one cell is not picked), ``arm_cycle_s`` a pick and
   ``probe_s`` more for a probed object; picks per minute = picks / arm time (the arm the
   bottleneck) and purity = paper among the picked, beside ZenRobotics' Heavy Picker
   (2,000-2,300 picks/h, up to 98 % purity) and AMP Cortex (60-80 picks/min).

Calibration (``calibrate``): ``n_cube_views`` views of the 50 cm circle cube held by a 6-axis
arm (a 4-axis SCARA cannot tilt the cube to show three faces); per camera Tsai's two-step
method on one view (the paper's path; f error reported), the stereo rig by ``binjax.calib.
calibrate`` (Tsai seeds, one LM over both cameras), and the camera-to-robot transform by
``calibrate_handeye`` (eye-to-hand) from the same views' robot poses. Ablation, the paper's
chain: a hand-measured camera-to-robot transform (``measured_error``: 5 mm and 0.5 deg off)
and no belt prediction during the latency.
"""

import dataclasses
import functools
import time

import cv2
import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from tqdm import tqdm

from ..calib import calibrate, calibrate_handeye, calibrate_tsai
from ..camera import CameraModel, ray_centroid, unproject
from ..classify import (
    ALPHA,
    PAPER,
    REJECT,
    choose_cells,
    decide,
    fit_condensed_nn,
    fit_knn,
    fit_lda,
    fit_mlp_classifier,
    fit_perceptron,
    fuse,
    msr_filter,
    predict_knn,
    predict_lda,
    predict_mlp,
    predict_perceptron,
    transform_lda,
)
from ..detect import detect
from ..errors import InputError
from ..lie import T_from_rt, rt_from_T
from ..recycle import (
    centroid_stereo,
    hough_orientation,
    object_masks,
    projection_matrix,
    reference_frames,
)
from ..synth import (
    PAPER_LABELS,
    SORT_CLASSES,
    belt_003,
    make_scene,
    pads_on_object,
    probe_reads,
    render_stereo,
    render_supersampled,
    rig,
    sort_frames,
    sort_objects,
    synth_calib_capture,
)
from ..targets import load_target
from ..texture import FEATURE_NAMES, object_features
from ._report import ExperimentResult, metric, table_md

NAME = "faibish"
CUBE = "circle_cube_500mm"
CLASSIFIERS = ("fisher", "nn", "cnn", "perceptron", "mlp")
CLASSIFIER_TEXT = {
    "fisher": "Fisher LDA (paper: best)",
    "nn": "nearest neighbour",
    "cnn": "condensed NN (Hart)",
    "perceptron": "perceptron",
    "mlp": "MLP (Fig. 8's non-linear boundary)",
}
PAPER_RATES = {
    "paper_missed_rate": 0.08,
    "nonpaper_as_paper_rate": 0.02,
    "paper_correct_rate_fused": 0.90,
}
PAPER_POSITION_MM = (12.0, 20.0, 2.0)
PAPER_ORIENTATION_DEG = 2.0
PAPER_SUBFRAME_MS = 80.0


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings (m, s, rad unless the name says otherwise).

    Fields:
        n_learn, n_test: learning and held-out objects; per_frame: objects a frame.
        n_reference: empty-belt frames for the reference; supersample: rays a pixel side.
        n_cube_views: calibration views of the circle cube; cube_supersample their rays a
            pixel side.
        levels: GLCM gray levels.
        belt_speed_m_s, latency_s: belt speed and capture-to-pick latency (vision + reach).
        timing_jitter_s: std of the pick time's error about the planned one.
        cost_threshold: the decision's threshold (the paper's 1.2).
        measured_error: (mm, deg) of the hand-measured camera-to-robot transform (ablation).
        probe_noise_ns, probe_outlier_p, probe_outlier_ns: the probe (``probe_reads``).
        arm_cycle_s, probe_s: arm time per pick and per probing.
        mlp_hidden: hidden units of the MLP head.
    """

    n_learn: int = 50
    n_test: int = 500
    per_frame: int = 4
    n_reference: int = 3
    supersample: int = 2
    n_cube_views: int = 6
    cube_supersample: int = 3
    levels: int = 16
    belt_speed_m_s: float = 0.10
    latency_s: float = 0.6
    timing_jitter_s: float = 0.01
    cost_threshold: float = 1.2
    measured_error: tuple[float, float] = (5.0, 0.5)
    probe_noise_ns: float = 1.0
    probe_outlier_p: float = 0.15
    probe_outlier_ns: tuple[float, float] = (50.0, 200.0)
    arm_cycle_s: float = 1.2
    probe_s: float = 5.5
    mlp_hidden: int = 8


QUICK = Config(n_test=60, supersample=1, n_cube_views=4, cube_supersample=1)
SMOKE = Config(n_learn=20, n_test=12, supersample=1, n_cube_views=3, cube_supersample=1)
"""The notebook's short run under the test suite (a smoke test: no claim is read from it)."""


def check_config(cfg: Config) -> None:
    """InputError naming the field when a setting cannot work."""
    if cfg.n_learn < 10 or cfg.n_test < 1:
        raise InputError(
            f"faibish: n_learn must be >= 10 and n_test >= 1, got {cfg.n_learn}, {cfg.n_test}"
        )
    if cfg.n_cube_views < 3:
        raise InputError(f"faibish: n_cube_views must be >= 3 (hand-eye), got {cfg.n_cube_views}")
    if cfg.supersample < 1 or cfg.per_frame < 1 or cfg.n_reference < 1:
        raise InputError("faibish: supersample, per_frame and n_reference must be >= 1")


# --------------------------------------------------------------------------- calibration


def _in_base(cam0: CameraModel, cam1: CameraModel, T_base_cam0: np.ndarray):
    """The two cameras with ``rt_cam_ref`` = rt_camk_base."""
    T0 = np.linalg.inv(T_base_cam0)
    T1 = np.asarray(T_from_rt(jnp.asarray(cam1.rt_cam_ref))) @ T0
    return tuple(
        CameraModel(c.lensmodel, np.asarray(c.intrinsics), c.imagersize, np.asarray(rt_from_T(T)))
        for c, T in ((cam0, T0), (cam1, T1))
    )


def _perturb(T: np.ndarray, mm: float, deg: float, rng) -> np.ndarray:
    u = rng.normal(size=3)
    w = rng.normal(size=3)
    out = T.copy()
    out[:3, :3] = cv2.Rodrigues(np.radians(deg) * w / np.linalg.norm(w))[0] @ T[:3, :3]
    out[:3, 3] += 1e-3 * mm * u / np.linalg.norm(u)
    return out


def calibrate_cube(cfg: Config, key, *, progress: bool = True) -> dict:
    """Cube views -> Tsai per camera (paper), the binjax rig and hand-eye, the true rig and
    the hand-measured ablation; every camera pair with ``rt_cam_ref`` in the base frame."""
    true_rig = rig("faibish")
    k_cap, k_meas = jax.random.split(key)
    cap = synth_calib_capture(
        k_cap,
        CUBE,
        rig=true_rig,
        robot="arm6",
        n=cfg.n_cube_views,
        supersample=cfg.cube_supersample,
        progress=progress,
    )
    t = load_target(CUBE)
    n_v, n_c = cap.images.shape[:2]
    q = np.zeros((n_c, n_v, len(t.points), 2))
    seen = np.zeros((n_c, n_v, len(t.points)))
    for v in range(n_v):
        for c in range(n_c):
            d = detect(cap.images[v, c], t, name=f"view{v}-cam{c}")
            if d.ok:
                q[c, v, d.ids], seen[c, v, d.ids] = d.q, 1.0
    size = true_rig.cameras[0].imagersize
    cal = calibrate(q, seen, t.points, lensmodel="opencv5", imagersizes=[size] * n_c)
    he = calibrate_handeye(
        q[0],
        seen[0],
        t.points,
        cap.T_base_flange_reported,
        mode="eye-to-hand",
        intrinsics=np.asarray(cal.cameras[0].intrinsics),
        lensmodel="opencv5",
        imagersize=size,
    )
    T_true = np.asarray(cap.trajectory.T_base_cam0)
    T_true = T_true[0] if T_true.ndim == 3 else T_true
    T_meas = _perturb(
        T_true,
        *cfg.measured_error,
        np.random.default_rng([int(x) for x in np.asarray(jax.random.key_data(k_meas)).ravel()]),
    )
    # the paper's path: Tsai's two steps, one view per camera
    tsai_f_err = []
    for c in range(n_c):
        v = int(np.argmax(seen[c].sum(1)))
        m = seen[c, v] > 0
        cam, _ = calibrate_tsai(q[c, v, m], t.points[m], size, refine=False)
        f_true = np.asarray(true_rig.cameras[c].intrinsics[:2])
        tsai_f_err.append(float(np.max(np.abs(np.asarray(cam.intrinsics[:2]) / f_true - 1))))
    # cv2's reference RMS per camera (intrinsic guess from binjax's solve)
    rms_cv2, rms_bj = [], []
    for c in range(n_c):
        vs = [v for v in range(n_v) if seen[c, v].sum() >= 6]
        obj = [t.points[seen[c, v] > 0].astype(np.float32) for v in vs]
        img = [q[c, v, seen[c, v] > 0].astype(np.float32) for v in vs]
        K0 = np.asarray(cal.cameras[c].intrinsics)
        K = np.array([[K0[0], 0, K0[2]], [0, K0[1], K0[3]], [0, 0, 1.0]])
        r, *_ = cv2.calibrateCamera(
            obj, img, size, K, K0[4:9].copy(), flags=cv2.CALIB_USE_INTRINSIC_GUESS
        )
        rms_cv2.append(float(r))
        mono = calibrate(
            q[c : c + 1, vs],
            seen[c : c + 1, vs],
            t.points,
            lensmodel="opencv5",
            imagersizes=[size],
            outlier_sigma=np.inf,
        )
        e = mono.errors[0][mono.seen[0] > 0]
        rms_bj.append(float(np.sqrt(np.mean(np.sum(e**2, -1)))))
    truth = _in_base(true_rig.cameras[0], true_rig.cameras[1], T_true)
    chains = {
        "truth": truth,
        "binjax": _in_base(cal.cameras[0], cal.cameras[1], np.asarray(he.T_hand_eye)),
        "measured": _in_base(cal.cameras[0], cal.cameras[1], T_meas),
    }
    T_bj = np.asarray(he.T_hand_eye)
    dR = T_bj[:3, :3] @ T_true[:3, :3].T
    f_err = [
        float(
            np.max(
                np.abs(
                    np.asarray(cal.cameras[c].intrinsics[:2])
                    / np.asarray(true_rig.cameras[c].intrinsics[:2])
                    - 1
                )
            )
        )
        for c in range(n_c)
    ]
    return {
        "chains": chains,
        "report": {
            "views": n_v,
            "points_seen": seen.sum(axis=(1, 2)).tolist(),
            "tsai_f_rel_error": tsai_f_err,
            "lm_f_rel_error": f_err,
            "rms_px_binjax": rms_bj,
            "rms_px_cv2": rms_cv2,
            "handeye_t_error_mm": float(1e3 * np.linalg.norm(T_bj[:3, 3] - T_true[:3, 3])),
            "handeye_R_error_deg": float(np.degrees(np.linalg.norm(cv2.Rodrigues(dR)[0]))),
            "measured_t_error_mm": float(1e3 * np.linalg.norm(T_meas[:3, 3] - T_true[:3, 3])),
            "baseline_m": float(np.linalg.norm(np.asarray(cal.cameras[1].rt_cam_ref[3:]))),
        },
    }


# --------------------------------------------------------------------------- the belt


def _empty_scene():
    return make_scene(np.eye(4)[None], [[0.01, 0.01, 0.01]], bin=belt_003(), valid=[False])


def _render(key, scene, r, cfg):
    if cfg.supersample > 1:
        f = render_supersampled(
            key, scene, r, light="conveyor", supersample=cfg.supersample, depth=False
        )
    else:
        f = render_stereo(key, scene, r, light="conveyor", depth=False)
    return np.asarray(f.images), np.asarray(f.mask)


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _pinhole_jit(q, intrinsics, *, lensmodel):
    v, _ = unproject(q, intrinsics, lensmodel=lensmodel)
    xy = v[..., :2] / v[..., 2:3]
    return jnp.stack(
        [intrinsics[0] * xy[..., 0] + intrinsics[2], intrinsics[1] * xy[..., 1] + intrinsics[3]], -1
    )


def _pinhole_pixel(cam: CameraModel, q) -> np.ndarray:
    """Distorted pixel(s) (..., 2) -> the pinhole image of the same ray(s)."""
    q = np.asarray(q, np.float64)
    return np.asarray(_pinhole_jit(jnp.asarray(q), cam.intrinsics, lensmodel=cam.lensmodel))


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _ray_centroid_jit(q, w, intrinsics, *, lensmodel):
    c = ray_centroid(q, w, intrinsics, lensmodel=lensmodel)
    return _pinhole_jit(c, intrinsics, lensmodel=lensmodel)


def _mask_ray_centroid(cam: CameraModel, mask) -> np.ndarray:
    """The pinhole pixel of the mean ray of a mask's pixels (rows padded to a power of 2 with
    zero weights, so masks of similar size share one compiled program)."""
    yx = np.argwhere(mask)
    n = max(256, 1 << int(np.ceil(np.log2(max(len(yx), 1)))))
    q, w = np.zeros((n, 2)), np.zeros(n)
    q[: len(yx)], w[: len(yx)] = yx[:, ::-1], 1.0
    return np.asarray(
        _ray_centroid_jit(jnp.asarray(q), jnp.asarray(w), cam.intrinsics, lensmodel=cam.lensmodel)
    )


def fundamental_matrix(cams) -> np.ndarray:
    """F of two pinhole cameras (``rt_cam_ref`` in one frame): ``x_r^T F x_l = 0``."""
    P0, P1 = (np.asarray(projection_matrix(c)) for c in cams)
    C0 = np.linalg.svd(P0)[2][-1]
    e1 = P1 @ C0
    ex = np.array([[0, -e1[2], e1[1]], [e1[2], 0, -e1[0]], [-e1[1], e1[0], 0]])
    return ex @ P1 @ np.linalg.pinv(P0)


def pair_objects(om_l, om_r, cams, F) -> list[tuple[int, int]]:
    """Left / right blobs paired by the epipolar line of the (pinhole) left centroid: each
    left blob takes the nearest unused right blob within 15 px of its line and an area within
    a factor of 2 (blob numbers from 1). ``F``: ``fundamental_matrix(cams)``."""
    cl = _pinhole_pixel(cams[0], np.asarray(om_l.centroids)) if om_l.n else np.zeros((0, 2))
    cr = _pinhole_pixel(cams[1], np.asarray(om_r.centroids)) if om_r.n else np.zeros((0, 2))
    pairs, used = [], set()
    for i in range(om_l.n):
        line = F @ np.array([*cl[i], 1.0])
        d = np.abs(cr @ line[:2] + line[2]) / np.hypot(*line[:2])
        ratio = np.asarray(om_r.areas, np.float64) / float(om_l.areas[i])
        ok = (d < 15.0) & (ratio > 0.5) & (ratio < 2.0)
        for j in np.argsort(d):
            if ok[j] and j not in used:
                pairs.append((i + 1, int(j) + 1))
                used.add(int(j))
                break
    return pairs


_stereo = jax.jit(centroid_stereo)


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _normalised_jit(q, intrinsics, *, lensmodel):
    v, _ = unproject(q, intrinsics, lensmodel=lensmodel)
    return v / v[..., 2:3]


def _T_cam_base(cam: CameraModel) -> np.ndarray:
    """4 x 4 ``T_cam_ref`` of a camera from its ``rt_cam_ref`` (host numpy)."""
    rt = np.asarray(cam.rt_cam_ref, np.float64)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = cv2.Rodrigues(rt[:3])[0], rt[3:]
    return T


def _outline_rays(cam: CameraModel, mask):
    """(centre (3,), directions (n, 3)) in the base frame of the rays through the mask's
    outer outline (``cv2.findContours``, every boundary pixel centre, the largest outline),
    the directions with camera z = 1. Rows padded to a power of 2 for the unprojection."""
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    xy = max(cs, key=cv2.contourArea)[:, 0, :].astype(np.float64)
    n = max(64, 1 << int(np.ceil(np.log2(len(xy)))))
    q = np.zeros((n, 2))
    q[: len(xy)] = xy
    m = np.asarray(_normalised_jit(jnp.asarray(q), cam.intrinsics, lensmodel=cam.lensmodel))
    T = _T_cam_base(cam)
    R = T[:3, :3].T
    return -R @ T[:3, 3], m[: len(xy)] @ R.T


def _polygon_centroid(x, y) -> np.ndarray:
    """Area centroid of a closed polygon (shoelace)."""
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    c = x * y1 - x1 * y
    A = 0.5 * np.sum(c)
    if abs(A) < 1e-18:
        return np.array([np.mean(x), np.mean(y)])
    return np.array([np.sum((x + x1) * c), np.sum((y + y1) * c)]) / (6.0 * A)


def plane_centroid_stereo(cams, masks, z0: float, *, iterations: int = 4) -> np.ndarray:
    """binjax's position of a flat object's top face: the height Z (base frame) at which both
    cameras' outlines, back-projected onto the horizontal plane z = Z, enclose regions with
    the same centroid.

    Each outline vertex's ray meets the plane at ``C + s u`` (``u`` the ray with camera z = 1,
    distortion inverted by ``unproject``; ``s = (Z - C_z) / u_z``); the enclosed polygon's
    area centroid on the plane is the top face's centroid whatever the camera's tilt and
    distortion (an image centroid is biased by perspective: 0.3-0.6 px in the toed-in camera,
    3-10 mm in Z at this rig's 130 px disparity). Z by secant steps on the two centroids' gap
    along the baseline, from ``z0`` (e.g. the centroid stereo's). The objects' top faces are
    assumed horizontal (flat on a level belt).

    Returns:
        (3,) float64 base-frame point (m): the mean of the two plane centroids at Z.
    """
    rays = [_outline_rays(c, m) for c, m in zip(cams, masks, strict=True)]
    base = rays[1][0] - rays[0][0]
    base = base / np.linalg.norm(base)

    def centroids(Z):
        out = []
        for C, u in rays:
            p = C + ((Z - C[2]) / u[:, 2])[:, None] * u
            out.append(np.array([*_polygon_centroid(p[:, 0], p[:, 1]), Z]))
        return out

    def gap(Z):
        a, b = centroids(Z)
        return float((a - b)[:2] @ base[:2])

    z_a, z_b = z0, z0 + 0.01
    g_a, g_b = gap(z_a), gap(z_b)
    for _ in range(iterations):
        if g_b == g_a:
            break
        z_a, z_b = z_b, z_b - g_b * (z_b - z_a) / (g_b - g_a)
        g_a, g_b = g_b, gap(z_b)
    a, b = centroids(z_b)
    return 0.5 * (a + b)


def _yaw_on_belt(cam: CameraModel, c_px, theta, z_base) -> float:
    """Image direction ``theta`` at pixel ``c_px`` -> yaw (rad) of that line on the plane
    z = ``z_base`` (base frame) through the camera."""
    d = np.array([np.cos(theta), np.sin(theta)])
    q = _pinhole_pixel(cam, np.stack([c_px - 10.0 * d, c_px + 10.0 * d]))
    K = np.asarray(cam.intrinsics)
    v = np.stack([(q[:, 0] - K[2]) / K[0], (q[:, 1] - K[3]) / K[1], np.ones(2)], -1)
    T_cam_base = _T_cam_base(cam)
    R, t = T_cam_base[:3, :3].T, -T_cam_base[:3, :3].T @ T_cam_base[:3, 3]
    rays = v @ R.T
    s = (z_base - t[2]) / rays[:, 2]
    p = t + s[:, None] * rays
    return float(np.arctan2(*(p[1] - p[0])[[1, 0]]))


def _angle_diff(a, b) -> float:
    """|a - b| modulo pi (rad), in [0, pi / 2]."""
    d = (a - b) % np.pi
    return float(min(d, np.pi - d))


def observe(cfg: Config, key, objects, chains, *, desc: str, progress: bool = True) -> dict:
    """Render the objects' frames, segment, pair, locate, orient and describe every object.

    Returns per object (NaN / -1 where it was not found): features (n, 11), positions per
    method (n, 3) base m, yaw error (rad), the estimated footprint (mm), the truth, and the
    timing of the per-frame stages (s)."""
    r = rig("faibish")
    k_ref, k_lay, k_img = jax.random.split(key, 3)
    refs = [_render(k, _empty_scene(), r, cfg)[0] for k in jax.random.split(k_ref, cfg.n_reference)]
    ref = [reference_frames([x[c] for x in refs]) for c in range(2)]
    frames = sort_frames(k_lay, objects, per_frame=cfg.per_frame)
    belt_T = np.asarray(belt_003().T)
    n = len(objects)
    feats = np.full((n, len(FEATURE_NAMES)), np.nan)
    methods = ("paper", "binjax", "measured", "truth")
    P = {m: [projection_matrix(c) for c in cams] for m, cams in chains.items()}
    cams = chains["binjax"]
    F = fundamental_matrix(cams)
    pos = {m: np.full((n, 3), np.nan) for m in methods}
    yaw_err = {m: np.full(n, np.nan) for m in ("binjax", "measured")}
    footprint = np.full((n, 2), np.nan)
    true_p, true_yaw = np.zeros((n, 3)), np.zeros(n)
    found = np.zeros(n, bool)
    split_or_merged = 0
    times = {"segment": [], "pair": [], "position": [], "orient": [], "features": []}
    n_sub = []
    keys = jax.random.split(k_img, len(frames))
    it = tqdm(frames, desc=desc, disable=not progress)
    for fi, fr in enumerate(it):
        images, masks = _render(keys[fi], fr.scene, r, cfg)
        T_base = belt_T @ fr.T_belt_obj
        for j, i in enumerate(fr.index):
            true_p[i] = T_base[j, :3, 3] + T_base[j, :3, 2] * objects.size_m[i, 2] / 2
            true_yaw[i] = np.arctan2(T_base[j, 1, 0], T_base[j, 0, 0])
        t0 = time.perf_counter()
        om = [object_masks(images[c], ref[c]) for c in range(2)]
        t1 = time.perf_counter()
        pairs = pair_objects(om[0], om[1], cams, F)
        t2 = time.perf_counter()
        n_sub.append(int(np.sum(om[0].occupied)))
        if fi == 0:
            first = {"image": images[0], "objects": om[0], "reference": ref[0]}
        gray = np.mean(images[0], axis=2).round().astype(np.uint8)
        tp = to = tf = 0.0
        for a, b in pairs:
            ml = om[0].labels == a
            # truth: the slot covering most of the blob (scoring only)
            ids, cnt = np.unique(masks[0][ml], return_counts=True)
            k = int(ids[np.argmax(cnt)]) - 1
            if k < 0 or k >= len(fr.index):
                continue
            i = int(fr.index[k])
            if found[i]:
                split_or_merged += 1
                continue
            found[i] = True
            s0 = time.perf_counter()
            cl, cr = np.asarray(om[0].centroids[a - 1]), np.asarray(om[1].centroids[b - 1])
            pos["paper"][i] = np.asarray(_stereo(*P["binjax"], cl, cr))
            pos["measured"][i] = np.asarray(_stereo(*P["measured"], cl, cr))
            rc = [_mask_ray_centroid(cams[c], om[c].labels == lab) for c, lab in ((0, a), (1, b))]
            p_rc = np.asarray(_stereo(*P["binjax"], rc[0], rc[1]))
            pair_masks = (om[0].labels == a, om[1].labels == b)
            pos["binjax"][i] = plane_centroid_stereo(cams, pair_masks, float(p_rc[2]))
            s1 = time.perf_counter()
            theta = float(hough_orientation(ml))
            for m in ("binjax", "measured"):
                yaw = _yaw_on_belt(chains[m][0], cl, theta, pos["binjax"][i][2])
                yaw_err[m][i] = _angle_diff(yaw, true_yaw[i])
            rect = cv2.minAreaRect(np.argwhere(ml)[:, ::-1].astype(np.float32))
            footprint[i] = np.sort(rect[1])[::-1] * 1e3 * _px_size_m(cams[0], pos["binjax"][i])
            s2 = time.perf_counter()
            feats[i] = np.asarray(object_features(gray, ml, levels=cfg.levels))
            s3 = time.perf_counter()
            tp, to, tf = tp + s1 - s0, to + s2 - s1, tf + s3 - s2
            # the true chain (a diagnosis row, not timed)
            pos["truth"][i] = plane_centroid_stereo(chains["truth"], pair_masks, float(p_rc[2]))
        for name, v in (
            ("segment", t1 - t0),
            ("pair", t2 - t1),
            ("position", tp),
            ("orient", to),
            ("features", tf),
        ):
            times[name].append(v)
    return {
        "features": feats,
        "positions": pos,
        "yaw_error": yaw_err,
        "footprint_mm": footprint,
        "true_p": true_p,
        "true_yaw": true_yaw,
        "found": found,
        "duplicates": split_or_merged,
        "times": {k: np.asarray(v) for k, v in times.items()},
        "occupied_subframes": np.asarray(n_sub),
        "n_frames": len(frames),
        "first": first,
    }


def _px_size_m(cam: CameraModel, p_base) -> float:
    """Size (m) of one pixel at the point ``p_base`` for the camera (pinhole, mean f)."""
    T = _T_cam_base(cam)
    z = (T[:3, :3] @ p_base + T[:3, 3])[2]
    return float(z / np.mean(np.asarray(cam.intrinsics[:2])))


# --------------------------------------------------------------------------- classify


def _class_list() -> str:
    return ", ".join(f"{chr(65 + i)} {c}" for i, c in enumerate(SORT_CLASSES))


def _standardiser(X):
    mu, sd = X.mean(axis=0), X.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    return lambda Z: (Z - mu) / sd


def fit_classifiers(cfg: Config, key, X, y) -> dict:
    """Every classifier fitted on the learning set (name -> predict(X) -> labels)."""
    z = _standardiser(X)
    lda = fit_lda(X, y, shrinkage=None)
    nn = fit_knn(z(X), y, k=1)
    cnn = fit_condensed_nn(z(X), y)
    per = fit_perceptron(z(X), y)
    mlp = fit_mlp_classifier(key, z(X), y, n_hidden=cfg.mlp_hidden)
    return {
        "models": {"fisher": lda, "nn": nn, "cnn": cnn, "perceptron": per, "mlp": mlp},
        "predict": {
            "fisher": lambda Z: np.asarray(predict_lda(lda, Z)),
            "nn": lambda Z: np.asarray(predict_knn(nn, z(Z))),
            "cnn": lambda Z: np.asarray(predict_knn(cnn, z(Z))),
            "perceptron": lambda Z: np.asarray(predict_perceptron(per, z(Z))),
            "mlp": lambda Z: np.asarray(predict_mlp(mlp, z(Z))),
        },
        "cnn_kept": int(np.asarray(cnn.X).shape[0]),
    }


def rates(pred, y) -> dict:
    """The paper's two error rates and the 5-class accuracy (an UNKNOWN label is a miss)."""
    paper = np.isin(y, PAPER_LABELS)
    called_paper = np.isin(pred, PAPER_LABELS)
    return {
        "paper_missed_rate": float(np.mean(~called_paper[paper])) if paper.any() else np.nan,
        "nonpaper_as_paper_rate": float(np.mean(called_paper[~paper]))
        if (~paper).any()
        else np.nan,
        "accuracy": float(np.mean(pred == y)),
        "n_paper": int(paper.sum()),
        "n_nonpaper": int((~paper).sum()),
    }


def probe_objects(cfg: Config, key, objects, obs, idx) -> dict:
    """Probe the objects ``idx`` at their estimated pick points: reads, MSR and plain means."""
    n = len(objects)
    out = {k: np.full(n, np.nan) for k in ("msr", "mean", "true")}
    out["on"] = np.zeros(n, bool)
    keys = jax.random.split(key, max(n, 1))
    for i in idx:
        c, s = np.cos(obs["true_yaw"][i]), np.sin(obs["true_yaw"][i])
        d = obs["positions"]["binjax"][i, :2] - obs["true_p"][i, :2]
        p_obj = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        on = pads_on_object(p_obj, obs["yaw_error"]["binjax"][i], objects.size_m[i])
        t, v = objects.size_m[i, 2], objects.speed_m_s[i]
        reads = probe_reads(
            keys[i],
            t,
            v,
            on_object=on,
            noise_ns=cfg.probe_noise_ns,
            outlier_p=cfg.probe_outlier_p,
            outlier_ns=cfg.probe_outlier_ns,
        )
        true = t / v * 1e9
        out["on"][i], out["true"][i] = on, true
        out["msr"][i] = float(msr_filter(reads).estimate) if np.isfinite(reads).any() else np.nan
        out["mean"][i] = float(np.mean(reads)) if np.isfinite(reads).all() else np.nan
    return out


def fit_delay_window(delays, paper) -> tuple[float, float]:
    """The paper window (ns) from the learning set's readings: the longest run of paper
    readings (sorted by delay) with no non-paper reading inside, its ends moved halfway to
    the neighbouring non-paper readings (or 10 % out where there is none)."""
    ok = np.isfinite(delays)
    d, p = np.asarray(delays)[ok], np.asarray(paper)[ok]
    if not p.any():
        raise InputError("faibish: no paper object was probed in the learning set")
    o = np.argsort(d)
    d, p = d[o], p[o]
    best, start = (0, 0, 0), None
    for k in range(len(d) + 1):
        if k < len(d) and p[k]:
            start = k if start is None else start
        elif start is not None:
            best = max(best, (k - start, start, k - 1))
            start = None
    _, a, b = best
    lo = 0.5 * (d[a] + d[a - 1]) if a > 0 else 0.9 * d[a]
    hi = 0.5 * (d[b] + d[b + 1]) if b + 1 < len(d) else 1.1 * d[b]
    return float(lo), float(hi)


# --------------------------------------------------------------------------- the run


def _frame_figure(first):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img, om = first["image"], first["objects"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    ax[0].imshow(img[..., ::-1] if img.ndim == 3 else img, cmap="gray")
    H, W = img.shape[:2]
    rows, cols = om.occupied.shape
    for r in range(rows):
        for c in range(cols):
            x0, y0 = c * W / cols, r * H / rows
            ax[0].add_patch(
                plt.Rectangle(
                    (x0 - 0.5, y0 - 0.5),
                    W / cols,
                    H / rows,
                    fill=False,
                    ec="y" if om.occupied[r, c] else "0.4",
                    lw=1.5 if om.occupied[r, c] else 0.5,
                )
            )
    ax[0].contour(om.labels > 0, levels=[0.5], colors="c", linewidths=0.8)
    for k, (x, y) in enumerate(np.asarray(om.centroids)):
        ax[0].plot(x, y, "r+")
        ax[0].text(x + 5, y, str(k + 1), color="r", fontsize=8)
    ax[0].set_title(f"left image: {om.n} objects, occupied sub-frames yellow")
    ax[0].axis("off")
    from ..recycle import difference_image

    d = difference_image(img, first["reference"])
    ax[1].hist(d.ravel(), bins=np.arange(257), log=True, color="0.4")
    lv = np.atleast_1d(np.asarray(om.level, np.float64)).ravel()
    for v in lv[np.isfinite(lv)]:
        ax[1].axvline(v, color="r", lw=1)
    ax[1].set_xlabel("difference to the empty belt (gray levels)")
    ax[1].set_ylabel("pixels")
    ax[1].set_title(f"threshold ({om.rule}) in red")
    fig.tight_layout()
    return fig


def _figure(Z, y, behaviour, pos_err):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for c, name in enumerate(SORT_CLASSES):
        m = y == c
        ax[0].scatter(Z[m, 0], Z[m, 1], s=12, label=f"{'ABCDE'[c]} {name}")
    u = behaviour == ALPHA
    ax[0].scatter(
        Z[u, 0], Z[u, 1], s=60, facecolors="none", edgecolors="k", label="cost < 1.2: probed"
    )
    ax[0].set_xlabel("discriminant 1")
    ax[0].set_ylabel("discriminant 2")
    ax[0].set_title("held-out objects in Fisher's space")
    ax[0].legend(fontsize=7)
    for name, e in pos_err.items():
        e = e[np.isfinite(e)]
        ax[1].hist(e, bins=30, histtype="step", label=name)
    ax[1].set_xlabel("position error at the pick (mm)")
    ax[1].set_ylabel("objects")
    ax[1].set_xscale("log")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def run(cfg: Config, *, key, progress: bool = True) -> ExperimentResult:
    """Calibrate on the cube, render the learning and held-out belts, classify, decide,
    probe, fuse and run the line (module docstring), with PRNG ``key`` (deterministic).

    Returns:
        ExperimentResult: markdown (calibration, classifier table beside the paper's rates,
        fusion, position and orientation beside the paper's, timing, the line beside the
        sorting anchors, claims), figure ``classes_positions``, results and metrics
        (``paper_missed_rate``, ``nonpaper_as_paper_rate``, ``paper_correct_rate_fused``,
        ``position_error_mm_median``, ``orientation_error_deg_median``, ``subframe_time_ms``,
        ``purity``, ``picks_per_minute``, ...).
    """
    check_config(cfg)
    t_start = time.perf_counter()
    k_cal, k_learn, k_test, k_obs_l, k_obs_t, k_fit, k_pr_l, k_pr_t = jax.random.split(key, 8)
    cal = calibrate_cube(cfg, k_cal, progress=progress)
    chains = cal["chains"]
    learn = sort_objects(k_learn, cfg.n_learn)
    test = sort_objects(k_test, cfg.n_test)
    ol = observe(cfg, k_obs_l, learn, chains, desc="learning belt", progress=progress)
    ot = observe(cfg, k_obs_t, test, chains, desc="held-out belt", progress=progress)
    li = np.flatnonzero(ol["found"])
    ti = np.flatnonzero(ot["found"])
    Xl, yl = ol["features"][li], learn.label[li]
    Xt, yt = ot["features"][ti], test.label[ti]
    clf = fit_classifiers(cfg, k_fit, Xl, yl)
    preds = {name: clf["predict"][name](Xt) for name in CLASSIFIERS}
    table = {name: rates(p, yt) for name, p in preds.items()}
    train_err = {name: float(np.mean(clf["predict"][name](Xl) != yl)) for name in CLASSIFIERS}
    # the decision and the probe
    lda = clf["models"]["fisher"]
    t0 = time.perf_counter()
    dec = decide(lda, Xt, threshold=cfg.cost_threshold)
    jax.block_until_ready(dec.label)
    t_decide = (time.perf_counter() - t0) / max(len(ti), 1)
    behaviour = np.asarray(dec.behaviour)
    probe_l = probe_objects(cfg, k_pr_l, learn, ol, li)
    window = fit_delay_window(probe_l["msr"][li], learn.paper[li])
    probed = ti[behaviour == ALPHA]
    probe_t = probe_objects(cfg, k_pr_t, test, ot, probed)
    delays = np.where(behaviour == ALPHA, probe_t["msr"][ti], np.nan)
    fused = np.asarray(
        fuse(
            dec.label,
            dec.behaviour,
            delays,
            paper_labels=PAPER_LABELS,
            delay_window=window,
            known_labels=lda.classes,
        )
    )
    paper_t = np.isin(yt, PAPER_LABELS)
    us = behaviour == ALPHA
    us_ok = (fused[us] == PAPER) == paper_t[us]
    fusion = {
        "paper_correct_rate_fused": float(np.mean(fused[paper_t] == PAPER)),
        "nonpaper_taken_fused": int(np.sum(fused[~paper_t] == PAPER)),
        "nonpaper_taken_rate_fused": float(np.mean(fused[~paper_t] == PAPER)),
        "rejected": int(np.sum(fused == REJECT)),
        "probed": int(us.sum()),
        "probe_pads_off": int(np.sum(~probe_t["on"][probed])),
        "ultrasonic_correct_rate": float(np.mean(us_ok)) if us.any() else np.nan,
        "window_ns": list(window),
    }
    # MSR against the plain mean where impulse outliers put the mean >= 10 ns off
    both = [(p["msr"], p["mean"], p["true"]) for p in (probe_l, probe_t)]
    msr, mean, true = (np.concatenate(z) for z in zip(*both, strict=True))
    w = np.isfinite(true) & np.isfinite(mean) & (np.abs(mean - true) >= 10.0)
    e = np.abs(msr[w] - true[w])
    msr_stats = {
        "windows_mean_10ns_off": int(w.sum()),
        "windows_probed": int(np.sum(np.isfinite(true))),
        "msr_abs_error_ns_median": float(np.median(e)) if w.any() else np.nan,
        "msr_abs_error_ns_p90": float(np.percentile(e, 90)) if w.any() else np.nan,
        "mean_abs_error_ns_median": float(np.median(np.abs(mean[w] - true[w])))
        if w.any()
        else np.nan,
    }
    # position and orientation at the pick
    v_belt = cfg.belt_speed_m_s * np.asarray(belt_003().T)[:3, 0]
    rng = np.random.default_rng(0)
    jitter = rng.normal(0.0, cfg.timing_jitter_s, len(test))
    p_true_pick = ot["true_p"] + (cfg.latency_s + jitter)[:, None] * v_belt
    est = {
        "paper centroids, calibrated chain, belt predicted": ot["positions"]["paper"]
        + cfg.latency_s * v_belt,
        "binjax (ray centroids), calibrated chain, belt predicted": ot["positions"]["binjax"]
        + cfg.latency_s * v_belt,
        "paper centroids, measured transform, no belt prediction": ot["positions"]["measured"],
        "ray centroids, TRUE chain, belt predicted (diagnosis)": ot["positions"]["truth"]
        + cfg.latency_s * v_belt,
    }
    pos_rows, pos_err = [], {}
    for name, p in est.items():
        e = 1e3 * np.abs(p[ti] - p_true_pick[ti])
        pos_err[name] = np.linalg.norm(e, axis=1)
        pos_rows.append(
            {
                "method": name,
                "x (mm)": float(np.median(e[:, 0])),
                "y (mm)": float(np.median(e[:, 1])),
                "z (mm)": float(np.median(e[:, 2])),
                "|e| median (mm)": float(np.median(pos_err[name])),
                "|e| p95 (mm)": float(np.percentile(pos_err[name], 95)),
            }
        )
    L, W = test.size_m[ti, 0], test.size_m[ti, 1]
    elong = L / W >= 1.15
    yaw = {m: np.degrees(ot["yaw_error"][m][ti][elong]) for m in ("binjax", "measured")}
    # the line: pick everything fused PAPER that the gripper can hold
    cells = np.array(
        [
            int(choose_cells(jnp.asarray(f)).n_cells) if np.all(np.isfinite(f)) else 0
            for f in ot["footprint_mm"][ti]
        ]
    )
    picked = (fused == PAPER) & (cells > 0)
    arm_s = cfg.arm_cycle_s * picked.sum() + cfg.probe_s * us.sum()
    line = {
        "picked": int(picked.sum()),
        "purity": float(np.mean(paper_t[picked])) if picked.any() else np.nan,
        "picks_per_minute": float(60.0 * picked.sum() / arm_s) if arm_s > 0 else np.nan,
        "picks_per_minute_without_probing": 60.0 / cfg.arm_cycle_s,
        "paper_recovered": float(np.sum(picked & paper_t) / max(paper_t.sum(), 1)),
        "too_small_for_a_cell": int(np.sum((fused == PAPER) & (cells == 0))),
        "cells": {str(k): int(np.sum(cells[fused == PAPER] == k)) for k in (0, 1, 2, 4)},
        "unknown_picked": int(np.sum(picked & (np.asarray(dec.label) < 0))),
    }
    # timing per frame and per occupied sub-frame (warm: the first frame dropped)
    tm = ot["times"]
    per_frame = sum(tm[k] for k in tm)[1:] + t_decide * cfg.per_frame
    sub = np.maximum(ot["occupied_subframes"][1:], 1)
    timing = {
        "frame_ms_median": float(1e3 * np.median(per_frame)) if per_frame.size else np.nan,
        "subframe_time_ms": float(1e3 * np.median(per_frame / sub)) if per_frame.size else np.nan,
        "occupied_subframes_median": float(np.median(ot["occupied_subframes"])),
        "share": {k: float(np.sum(tm[k][1:]) / max(np.sum(per_frame), 1e-12)) for k in tm},
        "decide_ms_per_object": 1e3 * t_decide,
    }
    rep = cal["report"]
    fr = table["fisher"]
    full = cfg.n_test >= 300
    bj_rows = pos_rows[1]
    abl = pos_rows[2]
    hold = {
        "tsai_f_within_1pct": max(rep["tsai_f_rel_error"]) <= 0.01,
        "lm_rms_at_most_cv2": all(
            b <= 1.005 * c for b, c in zip(rep["rms_px_binjax"], rep["rms_px_cv2"], strict=True)
        ),
        "fisher_rates": (fr["paper_missed_rate"] <= 0.08 and fr["nonpaper_as_paper_rate"] <= 0.02)
        if full
        else None,
        "fused": (
            fusion["paper_correct_rate_fused"] >= 0.90 and fusion["nonpaper_taken_fused"] == 0
        )
        if full
        else None,
        "position": (
            bj_rows["x (mm)"] <= 3
            and bj_rows["y (mm)"] <= 3
            and bj_rows["z (mm)"] <= 2
            and float(np.median(yaw["binjax"])) <= 1.0
        ),
        "ablation_paper_scale": abl["|e| median (mm)"] >= 3 * bj_rows["|e| median (mm)"],
        "msr": msr_stats["windows_mean_10ns_off"] > 0 and msr_stats["msr_abs_error_ns_p90"] <= 2.0,
        "no_unknown_picked": line["unknown_picked"] == 0,
    }
    text = {
        "tsai_f_within_1pct": "Tsai's two steps (one view per camera) recover f within 1 %",
        "lm_rms_at_most_cv2": "binjax's LM RMS <= cv2.calibrateCamera's (intrinsic guess) + 0.5 %",
        "fisher_rates": "Fisher's held-out paper missed <= 8 % and non-paper as paper <= 2 %"
        " (claimed with >= 300 held-out objects)",
        "fused": "fused: >= 90 % of paper taken as paper, no non-paper taken (>= 300 objects)",
        "position": "binjax's calibrated chain: median |error| per axis <= (3, 3, 2) mm at the"
        " pick, orientation median <= 1 deg",
        "ablation_paper_scale": "the paper's chain (measured transform, no belt prediction) is"
        " >= 3x binjax's median error",
        "msr": "MSR filter within 2 ns of the true delay (90 % of windows) on the windows where"
        " impulse outliers put the plain mean >= 10 ns off",
        "no_unknown_picked": "no object the classifier could not label is picked",
    }
    elapsed = time.perf_counter() - t_start
    verdict = {None: "reported, not claimed (quick run)", True: "holds", False: "NOT MET"}
    cls_rows = [
        {
            "classifier": CLASSIFIER_TEXT[k],
            "paper missed": f"{100 * table[k]['paper_missed_rate']:.1f} %",
            "non-paper as paper": f"{100 * table[k]['nonpaper_as_paper_rate']:.1f} %",
            "5-class accuracy": f"{100 * table[k]['accuracy']:.1f} %",
            "learning-set error": f"{100 * train_err[k]:.1f} %",
        }
        for k in CLASSIFIERS
    ]
    cls_rows.append(
        {
            "classifier": "paper 003 (Fisher)",
            "paper missed": "8 %",
            "non-paper as paper": "2 %",
            "5-class accuracy": "-",
            "learning-set error": "-",
        }
    )
    md = [
        "## faibish: paper recycling on a conveyor (paper 003)\n",
        f"Learning set {len(li)} of {cfg.n_learn} objects found, held-out {len(ti)} of"
        f" {cfg.n_test} (other keys), {cfg.per_frame} a frame under rig faibish (640 x 480,"
        " f 480 px: 4.8 mm on an assumed 10 um pitch, 1.10 m over the belt), supersampling"
        f" {cfg.supersample}. Classes {_class_list()}"
        " (A-D paper grades).\n",
        f"Calibration on {rep['views']} cube views: Tsai's two steps f error"
        f" {', '.join(f'{100 * e:.2f} %' for e in rep['tsai_f_rel_error'])}; binjax LM f error"
        f" {', '.join(f'{100 * e:.3f} %' for e in rep['lm_f_rel_error'])}, RMS"
        f" {', '.join(f'{e:.3f}' for e in rep['rms_px_binjax'])} px vs cv2.calibrateCamera"
        f" {', '.join(f'{e:.3f}' for e in rep['rms_px_cv2'])} px; hand-eye (eye-to-hand)"
        f" {rep['handeye_t_error_mm']:.2f} mm, {rep['handeye_R_error_deg']:.3f} deg off the"
        f" truth; the hand-measured transform {rep['measured_t_error_mm']:.1f} mm,"
        f" {cfg.measured_error[1]} deg off.\n",
        table_md(cls_rows) + "\n",
        f"Condensed NN keeps {clf['cnn_kept']} of {len(li)} learning objects. The ranking is as"
        " measured.\n",
        f"Decision (cost < {cfg.cost_threshold}): {fusion['probed']} of {len(ti)} objects"
        f" probed ({fusion['probe_pads_off']} with a pad off the object); paper window"
        f" {window[0]:.0f}-{window[1]:.0f} ns fitted on the learning set. Fused:"
        f" {100 * fusion['paper_correct_rate_fused']:.1f} % of paper taken as paper (paper: 90 %),"
        f" {fusion['nonpaper_taken_fused']} non-paper taken (paper: none),"
        f" {fusion['rejected']} rejected; the ultrasonic decisions right on"
        f" {100 * fusion['ultrasonic_correct_rate']:.1f} % of the probed.\n",
        f"MSR filter on the {msr_stats['windows_mean_10ns_off']} of"
        f" {msr_stats['windows_probed']} probe windows whose plain mean is >= 10 ns off: error"
        f" median {msr_stats['msr_abs_error_ns_median']:.2f} ns, 90th percentile"
        f" {msr_stats['msr_abs_error_ns_p90']:.2f} ns (plain mean median"
        f" {msr_stats['mean_abs_error_ns_median']:.2f} ns).\n",
        table_md(pos_rows) + "\n",
        f"Paper: position error (12, 20, 2) mm, 2 deg. Orientation (objects with L / W >= 1.15,"
        f" {int(elong.sum())}): median {np.median(yaw['binjax']):.2f} deg calibrated,"
        f" {np.median(yaw['measured']):.2f} deg measured transform.\n",
        f"Timing (warm frames, median): {timing['frame_ms_median']:.1f} ms a frame,"
        f" {timing['subframe_time_ms']:.2f} ms per occupied sub-frame (paper: 80 ms per"
        " sub-frame; binjax's target 1 ms: "
        f"{'met' if timing['subframe_time_ms'] <= 1 else 'NOT met'}); shares "
        + ", ".join(f"{k} {100 * v:.0f} %" for k, v in timing["share"].items())
        + ".\n",
        f"The line: {line['picked']} picked, purity {100 * line['purity']:.1f} %,"
        f" {line['picks_per_minute']:.1f} picks/min with probing ({cfg.arm_cycle_s} s a pick,"
        f" {cfg.probe_s} s a probing; {line['picks_per_minute_without_probing']:.0f}/min without),"
        f" {100 * line['paper_recovered']:.1f} % of the paper recovered. Anchors: ZenRobotics"
        " Heavy Picker 33-38 picks/min per arm at up to 98 % purity; AMP Cortex 60-80 picks/min.\n",
        f"Wall time {elapsed:.1f} s.\n",
        "Claims:\n\n" + "\n".join(f"- {text[k]}: {verdict[v]}" for k, v in hold.items()) + "\n",
    ]
    Z = np.asarray(transform_lda(lda, Xt))
    if Z.shape[1] < 2:
        Z = np.concatenate([Z, np.zeros((len(Z), 1))], axis=1)
    fig = _figure(Z, yt, behaviour, pos_err)
    med_bj = bj_rows["|e| median (mm)"]
    metrics = {
        "paper_missed_rate": metric(
            fr["paper_missed_rate"], "rate", PAPER_RATES["paper_missed_rate"]
        ),
        "nonpaper_as_paper_rate": metric(
            fr["nonpaper_as_paper_rate"], "rate", PAPER_RATES["nonpaper_as_paper_rate"]
        ),
        "paper_correct_rate_fused": metric(
            fusion["paper_correct_rate_fused"], "rate", PAPER_RATES["paper_correct_rate_fused"]
        ),
        "nonpaper_taken_fused": metric(fusion["nonpaper_taken_fused"], "objects", 0),
        "position_error_mm_median": metric(med_bj, "mm", float(np.linalg.norm(PAPER_POSITION_MM))),
        "position_error_mm_median_x": metric(bj_rows["x (mm)"], "mm", PAPER_POSITION_MM[0]),
        "position_error_mm_median_y": metric(bj_rows["y (mm)"], "mm", PAPER_POSITION_MM[1]),
        "position_error_mm_median_z": metric(bj_rows["z (mm)"], "mm", PAPER_POSITION_MM[2]),
        "position_error_mm_median_measured_chain": metric(abl["|e| median (mm)"], "mm"),
        "orientation_error_deg_median": metric(
            float(np.median(yaw["binjax"])), "deg", PAPER_ORIENTATION_DEG
        ),
        "subframe_time_ms": metric(timing["subframe_time_ms"], "ms", PAPER_SUBFRAME_MS),
        "purity": metric(line["purity"], "rate", 0.98),
        "picks_per_minute": metric(line["picks_per_minute"], "picks/min", 60.0),
        "msr_abs_error_ns_median": metric(msr_stats["msr_abs_error_ns_median"], "ns"),
        "tsai_f_rel_error_max": metric(max(rep["tsai_f_rel_error"]), "relative"),
    }
    metrics |= {f"accuracy_{k}": metric(table[k]["accuracy"], "rate") for k in CLASSIFIERS}
    results = {
        "config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()},
        "claims": {"hold": hold, "text": text},
        "calibration": rep,
        "classifiers": table,
        "learning_set_error": train_err,
        "fusion": fusion,
        "msr": msr_stats,
        "position": pos_rows,
        "orientation_deg_median": {m: float(np.median(v)) for m, v in yaw.items()},
        "timing": timing,
        "line": line,
        "found": {
            "learn": int(len(li)),
            "test": int(len(ti)),
            "duplicates": int(ol["duplicates"] + ot["duplicates"]),
        },
        "wall_s": elapsed,
    }
    return ExperimentResult(
        name=NAME,
        markdown="\n".join(md),
        figures={"frame": _frame_figure(ot["first"]), "classes_positions": fig},
        results=results,
        metrics=metrics,
    )
