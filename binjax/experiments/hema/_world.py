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
from ...camera import ray_centroid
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
from ...synth import (
    random_pile,
    render_stereo,
    rig,
    scale_rig,
    top_face,
    topmost_ids,
    view_pose,
)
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

    def render(self, key, scene, T_base_flange, light=None):
        """One stereo frame (``binjax.synth`` Frame) of ``scene`` from ``T_base_flange``
        under ``light`` (a preset name; None: ``cfg.light``)."""
        light = self.cfg.light if light is None else light
        return render_stereo(key, scene, self.rig, T_base_mount=T_base_flange, light=light)

    def pile(self, key):
        """A random pile of the world (``cfg.n_objects`` blocks of ``cfg.block_size_m``,
        ``cfg.layout``, ``cfg.flat_stacking``; ``binjax.synth.random_pile``)."""
        c = self.cfg
        return random_pile(key, n_objects=c.n_objects, block_size_m=c.block_size_m,
                           layout=c.layout, flat=c.flat_stacking)  # fmt: skip

    def analyse(self, frame) -> dict:
        """Segment one frame by every method (numpy results; see ``_analyse``)."""
        c0, c1 = self.rig.cameras
        out = _analyse(frame.images[0], frame.images[1], c0.intrinsics, c1.intrinsics,
                       self.pcfg, c0.lensmodel, c1.lensmodel)  # fmt: skip
        return jax.tree.map(np.asarray, out)

    @functools.cached_property
    def locator(self) -> "Locator":
        """binjax's own locator (``Locator``; built on first use): through the rig binjax
        calibrated (``cfg.locator_rig == "calibrated"``, the calibration then runs) or the
        true rig ("true")."""
        return _make_locator(self)

    @property
    def locator_calibration(self) -> dict:
        """The locator's calibration summary (``CalibratedRig.summary``: rms_px, baseline
        and hand-eye errors against the truth, ...; JSON-ready), {} with the true rig.
        Calibrates on first use (``locator``)."""
        if self.cfg.locator_rig == "true":
            return {}
        return dict(self.locator.calibration.summary)


class Locator(NamedTuple):
    """binjax's own locator on the rig ``cfg.locator_rig`` names (numpy float64, m).

    Fields:
        rectified: the rectified pair (``binjax.stereo.rectify`` of the calibrated or the
            true cameras, at ``locator_size``).
        maps: its ``cv2.remap`` maps into the render's pixels (float32).
        options: the ``LocateOptions``.
        T_flange_cam0: (4, 4) camera 0 in the flange frame: the eye-in-hand calibration's
            (``calibrate_handeye``) or the true rig's ``T_mount_cam0``.
        calibration: the ``binjax.experiments._rigcal.CalibratedRig`` (None: the true rig).
    """

    rectified: stereo.RectifiedPair
    maps: tuple
    options: LocateOptions
    T_flange_cam0: np.ndarray
    calibration: object = None


def _make_locator(world: World) -> Locator:
    """The locator of ``cfg.locator_rig``. "calibrated": the rig binjax calibrates
    (``calibrate_rig_cached``: one per process for the same settings): ``rig("stereo70")``
    at its 640 x 480, eye-in-hand, on ``cfg.calib_robot`` (None: "scara4" for paper 001,
    else "arm6") with that robot's pose accuracy (``robot_pose_sigma``); on "scara4" the
    pair from a bench capture on an arm6 and the hand-eye's vertical from the robot's
    touch-off of the board."""
    from ...synth import scale_camera
    from .._rigcal import calibrate_rig_cached, robot_pose_sigma

    cfg = world.cfg
    W, H = world.size
    u = 1.0 if cfg.locator_size is None else cfg.locator_size[0] / W
    if cfg.locator_rig == "true":
        cal = None
        cams = world.rig.cameras if u == 1.0 else scale_rig(world.rig, u).cameras
        T_flange_cam0 = np.asarray(world.rig.T_mount_cam0, np.float64)
    else:  # calibrated at the cameras' own size: scaled to the locator's (u W px wide)
        robot = cfg.calib_robot or ("scara4" if cfg.paper == "001" else "arm6")
        cal = calibrate_rig_cached(
            int(cfg.calib_seed), rig="stereo70", robot=robot, mode="eye-in-hand",
            target=cfg.calib_target, n_views=int(cfg.n_calib_views),
            supersample=int(cfg.calib_supersample), lensmodel=cfg.calib_lensmodel,
            pose_sigma=robot_pose_sigma(robot), pair_robot="arm6" if robot == "scara4" else None,
        )  # fmt: skip
        s = u * W / cal.cameras[0].imagersize[0]
        cams = cal.cameras if s == 1.0 else [scale_camera(c, s) for c in cal.cameras]
        T_flange_cam0 = np.asarray(cal.T_hand_eye, np.float64)
    rect = stereo.rectify(*cams)
    # maps give pixels of the (scaled) cameras; the render's pixel is (q + 0.5) / u - 0.5
    maps = tuple(tuple(((np.asarray(a, np.float64) + 0.5) / u - 0.5).astype(np.float32)
                       for a in m) for m in stereo.rectification_maps(*cams, rect))  # fmt: skip
    opt = LocateOptions(
        method=cfg.locator_method,
        depth_range_m=locator_depth_range_m(cfg),
        candidates=CandidateOptions(offsets=tuple(cfg.locator_offsets)),
        min_face_m=float(cfg.cup_diameter_m),  # a face the cup cannot sit on is not picked
    )
    return Locator(rect, maps, opt, T_flange_cam0, cal)


