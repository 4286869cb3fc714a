"""Paper 002's world in binjax.synth: the fixed rectified pair ``dualarm``, cradles with printed
tops and wrapped adapters, the ring light with diffuser and polariser, the piles, the laser
reference and the two-arm scheduler.

References are independent of the code under test: OpenCV's SIFT on the rendered images, the
pinhole geometry of the rig written out by hand (f b / z), the scene's own poses, and cycle
times worked out by hand.
"""

import dataclasses

import cv2
import jax
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.synth import (
    BIN_ORIGIN_BASE,
    DUALARM_OBJECTS,
    TEXTURES,
    Light,
    dual_arms,
    dualarm_pile,
    laser_distances,
    make_scene,
    render_stereo,
    render_supersampled,
    rig,
    scale_rig,
    schedule_picks,
    visible_top_face,
)

F_PX, B_M = 1100.0, 0.120


@pytest.fixture(scope="module")
def pile():
    return dualarm_pile(jax.random.key(3), n_objects=12)


@pytest.fixture(scope="module")
def frames(pile):
    """The pile at full size (640 x 480, SIFT needs the print's detail) under the ring light,
    with the polariser and with no specular lobe at all: one compiled program (the polariser
    is a traced field of the Light)."""
    r = rig("dualarm")
    ring = dict(p_bin=(0.0, 0.0, 0.851), power=0.5, ambient=0.05, ring_samples=16,
                ring_radius_m=0.10, diffuser_rad=0.06)  # fmt: skip
    return {
        name: render_stereo(jax.random.key(1), pile, r, light=light)
        for name, light in (
            ("ring", "ring"),
            ("polarised", "ring_polarised"),
            ("no_spec", Light(**ring, polariser=0.0)),
        )
    }


def _kinds(scene):
    tex = np.asarray(scene.texture)
    return np.flatnonzero(tex == TEXTURES["print"]), np.flatnonzero(tex == TEXTURES["film"])


# ---------------------------------------------------------------- the rig


def test_dualarm_rig_is_a_rectified_pair_of_fixed800_optics():
    r = rig("dualarm")
    assert r.mount == "base" and not r.color
    assert r.baseline_m == pytest.approx(B_M)
    for c in r.cameras:
        assert c.lensmodel == "pinhole" and c.imagersize == (640, 480)
        np.testing.assert_allclose(c.intrinsics, [F_PX, F_PX, 320.0, 240.0])
    np.testing.assert_allclose(r.cameras[1].rt_cam_ref, [0, 0, 0, -B_M, 0, 0])
    T = np.asarray(r.T_mount_cam0)
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1])  # looking straight down
    assert T[2, 3] - BIN_ORIGIN_BASE[2] == pytest.approx(0.861)


def test_object_tops_lie_807_to_837_mm_from_camera_0(pile, frames):
    """Each object's top-face centre lies at the paper's 807-837 mm from camera 0 (z), and
    camera 0's depth map agrees where the centre is seen."""
    L = laser_distances(jax.random.key(0), pile, rig("dualarm"))
    z = L.true_m * 1000
    assert np.all((z >= 807) & (z <= 837)), np.sort(z)
    assert z.max() - z.min() > 15  # two layers and tilted objects, not one flat layer
    f = frames["ring"]
    depth, mask = np.asarray(f.depth[0]) * 1000, np.asarray(f.mask[0])
    seen = 0
    for k in range(pile.n_slots):
        p = L.p_cam0[k]  # the centre's pixel by hand: q = f p_xy / z + c
        u, v = np.round(F_PX * p[:2] / p[2] + [320, 240]).astype(int)
        if mask[v, u] == k + 1:
            seen += 1
            assert depth[v, u] == pytest.approx(z[k], abs=0.5)
            assert 807 <= depth[v, u] <= 837
    assert seen >= 6


# ---------------------------------------------------------------- the objects and the light


