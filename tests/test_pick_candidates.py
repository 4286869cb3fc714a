"""Paper 002's pick selection in binjax.pick: candidates from drawn rectangles, corner rays
meeting a known plane, eq. 2-3's cost and its weight fit, and the suction rule for tilted
faces. Every truth is synthetic (rectangles drawn with cv2.fillPoly from known corners,
points projected with binjax.camera.project, success functions with a known optimum, boxes
with analytic faces), never a value the code under test produced."""

import math

import cv2
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax import base
from binjax.camera import CameraModel, project
from binjax.errors import InputError
from binjax.pick import (
    CUP_MAX_TILT_RAD,
    CandidateOptions,
    cost_terms,
    face_from_corners,
    find_candidates,
    find_candidates_depth,
    fit_cost_weights,
    judge_pick,
    judge_suction,
    order_corners,
    pick_costs,
    pick_success_fn,
    select_pick,
)

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

H, W = 480, 640
SS = 8  # supersampling of the drawings: fillPoly at 8x, then area-averaged to 1x
DIST = np.array([-0.2, 0.05, 1e-3, -5e-4, 0.01])
CAM = CameraModel("opencv5", np.r_[800.0, 805.0, 321.0, 239.0, DIST], (W, H))
PINHOLE = CameraModel("pinhole", [800.0, 800.0, 319.5, 239.5], (W, H))
FACE = jax.jit(face_from_corners)  # eager only where jit is compared with it
FACES_V = jax.jit(jax.vmap(face_from_corners, in_axes=(0, 0, None, None)))


def _rect_corners(c, long_px, short_px, theta):
    u = np.array([np.cos(theta), np.sin(theta)])
    v = np.array([-u[1], u[0]])
    half = 0.5 * np.array([[-long_px, -short_px], [long_px, -short_px], [long_px, short_px],
                           [-long_px, short_px]])  # fmt: skip
    return np.asarray(c, float) + half @ np.stack([u, v])


