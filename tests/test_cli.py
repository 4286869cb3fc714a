"""``binjax calibrate`` / ``target`` / ``reproduce``: outputs, and one clear error per bad input."""

import dataclasses
import json
import os
from pathlib import Path

import cv2
import mrcal
import numpy as np
import pytest

from binjax.cli import main


@pytest.fixture(scope="module")
def stereo_dir(tmp_path_factory):
    """A scratch folder of links to the OpenCV stereo pairs (the files stay in realdata)."""
    src = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
    src = src / "opencv_stereo_chessboard"
    if not src.is_dir():
        pytest.skip(f"real data not available: {src} does not exist")
    d = tmp_path_factory.mktemp("stereo")
    for f in sorted(src.glob("*.jpg")):
        os.symlink(f, d / f.name)
    return d


def _link(stereo_dir: Path, pattern: str, dest: Path, rename=lambda n: n):
    for f in sorted(stereo_dir.glob(pattern)):
        os.symlink(os.readlink(f), dest / rename(f.name))


def _run(args, capsys):
    rc = main(args)
    out, err = capsys.readouterr()
    return rc, out, err


def _calibrate_args(d, out, left="left*.jpg", right="right*.jpg", model="opencv5"):
    return [
        "calibrate",
        "--target",
        "chessboard_9x6_25mm",
        "--images",
        str(d / left),
        "--images",
        str(d / right),
        "--model",
        model,
        "--out",
        str(out),
    ]


def test_calibrate_writes_files_mrcal_and_opencv_read(stereo_dir, tmp_path, capsys):
    out = tmp_path / "cal"
    rc, text, _ = _run(_calibrate_args(stereo_dir, out), capsys)
    assert rc == 0
    assert "RMS" in text and "baseline" in text
    report = json.loads((out / "report.json").read_text())
    for key in (
        "rms_px",
        "rms_px_per_camera",
        "per_view",
        "outliers",
        "n_views_used",
        "failed_images",
        "model",
        "T_cam1_cam0",
        "baseline_m",
    ):
        assert key in report
    assert report["n_views_used"] == 13 and report["model"] == "opencv5"
    # OpenCV's own stereo_calib sample reports a baseline of about 83.4 mm on these images
    assert abs(report["baseline_m"] - 0.0834) < 0.002
    m1 = mrcal.cameramodel(str(out / "camera-1.cameramodel"))
    np.testing.assert_allclose(m1.intrinsics()[1], report["cameras"][1]["intrinsics"])
    T = np.array(report["T_cam1_cam0"])
    Rt = m1.extrinsics_Rt_fromref()
    np.testing.assert_allclose(Rt[:3], T[:3, :3], atol=1e-12)
    np.testing.assert_allclose(Rt[3], T[:3, 3], atol=1e-12)
    fs = cv2.FileStorage(str(out / "opencv.yml"), cv2.FILE_STORAGE_READ)
    assert fs.isOpened()
    np.testing.assert_allclose(fs.getNode("M2").mat()[0, 0], report["cameras"][1]["intrinsics"][0])
    np.testing.assert_allclose(fs.getNode("T").mat().ravel(), T[:3, 3], atol=1e-12)


def test_image_without_board_is_reported_not_fatal(stereo_dir, tmp_path, capsys):
    d = tmp_path / "imgs"
    d.mkdir()
    _link(stereo_dir, "*0[1-4].jpg", d)
    blank = np.full((480, 640), 128, np.uint8)
    cv2.imwrite(str(d / "left99.jpg"), blank)
    cv2.imwrite(str(d / "right99.jpg"), blank)
    out = tmp_path / "cal"
    rc, _, err = _run(_calibrate_args(d, out), capsys)
    assert rc == 0
    assert "left99.jpg" in err and "not found" in err
    report = json.loads((out / "report.json").read_text())
    assert any(f["name"].endswith("left99.jpg") for f in report["failed_images"])
    assert report["n_views_used"] == 4


