"""binjax.detect: synthetic round trips through rendered targets, and real chessboard images."""

from pathlib import Path

import cv2
import numpy as np
import pytest

from binjax.detect import MIN_CHARUCO_CORNERS, Detection, detect, detect_images
from binjax.errors import InputError
from binjax.targets import load_target, render_image, render_target

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
OPENCV_DIR = REALDATA / "opencv_stereo_chessboard"
VISP_DIR = REALDATA / "visp_franka_handeye" / "eye-in-hand"

DPI, MARGIN = 60, 0.02
# Detection.attempt of a clean synthetic view: each kind's first attempt
ATTEMPT = {
    "chessboard": "findChessboardCorners",
    "charuco": "CharucoDetector",
    "circles": "default/dark",
    "asymmetric_circles": "default/dark",
}


def _warp(img: np.ndarray, q: np.ndarray, *, blur: float = 1.0):
    """Warp a rendered target by a fixed mild homography; return (image, q warped)."""
    h, w = img.shape
    src = np.float32([[0, 0], [w, 0], [w, h], [0, h]]) - 0.5  # outer corners, pixel centres
    dst = np.float32([[60, 40], [1.1 * w + 50, 70], [1.05 * w + 80, 1.05 * h + 60], [30, h + 50]])
    H = cv2.getPerspectiveTransform(src, dst - 0.5)
    size = (int(1.2 * w) + 100, int(1.2 * h) + 100)
    out = cv2.warpPerspective(img, H, size, flags=cv2.INTER_LINEAR, borderValue=255)
    if blur:
        out = cv2.GaussianBlur(out, (0, 0), blur)  # a camera's blur; also what cornerSubPix likes
    return out, cv2.perspectiveTransform(q.reshape(-1, 1, 2), H).reshape(-1, 2)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """name -> (warped image read back from the rendered PNG, reference pixel positions)."""
    out = {}
    tmp = tmp_path_factory.mktemp("render")
    for name in (
        "chessboard_9x6_25mm",
        "charuco_7x5_30mm",
        "circles_7x6_30mm",
        "asymmetric_circles_4x11_20mm",
    ):
        png = render_target(name, tmp / f"{name}.png", dpi=DPI, margin_m=MARGIN)
        img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
        rendered, q = render_image(name, dpi=DPI, margin_m=MARGIN)
        np.testing.assert_array_equal(img, rendered)
        out[name] = _warp(img, q)
    return out


@pytest.mark.parametrize(
    "name",
    ["chessboard_9x6_25mm", "charuco_7x5_30mm", "circles_7x6_30mm", "asymmetric_circles_4x11_20mm"],
)
def test_round_trip_render_warp_detect(synthetic, name):
    image, ref = synthetic[name]
    t = load_target(name)
    d = detect(image, t, name="synthetic.png")
    assert d.ok, d.reason
    assert d.attempt == ATTEMPT[t.kind]
    assert d.name == "synthetic.png" and d.imagersize == (image.shape[1], image.shape[0])
    assert d.q.dtype == np.float64 and d.ids.dtype == np.int64
    assert d.q.shape == (len(t.points), 2)  # the whole board is visible
    np.testing.assert_array_equal(d.ids, np.arange(len(t.points)))
    err = np.linalg.norm(d.q - ref[d.ids], axis=1)
    assert err.max() < 0.1, f"max corner error {err.max():.3f} px"


@pytest.mark.parametrize("name", ["circles_7x6_30mm", "asymmetric_circles_4x11_20mm"])
def test_light_circles_on_dark(synthetic, name):
    image, ref = synthetic[name]
    d = detect(255 - image, name)
    assert d.ok and d.attempt == "default/light", (d.reason, d.attempt)
    assert np.linalg.norm(d.q - ref[d.ids], axis=1).max() < 0.1


def test_bgr_input_gives_the_same_detection(synthetic):
    image, _ = synthetic["chessboard_9x6_25mm"]
    gray = detect(image, "chessboard_9x6_25mm")
    bgr = detect(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR), "chessboard_9x6_25mm")
    np.testing.assert_array_equal(gray.q, bgr.q)


