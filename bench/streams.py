"""Streams with a time offset (issue 18): the offset and the hand-eye poses from unsynchronised streams.

Part 1, synthetic (graphcal.streams.simulate): a smooth random robot motion (rotation speeds up to 30 deg/s,
translation speeds up to 0.2 m/s), robot stream at 50-200 Hz, camera at 15-30 Hz, target-pose noise 0.5 mm /
0.1 deg per component, true offsets -200..+200 ms, 30 s per trial. Targets: the offset within 1 ms (median
|error| over the trials) and the hand-eye pose as accurate as with the true offset (ratio of the median errors of
X, estimated offset over true offset, <= 1.1; "true offset" = the same samples, the robot interpolated at the true
times, fitted alone).

Part 2, honest sigmas (graphcal.streams.uncertainty): synthetic streams as in part 1 (offsets -200..+200 ms, 30 s)
with white target noise only, and with a robot error that varies slowly along the path (AR(1), 0.1 deg / 0.5 mm
per component, correlation time 1 s and 3 s) on top; per trial the 13 errors of the joint fit (X and Z tangents,
the offset) against the truth, over the reported sigmas (z) and over the independent-samples (Marginals') sigmas.
Honest sigmas give mean z^2 = 1 and |z| < 2 in 95.4 % of the cases; white noise must keep the Marginals' sigmas.

Part 3, the ETH set (../shared/data/ethz_robot_arm_real_timeseries): the offset with its sigma; the residuals
against nearest-time-stamp pairing on the same samples; the two halves of the recording against each other
(sigmas accounting for errors correlated in time); the blocked cross-check of the calibration.

    .venv/bin/python bench/streams.py [--trials N] [--coverage-trials N] [--seed S] [--no-eth] [--only PART]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

import gtsam  # noqa: E402
from _machine import cpu_model, load_average  # noqa: E402

from graphcal.streams import AlignmentOptions, PoseStream, align_streams, fit_pairs, nearest_pairs  # noqa: E402
from graphcal.streams.simulate import make_streams, pose_error  # noqa: E402

ETH = REPO.parent / "shared" / "data" / "ethz_robot_arm_real_timeseries"
MANIFEST = REPO / "examples" / "datasets" / "ethz_robot_arm_real_timeseries.yaml"


def synthetic(trials: int, seed: int) -> None:
    rows = []
    t0 = time.perf_counter()
    for k in range(trials):
        s = make_streams(seed + k)
        a = align_streams(s.setup, s.robot, s.target, AlignmentOptions(search_range=(-0.5, 0.5)))
        err = a.seconds - s.offset
        # The same samples with the robot interpolated at their true robot times.
        tau = s.target.times[a.used] - s.offset
        x_true_offset, _, _ = fit_pairs(s.setup, s.robot.interpolate(tau), a.cam_H_target, a.pose_sigmas)
        rows.append(
            (
                s.offset,
                s.robot.rate,
                s.target.rate,
                err,
                a.sigma_seconds,
                *pose_error(a.x, s.x),
                *pose_error(x_true_offset, s.x),
            )
        )
    r = np.array(rows)
    seconds = time.perf_counter() - t0
    print(f"## Synthetic: {trials} trials (seed {seed}), {seconds:.0f} s ({seconds / trials:.2f} s per trial)\n")
    print("| quantity | median | 95th percentile | max |")
    print("|---|---|---|---|")
    for name, v in (
        ("|offset error| [ms]", 1e3 * np.abs(r[:, 3])),
        ("offset sigma [ms]", 1e3 * r[:, 4]),
        ("|error| / sigma", np.abs(r[:, 3]) / r[:, 4]),
        ("X rotation error, estimated offset [deg]", np.degrees(r[:, 5])),
        ("X rotation error, true offset [deg]", np.degrees(r[:, 7])),
        ("X translation error, estimated offset [mm]", 1e3 * r[:, 6]),
        ("X translation error, true offset [mm]", 1e3 * r[:, 8]),
    ):
        print(f"| {name} | {np.median(v):.4g} | {np.percentile(v, 95):.4g} | {v.max():.4g} |")
    rot_ratio = np.median(r[:, 5]) / np.median(r[:, 7])
    trans_ratio = np.median(r[:, 6]) / np.median(r[:, 8])
    within = np.mean(np.abs(r[:, 3]) < 3 * r[:, 4])
    print(
        f"\nratio of median X errors (estimated / true offset): rotation {rot_ratio:.3f}, translation "
        f"{trans_ratio:.3f} (target <= 1.1); offset within 3 sigma in {100 * within:.0f} % of the trials\n"
    )
    med = 1e3 * np.median(np.abs(r[:, 3]))
    ok = med < 1.0 and rot_ratio <= 1.1 and trans_ratio <= 1.1
    print(f"targets: median |offset error| {med:.3f} ms (< 1 ms), ratios <= 1.1: {'MET' if ok else 'MISSED'}\n")


def _errors(s, a) -> np.ndarray:
    """(13,) X tangent, Z tangent (right perturbations of the estimate to the truth) and the offset's error."""
    return np.concatenate(
        [
            gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(a.x) @ s.x)),
            gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(a.z) @ s.z)),
            [a.seconds - s.offset],
        ]
    )


