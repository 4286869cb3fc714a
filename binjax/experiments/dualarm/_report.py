"""The dual-arm reproduction's statistics, claims, metrics, markdown and figures."""

import math

import matplotlib
import numpy as np

from .._report import metric, table_md
from .._stats import wilson
from ._runs import distance_errors, table_statistics
from ._settings import KINDS, PAPER, Claims

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def _nanmean(x) -> float:
    x = np.asarray(x, np.float64)
    return float(np.nanmean(x)) if np.isfinite(x).any() else math.nan


def statistics(cfg, tables, weights, bins, bins_binjax) -> dict:
    """Every number the report, the metrics and the claims use (mm, deg, s, fractions);
    ``bins`` is the paper's method's pick loop, ``bins_binjax`` binjax's (depth fallback)."""
    primary = cfg.scale_rules[0]
    st = {"rules": {}}
    for rule in cfg.scale_rules:
        laser = distance_errors(tables, rule)
        truth = distance_errors(tables, rule, reference="true")
        centre = distance_errors(tables, rule, reference="laser_centre")
        st["rules"][rule] = {
            "offset": table_statistics(laser, offset="run1"),
            "raw": table_statistics(laser, offset="none"),
            "truth": table_statistics(truth, offset="none"),
            "centre": table_statistics(centre, offset="run1"),
            "errors_mm": {k: [e.tolist() for e in v] for k, v in laser.items()},
        }
    off = st["rules"][primary]["offset"]
    n_runs = min(len(off[k]["mean"]) for k in KINDS)
    st["adapter_worse_runs"] = int(sum(off["adapter"]["mean"][r] > off["cradle"]["mean"][r]
                                       for r in range(n_runs)))  # fmt: skip
    st["pick"] = pick_statistics(cfg, bins)
    st["pick_binjax"] = pick_statistics(cfg, bins_binjax)
    tr = weights["records"]
    st["train"] = {"attempts": len(tr), "picked": sum(a["outcome"] == "picked" for a in tr)}
    return st


def pick_statistics(cfg, bins) -> dict:
    """One pick loop's figures: attempts, outcomes, rates, normals, timing, arms."""
    att = [a for b in bins for a in b["attempts"]]
    n = len(att)
    ok = sum(a["outcome"] == "picked" for a in att)
    on = [a for a in att if a["k"] >= 0]
    normals = [a["normal_error_deg"] for a in on]
    return {
        "attempts": n,
        "picked": ok,
        "rate": ok / n if n else math.nan,
        "rate_ci": wilson(ok, n),
        "outcomes": {o: sum(a["outcome"] == o for a in att)
                     for o in ("picked", "off_face", "tilted", "z_error", "no_pick")},
        "reasons": {r: sum(a["reason"] == r for a in att) for r in
                    sorted({a["reason"] for a in att if a["reason"]})},
        "located": len(on),
        "uncovered_rate": (sum(bool(a["uncovered"]) for a in on) / len(on)) if on else math.nan,
        "highest_rate": (sum(bool(a["highest"]) for a in on) / len(on)) if on else math.nan,
        "normal_median_deg": float(np.median(normals)) if normals else math.nan,
        "dz_abs_mm_median": float(np.median([abs(a["dz_mm"]) for a in on])) if on else math.nan,
        "picked_per_bin": [sum(a["outcome"] == "picked" for a in b["attempts"]) for b in bins],
        "cleared": sum(sum(a["outcome"] == "picked" for a in b["attempts"]) == cfg.n_objects
                       for b in bins),
        "time_ms_median": float(np.median([a["time_ms"] for a in att])) if att else math.nan,
        "time_ms_p95": float(np.percentile([a["time_ms"] for a in att], 95)) if att else math.nan,
        "share": np.mean([b["share"] for b in bins if sum(b["share"]) > 0], axis=0).tolist()
        if any(sum(b["share"]) > 0 for b in bins) else [math.nan, math.nan],
        "cycle_s": _nanmean([b["cycle_s"] for b in bins if math.isfinite(b["cycle_s"])]),
    }  # fmt: skip


