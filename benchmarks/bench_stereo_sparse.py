"""Paper 002's sparse stereo on Middlebury pairs vs plain OpenCV SIFT; plane fits vs numpy.

    .venv/bin/python benchmarks/bench_stereo_sparse.py [--repeats 7] [--sets 256]

(1) Per pair, warm, the three quarter-size Middlebury 2014 scenes: binjax ``match_sift``
(SIFT with precise upscaling, ratio 0.8, one-to-one, epipolar band 1 px, scale rule,
JAX sub-pixel refinement) without a mask and with ``mask0nocc.png`` as the mask (at most
100 keypoints per region, as paper 002), against the plain OpenCV anchor (SIFT, BFMatcher
knn + ratio 0.8, cross-check, |dy| <= 1, same octave), interleaved in one process; with
each path's median |d - d_GT| and share within 1 px at its left keypoints. (2) Plane fits
of ``--sets`` point sets of 200 points: ``jit(vmap(fit_plane_svd))`` and
``jit(vmap(fit_plane_homogeneous))`` vs a numpy ``np.linalg.svd`` loop of the same fit,
and ``jit(vmap(fit_plane_robust))`` (RANSAC 256 hypotheses + 10 IRLS steps) alone. (3) Eq. 1
for ``--points`` rectified matches: ``jit(vmap(triangulate_rectified))`` vs the formula
vectorised in numpy, with the error against the known points.
"""

import argparse
import sys

import cv2
import jax
import numpy as np
from _common import REPO, interleaved, ms, stats, table

from binjax.io import read_pfm
from binjax.stereo import (
    fit_plane_homogeneous,
    fit_plane_robust,
    fit_plane_svd,
    match_sift,
    triangulate_rectified,
)

MIDDLEBURY = REPO.parent / "shared" / "realdata" / "middlebury2014_quarter"
SCENES = ("Adirondack", "Motorcycle", "Teddy")


def plain_opencv(left, right):
    """The anchor: (N, 4) x_l, y_l, x_r, y_r of plain OpenCV SIFT matches."""
    sift = cv2.SIFT_create()
    k1, d1 = sift.detectAndCompute(left, None)
    k2, d2 = sift.detectAndCompute(right, None)
    bf = cv2.BFMatcher(cv2.NORM_L2)
    back = {m.queryIdx: m.trainIdx for m in bf.match(d2, d1)}
    out = []
    for m, n in bf.knnMatch(d1, d2, k=2):
        a, b = k1[m.queryIdx], k2[m.trainIdx]
        if (
            m.distance < 0.8 * n.distance
            and back.get(m.trainIdx) == m.queryIdx
            and abs(a.pt[1] - b.pt[1]) <= 1.0
            and (a.octave & 255) == (b.octave & 255)
        ):
            out.append((*a.pt, *b.pt))
    return np.array(out).reshape(-1, 4)


def accuracy(q_left, d, gt) -> tuple[int, float, float]:
    ix = np.rint(q_left).astype(int)
    g = gt[ix[:, 1], ix[:, 0]]
    e = np.abs(d - g)[np.isfinite(g)]
    return len(d), float(np.median(e)), float(np.mean(e < 1.0))