def _draw(polys, levels, *, background=40, noise=3.0, seed=0):
    """Area-coverage rendering of filled polygons (pixel-centre convention): cv2.fillPoly on
    an 8x grid (1x pixel x spans [x - 0.5, x + 0.5], i.e. 8x coordinate 8 (x + 0.5) - 0.5),
    averaged down with INTER_AREA, plus Gaussian noise."""
    hi = np.full((H * SS, W * SS), background, np.uint8)
    for poly, level in zip(polys, levels, strict=True):
        P = SS * (np.asarray(poly, float) + 0.5) - 0.5
        cv2.fillPoly(hi, [np.round(P * 16).astype(np.int32)], int(level), shift=4)
    img = cv2.resize(hi, (W, H), interpolation=cv2.INTER_AREA).astype(float)
    img += np.random.default_rng(seed).normal(0.0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _scene(seed):
    rng = np.random.default_rng(seed)
    rects = []
    for c in [(140, 120), (450, 130), (160, 360), (470, 370)]:
        rects.append(
            _rect_corners(c, rng.uniform(80, 140), rng.uniform(40, 70), rng.uniform(-np.pi, np.pi))
        )
    disc = [(320 + 35 * np.cos(a), 250 + 35 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 90)]
    tri = [(560, 215), (625, 215), (590, 290)]
    ell = [(310 + 50 * np.cos(a), 60 + 22 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 90)]
    L = [(290, 400), (380, 400), (380, 420), (310, 420), (310, 465), (290, 465)]
    blobs = [np.array(b, float) for b in (disc, tri, ell, L)]
    levels = list(rng.integers(150, 230, 4)) + [200, 210, 190, 205]
    return _draw(rects + blobs, levels, seed=seed), [order_corners(r) for r in rects], blobs


# ---------------------------------------------------------------- candidates (numpy + OpenCV)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_candidates_recover_drawn_rectangles_and_drop_other_blobs(seed):
    img, truths, blobs = _scene(seed)
    cands = find_candidates(img)
    assert len(cands) == len(truths)
    for t in truths:
        err = [np.linalg.norm(c.corners_px - t, axis=1).max() for c in cands]
        c = cands[int(np.argmin(err))]
        assert min(err) < 1.0, (seed, min(err))
        assert c.rectangularity >= 0.85 and c.mask[tuple(np.round(t.mean(0)[::-1]).astype(int))]
        sides = np.linalg.norm(np.roll(t, -1, 0) - t, axis=1)
        np.testing.assert_allclose(c.size_px, [sides[0], sides[1]], atol=1.0)
        np.testing.assert_allclose(c.center_px, t.mean(0), atol=0.5)
        e = t[1] - t[0]
        assert abs(c.angle_rad - math.atan2(e[1], e[0])) < 0.02
    for b in blobs:  # no candidate sits on a disc, triangle, ellipse or L
        assert all(np.linalg.norm(c.center_px - b.mean(0)) > 20 for c in cands)


def test_candidates_survive_a_bad_global_threshold():
    # one fixed level far from the objects' mid-level: the local re-threshold and the
    # sub-pixel edge fit keep the corners; without them the rectangle follows the level
    img, truths, _ = _scene(4)
    worst = {}
    for refine in (True, False):
        opts = CandidateOptions(levels=(60.0,), offsets=(0.0,), refine=refine)
        cands = find_candidates(img, options=opts)
        assert len(cands) == 4
        worst[refine] = max(
            min(np.linalg.norm(c.corners_px - t, axis=1).max() for c in cands) for t in truths
        )
    assert worst[True] < 0.5 and worst[True] < worst[False]


def test_dark_objects_on_a_bright_background():
    img, truths, _ = _scene(1)
    cands = find_candidates(255 - img, options=CandidateOptions(polarity="dark"))
    assert len(cands) == len(truths)
    for t in truths:
        assert min(np.linalg.norm(c.corners_px - t, axis=1).max() for c in cands) < 1.0


def test_depth_candidates_split_touching_faces_of_one_brightness():
    """Two touching 120 x 80 px faces of one brightness, one 25 mm above the other (about 5 px
    more disparity): no gray level separates them, the height layers do. The upper face's
    corners (drawn with known corners) come back within 1 px; a lone face on a flat floor
    too; nothing valid gives nothing; bad options are one error."""
    d = np.full((H, W), 150.0)  # the bin floor
    lower = np.array([[250, 200], [370, 200], [370, 280], [250, 280]], np.int32)
    upper = np.array([[330, 230], [450, 230], [450, 310], [330, 310]], np.int32)
    cv2.fillPoly(d, [lower], 155.0)
    cv2.fillPoly(d, [upper], 160.0)
    gray = np.full((H, W), 20, np.uint8)
    cv2.fillPoly(gray, [lower, upper], 200)
    assert len(find_candidates(gray)) == 0  # one blob, not a rectangle: the gray path fails
    got = find_candidates_depth(d, layer_px=2.5, n_layers=1)
    assert len(got) == 1
    c = got[0].corners_px
    want = order_corners(upper.astype(float) + [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    assert np.max(np.abs(c - want)) <= 1.0, (c, want)
    # with more layers the lower face appears as well (its region reaches under the upper one)
    assert len(find_candidates_depth(d, layer_px=2.5, n_layers=3)) >= 1
    assert find_candidates_depth(np.full((H, W), np.nan), layer_px=2.0) == []
    with pytest.raises(InputError, match="layer_px"):
        find_candidates_depth(d, layer_px=0.0)
    with pytest.raises(InputError, match="disparity"):
        find_candidates_depth(d[0], layer_px=1.0)


def test_depth_layers_of_one_height_split_faces_far_below_a_near_rim():
    """A bin's rim in view: ragged strips 0.25 m from the camera (fb = 36.5 px m: the Hema
    rig), faces of two blocks 25 mm apart at 0.405 / 0.43 m. Steps of one disparity sized
    at the rim (12 mm there) are 30 mm at the blocks' distance: three of them end above the
    blocks and none splits them. ``depth_levels_px`` steps 12 mm of depth at every distance
    and finds the upper face alone (corners within 1 px)."""
    from binjax.vision import LocateOptions
    from binjax.vision._locate import depth_levels_px

    fb = 36.5
    d = np.full((H, W), np.nan)
    zigzag = np.array([[40 + 40 * i, 20 + 12 * (i % 2)] for i in range(15)], np.int32)
    for dy in (0, 420):  # the rim's near and far edges: ragged strips, never candidates
        cv2.polylines(d, [zigzag + [0, dy]], False, fb / 0.25, 6)
    lower = np.array([[250, 200], [370, 200], [370, 280], [250, 280]], np.int32)
    upper = np.array([[330, 230], [450, 230], [450, 310], [330, 310]], np.int32)
    cv2.fillPoly(d, [lower], fb / 0.43)
    cv2.fillPoly(d, [upper], fb / 0.405)
    opt = LocateOptions(depth_range_m=(0.24, 0.46), layer_m=0.012)
    valid = d[np.isfinite(d)]
    d_top = np.percentile(valid, 99.5)
    old = find_candidates_depth(d, layer_px=d_top * d_top * opt.layer_m / fb, n_layers=3)
    assert old == []
    levels = depth_levels_px(valid, fb, opt)
    z = fb / levels  # depths of the levels: 12 mm apart from the rim to the far end
    np.testing.assert_allclose(np.diff(z), 0.012, rtol=1e-12)
    assert z[0] == pytest.approx(0.25 + 0.012) and z[-1] <= 0.46 < z[-1] + 0.012
    got = find_candidates_depth(d, levels_px=levels)
    want = order_corners(upper.astype(float) + [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    best = min(got, key=lambda c: np.abs(c.corners_px - want).max())
    assert np.abs(best.corners_px - want).max() <= 1.0
    assert all(c.size_px[0] < 200 for c in got)  # faces only, never the rim
    with pytest.raises(InputError, match="one"):
        find_candidates_depth(d, layer_px=2.0, levels_px=levels)
    with pytest.raises(InputError, match="one"):
        find_candidates_depth(d)
    with pytest.raises(InputError, match="finite"):
        find_candidates_depth(d, levels_px=[np.nan])


def test_order_corners_is_one_order_for_any_start_and_orientation():
    t = _rect_corners((200, 100), 120, 50, 0.3)  # landscape: TL, TR, BR, BL
    ref = order_corners(t)
    np.testing.assert_allclose(ref, t)
    for k in range(4):
        np.testing.assert_allclose(order_corners(np.roll(t, k, 0)), ref)
        np.testing.assert_allclose(order_corners(np.roll(t[::-1], k, 0)), ref)
    up = order_corners(_rect_corners((50, 50), 40, 10, np.pi / 2))  # upright: 0 -> 1 points up
    assert up[1, 1] < up[0, 1] and abs(up[1, 0] - up[0, 0]) < 1e-9
    x, y = ref[:, 0], ref[:, 1]
    assert np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0  # clockwise on screen
    with pytest.raises(InputError):
        order_corners(np.full((4, 2), np.nan))


def test_candidates_bad_input_and_empty_images():
    assert find_candidates(np.full((H, W), 90, np.uint8)) == []
    noise = np.random.default_rng(3).integers(0, 256, (120, 160)).astype(np.uint8)
    assert find_candidates(noise) == []
    for bad in (np.zeros((4, 4), np.float32), np.zeros((4, 4, 3), np.uint8),
                np.zeros((0, 5), np.uint8), [[1, 2]]):  # fmt: skip
        with pytest.raises(InputError, match="uint8"):
            find_candidates(bad)
    with pytest.raises(InputError):
        find_candidates(np.zeros((8, 8), np.uint8), options=CandidateOptions(levels=("max",)))


# ---------------------------------------------------------------- the face in 3-D (JAX)


def _T_base_cam():
    R, _ = cv2.Rodrigues(np.array([np.pi - 0.1, 0.05, 0.2]))  # looking down, slightly tilted
    return base.T_from_Rt(R, [0.5, 0.1, 1.2])


def _face_truth(tilt_axis, tilt_deg, *, centre=(0.03, -0.02, 0.8), long_m=0.12, short_m=0.07):
    """A rectangle of known corners on a tilted plane in camera 0's frame; its plane (n, d)."""
    axis = np.asarray(tilt_axis, float) / np.linalg.norm(tilt_axis)
    R, _ = cv2.Rodrigues(np.deg2rad(tilt_deg) * axis)
    ex, ey = R[:, 0], R[:, 1]  # face axes; normal R[:, 2] (camera z: away from the camera)
    c = np.asarray(centre)
    P = np.array([c + sx * 0.5 * long_m * ex + sy * 0.5 * short_m * ey
                  for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))])  # fmt: skip
    n = R[:, 2] * 3.0  # not unit, and pointing away from the camera
    return P, np.r_[n, -n @ c]


FACES = [((1, 0, 0), 0.0), ((1, 0, 0), 25.0), ((0, 1, 0), -35.0), ((1, 1, 0), 40.0)]


@pytest.mark.parametrize("axis, deg", FACES)
def test_corner_rays_meet_the_plane_in_the_face_corners(axis, deg):
    P_cam, plane = _face_truth(axis, deg)
    q = np.asarray(project(jnp.asarray(P_cam), CAM.intrinsics, lensmodel=CAM.lensmodel))
    T = _T_base_cam()
    face = FACE(q, plane, CAM, T)
    assert bool(face.ok)
    np.testing.assert_allclose(np.asarray(face.corners_cam), P_cam, atol=1e-9)
    P_base = base.transform_points(T, P_cam)
    np.testing.assert_allclose(np.asarray(face.corners_base), P_base, atol=1e-9)
    np.testing.assert_allclose(np.asarray(face.p_base), P_base.mean(0), atol=1e-9)
    np.testing.assert_allclose(np.asarray(face.sides_m), [0.12, 0.07], atol=1e-9)
    # the normal points from the face to the camera; tool z into the face
    n_base = np.asarray(face.normal_base)
    to_cam = T[:3, 3] - P_base.mean(0)
    assert n_base @ to_cam > 0 and abs(np.linalg.norm(n_base) - 1) < 1e-12
    n_true = T[:3, :3] @ (-plane[:3] / np.linalg.norm(plane[:3]))
    np.testing.assert_allclose(n_base, n_true, atol=1e-9)
    Tp, Tc = np.asarray(face.T_base_pick), np.asarray(face.T_base_corner)
    e = (P_base[1] - P_base[0]) / 0.12  # corner 0 -> 1 is the long edge
    np.testing.assert_allclose(Tp[:3, 0], e, atol=1e-9)
    np.testing.assert_allclose(Tp[:3, 2], -n_true, atol=1e-9)
    np.testing.assert_allclose(Tp[:3, 1], np.cross(Tp[:3, 2], Tp[:3, 0]), atol=1e-12)
    np.testing.assert_allclose(Tc[:3, :3], Tp[:3, :3], atol=0)
    np.testing.assert_allclose(Tc[:3, 3], P_base[0], atol=1e-9)
    # the same pose as the runtime's numpy twin of pick_pose, at the yaw of the horizontal
    # direction whose projection onto the face is the long edge
    z = -n_true
    h = e - (e[2] / z[2]) * z
    T_twin = base.tool_pose(P_base.mean(0), math.atan2(h[1], h[0]), normal_base=n_true)
    np.testing.assert_allclose(Tp, T_twin, atol=1e-9)
    # a shorter 0 -> 1 edge: x follows the longer edge 0 -> 3 (corners P3, P0, P1, P2)
    f2 = FACE(np.roll(q, 1, axis=0), plane, CAM, T)
    np.testing.assert_allclose(np.asarray(f2.T_base_pick)[:3, 0], e, atol=1e-9)
    np.testing.assert_allclose(np.asarray(f2.T_base_corner)[:3, 3], P_base[3], atol=1e-9)
    np.testing.assert_allclose(np.asarray(f2.sides_m), [0.12, 0.07], atol=1e-9)


def test_face_jit_eager_and_vmap_loop_agree():
    qs, planes = [], []
    for axis, deg in FACES:
        P_cam, plane = _face_truth(axis, deg)
        qs.append(np.asarray(project(jnp.asarray(P_cam), CAM.intrinsics, lensmodel="opencv5")))
        planes.append(plane)
    qs, planes, T = np.stack(qs), np.stack(planes), _T_base_cam()
    batched = FACES_V(qs, planes, CAM, T)  # jit(vmap) against a loop of jit
    for i in range(len(FACES)):
        one = FACE(qs[i], planes[i], CAM, T)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(batched), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b)[i], atol=1e-12)
    eager = face_from_corners(qs[3], planes[3], CAM, T)  # jit against eager
    for a, b in zip(jax.tree.leaves(eager), jax.tree.leaves(FACE(qs[3], planes[3], CAM, T)),
                    strict=True):  # fmt: skip
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-12)


