"""Warm training of the papers' depth MLP: binjax's jitted while_loop beside a numpy loop.

    .venv/bin/python benchmarks/bench_mlp.py [--repeats 5] [--max-epochs 20000]

Synthetic features -> depth set of 43 samples (the papers' training-set size): 10 "singular
values" that scale as 1 / z plus a z^2 term, z uniform in [0.3, 0.5] m, features scaled onto
[-1, 1] and depths onto [-0.8, 0.8]. Both paths run the same algorithm from the same
initial weights (eq. 5): batch back-propagation, lr 0.1, momentum 0.3, stop at SSE (eq. 6)
<= tolerance. Configurations: the papers' 10-5-1 (000 text, 001) and 10-18-1 (000 Table 1),
tolerances 0.01 (000 text), 0.001 (001), 0.0005 (000 Table 1). Also optimistix's
Levenberg-Marquardt on the same net. binjax compiled beforehand (``jit`` warm).

Target: binjax training to the tolerance <= 1 s (papers: 30 s and 70.7 s).
"""

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np
from _common import interleaved, stats
from _common import table as fmt_table

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_depth import depth_data  # noqa: E402

from binjax import depth as D  # noqa: E402


def train_numpy(W1, W2, x, t, *, tol, max_epochs, lr=0.1, mu=0.3):
    """The same algorithm vectorised over the batch in numpy: returns (epochs, sse)."""
    V1, V2 = np.zeros_like(W1), np.zeros_like(W2)
    ones = np.ones((x.shape[0], 1))
    xb = np.hstack([x, ones])
    f = lambda v: 2.0 / (1.0 + np.exp(-v)) - 1.0  # noqa: E731
    for e in range(max_epochs + 1):
        h = f(xb @ W1.T)
        hb = np.hstack([h, ones])
        y = f(hb @ W2.T)
        err = t - y
        sse = float(np.sum(err * err))
        if sse <= tol or e == max_epochs:
            return e, sse
        d_out = err * 0.5 * (1 + y) * (1 - y)
        d_hid = (d_out @ W2[:, :-1]) * 0.5 * (1 + h) * (1 - h)
        V2 = lr * (d_out.T @ hb) + mu * V2
        V1 = lr * (d_hid.T @ xb) + mu * V1
        W1, W2 = W1 + V1, W2 + V2
    return max_epochs, sse


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--max-epochs", type=int, default=20000)
    args = ap.parse_args()
    x, t, _ = depth_data(1)
    rows = []
    best = None
    for hidden, tol, where in [(5, 0.01, "000 text"), (5, 0.001, "001"), (18, 0.0005, "000 T1")]:
        p = D.init_mlp(jax.random.key(4), n_hidden=hidden)
        W1, W2 = np.asarray(p.W1), np.asarray(p.W2)
        run = lambda p=p, tol=tol: jax.block_until_ready(  # noqa: E731
            D.train_backprop(p, x, t, tolerance=tol, max_epochs=args.max_epochs)
        )
        lm = lambda p=p, tol=tol: jax.block_until_ready(D.train_lm(p, x, t, tolerance=tol))  # noqa: E731
        r, r_lm = run(), lm()  # compile
        e_np, sse_np = train_numpy(W1, W2, x, t, tol=tol, max_epochs=args.max_epochs)
        times = interleaved(
            {
                "jax": run,
                "numpy": lambda W1=W1, W2=W2, tol=tol: train_numpy(
                    W1, W2, x, t, tol=tol, max_epochs=args.max_epochs
                ),
                "lm": lm,
            },
            args.repeats,
        )
        tj, tn, tl = (stats(times[k])[1] for k in ("jax", "numpy", "lm"))
        rows.append(
            (
                f"10-{hidden}-1",
                tol,
                where,
                "backprop (binjax jit)",
                int(r.epochs),
                bool(r.converged),
                f"{float(r.sse):.3g}",
                f"{1e3 * tj:.1f} ms",
                "1.00x",
            )
        )
        rows.append(
            (
                "",
                "",
                "",
                "backprop (numpy loop)",
                e_np,
                sse_np <= tol,
                f"{sse_np:.3g}",
                f"{1e3 * tn:.1f} ms",
                f"{tn / tj:.1f}x slower",
            )
        )
        rows.append(
            (
                "",
                "",
                "",
                "LM (optimistix, jit)",
                int(r_lm.epochs),
                bool(r_lm.converged),
                f"{float(r_lm.sse):.3g}",
                f"{1e3 * tl:.1f} ms",
                f"{tl / tj:.2f}x",
            )
        )
        if bool(r.converged):
            best = tj if best is None else max(best, tj)
    print(f"43 samples, max {args.max_epochs} epochs, medians of {args.repeats} interleaved runs")
    print(
        fmt_table(
            rows, ("net", "tol", "paper", "path", "epochs", "reached", "SSE", "time", "vs jit")
        )
    )
    if best is not None:
        print(
            f"target <= 1 s: slowest converged binjax run {1e3 * best:.1f} ms ->"
            f" {'met' if best <= 1.0 else 'NOT met'} (papers: 30 s, 70.7 s)"
        )
    print(f"(timed at {time.strftime('%Y-%m-%d %H:%M')}, jax {jax.__version__})")


if __name__ == "__main__":
    main()
