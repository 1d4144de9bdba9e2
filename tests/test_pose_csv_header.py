"""CSV pose streams with a header line (ROS / Kalibr / EuRoC tools write one): read by name, checked against the
manifest (graphcal.datasets.readers.pose_csv; docs/datasets.md, "Pose formats").

The truth is a synthetic stream (graphcal.streams.simulate) written in several layouts; each read must give back
its poses and stamps to the printed digits (positions 9 decimals: 1e-9 m; quaternions 12: 1e-11).
"""

from __future__ import annotations

import numpy as np
import pytest

from graphcal import load_dataset
from graphcal.datasets.readers import HeaderContradiction, read_pose_csv
from graphcal.errors import FileFormatError
from graphcal.streams.simulate import make_streams, write_stream_folder
from graphcal.transforms import rotation_to_quaternion_wxyz

_STREAMS = make_streams(3, duration=8.0, offset=0.05, robot_rate=60.0, camera_rate=15.0)


def _rows(times, poses, columns) -> list[str]:
    """One line per pose with ``columns`` drawn from t (s), t_ns, x, y, z (m), qw, qx, qy, qz, or 'junk'."""
    out = []
    for t, h in zip(times, poses):
        w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
        v = {"t": f"{t:.6f}", "t_ns": str(round(t * 1e6) * 1000), "x": f"{h[0, 3]:.9f}", "y": f"{h[1, 3]:.9f}"}
        v |= {"z": f"{h[2, 3]:.9f}", "qw": f"{w:.12f}", "qx": f"{x:.12f}", "qy": f"{y:.12f}", "qz": f"{z:.12f}"}
        v["junk"] = "0.5"
        out.append(",".join(v[c] for c in columns))
    return out


def _check(times, poses, truth) -> None:
    assert times is not None and np.max(np.abs(times - np.round(truth.times, 6))) < 1e-9
    assert np.max(np.abs(poses[:, :3, 3] - truth.poses[:, :3, 3])) < 2e-9
    assert np.max(np.abs(poses[:, :3, :3] - truth.poses[:, :3, :3])) < 1e-10


@pytest.mark.parametrize(
    ("header", "columns", "order"),
    [
        ("time,x,y,z,qx,qy,qz,qw", ("t", "x", "y", "z", "qx", "qy", "qz", "qw"), "xyzw"),
        ("t, tx, ty, tz, qw, qx, qy, qz", ("t", "x", "y", "z", "qw", "qx", "qy", "qz"), "wxyz"),
        (  # rostopic echo -p, with a column that is no pose
            "%time,field.pose.position.x,field.pose.position.y,field.pose.position.z,field.seq,"
            "field.pose.orientation.x,field.pose.orientation.y,field.pose.orientation.z,field.pose.orientation.w",
            ("t", "x", "y", "z", "junk", "qx", "qy", "qz", "qw"),
            "xyzw",
        ),
        ("timestamp [s], qx, qy, qz, qw, x [m], y [m], z [m]", ("t", "qx", "qy", "qz", "qw", "x", "y", "z"), "xyzw"),
    ],
)
def test_a_naming_header_picks_the_columns(tmp_path, header, columns, order) -> None:
    truth = _STREAMS.robot
    (tmp_path / "r.csv").write_text("\n".join([header, *_rows(truth.times, truth.poses, columns)]) + "\n")
    _check(*read_pose_csv(tmp_path / "r.csv", unit="m", quaternion_order=order), truth)


def test_euroc_ground_truth_with_nanosecond_stamps(tmp_path) -> None:
    """EuRoC's state_groundtruth_estimate0/data.csv: a '#' header, ns stamps, w first, 17 columns."""
    truth = _STREAMS.robot
    header = (
        "#timestamp [ns], p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z [], "
        "v_RS_R_x [m s^-1], v_RS_R_y [m s^-1], v_RS_R_z [m s^-1], b_w_RS_S_x [rad s^-1], b_w_RS_S_y [rad s^-1], "
        "b_w_RS_S_z [rad s^-1], b_a_RS_S_x [m s^-2], b_a_RS_S_y [m s^-2], b_a_RS_S_z [m s^-2]"
    )
    cols = ("t_ns", "x", "y", "z", "qw", "qx", "qy", "qz") + ("junk",) * 9
    (tmp_path / "gt.csv").write_text("\n".join([header, *_rows(truth.times, truth.poses, cols)]) + "\n")
    times, poses = read_pose_csv(tmp_path / "gt.csv", unit="m", quaternion_order="wxyz", time_column=None)
    _check(times, poses, truth)


