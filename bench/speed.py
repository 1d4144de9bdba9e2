"""Speed of graphcal's optimiser against scipy's MINPACK LM with analytic Jacobians (issue 3, "Targets").

    .venv/bin/python bench/speed.py            # default repeats (about 30 s)
    .venv/bin/python bench/speed.py --quick    # what `make bench` runs: fewer repeats (15-30 s)
    .venv/bin/python bench/speed.py --full     # more repeats (about 1.5 minutes)
    .venv/bin/python bench/speed.py --profile  # also split and cProfile graphcal's solve at 1000 x 100
    .venv/bin/python bench/speed.py --variants # also graphcal relative_tolerance=1e-6, scipy x_scale='jac'
    .venv/bin/python bench/speed.py --src DIR  # graphcal from DIR (a `git archive` of a commit; bench/README.md)

For each size (images x points) one synthetic scene (``graphcal.synthetic.make_scene``, default division camera,
0.2 px noise, moving camera) is solved from the same start values (the truth perturbed by 5 deg and 20 mm on X
and on Z, fixed seed) by

* graphcal: ``graphcal.engine.solve`` of the marks (a ``MarksTerm``) with both poses free, ``StopRule()`` and
  ``handle_degeneracy=False`` (the whole optimiser: building the batch and the graph, the LM iterations with their
  per-iteration error measures, and the information matrix at the end; no start values, no degeneracy analysis, no
  report). The solve as ``calibrate`` calls it, with its degeneracy checks (motion analysis + observability test),
  is timed separately in its own column;
* the baseline: ``bench/scipy_baseline.py``, ``scipy.optimize.least_squares(method='lm')`` on the same residuals
  with the analytic Jacobian (its set-up included in its time).

The two are timed interleaved (alternating which goes first) and the median is reported. Both stop rules are
tight enough that both reach the same minimum; the table prints the largest difference between the two
solutions' matrix entries (metres for translations) so that the comparison is honest. Start values (PnP per
image + closed form) and the covariance (inverting the information matrix the solution carries; gtsam.Marginals
on an equivalent graph built from a fresh batch) are timed separately.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib.metadata
import io
import math
import os
import platform
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path

from _machine import cpu_model  # noqa: E402  (bench/ is the script's folder)

_HERE = Path(__file__).resolve().parent


def _argv_value(argv: list[str], name: str) -> str | None:
    for k, a in enumerate(argv):
        if a == name and k + 1 < len(argv):
            return argv[k + 1]
        if a.startswith(name + "="):
            return a.split("=", 1)[1]
    return None


# BLAS threads, set before numpy loads OpenBLAS. Default 1: MINPACK, gtsam's PyPI wheel (no TBB) and the factor
# callbacks run on one thread anyway, and on a loaded machine OpenBLAS's spinning worker threads slowed the
# baseline's large (200000 x 3) @ (3 x 3) products 2-3x at 1000 x 100 (graphcal far less), which would flatter
# graphcal. --blas-threads 0 keeps the library default (or whatever the environment says).
_BLAS_THREADS = _argv_value(sys.argv[1:], "--blas-threads")
if _BLAS_THREADS is None:
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")
elif _BLAS_THREADS != "0":
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[_var] = _BLAS_THREADS

import numpy as np  # noqa: E402

_SRC = Path(_argv_value(sys.argv[1:], "--src") or _HERE.parent).resolve()
sys.path.insert(0, str(_SRC))
sys.path.insert(0, str(_HERE))

import gtsam  # noqa: E402
from scipy_baseline import ChainLeastSquares, jacobian_check, so3_exp  # noqa: E402

from graphcal.engine import X_KEY, Z_KEY, EngineChoice, MarksTerm, PoseUnknown, SolveInput, StopRule, solve  # noqa: E402
from graphcal.engine.chain_batch import ChainBatch, image_factors  # noqa: E402
from graphcal.initialize import closed_form_start, plate_poses_from_marks  # noqa: E402
from graphcal.pose import PoseType, to_pose3  # noqa: E402
from graphcal.synthetic import default_camera, halcon_plate_points, make_scene  # noqa: E402

# (images, plate rows, plate cols)
SIZES = ((20, 7, 7), (200, 7, 7), (1000, 10, 10))
SPACING = 0.0125
PIXEL_NOISE = 0.2
SCENE_SEED = 3
START_SEED = 12345
START_DEG, START_MM = 5.0, 20.0

# Stop rules: each solver's own defaults, which both reach the same minimum (to ~1e-10 or better, printed as
# "solution diff"). graphcal: StopRule() as it is in the graphcal being measured (its relative_tolerance is
# printed; 1e-10 up to aa480de, 1e-12 from a503850 on). scipy: least_squares' default ftol = xtol = gtol = 1e-8,
# with x_scale = 1.0 (MINPACK's diag = 1). Not
# scipy >= 1.16's default x_scale = 'jac': MINPACK's first trust radius is factor * |diag * x0|, or factor when
# x0 = 0 as here (the parameters are offsets from the start), so with column-norm scaling (~1e5 here) the first
# steps are tiny and it needs 10-13 Jacobians instead of 4-5 (2x slower). The baseline gets the faster setting.
GRAPHCAL_STOP = StopRule()
SCIPY_TOL = 1e-8
SCIPY_X_SCALE = 1.0

# Repeats per size (images -> repeats) for each mode: interleaved solves, and the solve with its degeneracy
# checks (from b6655ad to before 9e75bed their motion analysis was quadratic in the images: ~15 s at 1000).
REPEATS = {
    "quick": {20: 21, 200: 9, 1000: 7},
    "default": {20: 41, 200: 15, 1000: 7},
    "full": {20: 201, 200: 51, 1000: 21},
}
CHECK_REPEATS = {
    "quick": {20: 3, 200: 1, 1000: 1},
    "default": {20: 7, 200: 3, 1000: 1},
    "full": {20: 21, 200: 5, 1000: 3},
}


# --------------------------------------------------------------------------------------------------- set-up
def machine() -> dict:
    cpu = cpu_model()
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:
        nproc = os.cpu_count()

    def ver(name: str) -> str:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return "?"

    def git(*cmd: str) -> str:
        try:
            return subprocess.run(
                ["git", "-C", str(_HERE.parent), *cmd], capture_output=True, text=True, timeout=10
            ).stdout.rstrip("\n")
        except (OSError, subprocess.SubprocessError):
            return ""

    import graphcal

    where = Path(graphcal.__file__).resolve().parent
    if where.parent == _HERE.parent:
        dirty = git("status", "--porcelain", "--", "graphcal").splitlines()
        commit = git("rev-parse", "--short", "HEAD").strip() or "?"
        source = f"this checkout at commit {commit}" + (
            f", with uncommitted changes in {', '.join(line[3:].strip() for line in dirty)}"
            if dirty
            else ", graphcal/ clean"
        )
    else:
        stamp = where.parent / "COMMIT"  # written by hand next to a `git archive` (see bench/README.md)
        source = f"{where} (--src)" + (f", commit {stamp.read_text().strip()}" if stamp.is_file() else "")
    threads = {
        k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS") if k in os.environ
    }
    return {
        "nproc": nproc,
        "cpu": cpu,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "gtsam": ver("gtsam"),
        "scipy": ver("scipy"),
        "opencv": ver("opencv-python-headless"),
        "platform": platform.platform(),
        "threads": threads or "BLAS library default",
        "source": source,
    }


def _load() -> str:
    out = "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())
    try:
        out += ", CPU pressure " + Path("/proc/pressure/cpu").read_text().splitlines()[0]
    except (OSError, IndexError):
        pass
    return out


def perturb(h: np.ndarray, rng) -> np.ndarray:
    """``h`` moved by a rotation of exactly START_DEG about a random axis and START_MM in a random direction."""
    w = rng.normal(size=3)
    w *= math.radians(START_DEG) / np.linalg.norm(w)
    v = rng.normal(size=3)
    v *= START_MM / 1000.0 / np.linalg.norm(v)
    out = h.copy()
    out[:3, :3] = h[:3, :3] @ so3_exp(w)
    out[:3, 3] = h[:3, 3] + v
    return out


class Case:
    """One size: the scene, the solver inputs and the common start values."""

    def __init__(self, images: int, rows: int, cols: int):
        self.images, self.points_per_image = images, rows * cols
        self.label = f"{images} x {rows * cols}"
        self.camera = default_camera()
        self.scene = make_scene(
            "moving",
            camera=self.camera,
            num_images=images,
            points_cal=halcon_plate_points(rows, cols, SPACING),
            pixel_noise=PIXEL_NOISE,
            seed=SCENE_SEED,
        )
        problem = self.scene.problem
        self.middles = problem.chain_middles
        self.points = [o.points_cal for o in problem.observations]
        self.pixels = [o.pixels for o in problem.observations]
        rng = np.random.default_rng(START_SEED)
        self.x0 = perturb(self.scene.truth["cam_H_tool"], rng)
        self.z0 = perturb(self.scene.truth["base_H_cal"], rng)
        self.pose_type = PoseType.from_code(0)

    def graphcal(self, checks: bool = False, stop: StopRule = GRAPHCAL_STOP):
        """The engine's solve of the marks; ``checks=False`` skips its degeneracy analysis (not the optimiser's)."""
        x = PoseUnknown("cam_H_tool", self.x0, self.pose_type)
        z = PoseUnknown("base_H_cal", self.z0, self.pose_type)
        marks = MarksTerm(self.camera, self.middles, self.points, self.pixels)
        return solve(SolveInput((x, z), [marks], stop, EngineChoice(handle_degeneracy=checks)))

    def graphcal_with_checks(self):
        return self.graphcal(checks=True)

    def batch_alone(self):
        """The floor under graphcal's time: the batch built and evaluated with Jacobians at 5 points (graphcal's
        solve evaluates 5: the start and 4 iterates), without optimiser, graph, histories or solution."""
        x = PoseUnknown("cam_H_tool", self.x0, self.pose_type)
        z = PoseUnknown("base_H_cal", self.z0, self.pose_type)
        batch = ChainBatch(self.camera, self.middles, self.points, self.pixels, x, z)
        xv, zv = x.initial_value(), z.initial_value()
        for k in range(5):
            batch.ensure(xv.retract(np.full(6, 1e-6 * k)), zv, jacobians=True)
        return batch

    def baseline_problem(self) -> ChainLeastSquares:
        return ChainLeastSquares(self.camera, self.middles, self.points, self.pixels, self.x0, self.z0)

    def scipy(self):
        return self.baseline_problem().solve(ftol=SCIPY_TOL, xtol=SCIPY_TOL, gtol=SCIPY_TOL, x_scale=SCIPY_X_SCALE)

    def start_values(self):
        plates = plate_poses_from_marks(self.camera, self.points, self.pixels)
        return closed_form_start(self.middles, plates)

    def marginals(self, solution) -> np.ndarray:
        """Joint covariance of (X, Z) from gtsam.Marginals on a freshly built, equivalent graph."""
        x = PoseUnknown("cam_H_tool", solution.x_matrix, self.pose_type)
        z = PoseUnknown("base_H_cal", solution.z_matrix, self.pose_type)
        batch = ChainBatch(self.camera, self.middles, self.points, self.pixels, x, z)
        graph = gtsam.NonlinearFactorGraph()
        for f in image_factors(batch, X_KEY, Z_KEY):
            graph.add(f)
        values = gtsam.Values()
        values.insert(X_KEY, to_pose3(solution.x_matrix))
        values.insert(Z_KEY, to_pose3(solution.z_matrix))
        return gtsam.Marginals(graph, values).jointMarginalCovariance([X_KEY, Z_KEY]).fullMatrix()


def variant_solvers(case: Case) -> dict:
    """--variants: settings NOT used in the table, timed in the same interleaved loop for comparison."""

    def graphcal_loose():
        return case.graphcal(stop=StopRule("converge", 100, relative_tolerance=1e-6))

    def scipy_jac_scale():
        return case.baseline_problem().solve(ftol=SCIPY_TOL, xtol=SCIPY_TOL, gtol=SCIPY_TOL, x_scale="jac")

    return {"graphcal relative_tolerance=1e-6": graphcal_loose, "scipy x_scale='jac'": scipy_jac_scale}


def timed(fn, *args):
    # No gc.collect() here: it would evict the caches before every call; Python's own collections during a call
    # are part of that call's cost.
    t0 = time.perf_counter()
    out = fn(*args)
    return time.perf_counter() - t0, out


# --------------------------------------------------------------------------------------------------- run
def run_case(case: Case, repeats: int, check_repeats: int, log, variants: bool = False) -> dict:
    # Warm-up (not timed): first calls pay for lazy imports and allocator growth.
    fns = {"g": case.graphcal, "s": case.scipy, "b": case.batch_alone}
    if variants:
        fns.update(variant_solvers(case))
    outs = {k: fn() for k, fn in fns.items()}
    times: dict = {k: [] for k in fns}
    names = list(fns)
    for r in range(repeats):
        for name in names if r % 2 == 0 else names[::-1]:
            dt, outs[name] = timed(fns[name])
            times[name].append(dt)
    g, s = outs["g"], outs["s"]
    t_g, t_s = times["g"], times["s"]
    for name in names[3:]:
        o = outs[name]
        d = max(np.max(np.abs(o.x_matrix - s.x_matrix)), np.max(np.abs(o.z_matrix - s.z_matrix)))
        it = getattr(o, "iterations", None)
        it = it if it is not None else f"{o.njev}/{o.nfev}"
        log(
            f"  {case.label}: variant {name}: {1e3 * statistics.median(times[name]):.1f} ms, iterations {it}, "
            f"max |H - H_scipy| = {d:.1e} (graphcal {1e3 * statistics.median(t_g):.1f} ms, scipy "
            f"{1e3 * statistics.median(t_s):.1f} ms)"
        )
    diff = max(np.max(np.abs(g.x_matrix - s.x_matrix)), np.max(np.abs(g.z_matrix - s.z_matrix)))
    cost_g = _cost_at(case, g.x_matrix, g.z_matrix)
    cost_s = _cost_at(case, s.x_matrix, s.z_matrix)
    # The solve as calibrate calls it (with its degeneracy checks): fewer repeats.
    t_checks = []
    for _ in range(check_repeats):
        dt, g_checked = timed(case.graphcal_with_checks)
        t_checks.append(dt)
    same = max(np.max(np.abs(g_checked.x_matrix - g.x_matrix)), np.max(np.abs(g_checked.z_matrix - g.z_matrix)))
    log(
        f"  {case.label}: solve with its default degeneracy checks {1e3 * statistics.median(t_checks):.1f} ms "
        f"({len(t_checks)} run(s)); same solution as without them to {same:.1e}"
    )
    # Start values: PnP + closed form.
    t_start = []
    for _ in range(max(1, min(repeats, 5))):
        dt, _ = timed(case.start_values)
        t_start.append(dt)
    # Covariance: the information matrix's inverse, and gtsam.Marginals on an equivalent graph.
    t_inv, t_marg = [], []
    for _ in range(5):  # 12 x 12: per call, mean of 200 calls
        dt, _ = timed(lambda: [np.linalg.inv(g.information) for _ in range(200)])
        t_inv.append(dt / 200)
    cov = np.linalg.inv(g.information)
    for _ in range(max(1, min(repeats, 5))):
        dt, cov_m = timed(case.marginals, g)
        t_marg.append(dt)
    cov_diff = float(np.max(np.abs(cov - cov_m)) / np.max(np.abs(cov)))
    out = {
        "label": case.label,
        "repeats": repeats,
        "it_g": g.iterations,
        "it_s": f"{s.njev}/{s.nfev}",
        "ms_g": 1e3 * statistics.median(t_g),
        "ms_s": 1e3 * statistics.median(t_s),
        "ms_g_min": 1e3 * min(t_g),
        "ms_s_min": 1e3 * min(t_s),
        "ms_batch": 1e3 * statistics.median(times["b"]),
        "ms_checks": 1e3 * statistics.median(t_checks) if t_checks else float("nan"),
        "ms_start": 1e3 * statistics.median(t_start),
        "ms_inv": 1e3 * statistics.median(t_inv),
        "ms_marg": 1e3 * statistics.median(t_marg),
        "diff": float(diff),
        "cost_g": cost_g,
        "cost_s": cost_s,
        "cov_diff": cov_diff,
    }
    out["ratio"] = out["ms_s"] / out["ms_g"]
    out["ratio_pairs"] = statistics.median(a / b for a, b in zip(t_s, t_g))
    log(
        f"  {case.label}: graphcal {out['ms_g']:.1f} ms (min {out['ms_g_min']:.1f}, {g.iterations} it, "
        f"{g.stop_reason}); "
        f"scipy {out['ms_s']:.1f} ms (min {out['ms_s_min']:.1f}, njev/nfev {out['it_s']}, status {s.status}: "
        f"{s.message}); "
        f"ratio of medians {out['ratio']:.2f}, median of per-repeat ratios {out['ratio_pairs']:.2f}; "
        f"batch alone (built + 5 evaluations with Jacobians) {out['ms_batch']:.2f} ms, scipy / that "
        f"{out['ms_s'] / out['ms_batch']:.2f}; "
        f"cost graphcal {cost_g:.12g} scipy {cost_s:.12g}; max |H_g - H_s| = {diff:.2e}; "
        f"cov: inv(info) vs Marginals rel diff {cov_diff:.1e}"
    )
    return out


def _cost_at(case: Case, x: np.ndarray, z: np.ndarray) -> float:
    """Sum of squared residuals at (X, Z), evaluated by the baseline's residual function (one referee for both)."""
    prob = ChainLeastSquares(case.camera, case.middles, case.points, case.pixels, x, z)
    r = prob.residuals(np.zeros(12))
    return float(r @ r)


