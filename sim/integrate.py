"""Fixed-step integration of x' = A(t) x + b(t): a fourth-order Magnus (exponential) method.

Each step of length h maps the augmented state z = (x, 1) by exp(Omega), with the
two-point Gauss-Legendre Magnus exponent (Blanes, Casas and Ros, "Improved high order
integrators based on the Magnus expansion", BIT 40 (2000), Eq. 4.1):

    Omega = h/2 (X1 + X2) + sqrt(3)/12 h^2 [X2, X1],   X = [[A, b], [0, 0]]

at t + (1/2 -+ sqrt(3)/6) h. It is fourth order, and exact for a constant-coefficient
system whatever the step, which is what a lightly damped oscillator (and later stiff
bending modes) wants: no step-size stability limit and no phase drift from the step.

The same steps serve both paths: `Stepper` advances one output sample at a time (the
real-time emitter pulls samples from it, and its model can be replaced between steps;
full exponentials, chained per chunk of samples), and `integrate` computes a chunk of
steps' maps at once, by default with the Stepper's arithmetic (bit for bit its
numbers), or with `method="structured"` in the structure the maps have
(`sim.structured`: after the burn the modes no longer act on the rigid rows, so most
steps need only the rigid 5x5 exponential and a constant modal map; a compiled step
loop, `sim.structured_kernel`), about 10 times faster for the elastic model and equal
up to rounding (tests/test_integrate_golden.py).
The exponent and the exponentials live in `sim.magnus`.

The Monte Carlo sweep builds on the same pieces, with its
specialisations as parameters rather than copies: a model axis (`integrate_models`,
`chain`), steps of varying length (`gauss_times`, `magnus_omega` with an array of step
lengths and reused buffers), the substep fold (`fold_substeps`), the batched static
modal start (`static_modal_start`), and the exponential either formed (`expm_batch`,
scaling and squaring) or applied to the state vectors (`expm_action`, no matrix formed).
"""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from dataclasses import dataclass, fields
from functools import partial
from typing import TypeVar, cast

import numpy as np
from numpy.typing import NDArray

# The exponent and the exponentials live in sim.magnus; re-exported here, where the
# sweep and the tests have always found them.
from sim.lookahead import ChunkJob, ChunkResult, LookAheadBuffer, hand_out, run_phases
from sim.magnus import _C1, _C2, EXPM_PIECE, expm_batch, expm_phases, magnus_omega
from sim.magnus import BALANCE_LIMIT as BALANCE_LIMIT
from sim.magnus import balance_ratio as balance_ratio
from sim.magnus import balancing_scale as balancing_scale
from sim.magnus import expm_action as expm_action
from sim.magnus import gauss_times as gauss_times
from sim.model import AttitudeModel, Layout, Observation
from sim.moments import Coefficients
from sim.structured import CHUNK_STEPS, structured_solution

EXACT_CHUNK_STEPS = 20000  # the exact route's chunk (its maps: 8 (m+1)^2 bytes a step)

Array = NDArray[np.float64]
T = TypeVar("T")

DEFAULT_MAX_STEP_S = 1e-3


def magnus_exponents(model: AttitudeModel, t0_s: Array, h_s: float) -> Array:
    """Omega for steps of length `h_s` starting at each time in `t0_s`: (n, d+1, d+1)."""
    t0 = np.asarray(t0_s, dtype=float)
    X = model.augmented_matrices(_step_nodes(t0, h_s))
    n = t0.size
    return magnus_omega(X[:n], X[n:], h_s)


def _step_nodes(t0_s: Array, h_s: float) -> Array:
    """Both Gauss nodes of steps starting at `t0_s`: the first nodes, then the second."""
    return np.concatenate([t0_s + _C1 * h_s, t0_s + _C2 * h_s])


def step_maps(model: AttitudeModel, t0_s: Array, h_s: float) -> Array:
    """The augmented one-step maps exp(Omega) for steps starting at `t0_s`."""
    return expm_batch(magnus_exponents(model, t0_s, h_s))


