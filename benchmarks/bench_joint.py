"""The joint fit, warm, beside the sequential chain and scipy on the same objective.

    .venv/bin/python benchmarks/bench_joint.py [--repeats 5] [--robot arm|scara]

Data: ``binjax reproduce joint --quick``'s size (``synthetic_joint``: 12 robot views of a
9x6 chessboard in both cameras, 12 touch-offs in 3 bin images; SCARA: 10 bench views more).
Everything is compiled beforehand; interleaved repeats, medians.

- sequential: ``fit_sequential`` (``calibrate`` with OpenCV seeds and outlier rounds, then
  ``calibrate_handeye``: PnP, seven closed forms, observability, LM rounds, covariance);
- joint: ``fit_joint`` from that seed (observability, three LM rounds, covariance);
- joint LM: one jitted ``optimistix.LevenbergMarquardt`` solve of the joint objective from
  the seed, and beside it ``scipy.optimize.least_squares`` (method "trf", ``x_scale="jac"``)
  of the same residuals with the same jitted Jacobian, from the same point, to the same cost.
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np
from _common import interleaved, ms, stats
from _common import table as fmt_table
from scipy.optimize import least_squares

from binjax.experiments.joint import QUICK, _draw
from binjax.joint import _fit, _model, fit_joint, fit_sequential


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--robot", choices=("arm", "scara"), default="arm")
    args = ap.parse_args()
    case = args.robot
    mode = "eye-in-hand" if case == "arm" else "eye-to-hand"
    key = jax.random.key(0)
    data, truth, _ = _draw(key, QUICK, case)
    height = None if case == "arm" else float(truth.T_anchor_target[2, 3])
    lens = "opencv5"

    def seq():
        return fit_sequential(data, mode=mode, lensmodel=lens, target_height_m=height)

    s = seq()
    d = _fit.problem_data(
        data, intrinsics=s.intrinsics, rt_cam_cam0=s.rt_cam_cam0, H=s.T_hand_eye,
        G=s.T_anchor_target, rt_bench=s.rt_bench,
    )  # fmt: skip
    dj = _fit._jax(d)
    n = _model.n_params(dj)
    y0 = jnp.zeros(n)
    J0 = np.asarray(_model.jacobian_jit(y0, dj, mode=mode, lensmodel=lens))
    norms = np.linalg.norm(J0, axis=0)
    scale = jnp.asarray(1.0 / np.where(norms > 0, norms, 1.0))

    def lm():
        y, _, _ = _fit._solve(dj, y0, scale, mode=mode, lensmodel=lens, max_steps=200)
        return jax.block_until_ready(y)

    def res_np(y):
        return np.asarray(_model.residuals_jit(jnp.asarray(y), dj, mode=mode, lensmodel=lens))

    def jac_np(y):
        return np.asarray(_model.jacobian_jit(jnp.asarray(y), dj, mode=mode, lensmodel=lens))

    def sp():
        return least_squares(res_np, np.zeros(n), jac=jac_np, method="trf", x_scale="jac",
                             ftol=1e-12, xtol=1e-12, gtol=1e-12)  # fmt: skip

    def joint():
        return fit_joint(data, mode=mode, lensmodel=lens, seed=s)

    # warm everything, and check the two solvers reach the same cost
    y_lm, y_sp = np.asarray(lm()), sp().x
    c_lm, c_sp = 0.5 * (res_np(y_lm) ** 2).sum(), 0.5 * (res_np(y_sp) ** 2).sum()
    joint()
    t = time.perf_counter()
    times = interleaved(
        {"sequential": seq, "joint": joint, "joint LM (optimistix)": lm, "scipy trf": sp},
        args.repeats,
    )
    wall = time.perf_counter() - t
    med = {k: stats(v)[1] for k, v in times.items()}
    rows = [
        (k, ms(stats(v)[0]), ms(med[k]), f"{med[k] / med['sequential']:.2f}x",
         f"{med[k] / med['scipy trf']:.2f}x")
        for k, v in times.items()
    ]  # fmt: skip
    print(f"{case} ({mode}), {n} parameters, {J0.shape[0]} residual rows,"
          f" {args.repeats} interleaved repeats ({wall:.0f} s)")  # fmt: skip
    print(fmt_table(rows, ("path", "min", "median", "vs sequential", "vs scipy")))
    print(f"final cost: optimistix {c_lm:.6f}, scipy {c_sp:.6f} (relative {c_lm / c_sp - 1:+.2e})")


if __name__ == "__main__":
    main()
