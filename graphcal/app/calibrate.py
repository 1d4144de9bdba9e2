"""The job behind ``graphcal calibrate``: calibrate a loaded data set and write its results folder."""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from graphcal.app.common import (
    Stages,
    chain_test,
    finite_or_none,
    input_pose_check,
    plain_options,
    repeat_check,
    run_calibration,
    run_cross_check,
    silent,
)
from graphcal.app.outputs import report_images, write_results
from graphcal.app.refined_camera import camera_file_diagnostic, camera_summary
from graphcal.app.verdict import run_verdict
from graphcal.diagnostics import Diagnostic
from graphcal.errors import DegenerateMotionError, InputMistakeError, NamedPosesError

__all__ = ["CalibrationRun", "calibrate_dataset", "import_calibration"]


@dataclass(frozen=True)
class CalibrationRun:
    """What :func:`calibrate_dataset` computed and wrote.

    Attributes
    ----------
    dataset : str
        The data set's name.
    kind : {'images', 'pose pairs'}
        What the data set pairs with its robot poses.
    result : graphcal.Result
    problem : graphcal.HandEyeProblem
        The problem calibrated: the data set's usable images.
    image_names : tuple of str
        Per problem image, the data-set image it is.
    seconds : float
        How long the calibration took (without detection and writing).
    out : pathlib.Path
        The results folder.
    files : tuple of str
        The files written, relative to ``out``.
    check : tuple of Diagnostic
        The images that repeat a pose (always) and the input-pose check's (not when ``robot`` is None), in problem
        image numbers.
    diagnostics : tuple of Diagnostic
        What the run found (:func:`graphcal.report.summary.run_diagnostics`), the data-set images left out
        ('image-unusable') included.
    texts : tuple of str
        The diagnostics as the command line words them: images by their names, options by their flags.
    notes : tuple of str
        What the report says under its title: the data set and how many images were used, then the errors
        against the data set's reference.
    reference_errors : dict
        Per reference pose name, (rotation deg, translation m) of the calibrated pose against it.
    dataset_info : dict
        What result.json records about the data set.
    cross_check : graphcal.validation.CrossCheck or None
        The leave-one-image-out cross-check of the error model (or why it did not run).
    verdict : graphcal.app.verdict.Verdict
        Whether the result can be trusted, and the exit code that says so (result.json records it).
    time_alignment : graphcal.streams.TimeAlignment or None
        Stream data: the clocks' offset and the samples used (result.json's ``time_offset``).
    """

    dataset: str
    kind: str
    result: Any
    problem: Any
    image_names: tuple
    seconds: float
    out: Path
    files: tuple
    check: tuple = ()
    diagnostics: tuple = ()
    texts: tuple = ()
    notes: tuple = ()
    reference_errors: dict = field(default_factory=dict)
    dataset_info: dict = field(default_factory=dict)
    cross_check: Any = None
    verdict: Any = None
    time_alignment: Any = None

    @property
    def warnings(self) -> tuple:
        """The diagnostics' messages in the library's words (image numbers, keyword arguments)."""
        return tuple(d.message for d in self.diagnostics)

    @property
    def converged(self) -> bool:
        """The verdict: the optimiser met its stop criterion."""
        return bool(self.result.converged)

    def summary(self) -> dict:
        """The result's entry of ``graphcal calibrate --json`` (JSON values; metres, and degrees in ``_deg`` keys).

        The setup, the verdict, the RMS values, both poses (every form of :func:`graphcal.io.results.pose_record`
        with their HALCON parameters and sigmas, m and deg, and ``readable_sigmas``, mm and deg:
        :meth:`graphcal.readable_sigmas.ReadableSigmas.as_dict`), the camera's own pose, the images used and
        dropped, the warnings, the errors against the data set's reference and the refined camera
        (:func:`graphcal.app.refined_camera.camera_summary`; None when the camera was held).
        """
        from graphcal.io.results import pose_record
        from graphcal.pose import invert
        from graphcal.report import pose_table

        result = self.result
        x_name = result.unknown_names[0]
        derived = result.derived_name
        poses = {}
        for row in pose_table(result):
            rec = pose_record(row["name"], result.poses[row["name"]], row["type"])
            rec["parameters"] = row["values"]
            rec["sigmas"] = row["sigmas"]
            rec["parameter_units"] = ["m", "m", "m", "deg", "deg", "deg"]
            rec["readable_sigmas"] = row["readable"].as_dict()
            poses[row["name"]] = rec
        ep = result.error_pose
        summary = {
            "setup": result.setup,
            "converged": bool(result.converged),
            "iterations": int(result.iterations),
            "stop_reason": result.stop_reason,
            "rms_pixels": finite_or_none(result.rms_pixels),
            "rms_metres": finite_or_none(result.rms_metres),
            "error_pose": None
            if ep is None
            else {
                "rms_translation": ep.rms_translation,
                "rms_rotation_deg": ep.rms_rotation_deg,
                "max_translation": ep.max_translation,
                "max_rotation_deg": ep.max_rotation_deg,
            },
            "poses": poses,
            "derived": {derived: pose_record(derived, invert(result.poses[x_name]))},
            "images_used": list(result.images),
            "dropped_images": list(result.dropped_images),
            "warnings": list(result.warnings),
            "diagnostics": [_record(d, self.problem) for d in result.diagnostics],
            "model": result.model,
            "error_budget": None if result.error_budget is None else result.error_budget.as_dict(),
            "cross_check": None if self.cross_check is None else self.cross_check.as_dict(),
        }
        summary["reference_errors"] = self.dataset_info["reference_errors"]
        summary["time_offset"] = None if self.time_alignment is None else self.time_alignment.as_dict()
        summary["refined_camera"] = camera_summary(result, self.files)
        return summary


