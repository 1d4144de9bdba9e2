"""Covariance honesty: does ``Result.covariance`` predict the spread of the estimates? (issue 5, targets)

    .venv/bin/python bench/covariance.py --quick   # 50 trials per case (about 1 minute on 2 cores)
    .venv/bin/python bench/covariance.py --full    # 200 trials per case, writes bench/plots/covariance_nees.png

Protocol. ONE fixed geometry per setup: ``make_scene(setup, num_images=20, pixel_noise=0, seed=100)`` (moving
camera and stationary camera; the 7 x 7 HALCON plate, the division camera of ``graphcal.synthetic``, views
0.25-0.45 m from the plate tilted up to 35 deg). The truth and the robot poses are the same in every trial; only
the pixel noise is new: i.i.d. Gaussian per mark coordinate with sigma = 0.2 px or 1 px, drawn from
``SeedSequence([seed, setup, sigma, trial])``. Each trial is calibrated twice, as a user would, from graphcal's
own closed-form start values:

* ``declared``: ``calibrate(problem, pixel_sigma=sigma)`` (the covariance is scaled by the true noise);
* ``a-posteriori``: ``calibrate(problem)`` (scaled by the variance factor the residuals show).

Both give the same estimate (the pixel sigma only scales the cost; checked per trial), only the covariance
differs.

Metrics, per case (setup x sigma x scale):

* NEES = e^T P^-1 e over the 12 unknowns, e = [tangent error of the plate pose, of the camera pose] (gtsam's
  right perturbation, ``Log(T_true^-1 T_est)``, [rot, trans] per pose, plate first, as ``Covariance.tangent``),
  P = that trial's ``Covariance.tangent``. For an honest covariance NEES ~ chi-square(12): mean 12 (target
  [10.8, 13.2]), standard deviation sqrt(24) = 4.9, so the standard error of the mean is 0.35 at 200 trials.
  The same in the pose parameters: e = type-0 parameters (tx, ty, tz in metres, rx, ry, rz in degrees, wrapped
  to (-180, 180]) of the estimate minus those of the truth, P = ``Covariance.parameters``.
* Per parameter, ratio = empirical standard deviation of the errors (about their mean, ddof = 1) / predicted
  one (root mean of the trials' predicted variances); target |ratio - 1| <= 0.2. The sampling error of a
  standard deviation from n trials is 1/sqrt(2(n - 1)): +-5 % (1 sigma) at 200 trials, +-10 % at 50, so the
  95 % band of an honest ratio is about +-10 % at 200 trials and +-20 % at 50.
* bias: the largest |mean error| / predicted sigma over the 12 parameters (honest: below ~3/sqrt(n)).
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

from _machine import cpu_model  # noqa: E402  (bench/ is the script's folder)

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

_HERE = Path(__file__).resolve().parent


def _src_from_argv(argv: list[str]) -> Path:
    """The directory graphcal is imported from: ``--src DIR`` if given (e.g. a `git archive` of a commit)."""
    for k, a in enumerate(argv):
        if a == "--src" and k + 1 < len(argv):
            return Path(argv[k + 1]).resolve()
        if a.startswith("--src="):
            return Path(a.split("=", 1)[1]).resolve()
    return _HERE.parent


SRC = _src_from_argv(sys.argv[1:])
sys.path.insert(0, str(SRC))

from graphcal import GraphcalWarning, HandEyeProblem, Observation, calibrate  # noqa: E402
from graphcal.pose import matrix_to_pose_params  # noqa: E402
from graphcal.synthetic import make_scene  # noqa: E402

SETUPS = ("moving", "stationary")
SIGMAS = (0.2, 1.0)
SCALES = ("declared", "a-posteriori")
NUM_IMAGES = 20
GEOMETRY_SEED = 100
NOISE_SEED = 5
NEES_TARGET = (10.8, 13.2)
RATIO_TARGET = 0.2
TANGENT_LABELS = ("rot_x", "rot_y", "rot_z", "t_x", "t_y", "t_z")
PARAM_LABELS = ("tx", "ty", "tz", "rx", "ry", "rz")


# ============================================================================================ errors
def _log_so3(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (fine away from 180 degrees; errors here are < 1 degree)."""
    s_vec = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = np.linalg.norm(s_vec)
    angle = math.atan2(s, 0.5 * (np.trace(r) - 1.0))
    return np.zeros(3) if s < 1e-300 else angle * s_vec / s


