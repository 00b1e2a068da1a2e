# @package _global_
# Our fast 1D coupled configuration (python train.py experiment=sh1d_fast): the paper's network (5 x 64 tanh) with
# the initial pile built into the output (exact t = 0, no IC loss), forward-mode derivatives compiled, a short Adam
# stage, then L-BFGS on fresh collocation points every 500 steps.
# Measured against the paper-faithful run in `make bench` (results/sh1d/sh1d_time_to_accuracy.csv).
defaults:
  - override /case: sh1d_coupled
case:
  name: sh1d_coupled
data:
  n_collocation: 5000
  n_ic: 1000
  n_bc: 500
  resample_every: 0
trainer:
  # a short Adam stage: L-BFGS does the rest faster (first 10x below the paper at step 2,600 against 3,100 with
  # 2,000 Adam steps)
  epochs: 1000
  lbfgs_steps: 3000
  val_every: 100
  ckpt_every: 1000
  log_every: 50
optim:
  # on one fixed point set L-BFGS overfits it after ~1,000 steps (the exact-solution error rises again): new points
  # every 500 steps (its curvature memory is dropped with them)
  lbfgs_resample_every: 500
physics:
  derivatives: forward
  # ~10 s to compile, then each step ~1.7x faster (results/derivatives/derivatives.csv)
  compile: true
model:
  # h = (1 - tau) h0 + tau N_h, u = tau N_u with tau = 1 - exp(-t / 0.2): the parabolic pile and its kinks at
  # x = +-1 are exact at t = 0 (rmse_u_wet 1.2e-2 -> 9.7e-3 at the same budget)
  hard_ic: true
  hard_ic_time: 0.2
