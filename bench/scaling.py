"""Scaling with the image count (issue 4, item 3): graphcal against the scipy baseline and OpenCV, 20 to 2000 images.

    .venv/bin/python bench/scaling.py --quick          # 20, 50, 100, 200 images (under a minute)
    .venv/bin/python bench/scaling.py                  # = --full: 20 ... 2000 images (a few minutes)
    .venv/bin/python bench/scaling.py --append-docs    # also append "Scaling (issue 4)" to docs/benchmarks.md
    .venv/bin/python bench/scaling.py --from-json F    # re-render table / plot from a saved run (--json F saves one)

Scenes and start values are those of bench/speed.py (``speed.Case``: ``make_scene('moving')``, default division
camera, 0.2 px noise, scene seed 3; start = truth perturbed by 5 deg / 20 mm on X and Z, seed 12345), on the 7 x 7
and the 10 x 10 HALCON plate at 12.5 mm. Per size (images x points):

* graphcal optimiser: the engine's solve of the marks with ``handle_degeneracy=False`` (``Case.graphcal``);
* graphcal start values: ``plate_poses_from_marks`` (PnP per image, IPPE + LM refinement on undistorted marks) +
  ``closed_form_start`` (``Case.start_values``);
* scipy baseline: bench/scipy_baseline.py, MINPACK LM with analytic Jacobians (``Case.scipy``);
* OpenCV: ``cv2.solvePnP`` (ITERATIVE) per image on the undistorted marks (ideal pinhole coordinates from the
  division camera's lines of sight, computed outside the timing), timed on its own; then ``cv2.calibrateHandEye``
  (TSAI, PARK, HORAUD, ANDREFF, DANIILIDIS) and ``cv2.calibrateRobotWorldHandEye`` (SHAH, LI) on those plate
  poses, each timed on the OpenCV call only (the plate pose of calibrateHandEye's methods, a chordal mean, is not
  timed). calibrateHandEye's methods use every pair of motions (O(n^2)); above 1000 images one is run only when
  its time at the previous size times (n / n_prev)^2 predicts less than 30 s, otherwise it is reported as capped.

Timing: one run per size, median of 3 for sizes <= 200 (after one untimed warm-up there). One thread for BLAS
(speed.py's default) and for OpenCV (cv2.setNumThreads(1)).

Peak memory, two measures, in MB:
* ``tm``: tracemalloc's peak of Python-heap allocations during the call, numpy arrays included (numpy reports its
  buffers to tracemalloc); NOT gtsam's C++ allocations (graph, linear system, Values) nor OpenCV's internal ones;
* ``rss``: peak resident set size during the call minus the resident size before it (VmHWM after resetting it
  through /proc/self/clear_refs, minus VmRSS, after glibc's malloc_trim(0)): everything, C++ included, but memory
  the allocators still hold from earlier calls (Python's arenas, untrimmable heap) is reused unseen: a lower bound.
For graphcal, scipy and the start values they come from a separate, untimed run (tracemalloc slows Python); for
OpenCV from the timed call itself (tracemalloc does not see inside OpenCV's C++ and costs it nothing).

The exponent b of time ~ a * n^b is a least-squares line fit of log(time) on log(images) over 200, 500, 1000 and
2000 images. Target (issue 4): b <= 1.1 for graphcal.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
import tracemalloc
from pathlib import Path

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))

import cv2  # noqa: E402
import numpy as np  # noqa: E402
import speed  # noqa: E402  (first: sets the BLAS thread variables before numpy loads, and graphcal's path)
from speed import Case, _load, machine  # noqa: E402

cv2.setNumThreads(1)

FULL_SIZES = (20, 50, 100, 200, 500, 1000, 2000)
QUICK_SIZES = (20, 50, 100, 200)
PLATES = ((7, 7), (10, 10))  # 49 and 100 points, 12.5 mm (speed.SPACING)
FIT_RANGE = (200, 2000)
TARGET_EXPONENT = 1.1
MEDIAN_UP_TO = 200  # sizes <= this: median of 3 timed runs
QUADRATIC_CAP_S = 30.0
HAND_EYE = {
    "TSAI": cv2.CALIB_HAND_EYE_TSAI,
    "PARK": cv2.CALIB_HAND_EYE_PARK,
    "HORAUD": cv2.CALIB_HAND_EYE_HORAUD,
    "ANDREFF": cv2.CALIB_HAND_EYE_ANDREFF,
    "DANIILIDIS": cv2.CALIB_HAND_EYE_DANIILIDIS,
}
ROBOT_WORLD = {"SHAH": cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH, "LI": cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI}
CV_METHODS = tuple(HAND_EYE) + tuple(ROBOT_WORLD)
METHODS = ("graphcal", "start", "scipy", "solvePnP") + CV_METHODS
LABELS = {
    "graphcal": "graphcal optimiser",
    "start": "graphcal start values",
    "scipy": "scipy baseline",
    "solvePnP": "OpenCV solvePnP",
}
VIRTUAL_FOCAL = 1000.0


# ------------------------------------------------------------------------------------------------- memory
def _status_kb(key: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1])
    return -1


try:
    import ctypes

    _malloc_trim = ctypes.CDLL("libc.so.6").malloc_trim
except (OSError, AttributeError):
    _malloc_trim = None


def _reset_hwm() -> bool:
    if _malloc_trim is not None:
        _malloc_trim(0)  # hand freed heap memory back first, so that the call's own allocations raise the RSS
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def measured(fn, *, trace: bool):
    """(seconds, tracemalloc peak MB or nan, RSS peak increase MB or nan, result) of one call."""
    ok = _reset_hwm()
    rss0 = _status_kb("VmRSS")
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t0
    tm = float("nan")
    if trace:
        tm = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
    rss = (_status_kb("VmHWM") - rss0) / 1024 if ok and rss0 >= 0 else float("nan")
    return dt, tm, max(rss, 0.0), out


# ------------------------------------------------------------------------------------------------- OpenCV
def _transform(r, t) -> np.ndarray:
    h = np.eye(4)
    h[:3, :3] = r
    h[:3, 3] = np.ravel(t)
    return h


def _project_to_rotation(m: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(m)
    return u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt


def ideal_marks(case: Case) -> list[np.ndarray]:
    """Undistorted marks in a virtual pinhole camera (f = 1000, no principal point): what cv2.solvePnP gets."""
    out = []
    for pix in case.pixels:
        _, d = case.camera.line_of_sight(np.asarray(pix, dtype=float))
        out.append(np.ascontiguousarray(VIRTUAL_FOCAL * d[:, :2] / d[:, 2:3]))
    return out


def cv_pnp(case: Case, ideal) -> np.ndarray:
    k = np.diag([VIRTUAL_FOCAL, VIRTUAL_FOCAL, 1.0])
    poses = []
    for pts, img in zip(case.points, ideal):
        ok, rvec, tvec = cv2.solvePnP(
            np.ascontiguousarray(pts, dtype=np.float64), img, k, None, flags=cv2.SOLVEPNP_ITERATIVE
        )
        if not ok:
            raise RuntimeError("solvePnP failed")
        poses.append(_transform(cv2.Rodrigues(rvec)[0], tvec))
    return np.array(poses)


def cv_inputs(case: Case, cam_H_cal: np.ndarray) -> dict:
    a_inv = np.linalg.inv(case.middles)  # moving camera: middles are tool_H_base, so this is gripper2base
    return {
        "a_inv": a_inv,
        "cam_H_cal": cam_H_cal,
        "r_g2b": [np.ascontiguousarray(a[:3, :3]) for a in a_inv],
        "t_g2b": [np.ascontiguousarray(a[:3, 3:4]) for a in a_inv],
        "r_t2c": [np.ascontiguousarray(c[:3, :3]) for c in cam_H_cal],
        "t_t2c": [np.ascontiguousarray(c[:3, 3:4]) for c in cam_H_cal],
        "r_b2g": [np.ascontiguousarray(a[:3, :3]) for a in case.middles],
        "t_b2g": [np.ascontiguousarray(a[:3, 3:4]) for a in case.middles],
    }


def cv_call(name: str, inp: dict):
    if name in HAND_EYE:
        return lambda: cv2.calibrateHandEye(
            inp["r_g2b"], inp["t_g2b"], inp["r_t2c"], inp["t_t2c"], method=HAND_EYE[name]
        )
    return lambda: cv2.calibrateRobotWorldHandEye(
        inp["r_t2c"], inp["t_t2c"], inp["r_b2g"], inp["t_b2g"], method=ROBOT_WORLD[name]
    )


def cv_x(name: str, out) -> np.ndarray:
    """cam_H_tool from an OpenCV result (sanity check only)."""
    if name in HAND_EYE:
        return np.linalg.inv(_transform(_project_to_rotation(out[0]), out[1]))
    return _transform(_project_to_rotation(out[2]), out[3])


def _rot_err_deg(a: np.ndarray, b: np.ndarray) -> float:
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


# ------------------------------------------------------------------------------------------------- run
def run_size(images: int, rows: int, cols: int, prev: dict | None, log) -> dict:
    t_build = time.perf_counter()
    case = Case(images, rows, cols)
    ideal = ideal_marks(case)
    log(f"{case.label}: scene built in {time.perf_counter() - t_build:.1f} s")
    reps = 3 if images <= MEDIAN_UP_TO else 1
    res: dict = {"images": images, "points": rows * cols, "runs": reps, "ms": {}, "tm": {}, "rss": {}, "note": {}}
    truth_x = case.scene.truth["cam_H_tool"]

    py = {
        "graphcal": case.graphcal,
        "start": case.start_values,
        "scipy": case.scipy,
        "solvePnP": lambda: cv_pnp(case, ideal),
    }
    outs = {}
    if reps > 1:
        for fn in py.values():
            fn()  # warm-up
    for name, fn in py.items():
        ts = []
        for _ in range(reps):
            dt, _, rss, outs[name] = measured(fn, trace=False)
            ts.append(dt)
        res["ms"][name] = 1e3 * statistics.median(ts)
        # memory: a separate, untimed run under tracemalloc
        _, tm, rss_t, _ = measured(fn, trace=True)
        res["tm"][name] = tm
        res["rss"][name] = max(rss, rss_t)
    g, s = outs["graphcal"], outs["scipy"]
    res["iterations"] = g.iterations
    res["diff_g_s"] = float(max(np.max(np.abs(g.x_matrix - s.x_matrix)), np.max(np.abs(g.z_matrix - s.z_matrix))))
    res["x_rot_err_deg"] = {"graphcal": _rot_err_deg(truth_x, g.x_matrix), "scipy": _rot_err_deg(truth_x, s.x_matrix)}

    inp = cv_inputs(case, outs["solvePnP"])
    for name in CV_METHODS:
        call = cv_call(name, inp)
        if name in HAND_EYE and images > 1000:
            p = prev["ms"].get(name) if prev else None
            if p is None or not math.isfinite(p):
                res["note"][name] = "capped"
                res["ms"][name] = res["tm"][name] = res["rss"][name] = float("nan")
                continue
            predicted = p / 1e3 * (images / prev["images"]) ** 2
            if predicted >= QUADRATIC_CAP_S:
                res["note"][name] = f"capped (predicted {predicted:.0f} s)"
                res["ms"][name] = res["tm"][name] = res["rss"][name] = float("nan")
                continue
        if reps > 1:
            call()
        ts, tms, rsss = [], [], []
        for _ in range(reps):
            dt, tm, rss, out = measured(call, trace=True)
            ts.append(dt), tms.append(tm), rsss.append(rss)
        res["ms"][name] = 1e3 * statistics.median(ts)
        res["tm"][name] = max(tms)
        res["rss"][name] = max(rsss)
        res["x_rot_err_deg"][name] = _rot_err_deg(truth_x, cv_x(name, out))
    log(
        f"{case.label}: "
        + ", ".join(f"{m} {res['ms'][m]:.1f} ms" for m in METHODS)
        + f"; graphcal {g.iterations} it, max |H_graphcal - H_scipy| {res['diff_g_s']:.1e}; X rot err deg "
        + ", ".join(f"{k} {v:.3f}" for k, v in res["x_rot_err_deg"].items())
    )
    return res


def fit_exponent(rows: list[dict], method: str, lo: int, hi: int):
    pts = [
        (r["images"], r["ms"][method])
        for r in rows
        if lo <= r["images"] <= hi and math.isfinite(r["ms"].get(method, float("nan"))) and r["ms"][method] > 0
    ]
    if len(pts) < 2:
        return None
    x = np.log([p[0] for p in pts])
    y = np.log([p[1] for p in pts])
    b, _ = np.polyfit(x, y, 1)
    return float(b), min(p[0] for p in pts), max(p[0] for p in pts), len(pts)


# ------------------------------------------------------------------------------------------------- output
def _ms(v: float) -> str:
    if not math.isfinite(v):
        return "—"
    return f"{v:.3g}" if v < 100 else f"{v:.0f}"


def _mb(v: float) -> str:
    return "—" if not math.isfinite(v) else (f"{v:.2g}" if v < 10 else f"{v:.0f}")


def time_table(rows: list[dict]) -> str:
    head = (
        ["images x points", "graphcal optimiser", "graphcal start values", "scipy", "graphcal / scipy", "solvePnP"]
        + list(CV_METHODS)
        + ["graphcal (start + opt) / (solvePnP + SHAH)", "graphcal (start + opt) / (solvePnP + fastest OpenCV)"]
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        ms = r["ms"]
        cells = [f"{r['images']} x {r['points']}"] + [_ms(ms[m]) for m in ("graphcal", "start", "scipy")]
        cells.append(f"{ms['graphcal'] / ms['scipy']:.2f}")
        cells.append(_ms(ms["solvePnP"]))
        for m in CV_METHODS:
            cells.append("capped" if m in r["note"] else _ms(ms[m]))
        total = ms["graphcal"] + ms["start"]
        cells.append(f"{total / (ms['solvePnP'] + ms['SHAH']):.2f}")
        fin = {m: ms[m] for m in CV_METHODS if math.isfinite(ms[m])}
        fastest = min(fin, key=fin.get)
        cells.append(f"{total / (ms['solvePnP'] + fin[fastest]):.2f} ({fastest})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def memory_table(rows: list[dict]) -> str:
    head = ["images x points"] + [LABELS.get(m, m) for m in METHODS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [f"{r['images']} x {r['points']}"]
        for m in METHODS:
            cells.append("capped" if m in r["note"] else f"{_mb(r['tm'][m])} / {_mb(r['rss'][m])}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def exponent_lines(rows: list[dict]) -> tuple[list[str], dict]:
    out, fits = [], {}
    for pts in sorted({r["points"] for r in rows}):
        sub = [r for r in rows if r["points"] == pts]
        for m in METHODS:
            f = fit_exponent(sub, m, *FIT_RANGE)
            if f is None:
                continue
            b, lo, hi, n = f
            fits[f"{m}@{pts}"] = b
            verdict = ""
            if m == "graphcal":
                verdict = (
                    f" — target <= {TARGET_EXPONENT} met"
                    if b <= TARGET_EXPONENT
                    else f" — target <= {TARGET_EXPONENT} MISSED by {b - TARGET_EXPONENT:.2f}"
                )
            local = ""
            if m in ("graphcal", "scipy"):
                pairs = [(r["images"], r["ms"][m]) for r in sub if FIT_RANGE[0] <= r["images"] <= FIT_RANGE[1]]
                local = "; slope between neighbouring sizes " + ", ".join(
                    f"{a[0]}-{c[0]}: {math.log(c[1] / a[1]) / math.log(c[0] / a[0]):.2f}"
                    for a, c in zip(pairs, pairs[1:])
                )
            if m in ("graphcal", "scipy", "start") or lo == FIT_RANGE[0]:
                out.append(
                    f"- {pts} points, {LABELS.get(m, m)}: exponent {b:.2f} ({lo}-{hi} images, {n} "
                    f"sizes){verdict}{local}"
                )
    return out, fits


def plot(rows: list[dict], path: Path, info: dict, caption: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(14, 6.2), sharey=True)
    styles = {
        "graphcal": ("k", "o", 2.5),
        "start": ("0.45", "s", 1.8),
        "scipy": ("tab:red", "^", 1.8),
        "solvePnP": ("tab:purple", "v", 1.2),
    }
    cv_colours = ("tab:orange", "tab:green", "tab:cyan", "tab:brown", "tab:olive", "tab:pink", "tab:blue")
    for m, c in zip(CV_METHODS, cv_colours):
        styles[m] = (c, ".", 1.0)
    for ax, pts in zip(axes, sorted({r["points"] for r in rows})):
        sub = [r for r in rows if r["points"] == pts]
        for m in METHODS:
            xs = [r["images"] for r in sub if math.isfinite(r["ms"][m])]
            ys = [r["ms"][m] for r in sub if math.isfinite(r["ms"][m])]
            c, mk, lw = styles[m]
            ls = "-" if m in ("graphcal", "start", "scipy") else "--"
            ax.loglog(xs, ys, ls, color=c, marker=mk, lw=lw, label=LABELS.get(m, "OpenCV " + m))
        n = np.array([min(r["images"] for r in sub), max(r["images"] for r in sub)], dtype=float)
        g200 = next((r["ms"]["graphcal"] for r in sub if r["images"] == 200), None)
        if g200:
            ax.loglog(n, g200 * n / 200, ":", color="k", lw=0.8, label="linear (through graphcal at 200)")
        ax.set_title(f"{pts} points per image")
        ax.set_xlabel("images")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("time per call (ms)")
    axes[1].legend(fontsize=7.5, loc="upper left")
    fig.suptitle("graphcal scaling (issue 4): time vs images", fontsize=12)
    fig.text(0.01, 0.005, caption, fontsize=6.5, va="bottom", family="monospace", wrap=True)
    fig.tight_layout(rect=(0, 0.09, 1, 0.96))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="sizes up to 200 images (under a minute)")
    mode.add_argument("--full", action="store_true", help="all sizes, 20 to 2000 images (the default)")
    ap.add_argument("--plot", default=str(_HERE / "plots" / "scaling.png"), help="PNG path")
    ap.add_argument("--json", help="save the results to this JSON file")
    ap.add_argument("--from-json", help="no run: render the results saved by --json")
    ap.add_argument("--append-docs", action="store_true", help="append the section to docs/benchmarks.md")
    ap.add_argument("--blas-threads", metavar="N", help="as bench/speed.py (default 1)")
    args = ap.parse_args(argv)

    def log(msg: str) -> None:
        print(msg, flush=True)

    if args.from_json:
        saved = json.loads(Path(args.from_json).read_text())
        info, rows, load0, load1, mode_name, wall = (
            saved[k] for k in ("info", "rows", "load0", "load1", "mode", "wall")
        )
    else:
        mode_name = "quick" if args.quick else "full"
        sizes = QUICK_SIZES if args.quick else FULL_SIZES
        info = machine()
        info["opencv_build"] = cv2.__version__
        load0 = _load()
        log(f"graphcal scaling benchmark (issue 4), mode {mode_name}; load before: {load0}")
        t_all = time.perf_counter()
        rows = []
        for rows_, cols in PLATES:
            prev = None
            for n in sizes:
                prev = run_size(n, rows_, cols, prev, log)
                rows.append(prev)
        wall = time.perf_counter() - t_all
        load1 = _load()
        if args.json:
            Path(args.json).write_text(
                json.dumps(
                    {"info": info, "rows": rows, "load0": load0, "load1": load1, "mode": mode_name, "wall": wall},
                    indent=1,
                )
            )
    machine_line = (
        f"nproc {info['nproc']}, {info['cpu']}, {info['platform']}; Python {info['python']}, numpy {info['numpy']}, "
        f"gtsam {info['gtsam']}, scipy {info['scipy']}, OpenCV {info.get('opencv_build', info['opencv'])}; "
        f"BLAS threads {info['threads']}, cv2.setNumThreads(1); graphcal: {info['source']}"
    )
    seeds = (
        f"scene seed {speed.SCENE_SEED}, start seed {speed.START_SEED} (bench/speed.py's Case), "
        f"{speed.PIXEL_NOISE} px noise"
    )
    exps, fits = exponent_lines(rows)
    tt, mt = time_table(rows), memory_table(rows)
    runs = f"median of 3 runs for sizes <= {MEDIAN_UP_TO} images, one run above"
    log("")
    log(f"machine (shared with other sessions: timings are noisy): {machine_line}")
    log(f"load before: {load0}; after: {load1}; wall time of the run {wall:.0f} s; {seeds}")
    log("")
    log(f"Time per call, ms ({runs}):\n")
    log(tt)
    log("\nPeak memory, MB, tracemalloc (Python heap incl. numpy) / RSS increase (all, a lower bound):\n")
    log(mt)
    log(f"\nGrowth exponents b of time ~ n^b (log-log least squares, {FIT_RANGE[0]}-{FIT_RANGE[1]} images):")
    for line in exps:
        log(line)
    caption = (
        f"{machine_line}\nload before {load0}; after {load1}\n{seeds}; {runs}; "
        f"OpenCV calibrateHandEye is O(n^2): capped above 1000 images when predicted >= {QUADRATIC_CAP_S:g} s"
    )
    plot(rows, Path(args.plot), info, caption)
    log(f"\nplot: {args.plot}")
    if args.append_docs:
        append_docs(tt, mt, exps, fits, rows, machine_line, load0, load1, seeds, runs, mode_name)
        log("appended the section to docs/benchmarks.md")
    return 0


def append_docs(tt, mt, exps, fits, rows, machine_line, load0, load1, seeds, runs, mode_name) -> None:
    capped = sorted({f"{m} at {r['images']} x {r['points']} ({r['note'][m]})" for r in rows for m in r["note"]})
    misses = [
        f"{k.split('@')[1]} points: {v:.2f}, {v - TARGET_EXPONENT:.2f} above"
        for k, v in fits.items()
        if k.startswith("graphcal@") and v > TARGET_EXPONENT
    ]
    tail = []
    for pts in sorted({r["points"] for r in rows}):
        d = {r["images"]: r["ms"]["graphcal"] for r in rows if r["points"] == pts}
        if 1000 in d and 2000 in d:
            b = math.log(d[2000] / d[1000]) / math.log(2)
            tail.append(
                f"{pts} points {b:.2f}" + (f" ({b - TARGET_EXPONENT:.2f} above 1.1)" if b > TARGET_EXPONENT else "")
            )
    capped_text = ("Capped: " + ", ".join(capped) + ".") if capped else "None was capped."
    tail_text = (
        (
            "The fitted exponent is not the whole story: graphcal's slope between 1000 and 2000 images alone is "
            + ", ".join(tail)
            + "; with one run per size this cannot tell load from a real upturn, and a run "
            "with repeats at 1000 and 2000 images should settle it before the target is called met."
        )
        if tail
        else ""
    )
    verdict = "**Target (graphcal's exponent <= 1.1 between 200 and 2000 images): " + (
        "met for both point counts.**" if not misses else "MISSED — " + "; ".join(misses) + ".**"
    )
    text = f"""

