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
from .run import _theta_dicts, crb_from_jacobians, fit_block_emulator, posterior_from
from .spec import _plain, spec_from_config

COLUMNS = ("case", "trial", "data", "noise_mm", "param", "truth", "estimate", "q05", "q95", "width_90", "error",
           "covered", "crb_width_90", "crb_width_90_conditional", "width_over_crb", "identifiable",
           "emulator_loo_rmse_mm", "posterior_wall_s")

_STATE: dict = {}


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
    truth_run = st["truth_runs"][trial]
    rng = np.random.default_rng([spec.seed, trial, st["kinds"].index(kind), int(round(noise * 1000))])
    clean = block.extract(truth_run)
    obs = noisy(clean, block.scale, noise, rng)
    block.noise = noise
    t0 = time.perf_counter()
    pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial)
    wall = time.perf_counter() - t0
    J = st["jacobians"][kind][trial]
    crb = crb_from_jacobians([J], [noise])
    Jw = J / noise if noise > 0 else None
    rows = []
    for i, name in enumerate(spec.params):
        s = pos["summary"][name]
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
                     "identifiable": int(s["identifiable"]), "emulator_loo_rmse_mm": em.loo_rmse,
                     "posterior_wall_s": wall})
    return rows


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
    tb = tw.get("truth_bounds") or {}
    lo_t = np.array([float(tb[p][0]) for p in spec.params])
    hi_t = np.array([float(tb[p][1]) for p in spec.params])
    lo, hi = spec.lo_hi()
    if np.any(lo_t < lo) or np.any(hi_t > hi):
        raise ValueError("calibrate.twins.truth_bounds must lie inside calibrate.bounds")
    rng = np.random.default_rng(int(tw.get("seed", 0)))
    truths = lo_t + rng.random((n_trials, len(spec.params))) * (hi_t - lo_t)
    design = design_points(spec.bounds, spec.params, spec.n_design, spec.design, spec.seed)
    step = np.full(len(spec.params), spec.fd_step_deg)
    fd = [post.fd_points(t, step, lo, hi) for t in truths]
    thetas = list(design) + list(truths) + [p for f in fd for p in f]
    t_solve = time.perf_counter()
    runs = solve_batch(case, ref, _theta_dicts(spec, thetas), spec.workers)
    wall_solve = time.perf_counter() - t_solve
    nd, nt = len(design), len(truths)
    d_runs, t_runs, f_runs = runs[:nd], runs[nd:nd + nt], runs[nd + nt:]
    blocks = {}
    if "points10" in kinds:
        pts = np.array(scene.observation_points)
        blocks["points10"] = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), 1.0, x, y, name="points10")
    if "points40" in kinds:
        common = np.all(np.stack([r.h > scene.wet_threshold for r in d_runs]), axis=0)
        pts = farthest_points(common, x, y, 40, (scene.x_c, scene.y_c))
        blocks["points40"] = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), 1.0, x, y, name="points40")
        write_text(Path(out_dir) / "points40.csv", "x,y\n" + "".join(f"{a!r},{b!r}\n" for a, b in pts))
    if "map" in kinds:
        blocks["map"] = map_block(np.zeros_like(d_runs[0].h), 1.0, name="map")
    t_fit = time.perf_counter()
    ems = {k: fit_block_emulator(blocks[k], design, d_runs, spec) for k in kinds}
    wall_fit = time.perf_counter() - t_fit
    jac = {k: [] for k in kinds}
    m2 = 2 * len(spec.params)
    for i in range(nt):
        fr = f_runs[i * m2:(i + 1) * m2]
        for k in kinds:
            jac[k].append(post.jacobian_from_points([blocks[k].extract(r) / blocks[k].scale for r in fr], fd[i]))
    _STATE.clear()
    _STATE.update(spec=spec, blocks=blocks, emulators=ems, truth_runs=t_runs, jacobians=jac, truths=truths,
                  case=case.get("name"), kinds=kinds)
    tasks = [(t, k, nz) for t in range(nt) for k in kinds for nz in noises]
    t_post = time.perf_counter()
    if spec.workers > 1:
        with ProcessPoolExecutor(max_workers=spec.workers, mp_context=get_context("fork")) as pool:
            results = list(pool.map(_task, tasks, chunksize=4))
    else:
        results = [_task(a) for a in tasks]
    wall_post = time.perf_counter() - t_post
    rows = [r for res in results for r in res]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = [",".join(COLUMNS)] + [",".join(_fmt(r[c]) for c in COLUMNS) for r in rows]
    write_text(out_dir / f"twins_{case.get('name')}.csv", "\n".join(lines) + "\n")
    wall = time.perf_counter() - t0
    meta = {"case": case.get("name"), "trials": nt, "design_runs": nd, "solver_runs": len(runs),
            "solver_runs_from_cache": int(sum(r.from_cache for r in runs)), "workers": spec.workers,
            "wall_time_s": wall, "solve_wall_s": wall_solve, "emulator_fit_s": wall_fit, "posterior_wall_s": wall_post,
            "emulators": {k: {"components": e.k, "loo_rmse_mm": e.loo_rmse, "explained": e.explained}
                          for k, e in ems.items()},
            "truths": truths.tolist(), "noise_mm": noises, "data": kinds,
            "mcmc": {"walkers": spec.n_walkers, "steps": spec.n_steps, "burn": spec.n_burn}}
    write_text(out_dir / f"twins_{case.get('name')}.json", json.dumps(meta, indent=2) + "\n")
    from .report import twin_summary

    summ = twin_summary(rows)
    print(f"twin study {case.get('name')}: {len(rows)} rows in {out_dir / ('twins_' + str(case.get('name')) + '.csv')}"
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
