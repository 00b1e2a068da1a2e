"""Second-order forward-mode derivatives ("jets") through a tanh network.

A Jet carries a batch of values together with their first derivatives along a few input directions and their
second derivatives for a few pairs of them, all as ordinary tensors in the forward graph (so the parameter gradient
of a loss built from them is one backward pass, as with MLP.forward_with_tangents). The Lagrangian flow map
(models/flow_map.py) needs the map's velocity, acceleration and the gradient of its Jacobian determinant: second
derivatives in (X, Y, t).

    value (N, m),   d (n_dir, N, m): d value / d s_i,   dd (n_pairs, N, m): d^2 value / d s_i d s_j, (i, j) = pairs[k]
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

# the six second derivatives of a function of (X, Y, t): XX, XY, Xt, YY, Yt, tt (the upper triangle row by row, so
# that the products of first derivatives are three broadcast products of slices: see _pair_products)
PAIRS_3D = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def _is_upper_triangle(pairs: tuple, n_dir: int) -> bool:
    return tuple(pairs) == tuple((i, j) for i in range(n_dir) for j in range(i, n_dir))


def _pair_products(a: torch.Tensor, b: torch.Tensor, pairs: tuple) -> torch.Tensor:
    """a_i b_j for each pair (i, j): (n_pairs, N, m)."""
    if pairs and _is_upper_triangle(pairs, a.shape[0]):  # slices, no gathered copies
        return torch.cat([a[i : i + 1] * b[i:] for i in range(a.shape[0])])
    i = [p[0] for p in pairs]
    j = [p[1] for p in pairs]
    return a[i] * b[j]


@dataclass
class Jet:
    value: torch.Tensor
    d: torch.Tensor
    dd: torch.Tensor
    pairs: tuple

    def _first_products(self, other: "Jet") -> torch.Tensor:
        """a_i b_j + a_j b_i for each pair (i, j)."""
        if not self.pairs:
            return self.dd
        return _pair_products(self.d, other.d, self.pairs) + _pair_products(other.d, self.d, self.pairs)

    def linear(self, layer: nn.Linear) -> "Jet":
        weight_t = layer.weight.t()
        return Jet(layer(self.value), self.d @ weight_t, self.dd @ weight_t, self.pairs)

    def tanh(self) -> "Jet":
        a = torch.tanh(self.value)
        slope = 1.0 - a * a  # tanh' ; tanh'' = -2 a slope
        dd = slope * self.dd
        if self.pairs:
            dd = dd - (2.0 * a * slope) * _pair_products(self.d, self.d, self.pairs)
        return Jet(a, slope * self.d, dd, self.pairs)

    def __mul__(self, other: "Jet") -> "Jet":
        return Jet(self.value * other.value, self.d * other.value + self.value * other.d,
                   self.dd * other.value + self.value * other.dd + self._first_products(other), self.pairs)

    def __add__(self, other: "Jet") -> "Jet":
        return Jet(self.value + other.value, self.d + other.d, self.dd + other.dd, self.pairs)

    def scale(self, factor: float) -> "Jet":
        return Jet(self.value * factor, self.d * factor, self.dd * factor, self.pairs)

    def shift(self, offset: float) -> "Jet":
        return Jet(self.value + offset, self.d, self.dd, self.pairs)

    def columns(self, start: int, stop: int) -> "Jet":
        return Jet(self.value[:, start:stop], self.d[..., start:stop], self.dd[..., start:stop], self.pairs)

    @staticmethod
    def cat(jets: list["Jet"]) -> "Jet":
        return Jet(torch.cat([j.value for j in jets], -1), torch.cat([j.d for j in jets], -1),
                   torch.cat([j.dd for j in jets], -1), jets[0].pairs)


def variable(values: torch.Tensor, index: int, n_dir: int, pairs: tuple) -> Jet:
    """The jet of the input coordinate s_index itself, (N, 1): derivative 1 along its own direction."""
    n = values.shape[0]
    d = torch.zeros(n_dir, n, 1, dtype=values.dtype, device=values.device)
    if index >= 0:
        d[index] = 1.0
    dd = torch.zeros(len(pairs), n, 1, dtype=values.dtype, device=values.device)
    return Jet(values[:, None], d, dd, pairs)


def function_of(values: torch.Tensor, first: torch.Tensor, second: torch.Tensor, index: int, n_dir: int,
                pairs: tuple) -> Jet:
    """The jet of f(s_index), given f, f' and f'' at the points (each (N,))."""
    jet = variable(values, index, n_dir, pairs)
    jet.value = values[:, None]
    jet.d = jet.d * first[None, :, None]
    for k, (i, j) in enumerate(pairs):
        if i == index and j == index:
            jet.dd[k] = second[:, None]
    return jet


def mlp_jet(layers: nn.ModuleList, inputs: Jet) -> Jet:
    """The jet of a tanh MLP (tanh after every layer but the last)."""
    a = inputs
    for layer in layers[:-1]:
        a = a.linear(layer).tanh()
    return a.linear(layers[-1])
