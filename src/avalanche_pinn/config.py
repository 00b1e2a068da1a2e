"""The run config's schema: each group's keys, their defaults and meaning, and their validation.

Each group is a dataclass: its fields are the group's defaults (registered with Hydra, see GROUP_SCHEMAS) and its
__post_init__ checks types, ranges and relations. A bad value raises ConfigError with one line naming the key;
train.py prints it and exits non-zero. No torch here: validating a config is cheap.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

# how the PDE residuals' derivatives are computed (models/derivatives.py); here so that validation needs no torch
STRATEGIES = ("per_flux", "jacobian", "forward")


class ConfigError(ValueError):
    """A config value that cannot be run."""


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ConfigError(message)


def _number(section: str, name: str, value: Any, kind=float) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if kind is int:
        ok = ok and float(value).is_integer()
    key = f"{section}.{name}" if section else name
    _require(ok, f"{key}={value!r} must be {'an integer' if kind is int else 'a finite number'}")


# The shipped formulations' classes and their frames, so a mismatch is refused without importing torch
SHIPPED_FORMULATIONS = {"avalanche_pinn.models.formulations.EulerianFormulation": "eulerian",
                        "avalanche_pinn.models.formulations.FlowMapFormulation": "lagrangian"}


@dataclass
class ModelConfig:
    """`model.*`: the formulation and its network (paper section 3: fully connected tanh, Xavier-uniform weights,
    zero biases, inputs scaled to [-1, 1]). The group's files (conf/model/eulerian.yaml, flow_map.yaml) choose the
    formulation and set width and depth; the rest default here."""

    width: int
    depth: int  # hidden layers
    activation: str = "tanh"
    # output transform of h: none (1D, as in the paper) | softplus (2D, enforces h >= 0)
    h_transform: str = "none"
    # 2D output scaling: none (the paper: outputs in SI units) | scene (h = H0 out_h, u, v = sqrt(g_z H0) out_u,v, so
    # the network works with O(1) numbers and a dry h is reached at a moderate negative pre-activation)
    output_scaling: str = "none"
    # the initial condition built into the output: h = (1 - tau) h0 + tau N_h, u = tau N_u, tau = 1 - exp(-t /
    # hard_ic_time) (scene time units); the IC loss then disappears. false: the paper's soft IC loss
    hard_ic: bool = False
    h_bias_init: float = 0.0  # initial bias of the h output (0: the paper's zero biases; negative: start dry)
    hard_ic_time: float = 0.05
    # 2D piles with hard_ic (and the flow map): the cylinder's vertical wall smoothed over this width (m), h0 = H0 (1 +
    # tanh((R0 - r) / w)) / 2; the sharp wall has zero gradient wherever autograd sees it, so the network would feel
    # no pressure at the rim. 0: the sharp cylinder (strips ignore it: their parabola is continuous)
    hard_ic_edge_width: float = 0.0
    # t_c > 0: the network sees T(t) = t_max log(1 + t / t_c) / log(1 + t_max / t_c) instead of t (scene time units),
    # so a stiff early transient lasting a few t_c gets a fair share of the input range; 0: plain t (the paper)
    time_warp: float = 0.0
    # last layer's weights: xavier (the paper) | zero (start from rest, u = v = 0 and a uniform h, whatever the seed)
    output_init: str = "xavier"
    # eulerian: the network maps (x[, y], t) to (h, u[, v]) (the paper) | lagrangian (2D): it maps a column's label X
    # and t to its position Phi(X, t) (models/formulations.py; goes with data.collocation_region=labels)
    frame: str = "eulerian"
    # the formulation's class (models/formulations.py), which Hydra resolves; its `frame` must be model.frame
    _target_: str = "avalanche_pinn.models.formulations.EulerianFormulation"
    rim_feature: bool = True  # lagrangian piles: an input tanh((R0^2 - r^2) / (2 R0 w)) that resolves the rim
    # lagrangian: h = h0 / max(J, floor), and (floor - J)_+ / floor penalised (a fold, J <= 0, has no meaning)
    jacobian_floor: float = 0.05
    # lagrangian: t_r > 0 builds the release's pressure acceleration into the map, Phi += t^2 exp(-t / t_r) / 2
    # (-g_z grad h0), so the stiff initial rim acceleration is exact and the network learns the departure; 0: off
    release_time: float = 0.0

    def __post_init__(self):
        _number("model", "release_time", self.release_time)
        _require(self.release_time >= 0, f"model.release_time={self.release_time} must be >= 0 (0: off)")
        _require(self.frame in ("eulerian", "lagrangian"), f"model.frame={self.frame!r}: expected eulerian|lagrangian")
        shipped = SHIPPED_FORMULATIONS.get(self._target_)
        _require(shipped in (None, self.frame),
                 f"model.frame={self.frame} but model._target_ is the {shipped} formulation: choose the formulation "
                 "with model=eulerian|flow_map")
        _require(isinstance(self.rim_feature, bool), f"model.rim_feature={self.rim_feature!r} must be true or false")
        _number("model", "jacobian_floor", self.jacobian_floor)
        _require(0 < self.jacobian_floor < 1, f"model.jacobian_floor={self.jacobian_floor} must be in (0, 1)")
        _require(self.output_init in ("xavier", "zero"), f"model.output_init={self.output_init!r}: expected xavier|zero")
        _number("model", "hard_ic_time", self.hard_ic_time)
        _number("model", "h_bias_init", self.h_bias_init)
        _require(self.hard_ic_time > 0, f"model.hard_ic_time={self.hard_ic_time} must be > 0")
        _number("model", "hard_ic_edge_width", self.hard_ic_edge_width)
        _number("model", "time_warp", self.time_warp)
        _require(self.time_warp >= 0, f"model.time_warp={self.time_warp} must be >= 0 (0: off)")
        _require(self.hard_ic_edge_width >= 0, f"model.hard_ic_edge_width={self.hard_ic_edge_width} must be >= 0")
        _require(self.output_scaling in ("none", "scene"), f"model.output_scaling={self.output_scaling!r}: expected none|scene")
        for k in ("width", "depth"):
            _number("model", k, getattr(self, k), int)
            _require(getattr(self, k) >= 1, f"model.{k}={getattr(self, k)} must be a positive integer")
        _require(self.activation == "tanh", f"model.activation={self.activation!r}: only 'tanh' is implemented")
        _require(self.h_transform in ("none", "softplus"), f"model.h_transform={self.h_transform!r}: expected none|softplus")


@dataclass
class DataConfig:
    """`data.*`: the point sets, kept on the training device and resampled there (conf/data/*.yaml set the counts)."""

    n_collocation: int
    n_ic: int
    n_bc: int
    resample_every: int = 0  # new collocation points every this many steps (0: never, the paper's 1D setting)
    # collocation times: uniform | beta (Beta(a, b) on [0, t_max]) | mixed (half uniform, half Beta) | log (uniform in
    # log(1 + t / log_time_scale)) | log_mixed (half uniform, half log)
    time_distribution: str = "uniform"
    log_time_scale: float = 0.01  # scene time units (time_distribution=log, log_mixed)
    beta_a: float = 1.0
    beta_b: float = 3.0
    # sparse deposit data: a CSV (x, y, t, h in SI) or null for the case's points sampled from the reference
    observations: str | None = None
    # minimum-data study: N points per profile (centreline + cross-slope, final deposit); null: the case's points
    obs_per_profile: int | None = None
    # 2D: where collocation points go: domain (the paper: uniform over the ~99 % dry domain) | envelope (a share
    # envelope_fraction inside the reference's wetted space-time region dilated by envelope_margin_m, the rest
    # uniform) | kinematic (the same share inside a front-speed bound from the scene's parameters: no solution
    # needed, data/envelope.py) | labels (model.frame=lagrangian: the initial mass's labels)
    collocation_region: str = "domain"
    envelope_fraction: float = 0.9
    envelope_margin_m: float = 0.02
    ic_focus_fraction: float = 0.0  # 2D: share of IC points in a box of +-2 R0 around the initial mass (0: uniform)
    # the volume term's quadrature (loss.w_volume > 0): times per resample, midpoint grid nx x ny
    volume_times: int = 4
    volume_grid: tuple = (48, 32)
    # residual-based adaptive resampling (RAD, Wu et al. 2023): at each resample draw residual_pool candidates per
    # point and keep n_collocation with probability r^residual_k / mean + residual_c (r: the squared PDE residual as
    # the loss weights it); 0: off
    residual_pool: int = 0
    residual_k: float = 1.0
    residual_c: float = 1.0

    def __post_init__(self):
        _number("data", "volume_times", self.volume_times, int)
        _require(self.volume_times >= 1, f"data.volume_times={self.volume_times} must be >= 1")
        _number("data", "residual_pool", self.residual_pool, int)
        _require(self.residual_pool >= 0, f"data.residual_pool={self.residual_pool} must be >= 0 (0: off)")
        for k in ("residual_k", "residual_c"):
            _number("data", k, getattr(self, k))
            _require(getattr(self, k) >= 0, f"data.{k}={getattr(self, k)} must be >= 0")
        _require(self.residual_k > 0 or self.residual_c > 0, "data.residual_k and data.residual_c cannot both be 0")
        _require(self.collocation_region in ("domain", "envelope", "kinematic", "labels"),
                 f"data.collocation_region={self.collocation_region!r}: expected domain|envelope|kinematic|labels")
        for k in ("envelope_fraction", "ic_focus_fraction"):
            _number("data", k, getattr(self, k))
            _require(0 <= getattr(self, k) <= 1, f"data.{k}={getattr(self, k)} must be in [0, 1]")
        _number("data", "envelope_margin_m", self.envelope_margin_m)
        _require(self.envelope_margin_m >= 0, f"data.envelope_margin_m={self.envelope_margin_m} must be >= 0")
        if self.obs_per_profile is not None:
            _number("data", "obs_per_profile", self.obs_per_profile, int)
            _require(self.obs_per_profile >= 1, f"data.obs_per_profile={self.obs_per_profile} must be >= 1 (or null)")
        for k in ("n_collocation", "n_ic", "n_bc", "resample_every"):
            _number("data", k, getattr(self, k), int)
            _require(getattr(self, k) >= 0, f"data.{k}={getattr(self, k)} must be >= 0")
        _require(self.n_collocation >= 1, f"data.n_collocation={self.n_collocation} must be >= 1")
        _require(self.time_distribution in ("uniform", "beta", "mixed", "log", "log_mixed"),
                 f"data.time_distribution={self.time_distribution!r}: expected uniform|beta|mixed|log|log_mixed")
        _number("data", "log_time_scale", self.log_time_scale)
        _require(self.log_time_scale > 0, f"data.log_time_scale={self.log_time_scale} must be > 0")
        for k in ("beta_a", "beta_b"):
            _number("data", k, getattr(self, k))
            _require(getattr(self, k) > 0, f"data.{k}={getattr(self, k)} must be > 0")


@dataclass
class LossConfig:
    """`loss.*`: the weight of each named loss term (paper: all 1; a term whose weight is 0, or that the scene lacks,
    is never built) and the terms' settings."""

    w_pde: float = 1.0
    w_ic: float = 1.0
    w_bc: float = 1.0
    w_data: float = 0.0
    w_volume: float = 0.0  # 2D global volume: mean over a few times of ((V(t) - V0) / V0)^2 (0: off, the paper)
    # 2D: the volume term counts only the depth within the front-speed bound + 2 cm of the initial footprint
    # (scenes/geometry.py), so a film beyond it cannot stand in for mass the pile has lost
    volume_within_reach: bool = False
    # model.frame=lagrangian: each label's squared residual weighted (h0(X) / H0)^p, so columns count by their mass
    # rather than by their area in label space (0: off); the smoothed rim's thin tail is 40 % of a pile's labels and
    # 8 % of its mass
    mass_power: float = 0.0
    # model.frame=lagrangian with w_data > 0: the depth at an observation point is the mapped labels' volume summed
    # with a tent kernel of this half-width (in units of R0, a strip's half-width), the data term relative to H0
    data_kernel_width: float = 0.5

    def __post_init__(self):
        _require(isinstance(self.volume_within_reach, bool),
                 f"loss.volume_within_reach={self.volume_within_reach!r} must be true or false")
        for f in (f for f in dataclasses.fields(self) if f.type != "bool"):  # the numeric keys
            _number("loss", f.name, getattr(self, f.name))
            _require(getattr(self, f.name) >= 0, f"loss.{f.name}={getattr(self, f.name)} must be >= 0")


@dataclass
class OptimConfig:
    """`optim.*`: Adam, then (trainer.lbfgs_steps > 0) L-BFGS with a strong-Wolfe line search."""

    lr: float = 1e-3
    # none | plateau (ReduceLROnPlateau on the total loss) | exponential (to lr * final_lr_factor at the Adam end)
    scheduler: str = "none"
    plateau_factor: float = 0.5
    plateau_patience: int = 5000
    final_lr_factor: float = 0.1
    lbfgs_lr: float = 1.0
    lbfgs_history: int = 50
    # > 0: fresh collocation points every N L-BFGS steps (and its curvature history dropped), so a long L-BFGS stage
    # does not overfit one point set; 0: the points Adam ended with, fixed (the paper)
    lbfgs_resample_every: int = 0
    # exponential moving average of the weights over the Adam stage, scored in validation and adopted at its end (0: off)
    ema_decay: float = 0.0

    def __post_init__(self):
        _number("optim", "lr", self.lr)
        _require(self.lr > 0, f"optim.lr={self.lr} must be > 0")
        _require(self.scheduler in ("none", "plateau", "exponential"),
                 f"optim.scheduler={self.scheduler!r}: expected none|plateau|exponential")
        _number("optim", "final_lr_factor", self.final_lr_factor)
        _require(0 < self.final_lr_factor <= 1, f"optim.final_lr_factor={self.final_lr_factor} must be in (0, 1]")
        _number("optim", "plateau_factor", self.plateau_factor)
        _require(0 < self.plateau_factor < 1, f"optim.plateau_factor={self.plateau_factor} must be in (0, 1)")
        _number("optim", "plateau_patience", self.plateau_patience, int)
        _number("optim", "lbfgs_lr", self.lbfgs_lr)
        _require(self.lbfgs_lr > 0, f"optim.lbfgs_lr={self.lbfgs_lr} must be > 0")
        _number("optim", "lbfgs_history", self.lbfgs_history, int)
        _require(self.lbfgs_history >= 1, f"optim.lbfgs_history={self.lbfgs_history} must be >= 1")
        _number("optim", "ema_decay", self.ema_decay)
        _require(0 <= self.ema_decay < 1, f"optim.ema_decay={self.ema_decay} must be in [0, 1)")
        _number("optim", "lbfgs_resample_every", self.lbfgs_resample_every, int)
        _require(self.lbfgs_resample_every >= 0, f"optim.lbfgs_resample_every={self.lbfgs_resample_every} must be >= 0")


@dataclass
class TrainerConfig:
    """`trainer.*`: the budget and Lightning's Trainer settings. "epochs" = full-batch optimiser steps, as in the paper."""

    epochs: int
    lbfgs_steps: int = 0  # L-BFGS steps after the Adam epochs, in the same run (0: Adam only, the paper's 1D setting)
    # wall-clock limit, Lightning's DD:HH:MM:SS (null: none); a run stopped by it still evaluates and writes outputs
    max_time: str | None = None
    accelerator: str = "auto"
    devices: Any = 1
    strategy: str = "auto"  # auto | ddp (trainer=ddp)
    precision: Any = 32
    val_every: int = 1000  # steps between validations against the exact/reference solution (val/* in TensorBoard)
    ckpt_every: int = 1000  # steps between checkpoints (last.ckpt is always written at the end)
    log_every: int = 50
    progress_bar: bool = True
    # glibc (Linux): keep freed heap blocks for the next step instead of returning them to the OS (allocator.py; the
    # arithmetic is unchanged). Once set it holds for the rest of the process
    keep_freed_memory: bool = True

    def __post_init__(self):
        _require(isinstance(self.keep_freed_memory, bool),
                 f"trainer.keep_freed_memory={self.keep_freed_memory!r} must be true or false")
        for k in ("epochs", "val_every", "ckpt_every", "log_every"):
            _number("trainer", k, getattr(self, k), int)
            _require(getattr(self, k) >= 1, f"trainer.{k}={getattr(self, k)} must be >= 1")
        _number("trainer", "lbfgs_steps", self.lbfgs_steps, int)
        _require(self.lbfgs_steps >= 0, f"trainer.lbfgs_steps={self.lbfgs_steps} must be >= 0")
        if self.max_time is not None:
            parts = str(self.max_time).split(":")
            _require(len(parts) == 4 and all(p.isdigit() for p in parts),
                     f"trainer.max_time={self.max_time!r} must be DD:HH:MM:SS")


FRICTION_LAWS = ("regularized", "projection")


@dataclass
class PhysicsConfig:
    """`physics.*`: how residuals are computed (what they are lives in avalanche_pinn.physics)."""

    # per_flux (the paper: reverse-mode grad of each composite flux) | jacobian (reverse grads of the fields, fluxes'
    # derivatives by the chain rule) | forward (forward-mode tangents through the MLP: one backward in training)
    derivatives: str = "forward"
    sign_smoothing: float = 1e-3  # sgn(u) ~ u / sqrt(u^2 + w^2), where friction_direction = local
    # 2D: u/|U| ~ u / sqrt(u^2 + v^2 + w^2) with w = velocity_smoothing (m/s); sgn(u_y), sgn(v_x) with width
    # shear_smoothing (1/s)
    velocity_smoothing: float = 1e-3
    shear_smoothing: float = 1e-2
    # torch.compile the PDE loss (forward only): faster steps after tens of seconds of compilation
    # (results/derivatives/), worth it for long runs
    compile: bool = False
    # 2D basal friction: regularized (u/|U| as above; a deposit at rest feels none, so it must creep to be held) |
    # projection (Coulomb's law as the residual F - P_r(F + r U / w): exact rest allowed; physics/sh2d.py)
    friction_law: str = "regularized"

    def __post_init__(self):
        _require(self.friction_law in FRICTION_LAWS,
                 f"physics.friction_law={self.friction_law!r}: expected one of {', '.join(FRICTION_LAWS)}")
        _require(self.derivatives in STRATEGIES, f"physics.derivatives={self.derivatives!r}: expected one of {', '.join(STRATEGIES)}")
        _require(isinstance(self.compile, bool), f"physics.compile={self.compile!r} must be true or false")
        _require(not self.compile or self.derivatives == "forward",
                 f"physics.compile=true needs physics.derivatives=forward (got {self.derivatives}): torch.compile "
                 "cannot trace the double backward of the reverse-mode paths")
        _number("physics", "sign_smoothing", self.sign_smoothing)
        for k in ("sign_smoothing", "velocity_smoothing", "shear_smoothing"):
            _number("physics", k, getattr(self, k))
            _require(getattr(self, k) > 0, f"physics.{k}={getattr(self, k)} must be > 0")


@dataclass
class Case1DConfig:
    name: str
    kind: str
    coupling: str
    zeta_deg: float
    delta_deg: float
    eps: float
    x_min: float
    x_max: float
    t_max: float
    nondimensional: bool = True
    friction_direction: str = "downslope"
    g_model: str = "exact"
    prescribed_u: str = "extended"

    def __post_init__(self):
        from .scenes.sh1d import COUPLINGS

        _require(self.prescribed_u in ("extended", "support"), f"case.prescribed_u={self.prescribed_u!r}: expected extended|support")

        _require(self.coupling in COUPLINGS, f"case.coupling={self.coupling!r}: expected one of {', '.join(COUPLINGS)}")
        for k in ("zeta_deg", "delta_deg"):
            _number("case", k, getattr(self, k))
            _require(0 < getattr(self, k) < 90, f"case.{k}={getattr(self, k)} must be in (0, 90) degrees")
        for k in ("eps", "x_min", "x_max", "t_max"):
            _number("case", k, getattr(self, k))
        _require(self.eps > 0, f"case.eps={self.eps} must be > 0")
        _require(self.x_min < self.x_max, f"case.x_min={self.x_min} must be < case.x_max={self.x_max}")
        _require(self.t_max > 0, f"case.t_max={self.t_max} must be > 0")
        _require(self.x_min <= -1 and self.x_max >= 1, "the initial pile [-1, 1] must lie inside [case.x_min, case.x_max]")
        _require(self.friction_direction in ("downslope", "local"),
                 f"case.friction_direction={self.friction_direction!r}: expected downslope|local")
        _require(self.g_model in ("exact", "paper_fit"), f"case.g_model={self.g_model!r}: expected exact|paper_fit")


CASE_SCHEMAS = {"sh1d": Case1DConfig}

# The config groups whose defaults the dataclasses above are: each is stored in Hydra's ConfigStore as `<group>/schema`
# (src/hydra_plugins/avalanche_pinn_schemas registers them when Hydra starts), and every file of the group composes
# it first (`defaults: [schema, _self_]`) and states only what differs.
GROUP_SCHEMAS = {"model": ModelConfig, "data": DataConfig, "loss": LossConfig, "optim": OptimConfig,
                 "trainer": TrainerConfig, "physics": PhysicsConfig}


def schema_defaults(schema) -> dict:
    """A dataclass's defaults as a plain config node; "???" (OmegaConf's missing value) where a file must set it."""
    node = {}
    for f in dataclasses.fields(schema):
        value = f.default if f.default is not dataclasses.MISSING else "???"
        node[f.name] = list(value) if isinstance(value, tuple) else value
    return node


def register_schemas() -> None:
    """Store every group's defaults in Hydra's ConfigStore. The nodes are untyped: values are checked by validate(),
    which names the key in one line, rather than by OmegaConf's type conversion at composition."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for group, schema in GROUP_SCHEMAS.items():
        store.store(group=group, name="schema", node=schema_defaults(schema))
    # the scene kinds with a schema: a case file of that kind composes `base/<kind>` (package `case`) first
    for kind, schema in CASE_SCHEMAS.items():
        store.store(group="case/base", name=kind, node=schema_defaults(schema), package="case")


def _build(schema, section: str, node: dict):
    names = {f.name for f in dataclasses.fields(schema)}
    unknown = sorted(set(node) - names)
    _require(not unknown, f"unknown key(s) in {section}: {', '.join(unknown)} (known: {', '.join(sorted(names))})")
    missing = [f.name for f in dataclasses.fields(schema)
               if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and f.name not in node]
    _require(not missing, f"missing key(s) in {section}: {', '.join(missing)}")
    return schema(**node)


def _lagrangian_consistent(c: dict) -> None:
    """model.frame=lagrangian (models/flow_map.py) and the keys it cannot honour."""
    lagrangian = c["model"]["frame"] == "lagrangian"
    labels = c["data"]["collocation_region"] == "labels"
    _require(lagrangian == labels, "data.collocation_region=labels goes with model.frame=lagrangian (and only with it)")
    if not lagrangian:
        return
    kind = c["case"].get("kind")
    _require(kind in ("pile2d", "strip2d"), f"model.frame=lagrangian needs a 2D scene, got case.kind={kind!r}")
    _require(float(c["loss"]["w_data"]) == 0 or float(c["loss"]["data_kernel_width"]) > 0,
             "loss.data_kernel_width must be > 0 for deposit data in the Lagrangian frame (the mapped mass is read "
             "through a kernel of that half-width)")
    _require(kind != "pile2d" or float(c["model"]["hard_ic_edge_width"]) > 0,
             "model.frame=lagrangian on a pile needs model.hard_ic_edge_width > 0 (the sharp wall has no pressure gradient)")


def validate(cfg) -> None:
    """Raise ConfigError for the first invalid value of a composed config (an OmegaConf DictConfig or dict)."""
    from omegaconf import OmegaConf

    c = OmegaConf.to_container(cfg, resolve=True) if not isinstance(cfg, dict) else cfg
    _build(ModelConfig, "model", c["model"])
    _build(DataConfig, "data", c["data"])
    _build(LossConfig, "loss", c["loss"])
    _build(OptimConfig, "optim", c["optim"])
    _build(TrainerConfig, "trainer", c["trainer"])
    _build(PhysicsConfig, "physics", c["physics"])
    kind = c["case"].get("kind")
    _require(kind in CASE_SCHEMAS or kind in ("pile2d", "strip2d"),
             f"case.kind={kind!r} is not a known scene kind (known: sh1d, pile2d, strip2d)")
    if kind in CASE_SCHEMAS:
        _build(CASE_SCHEMAS[kind], "case", c["case"])
    else:  # 2D scenes validate themselves (one line naming the key) when built
        from .scenes.scene2d import build_scene2d

        try:
            build_scene2d(c["case"])
        except (ValueError, TypeError, KeyError) as err:
            raise ConfigError(str(err)) from None
        for k in ("dx", "cfl"):
            value = c.get("reference", {}).get(k)
            _number("reference", k, value)
        _require(c["reference"]["dx"] > 0, f"reference.dx={c['reference']['dx']} must be > 0")
        _require(0 < c["reference"]["cfl"] <= 1, f"reference.cfl={c['reference']['cfl']} must be in (0, 1]")
    _lagrangian_consistent(c)
    _number("", "seed", c.get("seed"), int)
    ev = c.get("evaluation", {})
    for k in ("nx", "nt"):
        _number("evaluation", k, ev.get(k), int)
        _require(ev.get(k) >= 2, f"evaluation.{k}={ev.get(k)} must be >= 2")
