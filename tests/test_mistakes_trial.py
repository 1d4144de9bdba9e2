"""The chain test's and the input checks' messages after a new-user trial (session 8, findings B2-B7 and C).

Each test makes the finding's situation (a synthetic scene with known truth, or a real set given one mistake) and
checks what the user is told: no plate-size alarm at the noise level (B3), a scale mismatch that names the plate and
then the camera's focal length (B2), rotations that do not close named as a rotation convention and the Euler order
that closes them (B4), swapped robot poses named by calibrate as by check (B6), and the wording (C).
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from graphcal.chain_fit import Closure
from graphcal.cli import EXIT_INPUT, main
from graphcal.datasets import load_dataset
from graphcal.datasets.readers.controllers import EulerConvention
from graphcal.datasets.readings import controller_readings
from graphcal.diagnostics import Diagnostic
from graphcal.explanations import RATIO, ROTATION_FLOOR, TRANSLATION_FLOOR, UNEXPLAINED_ROTATION, Explanation
from graphcal.initialize import plate_poses
from graphcal.input_check import input_pose_diagnostics
from graphcal.mistakes import diagnose
from graphcal.synthetic import make_scene

REPO = Path(__file__).resolve().parents[1]
VISP = "visp_tutorial_eye_in_hand_2022"
_CACHE: dict = {}


def visp(data_dir: Path):
    """(robot poses, PnP plate poses) of the real ViSP eye-in-hand set (8 images), detected once."""
    if "visp" not in _CACHE:
        ds = load_dataset(data_dir / VISP, REPO / f"examples/datasets/{VISP}.yaml")
        problem = ds.problem()
        _CACHE["visp"] = (np.asarray(problem.base_H_tool), plate_poses(problem))
    return _CACHE["visp"]


def closure(deg: float, mm: float, scale: float = 1.0) -> Closure:
    return Closure(math.radians(deg), mm * 1e-3, np.zeros(3), np.zeros(3), np.eye(4), np.eye(4), scale)


def kuka_rows(base_H_tool) -> np.ndarray:
    """The robot poses as KUKA's X Y Z A B C rows (R = Rz(A) Ry(B) Rx(C): axes zyx, intrinsic), metres, degrees."""
    return np.array([[*h[:3, 3], *Rotation.from_matrix(h[:3, :3]).as_euler("ZYX", degrees=True)] for h in base_H_tool])


def read_as_xyz(rows) -> np.ndarray:
    """KUKA rows read as ``format: euler, axes: xyz, intrinsic: true`` (the trial's mistake)."""
    out = np.tile(np.eye(4), (len(rows), 1, 1))
    for h, r in zip(out, rows):
        h[:3, :3] = Rotation.from_euler("XYZ", r[3:], degrees=True).as_matrix()
        h[:3, 3] = r[:3]
    return out


# ---------------------------------------------------------------------------------------------- B3
def test_a_gain_below_the_floor_is_noise():
    """The trial's 3 images: 1.5 deg / 0.045 mm as given, a plate scale 1.6 deg / 0.0085 mm: the translations gain
    5 times, but they closed below the 0.5 mm floor already, and the rotations got worse: not named. The same gain
    on translations above the floor is."""
    scaled = Explanation("plate-size", "target.square", "", "", closure(1.6, 0.0085, 1.006))
    assert scaled.ratios(closure(1.5, 0.045))[1] >= RATIO  # the gain the old rule named
    assert 0.045e-3 < TRANSLATION_FLOOR and math.radians(1.5) > ROTATION_FLOOR
    assert not scaled.passes(closure(1.5, 0.045))
    assert scaled.passes(closure(1.5, 0.6))  # 0.6 mm as given: above the floor, 70 times better


def test_three_real_images_are_blamed_on_nothing(data_dir):
    """The trial's few3: the real ViSP set's first 3 images (the plate as declared, 26.2 mm) name no mistake."""
    robot, plates = visp(data_dir)
    d = diagnose("moving", robot[:3], plates[:3])
    assert d.cause is None, d.summary()
    scale = [e for e in d.tested if e.mistake in ("plate-size", "scale")]
    assert scale and scale[0].ratios(d.given)[1] >= RATIO  # what the old rule named a 0.6 % plate


