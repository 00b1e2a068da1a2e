"""Evaluation of a 1D network against the exact similarity solution on a uniform (x, t) grid."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from . import metrics


@dataclass
class Grid1D:
    x: np.ndarray  # (nx,)
    t: np.ndarray  # (nt,)

    @classmethod
    def for_scene(cls, scene, nx: int, nt: int) -> "Grid1D":
        return cls(np.linspace(scene.x_min, scene.x_max, nx), np.linspace(0.0, scene.t_max, nt))


def predict_fields(net, scene, grid: Grid1D, exact: tuple | None = None) -> dict[str, np.ndarray]:
    """Network fields on the grid, (nt, nx) each; a field the scene prescribes is the exact one.
    `exact` = (h_exact, u_exact) on the grid, when the caller has them already."""
    tt, xx = np.meshgrid(grid.t, grid.x, indexing="ij")
    param = next(net.parameters())
    coords = torch.as_tensor(np.stack([xx.ravel(), tt.ravel()], axis=1), dtype=param.dtype, device=param.device)
    with torch.no_grad():
        out = net(coords).cpu().double().numpy()
    h_exact, u_exact = exact if exact is not None else scene.exact(xx, tt)
    fields = {"h": h_exact.copy(), "u": u_exact.copy()}
    for k, name in enumerate(net.outputs):
        fields[name] = out[:, k].reshape(xx.shape)
    fields["h_exact"], fields["u_exact"] = h_exact, u_exact
    return fields


def error_metrics(fields: dict[str, np.ndarray], outputs) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """Scalars for metrics.json and the time series behind them.

    rmse_u_mean compares over the whole grid (exact u = 0 where dry); rmse_u_wet_mean over the exact support only,
    since where h = 0 the equations leave u undetermined.
    """
    scalars: dict[str, float] = {}
    series: dict[str, np.ndarray] = {}
    if "h" in outputs:
        series["rmse_h"] = metrics.rmse_over_space(fields["h"], fields["h_exact"])
        scalars["rmse_h_mean"] = metrics.time_mean(series["rmse_h"])
        scalars["rmse_h_max"] = float(np.nanmax(series["rmse_h"]))
    if "u" in outputs:
        wet = fields["h_exact"] > 0
        series["rmse_u"] = metrics.rmse_over_space(fields["u"], fields["u_exact"])
        series["rmse_u_wet"] = metrics.rmse_over_space(fields["u"], fields["u_exact"], wet)
        scalars["rmse_u_mean"] = metrics.time_mean(series["rmse_u"])
        scalars["rmse_u_wet_mean"] = metrics.time_mean(series["rmse_u_wet"])
    return scalars, series


class Evaluator1D:
    """Callable used during training for val/* scalars (a low loss is not a right answer)."""

    def __init__(self, scene, nx: int = 401, nt: int = 81) -> None:
        self.scene = scene
        self.grid = Grid1D.for_scene(scene, nx, nt)
        tt, xx = np.meshgrid(self.grid.t, self.grid.x, indexing="ij")
        self.exact = scene.exact(xx, tt)  # computed once, reused at every validation

    def __call__(self, net) -> dict[str, float]:
        scalars, _ = error_metrics(predict_fields(net, self.scene, self.grid, self.exact), net.outputs)
        return {k.replace("_mean", ""): v for k, v in scalars.items() if k.endswith("_mean")}
