"""Issue 31's yardstick for finished 2D runs: per run, the bar's metrics against the k_ap = 1 reference; per
setting, case and budget, their seed statistics (results/<study>/manifest.json, `make report`) and the error
against the budget (the convergence figure).

    python -m avalanche_pinn.studies.pinn2d score RUN_OR_SWEEP_DIR ... --label march4 --csv results/pinn2d/runs.csv
    python -m avalanche_pinn.studies.pinn2d figure --csv results/pinn2d/runs.csv --out results/pinn2d/convergence.png

`score` recomputes the metrics from each run's fields.npz and the reference (evaluation/evaluate2d.compare, so runs
made before a metric existed are scored alike) and keeps the run's own `holdout_loss` and `train_time_s`. A row is
keyed by (label, case, seed, epochs): scoring a run again replaces its row. Only finished (`ok`) runs are scored.
The reference only scores here; nothing in this module chooses a value.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

import numpy as np
import pandas as pd

KEY = ("label", "case", "seed", "epochs")
# recomputed from fields.npz against the reference
SCORED = ("iou_mean", "rmse_h_global_m", "depth_l1_rel_mean", "speed_at_ref_rest_m_s", "volume_ratio_min",
          "volume_ratio_final", "h_max_final_m", "h_max_ref_final_m", "area_excess_pct", "rmse_h_at_points_final_m")
# the run's own, from metrics.json
OWN = ("train_time_s", "holdout_loss", "holdout_loss_pde")


def run_dirs(paths: Sequence[Path]) -> list[Path]:
    """The run folders among `paths`: a run folder itself, or a sweep's job folders."""
    from ..evaluation.run_folders import is_run_dir, job_dirs

    found = []
    for path in map(Path, paths):
        found += [path] if is_run_dir(path) else job_dirs(path)
    return found


def score_run(run_dir: Path, label: str) -> dict | None:
    """One row for a finished 2D run (None for a run that is not `ok`)."""
    from omegaconf import OmegaConf

    from ..evaluation.evaluate2d import compare
    from ..evaluation.run_folders import run_overrides
    from ..reference.api import load_or_compute
    from ..scenes import build_scene
    from ..scenes.scene2d import KINDS_2D

    metrics = json.loads((run_dir / "metrics.json").read_text())
    if metrics.get("status") != "ok":
        return None
    cfg = OmegaConf.load(run_dir / ".hydra" / "config.yaml")
    kind = OmegaConf.select(cfg, "case.kind", default=None)
    if kind not in KINDS_2D:
        raise ValueError(f"{run_dir}: case.kind={kind!r}; this yardstick is for 2D scenes ({', '.join(KINDS_2D)})")
    scene = build_scene(cfg.case)
    reference = load_or_compute(scene, cfg.reference)
    with np.load(run_dir / "fields.npz") as fields:
        pred = {k: fields[k] for k in ("h", "u", "v")}
    scalars, _ = compare(pred, reference, scene)
    info = run_dir / "run_info.json"
    row = {"label": label, "case": scene.name, "seed": int(cfg.seed), "epochs": int(cfg.trainer.epochs),
           **{k: scalars.get(k, np.nan) for k in SCORED}, **{k: metrics.get(k, np.nan) for k in OWN},
           "overrides": " ".join(run_overrides(run_dir)),
           "commit": json.loads(info.read_text()).get("git_commit", "") if info.is_file() else "",
           "run_dir": str(run_dir)}
    return row


def score(paths: Sequence[Path], label: str, csv: Path) -> pd.DataFrame:
    """Score the runs under `paths` as `label` into `csv` (rows with the same key replaced)."""
    rows = []
    for run_dir in run_dirs(paths):
        row = score_run(run_dir, label)
        if row is None:
            print(f"skipped (not ok): {run_dir}", file=sys.stderr)
            continue
        rows.append(row)
        print(f"{label} {row['case']} seed {row['seed']} {row['epochs']} epochs: IoU {100 * row['iou_mean']:.1f} %, "
              f"depth L1 {100 * row['depth_l1_rel_mean']:.0f} %, speed at reference rest "
              f"{row['speed_at_ref_rest_m_s']:.3f} m/s", flush=True)
    new = pd.DataFrame(rows)
    if csv.is_file() and len(new):
        old = pd.read_csv(csv)
        keep = ~old.set_index(list(KEY)).index.isin(new.set_index(list(KEY)).index)
        new = pd.concat([old[keep], new], ignore_index=True)
    elif csv.is_file():
        new = pd.read_csv(csv)
    new = new.sort_values(list(KEY)).reset_index(drop=True)
    csv.parent.mkdir(parents=True, exist_ok=True)
    from .. import io

    io.write_csv(csv, new)
    return new


