"""Sequential and joint fits of a stereo rig, its hand-eye chain and the robot's touch-offs.

``fit_sequential`` is today's chain of tools: ``binjax.calib.calibrate`` (both cameras, a
free target pose per view), then ``calibrate_handeye`` on camera 0 with those intrinsics
frozen; the touch-offs are not used. ``fit_joint`` starts there and minimises one
objective (``_model``) over everything at once: both cameras' target observations through
the robot chain (no free per-view target pose: the chain predicts it), the touched points
seen in the bin images, their measured positions, and the robot pose errors. Its
covariance ``(J^T J)^-1`` (rows whitened by the stated sigmas) carries into every pick.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..base import T_from_Rt
from ..calib import HandeyeOptions, calibrate, calibrate_handeye
from ..camera import CameraModel, check_lensmodel
from ..errors import InputError
from . import _model

# a base-frame coordinate beyond this (m) is taken for millimetres given as metres
MAX_REACH_M = 5.0
RANK_RTOL = 1e-7


@dataclasses.dataclass(frozen=True, kw_only=True)
class JointData:
    """Everything the joint fit sees (numpy, float64; m, rad, px; frames as ``_model``).

    Attributes:
        q: (n_cams, n_views, n_points, 2) target pixels in every camera (pixel-centre
            convention); seen: (n_cams, n_views, n_points) 1 where detected.
        p_target: (n_points, 3) the target's points (m, target frame).
        T_base_flange: (n_views, 4, 4) the robot's flange pose at each target view (m).
        imagersizes: (width, height) per camera.
        touch_base: (n_touch, 3) touch-offs: the robot's measured position of a point on an
            object's top face, base frame (m).
        touch_q: (n_cams, n_touch, 2) the same points located in the bin images (px);
            touch_seen: (n_cams, n_touch) 1 where located.
        touch_bin: (n_touch,) int, the bin image each touched point was seen in.
        T_base_flange_bin: (n_bins, 4, 4) the flange pose at each bin image (eye-in-hand;
            None eye-to-hand, where the cameras do not move).
        sigma_px: the target corners' pixel noise (1 sigma per coordinate).
        touch_sigma_px: the located touch points' pixel noise.
        touch_sigma_m: the touch-offs' position noise (m; one number or x, y, z; ``inf``
            for a coordinate the robot did not measure, e.g. ``(inf, inf, 2e-4)`` for
            height-only touch-offs).
        bench_q, bench_seen: (n_cams, n_bench, n_points, 2) and (n_cams, n_bench, n_points):
            views of the same target off the robot (the pair calibrated on a bench, each
            view's target pose free), or None. A robot that cannot tilt the target (a
            SCARA) needs them: fronto-parallel views alone do not determine a focal length.
        pose_sigma: ``(deg, mm)`` the robot's pose error per base axis (two numbers or two
            3-vectors; 0 holds an axis, e.g. ``((0, 0, 0.02), 0.2)`` for a SCARA), or None
            for exact poses.
    """

    q: np.ndarray
    seen: np.ndarray
    p_target: np.ndarray
    T_base_flange: np.ndarray
    imagersizes: tuple
    touch_base: np.ndarray
    touch_q: np.ndarray
    touch_seen: np.ndarray
    touch_bin: np.ndarray
    T_base_flange_bin: np.ndarray | None = None
    bench_q: np.ndarray | None = None
    bench_seen: np.ndarray | None = None
    sigma_px: float = 0.3
    touch_sigma_px: float = 0.2
    touch_sigma_m: float | tuple = 2e-4
    pose_sigma: tuple | None = None

    @property
    def n_cams(self) -> int:
        return int(np.shape(self.q)[0])

    def pose_sigma6(self) -> np.ndarray:
        """(6,) robot pose sigma [rad x3, m x3] (zeros for exact poses)."""
        if self.pose_sigma is None:
            return np.zeros(6)
        deg, mm = self.pose_sigma
        return np.r_[np.radians(np.broadcast_to(deg, 3)), 1e-3 * np.broadcast_to(mm, 3)]


def check_data(data: JointData, mode: str) -> None:
    """Raise an InputError naming the fix for data the joint fit cannot use (nothing written)."""
    if mode not in ("eye-in-hand", "eye-to-hand"):
        raise InputError(f"mode {mode!r}: choose eye-in-hand or eye-to-hand")
    q, seen = np.asarray(data.q), np.asarray(data.seen)
    if q.ndim != 4 or q.shape[-1] != 2 or seen.shape != q.shape[:3] or q.shape[0] < 2:
        raise InputError(
            f"target pixels q {q.shape} / seen {seen.shape}: expected (n_cams >= 2, n_views,"
            " n_points, 2) and (n_cams, n_views, n_points), from a stereo rig"
        )
    n_cams, n_views, n_points = seen.shape
    if np.shape(data.p_target) != (n_points, 3):
        raise InputError(f"p_target {np.shape(data.p_target)}: expected ({n_points}, 3)")
    if np.shape(data.T_base_flange) != (n_views, 4, 4):
        raise InputError(f"T_base_flange {np.shape(data.T_base_flange)}: one per view")
    if data.bench_q is not None:
        bq, bs = np.asarray(data.bench_q), np.asarray(data.bench_seen)
        ok = bq.ndim == 4 and bq.shape[0] == n_cams and bq.shape[2] == n_points
        if not ok or bs.shape != bq.shape[:3]:
            raise InputError(
                f"bench views {bq.shape} / seen {bs.shape}: expected ({n_cams}, n_bench,"
                f" {n_points}, 2) and ({n_cams}, n_bench, {n_points}): the same rig and target"
            )
    if len(data.imagersizes) != n_cams:
        raise InputError(f"{len(data.imagersizes)} image sizes for {n_cams} cameras")
    tq, ts = np.asarray(data.touch_q), np.asarray(data.touch_seen)
    n_touch = np.shape(data.touch_base)[0] if np.ndim(data.touch_base) == 2 else -1
    if tq.shape[0] != n_cams or ts.shape[0] != n_cams:
        raise InputError(
            f"the bin images hold {tq.shape[0]} cameras, the captures {n_cams}: captures and"
            " bins come from different rigs; give the bins seen by the calibrated rig"
        )
    if np.shape(data.touch_base) != (n_touch, 3) or tq.shape != (n_cams, n_touch, 2):
        raise InputError(
            f"touch-offs {np.shape(data.touch_base)} / their pixels {tq.shape}: expected"
            f" (n_touch, 3) and ({n_cams}, n_touch, 2)"
        )
    for k, (w, h) in enumerate(data.imagersizes):
        u = tq[k][ts[k] > 0]
        if u.size and (u.min() < -0.5 or u[:, 0].max() > w - 0.5 or u[:, 1].max() > h - 0.5):
            raise InputError(
                f"touch-off pixels outside camera {k}'s {w}x{h} image: captures and bins"
                " come from different rigs (or image sizes); give the bins' own rig"
            )
    X = np.asarray(data.touch_base, dtype=np.float64)
    if n_touch and np.abs(X).max() > MAX_REACH_M:
        raise InputError(
            f"a touch-off lies {np.abs(X).max():.1f} m from the base: the touch-offs look like"
            " millimetres; give them in metres, in the base frame"
        )
    b = np.asarray(data.touch_bin)
    if b.shape != (n_touch,) or (n_touch and b.min() < 0):
        raise InputError(f"touch_bin {b.shape}: one non-negative bin index per touch-off")
    if mode == "eye-in-hand" and n_touch:
        Tb = data.T_base_flange_bin
        if Tb is None or np.ndim(Tb) != 3 or b.max() >= np.shape(Tb)[0]:
            raise InputError(
                "eye-in-hand: each bin image needs the flange pose it was taken at"
                " (T_base_flange_bin, one (4, 4) per bin index used)"
            )


def problem_data(
    data: JointData, *, intrinsics, rt_cam_cam0, H, G, touch_points=None, rt_bench=None
) -> dict:
    """The arrays of ``_model`` linearised at the given estimate (y = 0 is that estimate)."""
    n_touch = np.shape(data.touch_base)[0]
    A = np.asarray(data.T_base_flange, dtype=np.float64)
    if data.T_base_flange_bin is not None and n_touch:  # the bin poses follow the views'
        A = np.concatenate([A, np.asarray(data.T_base_flange_bin, np.float64)])
    sig6 = data.pose_sigma6()
    free = (sig6 > 0).astype(np.float64)
    info6 = np.where(free > 0, 1.0 / np.where(free > 0, sig6, 1.0), 0.0)
    tsig = np.broadcast_to(np.asarray(data.touch_sigma_m, np.float64), 3)
    X0 = np.asarray(data.touch_base if touch_points is None else touch_points, np.float64)
    d = {
        "intr0": np.asarray(intrinsics, np.float64),
        "ext0": np.asarray(rt_cam_cam0, np.float64).reshape(-1, 6),
        "R_H0": H[:3, :3], "t_H0": H[:3, 3], "R_G0": G[:3, :3], "t_G0": G[:3, 3],
        "A": A, "dpose0": np.zeros((A.shape[0], 6)),
        "pose_free": np.broadcast_to(free, (A.shape[0], 6)).copy(),
        "pose_info": np.broadcast_to(info6, (A.shape[0], 6)).copy(),
        "q": np.asarray(data.q, np.float64), "w": np.asarray(data.seen, np.float64),
        "p": np.asarray(data.p_target, np.float64),
        "u": np.asarray(data.touch_q, np.float64).reshape(data.n_cams, n_touch, 2),
        "uw": np.asarray(data.touch_seen, np.float64).reshape(data.n_cams, n_touch),
        "touch_bin": np.asarray(data.touch_bin, np.int32).reshape(n_touch),
        "X0": X0.reshape(n_touch, 3),
        "X_meas": np.asarray(data.touch_base, np.float64).reshape(n_touch, 3),
        "X_info": np.broadcast_to(np.where(np.isfinite(tsig), 1.0 / tsig, 0.0), (n_touch, 3)),
        "bq": np.zeros((data.n_cams, 0, np.shape(data.p_target)[0], 2)),
        "bw": np.zeros((data.n_cams, 0, np.shape(data.p_target)[0])), "bench0": np.zeros((0, 6)),
        "sigma_px": np.float64(data.sigma_px), "touch_sigma_px": np.float64(data.touch_sigma_px),
    }  # fmt: skip
    if data.bench_q is not None:
        d["bq"] = np.asarray(data.bench_q, np.float64)
        d["bw"] = np.asarray(data.bench_seen, np.float64)
        d["bench0"] = np.asarray(rt_bench, np.float64).reshape(-1, 6)
    return d


def _jax(d: dict) -> dict:
    return {k: jnp.asarray(v) for k, v in d.items()}


@dataclasses.dataclass(frozen=True)
class RigChain:
    """A calibrated stereo rig on a robot, from ``fit_sequential`` or ``fit_joint`` (numpy).

    Attributes:
        method: ``"sequential"`` or ``"joint"``.
        mode, lensmodel: as given.
        intrinsics: (n_cams, n) every camera's ``[fx, fy, cx, cy, *distortion]``.
        rt_cam_cam0: (n_cams - 1, 6) ``rt_camk_cam0`` (rad, m).
        T_hand_eye: (4, 4) H (``T_flange_cam0`` or ``T_base_cam0``, m).
        T_anchor_target: (4, 4) G (``T_base_target`` or ``T_flange_target``, m).
        T_base_flange_bin: (n_bins, 4, 4) the bin images' flange poses (joint: corrected
            for the robot's pose error) or None.
        touch_points: (n_touch, 3) the touched points (joint: as fitted), base frame, m.
        rt_bench: (n_bench, 6) ``rt_cam0_target`` of the bench views, or None.
        covariance: (n, n) covariance of the local parameters (``_model``'s ``y``;
            ``layout`` names its blocks), or None (sequential).
        layout: {block: [start, stop]} of ``y``.
        chi2_dof: sum of squared whitened rows / degrees of freedom (1 when the stated
            sigmas are right), or None.
        steps, converged: of the joint LM solve (sequential: the hand-eye solve's).
        n_outliers: observed points the outlier rule dropped (joint; 0 sequential).
    """

    method: str
    mode: str
    lensmodel: str
    intrinsics: np.ndarray
    rt_cam_cam0: np.ndarray
    T_hand_eye: np.ndarray
    T_anchor_target: np.ndarray
    T_base_flange_bin: np.ndarray | None
    touch_points: np.ndarray
    rt_bench: np.ndarray | None
    covariance: np.ndarray | None
    layout: dict
    chi2_dof: float | None
    steps: int
    converged: bool
    n_outliers: int
    _d: dict = dataclasses.field(repr=False, compare=False)

    @functools.cached_property
    def _dj(self) -> dict:
        """``_d`` on the device once, for every pick."""
        return _jax(self._d)

    def pick(self, u0, u1, bin: int = 0, *, sigma_px: float | None = None):
        """A pick point seen at pixels ``u0`` (camera 0) and ``u1`` (camera 1) of bin image
        ``bin``: ((3,) base-frame point, m; (3, 3) covariance, m^2, or None).

        The covariance is the joint estimate's ``J_y C J_y^T`` plus the pixels' own noise
        ``sigma_px^2 J_u J_u^T`` (default the touch points' ``touch_sigma_px``)."""
        d = self._dj
        y = jnp.zeros(_model.n_params(d))
        p, Jy, Ju = _model.pick_jacobians(
            y, d, jnp.asarray(u0, float), jnp.asarray(u1, float), int(bin),
            mode=self.mode, lensmodel=self.lensmodel,
        )  # fmt: skip
        p, Jy, Ju = (np.asarray(x) for x in (p, Jy, Ju))
        if self.covariance is None:
            return p, None
        s = float(self._d["touch_sigma_px"]) if sigma_px is None else float(sigma_px)
        return p, Jy @ self.covariance @ Jy.T + s * s * Ju @ Ju.T

    def cameras(self, imagersizes) -> list[CameraModel]:
        """The fitted rig as ``CameraModel`` per camera (camera 0 the reference,
        ``rt_cam_ref`` of camera k = ``rt_camk_cam0``), for images of ``imagersizes``
        ((width, height) per camera)."""
        return [
            CameraModel(self.lensmodel, self.intrinsics[k], imagersizes[k],
                        np.zeros(6) if k == 0 else self.rt_cam_cam0[k - 1])
            for k in range(len(self.intrinsics))
        ]  # fmt: skip

    def project(self, X_base, bin: int = 0) -> np.ndarray:
        """(n_cams, N, 2) pixels (px, (0, 0) the centre of the top-left pixel) of base-frame
        points ``X_base`` ((N, 3), m) in bin image ``bin``, through the estimated chain."""
        X = jnp.asarray(np.asarray(X_base, np.float64).reshape(-1, 3))
        y = jnp.zeros(_model.n_params(self._d))
        u = _model.base_pixels_jit(
            y, self._dj, X, int(bin), mode=self.mode, lensmodel=self.lensmodel
        )
        return np.asarray(u)

    def sigma_map(
        self,
        box_min_m,
        box_max_m,
        *,
        shape: tuple[int, int, int] = (9, 9, 3),
        bin: int = 0,
        sigma_px: float | None = None,
    ) -> dict:
        """The pick covariance on a grid over a box of the base frame, for the runtime.

        Each grid node ``X`` is projected into both cameras of bin image ``bin`` through the
        estimate, and ``pick`` of those pixels gives its (3, 3) covariance (the estimate's
        and the pixels' own noise). The runtime (``binjax.runtime.pick_sigma_mm``)
        interpolates it trilinearly at a pick: a convex combination of covariances is one.

        Args:
            box_min_m, box_max_m: (3,) corners of the box (base frame, m), e.g. the bin's
                safety box.
            shape: grid nodes per axis (each >= 2).
            bin: the bin image whose robot pose the picks are seen from (eye-in-hand).
            sigma_px: the pick pixels' noise (default the touch-offs' ``touch_sigma_px``).

        Returns:
            ``{"lo": (3,), "hi": (3,), "cov": (nx, ny, nz, 3, 3) m^2}`` float64; the nodes
            are ``linspace(lo[a], hi[a], shape[a])`` per axis a.
        """
        if self.covariance is None:
            raise InputError(f"a {self.method} chain has no covariance to map; fit it jointly")
        lo, hi = (np.asarray(v, np.float64).reshape(3) for v in (box_min_m, box_max_m))
        if np.any(hi <= lo) or min(shape) < 2:
            raise InputError(f"the box needs max > min on every axis and >= 2 nodes: {shape}")
        axes = [np.linspace(lo[a], hi[a], shape[a]) for a in range(3)]
        X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        u = self.project(X, bin)
        y = jnp.zeros(_model.n_params(self._d))
        _, Jy, Ju = _model.pick_jacobians_many(
            y, self._dj, jnp.asarray(u[0]), jnp.asarray(u[1]), int(bin),
            mode=self.mode, lensmodel=self.lensmodel,
        )  # fmt: skip
        Jy, Ju = np.asarray(Jy), np.asarray(Ju)
        s = float(self._d["touch_sigma_px"]) if sigma_px is None else float(sigma_px)
        C = Jy @ self.covariance @ Jy.transpose(0, 2, 1) + s * s * Ju @ Ju.transpose(0, 2, 1)
        return {"lo": lo, "hi": hi, "cov": C.reshape(*shape, 3, 3)}

    def sigma(self) -> dict | None:
        """1-sigma of the hand-eye (deg, mm per axis) and each camera's intrinsics (px...)."""
        if self.covariance is None:
            return None
        sd = np.sqrt(np.diag(self.covariance))
        h = sd[slice(*self.layout["hand_eye"])]
        k = sd[slice(*self.layout["intrinsics"])].reshape(self.intrinsics.shape)
        return {
            "hand_eye_rotation_deg": np.degrees(h[:3]).tolist(),
            "hand_eye_translation_mm": (1e3 * h[3:]).tolist(),
            "intrinsics": k.tolist(),
        }

    def report(self) -> dict:
        """JSON-ready: the estimate, its sigmas and the fit's statistics."""
        names = ("T_flange_cam0", "T_base_target")
        if self.mode == "eye-to-hand":
            names = ("T_base_cam0", "T_flange_target")
        return {
            "method": self.method, "mode": self.mode, "lensmodel": self.lensmodel,
            "intrinsics": self.intrinsics.tolist(), "rt_cam_cam0": self.rt_cam_cam0.tolist(),
            "baseline_m": float(np.linalg.norm(self.rt_cam_cam0[0, 3:])),
            names[0]: self.T_hand_eye.tolist(), names[1]: self.T_anchor_target.tolist(),
            "sigma": self.sigma(), "chi2_dof": self.chi2_dof,
            "steps": self.steps, "converged": self.converged, "n_outliers": self.n_outliers,
        }  # fmt: skip


def fit_sequential(
    data: JointData, *, mode: str, lensmodel: str, target_height_m: float | None = None
) -> RigChain:
    """Today's chain: ``calibrate`` the pair, then ``calibrate_handeye`` on camera 0 with its
    intrinsics frozen (robot pose errors marginalised under ``data.pose_sigma``); the
    touch-offs unused. ``target_height_m`` resolves a SCARA's z as ``binjax handeye
    --target-height`` does. Raises InputError as those two do."""
    check_lensmodel(lensmodel)
    check_data(data, mode)
    bench = data.bench_q is not None
    q, seen = (data.bench_q, data.bench_seen) if bench else (data.q, data.seen)
    cal = calibrate(q, seen, data.p_target, lensmodel=lensmodel, imagersizes=data.imagersizes)
    intr = np.stack([np.asarray(c.intrinsics) for c in cal.cameras])
    ext = np.asarray(cal.params.rt_cam_cam0)
    he = calibrate_handeye(
        np.asarray(data.q[0]), np.asarray(data.seen[0]), np.asarray(data.p_target),
        np.asarray(data.T_base_flange), mode=mode, intrinsics=intr[0], lensmodel=lensmodel,
        imagersize=tuple(data.imagersizes[0]), target_height_m=target_height_m,
        options=HandeyeOptions(pose_sigma=data.pose_sigma, leave_one_out=False),
    )  # fmt: skip
    rt_bench = np.asarray(cal.params.rt_cam0_target) if bench else None
    d = problem_data(data, intrinsics=intr, rt_cam_cam0=ext, H=he.T_hand_eye,
                     G=he.T_anchor_target, rt_bench=rt_bench)  # fmt: skip
    return _chain("sequential", mode, lensmodel, d, None, None, he.steps, he.converged)


def _chain(method, mode, lensmodel, d, cov, chi2_dof, steps, converged, n_out=0) -> RigChain:
    n_views = d["q"].shape[1]
    T_bins = None
    if d["A"].shape[0] > n_views:  # the bin images' poses, corrected
        *_, R_A, t_A, _ = _model.unpack(jnp.zeros(_model.n_params(d)), _jax(d))
        T_bins = T_from_Rt(np.asarray(R_A)[n_views:], np.asarray(t_A)[n_views:])
    H = T_from_Rt(d["R_H0"], d["t_H0"])
    G = T_from_Rt(d["R_G0"], d["t_G0"])
    lay = {k: [s.start, s.stop] for k, s in _model.layout(d).items()}
    return RigChain(
        method=method, mode=mode, lensmodel=lensmodel, intrinsics=np.asarray(d["intr0"]),
        rt_cam_cam0=np.asarray(d["ext0"]), T_hand_eye=H, T_anchor_target=G,
        T_base_flange_bin=T_bins, touch_points=np.asarray(d["X0"]),
        rt_bench=np.asarray(d["bench0"]) if d["bench0"].shape[0] else None, covariance=cov,
        layout=lay, chi2_dof=chi2_dof, steps=int(steps), converged=bool(converged),
        n_outliers=int(n_out), _d=d,
    )  # fmt: skip


def _observability(J: np.ndarray, d: dict) -> None:
    """Raise an InputError naming the blocks of every direction the data leave free."""
    norms = np.linalg.norm(J, axis=0)
    Js = J / np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(Js, full_matrices=False)
    weak = s / s[0] < RANK_RTOL
    if not weak.any():
        return
    lay = _model.layout(d)
    blocks = set()
    for v in Vt[weak]:
        for name, sl in lay.items():
            if np.abs(v[sl]).max(initial=0.0) > 0.3:
                blocks.add(name)
    hint = (
        "give touch-offs (points on objects' top faces measured by the robot in the base"
        " frame and located in both cameras' bin images): a robot that only rotates about"
        " one axis leaves the hand-eye's translation along it unobservable"
    )
    raise InputError(
        f"the joint fit cannot determine {', '.join(sorted(blocks))} from these data:"
        f" {int(weak.sum())} direction(s) unobservable; {hint}"
    )


def _solve_core(d, z0, scale, mode, lensmodel, max_steps):
    def fn(z, args):
        return _model.residuals(z * scale, args, mode=mode, lensmodel=lensmodel)

    sol = optx.least_squares(
        fn, optx.LevenbergMarquardt(rtol=1e-10, atol=1e-12), z0, args=d,
        max_steps=max_steps, throw=False,
    )  # fmt: skip
    return sol.value * scale, sol.stats["num_steps"], sol.result == optx.RESULTS.successful


def fit_joint(
    data: JointData,
    *,
    mode: str,
    lensmodel: str,
    seed: RigChain | None = None,
    rounds: int = 5,
    outlier_sigma: float = 5.0,
    max_steps: int = 200,
) -> RigChain:
    """One least-squares fit of every camera, the camera-to-camera pose, the hand-eye, the
    target's anchor pose, the robot's pose errors and the touched points (``_model``).

    SYNOPSIS
        seq = fit_sequential(data, mode="eye-in-hand", lensmodel="opencv5")
        joint = fit_joint(data, mode="eye-in-hand", lensmodel="opencv5", seed=seq)
        p_base, cov = joint.pick(u0, u1, bin=0)

    1. The seed: ``seed``, or ``fit_sequential`` (a SCARA's unresolved height seeded at 0:
       the touch-offs resolve it here).
    2. Observability at the seed: the column-scaled Jacobian's relative singular values;
       below ``RANK_RTOL`` an InputError names the free blocks (a SCARA without touch-offs).
    3. ``optimistix.LevenbergMarquardt`` (dense) on the columns scaled to unit norm, at
       most ``rounds`` rounds (each recentres the reference); after each, a point whose
       |error| exceeds ``outlier_sigma`` robust sigmas (1.4826 MAD of the target
       coordinates; the touch points' scaled by ``touch_sigma_px / sigma_px``, and never
       below ``touch_sigma_px`` itself) is dropped
       (it may come back); the rounds stop once the points in use are stable and the step
       moved nothing. ``inf`` disables the rule.
    4. Covariance ``(J^T J)^-1`` at the optimum under the stated sigmas, and chi^2 / dof.

    Raises:
        InputError: bad shapes, rigs or units (``check_data``) or unobservable directions.
    """
    check_lensmodel(lensmodel)
    check_data(data, mode)
    if seed is None:
        try:
            seed = fit_sequential(data, mode=mode, lensmodel=lensmodel)
        except InputError as err:
            if not (np.asarray(data.touch_seen) > 0).any(axis=0).any():
                raise InputError(
                    f"{err}. The joint fit resolves it from touch-offs instead: give at least"
                    " one (a point on an object's top face measured by the robot in the base"
                    " frame and located in both cameras' bin images)"
                ) from err
            seed = fit_sequential(data, mode=mode, lensmodel=lensmodel, target_height_m=0.0)
    d = problem_data(
        data, intrinsics=seed.intrinsics, rt_cam_cam0=seed.rt_cam_cam0, H=seed.T_hand_eye,
        G=seed.T_anchor_target, touch_points=seed.touch_points, rt_bench=seed.rt_bench,
    )  # fmt: skip
    n = _model.n_params(d)
    y0 = jnp.zeros(n)
    dj = _jax(d)
    J = np.asarray(_model.jacobian_jit(y0, dj, mode=mode, lensmodel=lensmodel))
    _observability(J, d)
    steps, converged = 0, False
    seen = {k: np.asarray(d[k]).copy() for k in ("w", "bw", "uw")}
    for _ in range(max(1, rounds)):
        norms = np.linalg.norm(J, axis=0)
        scale = jnp.asarray(1.0 / np.where(norms > 0, norms, 1.0))
        y, k, converged = _solve(dj, y0, scale, mode=mode, lensmodel=lensmodel,
                                 max_steps=max_steps)  # fmt: skip
        steps += int(k)
        d = _recentre(d, dj, np.asarray(y))
        still = np.abs(np.asarray(y) * norms).max() < 1e-6  # the step moved nothing
        weights = _inliers(d, seen, data, outlier_sigma, mode, lensmodel)
        changed = any(not np.array_equal(weights[k], d[k]) for k in weights)
        d = {**d, **weights}
        dj = _jax(d)
        J = np.asarray(_model.jacobian_jit(y0, dj, mode=mode, lensmodel=lensmodel))
        if still and not changed:
            break
    r = np.asarray(_model.residuals_jit(y0, dj, mode=mode, lensmodel=lensmodel))
    cov = np.linalg.inv(J.T @ J)
    # every row counts (the pose priors too); each pose parameter brings its own prior row,
    # so the degrees of freedom are the other rows less the other parameters
    n_rows = 2 * d["w"].sum() + 2 * d["bw"].sum() + 2 * d["uw"].sum() + (d["X_info"] > 0).sum()
    poses = _model.layout(d)["robot_poses"]
    n_fit = n - (poses.stop - poses.start)
    chi2_dof = float((r**2).sum()) / max(float(n_rows - n_fit), 1.0)
    n_out = int(sum(seen[k].sum() - d[k].sum() for k in seen))
    return _chain("joint", mode, lensmodel, d, cov, chi2_dof, steps, bool(converged), n_out)


def _inliers(d, seen, data: JointData, outlier_sigma, mode, lensmodel) -> dict:
    """The weights ``w``, ``bw``, ``uw`` after the outlier rule at the current estimate."""
    if not np.isfinite(outlier_sigma):
        return {k: v.copy() for k, v in seen.items()}
    y0 = jnp.zeros(_model.n_params(d))
    e = [
        np.asarray(x) for x in _model.pixel_errors_jit(y0, _jax(d), mode=mode, lensmodel=lensmodel)
    ]
    coords = np.concatenate([e[0][seen["w"] > 0].ravel(), e[1][seen["bw"] > 0].ravel()])
    s = 1.4826 * np.median(np.abs(coords)) if coords.size else float(data.sigma_px)
    # the few touch points: the target's robust scale carried over, never below their stated
    # sigma (a target detected far better than stated must not make them all outliers)
    s_touch = max(s * float(data.touch_sigma_px) / float(data.sigma_px), float(data.touch_sigma_px))
    limit = {"w": outlier_sigma * s, "bw": outlier_sigma * s, "uw": outlier_sigma * s_touch}
    return {k: seen[k] * (np.linalg.norm(ek, axis=-1) <= limit[k])
            for k, ek in zip(("w", "bw", "uw"), e, strict=True)}  # fmt: skip


def _recentre(d: dict, dj: dict, y: np.ndarray) -> dict:
    """``d`` (``dj``: the same on the device) with the reference moved to ``y`` (so that
    y = 0 is the new estimate)."""
    intr, ext, R_H, t_H, R_G, t_G, _, _, X = (
        np.asarray(x) for x in _model.unpack(jnp.asarray(y), dj)
    )
    dpose = d["dpose0"] + y[_model.layout(d)["robot_poses"]].reshape(-1, 6) * d["pose_free"]
    bench = d["bench0"] + y[_model.layout(d)["bench_poses"]].reshape(-1, 6)
    return {**d, "intr0": intr, "ext0": ext, "R_H0": R_H, "t_H0": t_H, "R_G0": R_G,
            "t_G0": t_G, "dpose0": dpose, "X0": X, "bench0": bench}  # fmt: skip


_solve = jax.jit(_solve_core, static_argnames=("mode", "lensmodel", "max_steps"))
