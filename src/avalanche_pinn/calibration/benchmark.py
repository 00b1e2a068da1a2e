"""Wall time of one two-parameter fv calibration of C4 from ten points (P1-P10), cold cache:
`python -m avalanche_pinn.calibration.benchmark [--out results/calibration] [--workers 2]`.

The observations are the reference's own P1-P10 at the case's angles (made first, not timed); the calibration runs
as `python calibrate.py case=c4 data.observations=<that csv> calibrate.params=[delta_deg,phi_deg]` in a subprocess
with an empty cache folder, timed from start to exit. Appends a row to <out>/benchmark.csv.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..provenance import cpu_name

ROOT = Path(__file__).resolve().parents[3]


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m avalanche_pinn.calibration.benchmark", description=__doc__)
    ap.add_argument("--out", default="results/calibration")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--case", default="c4")
    a = ap.parse_args(argv)
    out = Path(a.out)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        subprocess.run([sys.executable, str(ROOT / "reference.py"), f"case={a.case}", f"hydra.run.dir={tmp / 'ref'}",
                        f"reference.cache_dir={tmp / 'obs_cache'}", "reference.progress=false"],
                       check=True, env=env, capture_output=True)
        obs = tmp / "ref" / "observations.csv"
        run_dir = tmp / "cal"
        cmd = [sys.executable, str(ROOT / "calibrate.py"), f"case={a.case}", f"data.observations={obs}",
               "calibrate.params=[delta_deg,phi_deg]", f"calibrate.workers={a.workers}",
               f"hydra.run.dir={run_dir}", f"reference.cache_dir={tmp / 'cold_cache'}"]
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        p = subprocess.run(cmd, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if p.returncode != 0:
            print(p.stderr, file=sys.stderr)
            return p.returncode
        print(p.stdout.strip())
        rep = json.loads((run_dir / "calibration.json").read_text())
    c = rep["cost"]
    refine = (rep.get("design") or {}).get("refine")
    row = {"case": a.case, "params": "delta_deg+phi_deg", "observations": "P1-P10", "workers": a.workers,
           "design": f"two stages: {c['design_runs']} + {c['refine_runs']}" if refine else f"one stage: {c['design_runs']}",
           "wall_s": round(wall, 2), "calibration_wall_s": round(c["wall_time_s"], 2),
           "design_wall_s": round(c["design_wall_s"], 2), "emulator_fit_s": round(c["emulator_fit_s"], 2),
           "posterior_s": round(c["posterior_s"], 2), "refine_wall_s": round(c.get("refine_wall_s", 0.0), 2),
           "solver_runs": c["solver_runs"],
           "from_cache": c["solver_runs_from_cache"], "dx_m": rep["reference"]["dx"], "target_s": 120,
           "load_avg_1min_before": round(load, 2), "load_avg_1min_after": round(os.getloadavg()[0], 2),
           "delta_estimate": round(rep["parameters"]["delta_deg"]["estimate"], 3),
           "delta_q05": round(rep["parameters"]["delta_deg"]["interval_90"][0], 3),
           "delta_q95": round(rep["parameters"]["delta_deg"]["interval_90"][1], 3),
           "phi_identifiable": rep["parameters"]["phi_deg"]["identifiable"],
           "cpu": cpu_name().replace(",", " "), "cores": os.cpu_count()}
    out.mkdir(parents=True, exist_ok=True)
    path = out / "benchmark.csv"
    header = ",".join(row)
    lines = path.read_text().splitlines() if path.is_file() else [header]
    if lines[0] != header:  # older rows keep their values under the same column names; new columns left empty
        old_cols = lines[0].split(",")
        old = [dict(zip(old_cols, ln.split(","))) for ln in lines[1:] if ln.strip()]
        lines = [header] + [",".join(o.get(k, "") for k in row) for o in old]
    lines.append(",".join(str(v) for v in row.values()))
    from ..io import write_text

    write_text(path, "\n".join(lines) + "\n")
    print(f"benchmark: {wall:.1f} s wall (target 120 s) -> {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
