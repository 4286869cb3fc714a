"""The pick success rule (Hema et al.'s pick runs): numpy only, one place for every user.

The experiments, ``binjax.pick``, the export self-test and the robot simulator all judge a
pick with ``judge_pick``: the 18 mm suction cup's footprint, dropped vertically, lands on one
object's top face everywhere, and the pick point's height is within 2 mm of that face.
"""

import math

import numpy as np

CUP_RADIUS_M = 0.009
Z_TOL_M = 0.002


def _drop_hits(T: np.ndarray, size: np.ndarray, xy: np.ndarray):
    """Vertical rays down through base-frame points ``xy`` (m, n) against boxes ``T``
    (k, 4, 4) of full side lengths ``size`` (k, 3): the first box hit (index, -1 none), its
    height there (m, base z) and the face entered (0..5 = +x, -x, +y, -y, +z, -z)."""
    half = 0.5 * size
    n = xy.shape[0]
    best_h, best_k, best_f = np.full(n, -np.inf), np.full(n, -1), np.full(n, -1)
    o = np.column_stack([xy, np.full(n, 10.0)])
    d = np.array([0.0, 0.0, -1.0])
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
        better = hit & (10.0 - tn > best_h)
        best_h = np.where(better, 10.0 - tn, best_h)
        best_k = np.where(better, k, best_k)
        best_f = np.where(better, face, best_f)
    return best_k, best_h, best_f


def _top_face_code(R: np.ndarray) -> int:
    """The face (0..5) of a box with rotation ``R`` whose outward normal points most up."""
    axis = int(np.argmax(np.abs(R[2])))
    return 2 * axis + (0 if R[2, axis] >= 0 else 1)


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


def check_pick(objects: list[dict], T_base_tool: np.ndarray) -> tuple[bool, dict]:
    """Apply ``judge_pick`` (18 mm cup, 2 mm) to one pick against a frame's objects.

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
    outcome, k, dz = judge_pick(T, size, np.asarray(T_base_tool, float)[:3, 3])
    obj = None if k < 0 else objects[k].get("id", k)
    z = None if math.isnan(dz) else dz
    return outcome == "picked", {"object": obj, "z_err_m": z, "outcome": outcome}
