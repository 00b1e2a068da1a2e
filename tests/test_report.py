"""Sweep aggregation on hand-made sweep folders: the table (failed and missing jobs kept), the per-setting stats, the
study figures and the command line. No training here: the folders imitate what Hydra and train.py leave."""
import json

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from avalanche_pinn import report

BASIC = "hydra._internal.core_plugins.basic_sweeper.BasicSweeper"


def write_job(sweep, num, overrides, metrics=None, config=None, fields=None, reference=None):
    """One job folder as Hydra + train.py leave it: .hydra/overrides.yaml, [.hydra/config.yaml], [metrics.json]."""
    job = sweep / str(num)
    (job / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create(list(overrides)), job / ".hydra" / "overrides.yaml")
    if config is not None:
        OmegaConf.save(OmegaConf.create(config), job / ".hydra" / "config.yaml")
    if metrics is not None:
        (job / "metrics.json").write_text(json.dumps(metrics))
    if fields is not None:
        np.savez(job / "fields.npz", **fields)
    if reference is not None:
        np.savez(job / "reference.npz", **reference)
    return job


def write_multirun(sweep, task_overrides, params=None, sweeper=BASIC, **sweeper_keys):
    cfg = {"hydra": {"sweeper": {"_target_": sweeper, "params": params, **sweeper_keys},
                     "overrides": {"task": list(task_overrides)}}}
    OmegaConf.save(OmegaConf.create(cfg), sweep / "multirun.yaml")


def ok_1d(rmse_h, rmse_u=0.3, wall=10.0, case="sh1d_coupled"):
    return {"case": case, "status": "ok", "wall_time_s": wall, "train_time_s": wall - 1, "epochs": 60,
            "rmse_h_mean": rmse_h, "rmse_u_mean": rmse_u, "rmse_u_wet_mean": 2 * rmse_u, "device": "cpu"}


def ok_2d(rmse, iou, wall=100.0):
    return {"case": "c4", "status": "ok", "wall_time_s": wall, "train_time_s": wall - 5, "epochs": 100,
            "rmse_h_global_m": rmse, "iou_mean": iou, "wetted_area_final_m2": 0.2, "volume_ratio_final": 1.0}


def make_grid_sweep_with_failures(sweep):
    """model.width=8,16 x seed=0,1 planned; job 0 ok, 1 failed, 2 started without metrics.json, 3 never launched."""
    sweep.mkdir()
    write_multirun(sweep, ["model.width=8,16", "seed=0,1"])
    write_job(sweep, 0, ["model.width=8", "seed=0"], ok_1d(0.1))
    write_job(sweep, 1, ["model.width=8", "seed=1"],
              {"case": "sh1d_coupled", "status": "failed", "reason": "non-finite loss at step 12", "epochs": 12})
    write_job(sweep, 2, ["model.width=16", "seed=0"])
    return sweep


def test_table_keeps_failed_and_missing_jobs(tmp_path):
    sweep = make_grid_sweep_with_failures(tmp_path / "sweep")
    frame = report.aggregate(sweep)
    on_disk = pd.read_csv(sweep / report.SUMMARY)
    assert list(on_disk["job"]) == [0, 1, 2, 3]
    assert list(on_disk["status"]) == ["ok", "failed", "missing", "missing"]
    assert on_disk.loc[1, "reason"] == "non-finite loss at step 12"
    assert "no metrics.json" in on_disk.loc[2, "reason"]
    assert "never launched" in on_disk.loc[3, "reason"]
    # the never-launched job still carries its overrides, expanded from multirun.yaml
    assert list(on_disk["model.width"]) == [8, 8, 16, 16] and list(on_disk["seed"]) == [0, 1, 0, 1]
    assert on_disk.loc[0, "rmse_h_mean"] == pytest.approx(0.1) and np.isnan(on_disk.loc[1, "rmse_h_mean"])
    assert list(on_disk.columns[:3]) == ["job", "status", "reason"]
    assert len(frame) == 4
    assert report.swept_keys(frame) == ["model.width", "seed"]
    # the per-setting table averages the ok jobs only
    stats = pd.read_csv(sweep / report.BY_SETTING)
    row = stats[stats["model.width"] == 8].iloc[0]
    assert row["rmse_h_mean_mean"] == pytest.approx(0.1) and row["rmse_h_mean_count"] == 1


