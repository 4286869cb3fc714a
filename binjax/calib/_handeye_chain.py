"""The hand-eye chain as a JAX residual model: pixels through ``H^-1 M(i) G``, losses, priors.

Every observed target point is predicted through the whole chain (``_handeye_frames``)
with the one ``G``, so the residual is in pixels (OpenCV's RMS convention
``sqrt(mean over points of dx^2 + dy^2)``).

Local parameters (``y``: 12, plus n_intrinsics when they are free):
``H = (R_H0 . R(dr_H), t_H0 + dt_H)`` and the same for G: rotations are perturbed on the
right (about the child frame's axes: camera 0's for H, the target's for G), translations
are added in the parent frame (flange or base for H; base or flange for G), so ``dt`` reads
directly as metres of ``T_flange_cam0[:3, 3]`` etc. The intrinsics move as
``intrinsics0 + scale * dk``.

The problem data ``d`` is a dict of arrays (built by ``_handeye._problem_data``); the
functions here are pure in ``(y, d)`` and jitted with the lens model static.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ..camera import project
from ..lie import R_from_r

_LOSSES = {"linear": 0, "huber": 1, "cauchy": 2}


def _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intrinsics, p_target, lensmodel):
    """(n_views, n_points, 2) pixels of every target point through H^-1 M(i) G."""
    R_c = jnp.einsum("ji,njk,kl->nil", R_H, RM, R_G)  # R_H^T RM R_G
    t_c = jnp.einsum("ji,nj->ni", R_H, jnp.einsum("nij,j->ni", RM, t_G) + tM - t_H)
    p_cam = jnp.einsum("nij,pj->npi", R_c, p_target) + t_c[:, None, :]
    return project(p_cam, intrinsics, lensmodel=lensmodel)


@functools.partial(jax.jit, static_argnames=("lensmodel",))
def _chain_errors(T_H, T_G, M, intrinsics, q, p_target, *, lensmodel):
    """Predicted minus observed px through the chain with the given (measured) M(i)."""
    pred = _chain_pixels(T_H[:3, :3], T_H[:3, 3], T_G[:3, :3], T_G[:3, 3], M[:, :3, :3],
                         M[:, :3, 3], intrinsics, p_target, lensmodel)  # fmt: skip
    return pred - q


def _view_errors(cap, H, G, intrinsics, lensmodel) -> np.ndarray:
    """(n_views, n_points, 2) numpy chain errors of a ``_Capture`` (px), 0 where not seen."""
    H, G, M, intr, q, p = (jnp.asarray(x) for x in (H, G, cap.M, intrinsics, cap.q, cap.p_target))
    e = _chain_errors(H, G, M, intr, q, p, lensmodel=lensmodel)
    return np.asarray(e) * cap.seen[..., None]


def _unpack(y, d, dpose=None):
    """H, G, intrinsics and the middle transforms M(i) from y.

    ``dpose`` (n_views, 6): optional corrections of the robot poses,
    ``T_base_flange(i) = (R(dr_i) R_i, t_i + dt_i)`` (base frame), for the pose Jacobian.
    """
    n = d["intr0"].shape[0]
    R_H = d["R_H0"] @ R_from_r(y[0:3])
    t_H = d["t_H0"] + y[3:6]
    R_G = d["R_G0"] @ R_from_r(y[6:9])
    t_G = d["t_G0"] + y[9:12]
    intr = d["intr0"]
    if y.shape[0] > 12:  # the intrinsics are free (static: y's length)
        intr = intr + d["kfree"] * d["kscale"] * y[12 : 12 + n]
    R_A, t_A = d["A"][:, :3, :3], d["A"][:, :3, 3]
    if dpose is not None:
        R_A = jax.vmap(R_from_r)(dpose[:, :3]) @ R_A
        t_A = t_A + dpose[:, 3:]
    R_inv = jnp.swapaxes(R_A, 1, 2)
    t_inv = -jnp.einsum("nij,nj->ni", R_inv, t_A)
    RM = jnp.where(d["inhand"] > 0.5, R_inv, R_A)
    tM = jnp.where(d["inhand"] > 0.5, t_inv, t_A)
    return R_H, t_H, R_G, t_G, intr, RM, tM


def _robust(e, code, c):
    """Rows scaled so their squared norm is the loss rho(|e|) (px^2), per point.

    linear: |e|^2; huber: |e|^2 below c, 2 c |e| - c^2 above; cauchy: c^2 log(1 + |e|^2/c^2).
    """
    n2 = jnp.sum(e * e, axis=-1)
    n2s = jnp.where(n2 > 0, n2, 1.0)
    n = jnp.sqrt(n2s)
    big = n > c
    ns = jnp.where(big, n, 2.0 * c)
    w_huber = jnp.where(big, jnp.sqrt(c * (2.0 * ns - c)) / ns, 1.0)
    x = n2s / (c * c)
    xs = jnp.where(x > 1e-12, x, 1.0)
    w_cauchy = jnp.where(x > 1e-12, jnp.sqrt(jnp.log1p(xs) / xs), 1.0)
    w = jnp.select([code == 1, code == 2], [w_huber, w_cauchy], 1.0)
    return e * w[..., None]


def _irls_weights(e, code, c):
    """(n_views, n_points) square roots of the IRLS weights psi(|e|) / |e| of the loss."""
    n = np.sqrt((e**2).sum(-1))
    if code == _LOSSES["huber"]:
        return np.sqrt(np.minimum(1.0, c / np.maximum(n, 1e-300)))
    if code == _LOSSES["cauchy"]:
        return np.sqrt(1.0 / (1.0 + (n / c) ** 2))
    return np.ones(n.shape)


def _fit_errors(y, d, lensmodel):
    """(n_views, n_points, 2) predicted minus observed px through the measured poses."""
    R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d)
    return _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel) - d["q"]


def _pose_jacobian(y, d, lensmodel):
    """(n_views, n_points, 2, 6) d pixels / d (dr, dt) of each view's own robot pose."""

    def pred(u):  # the same correction u on every view: view i's tangent is its own block
        dpose = jnp.broadcast_to(u, (d["A"].shape[0], 6))
        R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d, dpose)
        return _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel)

    return jax.jacfwd(pred)(jnp.zeros(6, y.dtype))


