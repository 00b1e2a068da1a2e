"""Engines side by side on one twin: `python -m avalanche_pinn.calibration.pinn_demo [--out results/calibration]`.

C4's P1-P10 made by the reference at delta_true = 26 deg (the case's 28 deg is where both engines start or centre),
phi at the case's 24 deg, plus 1 mm of Gaussian noise (seed 0), written to <out>/pinn_twin_c4_points.csv; then
    python calibrate.py case=c4 data.observations=<that csv> calibrate.params=[delta_deg]                       (fv)
    python calibrate.py case=c4 data.observations=<that csv> calibrate.params=[delta_deg] calibrate.engine=pinn (pinn)
in-process, one after the other, each timed from its start; one row per engine in <out>/pinn_vs_fv.csv and each
calibration.json as <out>/twin_c4_<engine>_calibration.json.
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

ROOT = Path(__file__).resolve().parents[3]
COLUMNS = ("engine", "case", "param", "truth", "estimate", "q05", "q95", "width_90", "error", "covered",
           "crb_width_90", "identifiable", "misfit_rms_mm", "wall_s", "solver_runs", "pinn_runs", "members", "cpu",
           "cores")


def _compose(overrides: list):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="calibrate", overrides=overrides)


def main(argv: list | None = None) -> int:
    from ..io import write_text
    from ..provenance import cpu_name
    from .forward import solve_batch
    from .observations import noisy, points_block
    from .run import calibrate

    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.pinn_demo", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--cache-dir", default=None, help="reference.cache_dir (default: a fresh temporary folder)")
    ap.add_argument("--delta", type=float, default=26.0)
    ap.add_argument("--noise-mm", type=float, default=1.0)
    ap.add_argument("--engines", default="fv,pinn")
    ap.add_argument("--override", action="append", default=[],
                    help="a config override for the truth's solve and both engines (tests: reference.dx=0.04)")
    ap.add_argument("--pinn-override", action="append", default=[],
                    help="a calibrate.* override for the pinn run (repeatable), e.g. calibrate.pinn.seeds=[0,1]")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="pinn_demo_"))
    cache = a.cache_dir or str(tmp / "cache")
    try:
        base = _compose(["case=c4", f"reference.cache_dir={cache}"] + a.override)
        truth = {"delta_deg": a.delta, "phi_deg": float(base.case.phi_deg)}
        run = solve_batch(base.case, base.reference, [truth], 1)[0]
        pts = np.array(base.case.observation_points_m, float)
        b = points_block(pts[:, 0], pts[:, 1], np.zeros(len(pts)), a.noise_mm, run.x, run.y)
        h = np.maximum(noisy(b.extract(run), b.scale, a.noise_mm, np.random.default_rng(0)), 0.0)
        obs = out / "pinn_twin_c4_points.csv"
        write_text(obs, "x,y,t,h\n" + "".join(f"{float(x)!r},{float(y)!r},{float(base.case.t_max)!r},{float(v)!r}\n"
                                              for x, y, v in zip(pts[:, 0], pts[:, 1], h)))
        rows = []
        for engine in [e.strip() for e in a.engines.split(",") if e.strip()]:
            ov = ["case=c4", f"data.observations={obs}", "calibrate.params=[delta_deg]",
                  f"calibrate.noise_mm={a.noise_mm}", f"reference.cache_dir={cache}", f"calibrate.engine={engine}"]
            ov += a.override
            if engine == "pinn":
                ov += a.pinn_override
            cfg = _compose(ov)
            t0 = time.perf_counter()
            rep = calibrate(cfg, tmp / engine, log=lambda m: None)
            wall = time.perf_counter() - t0
            shutil.copyfile(tmp / engine / "calibration.json", out / f"twin_c4_{engine}_calibration.json")
            s = rep["parameters"]["delta_deg"]
            mis = next(iter(rep["misfit_at_estimate"].values()))
            rows.append({"engine": engine, "case": "c4", "param": "delta_deg", "truth": a.delta,
                         "estimate": s["estimate"], "q05": s["interval_90"][0], "q95": s["interval_90"][1],
                         "width_90": s["width_90"], "error": s["estimate"] - a.delta,
                         "covered": int(s["interval_90"][0] <= a.delta <= s["interval_90"][1]),
                         "crb_width_90": s.get("crb_width_90", float("nan")), "identifiable": int(s["identifiable"]),
                         "misfit_rms_mm": mis["rms"] * 1e3, "wall_s": wall,
                         "solver_runs": rep["cost"]["solver_runs"], "pinn_runs": rep["cost"].get("pinn_runs", 0),
                         "members": " ".join(f"{v:.3f}" for v in s.get("members", [])),
                         "cpu": cpu_name().replace(",", " "), "cores": os.cpu_count()})
            print(f"{engine}: delta = {s['estimate']:.3f} deg [{s['interval_90'][0]:.3f}, {s['interval_90'][1]:.3f}] "
                  f"(truth {a.delta}), {wall:.0f} s wall", flush=True)
        fmt = lambda v: f"{v:.6g}" if isinstance(v, float) else str(v)  # noqa: E731
        write_text(out / "pinn_vs_fv.csv", "\n".join([",".join(COLUMNS)] + [
            ",".join(fmt(r[c]) for c in COLUMNS) for r in rows]) + "\n")
        print(f"-> {out / 'pinn_vs_fv.csv'}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
