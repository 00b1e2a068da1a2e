"""Fully connected tanh network with input scaling to [-1, 1] and an optional forward-mode tangent pass."""
from __future__ import annotations

import math
from typing import Sequence

import torch
from torch import nn
import torch.nn.functional as F


class MLP(nn.Module):
    """Maps physical coordinates (N, d_in) to named outputs (N, d_out).

    Inputs are scaled linearly from [lo, hi] to [-1, 1] inside the network, so derivatives with respect to the
    physical coordinates come straight out of autograd. `h_transform='softplus'` is applied to the output named
    'h' only (the paper's 2D network). Weights are Xavier-uniform, biases zero (paper section 3);
    `output_init='zero'` zeroes the last layer's weights.
    """

    def __init__(
        self,
        lower: Sequence[float],
        upper: Sequence[float],
        outputs: Sequence[str],
        width: int = 64,
        depth: int = 5,
        h_transform: str = "none",
        output_scale: Sequence[float] | None = None,
        h_bias_init: float = 0.0,
        time_warp: float = 0.0,
        output_init: str = "xavier",
    ) -> None:
        super().__init__()
        # time_warp = t_c > 0 feeds the network T(t) = t_max log(1 + t / t_c) / log(1 + t_max / t_c) instead of t
        # (the last input): a stiff early transient (the pile's collapse in its first few t_c) gets as much of the
        # network's input range as the slow rest of the window, against the spectral bias toward slow variation
        self.time_warp = float(time_warp)
        self._t_lo, self._t_hi = float(lower[-1]), float(upper[-1])
        # T(t) = t_lo + warp_norm log(1 + (t - t_lo) / t_c), so that T(t_hi) = t_hi
        span = self._t_hi - self._t_lo
        self._warp_norm = span / math.log1p(span / self.time_warp) if self.time_warp > 0 else 1.0
        if h_transform not in ("none", "softplus"):
            raise ValueError(f"unknown h_transform {h_transform!r}: expected 'none' or 'softplus'")
        lower_t = torch.as_tensor(lower, dtype=torch.float32)
        upper_t = torch.as_tensor(upper, dtype=torch.float32)
        self.register_buffer("centre", (upper_t + lower_t) / 2)
        self.register_buffer("inv_half_range", 2.0 / (upper_t - lower_t))
        self.outputs = list(outputs)
        self.h_transform = h_transform
        sizes = [len(lower)] + [width] * depth + [len(outputs)]
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        for layer in self.layers:
            nn.init.xavier_uniform_(layer.weight)
            nn.init.zeros_(layer.bias)
        if output_init not in ("xavier", "zero"):
            raise ValueError(f"unknown output_init {output_init!r}: expected 'xavier' or 'zero'")
        if output_init == "zero":
            # start from rest: u = v = 0 and h a uniform level everywhere, the same for every seed (Xavier's last
            # layer starts from a random velocity field of the order of the flow's own speed)
            nn.init.zeros_(self.layers[-1].weight)
        if h_bias_init and "h" in self.outputs:
            # a mostly dry domain: start from h ~ softplus(h_bias_init) (the paper starts from zero biases)
            with torch.no_grad():
                self.layers[-1].bias[self.outputs.index("h")] = h_bias_init
        self._softplus_index = self.outputs.index("h") if (h_transform == "softplus" and "h" in self.outputs) else None
        # Physical scale of each output (e.g. H0 for h, sqrt(g H0) for u, v): the layers then work with O(1) numbers
        scale = torch.ones(len(self.outputs)) if output_scale is None else torch.as_tensor(output_scale, dtype=torch.float32)
        self.register_buffer("output_scale", scale)
        self._scaled = output_scale is not None

    def warped_time(self, t: torch.Tensor) -> torch.Tensor:
        """The time the layers see, T(t) (t itself without a warp); T(t_lo) = t_lo, T(t_hi) = t_hi."""
        if self.time_warp <= 0:
            return t
        return self._t_lo + self._warp_norm * torch.log1p((t - self._t_lo).clamp_min(0.0) / self.time_warp)

    def _warp(self, coords: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Coordinates with the time warped (see __init__) and dT/dt at each point (None without a warp)."""
        if self.time_warp <= 0:
            return coords, None
        elapsed = (coords[:, -1] - self._t_lo).clamp_min(0.0)
        warped = self.warped_time(coords[:, -1:])
        return torch.cat([coords[:, :-1], warped], dim=1), self._warp_norm / (self.time_warp + elapsed)

    def forward(self, coords: torch.Tensor) -> torch.Tensor:
        coords, _ = self._warp(coords)
        a = (coords - self.centre) * self.inv_half_range
        for layer in self.layers[:-1]:
            a = torch.tanh(layer(a))
        out = self.layers[-1](a)
        if self._softplus_index is not None:
            i = self._softplus_index
            out = torch.cat([out[:, :i], F.softplus(out[:, i : i + 1]), out[:, i + 1 :]], dim=1)
        return out * self.output_scale if self._scaled else out

    def forward_with_tangents(self, coords: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Outputs (N, d_out) and their derivatives w.r.t. each input coordinate, (d_in, N, d_out).

        Forward-mode differentiation through the layers: derivatives become part of the forward graph, so a loss
        of the residuals needs a single backward pass for the parameter gradient.
        """
        coords, warp_rate = self._warp(coords)
        a = (coords - self.centre) * self.inv_half_range
        d_in = coords.shape[1]
        # Tangent of the scaled input w.r.t. physical coordinate j is inv_half_range[j] * e_j (times dT/dt for t).
        tangents = torch.diag(self.inv_half_range).unsqueeze(1).expand(d_in, coords.shape[0], d_in)
        if warp_rate is not None:
            rate = torch.ones(d_in, coords.shape[0], 1, dtype=coords.dtype, device=coords.device)
            rate[-1, :, 0] = warp_rate
            tangents = tangents * rate
        for layer in self.layers[:-1]:
            a = torch.tanh(layer(a))
            tangents = torch.matmul(tangents, layer.weight.t()) * (1.0 - a * a)
        last = self.layers[-1]
        out = last(a)
        tangents = torch.matmul(tangents, last.weight.t())
        if self._softplus_index is not None:
            i = self._softplus_index
            raw = out[:, i : i + 1]
            out = torch.cat([out[:, :i], F.softplus(raw), out[:, i + 1 :]], dim=1)
            tangents = torch.cat(
                [tangents[..., :i], tangents[..., i : i + 1] * torch.sigmoid(raw), tangents[..., i + 1 :]], dim=-1
            )
        if self._scaled:
            return out * self.output_scale, tangents * self.output_scale
        return out, tangents

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters() if p.requires_grad)
