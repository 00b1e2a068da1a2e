# @package _global_
# Our fast 1D coupled configuration (python train.py experiment=sh1d_fast): the paper's network (5 x 64 tanh),
# fewer collocation points resampled often, forward-mode derivatives, a short Adam stage, then L-BFGS.
# Measured against the paper-faithful run in `make bench` (benchmarks/results/sh1d_time_to_accuracy.csv).
defaults:
  - override /case: sh1d_coupled
case:
  name: sh1d_coupled
data:
  n_collocation: 3000
  n_ic: 1000
  n_bc: 500
  resample_every: 0
trainer:
  epochs: 2000
  # L-BFGS on a fixed point set overfits it after ~1,000 steps (the exact-solution error rises again)
  lbfgs_steps: 1000
  val_every: 100
  ckpt_every: 1000
  log_every: 50
physics:
  derivatives: forward
