"""HALCON's hand_eye_calibration: the seed's semantics, its example program, ToEstimate, stop criteria, bad input."""

from __future__ import annotations

import warnings

import _bounds as bounds
import numpy as np
import pytest
from _scenes import perturb, pose_errors

from graphcal import halcon
from graphcal.calibration import calibrate
from graphcal.errors import GraphcalError, GraphcalWarning, InputError, NotConvergedError, ProjectionError
from graphcal.halcon.hand_eye import TO_ESTIMATE_KEYWORDS
from graphcal.pose import halcon_pose_to_matrix, matrix_to_halcon_pose
from graphcal.synthetic import make_scene


def _tuples(scene, scale=1.0):
    """The scene as the operator's flat tuples (moving camera: MRelPoses = tool_H_base)."""
    p = scene.problem
    pts = np.concatenate([o.points_cal for o in p.observations]) * scale
    pix = np.concatenate([o.pixels for o in p.observations])
    rel = []
    for middle in p.chain_middles:
        m = middle.copy()
        m[:3, 3] *= scale
        rel += matrix_to_halcon_pose(m, 0)
    return dict(
        nx=list(pts[:, 0]),
        ny=list(pts[:, 1]),
        nz=list(pts[:, 2]),
        nrow=list(pix[:, 1]),
        ncol=list(pix[:, 0]),
        m_points_of_image=[o.num_points for o in p.observations],
        m_rel_poses=rel,
        cam_param=p.camera.to_halcon("legacy"),
    )


def _start_poses(scene, type_code=0, deg=10.0, mm=50.0, seed=3, scale=1.0):
    rng = np.random.default_rng(seed)
    x_name, z_name = scene.problem.unknown_names
    out = {}
    for key, name in (("cam_start_pose", x_name), ("base_start_pose", z_name)):
        h = perturb(scene.truth[name], deg, mm, rng)
        h[:3, 3] *= scale
        out[key] = matrix_to_halcon_pose(h, type_code)
    return out


def _truth_pose(scene, which, type_code=0):
    x_name, z_name = scene.problem.unknown_names
    return matrix_to_halcon_pose(scene.truth[x_name if which == "cam" else z_name], type_code)


@pytest.mark.parametrize("setup", ["moving", "stationary"])
def test_zero_noise_all_parameters(setup):
    scene = make_scene(setup, num_images=12, pixel_noise=0.0, seed=1)
    base, cam, errors = halcon.hand_eye_calibration(**_tuples(scene), **_start_poses(scene), max_iterations=20)
    x_name, z_name = scene.problem.unknown_names
    for pose, name in ((cam, x_name), (base, z_name)):
        rot, trans = pose_errors(halcon_pose_to_matrix(pose), scene.truth[name])
        assert rot < 1e-8 and trans < 1e-8, (name, rot, trans)
    assert len(errors) == 21
    assert errors[0] > 1e-3 and errors[-1] < 1e-9


def test_units_are_the_callers():
    scene = make_scene("moving", num_images=10, pixel_noise=0.2, seed=2)
    base_m, cam_m, err_m = halcon.hand_eye_calibration(**_tuples(scene), **_start_poses(scene))
    base_mm, cam_mm, err_mm = halcon.hand_eye_calibration(
        **_tuples(scene, scale=1000.0), **_start_poses(scene, scale=1000.0), min_error=0.5
    )
    np.testing.assert_allclose(np.array(base_mm[:3]), 1000.0 * np.array(base_m[:3]), rtol=1e-7)
    np.testing.assert_allclose(np.array(cam_mm[3:6]), np.array(cam_m[3:6]), atol=1e-7)
    np.testing.assert_allclose(err_mm[-1], 1000.0 * err_m[-1], rtol=1e-6)


