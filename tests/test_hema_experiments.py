"""``binjax.experiments.hema_cobra`` / ``hema_scara`` (papers 000 / 001) and their machinery.

The geometry helpers are checked against synthetic truth (a known 3-D point through the true
rig; boxes whose top faces are known analytically), the interval helpers against scipy, the
per-pair analysis against ``binjax.depth.hema_pipeline``; the quick runs assert the claims
the reports state (the thresholds are the modules' ``CLAIMS``).

Claim (the "binjax" row, binjax's own locator ``binjax.pick.locate_top_face`` through the
rig binjax calibrated, on the same bins, judged by the same rule and counted as the papers
count: one attempt per object, the run going on after a failure): on each QUICK config (key
0) at least 20 % of its pick attempts succeed, above the papers' method's rate. Measured:
hema-cobra 14 of 36 (38.9 %; 2.33 objects per bin, 0.67 before the first failure), the
papers' method 0 of 36; hema-scara 13 of 42 (31.0 %; 2.17, 0.83), the papers' method 3 of 42
(7.1 %). The quick renders are 256 x 192 (upsampled to the locator's 640 x 480): most of
its failures there are faces not located and z errors just over the 2 mm stroke.
"""

import dataclasses
import json
import math
import types

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from binjax.camera import project, ray_centroid
from binjax.depth import hema_config, hema_pipeline, init_mlp
from binjax.errors import InputError
from binjax.experiments import hema, hema_cobra, hema_scara
from binjax.lie import T_from_rt
from binjax.synth import bin_000, make_scene, random_pile

REQUIRED = {
    "depth_success_rate", "z_error_mm_mean", "z_error_mm_max", "train_epochs", "train_time_s",
    "picked_per_bin_mean", "iou_topmost_atot", "iou_topmost_otsu", "stereo_z_error_mm_mean",
}  # fmt: skip


def _world(scale=0.2, **kw):
    return hema.World(dataclasses.replace(hema_cobra.QUICK, image_scale=scale, **kw))


def _box_scene(boxes):
    """Boxes (centre in the bin frame (m), yaw rad, size (m), tilt about x rad)."""
    T_bin = bin_000().T
    Ts, sizes = [], []
    for c, yaw, size, tilt in boxes:
        cz, sz = np.cos(yaw), np.sin(yaw)
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1.0]])
        ct, st = np.cos(tilt), np.sin(tilt)
        Rx = np.array([[1.0, 0, 0], [0, ct, -st], [0, st, ct]])
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = Rz @ Rx, c
        Ts.append(T_bin @ T)
        sizes.append(size)
    return make_scene(np.array(Ts), np.array(sizes))


def test_triangulate_z_recovers_a_known_point():
    world = _world(scale=1.0)
    c0, c1 = world.rig.cameras
    T10 = np.asarray(T_from_rt(jnp.asarray(c1.rt_cam_ref, jnp.float64)))
    rng = np.random.default_rng(0)
    for _ in range(5):
        p0 = np.array([rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(0.25, 0.5)])
        q0 = np.asarray(project(jnp.asarray(p0), c0.intrinsics, lensmodel=c0.lensmodel))
        p1 = T10[:3, :3] @ p0 + T10[:3, 3]
        q1 = np.asarray(project(jnp.asarray(p1), c1.intrinsics, lensmodel=c1.lensmodel))
        assert abs(hema.triangulate_z(world, q0, q1) - p0[2]) < 1e-6


