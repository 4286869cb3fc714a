"""Paper 003 (Faibish et al., "Eye-hand system for automated paper recycling"), reproduced on
binjax's rendered conveyor: the circle-cube calibration, sub-frames, the centroid stereo,
shape + texture features, four classifiers and a non-linear one, the cost that sends an
uncertain object to the ultrasonic probe, the fusion, and the sorting line's rate and purity.

World (``binjax.synth``): ``rig("faibish")`` (two fixed colour cameras, 640 x 480, 4.8 mm
lenses on an assumed 10 um pitch, 1.10 m over the belt, 300 mm apart), light ``conveyor``
(one high, even light; the paper's "two uniform lights"), ``sort_objects`` / ``sort_frames``
(classes A office paper incl. piles of 1-50 sheets and books, B newsprint, C magazine,
D cardboard, E non-paper: film, metal, cloth, wood; ``per_frame`` objects a frame), rendered
``supersample`` x ``supersample`` rays a pixel so print averages instead of aliasing. The
empty belt's reference is the median of ``n_reference`` empty frames.

Pipeline (the paper's steps, ``binjax.recycle`` / ``binjax.texture`` / ``binjax.classify``):
1. ``object_masks`` of each image against its reference (4 x 4 sub-frames; occupied ones
   only; components merged across sub-frame bounds; Otsu with the colour rule for dark
   objects), then a 2 px closing and hole filling (``Config.close_px`` / ``fill_holes``, for
   every row: the paper gets one blob an object; at 2.3 mm a pixel dark print would split a
   sheet, and a split object's piece is scored as the object).
2. Left / right objects paired by the calibrated epipolar geometry (the paper: "without
   matching" of features; the blobs still have to be paired when a frame holds several: the
   right blob nearest the left centroid's epipolar line, areas within a factor 2).
3. Position: ``centroid_stereo`` of the two centroids. Paper row: centroids of the distorted
   pixels with the pinhole P (the paper's model is a pinhole). binjax row: ``ray_centroid``
   (the mean of the undistorted rays) mapped to the pinhole image.
4. Orientation: ``hough_orientation`` of the left mask; the image direction taken to the belt
   plane through the calibrated camera (yaw in the base frame, modulo 180 deg; objects whose
   sides differ by < 15 % are not scored: their long side is not defined).
5. Features: ``binjax.texture.object_features`` of the left image's gray (mean of RGB): 4
   shape + 7 Table 1 texture features (16 gray levels). Standardised by the learning set's
   mean and std for the distance-based classifiers (nearest neighbour, condensed NN,
   perceptron, MLP); LDA is scale-free.
6. Classifiers fitted on the learning set (``n_learn`` objects, the paper's 50), scored on
   ``n_test`` held-out objects (other keys): 5-class accuracy, "paper missed" (a paper grade
   A-D called E) and "non-paper as paper" (E called A-D), as the paper counts them.
7. Decision: ``decide`` (Fisher distances ratio, threshold 1.2): an uncertain object goes
   to the probe (``probe_reads``: 10 reads at 2 Hz at the estimated pick point; both pads
   must be on the object), filtered by ``msr_filter``; ``fuse`` with the paper window fitted
   on the learning set's probe readings (the widest window holding no learning-set
   non-paper reading, around the paper readings: the paper's "ultrasonic threshold" is a
   tuned parameter). Fused: PAPER / NON_PAPER / REJECT per object.
8. The line: the arm picks every object fused PAPER (``choose_cells`` on the estimated
   footprint: an object too small for one cell is not picked), ``arm_cycle_s`` a pick and
   ``probe_s`` more for a probed object; picks per minute = picks / arm time (the arm the
   bottleneck) and purity = paper among the picked, beside ZenRobotics' Heavy Picker
   (2,000-2,300 picks/h, up to 98 % purity) and AMP Cortex (60-80 picks/min).

Run directory (``_export.run_files``, ``OUT/faibish/``): what ``binjax export --from`` turns
into a ``sorting`` bundle (binjax's row: the calibrated rig, the cube's eye-to-hand transform,
the empty-belt references, Fisher + colour, the belt's velocity and the latency as the lead,
the pick zone as the envelope) and held-out belt frames with their truth for ``binjax serve``
and ``binjax robot-sim --belt``. ``_export.sort_frame`` is the JAX path of one frame that the
runtime's numpy twin is held to (the golden pair's pick, tests/test_sorting_runtime.py).

Calibration (``calibrate``): ``n_cube_views`` views of the 50 cm circle cube held by a 6-axis
arm (a 4-axis SCARA cannot tilt the cube to show three faces); per camera Tsai's two-step
method on one view (the paper's path; f error reported), the stereo rig by ``binjax.calib.
calibrate`` (Tsai seeds, one LM over both cameras), and the camera-to-robot transform by
``calibrate_handeye`` (eye-to-hand) from the same views' robot poses. Ablation, the paper's
chain: a hand-measured camera-to-robot transform (``measured_error``: 5 mm and 0.5 deg off)
and no belt prediction during the latency.
"""

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from ...classify import (
    ALPHA,
    PAPER,
    REJECT,
    choose_cells,
    decide,
    fit_lda,
    fuse,
    predict_lda,
    transform_lda,
)
from ...synth import (
    PAPER_LABELS,
    belt_003,
    sort_objects,
)
from .._report import ExperimentResult, metric, table_md
from ._calib import calibrate_cube
from ._classify import _class_list, fit_classifiers, fit_delay_window, probe_objects, rates
from ._config import (
    CLASSIFIER_TEXT,
    PAPER_ORIENTATION_DEG,
    PAPER_POSITION_MM,
    PAPER_RATES,
    SCARA_TARGET,
)
from ._config import CLASSIFIERS as CLASSIFIERS
from ._config import NAME as NAME
from ._config import PAPER_SUBFRAME_MS as PAPER_SUBFRAME_MS
from ._config import QUICK as QUICK
from ._config import SMOKE as SMOKE
from ._config import Config as Config
from ._config import check_config as check_config
from ._export import run_files, time_runtime
from ._figures import _figure, _frame_figure
from ._observe import observe as observe


