"""Why the 2D PINN's loss minimum is not the reference's solution: two diagnostics on a pile (C4 by default).

    python -m avalanche_pinn.studies.diagnose2d yardstick [--run RUN_DIR]   # residuals.csv
    python -m avalanche_pinn.studies.diagnose2d fixed-point --seeds 0 1     # fixed_point.csv, fit.csv, gradients.csv
    python -m avalanche_pinn.studies.diagnose2d report                      # summary CSVs and report.md

1. The yardstick: the PINN's own residuals (physics/sh2d.py, Eulerian mass and x/y momentum, both friction laws;
   and the flow-map momentum balance of physics/lagrangian2d.py written with Eulerian derivatives) evaluated on the
   finite-volume reference's fields by central differences on its grid and (dense) snapshot times, and on a trained
   network's fields (by its exact derivatives, as the loss sees them, and by the same central differences). Each
   residual is taken per unit mass (momentum in g, mass in 1/s) and its RMS is weighted by the depth over the field's
   wet cells (h > H0 / 50), split by the reference's state at that cell and time (moving, at rest, dry).
2. The fixed-point test: the data_free preset's Eulerian network is fitted to the reference's h, u, v (supervised),
   then trained on the preset's physics loss alone (Adam, the preset's learning rate and decay) with one setting
   changed at a time; every `--every` steps the loss terms, the residual and the distance from the reference.

The reference only scores: nothing here feeds a preset.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd
import torch

from ..physics import sh2d
from ..physics.sh1d import smooth_sign

OUT = Path("results") / "diagnosis2d"
PRESET = "experiment=data_free"
# a reference with a snapshot every 10 ms (and five in the first 25 ms) instead of every 50 ms: central differences
# in time and the supervised fit need them (the solution is the same; only its output times differ)
DENSE_REFERENCE = ("reference.n_snapshots=96", "reference.snapshot_times=[0.0025,0.005,0.0075,0.015,0.025]")
# the times at which the residual tables are scored (the nearest dense snapshot)
TABLE_TIMES = (0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
WET_FRACTION = 1.0 / 50.0  # wet: h > H0 / 50
REST_SPEED = 1e-3  # m/s: a reference cell slower than this is at rest (the solver's deposits are exactly 0)
# the fixed-point test's changes, one at a time, as config overrides on top of the preset
SETTINGS: dict[str, tuple[str, ...]] = {
    "preset": (),
    "projection": ("physics.friction_law=projection",),
    "w_U_x10": ("physics.velocity_smoothing=0.01",),
    "no_volume": ("loss.w_volume=0",),
    "projection_no_volume": ("physics.friction_law=projection", "loss.w_volume=0"),
    "late_only": (),
    "projection_late_only": ("physics.friction_law=projection",),
    "projection_w_U_x10_late_only": ("physics.friction_law=projection", "physics.velocity_smoothing=0.01"),
}
# settings whose PDE term sees only the collocation points at t >= this (the reference's resting deposit): is it
# the late residual itself that moves the deposit, or the early collapse's through the shared weights?
POINTS_FROM = {"late_only": 0.47, "projection_late_only": 0.47, "projection_w_U_x10_late_only": 0.47}
EVAL_TIMES = (0.05, 0.1, 0.23, 0.47, 0.7, 0.95)  # the fixed-point test's scoring snapshots
LATE_TIME = 0.47  # from here the reference is at rest everywhere (its speed is exactly 0)
REGIONS = ("wet", "ref_moving", "ref_rest", "ref_dry")
TIME_WINDOWS = ((0.0, 0.05), (0.05, LATE_TIME), (LATE_TIME, math.inf))


# ------------------------------------------------------------------------------------------------------ config
def compose(overrides: Sequence[str] = ()):
    """The project's Hydra config as train.py composes it (conf/ at the repository root)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    conf = Path(__file__).resolve().parents[3] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides))


def dense_reference(case: str):
    """(scene, reference) of `case` with the dense snapshots (load_or_compute: cached after the first solve)."""
    from ..reference.api import load_or_compute
    from ..scenes import build_scene

    cfg = compose([PRESET, f"case={case}", *DENSE_REFERENCE])
    scene = build_scene(cfg.case)
    return scene, load_or_compute(scene, cfg.reference)


# ------------------------------------------------------------------------------------------------------ residuals
def grid_fields(h: np.ndarray, u: np.ndarray, v: np.ndarray, t: np.ndarray, x: np.ndarray, y: np.ndarray
                ) -> sh2d.Fields2D:
    """Fields2D (each (nt, nx, ny), float64 tensors) with first derivatives by second-order central differences
    (one-sided at the ends) on the grid of cell centres x, y and the times t."""
    out = {}
    for name, f in (("h", h), ("u", u), ("v", v)):
        d_t, d_x, d_y = np.gradient(np.asarray(f, dtype=float), t, x, y)
        out.update({name: f, f"{name}_t": d_t, f"{name}_x": d_x, f"{name}_y": d_y})
    return sh2d.Fields2D(**{k: torch.as_tensor(np.asarray(a, dtype=float)) for k, a in out.items()})


