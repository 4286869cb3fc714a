"""The result of a hand-eye calibration and its report (``report.json`` of ``binjax handeye``).

Transform names follow ``docs/conventions.md``: the report's keys are ``T_flange_cam0`` and
``T_base_target`` (eye-in-hand) or ``T_base_cam0`` and ``T_flange_target`` (eye-to-hand).
"""

import dataclasses

import numpy as np

from ..camera import CameraModel
from ._handeye_frames import _FRAMES


@dataclasses.dataclass(frozen=True)
class HandEyeResult:
    """The result of ``calibrate_handeye`` (numpy, float64; frames in ``docs/conventions.md``).

    Attributes:
        mode: ``"eye-in-hand"`` or ``"eye-to-hand"``.
        T_hand_eye: (4, 4) H, the generic accessor of the hand-eye transform:
            ``T_flange_cam0`` (eye-in-hand) or ``T_base_cam0`` (eye-to-hand), m; the report
            writes it under that name.
        T_anchor_target: (4, 4) G: ``T_base_target`` (eye-in-hand) or ``T_flange_target``.
        camera: camera 0 with the refined intrinsics; ``rt_cam_ref`` is ``rt_cam0_flange``
            (eye-in-hand) or ``rt_cam0_base`` (eye-to-hand).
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
        """(name of H, name of G): the report's keys, ``("T_flange_cam0", "T_base_target")``
        (eye-in-hand) or ``("T_base_cam0", "T_flange_target")`` (eye-to-hand)."""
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