def _record(diagnostic, problem) -> dict:
    """A diagnostic as ``--json`` writes it: its record, and ``text`` as the command prints it."""
    from graphcal.report.summary import CLI_OPTION_WORDS

    return dict(diagnostic.as_dict(), text=diagnostic.format(problem.image_name, CLI_OPTION_WORDS))


def _chain_test(dataset, used, problem):
    """The chain test of the problem's images (PnP plate poses, or the measured ones): the mistake it names (the
    readings that cannot be named are not fitted)."""
    from graphcal.corner_order import plate_turns
    from graphcal.initialize import plate_poses

    return chain_test(dataset, used, plate_poses(problem), plate_turns(problem), named_only=True)


def _named_poses(dataset, problem, check):
    """The chain test of the robot poses the input-pose check names, left out together
    (:func:`graphcal.bad_poses.check_named_poses`): its Diagnosis when the chain of the other images singles them
    out (two swapped poses, which leaving one out cannot), else None."""
    named = [i for d in check if d.code == "input-pose-image" for i in d.images]
    if not named:
        return None
    from graphcal.bad_poses import check_named_poses
    from graphcal.initialize import plate_poses

    found = check_named_poses(dataset.setup, problem.base_H_tool, plate_poses(problem), named)
    return found if found is not None and found.named else None


def _unnamed_poses(named_poses, result, diagnostics) -> list:
    """The named poses' error (``input-mistake``) when no error of the run names them already: a result that leans
    on them does not exit 0 (as one bad pose, which the chain test names, does not)."""
    if named_poses is None or set(named_poses.cause.images) <= set(result.dropped_images):
        return []  # (the calibration left them out itself: --drop-outlier-images)
    already = {i for d in diagnostics if d.severity == "error" for i in d.images}
    return [] if set(named_poses.cause.images) <= already else [named_poses.diagnostic()]


