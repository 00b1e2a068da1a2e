# @package _global_
# No global volume constraint
ablation_name: no_volume
loss:
  w_volume: 0.0