def locate_binjax(world: World, frame) -> TopFace:
    """binjax's own locator on one frame: the full-size pair through the locator's
    rectification (``cv2.remap``, bilinear; the calibrated or the true cameras,
    ``cfg.locator_rig``) into ``binjax.pick.locate_top_face``, with ``T_base_cam0 =
    T_base_flange @ T_flange_cam0`` (the flange pose at capture, ``frame.T_base_mount``; the
    calibrated or the true hand-eye)."""
    loc = world.locator
    left, right = (cv2.remap(np.asarray(frame.images[c]), *loc.maps[c], cv2.INTER_LINEAR)
                   for c in (0, 1))  # fmt: skip
    T_base_cam0 = np.asarray(frame.T_base_mount, np.float64) @ loc.T_flange_cam0
    return locate_top_face(left, right, loc.rectified, T_base_cam0, options=loc.options)


@functools.partial(jax.jit, static_argnums=(4, 5, 6))
def _analyse(left, right, intr0, intr1, pcfg, lens0, lens1):
    """Every method of ``METHODS`` on one pair: ``binjax.depth.hema_pipeline`` per method
    (threshold, found flag, features, both blobs' masks and centroids), stacked over the
    methods, plus the processed left image (``preprocess``, for the example figure).

    ``c_left`` / ``c_right`` are the pipeline's centroids (the mean of the blob's pixels,
    distorted); ``r_left`` / ``r_right`` the same blobs' ray centroids through each camera
    (``binjax.camera.ray_centroid`` of the blob's pixels at full size: undistorted, what
    the pick point and the triangulation use)."""
    params = MLPParams(W1=jnp.zeros((1, pcfg.n_features + 1)), W2=jnp.zeros((1, 2)))  # unused z
    outs = [
        hema_pipeline(left, right, params, cfg=dataclasses.replace(pcfg, threshold=t, combine=c))
        for t, c in _METHOD_CONFIG
    ]
    o = jax.tree.map(lambda *x: jnp.stack(x), *outs)
    H, W = left.shape
    h, w = o.mask_left.shape[1:]
    grid = jnp.stack(jnp.meshgrid(jnp.arange(w, dtype=jnp.float64),
                                  jnp.arange(h, dtype=jnp.float64)), -1).reshape(-1, 2)  # fmt: skip
    q_full = to_full_resolution(grid, small_size=(w, h), full_size=(W, H))

    def rays(masks, intr, lens):
        return jax.vmap(lambda m: ray_centroid(q_full, m.reshape(-1), intr, lensmodel=lens))(
            masks.astype(jnp.float64)
        )

    return dict(
        small_left=preprocess(left, cfg=pcfg), T=o.threshold, mask_left=o.mask_left,
        mask_right=o.mask_right, c_left=o.centroid_px, c_right=o.centroid_right_px,
        r_left=jnp.where(o.found[:, None], rays(o.mask_left, intr0, lens0), 0.0),
        r_right=jnp.where(o.found[:, None], rays(o.mask_right, intr1, lens1), 0.0),
        found=o.found, features=o.features,
    )  # fmt: skip