def flow_map_residual(f: sh2d.Fields2D, c: sh2d.Constants2D) -> tuple[torch.Tensor, torch.Tensor]:
    """physics/lagrangian2d.flow_map_residuals (x, y momentum, in g) with the column's acceleration and gradients
    written in Eulerian form: Phi_tt = DU/Dt = U_t + (U . grad) U, grad_x h from h itself. On a field whose mass
    balance holds exactly (h = h0 / J along its paths) this is the flow map's residual at the column that is there."""
    a_x = f.u_t + f.u * f.u_x + f.v * f.u_y
    a_y = f.v_t + f.u * f.v_x + f.v * f.v_y
    basal, internal = c.g_z * c.tan_delta, c.sin_phi * c.g_z
    need_x = c.g_x - c.g_z * f.h_x - internal * smooth_sign(f.u_y, c.shear_smoothing) * f.h_y - a_x
    need_y = c.g_y - c.g_z * f.h_y - internal * smooth_sign(f.v_x, c.shear_smoothing) * f.h_x - a_y
    if c.friction_law == "projection":
        r_x, r_y = sh2d.coulomb_natural_map(need_x, need_y, f.u, f.v, basal, c.velocity_smoothing)
    else:
        dir_x, dir_y = sh2d.basal_direction(f.u, f.v, c)
        r_x, r_y = basal * dir_x - need_x, basal * dir_y - need_y
    g = math.sqrt(c.g_x**2 + c.g_y**2 + c.g_z**2)
    return r_x / g, r_y / g


def per_unit_mass(f: sh2d.Fields2D, c: sh2d.Constants2D, frame: str) -> dict[str, np.ndarray]:
    """The residuals per unit mass: mass R_mass / h (1/s; Eulerian only), x, y momentum in g. Where h = 0 the
    Eulerian ones are 0/0; such cells are never wet, and are returned as 0."""
    g = math.sqrt(c.g_x**2 + c.g_y**2 + c.g_z**2)
    h = f.h
    safe = torch.where(h > 0, h, torch.ones_like(h))
    if frame == "eulerian":
        r = sh2d.residuals(f, c)
        out = {"mass": r["mass"] / safe, "x": r["x_momentum"] / (safe * g), "y": r["y_momentum"] / (safe * g)}
    elif frame == "flow_map":
        r_x, r_y = flow_map_residual(f, c)
        out = {"mass": torch.full_like(h, float("nan")), "x": r_x, "y": r_y}
    else:
        raise ValueError(f"frame {frame!r}: expected eulerian or flow_map")
    return {k: torch.where(h > 0, v, torch.zeros_like(v)).numpy() for k, v in out.items()}


def region_masks(h: np.ndarray, h_ref: np.ndarray, speed_ref: np.ndarray, H0: float) -> dict[str, np.ndarray]:
    """The field's wet cells, and those split by the reference's state there (moving, at rest, dry)."""
    wet = h > WET_FRACTION * H0
    ref_wet = h_ref > WET_FRACTION * H0
    return {"wet": wet, "ref_moving": wet & ref_wet & (speed_ref >= REST_SPEED),
            "ref_rest": wet & ref_wet & (speed_ref < REST_SPEED), "ref_dry": wet & ~ref_wet}


def weighted_rms(values: np.ndarray, weight: np.ndarray, mask: np.ndarray) -> float:
    """sqrt(sum w v^2 / sum w) over the mask (NaN on an empty mask)."""
    w = weight[mask]
    if w.size == 0 or w.sum() <= 0:
        return float("nan")
    return float(np.sqrt(np.sum(w * values[mask] ** 2) / np.sum(w)))


def residual_rows(label: str, operator: str, f: sh2d.Fields2D, t: np.ndarray, h_ref: np.ndarray,
                  speed_ref: np.ndarray, constants: dict[str, sh2d.Constants2D], H0: float,
                  times: Sequence[int] | None = None) -> list[dict]:
    """One row per snapshot index (all, or `times`), frame, friction law and region: the depth-weighted RMS of each
    residual per unit mass, the region's cell count and share of the field's wet volume."""
    rows = []
    h = f.h.numpy()
    for law, c in constants.items():
        for frame in ("eulerian", "flow_map"):
            res = per_unit_mass(f, c, frame)
            momentum = np.sqrt(res["x"] ** 2 + res["y"] ** 2)
            for k in (range(len(t)) if times is None else times):
                masks = region_masks(h[k], h_ref[k], speed_ref[k], H0)
                volume = float(h[k][masks["wet"]].sum())
                for region, mask in masks.items():
                    rows.append({
                        "field": label, "operator": operator, "frame": frame, "friction_law": law,
                        "t": round(float(t[k]), 6), "region": region, "cells": int(mask.sum()),
                        "volume_share": float(h[k][mask].sum() / volume) if volume > 0 else float("nan"),
                        "rms_mass_1_s": weighted_rms(res["mass"][k], h[k], mask),
                        "rms_x_g": weighted_rms(res["x"][k], h[k], mask),
                        "rms_y_g": weighted_rms(res["y"][k], h[k], mask),
                        "rms_momentum_g": weighted_rms(momentum[k], h[k], mask),
                        "max_momentum_g": float(momentum[k][mask].max()) if mask.any() else float("nan"),
                    })
    return rows


def law_constants(scene, physics_cfg) -> dict[str, sh2d.Constants2D]:
    """The preset's constants under each friction law."""
    w_u, w_s = float(physics_cfg["velocity_smoothing"]), float(physics_cfg["shear_smoothing"])
    return {law: sh2d.Constants2D.from_scene(scene, w_u, w_s, law) for law in ("regularized", "projection")}


def network_fields(net, x: np.ndarray, y: np.ndarray, t: np.ndarray, chunk: int = 32768) -> sh2d.Fields2D:
    """A network's (h, u, v) and exact first derivatives (forward tangents) at the grid's cell centres and times."""
    from ..models import derivatives

    param = next(net.parameters())
    xx, yy = np.meshgrid(x, y, indexing="ij")
    space = torch.as_tensor(np.stack([xx.ravel(), yy.ravel()], 1), dtype=param.dtype)
    names = list(vars(sh2d.Fields2D(*([None] * 12))).keys())
    parts: dict[str, list] = {k: [] for k in names}
    with torch.no_grad():
        for time_ in t:
            coords = torch.cat([space, torch.full_like(space[:, :1], float(time_))], 1)
            for part in coords.split(chunk):
                f = derivatives.fields_2d(net, part, "forward")
                for k in names:
                    parts[k].append(getattr(f, k).double())
    shape = (len(t), len(x), len(y))
    return sh2d.Fields2D(**{k: torch.cat(v).reshape(shape) for k, v in parts.items()})


