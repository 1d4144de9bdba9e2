"""`graphcal calibrate` on the ETH stream set, with and without the report, against another checkout (issue 18).

    .venv/bin/python bench/stream_job.py                           # this checkout, 3 repeats
    .venv/bin/python bench/stream_job.py --against /path/to/older  # interleaved with an older checkout's graphcal

Each repeat runs every variant once, in turn (``--no-report`` and with the report, for each checkout), so that the
machine's load moves all alike; the table shows the medians of the wall and CPU times (user + system of the
``python -m graphcal`` process, ``resource.getrusage(RUSAGE_CHILDREN)``) and the load average before each repeat.
Read the ratios within one run. The data: ``../shared/data/ethz_robot_arm_real_timeseries`` with
``examples/datasets/ethz_robot_arm_real_timeseries.yaml`` (1686 aligned pose pairs).
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _machine import cpu_model, git_state, load_average  # noqa: E402  (bench/ is the script's folder)

_REPO = Path(__file__).resolve().parent.parent
SET = "ethz_robot_arm_real_timeseries"


def _run(checkout: Path, report: bool, out: Path) -> tuple[float, float]:
    """(wall s, CPU s) of one ``graphcal calibrate`` of the ETH set with ``checkout``'s graphcal; exit 0 required."""
    argv = [sys.executable, "-m", "graphcal", "calibrate", str(_REPO.parent / "shared" / "data" / SET)]
    argv += ["--manifest", str(_REPO / "examples" / "datasets" / f"{SET}.yaml"), "--out", str(out), "--quiet"]
    argv += [] if report else ["--no-report"]
    env = {**os.environ, "PYTHONPATH": str(checkout)}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=out.parent)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--against", type=Path, help="another checkout whose graphcal to interleave with")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    checkouts = {"this checkout": _REPO}
    if args.against is not None:
        checkouts = {f"against ({args.against})": args.against.resolve(), **checkouts}
    variants = [(name, report) for name in checkouts for report in (False, True)]
    times: dict = {v: [] for v in variants}
    print(f"machine: {cpu_model()}; {git_state()}")
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            print(f"repeat {r + 1}: load average {load_average()}", flush=True)
            for name, report in variants:
                out = Path(tmp) / f"r{r}-{len(times[(name, report)])}-{'report' if report else 'no-report'}"
                out = out.with_name(out.name + ("-a" if name.startswith("against") else "-b"))
                times[(name, report)].append(_run(checkouts[name], report, out))
    print(f"load average after: {load_average()}\n")
    print("| graphcal | report | wall [s] (median) | CPU [s] (median) | walls |")
    print("|---|---|---|---|---|")
    for (name, report), runs in times.items():
        walls = [w for w, _ in runs]
        cpus = [c for _, c in runs]
        print(
            f"| {name} | {'yes' if report else 'no'} | {statistics.median(walls):.1f} | {statistics.median(cpus):.1f}"
            f" | {', '.join(f'{w:.1f}' for w in walls)} |"
        )


if __name__ == "__main__":
    main()
