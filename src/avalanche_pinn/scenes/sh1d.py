"""The 1D similarity-solution scene (non-dimensional): parabolic pile released at rest on a uniform slope."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..physics import exact
from ..physics.sh1d import Constants1D

COUPLINGS = {
    # coupling: (network outputs, PDE residuals used, field taken from the exact solution)
    "coupled": (("h", "u"), ("mass", "momentum"), None),
    "decoupled_h": (("h",), ("mass",), "u"),
    "decoupled_u": (("u",), ("momentum",), "h"),
}


@dataclass(frozen=True)
class SimilarityScene1D:
    name: str
    coupling: str
    zeta: float  # radians
    delta: float
    eps: float
    x_min: float
    x_max: float
    t_max: float
    friction_direction: str = "downslope"
    g_model: str = "exact"
    # decoupled-h: the prescribed velocity is the smooth similarity field everywhere ("extended") or the exact u,
    # zero outside the support ("support")
    prescribed_u: str = "extended"

    dimension = 1
    nondimensional = True
    H0 = 1.0

    @classmethod
    def from_config(cls, c: Any) -> "SimilarityScene1D":
        return cls(
            name=str(c["name"]),
            coupling=str(c["coupling"]),
            zeta=math.radians(float(c["zeta_deg"])),
            delta=math.radians(float(c["delta_deg"])),
            eps=float(c["eps"]),
            x_min=float(c["x_min"]),
            x_max=float(c["x_max"]),
            t_max=float(c["t_max"]),
            friction_direction=str(c.get("friction_direction", "downslope")),
            g_model=str(c.get("g_model", "exact")),
            prescribed_u=str(c.get("prescribed_u", "extended")),
        )

    @property
    def outputs(self) -> tuple[str, ...]:
        return COUPLINGS[self.coupling][0]

    @property
    def residuals(self) -> tuple[str, ...]:
        return COUPLINGS[self.coupling][1]

    @property
    def prescribed_field(self) -> str | None:
        return COUPLINGS[self.coupling][2]

    @property
    def lower(self) -> tuple[float, float]:
        return (self.x_min, 0.0)

    @property
    def upper(self) -> tuple[float, float]:
        return (self.x_max, self.t_max)

    def constants(self, sign_smoothing: float = 1e-3) -> Constants1D:
        return Constants1D(self.zeta, self.delta, self.eps, self.friction_direction, sign_smoothing)

    def initial_depth(self, x):
        """h(x, 0) = max(1 - x^2, 0); works on numpy arrays and torch tensors."""
        return (1.0 - x * x).clip(min=0.0)

    def exact(self, x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact (h, u) on broadcastable numpy x, t; u = 0 outside the support."""
        return exact.similarity_solution(x, t, self.zeta, self.delta, self.eps, self.g_model)

    def exact_torch(self, x, t):
        """Differentiable torch (h, u) with the smooth (extended) similarity velocity."""
        return exact.similarity_solution_torch(x, t, self.zeta, self.delta, self.eps, self.g_model,
                                               extend_u=self.prescribed_u == "extended")
