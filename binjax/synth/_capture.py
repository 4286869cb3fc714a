"""Synthetic calibration captures: a robot shows a target to a rig; images and full truth.

``synth_calib_capture`` draws a trajectory (``_robots.calibration_trajectory``), renders every
camera's view of the target (``_targets3d``), adds encoder noise to the flange poses the
robot reports, and keeps the truth: every pose and the exact pixel of every target feature
(``binjax.camera.project`` of the object points). ``capture_files`` lays it out as
``binjax synth calib`` writes it.
"""

import dataclasses
import json
import sys

import jax
import numpy as np

from .. import _jax  # noqa: F401
from ..camera import project
from ..errors import InputError
from ..lie import T_from_rt
from ..targets import Target, load_target
from ._rigs import Rig
from ._rigs import rig as get_rig
from ._robots import EncoderNoise, Trajectory, add_encoder_noise, calibration_trajectory
from ._scene import Light, get_light
from ._shading import TARGET_SENSOR, Sensor
from ._targets3d import DEFAULT_LIGHT, pixel_rays, render_albedo, shade, target_surface

DEFAULT_ENCODER_NOISE = EncoderNoise()


@dataclasses.dataclass(frozen=True)
class CalibCapture:
    """A synthetic calibration capture (numpy; float64 m / rad / px unless said).

    Fields:
        target: the ``Target``; rig: the ``Rig`` (true cameras); trajectory: the true poses
            (``Trajectory``: ``T_base_flange``, ``T_cam0_target``, ``T_base_cam0``,
            ``T_base_target`` per view, ``T_mount_cam0``, ``T_anchor_target``).
        T_base_flange_reported: (n, 4, 4) the poses the robot reports (encoder noise).
        images: (n, n_cams, H, W) uint8 grey images.
        q: (n, n_cams, N, 2) exact pixel of every target point (pixel-centre convention).
        visible: (n, n_cams, N) bool: in front of the camera and inside the image.
        light: the ``Light``; encoder_noise: the ``EncoderNoise``; supersample: sub-pixel
            rays per pixel side; seed: the PRNG seed (or None when a key was given);
            sensor: the ``Sensor``.
    """

    target: Target
    rig: Rig
    trajectory: Trajectory
    T_base_flange_reported: np.ndarray
    images: np.ndarray
    q: np.ndarray
    visible: np.ndarray
    light: Light
    encoder_noise: EncoderNoise
    supersample: int
    seed: int | None = None
    sensor: Sensor = TARGET_SENSOR


def feature_pixels(rig: Rig, target: Target, T_cam0_target: np.ndarray):
    """Exact pixels of the target points in every camera.

    Args:
        rig: the rig (``cameras[k].rt_cam_ref`` = ``rt_camk_cam0``); target: the target;
        T_cam0_target: (n, 4, 4) (m).

    Returns:
        (q, visible): (n, n_cams, N, 2) float64 px and (n, n_cams, N) bool (z > 0 and inside
        the image, ``-0.5 <= q <= size - 0.5``).
    """
    qs, vis = [], []
    for cam in rig.cameras:
        T = np.asarray(T_from_rt(cam.rt_cam_ref)) @ T_cam0_target
        p = np.einsum("mij,nj->mni", T[:, :3, :3], target.points) + T[:, None, :3, 3]
        q = np.asarray(project(p, cam.intrinsics, lensmodel=cam.lensmodel))
        W, H = cam.imagersize
        v = (p[..., 2] > 0) & (q >= -0.5).all(-1) & (q[..., 0] <= W - 0.5) & (q[..., 1] <= H - 0.5)
        qs.append(q)
        vis.append(v)
    return np.stack(qs, axis=1), np.stack(vis, axis=1)


