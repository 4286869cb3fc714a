"""The faibish run directory: what ``binjax export --from`` turns into a ``sorting`` bundle,
and belt frames with their truth for ``binjax serve`` + ``binjax robot-sim --belt``.

``run_files`` returns the files (name -> writer) of ``OUT/faibish/``: the calibrated rig
(``camera-K.cameramodel``, camera 0 the reference), ``export.json`` (pipeline kind
``sorting``: the segmentation options, binjax's Fisher + colour decision, the belt velocity
and the lead from capture to pick; the eye-to-hand ``T_base_cam0`` from the cube; the pick
zone on the belt as the envelope), ``weights.npz`` (the empty-belt references and the
discriminant), a golden colour pair with the JAX pipeline's first pick on it (``sort_frame``,
the reference the runtime's numpy twin is held to), and ``frames/``: held-out belt frames
(``NNNN-left.png`` / ``NNNN-right.png``, BGR) with ``truth.json`` (every object's pose, size,
class and whether it is paper).

``sort_frame`` is the JAX path of one frame, object for object as the runtime's
``binjax.runtime._sorting.sorting_locate``: the same segmentation (``binjax.vision``), the
pairing, ``describe_object`` (plane-centroid stereo, orientation, footprint, features),
``decide`` and ``choose_cells``.
"""

import functools
import math

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from ...base import tool_pose
from ...classify import ALPHA, CELL_MM, UNKNOWN, choose_cells, decide
from ...recycle import (
    SegmentOptions,
    fundamental_matrix,
    object_masks,
    pair_objects,
    touches_border,
)
from ...synth import PAPER_LABELS, SORT_CLASSES, belt_003, sort_frames
from .._hema_export import run_dir_files, write_frames
from ._config import Config
from ._observe import _render, describe_object

#: the pick zone on the belt (m, belt frame: x along the motion, from the cameras' centre
#: line): a pick must lie in it, so a tracked object is not chased past the arm's reach; its
#: floor 5 mm under the belt's surface (a bellows cup's give: a sheet located 1 mm low is
#: still picked, a pick 10 mm into the belt is refused)
PICK_ZONE_M = ((-0.35, -0.30, -0.005), (0.45, 0.30, 0.08))
APPROACH_HEIGHT_M = 0.10
MAX_AGE_S = 30.0  # the belt's own limit (valid_until) is the one that binds


def segment_options(cfg: Config) -> SegmentOptions:
    """The segmentation every row of the experiment and the runtime use."""
    return SegmentOptions(close_px=cfg.close_px, fill_holes=cfg.fill_holes)


def belt_velocity(cfg: Config) -> np.ndarray:
    """(3,) the belt's velocity (m/s, base frame): ``belt_speed_m_s`` along its x axis."""
    return cfg.belt_speed_m_s * np.asarray(belt_003().T, np.float64)[:3, 0]


def sort_frame(images_bgr, refs_bgr, cams, lda, cfg: Config) -> list[dict]:
    """Every left blob of one frame, classified, most downstream first (JAX path).

    Args:
        images_bgr, refs_bgr: (left, right) (H, W, 3) uint8 BGR frames and references.
        cams: (left, right) CameraModel with ``rt_cam_ref`` in the base frame.
        lda: the LDA over the 11 features + mean Lab colour (binjax's row).
        cfg: the experiment's config.

    Returns:
        list of dicts ``pick``, ``label``, ``cost``, ``p_base_m``, ``yaw_rad``,
        ``footprint_mm``, ``cells``, ``T_base_tool`` (None for an unpaired blob).
    """
    seg = segment_options(cfg)
    om = [object_masks(images_bgr[c], refs_bgr[c], options=seg) for c in range(2)]
    pairs = dict(pair_objects(om[0], om[1], cams, fundamental_matrix(cams)))
    v = belt_velocity(cfg)
    out = []
    for a in range(1, om[0].n + 1):
        b = pairs.get(a)
        if (
            b is None or touches_border(om[0], a) or touches_border(om[1], b)
        ):  # unpaired, or an outline cut
            out.append({"pick": False, "label": UNKNOWN, "p_base_m": None, "T_base_tool": None})
            continue
        d = describe_object(cams, om, a, b, images_bgr[0], levels=cfg.levels, bgr=True)
        X = np.concatenate([d["features"], d["colour"]])[None]
        dec = decide(lda, X, threshold=cfg.cost_threshold)
        label, cost = int(dec.label[0]), float(dec.cost[0])
        cells = choose_cells(jnp.asarray(d["footprint_mm"]))
        ok = label in PAPER_LABELS and int(dec.behaviour[0]) != ALPHA and int(cells.n_cells) > 0
        yaw = (d["yaw"] + math.pi / 2) % math.pi - math.pi / 2
        out.append({
            "pick": bool(ok), "label": label, "cost": cost,
            "p_base_m": np.asarray(d["p_base"]).tolist(), "yaw_rad": float(d["yaw"]),
            "footprint_mm": np.asarray(d["footprint_mm"]).tolist(),
            "cells": np.asarray(cells.on).tolist(),
            "T_base_tool": tool_pose(d["p_base"], yaw).tolist(),
        })  # fmt: skip
    vn = v / np.linalg.norm(v)
    out.sort(key=lambda o: -(np.asarray(o["p_base_m"]) @ vn) if o["p_base_m"] else math.inf)
    return out


