"""One training run, end to end: validate -> scene -> points + module -> Trainer.fit -> evaluate -> write outputs.

Outputs (in the run dir; see README "Output contract"): metrics.json, fields.npz, loss_history.csv, run_info.json,
figures/*.png, checkpoints/last.ckpt, tb/ (TensorBoard). Everything is written atomically; a failed run writes
status "failed" with the reason and never "ok".
"""
from __future__ import annotations

import logging
import signal
import threading
import time
import warnings
from pathlib import Path

import lightning as L
import numpy as np
import pandas as pd
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint, TQDMProgressBar
from lightning.pytorch.loggers import TensorBoardLogger
from lightning.pytorch.plugins.io import TorchCheckpointIO
from omegaconf import DictConfig, OmegaConf

from . import io
from .allocator import keep_freed_memory
from .config import ConfigError, validate
from .data.datamodule import PointsDataModule
from .evaluation import figures
from .data.envelope import SpaceTimeEnvelope
from .data.observations import build_observations
from .evaluation import evaluate2d, figures2d
from .evaluation.evaluate1d import Evaluator1D, Grid1D, error_metrics, predict_fields
from .evaluation.evaluate2d import Evaluator2D
from .reference.api import load_or_compute
from .models.flow_map import LabelRegion
from .models.pinn_module import NonFiniteLossError, PINNModule
from .provenance import provenance
from .scenes import build_scene

log = logging.getLogger(__name__)
# One Lightning step is one optimiser step here, so the post-step state is the one a checkpoint should hold.
warnings.filterwarnings("ignore", message="Using ModelCheckpoint with manual optimization")
warnings.filterwarnings("ignore", message=".*isinstance.treespec, LeafSpec.*")
warnings.filterwarnings("ignore", message=".*does not have many workers.*")


class AtomicCheckpointIO(TorchCheckpointIO):
    """Checkpoints written to a temp file and renamed: a kill mid-write never leaves a truncated last.ckpt."""

    def save_checkpoint(self, checkpoint, path, storage_options=None) -> None:
        io.atomic(path, lambda tmp: super(AtomicCheckpointIO, self).save_checkpoint(checkpoint, tmp, storage_options))


class SaveOnInterrupt(Callback):
    """Ctrl-C or an error mid-training leaves a resumable last.ckpt (the state after the last completed step).

    Ctrl-C is acted on only between steps: a KeyboardInterrupt raised mid-step (say after adam.step() but before the
    scheduler or the weight average moved) would checkpoint a state no uninterrupted run passes through, and the
    resumed run would drift from it. So the first Ctrl-C sets a flag and the step in progress finishes; a second one
    interrupts at once. Lightning's OnExceptionCheckpoint would save too, but it also turns every
    `fit(ckpt_path=None)` into a silent resume from an existing last.ckpt; here a run resumes only when asked."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.requested = False
        self._previous_handler = None

    def _request_stop(self, signum, frame) -> None:
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        log.warning("Ctrl-C: stopping after the current step (Ctrl-C again to stop at once)")

    def _restore_handler(self) -> None:
        if self._previous_handler is not None:
            signal.signal(signal.SIGINT, self._previous_handler)
            self._previous_handler = None

    def on_fit_start(self, trainer, pl_module) -> None:
        # signal handlers can only be set from the main thread; elsewhere Ctrl-C keeps Python's default
        if threading.current_thread() is threading.main_thread():
            self._previous_handler = signal.signal(signal.SIGINT, self._request_stop)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if self.requested:
            raise KeyboardInterrupt  # Lightning's handler: on_exception (saves below), then sys.exit(1)

    def on_fit_end(self, trainer, pl_module) -> None:
        self._restore_handler()

    def on_exception(self, trainer, pl_module, exception: BaseException) -> None:
        self._restore_handler()
        if trainer.global_step > 0:
            trainer.save_checkpoint(self.path)


def _failed(run_dir: Path, case: str, reason: str, **extra) -> dict:
    metrics = {"case": case, "status": "failed", "reason": reason, **extra}
    io.write_json(run_dir / "metrics.json", metrics)
    return metrics


def load_init_weights(module: PINNModule, path: str) -> None:
    """Initialise the network from another run's checkpoint; a shape mismatch is a ConfigError naming the tensors."""
    if not Path(path).is_file():
        raise ConfigError(f"init_from={path!r}: no such checkpoint file")
    state = torch.load(path, map_location="cpu", weights_only=False)["state_dict"]
    own = module.state_dict()
    mismatched = [f"{k}: checkpoint {tuple(state[k].shape)} vs model {tuple(v.shape)}"
                  for k, v in own.items() if k in state and state[k].shape != v.shape]
    missing = [k for k in own if k not in state]
    if mismatched or missing:
        detail = "; ".join(mismatched[:3] + [f"missing {k}" for k in missing[:3]])
        raise ConfigError(f"init_from={path!r} does not fit this scene/architecture: {detail}")
    module.load_state_dict(state)


