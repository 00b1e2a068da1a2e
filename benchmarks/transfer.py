"""Transfer learning C4 -> C2 (paper section 6): training time for the transferred run to reach what the run from
scratch ends with, from the two runs' own histories.

    python train.py experiment=c4_cpu case=c2 hydra.run.dir=<scratch>
    python train.py experiment=c4_cpu case=c2 init_from=<c4 run>/checkpoints/last.ckpt hydra.run.dir=<transfer>
    python -m benchmarks.transfer <scratch> <transfer>      # -> results/transfer/transfer_c4_c2.csv

"Time to the same loss": the first logged step at which the transferred run's total loss is at or below the
scratch run's final Adam-stage loss, converted to training time by interpolating the validation history's clock
(validation time excluded). "Time to the same accuracy": the first validation at which the transferred run's IoU is
at least, and its RMSE at most, the scratch run's final validation values.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.study import invocation, record, study_dir  # noqa: E402


def clock(run: Path):
    """step -> training seconds, interpolated from the validation history (0 s at step 0)."""
    val = pd.read_csv(run / "validation_history.csv")
    steps = np.concatenate([[0], val["step"].to_numpy()])
    seconds = np.concatenate([[0.0], val["train_time_s"].to_numpy()])
    return lambda step: float(np.interp(step, steps, seconds))


def compare(scratch: Path, transfer: Path) -> dict:
    loss_s = pd.read_csv(scratch / "loss_history.csv")
    loss_t = pd.read_csv(transfer / "loss_history.csv")
    val_s = pd.read_csv(scratch / "validation_history.csv")
    val_t = pd.read_csv(transfer / "validation_history.csv")
    target_loss = float(loss_s.loc[loss_s.stage == "adam", "loss"].iloc[-1])
    adam_t = loss_t[loss_t.stage == "adam"]
    reached = adam_t[adam_t["loss"] <= target_loss]
    to_t = clock(transfer)
    time_to_loss = to_t(int(reached["step"].iloc[0])) if len(reached) else float("nan")
    final = val_s[val_s.step <= int(loss_s.loc[loss_s.stage == "adam", "step"].iloc[-1]) + 1].iloc[-1]
    ok = (val_t["iou_mean"] >= final["iou_mean"]) & (val_t["rmse_h_global_m"] <= final["rmse_h_global_m"])
    time_to_accuracy = float(val_t.loc[ok, "train_time_s"].iloc[0]) if ok.any() else float("nan")
    m_s = json.loads((scratch / "metrics.json").read_text())
    m_t = json.loads((transfer / "metrics.json").read_text())
    scratch_adam_s = clock(scratch)(int(loss_s.loc[loss_s.stage == "adam", "step"].iloc[-1]))
    return {
        "scratch_run": str(scratch), "transfer_run": str(transfer),
        "scratch_adam_final_loss": target_loss, "scratch_adam_time_s": round(scratch_adam_s, 1),
        "transfer_time_to_same_loss_s": round(time_to_loss, 1),
        "speedup_to_same_loss": round(scratch_adam_s / time_to_loss, 2) if time_to_loss > 0 else float("nan"),
        "scratch_adam_final_iou": float(final["iou_mean"]), "scratch_adam_final_rmse_m": float(final["rmse_h_global_m"]),
        "transfer_time_to_same_accuracy_s": round(time_to_accuracy, 1),
        "scratch_final_iou_mean": m_s.get("iou_mean"), "transfer_final_iou_mean": m_t.get("iou_mean"),
        "scratch_final_rmse_m": m_s.get("rmse_h_global_m"), "transfer_final_rmse_m": m_t.get("rmse_h_global_m"),
        "scratch_train_time_s": m_s.get("train_time_s"), "transfer_train_time_s": m_t.get("train_time_s"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("scratch", type=Path)
    parser.add_argument("transfer", type=Path)
    args = parser.parse_args()
    row = compare(args.scratch, args.transfer)
    out = study_dir("transfer") / "transfer_c4_c2.csv"
    pd.DataFrame([row]).to_csv(out, index=False)
    record(out, "Transferred against scratch", invocation("benchmarks.transfer"))
    for k, v in row.items():
        print(f"{k:36s} {v}")


if __name__ == "__main__":
    main()
