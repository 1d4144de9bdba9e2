"""calibrate()'s intermediates computed once (issue 17) against the former code paths that computed them again.

* The error budget's own plate pose fits of the images (graphcal.budget.image_systems) start at the gross-mark
  screen's fits of the same marks (graphcal.gross_marks.MarkScreen.poses), a few Gauss-Newton steps from their
  minimum, instead of at the chain (seven steps). From the screen's they stop at a step below 1e-11 (1e-12 before
  session 11), from the chain at 1e-12, both within about 3e-12 of the same minimum, so the own fits agree to about
  that; where the floor weights a later solve (robot noise, a camera refined with its priors) they still start at the
  chain, so that the poses and residuals stay bit for bit. Bounds: poses, residuals, the model and every diagnostic
  exactly; the budget's and the covariances' floats within 1e-9 relative (of the largest entry; measured 2e-11 at most
  on synthetic scenes and the real sets with marks); the camera-alone test (graphcal.budget.camera_fit_test) within
  1e-2 relative: its statistic is rounding noise in the directions the images alone cannot see (a focal length hides
  in each image's depth), so that the former code itself moves it by 9e-5 when the same images are merely listed in
  reverse order (measured here: 1.4e-3 at most, on the distortion-free pinhole scene of bench/job.py); the camera-in-
  chain test within 1e-6 (the former code moves it by 2.5e-6 on reversing the images; measured here 1.4e-8).
* The discrepancies ``d_i = Log(own_i inv(C_i))`` are one batched SE(3) logarithm (graphcal.transforms.log_se3)
  instead of gtsam's per image: compared with gtsam below; the budget floats stay within the bound above.
"""

from __future__ import annotations

import dataclasses

import gtsam
import numpy as np
import pytest
from _scenes import noisy_robot, quiet_calibrate, real_problem

from graphcal import PinholeCamera
from graphcal import fitting as fitting_module
from graphcal.synthetic import make_scene

BOUND = 1e-9
# The camera tests' statistics amplify rounding (module docstring): their own bounds.
CAMERA_BOUNDS = {"camera alone": 1e-2, "camera in chain": 1e-6}


def _pinhole_scene(n, seed):
    k = np.array([[1200.0, 0.0, 640.0], [0.0, 1200.0, 512.0], [0.0, 0.0, 1.0]])
    return make_scene("moving", camera=PinholeCamera(k, np.zeros(5), 1280, 1024), num_images=n, seed=seed).problem


def _assert_same(new, old, where=""):
    """Poses, residuals, the model and the diagnostics exactly; the other floats within the bounds."""
    assert new.model == old.model
    for name in new.unknown_names:
        assert np.array_equal(new.poses[name], old.poses[name]), name
    assert all(np.array_equal(a, b) for a, b in zip(new.residuals, old.residuals))
    assert [d.message for d in new.diagnostics] == [d.message for d in old.diagnostics]
    for name in ("covariance", "pixel_covariance"):
        a, b = getattr(new, name), getattr(old, name)
        if a is not None:
            scale = np.abs(b.tangent).max()
            assert np.abs(a.tangent - b.tangent).max() <= BOUND * scale, name
            assert a.components == b.components
    budget_new, budget_old = new.error_budget, old.error_budget
    if budget_old is None:
        assert budget_new is None
        return
    for field in dataclasses.fields(budget_old):
        a, b = getattr(budget_new, field.name), getattr(budget_old, field.name)
        if isinstance(b, float):
            assert abs(a - b) <= BOUND * max(abs(a), abs(b)) or a == b or (np.isnan(a) and np.isnan(b)), field.name
        elif field.name != "tests":
            assert a == b or dict(a) == pytest.approx(dict(b), rel=BOUND), field.name
    assert len(budget_new.tests) == len(budget_old.tests)
    for a, b in zip(budget_new.tests, budget_old.tests):
        assert (a.label, a.present, a.dof, a.left_out) == (b.label, b.present, b.dof, b.left_out)
        bound = CAMERA_BOUNDS.get(a.label, BOUND)
        for x, y in ((a.statistic, b.statistic), (a.p_value, b.p_value)):
            assert x == y or abs(x - y) <= bound * max(abs(x), abs(y)), (where, a.label, x, y)


def _compare(monkeypatch, problem, **options):
    new = quiet_calibrate(problem, **options)
    with monkeypatch.context() as m:  # the former path: every own fit starts at the chain
        m.setattr(fitting_module, "_own_starts", lambda *args: None)
        old = quiet_calibrate(problem, **options)
    _assert_same(new, old)
    return new


