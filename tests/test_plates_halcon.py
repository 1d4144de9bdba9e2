"""HALCON's plate operators: gen_caltab vs HALCON's own .descr files, caltab_points, find_caltab +
find_marks_and_pose on sim_caltab images (against the rendered truth), the seed's example program on rendered
images, disp_caltab, bad input."""

from __future__ import annotations

import re

import numpy as np
import pytest
from _scenes import perturb, pose_errors

from graphcal import halcon
from graphcal.cameras import DivisionCamera
from graphcal.errors import FileFormatError, GraphcalError, InputError
from graphcal.plates import HalconCaltab
from graphcal.pose import halcon_pose_to_matrix, matrix_to_halcon_pose
from graphcal.synthetic import make_scene

# The two HALCON-written files and the gen_caltab arguments that produced them (README of halcon-files).
DESCR_FILES = {
    "halcon12_caltab_100mm.descr": (7, 7, 0.0125, 0.5),
    "halcon18.11_caltab_30mm.descr": (7, 7, 0.00375, 0.5),
}


def small_camera() -> DivisionCamera:
    """640 x 512, f = 1000 px, barrel distortion: 12.5 mm marks at 0.25-0.45 m are 28-50 px apart."""
    return DivisionCamera(focus=0.008, kappa=-900.0, sx=8.0e-6, sy=8.0e-6, cx=322.4, cy=251.7, width=640, height=512)


# ------------------------------------------------------------------------------------------ .descr files
@pytest.mark.parametrize("name", sorted(DESCR_FILES))
def test_gen_caltab_reproduces_halcon_descr_byte_for_byte(halcon_files, tmp_path, name):
    reference = (halcon_files / name).read_bytes()
    x_num, y_num, mark_dist, ratio = DESCR_FILES[name]
    descr, ps = tmp_path / "plate.descr", tmp_path / "plate.ps"
    halcon.gen_caltab(x_num, y_num, mark_dist, ratio, str(descr), str(ps))
    ours = descr.read_bytes().split(b"\n")
    theirs = reference.split(b"\n")
    assert len(ours) == len(theirs)
    assert theirs[1].startswith(b"# HALCON Version ") and ours[1].startswith(b"# graphcal ")
    assert re.fullmatch(rb"# graphcal \S+ --  \w{3} \w{3} \d\d \d\d:\d\d:\d\d \d{4}", ours[1])
    for k, (a, b) in enumerate(zip(ours, theirs)):
        if k != 1:
            assert a == b, f"line {k + 1}: {a!r} != {b!r}"
    # With HALCON's version line the whole file is identical (trailing space of the 'i' line included).
    plate = HalconCaltab(x_num, y_num, mark_dist, ratio)
    assert plate.descr_text(theirs[1].decode()).encode() == reference
    assert b"\ni -" in reference and any(line.startswith(b"i ") and line.endswith(b" ") for line in theirs)


@pytest.mark.parametrize("name", sorted(DESCR_FILES))
def test_caltab_points_reads_halcon_descr(halcon_files, name):
    _, _, d, _ = DESCR_FILES[name]
    x, y, z = halcon.caltab_points(str(halcon_files / name))
    # Independent truth: marks at (i d, j d), i, j in -3..3, row by row from y = -3d, x increasing.
    expected = np.array([[i * d, j * d] for j in range(-3, 4) for i in range(-3, 4)])
    np.testing.assert_allclose(np.column_stack([x, y]), expected, atol=1e-12)
    assert z == [0.0] * 49
    plate = HalconCaltab.from_descr(halcon_files / name)
    np.testing.assert_allclose(plate.radii, d / 4, rtol=1e-12)
    np.testing.assert_allclose(plate.frame, [-4 * d, 4 * d, 4 * d, -4 * d], atol=1e-12)
    np.testing.assert_allclose(plate.rim, [-4.1 * d, 4.1 * d, 4.1 * d, -4.1 * d], atol=1e-12)
    np.testing.assert_allclose(plate.triangle, [-4 * d, -3 * d, -3 * d, -4 * d], atol=1e-12)
    assert plate.frame_width == pytest.approx(d / 4)


