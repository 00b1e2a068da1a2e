# @package _global_
# One ingredient on instead of off: causal time weighting (Wang et al. 2022) over 16 chunks of the warped time
ablation_name: causal
loss:
  causal_eps: 0.1
