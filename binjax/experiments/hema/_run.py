"""One Hema experiment end to end: data, nets, stereo, pick runs -> statistics and results."""

import dataclasses
import math
import time
import types
from collections import Counter

import jax
import numpy as np

from .._hema_export import run_files
from .._report import ExperimentResult, metric
from ._data import render_dataset, segmentation_study
from ._figures import bin_figure, epoch_figure, iou_figure, pick_figure, z_figure
from ._net import score, tolerance_mm, train_net
from ._picks import mean_ci, pick_runs, wilson
from ._report import markdown
from ._settings import (
    BINJAX_ROW,
    METHODS,
    Claims,
    HemaSettings,
    PaperFigures,
    check_claims,
    check_settings,
    config_json,
    paper_method,
    world_settings,
)
from ._world import World, triangulate_z


def run_hema(cfg: HemaSettings, paper: PaperFigures, claims: Claims, *, key) -> ExperimentResult:
    """The whole experiment for one paper (``binjax.experiments.hema``'s docstring)."""
    check_settings(cfg)
    world = World(cfg)
    k_seg, k_data, k_test, k_net, k_alt, k_pick = jax.random.split(key, 6)
    t_start = time.perf_counter()
    seg = segmentation_study(k_seg, world)
    train, new, test = depth_sets(k_data, k_test, world)
    net = train_net(k_net, cfg, train, test, n_hidden=cfg.n_hidden,
                    tolerance=cfg.training_tolerance, label=f"H={cfg.n_hidden}, "
                    f"tol {cfg.training_tolerance:g}")  # fmt: skip
    nets = [net]
    if cfg.alt_hidden is not None:
        nets.append(train_net(k_alt, cfg, train, test, n_hidden=cfg.alt_hidden,
                              tolerance=cfg.alt_tolerance, label=f"H={cfg.alt_hidden}, "
                              f"tol {cfg.alt_tolerance:g} (text)"))  # fmt: skip
    z_st = _triangulated(world, test)
    picks = {src: pick_runs(k_pick, world, z_source=src, net=net) for src in cfg.pick_z_sources}
    if cfg.binjax_locator:  # binjax's own locator on the same bins (not the papers' method)
        picks[BINJAX_ROW] = pick_runs(k_pick, world, z_source=BINJAX_ROW)
    worlds = {w: papers_method_in(world_settings(cfg, w), key) for w in cfg.compare_worlds}
    wall = time.perf_counter() - t_start
    st = summarise(cfg, paper, seg, train, new, nets, z_st, picks, world=world)
    claim_res = check_claims(claims, st.measured)
    res = ExperimentResult(
        name=paper.name,
        markdown=markdown(cfg, paper, claims, claim_res, st, world=world, seg=seg, train=train,
                          test=test, nets=nets, picks=picks, worlds=worlds, wall=wall),
        figures={
            "bin": bin_figure(seg, combine=cfg.combine),
            "atot_vs_otsu": iou_figure(seg),
            "error_vs_epoch": epoch_figure(nets, paper_epochs=paper.epochs),
            "z_errors": z_figure(net, z_st, cfg),
            "pick_runs": pick_figure(picks, cfg, paper_picked=paper.picked),
        },
        results=_results(cfg, claims, claim_res, st, seg, train, nets, z_st, picks, worlds,
                         wall) | {"locator_calibration": world.locator_calibration
                                  if cfg.binjax_locator else {}},
        metrics=_metrics(paper, st, net, picks, worlds),
    )  # fmt: skip
    res.run_files = run_files(jax.random.fold_in(k_pick, 1), world, net, cfg)
    return res


def depth_sets(k_train, k_new, world: World) -> tuple[list, list, list]:
    """The depth data: ``cfg.n_train`` training images, ``cfg.n_test`` new images (none
    trained on) and the headline test set: the in-sample reading ``(train + new)[:n_test]``
    (000's text: the 43 training images and 10 new; 001 read the same way: 40 + 13) when
    ``cfg.test_includes_train``, else the new images."""
    cfg = world.cfg
    train = render_dataset(k_train, world, cfg.n_train, desc="depth data (train)")
    new = render_dataset(k_new, world, cfg.n_test, desc="depth data (new images)")
    return train, new, (train + new)[: cfg.n_test] if cfg.test_includes_train else new


def _triangulated(world: World, samples) -> np.ndarray:
    """Camera-0 z (m) of each sample's two centroids triangulated (NaN: not found)."""
    return np.array([triangulate_z(world, s["c_left"], s["c_right"]) if s["found"] else math.nan
                     for s in samples])  # fmt: skip


