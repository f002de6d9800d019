"""Comparison metrics of a recorded and a simulated gyro trace on a common time base.

Per axis (x = roll, y, z transverse; rad/s):
- ``rms_residual_rad_s``: sqrt(mean((rec - sim)^2)) over the samples where both exist;
- ``peak_rad_s``: max |value| of each trace;
- ``dominant_hz``: the frequency of the largest short-time spectrum bin (Hann window
  of `segment_s`, DC excluded) on a uniform resampling of the trace, per segment (a
  series) and its median over the segments that carry a signal (gaps, flat and quiet
  segments ignored);
- ``zero_crossing_hz``: `sim.analysis.oscillation_frequency_hz` at the middle of the
  trace (full periods between zero crossings).
Coning envelope: for rate traces, the running maximum (`sim.analysis.running_max`,
window `envelope_window_s`) of the transverse body-rate magnitude sqrt(gy^2 + gz^2)
in rad/s; for angle traces (a ``total_angle_deg`` channel) the running maximum of the
total angle in deg. ``first_exceed_s``: the first time the envelope exceeds the
threshold (default 5 deg for angles, the paper's +-5 deg spec; for rates the default
5 deg/s = 0.0873 rad/s is a transverse-rate level of our choosing, not the paper's spec).
Exo cone (`ExoConeReading`, issue 13): where the recorded log reaches vacuum, the cone
half-angle atan(I w_t / (Ixx p)) from the gyro's body-frame rates, beside the
simulation's; else why it was not reached (see `exo_cone_reading`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field

import numpy as np
from numpy.typing import NDArray

from sim.analysis import oscillation_frequency_hz, running_max
from telemetry.trace import Trace

Array = NDArray[np.float64]
AXES = ("x", "y", "z")
SPEC_DEG = 5.0


def rms(x: Array) -> float:
    """Root mean square of the finite values (NaN when none)."""
    v = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan


def peak(x: Array) -> float:
    """Largest finite |x| (NaN when none)."""
    v = np.abs(x[np.isfinite(x)])
    return float(v.max()) if v.size else math.nan


def uniform(t_s: Array, y: Array, gap_periods: float = 2.5) -> tuple[Array, Array]:
    """(t, y) on a uniform grid at the median sample period: linear interpolation, NaN
    across gaps. Already uniform data (steps within 1 % of the median) comes back as
    is; a gap is a step beyond `gap_periods` times the larger of the median and the 95th
    percentile step. The grid holds at most 4x the samples (plus 4096): a long gap
    lowers the grid rate rather than the memory bound."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    if t.size < 3:
        return t, v
    d = np.diff(t)
    dt = float(np.median(d))
    if dt <= 0:
        return t, v
    if np.all(np.abs(d - dt) <= 0.01 * dt):
        return t, v
    span = float(t[-1] - t[0])
    dt = max(dt, span / (4 * t.size + 4096))
    grid = t[0] + np.arange(int(span / dt) + 1) * dt
    ok = np.isfinite(v)
    if np.count_nonzero(ok) < 2:
        return grid, np.full(grid.size, np.nan)
    tt, vv = t[ok], v[ok]
    out = np.interp(grid, tt, vv)
    j = np.clip(np.searchsorted(tt, grid), 1, tt.size - 1)
    # A gap is long against the usual longest step (95th percentile), not the median:
    # a bursty logger's regular long step is no gap.
    out[(tt[j] - tt[j - 1]) > gap_periods * max(dt, float(np.percentile(d, 95)))] = np.nan
    return grid, out