# ---------------------------------------------------------------------------------------------- B2
@pytest.mark.parametrize("setup", ("moving", "stationary"))
def test_a_scale_near_one_names_the_plate_then_the_focal_length(setup):
    """A camera file whose focal length is 3 % too long puts PnP's plate 3 % too far: the message names the
    plate's lengths first (x 0.9709), then the camera file's focal length (3.0 % too long)."""
    s = make_scene(setup, num_images=10, pixel_noise=0.2, seed=3)
    plates = plate_poses(s.problem)
    plates[:, :3, 3] *= 1.03
    d = diagnose(setup, s.problem.base_H_tool, plates)
    assert d.cause is not None and d.cause.mistake == "plate-size", d.summary()
    text = d.summary()
    factor = 1.0 / d.cause.closure.scale  # on the plate's lengths: 1 / 1.03 within PnP's noise
    assert factor == pytest.approx(1 / 1.03, abs=0.002)
    assert f"the plate is {100 * (1 - factor):.1f} % smaller than declared" in text
    assert f"focal length is {100 * (1 / factor - 1):.1f} % too long" in text
    assert text.index("plate is") < text.index("focal length")
    assert f"fx, fy x {factor:.4g}" in text and "another lens" in text


# ---------------------------------------------------------------------------------------------- B4
def test_a_scale_that_leaves_the_rotations_open_is_no_unit(data_dir):
    """KUKA A B C read as euler xyz, on the real ViSP set without the readings: a scale 1/31 closes the translations
    5 times better, the rotations stay at 23 deg. Not a unit or plate problem: not named, and the note says the
    rotations do not close and which conventions to check."""
    robot, plates = visp(data_dir)
    wrong = read_as_xyz(kuka_rows(robot))
    d = diagnose("moving", wrong, plates)
    assert d.cause is None, d.summary()
    scale = next(e for e in d.tested if e.mistake == "scale")
    assert scale.ratios(d.given)[1] >= RATIO and scale.closure.rotation > UNEXPLAINED_ROTATION
    assert "the rotations do not close" in d.note and "Euler order" in d.note and "quaternion order" in d.note


def test_a_plate_scale_leaving_rotations_open_explains_the_translations_only():
    assert Explanation("plate-size", "k", "", "", closure(12.0, 1.0)).translations_only()
    assert not Explanation("plate-size", "k", "", "", closure(2.0, 1.0)).translations_only()
    assert not Explanation("robot-unit", "k", "", "", closure(12.0, 1.0, 1000.0)).translations_only()


@pytest.mark.parametrize("setup", ("moving", "stationary"))
def test_the_euler_axes_that_close_are_named(setup):
    """KUKA rows declared ``format: euler, axes: xyz, intrinsic: true``: of the other axis orders tried, zyx
    intrinsic closes the chain and is named with its keys."""
    s = make_scene(setup, num_images=10, pixel_noise=0.2, seed=0)
    rows = kuka_rows(s.problem.base_H_tool)
    readings = controller_readings(rows, "euler", "m", euler=EulerConvention("xyz", True, True))
    d = diagnose(setup, read_as_xyz(rows), plate_poses(s.problem), readings=readings)
    assert d.cause is not None and d.cause.mistake == "euler-order", d.summary()
    assert d.cause.key == "robot_poses.axes"
    assert "set robot_poses.axes: zyx and robot_poses.intrinsic: true" in d.summary()


def test_the_euler_readings_are_the_other_axis_orders():
    rows = np.array([[0.1, 0.2, 0.3, 10.0, 20.0, 30.0]])
    readings = controller_readings(rows, "euler", "m", euler=EulerConvention("zyx", True, True))
    fixes = [r.fix for r in readings]
    assert len(readings) == 1 + 5 * 2  # the intrinsic flip, then 5 other orders x intrinsic / extrinsic
    assert "set robot_poses.intrinsic: false" in fixes
    assert "set robot_poses.axes: xyz and robot_poses.intrinsic: true" in fixes
    assert not any("axes: zyx and" in f for f in fixes)


