"""Assemble benchmarks/results/data_free_summary.csv, ablation_data_free_c4.csv (the 8,000-point preset) and
ablation_data_free_c4_preset.csv (today's preset) from the data-free runs.

The runs are the README commands ("2D without deposit data"): the single C4 run in outputs/df_p_r250
(`python train.py experiment=data_free hydra.run.dir=outputs/df_p_r250`), the sweeps multirun/data_free_piles,
multirun/data_free_strips, multirun/ablation_data_free_a|b, and the log_mixed strips in outputs/df_s{15,20,30}_logmix
(all with the 8,000-point preset of before commit ab4cf8b), the two extra 15-degree strip runs
outputs/df_s15_logmix_seed{1,2}, and the 16,000-point sweeps multirun/data_free_piles_16k, multirun/data_free_strips_16k.
Usage (from the repository root): python -m benchmarks.collect_data_free
"""
import json
import pandas as pd
from pathlib import Path
R = Path("benchmarks/results")


def sweep_rows(sweep: str) -> pd.DataFrame:
    """A multirun sweep's summary.csv with each job's folder."""
    d = pd.read_csv(f"{sweep}/summary.csv")
    d["job_dir"] = sweep + "/" + d["job"].astype(str)
    return d


def single_rows(runs) -> pd.DataFrame:
    """One row per single run: (fixed columns, run folder) -> its metrics.json between them (skipped if missing)."""
    rows = []
    for columns, run in runs:
        path = Path(run) / "metrics.json"
        if not path.is_file():
            print(f"skipped {run}: no metrics.json")
            continue
        rows.append({"job": "single", "experiment": columns.pop("experiment"), **json.loads(path.read_text()),
                     **columns, "job_dir": run})
    return pd.DataFrame(rows)


c4 = json.loads(Path("outputs/df_p_r250/metrics.json").read_text())
c4_row = {"job": "single", "status": c4["status"], "experiment": "data_free", "case": "c4", **c4, "job_dir": "outputs/df_p_r250"}
summary = [pd.DataFrame([c4_row]), sweep_rows("multirun/data_free_piles"), sweep_rows("multirun/data_free_strips")]
full = dict(c4_row, ablation="full", job_dir="outputs/df_p_r250")
parts = [pd.DataFrame([full])]
for sweep in ("multirun/ablation_data_free_a", "multirun/ablation_data_free_b"):
    if Path(f"{sweep}/summary.csv").is_file():
        parts.append(sweep_rows(sweep))
pd.concat(parts, ignore_index=True).to_csv(R / "ablation_data_free_c4.csv", index=False)

# the strips with half-uniform times (single runs, python train.py experiment=data_free case=... data.time_distribution=log_mixed)
LOG_MIXED = "data.time_distribution=log_mixed"
runs = [({"experiment": "data_free", "case": case, "overrides": LOG_MIXED}, f"outputs/{run}")
        for case, run in (("pseudo2d_15", "df_s15_logmix"), ("pseudo2d_20", "df_s20_logmix"), ("pseudo2d_30", "df_s30_logmix"))]
runs += [({"experiment": "data_free", "case": "pseudo2d_15", "seed": seed, "overrides": LOG_MIXED},
          f"outputs/df_s15_logmix_seed{seed}") for seed in (1, 2)]
summary.append(single_rows(runs))
for sweep in ("multirun/data_free_piles_16k", "multirun/data_free_strips_16k"):
    d = sweep_rows(sweep)
    d["overrides"] = "data.n_collocation=16000"
    summary.append(d)

# session 7: the piles' preset since commit 08266fb (model.output_init=zero, loss.volume_within_reach=true), one
# thread each, two side by side: python train.py experiment=data_free case=c1|c2|c3 [seed=1] [overrides]
# hydra.run.dir=outputs/s7_df/<name>, the strips with experiment=data_free_strip the same way, C4 seeds 0-5 in
# outputs/s7_zvr/seed<S>. At 08266fb the strip preset inherited both settings; since the next commit it sets them back
# (the "overrides" column says what each run had relative to the preset of its commit).
PILES, STRIP = "the preset since 08266fb", "output_init=zero volume_within_reach=true (the strip preset at 08266fb only)"
runs = [("data_free", case, 0, f"outputs/s7_df/{case}", PILES) for case in ("c1", "c2", "c3")]
runs += [("data_free", case, 1, f"outputs/s7_df/{case}_seed1", PILES) for case in ("c1", "c2")]
runs += [("data_free", case, 1, f"outputs/s7_df/{case}_seed1_old", "model.output_init=xavier loss.volume_within_reach=false")
         for case in ("c1", "c2")]
runs += [("data_free", "c4", s, f"outputs/s7_zvr/seed{s}", PILES) for s in range(6)]
runs += [("data_free_strip", case, 0, f"outputs/s7_df/{case}", STRIP) for case in ("pseudo2d_15", "pseudo2d_20", "pseudo2d_30")]
runs += [("data_free_strip", "pseudo2d_15", 0, "outputs/s7_df/pseudo2d_15_xavier", STRIP + " + model.output_init=xavier")]
runs += [("data_free_strip", case, 0, f"outputs/s7_df/{case}_no_vr", STRIP + " + loss.volume_within_reach=false")
         for case in ("pseudo2d_15", "pseudo2d_20", "pseudo2d_30")]
session7 = single_rows([({"experiment": e, "case": c, "seed": s, "overrides": o}, run) for e, c, s, run, o in runs])
summary.append(session7)
pd.concat(summary, ignore_index=True).to_csv(R / "data_free_summary.csv", index=False)
print(f"strips, 16,000-point sweeps and {len(session7)} session-7 runs added")

# session 8: the ablation of the preset since commit 08266fb (16,000 points, start from rest, bounded volume term),
# seed 0, one thread each, the two sweeps side by side:
# python train.py -m experiment=data_free +ablation=full,no_hard_ic,no_volume,no_time_warp,sharp_rim,xavier_init
# hydra.sweep.dir=multirun/ablation8_a and +ablation=plain_volume,domain_collocation,beta_time,mixed_time,no_ema,causal
# hydra.sweep.dir=multirun/ablation8_b
parts = [sweep_rows(sweep) for sweep in ("multirun/ablation8_a", "multirun/ablation8_b")
         if Path(f"{sweep}/summary.csv").is_file()]
if parts:
    pd.concat(parts, ignore_index=True).to_csv(R / "ablation_data_free_c4_preset.csv", index=False)
    print(f"ablation of today's preset: {sum(len(p) for p in parts)} runs")
