"""2D residuals against finite differences on an analytic field, including the sgn and u/|U| terms."""
import dataclasses
import math

import numpy as np
import pytest
import torch

from avalanche_pinn.models import derivatives
from avalanche_pinn.models.mlp import MLP
from avalanche_pinn.physics import sh2d


def assert_tangents_match_reverse_mode(net, coords: torch.Tensor) -> None:
    """net.forward_with_tangents gives the outputs of net(coords) and their input Jacobian (reverse mode)."""
    coords = coords.detach().requires_grad_(True)
    value, tangents = net.forward_with_tangents(coords)
    reverse = net(coords)
    torch.testing.assert_close(value, reverse)
    for k in range(reverse.shape[1]):
        (jac,) = torch.autograd.grad(reverse[:, k].sum(), coords, retain_graph=True)
        torch.testing.assert_close(tangents[:, :, k].t(), jac)

C = sh2d.Constants2D(g_x=9.81 * math.sin(0.26), g_y=0.0, g_z=9.81 * math.cos(0.26), tan_delta=math.tan(0.49),
                     sin_phi=math.sin(0.42), velocity_smoothing=1e-9, shear_smoothing=1e-9)


def fields(x, y, t, lib):
    h = 0.05 + 0.02 * lib.sin(3 * x) * lib.cos(2 * y) * lib.exp(-t)
    u = 0.6 * lib.sin(2 * x + y) + 0.3 * t
    v = 0.4 * lib.cos(x - 3 * y) - 0.1
    return h, u, v


def expected(x, y, t, s=1e-6):
    f = lambda xx, yy, tt: fields(xx, yy, tt, np)
    d = lambda q, axis: ((q(*(a + s * (i == axis) for i, a in enumerate((x, y, t))))
                          - q(*(a - s * (i == axis) for i, a in enumerate((x, y, t))))) / (2 * s))
    hh = lambda *a: f(*a)[0]
    hu = lambda *a: f(*a)[0] * f(*a)[1]
    hv = lambda *a: f(*a)[0] * f(*a)[2]
    F = lambda *a: f(*a)[0] * f(*a)[1] ** 2 + 0.5 * C.g_z * f(*a)[0] ** 2
    G = lambda *a: f(*a)[0] * f(*a)[2] ** 2 + 0.5 * C.g_z * f(*a)[0] ** 2
    huv = lambda *a: f(*a)[0] * f(*a)[1] * f(*a)[2]
    h, u, v = f(x, y, t)
    speed = np.sqrt(u**2 + v**2)
    u_y = d(lambda *a: f(*a)[1], 1)
    v_x = d(lambda *a: f(*a)[2], 0)
    s_x = C.g_x * h - u / speed * h * C.g_z * C.tan_delta - h * np.sign(u_y) * C.sin_phi * C.g_z * d(hh, 1)
    s_y = C.g_y * h - v / speed * h * C.g_z * C.tan_delta - h * np.sign(v_x) * C.sin_phi * C.g_z * d(hh, 0)
    mass = d(hh, 2) + d(hu, 0) + d(hv, 1)
    rx = d(hu, 2) + d(F, 0) + d(huv, 1) - s_x
    ry = d(hv, 2) + d(huv, 0) + d(G, 1) - s_y
    away = (np.abs(u_y) > 0.05) & (np.abs(v_x) > 0.05) & (speed > 0.05)
    return {"mass": mass, "x_momentum": rx, "y_momentum": ry}, away


def test_2d_residuals_match_finite_differences_away_from_the_kinks():
    rng = np.random.default_rng(0)
    x, y, t = rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 300), rng.uniform(0, 1, 300)
    ref, away = expected(x, y, t)
    assert away.sum() > 100
    tx, ty, tt = (torch.tensor(a, requires_grad=True) for a in (x, y, t))
    h, u, v = fields(tx, ty, tt, torch)
    def g(q, a):
        (d,) = torch.autograd.grad(q.sum(), a, retain_graph=True, allow_unused=True)
        return torch.zeros_like(a) if d is None else d
    f = sh2d.Fields2D(h, u, v, g(h, tx), g(h, ty), g(h, tt), g(u, tx), g(u, ty), g(u, tt), g(v, tx), g(v, ty), g(v, tt))
    res = sh2d.residuals(f, C)
    for name, value in res.items():
        np.testing.assert_allclose(value.detach().numpy()[away], ref[name][away], atol=1e-6, err_msg=name)


