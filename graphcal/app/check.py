"""The job behind ``graphcal check``: per image whether the plate was found, images that repeat a pose, and HALCON's
input-pose check."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from graphcal.diagnostics import Diagnostic

__all__ = ["ImageCheck", "DatasetCheck", "check_dataset"]


@dataclass(frozen=True)
class ImageCheck:
    """One data-set image (or pose pair) as the check found it.

    Attributes
    ----------
    index : int
        The data-set image number.
    name : str
    status : {'marks', 'pose', 'failed'}
        Marks detected, a measured plate pose (pose pairs), or left out.
    marks : int or None
        How many marks were detected.
    pnp_rms_px : float or None
        RMS reprojection error of the plate's own pose fit (PnP), pixels.
    reason : str or None
        Why the image is left out.
    """

    index: int
    name: str
    status: str
    marks: int | None = None
    pnp_rms_px: float | None = None
    reason: str | None = None

    def as_dict(self) -> dict:
        """The image's row as ``graphcal check --json`` writes it (keys that do not apply are left out)."""
        row = {"index": self.index, "name": self.name, "status": self.status}
        if self.marks is not None:
            row["marks"] = self.marks
        if self.reason is not None:
            row["reason"] = self.reason
        if self.pnp_rms_px is not None:
            row["pnp_rms_px"] = self.pnp_rms_px
        return row


@dataclass(frozen=True)
class DatasetCheck:
    """What :func:`check_dataset` found.

    Attributes
    ----------
    dataset : str
        The data set's name.
    setup : {'moving', 'stationary'}
    kind : {'images', 'pose pairs'}
    images : tuple of ImageCheck
        Every data-set image, in pairing order.
    usable : tuple of int
        The data-set numbers of the images with a plate pose.
    diagnostics : tuple of Diagnostic
        The chain test's finding (code ``'input-mistake'``), if any, then the gross-mark screen's
        (:mod:`graphcal.gross_marks`: each image's own plate pose fit, as ``calibrate`` screens them), the images that
        repeat a pose ('repeated-poses', 'repeated-images'), then the input-pose check's; their images in data-set
        image numbers.
    chain_test : graphcal.mistakes.Diagnosis or None
        The usual input mistakes tried against the plate poses (None: fewer than 3 plate poses); its own images
        are positions in ``usable``.
    """

    dataset: str
    setup: str
    kind: str
    images: tuple
    usable: tuple
    diagnostics: tuple
    chain_test: Any = None

    #: What HALCON's pair check cannot see, and the chain test covers (``graphcal check`` prints it).
    CHAIN_TEST_WORDS = (
        "chain test (the usual input mistakes, tried on the whole chain: every robot pose inverted or the other "
        "setup leave each pair's screw angle and pitch unchanged, so HALCON's pair check cannot see them)"
    )

    @property
    def input_pose_warnings(self) -> tuple:
        """The sentences of :attr:`diagnostics` (repeated poses, the input-pose check), images by their data-set
        numbers."""
        return tuple(d.message for d in self.diagnostics)

    @property
    def problems(self) -> tuple:
        """Everything found: the input-pose check's sentences (not its 'info': a stream's standstills), then each
        image left out with its reason; the sentences in the library's words (:meth:`problem_texts` words them)."""
        return self.problem_texts([d.message for d in self.diagnostics])

    def problem_texts(self, texts) -> tuple:
        """:attr:`problems` with ``texts`` (one per diagnostic, e.g. as the command line words them: images by their
        files, options by their flags) as the diagnostics' sentences."""
        failed = tuple(f"{row.name}: {row.reason}" for row in self.images if row.status == "failed")
        return tuple(t for d, t in zip(self.diagnostics, texts, strict=True) if d.severity != "info") + failed

    @property
    def ok(self) -> bool:
        """The verdict: nothing found, ready to calibrate."""
        return not self.problems


