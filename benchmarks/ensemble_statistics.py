"""Ensembles of C4 runs: does averaging k seeds' depths beat the paper's numbers, and by more than the spread?

Each setting's seeds, in seed order, are cut into disjoint groups of k consecutive seeds (0..k-1, k..2k-1, ...; a
short last group is dropped), fixed before any ensemble was scored. Every group is scored as one run by
avalanche_pinn.evaluation.ensemble (written to outputs/ensembles/<setting>_k<k>/<first seed>-<last seed>/), and
benchmarks/results/lagrangian_ensembles.csv gets one row per group, lagrangian_ensemble_statistics.csv one per
(setting, k) with seed_statistics' interval and verdict columns (k = 1 is the single runs themselves).
outputs/ is not in git: a group with a member gone (or unfinished) is skipped, and says so. Usage: python -m benchmarks.ensemble_statistics
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd

from avalanche_pinn.evaluation import ensemble
from benchmarks.run import PAPER_C4
from benchmarks.seed_statistics import iou_against_bar

ROWS = Path("benchmarks/results/lagrangian_ensembles.csv")
TARGET = Path("benchmarks/results/lagrangian_ensemble_statistics.csv")
OUT = Path("outputs/ensembles")
SIZES = (1, 3, 5)
# setting -> its run folders in seed order (the presets' C4 seeds; README "2D in the Lagrangian frame")
SETTINGS = {
    "lagrangian_data": [f"outputs/s16_base/seed{s}" for s in range(10)]
    + [f"outputs/s18_data/seed{s}" for s in range(10, 20)] + [f"outputs/s19_data/seed{s}" for s in range(20, 30)],
    "lagrangian": [f"outputs/s16_free/seed{s}" for s in range(10)]
    + [f"outputs/s18_free/seed{s}" for s in range(10, 20)] + [f"outputs/s19_free/seed{s}" for s in range(20, 30)],
    "lagrangian_data_small": [f"outputs/s18_small/seed{s}" for s in range(20)],
}


def disjoint_groups(items: list, size: int) -> list[list]:
    """items cut into consecutive groups of `size`; a short last group is dropped."""
    if size < 1:
        raise ValueError(f"group size {size} must be at least 1")
    return [items[i:i + size] for i in range(0, len(items) - size + 1, size)]


def _finished_metrics(run_dir: Path) -> dict | None:
    """The run's metrics.json if it finished, else None."""
    path = run_dir / "metrics.json"
    scalars = json.loads(path.read_text()) if path.is_file() else {}
    return scalars if scalars.get("status") == "ok" else None


def ensemble_rows(settings: dict[str, list[str]], sizes=SIZES, out: Path = OUT) -> pd.DataFrame:
    rows = []
    for setting, dirs in settings.items():
        runs = [Path(d) for d in dirs]
        finished = {run: _finished_metrics(run) for run in runs}
        for size in sizes:
            # grouped by seed first, so that a missing run drops its own group and shifts no other
            for group in disjoint_groups(runs, size):
                label = f"{group[0].name}-{group[-1].name}" if size > 1 else group[0].name
                if not all(finished[run] for run in group):
                    print(f"{setting} k={size} {label}: skipped (a member is missing or did not finish)")
                    continue
                if size == 1:  # a single run: its own scores (its majority mask is its mask)
                    scalars = {**finished[group[0]], "iou_mean_majority": finished[group[0]]["iou_mean"],
                               "train_time_s_total": finished[group[0]]["train_time_s"]}
                else:
                    scalars = ensemble.evaluate(group, out / f"{setting}_k{size}" / label, draw_figures=False)
                rows.append({"setting": setting, "k": size, "members": label,
                             **{key: scalars[key] for key in ("iou_mean", "iou_mean_majority", "rmse_h_global_m",
                                                              "area_excess_pct", "train_time_s_total")}})
    return pd.DataFrame(rows)


def ensemble_table(rows: pd.DataFrame, bar_iou: float = PAPER_C4["iou_mean"]) -> pd.DataFrame:
    """Per (setting, k): mean IoU with its 95 % interval over the disjoint groups, spread, t and p against bar_iou."""
    table = []
    for (setting, size), group in rows.groupby(["setting", "k"], sort=False):
        if len(group) < 2:
            continue
        iou = iou_against_bar(group.iou_mean.to_numpy(), bar_iou)
        spread = iou["iou_std"]
        table.append({"setting": setting, "k": size, "n_groups": len(group),
                      **{k: iou[k] for k in ("iou_mean", "iou_ci95_low", "iou_ci95_high", "iou_std", "iou_min",
                                             "n_at_or_above_paper_iou", "p_one_sided_vs_paper_iou")},
                      "margin_over_spread": (iou["iou_mean"] - bar_iou) / spread if spread > 0 else math.nan,
                      "iou_majority_mean": float(group.iou_mean_majority.mean()),
                      "rmse_h_global_m": float(group.rmse_h_global_m.mean()),
                      "area_excess_pct_min": float(group.area_excess_pct.min()),
                      "area_excess_pct_max": float(group.area_excess_pct.max()),
                      "train_time_s_total_mean": float(group.train_time_s_total.mean())})
    return pd.DataFrame(table)


def main() -> None:
    rows = ensemble_rows(SETTINGS)
    if rows.empty:  # a clone without outputs/: keep the committed tables
        print(f"no finished runs of {', '.join(SETTINGS)} under outputs/: {ROWS} and {TARGET} left as they are")
        return
    ROWS.parent.mkdir(parents=True, exist_ok=True)
    rows.to_csv(ROWS, index=False)
    table = ensemble_table(rows)
    table.to_csv(TARGET, index=False)
    print(table.round(4).to_string(index=False))


if __name__ == "__main__":
    main()