def pick_zone() -> dict:
    """The envelope: ``PICK_ZONE_M`` on the belt, as a base-frame box."""
    T = np.asarray(belt_003().T, np.float64)
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    lo, hi = (np.asarray(c, float) for c in PICK_ZONE_M)
    pts = (lo + corners * (hi - lo)) @ T[:3, :3].T + T[:3, 3]
    return {
        "frame": "base",
        "box_min_m": pts.min(0).tolist(),
        "box_max_m": pts.max(0).tolist(),
        "approach_height_m": APPROACH_HEIGHT_M,
        "max_age_s": MAX_AGE_S,
    }


def pipeline_config(cfg: Config, lead_s: float) -> dict:
    """The runtime's ``sorting`` config (``binjax.runtime._sorting``' keys)."""
    seg = segment_options(cfg)
    return {
        "segment": {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(seg).items()},
        "levels": cfg.levels,
        "colour_features": True,
        "cost_threshold": cfg.cost_threshold,
        "paper_labels": [int(v) for v in PAPER_LABELS],
        "classes": list(SORT_CLASSES),
        "cell_mm": list(CELL_MM),
        "belt": {"velocity_m_s": belt_velocity(cfg).tolist(), "lead_s": float(lead_s)},
    }


def lda_weights(lda) -> dict:
    """The discriminant's arrays the runtime reads (``binjax.runtime._sorting``)."""
    m = lda.n_components
    return {
        "lda_classes": np.asarray(lda.classes, np.int64),
        "lda_coef": np.asarray(lda.coef, np.float64),
        "lda_intercept": np.asarray(lda.intercept, np.float64),
        "lda_scalings": np.asarray(lda.scalings, np.float64)[:, :m],
        "lda_means": np.asarray(lda.means, np.float64),
    }


