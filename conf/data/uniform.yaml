# Point sets for the 1D scenes, sampled once (the paper). Every other key, its default and its meaning: DataConfig
# in src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
n_collocation: 20000
n_ic: 3000
n_bc: 3000
