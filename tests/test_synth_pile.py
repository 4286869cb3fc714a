"""binjax.synth piles: topmost ties, the "spread" and flat layouts, re-dropping one object, the
"diffuse" light.

References are independent of the code under test: hand-made scenes whose heights and resting
places are computed by hand, the poses a default pile had before ``layout`` / ``flat`` existed
(copied from a run of that code), a numpy separating-axis test of the 15 box axes, and the
rendered brightness of a plain block against the irradiance summed by hand over the ring.
"""

import dataclasses

import jax
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.synth import (
    LIGHT_PRESETS,
    bin_000,
    make_scene,
    random_pile,
    redrop_object,
    remove_object,
    render_batch,
    rig,
    scale_rig,
    stack_scenes,
    top_face,
    topmost,
    topmost_ids,
    view_pose,
)

BIN = bin_000()
T_BIN = BIN.T
WOOD_TEX = (0.0, 0.05, 0.0, 1.0)  # a wood ring spacing of 1 (tex_params' default 0 has none)


# ---------------------------------------------------------------- numpy references


def _box_scene(boxes, valid=None, texture=None):
    """Hand-made scene: boxes (centre (3,) in the bin frame (m), yaw (rad), size (3,) m)."""
    Ts, sizes = [], []
    for c, yaw, size in boxes:
        T = np.eye(4)
        T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        T[:3, 3] = c
        Ts.append(T_BIN @ T)
        sizes.append(size)
    return make_scene(np.array(Ts), np.array(sizes), bin=BIN, valid=valid, texture=texture,
                      tex_params=WOOD_TEX)  # fmt: skip


def _in_bin(scene):
    """Boxes in the bin frame: list of (R, t, half size)."""
    T = np.linalg.inv(np.asarray(scene.T_base_bin)) @ np.asarray(scene.T_base_obj)
    half = 0.5 * np.asarray(scene.size_m)
    return [(T[k, :3, :3], T[k, :3, 3], half[k]) for k in range(len(T))]


def _corners(R, t, half):
    s = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    return (s * half) @ R.T + t


def _penetration(a, b):
    """Separating-axis test: the smallest overlap (m) of two boxes over the 15 axes; <= 0 means
    they do not interpenetrate (touching or apart)."""
    (Ra, ta, ha), (Rb, tb, hb) = a, b
    axes = [Ra[:, i] for i in range(3)] + [Rb[:, i] for i in range(3)]
    axes += [np.cross(Ra[:, i], Rb[:, j]) for i in range(3) for j in range(3)]
    best = np.inf
    for ax in axes:
        n = np.linalg.norm(ax)
        if n < 1e-9:
            continue
        ax = ax / n
        ra, rb = np.sum(ha * np.abs(Ra.T @ ax)), np.sum(hb * np.abs(Rb.T @ ax))
        best = min(best, ra + rb - abs((tb - ta) @ ax))
    return best


def _assert_resting(boxes, k, others):
    """Box k rests: on the floor, or lowered by 1e-6 m it would cut into one of ``others``."""
    R, t, h = boxes[k]
    if _corners(R, t, h)[:, 2].min() < 1e-9:
        assert _corners(R, t, h)[:, 2].min() > -1e-9
        return
    lowered = (R, t - [0.0, 0.0, 1e-6], h)
    assert max(_penetration(lowered, boxes[j]) for j in others) > 1e-9, f"box {k} floats"


def _assert_no_interpenetration(boxes):
    for i in range(len(boxes)):
        for j in range(i):
            assert _penetration(boxes[i], boxes[j]) < 1e-9, (i, j)


def _assert_inside(boxes):
    L, W, H = BIN.inner_m
    for R, t, h in boxes:
        c = _corners(R, t, h)
        assert np.all(np.abs(c[:, 0]) <= L / 2) and np.all(np.abs(c[:, 1]) <= W / 2)
        assert c[:, 2].min() > -1e-9 and c[:, 2].max() <= H


# ---------------------------------------------------------------- topmost ties


