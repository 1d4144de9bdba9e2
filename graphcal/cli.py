"""The ``graphcal`` command: calibrate a data set, check it, run the demo, convert poses.

::

    graphcal calibrate DATASET [--out DIR] [--force] [--robust huber] [--pixel-sigma PX] [--hold base_H_cal.tz]
    graphcal check DATASET
    graphcal demo [--out DIR]
    graphcal convert POSE.dat | --halcon ... | --quaternion ... --translation ... [--invert] [--type N]

Every command takes ``--json`` (machine-readable output on stdout), ``--quiet`` and ``--debug`` (tracebacks).
Exit codes (docs/cli.md): 0 success; 1 the calibration failed or did not converge; 2 bad input or usage (a
missing or malformed file, an unknown unit, a wrong option); 3 an earlier result is in the way (``--force``);
4 ``check`` found problems; 5 an internal error (a bug: rerun with ``--debug`` and report it); 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import traceback
import warnings as _warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["main", "EXIT_OK", "EXIT_FAILED", "EXIT_INPUT", "EXIT_EXISTS", "EXIT_CHECK", "EXIT_INTERNAL"]

EXIT_OK = 0
EXIT_FAILED = 1  # calibration failed or did not converge
EXIT_INPUT = 2  # bad input or usage
EXIT_EXISTS = 3  # an earlier result is in the way and --force was not given
EXIT_CHECK = 4  # `graphcal check` found problems
EXIT_INTERNAL = 5  # a bug
EXIT_INTERRUPTED = 130

EXIT_CODES = {
    EXIT_OK: "success",
    EXIT_FAILED: "the calibration failed or did not converge (results are still written when there is an estimate)",
    EXIT_INPUT: "bad input or usage: a missing, unreadable or malformed file, an unknown unit, a wrong option",
    EXIT_EXISTS: "the output folder holds an earlier result (use --force to replace it, or --out)",
    EXIT_CHECK: "`graphcal check` found problems (inconsistent poses, images without a plate, weak motion)",
    EXIT_INTERNAL: "internal error (a bug): rerun with --debug and report the traceback",
    EXIT_INTERRUPTED: "interrupted (Ctrl-C)",
}


class _Failed(Exception):
    """The job ran but its verdict is negative (exit code carried)."""

    def __init__(self, code: int, message: str = ""):
        self.code = code
        super().__init__(message)


# ============================================================================================ output helpers
class _Out:
    """Where the text goes: human lines on stdout (not with --json), notes and warnings on stderr."""

    def __init__(self, args):
        self.json = bool(getattr(args, "json", False))
        self.quiet = bool(getattr(args, "quiet", False))

    def line(self, text: str = "") -> None:
        if not self.json and not self.quiet:
            print(text, flush=True)

    def result(self, text: str = "") -> None:
        """Lines that are the command's answer: printed even with --quiet (not with --json)."""
        if not self.json:
            print(text, flush=True)

    def note(self, text: str) -> None:
        if not self.quiet and not self.json:
            print(text, file=sys.stderr, flush=True)

    def warn(self, text: str) -> None:
        if not self.json:
            print(f"warning: {_cli_words(text)}", file=sys.stderr, flush=True)

    def emit_json(self, document: dict) -> None:
        if self.json:
            print(json.dumps(document, indent=1, allow_nan=False, default=_json_default), flush=True)


_API_TO_CLI = (
    ("robust='huber'", "--robust huber"),
    ("drop_outlier_images=True", "--drop-outlier-images"),
    ("pixel_sigma", "--pixel-sigma"),
)


def _cli_words(text: str) -> str:
    """A warning written for the Python API, with the command's option names."""
    for api, cli in _API_TO_CLI:
        text = text.replace(api, cli)
    return text


def _json_default(value: Any):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


class ProgressBar:
    """A one-line progress bar on stderr (only when stderr is a terminal; otherwise silent)."""

    def __init__(self, label: str, enabled: bool = True, stream=None):
        self.stream = stream if stream is not None else sys.stderr
        self.label = label
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.shown = False

    def __call__(self, i: int, n: int, name: str) -> None:
        if not self.enabled or n <= 0:
            return
        done = i + 1
        width = 28
        fill = int(round(width * done / n))
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (n - done)
        name = (name or "")[-30:]
        self.stream.write(
            f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{n} {name:<30} "
            f"{elapsed:4.0f} s, {eta:3.0f} s left"
        )
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\r" + " " * 110 + "\r")
            self.stream.flush()
            self.shown = False


# ============================================================================================ formatting
def _fmt_pose_rows(result) -> list[str]:
    from graphcal.pose import invert, matrix_to_halcon_pose
    from graphcal.report import pose_table

    head = f"{'pose':<12}" + "".join(
        f"{h:>22}" for h in ("tx [mm]", "ty [mm]", "tz [mm]", "rx [deg]", "ry [deg]", "rz [deg]")
    )
    lines = [head]
    for row in pose_table(result):
        v, s = row["values"], row["sigmas"]
        cells = []
        for k in range(6):
            value = 1000.0 * v[k] if k < 3 else v[k]
            sigma = 1000.0 * s[k] if k < 3 else s[k]
            digits = 3 if k < 3 else 4
            cell = f"{value:.{digits}f} +- {sigma:.2g}" if sigma > 0 else f"{value:.{digits}f} (held)"
            cells.append(f"{cell:>22}")
        lines.append(f"{row['name']:<12}" + "".join(cells))
    x_name = next(n for n in result.poses if n.startswith("cam_H_"))
    derived = "tool_H_cam" if result.setup == "moving" else "base_H_cam"
    p = matrix_to_halcon_pose(invert(result.poses[x_name]), 0)
    lines.append(
        f"{derived:<12}"
        + "".join(f"{1000 * p[k]:>22.3f}" for k in range(3))
        + "".join(f"{p[k]:>22.4f}" for k in range(3, 6))
        + f"   (inverse of {x_name})"
    )
    lines.append("HALCON pose type 0: p_parent = R p + t, R = Rx(rx) Ry(ry) Rz(rz); +- one standard deviation")
    return lines


