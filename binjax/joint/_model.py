"""The joint model: a stereo rig, its hand-eye chain and the robot's touch-offs, one residual.

Frames (``docs/conventions.md``; ``T_a_b`` maps b to a). Robot pose ``A = T_base_flange``,
hand-eye ``H``, target anchor ``G``:

    eye-in-hand:  T_cam0_target(i) = H^-1 A(i)^-1 G    H = T_flange_cam0, G = T_base_target
    eye-to-hand:  T_cam0_target(i) = H^-1 A(i) G       H = T_base_cam0,   G = T_flange_target
    camera k:     T_camk_cam0 = (R(rt_k[:3]), rt_k[3:])  (camera 0: identity)
    touch-off j:  X_j in the base frame, seen in bin image b(j) through
                  T_cam0_base = H^-1 A_bin(b)^-1 (eye-in-hand) or H^-1 (eye-to-hand)

Local parameters ``y`` (one flat float64 vector around a reference estimate ``d``):

    [dk (n_cams * n_intrinsics; px, unitless) | drt_cam_cam0 (6 (n_cams - 1); rad, m, added
     to the rt vectors) | dr_H, dt_H | dr_G, dt_G (rotations on the right, about the child
     frame's axes; translations added in the parent frame) | dpose (6 per robot pose: the
     target views, then the bin images when eye-in-hand; ``A = (R(dr) R_meas, t_meas + dt)``,
     base axes, added to the running correction ``dpose0``, so the prior stays on the
     measured pose) | dX (3 per touch-off; m, base frame) | drt_cam0_target (6 per bench
     view: a view of the target off the robot, e.g. the pair calibrated on a bench, whose
     target pose is free; added to the rt vectors)]

Residual rows, each of unit variance under the stated sigmas (so ``(J^T J)^-1`` is the
covariance): target pixels (robot and bench views) / ``sigma_px``; touch-off pixels /
``touch_sigma_px``; touch-off positions ``(X_j - X_measured) / touch_sigma_m`` (rows of an
infinite sigma vanish); robot pose corrections ``dpose / pose_sigma`` (a component with
sigma 0 is held: its row is the parameter itself and it moves nothing).

Pure in ``(y, d)``; ``mode`` and ``lensmodel`` static. The problem data ``d`` is a dict of
arrays built by ``_fit.problem_data``.
"""

import functools

import jax
import jax.numpy as jnp

from ..camera import project, unproject
from ..lie import R_from_r, transform_point_rt
from ..stereo import midpoint_from_rays

BLOCKS = (
    "intrinsics",
    "rt_cam_cam0",
    "hand_eye",
    "anchor_target",
    "robot_poses",
    "touch_offs",
    "bench_poses",
)


def layout(d: dict) -> dict[str, slice]:
    """The slice of ``y`` that holds each block (``BLOCKS``), from the shapes in ``d``."""
    n_cams, ni = d["intr0"].shape
    sizes = {
        "intrinsics": n_cams * ni,
        "rt_cam_cam0": 6 * (n_cams - 1),
        "hand_eye": 6,
        "anchor_target": 6,
        "robot_poses": d["A"].shape[0] * 6,
        "touch_offs": d["X0"].shape[0] * 3,
        "bench_poses": d["bench0"].shape[0] * 6,
    }
    out, i = {}, 0
    for name in BLOCKS:
        out[name] = slice(i, i + sizes[name])
        i += sizes[name]
    return out


def n_params(d: dict) -> int:
    """Length of ``y``."""
    return layout(d)["bench_poses"].stop


def unpack(y, d):
    """Every quantity at ``y``: (intrinsics (n_cams, n), rt_cam_cam0 (n_cams - 1, 6), R_H,
    t_H, R_G, t_G, R_A (n_poses, 3, 3), t_A (n_poses, 3) corrected robot poses, X (n_touch, 3))."""
    s = layout(d)
    intr = d["intr0"] + y[s["intrinsics"]].reshape(d["intr0"].shape)
    ext = d["ext0"] + y[s["rt_cam_cam0"]].reshape(d["ext0"].shape)
    h, g = y[s["hand_eye"]], y[s["anchor_target"]]
    R_H, t_H = d["R_H0"] @ R_from_r(h[:3]), d["t_H0"] + h[3:]
    R_G, t_G = d["R_G0"] @ R_from_r(g[:3]), d["t_G0"] + g[3:]
    dpose = (d["dpose0"] + y[s["robot_poses"]].reshape(-1, 6)) * d["pose_free"]
    R_A = jax.vmap(R_from_r)(dpose[:, :3]) @ d["A"][:, :3, :3]
    t_A = d["A"][:, :3, 3] + dpose[:, 3:]
    X = d["X0"] + y[s["touch_offs"]].reshape(-1, 3)
    return intr, ext, R_H, t_H, R_G, t_G, R_A, t_A, X


