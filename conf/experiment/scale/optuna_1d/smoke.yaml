# @package _global_
# optuna_1d at scale=smoke: a budget that trains in seconds on 2 CPU cores (the searched keys are
# command-line-level overrides and win over these).
trainer:
  epochs: 60
  val_every: 30
  ckpt_every: 30
  log_every: 10
  progress_bar: false
data:
  n_collocation: 256
  n_ic: 128
  n_bc: 64
model:
  width: 16
  depth: 2
evaluation:
  nx: 101
  nt: 21
  figures: false
