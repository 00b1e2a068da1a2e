"""Figures of a 2D run, as in the paper: profiles, contours, final footprint, diagnostics, error vs time, losses."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .figures import loss_history  # noqa: E402

CONTOUR_CUTOFF_M = 0.0005  # the paper's 0.05 cm display cutoff


def _nearest(values: np.ndarray, target: float) -> int:
    return int(np.argmin(np.abs(values - target)))


def profiles(scene, ref, pred, observations):
    times = list(scene.profile_times) or list(ref.t[:: max(1, len(ref.t) // 4)])
    j0, i0 = _nearest(ref.y, scene.y_c), _nearest(ref.x, scene.x_c)
    fig, axes = plt.subplots(2, len(times), figsize=(3.2 * len(times), 6), sharey="row", squeeze=False)
    for col, time in enumerate(times):
        k = _nearest(ref.t, time)
        for row, (axis, line_ref, line_pred, label) in enumerate((
            (ref.x, ref.h[k, :, j0], pred["h"][k, :, j0], "x (m), centreline"),
            (ref.y, ref.h[k, i0, :], pred["h"][k, i0, :], "y (m), cross-slope"),
        )):
            ax = axes[row, col]
            ax.plot(axis, 100 * line_ref, "k-", label="reference (FV)")
            ax.plot(axis, 100 * line_pred, "r--", label="PINN")
            if observations is not None and k == len(ref.t) - 1:
                on_line = np.abs(observations[:, 1] - scene.y_c) < 1e-9 if row == 0 else np.abs(observations[:, 0] - scene.x_c) < 1e-9
                ax.plot(observations[on_line, row], 100 * observations[on_line, 3], "bo", ms=4, label="observations")
            ax.set_xlabel(label)
            ax.set_title(f"t = {ref.t[k]:.2f} s")
            ax.grid(alpha=0.3)
        axes[0, col].set_ylabel("h (cm)") if col == 0 else None
    axes[1, 0].set_ylabel("h (cm)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def contours(scene, ref, pred):
    times = (list(scene.contour_times) or list(ref.t[:: max(1, len(ref.t) // 4)]))[:4]
    vmax = float(max(ref.h.max(), pred["h"].max()))
    levels = np.linspace(CONTOUR_CUTOFF_M, vmax, 12)
    fig, axes = plt.subplots(2, len(times), figsize=(3.4 * len(times), 5.5), squeeze=False)
    for col, time in enumerate(times):
        k = _nearest(ref.t, time)
        for row, (field, name) in enumerate(((ref.h[k], "reference"), (pred["h"][k], "PINN"))):
            ax = axes[row, col]
            masked = np.ma.masked_less(field.T, CONTOUR_CUTOFF_M)
            cs = ax.contourf(ref.x, ref.y, masked, levels=levels, cmap="viridis")
            ax.set_aspect("equal")
            ax.set_title(f"{name}, t = {ref.t[k]:.2f} s", fontsize=9)
    fig.colorbar(cs, ax=axes, label="h (m)", shrink=0.8)
    return fig


def footprint(scene, ref, pred, scalars_area):
    thr = scene.wet_threshold
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.contour(ref.x, ref.y, (ref.h[-1] > thr).T.astype(float), levels=[0.5], colors="k")
    ax.contour(ref.x, ref.y, (pred["h"][-1] > thr).T.astype(float), levels=[0.5], colors="r", linestyles="--")
    a_pred, a_ref = scalars_area
    ax.plot([], [], "k-", label=f"reference: {a_ref:.4f} m²")
    ax.plot([], [], "r--", label=f"PINN: {a_pred:.4f} m²")
    return _plan_view(fig, ax, f"final footprint, h > H0/50 = {thr * 1000:.1f} mm")


def _plan_view(fig, ax, title: str):
    """Equal axes in metres, the title and a legend: the look of every map of the slope."""
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def wet_fraction(scene, ref, fraction: np.ndarray, n_members: int):
    """The final deposit's share of ensemble members wetted per cell, with the reference's footprint over it."""
    thr = scene.wet_threshold
    fig, ax = plt.subplots(figsize=(6.6, 4.2))
    mesh = ax.pcolormesh(ref.x, ref.y, np.ma.masked_equal(fraction[-1], 0.0).T, cmap="viridis", vmin=0, vmax=1,
                         shading="nearest")
    fig.colorbar(mesh, ax=ax, label=f"share of the {n_members} members with h > {thr * 1000:.1f} mm")
    ax.contour(ref.x, ref.y, (ref.h[-1] > thr).T.astype(float), levels=[0.5], colors="r")
    ax.plot([], [], "r-", label="reference footprint")
    return _plan_view(fig, ax, f"final deposit: where the members are wet (t = {ref.t[-1]:.2f} s)")


def diagnostics(series):
    t = series["t"]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7))
    panels = [("h_max", "h_max (m)"), ("mean_speed", "mass-weighted mean speed (m/s)"),
              ("centroid_x", "centroid x (m)"), ("volume", "volume (m³)"), ("wetted_area", "wetted area (m²)")]
    for ax, (key, label) in zip(axes.ravel(), panels):
        ax.plot(t, series[f"{key}_ref"], "k-", label="reference")
        ax.plot(t, series[key], "r--", label="PINN")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax = axes.ravel()[-1]
    ax.plot(series["centroid_x_ref"] - series["centroid_x_ref"][0], series["mean_speed_ref"], "k-", label="reference")
    ax.plot(series["centroid_x"] - series["centroid_x"][0], series["mean_speed"], "r--", label="PINN")
    ax.set_xlabel("centroid displacement (m)")
    ax.set_ylabel("mean speed (m/s)")
    ax.grid(alpha=0.3)
    axes.ravel()[0].legend()
    fig.tight_layout()
    return fig


def error_vs_time(series):
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(series["t"], 1000 * series["rmse_h_m"], "b-", label="RMSE h (mm)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("RMSE (mm)")
    twin = ax.twinx()
    twin.plot(series["t"], 100 * series["iou"], "g--", label="IoU (%)")
    twin.plot(series["t"], 100 * series["volume_ratio"], "m:", label="V/V0 (%)")
    twin.set_ylabel("%")
    fig.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    return fig


def all_figures(scene, ref, pred, series, observations, history):
    yield "profiles", profiles(scene, ref, pred, observations)
    yield "contours", contours(scene, ref, pred)
    yield "footprint", footprint(scene, ref, pred, (float(series["wetted_area"][-1]), float(series["wetted_area_ref"][-1])))
    yield "diagnostics", diagnostics(series)
    yield "error_vs_time", error_vs_time(series)
    if history is not None and len(history):
        yield "loss_history", loss_history(history)
