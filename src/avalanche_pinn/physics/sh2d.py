"""Dimensional 2D Savage-Hutter equations with k_ap = 1 (paper eqs. 2d_mass, da_x_mom, da_y_mom, source_MC_x/y).

    R_mass = h_t + (h u)_x + (h v)_y
    R_x    = (h u)_t + (h u^2 + g_z h^2 / 2)_x + (h u v)_y - S_x
    R_y    = (h v)_t + (h u v)_x + (h v^2 + g_z h^2 / 2)_y - S_y
    S_x    = g_x h - (u / |U|) h g_z tan(delta) - h sgn(u_y) sin(phi) g_z h_y
    S_y    = g_y h - (v / |U|) h g_z tan(delta) - h sgn(v_x) sin(phi) g_z h_x

(planar bed: g_z constant, so d(g_z h)/dy = g_z h_y). The kinks are regularised, finite at |U| = 0 and h = 0:
    u / |U|  ~  u / sqrt(u^2 + v^2 + w_U^2),      sgn(a)  ~  a / sqrt(a^2 + w_s^2)
with widths `velocity_smoothing` (m/s) and `shear_smoothing` (1/s); both tend to the exact forms as w -> 0.

Basal friction, `friction_law`:
- "regularized" (default): the u / |U| form above. A deposit at rest (U = 0) then feels no friction, so a resting
  slope is not a solution: the residual asks for a small creeping U to switch the friction on.
- "projection": Coulomb's law itself, F in r d|U| with r = h g_z tan(delta), where F is the friction force the
  momentum balance needs, F = g h - internal friction - ((hU)_t + div flux). Written as its natural-map residual
      R = F - P_r(F + (r / w_U) U),   P_r = projection onto the disc |.| <= r,
  it is zero exactly when either U = 0 and |F| <= r (held by friction: a resting deposit is an exact solution) or
  F = r U / |U| (sliding); for |U| >> w_U |F| / r it equals the regularized residual. (Momentum
  residuals carry the sign of the regularized form: R_x = -(F_x - P_r(.)_x).)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .sh1d import smooth_sign


@dataclass(frozen=True)
class Constants2D:
    g_x: float
    g_y: float
    g_z: float
    tan_delta: float
    sin_phi: float
    velocity_smoothing: float = 1e-3
    shear_smoothing: float = 1e-2
    friction_law: str = "regularized"  # regularized | projection (module docstring)

    @classmethod
    def from_scene(cls, scene, velocity_smoothing: float = 1e-3, shear_smoothing: float = 1e-2,
                   friction_law: str = "regularized") -> "Constants2D":
        return cls(scene.g_x, scene.g_y, scene.g_z, math.tan(scene.delta), math.sin(scene.phi),
                   velocity_smoothing, shear_smoothing, friction_law)


@dataclass
class Fields2D:
    """The fields and their first derivatives at a set of points (each a 1D tensor)."""

    h: torch.Tensor
    u: torch.Tensor
    v: torch.Tensor
    h_x: torch.Tensor
    h_y: torch.Tensor
    h_t: torch.Tensor
    u_x: torch.Tensor
    u_y: torch.Tensor
    u_t: torch.Tensor
    v_x: torch.Tensor
    v_y: torch.Tensor
    v_t: torch.Tensor


def basal_direction(u: torch.Tensor, v: torch.Tensor, c: Constants2D) -> tuple[torch.Tensor, torch.Tensor]:
    """(u, v) / |U|, regularised: finite (zero) at rest."""
    inv = torch.rsqrt(u * u + v * v + c.velocity_smoothing**2)
    return u * inv, v * inv


def driving_forces(f: Fields2D, c: Constants2D) -> tuple[torch.Tensor, torch.Tensor]:
    """Gravity and internal friction, the sources without the basal friction."""
    d_x = c.g_x * f.h - f.h * smooth_sign(f.u_y, c.shear_smoothing) * c.sin_phi * c.g_z * f.h_y
    d_y = c.g_y * f.h - f.h * smooth_sign(f.v_x, c.shear_smoothing) * c.sin_phi * c.g_z * f.h_x
    return d_x, d_y


def basal_limit(f: Fields2D, c: Constants2D) -> torch.Tensor:
    """r = h g_z tan(delta): the largest basal friction force (per unit area)."""
    return f.h * c.g_z * c.tan_delta


def sources(f: Fields2D, c: Constants2D) -> tuple[torch.Tensor, torch.Tensor]:
    """Mohr-Coulomb sources (S_x, S_y), regularized basal friction."""
    dir_x, dir_y = basal_direction(f.u, f.v, c)
    basal = basal_limit(f, c)
    d_x, d_y = driving_forces(f, c)
    return d_x - dir_x * basal, d_y - dir_y * basal


def coulomb_natural_map(f_x: torch.Tensor, f_y: torch.Tensor, u: torch.Tensor, v: torch.Tensor, r,
                        velocity_smoothing: float) -> tuple[torch.Tensor, torch.Tensor]:
    """-(F - P_r(F + (r / w_U) U)): F the friction force the balance needs, r its limit (a tensor or a number)."""
    stiffness = r / velocity_smoothing
    a_x, a_y = f_x + stiffness * u, f_y + stiffness * v
    # the floor keeps sqrt's gradient finite at a = 0 (dry and at rest), where r = 0 too
    norm = torch.sqrt((a_x * a_x + a_y * a_y).clamp_min(1e-36))
    # P_r(a) = a r / max(|a|, r): no division by |a| inside the disc
    scale = r / torch.maximum(norm, torch.as_tensor(r, dtype=norm.dtype, device=norm.device))
    return -(f_x - scale * a_x), -(f_y - scale * a_y)


def coulomb_projection_residuals(f: Fields2D, c: Constants2D, balance_x: torch.Tensor, balance_y: torch.Tensor
                                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """coulomb_natural_map with F = driving force - balance_{x,y}, balance = (hU)_t + div flux, r = h g_z tan(delta)."""
    d_x, d_y = driving_forces(f, c)
    return coulomb_natural_map(d_x - balance_x, d_y - balance_y, f.u, f.v, basal_limit(f, c), c.velocity_smoothing)


def flux_divergences(f: Fields2D, c: Constants2D) -> dict[str, torch.Tensor]:
    """Time derivatives and flux divergences of the conservative variables, by the chain rule."""
    h, u, v = f.h, f.u, f.v
    return {
        "mass_t": f.h_t,
        "mass_div": f.h_x * u + h * f.u_x + f.h_y * v + h * f.v_y,
        "x_t": f.h_t * u + h * f.u_t,
        "x_div": (f.h_x * u * u + 2 * h * u * f.u_x + c.g_z * h * f.h_x)
        + (f.h_y * u * v + h * f.u_y * v + h * u * f.v_y),
        "y_t": f.h_t * v + h * f.v_t,
        "y_div": (f.h_x * u * v + h * f.u_x * v + h * u * f.v_x)
        + (f.h_y * v * v + 2 * h * v * f.v_y + c.g_z * h * f.h_y),
    }


def residuals(f: Fields2D, c: Constants2D, divergences: dict[str, torch.Tensor] | None = None) -> dict[str, torch.Tensor]:
    """R_mass, R_x, R_y. `divergences` may come from per-flux autograd instead of the chain rule."""
    d = flux_divergences(f, c) if divergences is None else divergences
    balance_x, balance_y = d["x_t"] + d["x_div"], d["y_t"] + d["y_div"]
    if c.friction_law == "projection":
        r_x, r_y = coulomb_projection_residuals(f, c, balance_x, balance_y)
    else:
        s_x, s_y = sources(f, c)
        r_x, r_y = balance_x - s_x, balance_y - s_y
    r_mass = d["mass_t"] + d["mass_div"]
    return {"mass": r_mass, "x_momentum": r_x, "y_momentum": r_y}


def composite_fluxes(h, u, v, c: Constants2D) -> dict[str, torch.Tensor]:
    """The conservative quantities the paper differentiates one by one."""
    pressure = 0.5 * c.g_z * h * h
    return {"hu": h * u, "hv": h * v, "huu_p": h * u * u + pressure, "huv": h * u * v, "hvv_p": h * v * v + pressure}
