"""The structured route's step loop (`sim.structured`), compiled by numba.

The same Magnus steps as `sim.structured`'s numpy path, from the model's affine form
(`sim.model.AffineMatrices`: a constant matrix plus a few scalar functions of time times
constant matrices) instead of dense matrices, in machine code:

- `omegas_triangular`, `omegas_full`: each step's Magnus exponent from the affine form
  at its two Gauss nodes, a tile of steps at a time with the steps innermost (the
  compiler vectorises those loops). A step whose coupling functions (those that write
  the rigid rows' modal columns or the modal block) are zero at both nodes is block
  lower triangular (`sim.structured`'s module docstring): only its rigid 5x5 exponent
  Omega_rr and the coupling block Omega_mr are formed. Any other step (the burn, the
  full aeroelastic coupling) forms the whole exponent.
- `chain`: the states, step after step. A triangular step applies exp(Omega_rr) to the
  rigid state as its Taylor series (u_n = Omega_rr^n z_r), and the modal map as the
  constant recurrence q' = e^K q + sum_n phi_(n+1)(K) Omega_mr u_n; any other step
  applies exp(Omega) to the whole state as a Taylor series in pieces
  (`sim.magnus.expm_action`'s plan). The exponentials are never formed: their action is
  the same to rounding (the series stop where the balanced norm's next term is below
  2^-53, as the numpy path's do; `balanced_norm` gives that norm).
- `derivatives`: x' = A x + b at the output samples, for the observation.

Flat layouts (only here and in `sim.structured`): the rigid block is the four rigid
states and the augmented constant, in state order (`sim.structured.state_blocks`); the
sparse constant matrices are CSR-like (pointer, index, value arrays), built by
`sim.structured` from the affine form.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from sim.jit import COMPILED as COMPILED  # re-exported: sim.structured asks it
from sim.jit import njit  # compiled when numba is there (sim.jit)

Array = NDArray[np.float64]

NR = 5  # the rigid block: pitch, yaw, their rates and the augmented constant
_COMM = math.sqrt(3.0) / 12.0


@njit(cache=True)
def padded(n):
    """A row length >= n for steps-last arrays whose rows are an odd number of cache
    lines apart: rows a power of two apart (chunks of 4096 steps) share the same cache
    sets and evict each other, which doubled the chain's time (measured)."""
    return n + (8 - n) % 16


@njit(cache=True)
def omegas_full(triangular, h, Cff, ff_ptr, ff_a, ff_b, ff_v, pat, F, at1, at2, om_full,
                full_at, max_full):
    """The whole exponent of every step that is not triangular (om_full (n_full, m, m),
    full_at[s]: step s's row), transposed (the chain's products run along its rows).
    F (K, N): the affine functions, step s's at its Gauss nodes in columns at1 + s and
    at2 + s; Cff, ff_* and pat:
    the constant matrix, the basis as sparse lists and where the matrices can be nonzero.
    FULL_TILE steps at a time, the steps innermost, as omegas_triangular. max_full
    (m, m), zero on entry: the largest |entries| (what the series' degree follows from)."""
    m = Cff.shape[0]
    X1 = np.empty((m, m, FULL_TILE))
    X2 = np.empty((m, m, FULL_TILE))
    P = np.empty((m, m, FULL_TILE))
    half = 0.5 * h
    comm = _COMM * h * h
    n = triangular.size
    for t0 in range(0, n, FULL_TILE):
        k = min(FULL_TILE, n - t0)
        tri = triangular[t0:t0 + k]
        if tri.all():
            continue
        _fill_tile(X1, Cff, ff_ptr, ff_a, ff_b, ff_v, pat, F, at1 + t0, k)
        _fill_tile(X2, Cff, ff_ptr, ff_a, ff_b, ff_v, pat, F, at2 + t0, k)
        P[:, :, :k] = 0.0
        _matmul_tile(X2, X1, pat, pat, P, 1.0, k)
        _matmul_tile(X1, X2, pat, pat, P, -1.0, k)
        for s in range(k):
            if tri[s]:
                continue
            t = om_full[full_at[t0 + s]]
            for i in range(m):
                for j in range(m):
                    e = P[i, j, s] * comm
                    if pat[i, j]:
                        e += (X1[i, j, s] + X2[i, j, s]) * half
                    t[j, i] = e
                    max_full[i, j] = max(max_full[i, j], abs(e))


