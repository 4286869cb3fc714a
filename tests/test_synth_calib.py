"""Synthetic calibration captures: rendering accuracy, feature truth, the render -> detect ->
calibrate loop, hand-eye through the synthetic world, determinism and bad input."""

import argparse
import dataclasses
import json
import math
from pathlib import Path

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from binjax import cli
from binjax.camera import CameraModel, project
from binjax.cli._synth_calib import add_synth_calib_parser
from binjax.detect import detect
from binjax.errors import InputError
from binjax.io import read_cameramodel
from binjax.synth import TARGET_SENSOR, Light, Sensor
from binjax.synth._capture import synth_calib_capture
from binjax.synth._rigs import rig
from binjax.synth._robots import calibration_trajectory
from binjax.synth._targets3d import (
    BLACK_ALBEDO,
    WHITE_ALBEDO,
    pixel_rays,
    render_albedo,
    shade,
    target_surface,
)
from binjax.targets import load_target, render_image

CHESS = "chessboard_9x6_25mm"
NO_NOISE = Light(noise=False)


def _parse(argv):
    p = argparse.ArgumentParser(prog="binjax synth")
    add_synth_calib_parser(p.add_subparsers(dest="command", required=True))
    return p.parse_args(argv)


def _synth(argv) -> int:
    args = _parse(argv)
    return args.func(args)


# ------------------------------------------------------------------ rendering


def test_pixel_rays_reproject_to_their_sub_pixel_positions():
    """Rays are interpolated from an exactly unprojected lattice: project() gives back the
    sub-pixel positions to 3e-3 px for a strongly distorted lens (k1 = -0.25 at f = 130 px),
    grouped per pixel in row-major sub-pixel order."""
    cam = CameraModel(
        "opencv5", [130.0, 131.0, 80.3, 59.6, -0.25, 0.08, 1e-3, -1e-3, 0.0], (160, 120)
    )
    s = 3
    rays = np.asarray(pixel_rays(cam, supersample=s), dtype=np.float64)
    off = (np.arange(s) + 0.5) / s - 0.5
    oy, ox = np.meshgrid(off, off, indexing="ij")
    ys, xs = np.meshgrid(np.arange(120), np.arange(160), indexing="ij")
    q_want = np.stack(
        [xs[..., None] + ox.ravel(), ys[..., None] + oy.ravel()], axis=-1
    )  # (H, W, S, 2)
    q = np.asarray(project(jnp.asarray(rays), cam.intrinsics, lensmodel="opencv5"))
    assert np.abs(q - q_want).max() < 3e-3
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=1e-6)


@pytest.mark.parametrize("name", [CHESS, "charuco_7x5_30mm", "circles_7x6_30mm"])
def test_fronto_parallel_render_matches_exact_area_coverage(name):
    """A pinhole camera square-on to the target sees the page at f / Z pixels per metre: its
    image must equal the page rasterised at that scale with exact area coverage
    (binjax.targets.render_image), up to the 4x4 sub-pixel sampling of a fine texture."""
    t = load_target(name)
    surf = target_surface(t)
    f, Z = 800.0, 0.5
    ppm = f / Z
    ref, _ = render_image(t, dpi=ppm * 0.0254, margin_m=max(0.01, t.spacing_m))
    H, W = ref.shape
    cx, cy = W / 2 - 0.5, H / 2 - 0.5
    cam = CameraModel("pinhole", [f, f, cx, cy], (W, H))
    # Page corner (target frame -off) on pixel edge (-0.5, -0.5).
    page_w, page_h = np.asarray(surf.extent[0])
    off = -np.asarray(surf.origin[0, :2], dtype=np.float64)
    T = np.eye(4)
    T[:3, 3] = [(-0.5 - cx) * Z / f + off[0], (-0.5 - cy) * Z / f + off[1], Z]
    a = np.asarray(render_albedo(surf, pixel_rays(cam), T), dtype=np.float64)
    cover = (a - BLACK_ALBEDO) / (WHITE_ALBEDO - BLACK_ALBEDO)
    want = ref / 255.0
    inner = (slice(2, H - 2), slice(2, W - 2))  # the page's own last pixel may be partial
    d = cover[inner] - want[inner]
    # Per pixel: sampling error only at edges; on average (edge position): tiny.
    assert np.abs(d).max() < 0.15
    assert np.abs(d.mean()) < 5e-4
    # Edge positions: in a pixel row (column) along a horizontal (vertical) edge, the mean
    # coverage difference is the edge's shift in px: every edge within 0.03 px of exact.
    assert np.abs(d.mean(axis=1)).max() < 0.03 and np.abs(d.mean(axis=0)).max() < 0.03


