"""64 synthetic stereo calibrations in ONE jit(vmap(solve)) call vs a Python loop over OpenCV.

    .venv/bin/python benchmarks/bench_vmap.py [--n 64] [--views 20] [--repeats 3]

Problems: ``synthetic_capture`` vmapped over N keys (DEFAULT_RIG, 640x480, opencv5, 0.3 px
noise, 20 views). A point is used where it lies inside 640x480 in both cameras (OpenCV's
stereoCalibrate takes one object-point list per view, so both sides get the same points).
binjax: (i) the vmapped solve alone from seeds computed beforehand with ``seed_rig``; (ii)
``seed_rig`` for all N plus the vmapped solve. OpenCV: per problem ``calibrateCamera`` x2 +
``stereoCalibrate(flags=0)``. Target: binjax >= 5x faster than the OpenCV loop.

Diagnostic rows (always): the same solves run one after another inside one jitted
``lax.map`` (no batching), to separate what vmap itself costs; and that ``lax.map`` split
over one XLA CPU device per core with ``shard_map`` (one jitted call, both cores busy).
"""

import argparse
import functools
import os
import sys
import time

# Split the host into one XLA device per core (before jax is imported) for the shard_map
# diagnostic row; the single-device rows are unaffected (they run on device 0).
if "jax" not in sys.modules:
    os.environ.setdefault(
        "XLA_FLAGS", f"--xla_force_host_platform_device_count={os.cpu_count() or 1}"
    )

import jax
import jax.numpy as jnp
import numpy as np
from _common import LENSMODEL, interleaved, opencv_stereo, rms_opencv, stats
from _common import table as fmt_table

import binjax.calib as bc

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


def solvers(n):
    """jit(vmap(solve)), jit(lax.map(solve)) and lax.map split over the CPU devices."""
    solve_one = functools.partial(bc.solve, lensmodel=LENSMODEL)

    def seq(s, o):
        return jax.lax.map(lambda a: solve_one(*a), (s, o))

    devices = jax.devices()
    n_dev = max(d for d in range(1, len(devices) + 1) if n % d == 0)
    mesh = jax.sharding.Mesh(np.array(devices[:n_dev]), ("b",))
    spec = jax.sharding.PartitionSpec("b")
    # check_vma=False: solve's initial Jacobian blocks are fresh zeros (not device-varying),
    # which shard_map's default check rejects
    shard = jax.shard_map(seq, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)
    return {
        "vmap": jax.jit(jax.vmap(solve_one)),
        "lax.map": jax.jit(seq),
        "shard": jax.jit(shard),
        "n_dev": n_dev,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--views", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n = args.n

    truth, q, w, p = make_problems(n, args.views)
    print(
        f"{n} problems: 2 cameras x {args.views} views x {p.shape[0]} points;"
        f" {int(w.sum())} of {w.size} observations inside {SIZE[0]}x{SIZE[1]} in both cameras"
    )
    obs = batched_obs(q, w, p)
    seeds = seed_all(q, w, p)
    sol = solvers(n)
    vsolve, msolve, ssolve = sol["vmap"], sol["lax.map"], sol["shard"]
    n_dev = sol["n_dev"]
    (params, info), t_vc = timed_first(vsolve, seeds, obs)
    _, t_mc = timed_first(msolve, seeds, obs)
    _, t_sc = timed_first(ssolve, seeds, obs)
    print(
        f"compile + first call (not in the table): vmapped {t_vc:.1f} s, lax.map {t_mc:.1f} s,"
        f" shard_map {t_sc:.1f} s"
    )

    cv = {}

    def opencv_loop():
        cv["out"] = [opencv_stereo(q[i], w[i], p, [SIZE, SIZE]) for i in range(n)]

    fns = {
        "seed_rig x N": lambda: seed_all(q, w, p),
        "vmap": lambda: jax.block_until_ready(vsolve(seeds, obs)),
        "seed+vmap": lambda: jax.block_until_ready(vsolve(seed_all(q, w, p), obs)),
        "lax.map": lambda: jax.block_until_ready(msolve(seeds, obs)),
        "shard": lambda: jax.block_until_ready(ssolve(seeds, obs)),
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
        "shard": f"diag: shard_map(lax.map) on {n_dev} CPU devices",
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


if __name__ == "__main__":
    main()
