"""Random bin picking with dual-arm robots (paper 002), reproduced in the rendered cell.

The pipeline is the paper's, as ``binjax.pick.locate_top_face`` implements it: candidate
rectangles of the left image (several thresholds, morphology, contours, size and
rectangularity), masked SIFT (at most 100 keypoints per region) matched one-to-one along the
rectified rows with the scale rule, Eq. 1 triangulation, a plane per face, the four corner
rays meeting it (pick point: their mean; axes at a corner), eq. 2-3's cost, the pose into
the robot's base frame.

Readings (stated once here; the report repeats them):

- The cell: ``binjax.synth``'s fixed pair ``rig("dualarm")`` (120 mm baseline, camera 0
  861 mm above the floor of ``bin_002``, so tops lie 807-837 mm away), cradles and wrapped
  adapters (``dualarm_pile``), the polarised ring light. The rig and the camera-to-robot
  transform are binjax's own calibration of rendered captures (a ChArUco board on an arm6
  flange, encoder noise; ``binjax.calib.calibrate`` and ``calibrate_handeye``, eye-to-hand),
  never the truth.
- Tables 1 and 2: "Case 1" is a bin of cradles, "Case 2" a bin of adapters; each is picked
  in the locator's priority order and the first ``per_run`` objects whose top face the cup
  lands on ("eight detected objects with priority") are measured (a fresh bin of the same
  kind when nothing more is located). Measured distance: the pick point's z in
  the calibrated camera 0 frame; reference: a laser along camera 0's axis aimed at the
  measured point, reading the true top face of the object under the cup, with the paper's
  1 mm noise (the reading at the face's centre is reported beside it: it adds the located
  centre's offset on tilted faces). Error: |measured
  - reference|; its std with ddof 1 (which reproduces Table 1's 0.70 / 0.44 from its rows).
- The offset: "the offset value is applied to correct the actual distance". Read as the mean
  signed error of run 1, per kind, subtracted in runs 1-5 (run 1 in-sample); the raw errors
  and the errors against the true distance are reported beside it.
- "Scale difference less than a single step": read as one DoG layer and as one octave
  (``binjax.stereo.match_sift``); both are measured on the same images, the first reading
  drives the pile.
- Eq. 2's weights ("determined through a large number of experiments"): fitted by
  ``binjax.pick.fit_cost_weights`` on training bins, maximising the fraction of located
  frames whose eq. 3 choice succeeds (every candidate's pick judged on the truth); the
  start weights are kept unless the fit is strictly better on those frames.
- The pick loop: mixed bins picked until empty, nothing is located or ``max_failures``
  consecutive failures (a failed pick leaves the pile; it is re-imaged). Success:
  ``binjax.base.judge_suction`` (the cup's disc on one face, tilt <= 30 deg, height error
  within 2 mm) of the pose the robot receives. "Topmost chosen": the object under the cup
  is uncovered (>= 90 % of its top face visible to camera 0; the paper's "higher objects
  are preferred" is a rule for the picking order, and an uncovered object is the one it is
  safe to take); the single highest object's rate is reported beside it.
- Rows: the tables, the weights and the pick loop run the paper's method as written
  (candidates from gray levels only); the pick loop runs again as binjax's locator, which
  adds depth-layer candidates (``binjax.pick.find_candidates_depth``) where no gray level
  gives one (touching faces of one brightness end the paper's runs early). Claims are
  stated for both rows.
- Two arms: each successful pick goes to a free arm that reaches it
  (``binjax.synth.schedule_picks``; reach and cycle figures are assumed, the paper gives
  none).

Modules: ``_settings`` (Config, QUICK, the paper's figures, Claims), ``_cell`` (calibration,
rendering, locating, judging), ``_runs`` (tables, weights, pick loop), ``_report``.
"""

import dataclasses
import time

import jax

from ...pick import LocateOptions
from .._report import ExperimentResult
from ._cell import Cell as Cell
from ._cell import calibrate_cell as calibrate_cell
from ._cell import judge as judge
from ._cell import locate as locate
from ._cell import render as render
from ._cell import true_cell as true_cell
from ._export import run_files
from ._report import (
    check_claims,
    frame_figure,
    markdown,
    metrics,
    pick_figure,
    statistics,
    table_figure,
)
from ._runs import example_frame, fit_weights, pick_loop, table_runs
from ._settings import CLAIMS as CLAIMS
from ._settings import PAPER as PAPER
from ._settings import QUICK as QUICK
from ._settings import QUICK_CLAIMS as QUICK_CLAIMS
from ._settings import SMOKE as SMOKE
from ._settings import Claims as Claims
from ._settings import Config as Config
from ._settings import check_config