# ---------------------------------------------------------------------------------------------- B6
def test_calibrate_names_the_swapped_poses_that_check_names(data_dir, tmp_path, capsys):
    """Two robot poses swapped on the real ViSP set: no start values reproduce the plate poses; calibrate names
    both images, as `check` does, and exits 2 (not 1)."""
    folder = tmp_path / "visp"
    shutil.copytree(data_dir / VISP, folder)
    shutil.copy(REPO / f"examples/datasets/{VISP}.yaml", folder / "graphcal.yaml")
    a, b = (folder / "pose_fPe_3.yaml").read_text(), (folder / "pose_fPe_6.yaml").read_text()
    (folder / "pose_fPe_3.yaml").write_text(b)
    (folder / "pose_fPe_6.yaml").write_text(a)
    code = main(["calibrate", str(folder), "--out", str(tmp_path / "r"), "--no-report"])
    err = capsys.readouterr().err
    assert code == EXIT_INPUT, err
    assert "robot_poses.files" in err and "image-3.png" in err and "image-6.png" in err
    assert "do not fit the others: the input-pose check names them" in err
    assert code == main(["check", str(folder)]) - 2  # check: exit 4 for the same finding
    assert "image-3.png" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------- C
def test_few_rotated_poses_say_to_add_poses_when_all_pairs_rotate():
    """3 images, all 3 pairs rotated: the finding asks for more poses, not for larger rotations."""
    s = make_scene("moving", num_images=3, pixel_noise=0.2, seed=0)
    found = [d for d in input_pose_diagnostics(s.problem.base_H_tool, plate_poses(s.problem))
             if d.code == "input-poses-few-rotated"]  # fmt: skip
    assert found
    text = found[0].format(str)
    assert "3 of 3" in text and "add more robot poses" in text and "larger rotations" not in text


def test_a_floored_noise_is_called_a_floor():
    """A clean scene with one robot pose from another image: the named image's noise figures are the floors."""
    s = make_scene("moving", num_images=8, pixel_noise=0.05, seed=2)
    robot = np.array(s.problem.base_H_tool)
    robot[[2, 5]] = robot[[5, 2]]
    found = [d for d in input_pose_diagnostics(robot, plate_poses(s.problem)) if d.code == "input-pose-image"]
    assert found
    assert "both floors, the data's own noise is smaller" in found[0].format(str)


def test_the_camera_is_not_said_untested_when_its_refinement_failed():
    from graphcal.report.error_model import _camera_words

    failed = Diagnostic("intrinsics-not-refined", "warning", "x", parameters={"p": 0.0, "reason": "r"})
    result = SimpleNamespace(
        error_budget=SimpleNamespace(intrinsics=None, requested="auto", tests=()),
        refined_intrinsics=None,
        diagnostics=(failed,),
    )
    words = _camera_words(result)
    assert "tests found nothing" not in words and "found it off (p = 0)" in words and "failed" in words


def test_a_per_image_error_of_centimetres_names_a_mismatch_first():
    from graphcal.budget import ErrorBudget
    from graphcal.model_choice import per_image_diagnostic

    budget = SimpleNamespace(
        pixel_sigma=0.29, per_image_translation=0.092, per_image_rotation=math.radians(1.9), dominant="per_image",
        floor_rms=0.4, chain_rms=77.8, has_per_image=True,
    )  # fmt: skip
    summary = ErrorBudget.summary.fget(budget)
    assert "more than a robot's absolute accuracy leaves" in summary and "likely the robot's" not in summary
    message = per_image_diagnostic(budget)[0].format(str)
    assert message.index("belong to other images") < message.index("units or convention")
    small = SimpleNamespace(**{**vars(budget), "per_image_translation": 0.0008, "per_image_rotation": 0.0005})
    assert "likely the robot's absolute accuracy" in ErrorBudget.summary.fget(small)


