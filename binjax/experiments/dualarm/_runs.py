"""The dual-arm runs: Tables 1 / 2 (distance accuracy), eq. 2's weights, the pick loop."""

import dataclasses

import cv2
import jax
import numpy as np
from tqdm import tqdm

from ...base import judge_suction
from ...pick import LocateOptions, cost_terms, fit_cost_weights, pick_success_fn
from ...synth import dualarm_pile, laser_distances, remove_object, schedule_picks
from ._cell import Cell, judge, locate, pick_bin, render
from ._settings import KINDS, Config


def table_runs(key, cell: Cell, cfg: Config, options: LocateOptions) -> list[dict]:
    """Tables 1 and 2: per run and kind, a bin of ``n_objects`` of that kind (Case 1
    cradles, Case 2 adapters), picked in the locator's priority order until ``per_run``
    objects were measured (attempts whose cup lands on an object). Each attempt locates
    the pair with every reading of ``cfg.scale_rules`` (the first drives the pile) and
    records, per reading, the measured distance and the laser's and true distance of the
    object under the cup.

    A bin where nothing more is located is followed by a fresh bin of the same kind (at
    most ``max_table_bins`` per run), so that every run measures ``per_run`` objects.

    Returns one dict per run and kind: ``run`` (1-based), ``kind``, ``bins`` (used),
    ``records`` {rule: [judge records]}.
    """
    out = []
    bar = tqdm(total=cfg.n_runs * len(KINDS) * cfg.per_run, desc="dualarm tables",
               unit="object", leave=False)  # fmt: skip
    for r in range(cfg.n_runs):
        for j, kind in enumerate(KINDS):
            k_run = jax.random.fold_in(jax.random.fold_in(key, r), j)
            recs = {rule: [] for rule in cfg.scale_rules}
            measured, n_bins = 0, 0
            while measured < cfg.per_run and n_bins < cfg.max_table_bins:
                k_pile, k_laser, k_img = jax.random.split(jax.random.fold_in(k_run, n_bins), 3)
                n_bins += 1
                scene = dualarm_pile(k_pile, n_objects=cfg.n_objects, kinds=[kind] * cfg.n_objects)
                laser = laser_distances(k_laser, scene, cell.rig,
                                        sigma_m=1e-3 * cfg.laser_sigma_mm)  # fmt: skip
                fails = 0
                for a in range(3 * cfg.n_objects):
                    if measured >= cfg.per_run or not np.asarray(scene.valid).any():
                        break
                    frame = render(jax.random.fold_in(k_img, a), scene, cell, light=cfg.light,
                                   supersample=cfg.table_supersample)  # fmt: skip
                    first = None
                    for rule in cfg.scale_rules:
                        opt = dataclasses.replace(options, scale_rule=rule)
                        top, dt = locate(cell, frame, opt)
                        rec = judge(cell, scene, frame, top, laser)
                        rec.update(time_ms=1e3 * dt, bin=n_bins)
                        recs[rule].append(rec)
                        first = rec if first is None else first
                    if is_measured(first):
                        measured += 1
                        bar.update(1)
                    if first["outcome"] == "picked":
                        scene, fails = remove_object(scene, first["k"]), 0
                    elif first["outcome"] == "no_pick":
                        break  # nothing located: the next bin of this run
                    else:
                        fails += 1
                        if fails >= cfg.max_failures:
                            break
            out.append({"run": r + 1, "kind": kind, "bins": n_bins, "records": recs})
    bar.close()
    return out


def is_measured(rec: dict) -> bool:
    """An attempt counts as a measured object when the located face is the object's top
    face: the cup's disc lies on it within the tilt allowance (``picked`` or ``z_error``);
    ``off_face`` / ``tilted`` are detection failures, not distance measurements."""
    return rec["k"] >= 0 and rec["outcome"] in ("picked", "z_error")


def distance_errors(tables: list[dict], rule: str, *, reference: str = "laser") -> dict:
    """Signed distance errors (mm, measured - reference) per kind and run over its
    measured objects (``is_measured``): {kind: [array per run]}. ``reference``: ``"laser"``
    (002's, aimed at the measured point), ``"true"`` (the render's truth there),
    ``"laser_centre"`` / ``"true_centre"`` (at the top face's centre)."""
    key = {"laser": "z_laser_mm", "true": "z_true_mm", "laser_centre": "z_centre_laser_mm",
           "true_centre": "z_centre_true_mm"}[reference]  # fmt: skip
    out = {kind: [] for kind in KINDS}
    for t in sorted(tables, key=lambda t: t["run"]):
        e = [r["z_meas_mm"] - r[key] for r in t["records"][rule] if is_measured(r)]
        out[t["kind"]].append(np.asarray(e, np.float64))
    return out