def test_charuco_partial_board(synthetic):
    image, ref = synthetic["charuco_7x5_30mm"]
    t = load_target("charuco_7x5_30mm")
    cut = image.copy()
    cut[:, image.shape[1] // 2 :] = 255  # hide the right half of the board
    d = detect(cut, t)
    assert d.ok, d.reason
    assert MIN_CHARUCO_CORNERS <= len(d) < len(t.points)
    assert np.all(np.diff(d.ids) > 0) and d.ids.max() < len(t.points)
    assert np.linalg.norm(d.q - ref[d.ids], axis=1).max() < 0.1
    # A sliver of the board: too few corners, and the reason says how many.
    x_first_marker_col = int(ref[:, 0].min()) + 5
    sliver = image.copy()
    sliver[:, x_first_marker_col:] = 255
    d = detect(sliver, t)
    assert not d.ok and len(d) == 0
    assert d.reason.startswith("only ") and f"ChArUco corners (need {MIN_CHARUCO_CORNERS})" in (
        d.reason
    )


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("chessboard_9x6_25mm", "chessboard 9x6 not found"),
        ("charuco_7x5_30mm", "no DICT_5X5_100 ArUco markers found"),
        ("circles_7x6_30mm", "symmetric circle grid 7x6 not found"),
        ("asymmetric_circles_4x11_20mm", "asymmetric circle grid 4x11 not found"),
        ("circle_cube_500mm", "no face of circle_cube_500mm found"),
    ],
)
def test_no_target_in_image_gives_reason(name, reason):
    blank = np.full((240, 320), 200, dtype=np.uint8)
    d = detect(blank, name, name="blank")
    assert not d.ok and d.reason.startswith(reason)
    assert d.q.shape == (0, 2) and d.ids.shape == (0,) and d.imagersize == (320, 240)


def test_bad_image_arrays_raise():
    with pytest.raises(InputError, match="uint8"):
        detect(np.zeros((10, 10), dtype=np.float32), "chessboard_9x6_25mm")
    with pytest.raises(InputError, match="shape"):
        detect(np.zeros((10, 10, 2), dtype=np.uint8), "chessboard_9x6_25mm")


def test_detection_is_frozen():
    d = Detection("a.png", (640, 480), [[1.0, 2.0]], [3])
    assert d.ok and len(d) == 1 and d.q.shape == (1, 2) and d.ids.dtype == np.int64
    assert d.attempt is None
    with pytest.raises(ValueError):
        d.q[0, 0] = 5.0
    with pytest.raises(AttributeError):
        d.reason = "x"
    with pytest.raises(ValueError, match="ids"):
        Detection("a.png", (640, 480), [[1.0, 2.0]], [3, 4])


def test_unreadable_and_missing_files(tmp_path, capsys):
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"not an image")
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    good = tmp_path / "board.png"
    img, _ = render_image("chessboard_9x6_25mm", dpi=DPI, margin_m=MARGIN)
    cv2.imwrite(str(good), cv2.GaussianBlur(img, (0, 0), 1.0))
    paths = [garbage, tmp_path / "missing.png", empty, tmp_path, good]
    ds = detect_images(paths, "chessboard_9x6_25mm", progress=True)
    assert [d.name for d in ds] == [
        "garbage.png",
        "missing.png",
        "empty.jpg",
        tmp_path.name,
        "board.png",
    ]
    for d in ds[:4]:
        assert d.reason == "unreadable image file" and d.imagersize == (0, 0) and len(d) == 0
    assert ds[4].ok and len(ds[4]) == 54
    assert "detecting chessboard_9x6_25mm" in capsys.readouterr().err
    detect_images([good], "chessboard_9x6_25mm", progress=False)
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------- real images


def _need(folder: Path) -> None:
    if not folder.is_dir():
        pytest.skip(f"real test images not found at {folder} (the shared/realdata checkout)")


