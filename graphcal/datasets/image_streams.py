"""Image-stream data sets: time-stamped images (stamps in their file names or in a table) and a time-stamped robot
stream on another clock.

The manifest's ``image_stream`` entry (:data:`IMAGE_STREAM_KEYS`; docs/datasets.md, "Streams of images") names the
images' folder, where their stamps come from and the stamps' unit. :func:`load_image_stream` reads the stamps,
detects the plate in every image, aligns the images' PnP plate poses with the robot stream
(:func:`graphcal.streams.image_pairs.align_images`) and gives a data set of images, each with the robot pose
interpolated at its aligned time; the images the interpolation cannot be trusted at are left out with the reason.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.datasets.keys import ManifestPlace
from graphcal.errors import FileFormatError, InputError, InputMistakeError
from graphcal.io.limits import read_text_limited

__all__ = [
    "IMAGE_STREAM_KEYS",
    "STAMP_UNITS",
    "DEFAULT_STAMP_PATTERN",
    "check_image_stream",
    "image_stamps",
    "load_image_stream",
]

#: The keys of a manifest's ``image_stream`` entry.
IMAGE_STREAM_KEYS = {
    "images": "REQUIRED: the images' folder (relative to the root)",
    "stamps": "'file_names' (default: the stamp is the file name, e.g. 1700000000123456789.png) or a CSV table "
    "file of (file name, stamp) rows",
    "unit": "REQUIRED: the stamps' unit, 's', 'ms', 'us' or 'ns' (the camera clock's)",
    "pattern": "optional, with stamps: file_names: a regular expression matching the whole file name whose group "
    "'time' is the stamp",
}
#: Seconds per unit of a stamp.
STAMP_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".pgm", ".ppm")
#: A stamp as ROS bag extractors (Kalibr's bagextractor, EuRoC/TUM-VI folders) and most recorders name the frames:
#: an integer (``1700000000123456789.png``) or a decimal number (``1700000000.123456.png``), then the image suffix.
DEFAULT_STAMP_PATTERN = r"(?P<time>\d+(?:\.\d+)?)\.(?:png|jpe?g|bmp|tiff?|pgm|ppm)"
_NUMBER = re.compile(r"[+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?$")


def check_image_stream(spec: Any, where: ManifestPlace) -> None:
    """Check a manifest's ``image_stream`` entry without touching files (keys, types, the unit, the pattern)."""
    if not isinstance(spec, Mapping):
        raise where.error("image_stream", f"must be a mapping of {', '.join(IMAGE_STREAM_KEYS)}, got {spec!r}")
    unknown = sorted(set(spec) - set(IMAGE_STREAM_KEYS))
    if unknown:
        raise where.error(f"image_stream.{unknown[0]}", f"is not a key (keys: {', '.join(IMAGE_STREAM_KEYS)})")
    if not isinstance(spec.get("images"), str) or not spec["images"]:
        raise where.error("image_stream.images", f"is required: the images' folder, got {spec.get('images')!r}")
    stamps = spec.get("stamps", "file_names")
    if not isinstance(stamps, str) or not stamps:
        raise where.error("image_stream.stamps", f"must be 'file_names' or a table file, got {stamps!r}")
    unit = spec.get("unit")
    if unit not in STAMP_UNITS:
        problem = "is required" if unit is None else f"must be one of {', '.join(STAMP_UNITS)}, got {unit!r}"
        raise where.error(
            "image_stream.unit",
            f"{problem}: the stamps' unit ('s', 'ms', 'us' or 'ns'; ROS extractors write nanoseconds) cannot be "
            "guessed safely",
        )
    if "pattern" in spec:
        if stamps != "file_names":
            raise where.error("image_stream.pattern", "applies to stamps: file_names only (a table gives the stamps)")
        _pattern(spec, where)


def _pattern(spec: Mapping, where: ManifestPlace) -> re.Pattern:
    text = spec.get("pattern", DEFAULT_STAMP_PATTERN)
    if not isinstance(text, str):
        raise where.error("image_stream.pattern", f"must be a regular expression, got {text!r}")
    try:
        pattern = re.compile(text, re.IGNORECASE)
    except re.error as exc:
        raise where.error("image_stream.pattern", f"{text!r} is not a regular expression: {exc}") from None
    if "time" not in pattern.groupindex:
        raise where.error("image_stream.pattern", f"{text!r} has no group named 'time': write (?P<time>...)")
    return pattern