def test_gen_caltab_non_square_and_postscript(tmp_path):
    descr, ps = tmp_path / "p.descr", tmp_path / "p.ps"
    halcon.gen_caltab(5, 3, 0.01, 0.6, str(descr), str(ps))
    text = descr.read_text()
    assert "# 3 rows x 5 columns" in text and "Width, height of calibration plate [meter]: 0.06, 0.04" in text
    assert "\nr 3\n" in text and "\nc 5\n" in text and "\no -0.031 0.021 0.031 -0.021\n" in text
    assert "\nt -0.03 -0.01 -0.02 -0.02\n" in text and "\nw 0.0025\n" in text
    x, y, _ = halcon.caltab_points(str(descr))
    assert x[:5] == pytest.approx([-0.02, -0.01, 0.0, 0.01, 0.02]) and y[::5] == pytest.approx([-0.01, 0.0, 0.01])
    body = ps.read_text()
    assert body.startswith("%!PS-Adobe-3.0")
    # Page = rim (62 x 42 mm) + 10 mm margins + caption band, in points.
    w_pt = float(re.search(r"%%HiResBoundingBox: 0 0 ([\d.]+) ([\d.]+)", body).group(1))
    assert w_pt == pytest.approx((62 + 20) * 72 / 25.4, abs=1e-3)
    # HALCON overwrites: a second call replaces both files.
    halcon.gen_caltab(7, 7, 0.0125, 0.5, str(descr), str(ps))
    assert "# 7 rows x 7 columns" in descr.read_text()


def test_pythonic_write_never_overwrites(tmp_path):
    plate = HalconCaltab()
    target = tmp_path / "c.descr"
    plate.write_descr(target)
    with pytest.raises(InputError, match="overwrite=True"):
        plate.write_descr(target)
    plate.write_descr(target, overwrite=True)
    for writer in (plate.to_svg, plate.to_pdf, plate.to_ps):
        out = writer(tmp_path / f"p.{writer.__name__}")
        with pytest.raises(InputError, match="exists"):
            writer(out)
    assert not list(tmp_path.glob(".*.tmp"))  # no temporary files left behind


@pytest.mark.parametrize(
    "change, problem",
    [
        (lambda t: t.replace("r 7\n", "r 7 7\n"), "'r' needs 1 value"),
        (lambda t: t.replace("c 7\n", "c seven\n"), "not a number"),
        (lambda t: t.replace("w 0.003125\n", ""), "no 'w' line"),
        (lambda t: t.replace("\n0.0375 0.0375 0.003125\n", "\n"), "found 48 marks"),
        (lambda t: t.replace("z 0\n", "z 0\nz 0\n"), "given twice"),
        (lambda t: t.replace("-0.025 -0.0375 0.003125", "-0.025 -0.0375"), "expected a key"),
    ],
)
def test_malformed_descr_rejected_with_line(halcon_files, tmp_path, change, problem):
    text = (halcon_files / "halcon12_caltab_100mm.descr").read_text()
    bad = tmp_path / "bad.descr"
    bad.write_text(change(text))
    with pytest.raises(FileFormatError, match=problem) as info:
        halcon.caltab_points(str(bad))
    assert str(bad) in str(info.value)


def test_bad_gen_caltab_arguments(tmp_path):
    d, p = str(tmp_path / "a.descr"), str(tmp_path / "a.ps")
    for args, name in (
        ((1, 7, 0.01, 0.5), "x_num"),
        ((7, 7, -0.01, 0.5), "mark_dist"),
        ((7, 7, 0.01, 1.0), "diameter_ratio"),
        ((7.5, 7, 0.01, 0.5), "x_num"),
    ):
        with pytest.raises(InputError, match=name):
            halcon.gen_caltab(*args, d, p)
    with pytest.raises(InputError, match="missing.descr: no such file"):
        halcon.caltab_points(str(tmp_path / "missing.descr"))


# ------------------------------------------------------------------------------------------ images
@pytest.fixture(scope="module")
def descr_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("caltab")
    halcon.gen_caltab(7, 7, 0.0125, 0.5, str(folder / "caltab.descr"), str(folder / "caltab.ps"))
    return str(folder / "caltab.descr")


def _truth_pixels(camera, cam_H_cal, descr):
    x, y, z = halcon.caltab_points(descr)
    p = np.column_stack([x, y, z]) @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3]
    return camera.project(p)


def test_find_marks_and_pose_on_sim_caltab(descr_file):
    camera = small_camera()
    scene = make_scene("moving", camera=camera, num_images=4, pixel_noise=0.0, seed=21, max_tilt_deg=40)
    cam_param = camera.to_halcon("legacy")
    for cam_H_cal in scene.cam_H_cal:
        pose = matrix_to_halcon_pose(cam_H_cal)
        image = halcon.sim_caltab(descr_file, cam_param, pose, 128, 224, 32, 0.5)
        assert image.dtype == np.uint8 and image.shape == (512, 640)
        region = halcon.find_caltab(image, descr_file, 3, 150, 5)
        assert region.dtype == bool and region.shape == image.shape
        rows, cols, start_pose = halcon.find_marks_and_pose(image, region, descr_file, cam_param, 128, 10)
        truth = _truth_pixels(camera, cam_H_cal, descr_file)
        err = np.column_stack([cols, rows]) - truth
        assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.05
        rot, trans = pose_errors(halcon_pose_to_matrix(start_pose), cam_H_cal)
        assert np.degrees(rot) < 0.05 and trans < 2e-4
        assert len(start_pose) == 7 and start_pose[6] == 0


