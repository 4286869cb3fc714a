"""Export bundles: round trip, OpenCV-readable cameras, and every kind of bad bundle refused."""

import io
import json
import shutil
import zipfile

import cv2
import numpy as np
import pytest

from binjax.cli import main as _main
from binjax.export import export_from_run, write_bundle
from binjax.export._demo import demo_setup
from binjax.io import write_cameramodel
from binjax.runtime import BundleError, read_bundle, sha256_hex, sign_manifest


@pytest.fixture(scope="module")
def setup():
    return demo_setup()


def _write(out, setup, **kw):
    args = dict(
        cameras=setup["cameras"],
        mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "hema", "config": {"threshold": "atot", "resize": [128, 96]}},
        safety=setup["safety"],
        weights={"W1": np.arange(55.0).reshape(5, 11), "W2": np.ones((1, 6))},
        golden={
            "left": np.full((480, 640), 7, np.uint8),
            "right": np.zeros((480, 640), np.uint8),
            "expected": {"T_base_tool": None},
        },
    )
    args.update(kw)
    return write_bundle(out, **args)


@pytest.mark.parametrize("name", ["b", "b.zip"])
def test_round_trip(tmp_path, setup, name):
    b = read_bundle(_write(tmp_path / name, setup))
    assert b.kind == "hema" and b.config["resize"] == [128, 96]
    for got, cam in zip(b.cameras, setup["cameras"], strict=True):
        np.testing.assert_array_equal(got.intrinsics, np.asarray(cam.intrinsics))
        np.testing.assert_array_equal(got.rt_cam_ref, np.asarray(cam.rt_cam_ref))
    np.testing.assert_array_equal(b.weights["W1"], np.arange(55.0).reshape(5, 11))
    np.testing.assert_allclose(b.transforms["T_base_cam0"], setup["T_base_cam0"], atol=1e-15)
    T10 = np.eye(4)
    T10[:3, :3] = cv2.Rodrigues(np.asarray(setup["cameras"][1].rt_cam_ref)[:3])[0]
    T10[:3, 3] = np.asarray(setup["cameras"][1].rt_cam_ref)[3:]
    np.testing.assert_allclose(b.transforms["T_cam1_cam0"], T10, atol=1e-15)
    assert b.golden["left"].shape == (480, 640) and b.golden["left"][0, 0] == 7
    m = b.manifest
    assert m["schema_version"] == "2.1.0" and m["units"]["length"] == "m"
    assert {"T_base_cam0", "T_flange_cam0", "T_cam1_cam0"} <= set(m["transforms"])


def test_opencv_reads_the_yaml_cameras(tmp_path, setup):
    out = _write(tmp_path / "b", setup)
    fs = cv2.FileStorage(str(out / "cameras" / "rig.yml"), cv2.FILE_STORAGE_READ)
    K2 = fs.getNode("M2").mat()
    T = fs.getNode("T").mat().ravel()
    fs.release()
    intr = np.asarray(setup["cameras"][1].intrinsics)
    np.testing.assert_allclose(K2[[0, 1, 0, 1], [0, 1, 2, 2]], intr[:4], rtol=1e-15)
    np.testing.assert_allclose(T, np.asarray(setup["cameras"][1].rt_cam_ref)[3:], atol=1e-15)


def _files(out):
    return sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())


