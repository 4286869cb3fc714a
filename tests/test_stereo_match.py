"""binjax.stereo matching and plane fits (paper 002), and ``binjax stereo``.

References, all independent of the code under test: Middlebury 2014's ground-truth
disparities (``disp0GT.pfm``), plain OpenCV SIFT matching on the same pairs, the 25 mm
squares of OpenCV's chessboard pairs, sub-pixel shifts made with ``cv2.warpAffine``
(Lanczos), and planes / points drawn from fixed seeds.

Measured on the quarter-size Middlebury pairs (``match_sift`` defaults, no mask; plain =
OpenCV SIFT, ratio 0.8, one-to-one, |dy| <= 1 px, same octave; error |d - d_GT| at the
left keypoints, GT at the nearest pixel, unknown GT skipped), OpenCV 5.1, this machine:

| scene | binjax median | binjax within 1 px | plain median | plain within 1 px |
|---|---|---|---|---|
| Adirondack | 0.050 px | 97.5 % (282 matches) | 0.060 px | 90.9 % (392) |
| Motorcycle | 0.106 px | 94.9 % (584) | 0.157 px | 92.3 % (834) |
| Teddy | 0.104 px | 94.4 % (237) | 0.138 px | 90.1 % (302) |

binjax meets "median at most plain's, share at least plain's" on every scene, with fewer
matches (the one-layer scale rule and the refinement reject 15-30 % more than plain's
rules). Ablations (same pairs): without the refinement's row offset (0.27 px of residual
vertical disparity on Adirondack and Motorcycle) the medians are 0.082 / 0.149 / 0.109 px;
with one parabola pass instead of four, 0.077 / 0.137 / 0.122 px; with the continuous
``scale_rule="scale"``, 0.057 / 0.113 / 0.106 px and 95.4 / 94.7 / 94.1 %.
"""

import json
import os
from pathlib import Path

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax.cli import main
from binjax.errors import InputError
from binjax.io import read_pfm
from binjax.stereo import (
    PLANE_DEGENERATE,
    PLANE_FEW,
    REFINE_EDGE,
    REFINE_FLAT,
    REFINE_OUTSIDE,
    fit_plane_homogeneous,
    fit_plane_robust,
    fit_plane_svd,
    match_sgbm,
    match_sift,
    rectification_maps,
    rectify,
    refine_disparities,
    refine_disparity,
    sift_keypoints,
    triangulate_rectified,
    unpack_octave,
)
from binjax.vision import refine_disparities_np

SCENES = ("Adirondack", "Motorcycle", "Teddy")


# ----------------------------------------------------------------------------- helpers


def plain_opencv_sift(left, right):
    """The anchor: OpenCV SIFT, BFMatcher, ratio 0.8, one-to-one, |dy| <= 1, same octave.

    Returns (N, 4) ``x_l, y_l, x_r, y_r`` (OpenCV's keypoint positions).
    """
    sift = cv2.SIFT_create()
    k1, d1 = sift.detectAndCompute(left, None)
    k2, d2 = sift.detectAndCompute(right, None)
    bf = cv2.BFMatcher(cv2.NORM_L2)
    back = {m.queryIdx: m.trainIdx for m in bf.match(d2, d1)}
    out = []
    for m, n in bf.knnMatch(d1, d2, k=2):
        a, b = k1[m.queryIdx], k2[m.trainIdx]
        if (
            m.distance < 0.8 * n.distance
            and back.get(m.trainIdx) == m.queryIdx
            and abs(a.pt[1] - b.pt[1]) <= 1.0
            and (a.octave & 255) == (b.octave & 255)
        ):
            out.append((*a.pt, *b.pt))
    return np.array(out)


def gt_errors(q_left, d, gt):
    ix = np.rint(q_left).astype(int)
    g = gt[ix[:, 1], ix[:, 0]]
    known = np.isfinite(g)
    return np.abs(d[known] - g[known])


