"""``graphcal plan``: the robot poses to take, from a rough setup (no images yet) or from the images so far.

    graphcal plan ROUGH.yaml --out DIR [--poses N] [--format F] [--render]
    graphcal plan DATASET --next 4 [--manifest M] [--candidates FILE] [--dof 6|5|4] [--out DIR]
                          [--box XMIN XMAX YMIN YMAX ZMIN ZMAX | --setup ROUGH.yaml]

A rough setup (a YAML file with ``graphcal_plan: 1``, :mod:`graphcal.planning.rough_setup`) gives the first N
poses, written as a robot pose file (``--format``: :data:`POSE_WRITERS`), and with ``--render`` the image the
camera should see at each, to check before moving the robot. A data set is calibrated (with its honest error
budget) and the next poses proposed; the command says when more images no longer help (the predicted gain of
the next image below :data:`graphcal.planning.GAIN_THRESHOLD`), which camera-pose parameter is the weakest,
and, for candidate sets of robots that cannot turn freely (``--dof 4``, ``--dof 5``, or ``--candidates``),
which parameters no choice of poses can determine. docs/planning.md.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # numpy is imported where a plan is made: `graphcal --help` builds this parser without it
    import numpy as np

__all__ = ["add_parser", "run", "POSE_WRITERS", "PoseWriter", "write_poses"]


def _write_halcon(poses: np.ndarray, folder: Path, force: bool) -> list[Path]:
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.pose import matrix_to_halcon_pose

    (folder / "robot_poses").mkdir(parents=True, exist_ok=True)
    return [
        write_halcon_pose_file(
            matrix_to_halcon_pose(h, 0), folder / "robot_poses" / f"base_H_tool-{i + 1}.dat", overwrite=force
        )
        for i, h in enumerate(poses)
    ]


def _write_json_4x4(poses: np.ndarray, folder: Path, force: bool) -> list[Path]:
    from graphcal.io.atomic import write_atomic

    document = {"transform": "base_H_tool", "unit": "m", "poses": [h.tolist() for h in poses]}
    return [write_atomic(folder / "base_H_tool.json", json.dumps(document, indent=1) + "\n", overwrite=force)]


@dataclass(frozen=True)
class PoseWriter:
    """A robot pose file format: ``files(n)`` the paths (relative to the output folder) it writes for n poses,
    ``write(base_H_tool (n, 4, 4) metres, folder, force) -> paths``."""

    files: Callable[[int], list]
    write: Callable[[np.ndarray, Path, bool], list]


#: Robot pose file writers by ``--format`` name. The hook for controller formats (issue 12): add an entry, and
#: ``--format`` offers it.
def _controller_writer(fmt: str) -> PoseWriter:
    """A controller's table (docs/datasets.md, "Your robot"): one CSV row per pose in its own units and order."""

    def write(poses: np.ndarray, folder: Path, force: bool) -> list[Path]:
        from graphcal.datasets.readers.controllers import write_controller_table

        return [write_controller_table(folder / f"robot_poses_{fmt}.csv", poses, fmt, overwrite=force)]

    return PoseWriter(lambda n: [f"robot_poses_{fmt}.csv"], write)


def _write_ros_pose_yaml(poses: np.ndarray, folder: Path, force: bool) -> list[Path]:
    from graphcal.datasets.readers.ros import write_ros_pose_yaml

    return [write_ros_pose_yaml(folder / "robot_poses_ros.yaml", poses, overwrite=force)]


POSE_WRITERS = {
    "halcon_pose": PoseWriter(lambda n: [f"robot_poses/base_H_tool-{i + 1}.dat" for i in range(n)], _write_halcon),
    "json_4x4": PoseWriter(lambda n: ["base_H_tool.json"], _write_json_4x4),
    **{fmt: _controller_writer(fmt) for fmt in ("ur", "kuka", "fanuc", "yaskawa", "abb")},
    "ros_pose_yaml": PoseWriter(lambda n: ["robot_poses_ros.yaml"], _write_ros_pose_yaml),
}


def write_poses(poses: np.ndarray, folder: Path, form: str, force: bool) -> list[Path]:
    """Write the planned robot poses (n, 4, 4) into ``folder`` in the format ``form`` (:data:`POSE_WRITERS`)."""
    import numpy as np

    from graphcal.errors import InputError

    if form not in POSE_WRITERS:
        raise InputError("--format", f"must be one of {', '.join(POSE_WRITERS)}, got {form!r}")
    folder.mkdir(parents=True, exist_ok=True)
    return POSE_WRITERS[form].write(np.asarray(poses, dtype=float), folder, force)


