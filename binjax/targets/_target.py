"""Calibration targets: the ``calib_targets/*.yaml`` schema, validation and object points."""

import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..errors import BinjaxError

KINDS = ("chessboard", "charuco", "circles", "asymmetric_circles", "circle_cube", "apriltag")

# AprilTag families OpenCV's aruco module knows -> its dictionary constant.
APRILTAG_FAMILIES = {
    "16h5": "DICT_APRILTAG_16h5",
    "25h9": "DICT_APRILTAG_25h9",
    "36h10": "DICT_APRILTAG_36h10",
    "36h11": "DICT_APRILTAG_36h11",
}

# Cube faces: name -> (origin, u, v) in the cube frame (the cube fills [0, size_m]^3). A face's
# circle grid runs along u (columns, "x") and v (rows, "y"); u x v is the inward normal, so each
# face looks to a camera outside the cube like a planar target (z into the board).
CUBE_FACES = {
    "-z": ((0, 0, 0), (1, 0, 0), (0, 1, 0)),
    "-x": ((0, 0, 0), (0, 1, 0), (0, 0, 1)),
    "-y": ((0, 0, 0), (0, 0, 1), (1, 0, 0)),
    "+z": ((0, 0, 1), (0, 1, 0), (1, 0, 0)),
    "+x": ((1, 0, 0), (0, 0, 1), (0, 1, 0)),
    "+y": ((0, 1, 0), (1, 0, 0), (0, 0, 1)),
}

_REQUIRED = ("name", "kind", "cols", "rows", "spacing_m")
# Optional fields and the kinds they apply to.
_OPTIONAL = {
    "dictionary": ("charuco",),
    "marker_m": ("charuco",),
    "legacy_pattern": ("charuco",),
    "circle_diameter_m": ("circles", "asymmetric_circles", "circle_cube"),
    "size_m": ("circle_cube",),
    "faces": ("circle_cube",),
    "family": ("apriltag",),
    "tag_id": ("apriltag",),
    "tag_size_m": ("apriltag",),
}
_COLS_MEANING = {
    "chessboard": "inner corners along x",
    "charuco": "squares along x",
    "circles": "circles along x",
    "asymmetric_circles": "circles per row",
    "circle_cube": "circles along a face's x",
    "apriltag": "1 for a single tag",
}


class TargetError(BinjaxError):
    """A target file or definition that binjax cannot use (missing/bad field, unknown name)."""


def _aruco_dictionary(name: str):
    import cv2

    if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        known = sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_") and n == n.upper())
        raise TargetError(
            f"field 'dictionary': unknown ArUco dictionary {name!r};"
            f" choose one of {', '.join(known)}"
        )
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


