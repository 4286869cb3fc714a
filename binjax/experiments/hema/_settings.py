"""Settings, constants, the papers' reported numbers and the claims of the Hema experiments."""

import dataclasses
import math

from ...errors import InputError
from ...synth import bin_000

METHODS = ("ATOT-min", "ATOT-max", "Otsu")
LIGHTS = ("default", "uneven", "specular", "over")
TARGET_RANGE = 0.8  # depths are trained as bipolar targets in [-0.8, 0.8]
PICK_OUTCOMES = ("picked", "no_pick", "off_face", "z_error", "bad_z")
Z_SOURCES = ("net", "stereo", "truth", "perfect")
BINJAX_ROW = "binjax"  # the pick runs' row of binjax's own locator (``locate_top_face``)
LOCATOR_METHODS = ("sgbm", "sift")


@dataclasses.dataclass(frozen=True)
class HemaSettings:
    """Settings shared by both papers (each paper's module sets its own defaults).

    Fields (m, rad, s; counts):
        paper: "000" or "001". preset: the depth pipeline preset ("cobra" / "scara").
        combine: ATOT's combination of the two images' levels, "min" (000) / "max" (001).
        n_objects: blocks per bin (000: 6, 001: 7).
        n_train, n_test: training images and test images. Both readings of the papers'
            test sets are evaluated: "in-sample" (the training images plus ``n_test -
            n_train`` new ones: 000's "53 images, 43 for training, tested on 53", and 001
            read the same way, 40 + 13) and "new" (``n_test`` images none of which was
            trained on); ``test_includes_train`` names the headline reading (000's text:
            in-sample; 001's text does not say, so its headline is all new).
        n_hidden, training_tolerance: the net's hidden units and SSE stopping tolerance;
            ``alt_hidden`` / ``alt_tolerance``: the other reading where the paper
            contradicts itself (000: text 5 / 0.01 vs Table 1 18 / 0.0005), or None.
        learning_rate, momentum, max_epochs: back-propagation (papers: 0.1, 0.3).
        testing_tolerance: |y - t| in the scaled output for a test success (0.01).
        z_scale_m: depth range mapped onto the net's output [-0.8, 0.8].
        flange_height_m: (min, max) camera-0 height above the bin floor for the depth data.
        pick_height_m: camera-0 height above the floor for the pick runs.
        lights: light presets of the segmentation comparison; n_seg_scenes per preset.
        n_bins: pick-run bins; cup_diameter_m, z_tolerance_m: the suction cup (18 mm, 2 mm).
        pick_z_sources: the z of the pick runs: "net" (the paper) first, then "stereo",
            "truth" (oracle z) and "perfect" (oracle segmentation and z) for comparison
            (same bins).
        block_size_m: ((min, max) length, width, thickness) of the blocks (``random_pile``);
            default identical 60 x 40 x 25 mm blocks (the papers' "six wooden blocks" /
            "similar geometrical shaped objects": a net can only learn z from the apparent
            size of one known block).
        image_scale: render size relative to 640 x 480 (1.0; 0.4 for quick runs: 256 x 192,
            still resized to 128 x 96).
        depth_masks: "segmented" (the paper's segmentation, re-taking images whose blob
            is not the topmost object) or "truth" (the true masks).
        max_retake: at most this many times n images are drawn for the depth data.
        light: the light of the depth data and the pick runs (a ``binjax.synth`` preset;
            the segmentation study uses ``lights``).
        layout, flat_stacking: ``binjax.synth.random_pile``'s ``layout`` ("pile": Gaussian
            drop points about the centre; "spread": uniform over the 260 x 200 mm
            effective area, partially occluding) and ``flat`` (every block lies flat).
        compare_worlds: other worlds (``WORLDS``) in which the papers' method (depth data,
            net, the net's pick runs) is run again beside this one, so the report says
            which of the papers' conditions their results need.
        binjax_locator: also run the same bins with binjax's own locator, the "binjax" row
            (``binjax.pick.locate_top_face`` on the rectified full-size pair: rectangle
            candidates, stereo matches, robust plane, corner rays, eq. 2-3), not the papers'.
        locator_method: its matcher, "sgbm" (dense ``cv2.StereoSGBM``; the default: the
            wooden blocks carry little SIFT texture) or "sift".
        locator_offsets: gray-level offsets of its rectangle candidates' thresholds (about
            Otsu's and ATOT's levels): up to +60 so that touching blocks in the dark bin
            (the topmost the brightest) come apart.
        locator_size: (W, H) px of the rectified pair it works on (the papers' 640 x 480
            camera; quick renders are upsampled to it by the rectification's bilinear
            ``cv2.remap``: no new information) or None for the render size.
        locator_rig: the rig the locator sees through: "calibrated" (the default: the pair
            and the hand-eye ``T_flange_cam0`` as binjax calibrates them from rendered board
            captures, ``binjax.experiments._rigcal.calibrate_rig``, at the cameras' 640 x 480
            whatever ``image_scale``: smaller renders are the same cameras scaled) or "true"
            (the renderer's own cameras and hand-eye: no calibration error).
        calib_target: the ``calib_targets`` board of those captures (on the table at the bin).
        calib_robot: the robot that moves the rig over it: "arm6", "scara4" (planar motion:
            the hand-eye's vertical is fixed by the robot's touch-off of the board, its
            ``target_height_m``; the pair is calibrated from a second, bench capture on an
            arm6: the SCARA's own yaw-only views leave the intrinsics weak) or None for the
            paper's (001: "scara4", else "arm6").
        n_calib_views, calib_supersample: views per capture and their sub-pixel rays per
            pixel side (2 or more: 1 aliases the corners into 0.2-0.5 deg of hand-eye error).
        calib_lensmodel: the lens model calibrated ("opencv4": the rendered lenses' k3 is 0).
        calib_seed: the captures' PRNG seed (``jax.random.key(calib_seed)``).
    """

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
    learning_rate: float = 0.1
    momentum: float = 0.3
    max_epochs: int = 60000
    testing_tolerance: float = 0.01
    z_scale_m: tuple[float, float] = (0.25, 0.50)
    flange_height_m: tuple[float, float] = (0.40, 0.50)
    pick_height_m: float = 0.45
    lights: tuple[str, ...] = LIGHTS
    n_seg_scenes: int = 50
    n_bins: int = 100
    cup_diameter_m: float = 0.018
    z_tolerance_m: float = 0.002
    block_size_m: tuple = ((0.060, 0.060), (0.040, 0.040), (0.025, 0.025))
    pick_z_sources: tuple[str, ...] = Z_SOURCES
    image_scale: float = 1.0
    depth_masks: str = "segmented"
    max_retake: int = 4
    light: str = "default"
    layout: str = "pile"
    flat_stacking: bool = False
    compare_worlds: tuple[str, ...] = ("faithful", "faithful_flat")
    binjax_locator: bool = True
    locator_method: str = "sgbm"
    locator_offsets: tuple[float, ...] = (-20.0, 0.0, 20.0, 40.0, 60.0)
    locator_size: tuple[int, int] | None = (640, 480)
    locator_rig: str = "calibrated"
    calib_target: str = "charuco_7x5_30mm"
    calib_robot: str | None = None
    n_calib_views: int = 20
    calib_supersample: int = 4
    calib_lensmodel: str = "opencv4"
    calib_seed: int = 0


