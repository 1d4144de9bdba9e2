"""Robust estimation, bad images, degenerate motion and false alarms (issue 5, targets).

    .venv/bin/python bench/robust.py --quick   # 5 trials / seeds per case (about 1 minute on 2 cores)
    .venv/bin/python bench/robust.py --full    # 20 trials / seeds per case (the protocol)

Prints markdown tables. Sections:

1. **Outliers.** Per trial a new scene ``make_scene(setup, num_images=15, pixel_noise=0.2, seed=1000 + trial)``
   (moving and stationary camera); exactly 10 % of all marks (drawn without replacement) displaced by U(5, 50) px
   in a uniformly random direction. Calibrated from graphcal's closed-form start values:
   clean data (plain least squares, ``pixel_sigma=0.2``); dirty data plain; dirty data ``robust='huber'`` and
   ``'cauchy'``, each with the declared sigma (``pixel_sigma=0.2``) and with the robust scale estimate (no
   ``pixel_sigma``). Errors: rotation = angle of ``R_true^T R_est`` (deg), translation = ``|t_est - t_true|``
   (mm), for the camera pose X (``cam_H_tool`` / ``cam_H_base``) and the plate pose Z (``base_H_cal`` /
   ``tool_H_cal``); medians over the trials. Ratio = median robust error / median clean error (target <= 2), and
   the median of the per-trial ratios. Flags: ``Result.outlier_points`` against the displaced set, pooled over
   the trials (target >= 95 % of displaced, <= 2 % of clean marks), with the worst trial. Run time: median wall
   time per ``calibrate`` call, closed-form start included.
2. **A robot pose swapped between two images** (3 and 7 of 12; stationary and moving camera, one scene per
   seed): are exactly images 3 and 7 flagged (``outlier_images``), with and without ``robust='huber'``; does
   ``drop_outlier_images=True`` drop exactly them; error after the drop, against the error of the same scene
   with the correct poses (all 12 images).
3. **SCARA-like motion** (all tool rotations about base z; the scene of tests/test_quality.py, rebuilt here):
   does the warning name the held parameter (``baseTz``), is the held value the start value, and what is the
   error of the rest, from the closed-form start and from a start 3 deg / 10 mm off with the true held value.
4. **Pure translations**: ``DegenerateMotionError`` raised (closed-form and true start); calibrated with the
   plate's three translations held at the truth.
5. **Healthy data** ("warnings must not cry wolf"): ``make_scene`` both setups, 15 and 20 images, 0.2 px, several
   seeds; count the ``GraphcalWarning``s of ``calibrate`` (plain, ``pixel_sigma`` not given) and of
   ``calibrate(robust='huber')``, and the warnings of the input check ``check_problem``; the largest correlation
   seen (0.95-0.98 is normal there and must not warn).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import warnings
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))

import numpy as np  # noqa: E402
from covariance import SRC, machine, tangent_error  # noqa: E402,F401  (SRC: --src is honoured on import)

from graphcal import DegenerateMotionError, GraphcalWarning, HandEyeProblem, Observation, calibrate  # noqa: E402
from graphcal.input_check import check_problem  # noqa: E402
from graphcal.pose import invert, rotation_about_axis  # noqa: E402
from graphcal.synthetic import make_scene, scara_robot_poses, scene_from_robot_poses  # noqa: E402

SETUPS = ("moving", "stationary")
SIGMA = 0.2
FRACTION = 0.10
SHIFT_PX = (5.0, 50.0)
NUM_IMAGES = 15
VARIANTS = (
    ("plain", {}),
    ("huber, declared sigma", {"robust": "huber", "pixel_sigma": SIGMA}),
    ("huber, estimated scale", {"robust": "huber"}),
    ("cauchy, declared sigma", {"robust": "cauchy", "pixel_sigma": SIGMA}),
    ("cauchy, estimated scale", {"robust": "cauchy"}),
)


# ============================================================================================ helpers
def rotation_deg(r_a: np.ndarray, r_b: np.ndarray) -> float:
    d = r_a.T @ r_b
    s = 0.5 * math.sqrt((d[2, 1] - d[1, 2]) ** 2 + (d[0, 2] - d[2, 0]) ** 2 + (d[1, 0] - d[0, 1]) ** 2)
    return math.degrees(math.atan2(s, 0.5 * (np.trace(d) - 1.0)))


def errors(result, truth: dict, problem) -> dict:
    """X and Z errors: rotation deg, translation mm."""
    x_name, z_name = problem.unknown_names
    out = {}
    for key, name in (("X", x_name), ("Z", z_name)):
        est, tru = result.poses[name], truth[name]
        out[f"{key} rot deg"] = rotation_deg(tru[:3, :3], est[:3, :3])
        out[f"{key} trans mm"] = 1e3 * float(np.linalg.norm(est[:3, 3] - tru[:3, 3]))
    return out


METRICS = ("X rot deg", "X trans mm", "Z rot deg", "Z trans mm")


def timed_calibrate(problem, **kwargs):
    """(result, seconds, GraphcalWarning messages)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", GraphcalWarning)
        t0 = time.perf_counter()
        result = calibrate(problem, **kwargs)
        dt = time.perf_counter() - t0
    return result, dt, [str(w.message) for w in caught if issubclass(w.category, GraphcalWarning)]