def test_judge_pick_against_analytic_boxes():
    cup, tol = 0.018, 0.002
    flat = ((0.0, 0.0, 0.0125), 0.3, (0.06, 0.04, 0.025), 0.0)
    scene = _box_scene([flat])
    T_bin = bin_000().T
    centre = T_bin[:3, :3] @ np.array([0.0, 0.0, 0.025]) + T_bin[:3, 3]  # top face centre
    assert (
        hema.judge_scene_pick(scene, centre, cup_diameter_m=cup, z_tolerance_m=tol)[0] == "picked"
    )
    out, k, dz = hema.judge_scene_pick(scene, centre + [0, 0, 0.003], cup_diameter_m=cup,
                                  z_tolerance_m=tol)  # fmt: skip
    assert (out, k) == ("z_error", 0) and abs(dz - 0.003) < 1e-9
    # 15 mm along the 40 mm side (yaw 0.3): the cup's rim (9 mm) hangs 5 mm over the edge
    edge = centre + 0.015 * np.array([-np.sin(0.3), np.cos(0.3), 0.0])
    assert (
        hema.judge_scene_pick(scene, edge, cup_diameter_m=cup, z_tolerance_m=tol)[0] == "off_face"
    )
    inner = centre + 0.010 * np.array([-np.sin(0.3), np.cos(0.3), 0.0])  # rim 1 mm inside
    assert hema.judge_scene_pick(scene, inner, cup_diameter_m=cup, z_tolerance_m=tol)[0] == "picked"
    # a tilted box: its top-face height under the centre is the plane's, cos(tilt) scaled
    tilt = 0.2
    sc2 = _box_scene([((0.0, 0.0, 0.05), 0.0, (0.06, 0.04, 0.025), tilt)])
    c2 = T_bin[:3, 3] + [0.0, 0.0, 0.05 + 0.0125 / np.cos(tilt)]
    out, k, dz = hema.judge_scene_pick(sc2, c2, cup_diameter_m=cup, z_tolerance_m=tol)
    assert out == "picked" and abs(dz) < 1e-9
    # a second box lying over part of the first face: the cup meets two objects
    over = ((0.0, 0.015, 0.0375), 0.3, (0.06, 0.04, 0.025), 0.0)
    sc3 = _box_scene([flat, over])
    assert (
        hema.judge_scene_pick(sc3, centre, cup_diameter_m=cup, z_tolerance_m=tol)[0] == "off_face"
    )
    # nothing under the cup
    miss = centre + [0.12, 0.0, 0.0]
    assert hema.judge_scene_pick(scene, miss, cup_diameter_m=cup, z_tolerance_m=tol)[:2] == (
        "off_face", -1,
    )  # fmt: skip


def test_frame_truth_z_is_the_top_face_depth():
    # one flat block under a camera looking straight down: z = height - thickness
    world = _world()
    scene = _box_scene([((0.01, -0.01, 0.0125), 0.4, (0.06, 0.04, 0.025), 0.0)])
    h = 0.45
    frame = world.render(jax.random.key(0), scene, world.mount(h))
    tr = hema.frame_truth(world, scene, frame)
    assert tr["k"] == 0 and abs(tr["z"] - (h - 0.025)) < 2e-5


def test_analysis_matches_the_library_pipeline():
    """The experiment's per-pair analysis (every method at once) gives the paper method's
    features, centroids, blob masks and found flag exactly as ``binjax.depth.hema_pipeline``."""
    for cfg_mod in (hema_cobra, hema_scara):
        cfg = dataclasses.replace(cfg_mod.QUICK, image_scale=0.2)
        world = hema.World(cfg)
        m = hema.METHODS.index("ATOT-min" if cfg.combine == "min" else "ATOT-max")
        pcfg = hema_config({"preset": cfg.preset, "combine": cfg.combine})
        params = init_mlp(jax.random.key(0), n_hidden=5)
        for i in range(3):
            scene = random_pile(jax.random.key(i), n_objects=cfg.n_objects)
            for light in ("default", "over"):
                frame = world.render(jax.random.key(10 + i), scene, world.mount(0.45), light=light)
                a = world.analyse(frame)
                ref = hema_pipeline(frame.images[0], frame.images[1], params, cfg=pcfg)
                assert bool(ref.found) == bool(a["found"][m])
                assert float(ref.threshold) == float(a["T"][m])
                if a["found"][m]:
                    np.testing.assert_allclose(a["features"][m], np.asarray(ref.features))
                    np.testing.assert_allclose(a["c_left"][m], np.asarray(ref.centroid_px))
                    np.testing.assert_allclose(a["c_right"][m], np.asarray(ref.centroid_right_px))
                np.testing.assert_array_equal(a["mask_left"][m], np.asarray(ref.mask_left))
                np.testing.assert_array_equal(a["mask_right"][m], np.asarray(ref.mask_right))


def test_intervals_match_scipy():
    for k, n in ((0, 12), (5, 12), (83, 100), (100, 100)):
        ref = scipy.stats.binomtest(k, n).proportion_ci(method="wilson")
        np.testing.assert_allclose(hema.wilson(k, n), (ref.low, ref.high), atol=1e-12)
    # the ends exactly (a rate of 42 / 42 lies inside its own interval; c + h rounds below 1)
    assert hema.wilson(42, 42)[1] == 1.0 and hema.wilson(0, 42)[0] == 0.0
    x = np.random.default_rng(1).integers(0, 7, 100)
    mean, lo, hi = hema.mean_ci(x)
    ref = scipy.stats.norm.interval(0.95, loc=x.mean(), scale=scipy.stats.sem(x))
    assert mean == x.mean()
    np.testing.assert_allclose((lo, hi), ref, rtol=1e-12)