def _whitening(Jp, w, sigma, pose_sig):
    """(n_views, 2 n_points, 2 n_points) ``L_v^-1`` with ``L_v L_v^T = Sigma_v / sigma^2``,
    ``Sigma_v = sigma^2 I + J_v diag(pose_sig^2) J_v^T`` (px^2): the covariance of view v's
    errors when its robot pose is uncertain (rows of unused points decoupled)."""
    n_views, n_points = w.shape
    J = (Jp * w[:, :, None, None]).reshape(n_views, 2 * n_points, 6) * pose_sig / sigma
    S = jnp.eye(2 * n_points) + jnp.einsum("nik,njk->nij", J, J)
    L = jnp.linalg.cholesky(S)
    eye = jnp.broadcast_to(jnp.eye(2 * n_points), S.shape)
    return jax.scipy.linalg.solve_triangular(L, eye, lower=True)


def _residuals(y, d, lensmodel):
    """Every residual of the problem (px or px-equivalent), one flat vector.

    [robust pixel errors (n_views * n_points * 2), whitened per view by ``Wv`` when the
    robot poses are uncertain; target height (1); touch-off (3); intrinsics prior (n, only
    when the intrinsics are free)].
    Priors are whitened and multiplied by ``prior_px`` (the pixel sigma), so every row has
    variance sigma^2 and ``sigma^2 (J^T J)^-1`` is the covariance of the whole problem.
    """
    n = d["intr0"].shape[0]
    R_H, t_H, R_G, t_G, intr, RM, tM = _unpack(y, d)
    pred = _chain_pixels(R_H, t_H, R_G, t_G, RM, tM, intr, d["p"], lensmodel)
    e = (pred - d["q"]) * d["w"][..., None]
    if "Wv" in d:  # uncertain poses: fixed (IRLS) robust weights, then whitening per view
        r_px = e * d["rw"][..., None]
        r_px = jnp.einsum("nij,nj->ni", d["Wv"], r_px.reshape(r_px.shape[0], -1))
    else:
        r_px = _robust(e, d["loss_code"], d["loss_c"])
    r_h = d["h_on"] * d["prior_px"] * (t_G[2:3] - d["h_val"]) / d["h_sig"]
    r_t = d["t_on"] * d["prior_px"] * (R_G @ d["t_pt"] + t_G - d["t_world"]) / d["t_sig"]
    rows = [r_px.ravel(), r_h, r_t]
    if y.shape[0] > 12:
        k = y[12 : 12 + n]
        rows.append(
            d["prior_px"] * (d["kW"] @ (d["kfree"] * (k + d["koff"]))) + (1.0 - d["kfree"]) * k
        )
    return jnp.concatenate(rows)