def test_topmost_ids_marks_equal_flat_blocks_and_only_the_raised_one():
    block = (0.060, 0.050, 0.025)
    boxes = [
        ((-0.06, 0.0, 0.0125), 0.0, block),  # flat on the floor, top 25 mm
        ((0.06, 0.0, 0.0125), 0.3, block),  # the same block beside it, top 25 mm
        ((0.0, 0.06, 0.0075), 0.0, (0.05, 0.04, 0.015)),  # lower, top 15 mm
        ((0.0, -0.06, 0.10), 0.0, block),  # invalid slot, highest of all: ignored
    ]
    s = _box_scene(boxes, valid=[True, True, True, False])
    np.testing.assert_array_equal(topmost_ids(s), [True, True, False, False])
    assert int(topmost(s)) == 0  # the tie goes to the lower slot
    # the second block raised by 2 mm (on a 2 mm shim): it alone is topmost
    boxes[1] = ((0.06, 0.0, 0.0145), 0.3, block)
    s = _box_scene(boxes, valid=[True, True, True, False])
    np.testing.assert_array_equal(topmost_ids(s), [False, True, False, False])
    np.testing.assert_array_equal(topmost_ids(s, tol_m=2.5e-3), [True, True, False, False])
    np.testing.assert_array_equal(topmost_ids(s, tol_m=0.0), [False, True, False, False])
    none = dataclasses.replace(s, valid=s.valid.at[:].set(False))
    np.testing.assert_array_equal(topmost_ids(none), [False] * 4)
    for bad in (-1e-3, np.nan, "1 mm"):
        with pytest.raises(InputError, match="tol_m"):
            topmost_ids(s, tol_m=bad)


# ---------------------------------------------------------------- random_pile options

# A default pile (key 0, 6 objects) as random_pile built it before layout / flat existed:
# centres (base frame, m) and sizes (m), printed from that code.
_KEY0_CENTRES = [
    [0.3732165313419445, 0.01446380219637939, 0.01040973523936195],
    [0.3688362768731324, 0.00165303917388974, 0.03625572039387834],
    [0.37278705085713454, -0.01265200625476618, 0.06898852477309642],
    [0.36674026632566936, 0.01406040280372079, 0.09656827595242572],
    [0.3771137087166331, 0.00880780493880198, 0.12682357202942798],
    [0.39977729334399587, 0.02625899740305343, 0.1646666544696795],
]
_KEY0_SIZES = [
    [0.05910885061964363, 0.04809360141291611, 0.02081947047872389],
    [0.06188489682951996, 0.0581990732730154, 0.03087249982930846],
    [0.06572212829762708, 0.04100756725916394, 0.03459310892859888],
    [0.05268061663592975, 0.04899135671612154, 0.02056639342290926],
    [0.05846155334443762, 0.05151032662785651, 0.03994419871578422],
    [0.06497932442960194, 0.04252046030747154, 0.03574196614977367],
]


def test_default_pile_is_the_pile_built_before_the_options():
    s = random_pile(jax.random.key(0), n_objects=6)
    np.testing.assert_allclose(np.asarray(s.T_base_obj)[:, :3, 3], _KEY0_CENTRES, rtol=0,
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.asarray(s.size_m), _KEY0_SIZES, rtol=0, atol=1e-15)
    # the explicit defaults draw the same numbers: the same piles bit for bit (albedo and
    # texture phases are drawn after the drops, so any extra draw would move them too)
    for seed, n in ((0, 6), (3, 1), (5, 8)):
        a = random_pile(jax.random.key(seed), n_objects=n)
        b = random_pile(jax.random.key(seed), n_objects=n, layout="pile", flat=False)
        for f in ("T_base_obj", "size_m", "albedo", "tex_params", "texture", "valid"):
            np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)))
    with pytest.raises(InputError, match="layout"):
        random_pile(jax.random.key(0), layout="heap")
    with pytest.raises(InputError, match="flat"):
        random_pile(jax.random.key(0), flat="yes")


def _centres(layout, n_piles=20, **kw):
    out, piles = [], []
    for i in range(n_piles):
        s = random_pile(jax.random.key(500 + i), n_objects=6, layout=layout, **kw)
        piles.append(s)
        out.append(np.array([t for _, t, _ in _in_bin(s)]))
    return np.concatenate(out), piles


