"""binjax.io: mrcal .cameramodel, OpenCV FileStorage YAML and ROS camera_info round trips."""

import os
from pathlib import Path

import cv2
import jax.numpy as jnp
import mrcal
import numpy as np
import pytest
import yaml

import binjax.io as bio
from binjax.camera import CameraModel, LensModelError, mrcal_lensmodel, project
from binjax.errors import InputError
from binjax.lie import R_from_r, transform_point_rt

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
CHESS = REALDATA / "opencv_stereo_chessboard"

DISTORTION = {
    "pinhole": [],
    "opencv4": [-0.21, 0.043, 1.3e-3, -7.1e-4],
    "opencv5": [-0.27, 0.081, 1.7e-3, -2.9e-4, -0.012],
    "opencv8": [0.31, -0.11, 1.1e-3, -6.0e-4, 0.021, 0.62, -0.09, 0.037],
    "opencv12": [0.31, -0.11, 1.1e-3, -6.0e-4, 0.021, 0.62, -0.09, 0.037]
    + [2.1e-4, -1.3e-5, -3.4e-4, 2.2e-5],
    "opencv14": [0.31, -0.11, 1.1e-3, -6.0e-4, 0.021, 0.62, -0.09, 0.037]
    + [2.1e-4, -1.3e-5, -3.4e-4, 2.2e-5, 3.0e-3, -2.0e-3],
    "fisheye": [-0.013, 0.0041, -0.0021, 0.00037],
}
MRCAL_MODELS = ["pinhole", "opencv4", "opencv5", "opencv8", "opencv12"]
ALL_MODELS = list(DISTORTION)
RT = np.array([0.012, -0.034, 0.0071, 0.1234567890123, -0.0567, 0.9876543210987])


def make_camera(lensmodel, rt=RT, imagersize=(1280, 1024)):
    intrinsics = [1234.5678901234567, 1233.1, 641.123456789, 511.987654321]
    return CameraModel(lensmodel, intrinsics + DISTORTION[lensmodel], imagersize, rt)


def points(n=200, seed=0):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.45, 0.45, size=(n, 2))
    z = rng.uniform(0.3, 3.0, size=(n, 1))
    return np.concatenate([xy * z, z], axis=1)


def binjax_project(camera, p):
    return np.asarray(project(jnp.asarray(p), camera.intrinsics, lensmodel=camera.lensmodel))


def assert_same_camera(a, b, *, rtol=0.0, atol=0.0):
    assert a.lensmodel == b.lensmodel
    assert a.imagersize == b.imagersize
    np.testing.assert_allclose(np.asarray(a.intrinsics), np.asarray(b.intrinsics), rtol, atol)
    np.testing.assert_allclose(np.asarray(a.rt_cam_ref), np.asarray(b.rt_cam_ref), rtol, atol)


def need_chessboard():
    if not CHESS.is_dir():
        pytest.skip(f"real data folder {CHESS} is absent (it sits beside the checkout)")


# --------------------------------------------------------------------------- .cameramodel


@pytest.mark.parametrize("lensmodel", MRCAL_MODELS)
def test_cameramodel_binjax_writes_mrcal_reads(tmp_path, lensmodel):
    camera = make_camera(lensmodel)
    path = tmp_path / "cam.cameramodel"
    bio.write_cameramodel(path, camera, note="binjax test\nsecond line")
    model = mrcal.cameramodel(str(path))
    name, intrinsics = model.intrinsics()
    assert name == mrcal_lensmodel(lensmodel)
    np.testing.assert_array_equal(intrinsics, np.asarray(camera.intrinsics))
    np.testing.assert_array_equal(model.rt_cam_ref(), np.asarray(camera.rt_cam_ref))
    np.testing.assert_array_equal(model.extrinsics_rt_fromref(), np.asarray(camera.rt_cam_ref))
    assert tuple(model.imagersize()) == camera.imagersize
    p = points()
    q_mrcal = mrcal.project(p, *model.intrinsics())
    np.testing.assert_allclose(binjax_project(camera, p), q_mrcal, rtol=0, atol=1e-9)
    assert path.read_text().startswith("# binjax test\n# second line\n{")


