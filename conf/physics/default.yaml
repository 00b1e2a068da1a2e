# How residuals are computed (not what they are: the equations live in avalanche_pinn.physics). Every key, its
# default and its meaning: PhysicsConfig in src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
