# @package _global_
# The raw weights at the end of the Adam stage instead of their running average
ablation_name: no_ema
optim:
  ema_decay: 0.0
