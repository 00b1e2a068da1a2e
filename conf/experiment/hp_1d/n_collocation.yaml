# @package _global_
# hp_sensitivity_1d, axis "n_collocation": data.n_collocation takes entry hp.level of hp.values.n_collocation; every other key stays as composed.
study:
  axis: n_collocation
  value: ${data.n_collocation}
data:
  n_collocation: ${hp.values.n_collocation.${hp.level}}
