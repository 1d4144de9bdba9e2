"""Streams (issue 18): SE(3) interpolation, the coarse offset, sample selection, the joint fit of the clocks'
offset with the hand-eye poses, stream data sets through the manifest and the command line, and the ETH set.

Truth is synthetic (graphcal.streams.simulate: known offset, drift and hand-eye poses) or, for the ETH set, the
nearest-stamp pairing it must beat and the agreement of the recording's two halves.
"""

from __future__ import annotations

import json

import gtsam
import numpy as np
import pytest

from graphcal.engine import PoseUnknown, Unknowns
from graphcal.engine.terms import InterpolatedPosesTerm
from graphcal.errors import InputError
from graphcal.pose import PoseType
from graphcal.streams import (
    AlignmentOptions,
    PoseStream,
    SelectionLimits,
    align_streams,
    coarse_offset,
    fit_pairs,
    nearest_pairs,
    select_samples,
)
from graphcal.streams.simulate import make_streams, pose_error, write_stream_folder


@pytest.fixture(scope="module")
def moving():
    return make_streams(3, duration=14.0, offset=0.137, robot_rate=100.0, camera_rate=20.0)


# ============================================================================================ interpolation
@pytest.mark.parametrize("corrected", [True, False])
def test_interpolation_passes_through_the_samples_and_its_velocity_is_the_derivative(moving, corrected):
    robot = PoseStream(moving.robot.times, moving.robot.poses, "robot stream", corrected=corrected)
    for k in (0, 5, len(robot) - 2):
        np.testing.assert_allclose(robot.at(robot.times[k])[0].matrix(), robot.poses[k], atol=1e-12)
    t = 0.3 * robot.times[10] + 0.7 * robot.times[11]
    pose, v = robot.at(t)
    h = 1e-6  # central difference within the segment; error O(h^2), bound 1e-7 (the bend's velocity: O(c^2))
    fd = gtsam.Pose3.Logmap(robot.at(t - h)[0].between(robot.at(t + h)[0])) / (2 * h)
    np.testing.assert_allclose(v, fd, atol=1e-7)
    if corrected:
        return
    # Half-way the geodesic: the relative motion to both ends is the same.
    mid = 0.5 * (robot.times[10] + robot.times[11])
    p = robot.at(mid)[0]
    a, b = gtsam.Pose3(robot.poses[10]), gtsam.Pose3(robot.poses[11])
    np.testing.assert_allclose(gtsam.Pose3.Logmap(a.between(p)), gtsam.Pose3.Logmap(p.between(b)), atol=1e-12)


def test_a_stream_whose_stamps_do_not_increase_is_refused():
    poses = np.tile(np.eye(4), (4, 1, 1))
    with pytest.raises(InputError, match=r"must increase strictly: sample 2"):
        PoseStream(np.array([0.0, 1.0, 1.0, 2.0]), poses, "robot stream")
    with pytest.raises(InputError, match=r"3 time stamps but 4 poses"):
        PoseStream(np.array([0.0, 1.0, 2.0]), poses, "robot stream")


@pytest.mark.parametrize("setup", ["moving", "stationary"])
@pytest.mark.parametrize("drift", [False, True])
def test_the_terms_jacobians_match_finite_differences(setup, drift):
    s = make_streams(1, setup=setup, duration=6.0, robot_rate=60.0, camera_rate=15.0)
    term = InterpolatedPosesTerm(setup, s.robot.at, s.target.times[:5], s.target.poses[:5], 1e-3, 1e-3, 0.01, drift)
    x, z = gtsam.Pose3(s.x), gtsam.Pose3(s.z)
    term.bind(Unknowns(PoseUnknown("X", s.x, PoseType()), PoseUnknown("Z", s.z, PoseType())))
    clock = np.array([0.01, 2e-4]) if drift else np.array([0.01])
    h = 1e-6
    for i in range(5):
        e, jx, jz, jc = term.residual(i, x, z, clock, jacobians=True)
        for j, col in enumerate(np.eye(6)):
            dx = (term.residual(i, x.retract(h * col), z, clock) - term.residual(i, x.retract(-h * col), z, clock)) / (
                2 * h
            )
            dz = (term.residual(i, x, z.retract(h * col), clock) - term.residual(i, x, z.retract(-h * col), clock)) / (
                2 * h
            )
            np.testing.assert_allclose(jx[:, j], dx, atol=1e-6)
            np.testing.assert_allclose(jz[:, j], dz, atol=1e-6)
        for j in range(len(clock)):
            step = np.zeros(len(clock))
            step[j] = h * (1 if j == 0 else 1e-2)  # (the drift's steps scaled: t - t_ref is seconds)
            dc = (term.residual(i, x, z, clock + step) - term.residual(i, x, z, clock - step)) / (2 * step[j])
            np.testing.assert_allclose(jc[:, j], dc, atol=1e-5 * max(1.0, np.abs(dc).max()))