@pytest.mark.parametrize("type_code", [0, 2, 4, 1, 13])
def test_start_types_come_back_in_their_own_type(type_code):
    scene = make_scene("stationary", num_images=10, pixel_noise=0.0, seed=4)
    starts = _start_poses(scene, type_code)
    base, cam, _ = halcon.hand_eye_calibration(**_tuples(scene), **starts, max_iterations=20)
    assert base[6] == type_code and cam[6] == type_code
    assert isinstance(base[6], int)
    for pose, which in ((base, "base"), (cam, "cam")):
        expected = _truth_pose(scene, which, type_code)
        # Same representation, same parameters (angles compared modulo 360 for the Euler types).
        np.testing.assert_allclose(pose[:3], expected[:3], atol=1e-8)
        diff = np.array(pose[3:6]) - np.array(expected[3:6])
        if type_code & 4 == 0:
            diff = (diff + 180.0) % 360.0 - 180.0
        np.testing.assert_allclose(diff, 0.0, atol=1e-7)


def _start_with_held(scene, held, type_code=0, seed=5):
    """Start poses whose held parameters are the true ones and whose free parameters are perturbed."""
    starts = _start_poses(scene, type_code, deg=5.0, mm=20.0, seed=seed)
    for key, which in (("base_start_pose", "base"), ("cam_start_pose", "cam")):
        true = _truth_pose(scene, which, type_code)
        pose = list(starts[key])
        for k in range(6):
            if f"{which}{['Tx', 'Ty', 'Tz', 'Ra', 'Rb', 'Rg'][k]}" in held:
                pose[k] = true[k]
        starts[key] = pose
    return starts


@pytest.mark.parametrize("keyword", TO_ESTIMATE_KEYWORDS)
def test_each_parameter_held_alone(keyword):
    scene = make_scene("moving", num_images=10, pixel_noise=0.0, seed=6)
    held = {keyword}
    starts = _start_with_held(scene, held)
    to_estimate = [k for k in TO_ESTIMATE_KEYWORDS if k not in held]
    base, cam, _ = halcon.hand_eye_calibration(**_tuples(scene), **starts, to_estimate=to_estimate, max_iterations=25)
    which, k = (
        ("base", TO_ESTIMATE_KEYWORDS.index(keyword))
        if keyword.startswith("base")
        else ("cam", TO_ESTIMATE_KEYWORDS.index(keyword) - 6)
    )
    out = base if which == "base" else cam
    start = starts["base_start_pose" if which == "base" else "cam_start_pose"]
    assert out[k] == start[k]  # exactly as given, same branch
    x_name, z_name = scene.problem.unknown_names
    for pose, name in ((cam, x_name), (base, z_name)):
        rot, trans = pose_errors(halcon_pose_to_matrix(pose), scene.truth[name])
        assert rot < 1e-8 and trans < 1e-8, (keyword, name, rot, trans)


@pytest.mark.parametrize(
    "held, type_code",
    [
        ({"baseTz", "baseRa", "baseRb"}, 0),
        ({"camTx", "camTy", "camTz"}, 2),
        ({"baseTx", "camRg"}, 4),
        ({"baseTy", "baseRg", "camTz", "camRa"}, 1),
        ({"camTx", "camTy", "camTz", "camRa", "camRb", "camRg"}, 0),
    ],
)
def test_held_combinations_match_the_pythonic_api(held, type_code):
    scene = make_scene("stationary", num_images=10, pixel_noise=0.3, seed=7)
    starts = _start_with_held(scene, held, type_code)
    to_estimate = [k for k in TO_ESTIMATE_KEYWORDS if k not in held]
    base, cam, errors = halcon.hand_eye_calibration(
        **_tuples(scene), **starts, to_estimate=to_estimate + to_estimate[:2], max_iterations=40
    )
    for key, out, prefix in (("base_start_pose", base, "base"), ("cam_start_pose", cam, "cam")):
        for k, suffix in enumerate(["Tx", "Ty", "Tz", "Ra", "Rb", "Rg"]):
            if prefix + suffix in held:
                assert out[k] == starts[key][k]
    # The same problem through the Pythonic API (hold names in the same pose type).
    names = {"Tx": "tx", "Ty": "ty", "Tz": "tz", "Ra": "rx", "Rb": "ry", "Rg": "rz"}
    x_name, z_name = scene.problem.unknown_names
    hold = {
        x_name: [names[h[3:]] for h in held if h.startswith("cam")],
        z_name: [names[h[4:]] for h in held if h.startswith("base")],
    }
    start = {
        x_name: halcon_pose_to_matrix(starts["cam_start_pose"]),
        z_name: halcon_pose_to_matrix(starts["base_start_pose"]),
    }
    py = calibrate(scene.problem, start=start, hold=hold, hold_pose_types={x_name: type_code, z_name: type_code})
    # Both stop at a relative cost decrease of 1e-12, i.e. within ~1e-5 standard deviations of the same optimum
    # (the bound of tests/_bounds.py).
    bound = bounds.converged_poses(py)
    for pose, name in ((cam, x_name), (base, z_name)):
        rot, trans = pose_errors(halcon_pose_to_matrix(pose), py.poses[name])
        assert rot < bound and trans < bound, (name, rot, trans, bound)
    np.testing.assert_allclose(errors[-1], py.history_metres[-1], rtol=1e-6)


