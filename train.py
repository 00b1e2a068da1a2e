"""Train a PINN on a scene: `python train.py case=sh1d_coupled model.width=32 trainer.max_time=00:00:02:00`."""
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig


@hydra.main(config_path="conf", config_name="config", version_base="1.3")
def main(cfg: DictConfig) -> float | None:
    from avalanche_pinn.config import ConfigError
    from avalanche_pinn.pipeline import train

    try:
        metrics = train(cfg, HydraConfig.get().runtime.output_dir)
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        sys.exit(2)
    if metrics.get("status") != "ok":
        print(f"error: run failed: {metrics.get('reason')}", file=sys.stderr)
        sys.exit(1)
    # returned for sweepers (e.g. optuna) that minimise a metric
    return metrics.get("rmse_h_mean")


if __name__ == "__main__":
    main()
