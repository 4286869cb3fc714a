"""A tiny experiment for the sweep tests (the registered experiments' contract: Config, QUICK,
run(cfg, *, key) -> ExperimentResult), in JAX so the workers' JAX set-up is exercised.

``die_once``: a folder; the task of seed ``die_seed`` kills its own process (SIGKILL) the first
time it runs (a marker file in that folder says it has), as a lost machine would.
``fail_seed``: that seed's task raises every time. ``sleep_s``: each task sleeps this long.
``log``: a file each finished task appends its seed to (so a test counts the runs).
"""

import dataclasses
import os
import signal
import time
from pathlib import Path

import jax
import jax.numpy as jnp

from binjax.experiments._report import ExperimentResult, metric


@dataclasses.dataclass(frozen=True)
class Config:
    n: int = 256
    scale: float = 1.0
    sleep_s: float = 0.0
    fail_seed: int = -1
    die_seed: int = -1
    die_once: str = ""
    log: str = ""


QUICK = Config(n=64)


def run(cfg: Config, *, key) -> ExperimentResult:
    seed = int(jax.random.key_data(key).ravel()[-1])
    if seed == cfg.fail_seed:
        raise ValueError(f"seed {seed} fails on purpose")
    if seed == cfg.die_seed and cfg.die_once:
        marker = Path(cfg.die_once) / f"died-{seed}"
        if not marker.exists():
            marker.write_text("")
            os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(cfg.sleep_s)
    x = cfg.scale * jax.random.normal(key, (cfg.n,), dtype=jnp.float32)
    mean = float(jnp.mean(x))
    if cfg.log:
        with open(cfg.log, "a") as f:
            f.write(f"{seed}\n")
    metrics = {"mean": metric(mean, "1"), "positive": metric(mean > 0, "yes/no"),
               "sd": metric(float(jnp.std(x)), "1")}  # fmt: skip
    return ExperimentResult("sweep-toy", "", {}, {"config": dataclasses.asdict(cfg)},
                            metrics=metrics)  # fmt: skip
