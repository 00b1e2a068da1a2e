# The paper's 2D budget: 500,000 Adam epochs + 1,000 L-BFGS steps (about 6.5 h on an RTX A5000). For a GPU.
defaults:
  - default
  - _self_
epochs: 500000
lbfgs_steps: 1000
val_every: 5000
ckpt_every: 5000
log_every: 100
