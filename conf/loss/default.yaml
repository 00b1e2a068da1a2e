# Loss weights (paper: all 1, no data term). Every key, its default and its meaning: LossConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
