"""Shared machinery of the Hema et al. reproductions (papers 000 and 001).

Both experiments render bins of wooden blocks with the eye-in-hand 70 mm stereo rig
(``binjax.synth``), segment the topmost object (``binjax.segment``: ATOT, Otsu), train the
unified-stereo-imaging depth net (``binjax.depth``), compare its z with triangulation of the
same segmented blobs, and run segment -> locate -> pick loops on random bins.

Readings (stated once here; the reports repeat them):

- Depth target: the camera-0 z (m) of the topmost object's top face, the mean of the
  render's depth over the top face's visible pixels in the left image (so it belongs to the
  blob's centroid pixel). The flange height above the bin varies uniformly over
  ``flange_height_m`` (camera 0's height above the floor) and the piles vary, so z spans
  about ``z_scale_m``.
- Testing tolerance: a test sample is a success when ``|y - t| <= testing_tolerance`` in the
  net's scaled output (targets ``t`` in [-0.8, 0.8] over ``z_scale_m``), i.e. ``|z error| <=
  testing_tolerance / 1.6 * (z_max - z_min)`` (1.56 mm for 0.01 over 250 mm).
- Segmentation truth: the topmost object's visible pixels in the left image, block-averaged
  to 128 x 96 (a block is object when more than half its pixels are). The method "picks the
  right object" when its blob's centroid (full-size left pixel) lies on the topmost object.
- Depth features come from the paper's segmentation (ATOT with the paper's min / max) of
  each image; an image whose blob is not on the topmost object is re-taken (a new pile),
  as an operator collecting training data would; if too few images segment, the remainder
  use the true masks and the report says how many (``depth_masks="truth"`` forces that).
- Stereo comparison: the left and right blobs' centroids (the true masks' centroids for
  images that fell back to them), undistorted through the *true* rig (``rig("stereo70")``,
  no calibration step) and triangulated by the midpoint of the two rays, camera-0 z.
- Pick: the pick point is the left blob centroid unprojected to the net's z
  (``centroid_to_base``). It succeeds when every point of the 18 mm suction cup's footprint
  (a horizontal disc about the pick point's x, y; centre and 16 rim points) meets, first
  from above, the top face of one and the same object, and the pick point's height is within
  2 mm of that face under its centre (bellows tolerance). The picked object is removed, the
  rest stay as they lay, the bin is re-rendered. A failed pick or no object above the
  threshold (NO_PICK) ends that bin's run. The same bins are run three times: z from the
  net (the paper), from triangulation, and the render's true depth at the centroid pixel
  (an oracle that isolates segmentation and x, y).
- Blocks: identical 60 x 40 x 25 mm wooden blocks by default (``block_size_m``).
"""

import dataclasses
import functools
import math
import time
import types

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from tqdm import tqdm

from ..camera import unproject
from ..depth import (
    canny,
    fit_feature_scale,
    hema_config,
    init_mlp,
    mlp_forward,
    preprocess,
    scale_features,
    svd_features,
    target_to_z,
    train_backprop,
    unify,
    z_to_target,
)
from ..errors import InputError
from ..runtime._robot_sim import judge_pick as runtime_judge_pick
from ..segment import (
    atot_level,
    centroid_to_base,
    largest_blob,
    otsu_level,
    resize_area,
    to_full_resolution,
)
from ..synth._pile import random_pile
from ..synth._render import render_stereo, scale_rig, view_pose
from ..synth._rigs import rig as get_rig
from ..synth._scene import remove_object, top_face, topmost
from ._hema_export import run_files
from ._report import ExperimentResult, metric, table_md

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

METHODS = ("ATOT-min", "ATOT-max", "Otsu")
LIGHTS = ("default", "uneven", "specular", "over")
TARGET_RANGE = 0.8  # depths are trained as bipolar targets in [-0.8, 0.8]
PICK_OUTCOMES = ("picked", "no_pick", "off_face", "z_error", "bad_z")
Z_SOURCES = ("net", "stereo", "truth", "perfect")
Z95 = 1.959963984540054  # the standard normal 97.5 % quantile


@dataclasses.dataclass(frozen=True)
class HemaSettings:
    """Settings shared by both papers (each paper's module sets its own defaults).

    Fields (m, rad, s; counts):
        paper: "000" or "001". preset: the depth pipeline preset ("cobra" / "scara").
        combine: ATOT's combination of the two images' levels, "min" (000) / "max" (001).
        n_objects: blocks per bin (000: 6, 001: 7).
        n_train, n_test: training images and test images; ``test_includes_train``: the
            test set is the training images plus ``n_test - n_train`` new ones (000's
            "53 images, 43 for training, tested on 53"), else ``n_test`` new images (001).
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
        stop_on_failure: a failed pick ends the bin's run (the papers' count).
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
    stop_on_failure: bool = True
    block_size_m: tuple = ((0.060, 0.060), (0.040, 0.040), (0.025, 0.025))
    pick_z_sources: tuple[str, ...] = Z_SOURCES
    image_scale: float = 1.0
    depth_masks: str = "segmented"
    max_retake: int = 4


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


def config_json(cfg) -> dict:
    """The config as JSON-ready values (tuples as lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(cfg).items()}


# ------------------------------------------------------------------ world
class World:
    """The rig (scaled), the preprocessing config and the jitted per-pair analysis."""

    def __init__(self, cfg: HemaSettings):
        self.cfg = cfg
        base = get_rig("stereo70")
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


@functools.partial(jax.jit, static_argnames="lensmodel")
def _pick_point(q, z, intrinsics, T_base_cam, *, lensmodel):
    cam = types.SimpleNamespace(intrinsics=intrinsics, lensmodel=lensmodel)
    return centroid_to_base(q, z, cam, T_base_cam)


