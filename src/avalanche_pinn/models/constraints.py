"""The initial condition built into the network's output, so t = 0 is exact and the IC loss disappears.

    h = (1 - tau_h(t)) h0(x[, y]) + tau_h(t) N_h,      u = tau(t) N_u,   v = tau(t) N_v,
    tau = 1 - exp(-t / t_s),   tau_h = 1 - exp(-(t / t_s)^p)

p = 1 (the default) blends h like u. With p = 2 the depth also starts with h_t(0) = 0 whatever N_h(x, 0) is, as the
mass balance at rest demands (h_t = -div(h u) = 0 while u = 0): with p = 1, h_t(0) = (N_h(x, 0) - h0) / t_s, so any
mismatch between the network's t = 0 depth and the pile (e.g. its dry level beyond the pile) is a mass source.

The trivial solution h = u = v = 0 then violates the initial condition by construction (paper section 5.2's
attractor is gone), and mass conservation is what the PDE loss must get right for t > 0. N_h >= 0 (softplus) and
h0 >= 0 keep h >= 0.
"""
from __future__ import annotations

import torch
from torch import nn

from ..data.envelope import room_to_reach


def with_column(values: torch.Tensor, k: int, column: torch.Tensor) -> torch.Tensor:
    """values (..., m) with its last-axis column k replaced by column (..., 1), out of place (autograd-safe)."""
    return torch.cat([values[..., :k], column, values[..., k + 1 :]], dim=-1)


class HardInitialCondition(nn.Module):
    def __init__(self, net: nn.Module, scene, time_scale: float, edge_width: float = 0.0,
                 depth_power: float = 1.0) -> None:
        super().__init__()
        self.net = net
        self.scene = scene
        self.time_scale = float(time_scale)
        self.depth_power = float(depth_power)
        # 2D piles: the cylinder's wall smoothed over edge_width (m) so its pressure gradient is visible (see
        # Scene2D.initial_depth); 0 keeps the scene's own initial depth
        self._h0_kwargs = {"edge_width": float(edge_width)} if edge_width > 0 else {}
        self.outputs = net.outputs
        self.layers = net.layers  # for weight histograms

    def _initial(self, coords: torch.Tensor):
        """h0 and its spatial derivatives (no parameters involved: a small separate graph)."""
        with torch.enable_grad():  # also under no_grad (evaluation of the tangents)
            space = [coords[:, i].detach().requires_grad_(True) for i in range(coords.shape[1] - 1)]
            h0 = self.scene.initial_depth(*space, **self._h0_kwargs).to(coords.dtype)
            grads = torch.autograd.grad(h0.sum(), space, allow_unused=True)
        grads = [torch.zeros_like(s) if g is None else g for g, s in zip(grads, space)]
        return h0.detach(), grads

    def _blend(self, t: torch.Tensor, power: float = 1.0):
        """tau = 1 - exp(-(t / t_s)^power) and dtau/dt, both (N, 1)."""
        if power == 1.0:
            tau = 1.0 - torch.exp(-t / self.time_scale)
            return tau, (1.0 - tau) / self.time_scale
        s = t / self.time_scale
        decay = torch.exp(-(s**power))
        return 1.0 - decay, power * s ** (power - 1.0) * decay / self.time_scale

    def _blends(self, t: torch.Tensor):
        """Per-output tau and dtau/dt, (N, m): tau for u, v; tau_h for h."""
        tau, dtau = self._blend(t)
        tau, dtau = tau.expand(-1, len(self.outputs)), dtau.expand(-1, len(self.outputs))
        if "h" in self.outputs and self.depth_power != 1.0:
            k = self.outputs.index("h")
            tau_h, dtau_h = self._blend(t, self.depth_power)
            tau, dtau = with_column(tau, k, tau_h), with_column(dtau, k, dtau_h)
        return tau, dtau

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        raw = self.net(coords)
        tau, _ = self._blends(coords[:, -1:])
        out = tau * raw
        if "h" in self.outputs:
            k = self.outputs.index("h")
            # differentiable in coords, so reverse-mode residuals see h0's slope too
            h0 = self.scene.initial_depth(*[coords[:, i] for i in range(coords.shape[1] - 1)], **self._h0_kwargs)
            h0 = h0.to(coords.dtype)
            out = with_column(out, k, out[:, k : k + 1] + (1.0 - tau[:, k : k + 1]) * h0[:, None])
        return out

    def forward_with_tangents(self, coords: torch.Tensor):
        raw, raw_t = self.net.forward_with_tangents(coords)  # (N, m), (d, N, m)
        tau, dtau = self._blends(coords[:, -1:])
        out = tau * raw
        tangents = tau * raw_t
        tangents = torch.cat([tangents[:-1], (tangents[-1] + dtau * raw).unsqueeze(0)], dim=0)
        if "h" in self.outputs:
            k = self.outputs.index("h")
            h0, grads = self._initial(coords)
            h0 = h0[:, None]
            tau, dtau = tau[:, k : k + 1], dtau[:, k : k + 1]
            out = with_column(out, k, out[:, k : k + 1] + (1.0 - tau) * h0)
            extra = [(1.0 - tau) * g[:, None] for g in grads] + [-dtau * h0]
            column = tangents[..., k : k + 1] + torch.stack(extra)
            tangents = with_column(tangents, k, column)
        return out, tangents

    def n_parameters(self) -> int:
        return self.net.n_parameters()


