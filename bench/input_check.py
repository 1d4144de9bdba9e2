"""The input-pose check (issue 14): its speed against the old one, its false alarms, and what it finds.

    .venv/bin/python bench/input_check.py [--quick] [--data ../shared/data] [--sweep]

Four tables, each on the real data sets in ../shared/data (loaded with examples/datasets/<set>.yaml; plate poses by
PnP for image sets, as ``graphcal check`` computes them) and on a 12-image ``graphcal demo`` set per setup:

1. **Speed.** CPU seconds (``time.process_time``, best of the repeats) of the old check
   (bench/_input_check_reference.py: graphcal.input_check before issue 14, one pair at a time, run in this process)
   and of the vectorised one, both with HALCON's typical tolerances (0.05 rad, 5 mm), and of the vectorised one with
   its default tolerances (the data's noise); the ratio old / new at the same tolerances.
2. **False alarms.** What each set gets: the default rule's findings (images named, pairs listed) and the data's
   noise (robust sigmas of the screw-angle and pitch differences, deg and mm); the old check's inconsistent pairs
   at HALCON's typical tolerances for comparison; the robot poses that repeat (graphcal.repeats; the image files
   are not compared here).
3. **Detection.** One robot pose perturbed (a rotation of DEG about a random axis and a shift of MM in a random
   direction, each image in turn or a random sample of them) and two images swapped (random pairs): how often the
   default rule names the right image(s), and how often it names another.
4. **Synthetic sets.** ``graphcal.synthetic.make_scene`` views with pixel noise and Gaussian robot-pose noise
   (known sizes): how often the default rule names an image in a healthy set, and the noise it estimates against
   the noise put in.

``--sweep`` adds table 2 and 3's counts for other values of ``IMAGE_SIGMAS`` (the lead's choice: the threshold at
which an image is named). Numbers are the machine's; docs/quality.md ("The input check") quotes a run.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

import _input_check_reference as reference  # noqa: E402
from _machine import cpu_model, git_state, load_average  # noqa: E402

import graphcal.input_check as input_check  # noqa: E402
from graphcal.datasets import load_dataset  # noqa: E402
from graphcal.errors import GraphcalError, GraphcalWarning  # noqa: E402
from graphcal.initialize import plate_poses  # noqa: E402
from graphcal.repeats import find_repeats  # noqa: E402
from graphcal.transforms import rotation_about_axis  # noqa: E402

MANIFESTS = REPO / "examples" / "datasets"
HALCON = (0.05, 0.005)


def real_sets(data: Path) -> tuple[dict, dict]:
    """(name -> (base_H_tool, cam_H_cal)) of the sets that load, and (name -> why not) of those that do not."""
    poses, refused = {}, {}
    for folder in sorted(p for p in data.iterdir() if p.is_dir()):
        manifest = MANIFESTS / f"{folder.name}.yaml"
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", GraphcalWarning)
                problem = load_dataset(folder, manifest=manifest if manifest.is_file() else None).problem()
                poses[folder.name] = (problem.base_H_tool, plate_poses(problem))
        except GraphcalError as exc:
            refused[folder.name] = f"{type(exc).__name__}: {str(exc)[:90]}..."
    return poses, refused


def demo_sets() -> dict:
    """The two 12-image sets of ``graphcal demo`` (rendered, detected and PnP'd like any data set)."""
    from graphcal.cli import main

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        with contextlib.redirect_stdout(None), contextlib.redirect_stderr(None):
            main(["demo", "--out", f"{tmp}/demo", "--images", "12", "--no-report", "--quiet"])
        for setup in ("moving", "stationary"):
            problem = load_dataset(Path(tmp) / "demo" / "data" / setup).problem()
            out[f"demo {setup} (12 images)"] = (problem.base_H_tool, plate_poses(problem))
    return out


def cpu_time(check, robot, plates, *tolerances, repeats: int) -> float:
    """The least CPU seconds of ``check(robot, plates, *tolerances)`` over the repeats."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        check(robot, plates, *tolerances)
        best = min(best, time.process_time() - t0)
    return best


def speed_table(sets: dict, repeats: int) -> None:
    print("\n## 1. Speed (CPU seconds, best of the repeats; HALCON's tolerances 0.05 rad / 5 mm unless 'default')\n")
    print("| set | images | pairs | before | after | ratio | after, default tolerances |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, (robot, plates) in sets.items():
        m = len(robot)
        old = cpu_time(reference.input_pose_diagnostics, robot, plates, *HALCON, repeats=1 if m > 40 else repeats)
        new = cpu_time(input_check.input_pose_diagnostics, robot, plates, *HALCON, repeats=repeats)
        default = cpu_time(input_check.input_pose_diagnostics, robot, plates, repeats=repeats)
        print(f"| {name} | {m} | {m * (m - 1) // 2} | {old:.3f} | {new:.4f} | {old / new:.0f} | {default:.4f} |")


def findings(robot, plates) -> tuple[list, list, list]:
    """The default rule's named images, listed pairs and other codes."""
    found = input_check.input_pose_diagnostics(robot, plates)
    named = [d.images[0] for d in found if d.code == "input-pose-image"]
    named += [i for d in found if d.code == "input-poses-disagree" for i in d.images]
    pairs = [d.images for d in found if d.code == "input-pose-pair"]
    others = sorted({d.code for d in found} - {"input-pose-image", "input-pose-pair", "input-poses-disagree"})
    return named, pairs, others


def false_alarm_table(sets: dict, refused: dict) -> None:
    print("\n## 2. False alarms: the default rule on the sets as published\n")
    print(
        "| set | images | noise deg | noise mm | images named | pairs listed | other findings | old check: pairs "
        "| repeated robot poses |"
    )
    print("|---|---:|---:|---:|---|---:|---|---:|---|")
    for name, (robot, plates) in sets.items():
        tol = input_check.data_tolerances(robot, plates)
        named, pairs, others = findings(robot, plates)
        old = sum(d.code == "input-pose-pair" for d in reference.input_pose_diagnostics(robot, plates, *HALCON))
        repeats = find_repeats(robot).poses
        print(
            f"| {name} | {len(robot)} | {math.degrees(tol.rotation_noise):.3f} | {1000 * tol.translation_noise:.2f} | "
            f"{', '.join(map(str, named)) or '-'} | {len(pairs)} | {', '.join(others) or '-'} | {old} | "
            f"{'; '.join(', '.join(map(str, g)) for g in repeats) or '-'} |"
        )
    for name, why in refused.items():
        print(f"| {name} | not loadable: {why} | | | | | | | |")


def perturbed(robot, k: int, deg: float, mm: float, rng) -> np.ndarray:
    axis, shift = rng.normal(size=3), rng.normal(size=3)
    delta = np.eye(4)
    delta[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), math.radians(deg))
    delta[:3, 3] = shift / np.linalg.norm(shift) * mm / 1000.0
    out = robot.copy()
    out[k] = out[k] @ delta
    return out


