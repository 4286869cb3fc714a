"""The Hema experiments' markdown section (``binjax reproduce``'s report.md)."""

from collections import Counter

import numpy as np

from .._report import table_md
from ._picks import NUDGE_RADIUS_M
from ._settings import BINJAX_ROW, METHODS, PICK_OUTCOMES, locator_depth_range_m


def markdown(cfg, paper, claims, claim_res, summary, *, world, seg, train, test, nets, picks,
             worlds, wall) -> str:  # fmt: skip
    """One paper's report section: the segmentation table, the depth nets beside the paper,
    triangulation, the pick runs, each followed by the claims it supports and whether they
    hold (``claim_res`` of ``check_claims``; ``summary`` of ``_run.summarise``)."""
    net = nets[0]
    n_held, n_truth, tol_mm = summary.n_held, summary.n_truth, summary.tol_mm
    e_net, st_ok, st_held = summary.e_net, summary.st_ok, summary.st_held

    def claim_md(*names):
        return " ".join(
            f"Claim: {claim_res[n][1]}: **{'holds' if claim_res[n][0] else 'FAILS'}**."
            for n in names
            if n in claim_res
        )

    md = [f"## {paper.name}: {paper.title}\n"]
    md.append(
        f"Synthetic reproduction: eye-in-hand 70 mm stereo rig (`rig('stereo70')`,"
        f" {world.size[0]} x {world.size[1]} px renders resized to 128 x 96), bins of"
        f" {cfg.n_objects} wooden blocks ({_blocks_text(cfg)}), ATOT combine ="
        f" {cfg.combine}, pipeline preset `{cfg.preset}`. Wall time {wall:.0f} s. Readings"
        " the papers leave open: `binjax.experiments.hema`'s docstring.\n"
    )
    md.append("### Segmentation of the topmost object\n")
    md.append(
        f"{cfg.n_seg_scenes} random piles per light preset (the same piles under every light),"
        f" camera 0 {1e3 * cfg.pick_height_m:.0f} mm above the floor: IoU of the largest blob"
        " with the topmost object's visible region (128 x 96), and the rate at which the"
        " blob's centroid lies on the topmost object (right object). The papers: ATOT segments"
        " the topmost object better than Otsu, and fails under over-illumination and albedo"
        " effects.\n"
    )
    md.append(table_md(_seg_rows(seg)) + "\n")
    fails = [f"atot_fails_{li}" for li, _ in claims.atot_fails_under]
    md.append(claim_md("atot_vs_otsu_min", "atot_vs_otsu_max", *fails) + "\n")
    md.append("### Depth net (unified stereo imaging)\n")
    src = "the true masks" if cfg.depth_masks == "truth" else "the paper's segmentation"
    if n_truth and cfg.depth_masks != "truth":
        src += f" ({n_truth} images fell back to the true masks: too few segmented correctly)"
    n_in = min(cfg.n_test, len(train))
    test_txt = (f"the in-sample reading: {n_in} training images plus {len(test) - n_in} new"
                if cfg.test_includes_train else "all new")  # fmt: skip
    md.append(
        f"{len(train)} training images, {len(test)} test images ({test_txt}); camera 0"
        f" {1e3 * cfg.flange_height_m[0]:.0f}-{1e3 * cfg.flange_height_m[1]:.0f} mm above the"
        f" bin floor; true z {1e3 * min(s['z'] for s in test):.0f}-"
        f"{1e3 * max(s['z'] for s in test):.0f} mm. Features from {src}. Testing tolerance:"
        f" |y - t| <= {cfg.testing_tolerance:g} in the scaled output, i.e. |z error| <="
        f" {tol_mm:.2f} mm. Both readings of the papers' test sets are scored: in-sample"
        f" (the training images plus new ones, {n_in} + {cfg.n_test - n_in}: 000's text, and"
        f" 001 read the same way) and new ({n_held} images, none trained on; 001's text"
        " does not say which it means).\n"
    )
    rows = []
    for n, r in zip(nets, summary.readings, strict=True):
        e = 1e3 * np.abs(n.z_pred - n.z_true)
        rows.append({
            "net": n.label, "success (headline)": f"{100 * n.success_rate:.2f} %",
            "in-sample": f"{100 * r['in_sample']['rate']:.1f} %",
            "new images": f"{100 * r['new']['rate']:.1f} %",
            "mean / max abs z err mm": f"{e.mean():.2f} / {e.max():.2f}",
            "new images: mean abs z err mm": round(float(r["new"]["err_mm"].mean()), 2)
            if n_held else "-",
            "epochs": n.epochs, "reached tolerance": n.converged, "SSE": f"{n.sse:.2e}",
            "train time s": round(n.train_time_s, 2),
        })  # fmt: skip
    rows.append({"net": "paper", "success (headline)": f"{100 * paper.success_rate:.2f} %",
                 "in-sample": "-", "new images": "-",
                 "mean / max abs z err mm": f"~{paper.z_error_mm:g} / -" if paper.z_error_mm
                 else "-", "new images: mean abs z err mm": "-", "epochs": paper.epochs,
                 "reached tolerance": True, "SSE": "-",
                 "train time s": paper.train_time_s})  # fmt: skip
    md.append(table_md(rows) + "\n")
    if not net.converged:
        md.append(
            f"The net did not reach the training tolerance {cfg.training_tolerance:g} in"
            f" {cfg.max_epochs} epochs (SSE {net.sse:.2e}); it is evaluated and used as it"
            " is.\n"
        )
    md.append(
        "Training time is warm (compiled beforehand), one CPU process, float64; the papers'"
        " times are MATLAB on a 2000s PC. "
        + claim_md("depth_success", "depth_success_max", "heldout_error")
        + "\n"
    )
    md.append(
        f"Stereo comparison (the left and right blob centroids triangulated with the true rig):"
        f" mean |z error| {summary.st_mean:.2f} mm, max {summary.st_max:.2f} mm, vs the net's"
        f" {float(e_net.mean()):.2f} / {float(e_net.max()):.2f} mm on the whole test set"
        f" ({int((~st_ok).sum())} not triangulated); on the {n_held} new images"
        f" {st_held:.2f} mm vs the net's {summary.measured['net_mm']:.2f} mm. "
        + claim_md("stereo_vs_net")
        + "\n"
    )
    md.append("### Pick runs\n")
    lo_p, hi_p = summary.paper_single["wilson"]
    md.append(
        f"{cfg.n_bins} random bins of {cfg.n_objects}; segment -> locate -> pick (the 18 mm"
        f" cup's footprint on the chosen object's top face and |z error| <="
        f" {1e3 * cfg.z_tolerance_m:g} mm). Counted as the papers count: {cfg.n_objects}"
        " attempts per bin, one per object, the run going on after a failed attempt (the"
        " block the cup met, or the topmost, nudged: lifted and dropped again within"
        f" {1e3 * NUDGE_RADIUS_M:.0f} mm, and the bin re-rendered); beside it the"
        " stop-at-first-failure count of the same runs (the successes before a bin's first"
        " failure). The same bins with z from the net (the paper), from triangulation, the"
        " true z at the centroid (oracle z), and the true top face's centroid and z (perfect"
        " segmentation and z)"
        + (", and binjax's own locator (the last row, below)" if BINJAX_ROW in picks else "")
        + f". Paper: one bin, {paper.picked} of {cfg.n_objects} (Wilson 95 %"
        f" {100 * lo_p:.0f}-{100 * hi_p:.0f} % per attempt: a single bin cannot separate"
        " much).\n"
    )
    prow = []
    for src, pk in picks.items():
        ps = summary.pick_stats[src]
        fails = [a["outcome"] for a in pk["attempts"] if a["outcome"] != "picked"]
        label = "binjax (own locator)" if src == BINJAX_ROW else src
        lo, hi = ps["rate_ci"]
        row = {"z from": label,
               "picked per bin (papers' count)": f"{ps['mean']:.2f} ({ps['lo']:.2f}-"
               f"{ps['hi']:.2f})",
               "before first failure": f"{ps['mean_stop']:.2f} ({ps['lo_stop']:.2f}-"
               f"{ps['hi_stop']:.2f})",
               "per attempt": f"{ps['n_picked']}/{ps['n_attempts']} = {100 * ps['rate']:.1f} %"
               f" ({100 * lo:.0f}-{100 * hi:.0f} %)"}  # fmt: skip
        row |= {o: fails.count(o) for o in PICK_OUTCOMES[1:]}
        row["emptied"] = ps["emptied"]
        prow.append(row)
    md.append(table_md(prow) + "\n")
    md.append("Intervals: 95 %, normal over bins for the counts, Wilson for the rates.\n")
    if BINJAX_ROW in picks:
        md.append(_binjax_md(cfg, world, picks[BINJAX_ROW]) + "\n")
    md.append(claim_md("pick_net", "pick_truth", "pick_perfect", "pick_binjax") + "\n")
    if worlds:
        md.append(_worlds_md(cfg, paper, summary, worlds) + "\n")
    md.append(_features_md() + "\n")
    md.append(_verdict_md(cfg, paper, claim_res, summary) + "\n")
    return "\n".join(md)