## Scaling (issue 4)

Time, start-value time and peak memory from 20 to 2000 images, on the 7 x 7 (49 points) and the 10 x 10 (100
points) HALCON plate at 12.5 mm: graphcal's optimiser (the engine's solve, `handle_degeneracy=False`), its start
values (PnP + closed form), the scipy baseline (bench/scipy_baseline.py) and OpenCV (`solvePnP` timed on its own,
then `calibrateHandEye` TSAI/PARK/HORAUD/ANDREFF/DANIILIDIS and `calibrateRobotWorldHandEye` SHAH/LI, the OpenCV
call only). Scenes and start values as bench/speed.py ({seeds}). {runs.capitalize()}.

```
.venv/bin/python bench/scaling.py --{mode_name} --append-docs    # --quick: up to 200 images
```

Machine (shared with other sessions, so the timings are noisy): {machine_line}. Load average before: {load0};
after: {load1}.

{verdict} Single runs above 200 images on a shared, loaded 2-core machine: the slopes between neighbouring sizes
(listed below) scatter far more than the fit's one number suggests (a slow or fast single run at one end moves it by
several tenths), so read the exponents as +-0.3; the memory columns, which do not depend on the load, grow
linearly for graphcal (twice the images, twice the tracemalloc peak). {tail_text}

Growth exponents b of time ~ n^b (least-squares line of log time on log images, {FIT_RANGE[0]} to {FIT_RANGE[1]}
images):

{chr(10).join(exps)}

Time per call, ms (ratios: below 1 graphcal is faster):

{tt}

calibrateHandEye's methods use every pair of motions, O(n^2); above 1000 images a method is timed only when its
time at 1000 images x 4 predicts less than {QUADRATIC_CAP_S:g} s. {capped_text}

Peak memory, MB: tracemalloc peak (Python heap, numpy arrays included; not gtsam's C++ graph and linear system,
not OpenCV's internals) / increase of the peak resident set size over the resident size before the call
(everything, after glibc's `malloc_trim(0)`; memory the allocators still hold from earlier calls is reused
unseen, so it is a lower bound; 0 means the call fitted in memory already held). graphcal,
scipy and start values: from a separate untimed run; OpenCV: from the timed call.

{mt}

Plot: [`bench/plots/scaling.png`](../bench/plots/scaling.png)
"""
    with open(_HERE.parent / "docs" / "benchmarks.md", "a") as f:
        f.write(text)


if __name__ == "__main__":
    sys.exit(main())
