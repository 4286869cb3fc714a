"""The numpy/OpenCV runtime: no JAX on import, camera maths vs binjax (JAX), picks vs truth."""

import json
import math
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax.camera import project, unproject
from binjax.cli import main as _main
from binjax.errors import InputError
from binjax.export import reference_pick, write_bundle
from binjax.export._demo import blank_golden, demo_setup, draw_pair
from binjax.io import read_cameramodel, write_cameramodel
from binjax.runtime import (
    Picker,
    check_envelope,
    get_pipeline,
    parse_cameramodel,
    read_bundle,
    unproject_to_depth_np,
)
from binjax.runtime._camera_np import CameraNP


def _np_camera(cam) -> CameraNP:
    return CameraNP(
        cam.lensmodel,
        np.asarray(cam.intrinsics, float),
        tuple(cam.imagersize),
        np.asarray(cam.rt_cam_ref, float),
    )


@pytest.fixture(scope="module")
def setup():
    return demo_setup()


def _bundle(tmp_path, setup, *, kind="blob_stereo", golden=None, name="b"):
    return read_bundle(
        write_bundle(
            tmp_path / name,
            cameras=setup["cameras"],
            mount="flange",
            transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
            pipeline={"kind": kind, "config": {"threshold": "otsu"}},
            safety=setup["safety"],
            golden=golden or blank_golden(setup["cameras"][0]),
        )
    )


def _random_points_base(rng, setup, n):
    lo, hi = np.asarray(setup["safety"]["box_min_m"]), np.asarray(setup["safety"]["box_max_m"])
    return rng.uniform(lo + [0.02, 0.02, 0.01], hi - [0.02, 0.02, 0.05], (n, 3))


def test_import_does_not_pull_jax():
    code = (
        "import sys, binjax.runtime, binjax.cli, binjax.runtime._robot_sim;"
        "bad = [m for m in sys.modules if m == 'jax' or m.startswith('jax.')];"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("k", [0, 1])
def test_unproject_to_depth_inverts_binjax_project(setup, k):
    cam = setup["cameras"][k]
    rng = np.random.default_rng(k)
    p = np.column_stack([rng.uniform(-0.25, 0.25, (200, 2)), rng.uniform(0.3, 0.6, 200)])
    q = np.asarray(project(jnp.asarray(p), jnp.asarray(cam.intrinsics), lensmodel=cam.lensmodel))
    got = unproject_to_depth_np(_np_camera(cam), q, p[:, 2])
    np.testing.assert_allclose(got, p, atol=1e-10)
    v, _ = unproject(jnp.asarray(q), jnp.asarray(cam.intrinsics), lensmodel=cam.lensmodel)
    v = np.asarray(v)
    np.testing.assert_allclose(got / got[:, 2:3], v / v[:, 2:3], atol=1e-10)


def test_cameramodel_reader_matches_binjax_io(tmp_path, setup):
    p = tmp_path / "c.cameramodel"
    write_cameramodel(p, setup["cameras"][1], note="x")
    ref = read_cameramodel(p)
    got = parse_cameramodel(p.read_text())
    assert got.lensmodel == ref.lensmodel and got.imagersize == tuple(ref.imagersize)
    np.testing.assert_array_equal(got.intrinsics, np.asarray(ref.intrinsics))
    np.testing.assert_array_equal(got.rt_cam_ref, np.asarray(ref.rt_cam_ref))
    with pytest.raises(InputError, match="not an mrcal"):
        parse_cameramodel("__import__('os').system('touch /tmp/binjax-pwned')")
    with pytest.raises(InputError, match="lensmodel"):
        parse_cameramodel("{'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC'}")


_project = jax.jit(project, static_argnames=("lensmodel",))


def _truth_locate(setup, p_base, angle=0.3):
    """The pipeline double: camera-0 pixel of p_base (JAX projection) and its depth."""
    cam = setup["cameras"][0]
    T = np.linalg.inv(setup["T_base_cam0"])
    p0 = T[:3, :3] @ p_base + T[:3, 3]
    q = np.asarray(_project(jnp.asarray(p0), jnp.asarray(cam.intrinsics), lensmodel=cam.lensmodel))
    return {
        "found": True,
        "reason": None,
        "centroid_px": q.tolist(),
        "z_m": float(p0[2]),
        "blob_area_px": 400,
        "n_blobs": 3,
        "angle_rad": angle,
        "features": [],
    }


def test_pick_recovers_the_true_point_and_points_down(tmp_path, setup):
    b = _bundle(tmp_path, setup)
    rng = np.random.default_rng(0)
    for p in _random_points_base(rng, setup, 50):
        loc = _truth_locate(setup, p, angle=rng.uniform(-np.pi, np.pi))
        pk = Picker(b, locate=lambda *a, loc=loc, **k: loc).pick(
            np.zeros((480, 640), np.uint8),
            np.zeros((480, 640), np.uint8),
            capture_time=time.time(),
        )
        assert pk["ok"], pk["reason"]
        T = np.asarray(pk["T_base_tool"])
        np.testing.assert_allclose(T[:3, 3], p, atol=1e-9)
        np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
        assert -np.pi / 2 < pk["yaw_rad"] <= np.pi / 2
        assert pk["objects_remaining"] == 2


def test_yaw_follows_the_blob_axis(tmp_path, setup):
    # camera 0 looks straight down with image x along base -y and image y along base -x
    b = _bundle(tmp_path, setup)
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.0, 0.0, -0.4]
    for angle, yaw in ((0.0, np.pi / 2), (np.pi / 2, 0.0), (np.pi / 4, np.pi / 4)):
        pk = Picker(b).pick_from_location(_truth_locate(setup, p, angle))
        assert abs(((pk["yaw_rad"] - yaw) + np.pi / 2) % np.pi - np.pi / 2) < 2e-3, (angle, pk)