def test_every_changed_byte_is_refused(tmp_path, setup):
    src = _write(tmp_path / "src", setup)
    for name in _files(src):
        d = tmp_path / ("t-" + name.replace("/", "_"))
        shutil.copytree(src, d)
        data = bytearray((d / name).read_bytes())
        data[len(data) // 2] ^= 0x01
        (d / name).write_bytes(bytes(data))
        want = {
            "manifest.json": "not valid JSON|does not match its manifest.sig",
            "manifest.sig": "not a binjax signature|does not match its manifest.sig",
        }
        with pytest.raises(
            BundleError, match=want.get(name, f"'{name}' does not match its sha256")
        ):
            read_bundle(d)


def test_missing_and_unlisted_files(tmp_path, setup):
    src = _write(tmp_path / "src", setup)
    d = tmp_path / "missing"
    shutil.copytree(src, d)
    (d / "weights.npz").unlink()
    with pytest.raises(BundleError, match="'weights.npz' listed in the manifest is missing"):
        read_bundle(d)
    d = tmp_path / "extra"
    shutil.copytree(src, d)
    (d / "evil.py").write_text("print('hi')\n")
    with pytest.raises(BundleError, match="'evil.py' is not listed"):
        read_bundle(d)
    with pytest.raises(BundleError, match="no manifest.json"):
        (tmp_path / "empty").mkdir()
        read_bundle(tmp_path / "empty")
    with pytest.raises(BundleError, match="does not exist"):
        read_bundle(tmp_path / "nope")


def _edit_manifest(tmp_path, src, name, edit, *, sign=True):
    """Copy a bundle, edit its manifest and (``sign``) re-sign it as an exporter would."""
    d = tmp_path / name
    shutil.copytree(src, d)
    m = json.loads((d / "manifest.json").read_text())
    edit(m)
    (d / "manifest.json").write_text(json.dumps(m))
    if sign:
        (d / "manifest.sig").write_text(json.dumps(sign_manifest(m)))
    return d


def test_versions(tmp_path, setup):
    src = _write(tmp_path / "src", setup)
    d = _edit_manifest(tmp_path, src, "v3", lambda m: m.update(schema_version="3.0.0"))
    with pytest.raises(BundleError, match=r"3\.0\.0 is a newer major.*\(2\.1\.0\)"):
        read_bundle(d)
    # schema 1 had no manifest signature and an optional golden pair: refused, re-export
    d = _edit_manifest(tmp_path, src, "v1", lambda m: m.update(schema_version="1.0.0"))
    with pytest.raises(BundleError, match=r"1\.0\.0 is an? older major"):
        read_bundle(d)
    d = _edit_manifest(tmp_path, src, "v23", lambda m: m.update(schema_version="2.3.0"))
    assert read_bundle(d).manifest["schema_version"] == "2.3.0"  # a newer minor still reads
    d = _edit_manifest(tmp_path, src, "vbad", lambda m: m.update(schema_version=1))
    with pytest.raises(BundleError, match="'schema_version' must be a semver"):
        read_bundle(d)


BAD_FIELDS = [
    ("pipeline.kind", lambda m: m["pipeline"].update(kind=3)),
    ("pipeline.config", lambda m: m["pipeline"].update(config=[1])),
    ("mount", lambda m: m.update(mount="ceiling")),
    ("units.length", lambda m: m["units"].update(length="mm")),
    ("cameras[1].name", lambda m: m["cameras"][1].update(name=None)),
    ("transforms.T_flange_cam0", lambda m: m["transforms"].update(T_flange_cam0=[[1, 0], [0, 1]])),
    ("transforms.T_base_flange", lambda m: m["transforms"]["T_base_flange"][0].__setitem__(0, 2.0)),
    ("safety.box_min_m", lambda m: m["safety"].update(box_min_m="abc")),
    ("safety.max_age_s", lambda m: m["safety"].update(max_age_s=-1)),
    ("safety.frame", lambda m: m["safety"].update(frame="cam0")),
    ("golden.left", lambda m: m["golden"].update(left=5)),
    ("uncertainty", lambda m: m.update(uncertainty=3)),
    ("safety.max_sigma_mm", lambda m: m.update(uncertainty="weights.npz")),
    ("files.weights.npz", lambda m: m["files"].update({"weights.npz": "zz"})),
    ("files", lambda m: m.update(files=[])),
    ("binjax_version", lambda m: m.pop("binjax_version")),
    ("transforms.T_cam1_cam0", lambda m: m["transforms"].pop("T_cam1_cam0")),
]


@pytest.mark.parametrize("field, edit", BAD_FIELDS, ids=[f for f, _ in BAD_FIELDS])
def test_bad_field_is_named(tmp_path, setup, field, edit):
    src = _write(tmp_path / "src", setup)
    d = _edit_manifest(tmp_path, src, "bad", edit)
    with pytest.raises(BundleError, match=f"'{__import__('re').escape(field)}'"):
        read_bundle(d)


def test_no_pickle_and_no_code(tmp_path, setup):
    src = _write(tmp_path / "src", setup)
    # an object array in the weights (it would need pickle to load)
    b = io.BytesIO()
    np.savez(b, W1=np.array([{"a": 1}], dtype=object))
    d = tmp_path / "pickle"
    shutil.copytree(src, d)
    (d / "weights.npz").write_bytes(b.getvalue())
    m = json.loads((d / "manifest.json").read_text())
    m["files"]["weights.npz"] = sha256_hex(b.getvalue())
    (d / "manifest.json").write_text(json.dumps(m))
    (d / "manifest.sig").write_text(json.dumps(sign_manifest(m)))  # as an exporter would
    with pytest.raises(BundleError, match="plain-array"):
        read_bundle(d)
    # a .cameramodel holding code: parsed as a literal, refused, never run
    d = tmp_path / "code"
    shutil.copytree(src, d)
    marker = tmp_path / "ran"
    code = f"__import__('pathlib').Path({str(marker)!r}).write_text('x')".encode()
    (d / "cameras/cam0.cameramodel").write_bytes(code)
    m = json.loads((d / "manifest.json").read_text())
    m["files"]["cameras/cam0.cameramodel"] = sha256_hex(code)
    (d / "manifest.json").write_text(json.dumps(m))
    (d / "manifest.sig").write_text(json.dumps(sign_manifest(m)))
    with pytest.raises(BundleError, match="cam0.cameramodel is not an mrcal"):
        read_bundle(d)
    assert not marker.exists()


def test_zip_with_path_traversal_is_refused(tmp_path, setup):
    src = _write(tmp_path / "src.zip", setup)
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    m = json.loads(members["manifest.json"])
    m["files"]["../escape.txt"] = sha256_hex(b"x")
    members["manifest.json"] = json.dumps(m).encode()
    members["manifest.sig"] = json.dumps(sign_manifest(m)).encode()
    members["../escape.txt"] = b"x"
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as z:
        for k, v in members.items():
            z.writestr(k, v)
    with pytest.raises(BundleError, match="a relative path inside the bundle"):
        read_bundle(bad)


def test_write_refuses_bad_input_before_writing(tmp_path, setup):
    with pytest.raises(Exception, match="T_base_flange"):
        _write(tmp_path / "x", setup, transforms={"T_flange_cam0": setup["T_flange_cam0"]})
    with pytest.raises(BundleError, match="safety.box_max_m"):
        _write(tmp_path / "y", setup, safety={**setup["safety"], "box_max_m": [0, 0, 0]})
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()
    assert [p.name for p in tmp_path.iterdir()] == []
    _write(tmp_path / "z", setup)
    with pytest.raises(Exception, match="exists"):
        _write(tmp_path / "z", setup)


def _golden_files(tmp_path, setup) -> list[str]:
    from binjax.export._demo import draw_pair

    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.01, 0.0, -0.42]
    names = [str(tmp_path / "golden-left.png"), str(tmp_path / "golden-right.png")]
    for name, img in zip(names, draw_pair(setup, p), strict=True):
        cv2.imwrite(name, img)
    return names


