"""``graphcal export RESULT``: a result's poses as files for ROS 2, easy_handeye2, MoveIt, OpenCV and HALCON.

RESULT is a result.json or the results folder holding it. The files are those ``graphcal calibrate`` writes beside
result.json (:mod:`graphcal.io.exports`), written again with other frame names or into another folder. An existing
file is replaced only with ``--force``. A result whose verdict is not 'calibrated' (it did not converge, or its
diagnostics found errors) is not exported unless ``--allow-untrusted`` is given; the exit code is then still the
verdict's (1 or 6), so that a script never takes such files for a good calibration. docs/exports.md.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

__all__ = ["add_parser", "run", "add_frame_options", "frame_options", "FRAME_OPTIONS"]

#: The frame options, by frame key (also taken by ``graphcal calibrate``).
FRAME_OPTIONS = {
    "base": "--base-frame",
    "tool": "--tool-frame",
    "camera": "--camera-frame",
    "target": "--target-frame",
}
_FORMAT_CHOICES = ("ros2-static", "ros2-launch", "easy-handeye2", "moveit", "opencv", "halcon", "all")


def add_frame_options(p: argparse.ArgumentParser) -> None:
    """The tf frame names of the exports: ``--base-frame``, ``--tool-frame``, ``--camera-frame``, ``--target-frame``."""
    g = p.add_argument_group("tf frame names of the exports (docs/exports.md)")
    g.add_argument("--base-frame", metavar="NAME", help="robot base frame (default base_link)")
    g.add_argument("--tool-frame", metavar="NAME", help="tool / flange frame (default tool0)")
    g.add_argument("--camera-frame", metavar="NAME", help="camera frame (default camera_optical_frame)")
    g.add_argument("--target-frame", metavar="NAME", help="calibration plate frame (default calibration_target)")


def frame_options(args) -> dict:
    """The frame names given on the command line, by frame key, each checked (errors name the option)."""
    from graphcal.io.frame_names import check_frame_name

    given = {}
    for key, flag in FRAME_OPTIONS.items():
        value = getattr(args, flag.removeprefix("--").replace("-", "_"), None)
        if value is not None:
            given[key] = check_frame_name(value, flag)
    return given


def add_parser(sub, common: argparse.ArgumentParser, epilog: str) -> None:
    p = sub.add_parser(
        "export",
        parents=[common],
        help="a result as files for ROS 2, easy_handeye2, MoveIt, OpenCV, HALCON",
        description="Write the calibrated camera pose of RESULT (a result.json, or the results folder holding it) "
        "as a ROS 2 static_transform_publisher command, a ROS 2 launch file, an easy_handeye2 calibration, a "
        "MoveIt Calibration launch file, an OpenCV FileStorage YAML and HALCON pose files (docs/exports.md).",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("result", metavar="RESULT", help="a result.json, or a results folder holding one")
    p.add_argument(
        "--format",
        action="append",
        choices=_FORMAT_CHOICES,
        metavar="FORMAT",
        help=f"what to write ({', '.join(_FORMAT_CHOICES)}); repeatable; default all",
    )
    p.add_argument("--out", metavar="DIR", help="folder to write into (default: RESULT's folder; made if missing)")
    p.add_argument("--force", action="store_true", help="replace files of the same names")
    p.add_argument(
        "--allow-untrusted",
        action="store_true",
        help="export a result whose verdict is not 'calibrated' (the exit code is still the verdict's)",
    )
    add_frame_options(p)
    p.set_defaults(func=run)


def _result_path(given: str) -> Path:
    from graphcal.errors import InputError

    path = Path(given)
    if path.is_dir():
        if not (path / "result.json").is_file():
            raise InputError("RESULT", f"{path} holds no result.json (give a result.json or a results folder)")
        return path / "result.json"
    if not path.exists():
        raise InputError("RESULT", f"{path}: no such file or folder")
    return path


def _out_folder(out: str | None, result: Path) -> Path:
    from graphcal.errors import InputError

    folder = Path(out) if out is not None else result.parent
    if folder.exists() and not folder.is_dir():
        raise InputError("--out", f"{folder} is a file, not a folder")
    if not folder.exists():
        if not folder.absolute().parent.is_dir():
            raise InputError("--out", f"folder {folder.absolute().parent} does not exist")
        folder.mkdir()
    return folder


def _verdict(saved) -> tuple[str, int, str]:
    """(status, exit code, meaning) of a result read back; a file without a verdict: from its converged flag."""
    verdict = saved.verdict
    if verdict:
        return str(verdict.get("status")), int(verdict.get("exit_code", 0)), str(verdict.get("meaning", ""))
    if saved.converged:
        return "calibrated", 0, "calibrated"
    return "not-converged", 1, "the calibration did not converge"


def run(args) -> int:
    from graphcal.io.exports import ExportPoses, write_exports
    from graphcal.io.frame_names import frame_names
    from graphcal.io.results import read_result

    given = frame_options(args)
    path = _result_path(args.result)
    saved = read_result(path)
    status, code, meaning = _verdict(saved)
    frames = frame_names(saved.frames, given, parameters=FRAME_OPTIONS)
    want_json, quiet = bool(getattr(args, "json", False)), bool(getattr(args, "quiet", False))
    record = {"command": "export", "result": str(path), "verdict": {"status": status, "exit_code": code}}
    if code != 0 and not args.allow_untrusted:
        message = (
            f"{path}: graphcal's verdict on this result is {status!r} ({meaning}); nothing exported. Fix the "
            "errors result.json names and calibrate again, or pass --allow-untrusted to export it anyway"
        )
        print(f"graphcal: error: {message}", file=sys.stderr, flush=True)
        if want_json:
            print(json.dumps(dict(record, exit_code=code, error=message)), flush=True)
        return code
    out = _out_folder(args.out, path)
    exp = ExportPoses.from_result_file(saved, frames)
    files = write_exports(out, exp, args.format or ["all"], force=args.force)
    if code != 0:
        print(f"warning: exported a result whose verdict is {status!r}: {meaning}", file=sys.stderr, flush=True)
    recorded = frame_names(saved.frames)
    if out.resolve() == path.parent.resolve() and frames != recorded and not want_json:
        # result.json is the calibration's record and is not rewritten: say that the folder now holds both names.
        print(
            f"warning: result.json beside these files keeps the frames of the calibration "
            f"({', '.join(f'{k} {v}' for k, v in recorded.as_dict().items())}); a later `graphcal export` without "
            "the frame options uses those",
            file=sys.stderr,
            flush=True,
        )
    if want_json:
        doc = dict(record, exit_code=code, out=str(out), files=files, frames=frames.as_dict())
        doc["refined_camera_files"] = [str(path.parent / f) for f in exp.camera_files]
        print(json.dumps(doc, indent=1), flush=True)
    else:
        print(f"exported {saved.setup} camera, {exp.parent_frame} -> {frames.camera}, to {out}: " + ", ".join(files))
        if exp.camera_files:  # (the files say it too: ExportPoses.camera_note)
            held = " or ".join(str(path.parent / f) for f in exp.camera_files)
            print(f"the calibration refined the camera: the transform holds with {held} only, not with the camera "
                  "file it started from (camera_info)")  # fmt: skip
        if not quiet:
            print(f"frames: {', '.join(f'{k} {v}' for k, v in frames.as_dict().items())}", file=sys.stderr)
    return code