def _quality_lines(result) -> list[str]:
    norms = [np.sqrt(np.sum(r**2, axis=1)) for r in result.residuals if len(r)]
    verdict = "converged" if result.converged else "NOT CONVERGED"
    lines = []
    if norms:
        biggest = max(float(n.max()) for n in norms)
        lines += [
            f"reprojection RMS   {result.rms_pixels:.4g} px (largest residual {biggest:.3g} px); {result.iterations} "
            f"iterations, {verdict}",
            f"3D error           {1000 * result.rms_metres:.4g} mm RMS distance of the plate points from their marks' "
            "lines of sight",
        ]
    else:
        lines.append(f"pose pairs only    no marks, no reprojection error; {result.iterations} iterations, {verdict}")
    ep = result.error_pose
    if ep is not None:
        lines.append(
            f"pose chain vs PnP  {1000 * ep.rms_translation:.3g} mm / {ep.rms_rotation_deg:.3g} deg RMS "
            f"(max {1000 * ep.max_translation:.3g} mm / {ep.max_rotation_deg:.3g} deg)"
            + ("" if norms else "  (against the measured target poses)")
        )
    cov = result.covariance
    if norms:
        how = "from the declared pixel sigma" if cov.scale == "declared" else "scaled by the residuals"
        lines.append(f"sigmas             {how} ({cov.pixel_sigma:.3g} px; variance factor {cov.variance_factor:.3g})")
    if result.pose_sigmas is not None:
        rot, trans = result.pose_sigmas
        how = "estimated from the residuals" if result.pose_sigmas_estimated else "given"
        lines.append(f"pose observations  sigma {math.degrees(rot):.3g} deg / {1000 * trans:.3g} mm ({how})")
    return lines


def _summary_json(result) -> dict:
    from graphcal.io.results import pose_record
    from graphcal.pose import invert
    from graphcal.report import pose_table

    x_name = next(n for n in result.poses if n.startswith("cam_H_"))
    derived = "tool_H_cam" if result.setup == "moving" else "base_H_cam"
    poses = {}
    for row in pose_table(result):
        rec = pose_record(row["name"], result.poses[row["name"]], row["type"])
        rec["parameters"] = row["values"]
        rec["sigmas"] = row["sigmas"]
        rec["parameter_units"] = ["m", "m", "m", "deg", "deg", "deg"]
        poses[row["name"]] = rec
    ep = result.error_pose
    return {
        "setup": result.setup,
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "stop_reason": result.stop_reason,
        "rms_pixels": _finite(result.rms_pixels),
        "rms_metres": _finite(result.rms_metres),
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
    }


def _finite(v) -> float | None:
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


# ============================================================================================ shared steps
def _load(folder: str, out: _Out, quiet: bool, manifest: str | None = None):
    from graphcal.dataset import load_dataset
    from graphcal.errors import InputError

    path = Path(folder)
    if not path.exists():
        raise InputError(str(path), "no such data-set folder (or manifest file)")
    bar = ProgressBar("detecting", enabled=not quiet)
    try:
        dataset = load_dataset(path, manifest, progress=bar)
    finally:
        bar.close()
    n = len(dataset.observations)
    used = len(dataset.used_images())
    if dataset.is_pose_pairs:
        out.note(f"{dataset.name}: {dataset.setup} camera, {n} pose pairs (no images)")
    else:
        out.note(f"{dataset.name}: {dataset.setup} camera, plate found in {used} of {n} images")
    by_reason: dict[str, list[str]] = {}
    for index, name, reason in dataset.failures:
        by_reason.setdefault(reason, []).append(str(name or index))
    for reason, names in by_reason.items():
        listed = ", ".join(names[:12]) + (f", ... ({len(names)} in all)" if len(names) > 12 else "")
        out.warn(f"{reason}: {listed}; left out (the other images keep their own robot poses)")
    return dataset


def _hold(specs: Sequence[str] | None) -> dict | None:
    from graphcal.errors import InputError

    if not specs:
        return None
    hold: dict[str, list[str]] = {}
    for spec in specs:
        for item in spec.split(","):
            item = item.strip()
            if not item:
                continue
            name, dot, param = item.rpartition(".")
            if not dot or not name:
                raise InputError(
                    "--hold", f"{item!r} must be POSE.PARAM, e.g. base_H_cal.tz (params tx ty tz rx ry rz)"
                )
            hold.setdefault(name, []).append(param)
    return hold


def _calibrate_options(args) -> dict:
    from graphcal.errors import InputError

    options: dict[str, Any] = {}
    if args.robust:
        options["robust"] = args.robust
    if args.robust_threshold is not None:
        options["robust_threshold"] = args.robust_threshold
    if args.pixel_sigma is not None:
        options["pixel_sigma"] = args.pixel_sigma
    if args.drop_outlier_images:
        options["drop_outlier_images"] = True
    hold = _hold(args.hold)
    if hold:
        options["hold"] = hold
    if args.optimizer != "lm":
        options["optimizer"] = args.optimizer
    if args.max_iterations != 100:
        if args.max_iterations < 1:
            raise InputError("--max-iterations", f"must be >= 1, got {args.max_iterations}")
        options["max_iterations"] = args.max_iterations
    if args.pose_sigmas is not None:
        rot_deg, trans_mm = args.pose_sigmas
        if not (rot_deg > 0 and trans_mm > 0):
            raise InputError("--pose-sigmas", f"must be two numbers > 0 (deg, mm), got {rot_deg} {trans_mm}")
        options["pose_sigmas"] = (math.radians(rot_deg), trans_mm / 1000.0)
    return options


