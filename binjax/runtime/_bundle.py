"""The export bundle (``docs/bundle.md``): layout, manifest schema, safe reading.

A bundle is a directory, or the same files in one ``.zip`` (at its root). ``manifest.json``
describes everything and holds the sha256 of every other file; ``manifest.sig`` holds the
digest of the manifest's canonical form (sha256, or HMAC-SHA256 with a key the plant keeps),
so that no field of the manifest (the safety box, the transforms, ``max_age_s``) changes
unnoticed. Reading never executes anything from the bundle: JSON, ``ast.literal_eval`` for
``.cameramodel`` text, OpenCV FileStorage for YAML, ``np.load(allow_pickle=False)`` for
weights, ``cv2.imdecode`` for PNGs; nothing outside the bundle (no symlink) is followed and
no more than ``MAX_BUNDLE_BYTES`` are read or inflated.
"""

import dataclasses
import hashlib
import hmac
import io
import json
import os
import re
import zipfile
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ._camera_np import CameraNP, parse_cameramodel, parse_opencv_yaml
from ._pipelines import COLOUR_KINDS

SCHEMA_VERSION = "2.1.0"
MANIFEST = "manifest.json"
SIGNATURE = "manifest.sig"
#: the most a bundle may hold, unpacked (bytes); ``BINJAX_MAX_BUNDLE_MB`` raises it
MAX_BUNDLE_BYTES = 256 << 20
_MIN_KEY_BYTES = 16
_SEMVER = re.compile(r"^(\d+)\.(\d+)\.(\d+)$")
_HEX64 = re.compile(r"^[0-9a-f]{64}$")


class BundleError(InputError):
    """A bundle that cannot be used: missing, tampered, malformed or too new."""


def sha256_hex(data: bytes) -> str:
    """The sha256 of ``data`` as 64 lowercase hex digits."""
    return hashlib.sha256(data).hexdigest()


def max_bundle_bytes() -> int:
    """``MAX_BUNDLE_BYTES``, or ``BINJAX_MAX_BUNDLE_MB`` MiB when that is set."""
    v = os.environ.get("BINJAX_MAX_BUNDLE_MB")
    if v is None:
        return MAX_BUNDLE_BYTES
    try:
        return int(float(v) * (1 << 20))
    except ValueError as err:
        raise BundleError(f"BINJAX_MAX_BUNDLE_MB must be a number of MiB, got {v!r}") from err


def _limit_error(source: str, what: str, n: int) -> BundleError:
    return BundleError(
        f"{source}: {what} is {n / (1 << 20):.1f} MiB, over the {max_bundle_bytes() >> 20} MiB"
        " limit for bundles; set BINJAX_MAX_BUNDLE_MB to raise it if the bundle is trusted"
    )


