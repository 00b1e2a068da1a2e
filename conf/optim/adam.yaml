# Adam at a fixed learning rate 1e-3 (paper 1D). Every key, its default and its meaning: OptimConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
