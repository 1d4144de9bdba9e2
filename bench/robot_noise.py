"""Noisy robot poses (issue 8): the errors-in-variables model against the exact-robot model, and the noise estimate.

    .venv/bin/python bench/robot_noise.py --quick   # 10 trials, 1 mm / 0.1 deg only (well under a minute)
    .venv/bin/python bench/robot_noise.py --full    # 100 trials, sweep 0, 0.25, 0.5, 1, 2 mm (0-0.2 deg)

Prints markdown tables (machine, versions, seeds, command).

Geometries (moving camera, eye-in-hand; a new true hand-eye transform every trial; this file's own generators):

``koide``
    Koide & Menegatti 2019 as in reference/peers.md Part C item 2: pinhole f = 300 px, c = (320, 240), 640 x 480,
    no distortion; a 7 x 5 pattern at 0.1 m pitch centred on (1, 0, 0) m in the base frame, facing up; 18 camera
    positions x in {0.5, 1, 1.5}, y in {-0.5, 0, 0.5}, z in {0.75, 1.0} m, each turned from straight down by the
    smallest rotation that points its optical axis at (1, 0, 0). True cam_H_tool: rotation of angle N(0, 90 deg)
    about a uniform random axis, translation of length N(0, 0.3 m) along a uniform random direction.
``industrial``
    Close range: the 7 x 7 HALCON plate at 12.5 mm; pinhole f = 1500 px, c = (640, 512), 1280 x 1024, no
    distortion; 20 views from ``graphcal.synthetic.make_scene`` (0.25-0.45 m, tilt <= 35 deg, roll +-90 deg, every
    mark 10 px inside the image). True tool_H_cam per trial: (U(-60, 60), U(-60, 60), U(40, 150)) mm, turned
    U(-180, 180) deg about the tool z axis and N(0, 5 deg) off it; the plate on the table at x U(0.4, 0.7) m,
    y U(-0.3, 0.3) m, z U(-0.05, 0.05) m, facing up, yawed U(-180, 180) deg, tilted U(-3, 3) deg.

Marks: ``cv2.projectPoints`` of the true chain (never graphcal's projection) plus i.i.d. N(0, 0.2 px) per
coordinate. Robot noise: each reported pose is ``base_H_tool_i @ Exp(xi_i)`` with ``xi_i = [w, v]``,
``w ~ N(0, s_r^2 I3)`` (rad), ``v ~ N(0, s_t^2 I3)`` (m), Exp the SE(3) exponential (rotation by Rodrigues,
translation V(w) v), i.e. per component in the tool frame, which is the model graphcal's priors assume. Common random
numbers: within a trial the scene and the standard-normal draws are the same at every sweep level, only scaled.
Seeds: ``SeedSequence([seed, geometry index, trial])``.

Models, on the same marks and robot poses, all with ``pixel_sigma = 0.2`` (the true value):

* ``exact``: ``calibrate(problem, pixel_sigma=0.2, model='pixel-noise')`` (robot poses taken as exact, the
  covariance of pixel noise alone: the default before the error budget; bench/honesty.py measures the default);
* ``declared``: ``robot_noise = (s_r, s_t)``, the true sigmas, not estimated;
* ``estimated``: ``estimate_robot_noise=True`` with graphcal's default start (1 mrad, 1 mm); this is the
  noisy-robot model of the issue's target, and its ``result.robot_noise`` sigmas are the noise estimate.

Metrics: rotation error = angle of R_true^T R_est (deg), translation error |t_est - t_true| (mm), of X = cam_H_tool
and Z = base_H_cal; median and 95th percentile over the trials; the fraction of trials in which the estimated model's
X (and Z) translation error is below the exact model's; NEES/12 = mean over trials of e^T C^-1 e / 12 with the
12 x 12 ``result.covariance.tangent`` (plate first) and e = [Log(Z_true^-1 Z), Log(X_true^-1 X)] (1 for an
honest covariance); the median estimated robot sigmas against the true ones; wall time of ``calibrate`` per
trial (median, single-threaded BLAS, a shared machine: compare within the run).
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
from graphcal.synthetic import halcon_plate_points, make_scene  # noqa: E402

cv2.setNumThreads(1)

GEOMETRIES = ("koide", "industrial")
MODELS = ("exact", "declared", "estimated")
PIXEL_NOISE = 0.2
HEADLINE = (1.0, 0.1)  # mm, deg
FULL_LEVELS = ((0.0, 0.0), (0.25, 0.025), (0.5, 0.05), (1.0, 0.1), (2.0, 0.2))
QUICK_LEVELS = (HEADLINE,)
DEFAULT_SEED = 8


# ============================================================================================ small geometry
def _rot_err_deg(est, true) -> float:
    return math.degrees(np.linalg.norm(se3.log_so3(true[:3, :3].T @ est[:3, :3])))


def _project(k, points, cam_H_cal) -> np.ndarray:
    p = np.ascontiguousarray(points @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3])
    uv, _ = cv2.projectPoints(p, np.zeros(3), np.zeros(3), k, np.zeros(5))
    return uv.reshape(-1, 2)


# ============================================================================================ scenes
class Scene:
    """A trial's truth: intrinsics, plate points, true cam_H_cal per image, X = cam_H_tool, Z = base_H_cal."""

    def __init__(self, k, width, height, points, views, x, z):
        self.k, self.width, self.height = k, width, height
        self.points = np.ascontiguousarray(points, dtype=float)
        self.views = np.array(views)
        self.x, self.z = x, z
        self.camera = PinholeCamera(K=k, dist=np.zeros(5), width=width, height=height)
        # cam_H_cal = X tool_H_base Z  =>  base_H_tool = Z inv(cam_H_cal) X
        self.base_H_tool = np.array([z @ se3.inv(c) @ x for c in self.views])
        self.pixels = np.array([_project(k, self.points, c) for c in self.views])

    def problem(self, pixel_noise, robot_noise, normals) -> HandEyeProblem:
        """The problem with pixel noise and robot noise (mm, deg) scaled from the trial's standard normals."""
        pix, xi = normals
        obs = [Observation(self.points, self.pixels[i] + pixel_noise * pix[i]) for i in range(len(self.views))]
        scale = np.r_[[math.radians(robot_noise[1])] * 3, [robot_noise[0] / 1000.0] * 3]
        robot = np.array([t @ se3.exp_se3(scale * e) for t, e in zip(self.base_H_tool, xi)])
        return HandEyeProblem("moving", self.camera, obs, robot)


