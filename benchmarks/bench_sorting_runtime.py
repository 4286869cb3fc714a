"""Paper 003's line per frame, warm: the runtime's ``sorting`` kind (numpy + OpenCV) beside
the JAX path it twins (``binjax.experiments.faibish._export.sort_frame``), on the same frames.

    .venv/bin/python benchmarks/bench_sorting_runtime.py [--frames 6] [--repeats 5]

Rendered 640 x 480 colour pairs of the faibish rig (4 objects a frame, one ray a pixel), their
empty-belt reference, the true rig placed in the base frame, and a Fisher model over the 14
features (11 + Lab colour) fitted on random rows (the decision's cost does not depend on what
the model learnt). Both paths run every step of the frame: segmentation (the shared
``binjax.vision.object_masks``), pairing, centroid stereo, plane-centroid stereo, orientation,
footprint, features, decision, cells. Interleaved repeats; the figure is the median over
frames of each frame's median, and the ratio runtime / JAX. The runtime's stage shares come
from a profile of the same calls.
"""

import argparse
import cProfile
import pstats

import cv2
import jax
import numpy as np
from _common import interleaved, stats
from _common import table as fmt_table

from binjax.base import T_from_rt, invert_T, rt_from_T
from binjax.camera import CameraModel
from binjax.classify import fit_lda
from binjax.experiments import faibish as F
from binjax.experiments.faibish._export import (
    lda_weights,
    pipeline_config,
    segment_options,
    sort_frame,
)
from binjax.experiments.faibish._observe import _empty_scene, _render
from binjax.recycle import object_masks, reference_frames
from binjax.runtime import CameraNP, get_pipeline
from binjax.synth import rig, sort_frames, sort_objects

CFG = F.SMOKE


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args()
    r = rig("faibish")
    T_base_cam0 = np.asarray(r.T_mount_cam0)
    k_ref, k_obj, k_lay, k_img = jax.random.split(jax.random.key(1), 4)
    refs = [_render(k, _empty_scene(), r, CFG)[0] for k in jax.random.split(k_ref, 2)]
    ref = [cv2.cvtColor(reference_frames([x[c] for x in refs]), cv2.COLOR_RGB2BGR) for c in (0, 1)]
    frames = sort_frames(k_lay, sort_objects(k_obj, 4 * a.frames), per_frame=4)
    pairs = []
    for fr, k in zip(frames, jax.random.split(k_img, len(frames)), strict=True):
        im, _ = _render(k, fr.scene, r, CFG)
        pairs.append([cv2.cvtColor(im[c], cv2.COLOR_RGB2BGR) for c in (0, 1)])
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(size=(60, 11)), rng.normal(size=(60, 3))], 1)
    y = np.repeat(np.arange(5), 12)
    lda = fit_lda(X + y[:, None], y, shrinkage=0.1)
    T0 = invert_T(T_base_cam0)
    cams = tuple(
        CameraModel(c.lensmodel, np.asarray(c.intrinsics), c.imagersize,
                    rt_from_T(T_from_rt(c.rt_cam_ref) @ T0))
        for c in r.cameras
    )  # fmt: skip
    cams_np = [CameraNP(c.lensmodel, np.asarray(c.intrinsics, float), tuple(c.imagersize),
                        np.asarray(c.rt_cam_ref, float)) for c in r.cameras]  # fmt: skip
    config = pipeline_config(CFG, 0.6)
    w = {"reference_left": ref[0], "reference_right": ref[1], **lda_weights(lda)}
    tr = {"T_base_cam0": T_base_cam0}

    sorting_locate = get_pipeline("sorting")

    def runtime(p):
        return sorting_locate(*p, config=config, weights=w, cameras=cams_np, transforms=tr)

    def jax_path(p):
        return sort_frame(p, ref, cams, lda, CFG)

    per = {"runtime (numpy + OpenCV)": [], "JAX path": []}
    n_obj, occupied = 0, []
    seg = segment_options(CFG)
    for p in pairs:
        n_obj += len(runtime(p)["objects"])
        occupied.append(int(object_masks(p[0], ref[0], options=seg).occupied.sum()))
        jax_path(p)  # compiled
        t = interleaved({"runtime (numpy + OpenCV)": lambda p=p: runtime(p),
                         "JAX path": lambda p=p: jax_path(p)}, a.repeats)  # fmt: skip
        for k in per:
            per[k].append(stats(t[k])[1])
    rt, jx = (float(np.median(per[k])) for k in per)
    sub = {k: float(np.median(np.asarray(per[k]) / np.maximum(occupied, 1))) for k in per}
    prof = cProfile.Profile()
    prof.enable()
    for p in pairs:
        runtime(p)
    prof.disable()
    st = pstats.Stats(prof)
    total = sum(v[3] for k, v in st.stats.items() if k[2] == "sorting_locate")
    shares = {}
    for name in (
        "object_masks",
        "pair_np",
        "footprint_px",
        "plane_centroid_np",
        "hough_orientation",
        "yaw_np",
        "features_np",
        "decide_np",
        "cells_np",
    ):
        cum = sum(v[3] for k, v in st.stats.items() if k[2] == name)
        shares[name] = cum / total if total else float("nan")  # fmt: skip
    k_rt, k_jx = per
    rows = [
        ["runtime sorting_locate (numpy + OpenCV)", f"{1e3 * rt:.1f} ms",
         f"{1e3 * sub[k_rt]:.2f} ms", "1.00"],
        ["JAX path (sort_frame)", f"{1e3 * jx:.1f} ms", f"{1e3 * sub[k_jx]:.2f} ms",
         f"{jx / rt:.2f}"],
    ]  # fmt: skip
    print(f"{len(pairs)} frames, {n_obj} objects, occupied sub-frames (left) {occupied},"
          f" {a.repeats} repeats (median of medians); target 1 ms per occupied sub-frame,"
          " the paper 80 ms")  # fmt: skip
    print(fmt_table(rows, ("per frame", "time", "per occupied sub-frame", "vs runtime")))
    print("runtime stage shares: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in shares.items()))


if __name__ == "__main__":
    main()
