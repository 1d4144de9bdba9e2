"""The input checks' findings worded for stream data (graphcal.streams.findings, issue 18).

Truth: the diagnostics the checks give for photographed poses (graphcal.repeats, graphcal.input_check) on poses
built to trigger them; the stream's words must keep their codes, images and numbers.
"""

from __future__ import annotations

import numpy as np

from graphcal.input_check import input_pose_diagnostics
from graphcal.pose import rotation_about_axis
from graphcal.repeats import find_repeats, repeat_diagnostics
from graphcal.streams.findings import stream_findings


def _pose_pairs(m: int, seed: int):
    """m consistent moving-camera pose pairs (``cam_H_cal_i = cam_H_tool inv(base_H_tool_i) base_H_cal``), metres,
    with 0.05 deg and 0.2 mm of noise on the plate poses."""
    rng = np.random.default_rng(seed)

    def pose(angle_deg: float, shift: float) -> np.ndarray:
        h = np.eye(4)
        axis = rng.normal(size=3)
        h[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), np.radians(rng.uniform(0, angle_deg)))
        h[:3, 3] = rng.normal(scale=shift, size=3)
        return h

    x, z = pose(30, 0.1), pose(30, 0.5)
    robot = np.array([pose(60, 0.3) for _ in range(m)])
    plates = np.array([x @ np.linalg.inv(b) @ z @ pose(0.1, 2e-4) for b in robot])
    return robot, plates


def test_a_standstill_is_information_on_a_stream():
    robot, _ = _pose_pairs(12, seed=1)
    robot[4:7] = robot[4]  # the robot stands still for three camera samples
    robot[9:11] = robot[9]
    found = repeat_diagnostics(find_repeats(robot, None))
    assert [(d.code, d.severity) for d in found] == [("repeated-poses", "warning")]
    worded = stream_findings(found, 12)
    assert [(d.code, d.severity, d.images) for d in worded] == [("repeated-poses", "info", (4, 5, 6, 9, 10))]
    assert worded[0].parameters == found[0].parameters
    text = worded[0].format(lambda i: f"sample {i}")
    assert text.startswith("2 runs of camera samples were taken while the robot stood (nearly) still")
    assert "sample 4, sample 5, sample 6; sample 9, sample 10" in text and "re-shot" not in text


def test_a_disagreeing_sample_blames_its_target_pose_or_stamp():
    robot, plates = _pose_pairs(30, seed=2)
    turn = np.eye(4)
    turn[:3, :3] = rotation_about_axis(np.array([0.8, 0.0, 0.6]), np.radians(3.0))
    plates[7] = plates[7] @ turn  # the target pose of sample 7 is 3 deg off (a bad detection)
    found = input_pose_diagnostics(robot, plates)
    assert [d.code for d in found] == ["input-pose-image"] and found[0].images == (7,)
    worded = stream_findings(found, 30)
    assert worded[0].code == "input-pose-image" and worded[0].severity == "warning"
    text = worded[0].format(lambda i: f"sample {i}")
    assert text.startswith("The camera sample of sample 7 disagrees with the robot stream at its time")
    assert "belongs to another image" not in text and f"{found[0].parameters['rotation_deg']:.3g} deg" in text


def test_other_findings_are_left_as_they_are():
    robot, plates = _pose_pairs(10, seed=3)
    found = input_pose_diagnostics(robot, plates, 0.05, 0.005, robot="scara")  # articulated motion, SCARA asked
    assert found and stream_findings(found, 10) == found


def test_a_pair_alone_is_information_on_a_stream():
    from graphcal.diagnostics import Diagnostic

    pair = Diagnostic(
        "input-pose-pair", "warning", "Inconsistent pose pair ({image[0]},{image[1]}): ...", (446, 476),
        {"rotation_deg": 0.57, "translation_mm": 51.9},
    )  # fmt: skip
    (worded,) = stream_findings([pair], 1686)
    assert (worded.code, worded.severity, worded.images) == ("input-pose-pair", "info", (446, 476))
    text = worded.format(lambda i: f"sample {i}")
    assert text.startswith("The camera samples of sample 446 and sample 476 disagree") and "51.9 mm" in text
    # A short stream compares every pair, as a photographed set does: its pair keeps the warning (new words).
    (short,) = stream_findings([pair], 22)
    assert short.severity == "warning" and short.format(lambda i: f"sample {i}").startswith("The camera samples")
