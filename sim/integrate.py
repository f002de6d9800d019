"""Fixed-step integration of x' = A(t) x + b(t): a fourth-order Magnus (exponential) method.

Each step of length h maps the augmented state z = (x, 1) by exp(Omega), with the
two-point Gauss-Legendre Magnus exponent (Blanes, Casas and Ros, "Improved high order
integrators based on the Magnus expansion", BIT 40 (2000), Eq. 4.1):

    Omega = h/2 (X1 + X2) + sqrt(3)/12 h^2 [X2, X1],   X = [[A, b], [0, 0]]

at t + (1/2 -+ sqrt(3)/6) h. It is fourth order, and exact for a constant-coefficient
system whatever the step, which is what a lightly damped oscillator (and later stiff
bending modes) wants: no step-size stability limit and no phase drift from the step.

The same step function serves both paths: `Stepper` advances one output sample at a
time (the real-time emitter pulls samples from it, and its model can be replaced
between steps), and `integrate` computes every step's map at once, vectorised, then
chains them. Both give the same numbers up to rounding.
"""

from __future__ import annotations

import math
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import matrix_balance

from sim.model import AttitudeModel, Observation

Array = NDArray[np.float64]

_C1 = 0.5 - math.sqrt(3.0) / 6.0
_C2 = 0.5 + math.sqrt(3.0) / 6.0
_COMM = math.sqrt(3.0) / 12.0
_TAYLOR_THETA = 0.5  # 1-norm bound after scaling; the degree then follows from the norm
DEFAULT_MAX_STEP_S = 1e-3


def magnus_exponents(model: AttitudeModel, t0_s: Array, h_s: float) -> Array:
    """Omega for steps of length `h_s` starting at each time in `t0_s`: (n, d+1, d+1)."""
    t0 = np.asarray(t0_s, dtype=float)
    X = model.augmented_matrices(np.concatenate([t0 + _C1 * h_s, t0 + _C2 * h_s]))
    n = t0.size
    X1, X2 = X[:n], X[n:]
    return 0.5 * h_s * (X1 + X2) + _COMM * h_s**2 * (X2 @ X1 - X1 @ X2)


def _taylor_degree(norm: float) -> int:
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
    blocks = padded.reshape(n_blocks + 1, s)  # blocks[j, i] = coeff[j s + i]
    E = np.tensordot(blocks[n_blocks], powers[:s], axes=1)
    for j in range(n_blocks - 1, -1, -1):
        E = np.tensordot(blocks[j], powers[:s], axes=1) + powers[s] @ E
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


def expm_batch(X: Array) -> Array:
    """exp of each matrix in X (n, m, m): balanced Taylor series with scaling and squaring.

    One diagonal similarity D (Parlett-Reinsch balancing of the batch's largest |X|)
    evens out rows and columns with different units (angles against rates), which
    shrinks the norm by orders of magnitude; exp(D^-1 X D) = D^-1 exp(X) D. One scaling
    and one degree for the whole batch keep it vectorised: the exponents of one run
    have similar norms.
    """
    if X.size == 0:
        return X.copy()
    # |X_k| <= M elementwise for every k, so the balanced M bounds every balanced norm.
    M = np.max(np.abs(X), axis=0)
    scale = balancing_scale(M)
    ratio = scale[None, :] / scale[:, None]
    norm = float(np.max(np.sum(M * ratio, axis=0)))
    s = max(0, math.ceil(math.log2(norm / _TAYLOR_THETA))) if norm > _TAYLOR_THETA else 0
    Y = X * (ratio / 2.0**s)
    degree = _taylor_degree(min(norm, _TAYLOR_THETA))
    E = _taylor_paterson_stockmeyer(Y, degree)
    for _ in range(s):
        E = E @ E
    return E * ratio.T


def step_maps(model: AttitudeModel, t0_s: Array, h_s: float) -> Array:
    """The augmented one-step maps exp(Omega) for steps starting at `t0_s`."""
    return expm_batch(magnus_exponents(model, t0_s, h_s))


def substeps_for(dt_s: float, max_step_s: float = DEFAULT_MAX_STEP_S) -> int:
    """Number of integration steps per output sample so that none exceeds `max_step_s`."""
    return max(1, math.ceil(dt_s / max_step_s - 1e-9))