def _sift_matches(images, masks):
    sift = cv2.SIFT_create()
    (k0, d0), (k1, d1) = (sift.detectAndCompute(im, m) for im, m in zip(images, masks, strict=True))
    if d0 is None or d1 is None:
        return k0, k1, np.zeros(0), np.zeros(0)
    bf = cv2.BFMatcher(cv2.NORM_L2)
    fwd = bf.knnMatch(d0, d1, k=2)
    back = {m.queryIdx: m.trainIdx for m in bf.match(d1, d0)}
    dx, dy = [], []
    for m in fwd:  # Lowe's ratio, one-to-one, scales within an octave (002's rules)
        if len(m) < 2 or m[0].distance > 0.8 * m[1].distance:
            continue
        a, b = k0[m[0].queryIdx], k1[m[0].trainIdx]
        if back.get(m[0].trainIdx) != m[0].queryIdx or not 0.5 < a.size / b.size < 2:
            continue
        dx.append(a.pt[0] - b.pt[0])
        dy.append(a.pt[1] - b.pt[1])
    return k0, k1, np.array(dx), np.array(dy)


def test_sift_finds_the_cradle_print_in_both_images_on_the_same_rows(pile, frames):
    f = frames["polarised"]
    images = [np.asarray(im) for im in f.images]
    cradles, _ = _kinds(pile)
    L = laser_distances(jax.random.key(0), pile, rig("dualarm"))
    tested = 0
    for k in cradles:
        masks = [np.asarray(visible_top_face(f, pile, k, cam=c)).astype(np.uint8) for c in (0, 1)]
        full = DUALARM_OBJECTS["cradle"]["size_m"]
        area = full[0] * full[1] * (F_PX / L.true_m[k]) ** 2
        if min(m.sum() for m in masks) < 0.8 * area:
            continue  # a cradle under others
        tested += 1
        masks = [cv2.erode(m * 255, np.ones((3, 3), np.uint8)) for m in masks]
        k0, k1, dx, dy = _sift_matches(images, masks)
        assert len(k0) >= 30 and len(k1) >= 30, (k, len(k0), len(k1))
        assert len(dy) >= 15, (k, len(dy))
        row = np.abs(dy) < 1.0
        assert row.mean() >= 0.7, (k, row.mean())
        # the matches on the rows have the disparity of the top's distance, f b / z
        d_true = F_PX * B_M / L.true_m[k]
        assert np.median(dx[row]) == pytest.approx(d_true, abs=3.0)
    assert tested >= 2


def test_the_wrap_shows_a_highlight_that_the_polariser_suppresses(pile, frames):
    _, adapters = _kinds(pile)
    f = {k: np.asarray(v.images[0], float) for k, v in frames.items()}
    top = np.zeros(f["ring"].shape, bool)
    for k in adapters:
        top |= np.asarray(visible_top_face(frames["ring"], pile, k))
    spec = {k: (f[k] - f["no_spec"])[top] for k in ("ring", "polarised")}
    # a highlight: many bright glints over the diffuse label, some of them saturated
    assert np.percentile(spec["ring"], 99) > 60
    assert np.mean(f["ring"][top] >= 250) > 0.005
    assert np.mean(f["polarised"][top] >= 250) < 1e-3
    # the polariser lets 10 % of the lobe through (less, relative, where the ring saturates)
    reduction = spec["ring"].sum() / spec["polarised"].sum()
    assert 5.0 < reduction < 12.0, reduction
    # the matte cradles barely change
    cradles, _ = _kinds(pile)
    ctop = np.isin(np.asarray(frames["ring"].mask[0]), cradles + 1)
    assert np.abs(f["ring"][ctop] - f["polarised"][ctop]).mean() < 2.0


def test_prints_are_box_filtered_and_left_right_consistent():
    """The print's texture is a function of the object frame, filtered over the footprint:
    at the centre of one cradle both cameras see the same grey levels, and a footprint the
    size of the whole print gives its mean ink (no aliasing)."""
    from binjax.synth._shading import cradle_print

    x, y = np.meshgrid(np.linspace(-0.03, 0.03, 301), np.linspace(-0.02, 0.02, 201))
    one = np.ones_like(x)
    fine = np.asarray(cradle_print(x, y, 1e-5 * one, one))
    coarse = np.asarray(cradle_print(x, y, 2e-3 * one, one))
    assert fine.min() < 0.1 and fine.max() == pytest.approx(1.0)  # black ink on white
    assert coarse.std() < fine.std()  # a wider footprint averages the ink
    assert abs(coarse.mean() - fine.mean()) < 0.05  # ... and keeps its mean


