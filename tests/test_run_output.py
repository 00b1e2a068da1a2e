"""What a run tells its user: the last lines (folder, headline metrics beside the paper's bar, figures, TensorBoard),
a progress bar over optimiser steps, each log line once, no library noise, files 0644, and a default that finishes
in minutes."""
import csv
import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from avalanche_pinn.scenes.paper_bars import PAPER_BARS, headline
from conftest import BACKGROUND, ROOT, SHARED_TABLES


def test_the_bars_are_the_papers():
    if not SHARED_TABLES.is_dir():
        pytest.skip("the paper's tables are not beside this clone")
    rows = list(csv.DictReader(open(SHARED_TABLES / "metrics_2d.csv")))
    for row in rows:
        bars = PAPER_BARS[row["case"].lower()]
        assert bars["iou_mean"][0] == pytest.approx(float(row["mean_iou_pct"]) / 100)
        assert bars["rmse_h_global_m"][0] == pytest.approx(float(row["global_rmse_m"]))
    one_d = {(r["scene"], r["quantity"]): r["value"] for r in csv.DictReader(open(SHARED_TABLES / "metrics_1d.csv"))}
    assert PAPER_BARS["sh1d_coupled"]["rmse_h_mean"][0] == float(one_d["coupled", "rmse_h_mean"])
    assert PAPER_BARS["sh1d_coupled"]["rmse_u_wet_mean"][0] == float(one_d["coupled", "rmse_u_mean"])
    for row in csv.DictReader(open(SHARED_TABLES / "pseudo2d.csv")):
        assert PAPER_BARS[f"pseudo2d_{row['zeta_deg']}"]["volume_ratio_final"][0] == float(row["final_volume_ratio"])


def test_headlines_sit_beside_the_bar():
    assert headline("sh1d_coupled", {"rmse_h_mean": 1.7e-3, "rmse_u_wet_mean": 8.9e-3, "rmse_u_mean": 0.9}, 1) == \
        "rmse_h_mean 1.70e-03 (paper 4.30e-02), rmse_u_wet_mean 8.90e-03 (paper 7.90e-02)"
    assert headline("c4", {"iou_mean": 0.72, "rmse_h_global_m": 0.0043}, 2) == \
        "iou_mean 72.0 % (paper 69.0 %), rmse_h_global_m 4.30 mm (paper 6.70 mm)"
    assert headline("my_scene", {"iou_mean": 0.5, "rmse_h_global_m": 0.001}, 2) == \
        "iou_mean 50.0 %, rmse_h_global_m 1.00 mm"


def test_summary_lines_name_folder_metrics_figures_and_tensorboard(tmp_path):
    from avalanche_pinn.pipeline import summary_lines

    (tmp_path / "figures").mkdir()
    (tmp_path / "tb").mkdir()
    lines = summary_lines(tmp_path, {"case": "c4", "iou_mean": 0.7, "rmse_h_global_m": 0.005, "epochs": 100,
                                     "train_time_s": 12.0})
    assert 3 <= len(lines) <= 6
    assert lines[0] == f"run folder: {tmp_path}"
    assert "(paper 69.0 %)" in lines[1] and "(paper 6.70 mm)" in lines[1] and "100 steps" in lines[1]
    assert any(line.strip() == f"figures: {tmp_path / 'figures'}/" for line in lines)
    assert any(f"tensorboard --logdir {tmp_path / 'tb'}" in line for line in lines)


def test_a_plain_train_py_runs_the_fast_preset(capsys):
    sys.path.insert(0, str(ROOT))
    import train

    assert train._default_preset(["train.py"]) == ["train.py", "experiment=sh1d_fast"]
    assert train._default_preset(["train.py", "hydra.run.dir=x"]) == ["train.py", "hydra.run.dir=x",
                                                                      "experiment=sh1d_fast"]
    assert "case=sh1d_coupled" in capsys.readouterr().err  # the paper's settings, named
    for argv in (["train.py", "case=c4"], ["train.py", "experiment=c4_cpu"], ["train.py", "trainer.epochs=5"],
                 ["train.py", "-m", "seed=0,1"]):
        assert train._default_preset(argv) == argv


def test_the_progress_bar_counts_steps_and_names_the_stage():
    from avalanche_pinn.pipeline import StepProgressBar

    bar = StepProgressBar(adam_steps=10, total_steps=30, refresh_every=5, metric="rmse_h_mean")
    trainer = SimpleNamespace(is_global_zero=True, global_step=0, callback_metrics={})
    module = SimpleNamespace(val_history=[{"step": 5, "rmse_h_mean": 0.0123}])
    bar.on_train_start(trainer, module)
    trainer.global_step = 5
    bar.on_train_batch_end(trainer, module, None, None, 0)
    assert (bar.bar.n, bar.bar.total, bar.bar.desc.rstrip(": ")) == (5, 30, "Adam")
    assert "rmse_h_mean=0.0123" in str(bar.bar.postfix)
    trainer.global_step = 15
    bar.on_train_batch_end(trainer, module, None, None, 0)
    assert bar.bar.desc.rstrip(": ") == "L-BFGS"
    bar.on_train_end(trainer, module)
    # an Adam-only run names Adam to its last step
    adam_only = StepProgressBar(adam_steps=10, total_steps=10, refresh_every=5, metric="rmse_h_mean")
    trainer.global_step = 0
    adam_only.on_train_start(trainer, module)
    trainer.global_step = 10
    adam_only.on_train_batch_end(trainer, module, None, None, 0)
    assert adam_only.bar.desc.rstrip(": ") == "Adam"
    adam_only.on_train_end(trainer, module)


