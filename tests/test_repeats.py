"""Images that repeat a pose (graphcal.repeats): robot poses within the robot's repeatability, identical files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from graphcal.errors import InputError
from graphcal.pose import rotation_about_axis
from graphcal.repeats import REPEAT_ROTATION, REPEAT_TRANSLATION, Repeats, find_repeats, repeat_diagnostics
from graphcal.synthetic import make_scene


def _poses(indices, seed=1):
    """Robot poses of a synthetic scene picked by ``indices`` (a manifest's ``indices`` that repeats numbers)."""
    scene = make_scene("moving", num_images=max(3, max(indices) + 1), pixel_noise=0.0, seed=seed)
    return scene.problem.base_H_tool[list(indices)].copy()


def _moved(pose, deg=0.0, mm=0.0):
    out = pose.copy()
    out[:3, :3] = out[:3, :3] @ rotation_about_axis(np.array([1.0, 2.0, 3.0]) / math.sqrt(14), math.radians(deg))
    out[:3, 3] += np.array([0.6, 0.0, 0.8]) * mm / 1000.0
    return out


def test_repeated_indices_give_their_groups():
    repeats = find_repeats(_poses([0, 0, 0, 0, 1, 1, 1, 2, 2]))
    assert repeats.poses == ((0, 1, 2, 3), (4, 5, 6), (7, 8)) and repeats.files == ()
    assert repeats.groups == repeats.poses and bool(repeats)
    assert not find_repeats(_poses(range(9)))  # a healthy set: distinct poses


@pytest.mark.parametrize(
    "deg, mm, same",
    [
        (0.0, 0.0, True),
        (0.005, 0.03, True),  # within the repeatability: 0.01 deg and 0.05 mm
        (0.02, 0.0, False),
        (0.0, 0.1, False),
    ],
)
def test_near_identical_poses_within_the_robots_repeatability(deg, mm, same):
    poses = _poses([0, 1, 2])
    poses[2] = _moved(poses[0], deg, mm)
    assert find_repeats(poses).poses == (((0, 2),) if same else ())


def test_the_tolerances_are_the_documented_ones_and_can_be_given():
    assert math.isclose(math.degrees(REPEAT_ROTATION), 0.01) and math.isclose(REPEAT_TRANSLATION * 1000, 0.05)
    poses = _poses([0, 1])
    poses[1] = _moved(poses[0], 0.5, 2.0)
    assert find_repeats(poses).poses == ()
    loose = find_repeats(poses, rotation_tolerance=math.radians(1.0), translation_tolerance=0.003)
    assert loose.poses == ((0, 1),) and loose.translation_tolerance == 0.003
    with pytest.raises(InputError, match="translation_tolerance"):
        find_repeats(poses, translation_tolerance=-1.0)
    with pytest.raises(InputError, match="image_files"):
        find_repeats(poses, ["a.png"])


def test_identical_files_by_content(tmp_path: Path):
    files = []
    for k, content in enumerate([b"view A", b"view B", b"view A", b"view C"]):
        files.append(tmp_path / f"image-{k}.png")
        files[-1].write_bytes(content)
    files.append(files[1])  # the same path listed again
    repeats = find_repeats(_poses(range(5)), files)
    assert repeats.poses == () and repeats.files == ((0, 2), (1, 4)) and repeats.listed == ((1, 4),)
    found = repeat_diagnostics(repeats)
    assert [(d.code, d.severity, d.images) for d in found] == [("repeated-images", "error", (0, 2, 1, 4))]
    text = found[0].format(lambda i: f"image-{i}.png")
    assert text.startswith("2 groups of image files hold the same picture for different robot poses each: ")
    assert "image-0.png, image-2.png; image-1.png, image-4.png." in text


def test_a_missing_file_is_left_out(tmp_path: Path):
    (tmp_path / "a.png").write_bytes(b"x")
    repeats = find_repeats(_poses(range(2)), [tmp_path / "a.png", tmp_path / "gone.png"])
    assert repeats.files == ()


def test_diagnostics_name_the_groups_in_the_callers_numbers(tmp_path: Path):
    poses = _poses([0, 0, 1, 2, 2])
    files = [tmp_path / "a.png"] * 2 + [tmp_path / f"{k}.png" for k in "bcd"]
    for f in files:
        f.write_bytes(b"a" if f.name == "a.png" else f.name.encode())
    repeats = find_repeats(poses, files)
    found = repeat_diagnostics(repeats, images=[10, 11, 12, 13, 14])
    assert [d.code for d in found] == ["repeated-poses"]  # the file group (10, 11) is one of the pose groups
    d = found[0]
    assert d.severity == "error" and d.images == (10, 11, 13, 14)
    assert d.parameters["groups"] == [[10, 11], [13, 14]] and d.parameters["count"] == 2
    assert d.message.startswith(
        "2 groups of images repeat a robot pose each (within 0.05 mm and 0.01 deg, a robot's repeatability): "
        "10, 11 (one image file listed 2 times); 13, 14."
    )
    assert "manifest's indices" in d.message


def test_groups_join_both_kinds():
    repeats = Repeats(poses=((0, 1),), files=((1, 5), (7, 8)))
    assert repeats.groups == ((0, 1, 5), (7, 8))
    one = repeat_diagnostics(Repeats(poses=((2, 3, 4),)))
    assert one[0].message.startswith("Images 2, 3, 4 repeat one robot pose (within 0.05 mm and 0.01 deg")


def test_a_thousand_poses_compare_in_blocks():
    poses = np.repeat(_poses(range(10)), 100, axis=0)  # each pose 100 times
    repeats = find_repeats(poses)
    assert len(repeats.poses) == 10 and all(len(g) == 100 for g in repeats.poses)
