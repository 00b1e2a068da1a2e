"""Ensembles of disjoint seed groups of one setting, and their statistics: does averaging k runs help, and by how
much does it narrow the spread?

    python -m avalanche_pinn.studies.ensembles SWEEP_DIR [RUN_DIR ...] --k 1 3 5 --out DIR [--bar iou_mean=0.69]

The finished 2D runs given (run folders, or multirun folders expanded to their jobs; all of one scene, as
avalanche_pinn.evaluation.ensemble requires) are put in seed order and cut into disjoint groups of k consecutive
seeds (0-4, 5-9, ...; a short last group is dropped) -- a grouping fixed before anything is scored. Each group is
scored as one run (mean depth; DIR/k<k>/<first>-<last>/), k = 1 being the runs themselves. Writes DIR/ensembles.csv
(one row per group) and DIR/ensemble_statistics.csv (per k: the mean over groups with its 95 % interval, the spread,
the lowest group, and against a bar how many groups meet it).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from .stats import disjoint_groups, seed_statistics

ROWS = "ensembles.csv"
TABLE = "ensemble_statistics.csv"
METRICS = ("iou_mean", "iou_mean_majority", "rmse_h_global_m", "area_excess_pct", "train_time_s_total")


def _seed(run_dir: Path) -> int:
    from omegaconf import OmegaConf

    return int(OmegaConf.load(run_dir / ".hydra" / "config.yaml").get("seed", 0))


def finished_runs(run_dirs: list[Path]) -> list[tuple[int, Path, dict]]:
    """(seed, folder, metrics) of the runs that finished, in seed order; a seed given twice is an error."""
    runs = []
    for run in run_dirs:
        path = run / "metrics.json"
        metrics = json.loads(path.read_text()) if path.is_file() else {}
        if metrics.get("status") == "ok" and (run / ".hydra" / "config.yaml").is_file():
            runs.append((_seed(run), run, metrics))
    seeds = [s for s, _, _ in runs]
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise ValueError(f"seed {', '.join(map(str, twice))} given more than once: one setting per call")
    return sorted(runs, key=lambda r: r[0])


def ensemble_rows(runs: list[tuple[int, Path, dict]], sizes: list[int], out: Path) -> pd.DataFrame:
    from ..evaluation import ensemble

    rows = []
    for size in sizes:
        for group in disjoint_groups(runs, size):
            label = f"{group[0][0]}-{group[-1][0]}" if size > 1 else str(group[0][0])
            if size == 1:  # a single run: its own scores (its majority mask is its mask)
                m = group[0][2]
                scalars = {**m, "iou_mean_majority": m.get("iou_mean"), "train_time_s_total": m.get("train_time_s")}
            else:
                scalars = ensemble.evaluate([r[1] for r in group], out / f"k{size}" / label, draw_figures=False)
            rows.append({"k": size, "seeds": label, **{key: scalars.get(key) for key in METRICS}})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="run folders or multirun folders of one setting")
    parser.add_argument("--k", type=int, nargs="+", default=[1, 5], help="group sizes (default 1 5)")
    parser.add_argument("--out", required=True, help="folder for the groups' ensembles and the two CSVs")
    parser.add_argument("--bar", action="append", default=[], help="METRIC=VALUE, e.g. iou_mean=0.69")
    args = parser.parse_args(argv)
    from ..evaluation.ensemble import EnsembleError, member_dirs
    from .seeds import _parse_bar

    try:
        if any(k < 1 for k in args.k):
            raise ValueError(f"--k {args.k}: group sizes must be at least 1")
        bars = dict(_parse_bar(b) for b in args.bar)
        runs = finished_runs(member_dirs(args.runs))
        if not any(len(runs) >= 2 * k for k in args.k):
            raise ValueError(f"{len(runs)} finished runs: no group size in {args.k} gives two groups to compare")
    except (ValueError, EnsembleError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    out = Path(args.out)
    rows = ensemble_rows(runs, args.k, out)
    table = seed_statistics(rows.assign(status="ok"), [m for m in METRICS if rows[m].notna().any()], by=["k"],
                            seed="seeds", bars=bars)
    out.mkdir(parents=True, exist_ok=True)
    rows.to_csv(out / ROWS, index=False)
    table.to_csv(out / TABLE, index=False)
    print(table.drop(columns=["seeds"], errors="ignore").round(4).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
