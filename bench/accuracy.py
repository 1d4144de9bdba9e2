"""Accuracy of graphcal against OpenCV's hand-eye solvers and against the Cramer-Rao bound (issue 4).

    .venv/bin/python bench/accuracy.py --quick   # `make bench`: 10 trials per point, reduced sweep (~1 min)
    .venv/bin/python bench/accuracy.py --full    # the whole protocol: 100 trials per point, writes the plots
    .venv/bin/python bench/accuracy.py --full --setups moving,stationary   # also the eye-to-hand variant

Prints markdown tables. ``--full`` also writes ``bench/plots/accuracy_<geometry>.png`` (``--plot-dir`` to choose
another directory, or to get plots from a quick run).

Geometries (eye-in-hand unless ``--setups`` says otherwise; a new true hand-eye transform every trial):

``koide``
    Koide & Menegatti 2019 (``scripts/evaluation.py`` and ``src/handeye_simulation.cpp`` of their code, read for
    this): pinhole f = 300 px, c = (320, 240), 640 x 480, no distortion; 7 x 5 pattern at 0.1 m pitch, its frame
    the world frame translated to (1, 0, 0) m; 18 camera positions x in {0.5, 1, 1.5}, y in {-0.5, 0, 0.5},
    z in {0.75, 1.0} m, each turned from straight down by the smallest rotation that points its optical axis at
    (1, 0, 0). The true hand2eye (= cam_H_tool) has a translation of length N(0, 0.3 m) and a rotation of angle
    N(0, 90 deg), both along directions normalised from Eigen's ``Random() - 0.5`` (uniform in [-1.5, 0.5]^3:
    a quirk of their code, kept). Two deviations, both stated: the pixel noise is i.i.d. Gaussian per coordinate
    with the given sigma (theirs is N(0, sigma) along a random direction, i.e. sigma/sqrt(2) per coordinate on
    average, which is not the model the Fisher information assumes), and the robot-noise directions are uniform
    on the sphere.
``industrial``
    Close range: the 7 x 7 HALCON plate at 12.5 mm (``graphcal.synthetic.halcon_plate_points``); pinhole
    f = 1500 px, c = (640, 512), 1280 x 1024, no distortion; 20 views 0.25-0.45 m from the plate, tilted 0-35 deg
    off its normal, rolled +-90 deg about the optical axis, aim point jittered +-10 mm, redrawn until every mark
    is 10 px inside the image (as reference/gtsam-notes.md section 3). Per trial the camera sits at
    (U(-60, 60), U(-60, 60), U(40, 150)) mm in the tool frame, turned U(-180, 180) deg about the tool z axis and
    N(0, 5 deg) off it about a random horizontal axis; the plate lies on the table at x U(0.4, 0.7) m,
    y U(-0.3, 0.3) m, z U(-0.05, 0.05) m, facing up, yawed U(-180, 180) deg and tilted U(-3, 3) deg about x and y.

The robot poses follow from the views: ``tool_H_base_i = X^-1 cam_H_cal_i Z^-1`` (moving camera). The marks are
``cv2.projectPoints`` of the true chain plus noise (never graphcal's projection).

Noise and sweeps: pixel noise 0, 0.1, 0.2, 0.5, 1, 2, 5 px with exact robot poses; then, at 0.2 px, robot
translation noise 0.1, 0.5, 1, 2 mm and robot rotation noise 0.01, 0.05, 0.1, 0.2 deg (each reported tool pose
``base_H_tool_i`` right-multiplied, i.e. in the tool frame, by a translation of length N(0, s_t) along a uniform
random direction, resp. a rotation of angle N(0, s_r) about a uniform random axis, as Koide's model). Common
random numbers: within a trial the scene, the standard-normal pixel noise and the robot-noise draws are the same
at every level of a sweep, only scaled; the seeds are ``SeedSequence([seed, geometry, setup, trial])``.

Methods on the same marks and robot poses:

* graphcal: ``graphcal.calibrate`` with its own closed-form start values, ``pixel_sigma`` = the true pixel noise
  (1 at 0 px; it scales the cost only);
* OpenCV ``calibrateHandEye`` (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS) on ``cv2.solvePnP`` (ITERATIVE) plate
  poses of the same marks; the plate pose, which it does not estimate, is the chordal mean (rotation: SVD
  projection of the summed matrices; translation: mean) of the per-image chain ``Z_i = A_i^-1 X^-1 cam_H_cal_i``;
* OpenCV ``calibrateRobotWorldHandEye`` (SHAH, LI) on the same PnP poses (world2cam = cam_H_cal_i, base2gripper
  = A_i; outputs gripper2cam = X and base2world = Z^-1).

Metrics, for X (moving: cam_H_tool; stationary: cam_H_base) and Z (moving: base_H_cal; stationary: tool_H_cal),
graphcal's unknowns: rotation error = angle of ``R_true^T R_est`` (deg); translation error
``|t_est - t_true|`` (mm, which equals Koide's ``|t(X_true^-1 X_est)|``); median and 95th percentile over the
trials. The bound: per trial the Fisher information ``F`` at the truth (``bench/crlb.py``: central differences of
cv2.projectPoints in gtsam's right-perturbation tangent), and the efficiency ratio = mean over trials of
``e^T F e / 12`` with its standard error, ``e = [Log(X_true^-1 X_hat), Log(Z_true^-1 Z_hat)]``; 1 for an
efficient estimator. With robot noise the bound (pixel noise only) is no longer a bound of the actual error;
the ratio is printed there to show how much the robot noise adds.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path

from _machine import cpu_model, git_state  # noqa: E402  (bench/ is the script's folder)

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import _se3 as se3  # noqa: E402  (bench/ is the script's folder)
import cv2  # noqa: E402
import numpy as np  # noqa: E402

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE.parent))
sys.path.insert(0, str(_HERE))

from crlb import crlb_summary, fisher_information, tangent_error  # noqa: E402

import graphcal  # noqa: E402
from graphcal import HandEyeProblem, Observation, PinholeCamera, calibrate  # noqa: E402
from graphcal.synthetic import halcon_plate_points  # noqa: E402

cv2.setNumThreads(1)

GEOMETRIES = ("koide", "industrial")
SETUPS = ("moving", "stationary")
METHODS = ("graphcal", "TSAI", "PARK", "HORAUD", "ANDREFF", "DANIILIDIS", "SHAH", "LI")
CV_METHODS = METHODS[1:]
#: Optional (--eiv): graphcal with the robot poses as noisy variables and their noise estimated
#: (``calibrate(..., estimate_robot_noise=True)``), run at the robot-noise points only (about 2 s a solve).
EIV = "graphcal-EIV"
OPTIONS = {"eiv": False}
HAND_EYE = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD = {"SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
METRICS = ("x_rot_deg", "x_trans_mm", "z_rot_deg", "z_trans_mm")
METRIC_LABELS = {"x_rot_deg": "X rot °", "x_trans_mm": "X trans mm", "z_rot_deg": "Z rot °", "z_trans_mm": "Z trans mm"}

FULL = {
    "trials": 100,
    "pixel": (0.0, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0),
    "trans_mm": (0.1, 0.5, 1.0, 2.0),
    "rot_deg": (0.01, 0.05, 0.1, 0.2),
}
QUICK = {"trials": 10, "pixel": (0.0, 0.2, 1.0, 5.0), "trans_mm": (0.5, 2.0), "rot_deg": (0.05, 0.2)}
ROBOT_SWEEP_PIXEL_NOISE = 0.2
EFFICIENCY_RANGE = (0.1, 1.0)  # pixel noise levels the [0.9, 1.1] target applies to
DEFAULT_SEED = 4
BOUND_DRAWS = 200  # per trial, to turn the bound into medians and percentiles comparable with the tables


# ============================================================================================ small geometry
def _rotation_error_deg(R_true, R_est) -> float:
    """Geodesic angle of R_true^T R_est, accurate at every angle (cv2.Rodrigues returns 0 below 1e-5 rad)."""
    d = R_true.T @ R_est
    s = 0.5 * math.sqrt((d[2, 1] - d[1, 2]) ** 2 + (d[0, 2] - d[2, 0]) ** 2 + (d[1, 0] - d[0, 1]) ** 2)
    return math.degrees(math.atan2(s, 0.5 * (np.trace(d) - 1.0)))


def _project(K, points, cam_H_cal) -> np.ndarray:
    """cv2.projectPoints of the plate points seen from cam_H_cal (moved into the camera frame first, see crlb)."""
    p_cam = np.ascontiguousarray(points @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3])
    uv, _ = cv2.projectPoints(p_cam, np.zeros(3), np.zeros(3), K, np.zeros(5))
    return uv.reshape(-1, 2)


# ============================================================================================ scenes
class Scene:
    """One trial's truth: camera, plate points, true plate poses in the camera per image, true X and Z."""

    def __init__(self, K, width, height, points, views, X, Z, setup):
        self.K, self.width, self.height = K, width, height
        self.points = np.ascontiguousarray(points, dtype=np.float64)
        self.views = np.array(views)  # (M, 4, 4) true cam_H_cal
        self.X, self.Z, self.setup = X, Z, setup
        # Chain middles A_i = X^-1 C_i Z^-1: tool_H_base (moving) or base_H_tool (stationary).
        self.middles = np.array([se3.inv(X) @ c @ se3.inv(Z) for c in self.views])
        self.base_H_tool = np.array([se3.inv(a) for a in self.middles]) if setup == "moving" else self.middles.copy()
        self.pixels = np.array([_project(K, self.points, c) for c in self.views])  # (M, N, 2) exact


