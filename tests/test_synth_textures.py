"""binjax.synth's paper-grade textures (paper 003's recycling world): newsprint and magazine
beside office paper and cardboard, as a gray-level co-occurrence matrix sees them.

One scene, four flat sheets (110 x 85 x 0.4 mm) on the belt under ``rig("conveyor")`` with
the "conveyor" light, one slot each: office paper (``MATERIALS["paper"]``'s albedo), newsprint
(grey albedo 0.66 / 0.64 / 0.58), magazine (0.88 grey, glossy: specular 0.25, exponent 40)
and cardboard (``MATERIALS["cardboard"]``). Rendered at full resolution (640 x 480, about
0.75 mm per pixel on the belt) and at half (320 x 240, 1.5 mm). Gray = the camera-0 image's
luminance; each sheet's region is its instance mask eroded by 3 mm (3640 pixels at half resolution).

Measured (key 0; GLCM of 16 gray levels, distance 1 px, angles 0 and pi/2, symmetric,
normalised, masked; features averaged over the two angles), at half resolution (full in
brackets):

    sheet        mean gray        entropy       contrast       gray std
    paper        148.8 (149.1)    1.98 (1.85)   24.8  (12.4)   79.7 (79.5)
    newsprint    132.3 (132.4)    2.83 (2.89)   1.93  (2.72)   23.2 (29.1)
    magazine     139.8 (139.6)    3.91 (3.53)   3.45  (5.31)   59.8 (64.1)
    cardboard    102.9 (103.0)    0.09 (0.07)   0.015 (0.011)   2.9 (2.9)

Office paper's text is the older ``paper`` texture (not box-filtered: hard black-and-white
stripes of 6 mm rows), so its contrast is the highest and its entropy the lowest (two gray
levels): entropy, not contrast, orders newsprint and magazine above paper; newsprint is the
darker sheet through its grey albedo (its texture alone inks less than ``paper``'s). Full vs
half resolution, the mean gray of every sheet agrees within 0.2 % (bound: 2 %), and the box
filters only lower the gray spread at the coarser pixels (the unfiltered paper's rises).
"""

import jax
import numpy as np
import pytest
from scipy.ndimage import binary_erosion

from binjax.synth import TEXTURES, belt_003, make_scene, render_stereo, rig, scale_rig
from binjax.synth._scene import FILM, MAGAZINE, NEWSPRINT
from binjax.texture import glcm, glcm_features

SHEETS = ("paper", "newsprint", "magazine", "cardboard")
ALBEDO = {
    "paper": (0.86, 0.86, 0.82),
    "newsprint": (0.66, 0.64, 0.58),
    "magazine": (0.88, 0.88, 0.88),
    "cardboard": (0.55, 0.40, 0.24),
}
GLOSS = {"paper": (0.03, 10.0), "newsprint": (0.02, 8.0), "magazine": (0.25, 40.0),
         "cardboard": (0.02, 8.0)}  # fmt: skip
PARAMS = ((0.3, -0.2, 0.5, 0.1), (0.6, 0.4, 0.2, -0.3), (-0.5, 0.1, -0.2, 0.6),
          (0.1, 0.7, -0.6, 0.2))  # fmt: skip
# sheet centres on the belt (m) and yaw (rad): a 2 x 2 grid in camera 0's view
PLACES = ((-0.065, 0.0, 0.12), (0.065, 0.0, -0.1), (-0.065, 0.105, -0.08), (0.065, 0.105, 0.15))
LEVELS = 16


