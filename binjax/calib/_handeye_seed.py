"""Hand-eye seeds: per-view PnP, OpenCV's closed forms, binjax's linear solution, the choice.

Every seed is an H (``T_flange_cam0`` or ``T_base_cam0``, see ``_handeye_frames``) with its
consensus target pose G; each is scored by its chain RMS (every point re-predicted through
``H^-1 M(i) G`` with the one G) and the lowest starts the refinement.
"""

from typing import NamedTuple

import cv2
import jax.numpy as jnp
import numpy as np

from ..camera import unproject
from ..errors import InputError
from ._handeye_chain import _view_errors
from ._handeye_frames import _T, _Capture, _check_mode, _inv, _middle, _nearest_rotation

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
_LINEAR = "binjax-linear"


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


def _pnp(q, seen, p_target, intrinsics, lensmodel) -> np.ndarray:
    """(n_views, 4, 4) T_cam0_target per view from the fixed intrinsics (OpenCV solvePnP)."""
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
        T_cam_target: (n_views, 4, 4) target poses in camera 0 (m), e.g. from solvePnP.
        mode: ``"eye-in-hand"`` (H = T_flange_cam0) or ``"eye-to-hand"`` (H = T_base_cam0).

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


class _Seed(NamedTuple):
    """The closed forms' scores and the seed the refinement starts from."""

    closed_form_T: dict  # {OpenCV method: (4, 4) H or None}
    closed_form: dict  # {OpenCV method: chain RMS px with its consensus G, or None}
    method: str  # the lowest chain RMS: an OpenCV method or "binjax-linear"
    H: np.ndarray  # (4, 4)
    G: np.ndarray  # (4, 4)


def _choose_seed(cap: _Capture, *, mode: str, lensmodel: str) -> _Seed:
    """Score every closed form and the linear solution by chain RMS; keep the lowest.

    Raises:
        InputError: when no method gives a finite hand-eye transform.
    """
    B = _pnp(cap.q, cap.seen, cap.p_target, cap.intrinsics, lensmodel)
    Hs = handeye_closed_forms(cap.T_base_flange, B, mode=mode)

    def rms(H, G):
        e = _view_errors(cap, H, G, cap.intrinsics, lensmodel)
        return float(np.sqrt((e**2).sum() / cap.seen.sum()))

    closed, cands = {}, {}
    for name, H in Hs.items():
        r = None
        if H is not None:
            G = consensus_pose(_inv(cap.M) @ H @ B)
            r = rms(H, G)
            if np.isfinite(r):
                cands[name] = (r, H, G)
        closed[name] = r if r is not None and np.isfinite(r) else None
    H_lin = _linear_chain_seed(cap.M, B)
    G_lin = consensus_pose(_inv(cap.M) @ H_lin @ B)
    r_lin = rms(H_lin, G_lin)
    if np.isfinite(r_lin):
        cands[_LINEAR] = (r_lin, H_lin, G_lin)
    if not cands:
        raise InputError("no closed form gave a finite hand-eye transform; check the poses")
    method = min(cands, key=lambda k: cands[k][0])
    _, H0, G0 = cands[method]
    return _Seed(closed_form_T=Hs, closed_form=closed, method=method, H=H0, G=G0)