def test_face_degenerate_input_is_flagged_and_finite():
    P_cam, plane = _face_truth((1, 0, 0), 10.0)
    q = np.asarray(project(jnp.asarray(P_cam), CAM.intrinsics, lensmodel="opencv5"))
    T = _T_base_cam()
    q_nan = q.copy()
    q_nan[2, 1] = np.nan
    T_nan = T.copy()
    T_nan[0, 3] = np.nan
    cases = {
        "plane from nothing": (q, np.zeros(4), T),
        "plane nan": (q, np.full(4, np.nan), T),
        "plane through the camera": (q, np.r_[plane[:3], 0.0], T),
        "plane behind the camera": (q, np.r_[plane[:3], -plane[3]], T),
        "nan corner": (q_nan, plane, T),
        "nan transform": (q, plane, T_nan),
        "all corners one pixel": (np.repeat(q[:1], 4, 0), plane, T),
    }
    cases = {k: (*v, CAM) for k, v in cases.items()}
    # pinhole rays through the central column lie in the plane x = 1's direction
    column = np.array([[319.5, 100.0], [319.5, 200.0], [319.5, 300.0], [319.5, 400.0]])
    cases["rays parallel to the plane"] = (column, np.array([1.0, 0.0, 0.0, -1.0]), T, PINHOLE)
    bad_cam = CameraModel("pinhole", [np.nan, 800.0, 319.5, 239.5], (W, H))
    cases["nan intrinsics"] = (q, plane, T, bad_cam)
    for name, (qq, pl, TT, cam) in cases.items():
        face = FACE(qq, pl, cam, TT)
        assert not bool(face.ok), name
        assert all(np.all(np.isfinite(np.asarray(x))) for x in jax.tree.leaves(face)), name
    with pytest.raises(InputError, match="corners_px"):
        face_from_corners(q[:3], plane, CAM, T)
    with pytest.raises(InputError, match="plane_cam"):
        face_from_corners(q, plane[:3], CAM, T)
    with pytest.raises(InputError, match="4x4"):
        face_from_corners(q, plane, CAM, np.eye(3))


