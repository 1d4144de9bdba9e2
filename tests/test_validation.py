"""Leave-one-image-out prediction."""

from __future__ import annotations

import numpy as np
import pytest

from graphcal.errors import InputError
from graphcal.synthetic import make_scene
from graphcal.validation import leave_one_out, opencv_park


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_leave_one_out_reaches_the_noise_level_and_beats_park(setup):
    sigma = 0.3
    scene = make_scene(setup, num_images=12, pixel_noise=sigma, seed=3)
    ours = leave_one_out(scene.problem)
    park = leave_one_out(scene.problem, method="opencv-park")
    # A prediction error is the mark noise plus the calibration error: just above sqrt(2) sigma (2-D RMS).
    assert np.sqrt(2) * sigma < ours.rms < 1.15 * np.sqrt(2) * sigma
    assert park.rms > ours.rms
    assert len(ours.rms_per_image) == 12 and ours.images == tuple(range(12))


def test_opencv_park_is_exact_without_noise():
    scene = make_scene("stationary", num_images=8, pixel_noise=0.0, seed=4)
    x, z = opencv_park(scene.problem.chain_middles, scene.cam_H_cal)
    np.testing.assert_allclose(x, scene.truth["cam_H_base"], atol=1e-8)
    np.testing.assert_allclose(z, scene.truth["tool_H_cal"], atol=1e-8)


def test_bad_arguments():
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=1)
    with pytest.raises(InputError, match="method"):
        leave_one_out(scene.problem, method="tsai")
    with pytest.raises(InputError, match="at least 4"):
        leave_one_out(scene.problem.subset([0, 1, 2]))


def test_leave_one_out_does_not_repeat_its_calibrations_warnings():
    """The folds' findings are the cross-check's to report: calibrate() warns, leave_one_out's refits do not."""
    import warnings

    from _scenes import perturb

    from graphcal import HandEyeProblem, calibrate
    from graphcal.errors import GraphcalWarning

    p = make_scene("moving", num_images=10, seed=3).problem
    rng = np.random.default_rng(3)
    robot = np.array([perturb(h, 0.3, 3.0, rng) for h in p.base_H_tool])  # a per-image error the budget warns of
    noisy = HandEyeProblem(p.setup, p.camera, p.observations, robot)
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        calibrate(noisy)
    assert any(issubclass(w.category, GraphcalWarning) for w in said)  # the test has something to hold back
    with warnings.catch_warnings(record=True) as said:
        warnings.simplefilter("always")
        leave_one_out(noisy)
    assert not [str(w.message) for w in said if issubclass(w.category, GraphcalWarning)]


def test_cross_check_leaves_out_the_images_the_calibration_dropped():
    # Two robot poses swapped (images 2 and 5): drop_outlier_images leaves both out of the result, so the
    # cross-check must test the result on the other images; predicting the dropped ones would say 'disagrees'.
    import warnings

    from graphcal import calibrate
    from graphcal.problem import HandEyeProblem
    from graphcal.validation import cross_check

    scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=3)
    p = scene.problem
    robot = p.base_H_tool.copy()
    robot[[2, 5]] = robot[[5, 2]]
    swapped = HandEyeProblem("moving", p.camera, p.observations, robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(swapped, drop_outlier_images=True)
        assert set(result.dropped_images) == {2, 5}
        checked = cross_check(swapped, result, drop_outlier_images=True)
    loo = checked.leave_one_out
    assert checked.ran and set(loo.images) == set(range(12)) - {2, 5}
    # On the kept images the model holds: left-out images are predicted as well as the pixel noise says.
    assert 0.5 < loo.rms / loo.predicted_rms < 1.6, (loo.rms, loo.predicted_rms)
