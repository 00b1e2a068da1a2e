"""Figures of one calibration: misfit profiles, posterior pairs, observed vs fitted deposit (axes labelled, units)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

LABELS = {"delta_deg": r"bed friction angle $\delta$ (deg)", "phi_deg": r"internal friction angle $\varphi$ (deg)"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def profile_figure(path: Path, names: Sequence[str], axes: list, prof: list, summary: dict,
                   truth: dict | None = None) -> Path:
    plt = _plt()
    fig, axs = plt.subplots(1, len(names), figsize=(4.2 * len(names), 3.4), squeeze=False)
    for i, name in enumerate(names):
        ax = axs[0, i]
        ax.plot(axes[i], prof[i], "k-", lw=1.5, label="profile (emulator)")
        lo, hi = summary[name]["interval_90"]
        ax.axvspan(lo, hi, color="tab:blue", alpha=0.2, label="90 % interval")
        ax.axvline(summary[name]["estimate"], color="tab:blue", lw=1.2, label="estimate (median)")
        ax.axhline(2.7055, color="0.5", ls=":", lw=1, label=r"$\chi^2_1$ 90 %")
        if truth and name in truth:
            ax.axvline(truth[name], color="tab:red", ls="--", lw=1.2, label="truth")
        ax.set_xlabel(LABELS.get(name, name))
        ax.set_ylabel(r"profile misfit $-2\,\Delta\log L$ (-)")
        flag = "" if summary[name]["identifiable"] else "  [not identifiable]"
        ax.set_title(f"{name}{flag}", fontsize=9)
        ax.set_ylim(bottom=0)
    axs[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def pairs_figure(path: Path, names: Sequence[str], samples: np.ndarray, bounds: dict,
                 truth: dict | None = None) -> Path:
    plt = _plt()
    d = len(names)
    fig, axs = plt.subplots(d, d, figsize=(3.2 * d, 3.0 * d), squeeze=False)
    for i in range(d):
        for j in range(d):
            ax = axs[i, j]
            if j > i:
                ax.axis("off")
                continue
            if i == j:
                ax.hist(samples[:, i], bins=50, range=bounds[names[i]], color="tab:blue", alpha=0.7, density=True)
                ax.set_ylabel("posterior density (1/deg)")
                if truth and names[i] in truth:
                    ax.axvline(truth[names[i]], color="tab:red", ls="--")
            else:
                ax.hist2d(samples[:, j], samples[:, i], bins=50, range=[bounds[names[j]], bounds[names[i]]],
                          cmap="Blues")
                ax.set_ylabel(LABELS.get(names[i], names[i]))
                if truth and names[i] in truth and names[j] in truth:
                    ax.plot(truth[names[j]], truth[names[i]], "r+", ms=12)
            ax.set_xlabel(LABELS.get(names[j], names[j]))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def fit_figure(path: Path, block, fitted: np.ndarray, run) -> Path:
    """Observed vs fitted values of one block at the estimate (solver run at the estimate)."""
    plt = _plt()
    obs = block.observed
    if block.kind == "points":
        fig, ax = plt.subplots(figsize=(4.2, 4.0))
        sig = block.noise * 1e3 * block.scale
        ax.errorbar(obs * 1e3, fitted * 1e3, xerr=sig, fmt="o", ms=4, capsize=2)
        top = max(float(np.max(obs)), float(np.max(fitted))) * 1e3 * 1.05 + 1e-9
        ax.plot([0, top], [0, top], "k--", lw=1)
        ax.set_xlabel("observed final depth (mm)")
        ax.set_ylabel("fitted final depth at the estimate (mm)")
        ax.set_title(f"{block.name}: {obs.size} points", fontsize=9)
    elif block.kind == "map":
        shape = tuple(block.meta["shape"])
        o, f = obs.reshape(shape) * 1e3, fitted.reshape(shape) * 1e3
        ext = [run.x[0], run.x[-1], run.y[0], run.y[-1]]
        fig, axs = plt.subplots(1, 3, figsize=(13, 3.6))
        vmax = float(max(o.max(), f.max()))
        for ax, data, title in ((axs[0], o, "observed"), (axs[1], f, "fitted (estimate)")):
            im = ax.imshow(data.T, origin="lower", extent=ext, vmin=0, vmax=vmax, cmap="viridis", aspect="equal")
            ax.set_title(f"{title} final depth", fontsize=9)
            fig.colorbar(im, ax=ax, label="h (mm)")
        dd = f - o
        lim = float(np.max(np.abs(dd))) or 1.0
        im = axs[2].imshow(dd.T, origin="lower", extent=ext, vmin=-lim, vmax=lim, cmap="RdBu_r", aspect="equal")
        axs[2].set_title("fitted - observed", fontsize=9)
        fig.colorbar(im, ax=axs[2], label="dh (mm)")
        for ax in axs:
            ax.set_xlabel("x downslope (m)")
            ax.set_ylabel("y cross-slope (m)")
    elif block.kind == "footprint":
        fig, ax = plt.subplots(figsize=(6, 4))
        X, Y = np.meshgrid(run.x, run.y, indexing="ij")
        ax.contour(X, Y, block.meta["mask"].astype(float), levels=[0.5], colors="k")
        thr = block.extract.threshold
        ax.contour(X, Y, (run.h > thr).astype(float), levels=[0.5], colors="tab:blue", linestyles="--")
        ax.set_xlabel("x downslope (m)")
        ax.set_ylabel("y cross-slope (m)")
        ax.set_title("footprint: observed (black), fitted (blue dashed)", fontsize=9)
        ax.set_aspect("equal")
    else:
        fig, ax = plt.subplots(figsize=(3.6, 3.4))
        ax.bar(["observed", "fitted"], [obs[0], fitted[0]], color=["0.5", "tab:blue"])
        ax.set_ylabel(r"final wetted area (m$^2$)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def angle_history_figure(path: Path, names: Sequence[str], members: list, summary: dict,
                         truth: dict | None = None) -> Path:
    """Engine pinn: each member's angle over the training steps, the ensemble's estimate and interval."""
    plt = _plt()
    fig, axs = plt.subplots(1, len(names), figsize=(4.6 * len(names), 3.4), squeeze=False)
    for i, name in enumerate(names):
        ax = axs[0, i]
        for m in members:
            h = np.asarray(m["history"], float)
            ax.plot(np.arange(1, len(h) + 1), h[:, i], lw=1, label=f"seed {m['seed']}")
        lo, hi = summary[name]["interval_90"]
        ax.axhspan(lo, hi, color="tab:blue", alpha=0.15, label="90 % interval")
        ax.axhline(summary[name]["estimate"], color="tab:blue", lw=1.2, label="estimate (mean)")
        if truth and name in truth:
            ax.axhline(truth[name], color="tab:red", ls="--", lw=1.2, label="truth")
        ax.set_xlabel("training step (-)")
        ax.set_ylabel(LABELS.get(name, name))
    axs[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def points_fit_figure(path: Path, observed: np.ndarray, fitted: np.ndarray, members: list, noise_mm: float) -> Path:
    """Engine pinn: observed depths against the networks' (members' mean and each member)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.2, 4.0))
    obs = np.asarray(observed) * 1e3
    for m in members:
        ax.plot(obs, np.asarray(m) * 1e3, ".", color="0.6", ms=4)
    ax.errorbar(obs, np.asarray(fitted) * 1e3, xerr=noise_mm, fmt="o", ms=4, capsize=2, label="members' mean")
    top = max(float(np.max(obs)), float(np.max(np.asarray(fitted) * 1e3))) * 1.05 + 1e-9
    ax.plot([0, top], [0, top], "k--", lw=1)
    ax.set_xlabel("observed final depth (mm)")
    ax.set_ylabel("PINN final depth (mm)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
