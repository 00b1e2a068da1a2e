"""PINNModule: the network, its residuals and the composite loss, trained Adam -> (optional) L-BFGS.

Loss = w_pde L_pde + w_ic L_ic + w_bc L_bc + w_data L_data, built only from the terms the scene has and whose
weight is non-zero. Optimisation is manual (one Lightning step = one optimiser step), so the Adam -> L-BFGS
switch happens at a fixed global step, both optimisers' states are in every checkpoint, and a resumed run
continues in the right stage.
"""
from __future__ import annotations

import math
import time

import lightning as L
import torch

from ..scenes.geometry import room_to_reach
from ..physics.sh2d import Constants2D
from . import derivatives
from .constraints import HardInitialCondition
from .flow_map import FlowMapNetwork
from .mlp import MLP


class NonFiniteLossError(RuntimeError):
    """A loss term or gradient became NaN/Inf."""


class PINNModule(L.LightningModule):
    def __init__(self, scene, model_cfg: dict, physics_cfg: dict, loss_cfg: dict, optim_cfg: dict,
                 adam_steps: int, evaluator=None) -> None:
        super().__init__()
        self.automatic_optimization = False
        self.scene = scene
        outputs = getattr(scene, "outputs", ("h", "u", "v"))  # 2D scenes always learn (h, u, v)
        scale = None
        if model_cfg.get("output_scaling", "none") == "scene" and scene.dimension == 2:
            velocity = math.sqrt(scene.g_z * scene.H0)  # gravity-wave speed of the initial mass
            scale = [scene.H0 if name == "h" else velocity for name in outputs]
        # model.frame=lagrangian: the network is the flow map of the initial mass (models/flow_map.py); its only loss
        # is the momentum balance per unit mass along the columns' paths (mass is conserved by construction)
        self.lagrangian = str(model_cfg.get("frame", "eulerian")) == "lagrangian"
        self.net = MLP(scene.lower, scene.upper, outputs, int(model_cfg["width"]), int(model_cfg["depth"]),
                       str(model_cfg.get("h_transform", "none")), output_scale=scale,
                       h_bias_init=float(model_cfg.get("h_bias_init", 0.0)),
                       time_warp=float(model_cfg.get("time_warp", 0.0)),
                       output_init=str(model_cfg.get("output_init", "xavier")))
        self.hard_ic = bool(model_cfg.get("hard_ic", False)) or self.lagrangian  # the flow map starts at rest exactly
        edge = float(model_cfg.get("hard_ic_edge_width", 0.0)) if (self.hard_ic and scene.dimension == 2) else 0.0
        if self.lagrangian:
            self.net = FlowMapNetwork(scene, int(model_cfg["width"]), int(model_cfg["depth"]),
                                      float(model_cfg["hard_ic_time"]), float(model_cfg.get("time_warp", 0.0)), edge,
                                      bool(model_cfg.get("rim_feature", True)), str(model_cfg.get("output_init", "zero")),
                                      float(model_cfg.get("jacobian_floor", 0.05)),
                                      float(model_cfg.get("release_time", 0.0)))
        elif self.hard_ic:
            self.net = HardInitialCondition(self.net, scene, float(model_cfg["hard_ic_time"]), edge)
        # the volume the PDE conserves: that of the initial depth the network starts from
        self.initial_volume = scene.initial_volume(edge) if scene.dimension == 2 else None
        self.volume_cell_area: float | None = None  # the volume term's quadrature weight (datamodule, fit start)
        self.strategy = str(physics_cfg["derivatives"])
        # torch.compile of the PDE loss (forward strategy only: the reverse paths' double backward does not compile)
        self.compile = bool(physics_cfg.get("compile", False))
        self._compiled_pde = None
        if scene.dimension == 1:
            self.constants = scene.constants(float(physics_cfg["sign_smoothing"]))
        else:
            self.constants = Constants2D.from_scene(scene, float(physics_cfg["velocity_smoothing"]),
                                                    float(physics_cfg["shear_smoothing"]),
                                                    str(physics_cfg.get("friction_law", "regularized")))
        self.weights = {k: float(loss_cfg.get(f"w_{k}", 0.0)) for k in ("pde", "ic", "bc", "data", "volume")}
        # Lagrangian frame: the tent kernel's half-width with which the mapped mass is read at an observation point
        self.data_kernel_width = float(loss_cfg.get("data_kernel_width", 0.5)) * getattr(scene, "R0", 1.0)
        # 2D: the volume term counts only the depth inside the front-speed bound (data/envelope.py) plus a margin
        self.volume_within_reach = bool(loss_cfg.get("volume_within_reach", False)) and scene.dimension == 2
        self.volume_reach_margin = 0.02
        self._reach_mask: tuple[torch.Tensor, torch.Tensor] | None = None  # (volume points, their mask)
        # Lagrangian frame: the squared residuals weighted (h0(X) / H0)^p (0 = off)
        self.mass_power = float(loss_cfg.get("mass_power", 0.0)) if self.lagrangian else 0.0
        self.optim_cfg = dict(optim_cfg)
        self.lbfgs_resample_every = int(self.optim_cfg.get("lbfgs_resample_every", 0))
        # An exponential moving average of the weights over the Adam stage (0: off). With resampled points the raw
        # weights wander from one point set to the next; validation scores the average, and at the end of the stage
        # the average becomes the network (what L-BFGS starts from, or the final model). A submodule, so it is in
        # every checkpoint and a resumed run continues it.
        decay = float(self.optim_cfg.get("ema_decay", 0.0))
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
        self._prescribed = None  # (coords, exact field + derivatives) cache of the decoupled scenes

    # -- loss -----------------------------------------------------------------------------------------------
    def active_terms(self, points) -> list[str]:
        if self.lagrangian:  # IC exact, no boundary, volume conserved; the data through the mapped mass (depth_at)
            return [k for k in ("pde", "data") if self.weights[k] > 0 and (k != "data" or points.data is not None)]
        present = {"pde": True, "ic": points.ic is not None and not self.hard_ic, "bc": points.bc is not None, "data": points.data is not None,
                   "volume": points.volume is not None}
        return [k for k, w in self.weights.items() if w > 0 and present[k]]

    def residuals(self, coords: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.lagrangian:
            return self.net.residuals(coords, self.constants)
        if self.scene.dimension == 1:
            prescribed = None
            if self.scene.prescribed_field is not None and self.strategy != "per_flux":
                # the exact field at the collocation points changes only when they are resampled
                if self._prescribed is None or self._prescribed[0] is not coords:
                    self._prescribed = (coords, derivatives.prescribed_1d(self.scene, coords, self.scene.prescribed_field))
                prescribed = self._prescribed[1]
            return derivatives.residuals_1d(self.net, self.scene, self.constants, coords, self.strategy, prescribed)
        return derivatives.residuals_2d(self.net, self.constants, coords, self.strategy)

    def _pde_pointwise(self, coords: torch.Tensor) -> torch.Tensor:
        """Sum over the scene's equations of the squared residual, at each point."""
        return sum(r.square() for r in self.residuals(coords).values())

    def squared_residual(self, coords: torch.Tensor) -> torch.Tensor:
        """The pointwise squared residual as the loss weights it (the mass weight), without a graph to the weights: residual-based resampling (data.residual_pool) then draws points
        where the loss's own integrand is large, not where a label the loss discounts has a large residual."""
        # forward tangents need no autograd graph; the reverse strategies differentiate the network
        with torch.no_grad() if self.strategy == "forward" else torch.enable_grad():
            return self._weighted(self._pde_pointwise(coords).detach(), coords)

    def _weighted(self, pointwise: torch.Tensor, coords: torch.Tensor) -> torch.Tensor:
        """The squared residuals times the configured pointwise weight (h0 / H0)^p (the Lagrangian mass weight)."""
        if self.mass_power > 0:
            h0 = self.net._h0_derivatives(coords, order=1)[0]
            pointwise = pointwise * (h0 / self.scene.H0).clamp_min(0.0).pow(self.mass_power)
        return pointwise

    def _pde_loss(self, coords: torch.Tensor) -> torch.Tensor:
        """The mean squared residual at coords (weighted as configured)."""
        pointwise_fn = self._pde_pointwise
        if self.compile:
            if self._compiled_pde is None:  # compiled on first use (the point count is fixed, so once per run)
                self._compiled_pde = torch.compile(self._pde_pointwise)
            pointwise_fn = self._compiled_pde
        return self._weighted(pointwise_fn(coords), coords).mean()

    def loss_terms(self, points) -> dict[str, torch.Tensor]:
        """Each active loss term at `points`."""
        terms: dict[str, torch.Tensor] = {}
        active = self.active_terms(points)
        outputs = self.net.outputs
        if "pde" in active:
            terms["pde"] = self._pde_loss(points.collocation)
        if "ic" in active:
            out = self.net(points.ic)
            # h = h0 and the material at rest; a velocity output's target is 0
            terms["ic"] = sum((out[:, k] - (points.ic_h if name == "h" else 0.0)).square().mean()
                              for k, name in enumerate(outputs))
        if "bc" in active:
            out = self.net(points.bc)
            # Dirichlet zero at the boundary: h only in 1D (the paper's h(-8, t) = h(10, t) = 0), all fields in 2D
            constrained = [k for k, name in enumerate(outputs) if name == "h" or self.scene.dimension == 2]
            terms["bc"] = sum(out[:, k].square().mean() for k in constrained)
        if "data" in active and self.lagrangian:
            # relative to H0: the residual terms are in g, O(1); the Eulerian term below is in m^2 (the paper's)
            depth = self.net.depth_at(points.data, self.data_kernel_width)
            terms["data"] = ((depth - points.data_h) / self.scene.H0).square().mean()
        elif "data" in active:
            out = self.net(points.data)
            terms["data"] = (out[:, outputs.index("h")] - points.data_h).square().mean()
        if "volume" in active:
            # global volume at a few times against V0 (relative), midpoint quadrature over the domain
            n_times, n_cells, dim = points.volume.shape
            h = self.net(points.volume.reshape(-1, dim))[:, outputs.index("h")].reshape(n_times, n_cells)
            if self.volume_cell_area is None:
                raise RuntimeError("the volume term needs volume_cell_area (set at fit start, or by pipeline.load_run)")
            if self.volume_within_reach:
                # only the material inside the front-speed bound counts: a film beyond it (where no material can
                # be) then cannot stand in for mass the pile has lost
                h = h * self._inside_reach(points.volume).to(h.dtype)
            volume = h.sum(dim=1) * self.volume_cell_area
            terms["volume"] = ((volume - self.initial_volume) / self.initial_volume).square().mean()
        return terms

    def _inside_reach(self, volume_points: torch.Tensor) -> torch.Tensor:
        """(n_times, n_cells) mask of the volume points inside the front-speed bound + margin; recomputed only when
        the points are (they change at a resample)."""
        if self._reach_mask is None or self._reach_mask[0] is not volume_points:
            x, y, t = volume_points.unbind(-1)
            self._reach_mask = (volume_points, room_to_reach(self.scene, x, y, t, self.volume_reach_margin) >= 0)
        return self._reach_mask[1]

    def total_loss(self, terms: dict[str, torch.Tensor]) -> torch.Tensor:
        return sum(self.weights[k] * v for k, v in terms.items())

    # -- training -------------------------------------------------------------------------------------------
    @property
    def points(self):
        return self.trainer.datamodule.points

    def on_fit_start(self) -> None:
        self.trainer.datamodule.to_device(self.device)
        if self.scene.dimension == 2:  # the volume term's quadrature weight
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
            if dm.maybe_resample(step):
                if self.logger is not None:
                    self.logger.log_metrics({"train/resample_count": float(dm.resample_count)}, step=step)
            adam.zero_grad(set_to_none=True)
            terms = self.loss_terms(dm.points)
            loss = self.total_loss(terms)
            self._check_finite(loss, terms)
            self.manual_backward(loss)
            self._check_finite_grads()
            adam.step()
            if self.ema is not None:
                self.ema.update_parameters(self.net)
                if step == self.adam_steps - 1:
                    self._adopt_average()
            scheduler = self.lr_schedulers()
            if scheduler is not None:
                if isinstance(scheduler, torch.optim.lr_scheduler.ReduceLROnPlateau):
                    scheduler.step(loss.detach())
                else:
                    scheduler.step()
            stage = "adam"
        else:
            every = self.lbfgs_resample_every
            if every and step > self.adam_steps and (step - self.adam_steps) % every == 0:
                # new points change the objective: L-BFGS's curvature pairs describe the old one, so drop them
                dm.resample()
                lbfgs.state.clear()
                if self.logger is not None:
                    self.logger.log_metrics({"train/resample_count": float(dm.resample_count)}, step=step)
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

    def _adopt_average(self) -> None:
        """The network takes the averaged weights (end of the Adam stage)."""
        with torch.no_grad():
            for mine, averaged in zip(self.net.parameters(), self.ema.module.parameters()):
                mine.copy_(averaged)

    def on_train_end(self) -> None:
        # stopped inside the Adam stage (max_time): the average is the result; an interrupted run keeps its raw
        # weights, so that resuming continues exactly
        if self.ema is not None and self.global_step < self.adam_steps and not self.trainer.interrupted:
            self._adopt_average()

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
        lbfgs = torch.optim.LBFGS(self.net.parameters(), lr=float(cfg.get("lbfgs_lr", 1.0)), max_iter=1,
                                  # one iteration per Lightning step; the line search needs its own evaluations
                                  # (torch's default max_eval = 1.25 * max_iter truncates to 1 and stalls)
                                  max_eval=25, history_size=int(cfg.get("lbfgs_history", 50)), line_search_fn="strong_wolfe",
                                  tolerance_grad=0.0, tolerance_change=0.0)
        optimizers = [adam, lbfgs]
        if cfg.get("scheduler", "none") == "plateau":
            plateau = torch.optim.lr_scheduler.ReduceLROnPlateau(adam, factor=float(cfg["plateau_factor"]),
                                                                 patience=int(cfg["plateau_patience"]))
            return optimizers, [{"scheduler": plateau, "interval": "step"}]
        if cfg.get("scheduler", "none") == "exponential":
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
