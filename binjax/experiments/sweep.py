"""Sweeps: one experiment over many seeds and settings, as independent tasks on an executor.

A sweep is the product of a grid of config overrides and a range of seeds; each (grid point,
seed) is one task: ``run(cfg, key=jax.random.key(seed))`` of the experiment, whose headline
``metrics`` are kept. Tasks run on an executor:
  - ``"local"`` (the default): worker processes on this machine (``spawn``; one per core by
    default, with XLA's Eigen kernels and BLAS on one thread each so that the workers do not
    oversubscribe the cores; XLA's own task threads are not limited);
  - ``"ray"``: the same tasks on Ray (``ray.init()`` on this machine, or the cluster at
    ``address``), from the optional ``cluster`` extra (``uv sync --extra cluster``).
The driver writes each finished task's record to ``OUT/tasks/<task>.json`` as it arrives
(whole or not at all), so a sweep that stops (killed, a machine lost) resumes where it
stopped: the same command again runs only the tasks without a record. A task that raises,
or whose worker dies, is retried up to ``retries`` times and then recorded under
``OUT/failed/`` with its error, never silently dropped (a resume tries it again). The merge
gives every metric per grid point with a 95 % interval: the mean's normal interval for
numbers, Wilson's for yes/no claims.

Files (``OUT``): ``sweep.json`` (the spec, which a resume must match), ``tasks/``,
``failed/``, ``merged.json`` and ``report.md`` (rewritten after every run), the
``.binjax-output`` marker.

Experiments: a registered name (``REGISTRY``) or an importable module
(``mypkg.my_experiment``, on the driver's import path: the workers get that path) that has
``Config`` (a frozen dataclass), ``QUICK`` (optional) and ``run(cfg, *, key) ->
ExperimentResult``: the same contract as the registered ones.
"""

import concurrent.futures as cf
import dataclasses
import importlib
import json
import math
import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._stats import mean_ci, wilson

MARKER = ".binjax-output"
SPEC_FILE = "sweep.json"
EXECUTORS = ("local", "ray")
# the workers share the cores: XLA's Eigen kernels and the BLAS libraries on one thread each
WORKER_ENV = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false", "OMP_NUM_THREADS": "1",
              "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}  # fmt: skip


def experiment_module(name: str):
    """The experiment module of a registered name or a dotted module path (InputError if
    neither, or if it lacks ``Config`` / ``run``)."""
    from . import REGISTRY

    if name in REGISTRY:
        return REGISTRY[name]
    try:
        mod = importlib.import_module(name)
    except ImportError as err:
        raise InputError(f"unknown experiment {name!r}: not registered ({', '.join(REGISTRY)})"
                         f" and not an importable module ({err})") from err  # fmt: skip
    if not hasattr(mod, "Config") or not callable(getattr(mod, "run", None)):
        raise InputError(f"module {name!r} is not an experiment: it needs Config and run(cfg,"
                         " *, key)")  # fmt: skip
    return mod


def parse_value(text: str):
    """A ``--set`` / ``--grid`` value: JSON where it parses (numbers, true/false, lists,
    quoted strings), else the text itself."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _coerce(field: dataclasses.Field, default, value, key: str):
    """``value`` as the config field's type (that of its default), or InputError."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int) and not isinstance(default, bool):
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    elif isinstance(default, tuple):
        ok = isinstance(value, list)
        value = tuple(tuple(v) if isinstance(v, list) else v for v in value) if ok else value
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif default is None:
        ok = True
        value = tuple(value) if isinstance(value, list) else value
    else:
        ok = False
    if not ok:
        raise InputError(f"{key}={json.dumps(value)}: {field.name} takes a"
                         f" {type(default).__name__} (default {default!r})")  # fmt: skip
    return value


