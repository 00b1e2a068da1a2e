"""Assemble benchmarks/results/lagrangian_summary.csv: the Lagrangian frame (experiment=lagrangian) on every 2D scene.

Each run is `python train.py experiment=lagrangian case=<case> seed=S hydra.run.dir=outputs/s10_<name>/seedS` (sessions 11-14: s11_ ...) with one
torch thread, two side by side (README "2D in the Lagrangian frame"). "overrides" are relative to the preset of the
run's session: 1,500 epochs until session 12, 750 since session 13 (the `epochs` column). outputs/ is not in git: a run folder that is
gone keeps its row from the CSV already written. Also writes ablation_lagrangian_c4.csv (ABLATION_SWEEPS) and film_share_c4.csv (FILM_RUNS). Usage (from the repository root): python -m benchmarks.collect_lagrangian
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from avalanche_pinn.evaluation.evaluate2d import depth_rmse_at_points
from avalanche_pinn.reference.api import load_or_compute
from avalanche_pinn.scenes import build_scene
from benchmarks.collect_seeds import sheet_diagnostics

TARGET = Path("benchmarks/results/lagrangian_summary.csv")
# (case, run folder, overrides beyond experiment=lagrangian case=... seed=...)
# session 18's small network: a quarter of the width, an eighth of the points, four times the epochs
SMALL = "trainer.epochs=3000 model.width=16 data.n_collocation=500 data.residual_pool=2 data.resample_every=20"
RUNS = [
    ("c4", "outputs/s10_rel5/seed0", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_rel5/seed1", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_rel5/seed2", "(before the preset: its values as overrides)"),
    ("c4", "outputs/s10_lagc4/seed0", ""),
    ("c4", "outputs/s10_lagc4/seed3", ""),
    ("c4", "outputs/s10_lagc4/seed4", ""),
    ("c1", "outputs/s10_lagc1/seed0", ""),
    ("c2", "outputs/s10_lagc2/seed0", ""),
    ("c3", "outputs/s10_lagc3/seed0", ""),
    ("pseudo2d_15", "outputs/s10_lags15/seed0", ""),
    ("pseudo2d_30", "outputs/s10_lags30/seed0", ""),
    ("c4", "outputs/s10_laglw3/seed0", "loss.late_weight=3"),
    ("c4", "outputs/s10_laglw3/seed3", "loss.late_weight=3"),
    # session 11 (outputs/s11_<name>/seedS)
    ("c4", "outputs/s11_lbfgs/seed0", "trainer.lbfgs_steps=300 optim.lbfgs_resample_every=100"),
    ("c4", "outputs/s11_late15/seed0", "model.late_map_start=0.15 (at commit 5f7f297, since removed)"),
    ("c4", "outputs/s11_mp1/seed0", "loss.mass_power=1"),
    ("c4", "outputs/s11_mp1/seed3", "loss.mass_power=1"),
    ("c4", "outputs/s11_mp1/seed4", "loss.mass_power=1"),
    ("c4", "outputs/s11_md/seed0", "data.label_density=mass"),
    ("c4", "outputs/s11_mp1mir/seed3", "loss.mass_power=1 model.mirror_y=true"),
    ("c4", "outputs/s11_mp1proj/seed4", "loss.mass_power=1 physics.friction_law=projection physics.velocity_smoothing=0.02"),
    ("c4", "outputs/s11_mp1lw3/seed4", "loss.mass_power=1 loss.late_weight=3"),
    ("c4", "outputs/s11_mp05/seed0", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed1", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed2", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed3", "loss.mass_power=0.5 (the preset's value since session 11)"),
    ("c4", "outputs/s11_mp05/seed4", "loss.mass_power=0.5 (the preset's value since session 11)"),
    # session 12 (outputs/s12_<name>/seedS; the preset is session 11's)
    ("pseudo2d_20", "outputs/s12_s20/seed0", ""),
    ("c4", "outputs/s12_mom10/seed0", "loss.w_momentum=10 data.label_time_groups=50"),
    ("c4", "outputs/s12_mom3/seed0", "loss.w_momentum=3 data.label_time_groups=50"),
    ("c4", "outputs/s12_proj/seed0", "physics.friction_law=projection physics.velocity_smoothing=0.02"),
    ("c4", "outputs/s12_edge10/seed0", "model.hard_ic_edge_width=0.01"),
    ("c4", "outputs/s12_edge10/seed3", "model.hard_ic_edge_width=0.01"),
    ("c4", "outputs/s12_tail/seed0", "model.tail_feature=true"),
    ("c4", "outputs/s12_tail/seed3", "model.tail_feature=true"),
    ("c4", "outputs/s12_noema/seed0", "optim.ema_decay=0"),
    ("c4", "outputs/s12_noema/seed3", "optim.ema_decay=0"),
    # session 13 (outputs/s13_<name>/seedS): the preset since then, 750 epochs on the first half of the decay
    *[("c4", f"outputs/s13_e750/seed{s}", "trainer.epochs=750 optim.final_lr_factor=0.3162 (= the preset since session 13)")
      for s in range(10)],
    ("c4", "outputs/s13_dat50/seed0", "loss.w_data=50 (the ten deposit points; loss.data_kernel_width=0.1, the default then)"),
    ("c4", "outputs/s13_dat500/seed0", "loss.w_data=500 (the ten deposit points; loss.data_kernel_width=0.1, the default then)"),
    ("pseudo2d_15", "outputs/s13_s15/seed0", ""),
    ("pseudo2d_20", "outputs/s13_s20/seed0", ""),
    ("c1", "outputs/s13_c1/seed0", ""),
    ("pseudo2d_15", "outputs/s13_st15/seed0", "experiment=lagrangian_strip (1,500 epochs)"),
    ("pseudo2d_30", "outputs/s13_st30/seed0", "experiment=lagrangian_strip (1,500 epochs)"),
    ("c4", "outputs/s13_w128/seed0", "model.width=128"),
    ("c4", "outputs/s13_w128/seed7", "model.width=128"),
    # session 14 (outputs/s14_<name>/seedS; the preset is session 13's; loss.data_kernel_width 0.5 by default since)
    *[("c4", f"outputs/s14_k05w50/seed{s}", "loss.w_data=50 loss.data_kernel_width=0.5 (= the default since session 14)")
      for s in range(5)],
    ("c4", "outputs/s14_k01w50/seed1", "loss.w_data=50 loss.data_kernel_width=0.1 (session 13's default)"),
    ("c4", "outputs/s14_k05w500/seed0", "loss.w_data=500 loss.data_kernel_width=0.5"),
    ("c4", "outputs/s14_k05w20/seed0", "loss.w_data=20 (the 25 mm kernel: the default since)"),
    ("c4", "outputs/s14_k05w20/seed1", "loss.w_data=20 (the 25 mm kernel: the default since)"),
    *[("c4", f"outputs/s14_k05w10/seed{s}", "loss.w_data=10 loss.data_kernel_width=0.5 (= experiment=lagrangian_data)")
      for s in range(10)],
    ("c1", "outputs/s14_datc1/seed0", "experiment=lagrangian_data (C1's P1-P10)"),
    ("c3", "outputs/s14_datc3/seed0", "experiment=lagrangian_data (C3's P1-P10)"),
    ("c4", "outputs/s14_rel10/seed0", "model.release_time=0.01"),
    ("c4", "outputs/s14_rel20/seed0", "model.release_time=0.02"),
    ("c4", "outputs/s14_ts10/seed0", "model.hard_ic_time=0.01"),
    ("c4", "outputs/s14_ts10/seed1", "model.hard_ic_time=0.01"),
    ("c4", "outputs/s14_ts10lw3/seed0", "model.hard_ic_time=0.01 loss.late_weight=3"),
    ("c4", "outputs/s14_ts10lw3/seed1", "model.hard_ic_time=0.01 loss.late_weight=3"),
    ("c4", "outputs/s14_ts10k05w50/seed0", "model.hard_ic_time=0.01 loss.w_data=50 loss.data_kernel_width=0.5"),
    # session 15 (outputs/s15_<name>/seedS; the preset is session 13's)
    *[("c4", f"outputs/s15_d1500/seed{s}",
       "experiment=lagrangian_data trainer.epochs=1500 optim.final_lr_factor=0.1 (session 11's budget)") for s in (0, 1)],
    *[("c4", f"outputs/s15_dres1/seed{s}", "experiment=lagrangian_data data.resample_every=1 (fresh labels every step)")
      for s in range(10)],
    # session 16 (outputs/s16_<name>/seedS; the presets are session 13's / 14's, at d66db9a; an AMD EPYC box, the
    # `cpu` column): both presets rerun over ten seeds, and variants of the data-assisted one
    *[("c4", f"outputs/s16_base/seed{s}", "experiment=lagrangian_data (rerun at d66db9a)") for s in range(10)],
    *[("c4", f"outputs/s16_free/seed{s}", "experiment=lagrangian (rerun at d66db9a)") for s in range(10)],
    ("c4", "outputs/s16_at49c0a7f/seed0", "experiment=lagrangian_data at 49c0a7f (session 14's commit)"),
    *[("c4", f"outputs/s16_long/seed{s}",
       "experiment=lagrangian_data trainer.epochs=1500 optim.final_lr_factor=0.1 (session 15's s15_d1500 again)")
      for s in (0, 1)],
    ("c4", "outputs/s16_rs10/seed0", "experiment=lagrangian_data data.resample_every=10"),
    *[("c4", f"outputs/s16_lr2/seed{s}", "experiment=lagrangian_data optim.lr=2e-3") for s in range(6)],
    *[("c4", f"outputs/s16_proj/seed{s}",
       "experiment=lagrangian_data physics.friction_law=projection physics.velocity_smoothing=0.02") for s in (0, 1)],
    *[("c4", f"outputs/s16_projlong/seed{s}", "experiment=lagrangian_data physics.friction_law=projection "
       "physics.velocity_smoothing=0.02 trainer.epochs=1500 optim.final_lr_factor=0.1") for s in (0, 1)],
    *[("c4", f"outputs/s16_mp1/seed{s}", "experiment=lagrangian_data loss.mass_power=1") for s in range(10)],
    *[("c4", f"outputs/s16_ts15/seed{s}", "experiment=lagrangian_data model.hard_ic_time=0.015") for s in range(4)],
    # session 17 (outputs/s17_<name>/seedS; experiment=lagrangian_data at 0467ad0 plus one change each; same box make)
    *[("c4", f"outputs/s17_{name}/seed{s}", f"experiment=lagrangian_data {overrides}")
      for name, overrides, seeds in [
          ("mpu01", "loss.mass_power_until=0.01", (0, 1)),
          ("mpu02", "loss.mass_power_until=0.02", (0, 1)),
          ("mpu05", "loss.mass_power_until=0.05", (0, 1)),
          ("mpu02lw3", "loss.mass_power_until=0.02 loss.late_weight=3", (0, 1)),
          ("mpu02wd30", "loss.mass_power_until=0.02 loss.w_data=30", (0, 1)),
          ("fan", "model.fan_feature=true", (0, 1)),
          ("fanmpu02", "model.fan_feature=true loss.mass_power_until=0.02", (0, 1)),
          ("lts03", "data.log_time_scale=0.03", (0, 1)),
          ("lts003", "data.log_time_scale=0.003", (0, 1)),
          ("n8000", "data.n_collocation=8000", (0, 1)),
          ("flr01", "optim.final_lr_factor=0.1", (0, 1, 3, 7)),
          ("ema999", "optim.ema_decay=0.999", (0, 1)),
          ("e600", "trainer.epochs=600 optim.final_lr_factor=0.398", (3, 7)),
          ("lr5e4", "optim.lr=5e-4", (3, 7)),
          ("rad4", "data.residual_pool=4 (at 0467ad0: RAD scored the unweighted residual)", (0, 1, 3, 7)),
          ("radw4", "data.residual_pool=4 (RAD scores the mass-weighted residual)", tuple(range(10))),
          ("radw4lw3", "data.residual_pool=4 loss.late_weight=3", (0, 1, 2, 3)),
          ("radw4c3", "data.residual_pool=4 data.residual_c=3", tuple(range(10))),
      ] for s in seeds],
    # session 18 (outputs/s18_<name>/seedS; the experiment named, at bd74ca1, plus the overrides; same box make)
    *[("c4", f"outputs/s18_{name}/seed{s}", overrides)
      for name, overrides, seeds in [
          ("data", "experiment=lagrangian_data (seeds 10-19 at bd74ca1)", tuple(range(10, 20))),
          ("free", "experiment=lagrangian (seeds 10-19 at bd74ca1)", tuple(range(10, 20))),
          # seeds 10-19 ran as experiment=lagrangian_data_small, the same config (tests/test_lagrangian.py)
          ("small", f"experiment=lagrangian_data {SMALL}", tuple(range(20))),
          ("proj02", "experiment=lagrangian_data physics.friction_law=projection physics.velocity_smoothing=0.02",
           (0, 1)),
          ("proj005", "experiment=lagrangian_data physics.friction_law=projection physics.velocity_smoothing=0.005",
           (0, 1)),
          ("mirror", "experiment=lagrangian_data model.mirror_y=true", (0, 1, 3, 7)),
          ("smallmir", f"experiment=lagrangian_data {SMALL} model.mirror_y=true", (0, 1, 3, 4)),
          ("tw003", "experiment=lagrangian_data model.time_warp=0.003", (0, 1)),
          ("tw03", "experiment=lagrangian_data model.time_warp=0.03", (0, 1)),
          ("smallproj", "experiment=lagrangian_data_small physics.friction_law=projection "
           "physics.velocity_smoothing=0.005", tuple(range(10))),
      ] for s in seeds],
    # session 19 (outputs/s19_<name>/seedS, at f02ba8c: the same arithmetic as bd74ca1 for these presets)
    *[("c4", f"outputs/s19_{name}/seed{s}", overrides)
      for name, overrides, seeds in [
          ("data", "experiment=lagrangian_data (seeds 20-29 at f02ba8c)", tuple(range(20, 30))),
          ("free", "experiment=lagrangian (seeds 20-29 at f02ba8c)", tuple(range(20, 30))),
      ] for s in seeds],
]
# the preset's ablation on C4, one ingredient changed at a time (session 15; README "2D in the Lagrangian frame"):
# python train.py -m experiment=lagrangian seed=S +ablation=<a>,<b>,... hydra.sweep.dir=multirun/lagrangian_ablation_<x>_seedS
ABLATION_SWEEPS = [f"multirun/lagrangian_ablation_{part}_seed{seed}" for seed in (0, 1) for part in "ab"]
ABLATION_TARGET = Path("benchmarks/results/ablation_lagrangian_c4.csv")
# where the mass is (session 16; README "why the trade-off"): the reference's film against two runs' sheets
FILM_RUNS = ["outputs/s16_base/seed0", "outputs/s16_long/seed0"]
FILM_TARGET = Path("benchmarks/results/film_share_c4.csv")
FILM_TIMES_S = (0.1, 0.2, 0.35)
FILM_BEYOND_X_M = 0.3
SPLIT_TIME_S = 0.3  # iou_mean_before_split / _after_split (README: the early IoU is where the runs lose)
KEEP = ("status", "train_time_s", "epochs", "rmse_h_global_m", "iou_mean", "iou_final", "volume_ratio_min",
        "volume_ratio_final", "volume_ratio_max", "area_excess_pct", "mean_speed_peak_m_s", "mean_speed_ref_peak_m_s",
        "holdout_loss")


DEPOSIT = ("h_max_final_m", "h_max_ref_final_m", "rmse_h_at_points_final_m")


def deposit_at_points(run: str, metrics: dict) -> dict[str, float]:
    """Both final h_max and the final deposit's depth RMSE at the scene's data points (C4: P1-P10): from metrics.json
    where it has them (since session 13), else from the run's fields.npz against the (cached) reference."""
    if all(key in metrics for key in DEPOSIT):
        return {key: metrics[key] for key in DEPOSIT}
    cfg = OmegaConf.load(Path(run) / ".hydra" / "config.yaml")
    scene = build_scene(cfg.case)
    fields = np.load(Path(run) / "fields.npz")
    ref = load_or_compute(scene, cfg.reference)
    out = {"h_max_final_m": float(fields["h"][-1].max()), "h_max_ref_final_m": float(ref.h[-1].max())}
    if scene.observation_points:
        out["rmse_h_at_points_final_m"] = depth_rmse_at_points(fields["h"][-1], ref.h[-1], ref.x, ref.y,
                                                               scene.observation_points)
    return out


