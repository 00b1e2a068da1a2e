"""The Lagrangian frame (model.frame=lagrangian): jets, the flow-map residual against sh2d's Eulerian one, the
deposit of columns on a grid, config rules and a tiny run."""
import math

import numpy as np
import pytest
from omegaconf import OmegaConf
import torch

from avalanche_pinn.config import ConfigError, validate
from avalanche_pinn.models.flow_map import FlowMapNetwork
from avalanche_pinn.scenes.geometry import LabelRegion
from avalanche_pinn.models.jet import PAIRS_3D
from avalanche_pinn.physics import sh2d
from avalanche_pinn.physics.lagrangian2d import flow_map_residuals
from avalanche_pinn.scenes import build_scene
from conftest import compose


def _c4():
    return build_scene(compose(["case=c4"]).case)


def _finite_differences(f, point, step=1e-4):
    """First (3, 2) and second (3, 3, 2) derivatives of f: R^3 -> R^2 by central differences."""
    eye = torch.eye(3, dtype=point.dtype) * step
    first = torch.stack([(f(point + e) - f(point - e)) / (2 * step) for e in eye])
    second = torch.stack([torch.stack([(f(point + a + b) - f(point + a - b) - f(point - a + b) + f(point - a - b))
                                       / (4 * step * step) for b in eye]) for a in eye])
    return first, second


@pytest.mark.parametrize("release_time, output_init", [(0.0, "xavier"), (0.004, "zero")],
                         ids=["network", "release_term_alone"])
def test_flow_map_jet_matches_finite_differences(release_time, output_init):
    """The jets' first and second derivatives of Phi against central differences of Phi itself (float64): the
    network's part and the release term s(t) a0(X) alone (a zero last layer), whose X derivatives are h0's up to
    third order."""
    torch.manual_seed(0)
    net = FlowMapNetwork(_c4(), 16, 3, 0.005, 0.01, 0.005, output_init=output_init, release_time=release_time).double()
    assert net.layers[0].in_features == 4
    gen = torch.Generator().manual_seed(1)
    X, Y = net.labels.sample(6, lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen, dtype=torch.float64))
    X[0], Y[0] = 0.052, 0.003  # in the rim, where h0's derivatives are largest
    t_rim = 0.003  # early, while the release term is large
    t = 0.002 + 0.2 * torch.rand(6, generator=gen, dtype=torch.float64)
    t[0] = t_rim
    coords = torch.stack([X, Y, t], 1)
    jet = net._jet(coords, (0, 1, 2), PAIRS_3D)
    for n in range(len(coords)):
        first, second = _finite_differences(lambda p: net(p[None])[0].detach(), coords[n].clone(), step=5e-6)
        moved = first - torch.eye(3, 2, dtype=first.dtype)  # without the identity's unit derivatives
        scale1, scale2 = float(moved.abs().max()), float(second.abs().max())
        assert n > 0 or scale2 > 1.0  # the rim point: a large second derivative to compare
        assert torch.allclose(jet.d[:, n, :], first, atol=1e-5 * scale1 + 1e-9)
        for k, (i, j) in enumerate(PAIRS_3D):
            assert torch.allclose(jet.dd[k, n, :], second[i, j], atol=1e-4 * scale2 + 1e-7), (n, i, j)


