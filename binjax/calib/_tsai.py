"""Tsai's two-step camera calibration from one view of a non-coplanar 3-D target (numpy).

R. Y. Tsai, "A versatile camera calibration technique for high-accuracy 3D machine vision
metrology using off-the-shelf TV cameras and lenses", IEEE J. Robotics and Automation 3(4),
1987, its monoview non-coplanar case, as Faibish et al. (paper 003) calibrate each
camera from one view of their 50 cm circle cube. Pixels use binjax's convention ((0, 0) the
centre of the top-left pixel); ``X, Y`` below are pixels minus the principal point, which is
taken as known (the image centre, as Tsai does).

Step 1, the radial alignment constraint (RAC): radial distortion moves a point along the ray
from the principal point, so ``X / Y = s_x x / y`` with ``(x, y, z) = R p + t`` whatever
``f``, ``t_z`` and ``kappa_1`` are. For every point
``Y x_w a1 + Y y_w a2 + Y z_w a3 + Y a4 - X x_w a5 - X y_w a6 - X z_w a7 = X`` with
``a = (s_x r_1, s_x t_x, r_2) / t_y``: linear least squares in 7 unknowns (7 or
more points not in one plane). Then ``|t_y| = 1 / |a_5..7|``, ``s_x = |a_1..3| |t_y|``, the
sign of ``t_y`` from the image quadrants, ``r_3 = r_1 x r_2`` and ``R`` projected onto
SO(3).

Step 2, ``f``, ``t_z`` and ``kappa_1``: with ``kappa_1 = 0``, ``f y - Y t_z = Y w`` and
``s_x f x - X t_z = X w`` (``w = r_3 . p``; Tsai writes the y rows, here the x rows too since
``s_x`` is known) by linear least squares; then Levenberg-Marquardt over ``(f, t_z,
kappa_1)`` on the reprojection error with ``R, t_x, t_y, s_x`` held. binjax's radial term is
OpenCV's forward one, ``x_d = x_u (1 + k_1 r_u^2)`` in normalised coordinates, where Tsai's
is the inverse ``X_u = X_d (1 + kappa_1 r_d^2)`` on the sensor (mm): the same first-order
model, with ``k_1 ~ -kappa_1 f^2`` in binjax's units.

Then (``refine=True``, the default) the "full optimisation" of R. Willson's reference
implementation of Tsai's method: Levenberg-Marquardt over every parameter but the principal
point (``R``, ``t``, ``fx``, ``fy``, ``k_1``). Step 2 holds the RAC's ``R, t_x, t_y``, whose
algebraic fit is not the least-squares one: over 40 views of the cube with 0.05 px noise
(f = 500 px, the cube filling the image) the rotation is up to 0.06 deg off after step 2 and
up to 0.015 deg after the full optimisation (f: 0.05 % and 0.04 % RMS).
"""

import cv2
import numpy as np
from jaxtyping import ArrayLike, Float

from ..camera import CameraModel, check_lensmodel, num_intrinsics
from ..errors import InputError

MIN_TSAI_POINTS = 7  # the RAC's unknowns
# points whose spread off their best plane is below this fraction of their extent are coplanar
_COPLANAR_RATIO = 1e-3
_LM_STEPS = 50


def coplanar(p: np.ndarray) -> bool:
    """True when the (n, 3) points lie in one plane (or a line): planar targets."""
    p = np.asarray(p, dtype=np.float64)
    if len(p) < 4:
        return True
    s = np.linalg.svd(p - p.mean(axis=0), compute_uv=False)
    return bool(s[2] <= _COPLANAR_RATIO * s[0])


def _rac(X: np.ndarray, Y: np.ndarray, p: np.ndarray):
    """Step 1: (R (3, 3), tx, ty, sx) from the radial alignment constraint."""
    A = np.c_[Y[:, None] * p, Y, -X[:, None] * p]
    a = np.linalg.lstsq(A, X, rcond=None)[0]
    ty_abs = 1.0 / np.linalg.norm(a[4:7])
    sx = np.linalg.norm(a[0:3]) * ty_abs
    best = None
    for ty in (ty_abs, -ty_abs):
        r1, tx, r2 = a[0:3] * ty / sx, a[3] * ty / sx, a[4:7] * ty
        x, y = p @ r1 + tx, p @ r2 + ty
        agree = float(np.sum(np.sign(x) == np.sign(X)) + np.sum(np.sign(y) == np.sign(Y)))
        if best is None or agree > best[0]:
            best = (agree, r1, r2, tx, ty)
    _, r1, r2, tx, ty = best
    U, _, Vt = np.linalg.svd(np.stack([r1, r2, np.cross(r1, r2)]))
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return R, float(tx), float(ty), float(sx)