def displace(problem, rng) -> tuple[HandEyeProblem, list[np.ndarray]]:
    """Exactly FRACTION of all marks moved by U(SHIFT_PX) px in a random direction; (problem, moved masks)."""
    counts = [o.num_points for o in problem.observations]
    total = sum(counts)
    chosen = np.zeros(total, dtype=bool)
    chosen[rng.choice(total, int(round(FRACTION * total)), replace=False)] = True
    masks = np.split(chosen, np.cumsum(counts)[:-1])
    obs = []
    for o, m in zip(problem.observations, masks):
        angle = rng.uniform(0.0, 2.0 * math.pi, o.num_points)
        size = rng.uniform(*SHIFT_PX, o.num_points)
        shift = size[:, None] * np.c_[np.cos(angle), np.sin(angle)]
        obs.append(Observation(o.points_cal, o.pixels + np.where(m[:, None], shift, 0.0)))
    return HandEyeProblem(problem.setup, problem.camera, obs, problem.base_H_tool), masks


def flag_masks(result, counts) -> list[np.ndarray]:
    return [np.isin(np.arange(n), p) for n, p in zip(counts, result.outlier_points)]


def fmt(v: float) -> str:
    return f"{v:.3g}"


# ============================================================================================ 1. outliers
def outliers(setup: str, trials: int) -> dict:
    rows = {name: {m: [] for m in METRICS} for name in ("clean",) + tuple(v[0] for v in VARIANTS)}
    flags = {name: {"moved": [], "clean": []} for name in rows}
    times = {name: [] for name in rows}
    sigma_hat = {name: [] for name in rows}
    nees = {name: [] for name in rows}
    warn_hits = {name: 0 for name in rows}
    for trial in range(trials):
        scene = make_scene(setup, num_images=NUM_IMAGES, pixel_noise=SIGMA, seed=1000 + trial)
        rng = np.random.default_rng(np.random.SeedSequence([7, SETUPS.index(setup), trial]))
        dirty, moved = displace(scene.problem, rng)
        counts = [o.num_points for o in scene.problem.observations]
        runs = [("clean", scene.problem, {"pixel_sigma": SIGMA})] + [(n, dirty, kw) for n, kw in VARIANTS]
        for name, problem, kw in runs:
            res, dt, msgs = timed_calibrate(problem, **kw)
            for k, v in errors(res, scene.truth, problem).items():
                rows[name][k].append(v)
            times[name].append(dt)
            sigma_hat[name].append(res.covariance.pixel_sigma)
            nees[name].append(nees_of(res, scene.truth, problem))
            warn_hits[name] += bool(msgs)
            f = np.concatenate(flag_masks(res, counts))
            mv = np.concatenate(moved) if name != "clean" else np.zeros_like(f)
            flags[name]["moved"].append((int(f[mv].sum()), int(mv.sum())))
            flags[name]["clean"].append((int(f[~mv].sum()), int((~mv).sum())))
    return {
        "rows": rows,
        "flags": flags,
        "times": times,
        "sigma_hat": sigma_hat,
        "nees": nees,
        "warn": warn_hits,
        "trials": trials,
    }