def _scene(params=PARAMS):
    belt = belt_003()
    T = []
    for cx, cy, yaw in PLACES:
        c, s = np.cos(yaw), np.sin(yaw)
        T_bin_obj = np.eye(4)
        T_bin_obj[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        T_bin_obj[:3, 3] = [cx, cy, 0.0002]
        T.append(belt.T @ T_bin_obj)
    return make_scene(
        np.array(T),
        [[0.11, 0.085, 0.0004]] * len(SHEETS),
        bin=belt,
        albedo=[ALBEDO[t] for t in SHEETS],
        texture=list(SHEETS),
        tex_params=np.array(params),
        specular=[GLOSS[t][0] for t in SHEETS],
        shininess=[GLOSS[t][1] for t in SHEETS],
    )


@pytest.fixture(scope="module")
def frames():
    """The sheets at full (scale 1) and half (0.5) resolution, key 0: {scale: Frame}."""
    return {
        s: render_stereo(
            jax.random.key(0), _scene(), scale_rig(rig("conveyor"), s), light="conveyor"
        )
        for s in (1.0, 0.5)
    }


def _gray(frame):
    return np.asarray(frame.images[0], np.float64) @ [0.299, 0.587, 0.114]


def _region(frame, k, scale):
    """Sheet ``k``'s pixels in camera 0, 3 mm in from its edges."""
    m = np.asarray(frame.mask[0]) == k + 1
    return binary_erosion(m, iterations=round(4 * scale))  # 0.75 mm a pixel at scale 1


def _features(frame, k, scale):
    g, m = _gray(frame), _region(frame, k, scale)
    q = np.clip((g * LEVELS / 256).astype(np.int32), 0, LEVELS - 1)
    P = glcm(q, distances=[1], angles=[0.0, np.pi / 2], levels=LEVELS, symmetric=True,
             normed=True, mask=m)  # fmt: skip
    F = glcm_features(P)
    return dict(
        n=int(m.sum()),
        mean=float(g[m].mean()),
        std=float(g[m].std()),
        entropy=float(np.mean(F.entropy)),
        contrast=float(np.mean(F.contrast)),
    )


def test_codes_appended():
    assert (NEWSPRINT, MAGAZINE) == (10, 11) and FILM == 9
    assert TEXTURES["newsprint"] == NEWSPRINT and TEXTURES["magazine"] == MAGAZINE
    assert [TEXTURES[t] for t in ("wood", "paper", "print", "film")] == [0, 1, 8, 9]


def test_same_key_same_image_other_layout_other_image(frames):
    r = scale_rig(rig("conveyor"), 0.5)
    again = render_stereo(jax.random.key(0), _scene(), r, light="conveyor")
    np.testing.assert_array_equal(np.asarray(again.images), np.asarray(frames[0.5].images))
    # the layout follows tex_params: the newsprint and magazine sheets change (by 20.4 and
    # 67.4 gray levels on average), paper and cardboard do not (0: the same noise draws)
    other = np.array(PARAMS)
    other[1:3] = -other[1:3]
    moved = render_stereo(jax.random.key(0), _scene(other), r, light="conveyor")
    still = frames[0.5]  # the same key: the same noise draws
    g_moved, g_still = _gray(moved), _gray(still)
    for k, name in enumerate(SHEETS):
        m = _region(still, k, 0.5)
        diff = np.abs(g_moved - g_still)[m].mean()
        assert (diff > 5.0) if name in ("newsprint", "magazine") else (diff == 0.0), (name, diff)


def test_glcm_tells_the_grades_apart(frames):
    f = {name: _features(frames[0.5], k, 0.5) for k, name in enumerate(SHEETS)}
    assert all(v["n"] > 3000 for v in f.values()), f
    paper, news, mag, card = (f[n] for n in SHEETS)
    # entropy (measured 1.98 / 2.83 / 3.91 / 0.09): magazine > newsprint > paper > cardboard
    assert news["entropy"] > paper["entropy"] + 0.5, f
    assert mag["entropy"] > news["entropy"] + 0.5, f
    assert card["entropy"] < 0.5 < paper["entropy"], f
    # contrast (24.8 / 1.93 / 3.45 / 0.015): halftone and text well above plain cardboard
    assert mag["contrast"] > news["contrast"] > 1.0 and card["contrast"] < 0.1, f
    # mean gray (148.8 / 132.3 / 139.8 / 102.9): newsprint darker than office paper
    assert news["mean"] < 0.95 * paper["mean"], f
    # gray spread (std 79.7 / 23.2 / 59.8 / 2.9): the magazine's photo spans the gray range
    assert mag["std"] > 2.0 * news["std"], f


def test_no_aliasing_full_vs_half_resolution(frames):
    for k, name in enumerate(SHEETS):
        full, half = _features(frames[1.0], k, 1.0), _features(frames[0.5], k, 0.5)
        assert half["mean"] == pytest.approx(full["mean"], rel=0.02), (name, full, half)
        if name in ("newsprint", "magazine"):  # box-filtered: coarser pixels only smooth
            assert half["std"] < full["std"], (name, full, half)