def test_drawn_face_to_pick_end_to_end():
    # a box top face parallel to the image plane: its image is an exact rectangle; drawn,
    # found, its corners met with the (known) plane: the pick point within 0.5 mm, picked
    T = base.T_from_Rt(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])  # camera 1 m up, down
    box_T = base.T_from_Rt(cv2.Rodrigues(np.array([0.0, 0.0, 0.4]))[0], [0.02, -0.01, 0.15])
    size = np.array([0.16, 0.09, 0.3])
    top = np.array([[sx * 0.08, sy * 0.045, 0.15] for sx, sy in ((-1, -1), (1, -1), (1, 1),
                                                                 (-1, 1))])  # fmt: skip
    P_base = base.transform_points(box_T, top)
    P_cam = base.transform_points(base.invert_T(T), P_base)
    q = np.asarray(project(jnp.asarray(P_cam), PINHOLE.intrinsics, lensmodel="pinhole"))
    img = _draw([q], [200], seed=5)
    (cand,) = find_candidates(img)
    n_cam = np.array([0.0, 0.0, 1.0])
    plane = np.r_[n_cam, -P_cam[0, 2]]
    face = FACE(cand.corners_px, plane, PINHOLE, T)
    assert bool(face.ok)
    np.testing.assert_allclose(np.asarray(face.p_base), P_base.mean(0), atol=5e-4)
    np.testing.assert_allclose(np.sort(np.asarray(face.sides_m)), [0.09, 0.16], atol=1e-3)
    outcome, k, dz, tilt = judge_suction(box_T[None], size[None], np.asarray(face.T_base_pick))
    assert (outcome, k) == ("picked", 0) and abs(dz) < 5e-4 and tilt < 1e-6