def pick_point(world: World, q, z: float, T_base_cam) -> np.ndarray:
    """Base-frame point (3,) m at camera-0 depth ``z`` (m) along full-size left pixel ``q``
    (``binjax.segment.centroid_to_base``, compiled once)."""
    cam0 = world.rig.cameras[0]
    return np.asarray(_pick_point(jnp.asarray(q, jnp.float64), jnp.asarray(z, jnp.float64),
                                  jnp.asarray(cam0.intrinsics), jnp.asarray(T_base_cam),
                                  lensmodel=cam0.lensmodel))  # fmt: skip


def _analyse_impl(left, right, pcfg):
    pl, pr = preprocess(left, cfg=pcfg), preprocess(right, cfg=pcfg)
    al, ar = atot_level(pl), atot_level(pr)
    ol, orr = otsu_level(pl), otsu_level(pr)
    Ts = jnp.stack([jnp.minimum(al, ar), jnp.maximum(al, ar), jnp.minimum(ol, orr)])
    out = []
    for i in range(len(METHODS)):
        T = Ts[i]
        bl, br = largest_blob(pl > T), largest_blob(pr > T)
        ok = bl.found & br.found & ~jnp.all(pl > T) & ~jnp.all(pr > T)
        u = unify(bl.mask, br.mask, pl, pr, mode=pcfg.unify)
        edges = canny(u, low=pcfg.canny[0], high=pcfg.canny[1])
        f = svd_features(edges, n_features=pcfg.n_features, drop_below=pcfg.drop_below)
        out.append((bl.mask, br.mask, bl.centroid, br.centroid, ok, f))
    st = [jnp.stack(x) for x in zip(*out, strict=True)]
    h, w = left.shape
    cl = to_full_resolution(st[2], small_size=pcfg.resize, full_size=(w, h))
    cr = to_full_resolution(st[3], small_size=pcfg.resize, full_size=(w, h))
    return dict(
        small_left=pl, small_right=pr, T=Ts, mask_left=st[0], mask_right=st[1],
        c_left=cl, c_right=cr, found=st[4], features=st[5],
    )  # fmt: skip


_analyse = jax.jit(_analyse_impl, static_argnums=2)


def truth_features(world: World, frame, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The paper's features from the true masks of object ``k`` (both images), and the two
    masks' centroids (full-size pixels): what a perfect segmentation would give."""
    pcfg = world.pcfg
    ml, mr = (_small_mask(np.asarray(frame.mask[c]) == k + 1, pcfg.resize) for c in (0, 1))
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


def _small_mask(mask, size) -> np.ndarray:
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
    else:  # top face not seen by camera 0: its centre's depth
        T = np.asarray(scene.T_base_obj[k])
        T_cam_base = np.linalg.inv(np.asarray(frame.T_base_cam[0]))
        z = float((T_cam_base @ T)[2, 3])
    return {"k": k, "z": z, "small": _small_mask(mask, world.small), "mask": mask}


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
@functools.partial(jax.jit, static_argnames="lensmodel")
def _ray(q, intrinsics, *, lensmodel):
    return unproject(q, intrinsics, lensmodel=lensmodel)[0]


def triangulate_z(world: World, q_left, q_right) -> float:
    """Camera-0 z (m) of the midpoint of the two rays through ``q_left`` (camera 0) and
    ``q_right`` (camera 1), full-size pixels, through the true rig; NaN if the rays are
    parallel or the point is behind the cameras."""
    c0, c1 = world.rig.cameras
    v0 = _ray(jnp.asarray(q_left, jnp.float64), jnp.asarray(c0.intrinsics), lensmodel=c0.lensmodel)
    v1 = _ray(jnp.asarray(q_right, jnp.float64), jnp.asarray(c1.intrinsics), lensmodel=c1.lensmodel)
    from ..lie import T_from_rt

    T10 = np.asarray(T_from_rt(jnp.asarray(c1.rt_cam_ref, jnp.float64)))
    R01, o1 = T10[:3, :3].T, -T10[:3, :3].T @ T10[:3, 3]  # camera 1 in camera-0 coordinates
    a, b = np.asarray(v0), R01 @ np.asarray(v1)
    # min |s a - (o1 + t b)|: [a.a, -a.b; a.b, -b.b] [s, t] = [a.o1, b.o1]
    A = np.array([[a @ a, -(a @ b)], [a @ b, -(b @ b)]])
    if abs(np.linalg.det(A)) < 1e-12:
        return math.nan
    s, t = np.linalg.solve(A, [a @ o1, b @ o1])
    p = 0.5 * (s * a + o1 + t * b)
    return float(p[2]) if s > 0 and t > 0 else math.nan


def judge_pick(scene, p_base: np.ndarray, *, cup_diameter_m: float, z_tolerance_m: float):
    """Judge a pick at base-frame point ``p_base`` (3,) m: ``binjax.runtime.judge_pick`` (the
    one success rule, shared with the robot simulator) on the scene's valid objects.

    Returns:
        (outcome, k, z_error_m): outcome "picked", "off_face" or "z_error"; k the object
        slot under the cup's centre (-1 none); z_error_m the pick height minus the top face's
        height under the centre (NaN when no object is there).
    """
    slots = np.flatnonzero(np.asarray(scene.valid))
    T = np.asarray(scene.T_base_obj, np.float64)[slots]
    size = np.asarray(scene.size_m, np.float64)[slots]
    outcome, i, dz = runtime_judge_pick(T, size, np.asarray(p_base, np.float64),
                                        cup_diameter_m=cup_diameter_m,
                                        z_tolerance_m=z_tolerance_m)  # fmt: skip
    return outcome, (int(slots[i]) if i >= 0 else -1), dz


# ------------------------------------------------------------------ data
def render_dataset(key, world: World, n: int, *, desc: str) -> list[dict]:
    """``n`` usable depth samples: random piles at random flange heights (default light).

    Each sample: features (n_features,), z (m), the paper method's centroid pair, the true
    topmost id, whether the paper's segmentation is on the topmost ("segmented") or the true
    masks were used ("truth"), and the first frame's images for the figures.
    """
    cfg = world.cfg
    m = METHODS.index("ATOT-min" if cfg.combine == "min" else "ATOT-max")
    out, spare = [], []
    keys = jax.random.split(key, max(n * cfg.max_retake, n))
    bar = tqdm(total=n, desc=desc, unit="img", leave=False)
    for i in range(len(keys)):
        if len(out) >= n:
            break
        kp, kh, kr = jax.random.split(keys[i], 3)
        scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m)
        h = float(jax.random.uniform(kh, (), minval=cfg.flange_height_m[0],
                                     maxval=cfg.flange_height_m[1]))  # fmt: skip
        frame = world.render(kr, scene, world.mount(h))
        tr = frame_truth(world, scene, frame)
        a = world.analyse(frame)
        on_top = bool(a["found"][m]) and object_at(frame, a["c_left"][m]) == tr["k"]
        s = dict(z=tr["z"], k=tr["k"], height_m=h, c_left=a["c_left"][m],
                 c_right=a["c_right"][m], found=bool(a["found"][m]), on_top=on_top)  # fmt: skip
        if cfg.depth_masks == "segmented" and on_top:
            out.append(s | {"features": a["features"][m], "source": "segmented"})
            bar.update(1)
        elif cfg.depth_masks == "truth":
            out.append(_with_truth(world, s, frame))
            bar.update(1)
        elif len(spare) < n:  # keep only what the true-mask features need
            top = np.asarray(frame.mask) == tr["k"] + 1
            spare.append(
                (
                    s,
                    types.SimpleNamespace(
                        images=np.asarray(frame.images), mask=top.astype(np.int8) * (tr["k"] + 1)
                    ),
                )
            )
    while len(out) < n and spare:  # too few segmented: the true masks for the rest
        out.append(_with_truth(world, *spare.pop(0)))
        bar.update(1)
    bar.close()
    return out


