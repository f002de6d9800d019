"""Static figures (matplotlib, rendered off-screen to PNG).

`yaw_trace_figure` draws a trace the way the paper's Figs. 5-7 show simulated yaw
data: the yaw angle against time since burnout, with the total (coning) angle and
the +-5 deg flight specification below it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from telemetry.trace import Trace

SPEC_LIMIT_DEG = 5.0  # Nitehawk 9 flight specification: coning within +-5 deg (paper)


def _pyplot():  # imported on use: matplotlib is an optional extra
    try:
        import matplotlib
    except ImportError as exc:
        raise RuntimeError("plotting needs matplotlib: pip install 'burnout[plot]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def yaw_trace_figure(traces: dict[str, Trace], path: str | Path, title: str = "") -> None:
    """Write a PNG of yaw angle and total angle (deg) against time for each labelled trace."""
    plt = _pyplot()
    fig, (ax1, ax2) = plt.subplots(
        2, 1, figsize=(9, 6), sharex=True, gridspec_kw={"height_ratios": [3, 2]}
    )
    for label, tr in traces.items():
        ax1.plot(tr.t_s, np.degrees(tr.channels["yaw_rad"]), lw=0.9, label=label)
        ax2.plot(tr.t_s, tr.channels["total_angle_deg"], lw=0.9, label=label)
    ax1.axhline(0.0, color="0.6", lw=0.5)
    ax1.set_ylabel("yaw angle r3 (deg)")
    ax2.axhline(SPEC_LIMIT_DEG, color="tab:red", lw=0.8, ls="--", label="spec +-5 deg")
    ax2.set_ylabel("total angle (deg)")
    ax2.set_xlabel("time since burnout (s)")
    ax2.set_ylim(bottom=0.0)
    for ax in (ax1, ax2):
        ax.grid(True, lw=0.3)
    if len(traces) > 1:
        ax1.legend(loc="upper right", fontsize=8)
    ax2.legend(loc="upper right", fontsize=8)
    if title:
        ax1.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def spectrum_figure(
    series: dict[str, tuple[np.ndarray, np.ndarray]],
    path: str | Path,
    title: str = "",
    ylabel: str = "PSD",
    marks_hz: tuple[float, ...] = (),
) -> None:
    """Write a PNG of power spectral densities, one (frequencies Hz, PSD) pair per label."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    for label, (f, p) in series.items():
        ax.semilogy(f[1:], p[1:], lw=0.9, label=label)
    for m in marks_hz:
        ax.axvline(m, color="0.4", lw=0.8, ls="--")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(ylabel)
    ax.set_xscale("log")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def mode_shapes_figure(cases: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                       path: str | Path, title: str = "") -> None:
    """Write a PNG of mode shapes: per case (stations m, shapes (n, stations), freqs Hz)."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(cases), 1, figsize=(9, 3.2 * len(cases)), sharex=True,
                             squeeze=False)
    for ax, (label, (x, shapes, freqs)) in zip(axes[:, 0], cases.items(), strict=True):
        for shape, f in zip(shapes, freqs, strict=True):
            ax.plot(x / 0.0254, shape / np.max(np.abs(shape)), lw=1.0, label=f"{f:.1f} Hz")
        ax.axhline(0.0, color="0.6", lw=0.5)
        ax.set_ylabel(f"{label}\n(normalised)")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[-1, 0].set_xlabel("station from the nose (in)")
    if title:
        axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def comparison_figure(flights: list, band, path: str | Path, title: str = "") -> None:
    """Write a PNG of a replay comparison (`replay.session.Flight` list, optional
    `replay.session.Band`): one panel per gyro axis focused on the compared window
    (each recording, the simulation, the residual of a single recording, the band),
    the coning envelopes, the dominant frequency, and a last panel with the whole of
    the first recording (|gyro|, rad/s) with the compared window shaded; against a
    whole-flight simulation, one panel more per flight quantity (altitude above the pad,
    climb rate, axial acceleration: recorded and simulated, `replay.flight_compare`).
    Times on the simulation's time base (s); flight phases as dotted lines; every series
    named."""
    plt = _pyplot()
    from replay.metrics import coning_envelope, dominant_frequency

    first = flights[0]
    axes_names = [a for a in ("x", "y", "z") if f"gyro_{a}_rad_s" in first.recorded.channels]
    quantities = [q for q in ("altitude", "speed", "accel") if q in first.flight_simulated]
    n_rows = len(axes_names) + 3 + len(quantities)
    fig, axs = plt.subplots(n_rows, 1, figsize=(10, 2.1 * n_rows))
    i_whole = len(axes_names) + 2
    lo = min(float(fl.t_s[0]) for fl in flights)
    hi = max(float(fl.t_s[-1]) for fl in flights)
    single = len(flights) == 1
    for ax, name in zip(axs, axes_names, strict=False):
        ch = f"gyro_{name}_rad_s"
        if band is not None and name in band.lo:
            ax.fill_between(band.t_s, band.lo[name], band.hi[name], color="tab:orange",
                            alpha=0.25, lw=0, label=f"simulated 5-95 % ({band.runs} runs)")
        for k, fl in enumerate(flights):
            if ch in fl.recorded.channels:
                ax.plot(fl.t_s, fl.recorded.channels[ch], lw=0.7,
                        color="tab:blue" if single else f"C{(k + 2) % 10}",
                        label=f"{fl.label} {name}")
        sim = first.simulated
        if sim is not None and ch in sim.channels:
            ax.plot(first.t_s, sim.channels[ch], lw=0.8, color="tab:orange",
                    label=f"simulated {name}")
            if single:
                ax.plot(first.t_s, first.recorded.channels[ch] - sim.channels[ch], lw=0.5,
                        color="0.5", label=f"residual {name}")
        ax.set_ylabel(f"gyro {name} (rad/s)")
    ax = axs[len(axes_names)]
    unit = first.metrics.envelope_unit
    for k, fl in enumerate(flights):
        env, _ = coning_envelope(fl.recorded, angle=False)
        ax.plot(fl.t_s, env, lw=0.8, color="tab:blue" if single else f"C{(k + 2) % 10}",
                label=f"{fl.label} envelope")
    if first.simulated is not None:
        ax.plot(first.t_s, coning_envelope(first.simulated, angle=False)[0], lw=0.8,
                color="tab:orange", label="simulated envelope")
    thr = first.metrics.envelope_threshold
    ax.axhline(thr, color="tab:red", lw=0.8, ls="--", label=f"threshold {thr:.3g} {unit}")
    ax.set_ylabel(f"envelope ({unit})")
    ax = axs[len(axes_names) + 1]
    for k, fl in enumerate(flights):
        for name in axes_names:
            ch = f"gyro_{name}_rad_s"
            ts, hz = dominant_frequency(fl.t_s, fl.recorded.channels[ch])
            ax.plot(ts, hz, marker=".", lw=0.5, ms=3, color=f"C{(3 * k + 'xyz'.index(name)) % 10}",
                    label=f"{fl.label} {name}")
    ax.set_ylabel("dominant f (Hz)")
    for a in axs[:i_whole]:
        a.set_xlim(lo, hi)
    axs[i_whole - 1].set_xlabel("time, simulation time base (s): the compared window")
    whole = axs[i_whole]
    src = first.source
    t_all = src.t_s + first.alignment.offset_s
    mag = np.sqrt(sum(np.nan_to_num(src.channels[f"gyro_{a}_rad_s"]) ** 2 for a in axes_names))
    step = max(1, len(t_all) // 20000)  # drawn decimated: the whole flight is context
    whole.plot(t_all[::step], mag[::step], lw=0.6, color="tab:blue",
               label=f"{first.label} |gyro|, whole log")
    whole.axvspan(lo, hi, color="tab:orange", alpha=0.2, label="compared window")
    whole.set_ylabel("|gyro| (rad/s)")
    whole.set_xlabel("time, simulation time base (s): the whole recording")
    labels = {"altitude": "altitude above pad (m)", "speed": "climb rate (m/s)",
              "accel": "axial accel (m/s^2)"}
    for ax, q in zip(axs[i_whole + 1:], quantities, strict=True):
        for k, fl in enumerate(flights):
            if q in fl.flight_recorded:
                t_q, y_q = fl.flight_recorded[q]
                ax.plot(t_q, y_q, lw=0.7, color="tab:blue" if single else f"C{(k + 2) % 10}",
                        label=f"{fl.label}")
        t_q, y_q = first.flight_simulated[q]
        ax.plot(t_q, y_q, lw=0.8, color="tab:orange", label="simulated flight")
        ax.set_ylabel(labels[q])
    if quantities:
        axs[-1].set_xlabel("time, simulation time base (s): the whole flight")
    from replay.common import phases_of

    phases = [(tp + first.alignment.offset_s, n) for tp, n in phases_of(src)]
    for a in axs:
        a.grid(True, lw=0.3)
        x0, x1 = a.get_xlim()
        for t, _n in phases:
            if x0 <= t <= x1:
                a.axvline(t, color="0.3", lw=0.6, ls=":")
        a.legend(loc="upper right", fontsize=6, ncol=2)
    for t, n in phases:
        whole.annotate(n, (t, 1.0), xycoords=("data", "axes fraction"), fontsize=6,
                       va="bottom")
    start = first.metrics.source.get("time_origin_utc")
    if start:
        title = f"{title}  (log start {start})" if title else f"log start {start}"
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