def canonical_manifest(manifest: dict) -> bytes:
    """The manifest's canonical bytes (sorted keys, no spaces, UTF-8): what is signed."""
    return json.dumps(manifest, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode("utf-8")  # fmt: skip


def load_key(path: str | os.PathLike) -> bytes:
    """A signing key from ``path`` (its bytes, surrounding whitespace stripped; >= 16 bytes).

    Raises:
        InputError: the file is missing, unreadable or too short.
    """
    p = Path(path)
    try:
        key = p.read_bytes().strip()
    except OSError as err:
        raise InputError(f"--key-file {p}: cannot read it ({err.strerror})") from err
    if len(key) < _MIN_KEY_BYTES:
        raise InputError(
            f"--key-file {p}: a key needs at least {_MIN_KEY_BYTES} bytes (got {len(key)});"
            " make one with: python -c 'import secrets; print(secrets.token_hex(32))' > KEY"
        )
    return key


def sign_manifest(manifest: dict, *, signing_key: bytes | None = None) -> dict:
    """``manifest.sig``'s content: ``{"algorithm": "sha256", "digest"}`` of the canonical
    manifest, or ``{"algorithm": "hmac-sha256", "key_id", "digest"}`` with ``signing_key``
    (``key_id``: the first 16 hex digits of the key's sha256, to name the key needed)."""
    body = canonical_manifest(manifest)
    if signing_key is None:
        return {"algorithm": "sha256", "digest": sha256_hex(body)}
    return {
        "algorithm": "hmac-sha256",
        "key_id": sha256_hex(signing_key)[:16],
        "digest": hmac.new(signing_key, body, hashlib.sha256).hexdigest(),
    }


def check_signature(
    manifest: dict, sig_bytes: bytes | None, *, signing_key: bytes | None, source: str
) -> None:
    """Raise BundleError unless ``manifest.sig`` matches the manifest (and ``signing_key``).

    A bundle signed with a key needs that key; with a key given, an unsigned bundle is
    refused (the plant asked for signed bundles).
    """
    if sig_bytes is None:
        raise BundleError(
            f"{source} has no {SIGNATURE} (the manifest's digest); re-export it with this binjax"
        )
    try:
        sig = json.loads(sig_bytes.decode("utf-8"))
        algorithm, digest = sig["algorithm"], sig["digest"]
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError) as err:
        raise BundleError(f"{source}: {SIGNATURE} is not a binjax signature ({err!r:.80})") from err
    key = signing_key
    if algorithm == "hmac-sha256" and key is None:
        raise BundleError(
            f"{source} is signed with key {sig.get('key_id')!r}; pass that key (--key-file)"
        )
    if algorithm == "sha256" and key is not None:
        raise BundleError(
            f"{source} is not signed with a key, but a key was given; re-export it with"
            " --key-file (or drop --key-file to accept unsigned bundles)"
        )
    if algorithm not in ("sha256", "hmac-sha256"):
        raise BundleError(f"{source}: {SIGNATURE} algorithm {algorithm!r} is not known")
    want = sign_manifest(manifest, signing_key=key)["digest"]
    if not isinstance(digest, str) or not hmac.compare_digest(digest, want):
        raise BundleError(
            f"{source}: manifest.json does not match its {SIGNATURE} (the manifest was changed"
            " after export" + (", or this is not its key)" if key else ")") + "; re-export it"
        )


def _is_num(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)