@njit(cache=True)
def step_kinds(F, rows, at1, at2, never, triangular, full_at):
    """Which of a chunk's steps (triangular.size of them) are block lower triangular:
    those where every coupling function (F's rows `rows`) is zero at both Gauss nodes
    (columns at1 + s, at2 + s); none when `never`. full_at[s]: the row of step s's
    whole exponent among the chunk's other steps (-1 before the first). Returns how
    many steps are not triangular."""
    c = triangular.size
    for s in range(c):
        triangular[s] = not never
    for r in rows:  # branch-free over the steps (vectorised); NaN is not zero
        f1, f2 = F[r, at1:at1 + c], F[r, at2:at2 + c]
        for s in range(c):
            triangular[s] = triangular[s] & (f1[s] == 0.0) & (f2[s] == 0.0)
    n_full = 0
    for s in range(c):
        if not triangular[s]:
            n_full += 1
        full_at[s] = n_full - 1
    return n_full


TILE = 128  # steps computed together by omegas_triangular (its arrays stay in cache)
FULL_TILE = 32  # the same for omegas_full (13x13 and more a step)
CHAIN_TILE = 256  # triangular steps chained together (measured: 4096 at once is slower)


@njit(cache=True)
def _fill_tile(out, C, ptr, idx_a, idx_b, val, pat, F, t0, k):
    """out[:, :, s] = C + sum_k F[k, t0 + s] B_k for s < k (B_k as sparse lists) where the
    pattern `pat` says the entry can be nonzero (the others are left: never read)."""
    for i in range(C.shape[0]):
        for j in range(C.shape[1]):
            if not pat[i, j]:
                continue
            o = out[i, j]
            c = C[i, j]
            for s in range(k):
                o[s] = c
    for kk in range(ptr.size - 1):
        f = F[kk, t0:t0 + k]
        for p in range(ptr[kk], ptr[kk + 1]):
            o = out[idx_a[p], idx_b[p]]
            v = val[p]
            for s in range(k):
                o[s] += f[s] * v


@njit(cache=True)
def _matmul_tile(A, B, pat_a, pat_b, out, sign, k):
    """out[:, :, s] += sign A[:, :, s] @ B[:, :, s] for s < k, over the structural
    nonzeros only (pat_a, pat_b: where A and B can be nonzero at all)."""
    for i in range(pat_a.shape[0]):
        for j in range(pat_a.shape[1]):
            if not pat_a[i, j]:
                continue
            a = A[i, j]
            for c in range(pat_b.shape[1]):
                if pat_b[j, c]:
                    b = B[j, c]
                    o = out[i, c]
                    for s in range(k):
                        o[s] += sign * a[s] * b[s]


