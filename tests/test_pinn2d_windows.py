"""The pde term's time-window balance (loss.pde_time_windows) and the scene-relative w_U
(physics.velocity_smoothing_relative): models/formulations.py."""
import math
from types import SimpleNamespace

import pytest
import torch

from avalanche_pinn.models.formulations import time_window_balanced_mean, velocity_smoothing


def test_value_is_the_plain_mean_and_each_window_gets_an_equal_share_of_the_gradient():
    torch.manual_seed(0)
    t = torch.rand(12)
    # window 0 (the earliest 4 points) has a residual 1000x the others': the plain mean's gradient is almost all its
    scale = torch.where(t <= t.sort().values[3], 1000.0, 1.0)
    theta = torch.ones(12, requires_grad=True)
    pointwise = scale * theta.square()
    value = time_window_balanced_mean(pointwise, t, 3)
    assert value.item() == pytest.approx(pointwise.mean().item(), rel=1e-6)
    (grad,) = torch.autograd.grad(value, theta)
    order = t.argsort()
    per_window = [grad[order[4 * k: 4 * k + 4]].sum().item() for k in range(3)]
    # d/dtheta of m * mean_k(m_k / sg(m_k)) at theta = 1: m * (1/3) * (2 / 4 per point) summed over a window's 4
    # points = m * 2 / 3 for every window
    m = pointwise.mean().item()
    assert per_window == pytest.approx([m * 2 / 3] * 3, rel=1e-5)


def test_one_window_is_the_plain_mean_with_a_gradient_along_it():
    t = torch.linspace(0, 1, 7)
    theta = torch.linspace(0.5, 2.0, 7, requires_grad=True)
    (g1,) = torch.autograd.grad(time_window_balanced_mean(theta.square(), t, 1), theta)
    (g0,) = torch.autograd.grad(theta.square().mean(), theta)
    torch.testing.assert_close(g1, g0)


def test_more_windows_than_points_and_uneven_counts():
    t = torch.tensor([0.3, 0.1, 0.2])
    pointwise = torch.tensor([1.0, 4.0, 9.0], requires_grad=True)
    value = time_window_balanced_mean(pointwise, t, 10)  # clipped to one point per window
    assert value.item() == pytest.approx(14.0 / 3.0)
    value = time_window_balanced_mean(torch.arange(1.0, 8.0), torch.arange(7.0), 3)  # windows of 3, 2, 2 points
    assert value.item() == pytest.approx(4.0)


def test_velocity_smoothing_relative_scales_with_the_scene():
    scene = SimpleNamespace(g_z=9.81 * math.cos(math.radians(15)), H0=0.215)
    assert velocity_smoothing(scene, {"velocity_smoothing": 1e-3}) == 1e-3
    assert velocity_smoothing(scene, {"velocity_smoothing": 1e-3, "velocity_smoothing_relative": 0.0}) == 1e-3
    w = velocity_smoothing(scene, {"velocity_smoothing": 1e-3, "velocity_smoothing_relative": 0.05})
    assert w == pytest.approx(0.05 * math.sqrt(scene.g_z * 0.215))


def test_a_scale_weights_each_window_by_one_over_its_mean_scale():
    # two windows of two points; scale 1 in the first, 100 in the second: weights 1 and 1/100
    t = torch.tensor([0.0, 0.1, 0.8, 0.9])
    theta = torch.ones(4, requires_grad=True)
    residual = torch.tensor([1.0, 1.0, 50.0, 50.0]) * theta.square()
    scale = torch.tensor([1.0, 1.0, 100.0, 100.0])
    value = time_window_balanced_mean(residual, t, 2, scale)
    assert value.item() == pytest.approx(residual.mean().item())
    (grad,) = torch.autograd.grad(value, theta)
    # m * sum_k c_k grad m_k / sum_k c_k m_k with m = 25.5, c = (1, 0.01), m_k = (1, 50): sum c m = 1.5;
    # grad m_0 per point = 2 * 1 / 2 = 1, grad m_1 per point = 2 * 50 / 2 = 50 (times c_1 = 0.01: 0.5)
    expected = 25.5 / 1.5 * torch.tensor([1.0, 1.0, 0.5, 0.5])
    torch.testing.assert_close(grad, expected)


def test_a_floor_caps_the_weight_of_a_window_solved_below_it():
    t = torch.tensor([0.0, 0.1, 0.8, 0.9])
    theta = torch.ones(4, requires_grad=True)
    residual = torch.tensor([1.0, 1.0, 1e-6, 1e-6]) * theta.square()
    (grad,) = torch.autograd.grad(time_window_balanced_mean(residual, t, 2, floor=0.01), theta)
    # c = (1, 1 / 0.01): sum c m = 1 + 1e-4; m = (2 + 2e-6) / 4; grad m_0 per point 1, grad m_1 per point 1e-6
    m = (2 + 2e-6) / 4
    expected = m / (1 + 1e-4) * torch.tensor([1.0, 1.0, 1e-4, 1e-4])
    torch.testing.assert_close(grad, expected)
