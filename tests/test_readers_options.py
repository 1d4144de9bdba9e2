"""Readers and options that refuse clearly (issue 14, item 6), where a row of the fault tables is not the right
shape: the size-limited reader, file-name patterns, the strict YAML/JSON parser, calibrate()'s option types, the
HALCON facade's control tuples and the memory of its NumErrors."""

from __future__ import annotations

import math
import os
import time
import tracemalloc
import warnings
from pathlib import Path

import numpy as np
import pytest
from _scenes import perturb

from graphcal import calibrate, halcon
from graphcal.datasets.patterns import parse_pattern
from graphcal.errors import FileFormatError, InputError
from graphcal.halcon.hand_eye import NumErrors
from graphcal.io import limits
from graphcal.io.limits import read_limited
from graphcal.io.yaml_text import parse_json, parse_yaml
from graphcal.pose import matrix_to_halcon_pose
from graphcal.problem import HandEyeProblem, PoseObservation
from graphcal.synthetic import make_scene


# ------------------------------------------------------------------------------------------------- read_limited
def test_a_device_is_read_to_the_limit_only():
    start = time.perf_counter()
    with pytest.raises(FileFormatError, match=r"/dev/zero: is larger than 64 MB, the limit for a data file"):
        read_limited("/dev/zero")
    assert time.perf_counter() - start < 5.0  # (64 MB of zeros: ~0.1 s here)


def test_a_regular_file_beyond_the_limit_is_refused_before_reading(tmp_path: Path, monkeypatch):
    big = tmp_path / "big.dat"
    with open(big, "wb") as fh:
        fh.truncate(3 * 1024 * 1024)
    monkeypatch.setitem(limits.SIZE_LIMITS, "text", 1024 * 1024)
    with pytest.raises(FileFormatError, match=r"big.dat: holds 3 MB: it is larger than 1 MB"):
        read_limited(big)
    small = tmp_path / "small.dat"
    small.write_bytes(b"x" * 1024 * 1024)  # exactly the limit: read
    assert len(read_limited(small)) == 1024 * 1024