SCENES = {
    "pinhole, pixel noise (bench/job.py)": (lambda: _pinhole_scene(20, 11), {}),
    "division camera, stationary": (lambda: make_scene("stationary", num_images=12, seed=3).problem, {}),
    "per-image error": (lambda: noisy_robot(make_scene("moving", num_images=12, seed=6).problem), {}),
    "robot noise (the floor weights the solve)": (
        lambda: noisy_robot(make_scene("moving", num_images=12, seed=6).problem),
        {"estimate_robot_noise": True},
    ),
    "refined intrinsics": (lambda: make_scene("moving", num_images=12, seed=7).problem, {"refine_intrinsics": True}),
    "huber": (lambda: make_scene("moving", num_images=15, seed=2).problem, {"robust": "huber"}),
}


@pytest.mark.parametrize("name", list(SCENES))
def test_own_fits_from_the_screen_match_those_from_the_chain(monkeypatch, name):
    build, options = SCENES[name]
    result = _compare(monkeypatch, build(), **options)
    if name == "per-image error":  # (the own fits' discrepancies made a per-image error: they were compared)
        assert result.error_budget.has_per_image


@pytest.mark.parametrize(
    "name", ["visp_tutorial_eye_in_hand_2022", "rct_test_set_10x10_eye_in_hand", "rct_test_set_charuco_static_camera"]
)
def test_own_fits_from_the_screen_match_those_from_the_chain_on_real_sets(monkeypatch, data_dir, name):
    _compare(monkeypatch, real_problem(data_dir, name))


def test_the_screen_hands_its_own_fits_to_the_budget():
    """The starts are the screen's fits, off the chain (the images' own), next to the budget's own fits (1e-8 rad /
    length unit); the own fits from them end where those from the chain end (1e-11)."""
    from graphcal.engine import PoseUnknown
    from graphcal.engine.chain_batch import ChainBatch
    from graphcal.gross_marks import screen_problem
    from graphcal.pose import PoseType

    problem = _pinhole_scene(20, 11)
    result = quiet_calibrate(problem)
    screen = screen_problem(problem)
    assert sorted(screen.poses) == list(range(problem.num_images))
    starts = np.array([screen.poses[i] for i in range(problem.num_images)])
    x, z = result.camera_pose, result.plate_pose
    unknowns = [PoseUnknown(name, h, PoseType.from_code(0)) for name, h in zip(problem.unknown_names, (x, z))]
    obs = problem.observations
    batch = ChainBatch(problem.camera, problem.chain_middles, [o.points_cal for o in obs], [o.pixels for o in obs],
                       *unknowns)  # fmt: skip
    from_chain, floor_chain = batch.own_fits(gtsam.Pose3(x), gtsam.Pose3(z))
    from_screen, floor_screen = batch.own_fits(gtsam.Pose3(x), gtsam.Pose3(z), start=starts)
    assert np.abs(starts - x @ problem.chain_middles @ z).max() > 1e-6  # (the chain is not the images' own fit)
    assert np.abs(starts - from_chain).max() < 1e-8
    assert np.abs(from_screen - from_chain).max() < 1e-11
    assert np.abs(floor_screen - floor_chain).max() <= 1e-9 * floor_chain.max()


def test_the_batched_se3_logarithm_is_gtsams():
    """graphcal.transforms.log_se3 (the budget's discrepancies d_i, all images at once) against gtsam.Pose3.Logmap,
    from tiny twists (the Taylor branches) to about half a turn (gtsam's own case): within 1e-14 of the twist's
    size up to 1e-2 (at least 1e-20; measured 1e-15 of it, 4e-24 at 1e-12), and 1e-11 for rotations of any size
    (rounding amplified by arccos where the trace nears -1; measured 2e-12)."""
    from graphcal.transforms import log_se3

    rng = np.random.default_rng(2)
    for scale in (3.0, 1.0, 1e-2, 1e-4, 1e-6, 1e-9, 1e-12, 0.0):
        xi = rng.normal(size=(200, 6)) * scale
        h = np.array([gtsam.Pose3.Expmap(x).matrix() for x in xi])
        expected = np.array([gtsam.Pose3.Logmap(gtsam.Pose3(m)) for m in h])
        assert np.abs(log_se3(h) - expected).max() <= (1e-14 * max(scale, 1e-6) if scale <= 1e-2 else 1e-11), scale
    for angle in (np.pi - 1e-2, np.pi - 1e-5, np.pi):
        h = gtsam.Pose3(gtsam.Rot3.Rodrigues(np.array([0.6, 0.0, 0.8]) * angle), [0.1, 0.2, 0.3]).matrix()
        assert np.abs(log_se3(h[None])[0] - gtsam.Pose3.Logmap(gtsam.Pose3(h))).max() <= 1e-12, angle


