"""Seed statistics of any sweep: the mean of each metric over seeds with its 95 % interval, per setting.

    python -m avalanche_pinn.studies.seeds multirun/<date>/<time>                 # reads its summary.csv
    python -m avalanche_pinn.studies.seeds SWEEP_DIR --metric iou_mean --bar iou_mean=0.69 --out stats.csv
    python -m avalanche_pinn.studies.seeds results/lagrangian/seeds.csv --by setting

A setting is one combination of the sweep's varied keys other than the seed (override columns: a dotted key such as
`model.width`, or `case`, `experiment`, `ablation`), or the columns named with --by. Only finished runs
(`status == ok`) count. A bar adds how many runs meet it and the one-sided p of the mean beating it (IoU-like metrics
must be at or above it, errors at or below).
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import pandas as pd

from .stats import seed_statistics

SUMMARY = "summary.csv"
SEED = "seed"
# the metrics a sweep's summary.csv usually has (output contract), in the order they are reported
DEFAULT_METRICS = ("iou_mean", "rmse_h_global_m", "area_excess_pct", "rmse_h_mean", "rmse_u_wet_mean",
                   "train_time_s")
TOP_LEVEL_KEYS = ("case", "experiment", "ablation", "init_from", "scale")
META = ("job", "status", "reason", "job_dir")


def setting_columns(frame: pd.DataFrame, seed: str = SEED) -> list[str]:
    """The override columns of a summary.csv that take more than one value (the seed excluded)."""
    keys = [c for c in frame.columns if c not in META and c != seed and ("." in c or "/" in c or c in TOP_LEVEL_KEYS)]
    return [c for c in keys if frame[c].dropna().astype(str).nunique() > 1]


def summary_path(source: Path) -> Path:
    return source / SUMMARY if source.is_dir() else source


def _parse_bar(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise ValueError(f"--bar {text!r}: expected METRIC=VALUE, e.g. iou_mean=0.69")
    try:
        return name, float(value)
    except ValueError:
        raise ValueError(f"--bar {text!r}: {value!r} is not a number") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("source", help="a sweep folder (its summary.csv) or a CSV with one row per run")
    parser.add_argument("--metric", action="append", help="a metric column (repeatable; default: the usual ones present)")
    parser.add_argument("--by", action="append", help="a setting column (repeatable; default: the sweep's varied keys)")
    parser.add_argument("--bar", action="append", default=[], help="METRIC=VALUE, e.g. iou_mean=0.69 (repeatable)")
    parser.add_argument("--seed-column", default=SEED)
    parser.add_argument("--min-seeds", type=int, default=2)
    parser.add_argument("--out", help="write the table to this CSV")
    args = parser.parse_args(argv)
    # every check before any output: bad input leaves nothing behind
    try:
        path = summary_path(Path(args.source))
        if not path.is_file():
            raise ValueError(f"{args.source}: no {SUMMARY} there (is it a finished sweep folder?)" if Path(args.source).is_dir()
                             else f"{args.source}: no such file or folder")
        frame = pd.read_csv(path)
        bars = dict(_parse_bar(b) for b in args.bar)
        metrics = args.metric or [m for m in DEFAULT_METRICS if m in frame.columns]
        by = args.by if args.by is not None else setting_columns(frame, args.seed_column)
        unknown = [c for c in [*metrics, *by, *bars] if c not in frame.columns]
        if unknown:
            raise ValueError(f"{path}: no column {', '.join(unknown)}")
        if not metrics:
            raise ValueError(f"{path}: none of the usual metrics ({', '.join(DEFAULT_METRICS)}); name one with --metric")
        if args.min_seeds < 2:
            raise ValueError(f"--min-seeds {args.min_seeds}: an interval needs at least 2")
    except (ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    table = seed_statistics(frame, metrics, by, seed=args.seed_column, bars=bars, min_seeds=args.min_seeds)
    if table.empty:
        print(f"no setting in {path} has {args.min_seeds} or more finished runs", file=sys.stderr)
        return 1
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        table.to_csv(tmp, index=False)
        os.replace(tmp, out)
    with pd.option_context("display.width", 200, "display.max_columns", 50):
        print(table.drop(columns=["seeds"], errors="ignore").round(4).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
