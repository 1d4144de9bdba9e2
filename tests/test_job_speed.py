"""The shortcuts of the `graphcal calibrate` job (issue 17) change no outcome.

- a results folder's files are flushed to the disk all at once before the folder appears (graphcal.io.atomic);
- scipy's version comes from their installed metadata without importlib.metadata;
- gtsam's shared library is mapped in a thread, no module imported there (graphcal.app.preload);
- YAML documents are read by libyaml's parser with the same strict checks (graphcal.io.yaml_text);
- a chain reading's fit that cannot pass stops after its first round (graphcal.explanations.HOPELESS): the same named
  mistakes, and the as-given fit is never cut short.
"""

from __future__ import annotations

import errno
import importlib.metadata
import math
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from graphcal import chain_fit, mistakes
from graphcal.io import atomic
from graphcal.io.atomic import OutputWriteError, flush_files, flushes_deferred, write_atomic
from graphcal.io.folders import results_folder
from graphcal.io.results import installed_version


# ------------------------------------------------------------------------------------------------ deferred flushes
def _count_fsyncs(monkeypatch) -> list:
    """Every fsync'd file, by its inode (an fd's path is gone once it is closed)."""
    seen: list = []
    real = os.fsync

    def fsync(fd):
        seen.append(os.fstat(fd).st_ino)
        real(fd)

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    return seen


def test_a_write_outside_a_deferred_block_is_flushed_at_once(tmp_path, monkeypatch):
    seen = _count_fsyncs(monkeypatch)
    path = write_atomic(tmp_path / "a.txt", "a\n")
    assert seen == [path.stat().st_ino]


def test_a_deferred_block_flushes_each_file_once_when_asked(tmp_path, monkeypatch):
    seen = _count_fsyncs(monkeypatch)
    with flushes_deferred() as written:
        paths = [write_atomic(tmp_path / f"f{i}.txt", f"{i}\n") for i in range(11)]
        assert seen == []  # nothing flushed yet
    assert written == paths
    flush_files(written)
    assert sorted(seen) == sorted(p.stat().st_ino for p in paths)
    assert [p.read_text() for p in paths] == [f"{i}\n" for i in range(11)]
    write_atomic(tmp_path / "later.txt", "x")  # outside the block again: flushed at once
    assert len(seen) == 12


def test_a_results_folder_appears_only_with_every_file_flushed(tmp_path, monkeypatch):
    events: list = []
    real_fsync, real_rename = os.fsync, os.rename
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: (events.append(("fsync", os.fstat(fd).st_ino)), real_fsync(fd)))
    import graphcal.io.folders as folders

    monkeypatch.setattr(folders.os, "rename", lambda a, b: (events.append(("rename", str(b))), real_rename(a, b)))
    out = tmp_path / "out"
    with results_folder(out) as tmp:
        for name in ("result.json", "a.dat", "b.dat"):
            write_atomic(tmp / name, "{}" if name == "result.json" else "x", overwrite=True)
    inodes = sorted((out / n).stat().st_ino for n in ("result.json", "a.dat", "b.dat"))
    renames = [i for i, e in enumerate(events) if e == ("rename", str(out))]
    assert len(renames) == 1
    assert sorted(e[1] for e in events[: renames[0]] if e[0] == "fsync") == inodes  # all before the rename


def test_a_flush_that_fails_leaves_nothing(tmp_path, monkeypatch):
    def failing(fd):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    out = tmp_path / "out"
    with pytest.raises(OutputWriteError, match="Input/output error") as caught:
        with results_folder(out, parameter="--out") as tmp:
            write_atomic(tmp / "result.json", "{}", overwrite=True)
            monkeypatch.setattr(atomic.os, "fsync", failing)  # the writes went through; the flush fails
    assert str(out / "result.json") in str(caught.value)  # the file under --out, not the partial folder's
    assert not out.exists() and list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------------------------------------ versions
@pytest.mark.parametrize("name", ["numpy", "pyyaml", "PyYAML", "opencv-python-headless", "not-a-distribution-x"])
def test_installed_version_agrees_with_importlib_metadata(name):
    try:
        expected = importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        expected = None
    assert installed_version(name) == expected


# ------------------------------------------------------------------------------------------------ library mapping
_PROBE = """
import sys
from graphcal.app import preload
preload.map_extension_libraries("gtsam.gtsam", "no_such_package.no_module", "json.no_module").join()
mapped = [h._name for h in preload._MAPPED]
assert "gtsam" not in sys.modules, "the thread imported gtsam"
import gtsam
print(len(mapped), mapped[0].rsplit("/", 2)[-2], gtsam.Pose3.__name__)
"""


def test_the_thread_maps_gtsams_library_and_imports_nothing():
    """In a fresh interpreter: one library mapped (the missing ones skipped), no module imported; the import after it
    works as usual."""
    import subprocess

    repo = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": str(repo)})  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["1", "gtsam", "Pose3"]


# ------------------------------------------------------------------------------------------------ HOPELESS
def _chain(seed: int, m: int = 10, rot_noise: float = 0.002, trans_noise: float = 0.0005):
    """A moving-camera chain cam_H_cal_i = X inv(base_H_tool_i) Z with noise (rad, m): (base_H_tool, cam_H_cal)."""
    import cv2

    rng = np.random.default_rng(seed)

    def pose(angle, spread):
        h = np.eye(4)
        h[:3, :3] = cv2.Rodrigues(rng.normal(size=3) * angle)[0]
        h[:3, 3] = rng.normal(size=3) * spread
        return h

    x, z = pose(1.0, 0.05), pose(1.0, 0.4)
    base_H_tool = np.array([pose(0.5, 0.2) @ np.diag([1, 1, 1, 1.0]) for _ in range(m)])
    base_H_tool[:, :3, 3] += [0.5, 0.0, 0.4]
    cam = np.array([x @ np.linalg.inv(b) @ z for b in base_H_tool])
    for c in cam:
        c[:3, :3] = c[:3, :3] @ cv2.Rodrigues(rng.normal(size=3) * rot_noise)[0]
        c[:3, 3] += rng.normal(size=3) * trans_noise
    return base_H_tool, cam