# The worlds of the papers' method. "binjax": today's (the settings as given: a point light
# 260 mm above the floor with 1/r^2 falloff, camera 0 at 400-500 mm for the depth data, blocks
# dropped in Gaussian piles). "faithful": the papers' conditions as their text states them:
# no direct light on the bin (``"diffuse"``: an area light high over the bin, soft shadows,
# so lower surfaces are occluded and the top block is the brightest), one fixed camera height
# at which the bin's 260 x 200 mm floor fills the pair's common view (camera 0 280 mm above
# the floor: 640 x 480 px at f = 520 px see 274 x 258 mm of floor in common), blocks laid
# across the whole effective area, partially occluding. "faithful_flat": the same with every
# block lying flat (stacks, no tilt).
FAITHFUL_HEIGHT_M = 0.28
WORLDS = {
    "binjax": {},
    "faithful": dict(light="diffuse", layout="spread", flange_height_m=(FAITHFUL_HEIGHT_M,) * 2,
                     pick_height_m=FAITHFUL_HEIGHT_M, z_scale_m=(0.15, 0.30)),
    "faithful_flat": dict(light="diffuse", layout="spread", flat_stacking=True,
                          flange_height_m=(FAITHFUL_HEIGHT_M,) * 2,
                          pick_height_m=FAITHFUL_HEIGHT_M, z_scale_m=(0.15, 0.30)),
}  # fmt: skip


