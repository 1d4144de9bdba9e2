"""graphcal.detectable: the per-image error the per-image test cannot see, against simulated calibrations."""

from __future__ import annotations

import math
import warnings

import gtsam
import numpy as np
import pytest

from graphcal import calibrate
from graphcal.problem import HandEyeProblem, Observation
from graphcal.synthetic import make_scene


def _per_image_test(result):
    (test,) = [t for t in result.error_budget.tests if t.label == "per-image"]
    return test


def _unseen(result):
    return [d for d in result.diagnostics if d.code == "per-image-unseen"]


def test_the_per_image_test_finds_the_stated_error_half_the_time_and_the_sigmas_grow_as_stated():
    # Five images at 1.5 px: graphcal says which per-image error its test finds half the time, and how much larger
    # the camera pose's sigmas would be with it. Simulated: robot poses off by an error of that size and shape (s
    # about each axis, s times the plate distance along each), fresh pixel noise, the same views.
    # - The test (on the exact-camera fit: model='pixel-noise') must find it in about half of the calibrations:
    #   150 trials, the binomial band at 0.5 is 0.38-0.62 (3 sigma); 300 trials saw 45 % (the prediction 47 %).
    # - The estimates' actual spread about the truth over the pixel-noise sigma must be the stated factors: a
    #   variance from 150 trials is within about 12 % (1 sigma; 6 % in sigma), so 25 % on the ratio.
    noise, n = 1.5, 5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        stated = calibrate(make_scene("moving", num_images=n, pixel_noise=noise, seed=4).problem)
    (unseen,) = _unseen(stated)
    rot, trans = math.radians(unseen.parameters["rot_deg"]), unseen.parameters["trans_mm"] / 1000.0
    assert trans == pytest.approx(rot * stated.error_budget.plate_distance, rel=1e-9)
    scene = make_scene("moving", num_images=n, pixel_noise=0.0, seed=4)
    clean, truth = scene.problem, scene.truth["cam_H_tool"]
    rng = np.random.default_rng(1)
    found, errors, trials = 0, [], 150
    for _ in range(trials):
        robot = np.array(clean.base_H_tool)
        for k in range(n):
            xi = np.concatenate([rng.normal(0.0, rot, 3), rng.normal(0.0, trans, 3)])
            robot[k] = robot[k] @ gtsam.Pose3.Expmap(xi).matrix()
        observations = [Observation(o.points_cal, o.pixels + rng.normal(0.0, noise, o.pixels.shape))
                        for o in clean.observations]  # fmt: skip
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = calibrate(HandEyeProblem("moving", clean.camera, observations, robot), model="pixel-noise")
        found += _per_image_test(result).present
        errors.append(gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(truth) @ result.poses["cam_H_tool"])))
    assert 0.38 <= found / trials <= 0.62, found
    # The pixel-noise sigmas of these views at the true noise (declared: not scaled by one draw's residuals).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        noisy = make_scene("moving", num_images=n, pixel_noise=noise, seed=4).problem
        pixel_only = calibrate(noisy, model="pixel-noise", pixel_sigma=noise).covariance
    sd = np.sqrt(np.diag(pixel_only.tangent)[6:12])  # the camera pose's block: [rotation, translation]
    spread = np.sqrt(np.mean(np.array(errors) ** 2, axis=0))
    actual = (np.linalg.norm(spread[:3]) / np.linalg.norm(sd[:3]), np.linalg.norm(spread[3:]) / np.linalg.norm(sd[3:]))
    claimed = (unseen.parameters["rotation_factor"], unseen.parameters["translation_factor"])
    assert actual == pytest.approx(claimed, rel=0.25), (actual, claimed)


def test_few_images_warn_and_many_do_not():
    # The warning asks for both: an unseen error that would at least double the sigmas, and one at least as large
    # as the best robots' accuracy (0.01 deg). 1.5 px: four images warn; twenty do not (their test sees 0.004 deg).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        few = calibrate(make_scene("moving", num_images=4, pixel_noise=1.5, seed=4).problem)
        many = calibrate(make_scene("moving", num_images=20, pixel_noise=1.5, seed=4).problem)
    (unseen,) = _unseen(few)
    assert unseen.severity == "warning" and unseen.parameters["factor"] >= 2.0
    assert unseen.parameters["rot_deg"] >= 0.01 and unseen.parameters["count"] == 4
    assert "4 images" in unseen.message and "cam_H_tool" in unseen.message
    assert _unseen(many) == [] and many.model == "pixel-noise"


