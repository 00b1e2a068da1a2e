"""Tiny 2D runs on the CPU: every output of the contract exists, parses and is consistent."""
import json

import numpy as np
import pandas as pd
import pytest
import torch

from avalanche_pinn.config import ConfigError
from avalanche_pinn.pipeline import train
from conftest import compose

TINY_2D = ["data=paper2d", "loss=paper2d", "optim=paper2d", "trainer=cpu2d", "trainer.epochs=20", "trainer.lbfgs_steps=3",
           "data.n_collocation=256", "data.n_ic=256", "data.n_bc=64", "model.width=16", "model.depth=2",
           "trainer.val_every=10", "trainer.ckpt_every=10", "trainer.log_every=5", "trainer.progress_bar=false",
           "reference.dx=0.02", "reference.n_snapshots=5", "reference.progress=false"]
# the runs whose figures no assertion reads skip drawing them (most of a tiny run's time); the first test checks them,
# and the strip's run draws a strip's
NO_FIGURES = "evaluation.figures=false"


def test_tiny_c4_run_writes_every_output(tmp_path):
    train(compose(["case=c4", *TINY_2D]), tmp_path)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["status"] == "ok" and on_disk["epochs"] == 23
    for key in ("rmse_h_global_m", "iou_mean", "wetted_area_final_m2", "wetted_area_ref_final_m2",
                "area_excess_pct", "volume_ratio_final"):
        assert np.isfinite(on_disk[key]), key
    assert on_disk["wetted_area_ref_final_m2"] > 0.01
    # min / max over the snapshots of the time series' volume ratio
    ratios = pd.read_csv(tmp_path / "time_series.csv")["volume_ratio"]
    assert on_disk["volume_ratio_min"] == pytest.approx(ratios.min()) and on_disk["volume_ratio_max"] == pytest.approx(ratios.max())
    fields = np.load(tmp_path / "fields.npz")
    nt, nx, ny = len(fields["t"]), len(fields["x"]), len(fields["y"])
    assert (nx, ny) == (60, 40)
    for k in ("h", "u", "v"):
        assert fields[k].shape == (nt, nx, ny) and np.isfinite(fields[k]).all()
    assert (fields["h"] >= 0).all()  # softplus on h
    history = pd.read_csv(tmp_path / "loss_history.csv")
    assert {"loss_pde", "loss_ic", "loss_bc", "loss_data"} <= set(history.columns)
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert list(summary["case"]) == ["c4"] and "mean_iou_pct" in summary
    series = pd.read_csv(tmp_path / "time_series.csv")
    assert {"rmse_h_m", "iou", "volume_ratio", "h_max", "mean_speed", "centroid_x", "runout_x"} <= set(series.columns)
    for name in ("profiles", "contours", "footprint", "diagnostics", "error_vs_time", "loss_history"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 1000, name
    info = json.loads((tmp_path / "run_info.json").read_text())
    assert info["observations"]["n"] == 10 and "synthetic" in info["observations"]["origin"]


def test_strip_scene_has_no_data_term(tmp_path):
    overrides = [o for o in TINY_2D if not o.startswith("loss=")]
    train(compose(["case=pseudo2d_15", *overrides]), tmp_path)  # figures too: a strip's (no observations)
    columns = set(pd.read_csv(tmp_path / "loss_history.csv").columns)
    assert "loss_data" not in columns
    assert json.loads((tmp_path / "metrics.json").read_text())["volume_ratio_final"] > 0


def test_min_data_points_per_profile(tmp_path):
    metrics = train(compose(["case=c4", *TINY_2D, "data.obs_per_profile=3", "trainer.epochs=2", "trainer.lbfgs_steps=0",
                             "evaluation.figures=false"]), tmp_path)
    assert json.loads((tmp_path / "run_info.json").read_text())["observations"]["n"] == 6
    assert metrics["status"] == "ok"


def test_bad_observation_file_names_the_row(tmp_path):
    bad = tmp_path / "obs.csv"
    bad.write_text("x,y,t,h\n0.0,0.0,0.95,0.01\n0.1,0.0,0.95,-0.002\n")
    with pytest.raises(ConfigError, match=r"obs.csv.*row 2"):
        train(compose(["case=c4", *TINY_2D, f"data.observations={bad}"]), tmp_path / "run")
    assert not (tmp_path / "run" / "metrics.json").exists()


def test_envelope_collocation_lands_where_the_material_is(tmp_path):
    from avalanche_pinn.data.datamodule import PointsDataModule
    from avalanche_pinn.data.envelope import SpaceTimeEnvelope
    from avalanche_pinn.reference.api import load_or_compute
    from avalanche_pinn.scenes import build_scene

    cfg = compose(["case=c4", *TINY_2D])
    scene = build_scene(cfg.case)
    ref = load_or_compute(scene, cfg.reference)
    envelope = SpaceTimeEnvelope.from_reference(ref, scene.wet_threshold, 0.02)
    assert 0.0 < envelope.fraction() < 0.5  # most of space-time is dry
    dm = PointsDataModule(scene, 4000, 100, 10, seed=0, time_distribution="beta", envelope=envelope,
                          envelope_fraction=0.9, ic_focus_fraction=0.5)
    dm.setup("fit")
    inside = envelope.contains(dm.points.collocation).float().mean()
    assert inside > 0.9
    r2 = dm.points.ic[:, 0] ** 2 + dm.points.ic[:, 1] ** 2
    assert (r2 < scene.R0**2).float().mean() > 0.05  # ~10 % here vs 0.8 % for uniform IC points


def test_kinematic_envelope_needs_no_solution_yet_contains_the_reference_flow():
    import math
    from avalanche_pinn.data.envelope import SpaceTimeEnvelope
    from avalanche_pinn.reference.api import load_or_compute
    from avalanche_pinn.scenes import build_scene

    cfg = compose(["case=c4", *TINY_2D])
    scene = build_scene(cfg.case)
    envelope = SpaceTimeEnvelope.kinematic(scene, 0.0)
    ref = load_or_compute(scene, cfg.reference)
    X, Y = np.meshgrid(ref.x, ref.y, indexing="ij")
    for k, t in enumerate(ref.t):
        wet = ref.h[k] > scene.wet_threshold
        coords = torch.tensor(np.stack([X[wet], Y[wet], np.full(wet.sum(), t)], axis=1), dtype=torch.float32)
        assert bool(envelope.contains(coords).all()), f"reference material outside the bound at t={t:.3f} s"
    # at t = 0 the bound is the pile itself; far points are outside until the front can have reached them
    c0 = math.sqrt(scene.g_z * scene.H0)
    probe = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.3, 0.5]])
    assert envelope.contains(probe).tolist() == [True, False, 2 * c0 * 0.5 > 0.25]


