"""The benchmark collectors' own arithmetic (benchmarks/ is run from the repository root, as its modules say)."""
import numpy as np
import pytest

from benchmarks.collect_lagrangian import FILM_BEYOND_X_M, film_row
from benchmarks.collect_seeds import sheet_diagnostics


def test_film_row_counts_the_mass_below_the_threshold_and_beyond_x():
    """Two snapshots on a 4 x 2 grid: known shares of the mass below the wet threshold and downslope of x = 0.3 m."""
    x, t, threshold = np.array([0.0, 0.1, 0.35, 0.5]), np.array([0.1, 0.95]), 0.004
    h = np.zeros((2, 4, 2))
    h[0, 0] = [0.010, 0.010]  # all wet at 0.1 s
    h[1, 0] = [0.010, 0.002]  # at t_max: 0.002 of 0.016 below the threshold...
    h[1, 2] = [0.003, 0.001]  # ...and 0.004 more, all of it beyond x = 0.3 m
    row = film_row("synthetic", h, x, t, threshold)
    assert FILM_BEYOND_X_M == 0.3
    assert row["source"] == "synthetic"
    assert row["sheet_mass_share_0.1s"] == pytest.approx(0.0)
    assert row["sheet_mass_share_final"] == pytest.approx(0.006 / 0.016)
    assert row["mass_share_beyond_x_0.3m_final"] == pytest.approx(0.004 / 0.016)
    # the snapshot nearest each asked time: 0.2 s and 0.35 s both fall on the first here
    assert row["sheet_mass_share_0.2s"] == row["sheet_mass_share_0.35s"] == pytest.approx(0.0)


def test_sheet_diagnostics_area_share_counts_cells_over_one_millimetre():
    h = np.array([[[0.002, 0.0005], [0.0, 0.0]]])
    out = sheet_diagnostics(h, np.array([0.1]), 0.001)
    assert out["area_share_over_1mm_final"] == pytest.approx(0.25)
    assert out["sheet_mass_share_final"] == pytest.approx(0.0005 / 0.0025)


def test_student_t_quantiles_match_the_tables():
    """Two-sided 95 % points from any statistics table (df 1, 2, 4, 9, 19, 1000) and the median."""
    from benchmarks.seed_statistics import student_t_cdf, student_t_quantile
    for df, expected in [(1, 12.7062), (2, 4.3027), (4, 2.7764), (9, 2.2622), (19, 2.0930), (1000, 1.9623)]:
        assert student_t_quantile(0.975, df) == pytest.approx(expected, abs=2e-4)
    assert student_t_quantile(0.025, 9) == pytest.approx(-2.2622, abs=2e-4)
    assert student_t_cdf(0.0, 5) == pytest.approx(0.5)
    assert student_t_cdf(1.0, 1) == pytest.approx(0.75, abs=1e-9)  # Cauchy: 1/2 + atan(1)/pi
    with pytest.raises(ValueError):
        student_t_quantile(1.0, 3)


def test_seed_table_interval_and_verdicts():
    """Ten seeds at 0.70 +- 0.01 clear 0.69 by their interval; five at 0.66-0.74 reach it but not clearly; a
    group of three is left out; a failed run does not count."""
    import pandas as pd
    from benchmarks.seed_statistics import mean_interval, seed_table
    tight = 0.70 + 0.01 * np.array([1, -1] * 5)
    wide = np.array([0.66, 0.68, 0.70, 0.72, 0.74])
    rows = [dict(case="c4", overrides="tight", epochs=750, seed=s, status="ok", iou_mean=v, rmse_h_global_m=0.004,
                 train_time_s=100.0) for s, v in enumerate(tight)]
    rows += [dict(case="c4", overrides="wide", epochs=750, seed=s, status="ok", iou_mean=v, rmse_h_global_m=0.004 + s * 1e-4,
                  train_time_s=50.0) for s, v in enumerate(wide)]
    rows += [dict(case="c4", overrides="few", epochs=750, seed=s, status="ok", iou_mean=0.9, rmse_h_global_m=0.001,
                  train_time_s=1.0) for s in range(3)]
    rows.append(dict(case="c4", overrides="wide", epochs=750, seed=9, status="failed", iou_mean=0.0,
                     rmse_h_global_m=1.0, train_time_s=1.0))
    table = seed_table(pd.DataFrame(rows), bar_iou=0.69, bar_rmse=0.0067).set_index("overrides")
    assert list(table.index) == ["tight", "wide"]
    half = 2.2622 * np.std(tight, ddof=1) / np.sqrt(10)
    assert table.loc["tight", "iou_ci95_low"] == pytest.approx(0.70 - half, abs=1e-6)
    assert bool(table.loc["tight", "clearly_above_paper_iou"]) and not bool(table.loc["wide", "clearly_above_paper_iou"])
    assert table.loc["wide", "n_seeds"] == 5 and table.loc["wide", "n_at_or_above_paper_iou"] == 3
    assert table.loc["wide", "t_vs_paper_iou"] == pytest.approx(0.01 / (np.std(wide, ddof=1) / np.sqrt(5)))
    assert bool(table.loc["wide", "clearly_below_paper_rmse"])
    mean, low, high = mean_interval(np.array([1.0, 3.0]))
    assert (mean, low, high) == pytest.approx((2.0, 2.0 - 12.7062, 2.0 + 12.7062), abs=1e-3)


