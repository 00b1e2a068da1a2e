"""trainer.keep_freed_memory (avalanche_pinn/allocator.py) off and on: training time, kernel time, peak memory.

Runs `python train.py <experiment> trainer.epochs=E trainer.lbfgs_steps=0` in subprocesses, alternating off / on
for --rounds rounds (one job at a time: run it on an otherwise idle machine), and checks that both settings end
at the same loss (the setting must not change the arithmetic). Writes benchmarks/results/allocator.csv.
Usage: python -m benchmarks.allocator [--experiment data_free] [--epochs 150] [--rounds 2] [--threads 1]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import pandas as pd

from benchmarks.run import RESULTS, ROOT, RUNS, machine_label


def job(experiment: str, epochs: int, keep: bool, threads: int) -> dict:
    run_dir = RUNS / f"allocator_{'on' if keep else 'off'}"
    args = [sys.executable, str(ROOT / "train.py"), f"experiment={experiment}", f"trainer.epochs={epochs}",
            "trainer.lbfgs_steps=0", f"trainer.val_every={10 * epochs}", "trainer.progress_bar=false",
            "trainer.accelerator=cpu", f"trainer.keep_freed_memory={str(keep).lower()}", f"hydra.run.dir={run_dir}"]
    env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads)}
    started = time.perf_counter()
    proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    metrics = json.loads((run_dir / "metrics.json").read_text())
    if status != 0 or metrics.get("status") != "ok":
        raise SystemExit(f"allocator benchmark: the run failed: {proc.stderr.read().strip().splitlines()[-1:]}")
    loss = pd.read_csv(run_dir / "loss_history.csv")["loss"].iloc[-1]
    return {"keep_freed_memory": keep, "train_time_s": metrics["train_time_s"], "wall_s": round(wall, 2),
            "user_cpu_s": round(usage.ru_utime, 2), "kernel_cpu_s": round(usage.ru_stime, 2),
            "minor_page_faults": usage.ru_minflt, "peak_rss_mb": round(usage.ru_maxrss / 1024, 1),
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
    frame.to_csv(RESULTS / "allocator.csv", index=False)
    mean = frame.groupby("keep_freed_memory")[["train_time_s", "kernel_cpu_s", "peak_rss_mb"]].mean()
    print(mean.round(2).to_string())
    print(f"speed-up (train time, off / on): {mean.train_time_s[False] / mean.train_time_s[True]:.2f}x; "
          f"final loss identical across all runs: {same} ({dict(losses)})")
    print(f"wrote {RESULTS / 'allocator.csv'}")


if __name__ == "__main__":
    main()