def synth_calib_capture(
    key: jax.Array,
    target: Target | str,
    *,
    rig: str | Rig = "stereo70",
    robot: str = "arm6",
    n: int = 20,
    light: Light | str = DEFAULT_LIGHT,
    sensor: Sensor = TARGET_SENSOR,
    encoder_noise: EncoderNoise = DEFAULT_ENCODER_NOISE,
    supersample: int = 4,
    progress: bool = False,
    seed: int | None = None,
) -> CalibCapture:
    """Render a calibration capture of ``target`` by ``rig`` on ``robot``, with its truth.

    Args:
        key: PRNG key: trajectory, encoder noise and sensor noise all derive from it (the same
            key gives the same bytes).
        target: a ``Target`` or a name / path for ``load_target`` (any kind, circle_cube too).
        rig: ``"stereo70"`` (on the flange: eye-in-hand) or ``"fixed800"`` (fixed:
            eye-to-hand, target on the flange), or a ``Rig``.
        robot: ``"arm6"`` or ``"scara4"`` (see ``calibration_trajectory``).
        n: number of views.
        light: a ``binjax.synth.Light`` (or a ``LIGHT_PRESETS`` name): the target is lit
            evenly at ``flat_level_dn * gain`` DN for albedo 1, with ``flat_gradient``;
            ``noise`` False turns the sensor noise off.
        sensor: the cameras' ``Sensor`` (default ``TARGET_SENSOR``).
        encoder_noise: the robot's reporting noise.
        supersample: sub-pixel rays per pixel side (anti-aliasing).
        progress: a tqdm bar on stderr while rendering.
        seed: recorded in the truth (``capture_truth``) only.

    Returns:
        A ``CalibCapture``.

    Raises:
        InputError: unknown rig / robot / target / light, n < 1.
    """
    light = get_light(light)
    try:
        t = load_target(target)
    except Exception as e:  # TargetError and friends: say which target
        raise InputError(f"unknown or unusable target {target!r}: {e}") from None
    if isinstance(rig, str):
        try:
            rig = get_rig(rig)
        except ValueError as e:
            raise InputError(str(e)) from None
    k_traj, k_enc, k_img = jax.random.split(key, 3)
    traj = calibration_trajectory(k_traj, rig, t, robot=robot, n=n)
    reported = np.asarray(add_encoder_noise(k_enc, traj.T_base_flange, robot=robot,
                                            noise=encoder_noise))  # fmt: skip
    surface = target_surface(t)
    q, visible = feature_pixels(rig, t, traj.T_cam0_target)
    images = []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n * len(rig.cameras), desc="binjax synth calib", unit="image",
                   file=sys.stderr)  # fmt: skip
    per_cam = []
    for k, cam in enumerate(rig.cameras):
        rays = pixel_rays(cam, supersample=supersample)
        T_ck_c0 = np.asarray(T_from_rt(cam.rt_cam_ref))
        imgs = []
        for v in range(n):
            albedo = render_albedo(surface, rays, T_ck_c0 @ traj.T_cam0_target[v])
            kv = jax.random.fold_in(jax.random.fold_in(k_img, v), k)
            imgs.append(np.asarray(shade(kv, albedo, light=light, sensor=sensor)))
            if bar is not None:
                bar.update(1)
        per_cam.append(np.stack(imgs))
        del rays
    if bar is not None:
        bar.close()
    images = np.stack(per_cam, axis=1)
    return CalibCapture(t, rig, traj, reported, images, q, visible, light, encoder_noise,
                        supersample, seed, sensor)  # fmt: skip


def _light_truth(light: Light, sensor: Sensor) -> dict:
    """truth.json's ``light``: the target's illumination and the sensor, in DN."""
    return {
        "level_dn": float(light.flat_level_dn * light.gain),
        "gradient": light.flat_gradient,
        "gradient_angle_rad": light.flat_gradient_angle_rad,
        "dark_dn": float(sensor.dark_dn),
        "blur_sigma_px": float(sensor.blur_sigma_px),
        "e_per_dn": float(sensor.e_per_dn),
        "read_noise_dn": float(sensor.read_noise_dn),
        "noise": light.noise,
    }


def _mat(T) -> list:
    return np.asarray(T, dtype=np.float64).tolist()


