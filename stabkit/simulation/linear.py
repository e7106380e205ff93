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
        Total inertia [kg m^2] (J + m_h), total viscous damping [N m s/rad]
        (b + b_h + the brake's viscous part), operator stiffness [N m/rad],
        current loop rate 1/lag [1/s] (0 = ideal torque source).

    Returns
    -------
    M : ndarray, shape (n, NZ, NZ)
        ``dz/dt = M z`` of the augmented state (module docstring) while
        sliding.
    Ms : ndarray, shape (n, NZ, NZ)
        The same with the rows of theta and omega zeroed: the shaft stuck
        (the current loop and the feed-forward still evolve).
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

    Parameters
    ----------
    M : ndarray, shape (n, NZ, NZ)
        System matrices (:func:`system_matrices`).
    h : float
        Step [s] (a sub-step T / N, or T for the whole-sample path).

    Returns
    -------
    Phi : ndarray, shape (n, NZ, NZ)
        ``z(h) = Phi z(0)``.
    W : ndarray, shape (n, 3, NZ, NZ)
        Symmetric weights with ``z0^T W[:, j] z0`` the integrals over
        [0, h] of omega^2 [rad^2/s], tau_m omega and f omega [J] for
        j = 0, 1, 2 (Van Loan 1978, ``W = F22^T F12``).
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
    """Coefficients ``v_k = M^k z0 / k!``, shape (n, N_TAYLOR+1, NZ).

    Parameters
    ----------
    M : ndarray, shape (n, NZ, NZ)
        System matrices (:func:`system_matrices`) [1/s].
    z0 : ndarray, shape (n, NZ)
        State at the start of the step.

    Returns
    -------
    ndarray, shape (n, N_TAYLOR + 1, NZ)
        ``z(t) = sum_k v[:, k] t^k`` (t [s]); accurate to rounding while
        ``|eig(M)| t <= 0.5`` (:func:`spectral_step`).
    """
    n = z0.shape[0]
    v = np.empty((n, N_TAYLOR + 1, NZ))
    v[:, 0] = z0
    for k in range(N_TAYLOR):
        v[:, k + 1] = np.einsum("nij,nj->ni", M, v[:, k]) / (k + 1)
    return v


def taylor_eval(v, t):
    """z(t) from Taylor coefficients; ``t`` shape (n,) or (n, m) -> (n, [m,] NZ).

    Parameters
    ----------
    v : ndarray, shape (n, N_TAYLOR + 1, NZ)
        Coefficients from :func:`taylor_coeffs`.
    t : array_like, shape (n,) or (n, m)
        Times from the start of the step [s], one (or m) per member.

    Returns
    -------
    ndarray, shape (n, NZ) or (n, m, NZ)
        The state at ``t`` (Horner's scheme).
    """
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
    (or be 0). Bisection keeps a bracket whose ends differ in sign, so the
    root found is the first one only when omega changes sign once in (0, h]
    (which the sub-step choice, ``|eig(M)| h <= 0.5``, makes the usual case).

    Parameters
    ----------
    v : ndarray, shape (n, N_TAYLOR + 1, NZ)
        Coefficients from :func:`taylor_coeffs`.
    h : float or ndarray, shape (n,)
        End of the interval [s].
    sign : ndarray, shape (n,)
        Sign of omega at t = 0 (+1 or -1).

    Returns
    -------
    ndarray, shape (n,)
        The upper end of the bracket after 60 halvings [s]: omega has left
        ``sign``'s side there (or is 0), within ``h 2^-60`` of the root.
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
    """Ledger integrals (int w^2, int tau_m w, int f w) over [0, t], shape (n, 3).

    Gauss-Legendre quadrature with N_TAYLOR + 2 nodes, exact for the
    products of the degree-N_TAYLOR polynomials.

    Parameters
    ----------
    v : ndarray, shape (n, N_TAYLOR + 1, NZ)
        Coefficients from :func:`taylor_coeffs`.
    t : ndarray, shape (n,)
        End of the partial step [s], per member.

    Returns
    -------
    ndarray, shape (n, 3)
        ``int omega^2 dt`` [rad^2/s], ``int tau_m omega dt`` [J] and
        ``int f omega dt`` [J] (f: the operator's feed-forward torque).
    """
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
    """Largest ``|eigenvalue| h`` over the batch (validity of the Taylor series).

    Parameters
    ----------
    M : ndarray, shape (n, NZ, NZ)
        System matrices [1/s] (any batch of square matrices).
    h : float
        Step [s].

    Returns
    -------
    float
        ``max |eig(M)| h`` (dimensionless); 0 for an empty batch.
    """
    if not M.size:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(M))) * h)
