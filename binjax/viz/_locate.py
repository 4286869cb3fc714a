"""rerun logging of what the stereo top-face locator saw: matches, faces, corner rays."""

import numpy as np

from ..base import transform_points
from ..pick import TopFace, rect0_to_base


def log_located(rec, top: TopFace, rectified, T_base_cam0, *, root: str = "world",
                left_rect=None) -> None:  # fmt: skip
    """Log one ``binjax.pick.locate_top_face`` result in the base frame.

    Entities under ``{root}/located``: ``points`` (every triangulated match, coloured by
    its candidate, grey outside all), ``faces`` (each usable face's outline through its
    four corner-ray crossings; the chosen one green), ``rays`` (the chosen face's corner
    rays from camera 0's centre), ``pick`` (its pick point and approach arrow) and, with
    ``left_rect``, ``candidates`` (the left rectified image with the candidate masks as a
    segmentation layer).

    Args:
        rec: an ``rr.RecordingStream``; top: the ``TopFace``; rectified: its
            ``RectifiedPair``; T_base_cam0: (4, 4) camera 0 -> base (m) at capture.
        root: entity path of the base frame; left_rect: (H, W) uint8 or None.
    """
    import rerun as rr

    T_base_rect0 = rect0_to_base(rectified, T_base_cam0)
    base = f"{root}/located"
    if len(top.points_rect0):
        p = transform_points(T_base_rect0, top.points_rect0)
        palette = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200],
                            [245, 130, 48], [145, 30, 180], [70, 240, 240],
                            [240, 50, 230]])  # fmt: skip
        r = np.asarray(top.match_region)
        col = np.where(r[:, None] >= 0, palette[np.maximum(r, 0) % len(palette)], 150)
        rec.log(f"{base}/points", rr.Points3D(p, colors=col.astype(np.uint8), radii=0.0008))
    if top.faces is not None:
        ok = np.asarray(top.faces.ok, bool)
        corners = np.asarray(top.faces.corners_base)
        strips = [np.vstack([c, c[:1]]) for c, o in zip(corners, ok, strict=True) if o]
        colors = [[40, 220, 60] if i == top.index else [200, 200, 200]
                  for i in np.flatnonzero(ok)]  # fmt: skip
        if strips:
            rec.log(f"{base}/faces", rr.LineStrips3D(strips, colors=colors, radii=0.0006))
    if top.found:
        c = corners[top.index]
        o = np.asarray(T_base_cam0, np.float64)[:3, 3]
        rec.log(f"{base}/rays", rr.LineStrips3D([np.vstack([o, q]) for q in c],
                                                colors=[[255, 200, 0]], radii=0.0003))  # fmt: skip
        T = np.asarray(top.T_base_tool)
        rec.log(f"{base}/pick", rr.Arrows3D(origins=[T[:3, 3] - 0.05 * T[:3, 2]],
                                            vectors=[0.05 * T[:3, 2]],
                                            colors=[[40, 220, 60]]))  # fmt: skip
    if left_rect is not None:
        labels = np.zeros(np.asarray(left_rect).shape, np.uint16)
        for k in range(len(top.candidates) - 1, -1, -1):
            labels[top.candidates[k].mask] = k + 1
        rec.log(f"{base}/candidates/image", rr.Image(np.asarray(left_rect)))
        rec.log(f"{base}/candidates/masks", rr.SegmentationImage(labels))
