"""Assemble benchmarks/results/data_free_seeds_c4.csv: C4 without deposit data (and with it) over repeated runs.

Every run is `python train.py experiment=data_free seed=S [overrides] ...` with one torch thread, two side by side
(README "2D without deposit data"). Training is chaotic in the round-off: a run is bit-reproducible, but the same
seed before and after a mathematically identical code change (or on another thread count) ends several IoU points
apart, so each row is one draw. Runs made before metrics.json carried `holdout_loss` are scored from their checkpoint
(pipeline.score_run). Usage (from the repository root): python -m benchmarks.collect_seeds
"""
import json
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import OmegaConf

from avalanche_pinn.data.envelope import distance_beyond_footprint, kinematic_reach
from avalanche_pinn.models.derivatives import fields_2d
from avalanche_pinn.physics import sh2d
from avalanche_pinn.pipeline import HOLDOUT_SEED, HOLDOUT_SETS, load_run, score_run
from avalanche_pinn.reference.api import load_or_compute
from avalanche_pinn.scenes import build_scene

# time bands (s) of the held-out PDE residual: the collapse against the late deposit
BANDS = ((0.0, 0.02), (0.02, 0.1), (0.1, 0.3), (0.3, 1.0))

RESULTS = Path("benchmarks/results")


def seeds(folder: str, *numbers: int) -> list[str]:
    """outputs/<folder>/seed<S> for each seed (the single runs of sessions 5 and 6); seeds 0-3 by default."""
    return [f"outputs/{folder}/seed{s}" for s in (numbers or range(4))]


