"""binjax.targets: the shipped calib_targets, the YAML schema's validation, printable renders."""

import re
import shutil
import struct
import subprocess
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from binjax.errors import BinjaxError
from binjax.targets import (
    CUBE_FACES,
    Target,
    TargetError,
    list_targets,
    load_target,
    render_image,
    render_target,
)

REPO_TARGETS = Path(__file__).resolve().parents[1] / "calib_targets"
SHIPPED = sorted(p.stem for p in REPO_TARGETS.glob("*.yaml"))
INCH = 0.0254


def test_shipped_targets_are_the_documented_ones():
    assert set(SHIPPED) >= {
        "chessboard_9x6_25mm",
        "chessboard_9x6_23.6mm",
        "charuco_7x5_30mm",
        "circles_7x6_30mm",
        "asymmetric_circles_4x11_20mm",
        "circle_cube_500mm",
    }
    assert set(SHIPPED) <= set(list_targets())


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_target_loads(name):
    path = REPO_TARGETS / f"{name}.yaml"
    assert path.read_text().startswith("# "), "each target file starts with a comment header"
    t = load_target(name)
    assert t.name == name and t.source == path
    assert load_target(path) == t and load_target(str(path)) == t
    pts = t.points
    assert pts.dtype == np.float64 and pts.ndim == 2 and pts.shape[1] == 3
    assert not pts.flags.writeable
    if t.planar:
        assert np.all(pts[:, 2] == 0)


def test_chessboard_points_are_row_major_x_fastest():
    t = load_target("chessboard_9x6_25mm")
    assert (t.kind, t.cols, t.rows, t.spacing_m) == ("chessboard", 9, 6, 0.025)
    assert t.points.shape == (54, 3)
    i, j = np.divmod(np.arange(54), 9)
    np.testing.assert_array_equal(t.points, np.stack([j * 0.025, i * 0.025, 0 * i], axis=1))
    assert load_target("chessboard_9x6_23.6mm").spacing_m == 0.0236


def test_asymmetric_points_follow_opencv_formula():
    t = load_target("asymmetric_circles_4x11_20mm")
    assert (t.cols, t.rows, t.spacing_m) == (4, 11, 0.02)
    expected = [((2 * j + i % 2) * 0.02, i * 0.02, 0.0) for i in range(11) for j in range(4)]
    np.testing.assert_allclose(t.points, expected, rtol=0, atol=1e-15)


def test_circle_grid_points():
    t = load_target("circles_7x6_30mm")
    expected = [(j * 0.03, i * 0.03, 0.0) for i in range(6) for j in range(7)]
    np.testing.assert_allclose(t.points, expected, rtol=0, atol=1e-15)


def test_charuco_points_equal_opencv_board_corners():
    t = load_target("charuco_7x5_30mm")
    assert (t.dictionary, t.marker_m) == ("DICT_5X5_100", 0.022)
    board = t.charuco_board()
    assert board.getChessboardSize() == (7, 5)
    ref = np.asarray(board.getChessboardCorners(), dtype=np.float64)
    assert t.points.shape == (24, 3)
    np.testing.assert_allclose(t.points, ref, rtol=0, atol=1e-7)  # OpenCV's are float32


def test_circle_cube_points_lie_on_three_faces():
    t = load_target("circle_cube_500mm")
    assert not t.planar
    assert (t.size_m, t.cols * t.rows * len(t.faces)) == (0.5, 45)
    pts = t.points
    assert pts.shape == (45, 3)
    d, L = t.diameter_m, t.size_m
    for k, face in enumerate(t.faces):
        p = pts[15 * k : 15 * (k + 1)]
        origin, u, v = (np.array(a, dtype=float) for a in CUBE_FACES[face])
        normal = np.cross(u, v)
        # On the face plane, circles fully inside the face.
        np.testing.assert_allclose((p - origin * L) @ normal, 0, atol=1e-15)
        ab = (p - origin * L) @ np.stack([u, v], axis=1)
        assert np.all(ab >= d / 2) and np.all(ab <= L - d / 2)
        # Row-major along u then v, spacing_m apart.
        np.testing.assert_allclose(np.diff(p[:5], axis=0), np.tile(u * t.spacing_m, (4, 1)))
        np.testing.assert_allclose(p[5] - p[0], v * t.spacing_m, atol=1e-15)
        # u x v is the inward normal: the cube's centre is on its positive side.
        assert (np.full(3, L / 2) - origin * L) @ normal > 0


