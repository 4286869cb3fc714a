"""The Hema experiments' data: depth samples and the segmentation study (rendered piles)."""

import types

import jax
import numpy as np
from tqdm import tqdm

from ._settings import METHODS, paper_method
from ._world import World, blobs_on_top, frame_truth, iou, object_at, truth_features


def render_dataset(key, world: World, n: int, *, desc: str) -> list[dict]:
    """``n`` usable depth samples: the world's piles at random flange heights (its light).

    Each sample: features (n_features,), z (m), the paper method's blob centroids as rays
    (``r_left`` / ``r_right`` of ``World.analyse``) or the true top face's, the true topmost
    id, whether the paper's segmentation put both blobs on a block tied for topmost
    ("segmented"; ``blobs_on_top``) or the true masks were used ("truth").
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
        scene = world.pile(kp)
        h = float(jax.random.uniform(kh, (), minval=cfg.flange_height_m[0],
                                     maxval=cfg.flange_height_m[1]))  # fmt: skip
        frame = world.render(kr, scene, world.mount(h))
        a = world.analyse(frame)
        found = bool(a["found"][m])
        # both blobs on one block tied for topmost; that block's top face is the label
        on_top = found and blobs_on_top(frame, scene, a["c_left"][m], a["c_right"][m])
        tr = frame_truth(world, scene, frame, k=object_at(frame, a["c_left"][m]) if on_top
                         else None)  # fmt: skip
        s = dict(z=tr["z"], k=tr["k"], height_m=h, c_left=a["r_left"][m],
                 c_right=a["r_right"][m], found=found, on_top=on_top)  # fmt: skip
        if cfg.depth_masks == "segmented" and on_top:
            out.append(s | {"features": a["features"][m], "source": "segmented"})
            bar.update(1)
        elif cfg.depth_masks == "truth":
            out.append(_with_truth(world, s, frame, scene))
            bar.update(1)
        elif len(spare) < n:  # keep only what the true-mask features need
            top = np.asarray(frame.mask) == tr["k"] + 1
            spare.append(
                (
                    s,
                    types.SimpleNamespace(
                        images=np.asarray(frame.images),
                        mask=top.astype(np.int8) * (tr["k"] + 1),
                        face=np.asarray(frame.face),
                    ),
                    scene,
                )
            )
    while len(out) < n and spare:  # too few segmented: the true masks for the rest
        out.append(_with_truth(world, *spare.pop(0)))
        bar.update(1)
    bar.close()
    return out


def _with_truth(world, s, frame, scene) -> dict:
    f, cl, cr = truth_features(world, frame, scene, s["k"])
    ok = bool(np.all(np.isfinite(cl)) and np.all(np.isfinite(cr)))
    return s | {"features": f, "c_left": cl, "c_right": cr, "found": ok, "source": "truth"}


def segmentation_study(key, world: World) -> dict:
    """IoU with the topmost object's visible region and the right-object rate (both blobs
    on one block tied for topmost: ``blobs_on_top``), per light preset and method
    (``cfg.n_seg_scenes`` of the world's piles each, camera 0 at ``pick_height_m``); also
    one example frame per light for the figures."""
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
            scene = world.pile(kp)  # the same piles (keys) under every light
            frame = world.render(kr, scene, T_f, light=light)
            a = world.analyse(frame)
            for j in range(len(METHODS)):
                on = bool(a["found"][j]) and blobs_on_top(
                    frame, scene, a["c_left"][j], a["c_right"][j]
                )
                k = object_at(frame, a["c_left"][j]) if on else None
                tr = frame_truth(world, scene, frame, k=k)  # the tied block the blob is on
                blob = a["mask_left"][j] if a["found"][j] else np.zeros_like(tr["small"])
                ious[i, j] = iou(blob, tr["small"])
                right[i, j] = on
            if example is None:
                example = dict(image=np.asarray(frame.images[0]), small=a["small_left"],
                               masks=a["mask_left"], found=a["found"], T=a["T"],
                               truth=tr["small"])  # fmt: skip
        res[light] = dict(iou=ious, right=right, example=example)
    return res