def _seconds(text: str, unit: str) -> float | None:
    """The stamp ``text`` in seconds (None when it is not a number); integers are converted exactly before the
    single rounding to a float (a nanosecond stamp has 19 digits, more than a float holds)."""
    text = text.strip()
    if not _NUMBER.match(text):
        return None
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text) / round(1 / STAMP_UNITS[unit])
    value = float(text) * STAMP_UNITS[unit]
    return value if np.isfinite(value) else None


def _from_file_names(spec: Mapping, folder: Path, where: ManifestPlace) -> list[tuple[str, float]]:
    pattern = _pattern(spec, where)
    rows = []
    for f in sorted(folder.iterdir()):
        if not f.is_file() or f.suffix.lower() not in _IMAGE_SUFFIXES:
            continue
        m = pattern.fullmatch(f.name)
        t = _seconds(m.group("time"), spec["unit"]) if m and m.group("time") else None
        if t is None:
            raise FileFormatError(
                f,
                f"its name holds no time stamp (image_stream.pattern {pattern.pattern!r}"
                f"{' (the default)' if 'pattern' not in spec else ''}): name the images by their stamps, give a "
                "pattern whose group 'time' is the stamp, or move other images out of the folder",
            )
        rows.append((f.name, t))
    return rows


def _from_table(spec: Mapping, folder: Path, root: Path) -> list[tuple[str, float]]:
    """(file name, stamp) rows of a CSV table: two columns in either order (the stamp is the one that is a number),
    '#' comment lines (EuRoC's ``#timestamp [ns],filename``), an optional header line."""
    path = root / spec["stamps"]
    if not path.is_file():
        raise FileFormatError(path, "image_stream.stamps: no such table of image stamps")
    _, text = read_text_limited(path)
    rows: list = []
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = [f.strip() for f in re.split(r"[,;\t]", line)]
        if len(fields) != 2:
            raise FileFormatError(path, f"has {len(fields)} columns, expected 2 (file name, stamp)", number)
        stamps = [_seconds(f, spec["unit"]) for f in fields]
        if stamps[0] is None and stamps[1] is None:
            if not rows and number == _first_line(text):
                continue  # a header
            raise FileFormatError(path, f"neither {fields[0]!r} nor {fields[1]!r} is a time stamp", number)
        k = 1 if stamps[1] is not None and stamps[0] is None else 0
        name, t = fields[1 - k], stamps[k]
        if not (folder / name).is_file():
            raise FileFormatError(path, f"names {name!r}, which is not in {folder}", number)
        if rows and t <= rows[-1][1]:
            raise FileFormatError(
                path,
                f"stamps must increase down the table: {name!r} ({t:.6f} s) does not come after {rows[-1][0]!r} "
                f"({rows[-1][1]:.6f} s); sort the table, or remove repeated rows",
                number,
            )
        rows.append((name, t))
    return rows


def _first_line(text: str) -> int:
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip() and not line.strip().startswith("#"):
            return number
    return 0


def image_stamps(spec: Mapping, root: Path, where: ManifestPlace) -> tuple[list[str], np.ndarray]:
    """The images of an ``image_stream`` entry in stamp order: paths relative to ``root`` and (M,) stamps, s.

    Raises
    ------
    FileFormatError
        No such folder or table, an image whose name holds no stamp, a table line that does not parse or names a
        missing image, stamps that repeat (or, down a table, decrease), fewer than 3 images.
    """
    folder = root / spec["images"]
    if not folder.is_dir():
        raise where.error("image_stream.images", f"{folder} is not a folder")
    from_names = spec.get("stamps", "file_names") == "file_names"
    rows = _from_file_names(spec, folder, where) if from_names else _from_table(spec, folder, root)
    source = f"the file names in {folder}" if from_names else str(root / spec["stamps"])
    if len(rows) < 3:
        raise where.error("image_stream", f"{source} give {len(rows)} time-stamped images, at least 3 are needed")
    rows.sort(key=lambda r: r[1])
    t = np.array([r[1] for r in rows])
    same = np.flatnonzero(np.diff(t) <= 0)
    if len(same):
        a, b = rows[same[0]], rows[same[0] + 1]
        raise where.error(
            "image_stream.stamps",
            f"{a[0]!r} and {b[0]!r} have the same stamp ({a[1]:.9f} s, from {source}): two images of one instant "
            "cannot both be right; remove one",
        )
    prefix = Path(spec["images"])
    return [(prefix / r[0]).as_posix() for r in rows], t