def tangent_error(h_est: np.ndarray, h_true: np.ndarray) -> np.ndarray:
    """(6,) [rotation vector, translation] of inv(h_true) h_est: the right-perturbation tangent error."""
    d = np.linalg.solve(h_true, h_est)
    # Exact Log of SE(3) differs from [log R, t] only at second order (errors ~1e-5): irrelevant here.
    return np.r_[_log_so3(d[:3, :3]), d[:3, 3]]


def parameter_error(h_est: np.ndarray, h_true: np.ndarray) -> np.ndarray:
    """(6,) type-0 parameters of the estimate minus the truth's: metres and degrees, angles wrapped."""
    d = matrix_to_pose_params(h_est, 0) - matrix_to_pose_params(h_true, 0)
    d[3:] = (d[3:] + 180.0) % 360.0 - 180.0
    return d


# ============================================================================================ trials
def run_case(setup: str, sigma: float, trials: int, seed: int, num_images: int) -> dict:
    """Monte-Carlo trials of one setup at one noise level; both scales per trial."""
    base = make_scene(setup, num_images=num_images, pixel_noise=0.0, seed=GEOMETRY_SEED)
    plate_name, cam_name = _plate_first(base.problem)
    out = {s: {"e_t": [], "e_p": [], "cov_t": [], "cov_p": [], "sigma_hat": []} for s in SCALES}
    out["warnings"] = 0
    out["not_converged"] = 0
    out["max_estimate_difference"] = 0.0
    t0 = time.perf_counter()
    for trial in range(trials):
        rng = np.random.default_rng(
            np.random.SeedSequence([seed, SETUPS.index(setup), int(round(sigma * 1000)), trial])
        )
        obs = [
            Observation(o.points_cal, o.pixels + rng.normal(0.0, sigma, o.pixels.shape))
            for o in base.problem.observations
        ]
        problem = HandEyeProblem(setup, base.problem.camera, obs, base.problem.base_H_tool)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", GraphcalWarning)
            results = {"declared": calibrate(problem, pixel_sigma=sigma), "a-posteriori": calibrate(problem)}
        out["warnings"] += sum(1 for w in caught if issubclass(w.category, GraphcalWarning))
        for scale, res in results.items():
            if not res.converged:
                out["not_converged"] += 1
            cov = res.covariance
            assert cov.scale == scale and cov.names == (plate_name, cam_name), (cov.scale, cov.names)
            e_t = np.r_[
                tangent_error(res.poses[plate_name], base.truth[plate_name]),
                tangent_error(res.poses[cam_name], base.truth[cam_name]),
            ]
            e_p = np.r_[
                parameter_error(res.poses[plate_name], base.truth[plate_name]),
                parameter_error(res.poses[cam_name], base.truth[cam_name]),
            ]
            rec = out[scale]
            rec["e_t"].append(e_t)
            rec["e_p"].append(e_p)
            rec["cov_t"].append(cov.tangent)
            rec["cov_p"].append(cov.parameters)
            rec["sigma_hat"].append(cov.pixel_sigma)
        diff = max(
            np.abs(results["declared"].poses[n] - results["a-posteriori"].poses[n]).max()
            for n in (plate_name, cam_name)
        )
        out["max_estimate_difference"] = max(out["max_estimate_difference"], float(diff))
    out["seconds"] = time.perf_counter() - t0
    for scale in SCALES:
        out[scale] = {k: np.array(v) for k, v in out[scale].items()}
        out[scale]["stats"] = summarise(out[scale], trials)
    out["truth_params"] = np.r_[
        matrix_to_pose_params(base.truth[plate_name], 0), matrix_to_pose_params(base.truth[cam_name], 0)
    ]
    out["names"] = (plate_name, cam_name)
    return out


def _plate_first(problem) -> tuple[str, str]:
    x_name, z_name = problem.unknown_names  # X = camera pose, Z = plate pose
    return z_name, x_name


def _nees(errors: np.ndarray, covs: np.ndarray) -> np.ndarray:
    return np.array([e @ np.linalg.solve(c, e) for e, c in zip(errors, covs)])


def summarise(rec: dict, trials: int) -> dict:
    s = {}
    for space in ("t", "p"):
        e, c = rec[f"e_{space}"], rec[f"cov_{space}"]
        nees = _nees(e, c)
        predicted = np.sqrt(np.mean(np.array([np.diag(ci) for ci in c]), axis=0))
        empirical = np.std(e, axis=0, ddof=1)
        s[space] = {
            "nees": nees,
            "nees_mean": float(nees.mean()),
            "nees_se": float(nees.std(ddof=1) / math.sqrt(trials)),
            "nees_median": float(np.median(nees)),
            "nees_above_95": float(np.mean(nees > stats.chi2.ppf(0.95, 12))),
            "predicted": predicted,
            "empirical": empirical,
            "ratio": empirical / predicted,
            "bias": np.abs(e.mean(axis=0)) / predicted,
        }
    s["sigma_hat_mean"] = float(np.mean(rec["sigma_hat"]))
    return s