def _koide_views():
    """Koide & Menegatti's 18 camera poses (world<-eye), in their loop order (z, then y, then x)."""
    target = np.array([1.0, 0.0, 0.0])
    r0 = se3.rot([0, 1, 0], math.pi)
    views = []
    for z in (0.75, 1.0):
        for y in (-0.5, 0.0, 0.5):
            for x in (0.5, 1.0, 1.5):
                pos = np.array([x, y, z])
                z_from = r0[:, 2]
                z_to = (target - pos) / np.linalg.norm(target - pos)
                angle = math.acos(np.clip(z_from @ z_to, -1.0, 1.0))
                axis = np.cross(z_to, z_from)
                rot = se3.rot(-axis, angle) @ r0 if np.linalg.norm(axis) > 1e-12 else r0
                views.append(se3.transform(rot, pos))
    return views


def _eigen_random_direction(rng) -> np.ndarray:
    # Koide's (Eigen::Vector3d::Random() - Ones * 0.5).normalized(): Random() is uniform in [-1, 1].
    v = rng.uniform(-1.0, 1.0, 3) - 0.5
    return v / np.linalg.norm(v)


def koide_scene(rng, setup: str) -> Scene:
    K = np.array([[300.0, 0.0, 320.0], [0.0, 300.0, 240.0], [0.0, 0.0, 1.0]])
    rows, cols, pitch = 7, 5, 0.1
    points = np.array(
        [[(i - (rows - 1) / 2) * pitch, (j - (cols - 1) / 2) * pitch, 0.0] for i in range(rows) for j in range(cols)]
    )
    world_H_obj = se3.transform(np.eye(3), [1.0, 0.0, 0.0])
    trans = rng.normal(0.0, 0.3)
    angle = math.radians(rng.normal(0.0, 90.0))
    axis = _eigen_random_direction(rng)
    cam_H_tool = se3.transform(se3.rot(axis, angle), _eigen_random_direction(rng) * trans)
    world_H_cams = _koide_views()
    views = [se3.inv(w) @ world_H_obj for w in world_H_cams]
    if setup == "moving":
        X, Z = cam_H_tool, world_H_obj  # cam_H_tool, base_H_cal
    else:
        # Eye-to-hand analogue: the same relative views, the camera fixed 1 m above the base origin looking down,
        # the plate carried by the tool (tool_H_cal drawn like Koide's hand2eye).
        X = se3.inv(se3.transform(se3.rot([1, 0, 0], math.pi), [0.0, 0.0, 1.0]))  # cam_H_base
        Z = cam_H_tool  # tool_H_cal
    return Scene(K, 640, 480, points, views, X, Z, setup)


