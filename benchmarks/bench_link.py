"""Robot-link latency and a loopback soak: stereo pair in memory -> PICK on the wire.

    .venv/bin/python benchmarks/bench_link.py [--picks 1000] [--soak 10000]

(a) Latency: a PickServer on 127.0.0.1 whose source runs the runtime's ``Picker`` on the same
    640 x 480 stereo pair (in memory, drawn by ``binjax.export._demo``) for every request; a
    client sends ``PICK_REQUEST`` and the clock stops when the ``PICK`` line is read; then it
    acknowledges with ``RESULT`` (not timed). p50 / p99 over ``--picks``. Beside it, the
    picker alone (no wire), and the JAX pipeline's warm latency where one exists for the
    bundle's kind (``hema``: ``binjax.depth.hema_locate`` + ``binjax.export.reference_pick``;
    ``blob_stereo`` has none). The ``hema`` bundle uses random MLP weights (the timing does
    not depend on them). Targets: p50 <= 10 ms, p99 <= 20 ms. The ``stereo_plane`` kind
    (paper 002's stereo top-face locator, numpy + OpenCV) runs on a rendered 10-object bin of
    paper 002's world (the true rig), beside the JAX pipeline (``cv2.remap`` +
    ``binjax.pick.locate_top_face``), ``--plane-picks`` times; targets p50 <= 30 ms,
    p99 <= 60 ms.
(b) Soak: ``--soak`` picks from a trivial in-memory source over one loopback connection;
    every pick acknowledged, ids unique, nothing lost (the service's count equals the
    client's).
"""

import argparse
import json
import socket
import time

import numpy as np

from binjax.export import write_bundle
from binjax.export._demo import blank_golden, demo_setup, draw_pair
from binjax.runtime import Picker, PickServer, PickService, read_bundle


class _PairSource:
    def __init__(self, picker, left, right):
        self.picker, self.left, self.right = picker, left, right
        self.n = 0

    def next_pick(self):
        self.n += 1
        rec = self.picker.pick(self.left, self.right, capture_time=time.time())
        rec["frame"] = f"{self.n:06d}"
        return rec


class _FixedSource:
    def __init__(self):
        self.T = np.diag([1.0, -1.0, -1.0, 1.0])
        self.T[:3, 3] = [0.4, 0.0, 0.05]
        self.n = 0

    def next_pick(self):
        self.n += 1
        return {
            "ok": True,
            "T_base_tool": self.T,
            "capture_time": time.time(),
            "frame": f"{self.n:06d}",
            "objects_remaining": 1,
        }


def _client(addr):
    s = socket.create_connection(addr, timeout=10)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    f = s.makefile("rb")

    def ask(msg):
        s.sendall((json.dumps(msg) + "\n").encode())
        return json.loads(f.readline())

    return s, ask


def _run(source, n, *, timed: bool):
    srv = PickServer(PickService(source, max_age_s=5.0), port=0).start()
    s, ask = _client(srv.address)
    ask({"v": 1, "seq": 0, "type": "HELLO", "robot": "bench", "pose_format": "mm_zyz_deg"})
    lat, ids, seq = [], [], 1
    try:
        for _ in range(n):
            t0 = time.perf_counter()
            r = ask({"v": 1, "seq": seq, "type": "PICK_REQUEST"})
            lat.append(time.perf_counter() - t0)
            if r["type"] != "PICK":
                raise SystemExit(f"expected a PICK, got {r}")
            ids.append(r["pick_id"])
            a = ask(
                {
                    "v": 1,
                    "seq": seq + 1,
                    "type": "RESULT",
                    "pick_id": r["pick_id"],
                    "outcome": "picked",
                }
            )
            if a["type"] != "RESULT_OK":
                raise SystemExit(f"RESULT not acknowledged: {a}")
            seq += 2
    finally:
        s.close()
        srv.stop()
    acked = sum(1 for v in srv.service.results.values() if v == "picked")
    return np.asarray(lat), ids, acked, srv


