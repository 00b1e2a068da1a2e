# @package _global_
# experiment=lagrangian: every label's squared residual counts the same (the plain mean), not by sqrt(h0 / H0)
ablation_name: no_mass_weight
loss:
  mass_power: 0.0