def _verdict_md(cfg, paper, claim_res, summary) -> str:
    """What reproduces, what does not, and why: the claims' own sentences, grouped."""
    m, r = summary.measured, summary.readings[0]

    def said(*names):
        return "; ".join(f"{claim_res[n][1]} ({'holds' if claim_res[n][0] else 'FAILS'})"
                         for n in names if n in claim_res)  # fmt: skip

    fails = [k for k in claim_res if k.startswith("atot_fails_")]
    seg = said("atot_vs_otsu_min", "atot_vs_otsu_max", *fails)
    out = ["### What reproduces, what does not, and why\n"]
    if seg:
        out.append(f"- Reproduces: the segmentation's ranking and its failures: {seg}.")
    out.append(
        f"- Reproduces on the training images only: the depth net's success"
        f" {100 * r['in_sample']['rate']:.1f} % in-sample (the paper:"
        f" {100 * paper.success_rate:.2f} %); on images it was not trained on"
        f" {100 * r['new']['rate']:.1f} %. Why: past the copies' overlap the unified image's"
        " SVD features no longer change with the disparity, so the net learns z from the"
        " blob's apparent size, which the pile and the camera height change ("
        + said("depth_success", "depth_success_max", "heldout_error")
        + ")."
    )
    out.append(
        f"- Does not reproduce: the pick count with the net's z, {m['pick_net']:.2f} per bin"
        f" against the paper's {paper.picked} of {cfg.n_objects}. Why: its z errors exceed the"
        f" bellows' {1e3 * cfg.z_tolerance_m:g} mm; with the true z at the blob's centroid the"
        f" same blobs give {m['pick_truth']:.2f} per bin (the centroid leaves the top face when"
        f" the blob takes in a neighbour), and with perfect segmentation and z"
        f" {m['pick_perfect']:.2f} (the loop and the cup model do not limit it) ("
        + said("pick_net", "pick_truth", "pick_perfect")
        + ")."
    )
    if "pick_binjax" in claim_res:
        out.append(f"- binjax's own locator, not the papers' method: {said('pick_binjax')}.")
    return "\n".join(out) + "\n"