def test_export_from_calibrate_and_handeye_dirs(tmp_path, setup, capsys):
    cal = tmp_path / "cal"
    cal.mkdir()
    for k, cam in enumerate(setup["cameras"]):
        write_cameramodel(cal / f"camera-{k}.cameramodel", cam)
    he = tmp_path / "he"
    he.mkdir()
    (he / "report.json").write_text(
        json.dumps({"mode": "eye-in-hand", "T_flange_cam": setup["T_flange_cam0"].tolist()})
    )
    (tmp_path / "view.json").write_text(json.dumps(setup["T_base_flange"].tolist()))
    s = setup["safety"]
    rc = _main(
        [
            "export",
            "--from",
            str(cal),
            "--from",
            str(he),
            "--out",
            str(tmp_path / "b.zip"),
            "--pipeline",
            "blob_stereo",
            "--view-pose",
            str(tmp_path / "view.json"),
            "--box",
            *map(str, s["box_min_m"] + s["box_max_m"]),
            "--golden",
            *_golden_files(tmp_path, setup),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    b = read_bundle(tmp_path / "b.zip")
    np.testing.assert_allclose(b.transforms["T_base_cam0"], setup["T_base_cam0"], atol=1e-12)
    assert b.kind == "blob_stereo" and b.golden["expected"]["reference"] == "runtime"
    assert b.golden["expected"]["T_base_tool"] is not None
    rc = _main(["export", "--from", str(cal), "--out", str(tmp_path / "c")])
    assert rc == 2 and "needs" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
    (tmp_path / "nothing").mkdir()
    with pytest.raises(Exception, match="holds no export.json"):
        export_from_run([tmp_path / "nothing"], tmp_path / "d")


def test_two_camera_sources_are_refused_unless_cameras_names_one(tmp_path, setup, capsys):
    """A user's calibration and a second folder with other cameras: refused with one line
    naming both, nothing written; ``--cameras`` picks the one shipped."""
    import dataclasses

    dirs = {}
    for name, scale in (("cal", 1.0), ("rep", 1.01)):
        d = tmp_path / name
        d.mkdir()
        for k, cam in enumerate(setup["cameras"]):
            intr = np.asarray(cam.intrinsics).copy()
            intr[:2] *= scale
            write_cameramodel(
                d / f"camera-{k}.cameramodel", dataclasses.replace(cam, intrinsics=intr)
            )
        dirs[name] = d
    he = tmp_path / "he"
    he.mkdir()
    (he / "report.json").write_text(
        json.dumps({"mode": "eye-in-hand", "T_flange_cam0": setup["T_flange_cam0"].tolist()})
    )
    (tmp_path / "view.json").write_text(json.dumps(setup["T_base_flange"].tolist()))
    s = setup["safety"]
    args = ["export", "--from", str(dirs["cal"]), "--from", str(dirs["rep"]), "--from", str(he)]
    opts = ["--pipeline", "blob_stereo", "--view-pose", str(tmp_path / "view.json"), "--box",
            *map(str, s["box_min_m"] + s["box_max_m"]), "--golden",
            *_golden_files(tmp_path, setup)]  # fmt: skip
    rc = _main([*args, "--out", str(tmp_path / "refused"), *opts])
    err = capsys.readouterr().err
    assert rc == 2
    line = [ln for ln in err.splitlines() if ln.startswith("binjax: error:")]
    assert len(line) == 1 and str(dirs["cal"]) in line[0] and str(dirs["rep"]) in line[0]
    assert "--cameras" in line[0]
    assert not (tmp_path / "refused").exists()
    rc = _main([*args, "--cameras", str(dirs["rep"]), "--out", str(tmp_path / "b"), *opts])
    assert rc == 0, capsys.readouterr().err
    b = read_bundle(tmp_path / "b")
    want = np.asarray(setup["cameras"][0].intrinsics)[:2] * 1.01
    np.testing.assert_allclose(np.asarray(b.cameras[0].intrinsics)[:2], want, rtol=1e-12)
    rc = _main([*args, "--cameras", str(he), "--out", str(tmp_path / "c"), *opts])
    assert rc == 2 and "holds no cameras" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