def test_regularised_terms_are_finite_at_rest_and_dry():
    zero = torch.zeros(4, requires_grad=True)
    f = sh2d.Fields2D(*(zero * 1.0 for _ in range(12)))
    c = sh2d.Constants2D(1.0, 0.0, 9.0, 0.5, 0.4)
    res = sh2d.residuals(f, c)
    total = sum(r.square().sum() for r in res.values())
    (grad,) = torch.autograd.grad(total, zero)
    assert all(torch.isfinite(r).all() for r in res.values()) and torch.isfinite(grad).all()


@pytest.mark.parametrize("width", [1e-1, 1e-2, 1e-3])
def test_basal_direction_converges_to_the_unit_vector(width):
    u = torch.tensor([0.3, -1.0, 0.0])
    v = torch.tensor([0.4, 0.0, 2.0])
    c = sh2d.Constants2D(0, 0, 1, 1, 1, velocity_smoothing=width)
    dx, dy = sh2d.basal_direction(u, v, c)
    exact = torch.stack([u, v]) / torch.sqrt(u**2 + v**2)
    assert float((torch.stack([dx, dy]) - exact).abs().max()) < width


def test_2d_derivative_strategies_agree_to_round_off():
    torch.manual_seed(0)
    net = MLP([-0.4, -0.4, 0], [0.8, 0.4, 0.95], ["h", "u", "v"], 16, 3, "softplus").double()
    coords = torch.rand(200, 3, dtype=torch.float64) * torch.tensor([1.2, 0.8, 0.95]) + torch.tensor([-0.4, -0.4, 0])
    c = sh2d.Constants2D(2.5, 0.0, 9.5, 0.53, 0.41)
    results = {s: derivatives.residuals_2d(net, c, coords, s) for s in derivatives.STRATEGIES}
    for res in results.values():
        for name, value in res.items():
            torch.testing.assert_close(value, results["per_flux"][name], atol=1e-12, rtol=1e-10)




def random_fields(n=500, seed=0, speed=1.0):
    g = torch.Generator().manual_seed(seed)
    r = lambda scale=1.0: scale * (2 * torch.rand(n, generator=g, dtype=torch.float64) - 1)
    h = 0.01 + 0.2 * torch.rand(n, generator=g, dtype=torch.float64)
    return sh2d.Fields2D(h, speed * r(), speed * r(), r(), r(), r(), r(), r(), r(), r(), r(), r())


def test_projection_friction_equals_the_regularized_one_when_sliding():
    """|U| >> w_U: the natural-map residual of Coulomb's law is the regularized residual to O(w_U / |U|)."""
    f = random_fields(speed=1.0)
    fast = torch.sqrt(f.u**2 + f.v**2) > 0.2
    w = 1e-4
    reg = sh2d.residuals(f, dataclasses.replace(C, velocity_smoothing=w))
    proj = sh2d.residuals(f, dataclasses.replace(C, velocity_smoothing=w, friction_law="projection"))
    torch.testing.assert_close(proj["mass"], reg["mass"], rtol=0, atol=0)
    for name in ("x_momentum", "y_momentum"):
        scale = float(reg[name][fast].abs().max())
        assert float((proj[name] - reg[name])[fast].abs().max()) < 50 * w * scale / 0.2, name


def test_projection_friction_holds_a_deposit_at_rest_exactly():
    """U = 0: the residual vanishes while the driving force is within the friction limit r = h g_z tan(delta) (the
    regularized law leaves the whole driving force as residual), and is the excess force beyond it."""
    n = 200
    g = torch.Generator().manual_seed(1)
    h = 0.05 + 0.1 * torch.rand(n, generator=g, dtype=torch.float64)
    h_x, h_y = (2 * torch.rand(n, generator=g, dtype=torch.float64) - 1 for _ in range(2))
    zero = torch.zeros(n, dtype=torch.float64)
    f = sh2d.Fields2D(h, zero, zero, h_x, h_y, zero, zero, zero, zero, zero, zero, zero)
    c = dataclasses.replace(C, friction_law="projection")
    res = sh2d.residuals(f, c)
    # the force the friction must supply: gravity + internal friction - pressure gradient (nothing moves)
    d_x, d_y = sh2d.driving_forces(f, c)
    need_x, need_y = d_x - C.g_z * h * h_x, d_y - C.g_z * h * h_y
    need = torch.sqrt(need_x**2 + need_y**2)
    r = h * C.g_z * C.tan_delta
    held = need <= r
    assert 20 < int(held.sum()) < n - 20
    assert float(res["x_momentum"][held].abs().max()) == 0.0 and float(res["y_momentum"][held].abs().max()) == 0.0
    torch.testing.assert_close(res["x_momentum"][~held], -(need_x * (1 - r / need))[~held])
    torch.testing.assert_close(res["y_momentum"][~held], -(need_y * (1 - r / need))[~held])
    regularized = sh2d.residuals(f, C)
    assert float(regularized["x_momentum"][held].abs().min()) > 0.0


