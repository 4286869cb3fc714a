"""The runtime's ``sorting`` kind (paper 003's line in numpy + OpenCV) against the JAX path it
twins, the belt tracking of the Picker and the link, and the line served end to end: the
quick run's export -> ``binjax serve`` -> ``binjax robot-sim --belt``."""

import json
import math
import time

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import serve_and_simulate

from binjax.base import check_pick, invert_T
from binjax.classify import choose_cells, decide, fit_lda
from binjax.cli import main
from binjax.errors import InputError
from binjax.experiments import faibish as F
from binjax.experiments.faibish._export import sort_frame
from binjax.experiments.faibish._observe import _empty_scene, _render, describe_object
from binjax.recycle import (
    fundamental_matrix,
    object_masks,
    pair_objects,
    plane_centroid_stereo,
    reference_frames,
    yaw_on_plane,
)
from binjax.runtime import CameraNP, pose_from_wire
from binjax.runtime import _sorting as S
from binjax.synth import rig, sort_frames, sort_objects
from binjax.vision import fundamental_from_projections

pytestmark = pytest.mark.xdist_group("faibish")  # the quick run and the compiled belt render

CFG = F.SMOKE


def _base_cams(r, T_base_cam0):
    """The rig's cameras placed in the base frame, as binjax.camera models (JAX path)."""
    from binjax.base import T_from_rt, rt_from_T
    from binjax.camera import CameraModel

    T0 = invert_T(T_base_cam0)
    out = []
    for c in r.cameras:
        T = T_from_rt(c.rt_cam_ref) @ T0
        out.append(CameraModel(c.lensmodel, np.asarray(c.intrinsics), c.imagersize, rt_from_T(T)))
    return tuple(out)


@pytest.fixture(scope="module")
def belt():
    """Three rendered belt frames of the faibish rig (BGR), their references, the rig in
    both forms and a Fisher model fitted on rendered objects' features."""
    r = rig("faibish")
    T_base_cam0 = np.asarray(r.T_mount_cam0)  # a fixed rig: the mount is the base
    key = jax.random.key(5)
    k_ref, k_obj, k_lay, k_img = jax.random.split(key, 4)
    refs = [_render(k, _empty_scene(), r, CFG)[0] for k in jax.random.split(k_ref, 2)]
    ref = [cv2.cvtColor(reference_frames([x[c] for x in refs]), cv2.COLOR_RGB2BGR) for c in (0, 1)]
    objs = sort_objects(k_obj, 12)
    frames = sort_frames(k_lay, objs, per_frame=4)
    imgs = []
    for fr, k in zip(frames, jax.random.split(k_img, len(frames)), strict=True):
        im, _ = _render(k, fr.scene, r, CFG)
        imgs.append([cv2.cvtColor(im[c], cv2.COLOR_RGB2BGR) for c in (0, 1)])
    rng = np.random.default_rng(0)
    X = np.concatenate([rng.normal(size=(60, 11)) * [1e4, 500, 1, 50, *[1] * 7],
                        rng.normal(size=(60, 3)) * 50 + 128], 1)  # fmt: skip
    y = np.repeat(np.arange(5), 12)
    X[:, 4:] += y[:, None] * 0.7  # separable enough that some costs exceed 1.2
    lda = fit_lda(X, y, shrinkage=0.1)
    cams_np = [CameraNP(c.lensmodel, np.asarray(c.intrinsics, float), tuple(c.imagersize),
                        np.asarray(c.rt_cam_ref, float)) for c in r.cameras]  # fmt: skip
    return {
        "rig": r, "T_base_cam0": T_base_cam0, "refs": ref, "frames": imgs, "lda": lda,
        "cams": _base_cams(r, T_base_cam0), "cams_np": cams_np,
        "bcams": S.base_cameras(cams_np, T_base_cam0),
    }  # fmt: skip