def _industrial_view(rng, centre) -> np.ndarray:
    """cal_H_cam of a camera looking at the plate (as graphcal.synthetic: distance, tilt, roll, aim jitter)."""
    dist = rng.uniform(0.25, 0.45)
    tilt = math.radians(rng.uniform(0.0, 35.0))
    az = rng.uniform(0.0, 2 * math.pi)
    roll = math.radians(rng.uniform(-90.0, 90.0))
    rot = se3.rot([math.cos(az), math.sin(az), 0.0], tilt) @ se3.rot([0, 0, 1], roll)
    aim = centre + np.r_[rng.uniform(-0.01, 0.01, 2), 0.0]
    return se3.transform(rot, aim + rot @ np.array([0.0, 0.0, -dist]))


def industrial_scene(rng, setup: str) -> Scene:
    K = np.array([[1500.0, 0.0, 640.0], [0.0, 1500.0, 512.0], [0.0, 0.0, 1.0]])
    width, height, margin = 1280, 1024, 10.0
    points = halcon_plate_points()
    views = []
    while len(views) < 20:
        c = se3.inv(_industrial_view(rng, points.mean(axis=0)))
        uv = _project(K, points, c)
        if (uv < margin).any() or (uv[:, 0] > width - 1 - margin).any() or (uv[:, 1] > height - 1 - margin).any():
            continue
        views.append(c)
    horizontal = np.r_[se3.unit(rng)[:2], 0.0]
    tool_H_cam = se3.transform(
        se3.rot([0, 0, 1], math.radians(rng.uniform(-180, 180))) @ se3.rot(horizontal, math.radians(rng.normal(0, 5))),
        [rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), rng.uniform(0.04, 0.15)],
    )
    table = se3.rot([0, 0, 1], math.radians(rng.uniform(-180, 180))) @ se3.rot(
        [1, 0, 0], math.radians(rng.uniform(-3, 3))
    )
    table = table @ se3.rot([0, 1, 0], math.radians(rng.uniform(-3, 3))) @ se3.rot([1, 0, 0], math.pi)
    base_H_cal = se3.transform(table, [rng.uniform(0.4, 0.7), rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 0.05)])
    if setup == "moving":
        X, Z = se3.inv(tool_H_cam), base_H_cal
    else:
        # Eye-to-hand: camera 0.9 m above the table looking down (yawed, a few degrees off vertical), plate on
        # the flange (tool_H_cal drawn like the moving camera's tool_H_cam).
        base_H_cam = se3.transform(
            se3.rot([0, 0, 1], math.radians(rng.uniform(-180, 180)))
            @ se3.rot(horizontal, math.radians(rng.uniform(0, 5)))
            @ se3.rot([1, 0, 0], math.pi),
            [rng.uniform(0.4, 0.7), rng.uniform(-0.3, 0.3), 0.9],
        )
        X, Z = se3.inv(base_H_cam), tool_H_cam
    return Scene(K, width, height, points, views, X, Z, setup)


SCENES = {"koide": koide_scene, "industrial": industrial_scene}


# ============================================================================================ noise
class TrialNoise:
    """Standard-normal draws of one trial, scaled per sweep level (common random numbers)."""

    def __init__(self, rng, num_images: int, num_points: int):
        self.pixel = rng.normal(size=(num_images, num_points, 2))
        self.t_dir = np.array([se3.unit(rng) for _ in range(num_images)])
        self.t_len = rng.normal(size=num_images)
        self.r_axis = np.array([se3.unit(rng) for _ in range(num_images)])
        self.r_ang = rng.normal(size=num_images)

    def robot(self, base_H_tool: np.ndarray, trans_m: float, rot_rad: float) -> np.ndarray:
        out = base_H_tool.copy()
        if trans_m == 0.0 and rot_rad == 0.0:
            return out
        for i in range(len(out)):
            delta = se3.transform(
                se3.rot(self.r_axis[i], rot_rad * self.r_ang[i]), self.t_dir[i] * trans_m * self.t_len[i]
            )
            out[i] = base_H_tool[i] @ delta
        return out


# ============================================================================================ methods
def _pnp(K, points, pixels) -> np.ndarray:
    poses = []
    for pix in pixels:
        ok, rvec, tvec = cv2.solvePnP(points, np.ascontiguousarray(pix), K, np.zeros(5), flags=cv2.SOLVEPNP_ITERATIVE)
        if not ok:
            raise RuntimeError("solvePnP failed")
        poses.append(se3.transform(cv2.Rodrigues(rvec)[0], tvec.ravel()))
    return np.array(poses)


