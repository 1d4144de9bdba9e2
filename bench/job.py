"""The whole job: `graphcal calibrate` from a folder to a result against the same job the OpenCV way (issue 17).

    .venv/bin/python bench/job.py --quick      # what `make bench` runs: one real set, 5 repeats (a few minutes)
    .venv/bin/python bench/job.py              # the issue's protocol: three real sets, 5 repeats, 20/200/1000 images
    .venv/bin/python bench/job.py --sections imports,synthetic --repeats 7

Sections (``--sections``, default all):

* ``imports``: wall time of ``graphcal --help``, ``graphcal --version`` and ``graphcal convert --halcon ...`` (each
  a fresh ``python -m graphcal`` process) against ``python -c "import numpy"`` (target: at most 1.3x);
* ``sets``: on visp_tutorial_eye_in_hand_2022, rct_test_set_10x10_eye_in_hand and rct_test_set_charuco_static_camera
  (``../shared/data`` with the manifests of ``examples/datasets/``), the whole ``graphcal calibrate`` process with
  and without the report, with and without the leave-one-out cross-check (``--no-cross-check``), against
  ``bench/_opencv_way.py`` (detection as the issue fixes it, ``solvePnP``, ``calibrateHandEye`` PARK; its inputs
  from a job file written once per set, so that it imports only cv2 and numpy). Targets: ``--no-report
  --no-cross-check`` at most 2.5x, with the report at most 4x; the cross-check adds at most the calibration it
  repeats per image;
* ``synthetic``: ``graphcal.calibrate(problem)`` against ``cv2.solvePnP`` per image + ``cv2.calibrateHandEye``
  (PARK) on the same marks (a synthetic moving-camera scene, 7 x 7 plate, 0.2 px noise, pinhole camera without
  distortion so that both solve the same model) at 20 / 200 / 1000 images (``--quick``: 20 and 200), wall and CPU
  time; 200 and 1000 images in this process, the 20-image row (a 7 ms call, ten times the repeats) as the median of
  ``SYNTHETIC_PROCESSES`` fresh processes, each ratio listed below the table. Target: at most 1.5x at 20 images,
  growing linearly;
* ``threads``: detection alone (``graphcal.load_dataset``) in this process with OpenCV's default thread count
  against one thread (graphcal's policy, ``graphcal.datasets.detection.DETECTION_THREADS``): wall and CPU time.

Every measurement is interleaved: each repeat runs every variant once, in turn, and the table shows medians over
the repeats, so that the machine's load moves all variants alike. The checkout's graphcal is byte-compiled first
(as an installed package is), so that no timed process compiles it from source. Read the ratios within one run,
not absolute times across runs; the load average is printed before and after. CPU time of a subprocess is its
user + system time (``resource.getrusage(RUSAGE_CHILDREN)``), all its threads included.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model, git_state, load_average  # noqa: E402  (bench/ is the script's folder)

_HERE = Path(__file__).resolve().parent
_REPO = _HERE.parent
sys.path.insert(1, str(_REPO))  # this checkout's graphcal, in this process and (PYTHONPATH) in the subprocesses
SETS = ("visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand", "rct_test_set_charuco_static_camera")
SIZES = (20, 200, 1000)


# ============================================================================================ timing
def _run(argv: list[str], cwd: Path) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of one subprocess; it must exit 0 (or 6: calibrated, with error diagnostics)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, text=True, env=_env())
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode not in (0, 6):
        raise SystemExit(f"{' '.join(argv)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _compile_graphcal() -> str:
    """Byte-compile this checkout's graphcal (``__pycache__``, as an installed package has it), so that no timed
    process compiles ~150 modules from source: with PYTHONDONTWRITEBYTECODE set (as on the benchmark's machine)
    each `graphcal` process would otherwise spend about 0.2 s CPU compiling, which a user's install does not."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(_REPO / "graphcal")], check=True,
                   capture_output=True)  # fmt: skip
    return "graphcal byte-compiled before timing (python -m compileall)"


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(_REPO) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _interleaved(variants: dict, repeats: int) -> dict:
    """{name: (median wall, median CPU)} of callables returning (wall, cpu), each repeat running all in turn (the
    order rotated each repeat, so that none is always first after another's cache warm-up)."""
    names = list(variants)
    times: dict = {n: [] for n in names}
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        for name in order:
            times[name].append(variants[name]())
    return {n: (statistics.median(w for w, _ in t), statistics.median(c for _, c in t)) for n, t in times.items()}