PANELS = (("iou_mean", "mean IoU (%)", 100.0), ("depth_l1_rel_mean", "depth relative L1 (%)", 100.0),
          ("speed_at_ref_rest_m_s", "speed where the reference rests (m/s)", 1.0),
          ("holdout_loss", "holdout loss (its own physics)", 1.0))


def convergence_figure(frame: pd.DataFrame):
    """Per case (rows) the PANELS' seed means with their 95 % intervals against the budget, one line per label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .stats import mean_interval

    cases = sorted(frame.case.unique())
    fig, axes = plt.subplots(len(cases), len(PANELS), figsize=(4.2 * len(PANELS), 3.2 * len(cases)), squeeze=False)
    for row, case in enumerate(cases):
        part = frame[frame.case == case]
        for col, (metric, title, scale) in enumerate(PANELS):
            ax = axes[row][col]
            for label, group in part.groupby("label", sort=False):
                budgets, means, lows, highs = [], [], [], []
                for epochs, runs in group.groupby("epochs"):
                    values = pd.to_numeric(runs[metric], errors="coerce").dropna().to_numpy()
                    if not len(values):
                        continue
                    mean, low, high = mean_interval(values) if len(values) > 1 else (values[0],) * 3
                    if metric == "holdout_loss" and low <= 0:  # a t-interval below 0 on a log axis
                        low = 1e-2 * mean
                    budgets.append(epochs)
                    means.append(scale * mean)
                    lows.append(scale * low)
                    highs.append(scale * high)
                line, = ax.plot(budgets, means, "o-", label=f"{label} ({len(group.seed.unique())} seeds)")
                ax.fill_between(budgets, lows, highs, color=line.get_color(), alpha=0.2)
            ax.set_xscale("log", base=2)
            budgets_all = sorted(part.epochs.unique())
            ax.set_xticks(budgets_all, [str(b) for b in budgets_all])
            ax.minorticks_off()
            ax.set_xlabel("Adam steps (the budget)")
            ax.set_title(f"{case}: {title}", fontsize=9)
            if metric == "speed_at_ref_rest_m_s":
                ax.axhline(0.01, color="k", lw=0.8, ls="--")  # the bar
            if metric in ("speed_at_ref_rest_m_s", "holdout_loss"):
                ax.set_yscale("log")
        axes[row][0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sc = sub.add_parser("score", help="score finished 2D runs (or sweeps) into a CSV")
    sc.add_argument("paths", nargs="+", type=Path)
    sc.add_argument("--label", required=True, help="the setting's name in the tables")
    sc.add_argument("--csv", type=Path, required=True)
    fg = sub.add_parser("figure", help="the error against the budget, per case, from a scored CSV")
    fg.add_argument("--csv", type=Path, required=True)
    fg.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    if args.command == "score":
        missing = [str(p) for p in args.paths if not Path(p).is_dir()]
        if missing:
            print(f"error: not a folder: {', '.join(missing)}", file=sys.stderr)
            return 2
        if not run_dirs(args.paths):
            print(f"error: no run folders under {', '.join(map(str, args.paths))}", file=sys.stderr)
            return 2
        try:
            frame = score(args.paths, args.label, args.csv)
        except ValueError as error:  # a 1D run among them: nothing written
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"{len(frame)} rows in {args.csv}")
        return 0
    if not args.csv.is_file():
        print(f"error: no such CSV: {args.csv}", file=sys.stderr)
        return 2
    from .. import io

    io.save_figure(args.out, convergence_figure(pd.read_csv(args.csv)))
    print(f"figure: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
