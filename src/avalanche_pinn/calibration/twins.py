"""Twin experiments: observations made by the reference itself at known angles, calibrated back.

Per case: one design (shared by every trial), one solve per true angle set plus its finite-difference neighbours
(the Cramer-Rao bound at the truth), emulators per data kind fitted once; then for every trial x data kind x noise
level, noisy observations of the truth's deposit and their posterior. Data kinds:
- ``points10``: the case's P1-P10;
- ``points40``: 40 points inside the final footprint region: the cells wet (h > H0/50) in every design run, chosen
  by farthest-point sampling starting from the cell nearest the pile centre (deterministic given the design);
- ``map``: every cell's final depth.
"""
from __future__ import annotations

import json
import math
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from . import posterior as post
from .forward import design_points, grid_for, scene_for, solve_batch
from .observations import map_block, noisy, points_block
from .run import (_theta_dicts, box_edge_mass, crb_from_jacobians, fit_block_emulator, posterior_from, refine_box,
                  refine_thetas, second_stage)
from .spec import _plain, spec_from_config

COLUMNS = ("case", "trial", "data", "noise_mm", "param", "truth", "estimate", "q05", "q95", "width_90", "error",
           "covered", "crb_width_90", "crb_width_90_conditional", "width_over_crb", "identifiable",
           "emulator_loo_rmse_mm", "posterior_wall_s")

# the two-stage study (calibrate.refine=true) adds these: the first stage's interval, the second stage's box, and
# the two factors by which the width exceeds the Cramer-Rao bound (width_factors) at each stage
SEQ_COLUMNS = COLUMNS + ("stage1_estimate", "stage1_q05", "stage1_q95", "stage1_width_90", "stage1_covered",
                         "stage1_crb_factor_pca", "stage1_crb_factor_emulator", "crb_factor_pca",
                         "crb_factor_emulator", "box_lo", "box_hi", "box_edge_mass", "local_design_runs",
                         "stage1_posterior_wall_s")

_STATE: dict = {}


def width_factors(em, J: np.ndarray, theta: np.ndarray, noise: float) -> list:
    """Per angle, two factors >= 1 by which the emulated likelihood's Cramer-Rao width exceeds the data's:
    `pca`: the bound from the sensitivities' part inside the emulated components (W W^T J) over the bound from all
    of J (information in the discarded components is lost); `emulator`: the bound with the emulator's variance
    added to the noise in those components over the bound with the noise alone. J: whitened sensitivities (m, d)
    from the solver; nan with exact data."""
    d = J.shape[1]
    if noise <= 0:
        return [(math.nan, math.nan)] * d
    a = em.W.T @ J  # (k, d): the emulated components' sensitivities
    _, var = em.predict_scores(np.atleast_2d(theta))
    w_full = post.cramer_rao(J, noise)["width_90"]
    w_pca = post.cramer_rao(a, noise)["width_90"]
    w_em = post.cramer_rao(a, np.sqrt(noise**2 + var[0]))["width_90"]
    out = []
    for i in range(d):
        f1 = w_pca[i] / w_full[i] if w_full[i] > 0 and math.isfinite(w_full[i]) else math.nan
        f2 = w_em[i] / w_pca[i] if w_pca[i] > 0 and math.isfinite(w_pca[i]) else math.nan
        out.append((float(f1), float(f2)))
    return out


