"""Warm Hema et al. pipeline on one 640 x 480 stereo pair: binjax (JAX) beside numpy + OpenCV.

    .venv/bin/python benchmarks/bench_segment.py [--repeats 200]

One drawn pair (dark bin, five dull blocks, a brighter topmost block, noise). Paths, all
compiled / warmed beforehand, timed round-robin:

- binjax segmentation: ``jit`` of resize 128 x 96 (INTER_AREA), masked Gaussian, ATOT (max,
  paper 001), binarise, connected components + largest blob of both images.
- binjax full: ``hema_pipeline`` (the above + unify + cv2.Canny through ``pure_callback`` +
  SVD features + MLP), one jitted call; and ``hema_locate`` (the same plus the host dict).
- numpy + OpenCV: ``binjax.runtime._hema_np.hema_locate_np`` (the runtime's twin).

Target: ATOT + segmentation + features <= 2 ms warm.
"""

import argparse
import sys
from pathlib import Path

import jax
import numpy as np
from _common import interleaved, stats
from _common import table as fmt_table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_segment import drawn_scene  # noqa: E402

from binjax import depth as D  # noqa: E402
from binjax import segment as S  # noqa: E402
from binjax.base import normalize_config  # noqa: E402
from binjax.depth._pipeline import _level, preprocess  # noqa: E402
from binjax.runtime._hema_np import hema_locate_np  # noqa: E402
from binjax.segment._threshold import combine_levels  # noqa: E402


def us(t: float) -> str:
    return f"{1e6 * t:.0f} us"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()

    left, right = drawn_scene(1), drawn_scene(1, shift=-12)
    config = normalize_config("scara")
    cfg = D.hema_config(config)
    params = D.init_mlp(jax.random.key(0), n_hidden=5)
    weights = D.params_to_weights(params)

    @jax.jit
    def segment(a, b):  # the segmentation half of hema_pipeline
        pa, pb = preprocess(a, cfg=cfg), preprocess(b, cfg=cfg)
        T = combine_levels(_level(pa, cfg), _level(pb, cfg), combine=cfg.combine)
        return T, S.largest_blob(pa > T), S.largest_blob(pb > T)

    la, ra = jax.device_put(left), jax.device_put(right)
    jax.block_until_ready(segment(la, ra))
    jax.block_until_ready(D.hema_pipeline(la, ra, params, cfg=cfg))
    a = D.hema_locate(left, right, config=config, weights=weights)
    b = hema_locate_np(left, right, config=config, weights=weights)
    assert a["found"] and b["found"]
    assert np.allclose(a["centroid_px"], b["centroid_px"]) and np.isclose(a["z_m"], b["z_m"])

    fns = {
        "binjax segmentation (jit)": lambda: jax.block_until_ready(segment(la, ra)),
        "binjax hema_pipeline (jit, Canny callback)": lambda: jax.block_until_ready(
            D.hema_pipeline(la, ra, params, cfg=cfg)
        ),
        "binjax hema_locate (dict API)": lambda: D.hema_locate(
            left, right, config=config, weights=weights
        ),
        "numpy+OpenCV hema_locate_np": lambda: hema_locate_np(
            left, right, config=config, weights=weights
        ),
    }
    times = interleaved(fns, args.repeats)
    ref = stats(times["numpy+OpenCV hema_locate_np"])[1]
    rows = []
    for name, ts in times.items():
        lo, med = stats(ts)
        rows.append((name, us(lo), us(med), f"{med / ref:.2f}x"))
    print(f"640 x 480 pair, warm, {args.repeats} interleaved repeats (cv2 threads: ", end="")
    import cv2

    print(f"{cv2.getNumThreads()}, jax {jax.__version__}, {jax.devices()[0].platform})")
    print(fmt_table(rows, ("path", "min", "median", "vs numpy+OpenCV (median)")))
    full = stats(times["binjax hema_pipeline (jit, Canny callback)"])[1]
    print(
        f"target ATOT + segmentation + features <= 2 ms: binjax {1e3 * full:.2f} ms ->"
        f" {'met' if full <= 2e-3 else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