def capture_truth(cap: CalibCapture) -> dict:
    """The ``truth.json`` dict of a capture (every pose 4x4 row-major, metres; pixels px).

    Keys: ``rig`` (name, mount, cameras with lensmodel / intrinsics / imagersize /
    rt_cam_ref, baseline_m), ``mode``, ``robot``, the fixed transforms (``T_flange_cam0`` or
    ``T_base_cam0``; ``T_base_target`` or ``T_flange_target``), ``target``, ``light`` (the
    target's illumination and the sensor in DN: ``level_dn``, ``gradient``,
    ``gradient_angle_rad``, ``dark_dn``, ``blur_sigma_px``, ``e_per_dn``, ``read_noise_dn``,
    ``noise``), ``encoder_noise`` (model and sigmas), ``seed``, and ``frames``: per view
    ``index``, the file names, ``T_base_flange`` (true), ``T_base_flange_reported`` (what
    NNNN-flange.txt holds), ``T_base_cam0``, ``T_cam0_target``, ``T_base_target``, and per
    camera ``q`` (N, 2) with ``visible`` (N,) for every target point in ``target.points``
    order.
    """
    tr = cap.trajectory
    eih = tr.mode == "eye-in-hand"
    names = _frame_names(cap)
    frames = []
    for v in range(len(tr.T_base_flange)):
        frames.append(
            {
                "index": v,
                "images": names[v][:-1],
                "flange_file": names[v][-1],
                "T_base_flange": _mat(tr.T_base_flange[v]),
                "T_base_flange_reported": _mat(cap.T_base_flange_reported[v]),
                "T_base_cam0": _mat(tr.T_base_cam0[v]),
                "T_cam0_target": _mat(tr.T_cam0_target[v]),
                "T_base_target": _mat(tr.T_base_target[v]),
                "cameras": [
                    {"q": cap.q[v, k].tolist(), "visible": cap.visible[v, k].tolist()}
                    for k in range(len(cap.rig.cameras))
                ],
            }
        )
    cams = [
        {
            "lensmodel": c.lensmodel,
            "intrinsics": np.asarray(c.intrinsics).tolist(),
            "imagersize": list(c.imagersize),
            "rt_cam_ref": np.asarray(c.rt_cam_ref).tolist(),
        }
        for c in cap.rig.cameras
    ]
    return {
        "generator": "binjax synth calib",
        "conventions": "T_a_b maps b coordinates into a (4x4 row-major, metres); pixels:"
        " (0, 0) is the centre of the top-left pixel; rt_cam_ref = rt_camk_cam0 (rad, m)",
        "seed": cap.seed,
        "target": cap.target.name,
        "target_kind": cap.target.kind,
        "rig": {
            "name": cap.rig.name,
            "mount": cap.rig.mount,
            "cameras": cams,
            "baseline_m": cap.rig.baseline_m if len(cap.rig.cameras) > 1 else None,
        },
        "robot": tr.robot,
        "mode": tr.mode,
        ("T_flange_cam0" if eih else "T_base_cam0"): _mat(tr.T_mount_cam0),
        ("T_base_target" if eih else "T_flange_target"): _mat(tr.T_anchor_target),
        "light": _light_truth(cap.light, cap.sensor),
        "supersample": cap.supersample,
        "encoder_noise": {
            "model": "arm6: T_reported = T_true @ T_from_rt([dr, dt]), dr ~ N(0, rot_deg^2),"
            " dt ~ N(0, trans_mm^2) per axis, flange frame; scara4: joints (theta1, theta2,"
            " d3, theta4) + N(0, joint_deg^2) / N(0, d3_mm^2), then forward kinematics",
            **cap.encoder_noise.to_dict(),
        },
        "frames": frames,
    }


_SIDES = ("left", "right")


def _frame_names(cap: CalibCapture) -> list[list[str]]:
    n_cams = len(cap.rig.cameras)
    sides = _SIDES if n_cams <= 2 else tuple(f"cam{k}" for k in range(n_cams))
    return [
        [f"{v:04d}-{sides[k]}.png" for k in range(n_cams)] + [f"{v:04d}-flange.txt"]
        for v in range(len(cap.images))
    ]


def _png(path, img):
    import cv2

    ok, buf = cv2.imencode(".png", img)
    if not ok:  # pragma: no cover
        raise InputError(f"OpenCV could not encode {path}")
    path.write_bytes(buf.tobytes())


def _flange_text(T: np.ndarray) -> str:
    # The matrix4x4 pose format (binjax.io.read_robot_poses): 4 lines of 4, row-major, metres.
    return "".join(" ".join(repr(float(x)) for x in row) + "\n" for row in np.asarray(T))


def capture_files(cap: CalibCapture) -> dict:
    """The ``binjax synth calib`` OUTDIR contents, as name -> writer(path).

    ``camera-K.cameramodel`` (the true cameras, ``binjax.io.write_cameramodel``),
    ``truth.json`` (``capture_truth``), per view ``NNNN-left.png``, ``NNNN-right.png`` and
    ``NNNN-flange.txt`` (the reported ``T_base_flange``, 4 lines of a row-major 4x4, metres,
    as ``binjax handeye --pose-format matrix4x4`` reads it).
    """
    from ..io import write_cameramodel

    files = {}
    for k, cam in enumerate(cap.rig.cameras):
        files[f"camera-{k}.cameramodel"] = lambda p, cam=cam, k=k: write_cameramodel(
            p, cam, note=f"binjax synth calib: true camera {k} of rig {cap.rig.name}"
        )
    truth = capture_truth(cap)
    files["truth.json"] = lambda p: p.write_text(json.dumps(truth, indent=1) + "\n")
    for v, names in enumerate(_frame_names(cap)):
        for k, name in enumerate(names[:-1]):
            files[name] = lambda p, v=v, k=k: _png(p, cap.images[v, k])
        T = cap.T_base_flange_reported[v]
        files[names[-1]] = lambda p, T=T: p.write_text(_flange_text(T))
    return files