def _with_truth(world, s, frame) -> dict:
    f, cl, cr = truth_features(world, frame, s["k"])
    ok = bool(np.all(np.isfinite(cl)) and np.all(np.isfinite(cr)))
    return s | {"features": f, "c_left": cl, "c_right": cr, "found": ok, "source": "truth"}


def segmentation_study(key, world: World) -> dict:
    """IoU with the topmost object's visible region and the right-object rate, per light
    preset and method (``cfg.n_seg_scenes`` random piles each, camera 0 at
    ``pick_height_m``); also one example frame per light for the figures."""
    cfg = world.cfg
    res = {}
    T_f = world.mount(cfg.pick_height_m)
    keys = jax.random.split(key, cfg.n_seg_scenes)
    for light in cfg.lights:
        ious = np.zeros((cfg.n_seg_scenes, len(METHODS)))
        right = np.zeros((cfg.n_seg_scenes, len(METHODS)), bool)
        example = None
        for i in tqdm(range(cfg.n_seg_scenes), desc=f"segment ({light})", leave=False):
            kp, kr = jax.random.split(keys[i])
            # the same piles (keys) under every light
            scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m)
            frame = world.render(kr, scene, T_f, light=light)
            tr = frame_truth(world, scene, frame)
            a = world.analyse(frame)
            for j in range(len(METHODS)):
                blob = a["mask_left"][j] if a["found"][j] else np.zeros_like(tr["small"])
                ious[i, j] = iou(blob, tr["small"])
                right[i, j] = bool(a["found"][j]) and object_at(frame, a["c_left"][j]) == tr["k"]
            if example is None:
                example = dict(image=np.asarray(frame.images[0]), small=a["small_left"],
                               masks=a["mask_left"], found=a["found"], T=a["T"],
                               truth=tr["small"])  # fmt: skip
        res[light] = dict(iou=ious, right=right, example=example)
    return res


# ------------------------------------------------------------------ the net
@dataclasses.dataclass
class NetResult:
    """A trained depth net and its test figures (numpy; metres)."""

    label: str
    n_hidden: int
    tolerance: float
    params: object
    feature_scale: np.ndarray
    epochs: int
    converged: bool
    sse: float
    sse_history: np.ndarray
    train_time_s: float
    z_pred: np.ndarray
    z_true: np.ndarray
    scaled_err: np.ndarray
    success: np.ndarray
    z_scale: tuple[float, float]

    @property
    def success_rate(self) -> float:
        """Fraction of test samples within the testing tolerance."""
        return float(self.success.mean())

    def predict(self, features) -> np.ndarray:
        """Net depth (m) for raw features (n, n_features)."""
        x = scale_features(jnp.asarray(features), self.feature_scale)
        y = np.asarray(mlp_forward(self.params, x))[..., 0]
        return np.asarray(target_to_z(y, z_scale=self.z_scale, target_range=TARGET_RANGE))