def test_iou_and_object_at():
    a = np.zeros((4, 4), bool)
    b = np.zeros((4, 4), bool)
    a[:2, :2] = True
    b[:2, :] = True
    assert hema.iou(a, b) == 0.5 and hema.iou(a, np.zeros_like(a)) == 0.0
    assert hema.iou(np.zeros_like(a), np.zeros_like(a)) == 0.0


@pytest.mark.parametrize(
    "change, match",
    [
        ({"combine": "mean"}, "combine"),
        ({"image_scale": 0.5}, "multiple of the papers' 128 x 96"),
        ({"n_train": 1}, "n_train"),
        ({"lights": ("default", "disco")}, "disco"),
        ({"pick_z_sources": ("truth",)}, "pick_z_sources"),
        ({"flange_height_m": (0.15, 0.3)}, "above the 200 mm bin"),
        ({"depth_masks": "oracle"}, "depth_masks"),
        ({"locator_method": "census"}, "locator_method"),
        ({"locator_size": (640, 400)}, "locator_size"),
    ],
)
def test_bad_settings_raise_before_anything_runs(change, match):
    cfg = dataclasses.replace(hema_cobra.QUICK, **change)
    with pytest.raises(InputError, match=match):
        hema_cobra.run(cfg, key=jax.random.key(0))


def test_no_object_and_a_diverged_net_are_results_not_crashes():
    world = _world()
    scene = random_pile(jax.random.key(0), n_objects=6)
    frame = world.render(jax.random.key(1), scene, world.mount(0.45))
    dark = frame._replace(images=jnp.zeros_like(frame.images))
    assert hema.locate(world, dark, z_source="truth")["status"] == "no_pick"
    # binjax's own locator: nothing located is a NO_PICK with the locator's reason
    loc = hema.locate(world, dark, z_source="binjax")
    assert (loc["status"], loc["reason"], loc["p_base"]) == ("no_pick", "no_candidate", None)
    # one bright square in both images: found; a net with NaN weights: bad_z, never NaN
    img = np.zeros(frame.images.shape, np.uint8)
    img[0, 30:60, 40:80] = 150
    img[1, 30:60, 22:62] = 150  # 18 px disparity: about 0.4 m at 128 x 96
    square = frame._replace(images=jnp.asarray(img))
    p = init_mlp(jax.random.key(0), n_hidden=5)
    bad = hema.NetResult(
        label="nan", n_hidden=5, tolerance=1e-3, params=type(p)(W1=p.W1 * np.nan, W2=p.W2),
        feature_scale=np.stack([np.zeros(10), np.ones(10)]), epochs=0, converged=False,
        sse=math.nan, sse_history=np.zeros(1), train_time_s=0.0, z_pred=np.zeros(1),
        z_true=np.zeros(1), scaled_err=np.zeros(1), success=np.zeros(1, bool),
        z_scale=(0.25, 0.5),
    )  # fmt: skip
    loc = hema.locate(world, square, z_source="net", net=bad)
    assert loc["status"] == "bad_z" and loc["p_base"] is None
    st = hema.locate(world, square, z_source="stereo")
    assert st["status"] == "ok" and 0.3 < st["z_m"] < 0.5
    flat = frame._replace(images=jnp.asarray(np.stack([img[0], img[0]])))  # zero disparity
    assert hema.locate(world, flat, z_source="stereo")["status"] == "bad_z"


def test_depth_data_is_deterministic_per_key():
    world = _world(depth_masks="truth")
    a = hema.render_dataset(jax.random.key(3), world, 2, desc="a")
    b = hema.render_dataset(jax.random.key(3), world, 2, desc="b")
    c = hema.render_dataset(jax.random.key(4), world, 2, desc="c")
    for s, t in zip(a, b, strict=True):
        np.testing.assert_array_equal(s["features"], t["features"])
        assert s["z"] == t["z"]
    assert a[0]["z"] != c[0]["z"]