@pytest.mark.parametrize("lensmodel", MRCAL_MODELS)
def test_cameramodel_mrcal_writes_binjax_reads(tmp_path, lensmodel):
    camera = make_camera(lensmodel)
    path = tmp_path / "cam.cameramodel"
    mrcal.cameramodel(
        intrinsics=(mrcal_lensmodel(lensmodel), np.asarray(camera.intrinsics)),
        imagersize=np.array(camera.imagersize),
        rt_cam_ref=np.asarray(camera.rt_cam_ref),
    ).write(str(path))
    read = bio.read_cameramodel(path)
    # mrcal writes 10 significant digits
    assert_same_camera(read, camera, rtol=1e-9, atol=1e-12)
    model = mrcal.cameramodel(str(path))
    np.testing.assert_array_equal(np.asarray(read.intrinsics), model.intrinsics()[1])
    np.testing.assert_array_equal(np.asarray(read.rt_cam_ref), model.rt_cam_ref())
    p = points()
    q_mrcal = mrcal.project(p, *model.intrinsics())
    np.testing.assert_allclose(binjax_project(read, p), q_mrcal, rtol=0, atol=1e-9)


@pytest.mark.parametrize("lensmodel", MRCAL_MODELS)
def test_cameramodel_round_trip_is_exact(tmp_path, lensmodel):
    camera = make_camera(lensmodel, rt=RT / 3.0)
    path = tmp_path / "cam.cameramodel"
    bio.write_cameramodel(path, camera)
    assert_same_camera(bio.read_cameramodel(path), camera)


def test_cameramodel_ignores_extra_keys_and_comments(tmp_path):
    path = tmp_path / "solved.cameramodel"
    path.write_text(
        "# generated on 2024-01-01 # with a second hash\n"
        "{\n"
        "    'lensmodel':  'LENSMODEL_OPENCV8', # trailing comment\n"
        "    'intrinsics': [ 1000, 1001, 639.5, 479.5, 0.1, -0.2, 0, 0, 0.01, 0.2, 0, 0,],\n"
        "    'valid_intrinsics_region': [\n    [ 1, 2 ],\n    [ 3, 4 ],\n],\n"
        "    'rt_cam_ref': [ 0, 0, 0, -0.1, 0, 0,],\n"
        "    'imagersize': [ 1280, 960,],\n"
        "    'icam_intrinsics': 1,\n"
        "    'optimization_inputs': b'abc#def{}~`#not a comment',\n"
        "}\n"
    )
    camera = bio.read_cameramodel(path)
    assert camera.lensmodel == "opencv8"
    assert camera.imagersize == (1280, 960)
    np.testing.assert_array_equal(np.asarray(camera.rt_cam_ref), [0, 0, 0, -0.1, 0, 0])
    np.testing.assert_array_equal(np.asarray(camera.intrinsics)[:4], [1000, 1001, 639.5, 479.5])


def test_cameramodel_reads_legacy_extrinsics_key(tmp_path):
    path = tmp_path / "old.cameramodel"
    path.write_text(
        "{'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [500, 500, 320, 240],"
        " 'extrinsics': [0, 0, 0, 1, 2, 3], 'imagersize': [640, 480]}"
    )
    camera = bio.read_cameramodel(path)
    assert camera.lensmodel == "pinhole"
    np.testing.assert_array_equal(np.asarray(camera.rt_cam_ref), [0, 0, 0, 1, 2, 3])


