"""Pose planning: which robot poses to take next so that the calibration's error becomes smallest.

One concept per module, imports pointing down the list:

* :mod:`~graphcal.planning.information` the linearised model and the information of an image at a robot pose;
* :mod:`~graphcal.planning.usability` the constraints that make an image usable;
* :mod:`~graphcal.planning.objectives` what is minimised (point-mapping error, A- or D-optimal);
* :mod:`~graphcal.planning.greedy` the greedy selection;
* :mod:`~graphcal.planning.suggest` :func:`suggest_poses` from the images so far;
* :mod:`~graphcal.planning.views` candidate poses as a motion planner would give them (cones of views);
* :mod:`~graphcal.planning.workspace` where the robot may go (a box for the flange, a cone of orientations);
* :mod:`~graphcal.planning.rough_setup` planning from nothing: a rough setup gives the first poses.

docs/planning.md describes the objective, the constraints and a worked example.
"""

from graphcal.planning.information import LinearModel, image_information
from graphcal.planning.objectives import OBJECTIVES
from graphcal.planning.suggest import GAIN_THRESHOLD, Plan, plan_poses, suggest_poses
from graphcal.planning.usability import Constraints

__all__ = [
    "suggest_poses",
    "plan_poses",
    "Plan",
    "Constraints",
    "OBJECTIVES",
    "GAIN_THRESHOLD",
    "LinearModel",
    "image_information",
]
