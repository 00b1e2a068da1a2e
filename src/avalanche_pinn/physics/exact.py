"""Savage & Hutter (1989) similarity solution of the non-dimensional 1D equations, derived (not the paper's print).

With a = sin(zeta) - cos(zeta) tan(delta) and the pile's half-width g(t), the solution of
    h_t + (h u)_x = 0,   (h u)_t + (h u^2 + eps cos(zeta) h^2 / 2)_x = h (sin(zeta) - tan(delta) cos(zeta))
(friction acting downslope everywhere) starting from h(x, 0) = max(1 - x^2, 0), u = 0 is
    eta = (x - a t^2 / 2) / g(t),   h = (1 - eta^2) / g  (|eta| <= 1, else 0),   u = a t + g'(t) eta,
where g'' = K / g^2 with K = 2 eps cos(zeta), g(0) = 1, g'(0) = 0.  Energy: g'^2 = 2K (1 - 1/g), and with
g = cosh^2(theta) the implicit relation sqrt(g(g-1)) + ln(sqrt(g) + sqrt(g-1)) = sqrt(2K) t becomes
    theta + sinh(2 theta) / 2 = sqrt(2K) t,      g' = sqrt(2K) tanh(theta),
which Newton's method solves to round-off (the left side is monotone and convex in theta >= 0).
The mass, integral of h over x, is 4/3 at all times.
"""
from __future__ import annotations

import math

import numpy as np

# The paper's quadratic fit of g(t) (eq. g_fit), kept only for comparison.
PAPER_G_FIT = (0.11613, 0.74497, 1.0)


def acceleration(zeta: float, delta: float) -> float:
    """Non-dimensional downslope acceleration a = sin(zeta) - cos(zeta) tan(delta) (angles in radians)."""
    return math.sin(zeta) - math.cos(zeta) * math.tan(delta)


def spreading_constant(zeta: float, eps: float) -> float:
    """K = 2 eps cos(zeta), the constant of g'' = K / g^2."""
    return 2.0 * eps * math.cos(zeta)


def half_width(t: np.ndarray, zeta: float, eps: float, model: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """g(t) and g'(t). model='exact' solves the implicit relation to round-off; 'paper_fit' is the paper's quadratic."""
    t = np.asarray(t, dtype=np.float64)
    if model == "paper_fit":
        c2, c1, c0 = PAPER_G_FIT
        return c2 * t**2 + c1 * t + c0, 2 * c2 * t + c1
    if model != "exact":
        raise ValueError(f"unknown g_model {model!r}: expected 'exact' or 'paper_fit'")
    rate = math.sqrt(2.0 * spreading_constant(zeta, eps))
    target = rate * np.abs(t)
    # Start: theta ~ target for small t (theta + theta + ... ~ 2 theta), asinh-like growth for large t.
    theta = np.where(target < 1.0, target / 2.0, 0.5 * np.log1p(4.0 * target) )
    for _ in range(100):
        f = theta + 0.5 * np.sinh(2.0 * theta) - target
        step = f / (1.0 + np.cosh(2.0 * theta))
        theta = np.maximum(theta - step, 0.0)
        if np.all(np.abs(step) <= 1e-16 * np.maximum(1.0, theta)):
            break
    g = np.cosh(theta) ** 2
    g_dot = rate * np.tanh(theta)
    return g, g_dot


def similarity_solution(
    x: np.ndarray, t: np.ndarray, zeta: float, delta: float, eps: float, g_model: str = "exact"
) -> tuple[np.ndarray, np.ndarray]:
    """Exact (h, u) at broadcastable x and t. u is taken as 0 outside the support (where h = 0 leaves it free)."""
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    a = acceleration(zeta, delta)
    g, g_dot = half_width(t, zeta, eps, g_model)
    eta = (x - 0.5 * a * t**2) / g
    inside = np.abs(eta) <= 1.0
    h = np.where(inside, (1.0 - eta**2) / g, 0.0)
    u = np.where(inside, a * t + g_dot * eta, 0.0)
    return h, u


def support(t: np.ndarray, zeta: float, delta: float, eps: float, g_model: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """Rear and front positions x_R(t), x_F(t) of the exact pile."""
    t = np.asarray(t, dtype=np.float64)
    centre = 0.5 * acceleration(zeta, delta) * t**2
    g, _ = half_width(t, zeta, eps, g_model)
    return centre - g, centre + g


def similarity_solution_torch(x, t, zeta: float, delta: float, eps: float, g_model: str = "exact", extend_u: bool = True):
    """Torch (h, u) of the similarity solution, differentiable in x and t (for residuals of the decoupled scenes).

    g(t) comes from Newton's method run without gradients, followed by one Newton step with gradients, so that
    dg/dt is exact to round-off (implicit-function theorem). With extend_u the velocity is the smooth similarity
    field a t + g' eta everywhere (the decoupled-h scene transports h with it; outside the support h = 0 anyway).
    """
    import torch

    a = acceleration(zeta, delta)
    if g_model == "paper_fit":
        c2, c1, c0 = PAPER_G_FIT
        g, g_dot = c2 * t**2 + c1 * t + c0, 2 * c2 * t + c1
    else:
        rate = math.sqrt(2.0 * spreading_constant(zeta, eps))
        with torch.no_grad():
            g0, _ = half_width(t.detach().cpu().double().numpy(), zeta, eps, "exact")
            theta0 = torch.as_tensor(np.arccosh(np.sqrt(g0)), dtype=t.dtype, device=t.device)
        residual = theta0 + 0.5 * torch.sinh(2.0 * theta0) - rate * t
        theta = theta0 - residual / (1.0 + torch.cosh(2.0 * theta0))
        g = torch.cosh(theta) ** 2
        g_dot = rate * torch.tanh(theta)
    eta = (x - 0.5 * a * t**2) / g
    inside = (eta.abs() <= 1.0).to(x.dtype)
    h = inside * (1.0 - eta**2) / g
    u = a * t + g_dot * eta
    if not extend_u:
        u = inside * u
    return h, u
