"""Warm binjax stereo calibration vs OpenCV's pipeline on the real OpenCV stereo set.

    .venv/bin/python benchmarks/bench_stereo_real.py [--repeats 15]

Corners are detected once (13 pairs, 9x6 chessboard). binjax: ``seed_rig`` (numpy/OpenCV
closed forms) then the jitted structured-LM ``solve`` to convergence, no outlier rejection;
compiled beforehand (first-call cost is bench_compile.py's). OpenCV: ``calibrateCamera`` per
camera, then ``stereoCalibrate(flags=0)`` so the intrinsics are refined jointly. Both fit the
opencv5 model (OpenCV's default 5 coefficients) to the same points. Target: binjax <= 1.0x
OpenCV's time.
"""

import argparse
import functools
import time

import jax
import jax.numpy as jnp
import numpy as np
from _common import LENSMODEL, interleaved, ms, opencv_stereo, real_corners, rms_opencv, stats
from _common import table as fmt_table

import binjax.calib as bc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()

    q, seen, p_target, sizes = real_corners()
    n_cams, n_views, n_points = seen.shape
    print(f"real corners: {n_cams} cameras x {n_views} views x {n_points} points, {sizes[0]}")

    solve = jax.jit(functools.partial(bc.solve, lensmodel=LENSMODEL))
    timings = {"seed": [], "solve": []}
    cv_times = {}
    last = {}

    def binjax_path():
        t0 = time.perf_counter()
        seed = bc.seed_rig(q, seen, p_target, sizes, lensmodel=LENSMODEL)
        t1 = time.perf_counter()
        seed = jax.tree.map(jnp.asarray, seed)
        obs = bc.Observations(jnp.asarray(q), jnp.asarray(seen), jnp.asarray(p_target))
        params, info = jax.block_until_ready(solve(seed, obs))
        t2 = time.perf_counter()
        timings["seed"].append(t1 - t0)
        timings["solve"].append(t2 - t1)
        last.update(params=params, info=info, obs=obs)

    def opencv_path():
        last["cv"] = opencv_stereo(q, seen, p_target, sizes, cv_times)

    binjax_path()  # compile (not timed)
    opencv_path()
    for v in (*timings.values(), *cv_times.values()):
        v.clear()
    t = interleaved({"binjax": binjax_path, "opencv": opencv_path}, args.repeats)

    seed_min, seed_med = stats(timings["seed"])
    solve_min, solve_med = stats(timings["solve"])
    bj_min, bj_med = stats(t["binjax"])
    cv_min, cv_med = stats(t["opencv"])
    rows = [
        ("binjax seed_rig", ms(seed_min), ms(seed_med), f"{seed_med / cv_med:.2f}x"),
        ("binjax solve (jitted)", ms(solve_min), ms(solve_med), f"{solve_med / cv_med:.2f}x"),
        ("binjax seed + solve", ms(bj_min), ms(bj_med), f"{bj_med / cv_med:.2f}x"),
        *(
            (f"OpenCV {k}", ms(stats(v)[0]), ms(stats(v)[1]), f"{stats(v)[1] / cv_med:.2f}x")
            for k, v in (
                ("calibrateCamera x2", cv_times["calibrateCamera"]),
                ("stereoCalibrate", cv_times["stereoCalibrate"]),
            )
        ),
        ("OpenCV calib x2 + stereo", ms(cv_min), ms(cv_med), "1.00x"),
    ]
    print(f"\nwarm timings, {args.repeats} interleaved repeats (ratio = median / OpenCV median)")
    print(fmt_table(rows, ("path", "min", "median", "vs OpenCV")))

    params, info, obs = last["params"], last["info"], last["obs"]
    err = np.asarray(bc.reprojection_errors(params, obs, lensmodel=LENSMODEL))
    rms_cv, K0, D0, K1, D1, R, T, r0, r1 = last["cv"]
    intr = np.asarray(params.intrinsics)
    cv_intr = np.stack(
        [np.r_[K[0, 0], K[1, 1], K[0, 2], K[1, 2], D.ravel()] for K, D in ((K0, D0), (K1, D1))]
    )
    baseline_bj = float(np.linalg.norm(np.asarray(params.rt_cam_cam0)[0, 3:]))
    baseline_cv = float(np.linalg.norm(T))
    print(
        f"\nRMS (OpenCV convention sqrt(mean(dx^2+dy^2))): binjax {rms_opencv(err, seen):.7f} px"
        f"  OpenCV stereoCalibrate {rms_cv:.7f} px  (diff {rms_opencv(err, seen) - rms_cv:+.1e};"
        f" per-camera calibrateCamera alone:"
        f" {r0:.4f}, {r1:.4f})"
    )
    print(
        f"binjax: {int(info.steps)} LM steps, converged {bool(info.converged)};"
        f"  max |fx,fy,cx,cy diff| {np.max(np.abs(intr[:, :4] - cv_intr[:, :4])):.2e} px;"
        f"  baseline {1e3 * baseline_bj:.4f} mm vs {1e3 * baseline_cv:.4f} mm"
    )
    met = bj_med <= cv_med
    print(
        f"\ntarget binjax (seed + solve) <= 1.0x OpenCV: {bj_med / cv_med:.2f}x ->"
        f" {'MET' if met else 'NOT MET'}  (solve alone {solve_med / cv_med:.2f}x)"
    )


if __name__ == "__main__":
    main()