def _opencv_methods(setup, middles, cam_H_cal) -> dict:
    """X and Z of every OpenCV method from the (noisy) middles A_i and PnP plate poses."""
    out = {}
    a_inv = np.array([se3.inv(a) for a in middles])  # moving: base_H_tool ("gripper2base")
    r_g2b = [np.ascontiguousarray(a[:3, :3]) for a in a_inv]
    t_g2b = [np.ascontiguousarray(a[:3, 3:4]) for a in a_inv]
    r_t2c = [np.ascontiguousarray(c[:3, :3]) for c in cam_H_cal]
    t_t2c = [np.ascontiguousarray(c[:3, 3:4]) for c in cam_H_cal]
    for name, flag in HAND_EYE.items():
        try:
            r, t = cv2.calibrateHandEye(r_g2b, t_g2b, r_t2c, t_t2c, method=flag)
            x_inv = se3.transform(se3.project_to_rotation(r), t.ravel())  # cam2gripper = X^-1
            X = se3.inv(x_inv)
            zs = np.matmul(np.matmul(a_inv, x_inv), cam_H_cal)  # Z_i = A_i^-1 X^-1 C_i
            Z = se3.transform(se3.project_to_rotation(zs[:, :3, :3].sum(axis=0)), zs[:, :3, 3].mean(axis=0))
            out[name] = (X, Z) if np.all(np.isfinite(X)) and np.all(np.isfinite(Z)) else None
        except cv2.error:
            out[name] = None
    r_b2g = [np.ascontiguousarray(a[:3, :3]) for a in middles]
    t_b2g = [np.ascontiguousarray(a[:3, 3:4]) for a in middles]
    for name, flag in ROBOT_WORLD.items():
        try:
            r_b2w, t_b2w, r_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(r_t2c, t_t2c, r_b2g, t_b2g, method=flag)
            X = se3.transform(se3.project_to_rotation(r_g2c), t_g2c.ravel())
            Z = se3.inv(se3.transform(se3.project_to_rotation(r_b2w), t_b2w.ravel()))
            out[name] = (X, Z) if np.all(np.isfinite(X)) and np.all(np.isfinite(Z)) else None
        except cv2.error:
            out[name] = None
    return out


def _graphcal(scene: Scene, pixels, base_H_tool, sigma: float, start=None, **options):
    camera = PinholeCamera(scene.K, np.zeros(5), scene.width, scene.height)
    obs = [Observation(scene.points, p) for p in pixels]
    problem = HandEyeProblem(scene.setup, camera, obs, base_H_tool)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = calibrate(problem, start=start, pixel_sigma=sigma if sigma > 0 else 1.0, **options)
    x_name, z_name = problem.unknown_names
    _graphcal.warnings.extend(str(w.message) for w in caught)
    return result.poses[x_name], result.poses[z_name], result


_graphcal.warnings = []  # messages of the warnings graphcal issued (a worker's own list under --jobs)


def _errors(scene: Scene, X, Z) -> dict:
    return {
        "x_rot_deg": _rotation_error_deg(scene.X[:3, :3], X[:3, :3]),
        "x_trans_mm": 1e3 * float(np.linalg.norm(X[:3, 3] - scene.X[:3, 3])),
        "z_rot_deg": _rotation_error_deg(scene.Z[:3, :3], Z[:3, :3]),
        "z_trans_mm": 1e3 * float(np.linalg.norm(Z[:3, 3] - scene.Z[:3, 3])),
    }


def run_point(
    scene: Scene,
    noise: TrialNoise,
    F1: np.ndarray,
    pixel_sigma: float,
    trans_m: float,
    rot_rad: float,
    eiv: bool = False,
) -> dict:
    """All methods on one noisy data set. F1 is the Fisher information at 1 px."""
    pixels = scene.pixels + pixel_sigma * noise.pixel
    base_H_tool = noise.robot(scene.base_H_tool, trans_m, rot_rad)
    middles = np.array([se3.inv(b) for b in base_H_tool]) if scene.setup == "moving" else base_H_tool
    out = {"errors": {}, "failures": []}
    t0 = time.perf_counter()
    try:
        X, Z, result = _graphcal(scene, pixels, base_H_tool, pixel_sigma)
        out["errors"]["graphcal"] = _errors(scene, X, Z)
        e = tangent_error(scene.X, X, scene.Z, Z)
        out["nees"] = float(e @ F1 @ e) / pixel_sigma**2 / 12.0 if pixel_sigma > 0 else math.nan
        out["graphcal_converged"] = bool(result.converged)
    except Exception as exc:  # noqa: BLE001 - a failure is a result here
        out["failures"].append(("graphcal", f"{type(exc).__name__}: {exc}"))
        out["nees"] = math.nan
    out["graphcal_seconds"] = time.perf_counter() - t0
    if eiv:
        try:
            X, Z, _ = _graphcal(scene, pixels, base_H_tool, pixel_sigma, estimate_robot_noise=True)
            out["errors"][EIV] = _errors(scene, X, Z)
        except Exception as exc:  # noqa: BLE001
            out["failures"].append((EIV, f"{type(exc).__name__}: {exc}"))
    plates = _pnp(scene.K, scene.points, pixels)
    for name, xz in _opencv_methods(scene.setup, middles, plates).items():
        if xz is None:
            out["failures"].append((name, "no finite result"))
        else:
            out["errors"][name] = _errors(scene, *xz)
    return out