@dataclass(frozen=True)
class Target:
    """One physical calibration target.

    Fields (lengths in metres):
        name: the target's name (the YAML file's stem for shipped targets).
        kind: one of ``KINDS``.
        cols, rows: chessboard: inner corners along x / y; charuco: squares along x / y;
            circles: circles along x / y; asymmetric_circles: circles per row / number of rows;
            circle_cube: circles along each face's x / y.
        spacing_m: square size (chessboard, charuco); circle centre spacing (circles,
            circle_cube); OpenCV's unit ``s`` for asymmetric_circles (row pitch ``s``, circles
            ``2 s`` apart within a row).
        dictionary, marker_m, legacy_pattern: charuco only: ``cv2.aruco`` dictionary name
            (e.g. ``"DICT_5X5_100"``), marker side, and OpenCV's pre-4.6 layout flag.
        circle_diameter_m: circle kinds; default ``spacing_m / 2``.
        family, tag_id, tag_size_m: apriltag only: the AprilTag family (``"16h5"``,
            ``"25h9"``, ``"36h10"`` or ``"36h11"``, OpenCV's ``DICT_APRILTAG_*``), the tag's
            id, and the side of its black square (the outer edge of the black border, not
            counting the white quiet zone).
            An apriltag target is one tag: ``cols`` and ``rows`` must be 1 and ``spacing_m``
            equal to ``tag_size_m`` (kept so every target file has the same required fields;
            ``tag_size_m`` defaults to ``spacing_m``).
        size_m, faces: circle_cube only: cube edge, and the patterned faces in point order,
            each one of ``CUBE_FACES`` (``"-z"`` is the plane z=0 etc.).
        source: the file the target was loaded from, if any (not compared).

    The target frame: x along the columns, y along the rows (down on the printed page), z into
    the board; the origin is the first point (chessboard, circles) or the board's top-left
    outer corner (charuco), or the cube's corner (circle_cube, the cube fills ``[0, size_m]^3``),
    or the tag's centre (apriltag: x to the right of the upright tag, y down, z into the tag;
    note that OpenCV's ``estimatePoseSingleMarkers`` uses y up, z out of the tag instead).
    """

    name: str
    kind: str
    cols: int
    rows: int
    spacing_m: float
    dictionary: str | None = None
    marker_m: float | None = None
    legacy_pattern: bool = False
    circle_diameter_m: float | None = None
    size_m: float | None = None
    faces: tuple[str, ...] | None = None
    family: str | None = None
    tag_id: int | None = None
    tag_size_m: float | None = None
    source: Path | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if isinstance(self.faces, list):
            object.__setattr__(self, "faces", tuple(self.faces))
        if self.kind == "apriltag" and self.tag_size_m is None:
            object.__setattr__(self, "tag_size_m", self.spacing_m)
        _check_values(self)

    @property
    def planar(self) -> bool:
        """True for flat targets (all points have z = 0)."""
        return self.kind != "circle_cube"

    @property
    def diameter_m(self) -> float | None:
        """Circle diameter in metres for circle kinds (default ``spacing_m / 2``), else None."""
        if self.kind not in ("circles", "asymmetric_circles", "circle_cube"):
            return None
        return self.circle_diameter_m if self.circle_diameter_m is not None else self.spacing_m / 2

    @cached_property
    def points(self) -> np.ndarray:
        """(N, 3) float64 object points in the target frame (metres), read-only.

        Ordered as the detector reports ids: row-major, x fastest.
            chessboard / circles: ``(j s, i s, 0)`` for row i, column j (OpenCV's
                findChessboardCorners / findCirclesGrid order), N = cols * rows.
            charuco: the inner chessboard corners ``((j+1) s, (i+1) s, 0)``, N = (cols-1)(rows-1),
                as ``cv2.aruco.CharucoBoard.getChessboardCorners()`` (which is float32).
            asymmetric_circles: ``((2 j + i % 2) s, i s, 0)``, N = cols * rows.
            circle_cube: each face of ``faces`` in turn, its grid centred on the face.
            apriltag: the 4 outer corners of the tag's black square, ``h = tag_size_m / 2``:
                ``(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)``, i.e. top-left, top-right,
                bottom-right, bottom-left of the upright tag: OpenCV ArUco's corner order.
        """
        s = self.spacing_m
        if self.kind == "apriltag":
            h = self.tag_size_m / 2
            pts = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
            pts.setflags(write=False)
            return pts
        if self.kind == "charuco":
            nx, ny, offset = self.cols - 1, self.rows - 1, 1
        else:
            nx, ny, offset = self.cols, self.rows, 0
        i, j = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        i, j = i.ravel().astype(np.float64), j.ravel().astype(np.float64)
        if self.kind == "asymmetric_circles":
            x = (2 * j + i % 2) * s
        else:
            x = (j + offset) * s
        y = (i + offset) * s
        pts = np.stack([x, y, np.zeros_like(x)], axis=1)
        if self.kind == "circle_cube":
            pts = np.concatenate([self._face_points(f, pts[:, :2]) for f in self.faces])
        pts.setflags(write=False)
        return pts

    def face_offset_m(self) -> tuple[float, float]:
        """circle_cube: (a, b) position of a face grid's first circle from the face origin (m)."""
        L, s = self.size_m, self.spacing_m
        return (L - (self.cols - 1) * s) / 2, (L - (self.rows - 1) * s) / 2

    def _face_points(self, face: str, ab: np.ndarray) -> np.ndarray:
        origin, u, v = (np.asarray(a, dtype=np.float64) for a in CUBE_FACES[face])
        a0, b0 = self.face_offset_m()
        a, b = ab[:, :1] + a0, ab[:, 1:2] + b0
        return origin * self.size_m + a * u + b * v

    def aruco_dictionary(self):
        """The ``cv2.aruco.Dictionary`` of a charuco board or an apriltag's family."""
        if self.kind == "charuco":
            return _aruco_dictionary(self.dictionary)
        if self.kind == "apriltag":
            return _aruco_dictionary(APRILTAG_FAMILIES[self.family])
        raise TargetError(f"target {self.name!r} is a {self.kind}: it has no ArUco dictionary")

    def charuco_board(self):
        """A new ``cv2.aruco.CharucoBoard`` for a charuco target (TargetError for other kinds)."""
        import cv2

        if self.kind != "charuco":
            raise TargetError(f"target {self.name!r} is a {self.kind}, not a charuco board")
        board = cv2.aruco.CharucoBoard(
            (self.cols, self.rows),
            float(self.spacing_m),
            float(self.marker_m),
            _aruco_dictionary(self.dictionary),
        )
        board.setLegacyPattern(bool(self.legacy_pattern))
        return board


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


#: the most points along one side of a target (cols, rows): bounds the memory a YAML can ask
MAX_GRID = 1000