def papers_method_in(cfg: HemaSettings, key) -> dict:
    """The papers' method alone in another world (``world_settings``): its segmentation
    under the world's light, the depth data, the net (``cfg.n_hidden``) under both readings,
    and the net's pick runs, with the same keys as the main run. Returns the figures the
    report's world table shows (rates, means with intervals)."""
    cfg = dataclasses.replace(cfg, lights=(cfg.light,), binjax_locator=False,
                              pick_z_sources=("net",), alt_hidden=None)  # fmt: skip
    world = World(cfg)
    k_seg, k_data, k_test, k_net, _, k_pick = jax.random.split(key, 6)
    seg = segmentation_study(k_seg, world)[cfg.light]
    train, new, test = depth_sets(k_data, k_test, world)
    net = train_net(k_net, cfg, train, test, n_hidden=cfg.n_hidden,
                    tolerance=cfg.training_tolerance, label=f"H={cfg.n_hidden}")  # fmt: skip
    sc_in, sc_new = score(net, (train + new)[: cfg.n_test], cfg), score(net, new, cfg)
    pk = pick_runs(k_pick, world, z_source="net", net=net)
    j = paper_method(cfg)
    return dict(
        settings={k: config_json(cfg)[k] for k in ("light", "layout", "flat_stacking",
                                                   "flange_height_m", "z_scale_m")},
        iou=float(seg["iou"][:, j].mean()), right_rate=float(seg["right"][:, j].mean()),
        depth_success_rate_in_sample=sc_in["rate"], depth_success_rate_new=sc_new["rate"],
        z_error_mm_mean_new=float(sc_new["err_mm"].mean()), converged=net.converged,
        depth_sources=Counter(s["source"] for s in train + new),
        tolerance_mm=tolerance_mm(cfg), picks=pick_stats(pk, cfg.n_objects),
        picked_per_bin=pk["picked"].tolist(),
    )  # fmt: skip


def pick_stats(pk: dict, n_objects: int) -> dict:
    """One row's pick statistics: per bin the papers' count (``mean``, its normal 95 %
    interval ``lo``-``hi`` clipped to [0, n_objects]) and the stop-at-first-failure count
    (``mean_stop``, ``lo_stop``-``hi_stop``); per attempt the success rate (``rate``, the
    Wilson interval ``rate_ci``) over the whole runs and up to each bin's first failure
    (``rate_stop``); counts ``n`` bins, ``n_attempts``, ``n_picked``, ``emptied``."""
    p, ps = pk["picked"], pk["picked_stop"]
    n_att = len(pk["attempts"])
    n_ok = sum(a["outcome"] == "picked" for a in pk["attempts"])
    n_stop = n_ok_stop = 0  # attempts up to (and with) each bin's first failure
    for b in range(len(p)):
        outs = [a["outcome"] for a in pk["attempts"] if a["bin"] == b]
        lead = next((i for i, o in enumerate(outs) if o != "picked"), len(outs))
        n_stop += min(lead + 1, len(outs))
        n_ok_stop += lead
    clip = lambda m, lo, hi: (m, max(lo, 0.0), min(hi, float(n_objects)))  # noqa: E731
    mean, lo, hi = clip(*mean_ci(p)) if len(p) else (math.nan,) * 3
    ms, lo_s, hi_s = clip(*mean_ci(ps)) if len(p) else (math.nan,) * 3
    return dict(mean=mean, lo=lo, hi=hi, mean_stop=ms, lo_stop=lo_s, hi_stop=hi_s, n=len(p),
                n_attempts=n_att, n_picked=n_ok, rate=n_ok / n_att if n_att else math.nan,
                rate_ci=wilson(n_ok, n_att),
                rate_stop=n_ok_stop / n_stop if n_stop else math.nan,
                emptied=int(np.sum(p == n_objects)))  # fmt: skip


