"""Numeric config checks that run before any work: every number a run reads is a number, finite, and in range.

`check_config_values(cfg)` refuses, with one `ConfigError` line naming the key:
- a string (or boolean) where a number is expected (`model.hard_ic_time=abc`), anywhere in the numeric keys of
  model / data / loss / optim / trainer / physics (the fields config.py's dataclasses declare as int or float),
  case (the scene's own list, scenes.sh1d / scenes.scene2d), reference (ReferenceSettings) and evaluation;
- NaN or an infinity in any of them, and in any other float of those groups (`optim.lr=inf`, `loss.w_pde=nan`): a
  non-finite value passes `x > 0`-style checks and only shows up later as a non-finite loss that names no key;
- `seed` outside [0, 2**32) (numpy's and Lightning's seed range);
- a network or a reference grid whose memory estimate exceeds the machine's memory (`model.width=200000`,
  `reference.dx=1e-5`): one line with the estimate instead of a MemoryError or the OOM killer minutes in.
The range checks of single keys (lr > 0, 0 < cfl <= 1, ...) stay in config.validate and ReferenceSettings; the
physical ranges of the scene's numbers in scenes/checks.py. Imports no torch: it runs in a second.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

from .config import ConfigError

SEED_LIMIT = 2**32
NUMERIC_TYPES = {"int", "float", "int | None", "float | None", "Optional[int]", "Optional[float]"}
# config group -> the name of its dataclass in config.py (looked up by name: the set of fields may change)
GROUP_SCHEMAS = {"model": "ModelConfig", "data": "DataConfig", "loss": "LossConfig", "optim": "OptimConfig",
                 "trainer": "TrainerConfig", "physics": "PhysicsConfig"}
# bytes per float32 parameter while training: the weights, their gradient and Adam's two moments
BYTES_PER_PARAMETER = 4 * 4
# activations kept per point, layer and unit for the residual's derivatives (value plus ~7 derivative directions,
# forward and saved for backward): a rough lower bound, so a refusal is certain to be right
ACTIVATION_COPIES = 8


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_number(key: str, value: Any, integer: bool = False, nullable: bool = False) -> None:
    if value is None and nullable:
        return
    if not _is_number(value):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{key} must be {kind}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{key} must be a finite number, got {value}")
    if integer and not float(value).is_integer():
        raise ConfigError(f"{key} must be an integer, got {value!r}")


def _schema_fields(schema_name: str) -> dict[str, tuple[bool, bool]]:
    """{field: (integer, nullable)} of the numeric fields of config.<schema_name> (empty if it is gone)."""
    from . import config

    schema = getattr(config, schema_name, None)
    if schema is None or not dataclasses.is_dataclass(schema):
        return {}
    out = {}
    for f in dataclasses.fields(schema):
        kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
        if kind in NUMERIC_TYPES:
            out[f.name] = (kind.startswith(("int", "Optional[int")), "None" in kind)
    return out


def _finite_leaves(prefix: str, node: Any) -> None:
    """NaN / inf anywhere under `node` (lists included)."""
    if isinstance(node, dict):
        for k, v in node.items():
            _finite_leaves(f"{prefix}.{k}", v)
    elif isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            _finite_leaves(f"{prefix}[{i}]", v)
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"{prefix} must be a finite number, got {node}")


def _case_keys(case: dict) -> tuple[str, ...]:
    if case.get("kind") == "sh1d":
        from .scenes.sh1d import NUMERIC_KEYS
    else:
        from .scenes.scene2d import NUMERIC_KEYS
    return NUMERIC_KEYS


def _reference_fields() -> dict[str, tuple[bool, bool]]:
    from .reference.settings import ReferenceSettings

    out = {}
    for f in dataclasses.fields(ReferenceSettings):
        if f.type in NUMERIC_TYPES:
            out[f.name] = (f.type.startswith("int"), "None" in f.type)
    return out


def network_bytes(width: float, depth: float, n_points: float, n_inputs: int = 3, n_outputs: int = 3,
                  lbfgs_history: int = 0) -> float:
    """A lower bound on a training run's memory (bytes): parameters with their gradient and Adam state, L-BFGS's
    curvature pairs, and the activations of every point through every layer for the residual's derivatives."""
    params = (n_inputs + 1) * width + max(depth - 1, 0) * (width + 1) * width + (width + 1) * n_outputs
    return (BYTES_PER_PARAMETER * params + 4 * 2 * lbfgs_history * params
            + 4 * ACTIVATION_COPIES * n_points * width * depth)