def test_opencv_sample_chessboards_all_detected():
    _need(OPENCV_DIR)
    paths = sorted(OPENCV_DIR.glob("*.jpg"))
    assert len(paths) == 26
    ds = detect_images(paths, "chessboard_9x6_25mm", progress=False)
    # None of OpenCV's 26 sample images fails; cross-check with a direct OpenCV call.
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    for path, d in zip(paths, ds, strict=True):
        assert d.ok, f"{path.name}: {d.reason}"
        assert d.name == path.name and d.imagersize == (640, 480)
        assert d.q.shape == (54, 2)
        np.testing.assert_array_equal(d.ids, np.arange(54))
        gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        found, corners = cv2.findChessboardCorners(gray, (9, 6), flags=flags)
        assert found
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), criteria)
        np.testing.assert_allclose(d.q, corners.reshape(-1, 2), rtol=0, atol=1e-6)


def test_visp_handeye_chessboards_detected():
    _need(VISP_DIR)
    paths = sorted(VISP_DIR.glob("franka_image-*.png"))
    assert len(paths) == 8
    ds = detect_images(paths, "chessboard_9x6_23.6mm", progress=False)
    for d in ds:
        assert d.ok and len(d) == 54 and d.imagersize == (640, 480), (d.name, d.reason)


# ---------------------------------------------------------------- apriltag

VISP_E2H_DIR = REALDATA / "visp_franka_handeye" / "eye-to-hand"
TAG = "apriltag_36h11_id10_48mm"


def _tag(tag_id: int):
    from binjax.targets import Target

    return Target(
        name=f"tag{tag_id}",
        kind="apriltag",
        cols=1,
        rows=1,
        spacing_m=0.048,
        family="36h11",
        tag_id=tag_id,
    )


@pytest.mark.parametrize(("dpi", "blur"), [(60, 1.0), (100, 1.5), (200, 1.0)])
def test_apriltag_round_trip_render_warp_detect(tmp_path, dpi, blur):
    png = render_target(TAG, tmp_path / "tag.png", dpi=dpi, margin_m=MARGIN)
    img = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    _, q = render_image(TAG, dpi=dpi, margin_m=MARGIN)
    image, ref = _warp(img, q, blur=blur)
    d = detect(image, TAG, name="tag.png")
    assert d.ok, d.reason
    np.testing.assert_array_equal(d.ids, np.arange(4))
    err = np.linalg.norm(d.q - ref[d.ids], axis=1)
    assert err.max() < 0.1, f"max corner error {err.max():.3f} px"


def test_apriltag_ids_follow_the_tag_when_the_image_turns():
    img, q = render_image(TAG, dpi=100, margin_m=MARGIN)
    img = cv2.GaussianBlur(img, (0, 0), 1.0)
    h, w = img.shape
    turned = cv2.rotate(img, cv2.ROTATE_90_CLOCKWISE)  # (x, y) -> (h - 1 - y, x)
    q_turned = np.stack([h - 1 - q[:, 1], q[:, 0]], axis=1)
    d = detect(turned, TAG)
    assert d.ok, d.reason
    err = np.linalg.norm(d.q - q_turned[d.ids], axis=1)
    assert err.max() < 0.1, err
    assert d.q[0, 0] > d.q[3, 0]  # the tag's top-left corner is now at the top right


def test_apriltag_not_found_reasons():
    blank = np.full((240, 320), 200, dtype=np.uint8)
    d = detect(blank, TAG)
    assert not d.ok and d.reason == "AprilTag 36h11 id 10 not found (found ids [])"
    other, _ = render_image(_tag(3), dpi=60, margin_m=MARGIN)
    d = detect(cv2.GaussianBlur(other, (0, 0), 1.0), TAG)
    assert d.reason == "AprilTag 36h11 id 10 not found (found ids [3])"
    tag, _ = render_image(TAG, dpi=60, margin_m=MARGIN)
    two = cv2.GaussianBlur(np.hstack([tag, tag]), (0, 0), 1.0)
    d = detect(two, TAG)
    assert not d.ok and d.reason.startswith("AprilTag 36h11 id 10 seen 2 times")