RUNS = {
    # variant: run folders (outputs/<name> single runs; multirun/restarts_c4*/<job> seed sweeps
    # `python train.py -m experiment=data_free data.n_collocation=8000 [loss.w_data=50] seed=0,1,2,3
    # hydra.sweep.dir=multirun/restarts_c4[_data]`). Until commit ab4cf8b the preset had 8,000 points: those runs
    # are the "8,000 points" variants (today: add data.n_collocation=8000 to rerun them).
    "data_free (8,000 points)": ["outputs/df_p_r250", "outputs/df_seed1", "outputs/df_seed2", "outputs/df_seed3", "outputs/df_seed4",
                  "outputs/df_seed5"] + [f"multirun/restarts_c4/{j}" for j in range(4)],
    "data_free (8,000 points) physics.friction_law=projection": [f"outputs/df_proj_seed{s}" for s in range(4)],
    "data_free (8,000 points) loss.w_data=50": ["outputs/df_plus_data", "outputs/dfd_seed1"] + [f"multirun/restarts_c4_data/{j}" for j in range(4)],
    # python train.py -m experiment=data_free seed=0,1 (and 2,3) hydra.sweep.dir=multirun/df_n16k_a (b): run as
    # data.n_collocation=16000 before it became the preset's value (ab4cf8b)
    "data_free (16,000 points, the preset since ab4cf8b)": [f"multirun/df_n16k_{part}/{j}" for part in "ab" for j in range(2)],
    # python train.py -m experiment=data_free data.n_collocation=8000 model.time_warp=0.005 data.log_time_scale=0.005
    # seed=0,1 (and 2,3) hydra.sweep.dir=multirun/df_warp5ms_a (b)
    "data_free (8,000 points) time warp and log times 5 ms": [f"multirun/df_warp5ms_{part}/{j}" for part in "ab"
                                                              for j in range(2)],
    # the 8,000-point preset with loss.depth_scale_chunks=16 (commit 1ab4e14, removed after these two runs)
    "data_free (8,000 points) loss.depth_scale_chunks=16 (removed)": ["multirun/df_depth_a/0", "multirun/df_depth_b/0"],
    # the 16,000-point preset, seeds 0-3, two at a time: `python train.py experiment=data_free seed=S <overrides>
    # hydra.run.dir=outputs/s1_<name>/seedS`
    "data_free data.residual_pool=4 (residual-based resampling)": seeds("s1_rad"),
    "data_free data.volume_time_distribution=log data.volume_grid_jitter=true (commit 2888f24, removed)":
        seeds("s1_vollog"),
    "data_free model.hard_ic_edge_width=0.01": seeds("s1_edge10"),
    "data_free physics.velocity_smoothing=0.05": seeds("s1_vs50"),
    "data_free model.width=128 (seeds 0, 1)": seeds("s1_w128", 0, 1),
    # session 6, the same way (hydra.run.dir=outputs/s6_<name>/seedS)
    "data_free model.dry_beyond_reach=true": seeds("s6_dry"),
    "data_free model.dry_beyond_reach=true loss.thin_layer_depth=0.02 (commit d349a72, removed; seeds 0, 1)":
        seeds("s6_drythin", 0, 1),
    "data_free model.dry_beyond_reach=true loss.w_volume=1 (seeds 0, 1)": seeds("s6_dryvol1", 0, 1),
    # the first 0.1 s alone: + case.t_max=0.1 case.profile_times_s=[0,0.05,0.1] case.contour_times_s=[0,0.05,0.1]
    "data_free case.t_max=0.1 (the first 0.1 s alone; seeds 0, 1)": seeds("s6_win01", 0, 1),
    "data_free model.h_bias_init=-11 (seeds 0, 1)": seeds("s6_bias11", 0, 1),
    "data_free loss.volume_within_reach=true": seeds("s6_volreach", 0, 1)
        + seeds("s6_volreach23", 2, 3),
    "data_free model.dry_beyond_reach=true data.volume_times=16 (seeds 0, 1)": seeds("s6_dryvt16", 0, 1),
    "data_free model.dry_beyond_reach=true loss.mass_weight=10 (the mass residual squared x 10; never committed, removed; seeds 0, 1)":
        seeds("s6_drymass10", 0, 1),
    # session 7 (hydra.run.dir=outputs/s7_<name>/seedS)
    "data_free model.output_init=zero": seeds("s7_zinit"),
    # seeds 0-3 with both as overrides, 4-5 with the preset they then became (commit 08266fb): the same config
    "data_free model.output_init=zero loss.volume_within_reach=true (the preset since 08266fb)":
        seeds("s7_zvr", 0, 1, 2, 3, 4, 5) + seeds("s9_seeds", 6, 7, 8, 9),  # seeds 6-9: session 9, the same preset
    "data_free (the preset since 08266fb) model.dry_beyond_reach=true": seeds("s7_zvrdry"),
    # session 8 (hydra.run.dir=outputs/s8_<name>/seedS; seeds 0, 1)
    "data_free trainer.epochs=2500 (seeds 0, 1)": seeds("s8_ep2500", 0, 1),
    "data_free model.hard_ic_depth_power=2 (seeds 0, 1)": seeds("s8_dpow2", 0, 1),
    "data_free trainer.lbfgs_steps=500 optim.lbfgs_resample_every=100 (seeds 0, 1)": seeds("s8_lbfgs", 0, 1),
    "data_free loss.w_data=50 (seeds 0, 1)": seeds("s8_wdata", 0, 1),
    "data_free loss.late_weight=30 (seeds 0, 1)": seeds("s8_lw30", 0, 1),
    "data_free physics.friction_law=projection loss.late_weight=30 (seeds 0, 1)": seeds("s8_projlw30", 0, 1),
    "data_free model.hard_ic_time=0.0025 (seeds 0, 1)": seeds("s8_ict25", 0, 1),
    # session 9 (hydra.run.dir=outputs/s9_<name>/seedS): the preset again (seed 0: bit-identical to s7_zvr/seed0)
    "data_free (the preset, session 9 rerun; seed 0)": seeds("s9_base", 0),
    "data_free loss.late_weight=300 (seed 0)": seeds("s9_lw300", 0),
    "data_free model.split_time=0.3 (seeds 0, 1)": seeds("s9_split30", 0, 1),
    # session 10: the Lagrangian frame, `python train.py experiment=lagrangian seed=S <overrides>
    # hydra.run.dir=outputs/s10_<name>/seedS` (its residual_* columns are the flow map's, per unit mass in g^2, not
    # the Eulerian ones of the rows above). Before the preset took them: 4,000 points, flow-map blend 5 ms, no release term
    "lagrangian data.n_collocation=4000 model.hard_ic_time=0.005 (seed 0, 2 threads)": seeds("s10_lag4k", 0),
    "lagrangian data.n_collocation=4000 model.hard_ic_time=0.05 (seed 0)": seeds("s10_ts50", 0),
    "lagrangian data.n_collocation=4000 model.hard_ic_time=0.02 (seed 0)": seeds("s10_ts20", 0),
    "lagrangian data.n_collocation=4000 model.hard_ic_time=0.02 model.release_time=0.005 (= the session 10 preset)":
        seeds("s10_rel5", 0, 1, 2),
    # the committed preset (after two mathematically identical code changes: h0's derivatives cached, the jets' pair
    # products reordered): python train.py experiment=lagrangian seed=S hydra.run.dir=outputs/s10_lagc4/seedS
    "lagrangian (the session 10 preset, loss.mass_power=0)": seeds("s10_lagc4", 0, 3, 4),
    "lagrangian loss.late_weight=3 (seeds 0, 3)": seeds("s10_laglw3", 0, 3),
    "lagrangian (preset) data.time_distribution=log_mixed (seed 0)": seeds("s10_rel5lm", 0),
    "lagrangian (preset) loss.late_weight=10 (seed 0)": seeds("s10_rel5lw10", 0),
    # session 11, the same way (hydra.run.dir=outputs/s11_<name>/seedS), overrides on the session 10 preset
    "lagrangian loss.mass_power=0.5 (the preset since session 11)": seeds("s11_mp05", 0, 1, 2, 3, 4),
    "lagrangian loss.mass_power=1 (seeds 0, 3, 4)": seeds("s11_mp1", 0, 3, 4),
    "lagrangian data.label_density=mass (seed 0)": seeds("s11_md", 0),
    "lagrangian loss.mass_power=1 model.mirror_y=true (seed 3)": seeds("s11_mp1mir", 3),
    "lagrangian loss.mass_power=1 physics.friction_law=projection physics.velocity_smoothing=0.02 (seed 4)":
        seeds("s11_mp1proj", 4),
    "lagrangian loss.mass_power=1 loss.late_weight=3 (seed 4)": seeds("s11_mp1lw3", 4),
    "lagrangian trainer.lbfgs_steps=300 optim.lbfgs_resample_every=100 (seed 0)": seeds("s11_lbfgs", 0),
    # model.late_map_start=0.15 (commit 5f7f297, removed) is in lagrangian_summary.csv only: its checkpoint needs that code
}
KEEP = ("train_time_s", "rmse_h_global_m", "iou_mean", "iou_final", "volume_ratio_min", "volume_ratio_final",
        "area_excess_pct", "mean_speed_peak_m_s")