def _stereo_plane_case():
    """A stereo_plane bundle spec, a rendered pair and the JAX pipeline on it."""
    import cv2
    import jax

    from binjax.experiments._hema_export import safety_envelope
    from binjax.experiments.dualarm import render, true_cell
    from binjax.experiments.dualarm._export import MAP_NAMES, MAX_TILT_RAD, pipeline_config
    from binjax.pick import LocateOptions, locate_top_face
    from binjax.synth import bin_002, dualarm_pile

    cell = true_cell()
    cams, rect, maps = cell.cameras, cell.rectified, cell.maps
    opt = LocateOptions(depth_range_m=(0.70, 0.90))
    frame = render(jax.random.key(20), dualarm_pile(jax.random.key(10), n_objects=10), cell,
                   light="ring_polarised")  # fmt: skip
    left, right = (np.asarray(frame.images[c], np.uint8) for c in (0, 1))
    spec = dict(
        cameras=cams, mount="base", transforms={"T_base_cam0": cell.T_base_cam0},
        pipeline={"kind": "stereo_plane", "config": pipeline_config(cell, opt)},
        safety=safety_envelope(bin_002(), max_tilt_rad=MAX_TILT_RAD),
        weights=dict(zip(MAP_NAMES, (a for m in maps for a in m), strict=True)),
        golden=blank_golden(cams[0]),
    )  # fmt: skip

    def jax_fn():
        lr = [cv2.remap(im, *maps[c], cv2.INTER_LINEAR) for c, im in enumerate((left, right))]
        return locate_top_face(*lr, rect, cell.T_base_cam0, options=opt)

    return spec, left, right, jax_fn


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--picks", type=int, default=1000)
    ap.add_argument("--soak", type=int, default=10000)
    ap.add_argument("--plane-picks", type=int, default=100)
    ap.add_argument("--kinds", nargs="+", default=["blob_stereo", "hema", "stereo_plane"])
    args = ap.parse_args()

    import tempfile

    setup = demo_setup()
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.01, -0.02, -0.41]
    pairs = {  # Otsu wants a two-level image, ATOT a spread histogram
        "blob_stereo": draw_pair(setup, p),
        "hema": draw_pair(setup, p, background=50, noise_seed=0),
    }

    def pct(x, q):
        return 1e3 * float(np.percentile(x, q))

    print(f"(a) latency, 640x480 pair in memory -> PICK read by the client, {args.picks} picks")
    print("| kind | path | p50 ms | p99 ms | max ms |")
    print("|---|---|---|---|---|")
    for kind in args.kinds:
        n_picks = args.plane_picks if kind == "stereo_plane" else args.picks
        weights, config, jax_fn, spec = None, {}, None, None
        if kind == "stereo_plane":
            spec, left, right, jax_fn = _stereo_plane_case()
        else:
            left, right = pairs[kind]
        if kind == "hema":
            import jax

            from binjax.base import PRESETS
            from binjax.depth import hema_locate, init_mlp, params_to_weights
            from binjax.export import reference_pick

            weights = params_to_weights(init_mlp(jax.random.key(0), n_hidden=5))
            weights = {k: np.asarray(v) for k, v in weights.items()}
            config = dict(PRESETS["cobra"])

            def jax_fn(config=config, weights=weights, left=left, right=right):
                loc = hema_locate(left, right, config=config, weights=weights)
                return reference_pick(loc, setup["cameras"][0], setup["T_base_cam0"])

        spec = spec or dict(
            cameras=setup["cameras"],
            mount="flange",
            transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
            pipeline={"kind": kind, "config": config},
            safety=setup["safety"],
            weights=weights,
            golden=blank_golden(setup["cameras"][0]),
        )
        with tempfile.TemporaryDirectory() as tmp:
            b = read_bundle(write_bundle(f"{tmp}/b.zip", **spec))
        picker = Picker(b)
        first = picker.pick(left, right, capture_time=time.time())
        if not first["ok"]:
            raise SystemExit(f"{kind}: no pick on the benchmark pair: {first['reason']}")
        for _ in range(20):  # warm
            picker.pick(left, right, capture_time=time.time())
        alone = []
        for _ in range(n_picks):
            t0 = time.perf_counter()
            picker.pick(left, right, capture_time=time.time())
            alone.append(time.perf_counter() - t0)
        alone = np.asarray(alone)
        lat, _, _, _ = _run(_PairSource(picker, left, right), n_picks, timed=True)
        rows = [("runtime picker + link (loopback)", lat), ("runtime picker alone", alone)]
        if jax_fn is not None:
            for _ in range(5):
                jax_fn()
            jt = []
            for _ in range(min(n_picks, 300)):
                t0 = time.perf_counter()
                jax_fn()
                jt.append(time.perf_counter() - t0)
            what = "remap + locate_top_face" if spec["pipeline"]["kind"] == "stereo_plane" \
                else "hema_locate + reference_pick"  # fmt: skip
            rows.append((f"JAX pipeline alone (warm, {what})", np.asarray(jt)))
        for name, x in rows:
            print(
                f"| {kind} | {name} | {pct(x, 50):.2f} | {pct(x, 99):.2f} | {1e3 * x.max():.2f} |"
            )
        if jax_fn is None:
            print(f"| {kind} | JAX pipeline | n/a (no JAX twin) | | |")
        t50, t99 = (30, 60) if kind == "stereo_plane" else (10, 20)
        print(
            f"|  {kind} | targets: p50 <= {t50} ms {pct(lat, 50) <= t50}, p99 <= {t99} ms"
            f" {pct(lat, 99) <= t99} | | | |"
        )

    t0 = time.perf_counter()
    lat, ids, acked, srv = _run(_FixedSource(), args.soak, timed=False)
    wall = time.perf_counter() - t0
    lost = args.soak - acked
    print(
        f"(b) soak: {args.soak} picks over loopback in {wall:.1f} s"
        f" ({args.soak / wall:.0f} picks/s), p50 {pct(lat, 50):.3f} ms p99 {pct(lat, 99):.3f} ms;"
        f" unique ids {len(set(ids))}, acknowledged {acked}, lost {lost},"
        f" server errors {len(srv.errors)}"
    )
    if lost or len(set(ids)) != args.soak or srv.errors:
        raise SystemExit("soak FAILED")


if __name__ == "__main__":
    main()
