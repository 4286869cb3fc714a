"""binjax.synth: piles, the ray caster, lighting, ground truth, the bin / conveyor CLI.

References are independent of the code under test: numpy ray-box slab intersections on rays
from OpenCV's ``undistortPoints``, a numpy separating-axis test, OpenCV's Rodrigues, and
synthetic ground truth (the scene itself) with fixed PRNG keys.
"""

import argparse
import dataclasses
from pathlib import Path

import cv2
import jax
import numpy as np
import pytest

from binjax.camera import CameraModel
from binjax.cli._synth_bin import add_synth_bin_parsers
from binjax.errors import InputError
from binjax.synth import (
    Rig,
    box_corners,
    conveyor_run,
    frame_scene,
    make_scene,
    object_heights,
    random_pile,
    remove_object,
    render_batch,
    render_stereo,
    render_view,
    rig,
    scale_rig,
    stack_scenes,
    topmost,
    view_pose,
    visible_top_face,
)

N_PILES = 200


@pytest.fixture(scope="module")
def piles():
    return [random_pile(jax.random.key(1000 + i), n_objects=6) for i in range(N_PILES)]


@pytest.fixture(scope="module")
def small_rig():
    return scale_rig(rig("stereo70"), 0.25)  # 160 x 120


@pytest.fixture(scope="module")
def renders(piles, small_rig):
    S = stack_scenes(piles)
    out = {}
    for light in ("default", "over"):
        f = render_batch(jax.random.key(5), S, small_rig, light=light)
        out[light] = (
            np.asarray(f.images[:, 0]),
            np.asarray(f.mask[:, 0]),
            np.asarray(f.depth[:, 0]),
        )
    return out


# ---------------------------------------------------------------- numpy references


def _T_cam_independent(rig_, T_base_mount):
    """T_base_camk from the rig with OpenCV's Rodrigues (not binjax.lie)."""
    out = []
    T0 = np.asarray(T_base_mount) @ np.asarray(rig_.T_mount_cam0)
    for cam in rig_.cameras:
        rt = np.asarray(cam.rt_cam_ref)
        T = np.eye(4)
        T[:3, :3] = cv2.Rodrigues(rt[:3])[0]
        T[:3, 3] = rt[3:]
        out.append(T0 @ np.linalg.inv(T))
    return out


def _rays_opencv(cam, q):
    """Unit rays (camera frame) of pixels q (N, 2) by cv2.undistortPoints, and the round-trip
    residual (px) through cv2.projectPoints."""
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 500, 1e-16)
    xy = cv2.undistortPoints(q[:, None].astype(np.float64), cam.K, cam.distortion, criteria=crit)
    v = np.concatenate([xy[:, 0], np.ones((len(q), 1))], 1)
    back, _ = cv2.projectPoints(v, np.zeros(3), np.zeros(3), cam.K, cam.distortion)
    return v / np.linalg.norm(v, axis=1, keepdims=True), np.linalg.norm(back[:, 0] - q, axis=1)


