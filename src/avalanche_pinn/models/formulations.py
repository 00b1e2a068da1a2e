"""Formulations: a network together with its named loss terms, where its points go and its fields on a grid.

PINNModule (models/pinn_module.py) is generic over them: it asks a formulation for its network, for the loss terms
that are active at a point set, and for their values, and multiplies each by its weight (`loss.w_<name>`). Two ship:

- `EulerianFormulation` (`model=eulerian`, the paper's): an MLP maps (x[, y], t) to (h, u[, v]); optionally
  with the initial condition built into its output; terms `pde`, `ic`, `bc`, `data`, `volume`.
- `FlowMapFormulation` (`model=flow_map`, 2D): the network is the flow map x = Phi(X, t) of the initial
  mass (models/flow_map.py); mass is conserved by construction and the pile starts at rest exactly, so its terms
  are the momentum balance per unit mass (`pde`) and the deposit data (`data`).

The config group `model` chooses one: its file names the class as `_target_` (conf/model/<name>.yaml) and
build_formulation resolves it through Hydra. A third formulation is a new subclass and one file in conf/model/;
the others stay as they are. The network is
passed in to every call rather than held, so the module (and its weight average) owns the parameters.
"""
from __future__ import annotations

import math
from typing import Callable

import hydra.utils
import numpy as np
import torch
from torch import nn

from ..physics.sh2d import Constants2D
from ..scenes.geometry import LabelRegion, room_to_reach
from . import derivatives
from .constraints import HardInitialCondition
from .flow_map import FlowMapNetwork
from .mlp import MLP

# the volume term (loss.volume_within_reach) counts the depth within the front-speed bound plus this margin (m)
VOLUME_REACH_MARGIN_M = 0.02


