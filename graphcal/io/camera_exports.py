"""The refined camera of a results folder: a HALCON camera-parameter file and an OpenCV FileStorage YAML.

Written only when the calibration refined the camera (:mod:`graphcal.camera_changes`): the calibrated hand-eye pose
holds with this camera, not with the camera file the data set gave.

=====================  ==========================================================================================
file                   what reads it
=====================  ==========================================================================================
``camera_refined.dat`` HALCON ``read_cam_par`` (HALCON <= 12's text layout, metres), graphcal's ``halcon_dat``
``camera_refined.yaml`` ``cv2.FileStorage``: ``camera_matrix`` (3 x 3, px), ``distortion_coefficients`` (1 x 5:
                       k1 k2 p1 p2 k3), ``image_width``, ``image_height`` (as OpenCV's calibration sample writes
                       them); graphcal's ``opencv_yaml``
=====================  ==========================================================================================

Each format holds the refined camera exactly when it has the camera's model: a HALCON camera in the ``.dat``, a
pinhole (OpenCV) camera in the ``.yaml``, a distortion-free camera in both. A HALCON camera with distortion gets the
``.yaml`` as the least-squares fit of OpenCV's model over the image (:func:`graphcal.cameras.camera_to_opencv`;
its comment and result.json give the fit's RMS pixel residual), written only when the fit is within
:data:`MAX_FIT_RESIDUAL_PX`. An OpenCV camera with distortion has no HALCON file (HALCON's models map distorted to
undistorted: a fit would be an approximation, and with a strong k3 a poor one). A telecentric camera has no OpenCV
form: only its ``.dat`` is written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from graphcal.cameras import PinholeCamera, camera_to_opencv
from graphcal.io.atomic import write_atomic
from graphcal.io.camera_files import format_cam_par_file

__all__ = [
    "REFINED_CAMERA_FILES",
    "MAX_FIT_RESIDUAL_PX",
    "RefinedCameraFile",
    "exact_camera_files",
    "refined_camera_files",
    "write_refined_camera",
]

#: Per format, the file the refined camera is written to.
REFINED_CAMERA_FILES = {"halcon": "camera_refined.dat", "opencv": "camera_refined.yaml"}
#: A fit of the other model is written only when it reproduces the refined camera to this RMS over the image [px]
#: (a tenth of a good detection's noise); a worse one would move the marks more than the calibration's own error.
MAX_FIT_RESIDUAL_PX = 0.05


@dataclass(frozen=True)
class RefinedCameraFile:
    """One file of the refined camera.

    Attributes
    ----------
    name : str
        The file name (:data:`REFINED_CAMERA_FILES`).
    format : {'halcon', 'opencv'}
    text : str
    exact : bool
        The file holds the refined camera itself; False: a fit of the file's model to it, or no file.
    residual_px : float or None
        The fit's RMS pixel residual over the image (0.0 when exact; None when the format has no model for the
        camera: a pinhole camera with distortion has no HALCON file).
    """

    name: str
    format: str
    text: str
    exact: bool
    residual_px: float | None

    @property
    def written(self) -> bool:
        """The file is written: exact, or a fit within :data:`MAX_FIT_RESIDUAL_PX`."""
        return self.exact or (self.residual_px is not None and self.residual_px <= MAX_FIT_RESIDUAL_PX)

    def as_dict(self) -> dict:
        """``file``, ``format``, ``written``, ``exact``, ``residual_px`` (what result.json records)."""
        return {
            "file": self.name,
            "format": self.format,
            "written": self.written,
            "exact": self.exact,
            "residual_px": self.residual_px,
        }


def _number(value: float) -> str:
    return repr(float(value) + 0.0)  # the shortest decimal that reads back as the same double


def _opencv_matrix(name: str, m: np.ndarray) -> list[str]:
    rows, cols = m.shape
    data = ", ".join(_number(v) for v in m.reshape(-1))
    return [f"{name}: !!opencv-matrix", f"   rows: {rows}", f"   cols: {cols}", "   dt: d", f"   data: [ {data} ]"]


def _opencv_text(camera, header: list[str]) -> tuple[str, bool, float]:
    K, dist, residual = camera_to_opencv(camera)
    exact = isinstance(camera, PinholeCamera) or residual == 0.0
    lines = ["%YAML:1.0", "---"] + [f"# {line}" for line in header]
    if not exact:
        lines.append(
            f"# OpenCV's distortion model fitted to the refined {type(camera).__name__}: RMS {residual:.3g} px over "
            "the image (the HALCON file camera_refined.dat holds the camera itself)."
        )
    lines.append("# camera_matrix [px]; distortion_coefficients k1 k2 p1 p2 k3 (OpenCV's plumb bob).")
    lines += [f"image_width: {int(camera.width)}", f"image_height: {int(camera.height)}"]
    lines += _opencv_matrix("camera_matrix", np.asarray(K, dtype=float))
    lines += _opencv_matrix("distortion_coefficients", np.asarray(dist, dtype=float).reshape(1, -1))
    return "\n".join(lines) + "\n", exact, float(residual)


def _halcon_text(camera, header: list[str]) -> tuple[str, bool, float | None]:
    if isinstance(camera, PinholeCamera) and not camera._zero:
        # HALCON has no model for OpenCV's distortion; a fitted one (camera_from_opencv) costs scipy's import and,
        # with a strong k3, fits badly: not written (result.json says so), the .yaml holds the camera.
        return "", False, None
    comments = [f"# {line}" for line in header]
    # HALCON's reader skips comment lines; they go first, above its own header.
    return "\n".join(comments) + "\n" + format_cam_par_file(camera), True, 0.0


def exact_camera_files(camera) -> tuple[str, ...]:
    """The files of :func:`write_refined_camera` that hold ``camera`` itself (not a fit of the other model): the
    OpenCV file for a pinhole camera with distortion, HALCON's for HALCON's other models, both for a pinhole
    camera without distortion. Decided by the model alone, before anything is written."""
    if isinstance(camera, PinholeCamera):
        if camera.has_distortion:
            return (REFINED_CAMERA_FILES["opencv"],)
        return (REFINED_CAMERA_FILES["halcon"], REFINED_CAMERA_FILES["opencv"])
    return (REFINED_CAMERA_FILES["halcon"],)


def refined_camera_files(camera, header: list[str]) -> list[RefinedCameraFile]:
    """The refined camera's files (HALCON first), not yet written.

    Parameters
    ----------
    camera : CameraModel
        The refined camera (:func:`graphcal.camera_changes.refined_camera`).
    header : list of str
        Comment lines each file starts with (without a comment sign).
    """
    files = []
    text, exact, residual = _halcon_text(camera, header)
    files.append(RefinedCameraFile(REFINED_CAMERA_FILES["halcon"], "halcon", text, exact, residual))
    if not camera.is_telecentric:
        text, exact, residual = _opencv_text(camera, header)
        files.append(RefinedCameraFile(REFINED_CAMERA_FILES["opencv"], "opencv", text, exact, residual))
    return files


def write_refined_camera(folder: Path, camera, header: list[str]) -> list[RefinedCameraFile]:
    """Write the refined camera's files into ``folder`` (an existing, fresh folder), each atomically.

    Returns every file considered (:class:`RefinedCameraFile`, names relative to ``folder``): a fit of the other
    model worse than :data:`MAX_FIT_RESIDUAL_PX` is not written (``written`` False; result.json says so).
    """
    files = refined_camera_files(camera, header)
    for f in files:
        if f.written:
            write_atomic(Path(folder) / f.name, f.text, parameter="--out")
    return files
