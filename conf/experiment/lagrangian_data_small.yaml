# @package _global_
# experiment=lagrangian_data for two thirds of the training time, a little less accurate (python train.py
# experiment=lagrangian_data_small [case=c1|c2|c3|c4]): a quarter of the width, an eighth of the points, four times
# the epochs, the points redrawn every 20 steps from a pool of twice as many, kept by their weighted residual (RAD,
# data.residual_pool). C4, seeds 0-19 (one torch thread, two runs side by side): mean IoU 69.8 % (95 %
# interval 67.9-71.6 %) against the full preset's 71.4 % (69.8-73.0 %), RMSE 3.7-4.6 mm, in 62-76 s of training each
# against 134-182 s (train_time_s, not a benchmark; alone, the benchmark's seed 0: 94 s against 143 s; results/lagrangian/).
# Measured on C4 only.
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
