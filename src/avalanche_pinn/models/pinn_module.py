"""PINNModule: a formulation's network and loss terms, trained Adam -> (optional) L-BFGS.

Loss = sum over the formulation's active terms of w_<term> L_<term> (models/formulations.py), built only from the
terms the scene has and whose weight is non-zero. Optimisation is manual (one Lightning step = one optimiser step),
so the Adam -> L-BFGS switch happens at a fixed global step, both optimisers' states are in every checkpoint, and a
resumed run continues in the right stage.
"""
from __future__ import annotations

import time

import lightning as L
import torch

from .callbacks import Resampling, WeightAverage
from .formulations import Formulation, build_formulation


class NonFiniteLossError(RuntimeError):
    """A loss term or gradient became NaN/Inf."""


class PINNModule(L.LightningModule):
    def __init__(self, scene, model_cfg: dict, physics_cfg: dict, loss_cfg: dict, optim_cfg: dict,
                 adam_steps: int, evaluator=None) -> None:
        super().__init__()
        self.automatic_optimization = False
        self.scene = scene
        self.formulation: Formulation = build_formulation(scene, model_cfg, physics_cfg, loss_cfg)
        self.lagrangian = self.formulation.frame == "lagrangian"
        self.hard_ic = self.formulation.hard_ic
        self.net = self.formulation.build_network()
        self.strategy = self.formulation.strategy
        self.constants = self.formulation.constants
        # torch.compile of the PDE loss (forward strategy only: the reverse paths' double backward does not compile)
        self.compile = bool(physics_cfg["compile"])
        self._compiled_pde = None
        self.weights = {k: float(loss_cfg[f"w_{k}"]) for k in self.formulation.terms}
        self.optim_cfg = dict(optim_cfg)
        self.lbfgs_resample_every = int(self.optim_cfg["lbfgs_resample_every"])
        # An exponential moving average of the weights over the Adam stage (0: off; moved by the WeightAverage
        # callback). With resampled points the raw weights wander from one point set to the next; validation scores
        # the average, and at the end of the stage the average becomes the network (what L-BFGS starts from, or the
        # final model). A submodule, so it is in every checkpoint and a resumed run continues it.
        decay = float(self.optim_cfg["ema_decay"])
        self.ema = (torch.optim.swa_utils.AveragedModel(
            self.net, multi_avg_fn=torch.optim.swa_utils.get_ema_multi_avg_fn(decay)) if decay > 0 else None)
        self.adam_steps = int(adam_steps)
        self.evaluator = evaluator  # callable(net) -> dict of validation scalars (exact/reference error)
        self.history: list[dict] = []  # loss terms every log_every steps (also written to loss_history.csv)
        self.log_every = 50
        # validation scalars with the training time spent so far (validation itself excluded): time-to-accuracy
        self.val_history: list[dict] = []
        self._train_clock = 0.0
        self._clock_start: float | None = None

    @property
    def initial_volume(self) -> float | None:
        return self.formulation.initial_volume

    @property
    def volume_cell_area(self) -> float | None:
        return getattr(self.formulation, "volume_cell_area", None)

    @volume_cell_area.setter
    def volume_cell_area(self, value: float | None) -> None:
        self.formulation.volume_cell_area = value

    # -- loss -----------------------------------------------------------------------------------------------
    def active_terms(self, points) -> list[str]:
        return self.formulation.active_terms(points, self.weights)

    def residuals(self, coords: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.formulation.residuals(self.net, coords)

    def _pde_pointwise(self, coords: torch.Tensor) -> torch.Tensor:
        """Sum over the scene's equations of the squared residual, at each point."""
        return sum(r.square() for r in self.residuals(coords).values())

    def _weighted(self, pointwise: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
        weight = self.formulation.pointwise_weight(self.net, coords)
        return pointwise if weight is None else pointwise * weight

    def squared_residual(self, coords: torch.Tensor) -> torch.Tensor:
        """The pointwise squared residual as the loss weights it, without a graph to the weights: residual-based
        resampling (data.residual_pool) then draws points where the loss's own integrand is large, not where a label
        the loss discounts has a large residual."""
        # forward tangents need no autograd graph; the reverse strategies differentiate the network
        with torch.no_grad() if self.strategy == "forward" else torch.enable_grad():
            return self._weighted(self._pde_pointwise(coords).detach(), coords)

    def _pde_loss(self, coords: torch.Tensor) -> torch.Tensor:
        """The mean squared residual at coords (weighted as the formulation weights it)."""
        pointwise_fn = self._pde_pointwise
        if self.compile:
            if self._compiled_pde is None:  # compiled on first use (the point count is fixed, so once per run)
                self._compiled_pde = torch.compile(self._pde_pointwise)
            pointwise_fn = self._compiled_pde
        return self._weighted(pointwise_fn(coords), coords).mean()

    def loss_terms(self, points) -> dict[str, torch.Tensor]:
        """Each active loss term at `points`, by name."""
        return self.formulation.loss_terms(self.net, points, self.active_terms(points), self._pde_loss)

    def total_loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        return sum(self.weights[k] * v for k, v in terms.items())

    # -- training -------------------------------------------------------------------------------------------
    @property
    def points(self):
        return self.trainer.datamodule.points

    def on_fit_start(self) -> None:
        self.trainer.datamodule.to_device(self.device)
        if self.scene.dimension == 2 and not self.lagrangian:  # the volume term's quadrature weight
            self.volume_cell_area = self.trainer.datamodule.volume_cell_area
        if self.trainer.datamodule.residual_pool:  # residual-based resampling scores candidates with this network
            self.trainer.datamodule.residual_fn = self.squared_residual

    def on_train_batch_start(self, batch, batch_idx) -> None:
        if self._clock_start is None:
            self._clock_start = time.perf_counter()

    def on_validation_start(self) -> None:
        if self._clock_start is not None:  # pause the training clock
            self._train_clock += time.perf_counter() - self._clock_start
            self._clock_start = None

    def training_step(self, batch, batch_idx):
        dm = self.trainer.datamodule
        adam, lbfgs = self.optimizers()
        step = self.global_step
        if step < self.adam_steps:
            adam.zero_grad(set_to_none=True)
            terms = self.loss_terms(dm.points)
            loss = self.total_loss(terms)
            self._check_finite(loss, terms)
            self.manual_backward(loss)
            self._check_finite_grads()
            adam.step()
            scheduler = self.lr_schedulers()
            if scheduler is not None:
                if isinstance(scheduler, torch.optim.lr_scheduler.ReduceLROnPlateau):
                    scheduler.step(loss.detach())
                else:
                    scheduler.step()
            stage = "adam"
        else:
            box: dict = {}

            def closure():
                lbfgs.zero_grad(set_to_none=True)
                terms_ = self.loss_terms(dm.points)
                loss_ = self.total_loss(terms_)
                self._check_finite(loss_, terms_)
                self.manual_backward(loss_)
                # Keep the first evaluation: it is at the accepted point; later ones are line-search trials.
                box.setdefault("terms", terms_)
                return loss_

            loss = lbfgs.step(closure)
            terms = box["terms"]
            stage = "lbfgs"
        if step % self.log_every == 0 or step == self.adam_steps - 1:
            self._record(step, stage, loss, terms, adam)
        return None

    def configure_callbacks(self) -> list:
        """Resampling and the weight average around each step (models/callbacks.py); the datamodule's points are
        resampled before a step, the average moves after it."""
        callbacks = [Resampling(self.adam_steps, self.lbfgs_resample_every)]
        if self.ema is not None:
            callbacks.append(WeightAverage(self.adam_steps))
        return callbacks

    @property
    def scored_net(self):
        """The network validation scores: the running average during the Adam stage when there is one."""
        return self.ema.module if (self.ema is not None and self.global_step < self.adam_steps) else self.net

    def _record(self, step, stage, loss, terms, adam) -> None:
        row = {"step": step, "stage": stage, "loss": float(loss.detach())}
        row.update({f"loss_{k}": float(v.detach()) for k, v in terms.items()})
        row["lr"] = adam.param_groups[0]["lr"]
        self.history.append(row)
        # Straight to the logger: self.log would re-emit the last value at every step in between.
        self.log("loss", row["loss"], prog_bar=True, logger=False, batch_size=1)
        if self.logger is not None:
            self.logger.log_metrics({f"train/{k}": v for k, v in row.items() if k not in ("step", "stage")}, step=step)

    def _check_finite(self, loss, terms) -> None:
        if not torch.isfinite(loss):
            bad = [k for k, v in terms.items() if not torch.isfinite(v)]
            raise NonFiniteLossError(f"loss became non-finite at step {self.global_step} in term(s): {', '.join(bad) or 'total'}")

    def _check_finite_grads(self) -> None:
        for name, p in self.net.named_parameters():
            if p.grad is not None and not torch.isfinite(p.grad).all():
                raise NonFiniteLossError(f"gradient became non-finite at step {self.global_step} (parameter {name})")

    def validation_step(self, batch, batch_idx):
        if self.evaluator is None:
            return
        with torch.no_grad():
            scalars = self.evaluator(self.scored_net)
        self.val_history.append({"step": self.global_step, "train_time_s": round(self._train_clock, 4), **scalars})
        if self.logger is not None:
            self.logger.log_metrics({f"val/{k}": float(v) for k, v in scalars.items()}, step=self.global_step)

    def configure_optimizers(self):
        cfg = self.optim_cfg
        adam = torch.optim.Adam(self.net.parameters(), lr=float(cfg["lr"]))
        lbfgs = torch.optim.LBFGS(self.net.parameters(), lr=float(cfg["lbfgs_lr"]), max_iter=1,
                                  # one iteration per Lightning step; the line search needs its own evaluations
                                  # (torch's default max_eval = 1.25 * max_iter truncates to 1 and stalls)
                                  max_eval=25, history_size=int(cfg["lbfgs_history"]), line_search_fn="strong_wolfe",
                                  tolerance_grad=0.0, tolerance_change=0.0)
        optimizers = [adam, lbfgs]
        if cfg["scheduler"] == "plateau":
            plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(adam, factor=float(cfg["plateau_factor"]),
                                                                 patience=int(cfg["plateau_patience"]))
            return optimizers, [{"scheduler": plateau, "interval": "step"}]
        if cfg["scheduler"] == "exponential":
            # smooth decay to lr * final_lr_factor at the end of the Adam stage (resampling makes the loss too noisy
            # for a plateau detector on short budgets)
            gamma = float(cfg["final_lr_factor"]) ** (1.0 / max(1, self.adam_steps))
            return optimizers, [{"scheduler": torch.optim.lr_scheduler.ExponentialLR(adam, gamma), "interval": "step"}]
        return optimizers

    # -- checkpoint extras ----------------------------------------------------------------------------------
    def on_save_checkpoint(self, checkpoint: dict) -> None:
        checkpoint["loss_history"] = self.history
        checkpoint["val_history"] = self.val_history
        checkpoint["train_clock"] = self._train_clock + (time.perf_counter() - self._clock_start if self._clock_start else 0.0)
        checkpoint["outputs"] = list(self.net.outputs)

    def on_load_checkpoint(self, checkpoint: dict) -> None:
        self.history = list(checkpoint.get("loss_history", []))
        self.val_history = list(checkpoint.get("val_history", []))
        self._train_clock = float(checkpoint.get("train_clock", 0.0))