def test_flow_map_jet_matches_autograd_first_and_second_derivatives():
    torch.manual_seed(0)
    net = FlowMapNetwork(_c4(), 16, 3, 0.005, 0.01, 0.005, output_init="xavier").double()
    gen = torch.Generator().manual_seed(1)
    X, Y = net.labels.sample(6, lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen, dtype=torch.float64))
    t = 0.001 + 0.2 * torch.rand(6, generator=gen, dtype=torch.float64)
    coords = torch.stack([X, Y, t], 1)
    jet = net._jet(coords, (0, 1, 2), PAIRS_3D)
    for n in range(len(coords)):
        point = coords[n].clone()
        jac = torch.autograd.functional.jacobian(lambda p: net(p[None])[0], point)  # (2, 3)
        hess = torch.stack([torch.autograd.functional.hessian(lambda p: net(p[None])[0, k], point) for k in range(2)])
        assert torch.allclose(jet.d[:, n, :].T, jac, rtol=1e-10, atol=1e-12)
        for k, (i, j) in enumerate(PAIRS_3D):
            assert torch.allclose(jet.dd[k, n, :], hess[:, i, j], rtol=1e-9, atol=1e-9)
    # released at rest: Phi(X, 0) = X and Phi_t(X, 0) = 0
    at_rest = coords.clone()
    at_rest[:, 2] = 0.0
    jet0 = net._jet(at_rest, (2,), ())
    assert torch.allclose(jet0.value, at_rest[:, :2]) and torch.allclose(jet0.d[0], torch.zeros_like(jet0.d[0]))


def _map(X, Y, t):
    """A nonlinear flow map with a closed-form-by-Newton inverse: x = X + a(t) Y^2, y = Y + b(t) Y^3 + c(t) X."""
    a, b, c = 0.8 * t**2, 30.0 * t**2, 0.3 * t**2
    return X + a * Y**2, Y + b * Y**3 + c * X


def _inverse(x, y, t, iterations=40):
    a, b, c = 0.8 * t**2, 30.0 * t**2, 0.3 * t**2
    Y = y.clone()
    for _ in range(iterations):  # y = Y + b Y^3 + c (x - a Y^2)
        f = Y + b * Y**3 + c * (x - a * Y**2) - y
        Y = Y - f / (1 + 3 * b * Y**2 - 2 * a * c * Y)
    return x - a * Y**2, Y


@pytest.mark.parametrize("friction_law, velocity_smoothing", [("regularized", 1e-3), ("projection", 1e-3),
                                                               ("projection", 3.0)])
