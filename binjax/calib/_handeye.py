"""Hand-eye calibration: OpenCV's closed forms as seeds, then one LM refinement in image space.

The chain (``docs/conventions.md``: ``T_a_b`` maps b to a), for view i with the robot at
``T_base_flange(i)``:

    eye-in-hand:  T_cam_target(i) = T_flange_cam^-1 . T_flange_base(i) . T_base_target
    eye-to-hand:  T_cam_target(i) = T_base_cam^-1   . T_base_flange(i) . T_flange_target

Both read ``T_cam_target(i) = H^-1 . M(i) . G``: ``H`` is the hand-eye transform
(``T_flange_cam`` or ``T_base_cam``), ``G`` the target's pose in its anchor frame
(``T_base_target`` or ``T_flange_target``) and ``M(i)`` the robot pose that joins them
(``T_flange_base(i)`` or ``T_base_flange(i)``). Every observed target point is predicted
through the whole chain with the one ``G``, so the residual is in pixels (OpenCV's RMS
convention ``sqrt(mean over points of dx^2 + dy^2)``).

Local parameters (``y``: 12, plus n_intrinsics when they are free):
``H = (R_H0 . R(dr_H), t_H0 + dt_H)`` and the same for G: rotations are perturbed on the
right (about the child frame's axes: the camera's for H, the target's for G), translations
are added in the parent frame (flange or base for H; base or flange for G), so ``dt`` reads
directly as metres of ``T_flange_cam[:3, 3]`` etc. The intrinsics move as
``intrinsics0 + scale * dk``.
"""

import dataclasses
import functools

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..camera import CameraModel, check_lensmodel, num_intrinsics, project, unproject
from ..errors import InputError
from ..lie import R_from_r

HANDEYE_MODES = ("eye-in-hand", "eye-to-hand")
_HAND_EYE = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
_ROBOT_WORLD = {
    "SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
    "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI,
}
HANDEYE_CLOSED_FORMS = tuple(_HAND_EYE) + tuple(_ROBOT_WORLD)
MIN_HANDEYE_VIEWS = 3
MIN_POINTS_PER_HANDEYE_VIEW = 4  # a single AprilTag gives its 4 corners
_LOSSES = {"linear": 0, "huber": 1, "cauchy": 2}

# the frames of H and G per mode: (H name, G name, H parent, G parent)
_FRAMES = {
    "eye-in-hand": ("T_flange_cam", "T_base_target", "flange", "base"),
    "eye-to-hand": ("T_base_cam", "T_flange_target", "base", "flange"),
}
_MEASUREMENT_HELP = {
    "eye-in-hand": (
        "supply the target's height: --target-height M (target_height_m=: z of the target"
        " origin in the robot base frame, m) or a touch-off point: --touch-off TX TY TZ BX BY"
        " BZ (touch_off=: a target point, target frame, m, and where the robot touched it in"
        " the base frame, m)"
    ),
    "eye-to-hand": (
        "supply the target's offset along the flange: --target-height M (target_height_m=:"
        " z of the target origin in the flange frame, m) or a touch-off point: --touch-off TX"
        " TY TZ FX FY FZ (touch_off=: a target point, target frame, m, and its position in"
        " the flange frame, m)"
    ),
}


# ----------------------------------------------------------------------------- numpy helpers


