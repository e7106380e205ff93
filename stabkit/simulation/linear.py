"""Exact integration of the device's linear part (batched).

Augmented state (one row per batch member), all inputs carried as states so
that the whole sub-step is one homogeneous linear ODE ``dz/dt = M z``::

    z = [theta, omega, tau_m, tau_cmd, f, f1, F]

    d theta  = omega
    d omega  = (-k_h theta - b_t omega + tau_m + f + F) / J_t
    d tau_m  = a (tau_cmd - tau_m)          (current loop, a = 1/lag; a = 0: ideal)
    d tau_cmd = 0                           (ZOH motor command)
    d f      = f1,  d f1 = 0                (operator feed-forward, first-order hold)
    d F      = 0                            (friction torque while sliding)

with ``J_t = J + m_h``, ``b_t = b + b_h + b_brake_viscous``: the first three
rows are :func:`stabkit.models.plant.mechanical_matrices`, the model every
analysis takes its plant from (:class:`stabkit.models.plant.LinearPlant`). This is the
"augmented-matrix" trick for held inputs (e.g. Franklin, Powell & Workman,
*Digital Control of Dynamic Systems*, sec. 6.3): ``z(h) = expm(M h) z(0)`` is
exact, and with the operator off and no friction it is the ZOH equivalent
that ``control.c2d(..., method="zoh")`` computes.

Energy integrals over a sub-step are quadratic forms in ``z(0)``:
``int_0^h z^T C z dt = z0^T W z0`` with ``W = int_0^h e^{M^T s} C e^{M s} ds``,
computed exactly by Van Loan's block exponential (Van Loan 1978,
"Computing integrals involving the matrix exponential", IEEE TAC 23(3)):
``expm([[-M^T, C], [0, M]] h) = [[F11, F12], [0, F22]]``, ``W = F22^T F12``.

Partial sub-steps (up to a velocity zero crossing at an unknown time) use the
Taylor series ``z(t) = sum_k M^k z0 t^k / k!`` (the spectral radius of ``M h`` is kept <= 0.5 by
the choice of sub-steps, so 30 terms are exact to rounding) and Gauss-Legendre quadrature of the
resulting polynomials (exact for their degree).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from ..models.plant import mechanical_matrices

NZ = 7
I_TH, I_OM, I_TM, I_TC, I_F, I_F1, I_FR = range(NZ)
N_TAYLOR = 30
_GL_X, _GL_W = np.polynomial.legendre.leggauss(N_TAYLOR + 2)  # exact to degree 2*32-1 > 2*30

# the three quadratic integrals of the ledger: int w^2, int tau_m w, int f w
_C = np.zeros((3, NZ, NZ))
_C[0, I_OM, I_OM] = 1.0
_C[1, I_OM, I_TM] = _C[1, I_TM, I_OM] = 0.5
_C[2, I_OM, I_F] = _C[2, I_F, I_OM] = 0.5


def system_matrices(Jt, bt, kh, a):
    """Batched M (sliding) and M_stuck (shaft held: theta, omega rows zero).

    Parameters
    ----------
    Jt, bt, kh, a : ndarray, shape (n,)
        Total inertia, total viscous damping, operator stiffness, current
        loop rate 1/lag (0 = ideal torque source).
    """
    n = Jt.shape[0]
    M = np.zeros((n, NZ, NZ))
    # the device's rows are the analyses' model (stabkit.models.plant), embedded
    A, Bu = mechanical_matrices(Jt, bt, kh, a)
    M[:, I_TH:I_TM + 1, I_TH:I_TM + 1] = A
    M[:, I_TH:I_TM + 1, I_TC] = Bu
    M[:, I_OM, I_F] = 1.0 / Jt
    M[:, I_OM, I_FR] = 1.0 / Jt
    M[:, I_F, I_F1] = 1.0
    Ms = M.copy()
    Ms[:, I_TH, :] = 0.0
    Ms[:, I_OM, :] = 0.0
    return M, Ms


def propagators(M, h):
    """Exact ``Phi = expm(M h)`` and ledger weights ``W`` (n, 3, NZ, NZ).

    Van Loan's method (see module docstring); scipy's batched ``expm``.
    """
    n = M.shape[0]
    Phi = scipy.linalg.expm(M * h)
    W = np.empty((n, 3, NZ, NZ))
    for j in range(3):
        H = np.zeros((n, 2 * NZ, 2 * NZ))
        H[:, :NZ, :NZ] = -np.swapaxes(M, 1, 2)
        H[:, :NZ, NZ:] = _C[j]
        H[:, NZ:, NZ:] = M
        E = scipy.linalg.expm(H * h)
        F12 = E[:, :NZ, NZ:]
        F22 = E[:, NZ:, NZ:]
        Wj = np.swapaxes(F22, 1, 2) @ F12
        W[:, j] = 0.5 * (Wj + np.swapaxes(Wj, 1, 2))
    return Phi, W


def taylor_coeffs(M, z0):
    """Coefficients ``v_k = M^k z0 / k!``, shape (n, N_TAYLOR+1, NZ)."""
    n = z0.shape[0]
    v = np.empty((n, N_TAYLOR + 1, NZ))
    v[:, 0] = z0
    for k in range(N_TAYLOR):
        v[:, k + 1] = np.einsum("nij,nj->ni", M, v[:, k]) / (k + 1)
    return v


def taylor_eval(v, t):
    """z(t) from Taylor coefficients; ``t`` shape (n,) or (n, m) -> (n, [m,] NZ)."""
    t = np.asarray(t, dtype=float)
    if t.ndim == 1:
        out = v[:, -1].copy()
        for k in range(N_TAYLOR - 1, -1, -1):
            out = out * t[:, None] + v[:, k]
        return out
    out = np.broadcast_to(v[:, -1][:, None, :], t.shape + (NZ,)).copy()
    for k in range(N_TAYLOR - 1, -1, -1):
        out = out * t[..., None] + v[:, k][:, None, :]
    return out


def taylor_omega_root(v, h, sign):
    """First time t in (0, h] where omega(t) reaches 0 (bisection on the series).

    ``sign`` is the sign of omega at t = 0; omega(h) must have the other sign
    (or be 0).
    """
    n = v.shape[0]
    lo = np.zeros(n)
    hi = np.array(h, dtype=float) * np.ones(n)
    w = v[:, :, I_OM]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        wm = np.polynomial.polynomial.polyval(mid, w.T, tensor=False)
        still = wm * sign > 0
        lo = np.where(still, mid, lo)
        hi = np.where(still, hi, mid)
    return hi


def taylor_integrals(v, t):
    """Ledger integrals (int w^2, int tau_m w, int f w) over [0, t], shape (n, 3)."""
    s = 0.5 * (_GL_X + 1.0)[None, :] * t[:, None]  # (n, m)
    z = taylor_eval(v, s)  # (n, m, NZ)
    wgt = 0.5 * _GL_W[None, :] * t[:, None]
    om = z[..., I_OM]
    out = np.empty((v.shape[0], 3))
    out[:, 0] = np.sum(wgt * om * om, axis=1)
    out[:, 1] = np.sum(wgt * z[..., I_TM] * om, axis=1)
    out[:, 2] = np.sum(wgt * z[..., I_F] * om, axis=1)
    return out


def spectral_step(M, h):
    """Largest ``|eigenvalue| h`` over the batch (validity of the Taylor series)."""
    if not M.size:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(M))) * h)