def configure(cfg, overrides: dict):
    """``cfg`` with ``overrides`` (field name -> JSON value) applied, each checked against
    the field's type; InputError names an unknown field and lists the known ones."""
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    out = {}
    for key, value in overrides.items():
        if key not in fields:
            raise InputError(f"{type(cfg).__module__} Config has no field {key!r}; fields:"
                             f" {', '.join(fields)}")  # fmt: skip
        out[key] = _coerce(fields[key], getattr(cfg, key), value, key)
    return dataclasses.replace(cfg, **out)


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs (JSON-ready; a resume must give the same spec).

    Fields:
        experiment: a registered name or a module path (``experiment_module``).
        seeds: the PRNG seeds, one task each per grid point.
        quick: start from the experiment's ``QUICK`` config instead of ``Config()``.
        settings: fixed overrides, field -> JSON value (``--set``).
        grid: swept overrides, field -> list of values (``--grid``); the tasks take their
            product.
    """

    experiment: str
    seeds: tuple[int, ...]
    quick: bool = False
    settings: dict = dataclasses.field(default_factory=dict)
    grid: dict = dataclasses.field(default_factory=dict)

    def points(self) -> list[dict]:
        """Every grid point: the product of ``grid``'s values, in order ([{}] without one)."""
        pts = [{}]
        for key, values in self.grid.items():
            pts = [p | {key: v} for p in pts for v in values]
        return pts

    def tasks(self) -> list[dict]:
        """Every task: ``{"id", "point" (its grid index), "seed", "overrides"}``."""
        pts = self.points()
        out = []
        for i, p in enumerate(pts):
            for s in self.seeds:
                tid = f"s{s:06d}" if len(pts) == 1 else f"g{i:03d}-s{s:06d}"
                out.append({"id": tid, "point": i, "seed": int(s), "overrides": self.settings | p})
        return out

    def base_config(self):
        mod = experiment_module(self.experiment)
        return mod.QUICK if self.quick and hasattr(mod, "QUICK") else mod.Config()

    def check(self) -> None:
        """InputError for a spec that cannot run (before anything is written)."""
        if not self.seeds:
            raise InputError("--seeds gives no seed; e.g. --seeds 0:100")
        if len(set(self.seeds)) != len(self.seeds):
            raise InputError("--seeds repeats a seed; give each once")
        for key, values in self.grid.items():
            if not isinstance(values, list) or not values:
                raise InputError(f"--grid {key}=...: give a JSON list of values, e.g."
                                 f" {key}=[0.1,0.3]")  # fmt: skip
            if key in self.settings:
                raise InputError(f"{key} is both --set and --grid; give it once")
        cfg = self.base_config()
        if self.quick and not hasattr(experiment_module(self.experiment), "QUICK"):
            raise InputError(f"experiment {self.experiment} has no QUICK config; drop --quick")
        for p in self.points():
            configure(cfg, self.settings | p)

    def to_json(self) -> dict:
        return {"experiment": self.experiment, "seeds": list(self.seeds), "quick": self.quick,
                "settings": self.settings, "grid": self.grid}  # fmt: skip

    @classmethod
    def from_json(cls, d: dict) -> "SweepSpec":
        return cls(d["experiment"], tuple(d["seeds"]), bool(d["quick"]), dict(d["settings"]),
                   dict(d["grid"]))  # fmt: skip


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"A:B"`` (A..B-1), ``"A:B:STEP"`` or ``"1,5,9"`` -> the seeds (InputError otherwise)."""
    try:
        if ":" in text:
            parts = [int(p) for p in text.split(":")]
            if len(parts) not in (2, 3) or (len(parts) == 3 and parts[2] <= 0):
                raise ValueError
            return tuple(range(*parts))
        return tuple(int(p) for p in text.split(","))
    except ValueError as err:
        raise InputError(f"--seeds {text!r}: give A:B (A to B-1), A:B:STEP or a list 1,5,9"
                         ) from err  # fmt: skip


def run_task(spec: dict, task: dict) -> dict:
    """Run one task in this process: the record the driver writes (``status`` "ok" with
    ``metrics`` {name: value}, their ``units``, ``wall_s``). Raises what the experiment
    raises."""
    import jax
    import matplotlib.pyplot as plt

    from ._report import git_commit

    s = SweepSpec.from_json(spec)
    mod = experiment_module(s.experiment)
    cfg = configure(s.base_config(), task["overrides"])
    t0 = time.perf_counter()
    res = mod.run(cfg, key=jax.random.key(task["seed"]))
    wall = time.perf_counter() - t0
    plt.close("all")
    metrics = {k: m["value"] for k, m in res.metrics.items()}
    units = {k: m.get("unit", "") for k, m in res.metrics.items()}
    return {"id": task["id"], "point": task["point"], "seed": task["seed"],
            "overrides": task["overrides"], "status": "ok", "metrics": metrics,
            "units": units, "wall_s": wall, "host": os.uname().nodename,
            "git_commit": git_commit()}  # fmt: skip


def _worker_env() -> dict:
    """Environment for worker processes: ``WORKER_ENV`` and the driver's import path."""
    paths = [p for p in sys.path if p]
    return WORKER_ENV | {"PYTHONPATH": os.pathsep.join(paths)}


