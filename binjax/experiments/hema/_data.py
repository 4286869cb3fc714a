"""The Hema experiments' data: depth samples and the segmentation study (rendered piles)."""

import types

import jax
import numpy as np
from tqdm import tqdm

from ...synth import random_pile
from ._settings import METHODS, paper_method
from ._world import World, frame_truth, iou, object_at, truth_features


def render_dataset(key, world: World, n: int, *, desc: str) -> list[dict]:
    """``n`` usable depth samples: random piles at random flange heights (default light).

    Each sample: features (n_features,), z (m), the paper method's centroid pair, the true
    topmost id, whether the paper's segmentation is on the topmost ("segmented") or the true
    masks were used ("truth"), and the first frame's images for the figures.
    """
    cfg = world.cfg
    m = paper_method(cfg)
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