def test_the_sweep_sensitivity_plots_the_wet_velocity_error():
    import pandas as pd

    from avalanche_pinn import report

    frame = pd.DataFrame({"job": ["0", "1"], "status": ["ok", "ok"], "model.width": [8, 16],
                          "rmse_h_mean": [0.01, 0.02], "rmse_u_mean": [0.9, 0.8], "rmse_u_wet_mean": [0.03, 0.02],
                          "wall_time_s": [1.0, 2.0]})
    fig = report.figure_sensitivity(frame)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(label.startswith("rmse_u_wet_mean") for label in labels)
    assert not any(label.startswith("rmse_u_mean") for label in labels)  # the whole grid's, which the README drops


def test_layers_ensemble_does_not_import_report_and_report_no_hydra_internals():
    src = ROOT / "src" / "avalanche_pinn"
    assert "report" not in "".join(line for line in (src / "evaluation" / "ensemble.py").read_text().splitlines()
                                   if line.lstrip().startswith(("import", "from")))
    assert "hydra._internal" not in (src / "report.py").read_text()


def test_planned_grid_matches_hydras_basic_sweeper():
    from hydra._internal.core_plugins.basic_sweeper import BasicSweeper  # the reference only (tests may use it)
    from hydra.core.override_parser.overrides_parser import OverridesParser

    from avalanche_pinn.report import expand_grid

    texts = ["model.width=8,16", "seed=0,1,2", "case=c4", "+experiment/hp_1d=lr,width"]
    expected = BasicSweeper.split_arguments(OverridesParser.create().parse_overrides(texts), None)[0]
    assert expand_grid(texts) == expected


# ------------------------------------------------------------------------------------- a real tiny run
TINY = ["case=sh1d_coupled", "trainer.epochs=40", "data.n_collocation=128", "data.n_ic=64", "data.n_bc=32",
        "model.width=8", "model.depth=2", "trainer.val_every=20", "trainer.ckpt_every=20", "trainer.log_every=10",
        "evaluation.nx=51", "evaluation.nt=11"]


RUN_TESTS = ("test_a_run_ends_by_telling_its_result", "test_a_run_prints_each_line_once_and_no_library_noise",
             "test_every_file_a_run_writes_is_0644", "test_run_info_records_a_dirty_flag_and_the_diffs_hash")


@BACKGROUND.job(__file__, *RUN_TESTS)
def tiny_cli_run(folder):
    """The real command line, in a process of its own (what a user sees: its output, its files under umask 022)."""
    run_dir = folder / "run"
    out = BACKGROUND.run([sys.executable, str(ROOT / "train.py"), f"hydra.run.dir={run_dir}", *TINY], cwd=ROOT,
                         timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"}, umask=0o022)
    return run_dir, out


@pytest.fixture(scope="module")
def tiny_run():
    run_dir, out = BACKGROUND.result("tiny_cli_run")
    assert out.returncode == 0, out.stderr[-3000:]
    return run_dir, out


def test_a_run_ends_by_telling_its_result(tiny_run):
    run_dir, out = tiny_run
    last = out.stdout.strip().splitlines()[-4:]
    assert last[0] == f"run folder: {run_dir}"
    assert "rmse_h_mean" in last[1] and "(paper 4.30e-02)" in last[1] and "(paper 7.90e-02)" in last[1]
    assert last[2].strip() == f"figures: {run_dir / 'figures'}/"
    assert last[3].strip() == f"TensorBoard: tensorboard --logdir {run_dir / 'tb'}"
    metrics = json.loads((run_dir / "metrics.json").read_text())
    assert metrics["status"] == "ok" and f"{metrics['rmse_h_mean']:.2e}" in last[1]


def test_a_run_prints_each_line_once_and_no_library_noise(tiny_run):
    _, out = tiny_run
    text = out.stdout + out.stderr
    assert "litlogger" not in text and "weights_only" not in text
    lines = [line for line in text.splitlines() if "available:" in line]  # Lightning's device lines
    assert len(lines) == len(set(lines)), lines


def test_every_file_a_run_writes_is_0644(tiny_run):
    run_dir, _ = tiny_run
    modes = {str(p.relative_to(run_dir)): oct(p.stat().st_mode & 0o777) for p in Path(run_dir).rglob("*") if p.is_file()}
    assert modes and all(m == "0o644" for m in modes.values()), {k: m for k, m in modes.items() if m != "0o644"}


def test_run_info_records_a_dirty_flag_and_the_diffs_hash(tiny_run, tmp_path):
    run_dir, _ = tiny_run
    info = json.loads((run_dir / "run_info.json").read_text())
    assert {"git_commit", "git_dirty", "git_diff_sha256"} <= set(info)
    from avalanche_pinn.provenance import git_state

    repo = tmp_path / "repo"
    repo.mkdir()
    git = ["git", "-C", str(repo), "-c", "user.email=t@t", "-c", "user.name=t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (repo / "a.txt").write_text("1\n")
    subprocess.run([*git, "add", "a.txt"], check=True)
    subprocess.run([*git, "commit", "-qm", "a"], check=True)
    clean = git_state(repo)
    assert clean["git_commit"] and clean["git_dirty"] is False and clean["git_diff_sha256"] is None
    (repo / "case.yaml").write_text("zeta_deg: 30\n")  # an uncommitted case file
    dirty = git_state(repo)
    assert dirty["git_dirty"] is True and len(dirty["git_diff_sha256"]) == 64
    (repo / "case.yaml").write_text("zeta_deg: 31\n")
    assert git_state(repo)["git_diff_sha256"] != dirty["git_diff_sha256"]
