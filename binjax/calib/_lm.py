"""Levenberg-Marquardt for calibration, exploiting the problem's block structure.

Each view's residuals depend only on the shared parameters c (every camera's intrinsics and
the camera-to-camera poses) and on that view's target pose x_v. The normal equations are
therefore block-arrow shaped, and the view poses are eliminated with the Schur complement
(as mrcal and Ceres do): S = U - sum_v W_v V_v^-1 W_v^T, a dense solve of size len(c), then
6x6 back-substitutions. Everything is a fixed-shape JAX computation inside one
``lax.while_loop``, so it jits, and vmaps over independent problems.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, Bool, Float, Int

from ..camera import project
from ..lie import transform_point_rt
from ._problem import Observations, RigParams, reprojection_errors


class LMInfo(eqx.Module):
    """What the solve did: steps taken, final cost 0.5*sum(r^2), and whether it converged."""

    steps: Int[Array, ""]
    cost: Float[Array, ""]
    converged: Bool[Array, ""]


class FreeMask(eqx.Module):
    """1.0 where a parameter is optimised, 0.0 where it is held fixed; shapes as RigParams."""

    intrinsics: Float[Array, "cams n"]
    rt_cam_cam0: Float[Array, "k 6"]
    rt_cam0_target: Float[Array, "views 6"]


def all_free(params: RigParams) -> FreeMask:
    """A mask that frees every parameter of ``params``."""
    return FreeMask(*(jnp.ones_like(x) for x in jax.tree.leaves(params)))


def _split(params: RigParams | FreeMask):  # also splits the mask alike
    c = jnp.concatenate([params.intrinsics.ravel(), params.rt_cam_cam0.ravel()])
    return c, params.rt_cam0_target


def _join(c, poses, like: RigParams) -> RigParams:
    n = like.intrinsics.size
    return RigParams(
        c[:n].reshape(like.intrinsics.shape), c[n:].reshape(like.rt_cam_cam0.shape), poses
    )


def _normal_equations(c, poses, obs: Observations, like: RigParams, lensmodel: str):
    """Cost 0.5*sum(r^2) and the blocks (U, W, V, gc, gp) of J^T J and J^T r.

    Camera k's residuals depend only on its own intrinsics, its ``rt_camk_cam0`` and the view
    pose, so each camera's Jacobian is taken over those alone (15 or 21 tangents rather than
    the whole shared vector) and scattered into the shared blocks.
    """
    n_cams, ni = like.intrinsics.shape
    n_int = n_cams * ni
    intr = c[:n_int].reshape(n_cams, ni)
    ext = c[n_int:].reshape(n_cams - 1, 6)
    to_frame = jax.vmap(transform_point_rt, (None, 0))

    def predict(pose, a, *e):
        p = to_frame(pose, obs.p_target)
        p = to_frame(e[0], p) if e else p
        return project(p, a, lensmodel=lensmodel).reshape(-1)

    n_c = c.shape[0]
    U = jnp.zeros((n_c, n_c), c.dtype)
    W = jnp.zeros((poses.shape[0], n_c, 6), c.dtype)
    gc = jnp.zeros(n_c, c.dtype)
    V = jnp.zeros((poses.shape[0], 6, 6), c.dtype)
    gp = jnp.zeros((poses.shape[0], 6), c.dtype)
    cost = jnp.zeros((), c.dtype)
    for k in range(n_cams):
        own = (intr[k],) if k == 0 else (intr[k], ext[k - 1])
        idx = jnp.arange(k * ni, (k + 1) * ni)
        if k > 0:
            idx = jnp.concatenate([idx, n_int + 6 * (k - 1) + jnp.arange(6)])
        q = obs.q[k].reshape(poses.shape[0], -1)  # (views, points * 2)
        w = jnp.repeat(obs.weight[k], 2, axis=-1)

        def blocks(pose, q, w, own=own):
            r = (predict(pose, *own) - q) * w
            J = jax.jacfwd(predict, argnums=tuple(range(len(own) + 1)))(pose, *own)
            Jc = jnp.concatenate(J[1:], axis=1) * w[:, None]
            return r, Jc, J[0] * w[:, None]

        r, Jc, Jp = jax.vmap(blocks)(poses, q, w)
        U = U.at[idx[:, None], idx[None, :]].add(jnp.einsum("vmi,vmj->ij", Jc, Jc))
        W = W.at[:, idx, :].add(jnp.einsum("vmi,vmj->vij", Jc, Jp))
        gc = gc.at[idx].add(jnp.einsum("vmi,vm->i", Jc, r))
        V = V + jnp.einsum("vmi,vmj->vij", Jp, Jp)
        gp = gp + jnp.einsum("vmi,vm->vi", Jp, r)
        cost = cost + 0.5 * jnp.sum(r * r)
    return cost, (U, W, V, gc, gp)


def _masked(blocks, mc, mp):
    U, W, V, gc, gp = blocks
    U = U * mc[:, None] * mc[None, :] + jnp.diag(1.0 - mc)
    W = W * mc[None, :, None] * mp[:, None, :]
    V = V * mp[:, :, None] * mp[:, None, :] + jax.vmap(jnp.diag)(1.0 - mp)
    return U, W, V, gc * mc, gp * mp


def _schur_solve(blocks, lam):
    """Solve (J^T J + lam * diag(J^T J)) d = -J^T r by eliminating the view poses."""
    U, W, V, gc, gp = blocks
    eye6 = jnp.eye(6, dtype=U.dtype)
    Ud = U + lam * jnp.diag(jnp.maximum(jnp.diagonal(U), 1e-12))
    Vd = V + lam * jnp.maximum(jnp.diagonal(V, axis1=1, axis2=2), 1e-12)[:, :, None] * eye6
    Vinv = jnp.linalg.inv(Vd)
    WVinv = jnp.einsum("vij,vjk->vik", W, Vinv)
    S = Ud - jnp.einsum("vij,vkj->ik", WVinv, W)
    b = gc - jnp.einsum("vij,vj->i", WVinv, gp)
    dc = -jax.scipy.linalg.solve(S, b, assume_a="pos")
    dp = -jnp.einsum("vij,vj->vi", Vinv, gp + jnp.einsum("vij,i->vj", W, dc))
    return dc, dp


def solve(
    params: RigParams,
    obs: Observations,
    *,
    lensmodel: str,
    free: FreeMask | None = None,
    max_steps: int = 100,
    rtol: float = 1e-12,
) -> tuple[RigParams, LMInfo]:
    """Minimise the reprojection error of every observed target point over ``params``.

    SYNOPSIS
        params, info = solve(seed, obs, lensmodel="opencv5")

    Args:
        params: the starting point (a seed from ``seed_rig`` or a previous solve).
        obs: the observations (fixed shapes; ``weight`` 0 drops a point).
        lensmodel: the lens model of every camera.
        free: which parameters move (default all).
        max_steps: most LM iterations.
        rtol: stop once an accepted step lowers the cost by less than ``rtol * cost``.

    Returns:
        (params, info): the optimum and an ``LMInfo``. float64 throughout. Pure JAX: jit and
        vmap it over independent problems of the same shapes.
    """
    free = all_free(params) if free is None else free
    mc, mp = _split(free)
    c0, p0 = _split(params)

    def evaluate(c, poses):
        _, blocks = _normal_equations(c, poses, obs, params, lensmodel)
        return _masked(blocks, mc, mp)

    def cost_at(c, poses):
        p = _join(c, poses, params)
        return 0.5 * jnp.sum(reprojection_errors(p, obs, lensmodel=lensmodel) ** 2)

    def cond(state):
        step, *_, done = state
        return (step < max_steps) & ~done

    def body(state):
        step, c, poses, cost, blocks, stale, lam, nu, _ = state
        # the Jacobian is re-evaluated only after an accepted step (one trace of it in all)
        blocks = jax.lax.cond(stale, lambda: evaluate(c, poses), lambda: blocks)
        U, W, V, gc, gp = blocks
        dc, dp = _schur_solve(blocks, lam)
        c_new, p_new = c + dc, poses + dp
        cost_new = cost_at(c_new, p_new)
        # predicted decrease of the damped quadratic model (Nielsen): 0.5 d^T (lam D d - g)
        Dc = jnp.maximum(jnp.diagonal(U), 1e-12)
        Dp = jnp.maximum(jnp.diagonal(V, axis1=1, axis2=2), 1e-12)
        pred = 0.5 * (jnp.sum(dc * (lam * Dc * dc - gc)) + jnp.sum(dp * (lam * Dp * dp - gp)))
        rho = (cost - cost_new) / jnp.maximum(pred, 1e-300)
        accept = jnp.isfinite(cost_new) & (cost_new < cost)
        lam_new = jnp.where(
            accept, lam * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3), lam * nu
        )
        nu_new = jnp.where(accept, 2.0, 2.0 * nu)
        done = (accept & (cost - cost_new <= rtol * cost)) | (lam_new > 1e16) | (cost_new == 0)
        return (
            step + 1,
            jnp.where(accept, c_new, c),
            jnp.where(accept, p_new, poses),
            jnp.where(accept, cost_new, cost),
            blocks,
            accept,
            jnp.clip(lam_new, 1e-15, 1e20),
            nu_new,
            done,
        )

    blocks0 = jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(evaluate, c0, p0))
    state = (
        jnp.array(0),
        c0,
        p0,
        cost_at(c0, p0),
        blocks0,
        jnp.array(True),
        jnp.array(1e-3),
        jnp.array(2.0),
        jnp.array(False),
    )
    step, c, poses, cost, *_, done = jax.lax.while_loop(cond, body, state)
    return _join(c, poses, params), LMInfo(steps=step, cost=cost, converged=done)


def shared_covariance(
    params: RigParams, obs: Observations, *, lensmodel: str, free: FreeMask | None = None
) -> tuple[Float[Array, "n n"], Float[Array, ""]]:
    """Covariance of the shared parameters (intrinsics, then ``rt_cam_cam0``) at an optimum.

    ``sigma^2 * S^-1`` with S the Schur complement of the undamped J^T J (the marginal over
    the view poses) and ``sigma^2 = sum(r^2) / (n_residuals - n_free)``, the residual
    variance per coordinate. Fixed parameters get zero rows and columns.

    Returns:
        (covariance, sigma_px): order ``concat(intrinsics.ravel(), rt_cam_cam0.ravel())``.
    """
    free = all_free(params) if free is None else free
    mc, mp = _split(free)
    c, poses = _split(params)
    cost, raw = _normal_equations(c, poses, obs, params, lensmodel)
    U, W, V, _, _ = _masked(raw, mc, mp)
    Vinv = jnp.linalg.inv(V)
    S = U - jnp.einsum("vij,vjk,vlk->il", W, Vinv, W)
    seen = (jnp.sum(obs.weight, axis=(0, 2)) > 0)[:, None]  # views with any observation
    n_res = 2.0 * jnp.sum(obs.weight)
    n_free = jnp.sum(mc) + jnp.sum(mp * seen)
    sigma2 = 2.0 * cost / jnp.maximum(n_res - n_free, 1.0)
    cov = sigma2 * jnp.linalg.inv(S) * mc[:, None] * mc[None, :]
    return cov, jnp.sqrt(sigma2)
