"""Sweeps end to end: train.py -m through the basic and joblib launchers leaves summary.csv (the AggregateSweep
callback); a failed job is listed; every preset composes at both scales with the expected number of jobs; the Slurm
and Optuna configs compose and the Slurm job renders to an sbatch script without a cluster."""
import sys

import pandas as pd
import pytest
from hydra import compose as hydra_compose
from hydra import initialize_config_dir
from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from avalanche_pinn import report
from avalanche_pinn.config import validate
from conftest import BACKGROUND, CONF, ROOT, TINY_OVERRIDES, compose, run_cli

FAST = ["evaluation.figures=false"]


def run_sweep(sweep_dir, *overrides):
    """`python train.py -m ...` in this process (train.py's cli(): Hydra's sweeper, launcher and callbacks)."""
    return run_cli("train.py", ["-m", *overrides, f"hydra.sweep.dir={sweep_dir}"])


def sweep_in_its_own_process(sweep_dir, *overrides):
    """`python train.py -m ...` in a process of its own: for what only a process shows (the callback's exit hook, the
    launchers' workers). The ones of `make test` start with the session (conftest.Background)."""
    cmd = [sys.executable, str(ROOT / "train.py"), "-m", *overrides, f"hydra.sweep.dir={sweep_dir}"]
    return BACKGROUND.run(cmd, cwd=ROOT, timeout=240)


def multirun_config(overrides):
    """The config a multirun starts from (hydra node included), as train.py -m would compose it."""
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return hydra_compose(config_name="config", overrides=list(overrides), return_hydra_config=True)


def planned_jobs(overrides):
    """The job override lists the basic sweeper would launch (preset params first, command line last)."""
    cfg = multirun_config(overrides)
    params = cfg.hydra.sweeper.params or {}
    texts = [f"{k}={v}" for k, v in params.items()] + list(overrides)
    batches = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(texts), None)
    return cfg, [job for batch in batches for job in batch]