def check_baseline_jacobian(log) -> float:
    case = Case(20, 7, 7)
    prob = case.baseline_problem()
    theta = np.random.default_rng(7).normal(scale=0.05, size=12)  # away from 0: exercises Jr(w) != I
    err = jacobian_check(prob, theta)
    log(f"baseline Jacobian vs central differences (20 x 49, theta != 0): max relative error {err:.1e} (per column)")
    return err


def breakdown(case: Case, runs: int = 3) -> dict:
    """Wall-clock split of the engine's solve by instrumenting graphcal's functions in this process (files untouched).

    Returns ms per solve (mean over ``runs``) and counts per solve. Instrumentation adds ~1 us per factor call.
    """
    import graphcal.engine.chain_batch as gfactors
    import graphcal.engine.solve as gsolve

    acc: dict = {}
    inside = [False]

    def add(key, dt, n=1):
        t, c = acc.get(key, (0.0, 0))
        acc[key] = (t + dt, c + n)

    saved = {
        (gfactors.ChainBatch, "_evaluate"): gfactors.ChainBatch._evaluate,
        (gfactors, "_error_function"): gfactors._error_function,
        (gsolve, "_make_optimizer"): gsolve._make_optimizer,
    }
    # Plain timers: (owner, attribute, label); skipped when the solver no longer has that attribute.
    info_label = "information matrix + Newton decrement (incl. its batch evaluation)"
    plain = [
        (gfactors.ChainBatch, "__init__", "ChainBatch construction"),
        (gfactors.ChainBatch, "line_of_sight_distances", "line-of-sight distances (measure, per iteration)"),
        (gsolve, "_information_and_decrement", info_label),
        (MarksTerm, "factors", "graph factors construction"),
        (MarksTerm, "check_start", "start check (incl. its batch evaluation)"),
        (gsolve.BatchOptimizer, "iterate", "batch LM iterate() (incl. batch evaluations)"),
        (MarksTerm, "normal_equations", "normal equations (incl. batch evaluations)"),
        (gsolve, "hold_unobservable", "hold_unobservable (motion analysis)"),
        (gsolve, "check_observable", "check_observable"),
    ]
    plain = [(o, n, label) for o, n, label in plain if o is not None and hasattr(o, n)]
    for o, n, _ in plain:
        saved[(o, n)] = getattr(o, n)

    def timer(key, fn):
        def wrapped(*a, **k):
            t0 = time.perf_counter()
            out = fn(*a, **k)
            add(key, time.perf_counter() - t0)
            return out

        return wrapped

    def evaluate(self, xv, zv, jacobians):
        t0 = time.perf_counter()
        saved[(gfactors.ChainBatch, "_evaluate")](self, xv, zv, jacobians)
        where = "in factor callbacks" if inside[0] else "outside callbacks (start check, measure, information, ...)"
        add(f"batch evaluation {'with' if jacobians else 'without'} Jacobians, {where}", time.perf_counter() - t0)

    def error_function(batch, i, x_key, z_key):
        fn = saved[(gfactors, "_error_function")](batch, i, x_key, z_key)

        def error(this, values, jacobians):
            inside[0] = True
            t0 = time.perf_counter()
            try:
                return fn(this, values, jacobians)
            finally:
                add(
                    "factor callbacks " + ("(linearize)" if jacobians is not None else "(error)"),
                    time.perf_counter() - t0,
                )
                inside[0] = False

        return error

    class Optimizer:
        def __init__(self, opt):
            self.opt = opt

        def iterate(self):
            t0 = time.perf_counter()
            self.opt.iterate()
            add("gtsam iterate() (incl. callbacks)", time.perf_counter() - t0)

        def __getattr__(self, name):
            return getattr(self.opt, name)

    def make_optimizer(*a, **k):
        t0 = time.perf_counter()
        out = Optimizer(saved[(gsolve, "_make_optimizer")](*a, **k))
        add("optimizer construction (incl. its first error pass)", time.perf_counter() - t0)
        return out

    try:
        gfactors.ChainBatch._evaluate = evaluate
        gfactors._error_function = error_function
        gsolve._make_optimizer = make_optimizer
        for o, n, label in plain:
            setattr(o, n, timer(label, saved[(o, n)]))
        case.graphcal()
        acc.clear()
        t0 = time.perf_counter()
        for _ in range(runs):
            case.graphcal()
        acc["solve total (instrumented)"] = (time.perf_counter() - t0, runs)
    finally:
        for (owner, name), fn in saved.items():
            setattr(owner, name, fn)
    return {k: (1e3 * t / runs, c / runs) for k, (t, c) in acc.items()}