def check_claims(claims: Claims, cfg, cell, st) -> dict[str, tuple[bool, str]]:
    """Each claimed statement: (holds, the sentence with the measured numbers)."""
    c, out = claims, {}
    rule = cfg.scale_rules[0]
    distance_claims = (
        ("distance", "offset", c.distance_mean_max_mm, "(offset-corrected, against the laser)"),
        ("distance_truth", "truth", c.distance_truth_mean_max_mm,
         "against the true distance (raw)"),
    )  # fmt: skip
    for name, reading, bound, what in distance_claims:
        if bound is None:
            continue
        for k in KINDS:
            m = _nanmean(st["rules"][rule][reading][k]["mean"])
            out[f"{name}_{k}"] = (m <= bound, f"{k}s' mean |distance error| {what} {m:.2f} mm"
                                  f" <= {bound:g} mm")  # fmt: skip
    if c.adapter_worse_min_runs is not None:
        w = st["adapter_worse_runs"]
        out["adapter_worse"] = (w >= c.adapter_worse_min_runs,
                                f"adapters' mean error exceeds cradles' in {w} of"
                                f" {cfg.n_runs} runs (paper: 5 of 5; claim >="
                                f" {c.adapter_worse_min_runs})")  # fmt: skip
    for row, suffix, label in (("pick", "", "the paper's method"),
                               ("pick_binjax", "_binjax", "binjax's locator")):  # fmt: skip
        p = st[row]
        if c.normal_median_max_deg is not None:
            out["normal" + suffix] = (p["normal_median_deg"] <= c.normal_median_max_deg,
                                      f"{label}: median face-normal error"
                                      f" {p['normal_median_deg']:.2f} deg <="
                                      f" {c.normal_median_max_deg:g} deg")  # fmt: skip
        if c.pick_success_min is not None:
            out["pick_success" + suffix] = (p["rate"] >= c.pick_success_min,
                                            f"{label}: suction success {p['picked']} of"
                                            f" {p['attempts']} attempts"
                                            f" ({100 * p['rate']:.1f} %) >="
                                            f" {100 * c.pick_success_min:.0f} %")  # fmt: skip
        if c.topmost_min is not None:
            out["topmost" + suffix] = (p["uncovered_rate"] >= c.topmost_min,
                                       f"{label}: an uncovered object under the cup in"
                                       f" {100 * p['uncovered_rate']:.1f} % of the"
                                       f" {p['located']} attempts that landed on one, >="
                                       f" {100 * c.topmost_min:.0f} %")  # fmt: skip
    cal = cell.calibration
    if c.baseline_error_max_mm is not None:
        out["baseline"] = (cal["baseline_error_mm"] <= c.baseline_error_max_mm,
                           f"calibrated baseline within {cal['baseline_error_mm']:.3f} mm of"
                           f" the truth (<= {c.baseline_error_max_mm:g} mm)")  # fmt: skip
    if c.handeye_error_max_mm is not None:
        out["handeye"] = (cal["handeye_error_mm"] <= c.handeye_error_max_mm,
                          f"eye-to-hand T_base_cam0 within {cal['handeye_error_mm']:.2f} mm /"
                          f" {cal['handeye_error_deg']:.3f} deg of the truth"
                          f" (<= {c.handeye_error_max_mm:g} mm)")  # fmt: skip
    return out


