"""The fourth-order Magnus exponent and the matrix exponentials of the integrators.

The exponent of a step (Blanes, Casas and Ros, BIT 40 (2000), Eq. 4.1; see
`sim.integrate`), and its exponential either formed (`expm_batch`: balanced Taylor
series, scaling and squaring, one scaling per batch) or applied to state vectors
(`expm_action`: no matrix formed). Their own module so that both batch paths
(`sim.integrate`, `sim.structured`) and the sweep share one copy.
"""

from __future__ import annotations

import math
from collections.abc import Generator
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import matrix_balance

from sim.phases import run_phases

Array = NDArray[np.float64]

_C1 = 0.5 - math.sqrt(3.0) / 6.0
_C2 = 0.5 + math.sqrt(3.0) / 6.0
_COMM = math.sqrt(3.0) / 12.0
_TAYLOR_THETA = 0.5  # 1-norm bound after scaling; the degree then follows from the norm


def gauss_times(t0_s: Array, h_s: Array) -> Array:
    """The two Gauss-Legendre nodes of each step, interleaved: t0 + c1 h, t0 + c2 h, ...

    `t0_s` and `h_s` (s) are the steps' start times and lengths, (n,) each; (2n,) out.
    """
    return np.stack([t0_s + _C1 * h_s, t0_s + _C2 * h_s], axis=1).reshape(-1)


def magnus_omega(X1: Array, X2: Array, h_s: float | Array, out: Array | None = None,
                 work: Array | None = None) -> Array:
    """The fourth-order Magnus exponent from the augmented matrices at a step's two Gauss
    nodes, X1 and X2 (..., n, m, m): h/2 (X1 + X2) + sqrt(3)/12 h^2 [X2, X1].

    `h_s` is one step length (s) or one per step, (n,). `out` and `work` (both like X1)
    are optional reused buffers: a fresh array per call page-faults when the allocator
    hands freed memory back at once (as dask's workers do by default).
    """
    h: Any = h_s if np.isscalar(h_s) else np.asarray(h_s)[:, None, None]
    out = np.empty_like(X1) if out is None else out
    work = np.empty_like(X1) if work is None else work
    np.matmul(X2, X1, out=out)
    np.matmul(X1, X2, out=work)
    out -= work
    out *= _COMM * h**2
    np.add(X1, X2, out=work)
    work *= 0.5 * h
    out += work
    return out



def taylor_degree(norm: float) -> int:
    """Smallest Taylor degree m whose truncation norm^(m+1)/(m+1)! is below 2^-53."""
    term = norm
    for m in range(1, 30):
        term *= norm / (m + 1)
        if term < 2.0**-53:
            return m
    return 30


def _taylor_paterson_stockmeyer(Y: Array, degree: int) -> Array:
    """sum_k Y^k / k! for k <= degree, with about 2 sqrt(degree) matrix products.

    Paterson and Stockmeyer (SIAM J. Comput. 2 (1973) 60-66): with the powers Y..Y^s
    at hand, the polynomial is a Horner scheme in Y^s whose coefficients are linear
    combinations of those powers.
    """
    s = max(1, math.isqrt(degree))
    powers = np.empty((s + 1, *Y.shape))
    powers[0] = np.eye(Y.shape[-1])
    powers[1] = Y
    for i in range(2, s + 1):
        np.matmul(powers[i - 1], Y, out=powers[i])
    coeff = np.array([1.0 / math.factorial(k) for k in range(degree + 1)])
    n_blocks = degree // s
    padded = np.zeros((n_blocks + 1) * s)
    padded[: degree + 1] = coeff[: (n_blocks + 1) * s]
    blocks = padded.reshape(n_blocks + 1, s, 1)  # blocks[j, i, 0] = coeff[j s + i]
    # np.tensordot(blocks[j], powers[:s], axes=1), as it computes it (the same dot of a
    # (1, s) row and the (s, n n) powers: the same BLAS call, the same bits) without its
    # Python-level shape work, a third of this function's time.
    shape = Y.shape
    flat = powers[:s].reshape(s, -1)
    E = np.dot(blocks[n_blocks].T, flat).reshape(shape)
    for j in range(n_blocks - 1, -1, -1):
        E = np.dot(blocks[j].T, flat).reshape(shape) + powers[s] @ E
    return E