def test_flow_map_residual_is_the_eulerian_momentum_residual_per_unit_mass(friction_law, velocity_smoothing):
    """h = h0 / J and U = Phi_t of a known nonlinear map, written as Eulerian fields (by inverting the map) and put
    through sh2d's residuals: R_x / (h g), R_y / (h g) equal the Lagrangian residual, and R_mass = 0. Both friction
    laws; the projection at two widths w_U."""
    scene = _c4()
    consts = sh2d.Constants2D.from_scene(scene, velocity_smoothing=velocity_smoothing, shear_smoothing=1e-2,
                                         friction_law=friction_law)
    g = math.sqrt(consts.g_x**2 + consts.g_z**2)
    gen = torch.Generator().manual_seed(3)
    n = 12
    X = 0.06 * (2 * torch.rand(n, generator=gen, dtype=torch.float64) - 1)
    Y = 0.06 * (2 * torch.rand(n, generator=gen, dtype=torch.float64) - 1)
    t = 0.05 + 0.3 * torch.rand(n, generator=gen, dtype=torch.float64)

    def h0(X, Y):
        return scene.initial_depth(X, Y, edge_width=0.02)

    # Lagrangian side: derivatives of the map by autograd
    phi_d = torch.zeros(3, n, 2, dtype=torch.float64)
    phi_dd = torch.zeros(6, n, 2, dtype=torch.float64)
    h0_v, h0_X, h0_Y = torch.zeros(n, dtype=torch.float64), torch.zeros(n, dtype=torch.float64), torch.zeros(n, dtype=torch.float64)
    for m in range(n):
        p = torch.stack([X[m], Y[m], t[m]])
        phi = lambda q: torch.stack(_map(q[0], q[1], q[2]))
        phi_d[:, m, :] = torch.autograd.functional.jacobian(phi, p).T
        hess = torch.stack([torch.autograd.functional.hessian(lambda q: phi(q)[k], p) for k in range(2)])
        for k, (i, j) in enumerate(PAIRS_3D):
            phi_dd[k, m, :] = hess[:, i, j]
        h0_v[m] = h0(X[m], Y[m])
        grad = torch.autograd.functional.jacobian(lambda q: h0(q[0], q[1]), p[:2])
        h0_X[m], h0_Y[m] = grad[0], grad[1]
    lag = flow_map_residuals(phi_d, phi_dd, h0_v, h0_X, h0_Y, consts)

    # Eulerian side: fields at x = Phi(X, t) through the inverse map
    x, y = _map(X, Y, t)
    x, y, tt = (v.detach().clone().requires_grad_(True) for v in (x, y, t))
    Xi, Yi = _inverse(x, y, tt)
    Xr, Yr, tr = Xi, Yi, tt

    def velocity(Xq, Yq, tq):
        a_t, b_t, c_t = 1.6 * tq, 60.0 * tq, 0.6 * tq
        return a_t * Yq**2, b_t * Yq**3 + c_t * Xq

    jac = 1.0 * (1 + 3 * 30.0 * tr**2 * Yr**2) - (2 * 0.8 * tr**2 * Yr) * (0.3 * tr**2)
    h = h0(Xr, Yr) / jac
    u, v = velocity(Xr, Yr, tr)
    grads = {}
    for name, field in (("h", h), ("u", u), ("v", v)):
        gx, gy, gt = torch.autograd.grad(field.sum(), (x, y, tt), create_graph=True)
        grads[name] = (gx, gy, gt)
    fields = sh2d.Fields2D(h=h, u=u, v=v, h_x=grads["h"][0], h_y=grads["h"][1], h_t=grads["h"][2],
                           u_x=grads["u"][0], u_y=grads["u"][1], u_t=grads["u"][2],
                           v_x=grads["v"][0], v_y=grads["v"][1], v_t=grads["v"][2])
    eul = sh2d.residuals(fields, consts)
    assert torch.allclose(eul["mass"], torch.zeros(n, dtype=torch.float64), atol=1e-9)
    assert torch.allclose(eul["x_momentum"] / (h * g), lag["x_momentum"], rtol=1e-7, atol=1e-9)
    assert torch.allclose(eul["y_momentum"] / (h * g), lag["y_momentum"], rtol=1e-7, atol=1e-9)
    assert float(lag["x_momentum"].abs().max()) > 1e-2  # not a trivially zero comparison
    assert torch.all(lag["fold"] == 0)


def test_fold_is_penalised_and_depth_stays_finite():
    scene = _c4()
    consts = sh2d.Constants2D.from_scene(scene)
    phi_d = torch.zeros(3, 2, 2, dtype=torch.float64)
    phi_d[0, :, 0] = torch.tensor([1.0, -0.5])  # the second column is folded over (J = -0.5)
    phi_d[1, :, 1] = 1.0
    phi_dd = torch.zeros(6, 2, 2, dtype=torch.float64)
    one = torch.ones(2, dtype=torch.float64)
    out = flow_map_residuals(phi_d, phi_dd, 0.1 * one, 0 * one, 0 * one, consts, jacobian_floor=0.05)
    assert out["fold"][0] == 0 and out["fold"][1] == pytest.approx((0.05 + 0.5) / 0.05)
    assert torch.isfinite(out["x_momentum"]).all()