def nees_of(result, truth, problem) -> float:
    """NEES of the 12 unknowns against the result's own tangent covariance (plate first)."""
    x_name, z_name = problem.unknown_names
    e = np.r_[tangent_error(result.poses[z_name], truth[z_name]), tangent_error(result.poses[x_name], truth[x_name])]
    return float(e @ np.linalg.solve(result.covariance.tangent, e))


def outlier_tables(results: dict) -> list[str]:
    out = []
    for setup, r in results.items():
        clean_med = {m: float(np.median(r["rows"]["clean"][m])) for m in METRICS}
        out.append(
            f"\n### {setup} camera: errors, medians over {r['trials']} trials ({NUM_IMAGES} images, 10 % of "
            f"the marks displaced by 5-50 px, {SIGMA} px noise)\n"
        )
        out.append(
            "| data, estimator | X rot deg | X trans mm | Z rot deg | Z trans mm | worst ratio to clean (of medians) "
            "| worst median per-trial ratio | within 2x | median time ms | time / plain | covariance sigma px "
            "| mean NEES (SE) | trials with a warning |"
        )
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        t_plain = float(np.median(r["times"]["plain"]))
        for name in r["rows"]:
            med = {m: float(np.median(r["rows"][name][m])) for m in METRICS}
            ratio = max(med[m] / clean_med[m] for m in METRICS)
            per_trial = max(
                float(np.median(np.array(r["rows"][name][m]) / np.array(r["rows"]["clean"][m]))) for m in METRICS
            )
            label = "clean, plain" if name == "clean" else f"dirty, {name}"
            ok = "-" if name == "clean" else ("yes" if ratio <= 2.0 else "**no**")
            t = float(np.median(r["times"][name]))
            out.append(
                f"| {label} | "
                + " | ".join(fmt(med[m]) for m in METRICS)
                + f" | {ratio:.2f} | {per_trial:.2f} | {ok} | "
                f"{1e3 * t:.0f} | {t / t_plain:.2f} | {np.median(r['sigma_hat'][name]):.3g} | "
                f"{np.mean(r['nees'][name]):.3g} "
                f"({np.std(r['nees'][name], ddof=1) / math.sqrt(len(r['nees'][name])):.2g}) | {r['warn'][name]} |"
            )
        out.append(
            f"\n{setup} camera: marks flagged (``Result.outlier_points``), pooled over the trials; worst trial "
            "in brackets\n"
        )
        out.append(
            "| data, estimator | displaced marks flagged (target >= 95 %) | clean marks flagged (target <= 2 %) |"
        )
        out.append("|---|---|---|")
        for name, f in r["flags"].items():
            label = "clean, plain" if name == "clean" else f"dirty, {name}"
            mv_hit, mv_all = (sum(a for a, _ in f["moved"]), sum(b for _, b in f["moved"]))
            cl_hit, cl_all = (sum(a for a, _ in f["clean"]), sum(b for _, b in f["clean"]))
            worst_mv = min((a / b for a, b in f["moved"] if b), default=float("nan"))
            worst_cl = max(a / b for a, b in f["clean"])
            mv_txt = "-" if mv_all == 0 else f"{100 * mv_hit / mv_all:.1f} % ({100 * worst_mv:.1f} %)"
            out.append(f"| {label} | {mv_txt} | {100 * cl_hit / cl_all:.2f} % ({100 * worst_cl:.2f} %) |")
    return out