CREEP_SPEEDS = (0.0, 1e-4, 3e-4, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.3)  # m/s


def creep_rows(ref, scene, physics_cfg, time_: float = 0.95) -> list[dict]:
    """The residual's landscape along a creep of the reference's resting deposit: at the snapshot nearest `time_`,
    every wet cell at rest is given the speed s along its driving force F = g h - g_z h grad h (uniform in time and
    space: no acceleration, no advection), and the momentum residual per unit mass is scored for each friction law and
    velocity_smoothing w_U (the preset's and 10x): how much a lower speed lowers the loss, and so what pulls a creeping
    deposit to rest."""
    k = ref.snapshot(time_)
    f = grid_fields(ref.h, ref.u, ref.v, ref.t, ref.x, ref.y)
    h, h_x, h_y = f.h[k], f.h_x[k], f.h_y[k]
    rest = (ref.h[k] > WET_FRACTION * scene.H0) & (np.hypot(ref.u[k], ref.v[k]) < REST_SPEED)
    w_u = float(physics_cfg["velocity_smoothing"])
    rows = []
    zero = torch.zeros_like(h)
    for law in ("regularized", "projection"):
        for smoothing in (w_u, 10 * w_u):
            c = sh2d.Constants2D.from_scene(scene, smoothing, float(physics_cfg["shear_smoothing"]), law)
            force_x, force_y = c.g_x * h - c.g_z * h * h_x, c.g_y * h - c.g_z * h * h_y
            norm = torch.sqrt(force_x**2 + force_y**2).clamp_min(1e-30)
            for speed in CREEP_SPEEDS:
                u, v = speed * force_x / norm, speed * force_y / norm
                moved = sh2d.Fields2D(h, u, v, h_x, h_y, zero, zero, zero, zero, zero, zero, zero)
                # per unit mass along the path (Du/Dt = 0 here); the conservative form would add the creep's own
                # momentum flux h_x u^2 / h, which a steady creep balances by its mass flux
                res = per_unit_mass(moved, c, "flow_map")
                momentum = np.sqrt(res["x"] ** 2 + res["y"] ** 2)
                rows.append({"t": round(float(ref.t[k]), 6), "friction_law": law, "velocity_smoothing": smoothing,
                             "creep_speed_m_s": speed, "cells": int(rest.sum()),
                             "rms_momentum_g": weighted_rms(momentum, h.numpy(), rest),
                             "max_momentum_g": float(momentum[rest].max())})
    return rows