# ============================================================================================ coarse and selection
def test_the_coarse_offset_lies_near_the_true_one_and_an_edge_is_refused(moving):
    c = coarse_offset(moving.robot, moving.target, (-0.5, 0.5))
    assert abs(c.seconds - moving.offset) < 0.01 and c.correlation > 0.8, (c.seconds, c.correlation)
    with pytest.raises(InputError, match=r"end of the search range"):
        coarse_offset(moving.robot, moving.target, (-0.5, 0.05))
    with pytest.raises(InputError, match=r"overlap by less than 2 s"):
        coarse_offset(moving.robot, moving.target, (100.0, 101.0))


def test_samples_in_a_gap_or_too_fast_are_left_out_with_their_reasons(moving):
    robot, target = moving.robot, moving.target
    keep = (robot.times < robot.times[0] + 5.0) | (robot.times > robot.times[0] + 6.0)  # a 1 s gap
    gapped = PoseStream(robot.times[keep], robot.poses[keep], "robot stream")
    sel = select_samples(gapped, target, moving.offset, SelectionLimits())
    tau = target.times - moving.offset
    in_gap = (tau > robot.times[0] + 5.0) & (tau < robot.times[0] + 6.0)
    assert all(sel.reasons[j] == "gap" for j in np.flatnonzero(in_gap)) and in_gap.sum() >= 15
    assert sel.counts()["gap"] >= in_gap.sum() and "gap" in sel.describe()
    slow = select_samples(robot, target, moving.offset, SelectionLimits(max_rotation_speed=np.radians(10.0)))
    _, vel = robot.body_velocities()
    fast = [j for j in slow.used if np.linalg.norm(vel[robot.segment(tau[j]), :3]) > np.radians(10.0)]
    assert not fast and slow.counts().get("fast", 0) > 0


# ============================================================================================ the joint fit
@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_the_offset_and_the_hand_eye_poses_are_recovered(setup):
    s = make_streams(7, setup=setup, duration=14.0, offset=-0.163, robot_rate=80.0, camera_rate=25.0)
    a = align_streams(setup, s.robot, s.target, AlignmentOptions(search_range=(-0.5, 0.5)))
    assert abs(a.seconds - s.offset) < 1e-3 and abs(a.seconds - s.offset) < 4 * a.sigma_seconds, a.describe()
    rot, trans = pose_error(a.x, s.x)
    assert rot < np.radians(0.05) and trans < 1e-3, (np.degrees(rot), trans)
    # The estimated pose sigmas are the simulated ones (0.1 deg, 0.5 mm) within 10 %.
    assert abs(np.degrees(a.pose_sigmas[0]) / 0.1 - 1) < 0.1 and abs(a.pose_sigmas[1] / 5e-4 - 1) < 0.1
    # The pairs it gives: the robot poses at the used samples' robot times, off from those at the true times by at
    # most the offset's error times the largest rotation speed (30 deg/s; 1e-9 rad for rounding).
    assert len(a.used) == len(a.base_H_tool) == len(a.cam_H_target) >= 250
    at_truth = s.robot.interpolate(s.target.times[a.used] - s.offset)
    angles = [pose_error(p, q)[0] for p, q in zip(a.base_H_tool, at_truth)]
    assert max(angles) <= np.radians(30.0) * abs(a.seconds - s.offset) + 1e-9


