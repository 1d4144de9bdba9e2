"""The engine: the factor graph, the optimiser and the solve loop, behind one typed seam.

Internal to graphcal: the rest of the package reaches it through :func:`solve`, which takes a :class:`SolveInput`
(the two unknowns, the terms, the stop rule, the engine choice) and returns a :class:`Solution` record. Each kind
of measurement is a term (:mod:`graphcal.engine.terms`); how an unknown pose enters the graph is
:mod:`graphcal.engine.unknowns`; the optimiser is :mod:`graphcal.engine.optimizer`; what the motion can determine,
:mod:`graphcal.engine.observability`.
"""

from graphcal.engine.keys import INTRINSICS_KEY, X_KEY, Z_KEY
from graphcal.engine.observability import MotionAnalysis
from graphcal.engine.solve import EngineChoice, PlainProblem, Prepared, Solution, SolveInput, StopRule, prepare, solve
from graphcal.engine.terms import (
    Extension,
    ExtensionsTerm,
    GraphBuilder,
    IntrinsicsMarksTerm,
    IntrinsicsModel,
    MarksTerm,
    PoseObservationsTerm,
    RobotMarksTerm,
    Solved,
    StartProjectionError,
    Term,
    Unknowns,
    refinable_parameters,
)
from graphcal.engine.unknowns import PARAMETER_NAMES, AxisHeldPoseUnknown, PoseUnknown

__all__ = [
    "solve",
    "prepare",
    "Prepared",
    "PlainProblem",
    "SolveInput",
    "Solution",
    "StopRule",
    "EngineChoice",
    "Term",
    "Unknowns",
    "MarksTerm",
    "StartProjectionError",
    "RobotMarksTerm",
    "IntrinsicsMarksTerm",
    "IntrinsicsModel",
    "refinable_parameters",
    "PoseObservationsTerm",
    "ExtensionsTerm",
    "Extension",
    "GraphBuilder",
    "Solved",
    "PoseUnknown",
    "AxisHeldPoseUnknown",
    "PARAMETER_NAMES",
    "MotionAnalysis",
    "X_KEY",
    "Z_KEY",
    "INTRINSICS_KEY",
]
