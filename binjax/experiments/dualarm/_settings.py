"""The dual-arm reproduction's settings, the paper's figures and the claims."""

import dataclasses
import math

from ...errors import InputError

# Paper 002's reported figures (Table 1: one run of 8 objects per kind; Table 2: 5 runs).
PAPER = {
    "table1_mean_mm": {"cradle": 0.81, "adapter": 1.19},
    "table1_std_mm": {"cradle": 0.70, "adapter": 0.44},
    "table2_mean_mm": {"cradle": [0.81, 0.76, 0.67, 0.93, 1.09],
                       "adapter": [1.19, 1.02, 0.75, 1.26, 1.16]},
    "table2_std_mm": {"cradle": [0.70, 0.59, 0.33, 0.62, 0.43],
                      "adapter": [0.44, 0.83, 0.61, 0.64, 0.97]},
    "mean_mm": {"cradle": 0.85, "adapter": 1.08},
    "std_mm": {"cradle": 0.53, "adapter": 0.70},
    "distance_mm": (807.2, 837.2),
}  # fmt: skip

KINDS = ("cradle", "adapter")
SCALE_RULES = ("layer", "octave")


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings of ``binjax reproduce dualarm`` (defaults: the full run).

    Fields:
        calib_target: the ``calib_targets`` board the robot holds under the fixed pair.
        n_calib_views: views of the rig's calibration and the eye-to-hand capture (one
            capture serves both).
        calib_supersample: sub-pixel rays per pixel side of the calibration renders.
        lensmodel: the lens model binjax calibrates (the rendered cameras are pinhole; a
            user does not know that, so the default is OpenCV's 4-parameter distortion).
        n_objects: objects per bin (002: 10 or more).
        n_runs: Table 2's runs (run 1 is Table 1).
        per_run: objects measured per kind and run (002: 8).
        table_supersample: sub-pixel rays per pixel side of the tables' renders (odd).
        laser_sigma_mm: the laser meter's noise (002: "accurate to 1 mm"), 1 sigma.
        scale_rules: the readings of "less than a single step" measured in the tables
            (the first drives the pile; ``binjax.stereo.match_sift``).
        light: the light preset (002: ring light with diffuser and polarising filter).
        n_train_bins: bins whose picks fit eq. 2's weights.
        n_bins: bins of the pick loop (>= 100 for the paper-scale statistics).
        max_failures: consecutive failed attempts that end a bin (the pile is re-imaged
            after a failure, so the run goes on as the paper counts, but a pick that cannot
            succeed is not tried for ever).
        weight_grid: the coarse grid step of ``binjax.pick.fit_cost_weights``.
        max_table_bins: bins a table run may use to measure ``per_run`` objects.
        depth_range_m: camera-0 depths the dense matcher searches (m; the cell's working
            range: the bin's rim at 741 mm to below its floor at 861 mm), used by the
            locator's depth fallback (``LocateOptions.depth_range_m``).
    """

    calib_target: str = "charuco_7x5_30mm"
    n_calib_views: int = 20
    calib_supersample: int = 4
    lensmodel: str = "opencv4"
    n_objects: int = 12
    n_runs: int = 5
    per_run: int = 8
    table_supersample: int = 3
    laser_sigma_mm: float = 1.0
    scale_rules: tuple[str, ...] = SCALE_RULES
    light: str = "ring_polarised"
    n_train_bins: int = 20
    n_bins: int = 100
    max_failures: int = 2
    weight_grid: float = 0.1
    max_table_bins: int = 6
    depth_range_m: tuple[float, float] = (0.70, 0.90)


QUICK = Config(
    n_calib_views=12,
    calib_supersample=2,
    n_objects=10,
    n_runs=2,
    per_run=4,
    table_supersample=1,
    n_train_bins=2,
    n_bins=3,
    weight_grid=0.25,
)


# SMOKE: the smallest run that goes through every step (and every notebook cell) once, for
# the notebook's test; too small for the claims, which the tests check on QUICK.
SMOKE = dataclasses.replace(QUICK, n_calib_views=8, n_runs=1, per_run=2, n_train_bins=1,
                            n_bins=1, weight_grid=0.5)  # fmt: skip


@dataclasses.dataclass(frozen=True)
class Claims:
    """Claim thresholds: stated in the report and asserted by the tests on ``QUICK``; None
    is not claimed. Distances are offset-corrected |errors| against the laser (mm).

    Fields:
        distance_mean_max_mm: mean |distance error| per kind (mean of the runs) <= this.
        distance_truth_mean_max_mm: the same against the true distance (no laser noise).
        adapter_worse_min_runs: runs where adapters' mean error exceeds cradles' >= this.
        normal_median_max_deg: median face-normal error of the pick loop <= this.
        pick_success_min: fraction of the pick loop's attempts that succeed >= this.
        topmost_min: fraction of attempts choosing an uncovered object >= this.
        baseline_error_max_mm: |calibrated - true baseline| <= this.
        handeye_error_max_mm: |calibrated - true T_base_cam0 translation| <= this.
    """

    distance_mean_max_mm: float | None = 1.0
    distance_truth_mean_max_mm: float | None = 0.5
    adapter_worse_min_runs: int | None = 4
    normal_median_max_deg: float | None = 2.0
    pick_success_min: float | None = 0.95
    topmost_min: float | None = 0.95
    baseline_error_max_mm: float | None = 0.5
    handeye_error_max_mm: float | None = 2.0


CLAIMS = Claims()
# QUICK: 2 runs of 4 objects per kind, 3 bins: the same claims, with the run-count claim
# scaled (it needs 5 runs) and the rates at what 30 attempts can resolve.
QUICK_CLAIMS = Claims(distance_mean_max_mm=1.5, adapter_worse_min_runs=None,
                      pick_success_min=0.8, topmost_min=0.8)  # fmt: skip


def check_config(cfg: Config) -> None:
    """One InputError naming every bad field (before anything is rendered)."""
    bad = []
    for name in ("n_calib_views", "n_objects", "n_runs", "per_run", "n_bins", "max_failures"):
        v = getattr(cfg, name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            bad.append(f"{name} must be an integer >= 1 (got {v!r})")
    if cfg.n_train_bins < 0:
        bad.append(f"n_train_bins must be >= 0 (got {cfg.n_train_bins})")
    if cfg.n_calib_views < 6:
        bad.append(f"n_calib_views must be >= 6 for a stereo and hand-eye calibration"
                   f" (got {cfg.n_calib_views})")  # fmt: skip
    if cfg.per_run > cfg.n_objects:
        bad.append(f"per_run ({cfg.per_run}) cannot exceed n_objects ({cfg.n_objects})")
    if cfg.table_supersample < 1 or cfg.table_supersample % 2 == 0:
        bad.append(f"table_supersample must be an odd integer >= 1 (got {cfg.table_supersample})")
    if not cfg.scale_rules or any(r not in SCALE_RULES for r in cfg.scale_rules):
        bad.append(f"scale_rules must name some of {SCALE_RULES} (got {cfg.scale_rules!r})")
    if not (math.isfinite(cfg.laser_sigma_mm) and cfg.laser_sigma_mm >= 0):
        bad.append(f"laser_sigma_mm must be >= 0 (got {cfg.laser_sigma_mm})")
    if bad:
        raise InputError("dualarm config: " + "; ".join(bad))
