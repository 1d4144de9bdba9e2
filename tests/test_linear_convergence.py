"""A solve that converges linearly (large residuals) stops at max_iterations as converged when the rest of its
cost's fall is negligible (graphcal.engine.solve, _Loop._judge_creeping), and not otherwise."""

from __future__ import annotations

import re
import shutil
import warnings
from pathlib import Path

import numpy as np
from _scenes import pose_errors

import graphcal

_REPO = Path(__file__).resolve().parents[1]


def _franka_with_another_lens(data_dir: Path, tmp_path: Path):
    # visp_franka_eye_to_hand_2025 with the camera's focal lengths x 1.15 (a trial's camera file from another lens):
    # the camera is refined, its distortion terms correlate, and LM creeps (131 iterations to the 1e-12 tolerance).
    folder = tmp_path / "franka"
    shutil.copytree(data_dir / "visp_franka_eye_to_hand_2025", folder)
    xml = folder / "franka_camera.xml"
    text = xml.read_text()
    for tag in ("px", "py"):
        m = re.search(rf"<{tag}>([0-9.eE+-]+)</{tag}>", text)
        text = text.replace(m.group(0), f"<{tag}>{float(m.group(1)) * 1.15!r}</{tag}>")
    xml.write_text(text)
    manifest = _REPO / "examples" / "datasets" / "visp_franka_eye_to_hand_2025.yaml"
    return graphcal.load_dataset(folder, manifest).problem()


def test_a_creeping_solve_is_converged_at_max_iterations_when_the_rest_is_negligible(data_dir, tmp_path):
    problem = _franka_with_another_lens(data_dir, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        capped = graphcal.calibrate(problem)  # max_iterations = 100
        full = graphcal.calibrate(problem, max_iterations=300)
    assert full.converged and full.iterations > 100  # the strict tolerance needs more
    assert capped.converged and capped.iterations == 100, capped.stop_reason
    assert "falls by a factor" in capped.stop_reason
    assert not any(d.code == "not-converged" for d in capped.diagnostics)
    # Negligible indeed: the cost within 1e-6 of the minimum's, the poses within 1e-3 of their sigmas.
    cost_capped, cost_full = capped.iteration_stats[-1].cost, full.iteration_stats[-1].cost
    assert 0.0 <= cost_capped - cost_full <= 1e-6 * cost_full
    for name in full.poses:
        moved = pose_errors(capped.poses[name], full.poses[name])
        sd = full.covariance.tangent_standard_deviations
        block = slice(0, 6) if name == full.covariance.names[0] else slice(6, 12)
        assert moved[1] < 1e-3 * np.linalg.norm(sd[block][3:]), name


def test_a_solve_cut_short_far_from_its_minimum_is_not_converged(data_dir, tmp_path):
    # The same problem cut at 10 iterations: the cost still falls by much more than 1e-6 of itself.
    problem = _franka_with_another_lens(data_dir, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cut = graphcal.calibrate(problem, max_iterations=10)
    assert not cut.converged
    assert any(d.code == "not-converged" for d in cut.diagnostics)