class Stepper:
    """Advance a model one output sample at a time (for the real-time loop).

    Sample k is at t0 + k dt (computed from k, never accumulated). Samples are
    computed `lookahead` at a time with the batch machinery (a few us each instead of
    a few hundred one by one) and handed out one by one; `retune` swaps in a model
    with new parameters and drops the samples computed ahead, so the change takes
    effect from the next sample, continuing from the current state. `lookahead=1`
    computes each sample only when asked for; the numbers are the same either way.

    `prefetch=True` computes the next chunk on a worker thread once half the samples
    ahead are used, so the real-time loop does not pay a chunk's cost (about 1-2 ms for
    the elastic model, more than a 1 kHz period) at one sample's deadline: numpy and
    the pacer's sleeps release the GIL. The worker only reads (model, state, index) and
    returns new samples; a retune discards a chunk started before it.
    """

    def __init__(
        self,
        model: AttitudeModel,
        dt_s: float,
        *,
        substeps: int | None = None,
        state: Array | None = None,
        lookahead: int = 32,
        prefetch: bool = False,
    ) -> None:
        if not dt_s > 0:
            raise ValueError(f"dt_s must be positive, got {dt_s}")
        if lookahead < 1:
            raise ValueError(f"lookahead must be >= 1, got {lookahead}")
        self.model = model
        self.dt_s = float(dt_s)
        self.substeps = substeps or substeps_for(dt_s)
        self.lookahead = lookahead
        self.index = 0
        x = model.initial_state() if state is None else np.asarray(state, dtype=float)
        self._z = np.append(x, 1.0)
        self._ahead: list[tuple[Array, Observation]] = []
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="stepper") if prefetch else None
        self._pending: Future[list[tuple[Array, Observation]]] | None = None

    @property
    def t_s(self) -> float:
        """Time of the current sample, s."""
        return self.index * self.dt_s

    @property
    def state(self) -> Array:
        """A copy of the current state vector."""
        return self._z[:-1].copy()

    def observe(self) -> Observation:
        """The current sample."""
        return self.model.observe(np.array([self.t_s]), self._z[None, :-1]).take(0)

    def _chunk(self, model: AttitudeModel, z0: Array, first: int,
               count: int) -> list[tuple[Array, Observation]]:
        """Samples first+1 .. first+count from augmented state z0, newest first. Pure."""
        zs = _propagate(model, z0, first, count, self.dt_s, self.substeps)
        t = (first + 1 + np.arange(count)) * self.dt_s
        obs = model.observe(t, zs[:, :-1])
        return [(zs[i], obs.take(i)) for i in range(count - 1, -1, -1)]

    def _tail(self) -> tuple[Array, int]:
        """Augmented state and index of the last sample computed so far."""
        if self._ahead:
            return self._ahead[0][0], self.index + len(self._ahead)
        return self._z, self.index

    def _collect(self) -> None:
        """Take in the chunk the worker computed (waiting for it if need be)."""
        if self._pending is not None:
            chunk = self._pending.result()
            self._pending = None
            self._ahead[:0] = chunk  # consumed from the end: newest samples in front

    def _extend(self, count: int) -> None:
        """Compute `count` more samples past the last one computed ahead."""
        z0, first = self._tail()
        self._ahead[:0] = self._chunk(self.model, z0, first, count)

    def peek(self, n: int) -> list[Observation]:
        """The next `n` samples, in order, without advancing (a retune discards them)."""
        if len(self._ahead) < n:
            self._collect()
        if len(self._ahead) < n:
            self._extend(max(self.lookahead, n - len(self._ahead)))
        return [self._ahead[-1 - i][1] for i in range(n)]

    def advance(self) -> Observation:
        """Integrate to the next sample and return it."""
        if not self._ahead:
            self._collect()
        if not self._ahead:
            self._extend(self.lookahead)
        z, sample = self._ahead.pop()
        self._z = z
        self.index += 1
        if (self._pool is not None and self._pending is None
                and len(self._ahead) <= self.lookahead // 2):
            z0, first = self._tail()
            self._pending = self._pool.submit(self._chunk, self.model, z0, first,
                                              self.lookahead)
        return sample

    def retune(self, model: AttitudeModel) -> None:
        """Continue from the current state with another model of the same layout."""
        if model.layout != self.model.layout:
            raise ValueError("retune needs a model with the same state layout")
        self.model = model
        self._ahead.clear()
        if self._pending is not None:  # computed with the old model: dropped
            self._pending.cancel()
            self._pending = None

    def close(self) -> None:
        """Stop the prefetch worker (a no-op without prefetch)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self._pending = None


@dataclass(frozen=True)
class Run:
    """A batch run: sample times (s), state vectors, and the observed quantities."""

    model: AttitudeModel
    t_s: Array
    states: Array
    observation: Observation


def _propagate(
    model: AttitudeModel, z0: Array, first: int, count: int, dt_s: float, substeps: int
) -> Array:
    """Augmented states of samples first+1 .. first+count from z0 at sample `first`."""
    h = dt_s / substeps
    k = np.arange(first * substeps, (first + count) * substeps)
    maps = step_maps(model, k * h, h)
    if substeps > 1:  # fold the substeps of each sample into one map
        maps = maps.reshape(count, substeps, *maps.shape[1:])
        folded = maps[:, 0]
        for j in range(1, substeps):
            folded = maps[:, j] @ folded
        maps = folded
    return chain(maps, z0)[1:]


def chain(maps: Array, z0: Array, block: int = 32) -> Array:
    """States z_k = maps[k-1] ... maps[0] z0 for k = 0..n: (n+1, m).

    Also for R runs at once: maps (R, n, m, m) and z0 (R, m) give (R, n+1, m).
    Within blocks of `block` steps the prefix products are formed for all blocks at
    once (log2(block) doubling passes, vectorised); only the hand-over between blocks
    is sequential. A plain loop costs about 1 us a step in numpy overhead.
    """
    lead = maps.shape[:-3]  # () for one run, (R,) for a batch of runs
    n, m = maps.shape[-3], maps.shape[-1]
    out = np.empty((*lead, n + 1, m))
    out[..., 0, :] = z0
    nb = -(-n // block)
    padded = np.broadcast_to(np.eye(m), (*lead, nb * block, m, m)).copy()
    padded[..., :n, :, :] = maps
    P = padded.reshape(*lead, nb, block, m, m)
    shift = 1
    while shift < block:  # Hillis-Steele scan: P[j] <- P[j] P[j - shift]
        P[..., shift:, :, :] = P[..., shift:, :, :] @ P[..., :-shift, :, :]
        shift *= 2
    z = np.asarray(z0)
    for i in range(nb):
        zs = (P[..., i, :, :, :] @ z[..., None, :, None])[..., 0]  # (..., block, m)
        lo = i * block
        hi = min(n, lo + block)
        out[..., lo + 1: hi + 1, :] = zs[..., : hi - lo, :]
        z = zs[..., -1, :]
    return out


def integrate(
    model: AttitudeModel,
    duration_s: float,
    rate_hz: float,
    *,
    substeps: int | None = None,
    chunk_steps: int = 20000,
) -> Run:
    """Integrate from t = 0 to `duration_s`, returning samples at `rate_hz` (both included).

    Step maps are built `chunk_steps` at a time to bound memory on long runs.
    """
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration_s and rate_hz must be positive")
    dt = 1.0 / rate_hz
    n_samples = round(duration_s * rate_hz)
    sub = substeps or substeps_for(dt)
    z = np.append(model.initial_state(), 1.0)
    states = np.empty((n_samples + 1, z.size - 1))
    states[0] = z[:-1]
    done = 0
    if chunk_steps is None:
        m = model.layout.dim + 1
        chunk_steps = max(1000, 2_000_000 // (8 * m * m))
    per_chunk = max(1, chunk_steps // sub)
    while done < n_samples:
        count = min(per_chunk, n_samples - done)
        zs = _propagate(model, z, done, count, dt, sub)
        states[done + 1 : done + count + 1] = zs[:, :-1]
        z = zs[-1]
        done += count
    t = np.arange(n_samples + 1) * dt
    return Run(model, t, states, model.observe(t, states))
