"""Honest uncertainty (issue 13): does graphcal's default covariance describe the errors on real and simulated data?

    .venv/bin/python bench/honesty.py --quick   # 10 copies per real set, 20 trials per simulation (a few minutes)
    .venv/bin/python bench/honesty.py           # the issue's protocol: 200 copies per real set, 200 trials per case

Prints markdown tables (machine, versions, commit, seeds, run time). ``--jobs`` worker processes (default: the
machine's CPU count), ``--sections real,accuracy,sim`` to run part of it.

Real sets (``../shared/data``; each loaded with its shipped manifest ``examples/datasets/<name>.yaml``, the
defaults of ``graphcal.calibrate``): the five image sets and the four pose-pair sets of the issue. Per set:

* the default calibration's model and error budget (pixel sigma, per-image error per axis as a robot-pose error,
  the dominant component; pose-pair sets: the estimated pose-observation sigmas);
* ``graphcal.validation.leave_one_out`` with the defaults: actual over predicted leave-one-out error (``ratio``)
  and the median over the 12 pose parameters of the jackknife spread of the fold solutions over the reported
  sigma; the same two for today's pixel-only covariance, i.e. the whole procedure with ``model='pixel-noise'``
  (exact robot poses, the camera as given, the residuals' variance factor; each fold predicts with it). Pose-pair
  sets have no marks: their model is 'pose-noise' either way, so the pixel-only columns repeat the default;
* each statistic's 95 % band (2.5 and 97.5 percentiles) from simulated copies of the set, each analysed by the
  same default ``leave_one_out``. A copy keeps the set's robot poses, the plate points of every image and the
  camera the set comes with (so that a wrong camera is reproduced), and takes the default fit as the truth:
  true X, Z = the fitted poses, the true camera = ``result.camera`` (refined when the model refined it); image i's
  marks are ``result.camera.project(X A(T_i Exp(eps_i)) Z p)`` plus N(0, pixel_sigma^2) per coordinate, with
  ``T_i`` the reported ``base_H_tool``, ``eps_i ~ N(0, diag(s_rot^2 I3, s_trans^2 I3))`` the budget's per-image
  error (a right perturbation in the tool frame: the robot was really at ``T_i Exp(eps_i)``) and pixel_sigma the
  budget's. Pose-pair copies: ``P_i = X A_i Z Exp(e_i)``, ``e_i ~ N(0, diag(s_r^2 I3, s_t^2 I3))`` from the fitted
  ``result.pose_sigmas``, the convention of the pose-observation residual ``Log(inv(P) X A Z)``. The band is what
  a correct error model shows on this geometry with this few images; the default should lie inside it and
  today's pixel-only covariance outside it wherever the budget has a per-image component;
* checks: per set the ratio in [0.55, 1.6] and the jackknife median in [0.5, 2.2]
  (``graphcal.validation.AGREEMENT_RATIO``, ``AGREEMENT_JACKKNIFE``); over the nine sets the geometric mean of
  each in [0.8, 1.25].

Accuracy (image sets): leave-one-out RMS (pixels) of the exact-robot model (``model='pixel-noise'``), estimated
robot noise (``estimate_robot_noise=True``), refined intrinsics (``model='intrinsics'``) and the default; the
default over the best of the three, target at most 1.05.

Simulations: both geometries of ``bench/accuracy.py`` (``koide_scene``, ``industrial_scene``), moving and stationary
camera (``--setups`` to choose), 15 images per trial (a random 15 of the scene's 18 resp. 20 views, drawn per
trial), the camera its pinhole matrix as ``graphcal.PinholeCamera(K, zeros(5))`` (fx, fy, cx, cy), marks
``cv2.projectPoints`` of the true chain plus i.i.d. N(0, 0.2 px) per coordinate (accuracy.py's pixel noise at its
robot-noise points); no ``pixel_sigma`` declared anywhere (the defaults). Cases, on the same scene and the same
standard-normal draws within a trial (common random numbers):

* (a) pixel noise only;
* (b) robot pose noise: each reported ``base_H_tool_i`` is the true one times ``Exp([w, v])``, ``w ~ N(0,
  (0.05 deg)^2 I3)``, ``v ~ N(0, (0.5 mm)^2 I3)`` (per axis, tool frame; Exp the SE(3) exponential of
  bench/_se3.py);
* (c1) the camera given to graphcal is wrong by a per-trial draw: fx and fy each times ``1 + 0.003 n`` (0.3 %,
  drawn independently so that the prior below is the error's exact distribution), cx and cy each ``+ 2 n`` px;
  those sigmas are supplied as ``intrinsics_sigmas={'fx': 0.003 fx, 'fy': 0.003 fy, 'cx': 2, 'cy': 2}``;
* (c2) the same wrong camera without sigmas.

Per case: NEES = e^T P^-1 e, ``e = [Log(Z_true^-1 Z), Log(X_true^-1 X)]`` (gtsam right perturbation, plate pose
first), P = ``result.covariance.tangent[:12, :12]`` of the default (the marginal of the poses when camera
parameters are refined); for an honest covariance chi-square(12), mean 12, the standard error of the mean
sqrt(24 / n). The same for the exact model (``model='pixel-noise'``: what graphcal reported before issue 13).
Mean errors of the camera pose X (rotation angle of R_true^T R in deg, |t - t_true| in mm) of both; the models
the default chose; in (a) the false-alarm rates of the per-image test (nominal ``graphcal.budget.PER_IMAGE_ALPHA``)
and of the two intrinsics tests (each at ``INTRINSICS_ALPHA / 2``, together at most ``INTRINSICS_ALPHA``); in (c2)
the fraction of trials with ``error_budget.dominant == 'intrinsics'``.

Seeds: ``SeedSequence([seed, 13, ...])`` per simulated copy and per trial (below); every number is reproducible
with the same seed and code, whatever ``--jobs``.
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
from collections import Counter
from pathlib import Path

from _machine import cpu_model, git_state, load_average  # noqa: E402  (bench/ is the script's folder)

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import _se3 as se3  # noqa: E402
import cv2  # noqa: E402
import gtsam  # noqa: E402
import numpy as np  # noqa: E402

_HERE = Path(__file__).resolve().parent
REPO = _HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(_HERE))

from accuracy import industrial_scene, koide_scene  # noqa: E402

import graphcal  # noqa: E402
from graphcal import HandEyeProblem, Observation, PinholeCamera, calibrate  # noqa: E402
from graphcal.budget import INTRINSICS_ALPHA, PER_IMAGE_ALPHA  # noqa: E402
from graphcal.errors import GraphcalWarning  # noqa: E402
from graphcal.problem import PoseObservation  # noqa: E402
from graphcal.validation import AGREEMENT_JACKKNIFE, AGREEMENT_RATIO, leave_one_out  # noqa: E402

cv2.setNumThreads(1)

IMAGE_SETS = (
    "visp_tutorial_eye_in_hand_2022",
    "visp_franka_eye_in_hand_2025",
    "visp_franka_eye_to_hand_2025",
    "rct_test_set_10x10_eye_in_hand",
    "rct_test_set_charuco_static_camera",
)
POSE_SETS = (
    "tabb_rwhe_dataset1",
    "moveit_calibration_eye_to_hand_poses",
    "camodocal_example_eye_to_hand",
    "visp_tutorial_poses_2018",
)
SETS = IMAGE_SETS + POSE_SETS
SHORT = {
    "visp_tutorial_eye_in_hand_2022": "ViSP 2022",
    "visp_franka_eye_in_hand_2025": "Franka in",
    "visp_franka_eye_to_hand_2025": "Franka to",
    "rct_test_set_10x10_eye_in_hand": "RCT 10x10",
    "rct_test_set_charuco_static_camera": "RCT charuco",
    "tabb_rwhe_dataset1": "Tabb 1",
    "moveit_calibration_eye_to_hand_poses": "MoveIt",
    "camodocal_example_eye_to_hand": "CamOdoCal",
    "visp_tutorial_poses_2018": "ViSP poses 2018",
}
#: The accuracy section's models: leave_one_out options.
ACCURACY_MODELS = {
    "exact": {"model": "pixel-noise"},
    "robot noise": {"estimate_robot_noise": True},
    "intrinsics": {"model": "intrinsics"},
    "default": {},
}
ACCURACY_TARGET = 1.05
GEOMEAN_BAND = (0.8, 1.25)

GEOMETRIES = {"koide": koide_scene, "industrial": industrial_scene}
SETUPS = ("moving", "stationary")
CASES = ("a", "b", "c1", "c2")
CASE_LABELS = {
    "a": "(a) pixel noise only",
    "b": "(b) robot noise 0.5 mm / 0.05 deg",
    "c1": "(c1) intrinsics error, sigmas given",
    "c2": "(c2) intrinsics error, no sigmas",
}
#: The issue's targets per case: (mean NEES band, median NEES band or None).
NEES_TARGETS = {
    "a": ((10.8, 13.2), None),
    "b": ((10.8, 13.5), (10.5, 12.5)),
    "c1": ((10.8, 13.5), None),
    "c2": ((-math.inf, 18.0), None),
}
C2_DOMINANT_TARGET = 0.8
NUM_IMAGES = 15
PIXEL_NOISE = 0.2  # px, bench/accuracy.py's ROBOT_SWEEP_PIXEL_NOISE
ROBOT_ROT = math.radians(0.05)  # rad per axis
ROBOT_TRANS = 0.5e-3  # m per axis
FOCAL_REL = 0.003  # focal length error, relative, 1 sigma
CENTRE_PX = 2.0  # principal point error, px, 1 sigma

FULL = {"copies": 200, "trials": 200}
QUICK = {"copies": 10, "trials": 20}
DEFAULT_SEED = 13

# Filled in the parent before the pool forks (the workers read them): the real sets and their fitted truth.
_PROBLEMS: dict = {}
_TRUTH: dict = {}


# ============================================================================================ small helpers
def _quiet():
    warnings.simplefilter("ignore", GraphcalWarning)
    warnings.simplefilter("ignore", RuntimeWarning)


def _load(name: str, data: Path) -> HandEyeProblem:
    return graphcal.load_dataset(data / name, manifest=REPO / "examples" / "datasets" / f"{name}.yaml").problem()


def _rotation_deg(r_true: np.ndarray, r_est: np.ndarray) -> float:
    return math.degrees(float(np.linalg.norm(se3.log_so3(r_true.T @ r_est))))


def _nees(result, x_true: np.ndarray, z_true: np.ndarray, names) -> float:
    """e^T P^-1 e over the 12 pose parameters, plate pose first (Result.covariance.tangent's order)."""
    x_name, z_name = names
    e = np.concatenate(
        [
            gtsam.Pose3.Logmap(gtsam.Pose3(se3.inv(z_true) @ result.poses[z_name])),
            gtsam.Pose3.Logmap(gtsam.Pose3(se3.inv(x_true) @ result.poses[x_name])),
        ]
    )
    p = result.covariance.tangent[:12, :12]
    return float(e @ np.linalg.solve(p, e))


def _fmt(v: float, digits: int = 3) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.{digits}g}"


