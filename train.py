"""Train a PINN on a scene: `python train.py case=sh1d_coupled model.width=32 trainer.max_time=00:00:02:00`."""
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig


class RunFailed(RuntimeError):
    """A sweep job that failed (its metrics.json says why)."""


def _fail(code: int, message: str):
    """Single run: one line on stderr, exit non-zero. Multirun job: raise, so the launcher records the failure and
    runs the other jobs (Hydra catches exceptions, not SystemExit)."""
    print(f"error: {message}", file=sys.stderr)
    if HydraConfig.get().mode == RunMode.MULTIRUN:
        raise RunFailed(message)
    sys.exit(code)


@hydra.main(config_path="conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    from avalanche_pinn import io
    from avalanche_pinn.config import ConfigError
    from avalanche_pinn.pipeline import train

    run_dir = HydraConfig.get().runtime.output_dir
    try:
        metrics = train(cfg, run_dir)
    except ConfigError as err:
        if HydraConfig.get().mode == RunMode.MULTIRUN:  # the sweep's summary lists the job with its reason
            io.write_json(f"{run_dir}/metrics.json", {"case": cfg.case.get("name"), "status": "failed",
                                                      "reason": f"config error: {err}"})
        return _fail(2, str(err))
    if metrics.get("status") != "ok":
        return _fail(1, f"run failed: {metrics.get('reason')}")
    # returned for sweepers (e.g. optuna) that minimise a metric
    return metrics.get(cfg.get("objective") or "rmse_h_mean")


if __name__ == "__main__":
    main()