def profile_solve(log, top: int = 25) -> None:
    case = Case(1000, 10, 10)
    case.graphcal()  # warm-up
    dts = [timed(case.graphcal)[0] for _ in range(3)]
    log(
        f"\nProfile of the engine's solve at {case.label}: unprofiled wall time {1e3 * statistics.median(dts):.0f} ms "
        "(median of 3)"
    )
    parts = breakdown(case)
    log("Wall-clock split (instrumented, ms per solve; calls per solve):")
    for k, (ms, n) in sorted(parts.items(), key=lambda kv: -kv[1][0]):
        log(f"  {ms:8.1f} ms  {n:8.0f} x  {k}")
    prof = cProfile.Profile()
    prof.enable()
    case.graphcal()
    prof.disable()
    log("cProfile of one solve (cProfile's per-call overhead inflates the many small callbacks):")
    for key in ("tottime", "cumulative"):
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).strip_dirs().sort_stats(key).print_stats(top)
        log(buf.getvalue())


def table(rows: list[dict]) -> str:
    head = (
        "| size (images x points) | iterations graphcal | scipy njev/nfev | graphcal ms | scipy ms | ratio "
        "scipy/graphcal "
        "| batch alone ms (scipy / that) | solve_chain incl. degeneracy checks ms | start values ms "
        "| covariance ms: inv(info) / Marginals | solution diff |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        checks = "n/a" if math.isnan(r["ms_checks"]) else f"{r['ms_checks']:.1f}"
        lines.append(
            f"| {r['label']} | {r['it_g']} | {r['it_s']} | {r['ms_g']:.1f} | {r['ms_s']:.1f} | {r['ratio']:.2f}x "
            f"| {r['ms_batch']:.2f} ({r['ms_s'] / r['ms_batch']:.1f}x) | {checks} | {r['ms_start']:.1f} "
            f"| {r['ms_inv']:.3f} / {r['ms_marg']:.1f} | {r['diff']:.1e} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="fewer repeats (make bench)")
    mode.add_argument("--full", action="store_true", help="more repeats")
    ap.add_argument("--profile", action="store_true", help="cProfile graphcal's solve at 1000 x 100")
    ap.add_argument("--no-check", action="store_true", help="skip the finite-difference check of the baseline")
    ap.add_argument(
        "--variants",
        action="store_true",
        help="also time graphcal with relative_tolerance=1e-6 and scipy with x_scale='jac' (not in the table)",
    )
    ap.add_argument("--src", metavar="DIR", help="import graphcal from DIR (e.g. a `git archive` of a commit)")
    ap.add_argument("--blas-threads", metavar="N", help="BLAS threads (default 1; 0: leave the library default)")
    args = ap.parse_args(argv)
    mode_name = "quick" if args.quick else ("full" if args.full else "default")
    repeats = REPEATS[mode_name]

    def log(msg: str) -> None:
        print(msg, flush=True)

    t_all = time.perf_counter()
    info = machine()
    log("graphcal speed benchmark (issue 3), mode: " + mode_name)
    log(
        f"machine: nproc {info['nproc']}, CPU {info['cpu']}, {info['platform']}; Python {info['python']}, "
        f"numpy {info['numpy']}, gtsam {info['gtsam']}, scipy {info['scipy']}, opencv {info['opencv']}; "
        f"threads: {info['threads']}"
    )
    log(f"graphcal source: {info['source']}")
    log(f"load before: {_load()}")
    log(
        f"scene: make_scene('moving', default division camera, {PIXEL_NOISE} px noise, seed {SCENE_SEED}); start: "
        f"truth perturbed by {START_DEG:g} deg / {START_MM:g} mm on X and Z (seed {START_SEED}); stop: graphcal "
        f"StopRule() ({GRAPHCAL_STOP.mode!r}, max {GRAPHCAL_STOP.max_iterations} iterations, relative_tolerance "
        f"{GRAPHCAL_STOP.relative_tolerance:g}), scipy ftol = xtol = gtol = {SCIPY_TOL:g}, x_scale={SCIPY_X_SCALE!r}"
    )
    if not args.no_check:
        check_baseline_jacobian(log)
    rows = []
    for images, r, c in SIZES:
        n = repeats[images]
        log(f"{images} x {r * c}: building the scene, then {n} interleaved repeat(s) ...")
        rows.append(run_case(Case(images, r, c), n, CHECK_REPEATS[mode_name][images], log, args.variants))
    log("")
    log(table(rows))
    log("")
    log(
        "ratio = scipy ms / graphcal ms (median of interleaved repeats: "
        + ", ".join(f"{row['label']}: {row['repeats']}" for row in rows)
        + "); solution diff = max |entry of X or Z, graphcal - scipy| (translations in metres)."
    )
    slow = [row["label"] for row in rows if row["ratio"] < 3.0]
    log("goal (graphcal >= 3x faster at every size): " + ("met" if not slow else "NOT met at " + ", ".join(slow)))
    log(f"load after: {_load()} (other processes on the machine distort the timings)")
    if args.profile:
        profile_solve(log)
    log(f"total benchmark time {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
