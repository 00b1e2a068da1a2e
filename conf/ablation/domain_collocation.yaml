# @package _global_
# Collocation uniform over the whole domain (the paper), no envelope
ablation_name: domain_collocation
data:
  collocation_region: domain
