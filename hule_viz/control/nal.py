"""Natural adaptation law (NAL) on the pseudo-inertia manifold (Lemma 1-2, eq. 11, 15, 25).

Pseudo-inertia (Lemma 1; Wensing, Kim & Slotine 2018; Lee, Kwon & Park 2018)::

    L = [[Sigma, h], [h^T, m]],   Sigma = 0.5 tr(I_o) E3 - I_o,   I_o = tr(Sigma) E3 - Sigma

with ``phi = [m, h, I_xx, I_yy, I_zz, I_xy, I_yz, I_xz]`` as in
:mod:`hule_viz.control.regressor` (kg, kg m, kg m^2). ``Sigma`` is the second moment of the
mass distribution about the frame origin, so ``phi`` is physically consistent iff ``L`` is
positive definite.

Adaptation (Lemma 1 and Appendix B): with the velocity error ``e = V_r - V`` (eq. 11) and
``s = W^T e`` (10-vector, units W per unit parameter), build the symmetric ``S`` with
``tr(L S) = s . phi`` (:func:`S_from_s`) and integrate::

    L_hat' = (1/gamma) L_hat S L_hat

``gamma`` (J, the weight of ``gamma D_F`` in eq. 25) is the only gain. With
``phi_tilde = phi_hat - phi`` Lemma 2 gives ``d/dt D_F(L || L_hat) = (1/gamma) s . phi_tilde``,
which cancels the ``-phi_tilde^T s`` term of eq. B.3. Sign check: if ``phi_hat`` under-estimates
the load, the body lags, ``e = V_r - V`` points along the motion, and ``phi_hat`` grows.

Discrete step (first-order accurate in ``dt``, positive definite for any ``dt`` and ``S``)::

    L+ = L^(1/2) expm((dt/gamma) L^(1/2) S L^(1/2)) L^(1/2)
       = L + (dt/gamma) L S L + O(dt^2)

(The exact solution for constant ``S``, ``(L^-1 - (dt/gamma) S)^-1``, and an explicit Euler
step agree to first order but can leave the positive-definite cone.)

Implementation note: for ANY factor ``L = C C^T`` (``C = L^(1/2) Q`` with ``Q`` orthogonal),
``C expm(k C^T S C) C^T = L^(1/2) expm(k L^(1/2) S L^(1/2)) L^(1/2)`` because
``Q expm(Q^T X Q) Q^T = expm(X)``. :class:`NaturalAdaptation` therefore stores the factor ``C``
(from a Cholesky factorization at reset) and updates it as ``C+ = C expm(B)`` with
``B = (dt / (2 gamma)) C^T S C`` symmetric, so that ``L+ = C+ C+^T = C expm(2 B) C^T``:

* small steps (``||B||_F <= 1e-3``, the normal case at 1 kHz): degree-4 Taylor polynomial of
  ``expm(B)`` (truncation below 1e-17 relative, i.e. at rounding level);
* larger steps: exact batched eigendecomposition ``B = P diag(mu) P^T``,
  ``C+ = C P diag(exp(mu))``.

Either way ``L+ = (C+)(C+)^T`` is symmetric positive definite by construction, whatever the
gauge of ``C``.
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from hule_viz.control import _kernels
from hule_viz.control.regressor import actuator_phi

__all__ = [
    "L_to_phi",
    "L_to_phi_batch",
    "NaturalAdaptation",
    "S_from_s",
    "S_from_s_batch",
    "adaptation_signal_batch",
    "bregman_logdet",
    "bregman_logdet_batch",
    "is_physically_consistent",
    "is_physically_consistent_batch",
    "nal_rate",
    "nal_step",
    "phi_to_L",
    "phi_to_L_batch",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.floating[Any]]

_E4: FloatArray = np.eye(4)
#: Above this bound on ||(dt / 2 gamma) C^T S C|| the step uses the exact eigendecomposition.
TAYLOR_THETA = 1e-3


# ---------------------------------------------------------------------------------------------
# Linear maps phi <-> L and s -> S (Lemma 1), single-body reference forms
# ---------------------------------------------------------------------------------------------
def phi_to_L(phi: ArrayLike) -> FloatArray:
    """Pseudo-inertia ``L = f(phi)`` (4x4) of Lemma 1.

    ``Sigma = 0.5 tr(I_o) E3 - I_o``; ``L = [[Sigma, h], [h^T, m]]`` (kg m^2, kg m, kg).
    """
    phi = np.asarray(phi, dtype=float)
    if phi.shape != (10,):
        raise ValueError(f"phi must have shape (10,), got {phi.shape}")
    m, h = phi[0], phi[1:4]
    xx, yy, zz, xy, yz, xz = phi[4:10]
    I_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    Sigma = 0.5 * np.trace(I_o) * np.eye(3) - I_o
    L = np.empty((4, 4))
    L[:3, :3] = Sigma
    L[:3, 3] = h
    L[3, :3] = h
    L[3, 3] = m
    return L


def L_to_phi(L: ArrayLike) -> FloatArray:
    """Inverse map ``phi = f^-1(L)`` of Lemma 1: ``I_o = tr(Sigma) E3 - Sigma``.

    The symmetric part of ``L`` is used.
    """
    La = np.asarray(L, dtype=float)
    if La.shape != (4, 4):
        raise ValueError(f"L must have shape (4, 4), got {La.shape}")
    Ls = 0.5 * (La + La.T)
    Sigma = Ls[:3, :3]
    I_o = np.trace(Sigma) * np.eye(3) - Sigma
    return np.array(
        [
            Ls[3, 3],
            Ls[0, 3],
            Ls[1, 3],
            Ls[2, 3],
            I_o[0, 0],
            I_o[1, 1],
            I_o[2, 2],
            I_o[0, 1],
            I_o[1, 2],
            I_o[0, 2],
        ]
    )


def S_from_s(s: ArrayLike) -> FloatArray:
    """Symmetric 4x4 ``S`` with ``tr(L S) = s . phi`` for every ``phi`` (Lemma 1, eq. B.4).

    With ``s = [s_m, s_h, s_xx, s_yy, s_zz, s_xy, s_yz, s_xz]``::

        G = [[s_xx, s_xy/2, s_xz/2], [s_xy/2, s_yy, s_yz/2], [s_xz/2, s_yz/2, s_zz]]
        S = [[tr(G) E3 - G, s_h/2], [s_h^T/2, s_m]]

    Proof: ``tr(Sigma (tr(G) E3 - G)) = tr(G (tr(Sigma) E3 - Sigma)) = tr(G I_o) = s_I . vecI``,
    ``2 h . s_h/2 = s_h . h`` and ``m s_m``.
    """
    s = np.asarray(s, dtype=float)
    if s.shape != (10,):
        raise ValueError(f"s must have shape (10,), got {s.shape}")
    s_m, s_h = s[0], s[1:4]
    sxx, syy, szz, sxy, syz, sxz = s[4:10]
    G = np.array(
        [[sxx, 0.5 * sxy, 0.5 * sxz], [0.5 * sxy, syy, 0.5 * syz], [0.5 * sxz, 0.5 * syz, szz]]
    )
    S = np.empty((4, 4))
    S[:3, :3] = np.trace(G) * np.eye(3) - G
    S[:3, 3] = 0.5 * s_h
    S[3, :3] = 0.5 * s_h
    S[3, 3] = s_m
    return S


# Constant matrices of the three linear maps (row-vector convention: x @ K); they are the maps
# above tabulated once, so the batched forms are a single matrix product each.
_K_L: FloatArray = np.stack([phi_to_L(e).reshape(16) for e in np.eye(10)])  # (10, 16)
_K_PHI: FloatArray = np.stack([L_to_phi(e.reshape(4, 4)) for e in np.eye(16)])  # (16, 10)
_K_S: FloatArray = np.stack([S_from_s(e).reshape(16) for e in np.eye(10)])  # (10, 16)


def phi_to_L_batch(phi: ArrayLike) -> FloatArray:
    """Batched :func:`phi_to_L`: (n, 10) -> (n, 4, 4)."""
    phi = np.asarray(phi, dtype=float)
    return (phi @ _K_L).reshape((*phi.shape[:-1], 4, 4))


def L_to_phi_batch(L: ArrayLike) -> FloatArray:
    """Batched :func:`L_to_phi`: (n, 4, 4) -> (n, 10) (symmetric part of L)."""
    L = np.asarray(L, dtype=float)
    return L.reshape((*L.shape[:-2], 16)) @ _K_PHI


def S_from_s_batch(s: ArrayLike) -> FloatArray:
    """Batched :func:`S_from_s`: (n, 10) -> (n, 4, 4)."""
    s = np.asarray(s, dtype=float)
    return (s @ _K_S).reshape((*s.shape[:-1], 4, 4))


def adaptation_signal_batch(W: ArrayLike, e: ArrayLike) -> FloatArray:
    """``s = W^T e`` for stacks (Appendix B, ``s_Bi = W_Bi^T e_V``): (n, k, 10), (n, k) -> (n, 10).

    ``e = V_r - V`` (eq. 11); for the actuators (k = 1) ``e_ai = q_ri' - q_i'`` (eq. 15).
    """
    e = np.asarray(e, dtype=float)
    return (e[:, None, :] @ np.asarray(W, dtype=float))[:, 0, :]


# ---------------------------------------------------------------------------------------------
# Physical consistency and the Bregman divergence (Lemma 2)
# ---------------------------------------------------------------------------------------------
def is_physically_consistent(phi: ArrayLike, tol: float = 0.0) -> bool:
    """True iff the pseudo-inertia of ``phi`` (10,) is positive definite (min eigenvalue > tol).

    Equivalent to m > 0 and a mass distribution with positive second moments (Wensing et al.);
    implies the triangle inequalities of the principal moments.
    """
    phi = np.asarray(phi, dtype=float)
    if not np.all(np.isfinite(phi)):
        return False
    return bool(np.linalg.eigvalsh(phi_to_L(phi))[0] > tol)


def is_physically_consistent_batch(phi: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
    """Batched :func:`is_physically_consistent`: (n, 10) -> (n,) bool."""
    phi = np.asarray(phi, dtype=float)
    finite = np.all(np.isfinite(phi), axis=-1)
    L = phi_to_L_batch(np.where(finite[..., None], phi, 0.0))
    return finite & (np.linalg.eigvalsh(L)[..., 0] > tol)


def bregman_logdet(L: ArrayLike, L_hat: ArrayLike) -> float:
    """Log-det Bregman divergence ``D_F(L || L_hat)`` of Lemma 2 (dimensionless, >= 0).

    ``D_F = log(det L_hat / det L) + tr(L_hat^-1 L) - 4``; zero iff ``L_hat = L``. Both must be
    positive definite.
    """
    L = np.asarray(L, dtype=float)
    L_hat = np.asarray(L_hat, dtype=float)
    sign, ld = np.linalg.slogdet(L)
    sign_h, ld_h = np.linalg.slogdet(L_hat)
    if sign <= 0 or sign_h <= 0:
        raise ValueError("Bregman divergence needs positive-definite L and L_hat")
    return float(ld_h - ld + np.trace(np.linalg.solve(L_hat, L)) - 4.0)


def bregman_logdet_batch(L: ArrayLike, L_hat: ArrayLike) -> FloatArray:
    """Batched :func:`bregman_logdet`: (n, 4, 4), (n, 4, 4) -> (n,)."""
    L = np.asarray(L, dtype=float)
    L_hat = np.asarray(L_hat, dtype=float)
    sign, ld = np.linalg.slogdet(L)
    sign_h, ld_h = np.linalg.slogdet(L_hat)
    if np.any(sign <= 0) or np.any(sign_h <= 0):
        raise ValueError("Bregman divergence needs positive-definite L and L_hat")
    tr = np.trace(np.linalg.solve(L_hat, L), axis1=-2, axis2=-1)
    return np.asarray(ld_h - ld + tr - 4.0)


# ---------------------------------------------------------------------------------------------
# Continuous law and single-matrix reference step
# ---------------------------------------------------------------------------------------------
def nal_rate(L_hat: ArrayLike, S: ArrayLike, gamma: float) -> FloatArray:
    """Continuous NAL of Lemma 1: ``L_hat' = (1/gamma) L_hat S L_hat`` (per second)."""
    L_hat = np.asarray(L_hat, dtype=float)
    return (L_hat @ np.asarray(S, dtype=float) @ L_hat) / gamma


