"""Hostile and careless use of the bundle, export and the CLI, replayed black-box.

Each test is one case that the code before this file's change got wrong (named in its
docstring: what happened then), through ``binjax.cli.main`` or the library's public
functions: a tampered manifest, a shifted transform, ``--force`` onto the inputs, images of
another size than the cameras, a capture time in the future, files that ask for unbounded
memory, and inputs that gave a traceback instead of one line. The robot link's cases are in
``tests/test_hostile_link.py``.
"""

import contextlib
import io
import json
import os
import shutil
import time
import zipfile

import cv2
import numpy as np
import pytest

from binjax.cli import main
from binjax.errors import InputError
from binjax.export import write_bundle
from binjax.export._demo import demo_setup, draw_pair
from binjax.runtime import BundleError, Picker, read_bundle, sha256_hex, sign_manifest


@pytest.fixture(scope="module")
def setup():
    return demo_setup()


def _bundle(out, setup, **kw):
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.01, 0.0, -0.42]
    L, R = draw_pair(setup, p)
    args = dict(
        cameras=setup["cameras"],
        mount="flange",
        transforms={k: setup[k] for k in ("T_flange_cam0", "T_base_flange")},
        pipeline={"kind": "blob_stereo", "config": {}},
        safety=setup["safety"],
        golden={"left": L, "right": R},  # expected: the runtime's own pick at export
    )
    args.update(kw)
    return write_bundle(out, **args)


def _pair_files(tmp_path, setup):
    p = np.asarray(setup["T_base_cam0"][:3, 3]) + [0.0, 0.01, -0.40]
    names = []
    for side, img in zip(("left", "right"), draw_pair(setup, p), strict=True):
        names.append(str(tmp_path / f"pair-{side}.png"))
        cv2.imwrite(names[-1], img)
    return names


def _tamper(src, dst, edit, *, resign: bool):
    shutil.copytree(src, dst)
    m = json.loads((dst / "manifest.json").read_text())
    edit(m)
    (dst / "manifest.json").write_text(json.dumps(m))
    if resign:  # an attacker who also recomputes the plain digest
        (dst / "manifest.sig").write_text(json.dumps(sign_manifest(m)))
    return dst


def _raise_z(m):
    m["transforms"]["T_base_flange"][2][3] += 1.0
    m["transforms"]["T_base_cam0"][2][3] += 1.0
    m["safety"]["box_min_m"] = [-5.0, -5.0, -5.0]
    m["safety"]["box_max_m"] = [5.0, 5.0, 5.0]


def test_a_tampered_manifest_is_refused_by_read_serve_and_pick(tmp_path, setup, capsys):
    """Before: the manifest was covered by no check; raising T_base_cam0 by 1 m and widening
    the box to +-5 m made serve send poses 1 m above the exported box."""
    src = _bundle(tmp_path / "b", setup)
    bad = _tamper(src, tmp_path / "t", _raise_z, resign=False)
    with pytest.raises(BundleError, match="does not match its manifest.sig"):
        read_bundle(bad)
    left, right = _pair_files(tmp_path, setup)
    rc = main(["pick", "--bundle", str(bad), "--left", left, "--right", right])
    err = capsys.readouterr().err
    assert rc == 2 and "does not match its manifest.sig" in err and "Traceback" not in err
    nogold = _tamper(src, tmp_path / "g", lambda m: m.update(golden=None), resign=True)
    with pytest.raises(BundleError, match="golden pair is required"):
        read_bundle(nogold)