# ============================================================================================ report
def _in(v: float, lo: float, hi: float) -> str:
    return "yes" if lo <= v <= hi else "**no**"


def summary_table(cases: dict, trials: int) -> list[str]:
    lines = [
        "| setup | sigma px | scale | mean NEES tangent (SE) | mean NEES parameters (SE) | in [10.8, 13.2] | median "
        "NEES "
        "| NEES > chi2(12) 95 % | ratio range tangent | ratio range parameters | all ratios within 20 % | max bias / "
        "sigma "
        "| mean sigma_hat px |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (setup, sigma), case in cases.items():
        for scale in SCALES:
            st = case[scale]["stats"]
            t, p = st["t"], st["p"]
            ok_r = all(np.all(np.abs(x["ratio"] - 1.0) <= RATIO_TARGET) for x in (t, p))
            ok_n = all(NEES_TARGET[0] <= x["nees_mean"] <= NEES_TARGET[1] for x in (t, p))
            lines.append(
                f"| {setup} | {sigma:g} | {scale} | {t['nees_mean']:.2f} ({t['nees_se']:.2f}) | {p['nees_mean']:.2f} "
                f"({p['nees_se']:.2f}) | {'yes' if ok_n else '**no**'} | {t['nees_median']:.2f} | "
                f"{100 * t['nees_above_95']:.1f} % | {t['ratio'].min():.3f}-{t['ratio'].max():.3f} | "
                f"{p['ratio'].min():.3f}-{p['ratio'].max():.3f} | {'yes' if ok_r else '**no**'} | "
                f"{max(t['bias'].max(), p['bias'].max()):.2f} | {st['sigma_hat_mean']:.4f} |"
            )
    return lines


def parameter_table(cases: dict, setup: str, space: str) -> list[str]:
    """One row per parameter: predicted sigma and ratio per (sigma, scale)."""
    any_case = cases[(setup, SIGMAS[0])]
    plate, cam = any_case["names"]
    labels = TANGENT_LABELS if space == "t" else PARAM_LABELS
    head = "| parameter | unit |"
    rule = "|---|---|"
    for sigma in SIGMAS:
        head += f" predicted sigma @ {sigma:g} px | ratio declared | ratio a-posteriori |"
        rule += "---|---|---|"
    lines = [head, rule]
    for k in range(12):
        name = f"{plate if k < 6 else cam}.{labels[k % 6]}"
        is_rot = k % 6 < 3 if space == "t" else k % 6 >= 3
        unit = "mdeg" if is_rot else "um"
        row = f"| {name} | {unit} |"
        for sigma in SIGMAS:
            case = cases[(setup, sigma)]
            pred = case["declared"]["stats"][space]["predicted"][k]
            if space == "t":
                pred = math.degrees(pred) * 1e3 if is_rot else pred * 1e6
            else:
                pred = pred * 1e3 if is_rot else pred * 1e6
            r_d = case["declared"]["stats"][space]["ratio"][k]
            r_a = case["a-posteriori"]["stats"][space]["ratio"][k]
            row += f" {pred:.4g} | {_mark(r_d)} | {_mark(r_a)} |"
        lines.append(row)
    return lines


def _mark(r: float) -> str:
    return f"{r:.3f}" if abs(r - 1.0) <= RATIO_TARGET else f"**{r:.3f}**"


def machine() -> list[str]:
    cpu = cpu_model()
    import subprocess

    import cv2
    import scipy

    import graphcal

    where = Path(graphcal.__file__).resolve().parent.parent
    if where == _HERE.parent:
        try:
            commit = subprocess.run(
                ["git", "-C", str(where), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
            ).stdout.strip()
            dirty = subprocess.run(
                ["git", "-C", str(where), "status", "--porcelain", "--", "graphcal"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
            source = f"this checkout at {commit}" + (
                ", graphcal/ with uncommitted changes" if dirty else ", graphcal/ clean"
            )
        except (OSError, subprocess.CalledProcessError):
            source = str(where)
    else:
        stamp = where / "COMMIT"  # written by whoever exported the tree: `git rev-parse --short HEAD > DIR/COMMIT`
        source = f"{where} (--src" + (f", commit {stamp.read_text().strip()})" if stamp.exists() else ")")
    return [
        f"- graphcal from {source}",
        f"- machine: {os.cpu_count()} CPUs (nproc), {cpu}, {platform.system()} {platform.release()}",
        f"- Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"gtsam {importlib.metadata.version('gtsam')}, opencv {cv2.__version__}",
    ]


def plot(cases: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(SETUPS), len(SIGMAS), figsize=(10, 7), squeeze=False)
    x = np.linspace(0, 45, 300)
    for i, setup in enumerate(SETUPS):
        for j, sigma in enumerate(SIGMAS):
            ax = axes[i][j]
            case = cases.get((setup, sigma))
            if case is None:
                ax.set_axis_off()
                continue
            for scale, colour in zip(SCALES, ("C0", "C1")):
                nees = case[scale]["stats"]["t"]["nees"]
                ax.hist(
                    nees,
                    bins=30,
                    range=(0, 45),
                    density=True,
                    histtype="step",
                    color=colour,
                    label=f"{scale} (mean {nees.mean():.2f})",
                )
            ax.plot(x, stats.chi2.pdf(x, 12), "k--", label="chi-square(12)")
            ax.set_title(f"{setup} camera, {sigma:g} px, {len(nees)} trials")
            ax.set_xlabel("NEES (tangent)")
            ax.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="50 trials per case")
    mode.add_argument("--full", action="store_true", help="200 trials per case (default), writes the plot")
    ap.add_argument("--trials", type=int, help="override the number of trials per case")
    ap.add_argument("--images", type=int, default=NUM_IMAGES, help=f"images per scene (default {NUM_IMAGES})")
    ap.add_argument("--seed", type=int, default=NOISE_SEED, help="noise seed")
    ap.add_argument("--setups", default=",".join(SETUPS))
    ap.add_argument("--src", metavar="DIR", help="import graphcal from DIR (e.g. a `git archive` of a commit)")
    ap.add_argument(
        "--plot",
        type=Path,
        default=None,
        help="write the NEES histograms here (default for --full: bench/plots/covariance_nees.png)",
    )
    args = ap.parse_args(argv)
    trials = args.trials or (50 if args.quick else 200)
    setups = [s for s in args.setups.split(",") if s]

    print("# Covariance honesty\n")
    print("\n".join(machine()))
    cmd = "--quick" if args.quick else "--full"
    print(
        f"- command: `.venv/bin/python bench/covariance.py {cmd}`" + (f" --trials {args.trials}" if args.trials else "")
    )
    print(
        f"- {trials} trials per case, {args.images} images x 49 marks, geometry seed {GEOMETRY_SEED}, noise seed "
        f"{args.seed}\n"
    )
    cases = {}
    for setup in setups:
        for sigma in SIGMAS:
            case = run_case(setup, sigma, trials, args.seed, args.images)
            cases[(setup, sigma)] = case
            print(
                f"<!-- {setup} {sigma:g} px: {case['seconds']:.1f} s, {case['warnings']} warnings, "
                f"{case['not_converged']} not converged, max |declared - a-posteriori| estimate "
                f"{case['max_estimate_difference']:.2e} -->"
            )
    print()
    print("\n".join(summary_table(cases, trials)))
    for setup in setups:
        for space, title in (
            ("t", "tangent space (Covariance.tangent)"),
            ("p", "pose parameters, type 0 (Covariance.parameters)"),
        ):
            print(f"\n## {setup} camera: ratio empirical / predicted sigma, {title}\n")
            print("\n".join(parameter_table(cases, setup, space)))
    band = 1.96 / math.sqrt(2 * (trials - 1))
    print(
        f"\n95 % sampling band of an honest ratio at {trials} trials: 1 +- {band:.3f}; "
        f"of an honest mean NEES: 12 +- {1.96 * math.sqrt(24 / trials):.2f}."
    )
    total_warn = sum(c["warnings"] for c in cases.values())
    total_nc = sum(c["not_converged"] for c in cases.values())
    print(f"GraphcalWarnings over all calibrations: {total_warn}; not converged: {total_nc}.")
    plot_path = args.plot or (_HERE / "plots" / "covariance_nees.png" if not args.quick else None)
    if plot_path is not None:
        plot(cases, plot_path)
        print(f"Plot: {plot_path.relative_to(_HERE.parent) if plot_path.is_relative_to(_HERE.parent) else plot_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