def test_visp_eye_to_hand_apriltag_detected_in_every_image():
    _need(VISP_E2H_DIR)
    paths = sorted(VISP_E2H_DIR.glob("franka_image-*.png"))
    assert len(paths) == 8
    ds = detect_images(paths, TAG, progress=False)
    # cross-check with a direct cv2.aruco call (cornerSubPix only): same tag, same corner
    # order; binjax's edge-line refinement moves each corner by well under a pixel.
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    detector = cv2.aruco.ArucoDetector(dictionary, params)
    import xml.etree.ElementTree as ET

    t = load_target(TAG)
    cam = ET.parse(VISP_E2H_DIR / "franka_camera.xml").getroot().find("camera/model")
    fx, fy, cx, cy = (float(cam.find(k).text) for k in ("px", "py", "u0", "v0"))
    K = np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1.0]])
    shifts = []
    for path, d in zip(paths, ds, strict=True):
        assert d.ok, f"{path.name}: {d.reason}"
        assert d.imagersize == (640, 480) and len(d) == 4
        np.testing.assert_array_equal(d.ids, np.arange(4))
        corners, ids, _ = detector.detectMarkers(cv2.imread(str(path), cv2.IMREAD_GRAYSCALE))
        assert ids is not None and list(ids.ravel()) == [10], (path.name, ids)
        ref = corners[0].reshape(4, 2)
        shift = np.linalg.norm(d.q - ref, axis=1)
        shifts.append(shift.max())
        assert shift.max() < 1.0, (path.name, shift)
        # target.points in ids order fit the corners through ViSP's intrinsics (no distortion)
        ok, rvec, tvec = cv2.solvePnP(t.points, d.q, K, None, flags=cv2.SOLVEPNP_IPPE)
        assert ok and tvec[2, 0] > 0.05  # in front of the camera
        q_fit = cv2.projectPoints(t.points, rvec, tvec, K, None)[0].reshape(4, 2)
        assert np.sqrt(np.mean(np.sum((q_fit - d.q) ** 2, axis=1))) < 1.0, path.name
    print(f"AprilTag corners vs cv2.aruco cornerSubPix: max shift {max(shifts):.3f} px")


# ---------------------------------------------------------------- circle grids, 6-60 px circles
#
# Rendered here, independently of binjax.targets and binjax.synth: a circle's area coverage
# of each pixel is sampled SSxSS times through the exact inverse homography (so the circles
# are exact perspective ellipses), then a camera's blur and noise. The truth is the projected
# circle centre. Dark specks 2-3.5 px across (dust, print texture) lie near the grid, clear of
# the circles: OpenCV's default SimpleBlobDetector (minArea 25 px) ignores them, binjax's old
# first detector (minArea 8 px) did not, and findCirclesGrid then failed or took a speck.

CIRCLE_GRIDS = ["circles_7x6_30mm", "asymmetric_circles_4x11_20mm"]
# (circle diameter px, (tilt about x, about y, roll) deg, number of specks), one per view
CIRCLE_VIEWS = [
    (6.0, (10, -15, 5), 12),
    (8.0, (-25, 10, -10), 9),
    (11.0, (20, 25, 15), 14),
    (15.0, (-15, -30, -5), 10),
    (20.0, (30, 5, 10), 15),
    (27.0, (-5, 20, -20), 8),
    (36.0, (15, -20, 25), 11),
    (47.0, (-30, -10, 0), 13),
    (60.0, (5, 15, -10), 12),
]
BLACK, WHITE = 30.0, 235.0


def _old_first_detector() -> cv2.SimpleBlobDetector:
    """binjax's blob detector before the fix, which detect() used first: minArea 8 px."""
    params = cv2.SimpleBlobDetector_Params()
    params.minArea = 8.0
    return cv2.SimpleBlobDetector_create(params)


