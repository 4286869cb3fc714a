"""Warm hand-eye refinement on ViSP's Franka eye-in-hand set: binjax beside OpenCV and scipy.

    .venv/bin/python benchmarks/bench_handeye.py [--repeats 20]

Corners are detected once (8 views, 9x6 chessboard of 23.6 mm), with ViSP's intrinsics
(``franka_camera.xml``, no distortion). All three refine or solve the same thing:

- OpenCV: the five ``cv2.calibrateHandEye`` methods and the two
  ``cv2.calibrateRobotWorldHandEye`` methods from the solvePnP board poses (poses only).
- binjax: the jitted ``optimistix.LevenbergMarquardt`` solve of ``calibrate_handeye``
  (T_flange_cam0 and T_base_target, 12 parameters, plain least squares here so that the
  objective is scipy's), from the best closed form's seed; compiled beforehand.
  Also the whole ``calibrate_handeye`` (PnP, 7 closed forms, observability, the solve,
  covariance; without and with leave-one-view-out).
- scipy: ``scipy.optimize.least_squares`` (method "lm", 2-point Jacobian) of the same
  objective from the same seed, residuals vectorised in numpy.

Ratios are medians over interleaved repeats. Target: binjax's solve faster than scipy, with
the same or lower RMS (OpenCV's convention sqrt(mean(dx^2 + dy^2))).
"""

import argparse
import dataclasses
import re
import time
from pathlib import Path

import cv2
import jax
import numpy as np
import yaml
from _common import interleaved, ms, stats
from _common import table as fmt_table
from scipy.optimize import least_squares

import binjax.calib._handeye as he
from binjax.calib import HandeyeOptions, calibrate_handeye, consensus_pose
from binjax.calib._handeye_seed import _pnp
from binjax.detect import detect_images
from binjax.targets import load_target

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata" / "visp_franka_handeye"


def load_visp():
    folder = DATA / "eye-in-hand"
    if not folder.is_dir():
        raise SystemExit(f"real data not found: {folder}")
    target = load_target("chessboard_9x6_23.6mm")
    num = lambda p: int(re.findall(r"\d+", p.stem)[-1])  # noqa: E731
    images = sorted(folder.glob("franka_image-*.png"), key=num)
    dets = detect_images(images, target, progress=False)
    q = np.stack([d.q[np.argsort(d.ids)] for d in dets])
    T = []
    for p in images:
        v = np.ravel(
            yaml.safe_load((folder / f"franka_pose_rPe_{num(p)}.yaml").read_text())["data"]
        )
        Ti = np.eye(4)
        Ti[:3, :3], Ti[:3, 3] = cv2.Rodrigues(np.asarray(v[3:], float))[0], v[:3]
        T.append(Ti)
    xml = (folder / "franka_camera.xml").read_text()
    k = [float(re.search(f"<{n}>([^<]+)</{n}>", xml).group(1)) for n in ("px", "py", "u0", "v0")]
    intr = np.r_[k, np.zeros(5)]
    return q, np.ones(q.shape[:2]), np.asarray(target.points), np.stack(T), intr


def opencv_closed_forms(A, B):
    Ainv = np.linalg.inv(A)
    for name in ("TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS"):
        cv2.calibrateHandEye(
            A[:, :3, :3], A[:, :3, 3], B[:, :3, :3], B[:, :3, 3],
            method=getattr(cv2, f"CALIB_HAND_EYE_{name}"),
        )  # fmt: skip
    for name in ("SHAH", "LI"):
        cv2.calibrateRobotWorldHandEye(
            list(B[:, :3, :3]), list(B[:, :3, 3:]), list(Ainv[:, :3, :3]), list(Ainv[:, :3, 3:]),
            method=getattr(cv2, f"CALIB_ROBOT_WORLD_HAND_EYE_{name}"),
        )  # fmt: skip


