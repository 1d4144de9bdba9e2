"""Every example in the CLI docs and tutorials runs: console commands, Python blocks and manifests.

Per document, in an empty folder and in the document's order:

- ```console blocks: each line ``$ graphcal ...`` runs through :func:`graphcal.cli.main`; a trailing ``# exit N``
  says the exit code the text promises (default 0). Paths under ``../shared/`` point at the shared folder beside the
  repository; commands that need it are skipped when it is absent. Paths under ``examples/`` (the shipped data-set
  manifests) are the repository's, as for a reader in its root.
- ```python blocks run in one namespace per document, after the commands before them (not README's: its HALCON
  fragment shows a signature, not a program).
- ```yaml blocks that start with ``# graphcal.yaml`` are checked as data-set manifests.

One substitution keeps the suite fast: ``graphcal demo`` without options renders 12 views per setup (about half a
minute); here it is the same command with ``--images 4``, run once per session (tests/test_cli.py runs it too) and
copied into each document's folder.
"""

from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest
import yaml

from graphcal.cli import main

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
DOCS = ["README.md", "docs/cli.md", "docs/tutorial-moving-camera.md", "docs/tutorial-stationary-camera.md"]
FENCE = re.compile(r"^```(\w+)[^\n]*\n(.*?)^```", re.S | re.M)


def blocks(text: str) -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(text)]


def test_the_docs_have_examples():
    for doc in DOCS:
        kinds = {k for k, _ in blocks((REPO / doc).read_text(encoding="utf-8"))}
        assert {"console", "python"} <= kinds, doc


def _demo_copy(cwd: Path) -> None:
    from test_cli import demo_output

    shutil.copytree(demo_output(), cwd / "graphcal-demo")


def _run_console(block: str, cwd: Path, doc: str, capsys) -> None:
    for line in block.splitlines():
        if not line.startswith("$ "):
            continue  # sample output
        command = line[2:]
        expected = 0
        m = re.search(r"#\s*exit (\d+)\s*$", command)
        if m:
            expected = int(m.group(1))
        argv = shlex.split(command, comments=True)
        assert argv[0] == "graphcal", f"{doc}: only graphcal commands are run here: {line}"
        argv = [str(REPO / a) if a.startswith("examples/") else a for a in argv[1:]]
        if any("../shared/" in a for a in argv):
            if not SHARED.is_dir():
                print(f"skipped (no {SHARED}): {line}")
                continue
            argv = [a.replace("../shared/", f"{SHARED}/") for a in argv]
            folder = Path(next(a for a in argv if str(SHARED) in a))
            if not folder.exists():
                print(f"skipped (no {folder}): {line}")
                continue
        if argv == ["demo"]:
            _demo_copy(cwd)
            continue
        code = main(argv)
        err = capsys.readouterr().err
        assert code == expected, f"{doc}: `{command}` exited {code}, the text says {expected}\n{err}"


@pytest.mark.parametrize("doc", DOCS)
def test_examples_run(doc, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc_example__"}
    for kind, body in blocks((REPO / doc).read_text(encoding="utf-8")):
        if kind == "console":
            _run_console(body, tmp_path, doc, capsys)
        elif kind == "python" and doc != "README.md":  # README's fragments show signatures, not programs
            exec(compile(body, f"{doc} (python block)", "exec"), namespace)
        elif kind == "yaml" and body.startswith("# graphcal.yaml"):
            from graphcal.datasets import check_manifest

            check_manifest(yaml.safe_load(body))


def _section(text: str, heading: str) -> str:
    """The text of the section under a '## ' heading (up to the next '## ')."""
    start = text.index(f"\n## {heading}")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else len(text)]


def _table_rows(section: str, header: str) -> list[list[str]]:
    """The cells of the markdown table whose header line starts with ``header``."""
    lines = section.splitlines()
    first = next(k for k, line in enumerate(lines) if line.startswith(header))
    rows = []
    for line in lines[first + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def test_quality_md_thresholds_table_matches_the_observability_module():
    from graphcal.engine import observability

    text = (REPO / "docs/quality.md").read_text(encoding="utf-8")
    section = _section(text, "Observability (`graphcal.engine.observability`)")
    rows = _table_rows(section, "| constant | value |")
    documented = {}
    for cells in rows:
        name = cells[0].strip("`")
        documented[name] = float(cells[1])
        assert documented[name] == getattr(observability, name), f"quality.md says {name} = {cells[1]}"
    # Every public threshold of the module is in the table (a new one cannot be added without its row).
    public = {n for n in observability.__all__ if n.isupper()}
    assert public <= set(documented), f"not in quality.md's table: {sorted(public - set(documented))}"
    # The diagnostics table quotes the weak-direction threshold too.
    weak = next(c for c in _table_rows(_section(text, "Diagnostics"), "| code |") if c[0] == "`weak-direction`")
    quoted = re.search(r"below ([0-9.e+-]+) of the strongest", weak[2])
    assert quoted and float(quoted.group(1)) == observability.WEAK_RATIO, weak[2]


def test_readme_says_how_to_run_graphcal_after_make_demo():
    text = (REPO / "README.md").read_text(encoding="utf-8")
    assert ".venv/bin/graphcal" in text and "source .venv/bin/activate" in text
    # ... in the part that shows `make demo`, before the first command that needs it on the PATH.
    assert text.index(".venv/bin/graphcal") < text.index("$ graphcal")


@pytest.mark.parametrize("name", ["tabb_rwhe_dataset1", "moveit_calibration_eye_to_hand_poses"])
def test_a_pose_pair_report_and_summary_show_pose_residuals_not_pixels(name, tmp_path, capsys):
    # Real pose-pair sets (moving and stationary camera), as the tutorial and cli.md run them.
    folder = SHARED / "data" / name
    if not folder.is_dir():
        pytest.skip(f"no {folder}")
    manifest = REPO / "examples" / "datasets" / f"{name}.yaml"
    code = main(
        [
            "calibrate",
            str(folder),
            "--manifest",
            str(manifest),
            "--out",
            str(tmp_path / "out"),
            "--no-check",
            "--no-cross-check",
        ]
    )
    assert code == 0
    summary = capsys.readouterr().out
    page = (tmp_path / "out" / "report.html").read_text(encoding="utf-8")
    text = " ".join(re.sub(r"<[^>]+>", " ", re.sub(r"<img[^>]*>|<style.*?</style>", " ", page, flags=re.S)).split())
    verdict = re.search(r"Converged in .*? used of \d+\.", text).group(0)
    residual_lines = [line for line in summary.splitlines() if "residual" in line or "pose pairs only" in line]
    assert residual_lines and re.search(r"pose residuals +[\d.]+ mm / [\d.]+ deg RMS", summary), summary
    for line in [verdict, *residual_lines]:
        assert "nan" not in line.lower() and "px" not in line and "images used" not in line, line
    assert re.search(r"Pose residuals .*RMS [\d.]+ mm / [\d.]+ deg", verdict), verdict
