"""The delta at which the k_ap = 1 reference reproduces the paper's TITAN2D final wetted area of C1-C4 (phi at the
case value): `python -m avalanche_pinn.calibration.titan2d [--out results/calibration] [--cache-dir DIR]`.

Each case is one calibration of delta alone against one observation, the final wetted area (h > H0/50) with sigma
calibrate.area_sigma_m2; the published areas are in titan2d_areas.csv next to this file (paper table metrics_2d,
column area_titan2d_final_m2). Writes titan2d_area_delta.csv and one calibration folder per case.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

AREAS_FILE = Path(__file__).with_name("titan2d_areas.csv")


def titan2d_areas() -> dict:
    out = {}
    for line in AREAS_FILE.read_text().splitlines():
        if line.startswith("#") or line.startswith("case") or not line.strip():
            continue
        c, a = line.split(",")
        out[c.strip()] = float(a)
    return out


def compose(case: str, overrides: list):
    from hydra import compose as hcompose
    from hydra import initialize_config_dir

    conf = Path(__file__).resolve().parents[3] / "conf"
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return hcompose(config_name="calibrate", overrides=[f"case={case}"] + overrides)


def run(out: Path, bounds: tuple, n_design: int, cache_dir: str | None, workers: int, extra: list) -> Path:
    from ..io import write_text
    from .run import calibrate, final_lines

    rows = []
    for case, area in titan2d_areas().items():
        ov = ["calibrate.params=[delta_deg]", f"calibrate.bounds.delta_deg=[{bounds[0]},{bounds[1]}]",
              f"calibrate.observed_area_m2={area}", f"calibrate.n_design={n_design}", f"calibrate.workers={workers}"]
        if cache_dir:
            ov.append(f"reference.cache_dir={cache_dir}")
        cfg = compose(case, ov + list(extra))
        t0 = time.perf_counter()
        rep = calibrate(cfg, out / f"titan2d_{case}")
        print("\n".join(final_lines(rep, out / f"titan2d_{case}")), flush=True)
        s = rep["parameters"]["delta_deg"]
        m = rep["misfit_at_estimate"]["wetted_area"]
        rows.append({"case": case, "area_titan2d_m2": area, "phi_deg_fixed": rep["fixed"]["phi_deg"],
                     "delta_estimate_deg": s["estimate"], "delta_q05_deg": s["interval_90"][0],
                     "delta_q95_deg": s["interval_90"][1], "identifiable": s["identifiable"],
                     "area_at_estimate_m2": m["fitted"][0], "area_design_max_m2": rep["design_max"]["wetted_area"],
                     "area_misfit_sigma": m["rms_whitened"],
                     # within 2 sigma at the estimate: the area is reproduced; else the closest the solver gets
                     "reached": bool(m["rms_whitened"] <= 2.0), "crb_width_90_deg": s.get("crb_width_90"),
                     "solver_runs": rep["cost"]["solver_runs"], "wall_s": time.perf_counter() - t0,
                     "bounds_deg": f"{bounds[0]}-{bounds[1]}"})
    cols = list(rows[0].keys())
    lines = [",".join(cols)]
    for r in rows:
        lines.append(",".join(f"{r[c]:.6g}" if isinstance(r[c], float) else str(r[c]) for c in cols))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "titan2d_area_delta.csv"
    write_text(path, "\n".join(lines) + "\n")
    print(f"wrote {path}")
    return path


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.titan2d", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--delta-bounds", nargs=2, type=float, default=(18.0, 44.0), metavar=("LO", "HI"))
    ap.add_argument("--n-design", type=int, default=20)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides, e.g. reference.dx=0.01")
    a = ap.parse_args(argv)
    try:
        run(Path(a.out), tuple(a.delta_bounds), a.n_design, a.cache_dir, a.workers, a.overrides)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
