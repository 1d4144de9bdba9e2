"""The embedded default job: synthesise both setups, calibrate each through both APIs, compare with the truth.

``make demo`` runs :func:`run_demo`. Everything is made here (no files needed): a 1280 x 1024 division-model
camera, the 7 x 7 HALCON plate at 12.5 mm, 18 robot poses, 0.2 px mark noise.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from graphcal.app.facade import facade_poses, halcon_facade
from graphcal.calibration import calibrate
from graphcal.pose import matrix_to_halcon_pose, rotation_angle
from graphcal.synthetic import make_scene

__all__ = ["run_demo"]


def _pose_line(name: str, h: np.ndarray) -> str:
    pose = matrix_to_halcon_pose(h, 0)
    t = ", ".join(f"{1000 * v:9.3f}" for v in pose[:3])
    r = ", ".join(f"{v:9.4f}" for v in pose[3:6])
    return f"  {name:<11} t = [{t}] mm   r (gba) = [{r}] deg"


def _errors(h: np.ndarray, truth: np.ndarray) -> str:
    rot = np.degrees(rotation_angle(h[:3, :3], truth[:3, :3]))
    trans = 1000 * np.linalg.norm(h[:3, 3] - truth[:3, 3])
    return f"rotation {rot:.5f} deg, translation {trans:.4f} mm"


def run_demo(num_images: int = 18, pixel_noise: float = 0.2, seed: int = 2026, out: Callable[[str], None] = print):
    """Run the demo and return ``{setup: Result}`` of the Pythonic calibrations.

    Parameters
    ----------
    num_images : int
        Robot poses (images) per setup.
    pixel_noise : float
        Gaussian mark noise, pixels.
    seed : int
    out : callable
        Where the lines go (default ``print``).
    """
    results = {}
    for offset, setup in enumerate(("moving", "stationary")):
        scene = make_scene(setup, num_images=num_images, pixel_noise=pixel_noise, seed=seed + offset)
        problem = scene.problem
        x_name, z_name = problem.unknown_names
        label = "moving camera (eye-in-hand)" if setup == "moving" else "stationary camera (eye-to-hand)"
        out(
            f"== {label}: {problem.num_images} images x {problem.observations[0].num_points} marks, "
            f"{pixel_noise} px noise, {type(problem.camera).__name__}"
        )

        t0 = time.perf_counter()
        result = calibrate(problem)  # start values from the closed form
        dt = time.perf_counter() - t0
        out(
            f"Pythonic API  calibrate(problem): {result.iterations} iterations, {result.stop_reason}, {1000 * dt:.1f} "
            "ms"
        )
        for name in (x_name, z_name):
            out(_pose_line(name, result.poses[name]))
        out("  error history, RMS reprojection [px]: " + " ".join(f"{e:.4g}" for e in result.history_pixels))
        out("  error history, RMS line of sight [mm]: " + " ".join(f"{1000 * e:.4g}" for e in result.history_metres))
        for name in (x_name, z_name):
            out(f"  error of {name} against the truth: {_errors(result.poses[name], scene.truth[name])}")

        # The same data through HALCON's operator, from the Pythonic result's start values.
        t0 = time.perf_counter()
        base_pose, cam_pose, num_errors = halcon_facade(problem, result.start)
        dt = time.perf_counter() - t0
        out(f"HALCON facade hand_eye_calibration(..., 'CountIterations', 15): {1000 * dt:.1f} ms")
        out(f"  BaseFinalPose = [{', '.join(f'{v:.6g}' for v in base_pose)}]")
        out(f"  CamFinalPose  = [{', '.join(f'{v:.6g}' for v in cam_pose)}]")
        out("  NumErrors [m] = [" + ", ".join(f"{e:.3g}" for e in num_errors) + "]")
        for name, h in facade_poses(problem, base_pose, cam_pose).items():
            out(f"  error of {name} against the truth: {_errors(h, scene.truth[name])}")
        out("")
        results[setup] = result
    return results