@njit(cache=True)
def omegas_triangular(triangular, h, Crr, rr_ptr, rr_a, rr_b, rr_v, pat_rr, Cmr, mr_ptr,
                      mr_a, mr_b, mr_v, pat_mr, Amm, pat_om_mr, F, at1, at2, om_rr, om_mr,
                      max_rr):
    """The exponent's blocks for every step, as if triangular (the others' are not used):
    om_rr (n, 5, 5), transposed, and om_mr (nm, 5, >= n), steps last. The blocks' constant
    matrices, bases (sparse lists) and structural patterns: rigid (Crr, rr_*, pat_rr)
    and coupling (Cmr, mr_*, pat_mr); Amm the constant modal block; F (K, N) the affine
    functions, step s's at its Gauss nodes in columns at1 + s and at2 + s; om_mr is written
    where pat_om_mr says it can be nonzero (what the chain reads). Computed TILE steps
    at a time with the steps innermost (vectorised); tiles without a triangular step
    (the burn) are skipped. max_rr (5, 5), zero on entry: the
    largest |om_rr| over the triangular steps."""
    nm = Amm.shape[0]
    n = triangular.size
    R1 = np.empty((NR, NR, TILE))
    R2 = np.empty((NR, NR, TILE))
    P = np.empty((NR, NR, TILE))
    M1 = np.empty((nm, NR, TILE))
    M2 = np.empty((nm, NR, TILE))
    D = np.empty((nm, NR, TILE))
    Q = np.empty((nm, NR, TILE))
    pat_m = Amm != 0.0
    half = 0.5 * h
    comm = _COMM * h * h
    for t0 in range(0, n, TILE):
        k = min(TILE, n - t0)
        tri = triangular[t0:t0 + k]
        if not tri.any():  # a tile of the burn: nothing here is read
            continue
        _fill_tile(R1, Crr, rr_ptr, rr_a, rr_b, rr_v, pat_rr, F, at1 + t0, k)
        _fill_tile(R2, Crr, rr_ptr, rr_a, rr_b, rr_v, pat_rr, F, at2 + t0, k)
        P[:, :, :k] = 0.0
        _matmul_tile(R2, R1, pat_rr, pat_rr, P, 1.0, k)
        _matmul_tile(R1, R2, pat_rr, pat_rr, P, -1.0, k)
        for i in range(NR):
            for j in range(NR):
                p, r1, r2 = P[i, j], R1[i, j], R2[i, j]
                biggest = max_rr[i, j]
                if pat_rr[i, j]:
                    for s in range(k):
                        e = p[s] * comm + (r1[s] + r2[s]) * half
                        p[s] = e
                        if tri[s]:
                            biggest = max(biggest, abs(e))
                else:  # R1 = R2 = 0 here: the commutator alone
                    for s in range(k):
                        e = p[s] * comm
                        p[s] = e
                        if tri[s]:
                            biggest = max(biggest, abs(e))
                max_rr[i, j] = biggest
        for s in range(k):
            o = om_rr[t0 + s]
            for i in range(NR):
                for j in range(NR):
                    o[j, i] = P[i, j, s]
        if nm == 0:
            continue
        _fill_tile(M1, Cmr, mr_ptr, mr_a, mr_b, mr_v, pat_mr, F, at1 + t0, k)
        _fill_tile(M2, Cmr, mr_ptr, mr_a, mr_b, mr_v, pat_mr, F, at2 + t0, k)
        Q[:, :, :k] = 0.0
        _matmul_tile(M2, R1, pat_mr, pat_rr, Q, 1.0, k)
        _matmul_tile(M1, R2, pat_mr, pat_rr, Q, -1.0, k)
        for i in range(nm):
            for j in range(NR):
                if not pat_mr[i, j]:
                    continue
                d, m1, m2 = D[i, j], M1[i, j], M2[i, j]
                for s in range(k):
                    d[s] = m1[s] - m2[s]
        for i in range(nm):  # + Amm (M1 - M2), Amm constant
            for r in range(nm):
                if pat_m[i, r]:
                    a = Amm[i, r]
                    for c in range(NR):
                        if pat_mr[r, c]:
                            q, d = Q[i, c], D[r, c]
                            for s in range(k):
                                q[s] += a * d[s]
        for i in range(nm):  # only where Omega_mr can be nonzero (the chain reads no more)
            for j in range(NR):
                if not pat_om_mr[i, j]:
                    continue
                q, m1, m2 = Q[i, j], M1[i, j], M2[i, j]
                o = om_mr[i, j, t0:t0 + k]
                if pat_mr[i, j]:
                    for s in range(k):
                        o[s] = q[s] * comm + (m1[s] + m2[s]) * half
                else:
                    for s in range(k):
                        o[s] = q[s] * comm


