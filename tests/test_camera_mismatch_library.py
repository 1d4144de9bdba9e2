"""A camera whose focal length is off (another lens, another zoom): the library's result says so, as
``graphcal calibrate`` does (the rule of graphcal.camera_changes, docs/quality.md "A camera file that does not describe
the camera"), and the refined camera it says to use can be written with graphcal's export.

Truth: the ViSP 2022 eye-in-hand set with its own camera (right) and with fx, fy x 1.1 (wrong).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _scenes import real_problem

from graphcal import HandEyeProblem, PinholeCamera, calibrate
from graphcal.datasets.readers import read_opencv_matrices
from graphcal.errors import GraphcalWarning
from graphcal.io.camera_exports import write_refined_camera

VISP = "visp_tutorial_eye_in_hand_2022"


def with_focal(problem, factor: float) -> HandEyeProblem:
    cam = problem.camera
    K = cam.K.copy()
    K[0, 0] *= factor
    K[1, 1] *= factor
    camera = PinholeCamera(K, cam.dist, cam.width, cam.height)
    return HandEyeProblem(problem.setup, camera, problem.observations, problem.base_H_tool,
                          image_names=problem.image_names)  # fmt: skip


@pytest.fixture(scope="module")
def runs(data_dir):
    problem = real_problem(data_dir, VISP)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        wrong = calibrate(with_focal(problem, 1.1))
    return calibrate(problem, warn=False), wrong, caught


def test_a_wrong_focal_length_is_said_by_the_library(runs):
    right, wrong, caught = runs
    assert wrong.refined_intrinsics is not None  # the model refined the camera
    found = [d for d in wrong.diagnostics if d.code == "camera-file-mismatch"]
    assert len(found) == 1 and found[0].severity == "warning", [d.code for d in wrong.diagnostics]
    assert set(found[0].parameters["parameters"]) == {"fx", "fy"}
    assert "the calibrated poses hold with the refined camera only" in found[0].message
    assert "result.camera" in found[0].message and "write_refined_camera" in found[0].message
    assert any(issubclass(w.category, GraphcalWarning) and "does not describe this camera" in str(w.message)
               for w in caught)  # fmt: skip
    assert not [d for d in right.diagnostics if d.code == "camera-file-mismatch"]  # the right camera: silent
    # The refined camera recovers the right focal length to about a per cent, and the poses with it.
    assert abs(wrong.camera.K[0, 0] / right.camera.K[0, 0] - 1) < 0.03
    shift = np.linalg.norm(wrong.cam_H_tool[:3, 3] - right.cam_H_tool[:3, 3])
    assert shift < 5e-3, shift


def test_the_refined_camera_is_written_as_opencv_reads_it(runs, tmp_path):
    _, wrong, _ = runs
    files = write_refined_camera(tmp_path, wrong.camera, ["refined by graphcal"])
    opencv = next(f for f in files if f.format == "opencv")
    assert opencv.written and opencv.exact
    stored = read_opencv_matrices(tmp_path / opencv.name)
    assert np.allclose(stored["camera_matrix"], wrong.camera.K, rtol=1e-12)
