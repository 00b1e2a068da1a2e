# @package _global_
# hp_sensitivity_1d, axis "lr": optim.lr takes entry hp.level of hp.values.lr; every other key stays as composed.
study:
  axis: lr
  value: ${optim.lr}
optim:
  lr: ${hp.values.lr.${hp.level}}
