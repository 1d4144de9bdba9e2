"""How long the report takes to draw and how large it is: ``write_report`` on rct_test_set_10x10_eye_in_hand and
on the demo's two data sets (issue 15 item 4, issue 17).

Each data set is loaded (detection included, not timed) and calibrated once; then ``write_report`` is called
``--repeats`` times into fresh folders, interleaved over the sets, and the median wall time and CPU time
(``time.process_time``: this process, OpenCV's worker threads included) are printed with the size of
``report.html`` and of everything else the report wrote. The report gets what ``graphcal calibrate`` hands it:
the image files, or the downscaled copies the detection kept (``Dataset.previews``) where the code has them.

Usage::

    python bench/report.py [--repeats 5] [--demo DIR]

``--demo DIR`` reuses a folder written by ``graphcal demo --out DIR`` (otherwise the demo is rendered into a
temporary folder first). Run it with ``PYTHONPATH`` set to the checkout, or to a ``git archive`` of a commit
(``mkdir /tmp/gc && git archive HEAD graphcal | tar -x -C /tmp/gc && git rev-parse --short HEAD > /tmp/gc/COMMIT``)
to measure that commit. The numbers are in docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(_REPO / "bench"))

from _machine import cpu_model, git_state, load_average  # noqa: E402

_RCT = _REPO.parent / "shared" / "data" / "rct_test_set_10x10_eye_in_hand"
_RCT_MANIFEST = _REPO / "examples" / "datasets" / "rct_test_set_10x10_eye_in_hand.yaml"


def _folder_bytes(folder: Path) -> tuple[int, int]:
    """(report.html bytes, bytes of every other file the report wrote)."""
    html = (folder / "report.html").stat().st_size
    other = sum(p.stat().st_size for p in folder.rglob("*") if p.is_file() and p.name != "report.html")
    return html, other


def _case(name: str, folder: Path, manifest: Path | None):
    from graphcal import calibrate
    from graphcal.datasets import load_dataset

    dataset = load_dataset(folder, manifest)
    problem = dataset.problem()
    used = dataset.used_images()
    result = calibrate(problem)
    previews = getattr(dataset, "previews", None)
    if previews is not None:
        images = [previews[i] for i in used]
    else:
        images = [dataset.folder / dataset.image_names[i] for i in used]
    kwargs = dict(images=images, image_names=list(problem.image_names), target=dataset.target, title=name)
    return name, result, problem, kwargs


def _source_state(package) -> str:
    """Which code was measured: a ``COMMIT`` file beside an archived ``graphcal/`` (``git archive``), else git's."""
    commit = Path(package.__file__).resolve().parent.parent / "COMMIT"
    return f"graphcal at commit {commit.read_text().strip()} (archive)" if commit.is_file() else git_state()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--demo", type=Path, default=None, help="a folder written by `graphcal demo --out`")
    args = parser.parse_args()

    import graphcal
    from graphcal.report import write_report

    with tempfile.TemporaryDirectory() as tmp:
        demo = args.demo
        if demo is None:
            demo = Path(tmp) / "demo"
            subprocess.run(
                [sys.executable, "-m", "graphcal", "demo", "--out", str(demo), "--no-report"],
                check=True,
                capture_output=True,
            )
        cases = [
            _case("rct_test_set_10x10_eye_in_hand", _RCT, _RCT_MANIFEST),
            _case("demo moving", demo / "data" / "moving", None),
            _case("demo stationary", demo / "data" / "stationary", None),
        ]
        load0 = load_average()
        write_report(Path(tempfile.mkdtemp(dir=tmp)), cases[0][1], cases[0][2], **cases[0][3])  # warm up: imports
        wall: dict[str, list] = {c[0]: [] for c in cases}
        cpu: dict[str, list] = {c[0]: [] for c in cases}
        sizes = {}
        for _ in range(args.repeats):
            for name, result, problem, kwargs in cases:
                out = Path(tempfile.mkdtemp(dir=tmp))
                t0, c0 = time.perf_counter(), time.process_time()
                write_report(out, result, problem, **kwargs)
                wall[name].append(time.perf_counter() - t0)
                cpu[name].append(time.process_time() - c0)
                sizes[name] = _folder_bytes(out)
        plots = "imported" if "matplotlib" in sys.modules else "not imported"  # the figures are SVG since 2026-12
        print(f"graphcal {graphcal.__file__}: {_source_state(graphcal)}; matplotlib {plots}")
        print(f"CPU {cpu_model()}; load average {load0} before, {load_average()} after; {args.repeats} repeats")
        print()
        print("| data set | images | write_report wall [s] | CPU [s] | report.html [MB] | other report files [MB] |")
        print("|---|---|---|---|---|---|")
        for name, _result, problem, _kwargs in cases:
            html, other = sizes[name]
            print(
                f"| {name} | {problem.num_images} | {statistics.median(wall[name]):.2f} | "
                f"{statistics.median(cpu[name]):.2f} | {html / 1e6:.2f} | {other / 1e6:.2f} |"
            )


if __name__ == "__main__":
    main()