def metrics(cfg, cell, st, weights) -> dict:
    """results.json's headline figures (ours, the paper's, the unit)."""
    rule = cfg.scale_rules[0]
    r = st["rules"][rule]
    mm = "mm (|error|, offset from run 1, mean of runs)"
    out = {}
    for k in KINDS:
        out[f"distance_error_mm_mean_{k}"] = metric(_nanmean(r["offset"][k]["mean"]), mm,
                                                    PAPER["mean_mm"][k])  # fmt: skip
        out[f"distance_error_mm_std_{k}"] = metric(_nanmean(r["offset"][k]["std"]),
                                                   "mm (std of |error|, ddof 1, mean of runs)",
                                                   PAPER["std_mm"][k])  # fmt: skip
        out[f"distance_error_mm_table1_{k}"] = metric(r["offset"][k]["mean"][0],
                                                      "mm (run 1, in-sample offset)",
                                                      PAPER["table1_mean_mm"][k])  # fmt: skip
        out[f"distance_error_mm_mean_{k}_raw"] = metric(
            _nanmean(r["raw"][k]["mean"]), "mm (|error| vs laser, no offset)"
        )
        out[f"distance_error_mm_mean_{k}_truth"] = metric(
            _nanmean(r["truth"][k]["mean"]), "mm (|error| vs true distance)"
        )
        out[f"distance_error_mm_mean_{k}_centre"] = metric(
            _nanmean(r["centre"][k]["mean"]), "mm (laser at the face centre, offset reading)"
        )
        for other in cfg.scale_rules[1:]:
            o = st["rules"][other]["offset"][k]
            out[f"distance_error_mm_mean_{k}_{other}"] = metric(_nanmean(o["mean"]), mm)
    p = st["pick"]
    out.update({
        "adapter_worse_runs": metric(st["adapter_worse_runs"], f"runs of {cfg.n_runs}"),
        "normal_error_deg_median": metric(p["normal_median_deg"], "deg"),
        "pick_success_rate": metric(p["rate"], "fraction (of pick attempts)"),
        "topmost_chosen_rate": metric(p["uncovered_rate"], "fraction (uncovered object chosen)"),
        "highest_chosen_rate": metric(p["highest_rate"], "fraction (the highest object)"),
        "picked_per_bin_mean": metric(float(np.mean(p["picked_per_bin"])),
                                      f"objects (of {cfg.n_objects})"),
        "stereo_time_ms_per_pair": metric(p["time_ms_median"], "ms (median, remap + locate)"),
        "arm_share_left": metric(p["share"][0], "fraction of picks"),
        "cycle_time_s_per_pick": metric(p["cycle_s"], "s (two arms, per pick)"),
        "baseline_error_mm": metric(cell.calibration["baseline_error_mm"], "mm"),
        "handeye_error_mm": metric(cell.calibration["handeye_error_mm"], "mm"),
        "weights_fit_success": metric(weights["success"], "fraction of training frames"),
    })  # fmt: skip
    q = st["pick_binjax"]  # binjax's locator (depth fallback): not the paper's method
    out.update({
        "pick_success_rate_binjax": metric(q["rate"], "fraction (of pick attempts)"),
        "topmost_chosen_rate_binjax": metric(q["uncovered_rate"],
                                             "fraction (uncovered object chosen)"),
        "normal_error_deg_median_binjax": metric(q["normal_median_deg"], "deg"),
        "picked_per_bin_mean_binjax": metric(float(np.mean(q["picked_per_bin"])),
                                             f"objects (of {cfg.n_objects})"),
        "stereo_time_ms_per_pair_binjax": metric(q["time_ms_median"],
                                                 "ms (median, remap + locate)"),
    })  # fmt: skip
    return out