def _check_quick(mod, reproduce_quick):
    """The claims and the report of ``binjax reproduce NAME --quick`` (key 0; the session's
    one run, shared with the end-to-end test), read back from what it wrote."""
    out = reproduce_quick(mod.NAME)
    body = json.loads((out / "results.json").read_text())
    res = types.SimpleNamespace(results=body, metrics=body["metrics"],
                                markdown=(out / "report.md").read_text())  # fmt: skip
    hold = res.results["claims"]["hold"]
    assert hold and all(hold.values()), res.results["claims"]["text"]
    for text in res.results["claims"]["text"].values():
        assert text in res.markdown  # the report states the claim the test checks
    assert REQUIRED <= set(res.metrics)
    m = res.metrics
    assert m["train_epochs"]["paper"] == mod.PAPER.epochs
    assert 0 <= m["depth_success_rate"]["value"] <= 1
    assert math.isfinite(m["z_error_mm_mean"]["value"])
    for fig in ("bin", "atot_vs_otsu", "error_vs_epoch", "z_errors", "pick_runs"):
        assert (out / "figures" / f"{mod.NAME}-{fig}.png").stat().st_size > 0
        assert f"figures/{mod.NAME}-{fig}.png" in res.markdown
    picks = res.results["picks"]["net"]
    assert len(picks["picked_per_bin"]) == mod.QUICK.n_bins
    for a in picks["attempts"]:  # never a NaN pick
        assert a["outcome"] in hema.PICK_OUTCOMES
        if "p_base" in a:
            assert np.all(np.isfinite(a["p_base"]))
    assert body["experiment"] == mod.NAME and body["config"]["paper"] == mod.QUICK.paper
    assert set(body["metrics"]["depth_success_rate"]) == {"value", "paper", "unit"}
    assert (out / mod.NAME / "export.json").is_file()
    _check_binjax_row(mod, res, body)
    _check_counts(mod, res, body)
    return res


def _check_binjax_row(mod, res, body):
    """The "binjax" row (module docstring's claim): its metrics, its attempts, its rate."""
    for name, unit in (("picked_per_bin_mean_binjax", "objects (the run going on after a"
                        " failure)"),
                       ("picked_per_bin_mean_binjax_stop_at_failure",
                        "objects (before the first failure)"),
                       ("pick_success_rate_binjax", "fraction (of pick attempts)")):  # fmt: skip
        assert body["metrics"][name]["paper"] is None and body["metrics"][name]["unit"] == unit
    pk = res.results["picks"]["binjax"]
    assert len(pk["picked_per_bin"]) == mod.QUICK.n_bins
    for a in pk["attempts"]:
        assert a["outcome"] in hema.PICK_OUTCOMES
        if a["outcome"] == "no_pick":
            assert a["reason"] in ("no_candidate", "no_texture", "no_plane")
        else:
            assert np.all(np.isfinite(a["p_base"])) and 0 <= a["tilt_deg"] < 90
    rate = res.metrics["pick_success_rate_binjax"]["value"]
    ok = [a["outcome"] == "picked" for a in pk["attempts"]]
    assert rate == sum(ok) / len(ok)
    assert res.metrics["picked_per_bin_mean_binjax"]["value"] == np.mean(pk["picked_per_bin"])
    # both counts recomputed from the attempts: every success, and those before a failure
    stop = res.metrics["picked_per_bin_mean_binjax_stop_at_failure"]["value"]
    assert stop == np.mean(pk["picked_per_bin_stop_at_failure"])
    net = res.results["picks"]["net"]["attempts"]
    net_rate = sum(a["outcome"] == "picked" for a in net) / len(net)
    n = k = 0  # the claim's count: each bin's attempts up to its first failure
    for b in range(mod.QUICK.n_bins):
        outs = [a["outcome"] for a in pk["attempts"] if a["bin"] == b]
        lead = next((i for i, o in enumerate(outs) if o != "picked"), len(outs))
        n, k = n + min(lead + 1, len(outs)), k + lead
    rate_stop = res.metrics["pick_success_rate_binjax_stop_at_failure"]["value"]
    assert rate_stop == k / n
    assert rate >= mod.CLAIMS.pick_binjax_rate_min and rate > net_rate


