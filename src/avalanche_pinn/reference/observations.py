"""Sparse deposit observations: sampled from the reference's final deposit (synthetic), or a user's CSV, validated.

The paper fits 10 deposit depths P1-P10 measured by Maeno et al. (2013); those measurements are not shipped, so the
platform samples the same points from its own finite-volume reference. A file has columns x, y, t, h (SI: m, m, s,
m); extra columns are kept but not checked.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

REQUIRED = ("x", "y", "t", "h")


def bilinear(field: np.ndarray, xc: np.ndarray, yc: np.ndarray, x: float, y: float) -> float:
    """Bilinear interpolation of a cell-centred field (nx, ny) at (x, y); constant beyond the outer centres."""
    fx = np.clip((x - xc[0]) / (xc[1] - xc[0]), 0.0, len(xc) - 1.0)
    fy = np.clip((y - yc[0]) / (yc[1] - yc[0]), 0.0, len(yc) - 1.0)
    i = min(int(math.floor(fx)), len(xc) - 2)
    j = min(int(math.floor(fy)), len(yc) - 2)
    a, b = fx - i, fy - j
    return float(
        (1 - a) * (1 - b) * field[i, j] + a * (1 - b) * field[i + 1, j] + (1 - a) * b * field[i, j + 1]
        + a * b * field[i + 1, j + 1]
    )


def sample_observations(result, points, t: float | None = None) -> dict:
    """Depths at `points` ((x, y) in m) from the result's snapshot at time t (default: the final one)."""
    k = len(result.t) - 1 if t is None else int(np.argmin(np.abs(result.t - t)))
    xs = np.array([p[0] for p in points], dtype=float)
    ys = np.array([p[1] for p in points], dtype=float)
    hs = np.array([max(bilinear(result.h[k], result.x, result.y, x, y), 0.0) for x, y in zip(xs, ys)])
    return {"x": xs, "y": ys, "t": np.full(len(xs), float(result.t[k])), "h": hs}


def observations_csv_text(obs: dict) -> str:
    lines = ["x,y,t,h"]
    for x, y, t, h in zip(obs["x"], obs["y"], obs["t"], obs["h"]):
        lines.append(",".join(repr(float(v)) for v in (x, y, t, h)))
    return "\n".join(lines) + "\n"


def load_observations(path, scene) -> dict:
    """Read and validate an observations CSV against the scene; returns arrays x, y, t, h (SI).

    Raises ValueError naming the file (and the row: data rows count from 1, the header is line 1) for a missing or
    empty file, missing columns, non-numeric / NaN / infinite values, h < 0, or points outside the scene's domain or
    time window.
    """
    import pandas as pd

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"observations file {path}: not found")
    try:
        df = pd.read_csv(path, dtype=str, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise ValueError(f"observations file {path}: empty (expected a header x,y,t,h and at least one row)")
    except Exception as e:  # malformed CSV
        raise ValueError(f"observations file {path}: not a readable CSV ({e})")
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in REQUIRED if c not in df.columns]
    if missing:
        raise ValueError(
            f"observations file {path}: missing column(s) {', '.join(missing)} (need x, y, t, h in m, m, s, m)"
        )
    if len(df) == 0:
        raise ValueError(f"observations file {path}: no data rows")
    out = {c: np.empty(len(df)) for c in REQUIRED}
    lo_x, hi_x = scene.x_min, scene.x_max
    lo_y, hi_y = getattr(scene, "y_min", None), getattr(scene, "y_max", None)
    for i, row in enumerate(df[list(REQUIRED)].itertuples(index=False)):
        where = f"observations file {path}, row {i + 1} (line {i + 2})"
        vals = {}
        for c, raw in zip(REQUIRED, row):
            try:
                val = float(raw)
            except (TypeError, ValueError):
                raise ValueError(f"{where}: column {c} = {raw!r} is not a number")
            if not math.isfinite(val):
                raise ValueError(f"{where}: column {c} = {raw!r} is not finite")
            vals[c] = val
        if vals["h"] < 0:
            raise ValueError(f"{where}: h = {vals['h']} m is negative")
        if not (lo_x <= vals["x"] <= hi_x):
            raise ValueError(f"{where}: x = {vals['x']} m is outside the domain [{lo_x}, {hi_x}] m")
        if lo_y is not None and not (lo_y <= vals["y"] <= hi_y):
            raise ValueError(f"{where}: y = {vals['y']} m is outside the domain [{lo_y}, {hi_y}] m")
        if not (0.0 <= vals["t"] <= scene.t_max + 1e-9):
            raise ValueError(f"{where}: t = {vals['t']} s is outside the time window [0, {scene.t_max}] s")
        for c in REQUIRED:
            out[c][i] = vals[c]
    return out
