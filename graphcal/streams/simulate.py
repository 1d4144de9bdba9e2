"""Synthetic streams with a known offset: a smooth random robot motion, a robot stream and a noisy target stream.

For tests and bench/streams.py. The robot's tool turns along a sum of slow sines (rotation vector) and moves along
another (translation), scaled so that the largest rotation and translation speeds are the ones asked for.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gtsam
import numpy as np

from graphcal.pose import invert
from graphcal.streams.stream import PoseStream

__all__ = ["SyntheticStreams", "make_streams", "pose_error", "write_stream_folder"]


@dataclass(frozen=True)
class SyntheticStreams:
    """Two streams and their truth.

    Attributes
    ----------
    setup : str
    robot : PoseStream
        base_H_tool on the robot clock.
    target : PoseStream
        cam_H_target (noisy) on the camera clock.
    offset : float
        The true offset, camera clock minus robot clock, s.
    x, z : (4, 4) float
        The true hand-eye poses (moving: cam_H_tool, base_H_cal; stationary: cam_H_base, tool_H_cal).
    """

    setup: str
    robot: PoseStream
    target: PoseStream
    offset: float
    x: np.ndarray
    z: np.ndarray


def _motion(rng, duration, rotation_speed, translation_speed):
    """Functions t -> base_H_tool (4x4) of a smooth random motion with the given largest speeds (rad/s, m/s)."""
    freqs = rng.uniform(0.05, 0.3, size=(2, 3, 3))  # (rot/trans, axis, sine)
    phases = rng.uniform(0, 2 * np.pi, size=(2, 3, 3))
    amps = rng.uniform(0.5, 1.0, size=(2, 3, 3))

    def wave(kind, t, scale):
        arg = 2 * np.pi * freqs[kind][None] * np.asarray(t)[:, None, None] + phases[kind][None]
        return scale * np.sum(amps[kind][None] * np.sin(arg), axis=2)

    r0 = gtsam.Rot3.Expmap(rng.normal(size=3) * 0.3).matrix() @ np.diag([1.0, -1.0, -1.0])
    grid = np.arange(0.0, duration, 1e-3)

    def poses(t, rs, ts):
        rv, tr = wave(0, t, rs), wave(1, t, ts)
        out = np.tile(np.eye(4), (len(t), 1, 1))
        for k in range(len(t)):
            out[k, :3, :3] = r0 @ gtsam.Rot3.Expmap(rv[k]).matrix()
        out[:, :3, 3] = np.array([0.5, 0.0, 0.6]) + tr
        return out

    # Scale the amplitudes until the largest speeds are the ones asked for (the rotation's is not linear in it).
    rs, ts = 0.3, 0.05
    for _ in range(4):
        p = poses(grid, rs, ts)
        rot = np.array(
            [np.linalg.norm(gtsam.Rot3.Logmap(gtsam.Rot3(a[:3, :3].T @ b[:3, :3]))) for a, b in zip(p[:-1], p[1:])]
        )
        trans = np.linalg.norm(np.diff(p[:, :3, 3], axis=0), axis=1)
        rs *= rotation_speed / (rot.max() / 1e-3)
        ts *= translation_speed / (trans.max() / 1e-3)
    return lambda t: poses(np.asarray(t, dtype=float), rs, ts)


def make_streams(
    seed: int,
    *,
    setup: str = "moving",
    offset: float | None = None,
    robot_rate: float | None = None,
    camera_rate: float | None = None,
    duration: float = 30.0,
    rotation_speed: float = np.radians(30.0),
    translation_speed: float = 0.2,
    rotation_noise: float = np.radians(0.1),
    translation_noise: float = 5e-4,
    drift: float = 0.0,
    robot_epoch: float = 1000.0,
    robot_error: tuple = (0.0, 0.0),
    error_time: float = 1.0,
) -> SyntheticStreams:
    """Synthetic streams: robot at ``robot_rate`` Hz (default random 50-200), camera at ``camera_rate`` (15-30),
    true ``offset`` s (default random -0.2..0.2), target-pose noise per component (rad, m), clock ``drift`` (s/s).

    ``robot_error`` (rotation rad, translation m, per component) adds an error correlated in time to the robot
    stream, as a robot's kinematic error that varies slowly along the path: the recorded ``base_H_tool`` is the
    true one times ``Exp(e(t))`` (tool frame), ``e`` a stationary AR(1) process with correlation time
    ``error_time`` s (``corr(e(t), e(t + dt)) = exp(-dt / error_time)``) and those standard deviations.

    The robot clock starts at ``robot_epoch`` s; the camera records from 1 s after the robot stream starts to 1 s
    before it ends (robot time), so every sample can be interpolated.
    """
    rng = np.random.default_rng(seed)
    offset = float(rng.uniform(-0.2, 0.2)) if offset is None else float(offset)
    robot_rate = float(rng.uniform(50, 200)) if robot_rate is None else float(robot_rate)
    camera_rate = float(rng.uniform(15, 30)) if camera_rate is None else float(camera_rate)
    motion = _motion(rng, duration + 1.0, rotation_speed, translation_speed)
    t_robot = np.arange(0.0, duration, 1.0 / robot_rate)
    recorded = motion(t_robot)
    if any(v > 0 for v in robot_error):
        rho = float(np.exp(-1.0 / (robot_rate * error_time)))
        sig = np.array([robot_error[0]] * 3 + [robot_error[1]] * 3, dtype=float)
        err_rng = np.random.default_rng([seed, 1])  # (its own draws: the rest of the streams stay the same)
        e = err_rng.normal(size=6) * sig
        for k in range(len(recorded)):
            if k:
                e = rho * e + np.sqrt(1 - rho**2) * err_rng.normal(size=6) * sig
            recorded[k] = recorded[k] @ gtsam.Pose3.Expmap(e).matrix()
    robot = PoseStream(robot_epoch + t_robot, recorded, "robot stream")
    x = gtsam.Pose3(gtsam.Rot3.Expmap(rng.normal(size=3) * 0.5), rng.normal(size=3) * 0.05).matrix()
    z = gtsam.Pose3(
        gtsam.Rot3.Expmap(rng.normal(size=3) * 0.5), np.array([0.5, 0.0, 0.0]) + rng.normal(size=3) * 0.05
    ).matrix()
    # Camera samples at robot times; their stamps on the camera clock.
    t_cam = np.arange(1.0, duration - 1.0, 1.0 / camera_rate) + rng.uniform(0, 1.0 / camera_rate)
    b = motion(t_cam)
    middles = np.linalg.inv(b) if setup == "moving" else b
    noisy = []
    for a in middles:
        c = gtsam.Pose3(x @ a @ z)
        xi = np.concatenate([rng.normal(size=3) * rotation_noise, rng.normal(size=3) * translation_noise])
        noisy.append(c.compose(gtsam.Pose3.Expmap(xi)).matrix())
    stamps = robot_epoch + t_cam + offset + drift * (t_cam - t_cam.mean())
    target = PoseStream(stamps, np.array(noisy), "target stream")
    return SyntheticStreams(setup, robot, target, offset, x, z)


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(rotation rad, translation m) between two poses."""
    d = invert(a) @ b
    return float(np.linalg.norm(gtsam.Rot3.Logmap(gtsam.Rot3(d[:3, :3])))), float(np.linalg.norm(a[:3, 3] - b[:3, 3]))


