"""Detection accuracy of every calibration object on rendered images, against the rendered truth.

The issue's conditions: mark radius >= 8 px, contrast >= 150 grey levels (white 200, black 40), Gaussian blur
0.5 px, noise sigma 2 grey levels, tilts up to 45 degrees; a 1280 x 1024 division camera with barrel distortion
(graphcal.synthetic.default_camera, f = 2000 px). Views from graphcal.synthetic.make_scene (0.25-0.45 m, all
points inside the image). The error of a point is its detected pixel minus the projection of its true 3D
position (camera model with distortion); RMS over all points of all views. Targets: <= 0.05 px for the HALCON
plate and the circle grids, <= 0.1 px for chessboard corners.

Columns: the nominal condition (views tilted 0-45 deg); the same without blur and noise; nominal plus a 30 %
illumination gradient across the image (15 % along y); nominal with every view tilted exactly 45 deg; the
smallest projected mark semi-axis (circular marks); mean time per detection (1280 x 1024). Every view shows
the whole object.

    .venv/bin/python bench/detection.py           # 12 views per object and condition
    .venv/bin/python bench/detection.py --quick   # 4 views
    .venv/bin/python bench/detection.py --real    # the real image sets of ../shared/data instead

``--real`` detects in every image of the four image sets (intrinsics as their SOURCE.md says; images treated
as undistorted where the set has no distortion model) and prints per set the detected images, the points per
image, the PnP reprojection RMS (mean and worst image) and the time per image.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np

from graphcal.plates import (
    AprilTag,
    AsymmetricCircleGrid,
    CharucoBoard,
    Chessboard,
    HalconCaltab,
    ModifiedCircleGrid,
    render,
)
from graphcal.pose import invert, rotation_about_axis
from graphcal.synthetic import default_camera, make_scene

OBJECTS = [
    ("HALCON 7x7 plate, 12.5 mm", lambda: HalconCaltab(7, 7, 0.0125, 0.5), 0.05),
    ("asymmetric circle grid 4x11, 8 mm", lambda: AsymmetricCircleGrid(4, 11, 0.008, 0.008), 0.05),
    ("RCT modified circle grid 10x10, 10 mm", lambda: ModifiedCircleGrid(10, 10, 0.01, 0.006, 0.012), 0.05),
    ("chessboard 9x6, 12 mm", lambda: Chessboard(9, 6, 0.012), 0.1),
    ("ChArUco 5x7, 15 mm", lambda: CharucoBoard(5, 7, 0.015, 0.0075), 0.1),
    ("AprilTag 36h11, 50 mm", lambda: AprilTag(10, 0.05), None),
]

CONDITIONS = {
    "nominal": dict(blur_sigma=0.5, noise_sigma=2.0),
    "clean": dict(blur_sigma=0.0, noise_sigma=0.0),
    "gradient": dict(blur_sigma=0.5, noise_sigma=2.0, illumination=(0.3, 0.15)),
}


def _front(obj, h: np.ndarray) -> np.ndarray:
    """make_scene-style views look along the object's +z; objects whose z points out of the face are turned."""
    if not obj.z_toward_viewer:
        return h
    c = obj.points.mean(axis=0)
    shift, back, flip = np.eye(4), np.eye(4), np.diag([1.0, -1.0, -1.0, 1.0])
    shift[:3, 3], back[:3, 3] = c, -c
    return h @ shift @ flip @ back


def _whole_object_in_view(obj, camera, pose, margin: float = 5.0) -> bool:
    x0, y0, x1, y1 = obj.drawing.bbox
    z = obj.drawing.z
    corners = np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]])
    pts = corners @ pose[:3, :3].T + pose[:3, 3]
    if not camera.valid_mask(pts).all():
        return False
    px = camera.project(pts)
    return bool(
        np.all(px >= margin)
        and np.all(px[:, 0] <= camera.width - 1 - margin)
        and np.all(px[:, 1] <= camera.height - 1 - margin)
    )


def views(obj, camera, n: int, seed: int) -> tuple[list[np.ndarray], list[float]]:
    """n poses cam_H_obj (make_scene: 0.25-0.45 m, tilts 0-45 deg) showing the whole object, and their tilts."""
    scene = make_scene(
        "moving", camera=camera, num_images=6 * n, pixel_noise=0.0, seed=seed, points_cal=obj.points, max_tilt_deg=45.0
    )
    poses, tilts = [], []
    for h in scene.cam_H_cal:
        h = _front(obj, h)
        if _whole_object_in_view(obj, camera, h):
            poses.append(h)
            tilts.append(float(np.degrees(np.arccos(abs(h[2, 2])))))
        if len(poses) == n:
            break
    return poses, tilts


