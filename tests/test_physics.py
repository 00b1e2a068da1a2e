"""Residuals against finite differences on an analytic field; derivative strategies agree to round-off."""
import math

import numpy as np
import pytest
import torch

from avalanche_pinn.models import derivatives
from avalanche_pinn.models.mlp import MLP
from avalanche_pinn.physics import sh1d
from avalanche_pinn.scenes.sh1d import SimilarityScene1D
from conftest import compose

C = sh1d.Constants1D(zeta=math.radians(35), delta=math.radians(30), eps=0.89, friction_direction="local",
                     sign_smoothing=1e-6)


def analytic(x, t):
    """A smooth field with u changing sign (so the sgn term is exercised away from its kink)."""
    h = 1.0 + 0.3 * np.sin(x) * np.cos(t)
    u = 0.8 * np.sin(0.7 * x + 0.4 * t) + 0.1
    return h, u


def test_residuals_match_finite_differences_on_an_analytic_field():
    x = np.linspace(-3, 3, 37)
    t = np.full_like(x, 0.9)
    s = 1e-5
    h, u = analytic(x, t)
    fd = lambda f: ((f(x + s, t) - f(x - s, t)) / (2 * s), (f(x, t + s) - f(x, t - s)) / (2 * s))
    q = lambda xx, tt: np.prod(analytic(xx, tt), axis=0)
    flux = lambda xx, tt: (lambda hh, uu: hh * uu**2 + 0.5 * C.pressure_coefficient * hh**2)(*analytic(xx, tt))
    q_x, q_t = fd(q)
    flux_x, _ = fd(flux)
    _, h_t = fd(lambda xx, tt: analytic(xx, tt)[0])
    sign = np.sign(u)
    expected_momentum = q_t + flux_x - h * (math.sin(C.zeta) - sign * math.tan(C.delta) * math.cos(C.zeta))
    expected_mass = h_t + q_x

    tx = torch.tensor(x, requires_grad=True)
    tt = torch.tensor(t, requires_grad=True)
    th = 1.0 + 0.3 * torch.sin(tx) * torch.cos(tt)
    tu = 0.8 * torch.sin(0.7 * tx + 0.4 * tt) + 0.1
    grad = lambda f, v: torch.autograd.grad(f.sum(), v, retain_graph=True)[0]
    h_x, h_t_, u_x, u_t = grad(th, tx), grad(th, tt), grad(tu, tx), grad(tu, tt)
    q_x_, q_t_, flux_x_ = sh1d.flux_derivatives(th, tu, h_x, h_t_, u_x, u_t, C)
    mass = sh1d.mass_residual(h_t_, q_x_).detach().numpy()
    momentum = sh1d.momentum_residual(q_t_, flux_x_, th, tu, C).detach().numpy()
    away_from_kink = np.abs(u) > 0.05
    np.testing.assert_allclose(mass, expected_mass, atol=1e-8)
    np.testing.assert_allclose(momentum[away_from_kink], expected_momentum[away_from_kink], atol=1e-6)


def test_downslope_friction_ignores_the_sign_of_u():
    c = sh1d.Constants1D(C.zeta, C.delta, C.eps, "downslope")
    h = torch.ones(3)
    u = torch.tensor([-1.0, 0.0, 1.0])
    s = sh1d.source(h, u, c)
    assert torch.allclose(s, torch.full((3,), math.sin(c.zeta) - math.tan(c.delta) * math.cos(c.zeta)))


def test_smooth_sign_is_finite_at_zero_and_converges_to_sign():
    u = torch.tensor([-1.0, -1e-2, 0.0, 1e-2, 1.0], requires_grad=True)
    s = sh1d.smooth_sign(u, 1e-3)
    (g,) = torch.autograd.grad(s.sum(), u)
    assert torch.isfinite(s).all() and torch.isfinite(g).all()
    assert s[2] == 0
    errs = [float((sh1d.smooth_sign(u.detach(), w) - torch.sign(u)).abs()[[0, 1, 3, 4]].max()) for w in (1e-1, 1e-2, 1e-3, 1e-4)]
    assert all(b < a for a, b in zip(errs, errs[1:])) and errs[-1] < 1e-4


def test_unknown_friction_direction_is_rejected():
    with pytest.raises(ValueError, match="friction_direction"):
        sh1d.friction_sign(torch.zeros(1), sh1d.Constants1D(0.5, 0.4, 1.0, "uphill"))


@pytest.mark.parametrize("case", ["sh1d_coupled", "sh1d_decoupled_h", "sh1d_decoupled_u"])
@pytest.mark.parametrize("friction", ["downslope", "local"])
def test_derivative_strategies_agree_to_round_off(case, friction):
    cfg = compose([f"case={case}", f"case.friction_direction={friction}"])
    scene = SimilarityScene1D.from_config(cfg.case)
    constants = scene.constants(1e-3)
    torch.manual_seed(0)
    net = MLP(scene.lower, scene.upper, scene.outputs, width=16, depth=3).double()
    coords = torch.rand(200, 2, dtype=torch.float64) * torch.tensor([18.0, 4.0]) + torch.tensor([-8.0, 0.0])
    results = {s: derivatives.residuals_1d(net, scene, constants, coords, s) for s in derivatives.STRATEGIES}
    assert set(results["forward"]) == set(scene.residuals)
    for strategy, res in results.items():
        for name, value in res.items():
            torch.testing.assert_close(value, results["per_flux"][name], atol=1e-12, rtol=1e-10)


def test_forward_tangents_equal_autograd_jacobian_with_softplus():
    torch.manual_seed(1)
    net = MLP([-1, -2, 0], [1, 2, 3], ["h", "u", "v"], width=12, depth=3, h_transform="softplus").double()
    coords = torch.randn(30, 3, dtype=torch.float64, requires_grad=True)
    out, tangents = net.forward_with_tangents(coords)
    assert (out[:, 0] > 0).all()
    for k in range(3):
        (jac,) = torch.autograd.grad(out[:, k].sum(), coords, retain_graph=True)
        torch.testing.assert_close(tangents[:, :, k].t(), jac)


def test_network_has_the_papers_2d_parameter_count_and_init():
    net = MLP([0, 0, 0], [1, 1, 1], ["h", "u", "v"], width=64, depth=5, h_transform="softplus")
    assert net.n_parameters() == 17091
    assert all(float(layer.bias.abs().max()) == 0 for layer in net.layers)
    bound = math.sqrt(6 / (64 + 64))
    assert float(net.layers[2].weight.abs().max()) <= bound

