"""Registers the run config's group schemas (avalanche_pinn.config.GROUP_SCHEMAS) with Hydra's ConfigStore.

Hydra imports every module of the `hydra_plugins` namespace package when it starts, before it composes a config,
so train.py, reference.py, calibrate.py, the tests' compose() and a user's own `hydra.compose` all see them.
"""
from avalanche_pinn.config import register_schemas

register_schemas()
