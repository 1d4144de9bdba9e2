"""Compatibility module: data sets moved to :mod:`graphcal.datasets` (this module re-exports its names)."""

import warnings

from graphcal.datasets import (
    CAMERA_FORMATS,
    MANIFEST_NAMES,
    MANIFEST_SCHEMA,
    POSE_FORMATS,
    SCHEMA_VERSION,
    TARGET_KINDS,
    Dataset,
    ProgressCallback,
    check_manifest,
    load_dataset,
    make_target,
    read_manifest,
    recognise,
    reference_errors,
    write_manifest,
)

__all__ = [
    "Dataset",
    "load_dataset",
    "read_manifest",
    "recognise",
    "write_manifest",
    "check_manifest",
    "reference_errors",
    "MANIFEST_NAMES",
    "POSE_FORMATS",
    "CAMERA_FORMATS",
    "TARGET_KINDS",
    "MANIFEST_SCHEMA",
    "SCHEMA_VERSION",
    "ProgressCallback",
    "make_target",
]

warnings.warn(
    "graphcal.dataset moved to graphcal.datasets: import from graphcal.datasets (this alias goes in the next release)",
    DeprecationWarning,
    stacklevel=2,
)