@njit(cache=True)
def _taylor_action(YT, z, degree, pieces, term, nxt):
    """z <- exp(Y) z in place for an augmented exponent Y (last row zero): `pieces` Taylor
    polynomials of Y / pieces, of `degree`.
    YT is Y transposed: each product is a sum of Y's columns (the inner loop runs along
    a row of YT, contiguous, and the compiler vectorises it)."""
    n = z.size
    # Y is an augmented exponent: its last row is zero, so every term but the first has
    # a zero last entry and Y's last column acts in the first product only.
    for _ in range(pieces):
        for i in range(n):
            term[i] = z[i]
        for k in range(1, degree + 1):
            scale = 1.0 / (pieces * k)
            for i in range(n):
                nxt[i] = 0.0
            # Four columns a pass, added one after another as before (the same sums):
            # a quarter of the passes' loads and stores of nxt, each of which waited for
            # the one before (the burn's 13x13 actions about 14 % faster).
            jn = n if k == 1 else n - 1
            j = 0
            while j + 4 <= jn:
                t0, t1 = term[j] * scale, term[j + 1] * scale
                t2, t3 = term[j + 2] * scale, term[j + 3] * scale
                r0, r1, r2, r3 = YT[j], YT[j + 1], YT[j + 2], YT[j + 3]
                for i in range(n - 1):
                    nxt[i] = (((nxt[i] + r0[i] * t0) + r1[i] * t1) + r2[i] * t2) + r3[i] * t3
                j += 4
            while j < jn:
                t = term[j] * scale
                row = YT[j]
                for i in range(n - 1):
                    nxt[i] += row[i] * t
                j += 1
            for i in range(n):
                term[i] = nxt[i]
                z[i] += nxt[i]


@njit(cache=True)
def _rigid_run(z, rig, om_rr, start, stop, rigid_degree, rigid_pieces, U, ZR, term, nxt):
    """The rigid states over the triangular steps start..stop-1: ZR[s] after step s, and
    U[n, :, s] = om_rr[s]^n z_r at its start (n < U.shape[0])."""
    n_u = U.shape[0]
    zr = np.empty(NR)
    for i in range(NR):
        zr[i] = z[rig[i]]
    # Indices from 0 (start sliced off): numba then knows them non-negative and drops
    # its negative-index wraparound from the stores.
    Us, Zs, Os = U[:, :, start:stop], ZR[start:stop], om_rr[start:stop]
    for s in range(stop - start):
        o = Os[s]
        # u_n in scalars (registers): through an array, every product waited for the
        # store of the one before (the recursion is serial in n). The same sums in the
        # same order as the array version: each entry from 0.0, j ascending.
        x0, x1, x2, x3, x4 = zr[0], zr[1], zr[2], zr[3], zr[4]
        Us[0, 0, s], Us[0, 1, s], Us[0, 2, s], Us[0, 3, s], Us[0, 4, s] = x0, x1, x2, x3, x4
        fact = 1.0
        # o is om_rr transposed: u_n = sum_j column j u_(n-1)_j. The augmented row of
        # om_rr is zero, so u_n's last entry is too from n = 1 on: the products run over
        # the four rigid states (and the constant's column once, at n = 1).
        for n in range(1, n_u):
            y0 = 0.0
            y1 = 0.0
            y2 = 0.0
            y3 = 0.0
            y0 += o[0, 0] * x0
            y1 += o[0, 1] * x0
            y2 += o[0, 2] * x0
            y3 += o[0, 3] * x0
            y0 += o[1, 0] * x1
            y1 += o[1, 1] * x1
            y2 += o[1, 2] * x1
            y3 += o[1, 3] * x1
            y0 += o[2, 0] * x2
            y1 += o[2, 1] * x2
            y2 += o[2, 2] * x2
            y3 += o[2, 3] * x2
            y0 += o[3, 0] * x3
            y1 += o[3, 1] * x3
            y2 += o[3, 2] * x3
            y3 += o[3, 3] * x3
            if n == 1:
                y0 += o[4, 0] * x4
                y1 += o[4, 1] * x4
                y2 += o[4, 2] * x4
                y3 += o[4, 3] * x4
            x0, x1, x2, x3, x4 = y0, y1, y2, y3, 0.0
            Us[n, 0, s], Us[n, 1, s], Us[n, 2, s], Us[n, 3, s], Us[n, 4, s] = y0, y1, y2, y3, 0.0
            if rigid_pieces == 1 and n <= rigid_degree:  # z_r += u_n / n!, n ascending
                fact /= n
                zr[0] += y0 * fact
                zr[1] += y1 * fact
                zr[2] += y2 * fact
                zr[3] += y3 * fact
                zr[4] += 0.0 * fact
        if rigid_pieces != 1:
            _taylor_action(o, zr, rigid_degree, rigid_pieces, term, nxt)
        for i in range(NR):
            Zs[s, i] = zr[i]


