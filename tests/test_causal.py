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



def test_depth_scaled_weights_follow_the_chunk_maximum_depth_and_are_capped():
    from avalanche_pinn.models.causal import depth_scaled_loss

    t = torch.tensor([0.1, 0.2, 0.6, 0.7, 0.9])
    h = torch.tensor([0.2, 0.1, 0.02, 0.01, 0.0])  # chunk 0: h_max 0.2, chunk 1: 0.02, chunk 2: dry
    pointwise = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0], requires_grad=True)
    loss, weights = depth_scaled_loss(pointwise, h, t, 0.0, 1.0, 4, h_ref=0.2, max_weight=1e3)
    # chunks [0, .25), [.25, .5), [.5, .75), [.75, 1]: t = 0.1, 0.2 -> 0; 0.6, 0.7 -> 2; 0.9 -> 3
    assert weights[0].item() == pytest.approx(1.0)
    assert weights[2].item() == pytest.approx((0.2 / 0.02) ** 2)
    assert weights[3].item() == pytest.approx(1e3)  # dry chunk: the cap
    expected = (1.0 + 2.0 + 100 * (3.0 + 4.0) + 1e3 * 5.0) / 5
    assert loss.item() == pytest.approx(expected)
    loss.backward()
    assert pointwise.grad[2].item() == pytest.approx(100 / 5)  # the weights are constants


def test_depth_scaling_is_invariant_to_thinning_the_flow():
    """A uniformly thinner flow (h and every residual times a) has the same depth-scaled loss: the thin sheet
    gains nothing, unlike under a plain mean."""
    from avalanche_pinn.models.causal import depth_scaled_loss

    torch.manual_seed(0)
    t, h, residual = torch.rand(400), 0.2 * torch.rand(400), torch.randn(400)
    full, _ = depth_scaled_loss(residual.square(), h, t, 0.0, 1.0, 8, h_ref=0.2)
    thin, _ = depth_scaled_loss((0.1 * residual).square(), 0.1 * h, t, 0.0, 1.0, 8, h_ref=0.2)
    assert thin.item() == pytest.approx(full.item(), rel=1e-5)
    assert (0.1 * residual).square().mean().item() == pytest.approx(0.01 * residual.square().mean().item())


def test_a_depth_scaled_2d_run_trains_and_logs_the_last_weight(tmp_path):
    from test_end_to_end_2d import TINY_2D

    overrides = ["experiment=data_free", "loss.depth_scale_chunks=8",
                 *[o for o in TINY_2D if not o.startswith(("data=", "loss=", "optim=", "trainer="))]]
    assert train(compose(overrides), tmp_path)["status"] == "ok"
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert (history["depth_weight_last"] > 0.0).all() and "causal_weight_last" not in history


def test_depth_scaling_with_causal_weighting_is_refused():
    with pytest.raises(ConfigError, match="depth_scale_chunks"):
        validate(compose(["case=c4", "loss.depth_scale_chunks=16", "loss.causal_eps=1.0"]))