def _check_counts(mod, res, body):
    """Every row is counted as the papers count (n_objects attempts per bin, the run going
    on after a failure, the failed block nudged) and by the stop-at-first-failure rule, from
    the same attempts; both readings of the test set and the other worlds are reported."""
    cfg = mod.QUICK
    for src, pk in res.results["picks"].items():
        ok_all = n_all = 0
        for b in range(cfg.n_bins):
            att = [a for a in pk["attempts"] if a["bin"] == b]
            outs = [a["outcome"] for a in att]
            assert len(outs) == cfg.n_objects or outs.count("picked") == cfg.n_objects
            assert pk["picked_per_bin"][b] == outs.count("picked")
            lead = next((i for i, o in enumerate(outs) if o != "picked"), len(outs))
            assert pk["picked_per_bin_stop_at_failure"][b] == lead
            assert all(("nudged" in a) == (a["outcome"] != "picked") for a in att)
            ok_all, n_all = ok_all + outs.count("picked"), n_all + len(outs)
        m = body["metrics"]
        assert m[f"pick_success_per_attempt_{src}"]["value"] == ok_all / n_all
        assert m[f"picked_per_bin_mean_continuing_{src}"]["value"] == np.mean(pk["picked_per_bin"])
        lo, hi = pk["per_attempt"][1:]
        assert lo <= ok_all / n_all <= hi
    assert body["metrics"]["picked_per_bin_mean_continuing_net"]["paper"] == mod.PAPER.picked
    lo, hi = res.results["paper_single_bin"]["wilson"]
    assert lo < mod.PAPER.picked / cfg.n_objects < hi
    for name in ("depth_success_rate_in_sample", "depth_success_rate_new"):
        assert 0 <= body["metrics"][name]["value"] <= 1
    headline = "in_sample" if cfg.test_includes_train else "new"
    assert body["metrics"]["depth_success_rate"]["value"] == pytest.approx(
        body["metrics"][f"depth_success_rate_{headline}"]["value"]
    )
    for w in cfg.compare_worlds:
        for name in (
            "depth_success_rate_in_sample",
            "depth_success_rate_new",
            "pick_success_per_attempt_net",
            "picked_per_bin_mean_continuing_net",
        ):
            assert math.isfinite(body["metrics"][f"world_{w}_{name}"]["value"])  # fmt: skip
        assert w in res.markdown
    # the report's verdict repeats the claims' own sentences and whether they hold
    verdict = res.markdown.split("### What reproduces, what does not, and why", 1)[1]
    claims = res.results["claims"]
    for name, text in claims["text"].items():
        if name.startswith(("atot_", "depth_success", "heldout", "pick_")):
            assert f"{text} ({'holds' if claims['hold'][name] else 'FAILS'})" in verdict, name


@pytest.mark.slow
@pytest.mark.xdist_group("hema-cobra")  # with test_pick_e2e: one quick run per session
def test_hema_cobra_quick_makes_its_claims(reproduce_quick):
    res = _check_quick(hema_cobra, reproduce_quick)
    assert len(res.results["depth"]) == 2  # Table 1's and the text's readings


@pytest.mark.slow
@pytest.mark.xdist_group("hema-scara")
def test_hema_scara_quick_makes_its_claims(reproduce_quick):
    res = _check_quick(hema_scara, reproduce_quick)
    assert len(res.results["depth"]) == 1


