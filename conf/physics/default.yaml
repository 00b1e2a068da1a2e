# How residuals are computed (not what they are: the equations live in avalanche_pinn.physics).
# derivatives: per_flux (paper: reverse-mode grad of each composite flux) | jacobian (reverse grads of the fields,
# fluxes' derivatives by the chain rule) | forward (forward-mode tangents through the MLP: one backward in training)
derivatives: forward
# smoothing width of sgn(u) ~ u / sqrt(u^2 + w^2), used where friction_direction = local
sign_smoothing: 1.0e-3
# 2D: u/|U| ~ u / sqrt(u^2 + v^2 + w^2) with w = velocity_smoothing (m/s); sgn(u_y), sgn(v_x) with width shear_smoothing (1/s)
velocity_smoothing: 1.0e-3
shear_smoothing: 1.0e-2
# 2D basal friction: regularized (u/|U| as above; a deposit at rest feels none, so it must creep to be held) |
# projection (Coulomb's law as the residual F - P_r(F + r U / w): exact rest allowed; physics/sh2d.py)
friction_law: regularized
# torch.compile the PDE loss (forward only): faster steps after tens of seconds of compilation (measured per
# device in benchmarks/results/derivatives.csv, row forward+compile), so worth it for long runs; off by default
compile: false