def test_a_drift_is_estimated_when_asked():
    s = make_streams(11, duration=28.0, offset=0.05, robot_rate=100.0, camera_rate=30.0, drift=5e-4)
    a = align_streams("moving", s.robot, s.target, AlignmentOptions(search_range=(-0.5, 0.5), drift=True))
    assert abs(a.drift - 5e-4) < 4 * a.sigma_drift and a.sigma_drift < 1e-4, (a.drift, a.sigma_drift)
    assert abs(a.seconds - s.offset) < 1e-3
    record = a.as_dict()
    assert record["drift_modelled"] and record["samples"]["used"] == len(a.used)


# ============================================================================================ data sets, command line
def test_a_stream_data_set_calibrates_on_the_command_line(tmp_path, capsys):
    from graphcal.cli import main

    s = make_streams(5, duration=12.0, offset=0.081, robot_rate=100.0, camera_rate=15.0)
    folder = write_stream_folder(s, tmp_path / "streams")
    # (--no-cross-check: leaving out 150 pose pairs one by one costs 150 calibrations)
    argv = ["calibrate", str(folder), "--out", str(tmp_path / "out"), "--no-report", "--no-cross-check", "--json"]
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0, out[-2000:]
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    offset = doc["time_offset"]
    assert abs(offset["seconds"] - s.offset) < 1e-3 and offset["sigma_seconds"] > 0
    assert offset["samples"]["used"] == doc["num_images"] and offset["samples"]["total"] == len(s.target)
    assert not (tmp_path / "out" / "time_alignment.png").exists()  # the figure is the report's, embedded
    assert doc["covariance"]["scale"] == "time-correlated"  # (the streams' covariance, not independent pairs')
    rot, _ = pose_error(np.array(doc["poses"]["cam_H_tool"]["matrix"]), s.x)
    assert rot < np.radians(0.05)
    summary = json.loads(out[out.index('{\n "command"') :])
    assert summary["result"]["time_offset"]["seconds"] == offset["seconds"]


def test_the_report_of_a_stream_embeds_the_time_alignment(tmp_path):
    import xml.etree.ElementTree as ET

    from graphcal.cli import main

    s = make_streams(6, duration=12.0, offset=-0.043, robot_rate=100.0, camera_rate=15.0)
    folder = write_stream_folder(s, tmp_path / "streams")
    assert main(["calibrate", str(folder), "--out", str(tmp_path / "out"), "--no-cross-check", "--quiet"]) == 0
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    section = page[page.index("<h2>Time alignment</h2>") :]
    svg = section[section.index("<svg ") : section.index("</svg></div>") + 6]
    root = ET.fromstring(svg)  # inline SVG, as the report's other figures; 900 x 800 px
    assert (root.get("width"), root.get("height")) == ("900", "800")
    assert "one second where the speed changes fastest" in svg and "data:image/png" not in section
    assert "time_alignment.png" not in page and not (tmp_path / "out" / "time_alignment.png").exists()
    # More than 100 pose pairs: the table lists the 20 largest residuals, result.json has every pair's.
    doc = json.loads((tmp_path / "out" / "result.json").read_text(encoding="utf-8"))
    table = page[page.index("pose pairs with the largest residuals, of") :]
    table = table[: table.index("</details>")]
    assert doc["num_images"] > 100 and table.count("<tr><td>") == 20
    rot = sorted(np.degrees(np.linalg.norm(np.array(r["pose_residual"])[:3])) for r in doc["images"])
    assert f"largest {rot[-1]:.3g} deg" in table


def test_a_bad_time_alignment_entry_names_its_key(tmp_path):
    from graphcal.datasets import load_dataset

    s = make_streams(5, duration=6.0, offset=0.0, robot_rate=60.0, camera_rate=15.0)
    folder = write_stream_folder(s, tmp_path / "streams")
    manifest = folder / "graphcal.yaml"
    manifest.write_text(manifest.read_text().replace("search_range: [-0.5, 0.5]", "search_range: [0.5, -0.5]"))
    with pytest.raises(InputError, match=r"graphcal.yaml: time_alignment.search_range: must be \[lowest, highest\]"):
        load_dataset(folder)
    manifest.write_text(manifest.read_text().replace("search_range: [0.5, -0.5]", "max_speed: 3"))
    with pytest.raises(InputError, match=r"time_alignment.max_speed: is not a key"):
        load_dataset(folder)


