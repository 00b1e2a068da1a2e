"""Where the benchmarks write: results/<study>/, each table recorded in that study's manifest.json (the command
that made it, the commit, the seeds, the machine), so `make report` can rebuild its report.md."""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))
from avalanche_pinn.studies import manifest  # noqa: E402

RESULTS = ROOT / "results"


def study_dir(name: str) -> Path:
    path = RESULTS / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def invocation(module: str) -> str:
    """The command line of this process, as a user would type it."""
    return " ".join([f"python -m {module}", *sys.argv[1:]])


def record(csv_path: Path, title: str, command: str, machine: str | None = None, seeds: str | None = None) -> None:
    """Record the table just written at csv_path (inside results/<study>/) in its study's manifest."""
    manifest.record_table(csv_path.parent, csv_path.name, title,
                          {"command": command, "commit": manifest.git_commit(ROOT), "machine": machine, "seeds": seeds})