def _f3(v: float) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.3f}"


def _band(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if math.isfinite(x)], dtype=float)
    if len(v) == 0:
        return (math.nan, math.nan)
    return float(np.percentile(v, 2.5)), float(np.percentile(v, 97.5))


def _inside(v: float, band) -> bool:
    return math.isfinite(v) and band[0] <= v <= band[1]


def _geomean(values) -> float:
    v = np.asarray([x for x in values if math.isfinite(x) and x > 0], dtype=float)
    return float(np.exp(np.mean(np.log(v)))) if len(v) else math.nan


def _yes(flag: bool) -> str:
    return "yes" if flag else "**no**"


# ============================================================================================ real sets
def fitted_truth(name: str) -> dict:
    """The default calibration of a real set, as the truth of its simulated copies."""
    problem = _PROBLEMS[name]
    result = calibrate(problem)
    x_name, z_name = problem.unknown_names
    truth = {"X": result.poses[x_name], "Z": result.poses[z_name], "model": result.model}
    budget = result.error_budget
    if budget is not None:
        truth.update(
            camera=result.camera,
            pixel_sigma=budget.pixel_sigma,
            rot=budget.per_image_rotation,
            trans=budget.per_image_translation,
            dominant=budget.dominant,
        )
    else:
        truth.update(pose_sigmas=tuple(float(s) for s in result.pose_sigmas))
    return truth


