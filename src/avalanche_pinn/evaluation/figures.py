"""Figures of a 1D run (the paper's figures for the verification scenes). They draw what metrics computed."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def profiles_1d(fields: dict, x: np.ndarray, t: np.ndarray, times, field: str, title: str):
    """Predicted vs exact profiles of `field` at the requested times (nearest grid times)."""
    times = list(times)
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True, sharey=True)
    for ax, time in zip(axes.ravel(), times):
        k = int(np.argmin(np.abs(t - time)))
        ax.plot(x, fields[f"{field}_exact"][k], "k-", lw=1.5, label="exact")
        ax.plot(x, fields[field][k], "r--", lw=1.5, label="PINN")
        ax.set_title(f"t = {t[k]:.2f}")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("x")
    for ax in axes[:, 0]:
        ax.set_ylabel(field)
    axes.ravel()[0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def rmse_vs_time(t: np.ndarray, series: dict[str, np.ndarray]):
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, values in series.items():
        ax.plot(t, values, label=name)
    ax.set_xlabel("t")
    ax.set_ylabel("RMSE")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    return fig


def loss_history(history: pd.DataFrame):
    fig, ax = plt.subplots(figsize=(6, 4))
    for col in [c for c in history.columns if c.startswith("loss")]:
        ax.plot(history["step"], history[col], label=col)
    if "stage" in history and (history["stage"] == "lbfgs").any():
        switch = history.loc[history["stage"] == "lbfgs", "step"].min()
        ax.axvline(switch, color="grey", ls=":", label="Adam -> L-BFGS")
    ax.set_xlabel("epoch")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    return fig


def weight_histogram(weights: np.ndarray):
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.hist(weights, bins=80, color="steelblue")
    ax.set_title(f"final weights: mean {weights.mean():.3f}, std {weights.std():.3f}")
    ax.set_xlabel("weight")
    fig.tight_layout()
    return fig


def close(fig) -> None:
    plt.close(fig)