def _check_values(t: Target) -> None:
    """Raise TargetError for the first value of ``t`` that makes no physical sense."""
    if not isinstance(t.name, str) or not t.name:
        raise TargetError(f"field 'name' must be a non-empty string, got {t.name!r}")
    if t.kind not in KINDS:
        raise TargetError(
            f"field 'kind': unknown kind {t.kind!r}; choose one of {', '.join(KINDS)}"
        )
    for key in ("cols", "rows"):
        v = getattr(t, key)
        if t.kind == "apriltag":
            if not isinstance(v, int) or isinstance(v, bool) or v != 1:
                raise TargetError(f"field {key!r} must be 1 for an apriltag (one tag), got {v!r}")
        elif not isinstance(v, int) or isinstance(v, bool) or v < 2:
            raise TargetError(f"field {key!r} must be an integer >= 2, got {v!r}")
        elif v > MAX_GRID:
            raise TargetError(
                f"field {key!r} is {v}; a target has at most {MAX_GRID} points along a side"
                " (binjax.targets.MAX_GRID; raise it in code for a larger board)"
            )
    if not _is_number(t.spacing_m) or t.spacing_m <= 0:
        raise TargetError(
            f"field 'spacing_m' must be a positive number of metres, got {t.spacing_m!r}"
        )
    for key, kinds in _OPTIONAL.items():
        if t.kind not in kinds and getattr(t, key) not in (None, False):
            raise TargetError(f"field {key!r} applies only to {' / '.join(kinds)}, not {t.kind}")
    for key in ("marker_m", "circle_diameter_m", "size_m", "tag_size_m"):
        v = getattr(t, key)
        if v is not None and (not _is_number(v) or v <= 0):
            raise TargetError(f"field {key!r} must be a positive number of metres, got {v!r}")
    if t.kind == "charuco":
        if t.dictionary is None:
            raise TargetError("charuco target needs field 'dictionary' (e.g. DICT_5X5_100)")
        if t.marker_m is None:
            raise TargetError("charuco target needs field 'marker_m' (marker side in metres)")
        if not isinstance(t.dictionary, str):
            raise TargetError(f"field 'dictionary' must be a string, got {t.dictionary!r}")
        if not isinstance(t.legacy_pattern, bool):
            raise TargetError(
                f"field 'legacy_pattern' must be true or false, got {t.legacy_pattern!r}"
            )
        if t.marker_m >= t.spacing_m:
            raise TargetError(
                f"field 'marker_m' ({t.marker_m}) must be smaller than spacing_m ({t.spacing_m})"
            )
        dictionary = _aruco_dictionary(t.dictionary)
        needed = (t.cols * t.rows) // 2
        if needed > dictionary.bytesList.shape[0]:
            raise TargetError(
                f"field 'dictionary': a {t.cols}x{t.rows} board needs {needed} markers but"
                f" {t.dictionary} has {dictionary.bytesList.shape[0]}"
            )
    if t.kind == "apriltag":
        _check_apriltag(t)
    d = t.diameter_m
    if t.kind == "circles" and d >= t.spacing_m:
        raise TargetError(
            f"field 'circle_diameter_m' ({d}) must be below spacing_m ({t.spacing_m})"
        )
    if t.kind == "asymmetric_circles" and d >= t.spacing_m * math.sqrt(2):
        raise TargetError(
            f"field 'circle_diameter_m' ({d}) must be below the nearest-circle distance"
            f" sqrt(2) * spacing_m ({t.spacing_m * math.sqrt(2):.6g})"
        )
    if t.kind == "circle_cube":
        for key in ("size_m", "circle_diameter_m", "faces"):
            if getattr(t, key) is None:
                raise TargetError(f"circle_cube target needs field {key!r}")
        if d >= t.spacing_m:
            raise TargetError(
                f"field 'circle_diameter_m' ({d}) must be below spacing_m ({t.spacing_m})"
            )
        if not isinstance(t.faces, tuple) or not t.faces:
            raise TargetError(f"field 'faces' must be a non-empty list of faces, got {t.faces!r}")
        for f in t.faces:
            if f not in CUBE_FACES:
                raise TargetError(
                    f"field 'faces': unknown face {f!r}; choose from {', '.join(CUBE_FACES)}"
                )
        if len(set(t.faces)) != len(t.faces):
            raise TargetError(f"field 'faces' lists a face twice: {list(t.faces)}")
        for key, n in (("cols", t.cols), ("rows", t.rows)):
            extent = (n - 1) * t.spacing_m + d
            if extent > t.size_m:
                raise TargetError(
                    f"field {key!r}: {n} circles at spacing_m {t.spacing_m} with diameter {d}"
                    f" span {extent:.6g} m, more than the cube's size_m {t.size_m}"
                )