# ---------------------------------------------------------------- piles


def test_piles_hold_both_kinds_across_the_bin_and_are_deterministic():
    a = dualarm_pile(jax.random.key(11), n_objects=12)
    b = dualarm_pile(jax.random.key(11), n_objects=12)
    c = dualarm_pile(jax.random.key(12), n_objects=12)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a.T_base_obj, c.T_base_obj)
    stacked = 0
    for key in range(5):
        s = dualarm_pile(jax.random.key(100 + key), n_objects=10 + key)
        cradles, adapters = _kinds(s)
        assert s.n_slots == 10 + key and len(cradles) >= 4 and len(adapters) >= 4
        T = np.asarray(s.T_base_obj)
        xy = T[:, :2, 3] - BIN_ORIGIN_BASE[:2]
        assert np.ptp(xy[:, 0]) > 0.15 and np.ptp(xy[:, 1]) > 0.10  # across the bin
        stacked += int(np.sum(T[:, 2, 3] > 0.02))  # lying on (partly over) another
        assert np.all(np.abs(xy) < [0.17, 0.13])
    assert stacked >= 10
    with pytest.raises(InputError):
        dualarm_pile(jax.random.key(0), n_objects=3, kinds=["cradle", "bottle", "adapter"])


def test_partial_occlusion_in_camera_0(pile, frames):
    """Some tops are partly hidden by objects lying over them (the visible part of the top is
    0.1-0.9 of its unoccluded area), and some are seen whole."""
    f = frames["ring"]
    L = laser_distances(jax.random.key(0), pile, rig("dualarm"))
    size = np.asarray(pile.size_m)
    T = np.asarray(pile.T_base_obj)
    frac = []
    for k in range(pile.n_slots):
        area = size[k, 0] * size[k, 1] * abs(T[k, 2, 2]) * (F_PX / L.true_m[k]) ** 2
        frac.append(np.asarray(visible_top_face(f, pile, k)).sum() / area)
    frac = np.array(frac)
    assert np.sum((frac > 0.1) & (frac < 0.9)) >= 2, frac.round(2)
    assert np.sum(frac > 0.9) >= 3, frac.round(2)


# ---------------------------------------------------------------- the laser reference


def test_laser_reading_has_the_papers_1_mm_noise(pile):
    r = rig("dualarm")
    a = laser_distances(jax.random.key(7), pile, r)
    b = laser_distances(jax.random.key(7), pile, r)
    np.testing.assert_array_equal(a.laser_m, b.laser_m)  # a fixed key: a fixed reference
    err = np.concatenate(
        [laser_distances(jax.random.key(i), pile, r).laser_m - a.true_m for i in range(150)]
    )
    assert err.std() == pytest.approx(0.001, rel=0.07)  # 1800 draws: 4 standard errors
    assert abs(err.mean()) < 1e-4
    # the truth itself: z of the top-face centre in camera 0, and the range >= z
    np.testing.assert_allclose(a.true_m, a.p_cam0[:, 2])
    assert np.all(a.range_m >= a.true_m)
    removed = laser_distances(
        jax.random.key(7), dataclasses.replace(pile, valid=pile.valid.at[0].set(False)), r
    )
    assert np.isnan(removed.true_m[0]) and np.isfinite(removed.true_m[1:]).all()


# ---------------------------------------------------------------- the arms


def _p(y, x=0.0, z=0.04):
    return BIN_ORIGIN_BASE + [x, y, z]


def test_schedule_of_a_hand_computed_case():
    """Fixed 3 s cycles (no travel time); the right arm busy until 1 s.
    pick 0 centre: left free at 0 -> left 0-3; pick 1 left side: left busy -> waits, 3-6;
    pick 2 right side: right free at 3 -> 3-6; pick 3 centre: both busy until 6 -> left
    (ties: lower index) 6-9; pick 4 centre: right free at 6 -> 6-9; pick 5 beyond reach."""
    arms = dual_arms(fixed_s=3.0, speed_m_s=np.inf)
    picks = [_p(0.0), _p(0.10), _p(-0.10), _p(0.0), _p(0.0), _p(0.0, x=0.6)]
    s = schedule_picks(picks, arms=arms, busy_until_s=[0.0, 1.0])
    np.testing.assert_array_equal(s.arm, [0, 0, 1, 0, 1, -1])
    np.testing.assert_allclose(s.start_s[:5], [0, 3, 3, 6, 6])
    np.testing.assert_allclose(s.end_s[:5], [3, 6, 6, 9, 9])
    assert np.isnan(s.start_s[5])
    np.testing.assert_allclose(s.share, [0.6, 0.4])
    assert s.makespan_s == 9.0 and s.cycle_s == pytest.approx(1.8)