# ----------------------------------------------------- the re-read's four bugs, one test each
def test_a_right_blob_on_another_block_is_not_on_top():
    """Both blobs must lie on the topmost block: the left one alone on it (the old check,
    ``object_at(left) == topmost``) lets a right blob on a neighbour through, and the
    two centroids then triangulate a point between the blocks."""
    world = _world()
    low = ((-0.05, 0.0, 0.0125), 0.0, (0.06, 0.04, 0.025), 0.0)
    high = ((0.05, 0.0, 0.0250), 0.0, (0.06, 0.04, 0.050), 0.0)
    scene = _box_scene([low, high])
    frame = world.render(jax.random.key(0), scene, world.mount(0.45))
    m0, m1 = np.asarray(frame.mask[0]), np.asarray(frame.mask[1])
    on_high_left = np.argwhere(m0 == 2)[len(np.argwhere(m0 == 2)) // 2][::-1]
    on_low_right = np.argwhere(m1 == 1)[len(np.argwhere(m1 == 1)) // 2][::-1]
    on_high_right = np.argwhere(m1 == 2)[len(np.argwhere(m1 == 2)) // 2][::-1]
    top = int(hema_topmost(scene))
    assert top == 1 and hema.object_at(frame, on_high_left) == top  # the old check passes
    assert not hema.blobs_on_top(frame, scene, on_high_left, on_low_right)
    assert hema.blobs_on_top(frame, scene, on_high_left, on_high_right)


def hema_topmost(scene):
    from binjax.synth import topmost

    return topmost(scene)


def test_ray_centroids_remove_the_distortion_bias_of_pixel_means():
    """A fronto-parallel 60 x 40 mm face, densely sampled (201 x 201 points, so no mask
    quantisation) and projected through the true, distorted rig: the mean of its pixels,
    triangulated, is biased in depth by 0.14-0.34 mm here; the mean of its rays
    (``binjax.camera.ray_centroid``) by 0.03 mm (camera 1 sees the face slightly
    obliquely). Reference: the face's known depth."""
    world = _world(scale=1.0)
    c0, c1 = world.rig.cameras
    T10 = np.asarray(T_from_rt(jnp.asarray(c1.rt_cam_ref, jnp.float64)))
    g = np.linspace(-0.5, 0.5, 201)
    for cx, cy, z in ((0.0, 0.0, 0.425), (0.1, 0.07, 0.3), (-0.1, -0.05, 0.45)):
        X, Y = np.meshgrid(g * 0.06 + cx, g * 0.04 + cy)
        P0 = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], -1)
        P1 = P0 @ T10[:3, :3].T + T10[:3, 3]
        q = [np.asarray(project(jnp.asarray(P), c.intrinsics, lensmodel=c.lensmodel))
             for P, c in ((P0, c0), (P1, c1))]  # fmt: skip
        ray = [np.asarray(ray_centroid(qi, np.ones(len(qi)), c.intrinsics, lensmodel=c.lensmodel))
               for qi, c in zip(q, (c0, c1), strict=True)]  # fmt: skip
        err_pix = abs(hema.triangulate_z(world, q[0].mean(0), q[1].mean(0)) - z)
        err_ray = abs(hema.triangulate_z(world, *ray) - z)
        assert err_pix > 1e-4 and err_ray < 5e-5, (err_pix, err_ray)


def test_fallback_centroids_use_the_top_face_only():
    """The true-mask fallback's centroids come from the top face's pixels: a tilted block
    shows a side face, whose pixels pulled the old whole-mask centroid off the face and
    its triangulated depth by millimetres."""
    world = _world(scale=1.0)
    h = 0.45
    tilted = ((0.03, 0.02, 0.03), 0.5, (0.06, 0.04, 0.025), 0.35)
    scene = _box_scene([tilted])
    frame = world.render(jax.random.key(0), scene, world.mount(h))
    _, cl, cr = hema.truth_features(world, frame, scene, 0)
    face = int(np.asarray(top_face_of(scene))[0])
    assert np.asarray(frame.face[0])[int(round(cl[1])), int(round(cl[0]))] == face
    tr = hema.frame_truth(world, scene, frame)
    whole = [np.argwhere(np.asarray(frame.mask[c]) == 1)[:, ::-1].mean(0) for c in (0, 1)]
    err_new = abs(hema.triangulate_z(world, cl, cr) - tr["z"])
    err_old = abs(hema.triangulate_z(world, *whole) - tr["z"])
    assert err_new < 1e-3 and err_old > 2e-3, (err_new, err_old)


def top_face_of(scene):
    from binjax.synth import top_face

    return top_face(scene)


def test_blocks_tied_for_topmost_are_all_the_topmost():
    """Identical blocks lying flat are equally high: a blob on either is on "the topmost
    block" (``topmost`` alone names the first slot, so the old check failed the other)."""
    world = _world()
    a = ((-0.05, 0.0, 0.0125), 0.0, (0.06, 0.04, 0.025), 0.0)
    b = ((0.05, 0.02, 0.0125), 0.3, (0.06, 0.04, 0.025), 0.0)
    scene = _box_scene([a, b])
    frame = world.render(jax.random.key(0), scene, world.mount(0.45))
    m0, m1 = np.asarray(frame.mask[0]), np.asarray(frame.mask[1])
    ql = np.argwhere(m0 == 2).mean(0)[::-1]
    qr = np.argwhere(m1 == 2).mean(0)[::-1]
    assert int(hema_topmost(scene)) == 0 and hema.object_at(frame, ql) == 1  # old: not on top
    assert hema.blobs_on_top(frame, scene, ql, qr)
    tr = hema.frame_truth(world, scene, frame)
    assert tr["ties"] == [0, 1]
    assert abs(hema.frame_truth(world, scene, frame, k=1)["z"] - (0.45 - 0.025)) < 1e-4
