"""Which of a calibration result's two poses is the camera's, and the name of the camera's own pose.

A :class:`graphcal.Result` holds its two unknown poses by frame names: the camera-side one (``cam_H_tool`` for a
moving camera, ``cam_H_base`` for a stationary one) and the plate-side one (``base_H_cal``, ``tool_H_cal``).
Every caller that needs to tell them apart (the result file, the report, the command line) asks here, so that
reading them from the Result itself, once it carries ``Result.unknown_names``, is a change of one line.
"""

from __future__ import annotations

__all__ = ["unknown_names", "inverse_name", "derived_name"]


def unknown_names(result) -> tuple[str, str]:
    """The names of a result's two unknown poses: (camera-side, plate-side).

    Parameters
    ----------
    result : graphcal.Result
        Anything with a ``poses`` mapping of its two calibrated poses by name.

    Returns
    -------
    tuple of str
        ``('cam_H_tool', 'base_H_cal')`` (moving camera) or ``('cam_H_base', 'tool_H_cal')`` (stationary).
    """
    camera = next(name for name in result.poses if name.startswith("cam_H_"))
    plate = next(name for name in result.poses if name != camera)
    return camera, plate


def inverse_name(name: str) -> str:
    """The name of the inverse transform: ``'b_H_a'`` for ``'a_H_b'``."""
    a, _, b = name.partition("_H_")
    return f"{b}_H_{a}"


def derived_name(result) -> str:
    """The name of the camera's own pose, the inverse of the camera-side unknown: ``tool_H_cam`` or ``base_H_cam``."""
    return inverse_name(unknown_names(result)[0])
