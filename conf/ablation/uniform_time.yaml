# @package _global_
# Collocation times uniform on [0, t_max] instead of log-uniform in 1 + t / 10 ms
ablation_name: uniform_time
data:
  time_distribution: uniform
