"""binjax.recycle (paper 003's vision pipeline) against drawn ground truth and other libraries.

Independent references: masks and 3-D points drawn with numpy / OpenCV from fixed seeds (the
objects' true masks, centroids, angles and positions), ``skimage.filters.threshold_otsu``,
``cv2.triangulatePoints``, ``binjax.stereo``'s ray triangulation, the analytic stereo depth
error ``Z^2 sigma_d / (f b)``, the minimum of a known mixture density, and a numpy bisection
for the pick time. Nothing compares the code under test with its own earlier output.
"""

import functools

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import norm
from skimage.filters import threshold_otsu

from binjax import recycle as RC
from binjax.camera import CameraModel, ray_centroid
from binjax.errors import InputError
from binjax.lie import T_from_rt, rt_from_T

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

H, W = 480, 640
SHIFT = 4  # cv2.fillPoly fractional bits: corners to 1/16 px


# ---------------------------------------------------------------- synthetic belt scenes


def textured_belt(h=H, w=W, bgr=(70.0, 80.0, 75.0), amp=6.0):
    """A static belt texture (float, BGR): a smooth weave pattern of +-amp levels."""
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    t = amp * np.sin(xx / 5.0) * np.cos(yy / 7.0)
    return np.stack([c + t for c in bgr], axis=2)


def shoot(rng, clean, sigma=2.0):
    """One camera frame: Gaussian sensor noise, rounded to uint8."""
    return np.clip(np.rint(clean + rng.normal(0.0, sigma, clean.shape)), 0, 255).astype(np.uint8)


def poly_mask(corners_xy, h=H, w=W):
    """bool mask of a filled polygon with sub-pixel corners (pixel-centre convention)."""
    m = np.zeros((h, w), np.uint8)
    pts = np.rint(np.asarray(corners_xy) * (1 << SHIFT)).astype(np.int32)
    cv2.fillPoly(m, [pts], 1, lineType=cv2.LINE_8, shift=SHIFT)
    return m.astype(bool)


def rect_corners(cx, cy, length, width, angle):
    """Corners (x, y) of a rectangle centred at (cx, cy), long side at ``angle`` (rad) from +x
    towards +y (image axes, y down)."""
    c, s = np.cos(angle), np.sin(angle)
    u = np.array([c, s]) * length / 2
    v = np.array([-s, c]) * width / 2
    ctr = np.array([cx, cy])
    return np.stack([ctr + u + v, ctr - u + v, ctr - u - v, ctr + u - v])


def ellipse_mask(center, axes, angle_deg, h=H, w=W):
    m = np.zeros((h, w), np.uint8)
    cv2.ellipse(m, center, axes, angle_deg, 0, 360, 1, -1)
    return m.astype(bool)


def iou(a, b):
    return np.count_nonzero(a & b) / max(1, np.count_nonzero(a | b))


@pytest.fixture(scope="module")
def belt_scene():
    """An empty belt (5 reference frames), and a frame with three objects: a white sheet
    across the x = 160 bound, a white sheet on the corner of four sub-frames (480, 360),
    an orange card inside one sub-frame (4 x 4 grid: 160 x 120 px sub-frames)."""
    rng = np.random.default_rng(0)
    clean = textured_belt()
    empties = [shoot(rng, clean) for _ in range(5)]
    truth = [
        poly_mask(rect_corners(165.0, 60.0, 130.0, 80.0, 0.0)),
        poly_mask(rect_corners(480.3, 359.6, 150.0, 60.0, np.radians(25.0))),
        ellipse_mask((240, 300), (45, 28), 15.0),
    ]
    colours = [(238.0, 240.0, 236.0), (225.0, 228.0, 230.0), (30.0, 90.0, 170.0)]
    scene = clean.copy()
    for m, col in zip(truth, colours, strict=True):
        scene[m] = col
    return {
        "reference": RC.reference_frames(empties),
        "image": shoot(rng, scene),
        "empty": shoot(rng, clean),
        "truth": truth,
    }


# ---------------------------------------------------------------- sub-frames and occupancy


def test_subframe_grid_tiles_the_image():
    g = RC.subframe_grid((H, W, 3), grid=(4, 4))
    assert g.size == (120, 160) and len(g.slices) == 16
    cover = np.zeros((H, W), np.int32)
    for (rs, cs), (x0, y0, x1, y1) in zip(g.slices, g.boxes, strict=True):
        cover[rs, cs] += 1
        assert (rs.start, rs.stop, cs.start, cs.stop) == (y0, y1, x0, x1)
    assert np.all(cover == 1)
    assert tuple(g.boxes[5]) == (160, 120, 320, 240)  # row 1, column 1


