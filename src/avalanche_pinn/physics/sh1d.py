"""Non-dimensional 1D Savage-Hutter equations in conservative form (paper eqs. 1d_mass_nd, 1d_mom_nd).

    R_mass = h_t + (h u)_x
    R_mom  = (h u)_t + (h u^2 + eps cos(zeta) h^2 / 2)_x - h (sin(zeta) - s tan(delta) cos(zeta))

s is the friction direction: +1 ("downslope", the similarity solution's assumption) or sgn(u) ("local").
Each residual is a small pure function of the fields and of the derivatives of the conservative fluxes; how those
derivatives are obtained (per-flux autograd, chain rule from the fields' Jacobian, forward tangents) is the
caller's choice and does not change the equations.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class Constants1D:
    """Constants of the non-dimensional 1D equations (angles in radians)."""

    zeta: float
    delta: float
    eps: float
    friction_direction: str = "downslope"  # downslope | local
    sign_smoothing: float = 1e-3

    @property
    def pressure_coefficient(self) -> float:
        """eps cos(zeta): the coefficient of h^2 / 2 in the momentum flux."""
        return self.eps * math.cos(self.zeta)


def smooth_sign(value: torch.Tensor, width: float) -> torch.Tensor:
    """sgn(value) regularised as value / sqrt(value^2 + width^2): odd, finite gradient at 0, -> sgn as width -> 0."""
    return value / torch.sqrt(value * value + width * width)


def friction_sign(u: torch.Tensor, c: Constants1D) -> torch.Tensor | float:
    """The factor s of the basal friction term."""
    if c.friction_direction == "downslope":
        return 1.0
    if c.friction_direction == "local":
        return smooth_sign(u, c.sign_smoothing)
    raise ValueError(f"unknown friction_direction {c.friction_direction!r}: expected 'downslope' or 'local'")


def momentum_flux(h: torch.Tensor, u: torch.Tensor, c: Constants1D) -> torch.Tensor:
    """F = h u^2 + eps cos(zeta) h^2 / 2."""
    return h * u * u + 0.5 * c.pressure_coefficient * h * h


def source(h: torch.Tensor, u: torch.Tensor, c: Constants1D) -> torch.Tensor:
    """S = h (sin(zeta) - s tan(delta) cos(zeta))."""
    return h * (math.sin(c.zeta) - friction_sign(u, c) * math.tan(c.delta) * math.cos(c.zeta))


def mass_residual(h_t: torch.Tensor, q_x: torch.Tensor) -> torch.Tensor:
    """R_mass = h_t + q_x with q = h u."""
    return h_t + q_x


def momentum_residual(q_t: torch.Tensor, flux_x: torch.Tensor, h: torch.Tensor, u: torch.Tensor, c: Constants1D) -> torch.Tensor:
    """R_mom = q_t + F_x - S."""
    return q_t + flux_x - source(h, u, c)


def flux_derivatives(h, u, h_x, h_t, u_x, u_t, c: Constants1D):
    """(q_x, q_t, F_x) from the fields and their first derivatives, by the chain rule (identical to differentiating
    the composite fluxes; the paper's per-flux autograd computes the same numbers with more reverse passes)."""
    q_x = h_x * u + h * u_x
    q_t = h_t * u + h * u_t
    flux_x = h_x * u * u + 2.0 * h * u * u_x + c.pressure_coefficient * h * h_x
    return q_x, q_t, flux_x
