"""The runtime's ``stereo_plane`` pipeline: the stereo top-face locator in numpy + OpenCV.

The twin of ``binjax.pick.locate_top_face`` (paper 002's method, binjax's picker): the host
stage is the same code (``binjax.vision``: candidates, masked SIFT or SGBM, the numpy
sub-pixel step); the arithmetic after it is written here in numpy, step for step as the JAX
functions: Eq. 1 (``binjax.stereo.triangulate_rectified``), the robust plane
(``fit_plane_robust``, with the same RANSAC draws), the corner rays meeting it
(``binjax.pick.face_from_corners``) and eq. 2-3 (``binjax.pick.select_pick``).
``tests/test_stereo_plane.py`` holds every pick to the JAX pipeline's within 1e-6 relative.

Bundle (``docs/bundle.md``): ``pipeline.config`` is
``{"rectified": {"P0": 3x4, "P1": 3x4, "R_rect0_cam0": 3x3, "baseline_m": float,
"imagersize": [W, H]}, "locate": LocateOptions.to_json()}``; ``weights.npz`` holds the
float32 ``cv2.remap`` maps ``map0_x``, ``map0_y``, ``map1_x``, ``map1_y`` (H, W) of the two
cameras (``binjax.stereo.rectification_maps``), so the runtime rectifies exactly as the
export did.
"""

import math

import cv2
import numpy as np

from ..base import invert_T, tool_pose
from ..errors import InputError
from ..vision import LocateOptions, candidates_and_matches, match_regions, plane_input

_TINY = 1e-12
_DEGENERATE_RTOL = 1e-9  # binjax.stereo.DEGENERATE_RTOL
_TUKEY_C = 4.685
_MAP_NAMES = ("map0_x", "map0_y", "map1_x", "map1_y")


# ------------------------------------------------------------------ Eq. 1 and the plane
def triangulate_rectified_np(q_left, q_right, f: float, b: float, c_left, c_right):
    """Eq. 1 for N matches (``binjax.stereo.triangulate_rectified``'s rule, numpy).

    Returns:
        ``(p_rect0 (N, 3) float64 m, ok (N,) bool)``.
    """
    ul = np.asarray(q_left, np.float64) - np.asarray(c_left, np.float64)
    ur = np.asarray(q_right, np.float64) - np.asarray(c_right, np.float64)
    d = ul[:, 0] - ur[:, 0]
    parallel = np.abs(d) <= 1e-9
    behind = d < -1e-9
    d_safe = np.where(parallel, 1e-9, d)
    ym = 0.5 * (ul[:, 1] + ur[:, 1])
    p = b * np.stack([ul[:, 0], ym, np.full(len(d), f)], axis=-1) / d_safe[:, None]
    gap = np.abs(b * (ul[:, 1] - ur[:, 1]) / d_safe)
    finite = np.all(np.isfinite(p), axis=-1) & np.isfinite(gap)
    return np.where(finite[:, None], p, 0.0), finite & ~parallel & ~behind


def _centred(p, w):
    sw = w.sum()
    c = (w[:, None] * p).sum(0) / (sw if sw > 0 else 1.0)
    _, s, vt = np.linalg.svd(np.sqrt(w)[:, None] * (p - c), full_matrices=False)
    return c, s, vt


