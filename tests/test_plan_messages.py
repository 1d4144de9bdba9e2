"""What the planner says: candidate poses given as tool_H_base instead of base_H_tool are named (as millimetres
are), instead of planned from the few inverses that happen to see the plate (a new-user trial's finding: 4 of 200
usable, sigmas of 1e-25, no warning); the calibration's own sigmas, shown beside the prediction, are those of the
planner's model for the images taken when the calibration's model is the planner's (pixel noise, the camera held).

Truth: synthetic scenes and candidates from their own cone of views (base_H_tool by construction).
"""

from __future__ import annotations

import numpy as np
import pytest

from graphcal import calibrate
from graphcal.errors import InputError
from graphcal.planning import plan_poses
from graphcal.planning.suggest import camera_pose_sigmas, model_from_result, result_sigmas
from graphcal.planning.views import cone_views
from graphcal.synthetic import make_scene


@pytest.fixture(scope="module")
def planned():
    scene = make_scene("moving", num_images=6, seed=1)
    result = calibrate(scene.problem, warn=False)
    model, _, _ = model_from_result(scene.problem, result)
    return scene.problem, result, cone_views(model, 200, 40.0)


def test_inverted_candidates_are_named(planned):
    problem, result, candidates = planned
    with pytest.raises(InputError) as err:
        plan_poses(problem, np.linalg.inv(candidates), 3, result=result)
    assert err.value.parameter == "candidates" and "look like tool_H_base" in str(err.value)
    assert "np.linalg.inv" in str(err.value)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_candidates_as_given_plan_without_complaint(setup):
    scene = make_scene(setup, num_images=6, seed=2)
    result = calibrate(scene.problem, warn=False)
    model, _, _ = model_from_result(scene.problem, result)
    candidates = cone_views(model, 200, 40.0)
    plan = plan_poses(scene.problem, candidates, 3, result=result)
    assert len(plan.indices) == 3 and plan.usable.mean() > 0.5
    with pytest.raises(InputError, match="tool_H_base"):
        plan_poses(scene.problem, np.linalg.inv(candidates), 3, result=result)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_the_calibrations_sigmas_are_the_planners_for_the_images_taken(setup):
    """A pixel-noise result (the camera held, no per-image error): the planner's covariance of the images taken is
    the engine's (docs/planning.md, "The model"; tests/test_planning.py: to 1e-6), so the sigmas agree to that."""
    scene = make_scene(setup, num_images=8, seed=5)
    result = calibrate(scene.problem, model="pixel-noise", warn=False)
    model, (h, s), _ = model_from_result(scene.problem, result)
    inv = np.linalg.inv(h)
    predicted = camera_pose_sigmas(inv + inv @ s @ inv, model.camera_pose)
    own, left_out = result_sigmas(result)
    assert left_out == ()
    for key in ("rotation", "translation"):
        assert np.allclose(own[key], predicted[key], rtol=1e-5), (key, own[key], predicted[key])


def test_a_refined_camera_is_what_the_prediction_leaves_out():
    scene = make_scene("moving", num_images=12, seed=4)
    result = calibrate(scene.problem, model="intrinsics", warn=False)
    _, left_out = result_sigmas(result)
    assert left_out == ("intrinsics",)
