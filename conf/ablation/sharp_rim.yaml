# @package _global_
# The hard IC carries the sharp cylinder (its wall has zero gradient for autograd)
ablation_name: sharp_rim
model:
  hard_ic_edge_width: 0.0