def _run_calibration(problem, options: dict, start=None):
    from graphcal.calibration import calibrate
    from graphcal.errors import GraphcalWarning

    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", GraphcalWarning)  # they are in result.warnings, printed in plain words
        return calibrate(problem, start=start, **options)


def _write_outputs(
    folder: Path,
    result,
    problem,
    *,
    image_names,
    image_files,
    target,
    dataset_info,
    options,
    extra_warnings=(),
    failures=(),
    check_warnings=(),
    truth=None,
    title=None,
    notes=(),
    report=True,
    progress=None,
) -> list[str]:
    """Write result.json, the HALCON pose files and the report into ``folder`` (a fresh folder)."""
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.io.results import write_result
    from graphcal.pose import invert, matrix_to_halcon_pose
    from graphcal.report import write_report

    files = []
    x_name = next(n for n in result.poses if n.startswith("cam_H_"))
    derived = "tool_H_cam" if result.setup == "moving" else "base_H_cam"
    poses = dict(result.poses)
    poses[derived] = invert(result.poses[x_name])
    for name, h in poses.items():
        write_halcon_pose_file(matrix_to_halcon_pose(h, 0), folder / f"{name}.dat")
        files.append(f"{name}.dat")
    if report:
        links = {"the result: poses, covariance, history, per-image residuals": "result.json"}
        links.update({f"HALCON pose file of {n}": f"{n}.dat" for n in poses})
        rep = write_report(
            folder,
            result,
            problem,
            images=image_files,
            image_names=image_names,
            target=target,
            title=title,
            failures=failures,
            check_warnings=check_warnings,
            truth=truth,
            notes=notes,
            links=links,
            progress=progress,
        )
        files.append(rep.html.relative_to(folder).as_posix())
        files.extend(p.relative_to(folder).as_posix() for p in rep.pngs)
    write_result(
        result,
        folder / "result.json",
        image_names=image_names,
        base_H_tool=problem.base_H_tool,
        dataset=dataset_info,
        options=options,
        extra_warnings=extra_warnings,
        files=files,
    )
    return ["result.json"] + files


def _default_out(dataset_path: str) -> Path:
    name = Path(dataset_path).resolve()
    if name.is_file():
        name = name.parent
    return Path.cwd() / f"graphcal-{name.name}"


# ============================================================================================ calibrate
def _cmd_calibrate(args) -> int:
    from graphcal.dataset import reference_errors
    from graphcal.io.results import check_results_folder, results_folder
    from graphcal.report import plain_warnings

    out = _Out(args)
    options = _calibrate_options(args)
    target_dir = (Path(args.out) if args.out else _default_out(args.dataset)).absolute()
    check_results_folder(target_dir, force=args.force)  # refuse early, before the detection
    dataset = _load(args.dataset, out, args.quiet or out.json, args.manifest)
    problem = dataset.problem()
    used = dataset.used_images()
    image_names = [dataset.image_names[i] or f"pose {i}" for i in used]
    check_warnings = _input_check(problem, args.robot) if not args.no_check else []
    t0 = time.perf_counter()
    result = _run_calibration(problem, options, start=dataset.start)
    elapsed = time.perf_counter() - t0
    image_files = None if dataset.is_pose_pairs else [dataset.folder / dataset.image_names[i] for i in used]
    ref = reference_errors(result.poses, dataset.reference)
    kind = "pose pairs" if dataset.is_pose_pairs else "images"
    notes = [f"Data set: {dataset.folder} ({len(used)} of {len(dataset.observations)} {kind} used)."]
    source = (dataset.manifest.get("reference") or {}).get("source") if isinstance(dataset.manifest, dict) else None
    for name, (rot, trans) in ref.items():
        notes.append(
            f"Against the data set's reference {name} ({source or 'a published result, not the truth'}): "
            f"{rot:.3g} deg, {1000 * trans:.3g} mm."
        )
    if dataset.failures:
        notes.append(
            "Image numbers in the warnings count the images used: "
            + ", ".join(f"{k} = {n}" for k, n in enumerate(image_names))
            + "."
        )
    info = {
        "name": dataset.name,
        "folder": str(dataset.folder),
        "images": list(dataset.image_names),
        "used_images": used,
        "failures": [list(f) for f in dataset.failures],
        "reference_errors": {k: {"rotation_deg": r, "translation": t} for k, (r, t) in ref.items()},
    }
    # Problem index k is data-set image used[k]; record both in the file.
    extra = [f"Input-pose check: {w}" for w in check_warnings]
    extra += [f"No plate was found in {n} (data-set image {i}): {r}; left out." for i, n, r in dataset.failures]
    bar = ProgressBar("report   ", enabled=not (args.quiet or out.json))
    try:
        with results_folder(target_dir, force=args.force) as tmp:
            files = _write_outputs(
                tmp,
                result,
                problem,
                image_names=image_names,
                image_files=image_files,
                target=dataset.target,
                dataset_info=info,
                options=_plain_options(options),
                extra_warnings=extra,
                failures=dataset.failures,
                check_warnings=check_warnings,
                title=f"graphcal: {dataset.name}",
                notes=notes,
                report=not args.no_report,
                progress=bar,
            )
    finally:
        bar.close()
    words = plain_warnings(result, image_names=image_names, check_warnings=check_warnings)
    out.result(f"{dataset.name}: {result.setup} camera, {len(result.images)} {kind}, calibrated in {elapsed:.2f} s")
    for line in _fmt_pose_rows(result):
        out.result(line)
    for line in _quality_lines(result):
        out.result(line)
    for line in notes[1:]:
        out.result(line)
    for w in words:
        out.warn(w)
    out.result(f"results in {target_dir}: " + ", ".join(f for f in files if not f.startswith("figures/")))
    code = EXIT_OK if result.converged else EXIT_FAILED
    summary = _summary_json(result)
    summary["reference_errors"] = info["reference_errors"]
    out.emit_json(
        {
            "command": "calibrate",
            "exit_code": code,
            "dataset": dataset.name,
            "out": str(target_dir),
            "files": files,
            "plain_warnings": words,
            "result": summary,
        }
    )
    return code


