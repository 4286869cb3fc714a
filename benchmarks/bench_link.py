"""Robot-link latency and a loopback soak: stereo pair in memory -> PICK on the wire.

    .venv/bin/python benchmarks/bench_link.py [--picks 1000] [--soak 10000]

(a) Latency: a PickServer on 127.0.0.1 whose source runs the runtime's ``Picker`` on the same
    640 x 480 stereo pair (in memory, drawn by ``binjax.export._demo``) for every request; a
    client sends ``PICK_REQUEST`` and the clock stops when the ``PICK`` line is read; then it
    acknowledges with ``RESULT`` (not timed). p50 / p99 over ``--picks``. Beside it, the
    picker alone (no wire), and the JAX pipeline's warm latency where one exists for the
    bundle's kind (``hema``: ``binjax.depth.hema_locate`` + ``binjax.export.reference_pick``;
    ``blob_stereo`` has none). The ``hema`` bundle uses random MLP weights (the timing does
    not depend on them). Targets: p50 <= 10 ms, p99 <= 20 ms.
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
from binjax.export._demo import demo_setup, draw_pair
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--picks", type=int, default=1000)
    ap.add_argument("--soak", type=int, default=10000)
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
    for kind in ("blob_stereo", "hema"):
        left, right = pairs[kind]
        weights, config, jax_fn = None, {}, None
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

        with tempfile.TemporaryDirectory() as tmp:
            b = read_bundle(
                write_bundle(
                    f"{tmp}/b.zip",
                    cameras=setup["cameras"],
                    mount="flange",
                    transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
                    pipeline={"kind": kind, "config": config},
                    safety=setup["safety"],
                    weights=weights,
                )
            )
        picker = Picker(b)
        first = picker.pick(left, right, capture_time=time.time())
        if not first["ok"]:
            raise SystemExit(f"{kind}: no pick on the benchmark pair: {first['reason']}")
        for _ in range(20):  # warm
            picker.pick(left, right, capture_time=time.time())
        alone = []
        for _ in range(args.picks):
            t0 = time.perf_counter()
            picker.pick(left, right, capture_time=time.time())
            alone.append(time.perf_counter() - t0)
        alone = np.asarray(alone)
        lat, _, _, _ = _run(_PairSource(picker, left, right), args.picks, timed=True)
        rows = [("runtime picker + link (loopback)", lat), ("runtime picker alone", alone)]
        if jax_fn is not None:
            for _ in range(5):
                jax_fn()
            jt = []
            for _ in range(min(args.picks, 300)):
                t0 = time.perf_counter()
                jax_fn()
                jt.append(time.perf_counter() - t0)
            rows.append(("JAX pipeline alone (warm, hema_locate + reference_pick)", np.asarray(jt)))
        for name, x in rows:
            print(
                f"| {kind} | {name} | {pct(x, 50):.2f} | {pct(x, 99):.2f} | {1e3 * x.max():.2f} |"
            )
        if jax_fn is None:
            print(f"| {kind} | JAX pipeline | n/a (no JAX twin) | | |")
        print(
            f"|  {kind} | targets: p50 <= 10 ms {pct(lat, 50) <= 10}, p99 <= 20 ms"
            f" {pct(lat, 99) <= 20} | | | |"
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
