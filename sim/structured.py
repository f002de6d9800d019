"""The batch path of `sim.integrate.integrate`: the same Magnus steps, computed in the
structure of their maps.

Each step maps the augmented state z = (x, 1) by exp(Omega) (`sim.magnus`). Two facts
make most of a run cheaper than thirteen-by-thirteen exponentials, and both are checked
on the matrices of every step, not assumed:

- Once the thrust is gone the modes no longer act on the rigid rows (A[rigid, modal] is
  exactly zero with Eqs. (5)-(6) as the paper writes them), and the modal block
  A[modal, modal] is the structure's constant stiffness and damping. X(t) is then block
  lower triangular, [[R(t), 0], [M(t), A_mm]] with the rigid states and the augmented
  constant first, and so is Omega: its rigid block is the rigid model's exponent (5x5),
  its modal block h A_mm exactly (the commutator of a constant block with itself
  vanishes), its coupling block from the blocks alone. So exp(Omega) has the rigid
  block exp(Omega_rr), the modal block exp(h A_mm) (one constant matrix), and the
  coupling applied to the rigid state of the step,

      w = int_0^1 e^((1-s) K) Omega_mr e^(s Omega_rr) z_r ds
        = sum_n phi_(n+1)(K) Omega_mr Omega_rr^n z_r,      K = h A_mm,

  with the phi-functions of exponential integrators (constant matrices, from one
  exponential of a block matrix; Al-Mohy and Higham, SIAM J. Sci. Comput. 33 (2011)
  488, Thm. 2.1). The rigid states are chained first, then the modal ones by the
  constant recurrence q' = e^K q + w. The series in Omega_rr stops where its balanced
  norm's next term is below 2^-53, as `sim.magnus.expm_batch`'s does. The sweep's fast
  path (sweep/fast.py) uses the first fact the same way.
- The chain z_(k+1) = E_k z_k is a linear recurrence: blocks of about sqrt(n) steps are
  advanced together (one matrix product per step, vectorised over the blocks), then
  the block starts are handed over, then every state is one product from its block's
  start (`chain_blocked`; `chain_constant` for the constant modal map).
Steps where either fact fails (the burn, or the full aeroelastic coupling) take the
full exponential. The same steps as the old path, so the same numbers up to rounding
(tests/test_integrate_golden.py: 1e-11 of each state's scale against the d94082e code).

Two implementations of these steps: `structured_solution` takes the compiled one
(`sim.structured_kernel`, from the model's affine form `AttitudeModel.affine_matrices`:
no dense matrices, the exponentials' action on the state instead of the exponentials,
about 4 times faster than the numpy one) where numba and the form are there, and
otherwise `integrate_samples`, the numpy one above (dense matrices, the blocked chains).
"""

from __future__ import annotations

import math
from dataclasses import fields
from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from sim.layout import Layout
from sim.magnus import (
    _C1,
    _C2,
    _COMM,
    BALANCE_LIMIT,
    balance_ratio,
    expm_lean,
    magnus_omega,
    taylor_degree,
    taylor_plan,
)
from sim.model import AttitudeModel, Observation
from sim.moments import Coefficients

Array = NDArray[np.float64]
Index = NDArray[np.int64]

# Steps whose exponents the kernel holds at once: the numpy work per chunk is then small
# beside the arithmetic, and the exponents (at most m^2 + 10 m doubles a step) stay
# near the cache (measured: 1024 to 6000 about equal, 8192 and more slower). The numpy
# path's chunk (its dense matrices) is smaller (measured with bench_simulate.py: 2048
# and 4096 about equal, 1024 and 8192 slower).
CHUNK_STEPS = 4096
NUMPY_CHUNK_STEPS = 2048
SPAN_STEPS = 16384  # steps whose coefficient tables are evaluated in one call
_RIGID = ("pitch", "yaw", "pitch_rate", "yaw_rate")


def state_blocks(layout: Layout) -> tuple[Index, Index]:
    """Indices in the augmented state of the rigid states with the constant (in state
    order), and of the modal ones."""
    rigid = sorted({getattr(layout, n) for n in _RIGID} | {layout.dim})
    modal = sorted(set(range(layout.dim)) - set(rigid))
    return np.array(rigid, dtype=np.int64), np.array(modal, dtype=np.int64)