def train_net(key, cfg: HemaSettings, train: list[dict], test: list[dict], *, n_hidden: int,
              tolerance: float, label: str) -> NetResult:  # fmt: skip
    """Train the papers' 10-H-1 net on ``train`` (batch backprop, lr, momentum of cfg) until
    SSE <= ``tolerance`` or ``cfg.max_epochs``; evaluate on ``test``. The reported time is
    the warm training time (a zero-epoch call compiles first)."""
    xtr = np.stack([s["features"] for s in train])
    fs = fit_feature_scale(xtr)
    x = scale_features(jnp.asarray(xtr), fs)
    zs = cfg.z_scale_m
    t = z_to_target(jnp.asarray([s["z"] for s in train]), z_scale=zs, target_range=TARGET_RANGE)
    p0 = init_mlp(key, n_inputs=xtr.shape[1], n_hidden=n_hidden)
    kw = dict(learning_rate=jnp.asarray(cfg.learning_rate), momentum=jnp.asarray(cfg.momentum),
              max_epochs=cfg.max_epochs)  # fmt: skip
    jax.block_until_ready(train_backprop(p0, x, t[:, None], tolerance=jnp.asarray(1e30), **kw))
    t0 = time.perf_counter()
    tr = jax.block_until_ready(train_backprop(p0, x, t[:, None], tolerance=jnp.asarray(tolerance),
                                              **kw))  # fmt: skip
    dt = time.perf_counter() - t0
    epochs = int(tr.epochs)
    xte = np.stack([s["features"] for s in test])
    zt = np.array([s["z"] for s in test])
    y = np.asarray(mlp_forward(tr.params, scale_features(jnp.asarray(xte), fs)))[:, 0]
    tt = np.asarray(z_to_target(jnp.asarray(zt), z_scale=zs, target_range=TARGET_RANGE))
    zp = np.asarray(target_to_z(jnp.asarray(y), z_scale=zs, target_range=TARGET_RANGE))
    err = np.abs(y - tt)
    res = NetResult(
        label=label, n_hidden=n_hidden, tolerance=tolerance, params=tr.params,
        feature_scale=fs, epochs=epochs, converged=bool(tr.converged), sse=float(tr.sse),
        sse_history=np.asarray(tr.sse_history)[: epochs + 1], train_time_s=dt, z_pred=zp,
        z_true=zt, scaled_err=err, success=np.isfinite(err) & (err <= cfg.testing_tolerance),
        z_scale=zs,
    )  # fmt: skip
    return res


def tolerance_mm(cfg: HemaSettings) -> float:
    """The testing tolerance in mm of z: ``tol / (2 * 0.8) * (z_max - z_min)``."""
    z0, z1 = cfg.z_scale_m
    return 1e3 * cfg.testing_tolerance / (2 * TARGET_RANGE) * (z1 - z0)


# ------------------------------------------------------------------ pick runs
def locate(world: World, frame, *, z_source: str = "net", net: NetResult | None = None,
           scene=None) -> dict:  # fmt: skip
    """Segment -> locate on one frame: the paper's blob centroid and a z, the base-frame pick.

    Args:
        world: the World. frame: a rendered Frame.
        z_source: "net" (the paper: the depth net on the blob's features), "stereo" (the
            two centroids triangulated), "truth" (the render's depth at the centroid pixel:
            an oracle isolating segmentation and x, y) or "perfect" (the true topmost
            object's top-face pixels' centroid and depth: perfect segmentation and z, a check
            of the pick loop itself).
        net: the trained net (for "net"). scene: the Scene (for "perfect").

    Returns:
        {"status": "ok" | "no_pick" (no blob above the threshold) | "bad_z" (a non-finite or
        non-positive z: never a NaN pick), "z_m", "q_left" (full-size px), "p_base" (3,) m}.
    """
    cfg = world.cfg
    m = METHODS.index("ATOT-min" if cfg.combine == "min" else "ATOT-max")
    if z_source == "perfect":
        return _locate_perfect(world, frame, scene)
    a = world.analyse(frame)
    if not a["found"][m]:
        return {"status": "no_pick", "z_m": None, "q_left": None, "p_base": None}
    q = a["c_left"][m]
    if z_source == "net":
        z = float(net.predict(a["features"][m][None])[0])
    elif z_source == "stereo":
        z = triangulate_z(world, q, a["c_right"][m])
    elif z_source == "truth":
        d = np.asarray(frame.depth[0])
        y, x = np.clip(np.round(q[::-1]).astype(int), 0, np.array(d.shape) - 1)
        z = float(d[y, x])
    else:
        raise InputError(f"z_source must be one of {Z_SOURCES}, got {z_source!r}")
    if not math.isfinite(z) or z <= 0:
        return {"status": "bad_z", "z_m": None, "q_left": q.tolist(), "p_base": None}
    p = pick_point(world, q, z, frame.T_base_cam[0])
    return {"status": "ok", "z_m": z, "q_left": q.tolist(), "p_base": p}


def _locate_perfect(world, frame, scene) -> dict:
    k = int(topmost(scene))
    if k < 0:
        return {"status": "no_pick", "z_m": None, "q_left": None, "p_base": None}
    top = (np.asarray(frame.mask[0]) == k + 1) & (
        np.asarray(frame.face[0]) == int(np.asarray(top_face(scene))[k])
    )
    if not top.any():
        return {"status": "no_pick", "z_m": None, "q_left": None, "p_base": None}
    ys, xs = np.nonzero(top)
    q = np.array([xs.mean(), ys.mean()])
    d = np.asarray(frame.depth[0])
    z = float(d[int(round(q[1])), int(round(q[0]))])
    if not math.isfinite(z):
        return {"status": "bad_z", "z_m": None, "q_left": q.tolist(), "p_base": None}
    p = pick_point(world, q, z, frame.T_base_cam[0])
    return {"status": "ok", "z_m": z, "q_left": q.tolist(), "p_base": p}


