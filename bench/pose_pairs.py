"""Pose-pair input against OpenCV: the regression protocol of OpenCV's test_calibration_hand_eye.cpp.

The path of issue 6, item 3: images (or 3D sensors) that give the plate pose instead of marks, calibrated with
graphcal's pose-observation factors (sigmas estimated from the residuals) and with OpenCV's five
``calibrateHandEye`` methods, on the same noisy pose pairs. Protocol (reference/peers.md, Part C, item 1):

- 100 trials x 10 poses, eye-in-hand;
- true cam2gripper (tool_H_cam): rotation 10-50 deg about a random axis, translation 0.05-0.5 per axis with a random
  sign; target2base (base_H_cal): 5-85 deg, 0.5-3.5; gripper2base (base_H_tool): 5-45 deg, 0.5-1.5;
- noise: target2cam rotation vector sigma 0.002 rad, translation sigma 0.005; gripper2base rotation vector sigma
  0.001 rad, translation sigma 0.001 (lengths in the protocol's unit, read as metres);
- OpenCV's pass bounds on the cam2gripper error: |d rvec| <= 2e-2 (TSAI, PARK, HORAUD) or 1e-2 (ANDREFF,
  DANIILIDIS), |d t| <= 5e-2.

    .venv/bin/python bench/pose_pairs.py [--quick] [--trials N] [--seed S]
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import warnings
from pathlib import Path

import cv2
import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from graphcal import HandEyeProblem, calibrate  # noqa: E402
from graphcal.errors import GraphcalWarning  # noqa: E402
from graphcal.problem import PoseObservation  # noqa: E402

OPENCV = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
BOUND_RVEC = {"TSAI": 2e-2, "PARK": 2e-2, "HORAUD": 2e-2, "ANDREFF": 1e-2, "DANIILIDIS": 1e-2, "graphcal": 2e-2}
BOUND_T = 5e-2


def _pose(rng, deg_range, trans_range) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = math.radians(rng.uniform(*deg_range))
    h = np.eye(4)
    h[:3, :3] = cv2.Rodrigues(axis * angle)[0]
    h[:3, 3] = rng.uniform(*trans_range, 3) * rng.choice([-1.0, 1.0], 3)
    return h


def _noisy(h, rot_sigma, trans_sigma, rng) -> np.ndarray:
    rvec = cv2.Rodrigues(h[:3, :3])[0].ravel() + rng.normal(0, rot_sigma, 3)
    out = np.eye(4)
    out[:3, :3] = cv2.Rodrigues(rvec)[0]
    out[:3, 3] = h[:3, 3] + rng.normal(0, trans_sigma, 3)
    return out


def trial(rng, poses: int = 10) -> dict:
    tool_H_cam = _pose(rng, (10, 50), (0.05, 0.5))
    base_H_cal = _pose(rng, (5, 85), (0.5, 3.5))
    base_H_tool = np.array([_pose(rng, (5, 45), (0.5, 1.5)) for _ in range(poses)])
    cam_H_cal = np.array([np.linalg.inv(tool_H_cam) @ np.linalg.inv(t) @ base_H_cal for t in base_H_tool])
    meas_cam = np.array([_noisy(c, 0.002, 0.005, rng) for c in cam_H_cal])
    meas_robot = np.array([_noisy(t, 0.001, 0.001, rng) for t in base_H_tool])
    out = {}
    for name, flag in OPENCV.items():
        r, t = cv2.calibrateHandEye(
            [h[:3, :3] for h in meas_robot],
            [h[:3, 3:4] for h in meas_robot],
            [h[:3, :3] for h in meas_cam],
            [h[:3, 3:4] for h in meas_cam],
            method=flag,
        )
        est = np.eye(4)
        est[:3, :3], est[:3, 3] = r, np.ravel(t)
        out[name] = est
    problem = HandEyeProblem("moving", None, [PoseObservation(c) for c in meas_cam], meas_robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GraphcalWarning)
        result = calibrate(problem)
    out["graphcal"] = np.linalg.inv(result.poses["cam_H_tool"])
    errors = {}
    for name, est in out.items():
        d_rvec = np.linalg.norm(cv2.Rodrigues(est[:3, :3])[0].ravel() - cv2.Rodrigues(tool_H_cam[:3, :3])[0].ravel())
        d_t = np.linalg.norm(est[:3, 3] - tool_H_cam[:3, 3])
        errors[name] = (d_rvec, d_t)
    return errors


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="20 trials")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=24871)
    args = ap.parse_args(argv)
    n = 20 if args.quick else args.trials
    rng = np.random.default_rng(args.seed)
    rows = [trial(rng) for _ in range(n)]
    print(f"OpenCV regression protocol, {n} trials x 10 poses, seed {args.seed}; cam2gripper errors")
    print(
        f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
        f"numpy {np.__version__}, OpenCV {cv2.__version__}"
    )
    print()
    print("| method | median |d rvec| | 95th | median |d t| | 95th | pass rate (OpenCV bounds) |")
    print("|---|---|---|---|---|---|")
    for name in list(OPENCV) + ["graphcal"]:
        r = np.array([row[name][0] for row in rows])
        t = np.array([row[name][1] for row in rows])
        ok = np.mean((r <= BOUND_RVEC[name]) & (t <= BOUND_T))
        label = "graphcal (pose observations, estimated sigmas)" if name == "graphcal" else f"OpenCV {name}"
        print(
            f"| {label} | {np.median(r):.2e} | {np.percentile(r, 95):.2e} | {np.median(t):.2e} | "
            f"{np.percentile(t, 95):.2e} | {100 * ok:.0f} % |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