def test_spread_layout_covers_the_effective_area():
    eff = np.asarray(BIN.effective_m)
    c_pile, _ = _centres("pile")
    c_spread, piles = _centres("spread")
    for s in piles:
        boxes = _in_bin(s)
        _assert_inside(boxes)
        _assert_no_interpenetration(boxes)
    # centres (their drop points) stay where the pile clips them: inside the effective area
    # by half the box's width
    assert np.all(np.abs(c_spread[:, :2]) <= eff / 2 - 0.02 + 1e-12)
    assert c_spread[:, 0].std() > 1.25 * c_pile[:, 0].std()
    assert c_spread[:, 1].std() > 1.15 * c_pile[:, 1].std()
    # uniform drops fill the bin's ends (|x| > 70 mm: 46 % of a uniform 260 mm) as a Gaussian
    # heap does not
    outer = lambda c: np.mean(np.abs(c[:, 0]) > 0.07)  # noqa: E731
    assert outer(c_spread) > 0.3 and outer(c_spread) > 1.5 * outer(c_pile)
    # every cell of a 4 x 2 grid over the effective area holds a fair share (15 each if even)
    grid = [np.linspace(-eff[0] / 2, eff[0] / 2, 5), [-0.1, 0.0, 0.1]]
    H, _, _ = np.histogram2d(c_spread[:, 0], c_spread[:, 1], bins=grid)
    assert H.min() >= 5
    # spread over the floor, the piles are lower
    assert np.mean(c_spread[:, 2]) < np.mean(c_pile[:, 2])


def test_flat_piles_lie_flat_stack_and_do_not_interpenetrate():
    stacked = 0
    for i in range(10):
        s = random_pile(jax.random.key(40 + i), n_objects=6, flat=True)
        boxes = _in_bin(s)
        for R, _, _ in boxes:
            assert np.array_equal(R[:, 2], [0.0, 0.0, 1.0])  # exactly flat in the bin frame
            assert np.array_equal(R[2], [0.0, 0.0, 1.0])
        np.testing.assert_array_equal(np.asarray(top_face(s)), 4)
        _assert_inside(boxes)
        _assert_no_interpenetration(boxes)
        for k in range(len(boxes)):  # each rests on the floor or on an earlier box
            _assert_resting(boxes, k, range(k))
        stacked += max(t[2] - h[2] for _, t, h in boxes) > 0.005
    assert stacked >= 8  # dropped about the bin centre, flat boxes stack


# ---------------------------------------------------------------- redrop_object


def test_redrop_moves_one_object_a_little_onto_the_others():
    s = random_pile(jax.random.key(3), n_objects=6)
    k = int(topmost(s))
    r = 0.03
    a = redrop_object(jax.random.key(9), s, k, radius_m=r)
    b = redrop_object(jax.random.key(9), s, k, radius_m=r)
    c = redrop_object(jax.random.key(10), s, k, radius_m=r)
    for f in ("T_base_obj", "size_m", "albedo", "tex_params", "texture", "valid"):
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)))
    assert not np.array_equal(np.asarray(a.T_base_obj[k]), np.asarray(c.T_base_obj[k]))
    for f in ("size_m", "albedo", "tex_params", "texture", "valid", "specular", "shininess"):
        np.testing.assert_array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(s, f)))
    others = [j for j in range(6) if j != k]
    T_a, T_s = np.asarray(a.T_base_obj), np.asarray(s.T_base_obj)
    np.testing.assert_array_equal(T_a[others], T_s[others])
    for out in (a, c):
        old, new = _in_bin(s)[k], _in_bin(out)[k]
        assert not np.array_equal(old[1], new[1])
        assert np.hypot(*(new[1][:2] - old[1][:2])) <= r + 1e-9  # dropped straight down
        yaw = lambda R: np.arctan2(R[1, 0], R[0, 0])  # noqa: E731
        d_yaw = (yaw(new[0]) - yaw(old[0]) + np.pi) % (2 * np.pi) - np.pi
        assert abs(d_yaw) < 0.3 + 0.05  # +- 0.3 rad (tilts move the x edge's azimuth a bit)
        boxes = _in_bin(out)
        _assert_inside(boxes)
        _assert_no_interpenetration(boxes)
        _assert_resting(boxes, k, others)
        assert np.linalg.det(new[0]) == pytest.approx(1.0, abs=1e-12)
        assert np.arccos(new[0][2, 2]) <= 0.35 + 1e-12


