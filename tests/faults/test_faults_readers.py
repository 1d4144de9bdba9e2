"""Fault classes of the readers and options (issue 14, item 6): every file read within a size limit, file-name
patterns without ``str.format``, numbers out of range, strict manifests, ``indices`` for every pose format,
options that would do nothing refused. One row per class, run through the command line."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from _faults import Fault, check_fault, ids

from graphcal.cli import EXIT_INPUT, EXIT_OK

MOVING = "moving"


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (old, path)
    path.write_text(text.replace(old, new))


def _line(path: Path, key: str, new: str) -> None:
    """Replace the line of a HALCON text file that starts with ``key``."""
    lines = path.read_text().splitlines()
    hits = [k for k, ln in enumerate(lines) if ln.startswith(key)]
    assert hits, (key, path)
    lines[hits[0]] = new
    path.write_text("\n".join(lines) + "\n")


def _calibrate(f: Path, setup: str = MOVING, *extra):
    return ["calibrate", f / setup, "--out", f / "r", "--no-report", *extra]


def _pose(f: Path, k: int = 2) -> Path:
    return f / MOVING / f"robot_poses/base_H_tool-{k}.dat"


def _manifest(f: Path) -> Path:
    return f / MOVING / "graphcal.yaml"


# ------------------------------------------------------------------------------------------------- size limits
def _camera_dev_zero(f: Path):
    cam = f / MOVING / "camera.dat"
    cam.unlink()
    cam.symlink_to("/dev/zero")
    return _calibrate(f)


def _descr_dev_zero(f: Path):
    descr = f / MOVING / "caltab.descr"
    descr.unlink()
    descr.symlink_to("/dev/zero")
    return _calibrate(f)


def _huge_pose_file(f: Path):
    os.truncate(_pose(f), 100 * 1024 * 1024)  # (sparse: no disk used)
    return _calibrate(f)


def _huge_manifest(f: Path):
    with open(_manifest(f), "a") as fh:
        fh.truncate(20 * 1024 * 1024)
    return _calibrate(f)


def _huge_images(f: Path):
    for k in (1, 2, 3, 4):
        os.truncate(f / MOVING / f"images/image-{k}.png", 600 * 1024 * 1024)
    return _calibrate(f)


def _pose_fifo(f: Path):
    _pose(f).unlink()
    os.mkfifo(_pose(f))  # no writer: read as empty, never blocks
    return _calibrate(f)


def _pose_folder(f: Path):
    _pose(f).unlink()
    _pose(f).mkdir()
    return _calibrate(f)


# ------------------------------------------------------------------------------------------------- patterns
def _pattern_positional(f: Path):
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i}{0}.png")
    return _calibrate(f)


def _pattern_attribute(f: Path):
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i}-{i.__class__.__name__}.png")
    return _calibrate(f)


def _pattern_unmatched_brace(f: Path):
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i}}.png")
    return _calibrate(f)


def _pattern_space_padded(f: Path):
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i:3}.png")
    return _calibrate(f)


def _pattern_zero_padded(f: Path):
    for k in range(1, 7):
        (f / MOVING / f"images/image-{k}.png").rename(f / MOVING / f"images/image-{k:03d}.png")
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i:03d}.png")
    return _calibrate(f)


def _pattern_padded_files_unpadded_field(f: Path):
    for k in range(1, 7):
        _pose(f, k).rename(f / MOVING / f"robot_poses/base_H_tool-{k:02d}.dat")
    _edit(_manifest(f), "indices: [1, 2, 3, 4, 5, 6]\n", "")
    return _calibrate(f)


def _pattern_string_index_padded(f: Path):
    _edit(_manifest(f), "images/image-{i}.png", "images/image-{i:03d}.png")
    _edit(_manifest(f), "indices: [1, 2, 3, 4, 5, 6]", "indices: [1, 2, three, 4, 5, 6]")
    return _calibrate(f)


# ------------------------------------------------------------------------------------------------- numbers
def _pose_translation_overflow(f: Path):
    _line(_pose(f), "t ", "t 1e308 1e308 1e308")
    return _calibrate(f)


def _pose_rotation_overflow(f: Path):
    _line(_pose(f), "r ", "r 1e308 0 0")
    return _calibrate(f)


def _pose_beyond_100_km(f: Path):
    _line(_pose(f), "t ", "t 1e6 0 0.5")
    return _calibrate(f)


def _mark_dist_overflow(f: Path):
    _edit(
        _manifest(f),
        "target: {kind: halcon_caltab, file: caltab.descr}",
        "target: {kind: halcon_caltab, x_num: 7, y_num: 7, mark_dist: 1e308, diameter_ratio: 0.5, unit: mm}",
    )
    return _calibrate(f)


def _mark_dist_zero(f: Path):
    _edit(
        _manifest(f),
        "target: {kind: halcon_caltab, file: caltab.descr}",
        "target: {kind: halcon_caltab, x_num: 7, y_num: 7, mark_dist: 0, diameter_ratio: 0.5, unit: mm}",
    )
    return _calibrate(f)


def _descr_overflow(f: Path):
    _line(f / MOVING / "caltab.descr", "o ", "o -1e308 1e308 1e308 -1e308")
    return _calibrate(f)


def _camera_focus_overflow(f: Path):
    _line(f / MOVING / "camera.dat", "Focus:foc:", "Focus:foc:\t1e308;")
    return _calibrate(f)


def _camera_width_overflow(f: Path):
    _line(f / MOVING / "camera.dat", "ImageWidth:imgw:", "ImageWidth:imgw:\t1e308;")
    return _calibrate(f)


def _camera_negative_focus(f: Path):
    _line(f / MOVING / "camera.dat", "Focus:foc:", "Focus:foc:\t-0.016;")
    return _calibrate(f)


def _inline_camera_overflow(f: Path):
    _edit(
        _manifest(f),
        "camera: {format: halcon_dat, file: camera.dat}",
        "camera: {format: inline, K: [[1e308, 0, 640], [0, 1e308, 512], [0, 0, 1]], width: 1280, height: 1024}",
    )
    return _calibrate(f)


# ------------------------------------------------------------------------------------------------- manifests
def _manifest_nul(f: Path):
    with open(_manifest(f), "ab") as fh:
        fh.write(b"notes: [a\0b]\n")
    return _calibrate(f)


def _manifest_duplicate_key(f: Path):
    with open(_manifest(f), "a") as fh:
        fh.write("setup: stationary\n")
    return _calibrate(f)


def _manifest_latin1(f: Path):
    with open(_manifest(f), "ab") as fh:
        fh.write("name: caf\xe9\n".encode("latin-1"))
    return _calibrate(f)


def _manifest_python_tag(f: Path):
    with open(_manifest(f), "a") as fh:
        fh.write("start: !!python/object/apply:os.system ['echo hi']\n")
    return _calibrate(f)


def _manifest_alias_bomb(f: Path):
    # 11 levels of 100 aliases each: 100^10 strings if expanded ("billion laughs"), 1100 aliases to refuse.
    lines = ['a0: &a0 ["lol"]']
    for k in range(1, 12):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 100) + "]")
    _manifest(f).write_text(_manifest(f).read_text() + "start:\n" + "\n".join("  " + ln for ln in lines) + "\n")
    return _calibrate(f)


def _two_manifests_differ(f: Path):
    import yaml

    data = yaml.safe_load(_manifest(f).read_text())
    data["setup"] = "stationary"
    (f / MOVING / "graphcal.json").write_text(json.dumps(data))
    return _calibrate(f)


def _two_manifests_agree(f: Path):
    import yaml

    data = yaml.safe_load(_manifest(f).read_text())
    (f / MOVING / "graphcal.json").write_text(json.dumps(data))
    return _calibrate(f)


def _manifest_empty(f: Path):
    _manifest(f).write_text("# nothing yet\n")
    return _calibrate(f)


def _manifest_list(f: Path):
    _manifest(f).write_text("- setup: moving\n")
    return _calibrate(f)


def _manifest_missing_robot_poses(f: Path):
    lines = [ln for ln in _manifest(f).read_text().splitlines() if not ln.startswith("robot_poses:")]
    _manifest(f).write_text("\n".join(lines) + "\n")
    return _calibrate(f)


def _manifest_robot_poses_wrong_type(f: Path):
    lines = _manifest(f).read_text().splitlines()
    lines = ["robot_poses: 5" if ln.startswith("robot_poses:") else ln for ln in lines]
    _manifest(f).write_text("\n".join(lines) + "\n")
    return _calibrate(f)


def _manifest_images_wrong_type(f: Path):
    _edit(_manifest(f), "images: images/image-{i}.png", "images: 5")
    return _calibrate(f)


def _indices_empty(f: Path):
    _edit(_manifest(f), "indices: [1, 2, 3, 4, 5, 6]", "indices: []")
    return _calibrate(f)


def _indices_bool(f: Path):
    _edit(_manifest(f), "indices: [1, 2, 3, 4, 5, 6]", "indices: [1, true, 3, 4, 5, 6]")
    return _calibrate(f)


# ------------------------------------------------------------------------------------------------- data files
def _pose_empty(f: Path):
    _pose(f).write_text("")
    return _calibrate(f)


def _pose_garbage(f: Path):
    _pose(f).write_bytes(bytes(range(256)) * 8)
    return _calibrate(f)


def _pose_truncated(f: Path):
    text = _pose(f).read_text()
    _pose(f).write_text(text[: text.index("\nt ")] + "\n")
    return _calibrate(f)


def _camera_garbage(f: Path):
    (f / MOVING / "camera.dat").write_bytes(np.random.default_rng(1).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    return _calibrate(f)


def _camera_hcpr(f: Path):
    (f / MOVING / "camera.dat").write_bytes(b"HCPR" + bytes(10) + b"\x08" + bytes(56))
    return _calibrate(f)


def _descr_mark_missing(f: Path):
    descr = f / MOVING / "caltab.descr"
    lines = descr.read_text().splitlines()
    marks = [k for k, ln in enumerate(lines) if ln[:1] in "-0123456789" and len(ln.split()) == 3]
    del lines[marks[-1]]
    descr.write_text("\n".join(lines) + "\n")
    return _calibrate(f)


# ------------------------------------------------------------------------------------------------- pose pairs
def _pose_pairs(f: Path, *, robot_rows=None, indices=None, target_format="json_4x4") -> Path:
    """A pose-pair set built from the demo's moving set: its robot poses and the reference's exact plate poses in
    the camera (perturbed by 0.05 deg / 0.05 mm), as json_4x4 (or opencv_yaml) files holding all poses."""
    import yaml

    from graphcal.io.pose_files import read_halcon_pose_file
    from graphcal.pose import invert, rotation_about_axis
    from graphcal.robot import from_halcon_pose

    src = f / MOVING
    manifest = yaml.safe_load((src / "graphcal.yaml").read_text())
    ref = {k: np.array(v["matrix"]) for k, v in manifest["reference"].items() if k != "source"}
    robot = [
        from_halcon_pose(read_halcon_pose_file(src / f"robot_poses/base_H_tool-{k}.dat"), unit="m") for k in range(1, 7)
    ]
    rng = np.random.default_rng(5)
    target = []
    for h in robot:
        c = ref["cam_H_tool"] @ invert(h) @ ref["base_H_cal"]
        c[:3, :3] = c[:3, :3] @ rotation_about_axis(rng.normal(size=3), np.radians(0.05))
        c[:3, 3] += rng.normal(scale=5e-5, size=3)
        target.append(c)
    out = f / "pairs"
    out.mkdir()
    rows = [h.tolist() for h in robot] if robot_rows is None else robot_rows([h.tolist() for h in robot])
    (out / "robot.json").write_text(json.dumps(rows))
    m = {
        "setup": "moving",
        "robot_poses": {"format": "json_4x4", "file": "robot.json", "unit": "m", "transform": "base_H_tool"},
        "target_poses": {"format": "json_4x4", "file": "target.json", "unit": "m", "transform": "cam_H_target"},
    }
    if target_format == "opencv_yaml":
        text = ["%YAML:1.0", "---", f"frameCount: {len(target)}"]
        for k, (h, c) in enumerate(zip(robot, target)):
            for name, mat in ((f"T1_{k}", h), (f"T2_{k}", c)):
                data = ", ".join(repr(float(v)) for v in np.ravel(mat))
                text += [f"{name}: !!opencv-matrix", "   rows: 4", "   cols: 4", "   dt: d", f"   data: [ {data} ]"]
        (out / "pairs.yml").write_text("\n".join(text) + "\n")
        m["robot_poses"] = {"format": "opencv_yaml", "file": "pairs.yml", "matrix": "T1_{i}", "unit": "m",
                            "transform": "base_H_tool"}  # fmt: skip
        m["target_poses"] = {"format": "opencv_yaml", "file": "pairs.yml", "matrix": "T2_{i}", "unit": "m",
                             "transform": "cam_H_target"}  # fmt: skip
    else:
        (out / "target.json").write_text(json.dumps([c.tolist() for c in target]))
    if indices is not None:
        m["indices"] = indices
    (out / "graphcal.yaml").write_text(yaml.safe_dump(m))
    return out


def _pairs_robust(f: Path):
    return ["calibrate", _pose_pairs(f), "--out", f / "r", "--no-report", "--robust", "huber"]


def _pairs_drop_outliers(f: Path):
    return ["calibrate", _pose_pairs(f), "--out", f / "r", "--no-report", "--drop-outlier-images"]


def _pairs_good(f: Path):
    return ["calibrate", _pose_pairs(f), "--out", f / "r", "--no-report"]


def _pairs_not_rigid(f: Path):
    def scaled(rows):
        rows[2] = (np.array(rows[2]) * np.diag([1.1, 1.1, 1.1, 1.0])).tolist()
        return rows

    return ["calibrate", _pose_pairs(f, robot_rows=scaled), "--out", f / "r", "--no-report"]


def _pairs_wrong_shape(f: Path):
    return ["calibrate", _pose_pairs(f, robot_rows=lambda rows: [r[:3] for r in rows]), "--out", f / "r"]


def _pairs_json_indices_count(f: Path):
    return ["calibrate", _pose_pairs(f, indices=[0, 1, 2, 3, 4]), "--out", f / "r", "--no-report"]


def _pairs_opencv_indices(f: Path):
    # indices select the nodes T1_{i}, T2_{i}: pairs 0..4 of the file's 6.
    return ["calibrate", _pose_pairs(f, indices=[0, 1, 2, 3, 4], target_format="opencv_yaml"), "--out", f / "r",
            "--no-report"]  # fmt: skip


def _pairs_opencv_missing_index(f: Path):
    return ["calibrate", _pose_pairs(f, indices=[0, 1, 2, 3, 9], target_format="opencv_yaml"), "--out", f / "r"]


def _robust_threshold_alone(f: Path):
    return _calibrate(f, MOVING, "--robust-threshold", "2")


FAULTS = [
    # size limits
    Fault(
        "a camera file pointed at /dev/zero", _camera_dev_zero, EXIT_INPUT, "FileFormatError", ("camera.dat", "64 MB")
    ),
    Fault(
        "a plate description pointed at /dev/zero",
        _descr_dev_zero,
        EXIT_INPUT,
        "FileFormatError",
        ("caltab.descr", "64 MB"),
    ),  # fmt: skip
    Fault("a 100 MB pose file", _huge_pose_file, EXIT_INPUT, "FileFormatError", ("base_H_tool-2.dat", "64 MB")),
    Fault("a 20 MB manifest", _huge_manifest, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "16 MB")),
    Fault("images beyond the image limit", _huge_images, EXIT_INPUT, "InputError", ("image-1.png", "512 MB")),
    Fault(
        "a pose file that is a pipe without a writer",
        _pose_fifo,
        EXIT_INPUT,
        "FileFormatError",
        ("base_H_tool-2.dat", "no 'f' line"),
    ),  # fmt: skip
    Fault("a pose file that is a folder", _pose_folder, EXIT_INPUT, "FileFormatError", ("base_H_tool-2.dat", "folder")),
    # patterns
    Fault(
        "a positional field in a pattern",
        _pattern_positional,
        EXIT_INPUT,
        "FileFormatError",
        ("graphcal.yaml", "images", "'{0}'", "{i:03d}"),
    ),  # fmt: skip
    Fault(
        "an attribute field in a pattern",
        _pattern_attribute,
        EXIT_INPUT,
        "FileFormatError",
        ("images", "{i.__class__.__name__}", "not an allowed field"),
    ),  # fmt: skip
    Fault(
        "an unmatched brace in a pattern",
        _pattern_unmatched_brace,
        EXIT_INPUT,
        "FileFormatError",
        ("images", "single '}'"),
    ),  # fmt: skip
    Fault("a space-padded field", _pattern_space_padded, EXIT_INPUT, "FileFormatError", ("images", "'{i:3}'")),
    Fault("a zero-padded field", _pattern_zero_padded, EXIT_OK, None, "tool_H_cam"),
    Fault(
        "zero-padded files, an unpadded field",
        _pattern_padded_files_unpadded_field,
        EXIT_INPUT,
        "FileFormatError",
        ("robot_poses.files", "{i:02d}"),
    ),  # fmt: skip
    Fault(
        "a string index for a padded field",
        _pattern_string_index_padded,
        EXIT_INPUT,
        "FileFormatError",
        ("indices", "'three'"),
    ),  # fmt: skip
    # numbers out of range
    Fault(
        "t 1e308 in a pose file",
        _pose_translation_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("base_H_tool-2.dat", "line 12", "1e308"),
    ),  # fmt: skip
    Fault(
        "r 1e308 in a pose file",
        _pose_rotation_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("base_H_tool-2.dat", "line 9", "out of range"),
    ),  # fmt: skip
    Fault("a pose 1000 km away", _pose_beyond_100_km, EXIT_INPUT, "FileFormatError", ("base_H_tool-2.dat", "100 km")),
    Fault("mark_dist: 1e308", _mark_dist_overflow, EXIT_INPUT, "FileFormatError", ("target.mark_dist", "100 m")),
    Fault("mark_dist: 0", _mark_dist_zero, EXIT_INPUT, "FileFormatError", ("target.mark_dist", "> 0")),
    Fault(
        "1e308 in a plate description",
        _descr_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("caltab.descr", "line", "out of range"),
    ),  # fmt: skip
    Fault(
        "Focus 1e308 in a camera file",
        _camera_focus_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("camera.dat", "focus", "not a lens"),
    ),  # fmt: skip
    Fault(
        "ImageWidth 1e308 in a camera file",
        _camera_width_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("camera.dat", "width", "at most"),
    ),  # fmt: skip
    Fault("a negative focal length", _camera_negative_focus, EXIT_INPUT, "FileFormatError", ("camera.dat", "Focus")),
    Fault(
        "an inline camera with fx 1e308",
        _inline_camera_overflow,
        EXIT_INPUT,
        "FileFormatError",
        ("graphcal.yaml", "camera", "not a lens"),
    ),  # fmt: skip
    # manifests
    Fault("a NUL byte in the manifest", _manifest_nul, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "NUL")),
    Fault(
        "a key given twice",
        _manifest_duplicate_key,
        EXIT_INPUT,
        "FileFormatError",
        ("graphcal.yaml", "'setup' is given twice", "line 4"),
    ),  # fmt: skip
    Fault("a manifest not in UTF-8", _manifest_latin1, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "UTF-8")),
    Fault(
        "a !!python/object tag", _manifest_python_tag, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "python/object")
    ),
    Fault("an alias bomb", _manifest_alias_bomb, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "aliases")),
    Fault(
        "graphcal.json contradicting graphcal.yaml",
        _two_manifests_differ,
        EXIT_INPUT,
        "FileFormatError",
        ("graphcal.json", "graphcal.yaml", "'setup'"),
    ),  # fmt: skip
    Fault("graphcal.json agreeing with graphcal.yaml", _two_manifests_agree, EXIT_OK, None, "tool_H_cam"),
    Fault("an empty manifest", _manifest_empty, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "is empty")),
    Fault("a manifest that is a list", _manifest_list, EXIT_INPUT, "FileFormatError", ("graphcal.yaml", "mapping")),
    Fault(
        "no robot_poses", _manifest_missing_robot_poses, EXIT_INPUT, "FileFormatError", ("robot_poses", "is required")
    ),  # fmt: skip
    Fault(
        "robot_poses of the wrong type",
        _manifest_robot_poses_wrong_type,
        EXIT_INPUT,
        "FileFormatError",
        ("robot_poses", "must be a dict"),
    ),  # fmt: skip
    Fault("images of the wrong type", _manifest_images_wrong_type, EXIT_INPUT, "FileFormatError", ("images", "got 5")),
    Fault("empty indices", _indices_empty, EXIT_INPUT, "FileFormatError", ("indices", "is empty")),
    Fault("a boolean index", _indices_bool, EXIT_INPUT, "FileFormatError", ("indices[1]", "True")),
    # data files
    Fault("an empty pose file", _pose_empty, EXIT_INPUT, "FileFormatError", ("base_H_tool-2.dat", "no 'f' line")),
    Fault("binary garbage as a pose file", _pose_garbage, EXIT_INPUT, "FileFormatError", "base_H_tool-2.dat"),
    Fault(
        "a truncated pose file", _pose_truncated, EXIT_INPUT, "FileFormatError", ("base_H_tool-2.dat", "no 't' line")
    ),
    Fault("binary garbage as a camera file", _camera_garbage, EXIT_INPUT, "FileFormatError", "camera.dat"),
    Fault("a binary HALCON 13 camera file", _camera_hcpr, EXIT_INPUT, "FileFormatError", ("camera.dat", "HCPR")),
    Fault(
        "a plate description missing a mark",
        _descr_mark_missing,
        EXIT_INPUT,
        "FileFormatError",
        ("caltab.descr", "48 marks"),
    ),  # fmt: skip
    # pose pairs and options
    Fault("a good pose-pair set", _pairs_good, EXIT_OK, None, '"used": 6'),
    Fault("--robust on pose pairs", _pairs_robust, EXIT_INPUT, "InputError", ("--robust", "no marks")),
    Fault(
        "--drop-outlier-images on pose pairs",
        _pairs_drop_outliers,
        EXIT_INPUT,
        "InputError",
        ("--drop-outlier-images", "no marks"),
    ),  # fmt: skip
    Fault(
        "--robust-threshold without --robust",
        _robust_threshold_alone,
        EXIT_INPUT,
        "InputError",
        ("robust_threshold", "--robust"),
    ),  # fmt: skip
    Fault("a non-rigid robot pose", _pairs_not_rigid, EXIT_INPUT, "FileFormatError", ("robot.json", "not orthonormal")),
    Fault("3 x 4 matrices for 4 x 4", _pairs_wrong_shape, EXIT_INPUT, "FileFormatError", ("robot.json", "4 x 4")),
    Fault(
        "indices that a json_4x4 file cannot select",
        _pairs_json_indices_count,
        EXIT_INPUT,
        "FileFormatError",
        ("indices", "5 indices", "6 poses"),
    ),  # fmt: skip
    Fault("indices selecting opencv_yaml nodes", _pairs_opencv_indices, EXIT_OK, None, '"used": 5'),
    Fault(
        "an index naming no opencv_yaml node",
        _pairs_opencv_missing_index,
        EXIT_INPUT,
        "FileFormatError",
        ("pairs.yml", "T1_9"),
    ),  # fmt: skip
]


@pytest.mark.parametrize("fault", FAULTS, ids=ids(FAULTS))
def test_fault(fault: Fault, folder: Path, capsys):
    check_fault(fault, folder, capsys)
