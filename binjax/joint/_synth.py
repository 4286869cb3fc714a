"""A stereo rig on a robot with known truth: target views, bins, touch-offs and test picks.

The chain's truth and the target views are ``binjax.calib.synthetic_handeye``'s (camera 0);
camera 1 is ``DEFAULT_RIG``'s (80 mm to the side). Bin images: eye-in-hand, the robot
returns to a target view's pose (a second, independently noisy reading of the encoders);
eye-to-hand, the fixed pair. Touched and picked points lie 0.35-0.6 m in front of camera 0
within the central 60 % x 60 % of its image, so both cameras see them; their pixels get
``touch_noise_px``, the robot's touch-offs ``touch_sigma_m`` per axis.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..base import invert_T
from ..calib import DEFAULT_RIG, synthetic_capture, synthetic_handeye
from ..camera import project
from ..lie import R_from_r
from ._fit import JointData

IMAGERSIZE = (640, 480)
LENSMODEL = "opencv5"


@dataclasses.dataclass(frozen=True)
class JointTruth:
    """The truth of a ``synthetic_joint`` draw (numpy, float64; m, rad, px)."""

    intrinsics: np.ndarray  # (2, 9)
    rt_cam_cam0: np.ndarray  # (1, 6)
    T_hand_eye: np.ndarray  # (4, 4)
    T_anchor_target: np.ndarray  # (4, 4)
    T_base_cam0_bin: np.ndarray  # (n_bins, 4, 4) camera 0's pose at each bin image


@dataclasses.dataclass(frozen=True)
class Picks:
    """Test picks: (n, 2) pixels in camera 0 and 1 (noisy; ``*_true`` exact), (n,) bin index,
    (n, 3) the true base-frame points (m)."""

    u0: np.ndarray
    u1: np.ndarray
    u0_true: np.ndarray
    u1_true: np.ndarray
    bin: np.ndarray
    p_base: np.ndarray


def _inside(u):
    """1 where pixels (..., 2) lie at least 2 px inside the image (``IMAGERSIZE``)."""
    w, h = IMAGERSIZE
    return ((u[..., 0] > 2) & (u[..., 0] < w - 3) & (u[..., 1] > 2) & (u[..., 1] < h - 3)).astype(
        np.float64
    )


def _pixels(p_cam0, intr, rt10):
    """(2, n, 2) pixels of camera-0 points in both cameras, and (2, n) in-image flags."""
    p1 = p_cam0 @ np.asarray(R_from_r(jnp.asarray(rt10[:3]))).T + rt10[3:]
    out, ok = [], []
    for p, a in ((p_cam0, intr[0]), (p1, intr[1])):
        u = np.asarray(project(jnp.asarray(p), jnp.asarray(a), lensmodel=LENSMODEL))
        ok.append((p[:, 2] > 0.05) * _inside(u))
        out.append(u)
    return np.stack(out), np.stack(ok)


def _points_in_view(rng, n, intr0):
    """(n, 3) camera-0 points 0.35-0.6 m ahead within the central 60 % of the image."""
    z = rng.uniform(0.35, 0.6, n)
    fx, fy, cx, cy = intr0[:4]
    u = rng.uniform(0.2, 0.8, n) * IMAGERSIZE[0]
    v = rng.uniform(0.2, 0.8, n) * IMAGERSIZE[1]
    return np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z], axis=1)


def synthetic_joint(
    key,
    *,
    robot: str = "arm",
    mode: str = "eye-in-hand",
    n_views: int = 20,
    n_bins: int = 3,
    n_touch: int = 12,
    n_picks: int = 60,
    n_bench: int | None = None,
    noise_px: float = 0.3,
    touch_noise_px: float = 0.2,
    touch_sigma_m: float = 2e-4,
    pose_noise_deg: float = 0.02,
    pose_noise_mm: float = 0.2,
) -> tuple[JointData, JointTruth, Picks]:
    """A joint-fit problem with known truth (module docstring), reproducible from ``key``.

    ``n_bench`` bench views of the same target by the pair off the robot
    (``synthetic_capture``: tilted views; default 10 for a SCARA, which cannot tilt the
    target, 0 for an arm).

    Returns (data, truth, picks); ``data.pose_sigma`` states the noise drawn (SCARA: its
    rotation errors about the base z only), ``data.touch_sigma_m`` and the pixel sigmas too.
    """
    cap = synthetic_handeye(
        key, mode=mode, robot=robot, n_views=n_views, noise_px=noise_px,
        pose_noise_deg=pose_noise_deg, pose_noise_mm=pose_noise_mm,
    )  # fmt: skip
    rng = np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel().tolist())
    intr = np.asarray(DEFAULT_RIG.intrinsics)
    rt10 = np.asarray(DEFAULT_RIG.rt_cam_cam0)[0]
    H, G = np.asarray(cap.T_hand_eye), np.asarray(cap.T_anchor_target)
    A_true, A_meas = np.asarray(cap.T_base_flange_true), np.asarray(cap.T_base_flange)
    p = np.asarray(cap.p_target)
    # camera 1's view of the target through the true chain (camera 0's pixels as drawn)
    B = invert_T(H)[None] @ (invert_T(A_true) if mode == "eye-in-hand" else A_true)
    B = B @ G[None]
    p_cam0 = np.einsum("nij,pj->npi", B[:, :3, :3], p) + B[:, None, :3, 3]
    q1, ok1 = _pixels(p_cam0.reshape(-1, 3), intr, rt10)
    q = np.stack([np.asarray(cap.q), q1[1].reshape(n_views, -1, 2)])
    q[1] += noise_px * rng.standard_normal(q[1].shape)
    seen = np.stack([np.asarray(cap.seen), ok1[1].reshape(n_views, -1)])

    # bin images: camera 0's pose at each
    if mode == "eye-in-hand":
        idx = np.linspace(0, n_views - 1, n_bins).astype(int)
        A_bin_true = A_true[idx]
        dr = np.radians(pose_noise_deg) * rng.standard_normal((n_bins, 3))
        if robot == "scara":
            dr[:, :2] = 0.0
        A_bin = A_bin_true.copy()
        for b in range(n_bins):
            A_bin[b, :3, :3] = np.asarray(R_from_r(jnp.asarray(dr[b]))) @ A_bin_true[b, :3, :3]
        A_bin[:, :3, 3] += 1e-3 * pose_noise_mm * rng.standard_normal((n_bins, 3))
        T_bc = A_bin_true @ H[None]
    else:
        n_bins, A_bin = 1, None
        T_bc = H[None]

    def observed(n):
        b = rng.integers(0, n_bins, n)
        pc = _points_in_view(rng, n, intr[0])
        X = np.einsum("nij,nj->ni", T_bc[b, :3, :3], pc) + T_bc[b, :3, 3]
        u, ok = _pixels(pc, intr, rt10)
        return X, u + touch_noise_px * rng.standard_normal(u.shape), ok, b, u

    X, u, ok, b, _ = observed(n_touch)
    X_meas = X + touch_sigma_m * rng.standard_normal(X.shape)
    Xp, up, _, bp, up_true = observed(n_picks)
    n_bench = (10 if robot == "scara" else 0) if n_bench is None else n_bench
    bq = bs = None
    if n_bench:
        _, bq_true, bq = synthetic_capture(jax.random.fold_in(key, 1), n_views=n_bench,
                                           noise_px=noise_px)  # fmt: skip
        bq, bs = np.asarray(bq), _inside(np.asarray(bq_true))
    deg = (0.0, 0.0, pose_noise_deg) if robot == "scara" else pose_noise_deg
    data = JointData(
        q=q, seen=seen, p_target=p, T_base_flange=A_meas, imagersizes=(IMAGERSIZE, IMAGERSIZE),
        touch_base=X_meas, touch_q=u, touch_seen=ok, touch_bin=b, T_base_flange_bin=A_bin,
        bench_q=bq, bench_seen=bs,
        sigma_px=noise_px, touch_sigma_px=touch_noise_px, touch_sigma_m=touch_sigma_m,
        pose_sigma=(deg, pose_noise_mm) if pose_noise_deg or pose_noise_mm else None,
    )  # fmt: skip
    truth = JointTruth(intr, rt10[None], H, G, T_bc)
    return data, truth, Picks(up[0], up[1], up_true[0], up_true[1], bp, Xp)