def _T(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.ravel(t)
    return T


def _inv(T: np.ndarray) -> np.ndarray:
    """Inverse of one (4, 4) or a stack (..., 4, 4) of rigid transforms."""
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    out = np.zeros_like(T)
    out[..., :3, :3] = R
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", R, T[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _nearest_rotation(M: np.ndarray) -> np.ndarray:
    U, _, Vt = np.linalg.svd(M)
    return U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt


def consensus_pose(T: np.ndarray) -> np.ndarray:
    """One pose from many: chordal mean of the rotations, mean of the translations.

    Args:
        T: (n, 4, 4) rigid transforms ``T_a_b`` (m), all estimates of the same pose.

    Returns:
        (4, 4): rotation = SVD projection onto SO(3) of ``sum(R_i)`` (the chordal L2 mean),
        translation = ``mean(t_i)``.
    """
    T = np.asarray(T, dtype=np.float64)
    return _T(_nearest_rotation(T[:, :3, :3].sum(axis=0)), T[:, :3, 3].mean(axis=0))


def _middle(T_base_flange: np.ndarray, mode: str) -> np.ndarray:
    """M(i) of ``T_cam_target(i) = H^-1 M(i) G``: T_flange_base(i) or T_base_flange(i)."""
    return _inv(T_base_flange) if mode == "eye-in-hand" else T_base_flange


def _check_mode(mode: str) -> str:
    if mode not in HANDEYE_MODES:
        raise InputError(f"mode {mode!r}: choose one of {', '.join(HANDEYE_MODES)}")
    return mode


def _check_robot_poses(T: np.ndarray) -> np.ndarray:
    """(N, 4, 4) T_base_flange, validated; rotations returned exactly orthonormal."""
    T = np.asarray(T, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"T_base_flange must be (n_views, 4, 4), got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        bad = np.flatnonzero(~np.isfinite(T).all(axis=(1, 2)))
        raise InputError(f"robot poses {bad.tolist()} hold NaN or infinity")
    R = T[:, :3, :3]
    err = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((err > 1e-4) | (det < 0))
    if bad.size:
        i = int(bad[0])
        raise InputError(
            f"robot pose {i}: the 3x3 block is not a rotation (|R^T R - I| = {err[i]:.3g},"
            f" det {det[i]:.4g}); give T_base_flange as a rigid transform"
        )
    median = float(np.median(np.linalg.norm(T[:, :3, 3], axis=1)))
    if median > 5.0:
        raise InputError(
            f"robot poses: the flange translations have a median length of {median:.4g} m,"
            " implausible for a robot: they look like millimetres; give metres"
        )
    out = T.copy()
    out[:, :3, :3] = np.stack([_nearest_rotation(r) for r in R])
    out[:, 3] = [0.0, 0.0, 0.0, 1.0]
    return out


# ----------------------------------------------------------------------------- JAX chain


def _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intrinsics, p_target, lensmodel):
    """(n_views, n_points, 2) pixels of every target point through H^-1 M(i) G."""
    R_c = jnp.einsum("ji,njk,kl->nil", R_H, RM, R_G)  # R_H^T RM R_G
    t_c = jnp.einsum("ji,nj->ni", R_H, jnp.einsum("nij,j->ni", RM, t_G) + tM - t_H)
    p_cam = jnp.einsum("nij,pj->npi", R_c, p_target) + t_c[:, None, :]
    return project(p_cam, intrinsics, lensmodel=lensmodel)


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _chain_errors(T_H, T_G, M, intrinsics, q, p_target, *, lensmodel):
    """Predicted minus observed px through the chain with the given (measured) M(i)."""
    pred = _chain_pixels(T_H[:3, :3], T_H[:3, 3], T_G[:3, :3], T_G[:3, 3], M[:, :3, :3],
                         M[:, :3, 3], intrinsics, p_target, lensmodel)  # fmt: skip
    return pred - q


def _unpack(y, d, dpose=None):
    """H, G, intrinsics and the middle transforms M(i) from y.

    ``dpose`` (n_views, 6): optional corrections of the robot poses,
    ``T_base_flange(i) = (R(dr_i) R_i, t_i + dt_i)`` (base frame), for the pose Jacobian.
    """
    n = d["intr0"].shape[0]
    R_H = d["R_H0"] @ R_from_r(y[0:3])
    t_H = d["t_H0"] + y[3:6]
    R_G = d["R_G0"] @ R_from_r(y[6:9])
    t_G = d["t_G0"] + y[9:12]
    intr = d["intr0"]
    if y.shape[0] > 12:  # the intrinsics are free (static: y's length)
        intr = intr + d["kfree"] * d["kscale"] * y[12 : 12 + n]
    R_A, t_A = d["A"][:, :3, :3], d["A"][:, :3, 3]
    if dpose is not None:
        R_A = jax.vmap(R_from_r)(dpose[:, :3]) @ R_A
        t_A = t_A + dpose[:, 3:]
    R_inv = jnp.swapaxes(R_A, 1, 2)
    t_inv = -jnp.einsum("nij,nj->ni", R_inv, t_A)
    RM = jnp.where(d["inhand"] > 0.5, R_inv, R_A)
    tM = jnp.where(d["inhand"] > 0.5, t_inv, t_A)
    return R_H, t_H, R_G, t_G, intr, RM, tM


def _robust(e, code, c):
    """Rows scaled so their squared norm is the loss rho(|e|) (px^2), per point.

    linear: |e|^2; huber: |e|^2 below c, 2 c |e| - c^2 above; cauchy: c^2 log(1 + |e|^2/c^2).
    """
    n2 = jnp.sum(e * e, axis=-1)
    n2s = jnp.where(n2 > 0, n2, 1.0)
    n = jnp.sqrt(n2s)
    big = n > c
    ns = jnp.where(big, n, 2.0 * c)
    w_huber = jnp.where(big, jnp.sqrt(c * (2.0 * ns - c)) / ns, 1.0)
    x = n2s / (c * c)
    xs = jnp.where(x > 1e-12, x, 1.0)
    w_cauchy = jnp.where(x > 1e-12, jnp.sqrt(jnp.log1p(xs) / xs), 1.0)
    w = jnp.select([code == 1, code == 2], [w_huber, w_cauchy], 1.0)
    return e * w[..., None]


def _irls_weights(e, code, c):
    """(n_views, n_points) square roots of the IRLS weights psi(|e|) / |e| of the loss."""
    n = np.sqrt((e**2).sum(-1))
    if code == _LOSSES["huber"]:
        return np.sqrt(np.minimum(1.0, c / np.maximum(n, 1e-300)))
    if code == _LOSSES["cauchy"]:
        return np.sqrt(1.0 / (1.0 + (n / c) ** 2))
    return np.ones(n.shape)


def _fit_errors(y, d, lensmodel):
    """(n_views, n_points, 2) predicted minus observed px through the measured poses."""
    R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d)
    return _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel) - d["q"]


def _pose_jacobian(y, d, lensmodel):
    """(n_views, n_points, 2, 6) d pixels / d (dr, dt) of each view's own robot pose."""

    def pred(u):  # the same correction u on every view: view i's tangent is its own block
        dpose = jnp.broadcast_to(u, (d["A"].shape[0], 6))
        R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d, dpose)
        return _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel)

    return jax.jacfwd(pred)(jnp.zeros(6, y.dtype))


def _whitening(Jp, w, sigma, pose_sig):
    """(n_views, 2 n_points, 2 n_points) ``L_v^-1`` with ``L_v L_v^T = Sigma_v / sigma^2``,
    ``Sigma_v = sigma^2 I + J_v diag(pose_sig^2) J_v^T`` (px^2): the covariance of view v's
    errors when its robot pose is uncertain (rows of unused points decoupled)."""
    n_views, n_points = w.shape
    J = (Jp * w[:, :, None, None]).reshape(n_views, 2 * n_points, 6) * pose_sig / sigma
    S = jnp.eye(2 * n_points) + jnp.einsum("nik,njk->nij", J, J)
    L = jnp.linalg.cholesky(S)
    eye = jnp.broadcast_to(jnp.eye(2 * n_points), S.shape)
    return jax.scipy.linalg.solve_triangular(L, eye, lower=True)


def _residuals(y, d, lensmodel):
    """Every residual of the problem (px or px-equivalent), one flat vector.

    [robust pixel errors (n_views * n_points * 2), whitened per view by ``Wv`` when the
    robot poses are uncertain; target height (1); touch-off (3); intrinsics prior (n, only
    when the intrinsics are free)].
    Priors are whitened and multiplied by ``prior_px`` (the pixel sigma), so every row has
    variance sigma^2 and ``sigma^2 (J^T J)^-1`` is the covariance of the whole problem.
    """
    n = d["intr0"].shape[0]
    R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d)
    pred = _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel)
    e = (pred - d["q"]) * d["w"][..., None]
    if "Wv" in d:  # uncertain poses: fixed (IRLS) robust weights, then whitening per view
        r_px = e * d["rw"][..., None]
        r_px = jnp.einsum("nij,nj->ni", d["Wv"], r_px.reshape(r_px.shape[0], -1))
    else:
        r_px = _robust(e, d["loss_code"], d["loss_c"])
    r_h = d["h_on"] * d["prior_px"] * (t_G[2:3] - d["h_val"]) / d["h_sig"]
    r_t = d["t_on"] * d["prior_px"] * (R_G @ d["t_pt"] + t_G - d["t_world"]) / d["t_sig"]
    rows = [r_px.ravel(), r_h, r_t]
    if y.shape[0] > 12:
        k = y[12 : 12 + n]
        rows.append(
            d["prior_px"] * (d["kW"] @ (d["kfree"] * (k + d["koff"]))) + (1.0 - d["kfree"]) * k
        )
    return jnp.concatenate(rows)