def _solve_core(d, y0, lensmodel, max_steps):
    sol = optx.least_squares(
        lambda y, args: _residuals(y, args, lensmodel),
        optx.LevenbergMarquardt(rtol=1e-6, atol=1e-9),
        y0,
        args=d,
        max_steps=max_steps,
        throw=False,
    )
    return sol.value, sol.stats["num_steps"], sol.result == optx.RESULTS.successful


_solve = jax.jit(_solve_core, static_argnames=("lensmodel", "max_steps"))
_jacobian = jax.jit(jax.jacfwd(_residuals), static_argnames=("lensmodel",))
_residuals_jit = jax.jit(_residuals, static_argnames=("lensmodel",))
_fit_errors_jit = jax.jit(_fit_errors, static_argnames=("lensmodel",))
_pose_jacobian_jit = jax.jit(_pose_jacobian, static_argnames=("lensmodel",))
_whitening_jit = jax.jit(_whitening)


# ----------------------------------------------------------------------------- between solves


def _recentre(d, y):
    """``d`` with the linearisation point moved to ``y`` (so that y = 0 is the estimate)."""
    R_H, t_H, R_G, t_G, intr, _, _ = (np.asarray(x) for x in _unpack(y, d))
    n_intr = d["intr0"].shape[0]
    dk = np.asarray(d["kfree"] * y[12:]) if y.shape[0] > 12 else np.zeros(n_intr)
    return {
        **d,
        "R_H0": jnp.asarray(R_H), "t_H0": jnp.asarray(t_H),
        "R_G0": jnp.asarray(R_G), "t_G0": jnp.asarray(t_G),
        "intr0": jnp.asarray(intr), "koff": d["koff"] + jnp.asarray(dk),
    }  # fmt: skip


def _with_whitening(d, rw, y0, *, uncertain_poses: bool, lensmodel: str):
    """``d`` with each view's whitening ``Wv`` and IRLS weights ``rw`` when the robot poses
    are uncertain; ``d`` itself otherwise."""
    if not uncertain_poses:
        return d
    Jp = _pose_jacobian_jit(y0, d, lensmodel=lensmodel)
    Wv = _whitening_jit(Jp, d["w"], d["prior_px"], d["pose_sig"])
    return {**d, "Wv": Wv, "rw": jnp.asarray(rw)}


def _corrected_errors(d, y0, seen, pose_sig, *, uncertain_poses: bool, lensmodel: str):
    """Errors with each view's most probable pose correction applied (GLS), and those
    corrections (n_views, 6: rad, m; None when the poses are exact)."""
    e = np.asarray(_fit_errors_jit(y0, d, lensmodel=lensmodel)) * seen[..., None]
    if not uncertain_poses:
        return e, None
    n_views = seen.shape[0]
    Jp = np.asarray(_pose_jacobian_jit(y0, d, lensmodel=lensmodel))
    Jw = (Jp * np.asarray(d["w"])[:, :, None, None]).reshape(n_views, -1, 6)
    ew = (e * np.asarray(d["w"])[..., None]).reshape(n_views, -1)
    s2 = float(d["prior_px"]) ** 2
    lam = np.diag(1.0 / pose_sig**2)
    A = np.einsum("nik,nil->nkl", Jw, Jw) / s2 + lam
    dp = -np.linalg.solve(A, np.einsum("nik,ni->nk", Jw, ew)[..., None] / s2)[..., 0]
    return e + np.einsum("npck,nk->npc", Jp, dp), dp


def _leave_one_out(d, y0, lensmodel, max_steps):
    """(n_views, n_points, 2) errors of each view predicted by a fit without it.

    Each refit starts from the optimum (warm start) and reuses the one compiled ``_solve``
    (same shapes: the view is dropped by zeroing its weights). The held-out view is
    predicted through its measured robot pose.
    """
    w = np.asarray(d["w"])
    out = np.zeros(np.shape(d["q"]))
    for v in range(w.shape[0]):
        wv = w.copy()
        wv[v] = 0.0
        y, _, _ = _solve({**d, "w": jnp.asarray(wv)}, y0, lensmodel=lensmodel, max_steps=max_steps)
        R_H, t_H, R_G, t_G, intr, _, _ = _unpack(y, d)
        H = jnp.eye(4).at[:3, :3].set(R_H).at[:3, 3].set(t_H)
        G = jnp.eye(4).at[:3, :3].set(R_G).at[:3, 3].set(t_G)
        e = _chain_errors(H, G, d["M"], intr, d["q"], d["p"], lensmodel=lensmodel)
        out[v] = np.asarray(e)[v]
    return out