def iou_before_and_after_split(run: str) -> dict[str, float]:
    """Where the IoU is won or lost: the mean over the snapshots of time_series.csv before SPLIT_TIME_S (on C4 the
    collapse and spreading, the reference's front still moving) and from it on (the deposit), as iou_mean is over all."""
    series = pd.read_csv(Path(run) / "time_series.csv")
    early = series.t < SPLIT_TIME_S
    return {"iou_mean_before_split": float(series.iou[early].mean()),
            "iou_mean_after_split": float(series.iou[~early].mean())}


def run_row(case: str, seed: int, run: str, metrics: dict, **columns) -> dict:
    """One finished run's row: the columns given, its metrics (KEEP), the final deposit and the IoU split."""
    info = json.loads((Path(run) / "run_info.json").read_text())
    return {"case": case, "seed": seed, **columns, **{k: metrics.get(k) for k in KEEP}, **deposit_at_points(run, metrics),
            **iou_before_and_after_split(run), "git_commit": info.get("git_commit"),
            "cpu": info.get("machine", {}).get("cpu"), "run_dir": run}


def finished_metrics(run: str) -> dict | None:
    """A finished run's metrics.json; None if the run is gone, still running or failed."""
    path = Path(run) / "metrics.json"
    metrics = json.loads(path.read_text()) if path.is_file() else {}
    return metrics if metrics.get("status") == "ok" and (Path(run) / "fields.npz").is_file() else None


