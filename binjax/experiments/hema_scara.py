"""Hema et al. (paper 001): stereo sensors for a bin-picking Adept SCARA robot, reproduced.

Same pipeline as paper 000 (``hema_cobra``) with paper 001's differences: the masked
Gaussian regional filter, ``T = max(tam, tbn)``, singular values below 1 dropped, the 10-5-1
net with training tolerance 0.001; 40 training images and 53 (new) test images; bins of 7
blocks (paper: 6 of 7 picked, 85.7 %); the pick runs' "binjax" row is binjax's own locator
(``binjax.pick.locate_top_face``), not the paper's method. Readings:
``binjax.experiments.hema``'s docstring.
"""

import dataclasses

from .hema import Claims, HemaSettings, PaperFigures, run_hema

NAME = "hema-scara"

PAPER = PaperFigures(
    name=NAME,
    title="Hema et al., stereo sensors for a bin-picking Adept SCARA robot (paper 001)",
    success_rate=0.9245,
    epochs=15112,
    train_time_s=70.7,
    picked=6,
    z_error_mm=None,
)

# The claims the report states and tests/test_hema_experiments.py asserts on QUICK (key 0);
# the full run states the same claims with its own numbers.
CLAIMS = Claims(
    depth_success_max=0.5,
    heldout_error_mm_min=2.0,
    pick_net_mean_max=1.5,
    pick_perfect_mean_min=4.0,
    pick_truth_mean_min=0.5,
    # QUICK: 23 of 42 attempts (55 %; 13 of 42 before the depth layers of one height)
    pick_binjax_rate_min=0.2,
    atot_minus_otsu_min=0.1,
    # QUICK: 0.070 and 0.481 (default light 0.679); scored against the tied-topmost block
    # under the blob since the ties fix, which raised "over" from under 0.45
    atot_fails_under=(("uneven", 0.1), ("over", 0.5)),
)


@dataclasses.dataclass(frozen=True)
class Config(HemaSettings):
    """Paper 001's values (see ``HemaSettings`` for every field)."""

    paper: str = "001"
    preset: str = "scara"
    combine: str = "max"
    n_objects: int = 7
    n_train: int = 40
    n_test: int = 53
    test_includes_train: bool = False
    n_hidden: int = 5
    training_tolerance: float = 0.001
    alt_hidden: int | None = None
    alt_tolerance: float | None = None


QUICK = Config(
    n_train=16,
    n_test=8,
    n_seg_scenes=5,
    n_bins=6,
    image_scale=0.4,
    max_epochs=20000,
    max_retake=2,
    n_calib_views=10,
    calib_supersample=2,
    compare_worlds=("faithful_flat",),  # one other world per paper's quick run
)

# SMOKE: the smallest run through every step (and every notebook cell), for the notebook's
# test; too small for the claims, which the tests check on QUICK. Its binjax locator sees
# through the true rig: no calibration step (45-60 s a kernel); QUICK calibrates.
SMOKE = dataclasses.replace(QUICK, n_train=8, n_test=10, n_seg_scenes=2, n_bins=2,
                            lights=("default", "over"), pick_z_sources=("net", "perfect"),
                            max_epochs=2000, compare_worlds=(),
                            locator_rig="true")  # fmt: skip


def run(cfg: Config, *, key):
    """Run the paper-001 reproduction with PRNG ``key`` (deterministic per key).

    Returns an ``ExperimentResult``: markdown (segmentation table, the depth net beside the
    paper's 92.45 % / 15,112 epochs / 70.7 s, triangulated z, the pick runs beside 6 of 7),
    figures (``bin``, ``atot_vs_otsu``, ``error_vs_epoch``, ``z_errors``, ``pick_runs``),
    ``results`` and ``metrics`` as ``hema_cobra.run``.
    """
    return run_hema(cfg, PAPER, CLAIMS, key=key)
