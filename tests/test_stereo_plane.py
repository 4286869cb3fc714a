"""The runtime's ``stereo_plane`` pipeline (numpy + OpenCV, no JAX) against the JAX locator.

Reference: ``binjax.pick.locate_top_face`` (JAX) on the same raw pairs of paper 002's
rendered world (the true rig, three 10-object bins), through the same rectification: every
pick the runtime would send equals the JAX pipeline's within 1e-6 relative (entries of
``T_base_tool``, relative to max(|entry|, 1e-3)), for the sparse (SIFT) and the dense (SGBM)
method. Bad input: blank images, images of another size than the bundle's rectification, a
bundle without its maps, a face steeper than the bundle allows.
"""

import dataclasses
import math
import time

import jax
import numpy as np
import pytest

from binjax.errors import InputError
from binjax.experiments._hema_export import safety_envelope
from binjax.experiments.dualarm import locate, render, true_cell
from binjax.experiments.dualarm._export import MAP_NAMES, MAX_TILT_RAD, pipeline_config
from binjax.export import write_bundle
from binjax.export._demo import blank_golden
from binjax.pick import LocateOptions
from binjax.runtime import Picker, check_envelope, read_bundle
from binjax.synth import bin_002, dualarm_pile


def _rel(a, b) -> float:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-3)))


@pytest.fixture(scope="module")
def world():
    cell = true_cell()
    frames = []
    for i in range(3):
        scene = dualarm_pile(jax.random.key(10 + i), n_objects=10)
        frames.append(render(jax.random.key(20 + i), scene, cell, light="ring_polarised"))
    return cell, frames


def _bundle(path, cell, options, **drop):
    weights = dict(zip(MAP_NAMES, (a for m in cell.maps for a in m), strict=True))
    for k in drop.get("weights", ()):
        weights.pop(k)
    write_bundle(
        path,
        cameras=cell.cameras,
        mount="base",
        transforms={"T_base_cam0": cell.T_base_cam0},
        pipeline={"kind": "stereo_plane", "config": pipeline_config(cell, options)},
        safety=safety_envelope(bin_002(), max_tilt_rad=MAX_TILT_RAD),
        weights=weights,
        golden=blank_golden(cell.cameras[0]),
    )
    return read_bundle(path)


@pytest.mark.parametrize("method", ["sift", "sgbm"])
def test_every_pick_equals_the_jax_pipelines(world, tmp_path, method):
    cell, frames = world
    opt = LocateOptions(depth_range_m=(0.70, 0.90), method=method)
    picker = Picker(_bundle(tmp_path / "b", cell, opt), max_age_s=math.inf)
    n_found = 0
    for frame in frames:
        top, _ = locate(cell, frame, opt)
        left, right = (np.asarray(frame.images[c], np.uint8) for c in (0, 1))
        pk = picker.pick(left, right, capture_time=time.time())
        assert pk["locate"]["found"] == top.found, (pk["reason"], top.reason)
        if not top.found:
            assert pk["reason"] == f"not_found: {top.reason}"
            continue
        n_found += 1
        assert _rel(pk["T_base_tool"], top.T_base_tool) <= 1e-6
        assert pk["locate"]["z_m"] > 0 and pk["ok"] == (pk["reason"] is None)
        assert pk["ok"] or pk["reason"].startswith(("outside_envelope", "tilted")), pk["reason"]
    assert n_found >= 2


def test_blank_or_mismatched_images_and_a_bundle_without_maps(world, tmp_path):
    cell, _ = world
    opt = LocateOptions(depth_range_m=(0.70, 0.90))
    b = _bundle(tmp_path / "b", cell, opt)
    blank = np.full((480, 640), 90, np.uint8)
    pk = Picker(b, max_age_s=math.inf).pick(blank, blank, capture_time=time.time())
    assert not pk["ok"] and pk["reason"] == "not_found: no_candidate"
    assert pk["T_base_tool"] is None
    small = np.zeros((240, 320), np.uint8)
    with pytest.raises(InputError, match=r"calibrated for \(640, 480\)"):
        Picker(b).pick(small, small, capture_time=time.time())
    nomaps = _bundle(tmp_path / "c", cell, opt, weights=("map1_y",))
    with pytest.raises(InputError, match="weights lack map1_y"):
        Picker(nomaps).pick(blank, blank, capture_time=time.time())


