"""Natural adaptation law on the pseudo-inertia (Lemma 1-2, Appendix B)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from _bodies import random_body
from scipy.spatial.transform import Rotation

from hule_viz.control import nal
from hule_viz.control import regressor as rg

DT = 1e-3  # s, the paper's sample time


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(42)


def random_phi(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.stack([rg.phi_from_inertia(*random_body(rng)) for _ in range(n)])


def literal_step(L: np.ndarray, S: np.ndarray, dt: float, gamma: float) -> np.ndarray:
    """The paper's discrete step written with scipy's general sqrtm / expm."""
    Lh = np.real(scipy.linalg.sqrtm(L))
    return Lh @ scipy.linalg.expm((dt / gamma) * Lh @ S @ Lh) @ Lh


# --------------------------------------------------------------------------------------------
# linear maps (Lemma 1)
# --------------------------------------------------------------------------------------------
def test_phi_L_round_trip_and_pinocchio(rng: np.random.Generator) -> None:
    phi = random_phi(rng, 30)
    Lb = nal.phi_to_L_batch(phi)
    for i in range(30):
        L = nal.phi_to_L(phi[i])
        np.testing.assert_allclose(L, L.T, atol=0)
        np.testing.assert_allclose(Lb[i], L, atol=1e-15)
        np.testing.assert_allclose(nal.L_to_phi(L), phi[i], atol=1e-14)
        m, c, I_c = rg.inertia_from_phi(phi[i])
        ref = pin.PseudoInertia.FromInertia(pin.Inertia(m, c, I_c)).toMatrix()
        np.testing.assert_allclose(L, ref, atol=1e-13)
    np.testing.assert_allclose(nal.L_to_phi_batch(Lb), phi, atol=1e-14)


def test_trace_LS_equals_s_dot_phi(rng: np.random.Generator) -> None:
    s = rng.normal(size=(100, 10))
    phi = rng.normal(size=(100, 10))  # the identity is linear: any phi, consistent or not
    Sb = nal.S_from_s_batch(s)
    Lb = nal.phi_to_L_batch(phi)
    np.testing.assert_allclose(np.einsum("nij,nji->n", Lb, Sb), np.sum(s * phi, 1), atol=1e-12)
    for i in range(10):
        S = nal.S_from_s(s[i])
        np.testing.assert_allclose(S, S.T, atol=0)
        np.testing.assert_allclose(Sb[i], S, atol=1e-15)
        assert np.trace(nal.phi_to_L(phi[i]) @ S) == pytest.approx(s[i] @ phi[i], abs=1e-12)


def test_physical_consistency_check(rng: np.random.Generator) -> None:
    phi = random_phi(rng, 20)
    assert all(nal.is_physically_consistent(p) for p in phi)
    assert np.all(nal.is_physically_consistent_batch(phi))
    bad = [
        rg.phi_from_inertia(-1.0, np.zeros(3), 0.01 * np.eye(3)),  # negative mass
        rg.phi_from_inertia(1.0, np.zeros(3), np.diag([0.01, 0.01, 0.03])),  # Izz > Ixx + Iyy
        rg.phi_from_inertia(1.0, np.array([0.1, 0, 0]), np.zeros((3, 3))),  # point mass: singular
        np.full(10, np.nan),
    ]
    assert not any(nal.is_physically_consistent(p) for p in bad)
    assert not np.any(nal.is_physically_consistent_batch(np.stack(bad)))


def test_inconsistent_input_rejected(rng: np.random.Generator) -> None:
    phi = random_phi(rng, 7)
    phi_bad = phi.copy()
    phi_bad[3, 0] = -0.5
    with pytest.raises(ValueError, match=r"\[3\].*not physically consistent"):
        nal.NaturalAdaptation(phi_bad)
    est = nal.NaturalAdaptation(phi)
    with pytest.raises(ValueError, match="not physically consistent"):
        est.reset(phi_bad)
    np.testing.assert_allclose(est.phi, phi, atol=1e-14)  # state untouched
    with pytest.raises(ValueError):
        est.reset(phi[:3])
    with pytest.raises(ValueError):
        est.step(np.zeros((6, 10)), DT)
    before = est.phi.copy()
    est.step(np.full((7, 10), np.nan), DT)  # a non-finite signal: the step is skipped, counted
    np.testing.assert_array_equal(est.phi, before)
    assert est.clipped == 1
    est.step(np.full((7, 10), 1e300), DT)  # an overflowing one too
    np.testing.assert_array_equal(est.phi, before)
    assert est.clipped == 2
    est.reset()
    assert est.clipped == 0
    with pytest.raises(ValueError):
        est.gamma = 0.0
    with pytest.raises(ValueError):
        nal.bregman_logdet(nal.phi_to_L(phi_bad[3]), nal.phi_to_L(phi[0]))


# --------------------------------------------------------------------------------------------
# Bregman divergence (Lemma 2)
# --------------------------------------------------------------------------------------------
def test_bregman_divergence(rng: np.random.Generator) -> None:
    L = nal.phi_to_L_batch(random_phi(rng, 7))
    L_hat = nal.phi_to_L_batch(random_phi(rng, 7))
    D = nal.bregman_logdet_batch(L, L_hat)
    for i in range(7):
        assert D[i] == pytest.approx(nal.bregman_logdet(L[i], L_hat[i]), rel=1e-12)
        assert D[i] > 0
        assert nal.bregman_logdet(L[i], L[i]) == pytest.approx(0.0, abs=1e-12)
    # Lemma 2 derivative: d/dt D(L || L_hat(t)) = tr(L_hat^-1 L_hat' L_hat^-1 (L_hat - L))
    Lh, dLh = L_hat[0], rng.normal(size=(4, 4))
    dLh = dLh + dLh.T
    eps = 1e-6
    num = (nal.bregman_logdet(L[0], Lh + eps * dLh) - nal.bregman_logdet(L[0], Lh - eps * dLh)) / (
        2 * eps
    )
    Li = np.linalg.inv(Lh)
    assert num == pytest.approx(np.trace(Li @ dLh @ Li @ (Lh - L[0])), rel=1e-6)


# --------------------------------------------------------------------------------------------
# discrete step
# --------------------------------------------------------------------------------------------
# (DT, 1.0) runs the Taylor path, the two larger steps the eigendecomposition path
@pytest.mark.parametrize(("dt", "s_scale"), [(DT, 1.0), (DT, 100.0), (0.05, 5.0)])
def test_batched_step_matches_literal_formula(
    rng: np.random.Generator, dt: float, s_scale: float
) -> None:
    """Both code paths (Taylor for small steps, eigh for large) equal sqrtm/expm literally."""
    phi = random_phi(rng, 7)
    gamma = 10.0
    est = nal.NaturalAdaptation(phi, gamma)
    s = rng.normal(size=(7, 10)) * s_scale
    L0 = est.L.copy()
    est.step(s, dt)
    for i in range(7):
        S = nal.S_from_s(s[i])
        ref = literal_step(L0[i], S, dt, gamma)
        scale = np.abs(ref).max()
        np.testing.assert_allclose(est.L[i], ref, atol=1e-13 * scale)
        np.testing.assert_allclose(nal.nal_step(L0[i], S, dt, gamma), ref, atol=1e-13 * scale)
    np.testing.assert_allclose(est.phi, nal.L_to_phi_batch(est.L), atol=1e-15)


def test_taylor_and_eigh_paths_agree(
    rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Near the switching bound both implementations of C expm(B) give the same L+."""
    phi = random_phi(rng, 7)
    s = rng.normal(size=(7, 10)) * 3.0  # ||B|| ~ 1e-3 at 1 ms with gamma = 10
    fast = nal.NaturalAdaptation(phi, 10.0)
    fast.step(s, DT)
    monkeypatch.setattr(nal, "TAYLOR_THETA", -1.0)  # force the eigendecomposition
    exact = nal.NaturalAdaptation(phi, 10.0)
    exact.step(s, DT)
    np.testing.assert_allclose(fast.L, exact.L, rtol=0, atol=1e-15 * np.abs(exact.L).max())