def _plain_options(options: dict) -> dict:
    plain = {}
    for k, v in options.items():
        plain[k] = list(v) if isinstance(v, tuple) else v
    return plain


def _plate_poses(problem) -> np.ndarray:
    from graphcal.initialize import plate_poses_from_marks

    poses = []
    for obs in problem.observations:
        if hasattr(obs, "cam_H_cal"):
            poses.append(np.asarray(obs.cam_H_cal))
        else:
            poses.append(plate_poses_from_marks(problem.camera, [obs.points_cal], [obs.pixels])[0])
    return np.array(poses)


def _input_check(problem, robot: str) -> list[str]:
    from graphcal.input_check import check_input_poses

    if problem.camera is not None and problem.camera.is_telecentric:
        return []
    return check_input_poses(problem.base_H_tool, _plate_poses(problem), robot=robot)


# ============================================================================================ check
def _cmd_check(args) -> int:
    from graphcal.input_check import check_input_poses
    from graphcal.plates.base import reprojection_rms

    out = _Out(args)
    dataset = _load(args.dataset, out, args.quiet or out.json, args.manifest)
    rows = []
    plates = {}
    for i, obs in enumerate(dataset.observations):
        name = dataset.image_names[i] or f"pose {i}"
        row = {"index": i, "name": name}
        if obs is None:
            reason = next((r for k, _, r in dataset.failures if k == i), "left out")
            row.update(status="failed", reason=reason)
        elif hasattr(obs, "cam_H_cal"):
            row.update(status="pose")
            plates[i] = np.asarray(obs.cam_H_cal)
        else:
            row.update(status="marks", marks=obs.num_points)
            try:
                from graphcal.initialize import plate_poses_from_marks

                pose = plate_poses_from_marks(dataset.camera, [obs.points_cal], [obs.pixels])[0]
                plates[i] = pose
                row["pnp_rms_px"] = reprojection_rms(dataset.camera, obs, pose)
            except Exception as exc:  # noqa: BLE001 - reported per image
                row.update(status="failed", reason=f"no plate pose (PnP): {exc}")
        rows.append(row)
    used = sorted(plates)
    warnings_ = []
    if len(used) >= 2:
        warnings_ = check_input_poses(
            dataset.base_H_tool[used],
            np.array([plates[i] for i in used]),
            rotation_tolerance=math.radians(args.rotation_tolerance),
            translation_tolerance=args.translation_tolerance / 1000.0,
            robot=args.robot,
        )
        # The check numbers images by their position in the list given: name them by the data set's.
        warnings_ = [_renumber(w, used, dataset) for w in warnings_]
    else:
        warnings_ = [f"only {len(used)} usable images: a hand-eye calibration needs at least 3"]
    out.result(
        f"{dataset.name}: {dataset.setup} camera, {len(dataset.observations)} "
        f"{'pose pairs' if dataset.is_pose_pairs else 'images'}, {len(used)} usable"
    )
    if dataset.camera is not None:
        out.result(
            f"camera: {type(dataset.camera).__name__} {dataset.camera.width} x {dataset.camera.height} px; "
            f"target: {getattr(dataset.target, 'name', dataset.target)}"
        )
    out.result(f"{'#':>3}  {'image':<34} {'status':<10} {'marks':>6} {'PnP RMS [px]':>13}")
    for row in rows:
        marks = str(row.get("marks", "")) if row["status"] == "marks" else ""
        rms = f"{row['pnp_rms_px']:.3f}" if "pnp_rms_px" in row else ""
        status = {"marks": "ok", "pose": "pose pair", "failed": "FAILED"}[row["status"]]
        line = f"{row['index']:>3}  {row['name'][-34:]:<34} {status:<10} {marks:>6} {rms:>13}"
        if row["status"] == "failed":
            line += f"   {row['reason']}"
        out.result(line)
    problems = list(warnings_) + [f"{r['name']}: {r['reason']}" for r in rows if r["status"] == "failed"]
    if warnings_:
        out.result(
            "input-pose check (robot poses against the plate poses, HALCON's check_hand_eye_calibration_input_poses):"
        )
        for w in warnings_[:20]:
            out.result(f"  - {w}")
        if len(warnings_) > 20:
            out.result(f"  ... and {len(warnings_) - 20} more (--json lists them all)")
    else:
        out.result("input-pose check: the robot poses and the plate poses agree; the motion is varied enough")
    code = EXIT_CHECK if problems else EXIT_OK
    out.result("verdict: " + ("problems found (see above)" if problems else "ready to calibrate"))
    out.emit_json(
        {
            "command": "check",
            "exit_code": code,
            "dataset": dataset.name,
            "setup": dataset.setup,
            "images": rows,
            "input_pose_warnings": warnings_,
            "problems": problems,
        }
    )
    return code


def _renumber(sentence: str, used: list[int], dataset) -> str:
    import re

    def pair(match):
        i, j = int(match.group(1)), int(match.group(2))
        a, b = used[i], used[j]
        return f"({a},{b})"

    sentence = re.sub(r"\((\d+),(\d+)\)", pair, sentence)

    def single(match):
        i = int(match.group(2))
        return f"{match.group(1)}{used[i] if i < len(used) else i}"

    return re.sub(r"(image |and )(\d+)\b", single, sentence)


# ============================================================================================ demo
def _demo_scene(setup: str, args):
    from graphcal.synthetic import make_scene

    noise = 0.0 if not args.no_render else 0.2
    return make_scene(
        setup, num_images=args.images, pixel_noise=noise, seed=args.seed + (0 if setup == "moving" else 1)
    )


