"""Robot-controller and ROS pose formats (issue 15): worked examples from the vendors' sources, readers, writers,
and the target: the demo's data set rewritten in every format calibrates to the same poses as the original."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from graphcal import robot
from graphcal.calibration import calibrate
from graphcal.datasets import load_dataset, readers
from graphcal.datasets.readers import EulerConvention, read_controller_poses, write_controller_table
from graphcal.datasets.readers.ros import format_tf2_echo
from graphcal.errors import FileFormatError
from graphcal.pose import invert
from graphcal.synthetic import make_scene


def write_yaml(path, data):
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def one_row(tmp_path, fmt, row, **kw):
    p = tmp_path / f"{fmt}.txt"
    p.write_text(row + "\n")
    return read_controller_poses(p, fmt, **kw)[0]


# ============================================================================================ worked examples
# Each number below is printed in the source named beside it; the bound is the rounding of the printed digits.


def test_ur_rotation_vector_against_the_urscript_manual(tmp_path):
    # Universal Robots, URScript manual (SW 5.21 / SW 10.7), rotvec2rpy: rotvec2rpy([3.14,1.57,0]) returns
    # [-2.80856, -0.16202, 0.9], with "Rrpy = Rz(yaw)Ry(pitch)Rx(roll)"; rpy2rotvec([3.14,1.57,0]) returns
    # [2.22153, 0.00177, -2.21976]. Printed with 5 decimals: the matrices agree to 2e-5.
    h = one_row(tmp_path, "ur", "p[0.1, -0.2, 0.3, 3.14, 1.57, 0]")
    np.testing.assert_allclose(h[:3, :3], rz(0.9) @ ry(-0.16202) @ rx(-2.80856), atol=2e-5)
    np.testing.assert_allclose(h[:3, 3], [0.1, -0.2, 0.3], atol=1e-15)  # metres, UR's unit
    h2 = one_row(tmp_path, "ur", "[0, 0, 0, 2.22153, 0.00177, -2.21976]")
    np.testing.assert_allclose(h2[:3, :3], rz(0.0) @ ry(1.57) @ rx(3.14), atol=2e-5)


def test_ur_rotation_vector_is_visp_theta_u(tmp_path):
    # The UR rotation vector is ViSP's theta-u (vpThetaUVector): one reader, one rotation, to rounding.
    v = [0.41, -0.22, 0.9, 0.3, -1.2, 2.1]
    h = one_row(tmp_path, "ur", " ".join(map(str, v)))
    np.testing.assert_allclose(h, readers.theta_u_to_matrix(v), atol=1e-15)


def test_abb_quaternion_against_the_rapid_reference_manual(tmp_path):
    # ABB RAPID Reference Manual, data type orient, Example 1: a tool whose z' points along the base x, y' = y:
    # x' = (0, 0, -1), y' = (0, 1, 0), z' = (1, 0, 0) -> q1 = 0.707, q2 = 0, q3 = 0.707, q4 = 0 (3 decimals).
    h = one_row(tmp_path, "abb", "100, 200, 300, 0.707, 0, 0.707, 0")
    np.testing.assert_allclose(h[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-3)
    np.testing.assert_allclose(h[:3, 3], [0.1, 0.2, 0.3], atol=1e-15)  # mm, ABB's unit
    # Example 2: rotated 30 deg: x' = (cos30, 0, -sin30), z' = (sin30, 0, cos30) -> [0.965926, 0, 0.258819, 0].
    h2 = one_row(tmp_path, "abb", "0 0 0 0.965926 0 0.258819 0")
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    np.testing.assert_allclose(h2[:3, :3], [[c, 0, s], [0, 1, 0], [-s, 0, c]], atol=2e-6)


def rc_visard_quaternion(a_z, b_y, c_x):
    """The quaternion (x, y, z, w) of the Roboception rc_visard / rc_cube manual's appendix "Pose formats" for
    KUKA A, B, C (and FANUC R, P, W; Yaskawa Rz, Ry, Rx), radians, written as the manual prints it."""
    ca, sa = math.cos(a_z / 2), math.sin(a_z / 2)
    cb, sb = math.cos(b_y / 2), math.sin(b_y / 2)
    cc, sc = math.cos(c_x / 2), math.sin(c_x / 2)
    return np.array(
        [
            ca * cb * sc - sa * sb * cc,
            ca * sb * cc + sa * cb * sc,
            sa * cb * cc - ca * sb * sc,
            ca * cb * cc + sa * sb * sc,
        ]
    )


@pytest.mark.parametrize("fmt", ["kuka", "fanuc", "yaskawa"])
def test_euler_controllers_against_the_rc_visard_manual(tmp_path, fmt):
    # rc_visard manual, appendix "Pose formats": KUKA XYZ-ABC "rz(A) ry(B) rx(C)", FANUC XYZ-WPR "rz(R) ry(P)
    # rx(W)", Yaskawa "rz(Rz) ry(Ry) rx(Rx)", positions in mm, angles in degrees, and each one's quaternion formula.
    # The formula is evaluated here as printed; our matrix must be that quaternion's (exactly, to rounding).
    z_deg, y_deg, x_deg = 51.3, -23.7, 141.9
    row = {
        "kuka": f"250 -80 1200 {z_deg} {y_deg} {x_deg}",  # X Y Z A B C
        "fanuc": f"250 -80 1200 {x_deg} {y_deg} {z_deg}",  # X Y Z W P R
        "yaskawa": f"250 -80 1200 {x_deg} {y_deg} {z_deg}",  # X Y Z Rx Ry Rz
    }[fmt]
    h = one_row(tmp_path, fmt, row)
    x, y, z, w = rc_visard_quaternion(*np.radians([z_deg, y_deg, x_deg]))
    expected = robot.from_position_quaternion([250, -80, 1200], [w, x, y, z], order="wxyz", unit="mm")
    np.testing.assert_allclose(h, expected, atol=1e-14)


def test_kuka_is_the_ur_manuals_rpy(tmp_path):
    # The URScript manual's RPY (Rz(yaw) Ry(pitch) Rx(roll)) is KUKA's A, B, C = yaw, pitch, roll: the UR worked
    # example read as a KUKA row gives the same rotation as the rotation vector [3.14, 1.57, 0].
    yaw, pitch, roll = 0.9, -0.16202, -2.80856
    h = one_row(tmp_path, "kuka", " ".join(str(math.degrees(a)) for a in (0, 0, 0, yaw, pitch, roll)))
    np.testing.assert_allclose(h, robot.from_rotation_vector([0, 0, 0], [3.14, 1.57, 0], unit="m"), atol=2e-5)


def test_tf2_echo_against_the_ros2_tutorial(tmp_path):
    # ROS 2 documentation, Tutorials > tf2 > "Writing a broadcaster (Python)" (Humble and later): the block that
    # `ros2 run tf2_ros tf2_echo world turtle1` prints, with its matrix; 3 decimals printed.
    text = """\
