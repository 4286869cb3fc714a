"""Robots for synthetic calibration captures: a 6-DOF arm and a 4-DOF SCARA.

Flange poses ``T_base_flange`` (4x4, metres) that show a calibration target to a rig, as a
good capture would: the whole target in every camera, at varied distances and tilts; and
the robot's reported poses with encoder noise.

Encoder-noise models (``EncoderNoise``):
    arm6: pose-space noise, ``T_reported = T_true @ T_from_rt([dr, dt])`` with every component
        of the rotation vector ``dr`` ~ N(0, rot_deg^2) and of ``dt`` ~ N(0, trans_mm^2),
        independent, in the flange frame (default 0.02 deg, 0.2 mm per axis).
    scara4: joint-space noise through the forward kinematics: joints ``(theta1, theta2, d3,
        theta4)`` (rad, rad, m, rad) from ``scara_ik``, ``theta1, theta2, theta4`` each
        + N(0, joint_deg^2), ``d3`` + N(0, d3_mm^2) (default 0.01 deg, 0.05 mm), then
        ``scara_fk``: the reported flange z stays exactly vertical.
Frames: ``docs/conventions.md``; the base frame has z up.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float, PRNGKeyArray

from .. import _jax  # noqa: F401
from ..base import T_from_Rt, invert_T
from ..camera import project
from ..errors import InputError
from ..lie import T_from_rt
from ..targets import Target, load_target
from ._rigs import BIN_ORIGIN_BASE, Rig
from ._targets3d import outline_points

ROBOTS = ("arm6", "scara4")
# SCARA geometry: link lengths a1, a2 (m) and the flange height at d3 = 0 (m).
SCARA_LINKS_M = (0.40, 0.35)
SCARA_Z0_M = 1.00
SCARA_D3_RANGE_M = (0.0, 1.0)
# A SCARA cannot tilt the camera: the target sits on a wedge tilted by this much.
SCARA_WEDGE_DEG = 25.0
# View sampling: fraction of the smaller field of view the target's diagonal spans, tilt
# about the camera x / y axes, roll about the optical axis, border kept free (px).
VIEW_FILL = (0.7, 1.0)
VIEW_TILT_DEG = 35.0
VIEW_ROLL_DEG = 25.0
CUBE_TILT_DEG = 12.0
BORDER_PX = 8.0


@dataclasses.dataclass(frozen=True)
class EncoderNoise:
    """Encoder-noise standard deviations (see the module docstring for the models).

    Fields:
        rot_deg, trans_mm: arm6, per axis of the flange-frame pose perturbation.
        joint_deg, d3_mm: scara4, per revolute joint and for the prismatic joint.
    """

    rot_deg: float = 0.02
    trans_mm: float = 0.2
    joint_deg: float = 0.01
    d3_mm: float = 0.05

    def to_dict(self) -> dict:
        """The fields as a JSON-ready dict."""
        return dataclasses.asdict(self)


def _Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _Rz(a):
    c, s = np.cos(a), np.sin(a)
    z, o = np.zeros_like(c), np.ones_like(c)
    return np.moveaxis(np.array([[c, -s, z], [s, c, z], [z, z, o]]), (0, 1), (-2, -1))


def scara_fk(joints: Float[Array, "*batch 4"]) -> Float[Array, "*batch 4 4"]:
    """SCARA forward kinematics: joints -> ``T_base_flange``.

    Args:
        joints: (..., 4) ``(theta1, theta2, d3, theta4)``: shoulder and elbow angles (rad),
            quill travel down from ``SCARA_Z0_M`` (m), wrist angle (rad).

    Returns:
        (..., 4, 4) float64: flange at ``x = a1 cos t1 + a2 cos(t1 + t2)``, ``y`` likewise,
        ``z = SCARA_Z0_M - d3``, rotation ``Rz(t1 + t2 + t4) Rx(pi)`` (flange z points down).
    """
    a1, a2 = SCARA_LINKS_M
    j = jnp.asarray(joints, dtype=jnp.float64)
    t1, t2, d3, t4 = j[..., 0], j[..., 1], j[..., 2], j[..., 3]
    x = a1 * jnp.cos(t1) + a2 * jnp.cos(t1 + t2)
    y = a1 * jnp.sin(t1) + a2 * jnp.sin(t1 + t2)
    phi = t1 + t2 + t4
    c, s = jnp.cos(phi), jnp.sin(phi)
    z0, o = jnp.zeros_like(c), jnp.ones_like(c)
    # Rz(phi) @ Rx(pi) = [[c, s, 0], [s, -c, 0], [0, 0, -1]]
    R = jnp.stack(
        [jnp.stack([c, s, z0], -1), jnp.stack([s, -c, z0], -1), jnp.stack([z0, z0, -o], -1)], -2
    )
    t = jnp.stack([x, y, SCARA_Z0_M - d3], -1)
    T = jnp.zeros(R.shape[:-2] + (4, 4)).at[..., :3, :3].set(R).at[..., :3, 3].set(t)
    return T.at[..., 3, 3].set(1.0)


def scara_ik(T_base_flange: Float[Array, "*batch 4 4"]) -> Float[Array, "*batch 4"]:
    """SCARA inverse kinematics (elbow angle >= 0): ``T_base_flange`` -> joints.

    Args:
        T_base_flange: (..., 4, 4) a pose ``scara_fk`` can reach (flange z down, m).

    Returns:
        (..., 4) float64 ``(theta1, theta2, d3, theta4)`` (rad, rad, m, rad), theta4 wrapped
        to (-pi, pi]. Unreachable positions give NaN.
    """
    a1, a2 = SCARA_LINKS_M
    T = jnp.asarray(T_base_flange, dtype=jnp.float64)
    x, y, z = T[..., 0, 3], T[..., 1, 3], T[..., 2, 3]
    c2 = (x * x + y * y - a1 * a1 - a2 * a2) / (2 * a1 * a2)
    t2 = jnp.arccos(jnp.where(jnp.abs(c2) <= 1, c2, jnp.nan))
    t1 = jnp.arctan2(y, x) - jnp.arctan2(a2 * jnp.sin(t2), a1 + a2 * jnp.cos(t2))
    phi = jnp.arctan2(T[..., 1, 0], T[..., 0, 0])
    t4 = phi - t1 - t2
    t4 = jnp.arctan2(jnp.sin(t4), jnp.cos(t4))
    return jnp.stack([t1, t2, SCARA_Z0_M - z, t4], -1)


def add_encoder_noise(
    key: PRNGKeyArray,
    T_base_flange: Float[Array, "n 4 4"],
    *,
    robot: str,
    noise: EncoderNoise = EncoderNoise(),
) -> Float[Array, "n 4 4"]:
    """The poses a robot reports for true flange poses ``T_base_flange`` (m): encoder noise.

    Args:
        key: PRNG key of the noise.
        T_base_flange: (n, 4, 4) true flange poses.
        robot: ``"arm6"`` (pose-space noise) or ``"scara4"`` (joint-space noise through
            ``scara_fk``); the models are in the module docstring.
        noise: the standard deviations.

    Returns:
        (n, 4, 4) float64 reported poses.
    """
    _check_robot(robot)
    T = jnp.asarray(T_base_flange, dtype=jnp.float64)
    n = T.shape[0]
    if robot == "arm6":
        k1, k2 = jax.random.split(key)
        dr = math.radians(noise.rot_deg) * jax.random.normal(k1, (n, 3))
        dt = 1e-3 * noise.trans_mm * jax.random.normal(k2, (n, 3))
        dT = jax.vmap(T_from_rt)(jnp.concatenate([dr, dt], axis=1))
        return T @ dT
    sig = jnp.array([math.radians(noise.joint_deg)] * 2 + [1e-3 * noise.d3_mm])
    sig = jnp.concatenate([sig, jnp.array([math.radians(noise.joint_deg)])])
    joints = scara_ik(T)
    return scara_fk(joints + sig * jax.random.normal(key, (n, 4)))


def _check_robot(robot):
    if robot not in ROBOTS:
        raise InputError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOTS)}")


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """A calibration-capture trajectory and its truth (numpy float64; m).

    Fields:
        robot: ``"arm6"`` or ``"scara4"``; mode: ``"eye-in-hand"`` (rig on the flange,
            target fixed in the base frame) or ``"eye-to-hand"`` (fixed rig, target on the
            flange).
        T_base_flange: (n, 4, 4) true flange poses.
        T_cam0_target: (n, 4, 4) target in camera 0 at each pose.
        T_base_cam0: (n, 4, 4) camera 0 in the base frame at each pose.
        T_base_target: (n, 4, 4) target in the base frame at each pose.
        T_mount_cam0: (4, 4) ``T_flange_cam0`` (eye-in-hand) or ``T_base_cam0``.
        T_anchor_target: (4, 4) ``T_base_target`` (eye-in-hand) or ``T_flange_target``.
    """

    robot: str
    mode: str
    T_base_flange: np.ndarray
    T_cam0_target: np.ndarray
    T_base_cam0: np.ndarray
    T_base_target: np.ndarray
    T_mount_cam0: np.ndarray
    T_anchor_target: np.ndarray


def _view_rotations(u, target: Target) -> np.ndarray:
    """(m, 3, 3) R_cam0_target from uniforms u (m, 3) in [-1, 1]: tilt x, tilt y, roll."""
    from ..lie import R_from_r

    if target.planar:
        tilt, R0 = math.radians(VIEW_TILT_DEG), np.eye(3)
    else:  # look at the cube's corner along its diagonal
        tilt = math.radians(CUBE_TILT_DEG)
        z = np.ones(3) / math.sqrt(3)
        x = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)
        R0 = np.stack([x, np.cross(z, x), z])
    r = np.stack([u[:, 0] * tilt, u[:, 1] * tilt, np.zeros(len(u))], axis=1)
    Rt = np.asarray(jax.vmap(R_from_r)(jnp.asarray(r)))
    return Rt @ _Rz(u[:, 2] * math.radians(VIEW_ROLL_DEG)) @ R0


def _visible(rig: Rig, T_cam0_target: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(m,) True where every point is in front of and inside every camera (BORDER_PX)."""
    ok = np.ones(len(T_cam0_target), dtype=bool)
    for cam in rig.cameras:
        T_ck_c0 = np.asarray(T_from_rt(cam.rt_cam_ref))
        T = T_ck_c0 @ T_cam0_target
        p = np.einsum("mij,nj->mni", T[:, :3, :3], pts) + T[:, None, :3, 3]
        q = np.asarray(project(jnp.asarray(p), cam.intrinsics, lensmodel=cam.lensmodel))
        W, H = cam.imagersize
        inside = (
            (q[..., 0] >= BORDER_PX)
            & (q[..., 0] <= W - 1 - BORDER_PX)
            & (q[..., 1] >= BORDER_PX)
            & (q[..., 1] <= H - 1 - BORDER_PX)
            & (p[..., 2] > 0.05)
        )
        ok &= inside.all(axis=1)
    return ok


