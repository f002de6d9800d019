"""The two-body joint's right-hand side and RK4 loop on flat float arrays, compiled by numba.

The physics is sim.twobody's (its module docstring states the model); this module is its
arithmetic: closed-form scalar algebra for both bodies' Newton-Euler equations and the
6x6 mass matrix (a Cholesky solve written out), so that numba compiles it to machine
code (about 1 us a right-hand side instead of 100 us in Python: docs/benchmarks.md). Without
numba the same functions run as plain Python, slowly but with the same numbers to rounding.

Flat layouts (only here and in sim.twobody's packers; no bare indices elsewhere):

- state y (14,): quaternion of the main body (w, x, y, z; body -> inertial), of the
  payload, inertial angular velocity of the main body, of the payload (rad/s);
- parameters P (PARAMS,): see the P_* indices;
- tables T (3, n): restoring stiffness (N m/rad), damping (N m s/rad) and the arbitrary
  moment's dynamic-pressure ratio on a grid of `P[P_TABLE_HZ]` samples a second from t = 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

try:  # compiled when numba is there; plain Python (same arithmetic) when not
    from numba import njit

    COMPILED = True
except ImportError:  # pragma: no cover - numba is a dependency; the fallback keeps it optional
    COMPILED = False

    def njit(*_args, **_kwargs):  # type: ignore[no-redef]
        return lambda f: f

Array = NDArray[np.float64]

STATE = 14
QUAT_A, QUAT_B, OMEGA_A, OMEGA_B = slice(0, 4), slice(4, 8), slice(8, 11), slice(11, 14)
(P_IT_A, P_IX_A, P_IT_B, P_IX_B, P_A, P_B, P_E, P_MU, P_KB, P_KT, P_CB, P_CT, P_FREE,
 P_ARB_Y, P_ARB_Z, P_AERO, P_TABLE_HZ) = range(17)
PARAMS = 17


@njit(cache=True)
def _frame(y, s, R):
    """Rotation matrix (body -> inertial) of the unit-normalised quaternion y[s:s+4] into R."""
    w, x, yy, z = y[s], y[s + 1], y[s + 2], y[s + 3]
    n = 1.0 / math.sqrt(w * w + x * x + yy * yy + z * z)
    w, x, yy, z = w * n, x * n, yy * n, z * n
    R[0, 0] = 1 - 2 * (yy * yy + z * z)
    R[0, 1] = 2 * (x * yy - w * z)
    R[0, 2] = 2 * (x * z + w * yy)
    R[1, 0] = 2 * (x * yy + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (yy * z - w * x)
    R[2, 0] = 2 * (x * z - w * yy)
    R[2, 1] = 2 * (yy * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + yy * yy)


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def joint_moment(RA, RB, wa, wb, P, tau, W):
    """Moment of the joint on the payload into tau (world, N m; the main body gets its
    opposite); returns (spring energy J, damper power W). Bending U = k_b (beta - gap)^2/2
    past the free-play, torsion U = k_t s^2/2 with s = (y_A . z_B - z_A . y_B)/2.
    W: scratch, at least (3, 3)."""
    xa, ya, za = RA[:, 0], RA[:, 1], RA[:, 2]
    xb, yb, zb = RB[:, 0], RB[:, 1], RB[:, 2]
    n, g1, g2 = W[0, 0:3], W[1, 0:3], W[2, 0:3]
    _cross(xb, xa, n)
    sb = math.sqrt(_dot(n, n))
    beta = math.atan2(sb, _dot(xa, xb))
    kb, kt = P[P_KB], P[P_KT]
    over = beta - P[P_FREE]
    energy = 0.0
    tau[0] = 0.0
    tau[1] = 0.0
    tau[2] = 0.0
    if over > 0 and sb > 0:
        f = kb * over / sb
        tau[0] = f * n[0]
        tau[1] = f * n[1]
        tau[2] = f * n[2]
        energy = 0.5 * kb * over * over
    s = 0.5 * (_dot(ya, zb) - _dot(za, yb))
    _cross(zb, ya, g1)
    _cross(yb, za, g2)
    for i in range(3):
        tau[i] -= kt * s * 0.5 * (g1[i] - g2[i])
    energy += 0.5 * kt * s * s
    dpar = (wb[0] - wa[0]) * xa[0] + (wb[1] - wa[1]) * xa[1] + (wb[2] - wa[2]) * xa[2]
    cb, ct = P[P_CB], P[P_CT]
    power = ct * dpar * dpar
    for i in range(3):
        dperp = wb[i] - wa[i] - dpar * xa[i]
        tau[i] -= cb * dperp + ct * dpar * xa[i]
        power += cb * dperp * dperp
    return energy, power


@njit(cache=True)
def _external(t, xa, wa, P, T, out):
    """The aerodynamic moment on the main body (world, N m): restoring k (x_A x X),
    damping -c w_transverse, arbitrary moment times q/q0; tables linearly interpolated."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    if P[P_AERO] == 0.0:
        return
    u = t * P[P_TABLE_HZ]
    i = min(int(u), T.shape[1] - 2)
    f = u - i
    k = T[0, i] + f * (T[0, i + 1] - T[0, i])
    c = T[1, i] + f * (T[1, i + 1] - T[1, i])
    q = T[2, i] + f * (T[2, i + 1] - T[2, i])
    wpar = _dot(wa, xa)
    out[1] = k * xa[2]
    out[2] = -k * xa[1]
    for n in range(3):
        out[n] -= c * (wa[n] - wpar * xa[n])
    out[1] += P[P_ARB_Y] * q
    out[2] += P[P_ARB_Z] * q