def truth_features(world: World, frame, scene, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's features from the true masks of object ``k`` (both images), and its top
    face's ray centroids in both cameras (full-size pixels): what a perfect segmentation
    would give.

    The features use the object's whole visible region (a perfect blob); the centroids only
    its top face's pixels (``frame.face``; the side faces would pull the centroid, and so the
    pick and the triangulated depth, off the face: +5.5 mm), averaged as rays
    (``binjax.camera.ray_centroid``). The pipeline's stages after the blob (``unify``,
    ``canny``, ``svd_features``) on given masks: ``hema_pipeline`` only takes masks from its
    own threshold. NaN centroids where a camera does not see the top face."""
    pcfg = world.pcfg
    ml, mr = (small_mask(np.asarray(frame.mask[c]) == k + 1, pcfg.resize) for c in (0, 1))
    pl, pr = (preprocess(jnp.asarray(frame.images[c]), cfg=pcfg) for c in (0, 1))
    u = unify(jnp.asarray(ml), jnp.asarray(mr), pl, pr, mode=pcfg.unify)
    e = canny(u, low=pcfg.canny[0], high=pcfg.canny[1])
    f = np.asarray(svd_features(e, n_features=pcfg.n_features, drop_below=pcfg.drop_below))
    face = int(np.asarray(top_face(scene))[k])
    c = [top_face_centroid(world, frame, k, face, cam) for cam in (0, 1)]
    return f, c[0], c[1]


def top_face_centroid(world: World, frame, k: int, face: int, cam: int) -> np.ndarray:
    """Ray centroid (full-size pixel of camera ``cam``, (2,) float64) of object ``k``'s
    visible pixels of face ``face``; NaN when none is visible."""
    top = (np.asarray(frame.mask[cam]) == k + 1) & (np.asarray(frame.face[cam]) == face)
    ys, xs = np.nonzero(top)
    if not len(xs):
        return np.full(2, np.nan)
    c = world.rig.cameras[cam]
    q = np.column_stack([xs, ys]).astype(np.float64)
    return np.asarray(_ray_centroid(q, np.ones(len(q)), c.intrinsics, lensmodel=c.lensmodel))


_ray_centroid = jax.jit(ray_centroid, static_argnames="lensmodel")


def small_mask(mask, size) -> np.ndarray:
    """Full-size bool mask -> (96, 128) bool: blocks more than half covered."""
    return np.asarray(resize_area(jnp.asarray(mask, jnp.float64), size=size)) > 0.5


def frame_truth(world: World, scene, frame, k: int | None = None) -> dict:
    """Ground truth of a frame: the topmost object, its small left mask and its top face's
    camera-0 z (m).

    Blocks tied for topmost (``binjax.synth.topmost_ids``: highest points within 1 mm, e.g.
    identical blocks lying flat side by side) are all "the topmost object": ``k`` names
    the one meant (the one a blob lies on), else the tied block whose top face camera 0 sees
    most. Returns {"k", "ties" (slot ids), "z", "small", "mask"}."""
    ties = np.flatnonzero(topmost_ids(scene))
    if not len(ties):
        return {"k": -1, "ties": [], "z": math.nan, "small": None, "mask": None}
    faces = np.asarray(top_face(scene))
    m0, f0 = np.asarray(frame.mask[0]), np.asarray(frame.face[0])
    if k is None:
        seen = [int(np.sum((m0 == t + 1) & (f0 == faces[t]))) for t in ties]
        k = int(ties[int(np.argmax(seen))])
    mask = m0 == k + 1
    face = f0 == int(faces[k])
    d = np.asarray(frame.depth[0], np.float64)
    top = mask & face & np.isfinite(d)
    if top.sum():
        z = float(d[top].mean())
    else:  # top face not seen by camera 0: its centre's depth (np.linalg.inv, not
        # binjax.base.invert_T + transform_points: those differ in the last bits, <= 2e-15 m)
        T = np.asarray(scene.T_base_obj[k])
        T_cam_base = np.linalg.inv(np.asarray(frame.T_base_cam[0]))
        z = float((T_cam_base @ T)[2, 3])
    return {"k": k, "ties": ties.tolist(), "z": z, "small": small_mask(mask, world.small),
            "mask": mask}  # fmt: skip


def blobs_on_top(frame, scene, c_left, c_right) -> bool:
    """Whether BOTH blobs' centroids (full-size pixels of cameras 0 and 1) lie on one and the
    same object tied for topmost (``binjax.synth.topmost_ids``): the left blob on the
    topmost block and the right blob on another block would triangulate a point between
    them (40-125 mm off)."""
    k0, k1 = object_at(frame, c_left, cam=0), object_at(frame, c_right, cam=1)
    ties = topmost_ids(scene)
    return k0 >= 0 and k0 == k1 and bool(ties[k0])


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two bool masks (0 when both are empty)."""
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 0.0


def object_at(frame, q, *, cam: int = 0) -> int:
    """Object slot under full-size pixel ``q = (x, y)`` of camera ``cam`` (0 left, 1 right;
    -1 for bin / table / outside)."""
    m = np.asarray(frame.mask[cam])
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
