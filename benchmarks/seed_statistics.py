"""Over seeds: does a setting beat the paper's C4 numbers, and by more than the seeds' spread?

Reads benchmarks/results/lagrangian_summary.csv (python -m benchmarks.collect_lagrangian) and writes
benchmarks/results/lagrangian_seed_statistics.csv: one row per (case, overrides, epochs) with at least MIN_SEEDS
finished seeds, the mean IoU and RMSE with a 95 % confidence interval for the mean over seeds (Student's t: a run's
seed is the only thing drawn), the spread, how many seeds reach the paper's value, and the one-sided t statistic of
the mean IoU against it. "Clearly above" is read here as: the interval's lower end above the paper's value.
Usage (from the repository root): python -m benchmarks.seed_statistics
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from benchmarks.run import PAPER_C4

SOURCE = Path("benchmarks/results/lagrangian_summary.csv")
TARGET = Path("benchmarks/results/lagrangian_seed_statistics.csv")
MIN_SEEDS = 5
# settings run in two sessions whose code does the same arithmetic for them (the commits in between touched options
# these runs leave off): their seeds pooled into one more row, named here, beside the rows of each part
POOLS = {
    "experiment=lagrangian_data (seeds 0-9 at d66db9a, 10-19 at bd74ca1)":
        ["experiment=lagrangian_data (rerun at d66db9a)", "experiment=lagrangian_data (seeds 10-19 at bd74ca1)"],
    "experiment=lagrangian (seeds 0-9 at d66db9a, 10-19 at bd74ca1)":
        ["experiment=lagrangian (rerun at d66db9a)", "experiment=lagrangian (seeds 10-19 at bd74ca1)"],
    "experiment=lagrangian_data (seeds 0-29: d66db9a, bd74ca1, f02ba8c)":
        ["experiment=lagrangian_data (rerun at d66db9a)", "experiment=lagrangian_data (seeds 10-19 at bd74ca1)",
         "experiment=lagrangian_data (seeds 20-29 at f02ba8c)"],
    "experiment=lagrangian (seeds 0-29: d66db9a, bd74ca1, f02ba8c)":
        ["experiment=lagrangian (rerun at d66db9a)", "experiment=lagrangian (seeds 10-19 at bd74ca1)",
         "experiment=lagrangian (seeds 20-29 at f02ba8c)"],
}


def student_t_cdf(t: float, df: int) -> float:
    """P(T <= t) for Student's t with df degrees of freedom: 1/2 + the density integrated from 0 by Simpson's rule."""
    if df < 1:
        raise ValueError(f"df={df} must be at least 1")
    if t < 0:
        return 1.0 - student_t_cdf(-t, df)
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    # the substitution x = tan(s) keeps the heavy tail (df = 1) on a finite interval
    s = np.linspace(0.0, math.atan(t), 4001)
    x = np.tan(s)
    density = np.exp(log_norm - (df + 1) / 2 * np.log1p(x * x / df)) / np.cos(s) ** 2
    step = s[1] - s[0]
    integral = step / 3 * (density[0] + density[-1] + 4 * density[1:-1:2].sum() + 2 * density[2:-1:2].sum())
    return 0.5 + float(integral)


def student_t_quantile(p: float, df: int) -> float:
    """The t with P(T <= t) = p (bisection on student_t_cdf)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p={p} must lie in (0, 1)")
    if p < 0.5:
        return -student_t_quantile(1.0 - p, df)
    low, high = 0.0, 1.0
    while student_t_cdf(high, df) < p:
        high *= 2.0
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if student_t_cdf(mid, df) < p else (low, mid)
    return 0.5 * (low + high)


def mean_interval(values: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """The mean of values and the two-sided `level` confidence interval for it (Student's t, n - 1 dof)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        raise ValueError("a confidence interval needs at least two values")
    mean = float(values.mean())
    half = student_t_quantile(0.5 + level / 2, values.size - 1) * float(values.std(ddof=1)) / math.sqrt(values.size)
    return mean, mean - half, mean + half


def iou_against_bar(iou: np.ndarray, bar_iou: float) -> dict[str, float]:
    """The IoU columns of a table row: mean with its 95 % interval, spread, range, how many reach bar_iou, and the
    one-sided t and p of the mean against it (NaN when the values do not spread)."""
    iou = np.asarray(iou, dtype=float)
    mean, low, high = mean_interval(iou)
    spread = float(iou.std(ddof=1))
    t_statistic = (mean - bar_iou) / (spread / math.sqrt(len(iou))) if spread > 0 else math.nan
    return {"iou_mean": mean, "iou_ci95_low": low, "iou_ci95_high": high, "iou_std": spread,
            "iou_min": float(iou.min()), "iou_max": float(iou.max()),
            "n_at_or_above_paper_iou": int((iou >= bar_iou).sum()), "t_vs_paper_iou": t_statistic,
            "p_one_sided_vs_paper_iou": 1.0 - student_t_cdf(t_statistic, len(iou) - 1) if spread > 0 else math.nan}


def seed_table(summary: pd.DataFrame, bar_iou: float = PAPER_C4["iou_mean"],
               bar_rmse: float = PAPER_C4["rmse_h_global_m"], min_seeds: int = MIN_SEEDS,
               pools: dict[str, list[str]] | None = None) -> pd.DataFrame:
    """One row per (case, overrides, epochs) group of finished runs with at least min_seeds distinct seeds, then one
    per pool (name: the overrides labels whose runs it joins)."""
    finished = summary[summary.status == "ok"].copy()
    finished["overrides"] = finished.overrides.fillna("")
    pooled = [finished[finished.overrides.isin(labels)].assign(overrides=name) for name, labels in (pools or {}).items()]
    finished = pd.concat([finished, *pooled], ignore_index=True)
    rows = []
    for (case, overrides, epochs), group in finished.groupby(["case", "overrides", "epochs"], sort=False):
        group = group.drop_duplicates("seed")
        if len(group) < min_seeds:
            continue
        iou = iou_against_bar(group.iou_mean.to_numpy(), bar_iou)
        rmse, rmse_low, rmse_high = mean_interval(group.rmse_h_global_m.to_numpy())
        rows.append({"case": case, "overrides": overrides, "epochs": epochs, "n_seeds": len(group),
                     "seeds": " ".join(str(s) for s in sorted(group.seed)), **iou,
                     "clearly_above_paper_iou": bool(iou["iou_ci95_low"] > bar_iou),
                     "rmse_h_global_m": rmse, "rmse_ci95_low": rmse_low, "rmse_ci95_high": rmse_high,
                     "clearly_below_paper_rmse": bool(rmse_high < bar_rmse),
                     "train_time_s_mean": float(group.train_time_s.mean())})
    return pd.DataFrame(rows)


def main() -> None:
    table = seed_table(pd.read_csv(SOURCE), pools=POOLS)
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(TARGET, index=False)
    print(table.drop(columns=["seeds"]).round(4).to_string(index=False))


if __name__ == "__main__":
    main()
