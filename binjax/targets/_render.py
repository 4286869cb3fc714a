"""Printable target files at exact physical scale: PNG (with DPI), SVG (mm), PDF (points).

Every format is drawn from one list of shapes in page metres (x right, y down, origin at the
page's top-left corner), so the raster and the vector files agree:
    chessboard: (cols+1) x (rows+1) squares, the top-left one black (OpenCV's pattern.png).
    charuco: cols x rows squares as ``cv2.aruco.CharucoBoard.generateImage`` draws them (top-left
        black), markers with a one-bit black border centred in the white squares.
    circles / asymmetric_circles: black circles on white.
    circle_cube: an unfolded strip, one black ``size_m`` square per face of ``faces``, left to
        right in that order, ``margin_m`` apart, with white circles. Print it, cut out each face
        and stick it on the cube face it is named after, seen from outside the cube with its
        grid x (columns) to the right and grid y (rows) down.
    apriltag: the tag as ``cv2.aruco.generateImageMarker`` draws it (one-bit black border), its
        black square ``tag_size_m`` wide. The white margin is the tag's quiet zone: keep
        ``margin_m`` at least one cell (``tag_size_m / 8`` for 36h11) when cutting it out.
Around the pattern is a white margin of ``margin_m``.
"""

import math
import struct
import zlib
from pathlib import Path

import numpy as np

from ._target import Target, TargetError, load_target

_INCH_M = 0.0254
_FORMATS = (".png", ".svg", ".pdf")


