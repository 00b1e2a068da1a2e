"""How smooth the reference's final deposit map is in the angles, at the scale of the map's Cramer-Rao bound:
`python -m avalanche_pinn.calibration.roughness [--out results/calibration] [--setting reference.cfl=0.2 ...]`.

At one angle set (C4, delta 26.3, phi 27.1 deg: inside the twin prior) and per reference setting: the sensitivities
J from central differences at +-fd_step (0.5 deg, what the calibration's bound uses), then solves at small offsets
of each angle alone. Per offset, with the map whitened by 1 mm (the twin study's noise):
- ``norm_change``: ||f(theta + d) - f(theta)||, the map's change; ``norm_linear``: ||J d||, the change J predicts;
- ``norm_remainder``: ||f(theta + d) - f(theta) - J d||, what J does not explain (0 for a smooth map, at small d);
- ``apparent_<angle>``: the offset a smooth model with these sensitivities reads from that change (least squares
  of the change on J), and ``apparent_error_sd``: its error in the bound's standard deviations (joint, 1 mm).
A remainder of order 1 or more at offsets of a bound's sd means that the solver's map is not differentiable at the
posterior's scale: no estimator built on its smooth part can reach the bound computed from its 0.5 deg slopes.
One CSV row per setting, angle and offset in <out>/solver_roughness_c4.csv.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from .spec import compose_calibrate

COLUMNS = ("setting", "param", "offset_deg", "norm_change", "norm_linear", "norm_remainder", "apparent_delta_deg",
           "apparent_phi_deg", "apparent_error_sd", "crb_sd_delta_deg", "crb_sd_phi_deg", "cells_changed",
           "solve_wall_s", "cpu", "cores")
OFFSETS = (-0.2, -0.1, -0.05, -0.02, 0.02, 0.05, 0.1, 0.2)


def scan(overrides: list, at: np.ndarray, offsets=OFFSETS, noise_m: float = 1e-3, workers: int = 2) -> list:
    """Rows (COLUMNS, less setting/cpu/cores) of one reference setting: the map's change against J's prediction."""
    from . import posterior as post
    from .forward import solve_batch
    from .spec import spec_from_config

    cfg = compose_calibrate(["case=c4"] + overrides)
    spec = spec_from_config(cfg.calibrate)
    names = list(spec.params)
    lo, hi = spec.lo_hi()
    fd = post.fd_points(at, np.full(len(at), spec.fd_step_deg), lo, hi)
    pts = [np.asarray(at, float)] + fd
    for i in range(len(at)):
        pts += [at + np.eye(len(at))[i] * d for d in offsets]
    t0 = time.perf_counter()
    runs = solve_batch(cfg.case, cfg.reference, [dict(zip(names, map(float, p))) for p in pts], workers)
    wall = (time.perf_counter() - t0) / len(pts)
    f = [r.h.ravel() / noise_m for r in runs]
    J = post.jacobian_from_points(f[1:1 + len(fd)], fd)
    sd = post.cramer_rao(J, 1.0)["sd"]
    rows, k = [], 1 + len(fd)
    for i, name in enumerate(names):
        for d in offsets:
            dth = np.eye(len(at))[i] * d
            change = f[k] - f[0]
            k += 1
            app = np.linalg.lstsq(J, change, rcond=None)[0]
            rows.append({"param": name, "offset_deg": d, "norm_change": float(np.linalg.norm(change)),
                         "norm_linear": float(np.linalg.norm(J @ dth)),
                         "norm_remainder": float(np.linalg.norm(change - J @ dth)),
                         "apparent_delta_deg": float(app[names.index("delta_deg")]),
                         "apparent_phi_deg": float(app[names.index("phi_deg")]),
                         "apparent_error_sd": float((app[i] - d) / sd[i]),
                         "crb_sd_delta_deg": float(sd[names.index("delta_deg")]),
                         "crb_sd_phi_deg": float(sd[names.index("phi_deg")]),
                         "cells_changed": int(np.sum(np.abs(change) * noise_m > 1e-9)), "solve_wall_s": wall})
    return rows


def main(argv: list | None = None) -> int:
    from ..provenance import cpu_name
    from .report import _write_csv

    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.roughness", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--at", default="26.3,27.1", help="delta_deg,phi_deg")
    ap.add_argument("--setting", action="append", default=None,
                    help="reference overrides of one setting, space-separated (repeatable; default: the defaults, "
                         "reference.cfl=0.2, reference.cfl=0.1, reference.order=1)")
    ap.add_argument("--override", action="append", default=[], help="an override for every setting (tests)")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    try:
        at = np.array([float(v) for v in a.at.split(",")])
        if at.size != 2:
            raise ValueError
    except ValueError:
        print(f"roughness: --at {a.at!r} must be delta_deg,phi_deg", file=sys.stderr)
        return 2
    settings = a.setting if a.setting is not None else ["", "reference.cfl=0.2", "reference.cfl=0.1",
                                                         "reference.order=1"]
    overrides = [["calibrate.params=[delta_deg,phi_deg]", "reference.cache=false"] + s.split() + a.override
                 for s in settings]
    try:  # every setting's config checked before any solve or file
        for ov in overrides:
            compose_calibrate(["case=c4"] + ov, check=True)
    except ValueError as e:
        print(f"roughness: {e}", file=sys.stderr)
        return 2
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "solver_roughness_c4.csv"
    rows = []
    for s, ov in zip(settings, overrides):
        for r in scan(ov, at, workers=a.workers):
            rows.append({"setting": s or "default", **r, "cpu": cpu_name().replace(",", " "), "cores": os.cpu_count()})
            print(f"{s or 'default':20s} {r['param']:9s} {r['offset_deg']:+.2f}: change {r['norm_change']:6.2f} "
                  f"linear {r['norm_linear']:6.2f} remainder {r['norm_remainder']:6.2f} "
                  f"apparent error {r['apparent_error_sd']:+6.2f} sd", flush=True)
        _write_csv(path, rows, COLUMNS)
    print(f"-> {path} ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
