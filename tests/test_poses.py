"""binjax.io robot pose files: ViSP, 4x4 matrices, time-stamped CSV; round trips and bad input."""

from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from binjax.errors import InputError
from binjax.io import POSE_FORMATS, read_pose_csv, read_robot_poses, write_robot_poses

REALDATA = Path(__file__).resolve().parents[1].parent / "shared" / "realdata"
VISP_IN_HAND = REALDATA / "visp_franka_handeye" / "eye-in-hand"
ETHZ = REALDATA / "ethz_handeye_robot_arm_poses"


def _random_T(rng, n, *, scale_m=0.5):
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=rng.integers(1 << 31)).as_matrix()
    T[:, :3, 3] = rng.uniform(-scale_m, scale_m, (n, 3))
    return T


def test_formats_are_the_documented_ones():
    assert POSE_FORMATS == ("visp", "matrix4x4", "csv-xyz-qxyzw")


def test_visp_eye_in_hand_files_parse():
    if not VISP_IN_HAND.is_dir():
        pytest.skip(f"real data not found at {VISP_IN_HAND}")
    paths = sorted(VISP_IN_HAND.glob("franka_pose_rPe_*.yaml"))
    assert len(paths) == 8
    numbers, T = read_robot_poses(paths, fmt="visp")
    assert numbers == list(range(1, 9))
    assert T.shape == (8, 4, 4) and T.dtype == np.float64
    for p, m in zip(paths, T, strict=True):
        v = np.asarray(yaml.safe_load(p.read_text())["data"], dtype=np.float64).ravel()
        R_cv, _ = cv2.Rodrigues(v[3:])
        np.testing.assert_allclose(m[:3, :3], R_cv, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(m[:3, 3], v[:3])
        np.testing.assert_array_equal(m[3], [0, 0, 0, 1])
    # a plausible Franka workspace: flange within a metre of the base
    assert np.all(np.linalg.norm(T[:, :3, 3], axis=1) < 1.0)


def test_visp_single_path_and_small_angles(tmp_path):
    p = tmp_path / "pose_7.yaml"
    p.write_text(
        "rows: 6\ncols: 1\ndata:\n  - [0.1]\n  - [0.2]\n  - [0.3]\n  - [1e-12]\n  - [0]\n  - [0]\n"
    )
    numbers, T = read_robot_poses(p, fmt="visp")
    assert numbers == [7]
    np.testing.assert_allclose(T[0, :3, :3], cv2.Rodrigues(np.array([1e-12, 0, 0]))[0], atol=1e-15)


@pytest.mark.parametrize("layout", ["4x4", "1x16", "3x4"])
def test_matrix4x4_one_file_per_view(tmp_path, layout):
    rng = np.random.default_rng(1)
    T = _random_T(rng, 3)
    paths = []
    for k, m in zip((3, 10, 2), T, strict=True):
        p = tmp_path / f"pose_{k:02d}.txt"
        rows = {"4x4": m, "1x16": m.reshape(1, 16), "3x4": m[:3]}[layout]
        p.write_text("\n".join(" ".join(repr(float(v)) for v in r) for r in rows) + "\n")
        paths.append(p)
    numbers, got = read_robot_poses(paths, fmt="matrix4x4")
    assert numbers == [3, 10, 2]
    np.testing.assert_allclose(got, T, rtol=0, atol=1e-15)


def test_matrix4x4_one_file_round_trip(tmp_path):
    rng = np.random.default_rng(2)
    T = _random_T(rng, 12)
    path = write_robot_poses(tmp_path / "poses.txt", T)
    assert path.read_text().startswith("# ")
    numbers, got = read_robot_poses(path, fmt="matrix4x4")
    assert numbers == [None] * 12
    np.testing.assert_allclose(got, T, rtol=0, atol=1e-15)
    # commas are separators too
    text = path.read_text().replace(" ", ", ").replace("#,", "#")
    (tmp_path / "commas.txt").write_text(text)
    np.testing.assert_allclose(
        read_robot_poses(tmp_path / "commas.txt", fmt="matrix4x4")[1], T, atol=1e-15
    )


def test_csv_round_trip_with_times(tmp_path):
    rng = np.random.default_rng(3)
    T = _random_T(rng, 20)
    t = 1.5e9 + np.sort(rng.uniform(0, 10, 20))
    path = write_robot_poses(tmp_path / "poses.csv", T, fmt="csv-xyz-qxyzw", t=t)
    t_got, T_got = read_pose_csv(path)
    np.testing.assert_array_equal(t_got, t)
    np.testing.assert_allclose(T_got, T, rtol=0, atol=1e-14)
    numbers, T_robot = read_robot_poses(path, fmt="csv-xyz-qxyzw")
    assert numbers == [None] * 20
    np.testing.assert_allclose(T_robot, T, rtol=0, atol=1e-14)


def test_csv_quaternion_is_scalar_last_and_matches_scipy(tmp_path):
    q_xyzw = np.array([[0.1, -0.2, 0.3, 0.9], [0.0, 0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0]])
    q_xyzw /= np.linalg.norm(q_xyzw, axis=1, keepdims=True)
    lines = ["t,x,y,z,qx,qy,qz,qw"]  # a header line is skipped
    lines += [
        f"{k}, 0.1, 0.2, 0.3, " + ", ".join(repr(float(v)) for v in q) for k, q in enumerate(q_xyzw)
    ]
    (tmp_path / "q.csv").write_text("\n".join(lines) + "\n")
    t, T = read_pose_csv(tmp_path / "q.csv")
    np.testing.assert_array_equal(t, [0, 1, 2])
    np.testing.assert_allclose(T[:, :3, :3], Rotation.from_quat(q_xyzw).as_matrix(), atol=1e-15)


def test_ethz_csv_files_parse():
    if not ETHZ.is_dir():
        pytest.skip(f"real data not found at {ETHZ}")
    for name, n, hz in [
        ("robot_arm_complete_bag_color_and_ir_base_link_sr300_hinge.csv", 2817, 50),
        ("robot_arm_complete_bag_color_and_ir_target_ir.csv", 1703, 30),
    ]:
        t, T = read_pose_csv(ETHZ / name)
        assert t.shape == (n,) and T.shape == (n, 4, 4)
        assert abs(1 / np.median(np.diff(t)) - hz) < 1
        R = T[:, :3, :3]
        np.testing.assert_allclose(
            np.swapaxes(R, 1, 2) @ R, np.broadcast_to(np.eye(3), R.shape), atol=1e-12
        )


# ---------------------------------------------------------------- bad input


def _write_matrix(path: Path, m: np.ndarray) -> Path:
    path.write_text("\n".join(" ".join(repr(float(v)) for v in r) for r in m.reshape(4, 4)) + "\n")
    return path


def test_unknown_format_lists_choices(tmp_path):
    with pytest.raises(InputError, match="visp, matrix4x4, csv-xyz-qxyzw"):
        read_robot_poses(tmp_path / "x.txt", fmt="quaternion")


def test_missing_and_malformed_files_are_named(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_robot_poses(tmp_path / "absent.yaml", fmt="visp")
    with pytest.raises(InputError, match="no pose files"):
        read_robot_poses([], fmt="visp")
    bad = tmp_path / "pose_1.yaml"
    bad.write_text("rows: 6\ncols: 1\ndata: [[1], [2], [3]]\n")
    with pytest.raises(InputError, match=r"pose_1\.yaml.*3 numbers, not 6"):
        read_robot_poses(bad, fmt="visp")
    bad.write_text("data: [unclosed\n")
    with pytest.raises(InputError, match=r"pose_1\.yaml: not valid YAML"):
        read_robot_poses(bad, fmt="visp")
    m = tmp_path / "m.txt"
    m.write_text("1 0 0 0\n0 1 0 0\n0 0 one 0\n0 0 0 1\n")
    with pytest.raises(InputError, match=r"m\.txt:3: 'one' is not a number"):
        read_robot_poses(m, fmt="matrix4x4")
    m.write_text("1 0 0 0\n0 1 0 0\n0 0 1\n")
    with pytest.raises(InputError, match=r"m\.txt: expected a 4x4 matrix"):
        read_robot_poses(m, fmt="matrix4x4")
    c = tmp_path / "c.csv"
    c.write_text("0, 1, 2, 3, 0, 0, 0\n")
    with pytest.raises(InputError, match=r"c\.csv:1: 7 numbers; expected 8"):
        read_pose_csv(c)
    c.write_text("0, 0.1, 0.2, 0.3, 0, 0, 0, 1\n0, 0.1, 0.2, 0.3, 0, 0, 0, 1\n")
    with pytest.raises(InputError, match="share the time stamp"):
        read_pose_csv(c)


def test_not_a_rotation(tmp_path):
    m = np.eye(4)
    m[0, 0] = 1.001
    with pytest.raises(InputError, match=r"not a rotation matrix \(\|R\^T R - I\|"):
        read_robot_poses(_write_matrix(tmp_path / "scaled.txt", m), fmt="matrix4x4")
    m = np.diag([1.0, 1.0, -1.0, 1.0])  # a reflection
    with pytest.raises(InputError, match=r"reflection.*scaled|reflection"):
        read_robot_poses(_write_matrix(tmp_path / "mirror.txt", m), fmt="matrix4x4")
    m = np.eye(4)
    m[3, 0] = 0.5
    with pytest.raises(InputError, match=r"last row .* not \[0, 0, 0, 1\]"):
        read_robot_poses(_write_matrix(tmp_path / "row.txt", m), fmt="matrix4x4")
    c = tmp_path / "c.csv"
    c.write_text("0, 0.1, 0.2, 0.3, 0, 0, 0, 1\n1, 0.1, 0.2, 0.3, 0.5, 0, 0, 0.5\n")
    with pytest.raises(InputError, match=r"c\.csv:2: the quaternion .* norm 0\.707107"):
        read_robot_poses(c, fmt="csv-xyz-qxyzw")
    with pytest.raises(InputError, match="not a rotation"):
        write_robot_poses(tmp_path / "w.txt", np.diag([2.0, 1.0, 1.0, 1.0]))


def test_millimetres_are_caught(tmp_path):
    rng = np.random.default_rng(4)
    T = _random_T(rng, 5, scale_m=0.5)
    T[:, :3, 3] *= 1000
    T[:, :3, 3] += 300  # typical robot positions in mm
    path = write_robot_poses(tmp_path / "mm.txt", T)
    with pytest.raises(InputError, match="look like millimetres; binjax wants metres: divide"):
        read_robot_poses(path, fmt="matrix4x4")
    if VISP_IN_HAND.is_dir():  # ViSP's file with its translation in mm
        raw = yaml.safe_load((VISP_IN_HAND / "franka_pose_rPe_1.yaml").read_text())
        raw["data"] = [[v[0] * 1000] for v in raw["data"][:3]] + raw["data"][3:]
        p = tmp_path / "pose_1.yaml"
        p.write_text(yaml.safe_dump(raw))
        with pytest.raises(InputError, match="millimetres"):
            read_robot_poses([p], fmt="visp")


def test_nan_is_caught(tmp_path):
    p = tmp_path / "pose_2.yaml"
    p.write_text("rows: 6\ncols: 1\ndata: [[0.1], [.nan], [0.3], [0], [0], [0]]\n")
    with pytest.raises(InputError, match=r"pose_2\.yaml: the pose holds NaN"):
        read_robot_poses(p, fmt="visp")
    c = tmp_path / "c.csv"
    c.write_text("0, 0.1, nan, 0.3, 0, 0, 0, 1\n")
    with pytest.raises(InputError, match=r"c\.csv:1: the pose holds NaN"):
        read_pose_csv(c)
    with pytest.raises(InputError, match="NaN"):
        write_robot_poses(tmp_path / "w.txt", np.full((4, 4), np.nan))


def test_duplicate_numbers_and_several_multi_pose_files(tmp_path):
    a = _write_matrix(tmp_path / "pose_1.txt", np.eye(4))
    b = _write_matrix(tmp_path / "pose_01.txt", np.eye(4))
    with pytest.raises(InputError, match="both carry the number 1"):
        read_robot_poses([a, b], fmt="matrix4x4")
    many = write_robot_poses(tmp_path / "many.txt", np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(InputError, match="3 lines of 16 numbers in one of several pose files"):
        read_robot_poses([a, many], fmt="matrix4x4")
    with pytest.raises(InputError, match="visp is one file per view"):
        write_robot_poses(tmp_path / "w.yaml", np.eye(4), fmt="visp")
    with pytest.raises(InputError, match="needs the time stamps"):
        write_robot_poses(tmp_path / "w.csv", np.eye(4), fmt="csv-xyz-qxyzw")
