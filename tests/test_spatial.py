"""The VDC spatial conventions (paper eq. 5-8, eq. 20 e_o) as Pinocchio expresses them.

The package has no spatial-algebra module of its own: the numpy paths call Pinocchio and the
compiled kernels spell the products out. These tests pin down the dictionary between the two
conventions (``docs/theory.md#vdc-frames-and-u-maps``), on random samples:

* a 6-vector is linear part first in both, ``V = [v; w]``, ``F = [f; m]``;
* ``^A U_B = [[R, 0], [S(r) R, R]]`` (eq. 5) is ``pin.SE3(R, r).toDualActionMatrix()``: forces
  go B -> A (eq. 8);
* ``^A U_B^T`` (velocities A -> B, eq. 6) is ``pin.SE3(R, r).inverse().toActionMatrix()``;
* the orientation error of eq. 20 is ``pin.log3(R_d R^T)``, world frame.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

N_SAMPLES = 50


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20230802)


def random_rotation(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    return Rotation.random(n, random_state=rng).as_matrix()


def U(R: np.ndarray, r: np.ndarray) -> np.ndarray:
    """^A U_B of eq. 5 through Pinocchio (R = orientation of {B} in {A}, r = its origin [m])."""
    return np.array(pin.SE3(R, r).toDualActionMatrix())


def test_skew_is_cross_product(rng: np.random.Generator) -> None:
    for a, b in zip(rng.normal(size=(N_SAMPLES, 3)), rng.normal(size=(N_SAMPLES, 3)), strict=True):
        S = pin.skew(a)
        np.testing.assert_allclose(S @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_array_equal(S, -S.T)
        np.testing.assert_allclose(pin.unSkew(S), a, atol=1e-15)


def test_U_has_the_block_form_of_eq_5(rng: np.random.Generator) -> None:
    for R, r in zip(random_rotation(rng, N_SAMPLES), rng.normal(size=(N_SAMPLES, 3)), strict=True):
        expected = np.block([[R, np.zeros((3, 3))], [pin.skew(r) @ R, R]])
        np.testing.assert_allclose(U(R, r), expected, atol=1e-14)


def test_U_invertible_and_inverse_formula(rng: np.random.Generator) -> None:
    """(^A U_B)^-1 = ^B U_A = [[R^T, 0], [-R^T S(r), R^T]]; det = det(R)^2 = 1."""
    for R, r in zip(random_rotation(rng, N_SAMPLES), rng.normal(size=(N_SAMPLES, 3)), strict=True):
        Ui = U(R, r)
        assert abs(np.linalg.det(Ui) - 1.0) < 1e-12
        inv = np.block([[R.T, np.zeros((3, 3))], [-R.T @ pin.skew(r), R.T]])
        np.testing.assert_allclose(Ui @ inv, np.eye(6), atol=1e-12)
        np.testing.assert_allclose(
            np.array(pin.SE3(R, r).inverse().toDualActionMatrix()), inv, atol=1e-12
        )


def test_U_transpose_is_the_velocity_map(rng: np.random.Generator) -> None:
    """^B V = ^A U_B^T ^A V (eq. 6) is Pinocchio's motion action of the inverse placement."""
    for R, r in zip(random_rotation(rng, N_SAMPLES), rng.normal(size=(N_SAMPLES, 3)), strict=True):
        M = pin.SE3(R, r)
        np.testing.assert_allclose(U(R, r).T, np.array(M.inverse().toActionMatrix()), atol=1e-13)
        V_A = pin.Motion(rng.normal(size=6))
        np.testing.assert_allclose(U(R, r).T @ V_A.vector, M.actInv(V_A).vector, atol=1e-13)


def test_power_invariance(rng: np.random.Generator) -> None:
    """(^B V)^T ^B F == (^A V)^T ^A F with ^A F = U ^B F and ^B V = U^T ^A V (eq. 6, 8)."""
    for R, r in zip(random_rotation(rng, N_SAMPLES), rng.normal(size=(N_SAMPLES, 3)), strict=True):
        F_B, V_A = rng.normal(size=6), rng.normal(size=6)
        F_A = U(R, r) @ F_B
        V_B = U(R, r).T @ V_A
        np.testing.assert_allclose(V_B @ F_B, V_A @ F_A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(F_A, pin.SE3(R, r).act(pin.Force(F_B)).vector, atol=1e-13)


def test_U_physical_meaning(rng: np.random.Generator) -> None:
    """A force at B's origin gives moment r x f at A; a rigid twist moves B's origin at v+w x r."""
    R = random_rotation(rng)
    r = rng.normal(size=3)
    f_B = rng.normal(size=3)
    F_A = U(R, r) @ np.concatenate([f_B, np.zeros(3)])
    f_A = R @ f_B
    np.testing.assert_allclose(F_A, np.concatenate([f_A, np.cross(r, f_A)]), atol=1e-13)

    v_A, w_A = rng.normal(size=3), rng.normal(size=3)
    V_B = U(R, r).T @ np.concatenate([v_A, w_A])
    np.testing.assert_allclose(V_B[:3], R.T @ (v_A + np.cross(w_A, r)), atol=1e-13)
    np.testing.assert_allclose(V_B[3:], R.T @ w_A, atol=1e-13)


def test_U_composition(rng: np.random.Generator) -> None:
    """^A U_B ^B U_C = ^A U_C: the chain of eq. 6-8 composes placements."""
    R_AB, R_BC = random_rotation(rng, 2)
    r_AB, r_BC = rng.normal(size=(2, 3))
    U_AC = U(R_AB @ R_BC, r_AB + R_AB @ r_BC)
    np.testing.assert_allclose(U(R_AB, r_AB) @ U(R_BC, r_BC), U_AC, atol=1e-13)
    M_AC = pin.SE3(R_AB, r_AB) * pin.SE3(R_BC, r_BC)
    np.testing.assert_allclose(np.array(M_AC.toDualActionMatrix()), U_AC, atol=1e-13)


def test_orientation_error_convention(rng: np.random.Generator) -> None:
    """e_o = log3(R_d R^T) (eq. 20): the world-frame rotation carrying R onto R_d, |e_o| <= pi."""
    for _ in range(N_SAMPLES):
        R = random_rotation(rng)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        th = rng.uniform(0.0, np.pi - 1e-3)
        R_d = pin.exp3(th * u) @ R  # world-frame rotation of th about u
        np.testing.assert_allclose(pin.log3(R_d @ R.T), th * u, atol=1e-9)
        np.testing.assert_allclose(
            pin.exp3(th * u), Rotation.from_rotvec(th * u).as_matrix(), atol=1e-13
        )
    R = random_rotation(rng)
    np.testing.assert_allclose(pin.log3(R @ R.T), np.zeros(3), atol=1e-15)
    # small angle: the error is the rotation vector, to first order d e_o/dt = w_d - w
    e = np.array([1e-6, -2e-6, 3e-6])
    np.testing.assert_allclose(pin.log3(pin.exp3(e) @ R @ R.T), e, rtol=1e-9, atol=1e-18)