def test_command_line_lists_failures(tmp_path, capsys):
    sweep = make_grid_sweep_with_failures(tmp_path / "sweep")
    assert report.main([str(sweep), "--no-figures"]) == 0
    out = capsys.readouterr().out
    assert "4 jobs, 1 ok" in out and "job 1: failed: non-finite loss" in out and "job 3: missing" in out
    assert (sweep / report.SUMMARY).is_file() and not (sweep / report.FIGURES).exists()
    assert report.main([str(tmp_path / "nowhere")]) == 2
    (tmp_path / "empty").mkdir()
    assert report.main([str(tmp_path / "empty")]) == 1


def test_optuna_sweep_lists_unlaunched_trials(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["experiment=optuna_1d"], sweeper="hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper",
                   n_trials=3)
    write_job(sweep, 0, ["optim.lr=0.001", "model.width=16"], ok_1d(0.2))
    frame = report.collect(sweep)
    assert list(frame["status"]) == ["ok", "missing", "missing"]


@pytest.mark.parametrize("text, expected", [
    ("model.width=16", ("model.width", 16)),
    ("optim.lr=1.0e-3", ("optim.lr", 0.001)),
    ("+experiment/hp_1d=lr", ("experiment/hp_1d", "lr")),
    ("hp.level='1'", ("hp.level", "1")),
    ("init_from=null", ("init_from", None)),
    ("case=sh1d_coupled", ("case", "sh1d_coupled")),
])
def test_parse_override(text, expected):
    assert report.parse_override(text) == expected


def make_study_sweep(sweep):
    """A one-at-a-time study as hp_sensitivity_1d leaves it: study.axis / study.value in each job's config."""
    sweep.mkdir()
    num = 0
    rng = np.random.default_rng(0)
    for case in ("sh1d_decoupled_h", "sh1d_coupled"):
        for axis, key, values in (("lr", "optim.lr", [1e-3, 1e-2]), ("width", "model.width", [8, 16])):
            for level, value in enumerate(values):
                for seed in (0, 1):
                    overrides = [f"case={case}", f"+experiment/hp_1d={axis}", f"hp.level='{level}'", f"seed={seed}"]
                    group, name = key.split(".")
                    config = {"seed": seed, group: {name: value}, "study": {"axis": axis, "value": f"${{{key}}}"}}
                    metrics = ok_1d(0.1 + 0.01 * rng.random(), wall=1 + level, case=case)
                    if case == "sh1d_decoupled_h":
                        metrics.pop("rmse_u_mean")
                    write_job(sweep, num, overrides, metrics, config)
                    num += 1
    return sweep


def test_one_at_a_time_study(tmp_path):
    sweep = make_study_sweep(tmp_path / "sweep")
    frame = report.aggregate(sweep)
    assert (frame["status"] == "ok").all() and len(frame) == 16
    # study.value is the resolved value of the varied key, per job
    lr_rows = frame[frame["study.axis"] == "lr"]
    assert sorted(lr_rows["study.value"].astype(float).unique()) == [1e-3, 1e-2]
    assert sorted(frame.loc[frame["study.axis"] == "width", "study.value"].astype(float).unique()) == [8, 16]
    names = sorted(p.name for p in (sweep / report.FIGURES).iterdir())
    assert names == ["seed_spread.png", "sensitivity_sh1d_coupled.png", "sensitivity_sh1d_decoupled_h.png"]
    # one figure row per axis, columns: error and wall time; one line per metric (the level index is no line key)
    fig = report.figure_sensitivity(frame[frame["case"] == "sh1d_coupled"])
    axes = np.asarray(fig.axes).reshape(2, 2)
    assert [len(ax.containers) for ax in axes[:, 0]] == [2, 2]  # rmse_h_mean, rmse_u_mean
    assert [len(ax.containers) for ax in axes[:, 1]] == [1, 1]