def test_reference_is_the_median_of_empty_frames():
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (5, 24, 32, 3), dtype=np.uint8)
    ref = RC.reference_frames(frames)
    assert ref.dtype == np.uint8 and ref.shape == (24, 32, 3)
    np.testing.assert_array_equal(ref, np.sort(frames, axis=0)[2])
    even = RC.reference_frames(list(frames[:4]))  # mean of the middle two, half up
    s = np.sort(frames[:4].astype(np.int32), axis=0)
    np.testing.assert_array_equal(even, (s[1] + s[2] + 1) // 2)
    one = RC.reference_frames(frames[0])  # a single (H, W, 3) frame is one frame
    np.testing.assert_array_equal(one, frames[0])


def test_occupied_subframes_are_those_the_objects_touch(belt_scene):
    g = RC.subframe_grid((H, W), grid=(4, 4))
    touched = np.zeros(16, np.int64)
    for m in belt_scene["truth"]:
        touched += [np.count_nonzero(m[s]) for s in g.slices]
    assert touched[touched > 0].min() >= 200  # every touch is well above the 0.5 % rule
    occ = RC.occupied_subframes(belt_scene["image"], belt_scene["reference"], grid=(4, 4))
    np.testing.assert_array_equal(occ.reshape(-1), touched > 0)
    assert occ.sum() == 7  # 2 (sheet across x = 160) + 4 (corner sheet) + 1 (card)


def test_empty_belt_has_no_objects(belt_scene):
    ref, empty = belt_scene["reference"], belt_scene["empty"]
    assert not RC.occupied_subframes(empty, ref).any()
    obj = RC.object_masks(empty, ref)
    assert obj.n == 0 and not obj.labels.any() and obj.centroids.shape == (0, 2)


def test_objects_across_subframe_bounds_stay_one_object(belt_scene):
    img, ref, truth = belt_scene["image"], belt_scene["reference"], belt_scene["truth"]
    obj = RC.object_masks(img, ref)
    assert obj.n == 3
    for m in truth:
        k = np.bincount(obj.labels[m], minlength=obj.n + 1)[1:].argmax() + 1
        assert iou(obj.labels == k, m) >= 0.97
        ys, xs = np.nonzero(m)
        np.testing.assert_allclose(obj.centroids[k - 1], [xs.mean(), ys.mean()], atol=0.3)
        assert abs(obj.areas[k - 1] - m.sum()) <= 0.02 * m.sum()
    # the problem it avoids: labelled sub-frame by sub-frame, the two sheets fall apart
    g = RC.subframe_grid(img.shape)
    pieces = sum(
        cv2.connectedComponents(np.ascontiguousarray(obj.labels[s] > 0).view(np.uint8))[0] - 1
        for s in g.slices
    )
    assert pieces == 7


def test_valley_level_and_masks_agree_with_otsu_on_a_clean_scene(belt_scene):
    img, ref, truth = belt_scene["image"], belt_scene["reference"], belt_scene["truth"]
    otsu = RC.object_masks(img, ref)
    valley = RC.object_masks(img, ref, options=RC.SegmentOptions(method="valley"))
    assert valley.n == 3
    assert otsu.level >= RC.DETECTION_THRESHOLD and valley.level >= RC.DETECTION_THRESHOLD
    union = np.logical_or.reduce(truth)
    assert iou(valley.labels > 0, union) >= 0.97


def test_an_object_inside_another_groups_bounding_rectangle():
    """A U-shaped sheet along three sides of a 5 x 5 grid and a card in the centre sub-frame:
    two groups of occupied sub-frames whose bounding rectangles overlap."""
    rng = np.random.default_rng(8)
    clean = textured_belt()
    ref = RC.reference_frames([shoot(rng, clean) for _ in range(3)])
    u = np.zeros((H, W), bool)
    u[20:70, 20:620] = u[20:460, 20:70] = u[20:460, 570:620] = True
    card = ellipse_mask((320, 240), (40, 30), 0.0)
    scene = clean.copy()
    scene[u], scene[card] = (235.0, 235.0, 235.0), (30.0, 90.0, 170.0)
    obj = RC.object_masks(shoot(rng, scene), ref, options=RC.SegmentOptions(grid=(5, 5)))
    assert obj.occupied.sum() == 14
    assert obj.n == 2
    for m in (u, card):
        k = np.bincount(obj.labels[m], minlength=3)[1:].argmax() + 1
        assert iou(obj.labels == k, m) >= 0.97


def test_closing_and_hole_filling_keep_a_printed_sheet_one_object():
    """A white sheet crossed by a 3 px band of belt-coloured ink and holding a belt-coloured
    photo block: the paper's pipeline (no closing) sees 2 objects with a hole; ``close_px=3``
    joins the pieces, ``fill_holes`` fills the block: one object, IoU >= 0.99 with the sheet.
    A second sheet 12 px away stays separate. Defaults unchanged; a bad close_px refused."""
    rng = np.random.default_rng(9)
    clean = textured_belt()
    ref = RC.reference_frames([shoot(rng, clean) for _ in range(3)])
    sheet = np.zeros((H, W), bool)
    sheet[100:300, 100:400] = True
    other = np.zeros((H, W), bool)
    other[100:300, 412:560] = True
    scene = clean.copy()
    scene[sheet | other] = (235.0, 235.0, 235.0)
    scene[100:300, 240:243] = clean[100:300, 240:243]  # the ink band, the belt's colours
    scene[150:200, 150:200] = clean[150:200, 150:200]  # the dark photo block
    img = shoot(rng, scene)
    paper = RC.object_masks(img, ref)
    assert paper.n == 3
    opt = RC.SegmentOptions(close_px=3, fill_holes=True)
    obj = RC.object_masks(img, ref, options=opt)
    assert obj.n == 2
    k = np.bincount(obj.labels[sheet], minlength=3)[1:].argmax() + 1
    assert iou(obj.labels == k, sheet) >= 0.99
    assert iou(obj.labels == 3 - k, other) >= 0.97
    with pytest.raises(InputError, match="close_px"):
        RC.object_masks(img, ref, options=RC.SegmentOptions(close_px=-1))


# ---------------------------------------------------------------- thresholds


def _difference_like(seed):
    """A difference image: |N(0, 5)| belt pixels and 20 % object pixels N(70, 12)."""
    rng = np.random.default_rng(seed)
    n = H * W
    n_obj = n // 5
    v = np.concatenate([np.abs(rng.normal(0.0, 5.0, n - n_obj)), rng.normal(70.0, 12.0, n_obj)])
    img = np.clip(np.rint(v), 0, 255).astype(np.uint8).reshape(H, W)
    x = np.linspace(5.0, 70.0, 65001)
    density = (n - n_obj) * 2 * norm.pdf(x, 0.0, 5.0) + n_obj * norm.pdf(x, 70.0, 12.0)
    return img, x[np.argmin(density)]


def test_first_histogram_minimum_finds_the_valley():
    g = np.arange(256.0)
    exact = np.rint(1e5 * norm.pdf(g, 60.0, 12.0) + 3e4 * norm.pdf(g, 140.0, 18.0))
    x = np.linspace(60.0, 140.0, 80001)
    valley = x[np.argmin(1e5 * norm.pdf(x, 60.0, 12.0) + 3e4 * norm.pdf(x, 140.0, 18.0))]
    for smooth in (1, 5, 9):
        level, found = RC.first_histogram_minimum(exact, smooth=smooth)
        assert bool(found) and abs(float(level) - valley) <= 1.0
    img, valley = _difference_like(0)
    level, found = RC.first_histogram_minimum(np.bincount(img.ravel(), minlength=256))
    assert bool(found) and abs(float(level) - valley) <= 2.0  # 24 vs 23.9
    # a flat empty gap: its middle; a unimodal histogram: not found; start skips a peak
    gap = np.zeros(256)
    gap[10:20], gap[60:70] = 100.0, 50.0
    assert float(RC.first_histogram_minimum(gap, smooth=1)[0]) == 39.0
    level, found = RC.first_histogram_minimum(np.rint(1e4 * norm.pdf(g, 100.0, 10.0)))
    assert not bool(found) and float(level) == 255.0
    assert float(RC.first_histogram_minimum(gap, smooth=1, start=40)[0]) == 255.0


_level = jax.jit(RC.histogram_level, static_argnames=("method", "smooth", "start"))


def test_otsu_matches_skimage():
    for seed in (0, 1):
        img, _ = _difference_like(seed)
        assert float(_level(np.bincount(img.ravel(), minlength=256))) == threshold_otsu(img)
    rng = np.random.default_rng(5)
    img = shoot(rng, textured_belt(120, 160)[:, :, 0] + 60.0 * (rng.random((120, 160)) > 0.7))
    assert float(_level(np.bincount(img.ravel(), minlength=256))) == threshold_otsu(img)


def test_histogram_functions_jit_and_vmap():
    imgs = [_difference_like(s)[0] for s in (2, 3)]
    hists = np.stack([np.bincount(i.ravel(), minlength=256) for i in imgs])
    loop = [RC.first_histogram_minimum(h) for h in hists]
    batched = jax.jit(jax.vmap(RC.first_histogram_minimum))(jnp.asarray(hists))
    np.testing.assert_array_equal(batched[0], [float(lv) for lv, _ in loop])
    np.testing.assert_array_equal(batched[1], [bool(f) for _, f in loop])
    eager = float(RC.histogram_level(hists[0], method="valley"))
    assert float(_level(hists[0], method="valley")) == eager == float(loop[0][0])


def test_host_levels_equal_the_jax_levels():
    """The segmentation's host levels (binjax.vision, numpy + OpenCV) equal the JAX ones,
    and Otsu's from counts equals skimage's on the pixels."""
    from binjax.vision import first_histogram_minimum_np, histogram_level_np

    rng = np.random.default_rng(11)
    hists = [np.bincount(_difference_like(s)[0].ravel(), minlength=256) for s in (0, 1, 2)]
    gap = np.zeros(256)
    gap[10:20], gap[60:70] = 100.0, 50.0
    hists += [gap, np.rint(1e4 * norm.pdf(np.arange(256.0), 100.0, 10.0))]
    hists += [rng.integers(0, 50, 256) * (rng.random(256) > 0.5) for _ in range(20)]
    for h in hists:
        for smooth, start in ((1, 0), (5, 0), (9, 30)):
            lv, found = RC.first_histogram_minimum(h, smooth=smooth, start=start)
            assert first_histogram_minimum_np(h, smooth=smooth, start=start) == (
                float(lv),
                bool(found),
            )
        for method in ("otsu", "valley"):
            assert histogram_level_np(h.astype(np.int64), method) == float(_level(h, method=method))
    img, _ = _difference_like(3)
    assert histogram_level_np(np.bincount(img.ravel(), minlength=256), "otsu") == threshold_otsu(
        img
    )


def test_median_filter_and_linear_gamma():
    rng = np.random.default_rng(2)
    img = rng.integers(40, 120, (60, 80), dtype=np.uint8)
    np.testing.assert_array_equal(RC.median_filter(img, ksize=3), cv2.medianBlur(img, 3))
    out = RC.linear_gamma(img, percentiles=(0.0, 100.0))
    lo, hi = int(img.min()), int(img.max())
    want = np.floor((img.astype(np.float64) - lo) * 255.0 / (hi - lo) + 0.5).astype(np.uint8)
    np.testing.assert_array_equal(out, want)
    assert out.min() == 0 and out.max() == 255


def test_dark_and_same_brightness_objects_need_the_colour_rule():
    rng = np.random.default_rng(3)
    h, w = 240, 320
    cases = {  # belt BGR, object BGR
        "dark on light": ((205.0, 210.0, 200.0), (35.0, 30.0, 40.0)),
        "hue at the belt's brightness": ((120.0, 120.0, 120.0), (65.0, 90.0, 200.0)),
    }
    truth = poly_mask(rect_corners(150.0, 110.0, 110.0, 60.0, np.radians(10.0)), h, w)
    for name, (belt, obj) in cases.items():
        clean = textured_belt(h, w, belt, amp=4.0)
        ref = RC.reference_frames([shoot(rng, clean) for _ in range(3)])
        scene = clean.copy()
        scene[truth] = obj
        img = shoot(rng, scene)
        got = {}
        for rule in RC.RULES:
            o = RC.object_masks(img, ref, options=RC.SegmentOptions(grid=(2, 2), rule=rule))
            got[rule] = iou(o.labels > 0, truth)
        assert got["colour"] >= 0.95, (name, got)
        assert got["brightness"] < 0.5, (name, got)  # plain Otsu on brightness fails
        assert got["signed"] < 0.5, (name, got)  # so does a saturating gray difference


# ---------------------------------------------------------------- position without matching


def _rig(tilt_deg):
    """Two 640 x 480 pinhole cameras 1 m above the belt (base z up), 0.3 m apart along x,
    looking down, each turned ``tilt_deg`` towards the other. Returns K, [(R_cam_base,
    t_cam_base)], [P]."""
    K = np.array([[800.0, 0.0, 319.5], [0.0, 800.0, 239.5], [0.0, 0.0, 1.0]])
    down = np.diag([1.0, -1.0, -1.0])  # camera x = base x, camera z = -base z
    poses, Ps = [], []
    for side in (-1.0, 1.0):
        b = np.radians(tilt_deg) * side
        Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
        R_base_cam = Ry @ down
        C = np.array([0.15 * side, 0.0, 1.0])
        R, t = R_base_cam.T, -R_base_cam.T @ C
        poses.append((R, t))
        Ps.append(K @ np.hstack([R, t[:, None]]))
    return K, poses, Ps


def _project(P, p):
    q = (P @ np.concatenate([p, np.ones((len(p), 1))], axis=1).T).T
    return q[:, :2] / q[:, 2:]


def _points(seed, n=50):
    rng = np.random.default_rng(seed)
    return np.stack(
        [rng.uniform(-0.2, 0.2, n), rng.uniform(-0.15, 0.15, n), rng.uniform(0.0, 0.08, n)],
        axis=1,
    )


def _cameras(K, poses):
    cams = []
    for R, t in poses:
        rvec = cv2.Rodrigues(R)[0].ravel()
        cams.append(CameraModel("pinhole", K[[0, 1, 0, 1], [0, 1, 2, 2]], (W, H), [*rvec, *t]))
    return cams


N_NOISE = 4000
_stereo_batch = jax.jit(jax.vmap(RC.centroid_stereo, in_axes=(None, None, 0, 0)))


@functools.partial(jax.jit, static_argnames="method")
def _triangulate_batch(cam_left, cam_right, q_left, q_right, method="midpoint"):
    def one(a, b):
        return RC.triangulate_centroids(cam_left, cam_right, a, b, method=method)

    return jax.vmap(one)(q_left, q_right)


def test_centroid_stereo_recovers_exact_points():
    for tilt in (0.0, 6.0):
        K, poses, (PL, PR) = _rig(tilt)
        p = _points(4, n=N_NOISE)  # the noise test's batch size: one compilation for both
        qL, qR = _project(PL, p), _project(PR, p)
        inside = np.all((qL > 0) & (qL < [W - 1, H - 1]) & (qR > 0) & (qR < [W - 1, H - 1]))
        assert inside  # both cameras see every point
        got = np.asarray(_stereo_batch(PL, PR, qL, qR))
        np.testing.assert_allclose(got, p, atol=1e-9, rtol=0)
        eager = np.stack([RC.centroid_stereo(PL, PR, qL[i], qR[i]) for i in range(3)])
        np.testing.assert_allclose(got[:3], eager, atol=1e-14, rtol=0)  # vmap + jit == loop
        # OpenCV's homogeneous DLT on the same exact data
        X = cv2.triangulatePoints(PL, PR, qL.T.copy(), qR.T.copy())
        np.testing.assert_allclose((X[:3] / X[3]).T, got, atol=1e-9, rtol=0)
        # binjax.stereo's ray triangulation, through CameraModels of the same cameras
        camL, camR = _cameras(K, poses)
        np.testing.assert_allclose(RC.projection_matrix(camL), PL, rtol=1e-12, atol=1e-9)
        p_ref, ok = _triangulate_batch(camL, camR, qL, qR)  # midpoint of the two rays
        assert bool(jnp.all(ok))
        np.testing.assert_allclose(p_ref, got, atol=1e-9, rtol=0)


def test_centroid_stereo_noise_is_the_expected_stereo_error():
    K, poses, (PL, PR) = _rig(0.0)
    p = np.array([[0.01, -0.02, 0.0]])
    qL, qR = _project(PL, p)[0], _project(PR, p)[0]
    rng = np.random.default_rng(6)
    n, sigma = N_NOISE, 0.1
    nL, nR = qL + rng.normal(0, sigma, (n, 2)), qR + rng.normal(0, sigma, (n, 2))
    err = np.asarray(_stereo_batch(PL, PR, nL, nR)) - p
    camL, camR = _cameras(K, poses)
    err_mid = np.asarray(_triangulate_batch(camL, camR, nL, nR)[0]) - p
    rms, rms_mid = np.sqrt(np.mean(err**2, axis=0)), np.sqrt(np.mean(err_mid**2, axis=0))
    # depth (base z = camera depth) from the disparity: sigma_Z = Z^2 sqrt(2) sigma / (f b)
    sigma_z = 1.0**2 * np.sqrt(2.0) * sigma / (800.0 * 0.3)
    assert abs(rms[2] / sigma_z - 1.0) < 0.1, (rms, sigma_z)  # 0.59 mm
    np.testing.assert_allclose(rms, rms_mid, rtol=0.1)
    assert np.all(np.abs(err.mean(axis=0)) < 4 * rms / np.sqrt(n))  # unbiased


def test_two_rendered_views_give_the_sheet_position_and_angle():
    """A 0.2 x 0.1 m sheet on the belt at yaw 20 deg, drawn in both cameras, segmented, and
    located from its two centroids; then where it will be after the latency."""
    K, poses, (PL, PR) = _rig(0.0)
    rng = np.random.default_rng(7)
    centre = np.array([0.03, -0.04, 0.002])
    yaw = np.radians(20.0)
    c, s = np.cos(yaw), np.sin(yaw)
    u, v = np.array([c, s, 0.0]) * 0.1, np.array([-s, c, 0.0]) * 0.05
    corners = np.stack([centre + u + v, centre - u + v, centre - u - v, centre + u - v])
    got, angles = [], []
    for P in (PL, PR):
        clean = textured_belt()
        ref = RC.reference_frames([shoot(rng, clean) for _ in range(3)])
        m = poly_mask(_project(P, corners))
        scene = clean.copy()
        scene[m] = (235.0, 235.0, 232.0)
        obj = RC.object_masks(shoot(rng, scene), ref)
        assert obj.n == 1
        got.append(obj.centroids[0])
        angles.append(RC.hough_orientation(obj.labels == 1))
    p = np.asarray(RC.centroid_stereo(PL, PR, got[0], got[1]))
    assert np.all(np.abs(p - centre) < 1e-3), p - centre  # paper: (0.012, 0.02, 0.002) m
    # camera y = -base y, so the image angle is minus the yaw
    for a in angles:
        assert abs(np.degrees(a) + 20.0) < 1.0
    p_pick = RC.predict_on_belt(p, 0.0, 0.08, jnp.array([0.0, 0.25, 0.0]))
    np.testing.assert_allclose(p_pick, p + [0.0, 0.02, 0.0], atol=1e-15)


# ---------------------------------------------------------------- orientation


def _wrapped_deg(a, b):
    return abs((np.degrees(a - b) + 90.0) % 180.0 - 90.0)


def test_hough_orientation_of_rotated_rectangles():
    masks, drawn = [], np.radians([-89.0, -60.0, -33.0, -10.0, 0.0, 7.5, 25.0, 45.0, 72.0, 89.5])
    for a in drawn:
        m = poly_mask(rect_corners(100.3, 90.7, 120.0, 48.0, a), 180, 200)
        masks.append(m)
        hough = RC.hough_orientation(m)
        assert -np.pi / 2 <= hough < np.pi / 2
        assert _wrapped_deg(hough, a) < 1.0, (np.degrees(a), np.degrees(hough))
        assert _wrapped_deg(RC.hough_orientation(m, refine=False), a) < 1.0
    stack = jnp.asarray(np.stack(masks))
    moments = jax.jit(jax.vmap(RC.moment_orientation))(stack)
    for a, mo in zip(drawn, moments, strict=True):
        assert _wrapped_deg(float(mo), a) < 1.0
    np.testing.assert_allclose(RC.moment_orientation(masks[2]), moments[2], atol=1e-14)
    q, mass = jax.jit(jax.vmap(RC.mask_centroid))(stack)
    for m, qq, mm in zip(masks, q, mass, strict=True):
        ys, xs = np.nonzero(m)
        np.testing.assert_allclose(qq, [xs.mean(), ys.mean()], atol=1e-9)
        assert float(mm) == m.sum()
    np.testing.assert_allclose(RC.mask_centroid(masks[0])[0], q[0], atol=1e-12)


def test_weighted_centroid():
    m = np.zeros((5, 6), bool)
    m[1:3, 1:4] = True
    w = np.zeros((5, 6))
    w[1, 1], w[2, 3] = 1.0, 3.0
    q, mass = RC.mask_centroid(m, weights=w)
    np.testing.assert_allclose(q, [(1 * 1 + 3 * 3) / 4, (1 * 1 + 3 * 2) / 4], atol=1e-15)
    assert float(mass) == 4.0
    q, mass = RC.mask_centroid(np.zeros((4, 4), bool))
    assert float(mass) == 0.0 and np.all(np.asarray(q) == 0.0)


# ---------------------------------------------------------------- belt motion


def _bisect_pick(p, t0, v, tool, latency, speed, settle):
    t_ready = t0 + latency

    def gap(t):
        return np.linalg.norm(p + (t - t0) * v - tool) - speed * (t - t_ready - settle)

    lo, hi = t_ready + settle, t_ready + settle + 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) > 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_predict_on_belt_and_plan_pick():
    p = np.array([0.1, -0.2, 0.01])
    v = np.array([0.0, 0.3, 0.0])
    np.testing.assert_allclose(RC.predict_on_belt(p, 1.0, 1.5, v), [0.1, -0.05, 0.01], atol=1e-15)
    tools = np.array([[0.4, 0.0, 0.2], [0.1, 0.2, 0.3], [-0.3, -0.4, 0.1]])
    for tool in tools:
        plan = RC.plan_pick(p, 2.0, v, tool, latency_s=0.08, robot_speed_m_s=1.2, settle_s=0.15)
        want = _bisect_pick(p, 2.0, v, tool, 0.08, 1.2, 0.15)
        assert bool(plan.ok)
        np.testing.assert_allclose(float(plan.t_pick), want, atol=1e-9)
        np.testing.assert_allclose(plan.p_pick_base, p + (want - 2.0) * v, atol=1e-9)
        np.testing.assert_allclose(
            float(plan.travel_s), np.linalg.norm(plan.p_pick_base - tool) / 1.2, atol=1e-12
        )
    batched = jax.vmap(
        lambda tl: RC.plan_pick(p, 2.0, v, tl, latency_s=0.08, robot_speed_m_s=1.2, settle_s=0.15)
    )(jnp.asarray(tools))
    jitted = jax.jit(
        lambda tl: RC.plan_pick(p, 2.0, v, tl, latency_s=0.08, robot_speed_m_s=1.2, settle_s=0.15)
    )
    np.testing.assert_allclose(float(jitted(tools[1]).t_pick), float(batched.t_pick[1]), atol=1e-14)
    slow = RC.plan_pick(p, 2.0, v, tools[0], latency_s=0.08, robot_speed_m_s=0.2)
    assert not bool(slow.ok) and np.isfinite(float(slow.t_pick))


