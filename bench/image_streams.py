"""Image streams (issue 18): the offset and the hand-eye poses from time-stamped images and a robot stream.

Per trial (graphcal.streams.simulate_images): 22 rendered 320 x 256 images of a HALCON 7x7 plate at 8 Hz over
3.5 s, a 100 Hz robot stream, rotation up to about 30 deg/s, a random offset in -200..+200 ms. Loaded as a data
set (detection, PnP, the alignment), calibrated on the marks, the offset estimated on the marks and its sigma
propagated (graphcal.streams.image_pairs.fit_offset_on_marks). Columns: the offset's error and sigma, of the PnP
poses' alignment and final (from the marks, or the PnP poses' when the marks cannot tell); the largest
|error / sigma| over the 6 tangent components of each hand-eye pose (the final result's error), with the first
calibration's covariance (the offset held at the PnP poses', "held") and the final one, the offset's sigma added
("+offset"); the camera pose's error with the estimated offset over its
error with the robot interpolated at the true offset (same images).

    .venv/bin/python bench/image_streams.py [--trials N] [--setup moving|stationary]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

from _machine import load_average  # noqa: E402

from graphcal import calibrate, load_dataset  # noqa: E402
from graphcal.errors import GraphcalWarning  # noqa: E402
from graphcal.problem import HandEyeProblem  # noqa: E402
from graphcal.streams.image_pairs import _pose_delta, fit_offset_on_marks  # noqa: E402
from graphcal.streams.simulate import pose_error  # noqa: E402
from graphcal.streams.simulate_images import write_image_stream_folder  # noqa: E402


def trial(setup: str, seed: int, folder: Path) -> dict:
    offset = float(np.random.default_rng(1000 + seed).uniform(-0.2, 0.2))
    truth = write_image_stream_folder(folder, setup, offset=offset, seed=seed, stamps="file_names")
    t0 = time.perf_counter()
    ds = load_dataset(folder)
    a = ds.time_alignment
    problem = ds.problem()
    held = calibrate(problem)
    fit = fit_offset_on_marks(held, problem, a, lambda p, s: calibrate(p, start=s, model=held.model))
    result, final = fit.result, fit.alignment
    seconds = time.perf_counter() - t0
    at_truth = HandEyeProblem(
        setup, problem.camera, list(problem.observations), a.robot_poses(truth.offset)[a.used],
        image_names=problem.image_names,
    )  # fmt: skip
    ideal = calibrate(at_truth, model=held.model)
    z_held, z_with = [], []
    for k, name in enumerate(result.covariance.names):
        d = _pose_delta(result.poses[name], truth.truth[name])
        z_held.append(np.max(np.abs(d / held.covariance.tangent_standard_deviations[6 * k : 6 * k + 6])))
        z_with.append(np.max(np.abs(d / result.covariance.tangent_standard_deviations[6 * k : 6 * k + 6])))
    cam = result.unknown_names[0]
    err = pose_error(result.poses[cam], truth.truth[cam])
    err_ideal = pose_error(ideal.poses[cam], truth.truth[cam])
    return {
        "offset": offset,
        "pnp_error": a.seconds - offset,
        "pnp_sigma": a.sigma_seconds,
        "error": final.seconds - offset,
        "sigma": final.sigma_seconds,
        "source": final.source,
        "used": len(a.used),
        "images": len(ds.image_names),
        "model": held.model,
        "z_held": max(z_held),
        "z_with": max(z_with),
        "ratio_rot": err[0] / max(err_ideal[0], 1e-12),
        "ratio_trans": err[1] / max(err_ideal[1], 1e-12),
        "seconds": seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=6)
    parser.add_argument("--setup", choices=["moving", "stationary"], action="append")
    args = parser.parse_args()
    warnings.simplefilter("ignore", GraphcalWarning)
    print(f"load average {load_average()}")
    for setup in args.setup or ["moving", "stationary"]:
        print(f"\n{setup}")
        print("| seed | true offset ms | PnP poses: error ms, sigma ms | final: error ms, sigma ms, from | images used "
              "| model | max z held | max z +offset | cam error ratio rot / trans | s |")  # fmt: skip
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        rows = []
        for seed in range(args.trials):
            with tempfile.TemporaryDirectory() as tmp:
                r = trial(setup, seed, Path(tmp) / "set")
            rows.append(r)
            print(
                f"| {seed} | {1e3 * r['offset']:+.1f} | {1e3 * r['pnp_error']:+.3f}, {1e3 * r['pnp_sigma']:.3f} | "
                f"{1e3 * r['error']:+.3f}, {1e3 * r['sigma']:.3f}, {r['source']} | "
                f"{r['used']} / {r['images']} | {r['model']} | {r['z_held']:.2f} | {r['z_with']:.2f} | "
                f"{r['ratio_rot']:.2f} / {r['ratio_trans']:.2f} | {r['seconds']:.1f} |",
                flush=True,
            )
        errs = np.abs([r["error"] for r in rows])
        pnp = np.abs([r["pnp_error"] for r in rows])
        print(
            f"median |offset error| {1e3 * np.median(errs):.3f} ms (max {1e3 * errs.max():.3f}; PnP poses' "
            f"{1e3 * np.median(pnp):.3f}, max {1e3 * pnp.max():.3f}); max z with the "
            f"offset's sigma {max(r['z_with'] for r in rows):.2f}; median cam error ratio rot "
            f"{np.median([r['ratio_rot'] for r in rows]):.2f}, trans {np.median([r['ratio_trans'] for r in rows]):.2f}"
        )


if __name__ == "__main__":
    main()