def _fmt(x, nd=2) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def markdown(cfg, cell, st, weights, claim_res, wall_s: float) -> str:
    """The report section."""
    rule = cfg.scale_rules[0]
    r = st["rules"][rule]
    cal = cell.calibration
    lines = [
        "## dualarm: random bin picking with dual-arm robots (paper 002)",
        "",
        f"Rendered cell: the fixed pair 861 mm above `bin_002`, bins of {cfg.n_objects}"
        f" objects, light `{cfg.light}`. Calibrated by binjax from {cal['views']} rendered views"
        f" of `{cal['target']}` on an arm6 flange ({cal['lensmodel']}): RMS {cal['rms_px']:.3f}"
        f" px, baseline {1e3 * cal['baseline_m']:.2f} mm ({cal['baseline_error_mm']:.3f} mm off"
        f" the truth), eye-to-hand T_base_cam0 {cal['handeye_error_mm']:.2f} mm /"
        f" {cal['handeye_error_deg']:.3f} deg off. Everything below locates through these"
        " calibrated cameras and this hand-eye transform, never the truth.",
        "",
        "### Tables 1 and 2: distance accuracy",
        "",
        f"Per run and kind, a bin of one kind picked in priority order; the first {cfg.per_run}"
        " objects whose top face the cup lands on are measured (a fresh bin of the kind when"
        " nothing more is located): the pick point's distance along camera 0's axis against"
        " a laser aimed at that point along the axis (1 mm noise, the paper's meter). The"
        " paper's offset reading: run 1's mean signed error per kind is"
        f" subtracted in every run (run 1 in-sample). Scale rule `{rule}` drives the pile.",
        "",
    ]
    rows = []
    for i in range(cfg.n_runs):
        row = {"run": i + 1}
        for k in KINDS:
            o = r["offset"][k]
            pm, ps = PAPER["table2_mean_mm"][k], PAPER["table2_std_mm"][k]
            row[f"{k} mean (paper)"] = f"{_fmt(o['mean'][i])} ({pm[i] if i < 5 else '-'})"
            row[f"{k} std (paper)"] = f"{_fmt(o['std'][i])} ({ps[i] if i < 5 else '-'})"
            row[f"{k} raw"] = _fmt(r["raw"][k]["mean"][i])
            row[f"{k} vs truth"] = _fmt(r["truth"][k]["mean"][i])
        rows.append(row)
    lines += [table_md(rows), ""]
    lines.append("Laser at the top face's centre instead of the measured point (offset"
                 " reading): " + ", ".join(f"{k} {_fmt(_nanmean(r['centre'][k]['mean']))} mm"
                                          for k in KINDS) + ".")  # fmt: skip
    lines.append("Offsets (run 1): " + ", ".join(f"{k} {r['offset'][k]['offset_mm']:+.2f} mm"
                                                 for k in KINDS) + ".")  # fmt: skip
    for other in cfg.scale_rules[1:]:
        o = st["rules"][other]["offset"]
        lines.append(
            f"Scale rule `{other}` on the same images: mean |error| "
            + ", ".join(f"{k} {_fmt(_nanmean(o[k]['mean']))} mm" for k in KINDS)
            + "."
        )
    p = st["pick"]
    w = weights
    pct = lambda v: _fmt(None if v is None else 100 * v, 1)  # noqa: E731
    lines += [
        "",
        "### Eq. 2's weights and the pick loop",
        "",
        f"Weights fitted on {cfg.n_train_bins} training bins ({w['frames']} located frames,"
        f" {w['evaluations']} evaluations): (delta, rho, lambda) ="
        f" ({', '.join(f'{v:.3f}' for v in w['weights'])}), the eq. 3 choice succeeding on"
        f" {pct(w['success'])} % of frames (start weights: {pct(w['start_success'])} %).",
        "",
        _pick_md(cfg, p, "The paper's method (gray-level candidates only)"),
        "",
        _pick_md(cfg, st["pick_binjax"], "binjax's locator (the same, plus the depth-layer"
                 " candidates where no gray level gives one: `find_candidates_depth`)"),
        "",
        "Claims:",
        "",
    ]  # fmt: skip
    lines += [f"- {'holds' if ok else 'NOT MET'}: {text}" for ok, text in claim_res.values()]
    lines += ["", f"Wall time {wall_s:.0f} s.", ""]
    return "\n".join(lines)


def _pick_md(cfg, p, label: str) -> str:
    """One pick loop's paragraph."""
    return (
        f"{label}, pick loop over {cfg.n_bins} mixed bins:"
        f" {p['picked']} of {p['attempts']} attempts picked"
        f" ({100 * p['rate']:.1f} %, 95 % CI {100 * p['rate_ci'][0]:.1f}-"
        f"{100 * p['rate_ci'][1]:.1f} %); outcomes {p['outcomes']}; no-pick reasons"
        f" {p['reasons']}. Mean {np.mean(p['picked_per_bin']):.2f} of {cfg.n_objects} objects"
        f" picked per bin, {p['cleared']} bins cleared. Of the {p['located']} attempts that"
        f" landed on an object, {100 * p['uncovered_rate']:.1f} % chose an uncovered one, the"
        f" highest in {100 * p['highest_rate']:.1f} %. Median normal error"
        f" {p['normal_median_deg']:.2f} deg, median |dz| {p['dz_abs_mm_median']:.2f} mm. Vision"
        f" {p['time_ms_median']:.0f} ms per pair (median; p95 {p['time_ms_p95']:.0f} ms). Arms:"
        f" left {100 * p['share'][0]:.0f} % / right {100 * p['share'][1]:.0f} % of picks,"
        f" {p['cycle_s']:.2f} s per pick."
    )


