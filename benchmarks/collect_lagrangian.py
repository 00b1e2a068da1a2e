"""Assemble benchmarks/results/lagrangian_summary.csv: the Lagrangian frame (experiment=lagrangian) on every 2D scene.

Each run is `python train.py experiment=lagrangian case=<case> seed=S hydra.run.dir=outputs/s10_<name>/seedS` with one
torch thread, two side by side (README "2D in the Lagrangian frame"). outputs/ is not in git: a run folder that is
gone keeps its row from the CSV already written. Usage (from the repository root): python -m benchmarks.collect_lagrangian
"""
import json
from pathlib import Path

import pandas as pd

TARGET = Path("benchmarks/results/lagrangian_summary.csv")
# (case, run folder, overrides beyond experiment=lagrangian case=... seed=...)
RUNS = [
    ("c4", "outputs/s10_rel5/seed0", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_rel5/seed1", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_rel5/seed2", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_lagc4/seed0", ""),
    ("c4", "outputs/s10_lagc4/seed3", ""),
    ("c4", "outputs/s10_lagc4/seed4", ""),
    ("c1", "outputs/s10_lagc1/seed0", ""),
    ("c2", "outputs/s10_lagc2/seed0", ""),
    ("c3", "outputs/s10_lagc3/seed0", ""),
    ("pseudo2d_15", "outputs/s10_lags15/seed0", ""),
    ("pseudo2d_30", "outputs/s10_lags30/seed0", ""),
    ("c4", "outputs/s10_laglw3/seed0", "loss.late_weight=3"),
    ("c4", "outputs/s10_laglw3/seed3", "loss.late_weight=3"),
]
KEEP = ("status", "train_time_s", "epochs", "rmse_h_global_m", "iou_mean", "iou_final", "volume_ratio_min",
        "volume_ratio_final", "volume_ratio_max", "area_excess_pct", "mean_speed_peak_m_s", "mean_speed_ref_peak_m_s",
        "holdout_loss")


def main() -> None:
    previous = pd.read_csv(TARGET) if TARGET.is_file() else pd.DataFrame(columns=["run_dir"])
    rows = []
    for case, run, overrides in RUNS:
        path = Path(run) / "metrics.json"
        if not path.is_file():
            kept = previous[previous.run_dir == run]
            print(f"{run}: no metrics.json, " + ("row kept from the CSV" if len(kept) else "skipped"))
            rows.extend(kept.to_dict("records"))
            continue
        metrics = json.loads(path.read_text())
        info = json.loads((Path(run) / "run_info.json").read_text())
        seed = int(Path(run).name.removeprefix("seed"))
        rows.append({"case": case, "seed": seed, "overrides": overrides, **{k: metrics.get(k) for k in KEEP},
                     "git_commit": info.get("git_commit"), "run_dir": run})
    frame = pd.DataFrame(rows)
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(TARGET, index=False)
    print(frame.drop(columns=["run_dir", "git_commit"]).round(4).to_string(index=False))


if __name__ == "__main__":
    main()
