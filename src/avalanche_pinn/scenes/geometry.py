"""Where a 2D scene's material is and can be: the initial mass in label space (the flow map's labels) and the
kinematic bound on how far material can travel (the collocation envelope and the bounded volume term).
"""
from __future__ import annotations

import math

import numpy as np
import torch

LABEL_MARGIN = 3.0  # the label disc reaches R0 + 3 w: beyond it h0 < H0 e^-6 / 2


def kinematic_reach(scene, t):
    """How far beyond the initial footprint material can be at time t (numpy or torch): the frictionless dam-break
    front 2 sqrt(g_z H0) t plus free downslope acceleration g_x t^2 / 2; friction only slows the
    real front, so the bound is generous."""
    return 2.0 * math.sqrt(scene.g_z * scene.H0) * t + 0.5 * scene.g_x * t * t


def distance_beyond_footprint(scene, x, y):
    """Signed distance (m) to the initial footprint, negative inside (torch or numpy): the disc of radius R0 for a
    pile, the ridge |x - x_c| <= R0 for a strip. Smooth everywhere (the centre's kink rounded off at 0.1 mm)."""
    if scene.kind == "pile2d":
        return ((x - scene.x_c) ** 2 + (y - scene.y_c) ** 2 + 1e-8) ** 0.5 - scene.R0
    return ((x - scene.x_c) ** 2 + 1e-8) ** 0.5 - scene.R0 + 0.0 * y


def room_to_reach(scene, x, y, t, margin: float = 0.0):
    """kinematic_reach(t) + margin - distance_beyond_footprint(x, y) (numpy or torch): >= 0 where material can be
    at time t, negative beyond the bound (the bounded volume term, loss.volume_within_reach)."""
    return kinematic_reach(scene, t) + margin - distance_beyond_footprint(scene, x, y)


class LabelRegion:
    """Where the initial mass is, in label space: a pile's disc r <= R0 + 3 w (w its rim's width), a strip's ridge
    |x - x_c| <= R0 across the whole width."""

    def __init__(self, scene, edge_width: float) -> None:
        self.scene = scene
        self.edge_width = float(edge_width)
        if scene.kind == "pile2d":
            self.radius = scene.R0 + LABEL_MARGIN * edge_width
            self.lower = (scene.x_c - self.radius, scene.y_c - self.radius)
            self.upper = (scene.x_c + self.radius, scene.y_c + self.radius)
        else:
            self.radius = scene.R0
            self.lower = (scene.x_c - scene.R0, scene.y_min)
            self.upper = (scene.x_c + scene.R0, scene.y_max)

    def sample(self, n: int, uniform) -> list[torch.Tensor]:
        """n labels uniform in area over the region; uniform(n, lo, hi) draws from the caller's generator."""
        return self._uniform_labels(n, uniform)

    def _uniform_labels(self, n: int, uniform) -> list[torch.Tensor]:
        sc = self.scene
        if sc.kind == "pile2d":
            radius = self.radius * uniform(n, 0.0, 1.0).sqrt()
            angle = uniform(n, 0.0, 2.0 * math.pi)
            return [sc.x_c + radius * torch.cos(angle), sc.y_c + radius * torch.sin(angle)]
        return [uniform(n, self.lower[0], self.upper[0]), uniform(n, self.lower[1], self.upper[1])]

    def lattice(self, spacing: float) -> tuple[np.ndarray, np.ndarray]:
        """Cell centres of a square lattice of the given spacing over the region."""
        xs = np.arange(self.lower[0] + spacing / 2, self.upper[0], spacing)
        ys = np.arange(self.lower[1] + spacing / 2, self.upper[1], spacing)
        xx, yy = np.meshgrid(xs, ys, indexing="ij")
        xx, yy = xx.ravel(), yy.ravel()
        if self.scene.kind == "pile2d":
            keep = (xx - self.scene.x_c) ** 2 + (yy - self.scene.y_c) ** 2 <= self.radius**2
            xx, yy = xx[keep], yy[keep]
        return xx, yy
