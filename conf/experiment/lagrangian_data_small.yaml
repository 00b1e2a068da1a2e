# @package _global_
# experiment=lagrangian_data at half the cost (python train.py experiment=lagrangian_data_small [case=c1|c2|c3|c4]):
# a quarter of the width, an eighth of the points, four times the epochs, the points redrawn every 20 steps from a
# pool of twice as many, kept by their weighted residual (RAD, data.residual_pool). C4, seeds 0-9 (session 18, one
# torch thread, two runs side by side): mean IoU 70.3 % (67.1-74.3 %) against the preset's 71.2 % on the same seeds,
# RMSE 3.7-4.6 mm, in 69-74 s of training each against the preset's 143-182 s (README, "2D in the Lagrangian frame";
# train_time_s, not a benchmark). Measured on C4 only.
defaults:
  - lagrangian_data
  - _self_
model:
  width: 16
data:
  n_collocation: 500
  residual_pool: 2
  resample_every: 20
trainer:
  epochs: 3000