@pytest.mark.parametrize("lensmodel", ["fisheye", "opencv14"])
def test_cameramodel_refuses_models_mrcal_lacks(tmp_path, lensmodel):
    path = tmp_path / "cam.cameramodel"
    with pytest.raises(LensModelError, match="OpenCV YAML"):
        bio.write_cameramodel(path, make_camera(lensmodel))
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("this is not python {", "could not be parsed"),
        ("[1, 2, 3]", "must hold a dict"),
        ("{'lensmodel': 'LENSMODEL_OPENCV5', 'imagersize': [640, 480]}", "lacks 'intrinsics'"),
        (
            "{'lensmodel': 'LENSMODEL_OPENCV5', 'intrinsics': [1, 2, 3],"
            " 'rt_cam_ref': [0, 0, 0, 0, 0, 0], 'imagersize': [640, 480]}",
            "must have 9 numbers",
        ),
        (
            "{'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100',"
            " 'intrinsics': [1, 2, 3], 'rt_cam_ref': [0] * 6, 'imagersize': [640, 480]}",
            "could not be parsed",  # [0] * 6 is an expression, not a literal
        ),
        (
            "{'lensmodel': 'LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100',"
            " 'intrinsics': [1, 2, 3], 'rt_cam_ref': [0, 0, 0, 0, 0, 0], 'imagersize': [6, 4]}",
            "no binjax equivalent",
        ),
        (
            "{'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [500, 500, 320, 240],"
            " 'rt_cam_ref': [0, 0, 0, 0, 0, 0], 'extrinsics': [0, 0, 0, 0, 0, 1],"
            " 'imagersize': [640, 480]}",
            "differ",
        ),
        (
            "{'lensmodel': 'LENSMODEL_PINHOLE', 'intrinsics': [500, 500, 320, 240],"
            " 'rt_cam_ref': [0, 0, 0, 0, 0, 0], 'imagersize': [640.5, 480]}",
            "positive whole number",
        ),
    ],
)
def test_cameramodel_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.cameramodel"
    path.write_text(text)
    with pytest.raises(InputError, match=match):
        bio.read_cameramodel(path)


def test_readers_report_missing_files(tmp_path):
    for read in (bio.read_cameramodel, bio.read_opencv_yaml, bio.read_ros_camera_info):
        with pytest.raises(InputError, match="does not exist"):
            read(tmp_path / "nope.file")
        with pytest.raises(InputError, match="not a file"):
            read(tmp_path)


def test_writers_leave_no_partial_file(tmp_path, monkeypatch):
    path = tmp_path / "cam.cameramodel"
    path.write_text("old content")

    def failing_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="disk full"):
        bio.write_cameramodel(path, make_camera("opencv5"))
    with pytest.raises(OSError, match="disk full"):
        bio.write_opencv_yaml(tmp_path / "rig.yml", [make_camera("opencv5")])
    with pytest.raises(OSError, match="disk full"):
        bio.write_ros_camera_info(tmp_path / "ros.yaml", make_camera("opencv5"))
    assert [p.name for p in tmp_path.iterdir()] == ["cam.cameramodel"]
    assert path.read_text() == "old content"
    monkeypatch.undo()

    bad = CameraModel("opencv5", [np.nan, 1, 2, 3, 0, 0, 0, 0, 0], (640, 480))
    for write in (bio.write_cameramodel, bio.write_ros_camera_info):
        with pytest.raises(InputError, match="non-finite"):
            write(path, bad)
    with pytest.raises(InputError, match="non-finite"):
        bio.write_opencv_yaml(path, [bad])
    with pytest.raises(InputError, match="does not exist"):
        bio.write_cameramodel(tmp_path / "no" / "such" / "dir.cameramodel", make_camera("opencv5"))
    assert path.read_text() == "old content"
    assert [p.name for p in tmp_path.iterdir()] == ["cam.cameramodel"]


# --------------------------------------------------------------------------- OpenCV YAML


def test_opencv_yaml_reads_opencv_calibrate_camera_output():
    need_chessboard()
    path = CHESS / "opencv_reference_left_intrinsics.yml"
    [camera] = bio.read_opencv_yaml(path)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    K, D = fs.getNode("camera_matrix").mat(), fs.getNode("distortion_coefficients").mat()
    assert camera.lensmodel == "opencv5"
    assert camera.imagersize == (640, 480)
    np.testing.assert_array_equal(camera.K, K)
    np.testing.assert_array_equal(camera.distortion, D.ravel())
    np.testing.assert_array_equal(np.asarray(camera.rt_cam_ref), np.zeros(6))
    p = points()
    q_cv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, D)
    np.testing.assert_allclose(binjax_project(camera, p), q_cv[:, 0], rtol=0, atol=1e-9)


