"""64 synthetic stereo calibrations in ONE jit(vmap(solve)) call vs a Python loop over OpenCV.

    .venv/bin/python benchmarks/bench_vmap.py [--n 64] [--views 20] [--repeats 3] [--investigate]

Problems: ``synthetic_capture`` vmapped over N keys (DEFAULT_RIG, 640x480, opencv5, 0.3 px
noise, 20 views). A point is used where it lies inside 640x480 in both cameras (OpenCV's
stereoCalibrate takes one object-point list per view, so both sides get the same points).
binjax: (i) the vmapped solve alone from seeds computed beforehand with ``seed_rig``; (ii)
``seed_rig`` for all N plus the vmapped solve. OpenCV: per problem ``calibrateCamera`` x2 +
``stereoCalibrate(flags=0)``. Target: binjax >= 5x faster than the OpenCV loop.

Diagnostic row (always): the same solves run one after another inside one jitted
``lax.map`` (no batching), to separate what vmap itself costs. ``--investigate`` adds: the
lockstep cost of the batched while_loop, the per-problem cost of one Jacobian evaluation at
batch 1 vs N, and the prototype Jacobian of ``_proto_normal_equations.py`` monkeypatched in.
"""

import argparse
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from _common import LENSMODEL, interleaved, opencv_stereo, rms_opencv, stats
from _common import table as fmt_table

import binjax.calib as bc
from binjax.calib import _lm

SIZE = (640, 480)


def make_problems(n, n_views):
    keys = jax.random.split(jax.random.key(0), n)
    capture = jax.vmap(lambda k: bc.synthetic_capture(k, n_views=n_views, noise_px=0.3))
    truth, _, q = jax.block_until_ready(capture(keys))
    q = np.asarray(q)
    inside = (q[..., 0] >= -0.5) & (q[..., 0] <= SIZE[0] - 0.5)
    inside &= (q[..., 1] >= -0.5) & (q[..., 1] <= SIZE[1] - 0.5)
    w = np.broadcast_to(inside.all(axis=1, keepdims=True), inside.shape).astype(np.float64)
    q = np.where(w[..., None] > 0, q, 0.0)
    return truth, q, w, np.asarray(bc.chessboard_points())


def seed_all(q, w, p):
    seeds = [bc.seed_rig(q[i], w[i], p, [SIZE, SIZE], lensmodel=LENSMODEL) for i in range(len(q))]
    return jax.tree.map(lambda *x: jnp.asarray(np.stack(x)), *seeds)


def batched_obs(q, w, p):
    n = len(q)
    return bc.Observations(jnp.asarray(q), jnp.asarray(w), jnp.broadcast_to(p, (n, *p.shape)))


def timed_first(f, *a):
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(*a))
    return out, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--investigate", action="store_true")
    args = ap.parse_args()
    n = args.n

    truth, q, w, p = make_problems(n, args.views)
    print(
        f"{n} problems: 2 cameras x {args.views} views x {p.shape[0]} points;"
        f" {int(w.sum())} of {w.size} observations inside {SIZE[0]}x{SIZE[1]} in both cameras"
    )
    obs = batched_obs(q, w, p)
    seeds = seed_all(q, w, p)
    solve_one = functools.partial(bc.solve, lensmodel=LENSMODEL)
    vsolve = jax.jit(jax.vmap(solve_one))
    msolve = jax.jit(lambda s, o: jax.lax.map(lambda a: solve_one(*a), (s, o)))
    (params, info), t_vc = timed_first(vsolve, seeds, obs)
    _, t_mc = timed_first(msolve, seeds, obs)
    print(f"compile + first call: vmapped {t_vc:.1f} s, lax.map {t_mc:.1f} s (not in the table)")

    cv = {}

    def opencv_loop():
        cv["out"] = [opencv_stereo(q[i], w[i], p, [SIZE, SIZE]) for i in range(n)]

    fns = {
        "seed_rig x N": lambda: seed_all(q, w, p),
        "vmap": lambda: jax.block_until_ready(vsolve(seeds, obs)),
        "seed+vmap": lambda: jax.block_until_ready(vsolve(seed_all(q, w, p), obs)),
        "lax.map": lambda: jax.block_until_ready(msolve(seeds, obs)),
        "opencv": opencv_loop,
    }
    t = interleaved(fns, args.repeats)
    med = {k: stats(v)[1] for k, v in t.items()}
    cvm = med["opencv"]
    labels = {
        "seed_rig x N": f"seed_rig x{n} (numpy/OpenCV)",
        "vmap": "(i) jit(vmap(solve)), seeds given",
        "seed+vmap": f"(ii) seed_rig x{n} + jit(vmap(solve))",
        "lax.map": "diag: jit(lax.map(solve)), sequential",
        "opencv": f"OpenCV loop x{n} (calib x2 + stereo)",
    }
    rows = [
        (labels[k], f"{stats(t[k])[0]:.2f} s", f"{med[k]:.2f} s", f"{cvm / med[k]:.2f}x")
        for k in fns
    ]
    print(f"\nwarm timings for {n} problems, {args.repeats} interleaved repeats")
    print(fmt_table(rows, ("path", "min", "median", "OpenCV / this")))

    err = np.asarray(
        jax.vmap(functools.partial(bc.reprojection_errors, lensmodel=LENSMODEL))(params, obs)
    )
    rms_bj = np.array([rms_opencv(err[i], w[i]) for i in range(n)])
    rms_cv = np.array([o[0] for o in cv["out"]])
    steps = np.asarray(info.steps)
    print(
        f"\nconverged {int(np.asarray(info.converged).sum())}/{n}; LM steps min {steps.min()}"
        f" mean {steps.mean():.1f} max {steps.max()};  RMS binjax - OpenCV: max |diff|"
        f" {np.max(np.abs(rms_bj - rms_cv)):.2e} px (mean RMS {rms_bj.mean():.4f} px); binjax"
        f" <= OpenCV + 1e-6 in {int(np.sum(rms_bj <= rms_cv + 1e-6))}/{n}"
    )
    for key, name in (("vmap", "(i)"), ("seed+vmap", "(ii)")):
        r = cvm / med[key]
        print(
            f"target >= 5x faster than the OpenCV loop, {name}: {r:.2f}x -> "
            f"{'MET' if r >= 5 else 'NOT MET'}"
        )

    if args.investigate:
        investigate(seeds, obs, info, med, vsolve, msolve)