class KinematicDryMask(nn.Module):
    """The network's depth switched off beyond the front-speed bound: h = chi(x, y, t) N_h with

        chi = sigmoid((r(t) + margin - d(x, y)) / width),   r(t) = 2 sqrt(g_z H0) t + g_x t^2 / 2,

    d the signed distance to the initial footprint (data/envelope.py: the same bound the kinematic collocation
    region uses). No material can be beyond r(t) (the frictionless dam-break front, freely accelerated downslope), so
    this costs the true solution nothing; what it removes is the thin film a data-free 2D network otherwise parks
    there in the first 0.1 s (17-31 % of the C4 mass at t = 0.05 s). Measured on C4 it does remove it, but the
    volume then falls short and the footprint is no better (README), so it is off by default. Velocities are left
    free (they are undetermined where h = 0). Wraps the bare network; HardInitialCondition wraps this, so t = 0
    stays exact.
    """

    def __init__(self, net: nn.Module, scene, margin: float, width: float) -> None:
        super().__init__()
        self.net = net
        self.scene = scene
        self.margin = float(margin)
        self.width = float(width)
        self.outputs = net.outputs
        self.layers = net.layers  # for weight histograms
        self._k = self.outputs.index("h")

    def mask(self, coords: torch.Tensor) -> torch.Tensor:
        """chi at coords (N, 3), differentiable in coords."""
        x, y, t = coords[:, 0], coords[:, 1], coords[:, 2]
        return torch.sigmoid(room_to_reach(self.scene, x, y, t, self.margin) / self.width)

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        out = self.net(coords)
        return with_column(out, self._k, out[:, self._k : self._k + 1] * self.mask(coords)[:, None])

    def forward_with_tangents(self, coords: torch.Tensor):
        out, tangents = self.net.forward_with_tangents(coords)  # (N, m), (d, N, m)
        with torch.enable_grad():  # chi and its gradient: no parameters involved, a small separate graph
            where = coords.detach().requires_grad_(True)
            chi = self.mask(where)
            grad = torch.autograd.grad(chi.sum(), where)[0]
        chi = chi.detach()
        k = self._k
        h = out[:, k : k + 1]
        column = tangents[..., k : k + 1] * chi[:, None] + h * grad.t().unsqueeze(-1)
        return with_column(out, k, h * chi[:, None]), with_column(tangents, k, column)

    def n_parameters(self) -> int:
        return self.net.n_parameters()