def coverage(trials: int, seed: int) -> None:
    groups = (("X rotation", slice(0, 3)), ("X translation", slice(3, 6)), ("Z rotation", slice(6, 9)),
              ("Z translation", slice(9, 12)), ("offset", slice(12, 13)))  # fmt: skip
    cases = (("white target noise", (0.0, 0.0), 1.0), ("+ robot error, 1 s", (np.radians(0.1), 5e-4), 1.0),
             ("+ robot error, 3 s", (np.radians(0.1), 5e-4), 3.0))  # fmt: skip
    print(f"## Honest sigmas: {trials} trials per case (seed {seed})\n")
    print("| case | sigmas | mean z^2: X rot | X trans | Z rot | Z trans | offset | all | \\|z\\| < 2 | "
          "reported / independent sigma (median) | correlation time [s] (median) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for name, error, tau in cases:
        z2, z2_white, ratio, corr = [], [], [], []
        for k in range(trials):
            st = make_streams(seed + k, robot_error=error, error_time=tau)
            a = align_streams(st.setup, st.robot, st.target, AlignmentOptions(search_range=(-0.5, 0.5)))
            e = _errors(st, a)
            c = a.covariance
            z2.append(e**2 / np.diag(c.covariance))
            z2_white.append(e**2 / np.diag(c.white))
            ratio.append(np.median(np.sqrt(c.variance_factors)))
            corr.append(c.correlation_samples / a.target_rate)
        for label, z in (("reported", np.array(z2)), ("independent samples", np.array(z2_white))):
            cells = " | ".join(f"{np.mean(z[:, g]):.2f}" for _, g in groups)
            extra = f"{np.median(ratio):.2f} | {np.median(corr):.2g}" if label == "reported" else "1 | "
            print(f"| {name} | {label} | {cells} | {np.mean(z):.2f} | {100 * np.mean(z < 4):.1f} % | {extra} |")
    seconds = time.perf_counter() - t0
    print(f"\n({seconds:.0f} s; target: reported mean z^2 near 1 and |z| < 2 near 95.4 %; white: ratio 1)\n")


def _rms(res: np.ndarray) -> tuple[float, float]:
    return float(np.degrees(np.sqrt(np.mean(res[:, :3] ** 2)))), float(1e3 * np.sqrt(np.mean(res[:, 3:] ** 2)))


def eth() -> None:
    from graphcal.datasets import load_dataset

    if not ETH.is_dir():
        print(f"## ETH set: not found at {ETH}\n")
        return
    t0 = time.perf_counter()
    a = load_dataset(ETH, manifest=MANIFEST).time_alignment
    print(f"## ETH set ({time.perf_counter() - t0:.1f} s to load and align)\n")
    print(f"- {a.describe()}")
    print(
        f"- offset sigma {1e3 * a.sigma_seconds:.2f} ms (independent samples would say "
        f"{1e3 * a.sigma_seconds_white:.3f} ms); {a.describe_covariance()}"
    )
    opt = AlignmentOptions(search_range=(-0.5, 0.5), drift=True)
    d = align_streams("moving", a.robot, a.target, opt)
    print(f"- with a drift: {d.describe()}")
    _, _, interpolated = fit_pairs("moving", a.base_H_tool, a.cam_H_target, a.pose_sigmas)
    k, gap = nearest_pairs(a.robot, a.times)
    _, _, nearest = fit_pairs("moving", a.robot.poses[k], a.cam_H_target, a.pose_sigmas)
    k2, _ = nearest_pairs(a.robot, a.times, a.seconds)
    _, _, nearest_at = fit_pairs("moving", a.robot.poses[k2], a.cam_H_target, a.pose_sigmas)
    print("\n| pairing of the same samples | RMS rotation [deg] | RMS translation [mm] |")
    print("|---|---|---|")
    for name, res in (
        (f"nearest robot stamp, no offset (up to {1e3 * gap.max():.0f} ms apart)", nearest),
        ("nearest robot stamp at the estimated offset", nearest_at),
        ("interpolated at the estimated offset", interpolated),
    ):
        print(f"| {name} | {_rms(res)[0]:.4f} | {_rms(res)[1]:.4f} |")
    mid = 0.5 * (a.robot.times[0] + a.robot.times[-1])
    halves = []
    for first in (True, False):
        rsel = a.robot.times < mid + 1.0 if first else a.robot.times > mid - 1.0
        tsel = a.target.times < mid + 0.5 if first else a.target.times > mid - 0.5
        halves.append(
            align_streams(
                "moving",
                PoseStream(a.robot.times[rsel], a.robot.poses[rsel], "robot stream"),
                PoseStream(a.target.times[tsel], a.target.poses[tsel], "target stream"),
                AlignmentOptions(search_range=(-0.5, 0.5)),
            )
        )
    h1, h2 = halves
    print("\n| half | offset [ms] | sigma [ms] | independent-samples sigma [ms] | correlation time [s] | samples |")
    print("|---|---|---|---|---|---|")
    for name, h in (("first", h1), ("second", h2), ("whole", a)):
        print(
            f"| {name} | {1e3 * h.seconds:+.2f} | {1e3 * h.sigma_seconds:.2f} | {1e3 * h.sigma_seconds_white:.3f} | "
            f"{h.covariance.correlation_samples / h.target_rate:.2g} | {len(h.used)} |"
        )
    z_offset = abs(h1.seconds - h2.seconds) / np.hypot(h1.sigma_seconds, h2.sigma_seconds)
    diff = gtsam.Pose3.Logmap(gtsam.Pose3(h1.x).between(gtsam.Pose3(h2.x)))
    sig = np.sqrt(np.diag(h1.x_covariance) + np.diag(h2.x_covariance))
    z_x = np.abs(diff) / sig
    white = np.sqrt(np.diag(h1.covariance.white[:6, :6]) + np.diag(h2.covariance.white[:6, :6]))
    print(
        f"\nhalves: offsets differ by {z_offset:.2f} sigma; cam_H_tool differs by "
        f"{np.degrees(np.linalg.norm(diff[:3])):.3f} deg / {1e3 * np.linalg.norm(diff[3:]):.2f} mm, per tangent "
        f"component {', '.join(f'{v:.2f}' for v in z_x)} sigma "
        f"(largest {z_x.max():.2f}; target: all within 3); with independent-samples sigmas the largest is "
        f"{(np.abs(diff) / white).max():.1f}\n"
    )
    # The halves' own correlation fits rest on 28 s each; the cell's correlation is better determined on the whole.
    h1w, h2w = (h.covariance.with_rho(a.covariance.rho) for h in halves)
    sig_w = np.sqrt(np.diag(h1w.covariance[:6, :6]) + np.diag(h2w.covariance[:6, :6]))
    z_off_w = abs(h1.seconds - h2.seconds) / np.sqrt(h1w.covariance[12, 12] + h2w.covariance[12, 12])
    print(
        f"with the whole recording's correlation (rho {a.covariance.rho:.4f} per sample) in both halves: offsets "
        f"{z_off_w:.2f} sigma; cam_H_tool per tangent component {', '.join(f'{v:.2f}' for v in np.abs(diff) / sig_w)} "
        f"sigma (largest {(np.abs(diff) / sig_w).max():.2f})\n"
    )
    _eth_cross_check(a)


def _eth_cross_check(a) -> None:
    """The calibration of the aligned pairs, its covariance from the streams, the blocked cross-check."""
    import warnings

    import graphcal
    from graphcal.streams.uncertainty import sample_blocks, with_stream_covariance
    from graphcal.validation import blocked_leave_out

    problem = graphcal.HandEyeProblem(
        "moving", None, [graphcal.PoseObservation(c) for c in a.cam_H_target], a.base_H_tool
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", graphcal.GraphcalWarning)
        plain = graphcal.calibrate(problem)
        result = with_stream_covariance(plain, a)
        blocks = sample_blocks(a.covariance)
        loo = blocked_leave_out(problem, blocks, result=result)
    ratio = np.nanmedian(loo.jackknife_sigma_ratio)
    plain_ratio = np.nanmedian(loo.jackknife_sigma_ratio * result.covariance.tangent_standard_deviations[:12]
                               / plain.covariance.tangent_standard_deviations[:12])  # fmt: skip
    print(
        f"- blocked cross-check ({len(blocks)} blocks of {min(len(b) for b in blocks)}-{max(len(b) for b in blocks)} "
        f"pairs, {time.perf_counter() - t0:.0f} s): left-out pairs off by {loo.pose_rms[0]:.3f} deg / "
        f"{1e3 * loo.pose_rms[1]:.2f} mm where {loo.predicted_pose_rms[0]:.3f} deg / "
        f"{1e3 * loo.predicted_pose_rms[1]:.2f} mm was expected (ratio {loo.ratio:.2f}); the delete-a-block "
        f"jackknife spreads {ratio:.2f} times the reported sigmas (median over the 12; {plain_ratio:.1f} times the "
        f"independent-samples sigmas); agrees: {loo.agrees}\n"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--coverage-trials", type=int, default=40)
    ap.add_argument("--no-eth", action="store_true")
    ap.add_argument("--only", choices=("offset", "coverage", "eth"))
    args = ap.parse_args()
    print(f"# bench/streams.py\n\nmachine: {cpu_model()}, load average {load_average()}\n")
    if args.only in (None, "offset"):
        synthetic(args.trials, args.seed)
    if args.only in (None, "coverage"):
        coverage(args.coverage_trials, args.seed)
    if args.only in (None, "eth") and not args.no_eth:
        eth()
    print(f"load average at the end: {load_average()}")


if __name__ == "__main__":
    main()