def simulated_copy(name: str, rng) -> HandEyeProblem:
    """One copy of a real set with the fitted result as its truth (module docstring)."""
    problem, truth = _PROBLEMS[name], _TRUTH[name]
    x, z = truth["X"], truth["Z"]
    observations = []
    for i, obs in enumerate(problem.observations):
        if isinstance(obs, Observation):
            eps = np.r_[truth["rot"] * rng.normal(size=3), truth["trans"] * rng.normal(size=3)]
            robot = problem.base_H_tool[i] @ se3.exp_se3(eps)
            middle = se3.inv(robot) if problem.setup == "moving" else robot
            chain = x @ middle @ z
            p_cam = obs.points_cal @ chain[:3, :3].T + chain[:3, 3]
            pixels = truth["camera"].project(p_cam, check=False)
            pixels = pixels + truth["pixel_sigma"] * rng.normal(size=pixels.shape)
            observations.append(Observation(obs.points_cal, pixels))
        else:
            s_r, s_t = truth["pose_sigmas"]
            e = np.r_[s_r * rng.normal(size=3), s_t * rng.normal(size=3)]
            chain = x @ problem.chain_middles[i] @ z
            observations.append(PoseObservation(chain @ se3.exp_se3(e)))
    return HandEyeProblem(problem.setup, problem.camera, observations, problem.base_H_tool, problem.image_names)


def _loo_stats(problem, **options) -> dict:
    loo = leave_one_out(problem, **options)
    return {"ratio": float(loo.ratio), "jackknife": float(loo.median_jackknife_ratio), "rms": float(loo.rms)}