def pick_runs(key, world: World, *, z_source: str = "net", net: NetResult | None = None) -> dict:
    """``cfg.n_bins`` bins of ``cfg.n_objects`` blocks: segment -> locate -> pick until the bin
    is empty or a pick fails (or NO_PICK). The same bins for every ``z_source`` (same key).

    Returns:
        {"picked": (n_bins,) int objects picked per bin, "attempts": one record per pick}.
    """
    cfg = world.cfg
    T_f = world.mount(cfg.pick_height_m)
    picked = np.zeros(cfg.n_bins, int)
    attempts = []
    keys = jax.random.split(key, max(cfg.n_bins, 1))
    for b in tqdm(range(cfg.n_bins), desc=f"pick runs (z: {z_source})", unit="bin", leave=False):
        kp, kr = jax.random.split(keys[b])
        scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m)
        for step in range(cfg.n_objects):
            frame = world.render(jax.random.fold_in(kr, step), scene, T_f)
            loc = locate(world, frame, z_source=z_source, net=net, scene=scene)
            rec = dict(bin=b, step=step, topmost=int(topmost(scene)))
            if loc["status"] != "ok":
                attempts.append(rec | dict(outcome=loc["status"], k=-1, z_error_mm=None))
                break
            p = loc["p_base"]
            outcome, k, dz = judge_pick(scene, p, cup_diameter_m=cfg.cup_diameter_m,
                                        z_tolerance_m=cfg.z_tolerance_m)  # fmt: skip
            attempts.append(
                rec
                | dict(
                    outcome=outcome,
                    k=k,
                    p_base=p.tolist(),
                    z_error_mm=None if math.isnan(dz) else 1e3 * dz,
                )
            )
            if outcome != "picked":
                if cfg.stop_on_failure:
                    break
                continue
            picked[b] += 1
            scene = remove_object(scene, k)
    return dict(picked=picked, attempts=attempts)


def mean_ci(x: np.ndarray, *, z: float = Z95) -> tuple[float, float, float]:
    """Mean and its normal-approximation 95 % interval (mean - z se, mean + z se)."""
    x = np.asarray(x, float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    se = x.std(ddof=1) / math.sqrt(x.size) if x.size > 1 else 0.0
    return float(x.mean()), float(x.mean() - z * se), float(x.mean() + z * se)


def wilson(k: int, n: int, *, z: float = Z95) -> tuple[float, float]:
    """Wilson score 95 % interval of a rate k / n."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return c - h, c + h


# ------------------------------------------------------------------ figures
def bin_figure(seg: dict, *, combine: str):
    """The papers' Fig. 2 / 3: the bin before and after segmentation, ATOT vs Otsu."""
    lights = list(seg)
    fig, axes = plt.subplots(len(lights), 5, figsize=(14, 2.3 * len(lights)), squeeze=False)
    for row, light in zip(axes, lights, strict=True):
        ex = seg[light]["example"]
        row[0].imshow(ex["image"], cmap="gray", vmin=0, vmax=255)
        row[0].set_title(f"{light}: left image")
        row[1].imshow(ex["truth"], cmap="gray")
        row[1].set_title("truth: topmost")
        for ax, j in zip(row[2:], range(len(METHODS)), strict=True):
            ax.imshow(ex["masks"][j] if ex["found"][j] else np.zeros_like(ex["truth"]),
                      cmap="gray")  # fmt: skip
            ax.set_title(f"{METHODS[j]} T={ex['T'][j]:.0f}")
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"Segmentation of the topmost object (paper ATOT uses {combine})")
    fig.tight_layout()
    return fig


def iou_figure(seg: dict):
    """Mean IoU and right-object rate per light preset and method."""
    lights = list(seg)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    x = np.arange(len(lights))
    w = 0.8 / len(METHODS)
    for j, name in enumerate(METHODS):
        axes[0].bar(x + j * w, [seg[li]["iou"][:, j].mean() for li in lights], w, label=name)
        axes[1].bar(x + j * w, [seg[li]["right"][:, j].mean() for li in lights], w, label=name)
    for ax, t in zip(axes, ("mean IoU with the topmost object", "right-object rate"),
                     strict=True):  # fmt: skip
        ax.set_xticks(x + w, lights)
        ax.set_ylim(0, 1)
        ax.set_title(t)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def epoch_figure(nets: list[NetResult], *, paper_epochs: int):
    """The papers' Fig. 5 / 3: sum-squared error vs epoch."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for n in nets:
        ax.semilogy(np.arange(len(n.sse_history)), n.sse_history, label=n.label)
        ax.axhline(n.tolerance, ls=":", lw=1, color=ax.lines[-1].get_color())
    ax.axvline(paper_epochs, color="k", ls="--", lw=1, label=f"paper: {paper_epochs} epochs")
    ax.set(xlabel="epoch", ylabel="sum-squared error (eq. 6)", title="error vs epoch")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def z_figure(net: NetResult, z_stereo: np.ndarray, cfg: HemaSettings):
    """Net and triangulated z against the truth on the test set."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    zt = 1e3 * net.z_true
    axes[0].plot(zt, 1e3 * net.z_pred, ".", label="depth net")
    axes[0].plot(zt, 1e3 * z_stereo, "x", label="triangulated centroids")
    lim = [zt.min() - 5, zt.max() + 5]
    axes[0].plot(lim, lim, "k-", lw=0.8)
    axes[0].set(xlabel="true z (mm)", ylabel="estimated z (mm)", title="camera-0 z, test set")
    axes[0].legend(fontsize=8)
    tol = tolerance_mm(cfg)
    e_net = 1e3 * (net.z_pred - net.z_true)
    e_st = 1e3 * (z_stereo - net.z_true)
    bins = np.linspace(-15, 15, 41)
    axes[1].hist(np.clip(e_net, -15, 15), bins, alpha=0.6, label="depth net")
    axes[1].hist(np.clip(e_st[np.isfinite(e_st)], -15, 15), bins, alpha=0.6, label="stereo")
    for s in (-1, 1):
        axes[1].axvline(s * tol, color="k", ls=":", lw=1)
    axes[1].set(xlabel="z error (mm, clipped to +-15)", ylabel="test images",
                title=f"errors (testing tolerance +-{tol:.2f} mm)")  # fmt: skip
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def pick_figure(picks: dict, cfg: HemaSettings, *, paper_picked: int):
    """Objects picked per bin for each z source, with the mean's 95 % interval."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    n = cfg.n_objects
    w = 0.8 / len(picks)
    for i, (src, pk) in enumerate(picks.items()):
        p = pk["picked"]
        mean, lo, hi = mean_ci(p)
        lo, hi = max(lo, 0.0), min(hi, float(n))
        frac = np.bincount(p, minlength=n + 1)[: n + 1] / max(len(p), 1)
        ax.bar(np.arange(n + 1) + (i - (len(picks) - 1) / 2) * w, frac, w,
               label=f"z from {src}: mean {mean:.2f} ({lo:.2f}-{hi:.2f})")  # fmt: skip
    ax.axvline(paper_picked, color="r", ls="--", label=f"paper: {paper_picked} of {n}")
    ax.set(xlabel=f"objects picked of {n}", ylabel="fraction of bins",
           title=f"pick runs, {cfg.n_bins} bins")  # fmt: skip
    ax.set_xticks(np.arange(n + 1))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------ the experiment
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
    atot_minus_otsu_min: float | None = None
    atot_minus_otsu_max: float | None = None
    atot_fails_under: tuple[tuple[str, float], ...] = ()
    stereo_beats_net: bool | None = None


def check_claims(claims: Claims, m: dict) -> dict[str, tuple[bool, str]]:
    """Each claimed statement: (holds, sentence with the measured numbers).

    ``m``: measured values ``success``, ``heldout_mm``, ``pick_truth``, ``pick_net``,
    ``iou_atot``, ``iou_otsu``, ``stereo_mm``, ``net_mm`` (see ``_assemble``).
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


