"""Hand-eye calibration: OpenCV's closed forms as seeds, then one LM refinement in image space.

``calibrate_handeye`` runs the steps; each lives in its own module:

    _handeye_frames   frames and names, numpy rigid transforms, input checks
    _handeye_seed     per-view PnP, OpenCV's closed forms, binjax's linear seed, the choice
    _handeye_chain    the chain residual model in JAX (losses, priors, whitening, LOO)
    _handeye_observe  the directions the images and poses leave free
    _handeye_result   HandEyeResult and its report
    _handeye_options  HandeyeOptions, the tuning knobs
"""

from typing import NamedTuple

import cv2
import jax.numpy as jnp
import numpy as np

from ..camera import CameraModel, check_lensmodel, num_intrinsics
from ..errors import InputError
from ._handeye_chain import (
    _LOSSES,
    _corrected_errors,
    _irls_weights,
    _jacobian,
    _leave_one_out,
    _recentre,
    _residuals_jit,
    _solve,
    _view_errors,
    _with_whitening,
)
from ._handeye_frames import _FRAMES, _T, _Capture, _check_capture, _check_mode
from ._handeye_observe import _check_observability
from ._handeye_options import HandeyeOptions
from ._handeye_result import HandEyeResult
from ._handeye_seed import _choose_seed, _Seed

# ----------------------------------------------------------------------------- problem set-up


class _IntrinsicsPrior(NamedTuple):
    free: np.ndarray  # (n,) 1 where an intrinsic is refined (its prior variance > 0)
    kscale: np.ndarray  # (n,) prior sigma of the free ones (1 elsewhere): y's unit
    kW: np.ndarray  # (n, n) whitening of the scaled prior (identity on the fixed ones)


def _intrinsics_prior(intrinsics_covariance, n_intr: int) -> _IntrinsicsPrior:
    """The Gaussian prior of the intrinsics from their own calibration (none: all fixed)."""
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
    return _IntrinsicsPrior(free=free, kscale=kscale, kW=kW)


class _Measurements(NamedTuple):
    record: dict  # what the report lists ({} if none)
    h_on: float  # 1 when the target height is given
    h_val: float
    t_on: float  # 1 when a touch-off point is given
    t_pt: np.ndarray  # (3,) target frame, m
    t_world: np.ndarray  # (3,) anchor frame, m
    n_rows: int  # residual rows they add


def _measurements(mode: str, target_height_m, touch_off, sigma_m: float) -> _Measurements:
    """The target height and touch-off measurements, checked."""
    record = {}
    h_on, h_val = 0.0, 0.0
    if target_height_m is not None:
        h_on, h_val = 1.0, float(target_height_m)
        record["target_height_m"] = h_val
    t_on, t_pt, t_world = 0.0, np.zeros(3), np.zeros(3)
    if touch_off is not None:
        try:
            t_pt, t_world = (np.asarray(x, dtype=np.float64).reshape(3) for x in touch_off)
        except (TypeError, ValueError) as e:
            raise InputError("touch_off must be (p_target (3,), p_anchor (3,)) in metres") from e
        t_on = 1.0
        record["touch_off"] = {"p_target_m": t_pt.tolist(), "p_anchor_m": t_world.tolist()}
    if record:
        record["sigma_m"] = float(sigma_m)
        record["frame"] = _FRAMES[mode][3]
    return _Measurements(record, h_on, h_val, t_on, t_pt, t_world, int(h_on) + 3 * int(t_on))


