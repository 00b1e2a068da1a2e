"""One calibration with the fv engine: validate everything, solve the design, fit the emulators, sample the
posterior, check it against the solver at the estimate, write calibration.json, samples and figures."""
from __future__ import annotations

import json
import logging
import math
import time
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from . import posterior as post
from .forward import Run, design_points, grid_for, scene_for, solve_batch
from .observations import Block, area_block, load_block, noisy, observation_paths, points_block
from .spec import CalibrationSpec, _plain, spec_from_config, two_stages, uses_gauss_newton
from .surrogate import BlockLikelihood, Emulator, fit_emulator

logging.getLogger("emcee").setLevel(logging.ERROR)  # short-chain autocorrelation notes: reported in the json


def fit_block_emulator(block: Block, design: np.ndarray, runs: Sequence[Run], spec: CalibrationSpec) -> Emulator:
    Y = np.stack([block.extract(r) / block.scale for r in runs])
    lo, hi = spec.lo_hi()
    return fit_emulator(design, Y, lo, hi, max_components=spec.max_components, seed=spec.seed,
                        param_scale=spec.emulator_param_scale)


def posterior_from(spec: CalibrationSpec, pairs: Sequence[tuple], seed: Optional[int] = None,
                   lo: Optional[Sequence[float]] = None, hi: Optional[Sequence[float]] = None) -> dict:
    """Posterior of the angles given (emulator, block, observed values) triples: grid, profiles, emcee samples and
    the per-parameter summary. The uniform prior is the bounds, or the box lo..hi inside them (the second stage)."""
    if lo is None or hi is None:
        lo, hi = spec.lo_hi()
    lo, hi = [float(v) for v in lo], [float(v) for v in hi]
    logliks = [BlockLikelihood(em, obs / blk.scale, blk.noise) for em, blk, obs in pairs]
    lp = post.log_posterior_fn(logliks, lo, hi)
    axes, glp = post.evaluate_grid(lp, lo, hi, spec.profile_points if len(lo) == 2 else 8 * spec.profile_points)
    prof = post.profiles(axes, glp)
    s = post.sample(lp, lo, hi, spec.n_walkers, spec.n_steps, spec.n_burn, spec.seed if seed is None else seed,
                    start_grid=(axes, glp))
    summ = post.summarise(s["samples"], spec.params, spec.bounds, prof, axes, spec.identifiable_max_fraction)
    i_map = np.unravel_index(int(np.argmax(glp)), glp.shape)
    for i, name in enumerate(spec.params):
        summ[name]["map_grid"] = float(axes[i][i_map[i]])
    return {"axes": axes, "grid": glp, "profiles": prof, "samples": s["samples"], "acceptance": s["acceptance"],
            "autocorr": s["autocorr"], "summary": summ, "logpost": lp, "lo": lo, "hi": hi}


# ---- the second stage: a box around the first posterior, solves in it, a local emulator ----------------------------
def refine_box(samples: np.ndarray, spec: CalibrationSpec) -> tuple[np.ndarray, np.ndarray]:
    """The box of the second stage: per angle the first posterior's [q, 1 - q] quantiles (calibrate.refine_quantile)
    widened by refine_pad of that span on each side, and at least the median +- fd_step_deg; inside the bounds."""
    lo, hi = (np.asarray(v, float) for v in spec.lo_hi())
    q = spec.refine_quantile
    qlo, med, qhi = (np.quantile(samples, v, axis=0) for v in (q, 0.5, 1 - q))
    pad = spec.refine_pad * (qhi - qlo)
    blo = np.minimum(qlo - pad, med - spec.fd_step_deg)
    bhi = np.maximum(qhi + pad, med + spec.fd_step_deg)
    return np.clip(blo, lo, hi), np.clip(bhi, lo, hi)


def refine_thetas(est: np.ndarray, box: tuple, spec: CalibrationSpec, seed_offset: int = 0) -> list:
    """The second stage's angle sets: the first estimate, its +-fd_step neighbours (the Cramer-Rao sensitivities),
    then refine_points scrambled-Sobol points in the box."""
    lo, hi = spec.lo_hi()
    pts = [np.asarray(est, float)] + post.fd_points(est, np.full(len(est), spec.fd_step_deg), lo, hi)
    if spec.refine_points > 0:
        b = {p: (float(a), float(c)) for p, a, c in zip(spec.params, *box)}
        pts += list(design_points(b, spec.params, spec.refine_points, "sobol", spec.seed + 1 + seed_offset))
    return pts