def _look_at_from_above(pos, target) -> np.ndarray:
    r0 = np.diag([1.0, -1.0, -1.0])  # optical axis straight down
    d = (target - pos) / np.linalg.norm(target - pos)
    axis = np.cross(r0[:, 2], d)
    return se3.rot(axis, math.atan2(np.linalg.norm(axis), r0[:, 2] @ d)) @ r0


def koide_scene(rng) -> Scene:
    k = np.array([[300.0, 0.0, 320.0], [0.0, 300.0, 240.0], [0.0, 0.0, 1.0]])
    points = np.array([[(i - 3) * 0.1, (j - 2) * 0.1, 0.0] for j in range(5) for i in range(7)])
    target = np.array([1.0, 0.0, 0.0])
    base_H_cal = se3.transform(np.eye(3), target)
    views = []
    for z in (0.75, 1.0):
        for y in (-0.5, 0.0, 0.5):
            for x in (0.5, 1.0, 1.5):
                pos = np.array([x, y, z])
                views.append(se3.inv(se3.transform(_look_at_from_above(pos, target), pos)) @ base_H_cal)
    cam_H_tool = se3.transform(
        se3.rot(se3.unit(rng), math.radians(rng.normal(0.0, 90.0))), se3.unit(rng) * rng.normal(0.0, 0.3)
    )
    return Scene(k, 640, 480, points, views, cam_H_tool, base_H_cal)


def industrial_scene(rng) -> Scene:
    k = np.array([[1500.0, 0.0, 640.0], [0.0, 1500.0, 512.0], [0.0, 0.0, 1.0]])
    camera = PinholeCamera(K=k, dist=np.zeros(5), width=1280, height=1024)
    # Views only (graphcal's generator, seeded from this trial); the marks are projected again with OpenCV.
    views = make_scene(
        "moving",
        camera=camera,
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
    base_H_cal = se3.transform(table, [rng.uniform(0.4, 0.7), rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 0.05)])
    return Scene(k, 1280, 1024, halcon_plate_points(), views, se3.inv(tool_H_cam), base_H_cal)


SCENES = {"koide": koide_scene, "industrial": industrial_scene}


# ============================================================================================ one trial
def _run_model(model, problem, robot_noise):
    kwargs: dict = {"pixel_sigma": PIXEL_NOISE}
    if model == "exact":
        kwargs["model"] = "pixel-noise"
    elif model == "declared":
        kwargs["robot_noise"] = (math.radians(robot_noise[1]), robot_noise[0] / 1000.0)
    elif model == "estimated":
        kwargs["estimate_robot_noise"] = True
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        result = calibrate(problem, **kwargs)
        seconds = time.perf_counter() - t0
    return result, seconds