def fit_plane_robust_np(p, w, draws, threshold_m: float, irls_iterations: int = 10):
    """``binjax.stereo.fit_plane_robust`` (Tukey IRLS, MAD scale) with explicit ``draws``.

    Args:
        p: (S, 3) points (m); w: (S,) weights (0 drops a point); draws: (M, 3) in [0, 1).

    Returns:
        ``(ok, normal (3,), offset, rms_m)``: the plane ``normal . p + offset = 0``, normal
        toward the frame's origin.
    """
    p, w = np.asarray(p, np.float64), np.asarray(w, np.float64)
    finite = np.all(np.isfinite(p), axis=-1) & np.isfinite(w)
    w = np.where(finite & (w > 0), w, 0.0)
    p = np.where(finite[:, None], p, 0.0)
    valid = w > 0
    order = np.argsort(~valid, kind="stable")
    n_valid = max(int(valid.sum()), 1)
    idx = order[np.minimum((np.asarray(draws) * n_valid).astype(np.int32), n_valid - 1)]
    a, b, c3 = p[idx[:, 0]], p[idx[:, 1]], p[idx[:, 2]]
    e1, e2 = b - a, c3 - a
    nh = np.cross(e1, e2)
    nnh = np.linalg.norm(nh, axis=-1)
    good = nnh > 1e-9 * np.linalg.norm(e1, axis=-1) * np.linalg.norm(e2, axis=-1)
    nh = nh / np.where(good, nnh, 1.0)[:, None]
    r = np.abs(nh @ p.T - (a * nh).sum(1)[:, None])
    cost = np.where(good, (w[None] * np.minimum(r * r, threshold_m**2)).sum(1), np.inf)
    h = int(np.argmin(cost))
    inl = valid & (r[h] < threshold_m)
    c, _, vt = _centred(p, np.where(inl, w, 0.0))
    normal = vt[2] if inl.sum() >= 3 else nh[h]
    rr = np.abs((p - c) @ normal)
    mad = np.median(rr[inl]) if inl.any() else threshold_m
    sigma = max(1.4826 * mad, 1e-9)
    for _ in range(int(irls_iterations)):
        u = ((p - c) @ normal) / (_TUKEY_C * sigma)
        wi = w * np.where(np.abs(u) < 1.0, (1.0 - u * u) ** 2, 0.0)
        if (wi > 0).sum() >= 3:
            c, _, vt = _centred(p, wi)
            normal = vt[2] if vt[2] @ normal >= 0 else -vt[2]
    inl = valid & (np.abs((p - c) @ normal) < threshold_m)
    w_in = np.where(inl, w, 0.0)
    _, s_in, _ = _centred(p, w_in)
    nn = np.linalg.norm(normal)
    normal = normal / nn if np.isfinite(nn) and nn > 0 else np.array([0.0, 0.0, -1.0])
    if normal @ c > 0:  # c: the last IRLS centroid, as the JAX fit's _finish takes it
        normal = -normal
    offset = -normal @ c
    res = p @ normal + offset
    rms = math.sqrt((w_in * res * res).sum() / (w_in.sum() if w_in.sum() > 0 else 1.0))
    ok = inl.sum() >= 3 and s_in[1] > _DEGENERATE_RTOL * s_in[0] and np.isfinite(offset)
    return bool(ok and np.all(np.isfinite(normal))), normal, float(offset), rms


# ------------------------------------------------------------------ faces and the choice
def face_np(corners_px, plane, f: float, c, T_base_rect0):
    """``binjax.pick.face_from_corners`` for the rectified pinhole camera 0 (numpy).

    Returns:
        dict ``ok``, ``p_cam`` (3,), ``p_base`` (3,), ``normal_base`` (3,), ``sides_m`` (2,),
        ``T_base_pick`` (4, 4); m, float64.
    """
    q = np.asarray(corners_px, np.float64)
    n, d = np.asarray(plane[:3], np.float64), float(plane[3])
    v = np.column_stack([(q - c) / f, np.ones(4)])
    den = v @ n
    safe = np.abs(den) > _TINY
    s = np.where(safe, -d / np.where(safe, den, 1.0), 1.0)
    rays_ok = bool(np.all(safe & (s > 0)))
    corners_cam = v * np.where(safe & (s > 0), s, 1.0)[:, None]
    R, t = T_base_rect0[:3, :3], T_base_rect0[:3, 3]
    corners_base = corners_cam @ R.T + t
    n_cam = n / np.linalg.norm(n)
    n_base = R @ (n_cam if d >= 0 else -n_cam)
    edges = np.roll(corners_base, -1, axis=0) - corners_base
    lengths = np.linalg.norm(edges, axis=1)
    a, b = 0.5 * (lengths[0] + lengths[2]), 0.5 * (lengths[1] + lengths[3])
    e = edges[0] if a >= b else -edges[3]
    z = -n_base
    e = e - (e @ z) * z
    vertical = abs(z[2]) < 1e-9
    hz = e - (0.0 if vertical else e[2] / z[2]) * z
    p_base = corners_base.mean(0)
    T = tool_pose(p_base, math.atan2(hz[1], hz[0]), normal_base=n_base)
    ok = rays_ok and abs(d / np.linalg.norm(n)) > _TINY and lengths.min() > _TINY
    return {
        "ok": bool(ok and np.all(np.isfinite(T))),
        "p_cam": corners_cam.mean(0),
        "p_base": p_base,
        "normal_base": n_base,
        "sides_m": np.array([max(a, b), min(a, b)]),
        "T_base_pick": T,
    }


