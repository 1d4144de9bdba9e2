"""How an unknown pose enters the graph, and how some of its parameters are held fixed.

A pose with all six parameters free is a ``gtsam.Pose3`` variable (no singularities). A pose with some of its
parameters held is a *reduced parameterisation*: a ``Vector`` variable holding only the free parameters of the
pose's own representation (a HALCON pose type: its Tx/Ty/Tz as that type defines them, its three Euler angles or
Rodriguez components), the held ones being constants inside the map ``free -> pose``. A held parameter is then
exactly its start value, bit for bit, and the free ones are not biased by any prior. Constrained priors were
measured to zero the Marginals of the whole pose and to stall LM, and soft priors tight enough for 1e-9 make the
system indeterminate (reference/gtsam-notes.md, section 2), hence this choice. A pose with all six held is a
constant: no variable at all.

Inside the vector, Euler angles are in radians (so that LM's damping sees comparable scales); translations are in
the problem's length unit; Rodriguez components are unitless.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

from graphcal import _linalg
from graphcal.errors import InputError
from graphcal.pose import (
    PoseType,
    _pose_type,
    matrix_to_pose_params,
    pose_params_jacobian,
    pose_params_to_matrix,
    rigid_params,
)
from graphcal.transforms import as_transform

__all__ = ["PoseUnknown", "AxisHeldPoseUnknown", "Unknown", "PARAMETER_NAMES"]

# The six parameters of a HALCON pose, in tuple order.
PARAMETER_NAMES = ("tx", "ty", "tz", "rx", "ry", "rz")

_DEG = 180.0 / np.pi


@dataclass(frozen=True)
class PoseUnknown:
    """One unknown pose, its start value and which of its parameters are held.

    Parameters
    ----------
    name : str
        The pose's name by its frames (``'cam_H_tool'``); used in messages.
    start : (4, 4) float
        Start value, a rigid transform.
    pose_type : PoseType
        The representation whose parameters ``held`` refers to, and in which :meth:`params` reports the result.
    held : frozenset of int
        Indices into ``PARAMETER_NAMES`` of the parameters held at their start values.
    start_params : (6,) float, optional
        The start value's parameters in ``pose_type`` exactly as the caller wrote them (the branch of the angles is
        kept). Computed from ``start`` when omitted.

    Attributes
    ----------
    kind : str
        'pose3' (all free), 'reduced' (some held) or 'constant' (all held).
    """

    name: str
    start: np.ndarray
    pose_type: PoseType
    held: frozenset = frozenset()
    start_params: np.ndarray = None  # type: ignore[assignment]  # (always an array after __post_init__)
    _free: tuple[int, ...] = field(init=False, repr=False, compare=False)
    # 'pose3' (all free), 'reduced' (some held) or 'constant' (all held): an attribute, not a property (the
    # engine reads it about a hundred times per calibration).
    kind: str = field(init=False, repr=False, compare=False)
    _initial: gtsam.Pose3 | None = field(init=False, repr=False, compare=False)
    _scale: np.ndarray = field(init=False, repr=False, compare=False)
    # [(value, params)] of the last free pose converted (:meth:`params`): the result's record and its covariance's
    # parameter Jacobian ask for those of the same final value. (One entry, replaced whole: threads read a pair.)
    _last_params: list = field(init=False, repr=False, compare=False, default_factory=lambda: [None])

    def __post_init__(self) -> None:
        held = frozenset(int(i) for i in self.held)
        if any(not 0 <= i < 6 for i in held):
            raise InputError(f"held parameters of {self.name}", f"indices must be in 0..5, got {sorted(held)}")
        object.__setattr__(self, "held", held)
        # The start checked once (as_transform, as matrix_to_pose_params and to_pose3 each did): where the
        # parameters are computed from it, or where it is the Pose3 variable's start.
        if self.start_params is None:
            pose_type = _pose_type(self.pose_type)  # (checked before the start, as matrix_to_pose_params does)
            params = rigid_params(checked := as_transform(self.start, "H"), pose_type)
        else:
            params = np.array(self.start_params, dtype=float)
            checked = None if held else as_transform(self.start, "H")
        object.__setattr__(self, "start_params", params)
        # The matrix is rebuilt from the parameters, so that the held values define it exactly.
        object.__setattr__(self, "start", pose_params_to_matrix(params, self.pose_type) if held else self.start)
        free = tuple(i for i in range(6) if i not in held)
        object.__setattr__(self, "_free", free)
        object.__setattr__(self, "kind", "pose3" if not held else ("constant" if len(held) == 6 else "reduced"))
        # Built once: the solver asks for it often, and building a Pose3 from a matrix re-orthonormalises it
        # (to_pose3's Pose3 of the checked matrix).
        initial = None
        if checked is not None and not held:
            initial = gtsam.Pose3(gtsam.Rot3(checked[:3, :3]), checked[:3, 3].copy())
        object.__setattr__(self, "_initial", initial)
        rodriguez = self._is_rodriguez
        object.__setattr__(self, "_scale", np.array([1.0 if i < 3 or rodriguez else _DEG for i in free]))

    @property
    def _is_rodriguez(self) -> bool:
        return self.pose_type.order_of_rotation == "rodriguez"

    @property
    def free(self) -> tuple[int, ...]:
        """Indices of the free parameters."""
        return self._free

    @property
    def dim(self) -> int:
        """Dimension of the graph variable (0 for a constant)."""
        return 6 if self.kind == "pose3" else len(self._free)

    def initial_value(self):
        """The start value of the graph variable: ``gtsam.Pose3`` or a (k,) vector; None for a constant."""
        if self.kind == "pose3":
            return self._initial
        if self.kind == "constant":
            return None
        return self.start_params[list(self._free)] / self._scale

    def full_params(self, value) -> np.ndarray:
        """(6,) parameters in ``pose_type`` for a reduced variable's value (held ones are the start values)."""
        params = self.start_params.copy()
        params[list(self._free)] = np.asarray(value, dtype=float) * self._scale
        return params

    def matrix(self, value) -> np.ndarray:
        """(4, 4) transform for a variable value (``gtsam.Pose3``, a vector, or None for a constant)."""
        if self.kind == "pose3":
            return value.matrix()
        if self.kind == "constant":
            return self.start
        return pose_params_to_matrix(self.full_params(value), self.pose_type)

    def tangent_jacobian(self, value) -> np.ndarray:
        """(6, dim) Jacobian of the pose's right-perturbation tangent [rot, trans] with respect to the variable.

        Identity for a Pose3 variable; for a reduced one the free columns of
        :func:`graphcal.pose.pose_params_jacobian`, scaled to the variable's units.
        """
        if self.kind == "pose3":
            return np.eye(6)
        jac = pose_params_jacobian(self.full_params(value), self.pose_type)
        return np.ascontiguousarray(jac[:, list(self._free)] * self._scale)

    def params(self, value) -> np.ndarray:
        """(6,) the final parameters in ``pose_type``.

        Held parameters are returned exactly as given; free ones of a reduced variable continue the start value's
        branch; a fully free pose is converted with HALCON's branch rules (angles in [0, 360)), unless it has not
        moved from its start value, which is then returned as given.
        """
        if self.kind == "pose3":
            if value.equals(self.initial_value(), 0.0):
                return self.start_params.copy()  # not moved (zero iterations): give the start back untouched
            last = self._last_params[0]
            if last is not None and last[0].equals(value, 0.0):
                return last[1].copy()
            params = matrix_to_pose_params(value.matrix(), self.pose_type)
            self._last_params[0] = (gtsam.Pose3(value), params.copy())
            return params
        if self.kind == "constant":
            return self.start_params.copy()
        return self.full_params(value)

    def variable_scales(self, length: float) -> np.ndarray:
        """(dim,) scales that make the variable dimensionless: ``length`` for translations, 1 for angles (rad)."""
        if self.kind == "pose3":
            return np.array([1.0, 1.0, 1.0, length, length, length])  # (np.r_ costs more than the solve's step)
        return np.array([length if i < 3 else 1.0 for i in self._free])

    def params_jacobian(self, value) -> np.ndarray:
        """(6, dim) Jacobian of :meth:`params` (metres, degrees or unitless) with respect to the variable."""
        if self.kind == "pose3":
            jac = pose_params_jacobian(self.params(value), self.pose_type)
            return _linalg.inv(jac)
        out = np.zeros((6, self.dim))
        for col, (i, scale) in enumerate(zip(self._free, self._scale)):
            out[i, col] = scale
        return out

    def retract_perturbation(self, value, xi: np.ndarray):
        """The variable value moved by ``xi`` in its own coordinates (for tests and finite differences)."""
        if self.kind == "pose3":
            return value.retract(np.asarray(xi, dtype=float))
        return np.asarray(value, dtype=float) + xi

    def values_insert(self, values: gtsam.Values, key: int, value) -> None:
        """Insert ``value`` under ``key`` with the right gtsam type."""
        if self.kind == "pose3":
            values.insert(key, value)
        elif self.kind == "reduced":
            values.insert(key, np.asarray(value, dtype=float))

    def values_at(self, values: gtsam.Values, key: int):
        """Read this unknown's variable from gtsam Values."""
        if self.kind == "pose3":
            return values.atPose3(key)
        if self.kind == "reduced":
            return values.atVector(key)
        return None