def _robot_pose_sigma(pose_sigma) -> tuple[np.ndarray, tuple | None]:
    """((6,) sigma of (dr rad, dt m) per base axis, (deg x3, mm x3) for the report or None)."""
    if pose_sigma is None:
        return np.ones(6), None
    try:
        sr, st = (np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)) for x in pose_sigma)
    except (TypeError, ValueError) as e:
        raise InputError(f"pose_sigma must be (deg, mm), got {pose_sigma!r}") from e
    if not (np.all(sr >= 0) and np.all(st >= 0) and (sr.sum() + st.sum()) > 0):
        raise InputError(f"pose_sigma must be non-negative (deg, mm), got {pose_sigma!r}")
    # a zero sigma (an axis that does not err) is kept just positive for the inverses
    pose_sig = np.maximum(np.r_[np.radians(sr), 1e-3 * st], 1e-12)
    return pose_sig, (sr.tolist(), st.tolist())


def _problem_data(
    cap: _Capture,
    seed: _Seed,
    prior: _IntrinsicsPrior,
    meas: _Measurements,
    pose_sig: np.ndarray,
    *,
    mode: str,
    lensmodel: str,
    options: HandeyeOptions,
) -> dict:
    """The arrays of the chain problem (``_handeye_chain``), linearised at the seed."""
    e0 = _view_errors(cap, seed.H, seed.G, cap.intrinsics, lensmodel)
    sig0 = 1.4826 * np.median(np.abs(e0[cap.seen > 0])) + 1e-9  # the seed's robust sigma
    loss_scale_px, sigma_m = options.loss_scale_px, options.measurement_sigma_m
    H0, G0 = seed.H, seed.G
    d = {
        "R_H0": H0[:3, :3], "t_H0": H0[:3, 3], "R_G0": G0[:3, :3], "t_G0": G0[:3, 3],
        "A": cap.T_base_flange, "M": cap.M, "inhand": np.float64(mode == "eye-in-hand"),
        "q": cap.q, "w": cap.seen, "p": cap.p_target,
        "intr0": cap.intrinsics, "kscale": prior.kscale, "kfree": prior.free, "kW": prior.kW,
        "koff": np.zeros(len(cap.intrinsics)),
        "prior_px": np.float64(sig0), "loss_code": np.int32(_LOSSES[options.loss]),
        "loss_c": np.float64(loss_scale_px if loss_scale_px else 3.0 * sig0),
        "h_on": np.float64(meas.h_on), "h_val": np.float64(meas.h_val),
        "h_sig": np.float64(sigma_m),
        "t_on": np.float64(meas.t_on), "t_pt": meas.t_pt, "t_world": meas.t_world,
        "t_sig": np.float64(sigma_m), "pose_sig": pose_sig,
    }  # fmt: skip
    return {k: jnp.asarray(v) for k, v in d.items()}


# ----------------------------------------------------------------------------- solve


class _Fit(NamedTuple):
    d: dict  # the problem recentred at the optimum (y = 0): last weights, sigma, whitening
    weight: np.ndarray  # (n_views, n_points) 1 where a point is in use
    steps: int
    converged: bool


def _solve_rounds(
    d: dict,
    y0,
    seen: np.ndarray,
    pose_sig: np.ndarray,
    *,
    n_meas: int,
    lensmodel: str,
    options: HandeyeOptions,
) -> _Fit:
    """Solve, re-weight (sigma, outliers, robust scale), repeat until stable."""
    uncertain = options.pose_sigma is not None
    loss_code = _LOSSES[options.loss]

    def whiten(d, rw):
        return _with_whitening(d, rw, y0, uncertain_poses=uncertain, lensmodel=lensmodel)

    weight = seen
    rw = np.ones(seen.shape)  # IRLS robust weights (uncertain poses only)
    for _ in range(max(1, options.max_rounds)):
        d = whiten(d, rw)
        y, steps, converged = _solve(d, y0, lensmodel=lensmodel, max_steps=options.max_steps)
        d = _recentre(d, y)
        r = np.asarray(_residuals_jit(y0, whiten(d, rw), lensmodel=lensmodel))
        sigma = float(np.sqrt((r**2).sum() / max(2.0 * weight.sum() + n_meas - 12, 1.0)))
        e_c, _ = _corrected_errors(
            d, y0, seen, pose_sig, uncertain_poses=uncertain, lensmodel=lensmodel
        )
        e2 = (e_c**2).sum(-1)
        new_weight = seen * (e2 <= (options.outlier_sigma * sigma) ** 2)
        stable = np.array_equal(new_weight, weight) and abs(sigma / float(d["prior_px"]) - 1) < 0.05
        d = {**d, "prior_px": jnp.float64(sigma), "w": jnp.asarray(new_weight)}
        if not options.loss_scale_px:
            d["loss_c"] = jnp.float64(3.0 * sigma)
        new_rw = _irls_weights(e_c, loss_code, float(d["loss_c"]))
        stable = stable and np.abs(new_rw - rw).max() < 0.05
        weight, rw = new_weight, new_rw
        if stable:
            break
    return _Fit(d=whiten(d, rw), weight=weight, steps=int(steps), converged=bool(converged))


