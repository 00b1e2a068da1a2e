"""The Savage-Hutter equations as small pure functions (torch/numpy only; no Lightning, Hydra or files)."""