# The input-pose check's findings that name robot poses not belonging to their images, or most poses.
_BAD_POSES = ("input-pose-image", "input-poses-disagree")
# The chain test's mistakes of one image: the others still calibrate.
_ONE_IMAGE = ("bad-pose", "reversed-corners")


def _poses_named(exc, check, problem) -> InputMistakeError | None:
    """A calibration that found no start values, with robot poses the input-pose check names (what `graphcal check`
    says of the same data): the error naming them (exit 2), None when it names none."""
    found = [d for d in check if d.code in _BAD_POSES]
    if not found:
        return None
    from graphcal.report.summary import CLI_OPTION_WORDS

    words = " ".join(d.format(problem.image_name, CLI_OPTION_WORDS) for d in found)
    names = ", ".join(problem.image_name(i) for i in sorted({i for d in found for i in d.images}))
    return InputMistakeError(
        "robot_poses.files",
        f"the robot poses of {names} disagree with what the camera saw (the input-pose check, as graphcal check "
        f"says): {words} Fix those robot poses (or leave their images out) and calibrate again. (The calibration "
        f"found no start values: {getattr(exc, 'no_start', exc)}.)",
        "bad-pose" if all(d.code == "input-pose-image" for d in found) else "poses-disagree",
    )


def _calibrated(dataset, problem, used, options: dict, diagnosis):
    """``(result, problem, alignment)``: the calibration of ``problem``; a mistake the library names in its own words
    (base_H_tool arrays) said in the manifest's; an image stream's offset fitted on the marks (its problem then has
    the robot poses at that offset)."""
    from graphcal.report.summary import CLI_OPTION_WORDS

    try:
        result = run_calibration(problem, options, start=dataset.start)
    except InputMistakeError:
        diagnosis = diagnosis or _chain_test(dataset, used, problem)
        if diagnosis.named:
            raise diagnosis.error(problem.image_name, CLI_OPTION_WORDS) from None
        raise
    # (the chain test of the problem as given, before a stream's offset changes its robot poses)
    mistake_of = (lambda: diagnosis) if diagnosis is not None else (lambda p=problem: _chain_test(dataset, used, p))
    alignment = getattr(dataset, "time_alignment", None)
    if alignment is not None and not dataset.is_pose_pairs:  # an image stream: the offset on the marks, its sigma
        from graphcal.streams.image_pairs import fit_offset_on_marks

        same = {**options, "model": result.model}
        fit = fit_offset_on_marks(
            result,
            problem,
            alignment,
            lambda p, s: run_calibration(p, same, start=s),
            final=lambda p, s: run_calibration(p, options, start=s),
        )
        result, problem, alignment = fit.result, fit.problem, fit.alignment
    return _mistake_in_manifest_words(result, mistake_of), problem, alignment


def _mistake_in_manifest_words(result, mistake_of):
    """The result with the library's ``input-mistake`` finding (in the Python arguments' words: ``base_H_tool``,
    ``points_cal``) said in the manifest's: the data set's chain test (``mistake_of()``, run only when there is
    such a finding) where it names the same mistake in the same images; the library's stands where it does not."""
    if not any(d.code == "input-mistake" for d in result.diagnostics):
        return result
    diagnosis = mistake_of()
    ours = diagnosis.diagnostic() if diagnosis.named else None

    def same(d) -> bool:
        return (ours is not None and d.code == "input-mistake" and d.images == ours.images
                and d.parameters.get("mistake") == ours.parameters["mistake"])  # fmt: skip

    return replace(result, diagnostics=tuple(ours if same(d) else d for d in result.diagnostics))


