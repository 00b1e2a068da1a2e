# @package _global_
# The network sees plain t (no logarithmic time input)
ablation_name: no_time_warp
model:
  time_warp: 0.0
