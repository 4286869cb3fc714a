import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from ..camera import CameraModel, check_lensmodel
from ..errors import InputError
from ..lie import T_from_rt
from ._lm import FreeMask, LMInfo, all_free, shared_covariance, solve
from ._problem import Observations, RigParams, reprojection_errors
from ._seed import MIN_POINTS_PER_VIEW, seed_rig
from ._tsai import coplanar

MIN_VIEWS = 3
# A non-coplanar (3-D) target, e.g. the circle cube: one view determines a camera (Tsai 1987).
MIN_VIEWS_3D = 1


def min_views(p_target: np.ndarray) -> int:
    """``MIN_VIEWS`` for a planar target, ``MIN_VIEWS_3D`` for points not in one plane."""
    return MIN_VIEWS if coplanar(p_target) else MIN_VIEWS_3D


_solve = jax.jit(solve, static_argnames=("lensmodel", "max_steps"))
_covariance = jax.jit(shared_covariance, static_argnames=("lensmodel",))
_errors = jax.jit(reprojection_errors, static_argnames=("lensmodel",))


@dataclasses.dataclass(frozen=True)
class Calibration:
    """The result of ``calibrate``: cameras, uncertainty and residuals (numpy, float64).

    Attributes:
        cameras: one CameraModel per camera; camera k's ``rt_cam_ref`` is ``rt_camk_cam0``.
        params: the optimum as a RigParams (target poses included).
        covariance: covariance of ``concat(intrinsics.ravel(), rt_cam_cam0.ravel())``.
        sigma_px: residual standard deviation per coordinate (px), from the fit.
        errors: (n_cams, n_views, n_points, 2) predicted - observed px at every detected
            point (outliers included); 0 where not detected.
        weight: (n_cams, n_views, n_points) 1 where a point was used in the final fit.
        seen: (n_cams, n_views, n_points) 1 where a point was detected.
        q: (n_cams, n_views, n_points, 2) the observed pixels; p_target: (n_points, 3) m.
        view_names: one name per view.
        info: the LM solve's steps, cost and convergence flag.
    """

    lensmodel: str
    cameras: list[CameraModel]
    params: RigParams
    covariance: np.ndarray
    sigma_px: float
    errors: np.ndarray
    weight: np.ndarray
    seen: np.ndarray
    q: np.ndarray
    p_target: np.ndarray
    view_names: list[str]
    info: LMInfo
    outlier_sigma: float

    @property
    def n_outliers(self) -> int:
        """Detected points the outlier rule rejected."""
        return int(self.seen.sum() - self.weight.sum())

    def rms_px(self, camera: int | None = None) -> float:
        """Reprojection RMS in OpenCV's convention, sqrt(mean over points of dx^2 + dy^2)."""
        w = self.weight
        sq = (self.errors**2).sum(-1) * w
        if camera is not None:
            sq, w = sq[camera], w[camera]
        return float(np.sqrt(sq.sum() / max(w.sum(), 1)))

    def intrinsics_sigma(self) -> np.ndarray:
        """(n_cams, n_intrinsics) standard deviations of the intrinsics (1 sigma)."""
        n = self.params.intrinsics.size
        return np.sqrt(np.diag(self.covariance)[:n]).reshape(self.params.intrinsics.shape)

    def T_cam_cam0(self, k: int = 1) -> np.ndarray:
        """4x4 ``T_camk_cam0`` (m): maps camera-0 coordinates into camera k."""
        return np.asarray(T_from_rt(jnp.asarray(self.cameras[k].rt_cam_ref)))

    def per_view(self) -> list[dict]:
        """Per view: name, OpenCV-convention RMS over all cameras, and per camera."""
        sq = (self.errors**2).sum(-1) * self.weight
        out = []
        for v, name in enumerate(self.view_names):
            n = self.weight[:, v].sum()
            per_cam = [
                float(np.sqrt(sq[k, v].sum() / self.weight[k, v].sum()))
                if self.weight[k, v].sum() > 0
                else None
                for k in range(sq.shape[0])
            ]
            out.append(
                {
                    "name": name,
                    "rms_px": float(np.sqrt(sq[:, v].sum() / max(n, 1))),
                    "rms_px_per_camera": per_cam,
                    "n_points": int(n),
                }
            )
        return out

    def report(self) -> dict:
        """A JSON-ready summary (the CLI's ``report.json``)."""
        n_cams = len(self.cameras)
        sig = self.intrinsics_sigma()
        rep = {
            "model": self.lensmodel,
            "rms_convention": "OpenCV: sqrt(mean over points of dx^2 + dy^2), px",
            "rms_px": self.rms_px(),
            "rms_px_per_camera": [self.rms_px(k) for k in range(n_cams)],
            "sigma_px": self.sigma_px,
            "n_views_used": len(self.view_names),
            "n_points_used": int(self.weight.sum()),
            "outliers": {
                "count": self.n_outliers,
                "rule": (
                    f"a point is dropped when |residual| > {self.outlier_sigma:g} * sigma, with"
                    " sigma the per-coordinate RMS of the points in use; refit and repeat"
                    " until the set of points in use stops changing"
                ),
            },
            "solver": {
                "steps": int(self.info.steps),
                "converged": bool(self.info.converged),
                "cost": float(self.info.cost),
            },
            "cameras": [
                {
                    "imagersize": list(cam.imagersize),
                    "intrinsics": np.asarray(cam.intrinsics).tolist(),
                    "intrinsics_sigma": sig[k].tolist(),
                    "rt_cam_cam0": np.asarray(cam.rt_cam_ref).tolist(),
                }
                for k, cam in enumerate(self.cameras)
            ],
            "per_view": self.per_view(),
        }
        if n_cams >= 2:
            T = self.T_cam_cam0(1)
            rep["T_cam1_cam0"] = T.tolist()
            rep["baseline_m"] = float(np.linalg.norm(T[:3, 3]))
        return rep


