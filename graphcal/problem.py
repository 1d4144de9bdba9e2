"""What a hand-eye calibration is given: the setup, the camera, one observation per image, the robot poses.

Two setups, named by what moves:

``'moving'`` (eye-in-hand, HALCON's moving camera)
    The camera rides on the robot tool; the plate stands still in the base frame.
    Unknowns ``cam_H_tool`` and ``base_H_cal``; chain ``cam_H_cal_i = cam_H_tool @ tool_H_base_i @ base_H_cal``.
``'stationary'`` (eye-to-hand, HALCON's stationary camera)
    The camera stands still; the robot carries the plate.
    Unknowns ``cam_H_base`` and ``tool_H_cal``; chain ``cam_H_cal_i = cam_H_base @ base_H_tool_i @ tool_H_cal``.

Both are the same chain ``C_i = X @ A_i @ Z`` with a left unknown ``X`` (the camera's pose), a known middle
``A_i`` that changes per image, and a right unknown ``Z`` (the plate's pose). The robot poses are always given
here as ``base_H_tool`` (what controllers report). :class:`RobotChain` turns them into the middles, once: it is the
only code that knows that a moving camera's chain holds the robot pose inverted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from graphcal.cameras import CameraModel
from graphcal.errors import InputError
from graphcal.transforms import adjoints, as_transform, as_transforms, invert

__all__ = ["Observation", "PoseObservation", "HandEyeProblem", "RobotChain", "SETUPS", "unknown_names"]

SETUPS = ("moving", "stationary")

# Names of (left unknown X, right unknown Z) per setup, as the frames say.
_UNKNOWN_NAMES = {"moving": ("cam_H_tool", "base_H_cal"), "stationary": ("cam_H_base", "tool_H_cal")}


def unknown_names(setup: str) -> tuple[str, str]:
    """The names of the two unknowns (camera pose X, plate pose Z) for ``setup`` ('moving' or 'stationary')."""
    if setup not in _UNKNOWN_NAMES:
        raise InputError("setup", f"must be 'moving' or 'stationary', got {setup!r}")
    return _UNKNOWN_NAMES[setup]


@dataclass(frozen=True, eq=False)
class RobotChain:
    """The known part of the chain ``cam_H_cal_i = X @ A_i @ Z``: the robot poses and the middles they give.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
    base_H_tool : (M, 4, 4) float
        The robot poses as the controller reports them (tool in the base frame), the problem's length unit.

    Attributes
    ----------
    middles : (M, 4, 4) float
        ``A_i``: ``tool_H_base_i`` (the robot pose inverted) for a moving camera, ``base_H_tool_i`` for a
        stationary one. Read-only.
    """

    setup: str
    base_H_tool: np.ndarray
    middles: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        unknown_names(self.setup)
        robot = as_transforms(self.base_H_tool, "base_H_tool")
        robot.flags.writeable = False
        middles = np.array([invert(h) for h in robot]).reshape(-1, 4, 4) if self.moving else robot.copy()
        middles.flags.writeable = False
        object.__setattr__(self, "base_H_tool", robot)
        object.__setattr__(self, "middles", middles)

    @property
    def moving(self) -> bool:
        """True for a moving camera (eye-in-hand): the middles are the robot poses inverted."""
        return self.setup == "moving"

    def __len__(self) -> int:
        return len(self.base_H_tool)

    def subset(self, images: Sequence[int]) -> RobotChain:
        """The chain of the listed images (indices, in that order)."""
        # (Its poses and middles are this chain's, already checked and inverted: taken, not computed again.)
        idx = list(images)
        if idx == list(range(len(self.base_H_tool))):  # every image in order: this chain (frozen, read-only arrays)
            return self
        out = object.__new__(RobotChain)
        for name, value in (("base_H_tool", self.base_H_tool[idx]), ("middles", self.middles[idx])):
            value.flags.writeable = False
            object.__setattr__(out, name, value)
        object.__setattr__(out, "setup", self.setup)
        return out

    def middle_parts(self, base_H_tool: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (K, 3, 3) and translations (K, 3) of the middles of other robot poses (K, 4, 4), vectorised.

        For robot-pose variables, which change at every evaluation (noisy robot poses).
        """
        if self.moving:  # A = inv(T): [R^T, -R^T t]
            rot = np.ascontiguousarray(base_H_tool[:, :3, :3].transpose(0, 2, 1))
            return rot, -np.einsum("mij,mj->mi", rot, base_H_tool[:, :3, 3])
        return np.ascontiguousarray(base_H_tool[:, :3, :3]), np.ascontiguousarray(base_H_tool[:, :3, 3])

    def robot_tangent_map(self, plate_pose: np.ndarray, base_H_tool: np.ndarray) -> np.ndarray:
        """(K, 6, 6) ``d xi_C / d eps``: how a robot pose moved to ``T Exp(eps)`` moves ``C = X A Z``.

        ``xi_C`` is the right-perturbation tangent of ``C`` ([rot, trans], gtsam's order), ``plate_pose`` is Z
        (4, 4) and ``base_H_tool`` the robot poses T (K, 4, 4). Moving camera, ``A = inv(T)``:
        ``-Ad(inv(Z) T)``; stationary, ``A = T``: ``Ad(inv(Z))`` for every image.
        """
        z_inv = invert(plate_pose)
        if self.moving:
            return -adjoints(z_inv @ base_H_tool)
        return np.broadcast_to(adjoints(z_inv[None]), (len(base_H_tool), 6, 6))


