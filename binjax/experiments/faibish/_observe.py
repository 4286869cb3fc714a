"""The belt rendered and seen: segmentation, pairing, position, orientation, features."""

import time

import cv2
import jax
import numpy as np
from tqdm import tqdm

from ...base import T_from_rt
from ...camera import CameraModel
from ...errors import InputError
from ...recycle import (
    SegmentOptions,
    centroid_stereo,
    footprint_px,
    fundamental_matrix,
    hough_orientation,
    moment_orientation,
    object_crop,
    object_masks,
    pair_objects,
    plane_centroid_stereo,
    projection_matrix,
    reference_frames,
    yaw_on_plane,
)
from ...synth import (
    belt_003,
    make_scene,
    render_stereo,
    render_supersampled,
    rig,
    sort_frames,
)
from ...texture import FEATURE_NAMES, object_features
from ._config import Config

#: rendered frames kept for timing the runtime on them
KEEP_FRAMES = 8


def _empty_scene():
    return make_scene(np.eye(4)[None], [[0.01, 0.01, 0.01]], bin=belt_003(), valid=[False])


def _render(key, scene, r, cfg):
    if cfg.supersample > 1:
        f = render_supersampled(
            key, scene, r, light="conveyor", supersample=cfg.supersample, depth=False
        )
    else:
        f = render_stereo(key, scene, r, light="conveyor", depth=False)
    return np.asarray(f.images), np.asarray(f.mask)


def _angle_diff(a, b) -> float:
    """|a - b| modulo pi (rad), in [0, pi / 2]."""
    d = (a - b) % np.pi
    return float(min(d, np.pi - d))


def observe(cfg: Config, key, objects, chains, *, desc: str, progress: bool = True) -> dict:
    """Render the objects' frames, segment, pair, locate, orient and describe every object.

    Returns per object (NaN / -1 where it was not found): features (n, 11), mean CIE Lab
    colour of the left image's object pixels (n, 3; OpenCV's 8-bit Lab), positions per
    method (n, 3) base m, yaw error (rad), the estimated footprint (mm), the truth, and the
    timing of the per-frame stages (s), the two empty-belt ``references`` (RGB) and the
    first ``KEEP_FRAMES`` rendered ``frames`` (RGB pairs)."""
    r = rig("faibish")
    k_ref, k_lay, k_img = jax.random.split(key, 3)
    refs = [_render(k, _empty_scene(), r, cfg)[0] for k in jax.random.split(k_ref, cfg.n_reference)]
    ref = [reference_frames([x[c] for x in refs]) for c in range(2)]
    frames = sort_frames(k_lay, objects, per_frame=cfg.per_frame)
    belt_T = np.asarray(belt_003().T)
    n = len(objects)
    feats = np.full((n, len(FEATURE_NAMES)), np.nan)
    colour = np.full((n, 3), np.nan)
    methods = ("paper", "binjax", "measured", "truth", "scara")
    P = {m: [projection_matrix(c) for c in cams] for m, cams in chains.items()}
    cams = chains["binjax"]
    F = fundamental_matrix(cams)
    seg = SegmentOptions(close_px=cfg.close_px, fill_holes=cfg.fill_holes)
    pos = {m: np.full((n, 3), np.nan) for m in methods}
    yaw_err = {m: np.full(n, np.nan) for m in ("binjax", "measured")}
    footprint = np.full((n, 2), np.nan)
    true_p, true_yaw = np.zeros((n, 3)), np.zeros(n)
    found = np.zeros(n, bool)
    split_or_merged = n_moment = 0
    times = {"segment": [], "pair": [], "position": [], "orient": [], "features": []}
    n_sub, kept = [], []
    keys = jax.random.split(k_img, len(frames))
    it = tqdm(frames, desc=desc, disable=not progress)
    for fi, fr in enumerate(it):
        images, masks = _render(keys[fi], fr.scene, r, cfg)
        T_base = belt_T @ fr.T_belt_obj
        for j, i in enumerate(fr.index):
            true_p[i] = T_base[j, :3, 3] + T_base[j, :3, 2] * objects.size_m[i, 2] / 2
            true_yaw[i] = np.arctan2(T_base[j, 1, 0], T_base[j, 0, 0])
        t0 = time.perf_counter()
        om = [object_masks(images[c], ref[c], options=seg) for c in range(2)]
        t1 = time.perf_counter()
        pairs = pair_objects(om[0], om[1], cams, F)
        t2 = time.perf_counter()
        n_sub.append(int(np.sum(om[0].occupied)))
        if len(kept) < KEEP_FRAMES:  # for timing the runtime on the same frames
            kept.append(images)
        if fi == 0:
            first = {"image": images[0], "objects": om[0], "reference": ref[0]}
        tp = to = tf = 0.0
        for a, b in pairs:
            ml, (x0, y0) = object_crop(om[0], a)
            # truth: the slot covering most of the blob (scoring only)
            truth_ids = masks[0][y0 : y0 + ml.shape[0], x0 : x0 + ml.shape[1]][ml]
            ids, cnt = np.unique(truth_ids, return_counts=True)
            k = int(ids[np.argmax(cnt)]) - 1
            if k < 0 or k >= len(fr.index):
                continue
            i = int(fr.index[k])
            if found[i]:
                split_or_merged += 1
                continue
            found[i] = True
            cl, cr = np.asarray(om[0].centroids[a - 1]), np.asarray(om[1].centroids[b - 1])
            s0 = time.perf_counter()
            pos["paper"][i] = np.asarray(_stereo(*P["binjax"], cl, cr))
            pos["measured"][i] = np.asarray(_stereo(*P["measured"], cl, cr))
            d = describe_object(cams, om, a, b, images[0], levels=cfg.levels, bgr=False)
            pos["binjax"][i] = d["p_base"]
            n_moment += d["moment"]
            yaw_meas = yaw_on_plane(chains["measured"][0], cl, d["theta"], d["p_base"][2])
            yaw_err["binjax"][i] = _angle_diff(d["yaw"], true_yaw[i])
            yaw_err["measured"][i] = _angle_diff(yaw_meas, true_yaw[i])
            footprint[i], feats[i], colour[i] = d["footprint_mm"], d["features"], d["colour"]
            t = d["times"]
            tp = tp + t["position"] + time.perf_counter() - s0 - sum(t.values())
            to, tf = to + t["orient"], tf + t["features"]
            # the true chain (a diagnosis row) and the SCARA's eye-to-hand chain, not timed
            (ml, ol), (mr, orr) = object_crop(om[0], a), object_crop(om[1], b)
            for m in ("truth", "scara"):
                pos[m][i] = plane_centroid_stereo(chains[m], (ml, mr), offsets=(ol, orr))
        for name, v in (
            ("segment", t1 - t0),
            ("pair", t2 - t1),
            ("position", tp),
            ("orient", to),
            ("features", tf),
        ):
            times[name].append(v)
    return {
        "features": feats,
        "colour": colour,
        "positions": pos,
        "yaw_error": yaw_err,
        "footprint_mm": footprint,
        "true_p": true_p,
        "true_yaw": true_yaw,
        "found": found,
        "duplicates": split_or_merged,
        "moment_orientation": n_moment,
        "times": {k: np.asarray(v) for k, v in times.items()},
        "occupied_subframes": np.asarray(n_sub),
        "n_frames": len(frames),
        "first": first,
        "frames": kept,
        "references": ref,
    }


