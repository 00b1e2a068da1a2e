"""Causal time weighting (models/causal.py): the weights against their definition, gradients, and a tiny run."""
import math

import pandas as pd
import pytest
import torch

from avalanche_pinn.config import ConfigError, validate
from avalanche_pinn.models.causal import causal_loss, causal_weights, chunk_index, chunk_means
from avalanche_pinn.pipeline import train
from conftest import compose


def test_chunk_index_covers_the_window_and_clamps_the_ends():
    t = torch.tensor([0.0, 0.24, 0.25, 0.99, 1.0, 1.2, -0.1])
    assert chunk_index(t, 0.0, 1.0, 4).tolist() == [0, 0, 1, 3, 3, 3, 0]


def test_weights_follow_the_definition():
    losses = torch.tensor([0.5, 0.2, 0.1, 0.3])
    w = causal_weights(losses, eps=2.0)
    expected = [1.0, math.exp(-2 * 0.5), math.exp(-2 * 0.7), math.exp(-2 * 0.8)]
    assert torch.allclose(w, torch.tensor(expected))
    assert torch.equal(causal_weights(losses, 0.0), torch.ones(4))


def test_eps_zero_with_equal_chunks_is_the_plain_mean():
    t = (torch.arange(400) + 0.5) / 400  # 50 points in each of 8 chunks
    values = torch.rand(400)
    loss, weights = causal_loss(values, t, 0.0, 1.0, 8, eps=0.0)
    assert torch.allclose(loss, values.mean()) and torch.equal(weights, torch.ones(8))


def test_empty_chunks_neither_count_nor_shift_the_weights():
    t = torch.tensor([0.05, 0.1, 0.85, 0.9])  # chunks 0 and 3 of 4 are filled
    values = torch.tensor([1.0, 3.0, 4.0, 6.0])
    means, filled = chunk_means(values, chunk_index(t, 0.0, 1.0, 4), 4)
    assert means.tolist() == [2.0, 0.0, 0.0, 5.0] and filled.tolist() == [True, False, False, True]
    loss, weights = causal_loss(values, t, 0.0, 1.0, 4, eps=1.0)
    assert weights.tolist() == pytest.approx([1.0, 0.0, 0.0, math.exp(-2.0)])
    assert float(loss) == pytest.approx((2.0 + math.exp(-2.0) * 5.0) / 2)


def test_no_gradient_flows_through_the_weights():
    # d loss / d values must be the weights (fixed) divided by count and filled chunks, not include d w / d values
    t = torch.tensor([0.1, 0.3, 0.6, 0.8])
    values = torch.tensor([1.0, 2.0, 3.0, 4.0], requires_grad=True)
    loss, weights = causal_loss(values, t, 0.0, 1.0, 4, eps=0.5)
    loss.backward()
    assert torch.allclose(values.grad, weights.detach() / 4)


def test_causal_chunks_must_be_a_positive_integer():
    with pytest.raises(ConfigError, match="causal_chunks"):
        validate(compose(["case=sh1d_coupled", "loss.causal_chunks=0"]))


def test_a_causal_run_trains_and_logs_the_last_weight(tmp_path, tiny_overrides):
    metrics = train(compose(["case=sh1d_coupled", *tiny_overrides, "loss.causal_eps=1.0", "loss.causal_chunks=4"]),
                    tmp_path)
    assert metrics["status"] == "ok"
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert history["causal_weight_last"].between(0.0, 1.0).all()
    assert history["loss"].iloc[-1] < history["loss"].iloc[0]