def test_seed_table_pools_two_labels_into_one_more_row():
    import pandas as pd
    from benchmarks.seed_statistics import seed_table
    rows = [dict(case="c4", overrides=label, epochs=750, seed=s, status="ok", iou_mean=v, rmse_h_global_m=0.004,
                 train_time_s=1.0) for label, seeds, v in [("a", range(5), 0.7), ("b", range(5, 10), 0.8)] for s in seeds]
    table = seed_table(pd.DataFrame(rows), pools={"a+b": ["a", "b"]}).set_index("overrides")
    assert list(table.index) == ["a", "b", "a+b"]
    assert table.loc["a+b", "n_seeds"] == 10 and table.loc["a+b", "iou_mean"] == pytest.approx(0.75)
    assert table.loc["a+b", "seeds"] == " ".join(str(s) for s in range(10))


def test_ensemble_groups_are_disjoint_runs_of_consecutive_seeds():
    from benchmarks.ensemble_statistics import disjoint_groups
    assert disjoint_groups(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5]]
    assert disjoint_groups(list(range(4)), 1) == [[0], [1], [2], [3]]
    assert disjoint_groups(list(range(2)), 3) == []
    with pytest.raises(ValueError):
        disjoint_groups([1, 2], 0)


def test_ensemble_table_margin_over_spread_and_interval():
    import pandas as pd
    from benchmarks.ensemble_statistics import ensemble_table
    from benchmarks.seed_statistics import mean_interval
    iou = [0.72, 0.74, 0.73, 0.75]
    rows = pd.DataFrame([dict(setting="s", k=3, members=str(i), iou_mean=v, iou_mean_majority=v + 0.01,
                              rmse_h_global_m=0.004, area_excess_pct=p, train_time_s_total=300.0)
                         for i, (v, p) in enumerate(zip(iou, (-5, 0, 5, 10)))]
                        + [dict(setting="s", k=5, members="0", iou_mean=0.8, iou_mean_majority=0.8,
                                rmse_h_global_m=0.004, area_excess_pct=0, train_time_s_total=500.0)])
    table = ensemble_table(rows, bar_iou=0.69).set_index("k")
    assert list(table.index) == [3]  # one group of 5 has no interval
    assert table.loc[3, "iou_ci95_low"] == pytest.approx(mean_interval(np.array(iou))[1])
    assert table.loc[3, "margin_over_spread"] == pytest.approx((0.735 - 0.69) / np.std(iou, ddof=1))
    assert table.loc[3, "n_at_or_above_paper_iou"] == 4 and table.loc[3, "iou_majority_mean"] == pytest.approx(0.745)
    assert (table.loc[3, "area_excess_pct_min"], table.loc[3, "area_excess_pct_max"]) == (-5, 10)


def test_train_jobs_runs_in_parallel_keeps_order_and_trusts_no_stale_metrics(tmp_path, monkeypatch):
    """benchmarks.run.train_jobs on a stub train.py: results in the given order, a job that exits non-zero is
    failed even where an earlier benchmark left an ok metrics.json in its folder, and its stderr tail is kept."""
    import json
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
