# The paper's 2D optimiser: Adam 1e-3 with ReduceLROnPlateau (x0.5 after 5,000 epochs without improvement of the
# total loss), then L-BFGS (trainer.lbfgs_steps) with a strong-Wolfe line search.
lr: 1.0e-3
scheduler: plateau
plateau_factor: 0.5
plateau_patience: 5000
# scheduler=exponential: lr decays smoothly to lr * final_lr_factor at the end of the Adam stage
final_lr_factor: 0.1
lbfgs_lr: 1.0
lbfgs_history: 50
# > 0: fresh collocation points every N L-BFGS steps (and its curvature history dropped), so a long L-BFGS stage does
# not overfit one point set; 0: the points Adam ended with, fixed (the paper)
lbfgs_resample_every: 0
# exponential moving average of the weights over the Adam stage, scored in validation and adopted at its end (0: off)
ema_decay: 0.0