def _project_k1(theta, R, tx, ty, sx, p):
    """Predicted (X, Y) (n, 2) px about the principal point and d/d(f, tz, k1) (n, 2, 3)."""
    f, tz, k1 = theta
    x, y = p @ R[0] + tx, p @ R[1] + ty
    Z = p @ R[2] + tz
    xn, yn = x / Z, y / Z
    r2 = xn * xn + yn * yn
    D = 1.0 + k1 * r2
    pred = np.stack([sx * f * xn * D, f * yn * D], axis=1)
    scale = np.array([sx * f, f])
    n = np.stack([xn, yn], axis=1)
    J = np.empty((len(p), 2, 3))
    J[:, :, 0] = np.array([sx, 1.0]) * n * D[:, None]
    J[:, :, 1] = -scale * n * ((D + 2.0 * k1 * r2) / Z)[:, None]
    J[:, :, 2] = scale * n * r2[:, None]
    return pred, J


def _lm(evaluate, x0: np.ndarray, valid) -> tuple[np.ndarray, float]:
    """Levenberg-Marquardt (Marquardt's diagonal scaling) of ``evaluate(x) -> (r, J)`` from
    ``x0``; a step to an ``x`` that ``valid(x)`` rejects counts as a failed step. Stops when a
    step lowers the cost by <= 1e-12 of it or moves no parameter by more than 1e-10 of it.
    Returns (x, sum of squared residuals). A zero column (a held parameter) gets unit
    damping, so it stays put."""
    x = np.asarray(x0, np.float64)
    r, J = evaluate(x)
    cost, lam = float(r @ r), 1e-3
    for _ in range(_LM_STEPS):
        JtJ = J.T @ J
        held = np.diag(JtJ) == 0
        step = np.linalg.solve(JtJ + lam * np.diag(np.diag(JtJ)) + np.diag(held * 1.0), -J.T @ r)
        new = x + step
        if valid(new):
            r_new, J_new = evaluate(new)
            cost_new = float(r_new @ r_new)
        else:
            cost_new = np.inf
        if cost_new < cost:
            small = cost - cost_new <= 1e-12 * cost or np.all(
                np.abs(step) <= 1e-12 + 1e-10 * np.abs(x)
            )
            x, r, J, cost, lam = new, r_new, J_new, cost_new, lam / 10
            if small:
                break
        else:
            lam *= 10
            if lam > 1e12:
                break
    return x, cost


def _f_tz_k1(X, Y, p, R, tx, ty, sx, *, distortion: bool):
    """Step 2: (f, tz, k1): linear with k1 = 0, then LM on the reprojection error."""
    x, y, w = p @ R[0] + tx, p @ R[1] + ty, p @ R[2]
    A = np.r_[np.c_[y, -Y], np.c_[sx * x, -X]]
    b = np.r_[Y * w, X * w]
    f, tz = np.linalg.lstsq(A, b, rcond=None)[0]
    if not f > 0 or not np.all(w + tz > 0):
        raise InputError(
            "Tsai's method found the target behind the camera (f or depth <= 0): the points"
            " and their pixels do not match (ids mirrored or shuffled?); check the detection"
        )
    obs = np.stack([X, Y], axis=1).reshape(-1)
    mask = np.array([1.0, 1.0, 1.0 if distortion else 0.0])

    def evaluate(th):
        pred, J = _project_k1(th, R, tx, ty, sx, p)
        return pred.reshape(-1) - obs, J.reshape(-1, 3) * mask

    theta, cost = _lm(evaluate, np.array([f, tz, 0.0]), lambda th: np.all(p @ R[2] + th[1] > 0))
    return theta, float(np.sqrt(cost / len(p)))


def _refine_all(q, p, c, fx, fy, k1, rt, *, distortion: bool):
    """Levenberg-Marquardt over (r, t, fx, fy, k1) on the reprojection error, (cx, cy) held
    (``cv2.projectPoints`` and its Jacobians). Returns (fx, fy, k1, rt)."""
    obj = p.reshape(-1, 1, 3)
    obs = q.reshape(-1)
    # cv2.projectPoints' Jacobian columns: r (3), t (3), fx, fy, cx, cy, k1, ...
    cols = np.r_[np.arange(8), 10]
    keep = np.r_[np.ones(8), 1.0 if distortion else 0.0]  # k1 held without distortion

    def unpack(x):
        K = np.array([[x[6], 0.0, c[0]], [0.0, x[7], c[1]], [0.0, 0.0, 1.0]])
        return K, np.array([x[8], 0.0, 0.0, 0.0, 0.0])

    def evaluate(x):
        K, d = unpack(x)
        pred, J = cv2.projectPoints(obj, x[:3], x[3:6], K, d)
        return pred.reshape(-1) - obs, J[:, cols] * keep

    def valid(x):
        Rn = cv2.Rodrigues(x[:3])[0]
        return np.all(p @ Rn[2] + x[5] > 0) and x[6] > 0 and x[7] > 0

    x, _ = _lm(evaluate, np.r_[rt, fx, fy, k1 if distortion else 0.0], valid)
    return x[6], x[7], x[8], x[:6]