# ============================================================================================ 2. swapped pose
def swapped(setups, seeds: int) -> list[str]:
    out = [
        "\n### A robot pose swapped between images 3 and 7 (12 images, 0.2 px)\n",
        "| setup | seeds | flagged {3, 7} exactly, plain | flagged {3, 7} exactly, huber | dropped (3, 7) exactly "
        "| median flagged RMS px | X rot deg after drop | X trans mm after drop | Z rot deg after drop "
        "| Z trans mm after drop | same, correct poses, all 12 images (X rot, X trans, Z rot, Z trans) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    notes = []
    for setup in setups:
        plain_ok = huber_ok = drop_ok = 0
        rms, after, ref = [], {m: [] for m in METRICS}, {m: [] for m in METRICS}
        examples = []
        for seed in range(seeds):
            scene = make_scene(setup, num_images=12, pixel_noise=SIGMA, seed=2000 + seed)
            robot = scene.problem.base_H_tool.copy()
            robot[[3, 7]] = robot[[7, 3]]
            problem = HandEyeProblem(setup, scene.problem.camera, scene.problem.observations, robot)
            plain, _, _ = timed_calibrate(problem)
            huber, _, _ = timed_calibrate(problem, robust="huber")
            dropped, _, msgs = timed_calibrate(problem, robust="huber", drop_outlier_images=True)
            good, _, _ = timed_calibrate(scene.problem)
            plain_ok += {f.image for f in plain.outlier_images} == {3, 7}
            huber_ok += {f.image for f in huber.outlier_images} == {3, 7}
            drop_ok += dropped.dropped_images == (3, 7)
            rms += [f.rms_px for f in huber.outlier_images]
            for k, v in errors(dropped, scene.truth, problem).items():
                after[k].append(v)
            for k, v in errors(good, scene.truth, scene.problem).items():
                ref[k].append(v)
            if seed == 0:
                examples = [m for m in msgs if "Dropped" in m]
        med = {m: float(np.median(after[m])) for m in METRICS}
        rmed = ", ".join(fmt(float(np.median(ref[m]))) for m in METRICS)
        out.append(
            f"| {setup} | {seeds} | {plain_ok}/{seeds} | {huber_ok}/{seeds} | {drop_ok}/{seeds} | "
            f"{np.median(rms) if rms else float('nan'):.3g} | "
            + " | ".join(fmt(med[m]) for m in METRICS)
            + f" | {rmed} |"
        )
        if examples:
            notes.append(f'- {setup} camera, seed 0: "{examples[0]}"')
    return out + ["\nThe drop message:\n"] + notes


# ============================================================================================ 3./4. SCARA
def _rz(deg):
    return rotation_about_axis([0.0, 0.0, 1.0], math.radians(deg))


def _rx(deg):
    return rotation_about_axis([1.0, 0.0, 0.0], math.radians(deg))


def _transform(r, t):
    h = np.eye(4)
    h[:3, :3] = r
    h[:3, 3] = t
    return h


def scara_scene(setup: str, rotate: bool = True, seed: int = 1):
    """The SCARA scene of tests/test_quality.py (rebuilt here so that the bench does not import the tests)."""
    if setup == "moving":
        truth = {
            "cam_H_tool": invert(_transform(_rz(10.0), [0.005, -0.004, 0.10])),
            "base_H_cal": _transform(_rz(30.0) @ _rx(180.0), [0.55, 0.10, 0.0]),
        }
        poses = scara_robot_poses(15, seed=seed, centre=(0.55, 0.10, 0.45), spread=0.02, rotate=rotate)
    else:
        truth = {
            "cam_H_base": invert(_transform(_rz(5.0) @ _rx(180.0), [0.55, 0.10, 0.80])),
            "tool_H_cal": _transform(_rz(20.0), [0.004, -0.006, 0.05]),
        }
        poses = scara_robot_poses(15, seed=seed, centre=(0.55, 0.10, 0.35), spread=0.03, rotate=rotate)
        poses[:, :3, :3] = poses[:, :3, :3] @ _rx(180.0)
    return scene_from_robot_poses(setup, poses, truth, pixel_noise=SIGMA, seed=seed)


def _perturb(h, deg, mm, rng):
    w = rng.normal(size=3)
    w *= math.radians(deg) / np.linalg.norm(w)
    v = rng.normal(size=3)
    v *= mm / 1e3 / np.linalg.norm(v)
    out = h.copy()
    out[:3, :3] = h[:3, :3] @ rotation_about_axis(w / np.linalg.norm(w), np.linalg.norm(w))
    out[:3, 3] = h[:3, 3] + v
    return out


def scara(setups, seeds: int) -> list[str]:
    out = [
        "\n### SCARA-like motion (15 poses, all rotations about base z, 0.2 px)\n",
        "The camera pose absorbs the held offset along the axis: the rest is compared as rotations, the plate's "
        "x, y and the camera origin's x, y in the frame of the axis (tool frame for a moving camera, base frame "
        "for a stationary one); `along axis` = the plate's and the camera origin's z errors (the held direction).\n",
        "| setup | start | seeds | warning names baseTz | held value = start value | input check says SCARA "
        "| X rot deg | Z rot deg | plate x,y mm | camera x,y mm | along axis: plate z, camera z mm | std of held "
        "param |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    message = ""
    for setup in setups:
        for start_kind in ("closed form", "3 deg / 10 mm off, true tz"):
            named = held_ok = check_ok = 0
            vals = {k: [] for k in ("xrot", "zrot", "zxy", "xxy", "zz", "xz", "sd")}
            for seed in range(seeds):
                scene = scara_scene(setup, seed=1 + seed)
                x_name, z_name = scene.problem.unknown_names
                if start_kind == "closed form":
                    start = None
                else:
                    start = {
                        x_name: _perturb(scene.truth[x_name], 3.0, 10.0, np.random.default_rng(2 + seed)),
                        z_name: _perturb(scene.truth[z_name], 3.0, 10.0, np.random.default_rng(300 + seed)),
                    }
                    start[z_name][2, 3] = scene.truth[z_name][2, 3]
                res, _, msgs = timed_calibrate(scene.problem, start=start)
                named += any("baseTz" in m for m in msgs)
                held_ok += res.poses[z_name][2, 3] == res.start[z_name][2, 3]
                check_ok += any(d.code == "input-robot-maybe-scara" for d in check_problem(scene.problem))
                if not message:
                    message = next((m for m in msgs if "baseTz" in m), "")
                x_inv_est, x_inv_true = invert(res.poses[x_name]), invert(scene.truth[x_name])
                vals["xrot"].append(rotation_deg(scene.truth[x_name][:3, :3], res.poses[x_name][:3, :3]))
                vals["zrot"].append(rotation_deg(scene.truth[z_name][:3, :3], res.poses[z_name][:3, :3]))
                dz = res.poses[z_name][:3, 3] - scene.truth[z_name][:3, 3]
                dx = x_inv_est[:3, 3] - x_inv_true[:3, 3]
                vals["zxy"].append(1e3 * np.linalg.norm(dz[:2]))
                vals["xxy"].append(1e3 * np.linalg.norm(dx[:2]))
                vals["zz"].append(1e3 * dz[2])
                vals["xz"].append(1e3 * dx[2])
                vals["sd"].append(res.covariance.standard_deviations[2])
            med = {k: float(np.median(v)) for k, v in vals.items()}
            out.append(
                f"| {setup} | {start_kind} | {seeds} | {named}/{seeds} | {held_ok}/{seeds} | {check_ok}/{seeds} | "
                f"{fmt(med['xrot'])} | {fmt(med['zrot'])} | {fmt(med['zxy'])} | {fmt(med['xxy'])} | "
                f"{fmt(med['zz'])}, {fmt(med['xz'])} | {max(vals['sd']):g} |"
            )
    out.append(f'\nThe warning (moving camera, seed 1): "{message}"')
    return out


def noisy_robot(poses: np.ndarray, rot_deg: float, trans_mm: float, rng) -> np.ndarray:
    """Each reported base_H_tool right-multiplied (tool frame) by a rotation of angle N(0, rot_deg) about a uniform
    random axis and a translation of length N(0, trans_mm) along a uniform random direction."""
    out = []
    for h in poses:
        axis = rng.normal(size=3)
        direction = rng.normal(size=3)
        d = np.eye(4)
        d[:3, :3] = rotation_about_axis(axis / np.linalg.norm(axis), math.radians(rng.normal(0.0, rot_deg)))
        d[:3, 3] = direction / np.linalg.norm(direction) * rng.normal(0.0, trans_mm) / 1e3
        out.append(h @ d)
    return np.array(out)


ROBOT_NOISE = ((0.0, 0.0), (0.01, 0.05), (0.02, 0.1), (0.05, 0.2), (0.1, 0.5))


def scara_with_robot_noise(seeds: int) -> list[str]:
    """The moving-camera SCARA scene with realistic robot-pose noise (the marks stay those of the exact poses)."""
    from graphcal.engine.observability import SINGLE_AXIS_SPREAD_DEG, analyse_motion

    out = [
        "\n### SCARA-like motion with robot-pose noise (moving camera, 15 poses, 0.2 px; not a target of the issue)\n",
        f"Single-axis motion is recognised when all rotation axes agree within {SINGLE_AXIS_SPREAD_DEG} deg "
        "(`observability.SINGLE_AXIS_SPREAD_DEG`); robot noise tilts the axes of small relative rotations by more. "
        "`plate z err / sd` uses the reported standard deviation of baseTz (not held). `unmoved` = the result is "
        "within 1e-12 of the start values (LM made no step).\n",
        "| robot noise (deg, mm) | start | seeds | single-axis recognised | baseTz warning | any calibrate warning "
        "| input check: 'might be a SCARA robot' | median axis spread deg | median abs plate z err mm "
        "| median sd baseTz mm | median abs z err / sd | median X rot deg | median Z rot deg | median RMS px "
        "| max RMS px | unmoved |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for rot_deg, trans_mm in ROBOT_NOISE:
        for start_kind in ("closed form", "truth"):
            rec = {k: [] for k in ("spread", "zerr", "sd", "ratio", "xrot", "zrot", "rms")}
            single = named = anywarn = check = unmoved = 0
            for seed in range(seeds):
                scene = scara_scene("moving", seed=1 + seed)
                rng = np.random.default_rng(np.random.SeedSequence([11, seed, int(rot_deg * 1e4)]))
                robot = noisy_robot(scene.problem.base_H_tool, rot_deg, trans_mm, rng)
                problem = HandEyeProblem("moving", scene.problem.camera, scene.problem.observations, robot)
                motion = analyse_motion(problem.chain_middles)
                res, _, msgs = timed_calibrate(problem, start=None if start_kind == "closed form" else scene.truth)
                single += motion.kind == "single_axis"
                named += any("baseTz" in m for m in msgs)
                anywarn += bool(msgs)
                check += any(d.code == "input-robot-maybe-scara" for d in check_problem(problem))
                unmoved += max(float(np.abs(res.poses[n] - res.start[n]).max()) for n in res.poses) < 1e-12
                zerr = abs(res.poses["base_H_cal"][2, 3] - scene.truth["base_H_cal"][2, 3]) * 1e3
                sd = res.covariance.standard_deviations[2] * 1e3
                rec["spread"].append(motion.axis_spread_deg)
                rec["zerr"].append(zerr)
                rec["sd"].append(sd)
                if sd > 0:
                    rec["ratio"].append(zerr / sd)
                rec["xrot"].append(rotation_deg(scene.truth["cam_H_tool"][:3, :3], res.poses["cam_H_tool"][:3, :3]))
                rec["zrot"].append(rotation_deg(scene.truth["base_H_cal"][:3, :3], res.poses["base_H_cal"][:3, :3]))
                rec["rms"].append(res.rms_pixels)
            med = {k: (float(np.median(v)) if v else float("nan")) for k, v in rec.items()}
            out.append(
                f"| {rot_deg:g}, {trans_mm:g} | {start_kind} | {seeds} | {single}/{seeds} | {named}/{seeds} | "
                f"{anywarn}/{seeds} | {check}/{seeds} | {med['spread']:.2f} | {fmt(med['zerr'])} | {fmt(med['sd'])} | "
                f"{'-' if not rec['ratio'] else fmt(med['ratio'])} | {fmt(med['xrot'])} | {fmt(med['zrot'])} | "
                f"{med['rms']:.3g} | {max(rec['rms']):.3g} | {unmoved}/{seeds} |"
            )
    return out


def pure_translation(setups) -> list[str]:
    out = [
        "\n### Pure translations (15 poses, one tool orientation)\n",
        "| setup | start | DegenerateMotionError | held base tx, ty, tz at truth: X rot deg, X trans mm, Z rot deg, Z "
        "trans mm |",
        "|---|---|---|---|",
    ]
    first = ""
    for setup in setups:
        scene = scara_scene(setup, rotate=False)
        z_name = scene.problem.unknown_names[1]
        for start_kind, start in (("closed form", None), ("truth", scene.truth)):
            try:
                timed_calibrate(scene.problem, start=start)
                raised = "**not raised**"
            except DegenerateMotionError as e:
                raised = "raised"
                first = first or str(e)
            except Exception as e:  # noqa: BLE001  (reported, not hidden)
                raised = f"**{type(e).__name__}**: {e}"
            held = ""
            if start is not None:
                res, _, _ = timed_calibrate(scene.problem, start=start, hold={z_name: ["tx", "ty", "tz"]})
                e = errors(res, scene.truth, scene.problem)
                held = ", ".join(fmt(e[m]) for m in METRICS)
            out.append(f"| {setup} | {start_kind} | {raised} | {held or '-'} |")
    out.append(f'\nThe message (moving camera, closed-form start): "{first}"')
    return out


# ============================================================================================ 5. healthy
def healthy(setups, seeds: int) -> list[str]:
    out = [
        "\n### Healthy data: warnings must not cry wolf (0.2 px)\n",
        "| setup | images | seeds | warnings, plain | warnings, huber | input-check warnings | marks flagged (plain) "
        "| largest correlation seen |",
        "|---|---|---|---|---|---|---|---|",
    ]
    texts = []
    for setup in setups:
        for images in (15, 20):
            w_plain = w_huber = w_check = 0
            flagged = total = 0
            corr = 0.0
            for seed in range(seeds):
                scene = make_scene(setup, num_images=images, pixel_noise=SIGMA, seed=seed)
                res, _, msgs = timed_calibrate(scene.problem)
                rob, _, msgs_r = timed_calibrate(scene.problem, robust="huber")
                chk = [d.message for d in check_problem(scene.problem)]
                w_plain += len(msgs)
                w_huber += len(msgs_r)
                w_check += len(chk)
                texts += msgs + msgs_r + chk
                flagged += sum(len(p) for p in res.outlier_points)
                total += sum(len(r) for r in res.residuals)
                c = res.covariance.correlations.copy()
                np.fill_diagonal(c, 0.0)
                corr = max(corr, float(np.abs(c).max()))
            out.append(
                f"| {setup} | {images} | {seeds} | {w_plain} | {w_huber} | {w_check} | {flagged}/{total} "
                f"({100 * flagged / total:.2f} %) | {corr:.3f} |"
            )
    if texts:
        out.append("\nWarnings that fired on healthy data:\n")
        out += [f"- {t}" for t in sorted(set(texts))]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="5 trials / seeds per case")
    mode.add_argument("--full", action="store_true", help="20 trials / seeds per case (default)")
    ap.add_argument("--trials", type=int, help="override the number of trials / seeds")
    ap.add_argument("--setups", default=",".join(SETUPS))
    ap.add_argument("--src", metavar="DIR", help="import graphcal from DIR (e.g. a `git archive` of a commit)")
    args = ap.parse_args(argv)
    trials = args.trials or (5 if args.quick else 20)
    setups = [s for s in args.setups.split(",") if s]
    t0 = time.perf_counter()
    print("# Robust estimation and diagnosis\n")
    print("\n".join(machine()))
    print(
        f"- command: `.venv/bin/python bench/robust.py {'--quick' if args.quick else '--full'}`"
        + (f" --trials {args.trials}" if args.trials else "")
        + f"; {trials} trials / seeds per case"
    )
    print("\n## 1. Outliers")
    print("\n".join(outlier_tables({s: outliers(s, trials) for s in setups})))
    print("\n## 2. Bad images")
    print("\n".join(swapped(setups, trials)))
    print("\n## 3. Degenerate motion")
    print("\n".join(scara(setups, trials)))
    print("\n".join(pure_translation(setups)))
    if "moving" in setups:
        print("\n".join(scara_with_robot_noise(trials)))
    print("\n## 4. Healthy data")
    print("\n".join(healthy(setups, trials)))
    print(f"\n(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
