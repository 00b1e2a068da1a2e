import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
SHARED_TABLES = ROOT.parent / "shared" / "paper" / "tables"
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("AVALANCHE_PINN_CACHE", str(ROOT / ".cache" / "test-reference"))


def compose(overrides=(), config_name="config"):
    """Compose the project's Hydra config as train.py would (no run dir, no side effects)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides), return_hydra_config=False)


# A budget that trains in seconds on 2 cores.
TINY_OVERRIDES = ("trainer.epochs=60", "data.n_collocation=256", "data.n_ic=128", "data.n_bc=64", "model.width=16",
                  "model.depth=2", "trainer.val_every=30", "trainer.ckpt_every=30", "trainer.log_every=10",
                  "trainer.progress_bar=false", "evaluation.nx=101", "evaluation.nt=21")


@pytest.fixture
def tiny_overrides():
    """A budget that trains in seconds on 2 cores."""
    return list(TINY_OVERRIDES)


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """tiny_run(case): (run folder, metrics) of `train(case=<case> + TINY_OVERRIDES)`, trained once per session and
    shared by the tests that only read a finished run's outputs (they must not write into its folder)."""
    from avalanche_pinn.pipeline import train

    runs = {}

    def get(case: str):
        if case not in runs:
            run_dir = tmp_path_factory.mktemp(f"tiny_{case}")
            runs[case] = (run_dir, train(compose([f"case={case}", *TINY_OVERRIDES]), run_dir))
        return runs[case]

    return get


class Cli:
    """What a command line ended with: its exit status and what it printed."""

    def __init__(self, returncode: int, stdout: str, stderr: str) -> None:
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr

    def __repr__(self) -> str:
        return f"Cli(returncode={self.returncode}, stderr={self.stderr[-2000:]!r})"


def run_cli(script: str, args) -> Cli:
    """`python <script> ARGS` (train.py, reference.py) in this process: the script's cli(ARGS) from the repository
    root, as the command line runs it (the checks before Hydra, Hydra's run folder, the script's own refusals), with
    its stdout / stderr captured and the exit status of the SystemExit it ends with (0 when it returns). Hydra's
    logging setup of the run is undone afterwards, so that later tests do not log into this run's folder. One test
    per entry point runs the real interpreter (test_robustness) to prove the script's own wiring."""
    import contextlib
    import importlib
    import io as _io
    import logging

    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    module = importlib.import_module(Path(script).stem)
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    out, err = _io.StringIO(), _io.StringIO()
    cwd, code = os.getcwd(), 0
    os.chdir(ROOT)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                module.cli(list(args))
            except SystemExit as exit_:
                code = exit_.code if isinstance(exit_.code, int) else (0 if exit_.code is None else 1)
    finally:
        os.chdir(cwd)
        for handler in root.handlers:
            if handler not in handlers:
                handler.close()
        root.handlers[:] = handlers
        root.setLevel(level)
    return Cli(code, out.getvalue(), err.getvalue())
