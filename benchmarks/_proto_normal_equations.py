"""PROTOTYPE of a suggested change to ``binjax/calib/_lm.py`` (binjax itself is not edited).

``normal_equations_fast`` is a drop-in for ``binjax.calib._lm._normal_equations`` with the
same inputs and outputs (agreement ~1e-12 relative, checked by ``bench_vmap.py
--investigate``). It is cheaper because:

1. Per camera, ``jax.jacfwd`` runs over that camera's own intrinsics, its ``rt_cam_cam0`` and
   the view pose only (15 tangents for camera 0, 21 for the others) instead of over the
   whole shared vector c plus the pose (30 tangents) for every camera's residuals: each
   camera's residuals do not depend on the other cameras' intrinsics or extrinsics.
2. Target points go through two rigid transforms (pose, then rt_cam_cam0) instead of
   ``compose_rt`` -> ``r_from_R`` -> ``R_from_r``: no rotation-matrix -> vector round trip,
   whose argmax / dynamic-index branch (near-pi case) becomes gathers under vmap/jacfwd.
3. U, W and gc are accumulated per camera block instead of from a zero-padded Jc.

``bench_vmap.py --investigate`` monkeypatches it in (for the measurement only).
"""

import jax
import jax.numpy as jnp

from binjax.camera import project
from binjax.lie import transform_point_rt


def normal_equations_fast(c, poses, obs, like, lensmodel):
    """Same contract as ``binjax.calib._lm._normal_equations``."""
    n_cams, ni = like.intrinsics.shape
    n_int = n_cams * ni
    n_c = c.shape[0]
    intr = c[:n_int].reshape(n_cams, ni)
    ext = c[n_int:].reshape(n_cams - 1, 6)
    p_target = obs.p_target
    tp = jax.vmap(transform_point_rt, (None, 0))

    def pred0(a, pose):
        return project(tp(pose, p_target), a, lensmodel=lensmodel).reshape(-1)

    def predk(a, e, pose):
        return project(tp(e, tp(pose, p_target)), a, lensmodel=lensmodel).reshape(-1)

    U = jnp.zeros((n_c, n_c), c.dtype)
    W = jnp.zeros((poses.shape[0], n_c, 6), c.dtype)
    gc = jnp.zeros(n_c, c.dtype)
    V, gp, cost = 0.0, 0.0, 0.0
    for k in range(n_cams):
        qk = obs.q[k].reshape(obs.q.shape[1], -1)  # (views, points * 2)
        wk = jnp.repeat(obs.weight[k], 2, axis=-1)  # (views, points * 2)
        if k == 0:
            f, fixed, idx = pred0, (intr[0],), jnp.arange(ni)
        else:
            s = n_int + (k - 1) * 6
            f, fixed = predk, (intr[k], ext[k - 1])
            idx = jnp.concatenate([jnp.arange(k * ni, (k + 1) * ni), jnp.arange(s, s + 6)])

        def blocks(pose, q, w, f=f, fixed=fixed):
            n = len(fixed)
            pred = f(*fixed, pose)
            J = jax.jacfwd(f, argnums=tuple(range(n + 1)))(*fixed, pose)
            Jc = jnp.concatenate(J[:n], axis=1) * w[:, None]
            return (pred - q) * w, Jc, J[n] * w[:, None]

        r, Jc, Jp = jax.vmap(blocks)(poses, qk, wk)
        U = U.at[idx[:, None], idx[None, :]].add(jnp.einsum("vmi,vmj->ij", Jc, Jc))
        W = W.at[:, idx, :].add(jnp.einsum("vmi,vmj->vij", Jc, Jp))
        gc = gc.at[idx].add(jnp.einsum("vmi,vm->i", Jc, r))
        V = V + jnp.einsum("vmi,vmj->vij", Jp, Jp)
        gp = gp + jnp.einsum("vmi,vm->vi", Jp, r)
        cost = cost + 0.5 * jnp.sum(r * r)
    return cost, (U, W, V, gc, gp)
