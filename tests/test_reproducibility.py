"""`seed` fixes everything: the same seed twice on the CPU gives identical metrics and fields; another seed does
not. Every run records what it was made with (package versions, git commit, machine)."""
import json

import numpy as np
import pytest

from avalanche_pinn.pipeline import train
from conftest import compose

TIMES = {"wall_time_s", "train_time_s"}


def run(tmp_path, name, overrides, seed):
    metrics = train(compose([*overrides, f"seed={seed}", "evaluation.figures=false"]), tmp_path / name)
    assert metrics["status"] == "ok"
    return json.loads((tmp_path / name / "metrics.json").read_text()), np.load(tmp_path / name / "fields.npz")


def test_same_seed_twice_gives_identical_metrics(tmp_path, tiny_overrides):
    overrides = ["case=sh1d_coupled", *tiny_overrides]
    first, fields_a = run(tmp_path, "a", overrides, seed=3)
    second, fields_b = run(tmp_path, "b", overrides, seed=3)
    assert set(first) == set(second)
    assert {k: v for k, v in first.items() if k not in TIMES} == {k: v for k, v in second.items() if k not in TIMES}
    for key in ("h", "u"):
        np.testing.assert_array_equal(fields_a[key], fields_b[key])
    other, _ = run(tmp_path, "c", overrides, seed=4)
    assert other["rmse_h_mean"] != pytest.approx(first["rmse_h_mean"], rel=1e-9, abs=0)


def test_run_records_its_provenance(tiny_1d_run):
    run_dir, metrics = tiny_1d_run("sh1d_decoupled_h")
    assert metrics["status"] == "ok"
    info = json.loads((run_dir / "run_info.json").read_text())
    assert info["python"] and info["git_commit"]
    assert all(info["packages"][name] for name in ("torch", "lightning", "hydra-core", "numpy"))
    assert info["machine"]["cpu"] and info["machine"]["torch_threads"] >= 1
