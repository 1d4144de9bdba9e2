"""Detection of every calibration object: accuracy on rendered images against the rendered truth, the point
order under rotations of the object, objects rejected for lack of an orientation cue, not-found cases, bad
input, and the real images of ../shared/data (every image detected, point counts, PnP reprojection RMS, and
a consistent point order across images, checked through the robot poses)."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from graphcal.cameras import DivisionCamera, PinholeCamera
from graphcal.errors import InputError
from graphcal.plates import (
    AprilTag,
    AsymmetricCircleGrid,
    CalibrationObject,
    CharucoBoard,
    Chessboard,
    HalconCaltab,
    ModifiedCircleGrid,
    SymmetricCircleGrid,
    render,
    reprojection_rms,
)
from graphcal.synthetic import make_scene


def camera() -> DivisionCamera:
    """640 x 512, f = 1000 px, barrel distortion (kappa r^2 = -1.5 % at the image corners)."""
    return DivisionCamera(focus=0.008, kappa=-900.0, sx=8.0e-6, sy=8.0e-6, cx=322.4, cy=251.7, width=640, height=512)


# Kind -> (object, RMS bound [px] on rendered images: radius >= 8 px, contrast 180, blur 0.5, noise 2).
OBJECTS = {
    "halcon": (lambda: HalconCaltab(7, 7, 0.0125, 0.5), 0.03),
    "chessboard": (lambda: Chessboard(9, 6, 0.012), 0.1),
    "asymmetric": (lambda: AsymmetricCircleGrid(4, 11, 0.006, 0.006), 0.03),
    "modified": (lambda: ModifiedCircleGrid(8, 10, 0.01, 0.0058, 0.012), 0.03),
    "charuco": (lambda: CharucoBoard(5, 7, 0.015, 0.0075, "DICT_6X6_250"), 0.1),
    "apriltag": (lambda: AprilTag(10, 0.05), 0.05),
}


def views(obj: CalibrationObject, n: int, seed: int, max_tilt: float = 45.0) -> list[np.ndarray]:
    """n poses cam_H_obj from make_scene (all points in the image), seen from the printed side."""
    scene = make_scene(
        "moving",
        camera=camera(),
        num_images=max(n, 3),
        pixel_noise=0.0,
        seed=seed,
        points_cal=obj.points,
        max_tilt_deg=max_tilt,
    )
    out = []
    for h in scene.cam_H_cal[:n]:
        if obj.z_toward_viewer:  # make_scene looks along the object's +z: turn the object about its x axis
            c = obj.points.mean(axis=0)
            shift, back, flip = np.eye(4), np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0])
            shift[:3, 3], back[:3, 3] = c, -c
            h = h @ shift @ flip @ back
        out.append(h)
    return out


def truth(obj, cam, cam_H_obj, points=None) -> np.ndarray:
    p = obj.points if points is None else points
    return cam.project(p @ cam_H_obj[:3, :3].T + cam_H_obj[:3, 3])


def shoot(obj, cam_H_obj, seed=0, **kw) -> np.ndarray:
    opts = dict(white=215, black=35, background=120, blur_sigma=0.5, noise_sigma=2.0, seed=seed, supersampling=6)
    opts.update(kw)
    return render(obj, camera(), cam_H_obj, **opts)


# ------------------------------------------------------------------------------------------ rendered images
@pytest.mark.parametrize("kind", sorted(OBJECTS))
def test_detection_accuracy_on_rendered_images(kind):
    make, bound = OBJECTS[kind]
    obj = make()
    cam = camera()
    for k, cam_H_obj in enumerate(views(obj, 3, seed=11)):
        found = obj.detect_with_pose(shoot(obj, cam_H_obj, seed=k), cam)
        assert found is not None, (kind, k)
        obs, pose = found
        assert obs.num_points == obj.num_points
        err = obs.pixels - truth(obj, cam, cam_H_obj, obs.points_cal)
        rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
        assert rms < bound, (kind, k, rms)
        # The pose from PnP is the rendered one (to ~0.1 % of the distance).
        assert np.linalg.norm(pose[:3, 3] - cam_H_obj[:3, 3]) < 1e-3 * np.linalg.norm(cam_H_obj[:3, 3]) + 2e-4
        assert reprojection_rms(cam, obs, pose) < 2 * bound


@pytest.mark.parametrize("kind", ["halcon", "chessboard", "asymmetric", "modified", "charuco", "apriltag"])
def test_point_order_does_not_depend_on_the_view(kind):
    """The object rolled about its normal by 90/180/270 degrees: every point is still found where it is."""
    obj = OBJECTS[kind][0]()
    cam = camera()
    base = views(obj, 1, seed=5, max_tilt=25.0)[0]
    centre = obj.points.mean(axis=0)
    for angle in (90, 180, 270):
        c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
        roll = np.eye(4)
        roll[:2, :2] = [[c, -s], [s, c]]
        roll[:3, 3] = centre - roll[:3, :3] @ centre  # about the points' centre, which stays in view
        cam_H_obj = base @ roll
        if np.any(truth(obj, cam, cam_H_obj) < 5) or np.any(truth(obj, cam, cam_H_obj) > [634, 506]):
            continue  # the rolled object leaves the image (long boards)
        obs = obj.detect(shoot(obj, cam_H_obj, seed=angle), cam)
        assert obs is not None, (kind, angle)
        err = obs.pixels - truth(obj, cam, cam_H_obj, obs.points_cal)
        assert np.abs(err).max() < 0.3, (kind, angle)


def test_objects_that_look_alike_when_turned_are_rejected():
    with pytest.raises(InputError, match="looks the same turned by 180 degrees"):
        Chessboard(8, 6, 0.02)
    with pytest.raises(InputError, match="looks the same turned"):
        Chessboard(7, 7, 0.02)
    with pytest.raises(InputError, match="even number of rows"):
        AsymmetricCircleGrid(4, 10, 0.01, 0.01)
    with pytest.raises(InputError, match="big_dot_diameter"):
        SymmetricCircleGrid(7, 7, 0.01, 0.004)
    SymmetricCircleGrid(7, 7, 0.01, 0.004, big_dot_diameter=0.008)  # with its cue it is fine
    Chessboard(9, 6, 0.02)
    AsymmetricCircleGrid(4, 11, 0.01, 0.01)


def test_constructor_bad_input():
    for call, name in (
        (lambda: Chessboard(9, 1, 0.02), "rows"),
        (lambda: Chessboard(9, 6, -0.02), "square"),
        (lambda: Chessboard(9.5, 6, 0.02), "cols"),
        (lambda: AsymmetricCircleGrid(4, 11, 0.01, 0.02), "diameter"),
        (lambda: ModifiedCircleGrid(10, 10, 0.01, 0.004, 0.03), "big_dot_diameter"),
        (lambda: CharucoBoard(5, 7, 0.02, 0.03), "marker"),
        (lambda: CharucoBoard(5, 7, 0.02, 0.01, "DICT_NOPE"), "dictionary"),
        (lambda: CharucoBoard(5, 7, 0.02, 0.01, min_corners=3), "min_corners"),
        (lambda: AprilTag(5000, 0.05), "tag_id"),
        (lambda: AprilTag(1, 0.05, family="99h9"), "family"),
        (lambda: HalconCaltab(7, 7, 0.01, 1.2), "diameter_ratio"),
    ):
        with pytest.raises(InputError, match=name):
            call()


@pytest.mark.parametrize("kind", sorted(OBJECTS))
def test_not_found_gives_none(kind):
    obj = OBJECTS[kind][0]()
    cam = camera()
    rng = np.random.default_rng(0)
    blank = np.clip(rng.normal(128, 3, (512, 640)), 0, 255).astype(np.uint8)
    assert obj.detect(blank, cam) is None
    assert obj.detect_with_pose(blank, cam) is None
    if kind in ("asymmetric", "modified"):
        # Strong noise makes thousands of blobs: the grid search is refused quickly instead of exploding.
        noise = np.clip(rng.normal(128, 20, (512, 640)), 0, 255).astype(np.uint8)
        assert obj.detect(noise, cam) is None


def test_apriltag_other_id_is_not_found():
    tag = AprilTag(10, 0.05)
    image = shoot(tag, views(tag, 1, seed=3)[0])
    assert AprilTag(11, 0.05).detect(image, camera()) is None
    assert tag.detect(image, camera()).num_points == 4


def test_charuco_partial_view():
    board = CharucoBoard(5, 7, 0.015, 0.0075)
    cam = camera()
    pose = views(board, 1, seed=8, max_tilt=20.0)[0].copy()
    px = truth(board, cam, pose)
    # Shift the board right until its middle column of corners is at the image's right edge.
    pose[0, 3] += (639.0 - np.median(px[:, 0])) * pose[2, 3] / 1000.0
    obs = board.detect(shoot(board, pose), cam)
    assert obs is not None and board.min_corners <= obs.num_points < board.num_points
    ids = [int(np.argmin(np.linalg.norm(board.points - p, axis=1))) for p in obs.points_cal]
    assert ids == sorted(ids)
    err = obs.pixels - truth(board, cam, pose, obs.points_cal)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.1


def test_circle_grid_dot_at_the_border():
    """A column of dots touching the image border (as in RCT's image 2): the detection survives; dots that
    cannot be measured whole are left out of the observation, the others keep their accuracy."""
    grid = ModifiedCircleGrid(8, 10, 0.01, 0.0058, 0.012)
    cam = camera()
    pose = views(grid, 1, seed=5, max_tilt=15.0)[0].copy()
    radius_px = 0.0029 * 1000.0 / pose[2, 3]
    # The right column of dots (the big origin dot is on the left) about a pixel from the border.
    for _ in range(4):
        pose[0, 3] += (639.0 - radius_px - 1.0 - truth(grid, cam, pose)[:, 0].max()) * pose[2, 3] / 1000.0
    obs = grid.detect(shoot(grid, pose), cam)
    assert obs is not None and int(0.8 * grid.num_points) <= obs.num_points <= grid.num_points
    err = obs.pixels - truth(grid, cam, pose, obs.points_cal)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.05


def test_detect_bad_input():
    board = Chessboard(9, 6, 0.012)
    cam = camera()
    with pytest.raises(InputError, match="image"):
        board.detect(np.zeros((480, 640), np.uint8), cam)  # not the camera's size
    with pytest.raises(InputError, match="image"):
        board.detect(np.zeros((512, 640, 2), np.uint8), cam)
    with pytest.raises(InputError, match="image"):
        board.detect(np.full((512, 640), np.nan), cam)
    with pytest.raises(InputError, match="image"):
        board.detect("image.png", cam)
    with pytest.raises(InputError, match="camera"):
        board.detect(np.zeros((512, 640), np.uint8), "camera")
    # Colour, uint16 and float images are accepted.
    pose = views(board, 1, seed=2)[0]
    grey = shoot(board, pose)
    for image in (cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR), grey.astype(np.uint16) * 257, grey.astype(np.float32)):
        assert board.detect(image, cam) is not None


# ------------------------------------------------------------------------------------------ real images
def _spread(transforms: list[np.ndarray]) -> tuple[float, float]:
    """Largest distance [m] and angle [deg] of the transforms from the first."""
    t0, r0 = transforms[0][:3, 3], transforms[0][:3, :3]
    dist = max(np.linalg.norm(t[:3, 3] - t0) for t in transforms)
    ang = max(np.degrees(np.arccos(np.clip((np.trace(r0.T @ t[:3, :3]) - 1) / 2, -1, 1))) for t in transforms)
    return float(dist), float(ang)


def _hand_eye(base_H_tool: list, cam_H_obj: list, moving: bool) -> np.ndarray:
    """OpenCV's PARK hand-eye: tool_H_cam (moving camera) or base_H_cam (stationary camera)."""
    robot = base_H_tool if moving else [np.linalg.inv(h) for h in base_H_tool]
    r, t = cv2.calibrateHandEye(
        [h[:3, :3] for h in robot],
        [h[:3, 3] for h in robot],
        [h[:3, :3] for h in cam_H_obj],
        [h[:3, 3] for h in cam_H_obj],
        method=cv2.CALIB_HAND_EYE_PARK,
    )
    out = np.eye(4)
    out[:3, :3], out[:3, 3] = r, t.ravel()
    return out


def _theta_u(values) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = cv2.Rodrigues(np.array(values[3:6], dtype=float))[0]
    h[:3, 3] = values[:3]
    return h


def _visp_pose(path: Path) -> np.ndarray:
    data = yaml.safe_load(path.read_text())
    return _theta_u([row[0] for row in data["data"]])


def _rct_pose(path: Path) -> np.ndarray:
    d = yaml.safe_load(path.read_text())
    x, y, z, w = d["qx"], d["qy"], d["qz"], d["qw"]
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    h = np.eye(4)
    h[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    h[:3, 3] = (d["x"], d["y"], d["z"])
    return h


def _visp_camera(path: Path) -> PinholeCamera:
    text = path.read_text()
    v = {k: float(re.search(rf"<{k}>([^<]+)</{k}>", text).group(1)) for k in ("px", "py", "u0", "v0")}
    return PinholeCamera([[v["px"], 0, v["u0"]], [0, v["py"], v["v0"]], [0, 0, 1]], [], 640, 480)


def _rct_camera(path: Path, width: int, height: int) -> PinholeCamera:
    i = yaml.safe_load(path.read_text())["intrinsics"]
    return PinholeCamera([[i["fx"], 0, i["cx"]], [0, i["fy"], i["cy"]], [0, 0, 1]], [], width, height)


def _detect_all(obj, cam, images: list[Path]):
    out = []
    for path in images:
        image = cv2.imread(str(path))
        assert image is not None, path
        found = obj.detect_with_pose(image, cam)
        assert found is not None, f"{obj.name}: not detected in {path.name}"
        obs, pose = found
        out.append((path, obs, pose, reprojection_rms(cam, obs, pose)))
    return out


def test_real_visp_chessboard(data_dir):
    folder = data_dir / "visp_tutorial_eye_in_hand_2022"
    cam = _visp_camera(folder / "camera.xml")
    board = Chessboard(9, 6, 0.0262)
    images = sorted(folder.glob("image-*.png"), key=lambda p: int(re.search(r"(\d+)", p.name).group(1)))
    assert len(images) == 8
    found = _detect_all(board, cam, images)
    for path, obs, _, rms in found:
        assert obs.num_points == 54
        assert rms < 1.2, (path.name, rms)
    # The same corner is the origin in every image: with the published tool <- cam, the board's pose in the
    # base frame agrees across images (a flipped order would move it by the board's size or turn it 180 deg).
    e_M_c = np.array(
        [
            [0.9997661247, -0.02056658567, 0.006686659472, -0.03609519439],
            [0.02054910044, 0.9997852711, 0.002673221616, -0.05872368236],
            [-0.006740202695, -0.002535191578, 0.9999740709, 0.03030957892],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    base_H_board = []
    for path, _, pose, _ in found:
        n = re.search(r"(\d+)", path.name).group(1)
        base_H_board.append(_visp_pose(folder / f"pose_fPe_{n}.yaml") @ e_M_c @ pose)
    dist, ang = _spread(base_H_board)
    assert dist < 0.01 and ang < 2.0, (dist, ang)


def test_real_rct_modified_circle_grid(data_dir):
    folder = data_dir / "rct_test_set_10x10_eye_in_hand"
    cam = _rct_camera(folder / "camera_intr.yaml", 640, 480)
    grid = ModifiedCircleGrid()
    images = sorted((folder / "images").glob("*.png"), key=lambda p: int(p.stem))
    assert len(images) == 15
    found = _detect_all(grid, cam, images)
    for path, obs, _, rms in found:
        assert obs.num_points >= 95, (path.name, obs.num_points)
        assert rms < 1.2, (path.name, rms)
    robot = [_rct_pose(folder / "poses" / f"{p.stem}.yaml") for p, *_ in found]
    poses = [pose for _, _, pose, _ in found]
    tool_H_cam = _hand_eye(robot, poses, moving=True)
    dist, ang = _spread([b @ tool_H_cam @ c for b, c in zip(robot, poses)])
    # RCT's own acceptance: PnP poses within 0.02 m / 3 deg of the calibrated chain (nominal intrinsics).
    assert dist < 0.06 and ang < 10.0, (dist, ang)  # a turned order would be 90 or 180 degrees off


def test_real_rct_charuco(data_dir):
    folder = data_dir / "rct_test_set_charuco_static_camera"
    cam = _rct_camera(folder / "camera_intr_calibrated.yaml", 1600, 1200)
    target = yaml.safe_load((folder / "target.yaml").read_text())["target_finder"]
    board = CharucoBoard(
        target["cols"], target["rows"], target["chessboard_dim"], target["aruco_marker_dim"], target["dictionary"]
    )
    images = sorted((folder / "images").glob("*.png"), key=lambda p: int(p.stem))
    assert len(images) == 16
    # SOURCE.md: image 2 shows only 4 ChArUco corners, too few for the board's minimum.
    assert board.detect(cv2.imread(str(folder / "images" / "2.png")), cam) is None
    images = [p for p in images if p.stem != "2"]
    found = _detect_all(board, cam, images)
    for path, obs, _, rms in found:
        # The six images that show the whole board give all 24 inner corners; the others show part of it.
        full = path.stem in {"0", "3", "8", "10", "11", "13"}
        assert obs.num_points == 24 if full else 9 <= obs.num_points < 24, (path.name, obs.num_points)
        assert rms < 1.2, (path.name, rms)
    robot = [_rct_pose(folder / "poses" / f"{p.stem}.yaml") for p, *_ in found]
    poses = [pose for _, _, pose, _ in found]
    base_H_cam = _hand_eye(robot, poses, moving=False)
    dist, ang = _spread([np.linalg.inv(b) @ base_H_cam @ c for b, c in zip(robot, poses)])
    assert dist < 0.03 and ang < 6.0, (dist, ang)


def test_real_visp_franka_apriltag(data_dir):
    folder = data_dir / "visp_franka_eye_to_hand_2025"
    cam = _visp_camera(folder / "franka_camera.xml")
    size = float(re.search(r"size:\s*([\d.]+)", (folder / "apriltag-data.txt").read_text()).group(1))
    tag = AprilTag(10, size)
    images = sorted(folder.glob("franka_image-*.png"), key=lambda p: int(re.search(r"(\d+)", p.name).group(1)))
    assert len(images) == 8
    found = _detect_all(tag, cam, images)
    for path, obs, _, rms in found:
        assert obs.num_points == 4
        assert rms < 0.8, (path.name, rms)
    robot = []
    for path, *_ in found:
        n = re.search(r"(\d+)", path.name).group(1)
        robot.append(_visp_pose(folder / f"franka_pose_rPe_{n}.yaml"))
    poses = [pose for _, _, pose, _ in found]
    base_H_cam = _hand_eye(robot, poses, moving=False)
    dist, ang = _spread([np.linalg.inv(b) @ base_H_cam @ c for b, c in zip(robot, poses)])
    assert dist < 0.02 and ang < 6.0, (dist, ang)


def test_telecentric_camera_detects_without_pose():
    """Telecentric lenses: marks are found (no perspective correction needed); the pose needs PnP and is refused."""
    from graphcal.cameras import TelecentricDivisionCamera
    from graphcal.pose import rotation_about_axis

    cam = TelecentricDivisionCamera(
        magnification=0.1, kappa=-2000.0, sx=8e-6, sy=8e-6, cx=321.0, cy=255.5, width=640, height=512
    )
    plate = HalconCaltab(7, 7, 0.00375, 0.5)
    pose = np.eye(4)
    pose[:3, :3] = rotation_about_axis([1.0, 0.3, 0.0], np.radians(25.0)) @ rotation_about_axis([0.0, 0.0, 1.0], 0.4)
    pose[:3, 3] = (0.0005, -0.001, 0.2)
    image = render(plate, cam, pose, white=215, black=35, background=120, blur_sigma=0.5, noise_sigma=2.0, seed=3)
    obs = plate.detect(image, cam)
    assert obs is not None and obs.num_points == 49
    err = obs.pixels - truth(plate, cam, pose)
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.05
    with pytest.raises(InputError, match="telecentric"):
        plate.detect_with_pose(image, cam)


@pytest.mark.parametrize("kind", ["asymmetric", "modified"])
def test_circle_grid_lattice_fallback(kind, monkeypatch):
    """When OpenCV's grid search gives up (it does at strong tilts), the grown lattice orders the dots."""
    obj = OBJECTS[kind][0]()
    cam = camera()
    monkeypatch.setattr(obj, "_find_grid", lambda u8: None)
    for k, cam_H_obj in enumerate(views(obj, 2, seed=17)):
        obs = obj.detect(shoot(obj, cam_H_obj, seed=k), cam)
        assert obs is not None and obs.num_points == obj.num_points
        err = obs.pixels - truth(obj, cam, cam_H_obj)
        assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.03
