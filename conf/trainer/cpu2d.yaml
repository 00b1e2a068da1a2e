# A 2D budget that fits 2 CPU cores in minutes (pair with a smaller data.n_collocation, see experiment presets).
defaults:
  - default
  - _self_
epochs: 3000
lbfgs_steps: 200
val_every: 500
ckpt_every: 500
