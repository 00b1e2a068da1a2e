"""Figures of a 1D run (the paper's figures for the verification scenes). They draw what metrics computed.

Every figure labels its axes with units and keeps its legend outside the axes, so that no curve hides under it.
1D scenes are non-dimensional (x, t, h, u in the similarity scaling), hence the default unit "non-dim.".
"""
from __future__ import annotations

from typing import Iterable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

NONDIM = "non-dim."
DRY_COLOUR = "0.85"


def legend_outside(fig: Figure, handles: list | None = None, labels: list | None = None, ncol: int = 3,
                   where: str = "lower center", fontsize: float = 8):
    """One legend for the whole figure, beside the axes (constrained layout makes room for it): it covers no data.
    Handles are collected from every axes (first occurrence of a label) unless given."""
    if handles is None:
        seen: dict[str, object] = {}
        for ax in fig.axes:
            for handle, label in zip(*ax.get_legend_handles_labels()):
                if label and not label.startswith("_"):
                    seen.setdefault(label, handle)
        labels, handles = list(seen), list(seen.values())
    if not handles:
        return None
    return fig.legend(handles, labels if labels is not None else [h.get_label() for h in handles],
                      loc=f"outside {where}", ncol=max(1, min(ncol, len(handles))), fontsize=fontsize, frameon=False)


def _spans(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True in a 1D mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


def _shade_dry(ax, x: np.ndarray, dry: np.ndarray) -> None:
    """Grey bands over the dry cells (half a cell past each end, so that adjacent bands meet the wet curve)."""
    dx = float(x[1] - x[0]) if len(x) > 1 else 0.0
    for first, last in _spans(dry):
        ax.axvspan(max(x[0], x[first] - dx / 2), min(x[-1], x[last] + dx / 2), color=DRY_COLOUR, lw=0, zorder=0,
                   label="dry (exact h = 0): u not scored")


def _wet_limits(values: Iterable[np.ndarray], pad: float = 0.1) -> tuple[float, float] | None:
    """y-limits spanning the given wet-region values, with a margin; None when there are none."""
    finite = np.concatenate([np.ravel(v)[np.isfinite(np.ravel(v))] for v in values] or [np.array([])])
    if finite.size == 0:
        return None
    lo, hi = float(finite.min()), float(finite.max())
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - pad * span, hi + pad * span


def profiles_1d(fields: dict, x: np.ndarray, t: np.ndarray, times, field: str, title: str, *,
                units: str = NONDIM) -> Figure:
    """Predicted vs exact profiles of `field` at the requested times (nearest grid times).

    For u, the dry region (exact h = 0, outside the pile's support) is shaded: there the equations leave u
    undetermined and rmse_u_wet_mean does not score it, so the y-limits come from the wet region only (a PINN's u
    may swing far outside it where nothing constrains it; those parts run off the axes)."""
    times = list(times)
    ncols = 3
    nrows = max(1, -(-len(times) // ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(12, 3.1 * nrows + 0.9), sharex=True, sharey=True,
                             squeeze=False, layout="constrained")
    shade = field == "u" and "h_exact" in fields
    wet_values = []
    for ax, time in zip(axes.ravel(), times):
        k = int(np.argmin(np.abs(t - time)))
        if shade:
            dry = ~(fields["h_exact"][k] > 0)
            _shade_dry(ax, x, dry)
            wet_values += [fields[f"{field}_exact"][k][~dry], fields[field][k][~dry]]
        ax.plot(x, fields[f"{field}_exact"][k], "k-", lw=1.5, label="exact")
        ax.plot(x, fields[field][k], "r--", lw=1.5, label="PINN")
        ax.set_title(f"t = {t[k]:.2f} ({units})", fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(times):]:
        ax.set_visible(False)
    limits = _wet_limits(wet_values) if shade else None
    if limits is not None:
        axes[0, 0].set_ylim(*limits)
    for ax in axes[-1]:
        ax.set_xlabel(f"x ({units})")
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{field} ({units})")
    fig.suptitle(title + ("\nshaded: dry (exact h = 0), where u is undetermined and not scored; "
                          "y-limits from the wet region" if shade else ""), fontsize=11)
    legend_outside(fig)
    return fig


# the label of each error series, and the series it replaces: the whole-grid u error measures the dry region too
SERIES_LABELS = {"rmse_h": "h, whole grid", "rmse_u_wet": "u, wet region (exact h > 0): the scored u error",
                 "rmse_u": "u, whole grid (dry region included)"}


def rmse_vs_time(t: np.ndarray, series: dict[str, np.ndarray], *, units: str = NONDIM) -> Figure:
    """RMSE over space at each time: h over the whole grid and u over the wet region, the two errors that
    rmse_h_mean and rmse_u_wet_mean average (the whole-grid u error, which the README says to ignore, is left out
    whenever the wet-region one is there)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    names = [n for n in series if not (n == "rmse_u" and "rmse_u_wet" in series)]
    positive = False
    for name in names:
        values = np.asarray(series[name], dtype=float)
        mean = float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")
        ax.plot(t, values, label=f"{SERIES_LABELS.get(name, name)}; time mean {mean:.2e}")
        positive |= bool((values[np.isfinite(values)] > 0).any())
    ax.set_xlabel(f"t ({units})")
    ax.set_ylabel(f"RMSE over x ({units})")
    if positive:
        ax.set_yscale("log")
    ax.set_title("error against the exact solution", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    legend_outside(fig, ncol=1)
    return fig


def loss_history(history: pd.DataFrame) -> Figure:
    """The training objective per optimiser step: the total (weighted sum, drawn on top in black) and each term
    (unweighted mean square), with the Adam -> L-BFGS switch marked where the history's `stage` column has it."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    terms = [c for c in history.columns if c.startswith("loss_")]
    for col in terms:
        ax.plot(history["step"], history[col], lw=1.0, alpha=0.8, label=f"{col[len('loss_'):]} term (unweighted)")
    if "loss" in history:
        ax.plot(history["step"], history["loss"], "k-", lw=2.0, zorder=3, label="total (weighted sum)")
    if "stage" in history and (history["stage"] == "lbfgs").any() and (history["stage"] != "lbfgs").any():
        switch = history.loc[history["stage"] == "lbfgs", "step"].min()
        ax.axvline(switch, color="grey", ls=":", lw=1.5, label=f"Adam -> L-BFGS (step {int(switch)})")
    ax.set_xlabel("optimiser step (Adam and L-BFGS steps)")
    ax.set_ylabel("loss (mean squares, case units)")
    values = history[[c for c in ("loss", *terms) if c in history]].to_numpy(dtype=float)
    if (values[np.isfinite(values)] > 0).any():
        ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    legend_outside(fig)
    return fig


def weight_histogram(weights: np.ndarray) -> Figure:
    fig, ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
    ax.hist(weights, bins=80, color="steelblue")
    ax.set_title(f"final weights: mean {weights.mean():.3f}, std {weights.std():.3f}", fontsize=10)
    ax.set_xlabel("weight value (dimensionless)")
    ax.set_ylabel("count (weights per bin)")
    return fig


def close(fig) -> None:
    plt.close(fig)