def local_design(design: np.ndarray, box: tuple, min_points: int) -> np.ndarray:
    """Indices of the design points inside the box, topped up with the nearest others (in box half-widths,
    Chebyshev) to min_points."""
    blo, bhi = (np.asarray(v, float) for v in box)
    c, half = 0.5 * (blo + bhi), np.maximum(0.5 * (bhi - blo), 1e-9)
    d = np.max(np.abs(np.asarray(design, float) - c) / half, axis=1)
    inside = np.nonzero(d <= 1.0 + 1e-9)[0]
    if len(inside) >= min_points:
        return inside
    return np.argsort(d, kind="stable")[:min_points]


def box_edge_mass(samples: np.ndarray, box: tuple, spec: CalibrationSpec, share: float = 0.05) -> list:
    """Per angle the posterior mass in the outer `share` of the box on a side that is not a bound of the prior: a
    large value says the box cut the posterior (then widen calibrate.refine_pad or refine_quantile)."""
    lo, hi = spec.lo_hi()
    out = []
    for i in range(samples.shape[1]):
        a, b = float(box[0][i]), float(box[1][i])
        w = share * (b - a)
        m = 0.0
        if a > lo[i] + 1e-9:
            m += float(np.mean(samples[:, i] < a + w))
        if b < hi[i] - 1e-9:
            m += float(np.mean(samples[:, i] > b - w))
        out.append(m)
    return out


def second_stage(spec: CalibrationSpec, blocks_obs: Sequence[tuple], design: np.ndarray, runs: Sequence[Run],
                 box: tuple, seed: Optional[int] = None, floor: bool = True) -> dict:
    """Local emulators on the design points in the box (all stages), the posterior on the box. blocks_obs: (block,
    observed values) pairs. Returns the posterior dict plus the emulators and the design indices used."""
    idx = local_design(design, box, spec.refine_min_points)
    d_loc = np.asarray(design)[idx]
    ems = []
    for b, _ in blocks_obs:
        Y = np.stack([b.extract(runs[i]) / b.scale for i in idx])
        ems.append(fit_emulator(d_loc, Y, box[0], box[1], max_components=spec.max_components, seed=spec.seed,
                                param_scale=spec.emulator_param_scale))
        ems[-1].floor = floor
    pos = posterior_from(spec, [(em, b, obs) for em, (b, obs) in zip(ems, blocks_obs)], seed=seed,
                         lo=box[0], hi=box[1])
    # a flat profile over the box says "not identifiable" only where the box spans (nearly) the whole bounds: a box
    # narrower than the bounds is itself the first stage's finding that the data exclude the rest
    lo, hi = spec.lo_hi()
    for i, name in enumerate(spec.params):
        s = pos["summary"][name]
        frac_box = (box[1][i] - box[0][i]) / (hi[i] - lo[i])
        s["box"] = [float(box[0][i]), float(box[1][i])]
        if frac_box < 0.9 and "flat misfit profile" in s["identifiability_reason"]:
            reasons = [r for r in s["identifiability_reason"].split("; ") if not r.startswith("flat")]
            s["identifiable"] = not reasons
            s["identifiability_reason"] = "; ".join(reasons) if reasons else "bounded by the data"
    pos["emulators"] = ems
    pos["design_index"] = idx
    return pos


def crb_from_jacobians(jacs: Sequence[np.ndarray], noises: Sequence[float]) -> dict:
    """Cramer-Rao bound of the stacked blocks: J whitened per block (values / scale per degree), noise sigma per
    block (whitened); blocks with zero noise make the bound 0."""
    if any(n == 0 for n in noises):
        d = jacs[0].shape[1]
        return post.cramer_rao(np.zeros((1, d)), 0.0)
    J = np.concatenate([j / n for j, n in zip(jacs, noises)], axis=0)
    return post.cramer_rao(J, 1.0)