def job_config(overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = hydra_compose(config_name="config", overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)


def test_basic_launcher_sweep_writes_summary_and_provenance(tmp_path, tiny_overrides):
    result = run_sweep(tmp_path, *tiny_overrides, *FAST, "seed=0,1")
    assert result.returncode == 0, result.stderr[-3000:]
    summary = pd.read_csv(tmp_path / report.SUMMARY)
    assert list(summary["job"]) == [0, 1] and list(summary["status"]) == ["ok", "ok"]
    assert list(summary["seed"]) == [0, 1] and summary["rmse_h_mean"].notna().all()
    assert (tmp_path / report.BY_SETTING).is_file()
    for job in ("0", "1"):  # next to its metrics, every run records its config and what it ran on
        assert (tmp_path / job / ".hydra" / "config.yaml").is_file()
        info = pd.read_json(tmp_path / job / "run_info.json", typ="series")
        assert info["git_commit"] and info["packages"]["torch"] and info["machine"]["cpu"]


@BACKGROUND.job(__file__, "test_joblib_launcher_sweep")
def joblib_sweep(folder):
    return folder, sweep_in_its_own_process(folder, *TINY_OVERRIDES, *FAST, "seed=0,1", "hydra/launcher=joblib",
                                            "hydra.launcher.n_jobs=2")


def test_joblib_launcher_sweep():
    tmp_path, result = BACKGROUND.result("joblib_sweep")
    assert result.returncode == 0, result.stderr[-3000:]
    assert "Joblib.Parallel(n_jobs=2" in result.stdout + result.stderr
    summary = pd.read_csv(tmp_path / report.SUMMARY)
    assert list(summary["status"]) == ["ok", "ok"] and sorted(summary["seed"]) == [0, 1]


@BACKGROUND.job(__file__, "test_a_failed_job_is_listed_not_dropped")
def sweep_with_a_failed_job(folder):
    return folder, sweep_in_its_own_process(folder, *TINY_OVERRIDES, *FAST, "model.depth=2,0")


def test_a_failed_job_is_listed_not_dropped():
    # job 1 has a config error. train.py exits 2 for it today, which stops Hydra's launcher at once (the callback's
    # exit hook still aggregates); once train.py raises instead in a multirun, the job's metrics.json says "failed".
    # Its own process: the exit hook runs when the process ends.
    tmp_path, result = BACKGROUND.result("sweep_with_a_failed_job")
    assert result.returncode != 0
    summary = pd.read_csv(tmp_path / report.SUMMARY)
    assert list(summary["job"]) == [0, 1]
    assert summary.loc[0, "status"] == "ok"
    assert summary.loc[1, "status"] in ("failed", "missing") and summary.loc[1, "model.depth"] == 0
    assert isinstance(summary.loc[1, "reason"], str) and summary.loc[1, "reason"]


# ---------------------------------------------------------------------------------------------- preset composition
PRESETS = [
    # (command-line overrides, planned jobs, case of the jobs)
    (["experiment=hp_sensitivity_1d"], 16, None),
    (["experiment=hp_sensitivity_1d", "scale=paper"], 3 * 5 * 5 * 3, None),
    (["experiment=min_data_c4"], 4, "c4"),
    (["experiment=min_data_c4", "scale=paper"], 20 * 3, "c4"),
    (["experiment=repeatability_c4"], 2, "c4"),
    (["experiment=repeatability_c4", "scale=paper"], 3, "c4"),
    (["experiment=transfer_c4_c2", "case=c4"], 1, "c4"),
    (["experiment=transfer_c4_c2"], 2, "c2"),
    (["experiment=transfer_c4_c2", "scale=paper"], 6, "c2"),
]


@pytest.mark.parametrize("overrides, n_jobs, case", PRESETS, ids=lambda v: " ".join(v) if isinstance(v, list) else "")
def test_preset_composes_at_its_scale(overrides, n_jobs, case):
    cfg, jobs = planned_jobs(overrides)
    assert len(jobs) == n_jobs
    scale = "paper" if "scale=paper" in overrides else "smoke"
    assert cfg.scale == scale and scale in str(cfg.hydra.sweep.dir)
    for job in (jobs[0], jobs[-1]):
        resolved = job_config(job)
        validate(resolved)  # every key the preset or its scale file sets still exists and is valid
        if case:
            assert resolved["case"]["name"] == case
        if scale == "smoke":
            assert resolved["trainer"]["epochs"] <= 100 and resolved["data"]["n_collocation"] <= 512
        else:  # paper scale leaves the case's own setting alone
            case_alone = compose([f"case={resolved['case']['name']}"])  # the case file with its base
            if "study" not in resolved:
                assert resolved["model"]["width"] == case_alone.model.width


def test_hp_sensitivity_varies_one_key_around_the_paper_setting():
    _, jobs = planned_jobs(["experiment=hp_sensitivity_1d", "scale=paper"])
    width_jobs = [j for j in jobs if "+experiment/hp_1d=width" in j and "case=sh1d_decoupled_h" in j and "seed=0" in j]
    assert len(width_jobs) == 5
    resolved = [job_config(j) for j in width_jobs]
    assert [r["model"]["width"] for r in resolved] == [8, 16, 32, 64, 128]
    assert all(r["study"] == {"axis": "width", "value": r["model"]["width"]} for r in resolved)
    # everything else at decoupled_h's paper setting (Table hp_settings)
    assert {(r["model"]["depth"], r["trainer"]["epochs"], r["data"]["n_collocation"], r["optim"]["lr"])
            for r in resolved} == {(5, 5000, 2000, 1e-3)}
    lr = job_config(next(j for j in jobs if "+experiment/hp_1d=lr" in j and "hp.level='4'" in j))
    assert lr["optim"]["lr"] == 0.1 and lr["study"]["axis"] == "lr"


def test_transfer_initialises_from_step_one_checkpoint():
    _, jobs = planned_jobs(["experiment=transfer_c4_c2"])
    inits = {r["transfer"]["init"]: r["init_from"] for r in map(job_config, jobs)}
    assert inits["scratch"] is None
    assert inits["c4"] == "multirun/transfer_c4_c2_smoke/source/0/checkpoints/last.ckpt"
    source = multirun_config(["experiment=transfer_c4_c2", "case=c4"])
    assert source.hydra.sweep.dir == "multirun/transfer_c4_c2_smoke/source"


def test_min_data_sweeps_points_per_profile():
    _, jobs = planned_jobs(["experiment=min_data_c4", "scale=paper"])
    assert sorted({job_config(j)["data"]["obs_per_profile"] for j in jobs[::3]}) == list(range(1, 21))


def test_optuna_preset_composes():
    for scale, n_trials in (("smoke", 3), ("paper", 40)):
        cfg = multirun_config(["experiment=optuna_1d", f"scale={scale}"])
        sweeper = OmegaConf.to_container(cfg.hydra.sweeper, resolve=True)
        assert sweeper["_target_"].endswith("OptunaSweeper") and sweeper["direction"] == "minimize"
        assert sweeper["n_trials"] == n_trials and sweeper["sampler"]["_target_"].endswith("TPESampler")
        assert {"optim.lr", "model.width", "model.depth"} <= set(sweeper["params"])
        assert cfg.objective == "rmse_h_mean"
    job = job_config(["experiment=optuna_1d", "+experiment/scale/optuna_1d=smoke", "optim.lr=0.01"])
    assert job["optim"]["lr"] == 0.01 and job["trainer"]["epochs"] == 60


def test_slurm_launcher_composes_and_renders_an_sbatch_script(tmp_path, monkeypatch):
    submitit = pytest.importorskip("submitit")
    import submitit.slurm.slurm as slurm
    from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf

    cfg = multirun_config(["experiment=repeatability_c4", "scale=paper", "hydra/launcher=slurm_gpu",
                           "hydra.launcher.partition=gpu", "hydra.launcher.timeout_min=90", f"hydra.sweep.dir={tmp_path}"])
    launcher = OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
    assert launcher["_target_"].endswith("SlurmLauncher")
    assert launcher["gpus_per_node"] == 1 and launcher["partition"] == "gpu" and launcher["timeout_min"] == 90
    # map the keys as hydra's SlurmLauncher.launch does, and render the job without sbatch/srun
    monkeypatch.setattr(slurm.shutil, "which", lambda name: f"/usr/bin/{name}")
    params = {k: v for k, v in launcher.items() if k != "_target_"}
    executor = submitit.AutoExecutor(cluster="slurm", folder=params.pop("submitit_folder"),
                                     slurm_max_num_timeout=params.pop("max_num_timeout"))
    base = set(OmegaConf.structured(BaseQueueConf).keys())
    executor.update_parameters(**{k if k in base else f"slurm_{k}": v for k, v in params.items()})
    script = executor._executor._make_submission_file_text("python -u -m submitit.core._submit", "uid")
    for line in ("#SBATCH --partition=gpu", "#SBATCH --gpus-per-node=1", "#SBATCH --time=90",
                 "#SBATCH --cpus-per-task=8", "#SBATCH --mem=32GB", "export OMP_NUM_THREADS=8"):
        assert line in script
    assert str(tmp_path / ".submitit") in script


@pytest.mark.slow
def test_optuna_smoke_study_runs(tmp_path):
    result = sweep_in_its_own_process(tmp_path, "experiment=optuna_1d", "hydra.sweeper.n_trials=2")
    assert result.returncode == 0, result.stderr[-3000:]
    best = OmegaConf.load(tmp_path / "optimization_results.yaml")
    summary = pd.read_csv(tmp_path / report.SUMMARY)
    assert len(summary) == 2 and (summary["status"] == "ok").all()
    assert best.best_value == pytest.approx(summary["rmse_h_mean"].min())


@pytest.mark.slow
def test_submitit_local_launcher_runs_a_job(tmp_path, tiny_overrides):
    result = sweep_in_its_own_process(tmp_path, *tiny_overrides, *FAST, "seed=0", "hydra/launcher=submitit_local",
                                      "hydra.launcher.timeout_min=5")
    assert result.returncode == 0, result.stderr[-3000:]
    assert list(pd.read_csv(tmp_path / report.SUMMARY)["status"]) == ["ok"]



@BACKGROUND.job(__file__, "test_a_seed_sweep_of_2d_runs_ends_with_their_ensemble")
def seed_sweep_2d(folder):
    return folder, sweep_in_its_own_process(
        folder, "experiment=lagrangian", "trainer.epochs=4", "data.n_collocation=64", "model.width=8", "model.depth=2",
        "trainer.val_every=2", "trainer.ckpt_every=2", "trainer.log_every=2", "trainer.progress_bar=false",
        "reference.dx=0.02", "reference.n_snapshots=5", "reference.progress=false", *FAST, "seed=0,1")


def test_a_seed_sweep_of_2d_runs_ends_with_their_ensemble():
    tmp_path, result = BACKGROUND.result("seed_sweep_2d")
    assert result.returncode == 0, result.stderr[-3000:]
    members = [pd.read_json(tmp_path / job / "metrics.json", typ="series") for job in ("0", "1")]
    ensemble = pd.read_json(tmp_path / report.ENSEMBLE / "metrics.json", typ="series")
    assert ensemble["kind"] == "ensemble" and ensemble["n_members"] == 2
    assert ensemble["member_iou_mean"] == pytest.approx([m["iou_mean"] for m in members])
    # each member keeps the pile's volume, so their mean depth does too
    assert ensemble["volume_ratio_final"] == pytest.approx(members[0]["volume_ratio_final"], rel=1e-6)