At time 1714913843.708748879
- Translation: [4.541, 3.889, 0.000]
- Rotation: in Quaternion [0.000, 0.000, 0.999, -0.035]
- Rotation: in RPY (radian) [0.000, -0.000, -3.072]
- Rotation: in RPY (degree) [0.000, -0.000, -176.013]
- Matrix:
 -0.998  0.070  0.000  4.541
 -0.070 -0.998  0.000  3.889
  0.000  0.000  1.000  0.000
  0.000  0.000  0.000  1.000
"""
    (tmp_path / "echo.txt").write_text(text)
    (h,) = readers.read_tf2_echo(tmp_path / "echo.txt")
    matrix = [[-0.998, 0.070, 0, 4.541], [-0.070, -0.998, 0, 3.889], [0, 0, 1, 0], [0, 0, 0, 1]]
    np.testing.assert_allclose(h, matrix, atol=2e-3)  # the quaternion's 3 decimals
    # tf2_echo world turtle1 prints world_H_turtle1: the turtle's origin in world coordinates is the translation.
    np.testing.assert_allclose(h @ [0, 0, 0, 1], [4.541, 3.889, 0, 1], atol=1e-12)


def test_ros1_tf_echo_layout(tmp_path):
    # ROS 1 `rosrun tf tf_echo /base_link /left_ee_link` (saved in the public repository Zray26/pick_bolt,
    # tf_cal.py): the RPY line continues without the "- Rotation:" prefix; the quaternion agrees with the RPY
    # (tf's getRPY: R = Rz(yaw) Ry(pitch) Rx(roll)) to the 3 decimals printed.
    text = """\
