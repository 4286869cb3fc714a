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
    assert d.ok, d.reason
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
        ("circle_cube_500mm", "circle_cube detection not supported yet"),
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
