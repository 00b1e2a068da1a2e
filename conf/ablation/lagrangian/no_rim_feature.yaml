# @package _global_
# experiment=lagrangian: no rim input tanh((R0^2 - r^2) / (2 R0 w)); the network sees the labels (X, Y) and T only
ablation_name: no_rim_feature
model:
  rim_feature: false
