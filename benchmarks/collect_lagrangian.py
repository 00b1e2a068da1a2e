"""Assemble benchmarks/results/lagrangian_summary.csv: the Lagrangian frame (experiment=lagrangian) on every 2D scene.

Each run is `python train.py experiment=lagrangian case=<case> seed=S hydra.run.dir=outputs/s10_<name>/seedS` (sessions 11, 12: s11_, s12_) with one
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
    # session 11 (outputs/s11_<name>/seedS)
    ("c4", "outputs/s11_lbfgs/seed0", "trainer.lbfgs_steps=300 optim.lbfgs_resample_every=100"),
    ("c4", "outputs/s11_late15/seed0", "model.late_map_start=0.15 (at commit 5f7f297, since removed)"),
    ("c4", "outputs/s11_mp1/seed0", "loss.mass_power=1"),
    ("c4", "outputs/s11_mp1/seed3", "loss.mass_power=1"),
    ("c4", "outputs/s11_mp1/seed4", "loss.mass_power=1"),
    ("c4", "outputs/s11_md/seed0", "data.label_density=mass"),
    ("c4", "outputs/s11_mp1mir/seed3", "loss.mass_power=1 model.mirror_y=true"),
    ("c4", "outputs/s11_mp1proj/seed4", "loss.mass_power=1 physics.friction_law=projection physics.velocity_smoothing=0.02"),
    ("c4", "outputs/s11_mp1lw3/seed4", "loss.mass_power=1 loss.late_weight=3"),
    ("c4", "outputs/s11_mp05/seed0", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed1", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed2", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed3", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed4", "loss.mass_power=0.5 (the preset's value since session 11)"),
    # session 12 (outputs/s12_<name>/seedS; the preset is session 11's)
    ("pseudo2d_20", "outputs/s12_s20/seed0", ""),
    ("c4", "outputs/s12_mom10/seed0", "loss.w_momentum=10 data.label_time_groups=50"),
    ("c4", "outputs/s12_mom3/seed0", "loss.w_momentum=3 data.label_time_groups=50"),
    ("c4", "outputs/s12_proj/seed0", "physics.friction_law=projection physics.velocity_smoothing=0.02"),
    ("c4", "outputs/s12_edge10/seed0", "model.hard_ic_edge_width=0.01"),
    ("c4", "outputs/s12_edge10/seed3", "model.hard_ic_edge_width=0.01"),
    ("c4", "outputs/s12_tail/seed0", "model.tail_feature=true"),
    ("c4", "outputs/s12_tail/seed3", "model.tail_feature=true"),
    ("c4", "outputs/s12_noema/seed0", "optim.ema_decay=0"),
    ("c4", "outputs/s12_noema/seed3", "optim.ema_decay=0"),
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
