"""The structured route's step loop (`sim.structured`), compiled by numba.

The same Magnus steps as `sim.structured`'s numpy path, from the model's affine form
(`sim.model.AffineMatrices`: a constant matrix plus a few scalar functions of time times
constant matrices) instead of dense matrices, one step at a time in machine code:

- `omegas`: each step's Magnus exponent from the affine form at its two Gauss nodes.
  A step whose coupling functions (those that write the rigid rows' modal columns or the
  modal block) are zero at both nodes is block lower triangular (`sim.structured`'s
  module docstring): only its rigid 5x5 exponent Omega_rr and the coupling block
  Omega_mr are formed. Any other step (the burn, the full aeroelastic coupling) forms
  the whole exponent.
- `chain`: the states. A triangular step applies exp(Omega_rr) to the rigid state as
  its Taylor series (u_n = Omega_rr^n z_r), and the modal map as the constant recurrence
  q' = e^K q + sum_n phi_(n+1)(K) Omega_mr u_n; any other step applies exp(Omega) to the
  whole state as a Taylor series in pieces (`sim.magnus.expm_action`'s plan). The
  exponentials are never formed: their action is the same to rounding (the series stop
  where the balanced norm's next term is below 2^-53, as the numpy path's do).

Flat layouts (only here and in `sim.structured`): the rigid block is the four rigid
states and the augmented constant, in state order (`sim.structured.state_blocks`); the
sparse constant matrices are CSR-like (pointer, index, value arrays), built by
`sim.structured` from the affine form.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

try:  # compiled when numba is there; sim.structured falls back to numpy when not
    from numba import njit

    COMPILED = True
except ImportError:  # pragma: no cover - numba is a dependency; the fallback keeps it optional
    COMPILED = False

    def njit(*_args, **_kwargs):  # type: ignore[no-redef]
        return lambda f: f

Array = NDArray[np.float64]

NR = 5  # the rigid block: pitch, yaw, their rates and the augmented constant
_COMM = math.sqrt(3.0) / 12.0


@njit(cache=True)
def _fill(out, C, ptr, idx_a, idx_b, val, F, s):
    """out = C + sum_k F[k, s] B_k, the B_k restricted to out's block (sparse lists)."""
    out[:, :] = C
    for k in range(ptr.size - 1):
        f = F[k, s]
        if f != 0.0:
            for p in range(ptr[k], ptr[k + 1]):
                out[idx_a[p], idx_b[p]] += f * val[p]


@njit(cache=True)
def _matmul_acc(A, B, out, sign):
    """out += sign * A @ B, skipping A's zeros (the model's matrices are sparse)."""
    n, k = A.shape
    m = B.shape[1]
    for i in range(n):
        for j in range(k):
            a = A[i, j]
            if a != 0.0:
                a *= sign
                for c in range(m):
                    out[i, c] += a * B[j, c]


@njit(cache=True)
def omegas(triangular, h, Crr, rr_ptr, rr_a, rr_b, rr_v, Cmr, mr_ptr, mr_a, mr_b, mr_v,
           Amm, Cff, ff_ptr, ff_a, ff_b, ff_v, F1, F2, om_rr, om_mr, om_full, full_at,
           max_rr, max_full):
    """Each step's exponent: om_rr (n, 5, 5) and om_mr (n, nm, 5) of the triangular
    steps, om_full (n_full, m, m) of the others (full_at[s]: its row). F1, F2 (K, n):
    the affine functions at the steps' Gauss nodes; the C* and *_ptr/_a/_b/_v: the
    constant matrix and the basis restricted to the rigid block, the coupling block and
    the whole matrix. max_rr (5, 5) and max_full (m, m), zero on entry: the largest
    |om_rr| and |om_full| entries (what the series' degrees follow from)."""
    nm = Amm.shape[0]
    m = Cff.shape[0]
    R1 = np.empty((NR, NR))
    R2 = np.empty((NR, NR))
    M1 = np.empty((nm, NR))
    M2 = np.empty((nm, NR))
    D = np.empty((nm, NR))
    X1 = np.empty((m, m))
    X2 = np.empty((m, m))
    half = 0.5 * h
    comm = _COMM * h * h
    for s in range(triangular.size):
        if triangular[s]:
            _fill(R1, Crr, rr_ptr, rr_a, rr_b, rr_v, F1, s)
            _fill(R2, Crr, rr_ptr, rr_a, rr_b, rr_v, F2, s)
            o = om_rr[s]
            o[:, :] = 0.0
            _matmul_acc(R2, R1, o, 1.0)
            _matmul_acc(R1, R2, o, -1.0)
            for i in range(NR):
                for j in range(NR):
                    o[i, j] = o[i, j] * comm + (R1[i, j] + R2[i, j]) * half
                    max_rr[i, j] = max(max_rr[i, j], abs(o[i, j]))
            if nm:
                _fill(M1, Cmr, mr_ptr, mr_a, mr_b, mr_v, F1, s)
                _fill(M2, Cmr, mr_ptr, mr_a, mr_b, mr_v, F2, s)
                w = om_mr[s]
                w[:, :] = 0.0
                _matmul_acc(M2, R1, w, 1.0)
                _matmul_acc(M1, R2, w, -1.0)
                for i in range(nm):
                    for j in range(NR):
                        D[i, j] = M1[i, j] - M2[i, j]
                _matmul_acc(Amm, D, w, 1.0)
                for i in range(nm):
                    for j in range(NR):
                        w[i, j] = w[i, j] * comm + (M1[i, j] + M2[i, j]) * half
        else:
            _fill(X1, Cff, ff_ptr, ff_a, ff_b, ff_v, F1, s)
            _fill(X2, Cff, ff_ptr, ff_a, ff_b, ff_v, F2, s)
            o = om_full[full_at[s]]
            o[:, :] = 0.0
            _matmul_acc(X2, X1, o, 1.0)
            _matmul_acc(X1, X2, o, -1.0)
            for i in range(m):
                for j in range(m):
                    o[i, j] = o[i, j] * comm + (X1[i, j] + X2[i, j]) * half
                    max_full[i, j] = max(max_full[i, j], abs(o[i, j]))