def test_step_is_first_order_consistent_with_continuous_law(rng: np.random.Generator) -> None:
    """(L+ - L)/dt -> L S L / gamma with an O(dt) error."""
    L = nal.phi_to_L(random_phi(rng, 1)[0])
    S = nal.S_from_s(rng.normal(size=10) * 10)
    gamma = 10.0
    rate = nal.nal_rate(L, S, gamma)
    errs = []
    for dt in (1e-2, 1e-3, 1e-4):
        fd = (nal.nal_step(L, S, dt, gamma) - L) / dt
        errs.append(np.abs(fd - rate).max())
    assert errs[0] / errs[1] == pytest.approx(10.0, rel=0.05)
    assert errs[1] / errs[2] == pytest.approx(10.0, rel=0.05)
    assert errs[2] < 1e-3 * np.abs(rate).max()


def test_gamma_inf_freezes_and_gamma_is_live(rng: np.random.Generator) -> None:
    phi = random_phi(rng, 7)
    est = nal.NaturalAdaptation(phi, gamma=np.inf)
    s = rng.normal(size=(7, 10))
    est.step(s, DT)
    np.testing.assert_allclose(est.phi, phi, rtol=0, atol=1e-15)
    est.gamma = 10.0
    est.step(s, DT)
    assert np.abs(est.phi - phi).max() > 1e-8
    # per-estimate gains: frozen entries stay put
    est.reset(phi)
    est.gamma = np.array([np.inf, 10.0, 10.0, 10.0, 10.0, 10.0, np.inf])
    est.step(s, DT)
    np.testing.assert_allclose(est.phi[[0, 6]], phi[[0, 6]], atol=1e-14)
    assert np.all(np.abs(est.phi[1:6] - phi[1:6]).max(axis=1) > 1e-8)
    np.testing.assert_array_equal(est.gamma[[0, 6]], np.inf)
    est.reset()
    np.testing.assert_allclose(est.phi, phi, atol=1e-14)


