"""Image streams (issue 18): time-stamped images aligned with a robot stream, against the synthetic truth.

Each setup renders 22 small images (320 x 256) along a smooth motion (graphcal.streams.simulate_images), stamped
+40 ms off the robot clock: the moving set names the images by their nanosecond stamps, the stationary set lists
them in a EuRoC-style table. Truth: the offset the images were stamped with, the hand-eye poses they were rendered
from. Bounds: the offset within 1 ms and 3 sigma; each tangent component of both hand-eye poses within 3 sigma
of the covariance that includes the offset's sigma (12 components: all within 3 sigma fails by chance about 3 %
of seeds; the seeds below are not picked, they are 0 and 3 of bench runs where every seed 0..5 passed).
"""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from graphcal import calibrate, load_dataset
from graphcal.cli import EXIT_OK, main
from graphcal.datasets.image_streams import image_stamps
from graphcal.datasets.keys import ManifestPlace
from graphcal.errors import GraphcalWarning, InputError
from graphcal.streams import PoseStream
from graphcal.streams.image_pairs import _pose_delta, align_images, fit_offset_on_marks
from graphcal.streams.simulate_images import write_image_stream_folder

_SETS: dict = {}


@pytest.fixture(scope="module")
def streams(tmp_path_factory):
    """The synthetic set of a setup (written once) and, for the stationary one, its loaded data set."""

    def make(setup: str):
        if setup not in _SETS:
            folder = tmp_path_factory.mktemp(f"image-stream-{setup}")
            stamps, seed = ("file_names", 0) if setup == "moving" else ("table", 3)
            truth = write_image_stream_folder(folder / "set", setup, offset=0.04, seed=seed, stamps=stamps)
            _SETS[setup] = (truth, load_dataset(truth.folder) if setup == "stationary" else None)
        return _SETS[setup]

    return make


def _within_sigmas(poses: dict, truth: dict, names, tangent_sd: np.ndarray) -> None:
    for k, name in enumerate(names):
        d = _pose_delta(np.asarray(poses[name]), truth[name])
        sd = tangent_sd[6 * k : 6 * k + 6]
        assert np.all(np.abs(d) < 3 * sd), (name, d / sd)


def test_moving_through_the_cli_against_truth(streams, tmp_path):
    """Images named by nanosecond stamps: result.json's offset and hand-eye poses against the truth."""
    truth, _ = streams("moving")
    argv = ["calibrate", str(truth.folder), "--out", str(tmp_path / "r"), "--no-report", "--no-cross-check"]
    assert main(argv + ["--quiet"]) == EXIT_OK
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    offset = doc["time_offset"]
    assert offset["source"] == "images" and offset["samples"] == {"total": 22, "used": 22}
    assert offset["estimated_on"] == "marks" and abs(offset["pnp_seconds"] - truth.offset) < 1e-3
    assert offset["used_samples"] == list(range(22))
    # The PnP fit's statistics are named as its own: the marks' offset has the profile's sigma, no correlation factor.
    assert "correlation_factor" not in offset and "pnp_correlation_factor" in offset
    assert offset["covariance_method"].startswith("the curvature of the marks' reprojection cost")
    err = offset["seconds"] - truth.offset
    assert abs(err) < 1e-3 and abs(err) < 3 * offset["sigma_seconds"], (err, offset["sigma_seconds"])
    cov = doc["covariance"]
    assert cov["components"] == ["pixels", "time_offset"]
    assert doc["error_budget"]["requested"] == "auto"  # the final calibration chose its model as the first did
    poses = {name: doc["poses"][name]["matrix"] for name in cov["names"]}
    _within_sigmas(poses, truth.truth, cov["names"], np.sqrt(np.diag(np.array(cov["tangent"]))))


def test_stationary_through_the_api_against_truth(streams):
    """Images listed in a EuRoC-style table: the offset, and the calibration with the offset's sigma added."""
    truth, ds = streams("stationary")
    a = ds.time_alignment
    assert len(a.used) == len(ds.image_names) == 22 and not ds.failures
    err = a.seconds - truth.offset
    assert abs(err) < 1e-3 and abs(err) < 3 * a.sigma_seconds, (err, a.sigma_seconds)
    problem = ds.problem()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        held = calibrate(problem)
        fit = fit_offset_on_marks(held, problem, a, lambda p, s: calibrate(p, start=s, model=held.model))
    result = fit.result
    final = fit.alignment
    assert final.source == "marks"  # pixel noise alone: the marks fix the offset
    err = final.seconds - truth.offset
    assert abs(err) < 1e-3 and abs(err) < 3 * final.sigma_seconds, (err, final.sigma_seconds)
    # The problem calibrated is the images with the robot poses at the final offset.
    assert np.allclose(fit.problem.base_H_tool, final.robot_poses()[final.used], atol=1e-12)
    cov = result.covariance
    assert cov.components[-1] == "time_offset" and result.pixel_covariance is not None
    # The offset's sigma adds variance, never removes it.
    assert np.all(cov.tangent_standard_deviations >= result.pixel_covariance.tangent_standard_deviations - 1e-15)
    _within_sigmas(result.poses, truth.truth, cov.names, cov.tangent_standard_deviations)