def _render_dataset(folder: Path, scene, setup: str, noise: float, seed: int, progress) -> None:
    """Write a synthetic data set: rendered images, robot pose files, camera file, plate description, manifest."""
    import cv2

    from graphcal.dataset import write_manifest
    from graphcal.io.camera_files import write_halcon_cam_par_file
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.plates import HalconCaltab, render
    from graphcal.pose import matrix_to_halcon_pose

    camera = scene.problem.camera
    plate = HalconCaltab(7, 7, 0.0125, 0.5)
    (folder / "images").mkdir(parents=True)
    (folder / "robot_poses").mkdir()
    n = scene.problem.num_images
    for i in range(n):
        image = render(
            plate,
            camera,
            scene.cam_H_cal[i],
            supersampling=4,
            blur_sigma=0.5,
            noise_sigma=noise,
            illumination=(0.1, -0.05),
            seed=seed + i,
        )
        if not cv2.imwrite(str(folder / "images" / f"image-{i + 1}.png"), image):
            raise OSError(f"cannot write {folder / 'images' / f'image-{i + 1}.png'}")
        write_halcon_pose_file(
            matrix_to_halcon_pose(scene.problem.base_H_tool[i], 0), folder / "robot_poses" / f"base_H_tool-{i + 1}.dat"
        )
        progress(i, n, f"image-{i + 1}.png")
    write_halcon_cam_par_file(camera, folder / "camera.dat")
    plate.write_descr(folder / "caltab.descr")
    manifest = {
        "name": f"graphcal-demo-{setup}",
        "setup": setup,
        "indices": list(range(1, n + 1)),
        "images": "images/image-{i}.png",
        "robot_poses": {
            "format": "halcon_pose",
            "files": "robot_poses/base_H_tool-{i}.dat",
            "unit": "m",
            "transform": "base_H_tool",
        },
        "camera": {"format": "halcon_dat", "file": "camera.dat"},
        "target": {"kind": "halcon_caltab", "file": "caltab.descr"},
        "reference": {
            **{name: {"matrix": h.tolist(), "unit": "m"} for name, h in scene.truth.items()},
            "source": "the synthetic truth the images were rendered from",
        },
        "notes": [
            f"synthetic: graphcal demo --seed {seed}, {n} rendered images, HALCON 7x7 plate, {noise} grey levels noise"
        ],
    }
    write_manifest(manifest, folder / "graphcal.yaml")


def _facade_check(problem, result) -> dict:
    """The same marks through HALCON's operator (graphcal.halcon), from the same start values."""
    from graphcal import halcon
    from graphcal.pose import matrix_to_halcon_pose, rotation_angle

    x_name, z_name = problem.unknown_names
    obs = problem.observations
    pts = np.concatenate([o.points_cal for o in obs])
    pix = np.concatenate([o.pixels for o in obs])
    rel = [v for m in problem.chain_middles for v in matrix_to_halcon_pose(m, 0)]
    base_pose, cam_pose, num_errors = halcon.hand_eye_calibration(
        list(pts[:, 0]),
        list(pts[:, 1]),
        list(pts[:, 2]),
        list(pix[:, 1]),
        list(pix[:, 0]),
        [o.num_points for o in obs],
        rel,
        matrix_to_halcon_pose(result.start[z_name], 0),
        matrix_to_halcon_pose(result.start[x_name], 0),
        problem.camera.to_halcon("legacy"),
        "all",
        "CountIterations",
        15,
        0.0005,
    )
    out = {"BaseFinalPose": base_pose, "CamFinalPose": cam_pose, "NumErrors": num_errors}
    for name, pose in ((x_name, cam_pose), (z_name, base_pose)):
        h = np.vstack([np.reshape(halcon.pose_to_hom_mat3d(pose), (3, 4)), [0, 0, 0, 1]])
        out[f"{name}_difference"] = {
            "rotation_deg": float(np.degrees(rotation_angle(h[:3, :3], result.poses[name][:3, :3]))),
            "translation": float(np.linalg.norm(h[:3, 3] - result.poses[name][:3, 3])),
        }
    return out