def _calibrated_or_refused(dataset, problem, used, options: dict, before):
    """``(result, problem, alignment, seconds)``: :func:`_calibrated` and its time (s), or, when no start values fit,
    the refusal naming the robot poses the checks before it (``before``: :func:`_checks_before`'s) name: the chain
    of the others singles them out, or the input-pose check names them, as `graphcal check` does (exit 2); else the
    calibration's own error."""
    from graphcal.report.summary import CLI_OPTION_WORDS

    diagnosis, check, named_poses = before
    t0 = time.perf_counter()
    try:
        return (*_calibrated(dataset, problem, used, options, diagnosis), time.perf_counter() - t0)
    except (DegenerateMotionError, NamedPosesError) as exc:
        if named_poses is not None:
            raise named_poses.error(problem.image_name, CLI_OPTION_WORDS) from None
        raise _poses_named(exc, check, problem) or exc from None


def _dataset_info(dataset, used, ref: Mapping) -> dict:
    """What result.json records about the data set: its name, folder, images, those used, the failed detections,
    the errors against its reference (deg, m)."""
    return {
        "name": dataset.name,
        "folder": str(dataset.folder),
        "images": list(dataset.image_names),
        "used_images": used,
        "failures": [list(f) for f in dataset.failures],
        "reference_errors": {k: {"rotation_deg": r, "translation": t} for k, (r, t) in ref.items()},
    }


def _notes(dataset, used, kind: str, result, alignment, ref: Mapping) -> list[str]:
    """The notes under the result: the data set's use, the streams' alignment and covariance, the references."""
    notes = [f"Data set: {dataset.folder} ({len(used)} of {len(dataset.observations)} {kind} used)."]
    if alignment is not None:  # stream data: the pairs are the camera samples with interpolated robot poses
        notes.append(f"Streams: {alignment.describe()}.")
        # (An image stream's offset sigma is in its covariance already: fit_offset_on_marks.)
        if dataset.is_pose_pairs and result.covariance.scale == "time-correlated":
            notes.append(f"Streams: {alignment.describe_covariance()}.")
        elif dataset.is_pose_pairs:  # held parameters: the joint fit of the streams holds none, it does not apply
            notes.append("Streams: with parameters held, the sigmas assume independent samples and are too small.")
    manifest = dataset.manifest if isinstance(dataset.manifest, dict) else {}
    source = (manifest.get("reference") or {}).get("source")
    for name, (rot, trans) in ref.items():
        notes.append(
            f"Against the data set's reference {name} ({source or 'a published result, not the truth'}): "
            f"{rot:.3g} deg, {1000 * trans:.3g} mm."
        )
    return notes


def _checks_before(dataset, problem, used, robot, test_chain: bool):
    """What is checked before the calibration: ``(diagnosis, check, named_poses)``, the chain test's diagnosis (None
    when not run; a named mistake other than one bad pose is raised), the input check's findings (repeated images,
    the input-pose check; a stream's in its words) and the robot poses that check names (two swapped poses, which
    the chain test's leave-one-out cannot single out), None when it names none or the chain test named a mistake."""
    from graphcal.report.summary import CLI_OPTION_WORDS

    diagnosis = None
    if test_chain and not (problem.camera is not None and problem.camera.is_telecentric):
        diagnosis = _chain_test(dataset, used, problem)
        # One bad pose (or one image's reversed corners) leaves the others to calibrate: the calibration names it
        # (an error-severity diagnostic), or drops it (--drop-outlier-images).
        if diagnosis.named and diagnosis.cause.mistake not in _ONE_IMAGE:
            raise diagnosis.error(problem.image_name, CLI_OPTION_WORDS)
    check = repeat_check(dataset, used) + (input_pose_check(problem, robot) if robot is not None else [])
    named_poses = _named_poses(dataset, problem, check) if diagnosis is not None and not diagnosis.named else None
    if getattr(dataset, "time_alignment", None) is not None:  # camera samples, not images: in their words
        from graphcal.streams.findings import stream_findings

        check = stream_findings(check, len(used))
    return diagnosis, check, named_poses


