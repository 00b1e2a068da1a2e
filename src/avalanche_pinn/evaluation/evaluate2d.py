"""Evaluation of a 2D network against the finite-volume reference on the reference's grid and snapshot times."""
from __future__ import annotations

import numpy as np

from ..models.formulations import eulerian_fields_on_grid
from ..reference.api import ReferenceResult
from . import metrics

REST_SPEED = 1e-3  # m/s: a reference cell slower than this is at rest (the solver's deposits are exactly 0)


def predict_on_grid(net, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """h, u, v of shape (nt, nx, ny) of an Eulerian network at the grid's cell centres and times. A formulation puts
    its own fields on a grid (models/formulations.py: Formulation.fields_on_grid)."""
    return eulerian_fields_on_grid(net, x, y, t)

def flow_diagnostics(h, u, v, x, y, threshold: float) -> dict[str, np.ndarray]:
    """Per-time h_max, volume, mass-weighted mean speed, centroid x, wetted area and runout (front x)."""
    cell = float((x[1] - x[0]) * (y[1] - y[0]))
    vol = metrics.volume(h, cell)
    speed = np.sqrt(u * u + v * v)
    hs = np.clip(h, 0.0, None)
    mass = hs.sum(axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_speed = np.where(mass > 0, (hs * speed).sum(axis=(1, 2)) / mass, 0.0)
        centroid_x = np.where(mass > 0, (hs * x[None, :, None]).sum(axis=(1, 2)) / mass, np.nan)
    wet = h > threshold
    any_x = wet.any(axis=2)
    runout = np.array([x[row].max() if row.any() else np.nan for row in any_x])
    return {"h_max": h.max(axis=(1, 2)), "volume": vol, "mean_speed": mean_speed, "centroid_x": centroid_x,
            "wetted_area": metrics.wetted_area(h, threshold, cell), "runout_x": runout}


def depth_rmse_at_points(h: np.ndarray, h_ref: np.ndarray, x: np.ndarray, y: np.ndarray, points) -> float:
    """RMSE of h against h_ref (nx, ny) on the grid of cell centres x, y, read in the cells that hold the points."""
    cells = [(int(np.argmin(np.abs(x - px))), int(np.argmin(np.abs(y - py)))) for px, py in points]
    return float(np.sqrt(np.mean([(h[i, j] - h_ref[i, j]) ** 2 for i, j in cells])))


def compare(pred: dict, ref, scene) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """metrics.json scalars and the time series behind them (PINN vs reference)."""
    threshold = scene.wet_threshold
    rmse_t = metrics.rmse_over_space(pred["h"], ref.h)
    iou_t = metrics.iou(pred["h"] > threshold, ref.h > threshold)
    diag_p = flow_diagnostics(pred["h"], pred["u"], pred["v"], ref.x, ref.y, threshold)
    diag_r = flow_diagnostics(ref.h, ref.u, ref.v, ref.x, ref.y, threshold)
    v0 = scene.volume
    # where the reference has stopped (wet, slower than REST_SPEED) in the window's second half: the PINN's speed there
    late = (ref.t >= 0.5 * ref.t[-1])[:, None, None]
    rest = late & (ref.h > threshold) & (np.hypot(ref.u, ref.v) < REST_SPEED)
    area_p, area_r = float(diag_p["wetted_area"][-1]), float(diag_r["wetted_area"][-1])
    scalars = {
        "rmse_h_global_m": metrics.time_mean(rmse_t),
        "iou_mean": metrics.time_mean(iou_t),
        "depth_l1_rel_mean": metrics.time_mean(metrics.relative_l1(pred["h"], ref.h)),
        "speed_at_ref_rest_m_s": metrics.speed_where_at_rest(pred["h"], np.hypot(pred["u"], pred["v"]), rest),
        "wetted_area_final_m2": area_p,
        "wetted_area_ref_final_m2": area_r,
        "area_excess_pct": 100.0 * (area_p - area_r) / area_r if area_r > 0 else float("nan"),
        "volume_ratio_final": float(diag_p["volume"][-1] / v0),
        "volume_ratio_min": float(np.min(diag_p["volume"] / v0)),
        # a volume bar is one-sided; mass created (an early film) shows only here
        "volume_ratio_max": float(np.max(diag_p["volume"] / v0)),
        "h_max_final_m": float(diag_p["h_max"][-1]),
        "h_max_ref_final_m": float(diag_r["h_max"][-1]),
        "mean_speed_peak_m_s": float(np.max(diag_p["mean_speed"])),
        "mean_speed_ref_peak_m_s": float(np.max(diag_r["mean_speed"])),
        "rmse_h_final_m": float(rmse_t[-1]),
        "iou_final": float(iou_t[-1]),
    }
    points = getattr(scene, "observation_points", ())
    if points:  # the final deposit's depth at the scene's data points (C4: P1-P10)
        scalars["rmse_h_at_points_final_m"] = depth_rmse_at_points(pred["h"][-1], ref.h[-1], ref.x, ref.y, points)
    series = {"t": ref.t, "rmse_h_m": rmse_t, "iou": iou_t, "volume_ratio": diag_p["volume"] / v0}
    for k, val in diag_p.items():
        series[f"{k}"] = val
        series[f"{k}_ref"] = diag_r[k]
    return scalars, series


class Evaluator2D:
    """val/* scalars during training on a subsampled reference grid (every `stride`-th cell, a few times)."""

    def __init__(self, scene, ref, predict=predict_on_grid, stride: int = 2, n_times: int = 6) -> None:
        self.scene = scene
        self.predict = predict  # (net, x, y, t) -> {h, u, v}: the formulation's fields on a grid
        idx_t = np.unique(np.linspace(0, len(ref.t) - 1, n_times).round().astype(int))
        sub = lambda field: field[idx_t][:, ::stride, ::stride]
        self.ref = ReferenceResult(x=ref.x[::stride], t=ref.t[idx_t], h=sub(ref.h), u=sub(ref.u), y=ref.y[::stride],
                                   v=sub(ref.v))

    def __call__(self, net) -> dict[str, float]:
        pred = self.predict(net, self.ref.x, self.ref.y, self.ref.t)
        scalars, _ = compare(pred, self.ref, self.scene)
        return {k: scalars[k] for k in ("rmse_h_global_m", "iou_mean", "volume_ratio_final", "volume_ratio_min",
                                    "volume_ratio_max")}


def residual_moment_rms(moments: dict[str, np.ndarray]) -> float:
    """The root mean square over the snapshots of |M0|^2 + |M1|^2 (the residual's mass-weighted moments), in g."""
    squares = sum(np.asarray(moments[k]) ** 2 for k in moments if k.startswith(("mean_r", "first_")))
    return float(np.sqrt(np.mean(squares)))
