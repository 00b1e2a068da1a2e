# The paper's 2D sampling (Table training_2d): N_f = 50,000 with t ~ Beta(1, 3) on [0, t_max], x, y uniform;
# 5,000 IC points, 4,000 boundary points; collocation resampled every 500 epochs. Every other key: DataConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
n_collocation: 50000
n_ic: 5000
n_bc: 4000
resample_every: 500
time_distribution: beta