def test_host_steps_equal_the_jax_steps(belt):
    """Pairing, centroid stereo, plane-centroid stereo, yaw, footprint and the 11 features of
    every paired object of three rendered frames: numpy twin == JAX path."""
    seg = F._export.segment_options(CFG)
    cams, bc = belt["cams"], belt["bcams"]
    F_jax = fundamental_matrix(cams)
    F_np = fundamental_from_projections(bc[0].P, bc[1].P)  # the runtime's base-frame cameras
    np.testing.assert_allclose(F_np / np.linalg.norm(F_np), F_jax / np.linalg.norm(F_jax) *
                               np.sign(F_jax.ravel()[0] * F_np.ravel()[0]), atol=1e-9)  # fmt: skip
    n = 0
    for left, right in belt["frames"]:
        om = [object_masks(im, belt["refs"][c], options=seg) for c, im in enumerate((left, right))]
        pairs = pair_objects(om[0], om[1], cams, F_jax)
        assert S.pair_np(om[0], om[1], bc, F_np) == pairs
        gray = np.mean(left, axis=2).round().astype(np.uint8)
        for a, b in pairs:
            cl = om[0].centroids[a - 1]
            d = describe_object(cams, om, a, b, left, levels=CFG.levels, bgr=True)
            masks = (om[0].labels == a, om[1].labels == b)  # whole images: the crops' check
            p = S.plane_centroid_np(bc, masks)
            np.testing.assert_allclose(p, d["p_base"], atol=1e-9)  # m: 1 nm
            np.testing.assert_allclose(plane_centroid_stereo(cams, masks), p, atol=1e-9)
            assert S.yaw_np(bc[0], cl, d["theta"], p[2]) == pytest.approx(d["yaw"], abs=1e-9)
            np.testing.assert_allclose(S.features_np(gray, masks[0], levels=CFG.levels),
                                       d["features"], rtol=1e-10, atol=1e-12)  # fmt: skip
            n += 1
    assert n >= 6, f"only {n} paired objects in the three frames"
    # moments' axis: the fallback where a blob has no straight edge
    m = np.zeros((40, 60), bool)
    cv2.ellipse(m.view(np.uint8), (30, 20), (20, 8), 25, 0, 360, 1, -1)
    from binjax.recycle import moment_orientation

    assert S.moment_angle(m) == pytest.approx(float(moment_orientation(m)), abs=1e-12)
    # yaw on the plane through the true rig
    assert yaw_on_plane(cams[0], np.array([300.0, 200.0]), 0.3, 0.01) == pytest.approx(
        S.yaw_np(bc[0], [300.0, 200.0], 0.3, 0.01), abs=1e-9
    )


def test_decision_and_cells_equal_the_jax_ones(belt):
    lda = belt["lda"]
    w = F._export.lda_weights(lda)
    rng = np.random.default_rng(3)
    X = np.concatenate([rng.normal(size=(200, 11)) * [1e4, 500, 1, 50, *[1] * 7],
                        rng.normal(size=(200, 3)) * 50 + 128], 1)  # fmt: skip
    X[:5, 3] = np.nan
    dec = decide(lda, X, threshold=1.2)
    got = [S.decide_np(w, x, 1.2) for x in X]
    np.testing.assert_array_equal([g[0] for g in got], np.asarray(dec.label))
    np.testing.assert_allclose([g[1] for g in got], np.asarray(dec.cost), rtol=1e-10)
    assert np.any(np.asarray(dec.cost) >= 1.2) and np.any(np.asarray(dec.cost) < 1.2)
    for f in rng.uniform(20, 200, size=(100, 2)).tolist() + [[np.nan, 90.0]]:
        c = choose_cells(jnp.asarray(f))
        on, n = S.cells_np(f, (60.0, 60.0))
        assert on == np.asarray(c.on).tolist() and n == int(c.n_cells)


