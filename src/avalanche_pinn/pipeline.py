"""One training run, end to end: validate -> scene -> points + module -> Trainer.fit -> evaluate -> write outputs.

Outputs (in the run dir; see README "Output contract"): metrics.json, fields.npz, loss_history.csv, run_info.json,
figures/*.png, checkpoints/last.ckpt, tb/ (TensorBoard), .run.lock (held for the life of the run) and, after an
unexpected error, traceback.txt. Everything is written atomically, 0644 under umask 022; a failed run writes status
"failed" with the reason and never "ok".
"""
from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

import lightning as L
import numpy as np
import pandas as pd
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint, ProgressBar
from lightning.pytorch.loggers import TensorBoardLogger
from lightning.pytorch.plugins.io import TorchCheckpointIO
from omegaconf import DictConfig, OmegaConf

from . import io
from .io import RunError, RunFolderError, RunLock, check_run_folder  # noqa: F401  (entry points catch these)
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
from .models.formulations import build_formulation
from .models.pinn_module import NonFiniteLossError, PINNModule
from .provenance import provenance
from .scenes import build_scene
from .scenes.paper_bars import headline
from .validation import check_config_values

log = logging.getLogger(__name__)
# One Lightning step is one optimiser step here, so the post-step state is the one a checkpoint should hold.
warnings.filterwarnings("ignore", message="Using ModelCheckpoint with manual optimization")
warnings.filterwarnings("ignore", message=".*isinstance.treespec, LeafSpec.*")
warnings.filterwarnings("ignore", message=".*does not have many workers.*")
# torch.load's notice about weights_only: the checkpoints read here are the run's own (or named by the user)
warnings.filterwarnings("ignore", message=".*weights_only.*")
warnings.filterwarnings("ignore", category=FutureWarning, module="lightning.*")


class _DropNoise(logging.Filter):
    """Lightning's advertisement for its cloud logger and its notice that torch.load's weights_only defaults to
    False (the checkpoints read are the run's own) are not the user's concern."""

    NOISE = ("litlogger", "weights_only")

    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        return not any(word in message for word in self.NOISE)


def quiet_lightning() -> None:
    """Each Lightning log line once: Lightning gives its loggers their own stderr handler, and under Hydra the root
    logger prints them again (stdout and train.log); keep the root's, drop Lightning's, and the litlogger tip."""
    root_has_handlers = bool(logging.getLogger().handlers)
    for name in ("lightning.pytorch", "lightning.fabric", "lightning", "pytorch_lightning"):
        logger = logging.getLogger(name)
        if root_has_handlers:
            for handler in list(logger.handlers):
                logger.removeHandler(handler)
            logger.propagate = True
        if not any(isinstance(f, _DropNoise) for f in logger.filters):
            logger.addFilter(_DropNoise())
    for name in ("lightning.pytorch.utilities.rank_zero", "lightning.fabric.utilities.rank_zero"):
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropNoise) for f in logger.filters):
            logger.addFilter(_DropNoise())
    # a logger's filter does not see records its children propagate: filter where they are printed too
    for handler in logging.getLogger().handlers:
        if not any(isinstance(f, _DropNoise) for f in handler.filters):
            handler.addFilter(_DropNoise())