@pytest.fixture(scope="module")
def middlebury() -> Path:
    path = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    path = path / "middlebury2014_quarter"
    if not path.is_dir():
        pytest.skip(f"real data not available: {path} does not exist")
    return path


def _pair(middlebury, scene):
    d = middlebury / scene
    left = cv2.imread(str(d / "im0.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(d / "im1.png"), cv2.IMREAD_GRAYSCALE)
    return left, right, read_pfm(d / "disp0GT.pfm")


# ------------------------------------------------------------------ Middlebury, real data


@pytest.mark.parametrize("scene", SCENES)
def test_sparse_matcher_beats_plain_opencv_sift_on_middlebury(middlebury, scene):
    left, right, gt = _pair(middlebury, scene)
    m = match_sift(left, right)
    e = gt_errors(m.q_left, m.disparity, gt)
    plain = plain_opencv_sift(left, right)
    e_plain = gt_errors(plain[:, :2], plain[:, 0] - plain[:, 2], gt)
    med, share = np.median(e), np.mean(e < 1.0)
    med_p, share_p = np.median(e_plain), np.mean(e_plain < 1.0)
    print(
        f"{scene}: binjax {len(e)} median {med:.3f} px, {100 * share:.1f} % within 1 px;"
        f" plain {len(e_plain)} median {med_p:.3f} px, {100 * share_p:.1f} %"
    )
    # the anchor reproduces the colleague's figures (0.06 / 0.16 / 0.15 px, 88-92 %)
    assert 0.03 < med_p < 0.2 and 0.85 < share_p < 0.95
    assert med <= med_p
    assert share >= share_p
    assert len(e) >= 200
    assert np.all(m.refined) and np.all(np.isfinite(m.disparity))
    # every left keypoint is counted once: as a match or by the rule that rejected it
    c = m.counts
    rejected = sum(c[k] for k in ("ratio", "cross_check", "band", "disparity", "scale"))
    assert rejected + c["refine"] + c["duplicate"] + c["matches"] == c["keypoints_left"]
    assert c["matches"] == len(m.disparity)
    # the epipolar band, positive disparity and the scale rule ("layer") hold for every match
    assert np.all(np.abs(m.row_offset) <= 1.0) and np.all(m.disparity > 0)
    np.testing.assert_array_equal(
        3 * m.octave_left + m.layer_left, 3 * m.octave_right + m.layer_right
    )
    np.testing.assert_allclose(m.q_left[:, 0] - m.q_right[:, 0], m.disparity, atol=1e-9)


def test_sgbm_inside_the_mask_on_middlebury(middlebury):
    left, right, gt = _pair(middlebury, "Teddy")
    mask = cv2.imread(str(middlebury / "Teddy" / "mask0nocc.png"), cv2.IMREAD_GRAYSCALE) == 255
    m = match_sgbm(left, right, mask=mask, num_disparities=64)
    ix = m.q_left.astype(int)
    assert np.all(mask[ix[:, 1], ix[:, 0]])
    assert m.counts["mask_pixels"] == mask.sum()
    e = gt_errors(m.q_left, m.disparity, gt)
    # measured: median 0.19 px, 93 % within 1 px, 86 % of the mask's pixels
    assert np.median(e) < 0.3 and np.mean(e < 1.0) > 0.88
    assert m.counts["matches"] > 0.8 * mask.sum()


def test_masked_sift_caps_each_region_by_response(middlebury):
    left, _, _ = _pair(middlebury, "Teddy")
    mask = np.zeros(left.shape, np.uint8)
    mask[50:200, 50:300] = 255
    mask[250:360, 330:440] = 255
    mask[300:330, 100:130] = 255  # a small region: fewer keypoints than the cap
    capped = sift_keypoints(left, mask=mask, max_per_region=20)
    full = sift_keypoints(left, mask=mask, max_per_region=None)
    labels, counts = np.unique(capped.region, return_counts=True)
    assert set(labels) <= {1, 2, 3} and np.all(counts <= 20)
    for r in (1, 2, 3):
        strongest = np.sort(full.response[full.region == r])[::-1][:20]
        np.testing.assert_allclose(np.sort(capped.response[capped.region == r])[::-1], strongest)
    ix = np.rint(full.q).astype(int)
    assert np.all(mask[ix[:, 1], ix[:, 0]] > 0)
    # the keypoint size follows from the decoded octave, layer and xi (OpenCV's formula)
    np.testing.assert_allclose(1.6 * 2 ** (full.scale_index / 3 + 1), full.size, rtol=2e-3)


# ----------------------------------------------------------- keypoints and refinement


def test_unpack_octave_reads_opencvs_packed_field():
    packed = np.array([255 + (3 << 8) + (128 << 16), 2 + (1 << 8) + (0 << 16), 0 + (2 << 8)])
    octave, layer, xi = unpack_octave(packed)
    np.testing.assert_array_equal(octave, [-1, 2, 0])
    np.testing.assert_array_equal(layer, [3, 1, 2])
    np.testing.assert_allclose(xi, [128 / 255 - 0.5, -0.5, -0.5])


def test_sift_keypoints_use_the_pixel_centre_convention():
    yy, xx = np.mgrid[0:200, 0:240].astype(float)
    for cx, cy, s in ((100.0, 80.0, 2.0), (120.3, 90.7, 3.0)):
        img = (40 + 180 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * s * s))).astype(np.uint8)
        kp = sift_keypoints(img)
        near = np.linalg.norm(kp.q - [cx, cy], axis=1)
        assert near.min() < 0.05  # OpenCV's default upscaling is 0.24 px off