def test_shade_noise_model_and_determinism():
    """Flat albedo: the image mean follows the light model, the variance shot + read noise
    (+ 1/12 quantisation), and the same key gives the same image."""
    light = Light(flat_gradient=0.0)
    sensor = dataclasses.replace(
        TARGET_SENSOR, blur_sigma_px=0.0, full_well_e=10.0 * 255, read_noise_e=20.0
    )  # 10 e-/DN, 2 DN read noise
    assert sensor.e_per_dn == 10.0 and sensor.read_noise_dn == 2.0
    albedo = jnp.full((200, 200), 0.5, jnp.float32)
    img = np.asarray(shade(jax.random.key(0), albedo, light=light, sensor=sensor), np.float64)
    mean = sensor.dark_dn + light.flat_level_dn * 0.5
    var = mean / sensor.e_per_dn + sensor.read_noise_dn**2 + 1 / 12
    assert abs(img.mean() - mean) < 0.05
    assert abs(img.var() / var - 1) < 0.03  # 40000 samples: SE of the variance ~0.7 %
    again = np.asarray(shade(jax.random.key(0), albedo, light=light, sensor=sensor))
    np.testing.assert_array_equal(img, again)
    other = shade(jax.random.key(1), albedo, light=light, sensor=sensor)
    assert not np.array_equal(img, np.asarray(other))


def test_render_vmaps_over_views():
    cam = CameraModel("opencv5", [100.0, 100.0, 39.5, 29.5, -0.1, 0.02, 0, 0, 0], (80, 60))
    surf = target_surface(CHESS)
    rays = pixel_rays(cam, supersample=2)
    traj = calibration_trajectory(jax.random.key(0), rig("stereo70"), CHESS, n=3)
    many = jax.vmap(render_albedo, in_axes=(None, None, 0))(surf, rays, traj.T_cam0_target)
    for v in range(3):
        one = render_albedo(surf, rays, traj.T_cam0_target[v])
        np.testing.assert_allclose(many[v], one, atol=1e-4)  # float32, fused differently


def test_one_light_for_targets_and_bins():
    """``binjax.synth.Light`` (the bin renderer's light) is the light of a calibration capture
    too: its default reproduces the default capture byte for byte, a preset name works, a
    brighter light (more gain) gives a brighter target image and a brighter bin, more power a
    brighter bin, and ``noise=False`` turns the sensor noise off in both renderers."""
    from binjax.synth import random_pile, render_stereo, scale_rig

    key = jax.random.key(11)
    kw = dict(n=1, supersample=1)

    def calib(light=None):
        extra = {} if light is None else {"light": light}
        return synth_calib_capture(key, CHESS, **kw, **extra).images.astype(np.float64)

    base = calib()
    np.testing.assert_array_equal(calib(Light()), base)
    np.testing.assert_array_equal(calib("default"), base)
    bright = calib(Light(gain=1.25))
    assert bright.mean() > base.mean() * 1.15  # 25 % more light: mean 88 -> 109 DN
    loud = dataclasses.replace(TARGET_SENSOR, read_noise_e=2000.0)  # 100 DN read noise
    quiet = synth_calib_capture(key, CHESS, **kw, light=Light(noise=False), sensor=loud).images
    assert 0.5 < np.std(quiet - base) < 5  # base's own noise (~1-3 DN), not the 100 DN
    np.testing.assert_array_equal(quiet, calib(Light(noise=False)))
    with pytest.raises(InputError, match="unknown light"):
        synth_calib_capture(key, CHESS, n=1, light="no_such_light")

    r = scale_rig(rig("stereo70"), 0.25)
    scene = random_pile(jax.random.key(2), n_objects=4)

    def bin_image(light, k=0):
        f = render_stereo(jax.random.key(k), scene, r, light=light)
        return np.asarray(f.images, dtype=np.float64)

    default = bin_image(Light())
    np.testing.assert_array_equal(default, bin_image("default"))
    assert bin_image(Light(gain=1.25)).mean() > default.mean() * 1.15
    assert bin_image(Light(power=0.06)).mean() > default.mean() * 1.15
    np.testing.assert_array_equal(
        bin_image(Light(noise=False), 0), bin_image(Light(noise=False), 1)
    )
    assert not np.array_equal(bin_image(Light(), 0), bin_image(Light(), 1))


