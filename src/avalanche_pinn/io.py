"""Atomic output writing: a crash never leaves a half-written file that a later run would trust."""
from __future__ import annotations

import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .config import ConfigError


def _umask() -> int:
    """The process's umask (read by setting and restoring it: there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Call write(tmp) on a temp file beside `path`, flush it to disk, then rename it over `path`.

    The file gets the mode a plain open() would give it (0666 less the umask: 0644 under umask 022); mkstemp's
    private 0600 would make results unreadable to the rest of a group sharing the project folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(path, data: dict[str, Any]) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            json.dump(data, f, indent=2, sort_keys=False, default=_jsonable)
            f.write("\n")

    return atomic(path, write)


def _jsonable(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return str(value)


def write_text(path, text: str) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(text)

    return atomic(path, write)


def write_npz(path, **arrays: np.ndarray) -> Path:
    def write(tmp: str) -> None:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)

    return atomic(path, write)


def write_csv(path, frame) -> Path:
    return atomic(path, lambda tmp: frame.to_csv(tmp, index=False))


def save_figure(path, figure) -> Path:
    return atomic(path, lambda tmp: figure.savefig(tmp, format=Path(path).suffix.lstrip(".") or "png", dpi=110))


class RunError(RuntimeError):
    """A run that failed after it started (metrics.json says `failed` and why; the traceback is in traceback.txt)."""


class RunFolderError(ConfigError):
    """The run folder cannot be used (another run holds it, it is not writable): nothing was written into it."""


class RunLock:
    """An exclusive lock on <run dir>/.run.lock for the life of a run: a second run started into the same
    hydra.run.dir refuses at once instead of mixing its checkpoints and results into the first one's. flock is
    released by the kernel when the process dies, so a killed run never leaves a stale lock behind."""

    NAME = ".run.lock"

    def __init__(self, run_dir: Path) -> None:
        self.path = Path(run_dir) / self.NAME
        self.fd: int | None = None

    def __enter__(self) -> "RunLock":
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as err:
            raise RunFolderError(f"run folder {self.path.parent} is not writable ({err.strerror})") from None
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self.fd)
            self.fd = None
            raise RunFolderError(f"run folder {self.path.parent} is in use by another run (its lock {self.path} is "
                                 "held); choose another hydra.run.dir or wait for it to end") from None
        os.ftruncate(self.fd, 0)
        os.write(self.fd, f"{os.getpid()}\n".encode())
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


def unwritable_reason(folder: str | os.PathLike) -> str | None:
    """Why a folder cannot be created or written (its nearest existing ancestor is a file, read-only, or not
    searchable), or None. Checked before Hydra creates the run folder, whose failure is a traceback."""
    path = Path(folder).expanduser().absolute()
    ancestor = path
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        return f"{ancestor} is not a folder"
    if not os.access(ancestor, os.W_OK | os.X_OK):
        return f"{ancestor} is not writable"
    return None


def run_hydra_cli(main: Callable[[], Any], script: str, argv: list[str] | None,
                  refuse: Callable[[list[str]], str | None],
                  rewrite: Callable[[list[str]], list[str]] = lambda a: a) -> None:
    """An entry point's command line (train.py, reference.py): `refuse(args)` names a problem to stop on before Hydra
    (one line on stderr, SystemExit(2)); otherwise Hydra's `main()` runs with sys.argv set to the script and its
    arguments (argv None: the process's own), optionally rewritten, and restored afterwards (the tests call it
    in-process)."""
    import sys

    args = sys.argv[1:] if argv is None else list(argv)
    problem = refuse(args)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        sys.exit(2)
    saved = sys.argv
    sys.argv = rewrite([saved[0] if argv is None else str(Path(script).resolve()), *args])
    try:
        main()  # Hydra reads the command line from sys.argv
    finally:
        sys.argv = saved


def check_output_argv(argv: list[str], default: str) -> str | None:
    """The one-line reason the run folder an entry point's command line asks for (hydra.run.dir=, or
    hydra.sweep.dir= with -m; else `default` under the working directory) cannot be written, or None."""
    multirun = any(a in ("-m", "--multirun") for a in argv)
    key = "hydra.sweep.dir=" if multirun else "hydra.run.dir="
    folder = next((a[len(key):] for a in reversed(argv) if a.startswith(key)), None)  # Hydra: the last wins
    if folder is not None and "${" in folder:  # an interpolation: Hydra resolves it; check its fixed prefix
        folder = folder.split("${", 1)[0] or "."
    reason = unwritable_reason(folder if folder is not None else default)
    return None if reason is None else f"cannot write the run folder {folder or default}: {reason}"


RESULT_FILES = ("metrics.json", "fields.npz", "summary.csv", "time_series.csv", "loss_history.csv")


def check_run_folder(run_dir: Path, resuming: bool, overwrite: bool) -> None:
    """A fresh run refuses a folder that holds another run's results (or a resumable checkpoint): they would be
    overwritten piecemeal, leaving a folder whose files contradict each other. Resuming (ckpt_path) continues the
    folder's own run; `overwrite=true` says the old results may go."""
    if resuming or overwrite or not run_dir.is_dir():
        return
    found = [name for name in RESULT_FILES if (run_dir / name).exists()]
    if (run_dir / "checkpoints").is_dir() and any((run_dir / "checkpoints").iterdir()):
        found.append("checkpoints/")
    if found:
        raise RunFolderError(f"run folder {run_dir} already holds a run's results ({', '.join(found)}): choose another "
                             "hydra.run.dir, resume it with ckpt_path=last, or pass overwrite=true to replace them")


def held_by_another_run(run_dir: str | os.PathLike) -> bool:
    """True when a run holds run_dir's lock now (checked without creating anything)."""
    path = Path(run_dir) / RunLock.NAME
    if not path.is_file():
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False