def test_too_few_images_to_test_at_all_warn():
    # Three images and a refined camera (9 parameters): 18 - 12 - 9 < 0 degrees of freedom for the test.
    from graphcal.cameras import PinholeCamera

    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    camera = PinholeCamera(k, np.zeros(5), 1280, 1024)
    scene = make_scene("moving", camera=camera, num_images=3, pixel_noise=0.5, seed=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(scene.problem, refine_intrinsics=True)
    codes = [d.code for d in result.diagnostics]
    assert "per-image-untested" in codes, codes


def test_a_held_rotation_gives_no_nan_factor():
    # The camera pose's rotation held: its rotation sigmas are 0 and their ratio undefined; the warning is judged
    # by the translation's ratio alone (a review: "nan times larger" was printed for a translation ratio of 1.69).
    from graphcal.detectable import UnseenPerImage, unseen_diagnostics

    small = UnseenPerImage(True, 4, math.radians(0.05), 0.3e-3, math.nan, 1.69)
    assert unseen_diagnostics(small, "cam_H_tool") == []
    (large,) = unseen_diagnostics(UnseenPerImage(True, 4, math.radians(0.05), 0.3e-3, math.nan, 2.5), "cam_H_tool")
    assert large.parameters["factor"] == 2.5 and "2.5 times larger" in large.message and "nan" not in large.message
    scene = make_scene("moving", num_images=4, pixel_noise=4.0, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(
            scene.problem, start={"cam_H_tool": scene.truth["cam_H_tool"]}, hold={"cam_H_tool": ["rx", "ry", "rz"]}
        )
    assert all("nan" not in d.message for d in result.diagnostics)


def test_the_factor_is_the_larger_defined_ratio():
    from graphcal.detectable import UnseenPerImage

    assert UnseenPerImage(True, 4, 1e-3, 1e-3, math.nan, 1.69).factor == 1.69
    assert UnseenPerImage(True, 4, 1e-3, 1e-3, 2.5, 1.69).factor == 2.5
    assert math.isnan(UnseenPerImage(True, 4, 1e-3, 1e-3, math.nan, math.nan).factor)


@pytest.mark.parametrize("images, noise, below", [(20, 0.2, True), (5, 1.5, False), (12, 0.5, None)])
def test_the_size_below_the_floor_is_skipped_with_the_same_verdict(monkeypatch, images, noise, below):
    """calibrate() asks only whether the unseen error is below UNSEEN_FLOOR_DEG where it is (one F tail at the
    floor instead of the root to 1e-12): the same diagnostics, the same record where it is above; below, its
    size NaN. (``below`` None: whichever the scene gives, the two must agree.)"""
    import graphcal.budget_result as budget_result_module
    from graphcal.detectable import UNSEEN_FLOOR_DEG, unseen_diagnostics, unseen_per_image

    captured = []

    def spy(fit, assessment, distance, size_below_floor=True):
        captured.append((fit, assessment, distance))
        return unseen_per_image(fit, assessment, distance, size_below_floor)

    monkeypatch.setattr(budget_result_module, "unseen_per_image", spy)  # (the budget's record asks)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        calibrate(make_scene("moving", num_images=images, pixel_noise=noise, seed=4).problem)
    (args,) = captured
    full, skipped = unseen_per_image(*args), unseen_per_image(*args, size_below_floor=False)
    is_below = math.degrees(full.rotation) < UNSEEN_FLOOR_DEG
    assert below is None or is_below == below
    if is_below:
        assert skipped.testable and math.isnan(skipped.rotation) and math.isnan(skipped.translation)
    else:
        assert skipped == full
    assert unseen_diagnostics(skipped, "cam_H_tool") == unseen_diagnostics(full, "cam_H_tool")
