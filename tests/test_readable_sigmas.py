"""Sigmas people can read (graphcal.readable_sigmas): rotation about the pose's axes, translation along the parent's,
and the gimbal-lock rule for the Euler-angle sigmas."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import gtsam
import numpy as np
import pytest

from graphcal.calibration import calibrate
from graphcal.errors import GraphcalWarning, InputError
from graphcal.pose import matrix_to_pose_params, pose_params_jacobian
from graphcal.quality import Covariance
from graphcal.readable_sigmas import (
    EULER_SIGMA_RATIO,
    GIMBAL_MARGIN_DEG,
    euler_reliability,
    pose_sigmas,
    readable_sigmas,
)
from graphcal.synthetic import make_scene, true_poses
from graphcal.transforms import rotation_x, rotation_y, rotation_z

MANIFESTS = Path(__file__).resolve().parents[1] / "examples" / "datasets"


def _pose(rx: float, ry: float, rz: float, t=(0.3, -0.2, 0.5)) -> np.ndarray:
    """A type-0 pose, angles in degrees, translation in metres."""
    h = np.eye(4)
    h[:3, :3] = rotation_x(math.radians(rx)) @ rotation_y(math.radians(ry)) @ rotation_z(math.radians(rz))
    h[:3, 3] = t
    return h


def _random_covariance(rng, rot_deg: float, trans_mm: float) -> np.ndarray:
    """A correlated 6 x 6 tangent covariance with rotations of about rot_deg and translations of about trans_mm."""
    a = rng.normal(size=(6, 6))
    corr = a @ a.T + 3 * np.eye(6)
    d = 1.0 / np.sqrt(np.diag(corr))
    corr = corr * np.outer(d, d)
    scale = np.r_[np.radians(rot_deg) * rng.uniform(0.5, 2.0, 3), 1e-3 * trans_mm * rng.uniform(0.5, 2.0, 3)]
    return corr * np.outer(scale, scale)


def _covariance_of(plate, camera, tangent: np.ndarray, names=("tool_H_cal", "cam_H_base")) -> Covariance:
    """A Covariance record of two type-0 poses, its parameter block computed from the tangent (as graphcal does)."""
    maps = []
    for h in (plate, camera):
        maps.append(np.linalg.inv(pose_params_jacobian(matrix_to_pose_params(h, 0), 0)))
    m = np.zeros((12, 12))
    m[:6, :6], m[6:, 6:] = maps
    return Covariance(
        names=names,
        tangent=tangent,
        parameters=m @ tangent @ m.T,
        parameter_names=tuple(f"{n}.{p}" for n in names for p in ("tx", "ty", "tz", "rx", "ry", "rz")),
        pose_types=(0, 0),
        scale="declared",
        variance_factor=1.0,
        pixel_sigma=1.0,
    )


def test_sigmas_match_a_monte_carlo_of_right_perturbations():
    """Sample xi ~ N(0, C), apply pose @ Exp(xi) with gtsam, measure the spread in the parent frame (independent)."""
    rng = np.random.default_rng(7)
    pose = _pose(35.0, -50.0, 120.0)
    cov = _random_covariance(rng, rot_deg=0.3, trans_mm=2.0)
    rot_deg, rot_total, trans_mm, trans_total = pose_sigmas(cov, pose)

    n = 20000
    xis = rng.multivariate_normal(np.zeros(6), cov, size=n)
    p0 = gtsam.Pose3(pose)
    moved = [p0.compose(gtsam.Pose3.Expmap(xi)) for xi in xis]
    dt = np.array([p.translation() - p0.translation() for p in moved])  # parent frame, metres
    dw = np.array([gtsam.Rot3.Logmap(p0.rotation().between(p.rotation())) for p in moved])  # own axes, rad

    # The standard error of a standard deviation from n samples is about 1 / sqrt(2 n) = 0.5 %: allow 3 %.
    np.testing.assert_allclose(trans_mm, 1000 * dt.std(axis=0), rtol=0.03)
    np.testing.assert_allclose(rot_deg, np.degrees(dw.std(axis=0)), rtol=0.03)
    assert trans_total == pytest.approx(1000 * math.sqrt(np.mean(np.sum(dt**2, axis=1))), rel=0.03)
    assert rot_total == pytest.approx(math.degrees(math.sqrt(np.mean(np.sum(dw**2, axis=1)))), rel=0.03)
    # The pose's rotation matters: the body-frame translation sigmas differ from the parent-frame ones.
    body_mm = 1000 * np.sqrt(np.diag(cov)[3:])
    assert np.max(np.abs(body_mm - trans_mm) / trans_mm) > 0.1


def test_on_a_synthetic_calibration_they_agree_with_the_type_0_parameters():
    """tx, ty, tz are the translation in the parent frame: their sigmas are the readable translation sigmas."""
    for setup in ("moving", "stationary"):
        scene = make_scene(setup, num_images=12, pixel_noise=0.3, seed=11)
        result = calibrate(scene.problem, pixel_sigma=0.3)
        cov = result.covariance
        readable = readable_sigmas(cov, result.poses)
        assert list(readable) == list(cov.names)
        for block, name in enumerate(cov.names):
            r = readable[name]
            sd = cov.standard_deviations[6 * block : 6 * block + 6]
            tsd = cov.tangent_standard_deviations[6 * block : 6 * block + 6]
            np.testing.assert_allclose(r.translation_mm, 1000 * sd[:3], rtol=1e-6)
            np.testing.assert_allclose(r.rotation_deg, np.degrees(tsd[:3]), rtol=1e-12)
            assert r.translation_total_mm == pytest.approx(1000 * np.linalg.norm(tsd[3:]), rel=1e-9)
            assert r.rotation_total_deg == pytest.approx(math.degrees(np.linalg.norm(tsd[:3])), rel=1e-9)
            assert r.euler_reliable and r.euler_note == "", (setup, name)
            # Away from gimbal lock an Euler sigma is not larger than about the total rotation sigma.
            assert np.all(sd[3:] < 1.5 * r.rotation_total_deg)


def test_the_json_record_has_the_documented_keys():
    scene = make_scene("moving", num_images=8, pixel_noise=0.3, seed=2)
    result = calibrate(scene.problem, pixel_sigma=0.3)
    record = readable_sigmas(result.covariance, result.poses)["cam_H_tool"].as_dict()
    assert set(record) == {
        "rotation_deg",
        "rotation_total_deg",
        "translation_mm",
        "translation_total_mm",
        "euler_reliable",
        "euler_note",
    }
    assert len(record["rotation_deg"]) == 3 and len(record["translation_mm"]) == 3
    assert record["euler_reliable"] is True


@pytest.mark.parametrize("ry", [86.0, -86.0, 90.0 - GIMBAL_MARGIN_DEG + 0.5, 93.0])
def test_a_pose_near_gimbal_lock_is_marked(ry):
    plate = _pose(20.0, ry, 30.0)
    camera = _pose(5.0, 10.0, 15.0)
    iso = np.diag([np.radians(1.0)] * 3 + [1e-3] * 3) ** 2
    cov = _covariance_of(plate, camera, np.block([[iso, np.zeros((6, 6))], [np.zeros((6, 6)), iso]]))
    readable = readable_sigmas(cov, {"tool_H_cal": plate, "cam_H_base": camera})
    r = readable["tool_H_cal"]
    assert not r.euler_reliable
    assert "gimbal lock" in r.euler_note
    assert r.rotation_total_deg == pytest.approx(math.sqrt(3.0))
    assert readable["cam_H_base"].euler_reliable


def test_the_sigma_ratio_marks_a_pose_the_margin_does_not():
    """At ry = 72 deg (outside the 10 deg margin) a rotation sigma along the Euler angles' worst direction."""
    plate = _pose(20.0, 72.0, 30.0)
    camera = _pose(5.0, 10.0, 15.0)
    jr = np.degrees(pose_params_jacobian(matrix_to_pose_params(plate, 0), 0)[:3, 3:])  # tangent deg per angle deg
    _, _, vt = np.linalg.svd(np.linalg.inv(jr))
    worst = vt[0]  # the tangent rotation that moves the Euler angles most
    block = np.zeros((6, 6))
    block[:3, :3] = np.radians(1.0) ** 2 * (np.outer(worst, worst) + 0.01 * np.eye(3))
    block[3:, 3:] = 1e-6 * np.eye(3)
    tangent = np.zeros((12, 12))
    tangent[:6, :6] = block
    tangent[6:, 6:] = block
    cov = _covariance_of(plate, camera, tangent)
    r = readable_sigmas(cov, {"tool_H_cal": plate, "cam_H_base": camera})["tool_H_cal"]
    euler = cov.standard_deviations[3:6]
    assert euler.max() > EULER_SIGMA_RATIO * r.rotation_total_deg
    assert not r.euler_reliable and "times the rotation sigma" in r.euler_note
    # The same covariance away from gimbal lock is fine.
    assert euler_reliability(_pose(20.0, 30.0, 30.0), [1.0, 1.0, 1.0], r.rotation_total_deg) == (True, "")