def check_sizes(c: dict, reference_only: bool = False) -> None:
    """Refuse (ConfigError with the estimate) a network or a reference grid larger than the machine's memory."""
    from .reference.settings import check_size, grid_bytes

    case = c.get("case", {})
    ref = c.get("reference", {}) or {}
    try:
        if case.get("kind") in ("pile2d", "strip2d") and _is_number(ref.get("dx")) and ref["dx"] > 0:
            nx = (float(case["x_max"]) - float(case["x_min"])) / ref["dx"]
            ny = (float(case["y_max"]) - float(case["y_min"])) / ref["dx"]
            n_t = float(ref.get("n_snapshots") or 2) + len(case.get("profile_times_s") or []) \
                + len(case.get("contour_times_s") or []) + len(ref.get("snapshot_times") or [])
            check_size(f"reference.dx={ref['dx']} over the domain (case.x_min/x_max, case.y_min/y_max): a {nx:.4g} x "
                       f"{ny:.4g} grid with {n_t:.4g} snapshots (reference.n_snapshots and the case's times)",
                       grid_bytes((nx + 4) * (ny + 4), n_t, 3), "a larger reference.dx or a smaller domain")
        elif case.get("kind") == "sh1d" and _is_number(ref.get("dx_1d")) and ref["dx_1d"] > 0:
            nx = (float(case["x_max"]) - float(case["x_min"])) / ref["dx_1d"]
            n_t = float(ref.get("n_snapshots") or 2) + len(ref.get("snapshot_times") or [])
            check_size(f"reference.dx_1d={ref['dx_1d']} over case.x_min/x_max: {nx:.4g} cells with {n_t:.4g} "
                       "snapshots (reference.n_snapshots)", grid_bytes(nx + 4, n_t, 2),
                       "a larger reference.dx_1d or a smaller domain")
        if reference_only:
            return
        model, data = c.get("model", {}), c.get("data", {})
        width, depth = model.get("width"), model.get("depth")
        if _is_number(width) and _is_number(depth):
            n_points = sum(float(data.get(k) or 0) for k in ("n_collocation", "n_ic", "n_bc") if _is_number(data.get(k)))
            history = int(c.get("optim", {}).get("lbfgs_history") or 0) if int(c.get("trainer", {}).get(
                "lbfgs_steps") or 0) > 0 else 0
            check_size(f"model.width={width:g} x model.depth={depth:g} on {n_points:.4g} points (data.n_collocation "
                       "+ n_ic + n_bc)",
                       network_bytes(float(width), float(depth), n_points, lbfgs_history=history),
                       "a smaller model.width / model.depth or fewer data.n_collocation points")
    except ValueError as err:
        raise ConfigError(str(err)) from None


def check_config_values(cfg: Any, reference_only: bool = False) -> None:
    """Raise ConfigError (one line naming the key) for the first numeric value that is not a finite number of the
    right kind, a seed out of range, or a size beyond the machine's memory. `reference_only`: reference.py's config
    (case, reference; no network, no seed)."""
    from omegaconf import OmegaConf

    c = cfg if isinstance(cfg, dict) else OmegaConf.to_container(cfg, resolve=True)
    groups = () if reference_only else GROUP_SCHEMAS
    for group in groups:
        node = c.get(group)
        if not isinstance(node, dict):
            continue
        for name, (integer, nullable) in _schema_fields(GROUP_SCHEMAS[group]).items():
            if name in node:
                _check_number(f"{group}.{name}", node[name], integer, nullable)
        _finite_leaves(group, node)
    case = c.get("case")
    if isinstance(case, dict):
        for name in _case_keys(case):
            if name in case:
                _check_number(f"case.{name}", case[name], nullable=name == "mass_kg")
        for name in ("profile_times_s", "contour_times_s"):
            for i, t in enumerate(case.get(name) or []):
                _check_number(f"case.{name}[{i}]", t)
        _finite_leaves("case", case)
    ref = c.get("reference")
    if isinstance(ref, dict):
        for name, (integer, nullable) in _reference_fields().items():
            if name in ref:
                _check_number(f"reference.{name}", ref[name], integer, nullable)
        _finite_leaves("reference", ref)
    if not reference_only:
        seed = c.get("seed")
        _check_number("seed", seed, integer=True)
        if not 0 <= seed < SEED_LIMIT:
            raise ConfigError(f"seed={seed} must be in [0, 2**32) (numpy and torch seed range)")
        ev = c.get("evaluation")
        if isinstance(ev, dict):
            for name in ("nx", "nt"):
                if name in ev:
                    _check_number(f"evaluation.{name}", ev[name], integer=True)
            for i, t in enumerate(ev.get("profile_times") or []):
                _check_number(f"evaluation.profile_times[{i}]", t)
    check_sizes(c, reference_only=reference_only)
