"""Paper 003's per-frame vision, warm: stage by stage, and the GLCM beside scikit-image.

    .venv/bin/python benchmarks/bench_recycle.py [--repeats 50] [--batch 64]

A 640 x 480 colour frame of a textured belt with one white sheet (160 x 100 px) and its
five-frame empty reference (4 x 4 sub-frames of 160 x 120). Stages (each compiled first;
interleaved repeats, medians):

- segment: ``binjax.recycle.object_masks`` (occupancy, median filter, one threshold per
  frame, components merged across sub-frame bounds; numpy + OpenCV);
- orient: ``hough_orientation`` of the object's mask;
- position: ``centroid_stereo`` (jitted; the same centroid in both cameras' matrices), the
  paper's step;
- plane position: ``plane_centroid_stereo`` (binjax's: both outlines back-projected onto the
  horizontal plane, Z in closed form; numpy + OpenCV + a jitted unprojection);
- texture: ``binjax.texture.glcm`` (16 levels, distance 1, 4 angles, the object's box) +
  ``glcm_features``, jitted;
- decide: ``binjax.classify.decide`` of a fitted 2-class LDA on the 7 features.

Beside them, the peer of the texture step: ``skimage.feature.graycomatrix`` + ``graycoprops``
on the same crop (one object), and a batch of ``--batch`` crops: one ``jit(vmap(glcm))``
against a scikit-image loop. Targets: the paper's 80 ms per sub-frame; binjax's 1 ms.
"""

import argparse

import jax
import jax.numpy as jnp
import numpy as np
from _common import interleaved, stats
from _common import table as fmt_table

from binjax.base import T_from_rt, invert_T, rt_from_T
from binjax.camera import CameraModel
from binjax.classify import decide, fit_lda
from binjax.recycle import (
    centroid_stereo,
    hough_orientation,
    object_masks,
    plane_centroid_stereo,
    projection_matrix,
    reference_frames,
)
from binjax.texture import glcm, glcm_features

H, W, LEVELS = 480, 640, 16


def ms(t: float) -> str:
    return f"{1e3 * t:.3f} ms"


def med(ts) -> float:
    return stats(ts)[1]


ANGLES = (0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4)