@dataclass(frozen=True)
class Observation:
    """The marks of one image.

    Parameters
    ----------
    points_cal : (N, 3) float
        The plate's points in the plate (calibration object) frame, in the problem's length unit (metres in the
        Pythonic API).
    pixels : (N, 2) float
        Their measured image positions, pixels, as (x = column, y = row); (0, 0) is the centre of the top-left
        pixel. Row ``k`` of ``pixels`` belongs to row ``k`` of ``points_cal``. OpenCV's ``(N, 1, 2)`` corner
        arrays (``findChessboardCorners``, ``cornerSubPix``) are taken as they are.
    """

    points_cal: np.ndarray
    pixels: np.ndarray

    def __post_init__(self) -> None:
        if self.pixels is None:  # findChessboardCorners' (False, None): no marks, no observation
            raise InputError("pixels", f"is None: {_NO_DETECTION}")
        pts = _finite_array(self.points_cal, "points_cal", (None, 3))
        pix = _finite_array(_opencv_points(self.pixels), "pixels", (None, 2))
        if len(pix) == 0:
            raise InputError("pixels", f"has no rows (points_cal has {len(pts)}): {_NO_DETECTION}")
        if len(pts) != len(pix):
            raise InputError("pixels", f"has {len(pix)} rows but points_cal has {len(pts)}: row k of each is one mark "
                             "(a partial detection: the plate points of the marks found, in their order)")  # fmt: skip
        if len(pts) < 4:
            raise InputError("points_cal", f"an image needs at least 4 points, got {len(pts)}")
        pts.flags.writeable = False
        pix.flags.writeable = False
        object.__setattr__(self, "points_cal", pts)
        object.__setattr__(self, "pixels", pix)

    @property
    def num_points(self) -> int:
        """Number of marks (N)."""
        return len(self.points_cal)


@dataclass(frozen=True)
class PoseObservation:
    """An image (or a 3D sensor, or an external detector) that gives the plate pose instead of marks.

    Parameters
    ----------
    cam_H_cal : (4, 4) float or gtsam.Pose3
        The measured plate pose in the camera frame, translation in the problem's length unit (metres).
    """

    cam_H_cal: np.ndarray

    def __post_init__(self) -> None:
        h = as_transform(self.cam_H_cal, "cam_H_cal")
        h.flags.writeable = False
        object.__setattr__(self, "cam_H_cal", h)