def detection_rows(sets: dict, cases, trials: int, seed: int = 7) -> dict:
    """Per set and case: (right image(s) named, another image named, trials)."""
    rows = {}
    for name, (robot, plates) in sets.items():
        m = len(robot)
        rng = np.random.default_rng(seed)
        clean = set(findings(robot, plates)[0])  # already named as published: not counted as a wrong naming
        for deg, mm in cases:
            ks = range(m) if m <= trials else rng.choice(m, trials, replace=False)
            right = other = 0
            for k in ks:
                named = set(findings(perturbed(robot, int(k), deg, mm, rng), plates)[0])
                right += int(k) in named
                other += bool(named - {int(k)} - clean)
            rows[(name, f"{deg:g} deg / {mm:g} mm")] = (right, other, len(ks))
        swaps = [tuple(rng.choice(m, 2, replace=False)) for _ in range(trials)]
        right = other = 0
        for a, b in swaps:
            swapped = robot.copy()
            swapped[[a, b]] = swapped[[b, a]]
            named = set(findings(swapped, plates)[0])
            right += {int(a), int(b)} <= named
            other += bool(named - {int(a), int(b)} - clean)
        rows[(name, "two images swapped")] = (right, other, len(swaps))
    return rows


def detection_table(sets: dict, cases, trials: int) -> None:
    print("\n## 3. Detection: right image(s) named / another image named, of the trials\n")
    rows = detection_rows(sets, cases, trials)
    kinds = list(dict.fromkeys(k for _, k in rows))
    print("| set | " + " | ".join(kinds) + " |")
    print("|---|" + "---:|" * len(kinds))
    for name in sets:
        cells = [f"{r}/{n} ({o} other)" for r, o, n in (rows[(name, k)] for k in kinds)]
        print(f"| {name} | " + " | ".join(cells) + " |")