# ---------------------------------------------------------------------------------------------- B6: two poses
def test_two_swapped_poses_the_input_check_names_are_singled_out_by_the_chain():
    """8 images, robot poses 2 and 5 swapped: leaving one out leaves the other in (the chain test names nothing);
    the chain of the other six closes to the noise and misses both grossly."""
    from graphcal.bad_poses import check_named_poses

    s = make_scene("moving", num_images=8, pixel_noise=0.2, seed=4)
    robot = np.array(s.problem.base_H_tool)
    robot[[2, 5]] = robot[[5, 2]]
    plates = plate_poses(s.problem)
    assert diagnose("moving", robot, plates).cause is None
    named = sorted({i for d in input_pose_diagnostics(robot, plates) if d.code == "input-pose-image" for i in d.images})
    assert named == [2, 5]
    found = check_named_poses("moving", robot, plates, named)
    assert found is not None and found.named and found.cause.images == (2, 5)
    assert found.error(lambda k: f"img{k}").parameter == "robot_poses.files"
    assert "the robot poses of img2, img5 do not fit the others" in found.summary(lambda k: f"img{k}")
    # A healthy image named by mistake is not singled out: the others close no better without it.
    healthy = check_named_poses("moving", s.problem.base_H_tool, plates, [3])
    assert healthy is not None and not healthy.named


def test_camodocal_image_36_is_not_singled_out(data_dir):
    """The one real set whose input-pose check names an image (36, an AR-tag pose 22 deg off): without it the chain
    closes 2 times better, not RATIO times: a warning, as before."""
    from graphcal.bad_poses import check_named_poses

    name = "camodocal_example_eye_to_hand"
    ds = load_dataset(data_dir / name, REPO / f"examples/datasets/{name}.yaml")
    problem = ds.problem()
    found = check_named_poses(ds.setup, problem.base_H_tool, plate_poses(problem), [36])
    assert found is not None and not found.named


def test_no_start_values_with_poses_the_check_names_is_an_input_mistake():
    """Calibration without start values while the input-pose check says most poses disagree: the error names them
    with the check's words (exit 2), not only "calibration failed" (exit 1)."""
    from graphcal.app.calibrate import _poses_named
    from graphcal.errors import DegenerateMotionError, InputMistakeError

    text = "The robot poses and what the camera saw disagree for {count} of the {total} images."
    disagree = Diagnostic(
        "input-poses-disagree", "warning", text, images=(0, 1, 2), parameters={"count": 3, "total": 4}
    )
    problem = SimpleNamespace(image_name=lambda k: f"img{k}.png")
    exc = DegenerateMotionError("no start values reproduce the per-image plate poses")
    err = _poses_named(exc, [disagree], problem)
    assert isinstance(err, InputMistakeError) and err.parameter == "robot_poses.files"
    assert "img0.png, img1.png, img2.png" in str(err) and "disagree for 3 of the 4 images" in str(err)
    assert "no start values" in str(err)
    assert _poses_named(exc, [], problem) is None


def test_named_poses_stay_an_error_unless_the_calibration_dropped_them():
    # A review: any dropped image cancelled the named poses' error, though the result still leaned on them.
    from types import SimpleNamespace

    from graphcal.app.calibrate import _unnamed_poses

    finding = object()
    named = SimpleNamespace(cause=SimpleNamespace(images=(2, 5)), diagnostic=lambda: finding)
    assert _unnamed_poses(named, SimpleNamespace(dropped_images=()), []) == [finding]
    assert _unnamed_poses(named, SimpleNamespace(dropped_images=(7,)), []) == [finding]  # another image dropped
    assert _unnamed_poses(named, SimpleNamespace(dropped_images=(2, 5, 7)), []) == []
    assert _unnamed_poses(None, SimpleNamespace(dropped_images=()), []) == []
