"""The camera-file formats of a manifest's ``camera`` entry: which reader, and the image size where a file has none."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from graphcal.cameras import CameraModel, PinholeCamera, camera_from_halcon, camera_from_opencv
from graphcal.datasets import readers
from graphcal.datasets.keys import ManifestPlace, get_key
from graphcal.errors import FileFormatError, InputError
from graphcal.io.limits import read_image

__all__ = ["CAMERA_FORMATS", "CAMERA_MODELS", "camera_from_manifest"]

#: Camera formats: name -> what the file holds (docs/datasets.md, "Cameras").
CAMERA_FORMATS = {
    "halcon_dat": "HALCON camera-parameter text file (read_cam_par layout, HALCON <= 12), metres",
    "visp_xml": "ViSP camera XML (vpXmlParserCamera): px, py, u0, v0, kud (OpenCV k1)",
    "rct_intrinsics": "Robot Cal Tools intrinsics YAML: fx, fy, cx, cy, no distortion (size from the images)",
    "opencv_yaml": "OpenCV FileStorage with camera_matrix, distortion_coefficients, image_width, image_height",
    "inline": "K (3x3, pixels), dist (k1 k2 p1 p2 k3, optional), width, height in the manifest",
}
#: The ``camera.model`` a pinhole source can be converted to (HALCON's models via camera_from_opencv).
CAMERA_MODELS = ("pinhole", "division", "polynomial")


def camera_from_manifest(spec: dict, root: Path, where: ManifestPlace, image_names: list) -> CameraModel:
    """The camera of a manifest's ``camera`` entry.

    Parameters
    ----------
    spec : dict
        ``format`` and its keys (:data:`CAMERA_FORMATS`), optional ``model``.
    root : pathlib.Path
        Where relative paths start.
    where : ManifestPlace
    image_names : list of str
        The data set's images (relative to ``root``): the first readable one gives the size when the format
        has none and the manifest gives no ``width`` / ``height``.

    Returns
    -------
    CameraModel
        Pinhole (intrinsics in pixels), or HALCON's division / polynomial model (metres).
    """
    try:
        return _camera(spec, root, where, image_names)
    except FileFormatError as exc:
        if "camera." in exc.problem or "file" not in spec:
            raise
        # The reader names the file; the user edits the manifest's key.
        raise FileFormatError(exc.path, f"{exc.problem} (camera.file, format {spec['format']})", exc.line) from None


def _camera(spec: dict, root: Path, where: ManifestPlace, image_names: list) -> CameraModel:
    f = spec["format"]
    model = spec.get("model", "pinhole")
    if f == "halcon_dat":
        from graphcal.io.camera_files import read_halcon_cam_par_file

        path = root / get_key(spec, "file", where, "camera.", str)
        try:
            cam = camera_from_halcon(read_halcon_cam_par_file(path))
        except FileFormatError:
            raise
        except InputError as exc:
            raise FileFormatError(path, str(exc)) from None
        if model != "pinhole":
            raise where.error("camera.model", "a HALCON camera file is used with its own model (leave 'model' out)")
        return cam
    if f == "visp_xml":
        cam = readers.read_visp_camera_xml(
            root / get_key(spec, "file", where, "camera.", str),
            camera_name=spec.get("camera_name"),
            projection=spec.get("projection"),
        )
        K, dist, w, h = cam.K, cam.dist, cam.width, cam.height
    elif f == "rct_intrinsics":
        K = readers.read_rct_intrinsics(root / get_key(spec, "file", where, "camera.", str))
        dist = [0.0] * 5
        w, h = _image_size(spec, root, where, image_names)
    elif f == "opencv_yaml":
        path = root / get_key(spec, "file", where, "camera.", str)
        nodes = readers.read_opencv_matrices(path)
        kname, dname = spec.get("K", "camera_matrix"), spec.get("dist", "distortion_coefficients")
        if kname not in nodes:
            raise FileFormatError(path, f"has no node {kname!r} (the 3x3 camera matrix)")
        K = np.asarray(nodes[kname], dtype=float)
        dist = np.ravel(nodes.get(dname, np.zeros(5)))
        if "image_width" in nodes and "image_height" in nodes:
            w, h = int(nodes["image_width"]), int(nodes["image_height"])
        else:
            w, h = _image_size(spec, root, where, image_names)
    else:  # inline
        K = get_key(spec, "K", where, "camera.", list)
        dist = spec.get("dist", [0.0] * 5)
        w, h = _image_size(spec, root, where, image_names)
    try:
        if model == "pinhole":
            return PinholeCamera(K, dist, w, h)
        cam, _ = camera_from_opencv(K, dist, w, h, model=model)
        return cam
    except InputError as exc:
        raise where.error("camera", str(exc)) from None


def _image_size(spec: dict, root: Path, where: ManifestPlace, image_names: list) -> tuple[int, int]:
    if "width" in spec and "height" in spec:
        return int(spec["width"]), int(spec["height"])
    for name in image_names:
        p = root / name
        if p.is_file():
            img = read_image(p)
            if img is not None:
                return int(img.shape[1]), int(img.shape[0])
    raise where.error("camera.width", "and camera.height are required (no image could be read to take them from)")