def test_redrop_ignores_invalid_slots_hand_computed_heights():
    big, small = (0.200, 0.150, 0.020), (0.060, 0.050, 0.025)
    s = _box_scene([((0.0, 0.0, 0.010), 0.0, big), ((0.0, 0.0, 0.0325), 0.2, small)])
    # within 30 mm of the centre the small block's footprint (half-diagonal 39 mm) stays on the
    # big one (100 x 75 mm half sizes): it lands flat on it, centre 20 + 12.5 mm up
    on = _in_bin(redrop_object(jax.random.key(1), s, 1))[1]
    np.testing.assert_allclose(on[1][2], 0.0325, rtol=0, atol=1e-12)
    np.testing.assert_allclose(on[0][:, 2], [0.0, 0.0, 1.0], rtol=0, atol=1e-12)
    # the big block picked (invalid): the small one falls through its place to the floor
    gone = remove_object(s, 0)
    out = redrop_object(jax.random.key(1), gone, 1)
    floor = _in_bin(out)[1]
    np.testing.assert_allclose(floor[1][2], 0.0125, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.asarray(out.T_base_obj[0]), np.asarray(s.T_base_obj[0]))
    # the same draws as above: the same drop point and yaw, another height
    np.testing.assert_array_equal(floor[1][:2], on[1][:2])
    np.testing.assert_array_equal(floor[0], on[0])


def test_redrop_falls_back_to_anywhere_then_raises():
    L, W, H = BIN.inner_m
    pillar = ((0.0, 0.0, 0.095), 0.0, (0.060, 0.050, 0.190))  # 190 mm tall
    # a block on the pillar: every drop within 5 mm lands on it, above the 200 mm rim, so it
    # goes elsewhere: to the floor (leaning on the pillar would tilt it past max_tilt_rad)
    s = _box_scene([pillar, ((0.0, 0.0, 0.2025), 0.0, (0.060, 0.050, 0.025))])
    out = redrop_object(jax.random.key(2), s, 1, radius_m=0.005, max_tries=10)
    R, t, h = _in_bin(out)[1]
    assert np.hypot(*t[:2]) > 0.04
    assert _corners(R, t, h)[:, 2].max() <= H
    _assert_resting(_in_bin(out), 1, [0])
    _assert_no_interpenetration(_in_bin(out))
    # a board nearly the bin's size: every drop either hits the pillar or leaves the walls
    s = _box_scene([pillar, ((0.0, 0.0, 0.1975), 0.0, (0.29, 0.19, 0.015))])
    with pytest.raises(InputError, match="could not drop object 1"):
        redrop_object(jax.random.key(2), s, 1, max_tries=5)


def test_redrop_bad_input():
    s = random_pile(jax.random.key(4), n_objects=3, n_slots=4)
    for k in (4, -1, 3, 1.0, True):  # 3 is a padding slot
        with pytest.raises(InputError, match="k must|not a valid object"):
            redrop_object(jax.random.key(0), s, k)
    with pytest.raises(InputError, match="radius_m"):
        redrop_object(jax.random.key(0), s, 0, radius_m=-0.01)
    with pytest.raises(InputError, match="max_tries"):
        redrop_object(jax.random.key(0), s, 0, max_tries=0)
    with pytest.raises(InputError, match="pass bin="):
        other = dataclasses.replace(BIN, inner_m=(0.3, 0.25, 0.2))
        redrop_object(jax.random.key(0), s, 0, bin=other)
    batch = stack_scenes([s, s])
    with pytest.raises(InputError, match="one scene"):
        redrop_object(jax.random.key(0), batch, 0)
    # a jax integer scalar (topmost's type) is a slot index too
    out = redrop_object(jax.random.key(0), s, topmost(s))
    assert not np.array_equal(np.asarray(out.T_base_obj), np.asarray(s.T_base_obj))