def _anchor(rig: Rig, robot: str, target: Target, centre: np.ndarray) -> np.ndarray:
    """T_base_target (eye-in-hand) or T_flange_target (eye-to-hand), target centre placed."""
    wedge = _Rx(math.radians(SCARA_WEDGE_DEG)) if robot == "scara4" else np.eye(3)
    if rig.mount == "flange":
        # On the table at the bin origin, printed side up (target z into the board = base -z).
        R = wedge @ np.diag([1.0, -1.0, -1.0])
        return T_from_Rt(R, BIN_ORIGIN_BASE - R @ centre)
    if robot == "arm6":
        # On the flange plate, printed side out (target z = -flange z), 1 cm out.
        R = np.diag([1.0, -1.0, -1.0])
        return T_from_Rt(R, np.array([0.0, 0.0, 0.01]) - R @ centre)
    # SCARA: on a wedge bracket beside and below the flange, printed side up.
    return T_from_Rt(wedge, np.array([0.12, 0.0, 0.05]) - wedge @ centre)


def calibration_trajectory(
    key: PRNGKeyArray, rig: Rig, target: Target | str, *, robot: str = "arm6", n: int = 20
) -> Trajectory:
    """Flange poses of a calibration capture: ``n`` views of ``target`` by ``rig``.

    Args:
        key: PRNG key (the same key gives the same trajectory).
        rig: a ``binjax.synth._rigs.Rig``; its mount sets the mode: ``"flange"``:
            eye-in-hand (target on the table at ``BIN_ORIGIN_BASE``, printed side up);
            ``"base"``: eye-to-hand (target on the flange, ``_anchor``).
        target: the calibration target.
        robot: ``"arm6"``: any pose; views put the target's centre at a random point of the
            central image area, its diagonal spanning ``VIEW_FILL`` of the smaller field of
            view, tilted up to ``VIEW_TILT_DEG`` (about any axis in the camera's x-y plane),
            rolled up to +-``VIEW_ROLL_DEG`` (circle cube: seen along its diagonal, +-12 deg).
            ``"scara4"``: flange z vertical, motion x, y, z, yaw only; the target sits on a
            ``SCARA_WEDGE_DEG`` wedge so the views are not fronto-parallel; yaw within
            +-``VIEW_ROLL_DEG`` of the yaw that aligns the target's x with image x.
        n: number of views (>= 1).

    Returns:
        A ``Trajectory``; every view keeps every target point and the pattern's outline
        (``outline_points``) inside every camera, ``BORDER_PX`` from the edge.

    Raises:
        InputError: bad robot or n, or no such views found (target too big for the rig).
    """
    _check_robot(robot)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise InputError(f"the number of views must be a positive integer, got {n!r}")
    t = load_target(target)
    outline = outline_points(t)
    pts = np.concatenate([outline, t.points])
    centre = outline.mean(axis=0) if t.planar else np.full(3, t.size_m / 2)
    extent = float(np.max(np.linalg.norm(outline[:, None] - outline[None], axis=-1)))
    cam = rig.cameras[0]
    W, H = cam.imagersize
    fx, fy = np.asarray(cam.intrinsics[:2])
    half = min(W / (2 * fx), H / (2 * fy))
    d_lo, d_hi = extent / (2 * half * VIEW_FILL[1]), extent / (2 * half * VIEW_FILL[0])
    anchor = _anchor(rig, robot, t, centre)
    eih = rig.mount == "flange"
    T_mc = np.asarray(rig.T_mount_cam0, dtype=np.float64)
    chosen: list[np.ndarray] = []
    for attempt in range(20):
        m = 40 * n
        k = jax.random.fold_in(key, attempt)
        u = np.asarray(jax.random.uniform(k, (m, 6), minval=-1.0, maxval=1.0))
        d = d_lo + (d_hi - d_lo) * (u[:, 3] + 1) / 2
        ab = u[:, 4:6] * 0.3 * np.array([W / (2 * fx), H / (2 * fy)])
        p_c = np.concatenate([ab * d[:, None], d[:, None]], axis=1)
        if robot == "arm6":
            R = _view_rotations(u[:, :3], t)
        else:
            R = _scara_rotations(u[:, 2], rig, anchor, eih, T_mc)
        T_ct = T_from_Rt(R, p_c - R @ centre)
        ok = _visible(rig, T_ct, pts)
        if robot == "arm6":  # total tilt (not just each axis) within the limit
            ok &= np.hypot(u[:, 0], u[:, 1]) <= 1.0
        if robot == "scara4":
            ok &= _scara_reachable(_flange(T_ct, anchor, eih, T_mc))
        chosen.extend(T_ct[ok])
        if len(chosen) >= n:
            break
    if len(chosen) < n:
        raise InputError(
            f"found only {len(chosen)} of {n} views that keep {t.name} inside every camera of"
            f" rig {rig.name}; the target is too large (or too small) for this rig"
        )
    T_ct = np.stack(chosen[:n])
    T_bf = _flange(T_ct, anchor, eih, T_mc)
    if eih:
        T_bc = T_bf @ T_mc
        T_bt = np.broadcast_to(anchor, T_ct.shape).copy()
    else:
        T_bc = np.broadcast_to(T_mc, T_ct.shape).copy()
        T_bt = T_bf @ anchor
    return Trajectory(robot, "eye-in-hand" if eih else "eye-to-hand", T_bf, T_ct, T_bc, T_bt,
                      T_mc, anchor)  # fmt: skip