# ---------------------------------------------------------------- eq. 2-3 and the weights


def _faces_for_cost():
    # four faces: 0 nearest (but tilted), 1 flat, 2 of the expected size, 3 unusable
    T = base.T_from_Rt(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1.0])
    specs = [((0.0, 0.0, 0.5), 40.0, 0.12), ((0.05, 0, 0.8), 0.0, 0.06),
             ((-0.05, 0, 0.7), 20.0, 0.10), ((0.0, 0.05, 0.6), 0.0, 0.10)]  # fmt: skip
    qs, planes = [], []
    for centre, deg, long_m in specs:
        P, plane = _face_truth((1, 0, 0), deg, centre=centre, long_m=long_m, short_m=0.06)
        qs.append(np.asarray(project(jnp.asarray(P), PINHOLE.intrinsics, lensmodel="pinhole")))
        planes.append(plane)
    planes[3] = np.zeros(4)
    return FACES_V(np.stack(qs), np.stack(planes), PINHOLE, T)


def test_cost_terms_and_selection_follow_the_weights():
    faces = _faces_for_cost()
    assert np.asarray(faces.ok).tolist() == [True, True, True, False]
    expected = (0.10, 0.06)
    terms = np.asarray(cost_terms(faces, expected_sides_m=expected))
    assert terms.shape == (4, 3) and np.all((terms >= 0) & (terms <= 1))
    dist = np.linalg.norm([[0.0, 0.0, 0.5], [0.05, 0, 0.8], [-0.05, 0, 0.7]], axis=1)
    d_true = (dist - dist.min()) / (dist.max() - dist.min())
    np.testing.assert_allclose(terms[:3, 0], d_true, atol=1e-9)  # D_n: min-max
    np.testing.assert_allclose(terms[:3, 1], [40 / 90, 0.0, 20 / 90], atol=1e-9)  # tilt / 90
    s_true = [abs(math.log(0.12 / 0.10)), abs(math.log(0.06 / 0.10)), 0.0]
    np.testing.assert_allclose(terms[:3, 2], np.array(s_true) / (2 * math.log(2)), atol=1e-9)
    np.testing.assert_allclose(terms[3], 1.0)
    for w, best in (((1, 0, 0), 0), ((0, 1, 0), 1), ((0, 0, 1), 2), ((0.1, 0.3, 0.6), 2)):
        choice = select_pick(faces, np.asarray(w, float), expected_sides_m=expected)
        assert int(choice.index) == best, w
        costs = np.asarray(choice.costs)
        assert np.isinf(costs[3]) and np.all(np.isfinite(costs[:3]))
        np.testing.assert_allclose(costs[:3], terms[:3] @ (np.asarray(w) / np.sum(w)), atol=1e-12)
    jitted = jax.jit(lambda f, w: select_pick(f, w, distance="height"))(faces, jnp.ones(3))
    eager = select_pick(faces, np.ones(3), distance="height")
    assert int(jitted.index) == int(eager.index)
    np.testing.assert_allclose(np.asarray(jitted.costs), np.asarray(eager.costs), atol=1e-12)
    # height: the camera looks straight down from 1 m, the faces at depths 0.5, 0.8, 0.7
    np.testing.assert_allclose(np.asarray(eager.terms)[:3, 0], [0.0, 1.0, 2 / 3], atol=1e-9)