def test_identity_map_deposits_the_initial_pile_on_the_grid_and_a_translation_moves_it():
    scene = _c4()
    net = FlowMapNetwork(scene, 8, 2, 0.005, 0.01, 0.005).double()  # zero last layer: Phi = X at all times
    x = np.arange(-0.1, 0.1, 0.005) + 0.0025
    y = np.arange(-0.1, 0.1, 0.005) + 0.0025
    fields = net.fields_on_grid(x, y, np.array([0.0, 0.5]))
    cell = 0.005**2
    volume = fields["h"].sum(axis=(1, 2)) * cell
    lattice_volume = float(net.initial_depth(*[torch.as_tensor(a) for a in net.labels.lattice(0.005 / 20)])[0].sum()) * (0.005 / 20) ** 2
    assert volume == pytest.approx([lattice_volume] * 2, rel=1e-9)  # every label's volume lands on the grid
    assert lattice_volume == pytest.approx(scene.initial_volume(0.005), rel=2e-3)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    h0 = scene.initial_depth(xx, yy, edge_width=0.005)
    # cloud-in-cell spreads each label over two cells (a tent filter): ~ the field, smoothed over the 5 mm rim
    assert np.abs(fields["h"][0] - h0).max() < 0.05 * scene.H0
    assert np.abs(fields["h"][0] - h0).mean() < 0.005 * scene.H0
    assert np.all(fields["u"] == 0) and np.all(fields["v"] == 0)
    with torch.no_grad():  # a uniform translation by (2 cm) t: output bias of N_x
        net.layers[-1].bias[0] = 0.02 / net.length
    moved = net.fields_on_grid(x, y, np.array([1.0]))
    centroid = (moved["h"][0] * xx).sum() / moved["h"][0].sum()
    assert centroid == pytest.approx(0.02 * (1 - math.exp(-(1.0 / 0.005) ** 2)), abs=1e-4)


def test_depth_at_reads_the_mapped_mass_where_it_is_and_nowhere_else():
    """depth_at (the deposit data term): the identity map gives h0 (H0 on the flat top, ~H0 / 2 at the smoothed rim's
    middle, 0 beyond the mass), a translation carries it along, and the same kernel read by fields_on_grid agrees."""
    scene = _c4()
    net = FlowMapNetwork(scene, 8, 2, 0.005, 0.01, 0.005).double()  # zero last layer: Phi = X
    points = torch.tensor([[0.0, 0.0, 0.0], [0.02, -0.01, 0.9], [scene.R0, 0.0, 0.3], [0.3, 0.0, 0.9]],
                          dtype=torch.float64)
    depth = net.depth_at(points, 0.005).detach().numpy()
    assert depth[:2] == pytest.approx([scene.H0] * 2, rel=1e-3)
    assert depth[2] == pytest.approx(scene.H0 / 2, rel=0.05)
    assert depth[3] == 0
    with torch.no_grad():  # a uniform translation by (2 cm) b(t)
        net.layers[-1].bias[0] = 0.02 / net.length
    moved = net.depth_at(torch.tensor([[scene.R0 + 0.02, 0.0, 0.9], [scene.R0, 0.0, 0.9]], dtype=torch.float64),
                         0.005).detach().numpy()
    assert moved[0] == pytest.approx(depth[2], rel=1e-6) and moved[1] == pytest.approx(scene.H0, rel=1e-3)
    x = np.array([scene.R0 - 0.0025, scene.R0 + 0.0025])  # cell centres of a 5 mm grid: the same tent weights
    grid = net.fields_on_grid(x, np.array([-0.0025, 0.0025]), np.array([0.0]))["h"][0]
    with torch.no_grad():
        net.layers[-1].bias[0] = 0.0
    read = net.depth_at(torch.tensor([[x[0], 0.0025, 0.0], [x[1], 0.0025, 0.0]], dtype=torch.float64), 0.005)
    assert read.detach().numpy() == pytest.approx(grid[:, 1], rel=0.02)


def test_depth_at_gradient_matches_finite_differences():
    """The data term's gradient reaches the network through the mapped positions (float64, central differences)."""
    torch.manual_seed(0)
    net = FlowMapNetwork(_c4(), 8, 2, 0.005, 0.01, 0.005, output_init="xavier").double()
    with torch.no_grad():
        net.layers[-1].weight.mul_(0.02)  # a gentle map, so the points stay within the mapped mass
    points = torch.tensor([[0.01, 0.0, 0.5], [-0.03, 0.02, 0.5], [0.0, -0.04, 0.2]], dtype=torch.float64)
    target = torch.tensor([0.05, 0.1, 0.02], dtype=torch.float64)
    loss = lambda: (net.depth_at(points, 0.005) - target).square().sum()
    weight = net.layers[-1].weight
    grad, = torch.autograd.grad(loss(), weight)
    assert grad.abs().max() > 0
    for index in [(0, 0), (1, 3), (0, 7)]:
        with torch.no_grad():
            weight[index] += 1e-7
            up = float(loss())
            weight[index] -= 2e-7
            down = float(loss())
            weight[index] += 1e-7
        assert (up - down) / 2e-7 == pytest.approx(float(grad[index]), rel=1e-4, abs=1e-9)