At time 1629391205.927
- Translation: [0.819, 0.154, 1.073]
- Rotation: in Quaternion [0.721, -0.686, -0.028, 0.094]
            in RPY (radian) [2.966, -0.090, -1.512]
            in RPY (degree) [169.948, -5.140, -86.652]
At time 1629391206.668
- Translation: [0.819, 0.154, 1.073]
- Rotation: in Quaternion [0.721, -0.686, -0.028, 0.094]
            in RPY (radian) [2.966, -0.090, -1.512]
            in RPY (degree) [169.948, -5.140, -86.652]
"""
    (tmp_path / "echo.txt").write_text(text)
    hs = readers.read_tf2_echo(tmp_path / "echo.txt")
    assert hs.shape == (2, 4, 4)
    np.testing.assert_allclose(hs[0][:3, :3], rz(-1.512) @ ry(-0.090) @ rx(2.966), atol=3e-3)


# ============================================================================================ reading tables
def test_header_selects_columns_by_name(tmp_path):
    # UR's RTDE recorder writes a header of field names and more columns than the pose.
    p = tmp_path / "robot_data.csv"
    p.write_text(
        "timestamp actual_TCP_pose_0 actual_TCP_pose_1 actual_TCP_pose_2 actual_TCP_pose_3 actual_TCP_pose_4 "
        "actual_TCP_pose_5 actual_q_0\n"
        "12.5 0.1 0.2 0.3 0.0 3.1 0.2 1.57\n"
    )
    (h,) = read_controller_poses(p, "ur")
    np.testing.assert_allclose(h, robot.from_rotation_vector([0.1, 0.2, 0.3], [0, 3.1, 0.2], unit="m"), atol=0)
    # An ABB table whose header gives the quaternion scalar last is read by the names, not by position.
    q = tmp_path / "abb.csv"
    q.write_text("x,y,z,qx,qy,qz,qw\n100,0,0,0,0,0.6,0.8\n")
    (g,) = read_controller_poses(q, "abb")
    np.testing.assert_allclose(g, robot.from_position_quaternion([0.1, 0, 0], [0.8, 0, 0, 0.6], order="wxyz", unit="m"))


def test_header_unit_that_contradicts_the_unit_is_refused(tmp_path):
    p = tmp_path / "kuka.csv"
    p.write_text("X [m], Y [m], Z [m], A, B, C\n0.5, 0.1, 0.9, 0, 90, 0\n")
    with pytest.raises(FileFormatError, match=r"line 1.*header says column 'x' is in m.*kuka reads it in mm"):
        read_controller_poses(p, "kuka")
    np.testing.assert_allclose(read_controller_poses(p, "kuka", unit="m")[0][:3, 3], [0.5, 0.1, 0.9])


def test_writer_round_trips_every_format(tmp_path):
    hs = make_scene("moving", num_images=7, seed=11).problem.base_H_tool
    for fmt in readers.CONTROLLER_FORMATS:
        euler = EulerConvention("xzx", False, True) if fmt == "euler" else None
        unit = "mm" if fmt == "euler" else None
        for delimiter in (",", "\t", " "):
            p = write_controller_table(
                tmp_path / f"{fmt}-{ord(delimiter)}.txt", hs, fmt, unit=unit, euler=euler, delimiter=delimiter
            )
            back = read_controller_poses(p, fmt, unit=unit, euler=euler)
            # 17 significant digits, degrees <-> radians: a few ulps.
            np.testing.assert_allclose(back, hs, atol=1e-14, err_msg=f"{fmt} {delimiter!r}")
    with pytest.raises(Exception, match="exists"):
        write_controller_table(tmp_path / "kuka-44.txt", hs, "kuka")


# ============================================================================================ the target
def _rows_as(fmt: str, hs: np.ndarray, folder, name: str) -> dict:
    """Write ``hs`` (base_H_tool, metres) in ``fmt`` into ``folder``; return its manifest entry."""
    entry: dict = {"format": fmt, "file": name, "transform": "base_H_tool"}
    if fmt == "euler":
        entry.update(axes="zyz", intrinsic=True, degrees=False, unit="m")
        write_controller_table(folder / name, hs, fmt, unit="m", euler=EulerConvention("zyz", True, False))
    elif fmt in readers.CONTROLLER_FORMATS:
        write_controller_table(folder / name, hs, fmt)
    elif fmt == "ros_pose_yaml":
        readers.write_ros_pose_yaml(folder / name, hs)
    elif fmt == "ros_transform_stamped":
        readers.write_ros_pose_yaml(folder / name, hs, kind="transform_stamped")
        entry.update(format="ros_pose_yaml", frame_id="base_link", child_frame_id="tool0")
    else:  # tf2_echo's layout, printed with 17 decimals (tf2_echo itself prints 3: see docs/datasets.md)
        (folder / name).write_text(format_tf2_echo(hs, decimals=17))
    return entry


FORMATS = ["ur", "kuka", "fanuc", "yaskawa", "abb", "euler", "ros_pose_yaml", "ros_transform_stamped", "ros_tf_echo"]


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_demo_in_every_format_calibrates_to_the_same_poses(tmp_path, setup):
    # The demo's scene (graphcal demo: make_scene(setup, 18 images, seed 2026 / 2027)); the plate poses with noise
    # so that the fit is not the truth itself, as pose pairs (json_4x4, fast: no image detection).
    scene = make_scene(setup, num_images=18, pixel_noise=0.2, seed=2026 if setup == "moving" else 2027)
    base_H_tool = scene.problem.base_H_tool
    rng = np.random.default_rng(7)
    noisy = []
    for c in scene.cam_H_cal:
        d = robot.from_rotation_vector(rng.normal(0, 1e-3, 3), rng.normal(0, 2e-3, 3), unit="m")
        noisy.append(c @ d)
    (tmp_path / "target.json").write_text(json.dumps([c.tolist() for c in noisy]))
    target = {"format": "json_4x4", "file": "target.json", "unit": "m", "transform": "cam_H_target"}

    def fit(folder, robot_entry):
        write_yaml(folder / "graphcal.yaml", {"setup": setup, "robot_poses": robot_entry, "target_poses": target})
        ds = load_dataset(folder)
        return ds, calibrate(ds.problem())

    (tmp_path / "original").mkdir()
    (tmp_path / "original" / "target.json").write_text((tmp_path / "target.json").read_text())
    (tmp_path / "original" / "robot.json").write_text(json.dumps([h.tolist() for h in base_H_tool]))
    _, ref = fit(
        tmp_path / "original", {"format": "json_4x4", "file": "robot.json", "unit": "m", "transform": "base_H_tool"}
    )
    for fmt in FORMATS:
        folder = tmp_path / fmt
        folder.mkdir()
        (folder / "target.json").write_text((tmp_path / "target.json").read_text())
        ds, res = fit(folder, _rows_as(fmt, base_H_tool, folder, "poses.txt"))
        np.testing.assert_allclose(ds.base_H_tool, base_H_tool, atol=1e-13, err_msg=fmt)
        for name, h in ref.poses.items():
            d = invert(h) @ res.poses[name]
            # sin(angle) from the skew part: exact near 0, where acos of the trace loses half the digits.
            skew = np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]]) / 2
            angle = float(np.linalg.norm(skew))
            # The target: 1e-9 m and 1e-9 rad (the inputs agree to ~1e-15; the solver repeats itself).
            assert np.linalg.norm(d[:3, 3]) < 1e-9 and angle < 1e-9, (fmt, name, d)


# ============================================================================================ graphcal convert
def _cli(capsys, *argv):
    from graphcal.cli import main

    code = main([str(a) for a in argv] + ["--json"])
    out = capsys.readouterr().out
    return code, json.loads(out[out.index("{") :])


def test_convert_uses_the_controllers_unit(capsys):
    # --kuka without --unit reads mm (KUKA's unit), as the manifest's kuka format does; --ur reads metres.
    code, doc = _cli(capsys, "convert", "--kuka", 500, 100, 800, 10, 20, 30)
    assert code == 0 and doc["unit"] == "mm"
    expected = robot.from_euler_zyx_abc(500, 100, 800, 10, 20, 30, unit="mm")
    np.testing.assert_allclose(np.array(doc["matrix"])[:3, 3] / 1000, expected[:3, 3], atol=1e-15)
    code, doc = _cli(capsys, "convert", "--ur", 0.5, 0.1, 0.8, 0, 3.1, 0.2)
    assert code == 0 and doc["unit"] == "m" and np.allclose(np.array(doc["matrix"])[:3, 3], [0.5, 0.1, 0.8])


def test_convert_a_whole_table(tmp_path, capsys):
    hs = make_scene("moving", num_images=9, seed=4).problem.base_H_tool
    src = write_controller_table(tmp_path / "kuka.csv", hs, "kuka")
    code, doc = _cli(
        capsys, "convert", "--table", src, "--from", "kuka", "--to", "abb", "--write", tmp_path / "abb.csv"
    )
    assert code == 0 and len(doc["rows"]) == 9 and doc["unit"] == "mm"
    np.testing.assert_allclose(read_controller_poses(tmp_path / "abb.csv", "abb"), hs, atol=1e-14)
    code, doc = _cli(
        capsys, "convert", "--table", src, "--from", "kuka", "--to", "halcon", "--write", tmp_path / "p-{i}.dat"
    )
    assert code == 0 and len(doc["written"]) == 9
    from graphcal.io.pose_files import read_halcon_pose_file
    from graphcal.pose import halcon_pose_to_matrix

    h5 = halcon_pose_to_matrix(read_halcon_pose_file(tmp_path / "p-5.dat"))  # metres, as HALCON's label says
    np.testing.assert_allclose(h5, hs[4], atol=1e-12)  # (HALCON files print 15 digits)
    code, _ = _cli(capsys, "convert", "--table", src, "--from", "kuka", "--to", "abb", "--write", tmp_path / "abb.csv")
    assert code == 3  # exists: nothing overwritten without --force
    code, doc = _cli(
        capsys, "convert", "--table", src, "--from", "kuka", "--to", "halcon", "--write", tmp_path / "no" / "p-{i}.dat"
    )
    assert code == 2 and doc["error"].startswith("--write: folder") and "does not exist" in doc["error"], doc
    # ROS poses are metres: a KUKA (mm) table converts without --out-unit.
    out = tmp_path / "ros.yaml"
    code, _ = _cli(capsys, "convert", "--table", src, "--from", "kuka", "--to", "ros_pose_yaml", "--write", out)
    assert code == 0
    np.testing.assert_allclose(readers.read_ros_pose_yaml(out), hs, rtol=0, atol=1e-12)


def test_a_unit_conversion_writes_the_decimals_the_user_wrote(tmp_path, capsys):
    # 472.278539 mm times 0.001 is 0.47227853900000005 m as a double: the table says 0.472278539, not the noise.
    src = tmp_path / "kuka.csv"
    src.write_text("X,Y,Z,A,B,C\n472.278539,-12.5,300.1,10,20,30\n")
    code, _ = _cli(capsys, "convert", "--table", src, "--from", "kuka", "--to", "ur", "--write", tmp_path / "ur.csv")
    assert code == 0
    row = (tmp_path / "ur.csv").read_text().splitlines()[1].split(",")
    assert row[:3] == ["0.472278539", "-0.0125", "0.3001"], row
    assert repr(472.278539 * 0.001) == "0.47227853900000005"  # what the unit conversion holds, and repr would write


def test_a_table_of_turns_about_one_point_keeps_its_unit(tmp_path, capsys):
    # All rows at one tool position: the spread says nothing about the unit (it used to read "looks like metres").
    src = tmp_path / "turns.csv"
    src.write_text("X,Y,Z,A,B,C\r\n100,200,300,90,0,0\r\n100,200,300,0,90,0\r\n")
    code, doc = _cli(capsys, "convert", "--table", src, "--from", "kuka", "--to", "ur", "--unit", "mm")
    assert code == 0 and doc["rows"][0][:3] == [0.1, 0.2, 0.3], doc


def test_convert_refuses_a_table_in_the_other_unit(tmp_path, capsys):
    """The manifest's unit check in convert --table too: a UR table (metres) read as KUKA mm, a KUKA table (mm)
    read as metres, and a UR table whose rotation vectors were written in degrees are refused, nothing written."""
    hs = make_scene("moving", num_images=9, seed=4).problem.base_H_tool
    ur = write_controller_table(tmp_path / "ur.csv", hs, "ur", header=False)
    kuka = write_controller_table(tmp_path / "kuka.csv", hs, "kuka", header=False)
    for argv, phrase in (
        (["--table", ur, "--from", "kuka", "--to", "ur"], "look like metres"),
        (["--table", kuka, "--from", "kuka", "--unit", "m", "--to", "ur"], "look like millimetres"),
    ):
        code, doc = _cli(capsys, "convert", *argv, "--write", tmp_path / "out.csv")
        assert code == 2 and doc["error"].startswith("--unit: ") and phrase in doc["error"]
        assert not (tmp_path / "out.csv").exists()
    rows = [line.split(",") for line in ur.read_text().splitlines()]
    degrees = "\n".join(",".join(r[:3] + [str(math.degrees(float(v))) for v in r[3:]]) for r in rows) + "\n"
    (tmp_path / "ur-deg.csv").write_text(degrees)
    code, doc = _cli(capsys, "convert", "--table", tmp_path / "ur-deg.csv", "--from", "ur", "--to", "kuka")
    assert code == 2 and "were degrees written" in doc["error"]


def test_ros_topic_echo_stream_of_tf_messages(tmp_path):
    # `ros2 topic echo /tf` prints tf2_msgs/TFMessage documents separated by '---', each with every link's
    # transform: frame_id / child_frame_id keep the one pair; without them the file is refused naming the pairs.
    hs = make_scene("moving", num_images=3, seed=2).problem.base_H_tool
    docs = []
    for k, h in enumerate(hs):
        w, x, y, z = (float(v) for v in robot_quaternion(h))
        h = h.tolist()
        docs.append(
            "transforms:\n"
            f"- header: {{stamp: {{sec: {k}, nanosec: 0}}, frame_id: base_link}}\n  child_frame_id: tool0\n"
            f"  transform: {{translation: {{x: {h[0][3]!r}, y: {h[1][3]!r}, z: {h[2][3]!r}}}, "
            f"rotation: {{x: {x!r}, y: {y!r}, z: {z!r}, w: {w!r}}}}}\n"
            f"- header: {{stamp: {{sec: {k}, nanosec: 0}}, frame_id: base_link}}\n  child_frame_id: shoulder\n"
            "  transform: {translation: {x: 0, y: 0, z: 0.1}, rotation: {x: 0, y: 0, z: 0, w: 1}}\n"
        )
    p = tmp_path / "tf.yaml"
    p.write_text("---\n".join(docs))
    got = readers.read_ros_pose_yaml(p, frame_id="base_link", child_frame_id="tool0")
    np.testing.assert_allclose(got, hs, atol=1e-15)
    with pytest.raises(FileFormatError, match="2 frame pairs.*base_link -> shoulder.*base_link -> tool0"):
        readers.read_ros_pose_yaml(p)


def robot_quaternion(h):
    from graphcal.pose import rotation_to_quaternion_wxyz

    return rotation_to_quaternion_wxyz(h[:3, :3])


def test_visps_real_franka_poses_read_as_ur_rows(tmp_path, shared_dir):
    # ViSP's Franka eye-in-hand set stores rMe as vpPoseVector (tx ty tz in m, theta-u in rad): its six numbers,
    # copied unchanged into a UR table, are the same poses (the UR rotation vector is theta-u).
    folder = shared_dir / "data" / "visp_franka_eye_in_hand_2025"
    files = [folder / f"franka_pose_rPe_{i}.yaml" for i in range(1, 9)]
    rows = [yaml.safe_load(f.read_text())["data"] for f in files]
    (tmp_path / "ur.csv").write_text("x,y,z,rx,ry,rz\n" + "\n".join(",".join(str(v[0]) for v in r) for r in rows))
    ur = read_controller_poses(tmp_path / "ur.csv", "ur")
    visp = np.array([readers.read_visp_pose_vector(f) for f in files])
    np.testing.assert_allclose(ur, visp, atol=1e-15)


def test_reader_errors_name_the_manifest_key(tmp_path):
    (tmp_path / "poses.csv").write_text("1,2,3,4,5\n")
    write_yaml(
        tmp_path / "graphcal.yaml",
        {
            "setup": "moving",
            "robot_poses": {"format": "fanuc", "file": "poses.csv", "transform": "base_H_tool"},
            "target_poses": {"format": "json_4x4", "file": "t.json", "unit": "m", "transform": "cam_H_target"},
        },
    )
    with pytest.raises(
        FileFormatError, match=r"poses.csv, line 1: .*got 5 \(robot_poses.file, format fanuc, unit mm\)"
    ):
        load_dataset(tmp_path)


def test_abb_rapid_robtargets(tmp_path):
    # RAPID robtarget lines ([[x,y,z],[q1..q4],[cf],[ext]], as in ABB's forum question "robtarget data"): the
    # first two lists are the pose; the configuration and external axes are not.
    p = tmp_path / "targets.mod"
    p.write_text(
        "CONST robtarget p10:=[[568,190,300],[0,0.707107,-0.707107,0],[-1,0,-1,0],[9E+09,9E+09,9E+09,9E+09,9E+09,0]];\n"
        "CONST robtarget p20:=[[500,0,400],[1,0,0,0],[0,0,0,0],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]];\n"
    )
    hs = read_controller_poses(p, "abb")
    want = robot.from_position_quaternion([568, 190, 300], [0, 0.707107, -0.707107, 0], order="wxyz", unit="mm")
    np.testing.assert_allclose(hs[0], want, atol=1e-12)
    np.testing.assert_allclose(hs[1][:3, 3], [0.5, 0, 0.4], atol=1e-15)


# ============================================================================================ mix-ups named
def _mixed_up(fmt_written, truth, tmp_path):
    """The truth's rows as ``fmt_written`` would write them (the file a user exported)."""
    if fmt_written == "abb-xyzw":
        p = write_controller_table(tmp_path / "t.csv", truth, "abb", header=False)
        rows = [r.split(",") for r in p.read_text().splitlines()]
        p.write_text("\n".join(",".join(r[:3] + r[4:] + [r[3]]) for r in rows) + "\n")  # scalar last
        return p
    if fmt_written == "ur-rpy":  # the pendant's RPY in radians instead of the rotation vector
        return write_controller_table(
            tmp_path / "t.csv", truth, "euler", unit="m", euler=EulerConvention("xyz", False, False), header=False
        )
    if fmt_written == "kuka-radians":
        p = write_controller_table(tmp_path / "t.csv", truth, "kuka", header=False)
        rows = [[float(v) for v in r.split(",")] for r in p.read_text().splitlines()]
        p.write_text("\n".join(",".join(repr(float(v)) for v in r[:3] + list(np.radians(r[3:]))) for r in rows) + "\n")
        return p
    return write_controller_table(tmp_path / "t.csv", truth, fmt_written, header=False)


