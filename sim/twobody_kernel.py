"""The two-body joint's right-hand side and RK4 loop on flat float arrays, compiled by numba.

The physics is sim.twobody's (its module docstring states the model); this module is its
arithmetic: closed-form scalar algebra for both bodies' Newton-Euler equations (scalars
numba keeps in registers; only the 6x6 mass matrix and its Cholesky solve use a scratch
array), compiled to machine code: about 0.3 us a right-hand side instead of 100 us in
Python (docs/benchmarks.md). Without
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

from sim.jit import njit  # compiled when numba is there (sim.jit)

Array = NDArray[np.float64]

STATE = 14
QUAT_A, QUAT_B, OMEGA_A, OMEGA_B = slice(0, 4), slice(4, 8), slice(8, 11), slice(11, 14)
(P_IT_A, P_IX_A, P_IT_B, P_IX_B, P_A, P_B, P_E, P_MU, P_KB, P_KT, P_CB, P_CT, P_FREE,
 P_ARB_Y, P_ARB_Z, P_AERO, P_TABLE_HZ) = range(17)
PARAMS = 17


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


WORK_ROWS = 21  # scratch rows (of 6) of `derivative`: no allocation per call


def workspace() -> Array:
    """Scratch for `derivative`."""
    return np.empty((WORK_ROWS, 6))


@njit(cache=True)
def _rot(y, s):
    """Rotation matrix entries (row-major) of the normalised quaternion y[s:s+4]."""
    w, x, yy, z = y[s], y[s + 1], y[s + 2], y[s + 3]
    n = 1.0 / math.sqrt(w * w + x * x + yy * yy + z * z)
    w, x, yy, z = w * n, x * n, yy * n, z * n
    return (1 - 2 * (yy * yy + z * z), 2 * (x * yy - w * z), 2 * (x * z + w * yy),
            2 * (x * yy + w * z), 1 - 2 * (x * x + z * z), 2 * (yy * z - w * x),
            2 * (x * z - w * yy), 2 * (yy * z + w * x), 1 - 2 * (x * x + yy * yy))


@njit(cache=True)
def _x(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def _joint(A, B, wa0, wa1, wa2, wb0, wb1, wb2, P):
    """Moment of the joint on the payload (world, N m; the main body gets its opposite),
    the springs' energy (J) and the dampers' power (W), from both rotation matrices
    (row-major 9-tuples) and angular velocities. Both springs derive from potentials, so
    they are exactly conservative: bending U = k_b (beta - gap)^2/2 past the free-play,
    beta the angle between the axes (moment U'(beta) along x_B x x_A / sin beta); torsion
    U = k_t s^2/2 with s = (y_A . z_B - z_A . y_B)/2 (the sine of the twist, zero for any
    pure bend). The dampers act on the relative rate, c_b across and c_t along x_A."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = A
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = B
    n0, n1, n2 = _x(b00, b10, b20, a00, a10, a20)
    sb = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    beta = math.atan2(sb, a00 * b00 + a10 * b10 + a20 * b20)
    over = beta - P[P_FREE]
    tau0 = tau1 = tau2 = 0.0
    energy = 0.0
    if over > 0 and sb > 0:
        f = P[P_KB] * over / sb
        tau0, tau1, tau2 = f * n0, f * n1, f * n2
        energy = 0.5 * P[P_KB] * over * over
    s = 0.5 * ((a01 * b02 + a11 * b12 + a21 * b22) - (a02 * b01 + a12 * b11 + a22 * b21))
    g10, g11, g12 = _x(b02, b12, b22, a01, a11, a21)
    g20, g21, g22 = _x(b01, b11, b21, a02, a12, a22)
    kts = P[P_KT] * s * 0.5
    tau0 -= kts * (g10 - g20)
    tau1 -= kts * (g11 - g21)
    tau2 -= kts * (g12 - g22)
    energy += 0.5 * P[P_KT] * s * s
    dw0, dw1, dw2 = wb0 - wa0, wb1 - wa1, wb2 - wa2
    dpar = dw0 * a00 + dw1 * a10 + dw2 * a20
    cb, ct = P[P_CB], P[P_CT]
    p0, p1, p2 = dw0 - dpar * a00, dw1 - dpar * a10, dw2 - dpar * a20
    tau0 -= cb * p0 + ct * dpar * a00
    tau1 -= cb * p1 + ct * dpar * a10
    tau2 -= cb * p2 + ct * dpar * a20
    power = ct * dpar * dpar + cb * (p0 * p0 + p1 * p1 + p2 * p2)
    return tau0, tau1, tau2, energy, power


@njit(cache=True)
def derivative(t, y, P, T, out, W):
    """dy/dt into out (W: `workspace()` scratch). Both Euler equations with the joint
    force F = mu (rho_A'' - rho_B'') eliminated: M alpha = rhs, M the 6x6 mass matrix of
    the two angular accelerations. Scalar algebra (registers, no arrays) but for M."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = _rot(y, 0)
    b00, b01, b02, b10, b11, b12, b20, b21, b22 = _rot(y, 4)
    wa0, wa1, wa2 = y[8], y[9], y[10]
    wb0, wb1, wb2 = y[11], y[12], y[13]
    a, b, e, mu = P[P_A], P[P_B], P[P_E], P[P_MU]
    ra0, ra1, ra2 = a * a00, a * a10, a * a20
    rb0, rb1, rb2 = b * b00 - e * b01, b * b10 - e * b11, b * b20 - e * b21
    t0, t1, t2 = _x(wa0, wa1, wa2, ra0, ra1, ra2)
    ca0, ca1, ca2 = _x(wa0, wa1, wa2, t0, t1, t2)
    t0, t1, t2 = _x(wb0, wb1, wb2, rb0, rb1, rb2)
    cb0, cb1, cb2 = _x(wb0, wb1, wb2, t0, t1, t2)
    dc0, dc1, dc2 = ca0 - cb0, ca1 - cb1, ca2 - cb2
    tau0, tau1, tau2, _, _ = _joint((a00, a01, a02, a10, a11, a12, a20, a21, a22),
                                    (b00, b01, b02, b10, b11, b12, b20, b21, b22),
                                    wa0, wa1, wa2, wb0, wb1, wb2, P)
    # The aerodynamic moment on the main body: restoring k (x_A x X), damping
    # -c w_transverse, the arbitrary moment times q/q0; tables linearly interpolated.
    e0 = e1 = e2 = 0.0
    if P[P_AERO] != 0.0:
        u = t * P[P_TABLE_HZ]
        i = min(int(u), T.shape[1] - 2)
        fr = u - i
        k = T[0, i] + fr * (T[0, i + 1] - T[0, i])
        c = T[1, i] + fr * (T[1, i + 1] - T[1, i])
        q = T[2, i] + fr * (T[2, i + 1] - T[2, i])
        wpar = wa0 * a00 + wa1 * a10 + wa2 * a20
        e0 = -c * (wa0 - wpar * a00)
        e1 = k * a20 - c * (wa1 - wpar * a10) + P[P_ARB_Y] * q
        e2 = -k * a10 - c * (wa2 - wpar * a20) + P[P_ARB_Z] * q
    # Gyroscopic w x (I w), I = it 1 + (ix - it) e e^T.
    ita, itb = P[P_IT_A], P[P_IT_B]
    sa, sbb = P[P_IX_A] - ita, P[P_IX_B] - itb
    fa = sa * (a00 * wa0 + a10 * wa1 + a20 * wa2)
    fb = sbb * (b00 * wb0 + b10 * wb1 + b20 * wb2)
    ga0, ga1, ga2 = _x(wa0, wa1, wa2, ita * wa0 + fa * a00, ita * wa1 + fa * a10,
                       ita * wa2 + fa * a20)
    gb0, gb1, gb2 = _x(wb0, wb1, wb2, itb * wb0 + fb * b00, itb * wb1 + fb * b10,
                       itb * wb2 + fb * b20)
    x0, x1, x2 = _x(ra0, ra1, ra2, dc0, dc1, dc2)
    z0, z1, z2 = _x(rb0, rb1, rb2, dc0, dc1, dc2)
    rhs = W[19]
    rhs[0] = -tau0 + e0 - ga0 - mu * x0
    rhs[1] = -tau1 + e1 - ga1 - mu * x1
    rhs[2] = -tau2 + e2 - ga2 - mu * x2
    rhs[3] = tau0 - gb0 + mu * z0
    rhs[4] = tau1 - gb1 + mu * z1
    rhs[5] = tau2 - gb2 + mu * z2
    # Blocks from I = it 1 + (ix - it) e e^T and [a][b] = b a^T - (a . b) 1.
    M = W[0:6]
    xa = (a00, a10, a20)
    xb = (b00, b10, b20)
    ra = (ra0, ra1, ra2)
    rb = (rb0, rb1, rb2)
    daa = ita + mu * (ra0 * ra0 + ra1 * ra1 + ra2 * ra2)
    dbb = itb + mu * (rb0 * rb0 + rb1 * rb1 + rb2 * rb2)
    dab = ra0 * rb0 + ra1 * rb1 + ra2 * rb2
    for i in range(3):
        for j in range(3):
            eye = 1.0 if i == j else 0.0
            M[i, j] = daa * eye + sa * xa[i] * xa[j] - mu * ra[i] * ra[j]
            M[i, 3 + j] = mu * (rb[i] * ra[j] - dab * eye)
            M[3 + j, i] = M[i, 3 + j]
            M[3 + i, 3 + j] = dbb * eye + sbb * xb[i] * xb[j] - mu * rb[i] * rb[j]
    alpha = W[20]
    _solve_spd(M, rhs, alpha)
    _quat_rate(y, 0, (wa0, wa1, wa2), out)
    _quat_rate(y, 4, (wb0, wb1, wb2), out)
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
    for k in range(n):
        y = states[k]
        _, _, _, energy[k], power[k] = _joint(_rot(y, 0), _rot(y, 4), y[8], y[9], y[10],
                                              y[11], y[12], y[13], P)
    return energy, power


def sample_rows(n_steps: int, sample_every: int) -> int:
    """How many rows `rk4` writes for these arguments."""
    return n_steps // sample_every + (1 if n_steps % sample_every else 0)