@njit(cache=True)
def _taylor_action(Y, z, degree, pieces, term, nxt):
    """z <- exp(Y) z in place: `pieces` Taylor polynomials of Y / pieces, of `degree`."""
    n = z.size
    for _ in range(pieces):
        for i in range(n):
            term[i] = z[i]
        for k in range(1, degree + 1):
            scale = 1.0 / (pieces * k)
            for i in range(n):
                acc = 0.0
                for j in range(n):
                    acc += Y[i, j] * term[j]
                nxt[i] = acc * scale
            for i in range(n):
                term[i] = nxt[i]
                z[i] += nxt[i]


@njit(cache=True)
def chain(triangular, full_at, z, rig, mod, om_rr, om_mr, om_full, rigid_degree,
          rigid_pieces, phi_terms, e_ptr, e_idx, e_val, phi_val, full_degree,
          full_pieces, substeps, first_step, out):
    """Advance the augmented state z (m,) in place over the chunk's steps; after every
    `substeps`-th step (counted from the run's start, `first_step` the chunk's first)
    the state goes to out[sample] (out: (samples+1, m-1)).

    Triangular steps: rigid exp(om_rr) by its Taylor series (rigid_degree, rigid_pieces),
    modal q' = e^K q + sum_(n < phi_terms) phi_(n+1)(K) om_mr u_n with e^K and the
    phi-functions sparse on one pattern (e_ptr, e_idx; values e_val (nnz,), phi_val
    (phi_terms, nnz)). Other steps: exp(om_full) z (full_degree, full_pieces)."""
    m = z.size
    nm = mod.size
    n_u = max(phi_terms, rigid_degree + 1)
    u = np.zeros((n_u, NR))
    v = np.empty(nm)
    q = np.empty(nm)
    zr = np.empty(NR)
    term = np.empty(m)
    nxt = np.empty(m)
    for s in range(triangular.size):
        if triangular[s]:
            o = om_rr[s]
            for i in range(NR):
                u[0, i] = z[rig[i]]
            for n in range(1, n_u):
                for i in range(NR):
                    acc = 0.0
                    for j in range(NR):
                        acc += o[i, j] * u[n - 1, j]
                    u[n, i] = acc
            if nm:
                w = om_mr[s]
                for i in range(nm):
                    q[i] = 0.0
                for n in range(phi_terms):
                    for i in range(nm):
                        acc = 0.0
                        for j in range(NR):
                            acc += w[i, j] * u[n, j]
                        v[i] = acc
                    for i in range(nm):
                        acc = 0.0
                        for p in range(e_ptr[i], e_ptr[i + 1]):
                            acc += phi_val[n, p] * v[e_idx[p]]
                        q[i] += acc
                for i in range(nm):
                    acc = 0.0
                    for p in range(e_ptr[i], e_ptr[i + 1]):
                        acc += e_val[p] * z[mod[e_idx[p]]]
                    q[i] += acc
            if rigid_pieces == 1:
                fact = 1.0
                for i in range(NR):
                    zr[i] = u[0, i]
                for n in range(1, rigid_degree + 1):
                    fact /= n
                    for i in range(NR):
                        zr[i] += u[n, i] * fact
            else:
                for i in range(NR):
                    zr[i] = u[0, i]
                _taylor_action(o, zr, rigid_degree, rigid_pieces, term[:NR], nxt[:NR])
            for i in range(NR):
                z[rig[i]] = zr[i]
            for i in range(nm):
                z[mod[i]] = q[i]
        else:
            _taylor_action(om_full[full_at[s]], z, full_degree, full_pieces, term, nxt)
        k = first_step + s + 1
        if k % substeps == 0:
            row = k // substeps
            for i in range(m - 1):
                out[row, i] = z[i]


@njit(cache=True)
def derivatives(x, C, ptr, rows, cols, val, F, out):
    """out = x' = A x + b of states x (n, d) from the affine form at their times:
    C (d+1, d+1) the constant matrix, F (K, n) the functions, the basis as sparse lists
    (rows < d, cols <= d; col d is b's)."""
    n, d = x.shape
    for s in range(n):
        for i in range(d):
            acc = C[i, d]
            for j in range(d):
                acc += C[i, j] * x[s, j]
            out[s, i] = acc
        for k in range(ptr.size - 1):
            f = F[k, s]
            if f != 0.0:
                for p in range(ptr[k], ptr[k + 1]):
                    j = cols[p]
                    out[s, rows[p]] += f * val[p] * (x[s, j] if j < d else 1.0)
