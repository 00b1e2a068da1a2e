# The paper's 2D optimiser: Adam 1e-3 with ReduceLROnPlateau (x0.5 after 5,000 epochs without improvement of the
# total loss), then L-BFGS (trainer.lbfgs_steps) with a strong-Wolfe line search. Every other key: OptimConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
scheduler: plateau
