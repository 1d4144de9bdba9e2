"""Analytic intrinsics Jacobians against the central differences they replace (issue 17).

    .venv/bin/python bench/intrinsics_jacobians.py                      # both sections, 7 repeats
    .venv/bin/python bench/intrinsics_jacobians.py --sections speed --repeats 11

Sections (``--sections``, default both):

* ``sets``: on the ten real sets of ``../shared/data`` (their manifests in ``examples/datasets/``),
  ``graphcal.calibrate(problem)`` (the default: the data choose the model and whether the camera is refined) with the
  cameras' analytic Jacobians and with the central differences (the camera models' analytic form switched off, as a
  user's camera model without one has it): the model chosen, the tests' verdicts (``error_budget.tests``), the
  refined parameters and how far the floats moved: poses, refined parameters (in their standard deviations), the
  tests' statistics (relative) and the cost (the sum of squared pixel residuals; the analytic Jacobian's fixed point
  is the minimum, so it should not be higher);
* ``speed``: CPU time (``time.process_time``) of ``graphcal.calibrate(problem)`` on visp_tutorial_eye_in_hand_2022
  (the default refines its camera), on a 20-image synthetic scene (pinhole camera without distortion, seed 11: the
  camera tests build their Gram matrices, nothing is refined) and on the same scene with a distorted division camera
  and ``refine_intrinsics=True``. Interleaved: each repeat runs every variant once, in turn; medians over the
  repeats. The load average is printed before and after.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from _machine import cpu_model, git_state, load_average  # noqa: E402  (bench/ is the script's folder)

_REPO = Path(__file__).resolve().parents[1]
sys.path.insert(1, str(_REPO))

import graphcal  # noqa: E402
from graphcal.cameras import CameraModel, DivisionCamera, PinholeCamera  # noqa: E402
from graphcal.cameras.halcon_models import _HalconCamera  # noqa: E402
from graphcal.errors import GraphcalError, GraphcalWarning  # noqa: E402
from graphcal.synthetic import make_scene  # noqa: E402

SETS = (
    "visp_tutorial_eye_in_hand_2022",
    "rct_test_set_10x10_eye_in_hand",
    "rct_test_set_charuco_static_camera",
    "visp_franka_eye_in_hand_2025",
    "visp_franka_eye_to_hand_2025",
    "camodocal_example_eye_to_hand",
    "ethz_robot_arm_real_timeseries",
    "moveit_calibration_eye_to_hand_poses",
    "tabb_rwhe_dataset1",
    "visp_tutorial_poses_2018",
)


@contextlib.contextmanager
def differences():
    """The built-in camera models without their analytic parameter Jacobian: the intrinsics batch then takes central
    differences of the projection (what it did before, and what a camera model without the analytic form gets)."""
    saved = {cls: cls.__dict__["parameter_jacobian_planes"] for cls in (PinholeCamera, _HalconCamera)}
    try:
        for cls in saved:
            cls.parameter_jacobian_planes = CameraModel.parameter_jacobian_planes  # type: ignore[method-assign]
        yield
    finally:
        for cls, method in saved.items():
            cls.parameter_jacobian_planes = method  # type: ignore[method-assign]


def calibrate(problem, differenced: bool, **options):
    with differences() if differenced else contextlib.nullcontext():
        return graphcal.calibrate(problem, **options)


# ============================================================================================ sets
def _cost(result) -> float:
    return sum(float((r * r).sum()) for r in result.residuals)


def _verdicts(result) -> tuple:
    budget = result.error_budget
    tests = () if budget is None else tuple((t.label, bool(t.present)) for t in budget.tests)
    refined = () if result.refined_intrinsics is None else result.refined_intrinsics.names
    return result.model, refined, tests


def _moves(a, b) -> dict:
    """How far b's floats are from a's."""
    pose = max(float(np.abs(a.poses[k] - b.poses[k]).max()) for k in a.poses)
    sd = 0.0
    if a.refined_intrinsics is not None:
        ra, rb = a.refined_intrinsics, b.refined_intrinsics
        sd = max(abs(ra.refined[n] - rb.refined[n]) / ra.standard_deviations[n] for n in ra.names)
    stat = 0.0
    if a.error_budget is not None:
        for ta, tb in zip(a.error_budget.tests, b.error_budget.tests):
            if math.isfinite(ta.statistic) and ta.statistic != 0.0:
                stat = max(stat, abs(ta.statistic - tb.statistic) / abs(ta.statistic))
    return {"pose": pose, "sd": sd, "stat": stat, "cost": (_cost(a) - _cost(b)) / max(_cost(b), 1e-300)}


def sets_section(data: Path) -> bool:
    print("## The ten real sets: `calibrate(problem)` (default), analytic Jacobians against central differences\n")
    print("| set | model | refined | tests' verdicts same | max pose move | max refined move (sd) | tests' statistics "
          "(rel) | cost (analytic - differenced) / differenced |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    same_everywhere = True
    for name in SETS:
        folder = data / name
        if not folder.is_dir():
            print(f"| {name} | missing | | | | | | |")
            continue
        problem = graphcal.load_dataset(folder, _REPO / "examples" / "datasets" / f"{name}.yaml").problem()
        try:
            a = calibrate(problem, False)
            b = calibrate(problem, True)
        except GraphcalError as exc:
            print(f"| {name} | {type(exc).__name__}: {exc} | | | | | | |")
            continue
        same = _verdicts(a) == _verdicts(b)
        same_everywhere &= same
        m = _moves(a, b)
        refined = ", ".join(a.refined_intrinsics.names) if a.refined_intrinsics is not None else "-"
        print(f"| {name} | {a.model} | {refined} | {'yes' if same else 'NO: ' + str(_verdicts(b))} | "
              f"{m['pose']:.1e} | {m['sd']:.1e} | {m['stat']:.1e} | {m['cost']:.1e} |")  # fmt: skip
    print()
    return same_everywhere


# ============================================================================================ speed
def _problems(data: Path) -> dict:
    visp = "visp_tutorial_eye_in_hand_2022"
    k = np.array([[1600.0, 0.0, 640.0], [0.0, 1600.0, 512.0], [0.0, 0.0, 1.0]])
    pinhole = PinholeCamera(k, np.zeros(5), 1280, 1024)
    division = DivisionCamera(focus=0.008, kappa=-2000.0, sx=5e-6, sy=5e-6, cx=640.0, cy=512.0, width=1280,
                              height=1024)  # fmt: skip
    return {
        "visp_tutorial_eye_in_hand_2022 (default: camera refined)": (
            graphcal.load_dataset(data / visp, _REPO / "examples" / "datasets" / f"{visp}.yaml").problem(),
            {},
        ),
        "synthetic, 20 images, pinhole (default: camera tested)": (
            make_scene("moving", camera=pinhole, num_images=20, seed=11).problem,
            {},
        ),
        "synthetic, 20 images, division, refine_intrinsics=True": (
            make_scene("moving", camera=division, num_images=20, seed=11).problem,
            {"refine_intrinsics": True},
        ),
    }


def speed_section(data: Path, repeats: int) -> None:
    problems = _problems(data)
    times: dict = {(name, d): [] for name in problems for d in (True, False)}
    for problem, options in problems.values():  # warm-up (imports, caches)
        calibrate(problem, False, **options)
        calibrate(problem, True, **options)
    for _ in range(repeats):
        for name, (problem, options) in problems.items():
            for differenced in (True, False):
                t0 = time.process_time()
                calibrate(problem, differenced, **options)
                times[(name, differenced)].append(time.process_time() - t0)
    print(f"## `calibrate()` CPU time, medians of {repeats} interleaved repeats\n")
    print("| problem | central differences ms | analytic ms | ratio |")
    print("|---|---|---|---|")
    for name in problems:
        before = statistics.median(times[(name, True)])
        after = statistics.median(times[(name, False)])
        print(f"| {name} | {1000 * before:.1f} | {1000 * after:.1f} | {before / after:.2f}x |")
    print()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(_REPO.parent / "shared" / "data"))
    parser.add_argument("--sections", default="sets,speed")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore", GraphcalWarning)
    sections = set(args.sections.split(","))
    print(f"machine: {cpu_model()}; {git_state()}; load average {load_average()}\n")
    ok = True
    if "sets" in sections:
        ok = sets_section(Path(args.data))
    if "speed" in sections:
        speed_section(Path(args.data), args.repeats)
    print(f"load average after: {load_average()}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