def test_parity_with_the_jax_reference_on_100_scenes(tmp_path, setup):
    rng = np.random.default_rng(1)
    pts = _random_points_base(rng, setup, 101)
    loc = _truth_locate(setup, pts[0])
    L, R = draw_pair(setup, pts[0])
    b = _bundle(
        tmp_path,
        setup,
        golden={
            "left": L,
            "right": R,
            "locate": get_pipeline("blob_stereo")(
                L,
                R,
                config={"threshold": "otsu"},
                weights={},
                cameras=[_np_camera(c) for c in setup["cameras"]],
            ),
        },
    )
    picker = Picker(b)
    st = picker.self_test()
    assert st["ok"], st
    worst = 0.0
    for p in pts[1:]:
        loc = _truth_locate(setup, p, angle=rng.uniform(-3, 3))
        got = np.asarray(picker.pick_from_location(loc)["T_base_tool"])
        want = np.asarray(
            reference_pick(loc, setup["cameras"][0], setup["T_base_cam0"])["T_base_tool"]
        )
        worst = max(worst, float(np.max(np.abs(got - want) / np.maximum(np.abs(want), 1e-3))))
    assert worst <= 1e-6, worst


def test_blob_stereo_on_drawn_pairs(tmp_path, setup):
    b = _bundle(tmp_path, setup)
    picker = Picker(b)
    rng = np.random.default_rng(2)
    err = []
    for p in _random_points_base(rng, setup, 20):
        L, R = draw_pair(setup, p)
        pk = picker.pick(L, R, capture_time=time.time())
        assert pk["ok"], pk["reason"]
        err.append(np.linalg.norm(np.asarray(pk["p_base_m"]) - p))
    # the blob centroid is not the disk centre's image exactly (perspective, distortion, AA)
    assert np.mean(np.asarray(err) < 0.002) >= 0.95, err


def test_safety_envelope_nan_and_age(tmp_path, setup):
    b = _bundle(tmp_path, setup)
    inside = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.0, 0.0, -0.4]
    dark = np.zeros((480, 640), np.uint8)
    cases = {
        "outside_envelope: x": inside + [0.2, 0, 0],
        "outside_envelope: z": inside - [0, 0, 0.1],
    }
    for why, p in cases.items():
        loc = _truth_locate(setup, p)
        pk = Picker(b, locate=lambda *a, loc=loc, **k: loc).pick(
            dark, dark, capture_time=time.time()
        )
        assert not pk["ok"] and pk["reason"].startswith(why), pk["reason"]
    loc = {**_truth_locate(setup, inside), "z_m": float("nan")}
    pk = Picker(b, locate=lambda *a, **k: loc).pick(dark, dark, capture_time=time.time())
    assert not pk["ok"] and pk["reason"].startswith("nan")
    loc = _truth_locate(setup, inside)
    old = Picker(b, locate=lambda *a, **k: loc).pick(dark, dark, capture_time=time.time() - 5)
    assert not old["ok"] and old["reason"].startswith("stale_image"), old["reason"]
    T = np.eye(4)
    T[:3, 3] = inside
    assert check_envelope(T, b.box_min_m, b.box_max_m, approach_height_m=0.1).startswith("tilted")
    nf = Picker(b).pick(dark, dark, capture_time=time.time())
    assert not nf["ok"] and nf["reason"].startswith("not_found")


