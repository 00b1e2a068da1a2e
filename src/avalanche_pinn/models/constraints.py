"""The initial condition built into the network's output, so t = 0 is exact and the IC loss disappears.

    h = (1 - tau(t)) h0(x[, y]) + tau(t) N_h,      u = tau(t) N_u,   v = tau(t) N_v,     tau = 1 - exp(-t / t_s)

The trivial solution h = u = v = 0 then violates the initial condition by construction (paper section 5.2's
attractor is gone), and mass conservation is what the PDE loss must get right for t > 0. N_h >= 0 (softplus) and
h0 >= 0 keep h >= 0.
"""
from __future__ import annotations

import torch
from torch import nn


def with_column(values: torch.Tensor, k: int, column: torch.Tensor) -> torch.Tensor:
    """values (..., m) with its last-axis column k replaced by column (..., 1), out of place (autograd-safe)."""
    return torch.cat([values[..., :k], column, values[..., k + 1 :]], dim=-1)


class HardInitialCondition(nn.Module):
    def __init__(self, net: nn.Module, scene, time_scale: float, edge_width: float = 0.0) -> None:
        super().__init__()
        self.net = net
        self.scene = scene
        self.time_scale = float(time_scale)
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

    def _blends(self, t: torch.Tensor):
        """tau = 1 - exp(-t / t_s) and dtau/dt, each (N, m) (one column per output)."""
        tau = 1.0 - torch.exp(-t / self.time_scale)
        dtau = (1.0 - tau) / self.time_scale
        return tau.expand(-1, len(self.outputs)), dtau.expand(-1, len(self.outputs))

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