def _cmd_demo(args) -> int:
    from graphcal.dataset import load_dataset, reference_errors
    from graphcal.errors import InputError
    from graphcal.io.results import results_folder, write_json_atomic

    out = _Out(args)
    if args.images < 3:
        raise InputError("--images", f"must be >= 3, got {args.images}")
    if not (math.isfinite(args.noise) and 0 <= args.noise <= 50):
        raise InputError("--noise", f"must be a number of grey levels in 0..50, got {args.noise}")
    render_ok = not args.no_render
    if render_ok:
        try:
            import graphcal.plates  # noqa: F401
        except ImportError:  # pragma: no cover - the plates package is part of graphcal
            render_ok = False
            out.note("the renderer is not available: using synthetic marks")
    setups = ("moving", "stationary") if args.setup == "both" else (args.setup,)
    target_dir = Path(args.out).absolute()
    quiet = args.quiet or out.json
    summary: dict[str, Any] = {
        "format": "graphcal-demo",
        "rendered": render_ok,
        "images_per_setup": args.images,
        "seed": args.seed,
        "setups": {},
    }
    code = EXIT_OK
    with results_folder(target_dir, force=True, marker="demo.json") as tmp:
        for setup in setups:
            label = "moving camera (eye-in-hand)" if setup == "moving" else "stationary camera (eye-to-hand)"
            scene = _demo_scene(setup, args)
            truth = scene.truth
            failures: list = []
            target = None
            image_files = None
            image_names = [f"image-{i + 1}" for i in range(scene.problem.num_images)]
            if render_ok:
                data = tmp / "data" / setup
                bar = ProgressBar(f"rendering {setup:<10}", enabled=not quiet)
                try:
                    _render_dataset(data, scene, setup, args.noise, args.seed, bar)
                finally:
                    bar.close()
                bar = ProgressBar(f"detecting {setup:<10}", enabled=not quiet)
                try:
                    dataset = load_dataset(data, progress=bar)
                finally:
                    bar.close()
                problem = dataset.problem()
                used = dataset.used_images()
                failures = dataset.failures
                target = dataset.target
                image_names = [dataset.image_names[i] for i in used]
                image_files = [tmp / "data" / setup / dataset.image_names[i] for i in used]
                middles_ok = np.allclose(problem.base_H_tool, scene.problem.base_H_tool[used], atol=1e-9)
                if not middles_ok:  # pragma: no cover - a pose-file round trip would be broken
                    raise _Failed(EXIT_INTERNAL, "the demo's robot poses did not survive their HALCON pose files")
            else:
                problem = scene.problem
                used = list(range(problem.num_images))
            t0 = time.perf_counter()
            result = _run_calibration(problem, {})
            elapsed = time.perf_counter() - t0
            facade = _facade_check(problem, result)
            errors = reference_errors(result.poses, truth)
            sub = tmp / setup
            sub.mkdir()
            notes = [
                f"Synthetic data: {scene.problem.num_images} robot poses, "
                + (
                    f"rendered images of a HALCON 7x7 plate (12.5 mm) with {args.noise} grey levels of noise; "
                    f"the marks are the detector's."
                    if render_ok
                    else "synthetic marks with 0.2 px noise (no images)."
                )
                + (" The data set is in ../data/" + setup + "/: graphcal calibrate it yourself." if render_ok else "")
            ]
            bar = ProgressBar(f"report {setup:<13}", enabled=not quiet)
            try:
                files = _write_outputs(
                    sub,
                    result,
                    problem,
                    image_names=image_names,
                    image_files=image_files,
                    target=target,
                    dataset_info={
                        "name": f"graphcal-demo-{setup}",
                        "synthetic": True,
                        "data": f"data/{setup}" if render_ok else None,
                    },
                    options={},
                    failures=failures,
                    truth=truth,
                    title=f"graphcal demo: {label}",
                    notes=notes,
                    report=not args.no_report,
                    progress=bar,
                )
            finally:
                bar.close()
            out.line(
                f"== {label}: {len(used)} of {scene.problem.num_images} images"
                f"{' (rendered, marks detected)' if render_ok else ' (synthetic marks)'}, calibrated in {elapsed:.2f} s"
            )
            for line in _fmt_pose_rows(result) + _quality_lines(result):
                out.line(line)
            for name, (rot, trans) in errors.items():
                out.line(
                    f"error of {name} against the truth: rotation {rot:.5f} deg, translation {1000 * trans:.4f} mm"
                )
            for name in problem.unknown_names:
                d = facade[f"{name}_difference"]
                out.line(
                    f"HALCON facade hand_eye_calibration(..., 'CountIterations', 15) vs calibrate(): {name} differs by "
                    f"{d['rotation_deg']:.2g} deg, {1000 * d['translation']:.2g} mm"
                )
            out.line("NumErrors [m] = [" + ", ".join(f"{e:.3g}" for e in facade["NumErrors"]) + "]")
            out.line(f"results: {target_dir / setup}  (report.html)")
            out.line("")
            if not result.converged:
                code = EXIT_FAILED
            summary["setups"][setup] = {
                "converged": bool(result.converged),
                "images": int(scene.problem.num_images),
                "images_used": len(used),
                "failures": [list(f) for f in failures],
                "rms_pixels": _finite(result.rms_pixels),
                "rms_metres": _finite(result.rms_metres),
                "errors_against_truth": {k: {"rotation_deg": r, "translation": t} for k, (r, t) in errors.items()},
                "halcon_facade": facade,
                "files": [f"{setup}/{f}" for f in files],
                "data": f"data/{setup}" if render_ok else None,
            }
        _demo_index(tmp, summary)
        write_json_atomic(summary, tmp / "demo.json", force=True)
    out.line(f"demo written to {target_dir} (open {target_dir / 'index.html'}); it is rewritten on every run")
    out.emit_json({"command": "demo", "exit_code": code, "out": str(target_dir), **summary})
    return code


def _demo_index(folder: Path, summary: dict) -> None:
    import html

    rows = []
    for setup, s in summary["setups"].items():
        errs = "; ".join(
            f"{k}: {v['rotation_deg']:.4f} deg, {1000 * v['translation']:.4f} mm"
            for k, v in s["errors_against_truth"].items()
        )
        data = f'<a href="{s["data"]}/graphcal.yaml">{s["data"]}/</a>' if s["data"] else "(synthetic marks, no images)"
        rows.append(
            f'<tr><td><a href="{setup}/report.html">{setup} camera</a></td><td>{s["images_used"]} of {s["images"]}</td>'
            f"<td>{s['rms_pixels']:.3g}</td><td>{html.escape(errs)}</td><td>{data}</td></tr>"
        )
    page = (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>graphcal demo</title>"
        "<style>body{font-family:sans-serif;max-width:1000px;margin:2em auto}td,th{border:1px solid #ccc;"
        "padding:.3em .6em}table{border-collapse:collapse}</style></head><body><h1>graphcal demo</h1>"
        "<p>The embedded synthetic default: both setups, calibrated from "
        + ("rendered images (the marks are detected)" if summary["rendered"] else "synthetic marks")
        + ". This folder is rewritten by every <code>graphcal demo</code> run.</p><table><tr><th>report</th>"
        "<th>images used</th><th>RMS [px]</th><th>error against the truth</th><th>data set</th></tr>"
        + "".join(rows)
        + "</table></body></html>"
    )
    (folder / "index.html").write_text(page, encoding="utf-8")