@pytest.mark.parametrize(
    "written, declared, mistake, fix",
    [
        ("kuka", "fanuc", "euler-order", "set robot_poses.format: kuka"),
        ("fanuc", "kuka", "euler-order", "set robot_poses.format: fanuc"),
        ("kuka-radians", "kuka", "angles-radians", "write them in degrees"),
        ("abb-xyzw", "abb", "quaternion-order", "x,y,z,qx,qy,qz,qw"),
        ("ur-rpy", "ur", "euler-order", "format: euler, axes: xyz"),
    ],
)
def test_a_controller_convention_mix_up_is_named(tmp_path, written, declared, mistake, fix):
    # The chain test (graphcal.mistakes.diagnose) re-reads the table's rows under the other conventions of its
    # format and names the one that closes the chain.
    from graphcal.datasets.dataset import Dataset
    from graphcal.datasets.readings import alternative_readings
    from graphcal.initialize import plate_poses
    from graphcal.mistakes import diagnose

    s = make_scene("moving", num_images=10, pixel_noise=0.2, seed=3)
    truth = s.problem.base_H_tool
    path = _mixed_up(written, truth, tmp_path)
    entry = {"format": declared, "file": path.name, "transform": "base_H_tool"}
    if declared == "ur":
        entry["unit"] = "m"
    read = read_controller_poses(path, declared, unit=entry.get("unit"))
    manifest = {"setup": "moving", "robot_poses": entry}
    ds = Dataset("t", tmp_path, "moving", None, None, [""] * 10, read, [None] * 10, manifest=manifest)
    readings = alternative_readings(ds)
    right = [r for r in readings if r.mistake == mistake]
    assert right and np.max(np.abs(right[0].base_H_tool - truth)) < 1e-9
    d = diagnose("moving", read, plate_poses(s.problem), readings=readings)
    assert d.cause is not None and d.cause.mistake == mistake, d.summary()
    assert fix in d.summary()


