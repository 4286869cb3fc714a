"""Robot pose files: ViSP 6x1 vectors, 4x4 matrices, and time-stamped ``x y z qx qy qz qw`` CSV.

Every reader returns ``T_base_flange`` (or, for a generic CSV, ``T_a_b`` of whatever the file
holds) as (N, 4, 4) float64 homogeneous transforms in metres (``docs/conventions.md``:
``p_base = R @ p_flange + t``) and raises ``binjax.errors.InputError`` naming the file (and the
line) for anything it cannot use: a missing or unreadable file, a malformed number, NaN, a
rotation that is not a rotation, or translations that look like millimetres.
"""

import math
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from ..errors import InputError
from ._common import atomic_write_text, read_text, readable_path

POSE_FORMATS = ("visp", "matrix4x4", "csv-xyz-qxyzw")
# ``|R^T R - I|`` (largest entry) above this, or det(R) < 0: not a rotation.
ROTATION_TOL = 1e-6
# ``| |q| - 1 |`` above this: not a unit quaternion (text files print ~6-17 digits).
QUATERNION_NORM_TOL = 1e-3
# Median translation norm (m) above which poses are taken for millimetres.
MAX_MEDIAN_TRANSLATION_M = 5.0

_NUMBER_SPLIT = re.compile(r"[,\s;]+")


# ------------------------------------------------------------------ rotations (numpy, float64)


