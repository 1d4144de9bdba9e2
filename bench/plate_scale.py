"""The plate-scale check (graphcal.plate_scale): false alarms, detection rates, and the real sets' scales.

Synthetic: graphcal.synthetic.make_scene scenes (both setups, 20 images, 0.2 px pixel noise) with robot-pose
errors (none; 0.02 deg / 0.2 mm; 0.05 deg / 0.5 mm per axis, right perturbation of each given robot pose) and the
plate declared at ``f`` times its true size (f = 1: healthy). Per row: how often the rule names the scale
('plate-scale' diagnostic), the median z, how often the truth ``1 / f`` lies within 2 sigma of the estimate, and
(on the flagged trials) the camera pose's error against the truth before and after a re-fit with the plate
declared at the measured scale.

Real: the ten sets of ../shared/data with their shipped manifests (examples/datasets), default options: the
measured scale, its sigma, z, the model and the diagnostic.

    python bench/plate_scale.py [--trials 25] [--sections synthetic,real]
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import graphcal.calibration as calibration  # noqa: E402
from graphcal import HandEyeProblem, Observation, calibrate  # noqa: E402
from graphcal.synthetic import make_scene  # noqa: E402
from graphcal.transforms import exp_se3  # noqa: E402

_seen: list = []
_original = calibration.plate_scale


def _recording(fit, assessment):
    found = _original(fit, assessment)
    _seen.append(found)
    return found


calibration.plate_scale = _recording

NOISES = ((0.0, 0.0), (0.02, 0.2e-3), (0.05, 0.5e-3))  # robot-pose error per axis: deg, m
FACTORS = (1.0, 0.997, 0.99, 0.98, 0.95)  # declared plate size / true size


def _pose_error(result, truth) -> float:
    """The camera pose's translation error against the truth, mm."""
    name = result.unknown_names[0]
    return 1000.0 * float(np.linalg.norm(result.poses[name][:3, 3] - truth[name][:3, 3]))


def _error_in_sigmas(result, truth) -> float:
    """The camera pose's translation error over its total sigma (the result's covariance)."""
    sigma = 1000.0 * math.sqrt(max(float(np.trace(result.covariance.tangent[9:12, 9:12])), 0.0))
    return _pose_error(result, truth) / sigma


def _trial(setup: str, noise: tuple, factor: float, seed: int, refit: bool) -> dict:
    scene = make_scene(setup, num_images=20, seed=seed, pixel_noise=0.2)
    rng = np.random.default_rng(1000 + seed)
    poses = np.asarray(scene.problem.base_H_tool)
    m = len(poses)
    xi = np.concatenate([rng.normal(0, math.radians(noise[0]), (m, 3)), rng.normal(0, noise[1], (m, 3))], axis=1)
    noisy = poses @ exp_se3(xi)
    obs = [Observation(o.points_cal * factor, o.pixels) for o in scene.problem.observations]
    problem = HandEyeProblem(setup, scene.problem.camera, obs, noisy)
    _seen.clear()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = calibrate(problem)
    found = _seen[-1]
    named = [d for d in result.diagnostics if d.code == "plate-scale"]
    row = {"flag": bool(named), "error": any(d.severity == "error" for d in named),
           "sigmas": _error_in_sigmas(result, scene.truth), "z": found.z if found else math.nan, "model": result.model,
           "covered": found is not None and abs(found.scale - 1 / factor) < 2 * found.sigma,
           "before": _pose_error(result, scene.truth), "after": math.nan}  # fmt: skip
    if refit and row["flag"]:
        fixed = [Observation(o.points_cal * found.scale, o.pixels) for o in obs]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            again = calibrate(HandEyeProblem(setup, problem.camera, fixed, noisy))
        row["after"] = _pose_error(again, scene.truth)
    return row


def synthetic(trials: int) -> None:
    print("| setup | robot error (deg / mm) | plate declared | named (error) | median z | truth within 2 sigma | "
          "camera error / its sigma: median, max of the not named | models | camera error before -> after "
          "re-fit (mm, median) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for setup in ("moving", "stationary"):
        for noise in NOISES:
            for factor in FACTORS:
                rows = [_trial(setup, noise, factor, seed, refit=seed < 5) for seed in range(trials)]
                flagged = sum(r["flag"] for r in rows)
                models = sorted({r["model"] for r in rows})
                after = [r["after"] for r in rows if not math.isnan(r["after"])]
                before = [r["before"] for r in rows if not math.isnan(r["after"])]
                fix = f"{np.median(before):.3g} -> {np.median(after):.3g}" if after else "-"
                missed = [r["sigmas"] for r in rows if not r["flag"]]
                worst = f"{max(missed):.2f}" if missed else "-"
                errors = sum(r["error"] for r in rows)
                covered = sum(r["covered"] for r in rows)
                print(f"| {setup} | {noise[0]} / {1000 * noise[1]:.1f} | x {factor} | {flagged}/{trials} ({errors}) | "
                      f"{np.nanmedian([r['z'] for r in rows]):.2f} | {covered}/{trials} | "
                      f"{np.median([r['sigmas'] for r in rows]):.2f}, {worst} | {', '.join(models)} | {fix} |",
                      flush=True)  # fmt: skip


def real() -> None:
    from graphcal.datasets import load_dataset

    print("| set | model | scale | sigma | z | diagnostic |")
    print("|---|---|---|---|---|---|")
    for manifest in sorted((REPO / "examples" / "datasets").glob("*.yaml")):
        folder = REPO.parent / "shared" / "data" / manifest.stem
        ds = load_dataset(folder, manifest=manifest)
        _seen.clear()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = calibrate(ds.problem())
        found = _seen[-1] if _seen else None
        codes = [f"{d.code} ({d.severity})" for d in result.diagnostics if d.code.startswith("plate-scale")]
        if found is None:
            print(f"| {manifest.stem} | {result.model} | - | - | - | {codes} |", flush=True)
            continue
        print(f"| {manifest.stem} | {result.model} | {found.scale:.5f} | {found.sigma:.5f} | {found.z:.2f} | "
              f"{', '.join(codes) or '-'} |", flush=True)  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=25)
    parser.add_argument("--sections", default="real,synthetic")
    args = parser.parse_args()
    sections = args.sections.split(",")
    if "real" in sections:
        real()
    if "synthetic" in sections:
        synthetic(args.trials)


if __name__ == "__main__":
    main()
