"""The 1D similarity-solution scene (non-dimensional): parabolic pile released at rest on a uniform slope."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..physics import exact
from ..physics.sh1d import Constants1D
from . import checks

# the numeric case.* keys of a 1D scene (validation.check_config_values refuses strings and non-finite values)
NUMERIC_KEYS = ("zeta_deg", "delta_deg", "eps", "x_min", "x_max", "t_max")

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
        """The scene of a `case` node, validated (ValueError naming the key: see `checks`)."""
        x_min, x_max = checks.number("x_min", c["x_min"]), checks.number("x_max", c["x_max"])
        if not x_min < x_max:
            raise ValueError(f"case.x_min={x_min} must be < case.x_max={x_max}")
        zeta = checks.angle("zeta_deg", c["zeta_deg"], low_open=True)
        delta = checks.angle("delta_deg", c["delta_deg"], low_open=True)
        if not zeta > delta:
            # the similarity solution's centre accelerates at sin(zeta) - tan(delta) cos(zeta) (down the slope only
            # when zeta > delta); with delta >= zeta it would slide uphill or stand still, so the exact solution a
            # run is verified against would be wrong physics
            raise ValueError(f"case.delta_deg={math.degrees(delta):g} must be < case.zeta_deg={math.degrees(zeta):g}: "
                             "the 1D similarity solution describes a pile sliding down the slope (zeta > delta)")
        return cls(
            name=str(c["name"]),
            coupling=str(c["coupling"]),
            zeta=zeta,
            delta=delta,
            eps=checks.positive("eps", c["eps"]),
            x_min=x_min,
            x_max=x_max,
            t_max=checks.positive("t_max", c["t_max"]),
            friction_direction=str(c["friction_direction"]),
            g_model=str(c["g_model"]),
            prescribed_u=str(c["prescribed_u"]),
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