def run_files(key, cfg: Config, cal: dict, lda, objects, refs_rgb, *, n_frames: int = 4) -> dict:
    """The run directory's files (name -> writer(path)) for binjax's Fisher + colour model.

    Args:
        key: PRNG key of the frames' layout and renders (frame 0 is the golden pair).
        cfg: the experiment's config. cal: ``calibrate_cube``'s result.
        lda: binjax's discriminant (11 features + Lab colour).
        objects: the ``SortObjects`` the frames are drawn from (held-out objects).
        refs_rgb: (left, right) the empty-belt references (RGB, as rendered).
        n_frames: belt frames in ``frames/``.
    """
    from ...synth import rig

    r = rig("faibish")
    refs = [cv2.cvtColor(x, cv2.COLOR_RGB2BGR) for x in refs_rgb]

    @functools.cache
    def built():  # rendered when the directory is written, not when the run ends
        k_lay, k_img = jax.random.split(key)
        frames = sort_frames(k_lay, objects, per_frame=cfg.per_frame)[:n_frames]
        belt_T = np.asarray(belt_003().T)
        pairs, truth = [], []
        for i, (fr, k) in enumerate(zip(frames, jax.random.split(k_img, len(frames)),
                                        strict=True)):  # fmt: skip
            images, _ = _render(k, fr.scene, r, cfg)
            pairs.append(tuple(cv2.cvtColor(images[c], cv2.COLOR_RGB2BGR) for c in (0, 1)))
            T_base = belt_T @ fr.T_belt_obj
            truth.append({
                "name": f"{i:04d}",
                "objects": [
                    {"id": int(j), "T_base_obj": T_base[s].tolist(),
                     "size_m": np.asarray(objects.size_m[j], float).tolist(),
                     "label": int(objects.label[j]), "material": str(objects.material[j]),
                     "paper": bool(objects.paper[j])}
                    for s, j in enumerate(fr.index)
                ],
            })  # fmt: skip
        golden_objs = sort_frame(pairs[0], refs, cal["chains"]["binjax"], lda, cfg)
        first = next((o for o in golden_objs if o["pick"]), None)
        golden = {
            "found": first is not None,
            "reason": None if first is not None else "no object to pick in the golden pair",
            "T_base_tool": None if first is None else first["T_base_tool"],
        }
        return pairs, truth, golden

    spec = {
        "pipeline": {"kind": "sorting", "config": pipeline_config(cfg, cfg.latency_s)},
        "mount": "base",
        "cameras": ["camera-0.cameramodel", "camera-1.cameramodel"],
        "transforms": {"T_base_cam0": np.asarray(cal["T_base_cam0"], np.float64).tolist()},
        "safety": pick_zone(),
        "weights": "weights.npz",
        "golden": {"left": "golden-left.png", "right": "golden-right.png",
                   "locate": "golden-locate.json"},
    }  # fmt: skip
    weights = {"reference_left": refs[0], "reference_right": refs[1], **lda_weights(lda)}

    def golden_files():
        pairs, _, golden = built()
        return pairs[0][0], pairs[0][1], golden

    files = run_dir_files(cal["cameras"], spec, weights, golden_files)
    files["frames"] = lambda path: write_frames(path, built()[1], built()[0])
    return files


def time_runtime(frames_rgb, occupied, refs_rgb, cal: dict, lda, cfg: Config) -> dict:
    """The runtime's ``sorting`` pipeline (numpy + OpenCV) timed warm on rendered frames, with
    the bundle's inputs this run exports; ``occupied``: each frame's occupied sub-frames in
    the left image (``observe``'s count, the same segmentation).

    Returns:
        dict ``frame_ms_median`` and ``subframe_time_ms`` (the median over frames of the
        frame's time over its occupied sub-frames in the left image), ``frames``.
    """
    import time

    from ...runtime import CameraNP, get_pipeline

    sorting_locate = get_pipeline("sorting")

    cams = [CameraNP(c.lensmodel, np.asarray(c.intrinsics, float), tuple(c.imagersize),
                     np.asarray(c.rt_cam_ref, float)) for c in cal["cameras"]]  # fmt: skip
    refs = [cv2.cvtColor(x, cv2.COLOR_RGB2BGR) for x in refs_rgb]
    w = {"reference_left": refs[0], "reference_right": refs[1], **lda_weights(lda)}
    config = pipeline_config(cfg, cfg.latency_s)
    tr = {"T_base_cam0": np.asarray(cal["T_base_cam0"], float)}
    per_frame, per_sub = [], []
    for im, occ in zip(frames_rgb, occupied, strict=True):
        pair = [cv2.cvtColor(im[c], cv2.COLOR_RGB2BGR) for c in (0, 1)]
        sorting_locate(*pair, config=config, weights=w, cameras=cams, transforms=tr)  # warm
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            sorting_locate(*pair, config=config, weights=w, cameras=cams, transforms=tr)
            ts.append(time.perf_counter() - t0)
        per_frame.append(min(ts))
        per_sub.append(min(ts) / max(occ, 1))
    return {
        "frame_ms_median": float(1e3 * np.median(per_frame)) if per_frame else np.nan,
        "subframe_time_ms": float(1e3 * np.median(per_sub)) if per_sub else np.nan,
        "frames": len(per_frame),
    }