def test_tiny_c4_run_with_the_cpu_preset_settings(tmp_path):
    overrides = ["experiment=c4_cpu", *[o for o in TINY_2D if not o.startswith(("data=", "loss=", "optim=", "trainer="))],
                 NO_FIGURES]
    metrics = train(compose(overrides), tmp_path)
    assert metrics["status"] == "ok"


def test_hard_ic_run_has_no_ic_term_and_keeps_the_pile_at_t0(tmp_path):
    train(compose(["case=c4", *TINY_2D, "model.hard_ic=true", "model.output_scaling=scene", NO_FIGURES]), tmp_path)
    columns = set(pd.read_csv(tmp_path / "loss_history.csv").columns)
    assert "loss_ic" not in columns
    fields = np.load(tmp_path / "fields.npz")
    assert fields["t"][0] == 0.0
    assert abs(fields["h"][0].max() - 0.215) < 1e-6


def test_holdout_loss_is_reported_and_reproduced_from_the_checkpoint(tmp_path):
    """metrics.json carries the final network's training objective on the fixed held-out points; rebuilding the run
    from its config and last.ckpt (pipeline.score_run) gives the same number, term by term."""
    from omegaconf import OmegaConf

    from avalanche_pinn.pipeline import score_run

    overrides = ["experiment=data_free", *[o for o in TINY_2D if not o.startswith(("data=", "loss=", "optim=", "trainer="))],
                 NO_FIGURES]
    cfg = compose(overrides)
    metrics = train(cfg, tmp_path)
    terms = {k: v for k, v in metrics.items() if k.startswith("holdout_loss_")}
    assert set(terms) == {"holdout_loss_pde", "holdout_loss_bc", "holdout_loss_volume"}  # no data, no IC term
    weights = {"pde": cfg.loss.w_pde, "bc": cfg.loss.w_bc, "volume": cfg.loss.w_volume}
    assert metrics["holdout_loss"] == pytest.approx(sum(weights[k[13:]] * v for k, v in terms.items()), rel=1e-12)
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / ".hydra" / "config.yaml")
    again = score_run(tmp_path)
    for key, value in again.items():
        assert value == pytest.approx(metrics[key], rel=1e-5), key


def test_tiny_data_free_run_with_residual_resampling(tmp_path):
    overrides = ["experiment=data_free", *[o for o in TINY_2D if not o.startswith(("data=", "loss=", "optim=", "trainer="))],
                 "trainer.lbfgs_steps=0", "data.resample_every=5", "data.residual_pool=2", NO_FIGURES]
    metrics = train(compose(overrides), tmp_path)
    assert metrics["status"] == "ok" and np.isfinite(metrics["iou_mean"])