def _solve_core(d, y0, lensmodel, max_steps):
    sol = optx.least_squares(
        lambda y, args: _residuals(y, args, lensmodel),
        optx.LevenbergMarquardt(rtol=1e-6, atol=1e-9),
        y0,
        args=d,
        max_steps=max_steps,
        throw=False,
    )
    return sol.value, sol.stats["num_steps"], sol.result == optx.RESULTS.successful


_solve = jax.jit(_solve_core, static_argnames=("lensmodel", "max_steps"))
_jacobian = jax.jit(jax.jacfwd(_residuals), static_argnames=("lensmodel",))
_residuals_jit = jax.jit(_residuals, static_argnames=("lensmodel",))
_fit_errors_jit = jax.jit(_fit_errors, static_argnames=("lensmodel",))
_pose_jacobian_jit = jax.jit(_pose_jacobian, static_argnames=("lensmodel",))
_whitening_jit = jax.jit(_whitening)


def _leave_one_out(d, y0, lensmodel, max_steps):
    """(n_views, n_points, 2) errors of each view predicted by a fit without it.

    Each refit starts from the optimum (warm start) and reuses the one compiled ``_solve``
    (same shapes: the view is dropped by zeroing its weights). The held-out view is
    predicted through its measured robot pose.
    """
    w = np.asarray(d["w"])
    out = np.zeros(np.shape(d["q"]))
    for v in range(w.shape[0]):
        wv = w.copy()
        wv[v] = 0.0
        y, _, _ = _solve({**d, "w": jnp.asarray(wv)}, y0, lensmodel=lensmodel, max_steps=max_steps)
        R_H, t_H, R_G, t_G, intr, _, _ = _unpack(y, d)
        H = jnp.eye(4).at[:3, :3].set(R_H).at[:3, 3].set(t_H)
        G = jnp.eye(4).at[:3, :3].set(R_G).at[:3, 3].set(t_G)
        e = _chain_errors(H, G, d["M"], intr, d["q"], d["p"], lensmodel=lensmodel)
        out[v] = np.asarray(e)[v]
    return out


# ----------------------------------------------------------------------------- seeds


def _pnp(q, seen, p_target, intrinsics, lensmodel) -> np.ndarray:
    """(n_views, 4, 4) T_cam_target per view from the fixed intrinsics (OpenCV solvePnP)."""
    planar = bool(np.ptp(p_target[:, 2]) < 1e-12)
    intr = np.asarray(intrinsics, dtype=np.float64)
    out = []
    for v in range(q.shape[0]):
        m = seen[v] > 0
        obj = np.ascontiguousarray(p_target[m], dtype=np.float64)
        img = np.ascontiguousarray(q[v][m], dtype=np.float64)
        if lensmodel in ("pinhole", "opencv4", "opencv5", "opencv8", "opencv12", "opencv14"):
            K = np.array([[intr[0], 0, intr[2]], [0, intr[1], intr[3]], [0, 0, 1.0]])
            dist = intr[4:] if intr.size > 4 else None
        else:  # fisheye: undistort to normalised coordinates with binjax, then a pinhole PnP
            v_cam, _ = unproject(jnp.asarray(img), jnp.asarray(intr), lensmodel=lensmodel)
            v_cam = np.asarray(v_cam)
            img = v_cam[:, :2] / v_cam[:, 2:]
            K, dist = np.eye(3), None
        flag = cv2.SOLVEPNP_IPPE if planar else cv2.SOLVEPNP_SQPNP
        ok, r, t = cv2.solvePnP(obj, img, K, dist, flags=flag)
        if not ok:
            ok, r, t = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise InputError(f"view {v}: OpenCV's solvePnP found no pose of the target")
        r, t = cv2.solvePnPRefineLM(obj, img, K, dist, r, t)
        out.append(_T(cv2.Rodrigues(r)[0], t))
    return np.stack(out)


def handeye_closed_forms(
    T_base_flange: np.ndarray, T_cam_target: np.ndarray, *, mode: str
) -> dict[str, np.ndarray | None]:
    """The hand-eye transform from each of OpenCV's closed forms (poses only, no pixels).

    ``cv2.calibrateHandEye`` (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS) is given
    ``M(i)^-1`` as "gripper2base" (``T_base_flange`` for eye-in-hand, ``T_flange_base`` for
    eye-to-hand, as OpenCV's documentation prescribes) and returns H as "cam2gripper".
    ``cv2.calibrateRobotWorldHandEye`` (SHAH, LI) is given ``T_cam_target`` as
    "world2cam" and ``M(i)`` as "base2gripper" and returns ``H^-1`` as "gripper2cam".

    Args:
        T_base_flange: (n_views, 4, 4) robot poses (m).
        T_cam_target: (n_views, 4, 4) target poses in the camera (m), e.g. from solvePnP.
        mode: ``"eye-in-hand"`` (H = T_flange_cam) or ``"eye-to-hand"`` (H = T_base_cam).

    Returns:
        {method: (4, 4) H, or None where OpenCV failed or returned non-finite numbers}.
    """
    mode = _check_mode(mode)
    M = _middle(np.asarray(T_base_flange, dtype=np.float64), mode)
    B = np.asarray(T_cam_target, dtype=np.float64)
    Minv = _inv(M)
    out: dict[str, np.ndarray | None] = {}
    for name, flag in _HAND_EYE.items():
        try:
            R, t = cv2.calibrateHandEye(
                list(Minv[:, :3, :3]), list(Minv[:, :3, 3:]), list(B[:, :3, :3]),
                list(B[:, :3, 3:]), method=flag,
            )  # fmt: skip
            out[name] = _T(_nearest_rotation(R), t) if np.all(np.isfinite(R)) else None
        except cv2.error:
            out[name] = None
    for name, flag in _ROBOT_WORLD.items():
        try:
            _, _, R, t = cv2.calibrateRobotWorldHandEye(
                list(B[:, :3, :3]), list(B[:, :3, 3:]), list(M[:, :3, :3]), list(M[:, :3, 3:]),
                method=flag,
            )  # fmt: skip
            ok = np.all(np.isfinite(R)) and np.all(np.isfinite(t))
            out[name] = _inv(_T(_nearest_rotation(R), t)) if ok else None
        except cv2.error:
            out[name] = None
    for name, H in out.items():
        if H is not None and not np.all(np.isfinite(H)):
            out[name] = None
    return out