def test_label_region_covers_the_pile_and_its_rim_and_samples_inside_it():
    scene = _c4()
    region = LabelRegion(scene, 0.005)
    assert region.radius == pytest.approx(scene.R0 + 0.015)
    gen = torch.Generator().manual_seed(0)
    X, Y = region.sample(2000, lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen))
    r = torch.sqrt((X - scene.x_c) ** 2 + (Y - scene.y_c) ** 2)
    assert float(r.max()) <= region.radius + 1e-6
    # uniform in area: about a quarter of the points inside half the radius
    assert 0.2 < float((r < region.radius / 2).float().mean()) < 0.3


@pytest.mark.parametrize("case", ["c1", "c2", "c3", "c4", "pseudo2d_15", "pseudo2d_20", "pseudo2d_30"])
def test_lagrangian_preset_composes_on_every_2d_scene(case):
    cfg = compose(["experiment=lagrangian", f"case={case}"])
    validate(cfg)
    assert cfg.model.frame == "lagrangian" and cfg.data.collocation_region == "labels" and cfg.loss.w_data == 0


def test_lagrangian_budget_is_the_first_half_of_the_data_free_decay_and_the_strips_keep_all_of_it():
    """experiment=lagrangian stops at 750 epochs on data_free's per-step learning-rate decay (the same lr at every
    step up to there); experiment=lagrangian_strip runs data_free's whole 1,500 epochs on every strip."""
    piles, data_free = compose(["experiment=lagrangian"]), compose(["experiment=data_free"])
    per_step = lambda c: c.optim.final_lr_factor ** (1.0 / c.trainer.epochs)
    assert piles.trainer.epochs == data_free.trainer.epochs // 2
    assert per_step(piles) == pytest.approx(per_step(data_free), rel=1e-6)
    assert compose(["experiment=lagrangian_strip"]).case.name == "pseudo2d_15"
    for case in ("pseudo2d_15", "pseudo2d_20", "pseudo2d_30"):
        strip = compose(["experiment=lagrangian_strip", f"case={case}"])
        validate(strip)
        assert strip.model.frame == "lagrangian" and strip.loss.mass_power == piles.loss.mass_power
        assert (strip.trainer.epochs, strip.optim.final_lr_factor) == (data_free.trainer.epochs, data_free.optim.final_lr_factor)


@pytest.mark.parametrize("case", ["c1", "c2", "c3", "c4"])
def test_lagrangian_data_preset_is_the_lagrangian_preset_plus_the_deposit_points(case):
    """experiment=lagrangian_data changes only the data weight: the same map, budget and schedule, on every pile."""
    data, free = compose(["experiment=lagrangian_data", f"case={case}"]), compose(["experiment=lagrangian", f"case={case}"])
    validate(data)
    assert data.loss.w_data > 0 and data.loss.data_kernel_width > 0 and data.case.observation_points_m
    data.loss.w_data = free.loss.w_data
    assert data == free


@pytest.mark.parametrize("overrides, message", [
    (["loss.w_data=50", "loss.data_kernel_width=0"], "data_kernel_width"),
    (["data.collocation_region=kinematic"], "collocation_region=labels"),
    (["model.hard_ic_edge_width=0"], "hard_ic_edge_width"),
    (["model.jacobian_floor=0"], "jacobian_floor"),
    (["model.frame=lagrange"], "frame"),
])
def test_lagrangian_config_rejects_what_it_cannot_honour(overrides, message):
    with pytest.raises(ConfigError, match=message):
        validate(compose(["experiment=lagrangian", *overrides]))