def test_sensor_rejects_an_unknown_sampler():
    with pytest.raises(InputError, match="sampler"):
        Sensor(sampler="poisson")


# ------------------------------------------------------------------ feature truth


@pytest.mark.parametrize("name, rms_max", [(CHESS, 0.05), ("charuco_7x5_30mm", 0.08)])
def test_detected_corners_agree_with_truth_pixels(name, rms_max):
    """Noise off: OpenCV's corners vs the projected object points (truth.json's q). The mean
    (bias) over all corners < 0.01 px per axis; RMS < 0.05 px (chessboard) / 0.08 px
    (ChArUco, whose corner refinement is coarser). A biased anti-aliasing (e.g. a half-pixel
    shift or point sampling) shows up here as a bias of 0.1-0.5 px."""
    cap = synth_calib_capture(jax.random.key(3), name, n=5, light=NO_NOISE)
    t = load_target(name)
    errs = []
    for v in range(5):
        for k in range(2):
            det = detect(cap.images[v, k], t)
            assert det.ok, det.reason
            assert cap.visible[v, k, det.ids].all()
            errs.append(det.q - cap.q[v, k, det.ids])
    e = np.concatenate(errs)
    assert np.abs(e.mean(axis=0)).max() < 0.01
    assert math.sqrt((e**2).sum(axis=1).mean()) < rms_max


# ------------------------------------------------------------------ 3-D circle cube