def check_dataset(
    dataset,
    *,
    rotation_tolerance: float | None = None,
    translation_tolerance: float | None = None,
    robot: str = "articulated",
) -> DatasetCheck:
    """Check a loaded data set without calibrating: the plate per image, its gross marks, and the robot poses
    against the plates': the chain test of the usual input mistakes (:mod:`graphcal.mistakes`) and HALCON's
    input-pose check.

    Parameters
    ----------
    dataset : graphcal.datasets.Dataset
    rotation_tolerance : float, optional
        Expected rotation accuracy of the poses, radians (HALCON's RotationTolerance). None (default): from the
        data's noise (:func:`graphcal.input_check.data_tolerances`).
    translation_tolerance : float, optional
        Expected translation accuracy of the poses, metres; None (default): from the data's noise.
    robot : {'articulated', 'scara'}
        The kind of robot.
    """
    from graphcal.app.common import chain_test, repeat_check
    from graphcal.input_check import input_pose_diagnostics

    rows = []
    plates = {}
    for i, obs in enumerate(dataset.observations):
        row, plate = _image_check(dataset, i, obs)
        rows.append(row)
        if plate is not None:
            plates[i] = plate
    used = sorted(plates)
    diagnostics = _gross_marks(dataset, used)
    chain = None
    if len(used) >= 3:
        from graphcal.corner_order import plate_turn

        turns = [plate_turn(getattr(dataset.observations[i], "points_cal", None)) for i in used]
        chain = chain_test(dataset, used, np.array([plates[i] for i in used]), turns)
    if len(used) >= 2:
        diagnostics += repeat_check(dataset, used, images=used)
        diagnostics += input_pose_diagnostics(
            dataset.base_H_tool[used],
            np.array([plates[i] for i in used]),
            rotation_tolerance=rotation_tolerance,
            translation_tolerance=translation_tolerance,
            robot=robot,
            images=used,
        )
    else:
        diagnostics += [
            Diagnostic(
                "too-few-images",
                "error",
                "only {usable} usable images: a hand-eye calibration needs at least 3",
                parameters={"usable": len(used)},
            )
        ]
    if getattr(dataset, "time_alignment", None) is not None:  # camera samples, not images: in their words
        from graphcal.streams.findings import stream_findings

        diagnostics = stream_findings(diagnostics, len(used))
    if chain is not None and chain.named:
        found = chain.diagnostic()
        diagnostics = [replace(found, images=tuple(used[i] for i in found.images)), *diagnostics]
    return DatasetCheck(
        dataset=dataset.name,
        setup=dataset.setup,
        kind="pose pairs" if dataset.is_pose_pairs else "images",
        images=tuple(rows),
        usable=tuple(used),
        diagnostics=tuple(diagnostics),
        chain_test=chain,
    )


def _gross_marks(dataset, used) -> list[Diagnostic]:
    """The 'gross-mark' errors of the data-set images ``used`` with marks, as ``calibrate`` would screen them."""
    from graphcal.gross_marks import screen_observations

    marks = [i for i in used if not hasattr(dataset.observations[i], "cam_H_cal")]
    return screen_observations(dataset.camera, dataset.observations, marks).diagnostics()


def _image_check(dataset, i: int, obs) -> tuple[ImageCheck, np.ndarray | None]:
    """Data-set image ``i``'s row, and its plate pose ``cam_H_cal`` (4, 4) when it has one."""
    from graphcal.initialize import plate_pose_of
    from graphcal.plates.base import reprojection_rms

    name = dataset.image_label(i)
    if obs is None:
        reason = next((r for k, _, r in dataset.failures if k == i), "left out")
        return ImageCheck(i, name, "failed", reason=reason), None
    if hasattr(obs, "cam_H_cal"):
        return ImageCheck(i, name, "pose"), np.asarray(obs.cam_H_cal)
    pose = None
    try:
        pose = plate_pose_of(dataset.camera, obs)
        rms = reprojection_rms(dataset.camera, obs, pose)
    except Exception as exc:  # noqa: BLE001 - reported per image
        return ImageCheck(i, name, "failed", marks=obs.num_points, reason=f"no plate pose (PnP): {exc}"), pose
    return ImageCheck(i, name, "marks", marks=obs.num_points, pnp_rms_px=rms), pose