def build_datamodule(cfg: DictConfig, scene, reference, observations, steps_per_epoch: int = 1000) -> PointsDataModule:
    """The run's point sampler, as configured (collocation region, time distribution, volume quadrature)."""
    outputs = getattr(scene, "outputs", ("h", "u", "v"))
    lagrangian = cfg.model.get("frame", "eulerian") == "lagrangian"  # labels only: no IC, BC or volume points
    datamodule = PointsDataModule(
        scene, int(cfg.data.n_collocation), int(cfg.data.n_ic), int(cfg.data.n_bc), seed=int(cfg.seed),
        resample_every=int(cfg.data.resample_every), time_distribution=str(cfg.data.time_distribution),
        log_time_scale=float(cfg.data.get("log_time_scale", 0.01)),
        beta_a=float(cfg.data.beta_a), beta_b=float(cfg.data.beta_b),
        steps_per_epoch=steps_per_epoch,
        n_ic_needed=float(cfg.loss.w_ic) > 0 and not cfg.model.get("hard_ic", False),  # hard IC: no IC points
        # the 1D BC constrains h only, so a scene without an h output has no BC term
        n_bc_needed=float(cfg.loss.w_bc) > 0 and "h" in outputs and not lagrangian, observations=observations,
    )
    if lagrangian:
        datamodule.labels = LabelRegion(scene, float(cfg.model.hard_ic_edge_width) if scene.kind == "pile2d" else 0.0,
                                        str(cfg.data.get("label_density", "area")))
        datamodule.label_time_groups = int(cfg.data.get("label_time_groups", 0))
    elif scene.dimension == 2 and cfg.data.collocation_region != "domain":
        margin = float(cfg.data.envelope_margin_m)
        datamodule.envelope = (SpaceTimeEnvelope.from_reference(reference, scene.wet_threshold, margin)
                               if cfg.data.collocation_region == "envelope" else SpaceTimeEnvelope.kinematic(scene, margin))
        datamodule.envelope_fraction = float(cfg.data.envelope_fraction)
        log.info("collocation envelope covers %.1f %% of space-time", 100 * datamodule.envelope.fraction())
    datamodule.ic_focus_fraction = float(cfg.data.ic_focus_fraction)
    datamodule.residual_pool = int(cfg.data.get("residual_pool", 0))
    datamodule.residual_k = float(cfg.data.get("residual_k", 1.0))
    datamodule.residual_c = float(cfg.data.get("residual_c", 1.0))
    if scene.dimension == 2 and float(cfg.loss.get("w_volume", 0.0)) > 0 and not lagrangian:
        datamodule.volume_times = int(cfg.data.volume_times)
        datamodule.volume_grid = tuple(int(n) for n in cfg.data.volume_grid)
    return datamodule


HOLDOUT_SEED = 2_147_483_647  # no training seed: every run of a configuration is scored on the same points
HOLDOUT_SETS = 4


def holdout_loss(module: PINNModule, datamodule: PointsDataModule, seed: int = HOLDOUT_SEED,
                 n_sets: int = HOLDOUT_SETS) -> dict[str, float]:
    """The training objective of the final network (every term it trains, with its weight; no reference) on
    `n_sets` point sets drawn with a fixed seed: the same points for every seed of a configuration, so restarts can
    be ranked by how well they satisfy the physics without looking at the answer (report.py's selected.csv). On the
    2D piles it is dominated by the first ~20 ms (the collapse), so it says little about the late deposit."""
    sums: dict[str, float] = {}
    device = next(module.parameters()).device  # Lightning moves the module back to the CPU when fit ends
    for k in range(n_sets):
        points = datamodule.sample_holdout(seed + k, device)
        with torch.enable_grad():  # the reverse derivative strategies differentiate the network
            # the plain mean of the PDE residual, whatever stage training stopped in
            terms = module.loss_terms(points, plain_mean=True)
        for name, value in terms.items():
            sums[name] = sums.get(name, 0.0) + float(value.detach()) / n_sets
    total = sum(module.weights[name] * value for name, value in sums.items())
    return {"holdout_loss": total, **{f"holdout_loss_{name}": value for name, value in sums.items()}}