@pytest.mark.parametrize(
    "dist", [np.zeros(5), [-0.08, 0.05, 0.001, -0.0005, 0.0], [0.3, 0.0, 0.0, 0.0, 0.0], [-0.3, 0.1, 0.0, 0.0, -0.02]]
)
def test_the_pinholes_planes_are_the_generic_projections_bit_for_bit(dist):
    """PinholeCamera.project_planes (the solver's inner loop, written out) against CameraModel's generic one
    (project_with_jacobian and valid_mask of the stacked points): the same pixels, Jacobians and validity, bit
    for bit, with points behind the camera and beyond the distortion's fold among them (contiguous planes and the
    strided views the batch hands in)."""
    from graphcal.cameras.base import CameraModel

    camera = PinholeCamera(np.array([[900.0, 0.0, 640.0], [0.0, 905.0, 512.0], [0.0, 0.0, 1.0]]), dist, 1280, 1024)
    rng = np.random.default_rng(4)
    invalid = 0
    for depth in (0.1, 0.5):
        p = rng.normal(size=(3, 2000)) * np.array([[0.4], [0.4], [0.3]]) + np.array([[0.0], [0.0], [depth]])
        rows = np.ascontiguousarray(p.T)
        for planes in ([np.ascontiguousarray(v) for v in p], [rows[:, 0], rows[:, 1], rows[:, 2]]):
            for jacobian in (False, True):
                generic = CameraModel.project_planes(camera, *planes, jacobian)
                written = camera.project_planes(*planes, jacobian)
                for a, b in zip(generic, written):
                    assert (a is None and b is None) or np.array_equal(a, b)
                invalid += 0 if generic[2] is None else int((~generic[2]).sum())
    assert invalid > 0  # (the validity masks were compared, not only None with None)


def test_a_pinhole_subclass_projects_its_own_way_in_the_solver():
    """A subclass that projects otherwise (its own _project) gets the generic project_planes, which calls it: the
    written-out one is the PinholeCamera's only (a review: the solver would have used the parent's model)."""

    class Shifted(PinholeCamera):
        def _project(self, points_cam, check, jac):
            pix, jacobian = super()._project(points_cam, check, jac)
            return pix + 1.0, jacobian

    k = np.array([[900.0, 0.0, 640.0], [0.0, 905.0, 512.0], [0.0, 0.0, 1.0]])
    shifted, plain = Shifted(k, np.zeros(5), 1280, 1024), PinholeCamera(k, np.zeros(5), 1280, 1024)
    planes = [np.array([0.01]), np.array([0.02]), np.array([1.0])]
    assert np.array_equal(shifted.project_planes(*planes)[0], plain.project_planes(*planes)[0] + 1.0)
    assert np.array_equal(shifted.project_planes(*planes)[0].T, shifted.project(np.array([[0.01, 0.02, 1.0]])))


def test_the_output_maps_are_handed_out_again_only_for_the_same_point():
    """graphcal.quality.output_maps keeps its last maps (the covariance, the budget and the result ask for those of
    one solution): the same unknowns at the same values get them again (read-only), a moved value or other
    unknowns get their own, equal to a fresh computation."""
    from graphcal.engine import PoseUnknown
    from graphcal.pose import PoseType, pose_params_to_matrix
    from graphcal.quality import _output_maps, output_maps

    kind = PoseType.from_code(0)
    x0 = pose_params_to_matrix(np.array([0.1, 0.0, 0.3, 10.0, 20.0, 30.0]), kind)
    z0 = pose_params_to_matrix(np.array([0.0, 0.2, 0.1, 5.0, 40.0, 80.0]), kind)
    unknowns = (PoseUnknown("cam_H_tool", x0, kind), PoseUnknown("base_H_cal", z0, kind, frozenset({2})))
    values = (gtsam.Pose3(x0), unknowns[1].initial_value())
    first = output_maps(unknowns, values)
    assert output_maps(unknowns, values) is first and not first[0].flags.writeable
    moved = (gtsam.Pose3(x0), values[1] + 1e-3)
    again = output_maps(unknowns, moved)
    assert again is not first
    for a, b in zip(again, _output_maps(unknowns, moved, ())):
        assert np.array_equal(a, b)
    other = (PoseUnknown("cam_H_tool", x0, kind), unknowns[1])
    assert output_maps(other, moved) is not again
    # A value changed in place after the call is another point (a review: the key held the array itself).
    value = unknowns[1].initial_value()
    held = output_maps(unknowns, (values[0], value))
    value += 0.5
    changed = output_maps(unknowns, (values[0], value))
    assert changed is not held
    for a, b in zip(changed, _output_maps(unknowns, (values[0], value), ())):
        assert np.array_equal(a, b)