def run_copy(args) -> dict:
    name, copy, seed = args
    _quiet()
    rng = np.random.default_rng(np.random.SeedSequence([seed, 13, 100 + SETS.index(name), copy]))
    t0 = time.perf_counter()
    try:
        out = _loo_stats(simulated_copy(name, rng))
    except Exception as exc:  # noqa: BLE001 - a failure is a result here
        out = {"ratio": math.nan, "jackknife": math.nan, "rms": math.nan, "error": f"{type(exc).__name__}: {exc}"}
    out.update(kind="copy", name=name, copy=copy, seconds=time.perf_counter() - t0)
    return out


def run_real(args) -> dict:
    """One leave-one-out of a real set (``label`` names the options)."""
    name, label, options = args
    _quiet()
    t0 = time.perf_counter()
    try:
        out = _loo_stats(_PROBLEMS[name], **options)
    except Exception as exc:  # noqa: BLE001
        out = {"ratio": math.nan, "jackknife": math.nan, "rms": math.nan, "error": f"{type(exc).__name__}: {exc}"}
    out.update(kind="real", name=name, label=label, seconds=time.perf_counter() - t0)
    return out


# ============================================================================================ simulations
def sim_trial(args) -> dict:
    """All four cases of one trial (one scene, one set of standard-normal draws)."""
    geometry, setup, trial, seed = args
    _quiet()
    ss = np.random.SeedSequence([seed, 13, list(GEOMETRIES).index(geometry), SETUPS.index(setup), trial])
    scene_rng, noise_rng = (np.random.default_rng(s) for s in ss.spawn(2))
    scene = GEOMETRIES[geometry](scene_rng, setup)
    pick = np.sort(noise_rng.choice(len(scene.views), NUM_IMAGES, replace=False))
    n_points = len(scene.points)
    pixel_z = noise_rng.normal(size=(NUM_IMAGES, n_points, 2))
    robot_z = noise_rng.normal(size=(NUM_IMAGES, 6))
    camera_z = noise_rng.normal(size=4)

    k_true = scene.K
    fx, fy, cx, cy = k_true[0, 0], k_true[1, 1], k_true[0, 2], k_true[1, 2]
    k_wrong = np.array(
        [
            [fx * (1 + FOCAL_REL * camera_z[0]), 0.0, cx + CENTRE_PX * camera_z[2]],
            [0.0, fy * (1 + FOCAL_REL * camera_z[1]), cy + CENTRE_PX * camera_z[3]],
            [0.0, 0.0, 1.0],
        ]
    )
    sigmas = {"fx": FOCAL_REL * fx, "fy": FOCAL_REL * fy, "cx": CENTRE_PX, "cy": CENTRE_PX}
    pixels = scene.pixels[pick] + PIXEL_NOISE * pixel_z
    exact_robot = scene.base_H_tool[pick]
    noisy_robot = np.array(
        [t @ se3.exp_se3(np.r_[ROBOT_ROT * z[:3], ROBOT_TRANS * z[3:]]) for t, z in zip(exact_robot, robot_z)]
    )
    observations = [Observation(scene.points, p) for p in pixels]
    true_camera = PinholeCamera(k_true, np.zeros(5), scene.width, scene.height)
    wrong_camera = PinholeCamera(k_wrong, np.zeros(5), scene.width, scene.height)
    inputs = {
        "a": (true_camera, exact_robot, {}),
        "b": (true_camera, noisy_robot, {}),
        "c1": (wrong_camera, exact_robot, {"intrinsics_sigmas": sigmas}),
        "c2": (wrong_camera, exact_robot, {}),
    }
    out = {"kind": "sim", "geometry": geometry, "setup": setup, "trial": trial, "cases": {}}
    t0 = time.perf_counter()
    for case, (camera, robot, options) in inputs.items():
        problem = HandEyeProblem(setup, camera, observations, robot)
        names = problem.unknown_names
        rec = {}
        try:
            default = calibrate(problem, **options)
            exact = calibrate(problem, model="pixel-noise")
        except Exception as exc:  # noqa: BLE001
            rec["error"] = f"{type(exc).__name__}: {exc}"
            out["cases"][case] = rec
            continue
        budget = default.error_budget
        per_image = [t for t in budget.tests if t.component == "per_image"]
        camera_tests = [t for t in budget.tests if t.component == "intrinsics"]
        rec.update(
            model=default.model,
            dominant=budget.dominant,
            pixel_sigma=budget.pixel_sigma,
            nees=_nees(default, scene.X, scene.Z, names),
            nees_exact=_nees(exact, scene.X, scene.Z, names),
            per_image_alarm=bool(per_image and per_image[0].present),
            camera_alarms=tuple(bool(t.present) for t in camera_tests),
        )
        for label, result in (("default", default), ("exact", exact)):
            x = result.poses[names[0]]
            rec[f"{label}_rot_deg"] = _rotation_deg(scene.X[:3, :3], x[:3, :3])
            rec[f"{label}_trans_mm"] = 1e3 * float(np.linalg.norm(x[:3, 3] - scene.X[:3, 3]))
        out["cases"][case] = rec
    out["seconds"] = time.perf_counter() - t0
    return out


