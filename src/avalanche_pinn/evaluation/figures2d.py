"""Figures of a 2D run, as in the paper: profiles, contours, final footprint, diagnostics, error vs time, losses."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from .figures import legend_outside, loss_history  # noqa: E402

CONTOUR_CUTOFF_M = 0.0005  # the paper's 0.05 cm display cutoff (no longer the default: see contours)
N_LEVELS = 10


def _nearest(values: np.ndarray, target: float) -> int:
    return int(np.argmin(np.abs(values - target)))


def footprint_threshold(scene, threshold: float | None = None) -> float:
    """The depth (m) above which a cell is wet: `threshold` if given, else H0/50 (scene.wet_threshold, the IoU's and
    the wetted area's threshold; 4.3 mm on C4)."""
    if threshold is not None:
        return float(threshold)
    wet = getattr(scene, "wet_threshold", None)
    return float(wet) if wet is not None else float(scene.H0) / 50.0


def outline(ax, x: np.ndarray, y: np.ndarray, wet: np.ndarray, **style):
    """The boundary of a wet set (nx, ny) on the cell centres x, y. The mask is padded with a dry ring half a cell
    outside the domain, so that a set reaching the domain's edge (a PINN wet everywhere) is still outlined there."""
    dx, dy = (float(x[1] - x[0]) if len(x) > 1 else 1.0), (float(y[1] - y[0]) if len(y) > 1 else 1.0)
    xs = np.concatenate([[x[0] - dx / 2], x, [x[-1] + dx / 2]])
    ys = np.concatenate([[y[0] - dy / 2], y, [y[-1] + dy / 2]])
    padded = np.pad(np.asarray(wet, dtype=float), 1)
    if padded.any():
        ax.contour(xs, ys, padded.T, levels=[0.5], **style)


def profiles(scene, ref, pred, observations, *, threshold: float | None = None) -> Figure:
    """Centreline and cross-slope depth profiles at the scene's profile times, with the footprint threshold marked."""
    thr = footprint_threshold(scene, threshold)
    times = list(scene.profile_times) or list(ref.t[:: max(1, len(ref.t) // 4)])
    j0, i0 = _nearest(ref.y, scene.y_c), _nearest(ref.x, scene.x_c)
    fig, axes = plt.subplots(2, len(times), figsize=(3.4 * len(times), 6.4), sharey="row", squeeze=False,
                             layout="constrained")
    for col, time in enumerate(times):
        k = _nearest(ref.t, time)
        for row, (axis, line_ref, line_pred, label) in enumerate((
            (ref.x, ref.h[k, :, j0], pred["h"][k, :, j0], f"x (m), centreline y = {ref.y[j0]:.2f} m"),
            (ref.y, ref.h[k, i0, :], pred["h"][k, i0, :], f"y (m), cross-slope x = {ref.x[i0]:.2f} m"),
        )):
            ax = axes[row, col]
            ax.axhline(100 * thr, color="grey", ls=":", lw=1, label=f"footprint threshold H0/50 = {1000 * thr:.1f} mm")
            ax.plot(axis, 100 * line_ref, "k-", label="reference (FV)")
            ax.plot(axis, 100 * line_pred, "r--", label="PINN")
            if observations is not None and k == len(ref.t) - 1:
                on_line = np.abs(observations[:, 1] - scene.y_c) < 1e-9 if row == 0 else np.abs(observations[:, 0] - scene.x_c) < 1e-9
                ax.plot(observations[on_line, row], 100 * observations[on_line, 3], "bo", ms=4, label="observations")
            ax.set_xlabel(label, fontsize=9)
            ax.set_title(f"t = {ref.t[k]:.2f} s", fontsize=10)
            ax.xaxis.set_major_locator(MaxNLocator(5))
            ax.grid(alpha=0.3)
    for row in range(2):
        axes[row, 0].set_ylabel("h (cm)")
    legend_outside(fig, ncol=4)
    return fig


def contours(scene, ref, pred, *, threshold: float | None = None) -> Figure:
    """Plan views of h at the scene's contour times (reference above, PINN below), filled from the footprint
    threshold up (default H0/50, as the IoU; see footprint_threshold): what is left white is dry for every metric.
    Each time has its own colour scale (a spreading deposit is ten times thinner than the pile), shared by the
    reference and the PINN; the reference's footprint is outlined on the PINN's panel."""
    thr = footprint_threshold(scene, threshold)
    times = (list(scene.contour_times) or list(ref.t[:: max(1, len(ref.t) // 4)]))[:4]
    extent_x, extent_y = float(ref.x[-1] - ref.x[0]), float(ref.y[-1] - ref.y[0])
    panel_w = 4.2
    panel_h = panel_w * extent_y / extent_x if extent_x > 0 else panel_w
    fig, axes = plt.subplots(2, len(times), figsize=(panel_w * len(times) + 0.6, 2 * panel_h + 2.6),
                             sharex=True, sharey=True, squeeze=False, layout="constrained")
    for col, time in enumerate(times):
        k = _nearest(ref.t, time)
        vmax = float(max(ref.h[k].max(), pred["h"][k].max()))
        levels = np.linspace(thr, max(vmax, 2.0 * thr), N_LEVELS + 1)
        for row, (field, name) in enumerate(((ref.h[k], "reference (FV)"), (pred["h"][k], "PINN"))):
            ax = axes[row, col]
            # below the lowest level contourf leaves the cell unfilled: white is dry at the footprint threshold
            cs = ax.contourf(ref.x, ref.y, field.T, levels=levels, cmap="viridis")
            if row == 1:
                outline(ax, ref.x, ref.y, ref.h[k] > thr, colors="r", linewidths=1)
            ax.set_aspect("equal")
            ax.set_title(f"{name}, t = {ref.t[k]:.2f} s", fontsize=10)
            ax.xaxis.set_major_locator(MaxNLocator(4))
            ax.yaxis.set_major_locator(MaxNLocator(4))
            ax.grid(alpha=0.2)
        bar = fig.colorbar(cs, ax=axes[:, col], location="bottom", shrink=0.9, aspect=25)
        bar.set_label(f"h (mm), t = {ref.t[k]:.2f} s", fontsize=9)
        bar.formatter = matplotlib.ticker.FuncFormatter(lambda v, _: f"{1000 * v:.3g}")  # metres on the axis, mm shown
        bar.set_ticks(levels[::2])  # the first tick is the threshold itself
    for ax in axes[-1]:
        ax.set_xlabel("x (m)")
    for ax in axes[:, 0]:
        ax.set_ylabel("y (m)")
    fig.suptitle(f"h filled where h > {1000 * thr:.1f} mm (the footprint threshold of IoU and wetted area); "
                 "white: dry", fontsize=11)
    legend_outside(fig, [Line2D([], [], color="r", lw=1)], [f"reference footprint (h > {1000 * thr:.1f} mm)"],
                   where="lower center")
    return fig


def footprint(scene, ref, pred, scalars_area, *, threshold: float | None = None) -> Figure:
    thr = footprint_threshold(scene, threshold)
    fig, ax = plt.subplots(figsize=(6.4, 5.0), layout="constrained")
    outline(ax, ref.x, ref.y, ref.h[-1] > thr, colors="k")
    outline(ax, ref.x, ref.y, pred["h"][-1] > thr, colors="r", linestyles="--")
    a_pred, a_ref = scalars_area
    ax.plot([], [], "k-", label=f"reference: {a_ref:.4f} m²")
    ax.plot([], [], "r--", label=f"PINN: {a_pred:.4f} m²")
    # the whole domain, to its cell edges: an outline along the edge stays in view
    dx, dy = float(ref.x[1] - ref.x[0]), float(ref.y[1] - ref.y[0])
    ax.set_xlim(ref.x[0] - dx / 2, ref.x[-1] + dx / 2)
    ax.set_ylim(ref.y[0] - dy / 2, ref.y[-1] + dy / 2)
    return _plan_view(fig, ax, f"final footprint (t = {ref.t[-1]:.2f} s), h > H0/50 = {thr * 1000:.1f} mm")


def _plan_view(fig, ax, title: str) -> Figure:
    """Equal axes in metres, the title and a legend below the axes: the look of every map of the slope."""
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.2)
    legend_outside(fig, ncol=2)
    return fig


def wet_fraction(scene, ref, fraction: np.ndarray, n_members: int, *, threshold: float | None = None) -> Figure:
    """The final deposit's share of ensemble members wetted per cell, with the reference's footprint over it."""
    thr = footprint_threshold(scene, threshold)
    fig, ax = plt.subplots(figsize=(7.0, 5.0), layout="constrained")
    mesh = ax.pcolormesh(ref.x, ref.y, np.ma.masked_equal(fraction[-1], 0.0).T, cmap="viridis", vmin=0, vmax=1,
                         shading="nearest")
    fig.colorbar(mesh, ax=ax, label=f"share of the {n_members} members with h > {thr * 1000:.1f} mm (–)")
    outline(ax, ref.x, ref.y, ref.h[-1] > thr, colors="r")
    ax.plot([], [], "r-", label="reference footprint")
    ax.plot([], [], "s", color="white", mec="0.6", label="no member wet (not drawn)")
    return _plan_view(fig, ax, f"final deposit: where the members are wet (t = {ref.t[-1]:.2f} s)")


def diagnostics(series, *, threshold: float | None = None) -> Figure:
    """The flow's bulk quantities over time, PINN against reference. `threshold` (m), when given, is named in the
    wetted area's label (the area counts cells with h above it)."""
    t = series["t"]
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.4), layout="constrained")
    area = f"wetted area, h > {1000 * threshold:.1f} mm (m²)" if threshold is not None else "wetted area (m²)"
    panels = [("h_max", "h_max (m)"), ("mean_speed", "mass-weighted mean speed (m/s)"),
              ("centroid_x", "centroid x (m)"), ("volume", "volume (m³)"), ("wetted_area", area)]
    for ax, (key, label) in zip(axes.ravel(), panels):
        ax.plot(t, series[f"{key}_ref"], "k-", label="reference (FV)")
        ax.plot(t, series[key], "r--", label="PINN")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    ax = axes.ravel()[-1]
    ax.plot(series["centroid_x_ref"] - series["centroid_x_ref"][0], series["mean_speed_ref"], "k-", label="reference (FV)")
    ax.plot(series["centroid_x"] - series["centroid_x"][0], series["mean_speed"], "r--", label="PINN")
    ax.set_xlabel("centroid displacement (m)")
    ax.set_ylabel("mean speed (m/s)")
    ax.grid(alpha=0.3)
    legend_outside(fig, where="upper center")
    return fig


def error_vs_time(series) -> Figure:
    """RMSE of h (left axis) and IoU and V/V0 (right axis) at each snapshot; one legend above the axes."""
    fig, ax = plt.subplots(figsize=(6.6, 4.8), layout="constrained")
    lines = ax.plot(series["t"], 1000 * series["rmse_h_m"], "b-", label="RMSE of h over the grid (mm, left)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("RMSE of h (mm)")
    twin = ax.twinx()
    lines += twin.plot(series["t"], 100 * series["iou"], "g--", label="IoU of the footprints (%, right)")
    lines += twin.plot(series["t"], 100 * series["volume_ratio"], "m:", label="volume V/V0 (%, right)")
    twin.set_ylabel("IoU, V/V0 (%)")
    ax.grid(alpha=0.3)
    legend_outside(fig, lines, [line.get_label() for line in lines], ncol=2, where="upper center")
    return fig


def all_figures(scene, ref, pred, series, observations, history, *, threshold: float | None = None):
    """(name, figure) for every figure of a 2D run; `threshold`: the footprint depth (default H0/50)."""
    thr = footprint_threshold(scene, threshold)
    yield "profiles", profiles(scene, ref, pred, observations, threshold=thr)
    yield "contours", contours(scene, ref, pred, threshold=thr)
    yield "footprint", footprint(scene, ref, pred, (float(series["wetted_area"][-1]), float(series["wetted_area_ref"][-1])),
                                 threshold=thr)
    # the series' wetted area was counted at the scene's own threshold (evaluate2d.compare): name that one
    yield "diagnostics", diagnostics(series, threshold=footprint_threshold(scene))
    yield "error_vs_time", error_vs_time(series)
    if history is not None and len(history):
        yield "loss_history", loss_history(history)
