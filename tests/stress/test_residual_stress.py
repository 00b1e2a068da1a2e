"""Stress: residuals, losses and the exact solution stay finite (values and gradients) at the traps of the equations:
h = 0, u = v = 0, |U| -> 0, very large h and u, float32 and float64; property-based over physical scene parameters."""
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from avalanche_pinn.models import derivatives  # noqa: E402
from avalanche_pinn.models.mlp import MLP  # noqa: E402
from avalanche_pinn.physics import exact, sh1d, sh2d  # noqa: E402

pytestmark = pytest.mark.stress

TRAPS = [0.0, 1e-12, 1e-6, 1.0, 1e3]


def fields(dtype, h, u, v, slope):
    shape = (len(TRAPS),)
    t = lambda value: torch.full(shape, value, dtype=dtype, requires_grad=True)
    return sh2d.Fields2D(t(h), t(u), t(v), t(slope), t(slope), t(0.0), t(slope), t(slope), t(0.0), t(slope), t(slope), t(0.0))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("h", TRAPS)
@pytest.mark.parametrize("speed", [0.0, 1e-9, 1e-3, 1e2])
def test_2d_residuals_and_gradients_are_finite_at_the_traps(dtype, h, speed):
    c = sh2d.Constants2D(2.54, 0.0, 9.48, math.tan(math.radians(28)), math.sin(math.radians(24)))
    f = fields(dtype, h, speed, -speed, 0.0 if speed == 0 else 1e-4)
    res = sh2d.residuals(f, c)
    loss = sum(r.square().mean() for r in res.values())
    grads = torch.autograd.grad(loss, [f.h, f.u, f.v, f.h_x, f.u_y])
    assert torch.isfinite(loss) and all(torch.isfinite(g).all() for g in grads)


@pytest.mark.parametrize("h", TRAPS)
@pytest.mark.parametrize("u", [0.0, 1e-9, -1e-3, 1e2])
def test_1d_residuals_finite_and_float32_agrees_with_float64(h, u):
    c = sh1d.Constants1D(math.radians(35), math.radians(30), 0.89, "local", 1e-3)
    out = {}
    for dtype in (torch.float32, torch.float64):
        hh, uu = torch.tensor([h], dtype=dtype, requires_grad=True), torch.tensor([u], dtype=dtype, requires_grad=True)
        one = torch.ones(1, dtype=dtype)
        q_x, q_t, f_x = sh1d.flux_derivatives(hh, uu, one, one, one, one, c)
        r = sh1d.momentum_residual(q_t, f_x, hh, uu, c) + sh1d.mass_residual(one, q_x)
        (g,) = torch.autograd.grad(r.sum(), uu)
        assert torch.isfinite(r).all() and torch.isfinite(g).all()
        out[dtype] = float(r)
    assert out[torch.float32] == pytest.approx(out[torch.float64], rel=1e-5, abs=1e-5)


@settings(max_examples=40, deadline=None)
@given(zeta=st.floats(5, 45), delta=st.floats(5, 40), eps=st.floats(0.05, 2.0), t=st.floats(0, 8))
def test_exact_solution_is_finite_and_conserves_mass_for_any_physical_scene(zeta, delta, eps, t):
    z, d = math.radians(zeta), math.radians(delta)
    x_r, x_f = exact.support(np.array(t), z, d, eps)
    x = np.linspace(x_r - 1, x_f + 1, 20001)
    h, u = exact.similarity_solution(x, np.full_like(x, t), z, d, eps)
    assert np.isfinite(h).all() and np.isfinite(u).all() and (h >= 0).all()
    assert abs(np.trapezoid(h, x) - 4 / 3) < 1e-3


@settings(max_examples=20, deadline=None)
@given(zeta=st.floats(1, 45), delta=st.floats(1, 45), phi=st.floats(1, 45), H0=st.floats(1e-4, 0.5))
def test_2d_network_residuals_are_finite_for_any_physical_scene(zeta, delta, phi, H0):
    c = sh2d.Constants2D(9.81 * math.sin(math.radians(zeta)), 0.0, 9.81 * math.cos(math.radians(zeta)),
                         math.tan(math.radians(delta)), math.sin(math.radians(phi)))
    torch.manual_seed(0)
    net = MLP([-0.4, -0.4, 0], [0.8, 0.4, 1.0], ["h", "u", "v"], 16, 2, "softplus", output_scale=[H0, 1.0, 1.0],
              h_bias_init=-7.0)
    coords = torch.rand(64, 3) * torch.tensor([1.2, 0.8, 1.0]) + torch.tensor([-0.4, -0.4, 0.0])
    res = derivatives.residuals_2d(net, c, coords, "forward")
    loss = sum(r.square().mean() for r in res.values())
    loss.backward()
    assert torch.isfinite(loss) and all(torch.isfinite(p.grad).all() for p in net.parameters())