BALANCE_LIMIT = 2.0**64


def balancing_scale(M: Array) -> Array:
    """Parlett-Reinsch balancing factors of a nonnegative matrix, kept within 2^+-64.

    Long after burnout the aerodynamic coefficients decay towards zero and the factors
    grow without bound (1e144 at 30 minutes), until products of them overflow. Any
    diagonal similarity is exact, so clipping only costs a little norm reduction.
    (scipy casts its float permutation array to int: with factors past int64 that
    raises numpy's 'invalid value in cast' warning, which is harmless here.)
    """
    with np.errstate(invalid="ignore"):
        _, (scale, _) = matrix_balance(M, permute=False, separate=True)
    return np.clip(scale, 1.0 / BALANCE_LIMIT, BALANCE_LIMIT)


def balance_ratio(M: Array) -> Array:
    """ratio[i, j] = s_j / s_i of the balancing of |M|: X * ratio is D^-1 X D."""
    scale = balancing_scale(np.abs(M))
    return scale[None, :] / scale[:, None]


def _balanced_scaling(X: Array) -> tuple[Array, int, int]:
    """Balancing ratio, squarings s and Taylor degree of `expm_batch` for the batch X."""
    # |X_k| <= M elementwise for every k, so the balanced M bounds every balanced norm.
    M = np.max(np.abs(X), axis=0)
    ratio = balance_ratio(M)
    norm = float(np.max(np.sum(M * ratio, axis=0)))
    s = max(0, math.ceil(math.log2(norm / _TAYLOR_THETA))) if norm > _TAYLOR_THETA else 0
    return ratio, s, taylor_degree(min(norm, _TAYLOR_THETA))


def expm_batch(X: Array) -> Array:
    """exp of each matrix in X (n, m, m): balanced Taylor series with scaling and squaring.

    One diagonal similarity D (Parlett-Reinsch balancing of the batch's largest |X|)
    evens out rows and columns with different units (angles against rates), which
    shrinks the norm by orders of magnitude; exp(D^-1 X D) = D^-1 exp(X) D. One scaling
    and one degree for the whole batch keep it vectorised: the exponents of one run
    have similar norms.
    """
    return run_phases(expm_phases(X))


# Matrices per phase of the real-time chunk's exponentials (`expm_phases`): 32 13x13
# series and squarings are some 0.1 ms; a multiple of 32 rows, as the chunk's other
# pieces (sim.integrate), though any slicing gives the same numbers (see there).
EXPM_PIECE = 32


def expm_phases(X: Array, piece: int | None = None) -> Generator[None, None, Array]:
    """`expm_batch` in phases: a generator that yields after the scaling, then (with
    `piece`) between slices of `piece` matrices along the batch, and returns exp(X)
    (the real-time chunk runs each phase between two deadlines: sim.lookahead).

    The scaling (balancing, squarings s, degree) is the whole batch's, chosen first;
    each slice then gets the same series, the same s squarings and the same similarity
    as in one call, and numpy's stacked matmul and the series' linear combinations
    compute each matrix from its own entries only, so the slices give the one-call
    numbers bit for bit (tests/test_lookahead_phases.py checks it on random batches).
    `piece` None: the whole batch as one slice, `expm_batch`'s arithmetic."""
    if X.size == 0:
        return X.copy()
    ratio, s, degree = _balanced_scaling(X)
    yield
    n = X.shape[0]
    step = n if piece is None else piece
    scale = ratio / 2.0**s
    E = np.empty_like(X)
    for lo in range(0, n, step):
        Ei = _taylor_paterson_stockmeyer(X[lo:lo + step] * scale, degree)
        for _ in range(s):
            Ei = Ei @ Ei
        np.multiply(Ei, ratio.T, out=E[lo:lo + step])
        if lo + step < n:
            yield
    return E