def test_opencv_yaml_reads_opencv_stereo_sample_output(tmp_path):
    need_chessboard()
    path = CHESS / "opencv_reference_intrinsics.yml"
    with pytest.raises(InputError, match="imagersize="):
        bio.read_opencv_yaml(path)
    with pytest.warns(UserWarning, match="extrinsics_path"):
        left, right = bio.read_opencv_yaml(path, imagersize=(640, 480))
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    for camera, k in ((left, 1), (right, 2)):
        assert camera.lensmodel == "opencv5"
        assert camera.imagersize == (640, 480)
        np.testing.assert_array_equal(camera.K, fs.getNode(f"M{k}").mat())
        np.testing.assert_array_equal(camera.distortion, fs.getNode(f"D{k}").mat().ravel())
        np.testing.assert_array_equal(np.asarray(camera.rt_cam_ref), np.zeros(6))

    # OpenCV's stereo_calib sample writes R, T (and rectification) to extrinsics.yml
    R, _ = cv2.Rodrigues(np.array([0.01, -0.02, 0.005]))
    T = np.array([[-0.0834], [0.0011], [-0.0007]])
    extrinsics = tmp_path / "extrinsics.yml"
    fs = cv2.FileStorage(str(extrinsics), cv2.FILE_STORAGE_WRITE)
    fs.write("R", R)
    fs.write("T", T)
    fs.write("R1", np.eye(3))
    fs.release()
    left, right = bio.read_opencv_yaml(path, imagersize=(640, 480), extrinsics_path=extrinsics)
    np.testing.assert_allclose(np.asarray(right.rt_cam_ref)[:3], [0.01, -0.02, 0.005], atol=1e-15)
    np.testing.assert_array_equal(np.asarray(right.rt_cam_ref)[3:], T.ravel())
    np.testing.assert_array_equal(np.asarray(left.rt_cam_ref), np.zeros(6))
    with pytest.raises(InputError, match="says the image size"):
        bio.read_opencv_yaml(CHESS / "opencv_reference_left_intrinsics.yml", imagersize=(1, 2))


@pytest.mark.parametrize("lensmodel", ALL_MODELS)
def test_opencv_yaml_single_round_trip(tmp_path, lensmodel):
    camera = make_camera(lensmodel)
    path = tmp_path / "cam.yml"
    bio.write_opencv_yaml(path, [camera])
    [read] = bio.read_opencv_yaml(path)
    assert_same_camera(read, camera)
    # what OpenCV sees: the calibrateCamera keys, coefficients in its order
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert int(fs.getNode("image_width").real()) == 1280
    assert int(fs.getNode("image_height").real()) == 1024
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), camera.K)
    D = fs.getNode("distortion_coefficients").mat().ravel()
    expected = camera.distortion if lensmodel != "pinhole" else np.zeros(5)
    np.testing.assert_array_equal(D, expected)
    hints = {
        "fisheye": "fisheye",
        "opencv8": "rational_polynomial",
        "opencv12": "rational_polynomial",
    }
    hints["opencv14"] = "rational_polynomial"
    assert fs.getNode("distortion_model").string() == hints.get(lensmodel, "plumb_bob")
    assert fs.getNode("lensmodel").string() == lensmodel
    p = points()
    if lensmodel == "fisheye":
        q_cv, _ = cv2.fisheye.projectPoints(
            p[:, None], np.zeros(3), np.zeros(3), camera.K, D.reshape(4, 1)
        )
    else:
        q_cv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), camera.K, D)
    np.testing.assert_allclose(binjax_project(read, p), q_cv[:, 0], rtol=0, atol=1e-8)


