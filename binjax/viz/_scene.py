"""rerun logging of synthetic (or real) bin scenes: bin, boxes, robot frames, cameras with
their images, depth as a point cloud, picks. Entity paths under ``world`` (base frame, z up,
metres)."""

import contextlib
from pathlib import Path

import numpy as np

from ..camera import camera_rays


@contextlib.contextmanager
def recording(path, *, application_id: str = "binjax"):
    """A private ``rr.RecordingStream`` saving to ``path`` (.rrd); flushed and closed on exit.

    SYNOPSIS
        with recording("scene.rrd") as rec:
            log_frame(rec, scene, frame, rig)
    """
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application_id, make_default=False, make_thread_default=False)
    rec.save(path)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    try:
        yield rec
    finally:
        rec.flush()
        rec.disconnect()


def show(path, *, height: int = 480) -> None:
    """Show a saved recording (``.rrd``) inline in a Jupyter notebook: rerun's notebook viewer
    (the ``notebook`` extra of rerun-sdk, installed with binjax), fed the file through a
    recording of its own, so the file is the one the desktop viewer opens (``rerun FILE``).
    Outside a notebook it prints the widget's text form. FileNotFoundError for no file."""
    import rerun as rr

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no recording at {path}; write it first (its writer's path)")
    rec = rr.RecordingStream("binjax-notebook", make_default=False, make_thread_default=False)
    rec.log_file_from_path(path)
    rec.notebook_show(width="auto", height=height)


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_quat()  # x, y, z, w


def log_scene(rec, scene, *, root: str = "world", static: bool = False) -> None:
    """Log a Scene: the bin (inner box, wireframe) and every valid object as a box.

    Args:
        rec: an ``rr.RecordingStream`` (see ``recording``).
        scene: a ``binjax.synth.Scene`` (base frame, m).
        root: entity path of the base frame.
        static: log as static (timeless) data.
    """
    import rerun as rr

    Tb = np.asarray(scene.T_base_bin)
    inner = np.asarray(scene.bin_inner_m)
    centre = Tb[:3, :3] @ np.array([0, 0, inner[2] / 2]) + Tb[:3, 3]
    rec.log(
        f"{root}/bin",
        rr.Boxes3D(
            half_sizes=[inner / 2],
            centers=[centre],
            quaternions=[_quat_xyzw(Tb[:3, :3])],
            colors=[[120, 120, 130]],
        ),  # fmt: skip
        static=static,
    )
    valid = np.asarray(scene.valid)
    T = np.asarray(scene.T_base_obj)[valid]
    size = np.asarray(scene.size_m)[valid]
    alb = np.clip(np.asarray(scene.albedo)[valid] * 255, 0, 255).astype(np.uint8)
    ids = np.flatnonzero(valid) + 1
    rec.log(
        f"{root}/objects",
        rr.Boxes3D(
            half_sizes=size / 2,
            centers=T[:, :3, 3],
            quaternions=[_quat_xyzw(R) for R in T[:, :3, :3]],
            colors=alb,
            labels=[str(i) for i in ids],
            fill_mode="solid",
        ),
        static=static,
    )


def log_frame(rec, scene, frame, rig, *, root: str = "world", time=None, picks=None,
              depth_stride: int = 4) -> None:  # fmt: skip
    """Log one rendered frame: the scene, the flange frame, each camera as a frustum with its
    image, the left depth map as a base-frame point cloud, and optional picks.

    Args:
        rec: an ``rr.RecordingStream``.
        scene: the Scene rendered.
        frame: its ``binjax.synth.Frame`` (one frame, not a batch).
        rig: the Rig rendered with.
        root: entity path of the base frame.
        time: frame index for the ``frame`` timeline (None: current time).
        picks: optional (k, 3) pick points (base frame, m) or (points, (k, 3) approach
            directions) drawn as points and arrows.
        depth_stride: subsample the depth map every this many pixels.
    """
    import rerun as rr

    if time is not None:
        rec.set_time("frame", sequence=int(time))
    log_scene(rec, scene, root=root)
    Tm = np.asarray(frame.T_base_mount)
    rec.log(f"{root}/mount", rr.Transform3D(translation=Tm[:3, 3], mat3x3=Tm[:3, :3]),
            rr.TransformAxes3D(0.05))  # fmt: skip
    for c, cam in enumerate(rig.cameras):
        T = np.asarray(frame.T_base_cam[c])
        path = f"{root}/cam{c}"
        rec.log(path, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
        rec.log(
            f"{path}/image",
            rr.Pinhole(
                image_from_camera=cam.K,
                resolution=list(cam.imagersize),
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.05,
            ),  # fmt: skip
        )
        rec.log(f"{path}/image", rr.Image(np.asarray(frame.images[c])))
    if frame.depth is not None:
        z = np.asarray(frame.depth[0])[::depth_stride, ::depth_stride]
        v = np.asarray(camera_rays(rig.cameras[0]))[::depth_stride, ::depth_stride]
        ok = np.isfinite(z)
        p_cam = v[ok] * (z[ok] / v[ok][:, 2])[:, None]
        T = np.asarray(frame.T_base_cam[0])
        p = p_cam @ T[:3, :3].T + T[:3, 3]
        m = np.asarray(frame.mask[0])[::depth_stride, ::depth_stride][ok]
        col = np.where(m[:, None] > 0, [[230, 160, 60]], [[90, 90, 110]]).astype(np.uint8)
        rec.log(f"{root}/depth_cam0", rr.Points3D(p, colors=col, radii=0.0008))
    if picks is not None:
        if isinstance(picks, tuple):
            pts, dirs = np.asarray(picks[0]), np.asarray(picks[1])
            rec.log(f"{root}/picks/approach", rr.Arrows3D(origins=pts, vectors=0.05 * dirs))
        else:
            pts = np.asarray(picks)
        rec.log(f"{root}/picks/points", rr.Points3D(pts, radii=0.004, colors=[[20, 200, 60]]))
