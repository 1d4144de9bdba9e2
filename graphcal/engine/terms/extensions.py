"""The extension API: add a new kind of measurement, with its own variables and noise, to a calibration.

An extension is an object with a ``name``, a ``build(graph)`` method that adds variables and factors through the
:class:`GraphBuilder` it is given, and optionally a ``results(solved)`` method that reads its variables after the
solve (through :class:`Solved`, which also gives joint covariances). Pass extensions to :func:`graphcal.calibrate`
(``extensions=[...]``); their results come back in ``Result.extensions[name]``. In the engine all extensions of a
solve are one term, :class:`ExtensionsTerm`.

The two hand-eye unknowns are available as ``graph.x_key`` (the camera's pose X: cam_H_tool or cam_H_base) and
``graph.z_key`` (the plate's pose Z: base_H_cal or tool_H_cal), both ``gtsam.Pose3`` variables. A factor on them
needs them free: ``graph.require_free('x')`` raises a clear error if parameters of X are held. See
docs/extending.md for a complete example.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import gtsam
import numpy as np

from graphcal.engine.keys import X_KEY, Z_KEY, extension_key
from graphcal.engine.terms.base import Unknowns
from graphcal.errors import InputError
from graphcal.problem import RobotChain

__all__ = ["Extension", "GraphBuilder", "Solved", "ExtensionsTerm"]


class Extension(Protocol):
    """What :func:`graphcal.calibrate` needs from an extension."""

    name: str

    def build(self, graph: GraphBuilder) -> None:
        """Add variables (``graph.add_variable``) and factors (``graph.add_factor``)."""

    def results(self, solved: Solved) -> dict:  # optional
        """What to report in ``Result.extensions[self.name]``."""


@dataclass
class _Additions:
    """What all the extensions of one solve added: shared, so that their variables' keys never collide."""

    variables: dict = field(default_factory=dict)  # key -> initial value
    factors: list = field(default_factory=list)
    labels: dict = field(default_factory=dict)  # key -> 'extension name.label'


@dataclass
class GraphBuilder:
    """Handed to ``Extension.build``: the keys of the unknowns, the problem's data, and ways to add to the graph.

    Attributes
    ----------
    x_key, z_key : int
        gtsam keys of the camera pose X and the plate pose Z.
    names : (str, str)
        Names of X and Z ('cam_H_tool', 'base_H_cal' or 'cam_H_base', 'tool_H_cal').
    chain : RobotChain
        The robot poses and chain constants of the images in use (:class:`graphcal.problem.RobotChain`).
    images : tuple of int
        Their indices in the problem given to calibrate (fewer than all when images were dropped).
    robot_keys : dict of int to int
        With noisy robot poses: the key of each image's robot-pose variable (``gtsam.Pose3``, base_H_tool), by
        image index; empty when the robot poses are exact. An extension whose chain contains the robot pose
        must use these variables, not the reported poses.
    owner : str
        The name of the extension this builder is handed to (labels its variables).
    """

    x_key: int
    z_key: int
    names: tuple
    chain: RobotChain
    images: tuple
    unknown_kinds: Mapping[str, str]
    robot_keys: dict = field(default_factory=dict)
    owner: str = ""
    _additions: _Additions = field(default_factory=_Additions, repr=False)

    @property
    def setup(self) -> str:
        """'moving' or 'stationary'."""
        return self.chain.setup

    @property
    def middles(self) -> np.ndarray:
        """(M, 4, 4) chain constants ``A_i`` of the images in use (moving camera: tool_H_base; stationary:
        base_H_tool)."""
        return self.chain.middles

    @property
    def base_H_tool(self) -> np.ndarray:
        """(M, 4, 4) robot poses of the images in use (metres)."""
        return self.chain.base_H_tool

    @property
    def variables(self) -> dict:
        """Every variable the extensions added so far: key -> initial value."""
        return self._additions.variables

    @property
    def factors(self) -> list:
        """Every factor the extensions added so far."""
        return self._additions.factors

    @property
    def labels(self) -> dict:
        """key -> label (``'extension name.label'``) of every variable the extensions added."""
        return self._additions.labels

    def add_variable(self, label: str, initial: Any) -> int:
        """Add a variable (``gtsam.Pose3``, ``gtsam.Point3`` as (3,) array, or a vector) and return its key."""
        if isinstance(initial, np.ndarray) and initial.shape == (4, 4):
            initial = gtsam.Pose3(initial)
        key = extension_key(len(self.labels))
        self.variables[key] = initial
        self.labels[key] = f"{self.owner}.{label}" if self.owner else label
        return key

    def add_factor(self, factor) -> None:
        """Add a gtsam factor (any NonlinearFactor, CustomFactor included) on any keys of the graph."""
        self.factors.append(factor)

    def require_free(self, which: str) -> int:
        """The key of 'x' or 'z', after checking that it is a free Pose3 variable (no held parameters)."""
        if which not in ("x", "z"):
            raise InputError("which", f"must be 'x' or 'z', got {which!r}")
        if self.unknown_kinds[which] != "pose3":
            name = self.names[0 if which == "x" else 1]
            raise InputError(
                "extensions", f"{self.owner or 'an extension'} puts factors on {name}, which has held parameters"
            )
        return self.x_key if which == "x" else self.z_key


