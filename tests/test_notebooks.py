"""The notebooks are stored executed (their outputs are what a reader sees on GitHub) and still execute top to bottom
(nbclient), from committed files only: the comparison across studies reads results/, the fields notebook reads a
run folder (a hand-made one here; as stored, a tiny run it makes itself: that one is slow)."""
import json
import os

import numpy as np
import pytest

from avalanche_pinn import report
from conftest import ROOT

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
NOTEBOOKS = ROOT / "notebooks"
EXPECTED = {"c4_approaches_compared", "one_run_fields_1d"}


def execute(name, monkeypatch, **env):
    """Run notebooks/<name>.ipynb as Jupyter would (working dir notebooks/); return its outputs' text and images."""
    for key, value in env.items():
        monkeypatch.setenv(key, str(value))
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend stores the figures
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=240, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    return outputs(nb)


def outputs(nb):
    texts, images = [], 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            texts.append(out.get("text", "") + str(out.get("data", {}).get("text/plain", "")))
            images += "image/png" in out.get("data", {})
    return "\n".join(texts), images


def test_the_notebooks_are_stored_executed_without_errors():
    assert {p.stem for p in NOTEBOOKS.glob("*.ipynb")} == EXPECTED
    for name in EXPECTED:
        nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
        code = [c for c in nb.cells if c.cell_type == "code"]
        assert code and all(c.execution_count is not None and c.outputs for c in code), name
        assert [c.execution_count for c in code] == list(range(1, len(code) + 1)), f"{name}: not run top to bottom"
        assert not any(o.output_type == "error" for c in code for o in c.outputs), name
        assert outputs(nb)[1] >= 2, f"{name}: its figures are not stored"
        # committed inputs only: no sibling checkout, no sweep folder
        source = "\n".join(c.source for c in code)
        assert "shared" not in source and "multirun" not in source and "find_sweep" not in source, name


def test_the_comparison_notebook_executes_on_the_committed_results(monkeypatch):
    text, images = execute("c4_approaches_compared", monkeypatch)
    assert "C4 runs from 5 presets" in text and images == 2
    assert "meets_bar_pct" in text and "first validation at the bar (s)" in text


def make_run_1d(run):
    """A 1D run folder as train.py writes it: a parabolic pile h = (1 - x^2)_+ spreading, u = x t on its support."""
    run.mkdir()
    x, t = np.linspace(-3, 3, 61), np.linspace(0, 4, 9)
    g = 1 + 0.2 * t[:, None]
    h_exact = np.clip(1 - (x[None, :] / g) ** 2, 0, None) / g
    u_exact = np.where(h_exact > 0, 0.2 * x[None, :] / g, 0.0)
    np.savez(run / "fields.npz", x=x, t=t, h=h_exact + 0.002, u=u_exact + 0.01, h_exact=h_exact, u_exact=u_exact)
    (run / "metrics.json").write_text(json.dumps({"case": "sh1d_coupled", "epochs": 600, "train_time_s": 30.0,
                                                  "rmse_h_mean": 0.002, "rmse_u_wet_mean": 0.01}))
    return run


def test_the_fields_notebook_reads_a_given_run_folder(tmp_path, monkeypatch):
    text, images = execute("one_run_fields_1d", monkeypatch, RUN_DIR=make_run_1d(tmp_path / "run"))
    assert "tiny run" not in text  # RUN_DIR given: nothing trained
    assert "sh1d_coupled, 600 steps, 30 s of training: rmse_h_mean 2.00e-03" in text and "grid 61 x 9" in text
    assert images == 3
    assert "mass off by at most" in text


@pytest.mark.slow
def test_the_fields_notebook_makes_its_tiny_run(monkeypatch):
    monkeypatch.delenv("RUN_DIR", raising=False)
    text, images = execute("one_run_fields_1d", monkeypatch, OMP_NUM_THREADS=1)
    assert "tiny run:" in text and "sh1d_coupled, 600 steps" in text and images == 3


def test_notebook_finds_the_newest_sweep_of_its_study(tmp_path):
    (tmp_path / "conf").mkdir()
    (tmp_path / "conf" / "config.yaml").write_text("{}")
    for name in ("2026-01-01_10-00-00", "2026-01-02_09-00-00", "source"):
        (tmp_path / "multirun" / "repeatability_c4_smoke" / name).mkdir(parents=True)
    found = report.find_sweep("repeatability_c4", "smoke", root=tmp_path / "conf")
    assert found.name == "2026-01-02_09-00-00"
    assert report.find_sweep("x", explicit=tmp_path) == tmp_path
    with pytest.raises(FileNotFoundError, match="experiment=min_data_c4 scale=paper"):
        report.find_sweep("min_data_c4", "paper", root=tmp_path)
    assert os.path.samefile(report.repo_root(ROOT / "notebooks"), ROOT)