def _grid_flags(t) -> int:
    return cv2.CALIB_CB_SYMMETRIC_GRID if t.kind == "circles" else cv2.CALIB_CB_ASYMMETRIC_GRID


def _apply_h(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    """(N, 2) points through the 3x3 homography H."""
    p = p @ H[:, :2].T + H[:, 2]
    return p[:, :2] / p[:, 2:]


def _add_disc(cover: np.ndarray, inside, x0: int, y0: int, x1: int, y1: int, ss: int) -> None:
    """Add to ``cover`` (H, W) the area coverage over pixels [x0, x1) x [y0, y1) of the set
    where ``inside(x, y)`` (pixel-centre coordinates, (M,) arrays -> (M,) bool), ss x ss
    samples per pixel."""
    sub = (np.arange(ss) + 0.5) / ss - 0.5
    xs = (np.arange(x0, x1)[:, None] + sub).ravel()
    ys = (np.arange(y0, y1)[:, None] + sub).ravel()
    X, Y = np.meshgrid(xs, ys)
    hit = inside(X.ravel(), Y.ravel()).reshape(y1 - y0, ss, x1 - x0, ss)
    cover[y0:y1, x0:x1] += hit.mean(axis=(1, 3))


def _circle_grid_view(t, diam_px: float, angles_deg, n_specks: int, seed: int):
    """A (H, W) uint8 view of circle-grid target ``t`` (dark circles on white): mean circle
    diameter ``diam_px`` px, plane turned by ``angles_deg`` (about x, y, then z), at least
    640x512 px and 40 px of margin, blur sigma 0.7 px, noise sigma 1.5 grey levels, and
    ``n_specks`` dark discs 2-3.5 px across within one circle diameter of the grid, 3 px or
    more clear of every circle. Returns (image, q): q (N, 2) px, the projected centres of
    ``t.points`` (pixel-centre convention)."""
    rng = np.random.default_rng(seed)
    a, b, g = np.radians(angles_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
    R = Rz @ Ry @ Rx
    f = max(800.0, 35.0 * diam_px)  # px; keeps the field of view near 40 degrees
    r = t.diameter_m / 2
    centre = t.points[:, :2].mean(axis=0)
    z = f * t.diameter_m / diam_px
    H = np.diag([f, f, 1.0]) @ np.column_stack(
        [R[:, 0], R[:, 1], R @ np.array([-centre[0], -centre[1], 0.0]) + [0.0, 0.0, z]]
    )
    phi = np.linspace(0.0, 2 * np.pi, 64, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi)], axis=1)
    rims = np.stack([_apply_h(H, p[:2] + r * ring) for p in t.points])  # (N, 64, 2)
    lo, hi = rims.reshape(-1, 2).min(axis=0), rims.reshape(-1, 2).max(axis=0)
    W = max(int(np.ceil(hi[0] - lo[0])) + 80, 640)
    Ht = max(int(np.ceil(hi[1] - lo[1])) + 80, 512)
    shift = np.array([W, Ht]) / 2 - (lo + hi) / 2 + rng.uniform(-0.5, 0.5, 2)
    H = np.array([[1, 0, shift[0]], [0, 1, shift[1]], [0, 0, 1.0]]) @ H
    Hinv = np.linalg.inv(H)
    rims += shift
    lo, hi = lo + shift, hi + shift
    ss = 8 if diam_px < 20 else 4
    cover = np.zeros((Ht, W))
    for p, rim in zip(t.points, rims, strict=True):
        x0, y0 = np.floor(rim.min(axis=0)).astype(int) - 1
        x1, y1 = np.ceil(rim.max(axis=0)).astype(int) + 2

        def in_circle(x, y, p=p):
            uv = _apply_h(Hinv, np.column_stack([x, y]))
            return np.sum((uv - p[:2]) ** 2, axis=1) < r * r

        _add_disc(cover, in_circle, x0, y0, x1, y1, ss)
    specks: list[np.ndarray] = []
    box_lo, box_hi = np.maximum(lo - diam_px, 8), np.minimum(hi + diam_px, [W - 8, Ht - 8])
    while len(specks) < n_specks:
        c, d = rng.uniform(box_lo, box_hi), rng.uniform(2.0, 3.5)
        uv = _apply_h(Hinv, c[None])[0]
        clear = np.linalg.norm(rims.reshape(-1, 2) - c, axis=1).min() >= d / 2 + 3
        outside = np.linalg.norm(t.points[:, :2] - uv, axis=1).min() > r
        if not (clear and outside) or any(np.linalg.norm(c - s) < 8 for s in specks):
            continue
        specks.append(c)
        x0, y0 = np.floor(c - d / 2).astype(int) - 1
        x1, y1 = np.ceil(c + d / 2).astype(int) + 2
        _add_disc(cover, lambda x, y, c=c, d=d: (x - c[0]) ** 2 + (y - c[1]) ** 2 < d * d / 4,
                  x0, y0, x1, y1, 8)  # fmt: skip
    img = WHITE + (BLACK - WHITE) * np.clip(cover, 0.0, 1.0)
    img = cv2.GaussianBlur(img, (0, 0), 0.7) + rng.normal(0.0, 1.5, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8), _apply_h(H, t.points[:, :2])


