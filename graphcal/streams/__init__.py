"""Streams: calibrate from time-stamped robot and target poses on clocks that are not synchronised.

:class:`PoseStream` holds one stream; :func:`align_streams` finds the offset between the clocks (coarse from the
rotation speeds, then in the factor graph with the hand-eye poses) and pairs each usable camera sample with the
robot pose interpolated at its time. :func:`align_images` does it for time-stamped images (their PnP plate
poses), :func:`fit_offset_on_marks` then estimates the offset on their marks. docs/datasets.md, "Streams" and
"Streams of images", explains the steps and options.
"""

from graphcal.streams.alignment import MIN_SAMPLES, AlignmentOptions, TimeAlignment, align_streams
from graphcal.streams.coarse import CoarseOffset, coarse_offset
from graphcal.streams.selection import REASONS, Selection, SelectionLimits, select_samples
from graphcal.streams.stream import PoseStream

__all__ = [
    "PoseStream",
    "AlignmentOptions",
    "TimeAlignment",
    "align_streams",
    "CoarseOffset",
    "coarse_offset",
    "SelectionLimits",
    "Selection",
    "select_samples",
    "REASONS",
    "MIN_SAMPLES",
]

from graphcal.streams.pairs import fit_pairs, nearest_pairs  # noqa: E402
from graphcal.streams.uncertainty import StreamCovariance, hac_covariance  # noqa: E402

__all__ += ["nearest_pairs", "fit_pairs", "StreamCovariance", "hac_covariance"]

from graphcal.streams.image_pairs import ImageAlignment, OffsetOnMarks, align_images, fit_offset_on_marks  # noqa: E402

__all__ += ["ImageAlignment", "OffsetOnMarks", "align_images", "fit_offset_on_marks"]