def _slab_np(o, d, half):
    """Nearest entry t of rays o + t d (N, 3) into the box |x| <= half; inf if missed."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (-half - o) / d, (half - o) / d
    tn = np.nanmax(np.minimum(t1, t2), 1)
    tf = np.nanmin(np.maximum(t1, t2), 1)
    return np.where((tn <= tf) & (tn > 0), tn, np.inf)


def _reference_hits(scene, o_base, v_base):
    """Nearest hit t and id (0 = bin / table, k + 1 = object k) of base-frame rays."""
    T_bin = np.asarray(scene.T_base_bin)
    L, W, H = np.asarray(scene.bin_inner_m)
    wall = float(scene.bin_wall_m)
    ob = (o_base - T_bin[:3, 3]) @ T_bin[:3, :3]
    vb = v_base @ T_bin[:3, :3]
    tH = (H - ob[:, 2]) / vb[:, 2]
    pH = ob + tH[:, None] * vb
    opening = (np.abs(pH[:, 0]) <= L / 2) & (np.abs(pH[:, 1]) <= W / 2)
    # inside the bin: the far side of the inner box (floor or a wall)
    lo, hi = np.array([-L / 2, -W / 2, 0.0]), np.array([L / 2, W / 2, H])
    with np.errstate(divide="ignore"):
        t_exit = np.min(np.where(vb > 0, (hi - ob) / vb, (lo - ob) / vb), 1)
    rim = (np.abs(pH[:, 0]) <= L / 2 + wall) & (np.abs(pH[:, 1]) <= W / 2 + wall)
    t = np.where(opening, t_exit, np.where(rim, tH, -ob[:, 2] / vb[:, 2]))
    ids = np.zeros(len(t), int)
    T = np.asarray(scene.T_base_obj)
    for k in np.flatnonzero(np.asarray(scene.valid)):
        o = (o_base - T[k, :3, 3]) @ T[k, :3, :3]
        d = v_base @ T[k, :3, :3]
        tk = _slab_np(o, d, 0.5 * np.asarray(scene.size_m[k]))
        closer = tk < t
        t, ids = np.where(closer, tk, t), np.where(closer, k + 1, ids)
    return t, ids


def _sat_overlap(A, B, sa, sb):
    """Separating-axis test of two boxes (R, t), half sizes; True if they interpenetrate by
    more than 1e-7 m along every one of the 15 axes."""
    (Ra, ta), (Rb, tb) = A, B
    axes = [Ra[:, i] for i in range(3)] + [Rb[:, i] for i in range(3)]
    axes += [np.cross(Ra[:, i], Rb[:, j]) for i in range(3) for j in range(3)]
    for ax in axes:
        n = np.linalg.norm(ax)
        if n < 1e-9:
            continue
        ax = ax / n
        ra = np.sum(sa * np.abs(Ra.T @ ax))
        rb = np.sum(sb * np.abs(Rb.T @ ax))
        if abs((tb - ta) @ ax) >= ra + rb - 1e-7:
            return False
    return True


# ---------------------------------------------------------------- geometry


def test_depth_matches_numpy_ray_box_slab():
    r = scale_rig(rig("stereo70"), 0.5)  # 320 x 240, distortion kept
    scene = random_pile(jax.random.key(7), n_objects=7, spread_m=(0.03, 0.03))
    T_mount = view_pose(r)
    f = render_stereo(jax.random.key(0), scene, r, T_base_mount=T_mount, noise=False,
                      dtype=np.float64)  # fmt: skip
    rng = np.random.default_rng(0)
    for c, (cam, T_bc) in enumerate(zip(r.cameras, _T_cam_independent(r, T_mount), strict=True)):
        np.testing.assert_allclose(np.asarray(f.T_base_cam[c]), T_bc, atol=1e-12)
        W, H = cam.imagersize
        # random pixels, half of them on objects
        obj = np.argwhere(np.asarray(f.mask[c]) > 0)[:, ::-1]
        q = np.concatenate([obj[rng.choice(len(obj), 300)], rng.integers(0, (W, H), (300, 2))])
        q = q.astype(np.float64)
        v, res = _rays_opencv(cam, q)
        keep = res < 1e-9
        assert keep.mean() > 0.95
        q, v = q[keep], v[keep]
        v_base = v @ T_bc[:3, :3].T
        t, ids = _reference_hits(scene, np.broadcast_to(T_bc[:3, 3], v.shape), v_base)
        z_ref = t * v[:, 2]
        qi = q.astype(int)
        z = np.asarray(f.depth[c])[qi[:, 1], qi[:, 0]]
        m = np.asarray(f.mask[c])[qi[:, 1], qi[:, 0]]
        same = m == ids
        assert same.mean() > 0.98  # differing ids only on silhouette edges
        assert np.abs(z[same] - z_ref[same]).max() < 1e-6
        assert (m[same] > 0).sum() > 200


def test_rectified_pair_triangulates_to_rendered_point():
    f_px, b = 300.0, 0.07
    K = [f_px, f_px, 159.5, 119.5]
    cams = (
        CameraModel("pinhole", K, (320, 240)),
        CameraModel("pinhole", K, (320, 240), [0, 0, 0, -b, 0, 0]),
    )
    r = dataclasses.replace(rig("stereo70"), name="rectified", cameras=cams)
    scene = random_pile(jax.random.key(3), n_objects=6)
    fr = render_stereo(jax.random.key(0), scene, r, noise=False, dtype=np.float64)
    mask, z = np.asarray(fr.mask[0]), np.asarray(fr.depth[0])
    rng = np.random.default_rng(1)
    yx = np.argwhere(mask > 0)
    yx = yx[rng.choice(len(yx), 400, replace=False)]
    x, y = yx[:, 1].astype(float), yx[:, 0].astype(float)
    zl = z[yx[:, 0], yx[:, 1]]
    P_left = np.stack([(x - K[2]) / f_px * zl, (y - K[3]) / f_px * zl, zl], 1)
    d = f_px * b / zl  # disparity of the rendered point
    v = np.stack([(x - d - K[2]) / f_px, (y - K[3]) / f_px, np.ones_like(x)], 1)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    out = jax.jit(
        lambda rays, T: render_view(
            jax.random.key(0), scene, fr_light(), rays, T, noise=False, dtype=np.float64
        )  # fmt: skip
    )(v, fr.T_base_cam[1])
    # not occluded in the right view (same object, same face)
    same = np.asarray(out["mask"]) == mask[yx[:, 0], yx[:, 1]]
    same &= np.asarray(out["face"]) == np.asarray(fr.face[0])[yx[:, 0], yx[:, 1]]
    assert same.mean() > 0.8
    zr = np.asarray(out["depth"])
    P_right_in_left = v * (zr / v[:, 2])[:, None] + [b, 0, 0]
    # triangulation of the pixel and its disparity: z = f b / d, x = b (x_l - c_x) / d
    assert np.abs(f_px * b / d - zr)[same].max() < 1e-6
    assert np.abs(P_right_in_left - P_left)[same].max() < 1e-6


def fr_light():
    from binjax.synth import get_light

    return get_light("default")


# ---------------------------------------------------------------- piles


def test_piles_do_not_interpenetrate_and_stay_in_the_bin(piles):
    stacked = tilted = 0
    for s in piles:
        T, size = np.asarray(s.T_base_obj), np.asarray(s.size_m)
        T_bin = np.asarray(s.T_base_bin)
        L, W, _ = np.asarray(s.bin_inner_m)
        boxes = [(T[k, :3, :3], T[k, :3, 3]) for k in range(len(T))]
        for i in range(len(T)):
            for j in range(i):
                assert not _sat_overlap(boxes[i], boxes[j], size[i] / 2, size[j] / 2)
            c = (np.asarray(box_corners(T[i], size[i])) - T_bin[:3, 3]) @ T_bin[:3, :3]
            assert np.all(np.abs(c[:, 0]) <= L / 2) and np.all(np.abs(c[:, 1]) <= W / 2)
            assert c[:, 2].min() > -1e-9
        zmin = [((np.asarray(box_corners(T[k], size[k])) - T_bin[:3, 3]) @ T_bin[:3, 2]).min()
                for k in range(len(T))]  # fmt: skip
        stacked += max(zmin) > 0.005
        tilted += np.max(np.arccos(np.abs(T[:, 2, 2]))) > np.deg2rad(3)
    # the papers' piles: objects lie on others, tilted, partially occluding each other
    assert stacked / len(piles) > 0.5
    assert tilted / len(piles) > 0.3


def test_pile_is_deterministic_per_key():
    a = random_pile(jax.random.key(11), n_objects=5)
    b = random_pile(jax.random.key(11), n_objects=5)
    c = random_pile(jax.random.key(12), n_objects=5)
    assert np.array_equal(np.asarray(a.T_base_obj), np.asarray(b.T_base_obj))
    assert not np.array_equal(np.asarray(a.T_base_obj), np.asarray(c.T_base_obj))


def test_topmost_is_the_object_nearest_the_camera_in_the_depth_map(piles, renders):
    _, masks, depths = renders["default"]
    checked = 0
    for s, m, z in zip(piles, masks, depths, strict=True):
        h = np.sort(np.asarray(object_heights(s)))
        if h[-1] - h[-2] < 0.003:  # two objects equally high: pixel sampling decides
            continue
        zo = np.where(m > 0, z, np.inf)
        i = np.unravel_index(np.argmin(zo), zo.shape)
        assert m[i] == int(topmost(s)) + 1
        checked += 1
    assert checked > 0.8 * len(piles)


def test_lighting_premise_topmost_brightest_rate(piles, renders):
    def rate(light):
        imgs, masks, _ = renders[light]
        wins = 0
        for s, im, m in zip(piles, imgs, masks, strict=True):
            k = int(topmost(s))
            means = np.array([im[m == j + 1].mean() if (m == j + 1).any() else -1.0
                              for j in range(s.n_slots)])  # fmt: skip
            wins += means[k] > np.delete(means, k).max()
        return wins / len(piles)

    assert rate("default") >= 0.90
    assert rate("over") < 0.50  # over-illumination breaks the premise in most piles


def test_visible_top_face_lies_on_the_top_face_plane():
    r = scale_rig(rig("stereo70"), 0.5)
    scene = random_pile(jax.random.key(21), n_objects=6)
    f = render_stereo(jax.random.key(0), scene, r, noise=False, dtype=np.float64)
    k = int(topmost(scene))
    sel = np.asarray(visible_top_face(f, scene, k))
    assert sel.sum() > 50
    cam = r.cameras[0]
    q = np.argwhere(sel)[:, ::-1].astype(float)
    v, _ = _rays_opencv(cam, q)
    z = np.asarray(f.depth[0])[sel]
    T_bc = np.asarray(f.T_base_cam[0])
    p = (v * (z / v[:, 2])[:, None]) @ T_bc[:3, :3].T + T_bc[:3, 3]
    T = np.asarray(scene.T_base_obj[k])
    p_obj = (p - T[:3, 3]) @ T[:3, :3]
    # the top face: the object axis pointing most upward, at +- half its size
    ax = int(np.argmax(np.abs(T[2, :3])))
    half = np.asarray(scene.size_m[k])[ax] / 2
    assert np.abs(np.abs(p_obj[:, ax]) - half).max() < 1e-6


def test_remove_object_keeps_the_rest_as_they_lay(small_rig):
    s = random_pile(jax.random.key(4), n_objects=6)
    k = int(topmost(s))
    s2 = remove_object(s, k)
    assert not bool(s2.valid[k]) and int(np.asarray(s2.valid).sum()) == 5
    assert np.array_equal(np.asarray(s2.T_base_obj), np.asarray(s.T_base_obj))
    f = render_stereo(jax.random.key(0), s2, small_rig, noise=False)
    assert not np.any(np.asarray(f.mask) == k + 1)
    assert int(topmost(s2)) != k


def test_vmap_batch_equals_one_by_one(small_rig):
    scenes = [random_pile(jax.random.key(i), n_objects=5) for i in range(2)]
    batch = render_batch(jax.random.key(9), stack_scenes(scenes), small_rig)
    keys = jax.random.split(jax.random.key(9), 2)
    for i, s in enumerate(scenes):
        one = render_stereo(keys[i], s, small_rig)
        assert np.abs(np.asarray(batch.images[i], int) - np.asarray(one.images, int)).max() <= 1
        valid = np.asarray(one.mask) > 0
        assert np.array_equal(np.asarray(batch.mask[i])[valid], np.asarray(one.mask)[valid])
        np.testing.assert_allclose(np.asarray(batch.depth[i]), np.asarray(one.depth), atol=1e-6)


def test_conveyor_reference_frames_are_empty_and_colour():
    r = scale_rig(rig("conveyor"), 0.25)
    run = conveyor_run(jax.random.key(0), n_frames=12, n_reference=3)
    seen = 0
    for i in range(12):
        f = render_stereo(jax.random.key(i), frame_scene(run, i), r, light="conveyor")
        assert f.images.shape == (2, 120, 160, 3)
        n_obj = int((np.asarray(f.mask) > 0).sum())
        if run.reference[i]:
            assert n_obj == 0
        seen += n_obj > 0
    assert seen >= 3


# ---------------------------------------------------------------- bad input


def _cli(argv):
    p = argparse.ArgumentParser(prog="binjax synth")
    add_synth_bin_parsers(p.add_subparsers(dest="synth_command", required=True))
    a = p.parse_args(argv)
    return a.func(a)


def test_bad_input_clear_errors_nothing_written(tmp_path):
    with pytest.raises(InputError, match="n_objects"):
        random_pile(jax.random.key(0), n_objects=0)
    with pytest.raises(InputError, match="n_objects"):
        random_pile(jax.random.key(0), n_objects=-2)
    with pytest.raises(InputError, match="cannot fit"):
        random_pile(jax.random.key(0), block_size_m=((0.31, 0.32), (0.25, 0.26), (0.02, 0.03)))
    with pytest.raises(InputError, match="drop fewer"):
        random_pile(jax.random.key(0), n_objects=200)
    # a camera inside an object
    r = rig("stereo70")
    T_mount = view_pose(r)
    c0 = (T_mount @ np.asarray(r.T_mount_cam0))[:3, 3]
    T = np.eye(4)
    T[:3, 3] = c0
    with pytest.raises(InputError, match="inside object"):
        render_stereo(jax.random.key(0), make_scene(T[None], [[0.05, 0.05, 0.05]]), r)
    for argv, msg in [
        (["bin", "--n", "-1"], "--n"),
        (["bin", "--n", "2", "--objects", "0"], "--objects"),
        (["conveyor", "--n", "0"], "--n"),
        (["bin", "--n", "1", "--objects", "400"], "drop fewer"),
    ]:
        out = tmp_path / "out"
        with pytest.raises(InputError, match=msg):
            _cli([*argv, "--out", str(out)])
        assert not out.exists() and list(tmp_path.iterdir()) == []
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("keep")
    with pytest.raises(InputError, match="--force"):
        _cli(["bin", "--n", "1", "--out", str(full)])
    assert [p.name for p in full.iterdir()] == ["x"]


# ---------------------------------------------------------------- CLI


def _read_dir(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


@pytest.mark.slow
def test_cli_bin_same_seed_same_bytes(tmp_path):
    import json

    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    assert _cli(["bin", "--objects", "6", "--n", "2", "--seed", "0", "--out", str(a),
                 "--depth"]) == 0  # fmt: skip
    assert _cli(["bin", "--objects", "6", "--n", "2", "--seed", "0", "--out", str(b),
                 "--depth"]) == 0  # fmt: skip
    assert _cli(["bin", "--objects", "6", "--n", "2", "--seed", "1", "--out", str(c)]) == 0
    fa, fb = _read_dir(a), _read_dir(b)
    assert fa == fb
    assert fa["0000-left.png"] != _read_dir(c)["0000-left.png"]
    names = {"camera-0.cameramodel", "camera-1.cameramodel", "truth.json"}
    names |= {f"000{i}-{k}" for i in range(2) for k in ("left.png", "right.png")}
    names |= {f"000{i}-depth-{s}.npy" for i in range(2) for s in ("left", "right")}
    names |= {f"000{i}-mask-{s}.png" for i in range(2) for s in ("left", "right")}
    assert names - set(fa) == set()
    truth = json.loads(fa["truth.json"])
    fr = truth["frames"][1]
    img = cv2.imread(str(a / "0001-left.png"), cv2.IMREAD_UNCHANGED)
    mask = cv2.imread(str(a / "0001-mask-left.png"), cv2.IMREAD_UNCHANGED)
    depth = np.load(a / "0001-depth-left.npy")
    assert img.shape == (480, 640) and img.dtype == np.uint8
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert set(np.unique(mask)) <= {0} | {o["id"] for o in fr["objects"]}
    # the topmost id is the object at the smallest object depth (straight-down camera)
    zo = np.where(mask > 0, depth, np.inf)
    assert mask[np.unravel_index(np.argmin(zo), zo.shape)] == fr["topmost"]
    from binjax.io import read_cameramodel

    cam = read_cameramodel(a / "camera-1.cameramodel")
    np.testing.assert_allclose(cam.intrinsics, rig("stereo70").cameras[1].intrinsics)
    assert isinstance(rig("stereo70"), Rig)
    # the rig's transform under its real name (stereo70 rides on the flange)
    assert truth["robot"]["mount"] == "flange" and set(truth["robot"]) == {"mount", "T_flange_cam0"}
    np.testing.assert_allclose(truth["robot"]["T_flange_cam0"], rig("stereo70").T_mount_cam0)


@pytest.mark.slow
def test_cli_conveyor_same_bytes_and_rrd(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    rrd = tmp_path / "run.rrd"
    assert _cli(["conveyor", "--n", "5", "--seed", "0", "--out", str(a), "--rrd", str(rrd)]) == 0
    assert _cli(["conveyor", "--n", "5", "--seed", "0", "--out", str(b)]) == 0
    assert _read_dir(a) == _read_dir(b)
    img = cv2.imread(str(a / "0004-left.png"), cv2.IMREAD_UNCHANGED)
    assert img.shape == (480, 640, 3)
    assert rrd.stat().st_size > 10_000