class _Rows(list):
    """A table's lines, each printed as it is added (a long run shows its rows as they come)."""

    def __init__(self, *header: str):
        super().__init__()
        for line in header:
            self.append(line)

    def append(self, line: str) -> None:
        print(line, flush=True)
        super().append(line)


# ============================================================================================ imports
def section_imports(repeats: int, work: Path) -> list[str]:
    py = sys.executable
    variants = {
        'python -c "import numpy"': [py, "-c", "import numpy"],
        "graphcal --help": [py, "-m", "graphcal", "--help"],
        "graphcal --version": [py, "-m", "graphcal", "--version"],
        "graphcal convert --halcon ...": [
            py,
            "-m",
            "graphcal",
            "convert",
            "--halcon",
            "0.1",
            "0",
            "0.5",
            "10",
            "20",
            "30",
            "0",
        ],  # fmt: skip
    }
    got = _interleaved({n: (lambda a=a: _run(a, work)) for n, a in variants.items()}, repeats)
    base = got['python -c "import numpy"'][0]
    base_cpu = got['python -c "import numpy"'][1]
    lines = _Rows("| command | wall s | CPU s | wall / import numpy | CPU / import numpy |", "|---|---|---|---|---|")
    for name, (wall, cpu) in got.items():
        lines.append(f"| `{name}` | {wall:.3f} | {cpu:.3f} | {wall / base:.2f}x | {cpu / base_cpu:.2f}x |")
    return lines


# ============================================================================================ the real sets
def _job_file(name: str, data: Path, out: Path) -> Path:
    """The OpenCV-way script's inputs for one set, from graphcal's reading of its manifest (once, not timed)."""
    import numpy as np

    import graphcal
    from graphcal.cameras import PinholeCamera

    folder, manifest = data / name, _REPO / "examples" / "datasets" / f"{name}.yaml"
    ds = graphcal.load_dataset(folder, manifest)
    if not isinstance(ds.camera, PinholeCamera):
        raise SystemExit(f"{name}: the OpenCV way needs a pinhole camera, got {type(ds.camera).__name__}")
    t = ds.manifest["target"]
    if t["kind"] == "chessboard":
        target = {"kind": "chessboard", "cols": t["cols"], "rows": t["rows"], "square": t["square"]}
    elif t["kind"] in ("modified_circle_grid", "circle_grid"):
        import yaml

        blob = yaml.safe_load((folder / "target.yaml").read_text())["target_finder"]["circle_detector_params"]
        target = {"kind": "dot_grid", "cols": t["cols"], "rows": t["rows"], "spacing": t["spacing"], "blob": blob}
    elif t["kind"] == "charuco":
        target = {k: t[k] for k in ("squares_x", "squares_y", "square", "marker", "dictionary")}
        target.update(kind="charuco", legacy=bool(ds.target.board.getLegacyPattern()))
    else:
        raise SystemExit(f"{name}: no OpenCV way for target kind {t['kind']!r}")
    job = {
        "setup": ds.setup,
        "K": np.asarray(ds.camera.K).tolist(),
        "dist": np.asarray(ds.camera.dist).tolist(),
        "images": [str(ds.folder / n) for n in ds.image_names],
        "base_H_tool": np.asarray(ds.base_H_tool).tolist(),
        "target": target,
    }
    path = out / f"{name}.job.json"
    path.write_text(json.dumps(job), encoding="utf-8")
    return path


GRAPHCAL_VARIANTS = {
    "calibrate": [],
    "--no-cross-check": ["--no-cross-check"],
    "--no-report": ["--no-report"],
    "--no-report --no-cross-check": ["--no-report", "--no-cross-check"],
}


def section_sets(sets, repeats: int, data: Path, work: Path) -> list[str]:
    py = sys.executable
    lines = _Rows(
        "| set | OpenCV way s (CPU) | " + " | ".join(f"`{v}` s (CPU), ratio" for v in GRAPHCAL_VARIANTS) + " |",
        "|---|---|" + "---|" * len(GRAPHCAL_VARIANTS),
    )
    for name in sets:
        if not (data / name).is_dir():
            lines.append(f"| {name} | not in {data} |" + " |" * len(GRAPHCAL_VARIANTS))
            continue
        job = _job_file(name, data, work)
        manifest = _REPO / "examples" / "datasets" / f"{name}.yaml"
        variants = {"opencv": lambda job=job: _run([py, str(_HERE / "_opencv_way.py"), str(job)], work)}
        for label, extra in GRAPHCAL_VARIANTS.items():
            argv = [py, "-m", "graphcal", "calibrate", str(data / name), "--manifest", str(manifest), "--quiet",
                    "--force", "--out", str(work / f"out-{name}-{len(extra)}-{'r' if '--no-report' in extra else ''}"),
                    *extra]  # fmt: skip
            variants[label] = lambda a=argv: _run(a, work)
        got = _interleaved(variants, repeats)
        base = got["opencv"][0]
        cells = [f"{got['opencv'][0]:.2f} ({got['opencv'][1]:.2f})"]
        for label in GRAPHCAL_VARIANTS:
            wall, cpu = got[label]
            cells.append(f"{wall:.2f} ({cpu:.2f}), **{wall / base:.2f}x**")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


