"""binjax.viz: a rendered scene logged to a rerun .rrd file."""

import jax
import numpy as np

from binjax.synth import random_pile, render_stereo, rig, scale_rig
from binjax.viz import log_frame, log_scene, recording


def test_log_frame_writes_a_recording(tmp_path):
    r = scale_rig(rig("stereo70"), 0.25)
    scene = random_pile(jax.random.key(0), n_objects=4)
    f = render_stereo(jax.random.key(1), scene, r)
    path = tmp_path / "scene.rrd"
    with recording(path) as rec:
        log_frame(rec, scene, f, r, time=0, picks=(np.zeros((1, 3)), np.array([[0, 0, -1.0]])))
        log_scene(rec, scene, root="world/again", static=True)
    data = path.read_bytes()
    assert len(data) > 5_000
    assert data[:4] == b"RRF2"  # rerun's file magic
    for entity in (b"world/objects", b"world/cam0/image", b"world/depth_cam0", b"world/picks"):
        assert entity in data