def draw_truths(spec, tw: dict) -> np.ndarray:
    """The twins' true angle sets (n_trials, d): uniform on the prior, calibrate.bounds, seeded by
    calibrate.twins.seed. Drawn from the prior, a calibrated posterior's 90 % intervals cover 90 % of them on
    average (simulation-based calibration); truths from a box narrower than the prior make a prior-like interval
    cover every truth. A calibrate.twins.truth_bounds other than calibrate.bounds is refused (ValueError)."""
    lo, hi = (np.asarray(v, float) for v in spec.lo_hi())
    tb = tw.get("truth_bounds")
    if tb:
        for p in spec.params:
            b = tb.get(p)
            if b is None or len(b) != 2 or (float(b[0]), float(b[1])) != tuple(spec.bounds[p]):
                raise ValueError(f"calibrate.twins.truth_bounds.{p}={b!r} differs from calibrate.bounds.{p}="
                                 f"{list(spec.bounds[p])}: the twins draw their truths from the prior; set "
                                 f"calibrate.bounds to the truth box")
    rng = np.random.default_rng(int(tw.get("seed", 0)))
    return lo + rng.random((int(tw.get("n_trials", 20)), len(spec.params))) * (hi - lo)


def farthest_points(mask: np.ndarray, x: np.ndarray, y: np.ndarray, n: int, start: tuple) -> np.ndarray:
    """n cell centres of the mask by farthest-point sampling, starting from the mask cell nearest `start`."""
    ii, jj = np.nonzero(mask)
    P = np.c_[x[ii], y[jj]]
    if len(P) < n:
        raise ValueError(f"the common footprint has {len(P)} cells, fewer than the {n} points asked for")
    first = int(np.argmin(np.sum((P - np.asarray(start)) ** 2, axis=1)))
    chosen = [first]
    d = np.sum((P - P[first]) ** 2, axis=1)
    for _ in range(n - 1):
        k = int(np.argmax(d))
        chosen.append(k)
        d = np.minimum(d, np.sum((P - P[k]) ** 2, axis=1))
    return P[chosen]


def _task(args: tuple) -> list:
    trial, kind, noise = args
    st = _STATE
    spec = st["spec"]
    block = st["blocks"][kind]
    em = st["emulators"][kind]
    obs = _observe(trial, kind, noise)
    block.noise = noise
    t0 = time.perf_counter()
    pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial)
    wall = time.perf_counter() - t0
    return _trial_rows(st, spec, pos["summary"], trial, kind, noise, st["jacobians"][kind][trial], em.loo_rmse,
                       wall)


def _trial_rows(st: dict, spec, summary: dict, trial: int, kind: str, noise: float, J: np.ndarray,
                loo_rmse: float, wall: float) -> list:
    """One row (COLUMNS) per angle of one trial's posterior summary: its interval against the truth and the
    Cramer-Rao widths from the sensitivities J (whitened outputs per degree; joint and with the other angle
    known; 0 for exact data)."""
    crb = crb_from_jacobians([J], [noise])
    Jw = J / noise if noise > 0 else None
    rows = []
    for i, name in enumerate(spec.params):
        s = summary[name]
        tv = st["truths"][trial][i]
        if Jw is not None:
            fii = float(Jw[:, i] @ Jw[:, i])
            cond = 2 * post.Z90 / math.sqrt(fii) if fii > 0 else math.inf
        else:
            cond = 0.0
        w = float(crb["width_90"][i])
        rows.append({"case": st["case"], "trial": trial, "data": kind, "noise_mm": noise, "param": name,
                     "truth": tv, "estimate": s["estimate"], "q05": s["interval_90"][0], "q95": s["interval_90"][1],
                     "width_90": s["width_90"], "error": s["estimate"] - tv,
                     "covered": int(s["interval_90"][0] <= tv <= s["interval_90"][1]), "crb_width_90": w,
                     "crb_width_90_conditional": cond,
                     "width_over_crb": s["width_90"] / w if w > 0 and math.isfinite(w) else float("nan"),
                     "identifiable": int(s["identifiable"]), "emulator_loo_rmse_mm": loo_rmse,
                     "posterior_wall_s": wall})
    return rows


def _observe(trial: int, kind: str, noise: float) -> np.ndarray:
    st = _STATE
    spec = st["spec"]
    block = st["blocks"][kind]
    rng = np.random.default_rng([spec.seed, trial, st["kinds"].index(kind), int(round(noise * 1000))])
    return noisy(block.extract(st["truth_runs"][trial]), block.scale, noise, rng)