def _worlds_md(cfg, paper, summary, worlds) -> str:
    """The papers' method in this world and in the others (``WORLDS``), one row each."""
    j = summary.j_atot
    ps = summary.pick_stats["net"]
    r0 = summary.readings[0]
    rows = [{"world": "this run", "light": cfg.light, "layout": cfg.layout
             + (", flat" if cfg.flat_stacking else ""),
             "camera 0 mm": "-".join(f"{1e3 * h:.0f}" for h in sorted(set(cfg.flange_height_m))),
             "ATOT IoU": round(float(summary.default["iou"][:, j].mean()), 3),
             "right object": f"{100 * summary.default['right'][:, j].mean():.0f} %",
             "depth in-sample": f"{100 * r0['in_sample']['rate']:.1f} %",
             "depth new": f"{100 * r0['new']['rate']:.1f} %",
             "true masks": f"{summary.n_truth}/{summary.n_depth}",
             "tolerance mm": round(summary.tol_mm, 2),
             "picked per bin": f"{ps['mean']:.2f} ({ps['lo']:.2f}-{ps['hi']:.2f})",
             "per attempt": f"{100 * ps['rate']:.1f} %"}]  # fmt: skip
    for w, r in worlds.items():
        p, st = r["picks"], r["settings"]
        rows.append({"world": w, "light": st["light"], "layout": st["layout"]
                     + (", flat" if st["flat_stacking"] else ""),
                     "camera 0 mm": "-".join(f"{1e3 * h:.0f}"
                                             for h in sorted(set(st["flange_height_m"]))),
                     "ATOT IoU": round(r["iou"], 3),
                     "right object": f"{100 * r['right_rate']:.0f} %",
                     "depth in-sample": f"{100 * r['depth_success_rate_in_sample']:.1f} %",
                     "depth new": f"{100 * r['depth_success_rate_new']:.1f} %",
                     "true masks": f"{r['depth_sources'].get('truth', 0)}"
                                   f"/{sum(r['depth_sources'].values())}",
                     "tolerance mm": round(r["tolerance_mm"], 2),
                     "picked per bin": f"{p['mean']:.2f} ({p['lo']:.2f}-{p['hi']:.2f})",
                     "per attempt": f"{100 * p['rate']:.1f} %"})  # fmt: skip
    return (
        "### The papers' method in other worlds\n\n"
        "The same method (ATOT, the net, the pick runs with the net's z; the net's"
        f" {cfg.n_hidden} hidden units) in worlds closer to the papers' stated conditions:"
        " `faithful` lights the bin indirectly (an area light high over it, soft shadows, so"
        " lower surfaces are occluded and the top block is the brightest: the papers' premise),"
        " holds the camera at one height at which the bin's floor fills the common view, and"
        " lays the blocks across the whole 260 x 200 mm area, partially occluding;"
        " `faithful_flat` lays every block flat. Depth success in both readings, picks"
        f" counted as the papers count (paper: {paper.picked} of {cfg.n_objects}). `true"
        " masks`: the depth images whose features came from the true masks because the"
        " papers' segmentation gave no blob on a topmost block (an IoU of 0 means it found"
        " none); the depth rates there measure the net, not the segmentation.\n\n" + table_md(rows)
    )


