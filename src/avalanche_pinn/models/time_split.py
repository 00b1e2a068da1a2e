"""Two networks joined smoothly in time: one for the collapse, one for the late deposit.

    N(x, t) = (1 - g(t)) N_early(x, t) + g(t) N_late(x, t),
    g = 0 for t <= t_c - w,  1 for t >= t_c + w,  the C2 smoothstep 6s^5 - 15s^4 + 10s^3 in between (s in [0, 1]).

Why: in one network the late deposit's force balance (residuals ~ h, millimetres deep) shares every weight, and so
every Adam statistic, with the collapse's residuals, which are orders of magnitude larger; with its own weights the
late network's Adam steps are scaled by the late residuals alone. N_late starts as a copy of N_early, so the joined
network starts as the single one. Each network is evaluated only where its weight is non-zero (the points with
t < t_c + w, resp. t > t_c - w), so a step costs little more than one network's.
"""
from __future__ import annotations

import copy

import torch
from torch import nn


class TimeSplitNetwork(nn.Module):
    def __init__(self, early: nn.Module, split_time: float, width: float) -> None:
        super().__init__()
        self.early = early
        self.late = copy.deepcopy(early)
        self.split_time = float(split_time)
        self.width = float(width)
        self.outputs = early.outputs
        self.layers = early.layers  # for weight histograms

    def gate(self, t: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """g(t) and dg/dt, t of any shape."""
        s = ((t - (self.split_time - self.width)) / (2.0 * self.width)).clamp(0.0, 1.0)
        g = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        dg = 30.0 * s * s * (1.0 - s) * (1.0 - s) / (2.0 * self.width)
        return g, dg

    def _parts(self, coords: torch.Tensor):
        t = coords[:, -1]
        early = torch.nonzero(t < self.split_time + self.width).squeeze(1)
        late = torch.nonzero(t > self.split_time - self.width).squeeze(1)
        g, dg = self.gate(t[:, None])
        return early, late, g, dg

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        early, late, g, _ = self._parts(coords)
        out = coords.new_zeros(coords.shape[0], len(self.outputs))
        out = out.index_add(0, early, (1.0 - g[early]) * self.early(coords[early]))
        return out.index_add(0, late, g[late] * self.late(coords[late]))

    def forward_with_tangents(self, coords: torch.Tensor):
        early, late, g, dg = self._parts(coords)
        n, m, d = coords.shape[0], len(self.outputs), coords.shape[1]
        out = coords.new_zeros(n, m)
        tangents = coords.new_zeros(d, n, m)
        time_row = torch.zeros(d, 1, 1, dtype=coords.dtype, device=coords.device)
        time_row[-1] = 1.0
        for index, net, weight, sign in ((early, self.early, 1.0 - g, -1.0), (late, self.late, g, 1.0)):
            value, value_t = net.forward_with_tangents(coords[index])  # (k, m), (d, k, m)
            out = out.index_add(0, index, weight[index] * value)
            # d/dt of weight * value adds (dweight/dt) value = +-dg value to the time row
            part = weight[index] * value_t + time_row * (sign * dg[index] * value)
            tangents = tangents.index_add(1, index, part)
        return out, tangents

    def n_parameters(self) -> int:
        return self.early.n_parameters() + self.late.n_parameters()