def test_rodriguez_types_are_marked_near_180_degrees():
    assert euler_reliability(_pose(0.0, 0.0, 175.0), [0.0, 0.0, 0.0], 1.0, pose_type=4)[0] is False
    assert euler_reliability(_pose(0.0, 0.0, 150.0), [0.0, 0.0, 0.0], 1.0, pose_type=4) == (True, "")
    # The same rotation is no problem for Euler angles (ry = 0).
    assert euler_reliability(_pose(0.0, 0.0, 175.0), [0.1, 0.1, 0.1], 1.0, pose_type=0) == (True, "")


def test_bad_input_names_the_parameter():
    with pytest.raises(InputError, match="tangent"):
        pose_sigmas(np.eye(5), np.eye(4))
    with pytest.raises(InputError, match="parent_H_pose"):
        pose_sigmas(np.eye(6), np.eye(3))
    with pytest.raises(InputError, match="tangent"):
        pose_sigmas(np.full((6, 6), np.nan), np.eye(4))
    with pytest.raises(InputError, match="euler_sigmas_deg"):
        euler_reliability(np.eye(4), [1.0, 2.0], 1.0)
    scene = make_scene("moving", num_images=8, pixel_noise=0.3, seed=2)
    result = calibrate(scene.problem, pixel_sigma=0.3)
    with pytest.raises(InputError, match="poses"):
        readable_sigmas(result.covariance, {"cam_H_tool": result.poses["cam_H_tool"]})


