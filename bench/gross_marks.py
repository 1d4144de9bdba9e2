"""Gross marks (issue 14): the screen's false alarms, its detection rate, and what one gross mark does to a result.

    .venv/bin/python bench/gross_marks.py --quick   # 10 scenes / seeds per case
    .venv/bin/python bench/gross_marks.py           # 50 scenes / seeds per case (the protocol)
    .venv/bin/python bench/gross_marks.py --demo DIR  # also a rendered demo set (graphcal demo's data/moving)

Prints markdown tables (graphcal.gross_marks; docs/quality.md, "Gross marks"):

1. **False alarms on clean data.** ``make_scene(setup, num_images=12, pixel_noise=s, seed)`` for both setups and
   s = 0.2 px and 0.02 px: marks tested, marks screened (the target: none), the largest test statistic of a
   kept mark in sigmas (the threshold is 20), and the screen's sigma against the noise.
2. **Detection.** One mark of a random image moved by d px in a random direction (0.2 px noise, moving camera):
   the share of scenes where exactly that mark is screened, and where any other mark is.
3. **What one gross mark does to the result.** The camera pose of a calibration with one mark moved by d px
   against the clean data's, with the screen (as ``calibrate`` runs) and without it (``calibrate`` with
   ``graphcal.calibration.screen_problem`` replaced by an empty screen, as before the screen): median and
   largest rotation (deg) and translation (mm) change over the seeds, how many calibrations failed (no start
   values: the gross mark pulled its image's PnP pose), and whether a 'gross-mark' error named it.
   With ``--demo DIR`` the same for a rendered demo set (its detected marks, mark 20 of image 4 moved).
4. **The real sets** (../shared/data with examples/datasets/ manifests): images tested, the sigma, the largest
   statistic, marks screened (the target: none) and the screen's time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from dataclasses import replace
from pathlib import Path
from unittest import mock

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from _machine import cpu_model, git_state, load_average  # noqa: E402

from graphcal import calibrate  # noqa: E402
from graphcal.errors import GraphcalError, GraphcalWarning  # noqa: E402
from graphcal.gross_marks import GROSS_SIGMAS, MarkScreen, screen_problem  # noqa: E402
from graphcal.problem import Observation  # noqa: E402
from graphcal.synthetic import make_scene  # noqa: E402

MARK_SETS = (
    "visp_tutorial_eye_in_hand_2022",
    "rct_test_set_10x10_eye_in_hand",
    "rct_test_set_charuco_static_camera",
    "visp_franka_eye_in_hand_2025",
    "visp_franka_eye_to_hand_2025",
)


def moved(problem, image: int, mark: int, delta) -> object:
    obs = list(problem.observations)
    pixels = obs[image].pixels.copy()
    pixels[mark] += delta
    obs[image] = Observation(obs[image].points_cal, pixels)
    return replace(problem, observations=tuple(obs))


def quiet(problem, screen: bool = True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        if screen:
            return calibrate(problem)
        with mock.patch("graphcal.calibration.screen_problem", lambda p: MarkScreen()):
            return calibrate(problem)


def change(a, b, name) -> tuple[float, float]:
    """Rotation (deg) and translation (mm) between two results' pose ``name``."""
    ra, rb = a.poses[name][:3, :3], b.poses[name][:3, :3]
    angle = math.degrees(math.acos(float(np.clip((np.trace(ra.T @ rb) - 1) / 2, -1, 1))))
    return angle, 1000 * float(np.linalg.norm(a.poses[name][:3, 3] - b.poses[name][:3, 3]))


def false_alarms(seeds: int) -> None:
    print("\n### 1. False alarms on clean data (12 images x 49 marks per scene)\n")
    print("| setup | noise px | scenes | marks tested | marks screened | largest statistic (sigmas) | sigma px |")
    print("|---|---|---|---|---|---|---|")
    for setup in ("moving", "stationary"):
        for noise in (0.2, 0.02):
            tested = screened = 0
            largest, scales = [], []
            for seed in range(seeds):
                problem = make_scene(setup, num_images=12, pixel_noise=noise, seed=seed).problem
                screen = screen_problem(problem)
                tested += sum(problem.observations[i].num_points for i in screen.tested)
                screened += len(screen.marks)
                largest.append(screen.largest_sigmas)
                scales.append(screen.scale_px)
            print(f"| {setup} | {noise} | {seeds} | {tested} | {screened} | {max(largest):.2f} "
                  f"(median {np.median(largest):.2f}) | {np.median(scales):.3g} |")  # fmt: skip


