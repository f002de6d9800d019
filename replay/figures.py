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


def overlay_figure(t_s: np.ndarray, recorded: dict[str, np.ndarray],
                   simulated: dict[str, np.ndarray] | None, envelope: tuple[np.ndarray,
                   np.ndarray | None, str, float], spectrum: dict[str, tuple[np.ndarray,
                   np.ndarray]], phases: list[tuple[float, str]], path: str | Path,
                   title: str = "") -> None:
    """Write a PNG of the replay overlay: one panel per gyro axis (recorded, simulated,
    residual, rad/s), the coning envelope with its threshold, the dominant frequency (Hz);
    phases as vertical lines. `envelope` is (recorded, simulated or None, unit, threshold)."""
    plt = _pyplot()
    axes_names = [a for a in ("x", "y", "z") if a in recorded]
    fig, axs = plt.subplots(len(axes_names) + 2, 1, figsize=(10, 2.2 * (len(axes_names) + 2)),
                            sharex=True)
    for ax, name in zip(axs, axes_names, strict=False):
        ax.plot(t_s, recorded[name], lw=0.7, label="recorded")
        if simulated is not None and name in simulated:
            ax.plot(t_s, simulated[name], lw=0.7, label="simulated")
            ax.plot(t_s, recorded[name] - simulated[name], lw=0.5, color="0.5", label="residual")
        ax.set_ylabel(f"gyro {name} (rad/s)")
    env_r, env_s, unit, thr = envelope
    ax = axs[len(axes_names)]
    ax.plot(t_s, env_r, lw=0.8, label="recorded")
    if env_s is not None:
        ax.plot(t_s, env_s, lw=0.8, label="simulated")
    ax.axhline(thr, color="tab:red", lw=0.8, ls="--", label=f"threshold {thr:.3g} {unit}")
    ax.set_ylabel(f"envelope ({unit})")
    ax = axs[-1]
    for key, (ts, hz) in spectrum.items():
        ax.plot(ts, hz, marker=".", lw=0.6, label=key)
    ax.set_ylabel("dominant f (Hz)")
    ax.set_xlabel("time, simulation time base (s)")
    for a in axs:
        a.grid(True, lw=0.3)
        for t, _name in phases:
            a.axvline(t, color="0.3", lw=0.6, ls=":")
        a.legend(loc="upper right", fontsize=7)
    for t, name in phases:
        axs[0].annotate(name, (t, 1.0), xycoords=("data", "axes fraction"), fontsize=7,
                        va="bottom")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
