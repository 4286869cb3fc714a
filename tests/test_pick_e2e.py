"""End to end on loopback: reproduce hema-cobra --quick -> export -> serve -> robot-sim.

100 rendered bins (``binjax synth bin``, the experiment's blocks, image scale and view
height) are served by ``binjax serve`` from the exported bundle to ``binjax robot-sim``.
Checked: every frame is handled exactly once (no pick lost or duplicated), every pick on
the wire equals the JAX pipeline's (``binjax.depth.hema_locate`` + ``reference_pick``)
within 1e-6 relative, and the simulator's verdicts are the experiment's success rule
(``binjax.runtime.judge_pick``) applied to the JAX picks.
"""

import json

import cv2
import numpy as np
import pytest
from helpers import serve_and_simulate

from binjax.cli import main
from binjax.experiments import hema_cobra

N_BINS = 100


@pytest.mark.slow
@pytest.mark.xdist_group("hema-cobra")  # reads the hema claims test's quick run
def test_reproduce_export_serve_robot_sim_100_bins(tmp_path, reproduce_quick):
    from binjax.depth import hema_locate
    from binjax.export import reference_pick
    from binjax.io import read_cameramodel
    from binjax.runtime import judge_pick, pose_from_wire, read_bundle

    bundle, bins = tmp_path / "bundle", tmp_path / "bins"
    reports = reproduce_quick("hema-cobra")  # binjax reproduce hema-cobra --quick, once a session
    run_dir = reports / "hema-cobra"
    assert (run_dir / "export.json").is_file()
    assert main(["export", "--from", str(run_dir), "--out", str(bundle)]) == 0
    cfg = hema_cobra.QUICK
    sides = [str(1e3 * lo) for lo, _ in cfg.block_size_m]
    assert main([
        "synth", "bin", "--objects", str(cfg.n_objects), "--n", str(N_BINS), "--seed", "7",
        "--scale", str(cfg.image_scale), "--height", str(cfg.pick_height_m),
        "--block-size", *sides, "--out", str(bins),
    ]) == 0  # fmt: skip

    log = tmp_path / "sim.json"
    sim = serve_and_simulate(bundle, bins, ["--bin-from", bins, "--idle", "5", "--log", log])
    assert sim.returncode == 0, sim.stderr
    res = json.loads(log.read_text())
    picks = res["picks"]
    frames = [p["frame"] for p in picks] + [n["frame"] for n in res.get("no_picks", [])]
    assert sorted(frames) == [f"{i:04d}" for i in range(N_BINS)], "a frame lost or repeated"
    assert len({p["pick_id"] for p in picks}) == len(picks)

    b = read_bundle(bundle)
    cam0 = read_cameramodel(bins / "camera-0.cameramodel")
    truth = json.loads((bins / "truth.json").read_text())["frames"]
    T_base_cam0 = b.transforms["T_base_cam0"]
    verdicts_sim, verdicts_rule = [], []
    for p in picks:
        i = int(p["frame"])
        left = cv2.imread(str(bins / f"{i:04d}-left.png"), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(bins / f"{i:04d}-right.png"), cv2.IMREAD_GRAYSCALE)
        loc = hema_locate(left, right, config=b.config, weights=b.weights)
        ref = np.asarray(reference_pick(loc, cam0, T_base_cam0)["T_base_tool"])
        T = pose_from_wire(p["pose"], "mm_zyz_deg")
        np.testing.assert_allclose(T[:3, 3], ref[:3, 3], rtol=1e-6)
        np.testing.assert_allclose(T[:3, :3], ref[:3, :3], atol=1e-6)
        objs = truth[i]["objects"]
        outcome, _, _ = judge_pick(
            np.stack([o["T_base_obj"] for o in objs]),
            np.stack([o["size_m"] for o in objs]),
            ref[:3, 3],
        )
        verdicts_rule.append(outcome == "picked")
        verdicts_sim.append(p["outcome"] == "picked")
    assert verdicts_sim == verdicts_rule
    assert res["duplicates"] == [] and res["anomalies"] == []
    # the paper pipeline finds a blob in only some frames (see the hema-cobra report); the
    # parity checks above need enough picks not to be vacuous
    assert len(picks) >= 10, f"only {len(picks)} of {N_BINS} frames gave a pick"