# ============================================================================================ convert
def _cmd_convert(args) -> int:
    from graphcal import robot
    from graphcal.errors import InputError
    from graphcal.io.pose_files import read_halcon_pose_file, write_halcon_pose_file
    from graphcal.pose import (
        PoseType,
        as_transform,
        halcon_pose_to_matrix,
        invert,
        matrix_to_halcon_pose,
        rotation_to_quaternion_wxyz,
    )

    out = _Out(args)
    sources = [
        s for s in ("file", "halcon", "matrix", "quaternion", "rotvec", "kuka", "fanuc") if getattr(args, s) is not None
    ]
    if len(sources) != 1:
        raise InputError(
            "convert",
            "give exactly one pose: a HALCON pose FILE, --halcon, --matrix, --quaternion, "
            f"--rotvec, --kuka or --fanuc (got {', '.join(sources) or 'none'})",
        )
    source = sources[0]
    unit = args.unit
    scale = robot.UNITS[unit]  # metres per input unit
    in_type = None
    if source in ("quaternion", "rotvec") and args.translation is None:
        raise InputError(f"--{source}", "needs --translation X Y Z as well")
    if source != "quaternion" and source != "rotvec" and args.translation is not None:
        raise InputError("--translation", f"is only used with --quaternion or --rotvec, not with {source}")
    if source == "file":
        values = read_halcon_pose_file(args.file)
        in_type = int(values[6])
        h = halcon_pose_to_matrix(values)
        h[:3, 3] *= scale
        described = f"HALCON pose file {args.file} (type {in_type}, translation in {unit})"
    elif source == "halcon":
        values = list(args.halcon)
        if len(values) != 7 or not float(values[6]).is_integer():
            raise InputError(
                "--halcon", f"needs 7 numbers TX TY TZ R1 R2 R3 TYPE (angles in degrees), got {len(values)}"
            )
        values[6] = int(values[6])
        in_type = values[6]
        h = halcon_pose_to_matrix(values)
        h[:3, 3] *= scale
        described = f"HALCON pose (type {in_type}, translation in {unit})"
    elif source == "matrix":
        m = np.array(args.matrix, dtype=float)
        if m.size == 12:
            m = np.vstack([m.reshape(3, 4), [0, 0, 0, 1]])
        elif m.size == 16:
            m = m.reshape(4, 4)
        else:
            raise InputError("--matrix", f"needs 12 (HALCON HomMat3D, row-major 3 x 4) or 16 numbers, got {m.size}")
        h = as_transform(m, "--matrix")
        h[:3, 3] *= scale
        described = f"matrix (translation in {unit})"
    elif source == "quaternion":
        h = robot.from_position_quaternion(args.translation, args.quaternion, order=args.quaternion_order, unit=unit)
        described = f"position + quaternion ({args.quaternion_order}, translation in {unit})"
    elif source == "rotvec":
        h = robot.from_rotation_vector(args.translation, args.rotvec, unit=unit)
        described = f"position + rotation vector (rad, translation in {unit})"
    elif source == "kuka":
        h = robot.from_euler_zyx_abc(*args.kuka, unit=unit)
        described = f"KUKA X Y Z A B C (deg, translation in {unit})"
    else:
        h = robot.from_fixed_xyz_wpr(*args.fanuc, unit=unit)
        described = f"FANUC X Y Z W P R (deg, translation in {unit})"
    if args.invert:
        h = invert(h)
        described += ", inverted"
    out_unit = args.out_unit or unit
    s_out = 1.0 / robot.UNITS[out_unit]
    out_type = args.type if args.type is not None else (in_type if in_type is not None else 0)
    PoseType.from_code(out_type, name="--type")
    h_out = h.copy()
    h_out[:3, 3] *= s_out
    q = rotation_to_quaternion_wxyz(h[:3, :3])
    halcon_pose = matrix_to_halcon_pose(h_out, out_type)
    angle = 2.0 * math.atan2(float(np.linalg.norm(q[1:])), float(q[0]))
    axis = q[1:] / np.linalg.norm(q[1:]) if np.linalg.norm(q[1:]) > 0 else np.array([0.0, 0.0, 1.0])
    rotvec = axis * angle
    written = None
    if args.write:
        from graphcal.io.results import OutputExistsError

        if Path(args.write).exists() and not args.force:
            raise OutputExistsError(args.write, "exists; pass --force to replace it")
        written = write_halcon_pose_file(halcon_pose, args.write, overwrite=args.force)
    doc = {
        "command": "convert",
        "exit_code": EXIT_OK,
        "input": described,
        "unit": out_unit,
        "matrix": h_out.tolist(),
        "translation": [float(v) for v in h_out[:3, 3]],
        "quaternion_wxyz": [float(v) for v in q],
        "quaternion_xyzw": [float(q[1]), float(q[2]), float(q[3]), float(q[0])],
        "rotation_vector": [float(v) for v in rotvec],
        "rotation_angle_deg": math.degrees(angle),
        "halcon_pose": halcon_pose,
        "hom_mat3d": [float(v) for v in h_out[:3, :].ravel()],
        "written": None if written is None else str(written),
    }
    out.result(f"input: {described}")
    out.result(f"4x4 matrix [{out_unit}]:")
    for row in h_out:
        out.result("  [" + ", ".join(f"{v: .12g}" for v in row) + "]")
    out.result(f"translation [{out_unit}]:      " + " ".join(f"{v:.12g}" for v in h_out[:3, 3]))
    out.result("quaternion w x y z:      " + " ".join(f"{v:.12g}" for v in q))
    out.result("quaternion x y z w:      " + " ".join(f"{v:.12g}" for v in doc["quaternion_xyzw"]))
    out.result(
        "rotation vector [rad]:   " + " ".join(f"{v:.12g}" for v in rotvec) + f"   ({math.degrees(angle):.10g} deg)"
    )
    out.result(
        f"HALCON pose (type {out_type}):   [" + ", ".join(f"{v:.12g}" for v in halcon_pose[:6]) + f", {out_type}]"
    )
    if written is not None:
        out.result(f"written: {written}")
    out.emit_json(doc)
    return EXIT_OK


