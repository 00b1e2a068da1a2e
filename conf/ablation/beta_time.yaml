# @package _global_
# The paper's Beta(1, 3) collocation times instead of log-uniform ones
ablation_name: beta_time
data:
  time_distribution: beta