def bench_scene(scene: str, repeats: int) -> list[tuple]:
    d = MIDDLEBURY / scene
    left = cv2.imread(str(d / "im0.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(d / "im1.png"), cv2.IMREAD_GRAYSCALE)
    mask = cv2.imread(str(d / "mask0nocc.png"), cv2.IMREAD_GRAYSCALE) == 255
    gt = read_pfm(d / "disp0GT.pfm")
    res = {}

    def run(name, fn):
        return lambda: res.__setitem__(name, fn())

    fns = {
        "binjax": run("binjax", lambda: match_sift(left, right)),
        "binjax masked": run("binjax masked", lambda: match_sift(left, right, mask_left=mask)),
        "plain OpenCV": run("plain OpenCV", lambda: plain_opencv(left, right)),
    }
    for fn in fns.values():  # warm: compile the refinement for this image size
        fn()
    t = interleaved(fns, repeats)
    plain_med = stats(t["plain OpenCV"])[1]
    rows = []
    for name in fns:
        r = res[name]
        if name == "plain OpenCV":
            n, med, share = accuracy(r[:, :2], r[:, 0] - r[:, 2], gt)
        else:
            n, med, share = accuracy(r.q_left, r.disparity, gt)
        t_min, t_med = stats(t[name])
        rows.append(
            (
                scene,
                name,
                n,
                f"{med:.3f} px",
                f"{100 * share:.1f} %",
                ms(t_min),
                ms(t_med),
                f"{t_med / plain_med:.2f}x",
            )
        )
    return rows


def bench_matching(repeats: int) -> None:
    if not MIDDLEBURY.is_dir():
        raise SystemExit(f"real data not found: {MIDDLEBURY}")
    rows = [row for scene in SCENES for row in bench_scene(scene, repeats)]
    print(f"(1) sparse matching per pair, {repeats} interleaved repeats, warm")
    print(
        table(
            rows,
            (
                "scene",
                "path",
                "matches",
                "median |d-GT|",
                "within 1 px",
                "min",
                "median",
                "vs plain",
            ),
        )
    )


def plane_sets(n_sets: int, n_points: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = rng.normal(size=(n_sets, 3)) * [0.3, 0.3, 1.0] + [0, 0, -3.0]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    u = np.cross(n, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(n, u)
    c = np.c_[rng.uniform(-0.2, 0.2, (n_sets, 2)), rng.uniform(0.6, 1.0, n_sets)]
    a, b = rng.uniform(-0.1, 0.1, (2, n_sets, n_points, 1))
    noise = 0.001 * rng.standard_normal((n_sets, n_points, 1))
    p = c[:, None] + a * u[:, None] + b * v[:, None] + noise * n[:, None]
    k = n_points // 5  # 20 % clutter
    p[:, :k] += rng.uniform(0.005, 0.06, (n_sets, k, 1)) * n[:, None]
    return p


def numpy_svd(P):
    out = []
    for p in P:
        c = p.mean(0)
        out.append(np.linalg.svd(p - c, full_matrices=False)[2][2])
    return out


def numpy_homogeneous(P):
    return [np.linalg.svd(np.c_[p, np.ones(len(p))], full_matrices=False)[2][3] for p in P]


def bench_planes(n_sets: int, repeats: int) -> None:
    P = jax.numpy.asarray(plane_sets(n_sets))
    Pn = np.asarray(P)
    keys = jax.random.split(jax.random.key(0), n_sets)
    svd_v = jax.jit(jax.vmap(fit_plane_svd))
    hom_v = jax.jit(jax.vmap(fit_plane_homogeneous))
    rob_v = jax.jit(jax.vmap(fit_plane_robust))
    fns = {
        "jit(vmap(fit_plane_svd))": lambda: jax.block_until_ready(svd_v(P)),
        "numpy svd loop (centred)": lambda: numpy_svd(Pn),
        "jit(vmap(fit_plane_homogeneous))": lambda: jax.block_until_ready(hom_v(P)),
        "numpy svd loop ([x y z 1])": lambda: numpy_homogeneous(Pn),
        "jit(vmap(fit_plane_robust))": lambda: jax.block_until_ready(rob_v(keys, P)),
    }
    for fn in fns.values():
        fn()
    t = interleaved(fns, repeats)
    med = {k: stats(v)[1] for k, v in t.items()}
    ref = {
        "jit(vmap(fit_plane_svd))": "numpy svd loop (centred)",
        "jit(vmap(fit_plane_homogeneous))": "numpy svd loop ([x y z 1])",
    }
    rows = []
    for name, ts in t.items():
        ratio = f"{med[ref[name]] / med[name]:.1f}x faster" if name in ref else ""
        rows.append(
            (name, ms(stats(ts)[0]), ms(med[name]), f"{1e6 * med[name] / n_sets:.1f} us", ratio)
        )
    # same planes: the jitted centred fit equals numpy's to rounding
    n_bj = np.asarray(svd_v(P).normal)
    n_np = np.asarray(numpy_svd(Pn))
    agree = np.max(1 - np.abs(np.sum(n_bj * n_np, axis=1)))
    print(f"\n(2) plane fits of {n_sets} sets x 200 points (20 % clutter), {repeats} repeats")
    print(table(rows, ("path", "min", "median", "per set", "vs numpy")))
    print(f"max 1 - |n_binjax . n_numpy| (centred fit): {agree:.1e}")


def numpy_eq1(ql, qr, f, b, cl, cr):
    """Eq. 1 in numpy, vectorised: d = x_l - x_r, x = b (x_r - c_x') / d, y, z = f b / d."""
    d = (ql[:, 0] - cl[0]) - (qr[:, 0] - cr[0])
    return np.stack([b * (ql[:, 0] - cl[0]) / d, b * (ql[:, 1] - cl[1]) / d, f * b / d], -1)


def bench_triangulation(n_points: int, repeats: int) -> None:
    """(3) Eq. 1 for ``n_points`` rectified matches: ``jit(vmap(triangulate_rectified))``
    vs the same formula vectorised in numpy (the peer: one numpy expression, no loop)."""
    rng = np.random.default_rng(0)
    f, b = 1100.0, 0.12
    cl, cr = np.array([320.0, 240.0]), np.array([318.0, 240.0])
    p = np.c_[rng.uniform(-0.2, 0.2, (n_points, 2)), rng.uniform(0.8, 0.84, n_points)]
    ql = f * p[:, :2] / p[:, 2:] + cl
    qr = f * (p[:, :2] - [b, 0.0]) / p[:, 2:] + cr
    one = lambda a, c: triangulate_rectified(a, c, f, b, cl, cr)  # noqa: E731
    tri = jax.jit(jax.vmap(one))
    QL, QR = jax.numpy.asarray(ql), jax.numpy.asarray(qr)
    fns = {
        "jit(vmap(triangulate_rectified))": lambda: jax.block_until_ready(tri(QL, QR).p_rect0),
        "numpy Eq. 1 (vectorised)": lambda: numpy_eq1(ql, qr, f, b, cl, cr),
    }
    for fn in fns.values():
        fn()
    t = interleaved(fns, repeats)
    med = {k: stats(v)[1] for k, v in t.items()}
    ref = med["numpy Eq. 1 (vectorised)"]
    rows = [(k, ms(stats(v)[0]), ms(med[k]), f"{ref / med[k]:.2f}x") for k, v in t.items()]
    err = float(np.max(np.abs(np.asarray(tri(QL, QR).p_rect0) - p)))
    print(f"\n(3) Eq. 1 triangulation of {n_points} matches, {repeats} repeats")
    print(table(rows, ("path", "min", "median", "speed vs numpy")))
    print(f"max |p - p_true| (binjax): {err:.1e} m")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sets", type=int, default=256)
    ap.add_argument("--points", type=int, default=10_000)
    args = ap.parse_args()
    print(
        f"OpenCV {cv2.__version__}, cv2.getNumThreads() = {cv2.getNumThreads()},"
        f" jax {jax.__version__} ({jax.devices()[0].platform})",
        file=sys.stderr,
    )
    bench_matching(args.repeats)
    bench_planes(args.sets, max(4 * args.repeats, 20))  # ms-scale: more repeats
    bench_triangulation(args.points, max(4 * args.repeats, 20))


if __name__ == "__main__":
    main()