def _linear_chain_seed(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """H from the linear system ``M(i) G = H B(i)`` in all 24 entries (rotations then SVD
    projection, translations re-solved); min-norm along directions the poses leave free."""
    n = len(M)
    # unknowns: vec(R_H) (9, row-major), t_H (3), vec(R_G) (9), t_G (3)
    rows, rhs = [], []
    eye3 = np.eye(3)
    for i in range(n):
        RM, tM, RB, tB = M[i, :3, :3], M[i, :3, 3], B[i, :3, :3], B[i, :3, 3]
        # RM R_G - R_H RB = 0 (9 rows); RM t_G + tM - R_H tB - t_H = 0 (3 rows)
        A = np.zeros((12, 24))
        A[:9, 12:21] = np.kron(RM, eye3)
        A[:9, 0:9] = -np.kron(eye3, RB.T)
        A[9:, 21:24] = RM
        A[9:, 0:9] = -np.kron(eye3, tB[None, :])
        A[9:, 9:12] = -eye3
        rows.append(A)
        rhs.append(np.r_[np.zeros(9), -tM])
    A, b = np.concatenate(rows), np.concatenate(rhs)
    x = np.linalg.lstsq(A, b, rcond=None)[0]
    R_H = _nearest_rotation(x[0:9].reshape(3, 3))
    # translations with the rotations fixed: RM t_G - t_H = R_H tB - tM
    A2 = np.concatenate([np.c_[-eye3, M[i, :3, :3]] for i in range(n)])
    b2 = np.concatenate([R_H @ B[i, :3, 3] - M[i, :3, 3] for i in range(n)])
    t = np.linalg.lstsq(A2, b2, rcond=None)[0]
    return _T(R_H, t[:3])


# ----------------------------------------------------------------------------- result


@dataclasses.dataclass(frozen=True)
class HandEyeResult:
    """The result of ``calibrate_handeye`` (numpy, float64; frames in ``docs/conventions.md``).

    Attributes:
        mode: ``"eye-in-hand"`` or ``"eye-to-hand"``.
        T_hand_eye: (4, 4) H: ``T_flange_cam`` (eye-in-hand) or ``T_base_cam`` (eye-to-hand), m.
        T_anchor_target: (4, 4) G: ``T_base_target`` (eye-in-hand) or ``T_flange_target``.
        camera: the camera with the refined intrinsics; ``rt_cam_ref`` is ``rt_cam_flange``
            (eye-in-hand) or ``rt_cam_base`` (eye-to-hand).
        covariance: (12 + n_free, 12 + n_free) covariance of the local parameters
            ``[dr_H (rad, camera axes), dt_H (m, parent axes), dr_G (rad, target axes),
            dt_G (m, parent axes), free intrinsics (px, unitless)]``: ``sigma_px^2 (J^T J)^-1``.
        sigma_px: per-coordinate residual standard deviation of the fit (px).
        errors: (n_views, n_points, 2) chain-predicted minus observed px at every detected
            point (0 where not detected).
        weight: (n_views, n_points) 1 where a point is used (detected and not an outlier).
        seen: (n_views, n_points) 1 where a point was detected.
        loo_errors: (n_views, n_points, 2) the same errors with each view predicted by a fit
            without it, or None.
        closed_form: {method: chain RMS px with its consensus target pose, or None}.
        closed_form_T: {method: H as nested lists (4 x 4), or None}.
        seed_method: the closed form the refinement started from (``"binjax-linear"``: the
            linear solution of ``M(i) G = H T_cam_target(i)``, when it scored best).
        unobservable: directions the images and poses alone leave free (see ``report``).
        measurements: the extra measurements used ({} if none).
        singular_values: relative singular values of the column-scaled Jacobian at the seed.
        view_names: one name per view used.
        steps, converged: of the last LM solve.
        loss, loss_scale_px, outlier_sigma: the robust loss, its scale and the outlier rule.
        free_intrinsics: (n,) 1 where an intrinsic was refined.
        pose_sigma: the robot pose accuracy used ((deg x3, mm x3)), or None.
        pose_corrections: (n_views, 6) the most probable correction of each robot pose
            (deg, mm; base frame) under ``pose_sigma``, or None.
        q: (n_views, n_points, 2) the observed pixels of the views used (0 where not seen).
        T_base_flange: (n_views, 4, 4) the robot poses of the views used (m).
        p_target: (n_points, 3) the target points (m, target frame).
    """

    mode: str
    T_hand_eye: np.ndarray
    T_anchor_target: np.ndarray
    camera: CameraModel
    covariance: np.ndarray
    sigma_px: float
    errors: np.ndarray
    weight: np.ndarray
    seen: np.ndarray
    loo_errors: np.ndarray | None
    closed_form: dict
    closed_form_T: dict
    seed_method: str
    unobservable: list
    measurements: dict
    singular_values: np.ndarray
    view_names: list
    steps: int
    converged: bool
    loss: str
    loss_scale_px: float
    outlier_sigma: float
    free_intrinsics: np.ndarray
    pose_sigma: tuple | None = None
    pose_corrections: np.ndarray | None = None
    q: np.ndarray | None = None
    T_base_flange: np.ndarray | None = None
    p_target: np.ndarray | None = None

    @property
    def names(self) -> tuple[str, str]:
        """(name of H, name of G), e.g. ``("T_flange_cam", "T_base_target")``."""
        return _FRAMES[self.mode][:2]

    @property
    def n_outliers(self) -> int:
        """Detected points the outlier rule rejected."""
        return int(self.seen.sum() - self.weight.sum())

    def chain_rms_px(self, *, all_points: bool = False) -> float:
        """RMS (OpenCV convention) of the points in use (``all_points``: of every detected one)."""
        w = self.seen if all_points else self.weight
        return float(np.sqrt(((self.errors**2).sum(-1) * w).sum() / max(w.sum(), 1)))

    def loo_rms_px(self) -> float | None:
        """Leave-one-view-out RMS (OpenCV convention) over the points in use, or None."""
        if self.loo_errors is None:
            return None
        w = self.weight
        return float(np.sqrt(((self.loo_errors**2).sum(-1) * w).sum() / max(w.sum(), 1)))

    def sigma(self) -> dict:
        """1-sigma of H and G: rotation (deg, about the child frame's axes) and translation
        (mm, parent frame's axes), and of the free intrinsics."""
        s = np.sqrt(np.maximum(np.diag(self.covariance), 0.0))
        nH, nG = self.names
        out = {
            name: {
                "rotation_deg": np.degrees(s[i : i + 3]).tolist(),
                "translation_mm": (1e3 * s[i + 3 : i + 6]).tolist(),
            }
            for name, i in ((nH, 0), (nG, 6))
        }
        if s.size > 12:
            full = np.zeros(self.free_intrinsics.size)
            full[self.free_intrinsics > 0] = s[12:]
            out["intrinsics"] = full.tolist()
        return out

    def per_view(self) -> list[dict]:
        """Per view: name, chain RMS px, leave-one-out RMS px (if computed), points used."""
        sq = (self.errors**2).sum(-1) * self.weight
        loo = None if self.loo_errors is None else (self.loo_errors**2).sum(-1) * self.weight
        out = []
        for v, name in enumerate(self.view_names):
            n = float(self.weight[v].sum())
            out.append(
                {
                    "name": name,
                    "rms_px": float(np.sqrt(sq[v].sum() / n)) if n else None,
                    "loo_rms_px": None
                    if loo is None or not n
                    else float(np.sqrt(loo[v].sum() / n)),
                    "n_points": int(n),
                }
            )
            if self.pose_corrections is not None:
                out[-1]["pose_correction_deg"] = self.pose_corrections[v, :3].tolist()
                out[-1]["pose_correction_mm"] = self.pose_corrections[v, 3:].tolist()
        return out

    def report(self) -> dict:
        """A JSON-ready summary (the CLI's ``report.json``)."""
        nH, nG = self.names
        loss_rule = {
            "linear": "plain least squares",
            "huber": f"Huber on each point's |error| (px): quadratic below {self.loss_scale_px:.4g}"
            " px, linear above",
            "cauchy": f"Cauchy on each point's |error| (px), scale {self.loss_scale_px:.4g} px",
        }[self.loss]
        return {
            "mode": self.mode,
            nH: self.T_hand_eye.tolist(),
            nG: self.T_anchor_target.tolist(),
            "rms_convention": "OpenCV: sqrt(mean over points of dx^2 + dy^2), px",
            "chain_rms_px": self.chain_rms_px(),
            "chain_rms_px_all_detected": self.chain_rms_px(all_points=True),
            "loo_rms_px": self.loo_rms_px(),
            "sigma_px": self.sigma_px,
            "sigma": {
                **self.sigma(),
                "convention": "1 sigma; rotation about the child frame's axes (deg),"
                " translation along the parent frame's axes (mm)",
            },
            "seed_method": self.seed_method,
            "closed_form": dict(self.closed_form),
            "closed_form_rule": "each method's hand-eye transform with the consensus target"
            " pose (chordal mean of the rotations, mean of the translations of the per-view"
            " estimates); the refinement starts from the lowest chain RMS",
            "unobservable": list(self.unobservable),
            "measurements": dict(self.measurements),
            "camera": {
                "lensmodel": self.camera.lensmodel,
                "imagersize": list(self.camera.imagersize),
                "intrinsics": np.asarray(self.camera.intrinsics).tolist(),
                "intrinsics_refined": bool(self.free_intrinsics.sum() > 0),
                "rt_cam_ref": np.asarray(self.camera.rt_cam_ref).tolist(),
                "ref": _FRAMES[self.mode][2],
            },
            "robot_pose_sigma": None
            if self.pose_sigma is None
            else {"rotation_deg": self.pose_sigma[0], "translation_mm": self.pose_sigma[1]},
            "robust_loss": {"kind": self.loss, "scale_px": self.loss_scale_px, "rule": loss_rule},
            "outliers": {
                "count": self.n_outliers,
                "rule": f"a point is dropped when |error| > {self.outlier_sigma:g} * sigma, with"
                " sigma the per-coordinate RMS of the points in use; refit and repeat until the"
                " set of points in use stops changing",
            },
            "solver": {"steps": self.steps, "converged": self.converged},
            "n_views_used": len(self.view_names),
            "n_points_used": int(self.weight.sum()),
            "per_view": self.per_view(),
        }


# ----------------------------------------------------------------------------- main


def _param_names(mode: str, n_intr: int) -> list[str]:
    nH, nG = _FRAMES[mode][:2]
    names = []
    for T in (nH, nG):
        names += [f"rotation about {a} of {T}" for a in "xyz"]
        names += [f"translation {a} of {T}" for a in "xyz"]
    labels = ["fx", "fy", "cx", "cy"] + [f"distortion {i}" for i in range(n_intr - 4)]
    return names + [f"intrinsic {lab}" for lab in labels]


def _null_directions(J: np.ndarray, rtol: float):
    """(relative singular values, [(direction in parameters, scaled direction)]) of the
    column-scaled Jacobian below ``rtol``."""
    norms = np.linalg.norm(J, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(J / norms, full_matrices=False)
    rel = s / s[0]
    null = [(Vt[i] / norms, Vt[i]) for i in range(len(s)) if rel[i] < rtol]
    return rel, null


def _describe(direction: np.ndarray, scaled: np.ndarray, names: list[str], rel: float) -> dict:
    big = np.flatnonzero(np.abs(scaled) >= 0.2 * np.abs(scaled).max())
    big = big[np.argsort(-np.abs(scaled[big]))]
    d = direction / np.abs(direction[big[0]])
    parts = [names[i] for i in big]
    if len(parts) == 1:
        text = f"{parts[0]} is not constrained"
    elif len(parts) == 2:
        text = f"{parts[0]} trades with {parts[1]}"
    else:
        text = f"{', '.join(parts[:-1])} and {parts[-1]} trade with one another"

    def unit(name):
        return "px" if "intrinsic" in name else "m" if "translation" in name else "rad"

    return {
        "description": text,
        "components": {f"{names[i]} ({unit(names[i])})": float(d[i]) for i in big},
        "relative_singular_value": float(rel),
    }


def calibrate_handeye(
    q: np.ndarray,
    seen: np.ndarray,
    p_target: np.ndarray,
    T_base_flange: np.ndarray,
    *,
    mode: str,
    intrinsics: np.ndarray,
    lensmodel: str,
    imagersize: tuple[int, int],
    intrinsics_covariance: np.ndarray | None = None,
    target_height_m: float | None = None,
    touch_off: tuple | None = None,
    measurement_sigma_m: float = 1e-4,
    pose_sigma: tuple | None = None,
    loss: str = "huber",
    loss_scale_px: float | None = None,
    outlier_sigma: float = 5.0,
    max_rounds: int = 5,
    leave_one_out: bool = True,
    rank_rtol: float = 1e-6,
    view_names: list[str] | None = None,
    max_steps: int = 200,
) -> HandEyeResult:
    """Hand-eye calibration of one camera and a robot, refined in image space.

    SYNOPSIS
        res = calibrate_handeye(q, seen, target.points, T_base_flange, mode="eye-in-hand",
                                intrinsics=cam.intrinsics, lensmodel=cam.lensmodel,
                                imagersize=cam.imagersize)
        res.report()["T_flange_cam"], res.chain_rms_px(), res.loo_rms_px()

    1. Per view the target's pose in the camera (``cv2.solvePnP`` with the given intrinsics).
    2. Seeds: every OpenCV closed form (``handeye_closed_forms``) and binjax's linear
       solution of ``M(i) G = H T_cam_target(i)``; each H with its consensus target pose
       (``consensus_pose`` of ``M(i)^-1 H T_cam_target(i)``) is scored by its chain RMS
       (every point re-predicted through the chain with the one target pose); the lowest
       starts the refinement.
    3. Observability: the Jacobian at the seed, columns scaled to unit norm; directions whose
       relative singular value is below ``rank_rtol`` are unobservable from images and poses
       alone (planar / SCARA motion: rotations about one axis leave the translation along it
       free). Unless ``target_height_m`` or ``touch_off`` resolves every one of them, an
       InputError names them and the measurement to supply.
    4. ``optimistix.LevenbergMarquardt`` (dense) over H and G (12 parameters), plus the
       intrinsics when ``intrinsics_covariance`` is given, minimising the robust
       reprojection error of every point, the measurements and priors as extra rows.
       Robust loss: applied per point to |error| (px) as a sqrt-weighted residual, scale
       ``loss_scale_px`` or by default 3 sigma (sigma: the per-coordinate residual sigma of
       the previous round; the seed's robust sigma, 1.4826 MAD, at first). Outliers: a point
       with |error| > ``outlier_sigma`` sigma is dropped (it may come back). The solve is
       repeated until the points in use and sigma (within 5 %) are stable, at most
       ``max_rounds`` solves.
       With ``pose_sigma`` (the robot's pose accuracy) the robot poses are uncertain too:
       errors-in-variables, marginalised (generalised least squares): view v's errors are
       whitened by ``Sigma_v = sigma^2 I + J_v Lambda J_v^T`` (J_v: d pixels / d pose of
       view v, Lambda = diag(pose_sigma^2)), refreshed each round at the current estimate;
       the robust loss then acts as fixed per-round IRLS weights on the pose-corrected
       errors. This is the first-order equivalent of estimating a correction of every pose
       with that Gaussian prior, at the cost of 12 parameters instead of 12 + 6 n_views.
    5. Covariance ``sigma^2 (J^T J)^-1`` at the optimum (every row, priors included, has
       variance sigma^2; sigma^2 = sum of squared rows / (pixel and measurement rows - 12)).
       Leave-one-view-out: each view is predicted through its measured pose by a refit
       without it, warm-started from the optimum.

    Args:
        q: (n_views, n_points, 2) observed pixels (any value where not seen).
        seen: (n_views, n_points) 1 where the point was detected.
        p_target: (n_points, 3) target points (m, target frame).
        T_base_flange: (n_views, 4, 4) the robot's flange pose per view (m).
        mode: ``"eye-in-hand"`` (camera on the flange, target fixed in the base frame) or
            ``"eye-to-hand"`` (camera fixed in the base frame, target on the flange).
        intrinsics: ``[fx, fy, cx, cy, *distortion]`` (px, unitless) of the camera.
        lensmodel: its lens model; imagersize: (width, height) px.
        intrinsics_covariance: (n, n) covariance of ``intrinsics`` from their own
            calibration; when given the intrinsics are refined with this Gaussian prior
            (entries with zero variance stay fixed). Default: intrinsics held fixed.
        target_height_m: eye-in-hand: z of the target origin in the base frame (m);
            eye-to-hand: z of the target origin in the flange frame (m).
        touch_off: ``(p_target, p_anchor)``: a target point (target frame, m) and its
            measured position in the base frame (eye-in-hand) or flange frame (eye-to-hand).
        measurement_sigma_m: the standard deviation of those measurements (m).
        pose_sigma: ``(deg, mm)``: the robot's pose error (1 sigma) of the rotation about,
            and the translation along, each base-frame axis: two numbers, or two 3-vectors
            (x, y, z; e.g. ``((0, 0, 0.02), 0.2)`` for a SCARA, whose poses only err about
            z). Default None: the robot poses are taken as exact.
        loss: ``"huber"``, ``"cauchy"`` or ``"linear"``.
        loss_scale_px: the robust loss's scale (px of |error|); default 3 sigma.
        outlier_sigma: the outlier threshold in sigmas (``inf`` disables).
        max_rounds: most (solve, re-weight) rounds.
        leave_one_out: compute the leave-one-view-out errors.
        rank_rtol: relative singular value below which a direction is unobservable.
        view_names: a name per view for reports.
        max_steps: most LM steps per solve.

    Returns:
        HandEyeResult (its ``report()`` is the CLI's report.json).

    Raises:
        InputError: bad shapes or poses, fewer than 3 usable views, or motion that leaves
            a direction unobservable without the measurement that fixes it.
    """
    mode = _check_mode(mode)
    lensmodel = check_lensmodel(lensmodel)
    if loss not in _LOSSES:
        raise InputError(f"loss {loss!r}: choose one of {', '.join(_LOSSES)}")
    q = np.asarray(q, dtype=np.float64)
    seen = (np.asarray(seen) > 0).astype(np.float64)
    p_target = np.asarray(p_target, dtype=np.float64)
    intrinsics = np.asarray(intrinsics, dtype=np.float64)
    n_intr = num_intrinsics(lensmodel)
    if seen.ndim != 2:
        raise InputError(f"seen must be (n_views, n_points), got shape {seen.shape}")
    n_views, n_points = seen.shape
    if q.shape != (n_views, n_points, 2) or p_target.shape != (n_points, 3):
        raise InputError(
            f"shapes do not agree: q {q.shape}, seen {seen.shape}, p_target {p_target.shape}"
        )
    if intrinsics.shape != (n_intr,):
        raise InputError(f"{lensmodel} takes {n_intr} intrinsics, got {intrinsics.shape}")
    T_base_flange = _check_robot_poses(T_base_flange)
    if len(T_base_flange) != n_views:
        raise InputError(
            f"{len(T_base_flange)} robot poses for {n_views} views: give one pose per image"
        )
    view_names = list(view_names or [f"view{v}" for v in range(n_views)])
    if len(view_names) != n_views:
        raise InputError(f"{len(view_names)} view names for {n_views} views")
    usable = seen.sum(axis=1) >= MIN_POINTS_PER_HANDEYE_VIEW
    if usable.sum() < MIN_HANDEYE_VIEWS:
        raise InputError(
            f"only {int(usable.sum())} usable views (need at least {MIN_HANDEYE_VIEWS}, each"
            f" with >= {MIN_POINTS_PER_HANDEYE_VIEW} target points); capture more robot poses"
        )
    keep = np.flatnonzero(usable)
    q, seen, T_base_flange = q[keep], seen[keep], T_base_flange[keep]
    view_names = [view_names[v] for v in keep]
    n_views = len(keep)
    q = np.where(seen[..., None] > 0, q, 0.0)
    M = _middle(T_base_flange, mode)

    # -- seeds
    B = _pnp(q, seen, p_target, intrinsics, lensmodel)
    Hs = handeye_closed_forms(T_base_flange, B, mode=mode)
    jM, jq, jp = (jnp.asarray(x) for x in (M, q, p_target))

    def chain(H, G, intr):
        e = _chain_errors(jnp.asarray(H), jnp.asarray(G), jM, jnp.asarray(intr), jq, jp,
                          lensmodel=lensmodel)  # fmt: skip
        return np.asarray(e) * seen[..., None]

    def rms(e):
        return float(np.sqrt((e**2).sum() / seen.sum()))

    closed, cands = {}, {}
    for name, H in Hs.items():
        r = None
        if H is not None:
            G = consensus_pose(_inv(M) @ H @ B)
            r = rms(chain(H, G, intrinsics))
            if np.isfinite(r):
                cands[name] = (r, H, G)
        closed[name] = r if r is not None and np.isfinite(r) else None
    H_lin = _linear_chain_seed(M, B)
    G_lin = consensus_pose(_inv(M) @ H_lin @ B)
    r_lin = rms(chain(H_lin, G_lin, intrinsics))
    if np.isfinite(r_lin):
        cands["binjax-linear"] = (r_lin, H_lin, G_lin)
    if not cands:
        raise InputError("no closed form gave a finite hand-eye transform; check the poses")
    seed_method = min(cands, key=lambda k: cands[k][0])
    _, H0, G0 = cands[seed_method]

    # -- problem data
    free = np.zeros(n_intr)
    kscale = np.ones(n_intr)
    kW = np.eye(n_intr)
    if intrinsics_covariance is not None:
        cov = np.asarray(intrinsics_covariance, dtype=np.float64)
        if cov.shape != (n_intr, n_intr) or not np.all(np.isfinite(cov)):
            raise InputError(f"intrinsics_covariance must be finite ({n_intr}, {n_intr})")
        var = np.diag(cov)
        free = (var > 0).astype(np.float64)
        f = free > 0
        kscale[f] = np.sqrt(var[f])
        C = cov[np.ix_(f, f)] / np.outer(kscale[f], kscale[f])
        L = np.linalg.cholesky(C + 1e-10 * np.eye(int(f.sum())))
        kW[np.ix_(f, f)] = np.linalg.inv(L)
    measurements = {}
    h_on, h_val = 0.0, 0.0
    if target_height_m is not None:
        h_on, h_val = 1.0, float(target_height_m)
        measurements["target_height_m"] = h_val
    t_on, t_pt, t_world = 0.0, np.zeros(3), np.zeros(3)
    if touch_off is not None:
        try:
            t_pt, t_world = (np.asarray(x, dtype=np.float64).reshape(3) for x in touch_off)
        except (TypeError, ValueError) as e:
            raise InputError("touch_off must be (p_target (3,), p_anchor (3,)) in metres") from e
        t_on = 1.0
        measurements["touch_off"] = {"p_target_m": t_pt.tolist(), "p_anchor_m": t_world.tolist()}
    if measurements:
        measurements["sigma_m"] = float(measurement_sigma_m)
        measurements["frame"] = _FRAMES[mode][3]
    n_meas = int(h_on) + 3 * int(t_on)
    eiv = pose_sigma is not None
    if eiv:
        try:
            sr, st = (np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)) for x in pose_sigma)
        except (TypeError, ValueError) as e:
            raise InputError(f"pose_sigma must be (deg, mm), got {pose_sigma!r}") from e
        if not (np.all(sr >= 0) and np.all(st >= 0) and (sr.sum() + st.sum()) > 0):
            raise InputError(f"pose_sigma must be non-negative (deg, mm), got {pose_sigma!r}")
        # a zero sigma (an axis that does not err) is kept just positive for the inverses
        pose_sig = np.maximum(np.r_[np.radians(sr), 1e-3 * st], 1e-12)
        pose_sigma = (sr.tolist(), st.tolist())
    else:
        pose_sig = np.ones(6)
    sig0 = 1.4826 * np.median(np.abs(chain(H0, G0, intrinsics)[seen > 0])) + 1e-9
    d = {
        "R_H0": H0[:3, :3], "t_H0": H0[:3, 3], "R_G0": G0[:3, :3], "t_G0": G0[:3, 3],
        "A": T_base_flange, "M": M, "inhand": np.float64(mode == "eye-in-hand"),
        "q": q, "w": seen, "p": p_target,
        "intr0": intrinsics, "kscale": kscale, "kfree": free, "kW": kW, "koff": np.zeros(n_intr),
        "prior_px": np.float64(sig0), "loss_code": np.int32(_LOSSES[loss]),
        "loss_c": np.float64(loss_scale_px if loss_scale_px else 3.0 * sig0),
        "h_on": np.float64(h_on), "h_val": np.float64(h_val),
        "h_sig": np.float64(measurement_sigma_m),
        "t_on": np.float64(t_on), "t_pt": t_pt, "t_world": t_world,
        "t_sig": np.float64(measurement_sigma_m), "pose_sig": pose_sig,
    }  # fmt: skip
    d = {k: jnp.asarray(v) for k, v in d.items()}
    n_core = 12 + (n_intr if free.any() else 0)  # the intrinsics are in y only when free
    y0 = jnp.zeros(n_core)
    names = _param_names(mode, n_intr)

    # -- observability from the problem's own Jacobian
    bare = {**d, "h_on": jnp.float64(0.0), "t_on": jnp.float64(0.0)}
    J = np.asarray(_jacobian(y0, bare, lensmodel))
    rel, null = _null_directions(J, rank_rtol)
    unobservable = [
        _describe(v, vs, names, r) for (v, vs), r in zip(null, rel[rel < rank_rtol], strict=True)
    ]
    if null:
        J2 = np.asarray(_jacobian(y0, d, lensmodel))
        _, still = _null_directions(J2, rank_rtol)
        if still:
            what = "; ".join(_describe(v, vs, names, 0.0)["description"] for v, vs in still)
            if measurements:
                raise InputError(
                    f"the robot's motion leaves {what} unobservable even with the measurement"
                    " given; move the robot about more than one rotation axis or "
                    + _MEASUREMENT_HELP[mode]
                )
            raise InputError(
                f"the robot's motion leaves {what} unobservable (all rotations about one axis:"
                " planar / SCARA motion); " + _MEASUREMENT_HELP[mode]
            )
        for u in unobservable:
            u["resolved_by"] = [k for k in ("target_height_m", "touch_off") if k in measurements]

    # -- solve, re-weight, repeat
    def recentre(d, y):
        R_H, t_H, R_G, t_G, intr, _, _ = (np.asarray(x) for x in _unpack(y, d))
        dk = np.asarray(d["kfree"] * y[12:]) if n_core > 12 else np.zeros(n_intr)
        return {
            **d,
            "R_H0": jnp.asarray(R_H), "t_H0": jnp.asarray(t_H),
            "R_G0": jnp.asarray(R_G), "t_G0": jnp.asarray(t_G),
            "intr0": jnp.asarray(intr), "koff": d["koff"] + jnp.asarray(dk),
        }  # fmt: skip

    def with_whitening(d, rw):
        if not eiv:
            return d
        Jp = _pose_jacobian_jit(y0, d, lensmodel=lensmodel)
        Wv = _whitening_jit(Jp, d["w"], d["prior_px"], d["pose_sig"])
        return {**d, "Wv": Wv, "rw": jnp.asarray(rw)}

    def corrected(d):
        """Errors with each view's most probable pose correction applied (GLS), and those
        corrections (n_views, 6: rad, m)."""
        e = np.asarray(_fit_errors_jit(y0, d, lensmodel=lensmodel)) * seen[..., None]
        if not eiv:
            return e, None
        Jp = np.asarray(_pose_jacobian_jit(y0, d, lensmodel=lensmodel))
        Jw = (Jp * np.asarray(d["w"])[:, :, None, None]).reshape(n_views, -1, 6)
        ew = (e * np.asarray(d["w"])[..., None]).reshape(n_views, -1)
        s2 = float(d["prior_px"]) ** 2
        lam = np.diag(1.0 / pose_sig**2)
        A = np.einsum("nik,nil->nkl", Jw, Jw) / s2 + lam
        dp = -np.linalg.solve(A, np.einsum("nik,ni->nk", Jw, ew)[..., None] / s2)[..., 0]
        return e + np.einsum("npck,nk->npc", Jp, dp), dp

    weight = seen
    rw = np.ones(seen.shape)  # IRLS robust weights (uncertain poses only)
    for _ in range(max(1, max_rounds)):
        d = with_whitening(d, rw)
        y, steps, converged = _solve(d, y0, lensmodel=lensmodel, max_steps=max_steps)
        d = recentre(d, y)
        r = np.asarray(_residuals_jit(y0, with_whitening(d, rw), lensmodel=lensmodel))
        sigma = float(np.sqrt((r**2).sum() / max(2.0 * weight.sum() + n_meas - 12, 1.0)))
        e_c, _ = corrected(d)
        e2 = (e_c**2).sum(-1)
        new_weight = seen * (e2 <= (outlier_sigma * sigma) ** 2)
        stable = np.array_equal(new_weight, weight) and abs(sigma / float(d["prior_px"]) - 1) < 0.05
        d = {**d, "prior_px": jnp.float64(sigma), "w": jnp.asarray(new_weight)}
        if not loss_scale_px:
            d["loss_c"] = jnp.float64(3.0 * sigma)
        new_rw = _irls_weights(e_c, _LOSSES[loss], float(d["loss_c"]))
        stable = stable and np.abs(new_rw - rw).max() < 0.05
        weight, rw = new_weight, new_rw
        if stable:
            break

    # -- covariance at the optimum: every row has variance sigma^2
    d = with_whitening(d, rw)
    r = np.asarray(_residuals_jit(y0, d, lensmodel=lensmodel))
    sigma2 = float((r**2).sum() / max(2.0 * weight.sum() + n_meas - 12, 1.0))
    J = np.asarray(_jacobian(y0, d, lensmodel))
    cols = np.r_[np.ones(12, bool), free > 0] if n_core > 12 else np.ones(12, bool)
    Jf = J[:, cols]
    cov = sigma2 * np.linalg.pinv(Jf.T @ Jf)
    scale = np.r_[np.ones(12), kscale[free > 0]]
    cov = cov * np.outer(scale, scale)

    H = _T(np.asarray(d["R_H0"]), np.asarray(d["t_H0"]))
    G = _T(np.asarray(d["R_G0"]), np.asarray(d["t_G0"]))
    errors = chain(H, G, np.asarray(d["intr0"]))
    loo = None
    if leave_one_out:
        loo = _leave_one_out(d, y0, lensmodel, max_steps) * seen[..., None]
    corrections = None
    if eiv:
        _, dp = corrected(d)
        corrections = np.c_[np.degrees(dp[:, :3]), 1e3 * dp[:, 3:]]
    rt_cam_ref = np.r_[cv2.Rodrigues(H[:3, :3].T)[0].ravel(), -H[:3, :3].T @ H[:3, 3]]
    camera = CameraModel(lensmodel, np.asarray(d["intr0"]), imagersize, rt_cam_ref)
    return HandEyeResult(
        mode=mode,
        T_hand_eye=H,
        T_anchor_target=G,
        camera=camera,
        covariance=cov,
        sigma_px=float(np.sqrt(sigma2)),
        errors=errors,
        weight=np.asarray(weight),
        seen=seen,
        loo_errors=loo,
        closed_form=closed,
        closed_form_T={k: (None if v is None else v.tolist()) for k, v in Hs.items()},
        seed_method=seed_method,
        unobservable=unobservable,
        measurements=measurements,
        singular_values=rel,
        view_names=view_names,
        steps=int(steps),
        converged=bool(converged),
        loss=loss,
        loss_scale_px=float(d["loss_c"]),
        outlier_sigma=float(outlier_sigma),
        free_intrinsics=free,
        pose_sigma=pose_sigma,
        pose_corrections=corrections,
        q=q,
        T_base_flange=T_base_flange,
        p_target=p_target,
    )