def diagnostics(run: str) -> dict[str, float]:
    """Reference-free diagnostics of a finished run: the mean squared PDE residual on the held-out points per time
    band, and the h-weighted speed of the wet material (h > the scene's wet threshold) at the last snapshot."""
    run_dir = Path(run)
    _, module, datamodule = load_run(run_dir)
    scene = module.scene
    points = torch.cat([datamodule.sample_holdout(HOLDOUT_SEED + k).collocation for k in range(HOLDOUT_SETS)])
    residual = module._pde_pointwise(points).detach().numpy()
    t = points[:, -1].numpy()
    out = {f"residual_{a:g}_{b:g}s": float(residual[(t >= a) & (t < b)].mean()) for a, b in BANDS}
    fields = np.load(run_dir / "fields.npz")
    h, speed = fields["h"][-1], np.hypot(fields["u"][-1], fields["v"][-1])
    wet = h > scene.wet_threshold
    out["final_wet_speed_m_s"] = float((h[wet] * speed[wet]).sum() / h[wet].sum())
    out.update(sheet_diagnostics(fields["h"], fields["t"], scene.wet_threshold))
    out.update(early_diagnostics(scene, fields))
    # the Eulerian residual needs an Eulerian network; a flow map's own residual (per unit mass) is in the bands
    out["momentum_imbalance_0.7s"] = float("nan") if module.lagrangian else momentum_imbalance(module, fields, 0.7)
    return out


