"""Both engines on the one-stage twin study's first trials: `python -m avalanche_pinn.calibration.pinn_twins`.

The truths are `experiment=calibration_twins`'s (twins.draw_truths: uniform on the prior delta in [24, 32], phi in
[20, 32] deg, seed 0), the observations its C4 P1-P10 at 1 mm (the same noise draws as twins._observe), clipped at
0 and written as an observations CSV per trial; then, per trial, both angles calibrated by
    python calibrate.py case=c4 data.observations=<csv> calibrate.bounds=<the prior>                  (fv, two stages)
    python calibrate.py case=c4 data.observations=<csv> calibrate.bounds=<the prior> calibrate.engine=pinn   (pinn)
in-process, each timed from its start with a fresh solver cache (the truth's solve is not counted). One row per
trial, engine and angle in <out>/pinn_twins_c4.csv, rewritten after every trial (a stopped study keeps its trials).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .spec import compose_calibrate

COLUMNS = ("case", "trial", "engine", "param", "truth", "estimate", "q05", "q95", "width_90", "error", "covered",
           "crb_width_90", "identifiable", "misfit_rms_mm", "wall_s", "solver_runs", "pinn_runs", "members", "cpu",
           "cores", "load_1min")


def main(argv: list | None = None) -> int:
    from ..io import write_text
    from ..provenance import cpu_name
    from .forward import solve_batch
    from .observations import noisy, points_block
    from .report import _write_csv
    from .run import calibrate
    from .spec import _plain, spec_from_config
    from .twins import draw_truths

    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.pinn_twins", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--trials", type=int, default=5, help="the twin study's trials 0..N-1")
    ap.add_argument("--noise-mm", type=float, default=1.0)
    ap.add_argument("--engines", default="fv,pinn")
    ap.add_argument("--override", action="append", default=[],
                    help="a config override for the truths' solves and both engines (tests: reference.dx=0.04)")
    ap.add_argument("--pinn-override", action="append", default=[],
                    help="a calibrate.* override for the pinn runs (repeatable), e.g. calibrate.pinn.seeds=[0,1]")
    a = ap.parse_args(argv)
    engines = [e.strip() for e in a.engines.split(",") if e.strip()]
    for e in engines:
        if e not in ("fv", "pinn"):
            print(f"pinn_twins: unknown engine {e!r}; expected fv, pinn", file=sys.stderr)
            return 2
    if a.trials < 1 or a.noise_mm <= 0:
        print("pinn_twins: need --trials >= 1 and --noise-mm > 0", file=sys.stderr)
        return 2
    try:
        twin = compose_calibrate(["experiment=calibration_twins", "case=c4"] + a.override, check=True)
    except ValueError as e:
        print(f"pinn_twins: {e}", file=sys.stderr)
        return 2
    spec = spec_from_config(twin.calibrate)
    tw = dict(_plain(twin.calibrate.twins))
    if a.trials > int(tw["n_trials"]):
        print(f"pinn_twins: --trials {a.trials} exceeds the twin study's {tw['n_trials']}", file=sys.stderr)
        return 2
    truths = draw_truths(spec, tw)[:a.trials]
    kind_index = [str(k) for k in tw["data"]].index("points10")  # the twin study's noise stream of P1-P10
    bounds = [f"calibrate.bounds.{p}=[{lo},{hi}]" for p, (lo, hi) in spec.bounds.items()]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="pinn_twins_"))
    rows: list = []
    try:
        base = compose_calibrate(["case=c4", f"reference.cache_dir={tmp / 'truths'}"] + a.override)
        runs = solve_batch(base.case, base.reference, [dict(zip(spec.params, map(float, t))) for t in truths],
                           spec.workers)
        pts = np.array(base.case.observation_points_m, float)
        for trial, (truth, run) in enumerate(zip(truths, runs)):
            b = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), a.noise_mm, run.x, run.y)
            rng = np.random.default_rng([spec.seed, trial, kind_index, int(round(a.noise_mm * 1000))])
            h = np.maximum(noisy(b.extract(run), b.scale, a.noise_mm, rng), 0.0)
            obs = tmp / f"twin{trial}.csv"
            write_text(obs, "x,y,t,h\n" + "".join(f"{float(x)!r},{float(y)!r},{float(base.case.t_max)!r},"
                                                  f"{float(v)!r}\n" for x, y, v in zip(pts[:, 0], pts[:, 1], h)))
            for engine in engines:
                ov = ["case=c4", f"data.observations={obs}", f"calibrate.noise_mm={a.noise_mm}",
                      f"reference.cache_dir={tmp / f'cache{trial}_{engine}'}", f"calibrate.engine={engine}"]
                ov += bounds + a.override + (a.pinn_override if engine == "pinn" else [])
                cfg = compose_calibrate(ov)
                load = os.getloadavg()[0]
                t0 = time.perf_counter()
                rep = calibrate(cfg, tmp / f"{engine}{trial}", log=lambda m: None)
                wall = time.perf_counter() - t0
                mis = next(iter(rep["misfit_at_estimate"].values()))
                for i, p in enumerate(spec.params):
                    s = rep["parameters"][p]
                    tv = float(truth[i])
                    rows.append({"case": "c4", "trial": trial, "engine": engine, "param": p, "truth": tv,
                                 "estimate": s["estimate"], "q05": s["interval_90"][0], "q95": s["interval_90"][1],
                                 "width_90": s["width_90"], "error": s["estimate"] - tv,
                                 "covered": int(s["interval_90"][0] <= tv <= s["interval_90"][1]),
                                 "crb_width_90": s.get("crb_width_90", float("nan")),
                                 "identifiable": int(s["identifiable"]), "misfit_rms_mm": mis["rms"] * 1e3,
                                 "wall_s": wall, "solver_runs": rep["cost"]["solver_runs"],
                                 "pinn_runs": rep["cost"].get("pinn_runs", 0),
                                 "members": " ".join(f"{v:.3f}" for v in s.get("members", [])),
                                 "cpu": cpu_name().replace(",", " "), "cores": os.cpu_count(), "load_1min": load})
                est = ", ".join(f"{p} {rep['parameters'][p]['estimate']:.2f}" for p in spec.params)
                print(f"trial {trial} {engine}: {est} (truth {', '.join(f'{v:.2f}' for v in truth)}), "
                      f"{wall:.0f} s wall", flush=True)
                _write_csv(out / "pinn_twins_c4.csv", rows, COLUMNS)
        print(f"-> {out / 'pinn_twins_c4.csv'} ({len(rows)} rows)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
