"""The Hema experiments' run directory: what ``binjax export --from`` turns into a bundle.

``run_files`` returns the files (name -> writer) of ``OUT/<experiment>/``: the true cameras
of the (scaled) rig, ``export.json`` (pipeline kind ``hema`` with its JSON config, the
eye-in-hand transforms ``T_flange_cam0`` and the fixed view pose ``T_base_flange``, the
bin's safety envelope), ``weights.npz`` (the depth net) and a golden stereo pair with the
JAX pipeline's result on it (``docs/bundle.md``).
"""

import io
import json

import cv2
import jax
import numpy as np

from ..depth import hema_locate, params_to_weights
from ..synth import bin_000, random_pile

APPROACH_HEIGHT_M = 0.10
MAX_AGE_S = 1.0


def pipeline_config(cfg, net) -> dict:
    """The runtime's JSON config of the paper pipeline as ``cfg`` ran it, with ``net``'s
    feature scaling and depth range (``binjax.runtime._hema_np``'s keys)."""
    return {
        "preset": cfg.preset,
        "combine": cfg.combine,
        "feature_scale": np.asarray(net.feature_scale, np.float64).tolist(),
        "z_scale": [float(z) for z in net.z_scale],
        "target_range": 0.8,
    }


def safety_envelope(
    bin=None, *, approach_height_m: float = APPROACH_HEIGHT_M, max_tilt_rad: float | None = None
) -> dict:
    """The bin's inner box in the base frame (m): a pick must lie inside it.

    Args:
        bin: the ``binjax.synth`` bin (default ``bin_000()``, the Hema papers').
        approach_height_m: the approach distance the runtime checks (m).
        max_tilt_rad: the tool tilt allowed (rad); None: vertical picks only.
    """
    b = bin_000() if bin is None else bin
    c = np.asarray(b.T)[:3, 3]
    half = np.array([b.inner_m[0] / 2, b.inner_m[1] / 2, 0.0])
    lo, hi = c - half, c + half + np.array([0.0, 0.0, b.inner_m[2]])
    return {
        "frame": "base",
        "box_min_m": lo.tolist(),
        "box_max_m": hi.tolist(),
        "approach_height_m": approach_height_m,
        "max_age_s": MAX_AGE_S,
    } | ({} if max_tilt_rad is None else {"max_tilt_rad": float(max_tilt_rad)})


def png_bytes(img: np.ndarray) -> bytes:
    """A uint8 image as PNG bytes."""
    ok, buf = cv2.imencode(".png", np.asarray(img, np.uint8))
    assert ok
    return buf.tobytes()


def write_npz(path, arrays: dict) -> None:
    """``arrays`` (name -> array) as one ``.npz`` file at ``path``."""
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())


def run_dir_files(cameras, spec: dict, weights: dict, golden) -> dict:
    """The files (name -> writer(path)) every experiment's run directory holds: the cameras
    (``camera-K.cameramodel``), ``export.json`` (``spec``), ``weights.npz`` and the golden
    pair with the JAX pipeline's result on it.

    Args:
        cameras: the ``CameraModel`` s the bundle ships. spec: ``export.json``'s content.
        weights: name -> array. golden: a function returning ``(left, right, locate)``
            (called when a golden file is written; the pair may be rendered then).
    """
    from ..io import write_cameramodel

    files = {
        f"camera-{k}.cameramodel": (lambda path, c=c: write_cameramodel(path, c))
        for k, c in enumerate(cameras)
    }
    files |= {
        "export.json": lambda path: path.write_text(json.dumps(spec, indent=1) + "\n"),
        "weights.npz": lambda path: write_npz(path, weights),
        "golden-left.png": lambda path: path.write_bytes(png_bytes(golden()[0])),
        "golden-right.png": lambda path: path.write_bytes(png_bytes(golden()[1])),
        "golden-locate.json": lambda path: path.write_text(
            json.dumps(golden()[2], indent=1) + "\n"
        ),
    }
    return files


def write_frames(path, truth: list[dict], pairs) -> None:
    """A frames folder for ``binjax serve`` + ``binjax robot-sim``: ``NAME-left.png`` /
    ``NAME-right.png`` of each pair and ``truth.json`` (``{"frames": truth}``, each frame's
    ``name`` and objects)."""
    path.mkdir(parents=True, exist_ok=True)
    for t, (left, right) in zip(truth, pairs, strict=True):
        (path / f"{t['name']}-left.png").write_bytes(png_bytes(left))
        (path / f"{t['name']}-right.png").write_bytes(png_bytes(right))
    (path / "truth.json").write_text(json.dumps({"frames": truth}, indent=1) + "\n")


def run_files(key, world, net, cfg) -> dict:
    """The run directory's files (name -> writer(path)) for the trained ``net``.

    Args:
        key: PRNG key of the golden pile and its sensor noise.
        world: the experiment's ``hema.World`` (rig, view pose, renderer).
        net: the trained net (``hema.NetResult``) the bundle carries.
        cfg: the experiment's config.
    """
    config = pipeline_config(cfg, net)
    weights = params_to_weights(net.params)
    T_bf = np.asarray(world.mount(cfg.pick_height_m), np.float64)
    kp, kr = jax.random.split(key)
    scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m)
    frame = world.render(kr, scene, T_bf)
    left, right = np.asarray(frame.images[0]), np.asarray(frame.images[1])
    locate = hema_locate(left, right, config=config, weights=weights)
    spec = {
        "pipeline": {"kind": "hema", "config": config},
        "mount": "flange",
        "cameras": [f"camera-{k}.cameramodel" for k in range(len(world.rig.cameras))],
        "transforms": {
            "T_flange_cam0": np.asarray(world.rig.T_mount_cam0).tolist(),
            "T_base_flange": T_bf.tolist(),
        },
        "safety": safety_envelope(),
        "weights": "weights.npz",
        "golden": {"left": "golden-left.png", "right": "golden-right.png",
                   "locate": "golden-locate.json"},
    }  # fmt: skip

    return run_dir_files(world.rig.cameras, spec, weights, lambda: (left, right, locate))