# ============================================================================================ tables
def real_tables(real: dict, copies: dict, n_copies: int, sets) -> list[str]:
    lines = [
        "| set | images | model | budget | LOO ratio, default | its 95 % band | pixel-only ratio | "
        "jackknife median, default | its 95 % band | pixel-only jackknife | default inside both bands | "
        "pixel-only outside a band |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    checks = []
    for name in sets:
        if name not in _PROBLEMS:
            lines.append(f"| {name} | missing | | | | | | | | | | |")
            continue
        problem, truth = _PROBLEMS[name], _TRUTH[name]
        d, p = real[(name, "default")], real[(name, "pixel-only")]
        reps = copies.get(name, [])
        ratio_band = _band([c["ratio"] for c in reps])
        jk_band = _band([c["jackknife"] for c in reps])
        if "camera" in truth:
            budget = (
                f"{truth['pixel_sigma']:.3g} px; {math.degrees(truth['rot']):.2g} deg / {1e3 * truth['trans']:.2g} mm;"
                f" {truth['dominant']}"
            )
        else:
            s_r, s_t = truth["pose_sigmas"]
            budget = f"pose sigma {math.degrees(s_r):.2g} deg / {1e3 * s_t:.2g} mm"
        inside = _inside(d["ratio"], ratio_band) and _inside(d["jackknife"], jk_band)
        has_per_image = "camera" in truth and (truth["rot"] > 0 or truth["trans"] > 0)
        if "camera" in truth:
            outside = not _inside(p["ratio"], ratio_band) or not _inside(p["jackknife"], jk_band)
            outside_cell = _yes(outside) if has_per_image else ("yes" if outside else "no (no per-image component)")
        else:
            outside_cell = "n/a (same model)"
        lines.append(
            f"| {SHORT[name]} | {problem.num_images} | {truth['model']} | {budget} | {_f3(d['ratio'])} | "
            f"[{_f3(ratio_band[0])}, {_f3(ratio_band[1])}] | {_f3(p['ratio'])} | {_f3(d['jackknife'])} | "
            f"[{_f3(jk_band[0])}, {_f3(jk_band[1])}] | {_f3(p['jackknife'])} | {_yes(inside)} | {outside_cell} |"
        )
        checks.append((name, d, p))
    failed = {n: sum("error" in c for c in copies.get(n, [])) for n in SETS}
    out = lines + [
        "",
        f"Bands: 2.5 and 97.5 percentiles over {n_copies} simulated copies per set (copies whose leave-one-out "
        f"failed: {sum(failed.values())}"
        + (f", {', '.join(f'{SHORT[n]} {k}' for n, k in failed.items() if k)}" if any(failed.values()) else "")
        + "".join(f"; e.g. {c['error'][:140]}" for c in [c for v in copies.values() for c in v if "error" in c][:1])
        + "). Budget: pixel sigma; per-image error per axis as a robot-pose error (rotation / translation); the "
        "dominant component.",
        "",
        f"| set | ratio in [{AGREEMENT_RATIO[0]}, {AGREEMENT_RATIO[1]}] | jackknife median in "
        f"[{AGREEMENT_JACKKNIFE[0]}, {AGREEMENT_JACKKNIFE[1]}] | median copy ratio | median copy jackknife |",
        "|---|---|---|---|---|",
    ]
    for name, d, _ in checks:
        reps = copies.get(name, [])
        out.append(
            f"| {SHORT[name]} | {_yes(_inside(d['ratio'], AGREEMENT_RATIO))} ({_fmt(d['ratio'])}) | "
            f"{_yes(_inside(d['jackknife'], AGREEMENT_JACKKNIFE))} ({_fmt(d['jackknife'])}) | "
            f"{_fmt(float(np.nanmedian([c['ratio'] for c in reps])) if reps else math.nan)} | "
            f"{_fmt(float(np.nanmedian([c['jackknife'] for c in reps])) if reps else math.nan)} |"
        )
    gd_r = _geomean([d["ratio"] for _, d, _ in checks])
    gd_j = _geomean([d["jackknife"] for _, d, _ in checks])
    gp_r = _geomean([p["ratio"] for _, _, p in checks])
    gp_j = _geomean([p["jackknife"] for _, _, p in checks])
    out += [
        "",
        f"| geometric mean over {len(checks)} sets | LOO ratio | jackknife median | both in "
        f"[{GEOMEAN_BAND[0]}, {GEOMEAN_BAND[1]}] |",
        "|---|---|---|---|",
        f"| default | {_fmt(gd_r)} | {_fmt(gd_j)} | "
        f"{_yes(_inside(gd_r, GEOMEAN_BAND) and _inside(gd_j, GEOMEAN_BAND))} |",
        f"| pixel-only (`model='pixel-noise'`) | {_fmt(gp_r)} | {_fmt(gp_j)} | "
        f"{'yes' if _inside(gp_r, GEOMEAN_BAND) and _inside(gp_j, GEOMEAN_BAND) else 'no'} |",
    ]
    return out


def accuracy_table(real: dict, sets) -> list[str]:
    lines = [
        "| set | " + " | ".join(f"{m} LOO px" for m in ACCURACY_MODELS) + f" | default / best | <= {ACCURACY_TARGET} |",
        "|---|" + "---|" * len(ACCURACY_MODELS) + "---|---|",
    ]
    for name in [s for s in sets if s in IMAGE_SETS]:
        if name not in _PROBLEMS:
            lines.append(f"| {name} | missing |" + " |" * (len(ACCURACY_MODELS) + 1))
            continue
        rms = {m: real[(name, m)]["rms"] for m in ACCURACY_MODELS}
        best = min(v for m, v in rms.items() if m != "default" and math.isfinite(v))
        ratio = rms["default"] / best
        lines.append(
            f"| {SHORT[name]} | "
            + " | ".join(_fmt(v, 4) for v in rms.values())
            + f" | {ratio:.3f} | {_yes(ratio <= ACCURACY_TARGET)} |"
        )
    return lines


def _mean_se(v: np.ndarray) -> str:
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return "nan"
    return f"{np.mean(v):.2f} ± {np.std(v, ddof=1) / math.sqrt(len(v)):.2f}"


def _target(value: float, band) -> str:
    if band is None:
        return ""
    lo, hi = band
    text = f"<= {hi:g}" if lo == -math.inf else f"[{lo:g}, {hi:g}]"
    return f" ({text}: {_yes(_inside(value, band))})"


def _by_model(recs: list[dict]) -> str:
    """Per model chosen: trials, mean NEES, mean camera-pose errors of the default and of the exact model."""
    parts = []
    for model, _ in Counter(r["model"] for r in recs).most_common():
        sub = [r for r in recs if r["model"] == model]
        mean = {k: float(np.mean([r[k] for r in sub])) for k in sub[0] if k.endswith(("_deg", "_mm"))}
        parts.append(
            f"{model} in {len(sub)} trials: mean NEES {np.mean([r['nees'] for r in sub]):.3g}, error X "
            f"{mean['default_rot_deg']:.3g} deg / {mean['default_trans_mm']:.3g} mm (exact model "
            f"{mean['exact_rot_deg']:.3g} / {mean['exact_trans_mm']:.3g})"
        )
    return "; ".join(parts)


def sim_tables(trials: list[dict], geometry: str, setup: str) -> list[str]:
    rows = [t for t in trials if t["geometry"] == geometry and t["setup"] == setup]
    lines = [
        "| case | trials | models chosen (default) | mean NEES ± se | median NEES | exact model: mean / median NEES | "
        "error X default: deg / mm | exact: deg / mm | default / exact (rot, trans) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for case in CASES:
        recs = [t["cases"][case] for t in rows if "error" not in t["cases"][case]]
        errors = [t["cases"][case]["error"] for t in rows if "error" in t["cases"][case]]
        if not recs:
            lines.append(f"| {CASE_LABELS[case]} | 0 | | | | | | | |")
            continue
        nees = np.array([r["nees"] for r in recs])
        nees_exact = np.array([r["nees_exact"] for r in recs])
        mean, median = float(np.mean(nees)), float(np.median(nees))
        models = Counter(r["model"] for r in recs)
        models_cell = ", ".join(f"{m} {k}" for m, k in models.most_common())
        err = {
            k: float(np.mean([r[k] for r in recs]))
            for k in ("default_rot_deg", "default_trans_mm", "exact_rot_deg", "exact_trans_mm")
        }
        mean_band, median_band = NEES_TARGETS[case]
        lines.append(
            f"| {CASE_LABELS[case]} | {len(recs)} | {models_cell} | {_mean_se(nees)}{_target(mean, mean_band)} | "
            f"{median:.2f}{_target(median, median_band)} | {np.mean(nees_exact):.3g} / {np.median(nees_exact):.3g} | "
            f"{err['default_rot_deg']:.3g} / {err['default_trans_mm']:.3g} | "
            f"{err['exact_rot_deg']:.3g} / {err['exact_trans_mm']:.3g} | "
            f"{err['default_rot_deg'] / err['exact_rot_deg']:.3f}, "
            f"{err['default_trans_mm'] / err['exact_trans_mm']:.3f} |"
        )
        if errors:
            notes.append(f"{CASE_LABELS[case]}: {len(errors)} trials failed (e.g. {errors[0][:120]})")
        if case == "a":
            n = len(recs)
            per_image = sum(r["per_image_alarm"] for r in recs)
            fit = sum(r["camera_alarms"][0] for r in recs if len(r["camera_alarms"]) > 0)
            score = sum(r["camera_alarms"][1] for r in recs if len(r["camera_alarms"]) > 1)
            either = sum(any(r["camera_alarms"]) for r in recs)
            ran = sum(len(r["camera_alarms"]) > 0 for r in recs)
            within = (
                err["default_rot_deg"] <= 1.05 * err["exact_rot_deg"]
                and err["default_trans_mm"] <= 1.05 * err["exact_trans_mm"]
            )
            notes.append(
                f"(a) false alarms: per-image test {per_image} / {n} = {100 * per_image / n:.1f} % (nominal "
                f"{100 * PER_IMAGE_ALPHA:g} %); intrinsics tests ran in {ran} trials: camera against the images "
                f"{fit}, camera against the chain {score}, either {either} = {100 * either / max(ran, 1):.1f} % "
                f"(nominal {100 * INTRINSICS_ALPHA / 2:g} % each, at most {100 * INTRINSICS_ALPHA:g} % together). "
                f"Mean errors within 5 % of the exact model's: {_yes(within)}."
            )
        if case == "b":
            fit = sum(r["camera_alarms"][0] for r in recs if len(r["camera_alarms"]) > 0)
            score = sum(r["camera_alarms"][1] for r in recs if len(r["camera_alarms"]) > 1)
            notes.append(
                f"(b) the camera is right here too, so every intrinsics alarm is a false one: camera against the "
                f"images {fit} / {len(recs)}, camera against the chain {score} / {len(recs)}."
            )
            no_larger = (err["default_rot_deg"] <= err["exact_rot_deg"] * (1 + 1e-9),
                         err["default_trans_mm"] <= err["exact_trans_mm"] * (1 + 1e-9))  # fmt: skip
            ok = all(no_larger)
            notes.append(f"(b) mean errors no larger than the exact model's: {_yes(ok)}.")
            notes.append("(b) by the model the default chose: " + _by_model(recs) + ".")
        if case == "c2":
            dom = sum(r["dominant"] == "intrinsics" for r in recs)
            frac = dom / len(recs)
            missed = sorted((r["nees"] for r in recs if r["dominant"] != "intrinsics"), reverse=True)
            detected = nees[[r["dominant"] == "intrinsics" for r in recs]]
            notes.append(
                f"(c2) intrinsics dominant in {dom} / {len(recs)} = {100 * frac:.1f} % of trials (target >= "
                f"{100 * C2_DOMINANT_TARGET:g} %: {_yes(frac >= C2_DOMINANT_TARGET)}); mean NEES over those "
                f"{_fmt(float(np.mean(detected)) if len(detected) else math.nan)}; the other trials' NEES, largest "
                f"first: {', '.join(_fmt(v) for v in missed[:8])}{' ...' if len(missed) > 8 else ''}."
            )
    sigmas = []
    for case in CASES:
        recs = [t["cases"][case] for t in rows if "error" not in t["cases"][case]]
        if recs:
            sigmas.append(f"{case} {np.mean([r['pixel_sigma'] for r in recs]):.4f}")
    notes.append(
        f"The budget's pixel sigma (mean over the trials; the truth is {PIXEL_NOISE} px): " + ", ".join(sigmas) + "."
    )
    return lines + [""] + [f"- {n}" for n in notes]


# ============================================================================================ main
def machine() -> list[str]:
    return [
        f"- machine: {os.cpu_count()} CPUs (nproc), {cpu_model()}, {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, gtsam {importlib.metadata.version('gtsam')}, "
        f"OpenCV {cv2.__version__}, graphcal {graphcal.__version__}; single-threaded BLAS per process",
        f"- {git_state()}",
    ]


def _pool_map(fn, jobs, processes: int):
    if processes > 1 and len(jobs) > 1:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(processes) as pool:
            return pool.map(fn, jobs, chunksize=1)
    return [fn(j) for j in jobs]


def _dispatch(job):
    kind, args = job
    return {"copy": run_copy, "real": run_real, "sim": sim_trial}[kind](args)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help=f"{QUICK['copies']} copies, {QUICK['trials']} trials")
    ap.add_argument("--copies", type=int, help="simulated copies per real set")
    ap.add_argument("--trials", type=int, help="trials per simulation case")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="worker processes")
    ap.add_argument("--sections", default="real,accuracy,sim", help="comma list of real, accuracy, sim")
    ap.add_argument("--sets", default=",".join(SETS), help="comma list of real sets")
    ap.add_argument("--geometries", default=",".join(GEOMETRIES))
    ap.add_argument("--setups", default=",".join(SETUPS), help="comma list of moving, stationary")
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data")
    args = ap.parse_args(argv)
    cfg = dict(QUICK if args.quick else FULL)
    if args.copies is not None:
        cfg["copies"] = args.copies
    if args.trials is not None:
        cfg["trials"] = args.trials
    sections = set(s for s in args.sections.split(",") if s)
    sets = [s for s in args.sets.split(",") if s]
    geometries = [g for g in args.geometries.split(",") if g]
    setups = [s for s in args.setups.split(",") if s]
    for bad, known, what in ((sections, {"real", "accuracy", "sim"}, "section"), (sets, SETS, "set"),
                             (geometries, GEOMETRIES, "geometry"), (setups, SETUPS, "setup")):  # fmt: skip
        for b in bad:
            if b not in known:
                ap.error(f"unknown {what} {b!r}")
    _quiet()

    t_start = time.perf_counter()
    print(f"# Honest uncertainty (issue 13): {'quick' if args.quick else 'full'} run\n")
    print(f"Command: `.venv/bin/python bench/honesty.py {' '.join(argv if argv is not None else sys.argv[1:])}`\n")
    print("\n".join(machine()))
    print(
        f"- seed {args.seed}; {cfg['copies']} simulated copies per real set; {cfg['trials']} trials per simulation "
        f"case; {args.jobs} worker process(es); load average before: {load_average()}"
    )
    sys.stdout.flush()

    jobs = []
    if sections & {"real", "accuracy"}:
        for name in sets:
            if (args.data / name).is_dir():
                _PROBLEMS[name] = _load(name, args.data)
        for name in _PROBLEMS:
            _TRUTH[name] = fitted_truth(name)
            if "real" in sections:
                jobs.append(("real", (name, "default", {})))
                jobs.append(("real", (name, "pixel-only", {"model": "pixel-noise"})))
                jobs += [("copy", (name, c, args.seed)) for c in range(cfg["copies"])]
            if "accuracy" in sections and name in IMAGE_SETS:
                for label, options in ACCURACY_MODELS.items():
                    if label == "default" and "real" in sections:
                        continue  # the same run as the real section's
                    if label == "exact" and "real" in sections:
                        continue  # = 'pixel-only'
                    jobs.append(("real", (name, label, options)))
    if "sim" in sections:
        jobs += [("sim", (g, s, t, args.seed)) for g in geometries for s in setups for t in range(cfg["trials"])]
    results = _pool_map(_dispatch, jobs, args.jobs)
    elapsed = time.perf_counter() - t_start

    real = {(r["name"], r["label"]): r for r in results if r["kind"] == "real"}
    for name in _PROBLEMS:
        if (name, "pixel-only") in real:  # the exact model of the accuracy section is the same run
            real.setdefault((name, "exact"), real[(name, "pixel-only")])
    copies: dict = {}
    for r in results:
        if r["kind"] == "copy":
            copies.setdefault(r["name"], []).append(r)
    sims = [r for r in results if r["kind"] == "sim"]

    if "real" in sections:
        print("\n## Real sets: the cross-check against simulated copies\n")
        print("\n".join(real_tables(real, copies, cfg["copies"], sets)))
        errors = [(k, r["error"]) for k, r in real.items() if "error" in r]
        if errors:
            print("\nFailures: " + "; ".join(f"{SHORT[k[0]]} {k[1]}: {e[:160]}" for k, e in errors))
        secs = {n: float(np.median([c["seconds"] for c in v])) for n, v in copies.items()}
        print(
            "\nMedian seconds per copy (one leave-one-out): "
            + ", ".join(f"{SHORT[n]} {secs[n]:.1f}" for n in SETS if n in secs)
        )
    if "accuracy" in sections:
        print("\n## Accuracy: leave-one-out RMS per model (image sets)\n")
        print("\n".join(accuracy_table(real, sets)))
    if "sim" in sections:
        for g in geometries:
            for s in setups:
                print(f"\n## Simulation: {g} geometry, {s} camera ({NUM_IMAGES} images, {PIXEL_NOISE} px)\n")
                print("\n".join(sim_tables(sims, g, s)))
        print(
            f"\nNEES targets of the issue: (a) mean in [10.8, 13.2]; (b) mean in [10.8, 13.5], median in [10.5, "
            f"12.5]; (c1) mean in [10.8, 13.5]; (c2) mean at most 18 and intrinsics dominant in at least 80 % of "
            f"trials. For chi-square(12) the mean's standard error is sqrt(24 / n) = "
            f"{math.sqrt(24 / max(cfg['trials'], 1)):.2f} at {cfg['trials']} trials."
        )
    print(
        f"\nTotal time {elapsed:.0f} s ({len(jobs)} jobs on {args.jobs} process(es)); load average after: "
        f"{load_average()}."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