def test_a_final_calibration_with_another_model_keeps_its_covariance(streams):
    """The final calibration may choose a model that refines the camera the +- h calibrations held: the offset's
    share in those parameters is left out (it used to end in an AttributeError), the poses' share is kept."""
    truth, ds = streams("stationary")
    problem, a = ds.problem(), ds.time_alignment
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        held = calibrate(problem, model="pixel-noise")
        fit = fit_offset_on_marks(
            held,
            problem,
            a,
            lambda p, s: calibrate(p, start=s, model="pixel-noise"),
            final=lambda p, s: calibrate(p, start=s, model="intrinsics", refine_intrinsics=True),
        )
    cov = fit.result.covariance
    assert fit.result.refined_intrinsics is not None and cov.components[-1] == "time_offset"
    assert np.all(np.isfinite(cov.tangent)) and cov.tangent.shape[0] > 12
    assert np.all(cov.tangent_standard_deviations >= fit.result.pixel_covariance.tangent_standard_deviations - 1e-15)


def test_images_outside_the_robot_stream_are_left_out(streams):
    """A robot stream that ends 0.75 s early leaves the last images outside it; the others keep the robot pose
    interpolated at their stamp minus the offset."""
    truth, ds = streams("stationary")
    full = ds.time_alignment.robot
    keep = full.times <= full.times[-1] - 0.75
    robot = PoseStream(full.times[keep], full.poses[keep], "robot stream")
    a = align_images("stationary", robot, ds.time_alignment.image_times, ds.observations, ds.camera)
    outside = [i for i, why in enumerate(a.reasons) if why == "outside"]
    assert len(outside) >= 3 and outside == list(range(22 - len(outside), 22))
    assert list(a.used) == list(range(22 - len(outside)))
    assert "outside the robot stream" in a.describe()
    for i in a.used[:3]:
        want = robot.interpolate([a.image_times[i] - a.seconds])[0]
        assert np.allclose(a.base_H_tool[i], want, atol=1e-12)


def test_stamps_from_names_patterns_and_units(tmp_path):
    where = ManifestPlace(None)
    folder = tmp_path / "images"
    folder.mkdir()
    for name in ("1700000000123456789.png", "1700000000223456789.png", "1700000000023456789.png", "notes.txt"):
        (folder / name).write_bytes(b"")
    names, t = image_stamps({"images": "images", "unit": "ns"}, tmp_path, where)
    assert names == [
        "images/1700000000023456789.png",
        "images/1700000000123456789.png",
        "images/1700000000223456789.png",
    ]
    # A 19-digit integer is converted before rounding: the float nearest to the exact stamp.
    assert t[1] == 1700000000123456789 / 10**9 and np.allclose(np.diff(t), 0.1, atol=1e-6)
    decimal = tmp_path / "decimal"
    decimal.mkdir()
    for name in ("1700000000.250000.png", "1700000000.5.PNG", "1700000000.000001.jpg"):
        (decimal / name).write_bytes(b"")
    names, t = image_stamps({"images": "decimal", "unit": "s"}, tmp_path, where)  # the default pattern, seconds
    assert names[0] == "decimal/1700000000.000001.jpg" and np.allclose(t - 1.7e9, [1e-6, 0.25, 0.5], atol=1e-6)
    other = tmp_path / "frames"
    other.mkdir()
    for k in range(3):
        (other / f"frame_{1700000000.5 + k * 0.25:.6f}_left.jpg").write_bytes(b"")
    spec = {"images": "frames", "unit": "s", "pattern": r"frame_(?P<time>[\d.]+)_left\.jpg"}
    names, t = image_stamps(spec, tmp_path, where)
    assert np.allclose(t - 1700000000.0, [0.5, 0.75, 1.0], atol=1e-6)
    rows = [f"frame_{1700000000.5 + k * 0.25:.6f}_left.jpg,{500 + 250 * k}" for k in range(3)]
    (tmp_path / "t.csv").write_text("file,time\n" + "\n".join(rows) + "\n")
    names, t = image_stamps({"images": "frames", "unit": "ms", "stamps": "t.csv"}, tmp_path, where)
    assert np.allclose(t, [0.5, 0.75, 1.0]) and names[0] == "frames/frame_1700000000.500000_left.jpg"


def test_align_images_needs_ten_plate_poses():
    robot = PoseStream(np.arange(0.0, 5.0, 0.01), np.tile(np.eye(4), (500, 1, 1)))
    with pytest.raises(InputError, match="only 0 of 12 images"):
        align_images("moving", robot, np.arange(12) * 0.1 + 1.0, [None] * 12, camera=None)


def test_the_docs_manifest_is_a_valid_image_stream_manifest():
    import yaml

    from graphcal.datasets import check_manifest

    text = (Path(__file__).resolve().parents[1] / "docs" / "datasets.md").read_text()
    section = text[text.index("### Streams of images") :]
    block = re.search(r"```yaml\n(.*?)```", section, flags=re.S).group(1)
    m = check_manifest(yaml.safe_load(block))
    assert m["image_stream"]["unit"] == "ns" and m["robot_poses"]["time_column"] is True


@pytest.mark.parametrize(
    "old, new, key",
    [
        ("quaternion_order: xyzw", "quaternion_order: wxyz", "robot_poses.quaternion_order"),
        ("setup: moving", "setup: stationary", "setup"),
    ],
)
def test_the_usual_mistakes_are_named_on_an_image_stream(streams, tmp_path, capsys, old, new, key):
    """The chain test at the coarse offset runs on the images' PnP poses too (a wrong quaternion order ended in
    'calibration failed', exit 1): exit 2, the key to change, before the calibration."""
    import shutil

    truth, _ = streams("moving")
    folder = tmp_path / "set"
    shutil.copytree(truth.folder, folder)
    manifest = folder / "graphcal.yaml"
    text = manifest.read_text()
    assert old in text
    manifest.write_text(text.replace(old, new))
    capsys.readouterr()
    assert main(["check", str(folder), "--json"]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc["error_type"] == "InputMistakeError" and doc["error"].startswith(f"{key}: "), doc
