"""Real data: every set in ../shared/data through load_dataset -> calibrate -> leave-one-image-out.

Each set is loaded with its shipped manifest, examples/datasets/<set name>.yaml (a folder without one is loaded as
it is: its own graphcal.yaml, or a recognised layout).

Prints one row per data set: setup, images used / failed, reprojection RMS, leave-one-image-out RMS of
graphcal and of OpenCV PARK on the same marks, the distance to the published reference (where one exists),
the error model the data chose, and the reported uncertainty (1-sigma of the camera pose from the covariance, every
component of the error budget included; for pose-pair sets also the estimated rotation / translation sigmas of
the pose observations).

    .venv/bin/python bench/real_data.py [--data ../shared/data] [--robust] [SET ...]

A published reference is not the truth (ViSP minimises a pose-chain error; on real data the optima differ by
millimetres): leave-one-image-out prediction is the measure that needs no reference.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphcal.calibration import calibrate  # noqa: E402
from graphcal.datasets import load_dataset, reference_errors  # noqa: E402
from graphcal.errors import GraphcalError, GraphcalWarning  # noqa: E402
from graphcal.validation import leave_one_out  # noqa: E402

MANIFESTS = REPO / "examples" / "datasets"


def shipped_manifest(folder: Path) -> Path | None:
    """The repository's manifest for a published set (examples/datasets/<folder name>.yaml), if there is one."""
    path = MANIFESTS / f"{folder.name}.yaml"
    return path if path.is_file() else None


def camera_sigmas(result) -> tuple[float, float]:
    """1-sigma of the camera pose (rotation deg, translation mm): sqrt of the trace of its tangent covariance."""
    cov = result.covariance
    sd = cov.tangent
    cam = slice(6, 12)  # plate first, then camera (graphcal.quality.Covariance)
    block = sd[cam, cam]
    return math.degrees(math.sqrt(max(np.trace(block[:3, :3]), 0.0))), 1e3 * math.sqrt(
        max(np.trace(block[3:, 3:]), 0.0)
    )


def rct_criteria(dataset, result) -> dict:
    """RCT's acceptance numbers with RCT's definitions (industrial_calibration's extrinsic_hand_eye test).

    sqrt(final_cost_per_obs): Ceres' cost (half the sum of squared residuals) divided by the number of
    residuals (2 per mark), square-rooted, pixels. pos/ori_diff_mean: mean over images of the difference between
    the calibrated camera <- target pose and a per-image PnP pose (translation of inv(chain) * pnp, metres;
    angle, degrees). ``result`` is the calibration with the camera as given (``model='pixel-noise'``).
    """
    from graphcal.initialize import plate_poses

    problem = dataset.problem()
    res = np.concatenate([r for r in result.residuals if len(r)])
    cost = 0.5 * float(np.sum(res**2))
    per_obs = cost / res.size
    x_name, z_name = problem.unknown_names
    chain = result.poses[x_name] @ problem.chain_middles @ result.poses[z_name]
    pnp = plate_poses(problem)
    pos, ori = [], []
    for c, p in zip(chain, pnp):
        d = np.linalg.inv(c) @ p
        pos.append(float(np.linalg.norm(d[:3, 3])))
        cosang = np.clip((np.trace(c[:3, :3].T @ p[:3, :3]) - 1) / 2, -1, 1)
        ori.append(math.degrees(math.acos(cosang)))
    return {
        "sqrt_cost_per_obs": math.sqrt(per_obs),
        "pos_diff_mean": float(np.mean(pos)),
        "ori_diff_mean": float(np.mean(ori)),
    }


