# @package _global_
# scale=smoke: a budget that exercises the whole 2D path (reference, training, evaluation, aggregation) in minutes
# on 2 CPU cores. The numbers mean nothing physically.
trainer:
  epochs: 100
  val_every: 50
  ckpt_every: 50
  log_every: 10
  progress_bar: false
  lbfgs_steps: 0
data:
  n_collocation: 512
  n_ic: 256
  n_bc: 128
model:
  width: 16
  depth: 2
evaluation:
  figures: false
reference:
  dx: 0.02              # a coarse finite-volume reference (paper scale: the default 0.005 m)