def test_target_is_frozen_and_validates_on_construction():
    t = load_target("chessboard_9x6_25mm")
    with pytest.raises(AttributeError):
        t.cols = 3
    with pytest.raises(TargetError, match="spacing_m"):
        Target(name="x", kind="chessboard", cols=9, rows=6, spacing_m=0.0)
    assert issubclass(TargetError, BinjaxError)


def test_load_from_cwd_calib_targets(tmp_path, monkeypatch):
    (tmp_path / "calib_targets").mkdir()
    (tmp_path / "calib_targets" / "my_board.yaml").write_text(
        "# test board\nname: my_board\nkind: chessboard\ncols: 5\nrows: 4\nspacing_m: 0.01\n"
    )
    monkeypatch.chdir(tmp_path)
    assert "my_board" in list_targets() and "chessboard_9x6_25mm" in list_targets()
    assert load_target("my_board").points.shape == (20, 3)


def test_unknown_name_lists_available_targets():
    with pytest.raises(TargetError) as e:
        load_target("no_such_board")
    assert "no_such_board" in str(e.value) and "chessboard_9x6_25mm" in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(TargetError, match="no such target file"):
        load_target(tmp_path / "absent.yaml")


GOOD = {
    "chessboard": "name: b\nkind: chessboard\ncols: 9\nrows: 6\nspacing_m: 0.025\n",
    "charuco": (
        "name: c\nkind: charuco\ncols: 7\nrows: 5\nspacing_m: 0.03\n"
        "dictionary: DICT_5X5_100\nmarker_m: 0.022\n"
    ),
    "circle_cube": (
        "name: k\nkind: circle_cube\ncols: 5\nrows: 3\nspacing_m: 0.1\nsize_m: 0.5\n"
        "circle_diameter_m: 0.06\nfaces: ['-z', '-x', '-y']\n"
    ),
}


def _drop(text, key):
    return "".join(line + "\n" for line in text.splitlines() if not line.startswith(key + ":"))


def _set(text, key, value):
    return _drop(text, key) + f"{key}: {value}\n"


BAD = [
    ("missing cols", _drop(GOOD["chessboard"], "cols"), "missing field 'cols'"),
    ("missing name", _drop(GOOD["chessboard"], "name"), "missing field 'name'"),
    ("missing spacing", _drop(GOOD["chessboard"], "spacing_m"), "missing field 'spacing_m'"),
    ("cols text", _set(GOOD["chessboard"], "cols", "nine"), "field 'cols'"),
    ("cols float", _set(GOOD["chessboard"], "cols", "9.0"), "field 'cols'"),
    ("cols bool", _set(GOOD["chessboard"], "cols", "true"), "field 'cols'"),
    ("rows too few", _set(GOOD["chessboard"], "rows", "1"), "field 'rows'"),
    ("kind unknown", _set(GOOD["chessboard"], "kind", "checkerboard"), "field 'kind'"),
    ("spacing text", _set(GOOD["chessboard"], "spacing_m", "25mm"), "field 'spacing_m'"),
    ("spacing negative", _set(GOOD["chessboard"], "spacing_m", "-0.025"), "field 'spacing_m'"),
    ("spacing zero", _set(GOOD["chessboard"], "spacing_m", "0"), "field 'spacing_m'"),
    ("name number", _set(GOOD["chessboard"], "name", "3"), "field 'name'"),
    ("typo field", GOOD["chessboard"] + "colls: 9\n", "unknown field 'colls'"),
    ("field of other kind", GOOD["chessboard"] + "marker_m: 0.01\n", "field 'marker_m'"),
    ("charuco no dictionary", _drop(GOOD["charuco"], "dictionary"), "field 'dictionary'"),
    ("charuco no marker", _drop(GOOD["charuco"], "marker_m"), "field 'marker_m'"),
    ("marker too big", _set(GOOD["charuco"], "marker_m", "0.03"), "field 'marker_m'"),
    ("unknown dictionary", _set(GOOD["charuco"], "dictionary", "DICT_9X9_1"), "DICT_9X9_1"),
    (
        "dictionary too small",
        _set(_set(_set(GOOD["charuco"], "cols", "12"), "rows", "10"), "dictionary", "DICT_4X4_50"),
        "needs 60 markers but DICT_4X4_50 has 50",
    ),
    ("cube no size", _drop(GOOD["circle_cube"], "size_m"), "field 'size_m'"),
    ("cube bad face", _set(GOOD["circle_cube"], "faces", "['-z', 'top']"), "field 'faces'"),
    ("cube face twice", _set(GOOD["circle_cube"], "faces", "['-z', '-z']"), "field 'faces'"),
    ("cube grid too big", _set(GOOD["circle_cube"], "spacing_m", "0.2"), "field 'cols'"),
    ("not a mapping", "- 1\n- 2\n", "mapping"),
    ("not yaml", "name: [unclosed\n", "not valid YAML"),
]


