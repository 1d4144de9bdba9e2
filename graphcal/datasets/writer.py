"""Writing a manifest (a Dataset's, or a dict) as YAML or JSON, atomically."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from graphcal.datasets.dataset import Dataset
from graphcal.datasets.schema import MANIFEST_SCHEMA, SCHEMA_VERSION, check_manifest
from graphcal.errors import InputError
from graphcal.io.atomic import write_atomic

__all__ = ["write_manifest"]


def _plain(value: Any) -> Any:
    """Plain YAML/JSON values: numpy arrays and numbers to lists and floats, paths to str, '_' keys dropped."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items() if not str(k).startswith("_")}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_manifest(dataset_or_dict: Any, path: Any, *, overwrite: bool = False) -> Path:
    """Write a manifest (a Dataset's, or a dict) as YAML, or JSON when ``path`` ends in ``.json``.

    When a Dataset's manifest is written outside its folder, a ``root`` entry pointing at the data set's
    folder keeps the relative paths valid. The write is atomic (a temporary file, then ``os.replace``).

    Parameters
    ----------
    dataset_or_dict : Dataset or dict
    path : str or os.PathLike
        Target file (its folder must exist), e.g. ``folder / 'graphcal.yaml'``.
    overwrite : bool
        False (default): an existing file is never replaced (InputError).

    Returns
    -------
    pathlib.Path
    """
    target = Path(path)
    if isinstance(dataset_or_dict, Dataset):
        manifest = dict(dataset_or_dict.manifest)
        if target.parent.resolve() != dataset_or_dict.folder.resolve():
            manifest["root"] = str(dataset_or_dict.folder.resolve())
        elif "root" in manifest:
            manifest.pop("root")
    elif isinstance(dataset_or_dict, Mapping):
        manifest = dict(dataset_or_dict)
    else:
        raise InputError("dataset_or_dict", f"must be a Dataset or a dict, got {type(dataset_or_dict).__name__}")
    check_manifest(manifest)
    manifest["graphcal_dataset"] = SCHEMA_VERSION
    order = list(MANIFEST_SCHEMA)
    plain = _plain({k: manifest[k] for k in sorted(manifest, key=order.index)})
    if target.suffix.lower() == ".json":
        text = json.dumps(plain, indent=2) + "\n"
    else:
        text = "# graphcal data-set manifest (docs/datasets.md)\n" + yaml.safe_dump(
            plain, sort_keys=False, default_flow_style=None, width=110
        )
    return write_atomic(target, text, overwrite=overwrite)
