"""The Hema experiments' world: the rig, rendering, the per-pair analysis, truth and geometry."""

import dataclasses
import functools
import math
from typing import NamedTuple

import cv2
import jax
import jax.numpy as jnp
import numpy as np

from ... import stereo
from ...depth import (
    MLPParams,
    canny,
    hema_config,
    hema_pipeline,
    preprocess,
    svd_features,
    unify,
)
from ...pick import (
    CandidateOptions,
    LocateOptions,
    TopFace,
    judge_pick,
    locate_top_face,
    point_from_pixel_depth,
)
from ...segment import resize_area, to_full_resolution
from ...synth import render_stereo, rig, scale_rig, top_face, topmost, view_pose
from ._settings import HemaSettings, locator_depth_range_m

# (threshold, combine) of each of METHODS: the library pipeline's config per method
_METHOD_CONFIG = (("atot", "min"), ("atot", "max"), ("otsu", "min"))


class World:
    """The rig (scaled), the preprocessing config and the jitted per-pair analysis."""

    def __init__(self, cfg: HemaSettings):
        self.cfg = cfg
        base = rig("stereo70")
        self.rig = base if cfg.image_scale == 1.0 else scale_rig(base, cfg.image_scale)
        self.pcfg = hema_config({"preset": cfg.preset, "combine": cfg.combine})
        self.size = self.rig.cameras[0].imagersize  # (W, H)
        self.small = self.pcfg.resize

    def mount(self, height_m: float) -> np.ndarray:
        """Flange pose putting camera 0 ``height_m`` above the bin floor, looking down."""
        return view_pose(self.rig, height_m=float(height_m))

    def render(self, key, scene, T_base_flange, light="default"):
        """One stereo frame (``binjax.synth`` Frame) of ``scene`` from ``T_base_flange``."""
        return render_stereo(key, scene, self.rig, T_base_mount=T_base_flange, light=light)

    def analyse(self, frame) -> dict:
        """Segment one frame by every method (numpy results; see ``_analyse``)."""
        out = _analyse(frame.images[0], frame.images[1], self.pcfg)
        return jax.tree.map(np.asarray, out)

    @functools.cached_property
    def locator(self) -> "Locator":
        """binjax's own locator on this rig (``Locator``; built on first use)."""
        return _make_locator(self)


class Locator(NamedTuple):
    """binjax's own locator on the true rig: the rectified pair (``binjax.stereo.rectify``
    at ``locator_size``), its ``cv2.remap`` maps into the render's pixels and the
    ``LocateOptions``."""

    rectified: stereo.RectifiedPair
    maps: tuple
    options: LocateOptions


def _make_locator(world: World) -> Locator:
    cfg = world.cfg
    W, H = world.size
    u = 1.0 if cfg.locator_size is None else cfg.locator_size[0] / W
    cams = world.rig.cameras if u == 1.0 else scale_rig(world.rig, u).cameras
    rect = stereo.rectify(*cams)
    # maps give pixels of the (scaled) cameras; the render's pixel is (q + 0.5) / u - 0.5
    maps = tuple(tuple(((np.asarray(a, np.float64) + 0.5) / u - 0.5).astype(np.float32)
                       for a in m) for m in stereo.rectification_maps(*cams, rect))  # fmt: skip
    opt = LocateOptions(
        method=cfg.locator_method,
        depth_range_m=locator_depth_range_m(cfg),
        candidates=CandidateOptions(offsets=tuple(cfg.locator_offsets)),
    )
    return Locator(rect, maps, opt)


def locate_binjax(world: World, frame) -> TopFace:
    """binjax's own locator on one frame: the full-size pair through the true rig's
    rectification (``cv2.remap``, bilinear) into ``binjax.pick.locate_top_face``, with
    ``T_base_cam0 = T_base_flange @ T_flange_cam0`` of the true rig at capture."""
    loc = world.locator
    left, right = (cv2.remap(np.asarray(frame.images[c]), *loc.maps[c], cv2.INTER_LINEAR)
                   for c in (0, 1))  # fmt: skip
    T_base_cam0 = np.asarray(frame.T_base_mount, np.float64) @ np.asarray(
        world.rig.T_mount_cam0, np.float64
    )
    return locate_top_face(left, right, loc.rectified, T_base_cam0, options=loc.options)


@functools.partial(jax.jit, static_argnums=2)
def _analyse(left, right, pcfg):
    """Every method of ``METHODS`` on one pair: ``binjax.depth.hema_pipeline`` per method
    (threshold, found flag, features, both blobs' masks and centroids), stacked over the
    methods, plus the processed left image (``preprocess``, for the example figure)."""
    params = MLPParams(W1=jnp.zeros((1, pcfg.n_features + 1)), W2=jnp.zeros((1, 2)))  # unused z
    outs = [
        hema_pipeline(left, right, params, cfg=dataclasses.replace(pcfg, threshold=t, combine=c))
        for t, c in _METHOD_CONFIG
    ]
    o = jax.tree.map(lambda *x: jnp.stack(x), *outs)
    return dict(
        small_left=preprocess(left, cfg=pcfg), T=o.threshold, mask_left=o.mask_left,
        mask_right=o.mask_right, c_left=o.centroid_px, c_right=o.centroid_right_px,
        found=o.found, features=o.features,
    )  # fmt: skip