# ============================================================================================ protocol
def sweep_points(cfg: dict) -> list[tuple[str, float, float, float]]:
    """(sweep, level, pixel sigma, robot trans m, robot rot rad) for every point of the protocol."""
    pts = [("pixel", s, s, 0.0, 0.0) for s in cfg["pixel"]]
    pts += [("robot_trans", t, ROBOT_SWEEP_PIXEL_NOISE, t * 1e-3, 0.0) for t in cfg["trans_mm"]]
    pts += [("robot_rot", r, ROBOT_SWEEP_PIXEL_NOISE, 0.0, math.radians(r)) for r in cfg["rot_deg"]]
    return pts


def run_trial(args) -> dict:
    geometry, setup, trial, seed, points = args
    ss = np.random.SeedSequence([seed, GEOMETRIES.index(geometry), SETUPS.index(setup), trial])
    scene_rng, noise_rng = (np.random.default_rng(s) for s in ss.spawn(2))
    scene = SCENES[geometry](scene_rng, setup)
    noise = TrialNoise(noise_rng, len(scene.views), len(scene.points))
    F1 = fisher_information(scene.K, None, scene.points, scene.middles, scene.X, scene.Z, sigma=1.0)
    bound = crlb_summary(F1)
    # Errors an efficient estimator would make at 1 px: draws of N(0, F^-1), as the four error norms.
    draws = np.random.default_rng(ss.spawn(3)[2]).multivariate_normal(np.zeros(12), np.linalg.inv(F1), BOUND_DRAWS)
    bound["draws"] = {
        "x_rot_deg": np.degrees(np.linalg.norm(draws[:, 0:3], axis=1)),
        "x_trans_mm": 1e3 * np.linalg.norm(draws[:, 3:6], axis=1),
        "z_rot_deg": np.degrees(np.linalg.norm(draws[:, 6:9], axis=1)),
        "z_trans_mm": 1e3 * np.linalg.norm(draws[:, 9:12], axis=1),
    }
    results = {}
    for sweep, level, pix, tr, rot in points:
        eiv = OPTIONS["eiv"] and (sweep != "pixel" or level == ROBOT_SWEEP_PIXEL_NOISE)
        results[(sweep, level)] = run_point(scene, noise, F1, pix, tr, rot, eiv=eiv)
    caught, _graphcal.warnings[:] = list(_graphcal.warnings), []
    return {
        "geometry": geometry,
        "setup": setup,
        "trial": trial,
        "bound_1px": bound,
        "results": results,
        "warnings": caught,
    }


def self_check(seed: int) -> list[str]:
    """Noise-free data: every method must recover the truth, and graphcal's information must equal F."""
    lines = []
    for geometry in GEOMETRIES:
        for setup in SETUPS:
            ss = np.random.SeedSequence([seed, 99, GEOMETRIES.index(geometry), SETUPS.index(setup)])
            scene = SCENES[geometry](np.random.default_rng(ss), setup)
            worst = {}
            noise = TrialNoise(np.random.default_rng(0), len(scene.views), len(scene.points))
            r = run_point(scene, noise, np.eye(12), 0.0, 0.0, 0.0)
            for m, e in r["errors"].items():
                worst[m] = max(e["x_rot_deg"], e["z_rot_deg"]), max(e["x_trans_mm"], e["z_trans_mm"])
            F = fisher_information(scene.K, None, scene.points, scene.middles, scene.X, scene.Z)
            names = HandEyeProblem(
                scene.setup,
                PinholeCamera(scene.K, np.zeros(5), scene.width, scene.height),
                [Observation(scene.points, p) for p in scene.pixels],
                scene.base_H_tool,
            ).unknown_names
            # graphcal started at the truth (its closed form is not under test here): its information there.
            start = {names[0]: scene.X, names[1]: scene.Z}
            try:
                _, _, res = _graphcal(scene, scene.pixels, scene.base_H_tool, 1.0, start=start)
                rel = f"{float(np.abs(res.information - F).max() / np.abs(F).max()):.1e}"
            except Exception as exc:  # noqa: BLE001
                # Exactly noise-free marks can trip OpenCV's IPPE (see the notes); 1e-3 px of noise moves the
                # estimate, and so the information, by ~1e-6 only.
                jitter = 1e-3 * np.random.default_rng(1).normal(size=scene.pixels.shape)
                _, _, res = _graphcal(scene, scene.pixels + jitter, scene.base_H_tool, 1.0, start=start)
                rel = (
                    f"{float(np.abs(res.information - F).max() / np.abs(F).max()):.1e} (with 1e-3 px of "
                    f"noise: on the exact marks calibrate started at the truth raised {type(exc).__name__}: {exc})"
                )
            bad = [m for m, (a, b) in worst.items() if a > 1e-6 or b > 1e-3]
            ok = worst.values()
            lines.append(
                f"- {geometry}/{setup}, 0 px: largest error of the methods that returned "
                f"{max(a for a, _ in ok):.1e} deg, {max(b for _, b in ok):.1e} mm"
                f"{' (too large: ' + ', '.join(bad) + ')' if bad else ''}; failures: "
                f"{'; '.join(f'{m} ({w})' for m, w in r['failures']) or 'none'}; graphcal's information at the truth "
                f"vs the independent F: largest difference {rel} of max|F|"
            )
    return lines


# ============================================================================================ reporting
def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "–"
    if v == 0:
        return "0"
    if abs(v) < 1e-3:
        return f"{v:.1e}"
    return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.2e}"