def test_the_envelope_allows_the_bundles_tilt_and_no_more():
    lo, hi = np.array([0.0, -0.2, 0.0]), np.array([0.4, 0.2, 0.12])

    def pose(tilt_deg):
        a = math.radians(tilt_deg)  # tool z = (sin a, 0, -cos a)
        T = np.eye(4)
        T[:3, :3] = np.array([[math.cos(a), 0, math.sin(a)], [0, -1, 0],
                              [math.sin(a), 0, -math.cos(a)]])  # fmt: skip
        T[:3, 3] = [0.2, 0.0, 0.05]
        return T

    assert check_envelope(pose(0), lo, hi, approach_height_m=0.1) is None
    assert check_envelope(pose(20), lo, hi, approach_height_m=0.1).startswith("tilted")
    assert check_envelope(pose(20), lo, hi, approach_height_m=0.1, max_tilt_rad=0.6) is None
    why = check_envelope(pose(50), lo, hi, approach_height_m=0.1, max_tilt_rad=0.6)
    assert why.startswith("tilted") and "50.0 deg" in why
    # the approach point (0.1 m back along the tool axis) must clear the bin's walls
    near_wall = pose(40)
    near_wall[:3, 3] = [0.01, 0.0, 0.05]
    why = check_envelope(near_wall, lo, hi, approach_height_m=0.1, max_tilt_rad=0.8)
    assert why.startswith("outside_envelope: the approach point's x")
    bad = pose(0)
    bad[:3, :3] *= 1.01
    assert check_envelope(bad, lo, hi, approach_height_m=0.1).startswith("nan")


def test_locate_options_round_trip_through_json():
    opt = LocateOptions(depth_range_m=(0.7, 0.9), method="sgbm", weights=(0.5, 0.3, 0.2))
    assert LocateOptions.from_json(opt.to_json()) == opt
    with pytest.raises(InputError, match="unknown locate option.*candidates.levls"):
        LocateOptions.from_json({**opt.to_json(), "candidates": {"levls": ["otsu"]}})


def test_a_face_narrower_than_min_face_is_not_picked_in_either_path(world, tmp_path):
    """``min_face_m``: the chosen face's shorter side, measured at its fitted plane, decides.
    Just below it the same face is picked; just above it, that face is no longer chosen
    (another one, or NO_PICK), in the JAX locator and the runtime alike."""
    cell, frames = world
    base = LocateOptions(depth_range_m=(0.70, 0.90), method="sgbm")
    top, _ = locate(cell, frames[0], base)
    assert top.found
    short = float(np.asarray(top.faces.sides_m)[top.index, 1])
    left, right = (np.asarray(frames[0].images[c], np.uint8) for c in (0, 1))
    for margin, same in ((-1e-4, True), (1e-4, False)):
        opt = dataclasses.replace(base, min_face_m=short + margin)
        got, _ = locate(cell, frames[0], opt)
        if same:
            np.testing.assert_allclose(got.T_base_tool, top.T_base_tool, rtol=0, atol=1e-12)
        else:
            sides = np.asarray(got.faces.sides_m)[:, 1] if got.faces is not None else []
            assert not got.found or got.index != top.index
            assert not got.found or sides[got.index] >= short + margin
        pk = Picker(_bundle(tmp_path / f"b{margin}", cell, opt), max_age_s=math.inf).pick(
            left, right, capture_time=time.time())  # fmt: skip
        assert pk["locate"]["found"] == got.found
        if got.found:
            assert _rel(pk["T_base_tool"], got.T_base_tool) <= 1e-6
        else:
            assert pk["reason"] == f"not_found: {got.reason}"
