"""The 2D scenes (SI units): the Maeno et al. (2013) cylinder collapse C1-C4 and the paper's pseudo-2D strip.

A Scene2D holds what defines the physical problem and nothing about how it is solved: slope and friction
constants, domain, time window, initial condition (numpy or torch), snapshot times, observation points. The PINN
side and the finite-volume reference both read the same object; neither re-derives its constants.

Conventions: x downslope, y cross-slope, z bed-normal; g_x = g sin(zeta) drives the flow downslope, g_z = g cos(zeta)
is the bed-normal gravity; angles are stored in radians (config keys are in degrees, `*_deg`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from . import checks

KINDS_2D = ("pile2d", "strip2d")
# the numeric case.* keys of a 2D scene (validation.check_config_values refuses strings and non-finite values)
NUMERIC_KEYS = ("zeta_deg", "delta_deg", "phi_deg", "g_m_s2", "rho_kg_m3", "H0_m", "R0_m", "half_width_m", "x_c_m",
                "y_c_m", "x_min", "x_max", "y_min", "y_max", "t_max", "mass_kg")


def _get(c: Any, key: str, default: Any = None) -> Any:
    try:
        value = c.get(key, default)
    except AttributeError:  # pragma: no cover - plain objects
        value = getattr(c, key, default)
    return default if value is None and default is not None else value


@dataclass(frozen=True)
class Scene2D:
    name: str
    kind: str  # pile2d | strip2d
    zeta: float  # slope angle, radians
    delta: float  # basal friction angle, radians
    phi: float  # internal friction angle, radians
    g: float  # m/s^2
    rho: float  # kg/m^3
    H0: float  # pile height / ridge peak height, m
    R0: float  # pile radius / ridge half-width, m
    x_c: float  # pile centre / ridge centre line, m
    y_c: float
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    t_max: float
    mass_kg: Optional[float] = None  # as configured (None: from the initial volume)
    profile_times: tuple = ()
    contour_times: tuple = ()
    observation_points: tuple = ()  # ((x, y), ...) in m
    observations: Optional[str] = None  # path of a user CSV, or None (synthetic, sampled from the reference)

    dimension = 2
    nondimensional = False

    # ---- derived constants -------------------------------------------------------------------------------
    @property
    def g_x(self) -> float:
        return self.g * math.sin(self.zeta)

    @property
    def g_z(self) -> float:
        return self.g * math.cos(self.zeta)

    @property
    def g_y(self) -> float:
        return 0.0

    @property
    def mu(self) -> float:
        """Basal friction coefficient tan(delta)."""
        return math.tan(self.delta)

    @property
    def wet_threshold(self) -> float:
        """Depth above which a point counts as wetted (the paper's H0/50)."""
        return self.H0 / 50.0

    @property
    def volume(self) -> float:
        """Analytic initial volume (m^3): cylinder pi R0^2 H0; strip (4/3) H0 R0 (y_max - y_min)."""
        if self.kind == "pile2d":
            return math.pi * self.R0**2 * self.H0
        return 4.0 / 3.0 * self.H0 * self.R0 * (self.y_max - self.y_min)

    def initial_volume(self, edge_width: float = 0.0) -> float:
        """Volume of initial_depth(..., edge_width): the cylinder with a tanh rim holds
        pi H0 (R0^2 + pi^2 w^2 / 12) to O(exp(-2 R0 / w)) (Sommerfeld expansion of the radial integral)."""
        if self.kind == "pile2d" and edge_width > 0:
            return math.pi * self.H0 * (self.R0**2 + math.pi**2 * edge_width**2 / 12.0)
        return self.volume

    @property
    def mass(self) -> float:
        """Released mass (kg): as configured, else rho times the initial volume."""
        return float(self.mass_kg) if self.mass_kg is not None else self.rho * self.volume

    @property
    def lower(self) -> tuple[float, float, float]:
        return (self.x_min, self.y_min, 0.0)

    @property
    def upper(self) -> tuple[float, float, float]:
        return (self.x_max, self.y_max, self.t_max)

    @property
    def symmetric_in_y(self) -> bool:
        """True when the problem is mirror-symmetric about y = y_c (and the domain about it too)."""
        return abs((self.y_min + self.y_max) / 2.0 - self.y_c) < 1e-12

    # ---- initial condition -------------------------------------------------------------------------------
    def initial_depth(self, x, y, edge_width: float = 0.0):
        """h(x, y, 0). Cylinder: H0 inside r < R0, else 0. Strip: H0 (1 - ((x - x_c)/R0)^2)_+, uniform in y.

        `edge_width` > 0 (m) replaces the cylinder's vertical wall by H0 (1 + tanh((R0 - r) / edge_width)) / 2: a
        field whose gradient autograd can see. The sharp wall has zero gradient everywhere it is differentiable, so
        a PINN whose output carries it (model.hard_ic) would feel no pressure gradient at the rim and collapse far
        too slowly. The strip's parabola is already continuous and ignores it.
        Works on numpy arrays (and floats) and on torch tensors (broadcasting x against y).
        """
        if isinstance(x, (int, float)):
            x = np.asarray(x, dtype=np.float64)
        if isinstance(y, (int, float)):
            y = np.asarray(y, dtype=np.float64)
        if self.kind == "pile2d":
            r2 = (x - self.x_c) ** 2 + (y - self.y_c) ** 2
            if edge_width > 0:
                r = (r2 + 1e-30) ** 0.5
                arg = (self.R0 - r) / edge_width
                tanh = arg.tanh() if hasattr(arg, "tanh") else np.tanh(arg)
                return 0.5 * self.H0 * (1.0 + tanh) + 0.0 * y
            return self.H0 * (r2 < self.R0**2) + 0.0 * y
        xi = (x - self.x_c) / self.R0
        return self.H0 * (1.0 - xi * xi).clip(min=0.0) + 0.0 * y

    def initial_velocity(self, x, y):
        """(u, v) at t = 0: the material is released at rest."""
        zero = 0.0 * x + 0.0 * y
        return zero, zero

    # ---- validation & identity ---------------------------------------------------------------------------
    def validate(self) -> None:
        """Raise ValueError (one line) when the scene is not a well-posed problem."""
        if self.kind not in KINDS_2D:
            raise ValueError(f"case.kind={self.kind!r} is not a 2D scene kind; expected one of {', '.join(KINDS_2D)}")
        # one rule (scenes/checks.py): finite and > 0, so NaN and inf are refused too
        checks.positive("H0_m", self.H0, "m")
        checks.positive("R0_m" if self.kind == "pile2d" else "half_width_m", self.R0, "m")
        checks.positive("t_max", self.t_max, "s")
        checks.positive("g_m_s2", self.g, "m/s^2")
        checks.positive("rho_kg_m3", self.rho, "kg/m^3")
        if self.mass_kg is not None:
            checks.positive("mass_kg", self.mass_kg, "kg")
        for key in ("x_min", "x_max", "y_min", "y_max"):
            checks.number(key, getattr(self, key))
        checks.number("x_c_m", self.x_c)
        checks.number("y_c_m", self.y_c)
        if not (self.x_max > self.x_min and self.y_max > self.y_min):
            raise ValueError(
                f"empty domain: case.x_min={self.x_min} must be < case.x_max={self.x_max} and case.y_min={self.y_min} "
                f"< case.y_max={self.y_max}"
            )
        for label, ang in (("zeta_deg", self.zeta), ("delta_deg", self.delta), ("phi_deg", self.phi)):
            if not (math.isfinite(ang) and 0.0 <= ang < math.pi / 2):
                raise ValueError(f"case.{label} must be in [0, 90) degrees, got {math.degrees(ang)}")
        if self.kind == "pile2d":
            inside = (
                self.x_c - self.R0 >= self.x_min
                and self.x_c + self.R0 <= self.x_max
                and self.y_c - self.R0 >= self.y_min
                and self.y_c + self.R0 <= self.y_max
            )
            if not inside:
                raise ValueError(
                    f"the pile (case.x_c_m={self.x_c}, case.y_c_m={self.y_c}, case.R0_m={self.R0}) lies outside the "
                    f"domain case.x_min/x_max = [{self.x_min}, {self.x_max}], case.y_min/y_max = [{self.y_min}, "
                    f"{self.y_max}] m"
                )
        else:
            if not (self.x_c - self.R0 >= self.x_min and self.x_c + self.R0 <= self.x_max):
                raise ValueError(
                    f"the ridge (case.x_c_m={self.x_c}, case.half_width_m={self.R0}) lies outside the domain "
                    f"case.x_min/x_max = [{self.x_min}, {self.x_max}] m"
                )
        for label, times in (("profile_times_s", self.profile_times), ("contour_times_s", self.contour_times)):
            for t in times:
                if not (math.isfinite(t) and 0.0 <= t <= self.t_max + 1e-12):
                    raise ValueError(f"case.{label} contains {t}, outside the window [0, case.t_max = {self.t_max}]")

    def params(self) -> dict:
        """The scene's defining parameters as a plain dict (for a content hash and for reports)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "zeta_rad": self.zeta,
            "delta_rad": self.delta,
            "phi_rad": self.phi,
            "g_m_s2": self.g,
            "rho_kg_m3": self.rho,
            "H0_m": self.H0,
            "R0_m": self.R0,
            "x_c_m": self.x_c,
            "y_c_m": self.y_c,
            "x_min": self.x_min,
            "x_max": self.x_max,
            "y_min": self.y_min,
            "y_max": self.y_max,
            "t_max": self.t_max,
            "profile_times_s": list(self.profile_times),
            "contour_times_s": list(self.contour_times),
        }


def build_scene2d(case_cfg: Any) -> Scene2D:
    """Scene2D from a `case` config node (dict-like: OmegaConf DictConfig or dict). Validates it."""
    c = case_cfg
    kind = str(_get(c, "kind"))
    deg = math.radians

    def num(key: str, default: Any = None) -> float:
        value = _get(c, key, default)
        if value is None:
            raise ValueError(f"case.{key} is missing (a number is needed)")
        return checks.number(key, value)

    def times(key: str) -> tuple:
        values = _get(c, key, None) or []
        return tuple(checks.number(f"{key}[{i}]", t) for i, t in enumerate(values))

    if kind == "pile2d":
        R0 = num("R0_m")
        x_c = num("x_c_m", 0.0)
        y_c = num("y_c_m", 0.0)
    elif kind == "strip2d":
        R0 = num("half_width_m")
        x_c = num("x_c_m")
        y_c = num("y_c_m", 0.0)
    else:
        raise ValueError(f"case.kind={kind!r} is not a 2D scene kind; expected one of {', '.join(KINDS_2D)}")
    pts = _get(c, "observation_points_m", None) or []
    obs = _get(c, "observations", None)
    mass = _get(c, "mass_kg", None)
    points = []
    for i, p in enumerate(pts):
        if len(p) != 2:
            raise ValueError(f"case.observation_points_m[{i}]={list(p)!r} must be a pair [x, y] in m")
        points.append((checks.number(f"observation_points_m[{i}][0]", p[0]),
                       checks.number(f"observation_points_m[{i}][1]", p[1])))
    scene = Scene2D(
        name=str(_get(c, "name")),
        kind=kind,
        zeta=deg(num("zeta_deg")),
        delta=deg(num("delta_deg")),
        phi=deg(num("phi_deg")),
        g=num("g_m_s2", 9.81),
        rho=num("rho_kg_m3"),
        H0=num("H0_m"),
        R0=R0,
        x_c=x_c,
        y_c=y_c,
        x_min=num("x_min"),
        x_max=num("x_max"),
        y_min=num("y_min"),
        y_max=num("y_max"),
        t_max=num("t_max"),
        mass_kg=None if mass is None else checks.number("mass_kg", mass),
        profile_times=times("profile_times_s"),
        contour_times=times("contour_times_s"),
        observation_points=tuple(points),
        observations=None if obs is None else str(obs),
    )
    scene.validate()
    return scene