def select_np(faces: list[dict], weights, distance: str) -> tuple[int, np.ndarray]:
    """``binjax.pick.select_pick`` (eq. 2-3, its normalisations) over the faces of one pair.

    Returns:
        ``(index or -1, costs (n,) with inf for unusable faces)``.
    """
    ok = np.array([fc["ok"] for fc in faces])
    w = np.asarray(weights, np.float64)
    w = w / w.sum()
    if distance == "camera":
        dist = np.array([np.linalg.norm(fc["p_cam"]) for fc in faces])
    else:
        dist = -np.array([fc["p_base"][2] for fc in faces])
    lo, hi = np.min(np.where(ok, dist, np.inf)), np.max(np.where(ok, dist, -np.inf))
    span = hi - lo
    wide = np.isfinite(span) and span > 1e-12
    D = (dist - lo) / span if wide else np.zeros(len(faces))
    nz = np.array([fc["normal_base"][2] for fc in faces])
    O = np.clip(np.arccos(np.clip(nz, -1.0, 1.0)) / (math.pi / 2), 0.0, 1.0)
    sides = np.maximum(np.stack([fc["sides_m"] for fc in faces]), 1e-12)
    ref = np.median(sides[ok], axis=0) if ok.any() else np.ones(2)
    ref = np.where(np.isfinite(ref) & (ref > 1e-12), ref, 1.0)
    S = np.clip(np.abs(np.log(sides / ref)).sum(-1) / (2 * math.log(2.0)), 0.0, 1.0)
    terms = np.stack([D, O, S], axis=-1)
    terms = np.where(ok[:, None] & np.isfinite(terms), terms, 1.0)
    costs = np.where(ok, terms @ w, np.inf)
    return (int(np.argmin(costs)) if ok.any() else -1), costs


# ------------------------------------------------------------------ the pipeline
def _parse(config: dict, weights: dict, transforms: dict):
    try:
        rc = config["rectified"]
        P0 = np.asarray(rc["P0"], np.float64).reshape(3, 4)
        P1 = np.asarray(rc["P1"], np.float64).reshape(3, 4)
        R = np.asarray(rc["R_rect0_cam0"], np.float64).reshape(3, 3)
        b = abs(float(rc["baseline_m"]))
        opt = LocateOptions.from_json(config.get("locate", {}))
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(
            f"pipeline kind 'stereo_plane': config needs 'rectified' (P0, P1, R_rect0_cam0,"
            f" baseline_m) and 'locate' ({err!r}); re-export the bundle"
        ) from err
    missing = [k for k in _MAP_NAMES if k not in weights]
    if missing:
        raise InputError(f"pipeline kind 'stereo_plane': weights lack {', '.join(missing)}")
    if "T_base_cam0" not in transforms:
        raise InputError("pipeline kind 'stereo_plane' needs transforms.T_base_cam0")
    T_rect0_cam0 = np.eye(4)
    T_rect0_cam0[:3, :3] = R
    T_base_rect0 = np.asarray(transforms["T_base_cam0"], np.float64) @ invert_T(T_rect0_cam0)
    return P0, P1, b, opt, T_base_rect0