def _theta_dicts(spec: CalibrationSpec, rows) -> list:
    return [dict(zip(spec.params, (float(v) for v in row))) for row in rows]


def prepare(cfg: Any) -> dict:
    """Everything checked before any solve: spec, scene, grid, observation blocks (ValueError, one line)."""
    spec = spec_from_config(cfg.calibrate)
    case = _plain(cfg.case)
    if case.get("kind") not in ("pile2d", "strip2d"):
        raise ValueError(f"case={case.get('name')}: calibration needs a 2D case (kind pile2d or strip2d)")
    ref = dict(_plain(cfg.reference) or {})
    scene = scene_for(case, {})
    x, y = grid_for(case, ref)
    for p in spec.params:
        lo, hi = spec.bounds[p]
        if p == "delta_deg" and lo <= math.degrees(scene.zeta):
            raise ValueError(f"calibrate.bounds.delta_deg=[{lo}, {hi}] reaches the slope angle "
                             f"{math.degrees(scene.zeta):g} deg: the flow would never stop")
    data = _plain(cfg.get("data")) or {}
    paths = observation_paths(data.get("observations"))
    blocks = [load_block(p, scene, x, y, spec) for p in paths]
    area = (_plain(cfg.calibrate) or {}).get("observed_area_m2")
    if area is not None:  # one final wetted area (h > H0/50), e.g. a published run's
        try:
            area = float(area)
        except (TypeError, ValueError):
            raise ValueError(f"calibrate.observed_area_m2={area!r} is not a number")
        if not (math.isfinite(area) and area > 0):
            raise ValueError(f"calibrate.observed_area_m2 must be > 0, got {area}")
        blocks.append(area_block(area, spec.area_sigma_m2, scene.wet_threshold, name="wetted_area"))
    if spec.gauss_newton is True and (any(b.noise <= 0 for b in blocks) or (not blocks and spec.noise_mm <= 0)):
        raise ValueError("calibrate.gauss_newton=true needs every observation's noise > 0 (its Laplace width is "
                         "noise-scaled)")
    return {"spec": spec, "case": case, "ref": ref, "scene": scene, "x": x, "y": y, "blocks": blocks}


