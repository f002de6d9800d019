"""The instrumentation row: what the gyro and the paper-1970s accelerometer see of Case 5's
loose-joint vibration (Welch spectra, also drawn as docs/figures/case5-spectra.png)."""

from __future__ import annotations

import numpy as np
from scipy.signal import welch

from comparison.common import Row
from sim.instruments import specific_force_at
from sim.scenario import load_scenario
from sim.sensors import Accelerometer
from sim.sensors.presets import load_preset
from sim.simulation import simulate


def case5_spectra() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Welch PSDs behind the instrumentation row (2 kHz, the paper preset's nominal rate)."""
    rate = 2000.0
    spec = load_preset("paper-1970s").accelerometer
    acc = Accelerometer(rate, band_hz=spec.band_hz, filter_order=spec.filter_order)
    out = {}
    for name in ("normal", "case5"):
        # The paper's own input (printed f4, f5 at 4.3 Hz) on the rigid body.
        sc = load_scenario(name).with_overrides(
            {"rate_hz": rate, "vibratory_source": "printed", "rigid": True})
        o = simulate(sc).observation
        keep = o.t_s > 0.5  # past the filter's and the initial transient
        truth = specific_force_at(o)[:, 1]
        measured = acc.measure(o.t_s, specific_force_at(o))[:, 1]
        out[f"{name}: yaw rate (non-rolling), (rad/s)^2/Hz"] = welch(
            o.yaw_rate_rad_s[keep], fs=rate, nperseg=4096
        )
        if name == "case5":
            out["case5: lateral specific force, true, (m/s^2)^2/Hz"] = welch(
                truth[keep], fs=rate, nperseg=4096
            )
            out["case5: paper-1970s accelerometer (noise off), (m/s^2)^2/Hz"] = welch(
                measured[keep], fs=rate, nperseg=4096
            )
        acc.reset()
    return out


def instrumentation_row() -> Row:
    sp = case5_spectra()
    f, p5 = sp["case5: yaw rate (non-rolling), (rad/s)^2/Hz"]
    _, pn = sp["normal: yaw rate (non-rolling), (rad/s)^2/Hz"]
    band = np.abs(f - 4.3) < 0.3
    _, pt = sp["case5: lateral specific force, true, (m/s^2)^2/Hz"]
    _, pm = sp["case5: paper-1970s accelerometer (noise off), (m/s^2)^2/Hz"]
    low = (f < 50.0).astype(float)
    edge = load_preset("paper-1970s").accelerometer.band_hz[0] or 0.0
    return Row(
        "The accelerometers flown in most small rockets do not measure below 50 Hz, so the "
        "low-frequency (loose-joint) vibration could not be confirmed from flight data",
        "Case 7 text",
        f"Case 5: yaw-rate PSD at 4.3 Hz {p5[band].max() / pn[band].max():.0f}x the normal "
        f"flight's (the gyro sees it); {100 * np.sum(pt * low) / np.sum(pt):.1f} % of the "
        f"true lateral specific force lies below 50 Hz, and the paper-1970s accelerometer "
        f"passes {100 * np.sqrt(np.sum(pm) / np.sum(pt)):.1e} % of its RMS (figure: "
        "case5-spectra.png)",
        "used (an input, not evidence)" if edge >= 50.0 else "not modelled",
        f"The preset's {edge:g} Hz high-pass (sim/data/sensors/paper-1970s.toml) is taken "
        "from this very sentence, so that the accelerometer misses the loose-joint vibration "
        "is an input of the model, not a finding; what the model does show is that the gyro "
        "sees it.",
    )