def _stream_covariance(dataset, problem, result, alignment):
    """``(result, blocks)``: pose-pair streams' errors are correlated in time: the result with the stream
    covariance and the offset's sigma, and the blocks of samples its cross-check leaves out together (None:
    leave single images out)."""
    if alignment is None or not dataset.is_pose_pairs:
        return result, None
    from graphcal.streams.uncertainty import sample_blocks, with_stream_covariance

    result = with_stream_covariance(result, alignment)
    # The blocks number the alignment's samples: they are the problem's pairs, one each, in time order.
    if alignment.covariance.samples == problem.num_images:
        return result, sample_blocks(alignment.covariance)
    return result, None


def _run_findings(dataset, manifest, problem, result, check, checked, named_poses):
    """``(diagnostics, extra, verdict)``: every finding of the run (the result's, the check's, the failures', the
    cross-check's, the named poses', the camera file's), those result.json lists beside the result's own (the
    check's in problem numbers, the failures in data-set numbers, the run's own errors), and the verdict."""
    from graphcal.report.summary import RUN_FINDINGS, as_input_check, failure_diagnostics, run_diagnostics

    extra = [as_input_check(d) for d in check]
    extra += failure_diagnostics(dataset.failures)
    diagnostics = run_diagnostics(result, failures=dataset.failures, check=check, cross_check=checked)
    unnamed = _unnamed_poses(named_poses, result, diagnostics)
    diagnostics += unnamed
    # ... and the run's own findings (not-converged, bad-robot-pose, ...): result.json lists every error it has.
    extra += [d for d in diagnostics if d.code in RUN_FINDINGS] + unnamed
    verdict = run_verdict(result.converged, diagnostics)
    camera_file = camera_file_diagnostic(result, manifest, problem.camera)
    if camera_file is not None:  # the poses hold with the refined camera, not with the camera file
        diagnostics.append(camera_file)  # (a warning: the verdict above is the same with it)
        extra.append(camera_file)
    return diagnostics, extra, verdict


