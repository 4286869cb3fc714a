"""``binjax.experiments.dualarm`` (paper 002) and its machinery.

The table statistics are checked against the paper's own Table 1 rows (their mean and std
with ddof 1 give the printed 0.81 / 0.70 and 1.19 / 0.44), the uncovered-object test
against scenes built by hand, the quick run's numbers against its own records (recomputed
here from the raw distances) and the claims the report states (``QUICK_CLAIMS``), which on
QUICK (key 0) are: offset-corrected mean |distance error| <= 1.5 mm per kind against the 1
mm laser and <= 0.5 mm against the true distance; for both pick-loop rows (the paper's
method, and binjax's locator with the depth-layer fallback) median normal error <= 2 deg,
>= 80 % of attempts succeed and >= 80 % of those that land on an object land on an
uncovered one; the binjax-calibrated baseline within 0.5 mm and T_base_cam0 within 2 mm of
the truth. Measured on QUICK (key 0): 1.22 / 0.62 mm (laser), 0.32 / 0.36 mm (truth);
paper's method 18 of 21 attempts (3 bins end with no candidate), binjax 28 of 29, both
0.38 deg and 100 % uncovered; baseline 0.07 mm, hand-eye 0.58 mm.
"""

import json

import jax
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.experiments import dualarm, write_report
from binjax.experiments.dualarm._runs import is_measured, table_statistics
from binjax.synth import dualarm_pile

REQUIRED = {
    "distance_error_mm_mean_cradle", "distance_error_mm_mean_adapter",
    "distance_error_mm_std_cradle", "distance_error_mm_std_adapter", "normal_error_deg_median",
    "pick_success_rate", "topmost_chosen_rate", "stereo_time_ms_per_pair",
}  # fmt: skip

TABLE1 = {  # paper 002, Table 1: (distance, measure) per object
    "cradle": [(807.2, 807.1), (828.4, 828.8), (837.2, 836.6), (829.6, 828.3), (810.4, 811.2),
               (827.1, 824.9), (812.2, 812.1), (810.8, 809.8)],
    "adapter": [(815.8, 814.5), (829.2, 827.7), (811.6, 813.4), (826.7, 827.5), (818.7, 820.3),
                (828.5, 827.6), (830.3, 830.8), (827.3, 826.2)],
}  # fmt: skip


def test_table_statistics_reproduce_the_papers_table1():
    errors = {k: [np.array([m - d for d, m in rows])] for k, rows in TABLE1.items()}
    st = table_statistics(errors, offset="none")
    assert round(st["cradle"]["mean"][0], 2) == pytest.approx(0.81, abs=0.006)
    assert round(st["cradle"]["std"][0], 2) == 0.70
    assert round(st["adapter"]["mean"][0], 2) == pytest.approx(1.19, abs=0.006)
    assert round(st["adapter"]["std"][0], 2) == 0.44
    # the offset reading: run 1's mean signed error is removed from every run
    shifted = {k: [e + 3.0, e - 1.0] for k, (e,) in errors.items()}
    st = table_statistics(shifted, offset="run1")
    for k, (e,) in errors.items():
        off = float(np.mean(e + 3.0))
        assert st[k]["offset_mm"] == pytest.approx(off)
        assert st[k]["mean"][1] == pytest.approx(np.abs(e - 1.0 - off).mean())


@pytest.fixture(scope="module")
def quick():
    return dualarm.run(dualarm.QUICK, key=jax.random.key(0))


@pytest.mark.slow
def test_quick_run_states_and_meets_its_claims(quick):
    res = quick
    assert REQUIRED <= set(res.metrics)
    assert res.metrics["distance_error_mm_mean_cradle"]["paper"] == 0.85
    assert res.metrics["distance_error_mm_mean_adapter"]["paper"] == 1.08
    hold = res.results["claims"]["hold"]
    assert hold and all(hold.values()), res.results["claims"]["text"]
    for text in res.results["claims"]["text"].values():
        assert text in res.markdown


@pytest.mark.slow
def test_metrics_follow_from_the_records(quick):
    """Every distance error recomputed from the raw records (measured, laser and true mm)."""
    res, cfg = quick, dualarm.QUICK
    rule = cfg.scale_rules[0]
    for kind in ("cradle", "adapter"):
        runs = [t for t in res.results["table_records"] if t["kind"] == kind]
        assert len(runs) == cfg.n_runs
        per_run_truth, per_run_laser = [], []
        for t in sorted(runs, key=lambda t: t["run"]):
            on = [r for r in t["records"][rule] if is_measured(r)]
            assert len(on) == cfg.per_run  # the first per_run objects measured
            per_run_truth.append(np.mean([abs(r["z_meas_mm"] - r["z_true_mm"]) for r in on]))
            per_run_laser.append(np.array([r["z_meas_mm"] - r["z_laser_mm"] for r in on]))
            # tops 807-837 mm away, the paper's distances (+- one object's tilt)
            assert all(790 < r["z_true_mm"] < 845 for r in on)
        off = per_run_laser[0].mean()
        laser = np.mean([np.abs(e - off).mean() for e in per_run_laser])
        m = res.metrics
        assert m[f"distance_error_mm_mean_{kind}"]["value"] == pytest.approx(laser, rel=1e-12)
        truth = m[f"distance_error_mm_mean_{kind}_truth"]["value"]
        assert truth == pytest.approx(np.mean(per_run_truth), rel=1e-12)
    att = [a for b in res.results["bins"] for a in b["attempts"]]
    rate = np.mean([a["outcome"] == "picked" for a in att])
    assert res.metrics["pick_success_rate"]["value"] == pytest.approx(rate)
    # a picked attempt has its height error within the bellows' 2 mm and a finite pose
    for a in att:
        if a["outcome"] == "picked":
            assert abs(a["dz_mm"]) <= 2.0 and np.all(np.isfinite(a["p_base"]))