def _to_cams(p_cam0, intr, ext, lensmodel):
    """(n_cams, *batch, 2) pixels of camera-0 points (*batch, 3) in every camera."""
    R = jax.vmap(R_from_r)(ext[:, :3])
    p_k = jnp.einsum("kij,...j->k...i", R, p_cam0) + ext[:, 3:].reshape(
        (-1,) + (1,) * (p_cam0.ndim - 1) + (3,)
    )
    p_all = jnp.concatenate([p_cam0[None], p_k], axis=0)
    return jax.vmap(lambda p, a: project(p, a, lensmodel=lensmodel))(p_all, intr)


def _cam0_from_base(X, R_H, t_H, R_A, t_A, mode):
    """Base-frame points X (..., 3) in camera 0 (eye-in-hand: at robot poses R_A, t_A)."""
    if mode == "eye-in-hand":
        p_flange = jnp.einsum("...ji,...j->...i", R_A, X - t_A)
    else:
        p_flange = X
    return (p_flange - t_H) @ R_H  # R_H^T (p - t_H), row vectors


def target_pixels(y, d, *, mode: str, lensmodel: str):
    """(n_cams, n_views, n_points, 2) predicted pixels of the target in every view."""
    intr, ext, R_H, t_H, R_G, t_G, R_A, t_A, _ = unpack(y, d)
    n_views = d["q"].shape[1]
    R_A, t_A = R_A[:n_views], t_A[:n_views]
    p_anchor = d["p"] @ R_G.T + t_G  # target points in G's parent frame (base or flange)
    if mode == "eye-in-hand":  # base -> flange -> camera 0
        p_flange = jnp.einsum("nji,npj->npi", R_A, p_anchor[None] - t_A[:, None])
    else:  # flange -> base -> camera 0
        p_flange = jnp.einsum("nij,pj->npi", R_A, p_anchor) + t_A[:, None]
    p_cam0 = (p_flange - t_H) @ R_H
    return _to_cams(p_cam0, intr, ext, lensmodel)


def base_pixels(y, d, X, b, *, mode: str, lensmodel: str):
    """(n_cams, *batch, 2) pixels of base-frame points ``X`` (*batch, 3; m) in bin image
    ``b`` (an int, or one per point; eye-in-hand: at that image's robot pose; ignored
    eye-to-hand)."""
    intr, ext, R_H, t_H, _, _, R_A, t_A, _ = unpack(y, d)
    if mode == "eye-in-hand":
        i = d["q"].shape[1] + b
        p_cam0 = _cam0_from_base(X, R_H, t_H, R_A[i], t_A[i], mode)
    else:
        p_cam0 = _cam0_from_base(X, R_H, t_H, None, None, mode)
    return _to_cams(p_cam0, intr, ext, lensmodel)


def touch_pixels(y, d, *, mode: str, lensmodel: str):
    """(n_cams, n_touch, 2) predicted pixels of every touched point in its bin image."""
    X = unpack(y, d)[-1]
    return base_pixels(y, d, X, d["touch_bin"], mode=mode, lensmodel=lensmodel)


def pixel_errors(y, d, *, mode: str, lensmodel: str):
    """Predicted minus observed pixels, unweighted: (target views (n_cams, n_views, n_points,
    2), bench views (n_cams, n_bench, n_points, 2), touch-offs (n_cams, n_touch, 2))."""
    s = layout(d)
    e_t = target_pixels(y, d, mode=mode, lensmodel=lensmodel) - d["q"]
    e_u = touch_pixels(y, d, mode=mode, lensmodel=lensmodel) - d["u"]
    rt_b = d["bench0"] + y[s["bench_poses"]].reshape(-1, 6)
    intr, ext = unpack(y, d)[:2]
    p_b = jax.vmap(lambda rt: jax.vmap(transform_point_rt, (None, 0))(rt, d["p"]))(rt_b)
    e_b = _to_cams(p_b, intr, ext, lensmodel) - d["bq"]
    return e_t, e_b, e_u