@njit(cache=True)
def _solve_spd(M, b, x):
    """x = M^-1 b for a symmetric positive definite 6x6 M (Cholesky in place on M)."""
    n = 6
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d -= M[j, k] * M[j, k]
        d = math.sqrt(d)
        M[j, j] = d
        for i in range(j + 1, n):
            s = M[i, j]
            for k in range(j):
                s -= M[i, k] * M[j, k]
            M[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= M[i, k] * x[k]
        x[i] = s / M[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= M[k, i] * x[k]
        x[i] = s / M[i, i]


@njit(cache=True)
def _quat_rate(y, s, w, out):
    """q' = 1/2 (0, w) (x) q for an inertial-frame angular velocity w."""
    q0, q1, q2, q3 = y[s], y[s + 1], y[s + 2], y[s + 3]
    out[s] = 0.5 * (-w[0] * q1 - w[1] * q2 - w[2] * q3)
    out[s + 1] = 0.5 * (w[0] * q0 + w[1] * q3 - w[2] * q2)
    out[s + 2] = 0.5 * (w[1] * q0 + w[2] * q1 - w[0] * q3)
    out[s + 3] = 0.5 * (w[2] * q0 + w[0] * q2 - w[1] * q1)


WORK_ROWS = 24  # scratch rows (of 6) of `derivative`: no allocation per call


def workspace() -> Array:
    """Scratch for `derivative`."""
    return np.empty((WORK_ROWS, 6))


@njit(cache=True)
def derivative(t, y, P, T, out, W):
    """dy/dt into out (W: `workspace()` scratch). Both Euler equations with the joint
    force F = mu (rho_A'' - rho_B'') eliminated: M alpha = rhs, M the 6x6 mass matrix of
    the two angular accelerations."""
    M = W[0:6]
    RA, RB = W[6:9, 0:3], W[9:12, 0:3]
    ra, rb, tmp, ca = W[12, 0:3], W[12, 3:6], W[13, 0:3], W[13, 3:6]
    cbv, dc, tau, ext = W[14, 0:3], W[14, 3:6], W[15, 0:3], W[15, 3:6]
    la, lb, ga, gb = W[16, 0:3], W[16, 3:6], W[17, 0:3], W[17, 3:6]
    ra_dc, rb_dc, rhs, alpha = W[18, 0:3], W[18, 3:6], W[19], W[20]
    _frame(y, 0, RA)
    _frame(y, 4, RB)
    wa = y[8:11]
    wb = y[11:14]
    xa, xb, yb = RA[:, 0], RB[:, 0], RB[:, 1]
    a, b, e, mu = P[P_A], P[P_B], P[P_E], P[P_MU]
    for i in range(3):
        ra[i] = a * xa[i]
        rb[i] = b * xb[i] - e * yb[i]
    _cross(wa, ra, tmp)
    _cross(wa, tmp, ca)
    _cross(wb, rb, tmp)
    _cross(wb, tmp, cbv)
    for i in range(3):
        dc[i] = ca[i] - cbv[i]
    joint_moment(RA, RB, wa, wb, P, tau, W[21:24])
    _external(t, xa, wa, P, T, ext)
    # Gyroscopic w x (I w), I = it 1 + (ix - it) e e^T.
    fa = (P[P_IX_A] - P[P_IT_A]) * _dot(xa, wa)
    fb = (P[P_IX_B] - P[P_IT_B]) * _dot(xb, wb)
    for i in range(3):
        la[i] = P[P_IT_A] * wa[i] + fa * xa[i]
        lb[i] = P[P_IT_B] * wb[i] + fb * xb[i]
    _cross(wa, la, ga)
    _cross(wb, lb, gb)
    _cross(ra, dc, ra_dc)
    _cross(rb, dc, rb_dc)
    # Blocks from I = it 1 + (ix - it) e e^T and [a][b] = b a^T - (a . b) 1.
    daa = P[P_IT_A] + mu * _dot(ra, ra)
    dbb = P[P_IT_B] + mu * _dot(rb, rb)
    dab = _dot(ra, rb)
    sa, sbb = P[P_IX_A] - P[P_IT_A], P[P_IX_B] - P[P_IT_B]
    for i in range(3):
        for j in range(3):
            eye = 1.0 if i == j else 0.0
            M[i, j] = daa * eye + sa * xa[i] * xa[j] - mu * ra[i] * ra[j]
            M[i, 3 + j] = mu * (rb[i] * ra[j] - dab * eye)
            M[3 + j, i] = M[i, 3 + j]
            M[3 + i, 3 + j] = dbb * eye + sbb * xb[i] * xb[j] - mu * rb[i] * rb[j]
    for i in range(3):
        rhs[i] = -tau[i] + ext[i] - ga[i] - mu * ra_dc[i]
        rhs[3 + i] = tau[i] - gb[i] + mu * rb_dc[i]
    _solve_spd(M, rhs, alpha)
    _quat_rate(y, 0, wa, out)
    _quat_rate(y, 4, wb, out)
    for i in range(6):
        out[8 + i] = alpha[i]


@njit(cache=True, nogil=True)
def rk4(y, h, first_step, n_steps, sample_every, P, T, out):
    """Advance y (14,) in place by `n_steps` classical RK4 steps of `h` s, step k at
    t = k h from k = `first_step` (times from the index, never accumulated). The state
    after every `sample_every`-th step (counted from `first_step`) and after the last goes
    to the rows of out; returns the number of rows written. The quaternions are put back
    to unit norm after each step (RK4 drifts their norm by O(h^5) a step)."""
    k1 = np.empty(STATE)
    k2 = np.empty(STATE)
    k3 = np.empty(STATE)
    k4 = np.empty(STATE)
    z = np.empty(STATE)
    W = np.empty((WORK_ROWS, 6))
    rows = 0
    for j in range(n_steps):
        t = (first_step + j) * h
        derivative(t, y, P, T, k1, W)
        for i in range(STATE):
            z[i] = y[i] + 0.5 * h * k1[i]
        derivative(t + 0.5 * h, z, P, T, k2, W)
        for i in range(STATE):
            z[i] = y[i] + 0.5 * h * k2[i]
        derivative(t + 0.5 * h, z, P, T, k3, W)
        for i in range(STATE):
            z[i] = y[i] + h * k3[i]
        derivative(t + h, z, P, T, k4, W)
        for i in range(STATE):
            y[i] = y[i] + h / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
        for s in (0, 4):
            nq = math.sqrt(y[s] ** 2 + y[s + 1] ** 2 + y[s + 2] ** 2 + y[s + 3] ** 2)
            for i in range(s, s + 4):
                y[i] /= nq
        if (j + 1) % sample_every == 0 or j == n_steps - 1:
            out[rows, :] = y
            rows += 1
    return rows


@njit(cache=True, nogil=True)
def derivatives(t_s, states, P, T):
    """dy/dt at each row of states (n, 14) at times t_s (n,)."""
    out = np.empty_like(states)
    W = np.empty((WORK_ROWS, 6))
    for k in range(states.shape[0]):
        derivative(t_s[k], states[k], P, T, out[k], W)
    return out


@njit(cache=True)
def joint_readings(states, P):
    """Spring energy (J) and damper power (W) of the joint at each row of states (n, 14)."""
    n = states.shape[0]
    energy = np.empty(n)
    power = np.empty(n)
    RA = np.empty((3, 3))
    RB = np.empty((3, 3))
    tau = np.empty(3)
    W = np.empty((3, 3))
    for k in range(n):
        _frame(states[k], 0, RA)
        _frame(states[k], 4, RB)
        energy[k], power[k] = joint_moment(RA, RB, states[k, 8:11], states[k, 11:14], P, tau, W)
    return energy, power


def sample_rows(n_steps: int, sample_every: int) -> int:
    """How many rows `rk4` writes for these arguments."""
    return n_steps // sample_every + (1 if n_steps % sample_every else 0)
