"""Where material can be: a space-time envelope for concentrating collocation points (2D scenes are ~99 % dry).

Two sources:
- `from_reference`: the reference solution's wetted region (h > threshold at each snapshot), dilated by `margin_m` in
  space and taken as the union over neighbouring snapshots, so a point between two snapshots is covered by both.
- `kinematic`: no solution needed (a forward solver's choice): everything within reach of a front that leaves the
  initial mass at the dam-break front speed 2 sqrt(g_z H0) (Ritter's, frictionless) and is accelerated downslope by
  g_x with no friction at all, r(t) <= 2 c0 t + g_x t^2 / 2 beyond the initial footprint plus `margin_m`. Friction only
  slows the real front, so the bound is generous early and covers the whole domain once r(t) does.
"""
from __future__ import annotations

import numpy as np
import torch

from ..scenes.geometry import distance_beyond_footprint, kinematic_reach


class SpaceTimeEnvelope:
    def __init__(self, mask: np.ndarray, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> None:
        self.mask = torch.as_tensor(mask, dtype=torch.bool)
        self.x0, self.dx = float(x[0]), float(x[1] - x[0])
        self.y0, self.dy = float(y[0]), float(y[1] - y[0])
        self.t = torch.as_tensor(t, dtype=torch.float32)

    @classmethod
    def from_reference(cls, ref, threshold: float, margin_m: float) -> "SpaceTimeEnvelope":
        wet = ref.h > threshold
        cells = max(1, int(np.ceil(margin_m / ref.dx)))
        dilated = wet.copy()
        for axis in (1, 2):  # square dilation, one cell at a time along each axis
            for _ in range(cells):
                grown = dilated.copy()
                grown[:, 1:] |= dilated[:, :-1] if axis == 1 else False
                grown[:, :-1] |= dilated[:, 1:] if axis == 1 else False
                if axis == 2:
                    grown[:, :, 1:] |= dilated[:, :, :-1]
                    grown[:, :, :-1] |= dilated[:, :, 1:]
                dilated = grown
        union = dilated.copy()
        union[1:] |= dilated[:-1]
        union[:-1] |= dilated[1:]
        return cls(union, ref.x, ref.y, ref.t)

    @classmethod
    def kinematic(cls, scene, margin_m: float, n_space: tuple[int, int] = (121, 81), n_times: int = 48) -> "SpaceTimeEnvelope":
        x = np.linspace(scene.x_min, scene.x_max, n_space[0])
        y = np.linspace(scene.y_min, scene.y_max, n_space[1])
        t = np.linspace(0.0, scene.t_max, n_times)
        reach = kinematic_reach(scene, t) + margin_m
        X, Y = np.meshgrid(x, y, indexing="ij")
        beyond = np.maximum(distance_beyond_footprint(scene, X, Y), 0.0)
        mask = beyond[None] <= reach[:, None, None]
        # a point between two grid times counts as inside when either neighbour's mask has it (as from_reference)
        union = mask.copy()
        union[1:] |= mask[:-1]
        union[:-1] |= mask[1:]
        return cls(union, x, y, t)

    def to(self, device) -> "SpaceTimeEnvelope":
        self.mask = self.mask.to(device)
        self.t = self.t.to(device)
        return self

    def contains(self, coords: torch.Tensor) -> torch.Tensor:
        """Boolean per point (x, y, t): inside the envelope at the nearest snapshot time."""
        nx, ny = self.mask.shape[1], self.mask.shape[2]
        i = ((coords[:, 0] - self.x0) / self.dx).round().long().clamp(0, nx - 1)
        j = ((coords[:, 1] - self.y0) / self.dy).round().long().clamp(0, ny - 1)
        k = torch.bucketize(coords[:, 2].contiguous(), (self.t[1:] + self.t[:-1]) / 2)
        return self.mask[k, i, j]

    def fraction(self) -> float:
        """Share of the space-time grid inside the envelope."""
        return float(self.mask.float().mean())
