# @package _global_
# The strips in the Lagrangian frame (python train.py experiment=lagrangian_strip case=pseudo2d_15|pseudo2d_20|pseudo2d_30):
# the lagrangian preset at data_free's budget, 1,500 epochs with the learning rate decaying
# 1e-3 -> 1e-4. A strip flows for the whole window instead of collapsing and stopping like a pile, and its validation
# IoU still rises at step 1,500 (15 / 20 / 30 deg: 0.71 / 0.65 / 0.67, no peak), where C4's peaks at step 750; at the
# piles' 750 epochs the 15 / 20 deg strips scored 58.8 / 57.7 % against 69.5 / 61.8 % (results/lagrangian/)
defaults:
  - lagrangian
  - override /case: pseudo2d_15
  - _self_
optim:
  final_lr_factor: 0.1
trainer:
  epochs: 1500