def test_held_parameter_keeps_its_branch():
    scene = make_scene("moving", num_images=8, pixel_noise=0.0, seed=8)
    starts = _start_with_held(scene, {"camRa"})
    cam = list(starts["cam_start_pose"])
    cam[3] -= 360.0  # the same rotation written on another branch
    starts["cam_start_pose"] = cam
    _, cam_out, _ = halcon.hand_eye_calibration(
        **_tuples(scene), **starts, to_estimate=[k for k in TO_ESTIMATE_KEYWORDS if k != "camRa"]
    )
    assert cam_out[3] == cam[3]


def test_count_iterations_history_length_and_repetition():
    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=9)
    _, _, errors = halcon.hand_eye_calibration(**_tuples(scene), **_start_poses(scene), max_iterations=30)
    assert len(errors) == 31
    # Converged well before 30 iterations: the tail repeats the converged value.
    assert errors[-1] == errors[-2] == errors[-3]
    with pytest.warns(UserWarning, match="not converged after 0 iterations"):
        _, _, errors0 = halcon.hand_eye_calibration(**_tuples(scene), **_start_poses(scene), max_iterations=0)
    assert len(errors0) == 1


def test_count_iterations_warns_when_not_converged():
    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=9)
    with pytest.warns(UserWarning, match="not converged"):
        _, _, errors = halcon.hand_eye_calibration(
            **_tuples(scene), **_start_poses(scene, deg=20, mm=100), max_iterations=1
        )
    assert len(errors) == 2


def test_min_error_reached():
    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=10)
    base, cam, errors = halcon.hand_eye_calibration(
        **_tuples(scene), **_start_poses(scene), stop_criterion="MinError", max_iterations=20, min_error=0.0005
    )
    assert errors[-1] < 0.0005 and all(e >= 0.0005 for e in errors[:-1])
    assert 2 <= len(errors) < 21


def test_min_error_reached_at_the_start_makes_no_iteration():
    scene = make_scene("moving", num_images=8, pixel_noise=0.1, seed=10)
    starts = {"cam_start_pose": _truth_pose(scene, "cam"), "base_start_pose": _truth_pose(scene, "base")}
    base, cam, errors = halcon.hand_eye_calibration(
        **_tuples(scene), **starts, stop_criterion="MinError", max_iterations=20, min_error=0.0005
    )
    assert len(errors) == 1
    assert base == starts["base_start_pose"] and cam == starts["cam_start_pose"]


def test_min_error_not_reached_raises_with_history():
    scene = make_scene("moving", num_images=8, pixel_noise=1.0, seed=10)
    with pytest.raises(NotConvergedError) as info:
        halcon.hand_eye_calibration(
            **_tuples(scene), **_start_poses(scene), stop_criterion="MinError", max_iterations=20, min_error=1e-9
        )
    exc = info.value
    assert len(exc.history) >= 2 and exc.history[0] > exc.history[-1] > 1e-9
    base, cam, errors = exc.result
    assert len(base) == 7 and errors == exc.history