def truth_features(world: World, frame, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's features from the true masks of object ``k`` (both images), and the two
    masks' centroids (full-size pixels): what a perfect segmentation would give.

    The pipeline's stages after the blob (``unify``, ``canny``, ``svd_features``) on given
    masks: ``hema_pipeline`` only takes masks from its own threshold."""
    pcfg = world.pcfg
    ml, mr = (small_mask(np.asarray(frame.mask[c]) == k + 1, pcfg.resize) for c in (0, 1))
    pl = preprocess(frame.images[0], cfg=pcfg)
    pr = preprocess(frame.images[1], cfg=pcfg)
    u = unify(jnp.asarray(ml), jnp.asarray(mr), pl, pr, mode=pcfg.unify)
    e = canny(u, low=pcfg.canny[0], high=pcfg.canny[1])
    f = np.asarray(svd_features(e, n_features=pcfg.n_features, drop_below=pcfg.drop_below))
    W, H = world.size

    def centroid(m):
        ys, xs = np.nonzero(m)
        if not len(xs):
            return np.full(2, np.nan)
        c = np.array([xs.mean(), ys.mean()])
        return np.asarray(to_full_resolution(c, small_size=pcfg.resize, full_size=(W, H)))

    return f, centroid(ml), centroid(mr)


def small_mask(mask, size) -> np.ndarray:
    """Full-size bool mask -> (96, 128) bool: blocks more than half covered."""
    return np.asarray(resize_area(jnp.asarray(mask, jnp.float64), size=size)) > 0.5


def frame_truth(world: World, scene, frame) -> dict:
    """Ground truth of a frame: topmost id, its small left mask and its top face's z (m)."""
    k = int(topmost(scene))
    if k < 0:
        return {"k": -1, "z": math.nan, "small": None, "mask": None}
    mask = np.asarray(frame.mask[0]) == k + 1
    face = np.asarray(frame.face[0]) == int(top_face(scene)[k])
    d = np.asarray(frame.depth[0], np.float64)
    top = mask & face & np.isfinite(d)
    if top.sum():
        z = float(d[top].mean())
    else:  # top face not seen by camera 0: its centre's depth (np.linalg.inv, not
        # binjax.base.invert_T + transform_points: those differ in the last bits, <= 2e-15 m)
        T = np.asarray(scene.T_base_obj[k])
        T_cam_base = np.linalg.inv(np.asarray(frame.T_base_cam[0]))
        z = float((T_cam_base @ T)[2, 3])
    return {"k": k, "z": z, "small": small_mask(mask, world.small), "mask": mask}


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two bool masks (0 when both are empty)."""
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 0.0


def object_at(frame, q) -> int:
    """Object slot under full-size left pixel ``q = (x, y)`` (-1 for bin / table / outside)."""
    m = np.asarray(frame.mask[0])
    x, y = int(round(float(q[0]))), int(round(float(q[1])))
    if not (0 <= y < m.shape[0] and 0 <= x < m.shape[1]):
        return -1
    return int(m[y, x]) - 1


# ------------------------------------------------------------------ geometry
_pick_point = jax.jit(point_from_pixel_depth)


def pick_point(world: World, q, z: float, T_base_cam) -> np.ndarray:
    """Base-frame point (3,) m at camera-0 depth ``z`` (m) along full-size left pixel ``q``
    (``binjax.pick.point_from_pixel_depth``, compiled once)."""
    q = jnp.asarray(q, jnp.float64)
    z = jnp.asarray(z, jnp.float64)
    return np.asarray(_pick_point(q, z, world.rig.cameras[0], jnp.asarray(T_base_cam)))


@jax.jit
def _midpoint(c0, c1, q0, q1):
    return stereo.triangulate_midpoint(c0, c1, q0, q1)


def triangulate_z(world: World, q_left, q_right) -> float:
    """Camera-0 z (m) of the midpoint of the two rays through ``q_left`` (camera 0) and
    ``q_right`` (camera 1), full-size pixels, through the true rig
    (``binjax.stereo.triangulate_midpoint``); NaN where that flags the pair (rays parallel
    within 1e-5 rad, or the point not in front of both cameras)."""
    c0, c1 = world.rig.cameras
    r = _midpoint(c0, c1, jnp.asarray(q_left, jnp.float64), jnp.asarray(q_right, jnp.float64))
    return float(r.p_cam0[2]) if bool(r.ok) else math.nan


def judge_scene_pick(scene, p_base, *, cup_diameter_m: float, z_tolerance_m: float):
    """``binjax.pick.judge_pick`` (the one success rule, shared with the robot simulator) on
    a ``binjax.synth`` scene's valid objects, at base-frame point ``p_base`` (3,) m.

    Returns:
        (outcome, k, z_error_m): outcome "picked", "off_face" or "z_error"; k the object
        slot under the cup's centre (-1 none); z_error_m the pick height minus the top face's
        height under the centre (NaN when no object is there).
    """
    slots = np.flatnonzero(np.asarray(scene.valid))
    T = np.asarray(scene.T_base_obj, np.float64)[slots]
    size = np.asarray(scene.size_m, np.float64)[slots]
    p = np.asarray(p_base, np.float64)
    outcome, i, dz = judge_pick(T, size, p, cup_diameter_m=cup_diameter_m,
                                z_tolerance_m=z_tolerance_m)  # fmt: skip
    return outcome, (int(slots[i]) if i >= 0 else -1), dz
