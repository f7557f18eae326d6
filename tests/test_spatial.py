"""Axioms of the VDC spatial algebra and quaternion utilities (paper eq. 5-8, eq. 20 e_o)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hule_viz import spatial as sp

N_SAMPLES = 50


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20230802)


def random_rotation(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    return Rotation.random(n, random_state=rng).as_matrix()


# --------------------------------------------------------------------------------------------
# skew
# --------------------------------------------------------------------------------------------
def test_skew_is_cross_product(rng: np.random.Generator) -> None:
    a = rng.normal(size=(N_SAMPLES, 3))
    b = rng.normal(size=(N_SAMPLES, 3))
    Sb = sp.skew_batch(a)
    for i in range(N_SAMPLES):
        S = sp.skew(a[i])
        np.testing.assert_allclose(S @ b[i], np.cross(a[i], b[i]), atol=1e-14)
        np.testing.assert_allclose(S, -S.T, atol=0)
        np.testing.assert_array_equal(Sb[i], S)
        np.testing.assert_allclose(sp.unskew(S), a[i], atol=1e-15)
    np.testing.assert_allclose(sp.unskew(Sb), a, atol=1e-15)


# --------------------------------------------------------------------------------------------
# U (eq. 5)
# --------------------------------------------------------------------------------------------
def test_U_invertible_and_inverse_formula(rng: np.random.Generator) -> None:
    R = random_rotation(rng, N_SAMPLES)
    r = rng.normal(size=(N_SAMPLES, 3))
    for i in range(N_SAMPLES):
        Ui = sp.U(R[i], r[i])
        assert abs(np.linalg.det(Ui) - 1.0) < 1e-12  # det = det(R)^2 = 1
        np.testing.assert_allclose(Ui @ sp.U_inverse(R[i], r[i]), np.eye(6), atol=1e-12)
        np.testing.assert_allclose(sp.U_inverse(R[i], r[i]), np.linalg.inv(Ui), atol=1e-12)
    Ub = sp.U_batch(R, r)
    np.testing.assert_allclose(
        Ub @ sp.U_inverse(R, r), np.broadcast_to(np.eye(6), Ub.shape), 0, 1e-12
    )


def test_U_batch_matches_single(rng: np.random.Generator) -> None:
    R = random_rotation(rng, 7)
    r = rng.normal(size=(7, 3))
    Ub = sp.U_batch(R, r)
    for i in range(7):
        np.testing.assert_allclose(Ub[i], sp.U(R[i], r[i]), atol=1e-15)


def test_power_invariance(rng: np.random.Generator) -> None:
    """(^B V)^T ^B F == (^A V)^T ^A F with ^A F = U ^B F and ^B V = U^T ^A V."""
    R = random_rotation(rng, N_SAMPLES)
    r = rng.normal(size=(N_SAMPLES, 3))
    F_B = rng.normal(size=(N_SAMPLES, 6))
    V_A = rng.normal(size=(N_SAMPLES, 6))
    Ub = sp.U_batch(R, r)
    F_A = sp.transform_force_batch(Ub, F_B)
    V_B = sp.transform_velocity_batch(Ub, V_A)
    np.testing.assert_allclose(np.sum(V_B * F_B, 1), np.sum(V_A * F_A, 1), rtol=1e-12, atol=1e-12)
    for i in range(N_SAMPLES):
        np.testing.assert_allclose(sp.transform_force(Ub[i], F_B[i]), F_A[i], atol=1e-13)
        np.testing.assert_allclose(sp.transform_velocity(Ub[i], V_A[i]), V_B[i], atol=1e-13)


def test_U_physical_meaning(rng: np.random.Generator) -> None:
    """A force at B's origin gives moment r x f at A; a rigid twist moves B's origin at v+w x r."""
    R = random_rotation(rng)
    r = rng.normal(size=3)
    f_B = rng.normal(size=3)
    F_A = sp.transform_force(sp.U(R, r), np.concatenate([f_B, np.zeros(3)]))
    f_A = R @ f_B
    np.testing.assert_allclose(F_A, np.concatenate([f_A, np.cross(r, f_A)]), atol=1e-13)

    v_A, w_A = rng.normal(size=3), rng.normal(size=3)
    V_B = sp.transform_velocity(sp.U(R, r), np.concatenate([v_A, w_A]))
    np.testing.assert_allclose(V_B[:3], R.T @ (v_A + np.cross(w_A, r)), atol=1e-13)
    np.testing.assert_allclose(V_B[3:], R.T @ w_A, atol=1e-13)


def test_U_composition(rng: np.random.Generator) -> None:
    R_AB, R_BC = random_rotation(rng, 2)
    r_AB, r_BC = rng.normal(size=(2, 3))
    U_AC = sp.U(R_AB @ R_BC, r_AB + R_AB @ r_BC)
    np.testing.assert_allclose(sp.U(R_AB, r_AB) @ sp.U(R_BC, r_BC), U_AC, atol=1e-13)


# --------------------------------------------------------------------------------------------
# quaternions
# --------------------------------------------------------------------------------------------
def _scipy_wxyz(R: np.ndarray) -> np.ndarray:
    xyzw = Rotation.from_matrix(R).as_quat()
    q = np.concatenate([xyzw[..., 3:], xyzw[..., :3]], axis=-1)
    return np.where(q[..., :1] < 0, -q, q)


def test_quaternion_round_trips(rng: np.random.Generator) -> None:
    R = random_rotation(rng, 200)
    q = sp.quat_from_rotmat(R)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-14)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(q, _scipy_wxyz(R), atol=1e-12)  # independent reference
    np.testing.assert_allclose(sp.rotmat_from_quat(q), R, atol=1e-13)
    q2 = sp.quat_normalize(rng.normal(size=(200, 4)))
    np.testing.assert_allclose(sp.quat_from_rotmat(sp.rotmat_from_quat(q2)), q2, atol=1e-12)
    # single-matrix input
    np.testing.assert_allclose(sp.quat_from_rotmat(R[0]), q[0], atol=1e-15)


def test_quat_from_rotmat_near_180_degrees(rng: np.random.Generator) -> None:
    for _ in range(20):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        for th in (np.pi, np.pi - 1e-9, np.pi - 1e-4):
            R = sp.rotmat_from_rotvec(th * u)
            np.testing.assert_allclose(sp.rotmat_from_quat(sp.quat_from_rotmat(R)), R, atol=1e-12)


def test_quat_multiply_matches_matrix_product(rng: np.random.Generator) -> None:
    p = sp.quat_normalize(rng.normal(size=(50, 4)))
    q = sp.quat_normalize(rng.normal(size=(50, 4)))
    Rp, Rq = sp.rotmat_from_quat(p), sp.rotmat_from_quat(q)
    np.testing.assert_allclose(sp.rotmat_from_quat(sp.quat_multiply(p, q)), Rp @ Rq, atol=1e-13)
    ident = sp.quat_multiply(q, sp.quat_conjugate(q))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (50, 1)), atol=1e-15)


def test_rotvec_matches_scipy(rng: np.random.Generator) -> None:
    for rv in rng.normal(size=(30, 3)):
        np.testing.assert_allclose(
            sp.rotmat_from_rotvec(rv), Rotation.from_rotvec(rv).as_matrix(), atol=1e-13
        )


def test_orientation_error_convention(rng: np.random.Generator) -> None:
    """e_o: rotation carrying the actual onto the desired attitude, world frame, shortest way."""
    for _ in range(50):
        R = random_rotation(rng)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        th = rng.uniform(0.0, np.pi - 1e-3)
        R_d = sp.rotmat_from_rotvec(th * u) @ R  # world-frame rotation of th about u
        q, q_d = sp.quat_from_rotmat(R), sp.quat_from_rotmat(R_d)
        qe = sp.quat_error(q_d, q)
        assert qe[0] >= 0.0
        np.testing.assert_allclose(sp.rotmat_from_quat(qe), R_d @ R.T, atol=1e-12)
        np.testing.assert_allclose(sp.orientation_error(q_d, q, exact=True), th * u, atol=1e-9)
        np.testing.assert_allclose(sp.orientation_error(q_d, q), 2 * np.sin(th / 2) * u, atol=1e-12)
        # q and -q are the same attitude: the error must not change
        np.testing.assert_allclose(sp.orientation_error(q_d, -q), sp.orientation_error(q_d, q))
        np.testing.assert_allclose(sp.orientation_error(-q_d, q), sp.orientation_error(q_d, q))
    # small angle: 2 v_e == rotation vector to first order; zero error at equality
    q = sp.quat_from_rotmat(random_rotation(rng))
    dq = sp.quat_from_rotmat(sp.rotmat_from_rotvec([1e-6, -2e-6, 3e-6]))
    e = sp.orientation_error(sp.quat_multiply(dq, q), q)
    np.testing.assert_allclose(e, [1e-6, -2e-6, 3e-6], rtol=1e-6, atol=1e-18)
    np.testing.assert_allclose(sp.orientation_error(q, q, exact=True), np.zeros(3), atol=1e-15)


def test_orientation_error_batched(rng: np.random.Generator) -> None:
    q = sp.quat_normalize(rng.normal(size=(7, 4)))
    q_d = sp.quat_normalize(rng.normal(size=(7, 4)))
    e = sp.orientation_error(q_d, q, exact=True)
    for i in range(7):
        np.testing.assert_allclose(e[i], sp.orientation_error(q_d[i], q[i], exact=True))
    assert np.all(np.linalg.norm(e, axis=1) <= np.pi + 1e-12)


def test_slerp(rng: np.random.Generator) -> None:
    q0 = sp.quat_normalize(rng.normal(size=4))
    q1 = sp.quat_normalize(rng.normal(size=4))
    np.testing.assert_allclose(sp.slerp(q0, q1, 0.0), q0, atol=1e-14)
    total = np.linalg.norm(sp.orientation_error(q1, q0, exact=True))
    ts = np.linspace(0.0, 1.0, 11)
    qs = sp.slerp(q0, q1, ts)
    for t, qt in zip(ts, qs, strict=True):
        # constant angular rate along the shortest arc
        ang = np.linalg.norm(sp.orientation_error(qt, q0, exact=True))
        np.testing.assert_allclose(ang, t * total, atol=1e-12)
    np.testing.assert_allclose(sp.orientation_error(qs[-1], q1, exact=True), 0.0, atol=1e-12)
    # the sign of the end quaternion does not matter (shortest arc)
    np.testing.assert_allclose(sp.slerp(q0, -q1, ts), qs, atol=1e-12)
    # nearly identical endpoints use the linear fallback without NaN
    assert np.all(np.isfinite(sp.slerp(q0, q0, 0.3)))
