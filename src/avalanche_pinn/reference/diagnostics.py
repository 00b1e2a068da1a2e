"""Integral diagnostics of a depth field (pure functions of arrays; SI units in 2D).

Every column is finite, also once the material has left the domain (a steep slope empties it through the open
downslope boundary) or thinned below the wetted threshold everywhere: the front (`runout`) and rear (`rear_x`) are
then the extent of the cells still holding material (h > h_dry), and with none left both are the domain's downslope
edge, which the whole deposit has passed; `centroid_x` with no volume left is that edge too.
"""
from __future__ import annotations

import numpy as np

COLUMNS_2D = ("time", "volume", "h_max", "mean_speed", "centroid_x", "wetted_area", "runout", "rear_x", "outflow")
COLUMNS_1D = ("time", "volume", "h_max", "mean_speed", "centroid_x", "wetted_length", "runout", "rear_x", "outflow")


def diagnostics_row(t, h, hu, hv, x, y, dx, dy, wet_threshold, outflow, h_dry) -> dict:
    """One row: volume (m^3), h_max (m), mass-weighted mean speed (m/s), centroid x (m), wetted area (m^2,
    h > wet_threshold), runout = the front x of the wetted area (m), its rear x, cumulative outflow (m^3)."""
    vol_cells = h.sum()
    volume = float(vol_cells) * dx * dy
    wet = h > h_dry
    speed = np.zeros_like(h)
    np.sqrt(hu * hu + hv * hv, out=speed, where=wet)
    # |hU| = h |U|: the mass-weighted mean speed is sum(h |U|) / sum(h)
    mean_speed = float(speed.sum() / vol_cells) if vol_cells > 0 else 0.0
    edge = float(x[-1] + 0.5 * dx)
    centroid_x = float((h.sum(axis=1) * x).sum() / vol_cells) if vol_cells > 0 else edge
    wetted = h > wet_threshold
    area = float(wetted.sum()) * dx * dy
    runout, rear = _extent(wetted.any(axis=1), (h > h_dry).any(axis=1), x, dx)
    return {
        "time": float(t),
        "volume": volume,
        "h_max": float(h.max()) if h.size else 0.0,
        "mean_speed": mean_speed,
        "centroid_x": centroid_x,
        "wetted_area": area,
        "runout": runout,
        "rear_x": rear,
        "outflow": float(outflow),
    }


def _extent(wetted_rows: np.ndarray, holding_rows: np.ndarray, x: np.ndarray, dx: float) -> tuple[float, float]:
    """(front, rear) x of the wetted cells, else of those holding any material, else the downslope edge twice."""
    for rows in (np.flatnonzero(wetted_rows), np.flatnonzero(holding_rows)):
        if rows.size:
            return float(x[rows[-1]] + 0.5 * dx), float(x[rows[0]] - 0.5 * dx)
    edge = float(x[-1] + 0.5 * dx)
    return edge, edge


def diagnostics_row_1d(t, h, hu, x, dx, wet_threshold, outflow, h_dry) -> dict:
    mass = h.sum()
    wet = h > h_dry
    speed = np.where(wet, np.abs(hu), 0.0)
    runout, rear = _extent(h > wet_threshold, wet, x, dx)
    wetted = h > wet_threshold
    return {
        "time": float(t),
        "volume": float(mass) * dx,
        "h_max": float(h.max()),
        "mean_speed": float(speed.sum() / mass) if mass > 0 else 0.0,
        "centroid_x": float((h * x).sum() / mass) if mass > 0 else float(x[-1] + 0.5 * dx),
        "wetted_length": float(wetted.sum()) * dx,
        "runout": runout,
        "rear_x": rear,
        "outflow": float(outflow),
    }


def wetted_area(h: np.ndarray, dx: float, dy: float, threshold: float) -> float:
    """Area (m^2) of the cells with h > threshold."""
    return float((np.asarray(h) > threshold).sum()) * dx * dy