class StepProgressBar(ProgressBar):
    """One bar over the optimiser steps of the whole run (Lightning's counts its internal "epochs"), named by the
    stage it is in (Adam, then L-BFGS) and showing the latest validation error."""

    def __init__(self, adam_steps: int, total_steps: int, refresh_every: int, metric: str) -> None:
        super().__init__()
        self.adam_steps, self.total_steps = adam_steps, total_steps
        self.refresh_every = max(1, refresh_every)
        self.metric = metric
        self._enabled = True
        self.bar = None

    def disable(self) -> None:
        self._enabled = False

    def enable(self) -> None:
        self._enabled = True

    def _stage(self, step: int) -> str:
        """The stage of the steps from `step` on (the last one's, once an Adam-only run is done)."""
        return "Adam" if step < self.adam_steps or self.total_steps == self.adam_steps else "L-BFGS"

    def on_train_start(self, trainer, pl_module) -> None:
        if not self._enabled or not trainer.is_global_zero:
            return
        from tqdm import tqdm

        self.bar = tqdm(total=self.total_steps, initial=trainer.global_step, unit="step", file=sys.stderr,
                        dynamic_ncols=True, desc=self._stage(trainer.global_step), leave=True)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        step = trainer.global_step
        if self.bar is not None and (step % self.refresh_every == 0 or step >= self.total_steps):
            self.bar.n = step
            self.bar.set_description(self._stage(step), refresh=False)
            loss = trainer.callback_metrics.get("loss")
            postfix = {} if loss is None else {"loss": f"{float(loss):.2e}"}
            history = getattr(pl_module, "val_history", None)
            if history and self.metric in history[-1]:
                postfix[self.metric] = f"{float(history[-1][self.metric]):.3g}"
            self.bar.set_postfix(postfix, refresh=False)
            self.bar.refresh()

    def _close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def on_train_end(self, trainer, pl_module) -> None:
        self._close()

    def on_exception(self, trainer, pl_module, exception) -> None:
        self._close()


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

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        # before the next step rather than at the end of the last one: every callback has then finished with the
        # last step (the weight average has moved, the periodic checkpoint is written), whatever their order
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
    formulation = build_formulation(scene, cfg.model, cfg.physics, cfg.loss)
    labels = formulation.label_region()  # the flow map: labels only, no IC, BC or volume points
    lagrangian = labels is not None
    datamodule = PointsDataModule(
        scene, int(cfg.data.n_collocation), int(cfg.data.n_ic), int(cfg.data.n_bc), seed=int(cfg.seed),
        resample_every=int(cfg.data.resample_every), time_distribution=str(cfg.data.time_distribution),
        log_time_scale=float(cfg.data.log_time_scale),
        beta_a=float(cfg.data.beta_a), beta_b=float(cfg.data.beta_b),
        steps_per_epoch=steps_per_epoch,
        n_ic_needed=float(cfg.loss.w_ic) > 0 and not formulation.hard_ic,  # hard IC: no IC points
        # the 1D BC constrains h only, so a scene without an h output has no BC term
        n_bc_needed=float(cfg.loss.w_bc) > 0 and "h" in outputs and not lagrangian, observations=observations,
    )
    if lagrangian:
        datamodule.labels = labels
    elif scene.dimension == 2 and cfg.data.collocation_region != "domain":
        margin = float(cfg.data.envelope_margin_m)
        datamodule.envelope = (SpaceTimeEnvelope.from_reference(reference, scene.wet_threshold, margin)
                               if cfg.data.collocation_region == "envelope" else SpaceTimeEnvelope.kinematic(scene, margin))
        datamodule.envelope_fraction = float(cfg.data.envelope_fraction)
        log.info("collocation envelope covers %.1f %% of space-time", 100 * datamodule.envelope.fraction())
    datamodule.ic_focus_fraction = float(cfg.data.ic_focus_fraction)
    datamodule.residual_pool = int(cfg.data.residual_pool)
    datamodule.residual_k = float(cfg.data.residual_k)
    datamodule.residual_c = float(cfg.data.residual_c)
    if scene.dimension == 2 and float(cfg.loss.w_volume) > 0 and not lagrangian:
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
            terms = module.loss_terms(points)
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
    return cfg, module, datamodule


def score_run(run_dir: str | Path) -> dict[str, float]:
    """holdout_loss of a finished run (for runs made before metrics.json carried it)."""
    _, module, datamodule = load_run(run_dir)
    return holdout_loss(module, datamodule)


