"""binjax.viz: a rendered scene logged to a rerun .rrd file."""

import jax
import numpy as np
import pytest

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


def test_show_feeds_a_saved_recording_to_the_notebook_viewer(tmp_path, capsys):
    """``viz.show``: the file goes through rerun's own .rrd loader into a recording of its own
    (here saved again, so the test can see the data arrive: the copy holds at least the
    original's bytes); a missing file is one clear error."""
    import rerun as rr

    from binjax import viz

    src = tmp_path / "a.rrd"
    with viz.recording(src) as rec:
        rec.log("world/pts", rr.Points3D(np.arange(3000, dtype=float).reshape(-1, 3)))
    copy = rr.RecordingStream("copy", make_default=False, make_thread_default=False)
    copy.save(tmp_path / "b.rrd")
    copy.log_file_from_path(src)
    copy.flush()
    copy.disconnect()
    assert (tmp_path / "b.rrd").stat().st_size >= src.stat().st_size
    viz.show(src)  # outside a notebook: the widget's text form
    assert "Viewer" in capsys.readouterr().out
    with pytest.raises(FileNotFoundError, match="no recording"):
        viz.show(tmp_path / "missing.rrd")
