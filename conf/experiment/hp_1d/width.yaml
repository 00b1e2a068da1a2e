# @package _global_
# hp_sensitivity_1d, axis "width": model.width takes entry hp.level of hp.values.width; every other key stays as composed.
study:
  axis: width
  value: ${model.width}
model:
  width: ${hp.values.width.${hp.level}}
