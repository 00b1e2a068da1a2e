"""Sparse deposit observations: sampled from the reference's final deposit (synthetic), or a user's CSV, validated.

The paper fits 10 deposit depths P1-P10 measured by Maeno et al. (2013); those measurements are not shipped, so the
platform samples the same points from its own finite-volume reference. A file has the columns x, y, t, h (SI: m, m,
s, m) and may name others (kept, not checked); it is parsed strictly (see load_observations).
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


def check_points_in_domain(points, scene, what: str = "case.observation_points_m") -> None:
    """ValueError naming the first point (x, y) outside the scene's domain: a synthetic observation there would be
    the edge cell's depth copied outward, so it is refused like the same point in a user's file."""
    for i, (x, y) in enumerate(points):
        if not (scene.x_min <= x <= scene.x_max and scene.y_min <= y <= scene.y_max):
            raise ValueError(f"{what}[{i}] = ({x}, {y}) m is outside the domain x in [{scene.x_min}, {scene.x_max}], "
                             f"y in [{scene.y_min}, {scene.y_max}] m")


MAX_DEPTH_FACTOR = 10.0  # a deposit depth above 10 H0 cannot come from a pile of height H0: a unit or typing error


def load_observations(path, scene) -> dict:
    """Read and validate an observations CSV against the scene; returns arrays x, y, t, h (SI).

    The file is parsed strictly: a header naming x, y, t, h (any order; further named columns, e.g. a point label,
    are kept unchecked), then rows with exactly as many fields as the header (no index column inferred, no trailing
    comma). Raises ValueError naming the file and the row (data rows count from 1, the header is line 1) for a
    missing or empty file, a missing, empty or repeated column name, a row with too many or too few fields,
    non-numeric / NaN / infinite values, h < 0 or h > 10 H0, points outside the scene's domain or time window, and
    one point (x, y, t) given twice with different depths; a point repeated with the same depth is a warning.
    """
    import csv
    import warnings

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"observations file {path}: not found")
    try:
        with open(path, newline="") as f:
            lines = [(n, row) for n, row in enumerate(csv.reader(f, skipinitialspace=True), start=1)
                     if row and any(cell.strip() for cell in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"observations file {path}: not a readable CSV ({e})") from None
    if not lines:
        raise ValueError(f"observations file {path}: empty (expected a header x,y,t,h and at least one row)")
    header_line, header = lines[0]
    header = [c.strip() for c in header]
    missing = [c for c in REQUIRED if c not in header]
    if missing:
        raise ValueError(f"observations file {path}: missing column(s) {', '.join(missing)} in the header "
                         f"{','.join(header)!r} (need x, y, t, h in m, m, s, m)")
    if "" in header or len(set(header)) < len(header):
        raise ValueError(f"observations file {path}, line {header_line}: header {','.join(header)!r} has an empty or "
                         "repeated column name (a trailing comma?)")
    rows = lines[1:]
    if not rows:
        raise ValueError(f"observations file {path}: no data rows")
    out = {c: np.empty(len(rows)) for c in REQUIRED}
    lo_x, hi_x = scene.x_min, scene.x_max
    lo_y, hi_y = getattr(scene, "y_min", None), getattr(scene, "y_max", None)
    h_max = MAX_DEPTH_FACTOR * float(getattr(scene, "H0", float("inf")))
    seen: dict = {}
    for i, (line, row) in enumerate(rows):
        where = f"observations file {path}, row {i + 1} (line {line})"
        if len(row) != len(header):
            trailing = " (a trailing comma?)" if len(row) == len(header) + 1 and not row[-1].strip() else ""
            raise ValueError(f"{where}: {len(row)} fields, the header has {len(header)}{trailing}")
        vals = {}
        for c, raw in zip(header, row):
            if c not in REQUIRED:
                continue
            try:
                val = float(raw)
            except (TypeError, ValueError):
                raise ValueError(f"{where}: column {c} = {raw!r} is not a number") from None
            if not math.isfinite(val):
                raise ValueError(f"{where}: column {c} = {raw!r} is not finite")
            vals[c] = val
        if vals["h"] < 0:
            raise ValueError(f"{where}: h = {vals['h']} m is negative")
        if vals["h"] > h_max:
            raise ValueError(f"{where}: h = {vals['h']} m exceeds {MAX_DEPTH_FACTOR:g} H0 = {h_max:g} m (a unit error?)")
        if not (lo_x <= vals["x"] <= hi_x):
            raise ValueError(f"{where}: x = {vals['x']} m is outside the domain [{lo_x}, {hi_x}] m")
        if lo_y is not None and not (lo_y <= vals["y"] <= hi_y):
            raise ValueError(f"{where}: y = {vals['y']} m is outside the domain [{lo_y}, {hi_y}] m")
        if not (0.0 <= vals["t"] <= scene.t_max + 1e-9):
            raise ValueError(f"{where}: t = {vals['t']} s is outside the time window [0, {scene.t_max}] s")
        key = (vals["x"], vals["y"], vals["t"])
        if key in seen:
            first_line, first_h = seen[key]
            if first_h != vals["h"]:
                raise ValueError(f"{where}: the point (x, y, t) = {key} is also on line {first_line} with a different "
                                 f"depth (h = {first_h} vs {vals['h']} m)")
            warnings.warn(f"observations file {path}, line {line}: the point (x, y, t) = {key} repeats line "
                          f"{first_line} (same depth; it counts twice in the data loss)", stacklevel=2)
        else:
            seen[key] = (line, vals["h"])
        for c in REQUIRED:
            out[c][i] = vals[c]
    return out
