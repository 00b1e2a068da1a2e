"""What happens around an optimiser step, as Lightning callbacks (PINNModule.configure_callbacks adds them).

- `Resampling`: new collocation points every `data.resample_every` Adam steps, and every
  `optim.lbfgs_resample_every` L-BFGS steps (L-BFGS's curvature pairs are dropped with them: they describe the old
  objective).
- `TimeMarching`: the training points' times grow from [0, T_1] to [0, t_max] in `data.time_march_stages` windows
  over the first `data.time_march_share` of the Adam steps, each window starting from the weights the last one left
  (new points at every window change); the rest of the run trains on the whole window.
- `WeightAverage`: the exponential moving average of the weights over the Adam stage (`optim.ema_decay`), adopted
  by the network at the end of that stage, or at the end of a run stopped inside it (max_time).

The Adam -> L-BFGS switch itself stays in PINNModule.training_step: both optimisers live for the whole run, so that
both states are in every checkpoint and a resumed run continues in the right stage. The weight average is a submodule
of the module (`ema`), so it is in the checkpoint's state_dict too; this callback only moves it.
"""
from __future__ import annotations

import math

import torch
from lightning.pytorch.callbacks import Callback


class TimeMarching(Callback):
    """Window k (0-based, of K) ends at T_k, equally spaced in the collocation's own time coordinate: in
    log(1 + t / t_c) for the log distributions (each window gets as many points per step as the others), in t
    otherwise. The horizon is a function of the step alone, so a resumed run picks up the right window."""

    def __init__(self, adam_steps: int, stages: int, share: float, t_max: float, time_distribution: str,
                 log_time_scale: float) -> None:
        self.stages = int(stages)
        self.march_steps = max(1, int(round(float(share) * int(adam_steps))))
        self.t_max = float(t_max)
        self.log_scale = float(log_time_scale) if time_distribution in ("log", "log_mixed") else None

    def horizon(self, step: int) -> float | None:
        """The window's end at `step`; None once the march is over (the whole window)."""
        if step >= self.march_steps:
            return None
        k = min(self.stages - 1, step * self.stages // self.march_steps)
        fraction = (k + 1) / self.stages
        if self.log_scale is None:
            return fraction * self.t_max
        return self.log_scale * math.expm1(fraction * math.log1p(self.t_max / self.log_scale))

    def on_train_start(self, trainer, pl_module) -> None:
        # a resumed run's points came back with the checkpoint: only the horizon is set
        if trainer.global_step > 0:
            trainer.datamodule.time_horizon = self.horizon(trainer.global_step)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        dm = trainer.datamodule
        step = trainer.global_step
        horizon = self.horizon(step)
        if step == 0 or horizon != dm.time_horizon:
            dm.march_to(horizon)
            if pl_module.logger is not None:
                pl_module.logger.log_metrics({"train/time_horizon_s": dm.horizon}, step=step)


class Resampling(Callback):
    def __init__(self, adam_steps: int, lbfgs_every: int) -> None:
        self.adam_steps = int(adam_steps)
        self.lbfgs_every = int(lbfgs_every)

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        dm = trainer.datamodule
        step = trainer.global_step
        if step < self.adam_steps:
            resampled = dm.maybe_resample(step)
        else:
            every = self.lbfgs_every
            resampled = bool(every) and step > self.adam_steps and (step - self.adam_steps) % every == 0
            if resampled:
                dm.resample()
                trainer.optimizers[1].state.clear()
        if resampled and pl_module.logger is not None:
            pl_module.logger.log_metrics({"train/resample_count": float(dm.resample_count)}, step=step)


class WeightAverage(Callback):
    def __init__(self, adam_steps: int) -> None:
        self.adam_steps = int(adam_steps)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        done = trainer.global_step  # optimiser steps completed, this one included
        if pl_module.ema is None or done > self.adam_steps:
            return
        pl_module.ema.update_parameters(pl_module.net)
        if done == self.adam_steps:
            adopt_average(pl_module)

    def on_train_end(self, trainer, pl_module) -> None:
        # stopped inside the Adam stage (max_time): the average is the result; an interrupted run keeps its raw
        # weights, so that resuming continues exactly
        if pl_module.ema is not None and trainer.global_step < self.adam_steps and not trainer.interrupted:
            adopt_average(pl_module)


def adopt_average(pl_module) -> None:
    """The network takes the averaged weights."""
    with torch.no_grad():
        for mine, averaged in zip(pl_module.net.parameters(), pl_module.ema.module.parameters()):
            mine.copy_(averaged)
