"""Hand-eye frames and names, numpy rigid-transform helpers and the robot-pose checks.

The chain (``docs/conventions.md``: ``T_a_b`` maps b to a), for view i with the robot at
``T_base_flange(i)``:

    eye-in-hand:  T_cam0_target(i) = T_flange_cam0^-1 . T_flange_base(i) . T_base_target
    eye-to-hand:  T_cam0_target(i) = T_base_cam0^-1   . T_base_flange(i) . T_flange_target

Both read ``T_cam0_target(i) = H^-1 . M(i) . G``: ``H`` is the hand-eye transform
(``T_flange_cam0`` or ``T_base_cam0``), ``G`` the target's pose in its anchor frame
(``T_base_target`` or ``T_flange_target``) and ``M(i)`` the robot pose that joins them
(``T_flange_base(i)`` or ``T_base_flange(i)``).
"""

from typing import NamedTuple

import numpy as np

from ..camera import num_intrinsics
from ..errors import InputError

HANDEYE_MODES = ("eye-in-hand", "eye-to-hand")
MIN_HANDEYE_VIEWS = 3
MIN_POINTS_PER_HANDEYE_VIEW = 4  # a single AprilTag gives its 4 corners

# the frames of H and G per mode: (H name, G name, H parent, G parent); the names are the
# keys of report.json (docs/conventions.md, "Transform names")
_FRAMES = {
    "eye-in-hand": ("T_flange_cam0", "T_base_target", "flange", "base"),
    "eye-to-hand": ("T_base_cam0", "T_flange_target", "base", "flange"),
}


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


def _middle(T_base_flange: np.ndarray, mode: str) -> np.ndarray:
    """M(i) of ``T_cam0_target(i) = H^-1 M(i) G``: T_flange_base(i) or T_base_flange(i)."""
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


class _Capture(NamedTuple):
    """The validated views in use (numpy float64; views with too few points dropped)."""

    q: np.ndarray  # (n_views, n_points, 2) px, 0 where not seen
    seen: np.ndarray  # (n_views, n_points) 1 where detected
    p_target: np.ndarray  # (n_points, 3) m, target frame
    T_base_flange: np.ndarray  # (n_views, 4, 4) m, exactly rigid
    M: np.ndarray  # (n_views, 4, 4) the middle transforms M(i) of the chain
    intrinsics: np.ndarray  # (n_intrinsics,) as given
    view_names: list[str]


def _check_capture(
    q, seen, p_target, T_base_flange, intrinsics, *, mode: str, lensmodel: str, view_names
) -> _Capture:
    """Shapes, robot poses and view names checked; the views with enough points kept."""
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
    q = np.where(seen[..., None] > 0, q, 0.0)
    return _Capture(
        q=q,
        seen=seen,
        p_target=p_target,
        T_base_flange=T_base_flange,
        M=_middle(T_base_flange, mode),
        intrinsics=intrinsics,
        view_names=[view_names[v] for v in keep],
    )
