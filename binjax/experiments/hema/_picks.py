"""The Hema experiments' pick runs: segment -> locate -> pick loops, and their statistics."""

import math

import jax
import numpy as np
from tqdm import tqdm

from ...errors import InputError
from ...synth import random_pile, remove_object, top_face, topmost
from .._stats import mean_ci as mean_ci
from .._stats import wilson as wilson
from ._net import NetResult
from ._settings import BINJAX_ROW, Z_SOURCES, paper_method
from ._world import World, judge_scene_pick, locate_binjax, pick_point, triangulate_z


def locate(world: World, frame, *, z_source: str = "net", net: NetResult | None = None,
           scene=None) -> dict:  # fmt: skip
    """Segment -> locate on one frame: the paper's blob centroid and a z, the base-frame pick.

    Args:
        world: the World. frame: a rendered Frame.
        z_source: "net" (the paper: the depth net on the blob's features), "stereo" (the
            two centroids triangulated), "truth" (the render's depth at the centroid pixel:
            an oracle isolating segmentation and x, y) or "perfect" (the true topmost
            object's top-face pixels' centroid and depth: perfect segmentation and z, a check
            of the pick loop itself); or "binjax": not the papers' method but binjax's own
            locator (``_world.locate_binjax``: ``binjax.pick.locate_top_face``), its pick
            point ``p_base`` (the located face's centre) and nothing of ATOT or the net.
        net: the trained net (for "net"). scene: the Scene (for "perfect").

    Returns:
        {"status": "ok" | "no_pick" (no blob above the threshold; for "binjax": no face
        located, with its ``"reason"``) | "bad_z" (a non-finite or non-positive z: never a
        NaN pick), "z_m", "q_left" (full-size px), "p_base" (3,) m}; "binjax" adds
        "tilt_deg" (the located tool z from vertical; the vertical drop rule judges
        ``p_base`` only) and "reason".
    """
    cfg = world.cfg
    m = paper_method(cfg)
    if z_source == "perfect":
        return _locate_perfect(world, frame, scene)
    if z_source == BINJAX_ROW:
        return _locate_binjax(world, frame)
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
        raise InputError(f"z_source must be one of {(*Z_SOURCES, BINJAX_ROW)}, got {z_source!r}")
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


def _locate_binjax(world, frame) -> dict:
    top = locate_binjax(world, frame)
    if not top.found:
        return {"status": "no_pick", "z_m": None, "q_left": None, "p_base": None,
                "reason": top.reason}  # fmt: skip
    p = np.asarray(top.p_base, np.float64)
    T_cam0_base = np.linalg.inv(np.asarray(frame.T_base_cam[0], np.float64))
    z = float((T_cam0_base[:3, :3] @ p + T_cam0_base[:3, 3])[2])  # camera-0 z of the pick
    tilt = math.degrees(math.acos(float(np.clip(-top.T_base_tool[2, 2], -1.0, 1.0))))
    return {"status": "ok", "z_m": z, "q_left": None, "p_base": p, "tilt_deg": tilt,
            "reason": None}  # fmt: skip


def pick_runs(key, world: World, *, z_source: str = "net", net: NetResult | None = None) -> dict:
    """``cfg.n_bins`` bins of ``cfg.n_objects`` blocks: segment -> locate -> pick until the bin
    is empty or a pick fails (or NO_PICK). The same bins for every ``z_source`` (same key),
    "binjax" included (binjax's own locator; a face not located is a NO_PICK with its
    ``reason``, and each attempt records the located pose's ``tilt_deg``).

    The "binjax" row always goes on after a failed pick (the pile as it lay, re-imaged at
    the next step: ``cfg.n_objects`` steps at most, a NO_PICK still ends it), so that both
    counts come from one run: successes per bin over the whole run (the papers' count) and
    the successes before the first failure (the stop-at-first-failure rule: the same steps,
    since every step has its own key). The other rows follow ``cfg.stop_on_failure``.

    Returns:
        {"picked": (n_bins,) int objects picked per bin, "picked_stop": (n_bins,) int of
        them before the first failed attempt, "attempts": one record per pick}.
    """
    cfg = world.cfg
    T_f = world.mount(cfg.pick_height_m)
    picked = np.zeros(cfg.n_bins, int)
    picked_stop = np.zeros(cfg.n_bins, int)
    go_on = z_source == BINJAX_ROW or not cfg.stop_on_failure
    attempts = []
    keys = jax.random.split(key, max(cfg.n_bins, 1))
    desc = "pick runs (binjax locator)" if z_source == BINJAX_ROW else f"pick runs (z: {z_source})"
    for b in tqdm(range(cfg.n_bins), desc=desc, unit="bin", leave=False):
        kp, kr = jax.random.split(keys[b])
        scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m)
        failed = False
        for step in range(cfg.n_objects):
            frame = world.render(jax.random.fold_in(kr, step), scene, T_f)
            loc = locate(world, frame, z_source=z_source, net=net, scene=scene)
            rec = dict(bin=b, step=step, topmost=int(topmost(scene)))
            extra = {k: loc[k] for k in ("reason", "tilt_deg") if k in loc}  # "binjax" only
            if loc["status"] != "ok":
                attempts.append(rec | dict(outcome=loc["status"], k=-1, z_error_mm=None) | extra)
                break
            p = loc["p_base"]
            outcome, k, dz = judge_scene_pick(scene, p, cup_diameter_m=cfg.cup_diameter_m,
                                              z_tolerance_m=cfg.z_tolerance_m)  # fmt: skip
            attempts.append(
                rec
                | dict(
                    outcome=outcome,
                    k=k,
                    p_base=p.tolist(),
                    z_error_mm=None if math.isnan(dz) else 1e3 * dz,
                )
                | extra
            )
            if outcome != "picked":
                failed = True
                if not go_on:
                    break
                continue
            picked[b] += 1
            picked_stop[b] += not failed
            scene = remove_object(scene, k)
    return dict(picked=picked, picked_stop=picked_stop, attempts=attempts)
