"""The extension API: add a new kind of measurement, with its own variables and noise, to a calibration.

An extension is an object with a ``name``, a ``build(graph)`` method that adds variables and factors through the
:class:`GraphBuilder` it is given, and optionally a ``results(solved)`` method that reads its variables after the
solve (through :class:`Solved`, which also gives joint covariances). Pass extensions to
:func:`graphcal.calibrate` (``extensions=[...]``); their results come back in ``Result.extensions[name]``.

The two hand-eye unknowns are available as ``graph.x_key`` (the camera's pose X: cam_H_tool or cam_H_base) and
``graph.z_key`` (the plate's pose Z: base_H_cal or tool_H_cal), both ``gtsam.Pose3`` variables. A factor on them
needs them free: ``graph.require_free('x')`` raises a clear error if parameters of X are held. See
docs/extending.md for a complete example.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import gtsam
import numpy as np

from graphcal.errors import InputError

__all__ = ["Extension", "GraphBuilder", "Solved"]


class Extension(Protocol):
    """What :func:`graphcal.calibrate` needs from an extension."""

    name: str

    def build(self, graph: GraphBuilder) -> None:
        """Add variables (``graph.add_variable``) and factors (``graph.add_factor``)."""

    def results(self, solved: Solved) -> dict:  # optional
        """What to report in ``Result.extensions[self.name]``."""


@dataclass
class GraphBuilder:
    """Handed to ``Extension.build``: the keys of the unknowns, the problem's data, and ways to add to the graph.

    Attributes
    ----------
    x_key, z_key : int
        gtsam keys of the camera pose X and the plate pose Z.
    setup : str
        'moving' or 'stationary'.
    names : (str, str)
        Names of X and Z ('cam_H_tool', 'base_H_cal' or 'cam_H_base', 'tool_H_cal').
    middles : (M, 4, 4) float
        The chain constants ``A_i`` of the images in use (moving camera: tool_H_base; stationary: base_H_tool).
    images : tuple of int
        Their indices in the problem given to calibrate (fewer than all when images were dropped).
    robot_keys : dict of int to int
        With noisy robot poses: the key of each image's robot-pose variable (``gtsam.Pose3``, base_H_tool), by
        image index; empty when the robot poses are exact. An extension whose chain contains the robot pose
        must use these variables, not the reported poses.
    """

    x_key: int
    z_key: int
    setup: str
    names: tuple
    middles: np.ndarray
    images: tuple
    _kinds: dict
    robot_keys: dict = field(default_factory=dict)
    variables: dict = field(default_factory=dict)  # key -> initial value
    factors: list = field(default_factory=list)
    labels: dict = field(default_factory=dict)  # key -> label
    _owner: str = ""

    @property
    def base_H_tool(self) -> np.ndarray:
        """(M, 4, 4) robot poses of the images in use (metres)."""
        return np.linalg.inv(self.middles) if self.setup == "moving" else self.middles

    def add_variable(self, label: str, initial: Any) -> int:
        """Add a variable (``gtsam.Pose3``, ``gtsam.Point3`` as (3,) array, or a vector) and return its key."""
        if isinstance(initial, np.ndarray) and initial.shape == (4, 4):
            initial = gtsam.Pose3(initial)
        key = gtsam.symbol("e", len(self._all_labels()))
        self.variables[key] = initial
        self.labels[key] = f"{self._owner}.{label}" if self._owner else label
        return key

    def _all_labels(self) -> dict:
        return self.labels

    def add_factor(self, factor) -> None:
        """Add a gtsam factor (any NonlinearFactor, CustomFactor included) on any keys of the graph."""
        self.factors.append(factor)

    def require_free(self, which: str) -> int:
        """The key of 'x' or 'z', after checking that it is a free Pose3 variable (no held parameters)."""
        if which not in ("x", "z"):
            raise InputError("which", f"must be 'x' or 'z', got {which!r}")
        if self._kinds[which] != "pose3":
            name = self.names[0 if which == "x" else 1]
            raise InputError(
                "extensions", f"{self._owner or 'an extension'} puts factors on {name}, which has held parameters"
            )
        return self.x_key if which == "x" else self.z_key


@dataclass
class Solved:
    """Handed to ``Extension.results``: the solved values and covariances; ``x_key``, ``z_key`` as in the builder."""

    values: gtsam.Values
    graph: gtsam.NonlinearFactorGraph
    labels: dict
    x_key: int = 0
    z_key: int = 0
    _marginals: Any = None

    def pose(self, key: int) -> np.ndarray:
        """(4, 4) value of a Pose3 variable."""
        return self.values.atPose3(key).matrix()

    def vector(self, key: int) -> np.ndarray:
        """Value of a vector (or Point3) variable."""
        return np.asarray(self.values.atVector(key), dtype=float)

    def covariance(self, keys) -> np.ndarray:
        """Joint marginal covariance of the variables ``keys`` (gtsam Marginals: each Pose3 in its tangent
        [rot, trans], whitened by the factors' noise models), blocks in the order given."""
        if self._marginals is None:
            self._marginals = gtsam.Marginals(self.graph, self.values)
        return self._marginals.jointMarginalCovariance(list(keys)).fullMatrix()
