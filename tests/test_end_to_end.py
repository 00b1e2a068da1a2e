"""Tiny training runs: the loss falls, every output exists and parses, max_time and resume behave."""
import json

import numpy as np
import pandas as pd
import pytest
import torch

from avalanche_pinn.config import ConfigError
from avalanche_pinn.pipeline import train
from conftest import compose

# the runs whose figures no assertion reads skip drawing them (most of a tiny run's time); the shared tiny runs
# (conftest.tiny_1d_run) draw them, and test_tiny_run_writes_every_output checks them
NO_FIGURES = "evaluation.figures=false"


@pytest.mark.parametrize("case", ["sh1d_coupled", "sh1d_decoupled_h", "sh1d_decoupled_u"])
def test_tiny_run_writes_every_output(case, tiny_1d_run):
    tmp_path, metrics = tiny_1d_run(case)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk == json.loads(json.dumps(metrics))
    assert on_disk["status"] == "ok" and on_disk["case"] == case and on_disk["epochs"] == 60
    for key in ("wall_time_s", "train_time_s"):
        assert on_disk[key] > 0
    if case != "sh1d_decoupled_u":
        assert np.isfinite(on_disk["rmse_h_mean"])
    if case != "sh1d_decoupled_h":
        assert np.isfinite(on_disk["rmse_u_mean"]) and np.isfinite(on_disk["rmse_u_wet_mean"])
    fields = np.load(tmp_path / "fields.npz")
    assert fields["x"].shape == (101,) and fields["t"].shape == (21,)
    for k in ("h", "u", "h_exact", "u_exact"):
        assert fields[k].shape == (21, 101) and np.isfinite(fields[k]).all()
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert history["loss"].iloc[-1] < history["loss"].iloc[0]
    for name in ("rmse_vs_time.png", "loss_history.png", "weight_histogram.png"):
        assert (tmp_path / "figures" / name).stat().st_size > 1000
    assert (tmp_path / "checkpoints" / "last.ckpt").is_file()
    assert json.loads((tmp_path / "run_info.json").read_text())["packages"]["torch"]


def test_only_the_terms_a_scene_needs_are_built(tiny_1d_run):
    tmp_path, _ = tiny_1d_run("sh1d_decoupled_u")
    columns = set(pd.read_csv(tmp_path / "loss_history.csv").columns)
    assert {"loss_pde", "loss_ic"} <= columns and "loss_bc" not in columns and "loss_data" not in columns


def test_max_time_stops_cleanly_and_still_writes_outputs(tmp_path, tiny_overrides):
    cfg = compose(["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "trainer.epochs=100000",
                   "trainer.max_time=00:00:00:01"])
    metrics = train(cfg, tmp_path)
    assert metrics["status"] == "ok" and metrics["stopped_by_max_time"]
    assert 0 < metrics["epochs"] < 100000
    assert (tmp_path / "fields.npz").is_file()