def run_hema(cfg: HemaSettings, paper: PaperFigures, claims: Claims, *, key) -> ExperimentResult:
    """The whole experiment for one paper (module docstring of ``_hema``)."""
    check_settings(cfg)
    world = World(cfg)
    k_seg, k_data, k_test, k_net, k_alt, k_pick = jax.random.split(key, 6)
    t_start = time.perf_counter()
    seg = segmentation_study(k_seg, world)
    n_new = cfg.n_test - cfg.n_train if cfg.test_includes_train else cfg.n_test
    train = render_dataset(k_data, world, cfg.n_train, desc="depth data (train)")
    extra = render_dataset(k_test, world, n_new, desc="depth data (test)") if n_new else []
    test = train + extra if cfg.test_includes_train else extra
    held = extra
    net = train_net(k_net, cfg, train, test, n_hidden=cfg.n_hidden,
                    tolerance=cfg.training_tolerance, label=f"H={cfg.n_hidden}, "
                    f"tol {cfg.training_tolerance:g}")  # fmt: skip
    nets = [net]
    if cfg.alt_hidden is not None:
        nets.append(train_net(k_alt, cfg, train, test, n_hidden=cfg.alt_hidden,
                              tolerance=cfg.alt_tolerance, label=f"H={cfg.alt_hidden}, "
                              f"tol {cfg.alt_tolerance:g} (text)"))  # fmt: skip
    z_st = np.array([triangulate_z(world, s["c_left"], s["c_right"]) if s["found"] else math.nan
                     for s in test])  # fmt: skip
    picks = {src: pick_runs(k_pick, world, z_source=src, net=net) for src in cfg.pick_z_sources}
    wall = time.perf_counter() - t_start
    res = _assemble(cfg, paper, claims, world, seg, train, test, held, nets, z_st, picks, wall)
    res.run_files = run_files(jax.random.fold_in(k_pick, 1), world, net, cfg)
    return res


def _seg_rows(seg) -> list[dict]:
    rows = []
    for light, r in seg.items():
        for j, name in enumerate(METHODS):
            rows.append({"light": light, "method": name,
                         "mean IoU": round(float(r["iou"][:, j].mean()), 3),
                         "right object": f"{100 * r['right'][:, j].mean():.0f} %"})  # fmt: skip
    return rows