def _covariance(fit: _Fit, y0, prior: _IntrinsicsPrior, *, n_meas: int, lensmodel: str):
    """(covariance of [H, G, free intrinsics] in their units, sigma^2 px^2): every row of
    the problem has variance sigma^2, so it is ``sigma^2 (J^T J)^-1``."""
    r = np.asarray(_residuals_jit(y0, fit.d, lensmodel=lensmodel))
    sigma2 = float((r**2).sum() / max(2.0 * fit.weight.sum() + n_meas - 12, 1.0))
    J = np.asarray(_jacobian(y0, fit.d, lensmodel))
    free = prior.free > 0
    cols = np.r_[np.ones(12, bool), free] if y0.shape[0] > 12 else np.ones(12, bool)
    Jf = J[:, cols]
    cov = sigma2 * np.linalg.pinv(Jf.T @ Jf)
    scale = np.r_[np.ones(12), prior.kscale[free]]
    return cov * np.outer(scale, scale), sigma2


# ----------------------------------------------------------------------------- main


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
    view_names: list[str] | None = None,
    options: HandeyeOptions = HandeyeOptions(),  # noqa: B008 (frozen: safe to share)
) -> HandEyeResult:
    """Hand-eye calibration of one camera and a robot, refined in image space.

    SYNOPSIS
        res = calibrate_handeye(q, seen, target.points, T_base_flange, mode="eye-in-hand",
                                intrinsics=cam.intrinsics, lensmodel=cam.lensmodel,
                                imagersize=cam.imagersize,
                                options=HandeyeOptions(pose_sigma=(0.02, 0.2)))
        res.report()["T_flange_cam0"], res.chain_rms_px(), res.loo_rms_px()

    1. Per view the target's pose in the camera (``cv2.solvePnP`` with the given intrinsics).
    2. Seeds: every OpenCV closed form (``handeye_closed_forms``) and binjax's linear
       solution of ``M(i) G = H T_cam0_target(i)``; each H with its consensus target pose
       (``consensus_pose`` of ``M(i)^-1 H T_cam0_target(i)``) is scored by its chain RMS
       (every point re-predicted through the chain with the one target pose); the lowest
       starts the refinement.
    3. Observability: the Jacobian at the seed, columns scaled to unit norm; directions whose
       relative singular value is below ``options.rank_rtol`` are unobservable from images
       and poses alone (planar / SCARA motion: rotations about one axis leave the
       translation along it free). Unless ``target_height_m`` or ``touch_off`` resolves
       every one of them, an InputError names them and the measurement to supply.
    4. ``optimistix.LevenbergMarquardt`` (dense) over H and G (12 parameters), plus the
       intrinsics when ``intrinsics_covariance`` is given, minimising the robust
       reprojection error of every point, the measurements and priors as extra rows.
       Robust loss: applied per point to |error| (px) as a sqrt-weighted residual, scale
       ``options.loss_scale_px`` or by default 3 sigma (sigma: the per-coordinate residual
       sigma of the previous round; the seed's robust sigma, 1.4826 MAD, at first).
       Outliers: a point with |error| > ``options.outlier_sigma`` sigma is dropped (it may
       come back). The solve is repeated until the points in use and sigma (within 5 %) are
       stable, at most ``options.max_rounds`` solves.
       With ``options.pose_sigma`` (the robot's pose accuracy) the robot poses are uncertain
       too: errors-in-variables, marginalised (generalised least squares): view v's errors
       are whitened by ``Sigma_v = sigma^2 I + J_v Lambda J_v^T`` (J_v: d pixels / d pose of
       view v, Lambda = diag(pose_sigma^2)), refreshed each round at the current estimate;
       the robust loss then acts as fixed per-round IRLS weights on the pose-corrected
       errors. This is the first-order equivalent of estimating a correction of every pose
       with that Gaussian prior, at the cost of 12 parameters instead of 12 + 6 n_views.
    5. Covariance ``sigma^2 (J^T J)^-1`` at the optimum (every row, priors included, has
       variance sigma^2; sigma^2 = sum of squared rows / (pixel and measurement rows - 12)).
       Leave-one-view-out (``options.leave_one_out``): each view is predicted through its
       measured pose by a refit without it, warm-started from the optimum.

    Args:
        q: (n_views, n_points, 2) observed pixels (any value where not seen).
        seen: (n_views, n_points) 1 where the point was detected.
        p_target: (n_points, 3) target points (m, target frame).
        T_base_flange: (n_views, 4, 4) the robot's flange pose per view (m).
        mode: ``"eye-in-hand"`` (camera 0 on the flange, target fixed in the base frame:
            H = ``T_flange_cam0``, G = ``T_base_target``) or ``"eye-to-hand"`` (camera 0
            fixed in the base frame, target on the flange: H = ``T_base_cam0``,
            G = ``T_flange_target``).
        intrinsics: ``[fx, fy, cx, cy, *distortion]`` (px, unitless) of the camera.
        lensmodel: its lens model; imagersize: (width, height) px.
        intrinsics_covariance: (n, n) covariance of ``intrinsics`` from their own
            calibration; when given the intrinsics are refined with this Gaussian prior
            (entries with zero variance stay fixed). Default: intrinsics held fixed.
        target_height_m: eye-in-hand: z of the target origin in the base frame (m);
            eye-to-hand: z of the target origin in the flange frame (m).
        touch_off: ``(p_target, p_anchor)``: a target point (target frame, m) and its
            measured position in the base frame (eye-in-hand) or flange frame (eye-to-hand).
        view_names: a name per view for reports.
        options: the tuning knobs (``HandeyeOptions``: measurement and robot pose sigmas,
            robust loss, outlier rule, rounds, leave-one-out, rank tolerance, LM steps).

    Returns:
        HandEyeResult (its ``report()`` is the CLI's report.json).

    Raises:
        InputError: bad shapes, poses or options, fewer than 3 usable views, or motion that
            leaves a direction unobservable without the measurement that fixes it.
    """
    mode = _check_mode(mode)
    lensmodel = check_lensmodel(lensmodel)
    if options.loss not in _LOSSES:
        raise InputError(f"loss {options.loss!r}: choose one of {', '.join(_LOSSES)}")
    cap = _check_capture(
        q,
        seen,
        p_target,
        T_base_flange,
        intrinsics,
        mode=mode,
        lensmodel=lensmodel,
        view_names=view_names,
    )
    seed = _choose_seed(cap, mode=mode, lensmodel=lensmodel)
    prior = _intrinsics_prior(intrinsics_covariance, num_intrinsics(lensmodel))
    meas = _measurements(mode, target_height_m, touch_off, options.measurement_sigma_m)
    pose_sig, pose_sigma = _robot_pose_sigma(options.pose_sigma)
    d = _problem_data(
        cap, seed, prior, meas, pose_sig, mode=mode, lensmodel=lensmodel, options=options
    )
    y0 = jnp.zeros(12 + (len(prior.free) if prior.free.any() else 0))  # intrinsics: if free
    rel, unobservable = _check_observability(
        d,
        y0,
        mode=mode,
        lensmodel=lensmodel,
        rank_rtol=options.rank_rtol,
        measurements=meas.record,
    )
    fit = _solve_rounds(
        d, y0, cap.seen, pose_sig, n_meas=meas.n_rows, lensmodel=lensmodel, options=options
    )
    cov, sigma2 = _covariance(fit, y0, prior, n_meas=meas.n_rows, lensmodel=lensmodel)
    opt = _at_optimum(cap, fit, y0, pose_sig, lensmodel=lensmodel, options=options)
    return HandEyeResult(
        mode=mode,
        T_hand_eye=opt.H,
        T_anchor_target=opt.G,
        camera=CameraModel(lensmodel, opt.intrinsics, imagersize, opt.rt_cam_ref),
        covariance=cov,
        sigma_px=float(np.sqrt(sigma2)),
        errors=opt.errors,
        weight=np.asarray(fit.weight),
        seen=cap.seen,
        loo_errors=opt.loo_errors,
        closed_form=seed.closed_form,
        closed_form_T={
            k: (None if v is None else v.tolist()) for k, v in seed.closed_form_T.items()
        },
        seed_method=seed.method,
        unobservable=unobservable,
        measurements=meas.record,
        singular_values=rel,
        view_names=cap.view_names,
        steps=fit.steps,
        converged=fit.converged,
        loss=options.loss,
        loss_scale_px=float(fit.d["loss_c"]),
        outlier_sigma=float(options.outlier_sigma),
        free_intrinsics=prior.free,
        pose_sigma=pose_sigma,
        pose_corrections=opt.pose_corrections,
        q=cap.q,
        T_base_flange=cap.T_base_flange,
        p_target=cap.p_target,
    )