def test_stays_positive_definite_60s_batched(rng: np.random.Generator) -> None:
    """60 000 dense steps of 1 ms (60 s), n = 7, the paper's gamma = 10, bounded excitation.

    Links 0-3: s = W^T e from realistic regressors and bounded random velocity errors, held
    for 20 ms. Links 4-6: the same plus a constant bias with S = -c E4, which drives L_hat
    towards the boundary of the cone (L' = -c L^2 / gamma: eigenvalues decay like
    lambda_0 / (1 + c lambda_0 t / gamma) and never cross zero); an Euclidean gradient with
    such a bias would leave the physically consistent set in finite time. (The cost of this
    loop is measured by ``benchmarks/nal.py``, not here.)
    """
    n, steps, hold, gamma, c = 7, 60_000, 20, 10.0, 5.0
    phi0 = random_phi(rng, n)
    est = nal.NaturalAdaptation(phi0, gamma=gamma)
    s_shrink = np.zeros(10)
    s_shrink[0], s_shrink[4:7] = -1.0, -0.5  # S_from_s(s_shrink) == -E4
    np.testing.assert_allclose(nal.S_from_s(s_shrink), -np.eye(4), atol=0)
    bias = np.zeros((n, 10))
    bias[4:] = c * s_shrink
    lam0 = est.min_eigenvalue()
    lam0_max = np.linalg.eigvalsh(est.L)[:, -1]
    min_eig = np.full(n, np.inf)
    s = bias
    for k in range(steps):
        if k % hold == 0:
            dV = rng.uniform(-5, 5, size=(n, 6))
            V = rng.uniform(-1, 1, size=(n, 6))
            R = Rotation.random(n, random_state=rng).as_matrix()
            W = rg.regressor_batch(dV, V, V[:, 3:], R)
            e = rng.uniform(-0.2, 0.2, size=(n, 6))
            s = nal.adaptation_signal_batch(W, e) + bias
        est.step(s, DT)
        if k % 50 == 0:
            min_eig = np.minimum(min_eig, est.min_eigenvalue())
    assert np.all(min_eig > 0.0)
    assert np.all(est.min_eigenvalue() > 0.0)
    assert np.all(nal.is_physically_consistent_batch(est.phi))
    L = est.L
    np.testing.assert_allclose(L, np.swapaxes(L, 1, 2), atol=0)
    # the excitation really moved the free links ...
    assert nal.bregman_logdet_batch(nal.phi_to_L_batch(phi0[:4]), L[:4]).max() > 0.1
    # ... and the biased links went deep towards the boundary, close to the hyperbolic decay
    lam_max = np.linalg.eigvalsh(L[4:])[:, -1]
    hyper = lam0_max[4:] / (1.0 + c * lam0_max[4:] * 60.0 / gamma)
    np.testing.assert_allclose(lam_max, hyper, rtol=0.2)
    assert np.all(lam_max < 0.05 * lam0_max[4:])
    assert np.all(est.min_eigenvalue()[4:] < lam0[4:])


