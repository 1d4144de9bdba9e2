"""The demo's data sets: rendered images of a synthetic scene written as a data-set folder with its manifest.

(It belongs with the data sets: once ``graphcal/datasets/`` exists, writing a synthetic scene as a data set is
one of its writers.)
"""

from __future__ import annotations

from pathlib import Path

from graphcal.app.common import ProgressCallback

__all__ = ["write_rendered_dataset"]


def write_rendered_dataset(
    folder: Path, scene, setup: str, noise: float, seed: int, progress: ProgressCallback
) -> None:
    """Write a synthetic data set: rendered images, robot pose files, camera file, plate description, manifest.

    Parameters
    ----------
    folder : pathlib.Path
        The data set's folder (created, with its parents).
    scene : graphcal.synthetic.SyntheticScene
        The scene: camera, robot poses ``base_H_tool`` and plate poses ``cam_H_cal`` (metres), the truth.
    setup : {'moving', 'stationary'}
    noise : float
        Image noise, grey levels.
    seed : int
        Image ``i``'s noise seed is ``seed + i``.
    progress : callable(i, n, name)
        Called after each image.
    """
    import cv2

    from graphcal.datasets import write_manifest
    from graphcal.io.atomic import write_atomic
    from graphcal.io.camera_files import write_halcon_cam_par_file
    from graphcal.io.pose_files import write_halcon_pose_file
    from graphcal.plates import HalconCaltab, render
    from graphcal.pose import matrix_to_halcon_pose

    camera = scene.problem.camera
    plate = HalconCaltab(7, 7, 0.0125, 0.5)
    (folder / "images").mkdir(parents=True)
    (folder / "robot_poses").mkdir()
    n = scene.problem.num_images
    for i in range(n):
        image = render(
            plate,
            camera,
            scene.cam_H_cal[i],
            supersampling=4,
            blur_sigma=0.5,
            noise_sigma=noise,
            illumination=(0.1, -0.05),
            seed=seed + i,
        )
        encoded, png = cv2.imencode(".png", image)
        if not encoded:
            raise OSError(f"cannot encode {folder / 'images' / f'image-{i + 1}.png'}")
        # Atomic and flushed with the folder's other files (graphcal.io.folders), unlike cv2.imwrite's file.
        write_atomic(folder / "images" / f"image-{i + 1}.png", png.tobytes())
        write_halcon_pose_file(
            matrix_to_halcon_pose(scene.problem.base_H_tool[i], 0), folder / "robot_poses" / f"base_H_tool-{i + 1}.dat"
        )
        progress(i, n, f"image-{i + 1}.png")
    write_halcon_cam_par_file(camera, folder / "camera.dat")
    plate.write_descr(folder / "caltab.descr")
    manifest = {
        "name": f"graphcal-demo-{setup}",
        "setup": setup,
        "indices": list(range(1, n + 1)),
        "images": "images/image-{i}.png",
        "robot_poses": {
            "format": "halcon_pose",
            "files": "robot_poses/base_H_tool-{i}.dat",
            "unit": "m",
            "transform": "base_H_tool",
        },
        "camera": {"format": "halcon_dat", "file": "camera.dat"},
        "target": {"kind": "halcon_caltab", "file": "caltab.descr"},
        "reference": {
            **{name: {"matrix": h.tolist(), "unit": "m"} for name, h in scene.truth.items()},
            "source": "the synthetic truth the images were rendered from",
        },
        "notes": [
            f"synthetic: graphcal demo --seed {seed}, {n} rendered images, HALCON 7x7 plate, {noise} grey levels noise"
        ],
    }
    write_manifest(manifest, folder / "graphcal.yaml")