def _task_stage1(args: tuple) -> dict:
    """Two-stage study, first stage of one trial x data kind x noise: the posterior on the shared design's
    emulator, the box and the second stage's angle sets."""
    trial, kind, noise = args
    st = _STATE
    spec = st["spec"]
    block = st["blocks"][kind]
    block.noise = noise
    obs = _observe(trial, kind, noise)
    t0 = time.perf_counter()
    pos = posterior_from(spec, [(st["emulators"][kind], block, obs)], seed=spec.seed + trial)
    wall = time.perf_counter() - t0
    est = np.array([pos["summary"][n]["estimate"] for n in spec.params])
    box = refine_box(pos["samples"], spec)
    return {"args": args, "obs": obs, "summary": pos["summary"], "est": est, "box": box, "wall": wall,
            "thetas": refine_thetas(est, box, spec, seed_offset=trial)}


def _task_stage2(args: tuple) -> list:
    """Two-stage study, second stage: local emulator on the box, posterior, the bound from the solves at the first
    estimate +- fd_step, the width factors at both stages (sensitivities: those solves)."""
    i_task, = args
    st = _STATE
    spec = st["spec"]
    s1 = st["stage1"][i_task]
    trial, kind, noise = s1["args"]
    block = st["blocks"][kind]
    block.noise = noise
    runs2 = st["stage2_runs"][i_task]
    design = np.concatenate([st["design"], np.asarray(s1["thetas"])], axis=0)
    runs = list(st["design_runs"]) + list(runs2)
    t0 = time.perf_counter()
    pos = second_stage(spec, [(block, s1["obs"])], design, runs, s1["box"], seed=spec.seed + trial)
    wall = time.perf_counter() - t0
    m2 = 2 * len(spec.params)
    fd, fd_runs = s1["thetas"][1:1 + m2], runs2[1:1 + m2]
    J = post.jacobian_from_points([block.extract(r) / block.scale for r in fd_runs], fd)
    est2 = np.array([pos["summary"][n]["estimate"] for n in spec.params])
    f1 = width_factors(st["emulators"][kind], J, s1["est"], noise)
    f2 = width_factors(pos["emulators"][0], J, est2, noise)
    edge = box_edge_mass(pos["samples"], s1["box"], spec)
    rows = _trial_rows(st, spec, pos["summary"], trial, kind, noise, J, pos["emulators"][0].loo_rmse, wall)
    for i, (name, row) in enumerate(zip(spec.params, rows)):
        a = s1["summary"][name]
        tv = st["truths"][trial][i]
        row.update({"stage1_estimate": a["estimate"], "stage1_q05": a["interval_90"][0],
                    "stage1_q95": a["interval_90"][1], "stage1_width_90": a["width_90"],
                    "stage1_covered": int(a["interval_90"][0] <= tv <= a["interval_90"][1]),
                    "stage1_crb_factor_pca": f1[i][0], "stage1_crb_factor_emulator": f1[i][1],
                    "crb_factor_pca": f2[i][0], "crb_factor_emulator": f2[i][1],
                    "box_lo": float(s1["box"][0][i]), "box_hi": float(s1["box"][1][i]), "box_edge_mass": edge[i],
                    "local_design_runs": int(len(pos["design_index"])), "stage1_posterior_wall_s": s1["wall"]})
    return rows


def _pool_map(fn, tasks: list, workers: int, chunksize: int = 4) -> list:
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("fork")) as pool:
            return list(pool.map(fn, tasks, chunksize=chunksize))
    return [fn(a) for a in tasks]


