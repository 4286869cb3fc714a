"""One Hema experiment end to end: data, nets, stereo, pick runs -> statistics and results."""

import dataclasses
import math
import time
import types

import jax
import numpy as np

from .._hema_export import run_files
from .._report import ExperimentResult, metric
from ._data import render_dataset, segmentation_study
from ._figures import bin_figure, epoch_figure, iou_figure, pick_figure, z_figure
from ._net import tolerance_mm, train_net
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
)
from ._world import World, triangulate_z


def run_hema(cfg: HemaSettings, paper: PaperFigures, claims: Claims, *, key) -> ExperimentResult:
    """The whole experiment for one paper (``binjax.experiments.hema``'s docstring)."""
    check_settings(cfg)
    world = World(cfg)
    k_seg, k_data, k_test, k_net, k_alt, k_pick = jax.random.split(key, 6)
    t_start = time.perf_counter()
    seg = segmentation_study(k_seg, world)
    n_new = cfg.n_test - cfg.n_train if cfg.test_includes_train else cfg.n_test
    train = render_dataset(k_data, world, cfg.n_train, desc="depth data (train)")
    extra = render_dataset(k_test, world, n_new, desc="depth data (test)") if n_new else []
    test = train + extra if cfg.test_includes_train else extra
    held = extra
    net = train_net(k_net, cfg, train, test, n_hidden=cfg.n_hidden,
                    tolerance=cfg.training_tolerance, label=f"H={cfg.n_hidden}, "
                    f"tol {cfg.training_tolerance:g}")  # fmt: skip
    nets = [net]
    if cfg.alt_hidden is not None:
        nets.append(train_net(k_alt, cfg, train, test, n_hidden=cfg.alt_hidden,
                              tolerance=cfg.alt_tolerance, label=f"H={cfg.alt_hidden}, "
                              f"tol {cfg.alt_tolerance:g} (text)"))  # fmt: skip
    z_st = np.array([triangulate_z(world, s["c_left"], s["c_right"]) if s["found"] else math.nan
                     for s in test])  # fmt: skip
    picks = {src: pick_runs(k_pick, world, z_source=src, net=net) for src in cfg.pick_z_sources}
    if cfg.binjax_locator:  # binjax's own locator on the same bins (not the papers' method)
        picks[BINJAX_ROW] = pick_runs(k_pick, world, z_source=BINJAX_ROW)
    wall = time.perf_counter() - t_start
    st = summarise(cfg, paper, seg, train, held, nets, z_st, picks)
    claim_res = check_claims(claims, st.measured)
    res = ExperimentResult(
        name=paper.name,
        markdown=markdown(cfg, paper, claims, claim_res, st, world=world, seg=seg, train=train,
                          test=test, nets=nets, picks=picks, wall=wall),
        figures={
            "bin": bin_figure(seg, combine=cfg.combine),
            "atot_vs_otsu": iou_figure(seg),
            "error_vs_epoch": epoch_figure(nets, paper_epochs=paper.epochs),
            "z_errors": z_figure(net, z_st, cfg),
            "pick_runs": pick_figure(picks, cfg, paper_picked=paper.picked),
        },
        results=_results(cfg, claims, claim_res, st, seg, train, nets, z_st, picks, wall),
        metrics=_metrics(paper, st, net, picks),
    )  # fmt: skip
    res.run_files = run_files(jax.random.fold_in(k_pick, 1), world, net, cfg)
    return res


