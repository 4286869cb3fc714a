"""The pick success rule (Hema et al.'s pick runs): numpy only, one place for every user.

The experiments, ``binjax.pick``, the export self-test and the robot simulator all judge a
pick with ``judge_pick``: the 18 mm suction cup's footprint, dropped vertically, lands on one
object's top face everywhere, and the pick point's height is within 2 mm of that face.
``judge_suction`` is its generalisation to tilted faces and tilted approaches (paper 002's
picks along the fitted plane's normal): it equals ``judge_pick`` for a vertical approach onto
horizontal top faces.
"""

import math

import numpy as np

from ..errors import InputError

CUP_RADIUS_M = 0.009
Z_TOL_M = 0.002
CUP_MAX_TILT_RAD = math.radians(30.0)


def _ray_hits(T: np.ndarray, size: np.ndarray, o: np.ndarray, d: np.ndarray):
    """Rays ``o + t d`` (origins (n, 3), one direction (3,), base frame, m) against boxes ``T``
    (k, 4, 4) of full side lengths ``size`` (k, 3): the first box hit (index, -1 none), the
    ray parameter there and the face entered (0..5 = +x, -x, +y, -y, +z, -z)."""
    half = 0.5 * size
    n = o.shape[0]
    best_t, best_k, best_f = np.full(n, np.inf), np.full(n, -1), np.full(n, -1)
    for k in range(T.shape[0]):
        R, t = T[k, :3, :3], T[k, :3, 3]
        ok_, dk = (o - t) @ R, R.T @ d
        inv = 1.0 / np.where(np.abs(dk) < 1e-15, 1e-15, dk)
        t1, t2 = (-half[k] - ok_) * inv, (half[k] - ok_) * inv
        tmin = np.minimum(t1, t2)
        tn, tf = tmin.max(-1), np.maximum(t1, t2).min(-1)
        hit = (tn <= tf) & (tf > 0)
        ax = tmin.argmax(-1)
        face = 2 * ax + (dk[ax] >= 0)  # entering against +axis: the +axis face (even code)
        better = hit & (tn < best_t)
        best_t = np.where(better, tn, best_t)
        best_k = np.where(better, k, best_k)
        best_f = np.where(better, face, best_f)
    return best_k, best_t, best_f


def _drop_hits(T: np.ndarray, size: np.ndarray, xy: np.ndarray):
    """Vertical rays down through base-frame points ``xy`` (m, n) against boxes ``T``
    (k, 4, 4) of full side lengths ``size`` (k, 3): the first box hit (index, -1 none), its
    height there (m, base z) and the face entered (0..5 = +x, -x, +y, -y, +z, -z)."""
    o = np.column_stack([xy, np.full(xy.shape[0], 10.0)])
    ks, ts, faces = _ray_hits(T, size, o, np.array([0.0, 0.0, -1.0]))
    return ks, np.where(ks >= 0, 10.0 - ts, -np.inf), faces


def _facing_code(R: np.ndarray, direction: np.ndarray) -> int:
    """The face (0..5) of a box with rotation ``R`` whose outward normal is closest to the
    unit ``direction`` (base frame)."""
    c = R.T @ direction
    axis = int(np.argmax(np.abs(c)))
    return 2 * axis + (0 if c[axis] >= 0 else 1)


def _top_face_code(R: np.ndarray) -> int:
    """The face (0..5) of a box with rotation ``R`` whose outward normal points most up."""
    return _facing_code(R, np.array([0.0, 0.0, 1.0]))