def _result(found, reason, **kw) -> dict:
    out = {"found": found, "reason": reason, "centroid_px": None, "z_m": None,
           "blob_area_px": 0, "n_blobs": 0, "angle_rad": None, "features": []}  # fmt: skip
    out.update(kw)
    return out


def stereo_plane_locate(left, right, *, config, weights, cameras, transforms=None) -> dict:
    """Locate the face to pick in one raw stereo pair (the module docstring's twin).

    Args:
        left, right: uint8 (H, W) gray images of camera 0 and camera 1 (not rectified).
        config, weights: the bundle's (module docstring).
        cameras: the bundle's cameras (unused: the maps carry the rectification).
        transforms: the bundle's transforms (``T_base_cam0`` needed).

    Returns:
        The runtime's result dict: ``found``, ``reason`` (``no_candidate`` / ``no_texture`` /
        ``no_plane``), ``T_base_tool`` ((4, 4) list: tool z into the face, base frame, m),
        ``normal_base``, ``centroid_px`` (the chosen rectangle's centre, rectified left px),
        ``z_m`` (the pick point's depth in the rectified left camera, m), ``n_blobs`` (the
        candidates), ``objects_remaining``, ``n_matches``.
    """
    P0, P1, b, opt, T_base_rect0 = _parse(config, weights, transforms or {})
    mx = [np.asarray(weights[k], np.float32) for k in _MAP_NAMES]
    if left.shape != mx[0].shape:
        raise InputError(
            f"stereo_plane: the images are {left.shape[::-1]} (W, H); the bundle's"
            f" rectification is for {mx[0].shape[::-1]}"
        )
    L = cv2.remap(left, mx[0], mx[1], cv2.INTER_LINEAR)
    R = cv2.remap(right, mx[2], mx[3], cv2.INTER_LINEAR)
    f = P0[0, 0]
    cands, labels, m = candidates_and_matches(L, R, f * b, opt)
    n = len(cands)
    if n == 0:
        return _result(False, "no_candidate")
    if len(m.disparity) == 0:
        return _result(False, "no_texture", n_blobs=n)
    pts, ok_pts = triangulate_rectified_np(m.q_left, m.q_right, f, b, P0[:2, 2], P1[:2, 2])
    region = match_regions(labels, m.q_left, ok_pts)
    n_matches = np.array([(region == k).sum() for k in range(n)])
    faces = []
    for k in range(n):
        fc = {"ok": False, "p_cam": np.zeros(3), "p_base": np.zeros(3),
              "normal_base": np.array([0.0, 0.0, 1.0]), "sides_m": np.ones(2)}  # fmt: skip
        if n_matches[k] >= opt.min_points:
            p, w, draws = plane_input(pts, region, k, opt)
            ok, normal, offset, _ = fit_plane_robust_np(p, w, draws, opt.plane_threshold_m)
            if ok:
                fc = face_np(cands[k].corners_px, np.r_[normal, offset], f, P0[:2, 2],
                             T_base_rect0)  # fmt: skip
                fc["ok"] = fc["ok"] and bool(fc["sides_m"][1] >= opt.min_face_m)
        faces.append(fc)
    if not any(fc["ok"] for fc in faces):
        why = "no_texture" if n_matches.max() < opt.min_points else "no_plane"
        return _result(False, why, n_blobs=n, n_matches=n_matches.tolist())
    i, _ = select_np(faces, opt.weights, opt.distance)
    c = cands[i]
    return _result(
        True,
        None,
        T_base_tool=faces[i]["T_base_pick"].tolist(),
        normal_base=faces[i]["normal_base"].tolist(),
        centroid_px=np.asarray(c.center_px, np.float64).tolist(),
        z_m=float(faces[i]["p_cam"][2]),
        blob_area_px=int(c.area_px),
        n_blobs=n,
        angle_rad=float(c.angle_rad),
        objects_remaining=n - 1,
        n_matches=n_matches.tolist(),
    )
