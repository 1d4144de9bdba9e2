"""Honest uncertainty on stream data (issue 18): the sandwich covariance over samples correlated in time
(graphcal.streams.uncertainty), the calibration's covariance replaced by it, and the blocked cross-check.

Truth: a linear least-squares model with known errors (white, or white plus AR(1)), many draws; synthetic streams
with a robot error that varies slowly along the path (graphcal.streams.simulate, ``robot_error``) and known hand-eye
poses and offset. The long statistical runs are in bench/streams.py.
"""

from __future__ import annotations

import gtsam
import numpy as np
import pytest

from graphcal.streams import AlignmentOptions, align_streams
from graphcal.streams.simulate import make_streams
from graphcal.streams.uncertainty import hac_covariance, sample_blocks, with_stream_covariance


def _linear_trials(rng, trials, k, rho, correlated):
    """Least squares ``y_i = J_i theta + e_i`` (K samples, 6 residuals and 3 parameters each, Jacobians varying
    slowly like a robot path's), ``e`` white plus a share ``correlated`` of AR(1) ``rho`` (unit variance each
    component, whitened). Returns (errors / reported sigma, reported / independent-samples sigma) per trial."""
    t = np.arange(k) / k
    jac = np.stack([np.stack([np.sin(2 * np.pi * (f + 1) * t + p) for f, p in zip(range(3), ph)], axis=1)
                    for ph in rng.uniform(0, 2 * np.pi, size=(6, 3))], axis=1)  # fmt: skip
    z, ratio = [], []
    for _ in range(trials):
        ar = np.zeros((k, 6))
        ar[0] = rng.normal(size=6)
        for i in range(1, k):
            ar[i] = rho * ar[i - 1] + np.sqrt(1 - rho**2) * rng.normal(size=6)
        e = np.sqrt(correlated) * ar + np.sqrt(1 - correlated) * rng.normal(size=(k, 6))
        h = np.einsum("kri,krj->ij", jac, jac)
        theta = np.linalg.solve(h, np.einsum("kri,kr->i", jac, e))  # the estimate's error (truth 0)
        residuals = e - np.einsum("kri,i->kr", jac, theta)
        c = hac_covariance(residuals, jac)
        z.append(theta / np.sqrt(np.diag(c.covariance)))
        ratio.append(np.sqrt(np.diag(c.covariance) / np.diag(c.white)))
    return np.array(z), np.array(ratio)


def test_white_errors_keep_the_independent_samples_sigmas():
    """No correlation: the sigmas are the Marginals' (median ratio within 3 %, every trial within 15 %)."""
    z, ratio = _linear_trials(np.random.default_rng(1), 60, 600, 0.0, 0.0)
    assert abs(np.median(ratio) - 1) < 0.03 and np.all(np.abs(ratio - 1) < 0.15), np.percentile(ratio, [0, 50, 100])
    assert 0.75 < np.mean(z**2) < 1.3  # (180 chi-square(1) draws: sd of the mean ~0.11)


def test_errors_correlated_in_time_get_sigmas_that_match_the_spread():
    """Half the error AR(1) with correlation length 20 samples, 600 samples: the independent-samples sigmas are
    ~6x too small; the reported ones match the actual spread (mean z^2 near 1: measured 1.0-1.2 over seeds, the
    estimator's own noise with ~15 effective samples making it a little above 1)."""
    z, ratio = _linear_trials(np.random.default_rng(2), 80, 600, 0.95, 0.5)
    assert np.median(ratio) > 3
    assert 0.7 < np.mean(z**2) < 1.6, np.mean(z**2, axis=0)
    assert 0.88 < np.mean(np.abs(z) < 2) <= 1.0


@pytest.fixture(scope="module")
def correlated():
    """A stream whose robot error (0.1 deg / 0.5 mm per component) varies over 1 s along the path."""
    s = make_streams(4, duration=16.0, offset=0.061, robot_rate=100.0, camera_rate=20.0,
                     robot_error=(np.radians(0.1), 5e-4), error_time=1.0)  # fmt: skip
    return s, align_streams(s.setup, s.robot, s.target, AlignmentOptions(search_range=(-0.5, 0.5)))


def test_a_stream_with_a_slowly_varying_robot_error_reports_it(correlated):
    s, a = correlated
    cov = a.covariance
    seconds = cov.correlation_samples / a.target_rate  # (the error's: 1 s)
    assert 0.3 < seconds < 5 and cov.correlated > 0.3, (seconds, cov.correlated)
    assert np.median(cov.variance_factors) > 4
    e = np.concatenate([gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(a.x) @ s.x)),
                        gtsam.Pose3.Logmap(gtsam.Pose3(np.linalg.inv(a.z) @ s.z)), [a.seconds - s.offset]])  # fmt: skip
    # One trial: the errors against the reported and the independent-samples sigmas (13 parameters).
    assert np.mean(e**2 / np.diag(cov.covariance)) < 4 < np.mean(e**2 / np.diag(cov.white))
    assert a.sigma_seconds > a.sigma_seconds_white
    record = a.as_dict()
    assert "pose_sigmas_with_correlation" not in record and record["correlated_share"] == cov.correlated


