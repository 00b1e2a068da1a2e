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


def chunk_max(values: torch.Tensor, index: torch.Tensor, n_chunks: int) -> torch.Tensor:
    """Maximum of values per chunk (0 for an empty chunk)."""
    return values.new_zeros(n_chunks).scatter_reduce(0, index, values, reduce="amax", include_self=True)


def depth_scaled_loss(pointwise: torch.Tensor, h: torch.Tensor, t: torch.Tensor, t_min: float, t_max: float,
                      n_chunks: int, h_ref: float, max_weight: float = 1e4) -> tuple[torch.Tensor, torch.Tensor]:
    """(loss, weights): the squared residual at a point of chunk i weighted by (h_ref / h_max,i)^2, h_max,i the
    network's own largest depth in that chunk (detached). The residuals scale with the depth, so a deposit that has
    spread to 1/15 of the pile's height weighs 1/200 of the collapse in a plain mean and its creep costs nothing;
    scaled by its own depth every time counts alike. Unlike a per-point depth scale the dry points keep their plain
    weight within a chunk, and unlike a weight from the residual itself thinning the flow does not lower the loss
    (the scaled residual of a uniformly thinner flow is unchanged), so the thin-sheet solution gains nothing.
    Weights are capped at max_weight (an empty or dry chunk)."""
    index = chunk_index(t, t_min, t_max, n_chunks)
    with torch.no_grad():
        h_max = chunk_max(h.detach(), index, n_chunks)
        weights = (h_ref / h_max.clamp_min(h_ref / max_weight ** 0.5)) ** 2
    return (weights[index] * pointwise).mean(), weights

