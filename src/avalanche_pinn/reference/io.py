"""Atomic file writes, the reference.npz / diagnostics.csv formats, and the content-hash cache."""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any, Optional

import numpy as np

from ..io import write_npz, write_text  # the project's one atomic-write mechanism

CACHE_ENV = "AVALANCHE_PINN_CACHE"
FORMAT_VERSION = 2  # solver version in the hash: bump whenever the results change for the same settings


def atomic_write_text(path, text: str) -> None:
    write_text(path, text)


def atomic_save_npz(path, **arrays: Any) -> None:
    write_npz(path, **arrays)


def csv_text(columns: dict, order: Optional[list] = None) -> str:
    keys = list(order or columns.keys())
    n = len(columns[keys[0]]) if keys else 0
    lines = [",".join(keys)]
    for i in range(n):
        lines.append(",".join(repr(float(columns[k][i])) for k in keys))
    return "\n".join(lines) + "\n"


def project_root(start: Optional[Path] = None) -> Path:
    """The project a command runs in: the folder at or above the working directory holding conf/config.yaml (a
    clone of this repository), else the working directory. Not the installed package's folder: two clones sharing
    one environment must not write into each other's cache."""
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        if (folder / "conf" / "config.yaml").is_file():
            return folder
    return here


def cache_dir(configured: Optional[str] = None) -> Path:
    """The cache folder: reference.cache_dir when set, else $AVALANCHE_PINN_CACHE (a cache shared across projects),
    else <project>/.cache/reference, <project> being the working directory's project (`project_root`)."""
    if configured:
        return Path(configured).expanduser()
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env).expanduser()
    return project_root() / ".cache" / "reference"


def _canonical(obj: Any) -> Any:
    if isinstance(obj, float):
        return float(repr(obj)) if obj == obj else "nan"
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    return obj


def content_hash(scene_params: dict, settings: dict) -> str:
    payload = json.dumps(
        {"scene": _canonical(scene_params), "solver": _canonical(settings), "format": FORMAT_VERSION},
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(payload.encode("utf-8")).hexdigest()[:20]
