"""The HALCON-named pose operators, against HALCON's own files and written-out matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest

import graphcal.halcon as hal
from graphcal.errors import InputError
from graphcal.halcon import (
    affine_trans_point_3d,
    convert_pose_type,
    create_pose,
    get_pose_type,
    hom_mat3d_compose,
    hom_mat3d_identity,
    hom_mat3d_invert,
    hom_mat3d_rotate,
    hom_mat3d_rotate_local,
    hom_mat3d_to_pose,
    hom_mat3d_translate,
    hom_mat3d_translate_local,
    pose_compose,
    pose_invert,
    pose_to_hom_mat3d,
    read_pose,
    write_pose,
)


def Rx(rad):
    c, s = math.cos(rad), math.sin(rad)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(rad):
    c, s = math.cos(rad), math.sin(rad)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(rad):
    c, s = math.cos(rad), math.sin(rad)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def H_of(R, t):
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = t
    return H


def as44(hm):
    return np.vstack([np.asarray(hm, float).reshape(3, 4), [0, 0, 0, 1]])


def test_all_names_exported():
    for name in hal.poses.__all__:
        assert getattr(hal, name) is getattr(hal.poses, name)


# --- the seed's ZYZ recipe ---------------------------------------------------------------------------------


def test_seed_zyz_recipe():
    phi1, phi2, phi3 = 0.4, -1.1, 2.5  # radians, as hom_mat3d_rotate takes them
    Tx, Ty, Tz = 0.12, -0.34, 0.56
    ident = hom_mat3d_identity()
    rot_z = hom_mat3d_rotate(ident, phi3, "z", 0, 0, 0)
    rot_zy = hom_mat3d_rotate(rot_z, phi2, "y", 0, 0, 0)
    rot_zyz = hom_mat3d_rotate(rot_zy, phi1, "z", 0, 0, 0)
    base_H_tool = hom_mat3d_translate(rot_zyz, Tx, Ty, Tz)
    rob_pose = hom_mat3d_to_pose(base_H_tool)

    # The product written out: Rz(phi1) Ry(phi2) Rz(phi3), then the translation.
    c1, s1, c2, s2, c3, s3 = (
        math.cos(phi1),
        math.sin(phi1),
        math.cos(phi2),
        math.sin(phi2),
        math.cos(phi3),
        math.sin(phi3),
    )
    R_expected = np.array(
        [
            [c1 * c2 * c3 - s1 * s3, -c1 * c2 * s3 - s1 * c3, c1 * s2],
            [s1 * c2 * c3 + c1 * s3, -s1 * c2 * s3 + c1 * c3, s1 * s2],
            [-s2 * c3, s2 * s3, c2],
        ]
    )
    np.testing.assert_allclose(as44(base_H_tool), H_of(R_expected, [Tx, Ty, Tz]), atol=1e-15)
    assert rob_pose[6] == 0
    np.testing.assert_allclose(rob_pose[:3], [Tx, Ty, Tz], atol=1e-15)
    # The type-0 pose means Rx(a) Ry(b) Rz(g) with angles in degrees.
    a, b, g = (math.radians(v) for v in rob_pose[3:6])
    np.testing.assert_allclose(Rx(a) @ Ry(b) @ Rz(g), R_expected, atol=1e-13)


# --- pose_invert against HALCON's own output ----------------------------------------------------------------


def test_pose_invert_reproduces_halcon(halcon_files):
    base_in_cam = read_pose(halcon_files / "halcon24.11_base_in_camera_pose.dat")
    halcon_inverse = read_pose(halcon_files / "halcon24.11_camera_in_base_pose_inverted.dat")
    ours = pose_invert(base_in_cam)
    assert ours[6] == halcon_inverse[6] == 0
    np.testing.assert_allclose(ours[:6], halcon_inverse[:6], rtol=0, atol=1e-10)
    # and back
    np.testing.assert_allclose(pose_invert(halcon_inverse)[:6], base_in_cam[:6], rtol=0, atol=1e-10)


def test_pose_invert_keeps_type_and_handles_tuples():
    p1 = create_pose(0.1, 0.2, 0.3, 10, 20, 30, "R(p-T)", "abg", "coordinate_system")
    p2 = create_pose(0.1, 0.2, 0.3, 0.1, 0.2, 0.3, "Rp+T", "rodriguez", "point")
    inv = pose_invert(p1 + p2)
    assert len(inv) == 14 and inv[6] == 11 and inv[13] == 4
    for p, q in ((p1, inv[:7]), (p2, inv[7:])):
        np.testing.assert_allclose(as44(pose_to_hom_mat3d(q)) @ as44(pose_to_hom_mat3d(p)), np.eye(4), atol=1e-14)


# --- create / convert / hom_mat3d <-> pose --------------------------------------------------------------------


def test_create_pose_and_get_pose_type():
    assert create_pose(1, 2, 3, 4, 5, 6) == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0]
    p = create_pose(1, 2, 3, -10, 5, 6, "R(p-T)", "rodriguez", "coordinate_system")
    assert p == [1.0, 2.0, 3.0, -10.0, 5.0, 6.0, 13]  # values kept as given
    assert get_pose_type(p) == ("R(p-T)", "rodriguez", "coordinate_system")


def test_pose_to_hom_mat3d_layout():
    hm = pose_to_hom_mat3d([1, 2, 3, 0, 0, 90, 0])
    np.testing.assert_allclose(hm, [0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3], atol=1e-15)
    assert len(hm) == 12


def test_hom_mat3d_to_pose_type0_wrapped():
    H = H_of(Rx(math.radians(-20)) @ Ry(math.radians(-30)) @ Rz(math.radians(-40)), [1, 2, 3])
    pose = hom_mat3d_to_pose(list(H[:3].reshape(-1)))
    np.testing.assert_allclose(pose, [1, 2, 3, 340, 330, 320, 0], atol=1e-12)


@pytest.mark.parametrize(
    "target",
    [
        (o, r, v)
        for o in ("Rp+T", "R(p-T)")
        for r in ("gba", "abg", "rodriguez")
        for v in ("point", "coordinate_system")
    ],
)
def test_convert_pose_type_keeps_transform(target):
    src = create_pose(0.1, -0.2, 0.3, 15, 25, 35)
    out = convert_pose_type(src, *target)
    assert get_pose_type(out) == target
    np.testing.assert_allclose(pose_to_hom_mat3d(out), pose_to_hom_mat3d(src), atol=1e-14)


def test_pose_compose_product_and_types():
    L = [0.1, 0.2, 0.3, 10, 20, 30, 0]
    R = [-0.3, 0.1, 0.5, 40, 50, 60, 0]
    HL = H_of(Rx(math.radians(10)) @ Ry(math.radians(20)) @ Rz(math.radians(30)), L[:3])
    HR = H_of(Rx(math.radians(40)) @ Ry(math.radians(50)) @ Rz(math.radians(60)), R[:3])
    out = pose_compose(L, R)
    assert out[6] == 0
    np.testing.assert_allclose(as44(pose_to_hom_mat3d(out)), HL @ HR, atol=1e-14)
    # same non-zero types keep the type, different types give type 0 (HALCON's rule)
    L2 = convert_pose_type(L, "Rp+T", "abg", "point")
    R2 = convert_pose_type(R, "Rp+T", "abg", "point")
    assert pose_compose(L2, R2)[6] == 2
    assert pose_compose(L2, R)[6] == 0
    # one pose against several
    many = pose_compose(L, R + R)
    assert len(many) == 14 and many[:7] == pytest.approx(out)


# --- hom_mat3d operators ----------------------------------------------------------------------------------------


def test_hom_mat3d_rotate_about_point_is_applied_after():
    H = H_of(Ry(0.3), [1, 2, 3])
    p = np.array([0.5, -1.0, 2.0])
    out = as44(hom_mat3d_rotate(list(H[:3].reshape(-1)), 0.7, "x", *p))
    Tp, Tm = H_of(np.eye(3), p), H_of(np.eye(3), -p)
    np.testing.assert_allclose(out, Tp @ H_of(Rx(0.7), [0, 0, 0]) @ Tm @ H, atol=1e-14)
    # the fixed point stays put under the added rotation
    fixed = as44(hom_mat3d_rotate(hom_mat3d_identity(), 1.2, [1, 1, 0], *p))
    np.testing.assert_allclose(fixed @ np.r_[p, 1], np.r_[p, 1], atol=1e-14)
    # axis vector (0, 0, 5) is the z axis
    np.testing.assert_allclose(
        as44(hom_mat3d_rotate(hom_mat3d_identity(), 0.4, [0, 0, 5], 0, 0, 0)), H_of(Rz(0.4), [0, 0, 0]), atol=1e-15
    )


def test_hom_mat3d_translate_and_local_variants():
    H = H_of(Rz(math.pi / 2), [1, 0, 0])
    hm = list(H[:3].reshape(-1))
    np.testing.assert_allclose(as44(hom_mat3d_translate(hm, 0, 0, 1)), H_of(Rz(math.pi / 2), [1, 0, 1]), atol=1e-15)
    # local x of a frame rotated 90 deg about z is the global y
    np.testing.assert_allclose(as44(hom_mat3d_translate_local(hm, 1, 0, 0))[:3, 3], [1, 1, 0], atol=1e-15)
    np.testing.assert_allclose(as44(hom_mat3d_rotate_local(hm, 0.3, "x")), H @ H_of(Rx(0.3), [0, 0, 0]), atol=1e-15)


def test_hom_mat3d_compose_and_invert():
    A = H_of(Rx(0.2) @ Rz(0.5), [1, 2, 3])
    B = H_of(Ry(-0.4), [0, -1, 0.5])
    ha, hb = list(A[:3].reshape(-1)), list(B[:3].reshape(-1))
    np.testing.assert_allclose(as44(hom_mat3d_compose(ha, hb)), A @ B, atol=1e-14)
    np.testing.assert_allclose(as44(hom_mat3d_invert(ha)) @ A, np.eye(4), atol=1e-14)


def test_affine_trans_point_3d():
    hm = pose_to_hom_mat3d([1, 2, 3, 0, 0, 90, 0])
    assert affine_trans_point_3d(hm, 1, 0, 0) == pytest.approx((1, 3, 3))
    qx, qy, qz = affine_trans_point_3d(hm, [1, 0], [0, 1], [0, 0])
    assert qx == pytest.approx([1, 0]) and qy == pytest.approx([3, 2]) and qz == pytest.approx([3, 3])


# --- files ---------------------------------------------------------------------------------------------------


def _without_version_line(data: bytes) -> bytes:
    return b"\n".join(line for line in data.split(b"\n") if b" --  " not in line)


@pytest.mark.parametrize(
    "name",
    ["halcon12_pose_mm.dat", "halcon24.11_base_in_camera_pose.dat", "halcon24.11_camera_in_base_pose_inverted.dat"],
)
def test_write_pose_reproduces_halcon_files(halcon_files, tmp_path, name):
    out = tmp_path / name
    write_pose(read_pose(halcon_files / name), out)
    assert _without_version_line(out.read_bytes()) == _without_version_line((halcon_files / name).read_bytes())


def test_write_pose_overwrites_like_halcon(tmp_path):
    out = tmp_path / "p.dat"
    write_pose([1, 2, 3, 4, 5, 6, 0], out)
    write_pose([7, 8, 9, 10, 11, 12, 2], out)
    assert read_pose(out) == [7, 8, 9, 10, 11, 12, 2]


# --- malformed inputs --------------------------------------------------------------------------------------------

RIGID = pose_to_hom_mat3d([0.1, 0.2, 0.3, 10, 20, 30, 0])
SCALED = [2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]


@pytest.mark.parametrize(
    "call, param",
    [
        (lambda: hom_mat3d_to_pose(RIGID[:11]), "hom_mat3d"),
        (lambda: hom_mat3d_to_pose(SCALED), "hom_mat3d"),
        (lambda: hom_mat3d_to_pose(RIGID[:-1] + [float("nan")]), "hom_mat3d"),
        (lambda: hom_mat3d_invert("identity"), "hom_mat3d"),
        (lambda: hom_mat3d_rotate(RIGID, 0.1, "w", 0, 0, 0), "axis"),
        (lambda: hom_mat3d_rotate(RIGID, 0.1, [0, 0, 0], 0, 0, 0), "axis"),
        (lambda: hom_mat3d_rotate(RIGID, float("nan"), "x", 0, 0, 0), "phi"),
        (lambda: hom_mat3d_rotate(RIGID, 0.1, "x", 0, None, 0), "py"),
        (lambda: hom_mat3d_translate(RIGID, 0, 0, "1"), "tz"),
        (lambda: hom_mat3d_compose(RIGID, SCALED), "hom_mat3d_right"),
        (lambda: affine_trans_point_3d(RIGID, [1, 2], [1], [1, 2]), "py"),
        (lambda: create_pose(0, 0, 0, 0, 0, 0, "Rp-T"), "order_of_transform"),
        (lambda: create_pose(0, 0, 0, 0, 0, 0, "Rp+T", "xyz"), "order_of_rotation"),
        (lambda: create_pose(0, 0, 0, 0, 0, 0, "Rp+T", "gba", "camera"), "view_of_transform"),
        (lambda: create_pose(0, 0, float("inf"), 0, 0, 0), "tz"),
        (lambda: pose_to_hom_mat3d([0, 0, 0, 0, 0, 0]), "pose"),
        (lambda: pose_to_hom_mat3d([0, 0, 0, 0, 0, 0, 6]), "pose"),
        (lambda: pose_invert([0] * 13), "pose"),
        (lambda: pose_compose([0] * 14, [0] * 21), "pose_right"),
        (lambda: convert_pose_type([0] * 7, "Rp+T", "gba", "points"), "view_of_transform"),
    ],
)
def test_malformed_inputs(call, param):
    with pytest.raises(InputError) as info:
        call()
    assert info.value.parameter.startswith(param), str(info.value)