def test_label_collocation_needs_the_lagrangian_frame():
    with pytest.raises(ConfigError, match="collocation_region=labels"):
        validate(compose(["experiment=data_free", "data.collocation_region=labels"]))


def test_tiny_lagrangian_run_conserves_volume_and_writes_every_output(tmp_path):
    from avalanche_pinn.pipeline import train

    cfg = compose(["experiment=lagrangian", "trainer.epochs=6", "data.n_collocation=128", "model.width=8",
                   "model.depth=2", "trainer.val_every=3", "trainer.ckpt_every=3", "trainer.log_every=2",
                   "trainer.progress_bar=false", "reference.dx=0.02", "reference.n_snapshots=5",
                   "reference.progress=false"])
    metrics = train(cfg, tmp_path)
    assert metrics["status"] == "ok" and metrics["epochs"] == 6
    # issue 31's yardstick (studies/pinn2d) recomputes the run's metrics from its fields and the reference
    from avalanche_pinn.studies.pinn2d import score_run as yardstick

    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / ".hydra" / "config.yaml")
    row = yardstick(tmp_path, "tiny")
    for key in ("iou_mean", "rmse_h_global_m", "depth_l1_rel_mean", "speed_at_ref_rest_m_s", "volume_ratio_min"):
        assert row[key] == pytest.approx(metrics[key], rel=1e-9, nan_ok=True), key
    assert (row["label"], row["case"], row["epochs"], row["holdout_loss"]) == ("tiny", "c4", 6, metrics["holdout_loss"])
    # the volume on the grid is the smoothed pile's at every snapshot, to the lattice's quadrature
    v_smoothed = cfg.case.H0_m * math.pi * (cfg.case.R0_m**2 + math.pi**2 * 0.005**2 / 12) / (math.pi * cfg.case.R0_m**2 * cfg.case.H0_m)
    assert metrics["volume_ratio_min"] == pytest.approx(v_smoothed, rel=5e-3)
    assert metrics["volume_ratio_max"] == pytest.approx(v_smoothed, rel=5e-3)
    assert set(k for k in metrics if k.startswith("holdout_loss_")) == {"holdout_loss_pde"}
    fields = np.load(tmp_path / "fields.npz")
    assert fields["h"].shape[1:] == (60, 40) and (fields["h"] >= 0).all() and np.isfinite(fields["u"]).all()
    # the residual over the whole mass at each snapshot: a mass-weighted mean, so its square cannot exceed the
    # mass-weighted mean square (Jensen)
    import pandas as pd

    moments = pd.read_csv(tmp_path / "residual_moments.csv")
    assert np.allclose(moments["t"], fields["t"]) and np.isfinite(moments.to_numpy()).all()
    assert (moments.mean_rx_g**2 + moments.mean_ry_g**2 <= moments.mean_square_g2 * (1 + 1e-6)).all()
    assert metrics["residual_moment_rms_g"] > 0
    # the run rebuilt from its config and checkpoint (pipeline.load_run) scores the same held-out loss
    from avalanche_pinn.pipeline import score_run

    assert score_run(tmp_path)["holdout_loss"] == pytest.approx(metrics["holdout_loss"], rel=1e-5)


def test_tiny_lagrangian_run_with_deposit_data_trains_the_data_term(tmp_path):
    """loss.w_data > 0 in the Lagrangian frame: the case's ten deposit points enter through depth_at, are logged and
    scored, and a resumed config rebuilds the same term."""
    import pandas as pd

    from avalanche_pinn.pipeline import train

    cfg = compose(["experiment=lagrangian", "loss.w_data=50", "trainer.epochs=4", "data.n_collocation=64",
                   "model.width=8", "model.depth=2", "trainer.val_every=4", "trainer.ckpt_every=4",
                   "trainer.log_every=1", "trainer.progress_bar=false", "reference.dx=0.02", "reference.n_snapshots=5",
                   "reference.progress=false", "evaluation.figures=false"])
    metrics = train(cfg, tmp_path)
    assert metrics["status"] == "ok"
    assert set(k for k in metrics if k.startswith("holdout_loss_")) == {"holdout_loss_pde", "holdout_loss_data"}
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert np.isfinite(history["loss_data"]).all() and (history["loss_data"] > 0).all()
    # the map starts at rest: the data term at step 0 is the initial pile read at the ten points (relative to H0)
    scene = build_scene(cfg.case)
    obs = np.array(scene.observation_points)
    assert len(obs) == 10 and 0 < history["loss_data"].iloc[0] < 1