def run_twins(cfg: Any, out_dir: Path) -> dict:
    from ..io import write_text

    t0 = time.perf_counter()
    tw = dict(_plain(cfg.calibrate.twins))
    spec = spec_from_config(cfg.calibrate)
    case = _plain(cfg.case)
    ref = dict(_plain(cfg.reference) or {})
    scene = scene_for(case, {})
    x, y = grid_for(case, ref)
    kinds = [str(k) for k in tw.get("data", ["points10", "points40", "map"])]
    for k in kinds:
        if k not in ("points10", "points40", "map"):
            raise ValueError(f"calibrate.twins.data: unknown data kind {k!r}; expected points10, points40, map")
    noises = [float(v) for v in tw.get("noise_mm", [0.0, 1.0, 3.0])]
    n_trials = int(tw.get("n_trials", 20))
    first = int(tw.get("first_trial") or 0)  # run trials first..n_trials-1 only (more trials in a second sweep)
    if not 0 <= first < n_trials:
        raise ValueError(f"calibrate.twins.first_trial={first} must be in [0, n_trials={n_trials})")
    lo, hi = spec.lo_hi()
    truths = draw_truths(spec, tw)  # all n_trials (the seeded draws of trial t do not depend on first_trial)
    sel = list(range(first, n_trials))
    design = design_points(spec.bounds, spec.params, spec.n_design, spec.design, spec.seed)
    step = np.full(len(spec.params), spec.fd_step_deg)
    sequential = spec.refine is not False  # the presets set it: calibration_twins false, ..._sequential true
    # one stage: the bound at the truth (its +-fd_step neighbours solved here); two stages: at the first estimate,
    # from the second stage's own solves (what a calibration reports)
    fd = [] if sequential else [post.fd_points(truths[t], step, lo, hi) for t in sel]
    thetas = list(design) + [truths[t] for t in sel] + [p for f in fd for p in f]
    t_solve = time.perf_counter()
    runs = solve_batch(case, ref, _theta_dicts(spec, thetas), spec.workers)
    wall_solve = time.perf_counter() - t_solve
    nd, nt = len(design), len(sel)
    d_runs, f_runs = runs[:nd], runs[nd + nt:]
    t_runs = dict(zip(sel, runs[nd:nd + nt]))  # trial -> its truth's run
    blocks = {}
    if "points10" in kinds:
        pts = np.array(scene.observation_points)
        blocks["points10"] = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), 1.0, x, y, name="points10")
    if "points40" in kinds:
        common = np.all(np.stack([r.h > scene.wet_threshold for r in d_runs]), axis=0)
        pts = farthest_points(common, x, y, 40, (scene.x_c, scene.y_c))
        blocks["points40"] = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), 1.0, x, y, name="points40")
        write_text(Path(out_dir) / "points40.csv", "x,y\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in pts))
    if "map" in kinds:
        blocks["map"] = map_block(np.zeros_like(d_runs[0].h), 1.0, name="map")
    t_fit = time.perf_counter()
    ems = {k: fit_block_emulator(blocks[k], design, d_runs, spec) for k in kinds}
    wall_fit = time.perf_counter() - t_fit
    jac = {k: {} for k in kinds}  # data kind -> trial -> sensitivities at the truth
    m2 = 2 * len(spec.params)
    for i, t in enumerate(sel if not sequential else []):
        fr = f_runs[i * m2:(i + 1) * m2]
        for k in kinds:
            jac[k][t] = post.jacobian_from_points([blocks[k].extract(r) / blocks[k].scale for r in fr], fd[i])
    _STATE.clear()
    _STATE.update(spec=spec, blocks=blocks, emulators=ems, truth_runs=t_runs, jacobians=jac, truths=truths,
                  case=case.get("name"), kinds=kinds, design=np.asarray(design), design_runs=d_runs)
    tasks = [(t, k, nz) for t in sel for k in kinds for nz in noises]
    t_post = time.perf_counter()
    n_solved = len(runs)
    wall_solve2 = 0.0
    if not sequential:
        results = _pool_map(_task, tasks, spec.workers)
        columns, stem = COLUMNS, "twins"
    else:
        stage1 = _pool_map(_task_stage1, tasks, spec.workers)
        t_s2 = time.perf_counter()
        flat = [th for s1 in stage1 for th in s1["thetas"]]
        runs2 = solve_batch(case, ref, _theta_dicts(spec, flat), spec.workers)
        wall_solve2 = time.perf_counter() - t_s2
        n_solved += len(runs2)
        k = 0
        per_task = []
        for s1 in stage1:
            per_task.append(runs2[k:k + len(s1["thetas"])])
            k += len(s1["thetas"])
        _STATE.update(stage1=stage1, stage2_runs=per_task)
        results = _pool_map(_task_stage2, [(i,) for i in range(len(stage1))], spec.workers)
        runs = runs + runs2
        columns, stem = SEQ_COLUMNS, "twins_seq"
    wall_post = time.perf_counter() - t_post - wall_solve2
    rows = [r for res in results for r in res]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [",".join(columns)] + [",".join(_fmt(r[c]) for c in columns) for r in rows]
    write_text(out_dir / f"{stem}_{case.get('name')}.csv", "\n".join(lines) + "\n")
    wall = time.perf_counter() - t0
    meta = {"case": case.get("name"), "trials": nt, "design_runs": nd, "solver_runs": n_solved,
            "solver_runs_from_cache": int(sum(r.from_cache for r in runs)), "workers": spec.workers,
            "wall_time_s": wall, "solve_wall_s": wall_solve + wall_solve2, "emulator_fit_s": wall_fit,
            "posterior_wall_s": wall_post, "sequential": sequential,
            "refine": {"points": spec.refine_points, "min_points": spec.refine_min_points,
                       "quantile": spec.refine_quantile, "pad": spec.refine_pad} if sequential else None,
            "emulators": {k: {"components": e.k, "loo_rmse_mm": e.loo_rmse, "explained": e.explained,
                              "param_scale_loo": e.param_scale,
                              "loo_param_z2": None if e.loo_param_z2 is None else e.loo_param_z2.tolist()}
                          for k, e in ems.items()},
            "first_trial": first, "truths": truths[sel].tolist(), "noise_mm": noises, "data": kinds,
            "mcmc": {"walkers": spec.n_walkers, "steps": spec.n_steps, "burn": spec.n_burn}}
    write_text(out_dir / f"{stem}_{case.get('name')}.json", json.dumps(meta, indent=2) + "\n")
    from .report import twin_summary

    summ = twin_summary(rows)
    print(f"twin study {case.get('name')}: {len(rows)} rows in {out_dir / (stem + '_' + str(case.get('name')) + '.csv')}"
          f" ({len(runs)} solver runs, {wall:.0f} s wall)")
    for s in summ:
        print(f"  {s['data']:8s} {s['noise_mm']:>3g} mm {s['param']:9s} |err| med {s['abs_error_median']:.3f} deg, "
              f"width {s['width_median']:.3f} (CR {s['crb_width_median']:.3g}), coverage {s['coverage']:.2f}")
    return meta


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        v = float(v)  # numpy 2 scalars' repr is np.float64(...)
        return repr(v) if math.isfinite(v) else ("nan" if v != v else ("inf" if v > 0 else "-inf"))
    return str(v)


try:
    from hydra.experimental.callback import Callback as _Callback
except ImportError:  # pragma: no cover - hydra is a dependency; keeps the module importable without it
    _Callback = object


class CollectTwins(_Callback):
    """Hydra callback: when the twin sweep ends, concatenate every job's twins_<case>.csv into <sweep>/twins.csv
    and write the summary table (twins_summary.csv)."""

    def on_multirun_end(self, config, **kwargs) -> None:
        from .report import collect_twins

        sweep = Path(str(config.hydra.sweep.dir))
        try:
            collect_twins(sweep, sweep)
        except Exception as e:  # a failed collection must not hide the jobs' own results
            print(f"twin study: could not collect {sweep}: {e}")
