"""The study tools' arithmetic (avalanche_pinn.studies), the committed results/ reports, and the benchmark runner's
job handling (benchmarks/ is run from the repository root, as its modules say)."""
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from avalanche_pinn.studies import ensembles, manifest, report, seeds
from avalanche_pinn.studies.stats import (against_bar, disjoint_groups, mean_interval, seed_statistics, student_t_cdf,
                                          student_t_quantile)

ROOT = Path(__file__).resolve().parents[1]


def test_student_t_quantiles_match_the_tables():
    """Two-sided 95 % points from any statistics table (df 1, 2, 4, 9, 19, 1000) and the median."""
    for df, expected in [(1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (19, 2.0930), (1000, 1.9623)]:
        assert student_t_quantile(0.975, df) == pytest.approx(expected, abs=2e-4)
    assert student_t_quantile(0.025, 9) == pytest.approx(-2.2622, abs=2e-4)
    assert student_t_cdf(0.0, 5) == pytest.approx(0.5)
    assert student_t_cdf(1.0, 1) == pytest.approx(0.75, abs=1e-9)  # Cauchy: 1/2 + atan(1)/pi
    with pytest.raises(ValueError):
        student_t_quantile(1.0, 3)
    mean, low, high = mean_interval(np.array([1.0, 3.0]))
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - 12.7062, 2.0 + 12.7062), abs=1e-3)
    with pytest.raises(ValueError):
        mean_interval([1.0])


def _sweep_rows() -> pd.DataFrame:
    """Two widths x five seeds, one failed run and one seed listed twice."""
    rows = [dict(job=str(i), status="ok", **{"model.width": w, "seed": s}, iou_mean=v, rmse_h_global_m=0.004)
            for i, (w, s, v) in enumerate([(16, s, 0.70 + 0.01 * (-1) ** s) for s in range(5)]
                                          + [(64, s, 0.60 + 0.02 * s) for s in range(5)])]
    rows.append(dict(job="10", status="failed", **{"model.width": 64, "seed": 9}, iou_mean=0.0, rmse_h_global_m=1.0))
    rows.append(dict(rows[0], job="11"))  # the same seed again: counted once
    return pd.DataFrame(rows)


def test_seed_statistics_interval_and_bar():
    table = seed_statistics(_sweep_rows(), ["iou_mean"], by=["model.width"], bars={"iou_mean": 0.69}).set_index("model.width")
    assert list(table.index) == ["16", "64"] and list(table.n) == [5, 5]
    values16 = 0.70 + 0.01 * np.array([1, -1, 1, -1, 1])
    half = 2.7764 * values16.std(ddof=1) / math.sqrt(5)
    assert table.loc["16", "iou_mean_mean"] == pytest.approx(values16.mean())
    assert table.loc["16", "iou_mean_ci_low"] == pytest.approx(values16.mean() - half, abs=1e-5)
    assert table.loc["16", "iou_mean_n_meeting_bar"] == 5
    values64 = 0.60 + 0.02 * np.arange(5)
    assert table.loc["64", "iou_mean_n_meeting_bar"] == 0 and table.loc["64", "iou_mean_p_one_sided_vs_bar"] > 0.95
    assert table.loc["64", "iou_mean_t_vs_bar"] == pytest.approx((0.64 - 0.69) / (values64.std(ddof=1) / math.sqrt(5)))
    assert table.loc["64", "seeds"] == "0 1 2 3 4"  # the failed seed 9 is not a run to average
    # an error falls below its bar: 0.004 <= 0.0067 in every run
    assert against_bar([0.004, 0.005], 0.0067, higher=False)["n_meeting_bar"] == 2
    assert seed_statistics(_sweep_rows(), ["iou_mean"], by=["model.width"], min_seeds=6).empty


def test_disjoint_groups_are_consecutive_and_drop_a_short_tail():
    assert disjoint_groups(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5]]
    assert disjoint_groups(list(range(4)), 1) == [[0], [1], [2], [3]]
    assert disjoint_groups(list(range(2)), 3) == []
    with pytest.raises(ValueError):
        disjoint_groups([1, 2], 0)


def test_seeds_cli_on_a_sweep_folder(tmp_path, capsys):
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    _sweep_rows().to_csv(sweep / "summary.csv", index=False)
    out = tmp_path / "stats.csv"
    assert seeds.main([str(sweep), "--bar", "iou_mean=0.69", "--out", str(out)]) == 0
    table = pd.read_csv(out)
    assert list(table["model.width"]) == [16, 64]  # found as the swept key, the seed left out
    assert {"iou_mean_mean", "rmse_h_global_m_ci_high", "iou_mean_n_meeting_bar"} <= set(table.columns)