def summarise(cfg, paper, seg, train, new, nets, z_st, picks, *, world) -> types.SimpleNamespace:
    """The run's statistics (numpy; errors in mm): segmentation IoUs (``iou_atot`` /
    ``iou_otsu`` over the light presets, ``iou_def_*`` default light), the net's and
    triangulation's z errors on the headline test set (``e_net``, ``e_st``), both readings
    of the test set (``readings``: in-sample and new, per net), the new images' figures
    (``held_*``, ``st_held``), per-row pick statistics (``pick_stats``, ``pick_stats``'s
    docstring) and the claims' inputs (``measured``)."""
    net = nets[0]
    j_atot, j_otsu = paper_method(cfg), METHODS.index("Otsu")
    iou_atot = float(np.mean([seg[li]["iou"][:, j_atot].mean() for li in seg]))
    iou_otsu = float(np.mean([seg[li]["iou"][:, j_otsu].mean() for li in seg]))
    d = seg.get("default", next(iter(seg.values())))
    iou_def_atot = float(d["iou"][:, j_atot].mean())
    iou_def_otsu = float(d["iou"][:, j_otsu].mean())
    e_net = 1e3 * np.abs(net.z_pred - net.z_true)
    e_st = 1e3 * np.abs(z_st - net.z_true)
    st_ok = np.isfinite(e_st)
    st_mean = float(e_st[st_ok].mean()) if st_ok.any() else math.nan
    st_max = float(e_st[st_ok].max()) if st_ok.any() else math.nan
    in_sample = (train + new)[: cfg.n_test]
    readings = [dict(net=n.label, in_sample=score(n, in_sample, cfg), new=score(n, new, cfg))
                for n in nets]  # fmt: skip
    held = readings[0]["new"]
    e_st_new = 1e3 * np.abs(_triangulated(world, new) - held["z_true"]) if new else np.zeros(0)
    st_held = float(np.nanmean(e_st_new)) if np.isfinite(e_st_new).any() else math.nan
    n_truth = sum(s["source"] == "truth" for s in train + new)
    pick_st = {src: pick_stats(pk, cfg.n_objects) for src, pk in picks.items()}
    heldout = float(held["err_mm"].mean()) if new else math.nan
    measured = dict(
        success=net.success_rate, heldout_mm=heldout,
        pick_net=pick_st["net"]["mean"],
        pick_truth=pick_st.get("truth", {"mean": math.nan})["mean"],
        pick_perfect=pick_st.get("perfect", {"mean": math.nan})["mean"],
        pick_net_rate=pick_st["net"]["rate"],
        pick_binjax_rate=pick_st.get(BINJAX_ROW, {"rate": math.nan})["rate"],
        iou_atot=iou_def_atot, iou_otsu=iou_def_otsu, stereo_mm=st_held,
        iou_atot_by_light={li: float(seg[li]["iou"][:, j_atot].mean()) for li in seg},
        net_mm=heldout,
    )  # fmt: skip
    return types.SimpleNamespace(
        j_atot=j_atot, iou_atot=iou_atot, iou_otsu=iou_otsu, default=d,
        iou_def_atot=iou_def_atot, iou_def_otsu=iou_def_otsu, e_net=e_net, e_st=e_st,
        st_ok=st_ok, st_mean=st_mean, st_max=st_max, n_held=len(new), held_rate=held["rate"],
        held=held, readings=readings, st_held=st_held, n_truth=n_truth, n_depth=len(train + new),
        tol_mm=tolerance_mm(cfg), pick_stats=pick_st, measured=measured,
        paper_single=dict(picked=paper.picked, of=cfg.n_objects,
                          wilson=list(wilson(paper.picked, cfg.n_objects))),
    )  # fmt: skip