def _observations(scene, cfg, reference):
    """The data-loss table (N, 4) for 2D scenes that use it, else None (with a warning naming a file given for
    nothing: a 1D scene or loss.w_data=0 never reads it)."""
    if scene.dimension == 1 or float(cfg.loss.w_data) <= 0:
        for key in ("data.observations", "case.observations"):
            path = OmegaConf.select(cfg, key, default=None)
            if path:
                why = "a 1D scene has no data loss" if scene.dimension == 1 else "loss.w_data=0"
                log.warning("%s=%s is not used by this run (%s)", key, path, why)
        return None, {"origin": "none"}
    source = cfg.data.observations or getattr(scene, "observations", None)
    try:
        table, info = build_observations(scene, reference, source, cfg.data.obs_per_profile)
    except ValueError as err:  # a bad observations file: one line naming the file and row
        raise ConfigError(str(err)) from None
    return (table if len(table) else None), info


def read_checkpoint(path: str) -> None:
    """Read the checkpoint to resume from before the run says it is running: a truncated or corrupt file is a
    one-line failure, not a traceback from inside Trainer.fit."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
        if not isinstance(state, dict) or "state_dict" not in state:
            raise ValueError("no state_dict in it")
    except Exception as err:  # noqa: BLE001 -- pickle, zip and torch errors alike
        raise RunError(f"cannot resume from {path}: the checkpoint is unreadable "
                       f"({type(err).__name__}: {_one_line(err)})") from None


def _one_line(err: BaseException) -> str:
    text = " ".join(str(err).split())
    return text[:300] if text else type(err).__name__


def train(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Run one training job; returns the metrics dict (also written to metrics.json).

    Before anything is written: the config's values (validation.check_config_values, config.validate), the scene,
    the checkpoint path and the run folder (RunFolderError: another run's results, or a run holding its lock). Then,
    for the life of the run, the folder's lock; any exception from there on leaves metrics.json `failed` with the
    reason (RunError: the traceback in traceback.txt) -- never `running` for good."""
    run_dir = Path(run_dir)
    started = time.perf_counter()
    check_config_values(cfg)  # strings, NaN / inf, seed range, memory estimates: ConfigError naming the key
    validate(cfg)  # ConfigError before any work
    try:
        scene = build_scene(cfg.case)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    ckpt_dir = run_dir / "checkpoints"
    ckpt_path = cfg.ckpt_path
    if ckpt_path == "last":
        ckpt_path = str(ckpt_dir / "last.ckpt")
        if not Path(ckpt_path).is_file():
            raise ConfigError(f"ckpt_path=last: no {ckpt_path} (resume needs the original run dir: hydra.run.dir=...)")
    elif ckpt_path and not Path(ckpt_path).is_file():
        raise ConfigError(f"ckpt_path={ckpt_path!r}: no such checkpoint file")
    with RunLock(run_dir):
        check_run_folder(run_dir, resuming=bool(ckpt_path), overwrite=bool(cfg.overwrite))
        try:
            return _train_locked(cfg, run_dir, scene, ckpt_dir, ckpt_path, started)
        except (ConfigError, KeyboardInterrupt, SystemExit):
            raise
        except RunError as err:
            _failed(run_dir, scene.name, str(err))
            raise
        except Exception as err:  # noqa: BLE001 -- whatever broke, the folder must not claim to be running
            import traceback

            io.write_text(run_dir / "traceback.txt", traceback.format_exc())
            reason = f"{type(err).__name__}: {_one_line(err)}"
            _failed(run_dir, scene.name, reason)
            raise RunError(f"{reason} (traceback in {run_dir / 'traceback.txt'})") from err


