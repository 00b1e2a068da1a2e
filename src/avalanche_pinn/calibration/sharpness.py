"""Why the one-stage intervals are wider than the Cramer-Rao bound at C4's full deposit map (1 mm):
`python -m avalanche_pinn.calibration.sharpness [--out results/calibration] [--cache-dir DIR]`.

The twin study's 20 true angle sets (calibrate.twins.seed=0) and their map observations at 1 mm (the noise draws of
experiment=calibration_twins_sequential), calibrated on one emulator over the bounds, in variants:
- `one-stage 64`: the one-stage study's 64-run Sobol design, as shipped (12 components, the LOO variance floor);
- `one-stage 64, no floor`: the same without the floor (the GP's calibrated variance alone);
- `one-stage 64, 40 components`: up to 40 principal components instead of 12;
- `one-stage 64 + the 8 second-stage runs`: the trial's second-stage solves added to the 64 (density near the truth);
- `two-stage, no floor`: the two-stage calibration's local emulator (16 + 8 runs, those in the box) without the floor;
- `two-stage, all 24 runs`: its second stage with an emulator on all 24 runs instead of those in the box.
(The two-stage calibration as shipped, and its first stage alone, are in twins_sequential.csv: same trials, noise.)
Per trial the bound is the calibration's own: from the solves at the first stage's estimate +- 0.5 deg (the same
solves as the two-stage study, so a shared cache makes them free), and the two factors of width_factors (pca:
sensitivity outside the emulated components; emulator: its variance beside the noise). One row per variant, trial
and angle in <out>/sharpness_map_c4.csv. The two-stage rows are in twins_sequential.csv (same trials, same noise).
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
COLUMNS = ("variant", "trial", "param", "truth", "estimate", "q05", "q95", "width_90", "error", "covered",
           "crb_width_90", "width_over_crb", "crb_factor_pca", "crb_factor_emulator", "components", "design_runs",
           "emulator_loo_rmse_mm", "posterior_wall_s")
# name -> (kind, first-stage runs, components, floor)
VARIANTS = {"one-stage 64": ("global", 64, 12, True), "one-stage 64, no floor": ("global", 64, 12, False),
            "one-stage 64, 40 components": ("global", 64, 40, True),
            "one-stage 64 + the 8 second-stage runs": ("global+local", 64, 12, True),
            "two-stage, no floor": ("local", 16, 12, False), "two-stage, all 24 runs": ("all", 16, 12, True),
            "two-stage, stencil model": ("stencil", 16, 0, False)}
_S: dict = {}


def _trial(args):
    from . import posterior as post
    from .run import crb_from_jacobians, posterior_from
    from .twins import width_factors

    from .run import second_stage
    from .surrogate import fit_emulator

    variant, trial = args
    st = _S
    spec, block, noise = st["spec"], st["block"], st["noise"]
    kind, n1, k, floor = st["variants"][variant]
    obs = st["obs"][trial]
    lo, hi = spec.lo_hi()
    t0 = time.perf_counter()
    if kind == "global":
        em = st["emulators"][variant]
        pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial)
        n_runs = n1
    else:
        th, r2, box = st["stage2"][trial]
        design = np.concatenate([st["design"][:n1], np.asarray(th)], axis=0)
        runs = list(st["design_runs"][:n1]) + list(r2)
        n_runs = len(runs)
        if kind == "stencil":  # the parabolas through the 5 solves at the first estimate +- 0.5 deg, exact
            from .surrogate import StencilModel

            m2 = 2 * len(spec.params)
            em = StencilModel(th[0], np.full(len(spec.params), spec.fd_step_deg),
                              np.stack([block.extract(r) / block.scale for r in r2[:1 + m2]]))
            a = np.maximum(np.asarray(th[0]) - 2 * spec.fd_step_deg, lo)
            b = np.minimum(np.asarray(th[0]) + 2 * spec.fd_step_deg, hi)
            pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial, lo=a, hi=b)
            n_runs = 1 + m2
        elif kind == "local":
            pos = second_stage(spec, [(block, obs)], design, runs, box, seed=spec.seed + trial, floor=floor)
            em = pos["emulators"][0]
            n_runs = len(pos["design_index"])
        else:
            a, b = (box if kind == "all" else (lo, hi))
            Y = np.stack([block.extract(r) / block.scale for r in runs])
            em = fit_emulator(design, Y, a, b, max_components=k, seed=spec.seed)
            em.floor = floor
            pos = posterior_from(spec, [(em, block, obs)], seed=spec.seed + trial, lo=a, hi=b)
    wall = time.perf_counter() - t0
    J = st["jac"][trial]
    crb = crb_from_jacobians([J], [noise])
    est = np.array([pos["summary"][n]["estimate"] for n in spec.params])
    fac = width_factors(em, J, est, noise)
    rows = []
    for i, name in enumerate(spec.params):
        s = pos["summary"][name]
        tv = float(st["truths"][trial][i])
        w = float(crb["width_90"][i])
        rows.append({"variant": variant, "trial": trial, "param": name, "truth": tv, "estimate": s["estimate"],
                     "q05": s["interval_90"][0], "q95": s["interval_90"][1], "width_90": s["width_90"],
                     "error": s["estimate"] - tv, "covered": int(s["interval_90"][0] <= tv <= s["interval_90"][1]),
                     "crb_width_90": w, "width_over_crb": s["width_90"] / w if w > 0 else math.nan,
                     "crb_factor_pca": fac[i][0], "crb_factor_emulator": fac[i][1], "components": em.k,
                     "design_runs": n_runs, "emulator_loo_rmse_mm": em.loo_rmse,
                     "posterior_wall_s": wall})
    _ = post
    return rows


def main(argv: list | None = None) -> int:
    from hydra import compose, initialize_config_dir

    from ..io import write_text
    from .forward import design_points, solve_batch
    from .observations import map_block
    from .run import _theta_dicts, posterior_from, refine_box, refine_thetas
    from .spec import _plain, spec_from_config
    from .surrogate import fit_emulator
    from . import posterior as post

    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.sharpness", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--override", action="append", default=[], help="a config override (tests: reference.dx=0.04)")
    ap.add_argument("--variants", default=None, help="variant names separated by ; (default: all)")
    ap.add_argument("--csv-name", default="sharpness_map_c4.csv")
    a = ap.parse_args(argv)
    chosen = [v.strip() for v in a.variants.split(";")] if a.variants else list(VARIANTS)
    for v in chosen:
        if v not in VARIANTS:
            raise SystemExit(f"unknown variant {v!r}; choose from {', '.join(VARIANTS)}")
    ov = ["experiment=calibration_twins_sequential", "hydra.sweeper.params.case=c4"] + a.override
    if a.cache_dir:
        ov.append(f"reference.cache_dir={a.cache_dir}")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="calibrate", overrides=ov)
    t0 = time.perf_counter()
    spec = spec_from_config(cfg.calibrate)
    case, ref = _plain(cfg.case), dict(_plain(cfg.reference) or {})
    tw = dict(_plain(cfg.calibrate.twins))
    kinds = [str(k) for k in tw["data"]]
    noise = 1.0
    from .twins import draw_truths

    truths = draw_truths(spec, tw)
    truths = truths[:a.trials]
    design64 = design_points(spec.bounds, spec.params, 64, spec.design, spec.seed)
    design16 = design_points(spec.bounds, spec.params, 16, spec.design, spec.seed)
    assert np.allclose(design64[:16], design16)  # the first 16 of the scrambled Sobol sequence
    runs = solve_batch(case, ref, _theta_dicts(spec, list(design64) + list(truths)), a.workers)
    d_runs, t_runs = runs[:64], runs[64:]
    block = map_block(np.zeros_like(d_runs[0].h), noise, name="map")
    rng_index = kinds.index("map")
    obs = [block.extract(r) + noise * block.scale * np.random.default_rng(
        [spec.seed, t, rng_index, int(round(noise * 1000))]).standard_normal(block.size) for t, r in enumerate(t_runs)]
    lo, hi = spec.lo_hi()
    ems = {}
    for name, (kind, n, k, floor) in VARIANTS.items():
        if kind == "global" and name in chosen:
            Y = np.stack([block.extract(r) / block.scale for r in d_runs[:n]])
            em = fit_emulator(design64[:n], Y, lo, hi, max_components=k, seed=spec.seed)
            em.floor = floor
            ems[name] = em
    # the two-stage calibration's second stage, as the sequential study ran it (its first stage on the 16 runs); the
    # bound where it takes it: at the first estimate, from its own solves
    Y16 = np.stack([block.extract(r) / block.scale for r in d_runs[:16]])
    em16 = fit_emulator(design16, Y16, lo, hi, max_components=spec.max_components, seed=spec.seed)
    sets = []
    for t in range(len(truths)):
        pos = posterior_from(spec, [(em16, block, obs[t])], seed=spec.seed + t)
        est = np.array([pos["summary"][n]["estimate"] for n in spec.params])
        box = refine_box(pos["samples"], spec)
        sets.append((refine_thetas(est, box, spec, seed_offset=t), box))
    r2 = solve_batch(case, ref, _theta_dicts(spec, [p for th, _ in sets for p in th]), a.workers)
    m2 = 2 * len(spec.params)
    stage2, jac, k0 = [], [], 0
    for th, box in sets:
        rr = r2[k0:k0 + len(th)]
        k0 += len(th)
        stage2.append((th, rr, box))
        jac.append(post.jacobian_from_points([block.extract(r) / block.scale for r in rr[1:1 + m2]], th[1:1 + m2]))
    fd_runs = r2
    _S.update(spec=spec, block=block, noise=noise, emulators=ems, obs=obs, jac=jac, truths=truths, variants=VARIANTS,
              stage2=stage2, design=design64, design_runs=d_runs)
    tasks = [(v, t) for v in chosen for t in range(len(truths))]
    if a.workers > 1:
        from concurrent.futures import ProcessPoolExecutor
        from multiprocessing import get_context

        with ProcessPoolExecutor(max_workers=a.workers, mp_context=get_context("fork")) as pool:
            res = list(pool.map(_trial, tasks, chunksize=2))
    else:
        res = [_trial(x) for x in tasks]
    rows = [r for rr in res for r in rr]
    def fmt(v):
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        v = str(v)
        return f'"{v}"' if "," in v else v  # variant names hold commas
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / a.csv_name, "\n".join([",".join(COLUMNS)] + [
        ",".join(fmt(r[c]) for c in COLUMNS) for r in rows]) + "\n")
    n_new = sum(not r.from_cache for r in runs + fd_runs)
    print(f"sharpness: {len(rows)} rows -> {out / a.csv_name} ({len(runs) + len(fd_runs)} solves, "
          f"{n_new} not cached; {time.perf_counter() - t0:.0f} s wall)")
    for v in chosen:
        for p in spec.params:
            g = [r for r in rows if r["variant"] == v and r["param"] == p]
            print(f"  {v:38s} {p:9s} width/CRB {np.median([r['width_over_crb'] for r in g]):.2f}, coverage "
                  f"{np.mean([r['covered'] for r in g]):.2f}, |err| {np.median([abs(r['error']) for r in g]):.3f}, "
                  f"pca {np.nanmedian([r['crb_factor_pca'] for r in g]):.2f}, "
                  f"emulator {np.nanmedian([r['crb_factor_emulator'] for r in g]):.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