def test_the_cut_short_fits_name_the_same_mistakes_as_the_full_ones(monkeypatch):
    """Each mistake of the module's table, made on a noisy chain: the verdict with HOPELESS as shipped equals the
    verdict with every fit refined fully (HOPELESS infinite), and the readings that pass close the same."""
    cases = []
    for seed in range(3):
        base_H_tool, cam = _chain(seed)
        inverted = np.array([np.linalg.inv(b) for b in base_H_tool])
        scaled = base_H_tool.copy()
        scaled[:, :3, 3] *= 1000.0
        shifted = np.concatenate([base_H_tool[1:], base_H_tool[:1]])
        bad = base_H_tool.copy()
        bad[4] = base_H_tool[7]
        plate = cam.copy()
        plate[:, :3, 3] *= 25.0 / 26.2
        cases += [(base_H_tool, cam), (inverted, cam), (scaled, cam), (shifted, cam), (bad, cam), (base_H_tool, plate)]
    named = set()
    for base_H_tool, cam in cases:
        chain_fit._FITS.clear()
        fast = mistakes.diagnose("moving", base_H_tool, cam)
        chain_fit._FITS.clear()
        monkeypatch.setattr(mistakes, "HOPELESS", math.inf)
        full = mistakes.diagnose("moving", base_H_tool, cam)
        monkeypatch.undo()
        assert (fast.cause and fast.cause.mistake) == (full.cause and full.cause.mistake)
        named.add(fast.cause and fast.cause.mistake)
        if fast.given is None:
            continue
        assert fast.given.rotation == full.given.rotation and fast.given.translation == full.given.translation
        for a, b in zip(fast.tested, full.tested):
            if b.passes(full.given):  # what can be named is fitted to the end
                assert a.closure.rotation == pytest.approx(b.closure.rotation, rel=1e-9)
                assert a.closure.translation == pytest.approx(b.closure.translation, rel=1e-9)
    assert {"tool_H_base", "robot-unit", "pairing-shifted", "bad-pose", "plate-size"} <= named  # the cases bite


def test_a_hopeless_reading_is_cut_after_its_first_round(monkeypatch):
    """The watch can fail: the shifted pairing of a good chain stops after one round (fewer LM runs)."""
    base_H_tool, cam = _chain(5)
    runs = []
    real = chain_fit.levenberg_marquardt
    monkeypatch.setattr(chain_fit, "levenberg_marquardt", lambda *a: (runs.append(1), real(*a))[1])
    middles = chain_fit.chain_middles("moving", base_H_tool)
    chain_fit._FITS.clear()
    chain_fit.fit_chain(middles[1:], cam[:-1], give_up=(1e-4, 1e-4))
    assert len(runs) == 1
    chain_fit.fit_chain(middles[1:], cam[:-1])
    assert len(runs) == 1 + 3


# ------------------------------------------------------------------------------------------------ YAML via libyaml
_DOCUMENTS = [
    "square: 25e-3\nunit: mm\nlist: [1, 2.5, -3e2, .5, 0x1f, ~, yes, '1e3']\n",
    "base: &b {unit: mm, scale: 1.0}\nother:\n  <<: *b\n  unit: m\nagain: *b\n",
    "",
    "# only a comment\n",
    "- [-0.413401]\n- [1.74917e-05]\n- !!float 3\n- 2026-12-17\n",
    "text: |\n  two\n  lines\nfolded: >\n  one\n  line\n",
]


@pytest.mark.parametrize("text", _DOCUMENTS, ids=range(len(_DOCUMENTS)))
def test_the_c_parser_reads_what_the_strict_loader_reads(text):
    from graphcal.io import yaml_text

    if yaml_text._FastStrictLoader is None:
        pytest.skip("PyYAML without libyaml")
    loader = yaml_text._StrictLoader(text)
    try:
        expected = loader.get_single_data()
    finally:
        loader.dispose()
    assert yaml_text._parse_fast(text) == expected
    assert yaml_text.parse_yaml(text, Path("x.yaml")) == expected


@pytest.mark.parametrize(
    "text, phrase",
    [
        ("unit: m\nunit: mm\n", "key 'unit' is given twice (first on line 1)"),
        ("a: &x [1]\n" + "".join(f"k{i}: *x\n" for i in range(1001)), "more than 1000 aliases"),
        ("a: [1, 2\n", "is not valid YAML"),
        ("a: !!python/object:os.system x\n", "is not valid YAML"),
        ("a: b\u0007\n", "is not allowed"),
    ],
    ids=["duplicate key", "aliases", "syntax", "python tag", "control character"],
)
def test_a_refused_document_gets_the_strict_loaders_words(text, phrase):
    from graphcal.errors import FileFormatError
    from graphcal.io.yaml_text import parse_yaml

    with pytest.raises(FileFormatError, match=re.escape(phrase)) as caught:
        parse_yaml(text, Path("m.yaml"))
    assert "m.yaml" in str(caught.value)
    if phrase.startswith("key"):
        assert caught.value.line == 2  # the second 'unit', as the pure-Python loader marks it