def _R(r):
    """(3, 3) rotation matrix of a rotation vector (Rodrigues), numpy."""
    th = np.linalg.norm(r)
    if th < 1e-12:
        return np.eye(3)
    k = r / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def scipy_refine(A, q, p, intr, H0, G0):
    """least_squares over (rt_flange_cam, rt_base_target); residuals px, as binjax's."""
    Ainv = np.linalg.inv(A)
    fx, fy, cx, cy, k1, k2, p1, p2, k3 = intr

    def residuals(x):
        RH, tH, RG, tG = _R(x[0:3]), x[3:6], _R(x[6:9]), x[9:12]
        Rc = np.einsum("ji,njk,kl->nil", RH, Ainv[:, :3, :3], RG)
        tc = (np.einsum("nij,j->ni", Ainv[:, :3, :3], tG) + Ainv[:, :3, 3] - tH) @ RH
        pc = np.einsum("nij,pj->npi", Rc, p) + tc[:, None]
        x_, y_ = pc[..., 0] / pc[..., 2], pc[..., 1] / pc[..., 2]
        r2 = x_ * x_ + y_ * y_
        rad = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
        xd = x_ * rad + 2 * p1 * x_ * y_ + p2 * (r2 + 2 * x_ * x_)
        yd = y_ * rad + p1 * (r2 + 2 * y_ * y_) + 2 * p2 * x_ * y_
        return (np.stack([fx * xd + cx, fy * yd + cy], -1) - q).ravel()

    x0 = np.r_[
        cv2.Rodrigues(H0[:3, :3])[0].ravel(),
        H0[:3, 3],
        cv2.Rodrigues(G0[:3, :3])[0].ravel(),
        G0[:3, 3],
    ]
    sol = least_squares(residuals, x0, method="lm", xtol=1e-10, ftol=1e-10)
    r = sol.fun.reshape(-1, 2)
    return float(np.sqrt((r**2).sum(-1).mean())), sol.nfev


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    q, seen, p, A, intr = load_visp()
    kw = dict(mode="eye-in-hand", intrinsics=intr, lensmodel="opencv5", imagersize=(640, 480))
    print(f"ViSP eye-in-hand: {q.shape[0]} views x {q.shape[1]} corners")

    # capture binjax's first LM solve (data and seed) to time the solve alone
    captured = {}
    solve = he._solve

    def spy(d, y0, **k):
        captured.setdefault("call", (d, y0, k))
        return solve(d, y0, **k)

    he._solve = spy  # calibrate_handeye's solve rounds call the driver module's _solve
    opts = HandeyeOptions()
    res = calibrate_handeye(
        q, seen, p, A, options=dataclasses.replace(opts, loss="linear", max_rounds=1), **kw
    )
    he._solve = solve
    d, y0, k = captured["call"]
    B = _pnp(q, seen, p, intr, "opencv5")  # the board poses binjax's seeds came from
    H0 = np.array(res.closed_form_T[res.seed_method])
    G0 = consensus_pose(A @ H0 @ B)  # the same seed for scipy

    last = {}

    def binjax_solve():
        y, steps, ok = jax.block_until_ready(solve(d, y0, **k))
        last["steps"] = int(steps)

    def binjax_pipeline():
        no_loo = dataclasses.replace(opts, leave_one_out=False)
        last["res"] = calibrate_handeye(q, seen, p, A, options=no_loo, **kw)

    def binjax_pipeline_loo():
        last["res_loo"] = calibrate_handeye(q, seen, p, A, options=opts, **kw)

    def scipy_path():
        last["scipy"] = scipy_refine(A, q, p, intr, H0, G0)

    fns = {
        "OpenCV 7 closed forms": lambda: opencv_closed_forms(A, B),
        "binjax LM solve (jitted)": binjax_solve,
        "scipy least_squares (lm)": scipy_path,
        "binjax calibrate_handeye, no LOO": binjax_pipeline,
        "binjax calibrate_handeye + LOO": binjax_pipeline_loo,
    }
    for f in fns.values():  # compile / warm up (not timed)
        f()
    t0 = time.perf_counter()
    t = interleaved(fns, args.repeats)
    wall = time.perf_counter() - t0
    ref = stats(t["scipy least_squares (lm)"])[1]
    rows = [
        (name, ms(stats(ts)[0]), ms(stats(ts)[1]), f"{stats(ts)[1] / ref:.2f}x")
        for name, ts in t.items()
    ]
    print(
        f"\nwarm timings, {args.repeats} interleaved repeats ({wall:.1f} s),"
        " ratio = median / scipy median"
    )
    print(fmt_table(rows, ("path", "min", "median", "vs scipy")))
    rms_scipy, nfev = last["scipy"]
    r = last["res"]
    print(
        f"\nRMS (OpenCV convention): binjax {res.chain_rms_px():.6f} px (linear loss,"
        f" {last['steps']} LM steps), binjax default Huber {r.chain_rms_px():.6f} px,"
        f" scipy {rms_scipy:.6f} px ({nfev} evaluations); best closed form"
        f" {res.seed_method} {res.closed_form[res.seed_method]:.4f} px;"
        f" binjax LOO {last['res_loo'].loo_rms_px():.4f} px"
    )
    met = stats(t["binjax LM solve (jitted)"])[1] < ref and res.chain_rms_px() <= rms_scipy + 1e-6
    print(f"target binjax solve faster than scipy with <= RMS: {'MET' if met else 'NOT MET'}")


if __name__ == "__main__":
    main()
