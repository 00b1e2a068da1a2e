"""What happens around an optimiser step, as Lightning callbacks (PINNModule.configure_callbacks adds them).

- `Resampling`: new collocation points every `data.resample_every` Adam steps, and every
  `optim.lbfgs_resample_every` L-BFGS steps (L-BFGS's curvature pairs are dropped with them: they describe the old
  objective).
- `WeightAverage`: the exponential moving average of the weights over the Adam stage (`optim.ema_decay`), adopted
  by the network at the end of that stage, or at the end of a run stopped inside it (max_time).

The Adam -> L-BFGS switch itself stays in PINNModule.training_step: both optimisers live for the whole run, so that
both states are in every checkpoint and a resumed run continues in the right stage. The weight average is a submodule
of the module (`ema`), so it is in the checkpoint's state_dict too; this callback only moves it.
"""
from __future__ import annotations

import torch
from lightning.pytorch.callbacks import Callback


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