def momentum_imbalance(module, fields, t: float) -> float:
    """sqrt(mean |R_momentum|^2 / mean |S|^2) over the wet material at time t (NaN past the run's window): the
    momentum residual against the sources (gravity, basal and internal friction) it should balance. 0: the forces
    balance (a deposit at rest has S = the pressure gradient); ~1: the network's motion ignores them."""
    if t > float(fields["t"][-1]):
        return float("nan")
    X, Y = np.meshgrid(fields["x"], fields["y"], indexing="ij")
    coords = torch.tensor(np.stack([X.ravel(), Y.ravel(), np.full(X.size, t)], axis=1), dtype=torch.float32)
    with torch.no_grad():
        f = fields_2d(module.net, coords, "forward")
        residual = sh2d.residuals(f, module.constants)
        s_x, s_y = sh2d.sources(f, module.constants)
    wet = f.h > module.scene.wet_threshold
    r2 = residual["x_momentum"][wet].square().mean() + residual["y_momentum"][wet].square().mean()
    s2 = s_x[wet].square().mean() + s_y[wet].square().mean()
    return float(torch.sqrt(r2 / s2))


def sheet_diagnostics(h: np.ndarray, t: np.ndarray, threshold: float, times: tuple[float, ...] = (0.1,)
                      ) -> dict[str, float]:
    """How much of the material lies in a thin sheet: the share of the mass below the wet threshold (which IoU and
    wetted area do not see) and the share of the domain under more than 1 mm, at the snapshots nearest `times` (s)
    and at t_max."""
    out = {}
    snapshots = [(f"{time:g}s", int(np.argmin(np.abs(t - time)))) for time in times] + [("final", len(t) - 1)]
    for name, k in snapshots:
        out[f"sheet_mass_share_{name}"] = float(h[k][h[k] <= threshold].sum() / h[k].sum())
        out[f"area_share_over_1mm_{name}"] = float((h[k] > 1e-3).mean())
    return out


def early_diagnostics(scene, fields) -> dict[str, float]:
    """At t = 0.05 s: the share of the mass beyond the front-speed bound r(t) (data/envelope.py; physically none
    can be there), the volume in the ring just outside the initial footprint, the volume ratio and the centroid's
    downslope position (the reference's stays near 0)."""
    x, y, t, h = fields["x"], fields["y"], fields["t"], fields["h"]
    k = int(np.argmin(np.abs(t - 0.05)))
    X, Y = np.meshgrid(x, y, indexing="ij")
    d = distance_beyond_footprint(scene, X, Y)
    beyond = d > kinematic_reach(scene, t[k])
    mass = h[k].sum()
    cell, v0 = (x[1] - x[0]) * (y[1] - y[0]), scene.initial_volume()
    return {"mass_beyond_reach_0.05s": float(h[k][beyond].sum() / mass),
            # the ring just outside the initial footprint (0 < d < R0), in units of V0: where the collapse puts
            # its material first
            "ring_volume_share_0.05s": float(h[k][(d > 0) & (d < scene.R0)].sum() * cell / v0),
            "volume_ratio_0.05s": float(mass * cell / v0),
            "centroid_x_0.05s": float((h[k] * X).sum() / mass)}