def test_a_calibration_near_gimbal_lock_is_marked():
    """A stationary scene whose plate is turned 86 deg about the tool's y axis: tool_H_cal's ry is 86 deg."""
    truth = true_poses("stationary")
    truth["tool_H_cal"] = _pose(10.0, 86.0, 20.0, t=(0.012, -0.021, 0.080))
    scene = make_scene("stationary", num_images=12, pixel_noise=0.2, truth=truth, seed=1)
    result = calibrate(scene.problem, pixel_sigma=0.2)
    readable = readable_sigmas(result.covariance, result.poses)
    assert not readable["tool_H_cal"].euler_reliable
    assert readable["tool_H_cal"].euler_note == "near gimbal lock: ry is 4.0 deg from +90 deg"
    assert readable["cam_H_base"].euler_reliable


def test_the_franka_eye_to_hand_plate_pose_is_marked(data_dir):
    """The issue's example: tool_H_cal's rx, rz show "+- 40 deg" where the rotation is known to about 2 deg."""
    from graphcal.datasets import load_dataset

    folder = data_dir / "visp_franka_eye_to_hand_2025"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    dataset = load_dataset(folder, manifest=MANIFESTS / "visp_franka_eye_to_hand_2025.yaml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(dataset.problem(), start=dataset.start)
    cov = result.covariance
    readable = readable_sigmas(cov, result.poses)
    plate = readable["tool_H_cal"]
    block = cov.names.index("tool_H_cal")
    euler = cov.standard_deviations[6 * block + 3 : 6 * block + 6]
    assert not plate.euler_reliable
    assert "gimbal lock" in plate.euler_note
    assert euler.max() > 5 * plate.rotation_total_deg  # the Euler sigma is not the headline
    assert readable["cam_H_base"].euler_reliable


# ------------------------------------------------------------------------------------------ where people read them
KEYS = {"rotation_deg", "rotation_total_deg", "translation_mm", "translation_total_mm", "euler_reliable"}


def test_the_pose_table_gets_a_readable_line_under_each_pose():
    from graphcal.report.text import pose_lines

    scene = make_scene("moving", num_images=8, pixel_noise=0.3, seed=2)
    result = calibrate(scene.problem, pixel_sigma=0.3)
    lines = pose_lines(result)
    readable = readable_sigmas(result.covariance, result.poses)
    assert lines[1].startswith("cam_H_tool") and lines[3].startswith("base_H_cal")
    assert lines[2].split() == (
        ["+-", "rotation", "about", "tool", "x,", "y,", "z:"]
        + [f"{v:.2g}," for v in readable["cam_H_tool"].rotation_deg[:2]]
        + [f"{readable['cam_H_tool'].rotation_deg[2]:.2g}", "deg", "(total"]
        + [f"{readable['cam_H_tool'].rotation_total_deg:.2g}", "deg);", "translation", "along", "cam", "x,", "y,", "z:"]
        + [f"{v:.2g}," for v in readable["cam_H_tool"].translation_mm[:2]]
        + [f"{readable['cam_H_tool'].translation_mm[2]:.2g}", "mm", "(total"]
        + [f"{readable['cam_H_tool'].translation_total_mm:.2g}", "mm)"]
    )
    assert "rotation about cal x, y, z" in lines[4] and "translation along base x, y, z" in lines[4]
    assert lines[5].startswith("tool_H_cam") and "unreliable" not in "\n".join(lines)


def test_the_demo_data_set_through_the_command(tmp_path, capsys):
    """calibrate's printed table, --json's poses, result.json's poses and the report all carry the readable sigmas."""
    from test_cli import demo_output

    from graphcal.cli import main
    from graphcal.io.results import read_result

    data = demo_output() / "data" / "stationary"
    assert main(["calibrate", str(data), "--out", str(tmp_path / "text")]) == 0
    out = capsys.readouterr().out
    assert "+- rotation about base x, y, z" in out and "+- rotation about cal x, y, z" in out
    saved = read_result(tmp_path / "text" / "result.json")
    for name, rec in saved.document["poses"].items():
        assert KEYS <= set(rec["readable_sigmas"]), name
        assert rec["readable_sigmas"]["euler_reliable"] is True
    page = (tmp_path / "text" / "report.html").read_text(encoding="utf-8")
    assert "rotation total [deg]" in page and "near gimbal lock" not in page

    assert main(["calibrate", str(data), "--out", str(tmp_path / "json"), "--json", "-q", "--no-report"]) == 0
    doc = json.loads(capsys.readouterr().out)
    poses = doc["result"]["poses"]
    assert set(poses) == {"cam_H_base", "tool_H_cal"}
    for name, rec in poses.items():
        assert rec["readable_sigmas"] == saved.document["poses"][name]["readable_sigmas"]


def test_the_franka_eye_to_hand_set_through_the_command(data_dir, tmp_path, capsys):
    """The command marks tool_H_cal's angle sigmas in the table, the report and the JSON."""
    from graphcal.cli import main
    from graphcal.io.results import read_result

    folder = data_dir / "visp_franka_eye_to_hand_2025"
    if not folder.is_dir():
        pytest.skip(f"{folder} not found")
    manifest = MANIFESTS / "visp_franka_eye_to_hand_2025.yaml"
    assert main(["calibrate", str(folder), "--manifest", str(manifest), "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("tool_H_cal"))
    assert "angle sigmas unreliable, near gimbal lock" in row
    assert "read the rotation about the axes below" in row
    page = (tmp_path / "r" / "report.html").read_text(encoding="utf-8")
    assert "near gimbal lock" in page and "<b>not meaningful</b>" in page
    rec = read_result(tmp_path / "r" / "result.json").document["poses"]["tool_H_cal"]["readable_sigmas"]
    assert rec["euler_reliable"] is False and "gimbal lock" in rec["euler_note"]