def world_settings(cfg: HemaSettings, world: str) -> HemaSettings:
    """``cfg`` in one of ``WORLDS`` (its fields replaced; the rest, counts included, kept)."""
    if world not in WORLDS:
        raise InputError(f"unknown world {world!r}; choose from {sorted(WORLDS)}")
    return dataclasses.replace(cfg, compare_worlds=(), **WORLDS[world])


def check_settings(cfg: HemaSettings) -> None:
    """Raise InputError (before anything is rendered) for settings that cannot run."""
    if cfg.combine not in ("min", "max"):
        raise InputError(f"combine must be 'min' (000) or 'max' (001), got {cfg.combine!r}")
    if cfg.depth_masks not in ("segmented", "truth"):
        raise InputError(f"depth_masks must be 'segmented' or 'truth', got {cfg.depth_masks!r}")
    if cfg.n_train < 2 or cfg.n_test < 1:
        raise InputError("n_train must be >= 2 and n_test >= 1 images")
    if cfg.test_includes_train and cfg.n_test < cfg.n_train:
        raise InputError("with test_includes_train, n_test must be >= n_train")
    if cfg.n_objects < 1 or cfg.n_bins < 0 or cfg.n_seg_scenes < 1:
        raise InputError("n_objects >= 1, n_bins >= 0 and n_seg_scenes >= 1 are needed")
    z0, z1 = cfg.z_scale_m
    if not z1 > z0 > 0:
        raise InputError(f"z_scale_m must be (z_min, z_max) with 0 < z_min < z_max: {(z0, z1)}")
    h0, h1 = cfg.flange_height_m
    if not h1 >= h0 > 0.2:
        raise InputError(
            f"flange_height_m {(h0, h1)}: camera 0 must be above the 200 mm bin (min > 0.2 m,"
            " max >= min)"
        )
    if (
        not cfg.pick_z_sources
        or cfg.pick_z_sources[0] != "net"
        or any(z not in Z_SOURCES for z in cfg.pick_z_sources)
    ):
        raise InputError(f"pick_z_sources must start with 'net' and use {Z_SOURCES}")
    bad = [w for w in cfg.compare_worlds if w not in WORLDS]
    if bad:
        raise InputError(f"unknown compare_worlds {bad}; choose from {sorted(WORLDS)}")
    if cfg.layout not in ("pile", "spread"):
        raise InputError(f"layout must be 'pile' or 'spread', got {cfg.layout!r}")
    bad = [x for x in cfg.lights if x not in LIGHTS]
    if bad:
        raise InputError(f"unknown light presets {bad}; choose from {list(LIGHTS)}")
    if not cfg.image_scale > 0:
        raise InputError("image_scale must be > 0")
    W, H = round(640 * cfg.image_scale), round(480 * cfg.image_scale)
    if W % 128 or H % 96:
        raise InputError(
            f"image_scale {cfg.image_scale} gives {W} x {H} images, not a multiple of the"
            " papers' 128 x 96; use 1.0, 0.8, 0.6, 0.4 or 0.2"
        )
    if cfg.locator_method not in LOCATOR_METHODS:
        raise InputError(
            f"locator_method must be one of {LOCATOR_METHODS}, got {cfg.locator_method!r}"
        )
    if cfg.locator_size is not None:
        Wl, Hl = cfg.locator_size
        if not (Wl > 0 and Hl > 0 and abs(Wl / W - Hl / H) < 1e-9):
            raise InputError(
                f"locator_size {cfg.locator_size} must be a positive (W, H) with the renders'"
                f" {W} x {H} aspect ratio"
            )
    if cfg.locator_rig not in ("calibrated", "true"):
        raise InputError(f"locator_rig must be 'calibrated' or 'true', got {cfg.locator_rig!r}")
    if cfg.calib_robot not in (None, "arm6", "scara4"):
        raise InputError(f"calib_robot must be 'arm6', 'scara4' or None, got {cfg.calib_robot!r}")
    if cfg.n_calib_views < 6 or cfg.calib_supersample < 1:
        raise InputError(
            f"n_calib_views must be >= 6 (got {cfg.n_calib_views}) and calib_supersample >= 1"
            f" (got {cfg.calib_supersample})"
        )
    from ...base import LENSMODELS

    if cfg.calib_lensmodel not in LENSMODELS:
        raise InputError(
            f"calib_lensmodel must be one of {sorted(LENSMODELS)}, got {cfg.calib_lensmodel!r}"
        )