def test_sorting_locate_equals_sort_frame(belt):
    """The whole frame: the runtime's objects (order, labels, picks, poses) are the JAX
    path's (``binjax.experiments.faibish._export.sort_frame``)."""
    cfg = F._export.pipeline_config(CFG, 0.6)
    w = {"reference_left": belt["refs"][0], "reference_right": belt["refs"][1],
         **F._export.lda_weights(belt["lda"])}  # fmt: skip
    tr = {"T_base_cam0": belt["T_base_cam0"]}
    n_obj = 0
    for left, right in belt["frames"]:
        got = S.sorting_locate(left, right, config=cfg, weights=w, cameras=belt["cams_np"],
                               transforms=tr)["objects"]  # fmt: skip
        want = sort_frame((left, right), belt["refs"], belt["cams"], belt["lda"], CFG)
        assert [o["label"] for o in got] == [o["label"] for o in want]
        assert [o["pick"] for o in got] == [o["pick"] for o in want]
        for g, e in zip(got, want, strict=True):
            if e["T_base_tool"] is not None:
                np.testing.assert_allclose(g["T_base_tool"], e["T_base_tool"], atol=1e-9)
                assert g["cells"] == e["cells"]
        n_obj += len(got)
    assert n_obj >= 8
    # bad input: a gray image; a bundle without its references
    gray = cv2.cvtColor(belt["frames"][0][0], cv2.COLOR_BGR2GRAY)
    with pytest.raises(InputError, match="colour"):
        S.sorting_locate(gray, gray, config=cfg, weights=w, cameras=belt["cams_np"],
                         transforms=tr)  # fmt: skip
    with pytest.raises(InputError, match="reference_left"):
        S.sorting_locate(*belt["frames"][0], config=cfg, weights={}, cameras=belt["cams_np"],
                         transforms=tr)  # fmt: skip
    empty = S.sorting_locate(belt["refs"][0], belt["refs"][1], config=cfg, weights=w,
                             cameras=belt["cams_np"], transforms=tr)  # fmt: skip
    assert not empty["found"] and "empty belt" in empty["reason"] and empty["objects"] == []


# ------------------------------------------------------------------ served end to end
@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, faibish_quick):
    """The quick run's run directory (``binjax reproduce faibish --quick`` writes the same)."""
    out = tmp_path_factory.mktemp("faibish-run")
    for name, write in faibish_quick.run_files.items():
        write(out / name)
    return out


def test_line_served_over_the_link_to_a_robot_on_a_belt(tmp_path, run_dir):
    """Export the run, serve its belt frames, let the simulated robot track the belt: every
    pick is the runtime's pose moved along the belt to its pose_time, lies in the pick zone,
    and the robot's verdicts are check_pick's on the moved truth."""
    bundle = tmp_path / "bundle"
    assert main(["export", "--from", str(run_dir), "--out", str(bundle)]) == 0
    frames = run_dir / "frames"
    spec = json.loads((run_dir / "export.json").read_text())
    v = np.asarray(spec["pipeline"]["config"]["belt"]["velocity_m_s"])
    lo, hi = (np.asarray(spec["safety"][k]) for k in ("box_min_m", "box_max_m"))
    log = tmp_path / "sim.json"
    sim_args = ["--bin-from", frames, "--belt", *v, "--reach", "0.6", "--idle", "5", "--log", log]
    sim = serve_and_simulate(bundle, frames, sim_args, timeout_s=300)
    assert sim.returncode == 0, sim.stderr
    res = json.loads(log.read_text())
    picks = res["picks"]
    assert res["anomalies"] == [] and res["duplicates"] == []
    truth = json.loads((frames / "truth.json").read_text())["frames"]
    handled = {p["frame"] for p in picks} | {p["frame"] for p in res["no_picks"]}
    assert handled == {t["name"] for t in truth}
    assert len(picks) >= 4, f"only {len(picks)} picks from {len(truth)} frames"
    by_name = {t["name"]: t["objects"] for t in truth}
    for p in picks:
        T = pose_from_wire(p["pose"], "mm_zyz_deg")
        assert np.all(T[:3, 3] >= lo - 1e-9) and np.all(T[:3, 3] <= hi + 1e-9)
        # the robot's own check, redone: tracked pose and truth moved to the touch time
        Tt = T.copy()
        Tt[:3, 3] += v * (p["t_touch"] - p["pose_time"])
        moved = [{**o, "T_base_obj": (np.asarray(o["T_base_obj"]) + np.pad(
            (v * (p["t_touch"] - p["capture_time"]))[:, None], ((0, 1), (3, 0)))).tolist()}
            for o in by_name[p["frame"]]]  # fmt: skip
        ok, _ = check_pick(moved, Tt)
        assert ok == (p["outcome"] == "picked"), p
    # the summary counts as the log says: success among the picks, paper among the picked
    picked = [p for p in picks if p["outcome"] == "picked"]
    assert res["success_rate"] == pytest.approx(len(picked) / len(picks))
    flags = [o["paper"] for p in picked for o in by_name[p["frame"]] if o["id"] == p["object"]]
    assert len(flags) == len(picked)  # every picked object is a truth object with its flag
    assert res["purity"] == (pytest.approx(sum(flags) / len(flags)) if flags else None)