def _metrics(paper, st, net, picks, worlds) -> dict:
    unit_iou = "IoU (mean over light presets)"
    right_atot = float(st.default["right"][:, st.j_atot].mean())
    r0 = st.readings[0]
    metrics = {
        "depth_success_rate": metric(net.success_rate, "fraction", paper.success_rate),
        "depth_success_rate_in_sample": metric(r0["in_sample"]["rate"], "fraction (training"
                                               " images plus new)"),
        "depth_success_rate_new": metric(r0["new"]["rate"], "fraction (new images only)"),
        "depth_success_rate_new_images": metric(st.held_rate, "fraction"),
        "z_error_mm_mean": metric(float(st.e_net.mean()), "mm", paper.z_error_mm),
        "z_error_mm_max": metric(float(st.e_net.max()), "mm"),
        "z_error_mm_mean_new_images": metric(st.measured["heldout_mm"], "mm"),
        "train_epochs": metric(net.epochs, "epochs", paper.epochs),
        "train_time_s": metric(net.train_time_s, "s", paper.train_time_s),
        "train_converged": metric(net.converged, "bool"),
        "picked_per_bin_mean": metric(st.pick_stats["net"]["mean_stop"],
                                      "objects (before the first failure)"),
        "iou_topmost_atot": metric(st.iou_atot, unit_iou),
        "iou_topmost_otsu": metric(st.iou_otsu, unit_iou),
        "iou_topmost_atot_default": metric(st.iou_def_atot, "IoU (default light)"),
        "iou_topmost_otsu_default": metric(st.iou_def_otsu, "IoU (default light)"),
        "right_object_rate_atot_default": metric(right_atot, "fraction"),
        "stereo_z_error_mm_mean": metric(st.st_mean, "mm"),
        "stereo_z_error_mm_mean_new_images": metric(st.st_held, "mm"),
        "testing_tolerance_mm": metric(st.tol_mm, "mm"),
    }  # fmt: skip
    for src in picks:
        ps = st.pick_stats[src]
        if src not in ("net", BINJAX_ROW):  # the stop-at-first-failure figures, as before
            metrics[f"picked_per_bin_mean_{src}_z"] = metric(
                ps["mean_stop"], "objects (before the first failure)"
            )
        # the papers' count: successes per bin, the run going on after a failure
        metrics[f"picked_per_bin_mean_continuing_{src}"] = metric(
            ps["mean"], "objects (the run going on after a failure)",
            paper.picked if src == "net" else None,
        )  # fmt: skip
        metrics[f"pick_success_per_attempt_{src}"] = metric(
            ps["rate"], "fraction (of pick attempts, the run going on after a failure)"
        )
    if BINJAX_ROW in picks:  # binjax's own locator: not the papers' method, no paper value
        ps = st.pick_stats[BINJAX_ROW]
        metrics["picked_per_bin_mean_binjax"] = metric(
            ps["mean"], "objects (the run going on after a failure)"
        )
        metrics["picked_per_bin_mean_binjax_stop_at_failure"] = metric(
            ps["mean_stop"], "objects (before the first failure)"
        )
        metrics["pick_success_rate_binjax"] = metric(ps["rate"], "fraction (of pick attempts)")
        metrics["pick_success_rate_binjax_stop_at_failure"] = metric(
            ps["rate_stop"], "fraction (of attempts up to each bin's first failure)"
        )
    for w, r in worlds.items():  # the papers' method in the other worlds
        metrics[f"world_{w}_depth_success_rate_in_sample"] = metric(
            r["depth_success_rate_in_sample"], "fraction (training images plus new)"
        )
        metrics[f"world_{w}_depth_success_rate_new"] = metric(
            r["depth_success_rate_new"], "fraction (new images only)"
        )
        metrics[f"world_{w}_pick_success_per_attempt_net"] = metric(
            r["picks"]["rate"], "fraction (of pick attempts, the run going on after a failure)"
        )
        metrics[f"world_{w}_picked_per_bin_mean_continuing_net"] = metric(
            r["picks"]["mean"], "objects (the run going on after a failure)", paper.picked
        )
    return metrics


def _results(cfg, claims, claim_res, st, seg, train, nets, z_st, picks, worlds, wall) -> dict:
    net = nets[0]
    ps = st.pick_stats
    return {
        "config": config_json(cfg),
        "claims": {"thresholds": dataclasses.asdict(claims),
                   "hold": {k: v[0] for k, v in claim_res.items()},
                   "text": {k: v[1] for k, v in claim_res.items()}},
        "segmentation": {li: {"iou_mean": r["iou"].mean(0).tolist(),
                              "right_rate": r["right"].mean(0).tolist()} for li, r in seg.items()},
        "methods": list(METHODS),
        "depth": [{"label": n.label, "n_hidden": n.n_hidden, "tolerance": n.tolerance,
                   "epochs": n.epochs, "converged": n.converged, "sse": n.sse,
                   "success_rate": n.success_rate, "train_time_s": n.train_time_s,
                   "success_rate_in_sample": r["in_sample"]["rate"],
                   "success_rate_new": r["new"]["rate"],
                   "z_error_mm": (1e3 * (n.z_pred - n.z_true)).tolist()}
                  for n, r in zip(nets, st.readings, strict=True)],
        "depth_sources": {"segmented": len(train) + st.n_held - st.n_truth, "truth": st.n_truth},
        "stereo_z_error_mm": [v if math.isfinite(v) else None
                              for v in (1e3 * (z_st - net.z_true)).tolist()],
        "picks": {src: {"picked_per_bin": pk["picked"].tolist(),
                        "picked_per_bin_stop_at_failure": pk["picked_stop"].tolist(),
                        "mean_ci": [ps[src]["mean"], ps[src]["lo"], ps[src]["hi"]],
                        "mean_ci_stop_at_failure": [ps[src]["mean_stop"], ps[src]["lo_stop"],
                                                    ps[src]["hi_stop"]],
                        "per_attempt": [ps[src]["rate"], *ps[src]["rate_ci"]],
                        "attempts": pk["attempts"]} for src, pk in picks.items()},
        "paper_single_bin": st.paper_single,
        "worlds": {w: {k: v for k, v in r.items() if k != "depth_sources"}
                   | {"depth_sources": dict(r["depth_sources"])} for w, r in worlds.items()},
        "wall_time_s": wall,
    }  # fmt: skip