@dataclass(frozen=True)
class HandEyeProblem:
    """A validated hand-eye calibration problem.

    Parameters
    ----------
    setup : {'moving', 'stationary'}
        'moving': camera on the robot (eye-in-hand); 'stationary': fixed camera, plate on the robot (eye-to-hand).
    camera : graphcal.cameras.CameraModel or None
        The (known) camera model; its length unit is the problem's (metres for HALCON cameras). None only when
        every observation is a PoseObservation.
    observations : sequence of Observation or PoseObservation
        One per image, in the order of ``base_H_tool``: the marks of the image, or its measured plate pose.
    base_H_tool : (M, 4, 4) float or sequence of gtsam.Pose3
        The robot's tool pose in the base frame for each image, as the controller reports it, translation in the
        problem's length unit (metres). Use :mod:`graphcal.robot` to build them from controller formats.
    image_names : sequence of str, optional
        How the user knows each image (a file name), one per observation; results and reports name images by
        them. Default: none (images are named by their index).
    """

    setup: str
    camera: CameraModel
    observations: tuple[Observation, ...]
    base_H_tool: np.ndarray
    image_names: tuple[str, ...] | None = None
    chain: RobotChain = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        unknown_names(self.setup)
        observations = tuple(self.observations)
        for i, obs in enumerate(observations):
            if obs is None:  # an image without a detection, kept in the list
                raise InputError(f"observations[{i}]", f"is None: {_NO_DETECTION}")
            if not isinstance(obs, (Observation, PoseObservation)):
                raise InputError(
                    f"observations[{i}]", f"must be an Observation or a PoseObservation, got {type(obs).__name__}"
                )
        has_marks = any(isinstance(o, Observation) for o in observations)
        if not isinstance(self.camera, CameraModel) and (has_marks or self.camera is not None):
            raise InputError("camera", f"must be a graphcal.cameras.CameraModel, got {type(self.camera).__name__}")
        if len(observations) < 3:
            raise InputError("observations", f"a hand-eye calibration needs at least 3 images, got {len(observations)}")
        _marks_outside(self.camera, observations)
        chain = RobotChain(self.setup, self.base_H_tool)
        if len(chain) != len(observations):
            raise InputError("base_H_tool", f"has {len(chain)} poses but there are {len(observations)} observations")
        object.__setattr__(self, "observations", observations)
        object.__setattr__(self, "base_H_tool", chain.base_H_tool)
        object.__setattr__(self, "chain", chain)
        object.__setattr__(self, "image_names", _image_names(self.image_names, len(observations)))

    @property
    def num_images(self) -> int:
        """Number of images (M), with marks or pose observations."""
        return len(self.observations)

    # (Cached: the observations are a tuple of frozen records, and a calibration asks about 10 times.)
    @cached_property
    def mark_images(self) -> tuple[int, ...]:
        """Indices of the images observed through marks (Observation)."""
        return tuple(i for i, o in enumerate(self.observations) if isinstance(o, Observation))

    @cached_property
    def pose_images(self) -> tuple[int, ...]:
        """Indices of the images observed through a measured plate pose (PoseObservation)."""
        return tuple(i for i, o in enumerate(self.observations) if isinstance(o, PoseObservation))

    @property
    def unknown_names(self) -> tuple[str, str]:
        """``('cam_H_tool', 'base_H_cal')`` (moving camera) or ``('cam_H_base', 'tool_H_cal')`` (stationary)."""
        return unknown_names(self.setup)

    @property
    def chain_middles(self) -> np.ndarray:
        """(M, 4, 4) known middles ``A_i`` of the chain ``cam_H_cal_i = X @ A_i @ Z`` (:attr:`RobotChain.middles`).

        ``tool_H_base_i`` for a moving camera, ``base_H_tool_i`` for a stationary one.
        """
        return self.chain.middles

    def image_name(self, index: int) -> str:
        """How the user knows image ``index``: its name, or ``'image <index>'`` when the problem has none."""
        return self.image_names[index] if self.image_names is not None else f"image {index}"

    def subset(self, images: Sequence[int]) -> HandEyeProblem:
        """The same problem with only the images whose indices are listed (in that order)."""
        idx = [int(i) for i in images]
        for i in idx:
            if not 0 <= i < self.num_images:
                raise InputError("images", f"index {i} is outside 0..{self.num_images - 1}")
        names = None if self.image_names is None else [self.image_names[i] for i in idx]
        observations = [self.observations[i] for i in idx]
        if len(idx) < 3:  # (the constructor's refusal, with its message)
            return HandEyeProblem(self.setup, self.camera, observations, self.base_H_tool[idx], image_names=names)
        # Every other check of __post_init__ holds for images of a checked problem (their types, the camera, the
        # marks inside its image, the poses and their count): taken, not checked again; the chain's poses and
        # middles are this problem's (RobotChain.subset), the same values as those the constructor would give.
        out = object.__new__(HandEyeProblem)
        chain = self.chain.subset(idx)
        for name, value in (("setup", self.setup), ("camera", self.camera), ("observations", tuple(observations)),
                            ("base_H_tool", chain.base_H_tool), ("image_names", None if names is None else
                            tuple(names)), ("chain", chain)):  # fmt: skip
            object.__setattr__(out, name, value)
        return out


