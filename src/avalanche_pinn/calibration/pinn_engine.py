"""Engine `pinn`: the friction angles as trainable parameters of the 2D PINN with the deposit-data loss (the paper's
framework turned inverse), the uncertainty from an ensemble of seeds.

    python calibrate.py case=c4 calibrate.engine=pinn calibrate.params=[delta_deg] data.observations=deposit.csv

Each member trains the preset `calibrate.pinn.preset` (default `lagrangian_data`, the best data-assisted one: the
flow map with the P1-P10 depth loss) on the observed points, with tan(delta) (and sin(phi)) computed from a trainable
parameter instead of the case's value: angle = lo + (hi - lo) sigmoid(s) inside the bounds, started at the case's
value, moved by Adam at its own learning rate (`calibrate.pinn.lr`) after `warmup_steps` steps with the angle fixed.
The PDE residual is the only loss term that depends on the angle, so the data pull the network's deposit and the
physics pull the angle towards the one under which that deposit is a solution. A member's value is the angle's mean
over the last `average_last` share of the steps (it moves with each new point set, like the network's weights).

Ensemble of the seeds `calibrate.pinn.seeds`: the estimate is the members' mean; the 90 % interval is the Student-t
prediction interval of one more member, mean +- t_{0.95, n-1} sd sqrt(1 + 1/n). It measures how far the training's
randomness (initial weights, collocation points) moves the answer, not the data's noise: the data enter once.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

from .spec import _plain, spec_from_config

ROOT = Path(__file__).resolve().parents[3]
PINN_DEFAULTS = {"preset": "lagrangian_data", "seeds": [0, 1, 2, 3, 4], "lr": 0.01, "warmup_steps": 150,
                 "average_last": 0.1, "overrides": [], "threads": 1}


def pinn_settings(spec) -> dict:
    s = dict(PINN_DEFAULTS)
    s.update({k: v for k, v in (spec.extra.get("pinn") or {}).items() if v is not None})
    try:
        s["seeds"] = [int(v) for v in (s["seeds"] if isinstance(s["seeds"], (list, tuple)) else [s["seeds"]])]
        s["lr"], s["average_last"] = float(s["lr"]), float(s["average_last"])
        s["warmup_steps"], s["threads"] = int(s["warmup_steps"]), int(s["threads"])
    except (TypeError, ValueError):
        raise ValueError(f"calibrate.pinn: seeds, lr, warmup_steps, average_last, threads must be numbers, got {s}")
    if not s["seeds"] or len(set(s["seeds"])) != len(s["seeds"]):
        raise ValueError(f"calibrate.pinn.seeds must be distinct seeds, got {s['seeds']}")
    if s["lr"] <= 0 or not 0 < s["average_last"] <= 1 or s["warmup_steps"] < 0 or s["threads"] < 1:
        raise ValueError("calibrate.pinn: need lr > 0, 0 < average_last <= 1, warmup_steps >= 0, threads >= 1")
    s["overrides"] = [str(o) for o in (s["overrides"] or [])]
    return s


# ---- the module ----------------------------------------------------------------------------------------------------
def _inverse_module_class():
    import torch
    from torch import nn

    from ..models.pinn_module import PINNModule

    class InversePINNModule(PINNModule):
        """PINNModule whose friction angles are parameters: tan(delta), sin(phi) of the formulation's constants are
        recomputed from them at every loss evaluation (a graph to the angle), the rest of the module unchanged."""

        def __init__(self, *args, params=("delta_deg",), bounds=None, init=None, angle_lr: float = 0.01,
                     warmup_steps: int = 0, **kwargs) -> None:
            super().__init__(*args, **kwargs)
            self.angle_names = tuple(params)
            lo = torch.tensor([float(bounds[p][0]) for p in self.angle_names], dtype=torch.float64)
            hi = torch.tensor([float(bounds[p][1]) for p in self.angle_names], dtype=torch.float64)
            u = (torch.tensor([float(init[p]) for p in self.angle_names], dtype=torch.float64) - lo) / (hi - lo)
            u = u.clamp(1e-4, 1 - 1e-4)
            self.register_buffer("angle_lo", lo.float())
            self.register_buffer("angle_hi", hi.float())
            self.angle_raw = nn.Parameter(torch.log(u / (1 - u)).float())
            self.angle_lr = float(angle_lr)
            self.warmup_steps = int(warmup_steps)
            self._fixed_constants = self.formulation.constants
            self.angle_history: list = []  # (step, angles in degrees) after every optimiser step

        def angles_deg(self) -> "torch.Tensor":
            return self.angle_lo + (self.angle_hi - self.angle_lo) * torch.sigmoid(self.angle_raw)

        def current_constants(self):
            a = torch.deg2rad(self.angles_deg())
            kw = {}
            for i, name in enumerate(self.angle_names):
                if name == "delta_deg":
                    kw["tan_delta"] = torch.tan(a[i])
                elif name == "phi_deg":
                    kw["sin_phi"] = torch.sin(a[i])
            return dataclasses.replace(self._fixed_constants, **kw)

        def _use_angles(self) -> None:
            self.formulation.constants = self.current_constants()
            self.constants = self.formulation.constants

        def residuals(self, coords):
            self._use_angles()
            return super().residuals(coords)

        def loss_terms(self, points):
            self._use_angles()
            return super().loss_terms(points)

        def on_train_batch_start(self, batch, batch_idx) -> None:
            super().on_train_batch_start(batch, batch_idx)
            self.angle_raw.requires_grad_(self.global_step >= self.warmup_steps)

        def training_step(self, batch, batch_idx):
            out = super().training_step(batch, batch_idx)
            self.angle_history.append((int(self.global_step), self.angles_deg().detach().double().tolist()))
            return out

        def configure_optimizers(self):
            res = super().configure_optimizers()
            optimizers = res[0] if isinstance(res, tuple) else res
            optimizers[0].add_param_group({"params": [self.angle_raw], "lr": self.angle_lr})
            return res

    return InversePINNModule


def build_inverse_module(train_cfg, scene, params, bounds, init, angle_lr: float, warmup_steps: int):
    cls = _inverse_module_class()
    return cls(scene, train_cfg.model, train_cfg.physics, train_cfg.loss, train_cfg.optim, int(train_cfg.trainer.epochs),
               params=params, bounds=bounds, init=init, angle_lr=angle_lr, warmup_steps=warmup_steps)


# ---- configuration -------------------------------------------------------------------------------------------------
def training_config(case_node: Any, preset: str, overrides: list):
    """The training config of `experiment=<preset>` for the case (train.py's composition), the case node replaced
    by the calibration's own (its command-line changes kept)."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf, open_dict

    case = _plain(case_node)
    ov = [f"case={case.get('name')}", f"experiment={preset}"] + list(overrides)
    try:
        if GlobalHydra.instance().is_initialized():
            cfg = compose(config_name="config", overrides=ov)
        else:
            with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
                cfg = compose(config_name="config", overrides=ov)
    except Exception as e:  # hydra's MissingConfigException, override parse errors
        msg = " ".join(str(e).split())[:200]
        raise ValueError(f"calibrate.pinn: cannot compose the training config ({' '.join(ov)}): {msg}")
    with open_dict(cfg):
        cfg.case = OmegaConf.create(case)
    if cfg.model.frame != "lagrangian" and float(cfg.loss.w_data) <= 0:
        raise ValueError(f"calibrate.pinn.preset={preset}: its data loss weight is 0 (loss.w_data)")
    if float(cfg.loss.w_data) <= 0:
        raise ValueError(f"calibrate.pinn.preset={preset}: loss.w_data must be > 0 (the deposit data drive it)")
    if int(cfg.trainer.lbfgs_steps) > 0:
        raise ValueError(f"calibrate.pinn.preset={preset}: trainer.lbfgs_steps={cfg.trainer.lbfgs_steps}; the angles "
                         "train with Adam only (L-BFGS takes one parameter group): set trainer.lbfgs_steps=0")
    return cfg


def prepare_pinn(cfg: Any) -> dict:
    """Everything checked before any training (ValueError, one line)."""
    from .run import prepare

    p = prepare(cfg)  # spec, case, grid, observation files
    spec = p["spec"]
    settings = pinn_settings(spec)
    if p["case"].get("kind") != "pile2d":
        raise ValueError(f"calibrate.engine=pinn: case {p['case'].get('name')} is not a pile (kind pile2d)")
    for b in p["blocks"]:
        if b.kind != "points":
            raise ValueError(f"calibrate.engine=pinn fits depth points (x,y,t,h CSV) only; {b.name} is a {b.kind}")
    train_cfg = training_config(cfg.case, settings["preset"], settings["overrides"])
    return {**p, "settings": settings, "train_cfg": train_cfg}


# ---- one member -----------------------------------------------------------------------------------------------------
def train_member(args: tuple) -> dict:
    """Train one seed; returns its angle trajectory, its value, its fitted depths at the points and its wall time."""
    import lightning as L
    import torch
    from omegaconf import OmegaConf

    from ..pipeline import build_datamodule, quiet_lightning
    from ..scenes import build_scene

    cfg_plain, seed, table, params, bounds, init, settings = args
    torch.set_num_threads(int(settings["threads"]))
    t0 = time.perf_counter()
    cfg = OmegaConf.create(cfg_plain)
    cfg.seed = int(seed)
    scene = build_scene(cfg.case)
    quiet_lightning()
    L.seed_everything(int(seed), workers=True, verbose=False)
    steps = int(cfg.trainer.epochs)
    dm = build_datamodule(cfg, scene, None, np.asarray(table, float), steps_per_epoch=min(steps, 1000))
    module = build_inverse_module(cfg, scene, params, bounds, init, settings["lr"], settings["warmup_steps"])
    module.log_every = max(1, int(cfg.trainer.log_every))
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        trainer = L.Trainer(max_steps=steps, max_epochs=-1, accelerator="cpu", devices=1, logger=False,
                            enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                            limit_val_batches=0, num_sanity_val_steps=0, inference_mode=False, deterministic=True,
                            default_root_dir=tmp)
        trainer.fit(module, datamodule=dm)
    hist = np.array([a for _, a in module.angle_history], float).reshape(-1, len(params))
    k = max(1, int(round(settings["average_last"] * len(hist))))
    value = hist[-k:].mean(axis=0)
    with torch.no_grad():
        pts = dm.points.data
        depth = module.net.depth_at(pts, module.formulation.data_kernel_width).double().cpu().numpy()
    return {"seed": int(seed), "value": value.tolist(), "final": hist[-1].tolist(), "history": hist.tolist(),
            "fitted_h": depth.tolist(), "loss": module.history[-1] if module.history else None,
            "train_wall_s": time.perf_counter() - t0, "steps": steps}


def _members(jobs: list, workers: int) -> list:
    if workers > 1 and len(jobs) > 1:
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        with ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn")) as pool:
            return list(pool.map(train_member, jobs))
    return [train_member(j) for j in jobs]


T95 = {1: 6.314, 2: 2.920, 3: 2.353, 4: 2.132, 5: 2.015, 6: 1.943, 7: 1.895, 8: 1.860, 9: 1.833, 10: 1.812}


def ensemble_summary(values: np.ndarray, names, bounds: dict, max_fraction: float) -> dict:
    """Per angle: the members' mean (the estimate), sd and the 90 % Student-t prediction interval."""
    values = np.atleast_2d(np.asarray(values, float))
    n = values.shape[0]
    out = {}
    for i, name in enumerate(names):
        v = values[:, i]
        m = float(v.mean())
        sd = float(v.std(ddof=1)) if n > 1 else math.nan
        if n > 1:
            from scipy.stats import t as student_t

            half = float(student_t.ppf(0.95, n - 1)) * sd * math.sqrt(1 + 1 / n)
        else:
            half = math.inf
        lo_b, hi_b = bounds[name]
        q05, q95 = max(m - half, lo_b), min(m + half, hi_b)
        frac = (q95 - q05) / (hi_b - lo_b)
        at_bound = bool(np.any(np.isclose(v, lo_b, atol=0.02 * (hi_b - lo_b)) |
                               np.isclose(v, hi_b, atol=0.02 * (hi_b - lo_b))))
        reasons = []
        if frac > max_fraction:
            reasons.append(f"90 % interval spans {100 * frac:.0f} % of the bounds")
        if at_bound:
            reasons.append("a member ended at a bound")
        out[name] = {"estimate": m, "interval_90": [q05, q95], "width_90": q95 - q05, "mean": m, "sd": sd,
                     "median": float(np.median(v)), "members": v.tolist(), "bounds": [lo_b, hi_b],
                     "width_fraction_of_bounds": frac, "identifiable": not reasons,
                     "identifiability_reason": "; ".join(reasons) if reasons else "the members agree"}
    return out


def data_bound(summary: dict, spec, case: dict, ref: dict, blocks) -> int:
    """The Cramer-Rao bound of the observations at the ensemble's estimate (solver runs at its +-fd_step
    neighbours), written beside each angle's interval; an angle whose joint bound spans more than
    identifiable_max_fraction of the bounds is flagged not identifiable (no estimator can pin it from these data,
    however well the members agree). Returns the solver runs made."""
    from . import posterior as post
    from .forward import solve_batch
    from .run import _theta_dicts, crb_from_jacobians

    lo, hi = spec.lo_hi()
    est = np.array([summary[n]["estimate"] for n in spec.params])
    fd = post.fd_points(est, np.full(len(est), spec.fd_step_deg), lo, hi)
    runs = solve_batch(case, ref, _theta_dicts(spec, fd), spec.workers)
    jacs = [post.jacobian_from_points([b.extract(r) / b.scale for r in runs], fd) for b in blocks]
    crb = crb_from_jacobians(jacs, [b.noise for b in blocks])
    for i, n in enumerate(spec.params):
        s = summary[n]
        w = float(crb["width_90"][i])
        s["crb_width_90"], s["crb_width_90_conditional"] = w, float(crb["width_90_conditional"][i])
        s["crb_at"] = float(est[i])
        s["width_over_crb"] = float(s["width_90"] / w) if w > 0 and math.isfinite(w) else None
        frac = w / (hi[i] - lo[i])
        if not frac <= spec.identifiable_max_fraction:  # inf and nan too
            reason = f"the data's Cramer-Rao width spans {100 * frac:.0f} % of the bounds"
            old = s["identifiability_reason"] if not s["identifiable"] else ""
            s["identifiable"] = False
            s["identifiability_reason"] = "; ".join(r for r in (old, reason) if r)
    return len(runs)


# ---- the engine ----------------------------------------------------------------------------------------------------
def calibrate_pinn(cfg: Any, out_dir: Path, log: Callable[[str], None] = print) -> dict:
    from omegaconf import OmegaConf

    from ..io import write_text
    from .forward import solve_batch
    from .observations import noisy, points_block

    t0 = time.perf_counter()
    p = prepare_pinn(cfg)
    spec, case, ref, scene, blocks, settings = p["spec"], p["case"], p["ref"], p["scene"], p["blocks"], p["settings"]
    out_dir = Path(out_dir)
    truth = None
    solver_runs = 0
    if not blocks:  # synthetic twin at the case's own angles, as the fv engine makes it
        truth = {k: float(case[k]) for k in spec.params}
        pts = scene.observation_points
        if not pts:
            raise ValueError(f"case {case.get('name')} has no observation_points_m; give data.observations")
        run = solve_batch(case, ref, [truth], 1)[0]
        solver_runs = 1
        b = points_block([q[0] for q in pts], [q[1] for q in pts], np.zeros(len(pts)), spec.noise_mm, p["x"], p["y"],
                         name="synthetic_P1-P10")
        b.observed = np.maximum(noisy(b.extract(run), b.scale, b.noise, np.random.default_rng(spec.seed)), 0.0)
        blocks = [b]
    px = np.concatenate([np.asarray(b.meta["x"]) for b in blocks])
    py = np.concatenate([np.asarray(b.meta["y"]) for b in blocks])
    h_obs = np.concatenate([b.observed for b in blocks])
    table = np.stack([px, py, np.full(px.size, float(case["t_max"])), h_obs], axis=1)
    init = {k: float(case[k]) for k in spec.params}
    cfg_plain = OmegaConf.to_container(p["train_cfg"], resolve=True)
    jobs = [(cfg_plain, s, table, spec.params, spec.bounds, init, settings) for s in settings["seeds"]]
    t_train = time.perf_counter()
    members = _members(jobs, spec.workers)
    wall_train = time.perf_counter() - t_train
    values = np.array([m["value"] for m in members])
    summary = ensemble_summary(values, spec.params, spec.bounds, spec.identifiable_max_fraction)
    if spec.crb:  # what the data can tell: the members' spread cannot (they agree when the residual, not the data,
        # moves them); the solver's sensitivities at the estimate give the Cramer-Rao bound of the observations
        solver_runs += data_bound(summary, spec, case, ref, blocks)
    for n in spec.params:
        if truth is not None:
            summary[n]["truth"] = truth[n]
        summary[n]["init"] = init[n]
    fitted = np.mean([m["fitted_h"] for m in members], axis=0)
    misfit = {}
    k0 = 0
    for b in blocks:
        f = fitted[k0:k0 + b.size]
        k0 += b.size
        r = f - b.observed
        misfit[b.name] = {"kind": b.kind, "n_values": b.size, "rms": float(np.sqrt(np.mean(r**2))),
                          "rms_whitened": float(np.sqrt(np.mean((r / b.scale) ** 2))), "unit": b.unit,
                          "chi2": float(np.sum((r / b.scale) ** 2) / b.noise**2) if b.noise > 0 else None,
                          "fitted": f.tolist(), "observed": b.observed.tolist(),
                          "fitted_is": "the members' mean depth at the points (the network's mapped mass)"}
    tc = p["train_cfg"]
    wall = time.perf_counter() - t0
    from .run import report_head

    report = {
        **report_head(case, spec, "pinn", "ensemble mean (each member: the angle's mean over its last steps)", summary,
                      misfit, blocks, truth),
        "pinn": {"preset": settings["preset"], "overrides": settings["overrides"], "seeds": settings["seeds"],
                 "steps": int(tc.trainer.epochs), "angle_lr": settings["lr"], "warmup_steps": settings["warmup_steps"],
                 "average_last": settings["average_last"], "w_data": float(tc.loss.w_data),
                 "friction_law": str(tc.physics.friction_law), "model": str(tc.model.frame),
                 "interval": "Student-t prediction interval of one more member (90 %)",
                 "members": [{k: m[k] for k in ("seed", "value", "final", "train_wall_s", "loss")} for m in members]},
        "cost": {"solver_runs": solver_runs, "pinn_runs": len(members), "workers": spec.workers,
                 "threads_per_run": settings["threads"], "wall_time_s": wall, "train_wall_s": wall_train,
                 "member_wall_s": [m["train_wall_s"] for m in members]},
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "figures").mkdir(exist_ok=True)
    write_text(out_dir / "calibration.json", json.dumps(report, indent=2, default=float) + "\n")
    lines = [",".join(["seed"] + list(spec.params))] + [
        ",".join([str(m["seed"])] + [f"{v:.6g}" for v in m["value"]]) for m in members]
    write_text(out_dir / "posterior_samples.csv", "\n".join(lines) + "\n")
    from . import figures

    figures.angle_history_figure(out_dir / "figures" / "pinn_angle_history.png", spec.params, members, summary,
                                 truth)
    figures.points_fit_figure(out_dir / "figures" / f"fit_{blocks[0].name}.png", h_obs, fitted,
                              [m["fitted_h"] for m in members], spec.noise_mm)
    return report
