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


@pytest.fixture
def tiny_overrides():
    """A budget that trains in seconds on 2 cores."""
    return ["trainer.epochs=60", "data.n_collocation=256", "data.n_ic=128", "data.n_bc=64", "model.width=16",
            "model.depth=2", "trainer.val_every=30", "trainer.ckpt_every=30", "trainer.log_every=10",
            "trainer.progress_bar=false", "evaluation.nx=101", "evaluation.nt=21"]
