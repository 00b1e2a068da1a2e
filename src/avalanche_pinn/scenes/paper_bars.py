"""The paper's reported accuracy per scene: the bar a finished run's headline metrics are printed beside.

Copied from the paper's tables (1D: the metrics of section 4, the coupled case's u error on a grid the paper does not
state, compared here with rmse_u_wet_mean as the README explains; 2D: Table 3's PINN columns for C1-C4; pseudo-2D:
the final volume ratio of Appendix B). A scene without an entry prints its metrics alone.
Each entry: metric key in metrics.json -> (the paper's value, how it is shown, "lower" or "higher" is better).
"""
from __future__ import annotations

from typing import Any

# (value, format: "sci" | "pct" | "mm" | "ratio", better)
PAPER_BARS: dict[str, dict[str, tuple[float, str, str]]] = {
    "sh1d_coupled": {"rmse_h_mean": (4.3e-2, "sci", "lower"), "rmse_u_wet_mean": (7.9e-2, "sci", "lower")},
    "sh1d_decoupled_h": {"rmse_h_mean": (7.2e-3, "sci", "lower")},
    "sh1d_decoupled_u": {},
    "c1": {"iou_mean": (0.709, "pct", "higher"), "rmse_h_global_m": (3.1e-3, "mm", "lower")},
    "c2": {"iou_mean": (0.807, "pct", "higher"), "rmse_h_global_m": (2.7e-3, "mm", "lower")},
    "c3": {"iou_mean": (0.731, "pct", "higher"), "rmse_h_global_m": (4.7e-3, "mm", "lower")},
    "c4": {"iou_mean": (0.690, "pct", "higher"), "rmse_h_global_m": (6.7e-3, "mm", "lower")},
    "pseudo2d_15": {"volume_ratio_final": (0.675, "ratio", "higher")},
    "pseudo2d_20": {"volume_ratio_final": (0.745, "ratio", "higher")},
    "pseudo2d_30": {"volume_ratio_final": (0.967, "ratio", "higher")},
}
# what a scene without a bar shows (1D: the exact-solution errors; 2D: IoU and RMSE against the reference)
DEFAULT_HEADLINE = {1: ("rmse_h_mean", "rmse_u_wet_mean"), 2: ("iou_mean", "rmse_h_global_m")}
FORMATS = {"rmse_h_mean": "sci", "rmse_u_wet_mean": "sci", "rmse_u_mean": "sci", "iou_mean": "pct",
           "rmse_h_global_m": "mm", "volume_ratio_final": "ratio"}


def _show(value: float, fmt: str) -> str:
    if fmt == "pct":
        return f"{100 * value:.1f} %"
    if fmt == "mm":
        return f"{1000 * value:.2f} mm"
    if fmt == "ratio":
        return f"{value:.3f}"
    return f"{value:.2e}"


def headline(case: str, metrics: dict[str, Any], dimension: int) -> str:
    """One line: the case's headline metrics, each beside the paper's bar where it reports one
    ("rmse_h_mean 1.70e-03 (paper 4.30e-02), ...")."""
    bars = PAPER_BARS.get(case, {})
    keys = list(bars) or [k for k in DEFAULT_HEADLINE.get(dimension, ()) if k in metrics]
    parts = []
    for key in keys:
        if key not in metrics or not isinstance(metrics[key], (int, float)):
            continue
        fmt = bars[key][1] if key in bars else FORMATS.get(key, "sci")
        text = f"{key} {_show(float(metrics[key]), fmt)}"
        if key in bars:
            text += f" (paper {_show(bars[key][0], fmt)})"
        parts.append(text)
    return ", ".join(parts) if parts else "no headline metric"
