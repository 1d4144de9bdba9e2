"""Synthetic image streams with a known offset: rendered images of a HALCON plate along a smooth robot motion, and
the robot stream, written as an image-stream data set.

For tests and bench runs. The camera orbits the plate's centre (moving camera) or the plate turns in front of the
camera (stationary camera) along a sum of slow sines, so that the plate stays in the image while the rotation
speed varies (the coarse offset correlates it). The robot stream samples the motion at ``robot_rate``; each image
shows the plate at robot time ``t`` and is stamped ``t + offset`` on the camera clock.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gtsam
import numpy as np

from graphcal.pose import invert
from graphcal.streams.simulate import _csv_rows

__all__ = ["SyntheticImageStream", "small_camera", "write_image_stream_folder"]


@dataclass(frozen=True)
class SyntheticImageStream:
    """What :func:`write_image_stream_folder` wrote, and the truth.

    Attributes
    ----------
    folder : pathlib.Path
    setup : str
    offset : float
        The true offset, camera clock minus robot clock, s.
    truth : dict of str to (4, 4) float
        The true hand-eye poses by name (metres).
    image_times : (M,) float
        The images' stamps, camera clock, s.
    """

    folder: Path
    setup: str
    offset: float
    truth: dict
    image_times: np.ndarray


def small_camera():
    """A 320 x 256 division camera (f = 400 px): small renders, quick detection."""
    from graphcal.cameras.halcon_models import DivisionCamera

    return DivisionCamera(focus=0.008, kappa=-600.0, sx=2e-5, sy=2e-5, cx=161.3, cy=127.8, width=320, height=256)


def _cal_H_cam(rng, distance: float, rotation_speed: float):
    """A function t (s, robot clock) -> (T, 4, 4) cal_H_cam: the camera at ``distance`` above the plate's centre,
    orbiting it along slow sines (largest rotation speed about ``rotation_speed`` rad/s)."""
    freqs = rng.uniform(0.15, 0.35, size=(3, 2))
    phases = rng.uniform(0, 2 * np.pi, size=(3, 2))
    amps = np.array([[1.0, 0.6], [1.0, 0.6], [1.4, 0.8]])  # tilt about x, y; more roll about the optical axis
    scale = rotation_speed / np.sqrt(np.sum((2 * np.pi * (freqs * amps).sum(axis=1)) ** 2))
    above = np.eye(4)  # HALCON's plate z points away from the camera that sees it: the camera at z = -distance
    above[:3, 3] = [0.0, 0.0, -distance]

    # The camera also slides in its own frame (sideways and in depth): an orbit about one point alone leaves the
    # hand-eye poses nearly degenerate.
    slide_freqs = rng.uniform(0.1, 0.3, size=3)
    slide_phases = rng.uniform(0, 2 * np.pi, size=3)
    slide_amps = np.array([0.025, 0.012, 0.04])

    def poses(t):
        t = np.asarray(t, dtype=float).reshape(-1)
        rv = scale * np.sum(amps[None] * np.sin(2 * np.pi * freqs[None] * t[:, None, None] + phases[None]), axis=2)
        slide = slide_amps * np.sin(2 * np.pi * slide_freqs * t[:, None] + slide_phases)
        out = np.empty((len(t), 4, 4))
        for k, r in enumerate(rv):
            orbit, shift = np.eye(4), np.eye(4)
            orbit[:3, :3] = gtsam.Rot3.Expmap(r).matrix()
            shift[:3, 3] = slide[k]
            out[k] = orbit @ above @ shift  # turns about the plate's centre (its origin), slides in the camera frame
        return out

    return poses


def write_image_stream_folder(
    folder,
    setup: str = "moving",
    *,
    offset: float = 0.04,
    duration: float = 3.5,
    robot_rate: float = 100.0,
    camera_rate: float = 8.0,
    rotation_speed: float = np.radians(30.0),
    distance: float = 0.26,
    noise: float = 1.0,
    seed: int = 0,
    stamps: str = "file_names",
    epoch: float = 1.7e9,
) -> SyntheticImageStream:
    """Render an image stream and write it as a data set: images/, robot.csv (``t, x, y, z, qx, qy, qz, qw``,
    base_H_tool, metres, seconds), camera.dat, caltab.descr and graphcal.yaml.

    Parameters
    ----------
    folder : str or os.PathLike
        Created (with its parents).
    setup : {'moving', 'stationary'}
    offset : float
        Camera clock minus robot clock, s.
    duration : float
        Seconds of robot stream; the images cover it but for 0.4 s at both ends.
    robot_rate, camera_rate : float
        Hz.
    rotation_speed : float
        Largest rotation speed of the motion, about, rad/s.
    distance : float
        Camera to plate, m.
    noise : float
        Image noise, grey levels.
    seed : int
    stamps : {'file_names', 'table'}
        Images named by their nanosecond stamps (``1700000000123456789.png``), or named ``image-001.png`` ... with
        a table ``stamps.csv`` as EuRoC writes it (``#timestamp [ns],filename``).
    epoch : float
        The robot clock's first stamp, s.
    """
    import cv2

    from graphcal.datasets import write_manifest
    from graphcal.io.camera_files import write_halcon_cam_par_file
    from graphcal.plates import HalconCaltab, render
    from graphcal.synthetic import true_poses, unknown_names

    folder = Path(folder)
    (folder / "images").mkdir(parents=True)
    rng = np.random.default_rng(seed)
    camera = small_camera()
    plate = HalconCaltab(7, 7, 0.0125, 0.5)
    truth = true_poses(setup)
    x_name, z_name = unknown_names(setup)
    x, z = truth[x_name], truth[z_name]
    motion = _cal_H_cam(rng, distance, rotation_speed)

    def robot_poses(t):
        cam_H_cal = np.array([invert(p) for p in motion(t)])
        # cam_H_cal = X A Z with A = inv(base_H_tool) (moving) or base_H_tool (stationary).
        middles = np.array([invert(x) @ c @ invert(z) for c in cam_H_cal])
        return np.array([invert(a) for a in middles]) if setup == "moving" else middles, cam_H_cal

    t_robot = np.arange(0.0, duration, 1.0 / robot_rate)
    (folder / "robot.csv").write_text(_csv_rows(epoch + t_robot, robot_poses(t_robot)[0]))
    t_images = np.arange(0.4, duration - 0.4, 1.0 / camera_rate) + rng.uniform(0, 0.5 / camera_rate)
    _, views = robot_poses(t_images)
    stamps_ns = [int(round((epoch + t + offset) * 1e9)) for t in t_images]
    rows = []
    for k, (view, ns) in enumerate(zip(views, stamps_ns)):
        image = render(plate, camera, view, supersampling=2, blur_sigma=0.5, noise_sigma=noise, seed=seed + k)
        name = f"{ns}.png" if stamps == "file_names" else f"image-{k + 1:03d}.png"
        if not cv2.imwrite(str(folder / "images" / name), image):
            raise OSError(f"cannot write {folder / 'images' / name}")
        rows.append(f"{ns},{name}")
    stream = {"images": "images", "unit": "ns"}
    if stamps != "file_names":
        (folder / "stamps.csv").write_text("#timestamp [ns],filename\n" + "\n".join(rows) + "\n")
        stream["stamps"] = "stamps.csv"
    write_halcon_cam_par_file(camera, folder / "camera.dat")
    plate.write_descr(folder / "caltab.descr")
    write_manifest(
        {
            "name": f"synthetic-image-stream-{setup}",
            "setup": setup,
            "image_stream": stream,
            "robot_poses": {
                "format": "csv_position_quaternion",
                "file": "robot.csv",
                "unit": "m",
                "quaternion_order": "xyzw",
                "time_column": True,
                "transform": "base_H_tool",
            },
            "camera": {"format": "halcon_dat", "file": "camera.dat"},
            "target": {"kind": "halcon_caltab", "file": "caltab.descr"},
            "time_alignment": {"search_range": [-0.3, 0.3]},
            "reference": {
                **{name: {"matrix": h.tolist(), "unit": "m"} for name, h in truth.items()},
                "source": "the synthetic truth the images were rendered from",
            },
        },
        folder / "graphcal.yaml",
    )
    times = np.array(stamps_ns, dtype=float) * 1e-9
    return SyntheticImageStream(folder, setup, float(offset), truth, times)
