"""The study notebooks execute top to bottom (nbclient) on a sweep folder, so they cannot rot: the 1D sensitivity
notebook on a real smoke run of its preset (shrunk to two jobs), the C4/C2 notebooks on hand-made sweep folders
shaped like the 2D outputs (2D training is too slow for CI)."""
import os
import subprocess
import sys

import pandas as pd
import pytest

from avalanche_pinn import report
from conftest import ROOT
from test_report import make_min_data_sweep, make_repeatability_sweep_2d, ok_2d, write_job, write_multirun

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
NOTEBOOKS = ROOT / "notebooks"


def execute(name, sweep_dir, monkeypatch):
    """Run notebooks/<name>.ipynb as Jupyter would (working dir notebooks/) on sweep_dir; return its outputs' text."""
    monkeypatch.setenv("SWEEP_DIR", str(sweep_dir))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(NOTEBOOKS)}})
    client.execute()
    texts, images = [], 0
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            texts.append(out.get("text", "") + str(out.get("data", {}).get("text/plain", "")))
            images += "image/png" in out.get("data", {})
    return "\n".join(texts), images


def make_transfer_sweep(sweep):
    sweep.mkdir()
    write_multirun(sweep, ["experiment=transfer_c4_c2"], params={"transfer.init": "scratch,c4", "seed": "0"})
    write_job(sweep, 0, ["transfer.init=scratch", "seed=0"], ok_2d(0.003, 0.8, wall=1000.0))
    write_job(sweep, 1, ["transfer.init=c4", "seed=0"], ok_2d(0.0032, 0.79, wall=60.0))
    return sweep


def test_every_study_has_a_notebook():
    presets = {"hp_sensitivity_1d", "min_data_c4", "repeatability_c4", "transfer_c4_c2"}
    assert presets <= {p.stem for p in NOTEBOOKS.glob("*.ipynb")}
    assert all((ROOT / "conf" / "experiment" / f"{p}.yaml").is_file() for p in presets)


def test_hp_sensitivity_notebook_on_a_smoke_sweep(tmp_path, monkeypatch):
    sweep = tmp_path / "hp"
    shrink = ["hp.sweep.smoke.cases=sh1d_coupled", "hp.sweep.smoke.axes=lr", "hp.sweep.smoke.seeds=0"]
    result = subprocess.run([sys.executable, str(ROOT / "train.py"), "-m", "experiment=hp_sensitivity_1d", *shrink,
                             f"hydra.sweep.dir={sweep}"], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = pd.read_csv(sweep / report.SUMMARY)
    assert list(summary["study.axis"]) == ["lr", "lr"] and list(summary["study.value"]) == [1e-3, 1e-2]
    text, images = execute("hp_sensitivity_1d", sweep, monkeypatch)
    assert "2 jobs, 2 ok" in text and images == 1  # figures/sensitivity.png (one case)


@pytest.mark.parametrize("name, make, n_images", [
    ("min_data_c4", make_min_data_sweep, 1),
    ("repeatability_c4", make_repeatability_sweep_2d, 2),
    ("transfer_c4_c2", make_transfer_sweep, 1),
])
def test_2d_study_notebook(name, make, n_images, tmp_path, monkeypatch):
    sweep = make(tmp_path / name)
    text, images = execute(name, sweep, monkeypatch)
    assert "ok" in text and images == n_images
    if name == "transfer_c4_c2":
        assert "c4 / scratch" in text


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