def _csv_rows(times, poses) -> str:
    from graphcal.transforms import rotation_to_quaternion_wxyz

    lines = []
    for t, h in zip(times, poses):
        w, x, y, z = rotation_to_quaternion_wxyz(h[:3, :3])
        lines.append(f"{t:.6f}, {h[0, 3]:.9f}, {h[1, 3]:.9f}, {h[2, 3]:.9f}, {x:.12f}, {y:.12f}, {z:.12f}, {w:.12f}")
    return "\n".join(lines) + "\n"


def write_stream_folder(streams: SyntheticStreams, folder) -> Path:
    """Write ``streams`` as a stream data set: robot.csv (base_H_tool), target.csv (cam_H_target), both
    ``t, x, y, z, qx, qy, qz, qw`` in metres, and its graphcal.yaml. Returns the folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "robot.csv").write_text(_csv_rows(streams.robot.times, streams.robot.poses))
    (folder / "target.csv").write_text(_csv_rows(streams.target.times, streams.target.poses))
    source = "format: csv_position_quaternion, unit: m, quaternion_order: xyzw, time_column: true"
    (folder / "graphcal.yaml").write_text(
        f"graphcal_dataset: 1\nsetup: {streams.setup}\n"
        f"robot_poses: {{{source}, file: robot.csv, transform: base_H_tool}}\n"
        f"target_poses: {{{source}, file: target.csv, transform: cam_H_target}}\n"
        "time_alignment: {search_range: [-0.5, 0.5]}\n"
    )
    return folder
