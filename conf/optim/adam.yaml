# Adam at a fixed learning rate (paper 1D); scheduler: none | plateau (ReduceLROnPlateau on the total loss)
lr: 1.0e-3
scheduler: none
plateau_factor: 0.5
plateau_patience: 5000
# second stage (its length is trainer.lbfgs_steps): L-BFGS with a strong-Wolfe line search
lbfgs_lr: 1.0
lbfgs_history: 50
# gradient-norm clipping during Adam (0: off)
grad_clip: 0.0