def judge_pick(
    T_base_obj: np.ndarray,
    size_m: np.ndarray,
    p_base: np.ndarray,
    *,
    cup_diameter_m: float = 2 * CUP_RADIUS_M,
    z_tolerance_m: float = Z_TOL_M,
) -> tuple[str, int, float]:
    """The Hema pick-run success rule (the one rule: the experiments and the robot simulator).

    The suction cup's footprint is a horizontal disc of ``cup_diameter_m`` about the pick
    point's (x, y); its centre and 16 rim points are dropped vertically onto the boxes. The
    pick succeeds when every one of them meets, first from above, the top face (the face whose
    normal points most up) of one and the same box, and the pick point's height is within
    ``z_tolerance_m`` of that face under the centre (bellows tolerance).

    Args:
        T_base_obj: (k, 4, 4) box poses (box centre, m, base frame z up).
        size_m: (k, 3) full side lengths along the box axes (m).
        p_base: (3,) the pick point (m, base frame).

    Returns:
        (outcome, k, z_error_m): outcome ``"picked"``, ``"off_face"`` or ``"z_error"``; k the
        box under the cup's centre (-1 none); z_error_m the pick height minus the face height
        under the centre (NaN when no box is there). float64 numpy.
    """
    T = np.asarray(T_base_obj, np.float64).reshape(-1, 4, 4)
    size = np.asarray(size_m, np.float64).reshape(-1, 3)
    p = np.asarray(p_base, np.float64)
    r = 0.5 * cup_diameter_m
    a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    xy = p[:2] + np.vstack([[0.0, 0.0], r * np.column_stack([np.cos(a), np.sin(a)])])
    ks, hs, faces = _drop_hits(T, size, xy)
    k = int(ks[0])
    if k < 0:
        return "off_face", -1, math.nan
    dz = float(p[2] - hs[0])
    if not (np.all(ks == k) and np.all(faces == _top_face_code(T[k, :3, :3]))):
        return "off_face", k, dz
    if abs(dz) > z_tolerance_m:
        return "z_error", k, dz
    return "picked", k, dz