def test_marks_keep_their_order_when_the_plate_turns(descr_file):
    """Rolling the plate by 90, 180, 270 degrees about its normal: mark 0 stays at the triangle's corner."""
    camera = small_camera()
    base = make_scene("moving", camera=camera, num_images=3, pixel_noise=0.0, seed=4, max_tilt_deg=20).cam_H_cal[0]
    cam_param = camera.to_halcon("legacy")
    for angle in (90, 180, 270):
        c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
        roll = np.eye(4)
        roll[:2, :2] = [[c, -s], [s, c]]
        cam_H_cal = base @ roll
        image = halcon.sim_caltab(descr_file, cam_param, matrix_to_halcon_pose(cam_H_cal), 128, 224, 32, 0.5)
        rows, cols, _ = halcon.find_marks_and_pose(
            image, halcon.find_caltab(image, descr_file, 3, 150, 5), descr_file, cam_param
        )
        err = np.column_stack([cols, rows]) - _truth_pixels(camera, cam_H_cal, descr_file)
        assert np.abs(err).max() < 0.1


def test_disp_caltab_draws_over_the_marks(descr_file):
    camera = small_camera()
    cam_H_cal = make_scene("moving", camera=camera, num_images=3, pixel_noise=0.0, seed=2).cam_H_cal[0]
    cam_param = camera.to_halcon("legacy")
    pose = matrix_to_halcon_pose(cam_H_cal)
    image = halcon.sim_caltab(descr_file, cam_param, pose, 128, 224, 32, 0.5)
    out = halcon.disp_caltab(image, descr_file, cam_param, pose, 1.0)
    assert out.shape == (512, 640, 3) and out.dtype == np.uint8
    rgb = out.astype(int)
    green = (rgb[:, :, 1] - rgb[:, :, 0] > 60) & (rgb[:, :, 1] - rgb[:, :, 2] > 60)  # drawn green (anti-aliased)
    # Every mark's projected contour passes near its true edge: green pixels at radius r from each centre.
    plate = HalconCaltab.from_descr(descr_file)
    truth = _truth_pixels(camera, cam_H_cal, descr_file)
    edge = plate.points[:, :2] + np.array([plate.radii[0], 0.0])
    edge_px = camera.project(np.column_stack([edge, np.zeros(49)]) @ cam_H_cal[:3, :3].T + cam_H_cal[:3, 3])
    for p in edge_px:
        x, y = int(round(p[0])), int(round(p[1]))
        assert green[y - 1 : y + 2, x - 1 : x + 2].any()
    assert not green[np.rint(truth[:, 1]).astype(int), np.rint(truth[:, 0]).astype(int)].all()


def test_facade_bad_input(descr_file):
    camera = small_camera()
    cam_param = camera.to_halcon("legacy")
    image = np.full((512, 640), 200, np.uint8)
    with pytest.raises(InputError, match="size_gauss"):
        halcon.find_caltab(image, descr_file, 4, 150, 5)
    with pytest.raises(InputError, match="no calibration plate found"):
        halcon.find_caltab(image, descr_file, 3, 150, 5)
    with pytest.raises(InputError, match="cal_plate_region"):
        halcon.find_marks_and_pose(image, np.ones((10, 10), bool), descr_file, cam_param)
    with pytest.raises(InputError, match="image"):
        halcon.find_marks_and_pose(np.zeros((100, 100), np.uint8), np.ones((100, 100), bool), descr_file, cam_param)
    with pytest.raises(InputError, match="image"):
        halcon.find_marks_and_pose(image, np.ones(image.shape, bool), descr_file, cam_param)
    with pytest.raises(InputError, match="cal_plate_pose"):
        halcon.sim_caltab(descr_file, cam_param, [0, 0, 0.3], 128, 224, 32, 1.0)
    with pytest.raises(InputError, match="gray_marks"):
        halcon.sim_caltab(descr_file, cam_param, [0, 0, 0.3, 0, 0, 0, 0], 128, 224, 300, 1.0)
    with pytest.raises(InputError, match="cam_H_obj"):  # the back of the plate
        halcon.sim_caltab(descr_file, cam_param, [0, 0, 0.3, 180, 0, 0, 0], 128, 224, 32, 1.0)
    with pytest.raises(GraphcalError):
        halcon.find_caltab("not an image", descr_file, 3, 150, 5)