def dominant_frequency(t_s: Array, y: Array, segment_s: float = 0.5,
                       min_signal: float = 0.1) -> tuple[Array, Array]:
    """(segment centre times s, frequency Hz of the largest non-DC short-time spectrum bin).

    The series is first put on a uniform grid (`uniform`): an FFT of samples taken at
    uneven times reads a wrong frequency. Hann-windowed segments of `segment_s`, half
    overlapping, each mean-removed. NaN for a segment without signal: one that spans a
    gap (missing samples), is flat, or whose RMS is under `min_signal` times the 90th
    percentile of the segments' RMS (a quiet stretch's noise peak is no oscillation of
    the flight). Computed a block of segments at a time, so memory stays bounded on
    hour-long records.
    """
    t, yv = uniform(t_s, y)
    fs = 1.0 / float(np.median(np.diff(t)))
    nper = max(8, min(len(t), round(segment_s * fs), 1 << 16))
    step = max(1, nper // 2)
    finite = np.isfinite(yv)
    v = np.where(finite, yv - (np.nanmean(yv) if finite.any() else 0.0), 0.0)
    # Zero padding to 8x the segment interpolates the spectrum: the peak is read on a
    # grid finer than 1/segment_s (its resolution is still about 1/segment_s).
    nfft = 1 << (8 * nper - 1).bit_length()
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    low = f < 1.0 / segment_s  # DC and its window leakage: a trim, not an oscillation
    frames = np.lib.stride_tricks.sliding_window_view(v, nper)[::step]  # a view, no copy
    holes = np.lib.stride_tricks.sliding_window_view(~finite, nper)[::step]
    win = np.hanning(nper + 2)[1:-1]
    out = np.empty(frames.shape[0])
    seg_rms = np.empty(frames.shape[0])
    tol = 1e-12 * max(1.0, float(np.abs(v).max()) if v.size else 1.0)
    for i0 in range(0, frames.shape[0], 256):
        block = frames[i0:i0 + 256]
        block = block - block.mean(axis=1, keepdims=True)
        seg_rms[i0:i0 + len(block)] = np.sqrt(np.mean(block * block, axis=1))
        mag = np.abs(np.fft.rfft(block * win, nfft, axis=1))
        mag[:, low] = 0.0
        best = np.argmax(mag, axis=1)
        fb = f[best]
        fb[mag[np.arange(len(best)), best] <= tol] = np.nan  # no oscillation
        fb[holes[i0:i0 + 256].any(axis=1)] = np.nan  # a gap: no spectrum to read
        out[i0:i0 + len(best)] = fb
    ok = np.isfinite(out)
    if ok.any():
        ref = float(np.percentile(seg_rms[ok], 90))
        out[seg_rms < min_signal * ref] = np.nan
    centres = t[0] + (np.arange(frames.shape[0]) * step + nper / 2) / fs
    return centres, out


def spectrogram(t_s: Array, y: Array, segment_s: float = 0.5, max_frames: int = 600,
                max_bins: int = 512) -> tuple[Array, Array, Array]:
    """(frame centre times s, frequencies Hz, power (bins x frames)) of `y` on a uniform
    grid (`uniform`): Hann segments of `segment_s`, at most `max_frames` of them spread
    over the trace and `max_bins` frequency rows (adjacent bins max-pooled), so its size
    is fixed whatever the length of the log. Gaps read as zero."""
    t, v = uniform(t_s, y)
    fs = 1.0 / float(np.median(np.diff(t)))
    nper = int(max(8, min(len(t), round(segment_s * fs), 1 << 14)))
    v = np.nan_to_num(v - (np.nanmean(v) if np.isfinite(v).any() else 0.0))
    n_frames = max(1, min(max_frames, len(v) - nper + 1))
    starts = np.linspace(0, len(v) - nper, n_frames).astype(np.int64)
    win = np.hanning(nper + 2)[1:-1]
    power = np.empty((nper // 2 + 1, n_frames))
    for i0 in range(0, n_frames, 64):
        idx = starts[i0:i0 + 64, None] + np.arange(nper)
        seg = v[idx]
        seg = (seg - seg.mean(axis=1, keepdims=True)) * win
        power[:, i0:i0 + 64] = (np.abs(np.fft.rfft(seg, axis=1)) ** 2).T
    f = np.fft.rfftfreq(nper, 1.0 / fs)
    if f.size > max_bins:
        k = -(-f.size // max_bins)
        m = f.size // k * k
        power = power[:m].reshape(m // k, k, n_frames).max(axis=1)
        f = f[:m].reshape(m // k, k)[:, 0]
    centres: Array = t[0] + (starts + nper / 2) / fs
    return centres, f.astype(float), power


def coning_envelope(trace: Trace, window_s: float = 0.5, angle: bool | None = None
                    ) -> tuple[Array, str]:
    """(envelope, unit): total angle deg for angle traces, transverse rate rad/s else.
    `angle` forces one or the other (None: angle when the trace has it)."""
    if angle is None:
        angle = "total_angle_deg" in trace.channels
    if angle:
        return running_max(trace.t_s, trace.channels["total_angle_deg"], window_s), "deg"
    gy = trace.channels.get("gyro_y_rad_s")
    gz = trace.channels.get("gyro_z_rad_s")
    if gy is None or gz is None:
        return np.full(len(trace), np.nan), "rad/s"
    mag = np.hypot(np.nan_to_num(gy), np.nan_to_num(gz))
    return running_max(trace.t_s, mag, window_s), "rad/s"


def first_exceed(t_s: Array, envelope: Array, threshold: float) -> float | None:
    """First time (s) `envelope` > `threshold`, else None."""
    i = np.nonzero(envelope > threshold)[0]
    return float(t_s[i[0]]) if i.size else None


@dataclass(frozen=True)
class AxisMetrics:
    """One gyro axis (rad/s, Hz)."""

    rms_residual_rad_s: float | None
    peak_recorded_rad_s: float
    peak_simulated_rad_s: float | None
    dominant_recorded_hz: float
    dominant_simulated_hz: float | None
    zero_crossing_recorded_hz: float
    zero_crossing_simulated_hz: float | None


@dataclass(frozen=True)
class Metrics:
    """Everything `burnout replay` reports; `offset_s` etc. describe the alignment."""

    axes: dict[str, AxisMetrics]
    envelope_unit: str
    envelope_threshold: float
    first_exceed_recorded_s: float | None
    first_exceed_simulated_s: float | None
    envelope_peak_recorded: float
    envelope_peak_simulated: float | None
    alignment: dict[str, object] = field(default_factory=dict)
    samples: int = 0
    warnings: list[str] = field(default_factory=list)
    source: dict[str, str] = field(default_factory=dict)  # file, choice, absolute start
    outside_band: dict[str, float] = field(default_factory=dict)  # axis -> fraction
    window_s: tuple[float, float] | None = None  # compared window, simulation time base
    exo_cone: dict[str, object] = field(default_factory=dict)  # ExoConeReading's fields

    def to_json(self) -> str:
        """JSON with NaN written as null."""
        def clean(o: object) -> object:
            if isinstance(o, float) and not math.isfinite(o):
                return None
            if isinstance(o, dict):
                return {k: clean(v) for k, v in o.items()}
            return o

        return json.dumps(clean(asdict(self)), indent=2, sort_keys=True)

    def table(self) -> str:
        """A fixed-width text table, one row per axis, then the envelope lines."""
        def f(v: float | None, fmt: str = ".4f") -> str:
            return "-" if v is None or not math.isfinite(v) else format(v, fmt)

        rows = [f"{'axis':<5}{'rms resid rad/s':>16}{'peak rec':>10}{'peak sim':>10}"
                f"{'f dom rec':>10}{'f dom sim':>10}{'f zc rec':>10}{'f zc sim':>10}"]
        for ax, m in self.axes.items():
            rows.append(f"{ax:<5}{f(m.rms_residual_rad_s):>16}{f(m.peak_recorded_rad_s):>10}"
                        f"{f(m.peak_simulated_rad_s):>10}{f(m.dominant_recorded_hz, '.2f'):>10}"
                        f"{f(m.dominant_simulated_hz, '.2f'):>10}"
                        f"{f(m.zero_crossing_recorded_hz, '.2f'):>10}"
                        f"{f(m.zero_crossing_simulated_hz, '.2f'):>10}")
        u = self.envelope_unit
        rows.append(f"coning envelope ({u}): peak recorded {f(self.envelope_peak_recorded)}, "
                    f"simulated {f(self.envelope_peak_simulated)}; first above "
                    f"{self.envelope_threshold:g} {u}: recorded "
                    f"{f(self.first_exceed_recorded_s, '.3f')} s, simulated "
                    f"{f(self.first_exceed_simulated_s, '.3f')} s")
        if self.exo_cone:
            rows.append(str(self.exo_cone.get("summary", "")))
        if self.outside_band:
            rows.append("outside the simulated 5-95 % band: " + ", ".join(
                f"{ax} {f(100 * v if math.isfinite(v) else v, '.1f')} %"
                for ax, v in self.outside_band.items()))
        return "\n".join(rows)

    def report(self) -> str:
        """The full text: source and choice, alignment with its confidence, the compared
        window, the table, and every warning (one line each, never cut)."""
        a = self.alignment
        lines = []
        if self.source:
            lines.append(f"recorded: {self.source.get('file', '')} "
                         f"({self.source.get('format', '')})")
            if self.source.get("choice"):
                lines.append(f"  used: {self.source['choice']}")
            if self.source.get("time_origin_utc"):
                lines.append(f"  log start (absolute): {self.source['time_origin_utc']} "
                             f"(Unix {self.source.get('time_origin_unix_s')} s); times are "
                             "relative to it")
        if a:
            off = float(a.get("offset_s", 0.0))  # type: ignore[arg-type]
            conf = float(a.get("confidence", math.nan))  # type: ignore[arg-type]
            lines.append(f"alignment: {a.get('method')}, offset {off:+.4f} s, confidence "
                         f"{conf:.3f}" + (f"; {a['detail']}" if a.get("detail") else ""))
        if self.window_s:
            lines.append(f"compared window: {self.window_s[0]:.3f} .. {self.window_s[1]:.3f} s "
                         f"({self.samples} samples)")
        lines.append(self.narrow_table())
        lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)

    def narrow_table(self) -> str:
        """The per-axis figures in two tables under 50 columns (a side panel's width), then
        the envelope and band lines."""
        def f(v: float | None, fmt: str = ".4f") -> str:
            return "-" if v is None or not math.isfinite(v) else format(v, fmt)

        rows = [f"{'axis':<5}{'rms resid':>11}{'peak rec':>10}{'peak sim':>10}  (rad/s)"]
        rows += [f"{ax:<5}{f(m.rms_residual_rad_s):>11}{f(m.peak_recorded_rad_s):>10}"
                 f"{f(m.peak_simulated_rad_s):>10}" for ax, m in self.axes.items()]
        rows.append(f"{'axis':<5}{'f dom rec':>10}{'f dom sim':>10}{'f zc rec':>10}"
                    f"{'f zc sim':>10}  (Hz)")
        rows += [f"{ax:<5}{f(m.dominant_recorded_hz, '.2f'):>10}"
                 f"{f(m.dominant_simulated_hz, '.2f'):>10}"
                 f"{f(m.zero_crossing_recorded_hz, '.2f'):>10}"
                 f"{f(m.zero_crossing_simulated_hz, '.2f'):>10}" for ax, m in self.axes.items()]
        rows += self.table().splitlines()[1 + len(self.axes):]
        return "\n".join(rows)


def _zc(t: Array, y: Array) -> float:
    ok = np.isfinite(y)
    if np.count_nonzero(ok) < 4:
        return math.nan
    tt, yy = t[ok], y[ok]
    mid = 0.5 * (tt[0] + tt[-1])
    return oscillation_frequency_hz(tt, yy, mid, window_s=min(1.0, tt[-1] - tt[0]))


def _median(x: Array) -> float:
    """Median over the segments with a signal (NaN ones ignored); NaN when none."""
    v = x[np.isfinite(x)]
    return float(np.median(v)) if v.size else math.nan


def compare(recorded: Trace, simulated: Trace | None, *, segment_s: float = 0.5,
            envelope_window_s: float = 0.5, threshold: float | None = None,
            alignment: dict[str, object] | None = None, warnings: list[str] | None = None,
            source: dict[str, str] | None = None,
            outside_band: dict[str, float] | None = None,
            exo_cone: ExoConeReading | None = None) -> Metrics:
    """Metrics of `recorded` (and against `simulated`, on the same time base) per axis.
    `exo_cone`: the exo-cone reading of the whole recording (see `exo_cone_reading`);
    None: read from these traces when the simulated one names its scenario."""
    if simulated is not None and not np.array_equal(recorded.t_s, simulated.t_s):
        raise ValueError("compare() needs both traces on one time base (see align.resample)")
    t = recorded.t_s
    axes = {}
    for ax in AXES:
        name = f"gyro_{ax}_rad_s"
        if name not in recorded.channels:
            continue
        r = recorded.channels[name]
        s = simulated.channels.get(name) if simulated is not None else None
        fr = _median(dominant_frequency(t, r, segment_s)[1]) if len(t) > 8 else math.nan
        axes[ax] = AxisMetrics(
            rms_residual_rad_s=rms(r - s) if s is not None else None,
            peak_recorded_rad_s=peak(r),
            peak_simulated_rad_s=peak(s) if s is not None else None,
            dominant_recorded_hz=fr,
            dominant_simulated_hz=(_median(dominant_frequency(t, s, segment_s)[1])
                                   if s is not None and len(t) > 8 else None),
            zero_crossing_recorded_hz=_zc(t, r),
            zero_crossing_simulated_hz=_zc(t, s) if s is not None else None,
        )
    # Angles only when both traces have them: a recorded gyro has rates alone.
    angle = "total_angle_deg" in recorded.channels and (
        simulated is None or "total_angle_deg" in simulated.channels)
    env_r, unit = coning_envelope(recorded, envelope_window_s, angle)
    thr = threshold if threshold is not None else (SPEC_DEG if unit == "deg"
                                                   else math.radians(SPEC_DEG))
    env_s = (coning_envelope(simulated, envelope_window_s, angle)[0]
             if simulated is not None else None)
    exo = exo_cone if exo_cone is not None else exo_cone_reading(recorded, simulated)
    return Metrics(
        axes=axes, envelope_unit=unit, envelope_threshold=thr,
        first_exceed_recorded_s=first_exceed(t, env_r, thr),
        first_exceed_simulated_s=first_exceed(t, env_s, thr) if env_s is not None else None,
        envelope_peak_recorded=peak(env_r),
        envelope_peak_simulated=peak(env_s) if env_s is not None else None,
        alignment=dict(alignment or {}), samples=len(t), warnings=list(warnings or []),
        source=dict(source or {}), outside_band=dict(outside_band or {}),
        window_s=(float(t[0]), float(t[-1])) if len(t) else None,
        exo_cone=asdict(exo) | {"summary": exo.summary()})


# ------------------------------------------------------------------------------ exo cone

EXO_WINDOW_S = 5.0  # the cone is read over this span from the predicted vacuum time
FREE_FALL_M_S2 = 0.5  # axial specific force below this: no thrust, no drag (vacuum)


@dataclass(frozen=True)
class ExoConeReading:
    """The recorded (and simulated) exo-atmospheric cone half-angle, deg.

    reached: whether the recording gets there: it covers [vacuum_s, vacuum_s +
    EXO_WINDOW_S] on the simulation's time base (t = 0 at burnout) and, where it has an
    accelerometer, its axial specific force there is below FREE_FALL_M_S2 (in vacuum
    nothing but gravity acts, which an accelerometer does not sense; thrust, drag or a
    parachute read more). vacuum_s: the simulated vehicle's `sim.coning.predict_vacuum_s`
    (restoring and damping moments below 1e-4 of their burnout values), NaN if unknown.
    recorded_deg / simulated_deg: atan(I |w_t| / (Ixx |p|)) of the median transverse
    and roll rates over the window (a torque-free symmetric spinner keeps both constant
    in the body frame, so this is its cone exactly), I and Ixx the simulated vehicle's;
    NaN where not reached or not simulated that long. reason: why not, or the criterion.
    """

    reached: bool
    vacuum_s: float
    window_s: tuple[float, float] | None
    recorded_deg: float
    simulated_deg: float
    reason: str

    def summary(self) -> str:
        """One line for the report."""
        if not self.reached:
            return f"exo cone: not reached in the recording ({self.reason})"
        sim = ("-" if not math.isfinite(self.simulated_deg) else f"{self.simulated_deg:.2f} deg")
        w = self.window_s or (math.nan, math.nan)
        return (f"exo cone {w[0]:.1f}..{w[1]:.1f} s: recorded {self.recorded_deg:.2f} deg, "
                f"simulated {sim} ({self.reason})")


def gyro_cone_deg(trace: Trace, t0_s: float, t1_s: float, ixx_kg_m2: float,
                  itrans_kg_m2: float, offset_s: float = 0.0) -> float:
    """atan(I median|w_t| / (Ixx median|p|)) in deg over t0_s <= t + offset_s <= t1_s from
    the trace's body-frame gyro (x the roll axis, rad/s); NaN without samples there."""
    t = trace.t_s + offset_s
    ch = trace.channels
    if not all(f"gyro_{a}_rad_s" in ch for a in AXES):
        return math.nan
    sel = (t >= t0_s) & (t <= t1_s)
    gx, gy, gz = (ch[f"gyro_{a}_rad_s"][sel] for a in AXES)
    ok = np.isfinite(gx) & np.isfinite(gy) & np.isfinite(gz)
    if np.count_nonzero(ok) < 2:
        return math.nan
    wt = float(np.median(np.hypot(gy[ok], gz[ok])))
    p = float(np.median(np.abs(gx[ok])))
    return math.degrees(math.atan2(itrans_kg_m2 * wt, ixx_kg_m2 * p))


def vehicle_of(simulated: Trace | None) -> tuple[float, float, float] | None:
    """(predicted vacuum time s, Ixx, I kg m^2) of the vehicle of the scenario a simulated
    trace names in its metadata (what `burnout simulate` and `replay --scenario` write);
    None when it names none that loads."""
    if simulated is None or "scenario" not in simulated.metadata:
        return None
    from sim.coning import predict_vacuum_s
    from sim.errors import InputError
    from sim.model import build_model
    from sim.scenario import Scenario
    from sim.vehicle import load_vehicle

    try:
        sc = Scenario(**json.loads(simulated.metadata["scenario"]))
        vehicle = load_vehicle(simulated.metadata.get("vehicle_file") or sc.vehicle)
        model = build_model(vehicle, sc)
    except (TypeError, ValueError, InputError, OSError):
        return None
    tv = predict_vacuum_s(lambda t: model.coefficients(t).stiffness_n_m_rad,
                          lambda t: model.coefficients(t).damping_n_m_s_rad)
    return tv, vehicle.ixx_kg_m2, vehicle.iyy_kg_m2


def exo_cone_reading(recorded: Trace, simulated: Trace | None, *, offset_s: float = 0.0,
                     vehicle: tuple[float, float, float] | None = None) -> ExoConeReading:
    """The exo cone of `recorded` (its times + `offset_s` on the simulation's time base)
    beside `simulated`'s. `vehicle` (vacuum time, Ixx, I) defaults to `vehicle_of`."""
    info = vehicle if vehicle is not None else vehicle_of(simulated)
    nan = math.nan
    if info is None:
        return ExoConeReading(False, nan, None, nan, nan, "no simulated vehicle to predict "
                              "vacuum and the inertia ratio from")
    tv, ixx, itrans = info
    if not math.isfinite(tv):
        return ExoConeReading(False, tv, None, nan, nan, "the vehicle's aerodynamic moments "
                              "never fall below 1e-4 of their burnout values")
    t0, t1 = tv, tv + EXO_WINDOW_S
    t_end = float(recorded.t_s[-1]) + offset_s if len(recorded) else -math.inf
    if t_end < t1:
        return ExoConeReading(False, tv, None, nan, nan,
                              f"the log ends {t_end:.1f} s after burnout; vacuum at {tv:.1f} s "
                              f"and {EXO_WINDOW_S:g} s of it needed")
    criterion = f"by time: vacuum predicted at {tv:.1f} s"
    ax = recorded.channels.get("accel_x_m_s2")
    if ax is None:
        criterion += "; no accelerometer to confirm free fall"
    else:
        t = recorded.t_s + offset_s
        a = ax[(t >= t0) & (t <= t1) & np.isfinite(ax)]
        axial = float(np.median(np.abs(a))) if a.size else nan
        if not axial <= FREE_FALL_M_S2:
            return ExoConeReading(False, tv, None, nan, nan,
                                  f"axial specific force {axial:.2f} m/s^2 at {t0:.1f}..{t1:.1f}"
                                  f" s, above the {FREE_FALL_M_S2:g} m/s^2 of free fall: thrust,"
                                  " drag or a parachute, not vacuum")
        criterion += f"; free fall confirmed (axial {axial:.2f} m/s^2)"
    rec = gyro_cone_deg(recorded, t0, t1, ixx, itrans, offset_s)
    sim = gyro_cone_deg(simulated, t0, t1, ixx, itrans) if simulated is not None else nan
    if simulated is not None and float(simulated.t_s[-1]) < t1:
        criterion += f"; the simulation ends at {float(simulated.t_s[-1]):.1f} s (run it longer)"
        sim = nan
    return ExoConeReading(True, tv, (t0, t1), rec, sim, criterion)