def judge_suction(
    T_base_obj: np.ndarray,
    size_m: np.ndarray,
    T_base_tool: np.ndarray,
    *,
    cup_diameter_m: float = 2 * CUP_RADIUS_M,
    z_tolerance_m: float = Z_TOL_M,
    max_tilt_rad: float = CUP_MAX_TILT_RAD,
) -> tuple[str, int, float, float]:
    """The suction success rule for any approach direction and tilted faces (paper 002).

    The cup approaches along the tool's z axis ``a = T_base_tool[:3, 2]`` (pick poses have
    z against the estimated face normal, ``binjax.pick.pick_pose``). Its footprint is the
    disc of ``cup_diameter_m`` about the pick point ``p = T_base_tool[:3, 3]``, perpendicular
    to ``a``; its centre and 16 rim points (spanned by base x projected off ``a``, or base y
    when ``a`` is along x, and ``(-a) x`` that) are projected along ``a`` onto the boxes
    (rays from 10 m behind the disc). The pick succeeds when

    1. every ray meets first the same face of the same box (the rim lies inside that face's
       rectangle), and that face is the box's face whose outward normal ``n_f`` is closest
       to ``-a`` (else ``"off_face"``);
    2. the tilt between the cup axis and the face, ``acos(-a . n_f)``, is at most
       ``max_tilt_rad`` (default 30 deg, a bellows cup's usual allowance; else ``"tilted"``);
    3. the height error along the face normal, ``n_f . (p - hit)`` with ``hit`` the centre
       ray's point on the face, is within ``z_tolerance_m`` (the bellows stroke, 2 mm; else
       ``"z_error"``).

    With ``a`` straight down and horizontal top faces this is ``judge_pick`` (same rim
    points, same first hits, same ``z_error_m``), and the tilt is 0.

    Args:
        T_base_obj: (k, 4, 4) box poses (box centre, m, base frame).
        size_m: (k, 3) full side lengths along the box axes (m).
        T_base_tool: (4, 4) the pick pose (m, base frame; z the approach direction).
        cup_diameter_m, z_tolerance_m, max_tilt_rad: the cup (m, m, rad).

    Returns:
        (outcome, k, z_error_m, tilt_rad): outcome ``"picked"``, ``"off_face"``,
        ``"tilted"`` or ``"z_error"``; k the box under the cup's centre (-1 none); the height
        error (m) and the tilt (rad), NaN when no box is there. float64 numpy.

    Raises:
        InputError: non-finite or mis-shaped boxes or pose, a zero approach axis.
    """
    T = np.asarray(T_base_obj, np.float64).reshape(-1, 4, 4)
    size = np.asarray(size_m, np.float64).reshape(-1, 3)
    Tt = np.asarray(T_base_tool, np.float64)
    if T.shape[0] != size.shape[0] or Tt.shape != (4, 4):
        raise InputError(
            f"need (k, 4, 4) boxes with (k, 3) sizes and a (4, 4) tool pose, got"
            f" {T.shape}, {size.shape}, {Tt.shape}"
        )
    if not (np.all(np.isfinite(T)) and np.all(np.isfinite(size)) and np.all(np.isfinite(Tt))):
        raise InputError("judge_suction: boxes, sizes and the tool pose must be finite (no NaN)")
    a = Tt[:3, 2]
    if np.linalg.norm(a) < 1e-12:
        raise InputError("judge_suction: the tool pose has a zero z axis (no approach direction)")
    a = a / np.linalg.norm(a)
    p = Tt[:3, 3]
    n_est = -a
    u = np.array([1.0, 0.0, 0.0]) - a[0] * a
    if np.linalg.norm(u) < 1e-9:
        u = np.array([0.0, 1.0, 0.0]) - a[1] * a
    u /= np.linalg.norm(u)
    v = np.cross(n_est, u)
    r = 0.5 * cup_diameter_m
    ang = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    disc = np.vstack([p, p + r * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)])
    o = disc - 10.0 * a
    ks, ts, faces = _ray_hits(T, size, o, a)
    k = int(ks[0])
    if k < 0:
        return "off_face", -1, math.nan, math.nan
    R = T[k, :3, :3]
    f = int(faces[0])
    n_f = (1.0 if f % 2 == 0 else -1.0) * R[:, f // 2]
    hit = o[0] + ts[0] * a
    dz = float(n_f @ (p - hit))
    tilt = float(math.acos(min(1.0, max(-1.0, float(n_est @ n_f)))))
    if not (np.all(ks == k) and np.all(faces == _facing_code(R, n_est))):
        return "off_face", k, dz, tilt
    if tilt > max_tilt_rad:
        return "tilted", k, dz, tilt
    if abs(dz) > z_tolerance_m:
        return "z_error", k, dz, tilt
    return "picked", k, dz, tilt


def check_pick(objects: list[dict], T_base_tool: np.ndarray) -> tuple[bool, dict]:
    """Judge one pick against a frame's objects: ``judge_pick`` (18 mm cup, 2 mm) for a
    vertical pick (tool z within 1e-6 rad of straight down), ``judge_suction`` (the same cup,
    any approach, 30 deg tilt allowance) for a tilted one.

    Args:
        objects: dicts with ``T_base_obj`` ((4, 4), m, box centre) and ``size_m`` ((3,), m);
            optional ``id``.
        T_base_tool: (4, 4) the pick pose (m), base frame.

    Returns:
        (success, detail) where detail has ``object`` (id or index, or None), ``z_err_m``,
        ``outcome``.
    """
    if not objects:
        return False, {"object": None, "z_err_m": None, "outcome": "off_face"}
    T = np.stack([np.asarray(o["T_base_obj"], float) for o in objects])
    size = np.stack([np.asarray(o["size_m"], float) for o in objects])
    Tt = np.asarray(T_base_tool, float)
    if Tt[2, 2] <= -math.cos(1e-6):
        outcome, k, dz = judge_pick(T, size, Tt[:3, 3])
    else:
        outcome, k, dz, _ = judge_suction(T, size, Tt)
    obj = None if k < 0 else objects[k].get("id", k)
    z = None if math.isnan(dz) else dz
    return outcome == "picked", {"object": obj, "z_err_m": z, "outcome": outcome}