def calibrate_tsai(
    q: Float[ArrayLike, "n 2"],
    p_target: Float[ArrayLike, "n 3"],
    imagersize: tuple[int, int],
    *,
    lensmodel: str = "opencv5",
    principal_point: Float[ArrayLike, " 2"] | None = None,
    refine: bool = True,
) -> tuple[CameraModel, Float[np.ndarray, " 6"]]:
    """Tsai's two-step calibration of one camera from ONE view of a non-coplanar target.

    SYNOPSIS
        t = load_target("circle_cube_500mm")
        d = detect(image, t)
        camera, rt_cam_target = calibrate_tsai(d.q, t.points[d.ids], d.imagersize)

    Tsai 1987, non-coplanar case (see the module docstring): step 1 the radial alignment
    constraint, linear least squares for ``R``, ``t_x``, ``t_y`` and the aspect ``s_x =
    fx / fy``; step 2 ``f`` and ``t_z`` by linear least squares, then
    ``(f, t_z, k_1)`` by Levenberg-Marquardt on the reprojection error; then, with
    ``refine``, Levenberg-Marquardt over the pose, ``fx``, ``fy`` and ``k_1`` together. The
    principal point is held at ``principal_point``. A seed for ``binjax.calib.calibrate``,
    which refines every parameter (``seed_rig`` uses this for non-coplanar targets).

    Args:
        q: (n, 2) float64 observed pixels (px; (0, 0) the centre of the top-left pixel).
        p_target: (n, 3) float64 the same points in the target frame (m), not all in one
            plane; n >= 7 (a view of the circle cube gives 30 or 45).
        imagersize: (width, height) px.
        lensmodel: the returned camera's lens model: ``"pinhole"`` (no k1 is fitted), any
            ``"opencv*"`` (k1 fitted, every other coefficient 0) or ``"fisheye"`` (k1 fitted,
            passed as Kannala-Brandt ``k1 + 1/3``, the small-angle match of ``tan``).
        principal_point: (cx, cy) px; default the image centre ``((W - 1) / 2, (H - 1) /
            2)``.
        refine: False stops after Tsai's two steps (the paper's method as published).

    Returns:
        (camera, rt_cam_target): a ``binjax.camera.CameraModel`` (intrinsics ``[fx, fy, cx,
        cy, k1, 0, ...]``, float64, ``rt_cam_ref`` zeros) and (6,) float64 ``rt_cam_target``
        (rad, m): maps target-frame points into the camera, ``p_cam = R p + t``.

    Raises:
        InputError: points in one plane (a planar target: Tsai's non-coplanar method needs a
            3-D target), too few points, shapes that do not agree, or pixels and points that
            do not match (target behind the camera).
    """
    lensmodel = check_lensmodel(lensmodel)
    q = np.asarray(q, dtype=np.float64)
    p = np.asarray(p_target, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 2 or p.shape != (len(q), 3):
        raise InputError(
            f"calibrate_tsai needs q (n, 2) and p_target (n, 3), got {q.shape} and {p.shape}"
        )
    if len(q) < MIN_TSAI_POINTS:
        raise InputError(
            f"Tsai's method needs at least {MIN_TSAI_POINTS} points, got {len(q)}; detect more"
            " of the target"
        )
    if coplanar(p):
        raise InputError(
            "Tsai's non-coplanar method needs a 3-D target: these points lie in one plane"
            " (a planar target); use a 3-D target such as circle_cube_500mm, or calibrate a"
            " planar target from several views with binjax.calib.calibrate"
        )
    W, H = int(imagersize[0]), int(imagersize[1])
    c = (
        np.array([(W - 1) / 2, (H - 1) / 2])
        if principal_point is None
        else np.asarray(principal_point, dtype=np.float64).reshape(2)
    )
    X, Y = q[:, 0] - c[0], q[:, 1] - c[1]
    R, tx, ty, sx = _rac(X, Y, p)
    distortion = lensmodel != "pinhole"
    theta, _ = _f_tz_k1(X, Y, p, R, tx, ty, sx, distortion=distortion)
    f, tz, k1 = (float(v) for v in theta)
    fx, fy = sx * f, f
    rt = np.r_[cv2.Rodrigues(R)[0].ravel(), tx, ty, tz]
    if refine:
        fx, fy, k1, rt = _refine_all(q, p, c, fx, fy, k1, rt, distortion=distortion)
    n_dist = num_intrinsics(lensmodel) - 4
    dist = np.zeros(n_dist)
    if n_dist:
        dist[0] = k1 + 1.0 / 3.0 if lensmodel == "fisheye" else k1
    intrinsics = np.r_[fx, fy, c, dist]
    camera = CameraModel(lensmodel, intrinsics, (W, H), np.zeros(6))
    return camera, rt