@pytest.mark.parametrize(
    "case, message",
    [
        ("no_images", "no images match"),
        ("unreadable", "could be read"),
        ("unpaired", "do not pair"),
        ("two_views", "usable views"),
        ("unknown_model", "unknown lens model"),
        ("existing_out", "already holds files"),
    ],
)
def test_bad_input_one_clear_error_and_no_outdir(case, message, stereo_dir, tmp_path, capsys):
    d, out = tmp_path / "imgs", tmp_path / "cal"
    d.mkdir()
    model = "opencv5"
    if case == "unreadable":
        for name in ("left01.jpg", "right01.jpg", "left02.jpg", "right02.jpg"):
            (d / name).write_bytes(b"not an image")
    elif case == "unpaired":
        _link(stereo_dir, "left0[1-4].jpg", d)
        _link(stereo_dir, "right1[1-4].jpg", d, lambda n: n.replace("right1", "right2"))
    elif case in ("two_views", "existing_out", "unknown_model"):
        _link(stereo_dir, "*0[12].jpg", d)
        model = "opencv6" if case == "unknown_model" else model
    if case == "existing_out":
        out.mkdir()
        (out / "mine.txt").write_text("keep me")
    rc, _, err = _run(_calibrate_args(d, out, model=model), capsys)
    assert rc == 2
    assert err.count("binjax: error:") == 1 and message in err
    if case == "existing_out":
        assert [p.name for p in out.iterdir()] == ["mine.txt"]
    else:
        assert not out.exists()
    assert not any(p.name.startswith(".cal.") for p in tmp_path.iterdir())


@pytest.mark.parametrize(
    "yaml_text, field",
    [
        ("name: x\nkind: chessboard\ncols: 9\nrows: 6\n", "spacing_m"),
        ("name: x\nkind: chessboard\ncols: nine\nrows: 6\nspacing_m: 0.025\n", "cols"),
        ("name: x\nkind: hexagons\ncols: 9\nrows: 6\nspacing_m: 0.025\n", "kind"),
    ],
)
def test_bad_target_yaml_names_the_field(yaml_text, field, tmp_path, capsys):
    path = tmp_path / "target.yaml"
    path.write_text(yaml_text)
    out = tmp_path / "cal"
    args = ["calibrate", "--target", str(path), "--images", str(tmp_path / "*.jpg")]
    rc, _, err = _run([*args, "--out", str(out)], capsys)
    assert rc == 2 and field in err and not out.exists()


def test_target_render_and_list(tmp_path, capsys):
    out = tmp_path / "board.png"
    args = ["target", "render", "chessboard_9x6_25mm", "--dpi", "100", "--out", str(out)]
    rc, _, _ = _run(args, capsys)
    assert rc == 0
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    # 10 x 7 squares of 25 mm plus 10 mm margins, at 100 dots per inch
    assert img.shape == (round(0.195 / 0.0254 * 100), round(0.27 / 0.0254 * 100))
    rc, text, _ = _run(["target", "list"], capsys)
    assert rc == 0 and "charuco_7x5_30mm" in text


def test_resume_fingerprint_follows_config_seed_code_and_data(tmp_path):
    from binjax.experiments import calibration
    from binjax.experiments._report import fingerprint

    cfg = calibration.QUICK
    fp = fingerprint("calibration", cfg, seed=0, code="c")
    assert fp == fingerprint("calibration", cfg, seed=0, code="c")
    changed = [fingerprint("calibration", cfg, seed=1, code="c"),
               fingerprint("calibration", cfg, seed=0, code="d"),
               fingerprint("handeye", cfg, seed=0, code="c")]  # fmt: skip
    field = next(f.name for f in dataclasses.fields(cfg) if isinstance(getattr(cfg, f.name), int)
                 and not isinstance(getattr(cfg, f.name), bool))  # fmt: skip
    bumped = dataclasses.replace(cfg, **{field: getattr(cfg, field) + 1})
    changed.append(fingerprint("calibration", bumped, seed=0, code="c"))
    assert fp not in changed and len(set(changed)) == 4
    if "data" in {f.name for f in dataclasses.fields(cfg)}:  # a data folder by its files
        d = tmp_path / "data"
        d.mkdir()
        (d / "a.png").write_bytes(b"1")
        with_data = dataclasses.replace(cfg, data=d)
        fa = fingerprint("calibration", with_data, seed=0, code="c")
        (d / "b.png").write_bytes(b"2")
        assert fingerprint("calibration", with_data, seed=0, code="c") != fa