def test_projection_friction_is_finite_when_dry_and_strategies_agree():
    """Dry and at rest: finite with a finite gradient. Through a network: the strategies agree on points in both
    branches of the projection (held: |F + r U / w| <= r, sliding: outside), with w = 0.1 m/s so both occur."""
    zero = torch.zeros(4, requires_grad=True)
    f = sh2d.Fields2D(*(zero * 1.0 for _ in range(12)))
    c = dataclasses.replace(C, friction_law="projection", velocity_smoothing=0.1)
    total = sum(r.square().sum() for r in sh2d.residuals(f, c).values())
    (grad,) = torch.autograd.grad(total, zero)
    assert torch.isfinite(total) and torch.isfinite(grad).all()
    torch.manual_seed(0)
    net = MLP([-0.4, -0.4, 0], [0.8, 0.4, 0.95], ["h", "u", "v"], 16, 3, "softplus").double()
    coords = torch.rand(200, 3, dtype=torch.float64) * torch.tensor([1.2, 0.8, 0.95]) + torch.tensor([-0.4, -0.4, 0])
    fields = derivatives.fields_2d(net, coords, "jacobian")
    balance = sh2d.flux_divergences(fields, c)
    d_x, d_y = sh2d.driving_forces(fields, c)
    a_x = d_x - balance["x_t"] - balance["x_div"] + sh2d.basal_limit(fields, c) * fields.u / c.velocity_smoothing
    a_y = d_y - balance["y_t"] - balance["y_div"] + sh2d.basal_limit(fields, c) * fields.v / c.velocity_smoothing
    inside = torch.sqrt(a_x**2 + a_y**2) <= sh2d.basal_limit(fields, c)
    assert 10 < int(inside.sum()) < len(coords) - 10
    results = {s: derivatives.residuals_2d(net, c, coords, s) for s in derivatives.STRATEGIES}
    for res in results.values():
        for name, value in res.items():
            torch.testing.assert_close(value, results["per_flux"][name], atol=1e-12, rtol=1e-10)

@pytest.mark.parametrize("case", ["c4", "pseudo2d_15", "sh1d_coupled"])
def test_hard_initial_condition_is_exact_and_its_tangents_match_autograd(case):
    from avalanche_pinn.models.constraints import HardInitialCondition
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    scene = build_scene(compose([f"case={case}"]).case)
    outputs = getattr(scene, "outputs", ("h", "u", "v"))
    torch.manual_seed(0)
    net = HardInitialCondition(MLP(scene.lower, scene.upper, outputs, 12, 2, "softplus"), scene, 0.05).double()
    lo, hi = torch.tensor(scene.lower, dtype=torch.float64), torch.tensor(scene.upper, dtype=torch.float64)
    coords = lo + (hi - lo) * torch.rand(64, len(lo), dtype=torch.float64)
    at_zero = coords.clone()
    at_zero[:, -1] = 0
    out = net(at_zero)
    h0 = scene.initial_depth(*[at_zero[:, i] for i in range(len(lo) - 1)])
    torch.testing.assert_close(out[:, outputs.index("h")], h0.to(out.dtype))
    for k, name in enumerate(outputs):
        if name != "h":
            assert float(out[:, k].abs().max()) == 0.0
    assert_tangents_match_reverse_mode(net, coords)


