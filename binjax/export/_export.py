"""Writing export bundles (``docs/bundle.md``) from fitted pipelines and run directories."""

import datetime
import io
import json
import math
import os
import shutil
import tempfile
import zipfile
from pathlib import Path

import cv2
import numpy as np

from .. import __version__
from ..base import T_from_rt, check_not_input
from ..errors import InputError
from ..runtime import (
    MANIFEST,
    SCHEMA_VERSION,
    SIGNATURE,
    read_bundle,
    sha256_hex,
    sign_manifest,
    validate_manifest,
)

_MOUNTS = ("flange", "base")


def _rigid(T, name: str) -> list:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InputError(f"{name} must be a finite 4x4 transform, got shape {T.shape}")
    return T.tolist()


def _png(img: np.ndarray, name: str) -> bytes:
    img = np.asarray(img)
    if img.dtype != np.uint8 or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        raise InputError(
            f"{name} must be a uint8 (H, W) gray or (H, W, 3) BGR image, got {img.dtype}"
            f" {img.shape}"
        )
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InputError(f"could not encode {name} as PNG")
    return buf.tobytes()


_JIT = {}


def _unproject_jit():
    if "unproject" not in _JIT:
        import jax

        from ..camera import unproject

        _JIT["unproject"] = jax.jit(unproject, static_argnames=("lensmodel", "iterations"))
    return _JIT["unproject"]


def reference_pick(locate: dict, camera, T_base_cam0: np.ndarray) -> dict:
    """The pick pose of a pipeline result computed with JAX (binjax.camera.unproject).

    The runtime's numpy/OpenCV path must agree with this within 1e-6 relative (the golden
    pair's expected output and the parity tests).

    Args:
        locate: a pipeline result (``centroid_px`` px, ``z_m`` m, ``angle_rad``, ``found``).
        camera: camera 0, a ``binjax.camera.CameraModel``.
        T_base_cam0: (4, 4) float64 camera 0 in the base frame at capture (m).

    Returns:
        dict ``{"T_base_tool": (4, 4) list or None, "p_base_m": (3,) list or None}``: tool z
        down (base -z), tool x along the blob's major axis, yaw in (-pi/2, pi/2]; or the
        pose the JAX pipeline located itself (``locate["T_base_tool"]``, e.g.
        ``binjax.pick.locate_top_face``'s for the ``stereo_plane`` kind).
    """
    import jax.numpy as jnp

    if not locate.get("found"):
        return {"T_base_tool": None, "p_base_m": None}
    if locate.get("T_base_tool") is not None:
        T = np.asarray(locate["T_base_tool"], np.float64).reshape(4, 4)
        return {"T_base_tool": T.tolist(), "p_base_m": T[:3, 3].tolist()}
    q = np.asarray(locate["centroid_px"], dtype=np.float64)
    z = float(locate["z_m"])
    a = float(locate.get("angle_rad") or 0.0)
    d = 10.0 * np.array([math.cos(a), math.sin(a)])
    v, _ = _unproject_jit()(
        jnp.asarray(np.stack([q, q - d, q + d])),
        jnp.asarray(camera.intrinsics),
        lensmodel=camera.lensmodel,
    )
    v = np.asarray(v)
    P = v * (z / v[:, 2:3])
    T0 = np.asarray(T_base_cam0, dtype=np.float64)
    Pb = P @ T0[:3, :3].T + T0[:3, 3]
    axis = Pb[2] - Pb[1]
    yaw = math.atan2(axis[1], axis[0])
    yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = Pb[0]
    return {"T_base_tool": T.tolist(), "p_base_m": Pb[0].tolist()}


