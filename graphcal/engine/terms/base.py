"""What every kind of measurement offers the solve loop: the small protocol a *term* implements.

A term is one kind of measurement in the graph (the marks of the plain chain, marks with robot-pose variables,
marks with refined intrinsics, pose observations, extensions). It is built from its data alone; the solve loop
then binds it to the two unknowns as they will be solved (after automatic holds, :mod:`graphcal.engine.observability`)
and asks it for its variables, its factors, its cost and, if it only involves the two unknowns, the normal
equations the batch optimiser runs on. A new kind of measurement is one new term: nothing else in the engine
changes.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, TypeVar

import gtsam
import numpy as np

from graphcal.engine.keys import X_KEY, Z_KEY
from graphcal.engine.unknowns import Unknown

if TYPE_CHECKING:  # (annotations only: the camera models are a layer below)
    from graphcal.cameras import CameraModel

__all__ = ["Term", "Unknowns", "MarkMetrics", "bound"]

T = TypeVar("T")


@dataclass(frozen=True)
class Unknowns:
    """The two unknown poses as solved: the camera's ``x`` (X) and the plate's ``z`` (Z), and their gtsam keys.

    ``x`` and ``z`` are :class:`graphcal.engine.unknowns.PoseUnknown` (or an automatically held variant): a free
    Pose3, a reduced vector of free parameters, or a constant.
    """

    x: Unknown
    z: Unknown
    x_key: int = X_KEY
    z_key: int = Z_KEY

    def __iter__(self) -> Iterator[Unknown]:
        """``x, z = unknowns``."""
        return iter((self.x, self.z))

    def keys(self) -> list[int]:
        """Keys of the non-constant unknowns, X first (the order of every factor's and system's columns)."""
        return [k for k, u in ((self.x_key, self.x), (self.z_key, self.z)) if u.kind != "constant"]

    @property
    def dim(self) -> int:
        """Number of free parameters of X and Z together."""
        return sum(u.dim for u in (self.x, self.z) if u.kind != "constant")

    def values_of(self, values: gtsam.Values) -> tuple[Any, Any]:
        """The variable values of X and Z in ``values`` (gtsam.Pose3, a vector, or None for a constant)."""
        return self.x.values_at(values, self.x_key), self.z.values_at(values, self.z_key)


@dataclass(frozen=True)
class MarkMetrics:
    """The error of a term's marks at one point, as the histories record it.

    Attributes
    ----------
    pixel_rms : float
        RMS reprojection error of the marks, pixels (robust weights applied, as in the cost).
    sight_rms : float
        RMS distance of the transformed plate points from their marks' lines of sight, the problem's length unit
        (HALCON's NumErrors).
    num_points : int
        The marks they are taken over.
    """

    pixel_rms: float
    sight_rms: float
    num_points: int


class Term(Protocol):
    """One kind of measurement, as the solve loop uses it (:func:`graphcal.engine.solve`)."""

    #: True when the term involves only X and Z and offers :meth:`normal_equations` (the batch optimiser's
    #: plain problem); False when it adds variables of its own or needs gtsam's linearisation.
    plain: bool

    @property
    def middles(self) -> np.ndarray:
        """(K, 4, 4) chain constants ``A_i`` of the images it observes (K = 0 for none), for the motion analysis."""
        ...

    @property
    def camera(self) -> CameraModel | None:
        """The camera its marks project through (for the telecentric analysis), None without marks."""
        ...

    @property
    def num_residuals(self) -> int:
        """Scalar residuals it contributes (2 per mark), for the degrees of freedom."""
        ...

    def bind(self, unknowns: Unknowns) -> None:
        """Attach to the unknowns as solved; called once by the solve loop, before anything below."""

    def variables(self) -> dict[int, Any]:
        """Its own variables (key -> start value), beyond X and Z."""
        ...

    def factors(self) -> list:
        """Its gtsam factors (the marks: one per image)."""
        ...

    def cost(self, values: gtsam.Values) -> float:
        """Sum of the squared whitened (and weighted) residuals it evaluates itself at ``values`` (the marks, the
        pose observations), without those of :meth:`cost_factors`."""
        ...

    def cost_factors(self) -> list:
        """Its factors whose cost gtsam evaluates (priors, extensions' factors): also among :meth:`factors`; the
        solve evaluates those of all terms together and adds them to the terms' :meth:`cost`."""
        ...

    def normal_equations(self, values: gtsam.Values) -> tuple[np.ndarray, np.ndarray]:
        """``(J^T J, J^T r)`` over the free parameters of X and Z (X first) at ``values``; plain terms only."""
        ...

    def metrics(self, values: gtsam.Values) -> MarkMetrics | None:
        """The pixel and line-of-sight error of its marks at ``values`` (after :meth:`cost`); None without marks."""
        ...

    def check_start(self, values: gtsam.Values) -> None:
        """Raise if the start values are unusable for this term (plate points behind the camera)."""


def bound(value: T | None, what: str) -> T:
    """``value``, which a term sets when the solve binds it (:meth:`Term.bind`); a clear error before that."""
    if value is None:
        raise RuntimeError(f"{what} is not available before the solve binds the term to the unknowns")
    return value