def calibrate(cfg: Any, out_dir: Path, log: Callable[[str], None] = print) -> dict:
    if str(cfg.calibrate.get("engine", "fv")) == "pinn":
        from .pinn_engine import calibrate_pinn

        return calibrate_pinn(cfg, out_dir, log=log)
    t0 = time.perf_counter()
    p = prepare(cfg)
    spec, case, ref, scene, blocks = p["spec"], p["case"], p["ref"], p["scene"], p["blocks"]
    out_dir = Path(out_dir)
    truth = None
    extra_runs = []
    if not blocks:  # synthetic twin at the case's own angles: P1-P10 sampled from the reference, plus noise
        truth = {k: float(case[k]) for k in spec.params}
        extra_runs = [truth]
    refine = two_stages(spec, blocks)
    n1 = spec.n_design if refine or spec.refine is False else max(spec.n_design, spec.map_design)
    design = design_points(spec.bounds, spec.params, n1, spec.design, spec.seed)
    t_solve = time.perf_counter()
    runs = solve_batch(case, ref, _theta_dicts(spec, design) + extra_runs, spec.workers)
    n_runs = len(runs)
    if truth is not None:
        truth_run = runs.pop()
        pts = scene.observation_points
        if not pts:
            raise ValueError(f"case {case.get('name')} has no observation_points_m; give data.observations")
        rng = np.random.default_rng(spec.seed)
        b = points_block([q[0] for q in pts], [q[1] for q in pts], np.zeros(len(pts)), spec.noise_mm, p["x"], p["y"],
                         name="synthetic_P1-P10")
        b.observed = np.maximum(noisy(b.extract(truth_run), b.scale, b.noise, rng), 0.0)
        blocks = [b]
    wall_design = time.perf_counter() - t_solve
    t_fit = time.perf_counter()
    ems = [fit_block_emulator(b, design, runs, spec) for b in blocks]
    wall_fit = time.perf_counter() - t_fit
    t_post = time.perf_counter()
    pos = posterior_from(spec, [(em, b, b.observed) for em, b in zip(ems, blocks)])
    wall_post = time.perf_counter() - t_post
    lo, hi = spec.lo_hi()
    est1 = np.array([pos["summary"][n]["estimate"] for n in spec.params])
    stage1 = {n: {k: pos["summary"][n][k] for k in ("estimate", "interval_90", "width_90")} for n in spec.params}
    refine_info = None
    all_design, all_runs = np.asarray(design), list(runs)
    fd, fd_runs = [], []
    wall_refine = 0.0
    if refine:
        # second stage: solves at the first estimate, around it and in a box around the first posterior; local
        # emulators on the box's runs; the posterior on the box
        t_ref = time.perf_counter()
        box = refine_box(pos["samples"], spec)
        new = refine_thetas(est1, box, spec)
        new_runs = solve_batch(case, ref, _theta_dicts(spec, new), spec.workers)
        n_runs += len(new_runs)
        fd, fd_runs = new[1:1 + 2 * len(spec.params)], new_runs[1:1 + 2 * len(spec.params)]
        all_design = np.concatenate([all_design, np.asarray(new)], axis=0)
        all_runs += new_runs
        wall_refine_solve = time.perf_counter() - t_ref
        pos = second_stage(spec, [(b, b.observed) for b in blocks], all_design, all_runs, box)
        ems = pos["emulators"]
        wall_refine = time.perf_counter() - t_ref
        refine_info = {"box": {n: [float(box[0][i]), float(box[1][i])] for i, n in enumerate(spec.params)},
                       "runs": len(new_runs), "local_design_runs": int(len(pos["design_index"])),
                       "solve_wall_s": wall_refine_solve, "wall_s": wall_refine,
                       "box_edge_mass": dict(zip(spec.params, box_edge_mass(pos["samples"], box, spec))),
                       "stage1": stage1}
    gn_info = None
    if not refine and uses_gauss_newton(spec, blocks):
        # a deposit map pins the angles below what the emulator resolves: Gauss-Newton on the solver's own values
        # from the emulator's estimate, the Laplace posterior at its last iterate (docs/calibration.md)
        t_gn = time.perf_counter()
        obs_w = np.concatenate([b.observed / b.scale / b.noise for b in blocks])
        gn = post.gauss_newton(lambda th: solve_batch(case, ref, _theta_dicts(spec, th), spec.workers), obs_w,
                               lambda r: np.concatenate([b.extract(r) / b.scale / b.noise for b in blocks]), est1, lo,
                               hi, spec.fd_step_deg, spec.gauss_newton_iter)
        # the map's own reading errors at the steps (what the linear model misread) widen the Laplace covariance
        summ, samples = post.laplace_summary(gn["theta"], gn["cov"] + gn["remainder_cov"], spec.params, spec.bounds,
                                             spec.seed, max_fraction=spec.identifiable_max_fraction)
        pos["summary"], pos["samples"] = summ, samples
        n_runs += gn["solves"]
        gn_info = {k: gn[k] for k in ("iterations", "solves", "chi2_per_value_start", "chi2_per_value_end",
                                      "converged")}
        gn_info.update({"start": est1.tolist(), "end": gn["theta"].tolist(), "stage1": stage1,
                        "reading_error_rms_sd": dict(zip(spec.params, (np.sqrt(np.diag(gn["remainder_cov"]))
                                                                       / gn["sd"]).tolist())),
                        "wall_s": time.perf_counter() - t_gn})
    plo, phi_ = pos["lo"], pos["hi"]
    sens = {}
    for em, b in zip(ems, blocks):
        sens[b.name] = post.sobol_indices(lambda X, em=em: em.predict_scores(X)[0], spec.params, plo, phi_,
                                          spec.sensitivity_n, spec.seed)
    # the solver at the estimate (misfit, fitted deposit); one stage: also around it (finite-difference
    # sensitivities), two stages: those came with the second stage's solves around the first estimate
    est = np.array([pos["summary"][n]["estimate"] for n in spec.params])
    if not refine:
        fd = post.fd_points(est, np.full(len(est), spec.fd_step_deg), lo, hi) if spec.crb else []
    check = solve_batch(case, ref, _theta_dicts(spec, [est] + ([] if refine else fd)), spec.workers)
    n_runs += len(check)
    est_run = check[0]
    if not refine:
        fd_runs = check[1:]
    misfit = {}
    for b in blocks:
        f = b.extract(est_run)
        r = f - b.observed
        misfit[b.name] = {"kind": b.kind, "n_values": b.size, "rms": float(np.sqrt(np.mean(r**2))),
                          "rms_whitened": float(np.sqrt(np.mean((r / b.scale) ** 2))), "unit": b.unit,
                          "chi2": float(np.sum((r / b.scale) ** 2) / b.noise**2) if b.noise > 0 else None,
                          "fitted": f.tolist() if b.size <= 40 else None,
                          "observed": b.observed.tolist() if b.size <= 40 else None}
    crb = None
    if spec.crb and fd_runs:
        jacs = [post.jacobian_from_points([b.extract(r) / b.scale for r in fd_runs], fd) for b in blocks]
        crb = crb_from_jacobians(jacs, [b.noise for b in blocks])
    wall = time.perf_counter() - t0
    summary = pos["summary"]
    if gn_info is not None:
        report_estimate = "median of the Laplace posterior at the last Gauss-Newton iterate"
    else:
        report_estimate = "posterior median"
    for i, n in enumerate(spec.params):
        if crb is not None:
            summary[n]["crb_sd"] = float(crb["sd"][i])
            summary[n]["crb_width_90"] = float(crb["width_90"][i])
            summary[n]["crb_width_90_conditional"] = float(crb["width_90_conditional"][i])
            summary[n]["crb_at"] = float(fd[2 * i][i] + fd[2 * i + 1][i]) / 2 if fd else None
            w = crb["width_90"][i]
            summary[n]["width_over_crb"] = float(summary[n]["width_90"] / w) if w > 0 and math.isfinite(w) else None
        if truth is not None:
            summary[n]["truth"] = truth[n]
    report = {
        **report_head(case, spec, spec.engine, report_estimate, summary, misfit, blocks, truth),
        "design": {"stage1": spec.design, "stage1_runs": int(len(design)), "refine": refine_info,
                   "gauss_newton": gn_info},
        "emulator": {b.name: {"components": em.k, "explained_variance": em.explained,
                              "loo_rmse_whitened": em.loo_rmse,
                              "loo_rmse_unit": "mm" if b.kind in ("points", "map") else "sigma",
                              "variance_scale_loo": em.var_scale.tolist(), "truncation_var": em.tau2,
                              "param_scale_loo": em.param_scale,
                              "loo_param_z2": None if em.loo_param_z2 is None else em.loo_param_z2.tolist()}
                     for em, b in zip(ems, blocks)},
        "sensitivity_sobol": sens,
        # the largest value each observed quantity reached over the design (says whether a value is reachable)
        "design_max": {b.name: float(np.max([np.max(b.extract(r)) for r in all_runs])) for b in blocks},
        "mcmc": {"walkers": spec.n_walkers, "steps": spec.n_steps, "burn": spec.n_burn,
                 "acceptance": pos["acceptance"], "autocorr_steps": pos["autocorr"],
                 "samples": int(len(pos["samples"]))},
        "cost": {"solver_runs": n_runs, "solver_runs_from_cache": int(sum(r.from_cache for r in all_runs + check)),
                 "design_runs": int(len(design)), "refine_runs": int(len(all_runs) - len(design)),
                 "workers": spec.workers, "wall_time_s": wall, "design_wall_s": wall_design,
                 "emulator_fit_s": wall_fit, "posterior_s": wall_post, "refine_wall_s": wall_refine},
        "reference": {k: ref.get(k) for k in ("dx", "order", "limiter", "earth_pressure", "stopping")},
    }
    write_outputs(out_dir, spec, report, all_design, all_runs, pos, blocks, check, truth, n_stage1=len(design))
    return report