def test_seed_example_program_both_branches(tmp_path):
    """The seed's example, transcribed onto graphcal.halcon, with synthetic marks instead of images."""
    for moving in (True, False):
        setup = "moving" if moving else "stationary"
        scene = make_scene(setup, num_images=15, pixel_noise=0.1, seed=12)
        problem = scene.problem
        folder = tmp_path / setup
        folder.mkdir()
        # What the cell would have on disk: camera parameters, robot poses (tool in base), one start pose.
        halcon.write_cam_par(problem.camera.to_halcon("legacy"), str(folder / "campar.dat"))
        for i, h in enumerate(problem.base_H_tool):
            halcon.write_pose(matrix_to_halcon_pose(h), str(folder / f"robpose_{i:02d}.dat"))
        rng = np.random.default_rng(0)
        x_name, z_name = problem.unknown_names
        if moving:
            halcon.write_pose(
                matrix_to_halcon_pose(perturb(scene.truth[x_name], 5, 20, rng)), str(folder / "cam_P_tool.dat")
            )
        else:
            halcon.write_pose(
                matrix_to_halcon_pose(perturb(scene.truth[z_name], 5, 20, rng)), str(folder / "tool_P_cal.dat")
            )

        cam_param = halcon.read_cam_par(str(folder / "campar.dat"))
        x_coord, y_coord, z_coord, r_coord, c_coord, num_marker, m_rel_poses = [], [], [], [], [], [], []
        for i, obs in enumerate(problem.observations):
            r_tmp, c_tmp = list(obs.pixels[:, 1]), list(obs.pixels[:, 0])
            start_pose = matrix_to_halcon_pose(scene.cam_H_cal[i])  # what find_marks_and_pose returns
            r_coord += r_tmp
            c_coord += c_tmp
            x_coord += list(obs.points_cal[:, 0])
            y_coord += list(obs.points_cal[:, 1])
            z_coord += list(obs.points_cal[:, 2])
            num_marker.append(len(r_tmp))
            rob_pose = halcon.read_pose(str(folder / f"robpose_{i:02d}.dat"))
            if moving:
                base_H_tool = halcon.pose_to_hom_mat3d(rob_pose)
                tool_H_base = halcon.hom_mat3d_invert(base_H_tool)
                rob_pose = halcon.hom_mat3d_to_pose(tool_H_base)
            m_rel_poses += rob_pose
            if i == 0:
                cam_P_cal = start_pose
                rel_pose0 = rob_pose
        if moving:
            cam_start_pose = halcon.read_pose(str(folder / "cam_P_tool.dat"))
            cam_H_tool = halcon.pose_to_hom_mat3d(cam_start_pose)
            tool_H_base = halcon.pose_to_hom_mat3d(rel_pose0)
            cam_H_cal = halcon.pose_to_hom_mat3d(cam_P_cal)
            cam_H_base = halcon.hom_mat3d_compose(cam_H_tool, tool_H_base)
            base_H_cam = halcon.hom_mat3d_invert(cam_H_base)
            base_H_cal = halcon.hom_mat3d_compose(base_H_cam, cam_H_cal)
            base_start_pose = halcon.hom_mat3d_to_pose(base_H_cal)
        else:
            base_start_pose = halcon.read_pose(str(folder / "tool_P_cal.dat"))
            tool_H_cal = halcon.pose_to_hom_mat3d(base_start_pose)
            base_H_tool = halcon.pose_to_hom_mat3d(rel_pose0)
            cam_H_cal = halcon.pose_to_hom_mat3d(cam_P_cal)
            base_H_cal = halcon.hom_mat3d_compose(base_H_tool, tool_H_cal)
            cal_H_base = halcon.hom_mat3d_invert(base_H_cal)
            cam_H_base = halcon.hom_mat3d_compose(cam_H_cal, cal_H_base)
            cam_start_pose = halcon.hom_mat3d_to_pose(cam_H_base)

        base_final_pose, cam_final_pose, num_errors = halcon.hand_eye_calibration(
            x_coord,
            y_coord,
            z_coord,
            r_coord,
            c_coord,
            num_marker,
            m_rel_poses,
            base_start_pose,
            cam_start_pose,
            cam_param,
            "all",
            "CountIterations",
            20,
            0.000670,
        )
        assert len(num_errors) == 21 and num_errors[-1] < 0.0002

        # Measure a point in camera coordinates (a plate corner mark seen in the last image) and map it to base.
        last = problem.num_images - 1
        p_cal = problem.observations[last].points_cal[0]
        cam_p = scene.cam_H_cal[last][:3, :3] @ p_cal + scene.cam_H_cal[last][:3, 3]
        if moving:
            cam_H_tool = halcon.pose_to_hom_mat3d(cam_final_pose)
            tool_H_cam = halcon.hom_mat3d_invert(cam_H_tool)
            rob_pose = halcon.read_pose(str(folder / f"robpose_{last:02d}.dat"))
            base_H_tool = halcon.pose_to_hom_mat3d(rob_pose)
            base_H_cam = halcon.hom_mat3d_compose(base_H_tool, tool_H_cam)
            expected = scene.truth["base_H_cal"][:3, :3] @ p_cal + scene.truth["base_H_cal"][:3, 3]
        else:
            cam_H_base = halcon.pose_to_hom_mat3d(cam_final_pose)
            base_H_cam = halcon.hom_mat3d_invert(cam_H_base)
            base_H_cal_true = problem.base_H_tool[last] @ scene.truth["tool_H_cal"]
            expected = base_H_cal_true[:3, :3] @ p_cal + base_H_cal_true[:3, 3]
        base_p = halcon.affine_trans_point_3d(base_H_cam, *cam_p)
        np.testing.assert_allclose(np.ravel(base_p), expected, atol=2e-4)  # 0.1 px noise: well below 0.2 mm