def table_figure(cfg, st):
    """Per-run mean |error| (with std bars) per kind beside the paper's Table 2."""
    r = st["rules"][cfg.scale_rules[0]]["offset"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    runs = np.arange(1, cfg.n_runs + 1)
    for j, k in enumerate(KINDS):
        ax.errorbar(runs + 0.1 * (j - 0.5), r[k]["mean"], yerr=r[k]["std"], fmt="o-",
                    capsize=3, label=f"{k}s (binjax)")  # fmt: skip
        pr = np.arange(1, 6)
        ax.plot(pr, PAPER["table2_mean_mm"][k], "x--", alpha=0.6, label=f"{k}s (paper)")
    ax.set_xlabel("run")
    ax.set_ylabel("|distance error| (mm)")
    ax.set_title("Table 2: offset-corrected distance error per run")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def pick_figure(cfg, st):
    """Picked objects per bin (histogram) and the attempts' outcomes."""
    p, q = st["pick"], st["pick_binjax"]
    fig, (a0, a1) = plt.subplots(1, 2, figsize=(9, 3))
    edges = np.arange(cfg.n_objects + 2) - 0.5
    a0.hist([p["picked_per_bin"], q["picked_per_bin"]], bins=edges,
            label=["paper's method", "binjax"])  # fmt: skip
    a0.set_xlabel("objects picked per bin")
    a0.set_ylabel("bins")
    a0.legend(fontsize=8)
    names = list(p["outcomes"])
    x = np.arange(len(names))
    a1.bar(x - 0.2, [p["outcomes"][n] for n in names], 0.4, label="paper's method")
    a1.bar(x + 0.2, [q["outcomes"][n] for n in names], 0.4, label="binjax")
    a1.set_xticks(x, names, rotation=30)
    a1.set_ylabel("attempts")
    fig.suptitle(f"pick loop: {p['picked']} of {p['attempts']} (paper's method),"
                 f" {q['picked']} of {q['attempts']} (binjax) attempts picked")  # fmt: skip
    fig.tight_layout()
    return fig


def frame_figure(left_rect, top, rectified):
    """One located pair: the left rectified image, the candidates' rectangles (the chosen
    one green), the triangulated matches at their left pixels (coloured by candidate)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(left_rect, cmap="gray", vmin=0, vmax=255)
    P0 = np.asarray(rectified.P0, np.float64)
    if len(top.points_rect0):
        p = np.asarray(top.points_rect0, np.float64)
        q = p @ P0[:, :3].T + P0[:, 3]
        q = q[:, :2] / q[:, 2:]
        r = np.asarray(top.match_region)
        ax.scatter(q[:, 0], q[:, 1], c=np.where(r >= 0, r % 10, -1), cmap="tab10", s=3,
                   vmin=-1, vmax=9)  # fmt: skip
    for i, c in enumerate(top.candidates):
        xy = np.vstack([c.corners_px, c.corners_px[:1]])
        chosen = i == top.index
        ax.plot(xy[:, 0], xy[:, 1], "-", color="lime" if chosen else "orange",
                lw=2.0 if chosen else 0.8)  # fmt: skip
    ax.set_title(f"{len(top.candidates)} candidates, {len(top.points_rect0)} matches;"
                 f" {'chosen: green' if top.found else top.reason}")  # fmt: skip
    ax.set_axis_off()
    fig.tight_layout()
    return fig