# ------------------------------------------------------------------ belt bookkeeping
class _BeltSource:
    """Records of one pair's picks on a belt, each valid until its given time."""

    def __init__(self, valid_until):
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        self.recs = [
            {"ok": True, "T_base_tool": T, "frame": "0000", "object": k,
             "capture_time": time.time(), "pose_time": time.time(), "valid_until": vu,
             "belt_velocity_m_s": [0.1, 0.0, 0.0]}
            for k, vu in enumerate(valid_until)
        ]  # fmt: skip

    def next_pick(self):
        return self.recs.pop(0) if self.recs else None


def test_a_pick_that_left_the_envelope_is_neither_offered_nor_reoffered():
    from binjax.runtime import PickService

    now = time.time()
    svc = PickService(_BeltSource([now - 0.01, now + 0.3, now + 60.0]), max_age_s=60.0)
    first = svc.request("r")  # object 0 left the envelope before it was offered
    assert first["type"] == "NO_PICK" and first["reason"].startswith("left_envelope")
    assert first["object"] == 0
    offer = svc.request("r")  # object 1: offered, then not acknowledged in time
    assert offer["type"] == "PICK" and offer["record"]["object"] == 1
    assert svc.request("r")["reoffered"]  # still inside: offered again
    time.sleep(0.35)
    gone = svc.request("r")
    assert gone["type"] == "NO_PICK" and gone["reason"].startswith("left_envelope")
    assert svc.results[offer["record"]["pick_id"]] == "expired"
    nxt = svc.request("r")
    assert nxt["type"] == "PICK" and nxt["record"]["object"] == 2
    assert nxt["record"]["belt_velocity_m_s"] == [0.1, 0.0, 0.0]


def test_picker_tracks_the_belt_and_knows_when_a_point_leaves_the_box(run_dir, tmp_path):
    """The pose sent is the capture pose moved v (now + lead - capture); valid_until is the
    box exit along v, by hand."""
    from binjax.runtime import Picker, read_bundle

    bundle = tmp_path / "b"
    assert main(["export", "--from", str(run_dir), "--out", str(bundle)]) == 0
    pk = Picker(read_bundle(bundle), max_age_s=math.inf)
    v, lead = pk.belt_v, pk.lead_s
    lo, hi = pk.bundle.box_min_m, pk.bundle.box_max_m
    p = 0.5 * (lo + hi)
    assert v[0] > 0 and v[1] == v[2] == 0
    assert pk.valid_until(p, 100.0) == pytest.approx(100.0 + (hi[0] - p[0]) / v[0], abs=1e-9)
    T = np.diag([1.0, -1.0, -1.0, 1.0])
    T[:3, 3] = p
    rec = pk._record({"found": True, "T_base_tool": T.tolist()}, 1000.0, 1002.0)
    np.testing.assert_allclose(rec["T_base_tool"][0][3], p[0] + v[0] * (2.0 + lead), atol=1e-12)
    assert rec["pose_time"] == pytest.approx(1002.0 + lead)
    assert rec["ok"]
    late = pk._record({"found": True, "T_base_tool": T.tolist()}, 1000.0, 1000.0 + 60.0)
    assert not late["ok"] and late["reason"].startswith("outside_envelope")  # carried past x