class _Check:
    """Walks the manifest; the first bad field raises a BundleError naming its dotted path."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, field: str, want: str, got) -> None:
        raise BundleError(
            f"{self.source}: manifest field {field!r} must be {want}, got {got!r:.120}"
        )

    def get(self, d: dict, key: str, field: str, types, want: str, *, optional=False):
        if key not in d:
            if optional:
                return None
            raise BundleError(f"{self.source}: manifest lacks the field {field!r} ({want})")
        v = d[key]
        if optional and v is None:
            return None
        if not isinstance(v, types):
            self.fail(field, want, v)
        return v

    def vec(self, d: dict, key: str, field: str, n: int) -> np.ndarray:
        v = self.get(d, key, field, list, f"a list of {n} numbers")
        if len(v) != n or not all(_is_num(x) for x in v):
            self.fail(field, f"a list of {n} finite numbers", v)
        return np.asarray(v, dtype=np.float64)

    def number(self, d: dict, key: str, field: str, *, lo: float = -np.inf) -> float:
        v = d.get(key, "<missing>")
        if not _is_num(v) or v < lo:
            self.fail(field, f"a finite number >= {lo}", v)
        return float(v)

    def rigid(self, v, field: str) -> np.ndarray:
        ok = isinstance(v, list) and len(v) == 4
        ok = ok and all(isinstance(r, list) and len(r) == 4 and all(map(_is_num, r)) for r in v)
        if not ok:
            self.fail(field, "a 4x4 list of finite numbers", v)
        T = np.asarray(v, dtype=np.float64)
        R = T[:3, :3]
        if (
            np.abs(R.T @ R - np.eye(3)).max() > 1e-9
            or abs(np.linalg.det(R) - 1) > 1e-9
            or np.any(T[3] != [0, 0, 0, 1])
        ):
            self.fail(field, "a rigid transform (orthonormal rotation, last row 0 0 0 1)", v)
        return T


def parse_schema_version(text, *, source: str = "bundle") -> tuple[int, int, int]:
    """``"MAJOR.MINOR.PATCH"`` as three ints; InputError if it is not semver."""
    m = _SEMVER.match(text) if isinstance(text, str) else None
    if not m:
        raise BundleError(
            f"{source}: manifest field 'schema_version' must be a semver string like"
            f" {SCHEMA_VERSION!r}, got {text!r:.60}"
        )
    return tuple(int(g) for g in m.groups())


def _check_major(manifest: dict, source: str) -> None:
    got = parse_schema_version(manifest.get("schema_version"), source=source)
    ours = parse_schema_version(SCHEMA_VERSION)
    if got[0] != ours[0]:
        older = "a newer" if got[0] > ours[0] else "an older"
        raise BundleError(
            f"{source}: bundle schema_version {'.'.join(map(str, got))} is {older} major"
            f" version than this binjax reads ({SCHEMA_VERSION}); re-export it with a matching"
            " binjax or upgrade the runtime"
        )


def validate_manifest(manifest, *, source: str = "bundle") -> dict:
    """Check a manifest dict field by field (schema 1.x); the first bad field raises.

    Args:
        manifest: the parsed ``manifest.json``.
        source: a name for messages (the bundle's path).

    Returns:
        dict of parsed arrays: ``transforms`` (name -> (4, 4) float64, m), ``box_min_m``,
        ``box_max_m`` ((3,) float64, base frame, m).

    Raises:
        BundleError (an InputError): a newer major ``schema_version`` (naming both versions)
            or the first missing / mistyped field, by its dotted path.
    """
    c = _Check(source)
    if not isinstance(manifest, dict):
        raise BundleError(f"{source}: manifest.json must hold a JSON object")
    _check_major(manifest, source)
    c.get(manifest, "binjax_version", "binjax_version", str, "a string")
    c.get(manifest, "created_utc", "created_utc", str, "an ISO 8601 string")
    units = c.get(manifest, "units", "units", dict, "an object")
    for k, want in (("length", "m"), ("angle", "rad")):
        if units.get(k) != want:
            c.fail(f"units.{k}", repr(want), units.get(k))
    pipe = c.get(manifest, "pipeline", "pipeline", dict, "an object")
    c.get(pipe, "kind", "pipeline.kind", str, "a string")
    c.get(pipe, "config", "pipeline.config", dict, "an object")
    c.get(pipe, "weights", "pipeline.weights", str, "a file name or null", optional=True)
    mount = c.get(manifest, "mount", "mount", str, "'flange' or 'base'")
    if mount not in ("flange", "base"):
        c.fail("mount", "'flange' or 'base'", mount)
    c.get(manifest, "frames", "frames", list, "a list of frame names")
    cams = c.get(manifest, "cameras", "cameras", list, "a list of camera entries")
    if not cams:
        c.fail("cameras", "a non-empty list", cams)
    for i, cam in enumerate(cams):
        f = f"cameras[{i}]"
        if not isinstance(cam, dict):
            c.fail(f, "an object", cam)
        c.get(cam, "name", f"{f}.name", str, "a string")
        a = c.get(cam, "cameramodel", f"{f}.cameramodel", str, "a file name or null", optional=True)
        b = c.get(cam, "opencv_yaml", f"{f}.opencv_yaml", str, "a file name or null", optional=True)
        if a is None and b is None:
            c.fail(f, "an entry with 'cameramodel' or 'opencv_yaml'", cam)
    tr = c.get(manifest, "transforms", "transforms", dict, "an object of 4x4 transforms")
    need = ["T_base_cam0"] + (["T_flange_cam0", "T_base_flange"] if mount == "flange" else [])
    need += ["T_cam1_cam0"] if len(cams) > 1 else []
    for k in need:
        if k not in tr:
            raise BundleError(f"{source}: manifest lacks the field 'transforms.{k}' (4x4, m)")
    transforms = {}
    for k, v in tr.items():
        if not re.match(r"^T_[a-z0-9]+_[a-z0-9]+$", k):
            c.fail(f"transforms.{k}", "named T_<to>_<from> (e.g. T_base_cam0)", k)
        transforms[k] = c.rigid(v, f"transforms.{k}")
    if mount == "flange":
        T = transforms["T_base_flange"] @ transforms["T_flange_cam0"]
        if np.abs(T - transforms["T_base_cam0"]).max() > 1e-9:
            c.fail("transforms.T_base_cam0", "T_base_flange @ T_flange_cam0", tr["T_base_cam0"])
    s = c.get(manifest, "safety", "safety", dict, "an object")
    if s.get("frame") != "base":
        c.fail("safety.frame", "'base'", s.get("frame"))
    lo = c.vec(s, "box_min_m", "safety.box_min_m", 3)
    hi = c.vec(s, "box_max_m", "safety.box_max_m", 3)
    if np.any(lo >= hi):
        c.fail("safety.box_max_m", "greater than box_min_m on every axis", s["box_max_m"])
    c.number(s, "approach_height_m", "safety.approach_height_m", lo=0.0)
    if c.number(s, "max_age_s", "safety.max_age_s", lo=0.0) <= 0:
        c.fail("safety.max_age_s", "a number > 0", s["max_age_s"])
    if "max_tilt_rad" in s and c.number(s, "max_tilt_rad", "safety.max_tilt_rad", lo=0.0) > 1.0:
        c.fail("safety.max_tilt_rad", "a tilt in [0, 1] rad (at most 57 deg)", s["max_tilt_rad"])
    unc = c.get(manifest, "uncertainty", "uncertainty", str, "a file name or null", optional=True)
    if unc is not None and (
        "max_sigma_mm" not in s or c.number(s, "max_sigma_mm", "safety.max_sigma_mm", lo=0.0) <= 0
    ):
        c.fail("safety.max_sigma_mm", "the gripper's tolerance (mm, > 0) beside a sigma map",
               s.get("max_sigma_mm"))  # fmt: skip
    g = c.get(manifest, "golden", "golden", dict, "an object (a golden pair is required)")
    for k in ("left", "right", "expected"):
        c.get(g, k, f"golden.{k}", str, "a file name")
    files = c.get(manifest, "files", "files", dict, "an object of file name -> sha256")
    for name, h in files.items():
        if not isinstance(h, str) or not _HEX64.match(h):
            c.fail(f"files.{name}", "64 lowercase hex digits (sha256)", h)
        if name == MANIFEST or name.startswith("/") or ".." in Path(name).parts or "\\" in name:
            c.fail(f"files.{name}", "a relative path inside the bundle", name)
    refs = [pipe.get("weights"), unc] + [
        cam.get(k) for cam in cams for k in ("cameramodel", "opencv_yaml")
    ]
    refs += list(g.values())
    for r in refs:
        if r is not None and r not in files:
            raise BundleError(f"{source}: {r!r} is referenced by the manifest but not in 'files'")
    return {"transforms": transforms, "box_min_m": lo, "box_max_m": hi}


#: the sigma map's arrays in ``uncertainty.npz``
MAP_KEYS = ("lo", "hi", "cov")


def _check_sigma_map(m: dict, box_min_m, box_max_m, *, source: str = "uncertainty") -> dict:
    """Validate a sigma map and that it covers the safety box; return it as float64 arrays.

    Raises:
        BundleError: a missing / misshapen array, a non-finite or non-symmetric covariance,
            a negative variance, or a map that does not cover the box (named).
    """
    missing = [k for k in MAP_KEYS if k not in m]
    if missing:
        raise BundleError(f"{source}: the sigma map lacks {missing} (lo, hi, cov)")
    lo, hi = (np.asarray(m[k], np.float64) for k in ("lo", "hi"))
    C = np.asarray(m["cov"], np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise BundleError(f"{source}: lo and hi must be (3,) with hi > lo, got {lo}, {hi}")
    if C.ndim != 5 or C.shape[3:] != (3, 3) or min(C.shape[:3]) < 2:
        raise BundleError(f"{source}: cov must be (nx, ny, nz, 3, 3), n >= 2, got {C.shape}")
    if not np.all(np.isfinite(C)) or np.abs(C - C.swapaxes(-1, -2)).max() > 1e-15:
        raise BundleError(f"{source}: cov must be finite and symmetric")
    if np.linalg.eigvalsh(C).min() < -1e-15:
        raise BundleError(f"{source}: cov has a negative variance; re-export the bundle")
    lo_b, hi_b = np.asarray(box_min_m, np.float64), np.asarray(box_max_m, np.float64)
    if np.any(lo > lo_b + 1e-9) or np.any(hi < hi_b - 1e-9):
        raise BundleError(
            f"{source}: the sigma map covers {np.round(1e3 * lo, 1).tolist()} to"
            f" {np.round(1e3 * hi, 1).tolist()} mm but the safety box is"
            f" {np.round(1e3 * lo_b, 1).tolist()} to {np.round(1e3 * hi_b, 1).tolist()} mm;"
            " map the whole box (binjax joint --box)"
        )
    return {"lo": lo, "hi": hi, "cov": C}


@dataclasses.dataclass
class Bundle:
    """A loaded, verified bundle (numpy only).

    Fields:
        source: where it was read from.
        manifest: the manifest dict as stored.
        cameras: one CameraNP per camera (camera k's rt_cam_ref = rt_camk_cam0).
        transforms: name -> (4, 4) float64 rigid transform (m), e.g. ``T_base_cam0``.
        weights: name -> np.ndarray (plain numeric arrays) or {}.
        golden: {"left": uint8 (H, W), "right": uint8 (H, W), "expected": dict}.
        box_min_m, box_max_m: (3,) float64 safety box in the base frame (m).
        uncertainty: the sigma map (``lo``, ``hi``, ``cov``; see ``_uncertainty``) or None.
    """

    source: str
    manifest: dict
    cameras: list[CameraNP]
    transforms: dict
    weights: dict
    golden: dict
    box_min_m: np.ndarray
    box_max_m: np.ndarray
    uncertainty: dict | None = None

    @property
    def kind(self) -> str:
        """The pipeline kind (``manifest['pipeline']['kind']``)."""
        return self.manifest["pipeline"]["kind"]

    @property
    def config(self) -> dict:
        """The pipeline config (plain JSON types)."""
        return self.manifest["pipeline"]["config"]

    @property
    def safety(self) -> dict:
        """The safety envelope entry of the manifest."""
        return self.manifest["safety"]


def _read_files(path: Path, source: str) -> dict[str, bytes]:
    """Every file of a bundle directory or zip (name -> bytes): no symlink followed, no
    member outside the bundle, at most ``max_bundle_bytes()`` in all (sizes checked before a
    byte is inflated), members not listed in the manifest refused before they are read."""
    limit = max_bundle_bytes()
    if path.is_dir():
        files, total = {}, 0
        for p in sorted(path.rglob("*")):
            if p.is_symlink():
                raise BundleError(
                    f"{source}: {p.relative_to(path).as_posix()!r} is a symbolic link; a bundle"
                    " holds plain files only"
                )
            if p.is_file():
                total += p.stat().st_size
                if total > limit:
                    raise _limit_error(source, "the directory", total)
                files[p.relative_to(path).as_posix()] = p.read_bytes()
        return files
    if path.is_file():
        try:
            with zipfile.ZipFile(path) as z:
                infos = [i for i in z.infolist() if not i.is_dir()]
                total = sum(i.file_size for i in infos)
                if total > limit:
                    raise _limit_error(source, "the unpacked zip", total)
                names = {i.filename for i in infos}
                listed = None
                if MANIFEST in names:
                    try:
                        listed = set(json.loads(z.read(MANIFEST).decode("utf-8"))["files"])
                    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError):
                        listed = None  # read_bundle names the problem
                out = {}
                for info in infos:
                    n = info.filename
                    if listed is not None and n not in listed | {MANIFEST, SIGNATURE}:
                        raise BundleError(f"{source}: file {n!r} is not listed in the manifest")
                    with z.open(info) as f:
                        data = f.read(info.file_size + 1)
                    if len(data) > info.file_size:  # a member that inflates past its header
                        raise _limit_error(source, f"member {n!r}", len(data))
                    out[n] = data
                return out
        except zipfile.BadZipFile as err:
            raise BundleError(
                f"bundle {path} is neither a directory nor a .zip file ({err})"
            ) from err
    raise BundleError(f"bundle {path} does not exist (give a bundle directory or .zip)")


def _decode_image(data: bytes, name: str, source: str, *, colour: bool) -> np.ndarray:
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    want_nd = 3 if colour else 2
    if img is None or img.dtype != np.uint8 or img.ndim != want_nd:
        what = "an 8-bit BGR colour PNG" if colour else "an 8-bit grayscale PNG"
        raise BundleError(f"{source}: {name} must be {what} (pipeline kind's input)")
    return img


def load_weights_npz(data: bytes, *, source: str = "weights") -> dict:
    """Plain numeric arrays from ``.npz`` bytes, read with ``allow_pickle=False``.

    Args:
        data: the file's bytes.
        source: a name for messages.

    Returns:
        dict name -> np.ndarray (integer, float or bool dtype).
    """
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            total = sum(i.file_size for i in zf.infolist())
    except zipfile.BadZipFile as err:
        raise BundleError(f"{source}: not a plain-array .npz ({err})") from err
    if total > max_bundle_bytes():
        raise _limit_error(source, "the unpacked weights", total)
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise BundleError(f"{source}: not a plain-array .npz ({err})") from err
    for k, v in out.items():
        if v.dtype.kind not in "fiub":
            raise BundleError(f"{source}: array {k!r} has dtype {v.dtype}; only numbers allowed")
    return out


def read_bundle(path: str | os.PathLike, *, signing_key: bytes | None = None) -> Bundle:
    """Read and verify a bundle directory or ``.zip`` (numpy + OpenCV only).

    Checks, in order: the size limit and no symlinks; ``manifest.json`` is JSON; its
    ``schema_version`` major equals this reader's; ``manifest.sig`` matches the canonical
    manifest (HMAC with ``signing_key`` when the bundle was signed with one); every field (the first
    bad one is named); every listed file exists and its sha256 matches; no file is unlisted;
    the camera files, weights and golden pair parse, and the golden images have camera 0's
    size; camera 1's ``rt_cam_ref`` agrees with ``transforms.T_cam1_cam0``.

    Args:
        path: the bundle directory or ``.zip``.
        signing_key: the plant's key (``load_key``) when bundles are signed; None accepts
            only bundles signed without a key.

    Returns:
        Bundle (see its fields).

    Raises:
        BundleError (an InputError): the reason, naming the file or field.
    """
    path = Path(path)
    source = f"bundle {path}"
    files = _read_files(path, source)
    if MANIFEST not in files:
        raise BundleError(f"{source} has no {MANIFEST}; is it a binjax export bundle?")
    try:
        manifest = json.loads(files[MANIFEST].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise BundleError(f"{source}: {MANIFEST} is not valid JSON ({err})") from err
    if isinstance(manifest, dict):
        _check_major(manifest, source)
    check_signature(manifest, files.get(SIGNATURE), signing_key=signing_key, source=source)
    parsed = validate_manifest(manifest, source=source)
    listed = manifest["files"]
    for name, digest in listed.items():
        if name not in files:
            raise BundleError(f"{source}: file {name!r} listed in the manifest is missing")
        if sha256_hex(files[name]) != digest:
            raise BundleError(
                f"{source}: file {name!r} does not match its sha256 in the manifest (changed or"
                " corrupted); re-export the bundle"
            )
    extra = sorted(set(files) - set(listed) - {MANIFEST, SIGNATURE})
    if extra:
        raise BundleError(f"{source}: file {extra[0]!r} is not listed in the manifest")
    cameras = []
    for i, cam in enumerate(manifest["cameras"]):
        name = cam.get("cameramodel") or cam["opencv_yaml"]
        parse = parse_cameramodel if cam.get("cameramodel") else parse_opencv_yaml
        try:
            text = files[name].decode("utf-8", errors="replace")
            cameras.append(parse(text, source=f"{source}: {name}"))
        except BundleError:
            raise
        except InputError as err:
            raise BundleError(str(err)) from err
        if i == 0 and np.abs(cameras[0].rt_cam_ref).max() > 1e-12:
            raise BundleError(f"{source}: camera 0 must be the rig's reference (rt_cam_ref = 0)")
    tr = parsed["transforms"]
    if len(cameras) > 1:
        rvec = cameras[1].rt_cam_ref
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rvec[:3].reshape(3, 1))[0]
        T[:3, 3] = rvec[3:]
        if np.abs(T - tr["T_cam1_cam0"]).max() > 1e-9:
            raise BundleError(
                f"{source}: transforms.T_cam1_cam0 disagrees with camera 1's rt_cam_ref"
            )
    w = manifest["pipeline"].get("weights")
    weights = load_weights_npz(files[w], source=f"{source}: {w}") if w else {}
    g = manifest["golden"]
    try:
        expected = json.loads(files[g["expected"]].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise BundleError(f"{source}: {g['expected']} is not valid JSON ({err})") from err
    colour = manifest["pipeline"]["kind"] in COLOUR_KINDS
    golden = {k: _decode_image(files[g[k]], g[k], source, colour=colour) for k in ("left", "right")}
    golden["expected"] = expected
    want = tuple(cameras[0].imagersize)[::-1]
    for k in ("left", "right"):
        if golden[k].shape[:2] != want:
            raise BundleError(
                f"{source}: the golden {k} image is {golden[k].shape[:2][::-1]} (W, H) but camera 0"
                f" is calibrated for {want[::-1]}; the cameras and the images do not belong"
                " together"
            )
    lo, hi = parsed["box_min_m"], parsed["box_max_m"]
    unc = manifest.get("uncertainty")
    if unc is not None:
        m = load_weights_npz(files[unc], source=f"{source}: {unc}")
        unc = _check_sigma_map(m, lo, hi, source=f"{source}: {unc}")
    return Bundle(str(path), manifest, cameras, tr, weights, golden, lo, hi, unc)
