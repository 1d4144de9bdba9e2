"""What the new-user trials of the stream features found (issue 18 follow-ups, session 7), against synthetic
streams with known truth (graphcal.streams.simulate, graphcal.streams.simulate_images)."""

from __future__ import annotations

import numpy as np
import pytest

from graphcal.errors import InputError
from graphcal.streams import PoseStream, coarse_offset
from graphcal.streams.coarse import usable_offsets
from graphcal.streams.simulate import make_streams

_STREAMS = make_streams(4, duration=8.0, offset=0.07, robot_rate=60.0, camera_rate=15.0)


def test_usable_offsets_are_where_half_the_shorter_stream_overlaps() -> None:
    s = _STREAMS
    r0, r1, c0, c1 = s.robot.times[0], s.robot.times[-1], s.target.times[0], s.target.times[-1]
    lo, hi = usable_offsets(s.robot, s.target)
    half = 0.5 * min(r1 - r0, c1 - c0)
    for d in (lo, hi):  # the overlap at both ends is exactly half the shorter span
        assert min(r1, c1 - d) - max(r0, c0 - d) == pytest.approx(half, abs=1e-9)
    assert lo < s.offset < hi


def test_a_search_range_beyond_the_recording_is_refused_with_one_that_works() -> None:
    s = _STREAMS
    with pytest.raises(InputError) as err:
        coarse_offset(s.robot, s.target, (-100.0, 100.0))
    assert err.value.parameter == "search_range"
    text = err.value.problem
    assert "do not overlap at all" in text and "Search within [" in text
    suggested = tuple(float(v) for v in text.split("Search within [", 1)[1].split("]", 1)[0].split(","))
    assert suggested[0] >= usable_offsets(s.robot, s.target)[0] and suggested[1] <= usable_offsets(s.robot, s.target)[1]
    found = coarse_offset(s.robot, s.target, suggested)
    assert abs(found.seconds - s.offset) < 5e-3 and found.searched == found.search_range == suggested
    # A range partly beyond the half overlap is searched where the streams share half; one that misses the
    # recordings altogether is another epoch.
    lo, hi = usable_offsets(s.robot, s.target)
    found = coarse_offset(s.robot, s.target, (-4.5, 4.5))
    assert found.searched == (max(-4.5, lo), min(4.5, hi)) and abs(found.seconds - s.offset) < 5e-3
    assert np.min(found.lags) >= lo - 1e-12 and np.max(found.lags) <= hi + 5e-3
    with pytest.raises(InputError, match="different epochs"):
        coarse_offset(s.robot, s.target, (500.0, 600.0))


def test_one_bad_frame_in_a_short_image_stream_keeps_the_offset(tmp_path) -> None:
    """A 22-image stream (graphcal.streams.simulate_images) with one frame showing another frame's view (its PnP
    pose tens of degrees off, stamped as the frame it replaced): the frame is screened out as a jump, and the
    offset found within 3 of its sigmas and 1 ms of the truth. Before the screening, the coarse offset landed
    60-240 ms off and the fine fit kept the frame (sigma 32-64 ms) or stopped at the chain test."""
    import shutil

    from graphcal import load_dataset
    from graphcal.streams.simulate_images import write_image_stream_folder

    truth = write_image_stream_folder(tmp_path / "set", "moving", offset=0.04, seed=0)
    names = sorted((tmp_path / "set" / "images").iterdir())
    assert len(names) == 22
    shutil.copyfile(names[17], names[11])  # frame 11 shows frame 17's plate pose
    dataset = load_dataset(tmp_path / "set")
    a = dataset.time_alignment
    err = a.seconds - truth.offset
    assert abs(err) < 3 * a.sigma_seconds and abs(err) < 1e-3, (err, a.sigma_seconds)
    assert abs(a.pose_alignment.coarse.seconds - truth.offset) < 0.02
    assert a.reasons[11] == "jump" and [i for i, *_ in dataset.failures] == [11]
    assert "jumps away from its neighbours" in dataset.failures[0][2]


