"""Two cameras in one calibration (issue 8): joint solve against each camera alone, and the honesty of cam1_H_cam2.

    .venv/bin/python bench/multi_camera.py --quick   # 30 stereo, 20 mixed, 10 stereo_robot trials (< 1 minute)
    .venv/bin/python bench/multi_camera.py --full    # 400 stereo, 200 mixed, 100 stereo_robot trials

Prints markdown tables (machine, versions, seeds, command).

Geometry (close range, as the benchmarks issue): pinhole f = 1500 px, c = (640, 512), 1280 x 1024, no distortion,
for both cameras; the 7 x 7 HALCON plate at 12.5 mm; 20 views of camera 1 from ``graphcal.synthetic.make_scene``
(0.25-0.45 m, tilt <= 35 deg, roll +-90 deg, every mark 10 px inside the image). Per trial the true
tool_H_cam1 is (U(-60, 60), U(-60, 60), U(40, 150)) mm, turned U(-180, 180) deg about the tool z axis and
N(0, 5 deg) off it; the plate lies on the table at x U(0.4, 0.7) m, y U(-0.3, 0.3) m, z U(-0.05, 0.05) m,
facing up, yawed U(-180, 180) deg, tilted U(-3, 3) deg. Marks: ``cv2.projectPoints`` of the true chain (never
graphcal's projection) plus i.i.d. N(0, 0.2 px) per coordinate; exact robot poses; ``pixel_sigma = 0.2`` declared
everywhere. An image in which a camera sees a mark less than 5 px from the border counts as not seen by it.

``stereo``
    A moving stereo pair as in tests/test_multi_camera.py: camera 2 on the tool with
    cam2_H_cam1 = (rotation 8 deg about y, translation (-60, 0, 5) mm). Joint: ``calibrate(problem1,
    extensions=[AdditionalCamera('cam2_H_tool', ..., start=<camera 2 alone>)])``. Alone: ``calibrate`` of each
    camera's own problem (camera 2: the images it saw). Also the relative pose: joint ``cam1_H_cam2`` against
    ``X1_alone inv(X2_alone)``. NEES of ``cam1_H_cam2`` with ``cam1_H_cam2_covariance`` (6 x 6, gtsam right
    tangent): e = [Log(R_true^T R), R_true^T (t - t_true)]; also the 6-dof NEES of each camera's own pose
    (camera 1: the 6 x 6 camera block of ``result.covariance.tangent``; camera 2: ``pose_covariance``).
``mixed``
    A moving camera 1 and a stationary camera 2 in the cell (``moves_with_first=False``, X2 = cam2_H_base), both
    seeing the plate on the table; camera 2 looks at the plate from 0.4-0.6 m, tilted 10-30 deg. Camera 2 alone
    cannot be hand-eye calibrated (it never moves relative to the plate), so the comparison is the sequential
    recipe: camera 1 alone gives Z = base_H_cal, camera 2's plate pose from one ``cv2.solvePnP`` on the marks of all
    its images stacked, X2 = cam2_H_cal inv(Z). NEES of X2 with ``pose_covariance``.

``stereo_robot``
    The stereo pair with robot poses reported as ``base_H_tool_i @ Exp(xi_i)``, xi_i ~ N(0, diag(0.1 deg, 1 mm)^2)
    per component; every solve (joint and alone) with ``robot_noise`` = the true sigmas; the joint exact-robot
    solve for reference. It measures whether the extension's camera follows the robot-pose variables.

Seeds: ``SeedSequence([seed, case index (stereo 0, mixed 1, stereo_robot 2), trial])``. Medians and 95th percentiles
of the rotation error (angle of R_true^T R_est, deg) and translation error (|t_est - t_true|, mm); "joint better"
counts the trials in which the joint error is below the alone error. NEES means come with their standard error
(sd / sqrt(n)); for an honest covariance the mean is the dimension (6), and over 200 trials its standard error is
about 0.24.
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

from _machine import cpu_model, git_state, load_average  # noqa: E402  (bench/ is the script's folder)

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import _se3 as se3  # noqa: E402  (bench/ is the script's folder)
import cv2  # noqa: E402
import numpy as np  # noqa: E402

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE.parent))

import graphcal  # noqa: E402
from graphcal import HandEyeProblem, Observation, PinholeCamera, calibrate  # noqa: E402
from graphcal.extensions import AdditionalCamera  # noqa: E402
from graphcal.synthetic import halcon_plate_points, make_scene  # noqa: E402

cv2.setNumThreads(1)

CASES = ("stereo", "mixed", "stereo_robot")
ROBOT_NOISE = (math.radians(0.1), 0.001)  # rad, m per component (stereo_robot)
PIXEL_NOISE = 0.2
K = np.array([[1500.0, 0.0, 640.0], [0.0, 1500.0, 512.0], [0.0, 0.0, 1.0]])
WIDTH, HEIGHT, MARGIN = 1280, 1024, 5.0
DEFAULT_SEED = 8
FULL = {"stereo": 400, "mixed": 200, "stereo_robot": 100}
QUICK = {"stereo": 30, "mixed": 20, "stereo_robot": 10}


# ============================================================================================ small geometry
def _errors(est, true) -> tuple[float, float]:
    """(rotation error deg, translation error mm)."""
    rot = math.degrees(np.linalg.norm(se3.log_so3(true[:3, :3].T @ est[:3, :3])))
    return rot, 1000.0 * float(np.linalg.norm(est[:3, 3] - true[:3, 3]))


def _nees(est, true, cov) -> float:
    e = se3.tangent_error(est, true)
    return float(e @ np.linalg.solve(cov, e))


def _project(points, cam_H_cal) -> np.ndarray:
    p = np.ascontiguousarray(points @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3])
    uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, np.zeros(5))
    return uv.reshape(-1, 2)


def _inside(uv) -> bool:
    return bool(
        (uv > MARGIN).all() and (uv[:, 0] < WIDTH - 1 - MARGIN).all() and (uv[:, 1] < HEIGHT - 1 - MARGIN).all()
    )


def _camera() -> PinholeCamera:
    return PinholeCamera(K=K, dist=np.zeros(5), width=WIDTH, height=HEIGHT)


# ============================================================================================ scenes
def _rig(rng):
    """Per trial: camera 1's views (cam1_H_cal), true X1 = cam1_H_tool and Z = base_H_cal, robot poses."""
    views = make_scene(
        "moving",
        camera=_camera(),
        num_images=20,
        points_cal=halcon_plate_points(),
        pixel_noise=0.0,
        seed=int(rng.integers(2**31)),
        distance=(0.25, 0.45),
        max_tilt_deg=35.0,
    ).cam_H_cal
    horizontal = np.r_[se3.unit(rng)[:2], 0.0]
    tool_H_cam = se3.transform(
        se3.rot([0, 0, 1], math.radians(rng.uniform(-180, 180))) @ se3.rot(horizontal, math.radians(rng.normal(0, 5))),
        [rng.uniform(-0.06, 0.06), rng.uniform(-0.06, 0.06), rng.uniform(0.04, 0.15)],
    )
    table = se3.rot([0, 0, 1], math.radians(rng.uniform(-180, 180))) @ se3.rot(
        [1, 0, 0], math.radians(rng.uniform(-3, 3))
    )
    table = table @ se3.rot([0, 1, 0], math.radians(rng.uniform(-3, 3))) @ se3.rot([1, 0, 0], math.pi)
    z = se3.transform(table, [rng.uniform(0.4, 0.7), rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 0.05)])
    x1 = se3.inv(tool_H_cam)
    base_H_tool = np.array([z @ se3.inv(c) @ x1 for c in views])  # cam_H_cal = X tool_H_base Z
    return views, x1, z, base_H_tool


