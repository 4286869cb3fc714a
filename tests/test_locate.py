"""The stereo top-face locator on rendered bins (synthetic truth with fixed keys).

Claim: on random piles of the papers' wooden blocks seen by the fixed 800 mm pair, the
located pick (dense SGBM inside the rectangle candidates, robust plane, corner rays, eq. 2-3)
lands on one top face within the cup's 2 mm stroke (``judge_suction``) in at least 6 of 8
bins (measured: 8 of 8 on these keys; 10 of 12 over keys 0-11), and every pose it returns
is finite with its tool z into the face; bad input gets a reason or one clear error.
"""

import cv2
import jax
import numpy as np
import pytest

from binjax.base import judge_suction
from binjax.errors import InputError
from binjax.pick import LocateOptions, locate_top_face
from binjax.stereo import rectification_maps, rectify
from binjax.synth import random_pile, render_stereo, rig

OPTIONS = LocateOptions(method="sgbm", depth_range_m=(0.5, 1.2))


@pytest.fixture(scope="module")
def pair():
    r = rig("fixed800")
    rect = rectify(*r.cameras)
    maps = [[np.asarray(a) for a in m] for m in rectification_maps(*r.cameras, rect)]
    return r, rect, maps


def _bin(pair, seed):
    r, rect, maps = pair
    scene = random_pile(jax.random.key(seed), n_objects=6, spread_m=(0.06, 0.05))
    fr = render_stereo(jax.random.key(100 + seed), scene, r)
    left, right = (cv2.remap(np.asarray(fr.images[c]), *maps[c], cv2.INTER_LINEAR) for c in (0, 1))
    return scene, left, right


@pytest.mark.slow
def test_located_picks_land_on_a_top_face(pair):
    r, rect, _ = pair
    outcomes = []
    for seed in range(4, 12):
        scene, left, right = _bin(pair, seed)
        top = locate_top_face(left, right, rect, np.asarray(r.T_mount_cam0), options=OPTIONS)
        if not top.found:
            outcomes.append(top.reason)
            continue
        T = top.T_base_tool
        assert np.all(np.isfinite(T)) and T[2, 2] < -0.9  # tool z points down into the face
        valid = np.flatnonzero(np.asarray(scene.valid))
        out, _, _, _ = judge_suction(np.asarray(scene.T_base_obj)[valid],
                                     np.asarray(scene.size_m)[valid], T)  # fmt: skip
        outcomes.append(out)
    assert outcomes.count("picked") >= 6, outcomes


def test_bad_input_gets_a_reason_or_one_error(pair):
    r, rect, _ = pair
    flat = np.full((480, 640), 90, np.uint8)
    top = locate_top_face(flat, flat, rect, np.asarray(r.T_mount_cam0), options=OPTIONS)
    assert not top.found and top.reason == "no_candidate" and top.T_base_tool is None
    with pytest.raises(InputError, match="same size|one size"):
        locate_top_face(flat, flat[:, :320], rect, np.eye(4))
    with pytest.raises(InputError, match="4x4"):
        locate_top_face(flat, flat, rect, np.eye(3))
    with pytest.raises(InputError, match="min_points"):
        locate_top_face(flat, flat, rect, np.eye(4), options=LocateOptions(min_points=2))


@pytest.mark.slow
def test_sift_locator_picks_in_the_dual_arm_world():
    """Paper 002's own method (masked SIFT, robust plane, corner rays, eq. 2-3) on its world
    (printed cradles and film-wrapped adapters under the polarised ring light): every one of
    4 bins picked, height error within 0.5 mm (measured: 8 of 8 bins over keys 0-7, |dz|
    0.03-0.23 mm)."""
    from binjax.synth import dualarm_pile

    r = rig("dualarm")
    rect = rectify(*r.cameras)
    maps = [[np.asarray(a) for a in m] for m in rectification_maps(*r.cameras, rect)]
    picked = []
    for seed in range(4):
        scene = dualarm_pile(jax.random.key(seed), n_objects=12)
        fr = render_stereo(jax.random.key(100 + seed), scene, r, light="ring_polarised")
        left, right = (cv2.remap(np.asarray(fr.images[c]), *maps[c], cv2.INTER_LINEAR)
                       for c in (0, 1))  # fmt: skip
        top = locate_top_face(left, right, rect, np.asarray(r.T_mount_cam0))
        assert top.found, top.reason
        valid = np.flatnonzero(np.asarray(scene.valid))
        out, _, dz, _ = judge_suction(np.asarray(scene.T_base_obj)[valid],
                                      np.asarray(scene.size_m)[valid], top.T_base_tool)  # fmt: skip
        picked.append(out == "picked" and abs(dz) < 5e-4)
    assert all(picked), picked