def summarise(cfg, paper, seg, train, held, nets, z_st, picks) -> types.SimpleNamespace:
    """The run's statistics (numpy; errors in mm): segmentation IoUs (``iou_atot`` /
    ``iou_otsu`` over the light presets, ``iou_def_*`` default light), the net's and
    triangulation's z errors (``e_net``, ``e_st``; ``*_held``: the new images), per-row
    pick statistics (``pick_stats``: per bin, and ``rate`` the fraction of attempts that
    succeed) and the claims' inputs (``measured``)."""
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
    n_held = len(held)
    e_held = e_net[-n_held:] if n_held else np.zeros(0)
    held_rate = float(net.success[-n_held:].mean()) if n_held else math.nan
    st_h = e_st[-n_held:] if n_held else np.zeros(0)
    st_held = float(np.nanmean(st_h)) if np.isfinite(st_h).any() else math.nan
    n_truth = sum(s["source"] == "truth" for s in train + held)
    pick_stats = {}
    for src, pk in picks.items():
        p = pk["picked"]
        mean, lo, hi = mean_ci(p) if len(p) else (math.nan,) * 3
        lo, hi = max(lo, 0.0), min(hi, float(cfg.n_objects))  # the count's range
        k_full = int(np.sum(p >= paper.picked))
        n_att = len(pk["attempts"])
        n_ok = sum(a["outcome"] == "picked" for a in pk["attempts"])
        mean_stop = float(np.mean(pk["picked_stop"])) if len(p) else math.nan
        n_stop = n_ok_stop = 0  # attempts up to (and with) each bin's first failure
        for b in range(len(p)):
            outs = [a["outcome"] for a in pk["attempts"] if a["bin"] == b]
            lead = next((i for i, o in enumerate(outs) if o != "picked"), len(outs))
            n_stop += min(lead + 1, len(outs))
            n_ok_stop += lead
        pick_stats[src] = dict(mean=mean, lo=lo, hi=hi, k_full=k_full, n=len(p),
                               mean_stop=mean_stop,
                               rate_stop=n_ok_stop / n_stop if n_stop else math.nan,
                               wilson=wilson(k_full, len(p)), n_attempts=n_att, n_picked=n_ok,
                               rate=n_ok / n_att if n_att else math.nan,
                               rate_ci=wilson(n_ok, n_att))  # fmt: skip
    measured = dict(
        success=net.success_rate, heldout_mm=float(e_held.mean()) if n_held else math.nan,
        pick_net=pick_stats["net"]["mean"],
        pick_truth=pick_stats.get("truth", {"mean": math.nan})["mean"],
        pick_perfect=pick_stats.get("perfect", {"mean": math.nan})["mean"],
        pick_net_rate=pick_stats["net"]["rate"],
        pick_binjax_rate=pick_stats.get(BINJAX_ROW, {"rate_stop": math.nan})["rate_stop"],
        iou_atot=iou_def_atot, iou_otsu=iou_def_otsu, stereo_mm=st_held,
        iou_atot_by_light={li: float(seg[li]["iou"][:, j_atot].mean()) for li in seg},
        net_mm=float(e_held.mean()) if n_held else math.nan,
    )  # fmt: skip
    return types.SimpleNamespace(
        j_atot=j_atot, iou_atot=iou_atot, iou_otsu=iou_otsu, default=d,
        iou_def_atot=iou_def_atot, iou_def_otsu=iou_def_otsu, e_net=e_net, e_st=e_st,
        st_ok=st_ok, st_mean=st_mean, st_max=st_max, n_held=n_held, held_rate=held_rate,
        st_held=st_held, n_truth=n_truth, tol_mm=tolerance_mm(cfg), pick_stats=pick_stats,
        measured=measured,
    )  # fmt: skip


def _metrics(paper, st, net, picks) -> dict:
    unit_iou = "IoU (mean over light presets)"
    right_atot = float(st.default["right"][:, st.j_atot].mean())
    metrics = {
        "depth_success_rate": metric(net.success_rate, "fraction", paper.success_rate),
        "depth_success_rate_new_images": metric(st.held_rate, "fraction"),
        "z_error_mm_mean": metric(float(st.e_net.mean()), "mm", paper.z_error_mm),
        "z_error_mm_max": metric(float(st.e_net.max()), "mm"),
        "z_error_mm_mean_new_images": metric(st.measured["heldout_mm"], "mm"),
        "train_epochs": metric(net.epochs, "epochs", paper.epochs),
        "train_time_s": metric(net.train_time_s, "s", paper.train_time_s),
        "train_converged": metric(net.converged, "bool"),
        "picked_per_bin_mean": metric(st.pick_stats["net"]["mean"], "objects", paper.picked),
        "iou_topmost_atot": metric(st.iou_atot, unit_iou),
        "iou_topmost_otsu": metric(st.iou_otsu, unit_iou),
        "iou_topmost_atot_default": metric(st.iou_def_atot, "IoU (default light)"),
        "iou_topmost_otsu_default": metric(st.iou_def_otsu, "IoU (default light)"),
        "right_object_rate_atot_default": metric(right_atot, "fraction"),
        "stereo_z_error_mm_mean": metric(st.st_mean, "mm"),
        "stereo_z_error_mm_mean_new_images": metric(st.st_held, "mm"),
        "testing_tolerance_mm": metric(st.tol_mm, "mm"),
    }
    for src in picks:
        if src not in ("net", BINJAX_ROW):
            metrics[f"picked_per_bin_mean_{src}_z"] = metric(st.pick_stats[src]["mean"], "objects")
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
    return metrics


def _results(cfg, claims, claim_res, st, seg, train, nets, z_st, picks, wall) -> dict:
    net = nets[0]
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
                   "z_error_mm": (1e3 * (n.z_pred - n.z_true)).tolist()} for n in nets],
        "depth_sources": {"segmented": len(train) + st.n_held - st.n_truth, "truth": st.n_truth},
        "stereo_z_error_mm": [v if math.isfinite(v) else None
                              for v in (1e3 * (z_st - net.z_true)).tolist()],
        "picks": {src: {"picked_per_bin": pk["picked"].tolist(),
                        "picked_per_bin_stop_at_failure": pk["picked_stop"].tolist(),
                        "mean_ci": [st.pick_stats[src]["mean"], st.pick_stats[src]["lo"],
                                    st.pick_stats[src]["hi"]],
                        "attempts": pk["attempts"]} for src, pk in picks.items()},
        "wall_time_s": wall,
    }  # fmt: skip