def _taylor_lean(Y: Array, degree: int) -> Array:
    """`_taylor_paterson_stockmeyer` with the linear combinations of the powers done in
    place (scaled copies and a diagonal add) instead of tensordot and fresh arrays: the
    same polynomial, rounded differently, about half the time for 5x5 and 13x13."""
    n, m = Y.shape[0], Y.shape[-1]
    s = max(1, math.isqrt(degree))
    powers = [Y]
    for _ in range(2, s + 1):
        powers.append(powers[-1] @ Y)
    coeff = [1.0 / math.factorial(k) for k in range(degree + 1)]
    coeff += [0.0] * ((degree // s + 1) * s - len(coeff))
    tmp = np.empty_like(Y)

    def block(j: int, out: Array) -> Array:  # sum_i coeff[j s + i] Y^i, i < s
        if s == 1:
            out.fill(0.0)
        else:
            np.multiply(powers[0], coeff[j * s + 1], out=out)
        for i in range(2, s):
            np.multiply(powers[i - 1], coeff[j * s + i], out=tmp)
            out += tmp
        out.reshape(n, m * m)[:, :: m + 1] += coeff[j * s]
        return out

    E = block(degree // s, np.empty_like(Y))
    acc = np.empty_like(Y)
    for j in range(degree // s - 1, -1, -1):
        np.matmul(powers[s - 1], E, out=acc)
        E, acc = acc, E
        E += block(j, acc)
    return E


def expm_lean(X: Array) -> Array:
    """`expm_batch` (the same balancing, scaling and degree) with `_taylor_lean`: equal
    to rounding, for the batch path, whose numbers need not match the Stepper's bits."""
    if X.size == 0:
        return X.copy()
    ratio, s, degree = _balanced_scaling(X)
    Y = X * (ratio / 2.0**s)
    E = _taylor_lean(Y, degree)
    for _ in range(s):
        E = E @ E
    E *= ratio.T
    return E


# theta_m: the largest norm for which the first neglected Taylor term of exp(Y) v,
# theta^(m+1)/(m+1)!, is below 2^-53 (the same criterion as `taylor_degree`).
_THETA_ACTION = {m: (math.factorial(m + 1) * 2.0**-53) ** (1.0 / (m + 1)) for m in range(4, 41)}


def taylor_plan(norm: float) -> tuple[int, int]:
    """(degree m, pieces s) for exp(Y) v as s Taylor polynomials of Y/s: the first
    neglected term (norm/s)^(m+1)/(m+1)! below 2^-53, with the fewest products s m."""
    best = (math.inf, 4, 1)
    for m, theta in _THETA_ACTION.items():
        s = max(1, math.ceil(norm / theta))
        if s * m < best[0]:
            best = (s * m, m, s)
    return best[1], best[2]


def expm_action(omega: Array, z: Array, norm: float, bufs: tuple[Array, ...] = ()) -> Array:
    """exp(omega[:, :, r]) z[:, r] for every run r, the exponential never formed: omega
    (m, m, R) in a balanced basis, z (m, R), `norm` the largest 1-norm of the omegas (one
    degree for the batch). A Taylor polynomial of matrix-vector products, as in Al-Mohy
    and Higham, SIAM J. Sci. Comput. 33 (2011) 488.

    Runs last: numpy's einsum then runs its inner loop over the runs, several times
    faster for these 5x5 and 13x13 matrices than a stacked matmul (measured). The terms
    and the sum go to reused buffers (`bufs`: three arrays like z, none of them z; the
    result is the third): see `magnus_omega` on why."""
    degree, pieces = taylor_plan(norm)
    Y = omega * (1.0 / pieces) if pieces > 1 else omega
    t0, t1, acc = bufs or (np.empty_like(z), np.empty_like(z), np.empty_like(z))
    for _ in range(pieces):
        np.copyto(acc, z)  # a no-op from the second piece on (z is acc then)
        term = z
        for k in range(1, degree + 1):
            nxt = t1 if term is t0 else t0
            np.einsum("ijr,jr->ir", Y, term, out=nxt)
            nxt *= 1.0 / k
            acc += nxt
            term = nxt
        z = acc
    return z