def _observations(rng, points, views):
    """Marks of each view (None where a mark is within MARGIN of the border), noise N(0, PIXEL_NOISE)."""
    out = []
    for c in views:
        uv = _project(points, c)
        noise = rng.normal(0.0, PIXEL_NOISE, uv.shape)  # drawn for every view: the streams stay aligned
        out.append(Observation(points, uv + noise) if _inside(uv) else None)
    return out


CAM2_H_CAM1 = se3.transform(se3.rot([0, 1, 0], math.radians(8.0)), [-0.06, 0.0, 0.005])


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        out = fn(*a, **kw)
        return out, time.perf_counter() - t0


def stereo_trial(trial: int, seed: int) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0, trial]))
    points = halcon_plate_points()
    views, x1, z, robot = _rig(rng)
    x2 = CAM2_H_CAM1 @ x1
    obs1 = _observations(rng, points, views)
    obs2 = _observations(rng, points, [CAM2_H_CAM1 @ c for c in views])
    seen1 = [i for i, o in enumerate(obs1) if o is not None]  # all, by construction of the views
    seen2 = [i for i, o in enumerate(obs2) if o is not None]
    camera = _camera()
    problem1 = HandEyeProblem("moving", camera, [obs1[i] for i in seen1], robot[seen1])
    problem2 = HandEyeProblem("moving", camera, [obs2[i] for i in seen2], robot[seen2])
    alone1, t1 = _quiet(calibrate, problem1, pixel_sigma=PIXEL_NOISE)
    alone2, t2 = _quiet(calibrate, problem2, pixel_sigma=PIXEL_NOISE)
    second = AdditionalCamera(
        "cam2_H_tool", camera, [obs2[i] for i in seen1], alone2.cam_H_tool, pixel_sigma=PIXEL_NOISE
    )
    joint, tj = _quiet(calibrate, problem1, pixel_sigma=PIXEL_NOISE, extensions=[second])
    ext = joint.extensions["cam2_H_tool"]
    rel_true = x1 @ se3.inv(x2)
    row = {"seen2": len(seen2), "time_alone": t1 + t2, "time_joint": tj, "converged": joint.converged}
    for tag, est, true in (
        ("x1_joint", joint.cam_H_tool, x1),
        ("x1_alone", alone1.cam_H_tool, x1),
        ("x2_joint", ext["pose"], x2),
        ("x2_alone", alone2.cam_H_tool, x2),
        ("z_joint", joint.base_H_cal, z),
        ("z_alone", alone1.base_H_cal, z),
        ("rel_joint", ext["cam1_H_cam2"], rel_true),
        ("rel_alone", alone1.cam_H_tool @ se3.inv(alone2.cam_H_tool), rel_true),
    ):
        row[tag] = _errors(est, true)
    row["nees_rel"] = _nees(ext["cam1_H_cam2"], rel_true, ext["cam1_H_cam2_covariance"])
    row["nees_x2"] = _nees(ext["pose"], x2, ext["pose_covariance"])
    row["nees_x1"] = _nees(joint.cam_H_tool, x1, joint.covariance.tangent[6:, 6:])
    return row