# ---------------------------------------------------------------- bad input


def test_bad_input_says_what_to_do(belt_scene):
    img, ref = belt_scene["image"], belt_scene["reference"]
    with pytest.raises(InputError, match="reference_frames"):
        RC.occupied_subframes(img, ref[:240])
    with pytest.raises(InputError, match="reference_frames"):
        RC.object_masks(img, ref[:, :, 0].copy())
    with pytest.raises(InputError, match="one camera"):
        RC.reference_frames([ref, ref[:240]])
    with pytest.raises(InputError, match="rows must divide 480"):
        RC.subframe_grid(img.shape, grid=(7, 7))
    with pytest.raises(InputError, match="rows must divide 480"):
        RC.occupied_subframes(img, ref, grid=(100, 4))  # 4.8 px sub-frames
    with pytest.raises(InputError, match=">= 1"):
        RC.subframe_grid(img.shape, grid=(0, 4))
    with pytest.raises(InputError, match="uint8"):
        RC.object_masks(img.astype(np.float32), ref)
    with pytest.raises(InputError, match="rule must be one of"):
        RC.object_masks(img, ref, options=RC.SegmentOptions(rule="otsu"))
    cam = CameraModel("pinhole", [800.0, 800.0, 319.5, 239.5], (W, H))
    with pytest.raises(InputError, match="midpoint"):
        RC.triangulate_centroids(cam, cam, np.zeros(2), np.zeros(2), method="lsq")
    with pytest.raises(InputError, match="odd"):
        RC.median_filter(img, ksize=4)
    with pytest.raises(InputError, match="moment_orientation"):
        RC.hough_orientation(np.eye(3, dtype=bool), min_votes=50)
    with pytest.raises(InputError, match="empty"):
        RC.hough_orientation(np.zeros((8, 8), bool))


