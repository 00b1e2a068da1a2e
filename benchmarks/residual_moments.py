"""The momentum residual integrated over the whole mass, for finished Lagrangian runs (model.frame=lagrangian).

For each run folder: residual_moments.csv written into it (what a run makes itself since session 12; this recomputes
it for older runs from their checkpoint, pipeline.load_run) and a row in
benchmarks/results/lagrangian_residual_moments.csv with the run's IoU and the moments at a few times: the
mass-weighted mean of R_x (the total momentum's balance: negative = the mass accelerates downslope less than its
forces demand) and the virial, the trace of the first moment (negative = the residual points inward: the deposit
spreads less, or contracts more, than its forces demand). Both in g. Usage (from the repository root):

    python -m benchmarks.residual_moments outputs/s11_mp05/seed0 outputs/s12_mom10/seed0 ...
"""
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from avalanche_pinn.evaluation.evaluate2d import residual_moment_rms, residual_moments_on_reference
from avalanche_pinn.pipeline import load_run
from avalanche_pinn.reference.api import load_or_compute

TARGET = Path("benchmarks/results/lagrangian_residual_moments.csv")
TIMES = (0.05, 0.1, 0.2, 0.5, 1.0)  # s; the nearest snapshot of the reference's


def moments_of(run: Path) -> pd.DataFrame:
    cfg, module, _ = load_run(run)
    net = module.scored_net.eval()
    if not hasattr(net, "residual_moments_over_time"):
        raise SystemExit(f"{run}: not a Lagrangian run (model.frame={cfg.model.get('frame', 'eulerian')})")
    reference = load_or_compute(module.scene, cfg.reference)
    frame = pd.DataFrame(residual_moments_on_reference(net, reference, module.constants))
    frame.to_csv(run / "residual_moments.csv", index=False)
    return frame


def main(runs: list[str]) -> None:
    if not runs:
        raise SystemExit("usage: python -m benchmarks.residual_moments RUN_DIR [RUN_DIR ...]")
    torch.set_num_threads(1)
    previous = pd.read_csv(TARGET) if TARGET.is_file() else pd.DataFrame(columns=["run_dir"])
    rows = []
    for name in runs:
        run = Path(name)
        frame = moments_of(run)
        metrics = json.loads((run / "metrics.json").read_text())
        row = {"run_dir": name, "iou_mean": metrics.get("iou_mean"), "rmse_h_global_m": metrics.get("rmse_h_global_m")}
        for t in TIMES:
            k = int(np.argmin(np.abs(frame.t.to_numpy() - t)))
            row[f"mean_rx_g_{t:g}s"] = frame.mean_rx_g[k]
            row[f"virial_g_{t:g}s"] = frame.first_xx_g[k] + frame.first_yy_g[k]
        row["residual_moment_rms_g"] = residual_moment_rms(frame)
        rows.append(row)
    new = pd.DataFrame(rows)
    table = pd.concat([previous[~previous.run_dir.isin(new.run_dir)], new], ignore_index=True)
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(TARGET, index=False)
    print(new.round(3).to_string(index=False))


if __name__ == "__main__":
    main(sys.argv[1:])
