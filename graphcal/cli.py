"""The ``graphcal`` command: calibrate a data set, check it, run the demo, convert poses.

::

    graphcal calibrate DATASET [--out DIR] [--force] [--robust huber] [--pixel-sigma PX] [--hold base_H_cal.tz]
    graphcal check DATASET
    graphcal demo [--out DIR]
    graphcal convert POSE.dat | --halcon ... | --quaternion ... --translation ... [--invert] [--type N]
    graphcal export RESULT [--format ros2-static|ros2-launch|easy-handeye2|moveit|opencv|halcon|all] [--out DIR]

Every command takes ``--json`` (machine-readable output on stdout), ``--quiet`` and ``--debug`` (tracebacks).
Exit codes (docs/cli.md): 0 success; 1 the calibration failed or did not converge; 2 bad input or usage (a
missing or malformed file, an unknown unit, a wrong option); 3 an earlier result is in the way (``--force``);
4 ``check`` found problems; 5 an internal error (a bug: rerun with ``--debug`` and report it); 6 calibrated, but
the diagnostics found errors (the result is written and should not be trusted until they are fixed); 7 stdout or
stderr could not be written (a full disk: the other stream says which, and whether the results are written); 128 + the
signal when a signal stopped it (130 Ctrl-C, 129 SIGHUP, 143 SIGTERM); 141 stdout was closed (``| head``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from graphcal.app.flags import calibrate_options, named_out, refuse_guessed_holds, refuse_ignored_options
from graphcal.app.progress import ProgressBar, progress_bars
from graphcal.app.terminal import Out as _Out
from graphcal.app.terminal import note_results
from graphcal.app.verdict import EXIT_DIAGNOSED, EXIT_FAILED, EXIT_OK  # a calibration's verdicts (result.json)

__all__ = [
    "main",
    "command",
    "EXIT_OK",
    "EXIT_FAILED",
    "EXIT_INPUT",
    "EXIT_EXISTS",
    "EXIT_CHECK",
    "EXIT_INTERNAL",
    "EXIT_DIAGNOSED",
    "EXIT_STREAM",
]

EXIT_INPUT = 2  # bad input or usage
EXIT_EXISTS = 3  # an earlier result is in the way and --force was not given
EXIT_CHECK = 4  # `graphcal check` found problems
EXIT_INTERNAL = 5  # a bug
EXIT_STREAM = 7  # stdout or stderr could not be written (a full disk, /dev/full)
EXIT_HANGUP = 129  # SIGHUP: 128 + the signal, as for Ctrl-C
EXIT_INTERRUPTED = 130
EXIT_STDOUT_CLOSED = 141  # 128 + SIGPIPE: the reader of stdout went away (graphcal.app.interrupts)
EXIT_TERMINATED = 143  # SIGTERM

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the calibration failed or did not converge (results are still written when there is an estimate)",
    EXIT_INPUT: "bad input or usage: a missing, unreadable or malformed file, an unknown unit, a wrong option",
    EXIT_EXISTS: "the output folder holds an earlier result (use --force to replace it, or --out), or files graphcal "
    "did not write (named), or another graphcal run is writing it now",
    EXIT_CHECK: "`graphcal check` found problems (inconsistent poses, images without a plate, weak motion)",
    EXIT_INTERNAL: "internal error (a bug): rerun with --debug and report the traceback",
    EXIT_DIAGNOSED: "calibrated, but the diagnostics found errors (severity error: an image that does not belong "
    "to its robot pose, a gross mark, a model that does not fit by far): the results are written (result.json "
    "records the verdict) and should not be trusted until they are fixed",
    EXIT_STREAM: "stdout or stderr could not be written (a full disk, /dev/full): the message, on the other stream, "
    "names it and says whether the results folder was written",
    EXIT_HANGUP: "stopped by SIGHUP (the partial results folder is removed, as for Ctrl-C)",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
    EXIT_STDOUT_CLOSED: "stdout was closed before all output was written (e.g. `| head`); ends quietly",
    EXIT_TERMINATED: "stopped by SIGTERM (the partial results folder is removed, as for Ctrl-C)",
}


# ============================================================================================ shared steps
def _load(folder: str, out: _Out, quiet: bool, manifest: str | None = None, previews: bool = True, meanwhile=None):
    from graphcal.datasets import load_dataset
    from graphcal.errors import InputError

    path = Path(folder)
    if not path.exists():
        raise InputError(str(path), "no such data-set folder (or manifest file)")
    bar = ProgressBar("detecting", enabled=not quiet)
    try:
        dataset = load_dataset(path, manifest, progress=bar, previews=previews, meanwhile=meanwhile)
    finally:
        bar.close()
    n = len(dataset.observations)
    used = len(dataset.used_images())
    if dataset.is_pose_pairs:
        out.note(f"{dataset.name}: {dataset.setup} camera, {n} pose pairs (no images)")
        if dataset.time_alignment is not None:  # stream data: the pairs are interpolated at the estimated offset
            out.note(f"streams: {dataset.time_alignment.describe()}")
    else:
        out.note(f"{dataset.name}: {dataset.setup} camera, plate found in {used} of {n} images")
        if dataset.time_alignment is not None:  # an image stream: robot poses interpolated at the estimated offset
            out.note(f"image stream: {dataset.time_alignment.describe()}")
    by_reason: dict[str, list[str]] = {}
    for index, name, reason in dataset.failures:
        by_reason.setdefault(reason, []).append(str(name or index))
    for reason, names in by_reason.items():
        listed = ", ".join(names[:12]) + (f", ... ({len(names)} in all)" if len(names) > 12 else "")
        out.warn(f"{reason}: {listed}; left out (the other images keep their own robot poses)")
    return dataset


def _default_out(dataset_path: str) -> Path:
    name = Path(dataset_path).resolve()
    if name.is_file():
        name = name.parent
    return Path.cwd() / f"graphcal-{name.name}"


# ============================================================================================ calibrate
def _cmd_calibrate(args) -> int:
    from graphcal.app.preload import map_extension_libraries

    # gtsam's 39 MB library mapped in a thread while this one imports the job's modules and loads the data set
    mapping = map_extension_libraries("gtsam.gtsam")
    from graphcal.app.export import frame_options
    from graphcal.io.folders import check_results_folder

    out = _Out(args)
    options = calibrate_options(args)
    frames = frame_options(args)
    out_arg = args.out if args.out is not None else _default_out(args.dataset)
    target_dir = check_results_folder(out_arg, force=args.force, parameter="--out")  # refuse early, before detecting
    mapping.join()  # (done by now: a process whose only thread detects may fork, graphcal.datasets.detection_process)
    # the rest of the job's modules imported while a second thread detects the plate (graphcal.datasets.background)
    dataset = _load(args.dataset, out, args.quiet or out.json, args.manifest, not args.no_report, _calibrate_imports)
    refuse_guessed_holds(options.get("hold", {}), dataset)
    from graphcal.app.collection import resume

    resume()  # the modules are imported, the data set read: the collector runs again (graphcal.app.collection)
    refuse_ignored_options(options, dataset)
    from graphcal.app.calibrate import calibrate_dataset
    from graphcal.report.error_model import error_model_lines
    from graphcal.report.summary import CLI_OPTION_WORDS
    from graphcal.report.text import pose_lines, quality_lines

    with named_out():
        run = calibrate_dataset(
            dataset,
            target_dir,
            options=options,
            force=args.force,
            robot=None if args.no_check else args.robot,
            report=not args.no_report,
            stages=progress_bars(not (args.quiet or out.json), 9),
            cross_check=not args.no_cross_check,
            test_chain=not args.no_check,
            frames=frames,
        )
    note_results(run.out)  # (what the message says if stdout or stderr cannot be written from here on)
    result = run.result
    out.result(
        f"{run.dataset}: {result.setup} camera, {len(result.images)} {run.kind}, calibrated in {run.seconds:.2f} s"
    )
    for line in pose_lines(result):
        out.result(line)
    from graphcal.app.refined_camera import camera_lines  # imported by the job already

    for line in quality_lines(result) + error_model_lines(result, run.cross_check) + camera_lines(result):
        out.result(line)
    for line in run.notes[1:]:  # the first names the data set, as _load did
        out.result(line)
    for diagnostic, text in zip(run.diagnostics, run.texts):
        if diagnostic.code == "image-unusable":
            continue  # _load named them when the detection ended
        if diagnostic.severity == "info":
            out.note(f"note: {text}")
        elif diagnostic.severity == "error":
            out.error(text)
        else:
            out.warn(text)
    out.result(f"results in {run.out}: " + ", ".join(f for f in run.files if not f.startswith("figures/")))
    code = run.verdict.exit_code
    if code == EXIT_DIAGNOSED:
        n = len(run.verdict.errors)
        out.result(f"verdict: {run.verdict.meaning} ({n} error{'s' * (n != 1)} on stderr; exit code {code})")
    out.emit_json(
        {
            "command": "calibrate",
            "exit_code": code,
            "verdict": run.verdict.as_dict(run.problem.image_name, CLI_OPTION_WORDS),
            "dataset": run.dataset,
            "out": str(run.out),
            "files": list(run.files),
            "plain_warnings": list(run.texts),
            "diagnostics": [dict(d.as_dict(), text=t) for d, t in zip(run.diagnostics, run.texts)],
            "result": run.summary(),
        }
    )
    return code


def _calibrate_imports() -> None:
    """What ``graphcal calibrate`` imports after the detection (the calibration, its checks, the results and the
    lines it prints), imported while the detection runs in a second thread (:func:`_load`'s ``meanwhile``)."""
    from graphcal.app.calibrate import import_calibration

    import_calibration()
    import graphcal.report.error_model
    import graphcal.report.summary
    import graphcal.report.text  # noqa: F401


# ============================================================================================ check
#: Above this many images `check` lists the failed ones and counts the others (--json lists every one).
_CHECK_ROWS_SHOWN = 40


def _print_check_rows(out, rows) -> None:
    """The check's table of images: one row each for a small set; the failed ones and a count for a large one; one
    line for pose pairs (no marks, no PnP: nothing per pair to show)."""
    if rows and all(row.status == "pose" for row in rows):
        out.result(f"{len(rows)} pose pairs (measured target poses: no marks or plate-pose fit per pair to show)")
        return
    shown = rows if len(rows) <= _CHECK_ROWS_SHOWN else [row for row in rows if row.status == "failed"]
    out.result(f"{'#':>3}  {'image':<34} {'status':<10} {'marks':>6} {'PnP RMS [px]':>13}")
    for row in shown:
        marks = str(row.marks) if row.status == "marks" else ""
        rms = f"{row.pnp_rms_px:.3f}" if row.pnp_rms_px is not None else ""
        status = {"marks": "ok", "pose": "pose pair", "failed": "FAILED"}[row.status]
        line = f"{row.index:>3}  {row.name[-34:]:<34} {status:<10} {marks:>6} {rms:>13}"
        if row.status == "failed":
            line += f"   {row.reason}"
        out.result(line)
    if len(shown) < len(rows):
        out.result(f"     ... and {len(rows) - len(shown)} images with a plate found (--json lists every one)")


def _cmd_check(args) -> int:
    from graphcal.app import check_dataset
    from graphcal.errors import InputError

    out = _Out(args)
    for flag, value in (
        ("--rotation-tolerance", args.rotation_tolerance),
        ("--translation-tolerance", args.translation_tolerance),
    ):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise InputError(flag, f"must be a finite number >= 0, got {value}")
    dataset = _load(args.dataset, out, args.quiet or out.json, args.manifest, previews=False)  # (no report)
    check = check_dataset(
        dataset,
        rotation_tolerance=None if args.rotation_tolerance is None else math.radians(args.rotation_tolerance),
        translation_tolerance=None if args.translation_tolerance is None else args.translation_tolerance / 1000.0,
        robot=args.robot,
    )
    out.result(f"{check.dataset}: {check.setup} camera, {len(check.images)} {check.kind}, {len(check.usable)} usable")
    if dataset.camera is not None:
        out.result(
            f"camera: {type(dataset.camera).__name__} {dataset.camera.width} x {dataset.camera.height} px; "
            f"target: {getattr(dataset.target, 'name', dataset.target)}"
        )
    _print_check_rows(out, check.images)
    from graphcal.report.summary import CLI_OPTION_WORDS

    texts = [d.format(dataset.image_label, CLI_OPTION_WORDS) for d in check.diagnostics]
    for d, text in zip(check.diagnostics, texts):
        if d.code == "gross-mark":
            out.result(f"gross mark: {text}")
    _print_chain_test(out, check, dataset)
    pairs = [t for d, t in zip(check.diagnostics, texts) if d.code not in ("input-mistake", "gross-mark")]
    if pairs:
        out.result(
            "input checks (images that repeat a pose; robot poses against the plate poses, HALCON's "
            "check_hand_eye_calibration_input_poses):"
        )
        for w in pairs[:20]:
            out.result(f"  - {w}")
        if len(pairs) > 20:
            out.result(f"  ... and {len(pairs) - 20} more (--json lists them all)")
    else:
        out.result("input-pose check: every pair of robot poses moves as its pair of plate poses does; the motion is "
                   "varied enough")  # fmt: skip
    code = EXIT_OK if check.ok else EXIT_CHECK
    out.result("verdict: " + ("ready to calibrate" if check.ok else "problems found (see above)"))
    out.emit_json(
        {
            "command": "check",
            "exit_code": code,
            "dataset": check.dataset,
            "setup": check.setup,
            "images": [row.as_dict() for row in check.images],
            "input_pose_warnings": list(texts),
            "diagnostics": [dict(d.as_dict(), text=t) for d, t in zip(check.diagnostics, texts)],
            "problems": list(check.problem_texts(texts)),
            "chain_test": None if check.chain_test is None else check.chain_test.as_dict(),
            "time_offset": None if dataset.time_alignment is None else dataset.time_alignment.as_dict(),
        }
    )
    return code


def _print_chain_test(out: _Out, check, dataset) -> None:
    """The chain test's lines of ``graphcal check``: what it covers, and its finding (images by their names)."""
    chain = check.chain_test
    if chain is None:
        return
    from graphcal.report.summary import CLI_OPTION_WORDS

    out.result(check.CHAIN_TEST_WORDS + ":")
    out.result("  - " + chain.summary(lambda k: dataset.image_label(check.usable[k]), CLI_OPTION_WORDS))


# ============================================================================================ demo
def _cmd_demo(args) -> int:
    from graphcal.app import renderer_available, write_demo
    from graphcal.errors import InputError
    from graphcal.io.results import check_results_folder

    out = _Out(args)
    if args.images < 3:
        raise InputError("--images", f"must be >= 3, got {args.images}")
    if not (math.isfinite(args.noise) and 0 <= args.noise <= 50):
        raise InputError("--noise", f"must be a number of grey levels in 0..50, got {args.noise}")
    render = not args.no_render
    if render and not renderer_available():  # pragma: no cover - the plates package is part of graphcal
        render = False
        out.note("the renderer is not available: using synthetic marks")
    target_dir = check_results_folder(args.out, force=True, marker="demo.json", parameter="--out")
    with named_out():
        run = write_demo(
            target_dir,
            num_images=args.images,
            noise=args.noise,
            seed=args.seed,
            setups=("moving", "stationary") if args.setup == "both" else (args.setup,),
            render=render,
            report=not args.no_report,
            stages=progress_bars(not (args.quiet or out.json), 20),
            on_setup=lambda setup: _print_demo_setup(out, setup, target_dir / setup.setup),
        )
    note_results(run.out)
    code = EXIT_OK if run.converged else EXIT_FAILED
    out.line(f"demo written to {run.out} (open {run.out / 'index.html'}); it is rewritten on every run")
    out.emit_json({"command": "demo", "exit_code": code, "out": str(run.out), **run.summary()})
    return code


def _print_demo_setup(out: _Out, s, results: Path) -> None:
    """One setup of the demo (a graphcal.app.DemoSetup): the calibration, its errors, the HALCON facade."""
    from graphcal.report.text import pose_lines, quality_lines

    how = " (rendered, marks detected)" if s.rendered else " (synthetic marks)"
    out.line(f"== {s.label}: {s.used} of {s.num_images} images{how}, calibrated in {s.seconds:.2f} s")
    for line in pose_lines(s.result) + quality_lines(s.result):
        out.line(line)
    for name, (rot, trans) in s.errors.items():
        out.line(f"error of {name} against the truth: rotation {rot:.5f} deg, translation {1000 * trans:.4f} mm")
    for name in s.problem.unknown_names:
        d = s.facade[f"{name}_difference"]
        out.line(
            f"HALCON facade hand_eye_calibration(..., 'CountIterations', 15) vs calibrate(): {name} differs by "
            f"{d['rotation_deg']:.2g} deg, {1000 * d['translation']:.2g} mm"
        )
    out.line("NumErrors [m] = [" + ", ".join(f"{e:.3g}" for e in s.facade["NumErrors"]) + "]")
    out.line(f"results: {results}  (report.html)")
    out.line("")


# ============================================================================================ parser
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # noqa: D401
        raise UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


class UsageError(Exception):
    """A wrong command line (unknown option, bad value): exit code 2, the message in argparse's words."""


def _common(json_default=False) -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    g = common.add_argument_group("output")
    g.add_argument(
        "--json",
        action="store_true",
        default=argparse.SUPPRESS,
        help="machine-readable JSON on stdout (human text is not printed)",
    )
    g.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bar, no notes")
    g.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="print the traceback of an error")
    return common