# ------------------------------------------------------------------------------------------ the seed's example
def test_seed_example_program_on_sim_caltab_images(tmp_path, descr_file):
    """The seed's example program, both branches, with images rendered by sim_caltab."""
    camera = small_camera()
    for moving in (True, False):
        setup = "moving" if moving else "stationary"
        scene = make_scene(setup, camera=camera, num_images=12, pixel_noise=0.0, seed=31, max_tilt_deg=35)
        problem = scene.problem
        folder = tmp_path / setup
        folder.mkdir()
        halcon.write_cam_par(camera.to_halcon("legacy"), str(folder / "campar.dat"))
        for i, h in enumerate(problem.base_H_tool):
            halcon.write_pose(matrix_to_halcon_pose(h), str(folder / f"robpose_{i:02d}.dat"))
        rng = np.random.default_rng(5)
        x_name, z_name = problem.unknown_names
        start_file = "cam_P_tool.dat" if moving else "tool_P_cal.dat"
        start_truth = scene.truth[x_name] if moving else scene.truth[z_name]
        halcon.write_pose(matrix_to_halcon_pose(perturb(start_truth, 5, 20, rng)), str(folder / start_file))

        cam_param = halcon.read_cam_par(str(folder / "campar.dat"))
        cal_descr = descr_file
        x, y, z = halcon.caltab_points(cal_descr)
        r_coord, c_coord, x_coord, y_coord, z_coord, num_marker, m_rel_poses = [], [], [], [], [], [], []
        for i in range(problem.num_images):
            # read_image(Image, 'calib_'+i$'02d'): the image is rendered from the true plate pose.
            image = halcon.sim_caltab(
                cal_descr, cam_param, matrix_to_halcon_pose(scene.cam_H_cal[i]), 128, 224, 32, 0.5
            )
            cal_plate = halcon.find_caltab(image, cal_descr, 3, 150, 5)
            r_tmp, c_tmp, start_pose = halcon.find_marks_and_pose(image, cal_plate, cal_descr, cam_param, 128, 10)
            r_coord += r_tmp
            c_coord += c_tmp
            x_coord += x
            y_coord += y
            z_coord += z
            num_marker.append(len(r_tmp))
            rob_pose = halcon.read_pose(str(folder / f"robpose_{i:02d}.dat"))
            if moving:
                rob_pose = halcon.hom_mat3d_to_pose(halcon.hom_mat3d_invert(halcon.pose_to_hom_mat3d(rob_pose)))
            m_rel_poses += rob_pose
            if i == 0:
                cam_p_cal = start_pose
                rel_pose0 = rob_pose
        cam_H_cal = halcon.pose_to_hom_mat3d(cam_p_cal)
        if moving:
            cam_start_pose = halcon.read_pose(str(folder / "cam_P_tool.dat"))
            cam_H_base = halcon.hom_mat3d_compose(
                halcon.pose_to_hom_mat3d(cam_start_pose), halcon.pose_to_hom_mat3d(rel_pose0)
            )
            base_H_cal = halcon.hom_mat3d_compose(halcon.hom_mat3d_invert(cam_H_base), cam_H_cal)
            base_start_pose = halcon.hom_mat3d_to_pose(base_H_cal)
        else:
            base_start_pose = halcon.read_pose(str(folder / "tool_P_cal.dat"))
            base_H_cal = halcon.hom_mat3d_compose(
                halcon.pose_to_hom_mat3d(rel_pose0), halcon.pose_to_hom_mat3d(base_start_pose)
            )
            cam_start_pose = halcon.hom_mat3d_to_pose(
                halcon.hom_mat3d_compose(cam_H_cal, halcon.hom_mat3d_invert(base_H_cal))
            )
        base_final, cam_final, num_errors = halcon.hand_eye_calibration(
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
        for est, name in ((cam_final, x_name), (base_final, z_name)):
            rot, trans = pose_errors(halcon_pose_to_matrix(est), scene.truth[name])
            assert np.degrees(rot) < 0.02, (setup, name, np.degrees(rot))
            assert trans < 1e-4, (setup, name, trans)
        assert num_errors[-1] < 2e-5  # metres: 3D distance of the points from the lines of sight