def chain_blocked(maps: Array, z0: Array) -> Array:
    """States z_k = maps[k-1] ... maps[0] z0 for k = 0..n: (n+1, m), maps (n, m, m).

    Blocks of B ~ sqrt(n) steps: the prefix products within every block at once (B - 1
    batched products), then the n/B block starts one after another, then each state as
    its prefix product times its block's start: about 2 sqrt(n) numpy calls in all."""
    n, m = maps.shape[0], maps.shape[-1]
    out = np.empty((n + 1, m))
    out[0] = z0
    if n == 0:
        return out
    B = max(1, math.isqrt(n))
    nb = -(-n // B)
    padded = np.empty((nb * B, m, m))
    padded[:n] = maps
    padded[n:] = np.eye(m)
    P = padded.reshape(nb, B, m, m).transpose(1, 0, 2, 3)  # P[i, j]: step j B + i
    F = np.empty((B, nb, m, m))
    F[0] = P[0]
    for i in range(1, B):
        np.matmul(P[i], F[i - 1], out=F[i])
    s = np.empty((nb, m))
    s[0] = z0
    for j in range(nb - 1):
        s[j + 1] = F[B - 1, j] @ s[j]
    zs = np.matmul(F, s[None, :, :, None])[..., 0]  # (B, nb, m): after step j B + i
    out[1:] = zs.transpose(1, 0, 2).reshape(nb * B, m)[:n]
    return out


def chain_constant(E: Array, w: Array, q0: Array) -> Array:
    """States q_(k+1) = E q_k + w_k from q0, k = 0..n-1: (n+1, k), E constant (k, k).

    The blocked scheme of `chain_blocked` with the prefix products the powers of E."""
    n, k = w.shape
    out = np.empty((n + 1, k))
    out[0] = q0
    if n == 0:
        return out
    B = max(1, math.isqrt(n))
    nb = -(-n // B)
    W = np.zeros((nb * B, k))
    W[:n] = w
    Wt = W.reshape(nb, B, k).transpose(1, 0, 2)  # Wt[i, j]: step j B + i
    p = np.empty((B, nb, k))  # the states from zero at each block's start
    p[0] = Wt[0]
    Et = E.T
    for i in range(1, B):
        np.matmul(p[i - 1], Et, out=p[i])
        p[i] += Wt[i]
    powers = np.empty((B, k, k))  # E^(i+1)
    powers[0] = E
    for i in range(1, B):
        np.matmul(E, powers[i - 1], out=powers[i])
    s = np.empty((nb, k))
    s[0] = q0
    for j in range(nb - 1):
        s[j + 1] = powers[B - 1] @ s[j] + p[B - 1, j]
    q = np.tensordot(s, powers, axes=([1], [2]))  # (nb, B, k): E^(i+1) s_j
    q += p.transpose(1, 0, 2)
    out[1:] = q.reshape(nb * B, k)[:n]
    return out


def phi_functions(K: Array, count: int) -> tuple[Array, Array]:
    """exp(K) and phi_1(K) .. phi_count(K), phi_j(K) = int_0^1 e^((1-s)K) s^(j-1)/(j-1)! ds,
    as blocks of the exponential of [[K, I, 0, ..], [0, 0, I, ..], .., [0, .., 0]]
    (Al-Mohy and Higham 2011, Thm. 2.1): (k, k) and (count, k, k).

    A K that is block diagonal up to a permutation (the modes: one 2x2 block each) is
    done block by block: functions of K are block diagonal alike, and the block
    matrices' exponentials are (count+1)^3 times smaller than one of the whole K's."""
    from scipy.sparse.csgraph import connected_components

    taylor = _phi_taylor(K, count)
    if taylor is not None:
        return taylor
    n_blocks, label = connected_components(K != 0, directed=True, connection="weak")
    blocks = [np.flatnonzero(label == b) for b in range(n_blocks)]
    E, phi = np.zeros_like(K), np.zeros((count, *K.shape))
    for size in sorted({idx.size for idx in blocks}):  # one batch per block size
        same = [idx for idx in blocks if idx.size == size]
        Eb, phib = _phi_blocks(np.stack([K[np.ix_(idx, idx)] for idx in same]), count)
        for i, idx in enumerate(same):
            E[np.ix_(idx, idx)] = Eb[i]
            phi[:, idx[:, None], idx[None, :]] = phib[i]
    return E, phi


def _phi_taylor(K: Array, count: int) -> tuple[Array, Array] | None:
    """`phi_functions` of a K with balanced 1-norm at most 1 by their Taylor series,
    phi_j(K) = sum_i K^i / (i + j)! (the modal exponent of 1 ms steps: about 0.6), or
    None for a larger K. The series stops where norm^(i+1)/(i+1)! e is below 2^-53 (the
    j = 0 series bounds the others'); balancing is by powers of two, so the sums in
    the unbalanced basis round as they would in the balanced one."""
    M = np.abs(K)
    norm = float(np.max(np.sum(M * balance_ratio(M), axis=0))) if K.size else 0.0
    if norm > 1.0:
        return None
    terms = taylor_degree(max(norm, 1e-300)) + 2  # + 1 for the factor e <= 2^(1.45)
    powers = np.empty((terms + 1, *K.shape))
    powers[0] = np.eye(K.shape[0])
    for i in range(1, terms + 1):
        np.matmul(powers[i - 1], K, out=powers[i])
    coeff = np.array([_INVERSE_FACTORIALS[j : j + terms + 1] for j in range(count + 1)])
    sums = np.tensordot(coeff, powers, axes=1)  # (count + 1, k, k): E, phi_1, ...
    return sums[0].copy(), sums[1:].copy()


def _phi_blocks(K: Array, count: int) -> tuple[Array, Array]:
    """`phi_functions` of a batch of K (b, k, k), each by one exponential of its block
    matrix: (b, k, k) and (b, count, k, k)."""
    b, k = K.shape[0], K.shape[-1]
    Z = np.zeros((b, (count + 1) * k, (count + 1) * k))
    Z[:, :k, :k] = K
    eye = np.eye(k)
    for j in range(count):
        Z[:, j * k : (j + 1) * k, (j + 1) * k : (j + 2) * k] = eye
    E = expm_lean(Z)
    return (E[:, :k, :k].copy(),
            np.stack([E[:, :k, (j + 1) * k : (j + 2) * k] for j in range(count)], axis=1))


def _span(idx: Index) -> slice | Index:
    """`idx` as a slice when it is a contiguous run (a view instead of a gathered copy)."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def _structured_from(X1: Array, X2: Array, rigid: Index, modal: Index) -> int:
    """The first step of the chunk from which on every step is block triangular with the
    chunk's last modal block (0: all of them; len: none)."""
    if modal.size == 0:
        return 0
    # The augmented constant's row is zero by construction: the rigid states' rows only.
    rows, cols = _span(rigid[:-1]), _span(modal)
    K = X2[-1][cols, cols] if isinstance(cols, slice) else X2[-1][np.ix_(modal, modal)]
    if isinstance(rows, slice) and isinstance(cols, slice) and not any(
            X[:, rows, cols].any() or (X[:, cols, cols] != K).any() for X in (X1, X2)):
        return 0  # the whole chunk (after the burn): one pass, no per-step reductions
    bad = np.zeros(X1.shape[0], dtype=bool)
    for X in (X1, X2):
        if isinstance(rows, slice) and isinstance(cols, slice):
            reads, block = X[:, rows, cols], X[:, cols, cols]
        else:
            reads = X[:, rigid[:-1, None], modal[None, :]]
            block = X[:, modal[:, None], modal[None, :]]
        bad |= np.any(reads != 0, axis=(1, 2))
        bad |= np.any(block != K, axis=(1, 2))
    where = np.nonzero(bad)[0]
    return int(where[-1]) + 1 if where.size else 0


class _PhiCache:
    """phi_functions of the modal exponent (one per run: the structure's), for each
    number of terms asked for (the series' degree may change between chunks)."""

    def __init__(self) -> None:
        self._K: bytes | None = None
        self._values: dict[int, tuple[Array, Array]] = {}

    def get(self, K: Array, count: int) -> tuple[Array, Array]:
        E, phi = self.held(K, count)
        return E, phi[:count]

    def held(self, K: Array, count: int) -> tuple[Array, Array]:
        """`get`'s e^K and every phi-function held for it (at least `count` of them)."""
        key = K.tobytes()
        if key != self._K:
            self._K, self._values = key, {}
        # The degree changes between chunks by a term or two: one exponential with a
        # few terms to spare serves them all (phi_j is the same function of K whatever
        # the count; only the rounding of the block exponential differs).
        have = [c for c in self._values if c >= count]
        if not have:
            self._values[count + 2] = phi_functions(K, count + 2)
            have = [count + 2]
        return self._values[min(have)]


def _triangular_steps(X1: Array, X2: Array, h_s: float, z0: Array, rigid: Index,
                      modal: Index, phis: _PhiCache) -> Array:
    """States (n+1, m) over n block-triangular steps from z0 (see the module docstring)."""
    # The rigid columns once (one pass over the chunk's large X), then the blocks from them.
    C1, C2 = X1.take(rigid, axis=2), X2.take(rigid, axis=2)
    R1, R2 = C1.take(rigid, axis=1), C2.take(rigid, axis=1)
    omega_rr = magnus_omega(R1, R2, h_s)
    zr = chain_blocked(expm_lean(omega_rr), z0[rigid])
    out = np.empty((zr.shape[0], z0.size))
    out[:, rigid] = zr
    if modal.size == 0:
        return out
    M1, M2 = C1.take(modal, axis=1), C2.take(modal, axis=1)
    A = X2[-1][np.ix_(modal, modal)]
    # Omega_mr = h/2 (M1 + M2) + sqrt(3)/12 h^2 [X2, X1]_mr, the blocks of the commutator
    # of block-triangular matrices with the constant modal block A.
    omega_mr = M2 @ R1
    omega_mr -= M1 @ R2
    omega_mr += np.matmul(A, M1 - M2)
    omega_mr *= _COMM * h_s**2
    omega_mr += (M1 + M2) * (0.5 * h_s)
    K = (A + A) * (0.5 * h_s)  # as magnus_omega forms the modal block
    ratio = balance_ratio(np.max(np.abs(omega_rr), axis=0))
    norm = float(np.max(np.sum(np.max(np.abs(omega_rr), axis=0) * ratio, axis=0)))
    # The first term left out, phi_(p+2) Omega_mr Omega_rr^(p+1) z_r, is below
    # norm^(p+1)/(p+1)! of the kept ones' scale (||phi_j|| <= e^||K|| / j!).
    degree = taylor_degree(norm)
    E_K, phi = phis.get(K, degree + 1)
    # Steps last for the matrix-vector products: numpy's einsum then runs its inner
    # loop over the steps, faster than over 5- and 8-long rows (measured: about 1.7x).
    o_mr = np.ascontiguousarray(omega_mr.transpose(1, 2, 0))
    o_rr = np.ascontiguousarray(omega_rr.transpose(1, 2, 0))
    u = np.ascontiguousarray(zr[:-1].T)  # the rigid state at each step's start
    w = np.zeros((modal.size, u.shape[1]))
    for j in range(degree + 1):
        w += phi[j] @ np.einsum("ijn,jn->in", o_mr, u)
        if j < degree:
            u = np.einsum("ijn,jn->in", o_rr, u)
    out[:, modal] = chain_constant(E_K, w.T, z0[modal])
    return out


# 1/n! for the phi-functions' Taylor coefficients (a tuple: constant).
_INVERSE_FACTORIALS = tuple(1.0 / math.factorial(n) for n in range(80))

Sparse = tuple[Index, Index, Index, Array]  # CSR-like lists of `sim.structured_kernel`


Span = slice | Index  # indices, as a slice where they are a contiguous run (`_span`)


def _block(M: Array, rows: Span, cols: Span) -> Array:
    """M[..., rows, cols] as a block: a view where both are slices."""
    if isinstance(rows, slice) and isinstance(cols, slice):
        return M[..., rows, cols]
    r = np.arange(M.shape[-2])[rows] if isinstance(rows, slice) else rows
    c = np.arange(M.shape[-1])[cols] if isinstance(cols, slice) else cols
    return M[..., r[:, None], c[None, :]]


def _sparse_blocks(basis: Array, rows: Span, cols: Span) -> Sparse:
    """The basis matrices restricted to rows x cols as one list of nonzeros: pointers
    (K+1,) into block-row, block-column and value arrays."""
    block = _block(basis, rows, cols)
    k, a, b = np.nonzero(block)
    ptr = np.searchsorted(k, np.arange(basis.shape[0] + 1)).astype(np.int64)
    return ptr, a.astype(np.int64), b.astype(np.int64), block[k, a, b]


def _pattern(C: Array, basis: Array, rows: Span, cols: Span) -> NDArray[np.bool_]:
    """Where the block rows x cols of constant + sum_k f_k basis_k can be nonzero."""
    return (_block(C, rows, cols) != 0) | np.any(_block(basis, rows, cols) != 0, axis=0)


def _csr(pattern: Array) -> tuple[Index, Index]:
    """Row pointers and column indices of a boolean (n, n) pattern."""
    rows, cols = np.nonzero(pattern)
    return (np.searchsorted(rows, np.arange(pattern.shape[0] + 1)).astype(np.int64),
            cols.astype(np.int64))


def _balanced_norm(M: Array) -> float:
    """The 1-norm of the balanced M, the largest |entries| of a batch of matrices: it
    bounds each one's balanced norm."""
    from sim.structured_kernel import balanced_norm

    return float(balanced_norm(M, BALANCE_LIMIT))


class _ModalPlan:
    """e^K and the phi-functions of the modal exponent K on one sparse pattern, for the
    kernel (one K per run: the structure's), cached by K and the terms held for it."""

    def __init__(self) -> None:
        self._phis = _PhiCache()
        self._values: dict[tuple[bytes, int], tuple[Index, Index, Array, Array]] = {}

    def get(self, K: Array, count: int) -> tuple[Index, Index, Array, Array]:
        # The pattern and values once per array of phi-functions the cache holds, the
        # first `count` rows handed out. Entries of the other rows' pattern where these
        # are zero add exact zeros in the chain: the same sums.
        E, whole = self._phis.held(K, count)
        key = (K.tobytes(), whole.shape[0])  # the held array, by its number of terms
        if key not in self._values:
            ptr, idx = _csr((E != 0) | np.any(whole != 0, axis=0))
            rows = np.repeat(np.arange(E.shape[0]), np.diff(ptr))
            self._values[key] = (ptr, idx, E[rows, idx].copy(),
                                 np.ascontiguousarray(whole[:, rows, idx]))
        ptr, idx, e_val, phi_val = self._values[key]
        return ptr, idx, e_val, phi_val[:count]


class _KernelForm:
    """An affine form's constant matrix and basis as the kernel takes them: sparse lists
    and structural patterns of the rigid block, the coupling block and the whole matrix,
    and which functions couple the modes into the rigid rows or the modal block (where
    they vanish at both nodes, the step is block lower triangular, exactly)."""

    def __init__(self, C: Array, B: Array, rigid_states: Index, modal_states: Index) -> None:
        rigid, modal = _span(rigid_states), _span(modal_states)  # slices where they can be
        every = slice(0, C.shape[0])
        self.rigid = (_block(C, rigid, rigid), *_sparse_blocks(B, rigid, rigid),
                      _pattern(C, B, rigid, rigid))
        self.coupling_block = (_block(C, modal, rigid), *_sparse_blocks(B, modal, rigid),
                               _pattern(C, B, modal, rigid))
        self.constant = C
        self.whole = _sparse_blocks(B, every, every)
        self.pattern = _pattern(C, B, every, every)
        d = C.shape[0] - 1  # x' = A x + b: the constant rows i < d as CSR, the basis' lists
        c_ptr, c_cols = _csr(C[:d] != 0)
        self.derivatives = (c_ptr, c_cols, C[:d][C[:d] != 0],
                            *_sparse_blocks(B, slice(0, d), every))
        self.Amm = np.ascontiguousarray(_block(C, modal, modal))
        # Where Omega_mr = h/2 (M1 + M2) + c h^2 (M2 R1 - M1 R2 + Amm (M1 - M2)) can be
        # nonzero, from the blocks' patterns (each plane's modes see that plane's states).
        pat_rr, pat_mr = self.rigid[-1], self.coupling_block[-1]
        pat_m = self.Amm != 0
        self.pattern_mr = (pat_mr | ((pat_mr.astype(int) @ pat_rr.astype(int)) > 0)
                           | ((pat_m.astype(int) @ pat_mr.astype(int)) > 0))
        self.coupling = np.flatnonzero(_block(B, rigid, modal).any(axis=(1, 2))
                                       | _block(B, modal, modal).any(axis=(1, 2)))
        self.never_triangular = bool(_block(C, rigid, modal).any())


def _coefficients_part(c: Coefficients, part: slice) -> Coefficients:
    """The coefficients on a slice of their times."""
    return Coefficients(**{f.name: getattr(c, f.name)[part] for f in fields(c)})


def _kernel_solution(model: AttitudeModel, t_s: Array, substeps: int, h_s: float,
                     chunk_steps: int) -> tuple[Array, Observation] | None:
    """`structured_solution` by the compiled kernel from the model's affine form, or None
    when the model has no affine form (its elastic coupling gives none).

    The coefficient tables are evaluated once for a span of SPAN_STEPS steps, at the
    steps' Gauss nodes and the span's sample times together (each evaluation has a
    fixed cost beside its per-point one); the kernel then takes the span a chunk at a
    time, and the samples' accelerations come from the same affine form."""
    from sim import structured_kernel as kernel

    rigid, modal = state_blocks(model.layout)
    m, d = model.layout.dim + 1, model.layout.dim
    n_samples = t_s.size - 1
    out = np.empty((n_samples + 1, m - 1))
    z: Array | None = None
    if n_samples == 0 or t_s[0] != 0.0:
        z = np.append(model.initial_state(), 1.0)
        out[0] = z[:-1]
    plan = _ModalPlan()
    forms: dict[tuple[bytes, bytes], _KernelForm] = {}
    n_steps = n_samples * substeps
    span = max(1, max(SPAN_STEPS, chunk_steps) // substeps) * substeps  # whole samples
    coefficient_parts, xdot_parts = [], []
    for first in range(0, n_steps, span):
        steps = min(span, n_steps - first)
        lo, hi = first // substeps + (1 if first else 0), (first + steps) // substeps
        t0 = np.arange(first, first + steps) * h_s
        c_all = model.coefficients(np.concatenate(  # compiled: the same numbers, faster
            [t0 + _C1 * h_s, t0 + _C2 * h_s, t_s[lo : hi + 1]]), compiled=True)
        aff = model.affine_matrices(c_all)
        if aff is None:
            return None
        if z is None:  # the initial state from the first table's t = 0 (its first sample)
            z = np.append(model.initial_state(coefficients=_coefficients_part(
                c_all, slice(2 * steps, 2 * steps + 1))), 1.0)
            out[0] = z[:-1]
        B, C = aff.basis, aff.constant
        key = (C.tobytes(), B.tobytes())  # the same in every span after the burn
        if key not in forms:
            forms[key] = _KernelForm(C, B, rigid, modal)
        form = forms[key]
        for a in range(0, steps, chunk_steps):
            _kernel_chunk(kernel, form, plan, aff.values, a, steps + a,
                          min(chunk_steps, steps - a), h_s, z, rigid, modal, substeps,
                          first + a, out)
        samples = slice(2 * steps, None)
        coefficient_parts.append(_coefficients_part(c_all, samples))
        xdot = np.empty((d, hi + 1 - lo))  # steps last, then transposed
        kernel.derivatives(np.ascontiguousarray(out[lo : hi + 1].T), *form.derivatives,
                           aff.values, 2 * steps, xdot)
        xdot_parts.append(xdot.T)
    if len(coefficient_parts) == 1:
        c_s, xdot_all = coefficient_parts[0], xdot_parts[0]
    else:
        c_s = Coefficients(**{f.name: np.concatenate([getattr(p, f.name)
                                                      for p in coefficient_parts])
                              for f in fields(Coefficients)})
        xdot_all = np.concatenate(xdot_parts)
    return out, model.observe(t_s, out, coefficients=c_s, derivatives=xdot_all)


def _kernel_chunk(kernel: ModuleType, form: _KernelForm, plan: _ModalPlan, F: Array,
                  at1: int, at2: int, c: int, h_s: float, z: Array, rigid: Index,
                  modal: Index, substeps: int, first_step: int, out: Array) -> None:
    """Advance z over one chunk of c steps, writing the samples it ends to `out`. F (K, N):
    the affine functions of the span, the chunk's step s's at its two Gauss nodes in
    columns at1 + s and at2 + s (read in place: no copies of the chunk's columns)."""
    m, nm = z.size, modal.size
    # Where the coupling functions vanish at both nodes the step is triangular.
    triangular = np.empty(c, dtype=np.bool_)
    full_at = np.empty(c, dtype=np.int64)
    n_full = kernel.step_kinds(F, form.coupling, at1, at2, form.never_triangular,
                               triangular, full_at)
    om_rr = np.empty((c, kernel.NR, kernel.NR))
    om_mr = np.empty((nm, kernel.NR, kernel.padded(c)))  # steps last
    om_full = np.empty((n_full, m, m))
    max_rr, max_full = np.zeros((kernel.NR, kernel.NR)), np.zeros((m, m))
    rigid_degree = rigid_pieces = phi_terms = full_degree = full_pieces = 1
    e_ptr, e_idx = np.zeros(nm + 1, dtype=np.int64), np.zeros(0, dtype=np.int64)
    e_val, phi_val = np.zeros(0), np.zeros((1, 0))
    if n_full < c:
        kernel.omegas_triangular(triangular, h_s, *form.rigid, *form.coupling_block,
                                 form.Amm, form.pattern_mr, F, at1, at2, om_rr, om_mr,
                                 max_rr)
        norm = _balanced_norm(max_rr)
        rigid_degree, rigid_pieces = taylor_plan(norm)
        # The first term left out, phi_(p+2) Omega_mr Omega_rr^(p+1) z_r, is below
        # norm^(p+1)/(p+1)! of the kept ones' scale (||phi_j|| <= e^||K|| / j!).
        phi_terms = taylor_degree(norm) + 1
        if nm:
            Kmm = (form.Amm + form.Amm) * (0.5 * h_s)  # as magnus_omega forms the block
            e_ptr, e_idx, e_val, phi_val = plan.get(Kmm, phi_terms)
    if n_full:
        kernel.omegas_full(triangular, h_s, form.constant, *form.whole, form.pattern, F, at1,
                           at2, om_full, full_at, max_full)
        full_degree, full_pieces = taylor_plan(_balanced_norm(max_full))
    kernel.chain(triangular, full_at, z, rigid, modal, om_rr, om_mr, form.pattern_mr, om_full,
                 rigid_degree, rigid_pieces, phi_terms, e_ptr, e_idx, e_val, phi_val,
                 full_degree, full_pieces, substeps, first_step, out)


def structured_solution(model: AttitudeModel, t_s: Array, substeps: int, h_s: float,
                        chunk_steps: int = CHUNK_STEPS) -> tuple[Array, Observation]:
    """States (n+1, d) at the sample times `t_s` (n+1,), every `substeps`-th Magnus step
    of length `h_s` (s) from the model's initial state, and their observation: by the
    compiled kernel from the model's affine form where numba and the form are there
    (the accelerations from the same form, no dense matrices), else by
    `integrate_samples`."""
    from sim import structured_kernel

    if structured_kernel.COMPILED:
        solved = _kernel_solution(model, t_s, substeps, h_s, chunk_steps)
        if solved is not None:
            return solved
    states = integrate_samples(model, t_s.size - 1, substeps, h_s, chunk_steps)
    return states, model.observe(t_s, states)


def integrate_samples(model: AttitudeModel, n_samples: int, substeps: int, h_s: float,
                      chunk_steps: int = CHUNK_STEPS) -> Array:
    """The states (n_samples+1, d) at every `substeps`-th Magnus step of length `h_s` (s)
    from the model's initial state at t = 0 (step k from t = k h_s). Only the output
    samples are kept: the steps between them live for one chunk (at most
    NUMPY_CHUNK_STEPS)."""
    chunk_steps = min(chunk_steps, NUMPY_CHUNK_STEPS)
    rigid, modal = state_blocks(model.layout)
    z = np.append(model.initial_state(), 1.0)
    out = np.empty((n_samples + 1, z.size - 1))
    out[0] = z[:-1]
    phis = _PhiCache()
    chunk = max(1, chunk_steps // substeps) * substeps  # whole samples per chunk
    n_steps = n_samples * substeps
    for a in range(0, n_steps, chunk):
        c = min(chunk, n_steps - a)
        t0 = np.arange(a, a + c) * h_s
        X = model.augmented_matrices(np.concatenate([t0 + _C1 * h_s, t0 + _C2 * h_s]))
        X1, X2 = X[:c], X[c:]
        split = _structured_from(X1, X2, rigid, modal)
        zs = np.empty((c + 1, z.size))
        if split:
            maps = expm_lean(magnus_omega(X1[:split], X2[:split], h_s))
            zs[: split + 1] = chain_blocked(maps, z)
        else:
            zs[0] = z
        if split < c:
            zs[split:] = _triangular_steps(X1[split:], X2[split:], h_s, zs[split].copy(),
                                           rigid, modal, phis)
        first = a // substeps
        out[first + 1 : first + c // substeps + 1] = zs[substeps::substeps, :-1]
        z = zs[-1]
    return out
