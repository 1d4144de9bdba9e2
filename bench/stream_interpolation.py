"""Interpolation error on slow robot streams (issue 18 follow-up): do the sigmas cover it?

Synthetic streams (graphcal.streams.simulate) with a 10 Hz robot stream, a 30 Hz camera, 30 s, target-pose noise
0.1 deg / 0.5 mm, the selection limits relaxed (as a user widens them to keep the samples of a slow robot stream:
``max_rotation_error_deg: 5``, ``max_translation_error: 0.05``). Per trial the 13 errors of the joint fit (X and
Z tangents, the offset) against the truth over the reported sigmas (z), with the robot stream interpolated on the
geodesic alone (``PoseStream(corrected=False)``, the interpolation before this change) and with the bend's
correction (the default), in one interleaved run. Honest sigmas give mean z^2 = 1 and |z| < 2 in 95 % of the
cases. Two motions: the default (rotation up to 30 deg/s, translation up to 0.2 m/s) and a fast one (60 deg/s,
0.5 m/s).

    .venv/bin/python bench/stream_interpolation.py [--trials N] [--seed S]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "bench"))

import gtsam  # noqa: E402
from _machine import cpu_model, load_average  # noqa: E402

from graphcal.pose import invert  # noqa: E402
from graphcal.streams import AlignmentOptions, PoseStream, SelectionLimits, align_streams  # noqa: E402
from graphcal.streams.simulate import make_streams  # noqa: E402

LIMITS = SelectionLimits(max_rotation_error=np.radians(5.0), max_translation_error=0.05)


def _errors(s, robot) -> tuple[np.ndarray, np.ndarray, float]:
    """(13,) z of the joint fit, (13,) errors, largest geodesic bend at the used samples (m)."""
    a = align_streams(s.setup, robot, s.target, AlignmentOptions(search_range=(-0.5, 0.5), limits=LIMITS))
    ex = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(invert(a.x) @ s.x)))
    ez = np.asarray(gtsam.Pose3.Logmap(gtsam.Pose3(invert(a.z) @ s.z)))
    e = np.concatenate([ex, ez, [a.seconds - s.offset]])
    bend = PoseStream(robot.times, robot.poses).bend(s.target.times[a.used] - a.seconds)
    return e / np.sqrt(np.diag(a.covariance.covariance)), e, float(np.max(bend[:, 1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    print(f"machine: {cpu_model()}; load average {load_average()}")
    print(f"{args.trials} trials per motion; 10 Hz robot, 30 Hz camera, 30 s; limits relaxed")
    print("motion     interpolation      mean z^2  |z|<2   X trans err / sd (median)  largest bend (median)")
    for label, rot, trans in (("default", 30.0, 0.2), ("fast", 60.0, 0.5)):
        out: dict = {False: [], True: []}
        for k in range(args.trials):
            s = make_streams(
                args.seed + k,
                robot_rate=10.0,
                camera_rate=30.0,
                offset=None,
                rotation_speed=np.radians(rot),
                translation_speed=trans,
            )
            for corrected in (False, True):  # interleaved: the same streams, the same load
                robot = PoseStream(s.robot.times, s.robot.poses, "robot stream", corrected=corrected)
                out[corrected].append(_errors(s, robot))
        for corrected in (False, True):
            z = np.array([r[0] for r in out[corrected]])
            e = np.array([r[1] for r in out[corrected]])
            ratio = np.median(np.linalg.norm(e[:, 3:6], axis=1) / np.linalg.norm(np.abs(e[:, 3:6] / z[:, 3:6]), axis=1))
            bend = np.median([r[2] for r in out[corrected]])
            name = "geodesic + bend" if corrected else "geodesic alone"
            print(
                f"{label:9s}  {name:17s}  {np.mean(z**2):8.2f}  {100 * np.mean(np.abs(z) < 2):4.0f} %  "
                f"{ratio:12.2f}             {1e3 * bend:6.2f} mm"
            )


if __name__ == "__main__":
    main()
