"""A results folder's content: the HALCON pose files, the exports for ROS 2 / MoveIt / OpenCV, the report and
``result.json``."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from graphcal.app.refined_camera import camera_record, write_camera
from graphcal.diagnostics import Diagnostic
from graphcal.errors import GraphcalError
from graphcal.io.exports import ExportPoses, write_exports
from graphcal.io.frame_names import FrameNames
from graphcal.io.pose_files import write_halcon_pose_file
from graphcal.pose import invert, matrix_to_halcon_pose

__all__ = ["report_failed", "report_images", "write_results"]

_CAMERA_WORDS = {"halcon": "HALCON read_cam_par", "opencv": "OpenCV FileStorage"}


def write_results(
    folder: Path,
    result,
    problem,
    *,
    image_names: Sequence[str],
    image_files: Sequence | None,
    target,
    dataset_info: Mapping,
    options: Mapping,
    extra_diagnostics: Sequence[Diagnostic] = (),
    failures: Sequence = (),
    check: Sequence[Diagnostic] = (),
    truth: Mapping | None = None,
    title: str | None = None,
    notes: Sequence[str] = (),
    report: bool = True,
    progress=None,
    cross_check=None,
    verdict: Mapping | None = None,
    frames=None,
    time_alignment=None,
    report_failures: list | None = None,
) -> list[str]:
    """Write the HALCON pose files, the report and ``result.json`` into ``folder`` (a fresh folder).

    Parameters
    ----------
    folder : pathlib.Path
        An existing, empty folder (:func:`graphcal.io.results.results_folder` makes one).
    result : graphcal.Result
    problem : graphcal.HandEyeProblem
        The problem the result was computed from.
    image_names : sequence of str
        Per problem image, its name.
    image_files : sequence, optional
        Per problem image, what the report draws over: the copy the detection kept
        (:class:`graphcal.io.previews.Preview`), or its file.
    target : CalibrationObject or None
    dataset_info : dict
        What result.json records about the data set.
    options : dict
        The calibration options, JSON values.
    extra_diagnostics : sequence of Diagnostic
        Diagnostics from outside the solver (the input-pose check, images left out), stored in result.json after
        the result's own.
    failures, check, truth, title, notes, progress
        As :func:`graphcal.report.write_report` takes them.
    report : bool
        Write the report.
    cross_check : graphcal.validation.CrossCheck, optional
        The leave-one-image-out cross-check (in the report and result.json).
    verdict : dict, optional
        The run's verdict (:meth:`graphcal.app.verdict.Verdict.as_dict`), in result.json.
    frames : graphcal.io.frame_names.FrameNames, optional
        The tf frame names of the exports (:mod:`graphcal.io.exports`; default: the defaults), in result.json.
    time_alignment : graphcal.streams.TimeAlignment, optional
        Stream data: ``time_offset`` in result.json, and the plot of the rotation speeds before and after the
        alignment in the report (drawn only with the report).
    report_failures : list, optional
        A report that raises costs neither the result nor its files: the 'report-failed' diagnostic (a warning,
        in result.json) is appended here, and the folder is written without report.html.

    Returns
    -------
    list of str
        The files written, relative to ``folder``: ``result.json`` first, then the pose files (both calibrated
        poses, then the camera's own pose, metres, HALCON pose type 0), the exports, the refined camera's files
        (only when the calibration refined the camera: :mod:`graphcal.io.camera_exports`) and the report's files.
    """
    # Looked up when called, not when imported: a replaced write_result (a test's power cut) is used.
    from graphcal.io import results as result_files

    frames = frames if frames is not None else FrameNames()
    exported = ExportPoses.from_result(result, frames, verdict)
    poses = _calibrated_poses(result)
    files = _write_pose_files(folder, poses, exported)
    exports = write_exports(folder, exported)
    files += exports
    # The refined camera (when the calibration refined it): the poses hold with it, not with the camera file.
    cameras = write_camera(folder, result, exported.warning())
    cameras_written = [c for c in cameras if c.written]
    files += [c.name for c in cameras_written]
    if report:
        pages = {
            "images": image_files,
            "image_names": image_names,
            "target": target,
            "title": title,
            "failures": failures,
            "check": check,
            "truth": truth,
            "notes": notes,
            "links": _report_links(poses, exports, cameras_written),
            "progress": progress,
            "cross_check": cross_check,
            "time_alignment": time_alignment,
            "findings": [d for d in extra_diagnostics if d.code == "camera-file-mismatch"],
        }
        drawn, failed = _drawn_report(folder, result, problem, pages)
        files += drawn
        extra_diagnostics = [*extra_diagnostics, *failed]
        if report_failures is not None:
            report_failures.extend(failed)
    result_files.write_result(
        result,
        folder / "result.json",
        image_names=image_names,
        base_H_tool=problem.base_H_tool,
        dataset=dataset_info,
        options=options,
        extra_diagnostics=extra_diagnostics,
        files=files,
        cross_check=cross_check,
        verdict=verdict,
        frames=frames.as_dict(),
        time_offset=None if time_alignment is None else time_alignment.as_dict(),
        refined_camera=camera_record(result, cameras),
    )
    return ["result.json"] + files


def _calibrated_poses(result) -> dict:
    """The result's poses by name (metres), with the derived one: the camera's own pose, the inverse of the first."""
    poses = dict(result.poses)
    poses[result.derived_name] = invert(result.poses[result.unknown_names[0]])
    return poses


def _write_pose_files(folder: Path, poses: Mapping, exported: ExportPoses) -> list[str]:
    """One HALCON pose file per pose (type 0), named after it; an untrusted result's say so, as its exports do."""
    files = []
    for name, h in poses.items():
        write_halcon_pose_file(matrix_to_halcon_pose(h, 0), folder / f"{name}.dat", notes=exported.warning())
        files.append(f"{name}.dat")
    return files


def _report_links(poses: Mapping, exports: Sequence[str], cameras_written: Sequence) -> dict:
    """The report's links to the folder's other files, by what each holds."""
    links = {"the result: poses, covariance, history, per-image residuals": "result.json"}
    links.update({f"HALCON pose file of {n}": f"{n}.dat" for n in poses})
    links.update({f"for ROS 2, easy_handeye2, MoveIt, OpenCV (docs/exports.md): {f}": f for f in exports})
    links.update({f"the refined camera ({_CAMERA_WORDS[c.format]})": c.name for c in cameras_written})
    return links


def _drawn_report(folder: Path, result, problem, pages: Mapping) -> tuple[list[str], list[Diagnostic]]:
    """``(files, [])``: the report written (its files relative to ``folder``); ``([], [report-failed])`` when a
    figure raised: no report.html is left, the result and its other files are still written. A GraphcalError or an
    OSError (the disk) is raised: the folder is then not written (graphcal.io.folders)."""
    # Looked up when called, not when imported: a replaced write_report (a test's failing figure) is used.
    from graphcal import report as report_pages

    try:
        rep = report_pages.write_report(folder, result, problem, **pages)
    except (GraphcalError, OSError):
        raise
    except Exception as exc:  # noqa: BLE001 - a figure that fails must not cost the calibration's result
        for leftover in folder.glob("report.html*"):
            leftover.unlink()
        return [], [report_failed(exc)]
    return [p.relative_to(folder).as_posix() for p in rep.files], []


def report_failed(exc: Exception) -> Diagnostic:
    """'report-failed' (warning): the report raised ``exc``; the result and its other files are written."""
    return Diagnostic(
        "report-failed",
        "warning",
        "The report could not be drawn ({error}); the result and its other files are written. This is a graphcal "
        "bug: please report it with this message and the data set.",
        parameters={"error": f"{type(exc).__name__}: {exc}"[:300]},
    )


def report_images(dataset, used) -> list:
    """Per used image, what the report draws over: the copy the detection kept, else the image file."""
    kept = dataset.previews or [None] * len(dataset.image_names)
    return [kept[i] if kept[i] is not None else dataset.folder / dataset.image_names[i] for i in used]