def _sym_sqrt(L: FloatArray) -> FloatArray:
    lam, Q = np.linalg.eigh(0.5 * (L + L.T))
    if lam[0] <= 0.0:
        raise ValueError(f"L must be positive definite (min eigenvalue {lam[0]:.3g})")
    return (Q * np.sqrt(lam)) @ Q.T


def _sym_expm(A: FloatArray) -> FloatArray:
    mu, P = np.linalg.eigh(0.5 * (A + A.T))
    return (P * np.exp(mu)) @ P.T


def nal_step(L_hat: ArrayLike, S: ArrayLike, dt: float, gamma: float) -> FloatArray:
    """One discrete NAL step (single estimate, reference form of Lemma 1's law).

    ``L+ = L^(1/2) expm((dt/gamma) L^(1/2) S L^(1/2)) L^(1/2)``, written literally with the
    symmetric square root. ``dt`` in s, ``gamma`` in J; ``gamma = inf`` returns ``L_hat``.
    """
    L_hat = np.asarray(L_hat, dtype=float)
    if math.isinf(gamma):
        return L_hat.copy()
    Lh = _sym_sqrt(L_hat)
    X = (dt / gamma) * (Lh @ np.asarray(S, dtype=float) @ Lh)
    out = Lh @ _sym_expm(X) @ Lh
    return 0.5 * (out + out.T)


