"""The 2D Savage-Hutter equations (k_ap = 1, physics/sh2d.py) in Lagrangian form, per unit mass.

The unknown is the flow map x = Phi(X, t): where the column that started at X (its label) is at time t. Then

    U = Phi_t,   F = grad_X Phi,   J = det F,   h = h0(X) / J          (mass conservation, exact by construction)
    R = Phi_tt - g_vec + g_z grad_x h + tan(delta) g_z U / |U| + sin(phi) g_z (sgn(u_y) h_y, sgn(v_x) h_x)

(regularized friction; physics.friction_law=projection writes Coulomb's law as sh2d does, R = -(F - P_r(F + r U / w_U)),
F the friction force the balance needs, r = g_z tan(delta) per unit mass: a resting column is an exact solution)
with Eulerian gradients by the chain rule, grad_x a = F^-T grad_X a, and grad_X h = grad_X h0 / J - h0 grad_X J / J^2
(grad_X J needs the map's second space derivatives). This is sh2d's momentum balance divided by h and written along
the column's path (Du/Dt = (hu)_t + div flux, over h, by the mass balance): R = 0 exactly where sh2d's R_x = R_y = 0
and h > 0. The same regularisations as sh2d (|U| ~ sqrt(|U|^2 + w_U^2), sgn ~ a / sqrt(a^2 + w_s^2)).

Why: in this frame there is no mass residual to trade against (the volume is h0's, exactly, at every time), no
dry domain (every label carries material: paper Appendix B's 99 % of dry collocation points are gone), and no
thin-sheet shortcut (a column thins only by being stretched, which the momentum balance prices per unit mass, not
per unit depth). The residual is returned in units of g.

A fold (J <= 0: two columns at one place) has no meaning here; h uses J clamped at `jacobian_floor` and the
"fold" term, (floor - J)_+ / floor, penalises it.
"""
from __future__ import annotations

import math

import torch

from .sh1d import smooth_sign
from .sh2d import Constants2D, basal_direction, coulomb_natural_map


def flow_map_residuals(phi_d: torch.Tensor, phi_dd: torch.Tensor, h0: torch.Tensor, h0_X: torch.Tensor,
                       h0_Y: torch.Tensor, c: Constants2D, jacobian_floor: float = 0.05) -> dict[str, torch.Tensor]:
    """x_momentum, y_momentum (in g) and fold at each label point.

    phi_d (3, N, 2): d Phi / d (X, Y, t); phi_dd (6, N, 2): the second derivatives XX, XY, Xt, YY, Yt, tt
    (models/jet.PAIRS_3D); h0, h0_X, h0_Y (N,): the initial depth at the labels and its gradient."""
    (x_X, x_Y, u), (y_X, y_Y, v) = phi_d[..., 0], phi_d[..., 1]
    (x_XX, x_XY, u_X, x_YY, u_Y, a_x) = phi_dd[..., 0]
    (y_XX, y_XY, v_X, y_YY, v_Y, a_y) = phi_dd[..., 1]
    jac = x_X * y_Y - x_Y * y_X
    jac_X = x_XX * y_Y + x_X * y_XY - x_XY * y_X - x_Y * y_XX
    jac_Y = x_XY * y_Y + x_X * y_YY - x_YY * y_X - x_Y * y_XY
    j = jac.clamp_min(jacobian_floor)
    h = h0 / j
    h_X = h0_X / j - h * jac_X / j
    h_Y = h0_Y / j - h * jac_Y / j

    def eulerian(a_X, a_Y):  # F^-T (a_X, a_Y)
        return (y_Y * a_X - y_X * a_Y) / j, (-x_Y * a_X + x_X * a_Y) / j

    h_x, h_y = eulerian(h_X, h_Y)
    _, u_y = eulerian(u_X, u_Y)
    v_x, _ = eulerian(v_X, v_Y)
    basal = c.g_z * c.tan_delta
    internal = c.sin_phi * c.g_z
    # the friction force per unit mass the momentum balance needs: gravity, pressure and internal friction - Phi_tt
    need_x = c.g_x - c.g_z * h_x - internal * smooth_sign(u_y, c.shear_smoothing) * h_y - a_x
    need_y = c.g_y - c.g_z * h_y - internal * smooth_sign(v_x, c.shear_smoothing) * h_x - a_y
    if c.friction_law == "projection":  # sh2d's natural-map form per unit mass (r = g_z tan(delta)): rest is exact
        r_x, r_y = coulomb_natural_map(need_x, need_y, u, v, basal, c.velocity_smoothing)
    else:
        dir_x, dir_y = basal_direction(u, v, c)
        r_x, r_y = basal * dir_x - need_x, basal * dir_y - need_y
    g = math.sqrt(c.g_x**2 + c.g_y**2 + c.g_z**2)
    return {"x_momentum": r_x / g, "y_momentum": r_y / g,
            "fold": torch.relu(jacobian_floor - jac) / jacobian_floor}


def residual_moments(mass: torch.Tensor, residual: torch.Tensor,
                     positions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The momentum residual's zeroth and first moments over the mass, per group of labels at one time:

        M0 = sum_i m_i R_i,     M1_ab = sum_i m_i (x_i - x_bar)_a R_i,b / l,     l^2 = sum_i m_i |x_i - x_bar|^2

    mass (G, N): each label's share of its group's mass (rows sum to 1); residual, positions (G, N, 2). M0 is the
    residual of the total momentum's balance (the pressure integrates to zero over the mass, friction does not), M1
    that of the spread's and the drift's (its trace: the virial). Both in the residual's units (g). The positions are
    used as given (detach them to keep the test functions fixed)."""
    offset = positions - (mass[..., None] * positions).sum(1, keepdim=True)
    gyration = (mass * offset.square().sum(-1)).sum(1).sqrt().clamp_min(1e-9)
    zeroth = (mass[..., None] * residual).sum(1)
    first = torch.einsum("gn,gna,gnb->gab", mass, offset, residual) / gyration[:, None, None]
    return zeroth, first