# ===================================================================================== graphcal convert, one pose
def _convert(argv, capsys):
    from graphcal.cli import main

    assert main(["convert", *argv]) == 0
    text = capsys.readouterr().out
    assert main(["convert", *argv, "--json"]) == 0
    return text, json.loads(capsys.readouterr().out)


def _printed(text, label):
    (line,) = [ln for ln in text.splitlines() if ln.startswith(label)]
    return [float(v) for v in line.split(":", 1)[1].split()]


def test_convert_prints_the_urscript_manuals_rotation_vector_for_a_kuka_pose(capsys):
    # URScript manual, rpy2rotvec([3.14, 1.57, 0]) = [2.22153, 0.00177, -2.21976] (5 decimals printed), with RPY
    # Rz(yaw) Ry(pitch) Rx(roll): KUKA A, B, C = yaw, pitch, roll (test_kuka_is_the_ur_manuals_rpy).
    abc = [0.0, math.degrees(1.57), math.degrees(3.14)]
    text, doc = _convert(["--kuka", "100", "-200", "300", *map(str, abc)], capsys)
    ur = _printed(text, "UR x y z")
    np.testing.assert_allclose(ur[3:], [2.22153, 0.00177, -2.21976], atol=2e-5)
    np.testing.assert_allclose(ur[:3], [0.1, -0.2, 0.3], rtol=1e-14)  # UR's metres, from KUKA's millimetres
    assert doc["controllers"]["ur"]["unit"] == "m" and doc["controllers"]["kuka"]["unit"] == "mm"
    # convert's own rotation vector (from its quaternion, no gtsam) is gtsam's Logmap (the UR reader's) to rounding.
    h = np.array(doc["matrix"])
    np.testing.assert_allclose(doc["controllers"]["ur"]["values"][3:], robot.rotation_vector(h[:3, :3]), atol=1e-12)
    # The KUKA row printed back is the one given, to the 15 significant digits printed (angles to 1e-12 deg).
    np.testing.assert_allclose(_printed(text, "KUKA"), [100, -200, 300, *abc], rtol=1e-13, atol=1e-12)