def test_reproduce_quick_writes_report(tmp_path, capsys):
    out = tmp_path / "reports"
    rc, _, _ = _run(["reproduce", "calibration", "--quick", "--out", str(out)], capsys)
    assert rc == 0
    results = json.loads((out / "results.json").read_text())
    assert results["experiment"] == "calibration"
    assert {"config", "metrics"} <= set(results)
    for m in results["metrics"].values():
        assert set(m) == {"value", "paper", "unit"}
    assert (out / "report.md").read_text().count("![") >= 2
    assert any((out / "figures").glob("*.png"))
    # the summary first (binjax beside the paper) and the stamp (what produced it)
    st = results["stamp"]
    assert st["binjax"] and st["seed"] == 0 and st["wall_s"]["calibration"] > 0
    assert st["versions"]["jax"] and st["versions"]["numpy"]
    md = (out / "report.md").read_text()
    with_paper = [k for k, m in results["metrics"].items() if m["paper"] is not None]
    if with_paper:
        head = md.split("## ")[0]
        assert "Summary" in head and all(f"| calibration | {k} |" in head for k in with_paper)
    assert f"binjax {st['binjax']}" in md and "seed 0" in md
    # index.html: the same report for a browser; every image it shows is in the folder
    from html.parser import HTMLParser

    class Page(HTMLParser):
        def __init__(self):
            super().__init__()
            self.imgs, self.tables = [], 0

        def handle_starttag(self, tag, attrs):
            self.imgs += [dict(attrs)["src"]] if tag == "img" else []
            self.tables += tag == "table"

    page = Page()
    page.feed((out / "index.html").read_text())
    assert page.imgs and all((out / src).is_file() for src in page.imgs), page.imgs
    assert page.tables == md.count("\n|---")
    assert not any(src.startswith("/") for src in page.imgs)  # relative: the folder moves
    # --resume: the same config, seed and code -> not rerun, the same results and sections
    rc, _, err = _run(["reproduce", "calibration", "--quick", "--resume", "--out", str(out)],
                      capsys)  # fmt: skip
    assert rc == 0 and "calibration is up to date" in err
    again = json.loads((out / "results.json").read_text())
    assert again["metrics"] == results["metrics"] and again["stamp"]["resumed"] == ["calibration"]
    assert again["stamp"]["wall_s"] == st["wall_s"]  # the run's own wall time, kept
    assert md.split("## ", 1)[1] == (out / "report.md").read_text().split("## ", 1)[1]
    # a file it wrote gone -> it runs again (binjax's own report folder is replaced on a
    # rerun); a foreign non-empty one is refused
    next((out / "figures").glob("*.png")).unlink()
    rc, _, err = _run(["reproduce", "calibration", "--quick", "--resume", "--out", str(out)],
                      capsys)  # fmt: skip
    assert rc == 0 and "up to date" not in err and len(list((out / "figures").glob("*.png"))) >= 2
    assert json.loads((out / "results.json").read_text())["stamp"]["resumed"] == []
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    rc, _, err = _run(["reproduce", "calibration", "--quick", "--out", str(foreign)], capsys)
    assert rc == 2 and "not written by binjax" in err
    rc, _, err = _run(["reproduce", "--data", str(tmp_path), "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and "name the experiment" in err and not (tmp_path / "r").exists()
    rc, _, err = _run(["reproduce", "nonesuch", "--out", str(tmp_path / "r")], capsys)
    assert rc == 2 and "unknown experiment" in err and not (tmp_path / "r").exists()