def add_parser(sub, common, epilog: str) -> None:
    """Register ``graphcal plan``."""
    import argparse

    p = sub.add_parser(
        "plan",
        parents=[common],
        help="plan robot poses: the first ones from a rough setup, or the next ones for a data set",
        description="From a rough setup (YAML with graphcal_plan: 1): the first robot poses, written as a pose "
        "file, optionally with the images the camera should see. From a data set: calibrate the images so far and "
        "propose the next poses, the predicted gain, the weakest parameter (docs/planning.md).",
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("source", metavar="SETUP_OR_DATASET", help="a rough-setup YAML file, or a data set")
    p.add_argument("--manifest", metavar="FILE", help="a manifest to apply to DATASET (its paths start there)")
    p.add_argument("--next", type=int, default=4, metavar="N", help="data set: how many next poses (default 4)")
    p.add_argument("--poses", type=int, metavar="N", help="rough setup: how many poses (default: the file's)")
    p.add_argument(
        "--objective",
        choices=("points", "a-optimal", "d-optimal"),
        default="points",
        help="what to minimise (default points: the error of camera points mapped into the base)",
    )
    p.add_argument(
        "--candidates",
        metavar="FILE",
        help="data set: the robot poses the robot can reach (JSON: a list of 4x4 base_H_tool, metres, or "
        "{'poses': [...]}); default: views of the plate from a 40 degree cone at the current estimate",
    )
    p.add_argument(
        "--dof",
        type=int,
        choices=(6, 5, 4),
        default=6,
        help="data set, without --candidates: the robot's degrees of freedom (4: SCARA, turns about base z only; "
        "5: and tilts about the tool x axis); default 6",
    )
    p.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX", "ZMIN", "ZMAX"),
        help="data set: propose only poses whose flange is inside this box (base frame, metres)",
    )
    p.add_argument(
        "--setup",
        metavar="ROUGH.yaml",
        help="data set: propose only poses inside the workspace box and orientation cone of this rough setup",
    )
    p.add_argument("--out", metavar="DIR", help="write the planned poses (and --render images) into DIR")
    p.add_argument("--format", default="halcon_pose", help=f"pose file format: {', '.join(POSE_WRITERS)}")
    p.add_argument("--render", action="store_true", help="also render the image the camera should see at each pose")
    p.add_argument("--force", action="store_true", help="replace earlier files in --out")
    p.add_argument("--seed", type=int, default=0, help="seed of the candidate views (default 0)")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run ``graphcal plan``; returns the exit code."""
    from graphcal.errors import InputError

    if args.format not in POSE_WRITERS:
        raise InputError("--format", f"must be one of {', '.join(POSE_WRITERS)}, got {args.format!r}")
    for name in ("next", "poses"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise InputError(f"--{name}", f"must be at least 1, got {value}")
    if args.render and not args.out:
        raise InputError("--render", "needs --out DIR (where the images go)")
    source = Path(args.source)
    if not source.exists():
        raise InputError(str(source), "no such rough-setup file or data set")
    if _is_rough_setup(source):
        for flag, value in (("--box", args.box), ("--setup", args.setup)):
            if value is not None:
                raise InputError(flag, f"is for `graphcal plan DATASET --next N`; the rough setup {source} has its "
                                 "own workspace and orientation keys")  # fmt: skip
        return _run_rough(args, source)
    if args.box is not None and args.setup is not None:
        raise InputError("--box", "give --box or --setup (whose workspace is a box), not both")
    return _run_dataset(args, source)


def _is_rough_setup(path: Path) -> bool:
    if not path.is_file() or path.suffix.lower() not in (".yaml", ".yml"):
        return False
    try:
        head = path.read_bytes()[:4096].decode("utf-8", errors="replace")
    except OSError:
        return False
    return any(line.strip().startswith("graphcal_plan:") for line in head.splitlines())


def _say(args, text: str = "") -> None:
    if not args.json:
        print(text, flush=True)


def _run_rough(args, path: Path) -> int:
    from graphcal.planning.rough_setup import plan_first_poses, read_rough_setup

    rough = read_rough_setup(path)
    _check_out(args, args.poses or rough.count)
    poses, plan = plan_first_poses(rough, count=args.poses, objective=args.objective, seed=args.seed)
    written = _write_outputs(args, poses, rough.model, rough.plate)
    _say(args, f"planned {len(poses)} poses from the rough setup {path} ({int(plan.usable.sum())} candidates usable)")
    asked = args.poses or rough.count
    if len(poses) < asked:  # fewer views than asked fit the workspace and the cone: the user should know
        print(
            f"warning: {asked} poses were asked, but only {len(poses)} candidate views fit the workspace and the "
            "orientation cone: widen orientation.cone_deg (degrees) or the workspace box for more",
            file=sys.stderr,
            flush=True,
        )
    _print_plan(args, plan, poses)
    _say_written(args, written)
    document = _plan_document(plan, poses, "rough-setup", written)
    if args.json:
        print(json.dumps(document, indent=1), flush=True)
    return 0


def _say_written(args, written: list[str]) -> None:
    if written:
        _say(args, f"wrote {len(written)} file{'s' if len(written) != 1 else ''} into {args.out}: "
             + ", ".join(written[:4]) + (", ..." if len(written) > 4 else ""))  # fmt: skip


def _run_dataset(args, source: Path) -> int:
    from graphcal.app.common import run_calibration
    from graphcal.datasets import load_dataset
    from graphcal.planning.suggest import model_from_result, plan_poses

    _check_out(args, args.next)
    dataset = load_dataset(source, args.manifest)
    if dataset.is_pose_pairs:  # the planner predicts what the camera would see of the plate's marks
        from graphcal.errors import InputError

        raise InputError(
            "DATASET",
            f"{source} holds pose pairs (measured target poses, no images): planning the next poses needs images "
            "of the plate's marks and their camera; plan from a rough setup instead (docs/planning.md)",
        )
    problem = dataset.problem()
    workspace = _workspace(args, problem.setup)
    result = run_calibration(problem, {}, start=dataset.start)
    from graphcal.planning.usability import plate_outline

    outline = plate_outline(dataset.target) if dataset.target is not None else None
    model, _, _ = model_from_result(problem, result, outline)
    candidates = _candidates(args, model, problem, workspace)
    plan = plan_poses(problem, candidates, args.next, objective=args.objective, result=result, outline=outline)
    poses = candidates[plan.indices]
    written = _write_outputs(args, poses, model, dataset.target)
    _say(
        args,
        f"{dataset.name}: {problem.num_images} images calibrated ({result.model} error model); "
        f"{int(plan.usable.sum())} of {len(candidates)} candidates usable"
        + ("" if workspace is None else f" (all inside the workspace: {workspace.describe()})"),
    )
    _print_plan(args, plan, poses)
    current = _current_sigmas(args, result)
    _say_written(args, written)
    document = _plan_document(plan, poses, "dataset", written)
    document["current"] = current
    document["workspace"] = None if workspace is None else {
        "min": workspace.box[0].tolist(),
        "max": workspace.box[1].tolist(),
        "cone_deg": None if workspace.cone is None else math.degrees(workspace.cone),
    }  # fmt: skip
    # A calibration with error-severity findings (an image that does not belong to its pose, ...) is a doubtful
    # point to plan from: the plan is shown, and the exit code says not to trust it (as calibrate's would).
    errors = [d for d in result.diagnostics if d.severity == "error"]
    document["calibration_errors"] = [d.message for d in errors]
    for d in errors:
        print(f"error: the calibration of the images so far: {d.message}; the plan starts from it", file=sys.stderr)
    if args.json:
        print(json.dumps(document, indent=1), flush=True)
    from graphcal.app.verdict import EXIT_DIAGNOSED

    return EXIT_DIAGNOSED if errors else 0


def _workspace(args, setup: str):
    """The --box or --setup workspace (:class:`graphcal.planning.workspace.Workspace`), or None."""
    from graphcal.errors import InputError
    from graphcal.planning.workspace import Workspace, box_from_bounds

    if args.box is not None:
        return Workspace(box_from_bounds(args.box, "--box"))
    if args.setup is None:
        return None
    from graphcal.planning.rough_setup import read_rough_setup

    path = Path(args.setup)
    if not path.is_file():
        raise InputError("--setup", f"{path} is not a file (a rough setup, graphcal_plan: 1)")
    rough = read_rough_setup(path)
    if rough.model.setup != setup:
        raise InputError("--setup", f"{path} is a {rough.model.setup} camera's setup; the data set's camera is {setup}")
    return rough.workspace


#: Candidate views drawn per batch, and batches at most, when a workspace keeps only some of them.
_VIEWS, _BATCHES = 2000, 5


def _candidates(args, model, problem, workspace=None) -> np.ndarray:
    import numpy as np

    from graphcal.errors import InputError
    from graphcal.planning.information import check_candidates
    from graphcal.planning.views import cone_views, reduced_dof_candidates

    if args.candidates:
        cands = check_candidates(_read_candidates(Path(args.candidates)), f"--candidates {args.candidates}")
        return _inside(cands, workspace, args)

    def draw(k: int) -> np.ndarray:
        if args.dof == 6:
            return cone_views(model, _VIEWS, 40.0, seed=args.seed + k)
        return reduced_dof_candidates(model, problem.base_H_tool, _VIEWS, args.dof, seed=args.seed + k)

    cands = draw(0)
    if len(cands) == 0:
        raise InputError("--dof", "no candidate pose shows the whole plate at the current estimate")
    if workspace is None:
        return cands
    # Views are drawn around the plate, not in the box: more batches until _VIEWS are inside (or _BATCHES drawn).
    inside, drawn = int(workspace.contains(cands).sum()), [cands]
    for k in range(1, _BATCHES):
        if inside >= _VIEWS:
            break
        more = draw(k)
        inside += int(workspace.contains(more).sum())
        drawn.append(more)
    return _inside(np.concatenate(drawn), workspace, args)[:_VIEWS]


def _inside(cands: np.ndarray, workspace, args) -> np.ndarray:
    """The candidates inside ``workspace`` (all without one); InputError naming the option when none is."""
    if workspace is None:
        return cands
    ok = workspace.contains(cands)
    if not ok.any():
        from graphcal.errors import InputError
        from graphcal.planning.workspace import describe_box

        t = cands[:, :3, 3]
        span = describe_box(t.min(axis=0), t.max(axis=0))
        in_box = int(workspace.in_box(cands).sum())
        why = f"{in_box} have the flange in the box but none the tool z axis in the cone" if in_box else (
            f"their flange positions span {span}")  # fmt: skip
        raise InputError(
            "--box" if args.box is not None else "--setup",
            f"none of {len(cands)} candidate poses is inside the workspace ({workspace.describe()}): {why}; "
            "check the box (base frame, metres)",
        )
    return cands[ok]


def _read_candidates(path: Path) -> Any:
    import numpy as np

    from graphcal.errors import FileFormatError

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror or exc})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FileFormatError(path, f"is not JSON ({exc})") from None
    poses = doc.get("poses") if isinstance(doc, dict) else doc
    if not isinstance(poses, list):
        raise FileFormatError(path, "must hold a list of 4x4 base_H_tool matrices (metres), or {'poses': [...]}")
    return np.asarray(poses, dtype=float) if _rectangular(poses) else poses


def _rectangular(poses: list) -> bool:
    import numpy as np

    try:
        return np.asarray(poses, dtype=float).ndim == 3
    except (TypeError, ValueError):
        return False


def _write_outputs(args, poses: np.ndarray, model, plate) -> list[str]:
    if not args.out:
        return []
    from graphcal.errors import InputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("--out", f"{out} exists and is not a folder")
    if args.render and plate is None:
        raise InputError("--render", "the data set has no plate to render")
    _check_out(args, len(poses))
    images = _render(poses, model, plate, out, args.force) if args.render else []
    return [str(p) for p in write_poses(poses, out, args.format, args.force)] + images


def _check_out(args, count: int) -> None:
    """Refuse files of ``count`` planned poses already in --out (without --force): before the planning's work, and
    again just before writing."""
    if not args.out or args.force:
        return
    out = Path(args.out)
    names = POSE_WRITERS[args.format].files(count)
    names += [f"expected/image-{i + 1}.png" for i in range(count)] if args.render else []
    in_the_way = [out / n for n in names if (out / n).exists() or (out / n).is_symlink()]
    if in_the_way:
        from graphcal.io.atomic import OutputExistsError

        raise OutputExistsError(
            in_the_way[0],
            f"is in the way ({len(in_the_way)} of the {len(names)} planned files exist already): pass --force "
            "to replace them, or choose another --out",
        )


def _render(poses, model, plate, out: Path, force: bool) -> list[str]:
    import cv2

    from graphcal.io.atomic import check_target
    from graphcal.plates import render

    folder = out / "expected"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, c in enumerate(model.plate_in_camera(poses)):
        target = check_target(folder / f"image-{i + 1}.png", force, "--out")
        ok, data = cv2.imencode(".png", render(plate, model.camera, c))
        if not ok:
            raise OSError(f"cannot encode {target}")
        from graphcal.io.atomic import write_atomic

        write_atomic(target, data.tobytes(), overwrite=force, parameter="--out")
        paths.append(str(target))
    return paths


def _print_plan(args, plan, poses: np.ndarray) -> None:
    from graphcal.planning import GAIN_THRESHOLD
    from graphcal.pose import matrix_to_halcon_pose

    if args.json:
        return
    what = {
        "points": "point-mapping error (RMS over the working volume)",
        "a-optimal": "A-optimal size",
        "d-optimal": "D-optimal size",
    }[plan.objective]
    if plan.prior_images:
        _say(args, f"predicted {what}: {1000 * plan.sizes[0]:.3g} mm with the images so far")
    else:
        _say(args, f"predicted {what} after each pose:")
    _say(args, "  (base_H_tool as a HALCON pose of type 0: t in mm, r the angles of Rx Ry Rz in deg)")
    for k, (i, h) in enumerate(zip(plan.indices, poses)):
        pose = matrix_to_halcon_pose(h, 0)
        # From nothing, the first two images cannot determine the hand-eye pose: their sizes are the planner's
        # ridge, not a prediction (docs/planning.md, "The selection").
        undetermined = not plan.prior_images and k < 2
        size = "not determined yet" if undetermined else f"{1000 * plan.sizes[k + 1]:.3g} mm"
        gain = f" ({100 * plan.gains[k]:.1f} % lower)" if (k > 2 or plan.prior_images) and not undetermined else ""
        _say(
            args,
            f"  pose {k + 1} (candidate {int(i)}): base_H_tool t = ({1000 * pose[0]:.1f}, {1000 * pose[1]:.1f}, "
            f"{1000 * pose[2]:.1f}) mm, r = ({pose[3]:.1f}, {pose[4]:.1f}, {pose[5]:.1f}) deg -> {size}{gain}",
        )
    sig = plan.sigmas
    _say(
        args,
        "predicted camera-pose sigmas after these poses: rotation "
        + ", ".join(f"{math.degrees(v):.3g}" for v in sig["rotation"])
        + " deg, translation "
        + ", ".join(f"{1000 * v:.3g}" for v in sig["translation"])
        + " mm",
    )
    _say(args, f"weakest parameter: {plan.weakest}")
    if plan.prior_images and plan.saturated:
        _say(
            args,
            f"more images no longer help: the next image lowers the predicted error by less than "
            f"{100 * GAIN_THRESHOLD:.0f} %",
        )
    for text in plan.beyond_candidates:
        print(
            f"note: these candidate poses alone cannot determine {text}; the images so far do: keep them",
            file=sys.stderr,
            flush=True,
        )
    for text in plan.undetermined:
        print(
            f"warning: no choice of these candidate poses can determine {text}: it is held at its start value; "
            "give it from a measurement",
            file=sys.stderr,
            flush=True,
        )


def _current_sigmas(args, result) -> dict:
    """The calibration's own camera-pose sigmas beside the prediction (printed; returned for --json), and what its
    covariance includes that the prediction leaves out (docs/planning.md, "The model")."""
    import numpy as np

    from graphcal.planning.suggest import result_sigmas

    sig, left_out = result_sigmas(result)
    rotation, translation = np.degrees(sig["rotation"]), 1000 * sig["translation"]
    _say(
        args,
        "the calibration of the images so far: rotation " + ", ".join(f"{v:.3g}" for v in rotation)
        + " deg, translation " + ", ".join(f"{v:.3g}" for v in translation) + " mm",
    )  # fmt: skip
    refined = (
        f", not the uncertainty of the camera parameters this calibration refined ({result.model} error model): "
        "expect the sigmas after these poses larger than predicted"
        if left_out
        else ""
    )
    _say(args, "  (the prediction holds the camera model: it counts pixel noise and the per-image error the "
         f"calibration found{refined}; docs/planning.md, \"The model\")")  # fmt: skip
    return {
        "rotation_deg": rotation.tolist(),
        "translation_mm": translation.tolist(),
        "left_out_of_prediction": list(left_out),
    }


def _plan_document(plan, poses: np.ndarray, mode: str, written: list[str]) -> dict:
    import numpy as np

    from graphcal.planning import GAIN_THRESHOLD

    return {
        "command": "plan",
        "mode": mode,
        "objective": plan.objective,
        "indices": [int(i) for i in plan.indices],
        "base_H_tool": [h.tolist() for h in poses],
        "predicted_mm": [1000 * float(v) for v in plan.sizes],
        "gains": [float(v) for v in plan.gains],
        "gain_threshold": GAIN_THRESHOLD,
        "saturated": plan.saturated,
        "weakest": plan.weakest,
        "sigmas": {
            "rotation_deg": np.degrees(plan.sigmas["rotation"]).tolist(),
            "translation_mm": (1000 * plan.sigmas["translation"]).tolist(),
        },
        "undetermined": list(plan.undetermined),
        "beyond_candidates": list(plan.beyond_candidates),
        "usable_candidates": int(plan.usable.sum()),
        "prior_images": plan.prior_images,
        "written": written,
    }