@dataclass
class Solved:
    """Handed to ``Extension.results``: the solved values and covariances; ``x_key``, ``z_key`` as in the builder."""

    values: gtsam.Values
    graph: gtsam.NonlinearFactorGraph
    labels: dict
    x_key: int = X_KEY
    z_key: int = Z_KEY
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


class ExtensionsTerm:
    """The extensions of one solve, as one term: their variables and factors, evaluated by gtsam.

    Parameters
    ----------
    extensions : sequence of Extension
    names : (str, str)
        Names of X and Z.
    chain : RobotChain
        The robot poses of the images in use, in the problem's order.
    images : sequence of int
        Their indices in the problem the user gave.
    robot_keys : dict of int to int, optional
        Noisy robot poses: the robot-pose variable of each image (by problem index).
    """

    plain = False

    def __init__(self, extensions: Sequence, names, chain: RobotChain, images, robot_keys: Mapping | None = None):
        self.extensions = tuple(extensions)
        self.names, self.chain, self.images = tuple(names), chain, tuple(images)
        self.robot_keys = dict(robot_keys or {})
        self._additions = _Additions()
        self._graph = gtsam.NonlinearFactorGraph()

    @property
    def middles(self) -> np.ndarray:
        """No chain constants of its own (its images' constants are the other terms')."""
        return np.zeros((0, 4, 4))

    @property
    def camera(self) -> None:
        """None: an extension's cameras do not decide what the main camera can observe."""
        return None

    @property
    def labels(self) -> dict:
        """key -> label of every variable the extensions added."""
        return dict(self._additions.labels)

    @property
    def num_residuals(self) -> int:
        """The rows of all the extensions' factors."""
        return sum(self._graph.at(i).dim() for i in range(self._graph.size()))

    def bind(self, unknowns: Unknowns) -> None:
        """Let every extension build its variables and factors for the unknowns as solved."""
        kinds = {"x": unknowns.x.kind, "z": unknowns.z.kind}
        for ext in self.extensions:
            builder = GraphBuilder(
                unknowns.x_key,
                unknowns.z_key,
                self.names,
                self.chain,
                self.images,
                kinds,
                self.robot_keys,
                owner=getattr(ext, "name", type(ext).__name__),
                _additions=self._additions,
            )
            ext.build(builder)
        for f in self._additions.factors:
            self._graph.add(f)

    def variables(self) -> dict[int, Any]:
        """The variables the extensions added (key -> start value)."""
        return dict(self._additions.variables)

    def factors(self) -> list:
        """The factors the extensions added."""
        return list(self._additions.factors)

    def cost(self, values: gtsam.Values) -> float:
        """Nothing evaluated here: all of the extensions' cost is in :meth:`cost_factors`."""
        return 0.0

    def cost_factors(self) -> list:
        """The extensions' factors: gtsam evaluates their cost."""
        return self.factors()

    def normal_equations(self, values: gtsam.Values):
        """Not offered: extensions are solved on gtsam's linearisation (``plain`` is False)."""
        raise NotImplementedError("extensions are solved on gtsam's linearisation of the factor graph")

    def metrics(self, values: gtsam.Values) -> None:
        """No marks of the main camera."""
        return None

    def check_start(self, values: gtsam.Values) -> None:
        """Extensions check their own inputs."""

    def results(self, solved: Solved) -> dict:
        """``Extension.results`` of each extension, by its name (an empty dict for those without)."""
        out = {}
        for ext in self.extensions:
            name = getattr(ext, "name", type(ext).__name__)
            out[name] = ext.results(solved) if hasattr(ext, "results") else {}
        return out
