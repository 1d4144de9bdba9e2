"""The extension API and the extensions that ship with graphcal.

An extension adds a new kind of measurement, with its own variables and noise, to a calibration: an object with
a ``name``, a ``build(graph)`` method that adds variables and factors through the :class:`GraphBuilder` it is
given, and optionally a ``results(solved)`` method that reads them back through :class:`Solved`
(docs/extending.md). Shipped: :class:`AdditionalCamera` (another camera) and :class:`PointSensor` (a 3D sensor).
"""

from graphcal.engine.terms.extensions import Extension, GraphBuilder, Solved
from graphcal.extensions.multi_camera import AdditionalCamera
from graphcal.extensions.point_sensor import PointSensor

__all__ = ["Extension", "GraphBuilder", "Solved", "AdditionalCamera", "PointSensor"]