def test_adam_then_lbfgs_switches_and_keeps_improving(tmp_path, tiny_overrides):
    cfg = compose(["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "trainer.epochs=40", "trainer.lbfgs_steps=30"])
    metrics = train(cfg, tmp_path)
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert metrics["epochs"] == 70
    assert set(history["stage"]) == {"adam", "lbfgs"}
    adam_end = history.loc[history.stage == "adam", "loss"].iloc[-1]
    assert history.loc[history.stage == "lbfgs", "loss"].iloc[-1] < adam_end
    state = torch.load(tmp_path / "checkpoints" / "last.ckpt", weights_only=False)
    assert len(state["optimizer_states"]) == 2 and state["optimizer_states"][1]["state"]


def test_resume_continues_the_step_count_and_matches_an_uninterrupted_run(tmp_path, tiny_overrides):
    base = ["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "data.resample_every=20", "trainer.lbfgs_steps=20"]
    full = train(compose(base), tmp_path / "full")
    # Train 30 steps into a run dir, then resume it to the full budget from its checkpoint.
    part_dir = tmp_path / "part"
    train(compose([*base, "trainer.epochs=30", "trainer.lbfgs_steps=0"]), part_dir)
    resumed = train(compose([*base, "ckpt_path=last"]), part_dir)
    assert resumed["epochs"] == full["epochs"] == 80
    for key in ("rmse_h_mean", "rmse_u_mean"):
        assert resumed[key] == pytest.approx(full[key], rel=1e-6, abs=1e-9)


def test_init_from_checkpoint_of_another_architecture_names_the_shapes(tmp_path, tiny_overrides, tiny_1d_run):
    first_dir, _ = tiny_1d_run("sh1d_coupled")  # width 16
    cfg = compose(["case=sh1d_coupled", *tiny_overrides, "model.width=8", f"init_from={first_dir / 'checkpoints' / 'last.ckpt'}"])
    with pytest.raises(ConfigError, match=r"does not fit.*checkpoint \(16, 2\) vs model \(8, 2\)"):
        train(cfg, tmp_path / "b")


def test_init_from_same_architecture_starts_from_those_weights(tmp_path, tiny_overrides, tiny_1d_run):
    first_dir, first = tiny_1d_run("sh1d_coupled")
    ckpt = first_dir / "checkpoints" / "last.ckpt"
    second = train(compose(["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "trainer.epochs=1", f"init_from={ckpt}"]),
                   tmp_path / "b")
    assert second["rmse_h_mean"] == pytest.approx(first["rmse_h_mean"], rel=0.2)


def test_local_friction_run_is_also_judged_against_the_reference(tmp_path, tiny_overrides):
    metrics = train(compose(["case=sh1d_coupled", "case.friction_direction=local", "reference.dx_1d=0.05",
                             "reference.progress=false", *tiny_overrides, NO_FIGURES]), tmp_path)
    assert np.isfinite(metrics["rmse_h_ref_mean"]) and np.isfinite(metrics["rmse_u_ref_wet_mean"])
    assert metrics["friction_direction"] == "local"


def test_lbfgs_resampling_draws_new_points_and_restarts_its_history(tmp_path, tiny_overrides):
    from avalanche_pinn.data.datamodule import PointsDataModule
    from avalanche_pinn.models.pinn_module import PINNModule

    seen = {}
    original = PointsDataModule.resample

    def spy(self):
        seen.setdefault("before", self.points.collocation.clone())
        original(self)
        seen["after"] = self.points.collocation.clone()
        seen["count"] = seen.get("count", 0) + 1

    cfg = compose(["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "trainer.epochs=20", "trainer.lbfgs_steps=25",
                   "optim.lbfgs_resample_every=10"])
    import unittest.mock as mock
    with mock.patch.object(PointsDataModule, "resample", spy):
        metrics = train(cfg, tmp_path)
    assert metrics["status"] == "ok"
    assert seen["count"] == 2  # at L-BFGS steps 10 and 20
    assert not torch.equal(seen["before"], seen["after"])
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert history.loc[history.stage == "lbfgs", "loss"].notna().all()


@pytest.mark.slow  # torch.compile's compilation alone takes ~1 min on 2 cores (58 s, session 15): `make test-slow`
def test_compiled_pde_loss_matches_the_eager_one(tiny_overrides):
    from avalanche_pinn.models.pinn_module import PINNModule
    from avalanche_pinn.scenes import build_scene

    # with the hard IC, as experiment=sh1d_fast runs it
    cfg = compose(["case=sh1d_coupled", *tiny_overrides, "physics.derivatives=forward", "physics.compile=true",
                   "model.width=8", "model.depth=2", "model.hard_ic=true", "model.hard_ic_time=0.2"])
    scene = build_scene(cfg.case)
    module = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, 1)
    coords = torch.rand(64, 2) * torch.tensor([18.0, 4.0]) + torch.tensor([-8.0, 0.0])
    compiled = module._pde_loss(coords)
    eager = module._pde_pointwise(coords).mean()
    torch.testing.assert_close(compiled, eager, rtol=1e-5, atol=1e-7)
    (g_compiled,) = torch.autograd.grad(compiled, module.net.layers[0].weight)
    (g_eager,) = torch.autograd.grad(eager, module.net.layers[0].weight)
    torch.testing.assert_close(g_compiled, g_eager, rtol=1e-4, atol=1e-6)


def test_compile_with_a_reverse_strategy_is_refused(tmp_path, tiny_overrides):
    with pytest.raises(ConfigError, match="physics.compile=true needs physics.derivatives=forward"):
        train(compose(["case=sh1d_coupled", *tiny_overrides, "physics.derivatives=per_flux", "physics.compile=true"]),
              tmp_path)


def test_exponential_schedule_ends_the_adam_stage_at_the_final_factor(tmp_path, tiny_overrides):
    cfg = compose(["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "trainer.epochs=20", "optim.scheduler=exponential",
                   "optim.final_lr_factor=0.01", "trainer.log_every=1"])
    train(cfg, tmp_path)
    history = pd.read_csv(tmp_path / "loss_history.csv")
    lr0 = float(cfg.optim.lr)
    assert history.lr.iloc[0] == pytest.approx(lr0 * 0.01 ** (1 / 20))  # logged after the first step
    assert history.lr.iloc[-1] == pytest.approx(lr0 * 0.01, rel=1e-6)


def test_weight_average_is_adopted_at_the_end_of_adam(tmp_path, tiny_overrides):
    base = ["case=sh1d_coupled", *tiny_overrides, NO_FIGURES, "data.resample_every=20", "optim.ema_decay=0.9"]
    full = train(compose(base), tmp_path / "full")
    state = torch.load(tmp_path / "full" / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    averaged = {k[len("ema.module."):]: v for k, v in state.items() if k.startswith("ema.module.")}
    raw = {k[len("net."):]: v for k, v in state.items() if k.startswith("net.")}
    assert averaged and set(averaged) == set(raw)
    for name, value in raw.items():  # the network is the average at the end of the Adam stage
        torch.testing.assert_close(value, averaged[name])
    plain = train(compose(base[:-1]), tmp_path / "plain")
    assert full["rmse_h_mean"] != plain["rmse_h_mean"]  # the average is what is scored