def _flange(T_ct, anchor, eih, T_mc):
    if eih:  # T_base_flange = T_base_target inv(T_cam0_target) inv(T_flange_cam0)
        return anchor @ invert_T(T_ct) @ invert_T(T_mc)
    return T_mc @ T_ct @ invert_T(anchor)  # T_base_cam0 T_cam0_target inv(T_flange_target)


def _scara_rotations(u_yaw, rig, anchor, eih, T_mc):
    """R_cam0_target for SCARA flange yaws near the one that aligns target x with image x."""

    def R_ct(yaw):
        R_bf = _Rz(yaw) @ _Rx(math.pi)
        if eih:  # R_cam0_target = (R_base_flange R_flange_cam0)^T R_base_target
            return np.swapaxes(R_bf @ T_mc[:3, :3], -1, -2) @ anchor[:3, :3]
        return T_mc[:3, :3].T @ R_bf @ anchor[:3, :3]

    grid = np.linspace(-math.pi, math.pi, 721)
    yaw0 = grid[np.argmax(R_ct(grid)[:, 0, 0])]
    return R_ct(yaw0 + u_yaw * math.radians(VIEW_ROLL_DEG))


def _scara_reachable(T_bf):
    a1, a2 = SCARA_LINKS_M
    r = np.linalg.norm(T_bf[:, :2, 3], axis=1)
    d3 = SCARA_Z0_M - T_bf[:, 2, 3]
    lo, hi = SCARA_D3_RANGE_M
    return (r > abs(a1 - a2) + 0.02) & (r < a1 + a2 - 0.02) & (d3 >= lo) & (d3 <= hi)
