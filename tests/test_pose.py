"""graphcal.pose against independently written-out matrices (never against itself)."""

from __future__ import annotations

import math

import gtsam
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from graphcal.errors import GraphcalError, InputError
from graphcal.pose import (
    VALID_TYPE_CODES,
    PoseType,
    as_transform,
    as_transforms,
    check_halcon_pose,
    from_pose3,
    halcon_pose_to_matrix,
    halcon_pose_to_pose3,
    invert,
    matrix_to_halcon_pose,
    matrix_to_pose_params,
    pose3_to_halcon_pose,
    pose_params_jacobian,
    pose_params_to_matrix,
    project_to_rotation,
    rotation_angle,
    to_pose3,
)

# --- independent truth: elementary rotations written out here, angles in degrees -------------------------


def Rx(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def axis_angle(n, theta):
    """Rotation by theta (radians) about unit n, by the classic Rodrigues formula (not the Cayley form)."""
    n = np.asarray(n, float)
    K = np.array([[0, -n[2], n[1]], [n[2], 0, -n[0]], [-n[1], n[0], 0]])
    return np.eye(3) + math.sin(theta) * K + (1 - math.cos(theta)) * K @ K


def expected_rotation(code, r):
    """R of the three rotation values for a type code, from the documented definitions."""
    sign = -1.0 if code & 8 else 1.0
    a, b, g = (sign * v for v in r)
    if code & 4:  # Gibbs vector: |r| = tan(theta/2), direction = axis
        v = np.array([a, b, g])
        n = np.linalg.norm(v)
        return np.eye(3) if n == 0 else axis_angle(v / n, 2 * math.atan(n))
    if code & 2:
        return Rz(g) @ Ry(b) @ Rx(a)
    return Rx(a) @ Ry(b) @ Rz(g)


def expected_matrix(code, params):
    T = np.asarray(params[:3], float)
    R = expected_rotation(code, params[3:])
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = R @ (-T) if code & 1 else T  # R(p-T) = Rp - RT
    return H


# --- type codes ------------------------------------------------------------------------------------------

CODE_TABLE = {
    0: ("Rp+T", "gba", "point"),
    1: ("R(p-T)", "gba", "point"),
    2: ("Rp+T", "abg", "point"),
    3: ("R(p-T)", "abg", "point"),
    4: ("Rp+T", "rodriguez", "point"),
    5: ("R(p-T)", "rodriguez", "point"),
    8: ("Rp+T", "gba", "coordinate_system"),
    9: ("R(p-T)", "gba", "coordinate_system"),
    10: ("Rp+T", "abg", "coordinate_system"),
    11: ("R(p-T)", "abg", "coordinate_system"),
    12: ("Rp+T", "rodriguez", "coordinate_system"),
    13: ("R(p-T)", "rodriguez", "coordinate_system"),
}


@pytest.mark.parametrize("code", sorted(CODE_TABLE))
def test_pose_type_codes(code):
    pt = PoseType(*CODE_TABLE[code])
    assert pt.code == code
    back = PoseType.from_code(code)
    assert (back.order_of_transform, back.order_of_rotation, back.view_of_transform) == CODE_TABLE[code]
    assert sorted(VALID_TYPE_CODES) == sorted(CODE_TABLE)


@pytest.mark.parametrize("bad", [6, 7, 14, 15, 16, -1, 2.5, "0", None, True, float("nan")])
def test_from_code_rejects(bad):
    with pytest.raises(InputError, match="type_code"):
        PoseType.from_code(bad)


def test_pose_type_rejects_unknown_string():
    with pytest.raises(InputError, match="order_of_rotation"):
        PoseType("Rp+T", "zyx", "point")


# --- every code against written-out matrices --------------------------------------------------------------


def test_literal_matrices_type0_and_type2():
    # 90 deg about x, type 0: Rx(90) written as numbers.
    H = halcon_pose_to_matrix([0.1, 0.2, 0.3, 90, 0, 0, 0])
    np.testing.assert_allclose(H[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(H[:3, 3], [0.1, 0.2, 0.3])
    # gba vs abg differ: Rx(90) Ry(90) vs Ry(90) Rx(90).
    H0 = halcon_pose_to_matrix([0, 0, 0, 90, 90, 0, 0])
    H2 = halcon_pose_to_matrix([0, 0, 0, 90, 90, 0, 2])
    np.testing.assert_allclose(H0[:3, :3], [[0, 0, 1], [1, 0, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(H2[:3, :3], [[0, 1, 0], [0, 0, -1], [-1, 0, 0]], atol=1e-15)


def test_literal_rodriguez_and_r_minus_t():
    # Gibbs vector (0, 0, 1) = tan(45 deg) about z: a 90 deg rotation about z.
    H = halcon_pose_to_matrix([1, 0, 0, 0, 0, 1, 5])
    np.testing.assert_allclose(H[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    # R(p-T): the point T maps to the origin; (1, 0, 0) - T = 0.
    np.testing.assert_allclose(H @ [1, 0, 0, 1], [0, 0, 0, 1], atol=1e-15)
    # coordinate_system negates the values: same Gibbs vector, rotation by -90 deg.
    H12 = halcon_pose_to_matrix([0, 0, 0, 0, 0, 1, 12])
    np.testing.assert_allclose(H12[:3, :3], [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize("code", VALID_TYPE_CODES)
def test_every_code_against_written_out_products(code):
    rng = np.random.default_rng(code)
    for _ in range(20):
        t = rng.normal(size=3)
        r = rng.normal(size=3) if code & 4 else rng.uniform(-360, 360, 3)
        params = np.r_[t, r]
        np.testing.assert_allclose(pose_params_to_matrix(params, code), expected_matrix(code, params), atol=1e-13)
        np.testing.assert_allclose(
            halcon_pose_to_matrix(list(params) + [code]), expected_matrix(code, params), atol=1e-13
        )


# --- round trips (hypothesis) ------------------------------------------------------------------------------

finite = dict(allow_nan=False, allow_infinity=False)
angle = st.floats(-720, 720, **finite)
trans = st.floats(-5, 5, **finite)
gibbs = st.floats(-20, 20, **finite)
near_lock = st.sampled_from([90.0, -90.0, 270.0]).flatmap(
    lambda b: st.floats(-1e-6, 1e-6, **finite).map(lambda e: b + e)
)


def _roundtrip(code, params):
    H = pose_params_to_matrix(params, code)
    q = matrix_to_pose_params(H, code)
    H2 = pose_params_to_matrix(q, code)
    np.testing.assert_allclose(H2, H, atol=1e-11)
    # Independent truth for the result too.
    np.testing.assert_allclose(expected_matrix(code, q), H, atol=1e-11)
    if not code & 4:
        assert np.all(q[3:] >= 0) and np.all(q[3:] < 360)
        # the middle angle comes from [-90, 90] before wrapping
        assert q[4] <= 90 + 1e-9 or q[4] >= 270 - 1e-9
    return q


@settings(max_examples=150, deadline=None)
@given(
    code=st.sampled_from([c for c in VALID_TYPE_CODES if not c & 4]),
    t=st.tuples(trans, trans, trans),
    r=st.tuples(angle, angle, angle),
)
def test_roundtrip_euler(code, t, r):
    _roundtrip(code, np.r_[t, r])


@settings(max_examples=150, deadline=None)
@given(
    code=st.sampled_from([c for c in VALID_TYPE_CODES if not c & 4]),
    t=st.tuples(trans, trans, trans),
    a=angle,
    b=near_lock,
    g=angle,
)
def test_roundtrip_near_gimbal_lock(code, t, a, b, g):
    _roundtrip(code, np.r_[t, a, b, g])


@settings(max_examples=100, deadline=None)
@given(code=st.sampled_from([4, 5, 12, 13]), t=st.tuples(trans, trans, trans), r=st.tuples(gibbs, gibbs, gibbs))
def test_roundtrip_rodriguez(code, t, r):
    q = _roundtrip(code, np.r_[t, r])
    np.testing.assert_allclose(q[3:], r, rtol=1e-8, atol=1e-9)  # unique for angles < 180 deg


def test_gimbal_lock_rule_exact():
    # Documented rule: at cos(b) = 0 the z angle is 0 and the x angle takes the rest.
    # Rx(a) Ry(90) Rz(g) = Rx(a + g) Ry(90)  (both rotate about the same axis), so a' = a + g.
    for code, b in ((0, 90.0), (0, -90.0), (8, 90.0)):
        H = pose_params_to_matrix([0, 0, 0, 30.0, b, 40.0], code)
        q = matrix_to_pose_params(H, code)
        assert q[5] == 0.0
        assert q[4] == pytest.approx(b % 360.0)
        np.testing.assert_allclose(expected_matrix(code, q), H, atol=1e-13)
    # Type 0, b = +90: a' = a + g = 70.
    q = matrix_to_pose_params(pose_params_to_matrix([0, 0, 0, 30.0, 90.0, 40.0], 0), 0)
    assert q[3] == pytest.approx(70.0)


def test_rodriguez_180_deg_raises():
    H = np.diag([1.0, -1.0, -1.0, 1.0])
    with pytest.raises(InputError, match="Rodriguez"):
        matrix_to_pose_params(H, 4)


# --- Jacobian against central finite differences ------------------------------------------------------------


@pytest.mark.parametrize("code", VALID_TYPE_CODES)
def test_jacobian_central_differences(code):
    rng = np.random.default_rng(100 + code)
    for _ in range(10):
        params = np.r_[rng.normal(size=3), rng.normal(size=3) if code & 4 else rng.uniform(-180, 180, 3)]
        J = pose_params_jacobian(params, code)
        H = pose_params_to_matrix(params, code)
        Hinv = np.linalg.inv(H)
        Jn = np.zeros((6, 6))
        h = 1e-6
        for i in range(6):
            e = np.zeros(6)
            e[i] = h
            xp = gtsam.Pose3.Logmap(gtsam.Pose3(Hinv @ pose_params_to_matrix(params + e, code)))
            xm = gtsam.Pose3.Logmap(gtsam.Pose3(Hinv @ pose_params_to_matrix(params - e, code)))
            Jn[:, i] = (xp - xm) / (2 * h)
        scale = np.max(np.abs(J))
        assert np.max(np.abs(J - Jn)) <= 1e-7 * scale, (code, J, Jn)


def test_jacobian_units_are_degrees():
    # d omega_x / d Rx for type 0 at the identity is pi/180 rad per degree.
    J = pose_params_jacobian([0, 0, 0, 0, 0, 0], 0)
    assert J[0, 3] == pytest.approx(math.pi / 180)
    np.testing.assert_allclose(J[3:, :3], np.eye(3))


# --- HALCON tuples and gtsam ---------------------------------------------------------------------------------


def test_matrix_to_halcon_pose_types_and_values():
    H = np.eye(4)
    H[:3, :3] = Rz(30)
    H[:3, 3] = [1, 2, 3]
    p = matrix_to_halcon_pose(H)
    assert isinstance(p[6], int) and p[6] == 0
    assert all(isinstance(v, float) for v in p[:6])
    np.testing.assert_allclose(p[:6], [1, 2, 3, 0, 0, 30], atol=1e-12)
    p2 = matrix_to_halcon_pose(H, 2)
    np.testing.assert_allclose(p2[:6], [1, 2, 3, 0, 0, 30], atol=1e-12)
    # Rz(-30) is written as 330, as HALCON writes angles.
    H[:3, :3] = Rz(-30)
    np.testing.assert_allclose(matrix_to_halcon_pose(H)[5], 330.0)


def test_pose3_conversions():
    pose = [0.1, -0.2, 0.3, 10.0, 20.0, 30.0, 0]
    p3 = halcon_pose_to_pose3(pose)
    np.testing.assert_allclose(p3.matrix(), expected_matrix(0, pose[:6]), atol=1e-14)
    np.testing.assert_allclose(pose3_to_halcon_pose(p3)[:6], pose[:6], atol=1e-12)
    H = expected_matrix(3, [1, 2, 3, 40, 50, 60])
    np.testing.assert_allclose(from_pose3(to_pose3(H)), H, atol=1e-14)
    with pytest.raises(InputError, match="p"):
        pose3_to_halcon_pose(np.eye(4))


def test_invert_is_rigid_inverse():
    H = expected_matrix(0, [1, 2, 3, 10, 20, 30])
    np.testing.assert_allclose(invert(H) @ H, np.eye(4), atol=1e-14)
    np.testing.assert_allclose(invert(H)[:3, :3], H[:3, :3].T, atol=1e-15)


def test_rotation_angle():
    assert rotation_angle(Rz(0), Rz(30)) == pytest.approx(math.radians(30))
    assert rotation_angle(Rx(10), Rx(-170)) == pytest.approx(math.pi)
    assert rotation_angle(np.eye(3), axis_angle([0, 0, 1], 1e-9)) == pytest.approx(1e-9, rel=1e-6)
    H = np.eye(4)
    H[:3, :3] = Ry(45)
    assert rotation_angle(H, gtsam.Rot3()) == pytest.approx(math.radians(45))


def test_project_to_rotation_is_the_polar_factor():
    # m = R S with S symmetric positive definite: the nearest rotation is R (polar decomposition).
    R = Rz(30) @ Ry(-20) @ Rx(70)
    S = np.array([[1.3, 0.2, -0.1], [0.2, 0.8, 0.05], [-0.1, 0.05, 1.1]])
    np.testing.assert_allclose(project_to_rotation(R @ S), R, atol=1e-14)
    # the sum of rotations close to one another projects to a rotation near their mean
    Q = project_to_rotation(Rz(10) + Rz(12) + Rz(14))
    np.testing.assert_allclose(Q, Rz(12), atol=1e-14)
    # a reflection is turned into a rotation (determinant +1), not returned
    P = project_to_rotation(R @ np.diag([1.0, 1.0, -1.0]))
    np.testing.assert_allclose(P.T @ P, np.eye(3), atol=1e-14)
    assert np.linalg.det(P) == pytest.approx(1.0)


@pytest.mark.parametrize(
    "bad, problem", [(np.eye(4), "3x3"), ([[1, 0], [0, 1]], "3x3"), (np.full((3, 3), np.nan), "finite"), ("R", "3x3")]
)
def test_project_to_rotation_rejects(bad, problem):
    with pytest.raises(InputError, match=f"^m: .*{problem}"):
        project_to_rotation(bad)


def test_project_to_rotation_stays_importable_from_initialize():
    from graphcal.initialize import project_to_rotation as from_initialize

    assert from_initialize is project_to_rotation


def test_pose_reexports_the_transforms():
    import graphcal.pose
    import graphcal.transforms

    for name in graphcal.transforms.__all__:
        assert getattr(graphcal.pose, name) is getattr(graphcal.transforms, name), name


# --- as_transform / as_transforms -----------------------------------------------------------------------------


def test_as_transform_accepts_and_cleans():
    H = expected_matrix(0, [1, 2, 3, 10, 20, 30])
    noisy = H.copy()
    noisy[:3, :3] += 1e-8
    out = as_transform(noisy, "cam_H_tool")
    assert out.dtype == np.float64 and out is not noisy
    np.testing.assert_allclose(out[:3, :3].T @ out[:3, :3], np.eye(3), atol=1e-14)
    np.testing.assert_allclose(out, H, atol=1e-7)
    np.testing.assert_allclose(as_transform(gtsam.Pose3(H), "x"), H, atol=1e-14)
    assert as_transform(H.tolist(), "x").shape == (4, 4)


@pytest.mark.parametrize(
    "bad, problem",
    [
        (np.eye(3), "shape"),
        (np.full((4, 4), np.nan), "finite"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "orthonormal"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1.0]]), "last row"),
        ("eye", "string"),
        (None, "4x4"),
    ],
)
def test_as_transform_rejects(bad, problem):
    with pytest.raises(InputError, match="cam_H_tool") as info:
        as_transform(bad, "cam_H_tool")
    assert problem in str(info.value)


def test_as_transforms():
    Hs = [expected_matrix(0, [i, 0, 0, 10 * i, 0, 0]) for i in range(3)]
    out = as_transforms(Hs, "base_H_tool")
    assert out.shape == (3, 4, 4)
    assert as_transforms(np.stack(Hs), "x").shape == (3, 4, 4)
    assert as_transforms([gtsam.Pose3(H) for H in Hs], "x").shape == (3, 4, 4)
    bad = list(Hs)
    bad[2] = np.diag([1.0, 1.0, 1.1, 1.0])
    with pytest.raises(InputError, match=r"base_H_tool\[2\]"):
        as_transforms(bad, "base_H_tool")
    with pytest.raises(InputError, match="base_H_tool"):
        as_transforms(np.eye(4), "base_H_tool")


# --- check_halcon_pose ----------------------------------------------------------------------------------------


def test_check_halcon_pose_ok():
    p = check_halcon_pose([1, 2, 3, 4, 5, 6, 2])
    assert p.shape == (7,) and p.dtype == np.float64


@pytest.mark.parametrize(
    "bad, problem",
    [
        ([1, 2, 3, 4, 5, 6], "7 values"),
        ([1, 2, 3, 4, 5, 6, 0, 0], "7 values"),
        ([1, 2, float("nan"), 4, 5, 6, 0], "finite"),
        ([1, 2, 3, 4, 5, float("inf"), 0], "finite"),
        ([1, 2, 3, 4, 5, 6, 7], "unknown pose type code 7"),
        ([1, 2, 3, 4, 5, 6, 0.5], "integer"),
        ([1, 2, 3, "4", 5, 6, 0], "number"),
        ("1 2 3 4 5 6 0", "string"),
        (5.0, "7-value"),
    ],
)
def test_check_halcon_pose_rejects(bad, problem):
    with pytest.raises(InputError, match="start_pose") as info:
        check_halcon_pose(bad, "start_pose")
    assert problem in str(info.value)
    assert isinstance(info.value, GraphcalError)


def test_params_validation():
    with pytest.raises(InputError, match="params"):
        pose_params_to_matrix([1, 2, 3], 0)
    with pytest.raises(InputError, match="params"):
        pose_params_jacobian([1, 2, 3, 4, 5, float("nan")], 0)
    with pytest.raises(InputError, match="pose_type"):
        pose_params_to_matrix([0] * 6, 6)


def test_adjoints_equal_gtsams_adjoint_map_and_skew_matrices_the_cross_product():
    from graphcal.transforms import adjoints, skew_matrices

    rng = np.random.default_rng(8)
    poses = []
    for _ in range(5):
        h = np.eye(4)
        h[:3, :3] = gtsam.Rot3.Expmap(rng.normal(0, 1.0, 3)).matrix()
        h[:3, 3] = rng.normal(0, 0.5, 3)
        poses.append(h)
    poses = np.array(poses)
    for h, ad in zip(poses, adjoints(poses)):
        np.testing.assert_allclose(ad, gtsam.Pose3(h).AdjointMap(), atol=1e-15)
    v, w = rng.normal(size=(4, 3)), rng.normal(size=(4, 3))
    np.testing.assert_allclose(np.einsum("kij,kj->ki", skew_matrices(v), w), np.cross(v, w), atol=1e-15)
