# @package _global_
# hp_sensitivity_1d, axis "depth": model.depth takes entry hp.level of hp.values.depth; every other key stays as composed.
study:
  axis: depth
  value: ${model.depth}
model:
  depth: ${hp.values.depth.${hp.level}}