def collect_ablation() -> None:
    """ABLATION_TARGET: one row per job of the ablation sweeps (ABLATION_SWEEPS), a job gone keeping its row."""
    previous = pd.read_csv(ABLATION_TARGET) if ABLATION_TARGET.is_file() else pd.DataFrame(columns=["run_dir"])
    rows = []
    for sweep in ABLATION_SWEEPS:
        jobs = sorted(Path(sweep).glob("[0-9]*"), key=lambda p: int(p.name)) if Path(sweep).is_dir() else []
        if not jobs:
            rows.extend(previous[previous.run_dir.astype(str).str.startswith(sweep + "/")].to_dict("records"))
            continue
        for job in jobs:
            run = str(job)
            metrics = finished_metrics(run)
            if metrics is None:
                rows.extend(previous[previous.run_dir == run].to_dict("records"))
                continue
            cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
            rows.append(run_row(cfg.case.name, int(cfg.seed), run, metrics, ablation=cfg.ablation_name))
    frame = pd.DataFrame(rows)
    frame.to_csv(ABLATION_TARGET, index=False)
    if len(frame):
        print(frame[["ablation", "seed", "iou_mean", "iou_final", "rmse_h_global_m", "area_excess_pct",
                     "iou_mean_before_split", "iou_mean_after_split", "train_time_s"]].round(4).to_string(index=False))