def detection(seeds: int) -> None:
    print("\n### 2. Detection: one mark moved by d px (0.2 px noise, moving camera, 12 images)\n")
    print("| d px | d / sigma | exactly that mark screened | another mark screened |")
    print("|---|---|---|---|")
    rng = np.random.default_rng(1)
    for size in (1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 50.0, 700.0):
        hits = others = 0
        ratio = []
        for seed in range(seeds):
            scene = make_scene("moving", num_images=12, pixel_noise=0.2, seed=500 + seed)
            image, mark = int(rng.integers(12)), int(rng.integers(49))
            a = rng.uniform(0, 2 * math.pi)
            screen = screen_problem(moved(scene.problem, image, mark, size * np.array([math.cos(a), math.sin(a)])))
            found = {(m.image, m.mark) for m in screen.marks}
            hits += (image, mark) in found
            others += bool(found - {(image, mark)})
            ratio.append(size / screen.scale_px)
        print(f"| {size:g} | {np.median(ratio):.0f} | {hits}/{seeds} | {others}/{seeds} |")


def effect(seeds: int, demo: Path | None) -> None:
    print("\n### 3. One gross mark: the camera pose's change against the clean data's\n")
    print("| data | d px | seeds | named as 'gross-mark' | without the screen: rot deg median (max), trans mm median "
          "(max) | with the screen: rot deg median (max), trans mm median (max) |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    cases = []
    for setup in ("moving", "stationary"):
        for size in (50.0, 700.0):
            problems = []
            for seed in range(seeds):
                scene = make_scene(setup, num_images=12, pixel_noise=0.2, seed=900 + seed)
                problems.append((scene.problem, moved(scene.problem, seed % 12, (7 * seed) % 49, (size, 0.0))))
            cases.append((f"synthetic {setup}, 0.2 px", size, problems))
    if demo is not None:
        from graphcal.datasets import load_dataset

        problem = load_dataset(demo).problem()
        for size in (50.0, 700.0):
            cases.append((f"rendered {demo.name} ({problem.num_images} images)", size,
                          [(problem, moved(problem, 3, 20, (size, 0.0)))]))  # fmt: skip
    for label, size, problems in cases:
        rows = {True: [], False: []}
        failed = {True: 0, False: 0}
        named = 0
        for clean, dirty in problems:
            x = clean.unknown_names[0]
            reference = quiet(clean)
            for screen in (True, False):
                try:
                    result = quiet(dirty, screen)
                except GraphcalError:  # e.g. no start values: the gross mark pulled its image's PnP pose
                    failed[screen] += 1
                    continue
                rows[screen].append(change(reference, result, x))
                if screen:
                    named += any(d.code == "gross-mark" and d.severity == "error" for d in result.diagnostics)
        cells = []
        for screen in (False, True):
            a = np.array(rows[screen]).reshape(-1, 2)
            cell = "-" if not len(a) else (f"{np.median(a[:, 0]):.3g} ({a[:, 0].max():.3g}), "
                                           f"{np.median(a[:, 1]):.3g} ({a[:, 1].max():.3g})")  # fmt: skip
            cells.append(cell + (f"; {failed[screen]} failed" if failed[screen] else ""))
        print(f"| {label} | {size:g} | {len(problems)} | {named}/{len(problems)} | {cells[0]} | {cells[1]} |")


def real_sets(data: Path) -> None:
    from graphcal.datasets import load_dataset

    print("\n### 4. The real sets\n")
    print("| set | images tested / with marks | marks | sigma px | largest statistic (sigmas) | screened | ms |")
    print("|---|---|---|---|---|---|---|")
    for name in MARK_SETS:
        folder = data / name
        if not folder.is_dir():
            print(f"| {name} | (not found) | | | | | |")
            continue
        problem = load_dataset(folder, manifest=REPO / "examples" / "datasets" / f"{name}.yaml").problem()
        t0 = time.perf_counter()
        screen = screen_problem(problem)
        ms = 1000 * (time.perf_counter() - t0)
        marks = sum(problem.observations[i].num_points for i in problem.mark_images)
        largest = "-" if not screen.tested else f"{screen.largest_sigmas:.2f}"
        scale = "-" if not screen.tested else f"{screen.scale_px:.3g}"
        print(f"| {name} | {len(screen.tested)} / {len(problem.mark_images)} | {marks} | {scale} | {largest} | "
              f"{len(screen.marks)} | {ms:.0f} |")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10 scenes / seeds per case")
    parser.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    parser.add_argument("--demo", type=Path, help="a rendered demo data set (graphcal demo's data/moving)")
    args = parser.parse_args()
    seeds = 10 if args.quick else 50
    print(f"machine: {cpu_model()}; load {load_average()}; {git_state()}; threshold {GROSS_SIGMAS} sigmas")
    t0 = time.perf_counter()
    false_alarms(seeds)
    detection(seeds)
    effect(max(seeds // 5, 3), args.demo)
    real_sets(args.data)
    print(f"\n{time.perf_counter() - t0:.0f} s; load {load_average()}")


if __name__ == "__main__":
    main()