@pytest.mark.parametrize("case", ["c4", "sh1d_coupled"])
def test_depth_blend_rate_at_release_is_the_networks_mismatch_over_the_time_scale(case):
    """h = (1 - tau) h0 + tau N_h with tau = 1 - exp(-t / t_s): h(0) = h0 exactly and h_t(0) = (N_h(x, 0) - h0) / t_s
    (the forward tangents)."""
    from avalanche_pinn.models.constraints import HardInitialCondition
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    scene = build_scene(compose([f"case={case}"]).case)
    outputs = getattr(scene, "outputs", ("h", "u", "v"))
    k_h = outputs.index("h")
    lo, hi = torch.tensor(scene.lower, dtype=torch.float64), torch.tensor(scene.upper, dtype=torch.float64)
    torch.manual_seed(0)
    bare = MLP(scene.lower, scene.upper, outputs, 12, 2, "softplus").double()
    linear = HardInitialCondition(bare, scene, 0.05)
    at_zero = lo + (hi - lo) * torch.rand(64, len(lo), dtype=torch.float64)
    at_zero[:, -1] = 0
    h0 = scene.initial_depth(*[at_zero[:, i] for i in range(len(lo) - 1)]).to(torch.float64)
    torch.testing.assert_close(linear(at_zero)[:, k_h], h0)
    _, tangents = linear.forward_with_tangents(at_zero)
    mismatch = bare(at_zero)[:, k_h] - h0
    assert float(mismatch.abs().max()) > 1e-3  # so the check below can fail
    torch.testing.assert_close(tangents[-1, :, k_h], mismatch / 0.05)


def test_smoothed_pile_rim_has_the_analytic_slope_volume_and_tangents():
    """The sharp cylinder's wall is invisible to autograd (zero gradient); the tanh rim is not."""
    from avalanche_pinn.models.constraints import HardInitialCondition
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    scene = build_scene(compose(["case=c4"]).case)
    w = 0.005
    x = torch.tensor([scene.R0, 0.0, 0.3], dtype=torch.float64, requires_grad=True)
    y = torch.zeros(3, dtype=torch.float64)
    (sharp_slope,) = torch.autograd.grad((scene.initial_depth(x, y) + 0.0 * x).sum(), x)
    assert float(sharp_slope.abs().max()) == 0.0  # the reason for the smoothing
    h = scene.initial_depth(x, y, edge_width=w)
    (slope,) = torch.autograd.grad(h.sum(), x)
    # d/dr [H0 (1 + tanh((R0 - r)/w)) / 2] at r = R0 is -H0 / (2 w)
    assert float(slope[0]) == pytest.approx(-scene.H0 / (2 * w), rel=1e-9)
    assert float(h[0]) == pytest.approx(scene.H0 / 2)
    assert float(h[1]) == pytest.approx(scene.H0, rel=1e-8) and float(h[2]) < 1e-20
    # volume: fine midpoint quadrature against the closed form
    xs = np.linspace(-0.1, 0.1, 1601)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    quadrature = scene.initial_depth(X, Y, edge_width=w).sum() * (xs[1] - xs[0]) ** 2
    assert quadrature == pytest.approx(scene.initial_volume(w), rel=1e-6)
    # the hard-IC network carries the smoothed pile at t = 0 and its tangents match reverse mode
    torch.manual_seed(0)
    net = HardInitialCondition(MLP(scene.lower, scene.upper, ("h", "u", "v"), 12, 2, "softplus"), scene, 0.05,
                               edge_width=w).double()
    coords = torch.tensor([[scene.R0, 0.0, 0.0], [0.03, 0.04, 0.0], [0.049, 0.01, 0.02]], dtype=torch.float64)
    torch.testing.assert_close(net(coords)[:2, 0], scene.initial_depth(coords[:2, 0], coords[:2, 1], edge_width=w))
    coords.requires_grad_(True)
    _, tangents = net.forward_with_tangents(coords)
    reverse = net(coords)
    (jac,) = torch.autograd.grad(reverse[:, 0].sum(), coords)
    torch.testing.assert_close(tangents[:, :, 0].t(), jac)
    assert float(jac[0, 0]) < -20.0  # the rim's pressure gradient reaches the residual


