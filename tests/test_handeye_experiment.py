"""``binjax.experiments.handeye`` on ViSP's Franka sets and the synthetic arm; ViSP camera XML."""

import dataclasses
import json
import re
from pathlib import Path

import jax
import numpy as np
import pytest

from binjax.cli import main
from binjax.errors import InputError
from binjax.experiments import handeye
from binjax.io import read_visp_camera

VISP = Path(__file__).resolve().parents[1].parent / "shared" / "realdata" / "visp_franka_handeye"


def _need(path: Path) -> Path:
    if not path.is_dir():
        pytest.skip(f"real data not available: {path} does not exist")
    return path


def test_read_visp_camera_matches_the_xml_text():
    xml = _need(VISP / "eye-to-hand") / "franka_camera.xml"
    text = xml.read_text()
    keys = ("px", "py", "u0", "v0", "kud")
    tag = {k: float(re.search(f"<{k}>([^<]+)</{k}>", text).group(1)) for k in keys}
    cam = read_visp_camera(xml)
    assert cam.lensmodel == "opencv5" and cam.imagersize == (640, 480)
    want = [tag["px"], tag["py"], tag["u0"], tag["v0"], tag["kud"], 0, 0, 0, 0]
    np.testing.assert_array_equal(np.asarray(cam.intrinsics), want)


def test_read_visp_camera_bad_files(tmp_path):
    bad = tmp_path / "cam.xml"
    bad.write_text("<root><camera><image_width>640</image_width><image_height>480</image_height>"
                   "<model><type>perspectiveProjWithoutDistortion</type>"
                   "<px>600</px><py>600</py><u0>320</u0></model></camera></root>")  # fmt: skip
    with pytest.raises(InputError, match="<v0> is missing"):
        read_visp_camera(bad)
    bad.write_text("<root><nothing/></root>")
    with pytest.raises(InputError, match="no <camera>"):
        read_visp_camera(bad)
    bad.write_text("not xml <")
    with pytest.raises(InputError, match="not valid XML"):
        read_visp_camera(bad)


@pytest.mark.slow
def test_experiment_quick_makes_the_issue_claims():
    """The ViSP eye-in-hand claim (chain RMS <= 4.6 px, below every closed form) and the
    synthetic claims, as the report states them; the LOO claim is reported, not asserted
    (see tests/test_handeye.py's strict xfail)."""
    cfg = dataclasses.replace(handeye.QUICK, data=_need(VISP), trials=2)
    res = handeye.run(cfg, key=jax.random.key(0))
    eih = res.metrics["eye_in_hand_chain_rms_px"]["value"]
    assert eih <= handeye.CLAIM_CHAIN_RMS_PX
    assert eih < res.metrics["eye_in_hand_best_closed_form_rms_px"]["value"]
    assert res.results["claims"]["chain_rms_px_below_4.6"] is True
    assert f"{eih:.3f}" in res.markdown
    closed = res.results["real"]["eye-in-hand"]["closed_form"]
    assert set(closed) == {"TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI"}
    assert res.metrics["eye_to_hand_chain_rms_px"]["value"] < 6.0
    assert res.metrics["synthetic_rotation_error_deg_max"]["value"] < handeye.CLAIM_TOL_DEG
    assert res.metrics["synthetic_translation_error_mm_max"]["value"] < handeye.CLAIM_TOL_MM
    assert res.results["scara"]["without_height"] is not None
    assert res.metrics["scara_translation_error_mm"]["value"] < handeye.CLAIM_TOL_MM
    assert {"per_view", "residuals"} <= set(res.figures) and "chain.rrd" in res.files


@pytest.mark.slow
def test_reproduce_handeye_without_real_data(tmp_path, capsys):
    out = tmp_path / "rep"
    cfg = dataclasses.replace(handeye.QUICK, data=None, trials=2)
    res = handeye.run(cfg, key=jax.random.key(1))
    assert "skipped" in res.markdown and not res.figures
    # the CLI path: one named experiment writes its own results.json form
    rc = main(["reproduce", "handeye", "--quick", "--out", str(out), "--data", str(_need(VISP))])
    assert rc == 0
    body = json.loads((out / "results.json").read_text())
    assert body["experiment"] == "handeye" and "eye_in_hand_chain_rms_px" in body["metrics"]
    assert (out / "handeye-chain.rrd").stat().st_size > 0