# ============================================================================================ the ETH set
@pytest.fixture(scope="module")
def eth(data_dir):
    from pathlib import Path

    from graphcal.datasets import load_dataset

    folder = data_dir / "ethz_robot_arm_real_timeseries"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    manifest = Path(__file__).parent.parent / "examples/datasets/ethz_robot_arm_real_timeseries.yaml"
    return load_dataset(folder, manifest=manifest)


def test_the_eth_streams_align_and_beat_nearest_stamp_pairing(eth):
    a = eth.time_alignment
    assert a is not None and len(eth.used_images()) == len(a.used) > 1500
    assert 0 < a.sigma_seconds < 0.01 and abs(a.seconds) < 0.1, a.describe()
    # The correlation in time is real on this recording: the Marginals alone would understate the sigma.
    assert a.correlation_factor > 2
    # ... and the poses' variances more so (graphcal.streams.uncertainty; measured median factor 67, the offset's 20)
    assert np.median(a.covariance.variance_factors[:12]) > 9
    _, _, interpolated = fit_pairs("moving", a.base_H_tool, a.cam_H_target, a.pose_sigmas)
    k, _ = nearest_pairs(a.robot, a.times)
    _, _, nearest = fit_pairs("moving", a.robot.poses[k], a.cam_H_target, a.pose_sigmas)
    for part in (slice(0, 3), slice(3, 6)):
        assert np.sqrt(np.mean(interpolated[:, part] ** 2)) < np.sqrt(np.mean(nearest[:, part] ** 2))


def test_a_clock_offset_beyond_the_search_range_is_named(data_dir, tmp_path):
    # A trial: the camera clock 1.5 s late, the search to 0.5 s: the refusal named the streams' files, transform,
    # quaternion order and unit, not the search range, whose end the coarse search's best (-463.8 ms) had reached.
    import shutil
    from pathlib import Path

    from graphcal.datasets import load_dataset
    from graphcal.errors import GraphcalError

    source = data_dir / "ethz_robot_arm_real_timeseries"
    if not source.is_dir():
        pytest.skip(f"{source} not found")
    folder = tmp_path / "eth"
    shutil.copytree(source, folder)
    target = folder / "robot_arm_complete_bag_color_and_ir_target_ir.csv"
    rows = [line.split(",") for line in target.read_text().splitlines()]
    target.write_text("\n".join(",".join([repr(float(r[0]) + 1.5)] + r[1:]) for r in rows) + "\n")
    manifest = Path(__file__).parent.parent / "examples/datasets/ethz_robot_arm_real_timeseries.yaml"
    with pytest.raises(GraphcalError) as caught:
        load_dataset(folder, manifest=manifest)
    said = str(caught.value)
    assert "do not fit one hand-eye chain" in said, said
    assert "and that the clocks' offset lies within time_alignment.search_range [-0.5, 0.5] s" in said, said
    assert "is near its end: widen it" in said, said


def test_rotation_speeds_over_a_longer_baseline_keep_a_steady_speed():
    """A steady turn (0.5 rad/s about one axis, 50 Hz): every baseline gives 0.5 rad/s (to 1e-9, rounding)."""
    times = np.arange(0.0, 4.0, 0.02)
    poses = np.array(
        [gtsam.Pose3(gtsam.Rot3.Expmap(np.array([0.0, 0.0, 0.5 * t])), np.zeros(3)).matrix() for t in times]
    )
    stream = PoseStream(times, poses, "robot stream")
    for span in (0.0, 0.1, 0.2):
        mid, speed = stream.rotation_speeds(span)
        np.testing.assert_allclose(speed, 0.5, atol=1e-9)
        n = max(1, round(span * 50))
        assert len(mid) == len(times) - n
