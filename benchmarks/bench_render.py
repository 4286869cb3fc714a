"""Warm render of a 640 x 480 stereo pair of a 7-object bin, one pair and a vmap'd batch.

binjax: ``render_stereo`` (jit, float32, shadows, texture, noise) and ``render_batch``
(``jax.vmap`` over 53 scenes). Peer: a vectorised numpy float32 ray caster on the same rays
(every pixel against the bin floor and every box, Lambert and inverse-square only, no
shadows, texture or noise): the naive baseline. Target: <= 100 ms per pair, batch no slower
per pair.

    .venv/bin/python benchmarks/bench_render.py [--repeats 7] [--batch 53]
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

import jax  # noqa: E402
import numpy as np  # noqa: E402
from _common import interleaved, ms, stats, table  # noqa: E402

from binjax.synth import (  # noqa: E402
    camera_poses,
    camera_rays,
    random_pile,
    render_batch,
    render_stereo,
    rig,
    stack_scenes,
    view_pose,
)


def numpy_peer(scene, rays_list, T_base_cams, p_light):
    """Naive numpy float32 caster: depth, id and Lambert / r^2 of every pixel, per camera."""
    out = []
    T_obj = np.asarray(scene.T_base_obj)
    half = (0.5 * np.asarray(scene.size_m)).astype(np.float32)
    for rays, T in zip(rays_list, T_base_cams, strict=True):
        T = np.asarray(T)
        v = (rays.reshape(-1, 3) @ T[:3, :3].T.astype(np.float32)).astype(np.float32)
        o = T[:3, 3].astype(np.float32)
        t = (-o[2] / v[:, 2]).astype(np.float32)  # the floor plane (bin origin at z = 0)
        t = np.where(t > 0, t, np.inf).astype(np.float32)
        nz = np.ones_like(t)
        for k in range(len(T_obj)):
            R = T_obj[k, :3, :3].astype(np.float32)
            ok = (o - T_obj[k, :3, 3]).astype(np.float32) @ R
            dk = v @ R
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-half[k] - ok) / dk, (half[k] - ok) / dk
            tn = np.minimum(t1, t2).max(1)
            tf = np.maximum(t1, t2).min(1)
            hit = (tn <= tf) & (tn > 0) & (tn < t)
            t = np.where(hit, tn, t)
            nz = np.where(hit, np.abs(R[2, np.argmax(np.abs(R[2]))]), nz)
        p = o + t[:, None] * v
        lv = p_light - p
        r2 = (lv**2).sum(1)
        img = np.clip(0.04 * nz * np.abs(lv[:, 2]) / r2**1.5 * 255, 0, 255).astype(np.uint8)
        out.append(img.reshape(rays.shape[:2]))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--batch", type=int, default=53)
    ap.add_argument("--vmap", action="store_true", help="also time the jax.vmap batch")
    args = ap.parse_args(argv)

    r = rig("stereo70")
    scene = random_pile(jax.random.key(0), n_objects=7)
    T_mount = view_pose(r)
    T_cams = np.asarray(camera_poses(r, T_mount))
    rays = [camera_rays(c) for c in r.cameras]
    p_light = (np.asarray(scene.T_base_bin)[:3, 3] + [0.02, 0.01, 0.26]).astype(np.float32)
    key = jax.random.key(1)

    def one():
        jax.block_until_ready(render_stereo(key, scene, r, T_base_mount=T_mount).images)

    def peer():
        numpy_peer(scene, rays, T_cams, p_light)

    one()  # compile
    res = interleaved({"binjax render_stereo (pair)": one, "numpy naive caster (pair)": peer},
                      args.repeats)  # fmt: skip

    scenes = stack_scenes(
        [random_pile(jax.random.key(100 + i), n_objects=7) for i in range(args.batch)]
    )

    def batch():
        jax.block_until_ready(render_batch(key, scenes, r, T_base_mount=T_mount).images)

    def batch_vmap():
        f = render_batch(key, scenes, r, T_base_mount=T_mount, vmap=True)
        jax.block_until_ready(f.images)

    batch()  # compile
    tb = interleaved({"b": batch}, max(2, args.repeats // 3))["b"]
    tv = None
    if args.vmap:
        batch_vmap()
        tv = interleaved({"v": batch_vmap}, 2)["v"]

    _, peer_med = stats(res["numpy naive caster (pair)"])
    rows = []
    for name, ts in res.items():
        mn, med = stats(ts)
        rows.append((name, ms(mn), ms(med), f"{peer_med / med:.2f}x"))
    mn, med = stats(tb)
    rows.append((f"binjax render_batch (lax.map), {args.batch} pairs, per pair",
                 ms(mn / args.batch),
                 ms(med / args.batch), f"{peer_med / (med / args.batch):.2f}x"))  # fmt: skip
    if tv is not None:
        mn, medv = stats(tv)
        rows.append((f"binjax render_batch(vmap=True), {args.batch} pairs, per pair",
                     ms(mn / args.batch), ms(medv / args.batch),
                     f"{peer_med / (medv / args.batch):.2f}x"))  # fmt: skip
    print(f"jax {jax.__version__}, devices {jax.devices()}, cpu count {os.cpu_count()}")
    print(table(rows, ("path", "min", "median", "speed vs numpy (higher is better)")))
    one_med = stats(res["binjax render_stereo (pair)"])[1]
    verdict = "met" if one_med <= 0.1 else "NOT met"
    slower = "no slower" if med / args.batch <= one_med else "slower"
    print(f"target <= 100 ms per pair: {verdict} ({ms(one_med)} median)")
    print(f"batch (lax.map) per pair {ms(med / args.batch)}: {slower} than one pair")


if __name__ == "__main__":
    main()