class _Local:
    """Worker processes on this machine (``spawn``), ``workers`` tasks in flight at once."""

    def __init__(self, workers: int):
        self.workers = workers

    def run(self, spec: dict, tasks: list[dict], on_done: Callable, on_error: Callable):
        pending = list(tasks)
        saved = {k: os.environ.get(k) for k in _worker_env()}
        os.environ.update(_worker_env())  # the spawned workers inherit it
        try:
            while pending:
                pending = self._round(spec, pending, on_done, on_error)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

    def _round(self, spec, pending, on_done, on_error) -> list[dict]:
        """Run until done or the pool breaks (a worker died); returns the tasks to rerun."""
        ctx = multiprocessing.get_context("spawn")
        queue, again = list(pending), []
        with cf.ProcessPoolExecutor(self.workers, mp_context=ctx) as pool:
            running = {}
            while queue or running:
                while queue and len(running) < self.workers:
                    t = queue.pop(0)
                    running[pool.submit(run_task, spec, t)] = t
                done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                broken = False
                for f in done:
                    t = running.pop(f)
                    try:
                        on_done(f.result())
                    except cf.process.BrokenProcessPool:
                        broken = True
                        if on_error(t, "its worker process died"):
                            again.append(t)
                    except Exception as err:  # the task's own error, raised in the worker
                        if on_error(t, _error_text(err)):
                            queue.append(t)
                if broken:  # every task in flight died with the pool
                    for t in running.values():
                        if on_error(t, "its worker process died"):
                            again.append(t)
                    return again + queue
        return again


class _Ray:
    """The same tasks as Ray remote functions (``ray.init(address)``; None: this machine)."""

    def __init__(self, workers: int | None, address: str | None):
        self.workers, self.address = workers, address

    def run(self, spec: dict, tasks: list[dict], on_done: Callable, on_error: Callable):
        try:
            import ray
        except ImportError as err:
            raise InputError("--executor ray needs Ray: install binjax's cluster extra"
                             " (uv sync --extra cluster)") from err  # fmt: skip
        kw = {"address": self.address} if self.address else {"num_cpus": self.workers}
        ray.init(runtime_env={"env_vars": _worker_env()}, include_dashboard=False,
                 log_to_driver=False, **kw)  # fmt: skip
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
            pending = list(tasks)
            while pending:
                refs = {remote.remote(spec, t): t for t in pending}
                pending = []
                while refs:
                    done, _ = ray.wait(list(refs), num_returns=1)
                    t = refs.pop(done[0])
                    try:
                        on_done(ray.get(done[0]))
                    except Exception as err:  # a task error, or its worker lost
                        cause = getattr(err, "cause", None) or err
                        if on_error(t, _error_text(cause)):
                            pending.append(t)
        finally:
            ray.shutdown()