@njit(cache=True)
def _modal_forcing(om_mr, pat_om_mr, U, start, stop, phi_terms, e_ptr, e_idx, phi_val, V,
                   W):
    """W[:, s] = sum_(n < phi_terms) phi_(n+1)(K) om_mr[:, :, s] U[n, :, s] over the steps
    start..stop-1, the steps innermost (steps-last arrays: the compiler vectorises the
    loops over 0..len, whose indices it knows are not negative)."""
    nm = W.shape[0]
    k = stop - start
    for i in range(nm):
        w = W[i, start:stop]
        for s in range(k):
            w[s] = 0.0
    for n in range(phi_terms):
        for i in range(nm):
            v = V[i, start:stop]
            for s in range(k):
                v[s] = 0.0
            for j in range(NR):
                if not pat_om_mr[i, j]:  # structurally zero (the other plane's states)
                    continue
                o = om_mr[i, j, start:stop]
                u = U[n, j, start:stop]
                for s in range(k):
                    v[s] += o[s] * u[s]
        for i in range(nm):
            w = W[i, start:stop]
            for p in range(e_ptr[i], e_ptr[i + 1]):
                c = phi_val[n, p]
                v = V[e_idx[p], start:stop]
                for s in range(k):
                    w[s] += c * v[s]


@njit(cache=True)
def chain(triangular, full_at, z, rig, mod, om_rr, om_mr, pat_om_mr, om_full, rigid_degree,
          rigid_pieces, phi_terms, e_ptr, e_idx, e_val, phi_val, full_degree,
          full_pieces, substeps, first_step, out):
    """Advance the augmented state z (m,) in place over the chunk's steps; after every
    `substeps`-th step (counted from the run's start, `first_step` the chunk's first)
    the state goes to out[sample] (out: (samples+1, m-1)).

    Triangular steps, a run of them at a time: the rigid chain exp(om_rr) by its Taylor
    series (rigid_degree, rigid_pieces), keeping u_n = om_rr^n z_r; then the modal
    forcing w = sum_(n < phi_terms) phi_(n+1)(K) om_mr u_n of every step of the run
    (om_mr (nm, 5, n) steps-last, pat_om_mr (nm, 5) where it can be nonzero); then
    q' = e^K q + w. e^K and the phi-functions are
    sparse on one pattern (e_ptr, e_idx; values e_val (nnz,), phi_val (phi_terms, nnz)).
    Other steps: exp(om_full) z (full_degree, full_pieces)."""
    m = z.size
    nm = mod.size
    n = triangular.size
    n_u = max(phi_terms, rigid_degree + 1)
    ns = padded(n)
    U = np.empty((n_u, NR, ns))
    ZR = np.empty((n, NR))
    V = np.empty((nm, ns))
    W = np.empty((nm, ns))
    q = np.empty(nm)
    q2 = np.empty(nm)
    term = np.empty(m)
    nxt = np.empty(m)
    start = 0
    while start < n:
        if not triangular[start]:
            _taylor_action(om_full[full_at[start]], z, full_degree, full_pieces, term, nxt)
            _emit(z, first_step + start + 1, substeps, out)
            start += 1
            continue
        stop = start + 1  # a run of triangular steps, at most CHAIN_TILE (in cache)
        while stop < n and triangular[stop] and stop - start < CHAIN_TILE:
            stop += 1
        _rigid_run(z, rig, om_rr, start, stop, rigid_degree, rigid_pieces, U, ZR,
                   term[:NR], nxt[:NR])
        if nm:
            _modal_forcing(om_mr, pat_om_mr, U, start, stop, phi_terms, e_ptr, e_idx,
                           phi_val, V, W)
        for i in range(nm):
            q[i] = z[mod[i]]
        for s in range(start, stop):
            for i in range(nm):
                acc = W[i, s]
                for p in range(e_ptr[i], e_ptr[i + 1]):
                    acc += e_val[p] * q[e_idx[p]]
                q2[i] = acc
            for i in range(nm):
                q[i] = q2[i]
            step = first_step + s + 1
            if step % substeps == 0:
                row = out[step // substeps]
                for i in range(nm):
                    row[mod[i]] = q[i]
                for i in range(NR - 1):  # the augmented constant (last) is not output
                    row[rig[i]] = ZR[s, i]
        for i in range(nm):
            z[mod[i]] = q[i]
        for i in range(NR):
            z[rig[i]] = ZR[stop - 1, i]
        start = stop


@njit(cache=True)
def _emit(z, step, substeps, out):
    """After the run's `step`-th step: the state to its sample's row, if it ends one."""
    if step % substeps == 0:
        row = step // substeps
        for i in range(z.size - 1):
            out[row, i] = z[i]


@njit(cache=True)
def derivatives(xT, c_ptr, c_cols, c_val, ptr, rows, cols, val, F, at, outT):
    """outT = x' = A x + b, steps last: states xT (d, n), outT (d, n), from the affine
    form at their times: the constant matrix's rows i < d as CSR (c_ptr, c_cols, c_val;
    column d is b's), F (K, N) the functions (sample s's in column at + s) and the basis
    as sparse lists (rows < d, cols <= d). The loops run over the samples (vectorised)."""
    d, n = xT.shape
    for i in range(d):
        o = outT[i]
        for s in range(n):
            o[s] = 0.0
        for p in range(c_ptr[i], c_ptr[i + 1]):
            j, v = c_cols[p], c_val[p]
            if j < d:
                x = xT[j]
                for s in range(n):
                    o[s] += v * x[s]
            else:
                for s in range(n):
                    o[s] += v
    for k in range(ptr.size - 1):
        f = F[k, at:at + n]
        for p in range(ptr[k], ptr[k + 1]):
            j, v = cols[p], val[p]
            o = outT[rows[p]]
            if j < d:
                x = xT[j]
                for s in range(n):
                    o[s] += f[s] * v * x[s]
            else:
                for s in range(n):
                    o[s] += f[s] * v


@njit(cache=True)
def balanced_norm(M, limit):
    """The 1-norm of D^-1 M D for a nonnegative M (k, k), D from Parlett and Reinsch's
    balancing by powers of two (Numer. Math. 13 (1969) 293; as LAPACK's gebal without
    permutations), its factors kept within [1/limit, limit] (`sim.magnus.balancing_scale`
    on why). Any D gives a valid bound on the norms of the matrices M bounds; this one
    makes it small. In machine code: scipy's call costs more than the rest of a chunk's
    planning."""
    k = M.shape[0]
    B = M.copy()
    scale = np.ones(k)
    converged = False
    while not converged:
        converged = True
        for i in range(k):
            c = 0.0
            r = 0.0
            for j in range(k):
                if j != i:
                    c += B[j, i]
                    r += B[i, j]
            if c == 0.0 or r == 0.0:
                continue
            g = r / 2.0
            f = 1.0
            s = c + r
            while c < g and f < limit:
                f *= 2.0
                c *= 4.0
            g = r * 2.0
            while c >= g and f > 1.0 / limit:
                f /= 2.0
                c /= 4.0
            if (c + r) / f < 0.95 * s and 1.0 / limit <= scale[i] * f <= limit:
                converged = False
                scale[i] *= f
                for j in range(k):
                    B[i, j] /= f
                    B[j, i] *= f
    norm = 0.0
    for j in range(k):
        col = 0.0
        for i in range(k):
            col += B[i, j]
        norm = max(norm, col)
    return norm