def test_a_header_of_other_names_is_skipped(tmp_path) -> None:
    truth = _STREAMS.robot
    lines = _rows(truth.times, truth.poses, ("t", "x", "y", "z", "qx", "qy", "qz", "qw"))
    (tmp_path / "r.csv").write_text("\n".join(["a,b,c,d,e,f,g,h", *lines]) + "\n")
    _check(*read_pose_csv(tmp_path / "r.csv", unit="m", quaternion_order="xyzw"), truth)
    # Only the first line may be one: a later line of words is a data line that is not numbers.
    (tmp_path / "r.csv").write_text("\n".join([*lines[:3], "time,x,y,z,qx,qy,qz,qw", *lines[3:]]) + "\n")
    with pytest.raises(FileFormatError, match=r"r.csv, line 4: expected numbers, got 'time'"):
        read_pose_csv(tmp_path / "r.csv", unit="m", quaternion_order="xyzw")


@pytest.mark.parametrize(
    ("header", "kwargs", "key", "phrase"),
    [
        ("t,x,y,z,qw,qx,qy,qz", {"quaternion_order": "xyzw"}, "quaternion_order", "set quaternion_order: wxyz"),
        ("t,x,y,z,qx,qy,qz,qw", {"quaternion_order": "xyzw", "time_column": False}, "time_column", "with a time"),
        ("x,y,z,qx,qy,qz,qw", {"quaternion_order": "xyzw", "time_column": True}, "time_column", "without a time"),
        ("t,x [mm],y [mm],z [mm],qx,qy,qz,qw", {"quaternion_order": "xyzw"}, "unit", "is in mm; set unit: mm"),
    ],
)
def test_a_contradicting_header_names_the_key(tmp_path, header, kwargs, key, phrase) -> None:
    truth = _STREAMS.robot
    cols = (
        ("t", "x", "y", "z", "qx", "qy", "qz", "qw")
        if header.startswith("t")
        else ("x", "y", "z", "qx", "qy", "qz", "qw")
    )
    (tmp_path / "r.csv").write_text("\n".join([header, *_rows(truth.times, truth.poses, cols)]) + "\n")
    with pytest.raises(HeaderContradiction, match=phrase) as err:
        read_pose_csv(tmp_path / "r.csv", unit="m", **kwargs)
    assert err.value.parameter == key and "r.csv's header (line 1)" in err.value.problem


def test_a_stream_data_set_with_headers_aligns_as_without(tmp_path) -> None:
    """The same streams with and without header lines load to the same alignment (bit for bit: the same numbers)."""
    plain = write_stream_folder(_STREAMS, tmp_path / "plain")
    named = write_stream_folder(_STREAMS, tmp_path / "named")
    for name in ("robot.csv", "target.csv"):
        text = (named / name).read_text()
        (named / name).write_text("time,x,y,z,qx,qy,qz,qw\n" + text)
    a, b = load_dataset(plain).time_alignment, load_dataset(named).time_alignment
    assert a.seconds == b.seconds and np.array_equal(a.x, b.x)
    assert abs(b.seconds - _STREAMS.offset) < 1e-3


def test_comments_before_the_header_are_notes(tmp_path):
    """'#' lines that name no columns, then the header (the review found the header read as a bad data line)."""
    from graphcal.datasets.readers import read_pose_csv

    path = tmp_path / "robot.csv"
    path.write_text("# recorded by the cell's logger\n# 2026-12-17\ntimestamp,x,y,z,qx,qy,qz,qw\n"
                    "0.0,0.5,0.1,0.4,0,0,0,1\n0.1,0.6,0.1,0.4,0,0,1,0\n", encoding="utf-8")  # fmt: skip
    t, poses = read_pose_csv(path, unit="m", quaternion_order="xyzw", time_column=True)
    assert t.tolist() == [0.0, 0.1]
    assert poses[1][:3, 3].tolist() == [0.6, 0.1, 0.4]
    assert np.allclose(poses[1][:3, :3], np.diag([-1.0, -1.0, 1.0]))  # 180 deg about z (qz = 1)