def _train_locked(cfg: DictConfig, run_dir: Path, scene, ckpt_dir: Path, ckpt_path: str | None,
                  started: float) -> dict:
    if cfg.trainer.keep_freed_memory:
        keep_freed_memory()
    reference = None
    if scene.dimension == 2:  # the reference is loaded from its cache (computed once if missing)
        try:
            reference = load_or_compute(scene, cfg.reference, log=log.info)
        except ValueError as err:  # a grid beyond the machine's memory, unusable solver settings
            raise ConfigError(str(err)) from None
    observations, obs_info = _observations(scene, cfg, reference)
    if ckpt_path:
        read_checkpoint(ckpt_path)
    quiet_lightning()
    L.seed_everything(int(cfg.seed), workers=True, verbose=False)

    adam_steps = int(cfg.trainer.epochs)
    total_steps = adam_steps + int(cfg.trainer.lbfgs_steps)
    datamodule = build_datamodule(cfg, scene, reference, observations, steps_per_epoch=min(total_steps, 1000))
    module = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, adam_steps)
    module.evaluator = (Evaluator1D(scene, int(cfg.evaluation.nx), int(cfg.evaluation.nt)) if scene.dimension == 1
                        else Evaluator2D(scene, reference, module.formulation.fields_on_grid))
    module.log_every = int(cfg.trainer.log_every)
    if cfg.init_from:
        load_init_weights(module, str(cfg.init_from))

    checkpoint = ModelCheckpoint(dirpath=ckpt_dir, filename="step{step}", save_last=True, save_top_k=1,
                                 every_n_train_steps=int(cfg.trainer.ckpt_every), auto_insert_metric_name=False)
    logger = TensorBoardLogger(save_dir=str(run_dir), name="tb", version="", default_hp_metric=False)
    # Ctrl-C (or any exception) mid-training still leaves a resumable last.ckpt
    callbacks = [checkpoint, SaveOnInterrupt(ckpt_dir / "last.ckpt")]
    if cfg.trainer.progress_bar:
        callbacks.append(StepProgressBar(adam_steps, total_steps, int(cfg.trainer.log_every),
                                         "rmse_h_mean" if scene.dimension == 1 else "iou_mean"))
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
    # Written only now, after the checkpoint to resume from was read.
    io.write_json(run_dir / "metrics.json", {"case": scene.name, "status": "running"})
    if bool(cfg.physics.compile):
        log.info("compiling the residual graph (physics.compile=true), ~20-120 s before the first step")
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


def summary_lines(run_dir: str | Path, metrics: dict, dimension: int | None = None) -> list[str]:
    """What a finished run prints last (3-6 lines): its folder, the headline metrics beside the paper's bar, the
    figures folder and the TensorBoard command."""
    run_dir = Path(run_dir)
    if dimension is None:
        dimension = 1 if "rmse_h_mean" in metrics else 2
    steps = metrics.get("epochs")
    took = metrics.get("train_time_s")
    budget = f" after {steps} steps, {took:.0f} s of training" if isinstance(took, (int, float)) and steps else ""
    lines = [f"run folder: {run_dir}",
             f"  {metrics.get('case')}: {headline(str(metrics.get('case')), metrics, dimension)}{budget}"]
    figures_dir = run_dir / "figures"
    if figures_dir.is_dir():
        lines.append(f"  figures: {figures_dir}/")
    if (run_dir / "tb").is_dir():
        lines.append(f"  TensorBoard: tensorboard --logdir {run_dir / 'tb'}")
    return lines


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
    pred = module.formulation.fields_on_grid(net, reference.x, reference.y, reference.t)
    scalars, series = evaluate2d.compare(pred, reference, scene)
    if module.val_history:  # Appendix B's strip figure: V(t_max)/V0 averaged over the last 10,000 epochs
        window = min(10000, int(module.global_step))  # the key names the window the run actually had
        recent = [r["volume_ratio_final"] for r in module.val_history if r["step"] >= module.global_step - window]
        scalars[f"volume_ratio_last_{window}_steps_mean"] = float(np.mean(recent))
    io.write_npz(run_dir / "fields.npz", x=reference.x, y=reference.y, t=reference.t, **pred)
    io.write_csv(run_dir / "time_series.csv", pd.DataFrame(series))
    moments = module.formulation.residual_moments(net, reference.x, reference.y, reference.t)
    if moments is not None:  # the flow map: the residual integrated over the mass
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
