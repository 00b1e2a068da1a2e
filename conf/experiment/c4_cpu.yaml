# @package _global_
# C4 on 2 CPU cores (python train.py experiment=c4_cpu): the paper's network and losses (w_data = 50, ten synthetic
# deposit points), with collocation concentrated in the space-time envelope of the material (90 % of the points),
# the initial condition built into the output, scaled outputs, forward-mode derivatives, Adam then L-BFGS.
defaults:
  - override /case: c4
  - override /trainer: cpu2d
data:
  n_collocation: 8000
  n_ic: 4000
  n_bc: 1000
  resample_every: 250
  collocation_region: envelope
  envelope_fraction: 0.9
  ic_focus_fraction: 0.5
trainer:
  epochs: 3000
  lbfgs_steps: 500
  val_every: 250
loss:
  # global volume at 4 sampled times per resample equals V0 (without it the mass drains away early in training)
  w_volume: 0.1
optim:
  # halve the learning rate after 300 epochs without improvement (the paper's 5,000 never triggers in this budget)
  plateau_patience: 300
physics:
  derivatives: forward
model:
  output_scaling: scene
  # the initial pile built into the output (exact at t = 0; no IC loss, no trivial attractor)
  hard_ic: true
  hard_ic_time: 0.05
  # start dry: h = H0 softplus(-7) = 0.2 mm where nothing has arrived (zero bias gives 0.15 m everywhere)
  h_bias_init: -7.0