@dataclass(frozen=True)
class AxisHeldPoseUnknown:
    """A pose whose translation along one direction of its parent frame is held; everything else is free.

    For single-axis robot motion (SCARA, planar robots) the plate's position along the rotation axis is not
    observable and is held at its start value. The variable is ``[w (3), s (2)]``:
    ``R = R0 Exp(w)``, ``t = t0 + B s`` with ``B`` (3, 2) an orthonormal basis of the plane normal to ``axis``.

    Parameters
    ----------
    name : str
    start : (4, 4) float
    pose_type : PoseType
        Representation of the reported parameters.
    axis : (3,) float
        Unit direction, parent frame, along which the translation is held.
    """

    name: str
    start: np.ndarray
    pose_type: PoseType
    axis: np.ndarray
    start_params: np.ndarray = field(init=False, repr=False, compare=False)
    _basis: np.ndarray = field(init=False, repr=False, compare=False)

    kind = "reduced"
    dim = 5

    def __post_init__(self) -> None:
        axis = np.asarray(self.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        # Any orthonormal completion of the axis will do: take it from an SVD.
        basis = np.linalg.svd(axis[None, :])[2][1:].T
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "_basis", basis)
        object.__setattr__(self, "start_params", matrix_to_pose_params(self.start, self.pose_type))

    # The methods mean what they mean for PoseUnknown (a 'reduced' variable of dimension 5).
    @property
    def held(self) -> frozenset:
        """No parameter of the representation is held (the held quantity is a direction)."""
        return frozenset()

    def initial_value(self) -> np.ndarray:
        """Zero increments: the start pose."""
        return np.zeros(5)

    def matrix(self, value) -> np.ndarray:
        """(4, 4) pose for the variable ``[w, s]``."""
        v = np.asarray(value, dtype=float)
        h = np.eye(4)
        h[:3, :3] = self.start[:3, :3] @ gtsam.Rot3.Expmap(v[:3]).matrix()
        h[:3, 3] = self.start[:3, 3] + self._basis @ v[3:]
        return h

    def tangent_jacobian(self, value) -> np.ndarray:
        """(6, 5): [[Jr(w), 0], [0, R^T B]] (SO(3) right Jacobian; the translation basis in the body frame)."""
        v = np.asarray(value, dtype=float)
        right = np.zeros((3, 3), order="F")
        rot = gtsam.Rot3.Expmap(v[:3], right).matrix()
        jac = np.zeros((6, 5))
        jac[:3, :3] = right
        jac[3:, 3:] = (self.start[:3, :3] @ rot).T @ self._basis
        return jac

    def params(self, value) -> np.ndarray:
        """(6,) parameters of the pose in ``pose_type`` (HALCON's branch rules)."""
        return matrix_to_pose_params(self.matrix(value), self.pose_type)

    def variable_scales(self, length: float) -> np.ndarray:
        """Rotations as they are (rad), the two translations over ``length``."""
        return np.array([1.0, 1.0, 1.0, length, length])

    def params_jacobian(self, value) -> np.ndarray:
        """(6, 5) Jacobian of :meth:`params` with respect to the variable."""
        jac = pose_params_jacobian(self.params(value), self.pose_type)
        return np.linalg.solve(jac, self.tangent_jacobian(value))

    def values_insert(self, values: gtsam.Values, key: int, value) -> None:
        """Insert the 5-vector under ``key``."""
        values.insert(key, np.asarray(value, dtype=float))

    def values_at(self, values: gtsam.Values, key: int):
        """Read the 5-vector from gtsam Values."""
        return values.atVector(key)


#: An unknown pose as the engine solves it: all or some parameters free (or none), or held along a direction.
Unknown = PoseUnknown | AxisHeldPoseUnknown