def synthetic_table(trials: int) -> None:
    from graphcal.synthetic import make_scene

    print("\n## 4. Synthetic healthy sets: sets with an image named, and the noise found against the noise put in\n")
    print("| setup | images | pixel noise | robot noise (deg, mm) | sets with findings | noise found deg (median) |")
    print("|---|---:|---:|---|---:|---:|")
    for setup in ("moving", "stationary"):
        for m, px, rot_deg, mm in ((8, 0.2, 0.0, 0.0), (15, 0.5, 0.05, 0.2), (30, 0.3, 0.2, 1.0), (15, 0.2, 1.0, 2.0)):
            hits, found = 0, []
            for seed in range(trials):
                scene = make_scene(setup, num_images=m, pixel_noise=px, seed=seed)
                rng = np.random.default_rng(1000 + seed)
                robot = scene.problem.base_H_tool.copy()
                for k in range(m):
                    noise = np.eye(4)
                    noise[:3, :3] = rotation_about_axis(*_random_rotation(rng, math.radians(rot_deg)))
                    noise[:3, 3] = rng.normal(scale=mm / 1000.0, size=3)
                    robot[k] = robot[k] @ noise
                plates = plate_poses(scene.problem)
                named, pairs, _ = findings(robot, plates)
                hits += bool(named or pairs)
                found.append(math.degrees(input_check.data_tolerances(robot, plates).rotation_noise))
            print(f"| {setup} | {m} | {px} | {rot_deg}, {mm} | {hits}/{trials} | {np.median(found):.3f} |")


def _random_rotation(rng, sigma: float):
    """An axis and an angle whose rotation vector has independent N(0, sigma^2) components."""
    v = rng.normal(scale=sigma, size=3) if sigma > 0 else np.array([0.0, 0.0, 0.0])
    angle = float(np.linalg.norm(v))
    return (v / angle if angle > 0 else np.array([0.0, 0.0, 1.0])), angle


def sweep_table(sets: dict, cases, trials: int) -> None:
    print("\n## Sweep: IMAGE_SIGMAS (images named in the published sets; detection right/other of the trials)\n")
    kept = input_check.IMAGE_SIGMAS
    try:
        for value in (3.0, 4.0, 5.0, 7.5):
            input_check.IMAGE_SIGMAS = value
            clean = {name: findings(*poses)[0] for name, poses in sets.items()}
            rows = detection_rows(sets, cases, trials)
            right = sum(r for r, _, _ in rows.values())
            other = sum(o for _, o, _ in rows.values())
            total = sum(n for _, _, n in rows.values())
            named = "; ".join(f"{k}: {v}" for k, v in clean.items() if v) or "none"
            print(f"- IMAGE_SIGMAS = {value:g}: named as published: {named}; detection {right}/{total}, other {other}")
    finally:
        input_check.IMAGE_SIGMAS = kept


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and trials")
    parser.add_argument("--sweep", action="store_true", help="also the IMAGE_SIGMAS sweep")
    args = parser.parse_args()
    repeats, trials = (1, 10) if args.quick else (3, 40)
    print(f"# bench/input_check.py: {git_state()}; {cpu_model()}; load {load_average()}")
    print(
        f"default rule: PAIR_SIGMAS {input_check.PAIR_SIGMAS:g}, IMAGE_SIGMAS {input_check.IMAGE_SIGMAS:g}, noise "
        f"floor {math.degrees(input_check.MIN_ROTATION_NOISE):.3g} deg / {1000 * input_check.MIN_TRANSLATION_NOISE:g}"
        f" mm, ceiling {math.degrees(input_check.HALCON_ROTATION_TOLERANCE):.3g} deg / "
        f"{1000 * input_check.HALCON_TRANSLATION_TOLERANCE:g} mm"
    )
    sets, refused = real_sets(args.data)
    sets.update(demo_sets())
    cases = ((5.0, 20.0), (15.0, 50.0))
    speed_table(sets, repeats)
    false_alarm_table(sets, refused)
    detection_table(sets, cases, trials)
    synthetic_table(5 if args.quick else 20)
    if args.sweep:
        sweep_table(sets, cases, trials)
    print(f"\nload after: {load_average()}")


if __name__ == "__main__":
    main()