def make_min_data_sweep(sweep):
    sweep.mkdir()
    write_multirun(sweep, ["experiment=min_data_c4"], params={"data.obs_per_profile": "1,3,5", "seed": "0,1"})
    num = 0
    for n in (1, 3, 5):
        for seed in (0, 1):
            write_job(sweep, num, [f"data.obs_per_profile={n}", f"seed={seed}", "experiment=min_data_c4"],
                      ok_2d(rmse=0.01 / n + 0.001 * seed, iou=0.5 + 0.05 * n))
            num += 1
    return sweep


def test_min_data_table_and_figure(tmp_path):
    sweep = make_min_data_sweep(tmp_path / "sweep")
    frame = report.aggregate(sweep)
    assert len(frame) == 6 and (frame["status"] == "ok").all()
    assert report.setting_keys(frame) == ["data.obs_per_profile"]
    stats = pd.read_csv(sweep / report.BY_SETTING)
    assert stats["rmse_h_global_m_mean"].tolist() == pytest.approx([0.0105, 0.01 / 3 + 0.0005, 0.0025])
    assert (sweep / report.FIGURES / "rmse_vs_N.png").stat().st_size > 5000
    assert (sweep / report.FIGURES / "sensitivity.png").is_file()


def make_repeatability_sweep_2d(sweep, seeds=(0, 1, 2)):
    """C4-shaped fields (nt, nx, ny) per seed, with the reference solution beside each job."""
    sweep.mkdir()
    write_multirun(sweep, ["experiment=repeatability_c4"], params={"seed": ",".join(map(str, seeds))})
    x, y, t = np.linspace(-0.4, 0.8, 25), np.linspace(-0.4, 0.4, 17), np.linspace(0, 0.95, 5)
    X, Y = np.meshgrid(x, y, indexing="ij")

    def pile(spread, t_):
        r2 = (X - 0.3 * t_) ** 2 + Y ** 2
        return np.maximum(0.2 * (1 - r2 / (0.05 + spread * t_) ** 2), 0)

    reference = {"x": x, "y": y, "t": t, "h": np.stack([pile(0.3, s) for s in t])}
    for seed in seeds:
        h = np.stack([pile(0.3 + 0.02 * seed, s) for s in t])
        fields = {"x": x, "y": y, "t": t, "h": h, "u": 0 * h, "v": 0 * h}
        write_job(sweep, seed, [f"seed={seed}", "experiment=repeatability_c4"], ok_2d(0.006 + 0.0005 * seed, 0.7),
                  fields=fields, reference=reference)
    return sweep


def test_repeatability_figures_2d(tmp_path):
    sweep = make_repeatability_sweep_2d(tmp_path / "sweep")
    report.aggregate(sweep)
    fig_dir = sweep / report.FIGURES
    assert (fig_dir / "seed_spread.png").stat().st_size > 5000
    assert (fig_dir / "profiles_across_seeds.png").stat().st_size > 5000
    fig = report.figure_profiles_across_seeds(report.collect(sweep), sweep)
    # centreline and cross-slope rows; 3 runs + the reference per panel
    assert len(fig.axes) == 8 and all(len(ax.lines) == 4 for ax in fig.axes)