def test_convert_prints_the_rapid_manuals_quaternion(capsys):
    # ABB RAPID Reference Manual, orient, Example 1: x' = (0, 0, -1), y' = y, z' = (1, 0, 0) -> [0.707, 0, 0.707, 0]
    # (3 decimals printed); the position 0.1, 0.2, 0.3 m is ABB's 100, 200, 300 mm.
    m = [0, 0, 1, 0.1, 0, 1, 0, 0.2, -1, 0, 0, 0.3]
    text, doc = _convert(["--matrix", *map(str, m)], capsys)
    np.testing.assert_allclose(_printed(text, "ABB"), [100, 200, 300, 0.707, 0, 0.707, 0], atol=1e-3)
    np.testing.assert_allclose(doc["controllers"]["abb"]["values"][:3], [100, 200, 300], rtol=1e-14)


@pytest.mark.parametrize("fmt", ["fanuc", "yaskawa"])
def test_convert_prints_the_rc_visard_angles_of_every_euler_controller(capsys, fmt):
    # rc_visard manual, "Pose formats": KUKA rz(A) ry(B) rx(C) = FANUC rz(R) ry(P) rx(W) = Yaskawa rz(Rz) ry(Ry)
    # rx(Rx): one pose given as KUKA A, B, C prints as W, P, R = C, B, A (and Rx, Ry, Rz = C, B, A).
    text, doc = _convert(["--kuka", "250", "-80", "1200", "51.3", "-23.7", "141.9"], capsys)
    np.testing.assert_allclose(_printed(text, fmt.upper() if fmt == "fanuc" else "Yaskawa"),
                               [250, -80, 1200, 141.9, -23.7, 51.3], rtol=1e-13)  # fmt: skip
    np.testing.assert_allclose(doc["controllers"][fmt]["values"], [250, -80, 1200, 141.9, -23.7, 51.3], rtol=1e-13)


def test_convert_prints_rounding_noise_as_zero_but_keeps_it_in_json_and_files(tmp_path, capsys):
    # pose_invert of a 90 deg turn: cos(90 deg) = 6.1e-17 in the matrix and the inverted translation.
    target = tmp_path / "inv.dat"
    text, doc = _convert(["--halcon", "0.1", "0", "0.05", "0", "0", "90", "0", "--invert", "--write", str(target),
                          "--force"], capsys)  # fmt: skip
    assert "e-1" not in text  # no 6.12323399574e-17 anywhere in the printed lines
    assert _printed(text, "translation [m]") == [0.0, 0.1, -0.05]
    assert 0 < abs(doc["translation"][0]) < 1e-15  # the JSON keeps the computed value
    assert "e-018" in target.read_text()  # and so does the written file (HALCON's own pose_invert gives it too)