def load_run(run_dir: str | Path) -> tuple[DictConfig, PINNModule, PointsDataModule]:
    """A finished run rebuilt from its .hydra/config.yaml and checkpoints/last.ckpt: its config, its module with the
    final weights, and its point sampler (for held-out points)."""
    run_dir = Path(run_dir)
    cfg = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
    scene = build_scene(cfg.case)
    reference = load_or_compute(scene, cfg.reference) if scene.dimension == 2 else None
    observations, _ = _observations(scene, cfg, reference)
    datamodule = build_datamodule(cfg, scene, reference, observations)
    module = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, int(cfg.trainer.epochs))
    module.load_state_dict(torch.load(run_dir / "checkpoints" / "last.ckpt", map_location="cpu",
                                      weights_only=False)["state_dict"])
    if scene.dimension == 2:
        module.volume_cell_area = datamodule.volume_cell_area
    module.label_time_groups = datamodule.label_time_groups
    return cfg, module, datamodule


def score_run(run_dir: str | Path) -> dict[str, float]:
    """holdout_loss of a finished run (for runs made before metrics.json carried it)."""
    _, module, datamodule = load_run(run_dir)
    return holdout_loss(module, datamodule)


def _observations(scene, cfg, reference):
    """The data-loss table (N, 4) for 2D scenes that use it, else None."""
    if scene.dimension == 1 or float(cfg.loss.w_data) <= 0:
        return None, {"origin": "none"}
    source = cfg.data.get("observations") or getattr(scene, "observations", None)
    try:
        table, info = build_observations(scene, reference, source, cfg.data.get("obs_per_profile"))
    except ValueError as err:  # a bad observations file: one line naming the file and row
        raise ConfigError(str(err)) from None
    return (table if len(table) else None), info