# ============================================================================================ parser
class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit code 2."""

    def error(self, message: str):  # noqa: D401
        raise _UsageError(f"{self.prog}: {message} (see {self.prog} --help)")


class _UsageError(Exception):
    pass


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
    g.add_argument("--optimizer", choices=("lm", "gauss-newton"), default="lm", help="default lm (Levenberg-Marquardt)")
    g.add_argument("--max-iterations", type=int, default=100, metavar="N", help="default 100")


def build_parser() -> argparse.ArgumentParser:
    from graphcal import __version__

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
    p.add_argument("--no-check", action="store_true", help="skip the input-pose check")
    p.add_argument(
        "--robot",
        choices=("articulated", "scara"),
        default="articulated",
        help="kind of robot, for the input-pose check",
    )
    _add_calibration_options(p)
    p.set_defaults(func=_cmd_calibrate)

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
        default=math.degrees(0.05),
        metavar="DEG",
        help="expected rotation accuracy of the poses, degrees (default 2.86 = 0.05 rad)",
    )
    p.add_argument(
        "--translation-tolerance",
        type=float,
        default=5.0,
        metavar="MM",
        help="expected translation accuracy of the poses, mm (default 5)",
    )
    p.set_defaults(func=_cmd_check)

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

    p = sub.add_parser(
        "convert",
        parents=[common],
        help="pose conventions and HALCON pose files",
        description="Convert one pose between a HALCON pose (file or tuple), a 4x4 matrix, a "
        "quaternion + translation, a rotation vector and robot Euler conventions; invert it; write it "
        "as a HALCON pose file of any type.",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("file", nargs="?", metavar="POSE.dat", help="a HALCON pose file (write_pose layout)")
    p.add_argument("--halcon", type=float, nargs=7, metavar="V", help="TX TY TZ R1 R2 R3 TYPE (angles in degrees)")
    p.add_argument(
        "--matrix", type=float, nargs="+", metavar="V", help="12 (row-major 3x4, HALCON HomMat3D) or 16 numbers"
    )
    p.add_argument(
        "--quaternion", type=float, nargs=4, metavar="Q", help="with --translation; order --quaternion-order"
    )
    p.add_argument("--quaternion-order", choices=("wxyz", "xyzw"), default="wxyz", help="default wxyz (scalar first)")
    p.add_argument(
        "--rotvec", type=float, nargs=3, metavar="R", help="axis-angle vector in radians, with --translation"
    )
    p.add_argument("--translation", type=float, nargs=3, metavar="T", help="X Y Z in --unit")
    p.add_argument("--kuka", type=float, nargs=6, metavar="V", help="X Y Z A B C (KUKA, degrees)")
    p.add_argument("--fanuc", type=float, nargs=6, metavar="V", help="X Y Z W P R (FANUC, degrees)")
    p.add_argument("--unit", choices=("m", "mm"), default="m", help="length unit of the input (default m)")
    p.add_argument("--out-unit", choices=("m", "mm"), help="length unit of the output (default: the input's)")
    p.add_argument("--invert", action="store_true", help="invert the pose (HALCON pose_invert)")
    p.add_argument(
        "--type",
        type=int,
        metavar="CODE",
        help="HALCON pose type of the output tuple (0-5, 8-13; default: the input's, else 0)",
    )
    p.add_argument("--write", metavar="FILE.dat", help="write the result as a HALCON pose file")
    p.add_argument("--force", action="store_true", help="replace an existing --write file")
    p.set_defaults(func=_cmd_convert)
    return parser


# ============================================================================================ main
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code (see :data:`EXIT_CODES`)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    want_json = "--json" in argv
    parser = build_parser()

    def fail(code: int, message: str) -> int:
        message = _one_line(message)
        print(f"graphcal: error: {message}", file=sys.stderr, flush=True)
        if want_json:
            print(json.dumps({"exit_code": code, "error": message}), flush=True)
        return code

    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        return fail(EXIT_INPUT, str(exc).removeprefix("graphcal: ").removeprefix("graphcal "))
    except SystemExit as exc:  # --help, --version
        return int(exc.code or 0)
    for key in ("json", "quiet", "debug"):
        if not hasattr(args, key):
            setattr(args, key, False)
    if getattr(args, "func", None) is None:
        return fail(EXIT_INPUT, "a command is required: calibrate, check, demo or convert (see graphcal --help)")
    from graphcal.errors import DegenerateMotionError, GraphcalError, InputError, NotConvergedError, ProjectionError
    from graphcal.io.results import OutputExistsError

    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("", file=sys.stderr)
        return fail(EXIT_INTERRUPTED, "interrupted")
    except Exception as exc:  # noqa: BLE001 - the one place that turns errors into exit codes
        if debug:
            traceback.print_exc()
        if isinstance(exc, OutputExistsError):
            return fail(EXIT_EXISTS, str(exc))
        if isinstance(exc, (NotConvergedError, DegenerateMotionError, ProjectionError)):
            return fail(EXIT_FAILED, f"calibration failed: {exc}")
        if isinstance(exc, InputError):
            return fail(EXIT_INPUT, str(exc))
        if isinstance(exc, GraphcalError):
            return fail(EXIT_FAILED, str(exc))
        if isinstance(exc, _Failed):
            return fail(exc.code, str(exc))
        if isinstance(exc, OSError):
            where = exc.filename or ""
            return fail(EXIT_INPUT, f"{where}: {exc.strerror or exc}" if where else str(exc))
        hint = "" if debug else " (rerun with --debug for the traceback, and please report it)"
        return fail(EXIT_INTERNAL, f"internal error: {type(exc).__name__}: {exc}{hint}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