def report_head(case: dict, spec: CalibrationSpec, engine: str, estimate_is: str, summary: dict, misfit: dict,
                blocks: Sequence[Block], truth: Optional[dict]) -> dict:
    """The part of calibration.json both engines write: case, engine, the angles' summary, the fixed angles, the
    misfit at the estimate, the observations and the synthetic truth (None for observed data)."""
    return {
        "case": case.get("name"),
        "engine": engine,
        "status": "ok",
        "estimate_is": estimate_is,
        "params": list(spec.params),
        "fixed": {k: float(case[k]) for k in ("delta_deg", "phi_deg") if k not in spec.params},
        "parameters": summary,
        "identifiable": {n: summary[n]["identifiable"] for n in spec.params},
        "misfit_at_estimate": misfit,
        "observations": [{"name": b.name, "kind": b.kind, "n_values": b.size, "noise_sigma": b.noise,
                          "noise_unit": "mm" if b.kind in ("points", "map") else "sigma"} for b in blocks],
        "synthetic_truth": truth,
    }


def write_outputs(out_dir: Path, spec, report: dict, design, runs, pos, blocks, check, truth,
                  n_stage1: Optional[int] = None) -> None:
    from ..io import write_text
    from . import figures

    out_dir.mkdir(parents=True, exist_ok=True)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    write_text(out_dir / "calibration.json", json.dumps(report, indent=2, default=float) + "\n")
    lines = [",".join(spec.params)] + [",".join(f"{v:.6g}" for v in row) for row in pos["samples"]]
    write_text(out_dir / "posterior_samples.csv", "\n".join(lines) + "\n")
    lines = [",".join(list(spec.params) + ["stage", "wall_s", "from_cache", "hash"])]
    n1 = len(design) if n_stage1 is None else n_stage1
    for k, (row, r) in enumerate(zip(design, runs)):
        lines.append(",".join([f"{v:.6g}" for v in row] + [str(1 if k < n1 else 2), f"{r.wall_s:.3f}",
                                                            str(int(r.from_cache)), r.hash]))
    write_text(out_dir / "design.csv", "\n".join(lines) + "\n")
    figures.profile_figure(fig_dir / "misfit_profiles.png", spec.params, pos["axes"], pos["profiles"],
                           report["parameters"], truth)
    box = {n: (a, b) for n, a, b in zip(spec.params, pos.get("lo", spec.lo_hi()[0]), pos.get("hi", spec.lo_hi()[1]))}
    figures.pairs_figure(fig_dir / "posterior_pairs.png", spec.params, pos["samples"], box, truth)
    for b in blocks:
        figures.fit_figure(fig_dir / f"fit_{b.name}.png", b, b.extract(check[0]), check[0])