def run(folder: Path, robust: bool) -> dict:
    row: dict = {"set": folder.name}
    t0 = time.perf_counter()
    try:
        ds = load_dataset(folder, manifest=shipped_manifest(folder))
    except GraphcalError as exc:
        row["error"] = str(exc)
        return row
    row["setup"] = ds.setup
    row["used"] = len(ds.used_images())
    row["failed"] = len(ds.failures)
    row["pose_pairs"] = ds.is_pose_pairs
    options = {"robust": "huber"} if robust else {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GraphcalWarning)
        result = calibrate(ds.problem(), **options)
    row["warnings"] = [str(w.message) for w in caught]
    row["converged"] = result.converged
    row["rms_px"] = result.rms_pixels if not ds.is_pose_pairs else math.nan
    row["sigma_cam"] = camera_sigmas(result)
    if result.pose_sigmas is not None:
        row["pose_sigmas"] = (math.degrees(result.pose_sigmas[0]), 1e3 * result.pose_sigmas[1])
    row["reference"] = reference_errors(result.poses, ds.reference)
    if not ds.is_pose_pairs and ds.problem().num_images >= 4:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GraphcalWarning)
            row["loo_graphcal"] = leave_one_out(ds.problem(), "graphcal", **options).rms
            row["loo_park"] = leave_one_out(ds.problem(), "opencv-park").rms
    if folder.name.startswith("rct_"):
        # RCT's criteria are defined for RCT's model: the camera as given (the PnP poses use it too).
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GraphcalWarning)
            row["rct"] = rct_criteria(ds, calibrate(ds.problem(), model="pixel-noise", **options))
    row["model"] = result.model
    row["seconds"] = time.perf_counter() - t0
    row["poses"] = result.poses
    return row


def fmt_row(r: dict) -> str:
    if "error" in r:
        return f"| {r['set']} | - | - | - | - | - | - | load: {r['error'][:140]} |"
    loo = "-"
    if "loo_graphcal" in r:
        ratio = r["loo_park"] / r["loo_graphcal"]
        loo = f"{r['loo_graphcal']:.3f} vs {r['loo_park']:.3f} ({ratio:.2f}x)"
    ref = "; ".join(f"{k}: {a:.3f} deg, {1e3 * t:.2f} mm" for k, (a, t) in r["reference"].items()) or "-"
    sig = f"cam {r['sigma_cam'][0]:.3f} deg, {r['sigma_cam'][1]:.2f} mm"
    if "pose_sigmas" in r:
        sig += f"; poses {r['pose_sigmas'][0]:.3f} deg, {r['pose_sigmas'][1]:.2f} mm"
    rms = "-" if math.isnan(r["rms_px"]) else f"{r['rms_px']:.3f}"
    return (
        f"| {r['set']} | {r['setup']} | {r['used']} / {r['failed']} | {r.get('model', '-')} | {rms} | {loo} | {ref} "
        f"| {sig} |"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sets", nargs="*", help="data-set folder names (default: all)")
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    ap.add_argument("--robust", action="store_true", help="calibrate with robust='huber'")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"no data at {args.data}", file=sys.stderr)
        return 1
    folders = [args.data / s for s in args.sets] if args.sets else sorted(p for p in args.data.iterdir() if p.is_dir())
    print(
        "| set | setup | images used / failed | error model | reproj. RMS px | leave-one-out RMS px graphcal vs PARK | "
        "distance to published reference | reported 1-sigma |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for folder in folders:
        r = run(folder, args.robust)
        rows.append(r)
        print(fmt_row(r), flush=True)
    print()
    for r in rows:
        if "rct" in r:
            c = r["rct"]
            print(
                f"{r['set']}: RCT criteria sqrt(final_cost_per_obs) = {c['sqrt_cost_per_obs']:.3f} px (< 1.5), "
                f"pos_diff_mean = {1e3 * c['pos_diff_mean']:.2f} mm (< 20), ori_diff_mean = {c['ori_diff_mean']:.3f} "
                "deg (< 3)"
            )
        for w in r.get("warnings", []):
            print(f"{r['set']}: warning: {w[:200]}")
        if "seconds" in r:
            print(f"{r['set']}: {r['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
