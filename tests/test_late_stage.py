"""The late stage (trainer.late_steps): PDE only in the late window, earlier times anchored to a frozen copy."""
import json

import pandas as pd
import pytest
import torch

from avalanche_pinn.config import ConfigError, validate
from avalanche_pinn.data.datamodule import PointsDataModule
from avalanche_pinn.pipeline import train
from avalanche_pinn.scenes import build_scene
from conftest import compose
from test_end_to_end_2d import TINY_2D

# data_free's ingredients at a tiny budget: 8 first-stage steps, then 6 late steps
LATE = ["experiment=data_free", *[o for o in TINY_2D if not o.startswith(("data=", "loss=", "optim=", "trainer="))],
        "trainer.epochs=8", "trainer.late_steps=6", "trainer.lbfgs_steps=0", "trainer.log_every=1", "trainer.val_every=7", "trainer.ckpt_every=4",
        "data.resample_every=3", "data.n_anchor=64", "optim.ema_decay=0"]


@pytest.mark.parametrize("override, message", [
    ("trainer.late_steps=-1", "trainer.late_steps=-1 must be >= 0"),
    ("loss.late_start=1.0", "loss.late_start=1.0 must be in (0, 1)"),
    ("optim.late_lr=0", "optim.late_lr=0 must be > 0"),
    ("data.n_anchor=2.5", "data.n_anchor=2.5 must be an integer"),
])
def test_bad_late_stage_values_are_refused(override, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        validate(compose(["case=c4", override]))


def _datamodule(scene, **kw):
    dm = PointsDataModule(scene, 500, 0, 0, seed=3, resample_every=10, time_distribution="log", **kw)
    dm.setup()
    return dm


def test_late_points_split_the_window_and_carry_the_frozen_outputs():
    scene = build_scene(compose(["case=c4"]).case)
    dm = _datamodule(scene)
    start = 0.3 * scene.t_max
    target = lambda c: torch.stack([c[:, 0] + 1.0, c[:, 1], c[:, 2] * 2.0], dim=1)  # any function of the points
    dm.envelope_fraction = 0.5
    inside = lambda c: c[:, 0] > 0.0  # "material" on the right half only
    dm.enter_late_stage(start, 200, inside, target)
    for _ in range(2):
        t = dm.points.collocation[:, 2]
        assert len(t) == 500 and t.min() >= start and t.max() <= scene.t_max
        assert (dm.points.collocation[:, 0] > 0).float().mean() > 0.7  # half inside + half of the uniform rest
        anchor = dm.points.anchor
        assert anchor.shape == (200, 3) and anchor[:, 2].max() <= start
        torch.testing.assert_close(dm.points.anchor_target, target(anchor))
        dm.resample()
    # the state round-trips; the held-out points still span the whole window (scored as in the first stage)
    other = _datamodule(scene)
    other.load_state_dict(dm.state_dict())
    assert other.late_start == start
    torch.testing.assert_close(other.points.anchor, dm.points.anchor)
    dm.envelope_fraction = 0.0  # (this test's datamodule has no envelope for the first-stage sampler)
    holdout = dm.sample_holdout(seed=11)
    assert holdout.collocation[:, 2].min() < start and holdout.anchor is None
    assert dm.late_start == start


def test_late_stage_starts_from_the_network_and_anchors_it(tmp_path):
    metrics = train(compose(LATE), tmp_path)
    assert metrics["status"] == "ok" and metrics["epochs"] == 14
    history = pd.read_csv(tmp_path / "loss_history.csv").set_index("step")
    assert history.loss_anchor.loc[:7].isna().all()  # no anchor term in the first stage
    assert history.loss_anchor.loc[8] == 0.0  # the frozen copy is the network at the stage's first step
    assert (history.loss_anchor.loc[9:] > 0).all()
    assert (history.lr.loc[8:] == 1e-4).all()  # optim.late_lr, not the decayed schedule
    assert "holdout_loss_anchor" not in metrics  # held-out scoring: the plain objective over the whole window


def test_a_run_continues_with_a_late_stage_and_resumes_inside_it(tmp_path):
    """A finished run without a late stage continued with one (ckpt_path=... trainer.late_steps=N), interrupted
    inside the late stage and resumed, ends where the uninterrupted continuation ends."""
    first = train(compose([o for o in LATE if not o.startswith("trainer.late_steps")]), tmp_path / "first")
    assert first["epochs"] == 8
    ckpt = tmp_path / "first" / "checkpoints" / "last.ckpt"
    whole = train(compose([*LATE, f"ckpt_path={ckpt}"]), tmp_path / "whole")
    assert whole["status"] == "ok" and whole["epochs"] == 14
    before = torch.load(ckpt, weights_only=False)["state_dict"]
    after = torch.load(tmp_path / "whole" / "checkpoints" / "last.ckpt", weights_only=False)["state_dict"]
    frozen = {k[len("teacher."):]: v for k, v in after.items() if k.startswith("teacher.")}
    assert frozen and after["teacher_ready"]
    for key, value in frozen.items():  # the frozen copy is the network the first run ended with
        torch.testing.assert_close(value, before["net." + key])
    part = train(compose([*LATE, f"ckpt_path={ckpt}", "trainer.late_steps=4"]), tmp_path / "part")  # stops at 12
    assert part["epochs"] == 12
    resumed = train(compose([*LATE, f"ckpt_path={tmp_path / 'part' / 'checkpoints' / 'last.ckpt'}"]), tmp_path / "resumed")
    assert resumed["epochs"] == 14
    for key in ("rmse_h_global_m", "iou_mean", "volume_ratio_min"):
        assert resumed[key] == pytest.approx(whole[key], rel=1e-5), key
    on_disk = json.loads((tmp_path / "resumed" / "metrics.json").read_text())
    assert on_disk["status"] == "ok"


def test_late_friction_law_is_used_in_the_late_stage_only_and_scoring_keeps_the_first(tmp_path):
    from omegaconf import OmegaConf

    from avalanche_pinn.pipeline import load_run

    with pytest.raises(ConfigError, match="physics.late_friction_law='viscous'"):
        validate(compose(["case=c4", "physics.late_friction_law=viscous"]))
    cfg = compose([*LATE, "physics.late_friction_law=projection"])
    metrics = train(cfg, tmp_path)
    assert metrics["status"] == "ok"
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(cfg, tmp_path / ".hydra" / "config.yaml")
    _, module, datamodule = load_run(tmp_path)
    assert module.first_stage_constants.friction_law == "regularized"
    assert module.late_constants.friction_law == "projection"
    points = datamodule.sample_holdout(seed=5)
    first = {k: float(v) for k, v in module.loss_terms(points).items()}
    module.constants = module.late_constants  # as in the late stage
    late = {k: float(v) for k, v in module.loss_terms(points).items()}
    scored = {k: float(v) for k, v in module.loss_terms(points, plain_mean=True).items()}
    assert late["pde"] != first["pde"]
    assert scored == pytest.approx(first, rel=1e-6) and module.constants is module.late_constants