def yardstick(case: str, run_dir: Path | None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """residuals.csv (and creep.csv, creep_rows): the reference by central differences; with a run, the network by its exact derivatives and by
    the same central differences on the reference's grid and dense snapshot times."""
    scene, ref = dense_reference(case)
    cfg = compose([PRESET, f"case={case}"])
    constants = law_constants(scene, cfg.physics)
    speed_ref = np.hypot(ref.u, ref.v)
    at = sorted({ref.snapshot(time_) for time_ in TABLE_TIMES})
    f_ref = grid_fields(ref.h, ref.u, ref.v, ref.t, ref.x, ref.y)
    rows = residual_rows("reference", "central_differences", f_ref, ref.t, ref.h, speed_ref, constants, scene.H0, at)
    if run_dir is not None:
        from ..evaluation.evaluate2d import predict_on_grid
        from ..pipeline import load_run

        run_cfg, module, _ = load_run(run_dir)
        net = module.net.eval()
        label = f"pinn:{run_cfg.get('experiment_name', '') or Path(run_dir).name}"
        f_net = network_fields(net, ref.x, ref.y, ref.t[at])
        rows += residual_rows(label, "exact_derivatives", f_net, ref.t[at], ref.h[at], speed_ref[at], constants,
                              scene.H0)
        grid = predict_on_grid(net, ref.x, ref.y, ref.t)
        f_fd = grid_fields(grid["h"], grid["u"], grid["v"], ref.t, ref.x, ref.y)
        rows += residual_rows(label, "central_differences", f_fd, ref.t, ref.h, speed_ref, constants, scene.H0, at)
    frame = pd.DataFrame(rows)
    frame.insert(0, "case", case)
    creep = pd.DataFrame(creep_rows(ref, scene, cfg.physics))
    creep.insert(0, "case", case)
    return frame, creep


# ------------------------------------------------------------------------------------------------------ fixed point
def distance_to_reference(net, ref, scene, constants: sh2d.Constants2D, stride: int = 2) -> dict[str, float]:
    """The network's distance from the reference at EVAL_TIMES on every `stride`-th cell: mean IoU, mean relative
    depth L1 (sum |h - h_ref| / sum h_ref), the mass-weighted speed where the reference is at rest (t >= LATE_TIME),
    and the depth-weighted RMS momentum residual per unit mass (in g, exact derivatives, `constants`' law) over its
    wet cells where the reference moves and where it is at rest."""
    idx = sorted({ref.snapshot(time_) for time_ in EVAL_TIMES})
    x, y = ref.x[::stride], ref.y[::stride]
    h_ref = ref.h[idx][:, ::stride, ::stride]
    speed_ref = np.hypot(ref.u, ref.v)[idx][:, ::stride, ::stride]
    f = network_fields(net, x, y, ref.t[idx])
    h, speed = f.h.numpy(), np.hypot(f.u.numpy(), f.v.numpy())
    threshold = scene.wet_threshold
    wet, wet_ref = h > threshold, h_ref > threshold
    iou = [(a & b).sum() / max((a | b).sum(), 1) for a, b in zip(wet, wet_ref)]
    l1 = [np.abs(a - b).sum() / b.sum() for a, b in zip(h, h_ref)]
    late = ref.t[idx] >= LATE_TIME - 1e-9
    rest = (h_ref > WET_FRACTION * scene.H0) & (speed_ref < REST_SPEED) & late[:, None, None]
    res = per_unit_mass(f, constants, "eulerian")
    momentum = np.sqrt(res["x"] ** 2 + res["y"] ** 2)
    masks = region_masks(h, h_ref, speed_ref, scene.H0)
    return {"iou_mean": float(np.mean(iou)), "depth_l1_rel": float(np.mean(l1)),
            "speed_at_ref_rest_m_s": float((h * speed)[rest].sum() / max(h[rest].sum(), 1e-30)),
            "rms_momentum_ref_moving_g": weighted_rms(momentum, h, masks["ref_moving"]),
            "rms_momentum_ref_rest_g": weighted_rms(momentum, h, masks["ref_rest"]),
            "rms_mass_wet_1_s": weighted_rms(res["mass"], h, masks["wet"])}


def build(case: str, seed: int, overrides: Sequence[str], ref):
    """(cfg, scene, module, datamodule) of the preset with overrides, points drawn from the seed."""
    import lightning as L

    from ..models.pinn_module import PINNModule
    from ..pipeline import build_datamodule
    from ..scenes import build_scene

    cfg = compose([PRESET, f"case={case}", f"seed={seed}", *overrides])
    scene = build_scene(cfg.case)
    L.seed_everything(seed, verbose=False)
    dm = build_datamodule(cfg, scene, ref, None)
    dm.setup()
    module = PINNModule(scene, cfg.model, cfg.physics, cfg.loss, cfg.optim, int(cfg.trainer.epochs))
    module.volume_cell_area = dm.volume_cell_area
    return cfg, scene, module, dm


def fit_to_reference(net, ref, scene, steps: int, batch: int, seed: int, lr: float = 1e-3) -> list[dict]:
    """Supervised fit of (h, u, v) to the reference at every cell and dense snapshot: mean squared error of h / H0
    and of u, v over sqrt(g_z H0), Adam with a cosine decay to lr / 10. Returns the loss every steps // 20."""
    xx, yy = np.meshgrid(ref.x, ref.y, indexing="ij")
    space = np.stack([xx.ravel(), yy.ravel()], 1)
    coords = torch.as_tensor(np.concatenate([np.concatenate([space, np.full((len(space), 1), time_)], 1)
                                             for time_ in ref.t]), dtype=torch.float32)
    scale = torch.tensor([scene.H0, math.sqrt(scene.g_z * scene.H0), math.sqrt(scene.g_z * scene.H0)])
    target = torch.as_tensor(np.stack([ref.h.ravel(), ref.u.ravel(), ref.v.ravel()], 1), dtype=torch.float32) / scale
    generator = torch.Generator().manual_seed(seed)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps, eta_min=lr / 10)
    history = []
    for step in range(steps):
        pick = torch.randint(len(coords), (batch,), generator=generator)
        loss = (net(coords[pick]) / scale - target[pick]).square().mean(0)
        opt.zero_grad(set_to_none=True)
        loss.sum().backward()
        opt.step()
        sched.step()
        if step % max(1, steps // 20) == 0 or step == steps - 1:
            loss = loss.detach()
            history.append({"step": step, "loss_h": float(loss[0]), "loss_u": float(loss[1]), "loss_v": float(loss[2])})
    return history


def pde_by_window(module, coords: torch.Tensor) -> dict[str, float]:
    """The pde term's share from each collocation-time window (its mean squared residual = the sum of the shares)."""
    with torch.no_grad():
        pointwise = module._weighted(module._pde_pointwise(coords), coords)
    t = coords[:, -1]
    total = float(pointwise.mean())
    out = {}
    for lo, hi in TIME_WINDOWS:
        inside = (t >= lo) & (t < hi)
        name = f"pde_share_t{lo:g}_{'end' if math.isinf(hi) else f'{hi:g}'}"
        out[name] = float(pointwise[inside].sum() / pointwise.numel()) / total if total > 0 else float("nan")
    return out


def late_points(points, t_from: float):
    """A copy of the point sets with only the collocation points at t >= t_from."""
    late = copy.copy(points)
    late.collocation = points.collocation[points.collocation[:, -1] >= t_from]
    return late


def term_gradients(module, points) -> list[dict]:
    """Each active loss term's (weighted) gradient norm in the parameters, and its cosine with the total's."""
    grads = {}
    for name, value in module.loss_terms(points).items():
        module.net.zero_grad(set_to_none=True)
        (module.weights[name] * value).backward()
        grads[name] = torch.cat([p.grad.reshape(-1) for p in module.net.parameters() if p.grad is not None]).clone()
    module.net.zero_grad(set_to_none=True)
    total = sum(grads.values())
    return [{"term": k, "grad_norm": float(g.norm()),
             "cos_with_total": float(torch.dot(g, total) / (g.norm() * total.norm()).clamp_min(1e-30))}
            for k, g in grads.items()]


def fitted_state(case: str, seed: int, fit_steps: int, fit_batch: int, extra: Sequence[str], ref,
                 cache: Path | None = None) -> tuple[dict, list[dict], float]:
    """(state dict, fit history, fit seconds) of the preset's network fitted to the reference from the seed. With a
    cache folder, a fit of the same case, seed, steps, batch and overrides is read from there (the fit is
    deterministic on one thread: the same weights; its seconds are those it took when it ran) or written there."""
    path = None
    if cache is not None:
        tag = "_".join(e.replace("=", "-").replace("/", "-") for e in extra)
        path = Path(cache) / f"fit_{case}_seed{seed}_{fit_steps}x{fit_batch}{'_' + tag if tag else ''}.pt"
        if path.is_file():
            saved = torch.load(path, weights_only=False)
            return saved["state"], saved["history"], float(saved["fit_time_s"])
    _, scene, base, _ = build(case, seed, tuple(extra), ref)
    torch.manual_seed(seed)
    started = time.perf_counter()
    fit = fit_to_reference(base.net, ref, scene, fit_steps, fit_batch, seed)
    fit_time = time.perf_counter() - started
    state = copy.deepcopy(base.net.state_dict())
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"state": state, "history": fit, "fit_time_s": fit_time}, path)
    return state, fit, fit_time


