"""Every Python block of README.md and docs/*.md runs as written (signature-only blocks are fenced as text)."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
# cli.md and the tutorials run their blocks in tests/test_docs.py, in the demo folders they start from.
IN_TEST_DOCS = {"cli.md", "tutorial-moving-camera.md", "tutorial-stationary-camera.md"}
PAGES = [REPO / "README.md"] + sorted(p for p in (REPO / "docs").glob("*.md") if p.name not in IN_TEST_DOCS)
BLOCKS = [
    (page, k, code)
    for page in PAGES
    for k, code in enumerate(re.findall(r"```python\n(.*?)```", page.read_text(), flags=re.S))
]


@pytest.mark.parametrize("page, k, code", BLOCKS, ids=[f"{p.relative_to(REPO)}#{k}" for p, k, _ in BLOCKS])
def test_python_block_runs(page, k, code, tmp_path, monkeypatch, shared_dir):
    # From a folder of its own (blocks may write files), with ../shared where the docs say it is and the shipped
    # manifests (examples/datasets/) where a reader in the repository's root finds them.
    monkeypatch.chdir(tmp_path)
    code = textwrap.dedent(code).replace("../shared/", f"{shared_dir}/")
    code = code.replace('"examples/datasets/', f'"{REPO}/examples/datasets/')
    exec(compile(code, f"{page.name} block {k}", "exec"), {"__name__": "__doc_block__"})