def tilted_views(obj, camera, n: int, tilt_deg: float, seed: int) -> list[np.ndarray]:
    """n poses with the optical axis exactly ``tilt_deg`` off the object's normal, whole object in view."""
    rng = np.random.default_rng(seed)
    centre = obj.points.mean(axis=0)
    out = []
    while len(out) < n:
        dist = rng.uniform(0.3, 0.42)
        az = rng.uniform(0.0, 2 * np.pi)
        axis = np.array([np.cos(az), np.sin(az), 0.0])
        rot = rotation_about_axis(axis, np.radians(tilt_deg)) @ rotation_about_axis(
            [0.0, 0.0, 1.0], rng.uniform(-np.pi, np.pi)
        )
        cal_H_cam = np.eye(4)
        cal_H_cam[:3, :3] = rot
        cal_H_cam[:3, 3] = centre + rot @ np.array([0.0, 0.0, -dist])
        h = _front(obj, invert(cal_H_cam))
        if _whole_object_in_view(obj, camera, h):
            out.append(h)
    return out


def min_radius_px(obj, camera, pose) -> float | None:
    """Smallest minor semi-axis [pixel] of the projected circular marks (None for objects without them)."""
    from graphcal.plates._marks import fit_ellipse

    radii = getattr(obj, "radii", None)
    if radii is None:
        return None
    ang = np.linspace(0.0, 2 * np.pi, 48, endpoint=False)
    smallest = np.inf
    for (x, y, z), r in zip(obj.points, radii):
        ring = np.column_stack([x + r * np.cos(ang), y + r * np.sin(ang), np.full(ang.size, z)])
        fit = fit_ellipse(camera.project(ring @ pose[:3, :3].T + pose[:3, 3]))
        smallest = min(smallest, float(fit[3]))
    return smallest


def _errors(obj, camera, poses, opts) -> tuple[np.ndarray, int, list[float]]:
    """Squared errors [px^2] of all detected points, the number of detected views, detection times [s]."""
    errs, found, times = [], 0, []
    for k, pose in enumerate(poses):
        image = render(obj, camera, pose, white=200, black=40, background=110, seed=k, **opts)
        t0 = time.perf_counter()
        obs = obj.detect(image, camera)
        times.append(time.perf_counter() - t0)
        if obs is None:
            continue
        found += 1
        truth = camera.project(obs.points_cal @ pose[:3, :3].T + pose[:3, 3])
        errs.append(np.sum((obs.pixels - truth) ** 2, axis=1))
    return (np.concatenate(errs) if errs else np.array([np.nan])), found, times


def run(n_views: int) -> None:
    camera = default_camera()
    n_tilted = max(3, n_views // 2)
    rows = []
    for name, make, target in OBJECTS:
        obj = make()
        poses, _ = views(obj, camera, n_views, seed=101)
        tilted = tilted_views(obj, camera, n_tilted, 45.0, seed=202)
        radius = [r for r in (min_radius_px(obj, camera, p) for p in poses + tilted) if r is not None]
        result, times = {}, []
        for cond, opts in CONDITIONS.items():
            e, found, t = _errors(obj, camera, poses, opts)
            times += t
            result[cond] = (float(np.sqrt(np.mean(e))), float(np.sqrt(np.max(e))), found)
        e, found, _ = _errors(obj, camera, tilted, CONDITIONS["nominal"])
        result["tilt45"] = (float(np.sqrt(np.mean(e))), float(np.sqrt(np.max(e))), found)
        rows.append((name, target, result, float(np.mean(times)), min(radius) if radius else None))
    print(
        f"Detection accuracy on rendered 1280 x 1024 images with distortion: {n_views} views per object "
        f"(tilts 0-45 deg) and {n_tilted} views tilted 45 deg"
    )
    print("RMS (max) mark error [px] against the rendered truth; [detected views]\n")
    print(
        "| object | target | nominal | no blur, no noise | + 30 % gradient | 45 deg tilt | smallest semi-axis | time |"
    )
    print("|" + "---|" * 8)
    for name, target, r, t, rad in rows:
        cells = [f"{r[c][0]:.4f} ({r[c][1]:.3f}) [{r[c][2]}]" for c in ("nominal", "clean", "gradient", "tilt45")]
        tgt = f"<= {target:g}" if target else "-"
        rad_s = f"{rad:.1f} px" if rad is not None else "-"
        print(f"| {name} | {tgt} | " + " | ".join(cells) + f" | {rad_s} | {t * 1e3:.0f} ms |")


def _pinhole(fx, fy, cx, cy, width, height):
    from graphcal.cameras import PinholeCamera

    return PinholeCamera([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]], [], width, height)