def test_bad_input(tmp_path, setup):
    b = _bundle(tmp_path, setup)
    with pytest.raises(InputError, match="differ in size"):
        Picker(b).pick(np.zeros((48, 64), np.uint8), np.zeros((48, 60), np.uint8), capture_time=0)
    with pytest.raises(InputError, match="uint8"):
        Picker(b).pick(np.zeros((48, 64)), np.zeros((48, 64)), capture_time=0)
    with pytest.raises(InputError, match="not known"):
        Picker(_bundle(tmp_path, setup, kind="stereo_sift", name="c"))


def test_hema_kind_calls_hema_locate_np(monkeypatch, tmp_path, setup):
    import types

    seen = {}

    def fake(left, right, *, config, weights):
        seen["args"] = (left.shape, config, weights)
        return {"found": False, "reason": "no object above the threshold"}

    monkeypatch.setitem(
        sys.modules, "binjax.runtime._hema_np", types.SimpleNamespace(hema_locate_np=fake)
    )
    b = _bundle(tmp_path, setup, kind="hema")
    pk = Picker(b).pick(
        np.zeros((480, 640), np.uint8), np.zeros((480, 640), np.uint8), capture_time=time.time()
    )
    assert seen["args"][1] == {"threshold": "otsu"}
    assert not pk["ok"] and "no object above the threshold" in pk["reason"]


