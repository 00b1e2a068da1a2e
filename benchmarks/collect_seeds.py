"""Assemble benchmarks/results/data_free_seeds_c4.csv: C4 without deposit data (and with it) over repeated runs.

Every run is `python train.py experiment=data_free seed=S [overrides] ...` with one torch thread, two side by side
(README "2D without deposit data", "Run to run"): the same seed does not give the same run twice (training is
chaotic: two runs of one seed part at the 6th digit of the loss by step 50 and end tens of IoU points apart), so
each row is one draw. Runs made before metrics.json carried `holdout_loss` are scored from their checkpoint
(pipeline.score_run). Usage (from the repository root): python -m benchmarks.collect_seeds
"""
import json
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from avalanche_pinn.pipeline import score_run

RESULTS = Path("benchmarks/results")
RUNS = {
    # variant: run folders (outputs/<name> single runs; multirun/restarts_c4*/<job> seed sweeps
    # `python train.py -m experiment=data_free [loss.w_data=50] seed=0,1,2,3 hydra.sweep.dir=multirun/restarts_c4[_data]`)
    "data_free": ["outputs/df_p_r250", "outputs/df_seed1", "outputs/df_seed2", "outputs/df_seed3", "outputs/df_seed4",
                  "outputs/df_seed5"] + [f"multirun/restarts_c4/{j}" for j in range(4)],
    "data_free physics.friction_law=projection": [f"outputs/df_proj_seed{s}" for s in range(4)],
    "data_free loss.w_data=50": ["outputs/df_plus_data", "outputs/dfd_seed1"] + [f"multirun/restarts_c4_data/{j}" for j in range(4)],
}
KEEP = ("train_time_s", "rmse_h_global_m", "iou_mean", "iou_final", "volume_ratio_min", "area_excess_pct",
        "mean_speed_peak_m_s", "holdout_loss", "holdout_loss_pde", "holdout_loss_volume")


def main() -> None:
    rows = []
    for variant, dirs in RUNS.items():
        for run in dirs:
            path = Path(run) / "metrics.json"
            if not path.is_file():
                print(f"skipped {run}: no metrics.json")
                continue
            metrics = json.loads(path.read_text())
            if "holdout_loss" not in metrics:
                metrics.update(score_run(run))
            info = json.loads((Path(run) / "run_info.json").read_text())
            rows.append({"variant": variant, "seed": int(OmegaConf.load(Path(run) / ".hydra" / "config.yaml").seed),
                         **{k: metrics.get(k) for k in KEEP}, "git_commit": info.get("git_commit"), "run_dir": run})
    frame = pd.DataFrame(rows)
    frame.to_csv(RESULTS / "data_free_seeds_c4.csv", index=False)
    print(frame.drop(columns=["run_dir", "git_commit"]).round(4).to_string(index=False))
    for variant, sub in frame.groupby("variant", sort=False):
        rho = sub["holdout_loss"].rank().corr(sub["iou_mean"].rank())
        print(f"{variant}: {len(sub)} runs, IoU mean {sub.iou_mean.mean():.3f} min {sub.iou_mean.min():.3f} max "
              f"{sub.iou_mean.max():.3f}, >= 0.69 in {(sub.iou_mean >= 0.69).sum()}; V/V0 min >= 0.95 in "
              f"{(sub.volume_ratio_min >= 0.95).sum()}; RMSE max {sub.rmse_h_global_m.max() * 1e3:.2f} mm; "
              f"Spearman(holdout_loss, IoU) = {rho:+.2f}")
    print(f"wrote {RESULTS / 'data_free_seeds_c4.csv'}")


if __name__ == "__main__":
    main()