@pytest.mark.slow
def test_report_writes_figures_and_the_recording(quick, tmp_path):
    write_report(tmp_path, [quick])
    for stem in ("located", "tables", "pick_loop"):
        assert (tmp_path / "figures" / f"dualarm-{stem}.png").stat().st_size > 1000
    assert (tmp_path / "dualarm-locate.rrd").stat().st_size > 10_000
    body = json.loads((tmp_path / "results.json").read_text())
    assert body["experiment"] == "dualarm" and REQUIRED <= set(body["metrics"])


@pytest.mark.slow
def test_uncovered_fraction_tells_a_free_object_from_a_covered_one():
    """A lone object: ~1 of its top face seen; the lower of two overlapping ones: < 0.9."""
    from binjax.experiments.dualarm import render
    from binjax.experiments.dualarm._cell import uncovered_fraction

    lone = dualarm_pile(jax.random.key(3), n_objects=1)
    stack = dualarm_pile(jax.random.key(5), n_objects=2, overlap=1.0)
    c = dualarm.true_cell()
    fr = render(jax.random.key(0), lone, c, light="ring")
    assert 0.95 <= uncovered_fraction(c, lone, fr, 0) <= 1.05
    fr = render(jax.random.key(0), stack, c, light="ring")
    z = np.asarray(stack.T_base_obj)[:, 2, 3]
    low, high = int(np.argmin(z)), int(np.argmax(z))
    assert uncovered_fraction(c, stack, fr, low) < 0.9
    assert uncovered_fraction(c, stack, fr, high) >= 0.9


def test_bad_config_is_one_error_before_any_work():
    import dataclasses

    bad = dataclasses.replace(dualarm.QUICK, n_runs=0, per_run=50, scale_rules=("step",))
    with pytest.raises(InputError, match="n_runs.*per_run.*scale_rules"):
        dualarm.run(bad, key=jax.random.key(0))


@pytest.mark.slow
def test_run_directory_exports_a_stereo_plane_bundle_that_serves_robot_sim(quick, tmp_path, capsys):
    """reproduce -> ``binjax export`` -> ``binjax serve`` -> ``binjax robot-sim`` on the run's
    rendered frames: the bundle self-tests on its golden pair (the JAX locator's pick within
    1e-6), every frame is handled once, the pose sent for the golden frame is the JAX
    locator's within 1e-6, and the simulator's verdicts are ``binjax.base.check_pick``
    (``judge_suction`` for tilted picks) on the poses as decoded from the wire."""
    import re
    import subprocess
    import sys

    from binjax.base import check_pick
    from binjax.cli import main
    from binjax.runtime import Picker, load_truth, pose_from_wire, read_bundle

    write_report(tmp_path / "rep", [quick])
    run_dir, bundle = tmp_path / "rep" / "dualarm", tmp_path / "bundle.zip"
    assert main(["export", "--from", str(run_dir), "--out", str(bundle)]) == 0
    b = read_bundle(bundle)
    assert b.kind == "stereo_plane" and b.safety["max_tilt_rad"] > 0
    st = Picker(b).self_test()
    assert st["ok"] and st["max_rel_err"] <= 1e-6, st
    frames = run_dir / "frames"
    proc = subprocess.Popen(
        [sys.executable, "-m", "binjax.cli", "serve", "--bundle", str(bundle), "--port", "0",
         "--images", str(frames), "--replay"],
        stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = proc.stderr.readline()
        m = re.search(r"listening on ([\d.]+):(\d+)", line)
        assert m, line
        capsys.readouterr()
        log = tmp_path / "sim.json"
        rc = main(["robot-sim", "--connect", f"{m[1]}:{m[2]}", "--bin-from", str(frames),
                   "--idle", "2", "--log", str(log)])  # fmt: skip
        assert rc == 0, capsys.readouterr()
    finally:
        proc.terminate()
        proc.wait(10)
    res = json.loads(log.read_text())
    truth = load_truth(frames)
    handled = [p["frame"] for p in res["picks"]] + [n["frame"] for n in res["no_picks"]]
    assert sorted(handled) == sorted(truth) and res["anomalies"] == []
    assert len(res["picks"]) >= 2
    for p in res["picks"]:
        ok, _ = check_pick(truth[p["frame"]], pose_from_wire(p["pose"], "mm_zyz_deg"))
        assert p["outcome"] == ("picked" if ok else "missed")
    # frame 0000 is the golden pair: the pose on the wire is the JAX locator's (run_files)
    want = json.loads((run_dir / "golden-locate.json").read_text())["T_base_tool"]
    if want is not None:
        [p0] = [p for p in res["picks"] if p["frame"] == "0000"]
        got = pose_from_wire(p0["pose"], "mm_zyz_deg")
        assert np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-3)) <= 1e-6
