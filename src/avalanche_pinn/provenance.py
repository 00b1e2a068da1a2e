"""What a run was made with: package versions, the git commit with a dirty flag and a hash of the diff, machine."""
from __future__ import annotations

import hashlib
import platform
import subprocess
from importlib import metadata
from pathlib import Path

import torch


def _git(root: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=10)


def git_state(root: Path | None = None) -> dict:
    """The commit of the working directory's project and whether its tree differs from it: `git_dirty` (tracked
    changes or untracked, not ignored files, e.g. a new case file) and `git_diff_sha256`, a hash of `git diff HEAD`
    plus the untracked files' names and contents (equal hashes: the same uncommitted changes). Nulls outside git."""
    from .reference.io import project_root

    root = Path(root) if root is not None else project_root()
    state: dict = {"git_commit": None, "git_dirty": None, "git_diff_sha256": None}
    try:
        head = _git(root, "rev-parse", "HEAD")
        if head.returncode != 0:
            return state
        commit = head.stdout.decode().strip()
        diff = _git(root, "diff", "HEAD", "--binary").stdout
        untracked = _git(root, "ls-files", "--others", "--exclude-standard", "-z").stdout.split(b"\0")
        digest = hashlib.sha256(diff)
        names = sorted(n for n in untracked if n)
        for name in names:
            digest.update(b"\0" + name + b"\0")
            try:
                digest.update((root / name.decode()).read_bytes())
            except OSError:
                pass
        dirty = bool(diff.strip()) or bool(names)
        state.update(git_commit=commit, git_dirty=dirty, git_diff_sha256=digest.hexdigest() if dirty else None)
    except (OSError, subprocess.SubprocessError):
        pass
    return state


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict:
    info = {"cpu": cpu_name(), "torch_threads": torch.get_num_threads(), "platform": platform.platform()}
    if torch.cuda.is_available():
        info["gpu"] = torch.cuda.get_device_name(0)
    return info


def provenance() -> dict:
    packages = {}
    for name in ("torch", "lightning", "hydra-core", "omegaconf", "numpy", "pandas", "avalanche-pinn"):
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    return {"python": platform.python_version(), "packages": packages, **git_state(), "machine": machine()}
