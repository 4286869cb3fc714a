"""Hema et al. (paper 000): stereo vision for a bin-picking Adept Cobra 600, reproduced.

Rendered with the eye-in-hand 70 mm rig (``binjax.synth``): 53 stereo images of a bin of 6
wooden blocks, 43 for training, tested on all 53 (the paper's text); ATOT with
``T = min(tm_left, tm_right)`` against ATOT-max and Otsu under four light presets; the
10-H-1 depth net (Table 1: 18 hidden units, training tolerance 0.0005; the text's reading,
5 hidden units and 0.01, is trained and reported beside it); triangulated z for comparison;
and >= 100 random bins of 6, one attempt per object, the run going on after a failure (the
paper's count: 5 of 6; the stop-at-first-failure count beside it), with z from the net,
from triangulation, the true depth, and with perfect segmentation (oracles), and the same
bins picked by binjax's own locator (``binjax.pick.locate_top_face``, the "binjax"
row: not the papers' method). The readings the papers leave open are listed in
``binjax.experiments.hema``'s docstring.
"""

import dataclasses

from .hema import Claims, HemaSettings, PaperFigures, run_hema

NAME = "hema-cobra"

PAPER = PaperFigures(
    name=NAME,
    title="Hema et al., stereo vision for a bin-picking Adept Cobra 600 (paper 000)",
    success_rate=0.9387,
    epochs=14719,
    train_time_s=30.0,
    picked=5,
    z_error_mm=1.0,
)

# The claims the report states and tests/test_hema_experiments.py asserts on QUICK (key 0);
# the full run states the same claims with its own numbers.
CLAIMS = Claims(
    depth_success_min=0.2,
    heldout_error_mm_min=2.0,
    pick_net_mean_max=1.5,
    pick_perfect_mean_min=4.0,
    pick_truth_mean_min=0.5,
    # QUICK: 17 of 36 attempts (47 %; 14 of 36 before the depth layers of one height)
    pick_binjax_rate_min=0.2,
    atot_minus_otsu_min=0.1,
    atot_fails_under=(("uneven", 0.5), ("over", 0.5)),
)


@dataclasses.dataclass(frozen=True)
class Config(HemaSettings):
    """Paper 000's values (see ``HemaSettings`` for every field)."""

    paper: str = "000"
    preset: str = "cobra"
    combine: str = "min"
    n_objects: int = 6
    n_train: int = 43
    n_test: int = 53
    test_includes_train: bool = True
    n_hidden: int = 18
    training_tolerance: float = 0.0005
    alt_hidden: int | None = 5
    alt_tolerance: float | None = 0.01


QUICK = Config(
    n_train=16,
    n_test=22,
    n_seg_scenes=5,
    n_bins=6,
    image_scale=0.4,
    max_epochs=20000,
    max_retake=2,
    n_calib_views=10,
    calib_supersample=2,
    compare_worlds=("faithful",),  # one other world per paper's quick run
)

# SMOKE: the smallest run through every step (and every notebook cell), for the notebook's
# test; too small for the claims, which the tests check on QUICK. Its binjax locator sees
# through the true rig: no calibration step (45-60 s a kernel); QUICK calibrates.
SMOKE = dataclasses.replace(QUICK, n_train=8, n_test=10, n_seg_scenes=2, n_bins=2,
                            lights=("default", "over"), pick_z_sources=("net", "perfect"),
                            max_epochs=2000, compare_worlds=(),
                            locator_rig="true")  # fmt: skip


def run(cfg: Config, *, key):
    """Run the paper-000 reproduction with PRNG ``key`` (deterministic per key).

    Returns an ``ExperimentResult``: markdown (segmentation table per light and method, the
    depth net beside the paper's 93.87 % / 14,719 epochs / 30 s, triangulated z, the pick
    runs beside 5 of 6), figures (``bin``, ``atot_vs_otsu``, ``error_vs_epoch``,
    ``z_errors``, ``pick_runs``), ``results`` (config, claims, per-sample numbers) and
    ``metrics`` (``depth_success_rate``, ``z_error_mm_mean`` ... ``stereo_z_error_mm_mean``,
    ``picked_per_bin_mean_binjax`` / ``pick_success_rate_binjax`` of binjax's own locator).
    """
    return run_hema(cfg, PAPER, CLAIMS, key=key)