def _ellipse_centroid(cam, T_cam_cube, centre, u, v, r, n=2000):
    """Area centroid of the projected circle (shoelace over a dense projected contour)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    p = centre + r * (np.cos(a)[:, None] * u + np.sin(a)[:, None] * v)
    q = np.asarray(project(jnp.asarray(p @ T_cam_cube[:3, :3].T + T_cam_cube[:3, 3]),
                           cam.intrinsics, lensmodel=cam.lensmodel))  # fmt: skip
    x, y = q[:, 0], q[:, 1]
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    A = cr.sum() / 2
    return np.array([((x + x1) * cr).sum(), ((y + y1) * cr).sum()]) / (6 * A)


def test_circle_cube_renders_three_faces_with_circles_where_projected():
    """The 45 white circles on the cube's three faces: each rendered blob's coverage-weighted
    centroid matches the area centroid of its projected circle (independent: project() of
    the circle's contour, shoelace) within 0.03 px; the projected centre itself is off by
    the perspective bias of ellipse centroids (reported, up to ~0.2 px here)."""
    from binjax.targets import CUBE_FACES

    t = load_target("circle_cube_500mm")
    r = rig("fixed800")
    cam = r.cameras[0]
    light = Light(flat_gradient=0.0, noise=False)
    sensor = dataclasses.replace(TARGET_SENSOR, blur_sigma_px=0.0)
    surf = target_surface(t)
    rays = pixel_rays(cam)
    traj = calibration_trajectory(jax.random.key(5), r, t, n=2)
    lo = sensor.dark_dn + light.flat_level_dn * BLACK_ALBEDO
    hi = sensor.dark_dn + light.flat_level_dn * WHITE_ALBEDO
    per_face = t.cols * t.rows
    a0, b0 = t.face_offset_m()
    import equinox as eqx

    white = eqx.tree_at(lambda s: s.texture, surf, jnp.ones_like(surf.texture))
    n_checked = 0
    for T in traj.T_cam0_target:
        # Pixels whose every sub-pixel ray hits the cube (a blob window touching the
        # background would mix its grey into the centroid: such circles are skipped).
        on_cube = np.asarray(render_albedo(white, rays, T)) > 0.9999
        img = np.asarray(render_albedo(surf, rays, T))
        img = shade(jax.random.key(0), jnp.asarray(img), light=light, sensor=sensor)
        img = np.asarray(img, np.float64)
        n_lab, lab, stats, _ = cv2.connectedComponentsWithStats(
            (img > (lo + hi) / 2).astype(np.uint8)
        )
        blobs, clean = [], []
        for i in range(1, n_lab):
            x, y, w, h, _ = stats[i]
            ys, xs = np.mgrid[y - 2 : y + h + 2, x - 2 : x + w + 2]
            wgt = np.clip((img[ys, xs] - lo) / (hi - lo), 0, 1)
            c = [(wgt * xs).sum() / wgt.sum(), (wgt * ys).sum() / wgt.sum()]
            blobs.append(c)
            clean.append(on_cube[ys, xs].all())
        blobs = np.array(blobs)
        assert len(blobs) == 45
        q = np.asarray(project(jnp.asarray(t.points @ T[:3, :3].T + T[:3, 3]), cam.intrinsics,
                               lensmodel=cam.lensmodel))  # fmt: skip
        errs, bias = [], []
        for i, p in enumerate(t.points):
            face = t.faces[i // per_face]
            _, u, v = (np.asarray(x, float) for x in CUBE_FACES[face])
            ref = _ellipse_centroid(cam, T, p, u, v, t.diameter_m / 2)
            dist = np.linalg.norm(blobs - q[i], axis=1)
            j = np.argmin(dist)
            assert dist[j] < 1.0
            bias.append(np.linalg.norm(ref - q[i]))
            if clean[j]:
                errs.append(blobs[j] - ref)
        errs = np.array(errs)
        n_checked += len(errs)
        assert np.abs(errs).max() < 0.03, np.abs(errs).max()
        assert max(bias) > 0.02  # the perspective bias is real: the test can tell it apart
    assert n_checked >= 70  # of 90


# ------------------------------------------------------------------ CLI, determinism, errors


def test_same_seed_same_bytes_and_files_feed_the_readers(tmp_path):
    from binjax.io import read_robot_poses

    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 7), (b, 7), (c, 8)):
        assert (
            _synth(["calib", "--target", CHESS, "--n", "2", "--seed", str(seed), "--out", str(out)])
            == 0
        )
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    assert names == [
        ".binjax-output",  # the marker that lets --force replace this folder
        "0000-flange.txt", "0000-left.png", "0000-right.png", "0001-flange.txt",
        "0001-left.png", "0001-right.png", "camera-0.cameramodel", "camera-1.cameramodel",
        "truth.json",
    ]  # fmt: skip
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    assert (a / "0000-left.png").read_bytes() != (c / "0000-left.png").read_bytes()
    truth = json.loads((a / "truth.json").read_text())
    numbers, T = read_robot_poses(sorted(a.glob("*-flange.txt")), fmt="matrix4x4")
    assert numbers == [0, 1]
    for v in range(2):
        np.testing.assert_allclose(T[v], truth["frames"][v]["T_base_flange_reported"], atol=1e-12)
    cams = [read_cameramodel(a / f"camera-{k}.cameramodel") for k in range(2)]
    r = rig("stereo70")
    for k in range(2):
        np.testing.assert_allclose(cams[k].intrinsics, r.cameras[k].intrinsics)
        np.testing.assert_allclose(cams[k].rt_cam_ref, r.cameras[k].rt_cam_ref, atol=1e-15)
    img = cv2.imread(str(a / "0001-right.png"), cv2.IMREAD_UNCHANGED)
    assert img.shape == (480, 640) and img.dtype == np.uint8


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--target", "no_such_target"], "no_such_target"),
        (["--target", CHESS, "--n", "0"], "positive"),
        (["--target", CHESS, "--n", "-3"], "positive"),
        (["--target", CHESS, "--rig", "mono9"], "unknown rig"),
        (["--target", CHESS, "--robot", "delta3"], "unknown robot"),
    ],
)
def test_bad_input_is_one_input_error_and_nothing_is_written(tmp_path, extra, match):
    out = tmp_path / "out"
    args = _parse(["calib", *extra, "--out", str(out)])
    with pytest.raises(InputError, match=match):
        args.func(args)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_refuses_a_non_empty_out_without_force(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    args = _parse(["calib", "--target", CHESS, "--n", "1", "--out", str(out)])
    with pytest.raises(InputError, match="--force"):
        args.func(args)
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


# ------------------------------------------------------------------ the loop closes


def _z_scores(cal_dir: Path, truth_dir: Path) -> tuple[np.ndarray, float]:
    rep = json.loads((cal_dir / "report.json").read_text())
    z = []
    for k in range(2):
        true = np.asarray(read_cameramodel(truth_dir / f"camera-{k}.cameramodel").intrinsics)
        est = np.asarray(rep["cameras"][k]["intrinsics"])
        sig = np.asarray(rep["cameras"][k]["intrinsics_sigma"])
        z.append((est - true) / sig)
    truth = json.loads((truth_dir / "truth.json").read_text())
    return np.concatenate(z), abs(rep["baseline_m"] - truth["rig"]["baseline_m"])


CIRCLES_SMALL = """name: circles_7x6_30mm_d6
kind: circles
cols: 7
rows: 6
spacing_m: 0.030
circle_diameter_m: 0.006
"""


@pytest.mark.slow
@pytest.mark.parametrize("name", [CHESS, "charuco_7x5_30mm", "circles_small"])
def test_render_detect_calibrate_recovers_the_true_rig(tmp_path, name):
    """``binjax synth calib`` (14 views, sensor noise on) then ``binjax calibrate``: every
    intrinsic of both cameras within 3 sigma of its own covariance for >= 95 % of the 18
    parameters and all within 4.5 sigma, and the baseline within 0.2 mm.

    The circle grid uses 6 mm circles (a YAML path): centroids of tilted circles are biased
    by perspective (~0.1 px for the shipped 15 mm circles at 0.4 m, which puts the focal
    lengths ~10 sigma off, a property of circle targets, not of the renderer; see the cube
    test), and the bias falls with the square of the radius."""
    target = name
    if name == "circles_small":
        target = str(tmp_path / "circles_small.yaml")
        Path(target).write_text(CIRCLES_SMALL)
    syn, cal = tmp_path / "syn", tmp_path / "cal"
    assert _synth(["calib", "--target", target, "--n", "14", "--seed", "1", "--out", str(syn)]) == 0
    rc = cli.main(["calibrate", "--target", target, "--images", f"{syn}/*-left.png",
                   "--images", f"{syn}/*-right.png", "--out", str(cal)])  # fmt: skip
    assert rc == 0
    z, dbase = _z_scores(cal, syn)
    assert np.mean(np.abs(z) <= 3) >= 0.95, z.round(2)
    assert np.abs(z).max() <= 4.5, z.round(2)
    assert dbase < 2e-4


# ------------------------------------------------------------------ hand-eye


def _rot_deg(R):
    return math.degrees(math.acos(np.clip((np.trace(R) - 1) / 2, -1, 1)))


@pytest.mark.slow
@pytest.mark.xdist_group("capture-fixed800")  # the rendered captures, with test_joint_cli
@pytest.mark.parametrize(
    "rig_name, mode, key", [("stereo70", "eye-in-hand", "T_flange_cam0"),
                            ("fixed800", "eye-to-hand", "T_base_cam0")]
)  # fmt: skip
def test_handeye_through_the_synthetic_world(tmp_path, synth_capture, rig_name, mode, key):
    """``binjax synth calib`` (16 views, arm6, encoder noise 0.002 deg / 0.02 mm per axis,
    sensor noise on) then ``binjax handeye --pose-format matrix4x4`` with the true
    intrinsics: the hand-eye transform within 0.5 mm and 0.05 deg of truth.json's.

    With the default 0.02 deg / 0.2 mm the error is ~0.05 deg / 0.75 mm on 16 views: the
    capture's rotations (tilt <= 35 deg, roll +-25 deg) are too small for hand-eye to average
    pose noise down (tests/test_handeye.py needs 64 views of wider rotations for that)."""
    syn, he = synth_capture(rig_name), tmp_path / "he"
    rc = cli.main(["handeye", "--target", CHESS, "--images", f"{syn}/*-left.png",
                   "--poses", f"{syn}/*-flange.txt", "--pose-format", "matrix4x4",
                   "--mode", mode, "--intrinsics", str(syn / "camera-0.cameramodel"),
                   "--out", str(he)])  # fmt: skip
    assert rc == 0
    truth = json.loads((syn / "truth.json").read_text())
    assert truth["mode"] == mode and truth["encoder_noise"]["rot_deg"] == 0.002
    H_true = np.asarray(truth[key])
    m = read_cameramodel(he / "camera-0.cameramodel")
    from binjax.lie import T_from_rt

    H = np.linalg.inv(np.asarray(T_from_rt(m.rt_cam_ref)))  # rt_cam_ref = rt_cam_<ref>
    assert np.linalg.norm(H[:3, 3] - H_true[:3, 3]) < 5e-4
    assert _rot_deg(H[:3, :3].T @ H_true[:3, :3]) < 0.05


@pytest.mark.slow
@pytest.mark.xdist_group("capture-fixed800")  # the rendered captures, with test_joint_cli
def test_handeye_with_both_cameras_in_one_chain(tmp_path, synth_capture, capsys):
    """``binjax handeye --images LEFT --images RIGHT`` on the eye-in-hand capture above: both
    cameras' intrinsics, rt_cam1_cam0 and the hand-eye from the images alone (no true
    intrinsics given): the hand-eye within 0.25 mm and 0.05 deg of truth.json's (tighter than
    the one-camera chain's 0.5 mm with the TRUE intrinsics), the baseline within 0.1 mm, and
    each translation error within 3 of its reported sigmas."""
    syn, he = synth_capture("stereo70"), tmp_path / "he"
    rc = cli.main(["handeye", "--target", CHESS, "--images", f"{syn}/*-left.png",
                   "--images", f"{syn}/*-right.png", "--poses", f"{syn}/*-flange.txt",
                   "--pose-format", "matrix4x4", "--mode", "eye-in-hand", "--pose-sigma",
                   "0.002", "0.02", "--sigma-px", "0.05", "--out", str(he)])  # fmt: skip
    assert rc == 0
    truth = json.loads((syn / "truth.json").read_text())
    rep = json.loads((he / "report.json").read_text())
    H, H_true = np.asarray(rep["T_flange_cam0"]), np.asarray(truth["T_flange_cam0"])
    err = np.abs(H[:3, 3] - H_true[:3, 3])
    assert np.linalg.norm(err) < 2.5e-4, err
    assert np.all(1e3 * err < 3 * np.asarray(rep["sigma"]["hand_eye_translation_mm"]))
    assert _rot_deg(H[:3, :3].T @ H_true[:3, :3]) < 0.05
    cam1 = read_cameramodel(he / "camera-1.cameramodel")
    true1 = read_cameramodel(syn / "camera-1.cameramodel")
    b, b_true = (float(np.linalg.norm(np.asarray(c.rt_cam_ref)[3:])) for c in (cam1, true1))
    assert abs(b - b_true) < 1e-4
    assert "both cameras in one chain" in capsys.readouterr().out


def _stream_through(T_views, durations, rate_hz=50.0):
    """A robot stream (t, T) at ``rate_hz`` that passes through ``T_views`` at the knots
    ``t_k = cumsum(durations)``: SLERP and linear translation between consecutive views."""
    from binjax.calib import interpolate_poses

    t_knots = np.concatenate([[0.0], np.cumsum(durations)])
    # the robot holds still 0.5 s before the first view and after the last
    t_pad = np.concatenate([[-0.5], t_knots, [t_knots[-1] + 0.5]])
    T_pad = np.concatenate([T_views[:1], T_views, T_views[-1:]])
    t = np.union1d(np.arange(-0.5, t_pad[-1] + 1e-9, 1.0 / rate_hz), t_knots)
    return t, interpolate_poses(t, t_pad, T_pad), t_knots


@pytest.mark.slow
@pytest.mark.xdist_group("capture-fixed800")
def test_handeye_pairs_a_time_stamped_stream_by_time(tmp_path, synth_capture, capsys):
    """The eye-in-hand capture's flange poses as a 50 Hz robot stream (one csv) through the
    views at uneven times, the images stamped 0.137 s early on the cameras' clock: with
    ``--image-times`` and ``--time-offset 0.137`` the stream, interpolated at each image's
    time, gives the same hand-eye as pairing by file number (1e-9 m), and offset 0 (the
    clocks taken as one) a worse chain RMS; ``--time-offset auto`` estimates the offset from
    the two streams' rotation speed, which needs a dense image stream: on these 16 images it
    is refused with the fix (give the offset)."""
    from binjax.io import read_robot_poses, write_robot_poses

    syn = synth_capture("stereo70")
    files = sorted(syn.glob("*-flange.txt"))
    _, T_views = read_robot_poses(files, fmt="matrix4x4")
    durations = 0.6 + 0.5 * (1 + np.sin(np.arange(len(files) - 1) * 1.7))  # s, uneven
    t, T, t_k = _stream_through(T_views, durations)
    write_robot_poses(tmp_path / "robot.csv", T, fmt="csv-xyz-qxyzw", t=t)
    delta = 0.137
    (tmp_path / "times.csv").write_text(
        "image,t_s\n" + "".join(f"{k:04d}-left.png,{tk - delta:.9f}\n" for k, tk in enumerate(t_k))
    )
    base = ["handeye", "--target", CHESS, "--images", f"{syn}/*-left.png", "--mode",
            "eye-in-hand", "--intrinsics", str(syn / "camera-0.cameramodel")]  # fmt: skip
    by_number = base + ["--poses", f"{syn}/*-flange.txt", "--pose-format", "matrix4x4"]
    by_time = base + ["--poses", str(tmp_path / "robot.csv"), "--pose-format", "csv-xyz-qxyzw",
                      "--image-times", str(tmp_path / "times.csv")]  # fmt: skip
    reps = {}
    for name, argv in [("number", by_number), ("time", by_time + ["--time-offset", str(delta)]),
                       ("zero", by_time + ["--time-offset", "0"])]:  # fmt: skip
        assert cli.main([*argv, "--out", str(tmp_path / name)]) == 0, name
        reps[name] = json.loads((tmp_path / name / "report.json").read_text())
    H = {k: np.asarray(r["T_flange_cam0"]) for k, r in reps.items()}
    np.testing.assert_allclose(H["time"], H["number"], atol=1e-9)
    assert reps["time"]["timing"]["time_offset_s"] == delta
    assert reps["zero"]["chain_rms_px"] > reps["time"]["chain_rms_px"] + 0.5
    capsys.readouterr()
    assert cli.main([*by_time, "--time-offset", "auto", "--out", str(tmp_path / "auto")]) == 2
    assert "dense image stream" in capsys.readouterr().err
    assert not (tmp_path / "auto").exists() or not any((tmp_path / "auto").iterdir())