def test_selection_with_nothing_to_pick():
    faces = _faces_for_cost()
    none_ok = eqx.tree_at(lambda f: f.ok, faces, jnp.zeros(4, bool))
    choice = select_pick(none_ok, np.ones(3))
    assert int(choice.index) == -1 and np.all(np.isinf(np.asarray(choice.costs)))
    empty = jax.tree.map(lambda x: x[:0], faces)
    choice = select_pick(empty, np.ones(3))
    assert int(choice.index) == -1 and choice.costs.shape == (0,)
    for bad in ((1.0, -1.0, 0.0), (0.0, 0.0, 0.0), (np.nan, 1.0, 1.0), (1.0, 1.0)):
        with pytest.raises(InputError, match="weights"):
            pick_costs(np.zeros((4, 3)), np.asarray(bad), np.ones(4, bool))


@pytest.mark.parametrize("w_star", [(0.2, 0.5, 0.3), (0.0, 0.0, 1.0), (0.63, 0.0, 0.37)])
def test_fit_cost_weights_finds_a_known_optimum(w_star):
    w_star = np.asarray(w_star)
    A = np.array([[2.0, 0.3, 0.0], [0.3, 1.0, 0.2], [0.0, 0.2, 3.0]])  # anisotropic bowl

    def success(w):
        assert w.shape == (3,) and abs(w.sum() - 1) < 1e-12 and np.all(w >= 0)
        d = w - w_star
        return 1.0 - d @ A @ d

    fit = fit_cost_weights(success, min_step=1e-4)
    np.testing.assert_allclose(fit.weights, w_star, atol=2e-3)
    assert fit.success == pytest.approx(1.0, abs=1e-5) and fit.evaluations <= 400
    again = fit_cost_weights(success, min_step=1e-4)
    np.testing.assert_array_equal(again.weights, fit.weights)  # deterministic