def test_the_bend_correction_removes_the_geodesic_error_on_a_10_hz_stream() -> None:
    """The same motion sampled at 10 Hz and at 1 kHz (make_streams draws the motion after the rates, so one seed
    gives one motion): the 10 Hz stream interpolated between its samples against the 1 kHz samples (their own
    geodesic error at 1 kHz is 1e4 times smaller: below 1e-7 m)."""
    kw = dict(duration=12.0, offset=0.0, camera_rate=30.0, rotation_speed=np.radians(60.0), translation_speed=0.5)
    slow = make_streams(5, robot_rate=10.0, **kw).robot
    fine = make_streams(5, robot_rate=1000.0, **kw).robot
    pick = np.arange(1000, len(fine) - 1000, 7)  # 1 s from the ends, between the 10 Hz samples
    t = fine.times[pick]
    errors = {}
    for corrected in (False, True):
        s = PoseStream(slow.times, slow.poses, "robot stream", corrected=corrected)
        got = s.interpolate(t)
        errors[corrected] = np.linalg.norm(got[:, :3, 3] - fine.poses[pick, :3, 3], axis=1)
    bend = PoseStream(slow.times, slow.poses).bend(t)[:, 1]
    # The geodesic cuts corners by about the bend the correction predicts; the correction removes most of it.
    assert np.max(errors[False]) > 1e-3
    assert np.median(np.abs(errors[False] - bend)) < 0.2 * np.median(bend)
    assert np.max(errors[True]) < 0.1 * np.max(errors[False])


def test_an_image_stream_on_a_10_hz_robot_stream_with_relaxed_limits_is_within_its_sigmas(tmp_path) -> None:
    """The trial's case: a 10 Hz robot stream, the interpolation limits widened to keep the images. With the
    geodesic alone this seed's cam_H_tool was 1.27 mm off against a sigma of 0.53 mm (the bias of cutting the
    path's corners); with the bend's correction it lies within 3 sigmas of the truth, every tangent component."""
    import json

    import yaml

    from graphcal.cli import EXIT_OK, main
    from graphcal.streams.image_pairs import _pose_delta
    from graphcal.streams.simulate_images import write_image_stream_folder

    truth = write_image_stream_folder(tmp_path / "set", "moving", offset=0.04, seed=0, robot_rate=10.0)
    manifest = yaml.safe_load((truth.folder / "graphcal.yaml").read_text())
    manifest["time_alignment"] = {
        "search_range": [-0.3, 0.3],
        "max_rotation_error_deg": 5,
        "max_translation_error": 0.05,
    }
    (truth.folder / "graphcal.yaml").write_text(yaml.safe_dump(manifest))
    argv = ["calibrate", str(truth.folder), "--out", str(tmp_path / "r"), "--no-report", "--no-cross-check"]
    assert main(argv + ["--quiet"]) == EXIT_OK
    doc = json.loads((tmp_path / "r" / "result.json").read_text())
    assert doc["time_offset"]["samples"] == {"total": 22, "used": 22}
    cov = doc["covariance"]
    sd = np.sqrt(np.diag(np.array(cov["tangent"])))
    for k, name in enumerate(cov["names"]):
        d = _pose_delta(np.asarray(doc["poses"][name]["matrix"]), truth.truth[name])
        assert np.all(np.abs(d) < 3 * sd[6 * k : 6 * k + 6]), (name, d / sd[6 * k : 6 * k + 6])
    err = doc["time_offset"]["seconds"] - truth.offset
    assert abs(err) < 3 * doc["time_offset"]["sigma_seconds"]


def test_jump_samples_finds_the_gross_poses_and_only_them() -> None:
    """A 15 Hz target stream (noise 0.1 deg / 0.5 mm) with poses replaced by others 20-40 deg off: one alone, two
    in a row, and the last sample; the screening names exactly those."""
    import gtsam

    from graphcal.streams.screening import jump_samples

    s = make_streams(6, duration=10.0, offset=0.0, robot_rate=60.0, camera_rate=15.0)
    assert len(jump_samples(s.target)) == 0
    poses = np.array(s.target.poses)
    bad = [20, 61, 62, len(poses) - 1]
    rng = np.random.default_rng(1)
    for k in bad:
        axis = rng.normal(size=3)
        turn = gtsam.Rot3.Expmap(np.radians(rng.uniform(20, 40)) * axis / np.linalg.norm(axis)).matrix()
        poses[k, :3, :3] = poses[k, :3, :3] @ turn
    stream = PoseStream(s.target.times, poses, "target stream")
    assert list(jump_samples(stream)) == bad