_stereo = jax.jit(centroid_stereo)


def describe_object(cams, om, a: int, b: int, image, *, levels: int, bgr: bool) -> dict:
    """binjax's view of one paired object: the plane-centroid position, the orientation, the
    footprint and the features (the steps the runtime's ``sorting`` kind repeats in numpy),
    on the object's box only (every step is unchanged by the crop).

    Args:
        cams: (left, right) CameraModel with ``rt_cam_ref`` in the base frame.
        om: the two images' ObjectMasks; a, b: the left and right labels of the object.
        image: (H, W, 3) uint8 left colour image (``bgr``: BGR, else RGB as rendered).
        levels: GLCM levels.

    Returns:
        dict ``p_base`` (3,) m, ``theta`` (image rad), ``yaw`` (base rad, modulo pi),
        ``moment`` (the moments' axis was used), ``footprint_mm`` (2,), ``features`` (11,):
        of the gray (mean of the channels), ``colour`` (3,): the mean CIE Lab (OpenCV's
        8-bit), and the stage ``times`` (s).
    """
    (ml, ol), (mr, orr) = object_crop(om[0], a), object_crop(om[1], b)
    cl = np.asarray(om[0].centroids[a - 1])
    s0 = time.perf_counter()
    p = plane_centroid_stereo(cams, (ml, mr), offsets=(ol, orr))
    s1 = time.perf_counter()
    moment = False
    try:
        theta = float(hough_orientation(ml))
    except InputError:  # no straight edge (a ragged or tiny blob): the moments' axis
        theta, moment = float(moment_orientation(ml)), True
    yaw = yaw_on_plane(cams[0], cl, theta, p[2])
    foot = footprint_px(ml) * 1e3 * _px_size_m(cams[0], p)
    s2 = time.perf_counter()
    x0, y0 = ol
    crop = image[y0 : y0 + ml.shape[0], x0 : x0 + ml.shape[1]]
    gray = np.mean(crop, axis=2).round().astype(np.uint8)
    feats = np.asarray(object_features(gray, ml, levels=levels))
    code = cv2.COLOR_BGR2Lab if bgr else cv2.COLOR_RGB2Lab
    colour = cv2.cvtColor(np.ascontiguousarray(crop), code)[ml].astype(np.float64).mean(axis=0)
    s3 = time.perf_counter()
    return {
        "p_base": p, "theta": theta, "yaw": yaw, "moment": moment, "footprint_mm": foot,
        "features": feats, "colour": colour,
        "times": {"position": s1 - s0, "orient": s2 - s1, "features": s3 - s2},
    }  # fmt: skip


def _px_size_m(cam: CameraModel, p_base) -> float:
    """Size (m) of one pixel at the point ``p_base`` for the camera (pinhole, mean f)."""
    T = T_from_rt(cam.rt_cam_ref)
    z = (T[:3, :3] @ p_base + T[:3, 3])[2]
    return float(z / np.mean(np.asarray(cam.intrinsics[:2])))