def _measure(scene: Scene, result, seconds) -> dict:
    x, z = result.poses["cam_H_tool"], result.poses["base_H_cal"]
    e = np.r_[se3.tangent_error(z, scene.z), se3.tangent_error(x, scene.x)]
    cov = result.covariance.tangent
    out = {
        "x_rot": _rot_err_deg(x, scene.x),
        "x_trans": 1000.0 * float(np.linalg.norm(x[:3, 3] - scene.x[:3, 3])),
        "z_rot": _rot_err_deg(z, scene.z),
        "z_trans": 1000.0 * float(np.linalg.norm(z[:3, 3] - scene.z[:3, 3])),
        "nees": float(e @ np.linalg.solve(cov[:12, :12], e)),
        "seconds": seconds,
        "converged": bool(result.converged),
    }
    if result.robot_noise is not None:
        out["est_rot_deg"] = math.degrees(result.robot_noise.rotation_sigma)
        out["est_trans_mm"] = 1000.0 * result.robot_noise.translation_sigma
    return out


def run_trial(geometry: str, trial: int, seed: int, levels) -> dict:
    rng = np.random.default_rng(np.random.SeedSequence([seed, GEOMETRIES.index(geometry), trial]))
    scene = SCENES[geometry](rng)
    m, n = scene.pixels.shape[:2]
    normals = (rng.normal(size=(m, n, 2)), rng.normal(size=(m, 6)))
    out = {}
    for level in levels:
        problem = scene.problem(PIXEL_NOISE, level, normals)
        for model in MODELS:
            if model == "declared" and level[0] == 0.0:
                continue  # robot_noise must be > 0
            out[(level, model)] = _measure(scene, *_run_model(model, problem, level))
    return out


# ============================================================================================ tables
def _med(rows, key, model, level) -> float:
    return float(np.median([r[(level, model)][key] for r in rows]))


def _p95(rows, key, model, level) -> float:
    return float(np.percentile([r[(level, model)][key] for r in rows], 95))


def _fmt(v: float, digits: int = 3) -> str:
    if v == 0 or not math.isfinite(v):
        return f"{v:g}"
    return f"{v:.{digits}g}" if abs(v) >= 1e-3 else f"{v:.2e}"


def _nees_cell(rows, model, level) -> str:
    v = np.array([r[(level, model)]["nees"] for r in rows]) / 12.0
    return f"{v.mean():.3g} ± {v.std(ddof=1) / math.sqrt(len(v)):.2g}" if len(v) > 1 else f"{v.mean():.3g}"