def _layout(t: Target, margin_m: float):
    """(width_m, height_m, shapes, page_xy) of a target's page.

    shapes: ("rect", x, y, w, h, grey) or ("circle", cx, cy, r, grey), painted in order on a
    white page; page_xy: (N, 2) page position (metres) of each of ``t.points``.
    """
    s, m = t.spacing_m, margin_m
    shapes = []
    if t.kind == "chessboard":
        w, h = (t.cols + 1) * s, (t.rows + 1) * s
        for r in range(t.rows + 1):
            for c in range(t.cols + 1):
                if (r + c) % 2 == 0:
                    shapes.append(("rect", m + c * s, m + r * s, s, s, 0))
        page_xy = t.points[:, :2] + (m + s)
    elif t.kind == "charuco":
        w, h = t.cols * s, t.rows * s
        board = t.charuco_board()
        dictionary = board.getDictionary()
        nbits = dictionary.markerSize + 2
        corners = [np.asarray(c, dtype=np.float64).reshape(4, 3) for c in board.getObjPoints()]
        has_marker = set()
        markers = []
        for marker_id, c in zip(np.asarray(board.getIds()).ravel(), corners, strict=True):
            x0, y0 = c[:, 0].min(), c[:, 1].min()
            # Snap to exact square geometry: the marker is centred in its square.
            col, row = int((x0 + t.marker_m / 2) // s), int((y0 + t.marker_m / 2) // s)
            has_marker.add((row, col))
            off = (s - t.marker_m) / 2
            bits = dictionary.generateImageMarker(int(marker_id), nbits, borderBits=1)
            markers.append((m + col * s + off, m + row * s + off, bits))
        for r in range(t.rows):
            for c in range(t.cols):
                if (r, c) not in has_marker:
                    shapes.append(("rect", m + c * s, m + r * s, s, s, 0))
        for x0, y0, bits in markers:
            shapes.extend(_marker_shapes(x0, y0, t.marker_m, bits))
        page_xy = t.points[:, :2] + m
    elif t.kind == "apriltag":
        w = h = t.tag_size_m
        dictionary = t.aruco_dictionary()
        nbits = dictionary.markerSize + 2
        bits = dictionary.generateImageMarker(int(t.tag_id), nbits, borderBits=1)
        shapes = _marker_shapes(m, m, t.tag_size_m, bits)
        page_xy = t.points[:, :2] + (m + t.tag_size_m / 2)
    elif t.kind in ("circles", "asymmetric_circles"):
        d = t.diameter_m
        pts = t.points[:, :2]
        w, h = pts[:, 0].max() + d, pts[:, 1].max() + d
        page_xy = pts + (m + d / 2)
        shapes = [("circle", x, y, d / 2, 0) for x, y in page_xy]
    elif t.kind == "circle_cube":
        L, d = t.size_m, t.diameter_m
        nf = len(t.faces)
        w, h = nf * L + (nf - 1) * m, L
        a0, b0 = t.face_offset_m()
        i, j = np.meshgrid(np.arange(t.rows), np.arange(t.cols), indexing="ij")
        grid = np.stack([j.ravel() * s + a0, i.ravel() * s + b0], axis=1)
        page_xy = []
        for k in range(nf):
            x0 = m + k * (L + m)
            shapes.append(("rect", x0, m, L, L, 0))
            xy = grid + (x0, m)
            shapes.extend(("circle", x, y, d / 2, 255) for x, y in xy)
            page_xy.append(xy)
        page_xy = np.concatenate(page_xy)
    else:  # pragma: no cover - Target validates kind
        raise TargetError(f"cannot render kind {t.kind!r}")
    return w + 2 * m, h + 2 * m, shapes, np.asarray(page_xy, dtype=np.float64)


def _marker_shapes(x0: float, y0: float, side: float, bits: np.ndarray) -> list:
    """A black ``side`` square at (x0, y0) (page metres) with the white cells of ``bits``.

    bits: (n, n) uint8 image of the marker, one pixel per cell (``generateImageMarker(id, n)``).
    Runs of white cells along a row are merged into one rectangle.
    """
    nbits = bits.shape[0]
    cell = side / nbits
    shapes = [("rect", x0, y0, side, side, 0)]
    for r in range(nbits):
        row = bits[r] > 127
        c = 0
        while c < nbits:
            if not row[c]:
                c += 1
                continue
            c1 = c
            while c1 < nbits and row[c1]:
                c1 += 1
            shapes.append(("rect", x0 + c * cell, y0 + r * cell, (c1 - c) * cell, cell, 255))
            c = c1
    return shapes


#: the largest raster ``render_target`` / ``raster_target`` make (pixels)
MAX_RASTER_PX = 400_000_000


def _check_options(dpi, margin_m):
    if not isinstance(dpi, int | float) or isinstance(dpi, bool) or not dpi > 0:
        raise TargetError(f"dpi must be a positive number, got {dpi!r}")
    if not math.isfinite(dpi) or dpi > 4800:
        raise TargetError(f"dpi must be at most 4800 (a printer's resolution), got {dpi!r}")
    if not isinstance(margin_m, int | float) or isinstance(margin_m, bool) or not margin_m >= 0:
        raise TargetError(f"margin_m must be a number of metres >= 0, got {margin_m!r}")


def _coverage(lo: float, hi: float, n: int) -> tuple[int, np.ndarray]:
    """First pixel index and the fraction of pixels [k, k+1) covered by [lo, hi] (pixels)."""
    k0, k1 = max(int(math.floor(lo)), 0), min(int(math.ceil(hi)), n)
    k = np.arange(k0, k1, dtype=np.float64)
    return k0, np.clip(np.minimum(k + 1, hi) - np.maximum(k, lo), 0.0, 1.0)


def _check_raster(width_m, height_m, ppm) -> None:
    n = (width_m * ppm) * (height_m * ppm)
    if n > MAX_RASTER_PX:
        raise TargetError(
            f"the raster would be {width_m * ppm:.0f} x {height_m * ppm:.0f} px, over the"
            f" {MAX_RASTER_PX:.0e} px limit; lower --dpi or print the SVG / PDF instead"
        )


def _rasterize(width_m, height_m, shapes, ppm, band_rows: int = 512) -> np.ndarray:
    """Anti-aliased grey image, uint8, (H, W), ``ppm`` pixels per metre.

    Each pixel takes the exact area coverage of the shapes. Consecutive shapes of one grey form
    a layer; a layer's shapes must not overlap each other (true of every layout here), so their
    coverages add up exactly (no seams where two squares meet). Rendered in bands of rows to
    bound memory.
    """
    W, H = max(round(width_m * ppm), 1), max(round(height_m * ppm), 1)
    layers: list[tuple[int, list]] = []
    for shape in shapes:
        grey = shape[-1]
        if shape[0] == "rect":
            _, x, y, w, h, _ = shape
            prim = ("rect", x * ppm, y * ppm, (x + w) * ppm, (y + h) * ppm)
            rows = (prim[2], prim[4])
        else:
            _, cx, cy, r, _ = shape
            prim = ("circle", cx * ppm, cy * ppm, r * ppm)
            rows = (prim[2] - prim[3] - 1, prim[2] + prim[3] + 1)
        if not layers or layers[-1][0] != grey:
            layers.append((grey, []))
        layers[-1][1].append((rows, prim))
    img = np.empty((H, W), dtype=np.uint8)
    for b0 in range(0, H, band_rows):
        b1 = min(b0 + band_rows, H)
        out = np.full((b1 - b0, W), 255.0, dtype=np.float32)
        cover = np.empty_like(out)
        for grey, prims in layers:
            cover.fill(0.0)
            touched = False
            for (lo, hi), prim in prims:
                if hi <= b0 or lo >= b1:
                    continue
                touched = True
                if prim[0] == "rect":
                    _, x0, y0, x1, y1 = prim
                    c0, ax = _coverage(x0, x1, W)
                    r0, ay = _coverage(y0 - b0, y1 - b0, b1 - b0)
                    cover[r0 : r0 + ay.size, c0 : c0 + ax.size] += ay[:, None] * ax[None, :]
                else:
                    _, cx, cy, rad = prim
                    c0, c1 = max(int(cx - rad - 1), 0), min(int(math.ceil(cx + rad + 1)), W)
                    r0 = max(int(cy - rad - 1), b0)
                    r1 = min(int(math.ceil(cy + rad + 1)), b1)
                    if r1 <= r0 or c1 <= c0:
                        continue
                    xs = np.arange(c0, c1) + 0.5 - cx
                    ys = np.arange(r0, r1) + 0.5 - cy
                    dist = np.hypot(ys[:, None], xs[None, :])
                    cover[r0 - b0 : r1 - b0, c0:c1] += np.clip(rad - dist + 0.5, 0.0, 1.0)
            if touched:
                np.minimum(cover, 1.0, out=cover)
                out += (grey - out) * cover
        img[b0:b1] = np.rint(out).astype(np.uint8)
    return img


def render_image(
    target: Target | str | Path, *, dpi: float | int = 300, margin_m: float | int = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Raster a target as ``render_target`` prints it.

    Returns ``(image, q)``: image (H, W) uint8 grey, ``dpi`` pixels per inch (H, W rounded from
    the page size in metres); q (N, 2) float64 pixel position of each of ``target.points``
    (pixel-centre convention: (0, 0) is the centre of the top-left pixel; circle_cube: the
    circle centres on the unfolded strip).
    """
    t = load_target(target)
    _check_options(dpi, margin_m)
    ppm = dpi / _INCH_M
    width_m, height_m, shapes, page_xy = _layout(t, float(margin_m))
    _check_raster(width_m, height_m, ppm)
    return _rasterize(width_m, height_m, shapes, ppm), page_xy * ppm - 0.5


def _png_bytes(img: np.ndarray, dpi: float | int) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise TargetError("OpenCV could not encode the PNG")
    data = buf.tobytes()
    ppm = round(dpi / _INCH_M)
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)  # unit 1: pixels per metre
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    ihdr_end = 8 + 4 + 4 + 13 + 4  # signature + IHDR (length, type, 13 data bytes, crc)
    return data[:ihdr_end] + chunk + data[ihdr_end:]


def _svg_text(t: Target, width_m, height_m, shapes) -> str:
    mm = 1000.0

    def f(v):
        return f"{v * mm:.4f}".rstrip("0").rstrip(".")

    def fill(grey):
        return (
            "#000" if grey == 0 else "#fff" if grey == 255 else f"#{grey:02x}{grey:02x}{grey:02x}"
        )

    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{f(width_m)}mm"'
        f' height="{f(height_m)}mm" viewBox="0 0 {f(width_m)} {f(height_m)}">',
        f"<title>{t.name} ({t.kind}); print at 100% scale, units are mm</title>",
        f'<rect x="0" y="0" width="{f(width_m)}" height="{f(height_m)}" fill="#fff"/>',
    ]
    for shape in shapes:
        if shape[0] == "rect":
            _, x, y, w, h, grey = shape
            lines.append(
                f'<rect x="{f(x)}" y="{f(y)}" width="{f(w)}" height="{f(h)}" fill="{fill(grey)}"/>'
            )
        else:
            _, cx, cy, r, grey = shape
            lines.append(f'<circle cx="{f(cx)}" cy="{f(cy)}" r="{f(r)}" fill="{fill(grey)}"/>')
    lines.append("</svg>")
    return "\n".join(lines) + "\n"


def _pdf_bytes(t: Target, width_m, height_m, shapes) -> bytes:
    pt = 72.0 / _INCH_M  # points per metre
    W, H = width_m * pt, height_m * pt
    k = 0.5522847498  # cubic Bezier quarter-circle constant

    def f(v):
        return f"{v:.4f}".rstrip("0").rstrip(".")

    ops = ["1 g", f"0 0 {f(W)} {f(H)} re f"]
    grey_now = 1.0
    for shape in shapes:
        grey = shape[-1] / 255
        if grey != grey_now:
            ops.append(f"{f(grey)} g")
            grey_now = grey
        if shape[0] == "rect":
            _, x, y, w, h, _ = shape
            ops.append(f"{f(x * pt)} {f(H - (y + h) * pt)} {f(w * pt)} {f(h * pt)} re f")
        else:
            _, cx, cy, r, _ = shape
            cx, cy, r = cx * pt, H - cy * pt, r * pt
            c = k * r
            ops.append(
                f"{f(cx + r)} {f(cy)} m "
                f"{f(cx + r)} {f(cy + c)} {f(cx + c)} {f(cy + r)} {f(cx)} {f(cy + r)} c "
                f"{f(cx - c)} {f(cy + r)} {f(cx - r)} {f(cy + c)} {f(cx - r)} {f(cy)} c "
                f"{f(cx - r)} {f(cy - c)} {f(cx - c)} {f(cy - r)} {f(cx)} {f(cy - r)} c "
                f"{f(cx + c)} {f(cy - r)} {f(cx + r)} {f(cy - c)} {f(cx + r)} {f(cy)} c f"
            )
    stream = zlib.compress("\n".join(ops).encode("ascii"))
    title = f"{t.name} ({t.kind}), print at 100% scale".replace("\\", "").replace("(", "[")
    title = title.replace(")", "]")
    objs = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
        f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {f(W)} {f(H)}] /Contents 4 0 R"
        " /Resources << >> >>".encode("ascii"),
        f"<< /Length {len(stream)} /Filter /FlateDecode >>\nstream\n".encode("ascii")
        + stream
        + b"\nendstream",
        f"<< /Title ({title}) /Producer (binjax) >>".encode("ascii", "replace"),
    ]
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for n, body in enumerate(objs, start=1):
        offsets.append(len(out))
        out += f"{n} 0 obj\n".encode("ascii") + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objs) + 1}\n0000000000 65535 f \n".encode("ascii")
    out += b"".join(f"{o:010d} 00000 n \n".encode("ascii") for o in offsets)
    out += (
        f"trailer\n<< /Size {len(objs) + 1} /Root 1 0 R /Info 5 0 R >>\nstartxref\n{xref}\n%%EOF\n"
    ).encode("ascii")
    return bytes(out)


def render_target(
    target: Target | str | Path,
    path: str | Path,
    *,
    dpi: float | int = 300,
    margin_m: float | int = 0.01,
) -> Path:
    """Write a printable file of ``target`` at exact physical scale; return its path.

    The format follows the extension: ``.png`` (grey raster at ``dpi``, with the DPI in its
    pHYs chunk; size rounded to whole pixels), ``.svg`` (vector, width/height in mm, user unit
    1 mm) or ``.pdf`` (vector, one page whose MediaBox is the page size in points, 1 pt =
    1/72 inch). The page is the pattern plus a white margin of ``margin_m`` metres; see the
    module docstring for each kind's layout. An existing file at ``path`` is overwritten and
    missing parent folders are created. Print at 100% ("actual size"), then measure.
    """
    t = load_target(target)
    _check_options(dpi, margin_m)
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in _FORMATS:
        raise TargetError(
            f"{path}: unknown render format {path.suffix or '(no extension)'!r};"
            f" use one of {', '.join(_FORMATS)}"
        )
    width_m, height_m, shapes, _ = _layout(t, float(margin_m))
    if ext == ".png":
        _check_raster(width_m, height_m, dpi / _INCH_M)
        data = _png_bytes(_rasterize(width_m, height_m, shapes, dpi / _INCH_M), dpi)
    elif ext == ".svg":
        data = _svg_text(t, width_m, height_m, shapes).encode("utf-8")
    else:
        data = _pdf_bytes(t, width_m, height_m, shapes)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path
