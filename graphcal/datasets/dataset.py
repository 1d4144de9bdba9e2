"""The loaded data set: robot poses, and per image its detected marks (or a measured target pose)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.problem import HandEyeProblem, PoseObservation

__all__ = ["Dataset", "ProgressCallback"]

#: ``progress(index, count, name)``: called after each image's detection (0-based index).
ProgressCallback = Callable[[int, int, str], None]


@dataclass
class Dataset:
    """A loaded data set: robot poses, and per image the detected marks (or a measured target pose).

    Attributes
    ----------
    name : str
    folder : pathlib.Path
        Where the relative paths of the manifest start.
    setup : {'moving', 'stationary'}
    camera : CameraModel or None
        None for pose-pair data sets.
    target : CalibrationObject or None
        None for pose-pair data sets.
    image_names : list of str
        One per robot pose, in pairing order (paths relative to ``folder``); '' for pose-pair sets.
    base_H_tool : (M, 4, 4) float ndarray
        Robot poses, metres.
    observations : list of Observation, PoseObservation or None
        One per robot pose; None where the image is missing or the detection failed.
    failures : list of (int, str, str)
        (index, image name, reason) of each image left out.
    start : dict or None
        Start guesses by unknown name (``cam_H_tool``/``base_H_cal`` or ``cam_H_base``/``tool_H_cal``), metres.
    manifest : dict
        The manifest the data set was loaded from (the folder's own, the one given as ``manifest=``, or the one
        recognised in memory).
    reference : dict or None
        A published result by pose name (e.g. ``tool_H_cam``), 4x4 metres. Not the truth: see its source.
    previews : list of graphcal.io.previews.Preview or None, optional
        One per image: the image reduced to the report's width, kept by the detection (None where the target was
        not found); None for pose-pair sets and data sets built without detection.
    time_alignment : graphcal.streams.TimeAlignment or None
        For stream data (time-stamped streams that do not pair one to one): the estimated clock offset and the
        samples used; the pose pairs are then the used camera samples with the robot poses interpolated at them.
    pair_names : list of str or None
        Pose-pair sets: how the messages name each pair (its robot pose file, relative to ``folder``, where each
        pair has its own files, else ``<file> #<n>``, its entry in the one robot pose file, counted from 1); None:
        ``pair <n>``, counted from 1 (stream data).
    """

    name: str
    folder: Path
    setup: str
    camera: CameraModel | None
    target: Any
    image_names: list
    base_H_tool: np.ndarray
    observations: list
    failures: list = field(default_factory=list)
    start: dict | None = None
    manifest: dict = field(default_factory=dict)
    reference: dict | None = None
    previews: list | None = None
    time_alignment: Any = None
    pair_names: list | None = None

    def used_images(self) -> list[int]:
        """Indices (into ``image_names``/``base_H_tool``) of the images that enter the problem."""
        return [i for i, o in enumerate(self.observations) if o is not None]

    def image_label(self, index: int) -> str:
        """Data-set image ``index``'s name: its file (relative to ``folder``); for a pose pair its robot pose file
        (:attr:`pair_names`), or ``pair <index + 1>`` where it has none."""
        if self.image_names[index]:
            return self.image_names[index]
        if self.pair_names is not None and self.pair_names[index]:
            return self.pair_names[index]
        return f"pair {index + 1}"

    def problem(self) -> HandEyeProblem:
        """The hand-eye problem of the usable images, each with its own robot pose and name.

        Image ``k`` of the problem is data-set image ``used_images()[k]``; its name (``problem.image_names[k]``) is
        :meth:`image_label` of that image.

        Raises
        ------
        InputError
            Fewer than 3 usable images (the message lists why the others were left out).
        """
        used = self.used_images()
        if len(used) < 3:
            why = "; ".join(f"{name or i}: {reason}" for i, name, reason in self.failures[:10])
            raise InputError(
                "dataset",
                f"{self.name}: only {len(used)} of {len(self.observations)} images are usable, a hand-eye "
                f"calibration needs at least 3" + (f" (left out: {why})" if why else ""),
            )
        return HandEyeProblem(
            self.setup,
            self.camera,
            [self.observations[i] for i in used],
            self.base_H_tool[used],
            image_names=[self.image_label(i) for i in used],
        )

    @property
    def is_pose_pairs(self) -> bool:
        """True when the observations are measured target poses (no images)."""
        return any(isinstance(o, PoseObservation) for o in self.observations)

    def summary(self) -> str:
        """One line: name, setup, images used / total, failures."""
        used = len(self.used_images())
        kind = "pose pairs" if self.is_pose_pairs else "images"
        text = f"{self.name}: {self.setup} camera, {used} of {len(self.observations)} {kind} used"
        if self.failures:
            text += " (left out: " + ", ".join(f"{name or i}" for i, name, _ in self.failures) + ")"
        return text