def test_release_term_balances_the_initial_pressure_gradient_exactly():
    """With the release term and a network at rest (zero last layer), Phi_tt(X, 0) = -g_z grad h0: at t = 0 the
    residual is gravity's downslope pull alone, -g_x / g, at every label (rim included, where the pressure term is
    ~20 g); without it the rim's residual is the pressure gradient itself."""
    scene = _c4()
    consts = sh2d.Constants2D.from_scene(scene)
    g = math.sqrt(consts.g_x**2 + consts.g_z**2)
    gen = torch.Generator().manual_seed(2)
    uniform = lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen, dtype=torch.float64)
    with_release = FlowMapNetwork(scene, 8, 2, 0.02, 0.01, 0.005, release_time=0.004).double()
    without = FlowMapNetwork(scene, 8, 2, 0.02, 0.01, 0.005).double()
    X, Y = with_release.labels.sample(200, uniform)
    coords = torch.stack([X, Y, torch.zeros_like(X)], 1)
    r = with_release.residuals(coords, consts)
    assert torch.allclose(r["x_momentum"], torch.full_like(X, -consts.g_x / g), atol=1e-9)
    assert torch.allclose(r["y_momentum"], torch.zeros_like(X), atol=1e-9)
    plain = without.residuals(coords, consts)
    assert float(plain["x_momentum"].abs().max()) > 10.0  # the rim's pressure gradient, in g


def test_mass_power_weights_each_label_by_its_initial_depth():
    from avalanche_pinn.models.pinn_module import PINNModule

    cfg = compose(["experiment=lagrangian", "model.width=8", "model.depth=2", "model.output_init=xavier"])
    assert cfg.loss.mass_power == 0.5  # the preset's value
    scene = build_scene(cfg.case)
    weighted = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, 10)
    cfg.loss.mass_power = 0.0
    plain = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, 10)
    plain.load_state_dict(weighted.state_dict())
    gen = torch.Generator().manual_seed(0)
    X, Y = plain.net.labels.sample(300, lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen))
    coords = torch.stack([X, Y, 0.1 * torch.rand(300, generator=gen)], 1)
    pointwise = plain._pde_pointwise(coords).detach()
    h0 = scene.initial_depth(X, Y, edge_width=cfg.model.hard_ic_edge_width)
    assert float(plain._pde_loss(coords)) == pytest.approx(float(pointwise.mean()), rel=1e-6)
    assert float(weighted._pde_loss(coords)) == pytest.approx(float((pointwise * (h0 / scene.H0).sqrt()).mean()),
                                                              rel=1e-5)
    # residual-based resampling scores the same weighted integrand whose mean the loss is
    assert torch.allclose(weighted.squared_residual(coords), pointwise * (h0 / scene.H0).sqrt(), rtol=1e-5)
    assert torch.allclose(plain.squared_residual(coords), pointwise)