def test_a_pipe_without_a_writer_reads_as_empty(tmp_path: Path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert read_limited(fifo) == b""


def test_missing_folder_and_non_path(tmp_path: Path):
    with pytest.raises(FileFormatError, match="nope: no such file"):
        read_limited(tmp_path / "nope")
    with pytest.raises(FileFormatError, match="is a folder, not a file"):
        read_limited(tmp_path)
    with pytest.raises(InputError, match="^path: must be a file path, got int"):
        read_limited(3)


# ------------------------------------------------------------------------------------------------- patterns
def _error(problem: str) -> InputError:
    return InputError("images", problem)


@pytest.mark.parametrize(
    "text, index, expected",
    [
        ("image-{i}.png", 7, "image-7.png"),
        ("image-{i}.png", "left_03", "image-left_03.png"),
        ("image-{i:03d}.png", 7, "image-007.png"),
        ("image-{i:03d}.png", 1234, "image-1234.png"),
        ("{i}/image-{i:02d}.png", 3, "3/image-03.png"),
        ("pose{{{i}}}.dat", 7, "pose{7}.dat"),
    ],
)
def test_pattern_fields(text, index, expected):
    pattern = parse_pattern(text, _error)
    assert pattern.fill(index, _error) == expected
    if isinstance(index, int):
        assert pattern.match(expected) == index


@pytest.mark.parametrize(
    "text, phrase",
    [
        ("image-{i}{0}.png", "'{0}' in 'image-{i}{0}.png' is not an allowed field"),
        ("image-{i.__class__}.png", "'{i.__class__}'"),
        ("image-{i:3}.png", "'{i:3}'"),
        ("image-{i!r}.png", "'{i!r}'"),
        ("image-{i", "'{i'"),
        ("image-}{i}.png", "single '}'"),
        ("image.png", "a pattern with {i}"),
    ],
)
def test_pattern_refusals(text, phrase):
    with pytest.raises(InputError) as info:
        parse_pattern(text, _error)
    assert str(info.value).startswith("images: ") and phrase in str(info.value)


def test_pattern_never_evaluates_the_index():
    class Loud(int):
        def __format__(self, spec):  # str.format would call this
            raise AssertionError("evaluated")

    assert parse_pattern("image-{i:02d}.png", _error).fill(Loud(4), _error) == "image-04.png"
    with pytest.raises(InputError, match="needs integers >= 0, got 'x'"):
        parse_pattern("image-{i:02d}.png", _error).fill("x", _error)
    with pytest.raises(InputError, match="must be an integer or a string, got True"):
        parse_pattern("image-{i}.png", _error).fill(True, _error)
    # A padded number is not an unpadded index: image-01.png is not {i} = 1.
    assert parse_pattern("image-{i}.png", _error).match("image-01.png") is None


# ------------------------------------------------------------------------------------------------- YAML and JSON
def test_duplicate_keys_are_refused_at_every_depth_merges_are_not():
    where = Path("m.yaml")
    with pytest.raises(FileFormatError, match=r"m.yaml, line 3: .*key 'unit' is given twice \(first on line 2\)"):
        parse_yaml("robot_poses:\n  unit: m\n  unit: mm\n", where)
    merged = parse_yaml("base: &b {unit: m, format: x}\nrobot_poses:\n  <<: *b\n  unit: mm\n", where)
    assert merged["robot_poses"] == {"unit": "mm", "format": "x"}
    with pytest.raises(FileFormatError, match="is given twice"):
        parse_json('{"setup": "moving", "setup": "stationary"}', Path("m.json"))
    with pytest.raises(FileFormatError, match="NaN is not a JSON number"):
        parse_json('{"square": NaN}', Path("m.json"))


def test_yaml_12_numbers_are_numbers():
    data = parse_yaml("a: 1e-3\nb: 25e3\nc: 2.5e-2\nd: 12\ne: 1e\nf: '1e3'\n", Path("m.yaml"))
    assert data == {"a": 0.001, "b": 25000.0, "c": 0.025, "d": 12, "e": "1e", "f": "1e3"}


def test_deep_nesting_is_an_error_not_a_crash():
    with pytest.raises(FileFormatError, match="m.yaml"):
        parse_yaml("a: " + "[" * 20000 + "]" * 20000 + "\n", Path("m.yaml"))
    with pytest.raises(FileFormatError, match="nested too deeply"):
        parse_json("[" * 200000 + "]" * 200000, Path("m.json"))


# ------------------------------------------------------------------------------------------------- calibrate()
@pytest.fixture(scope="module")
def problem():
    return make_scene("moving", num_images=6, seed=1).problem


@pytest.mark.parametrize(
    "options, parameter",
    [
        ({"pixel_sigma": "1"}, "pixel_sigma"),
        ({"pixel_sigma": True}, "pixel_sigma"),
        ({"start": [1]}, "start"),
        ({"hold": 5}, "hold"),
        ({"hold": {"base_H_cal": 5}}, "hold['base_H_cal']"),
        ({"hold_pose_types": [0]}, "hold_pose_types"),
        ({"optimizer": 3}, "optimizer"),
        ({"max_iterations": "10"}, "max_iterations"),
        ({"relative_tolerance": "x"}, "relative_tolerance"),
        ({"robust": 1}, "robust"),
        ({"robust_threshold": "2", "robust": "huber"}, "robust_threshold"),
        ({"robust_threshold": 2.0}, "robust_threshold"),
        ({"drop_outlier_images": "yes"}, "drop_outlier_images"),
        ({"pose_sigmas": 0.1}, "pose_sigmas"),
        ({"pose_sigmas": ("a", 0.001)}, "pose_sigmas[0]"),
        ({"robot_noise": 0.1}, "robot_noise"),
        ({"estimate_robot_noise": "no"}, "estimate_robot_noise"),
        ({"extensions": 5}, "extensions"),
        ({"extensions": [1]}, "extensions[0]"),
        ({"refine_intrinsics": 3}, "refine_intrinsics"),
        ({"intrinsics_sigmas": {"focus": "a"}}, "intrinsics_sigmas['focus']"),
        ({"model": None}, "model"),
    ],
)
def test_wrong_option_types_are_input_errors_naming_the_option(problem, options, parameter):
    with pytest.raises(InputError) as info:
        calibrate(problem, **options)
    assert info.value.parameter == parameter, str(info.value)


def test_mark_options_are_refused_for_pose_pairs():
    scene = make_scene("moving", num_images=6, seed=3)
    rng = np.random.default_rng(3)
    measured = [PoseObservation(perturb(c, 0.05, 0.05, rng)) for c in scene.cam_H_cal]
    pairs = HandEyeProblem("moving", None, measured, scene.problem.base_H_tool)
    with pytest.raises(InputError, match=r"^robust: .*pose pairs have no marks"):
        calibrate(pairs, robust="huber")
    with pytest.raises(InputError, match=r"^drop_outlier_images: .*pose pairs have no marks"):
        calibrate(pairs, drop_outlier_images=True)
    assert calibrate(pairs).converged  # (without them: calibrated)


# ------------------------------------------------------------------------------------------------- the facade
def _facade_args(seed: int = 9) -> dict:
    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=seed)
    obs = scene.problem.observations
    pts = np.concatenate([o.points_cal for o in obs])
    pix = np.concatenate([o.pixels for o in obs])
    rng = np.random.default_rng(seed)
    x_name, z_name = scene.problem.unknown_names
    return {
        "nx": list(pts[:, 0]),
        "ny": list(pts[:, 1]),
        "nz": list(pts[:, 2]),
        "nrow": list(pix[:, 1]),
        "ncol": list(pix[:, 0]),
        "m_points_of_image": [o.num_points for o in obs],
        "m_rel_poses": [v for m in scene.problem.chain_middles for v in matrix_to_halcon_pose(m, 0)],
        "base_start_pose": matrix_to_halcon_pose(perturb(scene.truth[z_name], 2.0, 10.0, rng), 0),
        "cam_start_pose": matrix_to_halcon_pose(perturb(scene.truth[x_name], 2.0, 10.0, rng), 0),
        "cam_param": scene.problem.camera.to_halcon("legacy"),
    }


