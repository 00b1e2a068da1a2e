"""Sparse deposit observations for the 2D data loss: a user's file, the case's points, or N per profile."""
from __future__ import annotations

import numpy as np

from ..reference.observations import check_points_in_domain, load_observations, sample_observations


def profile_points(ref, scene, n_per_profile: int) -> list[tuple[float, float]]:
    """N points on the centreline (y = y_c) and N on the cross-slope line (x = x_c), evenly over the final
    deposit's wetted extent along each line (the minimum-data study, paper section 5.3)."""
    h = ref.h[-1]
    thr = scene.wet_threshold
    j = int(np.argmin(np.abs(ref.y - scene.y_c)))
    i = int(np.argmin(np.abs(ref.x - scene.x_c)))
    wet_x = ref.x[h[:, j] > thr]
    wet_y = ref.y[h[i, :] > thr]
    points = []
    for wet, along_x in ((wet_x, True), (wet_y, False)):
        lo, hi = (wet.min(), wet.max()) if len(wet) else (-scene.R0, scene.R0)
        # interior of the wetted extent: the ends are where the deposit thins to the threshold
        values = np.linspace(lo, hi, n_per_profile + 2)[1:-1]
        points += [(float(v), scene.y_c) if along_x else (scene.x_c, float(v)) for v in values]
    return points


def build_observations(scene, ref, source: str | None, n_per_profile: int | None) -> tuple[np.ndarray, dict]:
    """(N, 4) array x, y, t, h and a description. source: a CSV path (validated) or None (synthetic from `ref`)."""
    if source:
        obs = load_observations(source, scene)
        origin = f"file {source}"
    else:
        points = profile_points(ref, scene, n_per_profile) if n_per_profile else list(scene.observation_points)
        if not points:
            return np.empty((0, 4)), {"origin": "none"}
        check_points_in_domain(points, scene)  # an outside point would copy the edge cell's depth
        obs = sample_observations(ref, points)
        origin = "synthetic: sampled from the platform's finite-volume reference (final deposit)"
    table = np.stack([obs["x"], obs["y"], obs["t"], obs["h"]], axis=1)
    return table, {"origin": origin, "n": len(table)}
