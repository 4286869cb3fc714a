"""Camera rigs of the papers' set-ups, with true (known) cameras.

A rig is a tuple of :class:`~binjax.camera.CameraModel` whose ``rt_cam_ref`` is relative to
camera 0 (camera 0 holds zeros), plus where it is mounted: on the flange (eye-in-hand, 000 /
001) or fixed in the robot base frame (eye-to-hand, 002 / 003; ``dualarm`` is 002's rectified
pair over the bin that two arms share). ``T_mount_cam0`` is the 4x4
pose of camera 0 in the mount frame (metres), i.e. ``T_flange_cam0`` or ``T_base_cam0``.

Frames (``docs/conventions.md``): camera z forward, x right, y down. Base frame: z up. The
bin's floor centre is at the base-frame origin ``BIN_ORIGIN_BASE`` (metres) for every rig.
"""

import dataclasses

import numpy as np

from ..camera import CameraModel
from ..lie import T_from_rt

# Bin floor centre in the robot base frame (m): ahead of the robot, on the table.
BIN_ORIGIN_BASE = np.array([0.40, 0.0, 0.0])


@dataclasses.dataclass(frozen=True)
class Rig:
    """A stereo (or mono) rig and its mount.

    Fields:
        name: registry name.
        cameras: the true cameras; ``cameras[k].rt_cam_ref`` is ``rt_camk_cam0`` (rad, m).
        mount: ``"flange"`` (eye-in-hand) or ``"base"`` (fixed, eye-to-hand).
        T_mount_cam0: 4x4 float64, camera 0 in the mount frame (m).
        color: True for RGB cameras (003), False for monochrome.
    """

    name: str
    cameras: tuple[CameraModel, ...]
    mount: str
    T_mount_cam0: np.ndarray
    color: bool = False

    @property
    def baseline_m(self) -> float:
        """Distance between camera 0 and camera 1 centres (m)."""
        rt = np.asarray(self.cameras[1].rt_cam_ref)
        R = np.asarray(T_from_rt(rt))[:3, :3]
        return float(np.linalg.norm(R.T @ rt[3:]))


def _camera(f, cx, cy, dist, rt=None, size=(640, 480), lensmodel="opencv5"):
    return CameraModel(lensmodel, [f[0], f[1], cx, cy, *dist], size, rt)


def _look_down_T(p_cam0: np.ndarray) -> np.ndarray:
    """Camera 0 at ``p_cam0`` (base frame) looking straight down: image x along base -y.

    Camera 1 sits a baseline along camera 0's x, so camera 0 at ``+b/2`` in base y puts the
    pair's midpoint over the bin centre."""
    R = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # columns: cam axes
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p_cam0
    return T


def _stereo70() -> Rig:
    # 000 / 001: two 640x480 cameras 70 mm apart on the flange, optical axes along the tool z.
    cams = (
        _camera((520.0, 521.0), 321.0, 239.0, (-0.12, 0.05, 4e-4, -3e-4, 0.0)),
        _camera(
            (522.0, 522.5),
            318.5,
            241.5,
            (-0.11, 0.045, -2e-4, 5e-4, 0.0),
            rt=[0.004, -0.006, 0.002, -0.070, 0.0004, 0.0003],
        ),
    )
    # Flange z points down when the tool looks into the bin; camera 0 sits 60 mm off the
    # flange axis, 50 mm below the flange, looking along flange z.
    T = np.eye(4)
    T[:3, 3] = [0.035, -0.06, 0.05]
    T[:3, :3] = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return Rig("stereo70", cams, "flange", T)


def _fixed800() -> Rig:
    # 002: a fixed pair about 800 mm above the bin, 120 mm baseline, 8 mm lenses.
    cams = (
        _camera((1100.0, 1100.0), 320.0, 240.0, (-0.08, 0.02, 0.0, 0.0, 0.0)),
        _camera(
            (1102.0, 1101.0),
            322.0,
            238.0,
            (-0.085, 0.025, 0.0, 0.0, 0.0),
            rt=[0.0, -0.02, 0.0, -0.12, 0.0, 0.0],
        ),
    )
    return Rig("fixed800", cams, "base", _look_down_T(BIN_ORIGIN_BASE + [0.0, 0.06, 0.80]))


# 002's pair: camera 0's lens centre above the bin floor (m) and the baseline (m).
DUALARM_HEIGHT_M = 0.861
DUALARM_BASELINE_M = 0.120