def collect(trials: list[dict], geometry: str, setup: str, key) -> dict:
    """method -> metric -> array over trials (NaN where the method failed), plus nees array, failures."""
    rows = [t for t in trials if t["geometry"] == geometry and t["setup"] == setup]
    ran = any(
        EIV in t["results"][key]["errors"] or any(f[0] == EIV for f in t["results"][key]["failures"]) for t in rows
    )
    methods = METHODS + ((EIV,) if ran else ())
    out = {m: {k: [] for k in METRICS} for m in methods}
    nees, fails = [], {m: 0 for m in methods}
    for t in rows:
        r = t["results"][key]
        for m in methods:
            e = r["errors"].get(m)
            if e is None:
                fails[m] += 1
            for k in METRICS:
                out[m][k].append(math.nan if e is None else e[k])
        nees.append(r["nees"])
    arrays = {m: {k: np.array(v) for k, v in d.items()} for m, d in out.items()}
    return {"errors": arrays, "nees": np.array(nees), "failures": fails, "n": len(rows), "methods": methods}


def _stat(a: np.ndarray, q: float) -> float:
    """Percentile with failures counted as infinitely bad."""
    b = np.where(np.isnan(a), np.inf, a)
    with np.errstate(invalid="ignore"):
        return float(np.percentile(b, q, method="linear")) if len(b) else math.nan


def error_table(trials, geometry, setup, sweep, levels, unit) -> list[str]:
    lines = [
        f"| {unit} | method | " + " | ".join(METRIC_LABELS[k] for k in METRICS) + " | failed |",
        "|---|---|" + "---|" * len(METRICS) + "---|",
    ]
    for level in levels:
        c = collect(trials, geometry, setup, (sweep, level))
        for m in c["methods"]:
            cells = [f"{_fmt(_stat(c['errors'][m][k], 50))} / {_fmt(_stat(c['errors'][m][k], 95))}" for k in METRICS]
            name = f"**{m}**" if m.startswith("graphcal") else m
            lines.append(f"| {_fmt(level)} | {name} | " + " | ".join(cells) + f" | {c['failures'][m]} |")
    return lines


def _ratio_cell(nees: np.ndarray) -> str:
    v = nees[np.isfinite(nees)]
    if len(v) < 2:
        return "–"
    return f"{v.mean():.3f} ± {v.std(ddof=1) / math.sqrt(len(v)):.3f}"


def efficiency_table(trials, geometry, setup, cfg) -> list[str]:
    head = (
        "| pixel σ | trials | e^T F e / 12 (mean ± SE) | "
        + " | ".join(f"best OpenCV / graphcal, {METRIC_LABELS[k]} (median)" for k in METRICS)
        + " |"
    )
    lines = [head, "|---|---|---|" + "---|" * len(METRICS)]
    pooled = []
    for level in cfg["pixel"]:
        c = collect(trials, geometry, setup, ("pixel", level))
        if EFFICIENCY_RANGE[0] <= level <= EFFICIENCY_RANGE[1]:
            pooled.append(c["nees"])
        cells = ["–"] * len(METRICS) if level == 0 else _best_ratio_cells(c)
        lines.append(
            f"| {_fmt(level)} | {c['n']} | {_ratio_cell(c['nees']) if level > 0 else '–'} | " + " | ".join(cells) + " |"
        )
    if pooled:
        # The levels share each trial's noise draw (common random numbers), so they are not independent samples:
        # average each trial over the levels first, then take the mean and its standard error over the trials.
        per_trial = np.nanmean(np.stack(pooled), axis=0) if len(pooled) > 1 else pooled[0]
        lo, hi = EFFICIENCY_RANGE
        lines.append(
            f"| pooled {_fmt(lo)}–{_fmt(hi)} (per-trial mean over the levels) | {np.isfinite(per_trial).sum()} | "
            f"{_ratio_cell(per_trial)} | " + " | ".join("" for _ in METRICS) + " |"
        )
    return lines


def _best_ratio_cells(c, method: str = "graphcal") -> list[str]:
    cells = []
    for k in METRICS:
        g = _stat(c["errors"][method][k], 50)
        best = min(CV_METHODS, key=lambda m: _stat(c["errors"][m][k], 50))
        cells.append(f"{_stat(c['errors'][best][k], 50) / g:.2f}x ({best})")
    return cells