def test_fit_cost_weights_on_simulated_bins():
    # training bins where a pick succeeds exactly when the face is flat enough: the fit must
    # reach 100 % and weigh the orientation term most; the distance term alone cannot
    rng = np.random.default_rng(11)
    terms, picked = [], []
    for _ in range(40):
        t = rng.uniform(0, 1, (6, 3))
        terms.append(t)
        picked.append(t[:, 1] < 0.15)
        picked[-1][np.argmin(t[:, 1])] = True
    success = pick_success_fn(terms, picked)
    fit = fit_cost_weights(success)
    assert fit.success == 1.0
    assert fit.weights[1] == max(fit.weights)
    assert success(np.array([1.0, 0.0, 0.0])) < 0.8
    with pytest.raises(InputError, match="finite"):
        fit_cost_weights(lambda w: math.nan)
    with pytest.raises(InputError, match="grid_step"):
        fit_cost_weights(success, grid_step=0.3)
    with pytest.raises(InputError, match="per training bin"):
        pick_success_fn(terms, picked[:-1])


# ---------------------------------------------------------------- the suction rule


def _boxes(rng, k=6):
    T, size = [], []
    for i in range(k):
        R, _ = cv2.Rodrigues(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]))
        s = rng.uniform([0.04, 0.03, 0.02], [0.12, 0.08, 0.06])
        c = np.r_[rng.uniform(-0.1, 0.1, 2), 0.5 * s[2] + 0.02 * (i % 3)]
        T.append(base.T_from_Rt(R, c))
        size.append(s)
    return np.stack(T), np.stack(size)


def test_suction_equals_judge_pick_on_horizontal_faces():
    rng = np.random.default_rng(21)
    T, size = _boxes(rng)
    outcomes = set()
    for _ in range(200):
        p = np.r_[rng.uniform(-0.14, 0.14, 2), rng.uniform(0.0, 0.12)]
        top = judge_pick(T, size, p)
        if top[1] >= 0 and rng.uniform() < 0.6:  # often put the point near its face height
            p[2] += -top[2] + rng.uniform(-0.004, 0.004)
            top = judge_pick(T, size, p)
        tool = base.tool_pose(p, float(rng.uniform(-np.pi, np.pi)))
        outcome, k, dz, tilt = judge_suction(T, size, tool)
        assert (outcome, k) == top[:2]
        if k >= 0:
            assert dz == pytest.approx(top[2], abs=1e-12) and tilt == pytest.approx(0, abs=1e-7)
        outcomes.add(outcome)
    assert outcomes == {"picked", "off_face", "z_error"}