def _image_names(names, count: int) -> tuple[str, ...] | None:
    if names is None:
        return None
    if isinstance(names, str):
        raise InputError("image_names", f"must be a sequence of {count} names, got the string {names!r:.60}")
    names = tuple(names)
    if len(names) != count:
        raise InputError("image_names", f"must hold one name per observation ({count}), got {len(names)}")
    if not all(isinstance(n, str) for n in names):
        raise InputError("image_names", "must be strings")
    return names


# What to do with an image whose plate was not found (docs/python-api.md, "Images without a detection").
_NO_DETECTION = (
    "an image whose plate was not detected has no Observation; leave that image and its robot pose out of the "
    "problem (the observations and base_H_tool stay paired by position)"
)


def _opencv_points(value):
    """OpenCV's (N, 1, 2) point arrays as (N, 2): the middle axis of length 1 is OpenCV's channel layout, not data."""
    shape = np.shape(value) if isinstance(value, np.ndarray) else None
    if shape is not None and len(shape) == 3 and shape[1] == 1 and shape[2] == 2:
        return value.reshape(-1, 2)
    return value


def _marks_outside(problem_camera, observations) -> None:
    """Refuse an image more than a quarter of whose marks lie outside the camera's image (by more than 2 px): the
    camera belongs to another resolution (a binned or cropped camera file) or the marks to another camera; either
    would end in a failed or silently wrong calibration that blames the robot poses. A few marks outside are
    gross marks, which the calibration's screen finds and leaves out (an error diagnostic, not a refusal)."""
    width, height = getattr(problem_camera, "width", 0), getattr(problem_camera, "height", 0)
    if not (width and height):
        return
    margin = 2.0  # pixels beyond the image's edge (pixel centres at 0..width-1, their edges at -0.5, width-0.5)
    lo, hi = np.array([-0.5 - margin, -0.5 - margin]), np.array([width - 0.5 + margin, height - 0.5 + margin])
    for i, obs in enumerate(observations):
        if not isinstance(obs, Observation):
            continue
        out = np.any((obs.pixels < lo) | (obs.pixels > hi), axis=1)
        if out.sum() > max(2, obs.num_points // 4):
            far = obs.pixels[out]
            raise InputError(
                f"observations[{i}].pixels",
                f"{int(out.sum())} of {obs.num_points} marks lie outside the camera's {width} x {height} image "
                f"(x {far[:, 0].min():.1f}..{far[:, 0].max():.1f}, y {far[:, 1].min():.1f}..{far[:, 1].max():.1f}): "
                "is the camera for another resolution (binned, cropped), or are the marks another camera's?",
            )


def _finite_array(value, name: str, shape: tuple) -> np.ndarray:
    try:
        booleans = np.asarray(value).dtype == bool  # True/False would pass as 1/0 pixels or metres
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, f"must be numbers ({exc})") from None
    if booleans:
        raise InputError(name, "must be numbers, got booleans")
    if arr.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise InputError(name, f"must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0][0])
        hint = f": leave that mark out of pixels and points_cal (row {bad} of each)" if name == "pixels" else ""
        raise InputError(name, f"contains a non-finite value (row {bad}){hint}")
    return arr