def robot_ratio_table(trials, geometry, setup, cfg) -> list[str]:
    points = [("pixel", ROBOT_SWEEP_PIXEL_NOISE, "none")] if ROBOT_SWEEP_PIXEL_NOISE in cfg["pixel"] else []
    points += [("robot_trans", lv, f"{_fmt(lv)} mm") for lv in cfg["trans_mm"]]
    points += [("robot_rot", lv, f"{_fmt(lv)} °") for lv in cfg["rot_deg"]]
    eiv = all(EIV in collect(trials, geometry, setup, (sw, lv))["methods"] for sw, lv, _ in points)
    labels = [f"best OpenCV / graphcal, {METRIC_LABELS[k]}" for k in METRICS]
    if eiv:
        labels += [f"best OpenCV / {EIV}, {METRIC_LABELS[k]}" for k in METRICS]
    lines = [
        f"| robot noise (at {ROBOT_SWEEP_PIXEL_NOISE} px) | e^T F e / 12 (pixel-only bound, not a bound here) | "
        + " | ".join(labels)
        + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for sweep, level, label in points:
        c = collect(trials, geometry, setup, (sweep, level))
        cells = _best_ratio_cells(c) + (_best_ratio_cells(c, EIV) if eiv else [])
        lines.append(f"| {label} | {_ratio_cell(c['nees'])} | " + " | ".join(cells) + " |")
    return lines


def bound_median(rows, k: str, q: float = 50) -> float:
    """Percentile at 1 px of the error norm an efficient estimator makes (pooled draws of N(0, F^-1))."""
    return float(np.percentile(np.concatenate([t["bound_1px"]["draws"][k] for t in rows]), q))


def bound_table(trials, geometry, setup, level: float) -> list[str]:
    """graphcal's errors against the bound's at one pixel level: RMS, and median / 95th percentile."""
    rows = [t for t in trials if t["geometry"] == geometry and t["setup"] == setup]
    c = collect(trials, geometry, setup, ("pixel", level))
    lines = ["| | " + " | ".join(METRIC_LABELS[k] for k in METRICS) + " |", "|---|" + "---|" * len(METRICS)]
    g = c["errors"]["graphcal"]
    lines.append("| graphcal, RMS | " + " | ".join(_fmt(float(np.sqrt(np.nanmean(g[k] ** 2)))) for k in METRICS) + " |")
    lines.append(
        "| CRLB, RMS (root of the mean block trace of F^-1) | "
        + " | ".join(_fmt(level * float(np.sqrt(np.mean([t["bound_1px"][k] ** 2 for t in rows])))) for k in METRICS)
        + " |"
    )
    lines.append(
        "| graphcal, median / 95th pct | "
        + " | ".join(f"{_fmt(_stat(g[k], 50))} / {_fmt(_stat(g[k], 95))}" for k in METRICS)
        + " |"
    )
    lines.append(
        f"| CRLB, median / 95th pct (N(0, F^-1), {BOUND_DRAWS} draws per trial) | "
        + " | ".join(
            f"{_fmt(level * bound_median(rows, k))} / {_fmt(level * bound_median(rows, k, 95))}" for k in METRICS
        )
        + " |"
    )
    return lines


def headline(trials, geometry, setup, level) -> list[str]:
    c = collect(trials, geometry, setup, ("pixel", level))
    lines = ["| method | " + " | ".join(METRIC_LABELS[k] for k in METRICS) + " |", "|---|" + "---|" * len(METRICS)]
    for m in c["methods"]:
        cells = [f"{_fmt(_stat(c['errors'][m][k], 50))} / {_fmt(_stat(c['errors'][m][k], 95))}" for k in METRICS]
        lines.append(f"| {f'**{m}**' if m.startswith('graphcal') else m} | " + " | ".join(cells) + " |")
    return lines


def _short(text: str, n: int = 110) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 3] + "..."


def machine() -> list[str]:
    cpu = cpu_model()
    return [
        f"- machine: {os.cpu_count()} CPUs (nproc), {cpu}, {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, gtsam {importlib.metadata.version('gtsam')}, "
        f"OpenCV {cv2.__version__}, graphcal {graphcal.__version__}; single-threaded (OMP_NUM_THREADS=1, "
        "cv2.setNumThreads(1))",
        f"- {git_state()}",
    ]