@pytest.mark.parametrize("hard_ic", [False, True])
def test_time_warp_keeps_the_window_and_its_tangents_match_autograd(hard_ic):
    from avalanche_pinn.models.constraints import HardInitialCondition
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    scene = build_scene(compose(["case=c4"]).case)
    torch.manual_seed(1)
    net = MLP(scene.lower, scene.upper, ("h", "u", "v"), 12, 2, "softplus", time_warp=0.02).double()
    ends = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, scene.t_max]], dtype=torch.float64)
    warped, rate = net._warp(ends)
    torch.testing.assert_close(warped, ends)  # [0, t_max] onto itself
    # dT/dt = t_max / (log(1 + t_max / t_c) (t_c + t)): early times stretched, late ones compressed
    assert float(rate[0]) == pytest.approx(scene.t_max / (math.log1p(scene.t_max / 0.02) * 0.02))
    assert float(rate[0]) > 1 > float(rate[1])
    if hard_ic:
        net = HardInitialCondition(net, scene, 0.01, edge_width=0.005)
    lo, hi = torch.tensor(scene.lower, dtype=torch.float64), torch.tensor(scene.upper, dtype=torch.float64)
    assert_tangents_match_reverse_mode(net, lo + (hi - lo) * torch.rand(50, 3, dtype=torch.float64))


def test_volume_within_reach_counts_only_the_depth_inside_the_front_bound():
    """loss.volume_within_reach: a uniform film of depth c contributes c * cell * (cells inside r(t) + 2 cm) only."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf
    from torch import nn

    from avalanche_pinn.scenes.geometry import distance_beyond_footprint, kinematic_reach
    from avalanche_pinn.models.pinn_module import PINNModule
    from avalanche_pinn.scenes import build_scene
    from conftest import compose

    class Film(nn.Module):
        outputs = ["h", "u", "v"]

        def forward(self, coords):
            return torch.cat([torch.full_like(coords[:, :1], 1e-3), torch.zeros_like(coords[:, :2])], dim=1)

    cfg = compose(["experiment=data_free", "loss.volume_within_reach=true"])
    scene = build_scene(cfg.case)
    c = lambda node: OmegaConf.to_container(node)
    module = PINNModule(scene, c(cfg.model), c(cfg.physics), c(cfg.loss), c(cfg.optim), 10)
    module.net, module.weights["pde"] = Film(), 0.0
    xs, ys = torch.linspace(-0.39, 0.79, 60), torch.linspace(-0.39, 0.39, 40)
    X, Y = torch.meshgrid(xs, ys, indexing="ij")
    times = torch.tensor([0.05, 0.5])
    grid = torch.stack([torch.stack([X.flatten(), Y.flatten(), torch.full((X.numel(),), float(t))], 1) for t in times])
    module.volume_cell_area = float((xs[1] - xs[0]) * (ys[1] - ys[0]))
    points = SimpleNamespace(collocation=grid[0], ic=None, bc=None, data=None, volume=grid)
    inside = [(distance_beyond_footprint(scene, X, Y) <= kinematic_reach(scene, float(t)) + 0.02).sum() for t in times]
    volumes = torch.tensor([1e-3 * module.volume_cell_area * float(n) for n in inside])
    expected = ((volumes - module.initial_volume) / module.initial_volume).square().mean()
    assert inside[0] < X.numel() == inside[1]  # the bound cuts at 0.05 s and covers the domain by 0.5 s
    torch.testing.assert_close(module.loss_terms(points)["volume"], expected.to(torch.float32), rtol=1e-5, atol=0)
    module.formulation.volume_within_reach = False  # the whole film counts
    full = ((1e-3 * module.volume_cell_area * X.numel() - module.initial_volume) / module.initial_volume) ** 2
    assert float(module.loss_terms(points)["volume"]) == pytest.approx(full, rel=1e-5)


def test_zero_output_init_starts_from_rest_with_a_uniform_depth():
    torch.manual_seed(0)
    net = MLP([-0.4, -0.4, 0], [0.8, 0.4, 0.95], ["h", "u", "v"], 16, 3, "softplus", output_scale=[0.1, 1.0, 1.0],
              h_bias_init=-7.0, output_init="zero").double()
    coords = torch.rand(50, 3, dtype=torch.float64)
    out, tangents = net.forward_with_tangents(coords)
    assert torch.all(out[:, 1:] == 0) and torch.all(tangents == 0)
    assert torch.allclose(out[:, 0], torch.full((50,), 0.1 * math.log1p(math.exp(-7.0)), dtype=torch.float64))
    # the last layer still gets a gradient, so training moves off rest (the hidden layers follow once it has)
    out.sum().backward()
    assert net.layers[-1].weight.grad.abs().sum() > 0