@pytest.fixture(scope="module")
def circle_views():
    """target name -> list of (image, truth q (N, 2) px), one per CIRCLE_VIEWS entry."""
    return {
        name: [
            _circle_grid_view(load_target(name), diam, angles, n, seed)
            for seed, (diam, angles, n) in enumerate(CIRCLE_VIEWS)
        ]
        for name in CIRCLE_GRIDS
    }


@pytest.mark.parametrize("name", CIRCLE_GRIDS)
def test_circle_grids_found_wherever_opencv_defaults_find_them(circle_views, name):
    """Every view plain ``cv2.findCirclesGrid`` (OpenCV's default blob detector) finds,
    binjax finds, with OpenCV's very centres, and all ids. Centres against the truth, over all
    views binjax finds: median < 0.1 px, 95th percentile < 0.25 px, max < 1 px.

    Measured (both targets, 18 views, 774 centres): median 0.05 px, 95th percentile 0.16 px,
    max 0.86 px. The error grows with the circles (0.02 px median at 6-11 px, 0.10-0.15 px at
    36-60 px) as blob centroids are not perspective-corrected; the max is one 6 px circle
    whose contour a speck beside it joins at the lighter thresholds (OpenCV's own result)."""
    t = load_target(name)
    n_opencv, errors = 0, []
    for k, (image, truth) in enumerate(circle_views[name]):
        found, centers = cv2.findCirclesGrid(image, (t.cols, t.rows), flags=_grid_flags(t))
        d = detect(image, t)
        if found:
            n_opencv += 1
            assert d.ok, f"view {k} ({CIRCLE_VIEWS[k]}): OpenCV finds it, binjax: {d.reason}"
            assert d.attempt == "default/dark"
            np.testing.assert_allclose(d.q, centers.reshape(-1, 2), rtol=0, atol=1e-9)
        if d.ok:
            np.testing.assert_array_equal(d.ids, np.arange(len(t.points)))
            errors.append(np.linalg.norm(d.q - truth, axis=1))
    assert n_opencv >= 7, f"OpenCV's defaults found only {n_opencv} of {len(CIRCLE_VIEWS)}"
    errors = np.concatenate(errors)
    p50, p95, top = np.median(errors), np.percentile(errors, 95), errors.max()
    print(f"{name}: median {p50:.3f} px, 95th percentile {p95:.3f} px, max {top:.3f} px")
    assert p50 < 0.1 and p95 < 0.25 and top < 1.0


