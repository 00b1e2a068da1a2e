"""Dimensional 2D Savage-Hutter equations with k_ap = 1 (paper eqs. 2d_mass, da_x_mom, da_y_mom, source_MC_x/y).

    R_mass = h_t + (h u)_x + (h v)_y
    R_x    = (h u)_t + (h u^2 + g_z h^2 / 2)_x + (h u v)_y - S_x
    R_y    = (h v)_t + (h u v)_x + (h v^2 + g_z h^2 / 2)_y - S_y
    S_x    = g_x h - (u / |U|) h g_z tan(delta) - h sgn(u_y) sin(phi) g_z h_y
    S_y    = g_y h - (v / |U|) h g_z tan(delta) - h sgn(v_x) sin(phi) g_z h_x

(planar bed: g_z constant, so d(g_z h)/dy = g_z h_y). The kinks are regularised, finite at |U| = 0 and h = 0:
    u / |U|  ~  u / sqrt(u^2 + v^2 + w_U^2),      sgn(a)  ~  a / sqrt(a^2 + w_s^2)
with widths `velocity_smoothing` (m/s) and `shear_smoothing` (1/s); both tend to the exact forms as w -> 0.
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

    @classmethod
    def from_scene(cls, scene, velocity_smoothing: float = 1e-3, shear_smoothing: float = 1e-2) -> "Constants2D":
        return cls(scene.g_x, scene.g_y, scene.g_z, math.tan(scene.delta), math.sin(scene.phi),
                   velocity_smoothing, shear_smoothing)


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


def sources(f: Fields2D, c: Constants2D) -> tuple[torch.Tensor, torch.Tensor]:
    """Mohr-Coulomb sources (S_x, S_y)."""
    dir_x, dir_y = basal_direction(f.u, f.v, c)
    basal = f.h * c.g_z * c.tan_delta
    s_x = c.g_x * f.h - dir_x * basal - f.h * smooth_sign(f.u_y, c.shear_smoothing) * c.sin_phi * c.g_z * f.h_y
    s_y = c.g_y * f.h - dir_y * basal - f.h * smooth_sign(f.v_x, c.shear_smoothing) * c.sin_phi * c.g_z * f.h_x
    return s_x, s_y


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
    s_x, s_y = sources(f, c)
    return {
        "mass": d["mass_t"] + d["mass_div"],
        "x_momentum": d["x_t"] + d["x_div"] - s_x,
        "y_momentum": d["y_t"] + d["y_div"] - s_y,
    }


def composite_fluxes(h, u, v, c: Constants2D) -> dict[str, torch.Tensor]:
    """The conservative quantities the paper differentiates one by one."""
    pressure = 0.5 * c.g_z * h * h
    return {"hu": h * u, "hv": h * v, "huu_p": h * u * u + pressure, "huv": h * u * v, "hvv_p": h * v * v + pressure}