def _textured(seed=0, shape=(120, 200)):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.uniform(0, 255, shape).astype(np.float32), (0, 0), 1.5)
    return (img - img.min()) / (img.max() - img.min()) * 255


def _shifted(img, dx, dy=0.0):
    # right(x, y) = img(x + dx, y - dy): disparity dx, right rows dy below the left ones
    m = np.float32([[1, 0, -dx], [0, 1, dy]])
    return cv2.warpAffine(img, m, img.shape[::-1], flags=cv2.INTER_LANCZOS4)


@pytest.mark.parametrize("d_true, dy", [(10.0, 0.0), (10.3, 0.0), (11.75, 0.0), (10.6, 0.3)])
def test_refine_disparity_recovers_subpixel_shifts(d_true, dy):
    left = _textured()
    right = _shifted(left, d_true, dy)
    rng = np.random.default_rng(1)
    q = np.stack([rng.integers(30, 170, 100), rng.integers(15, 105, 100)], -1).astype(float)
    guess = np.stack([q[:, 0] - np.rint(d_true) + rng.integers(-1, 2, 100), q[:, 1] + dy], -1)
    r = refine_disparities(left, right, q, guess)
    assert np.all(r.ok)
    err = np.abs(r.disparity - d_true)
    assert np.median(err) < 0.03 and err.max() < 0.1
    # one pass (the plain 3-point parabola) is several times worse
    r1 = refine_disparities(left, right, q, guess, passes=1)
    assert np.median(np.abs(r1.disparity - d_true)) > 1.5 * np.median(err)


def test_refine_disparity_flags_failures_and_is_jit_vmap_safe():
    left = _textured()
    right = _shifted(left, 10.0)
    q = np.array([[100.0, 60.0], [100.0, 60.0], [2.0, 60.0], [100.0, 60.0]])
    guess = np.array([[90.0, 60.0], [95.0, 60.0], [-8.0, 60.0], [90.0, 60.0]])
    flat = left.copy()
    flat[50:71, 90:111] = 7.0
    eager = [refine_disparity(left, right, q[i], guess[i]) for i in range(3)]
    eager.append(refine_disparity(flat, right, q[3], guess[3]))
    assert bool(eager[0].ok) and abs(float(eager[0].disparity) - 10.0) < 0.05
    assert int(eager[1].status) & REFINE_EDGE  # guess 5 px off, radius 2
    assert int(eager[2].status) & REFINE_OUTSIDE
    assert int(eager[3].status) & REFINE_FLAT
    for r in eager[1:]:
        assert not bool(r.ok) and np.isfinite(float(r.disparity)) and float(r.score) == 0.0
    batch = jax.jit(jax.vmap(refine_disparity, in_axes=(None, None, 0, 0)))(
        left, right, q[:3], guess[:3]
    )
    for i in range(3):
        np.testing.assert_allclose(batch.disparity[i], eager[i].disparity, atol=1e-9)
        assert int(batch.status[i]) == int(eager[i].status)