def table_statistics(errors: dict, *, offset: str) -> dict:
    """Per kind the runs' mean and std (ddof 1, as 002's Table 1 computes them) of |error|.

    ``offset``: ``"run1"`` (002's reading: the mean signed error of run 1, per kind, is the
    offset subtracted in every run; run 1 is then in-sample), or ``"none"`` (raw errors).
    Returns {kind: {"mean": [per run], "std": [per run], "offset_mm": float}}.
    """
    out = {}
    for kind, runs in errors.items():
        off = float(np.mean(runs[0])) if offset == "run1" and len(runs) and len(runs[0]) else 0.0
        a = [np.abs(e - off) for e in runs]
        out[kind] = {
            "mean": [float(x.mean()) if len(x) else float("nan") for x in a],
            "std": [float(x.std(ddof=1)) if len(x) > 1 else float("nan") for x in a],
            "offset_mm": off,
        }
    return out


def _candidate_outcomes(scene, top) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 2's terms of every candidate of a located frame and whether picking it succeeds
    (``judge_suction`` of its pose on the truth); (terms (n, 3), picked (n,), ok (n,))."""
    faces = top.faces
    terms = np.asarray(cost_terms(faces))
    ok = np.asarray(faces.ok, bool)
    slots = np.flatnonzero(np.asarray(scene.valid))
    T_obj, size = np.asarray(scene.T_base_obj)[slots], np.asarray(scene.size_m)[slots]
    T_pick = np.asarray(faces.T_base_pick)
    picked = np.array([ok[i] and judge_suction(T_obj, size, T_pick[i])[0] == "picked"
                       for i in range(len(ok))])  # fmt: skip
    return terms, picked, ok


def fit_weights(key, cell: Cell, cfg: Config, options: LocateOptions) -> dict:
    """Eq. 2's weights from simulated picks (002 tuned them "by many experiments"): the
    training bins are picked with ``options.weights``; on every located frame each usable
    candidate's pick is judged on the truth, and ``binjax.pick.fit_cost_weights`` maximises
    the fraction of frames whose eq. 3 choice would succeed. Returns the fit, the frames'
    count and the training loop's records (picked with the starting weights)."""
    terms, picked, oks, records = [], [], [], []

    def seen(scene, frame, top, rec):
        if top.found:
            t, p, o = _candidate_outcomes(scene, top)
            terms.append(t), picked.append(p), oks.append(o)

    for b in tqdm(range(cfg.n_train_bins), desc="dualarm weights (training bins)", leave=False):
        k_pile, k_img = jax.random.split(jax.random.fold_in(key, b))
        scene = dualarm_pile(k_pile, n_objects=cfg.n_objects)
        records += pick_bin(k_img, scene, cell, options, cfg, on_frame=seen)
    start = np.asarray(options.weights, np.float64)
    start = start / start.sum()
    if not terms:
        return {"weights": start.tolist(), "success": None, "start_success": None,
                "frames": 0, "evaluations": 0, "records": records}  # fmt: skip
    fn = pick_success_fn(terms, picked, ok_per_bin=oks)
    fit = fit_cost_weights(fn, grid_step=cfg.weight_grid)
    s0 = float(fn(start))
    # the grid's first maximum wins ties; with no strict gain there is no evidence to move
    better = float(fit.success) > s0 + 1e-12
    w = np.asarray(fit.weights) if better else start
    return {"weights": w.tolist(), "fitted": np.asarray(fit.weights).tolist(),
            "kept_start": not better, "success": float(fit.success), "start_success": s0,
            "frames": len(terms), "evaluations": int(fit.evaluations),
            "records": records}  # fmt: skip


def pick_loop(key, cell: Cell, cfg: Config, options: LocateOptions, *,
              desc: str = "dualarm pick loop") -> list[dict]:  # fmt: skip
    """The pick loop over ``cfg.n_bins`` mixed bins (``dualarm_pile``'s default kinds);
    per bin its attempts and the two arms' schedule of its successful picks
    (``binjax.synth.schedule_picks``, dispatched no faster than the vision's time)."""
    bins = []
    for b in tqdm(range(cfg.n_bins), desc=desc, unit="bin", leave=False):
        k_pile, k_img = jax.random.split(jax.random.fold_in(key, b))
        scene = dualarm_pile(k_pile, n_objects=cfg.n_objects)
        recs = pick_bin(k_img, scene, cell, options, cfg)
        p = np.array([r["p_base"] for r in recs if r["outcome"] == "picked"]).reshape(-1, 3)
        dt = float(np.median([r["time_ms"] for r in recs])) / 1e3 if recs else 0.0
        sched = schedule_picks(p, dispatch_s=dt)
        bins.append({"attempts": recs, "arm": sched.arm.tolist(), "share": sched.share.tolist(),
                     "cycle_s": sched.cycle_s, "makespan_s": sched.makespan_s})  # fmt: skip
    return bins


def example_frame(key, cell: Cell, cfg: Config, options: LocateOptions) -> dict:
    """The pick loop's first pair again (the same keys): scene, frame, its left rectified
    image and the ``TopFace``, for the figures and the rerun recording."""
    k_pile, k_img = jax.random.split(jax.random.fold_in(key, 0))
    scene = dualarm_pile(k_pile, n_objects=cfg.n_objects)
    frame = render(jax.random.fold_in(k_img, 0), scene, cell, light=cfg.light)
    top, _ = locate(cell, frame, options)
    left = cv2.remap(np.asarray(frame.images[0]), *cell.maps[0], cv2.INTER_LINEAR)
    return {"scene": scene, "frame": frame, "top": top, "left_rect": left}