def investigate(seeds, obs, info, med, vsolve, msolve):
    n = obs.q.shape[0]
    steps = np.asarray(info.steps)
    print("\n--- investigation ---")
    print(
        f"lockstep: a batched while_loop runs until the slowest problem stops ({steps.max()}"
        f" iterations for all) vs {steps.mean():.2f} on average: x{steps.max() / steps.mean():.2f}"
        " work. Under vmap the lax.cond around the Jacobian becomes a select, so the"
        " Jacobian is evaluated at every iteration, rejected steps included."
    )

    def ne(fn):
        def f(s, o):
            c, poses = _lm._split(s)
            return fn(c, poses, o, s, LENSMODEL)

        return f

    from _proto_normal_equations import normal_equations_fast

    s0, o0 = jax.tree.map(lambda x: x[0], seeds), jax.tree.map(lambda x: x[0], obs)
    a = jax.jit(ne(_lm._normal_equations))(s0, o0)
    b = jax.jit(ne(normal_equations_fast))(s0, o0)
    rel = max(
        float(jnp.max(jnp.abs(x - y)) / jnp.max(jnp.abs(x)))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    )
    print(f"prototype normal equations == binjax's: max relative difference {rel:.1e}")
    fns = {}
    for tag, fn in (("binjax", _lm._normal_equations), ("prototype", normal_equations_fast)):
        one, batch = jax.jit(ne(fn)), jax.jit(jax.vmap(ne(fn)))
        jax.block_until_ready((one(s0, o0), batch(seeds, obs)))
        fns[f"{tag} B=1"] = lambda one=one: jax.block_until_ready(one(s0, o0))
        fns[f"{tag} B={n}"] = lambda batch=batch: jax.block_until_ready(batch(seeds, obs))
    te = interleaved(fns, 9)
    rows = []
    for k, v in te.items():
        per = stats(v)[1] / (n if k.endswith(f"B={n}") else 1)
        rows.append((k, f"{1e3 * per:.2f} ms"))
    print("\none Jacobian + normal-equation evaluation, median per problem:")
    print(fmt_table(rows, ("evaluation", "per problem")))

    # whole solves with the prototype monkeypatched in (binjax's file is not touched)
    orig = _lm._normal_equations
    _lm._normal_equations = normal_equations_fast
    try:
        solve_one = functools.partial(bc.solve, lensmodel=LENSMODEL)
        pv = jax.jit(jax.vmap(solve_one))
        pm = jax.jit(lambda s, o: jax.lax.map(lambda a: solve_one(*a), (s, o)))
        (pp, pinfo), tc = timed_first(pv, seeds, obs)
        jax.block_until_ready(pm(seeds, obs))
    finally:
        _lm._normal_equations = orig
    run = {
        "jit(vmap(solve)) binjax": vsolve,
        "jit(vmap(solve)) prototype": pv,
        "jit(lax.map(solve)) binjax": msolve,
        "jit(lax.map(solve)) prototype": pm,
    }
    tp = interleaved(
        {k: (lambda f=f: jax.block_until_ready(f(seeds, obs))) for k, f in run.items()}, 3
    )
    cvm = med["opencv"]
    print(
        f"\nprototype whole solve ({n} problems; compile + first vmapped call {tc:.1f} s;"
        f" same costs: max |diff| {float(jnp.max(jnp.abs(pinfo.cost - info.cost))):.1e});"
        " OpenCV loop median from the main table"
    )
    rows = [(k, f"{stats(v)[1]:.2f} s", f"{cvm / stats(v)[1]:.2f}x") for k, v in tp.items()]
    print(fmt_table(rows, ("path", "median", "OpenCV / this")))


if __name__ == "__main__":
    main()