def test_opencv_yaml_rig_round_trip(tmp_path):
    rt0 = np.array([0.1, -0.2, 0.3, 0.5, -0.4, 1.2])
    cams = [
        make_camera("opencv5", rt=rt0),
        make_camera("opencv8", rt=np.array([0.11, -0.19, 0.31, 0.42, -0.41, 1.21])),
        make_camera(
            "fisheye", rt=np.array([-0.3, 0.2, 0.1, -0.1, 0.2, 0.3]), imagersize=(800, 600)
        ),
    ]
    path = tmp_path / "rig.yml"
    bio.write_opencv_yaml(path, cams)
    read = bio.read_opencv_yaml(path)
    assert len(read) == 3
    for a, b in zip(read, cams, strict=True):
        assert_same_camera(a, b, atol=1e-12)

    # OpenCV's stereo convention: p_cam1 = R p_cam0 + T
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    assert fs.getNode("lensmodel").string() == "opencv5 opencv8 fisheye"
    assert int(fs.getNode("image_width3").real()) == 800
    p_ref = points(10)
    p0 = np.stack(
        [np.asarray(transform_point_rt(cams[0].rt_cam_ref, jnp.asarray(x))) for x in p_ref]
    )
    for k, (r_key, t_key) in ((1, ("R", "T")), (2, ("R_2", "T_2"))):
        pk = np.stack(
            [np.asarray(transform_point_rt(cams[k].rt_cam_ref, jnp.asarray(x))) for x in p_ref]
        )
        R, T = fs.getNode(r_key).mat(), fs.getNode(t_key).mat()
        np.testing.assert_allclose(p0 @ R.T + T.ravel(), pk, atol=1e-12)
    np.testing.assert_array_equal(fs.getNode("M2").mat(), cams[1].K)
    np.testing.assert_array_equal(fs.getNode("D3").mat().ravel(), cams[2].distortion)


def test_opencv_yaml_rig_relative_to_camera0(tmp_path):
    left = make_camera("opencv5", rt=np.zeros(6))
    right = make_camera("opencv5", rt=np.array([0.0, 0.01, 0.0, -0.12, 0.0, 0.0]))
    path = tmp_path / "stereo.yml"
    bio.write_opencv_yaml(path, [left, right])
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_allclose(fs.getNode("R").mat(), np.asarray(R_from_r(right.rt_cam_ref[:3])))
    np.testing.assert_array_equal(fs.getNode("T").mat().ravel(), [-0.12, 0.0, 0.0])
    l2, r2 = bio.read_opencv_yaml(path)
    assert_same_camera(l2, left)
    assert_same_camera(r2, right, atol=1e-15)


def write_fs(path, **items):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in items.items():
        fs.write(key, value)
    fs.release()
    return path


def test_opencv_yaml_lensmodel_inference_and_override(tmp_path):
    K = np.array([[500.0, 0, 320], [0, 501, 240], [0, 0, 1]])
    # cv2.fisheye.calibrate output: 4 coefficients, nothing says fisheye
    path = write_fs(
        tmp_path / "fe.yml", image_width=640, image_height=480, K=K, D=np.ones((4, 1)) / 10
    )
    assert bio.read_opencv_yaml(path)[0].lensmodel == "opencv4"
    assert bio.read_opencv_yaml(path, lensmodel="fisheye")[0].lensmodel == "fisheye"
    path = write_fs(
        tmp_path / "fe2.yml",
        image_width=640,
        image_height=480,
        camera_matrix=K,
        distortion_coefficients=np.ones((1, 4)) / 10,
        distortion_model="fisheye",
    )
    assert bio.read_opencv_yaml(path)[0].lensmodel == "fisheye"
    for n, name in (
        (0, "pinhole"),
        (5, "opencv5"),
        (8, "opencv8"),
        (12, "opencv12"),
        (14, "opencv14"),
    ):
        path = write_fs(
            tmp_path / f"d{n}.yml", image_width=640, image_height=480, camera_matrix=K,
            distortion_coefficients=np.full((1, n), 1e-3),
        )  # fmt: skip
        assert bio.read_opencv_yaml(path)[0].lensmodel == name
    # a larger model pads with zeros, a smaller one drops only zeros
    path = write_fs(
        tmp_path / "d5.yml", image_width=640, image_height=480, camera_matrix=K,
        distortion_coefficients=np.array([[0.1, 0.01, 0.0, 0.0, 0.0]]),
    )  # fmt: skip
    [c8] = bio.read_opencv_yaml(path, lensmodel="opencv8")
    np.testing.assert_array_equal(c8.distortion, [0.1, 0.01, 0, 0, 0, 0, 0, 0])
    [c4] = bio.read_opencv_yaml(path, lensmodel="opencv4")
    np.testing.assert_array_equal(c4.distortion, [0.1, 0.01, 0, 0])
    [c0] = bio.read_opencv_yaml(tmp_path / "d5.yml", lensmodel="opencv5")
    assert c0.lensmodel == "opencv5"
    with pytest.raises(InputError, match="non-zero ones beyond 0"):
        bio.read_opencv_yaml(path, lensmodel="pinhole")
    with pytest.raises(InputError, match="fisheye"):
        bio.read_opencv_yaml(path, lensmodel="fisheye")