def _dualarm() -> Rig:
    """002 (dual-arm bin picking): a fixed, rectified pair looking straight down at the bin.

    Optics: ``fixed800``'s camera-0 optics for both cameras, 640 x 480 px, f = 1100 px (an
    8 mm lens on 7.3 um pixels), principal point (320, 240), as a rectified pair: pinhole (no
    distortion: the images as rectified), the same intrinsics, camera 1 a pure translation of
    the 120 mm baseline along camera 0's x (``rt_cam1_cam0 = (0, 0, 0, -0.12, 0, 0)``): a
    point's two images lie on the same row, disparity ``f b / z`` (161 px at 820 mm).

    Pose: ``T_base_cam0`` (``mount = "base"``): camera 0's centre 861 mm above the bin
    floor (``DUALARM_HEIGHT_M``), optical axes along base -z, image x along base -y, the
    pair's midpoint over the bin centre. Objects 25 mm tall lying on the floor have their tops
    836 mm from camera 0 and on a second layer about 811 mm: the 807-837 mm of the paper.
    Camera 0 sees 0.50 x 0.38 m of the floor plane; both cameras see the whole floor of
    ``bin_002`` (340 x 260 mm, 120 mm walls).
    """
    cams = tuple(
        _camera((1100.0, 1100.0), 320.0, 240.0, (), rt=rt, lensmodel="pinhole")
        for rt in (None, [0.0, 0.0, 0.0, -DUALARM_BASELINE_M, 0.0, 0.0])
    )
    p = BIN_ORIGIN_BASE + [0.0, DUALARM_BASELINE_M / 2, DUALARM_HEIGHT_M]
    return Rig("dualarm", cams, "base", _look_down_T(p))


def _conveyor() -> Rig:
    # 003: a fixed colour pair 600 mm above a belt, 100 mm baseline.
    cams = (
        _camera((800.0, 800.0), 320.0, 240.0, (-0.05, 0.01, 0.0, 0.0, 0.0)),
        _camera(
            (800.0, 800.0),
            320.0,
            240.0,
            (-0.05, 0.01, 0.0, 0.0, 0.0),
            rt=[0.0, 0.0, 0.0, -0.10, 0.0, 0.0],
        ),
    )
    return Rig("conveyor", cams, "base", _look_down_T(BIN_ORIGIN_BASE + [0.0, 0.05, 0.60]), True)


# 003's pair as the paper describes it: camera 0's lens centre above the belt (m), baseline (m).
FAIBISH_HEIGHT_M = 1.10
FAIBISH_BASELINE_M = 0.30
FAIBISH_TOE_IN_RAD = 0.10


def _toe_in_t(b: float, a: float) -> list:
    """t_cam1_cam0 (m) of camera 1 centred ``b`` along camera 0's x, turned by ``a`` (rad)
    about its y toward camera 0: ``-R_y(a) (b, 0, 0)``."""
    return [-b * np.cos(a), 0.0, b * np.sin(a)]


def _faibish() -> Rig:
    """003 (Faibish et al., paper recycling) as written: two fixed colour cameras, 640 x 480,
    4.8 mm lenses, over the conveyor (``belt_003``).

    Optics: the paper gives the lens (4.8 mm) and the format (640 x 480), not the sensor; the
    pixel pitch assumed is 10 um (a 1/2" CCD, 6.4 x 4.8 mm), so f = 480 px (a 67 x 53 deg
    field of view), principal points near the centre, mild barrel distortion (k1 -0.12, k2
    0.03 on camera 0; camera 1 slightly different). Camera 1 sits 300 mm along camera 0's x,
    toed in by 0.10 rad about its y (its axis turned toward camera 0's).

    Pose: camera 0's centre 1.10 m above the belt, looking straight down, image x along base
    -y. Each camera sees about 1.5 x 1.1 m of the belt (2.3 mm a pixel at the belt's
    centre); the 50 cm circle cube fits whole in both views standing on the belt, or held up.
    """
    cams = (
        _camera((480.0, 480.0), 321.0, 238.0, (-0.12, 0.03, 0.0, 0.0, 0.0)),
        _camera(
            (481.0, 480.5),
            318.0,
            241.0,
            (-0.11, 0.028, 0.0, 0.0, 0.0),
            rt=[0.0, FAIBISH_TOE_IN_RAD, 0.0, *_toe_in_t(FAIBISH_BASELINE_M, FAIBISH_TOE_IN_RAD)],
        ),
    )
    p = BIN_ORIGIN_BASE + [0.0, FAIBISH_BASELINE_M / 2, FAIBISH_HEIGHT_M]
    return Rig("faibish", cams, "base", _look_down_T(p), True)


RIGS = {
    "stereo70": _stereo70,
    "fixed800": _fixed800,
    "conveyor": _conveyor,
    "dualarm": _dualarm,
    "faibish": _faibish,
}


def rig(name: str) -> Rig:
    """The named rig (``stereo70``, ``fixed800``, ``conveyor``, ``dualarm``, ``faibish``);
    ValueError names the choices."""
    try:
        return RIGS[name]()
    except KeyError:
        raise ValueError(f"unknown rig {name!r}; choose one of {sorted(RIGS)}") from None