def final_lines(report: dict, out_dir: Path) -> list:
    lines = [f"calibration {report['case']} ({report['engine']}): {out_dir}"]
    for n, s in report["parameters"].items():
        lo, hi = s["interval_90"]
        crb = s.get("crb_width_90")
        extra = f", CR-bound width {crb:.3g}" if crb is not None else ""
        flag = "" if s["identifiable"] else f"  NOT IDENTIFIABLE ({s['identifiability_reason']})"
        lines.append(f"  {n} = {s['estimate']:.3f} deg, 90 % interval [{lo:.3f}, {hi:.3f}] "
                     f"(width {s['width_90']:.3f}{extra}){flag}")
    c = report["cost"]
    g = report.get("design", {}).get("gauss_newton")
    if g:
        lines.append(f"  Gauss-Newton on the solver: {g['iterations']} step(s), {g['solves']} solves, misfit per value "
                     f"{g['chi2_per_value_start']:.4g} -> {g['chi2_per_value_end']:.4g}")
        rough = {n: v for n, v in g["reading_error_rms_sd"].items() if v > 0.5}
        if rough:  # the solver's map is not smooth at the posterior's scale: the interval carries the misreading
            lines.append("  the solver's map is not linear at the posterior's scale (reading errors " + ", ".join(
                f"{n} {v:.2g} sd" for n, v in rough.items()) + "): the interval includes them")
    if c.get("refine_runs"):
        lines.append(f"  design: {c['design_runs']} runs over the bounds, then {c['refine_runs']} around the first "
                     "posterior (second stage)")
    lines.append(f"  cost: {c['solver_runs']} solver runs ({c['solver_runs_from_cache']} from cache), "
                 f"{c['wall_time_s']:.1f} s wall on {c['workers']} worker(s)")
    lines.append(f"  figures: {out_dir / 'figures'}")
    return lines