@pytest.mark.parametrize(
    ("items", "match"),
    [
        ({"foo": 1, "bar": "x"}, "has no camera matrix.*Keys found: foo, bar"),
        ({"camera_name": "x", "projection_matrix": np.eye(3)}, "use read_ros_camera_info"),
        ({"image_width": 640, "image_height": 480, "camera_matrix": np.eye(3)}, "no distortion"),
        (
            {"image_width": 640, "image_height": 480, "camera_matrix": np.eye(3),
             "distortion_coefficients": np.zeros((1, 6))},
            "6 distortion coefficients match no OpenCV lens model",
        ),
        (
            {"image_width": 640, "image_height": 480,
             "camera_matrix": np.array([[500.0, 1.0, 320], [0, 500, 240], [0, 0, 1]]),
             "distortion_coefficients": np.zeros((1, 5))},
            "no skew",
        ),
        (
            {"image_width": 640, "image_height": 480, "camera_matrix": np.eye(2),
             "distortion_coefficients": np.zeros((1, 5))},
            "must be 3x3",
        ),
        (
            {"image_width": 640, "image_height": 480, "M1": np.eye(3), "D1": np.zeros((1, 5)),
             "M2": np.eye(3), "D2": np.zeros((1, 5)), "R": np.eye(3) * 2, "T": np.zeros((3, 1))},
            "not a rotation matrix",
        ),
        (
            {"image_width": 640, "image_height": 480, "M1": np.eye(3), "D1": np.zeros((1, 5)),
             "M2": np.eye(3), "D2": np.zeros((1, 5)), "R": np.eye(3)},
            "only one of 'R', 'T'",
        ),
        (
            {"image_width": 640, "image_height": 480, "camera_matrix": np.eye(3),
             "distortion_coefficients": np.zeros((1, 5)), "lensmodel": "opencv99"},
            "unknown lens model",
        ),
    ],
)  # fmt: skip
def test_opencv_yaml_bad_files(tmp_path, items, match):
    path = write_fs(tmp_path / "bad.yml", **items)
    with pytest.raises(InputError, match=match):
        bio.read_opencv_yaml(path)