def stereo_robot_trial(trial: int, seed: int) -> dict:
    """The stereo pair with noisy robot poses, every solve with the noisy-robot model (declared true sigmas)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 2, trial]))
    points = halcon_plate_points()
    views, x1, z, robot = _rig(rng)
    x2 = CAM2_H_CAM1 @ x1
    obs1 = _observations(rng, points, views)
    obs2 = _observations(rng, points, [CAM2_H_CAM1 @ c for c in views])
    scale = np.r_[[ROBOT_NOISE[0]] * 3, [ROBOT_NOISE[1]] * 3]
    reported = np.array([t @ se3.exp_se3(scale * rng.normal(size=6)) for t in robot])
    seen1 = [i for i, o in enumerate(obs1) if o is not None]
    seen2 = [i for i, o in enumerate(obs2) if o is not None]
    camera = _camera()
    kw = {"pixel_sigma": PIXEL_NOISE, "robot_noise": ROBOT_NOISE}
    problem1 = HandEyeProblem("moving", camera, [obs1[i] for i in seen1], reported[seen1])
    problem2 = HandEyeProblem("moving", camera, [obs2[i] for i in seen2], reported[seen2])
    alone1, t1 = _quiet(calibrate, problem1, **kw)
    alone2, t2 = _quiet(calibrate, problem2, **kw)
    second = AdditionalCamera(
        "cam2_H_tool", camera, [obs2[i] for i in seen1], alone2.cam_H_tool, pixel_sigma=PIXEL_NOISE
    )
    joint, tj = _quiet(calibrate, problem1, extensions=[second], **kw)
    exact = AdditionalCamera(
        "cam2_H_tool", camera, [obs2[i] for i in seen1], alone2.cam_H_tool, pixel_sigma=PIXEL_NOISE
    )
    joint_exact, _ = _quiet(calibrate, problem1, pixel_sigma=PIXEL_NOISE, extensions=[exact])
    ext, ext_exact = joint.extensions["cam2_H_tool"], joint_exact.extensions["cam2_H_tool"]
    rel_true = x1 @ se3.inv(x2)
    row = {
        "time_alone": t1 + t2,
        "time_joint": tj,
        "converged": joint.converged,
        "rms1": joint.rms_pixels,
        "rms2": ext["rms_pixels"],
        "rms2_exact": ext_exact["rms_pixels"],
    }
    for tag, est, true in (
        ("x1_joint", joint.cam_H_tool, x1),
        ("x1_alone", alone1.cam_H_tool, x1),
        ("x2_joint", ext["pose"], x2),
        ("x2_alone", alone2.cam_H_tool, x2),
        ("z_joint", joint.base_H_cal, z),
        ("z_alone", alone1.base_H_cal, z),
        ("rel_joint", ext["cam1_H_cam2"], rel_true),
        ("rel_alone", alone1.cam_H_tool @ se3.inv(alone2.cam_H_tool), rel_true),
        ("rel_exact", ext_exact["cam1_H_cam2"], rel_true),
    ):
        row[tag] = _errors(est, true)
    row["nees_rel"] = _nees(ext["cam1_H_cam2"], rel_true, ext["cam1_H_cam2_covariance"])
    row["nees_rel_exact"] = _nees(ext_exact["cam1_H_cam2"], rel_true, ext_exact["cam1_H_cam2_covariance"])
    return row


def _stationary_view(rng, centre) -> np.ndarray:
    """cal_H_cam2 of a fixed camera looking at the plate from 0.4-0.6 m, tilted 10-30 deg, any roll."""
    tilt, az, roll = math.radians(rng.uniform(10, 30)), rng.uniform(0, 2 * math.pi), rng.uniform(-math.pi, math.pi)
    rot = se3.rot([math.cos(az), math.sin(az), 0.0], tilt) @ se3.rot([0, 0, 1], roll)
    return se3.transform(rot, centre + rot @ np.array([0.0, 0.0, -rng.uniform(0.4, 0.6)]))


def _pnp_stacked(points, observations) -> np.ndarray:
    obj = np.concatenate([o.points_cal for o in observations])
    pix = np.concatenate([o.pixels for o in observations])
    ok, rvec, tvec = cv2.solvePnP(obj, pix, K, np.zeros(5), flags=cv2.SOLVEPNP_ITERATIVE)
    assert ok
    return se3.transform(cv2.Rodrigues(rvec)[0], tvec.ravel())


def mixed_trial(trial: int, seed: int) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1, trial]))
    points = halcon_plate_points()
    views, x1, z, robot = _rig(rng)
    cam2_H_cal = se3.inv(_stationary_view(rng, points.mean(axis=0)))
    x2 = cam2_H_cal @ se3.inv(z)  # cam2_H_base
    obs1 = _observations(rng, points, views)
    obs2 = _observations(rng, points, [cam2_H_cal] * len(views))
    camera = _camera()
    problem1 = HandEyeProblem("moving", camera, obs1, robot)
    alone1, t1 = _quiet(calibrate, problem1, pixel_sigma=PIXEL_NOISE)
    x2_seq = _pnp_stacked(points, [o for o in obs2 if o is not None]) @ se3.inv(alone1.base_H_cal)
    # A start 3 deg / 10 mm off (a drawing of the cell would give about as much).
    start = x2 @ se3.transform(se3.rot(se3.unit(rng), math.radians(3.0)), se3.unit(rng) * 0.01)
    second = AdditionalCamera("cam2_H_base", camera, obs2, start, moves_with_first=False, pixel_sigma=PIXEL_NOISE)
    joint, tj = _quiet(calibrate, problem1, pixel_sigma=PIXEL_NOISE, extensions=[second])
    ext = joint.extensions["cam2_H_base"]
    row = {"time_alone": t1, "time_joint": tj, "converged": joint.converged}
    for tag, est, true in (
        ("x1_joint", joint.cam_H_tool, x1),
        ("x1_alone", alone1.cam_H_tool, x1),
        ("x2_joint", ext["pose"], x2),
        ("x2_alone", x2_seq, x2),
        ("z_joint", joint.base_H_cal, z),
        ("z_alone", alone1.base_H_cal, z),
    ):
        row[tag] = _errors(est, true)
    row["x2_joint_vs_seq"] = _errors(ext["pose"], x2_seq)
    row["nees_x2"] = _nees(ext["pose"], x2, ext["pose_covariance"])
    row["nees_x1"] = _nees(joint.cam_H_tool, x1, joint.covariance.tangent[6:, 6:])
    return row


# ============================================================================================ tables
def _fmt(v: float) -> str:
    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    return f"{v:.3g}" if abs(v) >= 1e-3 else f"{v:.2e}"


def _stat(rows, tag, k):
    a = np.array([r[tag][k] for r in rows])
    return f"{_fmt(np.median(a))} ({_fmt(np.percentile(a, 95))})"


def _nees_cell(rows, key, dim=6) -> str:
    a = np.array([r[key] for r in rows])
    mean, se = a.mean(), a.std(ddof=1) / math.sqrt(len(a))
    ok = "yes" if 0.9 * dim <= mean <= 1.1 * dim else "**no**"
    return f"{mean:.3g} ± {se:.2g} | {np.median(a):.3g} | {ok}"


def comparison_table(rows, pairs, alone_label) -> list[str]:
    lines = [
        f"| unknown | rot ° joint | rot ° {alone_label} | joint better (rot) | trans mm joint | trans mm {alone_label} "
        "| joint better (trans) | ratio of medians joint/alone (rot, trans) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for label, tag in pairs:
        cells = []
        for k in (0, 1):
            j, a = _stat(rows, f"{tag}_joint", k), _stat(rows, f"{tag}_alone", k)
            diff = [r[f"{tag}_joint"][k] - r[f"{tag}_alone"][k] for r in rows]
            tol = [1e-6 * max(r[f"{tag}_alone"][k], 1e-12) for r in rows]
            wins = sum(d < -t for d, t in zip(diff, tol))
            ties = sum(abs(d) <= t for d, t in zip(diff, tol))
            cells += [j, a, f"{wins}/{len(rows)}" + (f" ({ties} equal within 1e-6)" if ties else "")]
        ratio = [
            np.median([r[f"{tag}_joint"][k] for r in rows]) / np.median([r[f"{tag}_alone"][k] for r in rows])
            for k in (0, 1)
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {ratio[0]:.3g}, {ratio[1]:.3g} |")
    return lines


def stereo_tables(rows) -> list[str]:
    n = len(rows)
    seen = np.array([r["seen2"] for r in rows])
    conv = sum(r["converged"] for r in rows)
    lines = [
        f"**Stereo pair on the tool**, {n} trials, 20 images; camera 2 saw {seen.min()}-{seen.max()} of them "
        f"(median {np.median(seen):g}); joint solve converged in {conv}/{n}. Median (95th percentile) errors:",
        "",
    ]
    lines += comparison_table(
        rows,
        [
            ("camera 1 (cam_H_tool)", "x1"),
            ("camera 2 (cam2_H_tool)", "x2"),
            ("plate (base_H_cal)", "z"),
            ("cam1_H_cam2", "rel"),
        ],
        "alone",
    )
    lines += [
        "",
        '(For the plate, "alone" is camera 1\'s own solve; for cam1_H_cam2, X1_alone inv(X2_alone).)',
        "",
        "| NEES (6 parameters) | mean ± s.e. | median | mean in [5.4, 6.6] |",
        "|---|---|---|---|",
        f"| cam1_H_cam2 (`cam1_H_cam2_covariance`) | {_nees_cell(rows, 'nees_rel')} |",
        f"| camera 2 (`pose_covariance`) | {_nees_cell(rows, 'nees_x2')} |",
        f"| camera 1 (camera block of `result.covariance.tangent`) | {_nees_cell(rows, 'nees_x1')} |",
        "",
        f"Median time per trial: joint {np.median([r['time_joint'] for r in rows]):.3g} s, both cameras alone "
        f"{np.median([r['time_alone'] for r in rows]):.3g} s.",
        "",
    ]
    return lines


def mixed_tables(rows) -> list[str]:
    n = len(rows)
    conv = sum(r["converged"] for r in rows)
    dev = np.array([r["x2_joint_vs_seq"] for r in rows])
    lines = [
        f"**Moving camera 1 + stationary camera 2** (`moves_with_first=False`), {n} trials, 20 images each; joint "
        f'solve converged in {conv}/{n}. "alone" is the sequential recipe (camera 1 alone, then stacked PnP for '
        "camera 2). Median (95th percentile) errors:",
        "",
    ]
    lines += comparison_table(
        rows,
        [("camera 1 (cam_H_tool)", "x1"), ("camera 2 (cam2_H_base)", "x2"), ("plate (base_H_cal)", "z")],
        "sequential",
    )
    lines += [
        "",
        f"Joint X2 against the sequential X2: largest difference {dev[:, 0].max():.2g}° and {dev[:, 1].max():.2g} mm "
        "(the stationary camera's marks only fix X2 Z, so the joint optimum is the sequential one).",
        "",
        "| NEES (6 parameters) | mean ± s.e. | median | mean in [5.4, 6.6] |",
        "|---|---|---|---|",
        f"| camera 2 (`pose_covariance`) | {_nees_cell(rows, 'nees_x2')} |",
        f"| camera 1 (camera block of `result.covariance.tangent`) | {_nees_cell(rows, 'nees_x1')} |",
        "",
    ]
    return lines


def stereo_robot_tables(rows) -> list[str]:
    n = len(rows)
    med = lambda key: float(np.median([r[key] for r in rows]))  # noqa: E731
    lines = [
        f"**Stereo pair with noisy robot poses** (1 mm / 0.1° per component, `robot_noise` declared at the true "
        f"values in every solve), {n} trials. Median (95th percentile) errors:",
        "",
    ]
    lines += comparison_table(
        rows,
        [
            ("camera 1 (cam_H_tool)", "x1"),
            ("camera 2 (cam2_H_tool)", "x2"),
            ("plate (base_H_cal)", "z"),
            ("cam1_H_cam2", "rel"),
        ],
        "alone",
    )
    lines += [
        "",
        f"Median reprojection RMS in the joint noisy-robot solve: camera 1 {med('rms1'):.3g} px, camera 2 "
        f"{med('rms2'):.3g} px (the joint exact-robot solve: camera 2 {med('rms2_exact'):.3g} px). cam1_H_cam2 from "
        f"the joint exact-robot solve: {_stat(rows, 'rel_exact', 0)}° and {_stat(rows, 'rel_exact', 1)} mm.",
        "",
        "| NEES of cam1_H_cam2 (6 parameters) | mean ± s.e. | median | mean in [5.4, 6.6] |",
        "|---|---|---|---|",
        f"| joint, noisy-robot model | {_nees_cell(rows, 'nees_rel')} |",
        f"| joint, exact-robot model | {_nees_cell(rows, 'nees_rel_exact')} |",
        "",
    ]
    return lines


def machine(args, argv) -> list[str]:
    cpu = cpu_model()
    git = git_state()
    load = load_average()
    return [
        f"- machine: {os.cpu_count()} CPUs (nproc), {cpu}, {platform.system()} {platform.release()}; load average at "
        f"the start {load}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, gtsam {importlib.metadata.version('gtsam')}, "
        f"OpenCV {cv2.__version__}, graphcal {graphcal.__version__}; {git}; single-threaded BLAS",
        f"- seeds: SeedSequence([{args.seed}, case (stereo 0, mixed 1, stereo_robot 2), trial]), trials from 0",
        f"- command: `.venv/bin/python bench/multi_camera.py {' '.join(argv)}`",
    ]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="30 stereo, 20 mixed, 10 stereo_robot trials (default)")
    mode.add_argument("--full", action="store_true", help="400 stereo, 200 mixed, 100 stereo_robot trials")
    parser.add_argument("--trials", type=int, help="override the number of trials of both cases")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--cases", default=",".join(CASES))
    args = parser.parse_args(argv)
    counts = dict(FULL if args.full else QUICK)
    if args.trials:
        counts = {c: args.trials for c in counts}
    start = time.perf_counter()
    results = {}
    for case in [c for c in args.cases.split(",") if c]:
        fn = {"stereo": stereo_trial, "mixed": mixed_trial, "stereo_robot": stereo_robot_trial}[case]
        rows = []
        for trial in range(counts[case]):
            rows.append(fn(trial, args.seed))
            if (trial + 1) % 50 == 0:
                print(
                    f"  {case}: {trial + 1}/{counts[case]} trials, {time.perf_counter() - start:.0f} s", file=sys.stderr
                )
        results[case] = rows
    out = ["### Two cameras solved jointly (`bench/multi_camera.py`)", ""]
    out += machine(args, argv) + [f"- run time {time.perf_counter() - start:.0f} s", ""]
    if "stereo" in results:
        out += stereo_tables(results["stereo"])
    if "mixed" in results:
        out += mixed_tables(results["mixed"])
    if "stereo_robot" in results:
        out += stereo_robot_tables(results["stereo_robot"])
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