def film_row(source: str, h: np.ndarray, x: np.ndarray, t: np.ndarray, threshold: float) -> dict:
    """The mass share below the wet threshold at FILM_TIMES_S and t_max (collect_seeds.sheet_diagnostics) and the
    final mass share downslope of x = FILM_BEYOND_X_M, of one field h (time, x, y) on the reference's grid."""
    final = h[-1]
    beyond = float(final[x > FILM_BEYOND_X_M].sum() / final.sum())
    shares = {k: v for k, v in sheet_diagnostics(h, t, threshold, FILM_TIMES_S).items() if k.startswith("sheet_mass")}
    return {"source": source, **shares, f"mass_share_beyond_x_{FILM_BEYOND_X_M:g}m_final": beyond}


def collect_film() -> None:
    """FILM_TARGET: the reference's row and one per FILM_RUNS run (a run gone keeps its row)."""
    previous = pd.read_csv(FILM_TARGET) if FILM_TARGET.is_file() else pd.DataFrame(columns=["source"])
    finished = [run for run in FILM_RUNS if finished_metrics(run) is not None]
    if not finished:
        return
    cfg = OmegaConf.load(Path(finished[0]) / ".hydra" / "config.yaml")
    scene = build_scene(cfg.case)
    ref = load_or_compute(scene, cfg.reference)
    rows = [film_row("reference", ref.h, ref.x, ref.t, scene.wet_threshold)]
    for run in FILM_RUNS:
        if run in finished:
            fields = np.load(Path(run) / "fields.npz")
            rows.append(film_row(run, fields["h"], fields["x"], fields["t"], scene.wet_threshold))
        else:
            rows.extend(previous[previous.source == run].to_dict("records"))
    frame = pd.DataFrame(rows)
    frame.to_csv(FILM_TARGET, index=False)
    print(frame.round(3).to_string(index=False))


def main() -> None:
    previous = pd.read_csv(TARGET) if TARGET.is_file() else pd.DataFrame(columns=["run_dir"])
    rows = []
    for case, run, overrides in RUNS:
        metrics = finished_metrics(run)
        if metrics is None:  # gone, running or failed
            kept = previous[previous.run_dir == run]
            print(f"{run}: no finished run, " + ("row kept from the CSV" if len(kept) else "skipped"))
            rows.extend(kept.to_dict("records"))
            continue
        rows.append(run_row(case, int(Path(run).name.removeprefix("seed")), run, metrics, overrides=overrides))
    frame = pd.DataFrame(rows)
    TARGET.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(TARGET, index=False)
    print(frame.drop(columns=["run_dir", "git_commit"]).round(4).to_string(index=False))
    collect_ablation()
    collect_film()


if __name__ == "__main__":
    main()
