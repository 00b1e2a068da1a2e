# @package _global_
# The data-assisted preset's times (half uniform, half Beta(1, 3)) instead of log-uniform ones
ablation_name: mixed_time
data:
  time_distribution: mixed