# ============================================================================================ synthetic scenes
# The 20-image row runs in this many fresh processes (each interleaved, ten times the repeats); the row is their
# median. One process's median is stable, but the next process's can differ by up to 15 % (heap layout, the
# machine's neighbours): a single process's figure is as much luck as measurement.
SYNTHETIC_PROCESSES = 5


def section_synthetic(sizes, repeats: int) -> list[str]:
    lines = _Rows(
        "| images | calibrate() s | solvePnP + PARK s | ratio | calibrate() per image ms | CPU s: calibrate() / "
        "solvePnP + PARK | CPU ratio |",
        "|---|---|---|---|---|---|---|",
    )
    notes = []
    for n in sizes:
        if n <= 20:
            runs = [_synthetic_in_a_process(n, repeats * 10) for _ in range(SYNTHETIC_PROCESSES)]
            (g, g_cpu), (o, o_cpu) = (
                tuple(statistics.median(r[name][k] for r in runs) for k in (0, 1)) for name in ("graphcal", "opencv")
            )
            ratios = sorted(r["graphcal"][0] / r["opencv"][0] for r in runs)
            ratio = statistics.median(ratios)
            notes.append(f"{n} images: the median of {len(runs)} processes, {repeats * 10} interleaved calls each; "
                         "their wall ratios " + ", ".join(f"{v:.2f}x" for v in ratios))  # fmt: skip
        else:
            got = _synthetic_medians(n, repeats)
            (g, g_cpu), (o, o_cpu) = got["graphcal"], got["opencv"]
            ratio = g / o
        lines.append(f"| {n} | {g:.4f} | {o:.4f} | **{ratio:.2f}x** | {1000 * g / n:.2f} | {g_cpu:.4f} / {o_cpu:.4f} "
                     f"| {g_cpu / o_cpu:.2f}x |")  # fmt: skip
    for note in notes:
        lines.append(f"\n({note})")
    return lines