@pytest.mark.parametrize(("case", "text", "message"), BAD, ids=[b[0] for b in BAD])
def test_bad_yaml_gives_one_clear_error(tmp_path, case, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(TargetError) as e:
        load_target(path)
    assert message in str(e.value), str(e.value)
    assert str(path) in str(e.value)


@pytest.mark.parametrize("kind", sorted(GOOD))
def test_good_yaml_cases_load(tmp_path, kind):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD[kind])
    assert load_target(path).kind == kind


# ---------------------------------------------------------------- rendering


def _png_info(path: Path) -> tuple[int, int, int]:
    """(width, height, pixels per metre) from a PNG's IHDR and pHYs chunks."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, width, height, ppm = 8, None, None, None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n : pos + 12 + n])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF
        if kind == b"IHDR":
            width, height = struct.unpack(">II", body[:8])
        elif kind == b"pHYs":
            px, py, unit = struct.unpack(">IIB", body)
            assert px == py and unit == 1
            ppm = px
        pos += 12 + n
    assert ppm is not None, "PNG has no pHYs (DPI) chunk"
    return width, height, ppm


# name -> physical page size in metres with margin_m = 0.01
PAGE_M = {
    "chessboard_9x6_25mm": (10 * 0.025 + 0.02, 7 * 0.025 + 0.02),
    "charuco_7x5_30mm": (7 * 0.03 + 0.02, 5 * 0.03 + 0.02),
    "circles_7x6_30mm": (6 * 0.03 + 0.015 + 0.02, 5 * 0.03 + 0.015 + 0.02),
    "asymmetric_circles_4x11_20mm": (7 * 0.02 + 0.01 + 0.02, 10 * 0.02 + 0.01 + 0.02),
    "circle_cube_500mm": (3 * 0.5 + 2 * 0.01 + 0.02, 0.5 + 0.02),
}


@pytest.mark.parametrize("name", sorted(PAGE_M))
def test_render_png_svg_pdf_at_physical_size(tmp_path, name):
    W, H = PAGE_M[name]
    dpi = 300 if name != "circle_cube_500mm" else 30
    png = render_target(name, tmp_path / "t.png", dpi=dpi)
    width, height, ppm = _png_info(png)
    assert ppm == round(dpi / INCH)
    assert (width, height) == (round(W * dpi / INCH), round(H * dpi / INCH))
    assert abs(width / ppm - W) < 1 / ppm and abs(height / ppm - H) < 1 / ppm
    img = cv2.imread(str(png), cv2.IMREAD_UNCHANGED)
    assert img.dtype == np.uint8 and img.shape == (height, width)
    np.testing.assert_array_equal(img, render_image(name, dpi=dpi)[0])

    svg = ET.parse(render_target(name, tmp_path / "t.svg")).getroot()
    assert svg.get("width") == f"{W * 1000:.4f}".rstrip("0").rstrip(".") + "mm"
    assert float(svg.get("width")[:-2]) == pytest.approx(W * 1000, abs=1e-4)
    assert float(svg.get("height")[:-2]) == pytest.approx(H * 1000, abs=1e-4)
    assert [float(v) for v in svg.get("viewBox").split()] == pytest.approx([0, 0, W * 1e3, H * 1e3])

    pdf = render_target(name, tmp_path / "t.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-1.4") and pdf.rstrip().endswith(b"%%EOF")
    box = re.search(rb"/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]", pdf)
    assert float(box[1]) * INCH / 72 == pytest.approx(W, abs=1e-6)
    assert float(box[2]) * INCH / 72 == pytest.approx(H, abs=1e-6)
    # The cross-reference table points at each object.
    xref = int(re.search(rb"startxref\n(\d+)", pdf)[1])
    offsets = re.findall(rb"(\d{10}) 00000 n ", pdf[xref:])
    for n, off in enumerate(offsets, start=1):
        assert pdf[int(off) :].startswith(f"{n} 0 obj".encode())


def test_chessboard_raster_layout():
    t = load_target("chessboard_9x6_25mm")
    img, q = render_image(t, dpi=254, margin_m=0.01)  # 10 px per mm
    assert img.shape == (1950, 2700)
    assert img[0, 0] == 255 and img[105, 105] == 0 and img[105, 105 + 250] == 255  # top-left black
    np.testing.assert_allclose(q[0], [350 - 0.5, 350 - 0.5])  # first inner corner, pixel centres
    np.testing.assert_allclose(q[1] - q[0], [250, 0])
    np.testing.assert_allclose(q[9] - q[0], [0, 250])


def test_charuco_raster_equals_opencv_generate_image():
    # 10 px per mm, 30 mm squares, 21 mm markers = 7 cells of 3 mm: every edge on a pixel edge.
    for cols, rows, legacy in [(7, 5, False), (6, 4, False), (6, 4, True)]:
        t = Target(
            name="c",
            kind="charuco",
            cols=cols,
            rows=rows,
            spacing_m=0.03,
            dictionary="DICT_5X5_100",
            marker_m=0.021,
            legacy_pattern=legacy,
        )
        img, _ = render_image(t, dpi=254, margin_m=0.01)
        ref = t.charuco_board().generateImage((img.shape[1], img.shape[0]), marginSize=100)
        np.testing.assert_array_equal(img, ref)


def test_circle_cube_strip_is_white_circles_on_black():
    t = load_target("circle_cube_500mm")
    img, q = render_image(t, dpi=25.4, margin_m=0.01)  # 1 px per mm
    assert img.shape == (520, 1540) and q.shape == (45, 2)
    centres = np.rint(q).astype(int)
    assert np.all(img[centres[:, 1], centres[:, 0]] == 255)
    assert img[15, 15] == 0 and img[5, 5] == 255  # face corner black, margin white
    np.testing.assert_allclose(q[15] - q[0], [510, 0])  # next face, 500 mm + 10 mm gap


def test_render_rejects_unknown_extension_and_bad_options(tmp_path):
    with pytest.raises(TargetError, match=r"\.jpg"):
        render_target("chessboard_9x6_25mm", tmp_path / "board.jpg")
    with pytest.raises(TargetError, match="no extension"):
        render_target("chessboard_9x6_25mm", tmp_path / "board")
    with pytest.raises(TargetError, match="dpi"):
        render_target("chessboard_9x6_25mm", tmp_path / "board.png", dpi=0)
    with pytest.raises(TargetError, match="margin_m"):
        render_image("chessboard_9x6_25mm", margin_m=-1)


def test_render_overwrites_and_creates_folders(tmp_path):
    path = tmp_path / "sub" / "board.svg"
    render_target("circles_7x6_30mm", path)
    first = path.read_text()
    render_target("charuco_7x5_30mm", path)
    assert path.read_text() != first and "charuco_7x5_30mm" in path.read_text()


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_vector_render_matches_raster(tmp_path, fmt):
    """Rasterise the PDF (poppler) / SVG (librsvg) where installed and compare with the PNG."""
    tool = {"pdf": "pdftoppm", "svg": "rsvg-convert"}[fmt]
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} not installed; it is only used to cross-check vector renders")
    name, dpi = "charuco_7x5_30mm", 100
    path = render_target(name, tmp_path / f"t.{fmt}")
    out = tmp_path / "out.png"
    if fmt == "pdf":
        cmd = ["pdftoppm", "-r", str(dpi), "-gray", "-png", "-singlefile", str(path), str(out)[:-4]]
    else:
        cmd = ["rsvg-convert", "--dpi-x", str(dpi), "--dpi-y", str(dpi), "-b", "white"]
        cmd += [str(path), "-o", str(out)]
    subprocess.run(cmd, check=True, capture_output=True)
    got = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    ref, _ = render_image(name, dpi=dpi)
    assert abs(got.shape[0] - ref.shape[0]) <= 1 and abs(got.shape[1] - ref.shape[1]) <= 1
    h, w = min(got.shape[0], ref.shape[0]), min(got.shape[1], ref.shape[1])
    diff = np.abs(got[:h, :w].astype(int) - ref[:h, :w])
    assert np.mean(diff > 128) < 1e-3  # only anti-aliasing conventions differ at edges


# ---------------------------------------------------------------- apriltag

APRILTAG = (
    "name: a\nkind: apriltag\ncols: 1\nrows: 1\nspacing_m: 0.048\nfamily: 36h11\ntag_id: 10\n"
    "tag_size_m: 0.048\n"
)


def test_apriltag_target_points_are_opencv_corner_order():
    t = load_target("apriltag_36h11_id10_48mm")
    assert (t.kind, t.family, t.tag_id, t.tag_size_m) == ("apriltag", "36h11", 10, 0.048)
    assert (t.cols, t.rows, t.spacing_m) == (1, 1, 0.048) and t.planar
    h = 0.024
    # top-left, top-right, bottom-right, bottom-left; origin at the centre, x right, y down
    np.testing.assert_array_equal(t.points, [[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    assert t.aruco_dictionary().markerSize == 6
    ref = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    np.testing.assert_array_equal(t.aruco_dictionary().bytesList, ref.bytesList)


def test_apriltag_tag_size_defaults_to_spacing(tmp_path):
    path = tmp_path / "a.yaml"
    path.write_text(_drop(APRILTAG, "tag_size_m"))
    assert load_target(path).tag_size_m == 0.048


APRILTAG_BAD = [
    ("cols 2", _set(APRILTAG, "cols", "2"), "field 'cols' must be 1 for an apriltag"),
    ("no family", _drop(APRILTAG, "family"), "needs field 'family'"),
    ("bad family", _set(APRILTAG, "family", "36h12"), "choose one of 16h5, 25h9, 36h10, 36h11"),
    ("no id", _drop(APRILTAG, "tag_id"), "needs field 'tag_id'"),
    ("id too big", _set(APRILTAG, "tag_id", "587"), "from 0 to 586"),
    ("id negative", _set(APRILTAG, "tag_id", "-1"), "field 'tag_id'"),
    ("size mismatch", _set(APRILTAG, "tag_size_m", "0.05"), "must equal tag_size_m"),
    ("size text", _set(APRILTAG, "tag_size_m", "48mm"), "field 'tag_size_m'"),
    ("family on a chessboard", GOOD["chessboard"] + "family: 36h11\n", "field 'family'"),
]


@pytest.mark.parametrize(
    ("case", "text", "message"), APRILTAG_BAD, ids=[b[0] for b in APRILTAG_BAD]
)
def test_bad_apriltag_yaml(tmp_path, case, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(TargetError) as e:
        load_target(path)
    assert message in str(e.value) and str(path) in str(e.value), str(e.value)


def test_apriltag_raster_equals_opencv_marker_and_physical_size(tmp_path):
    t = load_target("apriltag_36h11_id10_48mm")
    img, q = render_image(t, dpi=254, margin_m=0.01)  # 10 px per mm: 8 cells of 60 px
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    ref = cv2.aruco.generateImageMarker(dictionary, 10, 480)
    ref = cv2.copyMakeBorder(ref, 100, 100, 100, 100, cv2.BORDER_CONSTANT, value=255)
    np.testing.assert_array_equal(img, ref)
    # the black square's outer corners, pixel-centre convention, in target.points order
    np.testing.assert_allclose(q, [[99.5, 99.5], [579.5, 99.5], [579.5, 579.5], [99.5, 579.5]])
    W = 0.048 + 0.02
    width, height, ppm = _png_info(render_target(t, tmp_path / "tag.png", dpi=300))
    assert (width, height) == (round(W * 300 / INCH),) * 2 and ppm == round(300 / INCH)
    svg = ET.parse(render_target(t, tmp_path / "tag.svg")).getroot()
    assert float(svg.get("width")[:-2]) == pytest.approx(W * 1000, abs=1e-4)
    pdf = render_target(t, tmp_path / "tag.pdf").read_bytes()
    box = re.search(rb"/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]", pdf)
    assert float(box[1]) * INCH / 72 == pytest.approx(W, abs=1e-6)