def _check_apriltag(t: Target) -> None:
    if t.family is None:
        raise TargetError("apriltag target needs field 'family' (e.g. 36h11)")
    if t.family not in APRILTAG_FAMILIES:
        raise TargetError(
            f"field 'family': unknown AprilTag family {t.family!r};"
            f" choose one of {', '.join(APRILTAG_FAMILIES)}"
        )
    if t.tag_id is None:
        raise TargetError("apriltag target needs field 'tag_id' (the id printed on the tag)")
    n = t.aruco_dictionary().bytesList.shape[0]
    if not isinstance(t.tag_id, int) or isinstance(t.tag_id, bool) or not 0 <= t.tag_id < n:
        raise TargetError(
            f"field 'tag_id' must be an integer from 0 to {n - 1} (family {t.family}),"
            f" got {t.tag_id!r}"
        )
    if not math.isclose(t.spacing_m, t.tag_size_m, rel_tol=1e-9, abs_tol=0.0):
        raise TargetError(
            f"field 'spacing_m' ({t.spacing_m}) must equal tag_size_m ({t.tag_size_m}) for an"
            " apriltag: both are the side of the tag's black square"
        )


def _target_dirs() -> list[Path]:
    dirs = [Path.cwd() / "calib_targets", Path(__file__).resolve().parents[2] / "calib_targets"]
    out = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [o.resolve() for o in out]:
            out.append(d)
    return out


def list_targets() -> list[str]:
    """Names of the targets in ``./calib_targets`` and binjax's own ``calib_targets``, sorted."""
    names = set()
    for d in _target_dirs():
        names.update(p.stem for p in d.glob("*.yaml"))
        names.update(p.stem for p in d.glob("*.yml"))
    return sorted(names)


def _find(name: str) -> Path:
    for d in _target_dirs():
        for ext in (".yaml", ".yml"):
            p = d / f"{name}{ext}"
            if p.is_file():
                return p
    searched = ", ".join(str(d) for d in _target_dirs()) or "no calib_targets folder found"
    available = ", ".join(list_targets()) or "none"
    raise TargetError(
        f"unknown target {name!r}; available: {available} (searched {searched});"
        " or give the path of a target YAML file"
    )


def _parse(raw: Any, source: Path) -> Target:
    if not isinstance(raw, dict):
        raise TargetError(f"expected a mapping of target fields, got {type(raw).__name__}")
    known = set(_REQUIRED) | set(_OPTIONAL)
    for key in raw:
        if key not in known:
            raise TargetError(f"unknown field {key!r}; known fields: {', '.join(sorted(known))}")
    for key in _REQUIRED:
        if key not in raw:
            raise TargetError(f"missing field {key!r}")
    kw = dict(raw)
    for key in ("name", "kind", "dictionary", "family"):
        if key in kw and not isinstance(kw[key], str):
            raise TargetError(f"field {key!r} must be a string, got {kw[key]!r}")
    for key in ("cols", "rows"):
        if not isinstance(kw[key], int) or isinstance(kw[key], bool):
            kind = kw["kind"]
            meaning = f" ({_COLS_MEANING[kind]})" if key == "cols" and kind in _COLS_MEANING else ""
            raise TargetError(f"field {key!r}{meaning} must be an integer, got {kw[key]!r}")
    for key in ("spacing_m", "marker_m", "circle_diameter_m", "size_m", "tag_size_m"):
        if key in kw:
            if not _is_number(kw[key]):
                raise TargetError(f"field {key!r} must be a number of metres, got {kw[key]!r}")
            kw[key] = float(kw[key])
    if "faces" in kw:
        if not isinstance(kw["faces"], list) or not all(isinstance(f, str) for f in kw["faces"]):
            raise TargetError(f"field 'faces' must be a list of face names, got {kw['faces']!r}")
        kw["faces"] = tuple(kw["faces"])
    return Target(**kw, source=source)


def load_target(name_or_path: str | Path | Target) -> Target:
    """Load a target by name (``calib_targets/<name>.yaml``) or from a YAML file's path.

    A Target is returned as is, so functions taking a target accept a name, path or Target.
    A ``Path``, a string ending in ``.yaml``/``.yml`` or containing a path separator, or an
    existing file is read as a path; anything else is looked up in ``./calib_targets`` then in
    binjax's own ``calib_targets``. Raises TargetError naming the file and the bad field.
    """
    if isinstance(name_or_path, Target):
        return name_or_path
    s = str(name_or_path)
    is_path = (
        isinstance(name_or_path, Path)
        or s.endswith((".yaml", ".yml"))
        or "/" in s
        or "\\" in s
        or Path(s).is_file()
    )
    path = Path(s) if is_path else _find(s)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise TargetError(f"{path}: no such target file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise TargetError(f"{path}: cannot read target file ({e})") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise TargetError(f"{path}: not valid YAML ({e})") from None
    try:
        return _parse(raw, path)
    except TargetError as e:
        raise TargetError(f"{path}: {e}") from None