def fixed_point(case: str, seeds: Sequence[int], settings: Sequence[str], fit_steps: int, fit_batch: int,
                steps: int, every: int, extra: Sequence[str] = (), log=print, fit_cache: Path | None = None
                ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """fixed_point.csv (per seed, setting and record step), fit.csv, gradients.csv (at the fitted state)."""
    _, ref = dense_reference(case)
    records, fits, gradients = [], [], []
    for seed in seeds:
        fitted, fit, fit_time = fitted_state(case, seed, fit_steps, fit_batch, extra, ref, fit_cache)
        fits += [{"seed": seed, **row} for row in fit]
        log(f"seed {seed}: fitted in {fit_time:.0f} s (loss h {fit[-1]['loss_h']:.2e}, u {fit[-1]['loss_u']:.2e})")
        for setting in settings:
            cfg, scene, module, dm = build(case, seed, (*extra, *SETTINGS[setting]), ref)
            module.net.load_state_dict(fitted)
            opt = torch.optim.Adam(module.net.parameters(), lr=float(cfg.optim.lr))
            # the preset's exponential decay (lr -> lr * final_lr_factor over its epochs), from its first step
            gamma = float(cfg.optim.final_lr_factor) ** (1.0 / int(cfg.trainer.epochs))
            sched = torch.optim.lr_scheduler.ExponentialLR(opt, gamma)
            started = time.perf_counter()
            t_from = POINTS_FROM.get(setting)
            points = late_points(dm.points, t_from) if t_from is not None else dm.points
            gradients += [{"seed": seed, "setting": setting, **row} for row in term_gradients(module, points)]
            for step in range(steps + 1):
                if dm.maybe_resample(step) and t_from is not None:
                    points = late_points(dm.points, t_from)
                elif t_from is None:
                    points = dm.points
                terms = module.loss_terms(points)
                loss = module.total_loss(terms)
                if step % every == 0 or step == steps:
                    row = {"seed": seed, "setting": setting, "step": step, "fit_time_s": round(fit_time, 1),
                           "train_time_s": round(time.perf_counter() - started, 1), "loss": float(loss),
                           **{f"loss_{k}": float(v) for k, v in terms.items()},
                           "n_collocation": int(len(points.collocation)),
                           **pde_by_window(module, points.collocation),
                           **distance_to_reference(module.net, ref, scene, module.constants)}
                    records.append(row)
                    log(f"  {setting} step {step}: loss {row['loss']:.3e} IoU {row['iou_mean']:.3f} "
                        f"L1 {row['depth_l1_rel']:.3f} rest speed {row['speed_at_ref_rest_m_s']:.4f} "
                        f"rest residual {row['rms_momentum_ref_rest_g']:.3f} g")
                if step == steps:
                    break
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
    add = lambda frame: frame.assign(case=case) if len(frame) else frame
    return add(pd.DataFrame(records)), add(pd.DataFrame(fits)), add(pd.DataFrame(gradients))


# ------------------------------------------------------------------------------------------------------ runs
SCORED_METRICS = ("train_time_s", "iou_mean", "iou_final", "rmse_h_global_m", "rmse_h_at_points_final_m",
                  "volume_ratio_min", "h_max_final_m", "holdout_loss", "holdout_loss_pde")


def score_runs(case: str, run_dirs: Sequence[Path], label: str) -> pd.DataFrame:
    """One row per finished train.py run of `case`: its metrics.json scalars (SCORED_METRICS) and its distance from
    the reference as the fixed-point test measures it (distance_to_reference, with the run's own friction law):
    the speed where the reference is at rest, the relative depth L1, the residual at rest."""
    from ..evaluation.run_folders import run_overrides
    from ..pipeline import load_run

    _, ref = dense_reference(case)
    rows = []
    for run_dir in run_dirs:
        run_cfg, module, _ = load_run(run_dir)
        metrics = json.loads((Path(run_dir) / "metrics.json").read_text())
        row = {"label": label, "run_dir": str(run_dir), "seed": int(run_cfg.seed),
               "overrides": " ".join(run_overrides(run_dir)),
               **{k: metrics.get(k, float("nan")) for k in SCORED_METRICS}}
        distance = distance_to_reference(module.net.eval(), ref, module.scene, module.constants)
        row.update({f"fp_{k}": v for k, v in distance.items()})
        rows.append(row)
    frame = pd.DataFrame(rows)
    frame.insert(0, "case", case)
    return frame


# ------------------------------------------------------------------------------------------------------ report
def summaries(out: Path) -> dict[str, pd.DataFrame]:
    """The report's tables, derived from the raw CSVs that exist in `out`."""
    tables = {}
    if (out / "residuals.csv").is_file():
        r = pd.read_csv(out / "residuals.csv")
        keep = r[(r.region != "ref_dry") & (r.region != "wet")]
        grouped = []
        # the collapse (under-resolved by the reference's 10 ms snapshots), the runout, the deposit at rest
        for phase, lo, hi in (("t <= 0.05 s", 0.0, 0.05 + 1e-9), ("0.05 < t < 0.47 s", 0.05 + 1e-9, LATE_TIME - 1e-9),
                              ("t >= 0.47 s", LATE_TIME - 1e-9, math.inf)):
            part = keep[(keep.t >= lo) & (keep.t < hi)]
            g = part.groupby(["field", "operator", "frame", "friction_law", "region"], sort=False).agg(
                snapshots=("t", "nunique"), rms_momentum_g=("rms_momentum_g", "mean"),
                max_momentum_g=("max_momentum_g", "max"), rms_mass_1_s=("rms_mass_1_s", "mean"),
                volume_share=("volume_share", "mean")).reset_index()
            grouped.append(g.assign(phase=phase))
        tables["residual_summary.csv"] = pd.concat(grouped, ignore_index=True)
    if (out / "creep.csv").is_file():
        c = pd.read_csv(out / "creep.csv")
        c["law"] = c.friction_law + ", w_U = " + c.velocity_smoothing.map(lambda w: f"{w:g}") + " m/s"
        tables["creep_summary.csv"] = c.pivot_table(index="creep_speed_m_s", columns="law", values="rms_momentum_g",
                                                    sort=False).reset_index()
    if (out / "fixed_point.csv").is_file():
        f = pd.read_csv(out / "fixed_point.csv")
        first = f[f.step == 0].set_index(["setting", "seed"])
        last = f.loc[f.groupby(["setting", "seed"]).step.idxmax()].set_index(["setting", "seed"])
        cols = ["iou_mean", "depth_l1_rel", "speed_at_ref_rest_m_s", "rms_momentum_ref_rest_g",
                "rms_momentum_ref_moving_g", "loss_pde"]
        rows = []
        for key in last.index:
            row = {"setting": key[0], "seed": key[1], "steps": int(last.loc[key, "step"])}
            for c in cols:
                row[f"{c}_start"], row[f"{c}_end"] = first.loc[key, c], last.loc[key, c]
            row["loss_start"], row["loss_end"] = first.loc[key, "loss"], last.loc[key, "loss"]
            rows.append(row)
        tables["fixed_point_summary.csv"] = pd.DataFrame(rows)
    return tables


def manifest(out: Path, provenance: dict) -> dict:
    """manifest.json: the studies format (studies/manifest.py), so `make report` renders the same report.md."""
    pct = {"scale": 100, "fmt": ".1f"}
    tables = []
    if (out / "residual_summary.csv").is_file():
        tables.append({
            "csv": "residual_summary.csv", "kind": "rows",
            "title": "The reference and the trained PINN under the PINN's residual (depth-weighted RMS per unit mass, "
                     "mean over the snapshots of each phase)",
            "query": "operator != 'central_differences' or field == 'reference'",
            "columns": ["phase", "field", "frame", "friction_law",
                        {"col": "region", "header": "cells (reference's state)"},
                        {"col": "snapshots", "header": "snapshots"},
                        {"col": "volume_share", "header": "share of the wet volume (%)", **pct},
                        {"col": "rms_momentum_g", "header": "RMS momentum (g)", "fmt": ".3f"},
                        {"col": "max_momentum_g", "header": "max momentum (g)", "fmt": ".2f"},
                        {"col": "rms_mass_1_s", "header": "RMS mass (1/s)", "fmt": ".2f"}],
            "note": "Reference: central differences on its 5 mm grid and 10 ms snapshots. PINN: its exact derivatives "
                    "at the same cells and times (what its loss sees); the same central differences on the PINN's "
                    "fields are in residual_summary.csv (operator central_differences). Each field is scored over its "
                    "own wet cells (h > H0/50), split by whether the reference moves there (speed >= 1 mm/s).",
            **provenance.get("yardstick", {})})
    if (out / "creep_summary.csv").is_file():
        laws = [c for c in pd.read_csv(out / "creep_summary.csv").columns if c != "creep_speed_m_s"]
        tables.append({
            "csv": "creep_summary.csv", "kind": "rows",
            "title": "The residual along a creep of the reference's resting deposit (t = 0.95 s; RMS momentum per unit "
                     "mass over the cells at rest, in g)",
            "columns": [{"col": "creep_speed_m_s", "header": "creep speed (m/s)", "fmt": "g"},
                        *({"col": law, "fmt": ".4f"} for law in laws)],
            "note": "Every resting wet cell given the speed s along its own driving force g h - g_z h grad h, uniform "
                    "and steady (no acceleration), scored per unit mass along the path (creep.csv).",
            **provenance.get("yardstick", {})})
    if (out / "fixed_point_summary.csv").is_file():
        tables.append({
            "csv": "fixed_point_summary.csv", "kind": "rows",
            "title": "Fixed-point test: fitted to the reference, then the physics loss alone (start -> end)",
            "sort": ["setting", "seed"],
            "columns": ["setting", {"col": "seed", "fmt": ".0f"}, {"col": "steps", "fmt": ".0f"},
                        {"col": "iou_mean_start", "header": "IoU start (%)", **pct},
                        {"col": "iou_mean_end", "header": "IoU end (%)", **pct},
                        {"col": "depth_l1_rel_start", "header": "depth L1 start (%)", **pct},
                        {"col": "depth_l1_rel_end", "header": "depth L1 end (%)", **pct},
                        {"col": "speed_at_ref_rest_m_s_start", "header": "speed at ref. rest start (m/s)", "fmt": ".4f"},
                        {"col": "speed_at_ref_rest_m_s_end", "header": "speed at ref. rest end (m/s)", "fmt": ".4f"},
                        {"col": "rms_momentum_ref_rest_g_start", "header": "rest residual start (g)", "fmt": ".3f"},
                        {"col": "rms_momentum_ref_rest_g_end", "header": "rest residual end (g)", "fmt": ".3f"},
                        {"col": "loss_pde_start", "header": "loss_pde start", "fmt": ".3g"},
                        {"col": "loss_pde_end", "header": "loss_pde end", "fmt": ".3g"}],
            "note": "Distances at t = 0.05, 0.1, 0.23, 0.47, 0.7, 0.95 s on every second cell; speed where the reference "
                    "is at rest: t >= 0.47 s, mass-weighted; rest residual: RMS momentum residual per unit mass "
                    "(the setting's own friction law, exact derivatives) over cells where the reference is at rest. "
                    "Every 25-step record is in fixed_point.csv; the loss terms' gradients at the fitted state in "
                    "gradients.csv.",
            **provenance.get("fixed_point", {})})
    if (out / "gradients.csv").is_file():
        tables.append({
            "csv": "gradients.csv", "kind": "rows", "sort": ["setting", "seed"],
            "title": "The loss terms' gradients at the fitted state (before the first physics step)",
            "columns": ["setting", {"col": "seed", "fmt": ".0f"}, "term",
                        {"col": "grad_norm", "header": "norm of the weighted gradient", "fmt": ".3g"},
                        {"col": "cos_with_total", "header": "cosine with the total", "fmt": ".2f"}],
            **provenance.get("fixed_point", {})})
    if (out / "scratch.csv").is_file():
        tables.append({
            "csv": "scratch.csv", "kind": "rows", "sort": ["label", "seed"],
            "title": "Trained from scratch (train.py, C4): the run's own metrics and its distance from the reference",
            "columns": ["label", {"col": "seed", "fmt": ".0f"},
                        {"col": "train_time_s", "header": "training (s)", "fmt": ".0f"},
                        {"col": "iou_mean", "header": "mean IoU (%)", **pct},
                        {"col": "rmse_h_global_m", "header": "global RMSE (mm)", "scale": 1000, "fmt": ".2f"},
                        {"col": "volume_ratio_min", "header": "V/V0 min", "fmt": ".3f"},
                        {"col": "holdout_loss", "header": "holdout_loss", "fmt": ".3f"},
                        {"col": "fp_depth_l1_rel", "header": "depth L1 (%)", **pct},
                        {"col": "fp_speed_at_ref_rest_m_s", "header": "speed at ref. rest (m/s)", "fmt": ".3f"},
                        {"col": "fp_rms_momentum_ref_rest_g", "header": "rest residual (g)", "fmt": ".3f"}],
            "note": "mean IoU, RMSE, V/V0 and holdout_loss from the run's metrics.json (the 96-snapshot scoring of "
                    "train.py); depth L1, speed where the reference is at rest (t >= 0.47 s, mass-weighted) and the "
                    "rest residual (the run's own friction law and w_U) as the fixed-point test measures them "
                    "(`diagnose2d score`). holdout_loss compares runs of one friction law only: the projection's "
                    "residual is another function.",
            **provenance.get("score", {})})
    missing = []
    if (out / "fixed_point.csv").is_file():
        done = set(pd.read_csv(out / "fixed_point.csv").setting)
        missing = [{"what": f"fixed-point test, setting {name}",
                    "command": f"python -m avalanche_pinn.studies.diagnose2d fixed-point --seeds 0 --settings {name}"}
                   for name in SETTINGS if name not in done]
    return {"title": "2D diagnosis: is the reference's solution a minimum of the PINN's loss? (C4)",
            **({"not_yet_run": missing} if missing else {}),
            "description": "Generated by `python -m avalanche_pinn.studies.diagnose2d report`; docs/diagnosis-2d.md "
                           "reads it. The reference only scores. The PINN scored by `yardstick --run` is a run of "
                           "`python train.py experiment=data_free seed=0` (its folder given as --run).",
            "machine": provenance.get("machine", ""), "tables": tables}


def report(out: Path) -> str:
    """Write the summary CSVs, manifest.json and report.md of `out` (from its raw CSVs); returns report.md's text."""
    from .. import io
    from . import report as studies_report

    for name, frame in summaries(out).items():
        io.write_csv(out / name, frame)
    provenance_path = out / "provenance.json"
    provenance = json.loads(provenance_path.read_text()) if provenance_path.is_file() else {}
    io.write_json(out / "manifest.json", manifest(out, provenance))
    text = studies_report.render(out, out.parent)
    io.write_text(out / "report.md", text)
    return text


def record_provenance(out: Path, key: str, command: str, seeds: Sequence[int]) -> None:
    """provenance.json[key]: commit, command, seeds and machine of a measurement (the manifest's per-table keys)."""
    from .. import io
    from ..provenance import cpu_name
    from .manifest import git_commit

    path = out / "provenance.json"
    data = json.loads(path.read_text()) if path.is_file() else {}
    machine = f"{cpu_name()}, {torch.get_num_threads()} torch thread(s), {platform.machine()}"
    old = data.get(key, {})
    # a later invocation (more seeds) adds its command and seeds to the earlier ones'
    commands = [c for c in str(old.get("command", "")).split("; ") if c and c != command] + [command]
    seeds = sorted(set(old.get("seeds", [])) | set(seeds))
    data[key] = {"commit": git_commit(), "command": "; ".join(commands), "seeds": seeds, "machine": machine}
    data["machine"] = machine
    io.write_json(path, data)


# ------------------------------------------------------------------------------------------------------ CLI
def merge_rows(path: Path, new: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame:
    """new, with the rows of the CSV at path whose keys new does not have (nothing there: new itself)."""
    if not path.is_file() or not len(new):
        return new
    old = pd.read_csv(path)
    replaced = old.set_index(list(keys)).index.isin(new.set_index(list(keys)).index)
    return pd.concat([old[~replaced], new], ignore_index=True)


def _fail(message: str) -> int:
    print(f"error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    y = sub.add_parser("yardstick", help="the residuals of the reference (and of a trained run) per unit mass")
    y.add_argument("--run", help="a finished 2D Eulerian train.py run folder to score beside the reference")
    fp = sub.add_parser("fixed-point", help="fit to the reference, then train on the physics loss alone")
    fp.add_argument("--seeds", type=int, nargs="+", default=[0])
    fp.add_argument("--settings", nargs="+", default=list(SETTINGS), help=f"of: {', '.join(SETTINGS)} (default: all)")
    fp.add_argument("--fit-cache", help="a folder where each seed's fitted weights are kept and read back (the fit "
                                        "is deterministic; it then runs once per seed)")
    fp.add_argument("--fit-steps", type=int, default=5000)
    fp.add_argument("--fit-batch", type=int, default=8192)
    fp.add_argument("--steps", type=int, default=300)
    fp.add_argument("--every", type=int, default=25)
    fp.add_argument("--collocation", type=int, default=0, help="collocation points (default: the preset's); debugging")
    sc = sub.add_parser("score", help="finished train.py runs of the case: metrics and distance from the reference")
    sc.add_argument("--runs", nargs="+", required=True, help="run folders (each with checkpoints/last.ckpt)")
    sc.add_argument("--label", required=True, help="what the runs are (a row label: the preset and overrides)")
    sc.add_argument("--csv", default="scratch.csv", help="the CSV in --out the rows are merged into (default scratch.csv)")
    sub.add_parser("report", help="summary CSVs, manifest.json and report.md from the CSVs in --out")
    for p in (y, fp, sc, sub.choices["report"]):
        p.add_argument("--case", default="c4", help="a 2D case (default c4)")
        p.add_argument("--out", default=str(OUT), help=f"output folder (default {OUT})")
    args = parser.parse_args(argv)
    out = Path(args.out)
    # every input checked before any work
    if not (Path("conf") / "case" / f"{args.case}.yaml").is_file() and not (
            Path(__file__).resolve().parents[3] / "conf" / "case" / f"{args.case}.yaml").is_file():
        return _fail(f"--case {args.case}: no such case file conf/case/{args.case}.yaml")
    if args.command == "yardstick":
        run = Path(args.run) if args.run else None
        if run is not None and not (run / "checkpoints" / "last.ckpt").is_file():
            return _fail(f"--run {run}: no checkpoints/last.ckpt (a finished train.py run folder)")
        if run is not None:
            frame_cfg = (run / ".hydra" / "config.yaml")
            if not frame_cfg.is_file() or "frame: lagrangian" in frame_cfg.read_text():
                return _fail(f"--run {run}: needs an Eulerian run with its .hydra/config.yaml")
    if args.command == "fixed-point":
        unknown = [s for s in args.settings if s not in SETTINGS]
        if unknown:
            return _fail(f"--settings {' '.join(unknown)}: expected of {', '.join(SETTINGS)}")
        if min(args.fit_steps, args.fit_batch, args.steps, args.every) < 1 or args.collocation < 0:
            return _fail("--fit-steps, --fit-batch, --steps and --every must be >= 1, --collocation >= 0")
    if args.command == "score":
        missing = [r for r in args.runs if not (Path(r) / "checkpoints" / "last.ckpt").is_file()
                   or not (Path(r) / "metrics.json").is_file()]
        if missing:
            return _fail(f"--runs {' '.join(missing)}: no checkpoints/last.ckpt or metrics.json (finished runs)")
    if args.command == "report" and not out.is_dir():
        return _fail(f"--out {out}: no such folder")
    torch.set_num_threads(1)
    out.mkdir(parents=True, exist_ok=True)
    from .. import io

    command = "python -m avalanche_pinn.studies.diagnose2d " + shlex.join(argv if argv is not None else sys.argv[1:])
    if args.command == "yardstick":
        frame, creep = yardstick(args.case, Path(args.run) if args.run else None)
        io.write_csv(out / "residuals.csv", frame)
        io.write_csv(out / "creep.csv", creep)
        record_provenance(out, "yardstick", command, [])
    elif args.command == "fixed-point":
        records, fits, gradients = fixed_point(args.case, args.seeds, args.settings, args.fit_steps, args.fit_batch,
                                               args.steps, args.every,
                                               [f"data.n_collocation={args.collocation}"] if args.collocation else [],
                                               fit_cache=Path(args.fit_cache) if args.fit_cache else None)
        # rows of other seeds / settings already there are kept (seeds run one invocation at a time)
        for name, frame, keys in (("fixed_point.csv", records, ["seed", "setting"]), ("fit.csv", fits, ["seed"]),
                                  ("gradients.csv", gradients, ["seed", "setting"])):
            io.write_csv(out / name, merge_rows(out / name, frame, keys))
        record_provenance(out, "fixed_point", command, args.seeds)
    elif args.command == "score":
        frame = score_runs(args.case, [Path(r) for r in args.runs], args.label)
        io.write_csv(out / args.csv, merge_rows(out / args.csv, frame, ["label", "seed"]))
        record_provenance(out, "score", command, sorted(set(int(s) for s in frame.seed)))
        print(frame.drop(columns=["run_dir", "overrides"]).to_string())
    else:
        report(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
