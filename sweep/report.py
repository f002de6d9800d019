"""The summary table and figure of a sweep (what `burnout sweep` prints and plots)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sweep.metrics import SPEC_LIMIT_DEG, SweepResults
from sweep.stats import Summary


def _pyplot() -> Any:  # imported on use: matplotlib is an optional extra
    try:
        import matplotlib
    except ImportError as exc:
        raise RuntimeError("plotting needs matplotlib: pip install 'burnout[sweep]'") from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def summary_table(definition: dict[str, object], summary: Summary) -> str:
    """The summary as text lines (what `burnout sweep` prints)."""
    pct = summary.peak_percentiles_deg
    ext = summary.exit_percentiles_deg
    cpc = summary.cone_percentiles_deg
    vary = definition.get("vary") or []
    missing = summary.n - summary.n_reached
    if summary.n_reached:
        spec_line = (
            f"above the {summary.spec_deg:g} deg spec (exo cone, runs that reached vacuum"
            f"{f'; {missing} not reached, excluded' if missing else ''}): "
            f"{summary.n_fail}/{summary.n_reached} = {100 * summary.fraction_fail:.1f} % "
            f"({100 * summary.confidence:g} % Wilson interval "
            f"{100 * summary.ci_low:.1f}-{100 * summary.ci_high:.1f} %)")
    else:
        spec_line = (f"above the {summary.spec_deg:g} deg spec (exo cone): no run reached "
                     f"vacuum in {definition['duration_s']:g} s (a longer `duration_s`)")
    lines = [
        f"sweep {definition['scenario']}: {summary.n} runs, {definition['duration_s']:g} s at "
        f"{definition['rate_hz']:g} Hz, seed {definition['seed']}",
        "vary: " + (", ".join(vary) if vary else "nothing")  # type: ignore[arg-type]
        + ("; correlated: " + ", ".join(definition["correlate"])  # type: ignore[arg-type]
           if definition.get("correlate") else ""),
        spec_line,
    ]
    if summary.n_reached:
        lines.append(f"exo cone (deg): p5 {cpc[5]:.3f}, median {cpc[50]:.3f}, "
                     f"p95 {cpc[95]:.3f}, max {summary.max_cone_deg:.3f}")
    lines += [
        f"peak total angle (deg): p5 {pct[5]:.3f}, median {pct[50]:.3f}, p95 {pct[95]:.3f}, "
        f"max {summary.max_peak_deg:.3f}; above {summary.spec_deg:g} deg: "
        f"{summary.n_peak_fail}/{summary.n}",
        f"angle at the end of the run (deg): p5 {ext[5]:.3f}, median {ext[50]:.3f}, "
        f"p95 {ext[95]:.3f}",
    ]
    if summary.correlations:
        lines.append(f"Spearman rank correlation with the {summary.correlated_with}:")
        width = max(len(c.field) for c in summary.correlations)
        for c in summary.correlations:
            lines.append(f"  {c.field:<{width}}  rho {c.rho:+.3f}  p {c.p_value:.2g}")
    return "\n".join(lines)


def sweep_figure(results: SweepResults, summary: Summary, path: str | Path,
                 title: str = "") -> None:
    """PNG: histogram of the exo cone (the runs that reached vacuum; the peak total angle
    of all runs when fewer than 3 did) with the spec line; the top parameter against it."""
    plt = _pyplot()
    top = summary.most_influential
    ncols = 2 if top is not None else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5.5 * ncols, 4.2), squeeze=False)
    ax = axes[0, 0]
    if summary.correlated_with == "exo cone":
        keep = results.vacuum_reached > 0.5
        value, label = results.exo_cone_deg[keep], "exo cone (deg)"
        heading = f"{summary.n_fail}/{summary.n_reached} above spec (exo cone)"
    else:
        keep = np.ones(len(results), dtype=bool)
        value, label = results.peak_angle_deg, "peak total angle (deg)"
        heading = f"{summary.n_peak_fail}/{summary.n} above spec (peak angle; vacuum not reached)"
    # Bins from 0 past both the data and the spec, so the distance to the line shows.
    top_deg = max(1.2 * SPEC_LIMIT_DEG, 1.05 * float(np.max(value, initial=0.0)))
    ax.hist(value, bins=np.linspace(0.0, top_deg, 61), color="tab:blue")
    ax.axvline(SPEC_LIMIT_DEG, color="tab:red", ls="--", lw=1.0, label="spec 5 deg")
    ax.set_xlabel(label)
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    ax.set_title(heading, fontsize=9)
    if top is not None:
        ax2 = axes[0, 1]
        failed = value > SPEC_LIMIT_DEG
        x = results.params[top][keep]
        ax2.scatter(x[~failed], value[~failed], s=10, color="tab:blue", label="within spec")
        ax2.scatter(x[failed], value[failed], s=10, color="tab:red", label="above spec")
        ax2.axhline(SPEC_LIMIT_DEG, color="tab:red", ls="--", lw=1.0)
        rho = next(c.rho for c in summary.correlations if c.field == top)
        ax2.set_xlabel(top)
        ax2.set_ylabel(label)
        ax2.set_title(f"most influential: Spearman rho {rho:+.2f}", fontsize=9)
        ax2.legend(fontsize=8)
    for a in axes.ravel():
        a.grid(True, lw=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