def write_bundle(
    out: str | os.PathLike,
    *,
    cameras,
    mount: str,
    transforms: dict,
    pipeline: dict,
    safety: dict,
    weights: dict | None = None,
    golden: dict | None = None,
    uncertainty: dict | None = None,
    signing_key: bytes | None = None,
    force: bool = False,
    inputs=(),
) -> Path:
    """Write an export bundle directory, or a ``.zip`` when ``out`` ends in ``.zip``.

    SYNOPSIS
        write_bundle("b.zip", cameras=[left, right], mount="flange",
                     transforms={"T_flange_cam0": H, "T_base_flange": view_pose},
                     pipeline={"kind": "hema", "config": cfg}, weights={"W1": W1, "W2": W2},
                     safety={"box_min_m": [...], "box_max_m": [...], "approach_height_m": 0.1,
                             "max_age_s": 1.0},
                     golden={"left": L, "right": R, "locate": jax_result})

    Args:
        out: the bundle path (a new or empty directory, or FILE.zip); written to a temporary
            sibling first and moved into place whole, after the result reads back.
        cameras: ``binjax.camera.CameraModel`` per camera; camera 0's ``rt_cam_ref`` is zero,
            camera k's is rt_camk_cam0 (rad, m).
        mount: ``"flange"`` (eye-in-hand: give ``T_flange_cam0`` and ``T_base_flange``, the
            fixed view pose at capture) or ``"base"`` (give ``T_base_cam0``).
        transforms: name -> (4, 4) float64 (m). ``T_base_cam0`` and ``T_cam1_cam0`` are
            derived when missing.
        pipeline: ``{"kind": str, "config": dict of JSON types}``.
        safety: ``box_min_m``, ``box_max_m`` ((3,), base frame, m), ``approach_height_m``,
            ``max_age_s``.
        weights: name -> numeric np.ndarray, stored as ``weights.npz`` (no pickle).
        golden: ``{"left", "right"}`` uint8 (H, W) images of camera 0's size plus
            ``"locate"`` (the JAX pipeline's result on them) or ``"expected"`` (a dict with
            ``T_base_tool``, None for a pair that must give no pick). Required: the runtime
            self-tests on it before its first pose.
        uncertainty: the pick sigma map ``{"lo", "hi", "cov"}`` (``binjax.joint.RigChain.
            sigma_map``, covering the safety box), stored as ``uncertainty.npz``; then
            ``safety.max_sigma_mm`` (the gripper's tolerance) is required and the runtime
            refuses picks whose 1-sigma exceeds it.
        signing_key: the plant's key (``binjax.runtime.load_key``): ``manifest.sig`` is then
            an HMAC-SHA256 that only holders of the key can make; None: a plain sha256.
        force: replace an existing non-empty ``out`` that is a bundle (never anything else).
        inputs: paths the bundle is made from; an ``out`` that is, holds or lies inside one
            is refused (``binjax.base.check_not_input``).

    Returns:
        The path written.
    """
    from ..io import write_cameramodel, write_opencv_yaml

    out = Path(out)
    check_not_input(out, inputs)
    if out.exists() and (out.is_file() or any(out.iterdir())):
        if not force:
            raise InputError(f"--out {out} exists; choose a new path or pass --force")
        if not _is_bundle(out):
            raise InputError(
                f"--out {out} is not a binjax bundle, so --force will not replace it; choose"
                " another path"
            )
    cameras = list(cameras)
    if not cameras:
        raise InputError("a bundle needs at least one camera")
    if golden is None:
        raise InputError(
            "a bundle needs a golden pair (golden={'left', 'right', 'locate' or 'expected'}):"
            " the runtime checks itself on it before it sends a pose"
        )
    size = tuple(int(v) for v in cameras[0].imagersize)
    for k in ("left", "right"):
        shape = np.shape(golden.get(k))[:2]
        if shape[::-1] != size:
            raise InputError(
                f"the golden {k} image is {shape[::-1]} (W, H) but camera 0 is calibrated for"
                f" {size}; the cameras and the images must belong together"
            )
    if mount not in _MOUNTS:
        raise InputError(f"mount must be 'flange' or 'base', got {mount!r}")
    tr = {k: _rigid(v, k) for k, v in transforms.items()}
    if mount == "flange":
        for k in ("T_flange_cam0", "T_base_flange"):
            if k not in tr:
                raise InputError(f"an eye-in-hand bundle needs transforms[{k!r}]")
        tr["T_base_cam0"] = (
            np.asarray(tr["T_base_flange"]) @ np.asarray(tr["T_flange_cam0"])
        ).tolist()
    elif "T_base_cam0" not in tr:
        raise InputError("a fixed-camera bundle needs transforms['T_base_cam0']")
    if len(cameras) > 1:
        tr["T_cam1_cam0"] = T_from_rt(np.asarray(cameras[1].rt_cam_ref)).tolist()
    files: dict[str, bytes] = {}
    entries = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, cam in enumerate(cameras):
            e = {"name": f"cam{k}", "cameramodel": None, "opencv_yaml": f"cameras/cam{k}.yml"}
            p = Path(tmp) / f"cam{k}.yml"
            write_opencv_yaml(p, [cam])
            files[e["opencv_yaml"]] = p.read_bytes()
            if cam.lensmodel not in ("fisheye", "opencv14"):
                p = Path(tmp) / f"cam{k}.cameramodel"
                write_cameramodel(
                    p, cam, note=f"binjax export: camera {k} (rt_cam_ref = rt_cam{k}_cam0)"
                )
                e["cameramodel"] = f"cameras/cam{k}.cameramodel"
                files[e["cameramodel"]] = p.read_bytes()
            entries.append(e)
        if len(cameras) > 1:
            p = Path(tmp) / "rig.yml"
            write_opencv_yaml(p, cameras)
            files["cameras/rig.yml"] = p.read_bytes()
    wname = None
    if weights:
        arrays = {k: np.asarray(v) for k, v in weights.items()}
        for k, v in arrays.items():
            if v.dtype.kind not in "fiub":
                raise InputError(f"weight {k!r} has dtype {v.dtype}; only numeric arrays")
        b = io.BytesIO()
        np.savez(b, **arrays)
        wname = "weights.npz"
        files[wname] = b.getvalue()
    uname = None
    if uncertainty is not None:
        b = io.BytesIO()
        np.savez(b, **{k: np.asarray(uncertainty[k], np.float64) for k in ("lo", "hi", "cov")})
        uname = "uncertainty.npz"
        files[uname] = b.getvalue()
    expected = golden.get("expected")
    if expected is None and golden.get("locate") is not None:
        loc = golden["locate"]
        expected = {
            **reference_pick(loc, cameras[0], np.asarray(tr["T_base_cam0"])),
            "locate": {k: v for k, v in loc.items() if k != "features"},
            "reference": "jax",
        }
    elif expected is None:
        expected = _runtime_expected(files, entries, tr, pipeline, safety, golden)
    files["golden/left.png"] = _png(golden["left"], "golden left")
    files["golden/right.png"] = _png(golden["right"], "golden right")
    files["golden/expected.json"] = (json.dumps(expected, indent=2) + "\n").encode()
    gentry = {
        "left": "golden/left.png",
        "right": "golden/right.png",
        "expected": "golden/expected.json",
    }
    manifest = {
        "schema_version": SCHEMA_VERSION,
        "binjax_version": __version__,
        "created_utc": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "units": {"length": "m", "angle": "rad", "pixel": "px, (0, 0) = centre of top-left"},
        "pipeline": {
            "kind": pipeline.get("kind"),
            "config": pipeline.get("config", {}),
            "weights": wname,
        },
        "mount": mount,
        "frames": ["base"]
        + ["flange"] * (mount == "flange")
        + [f"cam{k}" for k in range(len(cameras))],
        "cameras": entries,
        "transforms": tr,
        "safety": {"frame": "base", **{k: v for k, v in safety.items() if k != "frame"}},
        "golden": gentry,
        "uncertainty": uname,
        "files": {k: sha256_hex(v) for k, v in sorted(files.items())},
    }
    manifest["safety"] = json.loads(json.dumps(manifest["safety"], default=_jsonable))
    validate_manifest(manifest, source=f"bundle {out}")
    files[MANIFEST] = (json.dumps(manifest, indent=2) + "\n").encode()
    files[SIGNATURE] = (
        json.dumps(sign_manifest(manifest, signing_key=signing_key), indent=2) + "\n"
    ).encode()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        if out.suffix == ".zip":
            target = tmp / out.name
            with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
                for k in sorted(files):
                    z.writestr(k, files[k])
        else:
            target = tmp / "bundle"
            for k, v in files.items():
                (target / k).parent.mkdir(parents=True, exist_ok=True)
                (target / k).write_bytes(v)
        read_bundle(target, signing_key=signing_key)  # it reads back whole before it is placed
        if out.exists():
            shutil.rmtree(out) if out.is_dir() else out.unlink()
        target.rename(out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def _runtime_expected(files, entries, tr, pipeline, safety, golden) -> dict:
    """The golden pair's pick by the runtime's own pipeline, at export (``reference``
    ``"runtime"``): for kinds without a JAX twin. It guards the bundle against later change
    (a tampered file, another OpenCV), not against a bug of the runtime itself."""
    from ..runtime import Bundle, Picker, load_weights_npz, parse_opencv_yaml

    cams = [parse_opencv_yaml(files[e["opencv_yaml"]].decode("utf-8"), source="export")
            for e in entries]  # fmt: skip
    manifest = {"pipeline": {"kind": pipeline.get("kind"), "config": pipeline.get("config", {})},
                "safety": {**safety, "frame": "base"}}  # fmt: skip
    w = load_weights_npz(files["weights.npz"]) if "weights.npz" in files else {}
    T = {k: np.asarray(v, np.float64) for k, v in tr.items()}
    b = Bundle("export", manifest, cams, T, w, None, np.asarray(safety["box_min_m"], float),
               np.asarray(safety["box_max_m"], float))  # fmt: skip
    picker = Picker(b)
    loc = picker.locate(golden["left"], golden["right"], config=b.config, weights=w, cameras=cams,
                        transforms=T)  # fmt: skip
    got = picker.pick_from_location(loc)
    return {"T_base_tool": got["T_base_tool"], "p_base_m": got["p_base_m"],
            "locate": {k: v for k, v in loc.items() if k != "features"},
            "reference": "runtime"}  # fmt: skip


def _is_bundle(path: Path) -> bool:
    """A directory holding manifest.json, or a zip file with manifest.json at its root."""
    if path.is_dir():
        return (path / MANIFEST).is_file()
    try:
        with zipfile.ZipFile(path) as z:
            return MANIFEST in z.namelist()
    except (zipfile.BadZipFile, OSError):
        return False


def _jsonable(v):
    if isinstance(v, np.ndarray | np.generic):
        return v.tolist()
    raise TypeError(f"not JSON: {type(v).__name__}")


def _load_T(path: Path, key: str | None = None) -> np.ndarray:
    data = json.loads(path.read_text())
    T = data[key] if key else data
    return np.asarray(T, dtype=np.float64)


def _cameras_in(d: Path) -> list[Path]:
    """The camera files a run directory carries (export.json's list, else camera-K)."""
    e = d / "export.json"
    if e.is_file():
        names = json.loads(e.read_text()).get("cameras") or []
        if names:
            return [d / c for c in names]
    return sorted(d.glob("camera-*.cameramodel"))


def _camera_source(carried: dict, cameras_from) -> list[Path]:
    """The camera files to ship: from ``cameras_from`` or the one --from that has cameras."""
    if cameras_from is not None:
        d = Path(cameras_from)
        cams = carried.get(d) or (_cameras_in(d) if d.is_dir() else [])
        if not cams:
            raise InputError(
                f"--cameras {d} holds no cameras (camera-K.cameramodel or an export.json"
                " that lists cameras); give the directory binjax calibrate wrote"
            )
        return cams
    if not carried:
        raise InputError("no cameras: add the binjax calibrate directory as another --from")
    if len(carried) > 1:
        names = " and ".join(str(d) for d in carried)
        raise InputError(
            f"--from {names} both carry cameras; choose the ones to ship with --cameras FOLDER"
            " (nothing was written)"
        )
    return next(iter(carried.values()))


def export_from_run(
    run_dirs,
    out: str | os.PathLike,
    *,
    overrides: dict | None = None,
    cameras_from: str | os.PathLike | None = None,
    golden_pair: tuple | None = None,
    max_sigma_mm: float | None = None,
    signing_key: bytes | None = None,
    force: bool = False,
) -> Path:
    """Export a bundle from what ``binjax reproduce``, ``calibrate``, ``handeye`` or ``joint``
    wrote.

    Each directory contributes what it has:
      - ``export.json`` (written by an experiment, e.g. hema-cobra): the whole bundle spec,
        see ``docs/bundle.md``; files it names are relative to that directory;
      - ``camera-K.cameramodel`` (``binjax calibrate``): the cameras;
      - ``report.json`` with ``T_flange_cam0`` / ``T_base_cam0`` (``binjax handeye``; the
        older keys ``T_flange_cam`` / ``T_base_cam`` are read too): the
        hand-eye transform (camera 0);
      - ``uncertainty.npz`` (``binjax joint --box``): the pick sigma map; the bundle then
        needs the gripper's tolerance, ``max_sigma_mm`` (or ``safety.max_sigma_mm``).

    Args:
        run_dirs: one directory or several.
        out: the bundle (directory or FILE.zip).
        overrides: spec keys to set or replace (``pipeline``, ``safety``, ``transforms``
            (e.g. the view pose ``T_base_flange``), ``mount``), as JSON types.
        cameras_from: the one directory whose cameras the bundle ships. Needed when two
            ``run_dirs`` carry cameras (a user's calibration and an experiment's synthetic rig):
            that is refused rather than letting one silently win. It may also be a directory
            not among ``run_dirs`` (e.g. a ``binjax calibrate`` output).
        golden_pair: ``(left, right)`` uint8 images of the cameras, the self-test pair when
            no ``export.json`` gives one (its expected pick: the runtime's own at export).
        max_sigma_mm: the gripper's tolerance (mm): picks whose 1-sigma from the sigma map
            exceeds it are refused (``safety.max_sigma_mm``).
        signing_key: the plant's key (``write_bundle``).
        force: replace an existing ``out``.

    Returns:
        The path written.
    """
    from ..io import read_cameramodel

    dirs = [Path(d) for d in ([run_dirs] if isinstance(run_dirs, str | os.PathLike) else run_dirs)]
    check_not_input(Path(out), [*dirs] + ([cameras_from] if cameras_from is not None else []))
    spec: dict = {"transforms": {}}
    carried: dict[Path, list] = {}  # directory -> the cameras it carries
    golden = None
    weights = None
    uncertainty = None
    for d in dirs:
        if not d.is_dir():
            raise InputError(f"--from {d} is not a directory")
        found = False
        if (d / "export.json").is_file():
            found = True
            e = json.loads((d / "export.json").read_text())
            if e.get("cameras"):
                carried[d] = [d / c for c in e["cameras"]]
            spec.update({k: e[k] for k in ("pipeline", "safety", "mount") if k in e})
            spec["transforms"].update(e.get("transforms", {}))
            if e.get("weights"):
                with np.load(d / e["weights"], allow_pickle=False) as z:
                    weights = {k: z[k] for k in z.files}
            if e.get("golden"):
                g = e["golden"]
                golden = {  # gray, or BGR for a colour kind: as written
                    "left": cv2.imread(str(d / g["left"]), cv2.IMREAD_UNCHANGED),
                    "right": cv2.imread(str(d / g["right"]), cv2.IMREAD_UNCHANGED),
                }
                golden["locate"] = json.loads((d / g["locate"]).read_text())
        if (d / "uncertainty.npz").is_file():
            found = True
            if uncertainty is not None:
                raise InputError(f"two --from directories carry a sigma map; keep one ({d})")
            with np.load(d / "uncertainty.npz", allow_pickle=False) as z:
                uncertainty = {k: z[k] for k in z.files}
        cams = sorted(d.glob("camera-*.cameramodel"))
        rep = d / "report.json"
        hand = json.loads(rep.read_text()) if rep.is_file() else {}
        # binjax handeye writes T_flange_cam0 / T_base_cam0; older reports wrote
        # T_flange_cam / T_base_cam, still read
        flange = hand.get("T_flange_cam0", hand.get("T_flange_cam"))
        fixed = hand.get("T_base_cam0", hand.get("T_base_cam"))
        if flange is not None or fixed is not None:
            found = True
            if flange is not None:
                spec["transforms"]["T_flange_cam0"] = flange
                spec.setdefault("mount", "flange")
            else:
                spec["transforms"]["T_base_cam0"] = fixed
                spec.setdefault("mount", "base")
        if cams:
            found = True
            carried.setdefault(d, cams)
        if not found:
            raise InputError(
                f"--from {d} holds no export.json, camera-K.cameramodel or hand-eye report.json;"
                " give what binjax reproduce, calibrate or handeye wrote"
            )
    for k, v in (overrides or {}).items():
        if k == "transforms":
            spec["transforms"].update(v)
        else:
            spec[k] = v
    for k in ("pipeline", "safety", "mount"):
        if k not in spec:
            raise InputError(
                f"the bundle needs '{k}' and no --from directory gave it; pass it as an option"
            )
    if max_sigma_mm is not None:
        if not max_sigma_mm > 0:
            raise InputError(f"--max-sigma-mm must be > 0 (mm), got {max_sigma_mm}")
        spec["safety"] = {**spec["safety"], "max_sigma_mm": float(max_sigma_mm)}
    if uncertainty is not None and "max_sigma_mm" not in spec["safety"]:
        raise InputError(
            "a --from directory carries a pick sigma map (uncertainty.npz): give the gripper's"
            " tolerance with --max-sigma-mm MM; nothing was written"
        )
    cameras = [read_cameramodel(p) for p in _camera_source(carried, cameras_from)]
    if golden is None and golden_pair is not None:
        golden = {"left": golden_pair[0], "right": golden_pair[1]}
    if golden is None:
        raise InputError(
            "the bundle needs a golden pair and no --from directory holds one: pass --golden"
            " LEFT RIGHT (a stereo pair of these cameras); nothing was written"
        )
    return write_bundle(
        out,
        cameras=cameras,
        mount=spec["mount"],
        transforms=spec["transforms"],
        pipeline=spec["pipeline"],
        safety=spec["safety"],
        weights=weights,
        golden=golden,
        uncertainty=uncertainty,
        signing_key=signing_key,
        force=force,
        inputs=[*dirs] + ([cameras_from] if cameras_from is not None else []),
    )