def substeps_for(dt_s: float, max_step_s: float = DEFAULT_MAX_STEP_S) -> int:
    """Number of integration steps per output sample so that none exceeds `max_step_s`."""
    return max(1, math.ceil(dt_s / max_step_s - 1e-9))


def fold_substeps(maps: Array, substeps: int) -> Array:
    """The maps of each output sample from those of its substeps: (..., count * substeps,
    m, m) -> (..., count, m, m), later substeps multiplied on the left."""
    if substeps == 1:
        return maps
    *lead, n, m, _ = maps.shape
    steps = maps.reshape(*lead, n // substeps, substeps, m, m)
    folded = steps[..., 0, :, :]
    for j in range(1, substeps):
        folded = steps[..., j, :, :] @ folded
    return folded


def static_modal_start(X0: Array, x: Array, layout: Layout, scale: float = 1.0) -> Array:
    """Modal coordinates in static equilibrium at t = 0, for R runs at once: the rows
    q'' = 0 of x' = A x + b solved for q. `X0` (R, d+1, d+1) are the runs' augmented
    matrices at t = 0, `x` (R, d) their states with the rigid entries set; returns q
    (R, n_modes) times `scale` (`AttitudeModel.initial_state` for one run)."""
    d = layout.dim
    rows = np.arange(layout.modal_rate.start, layout.modal_rate.stop)
    cols = np.arange(layout.modal.start, layout.modal.stop)
    rhs = -(np.einsum("rij,rj->ri", X0[:, rows, :d], x) + X0[:, rows, d])
    q = np.linalg.solve(X0[:, rows[:, None], cols[None, :]], rhs[..., None])[..., 0]
    return q * scale


# Pieces of a real-time chunk's phases (Stepper._chunk; sim.lookahead), each a bounded
# share of the chunk so that no phase grows with it: at 4 kHz no phase fits a period,
# and each one delays the samples after it by its length. Each piece's arithmetic is
# elementwise or matrix by matrix, so it is the one call's on those rows; the pieces
# are multiples of 32 rows (the last excepted), so that a vectorised loop or a BLAS
# kernel meets the rows in the same lanes as in one call (tests/test_lookahead_phases.py
# checks the numbers). About 0.1-0.2 ms of CPU each on the project's VM at 128 samples a
# chunk (benchmarks/bench_phases.py).
COEFF_PIECE = 384  # times per coefficient table (a call's fixed cost is most of it)
STEP_PIECE = 128  # steps per phase of the augmented matrices, and of the exponents
CHAIN_GROUP = 2  # blocks of `chain` (32 steps each) per phase
OBSERVE_PIECE = 64  # samples per two phases of the observation (fixed cost: most of each)


def _coefficient_rows(c: Coefficients, lo: int, hi: int) -> Coefficients:
    """The coefficients of times lo..hi of `c` (views)."""
    return Coefficients(*[getattr(c, f.name)[lo:hi] for f in fields(c)])


def _joined(parts: list[T]) -> T:
    """Dataclass records of (n_i,) arrays (Coefficients, Observation) joined along
    their samples (the one record itself when there is one)."""
    if len(parts) == 1:
        return parts[0]
    return type(parts[0])(*[np.concatenate([getattr(p, f.name) for p in parts])
                            for f in fields(parts[0])])  # type: ignore[arg-type]


class Stepper(LookAheadBuffer):
    """Advance a model one output sample at a time (for the real-time loop).

    Sample k is at t0 + k dt (computed from k, never accumulated). Samples are
    computed `lookahead` at a time with the batch machinery (a few us each instead of
    a few hundred one by one) and handed out one by one (sim.lookahead); `retune` swaps
    in a model with new parameters and drops the samples computed ahead, so the change
    takes effect from the next sample, continuing from the current state. `lookahead=1`
    computes each sample only when asked for; the numbers are the same either way.

    `prefetch=True` lets the real-time loop compute the next chunk in phases in its
    slack (`work`, sim.lookahead) once half the samples ahead are used, so that no
    sample's deadline pays a whole chunk (2-4 ms for the elastic model, more than a
    1 kHz period); a retune discards a chunk under way.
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
        self.model = model
        self.dt_s = float(dt_s)
        self.substeps = substeps or substeps_for(dt_s)
        x = model.initial_state() if state is None else np.asarray(state, dtype=float)
        # _z: the augmented state [x, 1] of the current sample (the maps are affine).
        self._start_buffer(np.append(x, 1.0), lookahead=lookahead, prefetch=prefetch)

    @property
    def state(self) -> Array:
        """A copy of the current state vector."""
        return self._z[:-1].copy()

    def observe(self) -> Observation:
        """The current sample."""
        return self.model.observe(np.array([self.t_s]), self._z[None, :-1]).take(0)

    def _chunk(self, model: AttitudeModel, z0: Array, first: int, count: int
               ) -> Generator[None, None, ChunkResult]:
        """Samples first+1 .. first+count from augmented state z0 (the chunk newest
        first, and their Observation), in phases (sim.lookahead) of bounded size (the
        pieces above): the steps of `_propagate` for one model, then the observation,
        the same arithmetic element by element, so the same numbers bit for bit. The
        coefficient tables of the steps' Gauss nodes and of the samples' times are one
        table (each time's coefficients are its own: the numbers of separate calls, for
        one call's fixed cost). Pure."""
        substeps = self.substeps
        h = self.dt_s / substeps
        k = cast(Array, np.arange(first * substeps, (first + count) * substeps))
        n = k.size
        t = (first + 1 + np.arange(count)) * self.dt_s
        times = np.concatenate([_step_nodes(k * h, h), t])  # first nodes, second, samples
        tables = []
        for lo in range(0, times.size, COEFF_PIECE):
            tables.append((yield from model.coefficient_phases(times[lo:lo + COEFF_PIECE])))
            yield
        c = _joined(tables)
        # `magnus_exponents`, STEP_PIECE steps at a time: both nodes' matrices, then
        # their exponents (written into one array for the batch's exponentials).
        omega = np.empty((n, z0.size, z0.size))
        for lo in range(0, n, STEP_PIECE):
            hi = min(n, lo + STEP_PIECE)
            X1 = model.augmented_matrices(times[lo:hi], coefficients=_coefficient_rows(c, lo, hi))
            yield
            X2 = model.augmented_matrices(times[n + lo:n + hi],
                                          coefficients=_coefficient_rows(c, n + lo, n + hi))
            yield
            magnus_omega(X1, X2, h, out=omega[lo:hi])
            yield
        maps = yield from expm_phases(omega, EXPM_PIECE)
        if substeps > 1:
            yield
            maps = fold_substeps(maps, substeps)
        yield
        zs = (yield from chain_phases(maps, z0, group=CHAIN_GROUP))[1:]
        yield
        x = zs[:, :-1]
        d = x.shape[1]
        pieces = []
        for lo in range(0, count, OBSERVE_PIECE):  # `observe`, in two phases a piece
            hi = min(count, lo + OBSERVE_PIECE)
            ct = _coefficient_rows(c, 2 * n + lo, 2 * n + hi)
            X = model.augmented_matrices(t[lo:hi], coefficients=ct)
            xdot = np.einsum("nij,nj->ni", X[:, :d, :d], x[lo:hi]) + X[:, :d, d]  # as there
            yield
            pieces.append(model.observe(t[lo:hi], x[lo:hi], coefficients=ct, derivatives=xdot))
            yield
        obs = _joined(pieces)
        return (yield from hand_out(zs, obs)), obs

    def _chunk_job(self) -> ChunkJob:
        # Bound to the model of now: a chunk under way keeps it through a retune.
        return partial(self._chunk, self.model)

    def retune(self, model: AttitudeModel) -> None:
        """Continue from the current state with another model of the same layout."""
        if model.layout != self.model.layout:
            raise ValueError("retune needs a model with the same state layout")
        self.model = model
        self._drop_ahead()


@dataclass(frozen=True)
class AttitudeSolution:
    """A batch run: sample times (s), state vectors, and the observed quantities."""

    model: AttitudeModel
    t_s: Array
    states: Array
    observation: Observation


def _propagate(
    model: AttitudeModel | Sequence[AttitudeModel], z0: Array, first: int, count: int,
    dt_s: float, substeps: int,
) -> Array:
    """Augmented states of samples first+1 .. first+count from z0 at sample `first`.

    One model (z0 (m,), out (count, m)), or a sequence of R models of one layout (z0
    (R, m), out (R, count, m)): their exponents exponentiated together (one scaling for
    the batch), then chained with a model axis."""
    h = dt_s / substeps
    k = cast(Array, np.arange(first * substeps, (first + count) * substeps))
    if np.ndim(z0) == 1:
        return chain(fold_substeps(step_maps(model, k * h, h), substeps), z0)[1:]  # type: ignore[arg-type]
    models: Sequence[AttitudeModel] = model  # type: ignore[assignment]
    m = z0.shape[-1]
    omega = np.concatenate([magnus_exponents(mod, k * h, h) for mod in models])
    maps = expm_batch(omega).reshape(len(models), count * substeps, m, m)
    return chain(fold_substeps(maps, substeps), z0)[:, 1:]


def chain(maps: Array, z0: Array, block: int = 32) -> Array:
    """States z_k = maps[k-1] ... maps[0] z0 for k = 0..n: (n+1, m).

    Also for R runs at once: maps (R, n, m, m) and z0 (R, m) give (R, n+1, m).
    Within blocks of `block` steps the prefix products are formed for all blocks at
    once (log2(block) doubling passes, vectorised); only the hand-over between blocks
    is sequential. A plain loop costs about 1 us a step in numpy overhead.
    """
    return run_phases(chain_phases(maps, z0, block))


def chain_phases(maps: Array, z0: Array, block: int = 32, group: int | None = None
                 ) -> Generator[None, None, Array]:
    """`chain` in phases: the blocks' prefix products and their hand-over `group` blocks
    at a time (all at once if None), yielding between groups. A block's products are
    formed from its own maps only (the same products, matrix by matrix, whichever
    blocks are stacked with it), and the hand-over runs in block order: the same
    numbers as one call."""
    lead = maps.shape[:-3]  # () for one run, (R,) for a batch of runs
    n, m = maps.shape[-3], maps.shape[-1]
    out = np.empty((*lead, n + 1, m))
    out[..., 0, :] = z0
    nb = -(-n // block)
    padded = np.broadcast_to(np.eye(m), (*lead, nb * block, m, m)).copy()
    padded[..., :n, :, :] = maps
    P = padded.reshape(*lead, nb, block, m, m)
    per = nb if group is None else group
    z = np.asarray(z0)
    for g in range(0, nb, per):
        Q = P[..., g:g + per, :, :, :]
        shift = 1
        while shift < block:  # Hillis-Steele scan: Q[j] <- Q[j] Q[j - shift]
            Q[..., shift:, :, :] = Q[..., shift:, :, :] @ Q[..., :-shift, :, :]
            shift *= 2
        for i in range(g, min(nb, g + per)):
            zs = (P[..., i, :, :, :] @ z[..., None, :, None])[..., 0]  # (..., block, m)
            lo = i * block
            hi = min(n, lo + block)
            out[..., lo + 1: hi + 1, :] = zs[..., : hi - lo, :]
            z = zs[..., -1, :]
        if g + per < nb:
            yield
    return out


def initial_augmented(model: AttitudeModel) -> Array:
    """The augmented initial state z0 = (x0, 1) of `model`."""
    return np.append(model.initial_state(), 1.0)


INTEGRATION_METHODS = ("exact", "structured")


def integrate(
    model: AttitudeModel,
    duration_s: float,
    rate_hz: float,
    *,
    substeps: int | None = None,
    chunk_steps: int | None = None,
    method: str = "exact",
) -> AttitudeSolution:
    """Integrate from t = 0 to `duration_s`, returning samples at `rate_hz` (both included).

    `method`:
    - ``"exact"`` (the default): the Stepper's arithmetic, full exponentials chained per
      chunk, so the states equal the real-time path's (`burnout run`) bit for bit and
      every run of the same seed gives the same numbers as before issue 17.
    - ``"structured"``: the same Magnus steps in the structure of their maps
      (`sim.structured`: after the burn the modes no longer act on the rigid rows, so
      most steps need only the rigid 5x5 exponential and a constant modal map; compiled
      by numba), about 10 times faster for the elastic model once its kernels are
      compiled and cached; the same numbers up to rounding (within
      1e-11 of each state's scale, tests/test_integrate_golden.py), not bit for bit.

    Steps are taken `chunk_steps` at a time (memory stays bounded on long runs beyond
    the output itself).
    """
    if method not in INTEGRATION_METHODS:
        raise ValueError(f"method must be one of {INTEGRATION_METHODS}, not {method!r}")
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration_s and rate_hz must be positive")
    dt = 1.0 / rate_hz
    n_samples = round(duration_s * rate_hz)
    sub = substeps or substeps_for(dt)
    t = cast(Array, np.arange(n_samples + 1) * dt)
    if method == "structured":
        states, observation = structured_solution(model, t, sub, dt / sub,
                                                  chunk_steps or CHUNK_STEPS)
        return AttitudeSolution(model, t, states, observation)
    per_chunk = max(1, (chunk_steps or EXACT_CHUNK_STEPS) // sub)
    z = initial_augmented(model)
    states = np.empty((n_samples + 1, model.layout.dim))
    states[0] = z[:-1]
    done = 0
    while done < n_samples:
        count = min(per_chunk, n_samples - done)
        zs = _propagate(model, z, done, count, dt, sub)
        states[done + 1 : done + count + 1] = zs[:, :-1]
        z = zs[-1]
        done += count
    return AttitudeSolution(model, t, states, model.observe(t, states))


def integrate_models(
    models: Sequence[AttitudeModel],
    duration_s: float,
    rate_hz: float,
    *,
    substeps: int | None = None,
    chunk_steps: int = 20000,
    max_chunk_bytes: int | None = None,
    batched: bool = True,
) -> list[AttitudeSolution]:
    """`integrate` of several models of one state layout, vectorised over the runs.

    Per time chunk: the Magnus exponents of every run, one `expm_batch` over all of
    them, the substeps folded, every run chained at once. A chunk holds at most
    `chunk_steps` steps per run and, if given, `max_chunk_bytes` of step maps over all
    runs. The same numbers as `integrate` of each model up to rounding (the exponentials'
    scaling is chosen per batch). `batched=False`: one model, exactly `integrate`.
    """
    if not batched:
        if len(models) != 1:
            raise ValueError("batched=False takes one model")
        return [integrate(models[0], duration_s, rate_hz, substeps=substeps,
                          chunk_steps=chunk_steps)]  # the exact route
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration_s and rate_hz must be positive")
    if not models:
        return []
    layout = models[0].layout
    if any(mod.layout != layout for mod in models):
        raise ValueError("integrate_models needs models of one state layout")
    dt = 1.0 / rate_hz
    n_samples = round(duration_s * rate_hz)
    sub = substeps or substeps_for(dt)
    R, m = len(models), layout.dim + 1
    per_chunk = max(1, chunk_steps // sub)
    if max_chunk_bytes is not None:
        per_chunk = max(1, min(chunk_steps // sub, max_chunk_bytes // (8 * m * m * sub * R)))
    z = np.stack([initial_augmented(mod) for mod in models])
    states = np.empty((R, n_samples + 1, m - 1))
    states[:, 0] = z[:, :-1]
    done = 0
    while done < n_samples:
        count = min(per_chunk, n_samples - done)
        zs = _propagate(models, z, done, count, dt, sub)
        states[:, done + 1 : done + count + 1] = zs[:, :, :-1]
        z = zs[:, -1]
        done += count
    t = cast(Array, np.arange(n_samples + 1) * dt)
    return [AttitudeSolution(mod, t, states[r], mod.observe(t, states[r]))
            for r, mod in enumerate(models)]


# The names before issue 16 ("run" meant several things): the same objects, for callers
# and for benchmarks that load older modules beside these.
Run = AttitudeSolution
integrate_runs = integrate_models
