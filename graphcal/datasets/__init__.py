"""Data sets on disk: a folder of images, robot poses, a camera file and a target description, and its manifest.

A data set folder holds a manifest, ``graphcal.yaml`` (or ``graphcal.json``), that names everything a
calibration needs explicitly: the setup, the robot pose files with their format, unit and which transform they
hold, the camera, the target, the images in pairing order. :func:`load_dataset` reads it, runs the target
detection on every image (with a progress callback) and returns a :class:`Dataset`, whose
:meth:`Dataset.problem` is the :class:`graphcal.problem.HandEyeProblem` to calibrate. Images whose detection
fails (or that are missing) are reported by index and name in :attr:`Dataset.failures` and left out without
shifting the image/pose pairing.

``load_dataset(folder, manifest=...)`` applies a manifest kept elsewhere (a file or a dict; its relative paths
start at ``folder``) to a folder that has none. A folder without a manifest is recognised when it has the
layout of one of the formats graphcal reads and its files say everything a calibration needs (:func:`recognise`;
never by the folder's name): nothing is written into a read-only folder, and what the files do not say is named
in the error. :func:`write_manifest` writes a manifest out to start from. The schema is in docs/datasets.md and
in :data:`MANIFEST_SCHEMA`.

Modules: :mod:`~graphcal.datasets.schema` (keys, reading, checks), :mod:`~graphcal.datasets.loading`
(:func:`load_dataset`), :mod:`~graphcal.datasets.pairing`, :mod:`~graphcal.datasets.detection`,
:mod:`~graphcal.datasets.pose_formats`, :mod:`~graphcal.datasets.camera_formats`,
:mod:`~graphcal.datasets.targets` (plate kinds from :mod:`graphcal.plates.registry`),
:mod:`~graphcal.datasets.named_poses` (start guesses, references), :mod:`~graphcal.datasets.writer`,
:mod:`~graphcal.datasets.recognition`, and the third-party file readers in :mod:`graphcal.datasets.readers`.

Lengths are metres in everything returned; poses are (4, 4) arrays named by their frames (``base_H_tool`` maps
tool coordinates into the base frame).
"""

from typing import TYPE_CHECKING

from graphcal._lazy import lazy_names

# Each name imported from its module on first use (PEP 562): `graphcal convert` reads controller tables through
# graphcal.datasets.readers without loading the detection (OpenCV), the manifests' YAML or the plates
# (docs/architecture.md, "Imports follow the work").
_LAZY = {
    "CAMERA_FORMATS": "graphcal.datasets.camera_formats",
    "Dataset": "graphcal.datasets.dataset",
    "ProgressCallback": "graphcal.datasets.dataset",
    "load_dataset": "graphcal.datasets.loading",
    "reference_errors": "graphcal.datasets.named_poses",
    "POSE_FORMATS": "graphcal.datasets.pose_formats",
    "recognise": "graphcal.datasets.recognition",
    **dict.fromkeys(
        ("MANIFEST_NAMES", "MANIFEST_SCHEMA", "SCHEMA_VERSION", "check_manifest", "read_manifest"),
        "graphcal.datasets.schema",
    ),
    **dict.fromkeys(("TARGET_KINDS", "make_target"), "graphcal.datasets.targets"),
    "write_manifest": "graphcal.datasets.writer",
}

if TYPE_CHECKING:
    from graphcal.datasets.camera_formats import CAMERA_FORMATS
    from graphcal.datasets.dataset import Dataset, ProgressCallback
    from graphcal.datasets.loading import load_dataset
    from graphcal.datasets.named_poses import reference_errors
    from graphcal.datasets.pose_formats import POSE_FORMATS
    from graphcal.datasets.recognition import recognise
    from graphcal.datasets.schema import (
        MANIFEST_NAMES,
        MANIFEST_SCHEMA,
        SCHEMA_VERSION,
        check_manifest,
        read_manifest,
    )
    from graphcal.datasets.targets import TARGET_KINDS, make_target
    from graphcal.datasets.writer import write_manifest

__getattr__, __dir__ = lazy_names("graphcal.datasets", globals(), _LAZY)

__all__ = [
    "Dataset",
    "load_dataset",
    "read_manifest",
    "recognise",
    "write_manifest",
    "check_manifest",
    "reference_errors",
    "make_target",
    "MANIFEST_NAMES",
    "POSE_FORMATS",
    "CAMERA_FORMATS",
    "TARGET_KINDS",
    "MANIFEST_SCHEMA",
    "SCHEMA_VERSION",
    "ProgressCallback",
]