def test_figures_skip_quietly_without_ok_jobs(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_job(sweep, 0, ["seed=0"], {"case": "c4", "status": "failed", "reason": "boom"})
    frame = report.aggregate(sweep)
    assert list(frame["status"]) == ["failed"] and not (sweep / report.FIGURES).exists()


def test_named_job_folders_are_not_matched_to_the_plan(tmp_path):
    # hydra.sweep.subdir=${hydra.job.override_dirname}: folders are not job numbers, so no job is reported unlaunched
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_multirun(sweep, ["model.width=8,16"])
    write_job(sweep, "model.width=8", ["model.width=8"], ok_1d(0.1))
    write_job(sweep, "model.width=16", ["model.width=16"], ok_1d(0.2))
    frame = report.collect(sweep)
    assert sorted(frame["model.width"]) == [8, 16] and (frame["status"] == "ok").all()


def test_callback_aggregates_train_sweeps_only(tmp_path):
    sweep = make_grid_sweep_with_failures(tmp_path / "sweep")
    callback = report.AggregateSweep(figures=False, jobs=["train"])
    for name, expect in (("reference", False), ("train", True)):
        config = OmegaConf.create({"hydra": {"job": {"name": name}, "sweep": {"dir": str(sweep)}}})
        callback.on_multirun_start(config)
        callback.on_multirun_end(config)
        assert (sweep / report.SUMMARY).is_file() == expect


def test_restarts_are_selected_by_the_holdout_loss_per_setting(tmp_path):
    """selected.csv: per setting the seed with the lowest holdout_loss (not the best IoU: the choice must not see the
    reference), with the restart count and the summed training time; failed seeds are not candidates."""
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    losses = {("c4", 0): 0.20, ("c4", 1): 0.15, ("c4", 2): 0.30, ("c2", 0): 0.10, ("c2", 1): 0.40}
    for num, ((case, seed), loss) in enumerate(losses.items()):
        # the IoU rises with the loss here: a selection by IoU would pick the other seeds
        metrics = {**ok_2d(0.002, 0.5 + loss), "holdout_loss": loss}
        write_job(sweep, num, [f"case={case}", f"seed={seed}"], metrics)
    # a failed job with the lowest loss of all is not a candidate
    write_job(sweep, 9, ["case=c4", "seed=3"], {"case": "c4", "status": "failed", "reason": "non-finite loss",
                                                "holdout_loss": 0.01})
    report.aggregate(sweep, figures=False)
    selected = pd.read_csv(sweep / report.SELECTED).set_index("case")
    assert selected.loc["c4", "seed"] == 1 and selected.loc["c2", "seed"] == 0
    assert selected.loc["c4", "n_restarts"] == 3 and selected.loc["c4", "seeds"] == "0 1 2"
    assert selected.loc["c4", "restarts_train_time_s"] == pytest.approx(3 * 95.0)
    assert selected.loc["c4", "iou_mean"] == pytest.approx(0.65)


def test_no_selection_without_seeds_or_holdout_loss(tmp_path):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    write_job(sweep, 0, ["seed=0"], ok_2d(0.002, 0.5))
    write_job(sweep, 1, ["seed=1"], ok_2d(0.002, 0.6))
    report.aggregate(sweep, figures=False)
    assert not (sweep / report.SELECTED).exists()


def test_a_single_run_folder_is_refused_and_its_summary_kept(tmp_path, capsys):
    run = tmp_path / "run"
    (run / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create({"case": {"name": "c4"}}), run / ".hydra" / "config.yaml")
    (run / "metrics.json").write_text(json.dumps({"case": "c4", "status": "ok", "iou_mean": 0.7}))
    (run / "summary.csv").write_text("case,mean_iou_pct\nc4,70.0\n")
    assert report.main([str(run)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "single run" in err and len(err.splitlines()) == 1
    assert (run / "summary.csv").read_text() == "case,mean_iou_pct\nc4,70.0\n"  # was an empty table
    assert not (run / "figures").exists()


def test_the_sweep_ends_with_its_summary_lines(tmp_path):
    sweep = tmp_path / "sweep"
    make_grid_sweep_with_failures(sweep)
    frame = report.aggregate(sweep, figures=False)
    lines = report.summary_lines(sweep, frame)
    assert 3 <= len(lines) <= 6
    assert lines[0].startswith(f"summary: {sweep / 'summary.csv'} (")
    assert any("(paper 4.30e-02)" in line for line in lines)
    assert lines[-1] == f"  TensorBoard: tensorboard --logdir {sweep}"