def locator_depth_range_m(cfg: HemaSettings) -> tuple[float, float]:
    """The binjax locator's searched camera-0 depths (m) in the pick runs: from the bin's rim
    to its floor as camera 0 sees them at ``pick_height_m`` (looking straight down), 10 mm
    of margin each side (0.24-0.46 m at 0.45 m; near at least 0.05 m)."""
    h = float(cfg.pick_height_m)
    return (max(h - float(bin_000().inner_m[2]) - 0.01, 0.05), h + 0.01)


def paper_method(cfg: HemaSettings) -> int:
    """Index in ``METHODS`` of the paper's segmentation (ATOT with ``cfg.combine``)."""
    return METHODS.index("ATOT-min" if cfg.combine == "min" else "ATOT-max")


def config_json(cfg) -> dict:
    """The config as JSON-ready values (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


@dataclasses.dataclass(frozen=True)
class PaperFigures:
    """The paper's reported numbers, for the side-by-side columns."""

    name: str
    title: str
    success_rate: float
    epochs: int
    train_time_s: float
    picked: int
    z_error_mm: float | None


@dataclasses.dataclass(frozen=True)
class Claims:
    """Claim thresholds: asserted by the tests on the quick config and stated in the report
    (one source of truth). A None field is not claimed.

    Fields:
        depth_success_min / depth_success_max: the net's success rate on the paper's test
            set is >= min / <= max.
        heldout_error_mm_min: the net's mean |z error| on images it was not trained on is
            >= this (mm): it does not generalise to the testing tolerance.
        pick_truth_mean_min: with the true z at the blob centroid (oracle), mean objects
            picked per bin >= this (what the segmentation and x, y alone allow).
        pick_net_mean_max: with the net's z (the paper), mean objects picked per bin <= this.
        pick_perfect_mean_min: with perfect segmentation and z, mean picked per bin >= this
            (the pick loop and the cup model are not what limits the picks).
        pick_binjax_rate_min: with binjax's own locator (the "binjax" row), the fraction of
            pick attempts that succeed is >= this (and above the papers' method's).
        All pick counts are the papers' count: ``n_objects`` attempts per bin, the run going
        on after a failure (``_picks.pick_runs``).
        atot_minus_otsu_min / atot_minus_otsu_max: the paper's ATOT's mean IoU minus Otsu's,
            default light, is >= min / <= max.
        atot_fails_under: ((light, max IoU), ...): the paper's ATOT's mean IoU under these
            light presets is <= the value (the papers: ATOT fails under over-illumination,
            albedo effects and uneven brightness).
        stereo_beats_net: triangulation's mean |z error| on the new test images (those the
            net was not trained on) is below (True) or above (False) the net's.
    """

    depth_success_min: float | None = None
    depth_success_max: float | None = None
    heldout_error_mm_min: float | None = None
    pick_truth_mean_min: float | None = None
    pick_net_mean_max: float | None = None
    pick_perfect_mean_min: float | None = None
    pick_binjax_rate_min: float | None = None
    atot_minus_otsu_min: float | None = None
    atot_minus_otsu_max: float | None = None
    atot_fails_under: tuple[tuple[str, float], ...] = ()
    stereo_beats_net: bool | None = None