@pytest.mark.parametrize("dy", [0.0, 0.3, -0.6])
def test_numpy_refinement_equals_the_jax_one(dy):
    """``binjax.vision.refine_disparities_np`` (the runtime's, no JAX) against the JAX
    refinement on the same matches: good ones, edge peaks, patches off the image, a flat
    patch; the same flags (but a flat patch's edge bit) and disparities within 1e-9 px."""
    left = _textured(3)
    right = _shifted(left, 10.4, dy)
    left[50:71, 90:111] = 7.0  # a flat patch
    rng = np.random.default_rng(4)
    q = np.stack([rng.integers(0, 200, 300), rng.integers(0, 120, 300)], -1).astype(float)
    q[:3] = [[100.0, 60.0], [2.0, 60.0], [150.0, 118.0]]
    guess = np.stack([q[:, 0] - 10 + rng.integers(-4, 5, 300), q[:, 1] + dy], -1)
    for u8 in (False, True):
        L, R = (np.clip(np.rint(x), 0, 255).astype(np.uint8) for x in (left, right)) if u8 \
            else (left, right)  # fmt: skip
        want = refine_disparities(L, R, q, guess)
        got = refine_disparities_np(L, R, q, guess)
        np.testing.assert_array_equal(got.ok, want.ok)
        # a flat patch's correlations are all 0: its edge bit is argmax's tie-break of zeros
        flat = (want.status & REFINE_FLAT) > 0
        np.testing.assert_array_equal(got.status & REFINE_FLAT, want.status & REFINE_FLAT)
        np.testing.assert_array_equal(got.status[~flat], want.status[~flat])
        np.testing.assert_allclose(got.disparity, want.disparity, rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.score, want.score, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(got.q_left, want.q_left)
        assert 50 < want.ok.sum() < 290  # both kinds present


def test_match_sift_rejects_bad_input():
    a = np.zeros((50, 60), np.uint8)
    with pytest.raises(InputError, match="differ in size"):
        match_sift(a, np.zeros((50, 61), np.uint8))
    with pytest.raises(InputError, match="scale_rule"):
        match_sift(a, a, scale_rule="size")
    with pytest.raises(InputError, match="mask shape"):
        match_sift(a, a, mask_left=np.ones((5, 5)))
    empty = match_sift(a, a)  # a blank pair: no keypoints, no matches, no error
    assert empty.counts["matches"] == 0 and empty.q_left.shape == (0, 2)


# --------------------------------------------------------------------------- planes

N_TRUE = np.array([0.2, -0.3, -1.0]) / np.linalg.norm([0.2, -0.3, -1.0])
C_TRUE = np.array([0.05, -0.02, 0.8])  # a plane 0.8 m in front of the camera, facing it


def _plane_points(seed, n=200, noise=0.0, outliers=0.0):
    rng = np.random.default_rng(seed)
    u = np.cross(N_TRUE, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(N_TRUE, u)
    a, b = rng.uniform(-0.1, 0.1, (2, n))
    p = C_TRUE + a[:, None] * u + b[:, None] * v + noise * rng.standard_normal((n, 1)) * N_TRUE
    k = int(outliers * n)  # clutter on the camera's side of the plane, 5-60 mm above it
    p[:k] += rng.uniform(0.005, 0.06, (k, 1)) * N_TRUE + rng.normal(0, 0.01, (k, 3))
    return p


def _angle_deg(n):
    return float(np.degrees(np.arccos(np.clip(abs(np.asarray(n) @ N_TRUE), 0, 1))))


FITS = {  # jitted: one compilation per shape instead of one per operation
    "svd": jax.jit(fit_plane_svd),
    "homogeneous": jax.jit(fit_plane_homogeneous),
    "robust": jax.jit(lambda p, **kw: fit_plane_robust(jax.random.key(3), p, **kw)),
}


@pytest.mark.parametrize("name", list(FITS))
def test_plane_fits_are_exact_without_noise(name):
    p = _plane_points(0)
    fit = FITS[name](p)
    assert bool(fit.ok) and int(fit.n_points) == len(p)
    np.testing.assert_allclose(np.asarray(fit.normal), N_TRUE, atol=1e-9)  # faces the camera
    np.testing.assert_allclose(float(fit.offset), -N_TRUE @ C_TRUE, atol=1e-9)
    assert float(fit.normal @ fit.centroid) < 0 and float(fit.rms_m) < 1e-12


def test_robust_plane_survives_outliers_plain_svd_does_not():
    p = _plane_points(1, noise=0.001, outliers=0.2)
    robust = fit_plane_robust(jax.random.key(0), p, threshold_m=0.003)
    plain = fit_plane_svd(p)
    print(
        f"normal error: robust {_angle_deg(robust.normal):.3f} deg, svd"
        f" {_angle_deg(plain.normal):.3f} deg, homogeneous"
        f" {_angle_deg(fit_plane_homogeneous(p).normal):.3f} deg"
    )
    assert _angle_deg(robust.normal) < 0.5
    assert _angle_deg(plain.normal) > 0.5
    assert abs(float(robust.rms_m) - 0.001) < 0.0004
    assert int(robust.n_points) >= 0.75 * len(p)
    huber = fit_plane_robust(jax.random.key(0), p, threshold_m=0.003, loss="huber")
    assert _angle_deg(huber.normal) < _angle_deg(plain.normal)


def test_plane_fits_flag_degenerate_input_never_nan():
    ones = np.ones(20)
    nan = _plane_points(2, n=20)
    nan[3] = np.nan
    cases = {  # all (20, 3) with weights: one compilation per fit
        "collinear": (np.outer(np.linspace(0.1, 0.5, 20), [1.0, 2.0, 3.0]), ones, PLANE_DEGENERATE),
        "coincident": (np.tile([0.1, 0.2, 0.9], (20, 1)), ones, PLANE_DEGENERATE),
        "two points": (_plane_points(0, n=20), np.r_[1.0, 1.0, np.zeros(18)], PLANE_FEW),
        "no weight": (_plane_points(0, n=20), np.zeros(20), PLANE_FEW),
    }
    for name, fit_fn in FITS.items():
        for case, (p, w, flag) in cases.items():
            r = fit_fn(p, weights=w)
            assert int(r.status) & flag and not bool(r.ok), (name, case, int(r.status))
            assert np.all(np.isfinite(np.asarray(r.normal))), (name, case)
            assert np.isfinite(float(r.rms_m)) and np.isfinite(float(r.offset)), (name, case)
        # a non-finite point is dropped, as a zero weight
        r, ref = fit_fn(nan, weights=ones), fit_fn(nan, weights=np.r_[ones[:3], 0.0, ones[4:]])
        assert bool(r.ok) and int(r.n_points) == 19
        np.testing.assert_allclose(np.asarray(r.normal), np.asarray(ref.normal), atol=1e-12)


def test_plane_fits_jit_equals_eager_and_vmap_equals_loop():
    P = np.stack([_plane_points(s, n=60, noise=0.001, outliers=0.1) for s in range(4)])
    keys = jax.random.split(jax.random.key(5), 4)
    for name, fn in (("svd", fit_plane_svd), ("homogeneous", fit_plane_homogeneous)):
        batch = jax.vmap(fn)(P)
        jitted = jax.jit(fn)(P[0])
        for i in range(4):
            one = fn(P[i])
            np.testing.assert_allclose(batch.normal[i], one.normal, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(batch.rms_m[i], one.rms_m, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(jitted.normal, fn(P[0]).normal, atol=1e-12)
    batch = jax.jit(jax.vmap(fit_plane_robust))(keys, P)
    for i in range(4):
        one = fit_plane_robust(keys[i], P[i])
        np.testing.assert_allclose(batch.normal[i], one.normal, atol=1e-10)
        np.testing.assert_array_equal(batch.inliers[i], one.inliers)


# ------------------------------------------------------- chessboard pairs, real data


@pytest.fixture(scope="module")
def chessboard_rig():
    from binjax.calib import calibrate_images
    from binjax.targets import load_target

    d = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    d = d / "opencv_stereo_chessboard"
    if not d.is_dir():
        pytest.skip(f"real data not available: {d} does not exist")
    target = load_target("chessboard_9x6_25mm")
    patterns = [str(d / "left*.jpg"), str(d / "right*.jpg")]
    cal, _ = calibrate_images(target, patterns, lensmodel="opencv5", progress=False)
    return d, target, cal


def test_chessboard_corners_by_eq1_are_25mm_apart_and_planar(chessboard_rig):
    from binjax.detect import detect

    d, target, cal = chessboard_rig
    cam0, cam1 = cal.cameras
    rect = rectify(cam0, cam1)
    maps = rectification_maps(cam0, cam1, rect)
    rectified = []
    for name, (mx, my) in zip(("left01.jpg", "right01.jpg"), maps, strict=True):
        img = cv2.imread(str(d / name), cv2.IMREAD_GRAYSCALE)
        rectified.append(cv2.remap(img, np.asarray(mx), np.asarray(my), cv2.INTER_LINEAR))
    det = [detect(img, target) for img in rectified]
    assert all(x.ok for x in det)
    f, b = rect.camera0.intrinsics[0], rect.baseline_m
    cl, cr = rect.camera0.intrinsics[2:4], rect.camera1.intrinsics[2:4]
    tri = jax.vmap(triangulate_rectified, in_axes=(0, 0, None, None, None, None))
    res = tri(jnp.asarray(det[0].q), jnp.asarray(det[1].q), f, b, cl, cr)
    assert bool(jnp.all(res.ok))
    P = np.asarray(res.p_rect0).reshape(target.rows, target.cols, 3)
    spacing = np.concatenate([np.linalg.norm(np.diff(P, axis=a), axis=-1).ravel() for a in (0, 1)])
    plane = fit_plane_svd(P.reshape(-1, 3))
    print(
        f"left01: {len(spacing)} spacings, mean {1e3 * spacing.mean():.3f} mm, median"
        f" {1e3 * np.median(spacing):.3f} mm; plane RMS {1e3 * float(plane.rms_m):.3f} mm;"
        f" z {P[..., 2].mean():.3f} m"
    )
    # measured: mean 25.027 mm (0.11 %), median 25.035 mm, plane RMS 0.43 mm, z 0.38 m
    assert abs(spacing.mean() / 0.025 - 1) < 0.003
    assert abs(np.median(spacing) / 0.025 - 1) < 0.003
    assert bool(plane.ok) and float(plane.rms_m) <= 0.0005


# ------------------------------------------------------------------------------ CLI


def _run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_middlebury_writes_matches_with_plausible_depth(middlebury, tmp_path, capsys):
    scene = middlebury / "Teddy"
    out = tmp_path / "st"
    args = ["stereo", "--left", str(scene / "im0.png"), "--right", str(scene / "im1.png")]
    rc, text, err = _run(
        [*args, "--middlebury", str(scene / "calib.txt"), "--out", str(out)], capsys
    )
    assert rc == 0, err
    assert (out / "matches.csv").read_text().splitlines()[0] == (
        "x_left,y_left,x_right,y_right,disparity,x,y,z"
    )
    a = np.loadtxt(out / "matches.csv", delimiter=",", skiprows=1)
    report = json.loads((out / "report.json").read_text())
    assert report["n_matches"] == len(a) > 200 and 0 < report["time_s"] < 30
    # Teddy's calib.txt: f 1500 px, cx 199 / 251, cy 187, doffs 52 px, baseline 80 mm
    f, doffs, b = 1500.0, 52.0, 0.080
    gt = read_pfm(scene / "disp0GT.pfm")
    ix = np.rint(a[:, :2]).astype(int)
    g = gt[ix[:, 1], ix[:, 0]]
    known = np.isfinite(g)
    z_gt = f * b / (g[known] + doffs)
    assert np.median(np.abs(a[known, 7] / z_gt - 1)) < 0.003  # within 0.3 % of the truth
    np.testing.assert_allclose(a[:, 7], f * b / (a[:, 4] + doffs), rtol=1e-5)
    np.testing.assert_allclose(a[:, 5], (a[:, 0] - 199.0) * a[:, 7] / f, atol=2e-5)
    np.testing.assert_allclose(a[:, 4], a[:, 0] - a[:, 2], atol=2e-4)
    assert np.all((a[:, 7] > 1.0) & (a[:, 7] < 3.0))


def test_cli_rig_rectifies_and_triangulates(chessboard_rig, tmp_path, capsys):
    from binjax.io import write_cameramodel

    d, _, cal = chessboard_rig
    rig = tmp_path / "rig"
    rig.mkdir()
    for k, cam in enumerate(cal.cameras):
        write_cameramodel(rig / f"camera-{k}.cameramodel", cam)
    out = tmp_path / "st"
    rc, _, err = _run(
        [
            "stereo",
            "--left",
            str(d / "left01.jpg"),
            "--right",
            str(d / "right01.jpg"),
            "--rig",
            str(rig),
            "--out",
            str(out),
        ],
        capsys,
    )
    assert rc == 0, err
    a = np.loadtxt(out / "matches.csv", delimiter=",", skiprows=1)
    assert len(a) > 50
    # the board is 0.38 m away (test above), the wall behind it farther
    assert 0.3 < np.median(a[:, 7]) < 1.5 and np.percentile(a[:, 7], 5) > 0.2
    assert np.median(np.abs(a[:, 1] - a[:, 3])) < 0.5  # rectified rows agree


def test_cli_bad_input_one_error_line_nothing_written(middlebury, tmp_path, capsys):
    t, a = middlebury / "Teddy", middlebury / "Adirondack"
    junk = tmp_path / "junk.png"
    junk.write_text("not an image")
    empty_rig = tmp_path / "rig"
    empty_rig.mkdir()
    cases = [
        (
            ["--left", t / "im0.png", "--right", a / "im1.png", "--middlebury", t / "calib.txt"],
            "image size",
        ),
        (["--left", t / "im0.png", "--right", t / "im1.png", "--rig", empty_rig], "camera-0"),
        (
            ["--left", junk, "--right", t / "im1.png", "--middlebury", t / "calib.txt"],
            "not an image",
        ),
        (
            [
                "--left",
                t / "im0.png",
                "--right",
                t / "missing.png",
                "--middlebury",
                t / "calib.txt",
            ],
            "no such file",
        ),
        (["--left", t / "im0.png", "--right", t / "im1.png", "--middlebury", junk], "calib"),
    ]
    for i, (args, words) in enumerate(cases):
        out = tmp_path / f"out{i}"
        rc, _, err = _run(["stereo", *map(str, args), "--out", str(out)], capsys)
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1 and lines[0].startswith("binjax: error:"), err
        assert words in lines[0]
        assert not out.exists()
    assert sorted(os.listdir(tmp_path)) == ["junk.png", "rig"]