def test_the_calibration_reports_the_streams_covariance(correlated):
    import graphcal
    from graphcal.prediction import expected_pose_error

    s, a = correlated
    problem = graphcal.HandEyeProblem("moving", None, [graphcal.PoseObservation(c) for c in a.cam_H_target],
                                      a.base_H_tool)  # fmt: skip
    result = graphcal.calibrate(problem)
    honest = with_stream_covariance(result, a)
    assert honest.covariance.scale == "time-correlated"
    assert honest.covariance.components == ("pose_noise", "time_correlation", "time_offset")
    # Plate pose first in the record, X's block of the joint fit in rows 6..12 (same tangent: right perturbation).
    np.testing.assert_allclose(honest.covariance.tangent[6:12, 6:12], a.x_covariance, rtol=1e-9)
    np.testing.assert_allclose(honest.covariance.tangent[:6, :6], a.z_covariance, rtol=1e-9)
    assert np.all(honest.covariance.standard_deviations > 1.5 * result.covariance.standard_deviations)
    # What is derived from the covariance follows it: the expected error of a new pair grows.
    before, after = expected_pose_error(result, a.base_H_tool[0]), expected_pose_error(honest, a.base_H_tool[0])
    assert after[0] > before[0] and after[1] > before[1]


def test_blocks_are_longer_than_the_correlation(correlated):
    _, a = correlated
    blocks = sample_blocks(a.covariance)
    assert len(blocks) >= 4
    assert np.array_equal(np.concatenate(blocks), np.arange(len(a.used)))
    assert min(len(b) for b in blocks) >= 2 * a.covariance.correlation_samples
    short = sample_blocks(a.covariance, max_blocks=3)
    assert short == []


def test_the_command_line_cross_checks_stream_data_by_blocks(tmp_path):
    """Stream data get the blocked cross-check (not leave-one-out, which the pair count would skip), in result.json;
    the delete-a-block jackknife agrees with the reported sigmas."""
    import json

    from graphcal.cli import main
    from graphcal.streams.simulate import write_stream_folder

    s = make_streams(6, duration=14.0, offset=-0.042, robot_rate=100.0, camera_rate=20.0,
                     robot_error=(np.radians(0.1), 5e-4), error_time=0.5)  # fmt: skip
    folder = write_stream_folder(s, tmp_path / "streams")
    code = main(["calibrate", str(folder), "--out", str(tmp_path / "out"), "--no-report", "--json"])
    doc = json.loads((tmp_path / "out" / "result.json").read_text())
    assert code == 0, doc["verdict"]
    check = doc["cross_check"]
    assert check["ran"], check["reason"]
    loo = check["leave_one_out"]
    assert len(loo["blocks"]) >= 4 and loo["left_out"].startswith("contiguous blocks")
    assert loo["blocks"][0][0] == 0 and loo["blocks"][-1][1] == doc["num_images"] - 1
    assert 0.3 < loo["median_jackknife_ratio"] < 3, loo["jackknife_sigma_ratio"]
    assert not any("too small" in n for n in doc.get("notes", []))


def test_a_given_correlation_replaces_the_fitted_one(correlated):
    from graphcal.errors import InputError

    _, a = correlated
    cov = a.covariance
    same = cov.with_rho(cov.rho)
    np.testing.assert_allclose(same.covariance, cov.covariance, rtol=1e-9)  # (the same fit, the same sums)
    longer = cov.with_rho(1 - (1 - cov.rho) / 3)  # a three times longer correlation: larger variances
    assert np.all(np.diag(longer.covariance) > np.diag(cov.covariance))
    with pytest.raises(InputError, match=r"rho: must be in \[0, 1\), got 1.0"):
        cov.with_rho(1.0)


def test_hac_covariance_refuses_what_it_cannot_do():
    """A given correlation on too short a series, and a singular system, are errors naming what is wrong (not a
    silently ignored rho, not numpy's LinAlgError); exactly zero residuals are white, without a warning."""
    import warnings

    from graphcal.errors import InputError
    from graphcal.streams.uncertainty import hac_covariance

    rng = np.random.default_rng(0)
    j = rng.normal(size=(10, 6, 3))
    with pytest.raises(InputError, match="rho: needs at least 16 samples"):
        hac_covariance(rng.normal(size=(10, 6)), j, rho=0.9)
    with pytest.raises(InputError, match="streams: the 40 samples do not determine the 3 variables"):
        hac_covariance(rng.normal(size=(40, 6)), np.zeros((40, 6, 3)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cov = hac_covariance(np.zeros((40, 6)), rng.normal(size=(40, 6, 3)))
    assert cov.rho == 0.0 and np.all(np.isfinite(cov.covariance))
