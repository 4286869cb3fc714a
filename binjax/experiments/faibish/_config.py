"""Paper 003's reproduction: the settings and the paper's reported figures."""

import dataclasses

from ...errors import InputError

NAME = "faibish"
CUBE = "circle_cube_500mm"
#: the SCARA's planar target (a 4-axis arm cannot tilt the cube to show it three faces)
SCARA_TARGET = "chessboard_9x6_60mm"
CLASSIFIERS = ("fisher", "nn", "cnn", "perceptron", "mlp")
CLASSIFIER_TEXT = {
    "fisher": "Fisher LDA (paper: best)",
    "nn": "nearest neighbour",
    "cnn": "condensed NN (Hart)",
    "perceptron": "perceptron",
    "mlp": "MLP (Fig. 8's non-linear boundary)",
    "binjax_fisher_colour": "binjax: Fisher + mean Lab colour",
}
PAPER_RATES = {
    "paper_missed_rate": 0.08,
    "nonpaper_as_paper_rate": 0.02,
    "paper_correct_rate_fused": 0.90,
}
PAPER_POSITION_MM = (12.0, 20.0, 2.0)
PAPER_ORIENTATION_DEG = 2.0
PAPER_SUBFRAME_MS = 80.0


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings (m, s, rad unless the name says otherwise).

    Fields:
        n_learn, n_test: learning and held-out objects; per_frame: objects a frame.
        n_reference: empty-belt frames for the reference; supersample: rays a pixel side.
        n_cube_views: calibration views of the circle cube; cube_supersample their rays a
            pixel side.
        levels: GLCM gray levels.
        close_px, fill_holes: ``SegmentOptions``' closing radius (px) and hole filling, for
            every row: the paper's segmentation gives one blob an object, and at 2.3 mm a
            pixel its median filter alone does not rejoin a sheet that dark print splits.
        belt_speed_m_s, latency_s: belt speed and capture-to-pick latency (vision + reach).
        timing_jitter_s: std of the pick time's error about the planned one.
        cost_threshold: the decision's threshold (the paper's 1.2).
        measured_error: (mm, deg) of the hand-measured camera-to-robot transform (ablation).
        scara_views: views of ``SCARA_TARGET`` on the SCARA's flange for its eye-to-hand
            transform; scara_height_error_m: the error of the target height measured on the
            flange (the prior that resolves the SCARA's unobservable z).
        probe_noise_ns, probe_outlier_p, probe_outlier_ns: the probe (``probe_reads``).
        arm_cycle_s, probe_s: arm time per pick and per probing.
        mlp_hidden: hidden units of the MLP head.
    """

    n_learn: int = 50
    n_test: int = 500
    per_frame: int = 4
    n_reference: int = 3
    supersample: int = 3
    n_cube_views: int = 6
    cube_supersample: int = 3
    levels: int = 16
    close_px: int = 2
    fill_holes: bool = True
    belt_speed_m_s: float = 0.10
    latency_s: float = 0.6
    timing_jitter_s: float = 0.01
    cost_threshold: float = 1.2
    measured_error: tuple[float, float] = (5.0, 0.5)
    scara_views: int = 8
    scara_height_error_m: float = 0.001
    probe_noise_ns: float = 1.0
    probe_outlier_p: float = 0.15
    probe_outlier_ns: tuple[float, float] = (50.0, 200.0)
    arm_cycle_s: float = 1.2
    probe_s: float = 5.5
    mlp_hidden: int = 8


QUICK = Config(n_test=60, supersample=1, n_cube_views=4, cube_supersample=1)
SMOKE = Config(n_learn=20, n_test=12, supersample=1, n_cube_views=4, cube_supersample=1)
"""The notebook's short run under the test suite (a smoke test: no claim is read from it)."""


def check_config(cfg: Config) -> None:
    """InputError naming the field when a setting cannot work."""
    if cfg.n_learn < 10 or cfg.n_test < 1:
        raise InputError(
            f"faibish: n_learn must be >= 10 and n_test >= 1, got {cfg.n_learn}, {cfg.n_test}"
        )
    if cfg.n_cube_views < 3:
        raise InputError(f"faibish: n_cube_views must be >= 3 (hand-eye), got {cfg.n_cube_views}")
    if cfg.supersample < 1 or cfg.per_frame < 1 or cfg.n_reference < 1:
        raise InputError("faibish: supersample, per_frame and n_reference must be >= 1")