@pytest.mark.parametrize("args, message", [
    (["missing_folder"], "no such file"),
    (["{sweep}", "--metric", "nope"], "no column nope"),
    (["{sweep}", "--bar", "iou_mean"], "expected METRIC=VALUE"),
    (["{sweep}", "--bar", "iou_mean=high"], "not a number"),
])
def test_seeds_cli_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    _sweep_rows().to_csv(sweep / "summary.csv", index=False)
    out = tmp_path / "stats.csv"
    assert seeds.main([a.format(sweep=sweep) for a in args] + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not out.exists()


def _study(root: Path) -> Path:
    study = root / "demo"
    study.mkdir(parents=True)
    _sweep_rows().to_csv(study / "runs.csv", index=False)
    (study / "paper.csv").write_text(
        "table,scene,metric,paper,source,query,column,stat,scale,fmt,command\n"
        "T5,C4,mean IoU (%),69.0,demo/runs.csv,`model.width` == 16 and job < 10,iou_mean,mean,100,.1f,\"python train.py -m seed=0,1\"\n"
        "T5,C4 one run,mean IoU (%),69.0,demo/runs.csv,job == 0,iou_mean,value,100,.1f,python train.py\n"
        "T5,C1,mean IoU (%),70.9,,,,,,,python train.py case=c1\n")
    (study / manifest.MANIFEST).write_text(json.dumps({
        "title": "Demo", "description": "A demo study.", "command": "python train.py -m model.width=16,64 seed=0,1,2,3,4",
        "tables": [
            {"csv": "runs.csv", "title": "Rows", "kind": "rows", "query": "status == 'ok'",
             "columns": ["job", {"col": "iou_mean", "header": "IoU (%)", "scale": 100, "fmt": ".1f"}]},
            {"csv": "runs.csv", "title": "Over seeds", "kind": "seed_statistics", "by": ["model.width"],
             "metrics": [{"col": "iou_mean", "header": "IoU (%)", "scale": 100, "fmt": ".1f", "bar": 0.69}]},
            {"csv": "paper.csv", "title": "Paper", "kind": "paper"}],
        "not_yet_run": [{"what": "more seeds", "command": "python train.py -m seed=5,6"}]}))
    return study


def test_report_renders_rows_statistics_and_paper_lookups(tmp_path):
    study = _study(tmp_path)
    text = report.render(study, tmp_path)
    assert text.startswith(report.GENERATED) and "# Demo" in text and "A demo study." in text
    assert "| 0 | 71.0 |" in text and "| 10 | 0.0 |" not in text  # the query kept the ok rows only
    values16 = 100 * (0.70 + 0.01 * np.array([1, -1, 1, -1, 1]))
    mean, low, high = mean_interval(values16)
    assert f"| 16 | 5 | {mean:.1f} ({low:.1f}–{high:.1f}) |" in text
    assert "5 of 5" in text and "0 of 5" in text
    assert f"{mean:.1f} ({low:.1f}–{high:.1f}), 5 seeds" in text  # the paper row's mean, looked up in runs.csv
    assert "| 69.0 | 71.0 |" in text and "not yet run" in text
    assert "## Not yet run" in text and "`python train.py -m seed=5,6`" in text


def test_report_check_and_write_and_a_bad_manifest(tmp_path, capsys):
    study = _study(tmp_path / "results")
    results = str(tmp_path / "results")
    assert report.main(["--results", results, "--check"]) == 1  # no report.md yet
    assert report.main(["--results", results]) == 0
    assert report.main(["--results", results, "--check"]) == 0
    (study / "runs.csv").write_text((study / "runs.csv").read_text().replace("0.71", "0.75", 1))
    assert report.main(["--results", results, "--check"]) == 1  # a CSV changed: its report is stale
    before = (study / report.REPORT).read_text()
    data = json.loads((study / manifest.MANIFEST).read_text())
    data["tables"].append({"csv": "gone.csv"})
    (study / manifest.MANIFEST).write_text(json.dumps(data))
    capsys.readouterr()
    assert report.main(["--results", results]) == 2
    assert "gone.csv" in capsys.readouterr().err
    assert (study / report.REPORT).read_text() == before  # nothing written


def test_committed_reports_are_what_their_csvs_give():
    """results/*/report.md must be regenerated (`make report`) whenever a CSV or manifest changes."""
    assert report.main(["--results", str(ROOT / "results"), "--check"]) == 0


def test_record_table_adds_and_updates_an_entry(tmp_path):
    study = tmp_path / "s"
    manifest.record_table(study, "a.csv", "A", {"command": "python -m x", "commit": "abc", "machine": None})
    manifest.record_table(study, "a.csv", "A again", {"command": "python -m x --y", "commit": "def"})
    data = json.loads((study / manifest.MANIFEST).read_text())
    assert [t["csv"] for t in data["tables"]] == ["a.csv"]
    assert data["tables"][0] == {"csv": "a.csv", "title": "A", "command": "python -m x --y", "commit": "def"}


def test_ensembles_take_finished_runs_in_seed_order(tmp_path):
    runs = []
    for seed, status in [(3, "ok"), (0, "ok"), (1, "failed"), (2, "ok")]:
        run = tmp_path / f"run{seed}"
        (run / ".hydra").mkdir(parents=True)
        (run / ".hydra" / "config.yaml").write_text(f"seed: {seed}\n")
        (run / "metrics.json").write_text(json.dumps({"status": status, "iou_mean": 0.7}))
        runs.append(run)
    assert [s for s, _, _ in ensembles.finished_runs(runs)] == [0, 2, 3]
    with pytest.raises(ValueError, match="seed 0"):
        ensembles.finished_runs(runs + [tmp_path / "run0"])


def test_train_jobs_runs_in_parallel_keeps_order_and_trusts_no_stale_metrics(tmp_path, monkeypatch):
    """benchmarks.run.train_jobs on a stub train.py: results in the given order, a job that exits non-zero is
    failed even where an earlier benchmark left an ok metrics.json in its folder, and its stderr tail is kept."""
    import textwrap

    from benchmarks import run

    (tmp_path / "train.py").write_text(textwrap.dedent("""
        import json, pathlib, sys, time
        args = dict(a.split("=", 1) for a in sys.argv[1:])
        run_dir = pathlib.Path(args["hydra.run.dir"])
        time.sleep(float(args.get("sleep", 0)))
        if args.get("fail"):
            print("error: stub failure", file=sys.stderr)
            sys.exit(3)
        (run_dir / "metrics.json").write_text(json.dumps({"status": "ok", "train_time_s": 1.0, "seed": args["seed"]}))
    """))
    monkeypatch.setattr(run, "ROOT", tmp_path)
    monkeypatch.setattr(run, "RUNS", tmp_path / "runs")
    stale = tmp_path / "runs" / "b"
    stale.mkdir(parents=True)
    (stale / "metrics.json").write_text(json.dumps({"status": "ok"}))
    jobs = [("a", ["seed=0", "sleep=0.5"]), ("b", ["seed=1", "fail=1"]), ("c", ["seed=2"])]
    results = run.train_jobs(jobs, gpu=False, parallel=2)
    assert [r["name"] for r in results] == ["a", "b", "c"]
    assert [r["metrics"]["status"] for r in results] == ["ok", "failed", "ok"]
    assert results[2]["metrics"]["seed"] == "2" and all(r["peak_rss_mb"] > 0 for r in results)
    assert "stub failure" in (tmp_path / "runs" / "b" / "bench_stderr.log").read_text()


@pytest.mark.parametrize("figure", ["c4", "sh1d"])
def test_time_to_accuracy_legends_sit_below_the_axes(tmp_path, monkeypatch, figure):
    """The legend of a time-to-accuracy figure must not cover the axes (it did when drawn inside them)."""
    import matplotlib.pyplot as plt

    from benchmarks import run

    kept = []
    monkeypatch.setattr(run.plt, "close", lambda fig=None: kept.append(fig))  # keep the figure to measure it
    if figure == "c4":
        history = pd.DataFrame({"train_time_s": [10.0, 20.0, 40.0], "rmse_h_global_m": [0.01, 0.006, 0.004],
                                "iou_mean": [0.3, 0.6, 0.72]})
        run.plot_c4_history(history, "test", tmp_path / "f.png")
    else:
        history = pd.DataFrame({"train_time_s": [10.0, 20.0, 40.0], "rmse_h": [0.1, 0.01, 0.002],
                                "rmse_u_wet": [0.3, 0.05, 0.006]})
        run.plot_sh1d_histories({"a": history, "b": history * 1.1}, "test", tmp_path / "f.png")
    fig = kept[0]
    renderer = fig.canvas.get_renderer()
    legend_box = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        assert legend_box.y1 <= ax.get_window_extent(renderer).y0 + 1e-6
    assert (tmp_path / "f.png").is_file()
    monkeypatch.undo()
    plt.close(fig)


def test_ensemble_rows_score_disjoint_groups_and_single_runs(tmp_path, monkeypatch):
    """k = 1 rows are the runs' own metrics; k = 2 groups consecutive seeds, each scored once (the scorer stubbed:
    avalanche_pinn.evaluation.ensemble has its own tests), a short last group dropped."""
    from avalanche_pinn.evaluation import ensemble

    runs = [(s, tmp_path / f"run{s}", {"status": "ok", "iou_mean": 0.6 + 0.01 * s, "rmse_h_global_m": 0.004,
                                       "area_excess_pct": 1.0, "train_time_s": 10.0}) for s in range(5)]
    scored = []

    def fake_evaluate(run_dirs, out_dir, draw_figures=True):
        scored.append(([p.name for p in run_dirs], out_dir.relative_to(tmp_path).as_posix()))
        return {"iou_mean": 0.7, "iou_mean_majority": 0.71, "rmse_h_global_m": 0.003, "area_excess_pct": 2.0,
                "train_time_s_total": 20.0}

    monkeypatch.setattr(ensemble, "evaluate", fake_evaluate)
    rows = ensembles.ensemble_rows(runs, [1, 2], tmp_path)
    assert list(rows.k) == [1] * 5 + [2] * 2 and list(rows.seeds) == ["0", "1", "2", "3", "4", "0-1", "2-3"]
    assert rows.iou_mean.iloc[3] == pytest.approx(0.63) and rows.iou_mean_majority.iloc[3] == pytest.approx(0.63)
    assert rows.train_time_s_total.iloc[0] == 10.0 and rows.iou_mean.iloc[5] == 0.7
    assert scored == [(["run0", "run1"], "k2/0-1"), (["run2", "run3"], "k2/2-3")]
