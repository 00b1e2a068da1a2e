# Adam at a fixed learning rate (paper 1D); scheduler: none | plateau (ReduceLROnPlateau on the total loss) | exponential
lr: 1.0e-3
scheduler: none
plateau_factor: 0.5
plateau_patience: 5000
# scheduler=exponential: lr decays smoothly to lr * final_lr_factor at the end of the Adam stage
final_lr_factor: 0.1
# second stage (its length is trainer.lbfgs_steps): L-BFGS with a strong-Wolfe line search
lbfgs_lr: 1.0
lbfgs_history: 50
# > 0: fresh collocation points every N L-BFGS steps (and its curvature history dropped), so a long L-BFGS stage does
# not overfit one point set; 0: the points Adam ended with, fixed (the paper)
lbfgs_resample_every: 0
# exponential moving average of the weights over the Adam stage, scored in validation and adopted at its end (0: off)
ema_decay: 0.0
