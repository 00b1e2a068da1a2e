"""Engine pinn of calibrate.py: the friction angle as a trainable parameter of the PINN (calibration/pinn_engine.py).

A gradient reaches the angle through the real flow-map residual; on a twin whose motion is known exactly (a pile
sliding rigidly at the acceleration a bed friction delta_true gives), training moves the angle to delta_true from
either side; the ensemble's interval; and the engine end to end at a tiny budget (calibration.json as the fv
engine writes it)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from torch import nn

from conftest import compose

pytest.importorskip("lightning")

from avalanche_pinn.calibration.pinn_engine import build_inverse_module, ensemble_summary  # noqa: E402

TINY = ["case=c4", "experiment=lagrangian", "model.width=16", "model.depth=2", "data.n_collocation=256",
        "optim.ema_decay=0", "trainer.log_every=10"]


def _module(overrides, bounds, init, lr=0.05, warmup=0):
    from avalanche_pinn.scenes import build_scene

    cfg = compose(TINY + overrides)
    scene = build_scene(cfg.case)
    return cfg, scene, build_inverse_module(cfg, scene, ["delta_deg"], bounds, init, lr, warmup)


def test_the_angle_gets_a_gradient_through_the_flow_map_residual():
    from avalanche_pinn.pipeline import build_datamodule

    torch.manual_seed(0)
    cfg, scene, m = _module([], {"delta_deg": (23.0, 33.0)}, {"delta_deg": 28.0})
    assert float(m.angles_deg().detach()) == pytest.approx(28.0, abs=1e-4)
    dm = build_datamodule(cfg, scene, None, None)
    dm.setup()
    # a network that moves (the zero-initialised last layer would give U = 0, where the friction term vanishes)
    with torch.no_grad():
        nn.init.normal_(m.net.layers[-1].weight, std=0.3)
    loss = m.total_loss(m.loss_terms(dm.points))
    loss.backward()
    g = m.angle_raw.grad
    assert g is not None and torch.isfinite(g).all() and float(g.abs()) > 0
    # the constants the residual used carry the angle (tan(delta) is a tensor in the graph), the scene's are untouched
    assert torch.is_tensor(m.formulation.constants.tan_delta)
    assert m._fixed_constants.tan_delta == pytest.approx(math.tan(math.radians(28.0)))


class SlidingPile(nn.Module):
    """A twin with a known answer: Phi = X + t^2 / 2 (a, b), the pile sliding rigidly; a = g_x - g_z tan(delta_true)
    (fixed), b across the slope (trained; truth 0). Inside the pile's flat top (grad h0 = 0) this is an exact solution
    of the flow map's equations at delta_true; the rim's labels (pressure-driven) are left out of its residual."""

    def __init__(self, scene, a: float) -> None:
        super().__init__()
        from avalanche_pinn.models.flow_map import FlowMapNetwork

        self.h0 = FlowMapNetwork(scene, 4, 1, 0.02, 0.01, 0.005)  # for h0 and its gradient only
        self.a = float(a)
        self.b = nn.Parameter(torch.tensor(0.1))
        self.outputs = ["x", "y"]

    def _h0_derivatives(self, coords, order):
        return self.h0._h0_derivatives(coords, order)

    def residuals(self, coords, constants):
        from avalanche_pinn.physics.lagrangian2d import flow_map_residuals

        t = coords[:, 2]
        one, zero = torch.ones_like(t), torch.zeros_like(t)
        phi_d = torch.stack([torch.stack([one, zero], -1), torch.stack([zero, one], -1),
                             torch.stack([self.a * t, self.b * t], -1)])
        phi_dd = torch.zeros(6, len(t), 2, dtype=t.dtype)
        phi_dd[5] = torch.stack([self.a * one, self.b * one], -1)
        h0, (h0_X, h0_Y), _ = self._h0_derivatives(coords, 1)
        res = flow_map_residuals(phi_d, phi_dd, h0, h0_X, h0_Y, constants)
        flat = ((h0_X.abs() + h0_Y.abs()) < 1e-9).to(t.dtype)
        return {k: v * flat for k, v in res.items()}


@pytest.mark.parametrize("start", [6.0, 13.0])
def test_training_moves_the_angle_to_the_twin_truth(start):
    import lightning as L

    from avalanche_pinn.pipeline import build_datamodule, quiet_lightning

    truth = 10.0  # below the 15 deg slope: the pile slides
    steps, warmup = 200, 20
    cfg, scene, m = _module([f"trainer.epochs={steps}", "data.time_distribution=uniform", "optim.lr=0.01"],
                            {"delta_deg": (5.0, 14.0)}, {"delta_deg": start}, lr=0.05, warmup=warmup)
    m.net = SlidingPile(scene, scene.g_x - scene.g_z * math.tan(math.radians(truth)))
    quiet_lightning()
    L.seed_everything(0, verbose=False)
    dm = build_datamodule(cfg, scene, None, None, steps_per_epoch=steps)
    trainer = L.Trainer(max_steps=steps, max_epochs=-1, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False, limit_val_batches=0,
                        num_sanity_val_steps=0, inference_mode=False)
    trainer.fit(m, datamodule=dm)
    hist = np.array([a[0] for _, a in m.angle_history])
    assert len(hist) == steps
    assert np.allclose(hist[:warmup], start, atol=1e-4)  # fixed during the warm-up
    assert abs(hist[-1] - truth) < 0.3, (start, hist[::20], float(m.net.b))
    assert abs(float(m.net.b.detach())) < 0.05


def test_ensemble_interval_is_the_student_t_prediction_interval():
    v = np.array([[27.0], [27.5], [28.0], [28.5], [29.0]])
    s = ensemble_summary(v, ["delta_deg"], {"delta_deg": (23.0, 33.0)}, 0.6)["delta_deg"]
    sd = np.std(v, ddof=1)
    half = 2.1318 * sd * math.sqrt(1 + 1 / 5)
    assert s["estimate"] == pytest.approx(28.0)
    assert s["interval_90"] == pytest.approx([28.0 - half, 28.0 + half], abs=1e-3)
    assert s["identifiable"]
    # members at a bound: flagged
    s = ensemble_summary(np.array([[23.0], [23.01], [23.1]]), ["delta_deg"], {"delta_deg": (23.0, 33.0)}, 0.6)
    assert not s["delta_deg"]["identifiable"] and "bound" in s["delta_deg"]["identifiability_reason"]


def test_engine_pinn_end_to_end_at_a_tiny_budget(tmp_path):
    from avalanche_pinn.calibration.run import calibrate

    ov = ["case=c4", "reference.dx=0.04", "calibrate.engine=pinn", "calibrate.params=[delta_deg]",
          f"reference.cache_dir={tmp_path / 'cache'}", "calibrate.workers=1", "calibrate.pinn.seeds=[0,1]",
          "calibrate.pinn.warmup_steps=5",
          'calibrate.pinn.overrides=["trainer.epochs=20","data.n_collocation=128","model.width=8","model.depth=1"]']
    rep = calibrate(compose(ov, config_name="calibrate"), tmp_path / "out", log=lambda m: None)
    saved = json.loads((tmp_path / "out" / "calibration.json").read_text())
    d = saved["parameters"]["delta_deg"]
    assert saved["engine"] == "pinn" and rep["cost"]["pinn_runs"] == 2 and len(d["members"]) == 2
    assert d["interval_90"][0] <= d["estimate"] <= d["interval_90"][1] and d["truth"] == 28.0
    assert saved["misfit_at_estimate"]["synthetic_P1-P10"]["n_values"] == 10
    assert d["crb_width_90"] > 0 and rep["cost"]["solver_runs"] == 1 + 2  # the twin, then the bound at the estimate
    assert (tmp_path / "out" / "figures" / "pinn_angle_history.png").is_file()
    assert (tmp_path / "out" / "posterior_samples.csv").read_text().startswith("seed,delta_deg")


def test_data_bound_flags_an_angle_the_observations_cannot_see_however_well_the_members_agree(monkeypatch):
    from avalanche_pinn.calibration import forward
    from avalanche_pinn.calibration.forward import Run
    from avalanche_pinn.calibration.observations import points_block
    from avalanche_pinn.calibration.pinn_engine import data_bound
    from avalanche_pinn.calibration.spec import spec_from_config

    x, y = np.linspace(0.0, 1.0, 11), np.linspace(0.0, 1.0, 11)

    ramp = np.linspace(-1.0, 1.0, 11)[:, None] * np.ones((1, 11))

    def solve(case, ref, thetas, workers=2):  # depth 10 mm + 2 mm per degree of delta, +-0.01 mm per degree of phi
        h = lambda t: 0.01 + 2e-3 * (t["delta_deg"] - 28) + 1e-5 * ramp * (t["phi_deg"] - 24)  # noqa: E731
        return [Run(theta=t, h=h(t), x=x, y=y, t=1.0, wall_s=0.0, from_cache=False, hash="x") for t in thetas]

    monkeypatch.setattr(forward, "solve_batch", solve)
    spec = spec_from_config({"params": ["delta_deg", "phi_deg"], "bounds": {"delta_deg": [24, 32],
                                                                           "phi_deg": [20, 32]}})
    b = points_block(np.array([0.3, 0.5, 0.7]), np.array([0.5, 0.5, 0.5]), np.zeros(3), 1.0, x, y)
    members = np.array([[28.0, 20.8], [28.1, 20.81], [27.9, 20.79]])  # phi: members agree, near no bound
    summ = ensemble_summary(members, spec.params, spec.bounds, 0.6)
    assert summ["phi_deg"]["identifiable"]  # the ensemble alone would call it pinned
    assert data_bound(summ, spec, {}, {}, [b]) == 4
    # delta: 2 mm/deg at three points, 1 mm noise -> conditional sd 1/(2 sqrt 3) deg; phi 100x weaker -> flagged
    assert summ["delta_deg"]["crb_width_90_conditional"] == pytest.approx(2 * 1.6449 / (2 * np.sqrt(3)), rel=1e-3)
    assert not summ["phi_deg"]["identifiable"] and "Cramer-Rao" in summ["phi_deg"]["identifiability_reason"]
    assert summ["delta_deg"]["identifiable"] and summ["delta_deg"]["crb_width_90"] < 0.6 * 8
