"""What the new-user trials of the stream features found (issue 18 follow-ups, session 7), against synthetic
streams with known truth (graphcal.streams.simulate, graphcal.streams.simulate_images)."""

from __future__ import annotations

import pytest

from graphcal.errors import InputError
from graphcal.streams import coarse_offset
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


def test_a_search_range_beyond_the_overlap_is_refused_with_one_that_works() -> None:
    s = _STREAMS
    with pytest.raises(InputError) as err:
        coarse_offset(s.robot, s.target, (-100.0, 100.0))
    assert err.value.parameter == "search_range"
    text = err.value.problem
    assert "share less than half the shorter one" in text and "Search within [" in text
    suggested = [float(v) for v in text.split("Search within [", 1)[1].split("]", 1)[0].split(",")]
    found = coarse_offset(s.robot, s.target, tuple(suggested))
    assert abs(found.seconds - s.offset) < 5e-3
    # Ranges inside are searched as before; one that misses the recordings altogether is another epoch.
    assert abs(coarse_offset(s.robot, s.target, (-1.0, 1.0)).seconds - s.offset) < 5e-3
    with pytest.raises(InputError, match="different epochs"):
        coarse_offset(s.robot, s.target, (500.0, 600.0))