class Formulation:
    """The interface PINNModule trains. `terms` names every loss term the formulation can build."""

    frame: str = ""
    terms: tuple[str, ...] = ()

    def __init__(self, scene, model_cfg, physics_cfg, loss_cfg) -> None:
        self.scene = scene
        self.model_cfg = model_cfg
        self.strategy = str(physics_cfg["derivatives"])
        if scene.dimension == 1:
            self.constants = scene.constants(float(physics_cfg["sign_smoothing"]))
        else:
            self.constants = Constants2D.from_scene(scene, float(physics_cfg["velocity_smoothing"]),
                                                    float(physics_cfg["shear_smoothing"]),
                                                    str(physics_cfg["friction_law"]))
        self.edge_width = 0.0  # a pile's rim smoothing the network starts from (m; 0: the scene's own h0)

    def build_network(self) -> nn.Module:
        raise NotImplementedError

    def active_terms(self, points, weights: dict[str, float]) -> list[str]:
        """The terms to build at `points`: those with a non-zero weight whose points exist."""
        raise NotImplementedError

    def residuals(self, net: nn.Module, coords: torch.Tensor) -> dict[str, torch.Tensor]:
        """The PDE residuals at collocation points coords, one tensor per equation."""
        raise NotImplementedError

    def pointwise_weight(self, net: nn.Module, coords: torch.Tensor) -> torch.Tensor | None:
        """A weight per collocation point for the squared residual (None: the plain mean)."""
        return None

    def loss_terms(self, net: nn.Module, points, active: list[str],
                   pde_loss: Callable[[torch.Tensor], torch.Tensor]) -> dict[str, torch.Tensor]:
        """Each active term's value; `pde_loss(coords)` is the (possibly compiled) weighted mean squared residual."""
        raise NotImplementedError

    def label_region(self) -> LabelRegion | None:
        """Where the collocation points are drawn in label space (None: over the domain, in x)."""
        return None

    def fields_on_grid(self, net: nn.Module, x: np.ndarray, y: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
        """h, u, v of shape (nt, nx, ny) at the cell centres x, y and times t (2D evaluation)."""
        raise NotImplementedError

    def residual_moments(self, net: nn.Module, x: np.ndarray, y: np.ndarray,
                         t: np.ndarray) -> dict[str, np.ndarray] | None:
        """The momentum residual's moments over the whole mass at times t (None where the formulation has no mass
        to integrate over): the columns of a run's residual_moments.csv."""
        return None

    @property
    def initial_volume(self) -> float | None:
        """The volume the PDE conserves: that of the initial depth the network starts from (2D)."""
        return self.scene.initial_volume(self.edge_width) if self.scene.dimension == 2 else None


class EulerianFormulation(Formulation):
    frame = "eulerian"
    terms = ("pde", "ic", "bc", "data", "volume")

    def __init__(self, scene, model_cfg, physics_cfg, loss_cfg) -> None:
        super().__init__(scene, model_cfg, physics_cfg, loss_cfg)
        self.hard_ic = bool(model_cfg["hard_ic"])
        if self.hard_ic and scene.dimension == 2:
            self.edge_width = float(model_cfg["hard_ic_edge_width"])
        self.volume_cell_area: float | None = None  # the volume term's quadrature weight (datamodule, fit start)
        # 2D: the volume term counts only the depth inside the front-speed bound (scenes/geometry.py) plus a margin
        self.volume_within_reach = bool(loss_cfg["volume_within_reach"]) and scene.dimension == 2
        self._reach_mask: tuple[torch.Tensor, torch.Tensor] | None = None  # (volume points, their mask)
        self._prescribed = None  # (coords, exact field + derivatives) cache of the decoupled 1D scenes

    def build_network(self) -> nn.Module:
        scene, cfg = self.scene, self.model_cfg
        outputs = getattr(scene, "outputs", ("h", "u", "v"))  # 2D scenes always learn (h, u, v)
        scale = None
        if cfg["output_scaling"] == "scene" and scene.dimension == 2:
            velocity = math.sqrt(scene.g_z * scene.H0)  # gravity-wave speed of the initial mass
            scale = [scene.H0 if name == "h" else velocity for name in outputs]
        net = MLP(scene.lower, scene.upper, outputs, int(cfg["width"]), int(cfg["depth"]), str(cfg["h_transform"]),
                  output_scale=scale, h_bias_init=float(cfg["h_bias_init"]), time_warp=float(cfg["time_warp"]),
                  output_init=str(cfg["output_init"]))
        if self.hard_ic:
            net = HardInitialCondition(net, scene, float(cfg["hard_ic_time"]), self.edge_width)
        return net

    def active_terms(self, points, weights: dict[str, float]) -> list[str]:
        present = {"pde": True, "ic": points.ic is not None and not self.hard_ic, "bc": points.bc is not None,
                   "data": points.data is not None, "volume": points.volume is not None}
        return [k for k in self.terms if weights[k] > 0 and present[k]]

    def residuals(self, net: nn.Module, coords: torch.Tensor) -> dict[str, torch.Tensor]:
        if self.scene.dimension == 1:
            prescribed = None
            if self.scene.prescribed_field is not None and self.strategy != "per_flux":
                # the exact field at the collocation points changes only when they are resampled
                if self._prescribed is None or self._prescribed[0] is not coords:
                    self._prescribed = (coords, derivatives.prescribed_1d(self.scene, coords, self.scene.prescribed_field))
                prescribed = self._prescribed[1]
            return derivatives.residuals_1d(net, self.scene, self.constants, coords, self.strategy, prescribed)
        return derivatives.residuals_2d(net, self.constants, coords, self.strategy)

    def loss_terms(self, net, points, active, pde_loss) -> dict[str, torch.Tensor]:
        terms: dict[str, torch.Tensor] = {}
        outputs = net.outputs
        if "pde" in active:
            terms["pde"] = pde_loss(points.collocation)
        if "ic" in active:
            out = net(points.ic)
            # h = h0 and the material at rest; a velocity output's target is 0
            terms["ic"] = sum((out[:, k] - (points.ic_h if name == "h" else 0.0)).square().mean()
                              for k, name in enumerate(outputs))
        if "bc" in active:
            out = net(points.bc)
            # Dirichlet zero at the boundary: h only in 1D (the paper's h(-8, t) = h(10, t) = 0), all fields in 2D
            constrained = [k for k, name in enumerate(outputs) if name == "h" or self.scene.dimension == 2]
            terms["bc"] = sum(out[:, k].square().mean() for k in constrained)
        if "data" in active:
            out = net(points.data)
            terms["data"] = (out[:, outputs.index("h")] - points.data_h).square().mean()
        if "volume" in active:
            terms["volume"] = self._volume_term(net, points.volume)
        return terms

    def fields_on_grid(self, net, x, y, t) -> dict[str, np.ndarray]:
        return eulerian_fields_on_grid(net, x, y, t)

    def _volume_term(self, net: nn.Module, volume_points: torch.Tensor) -> torch.Tensor:
        """The global volume at a few times against V0 (relative), midpoint quadrature over the domain."""
        n_times, n_cells, dim = volume_points.shape
        h = net(volume_points.reshape(-1, dim))[:, net.outputs.index("h")].reshape(n_times, n_cells)
        if self.volume_cell_area is None:
            raise RuntimeError("the volume term needs volume_cell_area (set at fit start, or by pipeline.load_run)")
        if self.volume_within_reach:
            # only the material inside the front-speed bound counts: a film beyond it (where no material can be)
            # then cannot stand in for mass the pile has lost
            h = h * self._inside_reach(volume_points).to(h.dtype)
        volume = h.sum(dim=1) * self.volume_cell_area
        return ((volume - self.initial_volume) / self.initial_volume).square().mean()

    def _inside_reach(self, volume_points: torch.Tensor) -> torch.Tensor:
        """(n_times, n_cells) mask of the volume points inside the front-speed bound + margin; recomputed only when
        the points are (they change at a resample)."""
        if self._reach_mask is None or self._reach_mask[0] is not volume_points:
            x, y, t = volume_points.unbind(-1)
            self._reach_mask = (volume_points, room_to_reach(self.scene, x, y, t, VOLUME_REACH_MARGIN_M) >= 0)
        return self._reach_mask[1]


class FlowMapFormulation(Formulation):
    frame = "lagrangian"
    terms = ("pde", "data")

    def __init__(self, scene, model_cfg, physics_cfg, loss_cfg) -> None:
        super().__init__(scene, model_cfg, physics_cfg, loss_cfg)
        if scene.dimension != 2:
            raise ValueError("model.frame=lagrangian is for 2D scenes")
        self.hard_ic = True  # the flow map starts at rest exactly
        self.edge_width = float(model_cfg["hard_ic_edge_width"]) if scene.kind == "pile2d" else 0.0
        # each label's squared residual weighted (h0(X) / H0)^p (0: off)
        self.mass_power = float(loss_cfg["mass_power"])
        # the tent kernel's half-width with which the mapped mass is read at an observation point (m)
        self.data_kernel_width = float(loss_cfg["data_kernel_width"]) * scene.R0

    def build_network(self) -> nn.Module:
        cfg = self.model_cfg
        # the Eulerian network's initial weights are drawn first and discarded, as they always were: a seed keeps
        # giving the flow map it gave when both frames were built in one place (the published seeds stay reproducible)
        EulerianFormulation.build_network(self)
        return FlowMapNetwork(self.scene, int(cfg["width"]), int(cfg["depth"]), float(cfg["hard_ic_time"]),
                              float(cfg["time_warp"]), self.edge_width, bool(cfg["rim_feature"]),
                              str(cfg["output_init"]), float(cfg["jacobian_floor"]), float(cfg["release_time"]))

    def active_terms(self, points, weights: dict[str, float]) -> list[str]:
        # IC exact, no boundary, volume conserved; the data through the mapped mass (depth_at)
        return [k for k in self.terms if weights[k] > 0 and (k != "data" or points.data is not None)]

    def residuals(self, net: nn.Module, coords: torch.Tensor) -> dict[str, torch.Tensor]:
        return net.residuals(coords, self.constants)

    def pointwise_weight(self, net: nn.Module, coords: torch.Tensor) -> torch.Tensor | None:
        if self.mass_power <= 0:
            return None
        h0 = net._h0_derivatives(coords, order=1)[0]
        return (h0 / self.scene.H0).clamp_min(0.0).pow(self.mass_power)

    def loss_terms(self, net, points, active, pde_loss) -> dict[str, torch.Tensor]:
        terms: dict[str, torch.Tensor] = {}
        if "pde" in active:
            terms["pde"] = pde_loss(points.collocation)
        if "data" in active:
            # relative to H0: the residual terms are in g, O(1) (the Eulerian data term is in m^2, the paper's)
            depth = net.depth_at(points.data, self.data_kernel_width)
            terms["data"] = ((depth - points.data_h) / self.scene.H0).square().mean()
        return terms

    def label_region(self) -> LabelRegion:
        return LabelRegion(self.scene, self.edge_width)

    def fields_on_grid(self, net, x, y, t) -> dict[str, np.ndarray]:
        """The columns' volume deposited on the grid by cloud-in-cell weights (mass exact; models/flow_map.py)."""
        return net.fields_on_grid(x, y, t)

    def residual_moments(self, net, x, y, t) -> dict[str, np.ndarray]:
        """On a label lattice of 2/5 of the grid's cell (FlowMapNetwork.residual_moments_over_time)."""
        spacing = min(float(x[1] - x[0]), float(y[1] - y[0])) / 2.5
        return net.residual_moments_over_time(t, self.constants, spacing)


def build_formulation(scene, model_cfg, physics_cfg, loss_cfg) -> Formulation:
    """The formulation class `model._target_` names (conf/model/<name>.yaml), built on the scene."""
    cls = hydra.utils.get_class(str(model_cfg["_target_"]))
    if not (isinstance(cls, type) and issubclass(cls, Formulation)):
        raise ValueError(f"model._target_={model_cfg['_target_']!r} is not a Formulation")
    if cls.frame != str(model_cfg["frame"]):
        raise ValueError(f"model.frame={model_cfg['frame']} but model._target_ is the {cls.frame} formulation")
    return cls(scene, model_cfg, physics_cfg, loss_cfg)


def eulerian_fields_on_grid(net: nn.Module, x: np.ndarray, y: np.ndarray, t: np.ndarray,
                            chunk: int = 65536) -> dict[str, np.ndarray]:
    """h, u, v of shape (nt, nx, ny) of a network (x, y, t) -> (h, u, v) at every cell centre and time."""
    param = next(net.parameters())
    xx, yy = np.meshgrid(x, y, indexing="ij")
    space = np.stack([xx.ravel(), yy.ravel()], axis=1)
    out = np.empty((len(t), space.shape[0], 3))
    with torch.no_grad():
        for k, time in enumerate(t):
            coords = np.concatenate([space, np.full((space.shape[0], 1), time)], axis=1)
            tensor = torch.as_tensor(coords, dtype=param.dtype, device=param.device)
            for start in range(0, len(tensor), chunk):
                out[k, start : start + chunk] = net(tensor[start : start + chunk]).double().cpu().numpy()
    shape = (len(t), len(x), len(y))
    return {name: out[:, :, i].reshape(shape) for i, name in enumerate(("h", "u", "v"))}