def _valid_call(scene):
    return {**_tuples(scene), **_start_poses(scene)}


@pytest.mark.parametrize(
    "change, error, match",
    [
        (lambda a: a.update(nx=a["nx"][:-1]), InputError, "equal lengths"),
        (lambda a: a.update(m_points_of_image=[49] * (len(a["m_points_of_image"]) - 1) + [48]), InputError, "sums to"),
        (lambda a: a.update(m_rel_poses=a["m_rel_poses"][:-7]), InputError, "m_rel_poses"),
        (lambda a: a.update(m_rel_poses=a["m_rel_poses"][:-1]), InputError, "m_rel_poses"),
        (lambda a: a.update(nrow=[np.nan] + a["nrow"][1:]), InputError, "nrow"),
        (lambda a: a.update(to_estimate=[]), InputError, "to_estimate"),
        (lambda a: a.update(to_estimate=["baseTx", "camTw"]), InputError, "camTw"),
        (lambda a: a.update(stop_criterion="MaxError"), InputError, "stop_criterion"),
        (lambda a: a.update(max_iterations=-1), InputError, "max_iterations"),
        (lambda a: a.update(max_iterations=2.5), InputError, "max_iterations"),
        (lambda a: a.update(cam_start_pose=[0, 0, 0.3, 0, 0, 0]), InputError, "cam_start_pose"),
        (lambda a: a.update(base_start_pose=[0, 0, 0.3, 0, 0, 0, 7]), InputError, "base_start_pose"),
        (lambda a: a.update(cam_param=[0.012, -600, 6e-6]), InputError, "cam_param"),
        (lambda a: a.update(ncol="12"), InputError, "ncol"),
    ],
)
def test_bad_input(change, error, match):
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=13)
    args = _valid_call(scene)
    change(args)
    with pytest.raises(error, match=match):
        halcon.hand_eye_calibration(**args)


def test_fewer_than_three_images():
    scene = make_scene("moving", num_images=3, pixel_noise=0.0, seed=13)
    args = _valid_call(scene)
    n = args["m_points_of_image"][0]
    for key in ("nx", "ny", "nz", "nrow", "ncol"):
        args[key] = args[key][: 2 * n]
    args["m_points_of_image"] = args["m_points_of_image"][:2]
    args["m_rel_poses"] = args["m_rel_poses"][:14]
    with pytest.raises(InputError, match="at least 3 images"):
        halcon.hand_eye_calibration(**args)