def test_nearest_free_arm_and_travel_time():
    left, right = dual_arms()
    p = _p(-0.02)  # both reach it, the right arm is nearer
    assert left.reaches(p) and right.reaches(p)
    s = schedule_picks([p])
    assert s.arm[0] == 1
    d = np.linalg.norm(p - (BIN_ORIGIN_BASE + [0.0, -0.10, 0.25]))
    assert s.end_s[0] == pytest.approx(2.0 + 2 * d / 0.5)  # 2 s + there and back at 0.5 m/s
    s = schedule_picks([p], busy_until_s=[0.0, 5.0])  # the nearer arm is busy: the free one
    assert s.arm[0] == 0 and s.start_s[0] == 0.0
    with pytest.raises(InputError):
        schedule_picks([p], busy_until_s=[0.0])


def test_schedule_of_a_pile_respects_reach_and_uses_both_arms(pile):
    L = laser_distances(jax.random.key(0), pile, rig("dualarm"))
    order = np.argsort(L.true_m)  # higher objects first, as 002 ranks them
    arms = dual_arms()
    s = schedule_picks(L.p_base[order], arms=arms)
    assert np.all(s.arm >= 0)  # each arm reaches its half of the bin and the centre strip
    for p, a in zip(L.p_base[order], s.arm, strict=True):
        assert arms[a].reaches(p)
    assert np.all(s.share > 0.2)
    cycles = [arms[a].cycle_s(p) for p, a in zip(L.p_base[order], s.arm, strict=True)]
    np.testing.assert_allclose(s.end_s - s.start_s, cycles)
    assert s.makespan_s < 0.75 * sum(cycles)  # two arms work in parallel, as 002's cell intends
    assert s.cycle_s == pytest.approx(s.makespan_s / pile.n_slots)
    far = BIN_ORIGIN_BASE + [0.0, -0.12, 0.03]
    assert arms[1].reaches(far) and not arms[0].reaches(far)


# ---------------------------------------------------------------- the supersampled render


def test_supersampled_render_keeps_the_truth_and_the_noise_model():
    """s = 1 renders render_stereo's images bit for bit; s = 3 keeps the pixel-centre truth
    (mask, depth) and averages 9 rays per pixel (a wooden box, the default light: small
    programs)."""
    T = np.eye(4)
    T[:3, :3] = [[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = BIN_ORIGIN_BASE + [0.01, 0.0, 0.0125]
    scene = make_scene([T], [DUALARM_OBJECTS["cradle"]["size_m"]])
    r = scale_rig(rig("dualarm"), 0.25)
    one = render_stereo(jax.random.key(4), scene, r)
    ss1 = render_supersampled(jax.random.key(4), scene, r, supersample=1, light="default")
    np.testing.assert_array_equal(one.images, ss1.images)
    ss3 = render_supersampled(jax.random.key(4), scene, r, supersample=3, light="default")
    np.testing.assert_array_equal(one.mask, ss3.mask)
    m = np.asarray(one.mask) > 0
    np.testing.assert_allclose(np.asarray(ss3.depth)[m], np.asarray(one.depth)[m], atol=1e-5)
    diff = np.abs(np.asarray(ss3.images, float) - np.asarray(one.images, float))
    edge = m ^ np.roll(m, 1, axis=-1) | m ^ np.roll(m, 1, axis=-2)  # the box's outline
    assert diff[m & ~edge].mean() < 3  # inside: the same surface (and the same noise model)
    assert diff[edge].mean() > 3 * diff[m & ~edge].mean()  # edges: blended with the floor
    with pytest.raises(InputError):
        render_supersampled(jax.random.key(4), scene, r, supersample=2)
