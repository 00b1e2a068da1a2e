"""Observation blocks: what was measured, how the solver's final deposit maps onto it, and its noise.

Kinds (chosen from the file):
- ``points``: a CSV with columns x, y, t, h (m, m, s, m; the project's observations format), final-time depths;
- ``map``: an .npz with ``h`` (nx, ny) on the reference grid (optional ``x``, ``y`` cell centres, checked): every
  cell's final depth, the form a photogrammetric survey gives;
- ``footprint``: a boolean mask .npy (nx, ny) on the reference grid, or a polygon CSV with columns x, y (vertices, m):
  the wetted footprint (h > H0/50), fitted through its area, centroid, spread and front/back positions;
- ``area``: one wetted-area value (m^2), used by the TITAN2D demonstration.
Each block whitens its values by a per-value scale so that its noise is isotropic: depths in mm (noise sigma =
calibrate.noise_mm), footprint lengths in units of calibrate.footprint_sigma_m (area: sigma x perimeter).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

FOOTPRINT_FEATURES = ("area_m2", "centroid_x_m", "std_x_m", "std_y_m", "x_front_m", "x_back_m")


@dataclass
class Block:
    name: str
    kind: str  # points | map | footprint | area
    observed: np.ndarray  # physical units
    scale: np.ndarray  # per value: whitened = value / scale
    noise: float  # noise sigma in whitened units (0: exact data)
    extract: Callable[[Any], np.ndarray] = field(repr=False)  # Run -> values (physical units)
    unit: str = "m"
    meta: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        return int(self.observed.size)


def bilinear_many(field2d: np.ndarray, xc: np.ndarray, yc: np.ndarray, px: np.ndarray, py: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a cell-centred field (nx, ny) at many points, clamped like the reference's own
    sampler (reference.observations.bilinear); negative values clipped at 0 like sample_observations."""
    fx = np.clip((px - xc[0]) / (xc[1] - xc[0]), 0.0, len(xc) - 1.0)
    fy = np.clip((py - yc[0]) / (yc[1] - yc[0]), 0.0, len(yc) - 1.0)
    i = np.minimum(np.floor(fx).astype(int), len(xc) - 2)
    j = np.minimum(np.floor(fy).astype(int), len(yc) - 2)
    a, b = fx - i, fy - j
    v = ((1 - a) * (1 - b) * field2d[i, j] + a * (1 - b) * field2d[i + 1, j] + (1 - a) * b * field2d[i, j + 1]
         + a * b * field2d[i + 1, j + 1])
    return np.maximum(v, 0.0)


