# @package _global_
# C4 on 2 CPU cores (python train.py experiment=c4_cpu; any pile or strip with case=...): the paper's network and
# losses (w_data = 50, ten synthetic deposit points) plus measured ingredients (results/c4/):
# collocation concentrated in the space-time envelope of the material (90 % of the points), the initial pile built
# into the output with a smoothed rim, a logarithmic time input, scaled outputs, forward-mode derivatives, Adam
# with an exponential learning-rate decay, then L-BFGS.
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
  # half uniform, half Beta(1, 3): the early collapse and the late deposit (which must come to rest) both get points
  time_distribution: mixed
trainer:
  epochs: 3000
  # no L-BFGS stage: on a fixed point set it cut the loss 10x and the mean IoU from 0.60 to 0.31 in 500 steps
  # (make bench, results/c4/c4_error_vs_time.csv) -- it overfits the collocation points
  lbfgs_steps: 0
  val_every: 250
loss:
  # global volume at 4 times per resample (stratified over the window) equals V0
  w_volume: 0.1
optim:
  # 1e-3 decaying to 1e-4 over the Adam stage (resampling makes the loss too noisy for the plateau detector)
  scheduler: exponential
  final_lr_factor: 0.1
physics:
  derivatives: forward
model:
  output_scaling: scene
  # the initial pile built into the output (exact at t = 0; no IC loss, no trivial attractor) ...
  hard_ic: true
  # ... released within ~5 ms (u = tau N_u with tau = 1 - exp(-t / 5 ms): a longer scale holds the pile back)
  hard_ic_time: 0.005
  # ... with its wall smoothed over 5 mm, so the collapse's pressure gradient reaches the residual at all
  hard_ic_edge_width: 0.005
  # the first ~10 ms get as much input range as the slow rest of the window
  time_warp: 0.01
  # start dry: h = H0 softplus(-7) = 0.2 mm where nothing has arrived (zero bias gives 0.15 m everywhere)
  h_bias_init: -7.0