# ---------------------------------------------------------------------------------------------
# Batched estimator
# ---------------------------------------------------------------------------------------------
class NaturalAdaptation:
    """A stack of n physically consistent parameter estimates adapted by the NAL (Lemma 1).

    Used for the 7 rigid-body subsystems (``phi_Bi``, eq. 11) and, as a separate instance, for
    the 7 actuator subsystems (``phi_ai``, eq. 15; see :meth:`for_actuators` and
    :func:`hule_viz.control.regressor.actuator_regressor` for the embedding of the scalar rotor
    inertia in the 10-parameter form).

    State: factors ``C`` (n, 4, 4) with ``L_hat = C C^T``; see the module docstring.

    Gain notes: the paper uses gamma = 10 for the links; eq. 25 weighs the actuator divergence
    with 1 (gamma_a = 1 J), but any gamma_a > 0 keeps eq. 26. The rate of the law scales with
    ``L_hat^2``: directions with small pseudo-inertia eigenvalues adapt slowly, large ones (the
    mass, with the 9.81 m/s^2 gravity column in W) fast, so a too small gamma makes the 1 kHz
    discrete loop overshoot; a persistently mis-signed or uncorrelated large ``s`` can drive the
    Riccati-like law to overflow (``L' ~ L^2``). Such a step is not taken: the estimate stays at
    its last value, which is physically consistent and bounded, and :attr:`clipped` counts the
    steps skipped (logged once per reset; the run's summary reports ``nal_skipped``). The
    adaptation never ends a run; what a device does when its loop goes unstable (saturation, a
    safety cut) is the plant's business.

    Args:
        phi0: (n, 10) or (10,) initial estimates; each must be physically consistent.
        gamma: adaptation gain (J), scalar or (n,); ``inf`` freezes adaptation.
    """

    def __init__(self, phi0: ArrayLike, gamma: float | ArrayLike = 10.0) -> None:
        self._C: FloatArray = np.zeros((0, 4, 4))
        self._phi_cache: FloatArray | None = None
        self._L_cache: FloatArray | None = None
        self._n = 0
        self._phi0: FloatArray = np.zeros((0, 10))
        self.reset(phi0)
        self._inv_gamma: FloatArray = np.zeros(self._n)
        self._frozen = True
        self.gamma = gamma
        self.clipped = 0
        """Steps skipped because they would over/underflow (see the class docstring)."""

    # -- construction helpers ------------------------------------------------------------------
    @classmethod
    def for_actuators(
        cls,
        I_m0: ArrayLike,
        gamma: float | ArrayLike = 10.0,
        axis: ArrayLike = (0.0, 0.0, 1.0),
        m_rotor: float = 1.0,
    ) -> NaturalAdaptation:
        """Estimator for n rotors from initial axial inertias ``I_m0`` (n,) (kg m^2).

        Each rotor uses the embedding of :func:`~hule_viz.control.regressor.actuator_phi`;
        feed ``s_ai = W_ai^T e_ai`` from
        :func:`~hule_viz.control.regressor.actuator_regressor_batch` to :meth:`step` and read
        ``I_m`` back with :func:`~hule_viz.control.regressor.actuator_inertia`.
        """
        I_m0 = np.atleast_1d(np.asarray(I_m0, dtype=float))
        phi0 = np.stack([actuator_phi(float(v), axis, m_rotor) for v in I_m0])
        return cls(phi0, gamma)

    @staticmethod
    def _factor(phi0: ArrayLike) -> tuple[FloatArray, FloatArray]:
        phi0 = np.asarray(phi0, dtype=float)
        if phi0.ndim == 1:
            phi0 = phi0[None, :]
        if phi0.ndim != 2 or phi0.shape[1] != 10:
            raise ValueError(f"phi0 must have shape (n, 10) or (10,), got {phi0.shape}")
        ok = is_physically_consistent_batch(phi0)
        if not np.all(ok):
            bad = np.flatnonzero(~ok).tolist()
            raise ValueError(
                f"initial estimates {bad} are not physically consistent: their pseudo-inertia "
                "L = [[0.5 tr(I) E3 - I, h], [h^T, m]] is not positive definite"
            )
        L0 = phi_to_L_batch(phi0)
        return phi0.copy(), np.linalg.cholesky(0.5 * (L0 + np.swapaxes(L0, -1, -2)))

    # -- public API ----------------------------------------------------------------------------
    def reset(self, phi0: ArrayLike | None = None) -> None:
        """Restart from ``phi0`` (n, 10) (or the previous initial estimates if None).

        Raises:
            ValueError: if any estimate is physically inconsistent or the shape is wrong.
        """
        if phi0 is None:
            phi0 = self._phi0
        phi, C = self._factor(phi0)
        if self._n and phi.shape[0] != self._n:
            raise ValueError(f"reset expects {self._n} estimates, got {phi.shape[0]}")
        self._phi0 = phi
        self._n = phi.shape[0]
        self._C = C
        self.clipped = 0
        self._invalidate()

    @property
    def n(self) -> int:
        """Number of estimates in the stack."""
        return self._n

    @property
    def gamma(self) -> FloatArray:
        """Adaptation gain per estimate (J), (n,); ``inf`` means frozen."""
        with np.errstate(divide="ignore"):
            return 1.0 / self._inv_gamma

    @gamma.setter
    def gamma(self, value: float | ArrayLike) -> None:
        g = np.broadcast_to(np.asarray(value, dtype=float), (self._n,)).copy()
        if np.any(np.isnan(g)) or np.any(g <= 0.0):
            raise ValueError(f"gamma must be > 0 (inf freezes adaptation), got {value!r}")
        self._inv_gamma = 1.0 / g
        self._frozen = bool(np.all(self._inv_gamma == 0.0))

    @property
    def L(self) -> FloatArray:
        """Estimated pseudo-inertias ``L_hat`` (n, 4, 4), symmetric positive definite."""
        if self._L_cache is None:
            L = self._C @ np.swapaxes(self._C, -1, -2)
            self._L_cache = 0.5 * (L + np.swapaxes(L, -1, -2))
        return self._L_cache

    @property
    def phi(self) -> FloatArray:
        """Estimated parameters ``phi_hat`` (n, 10), paper order."""
        if self._phi_cache is None and _kernels.AVAILABLE:
            self._phi_cache = _kernels.phi_from_factor(self._C)
        if self._phi_cache is None:
            # _K_PHI reads the symmetric part, so the unsymmetrized product suffices
            LL = (
                self._L_cache if self._L_cache is not None else self._C @ np.swapaxes(self._C, 1, 2)
            )
            self._phi_cache = LL.reshape(self._n, 16) @ _K_PHI
        return self._phi_cache

    def step(self, s_stack: ArrayLike, dt: float) -> None:
        """Advance all estimates by ``dt`` (s) with constant ``s`` over the step (Lemma 1).

        Args:
            s_stack: (n, 10) adaptation signals ``s = W^T e`` (``e = V_r - V``).
            dt: step (s), > 0.

        A step whose signal or result is not finite (or whose exponential underflows) is not
        taken: the estimate is left unchanged and :attr:`clipped` grows by one.

        Raises:
            ValueError: on a wrong shape or a negative ``dt``.
        """
        if self._frozen:
            return
        s = np.asarray(s_stack, dtype=float)
        if s.shape != (self._n, 10):
            raise ValueError(f"s_stack must have shape ({self._n}, 10), got {s.shape}")
        if not dt >= 0.0:
            raise ValueError(f"dt must be >= 0 s, got {dt}")
        C = self._C
        if _kernels.AVAILABLE:
            C_new, ok = _kernels.nal_taylor_step(C, s, 0.5 * dt * self._inv_gamma, TAYLOR_THETA)
            if ok:  # the kernel also checked that C+ is finite
                self._C = C_new
                self._invalidate()
                return
        # B = (dt / (2 gamma)) C^T S C, so that L+ = C expm(2 B) C^T; S is linear in s
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported just below
            S = ((s * (0.5 * dt * self._inv_gamma)[:, None]) @ _K_S).reshape(self._n, 4, 4)
            B = np.swapaxes(C, -1, -2) @ S @ C
        theta = math.sqrt(float(np.vdot(B, B)))  # >= spectral norm of every B_i
        if not math.isfinite(theta):
            self._clip("a non-finite or overflowing signal s")
            return
        if theta <= TAYLOR_THETA:
            # M = expm(B) by degree-4 Taylor (Horner); remainder <= theta^5/5! e^theta < 1e-17.
            # L+ = (C M)(C M)^T is positive definite for any nonsingular M.
            M = B @ (B * 0.25 + _E4)
            M = B @ (M * (1.0 / 3.0) + _E4)
            M = B @ (M * 0.5 + _E4)
            C_new = C @ (M + _E4)
            finite = math.isfinite(float(C_new.sum()))
        else:
            # exact: B = P diag(mu) P^T (B symmetric up to rounding; eigh reads one triangle)
            mu, P = np.linalg.eigh(B)
            with np.errstate(over="ignore", invalid="ignore"):
                C_new = (C @ P) * np.exp(mu)[:, None, :]
                # exp(mu) must neither overflow nor underflow to 0 (that would make L+ singular)
                finite = math.isfinite(float(C_new.sum())) and float(mu.min()) > -700.0
        if not finite:
            self._clip("an over/underflowing step (dt/gamma * s far too large)")
            return
        self._C = C_new
        self._invalidate()

    def _clip(self, why: str) -> None:
        """Skip this step (the estimate stays bounded at its last value) and count it."""
        if self.clipped == 0:
            logger.info("natural adaptation: %s; the step was skipped, the estimate kept", why)
        self.clipped += 1

    def bregman(self, L_true: ArrayLike) -> FloatArray:
        """``D_F(L_true || L_hat)`` per estimate (Lemma 2), (n,), e.g. for logging."""
        return bregman_logdet_batch(L_true, self.L)

    def min_eigenvalue(self) -> FloatArray:
        """Smallest eigenvalue of each ``L_hat`` (n,) (kg m^2 scale); > 0 always."""
        return np.linalg.eigvalsh(self.L)[:, 0]

    @property
    def factor(self) -> FloatArray:
        """The estimates' Cholesky-like factors C (n, 4, 4), L_hat = C C^T (Lemma 1); a view."""
        return self._C

    def set_factor(self, C: FloatArray) -> None:
        """Set the factors (n, 4, 4) (a copy is kept), e.g. to restore a saved state."""
        self._C = np.array(C, dtype=float)
        self._invalidate()

    def _invalidate(self) -> None:
        self._phi_cache = None
        self._L_cache = None
