"""Planning from nothing: a rough setup (no images yet) gives the first poses.

A rough setup says what the planner needs to linearise: the camera model, the plate, the approximate hand-eye
pose and plate pose, and where the robot may go: a workspace box for the flange and a cone of flange
orientations around a nominal one. Its file (YAML, ``graphcal_plan: 1``; docs/planning.md) reads::

    graphcal_plan: 1
    setup: moving                                   # or stationary
    camera: {format: halcon_dat, file: camera.dat}  # as a data-set manifest's camera entry
    target: {kind: halcon_caltab, file: caltab.descr}   # as a manifest's target entry
    tool_H_cam: [0.03, -0.02, 0.08, 0, 0, 90, 0]    # moving: the camera in the tool (HALCON pose, m and deg)
    base_H_cal: [0.55, 0.10, 0.02, 180, 0, 30, 0]   # moving: the plate in the base
    # stationary: base_H_cam and tool_H_cal instead. A pose is a HALCON pose tuple (m, deg) or a 4 x 4 matrix (m).
    workspace: {min: [0.3, -0.2, 0.2], max: [0.8, 0.4, 0.7]}   # flange positions, base frame, metres
    orientation: {cone_deg: 40}                     # the tool z axis within 40 deg of the nominal one's
    #   nominal: a pose whose rotation is the nominal orientation (default: the square-on view's flange)
    poses: 12                                       # how many to plan
    pixel_sigma: 0.2                                # expected mark noise, px (default 0.2)
    robot_error: [0.02, 0.2]                        # expected per-image robot error, deg and mm (default none)

The candidates are plate-centred views (:func:`graphcal.planning.views.cone_views`: a 60 degree cone, 0.7-1.4 x
the nominal distance, any roll, the whole plate in the image with the constraints' margin), kept when the flange
is inside the box and its tool z axis within the cone (the roll about it is free: a 6-axis robot's last
joint); the greedy selection then picks the poses from nothing
(:mod:`graphcal.planning.greedy`, which regularises the first picks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from graphcal.errors import FileFormatError, InputError
from graphcal.planning.information import LinearModel
from graphcal.planning.objectives import plate_volume
from graphcal.planning.suggest import Plan, plan_from_model
from graphcal.planning.usability import Constraints, nominal_distance, plate_outline
from graphcal.planning.views import cone_views, robot_poses_of_views
from graphcal.planning.workspace import MAX_CELL_DISTANCE, Workspace, box_from_bounds, describe_box
from graphcal.transforms import invert

__all__ = ["RoughSetup", "read_rough_setup", "rough_setup_from_dict", "plan_first_poses", "CANDIDATE_VIEWS"]

#: Plate-centred views drawn for a rough setup (before the box and the cone filter them).
CANDIDATE_VIEWS = 4000
_VIEW_CONE_DEG = 60.0
#: Plausibility limits of a rough setup (metres): a hand-eye offset (tool_H_cam, tool_H_cal) longer than
#: MAX_HAND_EYE_OFFSET, a plate or camera farther than MAX_CELL_DISTANCE from the robot base, or a workspace
#: corner beyond it, is a unit mistake (millimetres where the file takes metres), not a cell.
MAX_HAND_EYE_OFFSET = 2.0


@dataclass(frozen=True)
class RoughSetup:
    """What planning from nothing starts from (lengths in metres, angles in radians).

    Attributes
    ----------
    model : LinearModel
        The camera, the plate's points, the approximate unknowns, the expected pixel and robot errors.
    plate : CalibrationObject
        The plate (for rendering what the camera should see).
    box : (2, 3) float
        The workspace box of the flange position: min and max corner, base frame.
    nominal : (3, 3) float
        The nominal flange orientation (``base_H_tool`` rotation).
    cone : float
        Largest angle between the tool z axis and the nominal one's, radians (any roll about it).
    count : int
        How many poses to plan.
    """

    model: LinearModel
    plate: Any
    box: np.ndarray
    nominal: np.ndarray
    cone: float
    count: int

    @property
    def workspace(self) -> Workspace:
        """The box and the cone, as one :class:`graphcal.planning.workspace.Workspace`."""
        return Workspace(self.box, self.nominal, self.cone)


#: The keys of a rough setup file (the module docstring; docs/planning.md).
ROUGH_SETUP_KEYS = ("graphcal_plan", "setup", "camera", "target", "tool_H_cam", "base_H_cal", "base_H_cam",
                    "tool_H_cal", "workspace", "orientation", "poses", "pixel_sigma", "robot_error")  # fmt: skip


def read_rough_setup(path: Any) -> RoughSetup:
    """Read a rough-setup YAML file (module docstring); FileFormatError names the file and the key."""
    from graphcal.io.yaml_text import check_text, parse_yaml

    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(path, f"cannot be read ({exc.strerror or exc})") from None
    doc = parse_yaml(check_text(raw, path), path)
    if not isinstance(doc, dict) or "graphcal_plan" not in doc:
        raise FileFormatError(path, "is not a rough setup: it needs 'graphcal_plan: 1' (docs/planning.md)")
    return rough_setup_from_dict(doc, path.parent, path)


def rough_setup_from_dict(doc: dict, root: Path, path: Path | None = None) -> RoughSetup:
    """A :class:`RoughSetup` from the parsed document ``doc``; relative paths start at ``root``."""
    from graphcal.datasets.camera_formats import camera_from_manifest
    from graphcal.datasets.keys import ManifestPlace, refuse_unknown_keys
    from graphcal.datasets.schema import CAMERA_KEYS
    from graphcal.plates import plate_from_manifest

    where = ManifestPlace(path)
    refuse_unknown_keys(doc, ROUGH_SETUP_KEYS, where, "", "a rough setup")
    if doc.get("graphcal_plan") != 1:
        raise where.error("graphcal_plan", f"must be 1, got {doc.get('graphcal_plan')!r}")
    setup = doc.get("setup")
    if setup not in ("moving", "stationary"):
        raise where.error("setup", f"must be 'moving' or 'stationary', got {setup!r}")
    for key in ("camera", "target"):
        if not isinstance(doc.get(key), dict):
            raise where.error(key, "is required (a mapping, as in a data-set manifest)")
    refuse_unknown_keys(doc["camera"], CAMERA_KEYS, where, "camera.", "camera")
    camera = camera_from_manifest(doc["camera"], root, where, [])
    if camera.is_telecentric:
        raise where.error("camera", "is telecentric: planning needs a perspective camera")
    plate = plate_from_manifest(doc["target"], where, folder=root)
    cam_name, plate_name = ("tool_H_cam", "base_H_cal") if setup == "moving" else ("base_H_cam", "tool_H_cal")
    camera_own = _pose(doc, cam_name, where)
    plate_pose = _pose(doc, plate_name, where)
    hand_eye, in_base = (cam_name, camera_own), (plate_name, plate_pose)
    if setup == "stationary":
        hand_eye, in_base = in_base, hand_eye
    _check_length(where, *hand_eye, MAX_HAND_EYE_OFFSET, "tool-to-camera" if setup == "moving" else "tool-to-plate",
                  "a hand-eye offset")  # fmt: skip
    _check_length(where, *in_base, MAX_CELL_DISTANCE, "base-to-plate" if setup == "moving" else "base-to-camera",
                  "a robot cell")  # fmt: skip
    pixel_sigma = _number(doc, "pixel_sigma", where, 0.2, positive=True)
    robot = doc.get("robot_error", [0.0, 0.0])
    if not (isinstance(robot, list) and len(robot) == 2 and all(_finite(v) and v >= 0 for v in robot)):
        raise where.error("robot_error", f"must be [deg, mm], two numbers >= 0, got {robot!r}")
    model = LinearModel(
        setup,
        camera,
        invert(camera_own),
        plate_pose,
        np.asarray(plate.points, dtype=float),
        pixel_sigma,
        math.radians(float(robot[0])),
        float(robot[1]) / 1000.0,
        outline=plate_outline(plate),
        facing=-1.0 if plate.z_toward_viewer else 1.0,
    )
    box = _box(doc, where)
    orientation = doc.get("orientation", {}) or {}
    if not isinstance(orientation, dict):
        raise where.error("orientation", f"must be a mapping (cone_deg, nominal), got {orientation!r}")
    refuse_unknown_keys(orientation, ("cone_deg", "nominal"), where, "orientation.", "orientation")
    cone = _number(orientation, "cone_deg", where, 40.0, positive=True, prefix="orientation.")
    if cone > 180:
        raise where.error("orientation.cone_deg", f"must be at most 180 degrees, got {cone}")
    if "nominal" in orientation:
        nominal = _pose(orientation, "nominal", where, prefix="orientation.")[:3, :3]
    else:
        square_on = np.eye(4)
        square_on[:3, :3] = np.eye(3) if model.facing > 0 else np.diag([1.0, -1.0, -1.0])
        square_on[:3, 3] = model.points_cal.mean(axis=0) - nominal_distance(camera, model.points_cal) * square_on[:3, 2]
        nominal = robot_poses_of_views(model, square_on[None])[0, :3, :3]
    count = doc.get("poses", 12)
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise where.error("poses", f"must be a whole number >= 1, got {count!r}")
    return RoughSetup(model, plate, box, nominal, math.radians(cone), count)


def plan_first_poses(
    rough: RoughSetup, *, count: int | None = None, objective: str = "points", constraints=None, seed: int = 0
) -> tuple[np.ndarray, Plan]:
    """Plan the first poses of a rough setup: (base_H_tool (n, 4, 4) metres, the :class:`Plan`).

    Raises InputError when no candidate view has its flange in the box and its orientation in the cone.
    """
    constraints = Constraints() if constraints is None else constraints
    model = rough.model
    views = cone_views(model, CANDIDATE_VIEWS, _VIEW_CONE_DEG, margin=constraints.margin, seed=seed)
    inside = rough.workspace.in_box(views)
    # The cone bounds the tool z axis' direction; the roll about it is free (a 6-axis robot's last joint).
    angle = rough.workspace.cone_angles(views)
    cands = views[inside & (angle <= rough.cone)]
    if len(cands) == 0:
        raise _no_view_error(rough, views, inside, angle)
    nominal = nominal_distance(model.camera, model.points_cal)
    volume = plate_volume(model.plate_in_camera(cands[:: max(1, len(cands) // 50)]), model.points_cal)
    prior = (np.zeros((12, 12)), np.zeros((12, 12)))
    plan = plan_from_model(
        model,
        prior,
        cands,
        count or rough.count,
        objective,
        constraints,
        taken=np.zeros((0, 4, 4)),
        length=nominal,
        volume=volume,
    )
    return cands[plan.indices], plan


def _no_view_error(rough: RoughSetup, views: np.ndarray, inside: np.ndarray, angle: np.ndarray) -> InputError:
    """Why no view has its flange in the box and its tool z axis in the cone, as far as the numbers tell:
    the views (their flange positions, base frame) on the other side of the plate or camera from the box (facing
    away / behind the camera), a box smaller than the region the views span, out of reach, or the cone."""
    n, cone = len(views), math.degrees(rough.cone)
    head = f"none of {n} views of the plate has the flange inside the box and within the {cone:.0f} degree cone"
    if n == 0:
        return InputError("target", f"{head}: no view shows the whole plate in the image (is the plate larger "
                          "than the camera can see?)")  # fmt: skip
    if inside.any():
        return InputError(
            "orientation",
            f"{head}: {int(inside.sum())} views have the flange in the box, but they turn the tool z axis by at least "
            f"{math.degrees(float(angle[inside].min())):.0f} degrees from the nominal one (cone_deg {cone:.0f}): "
            "widen orientation.cone_deg or check orientation.nominal",
        )
    lo, hi = rough.box
    flange = views[:, :3, 3]
    model = rough.model
    if model.setup == "moving":  # where the camera looks from: the plate (in the base) for a moving camera ...
        centre_name, centre = "the plate", (model.plate_pose @ np.append(model.points_cal.mean(axis=0), 1.0))[:3]
    else:  # ... the camera itself for a stationary one
        centre_name, centre = "the camera", np.linalg.inv(model.camera_pose)[:3, 3]
    toward_views = flange.mean(axis=0) - centre
    toward_box = 0.5 * (lo + hi) - centre
    gap = float(np.linalg.norm(np.maximum(lo - flange, 0.0) + np.maximum(flange - hi, 0.0), axis=1).min())
    region = f"the views' flange positions span {describe_box(flange.min(axis=0), flange.max(axis=0))}"
    box = f"the box {describe_box(lo, hi)}"
    if float(toward_views @ toward_box) < 0:
        side = (
            "the plate faces away from the box: check base_H_cal's rotation (which way the plate's z axis points) "
            "and the target's kind"
            if model.setup == "moving"
            else "the box is behind the camera: check base_H_cam's rotation (which way the optical axis points) "
            "and tool_H_cal"
        )
        return InputError("workspace", f"{head}: {region}, on the other side of {centre_name} from {box}: {side}")
    overlap = np.all((flange.max(axis=0) >= lo) & (flange.min(axis=0) <= hi))
    if overlap:
        return InputError("workspace", f"{head}: {region} and overlap {box}, but none falls inside: the box is too "
                          "small (or the approximate poses are off): enlarge the box")  # fmt: skip
    return InputError("workspace", f"{head}: {region}; the nearest is {gap:.3g} m from {box}: out of reach; check "
                      "the approximate poses and the box")  # fmt: skip


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _number(doc, key, where, default, *, positive=False, prefix="") -> float:
    value = doc.get(key, default)
    if not _finite(value) or (positive and value <= 0):
        raise where.error(f"{prefix}{key}", f"must be a {'positive ' if positive else ''}number, got {value!r}")
    return float(value)


def _pose(doc: dict, key: str, where, prefix: str = "") -> np.ndarray:
    from graphcal.pose import halcon_pose_to_matrix
    from graphcal.transforms import as_transform

    if key not in doc:
        raise where.error(f"{prefix}{key}", "is required (a HALCON pose [tx, ty, tz, rx, ry, rz, type] in m and deg)")
    value = doc[key]
    try:
        arr = np.asarray(value, dtype=float)
        if arr.shape == (7,):
            return halcon_pose_to_matrix(list(value))
        if arr.shape in ((4, 4), (16,)):
            return as_transform(arr.reshape(4, 4), key)
    except (TypeError, ValueError, InputError) as exc:
        raise where.error(f"{prefix}{key}", f"is not a pose ({exc})") from None
    raise where.error(f"{prefix}{key}", f"must be a HALCON pose (7 numbers) or a 4 x 4 matrix, got {value!r:.80}")


def _check_length(where, key: str, pose: np.ndarray, limit: float, what: str, kind: str) -> None:
    """A translation longer than ``limit`` metres is a unit mistake: the error names the key and the length."""
    length = float(np.linalg.norm(pose[:3, 3]))
    if length > limit:
        t = ", ".join(f"{v:.4g}" for v in pose[:3, 3])
        raise where.error(
            key,
            f"the {what} offset is {length:.4g} m (translation {t}); {kind} is at most {limit:g} m: the rough setup "
            f"takes metres (millimetres? divide by 1000)",
        )


def _box(doc: dict, where) -> np.ndarray:
    from graphcal.datasets.keys import refuse_unknown_keys

    box = doc.get("workspace")
    if isinstance(box, dict):
        refuse_unknown_keys(box, ("min", "max"), where, "workspace.", "workspace")
    if not isinstance(box, dict) or "min" not in box or "max" not in box:
        raise where.error("workspace", "is required: {min: [x, y, z], max: [x, y, z]} (flange, base frame, metres)")
    try:
        lo, hi = np.asarray(box["min"], dtype=float), np.asarray(box["max"], dtype=float)
    except (TypeError, ValueError):
        raise where.error("workspace", "min and max must be three numbers each (metres)") from None
    if lo.shape != (3,) or hi.shape != (3,):
        raise where.error("workspace", "min and max must be three numbers each (metres)")
    try:  # the checks of --box: finite, min below max, within a robot cell (mm given as m)
        return box_from_bounds(np.stack([lo, hi]).T.ravel(), "workspace")
    except InputError as exc:
        raise where.error("workspace", exc.problem) from None
