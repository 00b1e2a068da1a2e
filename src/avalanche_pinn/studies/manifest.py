"""results/<study>/manifest.json: where a study's committed CSVs came from and how report.md shows them.

A manifest is a JSON object:
- `title`, `description` (markdown), and the provenance of the study: `commit`, `command` (or `sweep`), `seeds`,
  `machine`; each table may override any of these four for its own rows.
- `tables`: a list, each {"csv": FILE, "title": ..., "kind": "rows" | "seed_statistics" | "paper", ...} (the keys of
  each kind: avalanche_pinn.studies.report).
- `not_yet_run` (optional): [{"what": ..., "command": ...}], measurements the study needs that nobody has made.
"""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

MANIFEST = "manifest.json"
PROVENANCE = ("commit", "command", "sweep", "seeds", "machine")
KINDS = ("rows", "seed_statistics", "paper")


class ManifestError(ValueError):
    """A manifest that cannot be read or names a file that is not there."""


def git_commit(root: Path | None = None) -> str:
    """The checkout's commit (short), with `+dirty` when tracked files differ from it; `unknown` outside git."""
    try:
        cwd = str(root) if root else None
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=cwd,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                               text=True, cwd=cwd, check=True).stdout.strip()
        return commit + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def read(study_dir: Path) -> dict[str, Any]:
    """The study's manifest, checked: every table names an existing CSV and a known kind."""
    path = Path(study_dir) / MANIFEST
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise ManifestError(f"{path}: {error}") from None
    if not isinstance(data, dict) or not isinstance(data.get("tables", []), list):
        raise ManifestError(f"{path}: expected an object with a list of tables")
    for number, table in enumerate(data.get("tables", [])):
        csv = table.get("csv")
        if not csv or not (path.parent / csv).is_file():
            raise ManifestError(f"{path}: table {number} names {csv!r}, which is not in {path.parent}")
        if table.get("kind", "rows") not in KINDS:
            raise ManifestError(f"{path}: table {number} has kind {table.get('kind')!r}; known: {', '.join(KINDS)}")
    return data


def record_table(study_dir: Path, csv: str, title: str, provenance: dict[str, Any],
                 defaults: dict[str, Any] | None = None) -> Path:
    """Create or update `study_dir`/manifest.json after a tool wrote `csv` there: the table's entry (added with
    `defaults` -- kind, columns -- if new) gets `provenance` (command, commit, seeds, machine). Written atomically."""
    study_dir = Path(study_dir)
    path = study_dir / MANIFEST
    data = json.loads(path.read_text()) if path.is_file() else {"title": study_dir.name, "tables": []}
    tables = data.setdefault("tables", [])
    entry = next((t for t in tables if t.get("csv") == csv), None)
    if entry is None:
        entry = {"csv": csv, "title": title, **(defaults or {})}
        tables.append(entry)
    entry.update({k: v for k, v in provenance.items() if v is not None})
    study_dir.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
    os.replace(tmp, path)
    return path