def _ray_centroid(cam, mask):
    """The distorted pixel of the mean undistorted ray of a mask's pixels."""
    yx = np.argwhere(mask).astype(np.float64)
    return np.asarray(ray_centroid(jnp.asarray(yx[:, ::-1]), jnp.ones(len(yx)), cam.intrinsics,
                                   lensmodel=cam.lensmodel))  # fmt: skip


def test_plane_centroid_stereo_removes_the_perspective_bias():
    """Four thin sheets (0.05 mm film, 170-250 mm, turned 0.4-1.2 rad) rendered by
    rig("faibish") (camera 1 toed in by 0.1 rad, barrel distortion), their true masks: the
    plane-centroid stereo's top-face centre within 1 mm in height and 0.3 mm across
    (measured: <= 0.43 mm / 0.06 mm), where the paper's centroid stereo (distorted centroids,
    pinhole P) is >= 5 mm off in height (measured 9.3-19.3 mm) and ray centroids alone still
    >= 2 mm (measured 4.0-7.1 mm). Sheets with edges along the pixel grid are not used: a
    binary mask's extent is then quantised to whole pixels (an edge up to 0.5 px off, not
    averaged along the edge), 1-5 mm in height at this rig's 2.3 mm pixels and 0.27 base /
    height ratio (measured on axis-aligned sheets: 0.1-4.9 mm)."""
    from binjax.synth import belt_003, make_scene, render_stereo, rig

    r = rig("faibish")
    T_base_cam0 = np.asarray(r.T_mount_cam0)
    T0 = np.linalg.inv(T_base_cam0)
    T1 = np.asarray(T_from_rt(jnp.asarray(r.cameras[1].rt_cam_ref))) @ T0
    cams = [
        CameraModel(c.lensmodel, np.asarray(c.intrinsics), c.imagersize, np.asarray(rt_from_T(T)))
        for c, T in zip(r.cameras, (T0, T1), strict=True)
    ]
    belt = belt_003()
    sizes = np.array([[0.25, 0.20, 5e-5], [0.22, 0.17, 5e-5], [0.20, 0.18, 5e-5],
                      [0.17, 0.15, 5e-5]])  # fmt: skip
    T = np.tile(np.eye(4), (4, 1, 1))
    T[:, :3, 3] = [[-0.25, -0.12, 2.5e-5], [0.25, -0.12, 2.5e-5], [-0.25, 0.13, 2.5e-5],
                   [0.22, 0.14, 2.5e-5]]  # fmt: skip
    for k, yaw in enumerate((0.4, 0.9, -0.7, 1.2)):  # edges off the pixel grid (module note)
        c, s = np.cos(yaw), np.sin(yaw)
        T[k, :2, :2] = [[c, -s], [s, c]]
    T_base = np.einsum("ij,njk->nik", np.asarray(belt.T), T)
    scene = make_scene(T_base, sizes, bin=belt, texture=["plastic"] * 4,
                       albedo=[(0.8, 0.8, 0.8)] * 4)  # fmt: skip
    with jax.numpy_dtype_promotion("standard"):  # the renderer is not strict-promotion clean
        f = render_stereo(jax.random.key(0), scene, r, light="conveyor", noise=False, depth=False)
    masks = np.asarray(f.mask)
    P = [RC.projection_matrix(cam) for cam in cams]
    for k in range(4):
        top = T_base[k, :3, 3] + [0.0, 0.0, sizes[k, 2] / 2]
        m = [masks[i] == k + 1 for i in range(2)]
        paper = [np.argwhere(mi)[:, ::-1].mean(axis=0) for mi in m]
        p_paper = np.asarray(RC.centroid_stereo(P[0], P[1], *paper))
        rays = [
            RC.pinhole_pixels(cam, _ray_centroid(cam, mi)) for cam, mi in zip(cams, m, strict=True)
        ]
        p_rays = np.asarray(RC.centroid_stereo(P[0], P[1], *rays))
        p = RC.plane_centroid_stereo(cams, m)
        assert abs(p[2] - top[2]) < 1e-3 and np.linalg.norm(p[:2] - top[:2]) < 3e-4, (k, p - top)
        assert abs(p_paper[2] - top[2]) > 5e-3, (k, p_paper - top)
        assert abs(p_rays[2] - top[2]) > 2e-3, (k, p_rays - top)


def test_footprint_from_the_outline_is_the_all_pixel_rectangle():
    """``footprint_px`` (minAreaRect of the outer outline) equals ``cv2.minAreaRect`` of every
    pixel centre of the mask (the hull is the same) on 200 random ellipses, some cut by a row."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        m = np.zeros((80, 100), np.uint8)
        centre = (int(rng.integers(30, 70)), int(rng.integers(30, 50)))
        axes = (int(rng.integers(5, 25)), int(rng.integers(3, 20)))
        cv2.ellipse(m, centre, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
        if rng.random() < 0.5:
            m[rng.integers(0, 80), :] = 0
        one = cv2.connectedComponents(m, connectivity=8)[1] == 1
        want = np.sort(cv2.minAreaRect(np.argwhere(one)[:, ::-1].astype(np.float32))[1])[::-1]
        np.testing.assert_allclose(RC.footprint_px(one), want, atol=1e-4)