def _add_calibration_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("calibration")
    g.add_argument("--robust", choices=("huber", "cauchy"), help="down-weight outlier marks with this robust loss")
    g.add_argument(
        "--robust-threshold",
        type=float,
        metavar="SIGMAS",
        help="the robust loss's constant in sigmas (default 1.345 Huber, 2.3849 Cauchy)",
    )
    g.add_argument(
        "--drop-outlier-images",
        action="store_true",
        help="leave out images most of whose marks are outliers, and calibrate again",
    )
    g.add_argument(
        "--pixel-sigma",
        type=float,
        metavar="PX",
        help="declared mark noise in pixels (the sigmas then use it; default: estimated from the residuals)",
    )
    g.add_argument(
        "--hold",
        action="append",
        metavar="POSE.PARAM[,...]",
        help="hold parameters at their start values, e.g. base_H_cal.tz (params tx ty tz rx ry rz of "
        "HALCON pose type 0); repeatable",
    )
    g.add_argument(
        "--pose-sigmas",
        type=float,
        nargs=2,
        metavar=("DEG", "MM"),
        help="rotation and translation sigma of measured target poses (pose-pair sets; default: estimated)",
    )
    g.add_argument(
        "--model",
        choices=("auto", "pixel-noise", "per-image", "intrinsics", "intrinsics+per-image", "robot-noise"),
        default="auto",
        help="the error model (default auto: the data choose; docs/quality.md, 'The error budget')",
    )
    g.add_argument("--optimizer", choices=("lm", "gauss-newton"), default="lm", help="default lm (Levenberg-Marquardt)")
    g.add_argument("--max-iterations", type=int, default=100, metavar="N", help="default 100")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser; ``only='calibrate'``: without the other commands' parsers, for a command line
    that starts with ``calibrate`` (it parses the same: the other commands' names are only looked at when the
    first word is one of them, and the main parser's usage names none of them)."""
    from graphcal._version import __version__
    from graphcal.app import export as export_app

    common = _common()
    epilog = "exit codes:\n" + "\n".join(f"  {code:<4} {text}" for code, text in EXIT_CODES.items())
    parser = _Parser(
        prog="graphcal",
        description="Robot hand-eye calibration as a factor graph (gtsam), with HALCON's conventions.",
        epilog=epilog + "\n\nmore: docs/cli.md",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"graphcal {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser(
        "calibrate",
        parents=[common],
        help="detect, calibrate, write results and a report",
        description="Detect the plate in every image of DATASET, calibrate, print both poses with "
        "their sigmas, and write result.json, HALCON pose files and report.html.",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "dataset", metavar="DATASET", help="data-set folder (graphcal.yaml or a recognised layout) or manifest file"
    )
    p.add_argument("--manifest", metavar="FILE", help="a manifest to apply to DATASET (its paths start there)")
    p.add_argument("--out", metavar="DIR", help="results folder (default: ./graphcal-<data-set folder name>)")
    p.add_argument("--force", action="store_true", help="replace an earlier result in the results folder")
    p.add_argument("--no-report", action="store_true", help="write result.json and the pose files only")
    p.add_argument(
        "--no-check", action="store_true", help="skip the input-pose check and the chain test of the usual mistakes"
    )
    p.add_argument(
        "--no-cross-check",
        action="store_true",
        help="skip the leave-one-image-out cross-check of the error bars (run by default up to 50 images)",
    )
    p.add_argument(
        "--robot",
        choices=("articulated", "scara"),
        default="articulated",
        help="kind of robot, for the input-pose check",
    )
    _add_calibration_options(p)
    export_app.add_frame_options(p)
    p.set_defaults(func=_cmd_calibrate)
    if only == "calibrate":  # (the other parsers and their modules cost some milliseconds: calibrate needs none)
        return parser

    p = sub.add_parser(
        "check",
        parents=[common],
        help="input-pose check and detection report (no calibration)",
        description="Detect the plate in every image and check the robot poses against the plate "
        "poses (HALCON's check_hand_eye_calibration_input_poses). Exit code 4 when problems are found.",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("dataset", metavar="DATASET")
    p.add_argument("--manifest", metavar="FILE", help="a manifest to apply to DATASET (its paths start there)")
    p.add_argument("--robot", choices=("articulated", "scara"), default="articulated")
    p.add_argument(
        "--rotation-tolerance",
        type=float,
        default=None,
        metavar="DEG",
        help="expected rotation accuracy of the poses, degrees, as HALCON's RotationTolerance (its typical call: "
        "2.86 = 0.05 rad); default: the noise the data show",
    )
    p.add_argument(
        "--translation-tolerance",
        type=float,
        default=None,
        metavar="MM",
        help="expected translation accuracy of the poses, mm, as HALCON's TranslationTolerance (typical: 5); "
        "default: the noise the data show",
    )
    p.set_defaults(func=_cmd_check)

    _add_demo_parser(sub, common, epilog)
    from graphcal.app import convert_command

    convert_command.add_parser(sub, common, epilog)
    export_app.add_parser(sub, common, epilog)
    from graphcal.app import plan as plan_command  # (issue 16: graphcal plan)

    plan_command.add_parser(sub, common, epilog)
    return parser


def _add_demo_parser(sub, common: argparse.ArgumentParser, epilog: str) -> None:
    p = sub.add_parser(
        "demo",
        parents=[common],
        help="the embedded synthetic default, with rendered images",
        description="Synthesise both setups (rendered images of a HALCON 7x7 plate), detect, "
        "calibrate, compare with the truth; write the data sets, results and reports to ./graphcal-demo "
        "(rewritten on every run).",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--out", metavar="DIR", default="graphcal-demo", help="output folder (default ./graphcal-demo, rewritten)"
    )
    p.add_argument("--images", type=int, default=12, metavar="N", help="robot poses per setup (default 12)")
    p.add_argument(
        "--noise",
        type=float,
        default=2.0,
        metavar="GREY",
        help="image noise, grey levels (default 2; without rendering: mark noise 0.2 px)",
    )
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--setup", choices=("moving", "stationary", "both"), default="both")
    p.add_argument("--no-render", action="store_true", help="use synthetic marks instead of rendered images (fast)")
    p.add_argument("--no-report", action="store_true", help="no report")
    p.set_defaults(func=_cmd_demo)


# ============================================================================================ main
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (see :data:`EXIT_CODES`)."""
    from graphcal.app.interrupts import Interrupted, exit_code, handle_signals, interruption_behind, stdout_closed

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    want_json = "--json" in argv
    parser = build_parser(only="calibrate" if argv[:1] == ["calibrate"] else None)

    def fail(code: int, message: str, exc: BaseException | None = None) -> int:
        message = _one_line(message)
        record = {"exit_code": code, "error": message}
        if exc is not None:  # the kind of error, for scripts: InputError, FileFormatError, ...
            record["error_type"] = type(exc).__name__
        lines = [(sys.stderr, f"graphcal: error: {message}")] + (
            [(sys.stdout, json.dumps(record))] if want_json else []
        )
        for stream, line in lines:
            try:
                print(line, file=stream, flush=True)
            except BrokenPipeError:
                stdout_closed()
            except OSError:  # that stream cannot be written either (a full disk): the exit code says it
                pass
        return code

    try:
        args = parser.parse_args(argv)
    except UsageError as exc:
        return fail(EXIT_INPUT, str(exc).removeprefix("graphcal: ").removeprefix("graphcal "), exc)
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    for key in ("json", "quiet", "debug"):
        if not hasattr(args, key):
            setattr(args, key, False)
    if getattr(args, "func", None) is None:
        return fail(
            EXIT_INPUT, "a command is required: calibrate, check, demo, convert, export or plan (see graphcal --help)"
        )
    from graphcal.errors import DegenerateMotionError, GraphcalError, InputError, NotConvergedError, ProjectionError
    from graphcal.io.atomic import OutputExistsError

    if args.func is not _cmd_calibrate:  # (calibrate starts the collector again once its data set is loaded)
        from graphcal.app.collection import resume

        resume()
    from graphcal.app.terminal import StreamWriteError, guarded_streams, say_stream_failed

    try:
        try:
            with guarded_streams(), handle_signals():  # SIGTERM and SIGHUP as Ctrl-C: the partial results go
                return int(args.func(args))
        except StreamWriteError as exc:  # raised inside; the message after the streams are restored
            if debug:
                import traceback

                traceback.print_exc()
            say_stream_failed(exc, want_json, EXIT_STREAM)
            return EXIT_STREAM
    except KeyboardInterrupt as exc:
        print("", file=sys.stderr)
        return fail(exit_code(exc), f"stopped by {exc.signame}" if isinstance(exc, Interrupted) else "interrupted")
    except BrokenPipeError:  # stdout closed (`graphcal ... | head`): end quietly
        stdout_closed()
        return EXIT_STDOUT_CLOSED
    except Exception as exc:  # noqa: BLE001 - the one place that turns errors into exit codes
        stopped = interruption_behind(exc)
        if stopped is not None:  # a signal inside an extension's import: that import's error, the signal's exit
            print("", file=sys.stderr)
            return fail(exit_code(stopped), f"stopped by {stopped.signame}" if isinstance(stopped, Interrupted)
                        else "interrupted")  # fmt: skip
        if debug:
            import traceback  # (only here: linecache and tokenize cost a few ms at every start)

            traceback.print_exc()
        if isinstance(exc, OutputExistsError):
            return fail(EXIT_EXISTS, str(exc), exc)
        if isinstance(exc, (NotConvergedError, DegenerateMotionError, ProjectionError)):
            return fail(EXIT_FAILED, f"calibration failed: {exc}", exc)
        if isinstance(exc, InputError):
            return fail(EXIT_INPUT, str(exc), exc)
        if isinstance(exc, GraphcalError):
            return fail(EXIT_FAILED, str(exc), exc)
        if isinstance(exc, OSError):
            where = exc.filename or ""
            return fail(EXIT_INPUT, f"{where}: {exc.strerror or exc}" if where else str(exc), exc)
        hint = "" if debug else " (rerun with --debug for the traceback, and please report it)"
        return fail(EXIT_INTERNAL, f"internal error: {type(exc).__name__}: {exc}{hint}", exc)


def command() -> None:
    """The ``graphcal`` program (``python -m graphcal``, the ``graphcal`` script): :func:`main` on ``sys.argv``, then
    the process ends with its exit code without tearing the interpreter down (:mod:`graphcal.app.exiting`)."""
    from graphcal.app import collection
    from graphcal.app.process_settings import configure_process

    try:
        configure_process()  # one BLAS thread, the detection in a child process (before numpy is imported)
        collection.pause()  # until calibrate has its modules and data set, or another command starts (collection.py)
        code = main()
    except KeyboardInterrupt:  # a Ctrl-C before main() handles its own (the parser being built): no traceback
        print("\ngraphcal: error: interrupted", file=sys.stderr, flush=True)
        code = EXIT_INTERRUPTED
    from graphcal.app.exiting import end_process

    end_process(code)


if __name__ == "__main__":  # pragma: no cover
    command()