def _error_text(err: BaseException) -> str:
    lines = traceback.format_exception_only(type(err), err)
    return "".join(lines).strip().splitlines()[-1][:2000]


def _write_json(path: Path, obj) -> None:
    """Write ``obj`` as JSON whole or not at all (``binjax.io.atomic_write_text``)."""
    from ..io import atomic_write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(obj, indent=1))


def _read_records(out: Path, sub: str) -> dict[str, dict]:
    recs = {}
    for p in sorted((out / sub).glob("*.json")):
        try:
            r = json.loads(p.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # not a whole record: the task runs again
        recs[r["id"]] = r
    return recs


def prepare_sweep_dir(out: Path, spec: SweepSpec, *, force: bool = False) -> None:
    """Refuse an ``out`` binjax did not write, or one that holds another sweep (unless
    ``force``, which clears a binjax folder); creates it with the spec. Nothing of the
    user's is touched."""
    spec_path = out / SPEC_FILE
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not (out / MARKER).is_file():
            raise InputError(f"--out {out} holds files binjax did not write; choose another"
                             " directory (nothing was written)")  # fmt: skip
        old = json.loads(spec_path.read_text()) if spec_path.is_file() else None
        if old != spec.to_json():
            if not force:
                raise InputError(f"--out {out} holds another sweep (its {SPEC_FILE} differs);"
                                 " give the same settings to resume it, another --out, or"
                                 " --force to replace it")  # fmt: skip
            import shutil

            shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text("written by binjax; --force may replace this folder\n")
    if not spec_path.is_file():
        _write_json(spec_path, spec.to_json())


def run_sweep(spec: SweepSpec, out: Path, *, executor: str = "local", workers: int | None = None,
              address: str | None = None, retries: int = 1, force: bool = False,
              progress: bool = True) -> dict:  # fmt: skip
    """Run the tasks of ``spec`` that ``out`` holds no record of, then merge (module doc).

    Args:
        spec: the sweep. out: its folder (created; an existing one of the same spec resumes).
        executor: "local" or "ray". workers: processes (local; default one per core) or
            CPUs for a local Ray. address: a Ray cluster's address (None: start Ray here).
        retries: reruns of a failed task before it is recorded as failed.
        force: replace a binjax folder that holds another sweep.

    Returns:
        ``merge(out)``'s result, with ``"ran"`` (tasks run now), ``"skipped"`` (found done)
        and ``"failed"`` (ids recorded as failed).
    """
    from tqdm import tqdm

    if executor not in EXECUTORS:
        raise InputError(f"--executor {executor!r}: choose one of {', '.join(EXECUTORS)}")
    if workers is not None and workers < 1:
        raise InputError(f"--workers {workers}: give at least 1")
    if retries < 0:
        raise InputError(f"--retries {retries}: give 0 or more")
    spec.check()
    prepare_sweep_dir(out, spec, force=force)
    done = _read_records(out, "tasks")
    todo = [t for t in spec.tasks() if t["id"] not in done]
    workers = workers or os.cpu_count() or 1
    tries: dict[str, int] = {}
    bar = tqdm(total=len(todo), desc=f"sweep {spec.experiment}", unit="task",
               disable=not progress)  # fmt: skip

    def on_done(rec):
        _write_json(out / "tasks" / f"{rec['id']}.json", rec)
        (out / "failed" / f"{rec['id']}.json").unlink(missing_ok=True)
        bar.update(1)

    def on_error(task, text) -> bool:
        tries[task["id"]] = n = tries.get(task["id"], 0) + 1
        if n <= retries:
            return True
        _write_json(out / "failed" / f"{task['id']}.json",
                    task | {"status": "failed", "error": text, "attempts": n})  # fmt: skip
        bar.update(1)
        return False

    if todo:
        ex = _Local(min(workers, len(todo))) if executor == "local" else _Ray(workers, address)
        ex.run(spec.to_json(), todo, on_done, on_error)
    bar.close()
    result = merge(out)
    return result | {"ran": len(todo), "skipped": len(done), "failed": sorted(result["failed"])}


def _summarise(values: list, unit: str) -> dict:
    vals = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    n_missing = len(values) - len(vals)
    if vals and all(isinstance(v, bool) for v in vals):
        k = sum(vals)
        lo, hi = wilson(k, len(vals))
        return {"kind": "rate", "n": len(vals), "k": int(k), "mean": k / len(vals), "lo": lo,
                "hi": hi, "missing": n_missing, "unit": unit}  # fmt: skip
    nums = [float(v) for v in vals if isinstance(v, int | float) and not isinstance(v, bool)]
    if not nums:
        return {"kind": "none", "n": 0, "missing": n_missing, "unit": unit}
    m, lo, hi = mean_ci(np.asarray(nums))
    return {"kind": "mean", "n": len(nums), "mean": m, "lo": lo, "hi": hi,
            "sd": float(np.std(nums, ddof=1)) if len(nums) > 1 else 0.0,
            "missing": n_missing, "unit": unit}  # fmt: skip


def merge(out: Path) -> dict:
    """Merge ``out``'s task records: per grid point, every metric with its 95 % interval;
    writes ``merged.json`` and ``report.md`` and returns the merged dict."""
    spec = SweepSpec.from_json(json.loads((out / SPEC_FILE).read_text()))
    recs = _read_records(out, "tasks")
    failed = _read_records(out, "failed")
    points = []
    for i, p in enumerate(spec.points()):
        rs = sorted((r for r in recs.values() if r["point"] == i), key=lambda r: r["seed"])
        names = list(dict.fromkeys(k for r in rs for k in r["metrics"]))
        units = {k: u for r in rs for k, u in r.get("units", {}).items()}
        metrics = {k: _summarise([r["metrics"].get(k) for r in rs], units.get(k, ""))
                   for k in names}  # fmt: skip
        points.append({"overrides": spec.settings | p, "seeds": [r["seed"] for r in rs],
                       "metrics": metrics})  # fmt: skip
    commits = sorted({str(r.get("git_commit")) for r in recs.values()})
    merged = {"spec": spec.to_json(), "n_tasks": len(spec.tasks()), "n_done": len(recs),
              "n_failed": len(failed), "failed": {k: v["error"] for k, v in failed.items()},
              "git_commits": commits, "points": points}  # fmt: skip
    _write_json(out / "merged.json", merged)
    (out / "report.md").write_text(_report_md(merged))
    return merged


def _report_md(merged: dict) -> str:
    s = merged["spec"]
    lines = [f"# Sweep: {s['experiment']}", "",
             f"{merged['n_done']} of {merged['n_tasks']} tasks done, {merged['n_failed']}"
             f" failed; seeds {s['seeds'][0]}..{s['seeds'][-1]} ({len(s['seeds'])});"
             f" {'QUICK' if s['quick'] else 'full'} config;"
             f" code {', '.join(merged['git_commits'])}.",
             "", "Each metric: the mean over the seeds and its 95 % interval (normal for"
             " numbers, Wilson for yes/no).", ""]  # fmt: skip
    for p in merged["points"]:
        head = json.dumps(p["overrides"]) if p["overrides"] else "defaults"
        lines += [f"## {head}", "", "| metric | n | mean | 95 % interval | unit |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for k, m in p["metrics"].items():
            if m["kind"] == "none":
                lines.append(f"| {k} | 0 | - | - | {m['unit']} |")
                continue
            lines.append(f"| {k} | {m['n']} | {m['mean']:.6g} | [{m['lo']:.6g}, {m['hi']:.6g}]"
                         f" | {m['unit']} |")  # fmt: skip
        lines.append("")
    if merged["failed"]:
        lines += ["## Failed tasks", ""] + [f"- {k}: {v}" for k, v in merged["failed"].items()]
    return "\n".join(lines) + "\n"
