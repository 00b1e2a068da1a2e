# @package _global_
# hp_sensitivity_1d, axis "epochs": trainer.epochs takes entry hp.level of hp.values.epochs; every other key stays as composed.
study:
  axis: epochs
  value: ${trainer.epochs}
trainer:
  epochs: ${hp.values.epochs.${hp.level}}