def real_sets(data: Path):
    """(name, object, camera, images) of the four image sets, intrinsics read from their files."""
    import yaml

    def visp(path: Path, w: int, h: int):
        t = path.read_text()
        v = {k: float(re.search(rf"<{k}>([^<]+)</{k}>", t).group(1)) for k in ("px", "py", "u0", "v0")}
        return _pinhole(v["px"], v["py"], v["u0"], v["v0"], w, h)

    def rct(path: Path, w: int, h: int):
        i = yaml.safe_load(path.read_text())["intrinsics"]
        return _pinhole(i["fx"], i["fy"], i["cx"], i["cy"], w, h)

    def num(p: Path) -> int:
        return int(re.findall(r"\d+", p.name)[-1])

    f = data / "visp_tutorial_eye_in_hand_2022"
    yield (
        "visp_tutorial_eye_in_hand_2022",
        Chessboard(9, 6, 0.0262),
        visp(f / "camera.xml", 640, 480),
        sorted(f.glob("image-*.png"), key=num),
    )
    f = data / "rct_test_set_10x10_eye_in_hand"
    yield (
        "rct_test_set_10x10_eye_in_hand",
        ModifiedCircleGrid(),
        rct(f / "camera_intr.yaml", 640, 480),
        sorted((f / "images").glob("*.png"), key=num),
    )
    f = data / "rct_test_set_charuco_static_camera"
    t = yaml.safe_load((f / "target.yaml").read_text())["target_finder"]
    board = CharucoBoard(t["cols"], t["rows"], t["chessboard_dim"], t["aruco_marker_dim"], t["dictionary"])
    yield (
        "rct_test_set_charuco_static_camera",
        board,
        rct(f / "camera_intr_calibrated.yaml", 1600, 1200),
        sorted((f / "images").glob("*.png"), key=num),
    )
    f = data / "visp_franka_eye_to_hand_2025"
    yield (
        "visp_franka_eye_to_hand_2025",
        AprilTag(10, 0.048),
        visp(f / "franka_camera.xml", 640, 480),
        sorted(f.glob("franka_image-*.png"), key=num),
    )


def run_real() -> None:
    import cv2

    from graphcal.plates import reprojection_rms

    data = Path(__file__).resolve().parents[2] / "shared" / "data"
    if not data.is_dir():
        print(f"real data not found at {data}")
        return
    print("Detection on the real image sets (PnP reprojection RMS with the sets' own intrinsics, no distortion)\n")
    print("| set | object | detected | points per image | PnP RMS mean / worst [px] | time per image |")
    print("|---|---|---|---|---|---|")
    for name, obj, camera, images in real_sets(data):
        counts, rms, times = [], [], []
        for path in images:
            image = cv2.imread(str(path))
            t0 = time.perf_counter()
            found = obj.detect_with_pose(image, camera)
            times.append(time.perf_counter() - t0)
            if found is None:
                continue
            obs, pose = found
            counts.append(obs.num_points)
            rms.append(reprojection_rms(camera, obs, pose))
        pts = (
            f"{min(counts)}-{max(counts)}"
            if counts and min(counts) != max(counts)
            else (str(counts[0]) if counts else "-")
        )
        rr = f"{np.mean(rms):.3f} / {np.max(rms):.3f}" if rms else "-"
        print(
            f"| {name} | {obj.name} | {len(counts)}/{len(images)} | {pts} of {obj.num_points} | {rr} | "
            f"{np.mean(times) * 1e3:.0f} ms |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="4 views per object and condition")
    parser.add_argument("--views", type=int, default=None, help="views per object and condition (default 12)")
    parser.add_argument("--real", action="store_true", help="detect in the real image sets of ../shared/data")
    args = parser.parse_args()
    if args.real:
        run_real()
    else:
        run(args.views or (4 if args.quick else 12))


if __name__ == "__main__":
    main()