def _synthetic_in_a_process(n: int, repeats: int) -> dict:
    """:func:`_synthetic_medians` in a fresh ``python bench/job.py --synthetic-worker`` process."""
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--synthetic-worker", str(n),
                           "--repeats", str(repeats)], capture_output=True, text=True, env=_env())  # fmt: skip
    if proc.returncode != 0:
        raise SystemExit(f"the synthetic worker exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _synthetic_medians(n: int, repeats: int) -> dict:
    """{'graphcal': (wall s, CPU s), 'opencv': (wall s, CPU s)}: medians of ``repeats`` interleaved calls of
    ``calibrate()`` and of solvePnP per image + calibrateHandEye (PARK) on an ``n``-image synthetic scene."""
    import warnings

    import cv2
    import numpy as np

    from graphcal import PinholeCamera, calibrate
    from graphcal.synthetic import make_scene

    warnings.simplefilter("ignore")  # calibrate's GraphcalWarnings (none expected on these scenes)
    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    camera = PinholeCamera(k, np.zeros(5), 1280, 1024)
    problem = make_scene("moving", camera=camera, num_images=n, seed=11).problem

    def graphcal_way():
        # A new problem each call (new observation objects, built before the clock starts): calibrate() keeps each
        # observation's PnP pose (graphcal.initialize.plate_pose_of), so a repeat on the same problem would skip
        # the PnP that the OpenCV way pays every time; a user calibrates a problem once.
        fresh = _fresh_problem(problem)
        t0, c0 = time.perf_counter(), time.process_time()
        calibrate(fresh)
        return time.perf_counter() - t0, time.process_time() - c0

    def opencv_way():
        t0, c0 = time.perf_counter(), time.process_time()
        rs, ts = [], []
        for obs in problem.observations:
            _, rvec, tvec = cv2.solvePnP(obs.points_cal, obs.pixels, k, None)
            rs.append(cv2.Rodrigues(rvec)[0])
            ts.append(tvec)
        robot = problem.base_H_tool
        cv2.calibrateHandEye(list(robot[:, :3, :3]), list(robot[:, :3, 3:4]), rs, ts, method=cv2.CALIB_HAND_EYE_PARK)
        return time.perf_counter() - t0, time.process_time() - c0

    graphcal_way(), opencv_way()  # warm-up (imports, caches)
    return _interleaved({"graphcal": graphcal_way, "opencv": opencv_way}, repeats)


def _fresh_problem(problem):
    """``problem`` with each observation a new object of copied arrays (the same values): nothing that
    :func:`graphcal.calibrate` keeps per observation from an earlier call applies to it."""
    from dataclasses import replace

    from graphcal.problem import Observation

    observations = tuple(
        Observation(o.points_cal.copy(), o.pixels.copy()) if isinstance(o, Observation) else replace(o)
        for o in problem.observations
    )
    return replace(problem, observations=observations)


# ============================================================================================ OpenCV's threads
def section_threads(sets, repeats: int, data: Path) -> list[str]:
    import cv2

    import graphcal
    from graphcal.datasets import detection

    default = cv2.getNumThreads()
    lines = _Rows(
        f"| set | OpenCV default ({default} threads): wall s / CPU s | 1 thread: wall s / CPU s | wall ratio | "
        "CPU ratio |",
        "|---|---|---|---|---|",
    )
    for name in sets:
        if not (data / name).is_dir():
            continue
        manifest = _REPO / "examples" / "datasets" / f"{name}.yaml"

        def load(threads, name=name, manifest=manifest):
            detection.DETECTION_THREADS = threads
            t0, c0 = time.perf_counter(), time.process_time()
            graphcal.load_dataset(data / name, manifest)
            return time.perf_counter() - t0, time.process_time() - c0

        load(None)  # warm-up
        got = _interleaved({"default": lambda: load(None), "one": lambda: load(1)}, repeats)
        (dw, dc), (ow, oc) = got["default"], got["one"]
        lines.append(f"| {name} | {dw:.2f} / {dc:.2f} | {ow:.2f} / {oc:.2f} | {ow / dw:.2f}x | {oc / dc:.2f}x |")
    detection.DETECTION_THREADS = 1
    return lines


# ============================================================================================ main
def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="one real set (visp), 20 and 200 images (make bench)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats per variant, at least 5 (default 5)")
    ap.add_argument("--sections", default="imports,synthetic,sets,threads", help="comma-separated sections")
    ap.add_argument("--sets", help="comma-separated set names (default: the three of issue 17)")
    ap.add_argument("--data", default=str(_REPO.parent / "shared" / "data"), help="the real sets' folder")
    ap.add_argument("--synthetic-worker", type=int, help=argparse.SUPPRESS)  # (one process of the 20-image row)
    args = ap.parse_args()
    if args.synthetic_worker:
        print(json.dumps(_synthetic_medians(args.synthetic_worker, args.repeats)))
        return
    if args.repeats < 5:
        ap.error("--repeats must be at least 5 (medians of at least 5)")
    sets = args.sets.split(",") if args.sets else (SETS[:1] if args.quick else SETS)
    sizes = SIZES[:2] if args.quick else SIZES
    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    data = Path(args.data)
    import cv2

    print(f"# bench/job.py{' --quick' if args.quick else ''}: {git_state()}")
    print(f"machine: {cpu_model()}, {os.cpu_count()} CPUs; Python {sys.version.split()[0]}, OpenCV {cv2.__version__}")
    print(f"repeats: {args.repeats} (medians, interleaved); load average before: {load_average()}")
    print(_compile_graphcal())
    with tempfile.TemporaryDirectory(prefix="graphcal-job-bench-") as tmp:
        work = Path(tmp)
        for section in sections:
            t0 = time.perf_counter()
            if section == "imports":
                print('\n## Imports: the light commands against `python -c "import numpy"` (target <= 1.3x)\n')
                section_imports(args.repeats, work)
            elif section == "sets":
                print("\n## The whole `graphcal calibrate` process against the OpenCV way (wall s, CPU s in "
                      "brackets, ratio of wall times)\n")  # fmt: skip
                section_sets(sets, args.repeats, data, work)
            elif section == "synthetic":
                print("\n## `calibrate()` against solvePnP + calibrateHandEye (PARK)\n")
                section_synthetic(sizes, args.repeats)
            elif section == "threads":
                print("\n## Detection alone (load_dataset): OpenCV's default threads against one thread\n")
                section_threads(sets, args.repeats, data)
            else:
                raise SystemExit(f"unknown section {section!r} (imports, sets, synthetic, threads)")
            print(f"\n({section}: {time.perf_counter() - t0:.0f} s; load average {load_average()})", flush=True)
    print(f"\nload average after: {load_average()}")


if __name__ == "__main__":
    main()