def _line(cfg: Config, sort: dict, cells, paper_t) -> dict:
    """The sorting line: every object fused PAPER that at least one cell can hold is picked
    (``arm_cycle_s`` each), every probed object costs ``probe_s``; the arm is the bottleneck."""
    fused, us = sort["fused"], sort["us"]
    picked = (fused == PAPER) & (cells > 0)
    arm_s = cfg.arm_cycle_s * picked.sum() + cfg.probe_s * us.sum()
    return {
        "picked": int(picked.sum()),
        "purity": float(np.mean(paper_t[picked])) if picked.any() else np.nan,
        "picks_per_minute": float(60.0 * picked.sum() / arm_s) if arm_s > 0 else np.nan,
        "picks_per_minute_without_probing": 60.0 / cfg.arm_cycle_s,
        "paper_recovered": float(np.sum(picked & paper_t) / max(paper_t.sum(), 1)),
        "too_small_for_a_cell": int(np.sum((fused == PAPER) & (cells == 0))),
        "cells": {str(k): int(np.sum(cells[fused == PAPER] == k)) for k in (0, 1, 2, 4)},
        "unknown_picked": int(np.sum(picked & (np.asarray(sort["dec"].label) < 0))),
    }


def run(cfg: Config, *, key, progress: bool = True) -> ExperimentResult:
    """Calibrate on the cube, render the learning and held-out belts, classify, decide,
    probe, fuse and run the line (module docstring), with PRNG ``key`` (deterministic).

    Returns:
        ExperimentResult: markdown (calibration, classifier table beside the paper's rates,
        fusion, position and orientation beside the paper's, timing, the line beside the
        sorting anchors, claims), figure ``classes_positions``, results and metrics
        (``paper_missed_rate``, ``nonpaper_as_paper_rate``, ``paper_correct_rate_fused``,
        ``position_error_mm_median``, ``orientation_error_deg_median``, ``subframe_time_ms``,
        ``purity``, ``picks_per_minute``, ...).
    """
    check_config(cfg)
    t_start = time.perf_counter()
    k_cal, k_learn, k_test, k_obs_l, k_obs_t, k_fit, k_pr_l, k_pr_t = jax.random.split(key, 8)
    cal = calibrate_cube(cfg, k_cal, progress=progress)
    chains = cal["chains"]
    learn = sort_objects(k_learn, cfg.n_learn)
    test = sort_objects(k_test, cfg.n_test)
    ol = observe(cfg, k_obs_l, learn, chains, desc="learning belt", progress=progress)
    ot = observe(cfg, k_obs_t, test, chains, desc="held-out belt", progress=progress)
    li = np.flatnonzero(ol["found"])
    ti = np.flatnonzero(ot["found"])
    Xl, yl = ol["features"][li], learn.label[li]
    Xt, yt = ot["features"][ti], test.label[ti]
    clf = fit_classifiers(cfg, k_fit, Xl, yl)
    preds = {name: clf["predict"][name](Xt) for name in CLASSIFIERS}
    table = {name: rates(p, yt) for name, p in preds.items()}
    train_err = {name: float(np.mean(clf["predict"][name](Xl) != yl)) for name in CLASSIFIERS}
    # binjax's row: the same Fisher discriminant with the objects' mean colour (CIE Lab) added
    Cl, Ct = ol["colour"][li], ot["colour"][ti]
    lda_bj = fit_lda(np.concatenate([Xl, Cl], 1), yl, shrinkage=clf["lda_shrinkage"])
    table["binjax_fisher_colour"] = rates(
        np.asarray(predict_lda(lda_bj, np.concatenate([Xt, Ct], 1))), yt
    )
    train_err["binjax_fisher_colour"] = float(
        np.mean(np.asarray(predict_lda(lda_bj, np.concatenate([Xl, Cl], 1))) != yl)
    )
    # the decision, the probe and the fusion, for the paper's model and binjax's
    probe_l = probe_objects(cfg, k_pr_l, learn, ol, li)
    window = fit_delay_window(probe_l["msr"][li], learn.paper[li])
    paper_t = np.isin(yt, PAPER_LABELS)
    lda = clf["models"]["fisher"]
    sorts = {}
    for name, model, X in (("paper", lda, Xt), ("binjax", lda_bj, np.concatenate([Xt, Ct], 1))):
        t0 = time.perf_counter()
        dec = decide(model, X, threshold=cfg.cost_threshold)
        jax.block_until_ready(dec.label)
        t_dec = (time.perf_counter() - t0) / max(len(ti), 1)
        behaviour = np.asarray(dec.behaviour)
        probed = ti[behaviour == ALPHA]
        probe_t = probe_objects(cfg, jax.random.fold_in(k_pr_t, len(sorts)), test, ot, probed)
        delays = np.where(behaviour == ALPHA, probe_t["msr"][ti], np.nan)
        fused = np.asarray(fuse(dec.label, dec.behaviour, delays, paper_labels=PAPER_LABELS,
                                delay_window=window, known_labels=model.classes))  # fmt: skip
        us = behaviour == ALPHA
        us_ok = (fused[us] == PAPER) == paper_t[us]
        sorts[name] = {
            "dec": dec, "behaviour": behaviour, "fused": fused, "probe": probe_t,
            "us": us, "t_decide": t_dec,
            "fusion": {
                "paper_correct_rate_fused": float(np.mean(fused[paper_t] == PAPER)),
                "nonpaper_taken_fused": int(np.sum(fused[~paper_t] == PAPER)),
                "nonpaper_taken_rate_fused": float(np.mean(fused[~paper_t] == PAPER)),
                "rejected": int(np.sum(fused == REJECT)),
                "probed": int(us.sum()),
                "probe_pads_off": int(np.sum(~probe_t["on"][probed])),
                "ultrasonic_correct_rate": float(np.mean(us_ok)) if us.any() else np.nan,
                "window_ns": list(window),
            },
        }  # fmt: skip
    dec, behaviour, fused = (sorts["paper"][k] for k in ("dec", "behaviour", "fused"))
    probe_t, us, t_decide = (sorts["paper"][k] for k in ("probe", "us", "t_decide"))
    fusion = sorts["paper"]["fusion"]
    # MSR against the plain mean where impulse outliers put the mean >= 10 ns off
    both = [(p["msr"], p["mean"], p["true"]) for p in (probe_l, probe_t)]
    msr, mean, true = (np.concatenate(z) for z in zip(*both, strict=True))
    w = np.isfinite(true) & np.isfinite(mean) & (np.abs(mean - true) >= 10.0)
    e = np.abs(msr[w] - true[w])
    msr_stats = {
        "windows_mean_10ns_off": int(w.sum()),
        "windows_probed": int(np.sum(np.isfinite(true))),
        "msr_abs_error_ns_median": float(np.median(e)) if w.any() else np.nan,
        "msr_abs_error_ns_p90": float(np.percentile(e, 90)) if w.any() else np.nan,
        "mean_abs_error_ns_median": float(np.median(np.abs(mean[w] - true[w])))
        if w.any()
        else np.nan,
    }
    # position and orientation at the pick
    v_belt = cfg.belt_speed_m_s * np.asarray(belt_003().T)[:3, 0]
    k_jit = jax.random.fold_in(key, 8)  # the pick-time errors: drawn from the run's key
    jitter = cfg.timing_jitter_s * np.asarray(jax.random.normal(k_jit, (len(test),)))
    p_true_pick = ot["true_p"] + (cfg.latency_s + jitter)[:, None] * v_belt
    est = {
        "paper centroids, calibrated chain, belt predicted": ot["positions"]["paper"]
        + cfg.latency_s * v_belt,
        "binjax plane-centroid stereo, calibrated chain, belt predicted": ot["positions"]["binjax"]
        + cfg.latency_s * v_belt,
        "paper centroids, measured transform, no belt prediction": ot["positions"]["measured"],
        "binjax plane-centroid stereo, the SCARA's eye-to-hand chain, belt predicted": ot[
            "positions"
        ]["scara"]
        + cfg.latency_s * v_belt,
        "binjax plane-centroid stereo, TRUE chain, belt predicted (diagnosis)": ot["positions"][
            "truth"
        ]
        + cfg.latency_s * v_belt,
    }
    pos_rows, pos_err = [], {}
    for name, p in est.items():
        e = 1e3 * np.abs(p[ti] - p_true_pick[ti])
        pos_err[name] = np.linalg.norm(e, axis=1)
        pos_rows.append(
            {
                "method": name,
                "x (mm)": float(np.median(e[:, 0])),
                "y (mm)": float(np.median(e[:, 1])),
                "z (mm)": float(np.median(e[:, 2])),
                "distance median (mm)": float(np.median(pos_err[name])),
                "distance p95 (mm)": float(np.percentile(pos_err[name], 95)),
            }
        )
    L, W = test.size_m[ti, 0], test.size_m[ti, 1]
    elong = L / W >= 1.15
    yaw = {m: np.degrees(ot["yaw_error"][m][ti][elong]) for m in ("binjax", "measured")}
    # the line: pick everything fused PAPER that the gripper can hold
    cells = np.array(
        [
            int(choose_cells(jnp.asarray(f)).n_cells) if np.all(np.isfinite(f)) else 0
            for f in ot["footprint_mm"][ti]
        ]
    )
    line = _line(cfg, sorts["paper"], cells, paper_t)
    line_bj = _line(cfg, sorts["binjax"], cells, paper_t)
    # timing per frame and per occupied sub-frame (warm: the first frame dropped)
    tm = ot["times"]
    per_frame = sum(tm[k] for k in tm)[1:] + t_decide * cfg.per_frame
    sub = np.maximum(ot["occupied_subframes"][1:], 1)
    timing = {
        "frame_ms_median": float(1e3 * np.median(per_frame)) if per_frame.size else np.nan,
        "subframe_time_ms": float(1e3 * np.median(per_frame / sub)) if per_frame.size else np.nan,
        "occupied_subframes_median": float(np.median(ot["occupied_subframes"])),
        "share": {k: float(np.sum(tm[k][1:]) / max(np.sum(per_frame), 1e-12)) for k in tm},
        "decide_ms_per_object": 1e3 * t_decide,
        # the deployable path: the runtime's sorting kind on the first rendered frames
        "runtime": time_runtime(
            ot["frames"],
            ot["occupied_subframes"][: len(ot["frames"])],
            ot["references"],
            cal,
            lda_bj,
            cfg,
        ),
    }
    rep = cal["report"]
    fr = table["fisher"]
    full = cfg.n_test >= 300
    bj_rows = pos_rows[1]
    abl = pos_rows[2]
    hold = {
        "tsai_f_within_1pct": max(rep["tsai_f_rel_error"]) <= 0.01,
        "lm_rms_at_most_cv2": all(
            b <= 1.005 * c for b, c in zip(rep["rms_px_binjax"], rep["rms_px_cv2"], strict=True)
        ),
        "fisher_rates": (fr["paper_missed_rate"] <= 0.08 and fr["nonpaper_as_paper_rate"] <= 0.02)
        if full
        else None,
        "fused": (
            fusion["paper_correct_rate_fused"] >= 0.90 and fusion["nonpaper_taken_fused"] == 0
        )
        if full
        else None,
        "position": (
            bj_rows["x (mm)"] <= 3
            and bj_rows["y (mm)"] <= 3
            and bj_rows["z (mm)"] <= 2
            and float(np.median(yaw["binjax"])) <= 1.0
        ),
        "ablation_paper_scale": abl["distance median (mm)"] >= 3 * bj_rows["distance median (mm)"],
        "msr": msr_stats["windows_mean_10ns_off"] > 0 and msr_stats["msr_abs_error_ns_p90"] <= 2.0,
        "no_unknown_picked": line["unknown_picked"] == 0 and line_bj["unknown_picked"] == 0,
        "scara_handeye": rep["scara_refused_without_height"] is not None
        and rep["scara_handeye_t_error_mm"] <= 1e3 * cfg.scara_height_error_m + 1.0,
    }
    text = {
        "tsai_f_within_1pct": "Tsai's two steps (one view per camera) recover f within 1 %",
        "lm_rms_at_most_cv2": "binjax's LM RMS <= cv2.calibrateCamera's (intrinsic guess) + 0.5 %",
        "fisher_rates": "Fisher's held-out paper missed <= 8 % and non-paper as paper <= 2 %"
        " (claimed with >= 300 held-out objects)",
        "fused": "fused: >= 90 % of paper taken as paper, no non-paper taken (>= 300 objects)",
        "position": "binjax's calibrated chain: median |error| per axis <= (3, 3, 2) mm at the"
        " pick, orientation median <= 1 deg",
        "ablation_paper_scale": "the paper's chain (measured transform, no belt prediction) is"
        " >= 3x binjax's median error",
        "msr": "MSR filter within 2 ns of the true delay (90 % of windows) on the windows where"
        " impulse outliers put the plain mean >= 10 ns off",
        "no_unknown_picked": "no object the classifier could not label is picked",
        "scara_handeye": "the SCARA's eye-to-hand fit is refused without a measurement of its"
        " unobservable z, and with the target height measured is within the height's error"
        " + 1 mm of the truth",
    }
    elapsed = time.perf_counter() - t_start
    verdict = {None: "reported, not claimed (quick run)", True: "holds", False: "NOT MET"}
    cls_rows = [
        {
            "classifier": CLASSIFIER_TEXT[k],
            "paper missed": f"{100 * table[k]['paper_missed_rate']:.1f} %",
            "non-paper as paper": f"{100 * table[k]['nonpaper_as_paper_rate']:.1f} %",
            "5-class accuracy": f"{100 * table[k]['accuracy']:.1f} %",
            "learning-set error": f"{100 * train_err[k]:.1f} %",
        }
        for k in (*CLASSIFIERS, "binjax_fisher_colour")
    ]
    cls_rows.append(
        {
            "classifier": "paper 003 (Fisher)",
            "paper missed": "8 %",
            "non-paper as paper": "2 %",
            "5-class accuracy": "-",
            "learning-set error": "-",
        }
    )
    sort_rows = [
        {
            "pipeline": label,
            "probed": sorts[k]["fusion"]["probed"],
            "paper taken as paper": f"{100 * sorts[k]['fusion']['paper_correct_rate_fused']:.1f} %",
            "non-paper taken": sorts[k]["fusion"]["nonpaper_taken_fused"],
            "rejected": sorts[k]["fusion"]["rejected"],
            "probe decisions right": f"{100 * sorts[k]['fusion']['ultrasonic_correct_rate']:.1f} %",
            "picked": ln["picked"],
            "purity": f"{100 * ln['purity']:.1f} %",
            "picks/min": f"{ln['picks_per_minute']:.1f}",
            "paper recovered": f"{100 * ln['paper_recovered']:.1f} %",
        }
        for k, label, ln in (
            ("paper", "paper's (Fisher, 11 features)", line),
            ("binjax", "binjax (Fisher + colour)", line_bj),
        )
    ]
    # what was not found, and which non-paper Fisher called paper (by material)
    missed = {
        str(m): int(np.sum((test.material == m) & ~ot["found"])) for m in np.unique(test.material)
    }
    e_called_paper = (yt == 4) & np.isin(preds["fisher"], PAPER_LABELS)
    confused = {str(m): int(np.sum(e_called_paper & (test.material[ti] == m)))
                for m in np.unique(test.material[ti][yt == 4])}  # fmt: skip
    md = [
        "## faibish: paper recycling on a conveyor (paper 003)\n",
        f"Learning set {len(li)} of {cfg.n_learn} objects found, held-out {len(ti)} of"
        f" {cfg.n_test} (other keys), {cfg.per_frame} a frame under rig faibish (640 x 480,"
        " f 480 px: 4.8 mm on an assumed 10 um pitch, 1.10 m over the belt), supersampling"
        f" {cfg.supersample}. Classes {_class_list()}"
        " (A-D paper grades). Held-out objects not found (no blob, or no pair), by material: "
        + (", ".join(f"{m} {v}" for m, v in missed.items() if v) or "none")
        + "; an object not found is never picked.\n",
        f"Calibration on {rep['views']} cube views: Tsai's two steps f error"
        f" {', '.join(f'{100 * e:.2f} %' for e in rep['tsai_f_rel_error'])}; binjax LM f error"
        f" {', '.join(f'{100 * e:.3f} %' for e in rep['lm_f_rel_error'])}, RMS"
        f" {', '.join(f'{e:.3f}' for e in rep['rms_px_binjax'])} px vs cv2.calibrateCamera"
        f" {', '.join(f'{e:.3f}' for e in rep['rms_px_cv2'])} px; hand-eye (eye-to-hand)"
        f" {rep['handeye_t_error_mm']:.2f} mm, {rep['handeye_R_error_deg']:.3f} deg off the"
        f" truth; the hand-measured transform {rep['measured_t_error_mm']:.1f} mm,"
        f" {cfg.measured_error[1]} deg off. The line's SCARA ({SCARA_TARGET} on a wedge on its"
        f" flange, {rep['scara_views_detected']} views): without a measurement the fit is"
        f" refused ({'yes' if rep['scara_refused_without_height'] else 'NO'}: the SCARA's z"
        " rotations leave the translation along z free); with the target height measured"
        f" {1e3 * cfg.scara_height_error_m:.0f} mm off, eye-to-hand"
        f" {rep['scara_handeye_t_error_mm']:.2f} mm, {rep['scara_handeye_R_error_deg']:.3f} deg"
        " off the truth.\n",
        table_md(cls_rows) + "\n",
        f"Condensed NN keeps {clf['cnn_kept']} of {len(li)} learning objects."
        + (
            " Fisher's within-class scatter was singular: fitted with shrinkage"
            f" {clf['lda_shrinkage']}."
            if clf["lda_shrinkage"] is not None
            else ""
        )
        + " The ranking is as"
        " measured.\n",
        "Non-paper that Fisher calls paper, by material: "
        + ", ".join(f"{m} {v}" for m, v in confused.items())
        + ".\n",
        "The first five rows are the paper's method (its 11 features); the sixth is binjax's:"
        " the same discriminant with the object's mean colour (CIE Lab, 3 features) added: the"
        " paper's cameras are colour, and mean brightness is not among its texture features.\n",
        f"Decision (cost < {cfg.cost_threshold}) and fusion (paper window"
        f" {window[0]:.0f}-{window[1]:.0f} ns, fitted on the learning set's probe readings), and"
        f" the line ({cfg.arm_cycle_s} s a pick, {cfg.probe_s} s a probing; the arm the"
        " bottleneck):\n",
        table_md(sort_rows) + "\n",
        "Paper: 90 % of paper taken with the ultrasonic test, no non-paper taken. Anchors:"
        " ZenRobotics Heavy Picker 33-38 picks/min per arm at up to 98 % purity; AMP Cortex"
        " 60-80 picks/min.\n",
        f"MSR filter on the {msr_stats['windows_mean_10ns_off']} of"
        f" {msr_stats['windows_probed']} probe windows whose plain mean is >= 10 ns off: error"
        f" median {msr_stats['msr_abs_error_ns_median']:.2f} ns, 90th percentile"
        f" {msr_stats['msr_abs_error_ns_p90']:.2f} ns (plain mean median"
        f" {msr_stats['mean_abs_error_ns_median']:.2f} ns).\n",
        table_md(pos_rows) + "\n",
        f"Paper: position error (12, 20, 2) mm, 2 deg. Orientation (objects with L / W >= 1.15,"
        f" {int(elong.sum())}): median {np.median(yaw['binjax']):.2f} deg calibrated,"
        f" {np.median(yaw['measured']):.2f} deg measured transform.\n",
        f"Timing of the JAX path (warm frames, median): {timing['frame_ms_median']:.1f} ms a frame,"
        f" {timing['subframe_time_ms']:.2f} ms per occupied sub-frame (paper: 80 ms per"
        " sub-frame; binjax's target 1 ms: "
        f"{'met' if timing['subframe_time_ms'] <= 1 else 'NOT met'}); shares "
        + ", ".join(f"{k} {100 * v:.0f} %" for k, v in timing["share"].items())
        + ".\n",
        f"The runtime's sorting kind (numpy + OpenCV, binjax's row; the bundle this run"
        f" exports), warm on {timing['runtime']['frames']} of these frames (best of 3):"
        f" {timing['runtime']['frame_ms_median']:.1f} ms a frame,"
        f" {timing['runtime']['subframe_time_ms']:.2f} ms per occupied sub-frame (target 1 ms:"
        f" {'met' if timing['runtime']['subframe_time_ms'] <= 1 else 'NOT met'}).\n",
        f"Wall time {elapsed:.1f} s.\n",
        "Claims:\n\n" + "\n".join(f"- {text[k]}: {verdict[v]}" for k, v in hold.items()) + "\n",
    ]
    Z = np.asarray(transform_lda(lda, Xt))
    if Z.shape[1] < 2:
        Z = np.concatenate([Z, np.zeros((len(Z), 1))], axis=1)
    fig = _figure(Z, yt, behaviour, pos_err)
    med_bj = bj_rows["distance median (mm)"]
    metrics = {
        "paper_missed_rate": metric(
            fr["paper_missed_rate"], "rate", PAPER_RATES["paper_missed_rate"]
        ),
        "nonpaper_as_paper_rate": metric(
            fr["nonpaper_as_paper_rate"], "rate", PAPER_RATES["nonpaper_as_paper_rate"]
        ),
        "paper_correct_rate_fused": metric(
            fusion["paper_correct_rate_fused"], "rate", PAPER_RATES["paper_correct_rate_fused"]
        ),
        "nonpaper_taken_fused": metric(fusion["nonpaper_taken_fused"], "objects", 0),
        "position_error_mm_median": metric(med_bj, "mm", float(np.linalg.norm(PAPER_POSITION_MM))),
        "position_error_mm_median_x": metric(bj_rows["x (mm)"], "mm", PAPER_POSITION_MM[0]),
        "position_error_mm_median_y": metric(bj_rows["y (mm)"], "mm", PAPER_POSITION_MM[1]),
        "position_error_mm_median_z": metric(bj_rows["z (mm)"], "mm", PAPER_POSITION_MM[2]),
        "position_error_mm_median_measured_chain": metric(abl["distance median (mm)"], "mm"),
        "orientation_error_deg_median": metric(
            float(np.median(yaw["binjax"])), "deg", PAPER_ORIENTATION_DEG
        ),
        "subframe_time_ms": metric(timing["subframe_time_ms"], "ms", PAPER_SUBFRAME_MS),
        "subframe_time_ms_runtime": metric(
            timing["runtime"]["subframe_time_ms"], "ms", PAPER_SUBFRAME_MS
        ),
        "purity": metric(line["purity"], "rate", 0.98),
        "picks_per_minute": metric(line["picks_per_minute"], "picks/min", 60.0),
        "purity_binjax": metric(line_bj["purity"], "rate", 0.98),
        "picks_per_minute_binjax": metric(line_bj["picks_per_minute"], "picks/min", 60.0),
        "paper_missed_rate_binjax": metric(
            table["binjax_fisher_colour"]["paper_missed_rate"], "rate", 0.08
        ),
        "nonpaper_as_paper_rate_binjax": metric(
            table["binjax_fisher_colour"]["nonpaper_as_paper_rate"], "rate", 0.02
        ),
        "paper_correct_rate_fused_binjax": metric(
            sorts["binjax"]["fusion"]["paper_correct_rate_fused"], "rate", 0.90
        ),
        "nonpaper_taken_fused_binjax": metric(
            sorts["binjax"]["fusion"]["nonpaper_taken_fused"], "objects", 0
        ),
        "msr_abs_error_ns_median": metric(msr_stats["msr_abs_error_ns_median"], "ns"),
        "tsai_f_rel_error_max": metric(max(rep["tsai_f_rel_error"]), "relative"),
    }
    metrics |= {f"accuracy_{k}": metric(table[k]["accuracy"], "rate") for k in CLASSIFIERS}
    results = {
        "config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()},
        "claims": {"hold": hold, "text": text},
        "calibration": rep,
        "classifiers": table,
        "learning_set_error": train_err,
        "lda_shrinkage": clf["lda_shrinkage"],
        "fusion": fusion,
        "msr": msr_stats,
        "position": pos_rows,
        "orientation_deg_median": {m: float(np.median(v)) for m, v in yaw.items()},
        "timing": timing,
        "line": line,
        "line_binjax": line_bj,
        "fusion_binjax": sorts["binjax"]["fusion"],
        "found": {
            "learn": int(len(li)),
            "test": int(len(ti)),
            "duplicates": int(ol["duplicates"] + ot["duplicates"]),
            "moment_orientation": int(ol["moment_orientation"] + ot["moment_orientation"]),
            "test_not_found_by_material": missed,
            "nonpaper_as_paper_by_material_fisher": confused,
        },
        "wall_s": elapsed,
    }
    files = run_files(jax.random.fold_in(key, 9), cfg, cal, lda_bj, test, ot["references"])
    return ExperimentResult(
        name=NAME,
        markdown="\n".join(md),
        figures={"frame": _frame_figure(ot["first"]), "classes_positions": fig},
        results=results,
        metrics=metrics,
        run_files=files,
    )
