"""studies.compare: two runs' metrics, exactly or to significant digits."""
import json

from avalanche_pinn.studies.compare import compare_metrics, main, same


def test_significant_digits():
    assert same(0.6921467, 0.6921467, None) and not same(0.69214, 0.69215, None)
    assert same(0.692146, 0.692149, 4) and not same(0.69214, 0.69264, 4)
    assert same(1234.5, 1234.9, 4) and not same(1234.0, 1236.0, 4)
    assert same(float("nan"), float("nan"), None) and not same(float("nan"), 1.0, 4)


def test_timings_are_listed_not_compared_and_missing_keys_are_named():
    r = compare_metrics({"iou_mean": 0.7, "train_time_s": 10.0, "old": 1.0, "case": "c4"},
                        {"iou_mean": 0.7, "train_time_s": 20.0, "new": 1.0, "case": "c4"})
    assert r["compared"] == 1 and r["differ"] == [] and r["only_a"] == ["old"] and r["only_b"] == ["new"]
    assert r["timings"] == [("train_time_s", 10.0, 20.0)]


def _run(folder, **metrics):
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps(metrics))


def test_folders_of_runs_are_paired_by_name_and_a_difference_fails(tmp_path, capsys):
    _run(tmp_path / "a" / "c4", iou_mean=0.70, wall_time_s=1.0)
    _run(tmp_path / "b" / "c4", iou_mean=0.70, wall_time_s=2.0)
    assert main([str(tmp_path / "a"), str(tmp_path / "b")]) == 0
    assert "c4: 1 metrics compared, identical" in capsys.readouterr().out
    _run(tmp_path / "a" / "lag", iou_mean=0.70)
    _run(tmp_path / "b" / "lag", iou_mean=0.71)
    assert main([str(tmp_path / "a"), str(tmp_path / "b"), "--digits", "4"]) == 1
    out = capsys.readouterr().out
    assert "lag: 1 metrics compared, 1 of 1 differ" in out and "iou_mean: 0.7 -> 0.71" in out
    assert main([str(tmp_path / "a"), str(tmp_path / "nowhere")]) == 2


def test_an_unfinished_run_fails_the_comparison(tmp_path, capsys):
    _run(tmp_path / "a", iou_mean=0.70, status="ok")
    _run(tmp_path / "b", status="running")
    assert main([str(tmp_path / "a"), str(tmp_path / "b")]) == 1
    assert "not both finished (status ok / running)" in capsys.readouterr().out
