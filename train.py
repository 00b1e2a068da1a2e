"""Train a PINN on a scene.

    python train.py                                  # the fast 1D preset (experiment=sh1d_fast): minutes on a CPU
    python train.py case=sh1d_coupled                # the paper's settings for the coupled 1D case (20k epochs)
    python train.py case=c4 experiment=c4_cpu        # any case / preset; plain `case=X` runs the paper's settings

A plain `python train.py` (no override on the command line but hydra.* ones) runs experiment=sh1d_fast and says so:
the paper's 20,000-epoch run takes ~37 min on 2 cores. Bad input: one line on stderr, exit status 2, no run folder
left behind. A finished run prints its folder, its headline metrics beside the paper's bar, the figures folder and
the TensorBoard command.
"""
import shutil
import sys
from pathlib import Path

try:
    import avalanche_pinn  # noqa: F401
except ImportError:  # running from a clone without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parent / "src"))

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

DEFAULT_PRESET = "experiment=sh1d_fast"
PAPER_HINT = "the paper's settings: python train.py case=sh1d_coupled"
# what Hydra writes into a single run's folder before train() starts; a folder holding nothing else is removed
# after a config error
HYDRA_ONLY = {".hydra", "train.log", ".run.lock"}


class RunFailed(RuntimeError):
    """A sweep job that failed (its metrics.json says why)."""


def _fail(code: int, message: str):
    """Single run: one line on stderr, exit non-zero. Multirun job: raise, so the launcher records the failure and
    runs the other jobs (Hydra catches exceptions, not SystemExit)."""
    print(f"error: {message}", file=sys.stderr)
    if HydraConfig.get().mode == RunMode.MULTIRUN:
        raise RunFailed(message)
    sys.exit(code)


def remove_empty_run_dir(run_dir: Path) -> bool:
    """Remove a single run's folder that holds only what Hydra wrote before train() refused the config (.hydra/, the
    log, the run lock): a config error leaves no folder behind. Anything else in it (a run to resume, results)
    keeps it."""
    if not run_dir.is_dir():
        return False
    names = {p.name for p in run_dir.iterdir()}
    hydra_files = {p.name for p in (run_dir / ".hydra").iterdir()} if (run_dir / ".hydra").is_dir() else set()
    if not names <= HYDRA_ONLY or not hydra_files <= {"config.yaml", "hydra.yaml", "overrides.yaml"}:
        return False
    shutil.rmtree(run_dir, ignore_errors=True)
    return True


# the folder beside this file, absolute: the same search path whether Hydra finds main() in a script or, as cli() run
# in-process from the tests, in the imported module `train`
@hydra.main(config_path=str(Path(__file__).resolve().parent / "conf"), config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    from avalanche_pinn import io
    from avalanche_pinn.config import ConfigError, validate
    from avalanche_pinn.io import RunError, RunFolderError
    from avalanche_pinn.validation import check_config_values

    multirun = HydraConfig.get().mode == RunMode.MULTIRUN
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    try:
        check_config_values(cfg)  # before torch is imported: a bad value is refused in a second
        validate(cfg)
        from avalanche_pinn.pipeline import summary_lines, train

        metrics = train(cfg, run_dir)
    except RunFolderError as err:  # the folder is another run's: write nothing into it
        return _fail(2, str(err))
    except ConfigError as err:
        if multirun:  # the sweep's summary lists the job with its reason
            io.write_json(run_dir / "metrics.json", {"case": cfg.case.get("name"), "status": "failed",
                                                     "reason": f"config error: {err}"})
        else:
            remove_empty_run_dir(run_dir)
        return _fail(2, str(err))
    except RunError as err:  # metrics.json already says failed, with the reason
        return _fail(1, f"run failed: {err}")
    if metrics.get("status") != "ok":
        return _fail(1, f"run failed: {metrics.get('reason')} ({run_dir / 'metrics.json'})")
    print("\n".join(summary_lines(run_dir, metrics)), flush=True)
    # returned for sweepers (e.g. optuna) that minimise a metric
    return metrics.get(cfg.get("objective") or "rmse_h_mean")


def _explicit_run_dir_problem(argv: list[str]) -> str | None:
    """A hydra.run.dir given on the command line that another run holds, or that holds results a fresh run would
    overwrite: refused before Hydra rewrites its .hydra/ record (train() checks the same again under the lock)."""
    from avalanche_pinn.io import RunFolderError, check_run_folder, held_by_another_run

    if any(a in ("-m", "--multirun") for a in argv):
        return None
    given = [a.split("=", 1)[1] for a in argv if a.startswith("hydra.run.dir=")]
    if not given or "${" in given[-1]:
        return None
    run_dir = Path(given[-1])
    if held_by_another_run(run_dir):
        return (f"run folder {run_dir} is in use by another run (its lock {run_dir / '.run.lock'} is held); choose "
                "another hydra.run.dir or wait for it to end")
    value = {a.split("=", 1)[0].lstrip("+"): a.split("=", 1)[1] for a in argv if "=" in a}
    try:
        check_run_folder(run_dir, resuming=value.get("ckpt_path", "null") not in ("null", "None", ""),
                         overwrite=value.get("overwrite", "false").lower() == "true")
    except RunFolderError as err:
        return str(err)
    return None


def _default_preset(argv: list[str]) -> list[str]:
    """argv with the fast preset added to a plain `python train.py` (no override of the run's config; Hydra's own
    hydra.* settings such as hydra.run.dir do not count). Any other command line composes as written: `python
    train.py trainer.epochs=100` is the paper's settings with 100 epochs, and sweeps are never changed."""
    args = argv[1:]
    if any(not a.startswith("hydra.") for a in args):
        return argv
    print(f"no overrides given: running {DEFAULT_PRESET} (the coupled 1D case, minutes on a CPU); {PAPER_HINT}",
          file=sys.stderr)
    return [*argv, DEFAULT_PRESET]


def cli(argv: list[str] | None = None) -> None:
    """The command line, `python train.py ARGS`: cli(ARGS) (argv None: sys.argv[1:]). A run folder that cannot be
    written, or that another run holds or whose results a fresh run would overwrite, is refused before Hydra (whose
    own failure to create the folder is a traceback); a plain command line gets the fast preset; then Hydra runs
    main(). Bad input ends in SystemExit(2) after one line on stderr, as the script does (the tests call this
    in-process)."""
    from avalanche_pinn.io import check_output_argv, run_hydra_cli

    run_hydra_cli(main, __file__, argv,
                  lambda args: check_output_argv(args, "outputs") or _explicit_run_dir_problem(args), _default_preset)


if __name__ == "__main__":
    cli()