def headline_table(rows, geometry, level) -> list[str]:
    lines = [
        f"**{geometry}**, robot noise {level[0]:g} mm / {level[1]:g}° per component, pixel noise {PIXEL_NOISE:g} px, "
        f"{len(rows)} trials (median, 95th percentile in brackets)",
        "",
        "| model | X rot ° | X trans mm | Z rot ° | Z trans mm | NEES/12 (mean ± s.e.) | time s (median) | converged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for model in MODELS:
        if (level, model) not in rows[0]:
            continue
        cells = [
            f"{_fmt(_med(rows, k, model, level))} ({_fmt(_p95(rows, k, model, level))})"
            for k in ("x_rot", "x_trans", "z_rot", "z_trans")
        ]
        conv = sum(r[(level, model)]["converged"] for r in rows)
        lines.append(
            f"| {model} | " + " | ".join(cells) + f" | {_nees_cell(rows, model, level)} | "
            f"{_fmt(_med(rows, 'seconds', model, level), 2)} | {conv}/{len(rows)} |"
        )
    ex, es = (level, "exact"), (level, "estimated")
    wins = {k: sum(r[es][k] < r[ex][k] for r in rows) for k in ("x_trans", "z_trans", "x_rot", "z_rot")}
    ratio = {k: _med(rows, k, "estimated", level) / _med(rows, k, "exact", level) for k in wins}
    lines += [
        "",
        "Estimated vs exact model, same trials: estimated-model error below the exact model's in "
        + ", ".join(f"{k.replace('_', ' ')} {wins[k]}/{len(rows)}" for k in wins)
        + "; ratio of medians (estimated / exact) "
        + ", ".join(f"{k.replace('_', ' ')} {ratio[k]:.3g}" for k in ratio)
        + ".",
        "",
    ]
    return lines


def noise_table(results, levels) -> list[str]:
    lines = [
        "Estimated robot noise (`estimated` model, median over the trials; in brackets the 25th-75th percentiles)",
        "",
        "| geometry | true rot ° | est. rot ° | est/true | true trans mm | est. trans mm | est/true | within 30 % |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for geometry, rows in results.items():
        for level in levels:
            rot = np.array([r[(level, "estimated")]["est_rot_deg"] for r in rows])
            tr = np.array([r[(level, "estimated")]["est_trans_mm"] for r in rows])
            q = lambda a: f"{_fmt(np.median(a))} ({_fmt(np.percentile(a, 25))}-{_fmt(np.percentile(a, 75))})"  # noqa: E731
            if level[0] == 0.0:
                lines.append(f"| {geometry} | 0 | {q(rot)} | - | 0 | {q(tr)} | - | - |")
                continue
            rr, rt = np.median(rot) / level[1], np.median(tr) / level[0]
            ok = "yes" if abs(rr - 1) <= 0.3 and abs(rt - 1) <= 0.3 else "**no**"
            lines.append(
                f"| {geometry} | {level[1]:g} | {q(rot)} | {rr:.3g} | {level[0]:g} | {q(tr)} | {rt:.3g} | {ok} |"
            )
    return lines + [""]


def sweep_table(results, levels) -> list[str]:
    lines = [
        "Sweep of the robot noise (medians; ex = exact-robot model, est = estimated-noise model)",
        "",
        "| geometry | robot noise | X trans mm ex / est | Z trans mm ex / est | X rot ° ex / est | Z rot ° ex / est "
        "| NEES/12 ex / est | time s ex / est |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for geometry, rows in results.items():
        for level in levels:
            cells = []
            for k in ("x_trans", "z_trans", "x_rot", "z_rot"):
                cells.append(f"{_fmt(_med(rows, k, 'exact', level))} / {_fmt(_med(rows, k, 'estimated', level))}")
            nees = [np.mean([r[(level, m)]["nees"] for r in rows]) / 12 for m in ("exact", "estimated")]
            cells.append(f"{nees[0]:.3g} / {nees[1]:.3g}")
            cells.append(
                f"{_fmt(_med(rows, 'seconds', 'exact', level), 2)} / "
                f"{_fmt(_med(rows, 'seconds', 'estimated', level), 2)}"
            )
            lines.append(f"| {geometry} | {level[0]:g} mm / {level[1]:g}° | " + " | ".join(cells) + " |")
    return lines + [""]


def machine(args, argv) -> list[str]:
    cpu = cpu_model()
    git = git_state()
    load = load_average()
    return [
        f"- machine: {os.cpu_count()} CPUs (nproc), {cpu}, {platform.system()} {platform.release()}; load average at "
        f"the start {load}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, gtsam {importlib.metadata.version('gtsam')}, "
        f"OpenCV {cv2.__version__}, graphcal {graphcal.__version__}; {git}; single-threaded BLAS",
        f"- seeds: SeedSequence([{args.seed}, geometry index (koide 0, industrial 1), trial]), trials "
        f"0..{args.trials - 1}",
        f"- command: `.venv/bin/python bench/robot_noise.py {' '.join(argv)}`",
    ]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="10 trials, the 1 mm / 0.1 deg level only (default)")
    mode.add_argument("--full", action="store_true", help="100 trials and the sweep")
    parser.add_argument("--trials", type=int, help="override the number of trials")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--geometries", default=",".join(GEOMETRIES))
    args = parser.parse_args(argv)
    levels = FULL_LEVELS if args.full else QUICK_LEVELS
    args.trials = args.trials or (100 if args.full else 10)
    geometries = [g for g in args.geometries.split(",") if g]
    start = time.perf_counter()
    results = {}
    for geometry in geometries:
        rows = []
        for trial in range(args.trials):
            rows.append(run_trial(geometry, trial, args.seed, levels))
            if (trial + 1) % 10 == 0:
                print(
                    f"  {geometry}: {trial + 1}/{args.trials} trials, {time.perf_counter() - start:.0f} s",
                    file=sys.stderr,
                )
        results[geometry] = rows
    out = ["### Noisy robot poses: errors-in-variables model vs exact robot poses (`bench/robot_noise.py`)", ""]
    out += machine(args, argv) + [f"- run time {time.perf_counter() - start:.0f} s", ""]
    for geometry, rows in results.items():
        out += headline_table(rows, geometry, HEADLINE)
    out += noise_table(results, levels)
    if len(levels) > 1:
        out += sweep_table(results, levels)
    print("\n".join(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