def _features_md() -> str:
    return (
        "What the depth net can learn from: the unified image's SVD features carry the"
        " disparity only while the two blobs' copies overlap; once they are apart the"
        " singular values no longer change with the offset (`tests/test_depth.py` shows"
        " the same values at offsets of 22 and 26 px at 128 x 96), so beyond that the net"
        " learns z from the blob's apparent size alone."
    )


def _binjax_md(cfg, world, pk) -> str:
    """What the pick table's rows are: the papers' method and binjax's own locator."""
    W, H = world.size
    Wl, Hl = cfg.locator_size or (W, H)
    near, far = locator_depth_range_m(cfg)
    up = (f" (the {W} x {H} renders upsampled to it by the rectification's bilinear remap:"
          " no new information)" if (Wl, Hl) != (W, H) else "")  # fmt: skip
    matcher = {"sgbm": "dense SGBM disparities (`cv2.StereoSGBM`; the wooden blocks carry"
               " little SIFT texture)", "sift": "masked SIFT matches"}  # fmt: skip
    matcher = matcher[cfg.locator_method]
    tilt = np.array([a["tilt_deg"] for a in pk["attempts"] if a.get("tilt_deg") is not None])
    tilt_txt = (f"median {np.median(tilt):.1f} deg, max {tilt.max():.1f} deg" if tilt.size
                else "none located")  # fmt: skip
    if cfg.locator_rig == "true":
        rig_txt, he_txt = "the true rig (an oracle: no calibration step)", "the true rig"
    else:
        c = world.locator_calibration
        rig_txt = (
            "the pair binjax calibrated (`binjax.calib.calibrate` on the detected corners of a"
            f" rendered {c['target']} capture, {c['views']} views on an {c['pair_robot']}:"
            f" {c['rms_px']:.2f} px RMS, baseline {c['baseline_error_mm']:.3f} mm off the"
            " truth)"
        )
        he_txt = (
            f"binjax's eye-in-hand calibration on the {c['robot']} (`calibrate_handeye`,"
            " from the reported, noisy flange poses:"
            f" {c['handeye_error_mm']:.2f} mm and {c['handeye_error_deg']:.3f} deg off the"
            " truth)"
        )
    why = Counter(a["reason"] for a in pk["attempts"] if a.get("reason"))
    why_txt = ", ".join(f"{k} {v}" for k, v in sorted(why.items())) or "none"
    return (
        "Rows: `net` is the papers' method (the ATOT blob's centroid for x, y and the"
        " unified-stereo-imaging net's z); `stereo`, `truth` and `perfect` keep its centroid"
        " and change its z, or replace both by oracles. `binjax` is binjax's own locator, not"
        " the papers': `binjax.pick.locate_top_face` on the same full-size pair that the"
        f" papers' method resizes to 128 x 96, rectified through {rig_txt} at {Wl} x {Hl}"
        f"{up}; rectangle candidates (Otsu's and ATOT's levels with offsets"
        f" {', '.join(f'{o:+g}' for o in cfg.locator_offsets)}), {matcher} over camera-0"
        f" depths {1e3 * near:.0f}-{1e3 * far:.0f} mm (the bin's rim to its floor), a robust"
        " plane per face, the corner rays meeting it, eq. 2-3's choice; T_base_cam0 ="
        f" T_base_flange @ T_flange_cam0 of {he_txt}. They differ because the papers'"
        " pick point is a threshold blob's centroid (off the top face when the blob takes in"
        " touching blocks or misses part of the face) at a net's z (which does not"
        " generalise to new piles), while binjax's is the centre of one located rectangular"
        " face at the height of that face's own fitted plane. The same bins, the same"
        " success rule and counting: the located pose may be tilted"
        f" ({tilt_txt} from vertical); the vertical-drop rule judges its position. A face"
        f" not located is a NO_PICK (reasons: {why_txt}). Counted both ways, as every row:"
        f" {np.mean(pk['picked']):.2f} objects per bin over the whole run,"
        f" {np.mean(pk['picked_stop']):.2f} before the first failure."
    )


def _seg_rows(seg) -> list[dict]:
    rows = []
    for light, r in seg.items():
        for j, name in enumerate(METHODS):
            rows.append({"light": light, "method": name,
                         "mean IoU": round(float(r["iou"][:, j].mean()), 3),
                         "right object": f"{100 * r['right'][:, j].mean():.0f} %"})  # fmt: skip
    return rows


def _blocks_text(cfg) -> str:
    b = np.asarray(cfg.block_size_m) * 1e3
    if np.all(b[:, 0] == b[:, 1]):
        return f"identical {b[0, 0]:g} x {b[1, 0]:g} x {b[2, 0]:g} mm"
    return " x ".join(f"{lo:g}-{hi:g}" for lo, hi in b) + " mm"