def test_strip_release_term_has_the_parabola_derivatives():
    """A strip's h0 = H0 (1 - xi^2) depends on x only: the release term's derivatives exist (zero in y, constant
    curvature in x) and the t = 0 residual is -g_x / g on the ridge, as on the pile."""
    scene = build_scene(compose(["case=pseudo2d_15"]).case)
    consts = sh2d.Constants2D.from_scene(scene)
    g = math.sqrt(consts.g_x**2 + consts.g_z**2)
    net = FlowMapNetwork(scene, 8, 2, 0.02, 0.01, 0.0, release_time=0.005).double()
    gen = torch.Generator().manual_seed(4)
    X, Y = net.labels.sample(50, lambda n, lo, hi: lo + (hi - lo) * torch.rand(n, generator=gen, dtype=torch.float64))
    r0 = net.residuals(torch.stack([X, Y, torch.zeros_like(X)], 1), consts)
    assert torch.allclose(r0["x_momentum"], torch.full_like(X, -consts.g_x / g), atol=1e-9)
    jet = net._jet(torch.stack([X, Y, torch.full_like(X, 0.003)], 1), (0, 1, 2), PAIRS_3D)
    assert torch.isfinite(jet.dd).all() and float(jet.dd[:, :, 1].abs().max()) == 0.0  # nothing moves across


def test_a_label_at_the_piles_centre_has_finite_residuals_with_the_release_term():
    """torch.rand can return 0, which LabelRegion maps to r = 0 exactly; there the third derivatives of h0's
    sqrt(r^2) overflowed and the release term's residual was NaN (session 15: a run stopped at step 712 with fresh
    labels every step). In training precision (float32) the centre's residual is now finite and, at t = 0, the same
    -g_x / g as every other label's."""
    scene = _c4()
    consts = sh2d.Constants2D.from_scene(scene)
    g = math.sqrt(consts.g_x**2 + consts.g_z**2)
    net = FlowMapNetwork(scene, 8, 2, 0.02, 0.01, 0.005, release_time=0.005)
    X = torch.tensor([scene.x_c, scene.x_c + 1e-12, scene.x_c + 1e-6, scene.x_c + 0.01])
    Y = torch.full_like(X, scene.y_c)
    at = {t: net.residuals(torch.stack([X, Y, torch.full_like(X, t)], 1), consts) for t in (0.0, 0.01)}
    for t, r in at.items():
        assert all(bool(torch.isfinite(v).all()) for v in r.values()), (t, r)
    assert torch.allclose(at[0.0]["x_momentum"], torch.full_like(X, -consts.g_x / g), atol=1e-6)


def test_residual_moments_over_time_at_release_are_gravity_alone():
    """With the release term and a network at rest, R = -g_x / g at every label at t = 0 (see above): the lattice's
    mass-weighted mean is that, and the first moment vanishes (the offsets from the centre of mass average to zero);
    later the pressure is no longer balanced and the moments move."""
    scene = _c4()
    consts = sh2d.Constants2D.from_scene(scene)
    net = FlowMapNetwork(scene, 8, 2, 0.02, 0.01, 0.005, release_time=0.004).double()
    moments = net.residual_moments_over_time(np.array([0.0, 0.01]), consts, spacing=0.004)
    assert moments["mean_rx_g"][0] == pytest.approx(-math.sin(math.radians(15.0)), abs=1e-9)
    assert moments["mean_ry_g"][0] == pytest.approx(0.0, abs=1e-9)
    for k in ("first_xx_g", "first_xy_g", "first_yx_g", "first_yy_g"):
        assert moments[k][0] == pytest.approx(0.0, abs=1e-9)
    assert moments["mean_square_g2"][0] == pytest.approx(math.sin(math.radians(15.0)) ** 2, rel=1e-9)
    assert abs(moments["first_xx_g"][1]) > 1e-3  # 10 ms on, the unbalanced pressure spreads the pile


def test_lagrangian_data_small_is_the_data_preset_with_a_small_network_few_points_and_more_epochs():
    small, data = compose(["experiment=lagrangian_data_small"]), compose(["experiment=lagrangian_data"])
    validate(small)
    assert (small.model.width, small.data.n_collocation, small.trainer.epochs) == (16, 500, 3000)
    assert (small.data.residual_pool, small.data.resample_every) == (2, 20)
    for key in ["model.width", "data.n_collocation", "trainer.epochs", "data.residual_pool", "data.resample_every"]:
        section, name = key.split(".")
        small[section][name] = data[section][name]
    assert small == data
