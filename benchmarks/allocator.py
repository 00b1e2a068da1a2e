"""trainer.keep_freed_memory (avalanche_pinn/allocator.py) off and on: training time, kernel time, peak memory.

Runs `python train.py <experiment> trainer.epochs=E trainer.lbfgs_steps=0` in subprocesses, alternating off / on
for --rounds rounds (one job at a time: run it on an otherwise idle machine), and checks that both settings end
at the same loss (the setting must not change the arithmetic). Writes results/allocator/allocator.csv (recorded in its manifest).
Usage: python -m benchmarks.allocator [--experiment data_free] [--epochs 150] [--rounds 2] [--threads 1]
"""
from __future__ import annotations

import argparse
import os

import pandas as pd

from benchmarks.run import RUNS, machine_label, train_job
from benchmarks.study import invocation, record, study_dir


def job(experiment: str, epochs: int, keep: bool, threads: int) -> dict:
    setting = str(keep).lower()
    overrides = [f"experiment={experiment}", f"trainer.epochs={epochs}", "trainer.lbfgs_steps=0",
                 f"trainer.val_every={10 * epochs}", f"trainer.keep_freed_memory={setting}"]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    run = train_job(f"allocator_{'on' if keep else 'off'}", overrides, gpu=False, env=env)
    if run["metrics"].get("status") != "ok":
        raise SystemExit("allocator benchmark: the run failed (see above)")
    loss = pd.read_csv(RUNS / f"allocator_{'on' if keep else 'off'}" / "loss_history.csv")["loss"].iloc[-1]
    return {"keep_freed_memory": keep, "train_time_s": run["metrics"]["train_time_s"], "wall_s": round(run["wall_s"], 2),
            "user_cpu_s": round(run["user_cpu_s"], 2), "kernel_cpu_s": round(run["kernel_cpu_s"], 2),
            "minor_page_faults": run["minor_page_faults"], "peak_rss_mb": round(run["peak_rss_mb"], 1),
            "final_loss": float(loss)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", default="data_free")
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args()
    rows = []
    for r in range(args.rounds):
        for keep in (False, True):
            row = {"round": r, **job(args.experiment, args.epochs, keep, args.threads)}
            print(row, flush=True)
            rows.append(row)
    frame = pd.DataFrame(rows)
    losses = frame.groupby("keep_freed_memory")["final_loss"].unique()
    same = len(set(frame["final_loss"])) == 1
    frame["experiment"], frame["epochs"] = args.experiment, args.epochs
    frame["machine"] = machine_label(False).rsplit(",", 1)[0] + f", {args.threads} threads"
    frame["load_avg_1min_at_end"] = os.getloadavg()[0]
    out = study_dir("allocator") / "allocator.csv"
    frame.to_csv(out, index=False)
    record(out, "Off and on, two rounds", invocation("benchmarks.allocator"), frame["machine"].iloc[0])
    mean = frame.groupby("keep_freed_memory")[["train_time_s", "kernel_cpu_s", "peak_rss_mb"]].mean()
    print(mean.round(2).to_string())
    print(f"speed-up (train time, off / on): {mean.train_time_s[False] / mean.train_time_s[True]:.2f}x; "
          f"final loss identical across all runs: {same} ({dict(losses)})")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
