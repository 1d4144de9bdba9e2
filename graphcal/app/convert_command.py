"""``graphcal convert``: the command line of :mod:`graphcal.app.convert` (one pose, or a whole controller table).

Light on purpose: gtsam, scipy and matplotlib are never imported here (docs/architecture.md, "Imports follow the
work"), only the job's modules, inside :func:`run`.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from graphcal.app.terminal import Out
from graphcal.app.verdict import EXIT_OK

__all__ = ["add_parser", "run"]


def add_parser(sub, common: argparse.ArgumentParser, epilog: str) -> None:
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
    p.add_argument("--yaskawa", type=float, nargs=6, metavar="V", help="X Y Z Rx Ry Rz (Yaskawa, degrees)")
    p.add_argument("--ur", type=float, nargs=6, metavar="V", help="x y z rx ry rz (Universal Robots, radians)")
    p.add_argument("--abb", type=float, nargs=7, metavar="V", help="x y z q1 q2 q3 q4 (ABB, quaternion w first)")
    p.add_argument(
        "--table", metavar="FILE", help="convert every row of a controller table (--from FORMAT, --to FORMAT)"
    )
    p.add_argument(
        "--from", dest="table_from", choices=("ur", "kuka", "fanuc", "yaskawa", "abb"), help="--table's format"
    )
    p.add_argument(
        "--to", dest="table_to", help="--table's output: ur, kuka, fanuc, yaskawa, abb, halcon, json_4x4, ros_pose_yaml"
    )
    p.add_argument(
        "--unit",
        choices=("m", "mm"),
        help="length unit of the input (default: the controller's, mm for KUKA, FANUC, Yaskawa, ABB; else m)",
    )
    p.add_argument("--out-unit", choices=("m", "mm"), help="length unit of the output (default: the input's)")
    p.add_argument("--invert", action="store_true", help="invert the pose (HALCON pose_invert)")
    p.add_argument(
        "--type",
        type=int,
        metavar="CODE",
        help="HALCON pose type of the output tuple (0-5, 8-13; default: the input's, else 0)",
    )
    p.add_argument(
        "--write", metavar="FILE", help="write the result as a HALCON pose file (with --table: the table, or a pattern)"
    )
    p.add_argument("--force", action="store_true", help="replace an existing --write file")
    p.set_defaults(func=run)


def _refuse_table_options(args) -> None:
    """--from and --to act on --table only: a single pose is printed in every form (each controller's included), so
    accepting them would let the user believe the output was chosen."""
    from graphcal.errors import InputError

    for flag, value in (("--from", args.table_from), ("--to", args.table_to)):
        if value is not None:
            raise InputError(
                flag,
                f"applies to --table only (got {value!r}); a single pose is printed in every form, each "
                "controller's included (--json has them under 'controllers')",
            )


def run(args) -> int:
    """``graphcal convert``: one pose (or ``--table``, every row of a controller table); the exit code."""
    import numpy as np

    from graphcal import robot
    from graphcal.app.convert import CONTROLLER_ROWS, convert_pose, denoise
    from graphcal.datasets.readers.controllers import CONTROLLER_FORMATS
    from graphcal.io.atomic import OutputExistsError
    from graphcal.pose import PoseType

    out = Out(args)
    if args.write and not Path(args.write).absolute().parent.is_dir():  # a file, or --table's pattern with {i}
        from graphcal.errors import InputError

        raise InputError("--write", f"folder {Path(args.write).parent} does not exist (for {args.write})")
    if args.table is not None:
        from graphcal.app.convert import run_table

        return run_table(args, out)
    _refuse_table_options(args)
    given = _convert_input(args)
    h, described, in_type = given.matrix, given.description, given.pose_type
    if args.invert:
        described += ", inverted"
    out_unit = args.out_unit or given.unit
    out_type = args.type if args.type is not None else (in_type if in_type is not None else 0)
    PoseType.from_code(out_type, name="--type")
    if args.write and os.path.lexists(args.write) and not args.force:
        raise OutputExistsError(args.write, "exists; pass --force to replace it")
    pose = convert_pose(
        h, unit=out_unit, pose_type=out_type, invert=args.invert, write=args.write or None, force=args.force
    )
    q = pose.quaternion_wxyz
    doc = {
        "command": "convert",
        "exit_code": EXIT_OK,
        "input": described,
        "unit": out_unit,
        "matrix": pose.matrix.tolist(),
        "translation": pose.translation,
        "quaternion_wxyz": [float(v) for v in q],
        "quaternion_xyzw": pose.quaternion_xyzw,
        "rotation_vector": [float(v) for v in pose.rotation_vector],
        "rotation_angle_deg": math.degrees(pose.rotation_angle),
        "halcon_pose": pose.halcon_pose,
        "hom_mat3d": pose.hom_mat3d,
        "written": None if pose.written is None else str(pose.written),
    }
    doc["controllers"] = {
        f: {"unit": CONTROLLER_FORMATS[f].unit, "columns": list(CONTROLLER_FORMATS[f].columns), "values": v}
        for f, v in pose.controllers.items()
    }
    # Printed values below 1e-12 of their scale are rounding noise, printed as 0 (docs/cli.md); --json keeps them.
    metres = float(np.linalg.norm(pose.matrix[:3, 3])) * robot.UNITS[out_unit]
    length = max(metres, 1.0) / robot.UNITS[out_unit]  # the pose's length scale, in the output unit

    def numbers(values, scale: float = 1.0, digits: int = 12) -> list[str]:
        return [f"{v:.{digits}g}" for v in denoise(values, scale)]

    out.result(f"input: {described}")
    out.result(f"4x4 matrix [{out_unit}]:")
    for row in pose.matrix:
        cells = denoise(row[:3], 1.0) + denoise(row[3:], length)
        out.result("  [" + ", ".join(f"{v: .12g}" for v in cells) + "]")
    out.result(f"translation [{out_unit}]:      " + " ".join(numbers(pose.matrix[:3, 3], length)))
    out.result("quaternion w x y z:      " + " ".join(numbers(q)))
    out.result("quaternion x y z w:      " + " ".join(numbers(doc["quaternion_xyzw"])))
    out.result(
        "rotation vector [rad]:   "
        + " ".join(numbers(pose.rotation_vector))
        + f"   ({denoise([math.degrees(pose.rotation_angle)], 180.0)[0]:.10g} deg)"
    )
    halcon = numbers(pose.halcon_pose[:3], length) + numbers(pose.halcon_pose[3:6], 180.0)
    out.result(f"HALCON pose (type {out_type}):   [" + ", ".join(halcon) + f", {out_type}]")
    for f, label in CONTROLLER_ROWS.items():
        c, v = CONTROLLER_FORMATS[f], pose.controllers[f]
        scale = max(metres, 1.0) / robot.UNITS[str(c.unit)]
        turn = 180.0 if c.angle_unit == "deg" else 1.0
        out.result(f"{label}:".ljust(37) + " ".join(numbers(v[:3], scale, 15) + numbers(v[3:], turn, 15)))
    if pose.written is not None:
        out.result(f"written: {pose.written}")
    out.emit_json(doc)
    return EXIT_OK


def _convert_input(args):
    """The one pose the options give (a graphcal.app.convert.PoseInput: translation in metres)."""
    from graphcal.app.convert import POSE_FORMS, read_pose
    from graphcal.errors import InputError

    sources = [s for s in POSE_FORMS if getattr(args, s) is not None]
    if len(sources) != 1:
        raise InputError(
            "convert",
            "give exactly one pose: a HALCON pose FILE, --halcon, --matrix, --quaternion, --rotvec, --kuka, "
            f"--fanuc, --yaskawa, --ur or --abb, or a --table (got {', '.join(sources) or 'none'})",
        )
    source = sources[0]
    if source in ("quaternion", "rotvec") and args.translation is None:
        raise InputError(f"--{source}", "needs --translation X Y Z as well")
    if source != "quaternion" and source != "rotvec" and args.translation is not None:
        raise InputError("--translation", f"is only used with --quaternion or --rotvec, not with {source}")
    return read_pose(
        source,
        getattr(args, source),
        unit=args.unit,
        translation=args.translation,
        quaternion_order=args.quaternion_order,
        name=f"--{source}",
    )
