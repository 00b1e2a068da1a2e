"""The `calibrate.*` settings, validated before any solve (bad input: ValueError with one line)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

# calibratable parameters: config name -> the case key it replaces (angles in degrees)
PARAMS = ("delta_deg", "phi_deg")
ENGINES = ("fv", "pinn")
DESIGNS = ("sobol", "lhs")


def compose_calibrate(overrides: list, check: bool = False) -> Any:
    """calibrate.py's config (conf/calibrate.yaml) with these overrides, for the calibration's study scripts; an
    override Hydra cannot compose is a ValueError of one line. check: also everything calibrate.py checks before a
    solve (run.prepare: the calibrate, case and reference values)."""
    from pathlib import Path

    from hydra import compose, initialize_config_dir

    conf = Path(__file__).resolve().parents[3] / "conf"
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose(config_name="calibrate", overrides=overrides)
    except Exception as e:  # hydra's override, missing-config and composition errors
        raise ValueError(f"overrides {overrides}: {str(e).splitlines()[0]}") from None
    if check:
        from .run import prepare

        prepare(cfg)
    return cfg


def _plain(node: Any) -> Any:
    try:
        from omegaconf import DictConfig, ListConfig, OmegaConf

        if isinstance(node, (DictConfig, ListConfig)):
            return OmegaConf.to_container(node, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    return node


@dataclass(frozen=True)
class CalibrationSpec:
    params: tuple  # names from PARAMS, in order
    bounds: dict  # name -> (lo, hi) in degrees
    engine: str = "fv"
    noise_mm: float = 1.0  # Gaussian noise sigma of depth observations (mm)
    footprint_sigma_m: float = 0.005  # sigma of footprint lengths (m); area sigma = this x the perimeter
    area_sigma_m2: float = 0.002  # sigma of a wetted-area observation (m^2)
    design: str = "sobol"
    n_design: int = 32
    workers: int = 2
    seed: int = 0
    n_walkers: int = 32
    n_steps: int = 1500
    n_burn: int = 500
    profile_points: int = 81
    fd_step_deg: float = 0.5
    crb: bool = True
    max_components: int = 12
    emulator_param_scale: bool = True  # the angles' leave-one-out factor on the emulator's variance (surrogate.py)
    sensitivity_n: int = 256
    identifiable_max_fraction: float = 0.6
    # the second, sequential stage: solves around the first posterior, a local emulator there (run.refine_box)
    refine: Any = "auto"  # True | False | "auto": two stages, except one stage of map_design runs for a deposit map
    map_design: int = 64  # refine=auto with a deposit map among the observations: one stage of this many runs
    refine_points: int = 3  # space-filling solves in the box, beside the estimate and its +-fd_step neighbours
    refine_min_points: int = 8  # the local emulator's least design size (nearest first-stage runs fill it)
    refine_quantile: float = 0.005  # the box spans the first posterior's [q, 1 - q] quantiles ...
    refine_pad: float = 0.25  # ... widened by this share of that span on each side
    # after a one-stage posterior: Gauss-Newton on the solver's own values from its estimate, Laplace posterior
    gauss_newton: Any = False  # True | False | "auto": for a deposit map with noise > 0 (docs/calibration.md)
    gauss_newton_iter: int = 4  # at most this many steps (one solve each) after the slopes' 2 x params solves
    extra: dict = field(default_factory=dict)

    def lo_hi(self) -> tuple[list, list]:
        return [self.bounds[p][0] for p in self.params], [self.bounds[p][1] for p in self.params]


def _num(cfg: dict, key: str, default: Any, kind=float) -> Any:
    v = cfg.get(key, default)
    if v is None:
        v = default
    try:
        out = kind(v)
    except (TypeError, ValueError):
        raise ValueError(f"calibrate.{key}={v!r} is not a number")
    if isinstance(out, float) and not math.isfinite(out):
        raise ValueError(f"calibrate.{key}={v!r} is not finite")
    return out


def _auto_bool(key: str, v: Any) -> Any:
    if isinstance(v, bool):
        return v
    t = str(v).strip().lower()
    if t in ("auto", "true", "false"):
        return {"auto": "auto", "true": True, "false": False}[t]
    raise ValueError(f"calibrate.{key}={v!r}; expected true, false or auto")



def uses_gauss_newton(spec: "CalibrationSpec", blocks=()) -> bool:
    """Whether a one-stage calibration ends with Gauss-Newton on the solver: gauss_newton=true, or auto with a
    deposit map among the observations and every block's noise > 0 (a map's 38,400 values pin the angles far below
    what an emulator over the bounds resolves; exact data have no Laplace width)."""
    if spec.gauss_newton == "auto":
        return any(getattr(b, "kind", None) == "map" for b in blocks) and all(b.noise > 0 for b in blocks)
    return bool(spec.gauss_newton)


def two_stages(spec: "CalibrationSpec", blocks=()) -> bool:
    """Whether the calibration runs the second stage: refine=true, or refine=auto and no deposit map among the
    observations (a map's 38,400 values need the one-stage design of map_design runs: docs/calibration.md)."""
    if spec.refine == "auto":
        return not any(getattr(b, "kind", None) == "map" for b in blocks)
    return bool(spec.refine)


def spec_from_config(node: Any, params: Any = None) -> CalibrationSpec:
    """A validated spec from a `calibrate` config node (dict-like); `params` overrides calibrate.params."""
    cfg = dict(_plain(node) or {})
    raw = params if params is not None else cfg.get("params")
    raw = _plain(raw)
    if raw is None or isinstance(raw, str):
        raw = [] if raw is None else [s for s in raw.strip("[] ").split(",") if s.strip()]
    names = tuple(str(p).strip() for p in raw)
    if not names:
        raise ValueError(f"calibrate.params is empty; choose from {', '.join(PARAMS)}")
    for p in names:
        if p not in PARAMS:
            raise ValueError(f"calibrate.params: unknown parameter {p!r}; choose from {', '.join(PARAMS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"calibrate.params lists a parameter twice: {list(names)}")
    bounds_cfg = dict(cfg.get("bounds") or {})
    bounds = {}
    for p in names:
        b = bounds_cfg.get(p)
        if b is None or len(b) != 2:
            raise ValueError(f"calibrate.bounds.{p} must be [lo, hi] in degrees, got {b!r}")
        try:
            lo, hi = float(b[0]), float(b[1])
        except (TypeError, ValueError):
            raise ValueError(f"calibrate.bounds.{p}={b!r} is not a pair of numbers")
        if not (math.isfinite(lo) and math.isfinite(hi)) or not hi > lo:
            raise ValueError(f"calibrate.bounds.{p}=[{b[0]}, {b[1]}] is empty or inverted (need lo < hi)")
        if lo <= 0.0 or hi >= 90.0:
            raise ValueError(f"calibrate.bounds.{p}=[{lo}, {hi}] must lie inside (0, 90) degrees")
        bounds[p] = (lo, hi)
    engine = str(cfg.get("engine", "fv"))
    if engine not in ENGINES:
        raise ValueError(f"calibrate.engine={engine!r}; expected one of {', '.join(ENGINES)}")
    design = str(cfg.get("design", "sobol"))
    if design not in DESIGNS:
        raise ValueError(f"calibrate.design={design!r}; expected one of {', '.join(DESIGNS)}")
    spec = CalibrationSpec(
        params=names,
        bounds=bounds,
        engine=engine,
        noise_mm=_num(cfg, "noise_mm", 1.0),
        footprint_sigma_m=_num(cfg, "footprint_sigma_m", 0.005),
        area_sigma_m2=_num(cfg, "area_sigma_m2", 0.002),
        design=design,
        n_design=_num(cfg, "n_design", 32, int),
        workers=_num(cfg, "workers", 2, int),
        seed=_num(cfg, "seed", 0, int),
        n_walkers=_num(cfg, "n_walkers", 32, int),
        n_steps=_num(cfg, "n_steps", 1500, int),
        n_burn=_num(cfg, "n_burn", 500, int),
        profile_points=_num(cfg, "profile_points", 81, int),
        fd_step_deg=_num(cfg, "fd_step_deg", 0.5),
        crb=bool(cfg.get("crb", True)),
        max_components=_num(cfg, "max_components", 12, int),
        emulator_param_scale=bool(cfg.get("emulator_param_scale", True)),
        sensitivity_n=_num(cfg, "sensitivity_n", 256, int),
        identifiable_max_fraction=_num(cfg, "identifiable_max_fraction", 0.6),
        refine=_auto_bool("refine", cfg.get("refine", "auto")),
        map_design=_num(cfg, "map_design", 64, int),
        refine_points=_num(cfg, "refine_points", 3, int),
        refine_min_points=_num(cfg, "refine_min_points", 8, int),
        refine_quantile=_num(cfg, "refine_quantile", 0.005),
        refine_pad=_num(cfg, "refine_pad", 0.25),
        gauss_newton=_auto_bool("gauss_newton", cfg.get("gauss_newton", False)),
        gauss_newton_iter=_num(cfg, "gauss_newton_iter", 4, int),
        extra={"pinn": dict(cfg.get("pinn") or {})},
    )
    if spec.noise_mm < 0:
        raise ValueError(f"calibrate.noise_mm must be >= 0, got {spec.noise_mm}")
    if spec.footprint_sigma_m <= 0 or spec.area_sigma_m2 <= 0:
        raise ValueError("calibrate.footprint_sigma_m and calibrate.area_sigma_m2 must be > 0")
    if spec.n_design < 4 * len(names):
        raise ValueError(f"calibrate.n_design={spec.n_design} is too small for {len(names)} parameter(s) "
                         f"(need >= {4 * len(names)})")
    if spec.workers < 1:
        raise ValueError(f"calibrate.workers must be >= 1, got {spec.workers}")
    if spec.n_walkers < 2 * len(names) + 2 or spec.n_steps <= spec.n_burn or spec.n_burn < 0:
        raise ValueError("calibrate: need n_walkers >= 2 x params + 2 and 0 <= n_burn < n_steps")
    if spec.fd_step_deg <= 0 or spec.profile_points < 5:
        raise ValueError("calibrate: fd_step_deg must be > 0 and profile_points >= 5")
    if not 0 < spec.identifiable_max_fraction <= 1:
        raise ValueError("calibrate.identifiable_max_fraction must be in (0, 1]")
    if spec.map_design < 4 * len(names):
        raise ValueError(f"calibrate.map_design={spec.map_design} is too small (need >= {4 * len(names)})")
    if spec.refine_points < 0 or spec.refine_min_points < 2 * len(names) + 2:
        raise ValueError(f"calibrate: refine_points must be >= 0 and refine_min_points >= {2 * len(names) + 2}")
    if spec.gauss_newton_iter < 0:
        raise ValueError(f"calibrate.gauss_newton_iter must be >= 0, got {spec.gauss_newton_iter}")
    if not 0 < spec.refine_quantile < 0.5 or spec.refine_pad < 0:
        raise ValueError("calibrate: refine_quantile must be in (0, 0.5) and refine_pad >= 0")
    return spec