def test_explicit_euler_can_leave_the_cone_but_natural_step_cannot() -> None:
    """A large but legal step: Euler L + dt/gamma LSL loses definiteness, the NAL step does not."""
    phi = rg.phi_from_inertia(1.0, np.zeros(3), 0.01 * np.eye(3))
    L = nal.phi_to_L(phi)
    s = np.zeros(10)
    s[0] = -2.0  # pushes the mass down
    S = nal.S_from_s(s)
    dt, gamma = 1.0, 1.0
    euler = L + dt * nal.nal_rate(L, S, gamma)
    assert np.linalg.eigvalsh(euler)[0] < 0
    est = nal.NaturalAdaptation(phi, gamma)
    est.step(s[None, :], dt)
    assert est.min_eigenvalue()[0] > 0
    assert est.phi[0, 0] == pytest.approx(np.exp(-2.0), rel=1e-12)  # m+ = m exp(s_m m dt/gamma)


# --------------------------------------------------------------------------------------------
# convergence with the paper's sign convention
# --------------------------------------------------------------------------------------------
def unit_scale_body(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    """A metre-sized box (all pseudo-inertia eigenvalues O(1)), for well-conditioned tests."""
    m = rng.uniform(1.0, 2.0)
    a, b, c = rng.uniform(1.0, 2.0, size=3)
    I_p = m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    Q = Rotation.random(random_state=rng).as_matrix()
    return m, rng.uniform(-0.3, 0.3, size=3), Q @ np.diag(I_p) @ Q.T


def test_bregman_decreases_in_linear_regression(rng: np.random.Generator) -> None:
    """y = W phi_true; e = W (phi_true - phi_hat) = -W phi_tilde, s = W^T e.

    Lemma 2: d/dt D(L || L_hat) = (1/gamma) s . phi_tilde = -(1/gamma) |W phi_tilde|^2 <= 0.
    The NAL rate scales with L_hat^2, so metre-sized bodies and a reduced gravity g0 keep all
    parameter directions equally fast and the test short.
    """
    n, steps, gamma = 7, 5000, 0.5
    phi_true = np.stack([rg.phi_from_inertia(*unit_scale_body(rng)) for _ in range(n)])
    phi_hat0 = np.stack([rg.phi_from_inertia(*unit_scale_body(rng)) for _ in range(n)])
    L_true = nal.phi_to_L_batch(phi_true)
    est = nal.NaturalAdaptation(phi_hat0, gamma=gamma)
    dV_all = rng.uniform(-2, 2, size=(steps, n, 6))
    V_all = rng.uniform(-1, 1, size=(steps, n, 6))
    R_all = Rotation.random(steps * n, random_state=rng).as_matrix().reshape(steps, n, 3, 3)
    g0 = np.array([0.0, 0.0, 2.0])
    D = np.empty((steps + 1, n))
    D[0] = est.bregman(L_true)
    err0 = np.abs(phi_hat0 - phi_true).max()
    for k in range(steps):
        W = rg.regressor_batch(dV_all[k], V_all[k], V_all[k, :, 3:], R_all[k], g0)
        e = rg.regressor_times_phi_batch(W, phi_true - est.phi)
        est.step(nal.adaptation_signal_batch(W, e), DT)
        D[k + 1] = est.bregman(L_true)
    assert np.all(np.diff(D, axis=0) < 1e-12)  # strictly non-increasing at every step
    assert np.all(D[-1] < 0.1 * D[0])
    assert np.abs(est.phi - phi_true).max() < 0.1 * err0
    # the wrong sign (s = -W^T e) drives the divergence up
    est.reset(phi_hat0)
    for k in range(10):
        W = rg.regressor_batch(dV_all[k], V_all[k], V_all[k, :, 3:], R_all[k], g0)
        e = rg.regressor_times_phi_batch(W, phi_true - est.phi)
        est.step(-nal.adaptation_signal_batch(W, e), DT)
    assert np.all(est.bregman(L_true) > D[0])


def test_closed_loop_free_body_adaptation_sign(rng: np.random.Generator) -> None:
    """Local VDC loop on one free rigid body (eq. 9, 11, 12, Lemma 1, Appendix B).

    Control F = W(V_r', V_r, w, R) phi_hat + K_D (V_r - V); the true body obeys
    M V' + C(w) V + G = F (gravity on). The accompanying function
    nu = 1/2 e^T M e + gamma D(L || L_hat) (eq. 25 with K_I = 0) must not grow
    (nu' = -K_D |e|^2, eq. 26), and adaptation must track far better than frozen parameters.
    """
    m, c, I_c = random_body(rng)
    phi_true = rg.phi_from_inertia(m, c, I_c)
    L_true = nal.phi_to_L(phi_true)[None]
    M = rg.mass_matrix(phi_true)
    phi_hat0 = rg.phi_from_inertia(0.5 * m, 0.3 * c, 0.6 * I_c + 0.002 * np.eye(3))
    K_D, gamma, dt, T = 4.0, 0.5, DT, 3.0
    a, om = rng.uniform(-0.6, 0.6, size=6), rng.uniform(1.0, 4.0, size=6)

    def run(g: float) -> tuple[np.ndarray, np.ndarray]:
        est = nal.NaturalAdaptation(phi_hat0, g)
        R, V = np.eye(3), np.zeros(6)
        nus, errs = [], []
        for k in range(int(T / dt)):
            t = k * dt
            V_r, dV_r = a * np.sin(om * t), a * om * np.cos(om * t)
            e = V_r - V
            w = V[3:]
            W = rg.regressor(dV_r, V_r, w, R)
            F = W @ est.phi[0] + K_D * e
            if np.isfinite(g):
                nus.append(0.5 * e @ M @ e + g * float(est.bregman(L_true)[0]))
            errs.append(np.linalg.norm(e))
            est.step((W.T @ e)[None, :], dt)
            rhs = F - rg.coriolis_matrix(phi_true, w) @ V - rg.gravity_vector(phi_true, R)
            V = V + dt * np.linalg.solve(M, rhs)
            R = R @ pin.exp3(w * dt)
        return np.array(nus), np.array(errs)

    nu, err = run(gamma)
    _, err_frozen = run(np.inf)
    assert nu[-1] < 0.6 * nu[0]
    assert np.all(np.diff(nu) <= 1e-4 * nu[0])  # non-increasing up to Euler integration error
    last = int(1.0 / dt)
    assert np.sqrt(np.mean(err[-last:] ** 2)) < 0.05 * np.sqrt(np.mean(err_frozen[-last:] ** 2))


# --------------------------------------------------------------------------------------------
# actuator subsystem embedding (eq. 15-16)
# --------------------------------------------------------------------------------------------
def test_actuator_adaptation_converges_and_stays_consistent(rng: np.random.Generator) -> None:
    I_true = rng.uniform(1e-4, 5e-3, size=7)
    est = nal.NaturalAdaptation.for_actuators(np.full(7, 1e-3), gamma=1e-6)
    for _ in range(3000):
        ddq = rng.uniform(-20, 20, size=7)
        W_a = rg.actuator_regressor_batch(ddq)  # (7, 10)
        e_a = (I_true - rg.actuator_inertia(est.phi)) * ddq  # torque-deficit-driven error
        est.step(W_a * e_a[:, None], DT)  # s_ai = W_ai^T e_ai
        assert np.all(est.min_eigenvalue() > 0)
    np.testing.assert_allclose(rg.actuator_inertia(est.phi), I_true, rtol=1e-3)
    # unobservable mass and first moment do not move
    np.testing.assert_allclose(est.phi[:, 0], 1.0, rtol=1e-12)
    np.testing.assert_allclose(est.phi[:, 1:4], 0.0, atol=1e-15)