def check_claims(claims: Claims, m: dict) -> dict[str, tuple[bool, str]]:
    """Each claimed statement: (holds, sentence with the measured numbers).

    ``m``: measured values ``success``, ``heldout_mm``, ``pick_truth``, ``pick_net``,
    ``pick_perfect``, ``pick_binjax_rate`` / ``pick_net_rate`` (per-attempt success),
    ``iou_atot``, ``iou_otsu``, ``stereo_mm``, ``net_mm`` (see ``_run.summarise``).
    """
    out = {}
    c = claims
    if c.depth_success_min is not None:
        out["depth_success"] = (m["success"] >= c.depth_success_min,
                                f"the net's success rate {100 * m['success']:.1f} % >="
                                f" {100 * c.depth_success_min:.0f} %")  # fmt: skip
    if c.depth_success_max is not None:
        out["depth_success_max"] = (m["success"] <= c.depth_success_max,
                                    f"the net's success rate {100 * m['success']:.1f} % <="
                                    f" {100 * c.depth_success_max:.0f} %")  # fmt: skip
    if c.heldout_error_mm_min is not None:
        ok = math.isfinite(m["heldout_mm"]) and m["heldout_mm"] >= c.heldout_error_mm_min
        out["heldout_error"] = (ok, f"its mean |z error| on images it was not trained on,"
                                f" {m['heldout_mm']:.2f} mm, is >= {c.heldout_error_mm_min:g} mm"
                                " (it does not generalise to the testing tolerance)")  # fmt: skip
    if c.pick_truth_mean_min is not None:
        out["pick_truth"] = (m["pick_truth"] >= c.pick_truth_mean_min,
                             f"with the true z at the centroid, mean objects picked per bin"
                             f" {m['pick_truth']:.2f} >= {c.pick_truth_mean_min:g}")  # fmt: skip
    if c.pick_net_mean_max is not None:
        out["pick_net"] = (m["pick_net"] <= c.pick_net_mean_max,
                           f"with the net's z, mean objects picked per bin {m['pick_net']:.2f}"
                           f" <= {c.pick_net_mean_max:g}")  # fmt: skip
    if c.pick_perfect_mean_min is not None:
        v = m["pick_perfect"]
        out["pick_perfect"] = (v >= c.pick_perfect_mean_min,
                               "with perfect segmentation and z, mean objects picked per bin"
                               f" {v:.2f} >= {c.pick_perfect_mean_min:g}")  # fmt: skip
    if c.pick_binjax_rate_min is not None:
        v = m["pick_binjax_rate"]
        ok = math.isfinite(v) and v >= c.pick_binjax_rate_min and v > m["pick_net_rate"]
        out["pick_binjax"] = (ok,
                              "with binjax's own locator (`locate_top_face`), the fraction of"
                              " pick attempts that succeed"
                              f" {100 * v:.0f} % >="
                              f" {100 * c.pick_binjax_rate_min:.0f} % (the papers' method:"
                              f" {100 * m['pick_net_rate']:.0f} %)")  # fmt: skip
    d = m["iou_atot"] - m["iou_otsu"]
    txt = f"ATOT's mean IoU (default light) {m['iou_atot']:.3f} minus Otsu's {m['iou_otsu']:.3f}"
    if c.atot_minus_otsu_min is not None:
        out["atot_vs_otsu_min"] = (
            d >= c.atot_minus_otsu_min,
            f"{txt} = {d:.3f} >= {c.atot_minus_otsu_min:g}",
        )
    if c.atot_minus_otsu_max is not None:
        out["atot_vs_otsu_max"] = (
            d <= c.atot_minus_otsu_max,
            f"{txt} = {d:.3f} <= {c.atot_minus_otsu_max:g}",
        )
    for light, top in c.atot_fails_under:
        v = m["iou_atot_by_light"].get(light, math.nan)
        out[f"atot_fails_{light}"] = (v <= top, f"ATOT's mean IoU under the {light!r} light,"
                                      f" {v:.3f}, is <= {top:g}")  # fmt: skip
    if c.stereo_beats_net is not None:
        beats = m["stereo_mm"] < m["net_mm"]
        out["stereo_vs_net"] = (beats == c.stereo_beats_net,
                                f"on the new test images triangulation's mean |z error|"
                                f" {m['stereo_mm']:.2f} mm is"
                                f" {'below' if c.stereo_beats_net else 'above'} the net's"
                                f" {m['net_mm']:.2f} mm")  # fmt: skip
    return out