def footprint_features(mask: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Area, centroid x, spread (std) in x and y, front (max x) and back (min x) of a wetted mask (nx, ny)."""
    dx, dy = float(x[1] - x[0]), float(y[1] - y[0])
    ii, jj = np.nonzero(mask)
    if ii.size == 0:
        return np.zeros(len(FOOTPRINT_FEATURES))
    xs, ys = x[ii], y[jj]
    return np.array([ii.size * dx * dy, xs.mean(), xs.std(), ys.std(), xs.max() + dx / 2, xs.min() - dx / 2])


def perimeter(mask: np.ndarray, dx: float, dy: float) -> float:
    m = np.pad(mask.astype(bool), 1)
    return float(np.sum(m[1:, :] != m[:-1, :]) * dy + np.sum(m[:, 1:] != m[:, :-1]) * dx)


def points_block(px, py, observed, noise_mm: float, x, y, name: str = "points") -> Block:
    px, py = np.asarray(px, float), np.asarray(py, float)
    return Block(name=name, kind="points", observed=np.asarray(observed, float), scale=np.full(px.size, 1e-3),
                 noise=float(noise_mm), extract=_PointsExtract(px, py), unit="m",
                 meta={"x": px.tolist(), "y": py.tolist()})


class _PointsExtract:  # a class, not a closure: blocks travel to worker processes in the twin study
    def __init__(self, px, py):
        self.px, self.py = px, py

    def __call__(self, run) -> np.ndarray:
        return bilinear_many(run.h, run.x, run.y, self.px, self.py)


class _MapExtract:
    def __call__(self, run) -> np.ndarray:
        return np.asarray(run.h, float).ravel()


class _FootprintExtract:
    def __init__(self, threshold: float):
        self.threshold = threshold

    def __call__(self, run) -> np.ndarray:
        return footprint_features(run.h > self.threshold, run.x, run.y)


class _AreaExtract:
    def __init__(self, threshold: float):
        self.threshold = threshold

    def __call__(self, run) -> np.ndarray:
        dx, dy = float(run.x[1] - run.x[0]), float(run.y[1] - run.y[0])
        return np.array([np.count_nonzero(run.h > self.threshold) * dx * dy])


def map_block(h_obs: np.ndarray, noise_mm: float, name: str = "map") -> Block:
    h_obs = np.asarray(h_obs, float)
    return Block(name=name, kind="map", observed=h_obs.ravel(), scale=np.full(h_obs.size, 1e-3),
                 noise=float(noise_mm), extract=_MapExtract(), unit="m", meta={"shape": list(h_obs.shape)})


def footprint_block(mask: np.ndarray, x, y, threshold: float, sigma_m: float, name: str = "footprint") -> Block:
    feats = footprint_features(mask, x, y)
    per = perimeter(mask, float(x[1] - x[0]), float(y[1] - y[0]))
    scale = np.full(len(FOOTPRINT_FEATURES), float(sigma_m))
    scale[0] = max(sigma_m * per, sigma_m**2)
    return Block(name=name, kind="footprint", observed=feats, scale=scale, noise=1.0,
                 extract=_FootprintExtract(threshold), unit="m / m^2",
                 meta={"features": list(FOOTPRINT_FEATURES), "perimeter_m": per, "mask": mask})


def area_block(area_m2: float, sigma_m2: float, threshold: float, name: str = "area") -> Block:
    return Block(name=name, kind="area", observed=np.array([float(area_m2)]), scale=np.array([float(sigma_m2)]),
                 noise=1.0, extract=_AreaExtract(threshold), unit="m^2")


# ---- files -----------------------------------------------------------------------------------------------------
def _csv_columns(path: Path) -> list:
    import pandas as pd

    try:
        return [str(c).strip() for c in pd.read_csv(path, nrows=0, skipinitialspace=True).columns]
    except Exception as e:
        raise ValueError(f"observations file {path}: not a readable CSV ({e})")


def _polygon_mask(path: Path, scene, x, y) -> np.ndarray:
    import pandas as pd
    from matplotlib.path import Path as MplPath

    df = pd.read_csv(path, skipinitialspace=True)
    df.columns = [str(c).strip() for c in df.columns]
    try:
        xy = df[["x", "y"]].to_numpy(dtype=float)
    except ValueError:
        raise ValueError(f"footprint polygon {path}: columns x, y must be numbers")
    if len(xy) < 3 or not np.all(np.isfinite(xy)):
        raise ValueError(f"footprint polygon {path}: need >= 3 finite vertices (x, y in m)")
    for k, (vx, vy) in enumerate(xy):
        if not (scene.x_min <= vx <= scene.x_max and scene.y_min <= vy <= scene.y_max):
            raise ValueError(f"footprint polygon {path}, row {k + 1}: vertex ({vx}, {vy}) m is outside the domain "
                             f"x in [{scene.x_min}, {scene.x_max}], y in [{scene.y_min}, {scene.y_max}]")
    X, Y = np.meshgrid(x, y, indexing="ij")
    inside = MplPath(xy).contains_points(np.c_[X.ravel(), Y.ravel()])
    return inside.reshape(X.shape)


def load_block(path: Any, scene, x: np.ndarray, y: np.ndarray, spec) -> Block:
    """One observation block from a file, validated against the scene and its reference grid (ValueError, one
    line, naming the file)."""
    from ..reference.observations import load_observations

    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise ValueError(f"observations file {p}: not found")
    suffix = p.suffix.lower()
    nx, ny = len(x), len(y)
    if suffix == ".csv":
        cols = _csv_columns(p)
        if "h" in cols or "t" in cols:
            obs = load_observations(p, scene)
            bad = np.nonzero(np.abs(obs["t"] - scene.t_max) > 1e-6)[0]
            if bad.size:
                i = int(bad[0])
                raise ValueError(f"observations file {p}, row {i + 1}: t = {obs['t'][i]} s is not the case's t_max = "
                                 f"{scene.t_max} s (only final deposits are fitted)")
            return points_block(obs["x"], obs["y"], obs["h"], spec.noise_mm, x, y, name=p.stem)
        if cols[:2] == ["x", "y"] or set(cols) == {"x", "y"}:
            mask = _polygon_mask(p, scene, x, y)
            if not mask.any():
                raise ValueError(f"footprint polygon {p}: contains no cell centre of the {nx} x {ny} grid")
            return footprint_block(mask, x, y, scene.wet_threshold, spec.footprint_sigma_m, name=p.stem)
        raise ValueError(f"observations file {p}: columns {cols}; expected x, y, t, h (points) or x, y (polygon)")
    if suffix == ".npy":
        try:
            mask = np.load(p, allow_pickle=False)
        except Exception as e:
            raise ValueError(f"footprint mask {p}: not a readable .npy ({e})")
        if mask.shape != (nx, ny):
            raise ValueError(f"footprint mask {p}: shape {mask.shape}, the reference grid is ({nx}, {ny}) "
                             f"at reference.dx")
        if mask.dtype != bool:
            if not np.isin(mask, (0, 1)).all():
                raise ValueError(f"footprint mask {p}: values must be booleans or 0/1")
            mask = mask.astype(bool)
        if not mask.any():
            raise ValueError(f"footprint mask {p}: no wetted cell")
        return footprint_block(mask, x, y, scene.wet_threshold, spec.footprint_sigma_m, name=p.stem)
    if suffix == ".npz":
        try:
            with np.load(p, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except Exception as e:
            raise ValueError(f"deposit map {p}: not a readable .npz ({e})")
        if "h" not in arrays:
            raise ValueError(f"deposit map {p}: no array 'h' (final depth, m, shape (nx, ny))")
        h = arrays["h"]
        if h.ndim == 3:  # a reference.npz: its last snapshot
            t = arrays.get("t")
            if t is not None and abs(float(t[-1]) - scene.t_max) > 1e-6:
                raise ValueError(f"deposit map {p}: last time {float(t[-1])} s is not the case's t_max = "
                                 f"{scene.t_max} s")
            h = h[-1]
        if h.shape != (nx, ny):
            raise ValueError(f"deposit map {p}: h has shape {h.shape}, the reference grid is ({nx}, {ny})")
        for name, ref in (("x", x), ("y", y)):
            if name in arrays and (arrays[name].shape != ref.shape or np.max(np.abs(arrays[name] - ref)) > 1e-6):
                raise ValueError(f"deposit map {p}: its {name} cell centres differ from the reference grid's")
        if not np.all(np.isfinite(h)):
            raise ValueError(f"deposit map {p}: h has non-finite values")
        return map_block(h, spec.noise_mm, name=p.stem)
    raise ValueError(f"observations file {p}: unknown kind {suffix!r}; expected .csv (points or polygon), "
                     f".npy (footprint mask) or .npz (deposit map)")


def observation_paths(value: Any) -> list:
    """data.observations as a list of paths (a path, a comma list or a list; null: none)."""
    from .spec import _plain

    value = _plain(value)
    if value is None or value == "":
        return []
    if isinstance(value, str):
        return [s.strip() for s in value.split(",") if s.strip()]
    return [str(v) for v in value]


def noisy(values: np.ndarray, scale: np.ndarray, noise: float, rng: Optional[np.random.Generator]) -> np.ndarray:
    """values + Gaussian noise of sigma noise x scale (physical units)."""
    if rng is None or noise == 0:
        return np.asarray(values, float).copy()
    return values + noise * scale * rng.standard_normal(values.shape)


def check_finite_angles(theta: dict) -> None:
    for k, v in theta.items():
        if not math.isfinite(v):
            raise ValueError(f"{k}={v} is not finite")