def train(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Run one training job; returns the metrics dict (also written to metrics.json)."""
    run_dir = Path(run_dir)
    started = time.perf_counter()
    validate(cfg)  # ConfigError before any work
    if cfg.trainer.get("keep_freed_memory", True):
        keep_freed_memory()
    try:
        scene = build_scene(cfg.case)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    ckpt_dir = run_dir / "checkpoints"
    ckpt_path = cfg.get("ckpt_path")
    if ckpt_path == "last":
        ckpt_path = str(ckpt_dir / "last.ckpt")
        if not Path(ckpt_path).is_file():
            raise ConfigError(f"ckpt_path=last: no {ckpt_path} (resume needs the original run dir: hydra.run.dir=...)")
    elif ckpt_path and not Path(ckpt_path).is_file():
        raise ConfigError(f"ckpt_path={ckpt_path!r}: no such checkpoint file")

    reference = None
    if scene.dimension == 2:  # the reference is loaded from its cache (computed once if missing)
        reference = load_or_compute(scene, cfg.reference, log=log.info)
    observations, obs_info = _observations(scene, cfg, reference)
    run_dir.mkdir(parents=True, exist_ok=True)
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)

    adam_steps = int(cfg.trainer.epochs)
    total_steps = adam_steps + int(cfg.trainer.lbfgs_steps)
    datamodule = build_datamodule(cfg, scene, reference, observations, steps_per_epoch=min(total_steps, 1000))
    evaluator = Evaluator1D(scene, int(cfg.evaluation.nx), int(cfg.evaluation.nt)) if scene.dimension == 1 else Evaluator2D(scene, reference)
    module = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, adam_steps, evaluator=evaluator)
    module.log_every = int(cfg.trainer.log_every)
    if cfg.get("init_from"):
        load_init_weights(module, str(cfg.init_from))

    checkpoint = ModelCheckpoint(dirpath=ckpt_dir, filename="step{step}", save_last=True, save_top_k=1,
                                 every_n_train_steps=int(cfg.trainer.ckpt_every), auto_insert_metric_name=False)
    logger = TensorBoardLogger(save_dir=str(run_dir), name="tb", version="", default_hp_metric=False)
    # Ctrl-C (or any exception) mid-training still leaves a resumable last.ckpt
    callbacks = [checkpoint, SaveOnInterrupt(ckpt_dir / "last.ckpt")]
    if cfg.trainer.progress_bar:
        callbacks.append(TQDMProgressBar(refresh_rate=max(1, int(cfg.trainer.log_every))))
    trainer = L.Trainer(
        max_steps=total_steps, max_epochs=-1, max_time=cfg.trainer.max_time,
        accelerator=str(cfg.trainer.accelerator), devices=cfg.trainer.devices, strategy=str(cfg.trainer.strategy),
        precision=cfg.trainer.precision,
        logger=logger, callbacks=callbacks, enable_progress_bar=bool(cfg.trainer.progress_bar),
        val_check_interval=min(int(cfg.trainer.val_every), total_steps), check_val_every_n_epoch=None,
        num_sanity_val_steps=0, log_every_n_steps=1, inference_mode=False, deterministic=True,
        enable_model_summary=False, default_root_dir=str(run_dir), plugins=[AtomicCheckpointIO()],
    )
    logger.log_hyperparams(OmegaConf.to_container(cfg, resolve=True))
    # Until it ends, the run folder says so: a killed run never leaves (or keeps) a metrics.json claiming success.
    io.write_json(run_dir / "metrics.json", {"case": scene.name, "status": "running"})
    train_started = time.perf_counter()
    status, reason = "ok", None
    try:
        trainer.fit(module, datamodule=datamodule, ckpt_path=ckpt_path)
    except NonFiniteLossError as err:
        status, reason = "failed", str(err)
    except (KeyboardInterrupt, SystemExit):  # Lightning turns Ctrl-C into sys.exit(1) after saving last.ckpt
        _failed(run_dir, scene.name, f"interrupted at step {trainer.global_step}: resume with ckpt_path=last "
                f"hydra.run.dir={run_dir}", epochs=int(trainer.global_step))
        raise
    train_time = time.perf_counter() - train_started
    if trainer.interrupted and status == "ok":
        status, reason = "failed", "interrupted (resume with ckpt_path=last and the same hydra.run.dir)"
    if status == "ok":
        trainer.save_checkpoint(ckpt_dir / "last.ckpt")

    history = pd.DataFrame(module.history)
    if len(history):
        io.write_csv(run_dir / "loss_history.csv", history)
    if module.val_history:
        io.write_csv(run_dir / "validation_history.csv", pd.DataFrame(module.val_history))
    io.write_json(run_dir / "run_info.json", {**provenance(), "observations": obs_info})
    steps_done = int(trainer.global_step)
    if status != "ok":
        return _failed(run_dir, scene.name, reason, epochs=steps_done, train_time_s=round(train_time, 3))

    scores = holdout_loss(module, datamodule)
    if scene.dimension == 1:
        metrics = evaluate_1d(module, scene, cfg, run_dir, history, logger)
    else:
        metrics = evaluate_2d(module, scene, reference, observations, cfg, run_dir, history, logger)
    metrics = {"case": scene.name, "status": "ok", "wall_time_s": round(time.perf_counter() - started, 3),
               "train_time_s": round(train_time, 3), "epochs": steps_done,
               "stopped_by_max_time": steps_done < total_steps, **metrics, **scores,
               "n_parameters": module.net.n_parameters(), "derivatives": module.strategy,
               "device": str(module.device)}
    if scene.dimension == 1:
        metrics["friction_direction"] = scene.friction_direction
    io.write_json(run_dir / "metrics.json", metrics)
    return metrics


def against_reference_1d(net, scene, cfg) -> dict:
    """rmse_h_ref_mean and rmse_u_ref_wet_mean: the network against the finite-volume reference (1D)."""
    ref = load_or_compute(scene, cfg.reference, log=log.info)
    fields = predict_fields(net, scene, Grid1D(ref.x, ref.t), exact=(ref.h, ref.u))
    scalars, _ = error_metrics(fields, net.outputs)
    return {"rmse_h_ref_mean": scalars["rmse_h_mean"], "rmse_u_ref_wet_mean": scalars["rmse_u_wet_mean"]}


def evaluate_1d(module: PINNModule, scene, cfg, run_dir: Path, history: pd.DataFrame, logger) -> dict:
    net = module.net.eval()
    grid = Grid1D.for_scene(scene, int(cfg.evaluation.nx), int(cfg.evaluation.nt))
    fields = predict_fields(net, scene, grid)
    scalars, series = error_metrics(fields, net.outputs)
    if scene.friction_direction == "local" and scene.coupling == "coupled":
        # with s = sgn(u) the similarity solution is not a solution of the PDE: also compare with the FV reference,
        # which solves these equations, on its own grid and snapshot times
        scalars.update(against_reference_1d(net, scene, cfg))
    io.write_npz(run_dir / "fields.npz", x=grid.x, t=grid.t, **{k: fields[k] for k in ("h", "u", "h_exact", "u_exact")})
    io.write_csv(run_dir / "rmse_vs_time.csv", pd.DataFrame({"t": grid.t, **series}))
    if cfg.evaluation.figures:
        fig_dir = run_dir / "figures"
        for field in net.outputs:
            fig = figures.profiles_1d(fields, grid.x, grid.t, cfg.evaluation.profile_times, field,
                                      f"{scene.name}: {field} (PINN vs exact)")
            io.save_figure(fig_dir / f"profiles_{field}.png", fig)
            logger.experiment.add_figure(f"profiles/{field}", fig, global_step=module.global_step)
            figures.close(fig)
        fig = figures.rmse_vs_time(grid.t, series)
        io.save_figure(fig_dir / "rmse_vs_time.png", fig)
        figures.close(fig)
        if len(history):
            fig = figures.loss_history(history)
            io.save_figure(fig_dir / "loss_history.png", fig)
            figures.close(fig)
        weights = np.concatenate([l.weight.detach().cpu().numpy().ravel() for l in net.layers])
        scalars["final_weight_std"] = float(weights.std())
        fig = figures.weight_histogram(weights)
        io.save_figure(fig_dir / "weight_histogram.png", fig)
        figures.close(fig)
    for k, v in scalars.items():
        logger.experiment.add_scalar(f"final/{k}", v, module.global_step)
    logger.experiment.flush()
    return scalars


def evaluate_2d(module: PINNModule, scene, reference, observations, cfg, run_dir: Path, history, logger) -> dict:
    """Metrics and figures of a 2D run against the reference (on its grid and snapshot times)."""
    net = module.net.eval()
    pred = evaluate2d.predict_on_grid(net, reference.x, reference.y, reference.t)
    scalars, series = evaluate2d.compare(pred, reference, scene)
    if module.val_history:  # Appendix B's strip figure: V(t_max)/V0 averaged over the last 10,000 epochs
        recent = [r["volume_ratio_final"] for r in module.val_history if r["step"] >= module.global_step - 10000]
        scalars["volume_ratio_last_10000_epochs_mean"] = float(np.mean(recent))
    io.write_npz(run_dir / "fields.npz", x=reference.x, y=reference.y, t=reference.t, **pred)
    io.write_csv(run_dir / "time_series.csv", pd.DataFrame(series))
    if hasattr(net, "residual_moments_over_time"):  # the Lagrangian frame: the residual integrated over the mass
        moments = evaluate2d.residual_moments_on_reference(net, reference, module.constants)
        io.write_csv(run_dir / "residual_moments.csv", pd.DataFrame(moments))
        scalars["residual_moment_rms_g"] = evaluate2d.residual_moment_rms(moments)
    row = {"case": scene.name, "global_rmse_m": scalars["rmse_h_global_m"], "mean_iou_pct": 100 * scalars["iou_mean"],
           "area_pinn_final_m2": scalars["wetted_area_final_m2"], "area_ref_final_m2": scalars["wetted_area_ref_final_m2"],
           "area_excess_pct": scalars["area_excess_pct"], "volume_ratio_final": scalars["volume_ratio_final"]}
    io.write_csv(run_dir / "summary.csv", pd.DataFrame([row]))
    if cfg.evaluation.figures:
        for name, fig in figures2d.all_figures(scene, reference, pred, series, observations, history):
            io.save_figure(run_dir / "figures" / f"{name}.png", fig)
            if name in ("profiles", "contours"):
                logger.experiment.add_figure(f"figures/{name}", fig, global_step=module.global_step)
            figures.close(fig)
    for k, v in scalars.items():
        logger.experiment.add_scalar(f"final/{k}", v, module.global_step)
    logger.experiment.flush()
    return scalars