# ============================================================================================ plots
def plot(trials, geometry, setup, cfg, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sweeps = (
        ("pixel", [s for s in cfg["pixel"] if s > 0], "pixel noise σ [px] (exact robot poses)"),
        ("robot_trans", list(cfg["trans_mm"]), f"robot translation noise [mm] (at {ROBOT_SWEEP_PIXEL_NOISE} px)"),
        ("robot_rot", list(cfg["rot_deg"]), f"robot rotation noise [°] (at {ROBOT_SWEEP_PIXEL_NOISE} px)"),
    )
    rows_ = [t for t in trials if t["geometry"] == geometry and t["setup"] == setup]
    fig, axes = plt.subplots(len(METRICS), len(sweeps), figsize=(16, 15), squeeze=False)
    styles = {m: dict(marker="o", lw=1.2) for m in METHODS}
    styles["graphcal"] = dict(marker="s", lw=2.6, color="black")
    styles[EIV] = dict(marker="D", lw=2.6, color="tab:gray", ls=":")
    for col, (sweep, levels, xlabel) in enumerate(sweeps):
        keys = [(sweep, level) for level in levels]
        if sweep != "pixel" and ROBOT_SWEEP_PIXEL_NOISE in cfg["pixel"]:
            # Robot noise 0 at the same pixel noise is the pixel sweep's point.
            levels, keys = [0.0] + levels, [("pixel", ROBOT_SWEEP_PIXEL_NOISE)] + keys
        cs = [collect(trials, geometry, setup, key) for key in keys]
        methods = METHODS + ((EIV,) if all(EIV in c["methods"] for c in cs) else ())
        stats = {m: {k: [_stat(c["errors"][m][k], 50) for c in cs] for k in METRICS} for m in methods}
        for row, k in enumerate(METRICS):
            ax = axes[row][col]
            for m in methods:
                ax.plot(levels, stats[m][k], label=m, **styles[m])
            if sweep == "pixel":
                med = bound_median(rows_, k)
                ax.plot(
                    levels,
                    [lv * med for lv in levels],
                    color="tab:olive",
                    ls="--",
                    lw=2,
                    zorder=5,
                    label="CRLB (median of N(0, F^-1))",
                )
                ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(f"median {METRIC_LABELS[k]}")
    axes[0][0].legend(fontsize=8, ncol=2)
    if EIV in axes[0][1].get_legend_handles_labels()[1]:
        axes[0][1].legend(fontsize=8, ncol=2)
    n = len(rows_)
    fig.suptitle(
        f"graphcal vs OpenCV, {geometry} geometry, {setup} camera: median errors over {n} trials "
        "(X = camera pose, Z = plate pose)"
    )
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


# ============================================================================================ main
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="10 trials per point, reduced sweep (make bench)")
    mode.add_argument("--full", action="store_true", help="100 trials per point, the whole protocol (default)")
    ap.add_argument("--trials", type=int, help="override the number of trials per point")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--geometries", default=",".join(GEOMETRIES))
    ap.add_argument("--setups", default="moving", help="comma list of moving, stationary")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument(
        "--eiv",
        action="store_true",
        help=f"also {EIV} (calibrate with estimate_robot_noise=True) at the robot-noise points (slow)",
    )
    ap.add_argument("--plot-dir", type=Path, default=None, help="where the PNGs go (default bench/plots for --full)")
    args = ap.parse_args(argv)
    cfg = dict(QUICK if args.quick else FULL)
    if args.trials:
        cfg["trials"] = args.trials
    geometries = [g for g in args.geometries.split(",") if g]
    setups = [s for s in args.setups.split(",") if s]
    for g in geometries:
        if g not in GEOMETRIES:
            ap.error(f"unknown geometry {g!r}")
    for s in setups:
        if s not in SETUPS:
            ap.error(f"unknown setup {s!r}")
    plot_dir = args.plot_dir if args.plot_dir is not None else (None if args.quick else _HERE / "plots")
    OPTIONS["eiv"] = args.eiv
    points = sweep_points(cfg)

    t_start = time.perf_counter()
    print(f"# Accuracy (issue 4): {'quick' if args.quick else 'full'} run\n")
    print(f"Command: `.venv/bin/python bench/accuracy.py {' '.join(argv if argv is not None else sys.argv[1:])}`\n")
    print("\n".join(machine()))
    extra = f"; with {EIV}" if args.eiv else ""
    print(
        f"- seed {args.seed}; {cfg['trials']} trials per point{extra}; pixel noise {list(cfg['pixel'])} px; robot "
        "noise at "
        f"{ROBOT_SWEEP_PIXEL_NOISE} px: translation {list(cfg['trans_mm'])} mm, rotation {list(cfg['rot_deg'])} °"
    )
    print("\nSelf-check on noise-free data:\n")
    print("\n".join(self_check(args.seed)))
    sys.stdout.flush()

    jobs = [(g, s, t, args.seed, points) for g in geometries for s in setups for t in range(cfg["trials"])]
    if args.jobs > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(args.jobs) as pool:
            trials = pool.map(run_trial, jobs, chunksize=1)
    else:
        trials = [run_trial(j) for j in jobs]
    elapsed = time.perf_counter() - t_start

    for g in geometries:
        for s in setups:
            rows = [t for t in trials if t["geometry"] == g and t["setup"] == s]
            gsec = [r["graphcal_seconds"] for t in rows for r in t["results"].values()]
            nonconv = sum(r.get("graphcal_converged") is False for t in rows for r in t["results"].values())
            fails = [f for t in rows for r in t["results"].values() for f in r["failures"]]
            warns = [w for t in rows for w in t["warnings"]]
            print(f"\n## {g} geometry, {s} camera\n")
            print(
                f"graphcal: median solve {1e3 * np.median(gsec):.0f} ms (start values included); "
                f"{nonconv} of {len(gsec)} solves returned but not flagged converged; method failures: "
                f"{len(fails)}{' (' + '; '.join(sorted({f'{m}: {w}' for m, w in fails})[:5]) + ')' if fails else ''}; "
                f"graphcal warnings: {len(warns)}{' (e.g. ' + _short(warns[0]) + ')' if warns else ''}\n"
            )
            for level in (0.2, 1.0):
                if level in cfg["pixel"]:
                    print(f"### {level} px, exact robot poses (median / 95th percentile)\n")
                    print("\n".join(headline(trials, g, s, level)) + "\n")
            print("### Efficiency and the ratio to the best OpenCV method (exact robot poses)\n")
            print("\n".join(efficiency_table(trials, g, s, cfg)) + "\n")
            if 1.0 in cfg["pixel"]:
                print("At 1 px, graphcal's errors against those of an efficient estimator (the bound):\n")
                print("\n".join(bound_table(trials, g, s, 1.0)) + "\n")
            print("### Pixel-noise sweep, exact robot poses (median / 95th percentile)\n")
            print("\n".join(error_table(trials, g, s, "pixel", cfg["pixel"], "σ px")) + "\n")
            print(f"### Robot translation noise at {ROBOT_SWEEP_PIXEL_NOISE} px (median / 95th percentile)\n")
            print("\n".join(error_table(trials, g, s, "robot_trans", cfg["trans_mm"], "σ_t mm")) + "\n")
            print(f"### Robot rotation noise at {ROBOT_SWEEP_PIXEL_NOISE} px (median / 95th percentile)\n")
            print("\n".join(error_table(trials, g, s, "robot_rot", cfg["rot_deg"], "σ_r °")) + "\n")
            print(
                "Under robot noise: the ratio to the pixel-only bound, and best OpenCV / graphcal (medians; below 1 "
                "OpenCV is better):\n"
            )
            print("\n".join(robot_ratio_table(trials, g, s, cfg)) + "\n")
            if plot_dir is not None:
                suffix = "" if s == "moving" else f"_{s}"
                path = plot_dir / f"accuracy_{g}{suffix}.png"
                plot(trials, g, s, cfg, path)
                print(f"Plot: `{path.relative_to(_HERE.parent) if path.is_relative_to(_HERE.parent) else path}`\n")
    print(f"Total time {elapsed:.0f} s ({len(jobs)} trials x {len(points)} points, {args.jobs} process(es)).")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