class _Optimum(NamedTuple):
    H: np.ndarray  # (4, 4) T_flange_cam0 or T_base_cam0
    G: np.ndarray  # (4, 4) T_base_target or T_flange_target
    intrinsics: np.ndarray  # the refined intrinsics
    rt_cam_ref: np.ndarray  # (6,) rt_cam0_flange or rt_cam0_base: H^-1
    errors: np.ndarray  # (n_views, n_points, 2) px, 0 where not seen
    loo_errors: np.ndarray | None
    pose_corrections: np.ndarray | None  # (n_views, 6) deg, mm


def _at_optimum(
    cap: _Capture, fit: _Fit, y0, pose_sig, *, lensmodel: str, options: HandeyeOptions
) -> _Optimum:
    """The estimate, its chain errors, leave-one-out errors and robot pose corrections."""
    d = fit.d
    H = _T(np.asarray(d["R_H0"]), np.asarray(d["t_H0"]))
    G = _T(np.asarray(d["R_G0"]), np.asarray(d["t_G0"]))
    intrinsics = np.asarray(d["intr0"])
    errors = _view_errors(cap, H, G, intrinsics, lensmodel)
    loo = None
    if options.leave_one_out:
        loo = _leave_one_out(d, y0, lensmodel, options.max_steps) * cap.seen[..., None]
    corrections = None
    if options.pose_sigma is not None:
        _, dp = _corrected_errors(
            d, y0, cap.seen, pose_sig, uncertain_poses=True, lensmodel=lensmodel
        )
        corrections = np.c_[np.degrees(dp[:, :3]), 1e3 * dp[:, 3:]]
    rt_cam_ref = np.r_[cv2.Rodrigues(H[:3, :3].T)[0].ravel(), -H[:3, :3].T @ H[:3, 3]]
    return _Optimum(H, G, intrinsics, rt_cam_ref, errors, loo, corrections)