def test_opencv_yaml_unparsable_file(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("%YAML:1.0\nfoo: [1, 2\n bar")
    with pytest.raises(InputError, match="could not be"):
        bio.read_opencv_yaml(path)
    with pytest.raises(InputError, match="at least one camera"):
        bio.write_opencv_yaml(tmp_path / "x.yml", [])


# --------------------------------------------------------------------------- ROS camera_info


@pytest.mark.parametrize("lensmodel", ["pinhole", "opencv4", "opencv5", "opencv8", "fisheye"])
def test_ros_round_trip(tmp_path, lensmodel):
    camera = make_camera(lensmodel, rt=np.zeros(6))
    path = tmp_path / "left.yaml"
    bio.write_ros_camera_info(path, camera, camera_name="left")
    doc = yaml.safe_load(path.read_text())
    assert list(doc) == [
        "image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
        "distortion_coefficients", "rectification_matrix", "projection_matrix",
    ]  # fmt: skip
    assert doc["camera_name"] == "left"
    assert (doc["image_width"], doc["image_height"]) == camera.imagersize
    assert doc["camera_matrix"] == {"rows": 3, "cols": 3, "data": camera.K.ravel().tolist()}
    assert doc["projection_matrix"]["data"][:3] == camera.K[0].tolist()
    assert doc["rectification_matrix"]["data"] == np.eye(3).ravel().tolist()
    D = doc["distortion_coefficients"]
    assert D["rows"] * D["cols"] == len(D["data"])
    expected_model = {"opencv8": "rational_polynomial", "fisheye": "equidistant"}
    assert doc["distortion_model"] == expected_model.get(lensmodel, "plumb_bob")

    read = bio.read_ros_camera_info(path)
    if lensmodel in ("pinhole", "opencv4"):
        # plumb_bob carries 5 coefficients; the zero k3 (or zeros) project the same
        assert read.lensmodel == "opencv5"
        read = bio.read_ros_camera_info(path, lensmodel=lensmodel)
    assert_same_camera(read, camera)


@pytest.mark.parametrize("lensmodel", ["opencv12", "opencv14"])
def test_ros_refuses_models_ros_lacks(tmp_path, lensmodel):
    with pytest.raises(LensModelError, match="OpenCV YAML"):
        bio.write_ros_camera_info(tmp_path / "x.yaml", make_camera(lensmodel))
    assert list(tmp_path.iterdir()) == []


def test_ros_reads_camera_calibration_parsers_file(tmp_path):
    # the layout camera_calibration_parsers writes; old files have no distortion_model
    path = tmp_path / "ost.yaml"
    path.write_text(
        "image_width: 800\nimage_height: 600\ncamera_name: 00b09d01\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        "  data: [538.6, 0, 457.7, 0, 539.7, 297.0, 0, 0, 1]\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [-0.3, 0.08, 0.0028, -1.5e-4, 0]\n"
        "rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n"
        "projection_matrix:\n  rows: 3\n  cols: 4\n"
        "  data: [538.6, 0, 457.7, 0, 0, 539.7, 297.0, 0, 0, 0, 1, 0]\n"
    )
    camera = bio.read_ros_camera_info(path)
    assert camera.lensmodel == "opencv5"
    assert camera.imagersize == (800, 600)
    np.testing.assert_array_equal(
        np.asarray(camera.intrinsics), [538.6, 539.7, 457.7, 297.0, -0.3, 0.08, 0.0028, -1.5e-4, 0]
    )
    # cv2.FileStorage cannot parse this one (camera_name 00b09d01): the error points to ROS
    with pytest.raises(InputError, match="use read_ros_camera_info"):
        bio.read_opencv_yaml(path)
    # one it can parse is read through its untagged {rows, cols, data} matrices
    path.write_text(path.read_text().replace("00b09d01", "left"))
    [same] = bio.read_opencv_yaml(path)
    assert_same_camera(same, camera)


def test_ros_from_real_opencv_calibration(tmp_path):
    need_chessboard()
    [camera] = bio.read_opencv_yaml(CHESS / "opencv_reference_left_intrinsics.yml")
    path = tmp_path / "left.yaml"
    bio.write_ros_camera_info(path, camera)
    assert_same_camera(bio.read_ros_camera_info(path), camera)
    with pytest.raises(InputError, match="use read_opencv_yaml"):
        bio.read_ros_camera_info(CHESS / "opencv_reference_left_intrinsics.yml")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("image_width: [1, 2\n", "not valid YAML"),
        ("- 1\n- 2\n", "must be a YAML mapping"),
        ("image_width: 640\nimage_height: 480\n", "lacks 'camera_matrix', 'distortion_coeff"),
        (
            "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 2]}\n"
            "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n",
            "says 3x3 but has 2 numbers",
        ),
        (
            "image_width: 640\nimage_height: 480\n"
            "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
            "distortion_model: kannala_brandt\n"
            "distortion_coefficients: {rows: 1, cols: 4, data: [0, 0, 0, 0]}\n",
            "unknown distortion_model 'kannala_brandt'",
        ),
        (
            "image_width: 640\nimage_height: 480\n"
            "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
            "distortion_model: rational_polynomial\n"
            "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n",
            "with 5 coefficients; expected 8 or 12 or 14",
        ),
        (
            "image_width: -640\nimage_height: 480\n"
            "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
            "distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}\n",
            "positive whole number",
        ),
    ],
)
def test_ros_bad_files(tmp_path, text, match):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(InputError, match=match):
        bio.read_ros_camera_info(path)