def main() -> None:
    # outputs/ and multirun/ are not in git: a run folder that is gone (a fresh clone) keeps its row from the CSV
    # already written, so collecting one session's runs does not drop the earlier sessions' rows
    target = RESULTS / "data_free_seeds_c4.csv"
    previous = pd.read_csv(target) if target.is_file() else pd.DataFrame(columns=["run_dir", "variant"])
    rows = []
    for variant, dirs in RUNS.items():
        for run in dirs:
            path = Path(run) / "metrics.json"
            if not path.is_file():
                kept = previous[(previous.run_dir == run) & (previous.variant == variant)]
                print(f"{run}: no metrics.json, " + ("row kept from the CSV" if len(kept) else "skipped"))
                rows.extend(kept.to_dict("records"))
                continue
            metrics = json.loads(path.read_text())
            if "holdout_loss" not in metrics:
                metrics.update(score_run(run))
            info = json.loads((Path(run) / "run_info.json").read_text())
            rows.append({"variant": variant, "seed": int(OmegaConf.load(Path(run) / ".hydra" / "config.yaml").seed),
                         **{k: metrics.get(k) for k in KEEP},
                         **{k: v for k, v in metrics.items() if k.startswith("holdout_loss")}, **diagnostics(run), "git_commit": info.get("git_commit"), "run_dir": run})
    # the reference's own sheet, for comparison (one row, variant "reference"), from any run's C4 config present
    present = [Path(run) for dirs in RUNS.values() for run in dirs if (Path(run) / ".hydra" / "config.yaml").is_file()]
    if present:
        cfg = OmegaConf.load(present[0] / ".hydra" / "config.yaml")
        scene = build_scene(cfg.case)
        ref = load_or_compute(scene, cfg.reference)
        rows.append({"variant": "reference", **sheet_diagnostics(ref.h, ref.t, scene.wet_threshold),
                     **early_diagnostics(scene, {"x": ref.x, "y": ref.y, "t": ref.t, "h": ref.h})})
    else:
        rows.extend(previous[previous.variant == "reference"].to_dict("records"))
    frame = pd.DataFrame(rows)
    frame.to_csv(target, index=False)
    print(frame.drop(columns=["run_dir", "git_commit"]).round(4).to_string(index=False))
    reference = frame[frame.variant == "reference"].dropna(axis=1).drop(columns="variant")
    print("reference: " + ", ".join(f"{k} {v:.3f}" for k, v in reference.iloc[0].items()))
    for variant, sub in frame[frame.variant != "reference"].groupby("variant", sort=False):
        rho = sub["holdout_loss"].rank().corr(sub["iou_mean"].rank())
        print(f"{variant}: {len(sub)} runs, IoU mean {sub.iou_mean.mean():.3f} min {sub.iou_mean.min():.3f} max "
              f"{sub.iou_mean.max():.3f}, >= 0.69 in {(sub.iou_mean >= 0.69).sum()}; V/V0 min >= 0.95 in "
              f"{(sub.volume_ratio_min >= 0.95).sum()}; RMSE max {sub.rmse_h_global_m.max() * 1e3:.2f} mm; "
              f"Spearman(holdout_loss, IoU) = {rho:+.2f}; final wet speed {sub.final_wet_speed_m_s.min():.2f}-"
              f"{sub.final_wet_speed_m_s.max():.2f} m/s (mean {sub.final_wet_speed_m_s.mean():.2f}); peak mean speed "
              f"{sub.mean_speed_peak_m_s.min():.2f}-{sub.mean_speed_peak_m_s.max():.2f} m/s; residual "
              + ", ".join(f"{c[9:]} {sub[c].mean():.2g}" for c in sub.columns if c.startswith("residual_"))
              + f"; mass below the wet threshold at 0.1 s {sub['sheet_mass_share_0.1s'].mean():.2f}, at t_max "
              f"{sub.sheet_mass_share_final.mean():.2f}")
    print(f"wrote {RESULTS / 'data_free_seeds_c4.csv'}")


if __name__ == "__main__":
    main()