def _check_overlap(t_images: np.ndarray, t_robot: np.ndarray, options, spec: Mapping, where: ManifestPlace) -> None:
    """The image stamps must overlap the robot stream at some offset in the search range."""
    lo, hi = options.search_range
    overlap = min(t_images[-1] - lo, t_robot[-1]) - max(t_images[0] - hi, t_robot[0])
    if overlap > 0:
        return
    ratio = np.median(np.abs(t_images)) / max(np.median(np.abs(t_robot)), 1e-30)
    hint = (
        f" The stamps differ by a factor {ratio:.3g}: is image_stream.unit ({spec['unit']!r}) right? The robot "
        "stream's time column is read in seconds (robot_poses has no unit for it): convert a column in ns, us or ms"
        if ratio > 100 or ratio < 0.01
        else " Are the clocks on different epochs? Move time_alignment.search_range to the offset between them"
    )
    raise where.error(
        "image_stream",
        f"the images' stamps ({t_images[0]:.3f} ... {t_images[-1]:.3f} s, span {t_images[-1] - t_images[0]:.3g} s) "
        f"and the robot stream's (robot_poses, {t_robot[0]:.3f} ... {t_robot[-1]:.3f} s, span "
        f"{t_robot[-1] - t_robot[0]:.3g} s) do not overlap at any offset in "
        f"time_alignment.search_range [{lo:g}, {hi:g}] s.{hint}",
    )


def load_image_stream(m: dict, root: Path, where: ManifestPlace, progress, base_H_tool, t_robot, **dataset_fields):
    """The data set of an image stream (``m['image_stream']``) and a time-stamped robot stream.

    Parameters
    ----------
    m : dict
        The checked manifest.
    root : pathlib.Path
    where : ManifestPlace
    progress : callable(index, count, name) or None
    base_H_tool : (N, 4, 4) float
        The robot stream, metres.
    t_robot : (N,) float or None
        Its stamps, s (robot clock).
    dataset_fields
        The :class:`Dataset` fields the caller read (name, start, reference).

    Returns
    -------
    Dataset
        Every image in stamp order with its robot pose interpolated at its aligned time; ``time_alignment`` the
        :class:`graphcal.streams.image_pairs.ImageAlignment`; the images left out in ``failures`` with the
        reason.
    """
    from graphcal.datasets.camera_formats import camera_from_manifest
    from graphcal.datasets.dataset import Dataset
    from graphcal.datasets.detection import detect_all, refuse_a_camera_of_another_size
    from graphcal.datasets.stream_mistakes import check_stream_chain
    from graphcal.datasets.streams import alignment_options
    from graphcal.datasets.targets import make_target
    from graphcal.streams import PoseStream
    from graphcal.streams.image_pairs import IMAGE_REASONS, align_images

    spec = m["image_stream"]
    if t_robot is None:
        raise where.error(
            "robot_poses",
            "an image stream needs a time-stamped robot stream (csv_position_quaternion with time_column: true, "
            "or a ROS pose stream with stamps)",
        )
    options = alignment_options(m.get("time_alignment"), where)
    names, t_images = image_stamps(spec, root, where)
    try:
        robot = PoseStream(np.asarray(t_robot, dtype=float), base_H_tool, "robot stream")
    except InputError as exc:
        raise where.error("robot_poses", f"{exc.parameter}: {exc.problem}") from None
    _check_overlap(t_images, robot.times, options, spec, where)
    camera = camera_from_manifest(m["camera"], root, where, names)
    target = make_target(m["target"], root, where)
    previews: list = []
    observations, failures = detect_all(names, root, camera, target, progress, previews)
    refuse_a_camera_of_another_size(failures, len(names), m["camera"], where)

    def check_chain(robot, stream, offset, used):  # the usual input mistakes, on the PnP poses at the coarse offset
        check_stream_chain(m["setup"], robot, stream, offset, used, m, where, target_key="image_stream")

    try:
        aligned = align_images(m["setup"], robot, t_images, observations, camera, options, check_chain)
    except InputMistakeError:
        raise
    except InputError as exc:
        key = {"search_range": "time_alignment.search_range", "streams": "time_alignment"}.get(
            exc.parameter, "image_stream"
        )
        raise where.error(key, exc.problem) from None
    failures = list(failures)
    kept = set(int(i) for i in aligned.used)
    for i, why in enumerate(aligned.reasons):
        if why not in (None, "not found") and i not in kept:
            failures.append((i, names[i], f"image stream: {IMAGE_REASONS[why]}"))
            observations[i] = None
            previews[i] = None
    failures.sort(key=lambda f: f[0])
    return Dataset(
        folder=root,
        setup=m["setup"],
        camera=camera,
        target=target,
        image_names=names,
        base_H_tool=aligned.base_H_tool,
        observations=observations,
        failures=failures,
        manifest=m,
        previews=previews,
        time_alignment=aligned,
        **dataset_fields,
    )