# ---------------------------------------------------------------- the "diffuse" light

RIG = rig("stereo70")
T_MOUNT = view_pose(RIG, height_m=0.45)  # the Hema experiments' view, camera 0 450 mm up
SMALL = scale_rig(RIG, 0.4)  # 256 x 192


PLAIN_TH = 0.025  # the hand-made plain block's thickness (m)


@pytest.fixture(scope="module")
def diffuse():
    """One compiled render (noise on) of: a plain block on the floor at the bin centre, one
    wooden block dropped into the bin, five default 6-block piles (all padded to 6 slots)."""
    block = _box_scene([((0.0, 0.0, PLAIN_TH / 2), 0.0, (0.060, 0.050, PLAIN_TH))],
                       texture="plain")  # fmt: skip
    scenes = [block, random_pile(jax.random.key(8), n_objects=1)]
    scenes += [random_pile(jax.random.key(300 + i), n_objects=6) for i in range(5)]
    f = render_batch(jax.random.key(2), stack_scenes(scenes), SMALL, T_base_mount=T_MOUNT,
                     light="diffuse")  # fmt: skip
    return scenes, np.asarray(f.images), np.asarray(f.mask), np.asarray(f.face)


def test_diffuse_block_on_the_floor_matches_the_ring_summed_by_hand(diffuse):
    d = LIGHT_PRESETS["diffuse"]
    assert d["ring_samples"] == 12 and d["ring_radius_m"] == pytest.approx(0.2)
    _, images, masks, faces = diffuse
    top = (masks[0, 0] == 1) & (faces[0, 0] == 4)
    assert top.sum() > 300
    # irradiance at the top's centre: 12 sources of power / 12 on the ring, n = +z
    a = 2 * np.pi * np.arange(12) / 12
    src = np.stack([0.2 * np.cos(a), 0.2 * np.sin(a), np.full(12, 0.70)], 1)
    v = src - [0.0, 0.0, PLAIN_TH]
    r2 = np.sum(v * v, 1)
    E = np.sum(d["power"] / 12 * (v[:, 2] / np.sqrt(r2)) / r2) + d["ambient"]
    lum = np.dot([0.299, 0.587, 0.114], [0.62, 0.50, 0.36])  # make_scene's default albedo
    expect = lum * E
    assert 0.6 < expect < 0.7  # a block top at the bin floor: 60-70 % of full scale
    # the mean over the top: +- 0.3 % of irradiance across it, shot noise averages out
    assert abs(images[0, 0][top].mean() - 255 * expect) < 2.0


def test_diffuse_single_block_does_not_saturate(diffuse):
    scenes, images, masks, faces = diffuse
    for i in (0, 1):  # the plain block and a wooden one near the bin centre, both cameras
        assert images[i].max() < 250
    k_face = int(top_face(scenes[1])[0])
    top = (masks[1, 0] == 1) & (faces[1, 0] == k_face)
    assert top.sum() > 300
    assert 0.55 < images[1, 0][top].mean() / 255 < 0.72


def test_diffuse_topmost_block_is_the_brightest_top(diffuse):
    scenes, images, masks, faces = diffuse
    wins = 0
    for s, im, m, face in zip(scenes[2:], images[2:, 0], masks[2:, 0], faces[2:, 0], strict=True):
        im = im.astype(float)
        tf = np.asarray(top_face(s))
        k = int(topmost(s))
        tops = [(m == j + 1) & (face == tf[j]) for j in range(s.n_slots)]
        assert tops[k].sum() > 30
        rest = np.concatenate([im[tops[j]] for j in range(s.n_slots) if j != k])
        # brighter by a margin (5 %): a saturated image's near-ties do not count
        wins += im[tops[k]].mean() > 1.05 * rest.mean()
    assert wins >= 4
    assert np.mean(images[2:] == 255) < 1e-4  # and the piles do not saturate either
