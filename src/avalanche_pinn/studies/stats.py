"""Statistics over repeated runs: the mean of a metric over seeds with a Student's t interval, and how it stands
against a bar (the paper's value).

A run's seed is the only thing drawn, so the runs of one setting are independent draws and the interval is the
usual one for a mean: mean +- t_{n-1, 0.975} s / sqrt(n). Pure functions of arrays and frames (numpy, pandas).
"""
from __future__ import annotations

import functools
import math
from typing import Iterable, Sequence

import numpy as np
import pandas as pd


def student_t_cdf(t: float, df: int) -> float:
    """P(T <= t) for Student's t with df degrees of freedom (the density integrated by Simpson's rule)."""
    if df < 1:
        raise ValueError(f"df={df} must be at least 1")
    if t < 0:
        return 1.0 - student_t_cdf(-t, df)
    log_norm = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    # x = tan(s) keeps the heavy tail (df = 1) on a finite interval
    s = np.linspace(0.0, math.atan(t), 4001)
    x = np.tan(s)
    density = np.exp(log_norm - (df + 1) / 2 * np.log1p(x * x / df)) / np.cos(s) ** 2
    step = s[1] - s[0]
    integral = step / 3 * (density[0] + density[-1] + 4 * density[1:-1:2].sum() + 2 * density[2:-1:2].sum())
    return 0.5 + float(integral)


@functools.lru_cache(maxsize=256)  # a report asks for the same few (0.975, n - 1) many times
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


def mean_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    """The mean of values and the two-sided `level` confidence interval for it (Student's t, n - 1 dof)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        raise ValueError("a confidence interval needs at least two values")
    mean = float(values.mean())
    half = student_t_quantile(0.5 + level / 2, values.size - 1) * float(values.std(ddof=1)) / math.sqrt(values.size)
    return mean, mean - half, mean + half


def higher_is_better(metric: str) -> bool:
    """IoU-like metrics rise with quality; errors, times and excesses fall."""
    return metric.startswith("iou")


def against_bar(values: Sequence[float], bar: float, higher: bool = True) -> dict[str, float]:
    """How many values meet `bar`, and the one-sided t and p of their mean beating it (NaN when they do not
    spread)."""
    values = np.asarray(values, dtype=float)
    spread = float(values.std(ddof=1)) if values.size > 1 else 0.0
    margin = (values.mean() - bar) if higher else (bar - values.mean())
    met = values >= bar if higher else values <= bar
    if spread > 0:
        t_stat = float(margin / (spread / math.sqrt(values.size)))
        p_value = 1.0 - student_t_cdf(t_stat, values.size - 1)
    else:
        t_stat = p_value = math.nan
    return {"n_meeting_bar": int(met.sum()), "t_vs_bar": t_stat, "p_one_sided_vs_bar": p_value,
            "margin_over_std": float(margin / spread) if spread > 0 else math.nan}


def disjoint_groups(items: Sequence, size: int) -> list[list]:
    """items cut into consecutive groups of `size`; a short last group is dropped (fixed before anything is
    scored, so the grouping cannot be chosen by its result)."""
    if size < 1:
        raise ValueError(f"group size {size} must be at least 1")
    items = list(items)
    return [items[i:i + size] for i in range(0, len(items) - size + 1, size)]


def seed_statistics(frame: pd.DataFrame, metrics: Iterable[str], by: Sequence[str] = (), seed: str = "seed",
                    bars: dict[str, float] | None = None, min_seeds: int = 2, level: float = 0.95) -> pd.DataFrame:
    """One row per setting (the distinct values of the `by` columns) of the finished runs in `frame`: n, the seeds,
    and per metric its mean, the `level` interval for the mean, std, min and max; per metric with a bar also how
    many runs meet it and the one-sided p of the mean beating it. A seed counted twice in one setting counts once;
    settings with fewer than min_seeds seeds are left out. `status` other than ok (when the column exists) drops
    the row: a failed run has no metrics to average."""
    metrics, by, bars = list(metrics), list(by), dict(bars or {})
    missing = [c for c in [*metrics, *by] if c not in frame.columns]
    if missing:
        raise KeyError(f"no column {', '.join(missing)} (columns: {', '.join(map(str, frame.columns))})")
    finished = frame[frame["status"] == "ok"] if "status" in frame.columns else frame
    if seed in finished.columns:
        finished = finished.drop_duplicates([*by, seed])
    # a key a job does not set (NaN) is a setting of its own, not a reason to drop the job
    groups = finished.groupby([finished[k].astype(object).where(finished[k].notna(), "").astype(str) for k in by],
                              sort=False) if by else [((), finished)]
    rows = []
    for key, group in groups:
        if len(group) < min_seeds:
            continue
        key = key if isinstance(key, tuple) else (key,)
        row: dict = dict(zip(by, key))
        row["n"] = len(group)
        if seed in group.columns:
            row["seeds"] = " ".join(str(s) for s in sorted(group[seed].tolist()))
        for metric in metrics:
            values = pd.to_numeric(group[metric], errors="coerce").dropna().to_numpy()
            if values.size < 2:
                continue
            mean, low, high = mean_interval(values, level)
            row.update({f"{metric}_mean": mean, f"{metric}_ci_low": low, f"{metric}_ci_high": high,
                        f"{metric}_std": float(values.std(ddof=1)), f"{metric}_min": float(values.min()),
                        f"{metric}_max": float(values.max())})
            if metric in bars:
                verdict = against_bar(values, bars[metric], higher_is_better(metric))
                row.update({f"{metric}_{k}": v for k, v in verdict.items()})
        rows.append(row)
    return pd.DataFrame(rows)