def _assemble(cfg, paper, claims, world, seg, train, test, held, nets, z_st, picks, wall):
    net = nets[0]
    m_paper = "ATOT-min" if cfg.combine == "min" else "ATOT-max"
    j_atot, j_otsu = METHODS.index(m_paper), METHODS.index("Otsu")
    iou_atot = float(np.mean([seg[li]["iou"][:, j_atot].mean() for li in seg]))
    iou_otsu = float(np.mean([seg[li]["iou"][:, j_otsu].mean() for li in seg]))
    d = seg.get("default", next(iter(seg.values())))
    iou_def_atot = float(d["iou"][:, j_atot].mean())
    iou_def_otsu = float(d["iou"][:, j_otsu].mean())
    e_net = 1e3 * np.abs(net.z_pred - net.z_true)
    e_st = 1e3 * np.abs(z_st - net.z_true)
    st_ok = np.isfinite(e_st)
    st_mean = float(e_st[st_ok].mean()) if st_ok.any() else math.nan
    st_max = float(e_st[st_ok].max()) if st_ok.any() else math.nan
    n_held = len(held)
    e_held = e_net[-n_held:] if n_held else np.zeros(0)
    held_rate = float(net.success[-n_held:].mean()) if n_held else math.nan
    st_h = e_st[-n_held:] if n_held else np.zeros(0)
    st_held = float(np.nanmean(st_h)) if np.isfinite(st_h).any() else math.nan
    n_truth = sum(s["source"] == "truth" for s in train + held)
    tol_mm = tolerance_mm(cfg)
    pick_stats = {}
    for src, pk in picks.items():
        p = pk["picked"]
        mean, lo, hi = mean_ci(p) if len(p) else (math.nan,) * 3
        lo, hi = max(lo, 0.0), min(hi, float(cfg.n_objects))  # the count's range
        k_full = int(np.sum(p >= paper.picked))
        pick_stats[src] = dict(mean=mean, lo=lo, hi=hi, k_full=k_full, n=len(p),
                               wilson=wilson(k_full, len(p)))  # fmt: skip
    measured = dict(
        success=net.success_rate, heldout_mm=float(e_held.mean()) if n_held else math.nan,
        pick_net=pick_stats["net"]["mean"],
        pick_truth=pick_stats.get("truth", {"mean": math.nan})["mean"],
        pick_perfect=pick_stats.get("perfect", {"mean": math.nan})["mean"],
        iou_atot=iou_def_atot, iou_otsu=iou_def_otsu, stereo_mm=st_held,
        iou_atot_by_light={li: float(seg[li]["iou"][:, j_atot].mean()) for li in seg},
        net_mm=float(e_held.mean()) if n_held else math.nan,
    )  # fmt: skip
    claim_res = check_claims(claims, measured)

    def claim_md(*names):
        return " ".join(
            f"Claim: {claim_res[n][1]}: **{'holds' if claim_res[n][0] else 'FAILS'}**."
            for n in names
            if n in claim_res
        )

    md = [f"## {paper.name}: {paper.title}\n"]
    md.append(
        f"Synthetic reproduction: eye-in-hand 70 mm stereo rig (`rig('stereo70')`,"
        f" {world.size[0]} x {world.size[1]} px renders resized to 128 x 96), bins of"
        f" {cfg.n_objects} wooden blocks ({_blocks_text(cfg)}), ATOT combine ="
        f" {cfg.combine}, pipeline preset `{cfg.preset}`. Wall time {wall:.0f} s. Readings"
        " the papers leave open: `binjax.experiments._hema`'s docstring.\n"
    )
    md.append("### Segmentation of the topmost object\n")
    md.append(
        f"{cfg.n_seg_scenes} random piles per light preset (the same piles under every light),"
        f" camera 0 {1e3 * cfg.pick_height_m:.0f} mm above the floor: IoU of the largest blob"
        " with the topmost object's visible region (128 x 96), and the rate at which the"
        " blob's centroid lies on the topmost object (right object). The papers: ATOT segments"
        " the topmost object better than Otsu, and fails under over-illumination and albedo"
        " effects.\n"
    )
    md.append(table_md(_seg_rows(seg)) + "\n")
    fails = [f"atot_fails_{li}" for li, _ in claims.atot_fails_under]
    md.append(claim_md("atot_vs_otsu_min", "atot_vs_otsu_max", *fails) + "\n")
    md.append("### Depth net (unified stereo imaging)\n")
    src = "the true masks" if cfg.depth_masks == "truth" else "the paper's segmentation"
    if n_truth and cfg.depth_masks != "truth":
        src += f" ({n_truth} images fell back to the true masks: too few segmented correctly)"
    test_txt = (f"the training images plus {n_held} new" if cfg.test_includes_train
                else "all new")  # fmt: skip
    md.append(
        f"{len(train)} training images, {len(test)} test images ({test_txt}); camera 0"
        f" {1e3 * cfg.flange_height_m[0]:.0f}-{1e3 * cfg.flange_height_m[1]:.0f} mm above the"
        f" bin floor; true z {1e3 * min(s['z'] for s in test):.0f}-"
        f"{1e3 * max(s['z'] for s in test):.0f} mm. Features from {src}. Testing tolerance:"
        f" |y - t| <= {cfg.testing_tolerance:g} in the scaled output, i.e. |z error| <="
        f" {tol_mm:.2f} mm.\n"
    )
    rows = []
    for n in nets:
        e = 1e3 * np.abs(n.z_pred - n.z_true)
        eh = e[-n_held:] if n_held else e
        rows.append({
            "net": n.label, "success": f"{100 * n.success_rate:.2f} %",
            "success (new images)": f"{100 * n.success[-n_held:].mean():.1f} %" if n_held else "-",
            "mean / max abs z err mm": f"{e.mean():.2f} / {e.max():.2f}",
            "new images: mean abs z err mm": round(float(eh.mean()), 2),
            "epochs": n.epochs, "reached tolerance": n.converged, "SSE": f"{n.sse:.2e}",
            "train time s": round(n.train_time_s, 2),
        })  # fmt: skip
    rows.append({"net": "paper", "success": f"{100 * paper.success_rate:.2f} %",
                 "success (new images)": "-",
                 "mean / max abs z err mm": f"~{paper.z_error_mm:g} / -" if paper.z_error_mm
                 else "-", "new images: mean abs z err mm": "-", "epochs": paper.epochs,
                 "reached tolerance": True, "SSE": "-",
                 "train time s": paper.train_time_s})  # fmt: skip
    md.append(table_md(rows) + "\n")
    if not net.converged:
        md.append(
            f"The net did not reach the training tolerance {cfg.training_tolerance:g} in"
            f" {cfg.max_epochs} epochs (SSE {net.sse:.2e}); it is evaluated and used as it"
            " is.\n"
        )
    md.append(
        "Training time is warm (compiled beforehand), one CPU process, float64; the papers'"
        " times are MATLAB on a 2000s PC. "
        + claim_md("depth_success", "depth_success_max", "heldout_error")
        + "\n"
    )
    md.append(
        f"Stereo comparison (the left and right blob centroids triangulated with the true rig):"
        f" mean |z error| {st_mean:.2f} mm, max {st_max:.2f} mm, vs the net's"
        f" {float(e_net.mean()):.2f} / {float(e_net.max()):.2f} mm on the whole test set"
        f" ({int((~st_ok).sum())} not triangulated); on the {n_held} new images"
        f" {st_held:.2f} mm vs the net's {measured['net_mm']:.2f} mm. "
        + claim_md("stereo_vs_net")
        + "\n"
    )
    md.append("### Pick runs\n")
    md.append(
        f"{cfg.n_bins} random bins of {cfg.n_objects}; segment -> locate -> pick (the 18 mm"
        f" cup's footprint on the chosen object's top face and |z error| <="
        f" {1e3 * cfg.z_tolerance_m:g} mm); a failed pick or NO_PICK"
        f" {'ends' if cfg.stop_on_failure else 'does not end'} the bin's run. The same bins"
        " with z from the net (the paper), from triangulation, the true z at the centroid"
        " (oracle z), and the true top face's centroid and z (perfect segmentation and z)."
        f" Paper: {paper.picked} of {cfg.n_objects}.\n"
    )
    prow = []
    for src, pk in picks.items():
        st = pick_stats[src]
        ends = [a["outcome"] for a in pk["attempts"] if a["outcome"] != "picked"]
        row = {"z from": src, "mean picked": round(st["mean"], 2),
               "95 % CI": f"{st['lo']:.2f}-{st['hi']:.2f}",
               f">= {paper.picked} picked": f"{st['k_full']}/{st['n']}"
               f" ({100 * st['wilson'][0]:.0f}-{100 * st['wilson'][1]:.0f} %)"}  # fmt: skip
        row |= {o: ends.count(o) for o in PICK_OUTCOMES[1:]}
        row["emptied"] = int(np.sum(pk["picked"] == cfg.n_objects))
        prow.append(row)
    md.append(table_md(prow) + "\n")
    md.append(claim_md("pick_net", "pick_truth", "pick_perfect") + "\n")
    figures = {
        "bin": bin_figure(seg, combine=cfg.combine),
        "atot_vs_otsu": iou_figure(seg),
        "error_vs_epoch": epoch_figure(nets, paper_epochs=paper.epochs),
        "z_errors": z_figure(net, z_st, cfg),
        "pick_runs": pick_figure(picks, cfg, paper_picked=paper.picked),
    }
    unit_iou = "IoU (mean over light presets)"
    metrics = {
        "depth_success_rate": metric(net.success_rate, "fraction", paper.success_rate),
        "depth_success_rate_new_images": metric(held_rate, "fraction"),
        "z_error_mm_mean": metric(float(e_net.mean()), "mm", paper.z_error_mm),
        "z_error_mm_max": metric(float(e_net.max()), "mm"),
        "z_error_mm_mean_new_images": metric(measured["heldout_mm"], "mm"),
        "train_epochs": metric(net.epochs, "epochs", paper.epochs),
        "train_time_s": metric(net.train_time_s, "s", paper.train_time_s),
        "train_converged": metric(net.converged, "bool"),
        "picked_per_bin_mean": metric(pick_stats["net"]["mean"], "objects", paper.picked),
        "iou_topmost_atot": metric(iou_atot, unit_iou),
        "iou_topmost_otsu": metric(iou_otsu, unit_iou),
        "iou_topmost_atot_default": metric(iou_def_atot, "IoU (default light)"),
        "iou_topmost_otsu_default": metric(iou_def_otsu, "IoU (default light)"),
        "right_object_rate_atot_default": metric(float(d["right"][:, j_atot].mean()), "fraction"),
        "stereo_z_error_mm_mean": metric(st_mean, "mm"),
        "stereo_z_error_mm_mean_new_images": metric(st_held, "mm"),
        "testing_tolerance_mm": metric(tol_mm, "mm"),
    }
    for src in picks:
        if src != "net":
            metrics[f"picked_per_bin_mean_{src}_z"] = metric(pick_stats[src]["mean"], "objects")
    results = {
        "config": config_json(cfg),
        "claims": {"thresholds": dataclasses.asdict(claims),
                   "hold": {k: v[0] for k, v in claim_res.items()},
                   "text": {k: v[1] for k, v in claim_res.items()}},
        "segmentation": {li: {"iou_mean": r["iou"].mean(0).tolist(),
                              "right_rate": r["right"].mean(0).tolist()} for li, r in seg.items()},
        "methods": list(METHODS),
        "depth": [{"label": n.label, "n_hidden": n.n_hidden, "tolerance": n.tolerance,
                   "epochs": n.epochs, "converged": n.converged, "sse": n.sse,
                   "success_rate": n.success_rate, "train_time_s": n.train_time_s,
                   "z_error_mm": (1e3 * (n.z_pred - n.z_true)).tolist()} for n in nets],
        "depth_sources": {"segmented": len(train) + n_held - n_truth, "truth": n_truth},
        "stereo_z_error_mm": [v if math.isfinite(v) else None
                              for v in (1e3 * (z_st - net.z_true)).tolist()],
        "picks": {src: {"picked_per_bin": pk["picked"].tolist(),
                        "mean_ci": [pick_stats[src]["mean"], pick_stats[src]["lo"],
                                    pick_stats[src]["hi"]],
                        "attempts": pk["attempts"]} for src, pk in picks.items()},
        "wall_time_s": wall,
    }  # fmt: skip
    return ExperimentResult(name=paper.name, markdown="\n".join(md), figures=figures,
                            results=results, metrics=metrics)  # fmt: skip


def _blocks_text(cfg) -> str:
    b = np.asarray(cfg.block_size_m) * 1e3
    if np.all(b[:, 0] == b[:, 1]):
        return f"identical {b[0, 0]:g} x {b[1, 0]:g} x {b[2, 0]:g} mm"
    return " x ".join(f"{lo:g}-{hi:g}" for lo, hi in b) + " mm"