def test_the_facade_takes_halcons_one_element_tuples():
    args = _facade_args()
    plain = halcon.hand_eye_calibration(**args, to_estimate="all", stop_criterion="CountIterations", max_iterations=20)
    tuples = halcon.hand_eye_calibration(
        **args, to_estimate=["all"], stop_criterion=["CountIterations"], max_iterations=[20], min_error=[0.0005]
    )
    assert tuples[0] == plain[0] and tuples[1] == plain[1] and list(tuples[2]) == list(plain[2])
    minimum = halcon.hand_eye_calibration(**args, stop_criterion=("MinError",), max_iterations=(20,), min_error=(1e-3,))
    assert minimum[2][-1] < 1e-3


@pytest.mark.parametrize(
    "options, parameter",
    [
        ({"to_estimate": None}, "to_estimate"),
        ({"to_estimate": [1]}, "to_estimate"),
        ({"max_iterations": [1, 2]}, "max_iterations"),
        ({"max_iterations": None}, "max_iterations"),
        ({"stop_criterion": None}, "stop_criterion"),
        ({"min_error": None}, "min_error"),
        ({"min_error": math.nan}, "min_error"),
    ],
)
def test_the_facade_names_a_wrong_control_parameter(options, parameter):
    with pytest.raises(InputError) as info:
        halcon.hand_eye_calibration(**_facade_args(), **options)
    assert info.value.parameter == parameter


def test_num_errors_memory_follows_the_iterations_done():
    args = _facade_args()
    halcon.hand_eye_calibration(**args, max_iterations=15)  # (warm the caches up)
    peaks = {}
    for count in (15, 10**8):
        tracemalloc.start()
        start = time.perf_counter()
        _, _, errors = halcon.hand_eye_calibration(**args, max_iterations=count)
        seconds = time.perf_counter() - start
        peaks[count] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert len(errors) == count + 1
        assert seconds < 10.0
    # The same iterations, the same memory: a list of 10**8 entries would be 800 MB (3.2 GB with the histories).
    assert peaks[10**8] < peaks[15] + 1024 * 1024, peaks
    assert errors[-1] == errors[10**8 // 2] == errors[-2]


def test_num_errors_is_a_sequence_equal_to_its_list():
    e = NumErrors([3.0, 2.0, 1.0], 6)
    assert len(e) == 6 and list(e) == [3.0, 2.0, 1.0, 1.0, 1.0, 1.0] and e == [3.0, 2.0, 1.0, 1.0, 1.0, 1.0]
    assert e[-1] == e[5] == 1.0 and e[0] == 3.0 and e[1:3] == [2.0, 1.0] and e[::-2] == [1.0, 1.0, 2.0]
    assert np.asarray(e).shape == (6,)
    with pytest.raises(IndexError):
        e[6]
    with pytest.raises(TypeError):
        e["a"]
    assert "3 more" in repr(NumErrors(range(20), 23)) and repr(e) == repr(list(e))


def test_count_iterations_still_warns_when_not_converged():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _, _, errors = halcon.hand_eye_calibration(**_facade_args(), max_iterations=1)
    assert len(errors) == 2
    assert any("in the points' length unit" in str(w.message) for w in caught)