def _tilted_box(deg, axis=(1.0, 0.0, 0.0)):
    R, _ = cv2.Rodrigues(np.deg2rad(deg) * np.asarray(axis) / np.linalg.norm(axis))
    return base.T_from_Rt(R, [0.0, 0.0, 0.1]), np.array([0.1, 0.08, 0.04])


def _on_top(T, size, u=0.0, v=0.0, h=0.0):
    """A point on the box's +z face at face coordinates (u, v) (m), h above it; the normal."""
    R, t = T[:3, :3], T[:3, 3]
    return t + R @ [u, v, 0.5 * size[2] + h], R[:, 2]


def test_suction_on_tilted_faces():
    assert CUP_MAX_TILT_RAD == pytest.approx(math.radians(30))
    for deg, down_outcome in ((20.0, "picked"), (40.0, "tilted"), (60.0, "off_face")):
        T, size = _tilted_box(deg)
        p, n = _on_top(T, size)
        along = base.tool_pose(p, 0.3, normal_base=n)  # cup along the face normal: picked
        outcome, k, dz, tilt = judge_suction(T[None], size[None], along)
        assert (outcome, k) == ("picked", 0) and abs(dz) < 1e-12 and tilt < 1e-9
        # cup straight down: the tilt is the face's; past 30 deg "tilted", past 45 deg the
        # box's side face faces the cup better, so the face hit is the wrong one
        down = base.tool_pose(p, 0.3)
        outcome, _, dz, tilt = judge_suction(T[None], size[None], down)
        assert tilt == pytest.approx(math.radians(deg), abs=1e-9) and abs(dz) < 1e-12
        assert outcome == down_outcome
        if deg == 40.0:  # a larger allowance accepts it
            assert judge_suction(T[None], size[None], down, max_tilt_rad=1.2)[0] == "picked"
    T, size = _tilted_box(35.0, (1.0, 1.0, 0.0))
    for h, want in ((0.0019, "picked"), (-0.0019, "picked"), (0.003, "z_error"),
                    (-0.003, "z_error")):  # fmt: skip
        p, n = _on_top(T, size, 0.01, -0.01, h)  # height error along the normal
        res = judge_suction(T[None], size[None], base.tool_pose(p, 0.0, normal_base=n))
        assert res[0] == want and res[2] == pytest.approx(h, abs=1e-12)
    # the rim must stay inside the face's rectangle: 8 mm from the edge fails, 10 mm passes
    for u, want in ((0.05 - 0.008, "off_face"), (0.05 - 0.010, "picked")):
        p, n = _on_top(T, size, u, 0.0)
        assert judge_suction(T[None], size[None], base.tool_pose(p, 0, normal_base=n))[0] == want
    # approached along a side face's normal: that face is the one hit, and picked
    R, t = T[:3, :3], T[:3, 3]
    p = t + R @ [0.05, 0.0, 0.0]
    side = judge_suction(T[None], size[None], base.tool_pose(p, 0.0, normal_base=R[:, 0]))
    assert side[:2] == ("picked", 0)
    # nothing under the cup
    far = base.tool_pose([1.0, 1.0, 0.1], 0.0)
    assert judge_suction(T[None], size[None], far)[:2] == ("off_face", -1)


def test_suction_bad_input():
    T, size = _tilted_box(10.0)
    tool = base.tool_pose([0.0, 0.0, 0.12], 0.0)
    bad = tool.copy()
    bad[0, 3] = np.nan
    with pytest.raises(InputError, match="finite"):
        judge_suction(T[None], size[None], bad)
    with pytest.raises(InputError, match="zero z axis"):
        judge_suction(T[None], size[None], np.eye(4) * [1, 1, 0, 1])
    with pytest.raises(InputError):
        judge_suction(T[None], size[None], tool[:3])