def test_points_behind_the_camera_at_the_start_values():
    scene = make_scene("moving", num_images=5, pixel_noise=0.0, seed=13)
    args = _valid_call(scene)
    # Plate pose turned by 180 degrees about x: the plate sits behind the camera.
    h = halcon_pose_to_matrix(args["base_start_pose"])
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    args["cam_start_pose"] = matrix_to_halcon_pose(flip @ halcon_pose_to_matrix(args["cam_start_pose"]))
    assert h.shape == (4, 4)
    with pytest.raises(ProjectionError):
        halcon.hand_eye_calibration(**args)
    assert issubclass(ProjectionError, GraphcalError)


def test_holding_at_the_optimum_does_not_move_the_free_parameters():
    """Held at the value the free fit found, a parameter leaves the optimum where it was: no bias from the mechanism."""
    scene = make_scene("moving", num_images=12, pixel_noise=0.5, seed=14)
    starts = _start_poses(scene)
    base_free, cam_free, _ = halcon.hand_eye_calibration(**_tuples(scene), **starts, max_iterations=30)
    x_name, z_name = scene.problem.unknown_names
    start = {
        x_name: halcon_pose_to_matrix(starts["cam_start_pose"]),
        z_name: halcon_pose_to_matrix(starts["base_start_pose"]),
    }
    # Two converged fits of one minimum (the held one starts elsewhere): tests/_bounds.py.
    bound = bounds.converged_poses(calibrate(scene.problem, start=start))
    for keyword in ("baseTz", "camRb"):
        held_starts = {"base_start_pose": base_free, "cam_start_pose": cam_free}
        # Perturb the free parameters again, keep the held one at the free optimum.
        other = _start_poses(scene, deg=3.0, mm=10.0, seed=99)
        for key, which in (("base_start_pose", "base"), ("cam_start_pose", "cam")):
            pose = list(other[key])
            for k, suffix in enumerate(["Tx", "Ty", "Tz", "Ra", "Rb", "Rg"]):
                if which + suffix == keyword:
                    pose[k] = held_starts[key][k]
            held_starts[key] = pose
        base, cam, _ = halcon.hand_eye_calibration(
            **_tuples(scene),
            **held_starts,
            to_estimate=[k for k in TO_ESTIMATE_KEYWORDS if k != keyword],
            max_iterations=30,
        )
        for got, want in ((base, base_free), (cam, cam_free)):
            rot, trans = pose_errors(halcon_pose_to_matrix(got), halcon_pose_to_matrix(want))
            assert rot < bound and trans < bound, (keyword, rot, trans, bound)


@pytest.mark.parametrize("setup, scale", [("moving", 1.0), ("moving", 1000.0), ("stationary", 1.0)])
def test_inverted_rel_poses_are_named(setup, scale):
    # A trial: the robot's tool-in-base poses passed as a moving camera's MRelPoses without pose_invert (the seed's
    # own warning) only said "not converged", the camera 720 mm off. The warning now names the direction.
    scene = make_scene(setup, num_images=10, seed=4)
    tuples = _tuples(scene, scale)
    rel = np.array(tuples["m_rel_poses"]).reshape(-1, 7)
    tuples["m_rel_poses"] = [v for p in rel for v in matrix_to_halcon_pose(np.linalg.inv(halcon_pose_to_matrix(p)), 0)]
    with pytest.warns(GraphcalWarning, match="MRelPoses look inverted") as caught:
        halcon.hand_eye_calibration(**tuples, **_start_poses(scene, scale=scale), max_iterations=20)
    assert any("pose_invert" in str(w.message) for w in caught)
    # As given (the right direction): no such words.
    with warnings.catch_warnings():
        warnings.simplefilter("error", GraphcalWarning)
        halcon.hand_eye_calibration(**_tuples(scene, scale), **_start_poses(scene, scale=scale), max_iterations=20)
