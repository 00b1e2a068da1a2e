"""A model accurate at the posterior's own scale for the full deposit map: Gauss-Newton on the solver itself, and
whether it reaches the Cramer-Rao bound: `python -m avalanche_pinn.calibration.local_fit [--setting ...]`.

Per reference setting (default: the defaults and `reference.order=1`), C4 (`--case`), full map: the one-stage twin study's
first trials (its truths, calibrate.twins.seed=0; 64-run Sobol design, emulator, emcee) give a first estimate;
from there Gauss-Newton iterations on the solver's own map: the slopes J from central differences at +-fd_step
(0.5 deg) around the first estimate (kept), a step dtheta = (J^T J)^-1 J^T r on the whitened residual r, one
solve per iteration, stopped when every step is below `tol` posterior sd or after `max_iter` steps; a step that
raises the misfit is halved once, then the iteration stops. The posterior is the Laplace one: Gaussian at the last
iterate, covariance (J^T J)^-1 (noise sigma whitened), truncated to the bounds; the interval its 5-95 % quantiles.
The bound is the twin study's: J from +-0.5 deg at the truth. With a map that is smooth in the angles at the bound's
scale (calibration.roughness) the iterations converge and the widths are the bound's; where the map is not,
they do not. Two variants per trial: `laplace` (covariance (J^T J)^-1) and `laplace+remainder` (plus the mean outer
product of the map's own reading errors at the steps' solves: posterior.gauss_newton's remainder_cov). One row per setting, trial, noise and angle in <out>/local_fit_map_<case>.csv (twins COLUMNS plus the
first stage's estimate and interval, iterations, solves, the misfit per value at the start and at the end).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from .spec import compose_calibrate
from .posterior import gauss_newton, laplace_summary

EXTRA = ("setting", "variant", "stage1_estimate", "stage1_q05", "stage1_q95", "stage1_covered", "iterations", "solves",
         "chi2_per_value_start", "chi2_per_value_end", "converged", "reading_error_rms_sd", "cpu", "cores")


def main(argv: list | None = None) -> int:
    from ..io import write_text
    from ..provenance import cpu_name
    from . import posterior as post
    from .forward import design_points, solve_batch
    from .observations import map_block, noisy
    from .run import _theta_dicts, fit_block_emulator, posterior_from
    from .spec import _plain, spec_from_config
    from .twins import COLUMNS, _fmt, _trial_rows, draw_truths

    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.local_fit", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--case", default="c4", help="a 2D pile case of the twin study (c2, c4)")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--noise-mm", default="1,3")
    ap.add_argument("--setting", action="append", default=None,
                    help="reference overrides of one setting, space-separated (repeatable; default: the defaults "
                         "and reference.order=1)")
    ap.add_argument("--override", action="append", default=[], help="an override for every setting (tests)")
    ap.add_argument("--max-iter", type=int, default=4)
    a = ap.parse_args(argv)
    try:
        noises = [float(v) for v in a.noise_mm.split(",")]
        if not noises or min(noises) <= 0:
            raise ValueError
    except ValueError:
        print(f"local_fit: --noise-mm {a.noise_mm!r} must be positive numbers, comma-separated", file=sys.stderr)
        return 2
    settings = a.setting if a.setting is not None else ["", "reference.order=1"]
    try:  # every setting's config checked before any solve or file
        cfgs = [compose_calibrate(["experiment=calibration_twins", f"case={a.case}"] + s.split() + a.override,
                                  check=True) for s in settings]
    except ValueError as e:
        print(f"local_fit: {e}", file=sys.stderr)
        return 2
    n_trials = min(int(c.calibrate.twins.n_trials) for c in cfgs)
    if a.trials > n_trials:
        print(f"local_fit: --trials {a.trials} exceeds the twin study's {n_trials}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"local_fit_map_{a.case}.csv"
    columns = COLUMNS + EXTRA
    rows: list = []
    for setting, cfg in zip(settings, cfgs):
        spec = spec_from_config(cfg.calibrate)
        tw = dict(_plain(cfg.calibrate.twins))
        lo, hi = spec.lo_hi()
        truths = draw_truths(spec, tw)[:a.trials]
        kind_index = [str(k) for k in tw["data"]].index("map")

        def solve(thetas, cfg=cfg, spec=spec):
            return solve_batch(cfg.case, cfg.reference, _theta_dicts(spec, thetas), spec.workers)

        t0 = time.perf_counter()
        design = design_points(spec.bounds, spec.params, spec.n_design, spec.design, spec.seed)
        step = np.full(len(spec.params), spec.fd_step_deg)
        fd_t = [post.fd_points(t, step, lo, hi) for t in truths]
        runs = solve(list(design) + list(truths) + [p for f in fd_t for p in f])
        nd, nt = len(design), len(truths)
        d_runs, t_runs, f_runs = runs[:nd], runs[nd:nd + nt], runs[nd + nt:]
        block = map_block(np.zeros_like(d_runs[0].h), 1.0, name="map")
        em = fit_block_emulator(block, design, d_runs, spec)
        print(f"{setting or 'default'}: {len(runs)} solves in {time.perf_counter() - t0:.0f} s; emulator "
              f"{em.k} components, LOO {em.loo_rmse:.3f} mm", flush=True)
        st = {"case": a.case, "truths": truths}
        m2 = 2 * len(spec.params)  # the +-step solves of one truth
        for trial in range(nt):
            J_t = post.jacobian_from_points([block.extract(r) / block.scale
                                             for r in f_runs[m2 * trial:m2 * (trial + 1)]], fd_t[trial])
            for noise in noises:
                rng = np.random.default_rng([spec.seed, trial, kind_index, int(round(noise * 1000))])
                obs = noisy(block.extract(t_runs[trial]), block.scale, noise, rng)
                block.noise = noise
                t1 = time.perf_counter()
                pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial)
                s1 = pos["summary"]
                est1 = np.array([s1[p]["estimate"] for p in spec.params])
                gn = gauss_newton(solve, obs / block.scale / noise,
                                  lambda r: block.extract(r) / block.scale / noise, est1, lo, hi, spec.fd_step_deg,
                                  max_iter=a.max_iter)
                wall = time.perf_counter() - t1
                rem_sd = np.sqrt(np.diag(gn["remainder_cov"])) / gn["sd"]  # reading errors in Laplace sds
                for variant, cov in (("laplace", gn["cov"]), ("laplace+remainder", gn["cov"] + gn["remainder_cov"])):
                    summ, _ = laplace_summary(gn["theta"], cov, spec.params, spec.bounds, spec.seed + trial)
                    for i, r in enumerate(_trial_rows(st, spec, summ, trial, "map", noise, J_t, em.loo_rmse, wall)):
                        p, tv = spec.params[i], truths[trial][i]
                        q = s1[p]["interval_90"]
                        r.update({"setting": setting or "default", "variant": variant,
                                  "stage1_estimate": s1[p]["estimate"], "stage1_q05": q[0], "stage1_q95": q[1],
                                  "stage1_covered": int(q[0] <= tv <= q[1]), "iterations": gn["iterations"],
                                  "solves": gn["solves"], "chi2_per_value_start": gn["chi2_per_value_start"],
                                  "chi2_per_value_end": gn["chi2_per_value_end"], "converged": int(gn["converged"]),
                                  "reading_error_rms_sd": float(rem_sd[i]), "cpu": cpu_name().replace(",", " "),
                                  "cores": os.cpu_count()})
                        rows.append(r)
                last = rows[-4:-2]
                print(f"  trial {trial} {noise:g} mm: " + ", ".join(
                    f"{r['param']} err {r['error']:+.3f} width/bound {r['width_over_crb']:.2f} covered {r['covered']}"
                    for r in last) + f"; {gn['iterations']} it, converged {gn['converged']}, {wall:.0f} s", flush=True)
                write_text(path, "\n".join([",".join(columns)] + [",".join(_fmt(r[c]) for c in columns)
                                                                  for r in rows]) + "\n")
    print(f"-> {path} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