def test_cli_pick(tmp_path, setup, capsys):
    import cv2

    _bundle(tmp_path, setup)
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.01, 0.0, -0.42]
    L, R = draw_pair(setup, p)
    cv2.imwrite(str(tmp_path / "l.png"), L)
    cv2.imwrite(str(tmp_path / "r.png"), R)
    rc = _main(
        [
            "pick",
            "--bundle",
            str(tmp_path / "b"),
            "--left",
            str(tmp_path / "l.png"),
            "--right",
            str(tmp_path / "r.png"),
            "--pose-format",
            "m_rotvec",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["ok"] and out["pose_format"] == "m_rotvec"
    assert np.linalg.norm(np.asarray(out["pose"][:3]) - p) < 0.002
    assert abs(np.linalg.norm(out["pose"][3:]) - math.pi) < 1e-9  # tool z down: angle pi
    rc = _main(["pick", "--bundle", str(tmp_path / "nope"), "--left", "a", "--right", "b"])
    assert rc == 2 and "binjax: error:" in capsys.readouterr().err


def test_cli_pick_send(tmp_path, setup, capsys):
    import socket
    import threading

    import cv2

    _bundle(tmp_path, setup)
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.0, 0.01, -0.4]
    L, R = draw_pair(setup, p)
    cv2.imwrite(str(tmp_path / "l.png"), L)
    cv2.imwrite(str(tmp_path / "r.png"), R)
    lst = socket.create_server(("127.0.0.1", 0))
    got = []

    def robot():
        c, _ = lst.accept()
        got.append(c.makefile("rb").readline())
        c.close()

    t = threading.Thread(target=robot)
    t.start()
    args = [
        "pick",
        "--bundle",
        str(tmp_path / "b"),
        "--left",
        str(tmp_path / "l.png"),
        "--right",
        str(tmp_path / "r.png"),
        "--capture-time",
        str(time.time()),
    ]
    rc = _main([*args, "--send", f"127.0.0.1:{lst.getsockname()[1]}"])
    t.join(5)
    lst.close()
    assert rc == 0
    msg = json.loads(got[0])
    assert msg["type"] == "PICK" and msg["v"] == 1 and msg["pose_format"] == "mm_zyz_deg"
    np.testing.assert_allclose(np.asarray(msg["pose"][:3]) / 1000, p, atol=0.002)
    # a stale image is printed with its reason and not sent (nobody listens here)
    rc = _main([*args[:-1], str(time.time() - 10), "--send", "127.0.0.1:9"])
    assert rc == 1 and "stale_image" in capsys.readouterr().err


@pytest.mark.slow
def test_hema_parity_with_the_jax_pipeline_golden_and_100_bins(tmp_path, setup):
    depth = pytest.importorskip("binjax.depth")
    from binjax.base import PRESETS

    w = depth.params_to_weights(depth.init_mlp(jax.random.key(0), n_hidden=5))
    w = {k: np.asarray(v) for k, v in w.items()}
    cfg = dict(PRESETS["cobra"])
    rng = np.random.default_rng(5)
    pts = _random_points_base(rng, setup, 101)
    pairs = [draw_pair(setup, p, background=50, noise_seed=i) for i, p in enumerate(pts)]
    L, R = pairs[0]
    golden = {"left": L, "right": R, "locate": depth.hema_locate(L, R, config=cfg, weights=w)}
    b = read_bundle(
        write_bundle(
            tmp_path / "hema.zip",
            cameras=setup["cameras"],
            mount="flange",
            transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
            pipeline={"kind": "hema", "config": cfg},
            safety=setup["safety"],
            weights=w,
            golden=golden,
        )
    )
    picker = Picker(b)
    st = picker.self_test()
    assert st["ok"], st  # the golden pair: runtime == JAX within 1e-6 relative
    worst, found = 0.0, 0
    for L, R in pairs[1:]:
        loc = depth.hema_locate(L, R, config=cfg, weights=w)
        want = reference_pick(loc, setup["cameras"][0], setup["T_base_cam0"])["T_base_tool"]
        got = picker.pick(L, R, capture_time=time.time())
        assert (want is None) == (got["T_base_tool"] is None), got["reason"]
        if want is not None:
            found += 1
            a, c = np.asarray(got["T_base_tool"]), np.asarray(want)
            worst = max(worst, float(np.max(np.abs(a - c) / np.maximum(np.abs(c), 1e-3))))
    assert found >= 90, found
    assert worst <= 1e-6, worst


def _linear_sigma_map(setup, s0_mm, slope_mm2_per_m):
    """A sigma map whose variance (every axis) is linear in x: s0^2 + slope (x - lo_x) mm^2,
    so its trilinear interpolation is exact anywhere and sqrt of it is the pick's sigma."""
    lo = np.asarray(setup["safety"]["box_min_m"]) - 0.01
    hi = np.asarray(setup["safety"]["box_max_m"]) + 0.01
    xs = np.linspace(lo[0], hi[0], 5)
    var = 1e-6 * (s0_mm**2 + slope_mm2_per_m * (xs - lo[0]))  # m^2
    cov = np.zeros((5, 3, 2, 3, 3))
    cov[..., 0, 0] = cov[..., 1, 1] = cov[..., 2, 2] = var[:, None, None]
    return {"lo": lo, "hi": hi, "cov": cov}, xs, var


def test_the_sigma_map_refuses_uncertain_picks(tmp_path, setup):
    unc, xs, var = _linear_sigma_map(setup, 0.5, 12.0)
    safety = {**setup["safety"], "max_sigma_mm": 1.5}
    b = read_bundle(write_bundle(
        tmp_path / "u", cameras=setup["cameras"], mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "blob_stereo", "config": {}}, safety=safety,
        golden=blank_golden(setup["cameras"][0]), uncertainty=unc,
    ))  # fmt: skip
    assert b.manifest["uncertainty"] == "uncertainty.npz" and b.uncertainty is not None
    rng = np.random.default_rng(5)
    n_refused = 0
    for p in _random_points_base(rng, setup, 40):
        loc = _truth_locate(setup, p)
        pk = Picker(b, locate=lambda *a, loc=loc, **k: loc).pick(
            np.zeros((480, 640), np.uint8), np.zeros((480, 640), np.uint8),
            capture_time=time.time(),
        )  # fmt: skip
        want = 1e3 * np.sqrt(np.interp(p[0], xs, var))  # the variance is piecewise linear
        assert pk["sigma_mm"] == pytest.approx(want, rel=1e-9)
        assert pk["ok"] == (want <= 1.5), pk["reason"]
        if not pk["ok"]:
            n_refused += 1
            assert pk["reason"].startswith("uncertain:") and "max_sigma_mm" in pk["reason"]
    assert 0 < n_refused < 40  # both sides of the tolerance were drawn


def test_a_sigma_map_needs_a_tolerance_and_the_whole_box(tmp_path, setup):
    unc, _, _ = _linear_sigma_map(setup, 0.5, 0.0)
    kw = dict(
        cameras=setup["cameras"], mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "blob_stereo", "config": {}},
        golden=blank_golden(setup["cameras"][0]),
    )  # fmt: skip
    with pytest.raises(InputError, match="max_sigma_mm"):
        write_bundle(tmp_path / "a", safety=setup["safety"], uncertainty=unc, **kw)
    small = {**unc, "hi": unc["hi"] - [0.05, 0.0, 0.0]}
    with pytest.raises(InputError, match="binjax joint --box"):
        write_bundle(tmp_path / "b", safety={**setup["safety"], "max_sigma_mm": 1.0},
                     uncertainty=small, **kw)  # fmt: skip
    bad = {**unc, "cov": -unc["cov"]}
    with pytest.raises(InputError, match="negative variance"):
        write_bundle(tmp_path / "c", safety={**setup["safety"], "max_sigma_mm": 1.0},
                     uncertainty=bad, **kw)  # fmt: skip
    assert not any((tmp_path / n).exists() for n in "abc")
