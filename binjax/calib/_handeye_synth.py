"""Synthetic hand-eye captures with known truth: a 6-DOF arm or a 4-DOF SCARA, either mode.

Pure JAX (jit; vmap over keys). Pixels come from ``binjax.camera.project`` of the target
points through the true chain ``T_cam0_target(i) = H^-1 M(i) G`` (see ``_handeye_frames.py``); the
solver is given the robot poses with encoder noise added.
"""

import functools

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ..camera import project
from ..lie import R_from_r
from ._synthetic import DEFAULT_RIG, chessboard_points

HANDEYE_ROBOTS = ("arm", "scara")


class HandEyeCapture(eqx.Module):
    """A synthetic hand-eye capture and its truth (float64; m, rad, px).

    Fields:
        T_base_flange: (n_views, 4, 4) the robot poses given to the solver (with noise).
        T_base_flange_true: (n_views, 4, 4) the poses the images were taken at.
        T_hand_eye: (4, 4) true H: ``T_flange_cam0`` (eye-in-hand) or ``T_base_cam0``.
        T_anchor_target: (4, 4) true G: ``T_base_target`` (eye-in-hand) or
            ``T_flange_target`` (eye-to-hand).
        q: (n_views, n_points, 2) noisy pixels; q_true: the exact ones.
        seen: (n_views, n_points) 1 where the point is in front of the camera and inside the
            image (at least 2 px from the border).
        intrinsics: ``[fx, fy, cx, cy, *distortion]``; p_target: (n_points, 3) m.
    """

    T_base_flange: Float[Array, "views 4 4"]
    T_base_flange_true: Float[Array, "views 4 4"]
    T_hand_eye: Float[Array, "4 4"]
    T_anchor_target: Float[Array, "4 4"]
    q: Float[Array, "views points 2"]
    q_true: Float[Array, "views points 2"]
    seen: Float[Array, "views points"]
    intrinsics: Float[Array, " n"]
    p_target: Float[Array, "points 3"]


def _T(R, t):
    return jnp.eye(4).at[:3, :3].set(R).at[:3, 3].set(t)


def _inv(T):
    R = jnp.swapaxes(T[..., :3, :3], -1, -2)
    t = -jnp.einsum("...ij,...j->...i", R, T[..., :3, 3])
    out = jnp.zeros(T.shape, T.dtype).at[..., :3, :3].set(R).at[..., :3, 3].set(t)
    return out.at[..., 3, 3].set(1.0)


def _Rx(a):
    return R_from_r(jnp.array([a, 0.0, 0.0]))


def _Rz(a):
    return R_from_r(jnp.stack([jnp.zeros_like(a), jnp.zeros_like(a), a]))


_VIEWS = {"range_m": (0.3, 0.7), "lateral": 0.2, "tilt_rad": 0.8}
_SCARA = {"lateral_m": 0.12, "height_m": (0.35, 0.75)}


def _look_poses(key, n_views, centre):
    """(n, 4, 4) T_cam_target with the target's centre ahead of the camera (``_VIEWS``:
    range, lateral offset as a fraction of the range, tilt about x and y), any roll."""
    k_d, k_xy, k_tilt, k_yaw = jax.random.split(key, 4)
    lo, hi = _VIEWS["range_m"]
    lat, tl = _VIEWS["lateral"], _VIEWS["tilt_rad"]
    z = jax.random.uniform(k_d, (n_views,), minval=lo, maxval=hi)
    xy = jax.random.uniform(k_xy, (n_views, 2), minval=-lat, maxval=lat) * z[:, None]
    tilt = jax.random.uniform(k_tilt, (n_views, 2), minval=-tl, maxval=tl)
    yaw = jax.random.uniform(k_yaw, (n_views, 1), minval=-jnp.pi, maxval=jnp.pi)
    R = jax.vmap(R_from_r)(jnp.concatenate([tilt, yaw], axis=1))
    t = jnp.concatenate([xy, z[:, None]], axis=1) - R @ centre
    return jax.vmap(_T)(R, t)