def test_pick_runs_the_self_test_so_a_shifted_transform_gives_no_pose(tmp_path, setup, capsys):
    """Before: ``pick`` never ran the golden self-test, so a bundle whose transform was
    shifted by 50 mm (and re-signed) answered ``ok: true``."""
    src = _bundle(tmp_path / "b", setup)
    left, right = _pair_files(tmp_path, setup)
    assert main(["pick", "--bundle", str(src), "--left", left, "--right", right,
                 "--max-age", "inf"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["ok"] is True

    def shift(m):
        m["transforms"]["T_base_flange"][0][3] += 0.05
        m["transforms"]["T_base_cam0"][0][3] += 0.05

    bad = _tamper(src, tmp_path / "s", shift, resign=True)
    rc = main(["pick", "--bundle", str(bad), "--left", left, "--right", right, "--max-age", "inf"])
    captured = capsys.readouterr()
    assert rc == 2 and captured.out == "" and "fails its self-test" in captured.err


def test_a_keyed_bundle_needs_its_key(tmp_path, setup):
    key, other = b"k" * 32, b"o" * 32
    src = _bundle(tmp_path / "b", setup, signing_key=key)
    assert read_bundle(src, signing_key=key).kind == "blob_stereo"
    with pytest.raises(BundleError, match="signed with key .*pass that key"):
        read_bundle(src)
    with pytest.raises(BundleError, match="or this is not its key"):
        read_bundle(src, signing_key=other)
    # re-signing the tampered manifest without the key does not pass a keyed reader
    bad = _tamper(src, tmp_path / "t", _raise_z, resign=True)
    with pytest.raises(BundleError, match="not signed with a key, but a key was given"):
        read_bundle(bad, signing_key=key)


def test_force_never_deletes_the_inputs(tmp_path, capsys):
    """Before: ``calibrate --out IMAGES --force`` deleted every input image and ``export
    --from R --out R --force`` destroyed the run directory."""
    from binjax.targets import render_image

    img, _ = render_image("chessboard_9x6_25mm", dpi=40)
    images = tmp_path / "images"
    images.mkdir()
    for i in range(3):
        cv2.imwrite(str(images / f"v{i}.png"), img)
    for out in (images, tmp_path):  # the image folder itself; a folder holding it
        rc = main(["calibrate", "--target", "chessboard_9x6_25mm", "--images",
                   str(images / "*.png"), "--out", str(out), "--force"])  # fmt: skip
        assert rc == 2 and "the input" in capsys.readouterr().err
    assert len(list(images.glob("*.png"))) == 3
    run = tmp_path / "run"
    run.mkdir()
    (run / "export.json").write_text("{}")
    rc = main(["export", "--from", str(run), "--out", str(run), "--force"])
    assert rc == 2 and "is the input" in capsys.readouterr().err
    assert (run / "export.json").read_text() == "{}"
    # a folder binjax did not write is never replaced, --force or not
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    rc = main(["synth", "bin", "--n", "1", "--out", str(mine), "--force"])
    assert rc == 2 and "did not write" in capsys.readouterr().err
    assert (mine / "notes.txt").read_text() == "keep"


def test_images_of_another_size_than_the_cameras_are_refused(tmp_path, setup):
    """Before: the runtime never compared an image's size with its camera's (a 256x192
    Hema pair through 640x480 cameras moved the pick by 143 mm)."""
    b = read_bundle(_bundle(tmp_path / "b", setup))
    small = np.zeros((192, 256), np.uint8)
    with pytest.raises(InputError, match=r"\(256, 192\).*calibrated for \(640, 480\)"):
        Picker(b).pick(small, small, capture_time=time.time())
    with pytest.raises(InputError, match="calibrated for"):
        _bundle(tmp_path / "c", setup, golden={"left": small, "right": small,
                                               "expected": {"T_base_tool": None}})  # fmt: skip


def test_a_capture_time_in_the_future_is_refused(tmp_path, setup, capsys):
    """Before: images stamped in the future were never stale (``--capture-time 1e11`` was
    ``ok: true``)."""
    src = _bundle(tmp_path / "b", setup)
    left, right = _pair_files(tmp_path, setup)
    rc = main(["pick", "--bundle", str(src), "--left", left, "--right", right,
               "--capture-time", "1e11"])  # fmt: skip
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and not out["ok"] and out["reason"].startswith("future_image")
    pk = Picker(read_bundle(src)).pick(*draw_pair(setup, np.asarray(setup["T_base_cam0"][:3, 3])
                                                  + [0.0, 0.0, -0.4]),
                                       capture_time=time.time() + 0.2)  # fmt: skip
    assert pk["ok"], pk["reason"]  # within the 0.5 s clock skew


def test_files_that_ask_for_unbounded_memory_are_refused(tmp_path, setup, monkeypatch, capsys):
    """Before: a target YAML with ``cols: 100000000`` drove the machine out of memory, a
    deflated ``weights.npz`` was inflated to 3.3 GB, unlisted zip members were read before
    the refusal, ``target render --dpi 200000`` raised MemoryError."""
    yml = tmp_path / "huge.yaml"
    yml.write_text("name: huge\nkind: chessboard\ncols: 100000000\nrows: 6\nspacing_m: 0.025\n")
    t0 = time.perf_counter()
    rc = main(["target", "render", str(yml), "--out", str(tmp_path / "t.png")])
    assert rc == 2 and "at most 1000 points" in capsys.readouterr().err
    rc = main(["target", "render", "chessboard_9x6_25mm", "--dpi", "200000",
               "--out", str(tmp_path / "t.png")])  # fmt: skip
    assert rc == 2 and "dpi must be at most" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 5.0
    # weights that inflate past the limit (the limit lowered so the test stays small)
    monkeypatch.setenv("BINJAX_MAX_BUNDLE_MB", "1")
    src = _bundle(tmp_path / "b.zip", setup)
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    buf = io.BytesIO()
    np.savez_compressed(buf, W1=np.zeros((1024, 512)))  # 4 MiB of zeros, a few kB packed
    members["weights.npz"] = buf.getvalue()
    m = json.loads(members["manifest.json"])
    m["pipeline"]["weights"] = "weights.npz"
    m["files"]["weights.npz"] = sha256_hex(buf.getvalue())
    members["manifest.json"] = json.dumps(m).encode()
    members["manifest.sig"] = json.dumps(sign_manifest(m)).encode()
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        for k, v in members.items():
            z.writestr(k, v)
    with pytest.raises(BundleError, match="unpacked weights is 4.0 MiB, over the 1 MiB"):
        read_bundle(bomb)
    monkeypatch.delenv("BINJAX_MAX_BUNDLE_MB")
    # an unlisted member is refused by name, before it is inflated
    extra = tmp_path / "extra.zip"
    with zipfile.ZipFile(extra, "w", zipfile.ZIP_DEFLATED) as z:
        for k, v in members.items():
            z.writestr(k, v)
        z.writestr("zeros.bin", bytes(8 << 20))
    with pytest.raises(BundleError, match="'zeros.bin' is not listed"):
        read_bundle(extra)


def test_a_symlink_out_of_the_bundle_is_not_followed(tmp_path, setup):
    src = _bundle(tmp_path / "b", setup)
    secret = tmp_path / "secret.txt"
    secret.write_text("plant password")
    os.symlink(secret, src / "golden" / "notes.txt")
    with pytest.raises(BundleError, match="symbolic link"):
        read_bundle(src)


@pytest.mark.parametrize(
    "args, says",
    [
        (["export", "--from", "{run}", "--out", "{tmp}/x", "--pipeline", "blob_stereo",
          "--config", "{{not json"], "--config is not JSON"),
        (["export", "--from", "{run}", "--out", "{tmp}/x", "--pipeline", "blob_stereo",
          "--view-pose", "{tmp}/missing.json"], "--view-pose"),
        (["calibrate", "--target", "chessboard_9x6_25mm", "--images", "{tmp}/*.png",
          "--out", "/proc/binjax-x"], "cannot write in /proc"),
        (["pick", "--bundle", "{tmp}/b", "--left", "{tmp}/l.png", "--right", "{tmp}/l.png",
          "--max-age", "abc"], "--max-age must be a number"),
        (["synth", "bin", "--height", "nan", "--out", "{tmp}/s"], "the height must be in"),
        (["pick", "--bundle", "{tmp}/b", "--left", "{tmp}/l.png", "--right", "{tmp}/l.png",
          "--max-age", "nan"], "--max-age must be a number"),
        (["pick", "--bundle", "{tmp}/b", "--left", "{tmp}/l.png", "--right", "{tmp}/l.png",
          "--max-age", "inf", "--send", "127.0.0.1:70000"], "out of range"),
    ],
)  # fmt: skip
def test_bad_input_gives_one_line_not_a_traceback(tmp_path, setup, capsys, args, says):
    """Before: each of these printed a Python traceback (calibrate --out /proc/x only after
    the whole solve) or, for ``--height nan``, wrote NaN into truth.json."""
    run = tmp_path / "run"
    run.mkdir()
    for k, cam in enumerate(setup["cameras"]):
        from binjax.io import write_cameramodel

        write_cameramodel(run / f"camera-{k}.cameramodel", cam)
    _bundle(tmp_path / "b", setup)
    cv2.imwrite(str(tmp_path / "l.png"), np.zeros((480, 640), np.uint8))
    argv = [a.format(tmp=tmp_path, run=run) for a in args]
    with pytest.raises(SystemExit) if argv[:2] == ["synth", "bin"] else contextlib.nullcontext():
        rc = main(argv)
        assert rc == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err
    assert not (tmp_path / "x").exists() and not (tmp_path / "s").exists()