def calibrate_dataset(
    dataset,
    out: Any,
    *,
    options: Mapping[str, Any] | None = None,
    force: bool = False,
    robot: str | None = "articulated",
    report: bool = True,
    stages: Stages = silent,
    cross_check: bool = True,
    test_chain: bool = True,
    frames: Mapping[str, str] | None = None,
) -> CalibrationRun:
    """Calibrate a data set and write its results folder (pose files, report, result.json), all or nothing.

    Parameters
    ----------
    dataset : graphcal.datasets.Dataset
        A loaded data set (:func:`graphcal.datasets.load_dataset`).
    out : str or os.PathLike
        The results folder (:func:`graphcal.io.results.results_folder`: written completely or not at all).
    options : dict, optional
        Keyword arguments of :func:`graphcal.calibrate` (metres, radians).
    force : bool
        Replace an earlier result in ``out``.
    robot : {'articulated', 'scara'} or None
        The kind of robot for the input-pose check; None: no input-pose check (the repeated poses are looked for
        anyway).
    report : bool
        Write the report.
    stages : callable, optional
        Progress of the ``'report'`` stage (:data:`graphcal.app.common.Stages`).
    cross_check : bool
        Run the leave-one-image-out cross-check of the error model (up to
        :data:`graphcal.validation.CROSS_CHECK_LIMIT` images; each image costs a calibration).
    test_chain : bool
        Try the usual input mistakes against the plate poses first (:func:`graphcal.app.common.chain_test`, what
        ``graphcal check`` runs) and refuse to calibrate when one explains the data; one bad pose is left to the
        calibration, which names it in its diagnostics (:func:`graphcal.calibrate`).
    frames : dict, optional
        tf frame names of the exports (``base``, ``tool``, ``camera``, ``target``) over the manifest's ``frames:``
        (:func:`graphcal.io.frame_names.frame_names`); recorded in result.json.

    Raises
    ------
    OutputExistsError
        ``out`` holds an earlier result and ``force`` is False, or other files.
    InputMistakeError
        The chain test names a mistake (other than one bad pose): the key to change and how well the chain closes
        with it changed.
    """
    from graphcal.datasets import reference_errors
    from graphcal.io.frame_names import frame_names
    from graphcal.io.results import results_folder
    from graphcal.report.summary import CLI_OPTION_WORDS

    options = dict(options or {})
    manifest = dataset.manifest if isinstance(dataset.manifest, dict) else {}
    names = frame_names(manifest.get("frames"), frames)  # checked before the work, as the output folder is
    target_dir = Path(out).absolute()
    problem = dataset.problem()
    used = dataset.used_images()
    image_names = list(problem.image_names)
    before = _checks_before(dataset, problem, used, robot, test_chain)
    _, check, named_poses = before
    result, problem, alignment, seconds = _calibrated_or_refused(dataset, problem, used, options, before)
    check = [_after_dropping(d, result.dropped_images) for d in check]
    result, blocks = _stream_covariance(dataset, problem, result, alignment)
    checked = run_cross_check(problem, result, options, dataset.start, cross_check, blocks)
    image_files = None if dataset.is_pose_pairs else report_images(dataset, used)
    ref = reference_errors(result.poses, dataset.reference)
    kind = "pose pairs" if dataset.is_pose_pairs else "images"
    notes = _notes(dataset, used, kind, result, alignment, ref)
    info = _dataset_info(dataset, used, ref)
    diagnostics, extra, verdict = _run_findings(dataset, manifest, problem, result, check, checked, named_poses)
    report_failures: list = []
    with stages("report") as progress, results_folder(target_dir, force=force) as tmp:
        files = write_results(
            tmp,
            result,
            problem,
            image_names=image_names,
            image_files=image_files,
            target=dataset.target,
            dataset_info=info,
            options=plain_options(options),
            extra_diagnostics=extra,
            failures=dataset.failures,
            check=check,
            title=f"graphcal: {dataset.name}",
            notes=notes,
            report=report,
            progress=progress,
            cross_check=checked,
            verdict=verdict.as_dict(problem.image_name, CLI_OPTION_WORDS),
            frames=names,
            time_alignment=alignment,
            report_failures=report_failures,
        )
    diagnostics += report_failures
    texts = [d.format(problem.image_name, CLI_OPTION_WORDS) for d in diagnostics]
    return CalibrationRun(
        dataset=dataset.name,
        kind=kind,
        result=result,
        problem=problem,
        image_names=tuple(image_names),
        seconds=seconds,
        out=target_dir,
        files=tuple(files),
        check=tuple(check),
        diagnostics=tuple(diagnostics),
        texts=tuple(texts),
        notes=tuple(notes),
        reference_errors=ref,
        dataset_info=info,
        cross_check=checked,
        verdict=verdict,
        time_alignment=alignment,
    )


def import_calibration() -> None:
    """Import the modules :func:`calibrate_dataset` uses (gtsam, the calibration, the checks): the command line does
    it while a second thread detects the plate (:func:`graphcal.datasets.load_dataset`'s ``meanwhile``)."""
    import graphcal.calibration
    import graphcal.datasets.readings
    import graphcal.initialize
    import graphcal.input_check
    import graphcal.io.frame_names
    import graphcal.io.results
    import graphcal.mistakes
    import graphcal.repeats
    import graphcal.report.summary
    import graphcal.validation  # noqa: F401


def _after_dropping(found: Diagnostic, dropped) -> Diagnostic:
    """A copied picture that the calibration left out (``--drop-outlier-images``, problem numbers in ``dropped``)
    no longer makes the result untrusted: the finding stays, as a warning, when at most one image of each of its
    groups was used."""
    if found.code != "repeated-images" or found.severity != "error" or not dropped:
        return found
    groups = found.parameters.get("groups", [])
    if all(sum(1 for i in g if i not in set(dropped)) <= 1 for g in groups):
        return replace(found, severity="warning")
    return found
