"""Causal time weighting of the PDE residual (Wang, Sankaran & Perdikaris 2022, "Respecting causality").

The time window is cut into M equal chunks; chunk i's mean-square residual L_i is weighted by

    w_i = exp(-eps * sum_{k < i} L_k)        (detached: the weights steer the optimiser, they are not optimised)

so a later time only counts once everything before it is resolved. A PINN that satisfies the PDE late in the window
with a wrong early transient (a 2D pile that jumps to a thin sheet in its first milliseconds, a 1D front that is
off at t = 0.5 and "right" afterwards for a different pile) is then penalised where the error starts.
eps = 0 gives back the plain mean over chunks.
"""
from __future__ import annotations

import torch


def chunk_index(t: torch.Tensor, t_min: float, t_max: float, n_chunks: int) -> torch.Tensor:
    """Index (0 .. n_chunks - 1) of the equal time chunk each time falls in."""
    scaled = (t - t_min) * (n_chunks / (t_max - t_min))
    return scaled.long().clamp_(0, n_chunks - 1)


def chunk_means(values: torch.Tensor, index: torch.Tensor, n_chunks: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Mean of values per chunk (0 for an empty chunk) and the mask of non-empty chunks."""
    sums = values.new_zeros(n_chunks).index_add(0, index, values)
    counts = torch.bincount(index, minlength=n_chunks).to(values.dtype)
    filled = counts > 0
    return sums / counts.clamp_min(1.0), filled


def causal_weights(chunk_losses: torch.Tensor, eps: float) -> torch.Tensor:
    """w_i = exp(-eps * sum_{k<i} L_k), w_0 = 1; no gradient flows through the weights."""
    before = torch.cumsum(chunk_losses.detach(), 0) - chunk_losses.detach()
    return torch.exp(-eps * before)


def causal_loss(pointwise: torch.Tensor, t: torch.Tensor, t_min: float, t_max: float, n_chunks: int,
                eps: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(loss, weights): the causally weighted mean over the non-empty chunks of the pointwise squared residual."""
    index = chunk_index(t, t_min, t_max, n_chunks)
    losses, filled = chunk_means(pointwise, index, n_chunks)
    weights = causal_weights(losses, eps) * filled
    return (weights * losses).sum() / filled.sum(), weights