@functools.partial(jax.jit, static_argnames=("mode", "robot", "n_views", "lensmodel", "imagersize"))
def synthetic_handeye(
    key: PRNGKeyArray,
    *,
    mode: str = "eye-in-hand",
    robot: str = "arm",
    n_views: int = 20,
    # traced (not static): scalar Arrays inside jit
    noise_px: Float[ArrayLike, ""] = 0.3,
    pose_noise_deg: Float[ArrayLike, ""] = 0.02,
    pose_noise_mm: Float[ArrayLike, ""] = 0.2,
    intrinsics: Float[ArrayLike, " n"] | None = None,
    lensmodel: str = "opencv5",
    imagersize: tuple[int, int] = (640, 480),
    p_target: Float[ArrayLike, "points 3"] | None = None,
) -> HandEyeCapture:
    """A hand-eye capture with known truth, for truth-recovery tests.

    SYNOPSIS
        cap = synthetic_handeye(jax.random.key(0), mode="eye-in-hand", robot="scara")
        res = calibrate_handeye(cap.q, cap.seen, cap.p_target, cap.T_base_flange, ...)

    Truth (drawn from ``key`` around a nominal set-up, a few cm and degrees apart):
        arm, eye-in-hand: camera 4-6 cm off the flange axis looking along it; target lying
            on the table (z = 0 in the base frame), facing up.
        arm, eye-to-hand: camera fixed 0.8 m above the base looking down and forward;
            target 5 cm in front of the flange, facing out of it.
        scara: the flange axis points down (``T_base_flange = Rz(theta) Rx(pi)``, t), every
            rotation is about the base z axis, translations span x, y, z. Eye-in-hand: the
            camera on the flange looks down at a target on the table; eye-to-hand: a camera on
            the table looks up at a target under the flange.
    Views: 6-DOF arm: target poses in the camera as ``synthetic_capture`` draws them
    (0.35-0.6 m, tilt up to 0.5 rad, any roll), the flange pose following from the truth.
    SCARA: camera (eye-in-hand) or target (eye-to-hand) 0.45-0.65 m above the other, within
    4 cm laterally, wrist angle uniform in +-2.5 rad.

    Noise: pixels i.i.d. Gaussian ``noise_px`` per coordinate; robot poses given to the
    solver ``T_base_flange = (R(dr) R, t + dt)`` with dr, dt i.i.d. Gaussian per axis of
    ``pose_noise_deg`` (deg) and ``pose_noise_mm`` (mm) in the base frame (SCARA: dr about
    the base z only, so the poses stay SCARA poses).

    Args:
        key: PRNG key.
        mode: ``"eye-in-hand"`` or ``"eye-to-hand"``.
        robot: ``"arm"`` (6-DOF) or ``"scara"`` (4-DOF).
        n_views: number of robot poses.
        noise_px, pose_noise_deg, pose_noise_mm: the noise levels above.
        intrinsics: the camera (default ``DEFAULT_RIG``'s camera 0, opencv5, 640x480).
        lensmodel, imagersize: of that camera.
        p_target: (n_points, 3) target points, m (default a 9x6 chessboard of 25 mm).

    Returns:
        HandEyeCapture.
    """
    if mode not in ("eye-in-hand", "eye-to-hand") or robot not in HANDEYE_ROBOTS:
        raise ValueError(f"mode {mode!r} / robot {robot!r}: see the docstring")
    intr = DEFAULT_RIG.intrinsics[0] if intrinsics is None else jnp.asarray(intrinsics)
    p = chessboard_points() if p_target is None else jnp.asarray(p_target)
    centre = jnp.mean(p, axis=0)
    k_truth, k_views, k_noise, k_pose_r, k_pose_t = jax.random.split(key, 5)
    kt = jax.random.split(k_truth, 4)
    jitter_r = 0.05 * jax.random.normal(kt[0], (3,))  # rad
    jitter_t = 0.01 * jax.random.normal(kt[1], (3,))  # m
    yaw_g = jax.random.uniform(kt[2], (), minval=-jnp.pi, maxval=jnp.pi)
    jitter_r2 = 0.05 * jax.random.normal(kt[3], (3,))
    eye_in_hand = mode == "eye-in-hand"

    if robot == "arm":
        if eye_in_hand:
            H = _T(_Rz(jnp.pi / 2) @ R_from_r(jitter_r), jnp.array([0.05, -0.03, 0.04]) + jitter_t)
            G = _T(_Rx(jnp.pi) @ _Rz(yaw_g), jnp.array([0.5, 0.1, 0.0]) + jitter_t.at[2].set(0.0))
        else:
            R_cam = _Rx(jnp.pi - 0.6) @ R_from_r(jitter_r)  # looking down and forward
            H = _T(R_cam, jnp.array([0.9, 0.0, 0.8]) + jitter_t)
            R_G = _Rx(jnp.pi) @ R_from_r(jitter_r2)  # facing out of the flange
            G = _T(R_G, jnp.array([0.0, 0.0, 0.05]) - R_G @ centre)
        B = _look_poses(k_views, n_views, centre)  # T_cam_target(i)
        M = H[None] @ B @ _inv(G)[None]  # M(i) = H B(i) G^-1
        A = _inv(M) if eye_in_hand else M
    else:
        kv = jax.random.split(k_views, 3)
        theta = jax.random.uniform(kv[0], (n_views,), minval=-2.5, maxval=2.5)
        lat, (lo, hi) = _SCARA["lateral_m"], _SCARA["height_m"]
        lateral = jax.random.uniform(kv[1], (n_views, 2), minval=-lat, maxval=lat)
        height = jax.random.uniform(kv[2], (n_views,), minval=lo, maxval=hi)
        R_A = jax.vmap(lambda a: _Rz(a) @ _Rx(jnp.pi))(theta)
        offset = jnp.concatenate([lateral, height[:, None]], axis=1)
        if eye_in_hand:
            H = _T(R_from_r(jitter_r * 0.5), jnp.array([0.05, 0.0, 0.03]) + jitter_t)
            G = _T(_Rx(jnp.pi) @ _Rz(yaw_g), jnp.array([0.4, 0.05, 0.0]) + jitter_t.at[2].set(0.0))
            # camera centre above the target's centre: t_A + R_A t_H = c_target + offset
            c = G[:3, :3] @ centre + G[:3, 3]
            t_A = c[None] + offset - R_A @ H[:3, 3]
        else:
            H = _T(R_from_r(jitter_r * 0.5), jnp.array([0.35, -0.1, 0.0]) + jitter_t)
            G = _T(_Rx(jnp.pi) @ _Rz(yaw_g), jnp.array([0.01, 0.02, 0.06]) + jitter_t)
            # target's centre above the camera: t_A + R_A (R_G c + t_G) = t_H + offset
            c_f = G[:3, :3] @ centre + G[:3, 3]
            t_A = H[:3, 3][None] + offset - R_A @ c_f
        A = jax.vmap(_T)(R_A, t_A)
        M = _inv(A) if eye_in_hand else A

    # images from the true chain
    B = _inv(H)[None] @ M @ G[None]
    p_cam = jnp.einsum("nij,pj->npi", B[:, :3, :3], p) + B[:, None, :3, 3]
    q_true = project(p_cam, intr, lensmodel=lensmodel)
    w, h = imagersize
    inside = (
        (p_cam[..., 2] > 0.05)
        & (q_true[..., 0] > 1.5)
        & (q_true[..., 0] < w - 2.5)
        & (q_true[..., 1] > 1.5)
        & (q_true[..., 1] < h - 2.5)
    )
    q = q_true + noise_px * jax.random.normal(k_noise, q_true.shape)

    # encoder noise on the poses the solver is given
    dr = jnp.radians(pose_noise_deg) * jax.random.normal(k_pose_r, (n_views, 3))
    if robot == "scara":
        dr = dr * jnp.array([0.0, 0.0, 1.0])
    dt = 1e-3 * pose_noise_mm * jax.random.normal(k_pose_t, (n_views, 3))
    R_meas = jax.vmap(R_from_r)(dr) @ A[:, :3, :3]
    A_meas = jax.vmap(_T)(R_meas, A[:, :3, 3] + dt)
    return HandEyeCapture(
        T_base_flange=A_meas,
        T_base_flange_true=A,
        T_hand_eye=H,
        T_anchor_target=G,
        q=q,
        q_true=q_true,
        seen=inside.astype(q.dtype),
        intrinsics=intr,
        p_target=p,
    )
