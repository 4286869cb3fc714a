"""binjax sweep: tasks on local workers and on Ray, records per task, resume, retries, merge.

The experiment swept is ``tests/sweep_toy.py`` (the registered experiments' contract, a
second of work a task), so the tests time the sweep machinery, not an experiment. The merged
figures are checked against the toy's values computed here, in this process.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import binjax_cmd

from binjax.errors import InputError
from binjax.experiments.sweep import SweepSpec, configure, parse_seeds, parse_value, run_sweep

HERE = Path(__file__).resolve().parent
Z = 1.959963984540054


def _env():
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]),
    }


def _sweep(out, *args, timeout=300):
    """``binjax sweep sweep_toy --out OUT ARGS`` in a fresh process (its workers spawned)."""
    return subprocess.run(binjax_cmd("sweep", "sweep_toy", "--out", str(out), *args),
                          capture_output=True, text=True, env=_env(), timeout=timeout)  # fmt: skip


def _sweep_here(capsys, out, *args) -> tuple[int, str]:
    """The same command in this process, for calls that start no worker (refusals, a resume
    with every task done): (exit status, stderr)."""
    from binjax.cli import main

    code = main(["sweep", "sweep_toy", "--out", str(out), *args])
    return code, capsys.readouterr().err


def _toy_mean(seed: int, n: int = 256, scale: float = 1.0) -> float:
    x = scale * jax.random.normal(jax.random.key(seed), (n,), dtype=jnp.float32)
    return float(jnp.mean(x))


def _records(out: Path, sub: str = "tasks") -> dict:
    return {p.stem: json.loads(p.read_text()) for p in sorted((out / sub).glob("*.json"))}


def _wilson(k, n):
    p, z2 = k / n, Z * Z
    c = (p + z2 / (2 * n)) / (1 + z2 / n)
    h = Z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return (0.0 if k == 0 else c - h), (1.0 if k == n else c + h)


def test_seeds_values_and_config_overrides():
    assert parse_seeds("3:7") == (3, 4, 5, 6)
    assert parse_seeds("0:10:5") == (0, 5)
    assert parse_seeds("1,5,9") == (1, 5, 9)
    for bad in ("a:b", "1:2:0", "1:2:3:4", ""):
        with pytest.raises(InputError, match="--seeds"):
            parse_seeds(bad)
    assert parse_value("0.5") == 0.5 and parse_value("[1, 2]") == [1, 2]
    assert parse_value("true") is True and parse_value("default") == "default"
    import sweep_toy

    cfg = configure(sweep_toy.Config(), {"n": 8, "scale": 2, "log": "x"})
    assert (cfg.n, cfg.scale, cfg.log) == (8, 2.0, "x") and isinstance(cfg.scale, float)
    with pytest.raises(InputError, match="no field 'nn'.*fields: n, scale"):
        configure(sweep_toy.Config(), {"nn": 8})
    with pytest.raises(InputError, match="n takes a int"):
        configure(sweep_toy.Config(), {"n": 0.5})
    with pytest.raises(InputError, match="scale takes a float"):
        configure(sweep_toy.Config(), {"scale": True})
    # tuples from JSON lists (a registered experiment's field)
    from binjax.experiments import joint

    assert configure(joint.QUICK, {"cases": ["arm"]}).cases == ("arm",)
    bad = [SweepSpec("sweep_toy", (1, 1)), SweepSpec("sweep_toy", (1,), grid={"n": 3}),
           SweepSpec("sweep_toy", (1,), settings={"n": 3}, grid={"n": [4]}),
           SweepSpec("no_such_experiment", (1,)), SweepSpec("sweep_toy", ())]  # fmt: skip
    for spec, msg in zip(
        bad, ("repeats", "JSON list", "both", "unknown experiment", "no seed"), strict=True
    ):
        with pytest.raises(InputError, match=msg):
            spec.check()


def test_local_sweep_merges_every_task_with_its_interval(tmp_path, capsys):
    out = tmp_path / "sw"
    r = _sweep(out, "--seeds", "0:5", "--grid", "scale=[1.0,3.0]", "--workers", "2")
    assert r.returncode == 0, r.stderr
    recs = _records(out)
    assert len(recs) == 10 and not (out / "failed").exists()
    merged = json.loads((out / "merged.json").read_text())
    assert merged["n_done"] == 10 and merged["n_failed"] == 0
    for p, scale in zip(merged["points"], (1.0, 3.0), strict=True):
        assert p["overrides"] == {"scale": scale} and p["seeds"] == [0, 1, 2, 3, 4]
        means = np.array([_toy_mean(s, scale=scale) for s in range(5)])
        m = p["metrics"]["mean"]
        np.testing.assert_allclose(m["mean"], means.mean(), rtol=1e-6)
        half = Z * means.std(ddof=1) / math.sqrt(5)
        np.testing.assert_allclose([m["lo"], m["hi"]], [means.mean() - half, means.mean() + half],
                                   rtol=1e-6)  # fmt: skip
        k = int((means > 0).sum())
        pos = p["metrics"]["positive"]
        assert (pos["kind"], pos["k"], pos["n"]) == ("rate", k, 5)
        np.testing.assert_allclose([pos["lo"], pos["hi"]], _wilson(k, 5), rtol=1e-12)
    report = (out / "report.md").read_text()
    assert "10 of 10 tasks done, 0 failed" in report and '## {"scale": 3.0}' in report
    # the same command again: everything found done, nothing rerun, the same merge
    code, err = _sweep_here(capsys, out, "--seeds", "0:5", "--grid", "scale=[1.0,3.0]")
    assert code == 0 and "0 task(s) run, 10 found done" in err
    assert json.loads((out / "merged.json").read_text())["points"] == merged["points"]
    # another spec into the same folder is refused, and nothing changes
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*")}
    code, err = _sweep_here(capsys, out, "--seeds", "0:6")
    assert code == 2 and "holds another sweep" in err
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")} == before


def test_a_failing_task_is_retried_then_reported(tmp_path):
    out = tmp_path / "sw"
    r = _sweep(out, "--seeds", "0:4", "--workers", "2", "--retries", "1", "--set", "fail_seed=2")
    assert r.returncode == 1, r.stderr  # a task failed: status 1, the rest written
    assert "4 task(s) run, 0 found done, 1 failed" in r.stderr
    recs, failed = _records(out), _records(out, "failed")
    assert sorted(recs) == ["s000000", "s000001", "s000003"] and list(failed) == ["s000002"]
    assert failed["s000002"]["attempts"] == 2 and "fails on purpose" in failed["s000002"]["error"]
    merged = json.loads((out / "merged.json").read_text())
    assert merged["n_failed"] == 1 and "fails on purpose" in merged["failed"]["s000002"]
    assert "## Failed tasks" in (out / "report.md").read_text()


def test_a_dead_worker_loses_no_task_and_records_none_twice(tmp_path):
    """Seed 2's worker SIGKILLs itself the first time it runs (a lost machine): the pool
    breaks, every task in flight is run again, and all six end recorded once."""
    out, log, marks = tmp_path / "sw", tmp_path / "runs.log", tmp_path / "marks"
    marks.mkdir()
    sets = ["--set", "die_seed=2", "--set", f'die_once="{marks}"', "--set", f'log="{log}"']
    r = _sweep(out, "--seeds", "0:6", "--workers", "2", "--retries", "1", *sets)
    assert r.returncode == 0, r.stderr
    assert (marks / "died-2").exists()  # seed 2's worker did die once
    recs = _records(out)
    assert sorted(recs) == [f"s{s:06d}" for s in range(6)] and not (out / "failed").exists()
    # every task ran to its end at least once (the killed run of seed 2 wrote nothing); a
    # task in flight beside the dead worker may have run twice, never been recorded twice
    runs = [int(s) for s in log.read_text().split()]
    assert sorted(set(runs)) == list(range(6)) and runs.count(2) == 1
    for s in range(6):
        np.testing.assert_allclose(recs[f"s{s:06d}"]["metrics"]["mean"], _toy_mean(s), rtol=1e-6)


def test_a_killed_sweep_resumes_without_losing_or_repeating_a_task(tmp_path):
    out = tmp_path / "sw"
    args = ["--seeds", "0:8", "--workers", "2", "--set", "sleep_s=1.0"]
    p = subprocess.Popen(binjax_cmd("sweep", "sweep_toy", "--out", str(out), *args),
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=_env(),
                         start_new_session=True)  # fmt: skip
    t0 = time.monotonic()
    while len(list((out / "tasks").glob("*.json"))) < 2 and time.monotonic() - t0 < 120:
        time.sleep(0.1)
    os.killpg(p.pid, signal.SIGKILL)  # the driver and its workers, mid-sweep
    p.wait()
    done = set(_records(out))
    assert 2 <= len(done) < 8, done
    r = _sweep(out, *args)
    assert r.returncode == 0, r.stderr
    assert f"{8 - len(done)} task(s) run, {len(done)} found done" in r.stderr
    recs = _records(out)
    assert sorted(recs) == [f"s{s:06d}" for s in range(8)]
    for s in range(8):  # each task's record is the toy's value for its seed
        np.testing.assert_allclose(recs[f"s{s:06d}"]["metrics"]["mean"], _toy_mean(s), rtol=1e-6)
    (p,) = json.loads((out / "merged.json").read_text())["points"]
    assert p["seeds"] == list(range(8)) and p["metrics"]["mean"]["n"] == 8


def test_ray_executor_gives_the_local_merge(tmp_path):
    pytest.importorskip("ray", reason="Ray is the optional cluster extra (uv sync --extra cluster)")
    args = ["--seeds", "0:4", "--grid", "n=[16,64]", "--workers", "2"]
    assert _sweep(tmp_path / "local", *args).returncode == 0
    r = _sweep(tmp_path / "ray", *args, "--executor", "ray", timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    a, b = (json.loads((tmp_path / d / "merged.json").read_text()) for d in ("local", "ray"))
    assert a["n_done"] == b["n_done"] == 8 and a["points"] == b["points"]


def test_sweep_refusals_write_nothing(tmp_path, capsys):
    theirs = tmp_path / "theirs"
    theirs.mkdir()
    (theirs / "notes.txt").write_text("mine")
    cases = [
        ([str(theirs)], ["--seeds", "0:2"], "binjax did not write"),
        ([str(tmp_path / "a")], ["--seeds", "0:2", "--set", "nope=1"], "no field 'nope'"),
        ([str(tmp_path / "b")], ["--seeds", "0:2", "--executor", "local", "--address", "x:1"],
         "--address"),
        ([str(tmp_path / "c")], ["--seeds", "0:2", "--workers", "0"], "--workers 0"),
    ]  # fmt: skip
    for (out,), args, msg in cases:
        code, err = _sweep_here(capsys, out, *args)
        assert code == 2 and msg in err, (args, err)
    assert [p.name for p in theirs.iterdir()] == ["notes.txt"]
    assert not any((tmp_path / d).exists() for d in "abc")


def test_run_sweep_from_the_library(tmp_path):
    """The library call (what a notebook uses): QUICK's config, one worker."""
    sys.path.insert(0, str(HERE))
    try:
        merged = run_sweep(SweepSpec("sweep_toy", (0, 1, 2), quick=True), tmp_path / "lib",
                           workers=1, progress=False)  # fmt: skip
    finally:
        sys.path.remove(str(HERE))
    assert merged["ran"] == 3 and merged["failed"] == [] and merged["n_done"] == 3
    recs = _records(tmp_path / "lib")
    for s in range(3):
        np.testing.assert_allclose(recs[f"s{s:06d}"]["metrics"]["mean"], _toy_mean(s, n=64),
                                   rtol=1e-6)  # fmt: skip