def _R_from_thetau(r: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix of the rotation vector ``r`` (axis * angle, rad): Rodrigues."""
    theta = math.sqrt(float(r @ r))
    K = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
    if theta < 1e-8:  # second-order Taylor: exact to float64 below this angle
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (math.sin(theta) / theta) * K + ((1 - math.cos(theta)) / theta**2) * (K @ K)


def _R_from_q_xyzw(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of unit quaternions (N, 4), scalar last."""
    x, y, z, w = np.moveaxis(np.asarray(q_xyzw, dtype=np.float64), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _q_xyzw_from_R(R: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions, scalar last and >= 0, of rotation matrices (N, 3, 3).

    Shepperd's method: the largest of w, x, y, z is found first, so no branch divides by a
    small number.
    """
    R = np.asarray(R, dtype=np.float64).reshape(-1, 3, 3)
    out = np.empty((len(R), 4))
    for k, m in enumerate(R):
        tr = m[0, 0] + m[1, 1] + m[2, 2]
        i = int(np.argmax([tr, m[0, 0], m[1, 1], m[2, 2]]))
        if i == 0:
            s = 2 * math.sqrt(max(1 + tr, 0.0))
            q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
        elif i == 1:
            s = 2 * math.sqrt(max(1 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
            q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif i == 2:
            s = 2 * math.sqrt(max(1 + m[1, 1] - m[0, 0] - m[2, 2], 0.0))
            q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = 2 * math.sqrt(max(1 + m[2, 2] - m[0, 0] - m[1, 1], 0.0))
            q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
        q = np.asarray(q)
        out[k] = q if q[3] >= 0 else -q
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _nearest_rotation(R: np.ndarray) -> np.ndarray:
    """The rotation nearest (Frobenius) to each of (N, 3, 3) ``R``, by SVD."""
    U, _, Vt = np.linalg.svd(R)
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[:, :, 2] *= d[:, None]
    return U @ Vt


# ------------------------------------------------------------------ validation


def _check_rotations(T: np.ndarray, where: Sequence[str]) -> None:
    """InputError naming ``where[i]`` for the first T[i] whose 3x3 block is not a rotation."""
    R = T[:, :3, :3]
    err = np.abs(np.swapaxes(R, 1, 2) @ R - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    for i in range(len(T)):
        if err[i] > ROTATION_TOL or det[i] < 0:
            what = (
                f"det(R) = {det[i]:.6g} < 0 (a reflection)"
                if det[i] < 0
                else f"|R^T R - I| = {err[i]:.3g} > {ROTATION_TOL:g}"
            )
            raise InputError(
                f"{where[i]}: the 3x3 block is not a rotation matrix ({what}); write the"
                " rotation with at least 7 significant digits and check the row-major order"
                " (the translation is the last column, the last row is 0 0 0 1)"
            )


def _check_bottom_rows(T: np.ndarray, where: Sequence[str]) -> None:
    bad = np.abs(T[:, 3, :] - [0.0, 0.0, 0.0, 1.0]).max(axis=1) > 1e-9
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(
            f"{where[i]}: the last row of the 4x4 matrix is {T[i, 3].tolist()}, not [0, 0, 0, 1];"
            " give a homogeneous transform, row-major (the 16 numbers row after row)"
        )


def _check_finite(values: np.ndarray, where: str) -> None:
    if not np.all(np.isfinite(values)):
        raise InputError(f"{where}: the pose holds NaN or infinity; remove or fix that pose")


def _check_scale(T: np.ndarray, what: str) -> None:
    """InputError when the median translation norm (m) is implausibly large for a robot."""
    if len(T) == 0:
        return
    median = float(np.median(np.linalg.norm(T[:, :3, 3], axis=1)))
    if median > MAX_MEDIAN_TRANSLATION_M:
        raise InputError(
            f"{what}: the translations have a median length of {median:.6g}, more than"
            f" {MAX_MEDIAN_TRANSLATION_M:g} m: these look like millimetres; binjax wants metres:"
            " divide the translations by 1000"
        )


def _check_T(T: np.ndarray, where: Sequence[str]) -> np.ndarray:
    """Validate (N, 4, 4) transforms; return them with each rotation made exactly orthonormal."""
    for i in range(len(T)):
        _check_finite(T[i], where[i])
    _check_bottom_rows(T, where)
    _check_rotations(T, where)
    T = T.copy()
    if len(T):
        T[:, :3, :3] = _nearest_rotation(T[:, :3, :3])
    return T


# ------------------------------------------------------------------ parsing


def _number_from_stem(path: Path) -> int | None:
    """The last integer in the file name's stem (``franka_pose_rPe_12.yaml`` -> 12), or None."""
    found = re.findall(r"\d+", path.stem)
    return int(found[-1]) if found else None


def _numbers(line: str, where: str) -> list[float]:
    tokens = [t for t in _NUMBER_SPLIT.split(line.strip()) if t]
    try:
        return [float(t) for t in tokens]
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise InputError(f"{where}: {bad!r} is not a number; fix or remove the line") from None


def _is_float(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _data_lines(path: Path, what: str) -> list[tuple[int, str]]:
    """(line number, text) of the lines that hold data: no blank lines, ``#`` comments, or a
    header (a first data line with letters in it that does not parse as numbers)."""
    text = read_text(readable_path(path, what), what)
    out = []
    header_checked = False
    for n, line in enumerate(text.splitlines(), start=1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if not header_checked:
            header_checked = True
            # a first line with letters other than e/E (exponents) that is not all numbers
            if re.search(r"[A-DF-Za-df-z_]", line) and not all(
                _is_float(t) for t in _NUMBER_SPLIT.split(line) if t
            ):
                continue
        out.append((n, line))
    if not out:
        raise InputError(f"{what} {str(path)!r} holds no numbers; is it the right file?")
    return out


def _read_visp(path: Path) -> np.ndarray:
    """One (4, 4) T_base_flange from ViSP's ``vpPoseVector`` YAML (rows: 6, cols: 1, data)."""
    what = "ViSP pose file"
    text = read_text(readable_path(path, what), what)
    hint = (
        "expected ViSP's pose vector YAML: 'rows: 6', 'cols: 1',"
        " 'data: [[tx], [ty], [tz], [tux], [tuy], [tuz]]' (metres, theta-u radians)"
    )
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise InputError(f"{path}: not valid YAML ({err}); {hint}") from None
    if not isinstance(raw, dict) or "data" not in raw:
        raise InputError(f"{path}: no 'data' field; {hint}")
    if raw.get("rows", 6) != 6 or raw.get("cols", 1) != 1:
        raise InputError(f"{path}: rows {raw.get('rows')!r}, cols {raw.get('cols')!r}; {hint}")
    data = raw["data"]
    if not isinstance(data, list):
        raise InputError(f"{path}: 'data' is not a list; {hint}")
    flat = []
    for item in data:
        item = item if isinstance(item, list) else [item]
        for v in item:
            if isinstance(v, str) and _is_float(v):  # YAML 1.1 reads 1e-05 (no dot) as text
                v = float(v)
            if isinstance(v, bool) or not isinstance(v, int | float):
                raise InputError(f"{path}: {v!r} in 'data' is not a number; {hint}")
            flat.append(float(v))
    if len(flat) != 6:
        raise InputError(f"{path}: 'data' holds {len(flat)} numbers, not 6; {hint}")
    v = np.asarray(flat)
    _check_finite(v, str(path))
    T = np.eye(4)
    T[:3, :3] = _R_from_thetau(v[3:])
    T[:3, 3] = v[:3]
    return T


def _read_matrix_file(path: Path, *, one_file: bool) -> list[tuple[str, np.ndarray]]:
    """(where, 16 numbers) per pose: a 4x4 layout, or lines of 16 (one_file: any number)."""
    what = "pose file"
    lines = _data_lines(path, what)
    rows = [(n, _numbers(line, f"{path}:{n}")) for n, line in lines]
    counts = {len(v) for _, v in rows}
    if counts == {16} and (one_file or len(rows) == 1):
        return [(f"{path}:{n}", np.asarray(v)) for n, v in rows]
    if counts == {4} and len(rows) in (3, 4):
        flat = np.concatenate([v for _, v in rows])
        if len(rows) == 3:  # a 3x4 [R | t]
            flat = np.concatenate([flat, [0.0, 0.0, 0.0, 1.0]])
        return [(str(path), flat)]
    total = sum(len(v) for _, v in rows)
    if counts == {16}:
        raise InputError(
            f"{path}: {len(rows)} lines of 16 numbers in one of several pose files; give one"
            " pose per file, or pass the single file alone (one line per view)"
        )
    if total == 16:
        return [(str(path), np.concatenate([v for _, v in rows]))]
    raise InputError(
        f"{path}: expected a 4x4 matrix (4 lines of 4 numbers, or 16 numbers on one line)"
        f"{' or one line of 16 numbers per view' if one_file else ''}, row-major, metres;"
        f" found {len(rows)} lines holding {sorted(counts)} numbers"
    )


def read_pose_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a time-stamped pose CSV: one line ``t, x, y, z, qx, qy, qz, qw`` per pose.

    t in seconds, x y z in metres, the quaternion scalar-last (``q_xyzw``, any sign).
    Separators: commas and/or spaces; ``#`` comments, blank lines and one header line are
    skipped. Each quaternion must have a norm within ``QUATERNION_NORM_TOL`` of 1 (it is then
    normalised). The file's frames are whatever it holds: ``T[i]`` maps the pose's child frame
    to its parent (the ETHZ files: hand -> base, camera -> target).

    Returns ``(t, T)``: t (N,) float64 seconds, strictly increasing (sorted here if the file
    is not; equal time stamps raise); T (N, 4, 4) float64 (translation in m). No scale check
    (a pose stream need not be a robot's): ``read_robot_poses`` adds it.
    """
    path = Path(path)
    what = "pose CSV file"
    rows = []
    for n, line in _data_lines(path, what):
        where = f"{path}:{n}"
        v = _numbers(line, where)
        if len(v) != 8:
            raise InputError(
                f"{where}: {len(v)} numbers; expected 8, 't, x, y, z, qx, qy, qz, qw'"
                " (seconds, metres, quaternion scalar last)"
            )
        v = np.asarray(v)
        _check_finite(v, where)
        norm = float(np.linalg.norm(v[4:]))
        if abs(norm - 1) > QUATERNION_NORM_TOL:
            raise InputError(
                f"{where}: the quaternion (qx, qy, qz, qw) has norm {norm:.6g}, not 1: this is"
                " not a rotation; check the column order (t, x, y, z, qx, qy, qz, qw, scalar"
                " last) and write unit quaternions"
            )
        rows.append(v)
    data = np.stack(rows)
    t = data[:, 0].copy()
    order = np.argsort(t, kind="stable")
    data, t = data[order], t[order]
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(
            f"{path}: two poses share the time stamp {float(t[k])!r} s; remove the duplicate"
        )
    q_xyzw = data[:, 4:] / np.linalg.norm(data[:, 4:], axis=1, keepdims=True)
    T = np.tile(np.eye(4), (len(data), 1, 1))
    T[:, :3, :3] = _R_from_q_xyzw(q_xyzw)
    T[:, :3, 3] = data[:, 1:4]
    return t, T


def read_robot_poses(
    paths: Sequence[str | os.PathLike] | str | os.PathLike, *, fmt: str
) -> tuple[list[int | None], np.ndarray]:
    """Read robot poses ``T_base_flange`` (flange -> base) from one file or one file per view.

    paths: a list of files (one pose each), or one file (for ``matrix4x4`` and
    ``csv-xyz-qxyzw``: every pose, one per line, in view order). fmt, one of ``POSE_FORMATS``:
        ``visp``: ViSP's ``vpPoseVector`` YAML, ``rows: 6, cols: 1, data: [[tx], [ty], [tz],
            [tux], [tuy], [tuz]]``: translation (m) then the theta-u rotation vector (rad);
            one file per view (``franka_pose_rPe_1.yaml``).
        ``matrix4x4``: a row-major 4x4 (16 numbers: 4 lines of 4, or one line; a 3x4 [R | t]
            is completed) per file, or one file with one line of 16 numbers per view.
        ``csv-xyz-qxyzw``: ``t, x, y, z, qx, qy, qz, qw`` lines (``read_pose_csv``; the times
            are dropped here: call ``read_pose_csv`` to keep them).
    Paths are read in the order given. A file holding a single pose gets its stem's number.

    Returns ``(numbers, T_base_flange)``: numbers, per pose, the last integer in its file
    name's stem (``franka_pose_rPe_12.yaml`` -> 12; None if the stem has none), or None for
    every pose of a one-file form, so views can be paired with images by number or by order;
    T_base_flange (N, 4, 4) float64, metres, each rotation projected onto SO(3) (it is within
    ``ROTATION_TOL`` already).

    Raises InputError for an unknown format, a missing or malformed file (named, with the
    line), NaN, a rotation block that is not a rotation (``|R^T R - I| > ROTATION_TOL`` or
    det < 0; a quaternion norm off 1 by more than ``QUATERNION_NORM_TOL``), translations whose
    median norm exceeds ``MAX_MEDIAN_TRANSLATION_M`` (millimetres given as metres), two files
    with the same number, or no file at all.
    """
    if fmt not in POSE_FORMATS:
        raise InputError(f"unknown pose format {fmt!r}; choose one of {', '.join(POSE_FORMATS)}")
    if isinstance(paths, str | os.PathLike):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("no pose files given; pass the pose files (or the one pose file)")
    one_file = len(paths) == 1
    numbers: list[int | None] = []
    mats: list[np.ndarray] = []
    where: list[str] = []
    if fmt == "visp":
        for p in paths:
            mats.append(_read_visp(p))
            numbers.append(_number_from_stem(p))
            where.append(str(p))
    elif fmt == "matrix4x4":
        for p in paths:
            poses = _read_matrix_file(p, one_file=one_file)
            for w, flat in poses:
                where.append(w)
                mats.append(flat.reshape(4, 4))
                numbers.append(None if one_file and len(poses) > 1 else _number_from_stem(p))
    else:
        for p in paths:
            _, T = read_pose_csv(p)
            if not one_file and len(T) != 1:
                raise InputError(
                    f"{p}: {len(T)} poses in one of several CSV files; give one file holding"
                    " every pose (one line per view), or one pose per file"
                )
            mats.extend(T)
            numbers.extend([None] * len(T) if one_file else [_number_from_stem(p)])
            where.extend(f"{p} pose {k}" for k in range(len(T)))
    T = _check_T(np.stack(mats).astype(np.float64), where)
    _check_scale(T, str(paths[0]) if one_file else f"{len(paths)} pose files ({paths[0]}, ...)")
    seen: dict[int, Path] = {}
    if not one_file:
        for n, p in zip(numbers, paths, strict=True):
            if n is not None and n in seen:
                raise InputError(
                    f"{seen[n]} and {p} both carry the number {n}; views pair with images by"
                    " the last number in the file name: rename one"
                )
            if n is not None:
                seen[n] = p
    return numbers, T


def write_robot_poses(
    path: str | os.PathLike,
    T: np.ndarray,
    *,
    fmt: str = "matrix4x4",
    t: np.ndarray | None = None,
) -> Path:
    """Write poses ``T`` (N, 4, 4) (or one (4, 4)) in a one-file form; return the path.

    fmt ``matrix4x4``: one line of 16 numbers (row-major, metres) per pose; ``csv-xyz-qxyzw``:
    ``t, x, y, z, qx, qy, qz, qw`` per pose with the times ``t`` (N,) in seconds (required;
    quaternions scalar last, qw >= 0). Numbers are written as Python's shortest exact repr, so
    ``read_robot_poses`` / ``read_pose_csv`` give back the same float64 values (rotations up to
    their SO(3) projection, quaternions up to rounding). The file starts with a ``#`` comment
    naming the columns and is replaced atomically. The poses are validated as the readers do
    (NaN, rotation).
    """
    if fmt not in ("matrix4x4", "csv-xyz-qxyzw"):
        extra = (
            " (visp is one file per view: write each with its own name)" if fmt == "visp" else ""
        )
        raise InputError(
            f"cannot write pose format {fmt!r}{extra}; choose matrix4x4 or csv-xyz-qxyzw"
        )
    T = np.asarray(T, dtype=np.float64)
    if T.shape == (4, 4):
        T = T[None]
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(f"poses must be (N, 4, 4) homogeneous transforms, got shape {T.shape}")
    _check_T(T, [f"pose {i}" for i in range(len(T))])

    def g(v: float) -> str:
        return repr(float(v))  # shortest repr that round-trips float64 exactly

    if fmt == "matrix4x4":
        lines = ["# T (row-major 4x4 per line: r00 r01 r02 tx r10 ... 0 0 0 1), metres"]
        lines += [" ".join(g(v) for v in m.ravel()) for m in T]
    else:
        if t is None:
            raise InputError("csv-xyz-qxyzw needs the time stamps: pass t=(N,) seconds")
        t = np.asarray(t, dtype=np.float64).reshape(-1)
        if t.shape != (len(T),):
            raise InputError(f"{len(t)} time stamps for {len(T)} poses; give one per pose")
        q_xyzw = _q_xyzw_from_R(T[:, :3, :3])
        lines = ["# t [s], x, y, z [m], qx, qy, qz, qw"]
        lines += [
            ", ".join(g(v) for v in [ti, *m[:3, 3], *q])
            for ti, m, q in zip(t, T, q_xyzw, strict=True)
        ]
    return atomic_write_text(path, "\n".join(lines) + "\n")