NAME = "dualarm"


def write_recording(path, cell: Cell, ex: dict) -> None:
    """A rerun recording of one located pair: the cell, the cameras with their images, the
    depth cloud, and what the locator saw (``binjax.viz.log_located``)."""
    from ...viz import log_frame, log_located, recording

    with recording(path, application_id="binjax-dualarm") as rec:
        log_frame(rec, ex["scene"], ex["frame"], cell.rig)
        log_located(rec, ex["top"], cell.rectified, cell.T_base_cam0, left_rect=ex["left_rect"])


def run(cfg: Config, *, key, claims: Claims | None = None) -> ExperimentResult:
    """Run the paper-002 reproduction with PRNG ``key`` (deterministic per key).

    Returns an ``ExperimentResult``: markdown (the calibration, Tables 1 / 2 beside the
    paper's, the fitted weights, the pick loop, the claims), figures (``tables``,
    ``pick_loop``), ``results`` (config, calibration, every record) and ``metrics``
    (``distance_error_mm_mean_cradle`` / ``_adapter``, ``distance_error_mm_std_*``,
    ``normal_error_deg_median``, ``pick_success_rate``, ``topmost_chosen_rate``,
    ``stereo_time_ms_per_pair``, ...). ``claims`` default: ``QUICK_CLAIMS`` for ``QUICK``,
    else ``CLAIMS``.
    """
    check_config(cfg)
    claims = claims if claims is not None else (QUICK_CLAIMS if cfg == QUICK else CLAIMS)
    t0 = time.perf_counter()
    k_cal, k_tab, k_w, k_pick = jax.random.split(key, 4)
    cell = calibrate_cell(k_cal, cfg)
    # the paper's method: gray-level candidates only; binjax's row adds the depth fallback
    paper = LocateOptions(scale_rule=cfg.scale_rules[0], depth_range_m=tuple(cfg.depth_range_m),
                          depth_fallback=False)  # fmt: skip
    tables = table_runs(k_tab, cell, cfg, paper)
    weights = fit_weights(k_w, cell, cfg, paper) if cfg.n_train_bins else None
    if weights is None:
        weights = {"weights": list(paper.weights), "success": None, "start_success": None,
                   "frames": 0, "evaluations": 0, "records": []}  # fmt: skip
    fitted = dataclasses.replace(paper, weights=tuple(weights["weights"]))
    bins = pick_loop(k_pick, cell, cfg, fitted)
    binjax_opt = dataclasses.replace(fitted, depth_fallback=True)
    bins_binjax = pick_loop(k_pick, cell, cfg, binjax_opt, desc="dualarm pick loop (binjax)")
    ex = example_frame(k_pick, cell, cfg, fitted)
    run_dir = run_files(jax.random.fold_in(k_pick, 1), cell, cfg, binjax_opt)
    wall = time.perf_counter() - t0
    st = statistics(cfg, tables, weights, bins, bins_binjax)
    claim_res = check_claims(claims, cfg, cell, st)
    return ExperimentResult(
        name=NAME,
        markdown=markdown(cfg, cell, st, weights, claim_res, wall),
        figures={
            "located": frame_figure(ex["left_rect"], ex["top"], cell.rectified),
            "tables": table_figure(cfg, st),
            "pick_loop": pick_figure(cfg, st),
        },
        files={"locate.rrd": lambda path: write_recording(path, cell, ex)},
        run_files=run_dir,
        results={
            "config": {
                k: (list(v) if isinstance(v, tuple) else v)
                for k, v in dataclasses.asdict(cfg).items()
            },
            "claims": {
                "thresholds": dataclasses.asdict(claims),
                "hold": {k: v[0] for k, v in claim_res.items()},
                "text": {k: v[1] for k, v in claim_res.items()},
            },
            "calibration": cell.calibration,
            "tables": {rule: {k: v for k, v in s.items()} for rule, s in st["rules"].items()},
            "table_records": tables,
            "weights": {k: v for k, v in weights.items() if k != "records"},
            "pick": st["pick"],
            "bins": bins,
            "pick_binjax": st["pick_binjax"],
            "bins_binjax": bins_binjax,
            "wall_time_s": wall,
        },  # fmt: skip
        metrics=metrics(cfg, cell, st, weights),
    )


__all__ = ["CLAIMS", "Cell", "Claims", "Config", "NAME", "PAPER", "QUICK", "QUICK_CLAIMS",
           "SMOKE", "calibrate_cell", "judge", "locate", "render", "run", "true_cell"]  # fmt: skip
