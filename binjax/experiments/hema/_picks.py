"""The Hema experiments' pick runs: segment -> locate -> pick loops, and their statistics."""

import math

import jax
import numpy as np
from tqdm import tqdm

from ...errors import InputError
from ...synth import redrop_object, remove_object, top_face, topmost, topmost_ids
from .._stats import mean_ci as mean_ci
from .._stats import wilson as wilson
from ._net import NetResult
from ._settings import BINJAX_ROW, Z_SOURCES, paper_method
from ._world import (
    World,
    judge_scene_pick,
    locate_binjax,
    pick_point,
    top_face_centroid,
    triangulate_z,
)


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
    q = a["r_left"][m]  # the blob's ray centroid (``World.analyse``)
    if z_source == "net":
        z = float(net.predict(a["features"][m][None])[0])
    elif z_source == "stereo":
        z = triangulate_z(world, q, a["r_right"][m])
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
    q = top_face_centroid(world, frame, k, int(np.asarray(top_face(scene))[k]), 0)
    if not np.all(np.isfinite(q)):
        return {"status": "no_pick", "z_m": None, "q_left": None, "p_base": None}
    d = np.asarray(frame.depth[0])
    y, x = np.clip(np.round(q[::-1]).astype(int), 0, np.array(d.shape) - 1)
    z = float(d[y, x])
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
    """``cfg.n_bins`` bins of ``cfg.n_objects`` blocks: segment -> locate -> pick, counted as
    the papers count and by the stop-at-first-failure rule, from one run per bin.

    Each bin gets ``cfg.n_objects`` pick attempts, one per object (the papers: "the process
    is repeated for all objects in the bin"; 001's "six out of the seven"), fewer only when
    the bin is emptied first. The run goes on after a failed attempt (a pick off the face,
    a z error, a NO_PICK or a bad z): the block the cup met (or, when it met none or
    nothing was located, the topmost block) is nudged, ``binjax.synth.redrop_object``:
    lifted and dropped again within ``NUDGE_RADIUS_M`` of where it lay, and the bin is
    re-rendered, so the next attempt sees a new image of a changed pile. A picked block is
    removed, the rest stay as they lay. The same bins (same key) for every ``z_source``,
    "binjax" (binjax's own locator; a face not located is a NO_PICK with its ``reason``,
    each attempt records the located pose's ``tilt_deg``) included.

    Returns:
        {"picked": (n_bins,) int successes per bin over the whole run (the papers' count),
        "picked_stop": (n_bins,) int successes before the bin's first failed attempt (the
        stop-at-first-failure rule: the same attempts, since every attempt has its own key),
        "attempts": one record per attempt (``bin``, ``step``, ``topmost``: the slots tied
        for topmost (``binjax.synth.topmost_ids``), ``outcome``, ``k`` the slot under the
        cup (-1 none), ``z_error_mm``, ``p_base``, ``nudged`` the slot redropped after a
        failure)}.
    """
    cfg = world.cfg
    T_f = world.mount(cfg.pick_height_m)
    picked = np.zeros(cfg.n_bins, int)
    picked_stop = np.zeros(cfg.n_bins, int)
    attempts = []
    keys = jax.random.split(key, max(cfg.n_bins, 1))
    desc = "pick runs (binjax locator)" if z_source == BINJAX_ROW else f"pick runs (z: {z_source})"
    for b in tqdm(range(cfg.n_bins), desc=desc, unit="bin", leave=False):
        kp, kr = jax.random.split(keys[b])
        kn = jax.random.fold_in(kr, 1 << 20)  # the nudges' keys (the renders': kr, step)
        scene = world.pile(kp)
        failed = False
        for step in range(cfg.n_objects):
            if not np.any(np.asarray(scene.valid)):
                break  # emptied
            frame = world.render(jax.random.fold_in(kr, step), scene, T_f)
            loc = locate(world, frame, z_source=z_source, net=net, scene=scene)
            ties = np.flatnonzero(topmost_ids(scene)).tolist()
            rec = dict(bin=b, step=step, topmost=ties)
            rec |= {k: loc[k] for k in ("reason", "tilt_deg") if k in loc}  # "binjax" only
            if loc["status"] != "ok":
                outcome, k = loc["status"], -1
                rec |= dict(outcome=outcome, k=k, z_error_mm=None)
            else:
                p = loc["p_base"]
                outcome, k, dz = judge_scene_pick(scene, p, cup_diameter_m=cfg.cup_diameter_m,
                                                  z_tolerance_m=cfg.z_tolerance_m)  # fmt: skip
                rec |= dict(outcome=outcome, k=k, p_base=p.tolist(),
                            z_error_mm=None if math.isnan(dz) else 1e3 * dz)  # fmt: skip
            if outcome == "picked":
                attempts.append(rec)
                picked[b] += 1
                picked_stop[b] += not failed
                scene = remove_object(scene, k)
                continue
            failed = True
            nudge = k if k >= 0 else int(topmost(scene))
            scene = _nudge(jax.random.fold_in(kn, step), scene, nudge)
            attempts.append(rec | dict(nudged=nudge))
    return dict(picked=picked, picked_stop=picked_stop, attempts=attempts)


NUDGE_RADIUS_M = 0.03  # a failed attempt's block is redropped within this of where it lay


def _nudge(key, scene, k: int):
    """``redrop_object`` of slot ``k`` (the scene unchanged if it cannot be placed again)."""
    try:
        return redrop_object(key, scene, k, radius_m=NUDGE_RADIUS_M)
    except InputError:
        return scene
