"""First-call (compile) cost of binjax's jitted solve and of a whole first calibrate() call.

    .venv/bin/python benchmarks/bench_compile.py [--repeats 2]

The real OpenCV stereo corners are detected once here; every measurement then runs in a
fresh Python subprocess, so JAX's in-memory caches are cold. Measured per child: imports,
the first call of ``jax.jit(solve)`` on the real problem's shapes (2 cameras x 13 views x
54 points, opencv5; trace + lower + XLA compile + run, and the split from
``.lower()`` / ``.compile()`` in another child), and the whole first
``binjax.calib.calibrate(...)`` call (seed, solve, outlier round, covariance: every jitted
function it uses compiles). Then the same with JAX's persistent compilation cache
(``jax_compilation_cache_dir``): a first process fills an empty cache, a second process
reads it. Target: first call <= 10 s.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def child(mode: str, data: str, cache: str | None) -> dict:
    t0 = time.perf_counter()
    import jax

    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    import functools

    import jax.numpy as jnp
    import numpy as np

    import binjax.calib as bc

    out = {"import_s": time.perf_counter() - t0}
    d = np.load(data)
    q, seen, p, sizes = d["q"], d["seen"], d["p"], [tuple(s) for s in d["sizes"]]
    lensmodel = "opencv5"
    if mode == "calibrate":
        for key in ("first_s", "second_s"):
            t0, c0 = time.perf_counter(), time.process_time()
            cal = bc.calibrate(q, seen, p, lensmodel=lensmodel, imagersizes=sizes)
            out[key], out[key + "_cpu"] = time.perf_counter() - t0, time.process_time() - c0
        out["rms_px"] = cal.rms_px()
        return out
    t0 = time.perf_counter()
    seed = jax.tree.map(jnp.asarray, bc.seed_rig(q, seen, p, sizes, lensmodel=lensmodel))
    obs = bc.Observations(jnp.asarray(q), jnp.asarray(seen), jnp.asarray(p))
    out["seed_s"] = time.perf_counter() - t0
    solve = jax.jit(functools.partial(bc.solve, lensmodel=lensmodel))
    if mode == "solve":
        for key in ("first_s", "second_s"):
            t0, c0 = time.perf_counter(), time.process_time()
            jax.block_until_ready(solve(seed, obs))
            out[key], out[key + "_cpu"] = time.perf_counter() - t0, time.process_time() - c0
    elif mode == "calibrate-split":
        from binjax.calib import _calibrate

        free = bc.all_free(seed)
        jitted = {
            "solve": (_calibrate._solve, dict(free=free)),
            "errors": (_calibrate._errors, {}),
            "covariance": (_calibrate._covariance, dict(free=free)),
        }
        for name, (fn, kw) in jitted.items():
            t0 = time.perf_counter()
            lowered = fn.lower(seed, obs, lensmodel=lensmodel, **kw)
            t1 = time.perf_counter()
            lowered.compile()
            t2 = time.perf_counter()
            out[f"{name}_lower_s"], out[f"{name}_compile_s"] = t1 - t0, t2 - t1
    elif mode == "split":
        t0 = time.perf_counter()
        lowered = solve.lower(seed, obs)
        t1 = time.perf_counter()
        compiled = lowered.compile()
        t2 = time.perf_counter()
        jax.block_until_ready(compiled(seed, obs))
        t3 = time.perf_counter()
        out.update(trace_lower_s=t1 - t0, xla_compile_s=t2 - t1, run_s=t3 - t2)
    return out


def run_child(mode: str, data: str, cache: str | None = None) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", mode, "--data", data]
    if cache:
        cmd += ["--cache", cache]
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
    if res.returncode != 0:
        raise SystemExit(f"child {mode} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def med(xs):
    return statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=2, help="fresh processes per measurement")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--cache", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(child(args.child, args.data, args.cache)))
        return

    import numpy as np
    from _common import real_corners
    from _common import table as fmt_table

    q, seen, p, sizes = real_corners()
    print(f"real corners: {seen.shape[0]} cameras x {seen.shape[1]} views x {seen.shape[2]} points")
    with tempfile.TemporaryDirectory(prefix="binjax-bench-compile-") as tmp:
        data = str(Path(tmp) / "corners.npz")
        np.savez(data, q=q, seen=seen, p=p, sizes=np.asarray(sizes))
        cold = {m: [] for m in ("solve", "split", "calibrate", "calibrate-split")}
        warmcache = {"solve": [], "calibrate": []}
        fillcache = {"solve": [], "calibrate": []}
        for r in range(args.repeats):
            for m in cold:
                cold[m].append(run_child(m, data))
            for m in warmcache:
                cache = str(Path(tmp) / f"cache-{m}-{r}")
                fillcache[m].append(run_child(m, data, cache))
                warmcache[m].append(run_child(m, data, cache))

    def col(rs, key):
        return med([x[key] for x in rs])

    rows = [
        ("import jax + binjax.calib", f"{col(cold['solve'], 'import_s'):.2f} s", ""),
        ("seed_rig (first, in the child)", f"{col(cold['solve'], 'seed_s'):.2f} s", ""),
        (
            "jit(solve) first call",
            f"{col(cold['solve'], 'first_s'):.2f} s",
            f"target <= 10 s; CPU time {col(cold['solve'], 'first_s_cpu'):.2f} s",
        ),
        ("  of which trace + lower", f"{col(cold['split'], 'trace_lower_s'):.2f} s", ""),
        ("  of which XLA compile", f"{col(cold['split'], 'xla_compile_s'):.2f} s", ""),
        ("  of which run", f"{col(cold['split'], 'run_s'):.3f} s", ""),
        ("jit(solve) second call (warm)", f"{col(cold['solve'], 'second_s'):.3f} s", ""),
        (
            "calibrate() first call",
            f"{col(cold['calibrate'], 'first_s'):.2f} s",
            f"target <= 10 s; CPU time {col(cold['calibrate'], 'first_s_cpu'):.2f} s",
        ),
        *(
            (
                f"  calibrate's jit({name}): trace + lower / XLA compile",
                f"{col(cold['calibrate-split'], f'{name}_lower_s'):.2f} s"
                f" / {col(cold['calibrate-split'], f'{name}_compile_s'):.2f} s",
                "",
            )
            for name in ("solve", "errors", "covariance")
        ),
        ("calibrate() second call (warm)", f"{col(cold['calibrate'], 'second_s'):.3f} s", ""),
        (
            "persistent cache, 1st process: jit(solve) first call",
            f"{col(fillcache['solve'], 'first_s'):.2f} s",
            "fills the cache",
        ),
        (
            "persistent cache, 2nd process: jit(solve) first call",
            f"{col(warmcache['solve'], 'first_s'):.2f} s",
            f"{col(cold['solve'], 'first_s') / col(warmcache['solve'], 'first_s'):.1f}x faster",
        ),
        (
            "persistent cache, 1st process: calibrate() first call",
            f"{col(fillcache['calibrate'], 'first_s'):.2f} s",
            "fills the cache",
        ),
        (
            "persistent cache, 2nd process: calibrate() first call",
            f"{col(warmcache['calibrate'], 'first_s'):.2f} s",
            f"{col(cold['calibrate'], 'first_s') / col(warmcache['calibrate'], 'first_s'):.1f}x"
            " faster",
        ),
    ]
    print(f"\nfresh subprocesses, median of {args.repeats} each (wall clock)")
    print(fmt_table(rows, ("measurement", "time", "note")))
    for name, key in (("jit(solve)", "solve"), ("calibrate()", "calibrate")):
        t = col(cold[key], "first_s")
        print(f"target first {name} <= 10 s: {t:.2f} s -> {'MET' if t <= 10 else 'NOT MET'}")
    print(f"calibrate() RMS {col(cold['calibrate'], 'rms_px'):.6f} px (OpenCV convention)")


if __name__ == "__main__":
    main()