def residuals(y, d, *, mode: str, lensmodel: str):
    """Every residual row (see the module docstring), one flat vector."""
    s = layout(d)
    e_t, e_b, e_u = pixel_errors(y, d, mode=mode, lensmodel=lensmodel)
    e_t, e_b = e_t * d["w"][..., None], e_b * d["bw"][..., None]
    e_u = e_u * d["uw"][..., None]
    X = d["X0"] + y[s["touch_offs"]].reshape(-1, 3)
    e_x = (X - d["X_meas"]) * d["X_info"]  # X_info = 1 / sigma (0 where not measured)
    dpose = d["dpose0"] + y[s["robot_poses"]].reshape(-1, 6)
    free = d["pose_free"]
    e_p = jnp.where(free > 0, dpose * d["pose_info"], dpose)
    return jnp.concatenate(
        [
            (e_t / d["sigma_px"]).ravel(),
            (e_b / d["sigma_px"]).ravel(),
            (e_u / d["touch_sigma_px"]).ravel(),
            e_x.ravel(),
            e_p.ravel(),
        ]
    )


def pick_point(y, d, u0, u1, b, *, mode: str, lensmodel: str):
    """(3,) base-frame point (m) of pixels ``u0`` (camera 0) and ``u1`` (camera 1) seen in
    bin image ``b`` (eye-in-hand; ignored eye-to-hand): midpoint of the two rays, then
    ``T_base_cam0``. Differentiable in y and in the pixels."""
    intr, ext, R_H, t_H, _, _, R_A, t_A, _ = unpack(y, d)
    v0, _ = unproject(u0, intr[0], lensmodel=lensmodel)
    v1, _ = unproject(u1, intr[1], lensmodel=lensmodel)
    p_cam0 = midpoint_from_rays(v0, v1, ext[0]).p_cam0
    p = R_H @ p_cam0 + t_H  # flange (eye-in-hand) or base (eye-to-hand)
    if mode == "eye-in-hand":
        i = d["q"].shape[1] + b
        p = R_A[i] @ p + t_A[i]
    return p


def _cost(y, d, *, mode, lensmodel):
    r = residuals(y, d, mode=mode, lensmodel=lensmodel)
    return 0.5 * jnp.sum(r * r)


residuals_jit = jax.jit(residuals, static_argnames=("mode", "lensmodel"))
pixel_errors_jit = jax.jit(pixel_errors, static_argnames=("mode", "lensmodel"))
jacobian_jit = jax.jit(jax.jacfwd(residuals), static_argnames=("mode", "lensmodel"))
cost_jit = jax.jit(_cost, static_argnames=("mode", "lensmodel"))
grad_jit = jax.jit(jax.grad(_cost), static_argnames=("mode", "lensmodel"))


base_pixels_jit = jax.jit(base_pixels, static_argnames=("mode", "lensmodel"))


def _pick_jacobians(y, d, u0, u1, b, *, mode: str, lensmodel: str):
    """(point (3,), d point / d y (3, n), d point / d [u0, u1] (3, 4)) of ``pick_point``."""

    def f(y, u):
        return pick_point(y, d, u[:2], u[2:], b, mode=mode, lensmodel=lensmodel)

    u = jnp.concatenate([u0, u1])
    return f(y, u), jax.jacfwd(f, argnums=0)(y, u), jax.jacfwd(f, argnums=1)(y, u)


pick_jacobians = jax.jit(_pick_jacobians, static_argnames=("mode", "lensmodel"))


@functools.partial(jax.jit, static_argnames=("mode", "lensmodel"))
def pick_jacobians_many(y, d, u0, u1, b, *, mode: str, lensmodel: str):
    """``pick_jacobians`` for (N, 2) pixel pairs of one bin image (vmapped)."""
    f = functools.partial(_pick_jacobians, mode=mode, lensmodel=lensmodel)
    return jax.vmap(f, in_axes=(None, None, 0, 0, None))(y, d, u0, u1, b)