@pytest.mark.parametrize(
    ("name", "view"), [("asymmetric_circles_4x11_20mm", 2), ("circles_7x6_30mm", 2)]
)
def test_specks_that_broke_the_old_settings_are_ignored(circle_views, name, view):
    """An 11 px circle view with 14 specks: the old first detector (minArea 8 px) sees the
    specks as blobs too; with it findCirclesGrid fails (asymmetric grid) or pulls grid points
    several px towards specks (symmetric grid). OpenCV's defaults see only the circles, and so
    does binjax now: every centre within 0.1 px of the truth (measured: 0.04 px)."""
    t = load_target(name)
    image, truth = circle_views[name][view]
    n = len(t.points)
    assert len(cv2.SimpleBlobDetector_create().detect(image)) == n
    assert len(_old_first_detector().detect(image)) >= n + 8
    found, old = cv2.findCirclesGrid(
        image, (t.cols, t.rows), flags=_grid_flags(t), blobDetector=_old_first_detector()
    )
    assert not found or np.linalg.norm(old.reshape(-1, 2) - truth, axis=1).max() > 1.0
    d = detect(image, t)
    assert d.ok and d.attempt == "default/dark", (d.reason, d.attempt)
    assert np.linalg.norm(d.q - truth[d.ids], axis=1).max() < 0.1


def test_circle_grid_fallbacks_wide_then_clustering(circle_views):
    """Views OpenCV's defaults miss: 4 px circles (blob area under the default minArea 25 px)
    need the wide detector; a 47 px asymmetric view with 13 specks (findCirclesGrid's grid
    search fails with either detector) needs CALIB_CB_CLUSTERING. Centres within 0.1 px and
    0.3 px of the truth (measured: 0.06 px, 0.26 px)."""
    t = load_target("asymmetric_circles_4x11_20mm")
    size, flags = (t.cols, t.rows), _grid_flags(t)
    tiny, truth = _circle_grid_view(t, 4.0, (10, -15, 5), 0, seed=1)
    assert not cv2.findCirclesGrid(tiny, size, flags=flags)[0]
    d = detect(tiny, t)
    assert d.ok and d.attempt == "wide/dark", (d.reason, d.attempt)
    assert np.linalg.norm(d.q - truth, axis=1).max() < 0.1
    image, truth = circle_views[t.name][7]
    assert not cv2.findCirclesGrid(image, size, flags=flags)[0]
    assert not cv2.findCirclesGrid(image, size, flags=flags, blobDetector=_old_first_detector())[0]
    d = detect(image, t)
    assert d.ok and d.attempt == "default+clustering/dark", (d.reason, d.attempt)
    np.testing.assert_array_equal(d.ids, np.arange(len(t.points)))
    assert np.linalg.norm(d.q - truth, axis=1).max() < 0.3


@pytest.mark.parametrize("roll_deg", [60, 90, -100])
def test_symmetric_grid_turned_in_the_image_is_not_numbered_mirror_wise(roll_deg):
    """A 7x6 grid turned 50-130 degrees in the image: cv2.findCirclesGrid numbers it mirror-wise
    (a reflection of target.points, which no pose can fit); binjax's ids follow the target,
    or its 180-degree turn (the symmetric grid's own ambiguity): within 0.1 px of the truth
    (measured: 0.03 px)."""
    t = load_target("circles_7x6_30mm")
    image, truth = _circle_grid_view(t, 12.0, (15, -10, roll_deg), 0, seed=1)

    def signed_area(q):  # corner quadrilateral, row by row; > 0 as target.points (x right, y down)
        c = q[[0, t.cols - 1, len(q) - 1, len(q) - t.cols]]
        return np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])

    found, centers = cv2.findCirclesGrid(image, (t.cols, t.rows), flags=_grid_flags(t))
    assert found and signed_area(centers.reshape(-1, 2)) < 0 < signed_area(truth)
    d = detect(image, t)
    assert d.ok and d.attempt == "default/dark", (d.reason, d.attempt)
    assert signed_area(d.q) > 0
    err = min(np.linalg.norm(d.q - ref, axis=1).max() for ref in (truth, truth[::-1]))
    assert err < 0.1, err
