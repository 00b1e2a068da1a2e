# How residuals are computed (not what they are: the equations live in avalanche_pinn.physics).
# derivatives: per_flux (paper: reverse-mode grad of each composite flux) | jacobian (reverse grads of the fields,
# fluxes' derivatives by the chain rule) | forward (forward-mode tangents through the MLP: one backward in training)
derivatives: forward
# smoothing width of sgn(u) ~ u / sqrt(u^2 + w^2), used where friction_direction = local
sign_smoothing: 1.0e-3