def _outlier_weights(errors, weight, seen, k_sigma):
    # sigma per coordinate from the points still in use; a dropped point may come back
    e2 = np.sum(errors**2, axis=-1)
    sigma = np.sqrt(np.sum(e2 * weight) / max(2.0 * weight.sum(), 1.0))
    return seen * (e2 <= (k_sigma * sigma) ** 2)


def calibrate(
    q: np.ndarray,
    seen: np.ndarray,
    p_target: np.ndarray,
    *,
    lensmodel: str,
    imagersizes,
    view_names: list[str] | None = None,
    fixed: FreeMask | None = None,
    outlier_sigma: float = 5.0,
    max_outlier_rounds: int = 4,
    seed: RigParams | None = None,
) -> Calibration:
    """Calibrate N cameras jointly from target observations.

    SYNOPSIS
        cal = calibrate(q, seen, target.points, lensmodel="opencv5",
                        imagersizes=[(640, 480), (640, 480)])
        print(cal.rms_px(), cal.report()["baseline_m"])

    Seeds from closed forms (``seed_rig``: OpenCV's for planar targets, Tsai's for 3-D ones),
    then one LM solve over every camera's intrinsics, the camera-to-camera poses and every
    view's target pose; points whose residual exceeds ``outlier_sigma`` robust sigmas are
    dropped and the solve repeated. A planar target needs ``MIN_VIEWS`` views, a 3-D one
    (points not in one plane, e.g. the circle cube) ``MIN_VIEWS_3D``.

    Args:
        q: (n_cams, n_views, n_points, 2) observed pixels (any value where not seen).
        seen: (n_cams, n_views, n_points) 1 where the point was detected, else 0.
        p_target: (n_points, 3) target points (m, target frame).
        lensmodel: every camera's lens model (``binjax.camera.LENSMODELS``).
        imagersizes: (width, height) per camera.
        view_names: a name per view for reports.
        fixed: optional FreeMask, 0 for parameters to hold at their seed value.
        outlier_sigma: the outlier threshold in robust sigmas (``inf`` disables).
        seed: a starting RigParams instead of the OpenCV seed.
    """
    check_lensmodel(lensmodel)
    q = np.asarray(q, dtype=np.float64)
    seen = np.asarray(seen, dtype=np.float64)
    p_target = np.asarray(p_target, dtype=np.float64)
    n_cams, n_views, n_points = seen.shape
    if q.shape != (n_cams, n_views, n_points, 2) or p_target.shape != (n_points, 3):
        raise InputError(
            f"shapes do not agree: q {q.shape}, seen {seen.shape}, p_target {p_target.shape}"
        )
    usable = (seen.sum(axis=2) >= MIN_POINTS_PER_VIEW).any(axis=0)
    need = min_views(p_target)
    if usable.sum() < need:
        raise InputError(
            f"only {int(usable.sum())} usable views (need at least {need} with"
            f" >= {MIN_POINTS_PER_VIEW} target points); capture more views of the target"
        )
    view_names = list(view_names or [f"view{v}" for v in range(n_views)])
    keep = np.flatnonzero(usable)
    q, seen, view_names = q[:, keep], seen[:, keep], [view_names[v] for v in keep]
    seen = seen * (seen.sum(axis=2, keepdims=True) >= MIN_POINTS_PER_VIEW)
    q = np.where(seen[..., None] > 0, q, 0.0)

    params = (
        seed if seed is not None else seed_rig(q, seen, p_target, imagersizes, lensmodel=lensmodel)
    )
    params = jax.tree.map(jnp.asarray, params)
    free = all_free(params) if fixed is None else fixed
    weight = seen
    obs_seen = Observations(jnp.asarray(q), jnp.asarray(seen), jnp.asarray(p_target))
    for round_ in range(max_outlier_rounds):
        obs = Observations(jnp.asarray(q), jnp.asarray(weight), jnp.asarray(p_target))
        params, info = _solve(params, obs, lensmodel=lensmodel, free=free)
        errors = np.asarray(_errors(params, obs_seen, lensmodel=lensmodel))
        new_weight = _outlier_weights(errors, weight, seen, outlier_sigma)
        # keep `weight` the mask the last fit used, also when the rounds run out
        if np.array_equal(new_weight, weight) or round_ == max_outlier_rounds - 1:
            break
        weight = new_weight
    cov, sigma = _covariance(params, obs, lensmodel=lensmodel, free=free)
    rt_all = np.concatenate([np.zeros((1, 6)), np.asarray(params.rt_cam_cam0)])
    cameras = [
        CameraModel(lensmodel, params.intrinsics[k], imagersizes[k], rt_all[k])
        for k in range(n_cams)
    ]
    return Calibration(
        lensmodel=lensmodel,
        cameras=cameras,
        params=params,
        covariance=np.asarray(cov),
        sigma_px=float(sigma),
        errors=errors,
        weight=np.asarray(weight),
        seen=seen,
        q=q,
        p_target=p_target,
        view_names=view_names,
        info=info,
        outlier_sigma=outlier_sigma,
    )
