"""What a folder is (a single run, a multirun, an ensemble) and whether a command may write into it.

Shared by the sweep report (report.py) and the ensemble command (evaluation/ensemble.py), which must not import
each other: the report builds on ensembles, never the other way round.
"""
from __future__ import annotations

import json
from pathlib import Path

ENSEMBLE = "ensemble"  # a sweep's own ensemble of its jobs: <sweep dir>/ensemble/, not a job
# files whose presence means the folder holds a run's (or an ensemble's) results
RESULT_FILES = ("metrics.json", "fields.npz", "summary.csv", "time_series.csv", "loss_history.csv")


class FolderRefused(ValueError):
    """A folder a command will not write into (one line saying why and what to do)."""


def _job_sort_key(path: Path):
    return (0, int(path.name), "") if path.name.isdigit() else (1, 0, path.name)


def job_dirs(sweep_dir: Path) -> list[Path]:
    """The sweep's job folders: children holding a Hydra job record or a metrics.json."""
    found = [p for p in Path(sweep_dir).iterdir()
             if p.is_dir() and p.name != ENSEMBLE  # the sweep's own ensemble of its jobs is not a job
             and ((p / ".hydra" / "overrides.yaml").is_file() or (p / "metrics.json").is_file())]
    return sorted(found, key=_job_sort_key)


def run_overrides(run_dir: Path) -> list[str]:
    """The command-line overrides a run was made with (its .hydra/overrides.yaml; empty when it has none)."""
    from omegaconf import OmegaConf

    path = Path(run_dir) / ".hydra" / "overrides.yaml"
    return [str(x) for x in OmegaConf.to_container(OmegaConf.load(path))] if path.is_file() else []


def is_run_dir(path: Path) -> bool:
    """A single run's folder (train.py's, or an ensemble's): its own metrics.json, fields.npz or Hydra record."""
    path = Path(path)
    return (path / "metrics.json").is_file() or (path / "fields.npz").is_file() \
        or (path / ".hydra" / "config.yaml").is_file()


def results_in(path: Path) -> list[str]:
    """The result files `path` holds (empty for a missing or empty folder)."""
    path = Path(path)
    return [name for name in RESULT_FILES if (path / name).exists()] if path.is_dir() else []


def check_ensemble_output(out_dir: Path, members: list[Path], force: bool = False) -> None:
    """An ensemble may write into a new or empty folder, or over an earlier ensemble of the same members; a folder
    holding another run's results (a training run, another ensemble) is refused unless `force`."""
    out_dir = Path(out_dir)
    found = results_in(out_dir)
    if force or not found:
        return
    metrics_path = out_dir / "metrics.json"
    try:
        previous = json.loads(metrics_path.read_text()) if metrics_path.is_file() else {}
    except (OSError, ValueError):
        previous = {}
    same = (previous.get("kind") == "ensemble" and not (out_dir / ".hydra").exists()
            and sorted(str(Path(m).resolve()) for m in previous.get("members", []))
            == sorted(str(Path(m).resolve()) for m in members))
    if not same:
        what = "an ensemble of other runs" if previous.get("kind") == "ensemble" else "a run's results"
        raise FolderRefused(f"--out {out_dir} already holds {what} ({', '.join(found)}); choose another folder, or "
                            "pass --force to overwrite it")