def _scene(rng):
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float64)
    belt = np.stack([c + 6.0 * np.sin(xx / 5.0) * np.cos(yy / 7.0) for c in (70, 80, 75)], 2)

    def shoot(img):
        return np.clip(np.rint(img + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)

    empties = [shoot(belt) for _ in range(5)]
    scene = belt.copy()
    scene[200:300, 250:410] = (235.0, 238.0, 236.0)
    return reference_frames(empties), shoot(scene)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=50)
    ap.add_argument("--batch", type=int, default=64)
    args = ap.parse_args()
    from skimage.feature import graycomatrix, graycoprops

    rng = np.random.default_rng(0)
    ref, frame = _scene(rng)
    om = object_masks(frame, ref)
    assert om.n == 1, om.n
    mask = om.labels == 1
    mask_r = np.roll(mask, -50, axis=1)  # the right camera's view: 50 px of disparity at 1 m
    x0, y0, x1, y1 = (int(v) for v in om.boxes[0])
    gray = frame[..., 1]
    crop = (gray[y0:y1, x0:x1] // (256 // LEVELS)).astype(np.int32)
    cmask = mask[y0:y1, x0:x1]
    cams = [CameraModel("pinhole", [500.0, 500.0, 320.0, 240.0], (W, H), [0, 0, 0, -0.1 * k, 0, 0])
            for k in range(2)]  # fmt: skip
    PL, PR = projection_matrix(cams[0]), projection_matrix(cams[1])
    # the same pair 1 m above a horizontal plane (base frame z up) for the plane position
    T_base_cam0 = np.array([[0.0, -1, 0, 0], [-1, 0, 0, 0], [0, 0, -1, 1.0], [0, 0, 0, 1]])
    base_cams = []
    for cam in cams:
        T = T_from_rt(cam.rt_cam_ref) @ invert_T(T_base_cam0)
        base_cams.append(CameraModel("pinhole", cam.intrinsics, (W, H), rt_from_T(T)))
    c = jnp.asarray(om.centroids[0])
    stereo = jax.jit(centroid_stereo)
    tex = jax.jit(lambda im, m: glcm_features(glcm(im, distances=(1,), angles=ANGLES,
                                                   levels=LEVELS, symmetric=True, normed=True,
                                                   mask=m)))  # fmt: skip
    feats = lambda f: jnp.stack([jnp.mean(getattr(f, k)) for k in (  # noqa: E731
        "uniformity", "entropy", "paper_contrast", "inverse_difference_moment",
        "paper_correlation", "paper_homogeneity", "cluster_tendency")])  # fmt: skip
    Xtr = np.concatenate([rng.normal(0, 1, (30, 7)), rng.normal(2, 1, (30, 7))])
    lda = fit_lda(Xtr, np.repeat([0, 1], 30))
    x7 = feats(tex(jnp.asarray(crop), jnp.asarray(cmask)))[None]
    decide(lda, x7)  # compile

    def sk_one():
        P = graycomatrix(crop.astype(np.uint8), [1], ANGLES, levels=LEVELS, symmetric=True,
                         normed=True)  # fmt: skip
        return [graycoprops(P, p) for p in ("contrast", "homogeneity", "ASM", "correlation")]

    stages = {
        "segment": lambda: object_masks(frame, ref),
        "orient": lambda: hough_orientation(mask),
        "position": lambda: stereo(PL, PR, c, c).block_until_ready(),
        "plane position": lambda: plane_centroid_stereo(base_cams, (mask, mask_r)),
        "texture": lambda: jax.block_until_ready(tex(jnp.asarray(crop), jnp.asarray(cmask))),
        "decide": lambda: jax.block_until_ready(decide(lda, x7).label),
        "skimage texture": sk_one,
    }
    for f in stages.values():  # warm
        f()
    t = {k: med(v) for k, v in interleaved(stages, args.repeats).items()}
    ours = ("segment", "orient", "plane position", "texture", "decide")
    total = sum(t[k] for k in ours)
    rows = [[k, ms(t[k]), f"{100 * t[k] / total:.0f} %"] for k in ours]
    rows.append(["one frame, all stages", ms(total), "100 %"])
    print(f"per frame (median of {args.repeats}; paper 003: 80 ms per sub-frame; target 1 ms)")
    print(fmt_table(rows, ("stage", "median", "share")))
    print(f"(the paper's centroid stereo in place of the plane position: {ms(t['position'])})")
    r = t["texture"] / t["skimage texture"]
    print(f"\ntexture, one object: binjax {ms(t['texture'])}, scikit-image"
          f" {ms(t['skimage texture'])} (time ratio binjax / scikit-image {r:.2f})")  # fmt: skip

    crops = np.stack([np.roll(crop, k, axis=1) for k in range(args.batch)])
    masks = np.broadcast_to(cmask, crops.shape)
    batch = jax.jit(jax.vmap(lambda im, m: glcm(im, distances=(1,), angles=ANGLES,
                                                levels=LEVELS, symmetric=True, normed=True,
                                                mask=m)))  # fmt: skip
    cj, mj = jnp.asarray(crops), jnp.asarray(masks)
    batch(cj, mj).block_until_ready()

    def sk_loop():
        return [graycomatrix(x.astype(np.uint8), [1], ANGLES, levels=LEVELS, symmetric=True,
                             normed=True) for x in crops]  # fmt: skip

    tb = {k: med(v) for k, v in interleaved(
        {"binjax vmap": lambda: batch(cj, mj).block_until_ready(), "skimage loop": sk_loop},
        max(3, args.repeats // 5)).items()}  # fmt: skip
    r = tb["skimage loop"] / tb["binjax vmap"]
    print(f"{args.batch} crops' GLCMs: binjax jit(vmap) {ms(tb['binjax vmap'])},"
          f" scikit-image loop {ms(tb['skimage loop'])} (time ratio binjax / scikit-image"
          f" {1 / r:.2f}; binjax's masked, scikit-image's unmasked)")  # fmt: skip


if __name__ == "__main__":
    main()
