import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
SHARED_TABLES = ROOT.parent / "shared" / "paper" / "tables"
sys.path.insert(0, str(ROOT / "src"))
os.environ.setdefault("AVALANCHE_PINN_CACHE", str(ROOT / ".cache" / "test-reference"))


def _cache_config_loads() -> None:
    """Hydra parses every config file (and builds every structured schema) anew on each compose; a test session
    composes some hundreds of times from the same, unchanging conf/. Keep each loaded config for the session (keyed by
    the search path and the config's path) and hand Hydra a copy: compositions are the same, a third faster."""
    import copy

    from hydra._internal.config_repository import ConfigRepository

    if getattr(ConfigRepository.load_config, "cached_for_tests", False):
        return
    load = ConfigRepository.load_config
    loaded = {}

    def load_config(self, config_path):
        key = (tuple((source.provider, source.path) for source in self.sources), config_path)
        if key not in loaded:
            loaded[key] = load(self, config_path)
        return copy.deepcopy(loaded[key])

    load_config.cached_for_tests = True
    ConfigRepository.load_config = load_config


_cache_config_loads()


_COMPOSED = {}


def compose(overrides=(), config_name="config"):
    """Compose the project's Hydra config as train.py would (no run dir, no side effects). Each composition is made
    once per session (conf/ does not change during one; a fifth of the calls repeat one) and handed out as a copy."""
    import copy

    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    key = (config_name, tuple(overrides))
    if key not in _COMPOSED:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            _COMPOSED[key] = hydra_compose(config_name=config_name, overrides=list(overrides),
                                           return_hydra_config=False)
    return copy.deepcopy(_COMPOSED[key])


# A budget that trains in seconds on 2 cores.
TINY_OVERRIDES = ("trainer.epochs=60", "data.n_collocation=256", "data.n_ic=128", "data.n_bc=64", "model.width=16",
                  "model.depth=2", "trainer.val_every=30", "trainer.ckpt_every=30", "trainer.log_every=10",
                  "trainer.progress_bar=false", "evaluation.nx=101", "evaluation.nt=21")


@pytest.fixture
def tiny_overrides():
    """A budget that trains in seconds on 2 cores."""
    return list(TINY_OVERRIDES)


@pytest.fixture(scope="session")
def tiny_1d_run(tmp_path_factory):
    """tiny_1d_run(case): (run folder, metrics) of `train(case=<case> + TINY_OVERRIDES)`, trained once per session and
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


class Background:
    """The tests' work that needs processes of its own (the real command lines: a finished run's last lines, a kill,
    a sweep's exit hook, the joblib launcher): started in one worker thread when collection ends, so that it runs on
    the machine's second core while this process goes through the in-process tests (which use one). A test takes its
    job's result with `result(name)`, waiting for it if need be. Only the jobs of collected tests start; each job runs
    in a fresh folder of its own and its processes are ended with the session."""

    def __init__(self) -> None:
        import threading

        self.jobs: dict = {}  # name -> (test file, test names, function(folder) -> result)
        self.done: dict = {}  # name -> threading.Event
        self.results: dict = {}  # name -> (result, exception)
        self.procs: list = []
        self.stopping = threading.Event()
        self.thread = None
        self.folder = None

    def job(self, test_file: str, *tests: str):
        """Register fn(folder) as the job the named tests of test_file check (a function's name: any of its cases; a
        case's full name: that case)."""
        def register(fn):
            self.jobs[fn.__name__] = (Path(test_file).resolve(), set(tests), fn)
            return fn

        return register

    def popen(self, cmd, **kwargs):
        """subprocess.Popen, ended with the session if it is still running then."""
        import subprocess

        if self.stopping.is_set():
            raise RuntimeError("the test session is ending")
        proc = subprocess.Popen(cmd, **kwargs)
        self.procs.append(proc)
        return proc

    def run(self, cmd, timeout: float, **kwargs):
        """subprocess.run(cmd, capture_output=True, text=True) through popen()."""
        import subprocess

        proc = self.popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            raise
        return subprocess.CompletedProcess(cmd, proc.returncode, out, err)

    def start(self, items) -> None:
        import tempfile
        import threading

        wanted = {(Path(item.path).resolve(), name) for item in items
                  for name in (item.name, getattr(item, "originalname", item.name))}
        names = [name for name, (path, tests, _) in self.jobs.items() if any((path, t) in wanted for t in tests)]
        if not names:
            return
        self.folder = Path(tempfile.mkdtemp(prefix="pytest-background-"))
        for name in names:
            self.done[name] = threading.Event()
        self.thread = threading.Thread(target=self._work, args=(names,), daemon=True, name="test-background")
        self.thread.start()

    def _work(self, names) -> None:
        for name in names:
            self._run_job(name)

    def _run_job(self, name) -> None:
        folder = self.folder / name
        folder.mkdir(parents=True, exist_ok=True)
        try:
            self.results[name] = (self.jobs[name][2](folder), None)
        except BaseException as err:  # noqa: BLE001 -- handed to the test that asks for it
            self.results[name] = (None, err)
        self.done[name].set()

    def result(self, name: str, timeout: float = 900):
        """The job's result (what its function returned), waiting for it; its exception, raised here."""
        import tempfile
        import threading

        if name not in self.done:  # not started with the session (its test was not collected then): run it now
            if self.folder is None:
                self.folder = Path(tempfile.mkdtemp(prefix="pytest-background-"))
            self.done[name] = threading.Event()
            self._run_job(name)
        if not self.done[name].wait(timeout):
            raise TimeoutError(f"background job {name} did not end in {timeout} s")
        result, err = self.results[name]
        if err is not None:
            raise err
        return result

    def stop(self) -> None:
        import shutil

        self.stopping.set()
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        if self.thread is not None:
            self.thread.join(timeout=30)
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


BACKGROUND = Background()


def pytest_collection_finish(session):
    BACKGROUND.start(session.items)


def pytest_sessionfinish(session, exitstatus):
    BACKGROUND.stop()
