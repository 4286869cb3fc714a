"""``binjax joint`` on a rendered capture (fixed pair, eye-to-hand) with touch-offs made from
the renderer's truth: the hand-eye against truth.json's, the sigma map into the bundle, and
bad input (millimetres, another frame, missing bin poses) refused with nothing written."""

import json

import jax.numpy as jnp
import numpy as np
import pytest

from binjax.camera import project
from binjax.cli import main
from binjax.errors import InputError
from binjax.io import read_cameramodel
from binjax.joint import TOUCH_COLUMNS, read_touch_offs
from binjax.lie import T_from_rt
from binjax.runtime import read_bundle

CHESS = "chessboard_9x6_25mm"
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("capture-fixed800")]


def _touch_offs(syn, n=6, seed=0, *, frame="base", scale=1.0):
    """n points seen by both true cameras 0.72-0.85 m away: their base-frame position (0.2 mm
    noise) and true pixels (0.2 px noise); ``frame="cam0"`` writes them in camera 0's frame
    (the wrong frame), ``scale=1000`` in millimetres."""
    truth = json.loads((syn / "truth.json").read_text())
    T_base_cam0 = np.asarray(truth["T_base_cam0"])
    cams = [read_cameramodel(syn / f"camera-{k}.cameramodel") for k in range(2)]
    rng = np.random.default_rng(seed)
    p0 = np.column_stack([rng.uniform(-0.3, 0.3, 300), rng.uniform(-0.2, 0.2, 300),
                          rng.uniform(0.72, 0.85, 300)])  # fmt: skip
    u = []
    for c in cams:
        T = np.asarray(T_from_rt(jnp.asarray(c.rt_cam_ref)))
        u.append(np.asarray(project(jnp.asarray(p0 @ T[:3, :3].T + T[:3, 3]), c.intrinsics,
                                    lensmodel=c.lensmodel)))  # fmt: skip
    w, h = cams[0].imagersize
    inside = [(x[:, 0] > 20) & (x[:, 0] < w - 20) & (x[:, 1] > 20) & (x[:, 1] < h - 20) for x in u]
    idx = np.flatnonzero(inside[0] & inside[1])[:n]
    X = p0[idx] @ T_base_cam0[:3, :3].T + T_base_cam0[:3, 3]
    X_meas = X + rng.normal(0, 2e-4, X.shape)
    if frame == "cam0":
        X_meas = p0[idx] + rng.normal(0, 2e-4, X.shape)
    rows = [",".join(TOUCH_COLUMNS)]
    for i, k in enumerate(idx):
        px = [u[c][k] + rng.normal(0, 0.2, 2) for c in range(2)]
        rows.append(",".join(f"{v:.6f}" for v in [*(scale * X_meas[i]), *px[0], *px[1]]))
        rows[-1] = "7," + rows[-1]
    return "\n".join(rows) + "\n", X


def test_joint_fits_the_hand_eye_and_maps_the_pick_sigma(tmp_path, synth_capture, capsys):
    syn = synth_capture("fixed800")
    csv_text, X = _touch_offs(syn)
    touch = tmp_path / "touch.csv"
    touch.write_text(csv_text)
    t = read_touch_offs(touch)
    assert t["bin"].tolist() == [7] * 6 and t["seen"].all()
    lo, hi = X.min(axis=0) - 0.02, X.max(axis=0) + 0.02
    out = tmp_path / "joint"
    argv = ["joint", "--target", CHESS, "--captures", str(syn), "--touch", str(touch),
            "--mode", "eye-to-hand", "--pose-sigma", "0.002", "0.02", "--sigma-px", "0.05",
            "--box", *map(str, [*lo, *hi]), "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads((out / "report.json").read_text())
    truth = json.loads((syn / "truth.json").read_text())
    H, H_true = np.asarray(rep["T_base_cam0"]), np.asarray(truth["T_base_cam0"])
    err_mm = 1e3 * np.abs(H[:3, 3] - H_true[:3, 3])
    sig_mm = np.asarray(rep["sigma"]["hand_eye_translation_mm"])
    assert np.all(err_mm < 3 * sig_mm + 0.05), (err_mm, sig_mm)
    assert np.linalg.norm(err_mm) < 2.0, err_mm
    assert {p.name for p in out.iterdir()} == {
        ".binjax-output",
        "camera-0.cameramodel",
        "camera-1.cameramodel",
        "report.json",
        "covariance.npz",
        "uncertainty.npz",
    }
    assert 0 < rep["pick_sigma_mm"]["min"] <= rep["pick_sigma_mm"]["max"]
    # the bundle carries the map; without the gripper's tolerance export refuses
    safety = [*map(str, [*(lo + 0.005), *(hi - 0.005)])]
    exp = ["export", "--from", str(out), "--pipeline", "blob_stereo", "--box", *safety,
           "--golden", str(syn / "0000-left.png"), str(syn / "0000-right.png")]  # fmt: skip
    capsys.readouterr()
    assert main([*exp, "--out", str(tmp_path / "b0.zip")]) == 2
    assert "--max-sigma-mm" in capsys.readouterr().err
    assert not (tmp_path / "b0.zip").exists()
    assert main([*exp, "--max-sigma-mm", "2.0", "--out", str(tmp_path / "b.zip")]) == 0
    b = read_bundle(tmp_path / "b.zip")
    assert b.safety["max_sigma_mm"] == 2.0 and b.uncertainty["cov"].shape == (9, 9, 3, 3, 3)
    capsys.readouterr()


@pytest.mark.parametrize(
    "kind, match",
    [("mm", "millimetres"), ("cam0", "base frame"), ("eye-in-hand", "--bins")],
)
def test_bad_touch_offs_are_refused_with_nothing_written(
    tmp_path, synth_capture, capsys, kind, match
):
    syn = synth_capture("fixed800")
    csv_text, _ = _touch_offs(syn, frame="cam0" if kind == "cam0" else "base",
                              scale=1000.0 if kind == "mm" else 1.0)  # fmt: skip
    touch = tmp_path / "touch.csv"
    touch.write_text(csv_text)
    out = tmp_path / "joint"
    mode = "eye-in-hand" if kind == "eye-in-hand" else "eye-to-hand"
    rc = main(["joint", "--target", CHESS, "--captures", str(syn), "--touch", str(touch),
               "--mode", mode, "--pose-sigma", "0.002", "0.02", "--out", str(out)])  # fmt: skip
    assert rc == 2 and match in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


def test_a_bad_touch_off_file_is_named(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("bin,x,y,z\n0,1,2,3\n")
    with pytest.raises(InputError, match="first line must be"):
        read_touch_offs(p)
    p.write_text(",".join(TOUCH_COLUMNS) + "\n0,0.1,0.2,abc,1,2,3,4\n")
    with pytest.raises(InputError, match=r"t.csv:2: not a number"):
        read_touch_offs(p)
    p.write_text(",".join(TOUCH_COLUMNS) + "\n0,0.1,0.2,0.3,1,2,,\n")
    t = read_touch_offs(p)
    assert t["seen"].tolist() == [[1.0], [0.0]]
